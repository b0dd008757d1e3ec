"""`shaketable dashboard` input errors: one line, exit 2, no traceback."""

import socket
import subprocess

import pytest
from dashproc import CLI


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, "dashboard", *args], capture_output=True, text=True,
                          timeout=60)


@pytest.mark.slow
def test_port_in_use(tmp_path):
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(1)
    port = s.getsockname()[1]
    try:
        p = _run("--port", str(port), "--runs", str(tmp_path))
    finally:
        s.close()
    assert p.returncode == 2
    assert p.stderr.startswith(f"error: --port {port}: 127.0.0.1:{port} is in use")
    assert "--port 0" in p.stderr and len(p.stderr.strip().splitlines()) == 1


def test_runs_folder_missing_is_created_as_the_help_says(tmp_path):
    runs = tmp_path / "new" / "runs"
    assert "created if missing" in " ".join(_run("--help").stdout.split())
    proc = subprocess.Popen([*CLI, "dashboard", "--port", "0", "--runs", str(runs)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()  # written once the page is served
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    assert line.startswith("dashboard on http://127.0.0.1:"), proc.stderr.read()
    assert runs.is_dir() and not any(runs.iterdir())


def test_runs_folder_that_is_a_file(tmp_path):
    f = tmp_path / "runs"
    f.write_text("")
    p = _run("--runs", str(f))
    assert p.returncode == 2 and p.stderr.startswith(f"error: --runs {f}: a file, not a folder")
    assert "Traceback" not in p.stderr


def test_a_mistake_leaves_no_runs_folder(tmp_path):
    p = _run("--runs", str(tmp_path / "runs"), "--live", "warp")
    assert p.returncode == 2 and not (tmp_path / "runs").exists()


@pytest.mark.slow
def test_bad_live_source(tmp_path):
    p = _run("--runs", str(tmp_path), "--live", "warp")
    assert p.returncode == 2 and p.stderr.startswith("error: --live 'warp'")
