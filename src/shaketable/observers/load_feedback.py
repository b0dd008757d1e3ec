"""Where the load torque that SMC, SMC-sign and FSMC feed forward comes from: one registry.

The sliding-mode controllers' equivalent control (eq. 15) adds a load-torque estimate T_load_hat
(``fb[FB.T_LOAD]``, used when ``fb[FB.HAS_LOAD]`` is set: shaketable/feedback.py). The source of
that estimate is a named choice:

``none``
    no load feedforward: the switching action absorbs the load.
``filter``
    the paper's scheme: the fusion filter's T_load state (a state of the rigid, voltage-driven
    dq model, eq. 1). Without an estimator there is no such state, and nothing is fed forward.
``dob``
    the disturbance observer on the measured q current and the shaft encoder
    (observers/disturbance.py), whatever the estimator.

PID and TVC have no load-feedforward term: the choice does not change their command.
"""

from __future__ import annotations

from dataclasses import dataclass

from shaketable import choices

# The compiled loop's codes of the names in shaketable.choices.LOAD_FEEDBACK.
LOAD_FEEDBACK: dict[str, int] = {name: code for code, name in enumerate(choices.LOAD_FEEDBACK)}
LF_NONE, LF_FILTER, LF_DOB = (LOAD_FEEDBACK[n] for n in ("none", "filter", "dob"))
# Chosen by the tuning objective on the training split (docs/control.md, "Load feedback: the
# default"): the paper's scheme, "filter", stays selectable and in the comparison.
DEFAULT_LOAD_FEEDBACK = "none"


def load_feedback_kind(name: str, where: str = "--load-feedback") -> int:
    """The compiled loop's code for the choice ``name``; a bad name is a one-line error."""
    return LOAD_FEEDBACK[choices.require(where, name, LOAD_FEEDBACK)]


@dataclass(frozen=True)
class LoadFeedbackParams:
    """The ``[load_feedback]`` section: the source of the fed-forward load torque."""

    source: str = DEFAULT_LOAD_FEEDBACK

    def __post_init__(self) -> None:
        load_feedback_kind(self.source, "load_feedback.source")
