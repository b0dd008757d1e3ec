"""Build an estimator kernel: its kind and the flat arrays the runner passes to
:func:`shaketable.estimators.dispatch.estimate_step`, plus a Python ``step`` for library use.

>>> model = EstimatorModelParams.default()
>>> est = make_estimator("aukf", model, default_q(), default_r())
>>> fb = est.step(u=[0.0, 0.0, 0.0], y=[0.0, np.nan, 0.0], mask=[1, 0, 1], age=[0, 0, 0])
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from shaketable.choices import require_filter_input
from shaketable.errors import ConfigError
from shaketable.estimators import layout as lo
from shaketable.estimators.bundles import FilterArrays, Measurement
from shaketable.estimators.dispatch import KIND_OF, estimate_step
from shaketable.estimators.fault_detection import FaultDetectionParams, reset_detector
from shaketable.estimators.model import EstimatorModelParams
from shaketable.params import require_nonnegative, require_positive

__all__ = [
    "ESTIMATOR_KINDS",
    "AdaptiveParams",
    "EstimatorKernel",
    "RobustParams",
    "SageHusaParams",
    "UKFParams",
    "VBParams",
    "default_p0",
    "default_q",
    "default_r",
    "make_estimator",
    "make_estimator_from_config",
]

ESTIMATOR_KINDS = KIND_OF  # the kind of each estimator name
PAPER_LAW = ("aekf-paper", "aukf-paper")


@dataclasses.dataclass(frozen=True)
class UKFParams:
    """Scaled sigma points (eq. 37). alpha = 1, kappa = 0 give W0m = 0 and spread sqrt(5):
    no negative weight (a tiny alpha makes W0 about -1/alpha^2 and P lose definiteness)."""

    alpha: float = 1.0
    beta: float = 2.0
    kappa: float = 0.0

    def __post_init__(self) -> None:
        require_positive("ukf.alpha", self.alpha)
        require_nonnegative("ukf.beta", self.beta)
        if not math.isfinite(self.kappa):
            raise ConfigError(f"ukf.kappa = {self.kappa!r}: expected a finite number")
        if self.alpha**2 * (lo.N_X + self.kappa) <= 0.0:
            raise ConfigError(
                f"ukf alpha = {self.alpha!r}, kappa = {self.kappa!r}: alpha^2 (L + kappa) must "
                f"be > 0 (L = {lo.N_X}); raise kappa"
            )


@dataclasses.dataclass(frozen=True)
class AdaptiveParams:
    """The steepest-descent adaptation of R and Q (eqs. 41-63), docs/estimation.md.

    Windows are in samples of each channel (encoder and accelerometer 1 kHz, camera 30 /s).
    Floors and ceilings are relative to the initial r0, q0.
    """

    eta_r: float = 0.1  # the paper's suggestion
    eta_q: float = 0.1
    window_encoder: int = 200
    window_camera: int = 60
    window_accel: int = 200
    adapt_r: bool = True
    adapt_q: bool = True
    max_log_step: float = 0.05
    r_floor_rel: float = 1e-4
    r_ceiling_rel: float = 1e4
    q_floor_rel: float = 1e-4
    q_ceiling_rel: float = 1e4

    def __post_init__(self) -> None:
        require_positive("adaptive.eta_r", self.eta_r)
        require_positive("adaptive.eta_q", self.eta_q)
        for name in ("window_encoder", "window_camera", "window_accel"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= lo.W_MAX:
                raise ConfigError(
                    f"adaptive.{name} = {v!r}: expected an integer in [1, {lo.W_MAX}]; "
                    "fix the value"
                )
        require_positive("adaptive.max_log_step", self.max_log_step)
        for name in ("r_floor_rel", "q_floor_rel"):
            require_positive(f"adaptive.{name}", getattr(self, name))
        for name in ("r_ceiling_rel", "q_ceiling_rel"):
            require_positive(f"adaptive.{name}", getattr(self, name))
        if self.r_floor_rel > 1.0 or self.q_floor_rel > 1.0:
            raise ConfigError("adaptive floors are relative to r0/q0: expected <= 1; fix them")
        if self.r_ceiling_rel < 1.0 or self.q_ceiling_rel < 1.0:
            raise ConfigError(
                "adaptive ceilings are relative to r0/q0: expected >= 1; fix them"
            )


@dataclasses.dataclass(frozen=True)
class SageHusaParams:
    """Sage-Husa adaptation (anchors.py): forgetting factor b in (0, 1); the weight of the
    newest sample tends to 1 - b (b = 0.98: a memory of about 50 samples of each channel, 50 ms
    of the 1 kHz channels, 1.7 s of the camera). Q is not estimated by default: with R
    and Q both free the innovations cannot tell them apart (docs/estimation.md,
    "Identifiability") and the Q recursion is the one known to diverge."""

    forgetting: float = 0.98
    adapt_r: bool = True
    adapt_q: bool = False

    def __post_init__(self) -> None:
        if not (isinstance(self.forgetting, (int, float)) and 0.0 < self.forgetting < 1.0):
            raise ConfigError(f"sage_husa.forgetting = {self.forgetting!r}: expected a number "
                              "in (0, 1), e.g. 0.98")


@dataclasses.dataclass(frozen=True)
class VBParams:
    """VB-AKF (Huang et al., IEEE TAC 2018; anchors.py): N fixed-point iterations, tau the
    confidence in the nominal predicted covariance, rho the forgetting of R's inverse-Wishart
    parameters, u0 R's initial degrees of freedom (m + 2 = 3: E[R] = R0, the paper's
    choice). The paper's values: N = 10, tau = 3, rho = 1 - exp(-4)."""

    iterations: int = 10
    tau: float = 3.0
    rho: float = 1.0 - math.exp(-4.0)
    u0: float = 3.0

    def __post_init__(self) -> None:
        if isinstance(self.iterations, bool) or not isinstance(self.iterations, int) \
                or self.iterations < 1:
            raise ConfigError(f"vb.iterations = {self.iterations!r}: expected an integer >= 1")
        require_positive("vb.tau", self.tau)
        if not (isinstance(self.rho, (int, float)) and 0.0 < self.rho <= 1.0):
            raise ConfigError(f"vb.rho = {self.rho!r}: expected a number in (0, 1]")
        if not (isinstance(self.u0, (int, float)) and self.u0 > 2.0):
            raise ConfigError(f"vb.u0 = {self.u0!r}: expected a number > 2 (m + 1, m = 1)")


