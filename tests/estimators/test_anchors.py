"""The anchors: the paper's adaptive law as written, Sage-Husa, VB-AKF (estimators/anchors.py),
against a plain Kalman filter (FilterPy's functional predict / update as the oracle) and a
NumPy transcription of Huang et al.'s Table I; NEES / NIS consistency on a linear case."""

import math

import numpy as np
import pytest
from est_sim import make_scenario, run_filter
from filterpy.kalman import predict as kf_predict
from filterpy.kalman import update as kf_update
from test_linear_and_filterpy import _linear_matrices

from shaketable.errors import ConfigError
from shaketable.estimators import (
    EstimatorModelParams,
    RobustParams,
    SageHusaParams,
    VBParams,
    default_q,
    default_r,
    make_estimator,
)
from shaketable.estimators import layout as lo
from shaketable.estimators.fault_detection import FaultDetectionParams
from shaketable.metrics.consistency import chi2_mean_band, consistency_stats, run_consistency
from shaketable.sim.loop import NEES_DOF, nees_known_states
from shaketable.sim.twin import N_TRUTH, TR

LINEAR = EstimatorModelParams(dq_cross_coupling=False)  # Ld = Lq and no p w L i: linear
R_TRUE = default_r()
# sensor noise dominates each channel's innovation: R identifiable (docs/estimation.md)
Q_WELL = np.array([1e-6, 1e-7, 1e-6, 1e-14, 1e-7])
PLAIN = {"robust": RobustParams(gate_nis=0.0), "detection": FaultDetectionParams(enabled=False)}
L_M = LINEAR.m_per_rad


@pytest.fixture(scope="module")
def linear_short():
    return make_scenario(LINEAR, default_q(), R_TRUE, 1500, seed=11, cam_lag=0)


@pytest.fixture(scope="module")
def linear_long():
    return make_scenario(LINEAR, Q_WELL, R_TRUE, 30000, seed=2)


def _plain_kf(sc, q, r, x0, P0):
    """The Kalman filter on the exact linear model, FilterPy's predict / update per step."""
    Phi, Gam, H = _linear_matrices(LINEAR)
    x, P = x0.copy(), P0.copy()
    xs, Ps = [], []
    for k in range(len(sc.U)):
        x, P = kf_predict(x, P, Phi, np.diag(q), sc.U[k], Gam)
        sel = np.flatnonzero(sc.MASK[k] > 0.5)
        if sel.size:
            x, P = kf_update(x, P, sc.Y[k, sel], np.diag(r[sel]), H[sel])
        xs.append(x.copy())
        Ps.append(P.copy())
    return np.array(xs), np.array(Ps)


def _scaled_close(run, xs, Ps, atol_x, atol_p, msg):
    scale_x = np.abs(xs).max(axis=0) + 1e-12
    np.testing.assert_allclose(run.X / scale_x, xs / scale_x, atol=atol_x, err_msg=msg)
    d = np.sqrt(np.einsum("kii->ki", Ps))
    np.testing.assert_allclose(run.P / (d[:, :, None] * d[:, None, :]),
                               Ps / (d[:, :, None] * d[:, None, :]), atol=atol_p, err_msg=msg)


# ---- adaptation off: the anchors are the plain filters ---------------------------------------


@pytest.mark.slow
def test_sage_husa_without_adaptation_is_the_ekf_bit_for_bit(linear_short):
    sc = linear_short
    q, r = default_q(), default_r()
    ekf = run_filter(make_estimator("ekf", LINEAR, q, r, **PLAIN), sc)
    off = SageHusaParams(adapt_r=False, adapt_q=False)
    sh = run_filter(make_estimator("sage-husa", LINEAR, q, r, sage_husa=off, **PLAIN), sc)
    np.testing.assert_array_equal(sh.X, ekf.X)
    np.testing.assert_array_equal(sh.P, ekf.P)


