"""The load feedback as a named choice wherever a run takes a controller: the campaign's
configurations and [twin] table, the comparison scenario, the dashboard's live options, the
configuration file."""

from __future__ import annotations

import pytest

from shaketable.campaign.definition import CampaignDefinition, check, parse_configs
from shaketable.campaign.runs import expand
from shaketable.errors import ConfigError
from shaketable.sim.config import load_config


def test_campaign_configurations_name_the_load_feedback():
    confs = parse_configs("fsmc+aukf,fsmc+aukf+dob,fsmc+aukf+none")
    assert [c.name for c in confs] == ["FSMC+AUKF", "FSMC+AUKF+DOB", "FSMC+AUKF+NONE"]
    runs = expand(CampaignDefinition(records=("kobe",), configurations=confs, seeds=1))
    opts = {r.config: r.twin_options for r in runs}
    assert opts == {"FSMC+AUKF": {}, "FSMC+AUKF+DOB": {"load_feedback": "dob"},
                    "FSMC+AUKF+NONE": {"load_feedback": "none"}}
    assert len({r.key for r in runs}) == 3  # three choices, three runs
    with pytest.raises(ConfigError, match="fsmc\\+aukf\\+observer"):
        parse_configs("fsmc+aukf+observer")


def test_campaign_twin_table_checks_the_load_feedback():
    defn = CampaignDefinition(records=("kobe",), configurations=parse_configs("fsmc"),
                              twin_options={"load_feedback": "dobb"})
    with pytest.raises(ConfigError, match="\\[twin\\] load_feedback 'dobb' is unknown"):
        check(defn)


def test_scenario_configurations_take_a_load_feedback(tmp_path):
    from shaketable.studies.scenarios import load_scenario

    base = (tmp_path / "s.toml")
    base.write_text('[records.k]\npeer_file = "x.AT2"\n[configs."FSMC+AUKF dob"]\n'
                    'controller = "fsmc"\nestimator = "aukf"\nload_feedback = "dob"\n')
    sc = load_scenario(base)
    assert [c.load_feedback for c in sc.configs] == ["dob"]
    base.write_text('[records.k]\npeer_file = "x.AT2"\n[configs.X]\ncontroller = "fsmc"\n'
                    'load_feedback = "obs"\n')
    with pytest.raises(ConfigError, match="load_feedback 'obs' is unknown"):
        load_scenario(base)


def test_live_options_check_the_load_feedback():
    from shaketable.dashboard.live import LiveManager, LiveOptions

    o = LiveOptions.from_json({"load_feedback": "dob"})
    assert "--load-feedback" in LiveManager(".")._run_args(o)
    with pytest.raises(ValueError, match="load_feedback 'x'"):
        LiveOptions.from_json({"load_feedback": "x"})


def test_configuration_file_sets_the_source(tmp_path):
    f = tmp_path / "lf.toml"
    f.write_text('[load_feedback]\nsource = "dob"\n[disturbance_observer]\nbandwidth_hz = 15.0\n')
    cfg = load_config(f)
    assert cfg.load_feedback.source == "dob" and cfg.disturbance_observer.bandwidth_hz == 15.0
    f.write_text('[load_feedback]\nsource = "kalman"\n')
    with pytest.raises(ConfigError, match=r"load_feedback\.source 'kalman'"):
        load_config(f)
