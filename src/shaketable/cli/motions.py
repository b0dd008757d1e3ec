"""``shaketable motions``: list the built-in records, inspect any record."""

from __future__ import annotations

import typer

app = typer.Typer(help="Ground-motion records: list the built-in ones, inspect any.", no_args_is_help=True)
