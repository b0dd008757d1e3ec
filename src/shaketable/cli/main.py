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


# Each command's module, imported only when that command runs (or for the overall help): a
# command's own imports (Dask, Starlette, OpenCV, SciPy's optimisers) are not every command's
# cost, and a mistyped option is reported before the heavy libraries load.
COMMANDS = {
    "run": "shaketable.cli.run:run",
    "compare": "shaketable.cli.compare:compare",
    "campaign": "shaketable.cli.campaign:campaign",
    "tune": "shaketable.cli.tune:tune",
    "identify": "shaketable.cli.identify:identify",
    "iterate": "shaketable.cli.iterate:iterate",
    "warmup": "shaketable.cli.warmup:warmup",
    "bench": "shaketable.cli.bench:bench",
    "dashboard": "shaketable.cli.dashboard:dashboard",
}
GROUPS = {
    "motions": "shaketable.cli.motions:app",
    "vision": "shaketable.cli.vision:app",
    "rig": "shaketable.cli.rig:app",
}
_APPS: dict[str | None, Any] = {}


def _load(target: str) -> Any:
    import importlib

    module, attr = target.split(":")
    return getattr(importlib.import_module(module), attr)


def build_app(only: str | None = None) -> Any:
    """The Typer app with every command mounted, or with the command ``only`` alone (built
    once each)."""
    if only in _APPS:
        return _APPS[only]
    import typer

    app = typer.Typer(
        name="shaketable",
        help="Digital twin, sensor fusion and fuzzy sliding-mode control of electric shaking "
             "tables.",
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
        rich_markup_mode=None,
    )

    @app.callback()
    def _group() -> None:
        """A group even when one command is mounted (Typer would make it the whole app)."""

    for name, target in COMMANDS.items():
        if only in (None, name):
            app.command(name)(_interruptible(_load(target)))
    for name, target in GROUPS.items():
        if only in (None, name):
            group = _load(target)
            for info in group.registered_commands:
                info.callback = _interruptible(info.callback)
            app.add_typer(group, name=name)
    _APPS[only] = app
    return app


def _interruptible(command: Any) -> Any:
    """``command`` with a signal it did not handle itself (one while it prepares, before any
    work) raised as an interruption the entry point prints: typer would turn it into a bare
    exit code 130 without a word."""
    import functools

    if getattr(command, "_interruptible", False):
        return command

    @functools.wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from shaketable.errors import RunInterruptedError

        try:
            return command(*args, **kwargs)
        except KeyboardInterrupt as exc:
            raise RunInterruptedError(str(exc) or "interrupted before any result was written"
                                      ) from None

    wrapper._interruptible = True  # type: ignore[attr-defined]
    return wrapper


def __getattr__(name: str) -> Any:
    """``app``: the whole command line, built when first asked for (scripts, tests)."""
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

    args = sys.argv[1:] if argv is None else list(argv)
    first = args[0] if args else None
    try:
        startup_pause()
        app = build_app(first if first in COMMANDS or first in GROUPS else None)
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
        code = app(args=args, standalone_mode=False)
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
