"""The metrics of a run, as written to metrics.json and printed by ``shaketable run --json``."""

from __future__ import annotations

from typing import Any

import numpy as np

from shaketable.metrics import TABLE6_WINDOW_S
from shaketable.metrics.band import DEFAULT_BAND_HZ, band_metrics
from shaketable.metrics.consistency import run_consistency
from shaketable.metrics.tracking import nrmse_pct, peak_error, rmse
from shaketable.sim.loop import NEES_DOF
from shaketable.sim.result import RunResult

LOG_DT_S = 1e-3  # the loop's log is one column per 1 ms control step


def tracking_metrics(result: RunResult, band_hz: tuple[float, float] = DEFAULT_BAND_HZ
                     ) -> dict[str, Any]:
    """The paper's RMSE, NRMSE and peak errors on the raw signals, and the acceleration's in the
    lab's band ``band_hz`` (metrics/band.py)."""
    # One pair of signals at a time: a streamed run reads each from its file (58 MB each for a
    # 2-hour run), so holding all six at once would be most of its memory.
    per: dict[str, tuple[float, float, float]] = {}
    empty, max_x = True, float("nan")
    for quantity, ach, ref, scale in (("displacement", "x_m", "x_ref_m", 1e3),
                                      ("velocity", "v_m_s", "v_ref_m_s", 1e3),
                                      ("acceleration", "a_m_s2", "a_ref_m_s2", None)):
        x, xr = result[ach], result[ref]
        if scale is None:
            per[quantity] = (rmse(x, xr), nrmse_pct(x, xr), peak_error(x, xr))
        else:
            per[quantity] = (rmse(x, xr) * scale, nrmse_pct(x, xr), peak_error(x, xr) * scale)
        if ach == "x_m" and x.size:
            empty, max_x = False, float(np.max(np.abs(x))) * 1e3
        if ach == "a_m_s2":
            band = band_metrics(x, xr, LOG_DT_S, band_hz)
        del x, xr
    max_i = float("nan") if empty else float(np.max(np.abs(result["iq_a"])))
    d, v, a = per["displacement"], per["velocity"], per["acceleration"]
    return {
        "rmse_displacement_mm": d[0],
        "rmse_velocity_mm_s": v[0],
        "rmse_acceleration_m_s2": a[0],
        "nrmse_displacement_pct": d[1],
        "nrmse_velocity_pct": v[1],
        "nrmse_acceleration_pct": a[1],
        "peak_error_displacement_mm": d[2],
        "peak_error_velocity_mm_s": v[2],
        "peak_error_acceleration_m_s2": a[2],
        **band,
        "max_abs_displacement_mm": max_x,
        "max_abs_current_a": max_i,
    }


def estimation_metrics(result: RunResult) -> dict[str, Any]:
    """Estimate against the twin's truth, and the adapted noise statistics."""
    if result.meta.get("estimator", "none") == "none":
        return {}
    m = result.meta
    sig = result.signals
    n = result.steps
    out: dict[str, Any] = {
        "est_rmse_displacement_mm": rmse(sig["x_hat_m"], sig["x_m"]) * 1e3,
        "est_rmse_velocity_mm_s": rmse(sig["v_hat_m_s"], sig["v_m_s"]) * 1e3,
        "est_rmse_acceleration_m_s2": rmse(sig["a_hat_m_s2"], sig["a_m_s2"]),
        "true_R": m.get("true_R"),
    }
    if n:
        out["adapted_R"] = [float(sig[k][-1]) for k in ("r_enc", "r_cam", "r_acc")]
        out["adapted_Q"] = [float(sig[k][-1]) for k in ("q_id", "q_iq", "q_w", "q_theta",
                                                        "q_tload")]
        out["covariance_repairs"] = int(sig["covariance_repairs"][-1])
        # NEES of the states the twin knows (id, iq, l w, l theta) and NIS per channel, with
        # their chi-square 95 % bands (metrics/consistency.py; docs/estimation.md)
        out.update(run_consistency(sig, NEES_DOF))
    return out


