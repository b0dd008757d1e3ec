"""`shaketable tune`'s pieces: the split, the search on a budget, the result on disk.

The optimiser is exercised through the code path the command uses (studies/tuning.py's
``optimise``) with a stand-in objective whose optimum is known; no test here runs a real
tuning campaign.
"""

from __future__ import annotations

import math
import tomllib

import pytest

from shaketable.controllers.free_parameters import (
    CONTROLLER_PARAMETERS,
    FreeParameter,
    free_parameters,
)
from shaketable.errors import ConfigError
from shaketable.sim.config import load_config
from shaketable.studies.scenarios import load_scenario
from shaketable.studies.tuning import DEFAULT_BUDGET, DEFAULT_POPULATION, optimise
from shaketable.studies.tuning_objective import STOP_PENALTY, Score, run_cost
from shaketable.studies.tuning_output import record_in_scenario, summary, write_result
from shaketable.studies.tuning_split import FEMA_FARFIELD_IDS, TuningSplit

TUNED = ("pid", "smc", "fsmc", "tvc")


def _packaged_start(controller: str) -> dict[str, float]:
    cfg = load_config()
    return {p.key: float(getattr(getattr(cfg, p.section), p.name))
            for p in free_parameters(controller)}


def _target(params) -> dict[str, float]:
    """A known optimum inside the bounds, away from the start and from the bounds' centre."""
    out = {}
    for p in params:
        lo, hi = p.unit_bounds
        out[p.key] = p.from_unit(lo + 0.3 * (hi - lo))
    return out


def _bowl(params, target):
    """A stand-in objective: a quadratic bowl in the optimiser's coordinates, its minimum 0
    at ``target``."""
    def evaluate(candidates):
        out = []
        for c in candidates:
            d = [(p.to_unit(c[p.key]) - p.to_unit(target[p.key])) / (p.unit_bounds[1]
                 - p.unit_bounds[0]) for p in params]
            out.append(Score(sum(x * x for x in d)))
        return out
    return evaluate


@pytest.mark.parametrize("controller", TUNED)
def test_the_search_finds_a_known_optimum_for_every_controller(controller):
    params = free_parameters(controller)
    target = _target(params)
    outcome = optimise(params, _packaged_start(controller), _bowl(params, target),
                       budget=400, population=10, seed=3)
    best = outcome.best
    assert not outcome.partial
    # within 2 % of each gain's range (in its own coordinate) of the optimum
    assert best.score.cost < len(params) * 0.02**2
    for p in params:
        lo, hi = p.unit_bounds
        assert abs(p.to_unit(best.candidate[p.key]) - p.to_unit(target[p.key])) < 0.02 * (hi - lo)
    # and the start, the configuration's own gains, was the first evaluation, exactly
    assert outcome.start.index == 0
    assert outcome.start.candidate == _packaged_start(controller)


def test_every_controller_gets_the_same_budget_and_population():
    counts = {}
    for controller in TUNED:
        params = free_parameters(controller)
        calls = []

        def evaluate(candidates, calls=calls, params=params):
            calls.append(len(candidates))
            return _bowl(params, _target(params))(candidates)

        outcome = optimise(params, _packaged_start(controller), evaluate)
        counts[controller] = len(outcome.evaluations)
        assert calls[0] == DEFAULT_POPULATION  # the initial population, whatever the gains
        assert sum(calls) == DEFAULT_BUDGET
        assert [e.index for e in outcome.evaluations] == list(range(DEFAULT_BUDGET))
    assert set(counts.values()) == {DEFAULT_BUDGET}


def test_the_search_is_reproducible_from_its_seed():
    params = free_parameters("smc")
    f = _bowl(params, _target(params))
    a = optimise(params, _packaged_start("smc"), f, budget=25, population=5, seed=7)
    b = optimise(params, _packaged_start("smc"), f, budget=25, population=5, seed=7)
    assert [e.candidate for e in a.evaluations] == [e.candidate for e in b.evaluations]


def test_free_parameters_hold_the_packaged_defaults_and_are_fields_of_their_section():
    cfg = load_config()
    for controller, params in CONTROLLER_PARAMETERS.items():
        section = getattr(cfg, controller)
        for p in params:
            assert p.section == controller
            assert p.contains(float(getattr(section, p.name))), p.key
    with pytest.raises(ConfigError, match="observer 'dob'"):
        free_parameters("fsmc", observer="dob")
    with pytest.raises(ConfigError, match="bounds"):
        FreeParameter("pid", "bandwidth_hz", 0.0, 10.0, log=True)


def test_a_start_outside_the_bounds_is_refused():
    params = free_parameters("pid")
    with pytest.raises(ConfigError, match=r"pid.bandwidth_hz = 100 lies outside"):
        optimise(params, {"pid.bandwidth_hz": 100.0}, _bowl(params, _target(params)))


@pytest.mark.parametrize("budget, population, match", [
    (40, 3, "--population 3"), (4, 5, "--budget 4")])
def test_a_budget_or_population_too_small_is_refused(budget, population, match):
    params = free_parameters("pid")
    with pytest.raises(ConfigError, match=match):
        optimise(params, _packaged_start("pid"), _bowl(params, _target(params)),
                 budget=budget, population=population)


