"""The sim's lockstep gate (tier 1: no rclpy); the lockstep sim node is in test_sim_node."""
from asoc_ros.sim.lockstep import Action, LockstepGate
import pytest

pytestmark = pytest.mark.unit


class FakeClock:

    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_the_gate_steps_once_per_answer_and_brakes_when_none_comes():
    clock = FakeClock()
    gate = LockstepGate(0.5, clock)
    assert gate.poll() is Action.PUBLISH and not gate.awaiting  # nothing said yet
    assert not gate.command()  # a command before any step steps nothing
    gate.published()
    assert gate.awaiting and gate.command()  # the answer steps ...
    assert not gate.command()  # ... and a second answer to the same step does not
    gate.published()
    clock.t = 0.4
    assert gate.poll() is Action.WAIT
    clock.t = 0.6
    assert gate.poll() is Action.BRAKE and gate.timeouts == 1
    assert not gate.awaiting and gate.poll() is Action.WAIT  # braked once per step


def test_the_gate_repeats_the_first_step_until_a_command_ever_comes():
    clock = FakeClock()
    gate = LockstepGate(1.0, clock)
    gate.published()
    clock.t = 1.5
    assert gate.poll() is Action.REPUBLISH and gate.timeouts == 0  # a late node gets it
    clock.t = 2.0
    assert gate.poll() is Action.WAIT  # the wait starts again from the repeat
    gate.command()
    gate.published()
    clock.t = 10.0
    gate.resume()  # after a pause: the paused time is nobody's delay
    assert gate.poll() is Action.WAIT
    gate.restart()
    assert gate.poll() is Action.PUBLISH
    with pytest.raises(ValueError):
        LockstepGate(0.0)
