"""The safety settings of a test run on a shared, busy machine.

Guards against a hung peer, not measurements; the others stay as shipped.

- ``LOCKSTEP_SAFETY``: in lock step there is no clock, but each empty cycle waits 50 ms for a
  sample that a busy host may merely be slow to send (the loop then sends its command again):
  the shipped 8 cycles of rig timeout would be a 0.4 s stall of the rig's process. 100 cycles
  (5 s) guard a hung rig.
- ``LOADED_HOST_SAFETY``: on the wall clock, the interlocks that a busy host's stalls trip
  (docs/real-time.md) and the pretest's timing budget (a loaded host refuses to arm
  otherwise) opened wide. What the wall-clock path achieves on a quiet machine is
  benchmarks/bench_rig_wallclock.py's to measure, not a test's to assert.
"""

LOCKSTEP_SAFETY = """[safety]
rig_timeout_s = 0.1
"""

LOADED_HOST_SAFETY = """[safety]
missed_deadlines_in_row = 1000000
rig_timeout_s = 2.0
stale_camera_s = 5.0
max_tracking_error_m = 0.1
timing_budget_s = 5.0
"""
