"""The live run the dashboard shows: started, watched and aborted from here, run elsewhere.

Why the dashboard starts the run (and not the other way round, ``rig run --dashboard``): the
page needs one place that knows whether a run is going, where its ring is and how to stop it,
and the operator needs the runs view before and after a run. So the dashboard process is the
long-lived one, and each live run is a child process of it:

- ``virtual``: a virtual rig (``shaketable rig virtual``, the twin at 1 kHz on the wall clock,
  or in lock step with ``lockstep``) and the real-time controller against it (``shaketable
  rig run --tap RING``), each in its own process, as on a table. The controller's loop fills
  the ring (rig/tap.py); the web server only reads it. The loop never shares an
  interpreter (or its GIL) with the web server: a thread of this process would be held up by
  the server's Python code for up to the interpreter's switch interval (5 ms) at every
  wake-up.
- ``sim``: a batch simulation (``shaketable run``) first, then its signals.h5 played into a
  ring at real-time pace by a thread here (nothing moves, so a thread is good enough).
- ``replay``: an existing run folder played the same way.

Abort: for a rig run, SIGTERM to the controller process, which is the rig code's own controlled
stop (rig/rtloop.py ``_Stop``: the reference ramps down from the estimated velocity at
``safety.ramp_down_accel_m_s2``, holds ``settle_s``, the drive is disabled, the folder is
written marked partial with ``detector: interrupt``). For a replay: the playback stops.
"""

from __future__ import annotations

import contextlib
import json
import math
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from shaketable import choices
from shaketable.rig.tap import COLUMNS, N_COLUMNS, C, TapReader, TapWriter, default_tap_path

CLI = [sys.executable, "-m", "shaketable.cli.main"]
SOURCES = ("virtual", "sim", "replay")
CONTROLLERS = tuple(choices.CONTROLLERS)
# The paper's five: the live view draws their R and Q.
ESTIMATORS = tuple(choices.PAPER_ESTIMATORS)


@dataclass
class LiveOptions:
    """What a live run is: the source, and for a new run its motion and schemes."""

    source: str = "virtual"
    motion: str = "kobe"
    duration_s: float | None = 20.0
    controller: str = "fsmc"
    estimator: str = "aukf"
    load_feedback: str | None = None  # none, filter or dob; None: the configuration's
    config: str | None = None  # TOML passed to the run (e.g. relaxed interlocks for a demo)
    watchdog_ms: float = 10.0  # the virtual rig's drive watchdog
    realtime: bool = True
    lockstep: bool = False  # the virtual rig one step per command (no clock: any host keeps up)
    replay: str | None = None  # the run folder (relative to the runs folder) for "replay"
    name: str | None = None  # the run folder's name (default from the options)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> LiveOptions:
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown option(s) {', '.join(unknown)}; expected some of "
                             f"{', '.join(sorted(known))}")
        for key, value in d.items():
            _check_type(key, value)
        o = cls(**d)
        if o.source not in SOURCES:
            raise ValueError(f"source {o.source!r}: expected one of {', '.join(SOURCES)}")
        if o.controller not in CONTROLLERS:
            raise ValueError(f"controller {o.controller!r}: expected one of "
                             f"{', '.join(CONTROLLERS)}")
        if o.estimator not in ESTIMATORS:
            raise ValueError(f"estimator {o.estimator!r}: expected one of "
                             f"{', '.join(ESTIMATORS)}")
        if o.load_feedback is not None and o.load_feedback not in choices.LOAD_FEEDBACK:
            raise ValueError(f"load_feedback {o.load_feedback!r}: expected one of "
                             f"{', '.join(choices.LOAD_FEEDBACK)}")
        if o.duration_s is not None and not (math.isfinite(o.duration_s)
                                             and 0 < o.duration_s <= MAX_DURATION_S):
            raise ValueError(f"duration_s {o.duration_s!r}: expected seconds in "
                             f"(0, {MAX_DURATION_S:g}]")
        if not (math.isfinite(o.watchdog_ms) and 1 <= o.watchdog_ms <= 10_000):
            raise ValueError(f"watchdog_ms {o.watchdog_ms!r}: expected 1 to 10000 ms (the "
                             "virtual rig's drive watchdog)")
        if o.source == "replay" and not o.replay:
            raise ValueError("source 'replay' needs 'replay': the run folder to play")
        if o.name is not None and not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", o.name):
            raise ValueError(f"name {o.name!r}: expected letters, digits, '.', '_', '-'")
        return o

    def confined(self, runs_dir: Path) -> LiveOptions:
        """These options with ``motion`` and ``config`` checked for a request from the page:
        a built-in record name, or a file under the runs folder or the package's data
        (relative paths are taken from the runs folder); a path is given on as absolute.
        Whether a refused path exists is not said."""
        motion = self.motion if _builtin_motion(self.motion) else \
            _confined_path("motion", self.motion, runs_dir)
        config = None if self.config is None else \
            _confined_path("config", self.config, runs_dir)
        return replace(self, motion=motion, config=config)


