"""A page from another origin, in headless Chromium, tries what a hostile site would: start a
run by a cross-origin POST (text/plain, a form, JSON), open the live websocket, read the runs.
The dashboard must do none of it."""

from __future__ import annotations

import http.server
import threading
import time

import pytest

pytestmark = pytest.mark.browser

ATTACK = """<!doctype html><html><body>
<iframe name="sink" style="display:none"></iframe>
<form id="f" method="POST" action="{dash}/api/live/start" enctype="text/plain" target="sink">
<input name='{{"source": "replay", "replay": "pid-a", "x": "' value='"}}'>
</form>
<script>
window.results = {{}};
const body = JSON.stringify({{source: "replay", replay: "pid-a"}});
fetch("{dash}/api/live/start", {{method: "POST", mode: "no-cors",
  headers: {{"content-type": "text/plain"}}, body}})
  .then(() => results.textPlain = "sent", () => results.textPlain = "failed");
fetch("{dash}/api/live/start", {{method: "POST", headers: {{"content-type": "application/json"}},
  body}}).then((r) => results.json = r.status, () => results.json = "blocked");
fetch("{dash}/api/runs").then((r) => r.json()).then((j) => results.read = j,
  () => results.read = "blocked");
const ws = new WebSocket("{ws}/ws/live");
ws.onopen = () => results.wsOpen = true;
ws.onmessage = () => results.wsMessage = true;
ws.onclose = (e) => results.wsClosed = e.code;
document.getElementById("f").submit();
results.submitted = true;
</script></body></html>"""


@pytest.fixture
def foreign_site(dashboard):
    page = ATTACK.format(dash=dashboard.url, ws=dashboard.url.replace("http", "ws")).encode()

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self):
            self.send_response(200)
            self.send_header("content-type", "text/html")
            self.send_header("content-length", str(len(page)))
            self.end_headers()
            self.wfile.write(page)

        def log_message(self, *args):
            pass

    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    t = threading.Thread(target=srv.serve_forever, daemon=True)
    t.start()
    yield f"http://127.0.0.1:{srv.server_address[1]}/"
    srv.shutdown()
    srv.server_close()


@pytest.mark.slow
def test_a_page_from_another_origin_can_neither_start_nor_watch(browser, dashboard,
                                                                foreign_site):
    ctx = browser.new_context()
    pg = ctx.new_page()
    try:
        pg.goto(foreign_site)
        deadline = time.monotonic() + 60  # a guard: it ends as soon as the page is done
        res = {}
        while time.monotonic() < deadline:
            res = pg.evaluate("window.results")
            if all(k in res for k in ("textPlain", "json", "read", "wsClosed", "submitted")):
                break
            time.sleep(0.2)
        time.sleep(1.0)  # let the form's request land, were it to be served
    finally:
        ctx.close()
    st = dashboard.get("/api/live").json()
    assert st["state"] == "idle" and st["generation"] == 0, st  # no run was started
    assert res.get("json") == "blocked"  # the preflight found no CORS grant
    assert res.get("read") == "blocked"  # the runs cannot be read across origins
    assert not res.get("wsOpen") and not res.get("wsMessage"), res
    assert res.get("wsClosed") is not None
