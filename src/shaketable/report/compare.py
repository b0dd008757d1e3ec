"""The comparison's report: Tables 4-7 beside the paper's, figures, report.md/html, JSON.

Beside the paper's configurations stand the lab's (issue 12): TVC, and TVC and FSMC+AUKF on the
drive iterated for each record. The report says in words which of them beats FSMC+AUKF, on the
same paired intervals as the paper's rankings, and shows each drive's iteration history.
The rows it tabulates come from compare_rows.py, the statements in words from verdicts.py.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from shaketable.experiment.q_tuning import q_label
from shaketable.experiment.scenarios import chattering_config_name
from shaketable.report.compare_rows import aggregate, chattering_summary
from shaketable.report.fault_table import fault_section
from shaketable.report.html_page import write_outputs
from shaketable.report.verdicts import agreement, lab_statements


def _fmt(v: Any, sd: Any = None, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "n/a"
    s = f"{v:.{digits}g}"
    # A spread below rounding (identical runs, e.g. a controller that ignores the noisy sensor)
    # is no spread.
    return f"{s} ± {sd:.2g}" if sd and sd > 1e-9 * abs(v) else s


def tracking_table(rows: list[dict[str, Any]], structure: bool, paper: dict[str, Any],
                   configs: list[str]) -> str:
    key = "table5" if structure else "table4"
    # A run stopped by a limit switch is in the means (its errors up to the stop): the stops
    # column says how many of the seeds that is.
    lines = ["| record | configuration | safety stops | displacement RMSE (mm) | "
             "velocity RMSE (mm/s) | NRMSE a in band (%) | PSa in -10/+30 % (%) | "
             "acceleration RMSE raw (m/s²) | NRMSE a raw (%) | "
             "PSa in ±10 % raw (%) | PGA ratio raw | paper (d, v, a) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for record in dict.fromkeys(r["motion"] for r in rows):
        for cfg in configs:
            r = next((x for x in rows if x["motion"] == record and x["structure"] == structure
                      and x["config"] == cfg), None)
            if r is None:
                continue
            pv = paper.get(key, {}).get(record, {}).get(cfg)
            lines.append(
                f"| {record} | {cfg} | {r['safety_stops']} of {r['seeds']}"
                f" | {_fmt(r['rmse_displacement_mm'], r['rmse_displacement_mm_std'])}"
                f" | {_fmt(r['rmse_velocity_mm_s'], r['rmse_velocity_mm_s_std'])}"
                f" | {_fmt(r['nrmse_acceleration_band_pct'], r['nrmse_acceleration_band_pct_std'])}"
                f" | {_fmt(r['spectrum_within_tolerance_pct'])}"
                f" | {_fmt(r['rmse_acceleration_m_s2'], r['rmse_acceleration_m_s2_std'])}"
                f" | {_fmt(r['nrmse_acceleration_pct'])}"
                f" | {_fmt(r['spectrum_within_10pct_pct'])} | {_fmt(r['pga_ratio'])}"
                f" | {', '.join(str(v) for v in pv) if pv else '-'} |")
    return "\n".join(lines)


def iteration_table(iterations: list[dict[str, Any]], rows: list[dict[str, Any]]) -> str:
    """Each iterated drive: its first and best pass (on the iteration's own seeds), the passes
    run, the time it took, and what the comparison's seeds then measured with it."""
    lines = ["| record | case | configuration | passes (seeds) | first pass: NRMSE a / PSa in "
             "±10 % | best pass: NRMSE a / PSa | comparison (mean of seeds): NRMSE a / PSa | "
             "identify (s, once for all records) | iterate (s) |",
             "|---|---|---|---|---|---|---|---|---|"]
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
            f" | {len(hist)} ({seeds}) | {_fmt(first['nrmse_acceleration_pct'])} % / "
            f"{_fmt(first['psa_within_10pct'])} % | {_fmt(best['nrmse_acceleration_pct'])} % / "
            f"{_fmt(best['psa_within_10pct'])} % (pass {best['pass']}) | "
            f"{_fmt(row.get('nrmse_acceleration_pct'))} % / "
            f"{_fmt(row.get('spectrum_within_10pct_pct'))} % | "
            f"{_fmt(it.get('identify_wall_time_s'))} | {_fmt(it.get('iterate_wall_time_s'))} |")
    return "\n".join(lines)


