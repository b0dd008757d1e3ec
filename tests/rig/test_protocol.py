"""The rig protocol: round trips, the document's hex example, bad datagrams rejected clearly."""

from __future__ import annotations

import math
import re
import struct
from pathlib import Path

import numpy as np
import pytest

from shaketable.rig import protocol as p
from shaketable.rig.client import F8_BYTES, I4_BYTES, TRUTH_BYTES, U4_BYTES, decode_sample
from shaketable.sim.datagram import N_SAMPLE, SMP

DOC = Path(__file__).resolve().parents[2] / "docs" / "rig-protocol.md"
SESSION = 0x11223344


def _sample(**kw) -> p.Sample:
    base = dict(session=SESSION, seq=1000, run_step=998, t_ns=1_000_000_000, status=0x44,
                ack_seq=999, hold_ns=250_000, enc=2000, shaft=-5000, acc=-12, cam_x=0.0099,
                cam_age=0.054, iq_cmd=1.25, vd=-0.5, vq=12.0, iq_meas=1.2)
    base.update(kw)
    return p.Sample(**base)


def _doc_hex(after: str) -> bytes:
    """The hex bytes of the code block following the line containing ``after``."""
    text = DOC.read_text()
    block = text[text.index(after):].split("```")[1]
    return bytes.fromhex(" ".join(re.findall(r"^((?:[0-9a-f]{2} )*[0-9a-f]{2})", block, re.M)))


def test_sample_round_trip_and_document_example():
    s = _sample()
    raw = p.pack_sample(s)
    assert len(raw) == 96 and raw[:4] == b"ST\x01\x03"
    assert raw == _doc_hex("Session `0x11223344`. The rig sends")
    back = p.unpack_sample(raw)
    assert back == s
    with_truth = _sample(truth=(0.01, 0.1, 1.0, 0.0, 1.0, 0.0, 1.2))
    raw_t = p.pack_sample(with_truth)
    assert len(raw_t) == 152 and raw_t[3] == p.T_SAMPLE_TRUTH
    assert p.unpack_sample(raw_t).truth == with_truth.truth


def test_nan_camera_is_no_sample_and_round_trips():
    back = p.unpack_sample(p.pack_sample(_sample(cam_x=math.nan)))
    assert math.isnan(back.cam_x)


def test_command_hello_welcome_round_trips():
    c = p.Command(SESSION, 1000, 1000, p.CF_ENABLE, 0.75)
    raw = p.pack_command(c)
    assert raw == _doc_hex("ENABLE, 0.75 N m (32 bytes)")
    assert p.unpack_command(raw) == c and c.enable and not c.estop
    h = p.Hello(SESSION, 6001, p.HF_WANT_TRUTH)
    raw_h = p.pack_hello(h)
    assert raw_h.hex(" ") in DOC.read_text()
    assert p.unpack_hello(raw_h) == h
    w = p.Welcome(SESSION, 1_000_000, 10_000_000, p.WF_LOCKSTEP, 0.09, "virtual ideal",
                  (5e-6, 2 * math.pi / 1e4, 3e-3, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0))
    raw_w = p.pack_welcome(w)
    assert len(raw_w) == p.WELCOME_SIZE == 280
    back = p.unpack_welcome(raw_w)
    assert back == w and back.lockstep and back.scale("enc") == 5e-6
    assert p.unpack_heartbeat(p.pack_heartbeat(SESSION, 5, 4, 123)) == (SESSION, 5, 4, 123)
    assert p.unpack_arm(p.pack_arm(SESSION, 7)) == (SESSION, 7)
    assert p.unpack_reject(p.pack_reject(SESSION, p.RJ_VERSION, "no")) == (p.RJ_VERSION, "no")


