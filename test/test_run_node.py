"""
Tier 2: the executables' main (run_node) leaves a process whose teardown hangs.

Fast DDS 2.14's participant teardown was seen to deadlock once (doc/sim.md); a driver
that never exits cannot be restarted, so run_node gives the teardown a deadline.
"""
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

pytestmark = pytest.mark.node

NODE = textwrap.dedent("""
    import sys, threading
    from asoc_ros.nodes.main import run_node
    from rclpy.node import Node

    class Stuck(Node):
        def __init__(self):
            super().__init__('stuck')
            print('spinning', flush=True)

        def destroy_node(self):
            threading.Event().wait(float(sys.argv[1]))  # a teardown that does not end
            return super().destroy_node()

    sys.exit(run_node(Stuck, teardown_timeout=1.0))
""")


def stopped(hang_s: float) -> tuple[int, str, float]:
    """Start the node, wait until it spins, SIGINT it; return (status, stderr, seconds)."""
    proc = subprocess.Popen([sys.executable, '-c', NODE, str(hang_s)], env=dict(os.environ),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == 'spinning'
        start = time.monotonic()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        return proc.returncode, err, time.monotonic() - start
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_a_hung_teardown_is_logged_and_the_process_exits():
    status, err, seconds = stopped(hang_s=600.0)
    assert status == 1, err
    assert 'node teardown still running after 1 s' in err
    assert seconds < 30.0  # the deadline, not the 600 s hang


def test_a_teardown_within_the_deadline_exits_cleanly():
    status, err, _ = stopped(hang_s=0.0)
    assert status == 0, err
    assert 'teardown still running' not in err


def test_start_up_objects_are_frozen_out_of_full_collections():
    """What exists at start is frozen; what comes later is still collected."""
    import gc
    import weakref
    from asoc_ros.nodes.main import freeze_startup_objects

    class Cycle:
        pass
    try:
        assert len(gc.get_objects(generation=2)) > 1000  # pytest, rclpy, numpy ...
        assert freeze_startup_objects() > 1000
        assert len(gc.get_objects(generation=2)) < 100  # what a full collection walks
        a, b = Cycle(), Cycle()
        a.other, b.other = b, a  # a cycle made after start-up
        gone = weakref.ref(a)
        del a, b
        gc.collect()
        assert gone() is None
    finally:
        gc.unfreeze()  # the rest of the test session as it was
