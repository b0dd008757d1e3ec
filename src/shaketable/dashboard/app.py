"""The dashboard's web app (Starlette): pages, JSON routes, the live websocket.

Routes:
    GET  /                          the page (live view and runs view)
    GET  /static/..., /vendor/...   our own JS/CSS; uPlot's, served from its PyPI package
    GET  /api/runs                  the runs folder: runs (metrics) and reports, as JSON
    GET  /api/runs/signals?run=ID&names=a,b&points=N   one run's signals, min/max decimated
    GET  /files/PATH                a file of the runs folder (figures, report.html, report.md)
    GET  /api/live                  the live run's state
    GET  /api/live/clients          the pages connected: frames sent to each, acknowledged
    POST /api/live/start            start one (JSON body: dashboard/live.py LiveOptions)
    POST /api/live/abort            the operator's abort (the controlled ramp-down)

Every request and websocket passes dashboard/guard.py first (Host, Origin, JSON POSTs, body
size). Errors are JSON ``{"error": ...}``: 400 unreadable JSON, 403 refused, 404, 409 busy or
the run folder exists, 413 too large, 415 not JSON, 422 a valid JSON of the wrong shape.
    WS   /ws/live?rate=HZ           frames of the live run at up to HZ per second; the page
                                    sends "ack" for each (at most MAX_IN_FLIGHT unacknowledged)
"""

from __future__ import annotations

import asyncio
import contextlib
import importlib.util
import json
import time
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.requests import Request
from starlette.responses import FileResponse, HTMLResponse, JSONResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from shaketable.dashboard.frames import FrameBuilder
from shaketable.dashboard.guard import LOOPBACK_NAMES, MAX_BODY_BYTES, BodyTooLargeError, Guard
from shaketable.dashboard.live import LiveManager, LiveOptions
from shaketable.dashboard.runs import list_reports, list_runs, read_signals, resolve
from shaketable.rig.tap import TapReader

STATIC = Path(__file__).with_name("static")
DEFAULT_RATE_HZ = 30.0
MAX_RATE_HZ = 60.0
MAX_IN_FLIGHT = 8  # frames sent to a page and not yet acknowledged by it


def uplot_dir() -> Path:
    """Where the PyPI package ``uplot-python`` keeps uPlot's own JS and CSS.

    Found without importing the package (its __init__ pulls in its notebook helpers): the
    files are package data, ``uplot/static/uPlot.iife.js`` and ``uPlot.min.css``."""
    from shaketable.errors import ConfigError

    spec = importlib.util.find_spec("uplot")
    locs = list(spec.submodule_search_locations or []) if spec else []
    for loc in locs:
        d = Path(loc) / "static"
        if (d / "uPlot.iife.js").is_file():
            return d
    raise ConfigError("the plotting library uPlot was not found: it comes with the PyPI "
                      "package uplot-python (a dependency of shaketable); "
                      "pip install uplot-python")


