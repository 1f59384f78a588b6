"""
Tier 2: how a paced sim node starts a run and keeps to real time.

The headless trial reads the robot at t = 0 and its first command answers that reading.
The sim node must do the same: send the state it starts from before its first step, on
the first start and after every ``~/reset``.  Otherwise the graph's run begins one step
later than the trial it is compared with.  A sim thread that was held up catches up with
wall time but sends no burst of states its successors already supersede.
"""
import time

from asoc_ros.nodes.messages import time_of
from conftest import Spinner, wait_for
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

pytestmark = pytest.mark.node


def test_a_paced_sim_sends_its_start_state_before_it_steps_and_again_after_a_reset(
        ros_context):
    import rclpy
    from asoc_ros.nodes.sim import SimNode
    # Paced at a tenth of real time: a VM's 10-30 ms hold-up of the sim thread would skip
    # a state at real time (the next test), and this one wants every state.
    node = SimNode(context=ros_context, parameter_overrides=[
        Parameter('start_paused', value=True), Parameter('real_time_factor', value=0.1)])
    listener = rclpy.create_node('listener', context=ros_context)
    stamps = []  # of every joint state, in the order they arrive
    sub = listener.create_subscription(
        JointState, '/joint_states', lambda msg: stamps.append(time_of(msg.header.stamp)),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    pause = listener.create_client(SetBool, '/sim/pause')
    reset = listener.create_client(Trigger, '/sim/reset')
    spinner = Spinner(ros_context, node, listener)
    try:
        publisher = node.out.joints
        # Matched on both sides first: the start state is sent once.
        assert wait_for(lambda: sub.get_publisher_count() > 0
                        and publisher.get_subscription_count() > 0, 10.0)
        assert pause.wait_for_service(timeout_sec=10.0)
        assert stamps == [] and node.world.time == 0.0  # paused: nothing sent or stepped
        assert pause.call(SetBool.Request(data=False), timeout_sec=10.0).success
        assert wait_for(lambda: len(stamps) >= 5, 10.0)
        # Then one per step, each stamped with its last substep's pre-step time (as the
        # trial's readings are: asoc_ros/sim/world.py).
        config = node.world.config
        expected = [0.0] + [k * config.control_period - config.timestep for k in range(1, 5)]
        assert stamps[:5] == pytest.approx(expected, abs=1e-9)

        assert reset.call(Trigger.Request(), timeout_sec=20.0).success
        # The first stamp that goes back is the reset's start state, at t = 0 again.
        assert wait_for(lambda: any(b < a for a, b in zip(stamps, stamps[1:])), 10.0)
        back = next(i for i in range(1, len(stamps)) if stamps[i] < stamps[i - 1])
        assert stamps[back] == 0.0, stamps[back - 2:back + 3]
    finally:
        spinner.stop()


def test_a_sim_held_up_catches_up_with_wall_time_and_skips_the_states_it_missed(ros_context):
    import rclpy
    from asoc_ros.nodes.sim import SimNode
    node = SimNode(context=ros_context, parameter_overrides=[
        Parameter('start_paused', value=True), Parameter('real_time_factor', value=1.0)])
    listener = rclpy.create_node('listener', context=ros_context)
    stamps = []
    sub = listener.create_subscription(
        JointState, '/joint_states', lambda msg: stamps.append(time_of(msg.header.stamp)),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    pause = listener.create_client(SetBool, '/sim/pause')
    spinner = Spinner(ros_context, node, listener)
    try:
        assert wait_for(lambda: sub.get_publisher_count() > 0
                        and node.out.joints.get_subscription_count() > 0, 10.0)
        assert pause.wait_for_service(timeout_sec=10.0)
        assert pause.call(SetBool.Request(data=False), timeout_sec=10.0).success
        assert wait_for(lambda: len(stamps) >= 20, 10.0)
        skipped0 = node.joint_states_skipped
        with node._lock:  # the physics thread waits for it at its next step: held up
            held_at = node.world.time
            time.sleep(0.3)
        # It steps on at once, and 0.3 s later is 0.3 s further still: caught up.
        assert wait_for(lambda: node.world.time >= held_at + 0.6, 10.0)
        period = node.world.config.control_period
        # 0.3 s of states were superseded before they could be sent: about 30 skipped...
        assert node.joint_states_skipped - skipped0 >= 20
        gaps = [b - a for a, b in zip(stamps, stamps[1:]) if a >= held_at - period]
        # ... and what was sent has a hole where they would have been, not a burst.
        assert max(gaps) >= 0.2, gaps
        sent = sum(1 for t in stamps if held_at < t <= held_at + 0.6)
        assert sent <= 0.3 / period + 5, (sent, gaps)
    finally:
        spinner.stop()
