"""Unit tests of the shared robot description (no rclpy)."""
import math

from asoc_ros.robot_description import default_robot_yaml, load_robot_description, RobotDescription
import pytest
import yaml

pytestmark = pytest.mark.unit


def test_config_file_holds_the_papers_robot():
    robot = load_robot_description()
    # §VI: body length 1 m, 22 kg, R = 0.10 m, l_split = 0.20 m, l_offset = 0.10 m, N = 4.
    assert robot.num_modules == 4
    assert robot.body_length == 1.0
    assert robot.mass == 22.0
    assert robot.wheel_radius == 0.10
    assert robot.l_split == 0.20
    assert robot.l_offset == 0.10
    assert robot.split_offset_ratio == pytest.approx(2.0)
    assert robot == RobotDescription()  # the dataclass defaults are the same robot


def test_config_file_is_a_ros_parameter_file():
    document = yaml.safe_load(default_robot_yaml().read_text())
    params = document['/**']['ros__parameters']['robot']
    assert {f'robot.{k}' for k in params} == set(RobotDescription().to_parameters())


@pytest.mark.parametrize('field, value', [
    ('l_split', 0.0), ('l_split', -0.1), ('l_offset', 0.0), ('wheel_radius', -1.0),
    ('mass', math.nan), ('body_radius', math.inf), ('h', -0.01), ('num_modules', 1),
    ('num_modules', 2.5), ('l_split', 'wide'),
])
def test_invalid_values_raise_value_error_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        RobotDescription(**{field: value})


def test_round_trip_through_parameters():
    robot = RobotDescription(num_modules=6, l_split=0.3)
    params = robot.to_parameters()
    assert params['robot.num_modules'] == 6
    assert RobotDescription.from_parameters({**params, 'use_sim_time': True}) == robot


def test_integers_accepted_for_float_fields_and_unknown_keys_rejected():
    assert RobotDescription.from_mapping({'mass': 22}).mass == 22.0
    with pytest.raises(ValueError, match='wheelbase'):
        RobotDescription.from_mapping({'wheelbase': 1.0})


def test_load_reports_missing_section(tmp_path):
    path = tmp_path / 'other.yaml'
    path.write_text('controller:\n  ros__parameters:\n    update_rate: 100\n')
    with pytest.raises(ValueError, match='robot'):
        load_robot_description(path)
    path.write_text('sim:\n  ros__parameters:\n    robot:\n      l_split: 0.3\n')
    assert load_robot_description(path).l_split == 0.3


@pytest.mark.parametrize('value, message', [
    (True, 'a finite number'), ('1', 'a finite number'), (math.nan, 'a finite number'),
    (math.inf, 'a finite number'), (0.0, '> 0'), (-1.0, '> 0')])
def test_check_numbers_names_the_field_and_what_is_wrong(value, message):
    from asoc_ros.checks import check_numbers
    holder = type('Holder', (), {'x': value, 'y': 0.0})()
    with pytest.raises(ValueError, match=f'cfg x must be {message}'):
        check_numbers(holder, positive=('x',), nonnegative=('y',), prefix='cfg ')
    holder.x, holder.y = 1.0, -0.5
    with pytest.raises(ValueError, match='cfg y must be >= 0'):
        check_numbers(holder, positive=('x',), nonnegative=('y',), prefix='cfg ')
    holder.y = 0.0
    check_numbers(holder, positive=('x',), nonnegative=('y',), finite=('y',))
