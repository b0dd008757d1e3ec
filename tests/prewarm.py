"""Compile the kernels the suite runs, once, before pytest-xdist's workers start.

Numba's on-disk cache is not safe when two processes write the first entries of one kernel at
once (numba issue 4807): each reads the index, adds its own signature under the same data
file's name, and the last writer wins the index while the other's data may win the file. The
kernels with more than one signature are those compiled once per loop variant (the loop, the
controller step, the filters' linear algebra); compiled here first (by ``shaketable warmup``'s
code, which compiles the variants in parallel processes, each into a private copy of the
cache merged in after), the workers and the command lines they start only ever load them.
``python tests/prewarm.py`` runs it by hand.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from shaketable.cli import warmup as product


def _estimator_tests_loop() -> None:
    """tests/estimators/est_sim.py's scenario and filter loop (one signature for every
    filter: the kind is a run-time choice), which many estimator tests would otherwise
    compile in several workers at once."""
    sys.path.insert(0, str(Path(__file__).resolve().parent / "estimators"))
    from est_sim import make_scenario, run_filter

    from shaketable.estimators import EstimatorModelParams, default_q, default_r, make_estimator

    model, q, r = EstimatorModelParams(), default_q(), default_r()
    run_filter(make_estimator("ekf", model, q, r), make_scenario(model, q, r, 10, seed=0))


def _controller_tests_plant() -> None:
    """tests/controllers/ctrl_testplant.py's closed loop (one signature), which the
    sliding-mode and TVC tests would otherwise compile in two workers at once."""
    sys.path.insert(0, str(Path(__file__).resolve().parent / "controllers"))
    import numpy as np
    from ctrl_testplant import plant_params, simulate, sine_reference

    from shaketable.controllers.factory import make_controller

    kind, p, s0, _ = make_controller("fsmc")
    ref = sine_reference(0.01)
    simulate(kind, p, s0, ref, plant_params(), False, np.zeros(ref.shape[0]), 100.0, 0.0,
             0.0, False)


def _rendered_camera_kernel() -> None:
    """vision/render.py's frame compositor (one signature, noise or none, an occluder or
    none): the vision tests, the rendered camera's runs and the live camera compile it in
    several workers at once otherwise."""
    import numpy as np

    from shaketable.vision.render import ImagerParams, SceneParams, render_frame

    render_frame(ImagerParams(), SceneParams(), 0.0, np.random.default_rng(0))


def _tap_kernel() -> None:
    """The dashboard's tap (rig/tap.py), which no loop holds."""
    from shaketable.rig.tap import TapWriter

    with tempfile.TemporaryDirectory() as tmp:
        TapWriter(Path(tmp) / "tap", 16).warm()


def _rig_twins() -> None:
    """The virtual rig's twins, both, with and without the structure (on the kernels the
    plain loop compiled)."""
    from shaketable.sim.config import load_config
    from shaketable.sim.twin_session import TwinOptions, TwinSession

    cfg = load_config()
    for twin in ("ideal", "realistic"):
        for structure in (False, True):
            session = TwinSession(cfg, TwinOptions(twin, structure), 10)
            session.idle_sample()
            session.start_run()
            session.step(session.off)


def _kernels_tests_call() -> None:
    """The small kernels tests call from Python, with the argument types they call them with
    (a loop compiles its own signatures of them): the estimator model's laws (test_slots,
    tests/estimators/test_model.py, the bench's peers), the encoder's quantiser and the
    accelerometer's DAQ sample (tests/sensors), the drive and plant step (tests/plants, the
    bench's kernels), which two workers would otherwise compile at once."""
    import numpy as np

    from shaketable.estimators import layout as lo
    from shaketable.estimators.model import (
        EstimatorModelParams,
        deriv,
        deriv_jacobian,
        measure,
        measure_jacobian,
    )
    from shaketable.plants.table import TableParams, drive_and_integrate
    from shaketable.sensors.accelerometer import AccelerometerParams, daq_sample
    from shaketable.sensors.encoder import quantize

    p, x = EstimatorModelParams.default().to_array(), lo.STATE.zeros()
    deriv(p, x, lo.INPUT.zeros(), np.zeros(lo.N_X))
    deriv_jacobian(p, x, np.zeros((lo.N_X, lo.N_X)))
    measure(p, x, np.zeros(lo.N_YS))
    measure_jacobian(p, x, np.zeros((lo.N_YS, lo.N_X)))
    daq_sample(AccelerometerParams().pack(), 0.0, 0.0, 0.0)
    quantize(0.0, 1e-6)
    drive_and_integrate(TableParams().pack(structure=False), np.zeros(6), 0.0, np.zeros(2),
                        1e-3, np.zeros((5, 6)), np.zeros(2))


# Beside the plain loop's compile (in a process of their own): ``shaketable warmup``'s (the
# filters' steps). Then here, while they go on, the product's and the tests' kernels that share
# nothing with the filters (the rig's twins and the controller tests' plant on the plain loop's).
BESIDE = product.BESIDE
THEN = (*product.THEN, _rendered_camera_kernel, _tap_kernel, _kernels_tests_call, _rig_twins,
        _controller_tests_plant)
# While the other loops compile in their processes: work on the filters' steps (the filters'
# dispatch, the estimator tests' loop).
DURING = (*product.DURING, _estimator_tests_loop)


def prewarm(progress=lambda text: None) -> float:
    """Compile (or load) every loop variant with the rig path's kernels, the virtual rig's
    twins, the tap and the test-local kernels; ``progress`` gets a line after each loop.
    Returns the seconds taken."""
    from shaketable.cli.warmup import variants, warm

    start = time.perf_counter()
    todo = variants()
    count = [0]

    def done(family: str, faulted: bool) -> None:
        count[0] += 1
        progress(f"  {count[0]}/{len(todo)} loops ready ({family}"
                 f"{' with faults' if faulted else ''}, {time.perf_counter() - start:.0f} s)")

    warm(todo, jobs=2, done=done, beside=BESIDE, then=THEN, during=DURING)
    return time.perf_counter() - start


if __name__ == "__main__":
    # Imported by its name: the functions compiled beside go to another process by name, and
    # this file's are ``__main__``'s here.
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import prewarm as by_name

    seconds = by_name.prewarm(lambda text: sys.stderr.write(text + "\n"))
    sys.stderr.write(f"kernels ready ({seconds:.1f} s)\n")
