"""``shaketable run``: play a ground motion on the simulated table and report the tracking."""

from __future__ import annotations

import json
import re
import sys
import time
from pathlib import Path

import typer

from shaketable.errors import ConfigError


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", Path(text).stem.lower()).strip("-") or "motion"


def _choice(name: str, value: str, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ConfigError(f"{name} {value!r} is unknown; expected one of {', '.join(allowed)}")
    return value


def run(
    motion: str = typer.Option("kobe", "--motion", help="Built-in record name or a file path."),
    controller: str = typer.Option("pid", "--controller", help="pid, smc, smc-sign or fsmc."),
    estimator: str = typer.Option("none", "--estimator",
                                  help="none, ekf, ukf, aekf or aukf."),
    structure: bool = typer.Option(False, "--structure",
                                   help="Mount the 11.9 kg flexible test structure."),
    seed: int = typer.Option(0, "--seed", help="Seed of every random draw (same seed, same run)."),
    duration: float | None = typer.Option(None, "--duration", help="Crop the record to SECONDS."),
    start: float = typer.Option(0.0, "--start", help="Start the crop at SECONDS of the record."),
    scale: float | None = typer.Option(None, "--scale",
                                       help="Amplitude factor (default: the largest that fits)."),
    time_scale: float = typer.Option(
        1.0, "--time-scale", help="Play the record this many times faster (similitude)."),
    camera: str = typer.Option("model", "--camera", help="model or rendered."),
    twin: str = typer.Option("realistic", "--twin",
                             help="realistic (compliant, delayed, imperfect) or ideal (rigid)."),
    plant_seed: int | None = typer.Option(
        None, "--plant-seed", help="Draw the plant's uncertain parameters (default: nominal)."),
    config: Path | None = typer.Option(None, "--config", help="TOML overriding the defaults."),
    out: Path | None = typer.Option(None, "--out", help="Results folder (default runs/NAME)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="Write tracking.png."),
    drive: Path | None = typer.Option(
        None, "--drive", help="Play this drive file (shaketable iterate); metrics against its "
        "target. Replaces --motion, --scale and the crop."),
) -> None:
    """Reproduce an earthquake on the simulated shaking table and show how well it tracked."""
    # Heavy imports (Numba, the kernels) here, so --help and mistakes answer at once.
    from shaketable.experiment.config import load_config
    from shaketable.experiment.output import json_safe, write_run
    from shaketable.experiment.reference import prepare_reference
    from shaketable.experiment.runner import CAMERAS, CONTROLLERS, ESTIMATORS, TWINS, simulate
    from shaketable.experiment.summary import (
        command_metrics,
        estimation_metrics,
        tracking_metrics,
    )
    from shaketable.params import to_mapping

    _choice("controller", controller, CONTROLLERS)
    _choice("estimator", estimator, ESTIMATORS)
    _choice("camera", camera, CAMERAS)
    _choice("twin", twin, TWINS)
    if plant_seed is not None and not 0 <= plant_seed < 2**63:
        raise ConfigError(f"--plant-seed {plant_seed}: expected a whole number in "
                          "[0, 2**63 - 1]; give --plant-seed 0, 1, 2, ...")
    if plant_seed is not None and twin == "ideal":
        raise ConfigError("--plant-seed draws the realistic twin's plant; the ideal twin has "
                          "none: drop --plant-seed or use --twin realistic")
    if start < 0:
        raise ConfigError(f"--start {start:g}: expected seconds >= 0; give a later start")
    if not 0.01 <= time_scale <= 100:
        raise ConfigError(f"--time-scale {time_scale:g}: expected a factor in [0.01, 100]; "
                          "give a factor like 2 to play the record twice as fast")
    cfg = load_config(config)
    played = None
    if drive is not None:  # the drive is the reference; the metrics compare with its target
        if scale is not None or duration is not None or start or time_scale != 1.0:
            raise ConfigError("--drive with --scale/--duration/--start/--time-scale: the drive "
                              "file fixes the record and its scale; leave those options out")
        from shaketable.lab.drive_file import prepared_from_drive

        prepared, played = prepared_from_drive(drive)
        motion = str(drive)
    else:
        prepared = prepare_reference(motion, cfg, structure=structure, duration_s=duration,
                                     scale=scale, time_scale=time_scale, start_s=start)
    out_dir = out or Path("runs") / (
        f"{_slug(motion)}-{controller}-{estimator}{'-structure' if structure else ''}-s{seed}"
    )
    meta = {"motion": prepared.motion, "scale_factor": prepared.scale_factor,
            "binding_limit": prepared.binding_limit}
    twin_options = {"twin": twin, "plant_seed": plant_seed}

    from shaketable._numba_cache import loop_is_compiled, mark_compiled
    from shaketable.estimators.dispatch import FAMILY_OF

    family = FAMILY_OF[estimator]
    if not loop_is_compiled(family):
        sys.stderr.write("compiling the 1 kHz loop's kernels: once after an install or an "
                         "update, 5-15 s\n")
    show_progress = sys.stderr.isatty()
    started = time.perf_counter()
    if show_progress:
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        with Progress(TextColumn("[bold]simulating[/] {task.description}"), BarColumn(),
                      TextColumn("{task.percentage:>3.0f}%"), TimeRemainingColumn(),
                      console=Console(stderr=True), transient=True) as bar:
            task = bar.add_task(prepared.motion, total=prepared.reference.x_m.size)
            result = simulate(prepared.reference, cfg, controller=controller,
                              estimator=estimator, structure=structure, seed=seed,
                              camera=camera, meta=meta, **twin_options,
                              progress=lambda k, n: bar.update(task, completed=k))
    else:
        result = simulate(prepared.reference, cfg, controller=controller, estimator=estimator,
                          structure=structure, seed=seed, camera=camera, meta=meta,
                          **twin_options)
    wall = time.perf_counter() - started
    if played is not None:
        from shaketable.lab.drive_file import retarget

        retarget(result, played)
    if result.steps > 0:
        mark_compiled(family)

    summary = {
        "motion": prepared.motion, "controller": controller, "estimator": estimator,
        "structure": structure, "seed": seed, "camera": camera, "twin": twin,
        "plant_seed": plant_seed, "time_scale": time_scale,
        "scale_factor": prepared.scale_factor, "binding_limit": prepared.binding_limit,
        **tracking_metrics(result), **estimation_metrics(result), **command_metrics(result),
        "safety_stop": result.meta["safety_stop"], "partial": result.meta["partial"],
        "steps": result.steps, "steps_planned": result.meta["steps_planned"],
        "wall_time_s": wall, "out_dir": str(out_dir),
    }
    header = (
        "The full configuration of this run; repeat it with\n"
        f"  shaketable run --motion {motion} --controller {controller} --estimator {estimator}"
        f"{' --structure' if structure else ''} --seed {seed} --camera {camera} --twin {twin}"
        f"{f' --plant-seed {plant_seed}' if plant_seed is not None else ''}"
        f"{f' --start {start:g}' if start else ''}"
        f"{f' --duration {duration:g}' if duration is not None else ''}"
        f"{f' --time-scale {time_scale:g}' if time_scale != 1.0 else ''}"
        f" --scale {prepared.scale_factor!r} --config config.toml\n"
        f"(scale factor {prepared.scale_factor:.6g}, binding limit {prepared.binding_limit})"
    )
    if drive is not None:  # the drive file carries the record and its scale
        header = re.sub(r" --scale \S+", "", header.replace(f"--motion {motion}",
                                                            f"--drive {drive}"))
    write_run(result, out_dir, summary, to_mapping(cfg), plot=plot, header=header)

    if as_json:
        sys.stdout.write(json.dumps(json_safe(summary)) + "\n")
    else:
        _print_human(summary)
    if result.meta["interrupted"]:
        sys.stderr.write(f"interrupted: partial results kept in {out_dir}\n")
        raise typer.Exit(130)


def _print_human(s: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    has_est = "est_rmse_displacement_mm" in s
    t = Table(title=f"{s['motion']}  ({s['controller']} + {s['estimator']}"
                    f"{', structure' if s['structure'] else ''}, seed {s['seed']})")
    for name in ("", "RMSE", "NRMSE %", *(("estimate RMSE",) if has_est else ())):
        t.add_column(name, justify="right" if name else "left")
    for label, quantity in (("displacement (mm)", "displacement_mm"),
                            ("velocity (mm/s)", "velocity_mm_s"),
                            ("acceleration (m/s²)", "acceleration_m_s2")):
        name = quantity.split("_")[0]
        row = [label, f"{s['rmse_' + quantity]:.4g}", f"{s[f'nrmse_{name}_pct']:.3g}"]
        if has_est:
            row.append(f"{s['est_rmse_' + quantity]:.4g}")
        t.add_row(*row)
    c = Console()
    c.print(t)
    c.print(f"scale factor {s['scale_factor']:.4g} (binding: {s['binding_limit']}), "
            f"peak |x| {s['max_abs_displacement_mm']:.1f} mm, {s['steps']} steps in "
            f"{s['wall_time_s']:.2f} s")
    if s["safety_stop"]:
        c.print(f"[bold red]safety stop:[/] {s['safety_stop']}")
    written = sorted(f.name for f in Path(s["out_dir"]).iterdir() if f.is_file())
    c.print(f"results: {s['out_dir']}/ ({', '.join(written)})"
            f"{'  [PARTIAL]' if s['partial'] else ''}")
