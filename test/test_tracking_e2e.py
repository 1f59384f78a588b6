"""The planned follower against the paper's, headless on rough terrain (tier 3: slow)."""
from asoc_ros.closed_loop import run_trial, TrialConfig
import pytest

pytestmark = pytest.mark.e2e


@pytest.mark.parametrize('seed', [0, 1])
def test_planning_with_the_limits_beats_the_instant_corner_reference(seed):
    paper = run_trial(TrialConfig(sigma_cm=3.0, seed=seed))
    planned = run_trial(TrialConfig(sigma_cm=3.0, seed=seed, planner_acceleration=5.0))
    print(f'seed {seed}: paper follower {paper.metrics.rms_pct_body:.2f} %, planned '
          f'{planned.metrics.rms_pct_body:.2f} % RMS of the body')
    # Same terrain, noise and fixes: only the reference and its follower differ.  Seed 0:
    # 5.71 against 6.61 % (2026-12-20; 6.13 against 7.29 before the odometry weighed each
    # wheel by its drive torque, which took more off the paper's follower's skids); with
    # perfect state the two are 4.21 and 4.59.
    assert planned.metrics.rms_pct_body < 0.9 * paper.metrics.rms_pct_body
    assert planned.metrics.contour_rms_pct_body < paper.metrics.contour_rms_pct_body
