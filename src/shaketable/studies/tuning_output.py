"""A tuning's result on disk: a TOML fragment `run --config` takes, a JSON record of every
evaluation, and, when asked, a ``[tuning.result.<controller>]`` table in a scenario file.

The fragment holds only the tuned sections (what ``--config`` merges over the defaults); what
produced it (objective, budget, split, command, date, and whether it is partial) is in its
header comments, so the file stays a valid configuration. Each file is replaced atomically
after every batch, so an interrupted tuning leaves the best so far, marked partial.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

from shaketable.output.files import json_safe
from shaketable.studies.tuning import TuningOutcome
from shaketable.studies.tuning_objective import DISPLACEMENT_WEIGHT, STOP_PENALTY

OBJECTIVE_TEXT = (f"mean over runs of nrmse_acceleration_band_pct + {DISPLACEMENT_WEIGHT:g} x "
                  f"nrmse_displacement_pct; a run ending in a safety stop costs {STOP_PENALTY:g}")


def fragment_name(controller: str) -> str:
    return f"tuned_{controller}.toml"


def summary(outcome: TuningOutcome, meta: dict[str, Any]) -> dict[str, Any]:
    """The tuning's record: status, figures, gains, and the run's ``meta`` (controller,
    estimator, twin, split, command, date)."""
    best, start = outcome.best, outcome.start
    return {
        "status": "partial" if outcome.partial else "complete",
        **meta,
        "objective": OBJECTIVE_TEXT,
        "budget": outcome.budget, "evaluations": len(outcome.evaluations),
        "population": outcome.population, "optimiser_seed": outcome.seed,
        "optimiser": "scipy.optimize.differential_evolution (best1bin, deferred updating)",
        "objective_start": None if start is None else start.score.cost,
        "objective_tuned": None if best is None else best.score.cost,
        "stops_tuned": None if best is None else best.score.stops,
        "start": {} if start is None else start.candidate,
        "gains": {} if best is None else best.candidate,
        "bounds": {p.key: [p.low, p.high, "log" if p.log else "linear"]
                   for p in outcome.parameters},
    }


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)  # exactly the value evaluated; "inf"/"nan" are TOML too
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_value(x)}" for k, x in v.items()) + "}"
    return json.dumps(str(v))


def fragment_text(record: dict[str, Any]) -> str:
    """The ``--config`` fragment: the tuned sections, what made them in the header."""
    lines = [f"# shaketable tune: {record['controller']} gains tuned on the training split "
             "(docs/control.md, \"Tuning\"). Use with: shaketable run --config THIS_FILE"]
    if record["status"] == "partial":
        lines.append(f"# PARTIAL: stopped after {record['evaluations']} of {record['budget']} "
                     "evaluations; these are the best gains so far")
    for key in ("status", "objective", "objective_start", "objective_tuned", "stops_tuned",
                "budget", "evaluations", "population", "optimiser", "optimiser_seed",
                "estimator", "twin", "cases", "split", "command", "date"):
        lines.append(f"# {key} = {_value(record.get(key))}")
    lines.append("# start = " + _value(record["start"]))
    sections: dict[str, dict[str, float]] = {}
    for key, value in record["gains"].items():
        section, _, name = key.partition(".")
        sections.setdefault(section, {})[name] = value
    for section, values in sections.items():
        lines.append(f"\n[{section}]")
        lines.extend(f"{name} = {_value(float(v))}" for name, v in values.items())
    return "\n".join(lines) + "\n"


def _replace(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_result(out_dir: Path, record: dict[str, Any], outcome: TuningOutcome) -> Path:
    """Write the fragment and tune.json (every evaluation with its runs) into ``out_dir``;
    returns the fragment's path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / fragment_name(record["controller"])
    history = [{"index": e.index, "candidate": e.candidate, "cost": e.score.cost,
                "stops": e.score.stops, "runs": list(e.score.runs)}
               for e in outcome.evaluations]
    _replace(out_dir / "tune.json",
             json.dumps(json_safe({**record, "history": history}), indent=1) + "\n")
    if record["gains"]:
        _replace(path, fragment_text(record))
    return path


SCENARIO_KEYS = ("status", "gains", "objective_start", "objective_tuned", "stops_tuned",
                 "budget", "evaluations", "population", "optimiser_seed", "estimator", "twin",
                 "cases", "command", "date")


def scenario_block(record: dict[str, Any]) -> str:
    lines = [f"[tuning.result.{record['controller']}]   # written by shaketable tune"]
    lines.extend(f"{k} = {_value(record[k])}" for k in SCENARIO_KEYS if k in record)
    return "\n".join(lines) + "\n"


def record_in_scenario(path: Path, record: dict[str, Any]) -> None:
    """Put the result in ``path`` as ``[tuning.result.<controller>]``, replacing an earlier
    one; the rest of the file (its comments too) is kept as it was."""
    text = path.read_text()
    header = re.compile(rf"^\[tuning\.result\.{re.escape(record['controller'])}\].*$",
                        re.MULTILINE)
    found = header.search(text)
    if found:
        nxt = re.compile(r"^\s*\[", re.MULTILINE).search(text, found.end())
        end = nxt.start() if nxt else len(text)
        text = text[:found.start()] + text[end:]
    text = text.rstrip("\n") + "\n\n" + scenario_block(record)
    _replace(path, text)
