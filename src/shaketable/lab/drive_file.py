"""The drive file: the reference a run plays, with the target the metrics compare against.

HDF5 (``format = "shaketable-drive"``, version 1), SI units, one sample per 1 ms step:

    time_s, x_m, v_m_s, a_m_s2                         the drive triple (played as the reference)
    target_x_m, target_v_m_s, target_a_m_s2            the target (the scaled record)
    attrs: target_name, target_scale, binding_limit, level, iteration, controller, estimator,
           structure, seed, dt_s, and the options of the record (duration_s, start_s, ...);
           where it was iterated: played_on ("twin" or "rig"), with twin (and plant_seed) or
           rig (the rig's description from its WELCOME) and rig_url

``shaketable run --drive FILE`` plays x, v, a and reports its metrics against the target: the
result's ``x_ref_m``, ``v_ref_m_s``, ``a_ref_m_s2`` are the target, ``drive_*`` the drive.
A drive corrects one table under one controller: ``run --drive`` and ``rig run --drive``
refuse it on another twin, rig, controller, estimator or structure
(:func:`check_drive_fits`), and a file that does not record where it was iterated (written
before drive files did), unless ``--allow-drive-mismatch`` is given.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from shaketable.errors import ConfigError

FORMAT = "shaketable-drive"
VERSION = 1
_TRIPLE = ("x_m", "v_m_s", "a_m_s2")


@dataclass(frozen=True)
class Triple:
    """x, v, a at 1 kHz (duck-types the runner's ReferenceLike)."""

    x_m: np.ndarray
    v_m_s: np.ndarray
    a_m_s2: np.ndarray
    dt_s: float = 1e-3

    @property
    def n(self) -> int:
        return int(self.x_m.size)

    @property
    def t_s(self) -> np.ndarray:
        return np.arange(self.n) * self.dt_s

    def scaled(self, factor: float) -> Triple:
        return Triple(factor * self.x_m, factor * self.v_m_s, factor * self.a_m_s2, self.dt_s)

    def __add__(self, other: Triple) -> Triple:
        return Triple(self.x_m + other.x_m, self.v_m_s + other.v_m_s,
                      self.a_m_s2 + other.a_m_s2, self.dt_s)


@dataclass(frozen=True)
class Drive:
    drive: Triple
    target: Triple
    attrs: dict[str, Any] = field(default_factory=dict)

    @property
    def target_name(self) -> str:
        return str(self.attrs.get("target_name", ""))

    @property
    def target_scale(self) -> float:
        return float(self.attrs.get("target_scale", float("nan")))


def write_drive(path: Path, drive: Triple, target: Triple, **attrs: Any) -> Path:
    import h5py

    if drive.n != target.n:
        raise ValueError(f"drive has {drive.n} samples, target {target.n}: expected equal")
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as h5:
        h5.create_dataset("time_s", data=drive.t_s).attrs["unit"] = "s"
        for key, unit in zip(_TRIPLE, ("m", "m/s", "m/s^2"), strict=True):
            h5.create_dataset(key, data=getattr(drive, key)).attrs["unit"] = unit
            h5.create_dataset(f"target_{key}", data=getattr(target, key)).attrs["unit"] = unit
        h5.attrs["format"] = FORMAT
        h5.attrs["version"] = VERSION
        h5.attrs["dt_s"] = drive.dt_s
        for k, v in attrs.items():
            if v is not None and isinstance(v, str | int | float | bool):
                h5.attrs[k] = v
    return path


def read_drive(path: Path | str) -> Drive:
    """A drive file; a file that is not one is an error naming it and the fix."""
    import h5py

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"--drive {path}: file not found; give a drive_*.h5 written by "
                          "`shaketable iterate`")
    try:
        with h5py.File(path, "r") as h5:
            if h5.attrs.get("format") != FORMAT:
                raise ConfigError(f"--drive {path}: not a drive file (no format "
                                  f"{FORMAT!r}); give a drive_*.h5 written by "
                                  "`shaketable iterate`")
            version = int(h5.attrs.get("version", 0))
            if version > VERSION:
                raise ConfigError(f"--drive {path}: version {version}, this program reads up "
                                  f"to {VERSION}; update shaketable")
            dt = float(h5.attrs["dt_s"])
            drive = Triple(*(h5[k][()] for k in _TRIPLE), dt_s=dt)
            target = Triple(*(h5[f"target_{k}"][()] for k in _TRIPLE), dt_s=dt)
            attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in h5.attrs.items()}
    except OSError as exc:
        raise ConfigError(f"--drive {path}: cannot be read as HDF5 ({exc}); give a drive_*.h5 "
                          "written by `shaketable iterate`") from None
    for name, tr in (("drive", drive), ("target", target)):
        for k in _TRIPLE:
            arr = getattr(tr, k)
            if arr.ndim != 1 or arr.size != drive.n or not np.all(np.isfinite(arr)):
                raise ConfigError(f"--drive {path}: {name} {k} is not a finite series of "
                                  f"{drive.n} samples; write the file again with iterate")
    if abs(dt - 1e-3) > 1e-12:
        raise ConfigError(f"--drive {path}: dt_s = {dt!r}, expected 0.001 (the 1 kHz loop)")
    return Drive(drive, target, attrs)


