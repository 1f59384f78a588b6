"""
Every subscription's QoS takes the ROS 2 overrides (tier 2).

``qos_overrides.<topic>.subscription.depth`` and friends, as rclcpp's and rclpy's nodes
take them: read-only parameters, set with ``--ros-args -p`` or a params file.
"""
import os
import subprocess
import sys

import pytest
from rclpy.parameter import Parameter
from rclpy.qos import ReliabilityPolicy

pytestmark = pytest.mark.node

DEPTH = 'qos_overrides./joint_states.subscription.depth'


def subscription(node, topic):
    (sub,) = [s for s in node.subscriptions if s.topic_name == topic]
    return sub


def test_a_depth_override_reaches_its_topic_only(ros_context):
    from asoc_ros.nodes.controller import ControllerNode
    node = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter(DEPTH, value=1),
        Parameter('qos_overrides./odom.subscription.reliability', value='reliable')])
    try:
        assert subscription(node, '/joint_states').qos_profile.depth == 1
        assert subscription(node, '/odom').qos_profile.reliability == ReliabilityPolicy.RELIABLE
        # The node's subscriptions share one profile: the override is not written into it.
        other = subscription(node, '/terrain_inclination').qos_profile
        assert (other.depth, other.reliability) == (10, ReliabilityPolicy.BEST_EFFORT)
        assert subscription(node, '/odom').qos_profile.depth == 10
        descriptor, = node.describe_parameters([DEPTH])
        assert descriptor.read_only
    finally:
        node.destroy_node()


def test_the_defaults_are_declared_as_overrides(ros_context):
    from asoc_ros.nodes.odometry import OdometryNode
    node = OdometryNode(context=ros_context)
    try:
        assert node.get_parameter(DEPTH).value == 10
        assert node.get_parameter(
            'qos_overrides./imu/data.subscription.reliability').value == 'best_effort'
    finally:
        node.destroy_node()


@pytest.mark.parametrize('override', [f'{DEPTH}:=0', 'qos_overrides./joint_states.'
                                      'subscription.reliability:=sometimes'])
def test_an_invalid_override_is_one_error_naming_the_topic(override):
    # In a process of its own: run_node is the executable's main (rclpy.init, signals).
    result = subprocess.run([sys.executable, '-m', 'asoc_ros.executables', 'controller',
                             '--ros-args', '-p', override], env=dict(os.environ),
                            capture_output=True, text=True, timeout=120)
    err = result.stderr
    assert result.returncode == 1, err
    lines = [line for line in err.splitlines() if 'cannot start' in line]
    assert len(lines) == 1 and 'qos_overrides for /joint_states' in lines[0], err
    assert 'Traceback' not in err and 'Warning' not in err, err