@pytest.mark.parametrize("iterations", [1, 10])
@pytest.mark.slow
def test_vb_with_exact_priors_is_the_kalman_filter(linear_short, iterations):
    """tau -> inf (P_{k|k-1} known), u0 -> inf and rho = 1 (R known): Huang's VB is the KF."""
    sc = linear_short
    q, r = default_q(), default_r()
    exact = VBParams(iterations=iterations, tau=1e12, rho=1.0, u0=1e12)
    est = make_estimator("vb-akf", LINEAR, q, r, vb=exact, **PLAIN)
    xs, Ps = _plain_kf(sc, q, r, est.x.copy(), est.P.copy())
    run = run_filter(est, sc)
    _scaled_close(run, xs, Ps, 1e-7, 1e-6, "vb-akf exact priors")


def _vb_reference(sc, q, r0, x0, P0, vb: VBParams):
    """Huang et al. 2018, Table I, on the linear model, R diagonal (one IW per channel, m = 1),
    each channel's R prior advanced on its own samples (as the kernel)."""
    Phi, Gam, H = _linear_matrices(LINEAR)
    x, P = x0.copy(), P0.copy()
    u = np.full(3, vb.u0)
    U = (vb.u0 - 2.0) * r0.copy()
    xs, Rs = [], []
    for k in range(len(sc.U)):
        xp = Phi @ x + Gam @ sc.U[k]
        Pp = Phi @ P @ Phi.T + np.diag(q)
        sel = np.flatnonzero(sc.MASK[k] > 0.5)
        x, P = xp, Pp
        if sel.size:
            Hs, y = H[sel], sc.Y[k, sel]
            u_pred = vb.rho * (u[sel] - 2.0) + 2.0
            U_pred = vb.rho * U[sel]
            for _ in range(vb.iterations):
                d = x - xp
                Pt = (P + np.outer(d, d) + vb.tau * Pp) / (vb.tau + 1.0)
                res = y - Hs @ x
                B = res**2 + np.einsum("ai,ij,aj->a", Hs, P, Hs)
                Rt = (B + U_pred) / (u_pred - 1.0)
                S = Hs @ Pt @ Hs.T + np.diag(Rt)
                K = Pt @ Hs.T @ np.linalg.inv(S)
                x = xp + K @ (y - Hs @ xp)
                IKH = np.eye(5) - K @ Hs
                P = IKH @ Pt @ IKH.T + K @ np.diag(Rt) @ K.T
            u[sel] = u_pred + 1.0
            U[sel] = U_pred + B
        xs.append(x.copy())
        Rs.append(U / (u - 2.0))
    return np.array(xs), np.array(Rs)


@pytest.mark.slow
def test_vb_matches_a_transcription_of_huang_table_1(linear_short):
    """The paper's N = 10, tau = 3, rho = 1 - exp(-4), from R ten times too large."""
    sc = linear_short
    q, r0 = default_q(), 10.0 * default_r()
    vb = VBParams()
    est = make_estimator("vb-akf", LINEAR, q, r0, **PLAIN)
    xs, Rs = _vb_reference(sc, q, r0, est.x.copy(), est.P.copy(), vb)
    run = run_filter(est, sc)
    scale_x = np.abs(xs).max(axis=0) + 1e-12
    np.testing.assert_allclose(run.X / scale_x, xs / scale_x, atol=1e-7)
    np.testing.assert_allclose(run.R, Rs, rtol=1e-6)


def test_anchor_parameters_are_checked():
    with pytest.raises(ConfigError, match="forgetting"):
        SageHusaParams(forgetting=1.0)
    with pytest.raises(ConfigError, match="iterations"):
        VBParams(iterations=0)
    with pytest.raises(ConfigError, match="rho"):
        VBParams(rho=1.5)
    with pytest.raises(ConfigError, match="u0"):
        VBParams(u0=2.0)


# ---- adaptation on --------------------------------------------------------------------------


