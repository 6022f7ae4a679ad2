"""How long ``python -m qlearn COMMAND`` takes to start: each command that draws nothing, in
one or two checkouts, the checkouts alternated run by run so that a shared machine's drift
falls on both.

    OPENBLAS_NUM_THREADS=1 python benchmarks/startup.py [--trees BEFORE AFTER] [--runs 9]

A tree is a checkout's folder (its ``qlearn/`` is put first on PYTHONPATH); the default is
this one. Printed: per command and tree the median wall and CPU seconds of the whole process
(children's CPU from ``os.wait4``), and with two trees the second's over the first's.
"""

import argparse
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

COMMANDS = [["--help"], ["check", "--help"], ["evaluate", "--help"], ["check", "huber_loss"]]


def one_run(tree, command):
    """(wall s, CPU s) of one ``python -m qlearn COMMAND`` from ``tree``."""
    env = os.environ | {"PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1"}
    t0 = time.perf_counter()
    process = subprocess.Popen(
        [sys.executable, "-m", "qlearn", *command],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    _, _, usage = os.wait4(process.pid, 0)
    return time.perf_counter() - t0, usage.ru_utime + usage.ru_stime


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    here = Path(__file__).resolve().parent.parent
    parser.add_argument("--trees", nargs="+", type=Path, default=[here])
    parser.add_argument("--runs", type=int, default=9)
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}")
    print("| command | " + " | ".join(f"{t.name} wall s, CPU s" for t in args.trees) + " |")
    print("| --- |" + " --- |" * len(args.trees))
    for command in COMMANDS:
        for tree in args.trees:  # a warm-up each: the files in the OS's cache
            one_run(tree, command)
        times = {tree: [] for tree in args.trees}
        for _ in range(args.runs):
            for tree in args.trees:
                times[tree].append(one_run(tree, command))
        cells = []
        for tree in args.trees:
            wall, cpu = np.median(times[tree], axis=0)
            cells.append(f"{wall:.2f}, {cpu:.2f}")
        if len(args.trees) == 2:
            first, second = (np.median(times[t], axis=0) for t in args.trees)
            cells[-1] += f" ({second[0] / first[0]:.2f}x, {second[1] / first[1]:.2f}x)"
        print(f"| `{' '.join(command)}` | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
