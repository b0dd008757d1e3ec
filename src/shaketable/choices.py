"""The names a user picks from (controllers, estimators, twins, cameras), each with one line.

Every help text, the README's synopsis and every "unknown name" error are made from these
tables, so a name added here is listed wherever it is accepted. No imports beyond the error
type: ``--help`` answers at once.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from shaketable.errors import ConfigError

CONTROLLERS: Mapping[str, str] = {
    "pid": "position PID with the nominal model's feedforward, the baseline",
    "smc": "sliding mode with the boundary layer of eq. 20",
    "smc-sign": "sliding mode with the sign function of eq. 19",
    "fsmc": "the paper's fuzzy sliding-mode controller, Table 1",
    "tvc": "three-variable control, the labs' classical controller",
}

# The paper's five (the factorial of campaigns) and the anchors to compare them with
# (docs/estimation.md, "Anchors").
PAPER_ESTIMATORS: Mapping[str, str] = {
    "none": "no filter, the controller reads the raw sensors",
    "ekf": "extended Kalman filter fusing encoder, camera and accelerometer",
    "ukf": "unscented Kalman filter, same sensors",
    "aekf": "adaptive EKF, R and Q learnt by the paper's steepest descent (stabilised)",
    "aukf": "adaptive UKF, the same law",
}
ANCHOR_ESTIMATORS: Mapping[str, str] = {
    "aekf-paper": "anchor: the paper's adaptive law as written, on the EKF",
    "aukf-paper": "anchor: the paper's adaptive law as written, on the UKF",
    "sage-husa": "anchor: Sage-Husa with a forgetting factor, on the EKF",
    "vb-akf": "anchor: variational-Bayes adaptive filter (Huang et al. 2018), on the EKF",
}
ESTIMATORS: Mapping[str, str] = {**PAPER_ESTIMATORS, **ANCHOR_ESTIMATORS}

TWINS: Mapping[str, str] = {
    "realistic": "compliant drivetrain, lost motion, friction, delays, imperfect sensors",
    "ideal": "the rigid table the algorithms' model describes exactly",
}
CAMERAS: Mapping[str, str] = {
    "model": "the statistical camera model",
    "rendered": "every frame rendered and measured by image processing (about 5x slower)",
}

# What drives the filters' model ([model] input, docs/estimation.md "Current as input").
FILTER_INPUTS: Mapping[str, str] = {
    "voltage": "the drive's average applied dq voltages (id, iq are filter states)",
    "current": "the drive's measured q current, for drives that report no voltages",
}

# The filters validated on the current-input model (docs/estimation.md, "Current as input").
CURRENT_INPUT_ESTIMATORS = ("ekf", "ukf")


def require_filter_input(estimator: str, model_input: str) -> None:
    """Refuse an estimator that cannot take the configured model input."""
    if model_input == "current" and estimator not in ("none", *CURRENT_INPUT_ESTIMATORS):
        raise ConfigError(
            f"estimator {estimator!r} with [model] input = \"current\": the adaptive filters "
            "diverge on the current-input model (their R and Q adaptation drives the "
            "accelerometer's R down until the encoder is gated out); use "
            f"{listed(CURRENT_INPUT_ESTIMATORS)}, or input = \"voltage\""
        )


# The load torque SMC, SMC-sign and FSMC feed forward (observers/load_feedback.py).
LOAD_FEEDBACK: Mapping[str, str] = {
    "none": "no load torque fed forward, the switching action absorbs the load",
    "filter": "the paper's scheme: the estimator's T_load state (none without an estimator)",
    "dob": "a disturbance observer on the drive's measured q current and the shaft encoder",
}


def listed(names: Iterable[str]) -> str:
    """'pid, smc, smc-sign, fsmc or tvc'."""
    names = list(names)
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"


def described(table: Mapping[str, str], names: Iterable[str] | None = None) -> str:
    """'pid: position PID ...; smc: ...; ...' for a help text; ``names`` picks a subset."""
    return "; ".join(f"{n}: {table[n]}" for n in (table if names is None else names)) + "."


def synopsis(names: Iterable[str]) -> str:
    """'pid|smc|smc-sign|fsmc|tvc', as the README's synopsis writes a choice."""
    return "|".join(names)


def require(option: str, value: str, names: Iterable[str]) -> str:
    """``value`` if it is one of ``names``, else a :class:`ConfigError` naming all of them."""
    names = tuple(names)
    if value not in names:
        where = " (see --help)" if option.startswith("--") else ""
        raise ConfigError(f"{option} {value!r} is unknown; expected one of "
                          f"{', '.join(names)}; fix the name{where}")
    return value
