"""``shaketable bench``: kernel speed against FilterPy and scikit-fuzzy; cold and warm runs."""

from __future__ import annotations

import json
import sys
from typing import Any

import typer

# (label, section of the result ('' = top level, seconds), key, peer key or None). Labels fit
# the table's first column, so the whole table fits 80 columns.
_ROWS: tuple[tuple[str, str, str, str | None], ...] = (
    ("plant step (drive + RK4)", "step_us", "plant", None),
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
    ("40 s run, warm", "", "run_40s_warm_s", None),
    ("40 s run, cold, cached", "", "run_40s_cold_s", None),
    ("40 s run, cold, no cache", "", "run_40s_cold_nocache_s", None),
    ("quickstart run, first use", "", "quickstart_first_s", None),
    ("warmup, first use", "", "warmup_first_s", None),
)
_PEERS = {"filterpy_ekf": "FilterPy EKF", "filterpy_ukf": "FilterPy UKF",
          "skfuzzy": "scikit-fuzzy", "filterpy_ukf+skfuzzy": "FilterPy UKF+skfuzzy"}
WIDTH = 80  # the table and its notes fit a terminal of this width, and a log


def _fmt(v: float | None, unit: str) -> str:
    if v is None:
        return "-"
    if unit == "s":
        return f"{v:.2f} s"
    return f"{v:,.0f} us" if v >= 100 else f"{v:.2f} us"


def _target(tgt: tuple[float, str]) -> str:
    return f"<= {tgt[0]:g} {tgt[1]}"


def render(res: dict[str, Any], file: Any = None) -> None:
    """The human tables, each within ``WIDTH`` columns: our figures against the issue's
    targets with a verdict, then the steps that have a peer (FilterPy, scikit-fuzzy) with the
    ratio; the machine and, when kernels were compiled, the compilation below them."""
    from rich.console import Console
    from rich.table import Table

    from shaketable.bench import TARGETS

    ours = Table(title="shaketable bench (medians; shared machine, expect noise)")
    for col in ("measurement", "shaketable", "target", "verdict"):
        ours.add_column(col, justify="right" if col in ("shaketable", "target") else "left",
                        no_wrap=True)
    peers = Table(title="against the peers (medians; ours in the table above)")
    for col in ("step", "peer", "peer's time", "peer / ours"):
        peers.add_column(col, justify="left" if col in ("step", "peer") else "right",
                         no_wrap=True)
    for label, where, key, peer in _ROWS:
        value = res[where].get(key) if where else res.get(key)
        tgt = TARGETS.get(key)
        target, verdict = "", ""
        if tgt is not None:
            target = _target(tgt)
            verdict = ("n/a" if value is None else
                       "[green]met[/]" if value <= tgt[0] else "[red]missed[/]")
        ours.add_row(label, _fmt(value, "us" if where else "s"), target, verdict)
        pv = res["peers_us"].get(peer) if peer else None
        if peer:
            ratio = f"{pv / value:,.0f}x" if pv is not None and value else "-"
            peers.add_row(label, _PEERS[peer], _fmt(pv, "us"), ratio)
    con = Console(file=file, width=WIDTH)
    con.print(ours)
    con.print("cold: a fresh process; cached / no cache: with Numba's cache warm / empty")
    con.print(peers)
    m = res["machine"]
    con.print(f"{m['cpu']}, {m['cores']} cores, load {m['load_avg_1_5_15']}; Python "
              f"{m['python']}, numpy {m['numpy']}, numba {m['numba']}, scipy {m['scipy']}, "
              f"filterpy {m['filterpy']}, scikit-fuzzy {m['skfuzzy']}")
    c = res["compile_s"]
    top = ", ".join(f"{k.rsplit('.', 1)[-1]} {v:.1f} s"
                    for k, v in list(c["top_self"].items())[:5])
    if c["kernels_compiled"]:  # none when the empty-cache start was not measured (--quick)
        con.print(f"empty-cache compile: {c['total']:.1f} s over {c['kernels_compiled']} "
                  f"compilations" + (f"; most self time: {top}" if top else ""))
    for note in res.get("notes", []):
        con.print(f"note: {note}")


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
