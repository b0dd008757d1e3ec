"""``shaketable rig``: a virtual rig serving the twin over UDP, and the real-time controller.

    shaketable rig virtual --port 5005             # the twin behind the protocol, 1 kHz
    shaketable rig run --rig udp://127.0.0.1:5005  # the controller in real time against it

The protocol is docs/rig-protocol.md; a real table's front end that speaks it takes the place
of the virtual rig.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import typer

from shaketable import choices
from shaketable.errors import ConfigError
from shaketable.observers.load_feedback import DEFAULT_LOAD_FEEDBACK

app = typer.Typer(help="Run the controller in real time against a rig (virtual or real).",
                  no_args_is_help=True, add_completion=False, rich_markup_mode=None)


@app.command("virtual")
def virtual(
    port: int = typer.Option(5005, "--port", help="UDP port to listen on (0: any free one)."),
    host: str = typer.Option("127.0.0.1", "--host", help="Address to listen on."),
    lockstep: bool = typer.Option(False, "--lockstep",
                                  help="One rig step per command (exact tests), no clock."),
    no_voltages: bool = typer.Option(
        False, "--no-voltages", help="Simulate a drive without a voltage monitor: vd, vq are "
        "NaN in every sample and the handshake says so (the filters then take the current)."),
    twin: str = typer.Option("realistic", "--twin", help=choices.described(choices.TWINS)),
    structure: bool = typer.Option(False, "--structure", help="Mount the test structure."),
    seed: int = typer.Option(0, "--seed", help="Seed of the twin's noise (each session)."),
    plant_seed: int | None = typer.Option(None, "--plant-seed",
                                          help="Draw the realistic plant's parameters."),
    config: Path | None = typer.Option(None, "--config", help="TOML overriding the defaults."),
    camera: str = typer.Option("model", "--camera", help=choices.described(choices.CAMERAS)),
    watchdog_ms: float | None = typer.Option(None, "--watchdog-ms",
                                             help="Drive watchdog: torque off after this long "
                                                  "without a valid command (default 10 ms; "
                                                  "the desktop profile's with --desktop)."),
    desktop: bool = typer.Option(False, "--desktop",
                                 help="The desktop profile (data/desktop.toml): a longer "
                                      "watchdog for a host without PREEMPT_RT; said on stderr."),
    drop_pct: float = typer.Option(0.0, "--drop-pct", help="Lose this % of datagrams."),
    delay_ms: float = typer.Option(0.0, "--delay-ms", help="Delay every sample this long."),
    jitter_ms: float = typer.Option(0.0, "--jitter-ms",
                                    help="Plus a uniform random delay up to this long."),
    freeze_sensor: list[str] = typer.Option(
        [], "--freeze-sensor", help="NAME@SECONDS (enc, shaft, acc, cam): hold from then on."),
    stop_answering_after: float | None = typer.Option(
        None, "--stop-answering-after", help="Go silent after SECONDS of run time."),
    stop_answering_session: int | None = typer.Option(
        None, "--stop-answering-session",
        help="With --stop-answering-after: only in the Nth session (1: the first; default: "
             "every session), e.g. one pass of `iterate --rig`."),
    trip_watchdog_at: float | None = typer.Option(
        None, "--trip-watchdog-at", help="Fire the drive watchdog at SECONDS of run time, as "
        "if commands had stopped arriving (lock step included)."),
    fault: list[str] = typer.Option(
        [], "--fault", help="A sensor fault as `run --fault` injects it: "
        "KIND:CHANNEL@START[+DURATION][=VALUE] (repeatable)."),
    realtime: bool = typer.Option(True, "--realtime/--no-realtime",
                                  help="Ask for SCHED_FIFO and a pinned CPU."),
    max_steps: int | None = typer.Option(
        None, "--max-steps", help="Refuse a HELLO planning more 1 ms steps than this "
        "(default 30 min of steps; a HELLO is also refused beyond half the free memory)."),
    session_timeout_s: float | None = typer.Option(
        None, "--session-timeout-s",
        help="End a session whose controller has sent nothing valid for this long (10 s)."),
) -> None:
    """Serve the twin behind the rig protocol until stopped (Ctrl-C), one session after
    another."""
    from shaketable.experiment.config import load_config
    from shaketable.rig.twin_session import TwinOptions
    from shaketable.rig.virtual import (
        MAX_STEPS,
        SESSION_TIMEOUT_S,
        Faults,
        VirtualRig,
        parse_freeze,
    )

    choices.require("--twin", twin, choices.TWINS)
    choices.require("--camera", camera, choices.CAMERAS)
    if plant_seed is not None and twin == "ideal":
        raise ConfigError("--plant-seed draws the realistic twin's plant; the ideal twin has "
                          "none: drop --plant-seed or use --twin realistic")
    if not 0 <= port < 65536:
        raise ConfigError(f"--port {port}: expected 0..65535; give a free port or 0")
    if watchdog_ms is None:
        from shaketable.rig.profile import SHIPPED_WATCHDOG_MS, load_profile

        watchdog_ms = SHIPPED_WATCHDOG_MS
        if desktop:
            watchdog_ms = load_profile().watchdog_ms
            sys.stderr.write(f"virtual rig: desktop profile (not a real table's watchdog): "
                             f"drive watchdog {SHIPPED_WATCHDOG_MS:g} ms -> {watchdog_ms:g} ms\n")
    faults = Faults(drop_pct, delay_ms, jitter_ms,
                    tuple(parse_freeze(f) for f in freeze_sensor), stop_answering_after,
                    stop_answering_session, trip_watchdog_at)
    cfg = load_config(config)
    if camera == "rendered" and not lockstep:
        sys.stderr.write("virtual rig: note: --camera rendered renders and tracks each frame "
                         "inside the 1 kHz loop (milliseconds per frame); expect late ticks "
                         "without --lockstep\n")
    from shaketable.sensors.faults import parse_fault

    opts = TwinOptions(twin, structure, seed, plant_seed, camera,
                       tuple(parse_fault(f) for f in fault))
    rig = VirtualRig(cfg, opts, host=host, port=port, lockstep=lockstep,
                     no_voltages=no_voltages, watchdog_s=watchdog_ms * 1e-3, faults=faults,
                     max_steps=MAX_STEPS if max_steps is None else max_steps,
                     session_timeout_s=(SESSION_TIMEOUT_S if session_timeout_s is None
                                        else session_timeout_s))
    if realtime and not lockstep:
        from shaketable.rig.realtime import setup_realtime

        info = setup_realtime(40, 0)
        for k, v in info.items():
            sys.stderr.write(f"virtual rig: real time: {k}: {v}\n")
    # Warm the twin's kernels before the first session (a first session would wait for them).
    from shaketable.rig.twin_session import TwinSession

    warm = TwinSession(cfg, opts, 10)
    warm.idle_sample()
    warm.start_run()
    warm.step(warm.off)
    sys.stdout.write(f"listening on udp://{rig.address[0]}:{rig.address[1]} "
                     f"({'lockstep' if lockstep else '1 kHz wall clock'}, twin {twin}, "
                     f"seed {seed})\n")
    sys.stdout.flush()
    rig.serve()


@app.command("run")
def run(
    rig: str = typer.Option(..., "--rig", help="udp://HOST:PORT of the rig."),
    motion: str = typer.Option("kobe", "--motion", help="Built-in record name or a file path."),
    controller: str = typer.Option("pid", "--controller",
                                   help=choices.described(choices.CONTROLLERS)),
    estimator: str = typer.Option("none", "--estimator",
                                  help=choices.described(choices.ESTIMATORS)),
    structure: bool = typer.Option(False, "--structure",
                                   help="The test structure is mounted (scaling)."),
    seed: int = typer.Option(0, "--seed", help="Recorded with the run (the rig draws noise)."),
    duration: float | None = typer.Option(None, "--duration", help="Crop the record to SECONDS."),
    start: float = typer.Option(0.0, "--start", help="Start the crop at SECONDS of the record."),
    scale: float | None = typer.Option(None, "--scale", help="Amplitude factor."),
    time_scale: float = typer.Option(1.0, "--time-scale", help="Play this many times faster."),
    camera: str = typer.Option("model", "--camera",
                               help="The camera model the estimator's noise is set from."),
    load_feedback: str | None = typer.Option(
        None, "--load-feedback", help=choices.described(choices.LOAD_FEEDBACK)
        + " Default: the configuration's [load_feedback] source, filter."),
    config: Path | None = typer.Option(None, "--config", help="TOML overriding the defaults."),
    out: Path | None = typer.Option(None, "--out", help="Results folder (default runs/NAME)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="Write tracking.png, timing.png."),
    realtime: bool = typer.Option(True, "--realtime/--no-realtime",
                                  help="Ask for SCHED_FIFO, mlockall and a pinned CPU."),
    live_camera: str | None = typer.Option(
        None, "--live-camera",
        help="Camera on this host (device index, video file or URL) instead of the rig's."),
    mark_size_mm: tuple[float, float] = typer.Option(
        (40.0, 30.0), "--mark-size-mm", help="The tracked mark's width and height, mm."),
    desktop: bool = typer.Option(
        False, "--desktop", help="The desktop profile (data/desktop.toml): the interlocks a "
        "host without PREEMPT_RT trips, widened; each relaxed setting is printed."),
    tap: Path | None = typer.Option(
        None, "--tap", help="Copy each cycle into a shared ring at PATH for "
        "`shaketable dashboard` (it passes this itself)."),
    drive: Path | None = typer.Option(
        None, "--drive", help="Play this drive file (`shaketable iterate --rig`); metrics "
        "against its target. Replaces --motion, --scale and the crop."),
    allow_drive_mismatch: bool = typer.Option(
        False, "--allow-drive-mismatch", help="Play a --drive iterated on another rig or a "
        "twin, or with another controller, estimator or structure (refused otherwise)."),
) -> None:
    """Play a ground motion on a rig in real time: handshake, pretest, arm, ramp in, run, ramp
    out, disarm. Exit 3 on a safety stop (folder written, marked partial)."""
    from shaketable.cli.run import _slug
    from shaketable.experiment.config import load_config
    from shaketable.experiment.folders import ResultFolder
    from shaketable.experiment.output import RUN_FILES, json_safe, write_run
    from shaketable.experiment.reference import prepare_reference
    from shaketable.params import to_mapping
    from shaketable.rig.address import resolve_rig_url
    from shaketable.rig.rtloop import PretestError, run_on_rig

    host, port = resolve_rig_url(rig)
    choices.require("--controller", controller, choices.CONTROLLERS)
    choices.require("--estimator", estimator, choices.ESTIMATORS)
    choices.require("--camera", camera, choices.CAMERAS)
    if load_feedback is not None:
        choices.require("--load-feedback", load_feedback, choices.LOAD_FEEDBACK)
    if start < 0:
        raise ConfigError(f"--start {start:g}: expected seconds >= 0; give a later start")
    profile = None
    if desktop:
        from shaketable.rig.profile import load_config_with_profile

        cfg, profile = load_config_with_profile(config, sys.stderr)
    else:
        cfg = load_config(config)
    if load_feedback is None:
        load_feedback = cfg.load_feedback.source
    else:
        import dataclasses

        from shaketable.observers.load_feedback import LoadFeedbackParams

        cfg = dataclasses.replace(cfg, load_feedback=LoadFeedbackParams(load_feedback))
    played = None
    on_welcome = None
    if drive is not None:
        from shaketable.lab.drive_file import check_drive_fits, check_no_crop, prepared_from_drive

        check_no_crop(scale, duration, start, time_scale)
        prepared, played = prepared_from_drive(drive)
        motion = str(drive)
        if not allow_drive_mismatch:
            def fits(where: dict) -> None:
                check_drive_fits(played, drive, controller=controller, estimator=estimator,
                                 structure=structure, where=where)

            # A drive iterated on a twin (or unrecorded) is refused before connecting; one
            # iterated on a rig once this rig has said who it is (the WELCOME), before the
            # pretest: a mismatch never arms the table.
            if played.attrs.get("played_on") != "rig":
                fits({"played_on": "rig", "rig": rig})

            def on_welcome(w) -> None:
                fits({"played_on": "rig", "rig": w.description})
    else:
        prepared = prepare_reference(motion, cfg, structure=structure, duration_s=duration,
                                     scale=scale, time_scale=time_scale, start_s=start)
    out_dir = out or Path("runs") / (
        f"rig-{_slug(motion)}-{controller}-{estimator}"
        f"{'' if load_feedback == DEFAULT_LOAD_FEEDBACK else '-lf-' + load_feedback}"
        f"{'-structure' if structure else ''}"
        f"-s{seed}")
    # Checked by content and locked before the run, written into a temporary sibling and
    # moved into place whole (experiment/folders.py), as `run` does: a file, a foreign folder
    # or a busy one is refused before the table moves, and no rerun leaves old files behind.
    folder = ResultFolder(out_dir, "--out", known=RUN_FILES | {"timing.png", "pretest.json"})
    with folder:
        out_dir = folder.path
        tap_writer = None
        if tap is not None:
            from shaketable.dashboard.tap import TapWriter

            try:
                # Created here, never over an existing file (a ring is 15 MB of rows).
                os.close(os.open(tap, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
                tap_writer = TapWriter(tap)
            except FileExistsError:
                raise ConfigError(f"--tap {tap}: exists; give a new path for the ring (it is "
                                  "never written over an existing file)") from None
            except OSError as exc:
                raise ConfigError(f"--tap {tap}: cannot create the ring there ({exc}); give a "
                                  "writable path, e.g. under /dev/shm") from None
        lc = None
        if live_camera is not None:
            from shaketable.rig.live_camera import LiveCamera

            # The tracker's thread must not hold the interpreter for long: switch often.
            sys.setswitchinterval(2e-4)
            src: int | str = int(live_camera) if live_camera.isdigit() else live_camera
            lc = LiveCamera(src, mark_size_mm, exposure_s=cfg.camera.exposure_s,
                            loop_file=True).start()
        started = time.perf_counter()
        try:
            rr = run_on_rig(host, port, prepared.reference, cfg, controller=controller,
                            estimator=estimator, camera=camera, realtime=realtime,
                            live_camera=lc, tap=tap_writer, on_welcome=on_welcome)
        except PretestError as exc:
            # The report goes into a new folder only: a previous run's results are not
            # replaced by a run that never armed (nor mixed with it).
            kept = folder.path.is_dir() and any(folder.path.iterdir())
            if kept:
                where = f"{out_dir} unchanged (it holds a previous run)"
            else:
                report = json.dumps(json_safe(exc.report), indent=2) + "\n"
                folder.write(lambda d: (d / "pretest.json").write_text(report))
                where = f"report in {out_dir / 'pretest.json'}"
            if exc.report.get("interrupted"):
                sys.stderr.write(f"interrupted in the pretest: not armed; {where}\n")
                raise typer.Exit(130) from None
            sys.stderr.write(f"error: pretest failed, not armed: {exc}; {where}\n")
            raise typer.Exit(3) from None
        finally:
            if lc is not None:
                lc.stop()
        wall = time.perf_counter() - started
        result = rr.result
        if played is not None:
            from shaketable.lab.drive_file import retarget

            retarget(result, played)
        result.meta.update(motion=prepared.motion, scale_factor=prepared.scale_factor,
                           binding_limit=prepared.binding_limit, structure=structure, seed=seed)
        summary = {
            "motion": prepared.motion, "controller": controller, "estimator": estimator,
            "load_feedback": load_feedback, "filter_input": rr.filter_input,
            "structure": structure, "seed": seed, "camera": camera, "rig": rig,
            "rig_description": rr.rig, "time_scale": time_scale,
            "scale_factor": prepared.scale_factor, "binding_limit": prepared.binding_limit,
            **_metrics(result, cfg.evaluation.band_hz),
            "safety_stop": rr.safety_stop, "detector": rr.detector,
            "partial": result.meta["partial"], "steps": result.steps,
            "steps_planned": result.meta["steps_planned"], "timing": rr.timing,
            "link": rr.link, "pretest": rr.pretest, "realtime": rr.realtime,
            "profile": profile,
            "wall_time_s": wall, "out_dir": str(out_dir),
        }
        header = (
            "The configuration of this rig run; repeat it with\n"
            f"  shaketable rig run --rig {rig} --{'drive' if played else 'motion'} {motion} "
            f"--controller {controller} "
            f"--estimator {estimator} --load-feedback {load_feedback}"
            f"{' --structure' if structure else ''} --seed {seed}"
            f"{f' --duration {duration:g}' if duration is not None else ''}"
            f"{'' if played else f' --scale {prepared.scale_factor!r}'} --config config.toml"
        )
        from shaketable.experiment.result import RunResult

        # Every armed step (ramps and any ramp-down included) with its phase and the rig's status.
        full = RunResult(rr.full_signals, dict(result.meta))

        # the configuration as run: the filters' model input may have come from the handshake
        import dataclasses

        ran = dataclasses.replace(cfg, model=dataclasses.replace(cfg.model,
                                                                 input=rr.filter_input))

        def write(d: Path) -> None:
            write_run(full if full.signals else result, d, summary, to_mapping(ran),
                      plot=plot, header=header)
            if plot and rr.timing["cycles"] > 0:
                _timing_plot(rr, d / "timing.png")

        folder.write(write)
        if as_json:
            sys.stdout.write(json.dumps(json_safe(summary)) + "\n")
        else:
            _print_human(summary)
        if rr.exit_code:
            if rr.safety_stop:
                sys.stderr.write(f"safety stop: {rr.safety_stop}; partial results in {out_dir}\n")
            raise typer.Exit(rr.exit_code)


def _metrics(result, band_hz: tuple[float, float]) -> dict:
    from shaketable.experiment.summary import (
        command_metrics,
        estimation_metrics,
        tracking_metrics,
    )

    if result.steps == 0:
        return {}
    if result.meta.get("truth"):
        return {"tracking_source": "truth (virtual rig's debug extension)",
                **tracking_metrics(result, band_hz), **estimation_metrics(result),
                **command_metrics(result)}
    # A real rig has no truth: the table's motion as measured (linear encoder, estimate).
    from shaketable.rig.measured import SOURCE, measured_view

    measured = measured_view(result)
    return {"tracking_source": SOURCE,
            **tracking_metrics(measured, band_hz), **command_metrics(measured)}


def _timing_plot(rr, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = rr.timing
    fig, ax = plt.subplots(1, 1, figsize=(7, 3.2))
    ax.set_title(f"loop timing: {t['cycles']} cycles, {t['missed_deadlines']} missed deadlines"
                 f" ({t['mode']})", fontsize=9)
    if t["p50_lateness_us"] is not None:
        ax.semilogy(rr.lateness_ns / 1e3 + 0.01, ".", ms=1, label="wake lateness (us)")
    ax.semilogy(rr.compute_ns / 1e3 + 0.01, ".", ms=1, label="compute (us)")
    ax.axhline(1000, color="r", lw=0.8, label="1 ms period")
    ax.set_xlabel("cycle")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _print_human(s: dict) -> None:
    t = s["timing"]
    lines = [f"{s['motion']} on {s['rig']} ({s['rig_description']}): {s['controller']} + "
             f"{s['estimator']}, {s['steps']} of {s['steps_planned']} steps"]
    if "rmse_displacement_mm" in s:
        lines.append(f"  RMSE displacement {s['rmse_displacement_mm']:.4g} mm, velocity "
                     f"{s['rmse_velocity_mm_s']:.4g} mm/s, acceleration "
                     f"{s['rmse_acceleration_m_s2']:.4g} m/s^2 ({s['tracking_source']})")
    if t["p50_lateness_us"] is not None:
        lines.append(f"  timing: lateness p50 {t['p50_lateness_us']:.1f} us, p99 "
                     f"{t['p99_lateness_us']:.1f} us, max {t['max_lateness_us']:.1f} us; "
                     f"{t['missed_deadlines']} missed deadlines in {t['cycles']} cycles")
    else:
        lines.append(f"  timing: {t['mode']}; compute p99 {t['p99_compute_us']:.1f} us")
    lk = s["link"]
    lines.append(f"  link: {lk['samples_received']} samples, {lk['samples_missing']} missing, "
                 f"{lk['commands_not_applied']} commands not applied by the rig")
    if s["safety_stop"]:
        lines.append(f"  safety stop: {s['safety_stop']}")
    lines.append(f"  results: {s['out_dir']}/{'  [PARTIAL]' if s['partial'] else ''}")
    sys.stdout.write("\n".join(lines) + "\n")
