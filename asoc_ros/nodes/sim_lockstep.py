"""The sim node's stepping in lockstep (a mixin of :class:`asoc_ros.nodes.sim.SimNode`)."""

from __future__ import annotations

from asoc_ros.nodes.messages import throttled
from asoc_ros.sim.lockstep import Action


class LockstepStepping:
    """
    Steps the sim node's world when a command answered, or when the wait timed out.

    Uses the node's ``world``, ``lockstep`` gate, ``_lock``, ``_command`` and ``_send``;
    :mod:`asoc_ros.sim.lockstep` decides, this only acts.
    """

    def _advance(self) -> None:
        # Lockstep, lock held: the command answered the published step; step and say the
        # next one.
        for _ in range(self._publish_every):
            self.world.step(self._command)
            self._steps += 1
            off = self.world.off_terrain()
            if off:
                self._stop_off_terrain(off)
                return
        self._send(self.world)

    def _lockstep_poll(self) -> None:
        with self._lock:
            if self._paused or not self._running:
                return
            action = self.lockstep.poll()
            if action is Action.PUBLISH:
                self._send(self.world)
            elif action is Action.REPUBLISH:
                throttled(self, 'info', 'lockstep: waiting for the first wheel command; '
                          f'step t = {self.world.time:.3f} s said again', 10.0)
                self._send(None)
            elif action is Action.BRAKE:
                throttled(
                    self, 'error',
                    f'lockstep: no wheel command answered step t = {self.world.time:.3f} s '
                    f'within lockstep_timeout = {self.lockstep.timeout} s: braking every '
                    'wheel and stepping on', 5.0)
                self._command[:] = 0.0
                self.command_timeouts += 1
                self._advance()
