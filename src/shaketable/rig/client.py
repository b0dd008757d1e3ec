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
from shaketable.sim.datagram import (
    SMP_ACC,
    SMP_CAM_AGE,
    SMP_CAM_X,
    SMP_ENC,
    SMP_IQ_CMD,
    SMP_IQ_MEAS,
    SMP_SEQ,
    SMP_SHAFT,
    SMP_STATUS,
    SMP_T,
    SMP_VD,
    SMP_VQ,
)

RECV_SIZE = 2048


class RigError(ShaketableError):
    """The rig did not answer, refused the session, or spoke something else."""


# Field offsets inside a SAMPLE (docs/rig-protocol.md), as element indices of the views.
U4_SEQ, U4_RUN_STEP, U4_T_LO, U4_T_HI, U4_STATUS, U4_ACK, U4_HOLD = range(7)
F8_CAM_X, F8_CAM_AGE, F8_IQ_CMD, F8_VD, F8_VQ, F8_IQ_MEAS = range(6)
# Scales the decoder applies (the counts stay counts: the controller step scales them).
SC_CAM_X, SC_CAM_AGE, SC_IQ_CMD, SC_VD, SC_VQ, SC_IQ_MEAS = range(6)


@njit(cache=True)
def decode_sample(u4: np.ndarray, i4: np.ndarray, f8: np.ndarray, tr: np.ndarray,
                  has_truth: bool, scales: np.ndarray, smp: np.ndarray,
                  truth: np.ndarray) -> None:
    smp[SMP_SEQ] = u4[U4_SEQ]
    smp[SMP_T] = (u4[U4_T_LO] + 4294967296.0 * u4[U4_T_HI]) * 1e-9
    smp[SMP_STATUS] = u4[U4_STATUS]
    smp[SMP_ENC] = i4[0]
    smp[SMP_SHAFT] = i4[1]
    smp[SMP_ACC] = i4[2]
    smp[SMP_CAM_X] = f8[F8_CAM_X] * scales[SC_CAM_X]
    smp[SMP_CAM_AGE] = f8[F8_CAM_AGE] * scales[SC_CAM_AGE]
    smp[SMP_IQ_CMD] = f8[F8_IQ_CMD] * scales[SC_IQ_CMD]
    smp[SMP_VD] = f8[F8_VD] * scales[SC_VD]
    smp[SMP_VQ] = f8[F8_VQ] * scales[SC_VQ]
    smp[SMP_IQ_MEAS] = f8[F8_IQ_MEAS] * scales[SC_IQ_MEAS]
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
        self.rx_u4 = self.rx[8:36].view("<u4")
        self.rx_i4 = self.rx[36:48].view("<i4")
        self.rx_f8 = self.rx[48:96].view("<f8")
        self.rx_tr = self.rx[96:152].view("<f8")
        # The sample kept for the loop (the newest; the receive buffer moves on) and its views.
        self.kept = np.zeros(proto.SAMPLE.size + proto.TRUTH.size, dtype=np.uint8)
        self.k_u4 = self.kept[8:36].view("<u4")
        self.k_i4 = self.kept[36:48].view("<i4")
        self.k_f8 = self.kept[48:96].view("<f8")
        self.k_tr = self.kept[96:152].view("<f8")
        self.kept_ns = 0
        # Command buffer and views.
        self.tx = np.zeros(proto.COMMAND.size, dtype=np.uint8)
        self.tx_u4 = self.tx[8:24].view("<u4")
        self.tx_f8 = self.tx[24:32].view("<f8")
        self.tx_mv = memoryview(self.tx)
        self.cmd_seq = 0
        # The largest torque a command may carry, N m; none until the loop sets its limit.
        self.limit_n_m = 0.0
        self.last_torque = 0.0
        self.stale = 0  # samples dropped as older than one already used
        self.scales = np.ones(6)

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
                    self.scales[:] = [w.scale(n) for n in ("cam_x", "cam_age", "iq_cmd",
                                                           "vd", "vq", "iq_meas")]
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
        u4[0] = self.cmd_seq
        u4[1] = sample_seq
        u4[2] = flags
        self.tx_f8[0] = torque
        self.last_torque = torque
        with contextlib.suppress(ConnectionRefusedError, BlockingIOError):
            self.sock.send(self.tx_mv)
        return torque

    def send_arm(self, arm: bool) -> None:
        self.cmd_seq += 1
        data = (proto.pack_arm if arm else proto.pack_disarm)(self.session, self.cmd_seq)
        with contextlib.suppress(ConnectionRefusedError, BlockingIOError):
            self.sock.send(data)
