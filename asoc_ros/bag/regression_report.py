"""
What an offline replay (:mod:`asoc_ros.bag.regression`) found.

Per topic, recorded against reproduced, and the report ``regress`` prints.
"""

from __future__ import annotations

import dataclasses


def numeric_values(msg) -> list[float]:
    """Every number in a message, fields in definition order, recursively (strings skipped)."""
    out: list[float] = []
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        if hasattr(value, 'get_fields_and_field_types'):
            out.extend(numeric_values(value))
        elif isinstance(value, (bool, int, float)):
            out.append(float(value))
        elif isinstance(value, (str, bytes)):
            continue
        else:
            items = list(value)
            if items and hasattr(items[0], 'get_fields_and_field_types'):
                for item in items:
                    out.extend(numeric_values(item))
            elif items and not isinstance(items[0], str):
                out.extend(float(x) for x in items)
    return out


@dataclasses.dataclass
class TopicResult:
    """
    One output topic: recorded vs reproduced, message by message in publish order.

    :ivar topic: Topic name.
    :ivar recorded: Messages in the bag.
    :ivar reproduced: Messages the replayed node published.
    :ivar identical: Pairs whose serialized bytes are equal.
    :ivar max_abs_diff: Largest difference of any number in any compared pair (inf when a
        pair differs in shape).
    """

    topic: str
    recorded: int
    reproduced: int
    identical: int
    max_abs_diff: float

    def ok(self, tolerance: float) -> bool:
        return self.recorded == self.reproduced > 0 and self.max_abs_diff <= tolerance


@dataclasses.dataclass
class RegressionReport:
    """What an offline replay found."""

    mode: str
    results: list[TopicResult]
    notes: list[str]
    #: Computations (journal entries) replayed per node.
    computations: dict[str, int] = dataclasses.field(default_factory=dict)

    def ok(self, tolerance: float = 1e-9) -> bool:
        return bool(self.results) and all(r.ok(tolerance) for r in self.results)

    def result(self, topic: str) -> TopicResult:
        return next(r for r in self.results if r.topic == topic)

    def summary(self, tolerance: float = 1e-9) -> str:
        lines = [f'offline replay ({self.mode}):']
        for r in self.results:
            lines.append(f'  {r.topic}: {r.reproduced} reproduced / {r.recorded} recorded, '
                         f'{r.identical} bit-identical, max |diff| {r.max_abs_diff:.3g}'
                         f'{"" if r.ok(tolerance) else "  MISMATCH"}')
        lines.extend(f'  {name}: {count} computations replayed'
                     for name, count in self.computations.items())
        lines.extend(f'  note: {n}' for n in self.notes)
        lines.append(f'  {"reproduced" if self.ok(tolerance) else "NOT reproduced"} '
                     f'(tolerance {tolerance:g})')
        return '\n'.join(lines)