def _to_terminal(who: str, err: str) -> None:
    lines = [ln for ln in err.splitlines() if ln.strip()][-5:]
    for ln in lines:
        sys.stderr.write(f"dashboard: {who}: {ln}\n")
    sys.stderr.flush()


MAX_DURATION_S = 3600.0
MAX_TEXT = 1024
# The JSON types of each option (bool is no number here, though Python says it is an int).
_TYPES: dict[str, tuple[type, ...]] = {
    "source": (str,), "motion": (str,), "duration_s": (int, float, type(None)),
    "controller": (str,), "estimator": (str,), "load_feedback": (str, type(None)),
    "config": (str, type(None)),
    "watchdog_ms": (int, float), "realtime": (bool,), "lockstep": (bool,),
    "replay": (str, type(None)),
    "name": (str, type(None)),
}


def _check_type(key: str, value: Any) -> None:
    want = _TYPES[key]
    if (isinstance(value, bool) and bool not in want) or not isinstance(value, want):
        names = " or ".join("null" if t is type(None) else
                            {"str": "a string", "int": "a number", "float": "a number",
                             "bool": "true or false"}[t.__name__] for t in want)
        raise ValueError(f"{key}: a JSON {type(value).__name__}, expected "
                         f"{' or '.join(dict.fromkeys(names.split(' or ')))}")
    if isinstance(value, str) and (len(value) > MAX_TEXT or "\0" in value):
        raise ValueError(f"{key}: expected a name or path of at most {MAX_TEXT} characters "
                         "without NUL")


def _builtin_motion(name: str) -> bool:
    """A built-in record's name, and no file of that name where the run would look first."""
    from shaketable.errors import ShaketableError
    from shaketable.motions.library import entry

    if Path(name).exists():
        return False
    try:
        entry(name)
    except ShaketableError:
        return False
    return True


def _confined_path(key: str, text: str, runs_dir: Path) -> str:
    data_dir = Path(__file__).resolve().parent.parent / "data"
    roots = [Path(runs_dir).resolve(), data_dir]
    p = Path(text)
    p = (p if p.is_absolute() else roots[0] / p).resolve()
    if not any(p == r or r in p.parents for r in roots):
        what = "a built-in record name (shaketable motions list) or " if key == "motion" \
            else ""
        raise ValueError(f"{key} {text!r}: expected {what}a file under the runs folder "
                         f"{roots[0]} or the package's data")
    return str(p)


@dataclass
class LiveState:
    state: str = "idle"  # idle, starting, running, stopping, done, failed
    source: str | None = None
    run: str | None = None  # the run folder, relative to the runs folder
    tap: str | None = None
    message: str = ""
    exit_code: int | None = None
    summary: dict[str, Any] | None = None
    started_at: float | None = None
    abort_requested: bool = False
    generation: int = 0  # bumped at every start: the page's cue to reset its plots
    log: list[str] = field(default_factory=list)


