"""The comparison's verdicts in words: rankings with ties against the paper's, the paper's
claims one by one, and the lab's configurations against the paper's best, each judged on the
95 % paired bootstrap interval over seeds (metrics/statistics.py)."""

from __future__ import annotations

from typing import Any

from shaketable.metrics import TABLE6_WINDOW_S
from shaketable.report.compare_rows import seed_frame
from shaketable.report.numbers import fmt, window_text


def _paper_order(paper: dict[str, Any], record: str, structure: bool, idx: int) -> dict[str, float]:
    vals = paper.get("table5" if structure else "table4", {}).get(record, {})
    return {k: v[idx] for k, v in vals.items()}


def ranking_verdict(case_df, key: str, configs: list[str], paper_vals: dict[str, float]
                    ) -> dict[str, Any]:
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
    return {"ours": ours, "paper": theirs, "agree": agree, "differ": differ, "tied": tied}


# The acceleration in the lab's band leads (the paper's Table 4/5 acceleration order is its
# reference too), then the raw figure the paper reports: (metric, paper's column, label).
RANKED = (("rmse_displacement_mm", 0, "displacement RMSE"),
          ("rmse_velocity_mm_s", 1, "velocity RMSE"),
          ("nrmse_acceleration_band_pct", 2, "acceleration NRMSE in the lab's band"),
          ("rmse_acceleration_m_s2", 2, "acceleration RMSE raw"))


def case_label(record: str, structure: bool) -> str:
    """A case as every table of the comparison names it."""
    return f"{record}, {'with structure' if structure else 'bare'}"


