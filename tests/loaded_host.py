"""The safety settings of a wall-clock test run on a shared, busy machine.

The interlocks that a busy host's stalls trip (docs/real-time.md) and the pretest's timing
budget (a loaded host refuses to arm otherwise) opened wide: guards against a hung peer, not
measurements. The others stay as shipped. What the wall-clock path achieves on a quiet machine
is benchmarks/bench_rig_wallclock.py's to measure, not a test's to assert.
"""

LOADED_HOST_SAFETY = """[safety]
missed_deadlines_in_row = 1000000
rig_timeout_s = 2.0
stale_camera_s = 5.0
max_tracking_error_m = 0.1
timing_budget_s = 5.0
"""
