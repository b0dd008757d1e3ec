"""Layout of the flat float64 arrays the estimator kernels share with the runner, declared once.

The state ``x`` (``STATE``: ``X_ID`` ... ``X_T_LOAD``, also the order of P's rows), the input
``u`` (``INPUT``: ``U_VD``, ``U_VQ``, ``U_IQ_MEAS``) and the channels of ``y``, ``mask`` and
``age`` (``CHANNELS``: ``CH_ENCODER`` ... ``CH_SHAFT``); ``p`` (parameters, read-only in the
kernel) and ``aux`` (further mutable filter state) are flat arrays so that ``estimate_step``
compiles once and runs inside the runner's Numba loop. Each is a
:class:`~shaketable.slots.Layout` of named slots; the index constants the kernels read
(``X_W``, ``P_R_OHM``, ``A_FD_FAILED``, ...) and the lengths ``N_X``, ``N_P`` and ``N_AUX`` are
derived from it.
The factory (:mod:`shaketable.estimators.factory`) fills the arrays; nothing else should need
these indices except diagnostics and tests.
"""

from __future__ import annotations

from shaketable.slots import Layout, Slot

# The state x (eq. 22), its covariance P's rows and columns in the same order.
STATE = Layout("X_", [
    Slot("X_ID", 1, "A", "d current"),
    Slot("X_IQ", 1, "A", "q current"),
    Slot("X_W", 1, "rad/s", "motor shaft speed"),
    Slot("X_THETA", 1, "rad", "motor shaft angle"),
    Slot("X_T_LOAD", 1, "N m", "load torque on the motor shaft"),
])
# The input u held over a step: the drive's monitors of the last control period.
INPUT = Layout("U_", [
    Slot("U_VD", 1, "V", "average applied d voltage"),
    Slot("U_VQ", 1, "V", "average applied q voltage"),
    Slot("U_IQ_MEAS", 1, "A", "the drive's measured q current"),
])
# The channels: y, mask and age, and the rows of H and R. The shaft encoder's l theta is a
# standby for the linear encoder, fused in its place only while that one is isolated or missing
# (estimators/standby.py). Not a detected channel: y, mask and age carry N_YS entries where the
# caller provides it, N_Y otherwise (no standby then).
CHANNELS = Layout("CH_", [
    Slot("CH_ENCODER", 1, "m", "the linear encoder's table position"),
    Slot("CH_CAMERA", 1, "m", "the camera's table position (delayed)"),
    Slot("CH_ACCEL", 1, "m/s^2", "the accelerometer's table acceleration"),
    Slot("CH_SHAFT", 1, "m", "the shaft encoder's l theta (the standby)"),
])
N_X = STATE.n
N_U = INPUT.n
N_YS = CHANNELS.n
N_Y = CHANNELS.offset["CH_SHAFT"]  # the detected channels
N_SIGMA = 2 * N_X + 1  # sigma points of the UKF (eq. 38)

N_HIST = 256  # 256 ms of history at 1 kHz: covers the camera latency (~60 ms) with margin
W_MAX = 1024  # largest adaptation window per channel
FD_WMAX = 128  # longest detection window

