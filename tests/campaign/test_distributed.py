"""The campaign on a real Dask cluster on loopback: a worker killed mid-way loses no run, none is
stored twice, and a rerun does no work.

"Mid-way" is made certain, not raced for: the workers hold every run after the first until the
test lets them go (tests/campaign/gated_worker.py), so the kill comes with exactly one run
stored and the others in the workers' hands, on a fast machine as on a busy one."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")
pq = pytest.importorskip("pyarrow.parquet")

import shaketable  # noqa: E402

SRC = str(Path(shaketable.__file__).resolve().parents[1])
GATED_WORKER = Path(__file__).with_name("gated_worker.py")
RECORDS = ["kobe", "northridge-mul009"]
CONFIGS = ["PID+NONE", "FSMC+EKF"]
SEEDS = 3
N_RUNS = len(RECORDS) * len(CONFIGS) * SEEDS


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env(**extra: str) -> dict[str, str]:
    env = dict(os.environ, **extra)
    env["PYTHONPATH"] = os.pathsep.join([SRC, env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def _poll(condition, timeout_s: float, what: str, interval_s: float = 0.05):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(interval_s)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def _port_open(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


@pytest.fixture
def cluster(tmp_path):
    """A `dask scheduler` and two single-threaded `dask worker` processes without nannies (so
    killing a worker kills it, rather than having its nanny restart it), holding their runs
    until the file ``open`` appears in the gate folder (tests/campaign/gated_worker.py)."""
    gate = tmp_path / "gate"
    gate.mkdir()
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
         "--port", str(port), "--no-dashboard"],
        env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True)]
    try:
        _poll(lambda: _port_open(port), 300, "the scheduler")  # guards, not measurements
        workers = [subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
             "--no-nanny", "--no-dashboard", "--host", "127.0.0.1", "--name", f"w{i}",
             "--preload", str(GATED_WORKER)],
            env=_env(SHAKETABLE_TEST_GATE=str(gate)), stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL, start_new_session=True) for i in range(2)]
        procs += workers
        from distributed import Client

        with Client(address, timeout="300s") as client:
            client.wait_for_workers(2, timeout=300)
        yield address, workers, gate
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.kill()
            p.wait(timeout=30)


def _busy_worker(address: str) -> int:
    """The index of a worker that holds runs right now (the one to kill)."""
    from distributed import Client

    with Client(address, timeout="300s") as client:
        names = {a: w["name"] for a, w in client.scheduler_info()["workers"].items()}
        busy = _poll(lambda: [names[a] for a, keys in client.processing().items() if keys],
                     300, "a worker holding runs", interval_s=0.01)
    return int(str(busy[0]).removeprefix("w"))


def _campaign(tmp_path: Path, address: str) -> subprocess.Popen:
    definition = tmp_path / "study.toml"
    definition.write_text(
        "[campaign]\n"
        f"records = {json.dumps(RECORDS)}\n"
        f"configs = {json.dumps([c.lower() for c in CONFIGS])}\n"
        f"seeds = {SEEDS}\nduration_s = 6.0\n")
    return subprocess.Popen(
        [sys.executable, "-m", "shaketable.cli.main", "campaign", str(definition),
         "--out", str(tmp_path / "study"), "--scheduler", address, "--json", "--no-report"],
        env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.slow
def test_a_killed_worker_loses_no_run_and_a_rerun_does_nothing(tmp_path, cluster,
                                                               cli_in_process):
    address, workers, gate = cluster
    results = tmp_path / "study" / "results"
    proc = _campaign(tmp_path, address)
    # The first run is stored, the workers hold the others: kill one that holds runs.
    _poll(lambda: (results.is_dir() and any(results.glob("*.parquet")))
          or proc.poll() is not None, 300, "the first stored run", interval_s=0.02)
    victim = _busy_worker(address)
    stored_at_kill = len(list(results.glob("*.parquet")))
    os.killpg(workers[victim].pid, signal.SIGKILL)
    workers[victim].wait(timeout=30)
    (gate / "open").touch()
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert stored_at_kill == 1, "the workers were to hold every run after the first"
    summary = json.loads(out)
    assert summary["runs_total"] == N_RUNS and summary["failures"] == 0
    assert summary["runs_run"] == N_RUNS and summary["runs_skipped"] == 0

    table = pq.ParquetDataset(summary["store"]).read().to_pandas()
    assert len(table) == N_RUNS and table["run_key"].is_unique
    cases = set(zip(table["record"], table["config"], table["seed"], strict=True))
    assert cases == {(r, c, s) for r in RECORDS for c in CONFIGS for s in range(SEEDS)}
    assert table["rmse_displacement_mm"].gt(0).all()

    again = cli_in_process("campaign", str(tmp_path / "study.toml"), "--out",
                           str(tmp_path / "study"), "--scheduler", address, "--json",
                           "--no-report")
    assert again.returncode == 0, again.stderr
    summary = json.loads(again.stdout)
    assert summary["runs_run"] == 0 and summary["runs_skipped"] == N_RUNS
    assert len(list(results.glob("*.parquet"))) == N_RUNS


def _sigint_handler() -> str:
    return repr(signal.getsignal(signal.SIGINT))


def test_local_workers_leave_a_terminals_ctrl_c_to_the_command():
    # A terminal's Ctrl-C goes to the whole process group: each worker printed a
    # KeyboardInterrupt traceback before the command's own line.
    from shaketable.campaign.engine import open_client

    client, cluster = open_client(None, 2)
    try:
        handlers = client.run(_sigint_handler)
    finally:
        client.close()
        cluster.close()
    assert len(handlers) == 2 and set(handlers.values()) == {repr(signal.SIG_IGN)}, handlers


def test_two_local_clusters_at_once_take_no_port_of_each_other():
    # The scheduler serves HTTP even without a dashboard, on port 8787 unless told: a second
    # campaign on the machine (two test workers, two users) warned that the port was taken.
    import warnings

    from shaketable.campaign.engine import open_client

    opened = []
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            for _ in range(2):
                opened.append(open_client(None, 0))
            ports = {cluster.scheduler.http_server.port for _, cluster in opened}
        finally:
            for client, cluster in opened:
                client.close()
                cluster.close()
    assert len(ports) == 2 and 8787 not in ports, ports
