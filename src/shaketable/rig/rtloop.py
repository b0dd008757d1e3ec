"""The real-time controller against a rig: handshake, pretest, arm, ramp in, run, ramp out.

Each cycle (1 ms, absolute deadlines on CLOCK_MONOTONIC, sleep then spin): take the newest
sample (older ones are stale and dropped, lost ones counted), the compiled ``controller_step``
(the same function the batch loop runs), the interlocks (sim/safety.py), the command back.
Every array is allocated before the loop; every cycle's wake lateness, compute time and round
trip go into a preallocated ring. In lock step (a virtual rig advancing one step per command)
there is no clock: timing checks are skipped and said so, and the run is the batch run.
"""

from __future__ import annotations

import math
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from shaketable import choices
from shaketable.errors import EXIT_INTERRUPTED, EXIT_SAFETY_STOP
from shaketable.feedback import FB, N_REF, RF
from shaketable.rig import protocol as proto
from shaketable.rig.client import U4, RigClient, decode_sample
from shaketable.rig.realtime import (
    default_cpu,
    freeze_gc,
    now_ns,
    release_realtime,
    setup_realtime,
    sleep_until,
    thaw_gc,
)
from shaketable.rig.tap import write_row
from shaketable.sensors.accelerometer import AP
from shaketable.sim import safety as sf
from shaketable.sim.config import TwinConfig
from shaketable.sim.controller_step import (
    CP,
    N_CS,
    ControllerSide,
    controller_step,
    step_work,
)
from shaketable.sim.datagram import CMD, N_SAMPLE, SMP, ST_LIMIT_NEG, ST_LIMIT_POS
from shaketable.sim.loop import LG, N_SIGNALS, SIGNALS, log_step
from shaketable.sim.result import RunResult
from shaketable.sim.runner import (
    CONTROL_DT_S,
    LoopComponents,
    build_camera,
    build_controller,
    build_estimator,
    controller_side,
    true_measurement_variances,
)
from shaketable.sim.twin import N_TRUTH
from shaketable.slots import codes

PERIOD_NS = 1_000_000
SAMPLE_WAIT_NS = 500_000  # after its wake-up a cycle waits this long for its sample
DEADLINE_NS = 600_000  # its command must be sent by then (the rig's window is 700 us)
LOCKSTEP_TIMEOUT_S = 0.05  # lock step: a sample not back in this long is lost (resend)
LOCKSTEP_PRETEST = 150  # lock step: idle exchanges before arming (camera frames arrive)
# The plan's phases, numbered in this order (the tap's PHASE column, the run's phase signal).
PHASES = ("ramp_in", "run", "ramp_out", "ramp_down")
PH = codes("Phase", PHASES)
RAMP_DOWN_MAX_S = 3.0


class PretestError(Exception):
    def __init__(self, reason: str, report: dict[str, Any]) -> None:
        super().__init__(reason)
        self.report = report


@dataclass
class RigRun:
    """What ``run_on_rig`` returns: the result (run window), its extras, the exit status."""

    result: RunResult
    timing: dict[str, Any]
    pretest: dict[str, Any]
    realtime: dict[str, str]
    link: dict[str, Any]
    safety_stop: str | None
    detector: str | None
    exit_code: int
    full_signals: dict[str, np.ndarray] = field(default_factory=dict)
    rig: str = ""
    record_start: int = 0  # the column of full_signals where the record's first step is
    lateness_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    compute_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    filter_input: str = "voltage"  # the filters' model input the run used (from the handshake)


def _pct(a: np.ndarray, q: float) -> float:
    return float(np.percentile(a, q)) if a.size else float("nan")


def timing_summary(lateness_ns: np.ndarray, compute_ns: np.ndarray, rtt_ns: np.ndarray,
                   missed: int, cycles: int, lockstep: bool) -> dict[str, Any]:
    rtt = rtt_ns[rtt_ns >= 0]
    out: dict[str, Any] = {
        "p50_lateness_us": None if lockstep else _pct(lateness_ns, 50) / 1e3,
        "p99_lateness_us": None if lockstep else _pct(lateness_ns, 99) / 1e3,
        "max_lateness_us": None if lockstep else (float(lateness_ns.max()) / 1e3
                                                  if lateness_ns.size else None),
        "missed_deadlines": int(missed),
        "cycles": int(cycles),
        "p50_compute_us": _pct(compute_ns, 50) / 1e3,
        "p99_compute_us": _pct(compute_ns, 99) / 1e3,
        "max_compute_us": float(compute_ns.max()) / 1e3 if compute_ns.size else None,
        "p50_round_trip_us": _pct(rtt, 50) / 1e3 if rtt.size else None,
        "p99_round_trip_us": _pct(rtt, 99) / 1e3 if rtt.size else None,
        "max_round_trip_us": float(rtt.max()) / 1e3 if rtt.size else None,
        "mode": "lockstep: no clock, lateness not measured" if lockstep else "wall clock",
    }
    return out


