"""A Dask worker preload (`dask worker --preload FILE`) for tests/campaign/test_distributed.py.

The campaign's runs are held on their workers after they have run: the first run to finish,
on any worker, returns at once; every other waits until the file ``open`` appears in the
folder ``SHAKETABLE_TEST_GATE`` names. So the test can kill a worker while exactly one run is
stored and the others are in the workers' hands, however fast or busy the machine is. The run
itself is the campaign's own (``campaign.task.run_task``, looked up by name when a worker
unpickles a task, which is why replacing the module's attribute is enough).
"""

from __future__ import annotations

import functools
import os
import time
from pathlib import Path

import shaketable.campaign.task as task

GATE = Path(os.environ["SHAKETABLE_TEST_GATE"])
# Dask imports a preload again from its copy of the file: wrap the campaign's own function once.
_run_task = getattr(task.run_task, "__wrapped__", task.run_task)


@functools.wraps(_run_task)
def _held_run_task(*args, **kwargs):
    out = _run_task(*args, **kwargs)
    try:  # O_EXCL: one process among all the workers creates it, the first to get here
        os.close(os.open(GATE / "first", os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        while not (GATE / "open").exists():
            time.sleep(0.01)
    return out


task.run_task = _held_run_task
