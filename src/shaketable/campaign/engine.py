"""The client side of a campaign on Dask distributed.

Runs already in the store are skipped before any cluster starts (a finished campaign reruns in
a moment). The rest are submitted record by record: the client prepares a record once, scatters
it to every worker (broadcast, so a dying worker does not take the only copy with it) and
submits that record's runs; each result is written to the store the moment it arrives.

Runs on an iterated drive depend on two tasks submitted before them (campaign/iteration.py):
the identification of their table setup, once per campaign, and the drive's iteration for the
record, once, both on the workers. A finished drive is written to the store as it arrives (a
rerun reuses it; a drive already there is scattered instead of iterated).

A worker that dies has its runs rescheduled by the scheduler on the others; a run whose workers
die ``ALLOWED_FAILURES + 1`` times (a run that kills its worker) ends as a recorded failure.
"""

from __future__ import annotations

import logging
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from shaketable.campaign.runs import RunSpec
from shaketable.campaign.store import ResultStore
from shaketable.errors import ConfigError

ALLOWED_FAILURES = 3  # dask's own default; set explicitly for the LocalCluster
# No dashboard; the scheduler still serves HTTP (health, metrics), by default on port 8787, so a
# second campaign on the machine warned that the port was taken: a free port of this host's.
LOCAL_SCHEDULER = {"dashboard": False, "dashboard_address": "127.0.0.1:0"}

Progress = Callable[[int, int, int], None]  # (finished, failed, to run)


@dataclass
class Outcome:
    runs_total: int
    runs_run: int = 0
    runs_skipped: int = 0
    failures: int = 0
    interrupted: bool = False
    wall_time_s: float = 0.0
    workers: int = 0
    errors: list[str] = field(default_factory=list)


