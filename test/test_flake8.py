"""Code style as ROS 2 packages check it: ament_flake8 with its configuration (linter)."""
from importlib import metadata
from pathlib import Path

from ament_flake8.main import main_with_errors
import pytest

pytestmark = pytest.mark.unit

REPO = Path(__file__).resolve().parent.parent
CHECKED = ('asoc_ros', 'test', 'bench', 'setup.py')
# ament_lint's rosdep keys for flake8; without a plugin its checks are silently skipped,
# so a missing one must fail here rather than pass unchecked.
PLUGINS = ('flake8-blind-except', 'flake8-builtins', 'flake8-class-newline',
           'flake8-comprehensions', 'flake8-deprecated', 'flake8-docstrings',
           'flake8-import-order', 'flake8-quotes')


@pytest.mark.linter
@pytest.mark.flake8
def test_flake8_plugins_are_installed():
    missing = []
    for name in PLUGINS:
        try:
            metadata.version(name)
        except metadata.PackageNotFoundError:
            missing.append(name)
    assert not missing, f'flake8 plugins missing (pip install -r requirements.txt): {missing}'


@pytest.mark.linter
@pytest.mark.flake8
def test_flake8():
    rc, errors = main_with_errors(argv=[str(REPO / p) for p in CHECKED])
    assert rc == 0, f'Found {len(errors)} code style errors / warnings:\n' + '\n'.join(errors)
