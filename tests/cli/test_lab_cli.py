"""`shaketable identify`, `iterate` and `run --drive` end to end: JSON contracts, files, errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "shaketable.cli.main", *args],
                          capture_output=True, text=True, timeout=300)


@pytest.mark.slow
def test_identify_iterate_and_play_back(tmp_path: Path, cli_in_process):
    # The ideal twin: its response is flat and coherent (the realistic one: docs/workflow.md).
    # In this process, the kernels loaded once (the entry point's case is below).
    _cli = cli_in_process
    p = _cli("identify", "--twin", "ideal", "--duration", "20", "--band", "0.5,50", "--json",
             "--out", str(tmp_path / "id"))
    assert p.returncode == 0, p.stderr
    ident = json.loads(p.stdout)
    lo, hi = ident["usable_band_hz"]
    assert lo < 1.5 and hi > 40 and isinstance(ident["resonances_hz"], list)
    for key in ("frf_h5", "frf_csv", "frf_png", "tvc_toml"):
        assert Path(ident[key]).is_file(), key
    # a previous iteration's folder with more passes: replaced whole, never mixed
    from shaketable.output import folders

    previous = tmp_path / "it"
    previous.mkdir()
    (previous / folders.MARKER).write_text(folders.MARKER_TEXT)
    for old in ("drive_L1_3.h5", "achieved_L1_3.h5", "iterate.json"):
        (previous / old).write_text("a previous pass\n")
    p = _cli("iterate", "--motion", "northridge-los270", "--duration", "6", "--frf",
             ident["frf_h5"], "--twin", "ideal", "--iterations", "1", "--no-stop", "--json",
             "--out",
             str(tmp_path / "it"))
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    its = out["iterations"]
    assert len(its) == 2
    for e in its:
        assert set(e) >= {"nrmse_acceleration_pct", "rmse_acceleration_m_s2",
                          "psa_within_10pct", "pga_ratio", "drive"}
    assert its[1]["nrmse_acceleration_pct"] < its[0]["nrmse_acceleration_pct"]
    assert not any((previous / old).exists() for old in ("drive_L1_3.h5", "achieved_L1_3.h5"))
    assert json.loads((previous / "iterate.json").read_text())["iterations"] == its
    assert Path(its[1]["drive"]).parent == previous and Path(its[1]["drive"]).is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["id", "it"]  # no temporary left
    # the saved drive plays back, measured against its target: the same error as the pass
    p = _cli("run", "--drive", its[1]["drive"], "--twin", "ideal", "--json", "--no-plot", "--seed",
             str(its[1]["seed"]), "--out", str(tmp_path / "run"))
    assert p.returncode == 0, p.stderr
    run = json.loads(p.stdout)
    assert run["nrmse_acceleration_pct"] == pytest.approx(its[1]["nrmse_acceleration_pct"],
                                                          rel=1e-9)
    assert run["motion"].startswith("northridge")


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("identify", "--band", "50,5"), "--band"),
        (("identify", "--band", "x"), "--band"),
        (("identify", "--rms", "20"), "--rms"),
        (("identify", "--signal", "sine"), "--signal"),
        (("identify", "--twin", "rigid"), "twin 'rigid'"),
        (("identify", "--controller", "lqr"), "controller 'lqr'"),
        (("iterate", "--levels", "1,0.5"), "--levels"),
        (("iterate", "--frf", "no/such.h5", "--duration", "5"), "--frf"),
        (("run", "--drive", "no/such.h5"), "--drive"),
        (("run", "--drive", "x.h5", "--scale", "0.1"), "--drive with --scale"),
        (("iterate", "--carry", "double", "--duration", "5"), "--carry"),
    ],
)
def test_bad_input_gives_one_line_and_exit_2(args, needle, cli_in_process):
    p = cli_in_process(*args)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), p.stderr
    assert needle in lines[0] and "Traceback" not in p.stderr


@pytest.mark.slow
def test_bad_input_through_the_real_entry_point():
    # The cases above run in-process; a fresh interpreter is where stray import-time output
    # on stderr would show.
    p = _cli("identify", "--band", "50,5")
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "--band" in lines[0]


def test_a_drive_beyond_the_envelope_is_refused_before_the_run(tmp_path, cli_in_process):
    import numpy as np

    from shaketable.lab.drive_file import Triple, write_drive

    t = np.arange(2000) * 1e-3
    w = 2 * np.pi
    sine = Triple(0.01 * np.sin(w * t), 0.01 * w * np.cos(w * t), -0.01 * w * w * np.sin(w * t))
    drive = write_drive(tmp_path / "d.h5", sine.scaled(1e6), sine, target_name="sine",
                        target_scale=1.0)
    out = tmp_path / "r"
    # a file without its provenance, let through: the envelope is checked whatever the override
    p = cli_in_process("run", "--drive", str(drive), "--allow-drive-mismatch", "--no-plot",
                       "--out", str(out))
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --drive "), p.stderr
    assert "velocity limit 0.1 m/s" in lines[0] and not out.exists()


@pytest.mark.parametrize("command", ["identify", "iterate"])
def test_lab_out_naming_a_file_or_a_foreign_folder_is_refused_before_the_work(
        tmp_path, command, cli_in_process):
    f = tmp_path / "notes.txt"
    f.write_text("mine\n")
    p = cli_in_process(command, "--duration", "5", "--out", str(f))
    assert p.returncode == 2 and len(p.stderr.splitlines()) == 1, p.stderr
    assert p.stderr.startswith("error: --out ") and "is a file" in p.stderr
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "frf.csv").write_text("my own measurement\n")
    p = cli_in_process(command, "--duration", "5", "--out", str(mine))
    assert p.returncode == 2 and len(p.stderr.splitlines()) == 1, p.stderr
    assert "no .shaketable marker" in p.stderr
    assert f.read_text() == "mine\n" and (mine / "frf.csv").read_text() == "my own measurement\n"
