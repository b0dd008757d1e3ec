"""Video files: read any video OpenCV reads, write rendered videos, measure a whole video.

Codec: ``.avi`` and ``.mkv`` are written with FFV1 (lossless, in the OpenCV wheels' FFmpeg, no
network needed); ``.mp4`` with 'mp4v' (MPEG-4 part 2, lossy: compression artefacts at the mark's
edges cost accuracy, fine for viewing). Frames are written as 8-bit grayscale; FFV1 returns them
bit-exact.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from shaketable.errors import VisionError
from shaketable.vision.calibrate import Calibration, calibrate
from shaketable.vision.render import (
    MM,
    ImagerParams,
    Occluder,
    SceneParams,
    exposure_positions,
    frame_times,
    render_frame,
)
from shaketable.vision.track import METHODS, Measurement

CODECS = {".avi": "FFV1", ".mkv": "FFV1", ".mp4": "mp4v"}


class VideoReader:
    """Iterate a video's frames as uint8 grayscale arrays; ``fps`` and ``frame_count``."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise VisionError(f"video {str(self.path)!r} not found; check the path")
        self._cap = cv2.VideoCapture(str(self.path))
        if not self._cap.isOpened():
            raise VisionError(
                f"video {str(self.path)!r} cannot be opened by OpenCV; convert it to a common "
                "format (e.g. ffmpeg -i IN -c:v ffv1 OUT.avi)"
            )
        fps = float(self._cap.get(cv2.CAP_PROP_FPS))
        self.fps = fps if math.isfinite(fps) and fps > 0 else math.nan
        self.frame_count = int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT))

    def __iter__(self) -> Iterator[np.ndarray]:
        while True:
            ok, frame = self._cap.read()
            if not ok:
                break
            if frame.ndim == 3:
                frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
            yield frame
        self._cap.release()

    def close(self) -> None:
        self._cap.release()


def open_writer(path: str | Path, fps: float, size: tuple[int, int],
                shown_as: str | Path | None = None) -> cv2.VideoWriter:
    """A grayscale VideoWriter for ``path`` (codec by extension, see :data:`CODECS`);
    ``shown_as``: the name the messages give (the final name of a temporary file)."""
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in CODECS:
        raise VisionError(
            f"video {str(p)!r}: unsupported extension {ext!r}; use .avi (lossless FFV1), "
            ".mkv (FFV1) or .mp4 (lossy mp4v)"
        )
    if not p.parent.is_dir():
        raise VisionError(f"directory {str(p.parent)!r} does not exist; create it first")
    writer = cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*CODECS[ext]), fps, size, False)
    if not writer.isOpened():
        raise VisionError(
            f"OpenCV cannot write {str(shown_as or p)!r} with codec {CODECS[ext]} at {fps:g} "
            "fps: expected a codec and frame rate FFmpeg takes; try another extension or --fps"
        )
    return writer


@dataclass(frozen=True)
class RenderedVideo:
    """What :func:`render_video` wrote: frame times (exposure centres) and the true positions
    (the table's mean position over each exposure), both SI."""

    path: Path
    t_s: np.ndarray
    x_true_m: np.ndarray
    codec: str


