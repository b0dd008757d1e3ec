"""The run's NEES / NIS line says in words whether the filter is consistent."""

from __future__ import annotations

import math
import re

import pytest

from shaketable.cli._consistency import consistency_line, verdict


def _band(dof: int, n: int) -> tuple[float, float]:
    from scipy.stats import chi2  # the oracle; imported here: scipy.stats costs seconds

    lo, hi = chi2.ppf([0.025, 0.975], dof * n) / n
    return float(lo), float(hi)


def test_verdict_of_chi_square_means():
    lo, hi = _band(4, 300)
    consistent = 4.0  # the expected NEES of a consistent filter: its dof
    assert lo <= consistent <= hi and verdict(consistent, lo, hi) == "consistent"
    assert verdict(10 * consistent, lo, hi) == "inconsistent, over-confident"
    assert verdict(consistent / 10, lo, hi) == "inconsistent, pessimistic"
    assert verdict(hi, lo, hi) == verdict(lo, lo, hi) == "consistent"  # the band is closed
    assert verdict(math.nan, lo, hi) == "n/a"


def test_line_puts_a_verdict_beside_every_band():
    s = {"nees_mean": 1.84e3, "nees_mean_lo95": 3.53, "nees_mean_hi95": 4.5,
         "nis_mean": [1.0, math.nan, 0.2], "nis_mean_lo95": [0.98, math.nan, 0.98],
         "nis_mean_hi95": [1.02, math.nan, 1.02]}
    assert consistency_line(s).splitlines() == [
        "NEES 1.84e+03 (4 states; 95 % band [3.53, 4.5]): inconsistent, over-confident",
        "NIS encoder 1 (95 % band [0.98, 1.02]): consistent",
        "NIS camera nan (95 % band [nan, nan]): n/a",
        "NIS accelerometer 0.2 (95 % band [0.98, 1.02]): inconsistent, pessimistic"]


@pytest.mark.slow
def test_a_filter_run_prints_the_verdicts(tmp_path, cli_in_process):
    p = cli_in_process("run", "--estimator", "ekf", "--duration", "4", "--no-plot",
                       "--out", str(tmp_path / "r"))
    assert p.returncode == 0, p.stderr
    verdicts = r"(consistent|inconsistent, over-confident|inconsistent, pessimistic|n/a)"
    lines = p.stdout.splitlines()
    nees = [line for line in lines if line.startswith("NEES ")]
    assert len(nees) == 1
    assert re.fullmatch(rf"NEES \S+ \(4 states; 95 % band \[\S+, \S+\]\): {verdicts}", nees[0])
    nis = [line for line in lines if line.startswith("NIS ")]
    assert [line.split()[1] for line in nis] == ["encoder", "camera", "accelerometer"]
    assert all(re.fullmatch(rf"NIS \w+ \S+ \(95 % band \[\S+, \S+\]\): {verdicts}", line)
               for line in nis), nis
