"""The vision commands' files: checked by content before the work, written under a temporary
name and moved into place whole, sizes checked against the machine, the right option blamed."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from shaketable.errors import ConfigError
from shaketable.output import folders
from shaketable.service.folder import check_file

MARK = ("--mark-size-mm", "40", "30")


def _one_error_line(p, *words: str) -> str:
    assert p.returncode == 2, p.stderr
    assert p.stderr.count("\n") == 1 and p.stderr.startswith("error: "), p.stderr
    for w in words:
        assert w in p.stderr, p.stderr
    return p.stderr


@pytest.fixture(scope="module")
def video(tmp_path_factory) -> Path:
    from shaketable.cli.main import main

    v = tmp_path_factory.mktemp("vision") / "v.avi"
    main(["vision", "render", "--out", str(v), "--duration", "0.4", "--seed", "1"])
    return v


def test_render_of_a_history_beyond_the_memory_is_refused_before_allocating(
        tmp_path, cli_in_process):
    # 1e7 s at 1 kHz is 1e10 samples, 75 GiB an array
    out = tmp_path / "long.avi"
    _one_error_line(cli_in_process("vision", "render", "--out", str(out), "--duration", "1e7",
                                   "--fps", "1"), "--duration 1e+07", "GiB")
    assert not out.exists()


@pytest.mark.parametrize("args, words", [
    (("--amplitude-mm", "1e308"), ("beyond any frame", "--amplitude-mm")),
    (("--amplitude-mm", "1e9"), ("beyond the 640 px frame", "--amplitude-mm")),
    (("--mark-size-mm", "1e9", "30"), ("1e+09 mm mark", "--mark-size-mm")),
    (("--mark-size-mm", "40", "1e9"), ("px tall", "--mark-size-mm")),
    (("--amplitude-mm", "90"), ("beyond the 640 px frame", "--mm-per-px")),
])
def test_render_of_a_mark_leaving_the_frame_is_refused_before_the_work(
        tmp_path, cli_in_process, args, words):
    out = tmp_path / "v.avi"
    _one_error_line(cli_in_process("vision", "render", "--out", str(out), "--duration", "0.3",
                                   *args), *words)
    assert not out.exists() and not list(tmp_path.iterdir())


def test_render_never_writes_over_an_existing_video(tmp_path, video, cli_in_process):
    out = tmp_path / "recording.avi"
    out.write_bytes(b"the user's own recording")
    _one_error_line(cli_in_process("vision", "render", "--out", str(out), "--duration", "0.3"),
                    str(out), "exists", "--out")
    assert out.read_bytes() == b"the user's own recording"


def test_render_checks_extension_and_truth_before_the_work(tmp_path, cli_in_process):
    _one_error_line(cli_in_process("vision", "render", "--out", str(tmp_path / "v.gif")),
                    "'.gif'", ".avi", "--out")
    same = tmp_path / "v.avi"
    _one_error_line(cli_in_process("vision", "render", "--out", str(same), "--truth",
                                   str(same)), "--truth", "also --out")
    notes = tmp_path / "notes.csv"
    notes.write_text("mine\n")
    _one_error_line(cli_in_process("vision", "render", "--out", str(same), "--truth",
                                   str(notes)), "--truth", str(notes))
    assert notes.read_text() == "mine\n" and not same.exists()


def test_render_writes_video_and_truth_whole(tmp_path, cli_in_process):
    out, truth = tmp_path / "v.avi", tmp_path / "truth.csv"
    truth.write_text("time_s,x_mm\n0,0\n")  # a previous truth file of this command: replaced
    p = cli_in_process("vision", "render", "--out", str(out), "--duration", "0.3",
                       "--truth", str(truth))
    assert p.returncode == 0, p.stderr
    assert out.stat().st_size > 0 and len(truth.read_text().splitlines()) == 1 + 9
    assert sorted(os.listdir(tmp_path)) == ["truth.csv", "v.avi"]  # no temporary left


def test_measure_out_replaces_its_own_csv_only(tmp_path, video, cli_in_process):
    mine = tmp_path / "results.csv"
    mine.write_text("name,score\nalice,3\n")
    _one_error_line(cli_in_process("vision", "measure", str(video), *MARK, "--out", str(mine)),
                    str(mine), "--out")
    assert mine.read_text() == "name,score\nalice,3\n"
    out = tmp_path / "measured.csv"
    for _ in range(2):  # the second run replaces the first one's table
        p = cli_in_process("vision", "measure", str(video), *MARK, "--out", str(out))
        assert p.returncode == 0, p.stderr
    assert out.read_text().splitlines()[0] == "time_s,x_mm,y_mm,valid"
    assert sorted(os.listdir(tmp_path)) == ["measured.csv", "results.csv"]


@pytest.mark.parametrize("fps", ["0", "-30", "nan", "inf"])
def test_measure_fps_blames_fps_with_the_expectation(video, fps, cli_in_process):
    _one_error_line(cli_in_process("vision", "measure", str(video), *MARK, "--fps", fps),
                    "--fps", "> 0")


def test_a_file_that_cannot_be_renamed_is_refused_before_the_work(tmp_path, monkeypatch):
    # What an immutable file or another user's in a sticky folder gives; root passes both, so
    # the rename's refusal is imitated.
    out = tmp_path / "measured.csv"
    out.write_text("time_s,x_mm,y_mm,valid\n")
    real_rename = os.rename

    def rename(a, b):
        if Path(a) == out:
            raise PermissionError(1, "Operation not permitted")
        return real_rename(a, b)

    monkeypatch.setattr(folders.os, "rename", rename)
    with pytest.raises(ConfigError, match=r"cannot be renamed.*Operation not permitted"):
        check_file(out, "--out", "m.csv", header="time_s,x_mm,y_mm,valid")
    assert out.read_text() == "time_s,x_mm,y_mm,valid\n"


def test_a_broken_video_gives_the_error_line_alone(tmp_path):
    # FFmpeg inside OpenCV would print "moov atom not found" before the error line
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(bytes(range(256)) * 20)
    env = {k: v for k, v in os.environ.items() if k != "OPENCV_FFMPEG_LOGLEVEL"}
    p = subprocess.run([sys.executable, "-m", "shaketable.cli.main", "vision", "measure",
                        str(junk), *MARK], capture_output=True, text=True, timeout=300, env=env)
    _one_error_line(p, "junk.mp4", "cannot be opened")


def test_render_crop_beyond_the_record_is_refused(tmp_path, cli_in_process):
    # Kobe is 40.96 s long: a longer crop was the whole record without a word
    out = tmp_path / "kobe.avi"
    _one_error_line(cli_in_process("vision", "render", "--out", str(out), "--motion", "kobe",
                                   "--duration", "1e7"), "--duration 1e+07", "40.9")
    assert not out.exists()


def test_a_frame_rate_ffmpeg_refuses_is_one_line_naming_the_file(tmp_path):
    # OpenCV's own "[ERROR:0@...] Failed to initialize VideoWriter" lines came first, and the
    # message named the temporary file
    out = tmp_path / "slow.avi"
    p = subprocess.run([sys.executable, "-m", "shaketable.cli.main", "vision", "render",
                        "--out", str(out), "--fps", "1e-9", "--duration", "1"],
                       capture_output=True, text=True, timeout=300,
                       env={k: v for k, v in os.environ.items() if not k.startswith("OPENCV")})
    _one_error_line(p, f"'{out}'", "1e-09 fps", "--fps")
    assert os.listdir(tmp_path) == []
