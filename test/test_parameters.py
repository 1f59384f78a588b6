"""
One source per parameter (tier 2).

The nodes declare exactly what asoc_ros.node_parameters states, and config/*.yaml and
doc/parameters.md are what it generates.
"""
import math

from asoc_ros.node_parameters import config_file, CONFIG_FILES, document, NODE_PARAMETERS
from asoc_ros.params import parameters
from conftest import REPO
import pytest
from rcl_interfaces.msg import ParameterType
import yaml

pytestmark = pytest.mark.node


def node_class(name):
    from asoc_ros.nodes.controller import ControllerNode
    from asoc_ros.nodes.odometry import OdometryNode
    from asoc_ros.nodes.path_follower import PathFollowerNode
    from asoc_ros.nodes.sim import SimNode
    from asoc_ros.nodes.state_publisher import StatePublisherNode
    from asoc_ros.nodes.teleop import TeleopNode
    from asoc_ros.nodes.terrain_estimator import TerrainEstimatorNode
    return {'controller': ControllerNode, 'odometry': OdometryNode,
            'terrain_estimator': TerrainEstimatorNode, 'path_follower': PathFollowerNode,
            'teleop': TeleopNode, 'sim': SimNode, 'state_publisher': StatePublisherNode}[name]


@pytest.mark.parametrize('name', sorted(NODE_PARAMETERS))
def test_each_node_declares_exactly_its_dataclass(ros_context, name):
    cls = NODE_PARAMETERS[name]
    node = node_class(name)(context=ros_context)
    try:
        declared = {n for n in node.get_parameters_by_prefix('')
                    if n not in ('use_sim_time', 'start_type_description_service')
                    and not n.startswith(('robot.', 'qos_overrides.'))}
        expected = {p.name: p for p in parameters(cls)}
        assert declared == set(expected), declared ^ set(expected)
        for descriptor in node.describe_parameters(sorted(declared)):
            p = expected[descriptor.name]
            assert descriptor.description == p.spec.description, p.name
            assert descriptor.read_only == (not p.spec.runtime), p.name
            ranges = list(descriptor.floating_point_range) + list(descriptor.integer_range)
            if p.spec.low is None and p.spec.high is None:
                assert not ranges, p.name
            else:
                r = ranges[0]
                assert (r.from_value, r.to_value) == (
                    p.spec.low if p.spec.low is not None else -math.inf,
                    p.spec.high if p.spec.high is not None else math.inf), p.name
            value = node.get_parameter(p.name).value
            if p.default != []:  # derived from the robot when empty (wheel_joints)
                assert value == p.default or list(value) == p.default, p.name
            else:
                assert descriptor.type == ParameterType.PARAMETER_STRING_ARRAY and value
        assert node.runtime_parameters == {p.name for p in expected.values() if p.spec.runtime}
    finally:
        node.destroy_node()


@pytest.mark.parametrize('file', sorted(CONFIG_FILES))
def test_config_files_are_generated_from_the_dataclasses(file):
    text = (REPO / 'config' / file).read_text()
    assert text == config_file(file), f'run `python -m asoc_ros.node_parameters --write` ({file})'
    node, cls, prefix = CONFIG_FILES[file]
    values = yaml.safe_load(text)[node]['ros__parameters']
    assert values  # a real parameter file, every value the default (checked above)


def test_parameter_document_and_readme_table_are_generated():
    from asoc_ros.node_parameters import readme_with_tables
    assert (REPO / 'doc' / 'parameters.md').read_text() == document(), \
        'run `python -m asoc_ros.node_parameters --write`'
    readme = (REPO / 'README.md').read_text()
    assert readme_with_tables(readme) == readme, 'run `python -m asoc_ros.node_parameters --write`'


def test_the_robot_file_loads_to_the_dataclass_defaults():
    from asoc_ros.robot_description import load_robot_description, RobotDescription
    assert load_robot_description() == RobotDescription()


def test_speed_and_turn_parameters_apply_at_runtime(ros_context):
    from asoc_ros.nodes.teleop import TeleopNode
    from rclpy.parameter import Parameter
    node = TeleopNode(context=ros_context)
    try:
        node.state.key('i')
        assert node.state.twist() == pytest.approx((0.5, 0, 0))
        assert node.set_parameters([Parameter('speed', value=2.0),
                                    Parameter('key_timeout', value=3.0)])[0].successful
        assert node.state.twist() == pytest.approx((2.0, 0, 0)) and node.params.key_timeout == 3.0
        assert not node.set_parameters([Parameter('repeat_rate', value=5.0)])[0].successful
    finally:
        node.destroy_node()
