"""The CI script runs what the README's Development section says: ruff, then the tests."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ci_runs_ruff_then_the_readme_test_command():
    script = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()
              if ln.strip() and not ln.lstrip().startswith("#")]
    ruff = next(i for i, ln in enumerate(script) if re.search(r"\bruff check \.$", ln))
    tests = next(i for i, ln in enumerate(script) if ln.endswith("pytest -q"))
    assert ruff < tests
    readme = (ROOT / "README.md").read_text()
    development = readme.split("## Development", 1)[1].split("##", 1)[0]
    assert "ruff check ." in development and "python -m pytest -q" in development
