"""The rate limiter of the rig's log lines and REJECTs, on a clock the test moves."""

from __future__ import annotations

import io

from shaketable.rig.ratelog import RateLimitedLog, RateLimiter


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_a_burst_then_one_per_interval_and_the_rest_counted():
    clock = Clock()
    lim = RateLimiter(burst=3, interval_s=1.0, clock=clock)
    assert [lim.allow("x") for _ in range(10)] == [True] * 3 + [False] * 7
    assert lim.suppressed["x"] == 7
    assert lim.allow("y")  # another kind has its own bucket
    clock.t = 0.5
    assert not lim.allow("x")
    clock.t = 1.6  # one token back since the last call
    assert lim.allow("x") and not lim.allow("x")
    clock.t = 100.0  # a long quiet spell refills to the burst, no more
    assert [lim.allow("x") for _ in range(5)] == [True] * 3 + [False] * 2


def test_the_line_after_a_flood_says_how_many_were_suppressed():
    out = io.StringIO()
    log = RateLimitedLog(out, burst=2, interval_s=1.0)
    clock = Clock()
    log.limiter.clock = clock
    for i in range(1000):
        log.write("bad", f"bad datagram {i}")
    clock.t = 1.0
    log.write("bad", "bad datagram again")
    lines = out.getvalue().splitlines()
    assert lines == ["bad datagram 0", "bad datagram 1",
                     "bad datagram again (998 more like it suppressed)"]


def test_a_suppressed_line_is_never_formatted():
    out = io.StringIO()
    log = RateLimitedLog(out, burst=1, interval_s=1.0)
    log.limiter.clock = Clock()
    made = []
    for i in range(100):
        log.write("bad", lambda i=i: made.append(i) or f"line {i}")
    assert made == [0] and out.getvalue() == "line 0\n"