@dataclasses.dataclass(frozen=True)
class RobustParams:
    """Innovation gate and covariance repair.

    ``gate_nis``: a channel whose e^2 / S exceeds it is skipped at that step (0 disables);
    100 is 10 sigma, far outside what Gaussian noise gives, meant for glitches. After
    ``gate_release`` consecutive rejections the channel is accepted again (a filter whose
    covariance became too small must not lock a sensor out).
    """

    gate_nis: float = 100.0
    gate_release: int = 5
    jitter_rel: float = 1e-9

    def __post_init__(self) -> None:
        require_nonnegative("robust.gate_nis", self.gate_nis)
        if isinstance(self.gate_release, bool) or not isinstance(self.gate_release, int):
            raise ConfigError(
                f"robust.gate_release = {self.gate_release!r}: expected an integer >= 0"
            )
        if self.gate_release < 0:
            raise ConfigError(
                f"robust.gate_release = {self.gate_release!r}: expected an integer >= 0"
            )
        require_positive("robust.jitter_rel", self.jitter_rel)


# ---- defaults ---------------------------------------------------------------------------------


def default_r() -> np.ndarray:
    """The default sensors' noise variances [m^2, m^2, (m/s^2)^2], from their datasheet
    parameters (data/table.toml's defaults), by sensors/noise.py's variance formulas.

    Returns
    -------
    ndarray, shape (3,)
        [linear encoder m^2, camera m^2, accelerometer (m/s^2)^2].
    """
    from shaketable.sensors.accelerometer import AccelerometerParams
    from shaketable.sensors.camera import CameraParams
    from shaketable.sensors.encoder import LinearEncoderParams
    from shaketable.sensors.noise import measurement_variances

    return measurement_variances(LinearEncoderParams(), CameraParams(), AccelerometerParams())


