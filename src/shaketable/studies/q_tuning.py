"""The filters' tuned process-noise scale: data/scenario.toml ``[q_tuning] q0_factor``.

tools/tune_q.py chose it once, on records outside the comparison, for every filter alike
(docs/estimation.md, "Tuning Q"). It is read from that one place so the comparison, campaigns
and single runs cannot drift apart; ``"tuned"`` in a scenario or campaign file names it.
"""

from __future__ import annotations

from functools import cache
from importlib import resources
from typing import Any

from shaketable.errors import ConfigError

TUNED = "tuned"


def q_tuning_table(data: dict[str, Any] | None = None) -> dict[str, Any]:
    """``[q_tuning]`` of ``data`` (a scenario's parsed TOML) or of the packaged scenario."""
    if data is None or "q_tuning" not in data:
        return _packaged_q_tuning()
    return dict(data["q_tuning"])


@cache
def _packaged_q_tuning() -> dict[str, Any]:
    from shaketable.params import read_toml

    with resources.as_file(resources.files("shaketable") / "data" / "scenario.toml") as p:
        return dict(read_toml(p).get("q_tuning", {}))


def tuned_q0_factor(data: dict[str, Any] | None = None) -> float:
    """The tuned scale of default_q(): [q_tuning] q0_factor of data/scenario.toml (tune_q.py)."""
    table = q_tuning_table(data)
    try:
        value = float(table["q0_factor"])
    except (KeyError, TypeError, ValueError):
        raise ConfigError(f"[q_tuning] = {table!r}: expected q0_factor = a positive number "
                          "(tools/tune_q.py's result); fix the scenario file") from None
    if not value > 0:
        raise ConfigError(f"[q_tuning] q0_factor = {value:g}: expected a positive number")
    return value


def resolve_q0_factor(value: Any, where: str, data: dict[str, Any] | None = None) -> float:
    """A q0_factor setting: a positive number, or "tuned" for [q_tuning]'s value."""
    if isinstance(value, str) and value.strip().lower() == TUNED:
        return tuned_q0_factor(data)
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{where} = {value!r}: expected a positive number or \"tuned\" "
                          "(the [q_tuning] value); e.g. 0.1 for the paper's premise") from None
    if not out > 0:
        raise ConfigError(f"{where} = {value!r}: expected a positive factor, e.g. \"tuned\" "
                          "or 0.1")
    return out


def q_label(q0_factor: float) -> str:
    """How a report states the start Q: "3.162 x default_q() (tuned, [q_tuning])"."""
    tag = " (tuned, [q_tuning])" if q0_factor == tuned_q0_factor() else ""
    return f"{q0_factor:g} x default_q(){tag}"