PARAMS = Layout("P_", [
    # the model (filled from EstimatorModelParams)
    Slot("P_R_OHM", 1, "ohm", "stator resistance"),
    Slot("P_LD_H", 1, "H", "d-axis inductance"),
    Slot("P_LQ_H", 1, "H", "q-axis inductance"),
    Slot("P_POLES", 1, "", "pole pairs"),
    Slot("P_FLUX_WB", 1, "Wb", "permanent-magnet flux linkage"),
    Slot("P_J_KG_M2", 1, "kg m^2", "reflected inertia on the motor shaft"),
    Slot("P_BETA_N_M_S", 1, "N m s", "viscous damping"),
    Slot("P_L_M_PER_RAD", 1, "m/rad", "screw lead / (2 pi): table position per shaft angle"),
    Slot("P_DT_S", 1, "s", "control / estimator period"),
    Slot("P_COUPLING", 1, "", "dq cross-coupling p w L i on (the real model) or off (linear "
         "tests)", "flag"),
    Slot("P_INPUT_CURRENT", 1, "", "the model's input is the measured q current (id, iq held "
         "at the drive's id* = 0 and iq_meas), not the applied dq voltages", "flag"),
    Slot("P_CURRENT_VAR_A2", 1, "A^2", "variance of the measured current as the held id, iq "
         "(current input only)"),
    # the UKF (eq. 37)
    Slot("P_UKF_ALPHA", 1, "", "sigma-point spread alpha"),
    Slot("P_UKF_BETA", 1, "", "prior-distribution weight beta"),
    Slot("P_UKF_KAPPA", 1, "", "secondary scaling kappa"),
    # the adaptive law (eqs. 41-63)
    Slot("P_ETA_R", 1, "", "adaptation gain of R"),
    Slot("P_ETA_Q", 1, "", "adaptation gain of Q"),
    Slot("P_WIN", N_Y, "samples", "window length M of each channel, in its samples", "count"),
    Slot("P_R_MIN", N_Y, "", "floor of each r_m"),
    Slot("P_R_MAX", N_Y, "", "ceiling of each r_m"),
    Slot("P_Q_MIN", N_X, "", "floor of each q_n"),
    Slot("P_Q_MAX", N_X, "", "ceiling of each q_n"),
    Slot("P_ADAPT_R", 1, "", "adapt R", "flag"),
    Slot("P_ADAPT_Q", 1, "", "adapt Q", "flag"),
    Slot("P_MAX_LOG_STEP", 1, "", "bound on |ln(r_new / r_old)| (and q) per adaptation step"),
    # robustness
    Slot("P_GATE", 1, "", "innovation gate on e_i^2 / S_ii (chi-square, 1 dof); 0 disables"),
    Slot("P_GATE_RELEASE", 1, "samples", "after this many consecutive rejections of a channel, "
         "accept again", "count"),
    Slot("P_JITTER_REL", 1, "", "first jitter of a covariance repair, relative to the largest "
         "diagonal"),
    # fault detection and isolation (estimators/fault_detection.py)
    Slot("P_FD_ON", 1, "", "detection on", "flag"),
    Slot("P_FD_WIN", N_Y, "samples", "window of normalised innovations per channel", "count"),
    Slot("P_FD_THR", N_Y, "", "chi-square threshold on the window's sum of e^2 / S"),
    Slot("P_FD_STUCK_N", N_Y, "samples", "identical samples in a row that may mean a frozen "
         "channel", "count"),
    Slot("P_FD_STUCK_MOVE", N_Y, "", "predicted change over them that makes it a frozen "
         "channel (the channel's unit)"),
    Slot("P_FD_RECOVER_N", N_Y, "samples", "consistent samples in a row before a channel is "
         "taken back", "count"),
    Slot("P_FD_BASE_ALPHA", N_Y, "", "per-sample weight of the baseline's exponential average"),
    Slot("P_FD_RATIO", 1, "", "the window's mean e^2 must exceed this times the baseline"),
    Slot("P_FD_INFLATE", N_X, "", "variances added to P's diagonal when a channel is isolated"),
    # the anchors (docs/estimation.md, "Anchors"; estimators/anchors.py)
    Slot("P_ADAPT_LAW", 1, "", "0: the stabilised law (adaptive.adapt); 1: the paper's law as "
         "written", "flag"),
    Slot("P_SH_B", 1, "", "Sage-Husa forgetting factor b (0 < b < 1)"),
    Slot("P_SH_ADAPT_R", 1, "", "Sage-Husa estimates R", "flag"),
    Slot("P_SH_ADAPT_Q", 1, "", "Sage-Husa estimates Q", "flag"),
    Slot("P_VB_N", 1, "", "VB-AKF: fixed-point iterations per step (Huang et al. 2018, N)",
         "count"),
    Slot("P_VB_TAU", 1, "", "VB-AKF: tau, confidence of the nominal predicted covariance"),
    Slot("P_VB_RHO", 1, "", "VB-AKF: rho, forgetting of R's inverse-Wishart parameters"),
    # the shaft encoder standing in for the linear encoder (estimators/standby.py)
    Slot("P_SB_ON", 1, "", "the standby is fused while the linear encoder is isolated or "
         "missing", "flag"),
    Slot("P_SB_R", 1, "m^2", "its variance as a measurement of the stage position"),
    Slot("P_PAIR_THR", 1, "m", "|linear - shaft| beyond this, one of the two encoders has failed"),
    Slot("P_PAIR_MARGIN", 1, "m", "the camera decides which when it sides with one by this much"),
    Slot("P_PAIR_N", 1, "samples", "samples in a row beyond the threshold before the camera is "
         "asked", "count"),
])

