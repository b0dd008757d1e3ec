"""The comparison's report: Tables 4-7 beside the paper's, figures, report.md/html, JSON.

Beside the paper's configurations stand the lab's (issue 12): TVC, and TVC and FSMC+AUKF on the
drive iterated for each record. The report says in words which of them beats FSMC+AUKF, on the
same paired intervals as the paper's rankings, and shows each drive's iteration history.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from shaketable.experiment.q_tuning import q_label
from shaketable.experiment.scenarios import METRIC_KEYS, chattering_config_name
from shaketable.report.html_page import write_outputs


def aggregate(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per record x structure x configuration: mean and spread over seeds."""
    groups: dict[tuple, list[dict[str, Any]]] = defaultdict(list)
    for r in results:
        j = r["job"]
        groups[(j["record"], j["structure"], j["config"])].append(r)
    rows = []
    for (record, structure, config), rs in groups.items():
        row: dict[str, Any] = {
            "motion": record, "motion_source": rs[0]["job"]["motion"],
            "structure": structure, "config": config, "seeds": len(rs),
            "scale_factor": rs[0]["job"]["scale"],
            "safety_stops": sum(1 for r in rs if r["safety_stop"]),
        }
        for key in METRIC_KEYS:
            vals = np.array([r["metrics"].get(key, np.nan) for r in rs], dtype=float)
            row[key] = float(np.nanmean(vals)) if np.isfinite(vals).any() else None
            row[f"{key}_std"] = (float(np.nanstd(vals, ddof=1)) if np.isfinite(vals).sum() > 1
                                 else 0.0)
        rows.append(row)
    return rows


