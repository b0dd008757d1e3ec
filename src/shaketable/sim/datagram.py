"""The two datagrams at the rig boundary, as flat float64 arrays (docs/rig-protocol.md).

A *sample* goes from the rig to the controller once per control period; a *command* goes back.
The compiled controller step reads a sample and writes a command; the rig step (the twin in
process, the virtual rig over UDP, or a real table) reads a command and writes the next sample.
Channels travel in the rig's raw units (counts, DAQ codes); their scales come with the
handshake, so the controller never needs a rig's internals. Both are declared layouts
(``SAMPLE``, ``COMMAND``), read through their index tuples: ``smp[SMP.ENC]``,
``cmd[CMD.TORQUE]``.
"""

from __future__ import annotations

from shaketable.slots import Layout, Slot

# The sample at t_k.
SAMPLE = Layout("SMP_", [
    Slot("SMP_SEQ", 1, "", "sequence number k", "count"),
    Slot("SMP_T", 1, "s", "rig time of the sample"),
    Slot("SMP_ENC", 1, "counts", "linear encoder (stage), whole counts", "count"),
    Slot("SMP_SHAFT", 1, "counts", "shaft encoder (motor), whole counts of the x4-decoded "
         "signal", "count"),
    Slot("SMP_ACC", 1, "codes", "accelerometer through the DAQ, integer code", "count"),
    Slot("SMP_CAM_X", 1, "m", "newest camera measurement delivered at this sample (NaN: none)"),
    Slot("SMP_CAM_AGE", 1, "s", "the camera's own stamp of how old that measurement is"),
    Slot("SMP_IQ_CMD", 1, "A", "the drive's current reference over the period ending at t_k "
         "(monitor)"),
    Slot("SMP_VD", 1, "V", "the drive's average applied d voltage over that period (voltage "
         "monitor; NaN from a rig without one)"),
    Slot("SMP_VQ", 1, "V", "the same, q"),
    Slot("SMP_IQ_MEAS", 1, "A", "the drive's measured q current at t_k (current monitor)"),
    Slot("SMP_STATUS", 1, "", "status bits: ST_* below", "code"),
])
# The command for the period after t_k.
COMMAND = Layout("CMD_", [
    Slot("CMD_SEQ", 1, "", "the sample's seq it answers", "count"),
    Slot("CMD_TORQUE", 1, "N m", "torque command T* (the drive divides by its nameplate Kt)"),
    Slot("CMD_ENABLE", 1, "", "drive enabled (0.0: torque off)", "flag"),
    Slot("CMD_ESTOP", 1, "", "emergency stop (torque off, brake)", "flag"),
])
SMP, CMD = SAMPLE.index("Sample"), COMMAND.index("Command")  # smp[SMP.ENC], cmd[CMD.TORQUE]
N_SAMPLE = SAMPLE.n
N_COMMAND = COMMAND.n

# Status bits of a sample.
ST_LIMIT_POS = 1  # positive-end limit switch
ST_LIMIT_NEG = 2  # negative-end limit switch
ST_DRIVE_ENABLED = 4  # the drive's power stage is on
ST_DRIVE_FAULT = 8  # the drive reports a fault (over-current, bus, its own watchdog)
ST_WATCHDOG = 16  # the rig's communication watchdog has fired (torque off)
ST_CURRENT_LIMIT = 32  # the drive limited the current reference this period
ST_ARMED = 64  # the rig accepted ARM: the run is on and commands with ENABLE apply torque
