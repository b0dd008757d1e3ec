"""``shaketable bench``: kernel speed against FilterPy and scikit-fuzzy; cold and warm runs."""

from __future__ import annotations

import json
import sys
from typing import Any

import typer

# (label, section of the result ('' = top level, seconds), key, peer key or None)
_ROWS: tuple[tuple[str, str, str, str | None], ...] = (
    ("plant step (drive + RK4, 1 ms)", "step_us", "plant", None),
    ("EKF step", "step_us", "ekf", "filterpy_ekf"),
    ("UKF step", "step_us", "ukf", "filterpy_ukf"),
    ("AEKF step", "step_us", "aekf", "filterpy_ekf"),
    ("AUKF step", "step_us", "aukf", "filterpy_ukf"),
    ("fuzzy inference (Table 1)", "step_us", "fuzzy", "skfuzzy"),
    ("PID step", "step_us", "pid", None),
    ("SMC step", "step_us", "smc", None),
    ("FSMC step", "step_us", "fsmc", "skfuzzy"),
    ("control step PID", "step_us", "pid+none", None),
    ("control step FSMC+EKF", "step_us", "fsmc+ekf", None),
    ("control step FSMC+UKF", "step_us", "fsmc+ukf", None),
    ("control step FSMC+AEKF", "step_us", "fsmc+aekf", None),
    ("control step FSMC+AUKF", "step_us", "fsmc+aukf", "filterpy_ukf+skfuzzy"),
    ("40 s run, warm (in process)", "", "run_40s_warm_s", None),
    ("40 s run, cold (fresh process, warm cache)", "", "run_40s_cold_s", None),
    ("40 s run, cold (fresh process, empty cache)", "", "run_40s_cold_nocache_s", None),
)


def _fmt(v: float | None, unit: str) -> str:
    if v is None:
        return "-"
    if unit == "s":
        return f"{v:.2f} s"
    return f"{v:,.0f} us" if v >= 100 else f"{v:.2f} us"


def render(res: dict[str, Any]) -> None:
    """The human table: our figure, the issue's target, the peer and the ratio."""
    from rich.console import Console
    from rich.table import Table

    from shaketable.bench import TARGETS

    t = Table(title="shaketable bench (medians; shared machine, expect noise)")
    for col in ("measurement", "shaketable", "target", "", "peer", "peer / ours"):
        t.add_column(col, justify="left" if col in ("measurement", "peer") else "right")
    for label, where, key, peer in _ROWS:
        value = res[where].get(key) if where else res.get(key)
        unit = "us" if where else "s"
        tgt = TARGETS.get(key)
        target, mark = "", ""
        if tgt is not None and value is not None:
            target = f"<= {_fmt(tgt[0], tgt[1])}"
            mark = "[green]met[/]" if value <= tgt[0] else "[red]missed[/]"
        pv = res["peers_us"].get(peer) if peer else None
        ratio = f"{pv / value:,.0f}x" if pv is not None and value else ""
        t.add_row(label, _fmt(value, unit), target, mark,
                  f"{peer} {_fmt(pv, 'us')}" if peer else "", ratio)
    con = Console()
    con.print(t)
    m = res["machine"]
    con.print(f"{m['cpu']}, {m['cores']} cores, load {m['load_avg_1_5_15']}; Python "
              f"{m['python']}, numpy {m['numpy']}, numba {m['numba']}, scipy {m['scipy']}, "
              f"filterpy {m['filterpy']}, scikit-fuzzy {m['skfuzzy']}")
    c = res["compile_s"]
    top = ", ".join(f"{k.rsplit('.', 1)[-1]} {v:.1f} s" for k, v in
                    list(c["top_self"].items())[:5])
    con.print(f"empty-cache compile: {c['total']:.1f} s over {c['kernels_compiled']} "
              f"compilations; most self time: {top}")


def bench(
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
    quick: bool = typer.Option(False, "--quick",
                               help="Few repetitions and no empty-cache start (a smoke test, "
                                    "not a measurement)."),
) -> None:
    """Time every hot path against FilterPy and scikit-fuzzy, and a 40 s run cold and warm."""
    from shaketable.bench import run_bench
    from shaketable.bench.peers import missing

    gone = missing()
    if gone:
        sys.stderr.write(
            f"bench: {', '.join(gone)} not installed: the peers that need it are reported "
            "as null; install the bench extra with: pip install 'shaketable[bench]'\n")
    from shaketable.cli._progress import Progress

    with Progress("bench", phase="starting") as bar:
        res = run_bench(quick=quick, log=lambda msg: bar.update(phase=msg))
    if as_json:
        sys.stdout.write(json.dumps(res) + "\n")
    else:
        render(res)
