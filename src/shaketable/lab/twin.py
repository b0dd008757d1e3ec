"""Run the twin's closed loop for the lab workflow, passing extra ``simulate()`` keywords through.

``simulate()`` is being extended (a ``twin`` choice "realistic"/"ideal", a ``plant_seed``); the
lab code must neither break before nor after. Extra keywords are therefore forwarded only when
``simulate``'s signature accepts them, and a keyword the runner does not know is an error naming
it, not a silent no-op -- except ``twin``, which today's runner has implicitly ("ideal").
"""

from __future__ import annotations

import inspect
from typing import Any

from shaketable.errors import ConfigError


def simulate_keywords() -> set[str]:
    """The keyword parameters the runner's ``simulate`` accepts."""
    from shaketable.sim.runner import simulate

    return set(inspect.signature(simulate).parameters)


def default_twin() -> str:
    """The twin ``simulate`` runs when no ``twin`` keyword is given."""
    from shaketable.sim.runner import simulate

    param = inspect.signature(simulate).parameters.get("twin")
    return "ideal" if param is None else str(param.default)


def twin_options(twin: str | None = None, **extra: Any) -> dict[str, Any]:
    """The keywords to pass on: ``twin`` only if the runner knows it, others checked."""
    known = simulate_keywords()
    out: dict[str, Any] = {}
    if twin is not None:
        if "twin" in known:
            out["twin"] = twin
        elif twin != "ideal":
            # Today's runner has one twin, the ideal one; asking for another must not pass
            # silently as if it had been honoured.
            raise ConfigError(f"--twin {twin!r}: this version's runner has only the ideal "
                              "twin; give --twin ideal or leave the option out")
    for key, value in extra.items():
        if value is None:
            continue
        if key not in known:
            raise ConfigError(f"{key} = {value!r}: this version's simulate() has no such "
                              f"option; valid ones: {', '.join(sorted(known))}")
        out[key] = value
    return out


def run_reference(reference: Any, cfg: Any, *, controller: str = "pid",
                  estimator: str = "none", structure: bool = False, seed: int = 0,
                  options: dict[str, Any] | None = None, meta: dict[str, Any] | None = None
                  ) -> Any:
    """One closed-loop run of ``reference`` (x_m, v_m_s, a_m_s2 at 1 kHz); a RunResult."""
    from shaketable.sim.runner import simulate

    return simulate(reference, cfg, controller=controller, estimator=estimator,
                    structure=structure, seed=seed, meta=meta, **(options or {}))
