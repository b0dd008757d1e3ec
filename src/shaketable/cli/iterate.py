"""``shaketable iterate``: offline transfer-function iteration of a record's drive."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import typer

from shaketable import choices


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", Path(text).stem.lower()).strip("-") or "motion"


def iterate(
    motion: str = typer.Option("kobe", "--motion", help="Built-in record name or a file path."),
    controller: str = typer.Option("pid", "--controller",
                                   help=choices.described(choices.CONTROLLERS)),
    estimator: str = typer.Option("none", "--estimator",
                                  help=choices.described(choices.ESTIMATORS)),
    structure: bool = typer.Option(False, "--structure", help="Mount the 11.9 kg structure."),
    seed: int = typer.Option(0, "--seed", help="Seed of the first pass (pass k: seed + k)."),
    duration: float | None = typer.Option(None, "--duration", help="Crop the record to SECONDS."),
    start: float = typer.Option(0.0, "--start", help="Start the crop at SECONDS of the record."),
    scale: float | None = typer.Option(None, "--scale",
                                       help="Amplitude factor (default: the largest that fits)."),
    frf: Path | None = typer.Option(None, "--frf",
                                    help="frf.h5 from `shaketable identify` (default: identify "
                                         "first, with its defaults)."),
    levels: str = typer.Option("1.0", "--levels", help="Level schedule, e.g. 0.25,0.5,1.0."),
    iterations: int = typer.Option(3, "--iterations", help="Corrections after each level's "
                                                          "first pass."),
    gain: float = typer.Option(0.8, "--gain", help="Update gain of drive += gain H^-1 error."),
    eps: float = typer.Option(0.01, "--eps", help="Regularisation of H^-1 (relative)."),
    coherence: float = typer.Option(0.8, "--coherence",
                                    help="Use H only where its coherence is at least this."),
    band: str | None = typer.Option(None, "--band", help="Limit the correction to LOW,HIGH Hz."),
    spectrum_target: float = typer.Option(95.0, "--spectrum-target",
                                          help="Stop when this share (%) of PSa is within "
                                               "+-10 %."),
    carry: str = typer.Option("add", "--carry",
                              help="Next level's first drive: add the correction (add) or "
                                   "scale the drive (scale)."),
    stop: bool = typer.Option(True, "--stop/--no-stop",
                              help="Stop a level when the spectrum target is met or the error "
                                   "stops improving (--no-stop: every iteration)."),
    config: Path | None = typer.Option(None, "--config", help="TOML overriding the defaults."),
    twin: str = typer.Option("realistic", "--twin",
                             help="The twin the table's closed loop runs on: "
                                  + choices.described(choices.TWINS)),
    plant_seed: int | None = typer.Option(None, "--plant-seed",
                                          help="Draw the realistic plant's uncertain parameters."),
    out: Path | None = typer.Option(None, "--out", help="Results folder (default "
                                                        "runs/iterate-NAME...)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="Write convergence.png."),
) -> None:
    """Iterate the drive so the achieved acceleration matches the record; save every pass."""
    from shaketable.cli._lab_common import parse_floats, runner_options
    from shaketable.experiment.config import load_config
    from shaketable.experiment.output import json_safe
    from shaketable.experiment.reference import prepare_reference
    from shaketable.lab.identify import load_frf
    from shaketable.lab.iterate import IterationSettings

    choices.require("--controller", controller, choices.CONTROLLERS)
    choices.require("--estimator", estimator, choices.ESTIMATORS)
    choices.require("--twin", twin, choices.TWINS)
    settings = IterationSettings(
        levels=parse_floats("--levels", levels), iterations=iterations, gain=gain, eps=eps,
        coherence_threshold=coherence,
        band_hz=parse_floats("--band", band, 2) if band else None,
        spectrum_target_pct=spectrum_target, stop_early=stop, carry=carry)
    options = runner_options(twin, plant_seed)
    cfg = load_config(config)
    prep = prepare_reference(motion, cfg, structure=structure, duration_s=duration,
                             scale=scale, start_s=start)
    response = load_frf(frf) if frf is not None else None  # a bad --frf before the folder
    folder = _results_folder(out or Path("runs") / (
        f"iterate-{_slug(motion)}-{controller}-{estimator}"
        f"{'-structure' if structure else ''}-s{seed}"))
    with folder:
        summary = _iterate_into(folder, folder.begin(), frf, response, cfg, prep, settings,
                                options, controller, estimator, structure, seed, duration,
                                start, plot, as_json)
    out_dir = folder.path
    best_drive = summary["best_drive"]
    best = summary["iterations"][summary["best_pass"]]
    if as_json:
        sys.stdout.write(json.dumps(json_safe(summary)) + "\n")
        return
    if summary["baseline"]:
        b = summary["baseline"]
        sys.stdout.write(f"target played as it is: NRMSE {b['nrmse_acceleration_pct']:.3g} %, "
                         f"PSa within 10 % {b['psa_within_10pct']:.1f} %\n")
    sys.stdout.write(f"best drive: {best_drive} (NRMSE "
                     f"{best['nrmse_acceleration_pct']:.3g} %); play it with\n"
                     f"  shaketable run --drive {best_drive} --controller {controller} "
                     f"--estimator {estimator}{' --structure' if structure else ''}\n"
                     f"results: {out_dir}/\n")


def _results_folder(out: Path):
    """The results folder, checked before the work (experiment/folders.py)."""
    from shaketable.cli._lab_common import ITERATE_FILES
    from shaketable.experiment.folders import ResultFolder

    return ResultFolder(out, "--out", known=ITERATE_FILES)


def _iterate_into(folder, out_dir: Path, frf, response, cfg, prep, settings, options,
                  controller, estimator, structure, seed, duration, start, plot,
                  as_json) -> dict:
    """The iteration written into the temporary folder ``out_dir``, then moved into place
    whole; the summary's paths name the final folder."""
    from shaketable.cli._lab_common import relocated
    from shaketable.experiment.output import json_safe
    from shaketable.lab.drive_file import Triple
    from shaketable.lab.identify import identify, save_identification
    from shaketable.lab.iterate import iterate_drive

    final = folder.path
    if frf is not None:
        frf_path = str(frf)
    else:
        ident = identify(cfg, controller=controller, estimator=estimator, structure=structure,
                         seed=seed, options=options)
        frf_path = save_identification(ident, out_dir / "identify", plot=plot,
                                       named_as=final / "identify")["frf_h5"]
        response = ident.frf_a
    ref = prep.reference
    target = Triple(ref.x_m, ref.v_m_s, ref.a_m_s2, ref.dt_s)
    attrs = {"target_name": prep.motion, "target_scale": prep.scale_factor,
             "binding_limit": prep.binding_limit, "controller": controller,
             "estimator": estimator, "structure": structure, "seed": seed,
             "duration_s": duration, "start_s": start, "frf": frf_path}

    def show(entry: dict) -> None:
        if not as_json:
            sys.stderr.write(f"level {entry['level']:g} pass {entry['pass']}: acceleration "
                             f"NRMSE {entry['nrmse_acceleration_pct']:.3g} %, PSa within 10 % "
                             f"{entry['psa_within_10pct']:.1f} %, PGA ratio "
                             f"{entry['pga_ratio']:.3f}\n")

    outcome = iterate_drive(target, response, cfg, settings,
                            run_kw={"controller": controller, "estimator": estimator,
                                    "structure": structure, "options": options},
                            seed=seed, out_dir=out_dir, drive_attrs=attrs, on_pass=show)
    paths = {"out_dir": str(out_dir), "frf": frf_path}
    if plot:
        from shaketable.lab.plots import convergence_figure

        paths["convergence_png"] = str(convergence_figure(outcome.history, outcome.spectra,
                                                          out_dir / "convergence.png"))
    best = outcome.history[outcome.best_pass]
    summary = {"motion": prep.motion, "scale_factor": prep.scale_factor,
               "controller": controller, "estimator": estimator, "structure": structure,
               "band_hz": list(outcome.band_hz) if outcome.band_hz else None,
               "levels": list(settings.levels), "iterations": outcome.history,
               "baseline": outcome.baseline, "best_drive": best.get("drive"),
               "best_pass": outcome.best_pass, **paths}
    summary = relocated(json_safe(summary), out_dir, final)
    (out_dir / "iterate.json").write_text(json.dumps(summary, indent=2) + "\n")
    folder.write(lambda d: None, fresh=False)
    return summary
