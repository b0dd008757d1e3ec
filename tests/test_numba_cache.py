"""The compiled cache's fingerprint covers the code that can end up inside a kernel, and only
that: an edit to the studies, the lab, the motions, the renderer, the dashboard, the reports, the
figures, the results folder's modules or the CLI keeps the compiled loop, an edit to a kernel's
callee or to a constants module does not."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from shaketable import _numba_cache

PACKAGE = Path(_numba_cache.__file__).resolve().parent
NOT_COMPILED = ("campaign", "studies", "lab", "motions", "vision", "dashboard", "report",
                "figures", "output", "cli")


def _copy(folder: Path) -> Path:
    copy = folder / "shaketable"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    return copy


@pytest.fixture
def tree(tmp_path: Path) -> Path:
    return _copy(tmp_path)


@pytest.fixture(scope="module")
def unedited(tmp_path_factory) -> str:
    """The fingerprint of a copy of the package as it is (a scan of every module: a quarter
    of a second), which each ``tree`` has until a test edits it."""
    return _numba_cache.fingerprint(_copy(tmp_path_factory.mktemp("unedited")))


def _edit(path: Path) -> None:
    path.write_text(path.read_text() + "\nEDITED = 1\n")


def test_edits_outside_the_compiled_code_keep_the_fingerprint(tree: Path, unedited: str) -> None:
    edited = [p for pkg in NOT_COMPILED for p in (tree / pkg).rglob("*.py")]
    assert len(edited) > 40
    for path in edited:
        _edit(path)
    assert _numba_cache.fingerprint(tree) == unedited


@pytest.mark.parametrize("module", [
    "estimators/layout.py",        # constants only, read by kernels of other files
    "controllers/pid.py",          # a kernel the loop calls
    "plants/pmsm.py",
    "sim/datagram.py",
    "sim/controller_step.py",
])
def test_edits_to_compiled_code_change_the_fingerprint(tree: Path, module: str,
                                                      unedited: str) -> None:
    _edit(tree / module)
    assert _numba_cache.fingerprint(tree) != unedited


def test_a_touch_keeps_the_fingerprint(tree: Path, unedited: str) -> None:
    os.utime(tree / "plants" / "pmsm.py")
    assert _numba_cache.fingerprint(tree) == unedited


def test_every_kernel_module_reaches_the_loop_through_the_fingerprint() -> None:
    names = {str(p.relative_to(PACKAGE)) for p in _numba_cache.compiled_sources()}
    assert {"estimators/ekf.py", "estimators/ukf.py", "controllers/fsmc.py",
            "plants/compliant.py", "sim/twin.py", "sim/faults.py"} <= names
    assert not {n for n in names if n.split("/")[0] in NOT_COMPILED}


def _probe(code: str) -> str:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True)
    return out.stdout.strip()


@pytest.mark.slow
def test_import_shaketable_computes_nothing() -> None:
    code = ("import os, sys, shaketable, shaketable.motions.readers; "
            "print('NUMBA_CACHE_DIR' in os.environ, 'shaketable._numba_cache' in sys.modules)")
    assert _probe(code) == "False False"


@pytest.mark.slow
def test_the_first_kernel_package_sets_the_cache_folder() -> None:
    code = "import os, shaketable.plants.pmsm; print(os.environ['NUMBA_CACHE_DIR'])"
    folder = Path(_probe(code))
    assert folder.name == _numba_cache.fingerprint()
    assert folder.parent.name == "numba"


KERNEL = """from numba import njit


@njit(cache=True)
def twice(x):
    return 2 * x
"""


def _in_cache(cache: Path, code: str, where: Path) -> str:
    """Run ``code`` (it imports the module ``kern`` from ``where``) with Numba caching in
    ``cache``; returns its stdout."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": str(where)}
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    return p.stdout