def ranking_rows(rows: list[dict[str, Any]], paper: dict[str, Any],
                 results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per case and ranked quantity: ranking_verdict with the case and the quantity."""
    df = seed_frame(results)
    out: list[dict[str, Any]] = []
    if not len(df):
        return out
    for record in dict.fromkeys(r["motion"] for r in rows):
        for structure in (False, True):
            sel = df[(df["record"] == record) & (df["structure"] == structure)]
            configs = [c for c in dict.fromkeys(sel["config"]) if not c.startswith("SMC")]
            for key, idx, label in RANKED if configs else ():
                out.append({"case": case_label(record, structure), "quantity": label,
                            **ranking_verdict(sel, key, configs,
                                              _paper_order(paper, record, structure, idx))})
    return out


def ranking_table(ranked: list[dict[str, Any]]) -> str:
    """ranking_rows as a Markdown table."""
    lines = ["| case | quantity | ours, best first (~: tied) | the paper's, best first | "
             "pairs agreeing | pairs differing | pairs not resolved |",
             "|---|---|---|---|---:|---:|---:|"]
    lines += [f"| {r['case']} | {r['quantity']} | {r['ours']} | {r['paper'] or 'n/a'} | "
              f"{len(r['agree'])} | {len(r['differ'])} | {len(r['tied'])} |" for r in ranked]
    return "\n".join(lines)


def agreement(rows: list[dict[str, Any]], paper: dict[str, Any], chat: dict[str, Any],
              costs: dict[str, float], results: list[dict[str, Any]] | None = None,
              ranked: list[dict[str, Any]] | None = None) -> list[str]:
    """Plain statements of where the regenerated results agree with the paper and where not,
    judged on 95 % paired bootstrap intervals over seeds ("~": tied, the interval covers 0);
    the proposed configuration against the baseline is the verdict matrix's (matrix.py).
    ``ranked``: ranking_rows's result, when the caller has it already."""
    if ranked is None:
        ranked = ranking_rows(rows, paper, results or [])
    lines = [f"- {r['case']}, {r['quantity']} ranking (best first): ours {r['ours']}; paper "
             f"{r['paper'] or 'n/a'} - {len(r['agree'])} pairs agree, {len(r['differ'])} "
             f"differ, {len(r['tied'])} not resolved." for r in ranked]
    if chat.get("reduction_pct") is not None:
        lines.append(f"- Chattering (Table 6): FSMC {fmt(chat['fsmc'])} against "
                     f"{chat['smc_config']} {fmt(chat['smc'])} {chat['unit']} RMS over "
                     f"{window_text(chat.get('window_s', TABLE6_WINDOW_S))}, "
                     f"a {chat['reduction_pct']:.0f} % reduction (the paper: 67 %, in volts).")
        for row in chat["table"][1:-1]:
            if row["rms"]:
                lines.append(f"- Against {row['config']} ({fmt(row['rms'])} {chat['unit']}) the "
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


def lab_pairs(rows: list[dict[str, Any]], results: list[dict[str, Any]]
              ) -> list[dict[str, Any]]:
    """Per case, each pair of LAB_PAIRS present: its means and paired verdict per quantity."""
    from shaketable.metrics.statistics import compare_pair

    df = seed_frame(results)
    out: list[dict[str, Any]] = []
    if not len(df):
        return out
    for record in dict.fromkeys(r["motion"] for r in rows):
        for structure in (False, True):
            sel = df[(df["record"] == record) & (df["structure"] == structure)]
            present = set(sel["config"])
            by = {r["config"]: r for r in rows if r["motion"] == record
                  and r["structure"] == structure}
            for a, b in LAB_PAIRS:
                if a not in present or b not in present:
                    continue
                parts = [{"label": label, "unit": unit, "a": by[a][key], "b": by[b][key],
                          "verdict": compare_pair(sel, key, a, b).verdict}
                         for key, label, unit in _QUANTITIES
                         if by[a][key] is not None and by[b][key] is not None]
                if parts:
                    out.append({"case": case_label(record, structure), "a": a, "b": b,
                                "parts": parts})
    return out


_VERDICT_WORD = {"a better": "resolved", "b better": "resolved", "tied": "interval covers 0",
                 "n/a": "no interval"}


def lab_statements(rows: list[dict[str, Any]], results: list[dict[str, Any]]) -> list[str]:
    """lab_pairs in words: who is better in each RMSE, judged on the paired interval over
    seeds; the first pair's verdict leads (does the lab's own practice beat the paper's
    FSMC+AUKF?)."""
    lines: list[str] = []
    for pair in lab_pairs(rows, results):
        a, b, parts = pair["a"], pair["b"], pair["parts"]
        pick = {v: [p["label"] for p in parts if p["verdict"] == v]
                for v in ("a better", "b better", "tied")}
        lower = [p["label"] for p in parts if p["verdict"] == "n/a" and p["a"] < p["b"]]
        higher = [p["label"] for p in parts if p["verdict"] == "n/a" and p["a"] >= p["b"]]
        said = []
        if pick["a better"]:
            said.append(f"**{a} beats {b}** in {_and(pick['a better'])}")
        if pick["b better"]:
            said.append(f"{b} beats {a} in {_and(pick['b better'])}")
        if pick["tied"]:
            said.append(f"not resolved in {_and(pick['tied'])} (the seeds cannot tell them "
                        "apart)")
        if lower or higher:
            said.append(f"one seed, so no interval: {a} is lower in "
                        f"{_and(lower) if lower else 'none'} and higher in "
                        f"{_and(higher) if higher else 'none'}, by the means alone")
        figures = ", ".join(f"{p['label']} {fmt(p['a'])} against {fmt(p['b'])} {p['unit']} "
                            f"({_VERDICT_WORD[p['verdict']]})" for p in parts)
        lines.append(f"- {pair['case']}: {'; '.join(said)}: {figures}.")
    return lines


def lab_table(pairs: list[dict[str, Any]]) -> str:
    """lab_pairs as a Markdown table, a row per pair and quantity; bold: the better side where
    the interval excludes 0."""
    lines = ["| case | A | B | quantity | A | B | paired interval |",
             "|---|---|---|---|---:|---:|---|"]
    for pair in pairs:
        for p in pair["parts"]:
            va, vb = fmt(p["a"]), fmt(p["b"])
            if p["verdict"] == "a better":
                va = f"**{va}**"
            elif p["verdict"] == "b better":
                vb = f"**{vb}**"
            lines.append(f"| {pair['case']} | {pair['a']} | {pair['b']} | {p['label']} "
                         f"({p['unit']}) | {va} | {vb} | {_VERDICT_WORD[p['verdict']]} |")
    return "\n".join(lines)


def _and(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]
