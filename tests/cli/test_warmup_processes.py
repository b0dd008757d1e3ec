"""``shaketable warmup``'s processes (cli/warmup.py ``warm``): the kernels it compiles beside the
first loop come from a process of their own, into a private copy of the cache, while its
``then`` work runs here, and are in the shared cache when its ``during`` and ``after`` work
starts; a failing process is an error that names it."""

from __future__ import annotations

import importlib
import os
from pathlib import Path

import pytest

from shaketable.cli.warmup import warm

MODULE = """import os
import time

from numba import njit


@njit(cache=True)
def twice(x):
    return 2 * x


def compile_twice():
    assert twice(21) == 42
    with open(os.environ["WARM_PID_FILE"], "w") as f:
        f.write(str(os.getpid()))


def fail():
    raise SystemExit("this kernel cannot be compiled")


def wait_for_then():
    # Lock-step: this process goes on only once ``then`` has run in the other.
    for _ in range(6000):
        if os.path.exists(os.environ["WARM_THEN_FILE"]):
            return
        time.sleep(0.01)
    raise SystemExit("then did not run while the beside process ran")
"""


@pytest.fixture
def kernels(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """A module of one cached kernel, importable here and in a child (its folder is not on the
    child's path: ``warm`` has to give it), and an empty cache of its own."""
    where = tmp_path / "mods"
    where.mkdir()
    (where / "warm_probe_kernels.py").write_text(MODULE)
    monkeypatch.syspath_prepend(str(where))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("WARM_PID_FILE", str(tmp_path / "pid"))
    monkeypatch.setenv("WARM_THEN_FILE", str(tmp_path / "then"))
    return importlib.import_module("warm_probe_kernels"), tmp_path


def test_beside_compiles_in_its_own_process_and_after_sees_it_merged(kernels) -> None:
    mod, tmp = kernels
    merged: list[list[str]] = []

    def after() -> None:
        merged.append(sorted(p.name.split("-")[0] for p in (tmp / "cache").rglob("*.nbi")))

    warm([], jobs=2, beside=[mod.compile_twice], after=[after])
    assert int((tmp / "pid").read_text()) != os.getpid()  # another process called it
    assert mod.twice.signatures == []  # nothing compiled here
    assert merged == [["warm_probe_kernels.twice"]]  # in the shared cache before ``after``
    assert len(list((tmp / "cache").rglob("*.nbc"))) == 1


def test_then_runs_while_the_beside_process_runs_and_during_sees_its_kernels(kernels) -> None:
    mod, tmp = kernels
    steps: list[str] = []

    def then() -> None:
        (tmp / "then").touch()
        steps.append("then")

    def during() -> None:
        assert list((tmp / "cache").rglob("*.nbi")), "beside's kernels are not merged yet"
        steps.append("during")

    warm([], jobs=2, beside=[mod.wait_for_then, mod.compile_twice], then=[then],
         during=[during], after=[lambda: steps.append("after")])
    assert steps == ["then", "during", "after"]


def test_a_failing_beside_process_is_an_error_with_its_reason(kernels) -> None:
    mod, _ = kernels
    ran = []
    with pytest.raises(RuntimeError, match="this kernel cannot be compiled"):
        warm([], jobs=2, beside=[mod.fail], after=[lambda: ran.append(True)])
    assert not ran


def test_warmup_processes_the_default_runs_record(tmp_path, monkeypatch) -> None:
    # ``shaketable run`` with no option reads the reference warmup left: Kobe, whole, 1 kHz.
    from shaketable.cli.warmup import warm_reference
    from shaketable.motions import reference_cache
    from shaketable.motions.library import DEFAULT, load

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    warm_reference()
    kept = [p.stem for p in reference_cache.folder().glob("*.npz")]
    assert kept == [reference_cache.key(load(DEFAULT), 1000.0, 0.0, None)]
