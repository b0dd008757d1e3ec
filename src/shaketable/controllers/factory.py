"""Build any supervisory controller by name: kind, parameter array, initial state, params.

The screw lead and the drive's torque limit (Kt_hat * current limit) come from the lab's
nominal model (``[model]``, :func:`nominal_fields`), J_hat and beta_hat from the controller's
own section (Table 2, with beta in Table 3's units): never the twin's true values, which a
controller must not know.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from shaketable import choices
from shaketable.controllers.dispatch import CTRL
from shaketable.controllers.fsmc import FSMCParams
from shaketable.controllers.pid import PIDParams
from shaketable.controllers.sliding_mode import SMCParams
from shaketable.controllers.tvc import TVCParams
from shaketable.errors import ConfigError

# Keyed in the registry's order (shaketable.choices), which a test holds it to.
CONTROLLERS: dict[str, tuple[int, type]] = {
    "pid": (CTRL.PID, PIDParams),
    "smc": (CTRL.SMC, SMCParams),
    "smc-sign": (CTRL.SMC_SIGN, SMCParams),
    "fsmc": (CTRL.FSMC, FSMCParams),
    "tvc": (CTRL.TVC, TVCParams),
}


def nominal_fields(cls: type, model: Any, current_limit_a: float | None) -> dict[str, float]:
    """The fields a controller takes from the lab's nominal model (the ``[model]`` section,
    an :class:`~shaketable.estimators.model.EstimatorModelParams`): the screw lead, and for
    the PID and TVC the integrator clamp Kt_hat * the drive's current limit."""
    out = {"lead_m": float(model.lead_m)}
    if cls in (PIDParams, TVCParams) and current_limit_a is not None:
        out["torque_limit_n_m"] = float(model.torque_constant_n_m_per_a * current_limit_a)
    return out


def make_controller(
    name: str, model: Any | None = None, current_limit_a: float | None = None,
    **overrides: Any,
) -> tuple[int, np.ndarray, np.ndarray, Any]:
    """``(kind, p, s0, params)`` for ``name`` in {'pid', 'smc', 'smc-sign', 'fsmc', 'tvc'}.

    ``model`` (the lab's nominal model, never the plant) gives the fields of
    :func:`nominal_fields`.

    ``overrides`` are fields of the controller's params dataclass (e.g. ``alpha_per_s=40``);
    they win over the values derived from ``table_values``. ``p`` and ``s0`` are fresh arrays
    for :func:`shaketable.controllers.dispatch.control_step`.
    """
    key = name.strip().lower() if isinstance(name, str) else name
    choices.require("controller", key, CONTROLLERS)
    kind, cls = CONTROLLERS[key]
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ConfigError(
            f"unknown {key} parameter {unknown[0]!r}; valid parameters: {', '.join(sorted(fields))}"
        )
    kwargs: dict[str, Any] = {}
    if model is not None:
        kwargs.update(nominal_fields(cls, model, current_limit_a))
    kwargs.update(overrides)
    params = cls(**kwargs)
    return kind, params.to_array(), params.initial_state(), params
