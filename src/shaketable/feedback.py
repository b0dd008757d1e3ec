"""What the supervisory controllers take, declared once: the reference and the feedback.

The reference is one column of the run's (or the rig's plan's) reference rows; the loop copies
it for each step, the controllers, the reversal compensation and the interlocks read it. The
controller step fills the feedback (from the estimator, or from the raw channels without one),
the load feedback's source may set its load torque, the controllers and the interlocks read it,
the log records both. They live here, below ``estimators/`` and ``controllers/``, because the
one writes the feedback and the other reads it and neither imports the other.
"""

from __future__ import annotations

from shaketable.slots import Layout, Slot

REFERENCE = Layout("REF_", [
    Slot("REF_X", 1, "m", "reference table position"),
    Slot("REF_V", 1, "m/s", "reference table velocity"),
    Slot("REF_A", 1, "m/s^2", "reference table acceleration"),
])
RF = REFERENCE.index("Reference")
N_REF = REFERENCE.n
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
