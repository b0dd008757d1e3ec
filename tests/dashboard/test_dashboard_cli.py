"""`shaketable dashboard` input errors: one line, exit 2, no traceback (in-process; the real
entry point in a subprocess for the port in use and the served page)."""

import json
import socket
import subprocess

import pytest
from dashproc import CLI


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, "dashboard", *args], capture_output=True, text=True,
                          timeout=300)  # a guard against a hung command, not a measurement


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


@pytest.mark.slow
def test_runs_folder_missing_is_created_as_the_help_says(tmp_path, cli_in_process):
    runs = tmp_path / "new" / "runs"
    assert "created if missing" in " ".join(cli_in_process("dashboard", "--help").stdout.split())
    proc = subprocess.Popen([*CLI, "dashboard", "--port", "0", "--runs", str(runs)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()  # written once the page is served
    finally:
        proc.terminate()
        proc.wait(timeout=120)
    assert line.startswith("dashboard on http://127.0.0.1:"), proc.stderr.read()
    assert runs.is_dir() and not any(runs.iterdir())


def test_runs_folder_that_is_a_file(tmp_path, cli_in_process):
    f = tmp_path / "runs"
    f.write_text("")
    p = cli_in_process("dashboard", "--runs", str(f))
    assert p.returncode == 2 and p.stderr.startswith(f"error: --runs {f}: a file, not a folder")
    assert "Traceback" not in p.stderr


def test_a_mistake_leaves_no_runs_folder(tmp_path, cli_in_process):
    p = cli_in_process("dashboard", "--runs", str(tmp_path / "runs"), "--live", "warp")
    assert p.returncode == 2 and not (tmp_path / "runs").exists()


def test_bad_live_source(tmp_path, cli_in_process):
    p = cli_in_process("dashboard", "--runs", str(tmp_path), "--live", "warp")
    assert p.returncode == 2 and p.stderr.startswith("error: --live 'warp'")


@pytest.mark.parametrize("ms", ["0", "-5", "nan", "1e9"])
def test_live_watchdog_out_of_range_is_refused_before_serving(tmp_path, cli_in_process, ms):
    p = cli_in_process("dashboard", "--runs", str(tmp_path / "runs"), "--live", "virtual",
                       "--watchdog-ms", ms, "--port", "0")
    assert p.returncode == 2 and p.stderr.count("\n") == 1, p.stderr
    assert p.stderr.startswith("error: --live: watchdog_ms ") and "1 to 10000 ms" in p.stderr
    assert not (tmp_path / "runs").exists()


def test_the_virtual_rigs_own_error_reaches_the_terminal(tmp_path, capsys):
    # The rig refuses the configuration; the page learns that it failed and where to look, the
    # operator's terminal gets the rig's own line (which may quote a file: never the page).
    from shaketable.dashboard.live import LiveManager, LiveOptions

    runs = tmp_path / "runs"
    runs.mkdir()
    (runs / "bad.toml").write_text("[drive]\nbogus_key = 1\n")
    m = LiveManager(runs)
    m.start(LiveOptions.from_json({"source": "virtual", "config": "bad.toml",
                                   "realtime": False}).confined(runs))
    assert m.wait(120)
    st = m.status()
    assert st["state"] == "failed" and "terminal" in st["message"], st
    assert "bogus_key" not in json.dumps(st)
    err = capsys.readouterr().err
    assert "dashboard: the virtual rig: error: unknown configuration key 'bogus_key'" in err
