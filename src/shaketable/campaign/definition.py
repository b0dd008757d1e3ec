"""A campaign definition: records, configurations, seeds, plant draws and twin options.

It comes from a TOML file (``[campaign]`` and an optional ``[twin]`` table of extra
``simulate()`` keywords) and/or the command's options, which win. Controller and estimator
names are checked against the runner's own lists, so a new controller is accepted as soon as
the runner knows it.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from shaketable.errors import ConfigError
from shaketable.params import read_toml
from shaketable.studies.q_tuning import TUNED, resolve_q0_factor, tuned_q0_factor

SUITES = ("fema-farfield",)
STRUCTURES = {"bare": (False,), "structure": (True,), "both": (False, True)}
# simulate() keywords a campaign sets itself; [twin] may not override them.
_OWN_KEYWORDS = {"reference", "cfg", "controller", "estimator", "structure", "seed",
                 "estimator_init", "progress", "meta", "camera", "plant_seed"}


@dataclass(frozen=True)
class Configuration:
    """One controller + estimator pair, named as in the reports ("FSMC+AUKF"), and optionally
    the load feedback ("FSMC+AUKF+DOB"; None: the twin configuration's)."""

    controller: str
    estimator: str
    load_feedback: str | None = None

    @property
    def name(self) -> str:
        base = f"{self.controller.upper()}+{self.estimator.upper()}"
        return base if self.load_feedback is None else f"{base}+{self.load_feedback.upper()}"


@dataclass(frozen=True)
class CampaignDefinition:
    records: tuple[str, ...]  # built-in names or file paths
    configurations: tuple[Configuration, ...]
    seeds: int = 3
    plant_draws: int | None = None  # None: the nominal plant (plant_seed not passed)
    duration_s: float | None = None  # None: the whole record
    structures: tuple[bool, ...] = (False,)
    scale: float | None = None  # None: the largest factor that fits (with the structure)
    config_path: str | None = None  # twin TOML over the packaged defaults
    twin_options: dict[str, Any] = field(default_factory=dict)  # extra simulate() keywords
    r0_factor: float = 10.0
    # the comparison's start: R x10 the truth, Q the tuned scale ([q_tuning]); build() resolves
    # "tuned", so a definition always holds the number its runs used
    q0_factor: float = field(default_factory=tuned_q0_factor)
    signals: bool = False
    source: str = ""  # where the records came from, for the report

    def as_dict(self) -> dict[str, Any]:
        return {"records": list(self.records),
                "configs": [c.name.lower() for c in self.configurations],
                "seeds": self.seeds, "plant_draws": self.plant_draws,
                "duration_s": self.duration_s,
                "structures": ["structure" if s else "bare" for s in self.structures],
                "scale": self.scale, "config": self.config_path,
                "twin": dict(self.twin_options), "r0_factor": self.r0_factor,
                "q0_factor": self.q0_factor, "signals": self.signals, "source": self.source}


def parse_configs(text: str | list[str], where: str = "--configs") -> tuple[Configuration, ...]:
    """"pid+none,fsmc+aukf,fsmc+aukf+dob" (or a list of such) into configurations; "pid"
    means "pid+none"; a third part names the load feedback (observers/load_feedback.py)."""
    from shaketable.choices import LOAD_FEEDBACK
    from shaketable.sim.runner import CONTROLLERS, ESTIMATORS

    items = text.split(",") if isinstance(text, str) else list(text)
    out: list[Configuration] = []
    for raw in items:
        item = str(raw).strip().lower()
        if not item:
            continue
        ctrl, _, rest = item.partition("+")
        est, _, lf = rest.partition("+")
        est = est or "none"
        if ctrl not in CONTROLLERS or est not in ESTIMATORS or (lf and lf not in LOAD_FEEDBACK):
            raise ConfigError(
                f"{where} entry {raw!r}: expected controller+estimator[+load feedback] with a "
                f"controller from {', '.join(CONTROLLERS)}, an estimator from "
                f"{', '.join(ESTIMATORS)} and a load feedback from {', '.join(LOAD_FEEDBACK)}, "
                "e.g. fsmc+aukf or fsmc+aukf+dob"
            )
        conf = Configuration(ctrl, est, lf or None)
        if conf not in out:
            out.append(conf)
    if not out:
        raise ConfigError(f"{where} is empty: give at least one, e.g. pid+none,fsmc+aukf")
    return tuple(out)


def factorial() -> tuple[Configuration, ...]:
    """Every controller with every one of the paper's estimators (the anchors are named in
    --configs when wanted: they are comparison points, not factors of the paper's design)."""
    from shaketable.sim.runner import CONTROLLERS, PAPER_ESTIMATORS

    return tuple(Configuration(c, e) for c in CONTROLLERS for e in PAPER_ESTIMATORS)


def suite_records(name: str) -> tuple[str, ...]:
    if name not in SUITES:
        raise ConfigError(f"--suite {name!r} is unknown; expected one of {', '.join(SUITES)}")
    from shaketable.motions.library import catalog

    return tuple(e.name for e in catalog())


def folder_records(folder: Path) -> tuple[str, ...]:
    """Every record file (by the readers' extensions) in ``folder``, sorted."""
    from shaketable.motions.readers import FORMATS

    if not folder.is_dir():
        raise ConfigError(f"--records {str(folder)!r} is not a folder; give a folder of records")
    files = sorted(str(p) for p in folder.iterdir()
                   if p.is_file() and p.suffix.lower() in FORMATS)
    if not files:
        raise ConfigError(f"--records {str(folder)!r} holds no record files "
                          f"({', '.join(sorted(FORMATS))}); give another folder")
    return tuple(files)


def simulate_keywords() -> set[str]:
    """The keywords this version's simulate() accepts (the twin gains some over time)."""
    from shaketable.sim.runner import simulate

    return set(inspect.signature(simulate).parameters)


def check(defn: CampaignDefinition) -> CampaignDefinition:
    """Validate a complete definition; every message names the value and the fix."""
    if defn.seeds < 1:
        raise ConfigError(f"seeds = {defn.seeds}: expected at least 1; give a positive count")
    if defn.duration_s is not None and not defn.duration_s > 0:
        raise ConfigError(f"duration = {defn.duration_s}: expected a positive number of seconds")
    if defn.scale is not None and not defn.scale > 0:
        raise ConfigError(f"scale = {defn.scale}: expected a positive factor, or omit it")
    if defn.r0_factor <= 0 or defn.q0_factor <= 0:
        raise ConfigError(f"r0_factor = {defn.r0_factor}, q0_factor = {defn.q0_factor}: "
                          "expected positive factors")
    if not defn.records:
        raise ConfigError("the campaign has no records: give --records DIR or --suite NAME")
    accepted = simulate_keywords()
    if defn.plant_draws is not None:
        if defn.plant_draws < 1:
            raise ConfigError(f"plant draws = {defn.plant_draws}: expected at least 1")
        if "plant_seed" not in accepted:
            raise ConfigError(f"plant draws = {defn.plant_draws}: this twin has no plant "
                              "uncertainty yet (simulate() takes no plant_seed); omit the option")
    if "load_feedback" in defn.twin_options:
        from shaketable.observers.load_feedback import load_feedback_kind

        load_feedback_kind(defn.twin_options["load_feedback"], "[twin] load_feedback")
    for key in defn.twin_options:
        if key in _OWN_KEYWORDS or key not in accepted:
            allowed = sorted(accepted - _OWN_KEYWORDS)
            raise ConfigError(f"twin option {key!r} is not a simulate() keyword this campaign "
                              f"may set; expected one of {', '.join(allowed) or '(none)'}")
    if defn.config_path is not None and not Path(defn.config_path).is_file():
        raise ConfigError(f"config {defn.config_path!r} is not a file; check the path")
    return defn


_CAMPAIGN_KEYS = {"suite", "records", "configs", "factorial", "seeds", "plant_draws",
                  "duration_s", "structure", "scale", "config", "r0_factor", "q0_factor",
                  "signals"}


def load_definition(path: Path) -> dict[str, Any]:
    """The raw settings of a campaign TOML file (checked for unknown keys), paths resolved."""
    data = read_toml(path)
    unknown = sorted(set(data) - {"campaign", "twin"})
    if unknown:
        raise ConfigError(f"unknown table [{unknown[0]}] in {path}; valid: [campaign], [twin]")
    camp = dict(data.get("campaign", {}))
    bad = sorted(set(camp) - _CAMPAIGN_KEYS)
    if bad:
        raise ConfigError(f"unknown key {bad[0]!r} in [campaign] of {path}; valid keys: "
                          f"{', '.join(sorted(_CAMPAIGN_KEYS))}")
    base = path.parent
    if isinstance(camp.get("records"), str):
        camp["records"] = str((base / camp["records"]).resolve())
    if isinstance(camp.get("config"), str):
        camp["config"] = str((base / camp["config"]).resolve())
    camp["twin"] = dict(data.get("twin", {}))
    return camp


def build(settings: dict[str, Any]) -> CampaignDefinition:
    """A definition from merged settings (file values overridden by the command's options)."""
    if settings.get("suite") and settings.get("records"):
        raise ConfigError("both a suite and records were given: give --records DIR or "
                          "--suite NAME, not both")
    if settings.get("suite"):
        records, source = suite_records(str(settings["suite"])), str(settings["suite"])
    elif isinstance(settings.get("records"), list | tuple):
        records, source = tuple(str(r) for r in settings["records"]), "listed records"
    elif settings.get("records"):
        folder = Path(settings["records"])
        records, source = folder_records(folder), str(folder)
    else:
        records, source = (), ""
    if settings.get("factorial"):
        configs = factorial()
    else:
        configs = parse_configs(settings.get("configs") or "pid+none,fsmc+aukf")
    structure = str(settings.get("structure") or "bare")
    if structure not in STRUCTURES:
        raise ConfigError(f"structure {structure!r}: expected one of {', '.join(STRUCTURES)}")
    defn = CampaignDefinition(
        records=records, configurations=configs,
        seeds=3 if settings.get("seeds") is None else int(settings["seeds"]),
        plant_draws=(None if settings.get("plant_draws") is None
                     else int(settings["plant_draws"])),
        duration_s=(None if settings.get("duration_s") is None
                    else float(settings["duration_s"])),
        structures=STRUCTURES[structure],
        scale=None if settings.get("scale") is None else float(settings["scale"]),
        config_path=settings.get("config"),
        twin_options=dict(settings.get("twin") or {}),
        r0_factor=float(settings.get("r0_factor", 10.0)),
        q0_factor=resolve_q0_factor(settings.get("q0_factor", TUNED), "q0_factor"),
        signals=bool(settings.get("signals", False)), source=source)
    return check(defn)

