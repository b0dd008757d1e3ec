"""One session of the twin behind the protocol: the same plant, noise and camera as a batch run.

:class:`TwinSession` draws every random number exactly as ``runner.simulate`` does for a run of
``steps_planned`` steps from the same seed (the same streams, in the same order), so a
lock-step session reproduces ``shaketable run`` sample for sample. Steps past the planned run
(a ramp-out, a ramp-down) draw from an extension stream of their own.

Before ARM the table is at rest with the drive off: the twin is not stepped (nothing moves, no
run noise is used) and the idle samples read the resting table with fresh sensor noise, plus
a camera watching it, so the controller's pretest sees live channels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shaketable.sim.config import TwinConfig
from shaketable.sim.datagram import N_COMMAND, N_SAMPLE, SMP
from shaketable.sim.faults import FaultSpec, apply_faults
from shaketable.sim.twin import (
    N_TRUTH,
    TR,
    twin_apply,
    twin_sense,
    twin_truth,
)
from shaketable.sim.twin_build import CONTROL_DT_S, build_camera, build_twin

DEFAULT_STEPS = 600_000  # a session that does not say its length: 10 min of noise
EXTENSION_STEPS = 120_000  # steps past the planned run (ramp-out, ramp-down): 2 min


def twin_bytes(cfg: TwinConfig, steps_planned: int) -> int:
    """The memory a session of ``steps_planned`` steps takes at its peak (TwinSession draws
    every noise number of the run up front: the accelerometer's sub-step draws, twice while
    they are stacked with the extension's, plus a few per step; measured with tracemalloc at
    179 bytes a step for 10 sub-steps, where this says 208)."""
    n = (steps_planned if steps_planned > 0 else DEFAULT_STEPS) + EXTENSION_STEPS
    return 8 * (2 * cfg.table.substeps(CONTROL_DT_S) + 6) * n


@dataclass(frozen=True)
class TwinOptions:
    twin: str = "realistic"
    structure: bool = False
    seed: int = 0
    plant_seed: int | None = None
    camera: str = "model"
    faults: tuple[FaultSpec, ...] = ()  # injected into the samples, as `run --fault` does


class TwinSession:
    """The twin of one session: ``sample`` holds the current sample (sim/datagram.py layout)."""

    def __init__(self, cfg: TwinConfig, opts: TwinOptions, steps_planned: int) -> None:
        n = steps_planned if steps_planned > 0 else DEFAULT_STEPS
        self.n = n
        self.cfg = cfg
        self.cam = build_camera(opts.camera, cfg)
        built = build_twin(cfg, self.cam, n, CONTROL_DT_S, twin=opts.twin,
                           structure=opts.structure, seed=opts.seed, plant_seed=opts.plant_seed,
                           faults=tuple(opts.faults), extension_steps=EXTENSION_STEPS)
        self.kind = built.kind
        self.tw = built.arrays
        self.plant_p, self.xp, self.rs, self.sp = (self.tw.plant_p, self.tw.xp, self.tw.rs,
                                                   self.tw.sp)
        self.capacity = n + EXTENSION_STEPS
        self.idle_rng = built.idle_rng
        self.idle_cam_rng = built.idle_cam_rng
        self.schedule = built.schedule
        self.faults = built.faults
        # the idle samples' EMI: one fresh draw per sample, never the run's stream
        self._z1 = np.zeros(1)
        self._idle_tw = self.tw._replace(z_emi=self._z1)
        self.true_x = np.full(self.capacity + 1, np.nan)
        self.truth = np.zeros(N_TRUTH)
        self.sample = np.zeros(N_SAMPLE)
        self.off = np.zeros(N_COMMAND)  # drive disabled
        self.k = -1  # run step of ``sample``; -1 while idle
        self.idle_k = 0
        frame = 1.0 / self.cam.fps
        self._idle_cam_every = max(1, round(frame / CONTROL_DT_S))
        self._idle_cam_first = math.ceil((self.cam.exposure_s + self.cam.latency_s)
                                         / CONTROL_DT_S)

    # -- idle ------------------------------------------------------------------------------

    def idle_sample(self) -> np.ndarray:
        """A sample of the resting table (drive off), with fresh sensor noise."""
        self._z1[0] = self.idle_rng.standard_normal()
        twin_sense(0, self._idle_tw, self.sample)
        j = self.idle_k
        self.sample[SMP.SEQ] = j
        self.sample[SMP.T] = j * CONTROL_DT_S
        if j >= self._idle_cam_first and (j - self._idle_cam_first) % self._idle_cam_every == 0:
            twin_truth(self.tw, self.truth)
            n_exp = max(1, round(self.cam.exposure_s / CONTROL_DT_S) + 1)
            pos = np.full(n_exp, self.truth[TR.X])
            self.sample[SMP.CAM_X] = self.cam.measure(pos, self.idle_cam_rng)
            self.sample[SMP.CAM_AGE] = self.cam.latency_s + 0.5 * self.cam.exposure_s
        self.idle_k += 1
        return self.sample

    # -- the run ---------------------------------------------------------------------------

    def start_run(self) -> np.ndarray:
        """ARM: the run's sample 0, as runner.simulate senses it."""
        self.k = 0
        self._sense()
        return self.sample

    @property
    def full(self) -> bool:
        return self.k >= self.capacity - 1

    def step(self, cmd: np.ndarray) -> np.ndarray:
        """Apply ``cmd`` over [t_k, t_k+1] and sense the sample at k + 1."""
        twin_apply(self.k, cmd, self.tw)
        self.k += 1
        self._sense()
        return self.sample

    def _sense(self) -> None:
        k = self.k
        twin_sense(k, self.tw, self.sample)
        twin_truth(self.tw, self.truth)
        self.true_x[k] = self.truth[TR.X]
        self.schedule.measure_ready(k, self.true_x)
        delivered = self.schedule.delivery(k)
        if delivered is not None:
            self.sample[SMP.CAM_X], self.sample[SMP.CAM_AGE] = delivered
        f = self.faults
        apply_faults(k, self.sample, f.fp, f.fs, f.seed, f.spike_p)

    @property
    def finite(self) -> bool:
        return bool(np.all(np.isfinite(self.xp)))
