"""The rig protocol, version 1: fixed little-endian UDP datagrams (docs/rig-protocol.md).

Every datagram starts with the same 8-byte header (magic "ST", version, type, session). This
module packs and unpacks each type with :mod:`struct`, validating the header, the length and
the values, and raising :class:`ProtocolError` naming what was wrong. The real-time loop uses
the numpy dtypes below (same layout, checked by the tests) to decode a sample into the
controller's flat array without building Python objects.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

import numpy as np

from shaketable.errors import ShaketableError
from shaketable.sim.datagram import N_SAMPLE, SMP

MAGIC = 0x5453  # b"ST" on the wire
VERSION = 1
HEADER = struct.Struct("<HBBI")  # magic, version, type, session

(T_HELLO, T_WELCOME, T_SAMPLE, T_SAMPLE_TRUTH, T_COMMAND, T_HEARTBEAT, T_ARM, T_DISARM,
 T_BYE, T_REJECT) = range(1, 11)
TYPE_NAMES = {T_HELLO: "HELLO", T_WELCOME: "WELCOME", T_SAMPLE: "SAMPLE",
              T_SAMPLE_TRUTH: "SAMPLE+TRUTH", T_COMMAND: "COMMAND", T_HEARTBEAT: "HEARTBEAT",
              T_ARM: "ARM", T_DISARM: "DISARM", T_BYE: "BYE", T_REJECT: "REJECT"}

NONE_U32 = 0xFFFFFFFF  # "no value" for a u32 field (idle run step, no command yet)

# HELLO flags (controller -> rig) and WELCOME flags (rig -> controller).
HF_WANT_TRUTH = 1  # a virtual rig may add the twin's truth to each sample (debug extension)
HF_NOISE_OFFSET = 2  # a virtual rig draws this session's noise from its seed + noise_offset
HF_ALL = HF_WANT_TRUTH | HF_NOISE_OFFSET
WF_LOCKSTEP = 1  # the rig advances one step per command instead of by its clock
WF_TRUTH = 2  # samples carry the truth extension (type SAMPLE+TRUTH)
WF_NO_VOLTAGES = 4  # the drive reports no applied voltages: vd, vq are NaN in every sample
# COMMAND flags.
CF_ENABLE = 1
CF_ESTOP = 2
# REJECT codes.
RJ_VERSION, RJ_BAD_HELLO, RJ_PERIOD, RJ_NO_SESSION, RJ_BUSY = 1, 2, 3, 4, 5

HELLO = struct.Struct("<HBBI III I")  # steps_planned, flags, period_ns, noise_offset
# period_ns, watchdog_ns, flags, n_channels, reserved, stroke_m, description[32]
WELCOME_FIXED = struct.Struct("<HBBI IIIHH d 32s")
CHANNEL = struct.Struct("<16sd")  # name, SI units per raw unit
# seq, run_step, t_ns, status, ack_seq, hold_ns, enc, shaft, acc, cam_x, cam_age, iq_cmd, vd,
# vq, iq_meas
SAMPLE = struct.Struct("<HBBI IIQIII iii dddddd")
TRUTH = struct.Struct("<7d")  # x, v, a, structure drift, structure abs. acc., id, iq
COMMAND = struct.Struct("<HBBI III I d")  # seq, sample_seq, flags, reserved, torque_n_m
HEARTBEAT = struct.Struct("<HBBI II Q")  # seq, echo_seq, t_ns
ARM = struct.Struct("<HBBI II")  # seq, reserved
DISARM = struct.Struct("<HBBI II")  # seq, reason code
BYE = struct.Struct("<HBBI")
REJECT = struct.Struct("<HBBI I 60s")  # code, message

# The channels of a sample, in the order of the WELCOME's channel table, with their SI unit.
CHANNELS: tuple[tuple[str, str], ...] = (
    ("enc", "m"), ("shaft", "rad"), ("acc", "m/s^2"), ("cam_x", "m"), ("cam_age", "s"),
    ("iq_cmd", "A"), ("vd", "V"), ("vq", "V"), ("iq_meas", "A"),
)
CH_INDEX = {name: i for i, (name, _) in enumerate(CHANNELS)}
WELCOME_SIZE = WELCOME_FIXED.size + len(CHANNELS) * CHANNEL.size

# The same layouts as numpy dtypes, for decoding in place in the real-time loop.
SAMPLE_DTYPE = np.dtype([
    ("magic", "<u2"), ("version", "u1"), ("type", "u1"), ("session", "<u4"),
    ("seq", "<u4"), ("run_step", "<u4"), ("t_ns", "<u8"), ("status", "<u4"),
    ("ack_seq", "<u4"), ("hold_ns", "<u4"), ("enc", "<i4"), ("shaft", "<i4"), ("acc", "<i4"),
    ("cam_x", "<f8"), ("cam_age", "<f8"), ("iq_cmd", "<f8"), ("vd", "<f8"), ("vq", "<f8"),
    ("iq_meas", "<f8"),
])
COMMAND_DTYPE = np.dtype([
    ("magic", "<u2"), ("version", "u1"), ("type", "u1"), ("session", "<u4"),
    ("seq", "<u4"), ("sample_seq", "<u4"), ("flags", "<u4"), ("reserved", "<u4"),
    ("torque", "<f8"),
])
assert SAMPLE_DTYPE.itemsize == SAMPLE.size and COMMAND_DTYPE.itemsize == COMMAND.size


class ProtocolError(ShaketableError):
    """A datagram that does not follow the protocol (names the field and what was expected)."""


def _header(buf: bytes, want_type: int | None = None) -> tuple[int, int]:
    if len(buf) < HEADER.size:
        raise ProtocolError(f"datagram of {len(buf)} bytes: expected at least the "
                            f"{HEADER.size}-byte header")
    magic, version, mtype, session = HEADER.unpack_from(buf)
    if magic != MAGIC:
        raise ProtocolError(f"magic 0x{magic:04x}: expected 0x{MAGIC:04x} (bytes 'S' 'T'); "
                            "not a shaketable rig datagram")
    if version != VERSION:
        raise ProtocolError(f"protocol version {version}: this side speaks version {VERSION}")
    if mtype not in TYPE_NAMES:
        raise ProtocolError(f"message type {mtype}: expected one of "
                            f"{', '.join(f'{k} {v}' for k, v in TYPE_NAMES.items())}")
    if want_type is not None and mtype != want_type:
        raise ProtocolError(f"message type {TYPE_NAMES[mtype]}: expected "
                            f"{TYPE_NAMES[want_type]}")
    return mtype, session


def message_type(buf: bytes) -> tuple[int, int]:
    """(type, session) of a datagram, after validating its header."""
    return _header(buf)


def _size(buf: bytes, mtype: int, size: int) -> None:
    if len(buf) != size:
        raise ProtocolError(f"{TYPE_NAMES[mtype]} of {len(buf)} bytes: expected {size}")


def _ascii(raw: bytes, what: str) -> str:
    try:
        return raw.rstrip(b"\0").decode("ascii")
    except UnicodeDecodeError:
        raise ProtocolError(f"{what} is not ASCII: {raw!r}") from None


def _put_ascii(text: str, n: int, what: str) -> bytes:
    raw = text.encode("ascii", "replace")
    if len(raw) > n:
        raise ProtocolError(f"{what} {text!r} is {len(raw)} bytes: at most {n} fit")
    return raw


# ---- HELLO -----------------------------------------------------------------------------

@dataclass(frozen=True)
class Hello:
    session: int
    steps_planned: int = 0  # 0: unknown
    flags: int = 0
    period_ns: int = 1_000_000
    noise_offset: int = 0  # with HF_NOISE_OFFSET: a virtual rig's seed offset (else 0)


def pack_hello(h: Hello) -> bytes:
    if not 0 < h.session < 2**32:
        raise ProtocolError(f"session {h.session}: expected a number in [1, 2**32 - 1]")
    if not 0 <= h.noise_offset < 2**32:
        raise ProtocolError(f"noise_offset {h.noise_offset}: expected a number in "
                            "[0, 2**32 - 1]")
    return HELLO.pack(MAGIC, VERSION, T_HELLO, h.session, h.steps_planned, h.flags,
                      h.period_ns, h.noise_offset)


def unpack_hello(buf: bytes) -> Hello:
    _, session = _header(buf, T_HELLO)
    _size(buf, T_HELLO, HELLO.size)
    _, _, _, _, steps, flags, period, offset = HELLO.unpack(buf)
    if session == 0:
        raise ProtocolError("HELLO with session 0: expected a non-zero session number")
    if period == 0:
        raise ProtocolError("HELLO with period_ns 0: expected the control period in ns")
    if flags & ~HF_ALL:
        raise ProtocolError(f"HELLO flags 0x{flags:x}: expected only bit 0 (truth wanted) "
                            "and bit 1 (noise offset given)")
    if offset and not flags & HF_NOISE_OFFSET:
        raise ProtocolError(f"HELLO noise_offset {offset} without flag bit 1: expected 0")
    return Hello(session, steps, flags, period, offset)


# ---- WELCOME ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Welcome:
    session: int
    period_ns: int
    watchdog_ns: int
    flags: int
    stroke_m: float
    description: str
    scales: tuple[float, ...]  # SI units per raw unit, in CHANNELS order

    @property
    def lockstep(self) -> bool:
        return bool(self.flags & WF_LOCKSTEP)

    @property
    def truth(self) -> bool:
        return bool(self.flags & WF_TRUTH)

    @property
    def no_voltages(self) -> bool:
        return bool(self.flags & WF_NO_VOLTAGES)

    def scale(self, name: str) -> float:
        return self.scales[CH_INDEX[name]]


def pack_welcome(w: Welcome) -> bytes:
    if len(w.scales) != len(CHANNELS):
        raise ProtocolError(f"{len(w.scales)} channel scales: expected {len(CHANNELS)}")
    out = [WELCOME_FIXED.pack(MAGIC, VERSION, T_WELCOME, w.session, w.period_ns,
                              w.watchdog_ns, w.flags, len(CHANNELS), 0, w.stroke_m,
                              _put_ascii(w.description, 32, "rig description"))]
    for (name, _), scale in zip(CHANNELS, w.scales, strict=True):
        out.append(CHANNEL.pack(name.encode("ascii"), float(scale)))
    return b"".join(out)


def unpack_welcome(buf: bytes) -> Welcome:
    _, session = _header(buf, T_WELCOME)
    if len(buf) < WELCOME_FIXED.size:
        raise ProtocolError(f"WELCOME of {len(buf)} bytes: expected at least "
                            f"{WELCOME_FIXED.size}")
    (_, _, _, _, period, watchdog, flags, n_ch, _, stroke,
     desc) = WELCOME_FIXED.unpack_from(buf)
    _size(buf, T_WELCOME, WELCOME_FIXED.size + n_ch * CHANNEL.size)
    if period == 0:
        raise ProtocolError("WELCOME with period_ns 0: expected the rig's control period")
    if not (math.isfinite(stroke) and stroke > 0):
        raise ProtocolError(f"WELCOME stroke_m {stroke}: expected the limit switches' "
                            "distance from the centre, > 0 m")
    scales: dict[str, float] = {}
    for i in range(n_ch):
        raw, scale = CHANNEL.unpack_from(buf, WELCOME_FIXED.size + i * CHANNEL.size)
        name = _ascii(raw, f"channel {i} name")
        if not (math.isfinite(scale) and scale != 0.0):
            raise ProtocolError(f"channel {name!r} scale {scale}: expected a finite, "
                                "non-zero number of SI units per raw unit")
        scales[name] = scale
    missing = [name for name, _ in CHANNELS if name not in scales]
    if missing:
        raise ProtocolError(f"WELCOME lacks channel(s) {', '.join(missing)}: a version-1 rig "
                            f"states {', '.join(n for n, _ in CHANNELS)}")
    return Welcome(session, period, watchdog, flags, stroke, _ascii(desc, "rig description"),
                   tuple(scales[name] for name, _ in CHANNELS))


# ---- SAMPLE ----------------------------------------------------------------------------

@dataclass
class Sample:
    session: int
    seq: int
    run_step: int  # NONE_U32 while idle (not armed)
    t_ns: int
    status: int
    ack_seq: int  # the command applied over the period ending here (NONE_U32: none)
    hold_ns: int  # rig time from that command's arrival to this sample
    enc: int
    shaft: int
    acc: int
    cam_x: float = math.nan
    cam_age: float = 0.0
    iq_cmd: float = 0.0
    vd: float = 0.0
    vq: float = 0.0
    iq_meas: float = 0.0
    truth: tuple[float, ...] | None = field(default=None)


I32 = (-2**31, 2**31 - 1)


def pack_sample(s: Sample) -> bytes:
    for name in ("enc", "shaft", "acc"):
        v = getattr(s, name)
        if not I32[0] <= v <= I32[1]:
            raise ProtocolError(f"sample {name} = {v}: expected a count in the int32 range")
    mtype = T_SAMPLE if s.truth is None else T_SAMPLE_TRUTH
    body = SAMPLE.pack(MAGIC, VERSION, mtype, s.session, s.seq, s.run_step, s.t_ns, s.status,
                       s.ack_seq, s.hold_ns, s.enc, s.shaft, s.acc, s.cam_x, s.cam_age,
                       s.iq_cmd, s.vd, s.vq, s.iq_meas)
    return body if s.truth is None else body + TRUTH.pack(*s.truth)


def unpack_sample(buf: bytes) -> Sample:
    mtype, _ = _header(buf)
    if mtype not in (T_SAMPLE, T_SAMPLE_TRUTH):
        raise ProtocolError(f"message type {TYPE_NAMES[mtype]}: expected SAMPLE")
    _size(buf, mtype, SAMPLE.size + (TRUTH.size if mtype == T_SAMPLE_TRUTH else 0))
    f = SAMPLE.unpack_from(buf)
    s = Sample(*f[3:])
    for name in ("cam_age", "iq_cmd", "vd", "vq", "iq_meas"):
        if not math.isfinite(getattr(s, name)):
            raise ProtocolError(f"sample {s.seq}: {name} = {getattr(s, name)}, expected a "
                                "finite number (only cam_x may be NaN: no camera sample)")
    if mtype == T_SAMPLE_TRUTH:
        s.truth = TRUTH.unpack_from(buf, SAMPLE.size)
    return s


def sample_to_array(s: Sample, w: Welcome, smp: np.ndarray) -> None:
    """The controller's flat sample (sim/datagram.py) from a decoded datagram: counts stay
    counts (the controller step scales them), the analogue channels become SI units."""
    smp[SMP.SEQ] = s.seq
    smp[SMP.T] = s.t_ns * 1e-9
    smp[SMP.ENC] = s.enc
    smp[SMP.SHAFT] = s.shaft
    smp[SMP.ACC] = s.acc
    smp[SMP.CAM_X] = s.cam_x * w.scale("cam_x")
    smp[SMP.CAM_AGE] = s.cam_age * w.scale("cam_age")
    smp[SMP.IQ_CMD] = s.iq_cmd * w.scale("iq_cmd")
    smp[SMP.VD] = s.vd * w.scale("vd")
    smp[SMP.VQ] = s.vq * w.scale("vq")
    smp[SMP.IQ_MEAS] = s.iq_meas * w.scale("iq_meas")
    smp[SMP.STATUS] = s.status


assert N_SAMPLE == 12


# ---- COMMAND ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Command:
    session: int
    seq: int
    sample_seq: int
    flags: int
    torque_n_m: float

    @property
    def enable(self) -> bool:
        return bool(self.flags & CF_ENABLE) and not self.flags & CF_ESTOP

    @property
    def estop(self) -> bool:
        return bool(self.flags & CF_ESTOP)


def pack_command(c: Command) -> bytes:
    if not math.isfinite(c.torque_n_m):
        raise ProtocolError(f"command torque {c.torque_n_m}: expected a finite number of N m")
    return COMMAND.pack(MAGIC, VERSION, T_COMMAND, c.session, c.seq, c.sample_seq, c.flags, 0,
                        c.torque_n_m)


def unpack_command(buf: bytes) -> Command:
    _, session = _header(buf, T_COMMAND)
    _size(buf, T_COMMAND, COMMAND.size)
    _, _, _, _, seq, sample_seq, flags, _, torque = COMMAND.unpack(buf)
    if not math.isfinite(torque):
        raise ProtocolError(f"command {seq}: torque {torque}, expected a finite number of N m")
    if flags & ~(CF_ENABLE | CF_ESTOP):
        raise ProtocolError(f"command {seq}: flags 0x{flags:x}, expected only bits 0 (enable) "
                            "and 1 (e-stop)")
    return Command(session, seq, sample_seq, flags, torque)


# ---- small messages --------------------------------------------------------------------

def pack_heartbeat(session: int, seq: int, echo_seq: int, t_ns: int) -> bytes:
    return HEARTBEAT.pack(MAGIC, VERSION, T_HEARTBEAT, session, seq, echo_seq, t_ns)


def unpack_heartbeat(buf: bytes) -> tuple[int, int, int, int]:
    """(session, seq, echo_seq, t_ns)."""
    _header(buf, T_HEARTBEAT)
    _size(buf, T_HEARTBEAT, HEARTBEAT.size)
    _, _, _, session, seq, echo, t_ns = HEARTBEAT.unpack(buf)
    return session, seq, echo, t_ns


def pack_arm(session: int, seq: int) -> bytes:
    return ARM.pack(MAGIC, VERSION, T_ARM, session, seq, 0)


def pack_disarm(session: int, seq: int, reason: int = 0) -> bytes:
    return DISARM.pack(MAGIC, VERSION, T_DISARM, session, seq, reason)


def unpack_arm(buf: bytes) -> tuple[int, int]:
    mtype, session = _header(buf)
    if mtype not in (T_ARM, T_DISARM):
        raise ProtocolError(f"message type {TYPE_NAMES[mtype]}: expected ARM or DISARM")
    _size(buf, mtype, ARM.size)
    return session, ARM.unpack(buf)[4]


def pack_bye(session: int) -> bytes:
    return BYE.pack(MAGIC, VERSION, T_BYE, session)


def pack_reject(session: int, code: int, message: str) -> bytes:
    return REJECT.pack(MAGIC, VERSION, T_REJECT, session, code,
                       message.encode("ascii", "replace")[:60])


def unpack_reject(buf: bytes) -> tuple[int, str]:
    _header(buf, T_REJECT)
    _size(buf, T_REJECT, REJECT.size)
    _, _, _, _, code, msg = REJECT.unpack(buf)
    return code, msg.rstrip(b"\0").decode("ascii", "replace")
