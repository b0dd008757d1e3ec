"""Index layout of the flat float64 arrays the estimator kernels share with the runner.

``p`` (parameters, read-only in the kernel) and ``aux`` (further mutable filter state) are
flat arrays so that ``estimate_step`` compiles once and runs inside the runner's Numba loop.
The factory (:mod:`shaketable.estimators.factory`) fills them; nothing else should need these
indices except diagnostics and tests.
"""

from __future__ import annotations

N_X = 5  # states [id A, iq A, w rad/s, theta rad, T_load N m]
N_Y = 3  # channels [x_encoder m, x_camera m, a_accel m/s^2]
N_U = 3  # inputs [vd_avg V, vq_avg V, iq_ref A]
N_SIGMA = 2 * N_X + 1  # sigma points of the UKF (eq. 38)

CH_ENCODER, CH_CAMERA, CH_ACCEL = 0, 1, 2
# The shaft encoder's l theta: a standby for the linear encoder, fused in its place only while
# that one is isolated or missing (estimators/standby.py). Not a detected channel: y, mask and
# age carry N_YS entries where the caller provides it, N_Y otherwise (no standby then).
CH_SHAFT = 3
N_YS = 4

# ---- p: the model (filled from EstimatorModelParams) ---------------------------------------
P_R_OHM = 0
P_LD_H = 1
P_LQ_H = 2
P_POLES = 3
P_FLUX_WB = 4
P_J_KG_M2 = 5  # reflected inertia on the motor shaft
P_BETA_N_M_S = 6  # viscous damping
P_L_M_PER_RAD = 7  # screw lead / (2 pi): table position per shaft angle
P_DT_S = 8  # control / estimator period
P_COUPLING = 9  # 1.0: dq cross-coupling p w L i on (the real model); 0.0: off (linear tests)
# ---- p: the UKF (eq. 37) ---------------------------------------------------------------------
P_UKF_ALPHA = 10
P_UKF_BETA = 11
P_UKF_KAPPA = 12
# ---- p: the adaptive law (eqs. 41-63) ----------------------------------------------------------
P_ETA_R = 13
P_ETA_Q = 14
P_WIN = 15  # 3 entries: window length M of each channel, in samples of that channel
P_R_MIN = 18  # 3 entries: floor of each r_m
P_R_MAX = 21  # 3 entries: ceiling of each r_m
P_Q_MIN = 24  # 5 entries: floor of each q_n
P_Q_MAX = 29  # 5 entries: ceiling of each q_n
P_ADAPT_R = 34  # 1.0: adapt R
P_ADAPT_Q = 35  # 1.0: adapt Q
P_MAX_LOG_STEP = 36  # bound on |ln(r_new / r_old)| (and q) per adaptation step
# ---- p: robustness --------------------------------------------------------------------------
P_GATE = 37  # innovation gate on e_i^2 / S_ii (chi-square, 1 dof); 0.0 disables gating
P_GATE_RELEASE = 38  # after this many consecutive rejections of a channel, accept again
P_JITTER_REL = 39  # first jitter of a covariance repair, relative to the largest diagonal
# ---- p: fault detection and isolation (estimators/fault_detection.py) ------------------------
P_FD_ON = 40  # 1.0: detection on
P_FD_WIN = 41  # 3 entries: window of normalised innovations per channel, in its samples
P_FD_THR = 44  # 3 entries: chi-square threshold on the window's sum of e^2 / S
P_FD_STUCK_N = 47  # 3 entries: identical samples in a row that may mean a frozen channel
P_FD_STUCK_MOVE = 50  # 3 entries: predicted change over them that makes it a frozen channel
P_FD_RECOVER_N = 53  # 3 entries: consistent samples in a row before a channel is taken back
P_FD_BASE_ALPHA = 56  # 3 entries: per-sample weight of the baseline's exponential average
P_FD_RATIO = 59  # the window's mean e^2 must exceed this times the baseline
P_FD_INFLATE = 60  # 5 entries: variances added to P's diagonal when a channel is isolated
# ---- p: the anchors (docs/estimation.md, "Anchors"; estimators/anchors.py) ---------------------
P_ADAPT_LAW = 65  # 0.0: the stabilised law (adaptive.adapt); 1.0: the paper's law as written
P_SH_B = 66  # Sage-Husa forgetting factor b (0 < b < 1)
P_SH_ADAPT_R = 67  # 1.0: Sage-Husa estimates R
P_SH_ADAPT_Q = 68  # 1.0: Sage-Husa estimates Q
P_VB_N = 69  # VB-AKF: fixed-point iterations per step (Huang et al. 2018, N)
P_VB_TAU = 70  # VB-AKF: tau, confidence of the nominal predicted covariance
P_VB_RHO = 71  # VB-AKF: rho, forgetting of R's inverse-Wishart parameters
# ---- p: the shaft encoder standing in for the linear encoder (estimators/standby.py)
P_SB_ON = 72  # 1.0: the standby is fused while the linear encoder is isolated or missing
P_SB_R = 73  # its variance as a measurement of the stage position, m^2
P_PAIR_THR = 74  # |linear - shaft| beyond this, one of the two encoders has failed (m)
P_PAIR_MARGIN = 75  # the camera decides which when it sides with one by this much (m)
P_PAIR_N = 76  # samples in a row beyond the threshold before the camera is asked
N_P = 77

