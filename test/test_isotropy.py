"""Isotropy analysis against analytic truth (no rclpy)."""
import json

from asoc_ros import isotropy_figures
from asoc_ros.isotropy import (
    isotropy_grid, module_isotropy, robot_isotropy, robot_jacobian, table_two, TERRAIN_MODELS
)
from asoc_ros.kinematics import AsocKinematics
from asoc_ros.module_kinematics import module_jacobian
from asoc_ros.robot_description import RobotDescription
import numpy as np
import pytest

pytestmark = pytest.mark.unit


def svd_ratio(matrix):
    sv = np.linalg.svd(matrix, compute_uv=False)
    return sv[-1] / sv[0]


@pytest.fixture
def rng():
    return np.random.default_rng(7)


@pytest.mark.parametrize('ratio', [0.7, 1.5, 2.0, 2.6, 4.0])
def test_closed_form_robot_isotropy_matches_svd(rng, ratio):
    alpha = rng.uniform(0, 2 * np.pi, (40, 4))
    beta = rng.uniform(-0.7, 0.7, (40, 4))
    gamma = rng.uniform(-0.7, 0.7, (40, 4, 2))
    for b, g in ((None, None), (beta, None), (beta, gamma)):
        fast = robot_isotropy(ratio, alpha, b, g)
        slow = [svd_ratio(robot_jacobian(ratio, alpha[i], None if b is None else b[i],
                                         None if g is None else g[i])) for i in range(40)]
        np.testing.assert_allclose(fast, slow, atol=1e-9)


def test_closed_form_module_isotropy_matches_svd(rng):
    alpha = rng.uniform(0, 2 * np.pi, 200)
    beta = rng.uniform(-0.7, 0.7, 200)
    gamma = rng.uniform(-0.7, 0.7, (200, 2))
    for ratio in (1.0, 2.0, 3.3):
        fast = module_isotropy(ratio, alpha, beta, gamma)
        jac = module_jacobian(alpha, 1.0, ratio, beta, gamma)
        np.testing.assert_allclose(fast, [svd_ratio(j) for j in jac], atol=1e-9)


def test_flat_module_isotropy_is_min_of_2_over_rho_and_rho_over_2(rng):
    alpha = rng.uniform(0, 2 * np.pi, 100)
    for rho in (0.5, 1.0, 2.0, 3.0, 6.0):
        np.testing.assert_allclose(module_isotropy(rho, alpha), min(2 / rho, rho / 2), rtol=1e-12)


def test_isotropy_is_one_at_ratio_two_for_every_configuration(rng):
    alpha = rng.uniform(0, 2 * np.pi, (1000, 4))
    np.testing.assert_allclose(robot_isotropy(2.0, alpha), 1.0, atol=1e-12)
    for n in (2, 3, 6):
        np.testing.assert_allclose(robot_isotropy(2.0, alpha[:, :1].repeat(n, 1)), 1.0,
                                   atol=1e-12)
    # Anywhere else it is below one, on average and for most configurations.
    assert robot_isotropy(2.2, alpha).max() < 1.0


def test_isotropy_depends_on_the_ratio_alone(rng):
    """
    Fig. 4: robots of different size with the same ratio have the same isotropy.

    Built from the kinematics core (absolute lengths), independently of isotropy.py.
    """
    alpha = rng.uniform(0, 2 * np.pi, 4)
    values = []
    for l_split, l_offset, r in ((0.25, 0.1, 0.5), (0.45, 0.18, 0.3), (0.06, 0.024, 1.2)):
        robot = RobotDescription(l_split=l_split, l_offset=l_offset, body_radius=r)
        kin = AsocKinematics(robot)
        # Columns: wheel forward speeds for unit vx, vy and unit r * omega.
        m = np.stack([kin.wheel_speeds(t, alpha).reshape(-1) * robot.wheel_radius
                      for t in ([1, 0, 0], [0, 1, 0], [0, 0, 1 / r])], -1)
        values.append(svd_ratio(m))
    np.testing.assert_allclose(values, values[0], atol=1e-12)
    assert values[0] < 0.99  # ratio 2.5 is not isotropic ...
    assert robot_isotropy(2.5, alpha[None])[0] == pytest.approx(values[0], abs=1e-12)


def test_flat_table_row_is_exactly_one_at_two():
    rows = table_two(samples=300)
    assert rows[0] == {'terrain_deg_max': 0.0, 'max_isotropy': 1.0, 'optimum_ratio': 2.0}


@pytest.mark.parametrize('model', sorted(TERRAIN_MODELS))
def test_rough_terrain_lowers_isotropy_and_raises_the_optimum_ratio(model):
    rows = table_two(model, samples=1500)
    iso = [row['max_isotropy'] for row in rows]
    ratio = [row['optimum_ratio'] for row in rows]
    assert iso == sorted(iso, reverse=True) and iso[-1] < 0.95
    assert ratio == sorted(ratio) and ratio[-1] > 2.05


def test_grid_is_deterministic_for_a_seed_and_validates_input():
    a = isotropy_grid([1.8, 2.2], [0, 20], samples=200, seed=3)
    b = isotropy_grid([1.8, 2.2], [0, 20], samples=200, seed=3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, isotropy_grid([1.8, 2.2], [0, 20], samples=200, seed=4))
    with pytest.raises(ValueError, match='terrain model'):
        isotropy_grid([2.0], [0], model='lunar')
    with pytest.raises(ValueError, match='ratios'):
        isotropy_grid([np.nan], [0])
    with pytest.raises(ValueError, match='level'):
        isotropy_grid([2.0], [0], level='wheel')


def test_module_level_grid_matches_closed_form():
    grid = isotropy_grid([1.0, 2.0, 3.0], [0.0], samples=50, level='module')
    np.testing.assert_allclose(grid[0], [0.5, 1.0, 2 / 3], rtol=1e-12)


def test_cli_json_prints_table_two(capsys):
    assert isotropy_figures.main(['--json', '--samples', '300', '--model', 'normal_cap']) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [row['terrain_deg_max'] for row in rows] == [0.0, 15.0, 30.0, 45.0]
    assert set(rows[0]) == {'terrain_deg_max', 'max_isotropy', 'optimum_ratio'}
    assert rows[0]['max_isotropy'] == 1.0 and rows[0]['optimum_ratio'] == 2.0


def test_cli_report_writes_the_figures(tmp_path, capsys):
    assert isotropy_figures.main(['--samples', '100', '--out-dir', str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert 'Table II' in out and 'paper' in out
    for name in ('fig3_isotropy_split_offset.png', 'fig4_isotropy_vs_ratio.png',
                 'fig6_isotropy_terrain_axle_roll.png'):
        assert (tmp_path / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_cli_reports_a_bad_robot_file(tmp_path, capsys):
    bad = tmp_path / 'robot.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    robot:\n      l_split: -1.0\n')
    assert isotropy_figures.main(['--robot', str(bad), '--no-plots']) == 2
    assert 'l_split' in capsys.readouterr().err
