"""The rig protocol binds a session to its peer: datagrams crafted against `rig virtual` from
the session's controller and from strangers, and a flood during a run, in lock step (every
exchange exact, whatever the host's load)."""

from __future__ import annotations

import re
import socket
import threading
import time
from contextlib import contextmanager

import pytest
from rigproc import rig_run, rig_thread

from shaketable.rig import protocol as p
from shaketable.sim.datagram import ST_ARMED

pytestmark = pytest.mark.slow  # a virtual rig per test


@contextmanager
def lockstep_rig(tmp_path, *args: str):
    """(the rig, the path of its log) of `rig virtual --lockstep --twin ideal ARGS`, served by
    a thread of this process (rigproc.py); stopped afterwards, and what it died of raised."""
    err = tmp_path / "rig.stderr"
    with rig_thread("--lockstep", "--twin", "ideal", *args, log=err) as rig:
        yield rig, err


def _wait_for_line(rig, err, text: str) -> None:
    """Until the rig's log says ``text`` (it has handled every datagram sent before)."""
    deadline = time.monotonic() + 60.0  # a guard against a hung rig, not a measurement
    while text not in err.read_text():
        rig.check()
        assert time.monotonic() < deadline, f"the rig never logged {text!r}"
        time.sleep(0.05)


def _sock(port: int) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.settimeout(30.0)  # a guard against a hung rig; where silence is expected, shorter
    s.connect(("127.0.0.1", port))
    return s


def _recv_type(s: socket.socket, want: int) -> bytes:
    while True:
        data = s.recv(2048)
        if p.message_type(data)[0] == want:
            return data


class Controller:
    """A session driven by hand: HELLO, idle sample, ARM, one command per sample."""

    def __init__(self, port: int, session: int = 0x1234, steps: int = 3000) -> None:
        self.s = _sock(port)
        self.session = session
        self.s.send(p.pack_hello(p.Hello(session, steps)))
        w = p.unpack_welcome(_recv_type(self.s, p.T_WELCOME))
        assert w.session == session and w.lockstep
        self.sample = p.unpack_sample(_recv_type(self.s, p.T_SAMPLE))
        self.seq = 0

    def arm(self) -> p.Sample:
        self.seq += 1
        self.s.send(p.pack_arm(self.session, self.seq))
        self.sample = p.unpack_sample(_recv_type(self.s, p.T_SAMPLE))
        assert self.sample.run_step == 0 and self.sample.status & ST_ARMED
        return self.sample

    def step(self, torque: float = 0.0, resend_after_s: float | None = None) -> p.Sample:
        """One command and its sample. With ``resend_after_s``, the command is sent again
        after that long without the next sample, as a lock-step controller does: a command
        queued behind a flood can be dropped by the kernel before the rig reads it."""
        self.seq += 1
        cmd = p.pack_command(p.Command(self.session, self.seq, self.sample.seq, p.CF_ENABLE,
                                       torque))
        self.s.send(cmd)
        if resend_after_s is None:
            self.sample = p.unpack_sample(_recv_type(self.s, p.T_SAMPLE))
            return self.sample
        before = self.sample.run_step
        self.s.settimeout(resend_after_s)
        try:
            for _ in range(100):
                try:
                    sample = p.unpack_sample(_recv_type(self.s, p.T_SAMPLE))
                except TimeoutError:
                    self.s.send(cmd)
                    continue
                if sample.run_step > before:  # not a repeat of the previous step's sample
                    self.sample = sample
                    return sample
            raise TimeoutError(f"no sample after step {before} in 100 tries")
        finally:
            self.s.settimeout(30.0)


