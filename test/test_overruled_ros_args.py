"""
bringup says which ``--ros-args`` parameters its own options overrule (tier 2).

rclpy applies a node's constructor overrides after ``--ros-args``: without a word, a
user's ``-p controller:trigger:=timer`` beside ``--lockstep`` would simply not happen.
"""
import pytest
from rclpy.parameter import Parameter

pytestmark = pytest.mark.node


@pytest.fixture
def context_with(request):
    """Return a private rclpy Context initialised with the ROS arguments given."""
    import rclpy
    from rclpy.context import Context
    contexts = []

    def make(*ros_args):
        context = Context()
        rclpy.init(args=['bringup', '--ros-args', *ros_args], context=context)
        contexts.append(context)
        return context
    yield make
    for context in contexts:
        context.try_shutdown()


def test_a_parameter_bringup_sets_otherwise_is_named_once(context_with):
    from asoc_ros.nodes.controller import ControllerNode
    from asoc_ros.nodes.graph_start import overruled_ros_args
    context = context_with('-p', 'controller:trigger:=timer',
                           '-p', 'controller:cmd_vel_timeout:=0.4',
                           '-p', 'use_sim_time:=true',
                           '-p', 'odometry:trigger:=timer')
    node = ControllerNode(context=context, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('trigger', value='cmd_vel')])
    try:
        lines = overruled_ros_args(node)
        assert len(lines) == 1, lines
        assert lines[0].startswith("controller: trigger is 'cmd_vel'") and "'timer'" in lines[0]
        # What bringup does not set is the user's; the same value given twice is no news.
        assert node.get_parameter('cmd_vel_timeout').value == 0.4
        assert node.get_parameter('trigger').value == 'cmd_vel'
    finally:
        node.destroy_node()


def test_arrays_are_compared_by_value(context_with):
    from asoc_ros.nodes.controller import ControllerNode
    from asoc_ros.nodes.graph_start import overruled_ros_args
    joints = [f'asoc_{k}_wheel_{w}' for k in range(1, 5) for w in (1, 2)]
    context = context_with('-p', f'controller:wheel_joints:=[{",".join(joints)}]')
    same = ControllerNode(context=context, parameter_overrides=[
        Parameter('wheel_joints', value=joints)])
    other = ControllerNode(context=context, parameter_overrides=[
        Parameter('wheel_joints', value=joints[::-1])])
    try:
        assert overruled_ros_args(same) == []
        (line,) = overruled_ros_args(other)
        assert 'wheel_joints' in line and repr(joints[::-1]) in line
    finally:
        same.destroy_node()
        other.destroy_node()
