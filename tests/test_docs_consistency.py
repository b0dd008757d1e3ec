"""Figures and settings the documentation states in several places agree with each other and
with the code."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _text(rel: str) -> str:
    return (ROOT / rel).read_text()


def test_filterpy_figures_agree_between_readme_and_estimation_doc():
    readme, est = _text("README.md"), _text("docs/estimation.md")
    ukf = re.search(r"FilterPy UKF ([\d.]+) us", readme).group(1)
    ekf = re.search(r"FilterPy EKF ([\d.]+) us", readme).group(1)
    assert re.search(r"UnscentedKalmanFilter (?:about )?([\d.]+) us", est).group(1) == ukf
    assert re.search(r"ExtendedKalmanFilter (?:about )?([\d.]+) us", est).group(1) == ekf


def test_pid_bandwidth_in_control_doc_is_the_configured_one():
    with (ROOT / "src/shaketable/data/table.toml").open("rb") as fh:
        hz = tomllib.load(fh)["pid"]["bandwidth_hz"]
    control = _text("docs/control.md")
    stated = re.findall(r"PID's[^.]*?triple pole at 2 pi ([\d.]+) Hz", control)
    assert stated and all(float(s) == hz for s in stated)


def test_estimation_doc_does_not_ask_to_delete_caches_by_hand():
    assert "delete the stale caches" not in _text("docs/estimation.md")


def test_readme_states_the_streamed_runs_append_size():
    from shaketable.output.stream import BUFFER_STEPS, KEEP_STEPS

    readme, arch = _text("README.md"), _text("docs/architecture.md")
    assert f"every {BUFFER_STEPS:,} steps ({BUFFER_STEPS / 1000:.1f} s of" in readme
    assert f"at most the last {BUFFER_STEPS:,} steps" in readme
    assert f"buffer of the latest {BUFFER_STEPS:,} steps" in arch
    assert f"The last {KEEP_STEPS} steps stay" in arch
