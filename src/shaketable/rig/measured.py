"""A rig run's result as the table measured it, for a rig that sends no truth.

A real rig's sample has no truth extension: the table's motion is what its sensors give, the
linear encoder for the position, the estimate for the velocity, the accelerometer for the
acceleration, the drive's current reference for the current. The metrics and the lab's
iteration read these in place of ``x_m``, ``v_m_s``, ``a_m_s2`` and ``iq_a``.
"""

from __future__ import annotations

from shaketable.sim.result import RunResult

MEASURED_AS = {"x_m": "enc_x_m", "v_m_s": "v_hat_m_s", "a_m_s2": "acc_meas_m_s2",
               "iq_a": "iq_ref_a"}
SOURCE = "measured (linear encoder, estimated velocity, accelerometer)"


def measured_view(result: RunResult) -> RunResult:
    """``result`` with the motion signals replaced by the measured ones (``MEASURED_AS``)."""
    sig = dict(result.signals)
    for name, measured in MEASURED_AS.items():
        sig[name] = sig[measured]
    return RunResult(sig, {**result.meta, "tracking_source": SOURCE})
