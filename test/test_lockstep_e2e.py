"""
Tier 3: the installed `bringup --lockstep` is deterministic and is the headless trial.

In a module of its own so that no other graph shares the domain or the two cores with it.
"""
import json
import subprocess

from asoc_ros.closed_loop import run_trial
from asoc_ros.nodes.bringup_options import parse_args, trial_config
from conftest import sourced_env
import pytest

pytestmark = pytest.mark.e2e

SIGMA_CM, SEED = 3.0, 0


def options(*extra, sigma_cm=SIGMA_CM, seed=SEED) -> list:
    return ['--lockstep', '--sigma-cm', str(sigma_cm), '--seed', str(seed), *extra]


def headless(argv):
    """Return the metrics of the headless trial bringup's options ``argv`` say it is."""
    return run_trial(trial_config(parse_args(argv)[0])).metrics


def lockstep_run(colcon_ws, out, argv) -> dict:
    exe = colcon_ws / 'install' / 'asoc_ros' / 'lib' / 'asoc_ros' / 'bringup'
    result = subprocess.run([str(exe), '--out-dir', str(out), *argv],
                            env=sourced_env(colcon_ws), capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'lockstep: no wheel command' not in result.stderr  # never braked on a timeout
    return {**json.loads(result.stdout.strip().splitlines()[-1]), 'stderr': result.stderr}


def test_lockstep_bringup_repeats_itself_and_the_headless_trial(colcon_ws, tmp_path):
    first = lockstep_run(colcon_ws, tmp_path / 'a', options())
    second = lockstep_run(colcon_ws, tmp_path / 'b', options())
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
    # The defaults are the paper's sensors: exact fixes, the Kalman IMU velocity.
    trial = headless(options())
    assert first['rms_pct_body'] == trial.rms_pct_body, (first, trial.rms_pct_body)
    assert first['contour_rms_pct_body'] == trial.contour_rms_pct_body


def test_lockstep_with_the_wheels_and_2_cm_fixes_is_the_headless_trial_with_them(
        colcon_ws, tmp_path):
    """The sim's own fixes and the odometry's own default: the wheels alone."""
    argv = options('--no-accelerometer', '--fix-noise', '0.02')
    # A --ros-args parameter bringup's options set is theirs, and bringup says so: a
    # controller on its timer would not be lockstep's (nor the trial's) controller.
    run = lockstep_run(colcon_ws, tmp_path / 'wheels', [
        *argv, '--ros-args', '-p', 'controller:trigger:=timer'])
    trial, paper = headless(argv), headless(options())
    assert run['rms_pct_body'] == trial.rms_pct_body, (run, trial.rms_pct_body)
    assert trial.rms_pct_body != paper.rms_pct_body  # the options act
    said = [line for line in run['stderr'].splitlines() if '--ros-args gave' in line]
    assert said == ["bringup: controller: trigger is 'cmd_vel', as bringup's options set it; "
                    "--ros-args gave 'timer', not used"], run['stderr']


def test_lockstep_refuses_a_terrain_edge_as_the_headless_trial_does(colcon_ws, tmp_path):
    """
    At sigma 4.5 cm, seed 1, a wheel on a terrain edge reports gamma 61 deg at 0.8 s.

    The nodes refuse that terrain_inclination message (beyond max_tilt, 60 deg) and keep
    the last one; the trial must do the same to compute the same numbers.
    """
    argv = options(sigma_cm=4.5, seed=1)
    run = lockstep_run(colcon_ws, tmp_path / 'edge', argv)
    trial = headless(argv)
    assert run['rms_pct_body'] == trial.rms_pct_body, (run, trial.rms_pct_body)
