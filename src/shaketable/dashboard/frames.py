"""From the ring's rows to what one browser is sent: decimated series, health, interlocks.

One :class:`FrameBuilder` per connected page. It keeps its own read cursor into the ring, so a
page that stops reading only falls behind itself (and, coming back, skips to the newest
``MAX_CATCH_UP_S``: an operator wants now, not a replay of what they missed).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from shaketable.dashboard.decimate import minmax
from shaketable.rig.tap import C, TapReader

FACTOR = 10  # 1 kHz rows -> 100 bins/s, two points each: peaks kept, 200 points/s a series
MAX_CATCH_UP_S = 2.0
# Lateness histogram bins (microseconds): the loop's own scale, decade by decade.
HIST_EDGES_US = (0.0, 1.0, 10.0, 100.0, 600.0, 1000.0, 10_000.0, math.inf)
HIST_LABELS = ("<1 µs", "1-10 µs", "10-100 µs", "0.1-0.6 ms", "0.6-1 ms", "1-10 ms", ">10 ms")
SERIES = (
    "x_ref_m", "x_ach_m", "x_hat_m", "v_ref_m_s", "v_ach_m_s", "v_hat_m_s", "a_ref_m_s2",
    "a_ach_m_s2", "a_hat_m_s2", "torque_cmd_n_m", "cam_age_s", "enc_minus_shaft_m",
    "r_enc", "r_cam", "r_acc", "q_id", "q_iq", "q_w", "q_theta", "q_tload", "lateness_us",
    "compute_us", "nees", "nis_enc", "nis_cam", "nis_acc",
)
# Interlocks: (name, how the loop's detector measures it, threshold key, unit)
INTERLOCKS = (
    ("position", "position_m", "m"),
    ("velocity", "velocity_m_s", "m/s"),
    ("acceleration", "acceleration_m_s2", "m/s²"),
    ("command", "command_n_m", "N m"),
    ("tracking_error", "tracking_error_m", "m"),
    ("stale_encoder", "stale_sensor_cycles", "ms"),
    ("stale_shaft_encoder", "stale_sensor_cycles", "ms"),
    ("stale_accelerometer", "stale_sensor_cycles", "ms"),
    ("stale_camera", "stale_camera_cycles", "ms"),
    ("rig_timeout", "rig_timeout_cycles", "ms"),
    ("missed_deadlines", "missed_deadlines_in_row", "cycles"),
    ("limit_switch", None, ""),
    ("drive_fault", None, ""),
    ("rig_watchdog", None, ""),
    ("nan", None, ""),
    ("interrupt", None, ""),
)


def _status_bits() -> tuple[int, int, int]:
    from shaketable.sim.datagram import ST_DRIVE_FAULT, ST_LIMIT_NEG, ST_LIMIT_POS, ST_WATCHDOG

    return ST_LIMIT_POS | ST_LIMIT_NEG, ST_DRIVE_FAULT, ST_WATCHDOG


def derived(rows: np.ndarray) -> dict[str, np.ndarray]:
    """Columns the page plots that the loop does not log as such. Achieved motion: the truth
    when the rig sends it (the virtual rig's debug extension), else what is measured."""
    def pick(a: str, b: str) -> np.ndarray:
        x, y = rows[:, C[a]], rows[:, C[b]]
        return np.where(np.isfinite(x), x, y)

    # Every series is sent (NaN where this version's loop does not log it), so the page's
    # layout does not depend on the loop's.
    nan = np.full(rows.shape[0], np.nan)
    out = {name: rows[:, C[name]] if name in C else nan for name in SERIES}
    out["x_ach_m"] = pick("x_m", "enc_x_m")
    out["v_ach_m_s"] = pick("v_m_s", "v_hat_m_s")
    out["a_ach_m_s2"] = pick("a_m_s2", "acc_meas_m_s2")
    out["enc_minus_shaft_m"] = rows[:, C["enc_x_m"]] - rows[:, C["shaft_x_m"]]
    return out


class FrameBuilder:
    def __init__(self, reader: TapReader, factor: int = FACTOR) -> None:
        self.reader = reader
        self.meta = reader.meta
        self.factor = factor
        self.hist = np.zeros(len(HIST_LABELS), dtype=np.int64)
        self.rows_seen = 0
        self.last: np.ndarray | None = None
        self.frames = 0
        self.compute_max_us = 0.0
        self.lateness_max_us = 0.0
        self.t_offset = float(self.meta.get("record_start_step", 0)) * float(
            self.meta.get("period_s", 1e-3))

    def next_frame(self) -> dict[str, Any] | None:
        """The rows since the last frame as one message, None if nothing new."""
        if not self.meta:
            self.meta = self.reader.meta
        rows = self.reader.read_new(max_rows=int(MAX_CATCH_UP_S * 1000))
        if rows.shape[0] == 0:
            return None
        self.rows_seen += rows.shape[0]
        self.last = rows[-1]
        lat = rows[:, C["lateness_us"]]
        lat_ok = lat[np.isfinite(lat)]
        self.hist += np.histogram(lat_ok, bins=np.asarray(HIST_EDGES_US))[0]
        if lat_ok.size:
            self.lateness_max_us = max(self.lateness_max_us, float(lat_ok.max()))
        comp = rows[:, C["compute_us"]]
        if np.isfinite(comp).any():
            self.compute_max_us = max(self.compute_max_us, float(np.nanmax(comp)))
        d = derived(rows)
        t = rows[:, C["t_s"]] - self.t_offset
        names = list(SERIES)
        t2, y2 = minmax(t, np.column_stack([d[n] for n in names]), self.factor)
        self.frames += 1
        return {
            "type": "frame",
            "seq": int(rows[-1, C["seq"]]),
            "rows": int(rows.shape[0]),
            "dropped": int(self.reader.dropped),
            "t": _clean(t2),
            "series": {n: _clean(y2[:, i]) for i, n in enumerate(names)},
            "health": self.health(rows),
            "timing": self.timing(),
            "interlocks": self.interlocks(rows[-1]),
            "phase": _phase_name(self.meta, rows[-1, C["phase"]]),
            "done": self.reader.done,
        }

    def health(self, rows: np.ndarray) -> dict[str, Any]:
        r = rows[-1]
        cam = rows[:, C["cam_age_s"]]
        return {
            "camera_age_ms": _num(np.nanmax(cam) * 1e3) if np.isfinite(cam).any() else None,
            "no_camera_ms": _num(r[C["cam_none"]]),
            "samples_stale": _num(r[C["samples_stale"]]),
            "samples_missing": _num(r[C["samples_missing"]]),
            "encoder_same_ms": _num(r[C["enc_same"]]),
            "shaft_same_ms": _num(r[C["shaft_same"]]),
            "accel_same_ms": _num(r[C["acc_same"]]),
            "encoder_disagreement_mm": _num(
                np.nanmax(np.abs(rows[:, C["enc_x_m"]] - rows[:, C["shaft_x_m"]])) * 1e3
                if np.isfinite(rows[:, C["enc_x_m"]] - rows[:, C["shaft_x_m"]]).any()
                else float("nan")),
            "R": [_num(r[C[k]]) for k in ("r_enc", "r_cam", "r_acc")],
            "Q": [_num(r[C[k]]) for k in ("q_id", "q_iq", "q_w", "q_theta", "q_tload")],
        }

    def timing(self) -> dict[str, Any]:
        r = self.last
        return {
            "hist_labels": list(HIST_LABELS),
            "hist": self.hist.tolist(),
            "missed_deadlines": _num(r[C["missed"]]) if r is not None else None,
            "missed_row": _num(r[C["missed_row"]]) if r is not None else None,
            "lateness_max_us": self.lateness_max_us,
            "compute_max_us": self.compute_max_us,
            "rows": self.rows_seen,
        }

    def interlocks(self, r: np.ndarray) -> list[dict[str, Any]]:
        th = self.meta.get("thresholds")
        detectors = self.meta.get("detectors") or []
        trip = int(r[C["trip"]]) if math.isfinite(r[C["trip"]]) else 0
        tripped = detectors[trip] if 0 < trip < len(detectors) else None
        if not th:
            return [{"name": n, "state": "n/a", "value": None, "threshold": None, "unit": u,
                     "note": "no interlocks: a replayed run"} for n, _, u in INTERLOCKS]
        limit_bits, drive_bits, watchdog_bits = _status_bits()
        status = int(r[C["status"]]) if math.isfinite(r[C["status"]]) else 0
        enc = r[C["enc_x_m"]]
        xh = r[C["x_hat_m"]]
        value = {
            "position": np.nanmax(np.abs([enc, xh])) if np.isfinite([enc, xh]).any() else np.nan,
            "velocity": abs(r[C["v_hat_m_s"]]),
            "acceleration": abs(r[C["a_hat_m_s2"]]),
            "command": abs(r[C["torque_cmd_n_m"]]),
            "tracking_error": abs(xh - r[C["x_ref_m"]]),
            "stale_encoder": r[C["enc_same"]],
            "stale_shaft_encoder": r[C["shaft_same"]],
            "stale_accelerometer": r[C["acc_same"]],
            "stale_camera": r[C["cam_none"]],
            "rig_timeout": r[C["empty_row"]],
            "missed_deadlines": r[C["missed_row"]],
        }
        out = []
        for name, key, unit in INTERLOCKS:
            item: dict[str, Any] = {"name": name, "unit": unit}
            if key is None:
                on = {"limit_switch": bool(status & limit_bits),
                      "drive_fault": bool(status & drive_bits),
                      "rig_watchdog": bool(status & watchdog_bits),
                      "nan": not all(math.isfinite(r[C[k]]) for k in
                                     ("x_hat_m", "v_hat_m_s", "a_hat_m_s2")),
                      "interrupt": tripped == "interrupt"}[name]
                item.update(value=None, threshold=None, ratio=1.0 if on else 0.0)
            else:
                v, lim = float(value[name]), float(th[key])
                item.update(value=_num(v), threshold=lim,
                            ratio=_num(v / lim) if lim > 0 and math.isfinite(v) else None)
            ratio = item["ratio"] or 0.0
            item["state"] = ("tripped" if tripped == name else
                             "warn" if ratio >= 0.8 else "ok")
            out.append(item)
        return out


def _phase_name(meta: dict[str, Any], v: float) -> str | None:
    phases = meta.get("phases") or []
    i = int(v) if math.isfinite(v) else -1
    return phases[i] if 0 <= i < len(phases) else None


def _num(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def _clean(a: np.ndarray) -> list[float | None]:
    """JSON has no NaN: a gap is null. Rounded to 7 significant digits (a third of the bytes
    on the wire, far below what a screen shows)."""
    return [None if not math.isfinite(v) else float(f"{v:.7g}") for v in a.tolist()]
