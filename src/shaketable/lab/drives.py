"""The iterated drive of a record, for callers such as ``compare``: one function each way.

``iterated_drive(record, ...)`` identifies the table under the given controller (unless an FRF
is given), iterates the drive for the record at the given levels and returns the best drive
with its target. ``run_drive(drive, cfg, ...)`` plays it and returns a RunResult whose
``x_ref_m``/``v_ref_m_s``/``a_ref_m_s2`` are the target, so ``tracking_metrics`` and the
spectrum metrics compare with the record, not with the drive.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shaketable.lab.drive_file import Drive, Triple, retarget
from shaketable.lab.frf import FRF
from shaketable.lab.iterate import IterationOutcome, IterationSettings, iterate_drive
from shaketable.lab.player import TwinPlayer
from shaketable.lab.twin import run_reference


@dataclass
class IteratedDrive:
    drive: Drive  # the best drive at the last level and its target
    outcome: IterationOutcome  # per-pass metrics (history), band, baseline
    frf: FRF


def iterated_drive(record: str, *, controller: str = "pid", estimator: str = "none",
                   structure: bool = False, seed: int = 0, duration_s: float | None = None,
                   start_s: float = 0.0, scale: float | None = None,
                   levels: tuple[float, ...] = (1.0,), iterations: int = 3,
                   cfg: Any = None, config_path: str | Path | None = None,
                   options: dict[str, Any] | None = None, frf: FRF | None = None,
                   out_dir: Path | None = None, **settings: Any) -> IteratedDrive:
    """The iterated drive for ``record`` (a built-in name or a file) on the twin.

    ``options`` are extra ``simulate()`` keywords (``twin``, ``plant_seed``, ``estimator_init``
    ...); ``settings`` further fields of IterationSettings (gain, eps, ...).
    """
    from shaketable.lab.identify import identify
    from shaketable.sim.config import load_config
    from shaketable.sim.reference import prepare_reference

    cfg = cfg if cfg is not None else load_config(config_path)
    if frf is None:
        frf = identify(cfg, controller=controller, estimator=estimator, structure=structure,
                       seed=seed, options=options).frf_a
    prep = prepare_reference(record, cfg, structure=structure, duration_s=duration_s,
                             scale=scale, start_s=start_s)
    ref = prep.reference
    target = Triple(ref.x_m, ref.v_m_s, ref.a_m_s2, ref.dt_s)
    attrs = {"target_name": prep.motion, "target_scale": prep.scale_factor,
             "binding_limit": prep.binding_limit, "controller": controller,
             "estimator": estimator, "structure": structure, "seed": seed,
             "duration_s": duration_s, "start_s": start_s}
    run_kw = {"controller": controller, "estimator": estimator, "structure": structure,
              "options": options}
    attrs.update(TwinPlayer(cfg, **run_kw).where, level=levels[-1])
    outcome = iterate_drive(target, frf, cfg, IterationSettings(levels=tuple(levels),
                                                                iterations=iterations,
                                                                **settings),
                            run_kw=run_kw, seed=seed, out_dir=out_dir, drive_attrs=attrs,
                            baseline=False)
    best = outcome.best_drive if outcome.best_drive is not None else target
    return IteratedDrive(Drive(best, target.scaled(levels[-1]), attrs), outcome, frf)


def run_drive(drive: Drive, cfg: Any, *, controller: str = "pid", estimator: str = "none",
              structure: bool = False, seed: int = 0, options: dict[str, Any] | None = None,
              meta: dict[str, Any] | None = None) -> Any:
    """Play ``drive`` and return the RunResult measured against its target."""
    result = run_reference(drive.drive, cfg, controller=controller, estimator=estimator,
                           structure=structure, seed=seed, options=options,
                           meta={"motion": drive.target_name, **(meta or {})})
    return retarget(result, drive)
