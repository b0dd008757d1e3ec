"""``shaketable ARGS`` called in this process, giving what a subprocess would.

A fresh interpreter costs seconds of imports and of loading the compiled kernels, each time;
in the test's own process they are loaded once. The real entry point keeps its own cases in
subprocesses (stray import-time output on stderr, signals, the interpreter's exit)."""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass


@dataclass
class CliResult:
    returncode: int
    stdout: str
    stderr: str


def cli_in_process(*args: str) -> CliResult:
    """Run ``shaketable *args`` through ``cli.main.main``: its exit code, stdout and stderr."""
    from shaketable.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    code: int = 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main(list(args))
        except SystemExit as exc:
            if isinstance(exc.code, str):  # as the interpreter does: message, exit 1
                err.write(exc.code + "\n")
            code = exc.code if isinstance(exc.code, int) else int(exc.code is not None)
    return CliResult(code, out.getvalue(), err.getvalue())
