"""Long commands show progress on stderr: a plain line every few seconds when it is not a
terminal, a bar that names the phase (compiling, simulating, writing) on one."""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys
import threading
import time

import pytest

from shaketable.cli._progress import INTERVAL_ENV, Progress, interval_s


def _wait_for(stream: io.StringIO, needle: str, timeout_s: float = 120.0) -> None:
    """Until ``needle`` is written (``timeout_s`` guards a hung thread, no measurement)."""
    until = time.monotonic() + timeout_s
    while needle not in stream.getvalue():
        assert time.monotonic() < until, f"never written: {needle!r} in {stream.getvalue()!r}"
        time.sleep(0.01)


def test_plain_lines_while_busy_name_the_phase_and_the_count():
    out = io.StringIO()
    with Progress("run kobe", total=200, unit="steps", phase="compiling the kernels",
                  stream=out, terminal=False, every_s=0.02) as p:
        _wait_for(out, "compiling")  # no callback at all while compiling: still a sign of life
        p.update(done=50, phase="simulating")
        _wait_for(out, "simulating")
    lines = out.getvalue().splitlines()
    # (how much has elapsed by the first line is the host's business)
    assert re.match(r"run kobe: compiling the kernels, \d+:\d\d elapsed", lines[0]), lines
    assert any(line.startswith("run kobe: simulating 50/200 steps (25 %), ") for line in lines)


def test_plain_progress_is_silent_for_a_quick_command_and_stops_with_it():
    out = io.StringIO()
    with Progress("bench", stream=out, terminal=False, every_s=5.0) as p:
        p.update(phase="plant step")
    assert out.getvalue() == ""
    assert not any(t.name == "progress" for t in threading.enumerate())


def test_the_terminal_bar_says_it_is_compiling():
    out = io.StringIO()
    with Progress("run kobe", total=100, unit="steps", phase="compiling the loop's kernels",
                  stream=out, terminal=True):
        _wait_for(out, "compiling the loop's kernels")  # rich redraws ten times a second


def test_interval_from_the_environment(monkeypatch):
    monkeypatch.setenv(INTERVAL_ENV, "0.5")
    assert interval_s() == 0.5
    for bad in ("", "soon", "-1", "0"):
        monkeypatch.setenv(INTERVAL_ENV, bad)
        assert interval_s() == 5.0


def _cli_logged(*args: str, cwd) -> subprocess.CompletedProcess:
    """The command with stdout and stderr to pipes, as in a log, a line every 0.05 s."""
    env = {**os.environ, INTERVAL_ENV: "0.05"}
    return subprocess.run([sys.executable, "-m", "shaketable.cli.main", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600, env=env)


@pytest.mark.slow
def test_run_into_a_log_shows_progress_on_stderr_only(tmp_path):
    p = _cli_logged("run", "--duration", "8", "--json", "--out", str(tmp_path / "r"),
                    cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert p.stdout.count("\n") == 1  # stdout is the JSON object alone
    progress = [line for line in p.stderr.splitlines() if line.startswith("run kobe")]
    assert progress and all(" elapsed" in line for line in progress)
    assert any(": simulating " in line or ": writing " in line or ": compiling " in line
               for line in progress)


@pytest.mark.slow
def test_vision_render_into_a_log_shows_the_frames(tmp_path):
    p = _cli_logged("vision", "render", "--motion", "sine", "--duration", "3", "--out",
                    str(tmp_path / "v.avi"), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    frames = [line for line in p.stderr.splitlines() if line.startswith("vision rendering")]
    assert frames and any(" frames (" in line for line in frames), p.stderr
