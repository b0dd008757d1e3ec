"""The live ring: wraparound, lapped readers, and a writer that never waits for a reader."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from shaketable.dashboard.frames import FrameBuilder
from shaketable.rig.tap import N_COLUMNS, C, Cycle, TapReader, TapWriter, write_row
from shaketable.sim.loop import N_SIGNALS, S
from shaketable.sim.safety import SAFETY_MEMORY, SM


def _row(v: float) -> np.ndarray:
    return np.full(N_COLUMNS, float(v))


def test_wraparound_keeps_order_and_content(tmp_path):
    w = TapWriter(tmp_path / "r.ring", capacity=8)
    r = TapReader(w.path)
    got = []
    for i in range(21):
        w.write_block_row(_row(i), 0.0)
        if i % 3 == 2:
            got.append(r.read_new())
    rows = np.vstack(got)
    assert rows[:, 0].tolist() == list(range(21))
    assert (rows[:, 1] == rows[:, 0]).all()  # content of row i is i
    assert r.dropped == 0


def test_a_lapped_reader_gets_the_newest_rows_and_counts_the_rest(tmp_path):
    w = TapWriter(tmp_path / "r.ring", capacity=8)
    r = TapReader(w.path)
    for i in range(50):
        w.write_block_row(_row(i), 0.0)
    rows = r.read_new()
    assert rows[:, 0].tolist() == list(range(43, 50))  # capacity - 1: one slot may be in use
    assert r.dropped == 43
    assert r.read_new().shape[0] == 0


def test_write_row_copies_the_loop_column(tmp_path):
    w = TapWriter(tmp_path / "r.ring", capacity=16)
    w.warm()
    log = np.zeros((N_SIGNALS, 5))
    log[S["x_ref_m"], 3] = 0.0123
    st = SAFETY_MEMORY.zeros()
    st[SM.CAM_AGE_N] = 42.0
    st[SM.ENC_SAME] = 5.0
    cyc = tuple(Cycle(3, 1, 1500, 40_000, -1, 7, 2, 0, 1, 2, 0x44, 0, 0))
    write_row(w.ring, w.seq, log, 3, cyc, st)
    w.publish()
    row = TapReader(w.path).read_new()[0]
    assert row[C["x_ref_m"]] == 0.0123
    assert row[C["lateness_us"]] == 1.5 and row[C["compute_us"]] == 40.0
    assert np.isnan(row[C["round_trip_us"]])
    assert row[C["missed"]] == 7 and row[C["cam_none"]] == 42.0 and row[C["status"]] == 0x44
    assert row[C["enc_same"]] == 5.0 and row[C["shaft_same"]] == 0.0


WRITER = textwrap.dedent("""
    import sys, numpy as np
    from shaketable.rig.tap import TapWriter, N_COLUMNS
    w = TapWriter(sys.argv[1], capacity=64)
    print("ready", flush=True)
    sys.stdin.readline()
    row = np.zeros(N_COLUMNS)
    for i in range(int(sys.argv[2])):
        row[:] = i
        w.write_block_row(row, float(i))
    w.finish()
    print("done", flush=True)
""")


@pytest.mark.slow
def test_a_concurrent_writer_is_never_seen_torn_and_never_waits(tmp_path):
    """A writer process fills a small ring flat out while this process reads it: every row
    returned is whole (all its columns from one write), in order, and the writer finishes
    however this reader behaves (it is never told about it)."""
    path = tmp_path / "c.ring"
    n = 200_000
    p = subprocess.Popen([sys.executable, "-c", WRITER, str(path), str(n)],
                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "ready"
        r = TapReader(path)
        p.stdin.write("go\n")
        p.stdin.flush()
        seen = 0
        last = -1
        finished = False
        while not finished:
            finished = r.done  # one more read after the writer says it is done
            rows = r.read_new()
            if rows.size:
                # Every column of row i holds i (its stamp, column 0, included): whole rows.
                assert (rows == rows[:, [0]]).all()
                assert (np.diff(rows[:, 0]) > 0).all() and rows[0, 0] > last
                last = rows[-1, 0]
                seen += rows.shape[0]
        assert p.stdout.readline().strip() == "done"
        assert p.wait(300) == 0  # a guard against a hung writer
    finally:
        if p.poll() is None:
            p.kill()
    assert r.written == n
    assert seen + r.dropped == n  # every row either shown or counted as lost
    assert last == n - 1


def test_a_stalled_reader_costs_the_writer_nothing(tmp_path):
    """Lock step: the writer writes 10 rings' worth while one reader never reads and another
    reads every time. Both are consistent; the writer's count is the same either way."""
    w = TapWriter(tmp_path / "s.ring", capacity=32)
    stalled, keen = TapReader(w.path), TapReader(w.path)
    total = 0
    for i in range(320):
        w.write_block_row(_row(i), 0.0)
        total += keen.read_new().shape[0]
    assert w.seq == 320 and total == 320
    rows = stalled.read_new()
    assert rows[-1, 0] == 319 and rows.shape[0] == 31 and stalled.dropped == 289


def test_frame_builder_decimates_and_reports_interlocks(tmp_path):
    w = TapWriter(tmp_path / "f.ring", capacity=4096)
    w.write_meta({"thresholds": {"position_m": 0.1, "velocity_m_s": 0.25,
                                 "acceleration_m_s2": 40.0, "command_n_m": 30.0,
                                 "tracking_error_m": 0.025, "stale_sensor_cycles": 50,
                                 "stale_camera_cycles": 500, "rig_timeout_cycles": 8,
                                 "missed_deadlines_in_row": 3},
                  "detectors": ["none", "position", "velocity"], "record_start_step": 0,
                  "period_s": 1e-3, "phases": ["ramp_in", "run", "ramp_out", "ramp_down"]})
    fb = FrameBuilder(TapReader(w.path))
    assert fb.next_frame() is None
    for i in range(1000):
        row = np.full(N_COLUMNS, np.nan)
        row[C["t_s"]] = i * 1e-3
        row[C["phase"]] = 1
        row[C["x_ref_m"]] = 0.0
        row[C["x_hat_m"]] = 0.001
        row[C["v_hat_m_s"]] = 0.3 if i == 500 else 0.1  # one sample over 0.25
        row[C["a_hat_m_s2"]] = 0.0
        row[C["v_ref_m_s"]] = 5.0 if i == 123 else 0.0  # a one-sample peak
        row[C["trip"]] = 2 if i >= 500 else 0
        w.write_block_row(row, 2000.0 if i == 10 else 3.0)
    f = fb.next_frame()
    assert f["rows"] == 1000 and len(f["t"]) == 200  # 100 bins of 10 rows, 2 points each
    assert max(v for v in f["series"]["v_ref_m_s"] if v is not None) == 5.0
    il = {i["name"]: i for i in f["interlocks"]}
    assert il["velocity"]["state"] == "tripped" and il["position"]["state"] == "ok"
    hist = dict(zip(f["timing"]["hist_labels"], f["timing"]["hist"], strict=True))
    assert hist["1-10 µs"] == 999 and hist["1-10 ms"] == 1
    assert f["phase"] == "run"