def render_video(
    path: str | Path,
    t_s: np.ndarray,
    x_m: np.ndarray,
    camera: ImagerParams,
    rng: np.random.Generator,
    scene: SceneParams | None = None,
    occluder_at: Callable[[float], Occluder | None] | None = None,
    progress: Callable[[int, int], None] | None = None,
    shown_as: str | Path | None = None,
) -> RenderedVideo:
    """Render the displacement history (t_s, x_m) — e.g. a closed-loop run's recorded table
    position at 1 kHz — as the camera would film it, and write it to ``path``.

    Frame k's exposure is centred at t_s[0] + exposure/2 + k/fps; the table's position over
    the exposure is interpolated from the history at 1 kHz (piecewise linear), which sets the
    motion blur. ``occluder_at(t)`` may return an occluder for a frame (a hand, a cable).
    ``shown_as``: the name the messages give ``path`` (a temporary file's final name).
    """
    t = np.asarray(t_s, dtype=np.float64).ravel()
    x = np.asarray(x_m, dtype=np.float64).ravel()
    if t.size < 2 or t.size != x.size or not np.all(np.diff(t) > 0):
        raise VisionError(
            "displacement history: expected matching time and position arrays, at least two "
            "samples, with strictly increasing time; fix the input"
        )
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(t))):
        raise VisionError("displacement history holds NaN or inf; fix the input")
    scene = scene if scene is not None else SceneParams()
    times = frame_times(t, camera)
    if times.size == 0:
        raise VisionError(
            f"displacement history of {t[-1] - t[0]:.3g} s is shorter than one exposure; "
            "give a longer history"
        )
    writer = open_writer(path, camera.fps, (camera.width_px, camera.height_px), shown_as)
    truth = np.empty(times.size)
    try:
        for k, tc in enumerate(times):
            pos = exposure_positions(t, x, tc, camera.exposure_s)
            # the mean of the piecewise-linear motion over the exposure: what the mark shows
            truth[k] = pos[0] if pos.size == 1 else 0.5 * float((pos[:-1] + pos[1:]).mean())
            occ = occluder_at(tc) if occluder_at is not None else None
            writer.write(render_frame(camera, scene, pos, rng, t_s=tc - t[0], occluder=occ))
            if progress is not None:
                progress(k + 1, times.size)
    finally:
        writer.release()
    return RenderedVideo(Path(path), times, truth, CODECS[Path(path).suffix.lower()])


@dataclass
class VideoMeasurement:
    """A measured video: per frame time, displacement (mm, see ``origin``), validity, reason."""

    t_s: np.ndarray
    x_mm: np.ndarray
    y_mm: np.ndarray
    valid: np.ndarray
    reasons: list[str]
    fps: float
    calibration: Calibration
    method: str
    origin: str  # "first": relative to the first valid frame; "image": to the image centre
    origin_px: tuple[float, float]
    centres_px: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 2)))

    @property
    def frames(self) -> int:
        return int(self.t_s.size)

    @property
    def valid_frames(self) -> int:
        return int(self.valid.sum())

    def reason_counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for r in self.reasons:
            if r:
                out[r] = out.get(r, 0) + 1
        return out


