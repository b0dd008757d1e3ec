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
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from shaketable.sim.loop import N_SIGNALS, SIGNALS
from shaketable.sim.safety import SM
from shaketable.slots import Layout, Slot

TAP_HEADER = Layout("H_", [
    Slot("H_SEQ", 1, "", "rows written so far: the sequence counter", "count"),
    Slot("H_CAP", 1, "", "the ring's capacity in rows", "count"),
    Slot("H_NCOL", 1, "", "columns per row", "count"),
    Slot("H_DONE", 1, "", "the writer has finished", "flag"),
    Slot("H_SPARE", 4, "", "unused, zero"),
])
H = TAP_HEADER.index("TapHeader")
HEADER = TAP_HEADER.n
# One row: the cycle, the loop's own log column, then per-cycle extras (rig/rtloop.py fills
# them).
TAP_ROW = Layout("", [
    Slot("SEQ", 1, "", "the row's cycle number (a reader's freshness stamp)", "count"),
    Slot("STEP", 1, "", "the run step", "count"),
    Slot("PHASE", 1, "", "the loop's phase (rig/rtloop.py PH)", "code"),
    Slot("LOG", N_SIGNALS, "", "the loop's log column", parts=SIGNALS),
    Slot("LATENESS_US", 1, "us", "the cycle's wake lateness"),
    Slot("COMPUTE_US", 1, "us", "the cycle's compute time"),
    Slot("ROUND_TRIP_US", 1, "us", "command round trip (NaN: none measured)"),
    Slot("MISSED", 1, "", "deadlines missed so far", "count"),
    Slot("MISSED_ROW", 1, "", "deadlines missed in a row", "count"),
    Slot("EMPTY_ROW", 1, "", "cycles without a sample in a row", "count"),
    Slot("SAMPLES_MISSING", 1, "", "samples lost so far", "count"),
    Slot("SAMPLES_STALE", 1, "", "stale samples so far", "count"),
    Slot("STATUS", 1, "", "the rig's status bits (sim/datagram.py ST_*)", "code"),
    Slot("ENC_SAME", 1, "cycles", "the linear encoder unchanged for this long", "count"),
    Slot("SHAFT_SAME", 1, "cycles", "the shaft encoder unchanged for this long", "count"),
    Slot("ACC_SAME", 1, "cycles", "the accelerometer code unchanged for this long", "count"),
    Slot("CAM_NONE", 1, "cycles", "cycles without a camera sample", "count"),
    Slot("TRIP", 1, "", "the detector that tripped (sim/safety.py DET)", "code"),
    Slot("STOPPING", 1, "", "the loop is ramping down", "flag"),
])
TC = TAP_ROW.index("TapColumns")
COLUMNS: tuple[str, ...] = TAP_ROW.entry_names()
EXTRAS: tuple[str, ...] = COLUMNS[TC.LATENESS_US:]
C = {name: i for i, name in enumerate(COLUMNS)}
N_COLUMNS = TAP_ROW.n
C_LOG0 = TC.LOG  # the loop's log column starts here
C_EXTRA0 = TC.LATENESS_US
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
        self.ring[:, TC.SEQ] = -1.0
        self.hdr[H.CAP] = capacity
        self.hdr[H.NCOL] = N_COLUMNS
        self.hdr[H.SEQ] = 0.0
        self.seq = 0

    def write_meta(self, meta: dict[str, Any]) -> None:
        """What the page needs once (thresholds, names); written before the run arms."""
        meta = {**meta, "columns": list(COLUMNS), "capacity": int(self.hdr[H.CAP])}
        tmp = self.path.with_name(self.path.name + ".json.tmp")
        tmp.write_text(json.dumps(meta))
        tmp.replace(self.path.with_name(self.path.name + ".json"))

    def warm(self) -> None:
        """Compile (or load) :func:`write_row` now, not at the loop's first deadline."""
        idle = tuple(Cycle(0, 0, 0, 0, -1, 0, 0, 0, 0, 0, 0, 0, 0))
        write_row(self.ring, 0, np.zeros((N_SIGNALS, 1)), 0, idle, np.zeros(10))
        self.ring[0, TC.SEQ] = -1.0

    def publish(self) -> None:
        """Make the row just written visible: the counter moves after the row is complete.
        (A separate store from Python, after the compiled copy has returned, so no compiler
        can move it before the row's stores.)"""
        self.seq += 1
        self.hdr[H.SEQ] = self.seq

    def write_block_row(self, row: np.ndarray, lateness_us: float) -> None:
        """A replay's row (from a finished run's signals); ``lateness_us`` is the replay's own
        pacing, not a control loop's."""
        r = self.ring[self.seq % self.ring.shape[0]]
        r[1:] = row[1:]
        r[C_EXTRA0] = lateness_us
        r[TC.SEQ] = self.seq
        self.publish()

    def finish(self) -> None:
        self.hdr[H.DONE] = 1.0
        self.buf.flush()


