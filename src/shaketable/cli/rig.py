"""``shaketable rig``: a virtual rig serving the twin over UDP, and the real-time controller.

    shaketable rig virtual --port 5005             # the twin behind the protocol, 1 kHz
    shaketable rig run --rig udp://127.0.0.1:5005  # the controller in real time against it

The protocol is docs/rig-protocol.md; a real table's front end that speaks it takes the place
of the virtual rig.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

import typer

from shaketable import choices
from shaketable.errors import ConfigError
from shaketable.observers.load_feedback import DEFAULT_LOAD_FEEDBACK

if TYPE_CHECKING:
    from shaketable.rig.virtual import VirtualRig

app = typer.Typer(help="Run the controller in real time against a rig (virtual or real).",
                  no_args_is_help=True, add_completion=False, rich_markup_mode=None)


@app.command("virtual")
def virtual(
    ctx: typer.Context,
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
    rig = build_virtual_rig(**ctx.params)
    sys.stdout.write(f"listening on udp://{rig.address[0]}:{rig.address[1]} "
                     f"({'lockstep' if lockstep else '1 kHz wall clock'}, twin {twin}, "
                     f"seed {seed})\n")
    sys.stdout.flush()
    rig.serve()


def build_virtual_rig(*, port: int, host: str, lockstep: bool, no_voltages: bool, twin: str,
                      structure: bool, seed: int, plant_seed: int | None,
                      config: Path | None, camera: str, watchdog_ms: float | None,
                      desktop: bool, drop_pct: float, delay_ms: float, jitter_ms: float,
                      freeze_sensor: Sequence[str], stop_answering_after: float | None,
                      stop_answering_session: int | None, trip_watchdog_at: float | None,
                      fault: Sequence[str], realtime: bool, max_steps: int | None,
                      session_timeout_s: float | None, log: TextIO | None = None
                      ) -> VirtualRig:
    """The rig ``shaketable rig virtual`` serves: its options checked, the rig bound to its
    port, the twin's kernels warmed; not yet serving (``VirtualRig.serve``).

    Parameters
    ----------
    port, host, lockstep, twin, seed, ..., max_steps, session_timeout_s
        Every option of the command under its parameter name, each as ``shaketable rig
        virtual --help`` describes it: the command passes its click context's parsed
        options (``ctx.params``), and a caller building the rig from the command's words
        parses them with the command's own parser, so the options and their defaults have
        one source.
    log
        Where the rig's notes and log lines go; default the process's stderr. A rig served
        in a thread of another program's process needs a file of its own.

    Returns
    -------
    VirtualRig
        Bound to its address (``rig.address``), its real-time scheduling asked for when it
        runs on the wall clock with ``realtime``.

    Raises
    ------
    ConfigError
        An option out of its range, naming the option and the fix.
    """
    from shaketable.rig.virtual import (
        MAX_STEPS,
        SESSION_TIMEOUT_S,
        Faults,
        VirtualRig,
        parse_freeze,
    )
    from shaketable.sim.config import load_config
    from shaketable.sim.faults import parse_fault
    from shaketable.sim.twin_session import TwinOptions, TwinSession

    log = sys.stderr if log is None else log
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
            log.write(f"virtual rig: desktop profile (not a real table's watchdog): "
                      f"drive watchdog {SHIPPED_WATCHDOG_MS:g} ms -> {watchdog_ms:g} ms\n")
    faults = Faults(drop_pct, delay_ms, jitter_ms,
                    tuple(parse_freeze(f) for f in freeze_sensor), stop_answering_after,
                    stop_answering_session, trip_watchdog_at)
    cfg = load_config(config)
    if camera == "rendered" and not lockstep:
        log.write("virtual rig: note: --camera rendered renders and tracks each frame "
                  "inside the 1 kHz loop (milliseconds per frame); expect late ticks "
                  "without --lockstep\n")
    opts = TwinOptions(twin, structure, seed, plant_seed, camera,
                       tuple(parse_fault(f) for f in fault))
    rig = VirtualRig(cfg, opts, host=host, port=port, lockstep=lockstep,
                     no_voltages=no_voltages, watchdog_s=watchdog_ms * 1e-3, faults=faults,
                     log=log, max_steps=MAX_STEPS if max_steps is None else max_steps,
                     session_timeout_s=(SESSION_TIMEOUT_S if session_timeout_s is None
                                        else session_timeout_s))
    if realtime and not lockstep:
        from shaketable.rig.realtime import setup_realtime

        info = setup_realtime(40, 0)
        for k, v in info.items():
            log.write(f"virtual rig: real time: {k}: {v}\n")
    # Warm the twin's kernels before the first session (a first session would wait for them).
    try:
        warm = TwinSession(cfg, opts, 10)
        warm.idle_sample()
        warm.start_run()
        warm.step(warm.off)
    except BaseException:
        rig.sock.close()  # a caller that lives on (a thread's) keeps no bound port
        raise
    return rig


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
    from shaketable.output.files import json_safe
    from shaketable.rig.address import resolve_rig_url
    from shaketable.service.folder import open_folder
    from shaketable.service.on_rig import RIG_FILES, NotArmedError, RigRunSpec, run_on_rig
    from shaketable.sim.config import load_config
    from shaketable.sim.reference import prepare_reference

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
    folder = open_folder(out_dir, RIG_FILES)
    spec = RigRunSpec(rig=rig, host=host, port=port, motion=motion, controller=controller,
                      estimator=estimator, camera=camera, load_feedback=load_feedback,
                      structure=structure, seed=seed, duration=duration,
                      time_scale=time_scale, plot=plot, realtime=realtime,
                      live_camera=live_camera, mark_size_mm=mark_size_mm, tap=tap,
                      played=played, on_welcome=on_welcome, profile=profile)
    try:
        outcome = run_on_rig(folder, prepared, cfg, spec)
    except NotArmedError as exc:
        if exc.interrupted:
            sys.stderr.write(f"interrupted in the pretest: not armed; {exc.where}\n")
            raise typer.Exit(130) from None
        sys.stderr.write(f"error: pretest failed, not armed: {exc}; {exc.where}\n")
        raise typer.Exit(3) from None
    summary = outcome.summary
    if as_json:
        sys.stdout.write(json.dumps(json_safe(summary)) + "\n")
    else:
        _print_human(summary)
    if outcome.exit_code:
        if outcome.safety_stop:
            sys.stderr.write(f"safety stop: {outcome.safety_stop}; partial results in "
                             f"{summary['out_dir']}\n")
        raise typer.Exit(outcome.exit_code)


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
