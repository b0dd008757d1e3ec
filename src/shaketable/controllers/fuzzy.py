"""The FSMC's fuzzy system (paper Section II-A, Table 1) as a compiled Mamdani inference.

Two inputs, one output, each on the normalised universe [-1, 1] with five triangular terms
nb, nm, ze, pm, pb peaking at -1, -0.5, 0, 0.5, 1 with 50 % overlap (each triangle's feet are
the neighbours' peaks; nb and pb are the half triangles at the universe ends, and inputs are
clipped to [-1, 1], so the end terms saturate outside). The rule base is Table 1 exactly:
rows are the first input (velocity error) nb..pb, columns the second (acceleration error).

Inference is standard Mamdani, the same as scikit-fuzzy's ``control`` module with its
defaults: AND = min, activation (implication) = min (the consequent is clipped at the rule's
firing strength), accumulation = max, centroid defuzzification. The centroid is computed the
way ``skfuzzy`` 0.5 does it, so that both agree to rounding error:

* the output universe is sampled on ``resolution`` equally spaced points (``np.linspace``),
* the points where each fired consequent is cut by its activation level are added to it
  (``CrispValueCalculator.find_memberships`` -> ``_interp_universe_fast`` + ``union1d``),
* the aggregated set is evaluated at those points and integrated as piecewise linear
  (``defuzz.centroid``: exact trapezoid area and moment per segment).

The only difference from the continuous centroid is therefore where two clipped consequents
cross between two sample points (their max has a kink there that the sampling cuts off);
scikit-fuzzy has that error too, and we reproduce it rather than "fix" it, so that a system
designed in scikit-fuzzy runs here unchanged. ``resolution - 1`` must be a multiple of 4 so that
the five peaks are samples (otherwise the sampled triangles would not be triangles).

Speed: with 50 % overlap at most 2 terms per input, so at most 4 rules, fire; the inference
touches only those 4 rules, and the centroid is computed in closed form (see :func:`fis_eval`),
so its cost does not grow with ``resolution``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from shaketable.errors import ConfigError

#: Term order used everywhere: index 0..4 = nb, nm, ze, pm, pb.
TERMS: tuple[str, ...] = ("nb", "nm", "ze", "pm", "pb")

#: Table 1: RULES[i, j] = consequent term of (velocity error is TERMS[i]) AND
#: (acceleration error is TERMS[j]).
RULES = np.array(
    [
        [0, 0, 1, 1, 2],  # velocity error nb
        [0, 1, 1, 2, 3],  # nm
        [1, 1, 2, 3, 3],  # ze
        [1, 2, 3, 3, 4],  # pm
        [2, 3, 3, 4, 4],  # pb
    ],
    dtype=np.int64,
)

#: Default output-universe resolution (a 0.01 step on [-1, 1]).
DEFAULT_RESOLUTION = 201


def validate_resolution(name: str, resolution: int) -> None:
    """``resolution`` must be an int >= 5 with ``resolution - 1`` a multiple of 4."""
    if isinstance(resolution, bool) or not isinstance(resolution, int | np.integer):
        raise ConfigError(f"{name} = {resolution!r}: expected an integer; fix the value")
    if resolution < 5 or (resolution - 1) % 4 != 0:
        raise ConfigError(
            f"{name} = {resolution!r}: expected an integer >= 5 with (resolution - 1) a "
            "multiple of 4 so that the term peaks -1, -0.5, 0, 0.5, 1 are samples; "
            "use e.g. 201 or 1001"
        )


@njit(cache=True)
def _clip1(x: float) -> float:
    if x > 1.0:
        return 1.0
    if x < -1.0:
        return -1.0
    return x


@njit(cache=True)
def _seg(x1: float, y1: float, x2: float, y2: float) -> tuple[float, float]:
    """Exact (area, first moment) of the linear segment (x1, y1)-(x2, y2), as skfuzzy's
    ``defuzz.centroid`` (area = h (y1 + y2) / 2, moment = area x1 + h^2 (y1 + 2 y2) / 6)."""
    h = x2 - x1
    a = 0.5 * h * (y1 + y2)
    return a, a * x1 + h * h * (y1 + 2.0 * y2) / 6.0


@njit(cache=True)
def _f(u: float, wa: float, wb: float) -> float:
    """Aggregated set between two neighbouring peaks, local coordinate u in [0, 1]: the
    falling edge of the left term (1 - u) and the rising edge of the right term (u), each
    clipped at its activation (implication = min), combined by max (accumulation)."""
    a = 1.0 - u
    if wa < a:
        a = wa
    b = u
    if wb < b:
        b = wb
    return a if a > b else b


@njit(cache=True)
def fis_eval(x_v: float, x_a: float, resolution: int) -> float:
    """Crisp output in [-1, 1] of Table 1's Mamdani system for normalised inputs.

    ``x_v`` (velocity error) and ``x_a`` (acceleration error) are clipped to [-1, 1] first,
    as scikit-fuzzy's simulation does with ``clip_to_bounds=True``.

    The centroid is computed in O(1), independent of ``resolution``, yet equal to skfuzzy's
    sampled one: between two neighbouring peaks the aggregated set is the max of two clipped
    ramps, piecewise linear with breakpoints at the two cut points (which skfuzzy inserts into
    its universe, so its interpolation is exact there), at the peaks (samples) and at the
    crossing of the two ramps. The set is integrated exactly, then, if the crossing is not a
    sample or cut point, the difference between skfuzzy's chord over the sample cell holding
    the crossing and the exact kinked set is added back.
    """
    x_v = _clip1(x_v)
    x_a = _clip1(x_a)
    # Fuzzification: lower active term index and the membership of the next one.
    tv = (x_v + 1.0) * 2.0
    iv = int(tv)
    if iv > 3:
        iv = 3
    fv = tv - iv
    ta = (x_a + 1.0) * 2.0
    ia = int(ta)
    if ia > 3:
        ia = 3
    fa = ta - ia

    # Rule firing (AND = min) and accumulation per consequent term (max); 4 rules at most.
    w0 = 0.0
    w1 = 0.0
    w2 = 0.0
    w3 = 0.0
    w4 = 0.0
    for di in range(2):
        mv = 1.0 - fv if di == 0 else fv
        for dj in range(2):
            ma = 1.0 - fa if dj == 0 else fa
            f = mv if mv < ma else ma
            c = RULES[iv + di, ia + dj]
            if c == 0:
                w0 = max(w0, f)
            elif c == 1:
                w1 = max(w1, f)
            elif c == 2:
                w2 = max(w2, f)
            elif c == 3:
                w3 = max(w3, f)
            else:
                w4 = max(w4, f)

    dx = 2.0 / (resolution - 1)
    last = resolution - 1
    area = 0.0
    moment = 0.0
    bp = np.empty(5)
    for k in range(4):
        if k == 0:
            wa, wb = w0, w1
        elif k == 1:
            wa, wb = w1, w2
        elif k == 2:
            wa, wb = w2, w3
        else:
            wa, wb = w3, w4
        if wa <= 0.0 and wb <= 0.0:
            continue
        ck = -1.0 + 0.5 * k
        # Crossing of the two clipped ramps (A - B is non-increasing, one crossing).
        m = min(wa, wb, 0.5)
        us = m if wa <= wb else 1.0 - m
        # Breakpoints in local u, sorted by insertion.
        nb = 0
        bp[nb] = 0.0
        nb += 1
        has_a = 0.0 < wa < 1.0
        has_b = 0.0 < wb < 1.0
        for cand_i in range(4):
            if cand_i == 0:
                if not has_a:
                    continue
                v = 1.0 - wa
            elif cand_i == 1:
                if not has_b:
                    continue
                v = wb
            elif cand_i == 2:
                v = us
            else:
                v = 1.0
            n = nb - 1
            while n >= 0 and bp[n] > v:
                bp[n + 1] = bp[n]
                n -= 1
            bp[n + 1] = v
            nb += 1
        # Exact integral of the piecewise-linear set over [c_k, c_k+1].
        u1 = bp[0]
        y1 = _f(u1, wa, wb)
        for n in range(1, nb):
            u2 = bp[n]
            y2 = _f(u2, wa, wb)
            if u2 > u1 and not (y1 == 0.0 and y2 == 0.0):
                a, mo = _seg(ck + 0.5 * u1, y1, ck + 0.5 * u2, y2)
                area += a
                moment += mo
            u1 = u2
            y1 = y2
        # skfuzzy's chord across the crossing, if the crossing is inside a sampling cell.
        if 0.0 < us < 1.0:
            xs = ck + 0.5 * us
            j = int((xs + 1.0) / dx)
            if j > last - 1:
                j = last - 1
            pl = -1.0 + j * dx
            pr = -1.0 + (j + 1) * dx if j + 1 < last else 1.0
            if has_a:
                xa = ck + 0.5 * (1.0 - wa)
                if pl < xa <= xs:
                    pl = xa
                if xs <= xa < pr:
                    pr = xa
            if has_b:
                xb = ck + 0.5 * wb
                if pl < xb <= xs:
                    pl = xb
                if xs <= xb < pr:
                    pr = xb
            if pl < xs < pr:
                yl = _f((pl - ck) * 2.0, wa, wb)
                yr = _f((pr - ck) * 2.0, wa, wb)
                ys = _f(us, wa, wb)
                a_c, m_c = _seg(pl, yl, pr, yr)
                a_l, m_l = _seg(pl, yl, xs, ys)
                a_r, m_r = _seg(xs, ys, pr, yr)
                area += a_c - a_l - a_r
                moment += m_c - m_l - m_r
    if area <= 0.0:
        return 0.0
    return moment / area


def infer(x_v: float, x_a: float, resolution: int = DEFAULT_RESOLUTION) -> float:
    """Python entry to :func:`fis_eval` (validates ``resolution``)."""
    validate_resolution("resolution", resolution)
    return float(fis_eval(float(x_v), float(x_a), int(resolution)))


def output_peak(resolution: int = DEFAULT_RESOLUTION) -> float:
    """Largest crisp output, reached for both inputs at +1 (only rule pb->pb fires).

    It is the centroid of the half triangle pb, about 0.8333, not 1: the centroid of the
    end term lies inside the universe. The FSMC divides by it so that ``k`` is the switching
    authority at saturation, as in the SMC.
    """
    validate_resolution("resolution", resolution)
    return float(fis_eval(1.0, 1.0, int(resolution)))
