"""The verdict matrix a report opens with: per case, each claim of the paper judged on the
95 % paired interval over runs (metrics/statistics.py): agrees, differs or not resolved.

Every column holds one claim, the paper's proposed configuration (FSMC+AUKF) beating its
baseline (PID), judged on the paper's metrics and on the lab's: the paper reports 45-60 % lower
RMSE (Tables 4-5), an FSMC command 67 % below the SMC's (Table 6), and a cost of 0.19 against
0.12 (Table 7). The two configurations are found by their controller and estimator, never by a
list of names, so a scenario or campaign may add or rename configurations freely.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from shaketable.report.numbers import fmt, fmt_signed, is_near_zero, relative_pct, typical_scale

if TYPE_CHECKING:
    import pandas as pd


@dataclass(frozen=True)
class Claim:
    """A column: the metric, its header, and whether lower is better."""

    key: str
    header: str
    unit: str
    lower_is_better: bool = True
    points: bool = False  # a share in %: its difference is told in percentage points


# The paper's quantities first, the acceleration in the lab's band beside the raw one, then the
# lab's spectrum tolerance (SRP 3.7.1's -10/+30 %, metrics/band.py).
TRACKING_CLAIMS = (
    Claim("rmse_displacement_mm", "displacement RMSE", "mm"),
    Claim("rmse_velocity_mm_s", "velocity RMSE", "mm/s"),
    Claim("nrmse_acceleration_band_pct", "acceleration in band (NRMSE)", "%"),
    Claim("rmse_acceleration_m_s2", "acceleration raw (RMSE)", "m/s²"),
    Claim("spectrum_within_tolerance_pct", "PSa within -10/+30 %", "%", lower_is_better=False,
          points=True),
)
CHATTERING = Claim("chattering_rms_10_15s", "chattering (RMS command)", "N m")
COST = Claim("cost_us", "cost per step", "us")
HEADERS = (*(c.header for c in TRACKING_CLAIMS), CHATTERING.header, COST.header)

MARK = {"agree": "✓ agrees", "differ": "✗ differs", "unresolved": "~ not resolved",
        "absent": "–"}
LEGEND = ("✓ agrees: {proposed} better than {baseline}, the 95 % paired interval excluding 0; "
          "✗ differs: worse, the interval excluding 0; ~ not resolved: the interval covers 0 or "
          "there are too few runs. Figures: {proposed} - {baseline} in % of {baseline} (PSa: "
          "percentage points) [95 % interval].")


@dataclass(frozen=True)
class Cell:
    """A cell of the matrix: its verdict and the figure behind it."""

    state: str  # a key of MARK
    figure: str = ""

    def markdown(self) -> str:
        return MARK[self.state] + (f": {self.figure}" if self.figure else "")


ABSENT = Cell("absent")


def paper_pair(configs: list[tuple[str, str, str]]) -> tuple[str, str] | None:
    """The paper's baseline and proposed configuration among the run set's.

    Parameters
    ----------
    configs : list of (str, str, str)
        (name, controller, estimator) of each configuration, in the definition's order.

    Returns
    -------
    (str, str) or None
        (baseline, proposed): the PID without a filter (else the first PID) and the first FSMC
        with the AUKF; None when the run set lacks either.
    """
    base = next((n for n, c, e in configs if c == "pid" and e == "none"),
                next((n for n, c, _ in configs if c == "pid"), None))
    prop = next((n for n, c, e in configs if c == "fsmc" and e == "aukf"), None)
    return (base, prop) if base and prop else None


@dataclass(frozen=True)
class Difference:
    """``a`` - ``b`` on one metric: % of b's mean (percentage points for a share), its 95 %
    interval (None when there is none), the verdict and the pairs."""

    estimate: float | None
    low: float | None
    high: float | None
    verdict: str
    pairs: int


def relative_difference(runs: pd.DataFrame, claim: Claim, a: str, b: str
                        ) -> Difference | None:
    """``a`` against ``b`` on one metric, paired over runs.

    Parameters
    ----------
    runs : pandas.DataFrame
        A row per run: config, record, structure, seed (plant_seed where drawn) and the metric.
    claim : Claim
        The metric and whether lower is better.
    a, b : str
        The configurations; ``b`` is the reference of the percentage.

    Returns
    -------
    Difference or None
        None when either did not run the metric. Its estimate is None when b's mean is zero
        within the noise of the metric (below NEAR_ZERO of its median magnitude over runs): a
        ratio to it means nothing.
    """
    from shaketable.metrics.statistics import compare_pair

    if claim.key not in runs.columns or not {a, b} <= set(runs["config"]):
        return None
    cmp = compare_pair(runs, claim.key, a, b, lower_is_better=claim.lower_is_better)
    iv = cmp.interval
    if iv.n == 0:
        return None
    if claim.points:
        vals = [v if math.isfinite(v) else None for v in (iv.estimate, iv.low, iv.high)]
    else:
        ref = float(runs.loc[runs["config"] == b, claim.key].mean())
        scale = typical_scale(runs[claim.key])
        vals = [relative_pct(v, ref, scale) for v in (iv.estimate, iv.low, iv.high)]
    return Difference(*vals, cmp.verdict, iv.n)


def claim_cell(runs: pd.DataFrame, claim: Claim, proposed: str, baseline: str) -> Cell:
    """The paper's claim on one metric, ``proposed`` better than ``baseline``, as a cell:
    agrees, differs or not resolved on relative_difference's interval, with its figure."""
    d = relative_difference(runs, claim, proposed, baseline)
    if d is None:
        return ABSENT
    state = {"a better": "agree", "b better": "differ"}.get(d.verdict, "unresolved")
    if d.estimate is None:
        return Cell(state, f"n/a, {baseline}'s value is below the noise")
    unit = " pp" if claim.points else " %"
    figure = f"{fmt_signed(d.estimate)}{unit}"
    figure += (f" [{fmt_signed(d.low)}, {fmt_signed(d.high)}]" if d.low is not None
               and d.high is not None else f", no interval ({d.pairs} pairs)")
    return Cell(state, figure)


