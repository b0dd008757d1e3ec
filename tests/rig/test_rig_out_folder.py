"""`rig run --out` through the results-folder service (lock step against `rig virtual`):
replaced whole, never mixed with a previous run, locked, never half-written."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time

import pytest
from rigproc import CLI, rig_run, virtual_rig

from shaketable.output import folders
from shaketable.output.folders import ResultFolder

pytestmark = pytest.mark.slow  # a virtual rig and two runs


def test_a_rerun_replaces_the_folder_whole(tmp_path):
    out = tmp_path / "r"
    schemes = ("--controller", "pid", "--estimator", "none")
    with virtual_rig("--lockstep", "--twin", "ideal") as port:
        p1, _ = rig_run(port, out, "--duration", "1", *schemes)
        assert p1.returncode == 0, p1.stderr
        # rig_run passes --no-plot: stand in for the first run's plot, a file of its kind.
        (out / "tracking.png").write_bytes(b"an old plot")
        first = json.loads((out / "metrics.json").read_text())
        p2, got2 = rig_run(port, out, "--duration", "0.5", *schemes)
    assert p2.returncode == 0, p2.stderr
    assert first["steps"] > got2["steps"]
    names = sorted(f.name for f in out.iterdir())
    assert "tracking.png" not in names, names  # the first run's file is gone with its folder
    assert json.loads((out / "metrics.json").read_text())["steps"] == got2["steps"]
    assert not [f for f in tmp_path.iterdir() if f.name.startswith(".r.")]  # no leftovers


def test_a_failed_pretest_never_replaces_nor_mixes_with_a_previous_run(tmp_path):
    strict = tmp_path / "strict.toml"
    strict.write_text("[safety]\ncamera_agree_m = 1e-9\n")  # no camera agrees this well
    new, old = tmp_path / "new", tmp_path / "old"
    old.mkdir()
    (old / "metrics.json").write_text('{"steps": 123}\n')
    (old / folders.MARKER).write_text(folders.MARKER_TEXT)  # a previous run's, by its marker
    schemes = ("--duration", "0.5", "--controller", "pid", "--estimator", "none", "--config",
               str(strict))
    with virtual_rig("--lockstep", "--twin", "ideal") as port:
        p_new, _ = rig_run(port, new, *schemes)
        p_old, _ = rig_run(port, old, *schemes)
    assert p_new.returncode == 3 and "pretest failed" in p_new.stderr, p_new.stderr
    assert sorted(f.name for f in new.iterdir()) == [folders.MARKER, "pretest.json"]
    assert "camera and linear encoder disagree" in json.loads(
        (new / "pretest.json").read_text())["verdict"]
    assert p_old.returncode == 3 and "unchanged" in p_old.stderr, p_old.stderr
    assert sorted(f.name for f in old.iterdir()) == [folders.MARKER, "metrics.json"]
    assert (old / "metrics.json").read_text() == '{"steps": 123}\n'


def test_a_signal_while_the_results_are_written_leaves_no_half_folder(tmp_path):
    """SIGTERM after the run, in the middle of signals.h5 (folders.test_pause stops there): one
    line, exit 130, and no folder holding a part of the datasets."""
    out, markers = tmp_path / "r", tmp_path / "markers"
    markers.mkdir()
    env = {**os.environ, "SHAKETABLE_TEST_PAUSE": "signals",
           "SHAKETABLE_TEST_PAUSE_DIR": str(markers)}
    with virtual_rig("--lockstep", "--twin", "ideal") as port:
        run = subprocess.Popen([*CLI, "rig", "run", "--rig", f"udp://127.0.0.1:{port}",
                                "--duration", "0.5", "--controller", "pid", "--estimator",
                                "none", "--json", "--no-plot", "--out", str(out)], env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 300
        while not (markers / "signals").exists() and run.poll() is None \
                and time.monotonic() < deadline:
            time.sleep(0.05)
        run.send_signal(signal.SIGTERM)
        _, err = run.communicate(timeout=120)
    assert run.returncode == 130, err
    assert "Traceback" not in err and "interrupted while writing" in err, err
    assert not out.exists()  # nothing half-written under the name
    assert not [f for f in tmp_path.iterdir() if f.name.startswith(".r.")]


def test_a_second_run_into_a_folder_in_use_stops_before_the_run(tmp_path):
    out = tmp_path / "r"
    with ResultFolder(out):  # another run holds it
        p = subprocess.run([*CLI, "rig", "run", "--rig", "udp://127.0.0.1:9", "--duration",
                            "1", "--out", str(out)], capture_output=True, text=True,
                           timeout=120)
    assert p.returncode == 2 and "in use by another shaketable run" in p.stderr, p.stderr
    assert "no rig answered" not in p.stderr
