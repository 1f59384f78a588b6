"""
The sim's side of lockstep: when to step, when to wait, when to give up (no rclpy).

In lockstep the sim publishes the sensors of step k and steps to k+1 only once a wheel
command has answered them, like Gazebo's lockstep with its controllers.  The graph then
runs as fast as its nodes answer, and in one process (one executor: every message of a
step is delivered before the next callback runs) the run is a function of the seeds
alone.  The gate holds the decisions; the sim node does the stepping and publishing.
"""

from __future__ import annotations

import enum
import time
from typing import Callable, Optional


class Action(enum.Enum):
    """What the sim should do now, from :meth:`LockstepGate.poll`."""

    WAIT = 'wait'            # the command for the published step may still come
    PUBLISH = 'publish'      # nothing published for this step yet (start, reset)
    REPUBLISH = 'republish'  # no command ever: say the same step again (late subscribers)
    BRAKE = 'brake'          # the answer is overdue: brake every wheel and step on


class LockstepGate:
    """
    Which step has been published, and whether a command has answered it.

    :param timeout: Wall time a published step waits for its command, s.
    :param clock: The wall clock (injected for tests).
    """

    def __init__(self, timeout: float, clock: Callable[[], float] = time.monotonic) -> None:
        if not timeout > 0.0:
            raise ValueError(f'lockstep timeout must be > 0, got {timeout}')
        self.timeout = timeout
        self._clock = clock
        self._published_at: Optional[float] = None  # None: the step is not out yet
        self._answered = False
        self.commanded = False  # a command has ever arrived (the graph is up)
        self.timeouts = 0

    @property
    def awaiting(self) -> bool:
        """Return True while a published step waits for its command."""
        return self._published_at is not None and not self._answered

    def published(self) -> None:
        """Note that a new step's sensors are out: wait for the command that answers them."""
        self._published_at = self._clock()
        self._answered = False

    def command(self) -> bool:
        """Note a wheel command; return True when it answers the waiting step (step now)."""
        self.commanded = True
        if not self.awaiting:
            return False  # early, or a second answer: stored, but it steps nothing
        self._answered = True
        return True

    def poll(self) -> Action:
        """Return what to do when no command came (called on a steady timer)."""
        if self._published_at is None:
            return Action.PUBLISH
        if self._answered or self._clock() - self._published_at < self.timeout:
            return Action.WAIT
        if not self.commanded:
            self._published_at = self._clock()
            return Action.REPUBLISH
        self._answered = True
        self.timeouts += 1
        return Action.BRAKE

    def restart(self) -> None:
        """Forget the published step (after a reset the sim publishes its new start)."""
        self._published_at = None
        self._answered = False

    def resume(self) -> None:
        """Start the wait again (after a pause, which is not the graph's delay)."""
        if self._published_at is not None:
            self._published_at = self._clock()
