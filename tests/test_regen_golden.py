"""tools/regen_golden.py: the next version's file, its provenance, the old file removed."""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _tool():
    spec = importlib.util.spec_from_file_location("regen_golden", ROOT / "tools/regen_golden.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_regenerate_writes_the_next_version_with_its_commit_and_settings(tmp_path):
    tool = _tool()
    (stored,) = tool.stored_files()
    shutil.copy(stored, tmp_path / stored.name)
    version = int(np.load(stored)["meta/version"])
    path = tool.regenerate(tmp_path)
    assert path.name == f"golden_loop_v{version + 1}.npz"
    assert [p.name for p in tool.stored_files(tmp_path)] == [path.name]
    data = np.load(path)
    assert int(data["meta/version"]) == version + 1
    commit = str(data["meta/commit"])
    assert len(commit.removesuffix("-dirty")) == 40 and int(commit[:40], 16) >= 0
    assert json.loads(str(data["meta/cases"])) == tool.CASES
    for case in tool.CASES:
        key = tool.case_key(case)
        assert data[f"{key}/ref"].shape[0] == 3
        for name in json.loads(str(data["meta/signals"])):
            assert data[f"{key}/{name}"].shape == data[f"{key}/ref"].shape[1:]


def test_help_says_what_the_tool_does(capsys):
    tool = _tool()
    with pytest.raises(SystemExit) as stop:
        tool.main(["--help"])
    assert stop.value.code == 0
    assert "Regenerate the golden runs" in capsys.readouterr().out
