"""The virtual rig: the twin served behind the rig protocol over UDP, in a process of its own
(`shaketable rig virtual`) or a thread of another program's.

Paced by the wall clock at 1 kHz (absolute deadlines, sleep then spin), or, with
``lockstep``, one step per command. Each tick of the clock: send the current sample, wait for
the command answering it until the command window closes, apply it (or hold the last one)
over the period, sense the next sample. The drive's own watchdog turns the torque off when no
valid command has come for ``watchdog_s``. Faults can be injected: dropped, delayed or
jittered datagrams, a frozen sensor, a rig that stops answering.

A session belongs to the address its HELLO came from. While it lasts, a datagram from any
other address (a HELLO included) is dropped and counted, never ends or replaces it; the session
ends with its controller's BYE, a new HELLO from that same address, or ``session_timeout_s``
without a valid datagram from it (the drive watchdog has cut the torque long before). Then the
twin is re-initialised from the seed, so one rig serves one test after another. Floods of bad
datagrams cost a counter each, with rate-limited log lines and REJECTs (rig/ratelog.py).
"""

from __future__ import annotations

import dataclasses
import heapq
import math
import signal
import socket
import sys
import threading
from dataclasses import dataclass, field

import numpy as np

from shaketable.errors import ConfigError
from shaketable.memory import allowed_bytes
from shaketable.rig import protocol as proto
from shaketable.rig.address import bind_error
from shaketable.rig.ratelog import RateLimitedLog, RateLimiter
from shaketable.rig.realtime import now_ns, sleep_until
from shaketable.sensors.accelerometer import AP
from shaketable.sim.config import TwinConfig
from shaketable.sim.datagram import (
    CMD,
    N_COMMAND,
    SMP,
    ST_ARMED,
    ST_DRIVE_FAULT,
    ST_LIMIT_NEG,
    ST_LIMIT_POS,
    ST_WATCHDOG,
)
from shaketable.sim.twin_session import TwinOptions, TwinSession, twin_bytes

SENSORS = ("enc", "shaft", "acc", "cam")
PERIOD_NS = 1_000_000
SESSION_TIMEOUT_S = 10.0  # a session whose controller has been silent this long is dropped
MAX_STEPS = 1_800_000  # the longest run a HELLO may plan by default: 30 min at 1 kHz
COMMAND_WINDOW_NS = 700_000  # a command must arrive within this of its sample's send
MAX_DELAY_MS = 10_000.0  # an injected delay beyond this is no link, only a silent rig


@dataclass(frozen=True)
class Faults:
    drop_pct: float = 0.0  # each datagram, either way, is lost with this probability (%)
    delay_ms: float = 0.0  # every sample is sent this late
    jitter_ms: float = 0.0  # plus a uniform [0, jitter] extra delay
    freeze: tuple[tuple[str, float], ...] = ()  # (sensor, run time s): held from then on
    stop_answering_after_s: float | None = None  # run time s after which the rig goes silent
    stop_answering_session: int | None = None  # ... in this session only (1: the first)
    watchdog_at_s: float | None = None  # run time s at which the watchdog fires regardless

    def __post_init__(self) -> None:
        if not 0 <= self.drop_pct < 100:  # (a NaN fails this too)
            raise ConfigError(f"--drop-pct {self.drop_pct:g}: expected a percentage in "
                              "[0, 100); give e.g. --drop-pct 5")
        for name in ("delay_ms", "jitter_ms"):
            v, option = getattr(self, name), "--" + name.replace("_", "-")
            if not 0 <= v <= MAX_DELAY_MS:
                raise ConfigError(f"{option} {v:g}: expected milliseconds in "
                                  f"[0, {MAX_DELAY_MS:g}]; give e.g. {option} 2")
        t = self.stop_answering_after_s
        if t is not None and not (math.isfinite(t) and t >= 0):
            raise ConfigError(f"--stop-answering-after {t:g}: expected seconds >= 0 of run "
                              "time; give e.g. --stop-answering-after 1.5")
        w = self.watchdog_at_s
        if w is not None and not (math.isfinite(w) and w >= 0):
            raise ConfigError(f"--trip-watchdog-at {w:g}: expected seconds >= 0 of run time; "
                              "give e.g. --trip-watchdog-at 1.5")
        n = self.stop_answering_session
        if n is not None and (t is None or n < 1):
            raise ConfigError(f"--stop-answering-session {n}: expected a session number >= 1 "
                              "with --stop-answering-after; give e.g. --stop-answering-after "
                              "1.5 --stop-answering-session 3")


