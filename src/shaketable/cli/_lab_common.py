"""Options shared by ``identify`` and ``iterate``: lists, the runner's keywords, the player."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from shaketable.errors import ConfigError

DEFAULT_TWIN = "realistic"

# What a previous results folder of each command holds (output/folders.py): anything else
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


def make_player(cfg: Any, *, rig: str | None, twin: str | None, plant_seed: int | None,
                controller: str, estimator: str, structure: bool, seed: int, camera: str,
                realtime: bool) -> tuple[Any, dict[str, Any]]:
    """The player of the command's runs (lab.player) and the twin's simulate() keywords.

    With ``--rig`` the table is the rig's: ``--twin`` and ``--plant-seed`` name a twin, and
    are refused rather than ignored."""
    from shaketable.lab.player import RigPlayer, TwinPlayer

    if rig is None:
        options = runner_options(twin or DEFAULT_TWIN, plant_seed)
        if camera != "model":
            options["camera"] = camera
        return TwinPlayer(cfg, controller=controller, estimator=estimator, structure=structure,
                          options=options), options
    for option, value in (("--twin", twin), ("--plant-seed", plant_seed)):
        if value is not None:
            raise ConfigError(f"{option} {value}: with --rig the table is the rig's, not a "
                              f"twin; drop {option} or drop --rig")
    return RigPlayer(rig, cfg, controller=controller, estimator=estimator, structure=structure,
                     seed=seed, camera=camera, realtime=realtime), {}


def require_operator(rig: str | None, yes: bool) -> None:
    """Each level on a rig waits for the operator's yes; without a terminal, --yes must say it."""
    if rig is not None and not yes and not sys.stdin.isatty():
        raise ConfigError("--rig without --yes: each level waits for the operator's "
                          "confirmation at a terminal, and there is none; give --yes for "
                          "scripted use")


def load_lab_config(config: Any, *, rig: str | None, desktop: bool
                    ) -> tuple[Any, dict[str, Any] | None]:
    """The configuration, with the desktop profile under ``--config`` when asked for (a rig's
    interlocks only: refused without --rig); the profile's record or None."""
    from shaketable.sim.config import load_config

    if not desktop:
        return load_config(config), None
    if rig is None:
        raise ConfigError("--desktop without --rig: the profile widens a rig's interlocks and "
                          "the twin has none; drop --desktop or give --rig URL")
    from shaketable.rig.profile import load_config_with_profile

    return load_config_with_profile(config, sys.stderr)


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
