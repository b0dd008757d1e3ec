"""`identify --rig` and `iterate --rig` against `rig virtual --lockstep`: the twin's results.

Each run on the rig is one armed session of `rig run`'s loop; in lock step, with the noise of
each pass's seed asked for in the HELLO, identify's response and every pass of iterate are the
twin's to 1e-9. A rig that goes silent in the middle of a level leaves the passes done, the
folder marked partial, exit 3.
"""

from __future__ import annotations

import json
import subprocess

import h5py
import numpy as np
import pytest
from rigproc import CLI, virtual_rig

from cli_call import CliResult, cli_in_process

RIG = ("--lockstep", "--twin", "ideal", "--seed", "3")
IDENTIFY = ("--duration", "10", "--seed", "3", "--no-plot", "--json")
ITERATE = ("--motion", "kobe", "--duration", "3", "--levels", "0.5,1.0", "--iterations", "1",
           "--no-stop", "--seed", "3", "--no-plot", "--json")
PASS_FIGURES = ("nrmse_acceleration_pct", "rmse_acceleration_m_s2", "psa_within_10pct",
                "pga_ratio")


def _cli(*args: str) -> tuple[CliResult, dict]:
    """The command in this process (the kernels load once for the module's commands); the
    entry point's own case is test_iterate_on_a_rig_without_an_operator_needs_yes (no
    terminal on its standard input)."""
    p = cli_in_process(*args)
    return p, (json.loads(p.stdout) if p.stdout.strip().startswith("{") else {})


@pytest.fixture(scope="module")
def twin_frf(tmp_path_factory):
    out = tmp_path_factory.mktemp("identify-twin")
    p, got = _cli("identify", "--twin", "ideal", *IDENTIFY, "--out", str(out))
    assert p.returncode == 0, p.stderr
    return out / "frf.h5", got


@pytest.mark.slow
def test_identify_on_the_rig_is_the_twins_identification(tmp_path, twin_frf):
    frf_twin, want = twin_frf
    with virtual_rig(*RIG) as port:
        p, got = _cli("identify", "--rig", f"udp://127.0.0.1:{port}", *IDENTIFY,
                      "--out", str(tmp_path / "rig"))
    assert p.returncode == 0, p.stderr
    assert got["played_on"] == "rig" and got["rig"].startswith("virtual ideal s3")
    assert got["rig_runs"][0]["pretest"] == "pass"
    assert got["usable_band_hz"] == pytest.approx(want["usable_band_hz"], rel=1e-9)
    assert got["resonances_hz"] == pytest.approx(want["resonances_hz"], rel=1e-9)
    with h5py.File(frf_twin) as a, h5py.File(tmp_path / "rig" / "frf.h5") as b:
        for name in ("h_aa_re", "h_aa_im", "coherence_aa", "h_xx_re", "h_xx_im"):
            np.testing.assert_allclose(b[name][()], a[name][()], rtol=1e-9, atol=1e-12,
                                       err_msg=name)


