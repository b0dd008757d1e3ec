"""The controller's end of the rig protocol: a UDP socket, the handshake, in-place codecs.

The datagrams of the loop are received into and sent from preallocated buffers; a compiled
function decodes a sample straight into the controller's flat sample array (and the truth
extension, when the rig sends one), so a cycle builds no arrays.
"""

from __future__ import annotations

import contextlib
import math
import os
import socket
import time

import numpy as np
from numba import njit

from shaketable.errors import ShaketableError
from shaketable.rig import protocol as proto
from shaketable.rig.realtime import now_ns
from shaketable.sim.datagram import SMP
from shaketable.sim.twin import TRUTH
from shaketable.slots import Layout, Slot

RECV_SIZE = 2048


class RigError(ShaketableError):
    """The rig did not answer, refused the session, or spoke something else."""


# A SAMPLE's fields (docs/rig-protocol.md) as the typed views over the datagram see them: the
# unsigned words (t_ns as its two halves), the counts, the analogue values.
SAMPLE_U4 = Layout("U4_", [
    Slot("U4_SEQ", 1, "", "the rig's sample counter", "count"),
    Slot("U4_RUN_STEP", 1, "steps", "control step since ARM (0xFFFFFFFF while idle)", "count"),
    Slot("U4_T_LO", 1, "ns", "the rig's clock, low word"),
    Slot("U4_T_HI", 1, "2^32 ns", "the rig's clock, high word"),
    Slot("U4_STATUS", 1, "", "status bits (sim/datagram.py ST_*)", "code"),
    Slot("U4_ACK", 1, "", "seq of the COMMAND applied over the period (0xFFFFFFFF: none)",
         "count"),
    Slot("U4_HOLD", 1, "ns", "rig time from that command's arrival to this sample"),
])
SAMPLE_I4 = Layout("I4_", [
    Slot("I4_ENC", 1, "counts", "linear encoder", "count"),
    Slot("I4_SHAFT", 1, "counts", "shaft encoder", "count"),
    Slot("I4_ACC", 1, "codes", "accelerometer DAQ code", "count"),
])
# Each in the raw unit of its WELCOME channel (same name, lower case): the decoder applies the
# channel's scale (the counts stay counts: the controller step scales them).
SAMPLE_F8 = Layout("F8_", [
    Slot("F8_CAM_X", 1, "raw", "newest camera measurement since the previous sample (NaN: none)"),
    Slot("F8_CAM_AGE", 1, "raw", "its age at this sample"),
    Slot("F8_IQ_CMD", 1, "raw", "current reference over the last period"),
    Slot("F8_VD", 1, "raw", "average applied d voltage over the last period"),
    Slot("F8_VQ", 1, "raw", "average applied q voltage over the last period"),
    Slot("F8_IQ_MEAS", 1, "raw", "measured q current at the sample"),
])
U4, I4, F8 = (SAMPLE_U4.index("SampleU4"), SAMPLE_I4.index("SampleI4"),
              SAMPLE_F8.index("SampleF8"))
F8_CHANNELS = tuple(s.name.removeprefix("F8_").lower() for s in SAMPLE_F8.slots)
# A COMMAND's fields after the header.
COMMAND_U4 = Layout("CU4_", [
    Slot("CU4_SEQ", 1, "", "the command's sequence number", "count"),
    Slot("CU4_SAMPLE_SEQ", 1, "", "seq of the sample it answers", "count"),
    Slot("CU4_FLAGS", 1, "", "command flags (rig/protocol.py CF_*)", "code"),
    Slot("CU4_RESERVED", 1, "", "zero"),
])
COMMAND_F8 = Layout("CF8_", [Slot("CF8_TORQUE", 1, "N m", "torque command")])
CU4, CF8 = COMMAND_U4.index("CommandU4"), COMMAND_F8.index("CommandF8")


def _views(start: int, *parts: tuple[Layout, int]) -> tuple[slice, ...]:
    """Byte ranges of consecutive typed views from ``start``: (layout, bytes per entry) each."""
    out = []
    for layout, width in parts:
        out.append(slice(start, start + width * layout.n))
        start = out[-1].stop
    return tuple(out)


U4_BYTES, I4_BYTES, F8_BYTES, TRUTH_BYTES = _views(
    proto.HEADER.size, (SAMPLE_U4, 4), (SAMPLE_I4, 4), (SAMPLE_F8, 8), (TRUTH, 8))