def chattering_cell(runs: pd.DataFrame, fsmc: str, smc: str) -> Cell:
    """Table 6's claim: the FSMC's RMS command below the SMC's, on the same runs' seeds."""
    cell = claim_cell(runs, CHATTERING, fsmc, smc)
    return cell if cell.state == "absent" else Cell(cell.state, cell.figure + " vs " + smc)


# Timings of one control step differ between machines and compilers by about this factor: a
# cost ratio within it of the paper's is the same claim.
COST_FACTOR = 2.0


def cost_cell(costs: dict[str, float], proposed: str, baseline: str,
              paper_ratio: float | None) -> Cell:
    """Table 7's claim, the proposed configuration's cost a modest multiple of the baseline's
    (0.19 against 0.12, x1.6): one timing each, no interval, so the cell agrees when our ratio
    lies within COST_FACTOR of the paper's and differs otherwise."""
    p, b = costs.get(proposed), costs.get(baseline)
    if not p or not b or is_near_zero(b, p) or not paper_ratio:
        return ABSENT
    ratio = p / b
    state = "agree" if 1 / COST_FACTOR <= ratio / paper_ratio <= COST_FACTOR else "differ"
    return Cell(state, f"x{fmt(ratio, 2)} (paper x{fmt(paper_ratio, 2)})")


def matrix_markdown(rows: list[tuple[str, list[Cell]]], proposed: str, baseline: str
                    ) -> list[str]:
    """The matrix as Markdown lines, its legend below it."""
    lines = ["| case | " + " | ".join(HEADERS) + " |", "|---|" + "---|" * len(HEADERS)]
    lines += [f"| {case} | " + " | ".join(c.markdown() for c in cells) + " |"
              for case, cells in rows]
    return [*lines, "", LEGEND.format(proposed=proposed, baseline=baseline)]


def tracking_cells(runs: pd.DataFrame, proposed: str, baseline: str) -> list[Cell]:
    """claim_cell for each of TRACKING_CLAIMS."""
    return [claim_cell(runs, c, proposed, baseline) for c in TRACKING_CLAIMS]


def findings(rows: list[tuple[str, list[Cell]]]) -> list[str]:
    """A sentence per column: in how many cases the paper's claim agrees, differs, or is not
    resolved."""
    out = []
    for i, header in enumerate(HEADERS):
        states = [cells[i].state for _, cells in rows if cells[i].state != "absent"]
        if not states:
            continue
        counts = [f"{word} in {states.count(s)}" for s, word in
                  (("agree", "agrees"), ("differ", "differs"),
                   ("unresolved", "is not resolved")) if states.count(s)]
        said = counts[0] if len(counts) == 1 else ", ".join(counts[:-1]) + " and " + counts[-1]
        out.append(f"- {header[0].upper()}{header[1:]}: the claim {said} of {len(states)} "
                   f"case{'s' * (len(states) > 1)}.")
    return out


def summary(rows: list[tuple[str, list[Cell]]]) -> list[dict[str, Any]]:
    """The matrix for results.json / summary.json."""
    return [{"case": case, **{h: {"state": c.state, "figure": c.figure}
                              for h, c in zip(HEADERS, cells, strict=True)}}
            for case, cells in rows]
