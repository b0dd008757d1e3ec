"""`shaketable dashboard` input errors: one line, exit 2, no traceback."""

import socket
import subprocess

from dashproc import CLI


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, "dashboard", *args], capture_output=True, text=True,
                          timeout=60)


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


def test_runs_folder_missing(tmp_path):
    p = _run("--runs", str(tmp_path / "nope"))
    assert p.returncode == 2
    assert p.stderr.startswith(f"error: --runs {tmp_path / 'nope'}: no such folder")
    assert "mkdir" in p.stderr and "Traceback" not in p.stderr


def test_bad_live_source(tmp_path):
    p = _run("--runs", str(tmp_path), "--live", "warp")
    assert p.returncode == 2 and p.stderr.startswith("error: --live 'warp'")