def parse_freeze(text: str) -> tuple[str, float]:
    """``NAME@SECONDS`` -> (name, seconds)."""
    name, sep, when = text.partition("@")
    if not sep or name not in SENSORS:
        raise ConfigError(f"--freeze-sensor {text!r}: expected NAME@SECONDS with NAME one of "
                          f"{', '.join(SENSORS)}; e.g. --freeze-sensor enc@1.5")
    try:
        t = float(when)
    except ValueError:
        raise ConfigError(f"--freeze-sensor {text!r}: {when!r} is not a number of seconds; "
                          "e.g. --freeze-sensor enc@1.5") from None
    if not (math.isfinite(t) and t >= 0):
        raise ConfigError(f"--freeze-sensor {text!r}: expected seconds >= 0 of run time")
    return name, t


@dataclass
class RigStats:
    ticks: int = 0
    sent: int = 0
    dropped_out: int = 0
    dropped_in: int = 0
    commands: int = 0
    late_commands: int = 0
    held_periods: int = 0
    watchdog_trips: int = 0
    foreign: int = 0  # datagrams from another address than the session's, dropped
    malformed: int = 0  # datagrams whose header is not this protocol's, dropped
    max_lateness_ns: int = 0
    lateness: list[int] = field(default_factory=list)


class VirtualRig:
    def __init__(self, cfg: TwinConfig, opts: TwinOptions, *, host: str = "127.0.0.1",
                 port: int = 0, lockstep: bool = False, no_voltages: bool = False,
                 watchdog_s: float = 0.010,
                 faults: Faults = Faults(), log=None, max_steps: int = MAX_STEPS,
                 session_timeout_s: float = SESSION_TIMEOUT_S) -> None:
        if not 0.001 <= watchdog_s <= 10:
            raise ConfigError(f"--watchdog-ms {watchdog_s * 1e3:g}: expected 1 to 10000 ms")
        if not 1 <= max_steps < proto.NONE_U32:
            raise ConfigError(f"--max-steps {max_steps}: expected a number of 1 ms steps in "
                              f"[1, {proto.NONE_U32 - 1}], e.g. --max-steps {MAX_STEPS}")
        if not (math.isfinite(session_timeout_s) and watchdog_s < session_timeout_s <= 3600):
            raise ConfigError(f"--session-timeout-s {session_timeout_s:g}: expected seconds "
                              f"longer than the watchdog ({watchdog_s:g} s), at most 3600")
        self.cfg, self.opts, self.lockstep, self.faults = cfg, opts, lockstep, faults
        self.no_voltages = no_voltages
        self.watchdog_ns = int(watchdog_s * 1e9)
        self.max_steps = max_steps
        self.session_timeout_ns = int(session_timeout_s * 1e9)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise bind_error(host, port, exc) from None
        self.address = self.sock.getsockname()
        self.log = sys.stderr if log is None else log  # the stderr of now, not of the import
        self.notes = RateLimitedLog(self.log)
        self.reject_limit = RateLimiter()
        self.rng = np.random.default_rng([opts.seed, 0xD20])
        self.running = True
        self.sessions = 0  # sessions opened so far (the fault options may pick one)
        self._reset_session()

    # -- session state ---------------------------------------------------------------------

    def _reset_session(self) -> None:
        self.session = 0
        self.peer: tuple[str, int] | None = None
        self.twin: TwinSession | None = None
        self.seq = 0
        self.armed = False
        self.cmd = np.zeros(N_COMMAND)
        self.cmd_seq = proto.NONE_U32
        self.cmd_rx_ns = 0
        self.last_valid_ns = 0
        self.answered = True  # the current sample's command has been applied
        self.latched = 0  # ST_WATCHDOG, ST_DRIVE_FAULT, limit bits: until DISARM
        self.frozen: dict[str, tuple[float, float]] = {}
        self.silent = False
        self.fresh = False
        self.truth = False
        self.outq: list[tuple[int, int, bytes]] = []
        self.stats = RigStats()
        self._n_out = 0

    def describe(self) -> str:
        mode = "lockstep" if self.lockstep else "1 kHz"
        return f"virtual {self.opts.twin} s{self.opts.seed} {mode}"[:32]

    def welcome(self) -> bytes:
        cfg = self.cfg
        flags = ((proto.WF_LOCKSTEP if self.lockstep else 0) | (proto.WF_TRUTH if self.truth else 0)
                 | (proto.WF_NO_VOLTAGES if self.no_voltages else 0))
        scales = (cfg.linear_encoder.resolution_m, cfg.shaft_encoder.resolution_rad,
                  float(cfg.accelerometer.pack()[AP.LSB]), 1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
        return proto.pack_welcome(proto.Welcome(self.session, PERIOD_NS, self.watchdog_ns, flags,
                                        cfg.limits.stroke_m, self.describe(), scales))

    # -- I/O -------------------------------------------------------------------------------

    def _send(self, data: bytes, delayed: bool = False) -> None:
        if self.peer is None:
            return
        if delayed and (self.faults.delay_ms > 0 or self.faults.jitter_ms > 0):
            d = self.faults.delay_ms + self.faults.jitter_ms * self.rng.random()
            self._n_out += 1
            heapq.heappush(self.outq, (now_ns() + int(d * 1e6), self._n_out, data))
            return
        self.sock.sendto(data, self.peer)

    def _flush_delayed(self) -> None:
        t = now_ns()
        while self.outq and self.outq[0][0] <= t:
            _, _, data = heapq.heappop(self.outq)
            if self.peer is not None:
                self.sock.sendto(data, self.peer)

    def _drop(self) -> bool:
        return self.faults.drop_pct > 0 and self.rng.random() * 100 < self.faults.drop_pct

    def _sample_datagram(self) -> bytes:
        assert self.twin is not None
        s = self.twin.sample
        run_t = self.twin.k * 1e-3 if self.armed else -1.0
        channel = {"enc": SMP.ENC, "shaft": SMP.SHAFT, "acc": SMP.ACC, "cam": SMP.CAM_X}
        for name, t0 in self.faults.freeze:
            if not (self.armed and run_t >= t0):
                continue
            i = channel[name]
            # A frozen sensor repeats the value it had when it froze (a camera stops).
            held = self.frozen.setdefault(name, (math.nan if name == "cam" else s[i], 0.0))[0]
            s[i] = held
            if name == "cam":
                s[SMP.CAM_AGE] = 0.0
        status = int(s[SMP.STATUS]) | self.latched | (ST_ARMED if self.armed else 0)
        hold = 0
        if self.cmd_seq != proto.NONE_U32:
            hold = min(max(now_ns() - self.cmd_rx_ns, 0), proto.NONE_U32)
        truth = tuple(float(v) for v in self.twin.truth) if self.truth and self.armed else None
        if self.truth and truth is None:
            truth = (math.nan,) * 7
        smp = proto.Sample(self.session, self.seq, self.twin.k if self.armed else proto.NONE_U32,
                       now_ns(), status, self.cmd_seq, hold, int(s[SMP.ENC]),
                       int(s[SMP.SHAFT]), int(s[SMP.ACC]), float(s[SMP.CAM_X]),
                       float(s[SMP.CAM_AGE]), float(s[SMP.IQ_CMD]),
                       math.nan if self.no_voltages else float(s[SMP.VD]),
                       math.nan if self.no_voltages else float(s[SMP.VQ]),
                       float(s[SMP.IQ_MEAS]), truth)
        return proto.pack_sample(smp)

    def _send_sample(self) -> None:
        assert self.twin is not None
        f = self.faults
        if self.armed and f.stop_answering_after_s is not None and \
                f.stop_answering_session in (None, self.sessions) and \
                self.twin.k * 1e-3 >= f.stop_answering_after_s:
            if not self.silent:
                self.log.write(f"virtual rig: fault injection: silent from run time "
                               f"{self.twin.k * 1e-3:.3f} s\n")
            self.silent = True
        if self.silent:
            return
        self.stats.sent += 1
        data = self._sample_datagram()
        if self._drop():
            self.stats.dropped_out += 1
            return
        self._send(data, delayed=True)

    def _next_sample(self) -> None:
        """Advance the twin by one period under the current command (or the idle table)."""
        assert self.twin is not None
        self.seq += 1
        if not self.armed:
            self.twin.idle_sample()
            return
        if self.twin.full:
            self.latched |= ST_DRIVE_FAULT
        w = self.faults.watchdog_at_s
        if w is not None and self.twin.k * 1e-3 >= w and not self.latched & ST_WATCHDOG:
            self.latched |= ST_WATCHDOG  # as if the commands had stopped arriving
            self.stats.watchdog_trips += 1
            self.log.write(f"virtual rig: fault injection: watchdog fired at run time "
                           f"{self.twin.k * 1e-3:.3f} s, torque off\n")
        off = bool(self.latched & (ST_WATCHDOG | ST_DRIVE_FAULT | ST_LIMIT_POS | ST_LIMIT_NEG))
        self.twin.step(self.twin.off if off else self.cmd)
        st = int(self.twin.sample[SMP.STATUS])
        # The limit switches cut the drive's enable input (hard-wired).
        self.latched |= st & (ST_LIMIT_POS | ST_LIMIT_NEG)
        if not self.twin.finite:
            self.latched |= ST_DRIVE_FAULT

    # -- messages --------------------------------------------------------------------------

    def _reject(self, addr: tuple[str, int], session: int, code: int, message: str) -> None:
        if self.reject_limit.allow("reject"):
            self.sock.sendto(proto.pack_reject(session, code, message), addr)

    def _hello_refusal(self, h: proto.Hello) -> tuple[int, str] | None:
        """(REJECT code, message) for a HELLO this rig will not serve, else None."""
        if h.period_ns != PERIOD_NS:
            return proto.RJ_PERIOD, f"period {h.period_ns} ns: this rig runs {PERIOD_NS} ns"
        if h.steps_planned > self.max_steps:
            return proto.RJ_BAD_HELLO, (f"steps_planned {h.steps_planned} > {self.max_steps}, "
                                        "rig's --max-steps")
        need, allowed = twin_bytes(self.cfg, h.steps_planned), allowed_bytes()
        if need > allowed:
            return proto.RJ_BAD_HELLO, (f"steps_planned {h.steps_planned}: {need >> 20} MiB, "
                                        f"more than half the {(2 * allowed) >> 20} MiB free")
        return None

    def _on_hello(self, data: bytes, addr: tuple[str, int]) -> None:
        try:
            h = proto.unpack_hello(data)
        except proto.ProtocolError as exc:
            self._reject(addr, 0, proto.RJ_BAD_HELLO, str(exc))
            return
        refusal = self._hello_refusal(h)
        if refusal is not None:
            self.notes.write("hello", f"virtual rig: HELLO from {addr[0]}:{addr[1]} refused: "
                                      f"{refusal[1]}")
            self._reject(addr, h.session, *refusal)
            return
        if h.session == self.session and addr == self.peer and not self.armed:
            self.sock.sendto(self.welcome(), addr)  # our WELCOME was lost or slow: repeat it
            return
        if self.session:
            self._end_session("its controller sent a new HELLO")
        self._reset_session()
        self.session, self.peer = h.session, addr
        self.truth = bool(h.flags & proto.HF_WANT_TRUTH)
        opts = self.opts
        if h.flags & proto.HF_NOISE_OFFSET:
            opts = dataclasses.replace(opts, seed=opts.seed + h.noise_offset)
        self.sessions += 1
        self.twin = TwinSession(self.cfg, opts, h.steps_planned)
        self.twin.idle_sample()
        self.answered = False
        self.sock.sendto(self.welcome(), addr)
        self.last_valid_ns = now_ns()
        self.log.write(f"virtual rig: session {h.session:08x} from {addr[0]}:{addr[1]}, "
                       f"{h.steps_planned} steps planned\n")
        if self.lockstep:
            self._send_sample()

    def _on_command(self, data: bytes) -> None:
        c = proto.unpack_command(data)
        if c.session != self.session or self.twin is None:
            return
        if self._drop():
            self.stats.dropped_in += 1
            return
        if self.silent:
            return
        self.stats.commands += 1
        if c.sample_seq != self.seq or self.answered:
            # A command for an older sample (late) or a repeat: stale, dropped. In lock step a
            # repeat means our sample was lost: send it again.
            if c.sample_seq != self.seq:
                self.stats.late_commands += 1
            if self.lockstep and c.sample_seq == self.seq - 1:
                self._send_sample()
            return
        self.cmd[CMD.TORQUE] = c.torque_n_m
        self.cmd[CMD.ENABLE] = 1.0 if c.enable and self.armed else 0.0
        self.cmd[CMD.ESTOP] = 1.0 if c.estop else 0.0
        self.cmd_seq = c.seq
        self.cmd_rx_ns = now_ns()
        self.last_valid_ns = self.cmd_rx_ns
        self.answered = True
        if self.lockstep:
            self._next_sample()
            self.answered = False
            self._send_sample()

    def _on_arm(self, data: bytes, arm: bool) -> None:
        session, _ = proto.unpack_arm(data)
        if session != self.session or self.twin is None:
            return
        if arm and not self.armed:
            self.armed = True
            self.latched = 0
            self.cmd[:] = 0.0
            self.seq += 1
            self.twin.start_run()
            self.answered = False
            self.last_valid_ns = now_ns()
            self.log.write(f"virtual rig: armed, session {self.session:08x}\n")
            self.log.flush()
            if self.lockstep:
                self._send_sample()
            else:
                self.fresh = True  # sample 0 goes out at the next tick, unstepped
        elif arm and self.lockstep and not self.answered:
            self._send_sample()  # our answer to the ARM was lost
        elif not arm and self.armed:
            self.armed = False
            self.cmd[:] = 0.0
            self.log.write(f"virtual rig: disarmed at run step {self.twin.k}\n")

    def _end_session(self, why: str) -> None:
        s = self.stats
        self.log.write(
            f"virtual rig: session {self.session:08x} ended ({why}): {s.sent} samples sent, "
            f"{s.dropped_out} dropped out, {s.dropped_in} commands dropped in, "
            f"{s.late_commands} late/stale commands, {s.held_periods} periods held, "
            f"{s.watchdog_trips} watchdog trips, {s.foreign} datagrams from other "
            f"addresses and {s.malformed} malformed ones dropped"
            + (f", tick lateness p99 {np.percentile(s.lateness, 99) / 1e3:.0f} us max "
               f"{s.max_lateness_ns / 1e3:.0f} us" if s.lateness else "") + "\n")
        self.log.flush()

    def _handle(self, data: bytes, addr: tuple[str, int]) -> None:
        if self.session and addr != self.peer:
            # The session is its controller's: nobody else may end, replace or steer it.
            self.stats.foreign += 1
            assert self.peer is not None
            peer = self.peer
            self.notes.write("foreign", lambda: f"virtual rig: datagram from {addr[0]}:"
                                                f"{addr[1]} dropped: session {self.session:08x} "
                                                f"belongs to {peer[0]}:{peer[1]}")
            if data[:2] == b"ST" and len(data) >= 4 and data[3] == proto.T_HELLO:
                self._reject(addr, 0, proto.RJ_BUSY, "busy: another controller's session "
                                                     "is open")
            return
        try:
            mtype, session = proto.message_type(data)
        except proto.ProtocolError as exc:
            self.stats.malformed += 1
            why = exc
            self.notes.write("malformed", lambda: f"virtual rig: bad datagram from "
                                                  f"{addr[0]}:{addr[1]} dropped: {why}")
            if data[:2] == b"ST" and len(data) >= 8:
                self._reject(addr, 0, proto.RJ_VERSION, str(exc))
            return
        try:
            if mtype == proto.T_HELLO:
                self._on_hello(data, addr)
            elif session != self.session:
                return  # another session's leftover
            elif mtype == proto.T_COMMAND:
                self._on_command(data)
            elif mtype in (proto.T_ARM, proto.T_DISARM):
                self._on_arm(data, mtype == proto.T_ARM)
            elif mtype == proto.T_HEARTBEAT:
                _, seq, _, _ = proto.unpack_heartbeat(data)
                self.last_valid_ns = max(self.last_valid_ns, now_ns()) if not self.armed \
                    else self.last_valid_ns
                if not self.silent:
                    self.sock.sendto(proto.pack_heartbeat(self.session, 0, seq, now_ns()), addr)
            elif mtype == proto.T_BYE:
                self._end_session("BYE")
                self._reset_session()
        except proto.ProtocolError as exc:
            self.stats.malformed += 1
            self.notes.write("malformed", f"virtual rig: bad {proto.TYPE_NAMES[mtype]} "
                                          f"dropped: {exc}")

    def _drain(self, until_ns: int | None, stop_on_answer: bool = False) -> None:
        """Handle datagrams until ``until_ns`` (None: what is waiting now)."""
        while True:
            self._flush_delayed()
            try:
                data, addr = self.sock.recvfrom(2048)
            except BlockingIOError:
                if until_ns is None or now_ns() >= until_ns:
                    return
                if stop_on_answer and self.answered:
                    return
                continue
            self._handle(data, addr)
            if stop_on_answer and self.answered:
                return

    # -- main loops ------------------------------------------------------------------------

    def serve(self) -> None:
        """Serve sessions until ``stop`` (or, in the main thread, SIGTERM or Ctrl-C)."""
        if threading.current_thread() is threading.main_thread():
            # Only the main thread may install a handler (signal.signal raises elsewhere); a
            # rig served by another thread is stopped by its owner's ``stop``.
            signal.signal(signal.SIGTERM, lambda *_: self.stop())
        try:
            if self.lockstep:
                self._serve_lockstep()
            else:
                self._serve_clock()
        except KeyboardInterrupt:
            pass
        finally:
            if self.session:
                self._end_session("rig stopped")
            self.sock.close()

    def stop(self) -> None:
        self.running = False

    def _expire_silent_session(self) -> bool:
        """End a session whose controller has sent nothing valid for the session timeout."""
        if self.session and now_ns() - self.last_valid_ns > self.session_timeout_ns:
            self._end_session(f"no valid datagram from its controller for "
                              f"{self.session_timeout_ns / 1e9:g} s")
            self._reset_session()
            return True
        return False

    def _serve_lockstep(self) -> None:
        self.sock.settimeout(0.2)
        while self.running:
            self._expire_silent_session()
            try:
                data, addr = self.sock.recvfrom(2048)
            except TimeoutError:
                continue
            self._handle(data, addr)
            self._flush_delayed()
            while self.outq:  # delayed replies in lock step: wait them out
                sleep_until(self.outq[0][0])
                self._flush_delayed()

    def _serve_clock(self) -> None:
        self.sock.setblocking(False)
        deadline = now_ns()
        while self.running:
            if not self.session:
                self.sock.settimeout(0.2)
                try:
                    data, addr = self.sock.recvfrom(2048)
                except TimeoutError:
                    continue
                finally:
                    self.sock.setblocking(False)
                self._handle(data, addr)
                deadline = now_ns() + PERIOD_NS
                continue
            t = sleep_until(deadline)
            late = t - deadline
            self.stats.ticks += 1
            self.stats.max_lateness_ns = max(self.stats.max_lateness_ns, late)
            if len(self.stats.lateness) < 1_000_000:
                self.stats.lateness.append(late)
            if late > 50 * PERIOD_NS:
                deadline = t  # a stall longer than 50 periods: restart the clock
            # 1. The sample at this tick.
            self._drain(None)
            if not self.session or self.twin is None:
                continue
            self._send_sample()
            self.answered = False
            # 2. Its command, until the window closes.
            self._drain(deadline + COMMAND_WINDOW_NS, stop_on_answer=True)
            if not self.session or self.twin is None:
                continue
            if self.armed and not self.answered and not self.fresh:
                self.stats.held_periods += 1
            now = now_ns()
            if self.armed and now - self.last_valid_ns > self.watchdog_ns and \
                    not self.latched & ST_WATCHDOG:
                self.latched |= ST_WATCHDOG
                self.stats.watchdog_trips += 1
                self.log.write(f"virtual rig: drive watchdog: no valid command for "
                               f"{(now - self.last_valid_ns) / 1e6:.1f} ms, torque off\n")
            if self._expire_silent_session():
                continue
            # 3. The period under that command (or the held one), then the next sample.
            if self.fresh:
                self.fresh = False
            else:
                self._next_sample()
            deadline += PERIOD_NS


def serve_forever(rig: VirtualRig) -> None:
    rig.serve()
