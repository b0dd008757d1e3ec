"""Find the mark's centre in a frame: the paper's column/row averaging and a sub-pixel method.

Both functions take a uint8 grayscale frame and return a :class:`Measurement` in pixel
coordinates (pixel centres at integers, x along columns = the direction of motion). A frame
that does not show the whole mark, unoccluded and of the expected size, gives ``valid=False``,
NaN coordinates and a reason; a doubtful frame is never turned into a number.

Threshold: Otsu's split of a 4x subsampled copy of the frame (about 19 000 pixels is plenty for
a two-level histogram), then the midpoint of the two classes' mean levels, so it follows
lighting changes; pixels ``<= threshold`` are dark.
A frame whose two Otsu classes differ by less than ``min_contrast_dn`` holds no mark.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

NAN = float("nan")


@dataclass(frozen=True)
class Measurement:
    """The mark's centre (x_px, y_px) and size in one frame, or why there is none."""

    x_px: float
    y_px: float
    valid: bool
    reason: str  # "" when valid
    width_px: float = NAN  # measured mark size (sub-pixel for measure_subpixel)
    height_px: float = NAN
    threshold: float = NAN  # the dark/light threshold used, DN


def _invalid(reason: str, threshold: float = NAN) -> Measurement:
    return Measurement(NAN, NAN, False, reason, threshold=threshold)


def _as_gray(frame: np.ndarray) -> np.ndarray:
    if frame.ndim == 3:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    if frame.ndim != 2 or frame.dtype != np.uint8:
        raise ValueError(f"expected a uint8 grayscale frame, got {frame.dtype} {frame.shape}")
    return frame


