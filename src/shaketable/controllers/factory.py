"""Build any supervisory controller by name: kind, parameter array, initial state, params.

``table_values`` is the table's configuration mapping (the sections of ``data/table.toml``)
or an object with the same sections as attributes (the runner's ``TwinConfig``);
from it the factory takes the screw lead and the drive's torque limit (Kt * current limit,
Kt = 1.5 p lam). The nominal model J_hat, beta_hat is the controller's own (Table 2, with
beta in Table 3's units), *not* the twin's true values: the controller must not know them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from shaketable.controllers.dispatch import (
    CTRL_FSMC,
    CTRL_PID,
    CTRL_SMC,
    CTRL_SMC_SIGN,
    CTRL_TVC,
)
from shaketable.controllers.fsmc import FSMCParams
from shaketable.controllers.pid import PIDParams
from shaketable.controllers.sliding_mode import SMCParams
from shaketable.controllers.tvc import TVCParams
from shaketable.errors import ConfigError

CONTROLLERS: dict[str, tuple[int, type]] = {
    "pid": (CTRL_PID, PIDParams),
    "smc": (CTRL_SMC, SMCParams),
    "smc-sign": (CTRL_SMC_SIGN, SMCParams),
    "fsmc": (CTRL_FSMC, FSMCParams),
    "tvc": (CTRL_TVC, TVCParams),
}


def _get(table_values: Any, section: str, key: str) -> float | None:
    """``table_values[section][key]`` from a mapping, or ``table_values.section.key`` from a
    configuration object (the runner passes its TwinConfig); None when absent."""
    if isinstance(table_values, Mapping):
        sec = table_values.get(section)
        if not isinstance(sec, Mapping) or key not in sec:
            return None
        return float(sec[key])
    sec = getattr(table_values, section, None)
    value = getattr(sec, key, None) if sec is not None else None
    return None if value is None else float(value)


def make_controller(
    name: str, table_values: Mapping[str, Any] | Any | None = None, **overrides: Any
) -> tuple[int, np.ndarray, np.ndarray, Any]:
    """``(kind, p, s0, params)`` for ``name`` in {'pid', 'smc', 'smc-sign', 'fsmc', 'tvc'}.

    ``overrides`` are fields of the controller's params dataclass (e.g. ``alpha_per_s=40``);
    they win over the values derived from ``table_values``. ``p`` and ``s0`` are fresh arrays
    for :func:`shaketable.controllers.dispatch.control_step`.
    """
    key = name.strip().lower() if isinstance(name, str) else name
    if key not in CONTROLLERS:
        raise ConfigError(
            f"controller {name!r}: expected one of {', '.join(CONTROLLERS)}; fix the name"
        )
    kind, cls = CONTROLLERS[key]
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ConfigError(
            f"unknown {key} parameter {unknown[0]!r}; valid parameters: {', '.join(sorted(fields))}"
        )
    kwargs: dict[str, Any] = {}
    if table_values is not None:
        lead = _get(table_values, "screw", "lead_m")
        if lead is not None:
            kwargs["lead_m"] = lead
        if cls in (PIDParams, TVCParams):
            p_pairs = _get(table_values, "motor", "pole_pairs")
            flux = _get(table_values, "motor", "flux_wb")
            i_max = _get(table_values, "drive", "current_limit_a")
            if p_pairs is not None and flux is not None and i_max is not None:
                kwargs["torque_limit_n_m"] = 1.5 * p_pairs * flux * i_max
    kwargs.update(overrides)
    params = cls(**kwargs)
    return kind, params.to_array(), params.initial_state(), params