class LiveManager:
    """One live run at a time; thread-safe (the web server's tasks and the watcher thread)."""

    def __init__(self, runs_dir: Path) -> None:
        self.runs_dir = Path(runs_dir)
        self.st = LiveState()
        self._lock = threading.Lock()
        self._rig: subprocess.Popen | None = None
        self._run: subprocess.Popen | None = None
        self._stop_replay = threading.Event()
        self._thread: threading.Thread | None = None
        self._reader: TapReader | None = None
        self._rig_err: Any = None

    # -- queries ---------------------------------------------------------------------------

    def status(self) -> dict[str, Any]:
        with self._lock:
            s = self.st
            state, message = s.state, s.message
            if state == "running" and not self._armed(s.tap):
                # The run's process is up but has not armed: imports, kernels, the pretest.
                state = "starting"
                message = message or "not armed yet: warming up and pretest"
            return {"state": state, "source": s.source, "run": s.run, "tap": s.tap,
                    "message": message, "exit_code": s.exit_code, "summary": s.summary,
                    "abort_requested": s.abort_requested, "generation": s.generation,
                    "log": s.log[-20:]}

    def _armed(self, tap: str | None) -> bool:
        """Has the run written its first row (it writes rows only once armed)?"""
        if not tap:
            return False
        if self._reader is None or str(self._reader.path) != tap:
            try:
                self._reader = TapReader(Path(tap))
            except (OSError, ValueError):  # not there yet, or still being sized
                return False
        return self._reader.written > 0

    @property
    def tap_path(self) -> Path | None:
        with self._lock:
            return Path(self.st.tap) if self.st.tap else None

    @property
    def busy(self) -> bool:
        with self._lock:
            return self.st.state in ("starting", "running", "stopping")

    # -- control ---------------------------------------------------------------------------

    def start(self, opts: LiveOptions) -> dict[str, Any]:
        with self._lock:
            if self.st.state in ("starting", "running", "stopping"):
                raise RuntimeError(f"a live run is already {self.st.state} ({self.st.run}); "
                                   "abort it or wait for it to end")
            name = opts.name or self._default_name(opts)
            if opts.source != "replay" and (self.runs_dir / name).exists():
                raise FileExistsError(f"run folder {name!r} exists in the runs folder: give "
                                      "another name (it is not replaced)")
            self._remove_tap(self.st.tap)
            gen = self.st.generation + 1
            self.st = LiveState(state="starting", source=opts.source, run=name,
                                started_at=time.time(), generation=gen,
                                tap=str(default_tap_path(f"{gen}")))
            self._stop_replay.clear()
        target = {"virtual": self._run_virtual, "sim": self._run_sim,
                  "replay": self._run_replay}[opts.source]
        self._thread = threading.Thread(target=self._guard, args=(target, opts, name),
                                        name="live-run", daemon=True)
        self._thread.start()
        return self.status()

    def abort(self) -> dict[str, Any]:
        """The operator's abort: the controlled stop of the rig code (see the module doc)."""
        with self._lock:
            if self.st.state not in ("starting", "running"):
                raise RuntimeError(f"no run to abort (state {self.st.state})")
            self.st.abort_requested = True
            self.st.state = "stopping"
            self.st.message = "abort requested: ramping down"
            run = self._run
        if run is not None and run.poll() is None:
            run.send_signal(signal.SIGTERM)
        self._stop_replay.set()
        return self.status()

    def shutdown(self) -> None:
        """The dashboard is closing: stop a run the controlled way, then the rig."""
        if self.busy:
            with contextlib.suppress(RuntimeError):
                self.abort()
        if self._thread is not None:
            self._thread.join(timeout=30)
        for p in (self._run, self._rig):
            if p is not None and p.poll() is None:
                p.terminate()
                with contextlib.suppress(subprocess.TimeoutExpired):
                    p.wait(10)

        self._remove_tap(self.st.tap)

    @staticmethod
    def _remove_tap(tap: str | None) -> None:
        """A finished run's ring (readers that still map it keep their copy)."""
        if tap:
            for p in (Path(tap), Path(tap + ".json")):
                with contextlib.suppress(OSError):
                    p.unlink()

    def wait(self, timeout_s: float) -> bool:
        """Wait for the live run to end (tests, scripts); True if it did."""
        t = self._thread
        if t is None:
            return True
        t.join(timeout_s)
        return not t.is_alive()

    # -- internals -------------------------------------------------------------------------

    def _default_name(self, o: LiveOptions) -> str:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        if o.source == "replay":
            return f"replay-{Path(str(o.replay)).name}-{stamp}"
        kind = "rig" if o.source == "virtual" else "sim"
        lf = f"-lf-{o.load_feedback}" if o.load_feedback is not None else ""
        return f"live-{kind}-{Path(o.motion).stem}-{o.controller}-{o.estimator}{lf}-{stamp}"

    def _note(self, text: str) -> None:
        with self._lock:
            self.st.log.append(text)

    def _set(self, **kw: Any) -> None:
        with self._lock:
            for k, v in kw.items():
                setattr(self.st, k, v)

    def _guard(self, target, opts: LiveOptions, name: str) -> None:
        try:
            target(opts, name)
        except Exception as exc:  # the page must learn why; the server must go on
            self._set(state="failed", message=f"{type(exc).__name__}: {exc}")
        finally:
            for p in (self._rig,):
                if p is not None and p.poll() is None:
                    p.terminate()
                    with contextlib.suppress(subprocess.TimeoutExpired):
                        p.wait(10)
            if self._rig_err is not None:
                self._rig_err.close()
                self._rig_err = None

    def _run_args(self, o: LiveOptions) -> list[str]:
        a = ["--motion", o.motion, "--controller", o.controller, "--estimator", o.estimator]
        if o.load_feedback is not None:
            a += ["--load-feedback", o.load_feedback]
        if o.duration_s is not None:
            a += ["--duration", f"{o.duration_s:g}"]
        if o.config:
            a += ["--config", o.config]
        return a

    def _run_virtual(self, o: LiveOptions, name: str) -> None:
        rig_cmd = [*CLI, "rig", "virtual", "--port", "0", "--watchdog-ms", f"{o.watchdog_ms:g}"]
        if o.config:
            rig_cmd += ["--config", o.config]
        if not o.realtime:
            rig_cmd.append("--no-realtime")
        if o.lockstep:
            rig_cmd.append("--lockstep")
        # Open while the rig runs (its error, if it fails to start); closed with it in _guard.
        rig_err = self._rig_err = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115
        self._rig = subprocess.Popen(rig_cmd, stdout=subprocess.PIPE, stderr=rig_err, text=True)
        port = None
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and port is None:
            line = self._rig.stdout.readline() if self._rig.stdout else ""
            if not line and self._rig.poll() is not None:
                rig_err.seek(0)
                _to_terminal("the virtual rig", rig_err.read())
                raise RuntimeError(f"the virtual rig exited (code {self._rig.returncode}); "
                                   "its error is in the dashboard's terminal")
            m = re.search(r"udp://[\d.]+:(\d+)", line)
            if m:
                port = int(m.group(1))
        if port is None:
            raise RuntimeError("the virtual rig did not say where it listens")
        self._note(f"virtual rig on udp://127.0.0.1:{port}")
        with self._lock:
            aborted = self.st.abort_requested
            tap = self.st.tap
        if aborted:
            self._set(state="done", message="aborted before the run started")
            return
        cmd = [*CLI, "rig", "run", "--rig", f"udp://127.0.0.1:{port}", *self._run_args(o),
               "--json", "--out", str(self.runs_dir / name), "--tap", str(tap)]
        if not o.realtime:
            cmd.append("--no-realtime")
        self._run = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True)
        with self._lock:
            if self.st.state == "starting":
                self.st.state = "running"
            aborted = self.st.abort_requested
        if aborted:  # the abort came while the rig was starting
            self._run.send_signal(signal.SIGTERM)
        out, err = self._run.communicate()
        self._finish(self._run.returncode, out, err)

    def _finish(self, code: int, out: str, err: str) -> None:
        summary = None
        with contextlib.suppress(ValueError):
            if out.strip().startswith("{"):
                summary = json.loads(out.strip().splitlines()[-1])
        if summary is not None and summary.get("safety_stop"):
            msg = f"safety stop: {summary['safety_stop']}"
        elif code == 0:
            msg = "completed"
        else:
            # Its error line can quote the files it was given: it goes to the operator's
            # terminal, never to a page.
            _to_terminal("the live run", err)
            msg = (f"the run ended with exit code {code}"
                   f"{' before writing results' if summary is None else ''}; its error is in "
                   "the dashboard's terminal")
        self._set(state="done" if summary is not None else "failed", exit_code=code,
                  summary=summary, message=msg)

    def _run_sim(self, o: LiveOptions, name: str) -> None:
        out_dir = self.runs_dir / name
        p = subprocess.Popen([*CLI, "run", *self._run_args(o), "--json", "--out", str(out_dir)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self._run = p
        self._note("simulating (batch), then playing it at real-time pace")
        out, err = p.communicate()
        if p.returncode != 0 or self._stop_replay.is_set():
            self._finish(p.returncode, out, err)
            return
        self._replay(out_dir, name)

    def _run_replay(self, o: LiveOptions, name: str) -> None:
        from shaketable.dashboard.runs import resolve

        self._replay(resolve(self.runs_dir, str(o.replay)), name)

    def _replay(self, run_dir: Path, name: str) -> None:
        import h5py

        with h5py.File(run_dir / "signals.h5", "r") as h5:
            data = {k: np.asarray(h5[k][()], dtype=np.float64) for k in h5
                    if k in C or k == "phase"}
        n = data["t_s"].size
        block = np.full((n, N_COLUMNS), np.nan)
        for k, v in data.items():
            if k in C:
                block[:, C[k]] = v
        block[:, C["step"]] = np.arange(n)
        block[:, C["phase"]] = data.get("phase", np.ones(n))
        with self._lock:
            tap = Path(str(self.st.tap))
        from shaketable.rig.rtloop import PHASES  # the loop's phases, named as a rig run's

        w = TapWriter(tap)
        w.write_meta({"source": "replay", "run": str(run_dir.name), "period_s": 1e-3,
                      "record_start_step": 0, "thresholds": None,
                      "detectors": [], "phases": list(PHASES)})
        self._set(state="running", run=str(run_dir.relative_to(self.runs_dir)
                                            if self.runs_dir in run_dir.parents else name))
        t0 = time.monotonic_ns()
        i = 0
        chunk_ns = 5_000_000  # write the rows due every 5 ms (a replay needs no 1 kHz wake)
        while i < n and not self._stop_replay.is_set():
            now = time.monotonic_ns()
            due = min(n, (now - t0) // 1_000_000 + 1)
            while i < due:
                late_us = (now - t0 - i * 1_000_000) / 1e3
                w.write_block_row(block[i], late_us)
                i += 1
            time.sleep(chunk_ns * 1e-9)
        w.finish()
        stopped = self._stop_replay.is_set()
        self._set(state="done", exit_code=0,
                  message=("replay stopped by the operator" if stopped
                           else f"replay of {run_dir.name} finished"))


__all__ = ["COLUMNS", "LiveManager", "LiveOptions"]
