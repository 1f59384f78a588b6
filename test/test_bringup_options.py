"""Tier 2: bringup's options reach the nodes it composes (no run, no discovery)."""
from asoc_ros.nodes.bringup import make_graph, parse_args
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


def fix_noise_of(argv):
    args, _ = parse_args(argv)
    graph = make_graph(args)
    try:
        sim = graph.sim
        return sim.get_parameter('fix_position_noise').value, sim.fixes.position_noise
    finally:
        for node in reversed(graph.nodes):
            node.destroy_node()


def test_fix_noise_reaches_the_sims_position_fixes(default_context):
    assert fix_noise_of(['--fix-noise', '0.01']) == (0.01, 0.01)
    assert fix_noise_of(['--fix-noise', '0']) == (0.0, 0.0)  # the paper's exact updates
    assert fix_noise_of([]) == (FixConfig.position_noise,) * 2


def test_a_negative_fix_noise_is_refused(capsys):
    with pytest.raises(SystemExit) as exit_:
        parse_args(['--fix-noise', '-0.01'])
    assert exit_.value.code == 2
    assert 'argument --fix-noise: the value must be in [0, 10] (the parameter ' \
        'fix_position_noise), got -0.01' in capsys.readouterr().err
