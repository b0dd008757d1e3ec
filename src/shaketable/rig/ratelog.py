"""Rate-limited log lines and replies: a flood of bad datagrams costs a counter, not a line each.

A rig that wrote one line (or sent one REJECT) per bad datagram would spend its period writing
under a flood, and its clock would slip until the controller's interlocks stop the run. Each
kind of event gets a token bucket: ``burst`` lines at once, then one per ``interval_s``; the
line after a quiet spell says how many of its kind were suppressed meanwhile.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TextIO


class RateLimiter:
    """Token buckets keyed by event kind; ``allow(kind)`` says whether to act this time."""

    def __init__(self, burst: int = 5, interval_s: float = 1.0, clock=time.monotonic) -> None:
        self.burst = burst
        self.interval_s = interval_s
        self.clock = clock
        self._tokens: dict[str, float] = {}
        self._stamp: dict[str, float] = {}
        self.suppressed: dict[str, int] = {}

    def allow(self, kind: str) -> bool:
        now = self.clock()
        tokens = self._tokens.get(kind, float(self.burst))
        tokens = min(float(self.burst),
                     tokens + (now - self._stamp.get(kind, now)) / self.interval_s)
        self._stamp[kind] = now
        if tokens >= 1.0:
            self._tokens[kind] = tokens - 1.0
            return True
        self._tokens[kind] = tokens
        self.suppressed[kind] = self.suppressed.get(kind, 0) + 1
        return False


class RateLimitedLog:
    """Writes ``text`` for an event of ``kind`` unless that kind is over its rate; ``text``
    may be a function making it, called only when the line is written (a flood's datagrams
    then cost no formatting)."""

    def __init__(self, log: TextIO, burst: int = 5, interval_s: float = 1.0) -> None:
        self.log = log
        self.limiter = RateLimiter(burst, interval_s)
        self._reported: dict[str, int] = {}

    def write(self, kind: str, text: str | Callable[[], str]) -> None:
        if not self.limiter.allow(kind):
            return
        if callable(text):
            text = text()
        total = self.limiter.suppressed.get(kind, 0)
        new = total - self._reported.get(kind, 0)
        self._reported[kind] = total
        more = f" ({new} more like it suppressed)" if new else ""
        self.log.write(f"{text}{more}\n")
        self.log.flush()
