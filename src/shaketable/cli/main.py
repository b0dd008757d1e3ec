"""The ``shaketable`` command: one Typer app, sub-commands mounted from their own modules.

User mistakes (our :class:`ShaketableError`, click's usage errors) become one line on stderr
and exit code 2, never a traceback.
"""

from __future__ import annotations

import sys

import click
import typer

from shaketable.cli import motions as motions_cli
from shaketable.cli import run as run_cli
from shaketable.cli import vision as vision_cli
from shaketable.errors import ShaketableError

app = typer.Typer(
    name="shaketable",
    help="Digital twin, sensor fusion and fuzzy sliding-mode control of electric shaking tables.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
app.command("run")(run_cli.run)
app.add_typer(motions_cli.app, name="motions")
app.add_typer(vision_cli.app, name="vision")


def fail(message: str, code: int = 2) -> None:
    """Print ``error: message`` as one line on stderr and exit with ``code``."""
    sys.stderr.write(f"error: {message}\n")
    sys.stderr.flush()
    raise SystemExit(code)


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point."""
    try:
        app(args=argv, standalone_mode=False)
    except ShaketableError as exc:
        fail(str(exc))
    except click.exceptions.NoArgsIsHelp:
        raise SystemExit(0) from None
    except click.UsageError as exc:
        cmd = exc.ctx.command_path if exc.ctx is not None else "shaketable"
        fail(f"{exc.format_message()} (see '{cmd} --help')")
    except click.exceptions.Abort:
        fail("interrupted", 130)
    except click.exceptions.Exit as exc:
        raise SystemExit(exc.exit_code) from None
    except click.ClickException as exc:
        fail(exc.format_message())


if __name__ == "__main__":
    main()