CU4_BYTES, CF8_BYTES = _views(proto.HEADER.size, (COMMAND_U4, 4), (COMMAND_F8, 8))


@njit(cache=True)
def decode_sample(u4: np.ndarray, i4: np.ndarray, f8: np.ndarray, tr: np.ndarray,
                  has_truth: bool, scales: np.ndarray, smp: np.ndarray,
                  truth: np.ndarray) -> None:
    smp[SMP.SEQ] = u4[U4.SEQ]
    smp[SMP.T] = (u4[U4.T_LO] + 4294967296.0 * u4[U4.T_HI]) * 1e-9
    smp[SMP.STATUS] = u4[U4.STATUS]
    smp[SMP.ENC] = i4[I4.ENC]
    smp[SMP.SHAFT] = i4[I4.SHAFT]
    smp[SMP.ACC] = i4[I4.ACC]
    smp[SMP.CAM_X] = f8[F8.CAM_X] * scales[F8.CAM_X]
    smp[SMP.CAM_AGE] = f8[F8.CAM_AGE] * scales[F8.CAM_AGE]
    smp[SMP.IQ_CMD] = f8[F8.IQ_CMD] * scales[F8.IQ_CMD]
    smp[SMP.VD] = f8[F8.VD] * scales[F8.VD]
    smp[SMP.VQ] = f8[F8.VQ] * scales[F8.VQ]
    smp[SMP.IQ_MEAS] = f8[F8.IQ_MEAS] * scales[F8.IQ_MEAS]
    if has_truth:
        for i in range(truth.shape[0]):
            truth[i] = tr[i]
    else:
        truth[:] = np.nan


