"""``shaketable dashboard``: the operator's page in the browser (live run, runs folder).

    shaketable dashboard                          # http://127.0.0.1:8050/, runs/ browsed
    shaketable dashboard --live virtual --motion kobe --duration 20
"""

from __future__ import annotations

import socket
import sys
from pathlib import Path

import typer

from shaketable import choices
from shaketable.errors import ConfigError


def _bind(host: str, port: int) -> socket.socket:
    """The listening socket, made here so that a port in use is one clear line (uvicorn would
    log a traceback-like message and exit 1)."""
    from shaketable.rig.address import bind_error

    if not 0 <= port < 65536:
        raise ConfigError(f"--port {port}: expected 0..65535; give a free port, or 0 for any")
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise bind_error(host, port, exc, default_port=8051) from None
    sock.listen(64)
    return sock


def dashboard(
    port: int = typer.Option(8050, "--port", help="TCP port of the page (0: any free one)."),
    host: str = typer.Option("127.0.0.1", "--host",
                             help="Address to listen on (the page can abort a run: keep it "
                                  "local unless the network is the lab's own)."),
    runs: Path | None = typer.Option(None, "--runs",
                                     help="Folder of run folders to browse and to write live "
                                          "runs into (default runs/); created if missing."),
    live: str | None = typer.Option(None, "--live",
                                    help="Start a live run at once: virtual (real-time "
                                         "controller against a virtual rig) or sim (a "
                                         "simulation played at real-time pace)."),
    motion: str = typer.Option("kobe", "--motion", help="Record of the live run."),
    duration: float = typer.Option(20.0, "--duration", help="Seconds of it."),
    controller: str = typer.Option("fsmc", "--controller",
                                   help="The live run's controller: "
                                        + choices.described(choices.CONTROLLERS)),
    estimator: str = typer.Option("aukf", "--estimator",
                                  help="The live run's estimator: "
                                       + choices.described(choices.PAPER_ESTIMATORS)),
    config: Path | None = typer.Option(None, "--config",
                                       help="TOML for the live run (and its virtual rig)."),
    watchdog_ms: float = typer.Option(10.0, "--watchdog-ms",
                                      help="The virtual rig's drive watchdog."),
    realtime: bool = typer.Option(True, "--realtime/--no-realtime",
                                  help="Ask for SCHED_FIFO for the live run's loop and rig."),
) -> None:
    """Serve the dashboard until Ctrl-C: the live view of a run in progress (reference against
    achieved motion, command, sensor health, filter R and Q, loop timing, interlocks, abort)
    and the runs view (metrics table, figures, overlays, reports)."""
    from shaketable.dashboard.live import LiveOptions

    runs_dir = Path("runs") if runs is None else runs
    if runs_dir.exists() and not runs_dir.is_dir():
        raise ConfigError(f"--runs {runs_dir}: a file, not a folder; give a folder of run "
                          "folders (created if missing), e.g. --runs runs")
    if live is not None and live not in ("virtual", "sim"):
        raise ConfigError(f"--live {live!r}: expected virtual or sim")
    if config is not None and not config.is_file():
        raise ConfigError(f"--config {config}: no such file; give a TOML file")
    if config is not None:
        from shaketable.sim.config import load_config

        load_config(config)  # the live run's and its rig's: a mistake now, not in their logs
    opts = None
    if live is not None:
        try:
            opts = LiveOptions.from_json(dict(
                source=live, motion=motion, duration_s=duration, controller=controller,
                estimator=estimator, config=str(config.resolve()) if config else None,
                watchdog_ms=watchdog_ms, realtime=realtime))
        except ValueError as exc:
            raise ConfigError(f"--live: {exc}") from None
    from shaketable.dashboard.app import create_app, uplot_dir

    uplot_dir()  # fail now, with the fix, if the plotting library is missing
    sock = _bind(host, port)
    # Created only now that the page will be served: a mistake above leaves nothing behind.
    try:
        runs_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        sock.close()
        raise ConfigError(f"--runs {runs_dir}: cannot be created ({exc.strerror}); give a "
                          "folder you can write to, e.g. --runs runs") from None
    import uvicorn

    from shaketable.dashboard.guard import LOOPBACK_NAMES
    from shaketable.dashboard.live import LiveManager

    bound = sock.getsockname()
    manager = LiveManager(runs_dir.resolve())
    # Requests must name this host and the port actually bound (dashboard/guard.py).
    app = create_app(runs_dir.resolve(), manager, port=bound[1], hosts=(*LOOPBACK_NAMES, host))
    if opts is not None:
        manager.start(opts)
    sys.stdout.write(f"dashboard on http://{bound[0]}:{bound[1]}/ (runs: {runs_dir}; "
                     "Ctrl-C to stop)\n")
    sys.stdout.flush()
    from uvicorn.config import WS_PROTOCOLS

    # The sans-I/O websockets protocol where this uvicorn has it (the older one is deprecated).
    ws = "websockets-sansio" if "websockets-sansio" in WS_PROTOCOLS else "websockets"
    # A page left open must not keep the server from stopping (Ctrl-C, SIGTERM).
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="on", ws=ws,
                                           timeout_graceful_shutdown=3))
    try:
        server.run(sockets=[sock])
    except KeyboardInterrupt:
        pass
    finally:
        manager.shutdown()
