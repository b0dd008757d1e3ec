"""The comparison's report: the verdict matrix first, then the rankings as figures, Tables 4-7
beside the paper's with the best value bold, and the long text in an appendix.

Beside the paper's configurations stand the lab's: TVC, and TVC and FSMC+AUKF on the drive
iterated for each record. The appendix tabulates which of them beats FSMC+AUKF, on the same
paired intervals as the paper's rankings, and each drive's iteration history. The rows come
from compare_rows.py, the verdicts from matrix.py and verdicts.py.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from shaketable.report import matrix
from shaketable.report.compare_rows import aggregate, chattering_summary, seed_frame
from shaketable.report.fault_table import fault_section
from shaketable.report.html_page import APPENDIX_END, appendix_start, write_outputs
from shaketable.report.numbers import fmt, fmt_sd, relative_pct, window_text
from shaketable.report.pointing import LEGEND, best_of, point, resolved_against
from shaketable.report.verdicts import (
    agreement,
    case_label,
    lab_pairs,
    lab_statements,
    lab_table,
    ranking_rows,
    ranking_table,
)
from shaketable.studies.q_tuning import q_label
from shaketable.studies.scenarios import chattering_config_name

# Tables 4 and 5: (metric, header, better, with its spread over seeds)
TRACKING_COLUMNS = (
    ("rmse_displacement_mm", "displacement RMSE (mm)", "lower", True),
    ("rmse_velocity_mm_s", "velocity RMSE (mm/s)", "lower", True),
    ("nrmse_acceleration_band_pct", "NRMSE a in band (%)", "lower", True),
    ("spectrum_within_tolerance_pct", "PSa in -10/+30 % (%)", "higher", False),
    ("rmse_acceleration_m_s2", "acceleration RMSE raw (m/s²)", "lower", True),
    ("nrmse_acceleration_pct", "NRMSE a raw (%)", "lower", False),
    ("spectrum_within_10pct_pct", "PSa in ±10 % raw (%)", "higher", False),
    ("pga_ratio", "PGA ratio raw", "one", False),
)


def tracking_table(rows: list[dict[str, Any]], structure: bool, paper: dict[str, Any],
                   configs: list[str], runs=None, baseline: str | None = None) -> str:
    """Table 4 (bare) or 5 (``structure``): per record and configuration the means ± SD over
    seeds, the best of each column within a record bold, and the mark where the paired
    interval against ``baseline`` over ``runs`` (a frame per run) excludes 0."""
    key = "table5" if structure else "table4"
    # A run stopped by a limit switch is in the means (its errors up to the stop): the stops
    # column says how many of the seeds that is.
    lines = ["| record | configuration | safety stops | "
             + " | ".join(h for _, h, _, _ in TRACKING_COLUMNS) + " | paper (d, v, a) |",
             "|---|---|---|" + "---:|" * len(TRACKING_COLUMNS) + "---|"]
    for record in dict.fromkeys(r["motion"] for r in rows):
        case = {r["config"]: r for r in rows if r["motion"] == record
                and r["structure"] == structure and r["config"] in configs}
        sel = None if runs is None else runs[(runs["record"] == record)
                                             & (runs["structure"] == structure)]
        marks = {}
        for col, _, better, _ in TRACKING_COLUMNS:
            best = best_of({c: r[col] for c, r in case.items()}, better)
            resolved = (set() if better == "one" else
                        resolved_against(sel, col, configs, baseline, better == "lower"))
            marks[col] = (best, resolved)
        for cfg in configs:
            r = case.get(cfg)
            if r is None:
                continue
            cells = []
            for col, _, _, spread in TRACKING_COLUMNS:
                text = fmt_sd(r[col], r.get(f"{col}_std")) if spread else fmt(r[col])
                best, resolved = marks[col]
                cells.append(point(text, cfg in best, cfg in resolved))
            pv = paper.get(key, {}).get(record, {}).get(cfg)
            lines.append(f"| {record} | {cfg} | {r['safety_stops']} of {r['seeds']} | "
                         + " | ".join(cells)
                         + f" | {', '.join(str(v) for v in pv) if pv else '-'} |")
    return "\n".join(lines)


def iteration_table(iterations: list[dict[str, Any]], rows: list[dict[str, Any]]) -> str:
    """Each iterated drive: its first and best pass (on the iteration's own seeds), the passes
    run, the time it took, and what the comparison's seeds then measured with it."""
    lines = ["| record | case | configuration | passes (seeds) | first pass: NRMSE a (%) / PSa "
             "in ±10 % (%) | best pass: NRMSE a (%) / PSa (%) | comparison (mean of seeds): "
             "NRMSE a (%) / PSa (%) | identify (s, once for all records) | iterate (s) |",
             "|---|---|---|---|---|---|---|---:|---:|"]
    for it in iterations:
        hist = it.get("history") or []
        if not hist:
            continue
        first, best = hist[0], hist[it.get("best_pass", -1)]
        row = next((r for r in rows if r["motion"] == it["record"]
                    and r["structure"] == it["structure"] and r["config"] == it["config"]), {})
        seeds = f"{hist[0]['seed']}-{hist[-1]['seed']}" if len(hist) > 1 else str(hist[0]["seed"])
        lines.append(
            f"| {it['record']} | {'structure' if it['structure'] else 'bare'} | {it['config']}"
            f" | {len(hist)} ({seeds}) | {fmt(first['nrmse_acceleration_pct'])} / "
            f"{fmt(first['psa_within_10pct'])} | {fmt(best['nrmse_acceleration_pct'])} / "
            f"{fmt(best['psa_within_10pct'])} (pass {best['pass']}) | "
            f"{fmt(row.get('nrmse_acceleration_pct'))} / "
            f"{fmt(row.get('spectrum_within_10pct_pct'))} | "
            f"{fmt(it.get('identify_wall_time_s'))} | {fmt(it.get('iterate_wall_time_s'))} |")
    return "\n".join(lines)


def chattering_table(chat: dict[str, Any], paper_v: dict[str, Any]) -> str:
    """Table 6, each controller against the first SMC; a change relative to a part that is
    zero within the noise is n/a, said so."""
    ref = chat["table"][0] if chat["table"] else None
    name = ref["config"] if ref else "SMC"
    lines = ["| controller | RMS command (N m) | RMS above 25 Hz (N m) | power above 25 Hz (%) | "
             f"RMS against {name} (%) | above 25 Hz against {name} (%) | paper RMS (V) |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    best = best_of({r["config"]: r["rms"] for r in chat["table"]}, "lower")
    for r in chat["table"]:
        if r is ref:
            rel, rel_hf = "-", "-"
        else:
            d = relative_pct(_minus(r["rms"], ref["rms"]), ref["rms"])
            rel = "n/a" if d is None else f"{d:+.0f}"
            d_hf = relative_pct(_minus(r["hf_rms"], ref["hf_rms"]), ref["hf_rms"], ref["rms"])
            if d_hf is not None:
                rel_hf = f"{d_hf:+.0f}"
            elif r["hf_rms"] is None or ref["hf_rms"] is None or ref["rms"] is None:
                rel_hf = "n/a"  # not measured: a run shorter than the window
            else:
                rel_hf = f"n/a: {name}'s part above 25 Hz is below the noise"
        rms = point(fmt_sd(r["rms"], r["rms_std"]), r["config"] in best, False)
        lines.append(f"| {r['config']} | {rms} | {fmt_sd(r['hf_rms'], r['hf_rms_std'])} | "
                     f"{fmt(r['hf_power_pct'])} | {rel} | {rel_hf} | "
                     f"{paper_v.get(r['config'].split('+')[0], '-')} |")
    return "\n".join(lines)


def _minus(a: Any, b: Any) -> float | None:
    return None if a is None or b is None else a - b


def cost_table(costs: dict[str, float], paper: dict[str, Any], baseline: str | None) -> str:
    """Table 7: microseconds per control step and the ratio to the baseline's."""
    ref = costs.get(baseline) if baseline else None
    lines = [f"| configuration | us per control step | x {baseline or 'baseline'} | paper |",
             "|---|---:|---:|---:|"]
    best = best_of(costs, "lower")
    for name, us in costs.items():
        lines.append(f"| {name} | {point(fmt(us), name in best, False)} | "
                     f"{fmt(us / ref, 2) if ref else 'n/a'} | "
                     f"{paper.get('table7', {}).get(name, '-')} |")
    return "\n".join(lines)


def _cases(records, df) -> list[tuple[str, Any, str, bool]]:
    """(label, runs, record, structure) of each record x specimen that has runs."""
    out = []
    for record in records:
        for structure in (False, True):
            sel = df[(df["record"] == record) & (df["structure"] == structure)]
            if len(sel):
                out.append((case_label(record, structure), sel, record, structure))
    return out


def verdict_rows(cases, pair, chat_case, chat_pair, costs, paper: dict[str, Any]
                 ) -> list[tuple[str, list]]:
    """The matrix's rows: a case each (chattering where it was measured), then the cost."""
    base, prop = pair
    t7 = paper.get("table7", {})
    rows = []
    for label, runs, record, structure in cases:
        chat = (matrix.chattering_cell(runs, *chat_pair)
                if chat_pair and (record, structure) == chat_case else matrix.ABSENT)
        rows.append((label, [*matrix.tracking_cells(runs, prop, base), chat, matrix.ABSENT]))
    cost = matrix.cost_cell(costs, prop, base,
                            t7[prop] / t7[base] if t7.get(prop) and t7.get(base) else None)
    if cost.state != "absent":
        blank = [matrix.ABSENT] * (len(matrix.HEADERS) - 1)
        rows.append(("every case (one control step)", [*blank, cost]))
    return rows


def build_report(sc: Any, results: list[dict[str, Any]], scales: dict[str, tuple[float, str]],
                 costs: dict[str, float], notes: list[str], paper: dict[str, Any],
                 out_dir: Path, *, seeds: int, duration_s: float,
                 records: dict[str, str], iterations: list[dict[str, Any]] | None = None,
                 fault_study: dict[str, Any] | None = None) -> dict[str, Any]:
    """Write figures, report.md, report.html and results.json; return the summary.
    ``iterations``: the summary of each iterated drive (campaign/iteration.py);
    ``fault_study``: studies/fault_study.py's result, a section of its own."""
    from shaketable.figures.plots import comparison_figure, spectra_figure
    from shaketable.report.interval_figures import bars_figure, forest_figure

    rows = aggregate(results)
    df = seed_frame(results)
    configs = [c.name for c in sc.configs]
    pair = matrix.paper_pair([(c.name, c.controller, c.estimator) for c in sc.configs
                              if getattr(c, "drive", "record") == "record"])
    baseline = pair[0] if pair else None

    smc_names = [chattering_config_name(c, sc.chattering_estimator)
                 for c in sc.chattering_controllers]
    fsmc_name = next((c.name for c in sc.configs if c.controller == "fsmc"
                      and c.estimator == sc.chattering_estimator
                      and getattr(c, "drive", "record") == "record"), "")
    chat = chattering_summary(rows, sc.chattering_record, smc_names, fsmc_name)
    chat["window_s"] = list(sc.chattering_window_s)
    figs_dir = out_dir / "figures"
    cases = _cases(records, df) if len(df) else []
    verdict: list[str] = []
    matrix_rows: list[tuple[str, list]] = []
    top_figures: list[tuple[str, str]] = []
    if pair and cases:
        matrix_rows = verdict_rows(cases, pair, (sc.chattering_record, False),
                                   (fsmc_name, smc_names[0]) if smc_names and fsmc_name
                                   else None, costs, paper)
        verdict = matrix.matrix_markdown(matrix_rows, pair[1], pair[0])
        shown = [(label, runs) for label, runs, _, _ in cases]
        p = forest_figure(shown, configs, baseline, matrix.TRACKING_CLAIMS,
                          figs_dir / "paired-differences.png")
        top_figures.append((f"Paired differences against {baseline}, 95 % intervals "
                            "(filled: excludes 0)", str(p.relative_to(out_dir))))
    if cases:
        p = bars_figure([(label, runs) for label, runs, _, _ in cases], configs,
                        matrix.TRACKING_CLAIMS, figs_dir / "means.png")
        top_figures.append(("Means over seeds, 95 % intervals", str(p.relative_to(out_dir))))
    if not verdict:
        verdict = ["No verdict: the comparison lacks a PID or an FSMC+AUKF configuration."]

    figures: list[tuple[str, str]] = []
    fig_no = {("kobe", False): 3, ("chalfant", False): 4, ("kobe", True): 5,
              ("chalfant", True): 6}
    for record in records:
        for structure in (False, True):
            sel = [r for r in results if r["job"]["record"] == record
                   and r["job"]["structure"] == structure and "signals" in r]
            # the paper's figures: its adaptive filters on the record (not the iterated drive)
            sig = {r["job"]["config"]: r["signals"] for r in sel
                   if r["job"]["estimator"] in ("aekf", "aukf")
                   and not r["job"].get("drive_key")}
            tag = f"{record}-{'structure' if structure else 'bare'}"
            n = fig_no.get((record, structure))
            label = f"Figure {n}" if n else "Figure"
            if sig:
                p = comparison_figure(sig, figs_dir / f"tracking-{tag}.png",
                                      f"{label}: {record}, {'with' if structure else 'without'}"
                                      " structure: reference against FSMC+AEKF and FSMC+AUKF")
                figures.append((f"{label}: {tag}, reference against AEKF and AUKF runs",
                                str(p.relative_to(out_dir))))
            spec = {r["job"]["config"]: r["spectrum"] for r in sel}
            if spec:
                case = "with structure" if structure else "bare"
                p = spectra_figure(spec, figs_dir / f"spectra-{tag}.png",
                                   f"5 % damped PSa, {record} {case}", band_hz=sc.band_hz)
                figures.append((f"Response spectra: {tag}", str(p.relative_to(out_dir))))

    paper_v = {"SMC": paper.get("table6", {}).get("smc_v", "-"),
               "FSMC": paper.get("table6", {}).get("fsmc_v", "-")}
    # the records by name: a path of the machine that ran it means nothing to a reader
    scale_lines = [f"- {k}: {Path(records[k]).name} scaled by {fmt(f)} (binding limit: {b})"
                   for k, (f, b) in scales.items()]
    ranked = ranking_rows(rows, paper, results)
    statements = agreement(rows, paper, chat, costs, results, ranked)
    iterations = iterations or []
    lab = lab_statements(rows, results)
    lab_configs = [c.name for c in sc.configs if c.name not in paper.get("table7", {})]
    it_spec = getattr(sc, "iteration", None)
    lab_section = [] if not lab_configs else [
        "## The lab's practice beside the paper's",
        "",
        f"{', '.join(lab_configs)} are not in the paper: they are what a lab runs today "
        "(docs/workflow.md). TVC is three-variable control with Table 2's nominal model. An "
        "iterated drive is identified (white noise under the same controller, estimator and "
        "specimen) and iterated offline for each record on the same twin, as `shaketable "
        "iterate` does by default"
        + (f" (levels {', '.join(f'{v:g}' for v in it_spec.levels)}, {it_spec.iterations} "
           f"corrections after the first pass, stopping early as iterate does), on seeds "
           f"{it_spec.seed} and up; the evaluation "
           f"{'seed is 0' if seeds == 1 else f'seeds are 0-{seeds - 1}'}, so no drive is "
           "judged on the noise it was iterated on" if it_spec else "")
        + ". The best pass's drive is then played on every evaluation seed and measured "
        "against the record.",
        "",
        lab_table(lab_pairs(rows, results)),
        "",
        "Each iterated drive, its iteration on its own seeds, and what the comparison then "
        "measured with it (acceleration NRMSE; PSa ordinates 0.05-2 s within ±10 %):",
        "",
        iteration_table(iterations, rows) if iterations else "(no iterated drive was stored)",
        "",
    ]
    record_names = ", ".join(Path(records[k]).name for k in records)
    md = "\n".join([
        "# shaketable: the paper's evaluation, regenerated",
        "",
        f"{record_names} x {{bare, structure}} x {len(configs)} configurations x {seeds} "
        f"seeds, {duration_s:g} s each, on the twin. Setup in the appendix.",
        "",
        f"## Verdict: {pair[1]} against {pair[0]}" if pair else "## Verdict",
        "",
        *verdict,
        "",
        *matrix.findings(matrix_rows),
        "",
        *(f"![{cap}]({path})" for cap, path in top_figures),
        "",
        "## Table 4: RMSE without structure",
        "",
        tracking_table(rows, False, paper, configs, df if len(df) else None, baseline),
        "",
        "Mean ± SD over seeds. " + LEGEND.format(baseline=baseline or "the baseline"),
        "",
        "## Table 5: RMSE with the 11.9 kg structure",
        "",
        tracking_table(rows, True, paper, configs, df if len(df) else None, baseline),
        "",
        "## Table 6: chattering of the supervisory command, "
        f"{window_text(sc.chattering_window_s)}",
        "",
        chattering_table(chat, paper_v),
        "",
        "## Table 7: computational cost",
        "",
        cost_table(costs, paper, baseline),
        "",
        appendix_start("Appendix: setup, rankings, the lab's practice, figures"),
        "",
        "## Setup",
        "",
        f"Each record x {{bare, 11.9 kg structure}} x {len(configs)} configurations x {seeds} "
        f"seeds, {duration_s:g} s of each record, on the twin (docs/evaluation.md). All filters "
        f"start from R = {sc.r0_factor:g} x the truth and Q = {q_label(sc.q0_factor)}. Values are "
        "mean ± standard deviation over seeds; the paper's values (experimental, units not "
        "stated, read as mm, mm/s, m/s²) stand beside them for reference. The acceleration is "
        f"judged as labs judge it, both signals band-passed to {sc.band_hz[0]:g}-"
        f"{sc.band_hz[1]:g} Hz (zero-phase Butterworth; the spectrum's ordinates in that band "
        "within -10 %/+30 %), and raw at 1 kHz as the paper does (docs/evaluation.md). The "
        "verdict matrix judges the paper's proposed configuration against its baseline on each "
        "metric; the cost has one timing per configuration and no interval, so its cell agrees "
        f"when the ratio to {baseline} is within a factor {matrix.COST_FACTOR:g} of the "
        "paper's (timings differ between machines by about that much). "
        "A configuration on an iterated drive runs the same control step as on the record; its "
        "offline identification and iteration time is in the iteration table.",
        "",
        *scale_lines,
        *(f"- note: {n}" for n in notes),
        "",
        "## Where the results agree with the paper and where not",
        "",
        "Rankings and differences are judged on 95 % paired bootstrap intervals over seeds "
        "(BCa; metrics/statistics.py): \"~\" marks a tie, where the interval of the paired "
        "difference covers 0, so the seeds cannot tell the two apart. A pair of configurations "
        "agrees when the interval excludes 0 on the paper's side.",
        "",
        ranking_table(ranked) if ranked else "(no rankings: no runs)",
        "",
        *lab_section,
        *([] if fault_study is None else fault_section(fault_study)),
        "## Figures 3-6 and the response spectra",
        "",
        *(f"![{cap}]({path})" for cap, path in figures),
        "",
        APPENDIX_END,
        "",
    ])
    results_json = {"rows": rows, "chattering": chat, "cost_us": costs,
                    "scales": {k: {"factor": f, "binding_limit": b}
                               for k, (f, b) in scales.items()},
                    "notes": notes, "verdict_matrix": matrix.summary(matrix_rows),
                    "agreement": statements, "rankings": ranked, "lab": lab,
                    "iterations": iterations, "seeds": seeds, "fault_study": fault_study,
                    "duration_s": duration_s,
                    "runs": [{k: v for k, v in r.items() if k not in ("signals",)}
                             for r in results]}
    paths = write_outputs(out_dir, md, results_json)
    return {"rows": rows, "chattering": chat, "cost_us": costs, "report": str(paths["md"]),
            "notes": notes, "lab": lab, "iterations": iterations, "fault_study": fault_study}
