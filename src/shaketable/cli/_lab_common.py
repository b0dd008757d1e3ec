"""Options shared by ``identify`` and ``iterate``: parsing lists and the runner's extra keywords."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from shaketable.errors import ConfigError

# What a previous results folder of each command holds (experiment/folders.py): anything else
# in an existing folder is the user's, and the folder is refused rather than replaced.
IDENTIFY_FILES = frozenset({"frf.h5", "frf.csv", "frf.png", "identify.json", "tvc.toml"})
ITERATE_FILES = frozenset({"identify", "drive_L*_*.h5", "achieved_L*_*.h5", "convergence.png",
                           "iterate.json"})


def parse_floats(option: str, text: str, count: int | None = None) -> tuple[float, ...]:
    """'0.5,100' -> (0.5, 100.0); a malformed list is an error naming the option."""
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        values = ()
    if not values or (count is not None and len(values) != count):
        want = f"{count} comma-separated numbers" if count else "comma-separated numbers"
        raise ConfigError(f"{option} {text!r}: expected {want}; give e.g. "
                          f"{'0.5,100' if count == 2 else '0.25,0.5,1.0'}")
    return values


def runner_options(twin: str | None, plant_seed: int | None = None) -> dict[str, Any]:
    """Extra simulate() keywords: ``twin`` only where the runner has it (lab.twin)."""
    from shaketable.lab.twin import twin_options

    if plant_seed is not None and twin == "ideal":
        raise ConfigError("--plant-seed draws the realistic twin's plant; the ideal twin has "
                          "none: drop --plant-seed or use --twin realistic")
    return twin_options(twin, plant_seed=plant_seed)


def relocated(obj: Any, tmp: Path, final: Path) -> Any:
    """``obj`` with every path string under the temporary folder ``tmp`` moved to ``final``
    (the results are written under a temporary name, then moved into place whole)."""
    if isinstance(obj, dict):
        return {k: relocated(v, tmp, final) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(relocated(v, tmp, final) for v in obj)
    if isinstance(obj, str) and (obj == str(tmp) or obj.startswith(str(tmp) + "/")):
        return str(final) + obj[len(str(tmp)):]
    return obj
