"""A run's results folder: signals.h5, metrics.json, config.toml and the tracking plot."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from shaketable.sim.result import RunResult

UNITS = {
    "_m": "m", "_m_s": "m/s", "_m_s2": "m/s^2", "_a": "A", "_v": "V", "_n_m": "N m", "_s": "s",
}


def _unit(name: str) -> str:
    for suffix, unit in sorted(UNITS.items(), key=lambda kv: -len(kv[0])):
        if name.endswith(suffix):
            return unit
    return ""


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if v is None:
        return '""'
    raise TypeError(f"cannot write {v!r} to TOML")


def to_toml(data: dict[str, Any]) -> str:
    """A two-level mapping (sections of scalars) as TOML text."""
    lines: list[str] = []
    scalars = {k: v for k, v in data.items() if not isinstance(v, dict)}
    for k, v in scalars.items():
        lines.append(f"{k} = {_toml_value(v)}")
    for section, values in data.items():
        if isinstance(values, dict):
            lines.append(f"\n[{section}]")
            for k, v in values.items():
                lines.append(f"{k} = {_toml_value(v)}")
    return "\n".join(lines) + "\n"


def json_safe(obj: Any) -> Any:
    """Replace non-finite floats by None and numpy scalars by Python ones, recursively."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


# What a run's folder holds: a previous folder with anything else in it is not replaced.
RUN_FILES = frozenset({"signals.h5", "metrics.json", "config.toml", "tracking.png"})


def write_run(result: RunResult, out_dir: Path, metrics: dict[str, Any],
              config: dict[str, Any], plot: bool = True, header: str = "") -> Path:
    """Write the results folder; safe to call on a partial result.

    ``config`` is the twin's full configuration (loadable again with ``--config``); ``header``
    goes at the top of config.toml as comments (the command that made the run). Between files
    and datasets it passes :func:`~shaketable.output.folders.checkpoint`, where a deferred
    Ctrl-C or SIGTERM stops the write (the caller writes into a temporary folder).
    """
    from shaketable.output.folders import checkpoint, test_pause

    out_dir.mkdir(parents=True, exist_ok=True)
    with h5py.File(out_dir / "signals.h5", "w") as h5:
        for i, (name, values) in enumerate(result.signals.items()):
            if i == 1:
                test_pause("signals")
            checkpoint()
            ds = h5.create_dataset(name, data=values, compression="gzip", compression_opts=4)
            ds.attrs["unit"] = _unit(name)
        for k, v in result.meta.items():
            if isinstance(v, str | int | float | bool):
                h5.attrs[k] = v
        h5.attrs["partial"] = bool(result.meta.get("partial", False))
    return write_beside_signals(result, out_dir, metrics, config, plot, header)


def write_beside_signals(result: RunResult, out_dir: Path, metrics: dict[str, Any],
                         config: dict[str, Any], plot: bool = True, header: str = "",
                         status: Callable[[str], None] | None = None) -> Path:
    """metrics.json, config.toml and tracking.png beside a signals.h5 already written (by
    :func:`write_run`, or streamed during the run); ``status`` is told each file."""
    from shaketable.output.folders import checkpoint, test_pause

    test_pause("metrics")
    checkpoint()
    if status is not None:
        status("metrics.json, config.toml")
    (out_dir / "metrics.json").write_text(json.dumps(json_safe(metrics), indent=2) + "\n")
    comments = "".join(f"# {line}\n" for line in header.splitlines())
    (out_dir / "config.toml").write_text(comments + to_toml(config))
    if plot and result.steps > 1:
        from shaketable.figures.plots import tracking_figure

        test_pause("plot")
        checkpoint()
        if status is not None:
            status("tracking.png")
        band = config.get("evaluation", {}).get("band_hz")
        tracking_figure(result, out_dir / "tracking.png",
                        **({"band_hz": tuple(band)} if band is not None else {}))
    return out_dir
