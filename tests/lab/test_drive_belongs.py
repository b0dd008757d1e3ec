"""A drive file records where it was iterated; `run --drive` and `rig run --drive` refuse a
drive from another twin, rig, controller, estimator or structure; iterate's hint replays it."""

from __future__ import annotations

import json
import shlex

import numpy as np
import pytest

from shaketable.errors import ConfigError
from shaketable.lab.drive_file import Triple, check_drive_fits, read_drive, write_drive

TWIN_IDEAL = {"played_on": "twin", "twin": "ideal", "plant_seed": None}


def _drive(tmp_path, **attrs):
    t = np.arange(500) * 1e-3
    tr = Triple(1e-3 * np.sin(t), 1e-3 * np.cos(t), -1e-3 * np.sin(t))
    return read_drive(write_drive(tmp_path / "d.h5", tr, tr, target_name="rec",
                                  target_scale=0.3, level=1.0, **attrs))


FITS = {"controller": "pid", "estimator": "none", "structure": False}


@pytest.mark.parametrize(("attrs", "here", "needles"), [
    (dict(TWIN_IDEAL), {**FITS, "where": {"played_on": "twin", "twin": "realistic"}},
     ("the ideal twin", "the realistic twin", "--twin ideal")),
    ({**TWIN_IDEAL, "plant_seed": 3}, {**FITS, "where": dict(TWIN_IDEAL)},
     ("plant seed 3", "--plant-seed 3")),
    (dict(TWIN_IDEAL), {**FITS, "where": {"played_on": "rig", "rig": "virtual ideal s0"}},
     ("the ideal twin", "the rig 'virtual ideal s0'", "iterate --rig")),
    ({"played_on": "rig", "rig": "table A"}, {**FITS, "where": {"played_on": "rig",
                                                                "rig": "table B"}},
     ("the rig 'table A'", "the rig 'table B'")),
    ({**TWIN_IDEAL, "controller": "pid"}, {**FITS, "controller": "tvc",
                                           "where": dict(TWIN_IDEAL)},
     ("--controller pid", "--controller tvc")),
    ({**TWIN_IDEAL, "estimator": "aukf"}, {**FITS, "where": dict(TWIN_IDEAL)},
     ("--estimator aukf", "--estimator none")),
    ({**TWIN_IDEAL, "structure": True}, {**FITS, "where": dict(TWIN_IDEAL)},
     ("with the structure", "give --structure")),
    ({"controller": "pid"}, {**FITS, "where": dict(TWIN_IDEAL)},
     ("does not record the twin or rig", "older shaketable")),
])
def test_a_drive_from_elsewhere_is_refused_naming_both_and_the_flag(tmp_path, attrs, here,
                                                                    needles):
    d = _drive(tmp_path, **{k: v for k, v in attrs.items() if v is not None})
    with pytest.raises(ConfigError) as err:
        check_drive_fits(d, "d.h5", **here)
    msg = str(err.value)
    assert "\n" not in msg and "--allow-drive-mismatch" in msg
    for needle in needles:
        assert needle in msg, msg


def test_a_drive_played_where_it_was_iterated_passes(tmp_path):
    d = _drive(tmp_path, controller="pid", estimator="none", structure=False,
               **{k: v for k, v in TWIN_IDEAL.items() if v is not None})
    check_drive_fits(d, "d.h5", **FITS, where=dict(TWIN_IDEAL))
    r = _drive(tmp_path, controller="pid", played_on="rig", rig="virtual ideal s0 lockstep")
    check_drive_fits(r, "d.h5", **FITS, where={"played_on": "rig",
                                               "rig": "virtual ideal s0 lockstep"})


def _one_error(p) -> str:
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    return lines[0]


@pytest.mark.slow
def test_iterates_hint_run_as_printed_reproduces_the_pass_and_mismatches_are_refused(
        tmp_path, cli_in_process):
    # In this process (tests/cli_call.py): the kernels load once for the seven commands; the
    # entry point's own error path is test_run_cli.py's.
    _cli = cli_in_process
    p = _cli("identify", "--twin", "ideal", "--duration", "10", "--no-plot", "--json",
             "--out", str(tmp_path / "id"))
    assert p.returncode == 0, p.stderr
    frf = json.loads(p.stdout)["frf_h5"]
    p = _cli("iterate", "--twin", "ideal", "--motion", "kobe", "--duration", "3",
             "--iterations", "1", "--no-stop", "--seed", "2", "--frf", frf, "--no-plot",
             "--out", str(tmp_path / "it"))
    assert p.returncode == 0, p.stderr
    summary = json.loads((tmp_path / "it" / "iterate.json").read_text())
    best = next(e for e in summary["iterations"] if e["drive"] == summary["best_drive"])
    hint = p.stdout.splitlines()[p.stdout.splitlines().index(
        next(ln for ln in p.stdout.splitlines() if ln.endswith("play it with"))) + 1]
    args = shlex.split(hint)
    assert args[:2] == ["shaketable", "run"] and "--twin" in args
    run = _cli(*args[1:], "--json", "--no-plot", "--out", str(tmp_path / "replay"))
    assert run.returncode == 0, run.stderr
    got = json.loads(run.stdout)
    assert got["nrmse_acceleration_pct"] == pytest.approx(best["nrmse_acceleration_pct"],
                                                          rel=1e-9)
    drive = summary["best_drive"]
    err = _one_error(_cli("run", "--drive", drive, "--out", str(tmp_path / "r1")))
    assert "the ideal twin" in err and "the realistic twin" in err
    assert "--allow-drive-mismatch" in err
    err = _one_error(_cli("run", "--drive", drive, "--twin", "ideal", "--controller", "tvc",
                          "--out", str(tmp_path / "r2")))
    assert "--controller pid" in err and "--controller tvc" in err
    # refused before any rig is reached: nothing listens at this port
    err = _one_error(_cli("rig", "run", "--rig", "udp://127.0.0.1:9", "--drive", drive,
                          "--out", str(tmp_path / "r3")))
    assert "the ideal twin" in err and "udp://127.0.0.1:9" in err
    forced = _cli("run", "--drive", drive, "--allow-drive-mismatch", "--twin", "ideal",
                  "--controller", "tvc", "--json", "--no-plot", "--out", str(tmp_path / "r4"))
    assert forced.returncode == 0, forced.stderr


def test_retarget_gives_each_row_of_a_gapped_rig_run_its_own_steps_target(tmp_path):
    from shaketable.lab.drive_file import retarget
    from shaketable.sim.result import RunResult

    d = _drive(tmp_path, **{k: v for k, v in TWIN_IDEAL.items() if v is not None})
    steps = np.array([0, 1, 3, 4, 7])  # the samples of steps 2, 5 and 6 were lost
    sig = {"t_s": steps * 1e-3, **{k: np.zeros(5) for k in ("x_ref_m", "v_ref_m_s",
                                                               "a_ref_m_s2")}}
    out = retarget(RunResult(sig, {"steps": 5}), d)
    np.testing.assert_array_equal(out.signals["x_ref_m"], d.target.x_m[steps])
    np.testing.assert_array_equal(out.signals["a_ref_m_s2"], d.target.a_m_s2[steps])
