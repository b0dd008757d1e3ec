"""The comparison's verdicts in words: rankings with ties against the paper's, the paper's
claims one by one, and the lab's configurations against the paper's best, each judged on the
95 % paired bootstrap interval over seeds (metrics/statistics.py)."""

from __future__ import annotations

from typing import Any

import numpy as np

from shaketable.report.compare_rows import seed_frame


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
    # The acceleration in the lab's band leads (the paper's Table 4/5 acceleration order is its
    # reference too), then the raw figure the paper reports.
    quantities = (("rmse_displacement_mm", 0, "displacement RMSE"),
                  ("rmse_velocity_mm_s", 1, "velocity RMSE"),
                  ("nrmse_acceleration_band_pct", 2, "acceleration NRMSE in the lab's band"),
                  ("rmse_acceleration_m_s2", 2, "acceleration RMSE raw"))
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
                lines.append(f"- {case}, {label} ranking (best first): {text}.")
            by = {r["config"]: r for r in rows if r["motion"] == record
                  and r["structure"] == structure}
            for key, what in (("nrmse_acceleration_band_pct",
                               "acceleration NRMSE in the lab's band"),
                              ("rmse_acceleration_m_s2", "acceleration RMSE raw")):
                if "PID" not in by or "FSMC+AUKF" not in by or not by["PID"][key]:
                    continue
                p = by["PID"][key]
                cmp = compare_pair(sel, key, "FSMC+AUKF", "PID")
                iv = cmp.interval
                change = 100 * iv.estimate / p
                ci = (f"95 % CI {100 * iv.low / p:+.0f} to {100 * iv.high / p:+.0f} %"
                      if np.isfinite(iv.low) else "no interval with one seed")
                word = {"a better": "a resolved difference", "b better": "a resolved difference",
                        "tied": "tied: the interval covers 0", "n/a": "not resolved"}
                lines.append(f"- {case}: FSMC+AUKF {what} is "
                             f"{abs(change):.0f} % {'lower' if change < 0 else 'higher'} than "
                             f"PID's ({ci} of PID's, paired over seeds, {word[cmp.verdict]}; "
                             "the paper: 45-60 % lower acceleration RMSE).")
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
_QUANTITIES = (("rmse_displacement_mm", "displacement RMSE", "mm"),
               ("rmse_velocity_mm_s", "velocity RMSE", "mm/s"),
               ("nrmse_acceleration_band_pct", "acceleration NRMSE in band", "%"),
               ("rmse_acceleration_m_s2", "acceleration RMSE raw", "m/s²"))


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
                    said.append(f"**{a} beats {b}** in {_and(wins)}")
                if losses:
                    said.append(f"{b} beats {a} in {_and(losses)}")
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
