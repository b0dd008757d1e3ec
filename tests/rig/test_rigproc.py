"""The tests' lock-step rig in a thread (rigproc.py ``rig_thread``): built from the command's
words by the command's own parser and builder, and a rig whose thread dies fails the test
with what it died of, not with a timeout or not at all."""

from __future__ import annotations

import socket

import pytest
from rigproc import rig_thread

from shaketable.errors import ConfigError
from shaketable.rig import protocol as p
from shaketable.rig.virtual import VirtualRig


def _hello(port: int) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.settimeout(0.5)  # the rig below never answers: how long the test waits for nothing
    s.connect(("127.0.0.1", port))
    s.send(p.pack_hello(p.Hello(7, 1000)))
    return s


def _broken(self, data, addr):
    raise ZeroDivisionError("a bug in the rig")


def test_the_words_go_through_the_commands_own_checks():
    with pytest.raises(ConfigError, match="--twin 'bogus'"), \
            rig_thread("--lockstep", "--twin", "bogus"):
        pass
    with pytest.raises(ConfigError, match="--plant-seed"), \
            rig_thread("--lockstep", "--twin", "ideal", "--plant-seed", "1"):
        pass


def test_a_rig_that_dies_after_the_tests_work_still_fails_it(monkeypatch):
    monkeypatch.setattr(VirtualRig, "_handle", _broken)
    with pytest.raises(RuntimeError, match="thread died") as info, \
            rig_thread("--lockstep", "--twin", "ideal") as rig:
        _hello(rig.port).close()
        rig.thread.join(60)  # a guard: it dies on the HELLO
        assert not rig.thread.is_alive()
    assert isinstance(info.value.__cause__, ZeroDivisionError)


def test_a_tests_error_caused_by_a_dead_rig_comes_with_the_rigs(monkeypatch):
    monkeypatch.setattr(VirtualRig, "_handle", _broken)
    with pytest.raises(RuntimeError, match="thread died") as info, \
            rig_thread("--lockstep", "--twin", "ideal") as rig:
        _hello(rig.port).recv(2048)  # no WELCOME comes
    assert isinstance(info.value.__cause__, ZeroDivisionError)
    assert isinstance(info.value.__context__, TimeoutError)  # the test's own, kept


def test_a_wall_clock_rig_is_refused_a_thread():
    with pytest.raises(ValueError, match="process of its own"), rig_thread("--twin", "ideal"):
        pass
