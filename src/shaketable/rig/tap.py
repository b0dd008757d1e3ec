"""The live tap: a ring of fixed-size rows in a shared file that the 1 kHz loop fills.

Why a file-backed ring and not a queue or a socket: the writer (the real-time loop, in its own
process) must never wait for a reader, never allocate and never take a lock. Each cycle it
copies one row into a preallocated ``numpy.memmap`` (on ``/dev/shm`` when there is one, so no
disk is involved) and then bumps a sequence counter. Readers (the web server, any number of
them, in other processes) copy what they want and check afterwards, seqlock style, whether the
writer lapped them while they copied; a row it overwrote is dropped, never shown torn. Nothing a
reader does, or fails to do, reaches the writer.

Layout: ``HEADER`` float64 words (word 0: rows written so far, the sequence counter; word 1:
the ring's capacity; word 2: columns per row; word 3: 1 once the writer has finished), then
``capacity`` rows of ``len(COLUMNS)`` float64. Row ``i`` lives at ``i % capacity``; its first
column holds ``i`` itself, so a reader can also tell a fresh row from a stale one. A JSON file
beside the ring (``PATH.json``) carries what the page needs once: the thresholds of the
interlocks, the run's name, the column names.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from shaketable.sim.loop import N_SIGNALS, SIGNALS

HEADER = 8
H_SEQ, H_CAP, H_NCOL, H_DONE = 0, 1, 2, 3
# Per-cycle extras after the loop's own log column (rig/rtloop.py fills them).
EXTRAS: tuple[str, ...] = (
    "lateness_us", "compute_us", "round_trip_us", "missed", "missed_row", "empty_row",
    "samples_missing", "samples_stale", "status", "enc_same", "shaft_same", "acc_same",
    "cam_none", "trip", "stopping",
)
COLUMNS: tuple[str, ...] = ("seq", "step", "phase", *SIGNALS, *EXTRAS)
C = {name: i for i, name in enumerate(COLUMNS)}
N_COLUMNS = len(COLUMNS)
C_LOG0 = 3  # the loop's log column starts here
C_EXTRA0 = C_LOG0 + N_SIGNALS
DEFAULT_CAPACITY = 1 << 15  # 32.8 s at 1 kHz: more than any page keeps on screen


def default_tap_path(tag: str) -> Path:
    """A fresh path for a ring, on tmpfs when the host has one."""
    base = Path("/dev/shm") if Path("/dev/shm").is_dir() else Path(tempfile.gettempdir())
    return base / f"shaketable-tap-{os.getpid()}-{tag}.ring"


class TapWriter:
    """The writer's side. Create it before the loop arms: the file is sized and every page
    touched here, so the loop's writes never fault a page in (and mlockall can pin them)."""

    def __init__(self, path: Path, capacity: int = DEFAULT_CAPACITY) -> None:
        self.path = Path(path)
        size = HEADER + capacity * N_COLUMNS
        self.buf = np.memmap(self.path, dtype=np.float64, mode="w+", shape=(size,))
        self.buf[:] = 0.0  # touch every page now, not in the loop
        # Plain ndarray views of the mapping: numba dispatches a np.memmap argument about
        # three times slower (4.5 against 1.5 us a call, measured here).
        self.hdr = np.asarray(self.buf[:HEADER])
        self.ring = np.asarray(self.buf[HEADER:]).reshape(capacity, N_COLUMNS)
        self.ring[:, 0] = -1.0
        self.hdr[H_CAP] = capacity
        self.hdr[H_NCOL] = N_COLUMNS
        self.hdr[H_SEQ] = 0.0
        self.seq = 0

    def write_meta(self, meta: dict[str, Any]) -> None:
        """What the page needs once (thresholds, names); written before the run arms."""
        meta = {**meta, "columns": list(COLUMNS), "capacity": int(self.hdr[H_CAP])}
        tmp = self.path.with_name(self.path.name + ".json.tmp")
        tmp.write_text(json.dumps(meta))
        tmp.replace(self.path.with_name(self.path.name + ".json"))

    def warm(self) -> None:
        """Compile (or load) :func:`write_row` now, not at the loop's first deadline."""
        write_row(self.ring, 0, 0, 0, np.zeros((N_SIGNALS, 1)), 0, 0, 0, -1, 0, 0, 0, 0, 0, 0,
                  np.zeros(10), 0, False)
        self.ring[0, 0] = -1.0

    def publish(self) -> None:
        """Make the row just written visible: the counter moves after the row is complete.
        (A separate store from Python, after the compiled copy has returned, so no compiler
        can move it before the row's stores.)"""
        self.seq += 1
        self.hdr[H_SEQ] = self.seq

    def write_block_row(self, row: np.ndarray, lateness_us: float) -> None:
        """A replay's row (from a finished run's signals); ``lateness_us`` is the replay's own
        pacing, not a control loop's."""
        r = self.ring[self.seq % self.ring.shape[0]]
        r[1:] = row[1:]
        r[C_EXTRA0] = lateness_us
        r[0] = self.seq
        self.publish()

    def finish(self) -> None:
        self.hdr[H_DONE] = 1.0
        self.buf.flush()


