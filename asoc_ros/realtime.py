"""
Real-time scheduling for a process that must answer at 100 Hz beside other work (no rclpy).

A trusted base controller runs its control loop at a real-time priority, so a compiler or
a planner on the same CPUs delays it by a scheduler tick at most: ros2_control's
controller manager asks for SCHED_FIFO (priority 50 by default) and carries on with a
warning when the system refuses.  This does the same for a Python process: call it
before any thread is started (rclpy's DDS threads, the sim's physics thread, the
executor's), and every thread started after it inherits the policy.

It needs ``CAP_SYS_NICE`` or an ``rtprio`` limit (``ulimit -r``, ``/etc/security/
limits.conf``); Linux caps real-time threads at 95 % of each CPU
(``/proc/sys/kernel/sched_rt_runtime_us``), so a runaway loop cannot lock the machine.
"""

from __future__ import annotations

from bisect import bisect_left
from collections import deque
from itertools import accumulate
import os
from typing import Optional


def sched_fifo(priority: int) -> Optional[str]:
    """
    Put the calling thread on SCHED_FIFO at ``priority``; return why not, or None.

    :raises ValueError: for a priority outside the system's SCHED_FIFO range (1-99 on
        Linux): a typo, not something to carry on from.
    """
    if not hasattr(os, 'sched_setscheduler'):
        return 'SCHED_FIFO is not available on this system'
    low, high = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
    if not low <= priority <= high:
        raise ValueError(f'SCHED_FIFO priority must be in [{low}, {high}], got {priority}')
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError:
        return (f'SCHED_FIFO priority {priority} refused: this user has neither CAP_SYS_NICE '
                f'nor an rtprio limit of {priority} (ulimit -r is {_rtprio()})')
    except OSError as exc:
        return f'SCHED_FIFO priority {priority} refused: {exc}'
    return None


def policy() -> str:
    """Return the calling thread's scheduling policy and priority, as ``chrt -p`` names it."""
    names = {getattr(os, n): n for n in ('SCHED_OTHER', 'SCHED_FIFO', 'SCHED_RR',
                                         'SCHED_BATCH', 'SCHED_IDLE') if hasattr(os, n)}
    which = os.sched_getscheduler(0)
    return f'{names.get(which, which)} {os.sched_getparam(0).sched_priority}'


def _rtprio() -> str:
    import resource
    soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
    return 'unlimited' if soft == resource.RLIM_INFINITY else str(soft)


class AnswerLatency:
    """
    How long after each joint state the first wheel command came, in wall time.

    A histogram in 0.1 ms bins up to 1 s (the last bin also holds everything later), so a
    sim running for days keeps a fixed size.  A state that no command followed before the
    next one was sent (a miss in ``answered_in_time``) is answered by the next command
    too, and counts with its whole delay: the tail shows how late the misses were, not
    only that they were late.  States still unanswered after ``max_pending`` more sends
    (the graph stopped answering) are dropped, not counted.
    """

    BIN_S = 1e-4
    BINS = 10_000

    def __init__(self, max_pending: int = 100) -> None:
        self.counts = [0] * self.BINS
        self._pending: deque[float] = deque(maxlen=max_pending)  # the oldest drops out

    def sent(self, now: float) -> None:
        """Note a joint state sent at wall time ``now`` (s, monotonic)."""
        self._pending.append(now)

    def answered(self, now: float) -> None:
        """Note a wheel command that arrived at ``now``: it answers every pending state."""
        last = self.BINS - 1
        for t in self._pending:
            self.counts[min(last, max(0, int((now - t) / self.BIN_S)))] += 1
        self._pending.clear()

    def forget_all_but_last(self) -> None:
        """Drop the pending states but the newest: a graph's first command answers that one."""
        while len(self._pending) > 1:
            self._pending.popleft()

    def percentiles(self, ps, since: Optional[list] = None) -> list[Optional[float]]:
        """
        Return the latencies (ms) below which ``ps`` percent of the answers fell.

        Each is a bin's upper edge (0.1 ms resolution).  ``since``: ``counts`` copied
        earlier, to take only what came after it.  None where nothing was answered.
        """
        counts = self.counts if since is None else [a - b for a, b in
                                                    zip(self.counts, since)]
        cumulative = list(accumulate(counts))
        total = cumulative[-1]
        if total == 0:
            return [None] * len(ps)
        # The first bin whose running count reaches p % of the answers (at least one).
        return [round((bisect_left(cumulative, max(p / 100.0 * total, 1)) + 1)
                      * self.BIN_S * 1e3, 1) for p in ps]
