"""The desktop profile (data/desktop.toml): what it widens, that the user's --config still
wins, and that `rig run --desktop` says what it relaxed before it does anything else.

What a run achieves with it is measured, not asserted (docs/real-time.md): the suite runs on
loaded machines."""

from __future__ import annotations

import dataclasses

from shaketable.rig.profile import SHIPPED_WATCHDOG_MS, describe, load_profile, relaxed
from shaketable.sim.config import load_config
from shaketable.sim.safety import SafetyParams

MOTION_INTERLOCKS = ("position_margin_m", "max_velocity_m_s", "max_acceleration_m_s2",
                     "max_command_n_m", "max_tracking_error_m", "stale_sensor_s")


def test_the_profile_widens_the_timing_interlocks_only():
    prof = load_profile()
    assert set(prof.config) == {"safety"}
    names = {f.name for f in dataclasses.fields(SafetyParams)}
    assert set(prof.config["safety"]) <= names
    shipped = load_config().safety
    used = load_config(overlay=prof.config).safety
    # the pretest's budget raised, explicitly, and the stall interlocks widened
    assert used.timing_budget_s > shipped.timing_budget_s
    assert used.rig_timeout_s > shipped.rig_timeout_s
    assert used.missed_deadlines_in_row > shipped.missed_deadlines_in_row
    for name in MOTION_INTERLOCKS:
        assert getattr(used, name) == getattr(shipped, name), name
    # the controller's rig timeout ends a run before the rig's watchdog cuts the torque
    assert prof.watchdog_ms > SHIPPED_WATCHDOG_MS
    assert used.rig_timeout_s * 1e3 < prof.watchdog_ms
    changes = relaxed(shipped, used)
    assert set(changes) == {f"safety.{k}" for k in prof.config["safety"]}
    for key, (a, b) in changes.items():
        assert a == getattr(shipped, key[7:]) and b == getattr(used, key[7:])


def test_the_users_config_wins_over_the_profile(tmp_path):
    cfg = tmp_path / "mine.toml"
    cfg.write_text("[safety]\ntiming_budget_s = 0.002\n")
    used = load_config(cfg, overlay=load_profile().config).safety
    assert used.timing_budget_s == 0.002
    assert used.rig_timeout_s == load_profile().config["safety"]["rig_timeout_s"]
    line = describe("desktop", relaxed(load_config().safety, used))
    assert "safety.timing_budget_s 0.001 -> 0.002" in line and "\n" not in line


def test_rig_run_desktop_prints_what_it_relaxed_first(tmp_path, cli_in_process):
    # Nothing listens at port 9: the run ends at the handshake, after the profile's line.
    p = cli_in_process("rig", "run", "--rig", "udp://127.0.0.1:9", "--desktop",
                       "--duration", "1", "--out", str(tmp_path / "r"))
    assert p.returncode == 2 and "no rig answered" in p.stderr, p.stderr
    first = p.stderr.splitlines()[0]
    assert first.startswith("desktop profile (not a real table's interlocks"), p.stderr
    budget = load_profile().config["safety"]["timing_budget_s"]
    assert f"safety.timing_budget_s 0.001 -> {budget:g}" in first


def test_identify_and_iterate_take_the_profile_on_a_rig_only(tmp_path, cli_in_process):
    p = cli_in_process("identify", "--rig", "udp://127.0.0.1:9", "--desktop",
                       "--duration", "10", "--out", str(tmp_path / "id"))
    assert p.returncode == 2 and "no rig answered" in p.stderr, p.stderr
    assert p.stderr.splitlines()[0].startswith("desktop profile"), p.stderr
    p = cli_in_process("iterate", "--desktop", "--duration", "1", "--out",
                       str(tmp_path / "it"))
    assert p.returncode == 2 and "--desktop without --rig" in p.stderr, p.stderr