def build_plan(reference: Any, x_start: float, cfg: TwinConfig) -> tuple[np.ndarray, np.ndarray,
                                                                           int]:
    """The reference played on the rig: a ramp from the measured position to the record's
    start (none if already there), the record, a ramp home, a dwell at rest.
    Returns (3 x m reference, phase per step, index of the record's first step)."""
    sp = cfg.safety
    ref = np.vstack([reference.x_m, reference.v_m_s, reference.a_m_s2]).astype(np.float64)
    x0 = float(ref[RF.X, 0])
    ramp_in = (sf.cosine_move(x_start, x0, sp.ramp_velocity_m_s, sp.ramp_accel_m_s2,
                             CONTROL_DT_S) if abs(x_start - x0) > sp.ramp_tolerance_m
               else np.zeros((N_REF, 0)))
    x_end, v_end = float(ref[RF.X, -1]), float(ref[RF.V, -1])
    stop = np.zeros((N_REF, 0))
    if v_end != 0.0:
        t_stop = abs(v_end) / sp.ramp_accel_m_s2
        m = math.ceil(t_stop / CONTROL_DT_S)
        out = np.zeros((N_REF, m))
        col = np.zeros(N_REF)
        for i in range(m):
            sf.ramp_down_ref(x_end, v_end, sp.ramp_accel_m_s2, (i + 1) * CONTROL_DT_S, col)
            out[:, i] = col
        stop = out
        x_end = float(out[RF.X, -1])
    home = (sf.cosine_move(x_end, 0.0, sp.ramp_velocity_m_s, sp.ramp_accel_m_s2, CONTROL_DT_S)
            if abs(x_end) > sp.ramp_tolerance_m else np.zeros((N_REF, 0)))
    dwell = np.zeros((N_REF, max(1, round(sp.settle_s / CONTROL_DT_S))))
    dwell[RF.X, :] = 0.0 if home.shape[1] or abs(x_end) > sp.ramp_tolerance_m else x_end
    plan = np.ascontiguousarray(np.hstack([ramp_in, ref, stop, home, dwell]))
    phase = np.full(plan.shape[1], PH.RAMP_OUT, dtype=np.int8)
    phase[:ramp_in.shape[1]] = PH.RAMP_IN
    phase[ramp_in.shape[1]:ramp_in.shape[1] + ref.shape[1]] = PH.RUN
    return plan, phase, ramp_in.shape[1]


class _Stop:
    """Ctrl-C and SIGTERM set a flag the loop reads: a controlled ramp-down, not an abort."""

    def __init__(self) -> None:
        self.flag = False
        self._old: dict[int, Any] = {}

    def __enter__(self) -> _Stop:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._handler)
        return self

    def _handler(self, *_: Any) -> None:
        self.flag = True

    def __exit__(self, *exc: Any) -> None:
        for sig, h in self._old.items():
            signal.signal(sig, h)


def run_on_rig(url_host: str, url_port: int, reference: Any, cfg: TwinConfig, *,
               controller: str, estimator: str, camera: str = "model",
               realtime: bool = True, live_camera: Any = None, log=None,
               tap: Any = None, noise_offset: int | None = None,
               on_welcome: Callable[[proto.Welcome], None] | None = None) -> RigRun:
    """Connect, pretest, arm, play ``reference`` (1 kHz), disarm; see the module doc.

    ``tap``: a :class:`shaketable.rig.tap.TapWriter` the loop copies each cycle's row
    into (for the live dashboard), or None. The loop only writes it, never waits on it.
    ``noise_offset``: passed in the HELLO (a virtual rig's noise seed offset, so that one pass
    of an iteration draws what the twin's pass with that seed draws). ``on_welcome(w)`` is
    called after the handshake, before the pretest: an exception there ends the session with
    the table never armed (a drive iterated on another rig)."""
    import sys

    log = log or sys.stderr
    n = int(np.asarray(reference.x_m).size)
    # Load (or compile) every kernel before the session: a rig may time out a silent peer.
    warm_kernels(cfg, controller, estimator, camera)
    if tap is not None:
        tap.warm()
    client = RigClient(url_host, url_port)
    try:
        w = client.handshake(n, want_truth=True, noise_offset=noise_offset)
        if on_welcome is not None:
            on_welcome(w)
        return _run(client, w, reference, n, cfg, controller, estimator, camera, realtime, log,
                    live_camera, tap)
    finally:
        if tap is not None:
            tap.finish()
        release_realtime()
        thaw_gc()
        client.close()


