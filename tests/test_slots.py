"""The declared layouts: every entry owned by exactly one slot, the lengths the kernels and the
factories use, flags and counts holding what they say, and the log's signals derived from the
same declaration."""

from __future__ import annotations

import numpy as np
import pytest

from shaketable.controllers.fsmc import FSMC_PARAMS, FSMC_STATE, FSMCParams
from shaketable.controllers.pid import PID_PARAMS, PID_STATE, PIDParams
from shaketable.controllers.reversal import REVERSAL_PARAMS, REVERSAL_STATE, ReversalParams
from shaketable.controllers.sliding_mode import SMC_PARAMS, SMC_STATE, SMCParams
from shaketable.controllers.tvc import TVC_PARAMS, TVC_STATE, TVCParams
from shaketable.estimators import anchors, common, ekf, ukf
from shaketable.estimators import layout as lo
from shaketable.feedback import FB, FEEDBACK, REFERENCE, RF
from shaketable.observers.disturbance import DOB_PARAMS, DOB_STATE
from shaketable.plants import compliant, table
from shaketable.rig import client, tap
from shaketable.sensors.accelerometer import ACCEL_PARAMS, AP
from shaketable.sim import controller_step as cstep
from shaketable.sim import datagram, faults, loop, safety, timing, twin
from shaketable.slots import Layout, Slot, codes

LAYOUTS = {
    "estimator p": lo.PARAMS, "estimator aux": lo.AUX, "timing row": timing.INPUT_ROW,
    "pid p": PID_PARAMS, "pid s": PID_STATE, "smc p": SMC_PARAMS, "smc s": SMC_STATE,
    "fsmc p": FSMC_PARAMS, "fsmc s": FSMC_STATE, "tvc p": TVC_PARAMS, "tvc s": TVC_STATE,
    "dob p": DOB_PARAMS, "dob s": DOB_STATE, "reversal p": REVERSAL_PARAMS,
    "reversal s": REVERSAL_STATE,
    "controller cp": cstep.CONSTANTS, "controller cs": cstep.MEMORY, "log": loop.LOG,
    "plant p": table.PLANT_PARAMS, "plant x": table.PLANT_STATE,
    "compliant p": compliant.COMPLIANT_PARAMS, "compliant x": compliant.COMPLIANT_STATE,
    "rig rs": twin.RIG_STATE, "rig sp": twin.SENSOR_CONSTANTS, "rig truth": twin.TRUTH,
    "accelerometer p": ACCEL_PARAMS, "fault row": faults.FAULT_ROW,
    "fault memory": faults.FAULT_MEMORY, "safety th": safety.THRESHOLDS,
    "safety st": safety.SAFETY_MEMORY, "tap header": tap.TAP_HEADER, "tap row": tap.TAP_ROW,
    "feedback": FEEDBACK, "reference": REFERENCE, "estimator x": lo.STATE,
    "estimator u": lo.INPUT, "estimator channels": lo.CHANNELS,
    "sample u4": client.SAMPLE_U4, "sample i4": client.SAMPLE_I4, "sample f8": client.SAMPLE_F8,
    "command u4": client.COMMAND_U4, "command f8": client.COMMAND_F8,
    "sample": datagram.SAMPLE, "command": datagram.COMMAND,
    "update work": common.UPDATE_WORK, "ekf work": ekf.EKF_WORK, "ekf vectors": ekf.EKF_VECTORS,
    "ukf work": ukf.UKF_WORK, "ukf vectors": ukf.UKF_VECTORS,
    "sage-husa work": anchors.SAGE_HUSA_WORK, "vb work": anchors.VB_WORK,
    "vb vectors": anchors.VB_VECTORS, "nees work": cstep.NEES_WORK,
}


def test_the_filters_scratch_rows_fit_their_matrices() -> None:
    # a vector is a row of one scratch matrix: EKF 5 x 5, UKF N_SIGMA x N_X
    assert ekf.EKF_VECTORS.n <= lo.N_X and anchors.VB_VECTORS.n <= lo.N_X
    assert ukf.UKF_VECTORS.n <= lo.N_SIGMA
    # the anchors continue the EKF's scratch, whose views ekf_predict_select fills
    assert anchors.SAGE_HUSA_WORK.start == anchors.VB_WORK.start == ekf.EKF_WORK.n
    assert cstep.NEES_WORK.slot("L").size == loop.NEES_DOF


