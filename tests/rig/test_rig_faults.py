"""Faults on the virtual rig: a rig that goes silent, lost datagrams, a frozen encoder, a
reference beyond the rig's limit switches. Exact ones in lock step (loop time = cycles)."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from rigproc import batch_run, lockstep_guard, rig_run, rig_session_stats, virtual_rig

from loaded_host import LOADED_HOST_SAFETY

RUN = ["--duration", "2", "--controller", "pid", "--estimator", "none"]
FIGURES = ("rmse_displacement_mm", "rmse_velocity_mm_s", "est_rmse_displacement_mm",
           "command_rms", "max_abs_current_a")


def _partial_folder(out):
    assert (out / "metrics.json").is_file() and (out / "signals.h5").is_file()
    with h5py.File(out / "signals.h5") as h5:
        assert bool(h5.attrs["partial"]) is True
        return {k: h5[k][:] for k in ("x_m", "phase", "rig_status", "torque_cmd_n_m")}


@pytest.mark.slow
def test_silent_rig_trips_the_watchdog_after_its_timeout(tmp_path):
    with virtual_rig("--lockstep", "--twin", "ideal", "--stop-answering-after", "1.0") as port:
        p, got = rig_run(port, tmp_path / "r", *RUN)  # rig_timeout_s: LOCKSTEP_SAFETY's 0.1
    assert p.returncode == 3, p.stderr
    assert got["detector"] == "rig_timeout" and got["partial"]
    assert "rig_timeout" in got["safety_stop"]
    # The rig fell silent at run step 1000; the trip came after 100 ms of loop time, no later.
    t_trip = float(got["safety_stop"].split("t = ")[1].split(" s")[0])
    assert 1.0 + 0.1 - 1e-9 <= t_trip <= 1.0 + 0.1 + 0.001, got["safety_stop"]
    sig = _partial_folder(tmp_path / "r")
    assert sig["x_m"].size < 1200


@pytest.mark.slow
def test_frozen_encoder_trips_the_stale_sensor_detector(tmp_path):
    with virtual_rig("--lockstep", "--twin", "ideal", "--freeze-sensor", "enc@0.8") as port:
        p, got = rig_run(port, tmp_path / "r", "--duration", "3", "--controller", "pid",
                         "--estimator", "none")
    assert p.returncode == 3, p.stderr
    assert got["detector"] == "stale_encoder", got["safety_stop"]
    t_trip = float(got["safety_stop"].split("t = ")[1].split(" s")[0])
    assert t_trip > 0.8
    sig = _partial_folder(tmp_path / "r")
    # A controlled ramp-down followed, then the drive was disabled.
    assert (sig["phase"] == 3).sum() > 100
    assert sig["torque_cmd_n_m"][-1] == 0.0


@pytest.mark.slow
def test_reference_beyond_the_rigs_limit_trips_position_before_the_switch(tmp_path):
    # The rig's limit switches sit at +-20 mm; the record is scaled for the controller's 90 mm.
    cfg = tmp_path / "small.toml"
    cfg.write_text("[limits]\nstroke_m = 0.020\n")
    with virtual_rig("--lockstep", "--twin", "ideal", "--config", str(cfg)) as port:
        p, got = rig_run(port, tmp_path / "r", "--duration", "6", "--controller", "pid",
                         "--estimator", "none")
    assert p.returncode == 3, p.stderr
    assert got["detector"] == "position", got["safety_stop"]
    sig = _partial_folder(tmp_path / "r")
    assert np.nanmax(np.abs(sig["x_m"])) < 0.020  # the switch was never reached
    assert not np.any(sig["rig_status"] & 3)


@pytest.mark.slow
def test_lost_datagrams_are_survived_and_counted(tmp_path):
    """In lock step (no clock, so a busy host changes nothing here): the rig loses 2 % of the
    datagrams either way, by its own count; the loop counts each lost exchange (an empty cycle,
    then the command again and the rig's sample again) and the run is the batch run to the
    bit. (On the wall clock, below, the same losses are gaps in the run steps.)"""
    opts = ["--duration", "2", "--controller", "fsmc", "--estimator", "ekf", "--seed", "2"]
    want = batch_run(tmp_path / "batch", *opts, "--twin", "ideal")
    log = tmp_path / "rig.log"
    with virtual_rig("--lockstep", "--twin", "ideal", "--seed", "2", "--drop-pct", "2",
                     log=log) as port:
        p, got = rig_run(port, tmp_path / "rig", *opts)
    assert p.returncode == 0, p.stderr
    assert got["safety_stop"] is None and not got["partial"]
    for name in FIGURES:
        if name in want:
            assert got[name] == pytest.approx(want[name], rel=1e-9, abs=0), name
    rig = rig_session_stats(log.read_text())
    assert rig["why"] == "BYE"
    # Real losses, by the rig's own count: binomial, 2 % of some 6000 datagrams each way,
    # so 0.9-3.1 % is beyond six standard deviations.
    assert 0.009 < rig["dropped_out"] / rig["sent"] < 0.031, rig
    assert 0.009 < rig["dropped_in"] / rig["sent"] < 0.031, rig
    link = got["link"]
    lost = link["empty_cycles"]
    # Each empty cycle of the run was a lost exchange: a command the rig never got (dropped in)
    # or one it got again (its sample was lost, or slow on a busy host: the rig counts the
    # repeat as a stale command). Exactly, whatever the load:
    assert lost <= rig["dropped_in"] + rig["late_commands"], (link, rig)
    # And each loss in the run was counted: the rig's losses outside the run (the 150
    # exchanges of the pretest, the ARM, the DISARM) are binomial too, about 6; 30 is beyond
    # nine standard deviations.
    assert lost >= rig["dropped_out"] + rig["dropped_in"] - 30, (link, rig)
    assert link["samples_missing"] == 0  # lock step resends: no gap in the run steps
    # A lost sample's repeat command is one the rig did not apply (it had the first): the
    # answer's ack names the earlier command.
    assert 0 < link["commands_not_applied"] <= rig["late_commands"], (link, rig)


@pytest.mark.realtime
@pytest.mark.slow
def test_lost_samples_on_the_wall_clock_are_counted_from_the_gaps(tmp_path):
    """At 1 kHz nothing is resent: a lost sample is a gap in the run steps, less the samples
    a late loop skipped (received, superseded, counted stale). Never judged against the clock:
    a host that stalls the rig or the loop for seconds may end the run with a safety stop (as
    it should), and a loop stalled longer than its socket's buffer lasts loses samples the rig
    never dropped (real losses too); so the counts are asserted, not their rate, which is
    benchmarks/bench_rig_wallclock.py's to measure."""
    cfg = tmp_path / "loose.toml"
    cfg.write_text(LOADED_HOST_SAFETY)
    log = tmp_path / "rig.log"
    with virtual_rig("--twin", "ideal", "--drop-pct", "5", "--watchdog-ms", "2000",
                     log=log) as port:
        # On the wall clock the controller is a process of its own, as on a test day, not a
        # test worker whose earlier in-process runs left it pinned and its memory locked.
        p, got = rig_run(port, tmp_path / "r", *RUN, "--config", str(cfg), own_process=True)
    assert got is not None, p.stderr
    assert p.returncode == 0 or (p.returncode == 3 and got["partial"]), p.stderr
    rig = rig_session_stats(log.read_text())
    # Binomial, 5 % of the session's few thousand samples: beyond six standard deviations.
    assert 0.025 < rig["dropped_out"] / rig["sent"] < 0.075, rig
    assert rig["dropped_in"] > 0
    pre = got["pretest"]
    assert pre["samples_arrived"] < pre["samples_sent"], pre  # counted by sequence numbers
    link = got["link"]
    # Lost in the run: missing from the run steps and not received late (stale).
    assert link["samples_missing"] - link["samples_stale"] > 0, link
    assert link["commands_not_applied"] > 0  # and some commands lost on the way out


@pytest.mark.realtime
@pytest.mark.slow
def test_the_rigs_own_watchdog_turns_the_torque_off():
    """A controller that arms and then falls silent: the drive's watchdog fires (ST_WATCHDOG),
    and the rig keeps reporting. Judged on the rig's own clock (each sample's time stamp), so
    a busy host that delays the rig's ticks changes which tick fires, never the verdict."""
    import socket
    import time

    from shaketable.rig import protocol as p
    from shaketable.sim.datagram import ST_ARMED, ST_DRIVE_ENABLED, ST_WATCHDOG

    watchdog_ns = 10_000_000
    with virtual_rig("--twin", "ideal", "--watchdog-ms", "10", "--no-realtime") as port:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.settimeout(30.0)  # a guard against a hung rig, not a measurement
        s.connect(("127.0.0.1", port))
        s.send(p.pack_hello(p.Hello(77, 3000)))
        assert p.message_type(s.recv(2048))[0] == p.T_WELCOME
        first = p.unpack_sample(s.recv(2048))
        arm_sent_ns = time.monotonic_ns()  # the rig's clock too (CLOCK_MONOTONIC)
        s.send(p.pack_arm(77, 1))
        seen = []
        for _ in range(3000):
            smp = p.unpack_sample(s.recv(2048))
            if smp.run_step != p.NONE_U32:
                seen.append(smp)
                if smp.status & ST_WATCHDOG:
                    break
        s.send(p.pack_bye(77))
    assert first.run_step == p.NONE_U32 and not first.status & ST_ARMED
    fired = seen[-1]
    assert fired.status & ST_WATCHDOG and fired.status & ST_ARMED
    # Never early: the flag comes only after 10 ms without a command since the ARM went out.
    assert fired.t_ns - arm_sent_ns > watchdog_ns
    # Never late: the tick before the one that set it was still within 10 ms of the ARM (the
    # rig sends sample 0 after it took the ARM), so the first check past 10 ms fired.
    if len(seen) >= 3:
        assert seen[-3].t_ns - seen[0].t_ns <= watchdog_ns
    assert all(not smp.status & ST_WATCHDOG for smp in seen[:-1])
    # One period later the drive is off.
    assert not (fired.status & ST_DRIVE_ENABLED)


@pytest.mark.slow
def test_sigterm_is_a_controlled_ramp_down(tmp_path):
    """SIGTERM during the run: ramp down, disable, folder written and marked partial. Both
    sides are processes, as on a test day: the suite's lock-step `rig virtual` process end to
    end (its first line, its log on stderr, its clean exit on SIGTERM; rigproc.py says why
    the other lock-step rigs are threads)."""
    import json
    import signal
    import subprocess
    import time

    from rigproc import CLI

    rig = subprocess.Popen([*CLI, "rig", "virtual", "--port", "0", "--lockstep", "--twin",
                            "ideal"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True)
    try:
        port = int(rig.stdout.readline().split("udp://")[1].split()[0].split(":")[1])
        out = tmp_path / "r"
        run = subprocess.Popen([*CLI, "rig", "run", "--rig", f"udp://127.0.0.1:{port}",
                                "--duration", "20", "--json", "--no-plot", "--out", str(out),
                                "--config", str(lockstep_guard(tmp_path))],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:  # poll the rig's log for the ARM
            if "armed" in rig.stderr.readline():
                break
        run.send_signal(signal.SIGTERM)
        stdout, stderr = run.communicate(timeout=120)
    finally:
        rig.terminate()
        rig.wait(120)  # a guard: a busy host may take seconds to run its exit
    assert rig.returncode == 0, rig.stderr.read()  # alive to the end, then SIGTERM: a clean exit
    assert run.returncode == 130, stderr
    got = json.loads(stdout)
    assert got["detector"] == "interrupt" and got["partial"]
    assert "ramped down" in got["safety_stop"]
    sig = _partial_folder(out)
    assert (sig["phase"] == 3).any() and sig["torque_cmd_n_m"][-1] == 0.0


@pytest.mark.slow
def test_the_rigs_watchdog_is_named_as_the_watchdog_not_a_drive_fault(tmp_path):
    with virtual_rig("--lockstep", "--twin", "ideal", "--trip-watchdog-at", "0.5") as port:
        p, got = rig_run(port, tmp_path / "r", *RUN)
    assert p.returncode == 3, p.stderr
    assert got["detector"] == "rig_watchdog", got["safety_stop"]
    stop = got["safety_stop"]
    assert stop.startswith("rig_watchdog: the rig's watchdog fired") and "10 ms" in stop, stop
    assert "drive_fault" not in stop
    t_trip = float(stop.split("t = ")[1].split(" s")[0])
    assert 0.5 <= t_trip <= 0.502, stop
    sig = _partial_folder(tmp_path / "r")
    assert np.all(sig["rig_status"][-1:] & 16) and sig["torque_cmd_n_m"][-1] == 0.0
