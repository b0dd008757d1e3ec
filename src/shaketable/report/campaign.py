"""The campaign report: the verdict matrix first (the suite's summary per specimen), the
paired differences and means as figures, per-configuration tables with bootstrap intervals;
rankings, paired differences, the controller x estimator grid of a factorial and the error
distributions in a collapsible appendix.

Intervals of a configuration's mean resample records (each record's runs together) when there
are several records, else runs; differences are paired over record, structure, seed and plant
draw (metrics/statistics.py).
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path
from typing import Any

from shaketable.metrics.statistics import (
    MIN_RECORD_CLUSTERS,
    bootstrap_mean,
    compare_pair,
    rank_with_ties,
    ranking_text,
    resampling,
)
from shaketable.output.files import json_safe
from shaketable.report import matrix
from shaketable.report.html_page import APPENDIX_END, appendix_start, markdown_to_html
from shaketable.report.numbers import fmt, fmt_interval, relative_pct, typical_scale
from shaketable.report.pointing import LEGEND, best_of, point, resolved_against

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


def _ci(iv) -> str:
    return fmt_interval(iv.estimate, iv.low, iv.high)


def _mean_interval(df, key: str, level: float):
    return bootstrap_mean(df[key].to_numpy(float), **resampling(df["record"].to_numpy()),
                          level=level)


def config_table(df, configs: list[str], level: float, baseline: str | None = None
                 ) -> tuple[str, list[dict[str, Any]]]:
    """Each configuration's means with intervals; the best mean of a column bold, the mark
    where the paired interval against ``baseline`` excludes 0."""
    head = " | ".join(label for _, label, _ in TABLE_METRICS)
    lines = [f"| configuration | runs | safety stops | {head} |",
             "|---|---:|---:|" + "---:|" * len(TABLE_METRICS)]
    rows, cells_of = [], {}
    for c in configs:
        sel = df[df["config"] == c]
        if sel.empty:
            continue
        stops = int((sel["safety_stop"].fillna("") != "").sum())
        row = {"config": c, "runs": len(sel), "safety_stops": stops}
        for key, _, _ in TABLE_METRICS:
            row[key] = _mean_interval(sel, key, level)
        rows.append(row)
    for key, _, low in TABLE_METRICS:
        best = best_of({r["config"]: r[key].estimate for r in rows}, "lower" if low else "higher")
        resolved = resolved_against(df, key, configs, baseline, low)
        for r in rows:
            cells_of[(r["config"], key)] = point(_ci(r[key]), r["config"] in best,
                                                 r["config"] in resolved)
    for r in rows:
        lines.append(f"| {r['config']} | {r['runs']} | {r['safety_stops']} | "
                     + " | ".join(cells_of[(r["config"], k)] for k, _, _ in TABLE_METRICS)
                     + " |")
        for key, _, _ in TABLE_METRICS:
            r[key] = r[key].as_dict()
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
            # n/a where B's mean is zero within the noise of the metric
            scale = typical_scale(df[key])
            pct = [relative_pct(v, ref, scale) for v in (iv.estimate, iv.low, iv.high)]
            rel = ("n/a" if None in pct else
                   f"{pct[0]:+.1f} [{pct[1]:+.1f}, {pct[2]:+.1f}]")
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
            cells.append(fmt(float(v.mean())) if len(v) else "-")
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _pair_of(df, configs: list[str]) -> tuple[str, str] | None:
    first = {c: df.loc[df["config"] == c].iloc[0] for c in configs}
    return matrix.paper_pair([(c, r["controller"], r["estimator"]) for c, r in first.items()])


def _verdict(cases, df, configs: list[str]) -> tuple[list[str], list[tuple[str, list]]]:
    """The matrix's Markdown and rows: a row per specimen, the suite's runs together."""
    pair = _pair_of(df, configs)
    if pair is None:
        return ["No verdict: the campaign has no PID or no FSMC+AUKF configuration."], []
    base, prop = pair
    est = df.loc[df["config"] == prop, "estimator"].iloc[0]
    smc = next((c for c in configs if (df.loc[df["config"] == c, ["controller", "estimator"]]
                                       .iloc[0].tolist() == ["smc", est])), None)
    rows = []
    for label, case in cases:
        chat = matrix.chattering_cell(case, prop, smc) if smc else matrix.ABSENT
        rows.append((f"suite, {label}", [*matrix.tracking_cells(case, prop, base), chat,
                                         matrix.ABSENT]))
    return matrix.matrix_markdown(rows, prop, base), rows


def write_campaign_report(df, configs: list[str], out_dir: Path, *, title: str,
                          description: list[str], level: float = 0.95) -> dict[str, Any]:
    """Write the campaign's report.

    Parameters
    ----------
    df : pandas.DataFrame
        The store's runs (a row per run: config, controller, estimator, record, structure,
        seed, plant_seed, safety_stop and the metrics).
    configs : list of str
        The definition's configurations, in its order.
    out_dir : Path
        The campaign folder.
    title : str
        The report's heading.
    description : list of str
        The setup in words (lines of the appendix).
    level : float
        The intervals' confidence level.

    Returns
    -------
    dict
        summary.json's content: the verdict matrix and per specimen the configurations'
        intervals, the pairs and the rankings. report.md, report.html (self-contained) and the
        figures are written to ``out_dir``.
    """
    from shaketable.report.campaign_figure import error_distributions
    from shaketable.report.interval_figures import bars_figure, forest_figure

    configs = [c for c in configs if c in set(df["config"])]
    cases = [("with the test structure" if s else "bare table", df[df["structure"] == s])
             for s in sorted(set(df["structure"]))]
    verdict, matrix_rows = _verdict(cases, df, configs) if configs else (["No runs."], [])
    pair = _pair_of(df, configs) if configs else None
    baseline = pair[0] if pair else None
    md = [f"# {title}", "",
          f"{df['record'].nunique()} records x {len(configs)} configurations, {len(df)} runs. "
          "Setup in the appendix.", "",
          f"## Verdict: {pair[1]} against {pair[0]}" if pair else "## Verdict", "",
          *verdict, "", *matrix.findings(matrix_rows), ""]
    if pair:
        p = forest_figure(cases, configs, baseline, matrix.TRACKING_CLAIMS,
                          out_dir / "paired-differences.png")
        md.append(f"![Paired differences against {baseline}, 95 % intervals (filled: excludes "
                  f"0)]({p.name})")
    if configs:
        p = bars_figure(cases, configs, matrix.TRACKING_CLAIMS, out_dir / "means.png")
        md += [f"![Means over runs, 95 % intervals]({p.name})", ""]
    summary: dict[str, Any] = {"level": level, "cases": [],
                               "verdict_matrix": matrix.summary(matrix_rows)}
    appendix = ["## Setup", "", *description, "",
                f"Values are means over runs with {100 * level:.0f} % bootstrap intervals (BCa; "
                f"records resampled as wholes when there are at least {MIN_RECORD_CLUSTERS}, "
                "else runs within each record). Differences are paired over "
                "record, structure, seed and plant draw; a pair is tied when its interval "
                "covers 0. Intervals are per pair, not corrected for the number of pairs.", ""]
    for (label, case), structure in zip(cases, sorted(set(df["structure"])), strict=True):
        table, rows = config_table(case, configs, level, baseline)
        pairs, pair_rows = pair_table(case, configs, level)
        rankings = {key: ranking_text(rank_with_ties(case, key, configs, lower_is_better=low))
                    for key, _, low in TABLE_METRICS}
        md += [f"## Configurations, {label}", "", table, ""]
        if baseline:
            md += [LEGEND.format(baseline=baseline), ""]
        appendix += [f"## Rankings, {label}", "", "| metric | best first (~: tied) |",
                     "|---|---|", *(f"| {dict((k, h) for k, h, _ in TABLE_METRICS)[k]} | {v} |"
                                    for k, v in rankings.items()), "",
                     f"## Paired differences, {label}", "", pairs, ""]
        grid = factorial_grid(case, MAIN_METRIC,
                              [c for c in configs if c in set(case["config"])])
        if grid:
            appendix += [f"## Controller x estimator, {label}: mean NRMSE of acceleration in "
                         "the lab's band (%)", "", grid, ""]
        fig = error_distributions(
            case, configs, FIGURE_METRICS,
            out_dir / f"errors-by-configuration-{'structure' if structure else 'bare'}.png",
            f"Tracking error per run, {label} ({case['record'].nunique()} records)")
        appendix += [f"![Error distributions per configuration, {label}]({fig.name})", ""]
        summary["cases"].append({"structure": bool(structure), "configs": rows,
                                 "pairs": pair_rows, "rankings": rankings})
    md += [appendix_start("Appendix: setup, rankings, paired differences, distributions"), "",
           *appendix, APPENDIX_END, ""]
    text = "\n".join(md)
    (out_dir / "report.md").write_text(text)
    (out_dir / "report.html").write_text(markdown_to_html(text, out_dir))
    (out_dir / "summary.json").write_text(json.dumps(json_safe(summary), indent=1) + "\n")
    return summary