def warm_kernels(cfg: TwinConfig, controller: str, estimator: str, camera: str) -> None:
    """One call of each kernel of the loop on scratch state, so none compiles at a deadline."""
    ctrl = build_controller(controller, cfg)
    est, _ = build_estimator(estimator, cfg, camera=build_camera(camera, cfg))
    side = controller_side(cfg, _copy(ctrl), _copy(est), scales=(1e-6, 1e-3, 1e-3))
    smp0 = np.zeros(N_SAMPLE)
    smp0[SMP.CAM_X] = np.nan
    work, refk = step_work(), np.zeros(N_REF)
    controller_step(smp0, refk, side, work)
    fb = work.fb
    th = np.zeros(sf.N_TH)
    sf.check(smp0, 1, fb, 0.0, 0.0, th, np.zeros(sf.N_ST), np.zeros(1))
    truth = np.zeros(N_TRUTH)
    decode_sample(np.zeros(7, np.uint32), np.zeros(3, np.int32), np.zeros(6), np.zeros(7),
                  False, np.ones(6), smp0, truth)
    log_step(np.zeros((N_SIGNALS, 1)), 0, 0.0, refk, smp0, truth, side, work)


def _copy(c: LoopComponents) -> LoopComponents:
    """The same component with fresh copies of its mutable arrays (the first is parameters)."""
    return LoopComponents(c.kind, (c.arrays[0], *(a.copy() for a in c.arrays[1:])))


def _filter_input_for(w: proto.Welcome, cfg: TwinConfig, estimator: str, log) -> TwinConfig:
    """The configuration with the filters' model the rig's drive can feed, said on ``log``."""
    if w.no_voltages:
        cfg = replace(cfg, model=replace(cfg.model, input="current"))
        why = "the rig reports no drive voltages (WELCOME flag bit 2)"
    else:
        why = "the configuration's [model] input"
    if estimator != "none":
        choices.require_filter_input(estimator, cfg.model.input)
        log.write(f"filter model: {cfg.model.input} input ({why})\n")
    return cfg


