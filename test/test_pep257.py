"""Docstrings as ROS 2 packages check them: ament_pep257, the ament convention (linter)."""
from pathlib import Path

from ament_pep257.main import main
import pytest

pytestmark = pytest.mark.unit

REPO = Path(__file__).resolve().parent.parent


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    rc = main(argv=[str(REPO / p) for p in ('asoc_ros', 'test', 'bench', 'setup.py')])
    assert rc == 0, 'Found code style errors / warnings (see the output above)'
