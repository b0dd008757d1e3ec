"""`shaketable rig` and `shaketable dashboard` on bad addresses and values, and `rig run`'s
output paths: one `error:` line naming the option, exit 2, before any work; nothing of the
user's overwritten. In-process (tests/rig/test_rig_cli.py and tests/dashboard run the real
entry point in a subprocess)."""

from __future__ import annotations

import pytest

NO_RIG = "udp://127.0.0.1:9"  # nothing listens there: reaching the handshake is a failure


def _one_error(run, args):
    p = run(*args)
    lines = [ln for ln in p.stderr.splitlines() if ln.startswith("error:")]
    assert p.returncode == 2, p.stderr
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    return lines[0]


@pytest.mark.parametrize("args, needle", [
    (("rig", "run", "--rig", "udp://127.0.0.1:99999"), "a port in 1..65535"),
    (("rig", "run", "--rig", "udp://127.0.0.1:-1"), "a port in 1..65535"),
    (("rig", "run", "--rig", "udp://127.0.0.1"), "a port in 1..65535"),
    (("rig", "run", "--rig", "udp://no-such-host.invalid:5005"), "cannot be resolved"),
    (("rig", "run", "--rig", "udp://[::1]:5105"), "IPv6"),
    (("rig", "virtual", "--delay-ms", "inf"), "--delay-ms inf"),
    (("rig", "virtual", "--delay-ms", "nan"), "--delay-ms nan"),
    (("rig", "virtual", "--jitter-ms", "nan"), "--jitter-ms nan"),
    (("rig", "virtual", "--drop-pct", "nan"), "--drop-pct nan"),
    (("rig", "virtual", "--stop-answering-after", "nan"), "--stop-answering-after nan"),
    (("rig", "virtual", "--stop-answering-session", "2"), "--stop-answering-session 2"),
    (("rig", "virtual", "--stop-answering-after", "1", "--stop-answering-session", "0"),
     "--stop-answering-session 0"),
    (("rig", "virtual", "--trip-watchdog-at", "-1"), "--trip-watchdog-at -1"),
    (("rig", "virtual", "--watchdog-ms", "nan"), "--watchdog-ms nan"),
    (("rig", "virtual", "--max-steps", "0"), "--max-steps 0"),
    (("rig", "virtual", "--session-timeout-s", "0.001"), "--session-timeout-s"),
    (("rig", "virtual", "--host", "999.1.1.1", "--port", "0"), "--host 999.1.1.1"),
    (("dashboard", "--host", "999.9.9.9", "--port", "0"), "--host 999.9.9.9"),
    (("dashboard", "--live", "virtual", "--watchdog-ms", "0", "--port", "0"), "watchdog_ms 0"),
])
def test_bad_addresses_and_values_name_the_option(args, needle, cli_in_process):
    assert needle in _one_error(cli_in_process, args)


def test_dashboard_runs_given_a_file_says_it_is_a_file(tmp_path, cli_in_process):
    f = tmp_path / "runs.txt"
    f.write_text("x")
    line = _one_error(cli_in_process, ("dashboard", "--runs", str(f), "--port", "0"))
    assert "a file, not a folder" in line and "mkdir" not in line


def test_rig_run_out_as_a_file_is_refused_before_the_run(tmp_path, cli_in_process):
    f = tmp_path / "results"
    f.write_text("mine\n")
    line = _one_error(cli_in_process, ("rig", "run", "--rig", NO_RIG, "--duration", "1",
                                       "--out", str(f)))
    assert "--out" in line and "is a file" in line and "no rig answered" not in line
    assert f.read_text() == "mine\n"


def test_rig_run_out_holding_the_users_files_is_refused_before_the_run(tmp_path, cli_in_process):
    d = tmp_path / "results"
    d.mkdir()
    (d / "notes.txt").write_text("my notes\n")
    line = _one_error(cli_in_process, ("rig", "run", "--rig", NO_RIG, "--duration", "1",
                                       "--out", str(d)))
    assert "notes.txt" in line and "no rig answered" not in line
    assert (d / "notes.txt").read_text() == "my notes\n"


def test_rig_run_tap_never_overwrites_a_file(tmp_path, cli_in_process):
    f = tmp_path / "precious.dat"
    f.write_bytes(b"precious")
    line = _one_error(cli_in_process, ("rig", "run", "--rig", NO_RIG, "--duration", "1",
                                       "--out", str(tmp_path / "r"), "--tap", str(f)))
    assert "--tap" in line and "exists" in line
    assert f.read_bytes() == b"precious"
