"""Tier 2: bringup's options reach the nodes it composes (no run, no discovery)."""
from asoc_ros.closed_loop import TrialConfig
from asoc_ros.node_parameters import TerrainSource
from asoc_ros.nodes.bringup import make_graph, parse_args
from asoc_ros.nodes.bringup_options import trial_config
from asoc_ros.planning import PlannerConfig
from asoc_ros.sim.noise import FixConfig
import pytest

pytestmark = pytest.mark.node


@pytest.fixture
def default_context():
    # make_graph builds its nodes in rclpy's default context, as bringup's main does.
    import rclpy
    rclpy.init()
    yield
    rclpy.try_shutdown()


def sensors_of(argv):
    """Return the sim's fix noise (parameter, config), accelerometer bias and the IMU's use."""
    args, _ = parse_args(argv)
    graph = make_graph(args)
    try:
        sim = graph.sim
        [odometry] = [n for n in graph.estimators if n.get_name() == 'odometry']
        return (sim.get_parameter('fix_position_noise').value, sim.fixes.position_noise,
                sim.get_parameter('accel_bias_noise').value,
                odometry.get_parameter('use_accelerometer').value)
    finally:
        for node in reversed(graph.nodes):
            node.destroy_node()


def test_the_sensor_options_reach_the_sim_and_the_odometry(default_context):
    assert sensors_of(['--fix-noise', '0.01'])[:2] == (0.01, 0.01)
    # The main job's defaults are the paper's sensors: exact updates, the IMU allowed.
    assert sensors_of([]) == (0.0, 0.0, 0.05, True)
    assert FixConfig.position_noise == 0.02  # the sim node's own default, not the main job's
    assert sensors_of(['--accelerometer', '0.1'])[2:] == (0.1, True)
    assert sensors_of(['--no-accelerometer', '--fix-noise', '0.02']) == (0.02, 0.02, 0.0,
                                                                         False)


def test_accelerometer_and_no_accelerometer_are_refused_together(capsys):
    with pytest.raises(SystemExit) as exit_:
        parse_args(['--accelerometer', '0.05', '--no-accelerometer'])
    assert exit_.value.code == 2
    assert 'not allowed with argument' in capsys.readouterr().err


def test_the_headless_trial_of_a_bringup_run_has_its_options():
    planned = PlannerConfig().acceleration
    default = trial_config(parse_args([])[0])
    assert default == TrialConfig(sigma_cm=3.0, seed=0, fix_noise=0.0, accel_bias=0.05,
                                  odometry=(('use_accelerometer', True),),
                                  planner_acceleration=planned)
    other = trial_config(parse_args(
        ['--sigma-cm', '4.5', '--seed', '2', '--terrain-source', 'force', '--no-terrain',
         '--no-position-fix', '--fix-noise', '0.01', '--no-accelerometer', '--planner',
         '0'])[0])
    assert other == TrialConfig(sigma_cm=4.5, seed=2, terrain_source=TerrainSource.FORCE,
                                terrain=False, absolute_position=False, fix_noise=0.01,
                                planner_acceleration=0.0)


def test_a_negative_fix_noise_is_refused(capsys):
    with pytest.raises(SystemExit) as exit_:
        parse_args(['--fix-noise', '-0.01'])
    assert exit_.value.code == 2
    assert 'argument --fix-noise: the value must be in [0, 10] (the parameter ' \
        'fix_position_noise), got -0.01' in capsys.readouterr().err