def _run(client: RigClient, w: proto.Welcome, reference: Any, n: int, cfg: TwinConfig,
         controller: str, estimator: str, camera: str, realtime: bool, log,
         live_camera: Any = None, tap: Any = None) -> RigRun:
    lockstep = w.lockstep
    if w.period_ns != PERIOD_NS:
        raise proto.ProtocolError(f"rig period {w.period_ns} ns: this controller runs "
                                  f"{PERIOD_NS} ns")
    sp = cfg.safety
    cfg = _filter_input_for(w, cfg, estimator, log)
    ctrl = build_controller(controller, cfg)
    cam = build_camera(camera, cfg)
    est, est_obj = build_estimator(estimator, cfg, camera=cam)
    side = controller_side(cfg, _copy(ctrl), _copy(est),
                           scales=(w.scale("enc"), w.scale("shaft"), w.scale("acc")))
    cp = side.cp
    # Codes at or beyond the sensor's range are saturation, not a stale sensor.
    ap = cfg.accelerometer.pack()
    acc_code_max = 0.98 * min(ap[AP.RANGE], ap[AP.DAQMAX]) / w.scale("acc")
    th = sf.thresholds(sp, w.stroke_m, w.scale("enc"),
                      w.scale("shaft") * cfg.model.m_per_rad, acc_code_max, w.no_voltages)
    client.limit_n_m = float(th[sf.TH.CMD])
    smp = np.zeros(N_SAMPLE)
    truth = np.full(N_TRUTH, np.nan)
    refk = np.zeros(N_REF)
    work = step_work()
    value = np.zeros(1)
    stst = np.zeros(sf.N_ST)
    scales = client.scales
    u4, i4, f8, tr = client.k_u4, client.k_i4, client.k_f8, client.k_tr

    if lockstep:
        rt = {"mode": "lockstep: no real-time scheduling needed"}
    elif not realtime:
        rt = {"mode": "real-time scheduling not requested (--no-realtime)"}
    else:
        rt = setup_realtime(50, default_cpu())
    for k_, v_ in rt.items():
        log.write(f"real time: {k_}: {v_}\n")
    freeze_gc()

    stopper = _Stop()
    with stopper:
        # the pretest runs the real controller step on scratch copies of the run's state
        scratch = ControllerSide(cp, np.zeros(N_CS),
                                 side.ctrl._replace(s=side.ctrl.s.copy()),
                                 side.est._replace(**{f: getattr(side.est, f).copy()
                                                      for f in ("x", "P", "Q", "R", "aux")}))
        pre = _pretest(client, w, lockstep, smp, truth, scratch, sp, stopper, live_camera)
        if pre["verdict"] != "pass":
            thaw_gc()
            raise PretestError(pre["verdict"], pre)
        x_start = pre["encoder_m"]
        plan, phase, i0 = build_plan(reference, x_start, cfg)
        m = plan.shape[1]
        if tap is not None:
            tap.write_meta(_tap_meta(th, sp, w, i0, n, controller, estimator, lockstep))
        cap = m + int(RAMP_DOWN_MAX_S / CONTROL_DT_S) + int(sp.settle_s / CONTROL_DT_S) + 10
        logarr = np.full((N_SIGNALS, cap), np.nan)
        ph_log = np.full(cap, -1, dtype=np.int8)
        st_log = np.zeros(cap, dtype=np.uint32)
        lat = np.zeros(cap, dtype=np.int64)
        comp = np.zeros(cap, dtype=np.int64)
        rtt = np.full(cap, -1, dtype=np.int64)
        res = _loop(client, lockstep, plan, phase, cap, smp, truth, refk, side, work,
                    value, stst, th, sp, logarr, ph_log, st_log, lat, comp, rtt, stopper,
                    scales, u4, i4, f8, tr, live_camera, tap)
    release_realtime()
    thaw_gc()
    cycles = res["cycles"]
    steps = res["steps"]  # columns of the log filled (run steps seen)
    timing = timing_summary(lat[:cycles], comp[:cycles], rtt[:cycles], res["missed"], cycles,
                            lockstep)
    detector = res["detector"]
    safety_stop = None
    if detector != sf.DET.NONE:
        t_trip = res["trip_t"]
        thr = {sf.DET.POSITION: th[sf.TH.POS], sf.DET.VELOCITY: th[sf.TH.VEL],
               sf.DET.ACCELERATION: th[sf.TH.ACC], sf.DET.COMMAND: th[sf.TH.CMD],
               sf.DET.TRACKING_ERROR: th[sf.TH.TRACK], sf.DET.STALE_ENCODER: sp.stale_sensor_s,
               sf.DET.STALE_SHAFT_ENCODER: sp.stale_sensor_s,
               sf.DET.STALE_ACCELEROMETER: sp.stale_sensor_s,
               sf.DET.STALE_CAMERA: sp.stale_camera_s, sf.DET.RIG_TIMEOUT: sp.rig_timeout_s,
               sf.DET.MISSED_DEADLINES: sp.missed_deadlines_in_row,
               sf.DET.RIG_WATCHDOG: w.watchdog_ns * 1e-9}.get(detector)
        safety_stop = sf.describe(detector, res["trip_value"], t_trip - i0 * CONTROL_DT_S,
                                 thr, res["trip_what"])
    # The run window: the record's own steps, as `shaketable run` logs them.
    full = {name: logarr[i, :steps].copy() for i, name in enumerate(SIGNALS)}
    full["phase"] = ph_log[:steps].astype(np.int64)
    full["rig_status"] = st_log[:steps].astype(np.int64)
    received = np.isfinite(full["t_s"])
    sel = (full["phase"] == PH.RUN) & received
    signals = {name: v[sel] for name, v in full.items() if name in SIGNALS}
    if signals["t_s"].size:
        signals["t_s"] = signals["t_s"] - i0 * CONTROL_DT_S
    full["t_s"] = full["t_s"] - i0 * CONTROL_DT_S
    run_steps = int(sel.sum())
    interrupted = detector == sf.DET.INTERRUPT
    meta = dict(controller=controller, estimator=estimator, camera=camera,
                steps=run_steps, steps_planned=n, safety_stop=safety_stop,
                interrupted=interrupted,
                partial=bool(detector != sf.DET.NONE or res["steps"] < i0 + n),
                true_R=true_measurement_variances(cfg, cam).tolist(),
                truth=bool(res["truth"]), rig=w.description)
    if est_obj is not None:
        meta["estimator_object"] = est_obj
    link = {k: res[k] for k in ("samples_received", "samples_missing", "samples_stale",
                                "empty_cycles", "commands_not_applied")}
    code = 0 if detector == sf.DET.NONE else (EXIT_INTERRUPTED if interrupted else EXIT_SAFETY_STOP)
    return RigRun(RunResult(signals, meta), timing, pre, rt, link, safety_stop,
                  None if detector == sf.DET.NONE else sf.DETECTORS[detector], code, full,
                  w.description, i0, lat[:cycles].copy(), comp[:cycles].copy(),
                  cfg.model.input)


