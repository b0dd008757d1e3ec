"""The runs folder as the dashboard shows it: one row per run (its metrics.json), the reports
beside them, and signals read back from signals.h5 for overlays.

A run is any folder (the runs folder itself or up to two levels below it, so a campaign's or a
comparison's runs count too) holding a metrics.json; a report is one holding report.md or
report.html. Folders whose name starts with a dot are the unfinished or old copies
ResultFolder keeps while writing (output/folders.py) and are skipped.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from shaketable.dashboard.decimate import factor_for, minmax

MAX_DEPTH = 2
FIGURE_EXT = (".png", ".svg", ".jpg")
REPORT_NAMES = ("report.html", "report.md")


def _visible(p: Path, root: Path) -> bool:
    return not any(part.startswith(".") for part in p.relative_to(root).parts)


def _walk(root: Path, depth: int = 0):
    yield root
    if depth >= MAX_DEPTH:
        return
    try:
        subs = sorted(d for d in root.iterdir() if d.is_dir() and not d.name.startswith("."))
    except OSError:
        return
    for d in subs:
        yield from _walk(d, depth + 1)


def _scalar(v: Any) -> bool:
    if isinstance(v, float):
        return math.isfinite(v)
    return v is None or isinstance(v, str | int | bool)


def _flat(metrics: dict[str, Any]) -> dict[str, Any]:
    """Scalars at the top level, plus one level of nested dicts (``timing.p99_lateness_us``):
    what fits a table cell. Lists (R, Q, faults) stay in the run's own page."""
    out: dict[str, Any] = {}
    for k, v in metrics.items():
        if isinstance(v, dict):
            for k2, v2 in v.items():
                if _scalar(v2) and not isinstance(v2, dict):
                    out[f"{k}.{k2}"] = v2
        elif _scalar(v):
            out[k] = v
    return out


def list_runs(root: Path) -> list[dict[str, Any]]:
    """Every run under ``root``: {"id", "path", "metrics", "figures", "partial", "reports"}.
    ``id`` is the folder's path relative to ``root`` (what the other routes take)."""
    root = Path(root)
    runs = []
    for d in _walk(root):
        mfile = d / "metrics.json"
        if not mfile.is_file():
            continue
        try:
            metrics = json.loads(mfile.read_text())
        except (OSError, ValueError) as exc:
            metrics = {"error": f"metrics.json unreadable: {exc}"}
        if not isinstance(metrics, dict):
            metrics = {"error": "metrics.json is not an object"}
        rel = d.relative_to(root).as_posix() if d != root else "."
        runs.append({
            "id": rel,
            "metrics": _flat(metrics),
            "partial": bool(metrics.get("partial", False)),
            "safety_stop": metrics.get("safety_stop"),
            "figures": sorted(f.name for f in d.iterdir() if f.suffix in FIGURE_EXT),
            "signals": (d / "signals.h5").is_file(),
            "mtime": mfile.stat().st_mtime,
        })
    return runs


def list_reports(root: Path) -> list[dict[str, Any]]:
    root = Path(root)
    out = []
    for d in _walk(root):
        names = [n for n in REPORT_NAMES if (d / n).is_file()]
        if names:
            rel = d.relative_to(root).as_posix() if d != root else "."
            out.append({"id": rel, "files": names})
    return out


def resolve(root: Path, rel: str) -> Path:
    """``root / rel``, refusing anything outside ``root`` (a path from the page is input)."""
    if "\0" in rel:
        raise PermissionError(f"{rel!r}: a path with a NUL byte names no file")
    root = Path(root).resolve()
    p = (root / rel).resolve()
    if p != root and root not in p.parents:
        raise PermissionError(f"{rel!r} is outside the runs folder")
    if not _visible(p, root) and p != root:
        raise PermissionError(f"{rel!r} is hidden")
    return p


def read_signals(run_dir: Path, names: list[str], points: int = 4000) -> dict[str, Any]:
    """Signals ``names`` of one run, min/max decimated (server side) to about ``points``
    points: {"t": [...], name: [...], "missing": [names not in this run]}."""
    import h5py

    with h5py.File(run_dir / "signals.h5", "r") as h5:
        t = np.asarray(h5["t_s"][()], dtype=np.float64)
        have = [n for n in names if n in h5 and n != "t_s"]
        cols = np.column_stack([np.asarray(h5[n][()], dtype=np.float64) for n in have]) \
            if have else np.zeros((t.size, 0))
        phase = np.asarray(h5["phase"][()]) if "phase" in h5 else None
    if phase is not None:
        # A rig run's folder holds its ramps too; overlays compare the record's own steps.
        keep = phase == 1
        if keep.any():
            t, cols = t[keep], cols[keep]
    f = factor_for(t.size, points)
    t2, y2 = minmax(t, cols, f) if cols.shape[1] else (t, cols)
    out: dict[str, Any] = {"t": _json_list(t2), "factor": f,
                           "missing": [n for n in names if n not in have]}
    for i, n in enumerate(have):
        out[n] = _json_list(y2[:, i])
    return out


def _json_list(a: np.ndarray) -> list[float | None]:
    """JSON has no NaN: gaps become null (uPlot draws a gap)."""
    return [None if not math.isfinite(v) else float(v) for v in a.tolist()]
