"""The headless experiments (no DDS): determinism, the JSON interface, a sanity bound."""
import json

from asoc_ros import experiments
from asoc_ros.closed_loop import run_trial, TrialConfig
from asoc_ros.code_version import physics_versions
from asoc_ros.path import square
import numpy as np
import pytest

pytestmark = pytest.mark.unit


def test_trial_is_deterministic_and_scored_against_ground_truth():
    # Determinism on a short square (a second of rough ground is plenty to diverge).
    a = run_trial(TrialConfig(sigma_cm=1.5, seed=2), trajectory=square(1.0))
    b = run_trial(TrialConfig(sigma_cm=1.5, seed=2), trajectory=square(1.0))
    np.testing.assert_array_equal(a.true_xy, b.true_xy)
    assert a.metrics == b.metrics
    # Flat ground, everything known: the square is tracked to well under a body length.
    flat = run_trial(TrialConfig(sigma_cm=0.0, seed=0))
    assert flat.metrics.rms_pct_body < 12.0
    assert flat.metrics.contour_rms_pct_body <= flat.metrics.rms_pct_body
    assert flat.metrics.samples == 1201


def test_fix_noise_sets_how_close_a_fix_puts_the_estimate():
    """``fix_noise`` reaches the sim's fixes: exact fixes put the estimate on MuJoCo's base."""
    def closest_after_the_second_fix(fix_noise):  # the fixes come at 0, 2 and 4 s
        r = run_trial(TrialConfig(sigma_cm=3.0, seed=0, planner_acceleration=6.9,
                                  fix_noise=fix_noise), trajectory=square(1.5))
        window = (r.times > 1.9) & (r.times < 2.5)
        return float(np.hypot(*(r.estimated_xy - r.true_xy)[window].T).min())
    # Measured 2026-12-24: 0.06 mm exact, 5.6 mm at 1 cm, 16.8 mm at the default 2 cm.
    assert closest_after_the_second_fix(0.0) < 0.5e-3
    assert closest_after_the_second_fix(TrialConfig.fix_noise) > 5e-3


def test_fix_noise_reaches_every_table(monkeypatch, capsys):
    """``experiments --fix-noise``: every table's trials get it, every row says it."""
    import types
    trials = []

    def run_many(configs, workers=0, progress=True):  # no trial run: what they were asked
        trials.extend(configs)
        metrics = types.SimpleNamespace(rms_pct_body=5.0, contour_rms_pct_body=4.0)
        return [types.SimpleNamespace(config=c, metrics=metrics, gamma_error_deg=1.0)
                for c in configs]

    monkeypatch.setattr(experiments, 'run_many', run_many)
    assert experiments.main(['--table', 'all', '--seeds', '1', '--json', '--no-plots',
                             '--fix-noise', '0']) == 0
    output = json.loads(capsys.readouterr().out)
    assert len(trials) == 4 + 4 + 4 + 4 and {c.fix_noise for c in trials} == {0.0}
    assert {row['fix_noise'] for table in ('table_3', 'table_4', 'table_4_imu')
            for row in output[table]} == {0.0}
    with pytest.raises(SystemExit):
        experiments.main(['--fix-noise', '-1'])


@pytest.mark.e2e  # worker processes
def test_table_json_interface(capsys):
    """The tables run the ROS graph's follower unless ``--planner 0`` asks for the paper's."""
    from asoc_ros.planning import PlannerConfig
    assert experiments.main(['--table', '3', '--seeds', '1', '--json', '--no-plots',
                             '--workers', '2']) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r['sigma_cm'] for r in rows] == [0.0, 1.5, 3.0, 4.5]
    assert {'sigma_cm', 'rms_pct_body', 'rms_std'} <= set(rows[0])
    assert all(0.0 < r['rms_pct_body'] < 60.0 for r in rows)
    assert {r['physics'] for r in rows} == {physics_versions()}  # a row keeps its versions
    graph = PlannerConfig().acceleration
    assert {r['planner_acceleration'] for r in rows} == {graph}
    planned = run_trial(TrialConfig(sigma_cm=0.0, seed=0, planner_acceleration=graph))
    assert rows[0]['rms_pct_body'] == round(planned.metrics.rms_pct_body, 3)
    assert experiments.main(['--table', '4', '--seeds', '1', '--json', '--no-plots',
                             '--workers', '2', '--planner', '0']) == 0
    rows = json.loads(capsys.readouterr().out)
    paper = run_trial(TrialConfig(sigma_cm=4.5, seed=0, planner_acceleration=0.0,
                                  imu_yaw=False))
    assert {r['planner_acceleration'] for r in rows} == {0.0}
    assert rows[0]['rms_pct_body'] == round(paper.metrics.rms_pct_body, 3)
    with pytest.raises(SystemExit):
        experiments.main(['--table', '3', '--planner', '-1'])


@pytest.mark.e2e  # worker processes
def test_table_three_with_the_imu_velocity(capsys):
    """``--accelerometer 0.05`` is the Kalman odometry beside a biased accelerometer."""
    from asoc_ros.ablation import KALMAN
    assert experiments.main(['--table', '3', '--seeds', '1', '--json', '--no-plots',
                             '--workers', '2', '--planner', '5', '--accelerometer',
                             '0.05']) == 0
    rows = json.loads(capsys.readouterr().out)
    trial = run_trial(TrialConfig(sigma_cm=4.5, seed=0, planner_acceleration=5.0,
                                  odometry=KALMAN, accel_bias=0.05))
    assert rows[-1]['sigma_cm'] == 4.5
    assert rows[-1]['rms_pct_body'] == round(trial.metrics.rms_pct_body, 3)