def default_q() -> np.ndarray:
    """Per-step (1 ms) process noise variances of [id, iq, w, theta, T_load].

    Currents (0.01 A)^2: inverter dead time and voltage averaging error. Speed
    (1e-3 rad/s)^2 (3 um/s at the table) and angle (1e-7 rad)^2: unmodelled mechanics beyond
    the load torque. Load torque (0.01 N m)^2 per ms: the random walk must follow a friction
    reversal (about 0.05 N m within a few ms) and the specimen's base shear (about 0.8 N m at
    5 Hz for the 11.9 kg structure at 2 g, i.e. up to 0.025 N m per ms).

    Returns
    -------
    ndarray, shape (5,)
        [A^2, A^2, (rad/s)^2, rad^2, (N m)^2] per 1 ms step.
    """
    return np.array([1e-2**2, 1e-2**2, 1e-3**2, 1e-7**2, 1e-2**2])


def default_p0(model: EstimatorModelParams) -> np.ndarray:
    """Initial covariance: currents 0.5 A, speed 0.1 rad/s, position 1 mm, load 0.1 N m.

    Parameters
    ----------
    model : EstimatorModelParams
        The filters' model (its screw lead turns 1 mm at the table into the angle's std).

    Returns
    -------
    ndarray, shape (5, 5)
        Diagonal, the squares of those standard deviations.
    """
    return np.diag([0.5**2, 0.5**2, 0.1**2, (1e-3 / model.m_per_rad) ** 2, 0.1**2])


# ---- the kernel object ------------------------------------------------------------------------


