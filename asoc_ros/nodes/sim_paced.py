"""The sim node's stepping paced to real time (a mixin of :class:`asoc_ros.nodes.sim.SimNode`)."""

from __future__ import annotations

import time

from asoc_ros.nodes.messages import throttled
from asoc_ros.sim.world import World


class PacedStepping:
    """
    The physics thread of a sim not in lockstep.

    A period of physics, its sensors, then a wait until the next period is due in wall
    time (``real_time_factor``; 0: no wait).

    A sim thread that was held up (the VM descheduled it, another process took its CPU)
    steps on at once to catch up with wall time, but sends only the states still due: one
    whose successor is already due is skipped (``joint_states_skipped``), as 100 Hz
    hardware never sends two samples a millisecond apart.  Sent, a burst of them would ask
    the graph to answer at ten times its rate.

    Uses the node's ``world``, ``watchdog``, ``_lock``, ``_command``, ``_compose``,
    ``_publish`` and ``_stop_off_terrain``.
    """

    def _loop(self) -> None:
        self._pace_reset = True
        self._wall0 = self._sim0 = 0.0
        while self._running:
            if self._paused:
                time.sleep(0.01)
                continue
            with self._lock:
                world = self.world
                if self._announce:
                    # The state the run starts from is sent before the first step, as the
                    # headless trial reads it at t = 0: the first command answers it.
                    self._announce = False
                    outbox = self._compose(world)
                    if outbox is None:
                        return
                else:
                    outbox = self._step(world)
                    if outbox is None:
                        return
                    if outbox is False:
                        continue  # off the terrain: paused
            if outbox and not self._publish(outbox):
                return
            rtf = self.params.real_time_factor
            if rtf > 0.0:
                if self._pace_reset:
                    self._wall0, self._sim0 = time.monotonic(), self.world.time
                    self._pace_reset = False
                # Paced to the *next* step: it happens one period after the state it
                # follows was sent.
                ahead = self._due(self.world.time + self._period, rtf) - time.monotonic()
                if ahead > 0:
                    time.sleep(ahead)
                elif ahead < -0.5:  # cannot keep up: don't try to catch up in a burst
                    self._pace_reset = True

    def _step(self, world: World):
        # Called with the lock held: one period of physics, and its messages when due
        # ([] if not due, False when the robot left the terrain, None when the context is
        # gone).
        # Old in sim time *and* in wall time (asoc_ros/sim/watchdog.py says why).
        if self.watchdog.expired(world.time, time.monotonic()):
            self._command[:] = 0.0  # brake every wheel: command timed out
            self.command_timeouts += 1
            throttled(self, 'warning', f'no wheel command for '
                      f'{self.params.command_timeout} s: braking', 5.0)
        world.step(self._command)
        self._steps += 1
        off = world.off_terrain()
        if off:
            self._stop_off_terrain(off)
            return False
        if self._steps % self._publish_every:
            return []
        if self._stale(world.time):
            self.joint_states_skipped += 1
            throttled(self, 'warning', f'the sim fell behind real time: '
                      f'{self.joint_states_skipped} joint states skipped while it caught up',
                      5.0)
            return []
        return self._compose(world)

    def _due(self, sim_time: float, rtf: float) -> float:
        # The wall time (monotonic) at which the state at sim_time is due.
        return self._wall0 + (sim_time - self._sim0) / rtf

    def _stale(self, sim_time: float) -> bool:
        # Whether the state at sim_time is superseded: its successor is due already.
        rtf = self.params.real_time_factor  # read once: a parameter can change it
        if rtf <= 0.0 or self._pace_reset:
            return False
        return time.monotonic() >= self._due(sim_time + self._publish_every * self._period, rtf)
