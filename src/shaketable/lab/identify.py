"""An identification run: random excitation under the table's own controller, H1 and coherence.

The excitation (lab.excitation) is played as the reference triple on the twin with the chosen
controller and estimator; the response from drive (the reference) to the achieved acceleration
and to the achieved displacement is estimated by H1 (lab.frf) over the steady part of the run
(the ramps excluded). The usable band is where the acceleration coherence stays above the
threshold; the first resonances are the peaks of |H_aa| inside it. For PID and TVC with raw
feedback the effective inertia is also fitted: the linearised closed loop (lab.linear_model)
with J free is matched to the measured H_aa over the usable band (least squares on log H);
that J is the identified value ``[tvc] inertia_kg_m2`` the TVC can use.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from shaketable.lab.excitation import Excitation, check_envelope, make_excitation
from shaketable.lab.frf import FRF, h1_estimate, resonances, usable_band
from shaketable.lab.player import TwinPlayer

DEFAULT_BAND_HZ = (0.5, 100.0)  # well above the records' 25 Hz low-pass and the loop's dynamics
DEFAULT_RMS_M_S2 = 1.0  # the realistic twin: coherence >= 0.88 across the band (0.5: 0.67)
DEFAULT_DURATION_S = 60.0
DEFAULT_COHERENCE = 0.8


@dataclass
class Identification:
    frf_a: FRF  # drive acceleration -> achieved acceleration
    frf_x: FRF  # drive displacement -> achieved displacement
    excitation: Excitation
    usable_band_hz: tuple[float, float] | None
    resonances_hz: list[float]
    antiresonances_hz: list[float]
    coherence_threshold: float
    run: dict[str, Any] = field(default_factory=dict)  # controller, estimator, structure, seed
    velocity_rms_m_s: float = float("nan")
    inertia_fit_kg_m2: float | None = None
    paths: dict[str, str] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        return {
            "resonances_hz": self.resonances_hz,
            "antiresonances_hz": self.antiresonances_hz,
            "usable_band_hz": list(self.usable_band_hz) if self.usable_band_hz else None,
            "coherence_threshold": self.coherence_threshold,
            "excitation": {"signal": self.excitation.kind,
                           "band_hz": list(self.excitation.band_hz),
                           "rms_m_s2": self.excitation.rms_m_s2,
                           "duration_s": float(self.excitation.t_s[-1])},
            "n_averages": self.frf_a.n_averages,
            "resolution_hz": float(self.frf_a.f_hz[1]),
            "velocity_rms_m_s": self.velocity_rms_m_s,
            "inertia_fit_kg_m2": self.inertia_fit_kg_m2,
            **self.run,
            **self.paths,
        }


def fit_inertia(frf: FRF, band_hz: tuple[float, float], cfg: Any, controller: str,
                structure: bool, velocity_rms_m_s: float, threshold: float) -> float | None:
    """J (kg m^2) of the linearised loop that best matches H_aa where coherence >= threshold."""
    if controller not in ("pid", "tvc"):
        return None
    from scipy.optimize import minimize_scalar

    from shaketable.lab.linear_model import closed_loop_response

    sel = ((frf.f_hz >= band_hz[0]) & (frf.f_hz <= band_hz[1]) & (frf.coherence >= threshold))
    if np.count_nonzero(sel) < 5:
        return None
    f, h = frf.f_hz[sel], frf.h[sel]
    j0 = cfg.table.reflected_inertia_kg_m2

    def cost(log_ratio: float) -> float:
        _, model = closed_loop_response(controller, cfg, f, structure=structure,
                                        velocity_rms_m_s=velocity_rms_m_s,
                                        inertia_kg_m2=j0 * math.exp(log_ratio))
        return float(np.sum(np.abs(np.log(h / model)) ** 2))

    res = minimize_scalar(cost, bounds=(math.log(0.3), math.log(3.0)), method="bounded")
    return float(j0 * math.exp(res.x))


def identify(cfg: Any, *, controller: str = "pid", estimator: str = "none",
             structure: bool = False, seed: int = 0, signal: str = "white",
             band_hz: tuple[float, float] = DEFAULT_BAND_HZ, rms_m_s2: float = DEFAULT_RMS_M_S2,
             duration_s: float = DEFAULT_DURATION_S,
             coherence_threshold: float = DEFAULT_COHERENCE, nperseg: int = 4096,
             options: dict[str, Any] | None = None, player: Any = None) -> Identification:
    """Play the excitation, estimate H_aa, H_xx and their coherence, find band and peaks.

    ``player``: where it is played (lab.player; default the twin with ``options``)."""
    exc = make_excitation(signal, band_hz=band_hz, rms_m_s2=rms_m_s2, duration_s=duration_s,
                          seed=seed)
    check_envelope(exc, cfg, structure)
    if player is None:
        player = TwinPlayer(cfg, controller=controller, estimator=estimator,
                            structure=structure, options=options)
    result = player.play(exc, seed, meta={"motion": exc.name})
    if result.meta.get("safety_stop") or result.steps < exc.t_s.size:
        from shaketable.errors import LimitError

        raise LimitError(f"identification run stopped: {result.meta.get('safety_stop')}; lower "
                         "--rms or narrow --band")
    sl = exc.steady
    frf_a = replace(h1_estimate(result["a_ref_m_s2"][sl], result["a_m_s2"][sl], exc.dt_s,
                                nperseg), excited_hz=exc.band_hz)
    frf_x = replace(h1_estimate(result["x_ref_m"][sl], result["x_m"][sl], exc.dt_s, nperseg),
                    excited_hz=exc.band_hz)
    band = usable_band(frf_a, coherence_threshold, band_hz)
    sigma_v = float(np.std(result["v_m_s"][sl]))
    inv = FRF(frf_a.f_hz, np.where(frf_a.h != 0, 1.0 / np.where(frf_a.h != 0, frf_a.h, 1), 0),
              frf_a.coherence, frf_a.n_averages, exc.band_hz)
    ident = Identification(
        frf_a, frf_x, exc, band, resonances(frf_a, band_hz), resonances(inv, band_hz),
        coherence_threshold,
        run={"controller": controller, "estimator": estimator, "structure": structure,
             "seed": seed, **{k: v for k, v in (options or {}).items()
                               if isinstance(v, str | int | float | bool)},
             **{k: v for k, v in player.where.items() if v is not None}},
        velocity_rms_m_s=sigma_v,
    )
    if band is not None and estimator == "none":
        ident.inertia_fit_kg_m2 = fit_inertia(frf_a, band, cfg, controller, structure, sigma_v,
                                              coherence_threshold)
    return ident


def save_identification(ident: Identification, out_dir: Path, plot: bool = True,
                        named_as: Path | None = None) -> dict[str, str]:
    """frf.h5 (complex H as re/im), frf.csv, frf.png, identify.json, tvc.toml (if J fitted).

    ``named_as``: the folder the paths in the summary name, when ``out_dir`` is a temporary
    one moved there afterwards (output/folders.py)."""
    import h5py

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {"frf_h5": str(out_dir / "frf.h5"), "frf_csv": str(out_dir / "frf.csv")}
    a, x = ident.frf_a, ident.frf_x
    with h5py.File(paths["frf_h5"], "w") as h5:
        h5.create_dataset("f_hz", data=a.f_hz).attrs["unit"] = "Hz"
        for name, frf in (("aa", a), ("xx", x)):
            h5.create_dataset(f"h_{name}_re", data=frf.h.real)
            h5.create_dataset(f"h_{name}_im", data=frf.h.imag)
            h5.create_dataset(f"coherence_{name}", data=frf.coherence)
        h5.attrs["format"] = "shaketable-frf"
        h5.attrs["version"] = 1
        h5.attrs["n_averages"] = a.n_averages
        h5.attrs["excited_lo_hz"], h5.attrs["excited_hi_hz"] = ident.excitation.band_hz
        h5.attrs["summary_json"] = json.dumps(_json_safe(ident.summary()))
    header = ("f_hz,mag_aa,phase_aa_deg,coherence_aa,mag_xx,phase_xx_deg,coherence_xx")
    table = np.column_stack([a.f_hz, np.abs(a.h), a.phase_deg, a.coherence, np.abs(x.h),
                             x.phase_deg, x.coherence])
    np.savetxt(paths["frf_csv"], table, delimiter=",", header=header, comments="",
               fmt="%.8g")
    if ident.inertia_fit_kg_m2 is not None:
        paths["tvc_toml"] = str(out_dir / "tvc.toml")
        Path(paths["tvc_toml"]).write_text(
            "# Identified by `shaketable identify`: the effective inertia that matches the\n"
            "# measured closed-loop response (docs/workflow.md). Use with --config.\n"
            f"[tvc]\ninertia_kg_m2 = {ident.inertia_fit_kg_m2!r}\n")
    if plot:
        from shaketable.lab.plots import frf_figure

        paths["frf_png"] = str(out_dir / "frf.png")
        frf_figure(ident, Path(paths["frf_png"]))
    paths["identify_json"] = str(out_dir / "identify.json")
    written = Path(paths["identify_json"])
    if named_as is not None:
        paths = {k: str(Path(named_as) / Path(v).name) for k, v in paths.items()}
    ident.paths = paths
    written.write_text(json.dumps(_json_safe(ident.summary()), indent=2) + "\n")
    return paths


def load_frf(path: Path) -> FRF:
    """The drive-to-acceleration response saved by :func:`save_identification`."""
    import h5py

    from shaketable.errors import ConfigError

    try:
        with h5py.File(path, "r") as h5:
            if h5.attrs.get("format") != "shaketable-frf":
                raise ConfigError(f"--frf {path}: not a response saved by `shaketable identify`"
                                  "; give its frf.h5")
            return FRF(h5["f_hz"][()], h5["h_aa_re"][()] + 1j * h5["h_aa_im"][()],
                       h5["coherence_aa"][()], int(h5.attrs["n_averages"]),
                       (float(h5.attrs["excited_lo_hz"]), float(h5.attrs["excited_hi_hz"])))
    except OSError as exc:
        raise ConfigError(f"--frf {path}: cannot be read as HDF5 ({exc}); give the frf.h5 "
                          "that `shaketable identify` wrote") from None


def _json_safe(obj: Any) -> Any:
    from shaketable.output.files import json_safe

    return json_safe(obj)
