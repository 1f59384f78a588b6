"""The documented figures' physics: constraints.txt pins it, the tables print it (no rclpy)."""
from pathlib import Path
import re
import sys

from asoc_ros.code_version import physics_versions
import mujoco
import numpy
import pytest
import scipy

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[1]


def pins() -> dict:
    lines = (ROOT / 'constraints.txt').read_text().splitlines()
    return dict(re.fullmatch(r'([A-Za-z0-9_.-]+)==(\S+)', line).groups()
                for line in lines if line and not line.startswith('#'))


def test_constraints_pin_every_package_the_figures_depend_on():
    assert {'mujoco', 'mujoco-core', 'numpy', 'scipy'} <= set(pins())
    assert len({pins()['mujoco'], pins()['mujoco-core']}) == 1


def test_the_tables_name_the_installed_physics():
    text = physics_versions()
    for name, module in (('MuJoCo', mujoco), ('NumPy', numpy), ('SciPy', scipy)):
        assert f'{name} {module.__version__}' in text


def test_a_venv_run_sh_installed_has_the_pinned_physics():
    # run.sh stamps the requirements and constraints it installed into its venv; anywhere
    # else (a full ROS install, a user's own venv) the versions are the user's to choose.
    stamp = Path(sys.prefix) / '.asoc_requirements'
    if not stamp.exists():
        pytest.skip(f'not a run.sh venv ({sys.prefix})')
    installed = {'mujoco': mujoco.__version__, 'numpy': numpy.__version__,
                 'scipy': scipy.__version__}
    assert installed == {k: pins()[k] for k in installed}, (
        'the venv no longer matches constraints.txt: delete it and let run.sh rebuild it')


def test_a_design_result_is_keyed_with_the_physics(monkeypatch):
    from asoc_ros import code_version as versions
    versions.code_version.cache_clear()
    pinned = versions.code_version()
    monkeypatch.setattr(versions, 'physics_versions', lambda: 'MuJoCo 9.9.9, NumPy 0, SciPy 0')
    versions.code_version.cache_clear()
    try:
        assert versions.code_version() != pinned
    finally:
        versions.code_version.cache_clear()
