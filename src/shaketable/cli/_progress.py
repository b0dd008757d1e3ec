"""Progress of a long command, always on stderr (stdout stays the command's result).

On a terminal a bar (rich) shows the phase, the count and the time left. Anywhere else (a log,
a pipe, a scheduler) a plain line is written every ``SHAKETABLE_PROGRESS_S`` seconds (default 5)
by a clock thread, so a phase that reports nothing for a while (compiling the kernels, writing
the results) still shows that the command is alive; a command done within the first interval
writes none.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from typing import IO, Any

INTERVAL_ENV = "SHAKETABLE_PROGRESS_S"
DEFAULT_INTERVAL_S = 5.0


def interval_s() -> float:
    """Seconds between two plain progress lines (``SHAKETABLE_PROGRESS_S``, default 5)."""
    text = os.environ.get(INTERVAL_ENV, "")
    try:
        value = float(text)
    except ValueError:
        return DEFAULT_INTERVAL_S
    return value if value > 0 else DEFAULT_INTERVAL_S


def _clock(seconds: float) -> str:
    m, s = divmod(int(seconds), 60)
    return f"{m}:{s:02d}"


class Progress:
    """``with Progress("run kobe", total=n, unit="steps", phase="simulating") as p:
    p.update(done=k)``.

    ``phase`` says what is going on ("compiling the loop's kernels", "simulating", "writing
    signals.h5"), ``done`` / ``total`` count ``unit``; both are optional (a phase alone shows
    the time elapsed). ``stream`` and ``terminal`` default to stderr and whether it is one.
    """

    def __init__(self, label: str, total: int | None = None, unit: str = "", *,
                 phase: str = "", stream: IO[str] | None = None,
                 terminal: bool | None = None, every_s: float | None = None) -> None:
        self.label = label
        self.unit = unit
        self.stream = sys.stderr if stream is None else stream
        self.terminal = self.stream.isatty() if terminal is None else terminal
        self.every_s = interval_s() if every_s is None else every_s
        self._state: dict[str, Any] = {"phase": phase, "done": 0, "total": total}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._bar: Any = None
        self._task: Any = None
        self._started = 0.0

    def __enter__(self) -> Progress:
        self._started = time.perf_counter()
        if self.terminal:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )
            from rich.progress import Progress as RichProgress

            self._bar = RichProgress(
                TextColumn("[bold]{task.description}[/] {task.fields[phase]}"), BarColumn(),
                TextColumn("{task.fields[count]}"), TimeElapsedColumn(),
                TimeRemainingColumn(), console=Console(file=self.stream, force_terminal=True),
                transient=True)
            self._bar.__enter__()
            self._task = self._bar.add_task(self.label, total=self._state["total"],
                                            phase=self._state["phase"], count="")
        else:
            self._thread = threading.Thread(target=self._tick, name="progress", daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if self._bar is not None:
            self._bar.__exit__(None, None, None)
            self._bar = None

    def update(self, done: int | None = None, total: int | None = None,
               phase: str | None = None, unit: str | None = None) -> None:
        """Record what is done; the bar redraws, the plain line takes it at its next tick."""
        with self._lock:
            for key, value in (("done", done), ("total", total), ("phase", phase)):
                if value is not None:
                    self._state[key] = value
            if unit is not None:
                self.unit = unit
            state = dict(self._state)
        if self._bar is not None:
            self._bar.update(self._task, completed=state["done"], total=state["total"],
                             phase=state["phase"], count=self._count(state))

    def _count(self, state: dict[str, Any]) -> str:
        total, done = state["total"], state["done"]
        if not done:  # nothing counted yet (compiling, starting): the phase says it
            return ""
        if not total:
            return f"{done:,} {self.unit}".strip()
        return f"{done:,}/{total:,} {self.unit}".strip()

    def line(self) -> str:
        """The plain progress line: 'run kobe: simulating 12,000/44,951 steps (27 %), 0:05'."""
        with self._lock:
            state = dict(self._state)
        parts = [p for p in (state["phase"], self._count(state)) if p]
        if state["total"] and state["done"]:
            parts.append(f"({100.0 * state['done'] / state['total']:.0f} %)")
        elapsed = _clock(time.perf_counter() - self._started)
        return f"{self.label}: {' '.join(parts)}, {elapsed} elapsed".replace(": ,", ":")

    def _tick(self) -> None:
        while not self._stop.wait(self.every_s):
            self.stream.write(self.line() + "\n")
            self.stream.flush()
