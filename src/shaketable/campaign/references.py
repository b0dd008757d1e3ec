"""The records of a campaign, read and processed once in the client and shipped to workers.

A worker receives only what ``simulate`` reads (x, v, a at 1 kHz) plus the scale it was given,
so nothing is re-read or re-processed per run and workers need no access to the record files.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shaketable.campaign.runs import RunSpec


@dataclass(frozen=True, eq=False)
class ShippedReference:
    """The part of a prepared reference a run needs (the runner's ReferenceLike)."""

    x_m: np.ndarray
    v_m_s: np.ndarray
    a_m_s2: np.ndarray
    motion: str  # the record's own name
    scale_factor: float
    binding_limit: str
    record_end_s: float  # run time at which the record ends and the run-out at rest begins


def prepare(spec: RunSpec, cfg) -> ShippedReference:
    """Load, process and scale ``spec``'s record; the factor fits the table with the structure
    (the stricter case), so bare and structure runs of one record play the same motion."""
    from shaketable.sim.reference import prepare_reference

    prep = prepare_reference(spec.motion, cfg, structure=True, duration_s=spec.duration_s,
                             scale=spec.scale)
    ref = prep.reference
    return ShippedReference(
        x_m=np.ascontiguousarray(ref.x_m, dtype=np.float64),
        v_m_s=np.ascontiguousarray(ref.v_m_s, dtype=np.float64),
        a_m_s2=np.ascontiguousarray(ref.a_m_s2, dtype=np.float64),
        motion=prep.motion, scale_factor=prep.scale_factor, binding_limit=prep.binding_limit,
        record_end_s=ref.record_end_s)
