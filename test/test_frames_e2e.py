"""
Tier 3: the main job's bag has a /tf that puts the robot's wheel within 2 cm of MuJoCo's.

``bringup --record`` as it comes (issue 10): the paper's sensors, exact absolute position
updates (the paper gives its updates no noise; the sim node's own default is 2 cm per
axis, ours) and the odometry's Kalman IMU velocity (an accelerometer biased as a MEMS
part's, 0.05 m/s^2, the bias learnt from the fixes).  ``map -> odom -> base_link ->
asoc_1_wheel_1`` composed from the recorded /tf against MuJoCo's wheel.  With 2 cm fixes
and the wheels alone the same chain is 4 cm off, the fused estimate's error
(doc/frames.md).  In a module of its own so that no other graph shares the domain or the
two cores with it.
"""
import subprocess

from conftest import sourced_env
import pytest

pytestmark = pytest.mark.e2e


def test_the_main_jobs_bag_puts_the_composed_wheel_within_2_cm(colcon_ws, tmp_path):
    from recorded_frames import compose_wheel
    exe = colcon_ws / 'install' / 'asoc_ros' / 'lib' / 'asoc_ros' / 'bringup'
    bag = tmp_path / 'run1'
    # The main job's square (sigma = 3 cm, seed 0), at half real time beside the recorder
    # as the other recorded runs (test_bringup_e2e says why).
    result = subprocess.run([str(exe), '--record', str(bag), '--out-dir', str(tmp_path),
                             '--rtf', '0.5'],
                            env=sourced_env(colcon_ws), capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'position fix 0.5 Hz, 0 cm std, velocity wheels and IMU (accelerometer bias ' \
        '0.05 m/s^2)' in result.stdout, result.stdout
    frames = compose_wheel(bag)
    print(frames.summary())
    # 1.0-1.2 cm mean in five scratch runs on 2026-12-24 (seeds 0 and 2).
    assert frames.errors.mean() < 0.02, frames.summary()
    assert max(frames.heights) < 0.15, frames.heights