def test_a_huge_steps_planned_is_rejected_and_the_rig_lives_on(tmp_path):
    with lockstep_rig(tmp_path) as (rig, err):
        s = _sock(rig.port)
        s.send(p.pack_hello(p.Hello(7, 0xFFFFFFFF)))
        code, msg = p.unpack_reject(_recv_type(s, p.T_REJECT))
        assert code == p.RJ_BAD_HELLO and "steps_planned 4294967295" in msg
        # The same controller, with a sane plan, is served.
        c = Controller(rig.port, steps=2000)
        assert c.arm().session == c.session
    assert "refused" in err.read_text()


def test_the_configured_maximum_of_steps_is_enforced(tmp_path):
    with lockstep_rig(tmp_path, "--max-steps", "5000") as (rig, _):
        s = _sock(rig.port)
        s.send(p.pack_hello(p.Hello(9, 5001)))
        code, msg = p.unpack_reject(_recv_type(s, p.T_REJECT))
        assert code == p.RJ_BAD_HELLO and "5000" in msg and "max-steps" in msg
        Controller(rig.port, steps=5000)


def test_a_stranger_can_neither_end_nor_steer_an_armed_session(tmp_path):
    with lockstep_rig(tmp_path) as (rig, err):
        owner = Controller(rig.port)
        owner.arm()
        for _ in range(20):
            owner.step(0.1)
        k = owner.sample.run_step
        stranger = _sock(rig.port)
        stranger.settimeout(0.3)
        # A HELLO of its own, then the owner's session number (as a sniffer would know it).
        stranger.send(p.pack_hello(p.Hello(0x666, 3000)))
        stranger.send(p.pack_arm(owner.session, 99))
        for i in range(50):
            stranger.send(p.pack_command(p.Command(owner.session, 100 + i, owner.sample.seq,
                                                   p.CF_ENABLE, 30.0)))
        stranger.send(p.pack_disarm(owner.session, 200))
        stranger.send(p.pack_bye(owner.session))
        answers = []
        with pytest.raises(TimeoutError):
            while True:
                answers.append(p.message_type(stranger.recv(2048))[0])
        assert p.T_WELCOME not in answers and p.T_SAMPLE not in answers
        assert set(answers) <= {p.T_REJECT}
        # The owner's run goes on, step by step, under the owner's commands only.
        for i in range(1, 21):
            smp = owner.step(0.1)
            assert smp.session == owner.session and smp.run_step == k + i
            assert smp.status & ST_ARMED and smp.ack_seq == owner.seq
        owner.s.send(p.pack_bye(owner.session))
        _wait_for_line(rig, err, "ended (BYE)")
    log = err.read_text()
    assert "belongs to" in log and "new HELLO" not in log
    assert re.search(r"(\d+) datagrams from other addresses", log).group(1) == "54"


def test_a_busy_rig_tells_a_second_controller_so(tmp_path):
    with lockstep_rig(tmp_path) as (rig, _):
        Controller(rig.port)
        s = _sock(rig.port)
        s.send(p.pack_hello(p.Hello(0x777, 3000)))
        code, msg = p.unpack_reject(_recv_type(s, p.T_REJECT))
        assert code == p.RJ_BUSY and "busy" in msg


def test_a_silent_owners_session_expires_and_frees_the_rig(tmp_path):
    with lockstep_rig(tmp_path, "--session-timeout-s", "0.5") as (rig, err):
        owner = Controller(rig.port)
        owner.arm()
        owner.step(0.0)
        newcomer = _sock(rig.port)
        newcomer.settimeout(0.25)
        got = None
        deadline = time.monotonic() + 60.0  # a guard, not a measurement
        while got is None and time.monotonic() < deadline:
            newcomer.send(p.pack_hello(p.Hello(0x888, 3000)))
            try:
                data = newcomer.recv(2048)
            except TimeoutError:
                continue
            if p.message_type(data)[0] == p.T_WELCOME:
                got = p.unpack_welcome(data)
        assert got is not None and got.session == 0x888
    assert "no valid datagram from its controller for 0.5 s" in err.read_text()