def test_bad_trial_config_is_rejected():
    with pytest.raises(ValueError, match='terrain_source'):
        TrialConfig(terrain_source='lidar')
    with pytest.raises(ValueError, match='wheel_loads'):
        TrialConfig(wheel_loads='torque')


def test_the_floor_is_the_plan_alone_and_falls_with_the_limit():
    from asoc_ros.ablation import floor_pct
    five, ten = floor_pct(5.0), floor_pct(10.0)
    assert 3.0 < five < 4.5  # the paper's square cannot be tracked better at 5 m/s^2
    assert ten < 0.6 * five


@pytest.mark.e2e
def test_ablation_rows_add_one_cause_each(capsys):
    from asoc_ros import ablation
    assert ablation.main(['--seeds', '1', '--json', '--workers', '2']) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 1 + len(ablation.VARIANTS)
    assert {r['physics'] for r in rows} == {physics_versions()}
    floor, perfect, odometry = rows[0], rows[1], rows[2]
    for sigma in (0.0, 1.5, 3.0, 4.5):
        assert floor[f'rms_{sigma}'] < perfect[f'rms_{sigma}']  # nothing beats the floor
    # Flat ground: the estimate can only add error to the true state.
    assert perfect['rms_0.0'] < odometry['rms_0.0']
    # The Kalman IMU velocity with a MEMS bias (learnt from the fixes) beats the wheels on
    # flat ground, where the accelerometer carries the corners' creep (seed 0: 3.36
    # against 3.47 % since the wheels' drift on flat ground is 5 mm per sqrt(m),
    # 2026-12-24; 4.55 against 5.12 on 2026-12-20).  On rough terrain the wheels weighed
    # by their torques now match it (doc/paper.md, the ablation).
    kalman = next(r for r in rows if r['name'].startswith(
        'planned, + odometry, IMU velocity, Kalman: 0.05'))
    assert kalman['rms_0.0'] < odometry['rms_0.0']
    # Knowing the bias is no bias leaves only the IMU's noise to drift on between fixes.
    known = next(r for r in rows if r['name'].endswith('known to have no bias'))
    assert known['rms_4.5'] < kalman['rms_4.5']
    # Knowing each wheel's load exactly takes the wheels' error off at sigma 3 cm (seed 0:
    # 5.08 against 5.59 %, 2026-12-20; by the axle force sensor 5.02).
    oracle = next(r for r in rows if r['name'].endswith('(an oracle)'))
    assert oracle['rms_3.0'] < 0.95 * odometry['rms_3.0']
    # The fixes' own 2 cm noise is much of what the estimate adds (seed 0, sigma 3 cm:
    # 3.84 % with exact fixes against 4.46, 2026-12-24).
    exact = next(r for r in rows if r['name'].startswith('planned, + odometry, exact fixes'))
    assert exact['rms_3.0'] < 0.9 * odometry['rms_3.0']


@pytest.mark.e2e  # worker processes
def test_the_fused_covariance_is_honest_on_rough_terrain():
    """
    The normalised error squared of the estimate (/odom's covariance, which Nav2 reads).

    Near 2 for x-y and the body velocity and at most 1 for the yaw where the covariance
    is honest; the earlier noise (0.05 m per sqrt(m), 0.02 rad for the gyro), the gripping
    wheels' drift alone (no ``skid_noise``) and a yaw integrated from the gyro's body z
    rate are the negative controls.
    """
    from asoc_ros.closed_loop import run_many
    from asoc_ros.planning import PlannerConfig
    earlier = (('distance_noise', 0.05), ('gyro_yaw_noise', 0.02))
    variants = {'default': (), 'earlier': earlier, 'grip only': (('skid_noise', 0.0),),
                'body z': (('gyro_vertical', False),)}
    # The graph's follower: how hard it corners sets how far the wheels slip (with its
    # gains of 2026-12-20, 6 and 0.09 s, x-y 1.81 / 2.21 at 3 / 4.5 cm on 2026-12-23).
    configs = [TrialConfig(sigma_cm=sigma, seed=seed,
                           planner_acceleration=PlannerConfig().acceleration, odometry=ov)
               for ov in variants.values() for sigma in (3.0, 4.5) for seed in range(3)]
    results = run_many(configs, 2, False)
    nees = {(name, sigma): np.mean([r.nees for r in results if r.config.odometry == ov
                                    and r.config.sigma_cm == sigma], axis=0)
            for name, ov in variants.items() for sigma in (3.0, 4.5)}
    # Measured 2026-12-24: x-y 2.00 / 1.70, yaw 0.21 / 0.20, velocity 1.64 / 2.11 at 3 /
    # 4.5 cm (on 2026-12-23 with 0.02 m per sqrt(m) and no skid term: x-y 1.54 / 1.84; the
    # slip residual alone as the velocity's: 18.3 / 9.2).
    for sigma in (3.0, 4.5):
        xy, yaw, velocity = nees['default', sigma]
        assert 1.4 < xy < 2.8 and yaw < 1.2 and 0.5 < velocity < 3.0, (sigma, nees)
        assert nees['earlier', sigma][0] < 0.8, nees  # about twice the error's std: 0.51
        assert nees['grip only', sigma][0] > 3.5, nees  # overconfident: 4.38 / 7.83
    assert nees['body z', 4.5][1] > 2.0, nees  # overconfident where the body rocks: 3.34