def test_sage_husa_r_converges_to_the_true_r(linear_long):
    """From R ten times too large, true Q: each channel's R over the last 10 s within
    [0.85, 1.18] x the truth (its sampling spread with b = 0.98 is about 5 % there)."""
    sc = linear_long
    run = run_filter(make_estimator("sage-husa", LINEAR, Q_WELL, 10.0 * R_TRUE), sc)
    ratio = run.R[-10000:].mean(axis=0) / R_TRUE
    assert np.all((ratio > 0.85) & (ratio < 1.18)), ratio
    assert run.repairs == 0


def _rmse_um(run, sc, state):
    return L_M * math.sqrt(np.mean((run.X[2000:, state] - sc.X[2000:, state]) ** 2)) * 1e6


@pytest.mark.slow
def test_vb_akf_beats_a_kalman_filter_with_a_ten_times_wrong_r(linear_long):
    sc = linear_long
    kf_true = run_filter(make_estimator("ekf", LINEAR, Q_WELL, R_TRUE), sc)
    kf_wrong = run_filter(make_estimator("ekf", LINEAR, Q_WELL, 10.0 * R_TRUE), sc)
    vb = run_filter(make_estimator("vb-akf", LINEAR, Q_WELL, 10.0 * R_TRUE), sc)
    x_true, x_wrong, x_vb = (_rmse_um(r, sc, 3) for r in (kf_true, kf_wrong, vb))
    assert x_vb < 0.85 * x_wrong, (x_vb, x_wrong)
    assert x_vb < 1.1 * x_true, (x_vb, x_true)  # close to the KF that knows R
    assert _rmse_um(vb, sc, 2) < 0.95 * _rmse_um(kf_wrong, sc, 2)
    ratio = vb.R[-10000:].mean(axis=0) / R_TRUE
    assert np.all((ratio > 0.7) & (ratio < 1.4)), ratio


@pytest.mark.parametrize("name", ["aekf-paper", "aukf-paper"])
def test_paper_law_runs_and_is_not_the_stabilised_law(name, linear_long):
    """The paper's law as written (eqs. 44-45, 60-63) runs to the end with finite estimates; it
    does not settle: lambda and mu integrate the raw gradient, so R and Q are driven onto the
    wide floors / ceilings again and again (counted), where the stabilised law ends near the
    truth. Deterministic (seeded), so the documented behaviour is checked, not sampled."""
    sc = linear_long
    paper = make_estimator(name, LINEAR, Q_WELL / 10, 10.0 * R_TRUE)
    run = run_filter(paper, sc)
    stab = run_filter(make_estimator(name.split("-")[0], LINEAR, Q_WELL / 10, 10.0 * R_TRUE), sc)
    assert np.all(np.isfinite(run.X)) and np.all(np.isfinite(run.R))
    assert paper.diagnostics()["paper_law_clips"] > 1000
    err_paper = np.abs(np.log(run.R[-5000:].mean(axis=0) / R_TRUE))
    err_stab = np.abs(np.log(stab.R[-5000:].mean(axis=0) / R_TRUE))
    assert err_paper.max() > 2.0 * err_stab.max(), (err_paper, err_stab)
    assert _rmse_um(run, sc, 2) > _rmse_um(stab, sc, 2)


# ---- NEES / NIS ----------------------------------------------------------------------------


def test_nees_of_the_log_is_the_full_formula():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((5, 5))
    P = A @ A.T + 0.1 * np.eye(5)
    x = rng.standard_normal(5)
    truth = np.zeros(N_TRUTH)
    truth[[TR.ID, TR.IQ, TR.V, TR.X]] = rng.standard_normal(4)
    T = np.diag([1.0, 1.0, L_M, L_M])
    e = T @ x[:4] - truth[[TR.ID, TR.IQ, TR.V, TR.X]]
    want = e @ np.linalg.solve(T @ P[:4, :4] @ T, e)
    w = np.zeros((6, 4))
    assert nees_known_states(truth, x, P, L_M, w) == pytest.approx(want, rel=1e-9)
    assert math.isnan(nees_known_states(truth, x, -P, L_M, w))


