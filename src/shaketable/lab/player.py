"""Where the lab's runs are played: the twin in process, or a table behind the rig protocol.

``identify`` and ``iterate`` play one reference per run (the excitation, the target as it is,
each pass's drive) through a player's ``play(reference, seed)``. :class:`TwinPlayer` is one
``simulate()`` call. :class:`RigPlayer` is one armed run of ``shaketable rig run``'s loop
(``rig.rtloop.run_on_rig``: handshake, pretest, arming, interlocks, ramp in and out, disarm);
a run that does not reach its end (a failed pretest, a safety stop, a rig that stops
answering, an interrupt) raises :class:`PlaybackStoppedError`, and the caller keeps the runs that
completed.

Against a virtual rig each run's HELLO asks for the noise of ``seed`` (the rig's own seed plus
the offset from the first run's seed), so that in lock step a pass draws what the twin's pass
with the same seed draws; a real rig has no seed and ignores it.
"""

from __future__ import annotations

import sys
from typing import Any, TextIO

from shaketable.errors import ShaketableError
from shaketable.lab.twin import default_twin, run_reference


class PlaybackStoppedError(ShaketableError):
    """A run on the rig did not reach its end; ``exit_code`` 3 (stop) or 130 (interrupt)."""

    def __init__(self, reason: str, exit_code: int, report: dict[str, Any] | None = None
                 ) -> None:
        super().__init__(reason)
        self.exit_code = exit_code
        self.report = report or {}


class TwinPlayer:
    """The twin's closed loop (``runner.simulate``) with fixed controller and options."""

    def __init__(self, cfg: Any, *, controller: str = "pid", estimator: str = "none",
                 structure: bool = False, options: dict[str, Any] | None = None) -> None:
        self.cfg, self.controller, self.estimator = cfg, controller, estimator
        self.structure, self.options = structure, dict(options or {})

    @property
    def where(self) -> dict[str, Any]:
        """What a drive file records of where it was iterated."""
        return {"played_on": "twin", "twin": str(self.options.get("twin") or default_twin()),
                "plant_seed": self.options.get("plant_seed")}

    def play(self, reference: Any, seed: int, meta: dict[str, Any] | None = None) -> Any:
        return run_reference(reference, self.cfg, controller=self.controller,
                             estimator=self.estimator, structure=self.structure, seed=seed,
                             options=self.options, meta=meta)


class RigPlayer:
    """One armed run on the rig at ``url`` per ``play``; the rig's identity from its WELCOME."""

    def __init__(self, url: str, cfg: Any, *, controller: str = "pid", estimator: str = "none",
                 structure: bool = False, seed: int = 0, camera: str = "model",
                 realtime: bool = True, log: TextIO | None = None) -> None:
        from shaketable.rig.address import resolve_rig_url

        self.url = url
        self.host, self.port = resolve_rig_url(url)
        self.cfg, self.controller, self.estimator = cfg, controller, estimator
        self.structure, self.seed, self.camera, self.realtime = structure, seed, camera, realtime
        self.log = log or sys.stderr
        self.identity = ""  # the rig's description from its WELCOME, once a run has begun
        self.runs: list[dict[str, Any]] = []  # per armed run: timing, link, pretest, where

    @property
    def where(self) -> dict[str, Any]:
        return {"played_on": "rig", "rig": self.identity, "rig_url": self.url}

    def play(self, reference: Any, seed: int, meta: dict[str, Any] | None = None) -> Any:
        from shaketable.rig.client import RigError
        from shaketable.rig.measured import measured_view
        from shaketable.rig.protocol import ProtocolError
        from shaketable.rig.rtloop import PretestError, run_on_rig

        if seed < self.seed:
            raise ValueError(f"seed {seed} below the first run's {self.seed}")
        run_no = len(self.runs) + 1
        try:
            rr = run_on_rig(self.host, self.port, reference, self.cfg,
                            controller=self.controller, estimator=self.estimator,
                            camera=self.camera, realtime=self.realtime, log=self.log,
                            noise_offset=seed - self.seed)
        except PretestError as exc:
            code = 130 if exc.report.get("interrupted") else 3
            raise PlaybackStoppedError(f"run {run_no}: pretest failed, not armed: {exc}", code,
                                  {"pretest": exc.report}) from None
        except (RigError, ProtocolError) as exc:
            if not self.runs:
                raise  # no rig there at all: the user's address, as `rig run` says it
            raise PlaybackStoppedError(f"run {run_no}: {exc}", 3) from None
        self.identity = rr.rig
        record = {"run": run_no, "seed": seed, "rig": rr.rig, "timing": rr.timing,
                  "link": rr.link, "pretest": rr.pretest.get("verdict"),
                  "safety_stop": rr.safety_stop}
        self.runs.append(record)
        if rr.exit_code:
            raise PlaybackStoppedError(f"run {run_no}: safety stop: {rr.safety_stop}", rr.exit_code,
                                  record)
        result, record["samples_filled"] = run_window(rr, reference)
        result.meta.update(meta or {}, structure=self.structure, seed=seed)
        # The twin's truth only from a virtual rig that sends it; a table is measured.
        return result if result.meta.get("truth") else measured_view(result)


# The signals the lab reads (identify, iterate, the achieved files), the truth's and the
# measured ones: a step whose sample was lost is interpolated in these.
FILLED = ("x_m", "v_m_s", "a_m_s2", "enc_x_m", "v_hat_m_s", "acc_meas_m_s2",
          "torque_cmd_n_m", "iq_a", "iq_ref_a")


def run_window(rr: Any, reference: Any) -> tuple[Any, int]:
    """The record's steps of a completed rig run as a regular 1 kHz series, and the number of
    steps whose sample never arrived (interpolated linearly in ``FILLED``).

    A wall-clock run loses samples now and then (link losses, late wake-ups: ``link`` in its
    record); the spectra of identify and iterate need every step. The reference rows are the
    reference played, the time its steps'. In lock step nothing is lost and nothing changes."""
    import numpy as np

    from shaketable.sim.loop import SIGNALS
    from shaketable.sim.result import RunResult

    n = int(np.asarray(reference.x_m).size)
    i0 = rr.record_start
    full = rr.full_signals
    sig = {name: np.full(n, np.nan) for name in SIGNALS}
    for name in SIGNALS:
        got = np.asarray(full[name][i0:i0 + n], dtype=float)
        sig[name][:got.size] = got
    missing = ~np.isfinite(sig["t_s"])
    sig["t_s"] = np.arange(n) * reference.dt_s
    for name, ref in (("x_ref_m", reference.x_m), ("v_ref_m_s", reference.v_m_s),
                      ("a_ref_m_s2", reference.a_m_s2)):
        sig[name] = np.asarray(ref, dtype=float).copy()
    if missing.any():
        idx = np.arange(n)
        for name in FILLED:
            v = sig[name]
            good = ~missing & np.isfinite(v)
            if good.any():
                v[missing] = np.interp(idx[missing], idx[good], v[good])
    meta = {**rr.result.meta, "steps": n, "samples_filled": int(missing.sum())}
    return RunResult(sig, meta), int(missing.sum())
