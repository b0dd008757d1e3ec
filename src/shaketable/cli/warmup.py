"""``shaketable warmup``: compile every closed-loop kernel now, not in the middle of a test day.

The loop is compiled once per variant (estimator family, and whether faults are injected:
runner.loop_variant; the controller is a run-time choice inside it). The first variant is
compiled in this process, and with it every kernel the variants share (the twin, the sensors,
the controllers), while a second process compiles what none of its kernels holds (the
filters' steps: the EKF's and the anchors', then the UKF's on what it shares with them), and
this process then compiles a run's metrics and processes the default run's record; the other
variants then compile in ``--jobs``
processes at once, and find every filter's step in the cache. Numba keeps one index file
per kernel holding all its signatures, and the variants add signatures to the same kernels
(``advance``, ``controller_step``, the filters' linear algebra): two processes writing one
index at once can leave it naming the other's code (numba issue 4807). So each process
compiles into a private copy of the cache, and this process merges the copies in when they
have ended (``_numba_merge.merge_cache``), before anything else uses the cache.
"""

from __future__ import annotations

import contextlib
import os
import queue
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import typer

FAULT = "bias:linear_encoder@0.5+0.2=0.1mm"  # any fault: the injection's code is the same


def variants() -> list[tuple[str, bool]]:
    """(estimator family, faults injected) of every loop, in the order they are best compiled:
    the plain loop first (it compiles every kernel the others share), then the longest to
    compile (the anchors' family holds two filters; faults add little to a compiled loop)."""
    from shaketable.estimators.dispatch import FAMILY_DTYPES

    families = list(FAMILY_DTYPES)
    first, others = families[0], families[:0:-1]
    return [(first, False), *((f, False) for f in others), *((f, True) for f in families)]


def _name(family: str, faulted: bool) -> str:
    return f"estimator family {family}" + (" with faults" if faulted else "")


def compile_variant(family: str, faulted: bool = False) -> float:
    """A one-second FSMC run with ``family``'s plain filter (and a fault when ``faulted``):
    compiles its loop; without faults, the rig path's controller side and the timed controller
    step of ``compare``'s and ``bench``'s step costs as well. Returns the seconds it took."""
    from types import SimpleNamespace

    import numpy as np

    from shaketable.estimators.dispatch import FAMILY_EXAMPLE
    from shaketable.rig.rtloop import warm_kernels
    from shaketable.sim.config import load_config
    from shaketable.sim.faults import parse_fault
    from shaketable.sim.runner import simulate
    from shaketable.sim.timing import INPUT_ROW, control_step_cost_us

    start = time.perf_counter()
    t = np.arange(0.0, 1.0, 1e-3)
    x = 1e-3 * np.sin(2 * np.pi * t) ** 2
    ref = SimpleNamespace(x_m=x, v_m_s=np.gradient(x, 1e-3),
                          a_m_s2=np.gradient(np.gradient(x, 1e-3), 1e-3))
    estimator = FAMILY_EXAMPLE[family]
    cfg = load_config()
    simulate(ref, cfg, controller="fsmc", estimator=estimator,
             faults=[parse_fault(FAULT)] if faulted else (), compile_alongside=True)
    if not faulted:
        warm_kernels(cfg, "fsmc", estimator, "model")
        # The inputs' values do not matter to the compile: zeros.
        control_step_cost_us("fsmc", estimator, cfg, np.zeros((2, INPUT_ROW.n)), batch=1,
                             repeats=1)
    return time.perf_counter() - start


def warm_metrics() -> None:
    """Compile the recursions of a run's metrics (band-pass, response spectra), which no loop
    holds, so that the first run after warmup compiles nothing."""
    from shaketable.metrics.recursions import warm

    warm()


