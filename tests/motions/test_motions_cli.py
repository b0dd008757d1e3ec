"""``shaketable motions list`` and ``info``: text, JSON, and one-line errors with exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from shaketable.cli.main import app

SHARED = Path(__file__).parents[2] / ".." / "shared" / "motions"
runner = CliRunner()


def test_list_text() -> None:
    res = runner.invoke(app, ["motions", "list"])
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert lines[0].split()[:3] == ["name", "rsn", "earthquake"]
    kobe = next(ln for ln in lines if ln.startswith("kobe-nis000 "))
    assert "rsn1111-a" in kobe and "Nishi-Akashi" in kobe and "0.509" in kobe


def test_list_json_is_one_object() -> None:
    res = runner.invoke(app, ["motions", "list", "--json"])
    assert res.exit_code == 0
    data = json.loads(res.stdout)
    assert data["default"] == "kobe"
    assert len(data["records"]) == 44
    rec = next(r for r in data["records"] if r["rsn"] == 1111 and r["component_id"] == "a")
    assert rec["name"] == "kobe-nis000" and rec["npts"] == 4096


def test_info_kobe_json() -> None:
    res = runner.invoke(app, ["motions", "info", "kobe", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["name"] == "kobe-nis000"
    assert data["metadata"]["rsn"] == 1111
    assert data["record"]["points"] == 4096 and data["record"]["dt_s"] == 0.01
    proc = data["processed"]
    assert proc["pga_g"] == pytest.approx(0.515, abs=0.01)
    assert proc["rate_hz"] == 1000.0
    fit = data["fit"]
    assert fit["binding_limit"] == "velocity"
    assert fit["factor"] == pytest.approx(0.1 / proc["pgv_m_s"], rel=1e-6)
    assert fit["limits"]["stroke"] == pytest.approx(0.072)
    assert data["envelope"]["current_checked"] is True
    assert 0 < data["fit"]["peaks"]["current"] <= 10.0


@pytest.mark.shared_records
def test_info_shared_record_text() -> None:
    path = SHARED / "RSN558_CHALFANT.A_A-ZAK270.AT2"
    if not path.is_file():
        pytest.skip(f"shared record {path.name} not available (expected in {SHARED.resolve()})")
    res = runner.invoke(app, ["motions", "info", str(path)])
    assert res.exit_code == 0, res.output
    assert "7999 points at dt 0.005 s" in res.stdout
    assert "PGA 0.447 g" in res.stdout
    assert "binding: velocity" in res.stdout


def test_info_scale_that_fits() -> None:
    res = runner.invoke(app, ["motions", "info", "kobe", "--scale", "0.1", "--json"])
    assert res.exit_code == 0
    data = json.loads(res.stdout)
    assert data["scale"]["peaks"]["velocity"] < 0.1


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "shaketable.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


ERRORS = [
    (["motions", "info", "/nonexistent"], ["'/nonexistent' not found"]),
    (["motions", "info", "kobe", "--scale", "2"], ["velocity", "use a smaller --scale"]),
]


def _one_error_line(code: int, stdout: str, stderr: str, words: list[str]) -> None:
    assert code == 2
    assert stdout == ""
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("error: ")
    for w in words:
        assert w in lines[0]


@pytest.mark.parametrize(("args", "words"), ERRORS, ids=["missing-file", "scale-too-big"])
def test_errors_are_one_line_exit_2(args: list[str], words: list[str], cli_in_process) -> None:
    r = cli_in_process(*args)
    _one_error_line(r.returncode, r.stdout, r.stderr, words)


@pytest.mark.slow
def test_an_error_through_the_real_entry_point() -> None:
    """In a fresh interpreter, where stray import-time output would show."""
    args, words = ERRORS[0]
    proc = _cli(*args)
    _one_error_line(proc.returncode, proc.stdout, proc.stderr, words)
