"""A rig that sends one corrupt sample mid-run (in lock step, against `rig run`): a named
safety stop with exit 3, the torque off at once, and no command beyond the limit, ever."""

from __future__ import annotations

import math
import struct
import threading
from contextlib import contextmanager

import pytest
from rigproc import rig_run

from shaketable.rig import protocol as proto
from shaketable.rig.virtual import VirtualRig
from shaketable.sim.config import load_config
from shaketable.sim.twin_session import TwinOptions, TwinSession

LIMIT_N_M = 30.0  # safety.max_command_n_m of the default configuration


class TamperingRig(VirtualRig):
    """The virtual rig, but run step ``at`` goes out with ``fmt`` at ``offset`` set to
    ``value``; it records every command's torque and flags."""

    def __init__(self, at: int, offset: int, fmt: str, value, **kw) -> None:
        super().__init__(load_config(), TwinOptions(twin="ideal"), lockstep=True, **kw)
        self.at, self.offset, self.fmt, self.value = at, offset, fmt, value
        self.commands: list[tuple[int, float, int]] = []  # (run step, torque, flags)

    def _sample_datagram(self) -> bytes:
        data = bytearray(super()._sample_datagram())
        if self.armed and self.twin.k == self.at:
            struct.pack_into(self.fmt, data, self.offset, self.value)
        return bytes(data)

    def _on_command(self, data: bytes) -> None:
        c = proto.unpack_command(data)
        if c.session == self.session and self.armed:
            self.commands.append((self.twin.k, c.torque_n_m, c.flags))
        super()._on_command(data)


@contextmanager
def serving(rig: VirtualRig):
    # Compile the twin's kernels first, as `rig virtual` does (an ARM must not wait for them).
    warm = TwinSession(rig.cfg, rig.opts, 10)
    warm.idle_sample()
    warm.start_run()
    warm.step(warm.off)
    t = threading.Thread(target=rig._serve_lockstep, daemon=True)
    t.start()
    try:
        yield rig.address[1]
    finally:
        rig.stop()
        t.join(10)
        rig.sock.close()


@pytest.mark.parametrize("offset, fmt, value, field", [
    (36, "<i", 2**31 - 1, "enc (position, m)"),  # the probe's position trip on 2^31 - 1
    (12, "<I", 0xFFFFFFF0, "run_step"),  # a run step jumping to the end of the counter
    (72, "<d", math.nan, "vd"),
])
@pytest.mark.slow
def test_a_corrupt_sample_is_a_bad_sample_stop_with_the_torque_cut(tmp_path, offset, fmt,
                                                                   value, field):
    rig = TamperingRig(at=500, offset=offset, fmt=fmt, value=value)
    with serving(rig) as port:
        p, got = rig_run(port, tmp_path / "r", "--duration", "2", "--controller", "pid",
                         "--estimator", "none")
    assert p.returncode == 3, p.stderr
    assert got["detector"] == "bad_sample" and got["partial"], got["safety_stop"]
    assert got["safety_stop"].startswith(f"bad_sample: {field}"), got["safety_stop"]
    assert "torque off at once" in got["safety_stop"]
    assert f"safety stop: bad_sample: {field}" in p.stderr
    # Every command the rig got was within the limit; none enabled the drive after step 500.
    assert rig.commands and max(abs(t) for _, t, _ in rig.commands) <= LIMIT_N_M
    after = [(t, f) for k, t, f in rig.commands if k >= 500]
    assert after and all(f & proto.CF_ENABLE == 0 and t == 0.0 for t, f in after)
    assert max(k for k, _, _ in rig.commands) <= 501  # the run ended at the bad sample
