"""What the comparison's scenario needs beside the campaign engine (shaketable.campaign):
the scenario's records found on disk or replaced by a built-in, and the default worker count.

The runs themselves go through the campaign engine (Dask, Parquet store), like any campaign.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from shaketable.studies.scenarios import RecordSpec


def resolve_records(records: Iterable[RecordSpec], records_dir: Path | None
                    ) -> list[tuple[RecordSpec, str, str]]:
    """(spec, motion, note) per record: the PEER file in ``records_dir``, else the fallback."""
    where = str(records_dir) if records_dir is not None else "no --records folder"
    out = []
    for spec in records:
        path = records_dir / spec.peer_file if records_dir is not None else None
        if path is not None and path.is_file():
            out.append((spec, str(path), f"PEER file {path}"))
        elif spec.fallback:
            out.append((spec, spec.fallback,
                        f"{spec.peer_file} absent ({where}); built-in {spec.fallback!r} used"))
        else:
            out.append((spec, "", f"{spec.peer_file} absent ({where}); record skipped"))
    return out


def default_jobs() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
               else (os.cpu_count() or 1))
