"""
Tier 1: the launch file gives its nodes bringup's parameters (no ``launch`` package here).

``launch`` and ``launch_ros`` are not on PyPI, so the file runs against stand-ins that
record what it asks for; every parameter it passes must be one its node declares, with a
value that node accepts.
"""
import importlib.util
import sys
import types

from conftest import REPO
import pytest

pytestmark = pytest.mark.unit


class _Recorded:

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration:

    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context.launch_configurations[self.name]


@pytest.fixture
def launch_file(monkeypatch):
    """Import the launch file against stand-ins for launch and launch_ros."""
    import ament_index_python.packages
    fakes = {
        'launch': {'LaunchDescription': _Recorded},
        'launch.actions': {'DeclareLaunchArgument': _Recorded, 'OpaqueFunction': _Recorded},
        'launch.substitutions': {'LaunchConfiguration': _LaunchConfiguration},
        'launch_ros': {},
        'launch_ros.actions': {'Node': _Recorded},
    }
    for name, attributes in fakes.items():
        monkeypatch.setitem(sys.modules, name, types.SimpleNamespace(**attributes))
    # The repository holds what the package installs under share/asoc_ros.
    monkeypatch.setattr(ament_index_python.packages, 'get_package_share_directory',
                        lambda package: str(REPO))
    spec = importlib.util.spec_from_file_location('asoc_sim_launch',
                                                  REPO / 'launch' / 'asoc_sim.launch.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _launch(module, **arguments):
    """Return the launch file's nodes by name: (executable, merged dict parameters)."""
    description = module.generate_launch_description()
    declared = {a.args[0]: a.kwargs['default_value'] for a in description.args[0]
                if 'default_value' in a.kwargs}
    context = types.SimpleNamespace(launch_configurations={**declared, **arguments})
    [opaque] = [a for a in description.args[0] if 'function' in a.kwargs]
    nodes = {}
    for node in opaque.kwargs['function'](context):
        merged = {}
        for entry in node.kwargs['parameters']:
            if isinstance(entry, dict):  # the rest are parameter files (checked elsewhere)
                merged.update(entry)
        nodes[node.kwargs['name']] = (node.kwargs['executable'], merged)
    return declared, nodes


def test_the_launch_file_starts_the_trial_of_its_seed_where_the_robot_settles(launch_file):
    from asoc_ros.node_parameters import NODE_PARAMETERS
    from asoc_ros.params import build, parameters
    from asoc_ros.robot_description import load_robot_description
    from asoc_ros.sim.start import sensor_seeds
    from asoc_ros.sim.world import SimConfig, World
    from asoc_ros.terrain import TerrainConfig
    declared, nodes = _launch(launch_file, sigma='0.045', seed='3', terrain_source='force',
                              fix_noise='0.01', accelerometer='0.1')
    # bringup's defaults (the paper's sensors: exact updates, the IMU's velocity)
    assert declared == {'sigma': '0.03', 'seed': '0', 'terrain_source': 'ground_truth',
                        'fix_noise': '0.0', 'accelerometer': '0.05'}
    built = {}
    for name, (executable, values) in nodes.items():
        if executable == 'robot_state_publisher':
            assert values['robot_description'].lstrip().startswith('<?xml')
            continue
        cls = NODE_PARAMETERS[executable]
        known = {p.name for p in parameters(cls)} | {'use_sim_time'}
        assert set(values) <= known, (name, set(values) - known)
        built[name] = build(cls, values)  # raises on a value the node would refuse
    sim, odometry = built['sim'], built['odometry']
    assert (sim.terrain.sigma, sim.terrain.seed) == (0.045, 3)
    # The headless trial's sensors: closed_loop.run_trial draws from the same seeds.
    assert (sim.noise_seed, sim.fix_seed) == sensor_seeds(3) == (1003, 2003)
    assert sim.fixes.position_noise == 0.01  # bringup's --fix-noise
    assert sim.sensors.accel_bias == 0.1 and odometry.estimator.use_accelerometer
    assert built['terrain_estimator'].source.value == 'force'
    # The odometry starts where a world of the launch's terrain settles, height included
    # (its default of 0 drew the base in the ground: the wheels' radius plus h below it).
    world = World(load_robot_description(), SimConfig(), TerrainConfig(sigma=0.045, seed=3))
    world.reset()
    x, y, yaw = world.base_pose()
    z = float(world.read().base_position[2])
    assert (odometry.initial_x, odometry.initial_y, odometry.initial_yaw,
            odometry.initial_z) == (x, y, yaw, z)
    robot = load_robot_description()
    assert z > robot.wheel_radius, z


def test_the_launch_file_passes_only_what_its_arguments_say(launch_file):
    # Two seeds: the parameters follow the arguments, not a value frozen in the file.
    _, first = _launch(launch_file, seed='0')
    _, second = _launch(launch_file, seed='1')
    assert first['sim'][1]['terrain.seed'] == 0 and second['sim'][1]['terrain.seed'] == 1
    assert first['odometry'][1]['initial_z'] != second['odometry'][1]['initial_z']
    assert first['sim'][1]['terrain.sigma'] == 0.03
    assert first['sim'][1]['fix_position_noise'] == 0.0  # bringup's default
    assert first['sim'][1]['accel_bias_noise'] == 0.05
    assert first['odometry'][1]['use_accelerometer'] is True
    _, wheels = _launch(launch_file, accelerometer='off')  # bringup's --no-accelerometer
    assert wheels['sim'][1]['accel_bias_noise'] == 0.0
    assert wheels['odometry'][1]['use_accelerometer'] is False
