"""`shaketable run` end to end: the JSON contract, the results folder, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import h5py
import pytest

REQUIRED_KEYS = {
    "motion", "controller", "estimator", "structure", "seed", "scale_factor", "binding_limit",
    "rmse_displacement_mm", "rmse_velocity_mm_s", "rmse_acceleration_m_s2",
    "nrmse_displacement_pct", "nrmse_velocity_pct", "nrmse_acceleration_pct",
    "max_abs_displacement_mm", "safety_stop", "steps", "wall_time_s", "out_dir",
    "band_hz", "rmse_acceleration_band_m_s2", "nrmse_acceleration_band_pct", "pga_ratio_band",
    "spectrum_within_tolerance_pct",
}


def _cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "shaketable.cli.main", *args],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


@pytest.mark.slow
def test_run_json_and_results_folder(tmp_path, cli_in_process):
    out = tmp_path / "r"
    p = _cli("run", "--duration", "6", "--seed", "3", "--json", "--out", str(out))
    assert p.returncode == 0, p.stderr
    data = json.loads(p.stdout)  # exactly one JSON object on stdout
    assert set(data) >= REQUIRED_KEYS
    assert data["motion"].startswith("kobe") and data["seed"] == 3
    assert data["safety_stop"] is None and data["steps"] > 6000
    assert data["binding_limit"] in {"stroke", "velocity", "acceleration", "current"}
    assert data["band_hz"] == [0.1, 33.0]
    # the drivetrain's rattle lies above the band: judged in it, the error is smaller
    assert data["nrmse_acceleration_band_pct"] < data["nrmse_acceleration_pct"]
    for f in ("signals.h5", "metrics.json", "config.toml", "tracking.png"):
        assert (out / f).is_file(), f
    with h5py.File(out / "signals.h5") as h5:
        assert h5["x_m"].shape == (data["steps"],)
        assert h5["x_m"].attrs["unit"] == "m"
    # the configuration written back reproduces the run (in this process: the entry point
    # was the first run's)
    again = cli_in_process("run", "--duration", "6", "--seed", "3", "--json", "--no-plot",
                           "--config", str(out / "config.toml"), "--out", str(tmp_path / "r2"))
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)["rmse_velocity_mm_s"] == data["rmse_velocity_mm_s"]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("run", "--bogus"), "No such option"),
        (("run", "--controller", "lqr"), "controller 'lqr'"),
        (("run", "--scale", "50", "--duration", "5"), "--scale"),
        (("run", "--scale", "-1"), "--scale"),
        # far beyond the envelope: the scale is named, no overflow warning before the line
        (("run", "--scale", "1e308"), "scale 1e+308 takes"),
        (("motions", "info", "kobe", "--scale", "1e308"), "scale 1e+308 takes"),
        (("run", "--duration", "0"), "--duration"),
        (("run", "--motion", "no/such/file.AT2"), "not found"),
        (("run", "--motion", "atlantis-1999"), "motions list"),
        (("run", "--band", "33,0.1"), "--band 33,0.1"),
        (("run", "--band", "0.1"), "--band '0.1'"),
        (("run", "--band", "0.1,900"), "Nyquist"),
        (("run", "--load-feedback", "observer"), "--load-feedback 'observer'"),
        # a crop cut short by the record's end (Kobe is 40.96 s long)
        (("run", "--start", "40.9", "--duration", "5"), "ends 0.050 s after the start"),
        (("compare", "--duration", "nan"), "--duration nan"),
        (("run", "--duration", "2", "--fault", "freeze:linear_encoder@30"),
         "starts at 30 s, after the run's end"),
        (("iterate", "--spectrum-target", "200"), "--spectrum-target 200"),
        (("iterate", "--spectrum-target", "-1"), "--spectrum-target -1"),
        (("iterate", "--levels", "1e-300"), "--levels 1e-300"),  # the noise floor, not a test
        (("iterate", "--duration", "1e6"), "--duration 1e+06: the record"),
    ],
)
def test_bad_input_gives_one_line_and_exit_2(args, needle, cli_in_process):
    p = cli_in_process(*args)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), p.stderr
    assert needle in lines[0]
    assert "Traceback" not in p.stderr


@pytest.mark.slow
def test_bad_input_through_the_real_entry_point(tmp_path):
    # The error cases here run in-process; a fresh interpreter is where stray import-time
    # output on stderr would show.
    f = tmp_path / "empty.AT2"
    f.write_text("")
    for p in (_cli("run", "--controller", "lqr"), _cli("run", "--motion", str(f))):
        assert p.returncode == 2
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), p.stderr


def test_unknown_configuration_key(tmp_path, cli_in_process):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[motor]\nresistanse_ohm = 1.0\n")
    p = cli_in_process("run", "--config", str(cfg))
    assert p.returncode == 2
    assert "resistanse_ohm" in p.stderr and "[motor]" in p.stderr
    cfg.write_text("[nonsense]\nx = 1\n")
    p = cli_in_process("run", "--config", str(cfg))
    assert p.returncode == 2 and "nonsense" in p.stderr
    cfg.write_text("[motor]\nresistance_ohm = -1.0\n")
    p = cli_in_process("run", "--config", str(cfg))
    assert p.returncode == 2 and "resistance_ohm" in p.stderr


@pytest.mark.slow
def test_shared_records_run_with_the_structure(kobe_at2, chalfant_at2, tmp_path,
                                               cli_in_process):
    # In this process: what is judged is the records' reading and the runs, not an entry
    # point (test_run_json_and_results_folder's first run is the real one).
    for rec in (kobe_at2, chalfant_at2):
        p = cli_in_process("run", "--motion", str(rec), "--structure", "--duration", "8",
                           "--json", "--no-plot", "--out", str(tmp_path / rec.stem))
        assert p.returncode == 0, p.stderr
        d = json.loads(p.stdout)
        assert d["structure"] is True and d["safety_stop"] is None
        assert d["max_abs_displacement_mm"] < 90.0


AT2_HEAD = ("PEER NGA STRONG MOTION DATABASE RECORD\nTest\nACCELERATION TIME SERIES IN UNITS OF G\n"
            "NPTS=   {n}, DT=   {dt} SEC,\n")


@pytest.mark.parametrize(
    ("name", "text", "needle"),
    [
        ("empty.AT2", "", "empty"),
        ("short.AT2", AT2_HEAD.format(n=10, dt=".01") + "  .1  .2  .3\n", "3"),
        ("nan.AT2", AT2_HEAD.format(n=4, dt=".01") + "  .1  nan  .3  .4\n", "nan"),
        ("dt.AT2", AT2_HEAD.format(n=4, dt="-.01") + "  .1  .2  .3  .4\n", "dt"),
        ("bad.txt", "0.0 0.1\n0.01 abc\n", "abc"),
        ("nonuniform.txt", "0.0 0.1\n0.01 0.2\n0.03 0.1\n0.04 0.0\n", "uniform"),
        ("two.txt", "0.0 0.1\n0.01 0.2\n", "'two' holds only 2 samples"),
        ("bom.txt", "\ufeff0.0 0.1\n0.01 0.2\n", "'bom' holds only 2 samples"),
    ],
)
def test_bad_record_files(tmp_path, name, text, needle, cli_in_process):
    f = tmp_path / name
    f.write_text(text)
    p = cli_in_process("run", "--motion", str(f))
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in p.stderr
    assert needle.lower() in lines[0].lower(), lines[0]


def test_record_that_cannot_fit_the_table(tmp_path, cli_in_process):
    zero = tmp_path / "zero.txt"
    zero.write_text("0.0 0.0\n0.01 0.0\n0.02 0.0\n0.03 0.0\n")
    p = cli_in_process("run", "--motion", str(zero))
    assert p.returncode == 2 and "no scale factor fits" in p.stderr
    t = [i * 0.01 for i in range(2000)]
    quake = tmp_path / "quake.txt"
    quake.write_text("".join(f"{ti} {0.3 * (-1) ** int(ti * 4)}\n" for ti in t))
    weak = tmp_path / "weak.toml"
    weak.write_text("[drive]\ncurrent_limit_a = 0.01\n")
    p = cli_in_process("run", "--motion", str(quake), "--config", str(weak))
    assert p.returncode == 2 and "current limit" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_video_of_a_run_measures_back_its_displacement(tmp_path, cli_in_process):
    """run -> vision render --run -> vision measure recovers the run's displacement."""
    import csv

    import numpy as np

    run = tmp_path / "run"
    assert cli_in_process("run", "--duration", "4", "--start", "5", "--no-plot", "--json",
                          "--out", str(run)).returncode == 0
    video = tmp_path / "run.avi"
    # Every step in-process, as tests/vision runs them (the entry point is the other tests').
    p = cli_in_process("vision", "render", "--out", str(video), "--run", str(run))
    assert p.returncode == 0, p.stderr
    table = tmp_path / "run.csv"
    p = cli_in_process("vision", "measure", str(video), "--mark-size-mm", "40", "30", "--out",
                       str(table))
    assert p.returncode == 0, p.stderr
    with table.open() as fh:
        rows = [r for r in csv.DictReader(fh) if r["valid"] in ("1", "True", "true")]
    t = np.array([float(r["time_s"]) for r in rows])
    x_mm = np.array([float(r["x_mm"]) for r in rows])
    with h5py.File(run / "signals.h5") as h5:
        t_run, x_run = np.asarray(h5["t_s"]), np.asarray(h5["x_m"]) * 1e3
    assert len(rows) > 100
    # x_mm is relative to the first frame; each frame is the mean over its 8 ms exposure.
    truth = np.interp(t + 0.004, t_run, x_run)
    truth -= truth[0]
    assert np.sqrt(np.mean((x_mm - truth) ** 2)) < 0.05  # mm
    assert np.ptp(truth) > 5.0  # the run really moved


