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


def test_answer_latency_counts_each_state_from_its_send_to_the_first_command():
    latency = realtime.AnswerLatency()
    t = 0.0
    for k in range(100):
        latency.sent(t)
        if k != 50:  # state 50 goes unanswered until the command for state 51
            latency.answered(t + 0.00205)
        t += 0.010
    # 99 answers 2.05 ms after their states; state 50's came 12.05 ms after it.
    p50, p98, p100 = latency.percentiles((50, 98, 100))
    assert p50 == p98 == 2.1
    assert p100 == 12.1
    assert sum(latency.counts) == 100


def test_answer_latency_since_a_snapshot_and_its_negative_controls():
    latency = realtime.AnswerLatency(max_pending=3)
    latency.answered(0.5)  # no state sent yet: answers nothing
    assert sum(latency.counts) == 0 and latency.percentiles((50, 99)) == [None, None]
    for t in (1.0, 1.01, 1.02, 1.03, 1.04):  # five sends, only the last three kept
        latency.sent(t)
    snapshot = list(latency.counts)
    latency.answered(1.04535)
    assert sum(latency.counts) == 3
    assert latency.percentiles((100,), since=snapshot) == [25.4]
    latency.sent(2.0)
    latency.answered(5.0)  # later than the histogram reaches: its last bin
    assert latency.percentiles((100,)) == [1000.0]


def test_a_graphs_first_command_answers_only_the_newest_state():
    # Before the graph's first command its processes may still be discovering one another:
    # those states are said apart, and only the newest is the first command's to answer.
    latency = realtime.AnswerLatency()
    for t in (1.0, 1.01, 1.02):
        latency.sent(t)
    latency.forget_all_but_last()
    latency.answered(1.023)
    assert sum(latency.counts) == 1 and latency.percentiles((100,)) == [3.0]
    latency.forget_all_but_last()  # nothing pending: nothing to forget
    latency.sent(1.03)
    latency.sent(1.04)
    latency.answered(1.045)  # without forgetting, both states count
    assert sum(latency.counts) == 3 and latency.percentiles((100,)) == [15.0]