def _tap_meta(th: np.ndarray, sp: Any, w: proto.Welcome, i0: int, n: int, controller: str,
              estimator: str, lockstep: bool) -> dict[str, Any]:
    """What the dashboard shows beside each interlock: its threshold, in the loop's units."""
    return {
        "source": "rig", "rig": w.description, "controller": controller,
        "estimator": estimator, "record_start_step": i0, "steps_planned": n,
        "lockstep": lockstep, "period_s": CONTROL_DT_S,
        "thresholds": {
            "position_m": float(th[sf.TH.POS]), "velocity_m_s": float(th[sf.TH.VEL]),
            "acceleration_m_s2": float(th[sf.TH.ACC]), "command_n_m": float(th[sf.TH.CMD]),
            "tracking_error_m": float(th[sf.TH.TRACK]),
            "stale_sensor_cycles": float(th[sf.TH.STALE_N]),
            "stale_camera_cycles": float(th[sf.TH.CAM_N]),
            "rig_timeout_cycles": max(1, round(sp.rig_timeout_s / CONTROL_DT_S)),
            "missed_deadlines_in_row": int(sp.missed_deadlines_in_row),
            "deadline_us": DEADLINE_NS / 1e3,
        },
        "detectors": list(sf.DETECTORS),
        "phases": list(PHASES),
    }


def _newest(client: RigClient, armed: bool, last_seq: int) -> int:
    """Drain the socket; keep the newest sample of the right kind (run or idle) in the decode
    buffer's stead: returns its run step (or seq when idle), -1 if nothing new. Older ones
    are stale: counted by the caller from the gaps."""
    best = -1
    while True:
        got = client.recv_sample()
        if got < 0:
            return best
        if got == 0:
            continue
        run_step = int(client.rx_u4[U4.RUN_STEP])
        key = run_step if armed else int(client.rx_u4[U4.SEQ])
        if armed and run_step == proto.NONE_U32:
            continue
        if key > last_seq and key > best:
            if best >= 0:
                client.stale += 1  # superseded by a newer one in the same drain
            best = key
            client.keep()
        else:
            client.stale += 1  # older than one already used: stale, dropped
    return best


