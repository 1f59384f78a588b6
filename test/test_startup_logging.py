"""
A node's first log call in a callback costs what later ones do (tier 2).

rclpy's logger names each call's caller with ``inspect``, whose first call in a process
looks up the file of every loaded module: 50-100 ms in which a node answered nothing
(asoc_ros/nodes/main.py, ``warm_log_callers``).  Counted, not timed: the module lookups
are ``realpath`` calls.  Each case runs in a fresh interpreter, whose caches are cold.
"""
import subprocess
import sys

import pytest

pytestmark = pytest.mark.node

FIRST_LOG = """
import posixpath, sys
import asoc_ros.nodes.path_follower  # the modules a node's process holds
from asoc_ros.nodes.main import warm_log_callers
import rclpy.logging
if sys.argv[1] == 'warm':
    warm_log_callers()
calls = [0]
realpath = posixpath.realpath
def counted(*args, **kwargs):
    calls[0] += 1
    return realpath(*args, **kwargs)
posixpath.realpath = counted
rclpy.logging.get_logger('first_log').info('following a path')
print(calls[0])
"""


def _lookups(case: str) -> int:
    out = subprocess.run([sys.executable, '-c', FIRST_LOG, case], capture_output=True,
                         text=True, timeout=120, check=True)
    return int(out.stdout.split()[-1])


def test_after_the_warm_up_the_first_log_looks_up_no_module():
    warm, cold = _lookups('warm'), _lookups('cold')
    # Cold, the first log looks up every module's file (hundreds); warm, only rclpy's own
    # few names of its caller.
    assert cold > 200, cold  # else this count could not tell the two apart
    assert warm < 20, warm
