"""Sensor faults injected where a reading is produced: ``--fault KIND:CHANNEL@START[+DUR][=VALUE]``.

Kinds: ``dropout`` (no samples), ``freeze`` (the last value repeats), ``bias`` (a step of VALUE),
``drift`` (a ramp of VALUE per second), ``noise`` (extra white noise of VALUE rms), ``spikes``
(outliers at VALUE per second, of a fixed size per channel: SPIKE_SIZE), ``saturate`` (clipping
at +-VALUE). Channels: ``linear_encoder``, ``shaft_encoder``, ``accelerometer``, ``camera``;
values in the channel's units with a suffix (``um``, ``mm``, ``m`` for the encoders and the
camera, at the table; ``g`` or ``m/s2`` for the accelerometer); spikes take a plain rate.

:func:`apply_faults` acts on the sample datagram (sim/datagram.py) in the rig's raw units, after
the sensors and the camera have filled it and before the controller sees it; the batch loop
and the virtual rig call it at that one point. Its randomness (noise, spike times and signs) is
a counter-based hash of (seed, step, fault), so a fault does not shift any other random draw
and a run is the same however it is driven.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit
from numba.extending import overload

from shaketable.errors import ConfigError
from shaketable.sim.datagram import SMP
from shaketable.slots import Layout, Slot, codes
from shaketable.units import G

KINDS = ("dropout", "freeze", "bias", "drift", "noise", "spikes", "saturate")
CHANNELS = ("linear_encoder", "shaft_encoder", "accelerometer", "camera")
FK = codes("FaultKind", KINDS)
FC = codes("FaultChannel", CHANNELS)
NEEDS_VALUE = ("bias", "drift", "noise", "spikes", "saturate")
LENGTH_UNITS = {"um": 1e-6, "mm": 1e-3, "m": 1.0}
ACCEL_UNITS = {"g": G, "m/s2": 1.0, "m/s^2": 1.0}
# Size of one outlier: a misread word of the encoder's counter, a mis-detected mark, a
# glitch on the analog line.
SPIKE_SIZE = {"linear_encoder": 1e-3, "shaft_encoder": 1e-3, "accelerometer": G,
              "camera": 5e-3}
FORM = ("KIND:CHANNEL@START[+DURATION][=VALUE], e.g. freeze:linear_encoder@8 or "
        "bias:accelerometer@5=0.05g")
_SPEC = re.compile(r"^([a-z_]+):([a-z_]+)@([^+=]+)(?:\+([^=]+))?(?:=(.+))?$")
# Columns of the compiled fault table, one row per fault.
FAULT_ROW = Layout("FP_", [
    Slot("FP_KIND", 1, "", "the fault's kind (FK), -1 in the empty row of a run without faults",
         "code"),
    Slot("FP_CH", 1, "", "the channel it acts on (FC)", "code"),
    Slot("FP_K0", 1, "steps", "first step it acts at", "count"),
    Slot("FP_K1", 1, "steps", "first step it no longer acts at", "count"),
    Slot("FP_VALUE", 1, "raw", "its value in the sample's raw units (drift: per step; spikes: "
         "per second)"),
    Slot("FP_SPIKE", 1, "raw", "one outlier's size in raw units"),
])
FP = FAULT_ROW.index("FaultRow")
N_FP = FAULT_ROW.n
# Each fault's memory (fs): a freeze's held value.
FAULT_MEMORY = Layout("FS_", [
    Slot("FS_VALUE", 1, "raw", "the value a freeze repeats"),
    Slot("FS_HELD", 1, "", "that value has been taken", "flag"),
])
FS = FAULT_MEMORY.index("FaultMemory")


@dataclass(frozen=True)
class FaultSpec:
    """One fault: SI value (m at the table, m/s^2, or spikes per second)."""

    spec: str
    kind: str
    channel: str
    start_s: float
    duration_s: float | None
    value: float | None

    @property
    def end_s(self) -> float:
        return math.inf if self.duration_s is None else self.start_s + self.duration_s


def _bad(spec: str, part: str, why: str) -> ConfigError:
    return ConfigError(f"--fault {spec!r}: {part} {why}; expected {FORM}")


def _seconds(spec: str, text: str, what: str) -> float:
    t = text.strip().removesuffix("s")
    try:
        v = float(t)
    except ValueError:
        raise _bad(spec, what, f"{text!r} is not a number of seconds") from None
    if not math.isfinite(v) or v < 0:
        raise _bad(spec, what, f"{text!r} must be seconds >= 0")
    return v


def _value(spec: str, kind: str, channel: str, text: str) -> float:
    text = text.strip()
    if kind == "spikes":
        t = text.removesuffix("/s")
        try:
            v = float(t)
        except ValueError:
            raise _bad(spec, "VALUE", f"{text!r} is not a rate per second") from None
        if not math.isfinite(v) or v <= 0:
            raise _bad(spec, "VALUE", f"{text!r} must be a rate > 0 per second")
        return v
    units = ACCEL_UNITS if channel == "accelerometer" else LENGTH_UNITS
    m = re.fullmatch(r"([-+]?[0-9.]+(?:[eE][-+]?[0-9]+)?)\s*([a-z][a-z/^0-9]*)", text)
    if m is None or m.group(2) not in units:
        raise _bad(spec, "VALUE", f"{text!r} needs a unit: one of {', '.join(units)}")
    try:
        v = float(m.group(1)) * units[m.group(2)]
    except ValueError:
        raise _bad(spec, "VALUE", f"{text!r} is not a number with a unit") from None
    if not math.isfinite(v):
        raise _bad(spec, "VALUE", f"{text!r} is not finite")
    if kind in ("noise", "saturate") and v <= 0:
        raise _bad(spec, "VALUE", f"{text!r} must be > 0 for {kind}")
    return v


def parse_fault(spec: str) -> FaultSpec:
    """Parse one ``--fault`` SPEC; a bad one raises a one-line :class:`ConfigError`."""
    m = _SPEC.match(spec.strip())
    if m is None:
        raise ConfigError(f"--fault {spec!r}: not of the form {FORM}")
    kind, channel, start, dur, value = m.groups()
    if kind not in KINDS:
        raise _bad(spec, "KIND", f"{kind!r} is unknown (one of {', '.join(KINDS)})")
    if channel not in CHANNELS:
        raise _bad(spec, "CHANNEL", f"{channel!r} is unknown (one of {', '.join(CHANNELS)})")
    start_s = _seconds(spec, start, "START")
    dur_s = None if dur is None else _seconds(spec, dur, "DURATION")
    if dur_s is not None and dur_s <= 0:
        raise _bad(spec, "DURATION", f"{dur!r} must be > 0")
    if kind in NEEDS_VALUE and value is None:
        raise _bad(spec, "VALUE", f"is missing: {kind} needs =VALUE")
    if kind not in NEEDS_VALUE and value is not None:
        raise _bad(spec, "VALUE", f"{value!r} is not taken by {kind}")
    v = None if value is None else _value(spec, kind, channel, value)
    return FaultSpec(spec.strip(), kind, channel, start_s, dur_s, v)


def fault_table(faults: list[FaultSpec], dt_s: float, scales_m: tuple[float, float, float]
                ) -> np.ndarray:
    """The compiled table: one row per fault, values in the sample's raw units.

    ``scales_m``: SI per raw unit of the linear encoder (m), the shaft encoder (m at the table
    through the nominal lead) and the accelerometer (m/s^2); the camera is already in m.
    """
    fp = np.zeros((max(len(faults), 1), N_FP))
    fp[:, FP.KIND] = -1.0
    per_raw = (*scales_m, 1.0)
    for i, f in enumerate(faults):
        ch = CHANNELS.index(f.channel)
        fp[i, FP.KIND] = KINDS.index(f.kind)
        fp[i, FP.CH] = ch
        fp[i, FP.K0] = math.ceil(f.start_s / dt_s - 1e-9)
        fp[i, FP.K1] = 2**62 if f.duration_s is None else math.ceil(f.end_s / dt_s - 1e-9)
        if f.value is not None:
            v = f.value if f.kind == "spikes" else f.value / per_raw[ch]
            fp[i, FP.VALUE] = v * dt_s if f.kind == "drift" else v
        fp[i, FP.SPIKE] = SPIKE_SIZE[f.channel] / per_raw[ch]
    return fp


class FaultArrays(NamedTuple):
    """What :func:`apply_faults` takes besides the step and the sample, for one run (a named
    tuple: the compiled loop takes it as one argument)."""

    fp: np.ndarray
    fs: np.ndarray
    seed: int
    spike_p: np.ndarray


class NoFaults(FaultArrays):
    """The fault arrays of a run without injected faults: the loop compiles no fault code."""

    __slots__ = ()


def fault_arrays(faults: list[FaultSpec], cfg, rng: np.random.Generator,
                 dt_s: float) -> FaultArrays:
    """The fault table of a run in the sample's raw units (scales of the configuration's
    sensors and nominal lead), its freeze memory, its seed (one draw of ``rng``) and each
    fault's spike probability per sample. The batch runner and the virtual rig both build it
    here, from the same stream, so a fault acts the same in both."""
    from shaketable.sensors.accelerometer import AP

    fp = fault_table(faults, dt_s, (
        cfg.linear_encoder.resolution_m,
        cfg.model.m_per_rad * cfg.shaft_encoder.resolution_rad,
        float(cfg.accelerometer.pack()[AP.LSB])))
    spike_p = np.array([(f.value or 0.0) * (1.0 / cfg.camera.fps if f.channel == "camera"
                                            else dt_s) for f in faults] or [0.0])
    cls = FaultArrays if faults else NoFaults
    return cls(fp, np.zeros((fp.shape[0], FAULT_MEMORY.n)), int(rng.integers(2**62)), spike_p)


@njit(cache=True)
def _uniform(seed: int, k: int, i: int, j: int) -> float:
    """A counter-based uniform in (0, 1): splitmix64 of (seed, step, fault, draw)."""
    z = np.uint64(seed) ^ (np.uint64(k) * np.uint64(0x9E3779B97F4A7C15))
    z ^= np.uint64(i * 0x632BE59BD9B4E019 + j * 0x8CB92BA72F3D8DD7 + 1)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return (float(z >> np.uint64(11)) + 0.5) / 9007199254740992.0


@njit(cache=True)
def apply_faults(k: int, smp: np.ndarray, fp: np.ndarray, fs: np.ndarray, seed: int,
                 spike_p: np.ndarray) -> None:
    """Apply every active fault of table ``fp`` to the sample at step k (raw units).

    ``fs`` (one :data:`FAULT_MEMORY` row per fault) holds each freeze's value; ``spike_p`` the
    per-sample spike probability of each fault (rate / the channel's sample rate). Encoder
    counts and DAQ codes stay whole.
    """
    for i in range(fp.shape[0]):
        kind = int(fp[i, FP.KIND])
        if kind < 0 or k < fp[i, FP.K0] or k >= fp[i, FP.K1]:
            continue
        ch = int(fp[i, FP.CH])
        slot = (SMP.ENC if ch == FC.LINEAR_ENCODER else SMP.SHAFT if ch == FC.SHAFT_ENCODER
                else SMP.ACC if ch == FC.ACCELEROMETER else SMP.CAM_X)
        v = smp[slot]
        if math.isnan(v) and kind != FK.DROPOUT:
            continue  # no camera frame at this step
        if kind == FK.DROPOUT:
            v = np.nan
        elif kind == FK.FREEZE:
            if fs[i, FS.HELD] == 0.0:
                fs[i, FS.VALUE] = v
                fs[i, FS.HELD] = 1.0
            v = fs[i, FS.VALUE]
        elif kind == FK.BIAS:
            v += fp[i, FP.VALUE]
        elif kind == FK.DRIFT:
            v += fp[i, FP.VALUE] * (k - fp[i, FP.K0])
        elif kind == FK.NOISE:
            u1 = _uniform(seed, k, i, 0)
            u2 = _uniform(seed, k, i, 1)
            v += fp[i, FP.VALUE] * math.sqrt(-2.0 * math.log(u1)) * math.cos(2 * math.pi * u2)
        elif kind == FK.SPIKES:
            if _uniform(seed, k, i, 0) < spike_p[i]:
                sign = 1.0 if _uniform(seed, k, i, 1) < 0.5 else -1.0
                v += sign * fp[i, FP.SPIKE]
        elif kind == FK.SATURATE:
            lim = fp[i, FP.VALUE]
            v = min(max(v, -lim), lim)
        if ch != FC.CAMERA and not math.isnan(v):
            v = math.floor(v + 0.5)  # counters and the DAQ deliver whole counts
        smp[slot] = v


def inject_faults(k, smp, faults):
    """:func:`apply_faults` of ``faults`` (a :class:`FaultArrays`), compiled only for a run that
    has faults (a :class:`NoFaults` compiles to nothing)."""
    raise NotImplementedError("inject_faults runs inside compiled code only")


@overload(inject_faults, jit_options={"cache": True})
def _inject_faults(k, smp, faults):
    cls = getattr(faults, "instance_class", None)
    if cls is NoFaults:
        def nothing(k, smp, faults):
            return None

        return nothing
    if cls is FaultArrays:
        def inject(k, smp, faults):
            apply_faults(k, smp, faults.fp, faults.fs, faults.seed, faults.spike_p)

        return inject
    return None
