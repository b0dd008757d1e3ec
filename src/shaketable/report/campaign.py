"""The campaign report: per-configuration tables with bootstrap intervals, paired differences,
rankings with ties, the controller x estimator grid of a factorial, and the summary figure.

Intervals of a configuration's mean resample records (each record's runs together) when there
are several records, else runs; differences are paired over record, structure, seed and plant
draw (metrics/statistics.py).
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from typing import Any

from shaketable.experiment.output import json_safe
from shaketable.metrics.statistics import (
    MIN_RECORD_CLUSTERS,
    bootstrap_mean,
    compare_pair,
    rank_with_ties,
    ranking_text,
    resampling,
)

# (column, label, lower is better). The acceleration is judged in the lab's band first (the
# headline: labs filter the drivetrain's rattle out before they judge a test, metrics/band.py),
# then raw as the paper does.
TABLE_METRICS = (
    ("rmse_displacement_mm", "RMSE d (mm)", True),
    ("rmse_velocity_mm_s", "RMSE v (mm/s)", True),
    ("nrmse_acceleration_band_pct", "NRMSE a in band (%)", True),
    ("spectrum_within_tolerance_pct", "PSa in -10/+30 % (%)", False),
    ("rmse_acceleration_m_s2", "RMSE a raw (m/s²)", True),
    ("nrmse_acceleration_pct", "NRMSE a raw (%)", True),
    ("spectrum_within_10pct_pct", "PSa in ±10 % raw (%)", False),
)
# the factorial's single metric, and the first of the pairs' (the headline)
MAIN_METRIC = "nrmse_acceleration_band_pct"
PAIR_METRICS = (MAIN_METRIC, "rmse_displacement_mm", "rmse_acceleration_m_s2",
                "nrmse_acceleration_pct")
FIGURE_METRICS = [("nrmse_displacement_pct", "NRMSE displacement (%)"),
                  ("nrmse_acceleration_band_pct", "NRMSE acceleration in band (%)"),
                  ("nrmse_acceleration_pct", "NRMSE acceleration raw (%)")]


def _g(v: float, digits: int = 3) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{v:.{digits}g}"


def _ci(iv) -> str:
    if not math.isfinite(iv.low):
        return f"{_g(iv.estimate)} [n/a]"
    return f"{_g(iv.estimate)} [{_g(iv.low)}, {_g(iv.high)}]"


def _mean_interval(df, key: str, level: float):
    return bootstrap_mean(df[key].to_numpy(float), **resampling(df["record"].to_numpy()),
                          level=level)


def config_table(df, configs: list[str], level: float) -> tuple[str, list[dict[str, Any]]]:
    head = " | ".join(label for _, label, _ in TABLE_METRICS)
    lines = [f"| configuration | runs | safety stops | {head} |",
             "|---|---|---|" + "---|" * len(TABLE_METRICS)]
    rows = []
    for c in configs:
        sel = df[df["config"] == c]
        if sel.empty:
            continue
        stops = int((sel["safety_stop"].fillna("") != "").sum())
        cells, row = [], {"config": c, "runs": len(sel), "safety_stops": stops}
        for key, _, _ in TABLE_METRICS:
            iv = _mean_interval(sel, key, level)
            cells.append(_ci(iv))
            row[key] = iv.as_dict()
        rows.append(row)
        lines.append(f"| {c} | {len(sel)} | {stops} | " + " | ".join(cells) + " |")
    return "\n".join(lines), rows


def pairs_to_compare(df, configs: list[str]) -> tuple[list[tuple[str, str]], tuple[str, ...]]:
    """Every pair, or for a large factorial the pairs differing in one factor only (the
    controller's effect at a fixed estimator, the estimator's at a fixed controller) on the
    main metric, which keeps the table readable and the effects apart."""
    pairs = list(itertools.combinations(configs, 2))
    if len(configs) <= 8:
        return pairs, PAIR_METRICS
    parts = {c: df.loc[df["config"] == c, ["controller", "estimator"]].iloc[0].tolist()
             for c in configs}
    one = [(a, b) for a, b in pairs
           if (parts[a][0] == parts[b][0]) != (parts[a][1] == parts[b][1])]
    return one, (MAIN_METRIC,)


def pair_table(df, configs: list[str], level: float) -> tuple[str, list[dict[str, Any]]]:
    lines = ["| metric | A | B | mean A - B [CI] | A - B, % of B's mean [CI] | pairs | verdict |",
             "|---|---|---|---|---|---|---|"]
    rows = []
    pairs, metrics = pairs_to_compare(df, configs)
    for key in metrics:
        for a, b in pairs:
            cmp = compare_pair(df, key, a, b, level=level)
            iv = cmp.interval
            if iv.n == 0:
                continue
            verdict = {"a better": f"{a} lower", "b better": f"{b} lower",
                       "tied": "tied (interval covers 0)", "n/a": "n/a (too few pairs)"}
            ref = float(df.loc[df["config"] == b, key].mean())
            rel = (f"{100 * iv.estimate / ref:+.1f} [{100 * iv.low / ref:+.1f}, "
                   f"{100 * iv.high / ref:+.1f}]" if ref and math.isfinite(iv.low) else "n/a")
            lines.append(f"| {key} | {a} | {b} | {_ci(iv)} | {rel} | {iv.n} | "
                         f"{verdict[cmp.verdict]} |")
            rows.append({**cmp.as_dict(), "mean_b": ref})
    return "\n".join(lines), rows


def factorial_grid(df, key: str, configs: list[str]) -> str | None:
    first = {c: df.loc[df["config"] == c].iloc[0] for c in configs}  # in the definition's order
    ctrls = list(dict.fromkeys(r["controller"] for r in first.values()))
    ests = list(dict.fromkeys(r["estimator"] for r in first.values()))
    # Only where effects separate: an estimator seen with two controllers and vice versa.
    pairs = set(zip(df["controller"], df["estimator"], strict=True))
    if not (any(sum((c, e) in pairs for c in ctrls) > 1 for e in ests)
            and any(sum((c, e) in pairs for e in ests) > 1 for c in ctrls)):
        return None
    lines = ["| controller \\ estimator | " + " | ".join(ests) + " |",
             "|---|" + "---|" * len(ests)]
    for c in ctrls:
        cells = []
        for e in ests:
            v = df.loc[(df["controller"] == c) & (df["estimator"] == e), key]
            cells.append(_g(float(v.mean())) if len(v) else "-")
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_campaign_report(df, configs: list[str], out_dir: Path, *, title: str,
                          description: list[str], level: float = 0.95) -> dict[str, Any]:
    """report.md, summary.json and errors-by-configuration.png in ``out_dir``."""
    from shaketable.report.campaign_figure import error_distributions

    configs = [c for c in configs if c in set(df["config"])]
    md = [f"# {title}", "", *description, "",
          f"Values are means over runs with {100 * level:.0f} % bootstrap intervals (BCa; "
          f"records resampled as wholes when there are at least {MIN_RECORD_CLUSTERS}, else "
          "runs within each record). Differences are paired over "
          "record, structure, seed and plant draw; a pair is tied when its interval covers 0. "
          "Intervals are per pair, not corrected for the number of pairs.", ""]
    summary: dict[str, Any] = {"level": level, "cases": []}
    for structure in sorted(set(df["structure"])):
        case = df[df["structure"] == structure]
        label = "with the test structure" if structure else "bare table"
        table, rows = config_table(case, configs, level)
        pairs, pair_rows = pair_table(case, configs, level)
        rankings = {key: ranking_text(rank_with_ties(case, key, configs, lower_is_better=low))
                    for key, _, low in TABLE_METRICS}
        md += [f"## Configurations, {label}", "", table, "",
               "### Rankings, best first (~: tied)", "",
               *(f"- {k}: {v}" for k, v in rankings.items()), "",
               "### Paired differences", "", pairs, ""]
        grid = factorial_grid(case, MAIN_METRIC,
                              [c for c in configs if c in set(case["config"])])
        if grid:
            md += ["### Controller x estimator: mean NRMSE of acceleration in the lab's band "
                   "(%)", "", grid, ""]
        fig = error_distributions(
            case, configs, FIGURE_METRICS,
            out_dir / f"errors-by-configuration-{'structure' if structure else 'bare'}.png",
            f"Tracking error per run, {label} ({case['record'].nunique()} records)")
        md += [f"![Error distributions per configuration, {label}]({fig.name})", ""]
        summary["cases"].append({"structure": bool(structure), "configs": rows,
                                 "pairs": pair_rows, "rankings": rankings})
    (out_dir / "report.md").write_text("\n".join(md))
    (out_dir / "summary.json").write_text(json.dumps(json_safe(summary), indent=1) + "\n")
    return summary

