"""
The emulated motor driver's command timeout: when the sim brakes every wheel (no rclpy).

A motor driver holds its last command for ``command_timeout`` and then brakes.  The sim has
two clocks and the timeout must survive both of its speeds:

* free-running (``real_time_factor`` 0), sim time outruns any controller: a command that
  is a few wall milliseconds old can be seconds old in sim time;
* slower than real time (a loaded machine, a paused-and-resumed sim), a command that is
  fresh in sim time can be seconds old in wall time.

So a command expires only when it is old on **both** clocks.  This is the opposite rule to
the controller's inputs (:class:`asoc_ros.safety.Freshness`, stale on *either* clock): the
controller must never act on an old input, while the driver must not brake a robot whose
controller is keeping up in one of the two senses.  The controller's own watchdog stops
the robot on a stale ``cmd_vel``; this one covers a controller that died.
"""

from __future__ import annotations

from typing import Optional


class CommandWatchdog:
    """
    The arrival times of the last wheel command, on the sim clock and on a steady clock.

    :param timeout: How long a command is held, s (on both clocks).
    """

    def __init__(self, timeout: float) -> None:
        if not timeout > 0.0:
            raise ValueError(f'command_timeout must be > 0, got {timeout}')
        self.timeout = timeout
        self._sim: Optional[float] = None
        self._wall: Optional[float] = None

    @property
    def armed(self) -> bool:
        """Whether a command is being held (False at start, after a brake or a reset)."""
        return self._sim is not None

    def feed(self, sim_now: float, wall_now: float) -> None:
        """Note a good command received now."""
        self._sim, self._wall = sim_now, wall_now

    def disarm(self) -> None:
        """Forget the held command (reset, braked for another reason)."""
        self._sim = self._wall = None

    def expired(self, sim_now: float, wall_now: float) -> bool:
        """
        Whether the held command is now too old on both clocks; if so, disarm.

        True once per expiry: the caller brakes and counts it, and the watchdog stays quiet
        until the next command arrives.
        """
        if self._sim is None or self._wall is None:
            return False
        if sim_now - self._sim > self.timeout and wall_now - self._wall > self.timeout:
            self.disarm()
            return True
        return False
