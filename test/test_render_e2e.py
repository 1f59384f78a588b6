"""`render --trial`: a headless closed-loop trial drawn offscreen into an MP4 (tier 3)."""
import subprocess
import sys

import imageio.v2 as imageio
import numpy as np
import pytest

pytestmark = pytest.mark.e2e


def test_render_draws_a_headless_trial_of_the_robot_moving(tmp_path):
    video = tmp_path / 'trial.mp4'
    out = subprocess.run([sys.executable, '-m', 'asoc_ros.executables', 'render', '--trial',
                          '--sigma-cm', '1.5', '--seed', '2', '-o', str(video), '--fps', '2',
                          '--max-frames', '12', '--width', '160', '--height', '120'],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    frames = [np.asarray(f, dtype=float) for f in imageio.mimread(video)]
    assert len(frames) == 12 and frames[0].shape == (120, 160, 3)
    # 2 frames per second: from 2 s on, the robot drives the square and the view moves.
    assert min(np.abs(a - b).mean() for a, b in zip(frames[4:-1], frames[5:])) > 1.0
    usage = subprocess.run([sys.executable, '-m', 'asoc_ros.executables', 'render', '-o',
                            str(tmp_path / 'x.mp4')], capture_output=True, text=True,
                           timeout=60)
    assert usage.returncode == 2 and 'give a bag or --trial' in usage.stderr
