"""When each camera frame is exposed, measured and delivered to the loop (1 kHz steps).

Frame i is exposed over [t0, t0 + exposure] with t0 = i / fps; it can be measured once the
table's true positions over the exposure are known (steps ka..kb), and it rides in the sample
at its delivery step kd = ceil((t0 + exposure + latency + jitter) / dt), never before kb + 1.
The realistic camera drops frames and adds a one-sided latency jitter the host cannot see (it
stamps the frame assuming the nominal latency, so the age it reports misses the jitter).

The batch runner (sim/runner.py) and the virtual rig (rig/virtual.py) both use this
class, so a frame is measured from the same positions with the same draws in either.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from shaketable.sensors.camera import CameraChannel


@dataclass
class CameraSchedule:
    """The frames of a run of ``n`` steps of ``dt`` seconds.

    ``jitter`` and ``dropped`` hold one entry per frame of the run (``frame_count``); frames
    past the run (a virtual rig serving a ramp-out) draw theirs from ``extra_rng`` and are
    delivered even beyond step n when ``deliver_beyond`` is set.
    """

    cam: CameraChannel
    n: int
    dt: float
    jitter: np.ndarray
    dropped: np.ndarray
    rng: np.random.Generator
    deliver_beyond: bool = False
    extra_rng: np.random.Generator | None = None
    extra_jitter_mean_s: float = 0.0
    extra_drop_probability: float = 0.0
    next_frame: int = 0
    # (delivery step, frame index, value, age): a heap, so an out-of-order frame (a jitter
    # longer than the frame period) is delivered at its own step, not stuck behind another.
    pending: list[tuple[int, int, float, float]] = field(default_factory=list)
    superseded: int = 0

    @staticmethod
    def frame_count(n: int, dt: float, fps: float) -> int:
        # Written as the runner always computed it, so the counts and stamps match it bit for bit.
        return int((n - 1) * dt / (1.0 / fps)) + 1

    @classmethod
    def for_run(cls, cam: CameraChannel, n: int, dt: float, frame_rng: np.random.Generator,
                cam_rng: np.random.Generator, realistic: bool, jitter_mean_s: float,
                drop_probability: float, **kwargs) -> CameraSchedule:
        """The schedule exactly as a run draws it from its frame stream (runner.simulate)."""
        n_frames = cls.frame_count(n, dt, cam.fps)
        jitter = np.zeros(n_frames)
        dropped = np.zeros(n_frames, dtype=bool)
        if realistic:
            if jitter_mean_s > 0:
                jitter = frame_rng.exponential(jitter_mean_s, n_frames)
            dropped = frame_rng.random(n_frames) < drop_probability
        return cls(cam, n, dt, jitter, dropped, cam_rng, **kwargs)

    def _frame_jitter(self, i: int) -> tuple[float, bool]:
        if i < self.jitter.size:
            return float(self.jitter[i]), bool(self.dropped[i])
        if self.extra_rng is None:
            return 0.0, False
        j = (float(self.extra_rng.exponential(self.extra_jitter_mean_s))
             if self.extra_jitter_mean_s > 0 else 0.0)
        return j, bool(self.extra_rng.random() < self.extra_drop_probability)

    def frame_steps(self, i: int, jitter: float) -> tuple[int, int, int, float]:
        """(first exposed step, last exposed step, delivery step, host's mid-exposure stamp)."""
        dt = self.dt
        t0 = i * (1.0 / self.cam.fps)
        ka = math.ceil(t0 / dt - 1e-9)
        kb = max(ka, math.floor((t0 + self.cam.exposure_s) / dt + 1e-9))
        t_avail = t0 + self.cam.exposure_s + self.cam.latency_s + jitter
        kd = max(kb + 1, math.ceil(t_avail / dt - 1e-9))
        return ka, kb, kd, t0 + 0.5 * self.cam.exposure_s + jitter

    def _more_frames(self) -> bool:
        return self.next_frame < self.jitter.size or (
            self.deliver_beyond and self.extra_rng is not None)

    def measure_ready(self, k: int, true_x: np.ndarray, k_first: int = 0) -> None:
        """Measure every frame whose exposure ended before step k (``true_x`` by step, its
        element 0 being step ``k_first``: the runner keeps only the latest steps in memory)."""
        while self._more_frames():
            i = self.next_frame
            jitter, dropped = self._frame_jitter(i) if i >= self.jitter.size else (
                float(self.jitter[i]), bool(self.dropped[i]))
            ka, kb, kd, t_mid = self.frame_steps(i, jitter)
            if kb >= k:
                if i >= self.jitter.size:
                    # Not yet measurable: keep its draws for the next call.
                    self.jitter = np.append(self.jitter, jitter)
                    self.dropped = np.append(self.dropped, dropped)
                break
            if ka < k_first:
                raise RuntimeError(f"frame {i} exposed from step {ka}, before the kept "
                                   f"positions (from step {k_first}): keep more steps")
            value = self.cam.measure(true_x[ka - k_first:kb + 1 - k_first].copy(), self.rng)
            if (kd < self.n or self.deliver_beyond) and not dropped:
                heapq.heappush(self.pending, (kd, i, value, kd * self.dt - t_mid))
            self.next_frame += 1

    def delivery(self, k: int) -> tuple[float, float] | None:
        """(value, age) of the frame delivered at step k, or None. Of frames due together the
        newest wins (the others are counted in ``superseded``)."""
        out = None
        while self.pending and self.pending[0][0] <= k:
            _, _, value, age = heapq.heappop(self.pending)
            if out is not None:
                self.superseded += 1
            out = (value, age)
        return out

    def next_event(self) -> int:
        """The next step at which a frame becomes measurable or is delivered (batch chunks)."""
        stop = 1 << 62
        if self.next_frame < self.jitter.size:
            i = self.next_frame
            stop = self.frame_steps(i, float(self.jitter[i]))[1] + 1
        if self.pending:
            stop = min(stop, self.pending[0][0])
        return stop