# ---- aux: counters and diagnostics -------------------------------------------------------------
A_STEP = 0  # number of steps run
A_REPAIRS = 1  # total covariance repairs
A_NAN_SKIPS = 2  # measurements flagged present but NaN / inf (skipped)
A_GATE_REJECTS = 3  # measurements rejected by the innovation gate
A_STALE_SKIPS = 4  # delayed measurements older than the history buffer (skipped)
A_ADAPT_STEPS = 5  # adaptation steps made (all channels)
A_CONSEC_REJ = 6  # 3 entries: consecutive gate rejections per channel
A_LAST_E = 9  # 3 entries: innovation e_i of the last step (eq. 41), NaN if channel unused
A_LAST_S = 12  # 3 entries: predicted innovation variance S_ii of the last step
A_LAST_USED = 15  # 3 entries: 1.0 if channel i was used in the last update
A_WIN_COUNT = 18  # 3 entries: samples in each channel's window
A_WIN_HEAD = 21  # 3 entries: next write position in each channel's window
A_WIN_SUM = 24  # 3 entries: running sum of e^2 in each channel's window
A_C_HAT = 27  # 3 entries: windowed innovation variance C_hat_ii (eq. 42)
A_HIST_HEAD = 30  # next write position of the history ring buffer
A_HIST_COUNT = 31  # entries in the history ring buffer
A_LAST_U = 32  # 3 entries: last finite input (used when u is not finite)
A_HAVE_U = 35  # 1.0 once a finite input was seen
A_FAILED_STEPS = 36  # steps whose result was not finite and were rolled back
A_HIST = 40  # history: N_HIST rows of [l theta_hat m, a_hat m/s^2] after each update
N_HIST = 256  # 256 ms of history at 1 kHz: covers the camera latency (~60 ms) with margin
W_MAX = 1024  # largest adaptation window per channel
A_WIN = A_HIST + 2 * N_HIST  # windows: N_Y rows of W_MAX innovations squared
# ---- aux: fault detection, 3 entries each (one per channel) ------------------------------------
A_FD = A_WIN + N_Y * W_MAX
A_FD_FAILED = A_FD  # 1.0 while the channel is isolated
A_FD_GOOD = A_FD + 3  # consistent samples in a row while isolated
A_FD_SAME = A_FD + 6  # identical samples in a row
A_FD_LASTY = A_FD + 9  # the last sample
A_FD_REF0 = A_FD + 12  # the predicted measurement when the run of identical samples began
A_FD_SUM = A_FD + 15  # sum of the window's e^2 / S
A_FD_COUNT = A_FD + 18  # entries in the window
A_FD_HEAD = A_FD + 21  # next write position
A_FD_DETECTIONS = A_FD + 24  # times the channel was declared failed
A_FD_BASE = A_FD + 27  # the channel's usual e^2 (slow average while healthy)
A_FD_E2SUM = A_FD + 30  # sum of the window's e^2
A_FD_NEW = A_FD + 33  # 1.0: a channel was isolated at this step (the filter inflates P)
A_FD_BASEW = A_FD + 34  # 3 entries: the baseline average's total weight (bias correction)
A_FD_RATIO = A_FD + 37  # 3 entries: the window's mean e^2 over the baseline, last sample
FD_WMAX = 128  # longest detection window
A_FD_WIN = A_FD + 40  # N_Y rows of FD_WMAX normalised innovations e^2 / S
A_FD_E2WIN = A_FD_WIN + N_Y * FD_WMAX  # N_Y rows of FD_WMAX innovations squared
# ---- aux: the paper's law as written (eqs. 44-45, 60-63): persistent lambda, mu and r_{k-1}
A_PL_LAM_R = A_FD_E2WIN + N_Y * FD_WMAX  # 3 entries: lambda_r
A_PL_MU_R = A_PL_LAM_R + 3  # 3 entries: mu_r
A_PL_R_PREV = A_PL_MU_R + 3  # 3 entries: r_{k-1}
A_PL_LAM_Q = A_PL_R_PREV + 3  # 5 entries: lambda_q
A_PL_MU_Q = A_PL_LAM_Q + 5  # 5 entries: mu_q
A_PL_Q_PREV = A_PL_MU_Q + 5  # 5 entries: q_{k-2}
A_PL_CLIPS = A_PL_Q_PREV + 5  # adaptation steps that hit a floor or a ceiling
# ---- aux: Sage-Husa (samples seen per channel, steps seen for Q) and VB-AKF (per channel
# inverse-Wishart dof u and scale U of R, Huang et al. 2018)
A_SH_K = A_PL_CLIPS + 1  # 3 entries
A_SH_KQ = A_SH_K + 3
A_SH_FALLBACK = A_SH_KQ + 1  # innovation-based estimates not positive: the residual form used
A_VB_U = A_SH_FALLBACK + 1  # 3 entries: u_{k-1|k-1}
A_VB_UU = A_VB_U + 3  # 3 entries: U_{k-1|k-1}
# ---- aux: the standby
A_SB_CONSEC = A_VB_UU + 3  # consecutive gate rejections of the standby
A_SB_STEPS = A_SB_CONSEC + 1  # steps at which the standby was fused
A_SB_BAD = A_SB_STEPS + 1  # 1.0 while the encoder pair blames the shaft encoder
A_PAIR_N = A_SB_BAD + 1  # samples in a row with |linear - shaft| beyond the threshold
A_PAIR_ECAM = A_PAIR_N + 1  # the camera's last innovation against the estimate
A_PAIR_ECAM_K = A_PAIR_ECAM + 1  # the step it was formed at
A_PAIR_AGREE = A_PAIR_ECAM_K + 1  # 1.0: the two encoders agree at this step
N_AUX = A_PAIR_AGREE + 1
