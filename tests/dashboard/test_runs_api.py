"""The runs folder over HTTP, without a browser (Starlette's test client)."""

import pytest
from starlette.testclient import TestClient

from shaketable.dashboard.app import create_app


@pytest.fixture
def client(runs_dir):
    with TestClient(create_app(runs_dir), base_url="http://127.0.0.1") as c:
        yield c


def test_api_runs_lists_every_run_with_its_metrics(client):
    j = client.get("/api/runs").json()
    runs = {r["id"]: r for r in j["runs"]}
    assert set(runs) == {"pid-a", "fsmc-b", "smc-c"}  # the hidden unfinished copy is not
    assert runs["fsmc-b"]["metrics"]["rmse_displacement_mm"] == 1.0
    assert runs["fsmc-b"]["metrics"]["timing.p99_lateness_us"] == 12.5
    assert "adapted_R" not in runs["fsmc-b"]["metrics"]  # lists stay out of the table
    assert runs["smc-c"]["partial"] and runs["smc-c"]["safety_stop"].startswith("velocity")
    assert runs["pid-a"]["figures"] == ["tracking.png"] and runs["pid-a"]["signals"]
    assert j["reports"] == [{"id": "campaign1", "files": ["report.md"]}]


def test_signals_are_decimated_on_the_server_and_keep_the_peak(client):
    r = client.get("/api/runs/signals", params={"run": "fsmc-b", "names": "x_m,nope",
                                                 "points": "200"})
    j = r.json()
    assert r.status_code == 200 and j["missing"] == ["nope"]
    assert len(j["t"]) <= 201 and len(j["x_m"]) == len(j["t"])
    assert max(j["x_m"]) == 0.5  # the one-sample spike at step 1234


def test_files_and_paths_outside_the_folder(client):
    assert client.get("/files/pid-a/tracking.png").headers["content-type"] == "image/png"
    md = client.get("/files/campaign1/report.md")
    assert md.status_code == 200 and md.text.startswith("# Campaign")
    assert client.get("/files/../../etc/passwd").status_code in (403, 404)
    assert client.get("/files/pid-a/none.png").status_code == 404
    assert client.get("/api/runs/signals", params={"run": "../..", "names": "x_m"}
                      ).status_code == 403
    assert client.get("/api/runs/signals", params={"run": "pid-a"}).status_code == 400


def test_page_and_the_plotting_library_are_served(client):
    assert "shaketable" in client.get("/").text
    js = client.get("/vendor/uPlot.iife.js")
    assert js.status_code == 200 and "uPlot" in js.text[:2000]
    assert client.get("/static/dash.js").status_code == 200


def test_live_start_rejects_bad_options(client):
    r = client.post("/api/live/start", json={"source": "warp"})
    assert r.status_code == 422 and "source" in r.json()["error"]
    r = client.post("/api/live/start", json={"bogus": 1})
    assert r.status_code == 422 and "bogus" in r.json()["error"]
    assert client.post("/api/live/abort", json={}).status_code == 409  # nothing to abort