class EstimatorKernel:
    """An estimator's kind and arrays (``p, x, P, Q, R, aux``, float64, mutated in place by
    :func:`estimate_step`), with a Python :meth:`step` and read-only accessors."""

    def __init__(
        self,
        name: str,
        kind: int,
        model: EstimatorModelParams,
        p: np.ndarray,
        x: np.ndarray,
        P: np.ndarray,
        Q: np.ndarray,
        R: np.ndarray,
        aux: np.ndarray,
    ) -> None:
        self.name = name
        self.kind = kind
        self.model = model
        self.p = p
        self.x = x
        self.P = P
        self.Q = Q
        self.R = R
        self.aux = aux
        self.fb = np.zeros(5)
        self._u = np.zeros(lo.N_U)
        self._y = np.zeros(lo.N_YS)
        self._mask = np.zeros(lo.N_YS)
        self._age = np.zeros(lo.N_YS)

    def arrays(self) -> FilterArrays:
        """Its arrays as :func:`estimate_step` takes them."""
        return FilterArrays(self.p, self.x, self.P, self.Q, self.R, self.aux)

    def step(self, u: Any, y: Any, mask: Any, age: Any = (0.0, 0.0, 0.0)) -> np.ndarray:
        """One control step: predict with u, update with the channels in mask. Returns a copy
        of fb = [x m, v m/s, a m/s^2, T_load N m, 1.0].

        y, mask, age: the three channels, or four with the shaft encoder's l theta (the
        standby for the linear encoder, estimators/standby.py)."""
        self._u[:] = u
        for dst, src in ((self._y, y), (self._mask, mask), (self._age, age)):
            a = np.asarray(src, dtype=np.float64).reshape(-1)
            if a.shape[0] not in (lo.N_Y, lo.N_YS):
                raise ConfigError(f"step: {a.shape[0]} channel values given; expected "
                                  f"{lo.N_Y} (or {lo.N_YS} with the shaft encoder)")
            dst[:] = 0.0
            dst[:a.shape[0]] = a
        estimate_step(self.kind, self.arrays(), self._u,
                      Measurement(self._y, self._mask, self._age), self.fb)
        return self.fb.copy()

    @property
    def q_adapted(self) -> np.ndarray:
        """Current (possibly adapted) process noise variances, a copy."""
        return self.Q.copy()

    @property
    def r_adapted(self) -> np.ndarray:
        """Current (possibly adapted) measurement noise variances, a copy."""
        return self.R.copy()

    @property
    def repairs(self) -> int:
        return int(self.aux[lo.A_REPAIRS])

    def diagnostics(self) -> dict[str, Any]:
        """Counters and the last step's per-channel innovation statistics."""
        a = self.aux
        return {
            "steps": int(a[lo.A_STEP]),
            "repairs": int(a[lo.A_REPAIRS]),
            "failed_steps": int(a[lo.A_FAILED_STEPS]),
            "nan_skips": int(a[lo.A_NAN_SKIPS]),
            "gate_rejects": int(a[lo.A_GATE_REJECTS]),
            "stale_skips": int(a[lo.A_STALE_SKIPS]),
            "adapt_steps": int(a[lo.A_ADAPT_STEPS]),
            "paper_law_clips": int(a[lo.A_PL_CLIPS]),
            "sage_husa_fallbacks": int(a[lo.A_SH_FALLBACK]),
            "standby_steps": int(a[lo.A_SB_STEPS]),
            "innovation": a[lo.A_LAST_E : lo.A_LAST_E + 3].copy(),
            "innovation_var": a[lo.A_LAST_S : lo.A_LAST_S + 3].copy(),
            "used": a[lo.A_LAST_USED : lo.A_LAST_USED + 3].copy(),
            "c_hat": a[lo.A_C_HAT : lo.A_C_HAT + 3].copy(),
            "isolated": a[lo.A_FD_FAILED : lo.A_FD_FAILED + 3].copy(),
            "detections": a[lo.A_FD_DETECTIONS : lo.A_FD_DETECTIONS + 3].copy(),
        }


def _vector(name: str, v: Any, n: int, positive: bool) -> np.ndarray:
    a = np.array(v, dtype=np.float64).reshape(-1)
    if a.shape != (n,):
        raise ConfigError(f"{name} has shape {a.shape}: expected ({n},); fix the value")
    if not np.all(np.isfinite(a)) or (positive and np.any(a <= 0)):
        raise ConfigError(
            f"{name} = {a.tolist()}: expected {n} finite values"
            + (" > 0" if positive else "") + "; fix the value"
        )
    return a


