"""``shaketable identify``: random excitation under the table's controller, H1 and coherence.

On the twin, or with ``--rig URL`` on a rig (one armed run as ``rig run`` plays it).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

from shaketable import choices


def identify(
    controller: str = typer.Option("pid", "--controller",
                                   help=choices.described(choices.CONTROLLERS)),
    estimator: str = typer.Option("none", "--estimator",
                                  help=choices.described(choices.ESTIMATORS)),
    structure: bool = typer.Option(False, "--structure", help="Mount the 11.9 kg structure."),
    seed: int = typer.Option(0, "--seed", help="Seed of the excitation and the sensor noise."),
    signal: str = typer.Option("white", "--signal", help="white, pink or chirp."),
    band: str = typer.Option("0.5,100", "--band", help="Excitation band LOW,HIGH in Hz."),
    rms: float = typer.Option(1.0, "--rms", help="Acceleration RMS of the excitation, m/s^2."),
    duration: float = typer.Option(60.0, "--duration", help="Seconds of excitation."),
    coherence: float = typer.Option(0.8, "--coherence",
                                    help="Coherence threshold of the usable band."),
    config: Path | None = typer.Option(None, "--config", help="TOML overriding the defaults."),
    twin: str | None = typer.Option(None, "--twin",
                                    help="The twin the table's closed loop runs on (default "
                                         "realistic; a rig run has none): "
                                         + choices.described(choices.TWINS)),
    plant_seed: int | None = typer.Option(None, "--plant-seed",
                                          help="Draw the realistic plant's uncertain parameters."),
    rig: str | None = typer.Option(None, "--rig",
                                   help="udp://HOST:PORT: identify this rig instead of the twin "
                                        "(one armed run, as `rig run` plays it)."),
    camera: str = typer.Option("model", "--camera",
                               help=choices.described(choices.CAMERAS)),
    realtime: bool = typer.Option(True, "--realtime/--no-realtime",
                                  help="With --rig: ask for SCHED_FIFO, mlockall, a pinned CPU."),
    desktop: bool = typer.Option(False, "--desktop",
                                 help="With --rig: the desktop profile of `rig run --desktop` "
                                      "(docs/real-time.md); each relaxed setting is printed."),
    out: Path | None = typer.Option(None, "--out", help="Results folder (default runs/identify-"
                                                        "CONTROLLER...)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="Write frf.png."),
) -> None:
    """Identify the table's drive-to-achieved response (H1, Hann, 50 % overlap) with coherence.

    With --rig a run that does not reach its end (failed pretest, safety stop, silent rig)
    writes identify.json marked partial and exits 3."""
    from shaketable.cli._lab_common import load_lab_config, make_player, parse_floats
    from shaketable.errors import ConfigError
    from shaketable.lab.identify import identify as run_identify
    from shaketable.lab.identify import save_identification
    from shaketable.lab.player import PlaybackStoppedError
    from shaketable.output.files import json_safe

    choices.require("--controller", controller, choices.CONTROLLERS)
    choices.require("--estimator", estimator, choices.ESTIMATORS)
    if twin is not None:
        choices.require("--twin", twin, choices.TWINS)
    choices.require("--camera", camera, choices.CAMERAS)
    lo, hi = parse_floats("--band", band, 2)
    if not 0 < coherence < 1:
        raise ConfigError(f"--coherence {coherence:g}: expected a value in (0, 1); give 0.9")
    cfg, profile = load_lab_config(config, rig=rig, desktop=desktop)
    player, options = make_player(cfg, rig=rig, twin=twin, plant_seed=plant_seed,
                                  controller=controller, estimator=estimator,
                                  structure=structure, seed=seed, camera=camera,
                                  realtime=realtime)
    folder = _results_folder(out or Path("runs") / (
        f"identify-{controller}-{estimator}{'-structure' if structure else ''}-s{seed}"))
    out_dir = folder.path
    with folder:
        try:
            ident = run_identify(cfg, controller=controller, estimator=estimator,
                                 structure=structure, seed=seed, signal=signal,
                                 band_hz=(lo, hi), rms_m_s2=rms, duration_s=duration,
                                 coherence_threshold=coherence, options=options, player=player)
        except PlaybackStoppedError as exc:
            report = {"partial": True, "stopped": str(exc), **player.where,
                      "rig_runs": getattr(player, "runs", None), "stop_report": exc.report}
            text = json.dumps(json_safe(report), indent=2) + "\n"
            folder.write(lambda d: (d / "identify.json").write_text(text))
            if as_json:
                sys.stdout.write(json.dumps(json_safe(report)) + "\n")
            sys.stderr.write(f"identification stopped: {exc}; report in "
                             f"{out_dir / 'identify.json'}\n")
            raise typer.Exit(exc.exit_code) from None
        if rig is not None:
            ident.run.update(rig_runs=player.runs, profile=profile)
        folder.write(lambda d: save_identification(ident, d, plot=plot, named_as=out_dir))
    summary = {**ident.summary(), "out_dir": str(out_dir)}
    if as_json:
        sys.stdout.write(json.dumps(json_safe(summary)) + "\n")
        return
    band_txt = ("none" if ident.usable_band_hz is None else
                f"{ident.usable_band_hz[0]:.2f}-{ident.usable_band_hz[1]:.2f} Hz")
    res = ", ".join(f"{f:.2f}" for f in ident.resonances_hz) or "none in the band"
    anti = ", ".join(f"{f:.2f}" for f in ident.antiresonances_hz) or "none"
    sys.stdout.write(
        f"{ident.excitation.name}, {controller} + {estimator}"
        f"{', structure' if structure else ''}: {ident.frf_a.n_averages} averages, "
        f"{ident.frf_a.f_hz[1]:.3f} Hz resolution\n"
        f"usable band (coherence >= {coherence:g}): {band_txt}\n"
        f"resonances (Hz): {res}; antiresonances (Hz): {anti}\n"
        + (f"fitted inertia {ident.inertia_fit_kg_m2:.4g} kg m^2 (tvc.toml)\n"
           if ident.inertia_fit_kg_m2 else "")
        + f"results: {out_dir}/ ({', '.join(_written(out_dir))})\n")


def _written(out_dir: Path) -> list[str]:
    return sorted(p.name for p in out_dir.iterdir() if not p.name.startswith("."))


def _results_folder(out: Path):
    """The results folder, checked before the work (output/folders.py)."""
    from shaketable.cli._lab_common import IDENTIFY_FILES
    from shaketable.output.folders import ResultFolder

    return ResultFolder(out, "--out", known=IDENTIFY_FILES)
