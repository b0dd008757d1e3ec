"""signals.h5 written while the run goes, so that a long run's memory stays bounded.

The runner (sim/runner.py) logs the loop into a buffer of :data:`BUFFER_STEPS` steps
instead of the whole run and, each time it is full, appends it to one resizable, chunked
dataset per signal of the temporary result folder (:class:`SignalWriter`), flushing the file:
a 2-hour run holds 21 MB of log rather than 2 x 2.3 GB. Metrics and the plot then read the few
channels they need back from the file (:class:`StreamedSignals`), one at a time; re-reading
gives the very arrays the loop computed, so every metric is bit-identical to the in-memory
run's (an incremental RMSE would sum in another order and differ in the last bits).

Each append runs with SIGINT and SIGTERM held, so an interrupt never stops h5py half-way (the
appends are whole: the signal is delivered when the append ends and the runner ends the run
there, partial). After each append the file is flushed: a SIGKILL, which nothing can
catch, leaves in the temporary folder a signals.h5 that opens, marked partial, with every
append but the one in progress (at most :data:`BUFFER_STEPS` steps lost).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator, MutableMapping, Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from shaketable.sim.runner import KEEP_STEPS  # kept after each append; a buffer holds twice that

# Steps per append: 65.5 s of run, 21 MB of log (40 float64 signals); large enough that the
# appends cost nothing next to the loop, small enough that a kill loses little.
BUFFER_STEPS = 1 << 16
# HDF5 chunk of each dataset (128 KiB of float64). Byte shuffle + gzip 1, both standard HDF5
# filters that every reader has: on a 30-min run 37 % less CPU than write_run's gzip 4 and a
# file 7 % smaller (docs/benchmarks.md); the values are the same.
CHUNK_STEPS = 1 << 14
COMPRESSION: dict[str, Any] = {"compression": "gzip", "compression_opts": 1, "shuffle": True}

# What signals.h5 takes per step, from the raw size and the compression's ratio on this
# project's runs (docs/benchmarks.md: 0.33 for 2 hours of PID without estimator, 0.42 for
# 100 s of it, 0.58 for FSMC + AUKF with the structure).
RATIO_RANGE = (0.30, 0.60)
ANNOUNCE_BYTES = 100e6  # a run whose signals.h5 may exceed this says so before it starts


_HELD = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM recorded inside and delivered to their handlers on leaving.

    So no h5py call (an append, a flush, the close) is interrupted half-way: the interrupt
    arrives between two whole appends, where the runner turns it into a partial result. The
    handlers are swapped rather than the signals masked: a mask holds only this thread's
    signals, and the kernel hands a process's signal to any thread that does not mask it
    (numpy's BLAS threads), whose C handler would still make Python raise here.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []
    saved = {s: signal.getsignal(s) for s in _HELD}
    for s, old in saved.items():
        if old is not signal.SIG_IGN and old is not None:
            signal.signal(s, lambda signum, frame: got.append(signum))
    try:
        yield
    finally:
        for s, old in saved.items():
            if old is not None:
                signal.signal(s, old)
        for s in dict.fromkeys(got):
            old = saved[s]
            if callable(old):
                old(s, None)  # KeyboardInterrupt, or a deferred write's record of it
            elif old == signal.SIG_DFL:
                signal.raise_signal(s)  # what the signal would have done


def size_estimate(n_signals: int, n_steps: int) -> tuple[int, int, int]:
    """(low, high, raw) bytes of the signals.h5 of a run of ``n_steps``."""
    raw = n_signals * n_steps * 8
    return int(raw * RATIO_RANGE[0]), int(raw * RATIO_RANGE[1]), raw


def _mb(n: float) -> str:
    return f"{n / 1e9:.1f} GB" if n >= 1e9 else f"{n / 1e6:.0f} MB"


def announcement(n_signals: int, n_steps: int, where: Path) -> str | None:
    """The line said before a run whose signals.h5 may exceed :data:`ANNOUNCE_BYTES`."""
    low, high, raw = size_estimate(n_signals, n_steps)
    if high <= ANNOUNCE_BYTES:
        return None
    return (f"signals.h5: {n_signals} signals x {n_steps:,} steps, about {_mb(low)} to "
            f"{_mb(high)} ({_mb(raw)} uncompressed), written to {where} as the run goes")


class SignalWriter:
    """signals.h5 of one run, appended block by block; a context manager that closes it.

    The datasets are those :func:`~shaketable.output.files.write_run` writes (same names,
    values, units and file attributes), only chunked and resizable. The file says
    ``partial = true`` until :meth:`finish` writes the run's attributes.
    """

    def __init__(self, path: Path, names: Sequence[str],
                 buffer_steps: int | None = None) -> None:
        from shaketable.output.files import _unit

        self.path = Path(path)
        self.names = tuple(names)
        self.buffer_steps = BUFFER_STEPS if buffer_steps is None else int(buffer_steps)
        if self.buffer_steps < 2 * KEEP_STEPS:
            raise ValueError(f"buffer_steps {self.buffer_steps}: expected at least "
                             f"{2 * KEEP_STEPS} (twice the steps kept for the camera)")
        self.length = 0  # steps on disk
        self._extra: dict[str, np.ndarray] = {}
        with signals_held():
            self._h5: h5py.File | None = h5py.File(self.path, "w")
            for name in self.names:
                ds = self._h5.create_dataset(name, shape=(0,), maxshape=(None,), dtype="f8",
                                             chunks=(CHUNK_STEPS,), **COMPRESSION)
                ds.attrs["unit"] = _unit(name)
            self._h5.attrs["partial"] = True  # until finish(): a killed run's file says so
            self._h5.flush()
        self._datasets = [self._h5[name] for name in self.names]

    def __enter__(self) -> SignalWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def _file(self) -> h5py.File:
        if self._h5 is None:
            raise ValueError(f"{self.path} is closed")
        return self._h5

    def append(self, block: np.ndarray) -> None:
        """Append ``block`` (one row per signal, one column per step) and flush the file."""
        from shaketable.output.folders import test_pause

        m = block.shape[1]
        if m == 0:
            return
        n0, n1 = self.length, self.length + m
        with signals_held():
            for ds, row in zip(self._datasets, block, strict=True):
                ds.resize((n1,))
                ds[n0:n1] = row
            self._file.flush()
            self.length = n1
        test_pause("chunk")

    def read(self, name: str) -> np.ndarray:
        """The whole signal ``name`` as written (not cached: a 2-hour run's is 58 MB)."""
        if name in self._extra:
            return self._extra[name]
        return self._file[name][...]

    def signals(self) -> StreamedSignals:
        return StreamedSignals(self)

    def finish(self, meta: dict[str, Any]) -> None:
        """Write the signals set after the run (``retarget``) and the run's attributes, as
        write_run does; the file stays open for reading."""
        from shaketable.output.files import _unit

        h5 = self._file
        with signals_held():
            for name, values in self._extra.items():
                if name in h5 and h5[name].shape == values.shape:
                    h5[name][...] = values
                    continue
                if name in h5:
                    del h5[name]
                ds = h5.create_dataset(name, data=values, **COMPRESSION)
                ds.attrs["unit"] = _unit(name)
            for k, v in meta.items():
                if isinstance(v, str | int | float | bool):
                    h5.attrs[k] = v
            h5.attrs["partial"] = bool(meta.get("partial", False))
            h5.flush()

    def close(self) -> None:
        if self._h5 is not None:
            with signals_held():
                self._h5.close()
                self._h5 = None


class StreamedSignals(MutableMapping[str, np.ndarray]):
    """A streamed run's signals by name, read from its signals.h5 when asked for.

    Setting a signal (``lab.drive_file.retarget``) keeps it in memory until
    :meth:`SignalWriter.finish` writes it.
    """

    def __init__(self, writer: SignalWriter) -> None:
        self._writer = writer

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._writer.names and name not in self._writer._extra:
            raise KeyError(name)
        return self._writer.read(name)

    def __setitem__(self, name: str, value: np.ndarray) -> None:
        self._writer._extra[name] = np.asarray(value)

    def __delitem__(self, name: str) -> None:
        raise TypeError("a streamed run's signals cannot be removed")

    def __iter__(self) -> Iterator[str]:
        yield from self._writer.names
        yield from (n for n in self._writer._extra if n not in self._writer.names)

    def __len__(self) -> int:
        return len(set(self._writer.names) | set(self._writer._extra))

    def __contains__(self, name: object) -> bool:
        return name in self._writer.names or name in self._writer._extra