def test_a_flood_of_wrong_version_datagrams_costs_no_line_each(tmp_path):
    bad = bytearray(p.pack_hello(p.Hello(5, 100)))
    bad[2] = 2  # version 2
    with lockstep_rig(tmp_path) as (rig, err):
        flooder = _sock(rig.port)
        flooder.settimeout(0.3)
        for _ in range(3000):
            flooder.send(bytes(bad))
        owner = Controller(rig.port)
        owner.arm()
        for _ in range(3000):  # the owner's own socket speaks a wrong version too
            owner.s.send(bytes(bad))
        for i in range(1, 11):
            assert owner.step(0.0, resend_after_s=0.5).run_step == i
        rejects = 0
        with pytest.raises(TimeoutError):
            while True:
                flooder.recv(2048)
                rejects += 1
        owner.s.send(p.pack_bye(owner.session))
        _wait_for_line(rig, err, "ended (BYE)")
    log = err.read_text()
    # Rate-limited: a burst of 5 a second per kind, not a line or a REJECT per datagram.
    assert len(re.findall("bad datagram", log)) <= 20, log[:3000]
    assert 1 <= rejects <= 20
    # Each was counted (the kernel may have dropped some of the flood before the rig saw it).
    assert int(re.search(r"(\d+) malformed ones dropped", log).group(1)) > 20


def test_a_flood_during_a_run_costs_a_counter_not_the_session(tmp_path):
    """The probe's flood while `rig run` plays a record: thousands of wrong-version datagrams
    and strangers' HELLOs a second. The session stays the controller's to the end and the run
    completes (in lock step, so that what is judged is the rig's handling of the flood, not
    whether a busy host kept a 1 kHz clock), and the rig's log grows by a few lines a second
    of flood, not one per datagram (its rate limit, judged on the flood's measured length)."""
    bad = bytearray(p.pack_hello(p.Hello(5, 100)))
    bad[2] = 2
    hello = p.pack_hello(p.Hello(0x666, 3000))
    stop = threading.Event()
    flood_s = [0.0]

    def flood(port: int, err) -> None:
        # From the moment the controller's session is open (a stranger's HELLO before it
        # would open a session of its own: first come, first served).
        while "session " not in err.read_text() and not stop.is_set():
            time.sleep(0.01)
        s = _sock(port)
        t0 = time.monotonic()
        while not stop.is_set():
            for _ in range(20):
                s.send(bytes(bad))
                s.send(hello)
            time.sleep(0.005)  # about 8000 datagrams a second
        flood_s[0] = time.monotonic() - t0
        s.close()

    with lockstep_rig(tmp_path) as (rig, err):
        t = threading.Thread(target=flood, args=(rig.port, err), daemon=True)
        t.start()
        try:
            proc, got = rig_run(rig.port, tmp_path / "r", "--duration", "2", "--controller", "pid",
                                "--estimator", "none")
        finally:
            stop.set()
            t.join(30)
        _wait_for_line(rig, err, "ended (")
    assert proc.returncode == 0, proc.stderr
    assert got["safety_stop"] is None and not got["partial"]
    log = err.read_text()
    # Until its controller's BYE the session was the only one (after it the rig is free, and
    # the stranger's next HELLO may open one: first come, first served).
    owned, _, rest = log.partition("ended (")
    assert rest.startswith("BYE)"), log[-3000:]
    assert len(re.findall(r"virtual rig: session [0-9a-f]{8} from", owned)) == 1, owned[:3000]
    dropped = re.search(r"(\d+) datagrams from other addresses and (\d+) malformed", log)
    assert dropped and int(dropped.group(1)) + int(dropped.group(2)) > 1000, log[-2000:]
    # One kind of line (a stranger's datagram): a burst of 5, then one a second while the
    # flood lasted (the rig saw it no longer than the flooder sent it, plus the queue's drain).
    lines = len(re.findall("dropped", owned))
    assert 1 <= lines <= 5 + flood_s[0] + 2, (lines, flood_s[0], owned[:3000])
