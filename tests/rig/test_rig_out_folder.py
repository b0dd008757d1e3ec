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


def test_a_failed_pretest_never_replaces_nor_mixes_with_a_previous_run(tmp_path):
    strict = tmp_path / "strict.toml"
    strict.write_text("[safety]\ncamera_agree_m = 1e-9\n")  # no camera agrees this well
    new, old = tmp_path / "new", tmp_path / "old"
    old.mkdir()
    (old / "metrics.json").write_text('{"steps": 123}\n')
    schemes = ("--duration", "0.5", "--controller", "pid", "--estimator", "none", "--config",
               str(strict))
    with virtual_rig("--lockstep", "--twin", "ideal") as port:
        p_new, _ = rig_run(port, new, *schemes)
        p_old, _ = rig_run(port, old, *schemes)
    assert p_new.returncode == 3 and "pretest failed" in p_new.stderr, p_new.stderr
    assert sorted(f.name for f in new.iterdir()) == ["pretest.json"]
    assert "camera and linear encoder disagree" in json.loads(
        (new / "pretest.json").read_text())["verdict"]
    assert p_old.returncode == 3 and "unchanged" in p_old.stderr, p_old.stderr
    assert sorted(f.name for f in old.iterdir()) == ["metrics.json"]
    assert (old / "metrics.json").read_text() == '{"steps": 123}\n'
