"""The two datagrams at the rig boundary, as flat float64 arrays (docs/rig-protocol.md).

A *sample* goes from the rig to the controller once per control period; a *command* goes back.
The compiled controller step reads a sample and writes a command; the rig step (the twin in
process, the virtual rig over UDP, or a real table) reads a command and writes the next sample.
Channels travel in the rig's raw units (counts, DAQ codes); their scales come with the
handshake, so the controller never needs a rig's internals.

Sample at t_k:
    seq               sequence number k
    t_s               rig time of the sample
    enc_counts        linear encoder (stage), whole counts
    shaft_counts      shaft encoder (motor), whole counts of the x4-decoded signal
    acc_code          accelerometer through the DAQ, integer code
    cam_x_m           newest camera measurement delivered at this sample (NaN: none)
    cam_age_s         the camera's own stamp of how old that measurement is
    iq_cmd_a          the drive's current reference over the period ending at t_k (monitor)
    vd_v, vq_v        the drive's average applied dq voltages over that period (voltage monitor)
    iq_meas_a         the drive's measured q current at t_k (current monitor)
    status            bits: ST_* below

Command for the period after t_k:
    seq               the sample's seq it answers
    torque_n_m        torque command T* (the drive divides by its nameplate Kt)
    enable            1.0: drive enabled; 0.0: torque off
    estop             1.0: emergency stop (torque off, brake)
"""

from __future__ import annotations

(SMP_SEQ, SMP_T, SMP_ENC, SMP_SHAFT, SMP_ACC, SMP_CAM_X, SMP_CAM_AGE, SMP_IQ_CMD, SMP_VD,
 SMP_VQ, SMP_IQ_MEAS, SMP_STATUS) = range(12)
N_SAMPLE = 12

CMD_SEQ, CMD_TORQUE, CMD_ENABLE, CMD_ESTOP = range(4)
N_COMMAND = 4

# Status bits of a sample.
ST_LIMIT_POS = 1  # positive-end limit switch
ST_LIMIT_NEG = 2  # negative-end limit switch
ST_DRIVE_ENABLED = 4  # the drive's power stage is on
ST_DRIVE_FAULT = 8  # the drive reports a fault (over-current, bus, its own watchdog)
ST_WATCHDOG = 16  # the rig's communication watchdog has fired (torque off)
ST_CURRENT_LIMIT = 32  # the drive limited the current reference this period
ST_ARMED = 64  # the rig accepted ARM: the run is on and commands with ENABLE apply torque

# Scales the rig states at the handshake: SI units per raw unit, in this order.
(SC_ENC_M, SC_SHAFT_RAD, SC_ACC_M_S2) = range(3)
N_SCALES = 3
