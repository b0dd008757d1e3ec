"""The feedback the supervisory controllers take, declared once.

The controller step fills it (from the estimator, or from the raw channels without one), the
load feedback's source may set its load torque, the controllers and the interlocks read it, the
log records it. It lives here, below ``estimators/`` and ``controllers/``, because the one writes
it and the other reads it and neither imports the other.
"""

from __future__ import annotations

from shaketable.slots import Layout, Slot

FEEDBACK = Layout("FB_", [
    Slot("FB_X", 1, "m", "table position"),
    Slot("FB_V", 1, "m/s", "table velocity"),
    Slot("FB_A", 1, "m/s^2", "table acceleration"),
    Slot("FB_T_LOAD", 1, "N m", "load torque on the motor shaft, the load feedback's estimate"),
    Slot("FB_HAS_LOAD", 1, "", "the load feedback gives FB_T_LOAD (else the controllers take 0)",
         "flag"),
])
FB = FEEDBACK.index("Feedback")
N_FB = FEEDBACK.n
