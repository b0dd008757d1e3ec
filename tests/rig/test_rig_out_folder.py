"""`rig run --out` is replaced whole (lock step against `rig virtual`): a second run into the
same folder leaves nothing of the first one behind."""

from __future__ import annotations

import json

from rigproc import rig_run, virtual_rig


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