@pytest.mark.slow
def test_warmup_compiles_every_family():
    p = _cli("warmup")
    assert p.returncode == 0, p.stderr
    for family in ("none", "ekf", "ukf", "anchor"):
        assert f"estimator family {family}: ready" in p.stderr


def test_record_format_messages_fit_the_command(tmp_path, cli_in_process):
    """run has no --format: its message says to rename; motions info adds its --format."""
    f = tmp_path / "rec.AT2"
    f.write_text("0.0 0.1\n0.01 0.2\n0.02 0.1\n")  # two-column text named .AT2
    line = _one_line(cli_in_process("run", "--motion", str(f)))
    assert "--format" not in line and ".txt" in line
    line = _one_line(cli_in_process("motions", "info", str(f)))
    assert "give --format at2, two-column or csv" in line
    g = tmp_path / "rec.xyz"
    g.write_text("0.0 0.1\n0.01 0.2\n")
    line = _one_line(cli_in_process("run", "--motion", str(g)))
    assert "--format" not in line and "rename the file" in line


def test_configuration_messages_name_sections_not_classes(tmp_path, cli_in_process):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("nonsense = 1\n")
    line = _one_line(cli_in_process("run", "--config", str(cfg)))
    assert "TwinConfig" not in line and "[nonsense]" in line and "valid sections" in line
    cfg.write_text("[motor]\nresistance_ohm = nan\n")
    line = _one_line(cli_in_process("run", "--config", str(cfg)))
    assert "np.float64" not in line and "resistance_ohm = nan" in line