@pytest.mark.slow
def test_parallel_warmups_merged_give_one_cache_with_every_signature(tmp_path: Path) -> None:
    """Two processes, each compiling a signature of one kernel into its own copy of the cache
    (as `shaketable warmup` does), merged: a third loads both signatures and compiles none."""
    from shaketable._numba_merge import merge_cache

    src = tmp_path / "src"
    src.mkdir()
    (src / "kern.py").write_text(KERNEL)
    shared, a, b = tmp_path / "shared", tmp_path / "a", tmp_path / "b"
    shared.mkdir()
    _in_cache(shared, "import kern; kern.twice(True)", src)  # a first signature, shared
    shutil.copytree(shared, a)
    shutil.copytree(shared, b)
    _in_cache(a, "import kern; kern.twice(1)", src)
    _in_cache(b, "import kern; kern.twice(1.5)", src)
    assert merge_cache(a, shared) == 1 and merge_cache(b, shared) == 1
    assert merge_cache(b, shared) == 0  # nothing new the second time
    got = _in_cache(shared, "import kern; print(kern.twice(True), kern.twice(1), "
                            "kern.twice(1.5)); s = kern.twice.stats; "
                            "print(sum(s.cache_hits.values()), sum(s.cache_misses.values()))",
                    src)
    assert got.split() == ["2", "2", "3.0", "3", "0"]
    assert len(list(shared.rglob("*.nbc"))) == 3


def test_the_kept_scans_give_the_same_fingerprint_and_follow_edits(tree: Path, tmp_path: Path,
                                                                   unedited: str) -> None:
    memo = tmp_path / "scans.json"
    assert _numba_cache.fingerprint(tree, memo) == unedited  # scanned, kept
    assert memo.exists()
    assert _numba_cache.fingerprint(tree, memo) == unedited  # read back
    # an edit that adds an import of an uncompiled module pulls it into the closure
    _edit(tree / "controllers" / "pid.py")
    (tree / "controllers" / "pid.py").write_text(
        (tree / "controllers" / "pid.py").read_text() + "import shaketable.report.numbers\n")
    edited = _numba_cache.fingerprint(tree, memo)
    assert edited == _numba_cache.fingerprint(tree) != unedited
    names = {str(p.relative_to(tree)) for p in _numba_cache.compiled_sources(tree)}
    assert "report/numbers.py" in names


def test_a_damaged_scan_file_is_scanned_again(tree: Path, tmp_path: Path,
                                              unedited: str) -> None:
    memo = tmp_path / "scans.json"
    memo.write_text("{not json")
    assert _numba_cache.fingerprint(tree, memo) == unedited
    memo.write_text("[1, 2]")
    assert _numba_cache.fingerprint(tree, memo) == unedited
    # entries of the wrong shape under real files' digests
    digests = [hashlib.sha1((tree / f).read_bytes()).hexdigest()
               for f in ("controllers/pid.py", "sim/loop.py")]
    memo.write_text(json.dumps({digests[0]: 5, digests[1]: [True, [3]]}))
    assert _numba_cache.fingerprint(tree, memo) == unedited


def test_pruning_keeps_the_newest_caches_and_what_is_not_a_cache(tmp_path: Path) -> None:
    names = [f"{i:016x}" for i in range(6)]
    for i, name in enumerate(names):
        (tmp_path / name).mkdir()
        os.utime(tmp_path / name, (1000 + i, 1000 + i))
    (tmp_path / "compile-x1y2").mkdir()  # a first compile's private copy, in use
    _numba_cache._prune(tmp_path, keep=tmp_path / names[0], n_keep=4)
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted([names[0], *names[3:], "compile-x1y2"])


def test_a_loop_stamp_belongs_to_one_package_folder(tmp_path: Path, monkeypatch) -> None:
    # Numba keys its cache by each source file's path: the same sources in another folder
    # compile anew, so their run must not be told the loop is compiled.
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert not _numba_cache.loop_is_compiled("ukf")
    _numba_cache.mark_compiled("ukf")
    assert _numba_cache.loop_is_compiled("ukf")
    assert not _numba_cache.loop_is_compiled("ekf")
    monkeypatch.setattr(_numba_cache, "_PACKAGE", tmp_path / "elsewhere" / "shaketable")
    assert not _numba_cache.loop_is_compiled("ukf")