def _filter_inputs():
    """(filter arrays, input, measurement) of the EKF as the loops pass them, for compiling
    the filters' steps from here with the loops' argument types (the loops then load them)."""
    import numpy as np

    from shaketable.estimators import make_estimator_from_config
    from shaketable.estimators.bundles import FilterArrays, Measurement
    from shaketable.sim.config import load_config

    est = make_estimator_from_config("ekf", load_config())
    no_sample = Measurement(np.zeros(3), np.zeros(3), np.zeros(3))  # mask 0: predict only
    return FilterArrays(est.p, est.x, est.P, est.Q, est.R, est.aux), np.zeros(3), no_sample


def warm_ekf_steps() -> None:
    """Compile the EKF's step and the two anchors built on it (Sage-Husa, VB-AKF)."""
    from shaketable.estimators.dispatch import ekf_step, sage_husa_step, vb_akf_step

    f, u, meas = _filter_inputs()
    ekf_step(f, u, meas, False)
    sage_husa_step(f, u, meas)
    vb_akf_step(f, u, meas)


def warm_ukf_step() -> None:
    """Compile the UKF's step. After :func:`warm_ekf_steps` in the same process: the kernels
    both steps hold (the common update, the linear algebra, the adaptive law, the fault
    detector) are then loaded, and the UKF's own part compiles in 10-12 s of CPU instead of
    24-26 s."""
    from shaketable.estimators.dispatch import ukf_step

    ukf_step(*_filter_inputs(), False)


def warm_filters() -> None:
    """Compile :func:`~shaketable.estimators.estimate_step`, which holds every filter's step
    (the estimator is a run-time value there): on the steps compiled by
    :func:`warm_ekf_steps` and :func:`warm_ukf_step`, it compiles only itself."""
    import numpy as np

    from shaketable.estimators.dispatch import EST, estimate_step

    estimate_step(EST.EKF, *_filter_inputs(), np.zeros(5))


def warm_reference() -> None:
    """Process the record of ``shaketable run`` with no option (Kobe, whole, at 1 kHz) into the
    reference cache (motions/reference_cache.py): the first run after warmup then neither
    processes it nor imports the SciPy packages that do. Another record or crop is processed
    by its first run."""
    from shaketable.motions.library import DEFAULT
    from shaketable.sim.config import load_config
    from shaketable.sim.reference import prepare_reference

    prepare_reference(DEFAULT, load_config())


# Beside the plain loop, in a process of their own (warm's ``beside``): the filters' steps,
# which none of its kernels holds, one after the other so that the UKF's loads what it shares
# with the EKF's (compiled from an empty cache: about 45 s of CPU against the plain loop's 30);
# here once that loop is done (``then``), while they go on: a run's metrics and the default
# record; the dispatch over every filter once the others are merged (``during``).
BESIDE = (warm_ekf_steps, warm_ukf_step)
THEN = (warm_metrics, warm_reference)
DURING = (warm_filters,)


def _child() -> None:
    """A worker process: compile each ``FAMILY[:faults]`` of each line read from stdin, a
    line on stdout after each, until stdin closes."""
    for line in sys.stdin:
        for spec in line.split():
            family, _, faults = spec.partition(":")
            seconds = compile_variant(family, bool(faults))
            print(f"{spec} {seconds:.1f}", flush=True)


_CHILD = "from shaketable.cli.warmup import _child; _child()"


def _spec(family: str, faulted: bool) -> str:
    return family + (":faults" if faulted else "")


def _call() -> None:
    """A process compiling beside the first loop: each ``module:function`` of its arguments,
    called in turn."""
    import importlib

    for name in sys.argv[1:]:
        module, _, function = name.partition(":")
        getattr(importlib.import_module(module), function)()


_CALL = "from shaketable.cli.warmup import _call; _call()"


