"""The emulated motor driver's command timeout (tier 1: no rclpy); the node's in test_sim_node."""
from asoc_ros.sim.watchdog import CommandWatchdog
import pytest

pytestmark = pytest.mark.unit


def test_nothing_expires_before_the_first_command():
    dog = CommandWatchdog(0.5)
    assert not dog.armed
    assert not dog.expired(100.0, 100.0)


def test_a_free_running_sim_does_not_age_a_command_the_controller_keeps_sending():
    # Sim time 10x wall time: 0.1 s of wall between commands is 1 s of sim time.  A sim-time
    # timeout alone would brake between every two commands.
    dog = CommandWatchdog(0.5)
    sim = wall = 0.0
    for _ in range(50):
        dog.feed(sim, wall)
        sim, wall = sim + 1.0, wall + 0.1
        assert not dog.expired(sim, wall)


def test_a_sim_slower_than_real_time_does_not_age_it_either():
    dog = CommandWatchdog(0.5)
    dog.feed(10.0, 100.0)
    assert not dog.expired(10.2, 105.0)  # 5 s of wall (a stalled machine), 0.2 s of sim


def test_a_command_old_on_both_clocks_brakes_once():
    dog = CommandWatchdog(0.5)
    dog.feed(10.0, 100.0)
    assert not dog.expired(10.5, 100.5)  # exactly the timeout: still held
    assert dog.expired(10.51, 100.51)
    assert not dog.armed
    assert not dog.expired(20.0, 200.0)  # once: quiet until the next command
    dog.feed(20.0, 200.0)
    assert dog.armed and dog.expired(21.0, 201.0)


def test_disarm_forgets_the_command_and_the_timeout_can_change():
    dog = CommandWatchdog(0.5)
    dog.feed(0.0, 0.0)
    dog.disarm()
    assert not dog.expired(9.0, 9.0)
    dog.feed(0.0, 0.0)
    dog.timeout = 2.0
    assert not dog.expired(1.0, 1.0)
    assert dog.expired(2.1, 2.1)


@pytest.mark.parametrize('timeout', [0.0, -1.0, float('nan')])
def test_a_timeout_that_is_not_positive_is_refused(timeout):
    with pytest.raises(ValueError, match='command_timeout'):
        CommandWatchdog(timeout)