def retarget(result: Any, drive: Drive) -> Any:
    """The run's reference signals become the target; the played drive is kept as drive_*.

    Each row gets the target of its own step (from ``t_s``): a rig run's rows are the steps
    whose sample arrived, and a lost one leaves a gap the target must not slide over."""
    sig = result.signals
    step = np.rint(np.asarray(sig["t_s"], dtype=float) / drive.target.dt_s).astype(np.int64)
    for key in _TRIPLE:
        ref_key = {"x_m": "x_ref_m", "v_m_s": "v_ref_m_s", "a_m_s2": "a_ref_m_s2"}[key]
        sig[f"drive_{key}"] = sig[ref_key]
        sig[ref_key] = np.asarray(getattr(drive.target, key), dtype=float)[step].copy()
    result.meta["drive_played"] = True
    return result


@dataclass(frozen=True)
class PreparedDrive:
    """What ``shaketable run`` needs of a prepared reference, from a drive file."""

    reference: Triple
    motion: str
    scale_factor: float
    binding_limit: str

    @property
    def record_end_s(self) -> None:
        """A drive file does not say where its record ends: the run's end then."""
        return None


def prepared_from_drive(path: Path | str) -> tuple[PreparedDrive, Drive]:
    d = read_drive(path)
    name = d.target_name or Path(path).stem
    return (PreparedDrive(d.drive, f"{name} (drive {Path(path).name})", d.target_scale,
                          str(d.attrs.get("binding_limit", "drive file"))), d)


ALLOW_FLAG = "--allow-drive-mismatch"


def place(where: dict[str, Any]) -> str:
    """'the ideal twin', 'the realistic twin (plant seed 3)', "the rig 'virtual ideal s0'"."""
    if where.get("played_on") == "rig":
        return f"the rig {str(where.get('rig', '')).strip()!r}"
    seed = where.get("plant_seed")
    return f"the {where.get('twin')} twin" + ("" if seed is None else f" (plant seed {seed})")


def _same_place(a: dict[str, Any], b: dict[str, Any]) -> bool:
    if a.get("played_on") != b.get("played_on"):
        return False
    if a.get("played_on") == "rig":
        return str(a.get("rig", "")).strip() == str(b.get("rig", "")).strip()
    return a.get("twin") == b.get("twin") and a.get("plant_seed") == b.get("plant_seed")


def _place_fix(want: dict[str, Any], here: dict[str, Any]) -> str:
    if want.get("played_on") == "rig" or here.get("played_on") == "rig":
        return ("iterate it where it is played (`shaketable iterate --rig URL` for a rig, "
                "`iterate --twin NAME` for a twin)")
    fix = f"give --twin {want.get('twin')}"
    if want.get("plant_seed") is not None:
        fix += f" --plant-seed {want['plant_seed']}"
    return fix


def check_drive_fits(drive: Drive, path: Path | str, *, controller: str, estimator: str,
                     structure: bool, where: dict[str, Any]) -> None:
    """Refuse (ConfigError) a drive iterated elsewhere than ``where`` or with another
    controller, estimator or structure; the message names both and the override flag."""
    a = drive.attrs
    tail = f", or {ALLOW_FLAG} to play it here anyway"
    if "played_on" not in a:
        raise ConfigError(f"--drive {path}: the file does not record the twin or rig it was "
                          "iterated on (written by an older shaketable); iterate it again, or "
                          f"give {ALLOW_FLAG} to play it unchecked")
    drive_where = {"played_on": a.get("played_on"), "twin": a.get("twin"),
                   "plant_seed": a.get("plant_seed"), "rig": a.get("rig")}
    if not _same_place(drive_where, where):
        raise ConfigError(f"--drive {path}: iterated on {place(drive_where)}, this run is on "
                          f"{place(where)}; {_place_fix(drive_where, where)}{tail}")
    for option, mine in (("--controller", controller), ("--estimator", estimator)):
        theirs = a.get(option[2:])
        if theirs is not None and theirs != mine:
            raise ConfigError(f"--drive {path}: iterated with {option} {theirs}, this run has "
                              f"{option} {mine}; give {option} {theirs}{tail}")
    if "structure" in a and bool(a["structure"]) != bool(structure):
        had = "with" if a["structure"] else "without"
        fix = "give --structure" if a["structure"] else "leave --structure out"
        raise ConfigError(f"--drive {path}: iterated {had} the structure, this run is "
                          f"{'with' if structure else 'without'} it; {fix}{tail}")


def check_no_crop(scale: float | None, duration: float | None, start: float,
                  time_scale: float) -> None:
    """``--drive`` fixes the record and its scale: the options that choose them are refused."""
    if scale is not None or duration is not None or start or time_scale != 1.0:
        raise ConfigError("--drive with --scale/--duration/--start/--time-scale: the drive "
                          "file fixes the record and its scale; leave those options out")
