"""The ``shaketable`` command: one Typer app, sub-commands mounted from their own modules.

User mistakes (our :class:`ShaketableError`, click's usage errors) become one line on stderr
and exit code 2, never a traceback.
"""

from __future__ import annotations

import sys
from typing import Any

from shaketable.errors import EXIT_INTERRUPTED

# The sub-commands (and with them typer, NumPy, Numba) are imported inside main(), once SIGINT
# and SIGTERM are handled: a signal during those imports, the first second of every command, is
# then an interruption like any other (one line, exit 130), not a traceback or a bare 143.


def _exc(name: str) -> tuple[type[BaseException], ...]:
    """click's exception class ``name`` (as a tuple, empty when this click lacks it)."""
    try:  # typer >= 0.20 vendors its own copy of click; older ones use click itself.
        from typer._click import exceptions as click_exceptions
    except ImportError:  # pragma: no cover - depends on the installed typer
        from click import exceptions as click_exceptions
    found = getattr(click_exceptions, name, None)
    return (found,) if isinstance(found, type) else ()


_APP: list[Any] = []


def build_app() -> Any:
    """The Typer app with every sub-command mounted (built once)."""
    if _APP:
        return _APP[0]
    import typer

    from shaketable.cli import bench as bench_cli
    from shaketable.cli import campaign as campaign_cli
    from shaketable.cli import compare as compare_cli
    from shaketable.cli import dashboard as dashboard_cli
    from shaketable.cli import identify as identify_cli
    from shaketable.cli import iterate as iterate_cli
    from shaketable.cli import motions as motions_cli
    from shaketable.cli import rig as rig_cli
    from shaketable.cli import run as run_cli
    from shaketable.cli import tune as tune_cli
    from shaketable.cli import vision as vision_cli
    from shaketable.cli import warmup as warmup_cli

    app = typer.Typer(
        name="shaketable",
        help="Digital twin, sensor fusion and fuzzy sliding-mode control of electric shaking "
             "tables.",
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
        rich_markup_mode=None,
    )
    app.command("run")(run_cli.run)
    app.command("compare")(compare_cli.compare)
    app.command("campaign")(campaign_cli.campaign)
    app.command("tune")(tune_cli.tune)
    app.command("identify")(identify_cli.identify)
    app.command("iterate")(iterate_cli.iterate)
    app.command("warmup")(warmup_cli.warmup)
    app.command("bench")(bench_cli.bench)
    app.command("dashboard")(dashboard_cli.dashboard)
    app.add_typer(motions_cli.app, name="motions")
    app.add_typer(vision_cli.app, name="vision")
    app.add_typer(rig_cli.app, name="rig")
    _APP.append(app)
    return app


def __getattr__(name: str) -> Any:
    if name == "app":
        return build_app()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def fail(message: str, code: int = 2) -> None:
    """Print ``error: message`` as one line on stderr and exit with ``code``."""
    sys.stderr.write(f"error: {message}\n")
    sys.stderr.flush()
    raise SystemExit(code)


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point."""
    import signal

    from shaketable.signals import install_signal_handlers

    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    install_signal_handlers()
    try:
        _main(argv)
    finally:
        # Called in-process (tests, scripts), leave the caller's handlers as they were.
        for s, handler in saved.items():
            if handler is not None:
                signal.signal(s, handler)


def _main(argv: list[str] | None) -> None:
    from shaketable.signals import startup_pause

    try:
        startup_pause()
        app = build_app()
    except KeyboardInterrupt:
        # Nothing was done yet; leave at once: a module cut off in the middle of its import
        # (NumPy's, SciPy's) can make the interpreter's own shutdown die by SIGINT instead.
        import os

        sys.stderr.write("error: interrupted while starting, before any work\n")
        sys.stderr.flush()
        sys.stdout.flush()
        os._exit(EXIT_INTERRUPTED)
    import typer

    from shaketable.errors import ShaketableError

    try:
        # Without standalone mode click returns an Exit's code instead of exiting with it.
        code = app(args=argv, standalone_mode=False)
    except ShaketableError as exc:
        fail(str(exc), getattr(exc, "exit_code", 2))
    except KeyboardInterrupt as exc:
        # Outside the loop (a run interrupted in its loop ends cleanly by itself, and one
        # interrupted while writing says what it kept).
        fail(str(exc) or "interrupted before any result was written", EXIT_INTERRUPTED)
    except _exc("NoArgsIsHelpError") + _exc("NoArgsIsHelp") as exc:
        ctx = getattr(exc, "ctx", None)
        if ctx is not None:
            sys.stdout.write(ctx.get_help() + "\n")
        raise SystemExit(0) from None
    except _exc("UsageError") as exc:
        ctx = getattr(exc, "ctx", None)
        cmd = ctx.command_path if ctx is not None else "shaketable"
        fail(f"{exc.format_message()} (see '{cmd} --help')")
    except (*_exc("Abort"), typer.Abort):
        fail("interrupted", EXIT_INTERRUPTED)
    except (*_exc("Exit"), typer.Exit) as exc:
        raise SystemExit(getattr(exc, "exit_code", 0)) from None
    except _exc("ClickException") as exc:
        fail(exc.format_message())
    if isinstance(code, int) and code != 0:
        raise SystemExit(code)


if __name__ == "__main__":
    main()
