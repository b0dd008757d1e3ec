"""``shaketable run``: play a ground motion on the simulated table and report the tracking."""

from __future__ import annotations

import json
import re
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import typer

from shaketable import choices
from shaketable.errors import EXIT_INTERRUPTED, EXIT_SAFETY_STOP, ConfigError
from shaketable.observers.load_feedback import DEFAULT_LOAD_FEEDBACK

# The run service's; importable from here as before (a light module: no kernel loads).
from shaketable.service.simulated import repeat_command, run_summary  # noqa: F401


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", Path(text).stem.lower()).strip("-") or "motion"


def default_out_dir(motion: str, controller: str, estimator: str, structure: bool, seed: int,
                    *, start: float = 0.0, duration: float | None = None,
                    scale: float | None = None, time_scale: float = 1.0,
                    camera: str = "model", config: Path | None = None, twin: str = "realistic",
                    plant_seed: int | None = None, faults: tuple[str, ...] = (),
                    q0_factor: float | None = None,
                    band_hz: tuple[float, float] | None = None,
                    load_feedback: str = DEFAULT_LOAD_FEEDBACK,
                    filter_input: str | None = None) -> Path:
    """runs/NAME, NAME telling every choice that changes the run, so different runs differ."""
    parts = [_slug(motion), controller, estimator]
    if load_feedback != DEFAULT_LOAD_FEEDBACK:
        parts.append(f"lf-{load_feedback}")
    if filter_input is not None:
        parts.append(f"in-{filter_input}")
    if structure:
        parts.append("structure")
    parts.append(f"s{seed}")
    if start:
        parts.append(f"from{start:g}s")
    if duration is not None:
        parts.append(f"{duration:g}s")
    if scale is not None:
        parts.append(f"x{scale:g}")
    if time_scale != 1.0:
        parts.append(f"ts{time_scale:g}")
    if camera != "model":
        parts.append(camera)
    if config is not None:
        parts.append(_slug(str(config)))
    if twin != "realistic":
        parts.append(twin)
    if plant_seed is not None:
        parts.append(f"p{plant_seed}")
    if q0_factor is not None:
        parts.append(f"q{q0_factor:g}")
    if band_hz is not None:
        parts.append(f"band{band_hz[0]:g}-{band_hz[1]:g}hz")
    if faults:
        parts.append("fault-" + "-".join(_slug(f.replace(":", "-").replace("@", "-"))
                                         for f in faults))
    return Path("runs") / "-".join(parts)


def _band(text: str) -> tuple[float, float]:
    """``--band LOW,HIGH`` as two frequencies, checked as the config's band is."""
    from shaketable.metrics.band import check_band

    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise ConfigError(f"--band {text!r}: expected two frequencies in Hz, LOW,HIGH; give "
                          "e.g. --band 0.1,33") from None
    return check_band((lo, hi), 1e-3, "--band")


