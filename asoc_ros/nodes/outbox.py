"""
Publishing from a thread of its own, so that a blocked publish blocks nobody else.

A DDS write can block: Fast DDS's shared-memory transport waits out a port health check
(1 s by default, sometimes several in a row) when a subscriber's process died with its
port full.  A hardware driver's control loop must not wait on that, so the sim's physics
hands each step's messages to an :class:`Outbox` and steps on.
"""

from __future__ import annotations

import collections
import threading
import time
from typing import Callable, Optional, Sequence


class Outbox:
    """
    Publish batches of ``(publisher, message)`` in order, from a daemon thread.

    At most ``depth`` batches wait; a newer one pushes out the oldest (counted in
    ``dropped``), so after a blocked publish the subscribers get the newest step, not a
    backlog of stale ones.

    :param depth: Unsent batches kept (>= 1).  A few steps absorb a descheduled thread.
    :param on_error: Called with the exception when a publish raises; returns False to
        end the thread (the context is gone), True to go on.
    :param on_stall: Called (from the outbox thread) once a blocked publish returns,
        with how long it blocked (s) and how many batches were dropped meanwhile.
    :param stall_after: A publish longer than this (s) counts as a stall.
    """

    def __init__(self, depth: int = 5, on_error: Optional[Callable[[Exception], bool]] = None,
                 on_stall: Optional[Callable[[float, int], None]] = None,
                 stall_after: float = 0.1, name: str = 'outbox') -> None:
        if depth < 1:
            raise ValueError(f'depth must be >= 1, got {depth}')
        self._queue: collections.deque = collections.deque(maxlen=depth)
        self._cond = threading.Condition()
        self._running = True
        self._on_error = on_error or (lambda exc: True)
        self._on_stall = on_stall or (lambda seconds, dropped: None)
        self._stall_after = stall_after
        self.published = 0  # batches sent
        self.dropped = 0    # batches pushed out unsent
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def put(self, batch: Sequence[tuple], wait: bool = False) -> None:
        """
        Queue one batch.

        :param wait: Wait for room instead of pushing out the oldest batch: for a sim
            that runs as fast as it can, where every step's sensors should go out and
            time only moves when the physics does.
        """
        with self._cond:
            while wait and self._running and len(self._queue) == self._queue.maxlen:
                self._cond.wait()
            if len(self._queue) == self._queue.maxlen:
                self.dropped += 1
            self._queue.append(batch)
            self._cond.notify_all()

    @property
    def alive(self) -> bool:
        """Whether the thread still publishes (False once the context went away)."""
        return self._thread.is_alive()

    def close(self, timeout: float = 2.0) -> None:
        """Stop after the batch being published (unsent ones are dropped)."""
        with self._cond:
            self._running = False
            self._cond.notify_all()
        self._thread.join(timeout)

    def _run(self) -> None:
        while True:
            with self._cond:
                while self._running and not self._queue:
                    self._cond.wait()
                if not self._running:
                    return
                batch = self._queue.popleft()
                dropped_before = self.dropped
                self._cond.notify_all()  # room for a waiting put
            started = time.monotonic()
            try:
                for pub, msg in batch:
                    pub.publish(msg)
            except Exception as exc:  # noqa: BLE001 - a publisher error must not end it
                if not self._on_error(exc):
                    return
            self.published += 1
            took = time.monotonic() - started
            if took > self._stall_after:
                self._on_stall(took, self.dropped - dropped_before)
