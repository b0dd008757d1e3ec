"""shaketable: digital twin, sensor fusion and fuzzy sliding-mode control of shaking tables.

Implements and extends Rajabi Namini, Havangi and Abolmasoumi, "Controlling and Estimating the
Speed of Shaking Table by Fusing Camera, Encoder and Accelerometer using AUKF and Fuzzy Sliding
Mode Controller". SI units inside; conversions only at the edges (records in g, plots in mm).

The run from Python::

    from shaketable import load_config, prepare_reference, simulate

    cfg = load_config()                          # or load_config("my_table.toml")
    prepared = prepare_reference("kobe", cfg, duration_s=20)
    result = simulate(prepared.reference, cfg, controller="fsmc", estimator="aukf", seed=0)
    result["x_m"], result.meta["safety_stop"]

The names below are imported when first used, so ``import shaketable`` loads no kernel.
"""

from __future__ import annotations

from shaketable._lazy import lazy_getattr

__version__ = "0.1.0"

# name -> the module that defines it
_PUBLIC = {
    "load_config": "shaketable.sim.config",
    "TwinConfig": "shaketable.sim.config",
    "prepare_reference": "shaketable.sim.reference",
    "PreparedReference": "shaketable.sim.reference",
    "simulate": "shaketable.sim.runner",
    "RunResult": "shaketable.sim.result",
}

__all__ = ["PreparedReference", "RunResult", "TwinConfig", "__version__", "load_config",
           "prepare_reference", "simulate"]


__getattr__ = lazy_getattr("shaketable", _PUBLIC)


def __dir__() -> list[str]:
    return sorted(__all__)