def _start(code: str, args: list[str], cache: Path, err: Path, path: Sequence[str] = (),
           **popen) -> subprocess.Popen:
    """A Python process running ``code`` with its kernels cached in ``cache`` (a private copy
    of the cache), its standard error in ``err``, ``path`` ahead of its module search path."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    if path:
        env["PYTHONPATH"] = os.pathsep.join([*path, *filter(None, [env.get("PYTHONPATH")])])
    with open(err, "w") as stream:
        return subprocess.Popen([sys.executable, "-c", code, *args], env=env, text=True,
                                stderr=stream, **popen)


def _ended(p: subprocess.Popen, err: Path) -> None:
    if p.wait() != 0:
        why = err.read_text()[-2000:]
        raise RuntimeError(f"a warmup process failed (exit {p.returncode}): {why}")


def _named(fn: Callable[[], None]) -> tuple[str, str]:
    """(``module:function``, the folder ``module`` is imported from) of a module-level
    function, for a process of its own to call."""
    import importlib.util

    if fn.__module__ == "__main__":
        raise ValueError(f"{fn.__qualname__} is __main__'s: another process cannot import it "
                         "by that name; import its module by its own name and pass its function")
    spec = importlib.util.find_spec(fn.__module__)
    assert spec is not None and spec.origin is not None, fn
    folder = Path(spec.origin).parents[fn.__module__.count(".") + (
        spec.submodule_search_locations is not None)]
    return f"{fn.__module__}:{fn.__qualname__}", str(folder)


Work = Sequence[Callable[[], None]]


def warm(todo: list[tuple[str, bool]], jobs: int = 2,
         done: Callable[[str, bool], None] = lambda family, faulted: None,
         beside: Work = (), then: Work = (), during: Work = (), after: Work = ()) -> None:
    """Compile the loops ``todo``, calling ``done`` after each, and other kernels.

    The first loop here, and meanwhile, if it is not in the cache yet, the functions
    ``beside`` (module-level; work that needs no kernel of that loop, such as kernels no loop
    holds) in a process of their own (else here, after it); ``then`` here once the first loop
    is compiled, while ``beside``'s process goes on (work on that loop's kernels and on none of
    ``beside``'s). Then the loops not yet in the cache in ``jobs`` processes (each takes the
    next family's loops when it is done with one's: a family's loops share its filter's
    kernels), and meanwhile here those in the cache (they load) and ``during`` (work on the
    first loop's and ``beside``'s kernels, and on no other loop's). Each process compiles into
    a private copy of the cache, merged in when it has ended, so that no two processes write
    one index (numba issue 4807). ``after`` runs here at the end, when every loop's kernels
    are in the cache: what it compiles on top of them is then compiled once."""
    from shaketable._numba_cache import loop_is_compiled
    from shaketable._numba_merge import cache_dir, merge_cache
    from shaketable.estimators.dispatch import FAMILY_EXAMPLE
    from shaketable.sim.runner import loop_variant

    # ``done`` is called here and by the thread that hands out the loop processes' work
    lock = threading.Lock()

    def report(family: str, faulted: bool) -> None:
        with lock:
            done(family, faulted)

    def here(variants: list[tuple[str, bool]]) -> None:
        for family, faulted in variants:
            compile_variant(family, faulted)
            report(family, faulted)

    def call(work: Work) -> None:
        for fn in work:
            fn()

    def compiled(variant: tuple[str, bool]) -> bool:
        return loop_is_compiled(loop_variant(FAMILY_EXAMPLE[variant[0]], variant[1]))

    root = cache_dir()
    parallel = jobs > 1 and root is not None
    with tempfile.TemporaryDirectory(prefix="shaketable-warmup-") as tmp:
        side = None
        if beside and parallel and not (todo and compiled(todo[0])):
            named = [_named(fn) for fn in beside]
            private, err = Path(tmp) / "beside", Path(tmp) / "beside.stderr"
            root.mkdir(parents=True, exist_ok=True)  # a first use: nothing cached yet
            shutil.copytree(root, private)
            side = (_start(_CALL, [name for name, _ in named], private, err,
                           list(dict.fromkeys(folder for _, folder in named))), err, private)
        here(todo[:1])
        call(then)
        if side is not None:
            _ended(side[0], side[1])
            merge_cache(side[2], root)
        else:
            call(beside)
        pending = [v for v in todo[1:] if not compiled(v)]
        cached = [v for v in todo[1:] if v not in pending]
        families = list(dict.fromkeys(family for family, _ in pending))
        units = [[v for v in pending if v[0] == family] for family in families]
        if not parallel or len(units) <= 1:
            call(during)
            here(cached + pending)
        else:
            def meanwhile() -> None:
                here(cached)
                call(during)

            _in_processes(units, jobs, Path(tmp), root, report, meanwhile)
    call(after)


def _in_processes(units: list[list[tuple[str, bool]]], jobs: int, tmp: Path, root: Path,
                  done: Callable[[str, bool], None], meanwhile: Callable[[], None]) -> None:
    """Compile the loops of ``units`` in ``jobs`` processes, each in a private copy of the
    cache ``root``, merged in when they have all ended; ``meanwhile`` runs here."""
    from shaketable._numba_merge import merge_cache

    units = list(units)
    procs = []
    for i in range(min(jobs, len(units))):
        private = tmp / str(i)
        shutil.copytree(root, private)
        procs.append((private, tmp / f"{i}.stderr",
                      _start(_CHILD, [], private, tmp / f"{i}.stderr",
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE)))
    outstanding: dict[int, int] = {}

    def hand_out(p: subprocess.Popen) -> None:
        assert p.stdin is not None
        with contextlib.suppress(BrokenPipeError):  # it died: its exit code says so
            if units:
                unit = units.pop(0)
                outstanding[p.pid] = len(unit)
                p.stdin.write(" ".join(_spec(*v) for v in unit) + "\n")
                p.stdin.flush()
            else:
                p.stdin.close()

    # One reader thread per process: a line a process writes is never left in a buffered
    # reader that a selector would not wake for again (each unit gives several lines).
    lines: queue.Queue = queue.Queue()

    def read(p: subprocess.Popen) -> None:
        assert p.stdout is not None
        for line in p.stdout:
            lines.put((p, line))
        lines.put((p, None))

    failed: list[BaseException] = []

    def hand_out_as_they_finish() -> None:
        running = len(procs)
        try:
            while running:
                p, line = lines.get()
                if line is None:
                    running -= 1
                    continue
                family, _, faults = line.split()[0].partition(":")
                done(family, bool(faults))
                outstanding[p.pid] -= 1
                if not outstanding[p.pid]:
                    hand_out(p)
        except BaseException as exc:  # re-raised in the main thread, after the join
            failed.append(exc)
            units.clear()
            for *_, q in procs:  # no process waits for a unit that will not come
                with contextlib.suppress(OSError, ValueError):
                    q.stdin.close()

    for *_, p in procs:
        hand_out(p)
        threading.Thread(target=read, args=(p,), daemon=True).start()
    # The next unit goes out as soon as a process is done with one, while ``meanwhile`` runs.
    dispatcher = threading.Thread(target=hand_out_as_they_finish, daemon=True)
    dispatcher.start()
    try:
        meanwhile()
        dispatcher.join()
        if failed:
            raise failed[0]
    except BaseException:
        for *_, p in procs:
            p.kill()
        raise
    for _, err, p in procs:
        _ended(p, err)
    for private, *_ in procs:
        merge_cache(private, root)


def warmup(
    quiet: bool = typer.Option(False, "--quiet", help="Print nothing but errors."),
    jobs: int = typer.Option(2, "--jobs", min=1, help="Processes compiling at once."),
) -> None:
    """Compile the loop of every estimator family, with and without injected faults, and
    process the default run's record, so that later runs start at once."""
    start = time.perf_counter()
    todo = variants()
    count = [0]

    def done(family: str, faulted: bool) -> None:
        count[0] += 1
        if quiet:
            return
        elapsed = time.perf_counter() - start
        bar = "#" * (20 * count[0] // len(todo))
        sys.stderr.write(f"\rloop with {_name(family, faulted)}: ready ({elapsed:.1f} s)"
                         + " " * 20 + "\n")
        sys.stderr.write(f"warmup [{bar:<20}] {count[0]}/{len(todo)} loops, {elapsed:.0f} s")
        sys.stderr.flush()

    warm(todo, jobs, done, beside=BESIDE, then=THEN, during=DURING)
    if not quiet:
        sys.stderr.write("\n")
