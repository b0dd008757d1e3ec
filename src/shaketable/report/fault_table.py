"""The fault study's table and its plain statements: which configurations survive which faults
(studies/fault_study.py)."""

from __future__ import annotations

from typing import Any

HEADER = ("| fault | configuration | x RMSE mm (x fault-free) | estimate x RMSE mm | "
          "isolated after s | safety stop |\n|---|---|---:|---:|---:|---|")


def _stop(row: dict[str, Any]) -> str:
    if row["safety_stop"] is None:
        return "no"
    return f"{row['safety_stop']} at {row['stopped_at_s']:.1f} s"


def _kept(row: dict[str, Any], limit: float) -> bool:
    return row["safety_stop"] is None and row["ratio"] <= limit


def _times(row: dict[str, Any]) -> str:
    return f"x{row['ratio']:.1f}"


# An error beyond this is no tracking but a divergence (a diverged estimate reaches 1e56 mm): said
# in words, not as a number of 57 digits.
DIVERGED_MM = 1e4


def _mm(v: float) -> str:
    return f"{v:.3f}" if abs(v) < DIVERGED_MM else f"diverged (> {DIVERGED_MM / 1e3:g} m)"


def fault_table(study: dict[str, Any]) -> str:
    """The Markdown table of docs/estimation.md ("Sensor faults")."""
    lines = [HEADER]
    for r in study["rows"]:
        rmse = _mm(r["rmse_displacement_mm"])
        if r["ratio"] is not None:
            rmse += f" (x{r['ratio']:.1f})"
        est = r["est_rmse_displacement_mm"]
        if r["fault"] == "none" or not r["has_estimator"]:
            iso = "-"
        else:
            iso = "never" if r["isolated_after_s"] is None else f"{r['isolated_after_s']:.3f}"
        lines.append(f"| {r['fault']} | {r['config']} | {rmse} | "
                     f"{'-' if est is None else _mm(est)} | {iso} | {_stop(r)} |")
    return "\n".join(lines)


def survival(study: dict[str, Any]) -> list[str]:
    """One line per fault: who completes it keeping the tracking (no safety stop, RMSE within
    ``max_ratio`` x the fault-free run) and who does not, and why."""
    limit = study["max_ratio"]
    out = []
    faults = list(dict.fromkeys(r["fault"] for r in study["rows"] if r["fault"] != "none"))
    for fault in faults:
        rows = [r for r in study["rows"] if r["fault"] == fault]
        kept = [r["config"] for r in rows if _kept(r, limit)]
        lost = [f"{r['config']} ({_stop(r) if r['safety_stop'] else _times(r)})"
                for r in rows if not _kept(r, limit)]
        line = f"- `{fault}`: "
        line += (f"survived by {', '.join(kept)}" if kept else "survived by none")
        line += f"; lost by {', '.join(lost)}." if lost else "."
        out.append(line)
    return out


def fault_section(study: dict[str, Any]) -> list[str]:
    """The comparison report's section (Markdown lines)."""
    return [
        "## Fault study",
        "",
        f"Each fault on {study['motion']}, {study['duration_s']:g} s, seed {study['seed']}, "
        f"{study['twin']} twin, a record outside the comparison; the filters start from the "
        f"sensors' true R and Q = {study['q0_factor']:g} x default_q(). x RMSE against the "
        "same configuration's run without the fault; \"isolated after\": from the fault's "
        "start to the filters' isolation of its channel (docs/estimation.md, \"Sensor "
        f"faults\"). A configuration survives a fault when it completes without a safety stop "
        f"and within {study['max_ratio']:g} x its fault-free RMSE.",
        "",
        fault_table(study),
        "",
        *survival(study),
        "",
    ]