@pytest.mark.parametrize("name", LAYOUTS)
def test_every_entry_has_exactly_one_slot(name: str) -> None:
    layout = LAYOUTS[name]
    owner = layout.owner()
    assert owner.shape == (layout.end,)
    assert (owner[layout.start:] >= 0).all()  # no gap
    sizes = np.bincount(owner[layout.start:], minlength=len(layout.slots))
    assert sizes.tolist() == [s.size for s in layout.slots]  # no overlap
    assert len(layout.entry_names()) == layout.n == sum(s.size for s in layout.slots)
    assert len(set(layout.entry_names())) == layout.n


def test_the_constants_are_the_declared_offsets() -> None:
    assert lo.PARAMS.n == lo.N_P and lo.AUX.n == lo.N_AUX
    assert lo.P_WIN + lo.N_Y == lo.P_R_MIN  # multi-entry slots are contiguous
    assert lo.A_FD_WIN - lo.A_FD == 40  # the detector's block, reset as one
    for layout in (lo.PARAMS, lo.AUX):
        for s in layout.slots:
            assert getattr(lo, s.name) == layout.offset[s.name]


def test_the_log_signals_come_from_the_declaration() -> None:
    assert loop.LOG.entry_names() == loop.SIGNALS
    assert loop.LOG.n == loop.N_SIGNALS
    assert loop.SIGNALS[loop.LG.R:loop.LG.R + 3] == ("r_enc", "r_cam", "r_acc")
    assert loop.S["iq_ref_a"] == loop.LG.IQ_REF_A
    assert loop.SIGNALS[loop.LG.ISOLATED_SHAFT] == "isolated_shaft"


@pytest.mark.parametrize(("params", "layout"), [
    (PIDParams(), PID_PARAMS), (SMCParams(), SMC_PARAMS), (FSMCParams(), FSMC_PARAMS),
    (TVCParams(), TVC_PARAMS), (PIDParams(feedforward=False), PID_PARAMS),
])
def test_controller_arrays_fill_their_layout(params, layout: Layout) -> None:
    p = params.to_array()
    assert p.shape == (layout.n,)
    assert params.initial_state().shape[0] in (PID_STATE.n, SMC_STATE.n, FSMC_STATE.n,
                                               TVC_STATE.n)
    _check_kinds(layout, p)


def _check_kinds(layout: Layout, a: np.ndarray) -> None:
    for s in layout.slots:
        v = a[layout.span(s.name)]
        assert np.isfinite(v).all(), s.name
        if s.kind == "flag":
            assert set(v.tolist()) <= {0.0, 1.0}, s.name
        elif s.kind in ("count", "index", "code"):
            assert (v == np.round(v)).all() and (v >= 0).all(), s.name


@pytest.mark.parametrize("name", ["aukf", "aekf-paper", "sage-husa", "vb-akf"])
def test_estimator_arrays_fill_their_layout(name: str) -> None:
    from shaketable.estimators.factory import default_q, make_estimator_from_config
    from shaketable.sim.config import load_config

    est = make_estimator_from_config(name, load_config(), r0=np.array([1e-12, 1e-8, 1e-3]),
                                     q0=default_q())
    assert est.p.shape == (lo.N_P,) and est.aux.shape == (lo.N_AUX,)
    _check_kinds(lo.PARAMS, est.p)
    assert est.p[lo.P_ADAPT_LAW] == (1.0 if name == "aekf-paper" else 0.0)


def test_the_controller_constants_land_in_their_slots() -> None:
    cp = cstep.controller_constants(1e-3, 5e-6, 2e-4, 0.003, 0.01, 80.0)
    assert cp.shape == (cstep.N_CP,)
    assert cp[cstep.CP.SHAFT_RAD] == 2e-4 and cp[cstep.CP.ACC_M_S2] == 0.01
    assert 0.0 < cp[cstep.CP.VFILT_ALPHA] < 1.0


