"""
Throttling of repeated log messages at the cost of a dictionary look-up (no rclpy).

rclpy's ``throttle_duration_sec`` identifies its caller through ``inspect.getframeinfo``
on every call, suppressed or not: about 0.25 ms here.  A flood of bad input (a driver
sending stale stamps at 1 kHz) then costs a quarter of a core in logging alone, so the
nodes decide here whether a message is due and call rclpy only for the ones that are.
"""

from __future__ import annotations

import time
from typing import Callable, Hashable, Optional


class Throttle:
    """
    Lets one message per key through every ``period`` seconds of a steady clock.

    :param clock: Steady seconds (injected in tests).
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self._clock = clock
        self._last: dict[Hashable, list] = {}  # key -> [time admitted, suppressed since]

    def admit(self, key: Hashable, period: float) -> Optional[int]:
        """
        Return None when the message must be suppressed.

        Otherwise the number of messages of this key suppressed since the last one let
        through (0 for the first), so the one logged can say how many it stands for.
        """
        now = self._clock()
        entry = self._last.get(key)
        if entry is not None and now - entry[0] < period:
            entry[1] += 1
            return None
        suppressed = 0 if entry is None else entry[1]
        self._last[key] = [now, 0]
        return suppressed


def with_count(text: str, suppressed: int) -> str:
    """Return the message as logged: with how many like it were not, when any."""
    if not suppressed:
        return text
    return f'{text} ({suppressed} more like this since the last one logged)'