def run(
    motion: str = typer.Option("kobe", "--motion", help="Built-in record name or a file path."),
    controller: str = typer.Option("pid", "--controller",
                                   help=choices.described(choices.CONTROLLERS)),
    estimator: str = typer.Option("none", "--estimator",
                                  help=choices.described(choices.ESTIMATORS)),
    structure: bool = typer.Option(False, "--structure",
                                   help="Mount the 11.9 kg flexible test structure."),
    seed: int = typer.Option(0, "--seed", help="Seed of every random draw (same seed, same run)."),
    duration: float | None = typer.Option(None, "--duration", help="Crop the record to SECONDS."),
    start: float = typer.Option(0.0, "--start", help="Start the crop at SECONDS of the record."),
    scale: float | None = typer.Option(None, "--scale",
                                       help="Amplitude factor (default: the largest that fits)."),
    time_scale: float = typer.Option(
        1.0, "--time-scale", help="Play the record this many times faster (similitude)."),
    camera: str = typer.Option("model", "--camera", help=choices.described(choices.CAMERAS)),
    twin: str = typer.Option("realistic", "--twin", help=choices.described(choices.TWINS)),
    plant_seed: int | None = typer.Option(
        None, "--plant-seed", help="Draw the plant's uncertain parameters (default: nominal)."),
    fault: list[str] = typer.Option(
        [], "--fault", help="Inject a sensor fault KIND:CHANNEL@START[+DURATION][=VALUE] "
        "(repeatable), e.g. freeze:linear_encoder@8."),
    q0_factor: str | None = typer.Option(
        None, "--q0-factor", help="The filter's start Q = FACTOR x default_q(), or 'tuned' "
        "for compare's scale (data/scenario.toml [q_tuning]); default 1."),
    load_feedback: str | None = typer.Option(
        None, "--load-feedback", help=choices.described(choices.LOAD_FEEDBACK)
        + " Default: the configuration's [load_feedback] source, filter."),
    filter_input: str | None = typer.Option(
        None, "--filter-input", help=choices.described(choices.FILTER_INPUTS)
        + " Default: the configuration's [model] input, voltage."),
    config: Path | None = typer.Option(None, "--config", help="TOML overriding the defaults."),
    band: str | None = typer.Option(
        None, "--band", help="The lab's band LOW,HIGH in Hz in which the acceleration is also "
        "judged (default: the config's [evaluation] band_hz, 0.1,33)."),
    out: Path | None = typer.Option(None, "--out", help="Results folder (default runs/NAME)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="Write tracking.png."),
    drive: Path | None = typer.Option(
        None, "--drive", help="Play this drive file (shaketable iterate); metrics against its "
        "target. Replaces --motion, --scale and the crop."),
    allow_drive_mismatch: bool = typer.Option(
        False, "--allow-drive-mismatch", help="Play a --drive iterated on another twin or "
        "rig, or with another controller, estimator or structure (refused otherwise)."),
) -> None:
    """Reproduce an earthquake on the simulated shaking table and show how well it tracked."""
    # Heavy imports (Numba, the kernels) here, so --help and mistakes answer at once.
    from shaketable.metrics.band import EvaluationParams
    from shaketable.output.files import json_safe
    from shaketable.output.folders import test_pause
    from shaketable.params import require_seed
    from shaketable.service.folder import open_folder
    from shaketable.service.simulated import SimulatedRunSpec, run_simulated
    from shaketable.sim.config import load_config
    from shaketable.sim.faults import parse_fault
    from shaketable.sim.reference import check_crop, check_drive, prepare_reference

    choices.require("--controller", controller, choices.CONTROLLERS)
    choices.require("--estimator", estimator, choices.ESTIMATORS)
    choices.require("--camera", camera, choices.CAMERAS)
    choices.require("--twin", twin, choices.TWINS)
    if load_feedback is not None:
        choices.require("--load-feedback", load_feedback, choices.LOAD_FEEDBACK)
    if filter_input is not None:
        choices.require("--filter-input", filter_input, choices.FILTER_INPUTS)
    if plant_seed is not None:
        require_seed("--plant-seed", plant_seed)
        if twin == "ideal":
            raise ConfigError("--plant-seed draws the realistic twin's plant; the ideal twin "
                              "has none: drop --plant-seed or use --twin realistic")
    faults = tuple(fault)
    if q0_factor is not None:
        from shaketable.studies.q_tuning import resolve_q0_factor

        q0_factor = resolve_q0_factor(q0_factor, "--q0-factor")
    twin_options = {"twin": twin, "plant_seed": plant_seed,
                    "faults": [parse_fault(f) for f in faults]}
    if q0_factor is not None:  # else simulate()'s default, RUN_Q0_FACTOR
        twin_options["estimator_init"] = {"q0_factor": q0_factor}
    if start < 0:
        raise ConfigError(f"--start {start:g}: expected seconds >= 0; give a later start")
    if not 0.01 <= time_scale <= 100:
        raise ConfigError(f"--time-scale {time_scale:g}: expected a factor in [0.01, 100]; "
                          "give a factor like 2 to play the record twice as fast")
    require_seed("--seed", seed)
    cfg = load_config(config)
    if filter_input is not None:
        cfg = replace(cfg, model=replace(cfg.model, input=filter_input))
    choices.require_filter_input(estimator, cfg.model.input)
    if load_feedback is None:
        load_feedback = cfg.load_feedback.source
    twin_options["load_feedback"] = load_feedback
    band_hz = None
    if band is not None:
        band_hz = _band(band)
        cfg = replace(cfg, evaluation=EvaluationParams(band_hz))
    played = None
    if drive is not None:  # the drive is the reference; the metrics compare with its target
        from shaketable.lab.drive_file import check_drive_fits, check_no_crop, prepared_from_drive

        check_no_crop(scale, duration, start, time_scale)
        prepared, played = prepared_from_drive(drive)
        if not allow_drive_mismatch:
            check_drive_fits(played, drive, controller=controller, estimator=estimator,
                             structure=structure, where={"played_on": "twin", "twin": twin,
                                                         "plant_seed": plant_seed})
        motion = str(drive)
        check_drive(prepared.reference, str(drive), cfg, structure)
    # The results folder is checked (and then locked) before the work, not found wanting
    # after it.
    if out is None:
        out = default_out_dir(motion, controller, estimator, structure, seed, start=start,
                              duration=duration, scale=scale, time_scale=time_scale,
                              camera=camera, config=config, twin=twin,
                              plant_seed=plant_seed, faults=faults, q0_factor=q0_factor,
                              band_hz=band_hz, load_feedback=load_feedback,
                              filter_input=filter_input)
    folder = open_folder(out)
    test_pause("prepare")
    if played is None:
        prepared = prepare_reference(motion, cfg, structure=structure, duration_s=duration,
                                     scale=scale, time_scale=time_scale, start_s=start)
        check_crop(prepared, start, duration)
    _check_faults_in_run(twin_options["faults"], prepared.reference)
    _check_memory(cfg, prepared.reference.x_m.size)
    spec = SimulatedRunSpec(motion=motion, controller=controller, estimator=estimator,
                            structure=structure, seed=seed, camera=camera, start=start,
                            duration=duration, time_scale=time_scale,
                            twin_options=twin_options, faults=faults, plot=plot, played=played)
    outcome = run_simulated(folder, out, prepared, cfg, spec, progress=_Bar)
    summary = outcome.summary
    if as_json:
        sys.stdout.write(json.dumps(json_safe(summary)) + "\n")
    else:
        _print_human(summary)
    if outcome.interrupted:
        sys.stderr.write(f"interrupted: partial results kept in {out}\n")
        raise typer.Exit(EXIT_INTERRUPTED)
    if outcome.interrupted_late:
        sys.stderr.write(f"interrupted after the results were complete: kept in {out}\n")
        raise typer.Exit(EXIT_INTERRUPTED)
    if summary["safety_stop"]:
        # the exit code of a safety stop everywhere, as `rig run` gives it
        raise typer.Exit(EXIT_SAFETY_STOP)


def _check_memory(cfg: Any, steps: int) -> None:
    """The twin draws every noise number of the run up front (as the virtual rig's session
    does): refuse a run that cannot fit the machine's free memory before allocating it."""
    from shaketable.memory import require_memory
    from shaketable.sim.twin_session import twin_bytes

    require_memory(twin_bytes(cfg, steps),
                   f"a run of {steps} steps at drive.current_loop_hz = "
                   f"{cfg.drive.current_loop_hz:g}",
                   "expected a shorter --duration or the drive's usual 10000 Hz current loop")


def _check_faults_in_run(faults: list, reference: Any) -> None:
    """A fault that starts after the run's last step would be injected nowhere."""
    end_s = (reference.x_m.size - 1) * reference.dt_s
    for f in faults:
        if f.start_s > end_s:
            raise ConfigError(
                f"--fault {f.spec}: starts at {f.start_s:g} s, after the run's end at "
                f"{end_s:.3f} s (run time, lead-in included); give an earlier START")


class _Bar:
    """The run's progress on stderr (cli/_progress.py): compiling the loop's kernels when they
    are not in the cache yet, the simulation, then each file written."""

    def __init__(self, motion: str, n: int, compiling: bool) -> None:
        from shaketable.cli._progress import Progress

        phase = "compiling the loop's kernels (once, 20-60 s)" if compiling else "simulating"
        self.progress = Progress(f"run {motion}", total=n, unit="steps", phase=phase)

    @property
    def terminal(self) -> bool:
        """The bar is drawn on a terminal (else the run says where it writes)."""
        return self.progress.terminal

    def __enter__(self) -> _Bar:
        self.progress.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.__exit__(*exc)

    def loop(self, k: int, n: int) -> None:
        from shaketable.output.folders import test_pause

        self.progress.update(done=k, total=n, phase="simulating")
        test_pause("loop")

    def writing(self, what: str, done: int, total: int) -> None:
        """The write after the loop, step ``done`` of ``total``: not a bar standing at 100 %."""
        self.progress.update(done=done, total=total, phase=f"writing {what}", unit="files")


def _print_human(s: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    has_est = "est_rmse_displacement_mm" in s
    t = Table(title=f"{s['motion']}  ({s['controller']} + {s['estimator']}, load feedback "
                    f"{s['load_feedback']}"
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
    lo, hi = s["band_hz"]
    t.add_row(f"  in {lo:g}-{hi:g} Hz (m/s²)", f"{s['rmse_acceleration_band_m_s2']:.4g}",
              f"{s['nrmse_acceleration_band_pct']:.3g}", *(("",) if has_est else ()))
    c = Console()
    c.print(t)
    c.print(f"in {lo:g}-{hi:g} Hz: PGA ratio {s['pga_ratio_band']:.3f}, "
            f"{s['spectrum_within_tolerance_pct']:.0f} % of the PSa ordinates within -10/+30 %")
    c.print(f"scale factor {s['scale_factor']:.4g} (binding: {s['binding_limit']}), "
            f"peak |x| {s['max_abs_displacement_mm']:.1f} mm, {s['steps']} steps in "
            f"{s['wall_time_s']:.2f} s")
    if s.get("nees_samples"):
        from shaketable.cli._consistency import consistency_line

        c.print(consistency_line(s), highlight=False)
    if s["safety_stop"]:
        c.print(f"[bold red]safety stop:[/] {s['safety_stop']}")
    written = sorted(f.name for f in Path(s["out_dir"]).iterdir()
                     if f.is_file() and not f.name.startswith("."))
    c.print(f"results: {s['out_dir']}/ ({', '.join(written)})"
            f"{'  [PARTIAL]' if s['partial'] else ''}")
