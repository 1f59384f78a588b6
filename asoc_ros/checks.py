"""Field checks shared by the core's frozen config dataclasses (pure, no rclpy)."""

from __future__ import annotations

import math
from typing import Sequence


def check_numbers(config, positive: Sequence[str] = (), nonnegative: Sequence[str] = (),
                  finite: Sequence[str] = (), prefix: str = '') -> None:
    """
    Check numeric fields of a config object.

    :param config: The object (a dataclass, usually from its ``__post_init__``).
    :param positive: Fields that must be finite and > 0.
    :param nonnegative: Fields that must be finite and >= 0.
    :param finite: Fields that must be finite, of either sign.
    :param prefix: Put before the field name in the message (``'terrain '``).

    :raises ValueError: naming the first field that is not a real number (a bool is not one),
        not finite, or of the wrong sign.
    """
    for name in (*positive, *nonnegative, *finite):
        value = getattr(config, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            raise ValueError(f'{prefix}{name} must be a finite number, got {value!r}')
        if name in positive and value <= 0.0:
            raise ValueError(f'{prefix}{name} must be > 0, got {value!r}')
        if name in nonnegative and value < 0.0:
            raise ValueError(f'{prefix}{name} must be >= 0, got {value!r}')
