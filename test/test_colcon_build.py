"""
The package builds with colcon as on a Jazzy install; `ros2 run` finds every executable.

`ros2 run asoc_ros EXE` runs install/asoc_ros/lib/asoc_ros/EXE.
"""
import json
import os
from pathlib import Path
import subprocess
import sys

import pytest

pytestmark = pytest.mark.e2e

REPO = Path(__file__).resolve().parent.parent


def console_scripts():
    from asoc_ros.executables import CONSOLE_SCRIPTS
    return CONSOLE_SCRIPTS


@pytest.fixture(scope='module')
def workspace(colcon_ws):
    return colcon_ws


def run_sourced(ws, command, cwd):
    """Run `command` after `source install/setup.bash`, as a Jazzy user's shell would."""
    env = {k: v for k, v in os.environ.items() if k not in ('PYTHONPATH',)}
    script = f'source {ws}/install/setup.bash && {command}'
    return subprocess.run(['bash', '-c', script], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120)


def test_every_console_script_is_installed_where_ros2_run_looks(workspace):
    scripts = console_scripts()
    assert 'isotropy' in scripts
    lib = workspace / 'install' / 'asoc_ros' / 'lib' / 'asoc_ros'
    for exe in scripts:
        assert (lib / exe).is_file(), f'{exe} missing from {lib}'
        assert os.access(lib / exe, os.X_OK)
    share = workspace / 'install' / 'asoc_ros' / 'share'
    assert (share / 'asoc_ros' / 'package.xml').is_file()
    assert (share / 'asoc_ros' / 'config' / 'robot.yaml').is_file()
    assert (share / 'ament_index' / 'resource_index' / 'packages' / 'asoc_ros').is_file()
    assert (share / 'asoc_ros' / 'urdf' / 'asoc_robot.urdf').read_text() == \
        (REPO / 'urdf' / 'asoc_robot.urdf').read_text()
    # The workspace builds asoc_ros alone: interfaces/tf2_msgs is never built or shadowed.
    assert not (workspace / 'install' / 'tf2_msgs').exists()


def test_colcon_sees_only_asoc_ros_in_the_repository():
    result = subprocess.run([sys.executable, '-m', 'colcon', 'list', '--names-only'],
                            cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ['asoc_ros']


def test_installed_isotropy_runs(workspace, tmp_path):
    exe = workspace / 'install' / 'asoc_ros' / 'lib' / 'asoc_ros' / 'isotropy'
    result = run_sourced(workspace, f'{exe} --help', tmp_path)
    assert result.returncode == 0, result.stderr
    assert '--json' in result.stdout
    # Run from an unrelated folder: the robot description must come from the install
    # (ament index), not from the source tree.
    result = run_sourced(workspace, f'{exe} --json --samples 200', tmp_path)
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)
    assert rows[0] == {'terrain_deg_max': 0.0, 'max_isotropy': 1.0, 'optimum_ratio': 2.0}


def test_run_sh_runs_every_executable_from_the_one_list():
    """`./run.sh run EXE` and setup.py read the same list; every entry resolves."""
    from asoc_ros.executables import entry_point
    for exe in console_scripts():
        assert callable(entry_point(exe)), exe
    result = subprocess.run(['bash', str(REPO / 'run.sh'), 'run', 'isotropy', '--help'],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and '--json' in result.stdout, result.stderr
    result = subprocess.run(['bash', str(REPO / 'run.sh'), 'run', 'no_such_exe'],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 2 and 'unknown executable' in result.stderr
