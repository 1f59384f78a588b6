"""Tier 1: when a node takes its joint state, with the inputs of its stamp (no rclpy)."""
from asoc_ros.nodes.pairing import PairedTrigger
import pytest

pytestmark = pytest.mark.unit


class Journal:
    """Stands in for the node's input journal: records what it was told."""

    def __init__(self) -> None:
        self.said = []

    def defer(self) -> None:
        self.said.append('defer')

    def computed(self) -> None:
        self.said.append('computed')


def rig(inputs=('imu', 'wrench')):
    done, journal = [], Journal()
    pairing = PairedTrigger(inputs, lambda msg, stamp: done.append(msg), journal)
    return pairing, done, journal.said


def test_a_trigger_waits_for_every_input_of_its_stamp_when_they_are_in_step():
    pairing, done, said = rig()
    pairing.trigger('j0', 0.0)  # the first: nothing to pair it with yet
    pairing.arrived('imu', 0.0), pairing.arrived('wrench', 0.0)
    assert done == ['j0'] and said == []
    pairing.trigger('j1', 0.01)  # the inputs' last stamps are j0's: in step, so it waits
    assert done == ['j0'] and said == ['defer']
    pairing.arrived('imu', 0.01)
    assert done == ['j0']  # the wrench of 0.01 is still to come
    pairing.arrived('wrench', 0.01)
    assert done == ['j0', 'j1'] and said == ['defer', 'computed']
    # Inputs first (the lockstep sim's order): computed at once.
    pairing.arrived('imu', 0.02), pairing.arrived('wrench', 0.02)
    pairing.trigger('j2', 0.02)
    assert done == ['j0', 'j1', 'j2'] and said == ['defer', 'computed']


def test_a_lost_input_holds_its_trigger_until_the_next_and_a_dead_one_never():
    pairing, done, said = rig(('imu',))
    pairing.trigger('j0', 0.0), pairing.arrived('imu', 0.0)
    pairing.trigger('j1', 0.01)  # waits for imu 0.01, which is lost
    pairing.trigger('j2', 0.02)  # j1 on the latest sample; j2 not in step: at once
    assert done == ['j0', 'j1', 'j2'] and said == ['defer', 'computed']
    pairing.trigger('j3', 0.03)  # the IMU is dead: never waited for
    assert done == ['j0', 'j1', 'j2', 'j3'] and pairing.held is None


def test_a_repeated_or_earlier_stamp_is_never_held():
    pairing, done, _ = rig(('imu',))
    pairing.trigger('j0', 1.0), pairing.arrived('imu', 1.0)
    pairing.trigger('again', 1.0)  # a lockstep sim repeats its first joint state
    pairing.arrived('imu', 1.0)
    pairing.trigger('reset', 0.0)  # a reset or a replayed clock
    assert done == ['j0', 'again', 'reset'] and pairing.held is None


def test_an_input_at_half_the_rate_is_not_in_step_so_never_waited_for():
    # An IMU a ros2_control loop publishes every other cycle, stamped as that cycle's
    # joint state and right after it: its last stamp is then the previous trigger's on
    # every other trigger, which, taken for "in step", held each of those a whole period
    # and then computed it on the sample it had waited past.
    pairing, done, said = rig(('imu',))
    for k in range(10):
        stamp = 0.01 * k
        pairing.trigger(f'j{k}', stamp)
        # Computed when it comes, from the third on (the first two have no history).
        assert k < 2 or done[-1] == f'j{k}', (k, done, said)
        if k % 2 == 0:
            pairing.arrived('imu', stamp)
    assert done == [f'j{k}' for k in range(10)] and said == ['defer', 'computed']


def test_an_input_back_in_step_after_a_loss_is_waited_for_again():
    pairing, done, said = rig(('imu',))
    for k in range(8):
        stamp = 0.01 * k
        pairing.trigger(f'j{k}', stamp)
        if k != 3:  # step 3's sample is lost
            pairing.arrived('imu', stamp)
    # j3 is held until j4 comes; from j6 on (the sample's last two stamps the last two
    # triggers' again) each is held and completed by its sample.
    assert done == [f'j{k}' for k in range(8)] and pairing.held is None
    assert said == ['defer', 'computed'] * 5  # j1, j2, j3, j6, j7