class RigClient:
    """One session with a rig at ``host:port``."""

    def __init__(self, host: str, port: int) -> None:
        self.addr = (socket.gethostbyname(host), port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.connect(self.addr)
        self.session = int.from_bytes(os.urandom(4), "little") | 1
        self.welcome: proto.Welcome | None = None
        # Receive buffer and its typed views (aligned: a numpy buffer).
        self.rx = np.zeros(RECV_SIZE, dtype=np.uint8)
        self.rx_session = self.rx[4:8].view("<u4")
        self.rx_u4 = self.rx[U4_BYTES].view("<u4")
        self.rx_i4 = self.rx[I4_BYTES].view("<i4")
        self.rx_f8 = self.rx[F8_BYTES].view("<f8")
        self.rx_tr = self.rx[TRUTH_BYTES].view("<f8")
        # The sample kept for the loop (the newest; the receive buffer moves on) and its views.
        self.kept = np.zeros(proto.SAMPLE.size + proto.TRUTH.size, dtype=np.uint8)
        self.k_u4 = self.kept[U4_BYTES].view("<u4")
        self.k_i4 = self.kept[I4_BYTES].view("<i4")
        self.k_f8 = self.kept[F8_BYTES].view("<f8")
        self.k_tr = self.kept[TRUTH_BYTES].view("<f8")
        self.kept_ns = 0
        # Command buffer and views.
        self.tx = np.zeros(proto.COMMAND.size, dtype=np.uint8)
        self.tx_u4 = self.tx[CU4_BYTES].view("<u4")
        self.tx_f8 = self.tx[CF8_BYTES].view("<f8")
        self.tx_mv = memoryview(self.tx)
        self.cmd_seq = 0
        # The largest torque a command may carry, N m; none until the loop sets its limit.
        self.limit_n_m = 0.0
        self.last_torque = 0.0
        self.stale = 0  # samples dropped as older than one already used
        self.scales = np.ones(SAMPLE_F8.n)  # each F8 field's channel scale

    # -- session ---------------------------------------------------------------------------

    def handshake(self, steps_planned: int, want_truth: bool, timeout_s: float = 6.0,
                  tries: int = 6, noise_offset: int | None = None) -> proto.Welcome:
        """HELLO until WELCOME. ``noise_offset``: ask a virtual rig to draw this session's
        noise from its seed plus this (a real rig has no seed and ignores it)."""
        flags = (proto.HF_WANT_TRUTH if want_truth else 0) | (
            0 if noise_offset is None else proto.HF_NOISE_OFFSET)
        hello = proto.pack_hello(proto.Hello(self.session, steps_planned, flags,
                                             noise_offset=noise_offset or 0))
        self.sock.settimeout(timeout_s / tries)
        for _ in range(tries):
            try:
                self.sock.send(hello)
            except ConnectionRefusedError:
                time.sleep(timeout_s / tries)
                continue
            deadline = time.monotonic() + timeout_s / tries
            while time.monotonic() < deadline:
                try:
                    data = self.sock.recv(RECV_SIZE)
                except (TimeoutError, ConnectionRefusedError):
                    break
                try:
                    mtype, session = proto.message_type(data)
                except proto.ProtocolError as exc:
                    raise RigError(f"rig at udp://{self.addr[0]}:{self.addr[1]} answered "
                                   f"something else: {exc}") from None
                if mtype == proto.T_REJECT:
                    code, msg = proto.unpack_reject(data)
                    raise RigError(f"rig refused the session (code {code}): {msg}")
                if mtype == proto.T_WELCOME and session == self.session:
                    self.welcome = proto.unpack_welcome(data)
                    w = self.welcome
                    self.scales[:] = [w.scale(n) for n in F8_CHANNELS]
                    proto.HEADER.pack_into(self.tx, 0, proto.MAGIC, proto.VERSION,
                                           proto.T_COMMAND, self.session)
                    return w
        raise RigError(f"no rig answered at udp://{self.addr[0]}:{self.addr[1]} within "
                       f"{timeout_s:g} s; start one with 'shaketable rig virtual --port "
                       f"{self.addr[1]}' or check the address")

    def close(self) -> None:
        try:
            if self.welcome is not None:
                self.sock.send(proto.pack_bye(self.session))
        except OSError:
            pass
        self.sock.close()

    # -- the loop's I/O --------------------------------------------------------------------

    def set_blocking(self, timeout_s: float | None) -> None:
        if timeout_s is None:
            self.sock.setblocking(False)
        else:
            self.sock.settimeout(timeout_s)

    def recv_sample(self) -> int:
        """Receive one datagram into the buffer: its length if it is a SAMPLE of this
        session (else 0: another message, already handled), -1 if none was waiting."""
        try:
            n = self.sock.recv_into(self.rx)
        except (BlockingIOError, TimeoutError):
            return -1
        except ConnectionRefusedError:
            return -1  # an ICMP error from a rig that went away: same as silence
        rx = self.rx
        if n < 8 or rx[0] != 0x53 or rx[1] != 0x54 or rx[2] != proto.VERSION:
            return 0
        mtype = rx[3]
        if mtype == proto.T_SAMPLE or mtype == proto.T_SAMPLE_TRUTH:
            want = proto.SAMPLE.size + (proto.TRUTH.size if mtype == proto.T_SAMPLE_TRUTH
                                        else 0)
            if n != want or self.rx_session[0] != self.session:
                return 0
            return n
        return 0

    def keep(self) -> None:
        """Keep the sample in the receive buffer as the newest (stamped now)."""
        self.kept[:] = self.rx[:self.kept.size]
        self.kept_ns = now_ns()

    def decode_kept(self, smp: np.ndarray, truth: np.ndarray) -> None:
        decode_sample(self.k_u4, self.k_i4, self.k_f8, self.k_tr, self.has_truth(),
                      self.scales, smp, truth)

    def has_truth(self) -> bool:
        return bool(self.kept[3] == proto.T_SAMPLE_TRUTH)

    def send_command(self, sample_seq: int, torque: float, flags: int) -> float:
        """Send a COMMAND; returns the torque it carried: ``torque`` within +-``limit_n_m``,
        whatever computed it (a non-finite one is sent as 0 with the drive disabled)."""
        if not math.isfinite(torque):
            torque, flags = 0.0, flags & ~proto.CF_ENABLE
        torque = min(max(torque, -self.limit_n_m), self.limit_n_m)
        self.cmd_seq += 1
        u4 = self.tx_u4
        u4[CU4.SEQ] = self.cmd_seq
        u4[CU4.SAMPLE_SEQ] = sample_seq
        u4[CU4.FLAGS] = flags
        self.tx_f8[CF8.TORQUE] = torque
        self.last_torque = torque
        with contextlib.suppress(ConnectionRefusedError, BlockingIOError):
            self.sock.send(self.tx_mv)
        return torque

    def send_arm(self, arm: bool) -> None:
        self.cmd_seq += 1
        data = (proto.pack_arm if arm else proto.pack_disarm)(self.session, self.cmd_seq)
        with contextlib.suppress(ConnectionRefusedError, BlockingIOError):
            self.sock.send(data)