def _pretest(client: RigClient, w: proto.Welcome, lockstep: bool, smp: np.ndarray,
             truth: np.ndarray, side: ControllerSide, sp, stopper,
             live_camera: Any = None) -> dict[str, Any]:
    """Idle cycles before arming: channels alive and sane, and the loop's own timing measured
    with the real controller step on scratch state."""
    cycles = LOCKSTEP_PRETEST if lockstep else max(100, round(sp.pretest_s / CONTROL_DT_S))
    lat = np.zeros(cycles, dtype=np.int64)
    comp = np.zeros(cycles, dtype=np.int64)
    enc = np.full(cycles, np.nan)
    acc = np.full(cycles, np.nan)
    cam_err = []
    status = 0
    refk = np.zeros(N_REF)
    work = step_work()
    cp = side.cp
    last = -1
    got_n = 0
    first_seq = -1  # the rig's sequence number the link's count starts after
    t0 = now_ns()
    if not lockstep:
        # Phase the schedule on the rig's clock: cycle j wakes when sample j is due.
        for _ in range(40):
            first_seq = _newest_blocking(client, -1)
            if first_seq >= 0:
                break
        t0 = client.kept_ns + PERIOD_NS
    client.set_blocking(LOCKSTEP_TIMEOUT_S if lockstep else None)
    stale0 = client.stale
    for j in range(cycles):
        if stopper.flag:
            return {"verdict": "interrupted during the pretest", "interrupted": True}
        if lockstep:
            key = -1
            for _ in range(20):
                key = _newest_blocking(client, last)
                if key >= 0:
                    break
                client.send_command(last, 0.0, 0)  # our command or its answer was lost
            if key < 0:
                return {"verdict": "the rig stopped answering during the pretest"}
            wake = now_ns()
        else:
            deadline = t0 + j * PERIOD_NS
            wake = sleep_until(deadline)
            lat[j] = wake - deadline
            key = _newest(client, False, last)
            if key < 0:
                spin_end = deadline + SAMPLE_WAIT_NS
                while key < 0 and now_ns() < spin_end:
                    key = _newest(client, False, last)
                if key >= 0:  # phase lock, as in the run (see _loop)
                    t0 += min(client.kept_ns - wake, 50_000) // 4
            else:
                t0 -= 2_000
            if key < 0:
                continue
        client.decode_kept(smp, truth)
        if live_camera is not None:
            smp[SMP.CAM_X], smp[SMP.CAM_AGE] = live_camera.latest()
        last = key
        got_n += 1
        status |= int(smp[SMP.STATUS])
        enc[j] = smp[SMP.ENC] * cp[CP.ENC_M]
        acc[j] = smp[SMP.ACC] * cp[CP.ACC_M_S2]
        t_in = now_ns()
        controller_step(smp, refk, side, work)
        if not math.isnan(smp[SMP.CAM_X]):
            cam_err.append(smp[SMP.CAM_X] - enc[j])
        client.send_command(key, 0.0, 0)  # drive off: the command only pets the watchdog
        comp[j] = now_ns() - t_in
    rep: dict[str, Any] = {"cycles": cycles, "samples": got_n}
    arrived, sent = got_n, cycles  # lock step: each exchange completed, or the rig is gone
    if not lockstep:
        # The link is judged by the rig's own sequence numbers: of the samples it sent after
        # the one the schedule was phased on, up to the last one used, how many arrived (used,
        # or superseded by a newer one while the loop was late). Cycles that found no sample
        # because this host was busy are the timing check's business, not the link's.
        sent = last - first_seq if got_n and first_seq >= 0 else 0
        arrived = got_n + client.stale - stale0
        rep.update(samples_sent=sent, samples_arrived=arrived)
    if got_n == 0 or arrived < sent // 2:
        rep["verdict"] = (f"only {arrived} of the {sent} samples the rig sent arrived in the "
                          "pretest; check the link to the rig")
        return rep
    enc_ok = enc[np.isfinite(enc)]
    rep["encoder_m"] = float(enc_ok[-1])
    rep["accel_offset_m_s2"] = float(np.nanmean(acc))
    rep["camera_vs_encoder_m"] = float(np.max(np.abs(cam_err))) if cam_err else None
    rep["camera_samples"] = len(cam_err)
    rep["limit_switches"] = ("clear" if not status & (ST_LIMIT_POS | ST_LIMIT_NEG)
                             else f"status 0x{status:02x}")
    if lockstep:
        rep["timing"] = "skipped: lock step has no clock (timing checks need the wall clock)"
    else:
        total = lat + comp
        rep["timing"] = {"p50_lateness_us": _pct(lat, 50) / 1e3,
                         "p99_lateness_us": _pct(lat, 99) / 1e3,
                         "max_lateness_us": float(lat.max()) / 1e3,
                         "p99_compute_us": _pct(comp, 99) / 1e3,
                         "p99_cycle_us": _pct(total, 99) / 1e3,
                         "budget_us": sp.timing_budget_s * 1e6}
    if rep["limit_switches"] != "clear":
        rep["verdict"] = f"a limit switch is active ({rep['limit_switches']}); free the table"
    elif abs(rep["accel_offset_m_s2"]) > sp.accel_offset_max_m_s2:
        rep["verdict"] = (f"accelerometer reads {rep['accel_offset_m_s2']:.3g} m/s^2 at rest, "
                          f"beyond +-{sp.accel_offset_max_m_s2:g}; recalibrate its offset")
    elif not cam_err:
        rep["verdict"] = "no camera sample arrived in the pretest; check the camera"
    elif rep["camera_vs_encoder_m"] > sp.camera_agree_m:
        rep["verdict"] = (f"camera and linear encoder disagree by "
                          f"{rep['camera_vs_encoder_m'] * 1e3:.2f} mm at rest (limit "
                          f"{sp.camera_agree_m * 1e3:g} mm); recalibrate the camera")
    elif not lockstep and rep["timing"]["p99_cycle_us"] > sp.timing_budget_s * 1e6:
        rep["verdict"] = (f"loop timing over budget: p99 of lateness + compute "
                          f"{rep['timing']['p99_cycle_us']:.0f} us > "
                          f"{sp.timing_budget_s * 1e6:.0f} us; use a real-time host "
                          "(PREEMPT_RT, isolated CPU) or raise safety.timing_budget_s")
    else:
        rep["verdict"] = "pass"
    return rep


def _newest_blocking(client: RigClient, last: int, armed: bool = False) -> int:
    """Lock step: wait (up to the socket timeout) for a sample newer than ``last``."""
    client.set_blocking(LOCKSTEP_TIMEOUT_S)
    deadline = time.monotonic() + LOCKSTEP_TIMEOUT_S
    while time.monotonic() < deadline:
        got = client.recv_sample()
        if got < 0:
            return -1
        if got == 0:
            continue
        run_step = int(client.rx_u4[U4.RUN_STEP])
        if armed and run_step == proto.NONE_U32:
            continue
        key = run_step if armed else int(client.rx_u4[U4.SEQ])
        if key > last:
            client.keep()
            return key
    return -1