def chattering_summary(rows: list[dict[str, Any]], record: str, smcs: list[str], fsmc: str
                       ) -> dict[str, Any]:
    """Table 6: the first SMC in ``smcs`` is the reference of the reduction."""
    def pick(cfg: str) -> dict[str, Any] | None:
        return next((r for r in rows if r["motion"] == record and not r["structure"]
                     and r["config"] == cfg), None)

    table = []
    for cfg in [*smcs, fsmc]:
        r = pick(cfg)
        if r is not None:
            table.append({"config": cfg,
                          "rms": r["chattering_rms_10_15s"],
                          "rms_std": r["chattering_rms_10_15s_std"],
                          "hf_rms": r["chattering_hf_rms_10_15s"],
                          "hf_rms_std": r["chattering_hf_rms_10_15s_std"],
                          "hf_power_pct": r["command_hf_power_pct"]})
    ref = pick(smcs[0]) if smcs else None
    fz = pick(fsmc)
    out: dict[str, Any] = {"smc": None, "fsmc": None, "reduction_pct": None, "unit": "N m",
                           "record": record, "table": table}
    if ref is None or fz is None or not ref["chattering_rms_10_15s"]:
        return out
    s_, f_ = ref["chattering_rms_10_15s"], fz["chattering_rms_10_15s"]
    out.update(smc=s_, fsmc=f_, reduction_pct=100.0 * (1.0 - f_ / s_),
               smc_config=smcs[0], fsmc_config=fsmc)
    if ref["chattering_hf_rms_10_15s"]:
        out["hf_reduction_pct"] = 100.0 * (1.0 - fz["chattering_hf_rms_10_15s"]
                                           / ref["chattering_hf_rms_10_15s"])
    return out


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
    lines = ["| record | configuration | displacement RMSE (mm) | velocity RMSE (mm/s) | "
             "acceleration RMSE (m/s²) | NRMSE a (%) | PSa in ±10 % (%) | PGA ratio | "
             "paper (d, v, a) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for record in dict.fromkeys(r["motion"] for r in rows):
        for cfg in configs:
            r = next((x for x in rows if x["motion"] == record and x["structure"] == structure
                      and x["config"] == cfg), None)
            if r is None:
                continue
            pv = paper.get(key, {}).get(record, {}).get(cfg)
            lines.append(
                f"| {record} | {cfg}"
                f" | {_fmt(r['rmse_displacement_mm'], r['rmse_displacement_mm_std'])}"
                f" | {_fmt(r['rmse_velocity_mm_s'], r['rmse_velocity_mm_s_std'])}"
                f" | {_fmt(r['rmse_acceleration_m_s2'], r['rmse_acceleration_m_s2_std'])}"
                f" | {_fmt(r['nrmse_acceleration_pct'])}"
                f" | {_fmt(r['spectrum_within_10pct_pct'])} | {_fmt(r['pga_ratio'])}"
                f" | {', '.join(str(v) for v in pv) if pv else '-'} |")
    return "\n".join(lines)


def seed_frame(results: list[dict[str, Any]]):
    """One row per run (record, structure, config, seed and the metrics) for the statistics."""
    import pandas as pd

    return pd.DataFrame([{"record": r["job"]["record"], "structure": r["job"]["structure"],
                          "config": r["job"]["config"], "seed": r["job"]["seed"],
                          **{k: r["metrics"].get(k) for k in METRIC_KEYS}} for r in results])


def _paper_order(paper: dict[str, Any], record: str, structure: bool, idx: int) -> dict[str, float]:
    vals = paper.get("table5" if structure else "table4", {}).get(record, {})
    return {k: v[idx] for k, v in vals.items()}


def ranking_statement(case_df, key: str, configs: list[str], paper_vals: dict[str, float]
                      ) -> str:
    """Our ranking with ties (paired bootstrap over seeds) against the paper's, judged pair by
    pair: a pair agrees when our interval excludes 0 on the paper's side, differs when it
    excludes 0 on the other side, and is unresolved when it covers 0."""
    from shaketable.metrics.statistics import compare_pair, rank_with_ties, ranking_text

    ours = ranking_text(rank_with_ties(case_df, key, configs))
    both = [c for c in configs if c in paper_vals]
    theirs = " < ".join(sorted(both, key=paper_vals.__getitem__))
    agree, differ, tied = [], [], []
    for i, a in enumerate(both):
        for b in both[i + 1:]:
            if paper_vals[a] == paper_vals[b]:
                continue
            verdict = compare_pair(case_df, key, a, b).verdict
            paper_a_better = paper_vals[a] < paper_vals[b]
            if verdict in ("tied", "n/a"):
                tied.append(f"{a} ~ {b}")
            elif (verdict == "a better") == paper_a_better:
                agree.append(f"{a}/{b}")
            else:
                differ.append(f"{a}/{b}")
    if not both:
        verdict_text = "no paper values to compare"
    elif differ:
        verdict_text = (f"differs: {', '.join(differ)} in the opposite order with an interval "
                        "excluding 0")
    elif tied:
        verdict_text = (f"agrees where resolved ({len(agree)} pairs); not resolved (interval "
                        f"covers 0): {', '.join(tied)}")
    else:
        verdict_text = f"agrees (all {len(agree)} pairs resolved)"
    return f"ours {ours}; paper {theirs or 'n/a'} - {verdict_text}"


def agreement(rows: list[dict[str, Any]], paper: dict[str, Any], chat: dict[str, Any],
              costs: dict[str, float], results: list[dict[str, Any]] | None = None
              ) -> list[str]:
    """Plain statements of where the regenerated results agree with the paper and where not,
    judged on 95 % paired bootstrap intervals over seeds ("~": tied, the interval covers 0)."""
    from shaketable.metrics.statistics import compare_pair

    df = seed_frame(results or [])
    lines = []
    quantities = (("rmse_displacement_mm", 0, "displacement"),
                  ("rmse_velocity_mm_s", 1, "velocity"),
                  ("rmse_acceleration_m_s2", 2, "acceleration"))
    for record in dict.fromkeys(r["motion"] for r in rows):
        for structure in (False, True):
            case = f"{record}, {'with structure' if structure else 'bare'}"
            sel = df[(df["record"] == record) & (df["structure"] == structure)] if len(df) \
                else df
            configs = [c for c in dict.fromkeys(sel["config"]) if not c.startswith("SMC")] \
                if len(sel) else []
            if not configs:
                continue
            for key, idx, label in quantities:
                text = ranking_statement(sel, key, configs,
                                         _paper_order(paper, record, structure, idx))
                lines.append(f"- {case}, {label} RMSE ranking (best first): {text}.")
            by = {r["config"]: r for r in rows if r["motion"] == record
                  and r["structure"] == structure}
            if "PID" in by and "FSMC+AUKF" in by and by["PID"]["rmse_acceleration_m_s2"]:
                p = by["PID"]["rmse_acceleration_m_s2"]
                cmp = compare_pair(sel, "rmse_acceleration_m_s2", "FSMC+AUKF", "PID")
                iv = cmp.interval
                change = 100 * iv.estimate / p
                ci = (f"95 % CI {100 * iv.low / p:+.0f} to {100 * iv.high / p:+.0f} %"
                      if np.isfinite(iv.low) else "no interval with one seed")
                word = {"a better": "a resolved difference", "b better": "a resolved difference",
                        "tied": "tied: the interval covers 0", "n/a": "not resolved"}
                lines.append(f"- {case}: FSMC+AUKF acceleration RMSE is "
                             f"{abs(change):.0f} % {'lower' if change < 0 else 'higher'} than "
                             f"PID's ({ci} of PID's, paired over seeds, {word[cmp.verdict]}; "
                             "the paper: 45-60 % lower).")
    if chat.get("reduction_pct") is not None:
        lines.append(f"- Chattering (Table 6): FSMC {chat['fsmc']:.3g} against "
                     f"{chat['smc_config']} {chat['smc']:.3g} {chat['unit']} RMS over 10-15 s, "
                     f"a {chat['reduction_pct']:.0f} % reduction (the paper: 67 %, in volts).")
        for row in chat["table"][1:-1]:
            if row["rms"]:
                lines.append(f"- Against {row['config']} ({row['rms']:.3g} {chat['unit']}) the "
                             f"FSMC's RMS command is {100 * (1 - chat['fsmc'] / row['rms']):.0f} "
                             "% lower.")
    if "PID" in costs:
        worst = max(costs, key=costs.get)
        lines.append(f"- Cost (Table 7): the dearest configuration, {worst}, takes "
                     f"{costs[worst]:.2f} us per step, {costs[worst] / costs['PID']:.1f} x PID "
                     f"(the paper: 0.19 / 0.12 = 1.6 x).")
    return lines


# The lab's rows against the paper's best and against each other: (row, compared with).
LAB_PAIRS = (("TVC + iterated drive", "FSMC+AUKF"),
             ("TVC + iterated drive", "FSMC+AUKF + iterated drive"),
             ("FSMC+AUKF + iterated drive", "FSMC+AUKF"),
             ("TVC + iterated drive", "TVC"),
             ("TVC", "PID"))
_QUANTITIES = (("rmse_displacement_mm", "displacement", "mm"),
               ("rmse_velocity_mm_s", "velocity", "mm/s"),
               ("rmse_acceleration_m_s2", "acceleration", "m/s²"))


def lab_statements(rows: list[dict[str, Any]], results: list[dict[str, Any]]) -> list[str]:
    """Per case, each pair of LAB_PAIRS present: who is better in each RMSE, in words, judged
    on the paired interval over seeds; the first pair's verdict leads (the issue's question:
    does the lab's own practice beat the paper's FSMC+AUKF?)."""
    from shaketable.metrics.statistics import compare_pair

    df = seed_frame(results)
    lines: list[str] = []
    if not len(df):
        return lines
    for record in dict.fromkeys(r["motion"] for r in rows):
        for structure in (False, True):
            case = f"{record}, {'with structure' if structure else 'bare'}"
            sel = df[(df["record"] == record) & (df["structure"] == structure)]
            present = set(sel["config"])
            by = {r["config"]: r for r in rows if r["motion"] == record
                  and r["structure"] == structure}
            for a, b in LAB_PAIRS:
                if a not in present or b not in present:
                    continue
                wins, losses, ties, parts = [], [], [], []
                lower, higher = [], []  # by the means alone, when there is no interval
                for key, label, unit in _QUANTITIES:
                    va, vb = by[a][key], by[b][key]
                    if va is None or vb is None:
                        continue
                    verdict = compare_pair(sel, key, a, b).verdict
                    if verdict == "a better":
                        wins.append(label)
                    elif verdict == "b better":
                        losses.append(label)
                    elif verdict == "tied":
                        ties.append(label)
                    else:
                        (lower if va < vb else higher).append(label)
                    word = {"a better": "resolved", "b better": "resolved",
                            "tied": "interval covers 0", "n/a": "no interval"}[verdict]
                    parts.append(f"{label} {va:.3g} against {vb:.3g} {unit} ({word})")
                if not parts:
                    continue
                said = []
                if wins:
                    said.append(f"**{a} beats {b}** in {_and(wins)} RMSE")
                if losses:
                    said.append(f"{b} beats {a} in {_and(losses)} RMSE")
                if ties:
                    said.append(f"not resolved in {_and(ties)} (the seeds cannot tell them "
                                "apart)")
                if lower or higher:
                    said.append(f"one seed, so no interval: {a} is lower in "
                                f"{_and(lower) if lower else 'none'} and higher in "
                                f"{_and(higher) if higher else 'none'}, by the means alone")
                lines.append(f"- {case}: {'; '.join(said)}: {', '.join(parts)}.")
    return lines


def _and(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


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
                 records: dict[str, str], iterations: list[dict[str, Any]] | None = None
                 ) -> dict[str, Any]:
    """Write figures, report.md, report.html and results.json; return the summary.
    ``iterations``: the summary of each iterated drive (campaign/iteration.py)."""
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
        "stated, read as mm, mm/s, m/s²) stand beside them for reference.",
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
        "## Figures",
        "",
        *(f"![{cap}]({path})" for cap, path in figures),
        "",
    ])
    results_json = {"rows": rows, "chattering": chat, "cost_us": costs,
                    "scales": {k: {"factor": f, "binding_limit": b}
                               for k, (f, b) in scales.items()},
                    "notes": notes, "agreement": statements, "lab": lab,
                    "iterations": iterations, "seeds": seeds,
                    "duration_s": duration_s,
                    "runs": [{k: v for k, v in r.items() if k not in ("signals",)}
                             for r in results]}
    paths = write_outputs(out_dir, md, results_json)
    return {"rows": rows, "chattering": chat, "cost_us": costs, "report": str(paths["md"]),
            "notes": notes, "lab": lab, "iterations": iterations}