def measure_video(
    path: str | Path,
    mark_width_mm: float,
    mark_height_mm: float,
    method: str = "subpixel",
    calibration_frames: int = 30,
    mm_per_px: float | None = None,
    origin: str = "first",
    fps: float | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> VideoMeasurement:
    """Measure the mark's displacement in every frame of a video.

    Calibration: the median mark size (sub-pixel) over the first ``calibration_frames``
    frames that show a complete mark gives mm/px from the mark's known size; ``mm_per_px``
    overrides it (then the mark's expected size in px follows from it).
    Displacements: ``origin="first"`` relative to the first valid frame's centre (the table's
    zero is where it started), ``"image"`` relative to the image centre. Frame times are
    k / fps, fps from the file unless given.
    """
    if method not in METHODS:
        raise VisionError(f"method {method!r}: expected one of {', '.join(sorted(METHODS))}")
    if origin not in ("first", "image"):
        raise VisionError(f"origin {origin!r}: expected 'first' or 'image'")
    if mm_per_px is not None and not (math.isfinite(mm_per_px) and mm_per_px > 0):
        raise VisionError(f"mm/px {mm_per_px!r}: expected a positive number; fix --mm-per-px")
    if fps is not None and not (math.isfinite(fps) and fps > 0):
        raise VisionError(f"--fps {fps!r}: expected a frame rate > 0 (frames per second); give "
                          "the camera's, e.g. --fps 30, or omit --fps to use the file's")
    reader = VideoReader(path)
    rate = float(fps) if fps is not None else reader.fps
    if not (math.isfinite(rate) and rate > 0):
        raise VisionError(f"video {str(path)!r} has no frame rate: expected one in the file; "
                          "give the camera's with --fps, e.g. --fps 30")
    it = iter(reader)
    head: list[np.ndarray] = []
    for frame in it:
        head.append(frame)
        if len(head) >= max(1, calibration_frames):
            break
    if not head:
        raise VisionError(f"video {str(path)!r} holds no frames; check the file")
    shape = head[0].shape
    if mm_per_px is None:
        cal = calibrate(head, mark_width_mm, mark_height_mm)
    else:
        if not (mark_width_mm > 0 and mark_height_mm > 0):
            raise VisionError("mark size must be positive; give --mark-size-mm W H")
        cal = Calibration(
            mm_per_px, mm_per_px, mark_width_mm / mm_per_px, mark_height_mm / mm_per_px, 0
        )
    fn = METHODS[method]
    total = reader.frame_count if reader.frame_count > 0 else 0
    centres: list[tuple[float, float]] = []
    reasons: list[str] = []

    def frames() -> Iterator[np.ndarray]:
        yield from head
        yield from it

    for k, frame in enumerate(frames()):
        if frame.shape != shape:
            raise VisionError(f"video {str(path)!r}: frame {k} changes size; check the file")
        m: Measurement = fn(frame, expected_px=cal.expected_px)
        centres.append((m.x_px, m.y_px))
        reasons.append(m.reason)
        if progress is not None:
            progress(k + 1, max(total, k + 1))
    c = np.array(centres, dtype=np.float64).reshape(-1, 2)
    valid = np.isfinite(c[:, 0]) & np.isfinite(c[:, 1])
    if not valid.any():
        counts: dict[str, int] = {}
        for r in reasons:
            counts[r] = counts.get(r, 0) + 1
        why = max(counts, key=counts.get)
        raise VisionError(
            f"no frame of {str(path)!r} gives a valid mark position ({why}); check the mark "
            "size and that the mark is fully in view"
        )
    if origin == "first":
        i0 = int(np.argmax(valid))
        o = (float(c[i0, 0]), float(c[i0, 1]))
    else:
        o = ((shape[1] - 1) / 2.0, (shape[0] - 1) / 2.0)
    x_mm = (c[:, 0] - o[0]) * cal.mm_per_px_x
    y_mm = (c[:, 1] - o[1]) * cal.mm_per_px_y
    t = np.arange(c.shape[0]) / rate
    return VideoMeasurement(t, x_mm, y_mm, valid, reasons, rate, cal, method, origin, o, c)


MEASURED_HEADER = "time_s,x_mm,y_mm,valid"  # the first line of every measured CSV
TRUTH_HEADER = "time_s,x_mm"  # the first line of a rendered video's true positions


def write_csv(path: str | Path | None, vm: VideoMeasurement, stream=None) -> None:
    """CSV ``time_s,x_mm,y_mm,valid`` (x, y = nan when invalid) to ``path`` or ``stream``."""
    lines = [MEASURED_HEADER]
    for t, x, y, v in zip(vm.t_s, vm.x_mm, vm.y_mm, vm.valid, strict=True):
        if v:
            lines.append(f"{t:.6f},{x:.6f},{y:.6f},1")
        else:
            lines.append(f"{t:.6f},nan,nan,0")
    text = "\n".join(lines) + "\n"
    if path is None:
        stream.write(text)
        return
    p = Path(path)
    if not p.parent.is_dir():
        raise VisionError(f"directory {str(p.parent)!r} does not exist; create it first")
    p.write_text(text)


def read_displacement_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """A displacement history from a CSV with a header naming ``time_s`` and ``x_mm`` (or
    ``x_m``); returns (t_s, x_m)."""
    p = Path(path)
    if not p.is_file():
        raise VisionError(f"displacement file {str(p)!r} not found; check the path")
    try:
        with p.open() as fh:
            header = [h.strip() for h in fh.readline().strip().split(",")]
        data = np.loadtxt(p, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise VisionError(
            f"displacement file {str(p)!r} is not a numeric CSV ({exc}); expected a header "
            "time_s,x_mm and rows of numbers"
        ) from None
    if "time_s" not in header or not ({"x_mm", "x_m"} & set(header)):
        raise VisionError(
            f"displacement file {str(p)!r} header {','.join(header)!r}: expected columns "
            "time_s and x_mm (or x_m); fix the header"
        )
    t = data[:, header.index("time_s")]
    x = data[:, header.index("x_mm")] * MM if "x_mm" in header else data[:, header.index("x_m")]
    return t, x
