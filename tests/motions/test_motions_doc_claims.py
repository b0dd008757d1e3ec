"""What docs/motions.md says the readers accept, they read; what it says `info` checks, it
checks."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from shaketable.motions import library

DOC = (Path(__file__).resolve().parents[2] / "docs" / "motions.md").read_text()
ACC_G = np.array([0.0, 0.01, -0.02, 0.015, -0.005, 0.0, 0.002, -0.001])


def _rows(sep: str, decimal: str) -> list[str]:
    return [sep.join(f"{v:.4f}".replace(".", decimal) for v in (0.01 * i, a))
            for i, a in enumerate(ACC_G)]


@pytest.mark.parametrize(("name", "text", "claim"), [
    ("spaces.txt", "\n".join(_rows("  ", ".")), "whitespace"),
    ("commas.txt", "\n".join(_rows(",", ".")), "a comma"),
    ("semicolons.txt", "\n".join(_rows(";", ",")), "a decimal comma when the separator"),
    ("tabs.txt", "\n".join(_rows("\t", ",")), "a tab"),
    ("header.txt", "Kobe, test record\nTime[s] Accel[g]\n" + "\n".join(_rows(" ", ".")),
     "a column header (`Time[s] Accel[g]`)"),
    ("commas.csv", "time,accel_g\n" + "\n".join(_rows(",", ".")), "Separated by commas"),
    ("europe.csv", "time;accel_g\n" + "\n".join(_rows(";", ",")), "semicolons with decimal"),
    ("bom.csv", "\ufefftime,accel_g\n" + "\n".join(_rows(",", ".")), "byte-order mark"),
])
def test_every_format_the_doc_lists_is_read(tmp_path, name, text, claim):
    assert claim in DOC
    f = tmp_path / name
    f.write_text(text + "\n", encoding="utf-8")
    gm = library.load(str(f))
    assert gm.dt_s == pytest.approx(0.01)
    np.testing.assert_allclose(gm.accel_m_s2 / 9.80665, ACC_G, atol=1e-9)


def test_info_checks_the_current_as_the_doc_says(cli_in_process):
    p = cli_in_process("motions", "info", "kobe", "--json")
    assert p.returncode == 0, p.stderr
    info = json.loads(p.stdout)
    assert info["envelope"]["current_checked"] is True
    assert 0 < info["fit"]["peaks"]["current"] <= info["envelope"]["current"]
    assert '"current_checked": true' in DOC and "not yet" not in DOC