@pytest.mark.slow
def test_iterate_on_the_rig_gives_the_twins_iterations(tmp_path, twin_frf):
    frf = str(twin_frf[0])
    p, want = _cli("iterate", "--twin", "ideal", *ITERATE, "--frf", frf,
                   "--out", str(tmp_path / "twin"))
    assert p.returncode == 0, p.stderr
    with virtual_rig(*RIG) as port:
        p, got = _cli("iterate", "--rig", f"udp://127.0.0.1:{port}", "--yes", *ITERATE,
                      "--frf", frf, "--out", str(tmp_path / "rig"))
        assert p.returncode == 0, p.stderr
        # the test: the best drive played on the rig it was iterated on
        played, test = _cli("rig", "run", "--rig", f"udp://127.0.0.1:{port}", "--drive",
                            got["best_drive"], "--json", "--no-plot", "--out",
                            str(tmp_path / "test"))
        assert played.returncode == 0, played.stderr
        assert test["motion"].startswith("kobe") and not test["partial"]
    # another rig (its WELCOME says another seed) is refused after the handshake, unarmed
    with virtual_rig("--lockstep", "--twin", "ideal", "--seed", "4") as port:
        other, _ = _cli("rig", "run", "--rig", f"udp://127.0.0.1:{port}", "--drive",
                        got["best_drive"], "--json", "--no-plot", "--out",
                        str(tmp_path / "other"))
    assert other.returncode == 2, other.stderr
    err = [ln for ln in other.stderr.splitlines() if ln.startswith("error:")]
    assert len(err) == 1 and "'virtual ideal s3" in err[0] and "'virtual ideal s4" in err[0]
    assert "--allow-drive-mismatch" in err[0] and "pretest" not in other.stderr
    assert not got["partial"] and got["levels_completed"] == [0.5, 1.0]
    assert len(got["iterations"]) == len(want["iterations"]) == 4
    # one armed run per pass, plus the target played as it is
    assert [r["seed"] for r in got["rig_runs"]] == [3, 3, 4, 5, 6]
    for a, b in zip(want["iterations"], got["iterations"], strict=True):
        assert (b["level"], b["pass"], b["seed"]) == (a["level"], a["pass"], a["seed"])
        for name in PASS_FIGURES:
            assert b[name] == pytest.approx(a[name], rel=1e-9, abs=1e-12), name
        with h5py.File(a["drive"]) as da, h5py.File(b["drive"]) as db:
            np.testing.assert_allclose(db["a_m_s2"][()], da["a_m_s2"][()], rtol=1e-9,
                                       atol=1e-12)
            assert db.attrs["played_on"] == "rig" and da.attrs["played_on"] == "twin"
    for name in PASS_FIGURES:
        assert got["baseline"][name] == pytest.approx(want["baseline"][name], rel=1e-9)


@pytest.mark.slow
def test_a_rig_silent_mid_level_leaves_the_completed_levels_partial_exit_3(tmp_path, twin_frf):
    # Sessions: 1 the target as it is, 2-3 level 0.5, 4-5 level 1.0; silent 1 s into 4.
    out = tmp_path / "rig"
    with virtual_rig(*RIG, "--stop-answering-after", "1", "--stop-answering-session",
                     "4") as port:
        p, got = _cli("iterate", "--rig", f"udp://127.0.0.1:{port}", "--yes", *ITERATE,
                      "--frf", str(twin_frf[0]), "--out", str(out))
    assert p.returncode == 3, p.stderr
    assert "iteration stopped" in p.stderr and "Traceback" not in p.stderr
    assert got["partial"] and got["levels_completed"] == [0.5]
    assert "rig_timeout" in got["stopped"]
    assert [(e["level"], e["pass"]) for e in got["iterations"]] == [(0.5, 0), (0.5, 1)]
    on_disk = json.loads((out / "iterate.json").read_text())
    assert on_disk["partial"] is True and on_disk["levels_completed"] == [0.5]
    assert sorted(f.name for f in out.glob("drive_*.h5")) == ["drive_L0.5_0.h5",
                                                              "drive_L0.5_1.h5"]
    assert got["best_drive"].endswith(("drive_L0.5_0.h5", "drive_L0.5_1.h5"))


@pytest.mark.slow
def test_iterate_on_a_rig_without_an_operator_needs_yes(tmp_path):
    p = subprocess.run([*CLI, "iterate", "--rig", "udp://127.0.0.1:9", "--duration", "1",
                        "--out", str(tmp_path / "r")], capture_output=True, text=True,
                       stdin=subprocess.DEVNULL, timeout=120)
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "--yes" in lines[0], p.stderr


def test_a_twin_option_with_a_rig_is_refused(tmp_path):
    p, _ = _cli("identify", "--rig", "udp://127.0.0.1:9", "--twin", "ideal",
                "--out", str(tmp_path / "r"))
    assert p.returncode == 2 and "--twin ideal: with --rig" in p.stderr, p.stderr


@pytest.mark.slow
def test_identify_on_a_rig_that_falls_silent_is_partial_exit_3(tmp_path):
    out = tmp_path / "rig"
    with virtual_rig(*RIG, "--stop-answering-after", "2") as port:
        p, got = _cli("identify", "--rig", f"udp://127.0.0.1:{port}", *IDENTIFY,
                      "--out", str(out))
    assert p.returncode == 3, p.stderr
    assert "identification stopped" in p.stderr and "Traceback" not in p.stderr
    on_disk = json.loads((out / "identify.json").read_text())
    assert on_disk["partial"] is True and "rig_timeout" in on_disk["stopped"]
    assert got == on_disk and not (out / "frf.h5").exists()