def test_the_observer_and_the_reversal_land_in_the_controller_constants() -> None:
    from shaketable.observers.load_feedback import LF_DOB, LF_FILTER
    from shaketable.sim.config import load_config

    cfg = load_config()
    dob_p = cfg.disturbance_observer.to_array(cfg.model, 1e-3, cfg.drive.current_limit_a,
                                              cfg.drive.current_bandwidth_hz)
    rev = ReversalParams(coulomb_n_m=0.09, pulse_n_m=0.05)
    rev_p = rev.to_array(1e-3)
    assert dob_p.shape == (DOB_PARAMS.n,) and rev_p.shape == (REVERSAL_PARAMS.n,)
    _check_kinds(DOB_PARAMS, dob_p)
    _check_kinds(REVERSAL_PARAMS, rev_p)
    cp = cstep.controller_constants(1e-3, 5e-6, 2e-4, 0.003, 0.01, 80.0, load_feedback=LF_DOB,
                                    observer_p=dob_p, reversal_p=rev_p)
    assert cp[cstep.CP.LOAD_FEEDBACK] == LF_DOB and cp[cstep.CP.REV_ON] == 1.0
    assert (cp[cstep.CONSTANTS.span("DOB")] == dob_p).all()
    assert (cp[cstep.CONSTANTS.span("REV")] == rev_p).all()
    _check_kinds(cstep.CONSTANTS, cp)
    plain = cstep.controller_constants(1e-3, 5e-6, 2e-4, 0.003, 0.01, 80.0)
    assert plain[cstep.CP.LOAD_FEEDBACK] == LF_FILTER and plain[cstep.CP.REV_ON] == 0.0
    with pytest.raises(ValueError, match="observer's parameter array"):
        cstep.controller_constants(1e-3, 5e-6, 2e-4, 0.003, 0.01, 80.0, load_feedback=LF_DOB)


