"""Accuracy and speed of the camera-by-image-processing code (docs/vision.md quotes this).

    PYTHONPATH=src python benchmarks/bench_vision.py            # table on stdout
    PYTHONPATH=src python benchmarks/bench_vision.py --json     # one JSON object

Accuracy: rendered frames with known motion (random positions in +-60 mm along x, +-5 mm along
y, so that every sub-pixel phase occurs); error of each method against the exposure-mean
position, RMS in px and mm.
Speed: single thread (OpenCV limited to one thread), 640 x 480 frames, best of a few repeats.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from dataclasses import replace

import cv2
import numpy as np

from shaketable.vision.calibrate import calibrate
from shaketable.vision.channel import RenderedCamera
from shaketable.vision.render import (
    CameraParams,
    SceneParams,
    mark_centre_px,
    mark_size_px,
    render_frame,
)
from shaketable.vision.track import measure_paper, measure_subpixel

SCENE = SceneParams(mark_offset_y_mm=0.77)
SCENARIOS: dict[str, tuple[CameraParams, float]] = {
    "still, moderate noise": (CameraParams(exposure_s=0.0), 0.0),
    "8 ms exposure at 0.1 m/s (table max)": (CameraParams(), 0.1),
    "8 ms exposure at 0.4 m/s": (CameraParams(), 0.4),
    "heavy noise (6 DN read)": (CameraParams(read_noise_dn=6.0, shot_noise_dn=0.1), 0.05),
    "dim + offset + gradient": (CameraParams(gain=0.6, offset_dn=30.0, gradient_x=-0.5), 0.05),
}


def accuracy(n: int, seed: int) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for name, (cam, speed) in SCENARIOS.items():
        rng = np.random.default_rng(seed)
        exp = mark_size_px(cam, SCENE)
        errs: dict[str, list[tuple[float, float]]] = {"paper": [], "subpixel": []}
        for _ in range(n):
            x0 = rng.uniform(-0.06, 0.06)
            n_pos = 9 if cam.exposure_s > 0 else 1
            pos = x0 + speed * np.linspace(0.0, cam.exposure_s, n_pos)
            scene = replace(SCENE, mark_offset_y_mm=rng.uniform(-5.0, 5.0))
            frame = render_frame(cam, scene, pos, rng)
            tx, ty = mark_centre_px(cam, scene, float(pos.mean()))
            for key, fn in (("paper", measure_paper), ("subpixel", measure_subpixel)):
                m = fn(frame, expected_px=exp)
                errs[key].append((m.x_px - tx, m.y_px - ty))
        row: dict[str, float] = {}
        for key, e in errs.items():
            a = np.array(e)
            row[f"{key}_valid"] = float(np.isfinite(a[:, 0]).mean())
            rms = np.sqrt(np.nanmean(a**2, axis=0))
            row[f"{key}_x_rms_px"] = float(rms[0])
            row[f"{key}_y_rms_px"] = float(rms[1])
            row[f"{key}_x_rms_mm"] = float(rms[0] * cam.mm_per_px)
        out[name] = row
    return out


def calibration_error(seed: int) -> dict[str, float]:
    out = {}
    rng = np.random.default_rng(seed)
    for mm_per_px in (0.25, 0.2731, 0.3125, 0.41):
        cam = CameraParams(mm_per_px=mm_per_px)
        frames = [render_frame(cam, SCENE, rng.uniform(-0.03, 0.03), rng) for _ in range(10)]
        cal = calibrate(frames, SCENE.mark_width_mm, SCENE.mark_height_mm)
        out[f"{mm_per_px}"] = float(cal.mm_per_px / mm_per_px - 1.0)
    return out


def per_call_s(fn: Callable[[], object], n: int, repeats: int = 3) -> float:
    fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def speed(n: int) -> dict[str, float]:
    cv2.setNumThreads(1)
    cam = CameraParams()
    rng = np.random.default_rng(0)
    exp = mark_size_px(cam, SCENE)
    frames = [render_frame(cam, SCENE, x + np.linspace(0, 8e-4, 9), rng)
              for x in np.linspace(-0.05, 0.05, 16)]  # fmt: skip
    it = iter(range(10**9))

    def nxt() -> np.ndarray:
        return frames[next(it) % len(frames)]

    pos = np.linspace(0.01, 0.0108, 9)
    channel = RenderedCamera(cam, SCENE)
    out = {
        "render_ms": 1e3 * per_call_s(lambda: render_frame(cam, SCENE, pos, rng), n),
        "render_noise_free_ms": 1e3 * per_call_s(lambda: render_frame(cam, SCENE, pos, None), n),
        "paper_ms": 1e3 * per_call_s(lambda: measure_paper(nxt(), expected_px=exp), n),
        "subpixel_ms": 1e3 * per_call_s(lambda: measure_subpixel(nxt(), expected_px=exp), n),
        "channel_render_plus_measure_ms": 1e3 * per_call_s(lambda: channel.measure(pos, rng), n),
    }
    out["paper_fps"] = 1e3 / out["paper_ms"]
    out["subpixel_fps"] = 1e3 / out["subpixel_ms"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200, help="frames per accuracy scenario")
    ap.add_argument("--calls", type=int, default=300, help="calls per speed measurement")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    result = {
        "accuracy": accuracy(args.frames, args.seed),
        "calibration_rel_error": calibration_error(args.seed),
        "speed": speed(args.calls),
    }
    if args.json:
        print(json.dumps(result))
        return
    print(f"accuracy, {args.frames} frames per scenario (RMS error vs truth)")
    print(f"{'scenario':40s} {'paper x px':>10s} {'y px':>6s} {'x mm':>7s}"
          f" {'subpix x px':>11s} {'y px':>7s} {'x mm':>8s}")  # fmt: skip
    for name, r in result["accuracy"].items():
        print(
            f"{name:40s} {r['paper_x_rms_px']:10.3f} {r['paper_y_rms_px']:6.3f} "
            f"{r['paper_x_rms_mm']:7.3f} {r['subpixel_x_rms_px']:11.4f} "
            f"{r['subpixel_y_rms_px']:7.4f} {r['subpixel_x_rms_mm']:8.5f}"
            + ("" if r["paper_valid"] == r["subpixel_valid"] == 1.0 else "  (some invalid)")
        )
    print("calibration relative error of mm/px:")
    for k, v in result["calibration_rel_error"].items():
        print(f"  {k} mm/px: {100 * v:+.4f} %")
    print("speed (one thread, 640x480):")
    for k, v in result["speed"].items():
        print(f"  {k:34s} {v:9.3f}")


if __name__ == "__main__":
    main()
