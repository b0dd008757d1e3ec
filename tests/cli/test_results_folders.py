"""Result folders: checked before the work, locked, replaced whole, safe against signals."""

from __future__ import annotations

import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

import cli_call
from shaketable.errors import ConfigError
from shaketable.output import folders
from shaketable.output.folders import ResultFolder

RUN_FAST = ("--duration", "2", "--no-plot")


def _cli(*args: str) -> subprocess.CompletedProcess:
    """The real entry point, in a process of its own (the lock names the holder's pid)."""
    return subprocess.run([sys.executable, "-m", "shaketable.cli.main", *args],
                          capture_output=True, text=True, timeout=300)


def _names(folder: Path) -> list[str]:
    """The files of a results folder besides the marker that says this tool wrote it."""
    assert (folder / folders.MARKER).is_file()
    return sorted(p.name for p in folder.iterdir() if p.name != folders.MARKER)


def _one_error_line(p, code: int = 2) -> str:
    assert p.returncode == code, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), p.stderr
    assert "Traceback" not in p.stderr
    return lines[0]


# ---------------------------------------------------------------------------------------------
# checked before the work


def test_run_out_naming_a_file_or_a_path_below_a_file(tmp_path, cli_in_process):
    f = tmp_path / "notes.txt"
    f.write_text("mine\n")
    line = _one_error_line(cli_in_process("run", "--out", str(f)))
    assert str(f) in line and "is a file" in line and "--out" in line
    line = _one_error_line(cli_in_process("run", "--out", str(f / "sub")))
    assert str(f) in line and "cannot be made" in line
    assert f.read_text() == "mine\n"


@pytest.mark.skipif(not Path("/sys").is_dir(), reason="needs Linux's /sys, never writable")
def test_run_out_in_an_unwritable_place(cli_in_process):
    line = _one_error_line(cli_in_process("run", "--out", "/sys/shaketable-results"))
    assert "/sys/shaketable-results" in line and "cannot be written" in line


def test_run_out_holding_foreign_files_is_not_replaced(tmp_path, cli_in_process):
    out = tmp_path / "thesis"
    out.mkdir()
    (out / "chapter1.tex").write_text("precious\n")
    line = _one_error_line(cli_in_process("run", "--out", str(out)))
    assert "chapter1.tex" in line and "not a folder shaketable wrote" in line
    assert (out / "chapter1.tex").read_text() == "precious\n"


def test_compare_out_naming_a_file(tmp_path, cli_in_process):
    f = tmp_path / "report"
    f.write_text("")
    line = _one_error_line(cli_in_process("compare", "--out", str(f), "--seeds", "1"))
    assert str(f) in line and "is a file" in line


def test_vision_measure_out_naming_a_folder(tmp_path, cli_in_process):
    video = tmp_path / "v.avi"
    video.write_bytes(b"not read: the --out check comes first")
    line = _one_error_line(cli_in_process("vision", "measure", str(video), "--mark-size-mm",
                                          "40", "30", "--out", str(tmp_path)))
    assert str(tmp_path) in line and "is a folder" in line and "--out" in line


@pytest.mark.parametrize("seed", ["-1", str(2**70), str(2**63)])
def test_seed_out_of_range(tmp_path, seed, cli_in_process):
    line = _one_error_line(cli_in_process("run", "--seed", seed, "--out", str(tmp_path / "r")))
    assert seed in line and "2**63 - 1" in line
    assert not (tmp_path / "r").exists()


def test_largest_seed_is_accepted(tmp_path):
    from shaketable.params import SEED_MAX, require_seed

    require_seed("--seed", SEED_MAX)
    require_seed("--seed", 0)
    with pytest.raises(ConfigError):
        require_seed("--seed", SEED_MAX + 1)


# ---------------------------------------------------------------------------------------------
# compare --records


def test_compare_records_folder_without_the_papers_files(tmp_path, cli_in_process):
    empty = tmp_path / "motions"
    empty.mkdir()
    line = _one_error_line(cli_in_process("compare", "--records", str(empty), "--out",
                                str(tmp_path / "c")))
    assert "RSN1106_KOBE_KJM000.AT2" in line and "RSN558_CHALFANT.A_A-ZAK270.AT2" in line
    assert str(empty) in line
    # One of the two present: only the other is named.
    (empty / "RSN1106_KOBE_KJM000.AT2").write_text("")
    line = _one_error_line(cli_in_process("compare", "--records", str(empty), "--out",
                                str(tmp_path / "c")))
    assert "RSN558_CHALFANT" in line and "KOBE" not in line
    assert not (tmp_path / "c").exists()


