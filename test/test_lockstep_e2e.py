"""
Tier 3: the installed `bringup --lockstep` is deterministic and is the headless trial.

In a module of its own so that no other graph shares the domain or the two cores with it.
"""
import json
import subprocess

from asoc_ros.closed_loop import run_trial, TrialConfig
from asoc_ros.planning import PlannerConfig
from conftest import sourced_env
import pytest

pytestmark = pytest.mark.e2e

SIGMA_CM, SEED = 3.0, 0


def lockstep_run(colcon_ws, out, *options, sigma_cm=SIGMA_CM, seed=SEED) -> dict:
    exe = colcon_ws / 'install' / 'asoc_ros' / 'lib' / 'asoc_ros' / 'bringup'
    result = subprocess.run([str(exe), '--lockstep', '--sigma-cm', str(sigma_cm), '--seed',
                             str(seed), '--out-dir', str(out), *options],
                            env=sourced_env(colcon_ws), capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'lockstep: no wheel command' not in result.stderr  # never braked on a timeout
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_lockstep_bringup_repeats_itself_and_the_headless_trial(colcon_ws, tmp_path):
    first = lockstep_run(colcon_ws, tmp_path / 'a')
    second = lockstep_run(colcon_ws, tmp_path / 'b')
    # The same seed, the same run: every digit (a graph paced by the scheduler differs
    # from run to run by several percent); every joint state answered (the count is read
    # while the graph runs on: one step either way).
    assert first['rms_pct_body'] == second['rms_pct_body']
    assert first['contour_rms_pct_body'] == second['contour_rms_pct_body']
    assert first['answered_pct'] >= 99.9 and second['answered_pct'] >= 99.9
    # How long the graph took to answer (wall time, so not the same twice): recorded.
    assert 0.0 < first['answer_ms_p50'] <= first['answer_ms_p99'] < 1000.0, first
    # The path's CPU, every thread's (what bench tf compares): a lockstep graph never waits
    # on a clock, so it keeps about one core busy (4.04 s of CPU in 4.05 s, 2026-12-24);
    # the main thread alone, which sleeps, would count next to nothing.
    assert 0.5 * first['wall_s'] < first['cpu_s'] < 2.1 * first['wall_s'], first
    # The same configuration headless: the same seeds, the same nodes' cores, the same
    # rounding of stamps and headings on the wire: the same numbers to the last digit.
    headless = run_trial(TrialConfig(sigma_cm=SIGMA_CM, seed=SEED,
                                     planner_acceleration=PlannerConfig().acceleration))
    assert first['rms_pct_body'] == headless.metrics.rms_pct_body, \
        (first, headless.metrics.rms_pct_body)
    assert first['contour_rms_pct_body'] == headless.metrics.contour_rms_pct_body


def test_lockstep_with_the_imu_velocity_is_the_headless_trial_with_it(colcon_ws, tmp_path):
    """``--accelerometer 0.05``: the sim's biased accelerometer, the odometry's Kalman filter."""
    from asoc_ros.ablation import KALMAN
    run = lockstep_run(colcon_ws, tmp_path / 'imu', '--accelerometer', '0.05')
    headless = run_trial(TrialConfig(sigma_cm=SIGMA_CM, seed=SEED, odometry=KALMAN,
                                     accel_bias=0.05,
                                     planner_acceleration=PlannerConfig().acceleration))
    wheels = run_trial(TrialConfig(sigma_cm=SIGMA_CM, seed=SEED,
                                   planner_acceleration=PlannerConfig().acceleration))
    assert run['rms_pct_body'] == headless.metrics.rms_pct_body, \
        (run, headless.metrics.rms_pct_body)
    assert headless.metrics.rms_pct_body != wheels.metrics.rms_pct_body  # the option acts


def test_lockstep_refuses_a_terrain_edge_as_the_headless_trial_does(colcon_ws, tmp_path):
    """
    At sigma 4.5 cm, seed 1, a wheel on a terrain edge reports gamma 61 deg at 0.8 s.

    The nodes refuse that terrain_inclination message (beyond max_tilt, 60 deg) and keep
    the last one; the trial must do the same to compute the same numbers.
    """
    run = lockstep_run(colcon_ws, tmp_path / 'edge', sigma_cm=4.5, seed=1)
    headless = run_trial(TrialConfig(sigma_cm=4.5, seed=1,
                                     planner_acceleration=PlannerConfig().acceleration))
    assert run['rms_pct_body'] == headless.metrics.rms_pct_body, \
        (run, headless.metrics.rms_pct_body)
