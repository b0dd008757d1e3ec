"""`shaketable vision render` -> `shaketable vision measure` round trip, and the error path."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

import shaketable
from shaketable.cli.main import main
from shaketable.errors import VisionError
from shaketable.vision.render import ImagerParams
from shaketable.vision.video import (
    VideoReader,
    measure_video,
    read_displacement_csv,
    render_video,
)


def read_csv(path: Path) -> dict[str, np.ndarray]:
    header = path.read_text().splitlines()[0].split(",")
    data = np.genfromtxt(path, delimiter=",", skip_header=1)
    return {name: data[:, i] for i, name in enumerate(header)}


@pytest.fixture(scope="module")
def rendered(tmp_path_factory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("vision")
    video, truth = d / "sine.avi", d / "truth.csv"
    main(["vision", "render", "--out", str(video), "--motion", "sine", "--duration", "2",
          "--amplitude-mm", "30", "--frequency-hz", "1.5", "--seed", "3",
          "--truth", str(truth)])  # fmt: skip
    return video, truth


@pytest.mark.slow
def test_render_writes_a_lossless_video(rendered):
    video, _ = rendered
    reader = VideoReader(video)
    frames = list(reader)
    assert reader.fps == pytest.approx(30.0)
    assert len(frames) == 60 and frames[0].shape == (480, 640) and frames[0].dtype == np.uint8


@pytest.mark.parametrize(("method", "tol_mm"), [("subpixel", 0.02), ("paper", 0.16)])
def test_measure_recovers_the_rendered_displacement(rendered, tmp_path, capsys, method, tol_mm):
    video, truth = rendered
    out = tmp_path / "m.csv"
    capsys.readouterr()
    main(["vision", "measure", str(video), "--mark-size-mm", "40", "30", "--method", method,
          "--out", str(out), "--json"])  # fmt: skip
    stdout = capsys.readouterr().out
    summary = json.loads(stdout)  # exactly one JSON object, nothing else on stdout
    assert stdout.count("\n") == 1
    assert summary["frames"] == 60 and summary["valid_frames"] == 60
    assert summary["fps"] == pytest.approx(30.0) and summary["method"] == method
    assert summary["mm_per_px"] == pytest.approx(0.3125, rel=0.005)
    m, tr = read_csv(out), read_csv(truth)
    assert list(m) == ["time_s", "x_mm", "y_mm", "valid"]
    assert np.all(m["valid"] == 1)
    # x is relative to the first valid frame's centre
    err = m["x_mm"] - (tr["x_mm"] - tr["x_mm"][0])
    assert np.sqrt(np.mean(err**2)) < tol_mm
    assert np.abs(m["y_mm"]).max() < 2 * tol_mm
    assert np.ptp(m["x_mm"]) > 50.0  # the motion really was measured


def test_invalid_frames_are_nan_in_the_csv(tmp_path):
    t = np.arange(0.0, 1.0, 1e-3)
    x = np.where(t < 0.5, 0.0, 0.09)  # the mark leaves the view half-way
    video = tmp_path / "leave.avi"
    render_video(video, t, x, ImagerParams(), np.random.default_rng(0))
    vm = measure_video(video, 40.0, 30.0)
    assert vm.valid[:10].all() and not vm.valid[-10:].any()
    assert np.isnan(vm.x_mm[-1])
    assert "mark cut by the image border" in vm.reason_counts()


def test_displacement_csv_input(tmp_path, capsys):
    disp = tmp_path / "disp.csv"
    t = np.arange(0.0, 1.0, 0.002)
    disp.write_text("time_s,x_mm\n" + "\n".join(f"{a},{10 * a}" for a in t) + "\n")
    video = tmp_path / "ramp.avi"
    capsys.readouterr()
    main(["vision", "render", "--out", str(video), "--displacement", str(disp), "--json"])
    info = json.loads(capsys.readouterr().out)
    # exposures centred at 0.004 + k/30 s must end by 0.998 s: k = 0..29
    assert info["codec"] == "FFV1" and info["frames"] == 30
    assert info["x_mm_max"] == pytest.approx(10 * (0.004 + 29 / 30), abs=1e-6)


def run_cli(*args: str) -> subprocess.CompletedProcess:
    src = str(Path(shaketable.__file__).resolve().parents[1])
    env = dict(os.environ, PYTHONPATH=src + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "shaketable.cli.main", *args], env=env,
                          capture_output=True, text=True, timeout=120)  # fmt: skip


@pytest.mark.slow
def test_cli_errors_exit_2_with_one_line(tmp_path):
    bogus = tmp_path / "not_a_video.avi"
    bogus.write_text("hello")
    missing = tmp_path / "missing.avi"
    r = run_cli("vision", "measure", str(bogus), "--mark-size-mm", "40", "30")
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "not_a_video" in lines[0]
    assert r.stdout == ""
    with pytest.raises(SystemExit) as exc:
        main(["vision", "measure", str(missing), "--mark-size-mm", "40", "30"])
    assert exc.value.code == 2


def test_library_errors_are_vision_errors(tmp_path):
    blank = tmp_path / "blank.avi"
    w = cv2.VideoWriter(str(blank), cv2.VideoWriter_fourcc(*"FFV1"), 30.0, (320, 240), False)
    for _ in range(5):
        w.write(np.full((240, 320), 200, np.uint8))
    w.release()
    with pytest.raises(VisionError, match="no complete mark"):
        measure_video(blank, 40.0, 30.0)
    with pytest.raises(VisionError, match="extension"):
        render_video(tmp_path / "x.gif", np.arange(3.0), np.zeros(3), ImagerParams(),
                     np.random.default_rng(0))  # fmt: skip
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x\n0,0\n1,1\n")
    with pytest.raises(VisionError, match="header"):
        read_displacement_csv(bad)


def test_lossy_mp4_video_is_still_measured(tmp_path):
    # a stand-in for real footage: mp4v's block artefacts ring around the mark's edges
    t = np.arange(0.0, 1.5, 1e-3)
    x = 0.03 * np.sin(2 * np.pi * 1.1 * t)
    video = tmp_path / "lossy.mp4"
    rv = render_video(video, t, x, ImagerParams(), np.random.default_rng(5))
    assert rv.codec == "mp4v"
    vm = measure_video(video, 40.0, 30.0)
    assert vm.valid.mean() > 0.95
    err = vm.x_mm - (rv.x_true_m - rv.x_true_m[0]) * 1e3
    assert np.sqrt(np.nanmean(err**2)) < 0.03
