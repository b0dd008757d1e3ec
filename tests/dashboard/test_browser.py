"""The page in a real browser (Debian's Chromium, headless, driven by Playwright)."""

from __future__ import annotations

import json
import time

import h5py
import numpy as np
import pytest

from loaded_host import LOCKSTEP_SAFETY


def _wait_frames(page, dashboard, n: int, timeout_s: float, rows: int = 0) -> None:
    """Until the page has received ``n`` frames (and ``rows`` rows); fail at once, with the
    reason, if the live run failed instead (a pretest refusal, a crash). ``timeout_s`` guards
    against a hung run; how soon the frames come depends on the host's load."""
    want = f"window.dash.framesReceived >= {n} && window.dash.rowsReceived >= {rows}"
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if page.evaluate(want):
            return
        st = dashboard.get("/api/live").json()
        assert st["state"] != "failed", st
        time.sleep(0.2)
    raise AssertionError(f"{page.evaluate('window.dash.framesReceived')} frames, "
                         f"{page.evaluate('window.dash.rowsReceived')} rows, waited for {n} "
                         f"and {rows}: {dashboard.get('/api/live').json()}")


@pytest.fixture
def page(browser, dashboard):
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    yield pg
    ctx.close()
    assert not errors, f"JavaScript errors on the page: {errors}"


@pytest.mark.slow
def test_runs_table_sorts_opens_and_overlays(page, dashboard):
    page.goto(dashboard.url + "/#runs")
    page.wait_for_function("window.dash.runsLoaded >= 1")
    col = "td[data-key='rmse_displacement_mm']"

    def values():
        return [float(v) for v in page.eval_on_selector_all(
            col, "els => els.map(e => e.dataset.value)")]

    assert sorted(values()) == [1.0, 2.0, 3.0]
    page.click("th[data-key='rmse_displacement_mm']")
    assert values() == [1.0, 2.0, 3.0]
    page.click("th[data-key='rmse_displacement_mm']")
    assert values() == [3.0, 2.0, 1.0]
    page.click("th[data-key='id']")
    assert page.eval_on_selector_all("td[data-key='id']", "els => els.map(e => e.innerText)"
                                     ) == ["fsmc-b", "pid-a", "smc-c"]
    # Open one: its figure is shown (and loaded).
    page.click("a[data-open='fsmc-b']")
    page.wait_for_function("document.querySelector('#run-detail img') && "
                           "document.querySelector('#run-detail img').complete && "
                           "document.querySelector('#run-detail img').naturalWidth > 0")
    # Overlay two.
    page.check("input[data-select='fsmc-b']")
    page.check("input[data-select='pid-a']")
    page.click("#overlay")
    page.wait_for_function("window.dash.overlaySeries === 2")
    assert page.locator("#ch-overlay canvas").count() == 1
    assert "campaign1" in page.inner_text("#reports")


@pytest.mark.realtime
@pytest.mark.slow
def test_live_plot_receives_a_replayed_run(page, dashboard):
    page.goto(dashboard.url + "/")
    page.wait_for_function("document.getElementById('conn').textContent === 'connected'")
    r = dashboard.post("/api/live/start", {"source": "replay", "replay": "fsmc-b"})
    assert r.status_code == 200, r.text
    # A few frames of the 3 s replay (paced by the wall clock: how many a busy host delivers
    # varies, so few are asked for).
    _wait_frames(page, dashboard, 5, 120)  # a guard against a hung replay
    assert int(page.inner_text("#frames-received")) >= 5
    assert page.evaluate("window.dash.framesDrawn") >= 1
    assert float(page.inner_text("#live-t")) > 0
    dashboard.wait_state(("done",), 120)


@pytest.mark.slow
def test_abort_button_ramps_a_virtual_rig_run_down(page, dashboard, runs_dir):
    """A run against a virtual rig, watched live; the abort asks first, then stops the run by
    the rig code's controlled ramp-down, and the run folder says so. The rig in lock step: the
    same loop, interlocks and ramp-down, with no clock for a busy host to miss (Chromium, the
    server, the rig and the loop share the cores with the other tests)."""
    cfg = runs_dir / "guard.toml"  # a live run's config is taken from under the runs folder
    cfg.write_text(LOCKSTEP_SAFETY)
    page.goto(dashboard.url + "/")
    page.wait_for_function("document.getElementById('conn').textContent === 'connected'")
    # 120 s of record, 120 000 exchanges between two processes: the abort comes as soon as the
    # page has its frames, long before the end.
    r = dashboard.post("/api/live/start", {"source": "virtual", "lockstep": True,
                                           "duration_s": 120, "config": str(cfg),
                                           "name": "live-abort"})
    assert r.status_code == 200, r.text
    _wait_frames(page, dashboard, 5, 300, rows=1000)
    assert page.is_enabled("#abort")
    # Cancelled at the confirmation: nothing happens.
    page.once("dialog", lambda d: d.dismiss())
    page.click("#abort")
    assert dashboard.get("/api/live").json()["state"] == "running"
    # Confirmed: the controlled stop.
    msgs: list[str] = []
    page.once("dialog", lambda d: (msgs.append(d.message), d.accept()))
    page.click("#abort")
    st = dashboard.wait_state(("done", "failed"), 300)  # a guard: the ramp-down, the write
    assert "ramps down" in msgs[0]
    assert st["exit_code"] == 130, st
    page.wait_for_function("document.getElementById('live-state').textContent === 'done'")
    metrics = json.loads((runs_dir / "live-abort" / "metrics.json").read_text())
    assert metrics["detector"] == "interrupt" and metrics["partial"] is True
    assert "ramped down" in metrics["safety_stop"]
    with h5py.File(runs_dir / "live-abort" / "signals.h5") as h5:
        phase = h5["phase"][()]
        torque = h5["torque_cmd_n_m"][()]
    assert (phase == 3).any()  # PH_RAMP_DOWN
    assert torque[-1] == 0.0  # drive disabled at the end
    # The page saw the interrupt interlock trip.
    assert page.get_attribute("tr[data-interlock='interrupt']", "class") == "st-tripped"
    assert np.isfinite(metrics["steps"])
