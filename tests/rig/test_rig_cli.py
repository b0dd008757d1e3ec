"""`shaketable rig`: bad input gives one line and exit 2 (in-process; the real entry point in
a subprocess once per subcommand, where stray import-time output on stderr would show)."""

from __future__ import annotations

import subprocess

import pytest
from rigproc import CLI

BAD = [
    (("rig", "run", "--rig", "tcp://x:1"), "expected udp://HOST:PORT"),
    (("rig", "run", "--rig", "udp://127.0.0.1:9", "--controller", "lqr"), "controller 'lqr'"),
    (("rig", "virtual", "--freeze-sensor", "foo@1"), "NAME@SECONDS"),
    (("rig", "virtual", "--freeze-sensor", "enc@x"), "not a number of seconds"),
    (("rig", "virtual", "--drop-pct", "150"), "--drop-pct 150"),
    (("rig", "virtual", "--twin", "bogus"), "twin 'bogus'"),
    (("rig", "virtual", "--port", "70000"), "--port 70000"),
]


def _one_error(code: int, stderr: str) -> str:
    assert code == 2, stderr
    lines = [ln for ln in stderr.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    return lines[0]


@pytest.mark.parametrize(("args", "needle"), BAD)
def test_bad_input_one_line_exit_2(args, needle, cli_in_process):
    r = cli_in_process(*args)
    assert needle in _one_error(r.returncode, r.stderr)


@pytest.mark.parametrize(("args", "needle"), [BAD[1], BAD[5]])  # rig run, rig virtual
@pytest.mark.slow
def test_bad_input_through_the_entry_point(args, needle):
    p = subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=120)
    assert needle in _one_error(p.returncode, p.stderr)
    assert p.stderr.strip().startswith("error:"), p.stderr  # nothing printed before it


@pytest.mark.slow
def test_no_rig_answering_is_a_clear_error():
    p = subprocess.run([*CLI, "rig", "run", "--rig", "udp://127.0.0.1:9", "--duration", "1"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "no rig answered" in p.stderr and "Traceback" not in p.stderr