def _loop(client, lockstep, plan, phase, cap, smp, truth, refk, side, work, value, stst, th,
          sp, logarr, ph_log, st_log, lat, comp, rtt, stopper, scales, u4, i4, f8,
          tr, live_camera: Any = None, tap: Any = None) -> dict[str, Any]:
    """Arm, play ``plan``, stop (normally or by a trip), disarm."""
    m = plan.shape[1]
    fb, cmd = work.fb, work.cmd
    k_in_row = sp.missed_deadlines_in_row
    timeout_cycles = max(1, round(sp.rig_timeout_s / CONTROL_DT_S))
    settle_cycles = max(1, round(sp.settle_s / CONTROL_DT_S))
    a_down = sp.ramp_down_accel_m_s2
    res: dict[str, Any] = dict(missed=0, samples_received=0, samples_missing=0, empty_cycles=0,
                               samples_stale=0, commands_not_applied=0, truth=False,
                               detector=sf.DET.NONE, trip_value=float("nan"), trip_t=0.0,
                               trip_what="")
    # ARM, and the run's first sample.
    client.send_arm(True)
    client.stale = 0
    first = -1
    for _ in range(20):
        first = _newest_blocking(client, -1, armed=True)
        if first >= 0:
            break
        client.send_arm(True)
    if first < 0:
        res.update(cycles=0, steps=0, detector=sf.DET.RIG_TIMEOUT, trip_value=1.0)
        return res
    client.set_blocking(LOCKSTEP_TIMEOUT_S if lockstep else None)
    # The schedule's phase: cycle k wakes when the rig's sample k is due.
    t0 = client.kept_ns - first * PERIOD_NS
    have = first  # run step of the sample in the decode buffer
    last = -1  # run step of the last sample used
    missing_row = 0
    missed_row = 0
    cycle = 0
    step = first  # the loop's own time in periods since ARM (what the detectors' timing uses)
    sent_ns = 0
    sent_seq = -1
    trip = sf.DET.NONE
    stopping = False
    stop_x = stop_v = 0.0
    stop_t0 = 0
    rest_cycles = 0
    off = False
    max_col = 0
    while cycle < cap:
        # -- wait for this cycle's sample -----------------------------------------------
        if lockstep:
            key = have if have > last else _newest_blocking(client, last, armed=True)
            wake = now_ns()
            late = 0
        else:
            deadline = t0 + step * PERIOD_NS
            wake = sleep_until(deadline)
            late = wake - deadline
            key = have if have > last else _newest(client, True, last)
            if key < 0:
                end = deadline + SAMPLE_WAIT_NS
                while key < 0 and now_ns() < end:
                    key = _newest(client, True, last)
                if key >= 0:
                    # Phase lock: we woke before the sample; wake a little later next time.
                    t0 += min(client.kept_ns - wake, 50_000) // 4
            elif key > last:
                t0 -= 2_000  # it was waiting for us: wake a little earlier next time
        have = -1
        lat[cycle] = late
        if key < 0:
            # No sample this cycle: the rig holds the last command. Count, resend in lock
            # step (the command or its answer was lost), stop when the rig is gone.
            res["empty_cycles"] += 1  # (lost samples are counted from the gap later)
            missing_row += 1
            comp[cycle] = 0
            cycle += 1
            step += 1
            if lockstep and sent_seq >= 0 and not off:
                client.send_command(sent_seq, client.last_torque, proto.CF_ENABLE)
            if missing_row >= timeout_cycles:
                trip = sf.DET.RIG_TIMEOUT
                res["trip_value"] = missing_row * CONTROL_DT_S
                res["trip_t"] = step * CONTROL_DT_S
                break
            continue
        # A run step ahead of any the rig can have reached by now (its clock, or in lock step
        # the exchanges so far) is no sample of this run: nothing in it can be trusted.
        horizon = step if lockstep else (client.kept_ns - t0) // PERIOD_NS
        if key > horizon + timeout_cycles:
            if trip == sf.DET.NONE:
                trip = sf.DET.BAD_SAMPLE
                res["trip_value"] = float(key - horizon)
                res["trip_t"] = step * CONTROL_DT_S
                res["trip_what"] = sf.BAD_FIELDS[sf.BAD_RUN_STEP]
            break
        t_in = now_ns()
        skipped = 0
        client.decode_kept(smp, truth)
        if live_camera is not None:  # a camera on this host replaces the rig's channel
            smp[SMP.CAM_X], smp[SMP.CAM_AGE] = live_camera.latest()
        if client.has_truth():
            res["truth"] = True
        # Round trip of the previous command: its answer's arrival minus the rig's hold.
        if sent_seq >= 0 and int(u4[U4.ACK]) == client.cmd_seq:
            rtt[cycle] = client.kept_ns - sent_ns - int(u4[U4.HOLD])
        elif sent_seq >= 0:
            res["commands_not_applied"] += 1
        gap = key - last if last >= 0 else 1
        if gap > 1:
            res["samples_missing"] += gap - 1
        if not lockstep and key > step:
            # We woke so late that the rig's newer samples came: the cycles in between
            # missed their deadlines (the rig held the last command); catch up.
            skipped = key - step
            res["missed"] += skipped
            missed_row += skipped
            step = key
        missing_row = 0
        last = key
        res["samples_received"] += 1
        col = key
        if col >= cap:
            break
        max_col = max(max_col, col + 1)
        # -- reference --------------------------------------------------------------------
        if stopping:
            at_rest = sf.ramp_down_ref(stop_x, stop_v, a_down, (col - stop_t0) * CONTROL_DT_S,
                                      refk)
            rest_cycles = rest_cycles + 1 if at_rest else 0
            ph = PH.RAMP_DOWN
        elif col < m:
            refk[RF.X] = plan[RF.X, col]
            refk[RF.V] = plan[RF.V, col]
            refk[RF.A] = plan[RF.A, col]
            ph = phase[col]
        else:
            break  # the plan is over (ramp out and dwell included)
        # -- controller step and interlocks ----------------------------------------------
        controller_step(smp, refk, side, work)
        torque = cmd[CMD.TORQUE]
        det = sf.check(smp, gap, fb, refk[RF.X], torque, th, stst, value)
        if stopper.flag and trip == sf.DET.NONE:
            det = sf.DET.INTERRUPT
            value[0] = float("nan")
        if det != sf.DET.NONE and (not stopping or det in sf.IMMEDIATE_OFF):
            if trip == sf.DET.NONE:
                trip = det
                res["trip_value"] = float(value[0])
                res["trip_t"] = col * CONTROL_DT_S
                if det == sf.DET.BAD_SAMPLE:
                    res["trip_what"] = sf.BAD_FIELDS[sf.bad_sample(smp, th, value)]
            if det in sf.IMMEDIATE_OFF:
                off = True
            elif not stopping:
                stopping, stop_x, stop_v, stop_t0 = True, float(fb[FB.X]), float(fb[FB.V]), col
                sf.ramp_down_ref(stop_x, stop_v, a_down, 0.0, refk)
                controller_step(smp, refk, side, work)
                torque = cmd[CMD.TORQUE]
                ph = PH.RAMP_DOWN
        if stopping and rest_cycles >= settle_cycles:
            off = True
        flags = 0 if off else proto.CF_ENABLE
        if off:
            torque = 0.0
        sent_seq = int(u4[0])
        torque = client.send_command(sent_seq, torque, flags)
        cmd[CMD.TORQUE] = torque  # what went out, as the log records it
        sent_ns = now_ns()
        comp[cycle] = sent_ns - t_in
        # -- log --------------------------------------------------------------------------
        log_step(logarr, col, col * CONTROL_DT_S, refk, smp, truth, side, work)
        if col > 0:
            logarr[LG.IQ_REF_A, col - 1] = smp[SMP.IQ_CMD]
        ph_log[col] = ph
        st_log[col] = int(smp[SMP.STATUS])
        # -- overrun policy -----------------------------------------------------------------
        if not lockstep:
            late_send = sent_ns - (t0 + step * PERIOD_NS) > DEADLINE_NS
            if late_send:
                res["missed"] += 1
                missed_row += 1
            elif not skipped:
                missed_row = 0
            if missed_row >= k_in_row and trip == sf.DET.NONE:
                trip = sf.DET.MISSED_DEADLINES
                res["trip_value"] = float(missed_row)
                res["trip_t"] = col * CONTROL_DT_S
                stopping, stop_x, stop_v, stop_t0 = True, float(fb[FB.X]), float(fb[FB.V]), col
        if tap is not None:
            # After the command went out: the copy (about a microsecond) delays nothing of
            # this cycle's deadline, and no reader can make it wait (see rig/tap.py).
            # The fields of a tap.Cycle in its order, each a Python int: a NumPy scalar (the
            # phase array's int8) would be another signature, compiled at the first armed
            # cycle (a 0.2 s stall) instead of in TapWriter.warm.
            cyc = (step, int(ph), late, int(comp[cycle]), int(rtt[cycle]), res["missed"],
                   missed_row, missing_row, res["samples_missing"], client.stale,
                   int(smp[SMP.STATUS]), trip, int(stopping))
            write_row(tap.ring, tap.seq, logarr, col, cyc, stst)
            tap.publish()
        cycle += 1
        step += 1
        if off:
            break
    # Disarm: torque off (again), DISARM.
    client.send_command(max(sent_seq, 0), 0.0, 0)
    client.send_arm(False)
    res.update(cycles=cycle, steps=max_col, detector=trip, samples_stale=client.stale)
    return res
