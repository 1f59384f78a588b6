"""
When a node takes its joint state: with the other inputs of its stamp (no rclpy here).

A real-time sim, like a ros2_control loop, stamps its IMU sample and axle wrenches as its
joint states but publishes ``/joint_states`` first, for the controller's latency.  A node
triggered by joint states that computed at once would take the previous step's IMU and
wrenches: the odometry's Kalman IMU velocity then tracked 14.6 % RMS live against 3.3 %
headless, and the force-sensor terrain estimate cost 1.3-4.2 % (2026-12-24).  The
headless trial, and the graph in lockstep (where the sim publishes its joint states
last), take each joint state with the inputs of its stamp; :class:`PairedTrigger` makes
the real-time graph do the same.
"""

from __future__ import annotations

from typing import Any, Callable, Optional, Sequence


class PairedTrigger:
    """
    Computes each trigger (a joint state) once the inputs stamped as it have come.

    The inputs are *in step* when each one's last two stamps are the last two triggers'
    (at the start, its one stamp the one trigger's): a trigger is then held until every
    input has come with its stamp, or until the next trigger (an input lost or stopped:
    the latest samples then).  Inputs not in step (a dead IMU, one at another rate) are
    never waited for: one stamped as every other joint state matches the previous
    trigger every other time, and would hold each of those a whole period.  A held
    computation tells the node's input journal (:meth:`InputJournal.defer` /
    ``computed``), so a replay gives the node its trigger after the inputs it waited for.

    :param inputs: The inputs' names.
    :param compute: ``compute(msg, stamp)``: the node's computation on a trigger.
    :param journal: The node's input journal (anything with ``defer()`` and ``computed()``).
    """

    def __init__(self, inputs: Sequence[str], compute: Callable[[Any, float], None],
                 journal) -> None:
        # Per input, and for the triggers: the last two distinct stamps (before, last).
        self._stamps: dict[str, tuple] = dict.fromkeys(inputs, (None, None))
        self._triggers: tuple = (None, None)
        self._compute = compute
        self._journal = journal
        self.held: Optional[tuple] = None  # (msg, stamp) waiting for its inputs

    def arrived(self, name: str, stamp: float) -> None:
        """Take an input's stamp; compute the held trigger if it completes it."""
        last = self._stamps[name][1]
        if stamp != last:
            self._stamps[name] = (last, stamp)
        if self.held is not None and all(s is not None and s >= self.held[1]
                                         for _, s in self._stamps.values()):
            self._release()

    def trigger(self, msg, stamp: float) -> None:
        """Take a trigger: compute it now, or hold it until its inputs have come."""
        if self.held is not None:  # its inputs never came: computed on the latest ones
            self._release()
        history = self._triggers
        if stamp != history[1]:  # a lockstep sim repeats its first joint state
            self._triggers = (history[1], stamp)
        if history[1] is not None and history[1] < stamp \
                and all(s == history for s in self._stamps.values()):
            self.held = (msg, stamp)
            self._journal.defer()
            return
        self._compute(msg, stamp)

    def _release(self) -> None:
        (msg, stamp), self.held = self.held, None
        self._compute(msg, stamp)
        self._journal.computed()
