"""Teleop key handling (pure) with teleop_twist_keyboard's holonomic layout."""
from asoc_ros.nodes.teleop import TeleopState
import pytest

pytestmark = pytest.mark.unit


def test_keys_map_to_teleop_twist_keyboard_directions():
    state = TeleopState(speed=0.5, turn=1.0)
    expected = {'i': (0.5, 0, 0), ',': (-0.5, 0, 0), 'j': (0, 0, 1.0), 'l': (0, 0, -1.0),
                'J': (0, 0.5, 0), 'L': (0, -0.5, 0), 'U': (0.5, 0.5, 0), 'M': (-0.5, 0.5, 0),
                'k': (0, 0, 0)}
    for key, twist in expected.items():
        assert state.key(key)
        assert state.twist() == pytest.approx(twist), key


def test_speed_keys_scale_and_unknown_keys_are_ignored():
    state = TeleopState(speed=1.0, turn=1.0)
    state.key('q')
    assert (state.speed, state.turn) == pytest.approx((1.1, 1.1))
    state.key('x')
    assert (state.speed, state.turn) == pytest.approx((0.99, 1.1))
    state.key('c')
    assert state.turn == pytest.approx(0.99)
    state.key('I')
    assert not state.key('?')
    assert state.twist() == pytest.approx((0.99, 0, 0))
