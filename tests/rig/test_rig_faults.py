"""Faults on the virtual rig: a rig that goes silent, lost datagrams, a frozen encoder, a
reference beyond the rig's limit switches. Exact ones in lock step (loop time = cycles)."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from rigproc import rig_run, virtual_rig

from loaded_host import LOADED_HOST_SAFETY

RUN = ["--duration", "2", "--controller", "pid", "--estimator", "none"]


def _partial_folder(out):
    assert (out / "metrics.json").is_file() and (out / "signals.h5").is_file()
    with h5py.File(out / "signals.h5") as h5:
        assert bool(h5.attrs["partial"]) is True
        return {k: h5[k][:] for k in ("x_m", "phase", "rig_status", "torque_cmd_n_m")}


@pytest.mark.slow
def test_silent_rig_trips_the_watchdog_within_10_ms(tmp_path):
    with virtual_rig("--lockstep", "--twin", "ideal", "--stop-answering-after", "1.0") as port:
        p, got = rig_run(port, tmp_path / "r", *RUN)
    assert p.returncode == 3, p.stderr
    assert got["detector"] == "rig_timeout" and got["partial"]
    assert "rig_timeout" in got["safety_stop"]
    # The rig fell silent at run step 1000; the trip came within 10 ms of loop time.
    t_trip = float(got["safety_stop"].split("t = ")[1].split(" s")[0])
    assert 1.0 <= t_trip <= 1.010, got["safety_stop"]
    sig = _partial_folder(tmp_path / "r")
    assert sig["x_m"].size < 1100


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


@pytest.mark.realtime
@pytest.mark.slow
def test_five_percent_lost_datagrams_are_survived_and_counted(tmp_path):
    """The wall-clock path: lost samples leave gaps in the run steps, which the loop counts.
    A late loop also skips samples (superseded by newer ones, counted as stale), so the losses
    are the gaps less the stale ones: about the rig's 5 %, however busy the host is."""
    cfg = tmp_path / "loose.toml"
    cfg.write_text(LOADED_HOST_SAFETY)
    with virtual_rig("--twin", "ideal", "--drop-pct", "5", "--watchdog-ms", "2000") as port:
        p, got = rig_run(port, tmp_path / "r", *RUN, "--config", str(cfg))
    assert p.returncode == 0, p.stderr
    assert got["safety_stop"] is None and not got["partial"]
    pre = got["pretest"]
    assert 0.8 < pre["samples_arrived"] / pre["samples_sent"] < 1.0, pre  # 5 % lost
    link = got["link"]
    spanned = link["samples_received"] + link["samples_missing"]
    lost = link["samples_missing"] - link["samples_stale"]
    # Binomial, 5 % of a few thousand run steps: 2-9 % is beyond six standard deviations.
    assert 0.02 < lost / spanned < 0.09, link
    assert link["commands_not_applied"] > 0  # and some commands lost on the way out
    assert got["timing"]["cycles"] > 0 and np.isfinite(got["rmse_displacement_mm"])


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
    """SIGTERM during the run: ramp down, disable, folder written and marked partial."""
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
                                "--duration", "20", "--json", "--no-plot", "--out", str(out)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:  # poll the rig's log for the ARM
            if "armed" in rig.stderr.readline():
                break
        run.send_signal(signal.SIGTERM)
        stdout, stderr = run.communicate(timeout=120)
    finally:
        rig.terminate()
        rig.wait(10)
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
