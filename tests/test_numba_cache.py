"""The compiled cache's fingerprint covers the code that can end up inside a kernel, and only
that: an edit to the studies, the lab, the motions, the renderer, the dashboard, the reports, the
figures, the results folder's modules or the CLI keeps the compiled loop, an edit to a kernel's
callee or to a constants module does not."""

from __future__ import annotations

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


@pytest.fixture
def tree(tmp_path: Path) -> Path:
    copy = tmp_path / "shaketable"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    return copy


def _edit(path: Path) -> None:
    path.write_text(path.read_text() + "\nEDITED = 1\n")


def test_edits_outside_the_compiled_code_keep_the_fingerprint(tree: Path) -> None:
    before = _numba_cache.fingerprint(tree)
    edited = [p for pkg in NOT_COMPILED for p in (tree / pkg).rglob("*.py")]
    assert len(edited) > 40
    for path in edited:
        _edit(path)
    assert _numba_cache.fingerprint(tree) == before


@pytest.mark.parametrize("module", [
    "estimators/layout.py",        # constants only, read by kernels of other files
    "controllers/pid.py",          # a kernel the loop calls
    "plants/pmsm.py",
    "sim/datagram.py",
    "sim/controller_step.py",
])
def test_edits_to_compiled_code_change_the_fingerprint(tree: Path, module: str) -> None:
    before = _numba_cache.fingerprint(tree)
    _edit(tree / module)
    assert _numba_cache.fingerprint(tree) != before


def test_a_touch_keeps_the_fingerprint(tree: Path) -> None:
    before = _numba_cache.fingerprint(tree)
    os.utime(tree / "plants" / "pmsm.py")
    assert _numba_cache.fingerprint(tree) == before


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


def test_import_shaketable_computes_nothing() -> None:
    code = ("import os, sys, shaketable, shaketable.motions.readers; "
            "print('NUMBA_CACHE_DIR' in os.environ, 'shaketable._numba_cache' in sys.modules)")
    assert _probe(code) == "False False"


def test_the_first_kernel_package_sets_the_cache_folder() -> None:
    code = "import os, shaketable.plants.pmsm; print(os.environ['NUMBA_CACHE_DIR'])"
    folder = Path(_probe(code))
    assert folder.name == _numba_cache.fingerprint()
    assert folder.parent.name == "numba"