def create_app(runs_dir: Path, live: LiveManager | None = None, *, port: int | None = None,
               hosts: tuple[str, ...] = LOOPBACK_NAMES) -> Starlette:
    """The app serving ``runs_dir``; ``live`` starts and watches live runs (one is made).

    ``port`` and ``hosts``: what the Host and Origin of a request must name (dashboard/
    guard.py); ``port`` None accepts any port (an app not bound to one, under a test client).
    """
    runs_dir = Path(runs_dir)
    manager = live or LiveManager(runs_dir)
    vendor = uplot_dir()

    async def index(request: Request) -> Response:
        return HTMLResponse((STATIC / "index.html").read_text())

    async def api_runs(request: Request) -> Response:
        runs = await asyncio.to_thread(list_runs, runs_dir)
        reports = await asyncio.to_thread(list_reports, runs_dir)
        return JSONResponse({"root": str(runs_dir), "runs": runs, "reports": reports})

    async def api_signals(request: Request) -> Response:
        run = request.query_params.get("run", "")
        names = [n for n in request.query_params.get("names", "").split(",") if n]
        try:
            points = int(request.query_params.get("points", "4000"))
        except ValueError:
            return _error(400, "points: expected a whole number, e.g. points=4000")
        if not names:
            return _error(400, "names: expected signal names, e.g. names=x_m,x_ref_m")
        if not 2 <= points <= 200_000:
            return _error(400, f"points {points}: expected 2..200000")
        try:
            d = resolve(runs_dir, run)
        except PermissionError as exc:
            return _error(403, str(exc))
        if not (d / "signals.h5").is_file():
            return _error(404, f"run {run!r}: no signals.h5 there")
        try:
            data = await asyncio.to_thread(read_signals, d, names, points)
        except (OSError, KeyError, ValueError, TypeError):
            return _error(422, f"run {run!r}: its signals.h5 is unreadable (damaged, or not "
                               "written by shaketable)")
        return JSONResponse({"run": run, **data})

    async def files(request: Request) -> Response:
        rel = request.path_params["path"]
        try:
            p = resolve(runs_dir, rel)
        except PermissionError as exc:
            return _error(403, str(exc))
        if not p.is_file():
            return _error(404, f"{rel!r}: no such file in the runs folder")
        media = "text/plain; charset=utf-8" if p.suffix == ".md" else None
        return FileResponse(p, media_type=media)

    async def live_status(request: Request) -> Response:
        return JSONResponse(manager.status())

    async def live_start(request: Request) -> Response:
        try:
            raw = await request.body()
        except BodyTooLargeError:
            return _error(413, f"body over {MAX_BODY_BYTES} bytes: the options are a small "
                               "JSON object")
        try:
            body = json.loads(raw) if raw.strip() else {}
        except (ValueError, RecursionError):
            return _error(400, "body: not JSON; send the options as a JSON object, e.g. "
                               '{"source": "virtual"}')
        if not isinstance(body, dict):
            return _error(422, f"body: a JSON {type(body).__name__}, expected an object of "
                               'options, e.g. {"source": "virtual"}')
        try:
            opts = LiveOptions.from_json(body).confined(runs_dir)
        except (TypeError, ValueError) as exc:
            return _error(422, str(exc))
        try:
            return JSONResponse(manager.start(opts))
        except RuntimeError as exc:
            return _error(409, str(exc))
        except FileExistsError as exc:
            return _error(409, str(exc))

    async def live_abort(request: Request) -> Response:
        try:
            return JSONResponse(manager.abort())
        except RuntimeError as exc:
            return _error(409, str(exc))

    clients: dict[int, dict[str, Any]] = {}

    async def api_clients(request: Request) -> Response:
        return JSONResponse({"clients": list(clients.values()),
                             "max_in_flight": MAX_IN_FLIGHT})

    async def live_ws(ws: WebSocket) -> None:
        await ws.accept()
        try:
            rate = float(ws.query_params.get("rate", DEFAULT_RATE_HZ))
        except ValueError:
            rate = DEFAULT_RATE_HZ
        period = 1.0 / min(max(rate, 1.0), MAX_RATE_HZ)
        builder: FrameBuilder | None = None
        gen = -1
        last_status: dict[str, Any] = {}

        acked = [0]
        sent = 0
        me = {"peer": f"{ws.client.host}:{ws.client.port}" if ws.client else "?",
              "sent": 0, "acked": 0, "since": time.time()}
        clients[id(me)] = me

        async def until_closed() -> None:
            # The page acknowledges each frame it has taken; this also notices that it went
            # away (or that the server is shutting down), which a loop that only sends would
            # learn at its next send.
            while True:
                msg = await ws.receive()
                if msg["type"] == "websocket.disconnect":
                    return
                if msg.get("text") == "ack":
                    acked[0] += 1
                    me["acked"] = acked[0]

        closed = asyncio.ensure_future(until_closed())
        try:
            while not closed.done():
                st = manager.status()
                if st["generation"] != gen:
                    gen, builder = st["generation"], None
                    await ws.send_text(json.dumps({"type": "reset", "status": st}))
                if builder is None and manager.tap_path is not None:
                    tp = manager.tap_path
                    # The run writes the meta before its first row (after its pretest).
                    if tp.with_name(tp.name + ".json").exists():
                        with contextlib.suppress(ValueError, OSError):
                            builder = FrameBuilder(TapReader(tp))
                            await ws.send_text(json.dumps({"type": "meta",
                                                           "meta": builder.meta}))
                # Credit-based flow control: the server's websocket buffers whatever it is
                # given, so a page that stopped reading would grow this process by every frame
                # sent to it. At most MAX_IN_FLIGHT frames go out unacknowledged; meanwhile the
                # ring is not read for this page, which skips to the newest data when it
                # acknowledges again. (The loop is another process and never sees any of it.)
                if builder is not None and sent - acked[0] < MAX_IN_FLIGHT:
                    frame = builder.next_frame()
                    if frame is not None:
                        frame["status"] = st
                        await ws.send_text(json.dumps(frame, default=_plain))
                        sent += 1
                        me["sent"] = sent
                if st != last_status:
                    last_status = st
                    await ws.send_text(json.dumps({"type": "status", "status": st}))
                await asyncio.sleep(period)
        except (WebSocketDisconnect, RuntimeError):
            return
        finally:
            closed.cancel()
            clients.pop(id(me), None)

    routes = [
        Route("/", index),
        Route("/api/runs", api_runs),
        Route("/api/runs/signals", api_signals),
        Route("/files/{path:path}", files),
        Route("/api/live", live_status),
        Route("/api/live/clients", api_clients),
        Route("/api/live/start", live_start, methods=["POST"]),
        Route("/api/live/abort", live_abort, methods=["POST"]),
        WebSocketRoute("/ws/live", live_ws),
        Mount("/static", StaticFiles(directory=STATIC), name="static"),
        Mount("/vendor", StaticFiles(directory=vendor), name="vendor"),
    ]

    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette):
        yield
        await asyncio.to_thread(manager.shutdown)

    app = Starlette(routes=routes, lifespan=lifespan,
                    middleware=[Middleware(Guard, port=port, hosts=hosts)])
    app.state.live = manager
    return app


def _plain(v: Any) -> Any:
    """numpy scalars in a frame (JSON knows Python's own only)."""
    if hasattr(v, "item"):
        return v.item()
    raise TypeError(f"{type(v).__name__} is not JSON serializable")


def _error(code: int, message: str) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=code)
