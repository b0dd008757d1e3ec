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