def make_estimator(
    name: str,
    model: EstimatorModelParams,
    q0: Any,
    r0: Any,
    x0: Any = None,
    P0: Any = None,
    ukf: UKFParams | None = None,
    adaptive: AdaptiveParams | None = None,
    robust: RobustParams | None = None,
    detection: FaultDetectionParams | None = None,
    camera_fps: float = 30.0,
    sage_husa: SageHusaParams | None = None,
    vb: VBParams | None = None,
    shaft_m_per_count: float | None = None,
) -> EstimatorKernel:
    """Build an estimator: ``name`` in {'none', 'ekf', 'ukf', 'aekf', 'aukf'} or one of the
    anchors {'aekf-paper', 'aukf-paper' (the paper's adaptive law as written), 'sage-husa',
    'vb-akf'} (docs/estimation.md, "Anchors").

    q0 (5,): per-step process noise variances of [id, iq, w, theta, T_load]; r0 (3,):
    measurement noise variances [encoder m^2, camera m^2, accel (m/s^2)^2]; both are the
    starting point of the adaptation for 'aekf'/'aukf' and fixed otherwise. x0 defaults to
    zeros (table at rest at theta = 0), P0 to :func:`default_p0`. ``shaft_m_per_count``, the
    shaft encoder's resolution at the table, turns on its standby for the linear encoder
    (estimators/standby.py; not for Sage-Husa and VB-AKF, which estimate R per channel).

    Parameters
    ----------
    name : str
        The estimator (:data:`ESTIMATOR_KINDS`).
    model : EstimatorModelParams
        The filters' model of the table (what the lab believes, not the plant's truth).
    q0, r0 : array_like
        The process noise variances (5,) and the measurement noise variances (3,) above.
    x0, P0 : array_like, optional
        The initial state (5,) and covariance (5, 5).
    ukf : UKFParams, optional
        The sigma points of the UKF family.
    adaptive : AdaptiveParams, optional
        The adaptation of R and Q ('aekf', 'aukf' and the paper's law).
    robust : RobustParams, optional
        The innovation gate and the covariance repair.
    detection : FaultDetectionParams, optional
        The channels' fault detection.
    camera_fps : float
        The camera's frame rate (the adaptation's window of the camera channel).
    sage_husa, vb : SageHusaParams, VBParams, optional
        The anchors' settings.
    shaft_m_per_count : float, optional
        As above.

    Returns
    -------
    EstimatorKernel
        Its kind and arrays, with a Python :meth:`~EstimatorKernel.step`.

    Raises
    ------
    ConfigError
        An unknown ``name``, a ``model`` of another type, or a ``P0`` of the wrong shape or
        not positive definite.
    """
    if name not in ESTIMATOR_KINDS:
        raise ConfigError(
            f"estimator {name!r} is unknown; expected one of {', '.join(ESTIMATOR_KINDS)}"
        )
    if not isinstance(model, EstimatorModelParams):
        raise ConfigError(f"model = {model!r}: expected an EstimatorModelParams")
    ukf = ukf or UKFParams()
    adaptive = adaptive or AdaptiveParams()
    robust = robust or RobustParams()
    require_filter_input(name, model.input)
    q = _vector("q0", q0, lo.N_X, True)
    if model.input == "current":
        # id, iq are inputs held at the measured current (model.hold_currents), whose own
        # variance stands in for their process noise: nothing of it to add or to adapt.
        q[:2] = 0.0
    r = _vector("r0", r0, lo.N_Y, True)
    x = np.zeros(lo.N_X) if x0 is None else _vector("x0", x0, lo.N_X, False)
    if P0 is None:
        P = default_p0(model)
    else:
        P = np.array(P0, dtype=np.float64)
        if P.shape == (lo.N_X,):
            P = np.diag(P)
        if P.shape != (lo.N_X, lo.N_X) or not np.all(np.isfinite(P)):
            raise ConfigError(f"P0 has shape {P.shape}: expected finite (5, 5) or (5,)")
        P = 0.5 * (P + P.T)
        try:
            np.linalg.cholesky(P)
        except np.linalg.LinAlgError:
            raise ConfigError("P0 is not positive definite; fix the value") from None
    p = model.to_array()
    p[lo.P_UKF_ALPHA] = ukf.alpha
    p[lo.P_UKF_BETA] = ukf.beta
    p[lo.P_UKF_KAPPA] = ukf.kappa
    p[lo.P_ETA_R] = adaptive.eta_r
    p[lo.P_ETA_Q] = adaptive.eta_q
    p[lo.P_WIN + 0] = adaptive.window_encoder
    p[lo.P_WIN + 1] = adaptive.window_camera
    p[lo.P_WIN + 2] = adaptive.window_accel
    p[lo.P_R_MIN : lo.P_R_MIN + 3] = r * adaptive.r_floor_rel
    p[lo.P_R_MAX : lo.P_R_MAX + 3] = r * adaptive.r_ceiling_rel
    p[lo.P_Q_MIN : lo.P_Q_MIN + 5] = q * adaptive.q_floor_rel
    p[lo.P_Q_MAX : lo.P_Q_MAX + 5] = q * adaptive.q_ceiling_rel
    p[lo.P_ADAPT_R] = 1.0 if adaptive.adapt_r else 0.0
    p[lo.P_ADAPT_Q] = 1.0 if adaptive.adapt_q else 0.0
    p[lo.P_MAX_LOG_STEP] = adaptive.max_log_step
    p[lo.P_GATE] = robust.gate_nis
    p[lo.P_GATE_RELEASE] = float(robust.gate_release)
    p[lo.P_JITTER_REL] = robust.jitter_rel
    rate = 1.0 / model.dt_s
    standby = None if name in ("sage-husa", "vb-akf") else shaft_m_per_count
    (detection or FaultDetectionParams()).fill(p, (rate, camera_fps, rate),
                                               np.diag(default_p0(model)), standby)
    # the anchors
    sh = sage_husa or SageHusaParams()
    vbp = vb or VBParams()
    p[lo.P_ADAPT_LAW] = 1.0 if name in PAPER_LAW else 0.0
    p[lo.P_SH_B] = sh.forgetting
    p[lo.P_SH_ADAPT_R] = 1.0 if sh.adapt_r else 0.0
    p[lo.P_SH_ADAPT_Q] = 1.0 if sh.adapt_q else 0.0
    p[lo.P_VB_N] = float(vbp.iterations)
    p[lo.P_VB_TAU] = vbp.tau
    p[lo.P_VB_RHO] = vbp.rho
    aux = np.zeros(lo.N_AUX)
    reset_detector(aux)
    # paper's law: lambda = 1, mu = 0 (r_k = r_{k-1} until the first step), r_{k-1} = r0
    aux[lo.A_PL_LAM_R : lo.A_PL_LAM_R + 3] = 1.0
    aux[lo.A_PL_R_PREV : lo.A_PL_R_PREV + 3] = r
    aux[lo.A_PL_LAM_Q : lo.A_PL_LAM_Q + 5] = 1.0
    aux[lo.A_PL_Q_PREV : lo.A_PL_Q_PREV + 5] = q
    # VB: IW(R; u0, U0) with E[R] = U0 / (u0 - 2) = r0
    aux[lo.A_VB_U : lo.A_VB_U + 3] = vbp.u0
    aux[lo.A_VB_UU : lo.A_VB_UU + 3] = (vbp.u0 - 2.0) * r
    return EstimatorKernel(name, ESTIMATOR_KINDS[name], model, p, x, P, q.copy(), r.copy(), aux)