def otsu_threshold(frame: np.ndarray) -> tuple[float, float, float]:
    """Otsu's threshold of ``frame`` and the mean levels of its dark and light classes."""
    sub = np.ascontiguousarray(frame[::4, ::4])
    t, _ = cv2.threshold(sub, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    hist = np.bincount(sub.ravel(), minlength=256).astype(np.float64)
    levels = np.arange(256.0)
    ti = int(t)
    n_lo, n_hi = hist[: ti + 1].sum(), hist[ti + 1 :].sum()
    lo = float((hist[: ti + 1] * levels[: ti + 1]).sum() / n_lo) if n_lo else float(t)
    hi = float((hist[ti + 1 :] * levels[ti + 1 :]).sum() / n_hi) if n_hi else float(t)
    return float(t), lo, hi


def _dark_mask(frame: np.ndarray, threshold: float | None, min_contrast_dn: float):
    """(threshold, dark mask 0/255, reason) with reason "" when a mark may be present."""
    if threshold is None:
        t, lo, hi = otsu_threshold(frame)
        if hi - lo < min_contrast_dn:
            return t, None, f"no mark (contrast {hi - lo:.0f} DN < {min_contrast_dn:.0f} DN)"
        # Otsu's split is flat over a wide range when one class is small (the mark is a few %
        # of the frame) and may land near the dark peak; the midpoint of the two class means
        # puts the threshold at the 50 % level, where a blurred edge's threshold crossing is
        # the edge's mean position
        t = 0.5 * (lo + hi)
    else:
        t = float(threshold)
    _, mask = cv2.threshold(frame, t, 255, cv2.THRESH_BINARY_INV)
    return t, mask, ""


def _bbox_reason(
    mask: np.ndarray, shape: tuple[int, int]
) -> tuple[tuple[int, int, int, int], int, str]:
    area = int(cv2.countNonZero(mask))
    if area == 0:
        return (0, 0, 0, 0), 0, "no mark (no dark pixels)"
    bx, by, bw, bh = cv2.boundingRect(mask)
    H, W = shape
    if bx == 0 or by == 0 or bx + bw == W or by + bh == H:
        return (bx, by, bw, bh), area, "mark cut by the image border"
    return (bx, by, bw, bh), area, ""


def processed_lines(size: int, n: int = 8) -> np.ndarray:
    """Eq. (24): the n processed columns (or rows) at size * j / n, j = 1..n.

    j = n lands one past the last index; it is clamped to size - 1 (that line only matters
    for a mark at the image border, which is rejected anyway).
    """
    j = np.arange(1, n + 1)
    return np.minimum((size * j) // n, size - 1)


def measure_paper(
    frame: np.ndarray,
    expected_px: tuple[float, float] | None = None,
    n: int = 8,
    threshold: float | None = None,
    tol_px: float = 1.5,
    min_contrast_dn: float = 30.0,
    area_tol: float = 0.05,
) -> Measurement:
    """The paper's method (eqs. 22-24): threshold, count dark pixels in n processed columns;
    in each column whose count is within ``tol_px`` of the mark's height the mean row
    of its dark pixels is a vertical centre; their average is y. The same over n rows gives x.

    expected_px: the mark's (width, height) in pixels (from the calibration); without it the
    largest count among the processed lines stands for the mark's size.
    threshold: a fixed threshold (DN) as in the paper; None uses Otsu's.
    Guards added to the paper's method: mark cut by the border, dark area far from expected.
    """
    frame = _as_gray(frame)
    H, W = frame.shape
    t, mask, reason = _dark_mask(frame, threshold, min_contrast_dn)
    if mask is None:
        return _invalid(reason, t)
    _, area, reason = _bbox_reason(mask, (H, W))
    if reason:
        return _invalid(reason, t)
    if expected_px is not None:
        exp_area = expected_px[0] * expected_px[1]
        if abs(area / exp_area - 1.0) > area_tol:
            return _invalid(f"dark area {area} px^2 differs from the mark's {exp_area:.0f}", t)
    dark = mask > 0

    def centre(lines: np.ndarray, axis_len: int, expected: float | None, by_column: bool):
        sel = dark[:, lines] if by_column else dark[lines, :].T  # (axis_len, n)
        counts = sel.sum(axis=0)
        ref = float(counts.max()) if expected is None else float(expected)
        # "close to the mark's height": a thresholded edge moves the count by at most one
        # pixel per end, so 1.5 px accepts every clean column and rejects occluded ones
        ok = (counts > 0) & (np.abs(counts - ref) <= max(tol_px, 0.01 * ref))
        if not ok.any():
            return NAN, NAN
        idx = np.arange(axis_len, dtype=np.float64)
        means = (idx[:, None] * sel[:, ok]).sum(axis=0) / counts[ok]
        return float(means.mean()), float(counts[ok].mean())

    exp_w = None if expected_px is None else expected_px[0]
    exp_h = None if expected_px is None else expected_px[1]
    y, h = centre(processed_lines(W, n), H, exp_h, True)
    x, w = centre(processed_lines(H, n), W, exp_w, False)
    if math.isnan(y):
        return _invalid("no processed column with the mark's height (occluded?)", t)
    if math.isnan(x):
        return _invalid("no processed row with the mark's width (occluded?)", t)
    return Measurement(x, y, True, "", w, h, t)


def measure_subpixel(
    frame: np.ndarray,
    expected_px: tuple[float, float] | None = None,
    threshold: float | None = None,
    min_contrast_dn: float = 30.0,
    size_tol: float = 0.005,
    margin_px: int = 4,
    dip_tol_px: float = 2.0,
) -> Measurement:
    """Sub-pixel centre: the centroid of the background-normalised darkness inside a ROI.

    1. Otsu threshold -> bounding box of the dark pixels (must not touch the border, must be
       filled like a rectangle). ROI = box + the blur ramp (estimated from the edge's
       steepness) + a ``margin_px`` ring of background.
    2. Background level bg: a plane fitted to the ring (follows lighting gradients). Mark
       level dk: a plane fitted to the box's core (central half in x, clear of blur).
    3. Darkness d = (bg - I) / (bg - dk) is each pixel's covered fraction (0..1), because the
       sensor integrates light over the pixel area (and the exposure). Its column sums are the
       x profile, row sums the y profile; centroids of the profiles are the centre, exact for a
       blurred box (blur is a convolution, it keeps the centroid: the mean position during the
       exposure).
    4. Checks (an occluded or wrong mark is flagged, not measured): the row sums of the core
       rows must be flat (= the width, blur or not), the column profile must be unimodal
       (no dip deeper than ``dip_tol_px``), the total mass must equal width * height, and the
       size must match ``expected_px`` within ``size_tol`` (relative, at least 0.5 px).
    """
    frame = _as_gray(frame)
    H, W = frame.shape
    t, mask, reason = _dark_mask(frame, threshold, min_contrast_dn)
    if mask is None:
        return _invalid(reason, t)
    (bx, by, bw, bh), area, reason = _bbox_reason(mask, (H, W))
    if reason:
        return _invalid(reason, t)
    if bw < 8 or bh < 8:
        return _invalid(f"dark region {bw}x{bh} px too small for a mark", t)
    if area < 0.85 * bw * bh:
        return _invalid("dark pixels outside a rectangle (stray object or occlusion)", t)
    # Motion blur spreads each x edge over a ramp whose length L is the travel during the
    # exposure; the threshold cuts it near the middle, so the ROI must reach L/2 further out.
    # L >= contrast / steepest step of the edge profile (averaged over the central rows).
    band = frame[by + bh // 2 - 4 : by + bh // 2 + 4].astype(np.float32).mean(axis=0)
    steep = max(
        float(np.abs(np.diff(band[max(bx - 3, 0) : bx + 4])).max()),
        float(np.abs(np.diff(band[bx + bw - 4 : min(bx + bw + 3, W)])).max()),
    )
    # the brightest background along these rows overestimates the local contrast under a
    # lighting gradient, which only makes the ROI a little wider (the safe side)
    contrast = float(band.max()) - float(band[bx + bw // 4 : bx + bw - bw // 4].mean())
    ramp = contrast / steep if steep > 0 else 0.0
    ext_x = math.ceil(0.75 * ramp) + 1  # excluded beyond the thresholded edge (1.5 x L/2)
    ext_y = 1
    x0, y0 = bx - ext_x - margin_px, by - ext_y - margin_px
    x1, y1 = bx + bw + ext_x + margin_px, by + bh + ext_y + margin_px
    if x0 < 0 or y0 < 0 or x1 > W or y1 > H:
        return _invalid("mark too close to the image border", t)
    roi = frame[y0:y1, x0:x1].astype(np.float32)
    rh, rw = roi.shape
    mx, my = ext_x + margin_px, ext_y + margin_px  # box origin inside the ROI
    # ring: ROI pixels outside the box grown by (ext_x, ext_y): pure background
    ring = np.ones((rh, rw), dtype=bool)
    ring[margin_px : rh - margin_px, margin_px : rw - margin_px] = False
    ys, xs = np.nonzero(ring)
    vals = roi[ys, xs].astype(np.float64)
    A = np.column_stack((np.ones(xs.size), xs - 0.5 * rw, ys - 0.5 * rh))
    coef, *_ = np.linalg.lstsq(A, vals, rcond=None)
    resid_std = float(np.std(vals - A @ coef))
    gx = coef[0] + coef[1] * (np.arange(rw) - 0.5 * rw)
    bg = (gx[None, :] + coef[2] * (np.arange(rh) - 0.5 * rh)[:, None]).astype(np.float32)
    if float(bg.min()) <= 1.0:
        return _invalid("background too dark around the mark", t)
    # core: the central half of the box in x (clear of any motion blur), 2 px in from y edges
    cx0, cx1 = mx + bw // 4, mx + bw - bw // 4
    cy0, cy1 = my + 2, my + bh - 2
    # Mark level: a plane fitted to the core (a full grid, so the least-squares slopes are
    # those of the row and column means). Both levels are planes when the illumination is
    # (gain x reflectance + offset), so d below is the exact covered fraction under a
    # lighting gradient and a dark offset.
    core = roi[cy0:cy1, cx0:cx1]
    cols_m = core.mean(axis=0, dtype=np.float64)
    rows_m = core.mean(axis=1, dtype=np.float64)
    u = np.arange(cx0, cx1) - 0.5 * (cx0 + cx1 - 1)
    v = np.arange(cy0, cy1) - 0.5 * (cy0 + cy1 - 1)
    b0 = float(cols_m.mean())
    bxs = float(np.dot(u, cols_m) / np.dot(u, u))
    bys = float(np.dot(v, rows_m) / np.dot(v, v)) if v.size > 1 else 0.0
    dark_x = b0 + bxs * (np.arange(rw) - 0.5 * (cx0 + cx1 - 1))
    dark = dark_x[None, :] + bys * (np.arange(rh) - 0.5 * (cy0 + cy1 - 1))[:, None]
    span = bg - dark.astype(np.float32)
    if float(span.min()) < 0.1 * float(bg.mean()):
        return _invalid("mark not darker than the screen by 10 %", t)
    d = (bg - roi) / span
    colsum = d.sum(axis=0, dtype=np.float64)
    rowsum = d.sum(axis=1, dtype=np.float64)
    mass = float(colsum.sum())
    if mass <= 0.0:
        return _invalid("no dark mass in the ROI", t)
    cx = x0 + float(np.dot(np.arange(rw), colsum)) / mass
    cy = y0 + float(np.dot(np.arange(rh), rowsum)) / mass
    w_meas = float(rowsum[cy0:cy1].mean())
    h_meas = float(colsum[cx0:cx1].mean())
    # noise floor of the sums, from the background's residual noise
    sd = resid_std / float(span.mean())
    row_tol = max(1.0, 0.01 * w_meas, 6.0 * sd * math.sqrt(rw))
    # a dip of 2 px of column sum moves the centroid by < 0.02 px; below that lossy codecs'
    # ringing at the edges (mp4v: up to 1.6 px) would reject good frames
    col_tol = max(dip_tol_px, 0.01 * h_meas, 6.0 * sd * math.sqrt(rh))
    mass_tol = max(0.005 * w_meas * h_meas, 6.0 * sd * math.sqrt(rw * rh))
    if float(np.abs(rowsum[cy0:cy1] - w_meas).max()) > row_tol:
        return _invalid("mark partly occluded (row profile not flat)", t)
    envelope = np.minimum(np.maximum.accumulate(colsum), np.maximum.accumulate(colsum[::-1])[::-1])
    # judged inside the thresholded box only: outside it lossy codecs ring by ~1 px of column
    # sum, which is no occlusion
    if float((envelope - colsum)[mx : mx + bw].max()) > col_tol:
        return _invalid("mark partly occluded (dip in the column profile)", t)
    if abs(mass - w_meas * h_meas) > mass_tol:
        return _invalid("mark partly occluded (mass differs from width x height)", t)
    # a blur tail reaching the ring would bias the background and lose mass: flag it
    edge_tol = max(0.02, 6.0 * sd / math.sqrt(cy1 - cy0))
    if max(float(d[cy0:cy1, margin_px].mean()), float(d[cy0:cy1, rw - margin_px - 1].mean())) > (
        edge_tol
    ):
        return _invalid("mark edge wider than the ROI (blur?)", t)
    if expected_px is not None:
        ew, eh = expected_px
        # tight: the size is measured to ~0.05 px, and a strip hidden at the mark's very edge
        # (which no profile check can tell from a narrower mark) moves the centre by half
        # the width it hides
        if abs(w_meas - ew) > max(0.5, size_tol * ew) or abs(h_meas - eh) > max(0.5, size_tol * eh):
            return _invalid(
                f"mark size {w_meas:.1f}x{h_meas:.1f} px differs from the expected "
                f"{ew:.1f}x{eh:.1f} px",
                t,
            )
    return Measurement(cx, cy, True, "", w_meas, h_meas, t)


METHODS = {"paper": measure_paper, "subpixel": measure_subpixel}


def measure(
    frame: np.ndarray, method: str = "subpixel", expected_px: tuple[float, float] | None = None
) -> Measurement:
    """Dispatch to :func:`measure_paper` or :func:`measure_subpixel` by name."""
    try:
        fn = METHODS[method]
    except KeyError:
        raise ValueError(f"method {method!r}: expected one of {sorted(METHODS)}") from None
    return fn(frame, expected_px=expected_px)
