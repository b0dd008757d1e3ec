"""The desktop profile: the interlocks a stock kernel's stalls trip, widened and said so.

``data/desktop.toml`` holds a ``[safety]`` section (laid over the shipped configuration,
under the user's ``--config``) and the virtual rig's watchdog (``[virtual_rig]``). Whoever
uses it prints :func:`relaxed` first: each setting that differs from the shipped one, with
both values, so that no run on the profile can pass for one with a real table's interlocks.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from importlib import resources
from typing import Any

from shaketable.params import read_toml

PROFILE = "desktop"
SHIPPED_WATCHDOG_MS = 10.0


@dataclass(frozen=True)
class Profile:
    name: str
    config: dict[str, Any]  # the configuration's overrides ([safety])
    watchdog_ms: float  # the virtual rig's drive watchdog


def load_profile() -> Profile:
    """The shipped desktop profile."""
    with resources.as_file(resources.files("shaketable") / "data" / f"{PROFILE}.toml") as p:
        data = read_toml(p)
    rig = data.pop("virtual_rig", {})
    return Profile(PROFILE, data, float(rig.get("watchdog_ms", SHIPPED_WATCHDOG_MS)))


def relaxed(shipped: Any, used: Any) -> dict[str, tuple[Any, Any]]:
    """``safety.NAME: (shipped, used)`` for every [safety] field the run does not have as
    shipped (the profile's, or the user's --config over it)."""
    out: dict[str, tuple[Any, Any]] = {}
    for f in fields(shipped):
        a, b = getattr(shipped, f.name), getattr(used, f.name)
        if a != b:
            out[f"safety.{f.name}"] = (a, b)
    return out


def describe(name: str, changes: dict[str, tuple[Any, Any]]) -> str:
    """One line: what the profile relaxed."""
    parts = ", ".join(f"{k} {a:g} -> {b:g}" for k, (a, b) in changes.items())
    return (f"{name} profile (not a real table's interlocks, docs/real-time.md): relaxed "
            f"{parts or 'nothing'}")


def load_config_with_profile(config: Any, log: Any) -> tuple[Any, dict[str, Any]]:
    """The configuration (``--config`` over the desktop profile over the shipped defaults)
    and the profile's record for the results; what it relaxed is written to ``log`` first."""
    from shaketable.sim.config import load_config

    prof = load_profile()
    cfg = load_config(config, overlay=prof.config)
    changes = relaxed(load_config().safety, cfg.safety)
    log.write(describe(prof.name, changes) + "\n")
    return cfg, {"name": prof.name, "relaxed": {k: list(v) for k, v in changes.items()}}