def make_estimator_from_config(name: str, cfg: Any, r0: Any = None, q0: Any = None,
                               **settings: Any) -> EstimatorKernel:
    """The runner's estimator, built from the configuration's nominal model (``cfg.model``, the
    [model] section: what the lab believes), never from the plant's truth. r0 (default: the
    sensors' datasheet variances) and q0 (default :func:`default_q`) as given; ``settings`` go
    to :func:`make_estimator`.

    Parameters
    ----------
    name : str
        The estimator (:data:`ESTIMATOR_KINDS`).
    cfg : TwinConfig
        The configuration (duck-typed here): its [model], sensor, estimator and fault
        detection sections.
    r0, q0 : array_like, optional
        The noise variances; default :func:`default_r` and :func:`default_q`.
    **settings
        Passed to :func:`make_estimator`.

    Returns
    -------
    EstimatorKernel
        As :func:`make_estimator`.
    """
    model = cfg.model
    if not isinstance(model, EstimatorModelParams):
        raise ConfigError(f"cfg.model = {model!r}: expected the [model] section's parameters")
    if r0 is None:
        from shaketable.sensors.noise import measurement_variances

        r0 = measurement_variances(cfg.linear_encoder, cfg.camera, cfg.accelerometer)
    settings.setdefault("detection", getattr(cfg, "fault_detection", None))
    settings.setdefault("camera_fps", float(cfg.camera.fps))
    settings.setdefault("shaft_m_per_count",
                        model.m_per_rad * float(cfg.shaft_encoder.resolution_rad))
    return make_estimator(name, model, default_q() if q0 is None else q0, r0, **settings)
