"""The comparison's numbers as rows: one per record x structure x configuration (mean and
spread over seeds), one per run for the paired statistics, and Table 6's chattering summary."""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

from shaketable.report.numbers import relative_pct
from shaketable.studies.scenarios import METRIC_KEYS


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
    # The SMC's part above 25 Hz can be zero within the noise (a command that barely switches):
    # no reduction relative to it, rather than a ratio of millions of per cent.
    share = relative_pct(fz["chattering_hf_rms_10_15s"], ref["chattering_hf_rms_10_15s"], s_)
    out["hf_reduction_pct"] = None if share is None else 100.0 - share
    return out


def seed_frame(results: list[dict[str, Any]]):
    """One row per run (record, structure, config, seed and the metrics) for the statistics."""
    import pandas as pd

    return pd.DataFrame([{"record": r["job"]["record"], "structure": r["job"]["structure"],
                          "config": r["job"]["config"], "seed": r["job"]["seed"],
                          **{k: r["metrics"].get(k) for k in METRIC_KEYS}} for r in results])