@pytest.mark.parametrize(("slots", "message"), [
    ([Slot("P_A"), Slot("P_A")], "declared twice"),
    ([Slot("P_A", 0)], "size 0"),
    ([Slot("Q_A")], "starting with 'P_'"),
    ([Slot("P_a")], "upper-case"),
    ([Slot("P_A", 1, kind="bool")], "kind 'bool'"),
    ([Slot("P_A", 2, parts=("a",))], "1 parts for size 2"),
])
def test_a_bad_declaration_is_refused(slots, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Layout("P_", slots)


def test_a_layout_can_continue_another() -> None:
    first = Layout("", [Slot("A", 3), Slot("B")])
    second = Layout("", [Slot("C", 2)], start=first.end)
    assert second.offset["C"] == 4 and second.end == 6 and second.n == 2
    assert (second.owner()[:4] == -1).all()
    assert second.index("Second").C == 4


@pytest.mark.parametrize("structure", [False, True])
def test_the_twins_parameter_arrays_fill_their_layouts(structure: bool) -> None:
    from shaketable.sim.config import load_config

    cfg = load_config()
    assert compliant.COMPLIANT_PARAMS.start == table.PLANT_PARAMS.end  # one array, continued
    p = compliant.pack_compliant(cfg, structure)
    assert p.shape == (compliant.N_COMPLIANT_P,)
    _check_kinds(table.PLANT_PARAMS, p)
    _check_kinds(compliant.COMPLIANT_PARAMS, p)
    assert p[table.PP.STRUCT] == (1.0 if structure else 0.0)
    assert p[table.PP.NSUB] == 10 and p[compliant.QP.PWM_DELAY] == 1.0
    rigid = cfg.table.pack(structure)
    assert rigid.shape == (table.N_PLANT_P,)
    _check_kinds(table.PLANT_PARAMS, rigid)
    # the rig step reads currents, speed and angle at the same indices on both twins
    rigid_x, compliant_x = table.PLANT_STATE.slots[:4], compliant.COMPLIANT_STATE.slots[:4]
    assert [(s.unit, s.doc) for s in rigid_x] == [(s.unit, s.doc) for s in compliant_x]
    assert [table.PLANT_STATE.offset[s.name] for s in rigid_x] == \
        [compliant.COMPLIANT_STATE.offset[s.name] for s in compliant_x] == [0, 1, 2, 3]


def test_codes_number_the_choices_in_their_order() -> None:
    fk = codes("FaultKind", faults.KINDS)
    assert [getattr(fk, k.upper()) for k in faults.KINDS] == list(range(len(faults.KINDS)))
    fc = codes("FaultChannel", faults.CHANNELS)
    assert fc == faults.FC and fc.CAMERA == 3 and fc.LINEAR_ENCODER == 0
    assert (twin.TWIN_IDEAL, twin.TWIN_REALISTIC) == (0, 1)


def test_the_kinds_are_the_registrys_choices_in_order() -> None:
    from shaketable import choices
    from shaketable.controllers.dispatch import CTRL
    from shaketable.controllers.factory import CONTROLLERS
    from shaketable.estimators.dispatch import EST
    from shaketable.estimators.factory import ESTIMATOR_KINDS

    assert [CONTROLLERS[n][0] for n in choices.CONTROLLERS] == list(CTRL) == [0, 1, 2, 3, 4]
    assert CTRL.SMC_SIGN == CONTROLLERS["smc-sign"][0] == 2
    assert [ESTIMATOR_KINDS[n] for n in choices.ESTIMATORS] == list(EST) == list(range(9))
    assert (EST.NONE, EST.AUKF, EST.AEKF_PAPER, EST.VB_AKF) == (0, 4, 5, 8)
    from shaketable.rig.rtloop import PH, PHASES

    assert [PHASES[c] for c in PH] == list(PHASES)  # the tap's phase codes name these
    assert (PH.RAMP_IN, PH.RUN, PH.RAMP_OUT, PH.RAMP_DOWN) == (0, 1, 2, 3)
    assert tuple(loop.STATUS) == (loop.STATUS.OK, loop.STATUS.LIMIT_SWITCH,
                                  loop.STATUS.NONFINITE) == (0, 1, 2)


@pytest.mark.parametrize("kind", ["ideal", "realistic"])
def test_the_twins_arrays_fill_their_layouts(kind: str) -> None:
    from shaketable.sim.config import load_config
    from shaketable.sim.datagram import CMD, N_COMMAND, N_SAMPLE
    from shaketable.sim.runner import build_camera
    from shaketable.sim.twin_build import build_twin

    cfg = load_config()
    specs = (faults.parse_fault("freeze:linear_encoder@0.001"),
             faults.parse_fault("spikes:accelerometer@0+0.002=20"))
    n = twin.N_CMDQ + 1  # the realistic twin's command passes its delay line
    built = build_twin(cfg, build_camera("model", cfg), n, 1e-3, twin=kind, seed=1,
                       faults=specs)
    tw = built.arrays
    assert tw.rs.shape == (twin.N_RS,) and tw.sp.shape == (twin.N_SP,)
    assert tw.acc_p.shape == (ACCEL_PARAMS.n,)
    _check_kinds(twin.RIG_STATE, tw.rs)
    _check_kinds(twin.SENSOR_CONSTANTS, tw.sp)
    _check_kinds(ACCEL_PARAMS, tw.acc_p)
    assert tw.sp[twin.SP.TWIN] == built.kind == (
        twin.TWIN_REALISTIC if kind == "realistic" else twin.TWIN_IDEAL)
    assert tw.sp[twin.SP.DT] == 1e-3
    assert tw.acc_p[AP.LSB] == cfg.accelerometer.lsb_m_s2
    # the fault table: one row per fault, its codes those of the named kind and channel
    fp, fs = built.faults.fp, built.faults.fs
    assert fp.shape == (2, faults.N_FP) and fs.shape == (2, faults.FAULT_MEMORY.n)
    for row, spec in zip(fp, specs, strict=True):
        _check_kinds(faults.FAULT_ROW, row)
        assert row[faults.FP.KIND] == getattr(faults.FK, spec.kind.upper())
        assert row[faults.FP.CH] == getattr(faults.FC, spec.channel.upper())
    assert fp[0, faults.FP.K0] == 1 and fp[1, faults.FP.K1] == 2
    # an enabled command sets the drive's flags to 1.0, not to any other value
    cmd = np.zeros(N_COMMAND)
    cmd[CMD.ENABLE], cmd[CMD.TORQUE] = 1.0, 100.0  # far beyond the drive's current limit
    smp = np.zeros(N_SAMPLE)
    for k in range(n - 1):
        twin.rig_step(k, cmd, tw, smp)
        _check_kinds(twin.RIG_STATE, tw.rs)
    assert tw.rs[twin.RS.ENABLED] == 1.0 and tw.rs[twin.RS.LIMITED] == 1.0
    truth = twin.TRUTH.zeros()
    twin.twin_truth(tw, truth)
    assert np.isfinite(truth).all() and truth[twin.TR.A] != 0.0


def test_a_run_without_faults_has_one_empty_row() -> None:
    fp = faults.fault_table([], 1e-3, (1e-6, 1e-6, 1e-3))
    assert fp.shape == (1, faults.N_FP) and fp[0, faults.FP.KIND] == -1.0


def test_the_interlocks_thresholds_fill_their_layout() -> None:
    th = safety.thresholds(safety.SafetyParams(), 0.09, 5e-6, 1e-6, 5000.0)
    assert th.shape == (safety.N_TH,)
    _check_kinds(safety.THRESHOLDS, th)
    assert th[safety.TH.POS] == 0.09 - safety.SafetyParams().position_margin_m
    assert th[safety.TH.STALE_N] == 50 and th[safety.TH.CAM_N] == 500
    assert [safety.DETECTORS[d] for d in safety.IMMEDIATE_OFF] == [
        "nan", "rig_timeout", "drive_fault", "limit_switch", "bad_sample", "rig_watchdog"]


def test_the_recorded_inputs_fill_their_row_layout() -> None:
    from types import SimpleNamespace

    n = 5
    cam = np.array([np.nan, 0.01, np.nan, np.nan, 0.02])
    sig = {"x_ref_m": np.arange(n) * 1.0, "v_ref_m_s": np.full(n, 2.0),
           "a_ref_m_s2": np.full(n, 3.0), "vd_v": np.full(n, 4.0), "vq_v": np.full(n, 5.0),
           "iq_ref_a": np.arange(n) + 10.0, "enc_x_m": np.full(n, 6.0), "cam_x_m": cam,
           "acc_meas_m_s2": np.full(n, 7.0), "cam_age_s": np.full(n, 0.06),
           "shaft_x_m": np.full(n, 8.0)}
    rows = timing.recorded_inputs(SimpleNamespace(signals=sig))
    assert rows.shape == (n, timing.INPUT_ROW.n)
    for row in rows:
        v = row.copy()
        v[timing.INPUT_ROW.span("IN_Y")] = np.nan_to_num(v[timing.INPUT_ROW.span("IN_Y")])
        _check_kinds(timing.INPUT_ROW, v)
    ref, u, y, mask, age = (np.zeros(3) for _ in range(5))
    timing.unpack_inputs(rows[1], ref, u, y, mask, age)
    assert ref.tolist() == [1.0, 2.0, 3.0] and u.tolist() == [4.0, 5.0, 10.0]  # iq_ref of k-1
    assert y.tolist() == [6.0, 0.01, 7.0] and mask.tolist() == [1.0, 1.0, 1.0]
    assert age.tolist() == [0.0, 0.06, 0.0] and rows[1, timing.IN.SHAFT] == 8.0
    timing.unpack_inputs(rows[2], ref, u, y, mask, age)
    assert mask.tolist() == [1.0, 0.0, 1.0] and age[1] == 0.0


def test_the_tap_row_is_the_log_column_between_the_cycle_and_the_extras() -> None:
    assert tap.COLUMNS[:3] == ("seq", "step", "phase")
    assert tap.COLUMNS[tap.C_LOG0:tap.C_EXTRA0] == loop.SIGNALS
    assert tap.C["cam_none"] == tap.TC.CAM_NONE and tap.EXTRAS[-1] == "stopping"
    assert tap.HEADER == 8 and len(tap.COLUMNS) == tap.N_COLUMNS



@pytest.mark.parametrize("estimator", ["none", "ekf"])
def test_the_controller_steps_feedback_fills_its_layout(estimator: str) -> None:
    from shaketable.sim.config import load_config
    from shaketable.sim.datagram import N_SAMPLE, SMP
    from shaketable.sim.runner import build_controller, build_estimator, controller_side

    cfg = load_config()
    smp = np.zeros(N_SAMPLE)
    smp[SMP.CAM_X] = np.nan
    est, _ = build_estimator(estimator, cfg)
    side = controller_side(cfg, build_controller("smc", cfg), est)
    work = cstep.step_work()
    assert work.fb.shape == (FEEDBACK.n,)
    work.fb[:] = 0.5  # not a flag: the step must overwrite every entry
    cstep.controller_step(smp, np.zeros(3), side, work)
    _check_kinds(FEEDBACK, work.fb)
    assert work.fb[FB.X] == 0.0  # the table at rest at x = 0, the encoder reading 0


def test_the_reference_layout_is_the_logs_and_the_ramps() -> None:
    log_rows = [loop.LOG.slot(n) for n in ("X_REF_M", "V_REF_M_S", "A_REF_M_S2")]
    assert [s.unit for s in REFERENCE.slots] == [s.unit for s in log_rows]
    assert timing.INPUT_ROW.slot("IN_REF").size == REFERENCE.n
    out = REFERENCE.zeros()
    # 50 ms into a stop from 0.2 m/s at 2 m/s^2: v = 0.1, a = -2, x = x0 + v0 t - a t^2 / 2
    assert not safety.ramp_down_ref(0.01, 0.2, 2.0, 0.05, out)
    assert out[RF.V] == pytest.approx(0.1) and out[RF.A] == -2.0
    assert out[RF.X] == pytest.approx(0.01 + 0.2 * 0.05 - 0.5 * 2.0 * 0.05**2)
    move = safety.cosine_move(0.0, 0.02, 0.1, 1.0, 1e-3)
    assert move.shape[0] == REFERENCE.n
    mid_v = 0.5 * (move[RF.V][1:] + move[RF.V][:-1])
    assert np.allclose(np.diff(move[RF.X]) / 1e-3, mid_v, rtol=0, atol=1e-5)


def test_the_estimators_kernels_read_state_input_and_channels_by_name() -> None:
    from shaketable.estimators.common import write_feedback
    from shaketable.estimators.model import (
        EstimatorModelParams,
        deriv,
        deriv_jacobian,
        measure,
        measure_jacobian,
    )

    assert lo.STATE.n == lo.N_X == 5 and lo.INPUT.n == lo.N_U == 3
    assert (lo.N_Y, lo.N_YS, lo.CH_SHAFT) == (3, 4, 3)
    model = EstimatorModelParams.default()
    p = model.to_array()
    x = lo.STATE.zeros()
    x[lo.X_ID], x[lo.X_IQ], x[lo.X_W], x[lo.X_THETA], x[lo.X_T_LOAD] = 0.1, 2.0, 30.0, 4.0, 0.5
    u = lo.INPUT.zeros()
    u[lo.U_VD], u[lo.U_VQ] = 1.0, 20.0
    dx = np.zeros(lo.N_X)
    deriv(p, x, u, dx)
    assert dx[lo.X_THETA] == x[lo.X_W] and dx[lo.X_T_LOAD] == 0.0  # theta' = w, a random walk
    A = np.zeros((lo.N_X, lo.N_X))
    deriv_jacobian(p, x, A)
    assert A[lo.X_THETA, lo.X_W] == 1.0 and A[lo.X_W, lo.X_T_LOAD] < 0.0  # load slows the shaft
    y = lo.CHANNELS.zeros()
    measure(p, x, y)
    lm = p[lo.P_L_M_PER_RAD]
    assert y[lo.CH_ENCODER] == y[lo.CH_CAMERA] == y[lo.CH_SHAFT] == lm * x[lo.X_THETA]
    H = np.zeros((lo.N_YS, lo.N_X))
    measure_jacobian(p, x, H)
    assert H[lo.CH_ENCODER, lo.X_THETA] == H[lo.CH_SHAFT, lo.X_THETA] == lm
    assert H[lo.CH_ACCEL, lo.X_T_LOAD] < 0.0 and H[lo.CH_ACCEL, lo.X_THETA] == 0.0
    fb = FEEDBACK.zeros()
    write_feedback(p, x, fb)
    assert fb[FB.X] == lm * x[lo.X_THETA] and fb[FB.V] == lm * x[lo.X_W]
    assert fb[FB.T_LOAD] == x[lo.X_T_LOAD] and fb[FB.HAS_LOAD] == 1.0
    assert fb[FB.A] == pytest.approx(lm * dx[lo.X_W], rel=1e-12)


def test_the_clients_views_are_the_protocols_fields() -> None:
    from shaketable.rig import protocol as proto

    def offsets(dtype, names):
        return [dtype.fields[n][1] for n in names]

    sample = proto.SAMPLE_DTYPE
    u4 = ("seq", "run_step", "t_ns", "status", "ack_seq", "hold_ns")
    at = [client.U4_BYTES.start + 4 * client.SAMPLE_U4.offset[s.name]
          for s in client.SAMPLE_U4.slots if s.name != "U4_T_HI"]
    assert at == offsets(sample, u4)
    assert [client.I4_BYTES.start + 4 * i for i in client.I4] == \
        offsets(sample, ("enc", "shaft", "acc"))
    assert [client.F8_BYTES.start + 8 * i for i in client.F8] == \
        offsets(sample, client.F8_CHANNELS)
    assert client.F8_BYTES.stop == proto.SAMPLE.size
    assert client.TRUTH_BYTES.stop == proto.SAMPLE.size + proto.TRUTH.size
    assert set(client.F8_CHANNELS) <= {name for name, _ in proto.CHANNELS}
    command = proto.COMMAND_DTYPE
    assert [client.CU4_BYTES.start + 4 * i for i in client.CU4] == \
        offsets(command, ("seq", "sample_seq", "flags", "reserved"))
    assert client.CF8_BYTES.start == command.fields["torque"][1]
    assert client.CF8_BYTES.stop == proto.COMMAND.size
