"""A live camera for the real-time loop: frames from OpenCV, tracked in their own thread.

The source is a device index (``0``), a video file (played at its own frame rate, as a camera
would deliver it) or a stream URL. A thread reads frames, stamps each one at capture
(CLOCK_MONOTONIC), measures the mark with the tracker of ``vision/`` (vision/track.py, the
pixel size from vision/calibrate.py), and publishes the newest measurement. The loop calls
:meth:`LiveCamera.latest` once per cycle: it never blocks, never waits for a frame, and gets
the newest position (m) with its age (s) at the call, or NaN when there is nothing new.

Only the newest frame matters: a frame that arrives while the tracker is busy replaces the one
waiting (OpenCV's own buffer is set to one frame where the backend allows).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import cv2

from shaketable.errors import VisionError
from shaketable.vision.calibrate import Calibration, calibrate
from shaketable.vision.track import measure


@dataclass
class CameraStats:
    frames: int = 0
    valid: int = 0
    invalid: int = 0
    delivered: int = 0  # measurements handed to the loop


class LiveCamera:
    """``source``: device index, file path or URL. ``mark_size_mm``: the mark's (width, height)
    for the calibration from the first ``calibration_frames`` frames, unless ``mm_per_px``
    is given. ``exposure_s``: the exposure, half of which is added to the age (the
    measurement describes the exposure's middle)."""

    def __init__(self, source: int | str, mark_size_mm: tuple[float, float] = (40.0, 30.0), *,
                 mm_per_px: float | None = None, method: str = "subpixel",
                 calibration_frames: int = 5, exposure_s: float = 0.008,
                 fps: float | None = None, loop_file: bool = False) -> None:
        self.source = source
        self.mark_size_mm = mark_size_mm
        self.method = method
        self.exposure_s = exposure_s
        self.loop_file = loop_file
        self._cap = cv2.VideoCapture(source)
        if not self._cap.isOpened():
            raise VisionError(f"camera source {source!r} cannot be opened; give a device "
                              "index, a readable video file or a stream URL")
        self._cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        self.is_file = isinstance(source, str) and "://" not in source
        rate = fps if fps is not None else float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = rate if rate > 0 else 30.0
        self.calibration = self._calibrate(mm_per_px, calibration_frames)
        self.origin_px: float | None = None
        self.stats = CameraStats()
        self._lock = threading.Lock()
        self._x = math.nan
        self._stamp_ns = 0
        self._seq = 0
        self._taken = 0
        self._frame = -1
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="live-camera", daemon=True)

    def _calibrate(self, mm_per_px: float | None, n: int) -> Calibration:
        w, h = self.mark_size_mm
        if mm_per_px is not None:
            return Calibration(mm_per_px, mm_per_px, w / mm_per_px, h / mm_per_px, 0)
        frames = []
        for _ in range(n):
            ok, frame = self._cap.read()
            if not ok:
                break
            frames.append(cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) if frame.ndim == 3
                          else frame)
        if not frames:
            raise VisionError(f"camera source {self.source!r} gave no frame to calibrate on")
        if self.is_file:
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
        return calibrate(frames, w, h)

    # -- the thread ------------------------------------------------------------------------

    def start(self) -> LiveCamera:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        self._cap.release()

    def __enter__(self) -> LiveCamera:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        t0 = time.monotonic_ns()
        i = 0
        period_ns = int(1e9 / self.fps)
        while not self._stop.is_set():
            if self.is_file:
                # A file plays at its own frame rate: frame i becomes available at t0 + i/fps.
                due = t0 + i * period_ns
                wait = due - time.monotonic_ns()
                if wait > 0:
                    time.sleep(wait * 1e-9)
            ok, frame = self._cap.read()
            stamp = time.monotonic_ns()  # at capture (a file: when the frame is "exposed")
            if not ok:
                if self.is_file and self.loop_file:
                    self._cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
                    continue
                break
            i += 1
            self.stats.frames += 1
            gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) if frame.ndim == 3 else frame
            m = measure(gray, self.method, self.calibration.expected_px)
            if not m.valid:
                self.stats.invalid += 1
                continue
            if self.origin_px is None:
                self.origin_px = m.x_px  # the table's zero is where the mark first was
            x = (m.x_px - self.origin_px) * self.calibration.mm_per_px_x * 1e-3
            self.stats.valid += 1
            with self._lock:
                self._x = x
                self._stamp_ns = stamp - int(0.5 * self.exposure_s * 1e9)
                self._seq += 1
                self._frame = i - 1

    # -- the loop's side -------------------------------------------------------------------

    def latest(self, now_ns: int | None = None) -> tuple[float, float]:
        """(position m, age s) of the newest measurement not handed out yet, or (NaN, 0)."""
        x, age, _ = self.latest_frame(now_ns)
        return x, age

    def latest_frame(self, now_ns: int | None = None) -> tuple[float, float, int]:
        """:meth:`latest` plus the frame's index in the source (-1 when none)."""
        with self._lock:
            if self._seq == self._taken:
                return math.nan, 0.0, -1
            self._taken = self._seq
            x, stamp, frame = self._x, self._stamp_ns, self._frame
        self.stats.delivered += 1
        t = time.monotonic_ns() if now_ns is None else now_ns
        return x, max(t - stamp, 0) * 1e-9, frame

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