AUX = Layout("A_", [
    # counters and diagnostics
    Slot("A_STEP", 1, "", "steps run", "count"),
    Slot("A_REPAIRS", 1, "", "total covariance repairs", "count"),
    Slot("A_NAN_SKIPS", 1, "", "measurements flagged present but NaN / inf (skipped)", "count"),
    Slot("A_GATE_REJECTS", 1, "", "measurements rejected by the innovation gate", "count"),
    Slot("A_STALE_SKIPS", 1, "", "delayed measurements older than the history buffer "
         "(skipped)", "count"),
    Slot("A_ADAPT_STEPS", 1, "", "adaptation steps made (all channels)", "count"),
    Slot("A_CONSEC_REJ", N_Y, "", "consecutive gate rejections per channel", "count"),
    Slot("A_LAST_E", N_Y, "", "innovation e_i of the last step (eq. 41), NaN if unused"),
    Slot("A_LAST_S", N_Y, "", "predicted innovation variance S_ii of the last step"),
    Slot("A_LAST_USED", N_Y, "", "channel i was used in the last update", "flag"),
    Slot("A_WIN_COUNT", N_Y, "", "samples in each channel's window", "count"),
    Slot("A_WIN_HEAD", N_Y, "", "next write position in each channel's window", "index"),
    Slot("A_WIN_SUM", N_Y, "", "running sum of e^2 in each channel's window"),
    Slot("A_C_HAT", N_Y, "", "windowed innovation variance C_hat_ii (eq. 42)"),
    Slot("A_HIST_HEAD", 1, "", "next write position of the history ring buffer", "index"),
    Slot("A_HIST_COUNT", 1, "", "entries in the history ring buffer", "count"),
    Slot("A_LAST_U", N_U, "", "last finite input (used when u is not finite)"),
    Slot("A_HAVE_U", 1, "", "a finite input was seen", "flag"),
    Slot("A_FAILED_STEPS", 1, "", "steps whose result was not finite and were rolled back",
         "count"),
    Slot("A_HIST", 2 * N_HIST, "", "history: N_HIST rows of [l theta_hat m, a_hat m/s^2] "
         "after each update"),
    Slot("A_WIN", N_Y * W_MAX, "", "adaptation windows: N_Y rows of W_MAX innovations squared"),
    # fault detection, one entry per channel (reset together: A_FD_FAILED .. A_FD_WIN)
    Slot("A_FD_FAILED", N_Y, "", "the channel is isolated", "flag"),
    Slot("A_FD_GOOD", N_Y, "", "consistent samples in a row while isolated", "count"),
    Slot("A_FD_SAME", N_Y, "", "identical samples in a row", "count"),
    Slot("A_FD_LASTY", N_Y, "", "the last sample"),
    Slot("A_FD_REF0", N_Y, "", "the predicted measurement when the run of identical samples "
         "began"),
    Slot("A_FD_SUM", N_Y, "", "sum of the window's e^2 / S"),
    Slot("A_FD_COUNT", N_Y, "", "entries in the window", "count"),
    Slot("A_FD_HEAD", N_Y, "", "next write position", "index"),
    Slot("A_FD_DETECTIONS", N_Y, "", "times the channel was declared failed", "count"),
    Slot("A_FD_BASE", N_Y, "", "the channel's usual e^2 (slow average while healthy)"),
    Slot("A_FD_E2SUM", N_Y, "", "sum of the window's e^2"),
    Slot("A_FD_NEW", 1, "", "a channel was isolated at this step (the filter inflates P)",
         "flag"),
    Slot("A_FD_BASEW", N_Y, "", "the baseline average's total weight (bias correction)"),
    Slot("A_FD_RATIO", N_Y, "", "the window's mean e^2 over the baseline, last sample"),
    Slot("A_FD_WIN", N_Y * FD_WMAX, "", "N_Y rows of FD_WMAX normalised innovations e^2 / S"),
    Slot("A_FD_E2WIN", N_Y * FD_WMAX, "", "N_Y rows of FD_WMAX innovations squared"),
    # the paper's law as written (eqs. 44-45, 60-63): persistent lambda, mu and r_{k-1}
    Slot("A_PL_LAM_R", N_Y, "", "lambda_r"),
    Slot("A_PL_MU_R", N_Y, "", "mu_r"),
    Slot("A_PL_R_PREV", N_Y, "", "r_{k-1}"),
    Slot("A_PL_LAM_Q", N_X, "", "lambda_q"),
    Slot("A_PL_MU_Q", N_X, "", "mu_q"),
    Slot("A_PL_Q_PREV", N_X, "", "q_{k-2}"),
    Slot("A_PL_CLIPS", 1, "", "adaptation steps that hit a floor or a ceiling", "count"),
    # Sage-Husa (samples seen per channel, steps seen for Q) and VB-AKF (per channel
    # inverse-Wishart dof u and scale U of R, Huang et al. 2018)
    Slot("A_SH_K", N_Y, "", "Sage-Husa: samples seen per channel", "count"),
    Slot("A_SH_KQ", 1, "", "Sage-Husa: steps seen for Q", "count"),
    Slot("A_SH_FALLBACK", 1, "", "innovation-based estimates not positive: the residual form "
         "used", "count"),
    Slot("A_VB_U", N_Y, "", "VB-AKF: u_{k-1|k-1}"),
    Slot("A_VB_UU", N_Y, "", "VB-AKF: U_{k-1|k-1}"),
    # the standby
    Slot("A_SB_CONSEC", 1, "", "consecutive gate rejections of the standby", "count"),
    Slot("A_SB_STEPS", 1, "", "steps at which the standby was fused", "count"),
    Slot("A_SB_BAD", 1, "", "the encoder pair blames the shaft encoder", "flag"),
    Slot("A_PAIR_N", 1, "", "samples in a row with |linear - shaft| beyond the threshold",
         "count"),
    Slot("A_PAIR_CAM_LIN", 1, "m", "the camera's last position minus the linear encoder's "
         "at the instant the frame describes"),
    Slot("A_PAIR_CAM_SHAFT", 1, "m", "the same against the shaft encoder's l theta"),
    Slot("A_PAIR_ECAM_K", 1, "", "the step the camera's sample arrived at", "count"),
    Slot("A_PAIR_RING_HEAD", 1, "", "next write position of the encoder pair's ring", "index"),
    Slot("A_PAIR_RING_COUNT", 1, "", "entries in the encoder pair's ring", "count"),
    Slot("A_PAIR_RING", 2 * N_HIST, "m", "N_HIST rows of [linear, shaft l theta] readings, "
         "one a step (NaN where absent)"),
    Slot("A_PAIR_AGREE", 1, "", "the two encoders agree at this step", "flag"),
])

for _layout in (STATE, INPUT, CHANNELS, PARAMS, AUX):
    globals().update(_layout.constants())
del _layout
N_P = PARAMS.n
N_AUX = AUX.n
A_FD = AUX.offset["A_FD_FAILED"]  # the fault detector's block, reset as one