def open_client(scheduler: str | None, workers: int) -> tuple[Any, Any]:
    """A client of the cluster at ``scheduler``, or of a new LocalCluster of ``workers``
    single-threaded processes (the loop is serial; threads would only contend for the GIL)."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout="20s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(
                f"--scheduler {scheduler!r}: no Dask scheduler answered ({exc}); start one with "
                "'dask scheduler' and give its tcp://HOST:PORT, or omit --scheduler"
            ) from None
    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, worker_dashboard_address=None,
                               scheduler_kwargs=LOCAL_SCHEDULER, silence_logs=logging.ERROR)
    client = Client(cluster)
    # Ctrl-C goes to the terminal's whole process group: the workers ignore it and leave it to
    # this process, which stops the runs and keeps what finished, instead of each printing a
    # KeyboardInterrupt traceback.
    client.run(_ignore_sigint)
    return client, cluster


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def pending_runs(runs: list[RunSpec], store: ResultStore) -> list[RunSpec]:
    """The runs not yet in the store, each key once, in definition order; a stored result
    that does not hold its run is removed, said on stderr, and its run is pending again."""
    for line in store.discard_invalid():
        sys.stderr.write(f"stored result discarded: {line}\n")
    done = store.done_keys()
    seen: set[str] = set()
    out = []
    for r in runs:
        if r.key not in done and r.key not in seen:
            seen.add(r.key)
            out.append(r)
    return out


def execute(runs: list[RunSpec], store: ResultStore, *, scheduler: str | None = None,
            workers: int = 1, progress: Progress | None = None) -> Outcome:
    """Run what is missing from ``store``; every result or failure is written as it comes."""
    from shaketable.campaign.iteration import identify_task, iterate_task
    from shaketable.campaign.references import prepare
    from shaketable.campaign.task import config_columns, run_task

    store.create()
    keys = {r.key for r in runs}
    todo = pending_runs(runs, store)
    outcome = Outcome(runs_total=len(keys), runs_skipped=len(keys) - len(todo))
    if not todo:
        return outcome
    started = time.perf_counter()
    client, cluster = open_client(scheduler, workers)
    futures: dict[Any, RunSpec] = {}
    finished = 0

    def report() -> None:
        if progress is not None:
            progress(finished, outcome.failures, len(todo))

    def fail(spec: RunSpec, error: str, detail: str = "") -> None:
        store.write_failure(spec.key, config_columns(spec), error, detail)
        outcome.failures += 1
        if len(outcome.errors) < 5:
            outcome.errors.append(f"{spec.record} {spec.config} seed {spec.seed}: {error}")

    try:
        from distributed import as_completed

        outcome.workers = len(client.scheduler_info().get("workers", {}))
        report()
        collected = as_completed()
        groups: dict[tuple, list[RunSpec]] = {}
        for r in todo:
            groups.setdefault(r.reference_key, []).append(r)
        from shaketable.sim.config import load_config

        local: dict[str | None, Any] = {}  # twin configurations, loaded once each
        configs: dict[str | None, Any] = {}  # ... and their futures on the workers
        identified: dict[str, Any] = {}  # identify_key -> future of the identification
        drives: dict[str, Any] = {}  # drive_key -> future (iterating or scattered from store)
        iterating: dict[str, Any] = {}  # drive_key -> future, written to the store when done

        def drive_for(spec: RunSpec, ref: Any, cfg: Any) -> Any:
            dk = spec.drive_key
            if dk in drives:
                return drives[dk]
            cached = store.read_drive(dk)
            if cached is not None:
                drives[dk] = client.scatter(cached, broadcast=True)
                return drives[dk]
            ik = spec.identify_key
            if ik not in identified:
                identified[ik] = client.submit(identify_task, spec, cfg,
                                               key=f"shaketable-identify-{ik}", pure=False)
            drives[dk] = iterating[dk] = client.submit(
                iterate_task, spec, ref, cfg, identified[ik],
                key=f"shaketable-drive-{dk}", pure=False)
            return drives[dk]

        def save_drives(block: bool) -> None:
            for dk, fut in list(iterating.items()):
                if block or fut.done():
                    try:
                        res = fut.result()
                    except Exception:  # its runs failed with the reason; nothing to keep
                        res = None
                    if res is not None and res.error is None:
                        store.write_drive(dk, res)
                    del iterating[dk]
        for group in groups.values():
            first = group[0]
            try:
                if first.config_path not in configs:
                    local[first.config_path] = load_config(first.config_path)
                    configs[first.config_path] = client.scatter(local[first.config_path],
                                                                broadcast=True)
                ref = client.scatter(prepare(first, local[first.config_path]), broadcast=True)
            except Exception as exc:  # an unreadable or unplayable record fails its runs
                for spec in group:
                    fail(spec, f"{type(exc).__name__}: {exc}")
                    finished += 1
                report()
                continue
            cfg_f = configs[first.config_path]
            for spec in group:
                drive = drive_for(spec, ref, cfg_f) if spec.iteration else None
                fut = client.submit(run_task, spec, ref, cfg_f, drive,
                                    key=f"shaketable-run-{spec.key}", pure=False)
                futures[fut] = spec
                collected.add(fut)
            finished += _drain(collected, futures, store, fail, block=False)
            save_drives(block=False)
            report()
        while futures:
            finished += _drain(collected, futures, store, fail, block=True)
            save_drives(block=False)
            report()
        save_drives(block=True)
    except KeyboardInterrupt:
        outcome.interrupted = True
        client.cancel(list(futures))
    finally:
        outcome.runs_run = finished - outcome.failures
        outcome.wall_time_s = time.perf_counter() - started
        client.close()
        if cluster is not None:
            cluster.close()
    return outcome


def _drain(collected, futures: dict[Any, RunSpec], store: ResultStore, fail, *, block: bool
           ) -> int:
    """Write every finished run (waiting for at least one when ``block``); how many."""
    batch = collected.next_batch(block=block)
    for fut in batch:
        spec = futures.pop(fut)
        try:
            out = fut.result()
        except Exception as exc:  # the scheduler gave up (KilledWorker) or lost its data
            fail(spec, f"{type(exc).__name__}: {exc}")
        else:
            if "error" in out:
                fail(spec, out["error"], out.get("traceback", ""))
            else:
                store.write_result(out["row"], out.get("signals"))
        fut.release()
    return len(batch)