def command_metrics(result: RunResult, window_s: tuple[float, float] = TABLE6_WINDOW_S,
                    hf_cutoff_hz: float | None = None, record_end_s: float | None = None
                    ) -> dict[str, Any]:
    """The supervisory command's size and chattering (the paper's Table 6 window).

    Parameters
    ----------
    result : RunResult
        The run.
    window_s : tuple of float
        The chattering window, in run time.
    hf_cutoff_hz : float, optional
        The high-frequency band's lower edge; None: the metric's default.
    record_end_s : float, optional
        The run time at which the record ends (the reference's run-out at rest follows it);
        None: the run's end.

    Returns
    -------
    dict
        The command's RMS, the window's RMS and high-frequency RMS (NaN when the window does
        not lie inside the record and the run) and the high-frequency share of its power.
    """
    from shaketable.metrics import chattering

    t, u = result["t_s"], result["torque_cmd_n_m"]
    kwargs = {} if hf_cutoff_hz is None else {"cutoff_hz": hf_cutoff_hz}
    end_s = t[-1] if t.size else 0.0
    if record_end_s is not None:
        end_s = min(end_s, record_end_s)
    if t.size < 2 or end_s < window_s[1]:
        # A run shorter than the window (or stopped early) has no Table 6 figure; nor has one
        # whose record ends inside the window: its run-out at rest would dilute the RMS.
        return {"command_unit": "N m",
                "command_rms": chattering.command_rms(t, u) if t.size > 1 else float("nan"),
                "chattering_rms_10_15s": float("nan"),
                "chattering_hf_rms_10_15s": float("nan"),
                "command_hf_power_pct": (chattering.hf_power_pct(t, u, **kwargs)
                                         if t.size > 64 else float("nan"))}
    return {
        "command_unit": "N m",
        "command_rms": chattering.command_rms(t, u),
        "chattering_rms_10_15s": chattering.window_rms(t, u, *window_s),
        "chattering_hf_rms_10_15s": chattering.window_hf_rms(t, u, *window_s, **kwargs),
        "command_hf_power_pct": chattering.hf_power_pct(t, u, **kwargs),
    }


# The estimators' isolation flag of each faultable channel (the shaft encoder's: withdrawn
# from standby duty by the encoder pair, estimators/standby.py).
ISOLATION_SIGNAL = {"linear_encoder": "isolated_encoder", "camera": "isolated_camera",
                    "accelerometer": "isolated_accel", "shaft_encoder": "isolated_shaft"}


def _onsets(flag: np.ndarray) -> np.ndarray:
    f = flag > 0.5
    return np.flatnonzero(f & ~np.r_[False, f[:-1]])


def fault_metrics(result: RunResult, recover_s: float = 0.5) -> dict[str, Any]:
    """Per injected fault: when the filters isolated its channel and took it back; and the
    isolations that no fault explains (false alarms: onsets outside every fault of their
    channel, from its start to its end plus the recovery time)."""
    faults = result.meta.get("faults") or []
    sig, dt = result.signals, 1e-3
    out_faults = []
    explained: dict[str, list[tuple[float, float]]] = {}
    for f in faults:
        name = ISOLATION_SIGNAL.get(f["channel"])
        entry = {"spec": f["spec"], "channel": f["channel"], "start_s": f["start_s"],
                 "detected_at_s": None, "recovered_at_s": None,
                 "isolated_share_of_fault_pct": None, "taken_back_during_fault": 0}
        end = f["start_s"] + (f["duration_s"] if f["duration_s"] is not None else 1e12)
        if name is not None and name in sig:
            explained.setdefault(name, []).append((f["start_s"], end + recover_s + 0.1))
            flag = sig[name] > 0.5
            k0 = int(np.ceil(f["start_s"] / dt - 1e-9))
            hits = np.flatnonzero(flag[k0:])
            if hits.size:
                kd = k0 + int(hits[0])
                entry["detected_at_s"] = kd * dt
                # Taken back for good: the last take-back that is not undone before the
                # fault ends. A channel let back in while still faulty (its samples looked
                # consistent for a while) and isolated again is counted, not reported as the
                # recovery.
                k_end = max(kd, min(int(np.ceil(end / dt - 1e-9)), flag.size))
                during = flag[kd:k_end]
                backs = np.flatnonzero(during[:-1] & ~during[1:]) + 1
                if during.size:
                    entry["isolated_share_of_fault_pct"] = float(100.0 * during.mean())
                if during.size and not during[-1]:  # in use again when the fault ended
                    entry["taken_back_during_fault"] = int(backs.size - 1)
                    entry["recovered_at_s"] = (kd + int(backs[-1])) * dt
                else:
                    entry["taken_back_during_fault"] = int(backs.size)
                    back = np.flatnonzero(~flag[k_end:])
                    if back.size:
                        entry["recovered_at_s"] = (k_end + int(back[0])) * dt
        out_faults.append(entry)
    false_alarms = {}
    for name in ISOLATION_SIGNAL.values():
        if name not in sig or result.meta.get("estimator", "none") == "none":
            continue
        t_on = _onsets(sig[name]) * dt
        windows = explained.get(name, [])
        false_alarms[name.removeprefix("isolated_")] = int(sum(
            1 for t in t_on if not any(a <= t <= b for a, b in windows)))
    return {"faults": out_faults, "false_alarms": false_alarms,
            "false_alarms_total": int(sum(false_alarms.values()))}
