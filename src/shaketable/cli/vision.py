"""``shaketable vision``: measure a video of the table's mark; render a video to try it on."""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from shaketable.errors import ConfigError, MotionError, VisionError

if TYPE_CHECKING:  # NumPy is imported by the commands that use it, not by `--help`
    import numpy as np

app = typer.Typer(help="Camera displacement by image processing.", no_args_is_help=True)

SYNTHETIC = ("sine", "chirp", "still")


class Method(StrEnum):
    paper = "paper"
    subpixel = "subpixel"


class Origin(StrEnum):
    first = "first"
    image = "image"


@contextmanager
def _progress(label: str) -> Iterator[Callable[[int, int], None]]:
    """The frames done, on stderr (cli/_progress.py): a bar on a terminal, else a line every
    few seconds."""
    from shaketable.cli._progress import Progress

    with Progress(f"vision {label}", unit="frames") as bar:
        yield lambda done, total: bar.update(done=done, total=total)


@app.command("measure")
def measure(
    video: Path = typer.Argument(..., help="Video file (anything OpenCV reads)."),
    mark_size_mm: tuple[float, float] = typer.Option(
        ..., "--mark-size-mm", help="The mark's known size W H in mm (W along the motion)."
    ),
    method: Method = typer.Option(Method.subpixel, "--method", help="Centre-finding method."),
    out: Path | None = typer.Option(
        None, "--out", help="CSV time_s,x_mm,y_mm,valid (stdout when omitted and no --json)."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
    mm_per_px: float | None = typer.Option(
        None, "--mm-per-px", help="Pixel size on the screen; default: calibrate from the mark."
    ),
    origin: Origin = typer.Option(
        Origin.first,
        "--origin",
        help="x/y relative to the first valid frame's centre, or to the image centre.",
    ),
    fps: float | None = typer.Option(None, "--fps", help="Frame rate (default: the file's)."),
    calibration_frames: int = typer.Option(
        30, "--calibration-frames", help="Frames at the start used for the mm/px calibration."
    ),
) -> None:
    """Measure the mark's displacement in every frame of VIDEO (invalid frames: nan, valid=0)."""
    from shaketable.output.folders import atomic_file
    from shaketable.service.folder import check_file
    from shaketable.vision.video import MEASURED_HEADER, measure_video, write_csv

    if calibration_frames < 1:
        raise VisionError(f"--calibration-frames {calibration_frames}: expected >= 1")
    if out is not None:  # before measuring every frame
        out = check_file(out, "--out", "measured.csv", header=MEASURED_HEADER)
    with _progress("measuring") as update:
        vm = measure_video(
            video,
            mark_size_mm[0],
            mark_size_mm[1],
            method=method.value,
            calibration_frames=calibration_frames,
            mm_per_px=mm_per_px,
            origin=origin.value,
            fps=fps,
            progress=update,
        )
    if out is not None:
        with atomic_file(out) as tmp:  # a complete table or none, never half of one
            write_csv(tmp, vm)
    elif not json_out:
        write_csv(None, vm, sys.stdout)
    if json_out:
        xs = vm.x_mm[vm.valid]
        summary = {
            "video": str(video),
            "frames": vm.frames,
            "valid_frames": vm.valid_frames,
            "fps": vm.fps,
            "mm_per_px": vm.calibration.mm_per_px,
            "mm_per_px_x": vm.calibration.mm_per_px_x,
            "mm_per_px_y": vm.calibration.mm_per_px_y,
            "mark_size_px": [vm.calibration.width_px, vm.calibration.height_px],
            "calibration_frames": vm.calibration.frames_used,
            "method": vm.method,
            "origin": vm.origin,
            "origin_px": list(vm.origin_px),
            "x_mm_min": float(xs.min()),
            "x_mm_max": float(xs.max()),
            "invalid_reasons": vm.reason_counts(),
            "out": str(out) if out is not None else None,
        }
        sys.stdout.write(json.dumps(summary) + "\n")
    elif out is not None:
        sys.stdout.write(
            f"{vm.valid_frames}/{vm.frames} frames valid at {vm.fps:g} fps, "
            f"{vm.calibration.mm_per_px:.5f} mm/px ({vm.method}) -> {out}\n"
        )


def _motion_history(
    motion: str, duration: float | None, amplitude_mm: float, frequency_hz: float
) -> tuple[np.ndarray, np.ndarray, str]:
    """(t_s, x_m, description) at 1 kHz for a synthetic motion name, a CSV, or a record."""
    import numpy as np

    from shaketable.memory import require_memory
    from shaketable.vision.video import read_displacement_csv

    if motion in SYNTHETIC:
        d = 5.0 if duration is None else duration
        if not (math.isfinite(d) and d > 0):
            raise VisionError(f"--duration {d!r}: expected a positive number of seconds")
        if not (math.isfinite(frequency_hz) and frequency_hz > 0):
            raise VisionError(f"--frequency-hz {frequency_hz!r}: expected a positive frequency")
        # t, x and the sine's two temporaries at 1 kHz: 1e7 s would be 75 GiB each
        require_memory(4 * 8 * (d * 1e3 + 1), f"--duration {d:g} of {motion} at 1 kHz",
                       "expected a duration a video can film (e.g. --duration 60)", VisionError)
        t = np.arange(0.0, d + 1e-9, 1e-3)
        a = amplitude_mm * 1e-3
        if motion == "sine":
            x = a * np.sin(2 * np.pi * frequency_hz * t)
        elif motion == "chirp":
            # linear sweep from frequency/10 to frequency over the duration
            f0, f1 = 0.1 * frequency_hz, frequency_hz
            x = a * np.sin(2 * np.pi * (f0 * t + 0.5 * (f1 - f0) / d * t**2))
        else:
            x = np.zeros_like(t)
        return t, x, motion
    if motion.lower().endswith(".csv") and Path(motion).is_file():
        t, x = read_displacement_csv(motion)
        return t, x, motion
    # a ground-motion record: the table's reference displacement, scaled to the envelope
    from shaketable.motions import library, processing, scaling

    try:
        gm = library.load(motion)
    except MotionError as exc:
        raise VisionError(f"--motion {motion!r}: {exc}; or use sine, chirp, still") from None
    if duration is not None and duration > gm.duration_s + gm.dt_s:
        raise VisionError(f"--duration {duration:g}: the record {gm.name!r} is "
                          f"{gm.duration_s:.3f} s long; give a --duration of at most "
                          f"{gm.duration_s:.3f} or omit it for the whole record")
    ref = processing.process(gm, 1000.0, duration_s=duration)
    fit = scaling.fit_scale(ref, scaling.default_envelope())
    ref = scaling.apply(ref, fit.factor)
    return np.asarray(ref.t_s), np.asarray(ref.x_m), f"{motion} x{fit.factor:.3g}"


def _run_displacement(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """The achieved table displacement (t_s, x_m) a run recorded in its signals.h5."""
    import h5py
    import numpy as np

    path = run_dir / "signals.h5"
    if not path.is_file():
        raise VisionError(f"--run {str(run_dir)!r} has no signals.h5: expected a results folder "
                          "of `shaketable run`; check the path")
    try:
        with h5py.File(path, "r") as h5:
            t, x = np.asarray(h5["t_s"]), np.asarray(h5["x_m"])
    except (OSError, KeyError) as exc:
        raise VisionError(f"{str(path)!r} cannot be read ({exc}); rerun the simulation") from None
    if t.size < 2:
        raise VisionError(f"{str(path)!r} holds {t.size} samples: expected a run of at least two")
    return t, x


@app.command("render")
def render(
    out: Path = typer.Option(..., "--out", help="Video to write: .avi/.mkv (FFV1), .mp4."),
    motion: str = typer.Option(
        "sine",
        "--motion",
        help="sine, chirp, still, a built-in record name or record file (reference "
        "displacement scaled to the table), or a CSV time_s,x_mm.",
    ),
    run_dir: Path | None = typer.Option(
        None, "--run", help="A `shaketable run` results folder: film its achieved displacement."),
    displacement: Path | None = typer.Option(
        None, "--displacement", help="CSV time_s,x_mm (or x_m) history; overrides --motion."
    ),
    duration: float | None = typer.Option(
        None, "--duration", help="Seconds (synthetic: default 5; records: crop)."
    ),
    amplitude_mm: float = typer.Option(20.0, "--amplitude-mm", help="Sine/chirp amplitude."),
    frequency_hz: float = typer.Option(1.0, "--frequency-hz", help="Sine (chirp: final) Hz."),
    seed: int = typer.Option(0, "--seed", help="Noise seed."),
    fps: float = typer.Option(30.0, "--fps"),
    exposure_s: float = typer.Option(0.008, "--exposure-s"),
    width: int = typer.Option(640, "--width"),
    height: int = typer.Option(480, "--height"),
    mm_per_px: float = typer.Option(0.3125, "--mm-per-px", help="Pixel size on the screen."),
    mark_size_mm: tuple[float, float] = typer.Option((40.0, 30.0), "--mark-size-mm"),
    read_noise_dn: float = typer.Option(1.0, "--read-noise-dn"),
    shot_noise_dn: float = typer.Option(0.02, "--shot-noise-dn", help="DN^2 per DN."),
    gain: float = typer.Option(1.0, "--gain", help="Illumination gain."),
    gradient_x: float = typer.Option(0.0, "--gradient-x", help="Relative light change in x."),
    lighting_drift_per_s: float = typer.Option(0.0, "--lighting-drift-per-s"),
    truth: Path | None = typer.Option(
        None, "--truth", help="Also write the true positions: CSV time_s,x_mm (exposure mean)."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Render a video of the mark riding on the table, for trying `vision measure` on."""
    import numpy as np

    from shaketable.output.folders import atomic_file
    from shaketable.params import require_seed
    from shaketable.service.folder import check_file
    from shaketable.vision.render import ImagerParams, SceneParams, mark_out_of_frame
    from shaketable.vision.video import CODECS, TRUTH_HEADER, read_displacement_csv, render_video

    require_seed("--seed", seed)
    if out.suffix.lower() not in CODECS:
        raise VisionError(f"--out {str(out)!r}: unsupported extension {out.suffix!r}: expected "
                          f"one of {', '.join(CODECS)}; give e.g. --out {out.with_suffix('.avi')}")
    # before rendering every frame; a video is never written over (it may be a recording)
    out = check_file(out, "--out", "table.avi")
    if truth is not None:
        truth = check_file(truth, "--truth", "truth.csv", header=TRUTH_HEADER)
        if truth == out:
            raise VisionError(f"--truth {str(truth)!r} is also --out: expected two files; give "
                              "another --truth, e.g. --truth truth.csv")
    try:
        camera = ImagerParams(
            width_px=width,
            height_px=height,
            mm_per_px=mm_per_px,
            fps=fps,
            exposure_s=exposure_s,
            read_noise_dn=read_noise_dn,
            shot_noise_dn=shot_noise_dn,
            gain=gain,
            gradient_x=gradient_x,
            lighting_drift_per_s=lighting_drift_per_s,
        )
        scene = SceneParams(mark_width_mm=mark_size_mm[0], mark_height_mm=mark_size_mm[1])
    except ConfigError as exc:
        raise VisionError(f"render parameters: {exc}") from None
    if run_dir is not None:
        t, x = _run_displacement(run_dir)
        what = f"run {run_dir}"
    elif displacement is not None:
        t, x = read_displacement_csv(displacement)
        what = str(displacement)
    else:
        t, x, what = _motion_history(motion, duration, amplitude_mm, frequency_hz)
    beyond = mark_out_of_frame(camera, scene, x)
    if beyond is not None:
        raise VisionError(f"{what}: {beyond}; expected the mark inside the frame throughout: "
                          "give a smaller --amplitude-mm or --mark-size-mm, a larger "
                          "--mm-per-px, or a wider --width")
    rng = np.random.default_rng(seed)
    # under a temporary name, moved into place whole; a signal stops the render at once
    with _progress("rendering") as update, atomic_file(out, defer=False) as tmp:
        rv = render_video(tmp, t, x, camera, rng, scene=scene, progress=update, shown_as=out)
    if truth is not None:
        lines = [TRUTH_HEADER] + [
            f"{tt:.6f},{xx * 1e3:.6f}" for tt, xx in zip(rv.t_s, rv.x_true_m, strict=True)
        ]
        with atomic_file(truth) as tmp:
            tmp.write_text("\n".join(lines) + "\n")
    if json_out:
        summary = {
            "out": str(out),
            "frames": int(rv.t_s.size),
            "fps": fps,
            "codec": rv.codec,
            "motion": what,
            "mm_per_px": mm_per_px,
            "mark_size_mm": list(mark_size_mm),
            "x_mm_min": float(rv.x_true_m.min() * 1e3),
            "x_mm_max": float(rv.x_true_m.max() * 1e3),
            "seed": seed,
            "truth": str(truth) if truth is not None else None,
        }
        sys.stdout.write(json.dumps(summary) + "\n")
    else:
        sys.stdout.write(f"{rv.t_s.size} frames ({what}, {rv.codec}) -> {out}\n")