def test_numpy_layout_matches_struct_and_fast_decoder():
    raw = p.pack_sample(_sample(truth=(1.0,) * 7))
    rec = np.frombuffer(raw[:96], dtype=p.SAMPLE_DTYPE)[0]
    assert rec["enc"] == 2000 and rec["shaft"] == -5000 and rec["vq"] == 12.0
    buf = np.frombuffer(raw, dtype=np.uint8).copy()
    smp = np.zeros(N_SAMPLE)
    truth = np.zeros(7)
    scales = np.array([1.0, 1.0, 2.0, 1.0, 1.0, 1.0])  # iq_cmd sent as a monitor voltage
    decode_sample(buf[U4_BYTES].view("<u4"), buf[I4_BYTES].view("<i4"),
                  buf[F8_BYTES].view("<f8"), buf[TRUTH_BYTES].view("<f8"), True, scales, smp,
                  truth)
    assert smp[SMP.ENC] == 2000 and smp[SMP.CAM_X] == 0.0099 and smp[SMP.VQ] == 12.0
    assert smp[SMP.IQ_CMD] == 2.5 and np.all(truth == 1.0)
    cmd = np.frombuffer(p.pack_command(p.Command(SESSION, 1, 2, 1, -3.5)),
                        dtype=p.COMMAND_DTYPE)[0]
    assert cmd["torque"] == -3.5 and cmd["sample_seq"] == 2


@pytest.mark.parametrize(("mutate", "needle"), [
    (lambda b: b"XX" + b[2:], "magic"),
    (lambda b: b[:2] + b"\x02" + b[3:], "version 2"),
    (lambda b: b[:3] + b"\x63" + b[4:], "message type 99"),
    (lambda b: b[:50], "SAMPLE of 50 bytes: expected 96"),
    (lambda b: b[:4], "at least the 8-byte header"),
    (lambda b: b[:64] + struct.pack("<d", math.inf) + b[72:], "iq_cmd = inf"),
])
def test_bad_sample_is_rejected_with_a_clear_error(mutate, needle):
    with pytest.raises(p.ProtocolError, match=re.escape(needle)):
        p.unpack_sample(mutate(p.pack_sample(_sample())))


def test_bad_command_welcome_hello():
    good = p.pack_command(p.Command(SESSION, 1, 2, p.CF_ENABLE, 1.0))
    with pytest.raises(p.ProtocolError, match="torque nan"):
        p.unpack_command(good[:24] + struct.pack("<d", math.nan))
    with pytest.raises(p.ProtocolError, match="flags 0x8"):
        p.unpack_command(good[:16] + struct.pack("<I", 8) + good[20:])
    with pytest.raises(p.ProtocolError, match="expected COMMAND"):
        p.unpack_command(p.pack_sample(_sample()))
    with pytest.raises(p.ProtocolError, match="finite"):
        p.pack_command(p.Command(SESSION, 1, 2, 0, math.inf))
    with pytest.raises(p.ProtocolError, match="int32"):
        p.pack_sample(_sample(enc=2**31))
    w = p.Welcome(SESSION, 1_000_000, 1, 0, 0.09, "x", (1.0,) * 9)
    raw = p.pack_welcome(w)
    with pytest.raises(p.ProtocolError, match=r"scale 0\.0"):
        p.unpack_welcome(raw[:80] + struct.pack("<d", 0.0) + raw[88:])
    with pytest.raises(p.ProtocolError, match="lacks channel"):
        p.unpack_welcome(raw[:20] + struct.pack("<H", 8) + raw[22:-24])
    with pytest.raises(p.ProtocolError, match="session 0"):
        p.unpack_hello(struct.pack("<HBBI IIII", p.MAGIC, 1, p.T_HELLO, 0, 0, 0, 10**6, 0))


def test_hello_carries_a_noise_offset_only_with_its_flag():
    h = p.Hello(SESSION, 6001, p.HF_WANT_TRUTH | p.HF_NOISE_OFFSET, 1_000_000, noise_offset=7)
    raw = p.pack_hello(h)
    assert p.unpack_hello(raw) == h and struct.unpack_from("<I", raw, 20) == (7,)
    no_flag = raw[:12] + struct.pack("<I", p.HF_WANT_TRUTH) + raw[16:]
    with pytest.raises(p.ProtocolError, match="noise_offset 7 without flag bit 1"):
        p.unpack_hello(no_flag)
    with pytest.raises(p.ProtocolError, match="flags 0x4"):
        p.unpack_hello(raw[:12] + struct.pack("<I", 4) + raw[16:])
    with pytest.raises(p.ProtocolError, match="noise_offset -1"):
        p.pack_hello(p.Hello(SESSION, 1, p.HF_NOISE_OFFSET, noise_offset=-1))