def test_chi_square_band_of_the_mean():
    lo_, hi = chi2_mean_band(4, 100)
    assert lo_ < 4.0 < hi and hi - lo_ < 1.2
    s = consistency_stats(np.random.default_rng(1).chisquare(4, 100000), 4)
    assert s["inside_band_pct"] == pytest.approx(95.0, abs=0.5)


@pytest.mark.parametrize("name", ["ekf", "ukf"])
def test_average_nees_inside_the_95_band_with_true_q_and_r(name):
    """Linear-Gaussian case, the filters' own model with the true Q and R: the mean NEES of
    the four states the log uses (id, iq, l w, l theta; 100 ms apart) and each channel's mean
    NIS fall inside their 95 % chi-square bands. A filter with a wrong covariance fails."""
    sc = make_scenario(LINEAR, default_q(), R_TRUE, 30000, seed=4)
    signals = _consistency_signals(make_estimator(name, LINEAR, default_q(), R_TRUE), sc)
    out = run_consistency(signals, NEES_DOF, skip=2000)
    assert out["nees_mean_lo95"] < out["nees_mean"] < out["nees_mean_hi95"], out
    for c in range(3):
        assert out["nis_mean_lo95"][c] < out["nis_mean"][c] < out["nis_mean_hi95"][c], (c, out)
    # and the test can fail: the same filter told R / 10 and Q / 10 is overconfident
    bad = _consistency_signals(make_estimator(name, LINEAR, default_q() / 10, R_TRUE / 10), sc)
    assert run_consistency(bad, NEES_DOF, skip=2000)["nees_mean"] > out["nees_mean_hi95"]


def _consistency_signals(est, sc):
    run = run_filter(est, sc)
    truth = np.zeros(N_TRUTH)
    nees = np.empty(len(sc.U))
    w = np.zeros((6, 4))
    for k in range(len(sc.U)):
        truth[TR.ID], truth[TR.IQ] = sc.X[k, 0], sc.X[k, 1]
        truth[TR.V], truth[TR.X] = L_M * sc.X[k, 2], L_M * sc.X[k, 3]
        nees[k] = nees_known_states(truth, run.X[k], run.P[k], L_M, w)
    nis = np.where(run.USED > 0.5, run.E**2 / run.S, np.nan)
    return {"nees": nees, "nis_enc": nis[:, 0], "nis_cam": nis[:, 1], "nis_acc": nis[:, 2]}


def test_layout_has_room_for_the_anchors():
    assert lo.A_VB_UU + 3 <= lo.A_SB_CONSEC < lo.N_AUX
    assert lo.P_VB_RHO < lo.P_SB_ON < lo.N_P


@pytest.mark.parametrize("name", ["sage-husa", "vb-akf", "aekf-paper"])
def test_a_channel_without_a_fresh_sample_is_neither_fused_nor_adapted(name, linear_short):
    """Camera flagged present but NaN (a lost frame): skipped and counted, its R untouched,
    while the encoder's and the accelerometer's R move."""
    sc = linear_short
    Y = sc.Y.copy()
    Y[:, 1] = np.nan
    MASK = sc.MASK.copy()
    MASK[::33, 1] = 1.0  # flagged at the camera's rate
    r0 = 10.0 * R_TRUE
    est = make_estimator(name, LINEAR, Q_WELL, r0)
    run = run_filter(est, sc, Y=Y, MASK=MASK)
    assert np.all(np.isfinite(run.X))
    assert est.diagnostics()["nan_skips"] == int(MASK[:, 1].sum())
    assert np.all(run.USED[:, 1] == 0.0)
    assert np.all(run.R[:, 1] == r0[1])
    assert run.R[-1, 0] != r0[0] and run.R[-1, 2] != r0[2]
