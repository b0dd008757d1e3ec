"""Tables that point: the best value of a column in bold, a mark where the paired interval
against the baseline excludes 0."""

from __future__ import annotations

import math
from typing import Any

# After a value whose paired 95 % interval against the baseline excludes 0.
RESOLVED_MARK = "†"
LEGEND = (f"Bold: the best in its column; {RESOLVED_MARK}: the paired 95 % interval against "
          "{baseline} excludes 0.")


def best_of(values: dict[str, Any], better: str) -> set[str]:
    """The names holding the best finite value: ``better`` is "lower", "higher" or "one"
    (a ratio whose ideal is 1)."""
    finite = {k: float(v) for k, v in values.items()
              if isinstance(v, (int, float)) and math.isfinite(v)}
    if len(finite) < 2:
        return set()
    score = {"lower": lambda v: v, "higher": lambda v: -v,
             "one": lambda v: abs(v - 1.0)}[better]
    top = min(score(v) for v in finite.values())
    return {k for k, v in finite.items() if score(v) == top}


def point(text: str, best: bool, resolved: bool) -> str:
    """``text`` in bold when best, with the mark when resolved against the baseline."""
    if text == "n/a":
        return text
    return (f"**{text}**" if best else text) + (RESOLVED_MARK if resolved else "")


def resolved_against(runs, key: str, configs: list[str], baseline: str | None,
                     lower_is_better: bool = True) -> set[str]:
    """The configurations whose paired interval against ``baseline`` on ``key`` excludes 0."""
    from shaketable.metrics.statistics import compare_pair

    if runs is None or baseline is None or key not in getattr(runs, "columns", ()):
        return set()
    present = set(runs["config"])
    if baseline not in present:
        return set()
    return {c for c in configs if c != baseline and c in present
            and compare_pair(runs, key, c, baseline,
                             lower_is_better=lower_is_better).interval.resolved}
