"""The public API (what ``shaketable``, ``shaketable.motions`` and ``shaketable.estimators``
export) is documented in numpydoc sections, and ``import shaketable`` stays light."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import re
import subprocess
import sys
from pathlib import Path

import pytest

import shaketable

# package -> whether its exported classes are checked too (the estimators' parameter classes
# document their fields in their own docstrings' prose)
EXPORTERS = {"shaketable": True, "shaketable.motions": True, "shaketable.estimators": False}


def _exports() -> list[tuple[str, str, object]]:
    out = []
    for package, classes in EXPORTERS.items():
        mod = importlib.import_module(package)
        for name in mod.__all__:
            obj = getattr(mod, name)
            if inspect.isfunction(obj) or (classes and inspect.isclass(obj)):
                out.append((package, name, obj))
    return out


def _section(doc: str, title: str) -> bool:
    return f"\n{title}\n{'-' * len(title)}\n" in f"\n{doc}\n"


@pytest.mark.parametrize(("package", "name", "obj"), _exports(),
                         ids=lambda v: v if isinstance(v, str) else "")
def test_public_names_have_numpydoc_sections(package: str, name: str, obj: object) -> None:
    doc = inspect.getdoc(obj) or ""
    assert doc, f"{package}.{name} has no docstring"
    if inspect.isclass(obj):
        assert _section(doc, "Attributes") or _section(doc, "Parameters"), (
            f"{package}.{name}: no Attributes or Parameters section")
        if dataclasses.is_dataclass(obj):
            documented = re.findall(r"^(\w[\w, ]*) :", doc, re.MULTILINE)
            names = {n.strip() for line in documented for n in line.split(",")}
            missing = [f.name for f in dataclasses.fields(obj) if f.name not in names]
            assert not missing, f"{package}.{name}: fields not documented: {missing}"
        return
    sig = inspect.signature(obj)
    if sig.parameters:
        assert _section(doc, "Parameters"), f"{package}.{name}: no Parameters section"
        documented = doc.split("Parameters\n----------\n", 1)[1]
        for p in sig.parameters.values():
            shown = f"**{p.name}" if p.kind is p.VAR_KEYWORD else p.name
            assert shown in documented, f"{package}.{name}: parameter {p.name} not documented"
    if sig.return_annotation not in (None, "None", inspect.Signature.empty):
        assert _section(doc, "Returns"), f"{package}.{name}: no Returns section"


def test_the_section_check_tells_a_missing_section() -> None:
    assert _section("Run it.\n\nReturns\n-------\nint\n    The count.", "Returns")
    assert not _section("Run it.\n\nReturns: the count.", "Returns")


def test_the_top_level_names_are_the_run_path() -> None:
    from shaketable.sim import config, reference, result, runner

    assert shaketable.simulate is runner.simulate
    assert shaketable.load_config is config.load_config
    assert shaketable.prepare_reference is reference.prepare_reference
    assert shaketable.RunResult is result.RunResult
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        _ = shaketable.nothing


def test_import_shaketable_loads_no_kernel_package() -> None:
    code = ("import sys, shaketable; "
            "print(sorted(m for m in sys.modules if m.startswith('shaketable.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "['shaketable._lazy']"  # the names' lazy import, and nothing else


def test_the_package_says_it_is_typed() -> None:
    assert (Path(shaketable.__file__).parent / "py.typed").is_file()
