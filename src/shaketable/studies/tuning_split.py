"""The tuning split of data/scenario.toml ``[tuning]``: which records gains are tuned on.

The FEMA P695 far-field suite (22 records, 44 components) is split once, by record ID, into a
training half that `shaketable tune` may use and a test half that it never reads; the split,
the plant draws, the structure cases, the records' length and the sensor-noise seed are all
fixed in the file before any run. The comparison's own records (Kobe, Chalfant) are never
trained on: a record whose built-in name is a comparison record's fallback may only be in the
test half.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from shaketable.controllers.free_parameters import CONTROLLER_PARAMETERS
from shaketable.errors import ConfigError, MotionError
from shaketable.motions.library import catalog, entry

FEMA_FARFIELD_IDS = tuple(range(1, 23))  # FEMA P695 Table A-4A, records 1-22
STRUCTURE_CASES = {"bare": False, "structure": True}
TUNING_KEYS = {"train_records", "test_records", "plant_seeds", "structures", "duration_s",
               "seed", "result"}


@dataclass(frozen=True)
class TuningSplit:
    """The fixed split and the cases every tuning evaluation runs."""

    train_ids: tuple[int, ...]  # FEMA P695 far-field record IDs; both components of each
    test_ids: tuple[int, ...]
    plant_seeds: tuple[int, ...]  # plants drawn from the twin's uncertainty
    structures: tuple[bool, ...]  # False: bare table, True: the 11.9 kg structure mounted
    duration_s: float  # the first seconds of each record (its strong motion)
    seed: int = 0  # sensor-noise seed of every tuning run

    def __post_init__(self) -> None:
        for name, ids in (("train_records", self.train_ids), ("test_records", self.test_ids)):
            bad = [i for i in ids if i not in FEMA_FARFIELD_IDS]
            if bad or not ids or len(set(ids)) != len(ids):
                raise ConfigError(
                    f"scenario tuning.{name} = {list(ids)}: expected distinct FEMA P695 "
                    "far-field record IDs 1-22, at least one; fix the file")
        both = sorted(set(self.train_ids) & set(self.test_ids))
        if both:
            raise ConfigError(f"scenario tuning: record {both[0]} is in both train_records "
                              "and test_records; a record belongs to one split, fix the file")
        if not self.plant_seeds or any(s < 0 for s in self.plant_seeds):
            raise ConfigError(f"scenario tuning.plant_seeds = {list(self.plant_seeds)}: "
                              "expected a non-empty list of seeds >= 0, e.g. [101, 102]")
        if not self.structures:
            raise ConfigError("scenario tuning.structures = []: expected a non-empty list "
                              "from bare, structure")
        if not self.duration_s > 0:
            raise ConfigError(f"scenario tuning.duration_s = {self.duration_s}: expected a "
                              "positive number of seconds, e.g. 20")
        if self.seed < 0:
            raise ConfigError(f"scenario tuning.seed = {self.seed}: expected 0 or more")

    @classmethod
    def from_table(cls, table: dict[str, Any]) -> TuningSplit:
        """``[tuning]`` as parsed from TOML, checked (one message naming the value)."""
        missing = sorted({"train_records", "test_records", "plant_seeds", "structures",
                          "duration_s"} - set(table))
        if missing:
            raise ConfigError(f"scenario [tuning] has no {missing[0]}; add it (see the "
                              "packaged data/scenario.toml)")
        try:
            structures = tuple(STRUCTURE_CASES[str(s)] for s in table["structures"])
        except (KeyError, TypeError):
            raise ConfigError(f"scenario tuning.structures = {table['structures']!r}: expected "
                              "a list from bare, structure; fix the file") from None
        result = table.get("result", {})
        if not isinstance(result, dict) or any(
                k not in CONTROLLER_PARAMETERS or not isinstance(v, dict)
                for k, v in result.items()):
            raise ConfigError(f"scenario [tuning.result] = {result!r}: expected one table per "
                              f"controller from {', '.join(CONTROLLER_PARAMETERS)}, as "
                              "`shaketable tune --record-in-scenario` writes them; fix the file")
        try:
            return cls(train_ids=_ints(table["train_records"]),
                       test_ids=_ints(table["test_records"]),
                       plant_seeds=_ints(table["plant_seeds"]), structures=structures,
                       duration_s=float(table["duration_s"]), seed=int(table.get("seed", 0)))
        except (TypeError, ValueError):
            raise ConfigError(f"scenario [tuning] = {table!r}: expected lists of integers for "
                              "train_records, test_records and plant_seeds, seconds for "
                              "duration_s; fix the file") from None

    def train_records(self, forbidden: set[str] = frozenset()) -> tuple[str, ...]:
        """The training components' built-in names, in FEMA order (a then b).

        ``forbidden``: names (the comparison records and their fallbacks) never trained on;
        those that are no built-in record (a PEER file's name) cannot be in the suite.
        """
        names = _components(self.train_ids)
        banned = set()
        for name in forbidden:
            try:
                banned.add(entry(name).name)
            except MotionError:
                continue
        clash = [n for n in names if n in banned]
        if clash:
            raise ConfigError(f"scenario tuning.train_records holds {clash[0]!r}, a record of "
                              "the comparison; move its record ID to test_records")
        return names

    def test_records(self) -> tuple[str, ...]:
        return _components(self.test_ids)

    @property
    def structure_names(self) -> list[str]:
        return ["structure" if s else "bare" for s in self.structures]

    def as_dict(self) -> dict[str, Any]:
        return {"train_records": list(self.train_ids), "test_records": list(self.test_ids),
                "plant_seeds": list(self.plant_seeds), "structures": self.structure_names,
                "duration_s": self.duration_s, "seed": self.seed}


def _ints(values: Any) -> tuple[int, ...]:
    if isinstance(values, str | bytes) or not hasattr(values, "__iter__"):
        raise TypeError(values)
    out = []
    for v in values:
        if isinstance(v, bool) or int(v) != v:
            raise ValueError(v)
        out.append(int(v))
    return tuple(out)


def _components(ids: tuple[int, ...]) -> tuple[str, ...]:
    wanted = set(ids)
    return tuple(e.name for e in catalog() if e.record_id in wanted)
