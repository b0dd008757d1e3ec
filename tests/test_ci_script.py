"""The CI script runs what the README says: ruff, then the Quickstart's test command, which the
Development section repeats."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _ci_lines() -> list[str]:
    return [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()
            if ln.strip() and not ln.lstrip().startswith("#")]


def _quickstart_test_command() -> str:
    readme = (ROOT / "README.md").read_text()
    quickstart = readme.split("## Quickstart", 1)[1].split("##", 1)[0]
    block = quickstart.split("```bash", 1)[1].split("```", 1)[0]
    commands = [ln.strip() for ln in block.splitlines() if ln.strip()]
    assert len(commands) == 2, commands
    return commands[1]


def test_ci_runs_ruff_then_the_readme_test_command():
    script = _ci_lines()
    command = _quickstart_test_command()
    assert command.startswith("python -m pytest ")
    ruff = next(i for i, ln in enumerate(script) if re.search(r"\bruff check \.$", ln))
    tests = next(i for i, ln in enumerate(script) if re.search(r"\bpytest\b", ln))
    assert ruff < tests
    assert re.sub(r"^python3? ", "python ", script[tests]) == command
    readme = (ROOT / "README.md").read_text()
    development = readme.split("## Development", 1)[1].split("\n## ", 1)[0]
    assert "ruff check ." in development and command in development


def test_ci_runs_every_marker_in_parallel_and_lists_the_slowest():
    command = _quickstart_test_command()
    assert " -m " not in command.removeprefix("python -m pytest")  # CI deselects nothing
    assert re.search(r" -n (auto|\d+)\b", command) and "--durations=" in command