class Cycle(NamedTuple):
    """What the real-time loop knows of one cycle besides its log column, as the tap's row
    holds it (times in ns, counts since the run started unless said); every field an integer.

    :func:`write_row` takes these as a plain tuple in this order, read by name through
    :data:`CY`: Numba unboxes a plain tuple of integers from Python as fast as separate
    arguments, a named tuple about 10 us slower per call (measured on 13 fields), and the row
    is written once per control period."""

    step: int
    phase: int  # rig/rtloop.py PH
    lateness_ns: int
    compute_ns: int
    rtt_ns: int  # the command's round trip, -1: none measured
    missed: int
    missed_row: int  # deadlines missed in a row
    empty_row: int  # cycles without a sample in a row
    samples_missing: int
    samples_stale: int
    status: int  # the rig's status bits
    trip: int  # sim/safety.py DET
    stopping: int  # 1: the loop is ramping down


CY = Cycle(*range(len(Cycle._fields)))  # each field's position in the tuple write_row takes


@njit(cache=True)
def write_row(ring: np.ndarray, seq: int, log: np.ndarray, col: int, cyc: tuple[int, ...],
              stst: np.ndarray) -> None:
    """Copy cycle ``seq``'s row into the ring (compiled: about a microsecond, no allocation).
    ``cyc``: a :class:`Cycle`'s fields, as a plain tuple of Python ints."""
    cap = ring.shape[0]
    r = ring[seq % cap]
    r[TC.STEP] = cyc[CY.step]
    r[TC.PHASE] = cyc[CY.phase]
    for i in range(log.shape[0]):
        r[TC.LOG + i] = log[i, col]
    r[TC.LATENESS_US] = cyc[CY.lateness_ns] * 1e-3
    r[TC.COMPUTE_US] = cyc[CY.compute_ns] * 1e-3
    r[TC.ROUND_TRIP_US] = cyc[CY.rtt_ns] * 1e-3 if cyc[CY.rtt_ns] >= 0 else np.nan
    r[TC.MISSED] = cyc[CY.missed]
    r[TC.MISSED_ROW] = cyc[CY.missed_row]
    r[TC.EMPTY_ROW] = cyc[CY.empty_row]
    r[TC.SAMPLES_MISSING] = cyc[CY.samples_missing]
    r[TC.SAMPLES_STALE] = cyc[CY.samples_stale]
    r[TC.STATUS] = cyc[CY.status]
    r[TC.ENC_SAME] = stst[SM.ENC_SAME]
    r[TC.SHAFT_SAME] = stst[SM.SHAFT_SAME]
    r[TC.ACC_SAME] = stst[SM.ACC_SAME]
    r[TC.CAM_NONE] = stst[SM.CAM_AGE_N]
    r[TC.TRIP] = cyc[CY.trip]
    r[TC.STOPPING] = 1.0 if cyc[CY.stopping] != 0 else 0.0
    r[TC.SEQ] = seq  # the stamp a reader checks (with the counter re-read after its copy)


class TapReader:
    """A reader's side: ``read_new()`` returns the rows written since the last call (at most
    the ring's capacity), never a row the writer was overwriting meanwhile."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        buf = np.memmap(self.path, dtype=np.float64, mode="r")
        self.hdr = buf[:HEADER]
        cap, ncol = int(self.hdr[H.CAP]), int(self.hdr[H.NCOL])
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
        return int(self.hdr[H.SEQ])

    @property
    def done(self) -> bool:
        return bool(self.hdr[H.DONE] != 0.0)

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
        ok = (rows[:, TC.SEQ] == np.arange(start, end)) & (np.arange(start, end) > after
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
        return row if row[TC.SEQ] == end - 1 else None