def test_compare_without_records_says_so_on_stderr(tmp_path, monkeypatch, capsys):
    """Without --records the built-in stand-ins are used, and stderr says so before the runs."""
    import shaketable.cli.compare as compare_cli

    seen: dict = {}

    def fake_run(sc, records, *args):
        seen["records"] = records
        raise KeyboardInterrupt  # stop here: the runs themselves are not this test's subject

    monkeypatch.setattr(compare_cli, "_run", fake_run)
    from shaketable.cli.main import main

    with pytest.raises(SystemExit) as exc:
        main(["compare", "--out", str(tmp_path / "c")])
    assert exc.value.code == 130 and seen["records"] is None
    err = capsys.readouterr().err
    assert err.startswith("warning: no --records folder given") and "RSN558_CHALFANT" in err
    assert not (tmp_path / "c").exists() and not list(tmp_path.iterdir())


# ---------------------------------------------------------------------------------------------
# names, lock, replacement


def test_default_folder_names_tell_runs_apart():
    from shaketable.cli.run import default_out_dir

    base = default_out_dir("kobe", "pid", "none", False, 0)
    assert base == Path("runs/kobe-pid-none-s0")  # the README's name, unchanged
    variants = {
        default_out_dir("kobe", "pid", "none", False, 0, duration=10),
        default_out_dir("kobe", "pid", "none", False, 0, duration=20),
        default_out_dir("kobe", "pid", "none", False, 0, scale=0.1),
        default_out_dir("kobe", "pid", "none", False, 0, time_scale=4),
        default_out_dir("kobe", "pid", "none", False, 0, start=5),
        default_out_dir("kobe", "pid", "none", False, 0, camera="rendered"),
        default_out_dir("kobe", "pid", "none", False, 0, config=Path("weak.toml")),
        default_out_dir("kobe", "pid", "none", False, 0, load_feedback="filter"),
        default_out_dir("kobe", "pid", "none", False, 0, load_feedback="dob"),
    }
    assert len(variants) == 9 and base not in variants
    # the default load feedback keeps the README's name
    assert default_out_dir("kobe", "pid", "none", False, 0, load_feedback="none") == base


@pytest.mark.slow
def test_second_run_replaces_the_folder_whole(tmp_path, cli_in_process):
    out = tmp_path / "r"
    first = cli_in_process("run", "--duration", "2", "--out", str(out))
    assert first.returncode == 0, first.stderr
    assert (out / "tracking.png").is_file()
    second = cli_in_process("run", *RUN_FAST, "--seed", "1", "--out", str(out))
    assert second.returncode == 0, second.stderr
    assert _names(out) == ["config.toml", "metrics.json", "signals.h5"]
    assert json.loads((out / "metrics.json").read_text())["seed"] == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]  # no lock, no temporary left


@pytest.mark.slow
def test_folder_in_use_is_refused_at_once(tmp_path):
    out = tmp_path / "r"
    with ResultFolder(out):
        line = _one_error_line(_cli("run", *RUN_FAST, "--out", str(out)))
    assert f"in use by another shaketable run (pid {os.getpid()})" in line
    assert str(out) in line and "--out" in line
    assert not out.exists()


def test_lock_is_exclusive_in_one_process_too(tmp_path):
    with ResultFolder(tmp_path / "r"), pytest.raises(folders.FolderInUseError):
        ResultFolder(tmp_path / "r").__enter__()
    with ResultFolder(tmp_path / "r"):  # released
        pass


