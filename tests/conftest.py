"""Shared test fixtures: the paper-case records in ../shared/motions, read by path, and the
command line called in-process; the kernels compiled once before parallel workers start; a
module's tests that share a module-scoped fixture kept on one worker."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

import cli_call

SHARED_MOTIONS = Path(__file__).resolve().parents[1].parent / "shared" / "motions"
KOBE_AT2 = SHARED_MOTIONS / "RSN1106_KOBE_KJM000.AT2"
CHALFANT_AT2 = SHARED_MOTIONS / "RSN558_CHALFANT.A_A-ZAK270.AT2"
# A test that uses one of these fixtures gets the marker: no file has to remember it.
FIXTURE_MARKERS = {"kobe_at2": "shared_records", "chalfant_at2": "shared_records",
                   "browser": "browser"}


@pytest.hookimpl(tryfirst=True)
def pytest_sessionstart(session: pytest.Session) -> None:
    """In pytest-xdist's controller, before it starts the workers (its own hook runs last):
    compile the kernels once (tests/prewarm.py says why). Not in a worker, nor without -n."""
    config = session.config
    distributed = (getattr(config.option, "dist", "no") != "no"
                   and bool(getattr(config.option, "tx", None)))  # as xdist itself decides
    if not distributed or hasattr(config, "workerinput"):
        return
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from prewarm import prewarm

    say = config.pluginmanager.get_plugin("terminalreporter").write_line
    say("compiling the kernels once before the workers start (tests/prewarm.py) ...")
    try:
        seconds = prewarm(say)
    except Exception as exc:  # the tests that use the kernel will say what is wrong
        say(f"prewarm failed ({type(exc).__name__}: {exc}); each worker compiles on its own")
    else:
        say(f"kernels ready ({seconds:.1f} s)")


def _uses_a_module_fixture(item: pytest.Item) -> bool:
    info = getattr(item, "_fixtureinfo", None)
    return info is not None and any(d.scope == "module" for defs in
                                    info.name2fixturedefs.values() for d in defs)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Markers that follow from the fixtures a test uses (FIXTURE_MARKERS); the tests of a
    module that share a module-scoped fixture in one xdist group (``--dist loadgroup`` in
    pyproject.toml): split over two workers, each would build the fixture (a comparison, a
    set of runs, a cluster) again; and the modules that hold a slow test first, each module's
    tests kept together and in their order: xdist hands tests out in this order, and a slow
    one handed out last keeps one worker busy while the other has nothing left to do."""
    slow_modules = {item.nodeid.split("::")[0] for item in items
                    if item.get_closest_marker("slow")}
    items.sort(key=lambda item: item.nodeid.split("::")[0] not in slow_modules)
    for item in items:
        for name in sorted({FIXTURE_MARKERS[f] for f in getattr(item, "fixturenames", ())
                            if f in FIXTURE_MARKERS}):
            item.add_marker(getattr(pytest.mark, name))
        if _uses_a_module_fixture(item):
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))


@pytest.fixture
def kobe_at2() -> Path:
    if not KOBE_AT2.is_file():
        pytest.skip(f"shared record {KOBE_AT2} absent (a fresh clone has no ../shared)")
    return KOBE_AT2


@pytest.fixture
def chalfant_at2() -> Path:
    if not CHALFANT_AT2.is_file():
        pytest.skip(f"shared record {CHALFANT_AT2} absent (a fresh clone has no ../shared)")
    return CHALFANT_AT2


@pytest.fixture
def cli_in_process():
    """``shaketable ARGS`` called in this process, giving what a subprocess would: returncode,
    stdout, stderr. For the one-line-error cases: a fresh interpreter costs 1-4 s of imports
    each. Each command keeps error cases through the real entry point in a subprocess, where
    stray import-time output on stderr would show.
    """
    return cli_call.cli_in_process
