"""SIGTERM handled like SIGINT, installed before anything heavy is imported.

Both raise KeyboardInterrupt, which the runner turns into a partial result and the CLI into one
line and exit code 130. This module imports nothing of the package's (the kernels' cache
fingerprint alone takes a second to import), so the CLI handles a signal from its first
moments on.
"""

from __future__ import annotations

import signal
import threading


def raise_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def install_signal_handlers() -> None:
    """Handle SIGTERM like SIGINT (what ``timeout``, schedulers and ``docker stop`` send).

    An ignored SIGINT (a background job of a shell without job control) stays ignored.
    """
    if threading.current_thread() is not threading.main_thread():
        return
    signal.signal(signal.SIGTERM, raise_interrupt)
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def startup_pause() -> None:
    """A hook for the tests, like ``folders.test_pause`` but importing nothing: with
    ``SHAKETABLE_TEST_PAUSE=startup`` the CLI stops before importing its sub-commands, creates
    ``$SHAKETABLE_TEST_PAUSE_DIR/startup`` and waits (at most a minute) for a signal."""
    import os
    import time

    if os.environ.get("SHAKETABLE_TEST_PAUSE") != "startup":
        return
    marker_dir = os.environ.get("SHAKETABLE_TEST_PAUSE_DIR", ".")
    with open(os.path.join(marker_dir, "startup"), "w") as f:
        f.write(str(os.getpid()))
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline:
        time.sleep(0.01)  # the signal raises KeyboardInterrupt from here