@pytest.mark.parametrize("exchange", [True, False])
def test_write_replaces_whole_with_and_without_the_atomic_exchange(tmp_path, monkeypatch,
                                                                    exchange):
    if not exchange:
        monkeypatch.setattr(folders, "_exchange", lambda a, b: False)
    out = tmp_path / "r"
    with ResultFolder(out) as f:
        f.write(lambda d: (d / "a.txt").write_text("1"))
    with ResultFolder(out) as f:
        f.write(lambda d: (d / "b.txt").write_text("2"))
    assert _names(out) == ["b.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


def test_a_failed_write_leaves_the_previous_folder(tmp_path):
    out = tmp_path / "r"
    with ResultFolder(out) as f:
        f.write(lambda d: (d / "a.txt").write_text("1"))

    def broken(d: Path) -> None:
        (d / "half.txt").write_text("half")
        raise OSError("disk full")

    with ResultFolder(out) as f, pytest.raises(OSError, match="disk full"):
        f.write(broken)
    assert _names(out) == ["a.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


def test_next_run_repairs_what_a_crash_left(tmp_path):
    out = tmp_path / "r"
    # A crash between the two renames of the fallback: the previous folder is aside.
    aside = tmp_path / ".r.old-999999"
    aside.mkdir()
    (aside / "metrics.json").write_text("{}")
    (tmp_path / ".r.tmp-999998").mkdir()
    (tmp_path / ".r.b.tmp-1").mkdir()  # another folder's name: not touched
    with ResultFolder(out):
        assert (out / "metrics.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".r.b.tmp-1", "r"]


@pytest.mark.slow
def test_repeat_command_quotes_paths_and_repeats_the_run(tmp_path, monkeypatch,
                                                         cli_in_process):
    records = tmp_path / "my records"
    records.mkdir()
    t = np.arange(0, 6, 0.01)
    a_g = 0.05 * np.sin(2 * np.pi * 1.0 * t) * np.clip(t, 0, 1) * np.clip(6 - t, 0, 1)
    (records / "sine quake.txt").write_text("".join(f"{ti:.2f} {ai:.6f}\n"
                                                    for ti, ai in zip(t, a_g, strict=True)))
    monkeypatch.chdir(tmp_path)
    first = cli_in_process("run", "--motion", "my records/sine quake.txt", "--no-plot",
                           "--json", "--out", "out dir")
    assert first.returncode == 0, first.stderr
    toml = (tmp_path / "out dir" / "config.toml").read_text().splitlines()
    command = shlex.split(toml[1].lstrip("# "))
    assert command[:2] == ["shaketable", "run"]
    assert command[command.index("--motion") + 1] == str(records / "sine quake.txt")
    assert command[command.index("--config") + 1] == str(tmp_path / "out dir" / "config.toml")
    # Run it from elsewhere, into another folder: the same result.
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    again = cli_in_process(*command[1:], "--no-plot", "--json", "--out", "again")
    assert again.returncode == 0, again.stderr
    assert (json.loads(again.stdout)["rmse_velocity_mm_s"]
            == json.loads(first.stdout)["rmse_velocity_mm_s"])


# ---------------------------------------------------------------------------------------------
# signals at every moment: the process stops at a named point (folders.test_pause) and is
# signalled there, so each case is hit exactly, whatever the machine's speed.


def _start_paused(point: str, args: list[str], tmp_path: Path, sigint: bool = False
                  ) -> subprocess.Popen:
    markers = tmp_path / "markers"
    markers.mkdir(exist_ok=True)
    env = {**os.environ, "SHAKETABLE_TEST_PAUSE": point,
           "SHAKETABLE_TEST_PAUSE_DIR": str(markers)}
    p = subprocess.Popen(
        [sys.executable, "-m", "shaketable.cli.main", "run", *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        # A shell's background job may inherit an ignored SIGINT; the test needs it live.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL) if sigint else None)
    marker = markers / point
    deadline = time.monotonic() + 240.0  # a guard against a hung child, not a measurement
    while not marker.exists():
        if p.poll() is not None:
            _, err = p.communicate()
            pytest.fail(f"exited ({p.returncode}) before reaching {point!r}: {err}")
        if time.monotonic() > deadline:
            p.kill()
            pytest.fail(f"never reached {point!r}")
        time.sleep(0.02)
    p.send_signal(signal.SIGINT if sigint else signal.SIGTERM)
    return p


@pytest.fixture(scope="module")
def previous_folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("previous") / "r"
    p = cli_call.cli_in_process("run", *RUN_FAST, "--seed", "7", "--out", str(out))
    assert p.returncode == 0, p.stderr
    return out


def _previous_run(out: Path, previous: Path) -> dict:
    # A copy of one real run: each case needs only a complete previous folder to protect.
    shutil.copytree(previous, out)
    return json.loads((out / "metrics.json").read_text())


@pytest.mark.parametrize(("point", "sigint"), [("signals", False), ("metrics", True),
                                              ("plot", False), ("commit", False)])
@pytest.mark.slow
def test_signal_during_the_write_leaves_the_previous_folder(tmp_path, point, sigint,
                                                           previous_folder):
    out = tmp_path / "r"
    before = _previous_run(out, previous_folder)
    p = _start_paused(point, ["--duration", "2", "--seed", "8", "--out", str(out)], tmp_path,
                      sigint)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "Exception ignored" not in err and "Traceback" not in err
    assert err.strip().splitlines()[-1] == (
        f"error: interrupted while writing {out}: the previous results there are unchanged")
    assert json.loads((out / "metrics.json").read_text()) == before
    assert not (out / "tracking.png").exists()
    with h5py.File(out / "signals.h5") as h5:
        assert h5["x_m"].shape == (before["steps"],)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["markers", "r"]


@pytest.mark.slow
def test_signal_during_the_first_write_leaves_nothing(tmp_path):
    out = tmp_path / "r"
    p = _start_paused("signals", ["--duration", "2", "--no-plot", "--out", str(out)], tmp_path)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert f"interrupted while writing {out}: nothing was written there" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["markers"]


@pytest.mark.slow
def test_signal_just_after_the_move_keeps_the_complete_new_folder(tmp_path, previous_folder):
    out = tmp_path / "r"
    _previous_run(out, previous_folder)
    p = _start_paused("moved", ["--duration", "2", "--seed", "8", "--out", str(out)],
                      tmp_path)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "interrupted after the results were complete" in err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["seed"] == 8 and metrics["partial"] is False
    assert (out / "tracking.png").is_file()


@pytest.mark.parametrize("sigint", [False, True])
@pytest.mark.slow
def test_signal_in_the_loop_keeps_partial_results(tmp_path, sigint):
    """SIGTERM like SIGINT mid-run: the folder is written, says partial, the exit code is 130."""
    out = tmp_path / "r"
    p = _start_paused("loop", ["--estimator", "ukf", "--no-plot", "--out", str(out)],
                      tmp_path, sigint)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "partial results kept" in err and "Traceback" not in err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["partial"] is True and 0 < metrics["steps"] < metrics["steps_planned"]
    with h5py.File(out / "signals.h5") as h5:
        assert h5["x_m"].shape == (metrics["steps"],)
        assert bool(h5.attrs["partial"]) is True


def test_a_symlinked_results_folder_is_followed(tmp_path):
    real = tmp_path / "real"
    with ResultFolder(real) as f:
        f.write(lambda d: (d / "a.txt").write_text("1"))
    link = tmp_path / "link"
    link.symlink_to(real)
    with ResultFolder(link) as f:
        f.write(lambda d: (d / "b.txt").write_text("2"))
    assert link.is_symlink() and _names(real) == ["b.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "real"]


# ---------------------------------------------------------------------------------------------
# a folder is ours by its content, and it must be renamable


def test_a_folder_of_the_users_own_run_files_is_not_replaced(tmp_path, cli_in_process):
    # the names of a run's files, but not written by shaketable: no marker
    out = tmp_path / "mine"
    out.mkdir()
    (out / "config.toml").write_text("# my own settings\n")
    (out / "metrics.json").write_text('{"mine": true}\n')
    line = _one_error_line(cli_in_process("run", *RUN_FAST, "--out", str(out)))
    assert "no .shaketable marker" in line and str(out) in line and "--out" in line
    assert (out / "config.toml").read_text() == "# my own settings\n"
    assert (out / "metrics.json").read_text() == '{"mine": true}\n'


def test_the_marker_is_written_and_an_empty_folder_accepted(tmp_path):
    out = tmp_path / "r"
    out.mkdir()
    with ResultFolder(out, known=frozenset({"a.txt"})) as f:
        f.write(lambda d: (d / "a.txt").write_text("1"))
    assert folders.is_results_folder(out) and _names(out) == ["a.txt"]
    (out / folders.MARKER).write_text("something else\n")  # content, not the name, counts
    with pytest.raises(ConfigError, match=r"no \.shaketable marker"):
        ResultFolder(out, known=frozenset({"a.txt"}))


def test_a_folder_that_cannot_be_renamed_is_refused_before_the_work(tmp_path, monkeypatch):
    out = tmp_path / "r"
    with ResultFolder(out) as f:
        f.write(lambda d: (d / "a.txt").write_text("1"))
    real_rename = os.rename

    def busy(src, dst):  # what a mount point gives
        if Path(src) == out:
            raise OSError(16, "Device or resource busy")
        real_rename(src, dst)

    monkeypatch.setattr(folders.os, "rename", busy)
    with pytest.raises(ConfigError, match=r"cannot be renamed \(Device or resource busy"), \
            ResultFolder(out):
        pytest.fail("entered")
    monkeypatch.undo()
    assert _names(out) == ["a.txt"] and sorted(p.name for p in tmp_path.iterdir()) == ["r"]


def test_an_immutable_folder_is_refused_before_the_run(tmp_path, cli_in_process):
    out = tmp_path / "r"
    with ResultFolder(out) as f:
        f.write(lambda d: (d / "metrics.json").write_text("{}"))
    if subprocess.run(["chattr", "+i", str(out)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i is not available here (needs root and ext4/xfs/btrfs)")
    try:
        line = _one_error_line(cli_in_process("run", *RUN_FAST, "--out", str(out)))
    finally:
        subprocess.run(["chattr", "-i", str(out)], check=True)
    assert "cannot be renamed" in line and str(out) in line
    assert (out / "metrics.json").read_text() == "{}"


@pytest.mark.parametrize("sigint", [False, True])
@pytest.mark.slow
def test_signal_while_the_command_starts_is_one_line_and_exit_130(tmp_path, sigint):
    # before the sub-commands (NumPy, Numba, the kernels' cache) are imported: SIGTERM was a
    # bare exit 143 there, SIGINT a KeyboardInterrupt traceback
    out = tmp_path / "r"
    p = _start_paused("startup", ["--duration", "2", "--no-plot", "--out", str(out)], tmp_path,
                      sigint)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert err.strip().splitlines() == ["error: interrupted while starting, before any work"]
    assert not out.exists()
