"""`shaketable rig`: bad input gives one line and exit 2."""

from __future__ import annotations

import subprocess

import pytest
from rigproc import CLI


@pytest.mark.parametrize(("args", "needle"), [
    (("rig", "run", "--rig", "tcp://x:1"), "expected udp://HOST:PORT"),
    (("rig", "run", "--rig", "udp://127.0.0.1:9", "--controller", "lqr"), "controller 'lqr'"),
    (("rig", "virtual", "--freeze-sensor", "foo@1"), "NAME@SECONDS"),
    (("rig", "virtual", "--freeze-sensor", "enc@x"), "not a number of seconds"),
    (("rig", "virtual", "--drop-pct", "150"), "--drop-pct 150"),
    (("rig", "virtual", "--twin", "bogus"), "twin 'bogus'"),
    (("rig", "virtual", "--port", "70000"), "--port 70000"),
])
@pytest.mark.slow
def test_bad_input_one_line_exit_2(args, needle):
    p = subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and needle in lines[0], p.stderr
    assert "Traceback" not in p.stderr


@pytest.mark.slow
def test_no_rig_answering_is_a_clear_error():
    p = subprocess.run([*CLI, "rig", "run", "--rig", "udp://127.0.0.1:9", "--duration", "1"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "no rig answered" in p.stderr and "Traceback" not in p.stderr