def _one_line(p) -> str:
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in p.stderr
    return lines[0]


def test_a_safety_stop_exits_3_with_the_command_within_its_bound(tmp_path, cli_in_process):
    # A 0.2 m bias on the raw linear encoder: the PID drives the table into the limit switch,
    # demanding far more torque than [safety] max_command_n_m (30 N m) on the way.
    out = tmp_path / "r"
    p = cli_in_process("run", "--estimator", "none", "--twin", "ideal", "--duration", "3",
                       "--fault", "bias:linear_encoder@0.5=200mm", "--json", "--no-plot",
                       "--out", str(out))
    assert p.returncode == 3, p.stderr
    data = json.loads(p.stdout)
    assert data["safety_stop"].startswith("limit switch") and data["partial"] is True
    assert json.loads((out / "metrics.json").read_text())["partial"] is True
    with h5py.File(out / "signals.h5") as f:
        torque = f["torque_cmd_n_m"][:]
    assert abs(torque).max() == pytest.approx(30.0)  # bound, and reached



@pytest.mark.parametrize("command", [("run", "--config"), ("compare", "--scenario"),
                                     ("campaign", "--suite", "fema-farfield", "--config"),
                                     ("rig", "run", "--rig", "udp://127.0.0.1:9", "--config"),
                                     ("identify", "--config"), ("iterate", "--config"),
                                     ("rig", "virtual", "--config"),
                                     ("dashboard", "--live", "virtual", "--port", "0",
                                      "--config")])
def test_binary_garbage_as_a_toml_is_one_line(tmp_path, command, cli_in_process):
    garbage = tmp_path / "garbage.toml"
    garbage.write_bytes(bytes(range(256)) * 4)  # not UTF-8 from its 129th byte
    out = tmp_path / "o"
    where = {"rig virtual": [], "dashboard": ["--runs", str(out)]}.get(
        " ".join(command[:2]) if command[0] == "rig" else command[0], ["--out", str(out)])
    p = cli_in_process(*command, str(garbage), *where)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: configuration file "), p.stderr
    assert "is not UTF-8 text (byte 0x80 at offset 128)" in lines[0]
    assert not out.exists()


def test_a_run_too_large_for_the_memory_is_refused_before_allocating(tmp_path, cli_in_process):
    # a 1 GHz current loop: a million sub-steps a control step, about 2 TB of noise draws
    cfg = tmp_path / "fast.toml"
    cfg.write_text("[drive]\ncurrent_loop_hz = 1e9\n")
    p = cli_in_process("run", "--config", str(cfg), "--duration", "5", "--out",
                       str(tmp_path / "o"))
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "drive.current_loop_hz = 1e+09 needs about" in lines[0]
    assert not (tmp_path / "o").exists()
