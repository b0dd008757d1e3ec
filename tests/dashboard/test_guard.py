"""Nobody but the operator's own page drives the dashboard: Host, Origin, JSON-only POSTs,
body size, option types and paths (Starlette's test client)."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
from starlette.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from shaketable.dashboard.app import create_app
from shaketable.dashboard.guard import MAX_BODY_BYTES
from shaketable.dashboard.live import LiveManager

PORT = 8050
OWN = f"http://127.0.0.1:{PORT}"
HOST = f"127.0.0.1:{PORT}"  # the test client's websockets say "testserver" unless told


class RecordingManager(LiveManager):
    """Starts nothing: records the options a request got through with."""

    def __init__(self, runs_dir) -> None:
        super().__init__(runs_dir)
        self.started = []

    def start(self, opts):
        self.started.append(opts)
        return self.status()


@pytest.fixture
def manager(runs_dir):
    return RecordingManager(runs_dir)


@pytest.fixture
def client(runs_dir, manager):
    with TestClient(create_app(runs_dir, manager, port=PORT), base_url=OWN) as c:
        yield c


def _start(client, body, **headers):
    return client.post("/api/live/start", content=json.dumps(body),
                       headers={"content-type": "application/json", **headers})


@pytest.mark.parametrize("host", ["evil.example", f"evil.example:{PORT}", "127.0.0.1:9999",
                                  "10.0.0.1:8050", ""])
def test_a_foreign_host_name_is_refused_everywhere(client, manager, host):
    for path in ("/", "/api/runs", "/files/pid-a/tracking.png", "/api/live"):
        r = client.get(path, headers={"host": host})
        assert r.status_code == 403 and "Host" in r.json()["error"], path
    r = _start(client, {"source": "virtual"}, host=host)
    assert r.status_code == 403 and not manager.started


@pytest.mark.parametrize("host", [f"127.0.0.1:{PORT}", f"localhost:{PORT}", f"[::1]:{PORT}"])
def test_the_loopback_names_on_the_port_are_served(client, host):
    assert client.get("/api/runs", headers={"host": host}).status_code == 200


@pytest.mark.parametrize("origin", ["http://evil.example", "http://127.0.0.1:9999", "null",
                                    f"http://localhost.evil.example:{PORT}",
                                    f"file://{PORT}"])
def test_a_foreign_origin_cannot_start_abort_or_watch(client, manager, origin):
    r = _start(client, {"source": "virtual"}, origin=origin)
    assert r.status_code == 403 and "Origin" in r.json()["error"]
    r = client.post("/api/live/abort", json={}, headers={"origin": origin})
    assert r.status_code == 403
    with pytest.raises(WebSocketDisconnect) as exc, \
            client.websocket_connect("/ws/live", headers={"host": HOST, "origin": origin}):
        pass
    assert exc.value.code == 1008
    assert not manager.started


def test_the_own_origin_may_start_and_watch(client, manager):
    r = _start(client, {"source": "replay", "replay": "pid-a"}, origin=OWN)
    assert r.status_code == 200 and manager.started[0].replay == "pid-a"
    with client.websocket_connect("/ws/live", headers={"host": HOST, "origin": OWN}) as ws:
        assert json.loads(ws.receive_text())["type"] == "reset"


@pytest.mark.parametrize("ctype", ["text/plain", "application/x-www-form-urlencoded",
                                   "multipart/form-data; boundary=x", None])
def test_a_state_change_must_be_json(client, manager, ctype):
    # What a foreign page can send without asking its browser first (no CORS preflight).
    headers = {"content-type": ctype} if ctype else {}
    for path in ("/api/live/start", "/api/live/abort"):
        r = client.post(path, content='{"source": "virtual"}', headers=headers)
        assert r.status_code == 415 and "application/json" in r.json()["error"], path
    assert not manager.started


def test_a_body_beyond_the_limit_is_not_read(client, manager):
    big = json.dumps({"source": "virtual", "motion": "x" * (MAX_BODY_BYTES + 10)})
    r = client.post("/api/live/start", content=big,
                    headers={"content-type": "application/json"})
    assert r.status_code == 413

    def chunks():  # no Content-Length: the limit counts what arrives
        yield b'{"motion": "'
        for _ in range(200):
            yield b"x" * 1024
        yield b'"}'

    r = client.post("/api/live/start", content=chunks(),
                    headers={"content-type": "application/json"})
    assert r.status_code == 413 and not manager.started


@pytest.mark.parametrize("body, status, needle", [
    ("{", 400, "not JSON"),
    ("[" * 20_000 + "]" * 20_000, 400, "not JSON"),  # nested past the parser's recursion
    ("[]", 422, "list"),
    ('"virtual"', 422, "str"),
    ('{"motion": ["kobe"]}', 422, "motion"),
    ('{"duration_s": "20"}', 422, "duration_s"),
    ('{"duration_s": true}', 422, "duration_s"),
    ('{"duration_s": 1e400}', 422, "duration_s"),
    ('{"watchdog_ms": -5}', 422, "watchdog_ms"),
    ('{"watchdog_ms": 0}', 422, "watchdog_ms"),
    ('{"realtime": 1}', 422, "realtime"),
    ('{"name": {"a": 1}}', 422, "name"),
    ('{"source": null}', 422, "source"),
], ids=lambda v: v[:24] if isinstance(v, str) else str(v))
def test_bad_options_are_422_not_500(client, manager, body, status, needle):
    r = client.post("/api/live/start", content=body,
                    headers={"content-type": "application/json"})
    assert r.status_code == status and needle in r.json()["error"], r.text
    assert not manager.started


def test_motion_and_config_must_be_built_in_or_under_the_runs_folder(client, manager, runs_dir,
                                                                    tmp_path):
    secret = tmp_path / "secret.csv"
    secret.write_text("user,password\nroot,hunter2\n")
    answers = {}
    for key, value in [("motion", str(secret)), ("motion", str(tmp_path / "none.csv")),
                       ("motion", "../secret.csv"), ("config", str(secret)),
                       ("config", "/etc/hosts"), ("motion", "/etc/passwd")]:
        r = _start(client, {"source": "virtual", key: value})
        assert r.status_code == 422, (key, value, r.text)
        err = r.json()["error"]
        assert "password" not in err and "hunter2" not in err
        answers[(key, value)] = err.replace(value, "PATH")
    # Whether a refused file exists is not told apart.
    assert answers[("motion", str(secret))] == answers[("motion", str(tmp_path / "none.csv"))]
    assert not manager.started
    (runs_dir / "records").mkdir()
    rec = runs_dir / "records" / "quake.csv"
    rec.write_text("t,a\n")
    for motion in ("records/quake.csv", str(rec), "kobe"):
        assert _start(client, {"source": "virtual", "motion": motion}).status_code == 200
    assert [o.motion for o in manager.started] == [str(rec), str(rec), "kobe"]


def test_an_existing_run_folder_is_not_overwritten_by_name(runs_dir):
    real = LiveManager(runs_dir)
    with TestClient(create_app(runs_dir, real, port=PORT), base_url=OWN) as c:
        r = _start(c, {"source": "sim", "name": "pid-a"})
        assert r.status_code == 409 and "exists" in r.json()["error"]
        assert c.get("/api/live").json()["state"] == "idle"


def test_nul_paths_and_a_corrupt_signals_file_are_errors_not_500(client, runs_dir):
    assert client.get("/files/x%00/y").status_code == 403
    assert client.get("/api/runs/signals", params={"run": "pid-a\x00", "names": "x_m"}
                      ).status_code == 403
    (runs_dir / "pid-a" / "signals.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 100)
    r = client.get("/api/runs/signals", params={"run": "pid-a", "names": "x_m"})
    assert r.status_code == 422 and "unreadable" in r.json()["error"]
    with h5py.File(runs_dir / "smc-c" / "signals.h5", "w") as h5:
        h5["x_m"] = np.zeros(3)  # no time axis
    r = client.get("/api/runs/signals", params={"run": "smc-c", "names": "x_m"})
    assert r.status_code == 422


def test_a_failed_runs_error_goes_to_the_terminal_not_the_page(runs_dir, capsys):
    m = LiveManager(runs_dir)
    m._finish(2, "", "error: motion file 'x.csv': header ['user', 'password'] is not t,a\n")
    st = m.status()
    assert st["state"] == "failed" and "password" not in json.dumps(st)
    assert "terminal" in st["message"] and "exit code 2" in st["message"]
    assert "password" in capsys.readouterr().err