def test_the_packaged_split_is_disjoint_fixed_by_its_rule_and_keeps_kobe_out():
    from shaketable.motions.library import entry

    split = load_scenario().tuning
    assert split is not None
    train, test = set(split.train_ids), set(split.test_ids)
    assert not train & test
    assert train | test == set(FEMA_FARFIELD_IDS)
    # the rule stated in scenario.toml: consecutive record pairs alternate, the first trains
    pairs = [(i, i + 1) for i in range(1, 23, 2)]
    assert train == {i for k, pair in enumerate(pairs) if k % 2 == 0 for i in pair}
    assert entry("kobe").record_id in test  # the comparison's fallback record
    names = split.train_records({"kobe"})
    assert len(names) == 2 * len(train) and "kobe-nis000" not in names
    assert not set(names) & set(split.test_records())
    assert split.plant_seeds and split.structures


def test_a_split_that_trains_on_a_comparison_record_or_overlaps_is_refused():
    table = {"train_records": [7, 1], "test_records": [2], "plant_seeds": [1],
             "structures": ["bare"], "duration_s": 10.0}
    with pytest.raises(ConfigError, match="'kobe-nis000', a record of the comparison"):
        TuningSplit.from_table(table).train_records({"kobe"})
    with pytest.raises(ConfigError, match="record 1 is in both"):
        TuningSplit.from_table({**table, "test_records": [1, 2]})
    with pytest.raises(ConfigError, match=r"tuning\.structures"):
        TuningSplit.from_table({**table, "structures": ["heavy"]})
    with pytest.raises(ConfigError, match=r"tuning\.train_records = \[0\]"):
        TuningSplit.from_table({**table, "train_records": [0]})
    with pytest.raises(ConfigError, match="has no plant_seeds"):
        TuningSplit.from_table({k: v for k, v in table.items() if k != "plant_seeds"})
    with pytest.raises(ConfigError, match=r"\[tuning\.result\] = \{'lqr'"):
        TuningSplit.from_table({**table, "result": {"lqr": {}}})


def test_a_scenario_tuning_table_with_an_unknown_key_is_one_line_error(tmp_path):
    from importlib import resources

    text = (resources.files("shaketable") / "data" / "scenario.toml").read_text()
    bad = tmp_path / "scenario.toml"
    bad.write_text(text.replace("[tuning]\n", "[tuning]\nbudget = 3\n"))
    with pytest.raises(ConfigError, match="unknown key 'budget' in scenario \\[tuning\\]"):
        load_scenario(bad)


def test_a_stop_costs_the_penalty_and_a_finished_run_its_nrmse_sum():
    ok = {"nrmse_acceleration_band_pct": 4.0, "nrmse_displacement_pct": 0.5, "safety_stop": ""}
    assert run_cost(ok) == pytest.approx(4.5)
    assert run_cost({**ok, "safety_stop": "limit switch"}) == STOP_PENALTY
    assert run_cost({**ok, "nrmse_acceleration_band_pct": math.nan}) == STOP_PENALTY


def _interrupted_outcome():
    params = free_parameters("fsmc")
    bowl = _bowl(params, _target(params))
    batches = []

    def evaluate(candidates):
        if len(batches) == 2:
            raise KeyboardInterrupt
        batches.append(len(candidates))
        return bowl(candidates)

    return optimise(params, _packaged_start("fsmc"), evaluate, budget=40, population=10)


META = {"controller": "fsmc", "estimator": "none", "twin": "realistic",
        "split": {"train_records": [1, 2]}, "cases": {"records": ["northridge-mul009"]},
        "command": "shaketable tune --controller fsmc", "date": "2026-12-21T00:00:00Z"}


def test_an_interrupt_keeps_the_best_so_far_on_disk_marked_partial(tmp_path):
    import json

    outcome = _interrupted_outcome()
    assert outcome.partial and len(outcome.evaluations) == 20  # two whole batches
    path = write_result(tmp_path, summary(outcome, META), outcome)
    text = path.read_text()
    assert "# PARTIAL: stopped after 20 of 40 evaluations" in text
    record = json.loads((tmp_path / "tune.json").read_text())
    assert record["status"] == "partial" and len(record["history"]) == 20
    # the fragment is a configuration `run --config` takes, holding the best gains
    cfg = load_config(path)
    for key, value in outcome.best.candidate.items():
        assert getattr(cfg.fsmc, key.split(".")[1]) == value
    assert tomllib.loads(text)["fsmc"]["switching_gain_n_m"] == outcome.best.candidate[
        "fsmc.switching_gain_n_m"]


def test_the_result_recorded_in_a_scenario_replaces_an_earlier_one(tmp_path):
    from importlib import resources

    scen = tmp_path / "scenario.toml"
    scen.write_text((resources.files("shaketable") / "data" / "scenario.toml").read_text())
    params = free_parameters("fsmc")
    outcome = optimise(params, _packaged_start("fsmc"), _bowl(params, _target(params)),
                       budget=10, population=5)
    record = summary(outcome, META)
    record_in_scenario(scen, record)
    record_in_scenario(scen, {**record, "budget": 11})
    text = scen.read_text()
    assert text.count("[tuning.result.fsmc]") == 1
    data = tomllib.loads(text)["tuning"]["result"]["fsmc"]
    assert data["budget"] == 11 and data["status"] == "complete"
    assert data["gains"] == outcome.best.candidate
    assert load_scenario(scen).tuning is not None  # the scenario still loads
