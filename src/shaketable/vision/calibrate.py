"""Pixel size on the screen (mm/px) from the mark's known size, as in the paper's Section III.

The sub-pixel width and height come from :func:`measure_subpixel`: the width is the mean row
sum of the covered fraction over the mark's core rows, the height the mean column sum over its
central columns. Both are exact for a box seen through area-integrating pixels and are not
changed by motion blur along x (blur moves mass within a row, it does not add any), so frames
taken while the table moves calibrate as well as still ones. Several frames are reduced by the
median, so a few occluded or noisy frames do not matter.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from shaketable.errors import VisionError
from shaketable.vision.track import measure_subpixel


@dataclass(frozen=True)
class Calibration:
    """Pixel size from the mark: mm per pixel along x (motion) and y, and the mark's size."""

    mm_per_px_x: float
    mm_per_px_y: float
    width_px: float
    height_px: float
    frames_used: int

    @property
    def mm_per_px(self) -> float:
        """The mean of the two axes (square pixels: they agree to the calibration's accuracy)."""
        return 0.5 * (self.mm_per_px_x + self.mm_per_px_y)

    @property
    def expected_px(self) -> tuple[float, float]:
        """The mark's (width, height) in pixels, for the trackers' size checks."""
        return self.width_px, self.height_px


def _check_size(mark_width_mm: float, mark_height_mm: float) -> None:
    for name, v in (("width", mark_width_mm), ("height", mark_height_mm)):
        if not np.isfinite(v) or v <= 0:
            raise VisionError(
                f"mark {name} {v!r} mm: expected a positive size in mm; give --mark-size-mm W H"
            )


def calibrate(
    frames: np.ndarray | Iterable[np.ndarray],
    mark_width_mm: float,
    mark_height_mm: float,
    aspect_tol: float = 0.03,
) -> Calibration:
    """Calibrate from one frame (2-D array) or several (a 3-D array or an iterable of frames).

    Raises VisionError when no frame shows a complete mark, or when the measured aspect ratio
    disagrees with the given size by more than ``aspect_tol`` (width and height swapped, a
    wrong size, or a camera not square to the screen).
    """
    _check_size(mark_width_mm, mark_height_mm)
    if isinstance(frames, np.ndarray) and frames.ndim == 2:
        frames = [frames]
    widths: list[float] = []
    heights: list[float] = []
    reasons: dict[str, int] = {}
    n = 0
    for frame in frames:
        n += 1
        m = measure_subpixel(frame)
        if m.valid:
            widths.append(m.width_px)
            heights.append(m.height_px)
        else:
            reasons[m.reason] = reasons.get(m.reason, 0) + 1
    if not widths:
        why = max(reasons, key=reasons.get) if reasons else "no frames"
        raise VisionError(
            f"no complete mark found in {n} calibration frame(s) ({why}); check that the dark "
            "mark is fully in view on a light screen"
        )
    w = float(np.median(widths))
    h = float(np.median(heights))
    sx, sy = mark_width_mm / w, mark_height_mm / h
    if abs(sx / sy - 1.0) > aspect_tol:
        raise VisionError(
            f"measured mark {w:.1f} x {h:.1f} px does not match the mark size "
            f"{mark_width_mm:g} x {mark_height_mm:g} mm (pixel sizes {sx:.4f} vs {sy:.4f} mm/px); "
            "check --mark-size-mm (width along the motion first)"
        )
    return Calibration(sx, sy, w, h, len(widths))