@njit(cache=True)
def write_row(ring: np.ndarray, seq: int, step: int, phase: int, log: np.ndarray, col: int,
              lateness_ns: int, compute_ns: int, rtt_ns: int, missed: int, missed_row: int,
              empty_row: int, samples_missing: int, samples_stale: int, status: int,
              stst: np.ndarray, trip: int, stopping: bool) -> None:
    """Copy cycle ``seq``'s row into the ring (compiled: about a microsecond, no allocation)."""
    cap = ring.shape[0]
    r = ring[seq % cap]
    r[1] = step
    r[2] = phase
    for i in range(log.shape[0]):
        r[3 + i] = log[i, col]
    e = 3 + log.shape[0]
    r[e] = lateness_ns * 1e-3
    r[e + 1] = compute_ns * 1e-3
    r[e + 2] = rtt_ns * 1e-3 if rtt_ns >= 0 else np.nan
    r[e + 3] = missed
    r[e + 4] = missed_row
    r[e + 5] = empty_row
    r[e + 6] = samples_missing
    r[e + 7] = samples_stale
    r[e + 8] = status
    r[e + 9] = stst[3]  # ST_ENC_SAME (sim/safety.py)
    r[e + 10] = stst[4]  # ST_SHAFT_SAME
    r[e + 11] = stst[5]  # ST_ACC_SAME
    r[e + 12] = stst[8]  # ST_CAM_AGE_N
    r[e + 13] = trip
    r[e + 14] = 1.0 if stopping else 0.0
    r[0] = seq  # the stamp a reader checks (with the counter re-read after its copy)


class TapReader:
    """A reader's side: ``read_new()`` returns the rows written since the last call (at most
    the ring's capacity), never a row the writer was overwriting meanwhile."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        buf = np.memmap(self.path, dtype=np.float64, mode="r")
        self.hdr = buf[:HEADER]
        cap, ncol = int(self.hdr[H_CAP]), int(self.hdr[H_NCOL])
        if ncol != N_COLUMNS:
            raise ValueError(f"tap {path}: {ncol} columns, this version reads {N_COLUMNS}")
        self.ring = buf[HEADER:HEADER + cap * ncol].reshape(cap, ncol)
        self.capacity = cap
        self.next = 0
        self.dropped = 0  # rows lost because the writer lapped this reader

    @property
    def meta(self) -> dict[str, Any]:
        p = self.path.with_name(self.path.name + ".json")
        return json.loads(p.read_text()) if p.exists() else {}

    @property
    def written(self) -> int:
        return int(self.hdr[H_SEQ])

    @property
    def done(self) -> bool:
        return bool(self.hdr[H_DONE] > 0.5)

    def read_new(self, max_rows: int | None = None) -> np.ndarray:
        end = self.written
        start = max(self.next, end - self.capacity + 1)
        if max_rows is not None:
            start = max(start, end - max_rows)
        if start > self.next:
            self.dropped += start - self.next
        if end <= start:
            return np.zeros((0, N_COLUMNS))
        idx = np.arange(start, end) % self.capacity
        rows = self.ring[idx].copy()
        # Seqlock check: rows the writer reached again while we copied are not ours.
        after = self.written
        ok = (rows[:, 0] == np.arange(start, end)) & (np.arange(start, end) > after
                                                     - self.capacity)
        self.dropped += int((~ok).sum())
        self.next = end
        return rows[ok]

    def latest(self) -> np.ndarray | None:
        """The newest complete row (without moving the cursor)."""
        end = self.written
        if end == 0:
            return None
        row = self.ring[(end - 1) % self.capacity].copy()
        return row if row[0] == end - 1 else None

