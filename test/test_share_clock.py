"""One /clock subscription for the nodes bringup composes (``nodes.main.share_clock``)."""
import time

from conftest import Spinner, wait_for
import pytest

pytestmark = pytest.mark.node

SEC = 1_000_000_000


def clock_subscriptions(node):
    return [s for s in node.subscriptions if s.topic_name == '/clock']


def test_one_subscription_drives_every_sim_time_clock_and_each_node_keeps_its_switch(
        ros_context):
    import rclpy
    from asoc_ros.nodes.main import share_clock
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    carrier = rclpy.create_node('carrier', context=ros_context)
    sim_time = [Parameter('use_sim_time', value=True)]
    a = rclpy.create_node('a', context=ros_context, parameter_overrides=sim_time)
    b = rclpy.create_node('b', context=ros_context, parameter_overrides=sim_time)
    wall = rclpy.create_node('wall', context=ros_context)
    nodes = [carrier, a, b, wall]
    assert share_clock(carrier, [wall]) is None  # nobody on sim time: nothing to share
    assert len(clock_subscriptions(a)) == len(clock_subscriptions(b)) == 1  # rclpy's own
    assert share_clock(carrier, nodes) is not None
    assert [len(clock_subscriptions(n)) for n in nodes] == [1, 0, 0, 0]
    pub = carrier.create_publisher(Clock, '/clock', 10)
    spinner = Spinner(ros_context, *nodes)
    try:
        tick = Clock()
        tick.clock.sec = 1234

        def both_at(sec):
            pub.publish(tick)
            return all(n.get_clock().now().nanoseconds == sec * SEC for n in (a, b))
        assert wait_for(lambda: both_at(1234), 10.0)
        for node in (carrier, wall):  # on the wall's clock, untouched
            assert abs(node.get_clock().now().nanoseconds / SEC - time.time()) < 60.0
        # A node's own use_sim_time still switches its clock: b back to the wall's while a
        # follows /clock on.
        assert b.set_parameters([Parameter('use_sim_time', value=False)])[0].successful
        tick.clock.sec = 99

        def a_at_99():
            pub.publish(tick)
            return a.get_clock().now().nanoseconds == 99 * SEC
        assert wait_for(a_at_99, 10.0)
        assert abs(b.get_clock().now().nanoseconds / SEC - time.time()) < 60.0
    finally:
        spinner.stop()
        for node in nodes:
            node.destroy_node()
