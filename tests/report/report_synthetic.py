"""Synthetic result rows for the reports' tests: the shapes `compare` and `campaign` store,
with numbers drawn here (no run of the loop), including the values that broke the old report:
a part of a command that is zero within the noise, errors of a few micrometres."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# (name, controller, estimator, drive, scale of its errors against PID's)
CONFIGS = (("PID", "pid", "none", "record", 1.0),
           ("FSMC+EKF", "fsmc", "ekf", "record", 0.6),
           ("FSMC+AUKF", "fsmc", "aukf", "record", 0.4),
           ("TVC", "tvc", "none", "record", 0.5),
           ("TVC + iterated drive", "tvc", "none", "iterated", 0.3))
SMCS = (("SMC+AUKF", "smc", "aukf"), ("SMC-SIGN+AUKF", "smc-sign", "aukf"))


@dataclass(frozen=True)
class Config:
    name: str
    controller: str
    estimator: str
    drive: str = "record"


@dataclass(frozen=True)
class Scenario:
    configs: tuple
    chattering_record: str = "kobe"
    chattering_estimator: str = "aukf"
    chattering_controllers: tuple = ("smc", "smc-sign")
    chattering_window_s: tuple = (10.0, 15.0)
    r0_factor: float = 10.0
    q0_factor: float = 0.1
    band_hz: tuple = (0.1, 33.0)
    iteration: object = None
    extra: dict = field(default_factory=dict)


def scenario() -> Scenario:
    return Scenario(tuple(Config(n, c, e, d) for n, c, e, d, _ in CONFIGS))


def _metrics(rng, k: float, acc_pid: float) -> dict[str, float]:
    e = 1.0 + 0.05 * rng.standard_normal(8)
    return {"rmse_displacement_mm": 9.0 * k * e[0] ** 2,
            "rmse_velocity_mm_s": 1.1 * k * e[1],
            "rmse_acceleration_m_s2": acc_pid * e[2],  # every configuration alike: a tie
            "nrmse_displacement_pct": 40.0 * k * e[0],
            "nrmse_velocity_pct": 30.0 * k * e[1],
            "nrmse_acceleration_pct": 60.0 * e[2],
            "nrmse_acceleration_band_pct": 20.0 * k * e[3],
            "spectrum_within_tolerance_pct": min(100.0, 40.0 / k * e[4]),
            "spectrum_within_10pct_pct": min(100.0, 20.0 / k * e[5]),
            "pga_ratio": 1.0 + 0.3 * k * e[6],
            "peak_error_displacement_mm": 0.00000342 * e[7],  # micrometres, once 3.42e-06
            "chattering_rms_10_15s": 2.0 * k * e[6],
            "chattering_hf_rms_10_15s": 0.05 * k * e[7],
            "command_rms": 3.0 * e[5], "command_hf_power_pct": 0.5 * k * e[4]}


def compare_results(seeds: int = 5, records=("kobe", "chalfant")) -> list[dict]:
    rng = np.random.default_rng(1)
    out = []
    for record in records:
        for structure in (False, True):
            for seed in range(seeds):
                for name, ctrl, est, drive, k in CONFIGS:
                    job = {"record": record, "motion": f"/abs/path/{record.upper()}.AT2",
                           "structure": structure, "config": name, "seed": seed,
                           "scale": 0.5, "controller": ctrl, "estimator": est,
                           **({"drive_key": "d"} if drive == "iterated" else {})}
                    out.append({"job": job, "metrics": _metrics(rng, k, 1.2),
                                "safety_stop": None})
                if record == "kobe" and not structure:
                    for i, (name, ctrl, est) in enumerate(SMCS):
                        m = _metrics(rng, 1.5, 1.2)
                        # the SMC's part above 25 Hz: zero within the noise
                        m["chattering_hf_rms_10_15s"] = 3.9e-30 if i else 1e-9
                        out.append({"job": {"record": record, "motion": "K.AT2",
                                            "structure": False, "config": name, "seed": seed,
                                            "scale": 0.5, "controller": ctrl,
                                            "estimator": est},
                                    "metrics": m, "safety_stop": None})
    return out


def build_compare(out_dir, seeds: int = 5) -> dict:
    from shaketable.report.compare import build_report

    results = compare_results(seeds)
    costs = {n: 0.2 + 0.1 * i for i, (n, _, _, d, _) in enumerate(CONFIGS) if d == "record"}
    paper = _paper()
    return build_report(scenario(), results, {"kobe": (0.5, "stroke"),
                                              "chalfant": (0.7, "velocity")},
                        costs, ["a note"], paper, out_dir, seeds=seeds, duration_s=10.0,
                        records={"kobe": "/abs/path/RSN1106_KOBE_KJM000.AT2",
                                 "chalfant": "/abs/path/RSN558_CHALFANT.A_A-ZAK270.AT2"})


def _paper() -> dict:
    from shaketable.studies.scenarios import paper_tables

    return paper_tables()


def campaign_frame(records: int = 9, seeds: int = 2):
    """A campaign's store as `campaign` reads it: a row per run."""
    import pandas as pd

    rng = np.random.default_rng(2)
    rows = []
    for r in range(records):
        for structure in (False, True):
            for seed in range(seeds):
                for name, ctrl, est, drive, k in CONFIGS:
                    if drive != "record":
                        continue
                    rows.append({"record": f"rec{r}", "structure": structure, "seed": seed,
                                 "plant_seed": np.nan, "config": name, "controller": ctrl,
                                 "estimator": est, "safety_stop": "",
                                 **_metrics(rng, k, 1.2)})
    return pd.DataFrame(rows), [n for n, *_, d, _ in CONFIGS if d == "record"]
