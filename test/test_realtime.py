"""Real-time scheduling of a process (tier 1: no rclpy)."""
import os
import subprocess
import sys

from asoc_ros import realtime
import pytest

pytestmark = pytest.mark.unit


def test_a_refusal_is_said_and_the_process_carries_on(monkeypatch):
    def refuse(*_):
        raise PermissionError(1, 'Operation not permitted')
    monkeypatch.setattr(os, 'sched_setscheduler', refuse)
    why = realtime.sched_fifo(50)
    assert 'refused' in why and 'CAP_SYS_NICE' in why and 'ulimit -r' in why


@pytest.mark.parametrize('priority', [0, 100, -1])
def test_a_priority_outside_the_range_is_an_error(priority):
    with pytest.raises(ValueError, match='SCHED_FIFO priority must be in'):
        realtime.sched_fifo(priority)


def test_a_granted_policy_holds_for_the_threads_started_after_it():
    # In a process of its own: the test process keeps its own policy.
    code = ('import threading; from asoc_ros import realtime; why = realtime.sched_fifo(10); '
            'seen = []; t = threading.Thread(target=lambda: seen.append(realtime.policy())); '
            't.start(); t.join(); print(why); print(realtime.policy()); print(seen[0])')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=60, check=True).stdout.splitlines()
    if out[0] == 'None':  # granted (root, CAP_SYS_NICE or an rtprio limit)
        assert out[1:] == ['SCHED_FIFO 10', 'SCHED_FIFO 10']
    else:  # refused: said, and nothing changed
        assert 'refused' in out[0] and out[1:] == ['SCHED_OTHER 0', 'SCHED_OTHER 0']
