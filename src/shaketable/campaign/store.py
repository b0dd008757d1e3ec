"""The results store of a campaign folder.

    <campaign>/results/<run_key>.parquet   one row per finished run: configuration + metrics
    <campaign>/failures/<run_key>.json     a run that raised: its configuration and the error
    <campaign>/signals/<run_key>.npz       the figure signals of a run, only when asked for
    <campaign>/drives/<drive_key>.h5       an iterated drive (a drive file `run --drive` plays)
                                           with its iteration history, shared by its runs

A Parquet file cannot be appended to, so each run is its own small file, written to a hidden
temporary name and renamed into place: a reader never sees half a file, an interrupt loses
nothing finished, and a run written twice (a retry after a worker died) replaces itself, so
every run is in the store exactly once. The files are read together as one dataset.
"""

from __future__ import annotations

import fnmatch
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from shaketable.errors import ConfigError
from shaketable.output.folders import check_folder_target

DEFINITION = "campaign.json"
# What a campaign folder holds: the store's folders, the definition, the report's files.
STORE_NAMES = (DEFINITION, "results", "failures", "signals", "drives", "report.md",
               "report.html", "summary.json", "*.png", f".{DEFINITION}.tmp*")


def _atomic_write(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    write(tmp)
    os.replace(tmp, path)


def check_store_target(out: Path, option: str = "--out") -> Path:
    """Check, before the work, that ``out`` is a new or empty folder or a campaign store (to be
    resumed, not replaced); return it absolute. A store is known by its content: a
    ``campaign.json`` holding a definition, and nothing but a store's names beside it."""
    out = check_folder_target(out, option)
    if not out.is_dir():
        return out
    entries = sorted(p.name for p in out.iterdir())
    if not entries:
        return out
    foreign = [n for n in entries if not any(fnmatch.fnmatchcase(n, k) for k in STORE_NAMES)]
    problem = (f"no {DEFINITION}" if DEFINITION not in entries
               else _definition_problem(out / DEFINITION))
    if problem is not None:
        raise ConfigError(
            f"{option} {str(out)!r} holds {(foreign or entries)[0]!r} and {problem}: it is not "
            f"a campaign store, so it is not written into; give a new or empty folder, or a "
            f"campaign's folder to resume, as {option}")
    if foreign:
        raise ConfigError(
            f"{option} {str(out)!r} holds {foreign[0]!r}, which is not part of a campaign "
            f"store: expected a store holding only its own files (it is written into); move "
            f"{foreign[0]!r} out or give another {option}")
    return out


def _definition_problem(path: Path) -> str | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        return f"a {DEFINITION} that is not JSON ({exc})"
    if not isinstance(data, dict) or not {"records", "configs"} <= data.keys():
        return f"a {DEFINITION} without a campaign's records and configs"
    return None


class ResultStore:
    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.results_dir = self.root / "results"
        self.failures_dir = self.root / "failures"
        self.signals_dir = self.root / "signals"
        self.drives_dir = self.root / "drives"

    def create(self) -> ResultStore:
        for d in (self.results_dir, self.failures_dir):
            d.mkdir(parents=True, exist_ok=True)
        return self

    def write_definition(self, text: str) -> None:
        """The campaign's definition (campaign.json), written whole."""
        _atomic_write(self.root / DEFINITION, lambda tmp: tmp.write_text(text))

    def done_keys(self) -> set[str]:
        """Keys of the runs already in the store (results only; failures are retried). A
        stored file counts only when it holds its run: see :meth:`discard_invalid`."""
        return {p.stem for p in self._result_files() if stored_run_problem(p) is None}

    def _result_files(self) -> list[Path]:
        if not self.results_dir.is_dir():
            return []
        return sorted(self.results_dir.glob("*.parquet"))

    def discard_invalid(self) -> list[str]:
        """Remove stored results that do not hold their run (unreadable, empty, another
        run's row: a disk full, a copy cut short, a hand edit), so they are computed again;
        returns one line per file removed, naming it and what was wrong."""
        said = []
        for p in self._result_files():
            problem = stored_run_problem(p)
            if problem is not None:
                p.unlink(missing_ok=True)
                said.append(f"{p}: {problem}; the run is computed again")
        return said

    def write_result(self, row: dict[str, Any], signals: dict[str, np.ndarray] | None = None
                     ) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        key = row["run_key"]
        if signals is not None:  # before the row, so a stored row implies its signals
            self.signals_dir.mkdir(parents=True, exist_ok=True)

            def save(path: Path) -> None:
                with open(path, "wb") as f:
                    np.savez_compressed(f, **signals)

            _atomic_write(self.signals_dir / f"{key}.npz", save)
        table = pa.Table.from_pylist([row])
        _atomic_write(self.results_dir / f"{key}.parquet", lambda p: pq.write_table(table, p))
        (self.failures_dir / f"{key}.json").unlink(missing_ok=True)

    def write_failure(self, key: str, config: dict[str, Any], error: str, detail: str = ""
                      ) -> None:
        import datetime as dt

        record = {"run_key": key, "error": error, "detail": detail,
                  "failed_utc": dt.datetime.now(dt.UTC).isoformat(), "config": config}
        _atomic_write(self.failures_dir / f"{key}.json",
                      lambda p: p.write_text(json.dumps(record, indent=1, default=str) + "\n"))

    def failures(self) -> list[dict[str, Any]]:
        if not self.failures_dir.is_dir():
            return []
        return [json.loads(p.read_text()) for p in sorted(self.failures_dir.glob("*.json"))]

    def read(self, keys: set[str] | None = None):
        """The stored runs (all, or those in ``keys``) as one pandas DataFrame."""
        import pandas as pd
        import pyarrow as pa
        import pyarrow.dataset as ds
        import pyarrow.parquet as pq

        files = [f for f in self._result_files() if stored_run_problem(f) is None]
        if keys is not None:
            files = [f for f in files if f.stem in keys]
        if not files:
            return pd.DataFrame()
        # Runs differ in columns (no estimator, no estimation metrics): one unified schema.
        schema = pa.unify_schemas([pq.read_schema(f) for f in files],
                                  promote_options="permissive")
        return ds.dataset([str(f) for f in files], schema=schema, format="parquet").to_table(
        ).to_pandas()

    def drive_path(self, drive_key: str) -> Path:
        return self.drives_dir / f"{drive_key}.h5"

    def write_drive(self, drive_key: str, result: Any) -> None:
        """An iterated drive (campaign.iteration.DriveResult), so a rerun does not iterate."""
        from shaketable.lab.drive_file import write_drive

        self.drives_dir.mkdir(parents=True, exist_ok=True)
        d = result.drive
        _atomic_write(self.drive_path(drive_key),
                      lambda p: write_drive(p, d.drive, d.target, **d.attrs,
                                            summary_json=json.dumps(result.summary,
                                                                    default=float)))

    def read_drive(self, drive_key: str) -> Any:
        """The stored DriveResult of ``drive_key``, or None when it was not iterated yet."""
        from shaketable.campaign.iteration import DriveResult
        from shaketable.lab.drive_file import Drive, read_drive

        path = self.drive_path(drive_key)
        if not path.is_file():
            return None
        d = read_drive(path)
        attrs = dict(d.attrs)
        summary = json.loads(str(attrs.pop("summary_json", "{}")))
        for k in ("format", "version", "dt_s"):  # the file's own, written again on save
            attrs.pop(k, None)
        return DriveResult(Drive(d.drive, d.target, attrs), summary)

    def signals(self, key: str) -> dict[str, np.ndarray] | None:
        path = self.signals_dir / f"{key}.npz"
        if not path.is_file():
            return None
        with np.load(path) as data:
            return {k: data[k] for k in data.files}


def stored_run_problem(path: Path) -> str | None:
    """What is wrong with a stored result file, or None when it holds exactly its run: one
    row whose ``run_key`` is the file's name."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as exc:
        return f"not a readable Parquet file ({str(exc).splitlines()[0] if str(exc) else exc!r})"
    if table.num_rows != 1:
        return f"{table.num_rows} rows, expected the one row of its run"
    if "run_key" not in table.column_names:
        return "no run_key column"
    if table.column("run_key")[0].as_py() != path.stem:
        return f"the row of run {table.column('run_key')[0].as_py()!r}, not of {path.stem!r}"
    return None