def build_report(sc: Any, results: list[dict[str, Any]], scales: dict[str, tuple[float, str]],
                 costs: dict[str, float], notes: list[str], paper: dict[str, Any],
                 out_dir: Path, *, seeds: int, duration_s: float,
                 records: dict[str, str], iterations: list[dict[str, Any]] | None = None,
                 fault_study: dict[str, Any] | None = None) -> dict[str, Any]:
    """Write figures, report.md, report.html and results.json; return the summary.
    ``iterations``: the summary of each iterated drive (campaign/iteration.py);
    ``fault_study``: experiment/fault_study.py's result, a section of its own."""
    from shaketable.report.plots import comparison_figure, spectra_figure

    rows = aggregate(results)
    configs = [c.name for c in sc.configs]

    smc_names = [chattering_config_name(c, sc.chattering_estimator)
                 for c in sc.chattering_controllers]
    fsmc_name = next((c.name for c in sc.configs if c.controller == "fsmc"
                      and c.estimator == sc.chattering_estimator
                      and getattr(c, "drive", "record") == "record"), "")
    chat = chattering_summary(rows, sc.chattering_record, smc_names, fsmc_name)
    figs_dir = out_dir / "figures"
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
                                   f"5 % damped PSa, {record} {case}")
                figures.append((f"Response spectra: {tag}", str(p.relative_to(out_dir))))

    paper_v = {"SMC": paper.get("table6", {}).get("smc_v", "-"),
               "FSMC": paper.get("table6", {}).get("fsmc_v", "-")}
    cost_lines = ["| configuration | us per control step | ratio to PID | paper |",
                  "|---|---|---|---|"]
    for name, us in costs.items():
        ratio = us / costs["PID"] if costs.get("PID") else float("nan")
        cost_lines.append(f"| {name} | {us:.3g} | {ratio:.2f} | "
                          f"{paper.get('table7', {}).get(name, '-')} |")
    scale_lines = [f"- {k}: {records[k]} scaled by {f:.4g} (binding limit: {b})"
                   for k, (f, b) in scales.items()]
    statements = agreement(rows, paper, chat, costs, results)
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
        *lab,
        "",
        "Each iterated drive, its iteration on its own seeds, and what the comparison then "
        "measured with it (acceleration NRMSE; PSa ordinates 0.05-2 s within ±10 %):",
        "",
        iteration_table(iterations, rows) if iterations else "(no iterated drive was stored)",
        "",
    ]
    md = "\n".join([
        "# shaketable: the paper's evaluation, regenerated",
        "",
        f"Each record x {{bare, 11.9 kg structure}} x {len(configs)} configurations x {seeds} "
        f"seeds, {duration_s:g} s of each record, on the twin (docs/evaluation.md). All filters "
        f"start from R = {sc.r0_factor:g} x the truth and Q = {q_label(sc.q0_factor)}. Values are "
        "mean ± standard deviation over seeds; the paper's values (experimental, units not "
        "stated, read as mm, mm/s, m/s²) stand beside them for reference. The acceleration is "
        f"judged as labs judge it, both signals band-passed to {sc.band_hz[0]:g}-"
        f"{sc.band_hz[1]:g} Hz (zero-phase Butterworth; the spectrum's ordinates in that band "
        "within -10 %/+30 %), and raw at 1 kHz as the paper does (docs/evaluation.md).",
        "",
        *scale_lines,
        *(f"- note: {n}" for n in notes),
        "",
        "## Table 4: RMSE without structure",
        "",
        tracking_table(rows, False, paper, configs),
        "",
        "## Table 5: RMSE with the 11.9 kg structure",
        "",
        tracking_table(rows, True, paper, configs),
        "",
        "## Table 6: chattering of the supervisory command, 10-15 s",
        "",
        "| controller | RMS command (N m) | RMS above 25 Hz (N m) | power above 25 Hz (%) |"
        " paper RMS (V) |",
        "|---|---|---|---|---|",
        *(f"| {r['config']} | {_fmt(r['rms'], r['rms_std'])} | "
          f"{_fmt(r['hf_rms'], r['hf_rms_std'])} | {_fmt(r['hf_power_pct'])} | "
          f"{paper_v.get(r['config'].split('+')[0], '-')} |" for r in chat["table"]),
        "",
        f"Relative reduction of the RMS command, FSMC against {chat.get('smc_config', 'SMC')}: "
        f"{_fmt(chat.get('reduction_pct'))} % (the paper: 67 %); of its part above 25 Hz: "
        f"{_fmt(chat.get('hf_reduction_pct'))} %.",
        "",
        "## Table 7: computational cost",
        "",
        *cost_lines,
        "",
        "A configuration on an iterated drive runs the same control step as on the record; "
        "its offline identification and iteration time is in the iteration table below.",
        "",
        "## Where the results agree with the paper and where not",
        "",
        "Rankings and differences are judged on 95 % paired bootstrap intervals over seeds "
        "(BCa; metrics/statistics.py): \"~\" marks a tie, where the interval of the paired "
        "difference covers 0, so the seeds cannot tell the two apart.",
        "",
        *statements,
        "",
        *lab_section,
        *([] if fault_study is None else fault_section(fault_study)),
        "## Figures",
        "",
        *(f"![{cap}]({path})" for cap, path in figures),
        "",
    ])
    results_json = {"rows": rows, "chattering": chat, "cost_us": costs,
                    "scales": {k: {"factor": f, "binding_limit": b}
                               for k, (f, b) in scales.items()},
                    "notes": notes, "agreement": statements, "lab": lab,
                    "iterations": iterations, "seeds": seeds, "fault_study": fault_study,
                    "duration_s": duration_s,
                    "runs": [{k: v for k, v in r.items() if k not in ("signals",)}
                             for r in results]}
    paths = write_outputs(out_dir, md, results_json)
    return {"rows": rows, "chattering": chat, "cost_us": costs, "report": str(paths["md"]),
            "notes": notes, "lab": lab, "iterations": iterations, "fault_study": fault_study}
