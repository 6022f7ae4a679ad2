"""What the grid benchmarks (deadly_triad.py, rainbow_ablation.py) share: the machine line
they print first, and running a list of tasks, each finished run appended to a JSON-lines
log as it ends, so that an interrupted sweep keeps what it did."""

import json
import os
import platform
from multiprocessing import Pool

import gymnasium as gym
import numpy as np


def machine_line(jobs):
    """The line that says where and how the numbers were made."""
    return (
        f"machine: {platform.machine()}, {os.cpu_count()} cores; numpy {np.__version__}; "
        f"gymnasium {gym.__version__}; OPENBLAS_NUM_THREADS="
        f"{os.environ.get('OPENBLAS_NUM_THREADS')}; jobs {jobs}"
    )


def run_logged(one_run, tasks, log, jobs, describe):
    """``one_run(task)`` for every task (``jobs`` processes at a time), each result a JSON
    line appended to ``log`` as it ends and ``describe(result)`` printed."""
    pool = Pool(jobs) if jobs > 1 else None
    results = pool.imap_unordered(one_run, tasks) if pool else map(one_run, tasks)
    for r in results:
        with log.open("a") as f:
            f.write(json.dumps(r) + "\n")
        print(describe(r), flush=True)
    if pool:
        pool.close()
