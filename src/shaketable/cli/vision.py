"""``shaketable vision``: measure a video of the table's mark; render a run's video."""

from __future__ import annotations

import typer

app = typer.Typer(help="Camera displacement by image processing.", no_args_is_help=True)
