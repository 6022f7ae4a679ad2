"""An adversarial pass over run folders (issue 32, point 5): not collected by pytest.

    python tests/adversarial_runs.py [--seed 0] [--quick]

Generates damaged files and faults from one seed and checks the two promises: whatever is
read is either used or refused in one line (a ``ValueError``, never another exception or a
traceback), and a run whose final writes fail stays resumable and resumes bit for bit.
Families of cases (counts with the default settings):

- checkpoint bytes: a real stopped checkpoint cut at random lengths, and with random bytes
  flipped, loaded and resumed (``experiment.resume``);
- resume states: one field of a real stopped run's resume state replaced by a random JSON
  value (wrong types, negatives, huge numbers, other generators), then resumed;
- returns.csv cut at every length, and with random bytes changed, read as ``plot`` does;
- metrics.json fields replaced by random JSON values, read as ``sweep`` does;
- final-write faults: an ``OSError`` at the k-th staged write or k-th rename of a
  finishing run (tabular and DQN), after which the folder must be resumable and resume
  to exactly the uninterrupted run.

It prints one line per family and a total; a failing case prints its details and the
script exits 1.
"""

import argparse
import contextlib
import io
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from qlearn.cli import experiment, run_folder  # noqa: E402
from qlearn.harness import checkpoint  # noqa: E402

TABULAR = {
    "env_kwargs": {"width": 4, "height": 3, "target": [3, 2], "start": None, "max_steps": 20},
    "episodes": 25,
    "eval_episodes": 3,
}
DQN = {
    "steps": 400,
    "learning_starts": 100,
    "train_every": 25,
    "gradient_steps": 2,
    "batch_size": 16,
    "hidden": [8],
    "prioritized": True,
    "eval_episodes": 2,
}
JUNK = [None, True, False, -1, 0, 1, 2**70, -(2**70), 1.5, float("nan"), "", "x", [], [1], {}]
JUNK += [{"a": 1}, "PCG64", 10**9, [[[]]], {"bit_generator": "PCG64"}]


class StopAt:
    k = None

    def __init__(self):
        self.polls, self.requested, self.doing = 0, False, ""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def __call__(self):
        self.polls += 1
        return StopAt.k is not None and self.polls >= StopAt.k


def quiet(call, *args, **kwargs):
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        return call(*args, **kwargs)


def one_line_refusal(call):
    """``"used"``, ``"refused"`` (a one-line ValueError) or the failure, in words."""
    try:
        quiet(call)
        return "used"
    except ValueError as e:
        return "refused" if "\n" not in str(e) else f"multi-line ValueError: {e!r}"
    except Exception as e:  # noqa: BLE001 - what this script hunts for
        return f"{type(e).__name__}: {e}"


def make_run(root, agent, settings, stop=None):
    out = root / f"{agent}-{'cut' if stop else 'full'}"
    config = experiment.resolve_config(agent, flags=settings)
    StopAt.k = stop
    quiet(experiment.start, agent, config, out)
    StopAt.k = None
    return out


def same_run(a, b):
    """The same arrays, header and returns.csv, but the wall clock (a resumed run's own)."""
    (x, hx), (y, hy) = checkpoint.load(a / "checkpoint.npz"), checkpoint.load(b / "checkpoint.npz")
    hx, hy = ({k: v for k, v in h.items() if k != "wall_seconds"} for h in (hx, hy))
    if sorted(x) != sorted(y) or hx != hy:
        return False
    if (a / "returns.csv").read_text() != (b / "returns.csv").read_text():
        return False
    return all(np.array_equal(x[n], y[n]) for n in x)


def copy(src, root, name):
    dst = root / name
    shutil.rmtree(dst, ignore_errors=True)
    shutil.copytree(src, dst)
    return dst


def checkpoint_bytes(rng, cut_run, root, n):
    data = (cut_run / "checkpoint.npz").read_bytes()
    for i in range(n):
        run = copy(cut_run, root, "bytes")
        blob = bytearray(data)
        if i % 2 == 0:
            blob = blob[: int(rng.integers(0, len(blob)))]
        else:
            for at in rng.integers(0, len(blob), size=int(rng.integers(1, 8))):
                blob[at] = int(rng.integers(0, 256))
        (run / "checkpoint.npz").write_bytes(bytes(blob))
        yield (
            f"checkpoint {'cut' if i % 2 == 0 else 'flipped'} #{i}",
            lambda run=run: experiment.resume(run),
        )


def resume_states(rng, cut_run, root, n):
    arrays, header = checkpoint.load(cut_run / "checkpoint.npz")
    paths = []

    def walk(value, path):
        if isinstance(value, dict):
            for k, v in value.items():
                paths.append(path + (k,))
                walk(v, path + (k,))

    walk(header["resume"], ())
    for _ in range(n):
        path = paths[int(rng.integers(len(paths)))]
        junk = JUNK[int(rng.integers(len(JUNK)))]
        resume = json.loads(json.dumps(header["resume"]))
        node = resume
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = junk
        run = copy(cut_run, root, "state")
        extra = {k: v for k, v in header.items() if k not in ("format_version", "resume")}
        try:
            checkpoint.save(run / "checkpoint.npz", arrays, resume=resume, **extra)
        except ValueError:
            continue  # NaN is not JSON qlearn writes: nothing to read
        yield f"resume.{'.'.join(path)}={junk!r}", lambda run=run: experiment.resume(run)


def returns_csvs(rng, full_run, n):
    text = (full_run / "returns.csv").read_bytes()
    for i in range(n):
        blob = bytearray(text)
        if i % 2 == 0:
            blob = blob[: int(rng.integers(0, len(blob)))]
        else:
            blob[int(rng.integers(len(blob)))] = int(rng.integers(0, 256))
        path = full_run.parent / "returns-case.csv"
        path.write_bytes(bytes(blob))
        yield f"returns.csv #{i}", lambda path=path: run_folder.read_returns_csv(path)


def metrics_files(rng, full_run, n):
    metrics = json.loads((full_run / "metrics.json").read_text())
    for _ in range(n):
        key = list(metrics)[int(rng.integers(len(metrics)))]
        junk = JUNK[int(rng.integers(len(JUNK)))]
        path = full_run.parent / "metrics-case.json"
        path.write_text(json.dumps(metrics | {key: junk}))
        yield f"metrics.json {key}={junk!r}", lambda path=path: run_folder.read_metrics(path)


def final_write_faults(rng, runs, root, n):
    """An OSError at a random staged write or rename of the final writes."""
    real_stage, real_replace = checkpoint.stage, os.replace
    for i in range(n):
        agent, cut, full = runs[i % len(runs)]
        run = copy(cut, root, f"fault-{agent}")
        which, k = ("stage", "replace")[i % 2], int(rng.integers(0, 4))

        def failing(real, calls=[0], k=k):  # noqa: B006 - one counter per case
            def call(*args):
                calls[0] += 1
                if calls[0] == k + 1:
                    raise OSError(28, "No space left on device")
                return real(*args)

            return call

        def case(run=run, full=full, which=which, failing=failing):
            if which == "stage":
                checkpoint.stage = failing(real_stage)
            else:
                checkpoint.os.replace = failing(real_replace)
            try:
                quiet(experiment.resume, run)
                failed = False
            except OSError:
                failed = True
            finally:
                checkpoint.stage, checkpoint.os.replace = real_stage, real_replace
            state = run_folder.status(run)[0]
            if failed and state != "resume":
                raise AssertionError(f"after the fault the folder is {state!r}, not resumable")
            if state == "resume":
                quiet(experiment.resume, run)
            if not same_run(full, run):
                raise AssertionError("the resumed run differs from the uninterrupted one")

        yield f"{agent}: OSError at {which} call {k + 1}", case


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="a tenth of the cases")
    args = parser.parse_args()
    # a stop at a chosen step stands in for Ctrl-C: set here, not at import, because
    # pytest's doctest collection imports this file into every worker of the suite
    experiment.StopOnSignal = StopAt
    rng = np.random.default_rng(args.seed)
    scale = 0.1 if args.quick else 1.0
    root = Path(tempfile.mkdtemp(prefix="qlearn-adversarial-"))
    os.chdir(root)
    tab_full, tab_cut = make_run(root, "tabular", TABULAR), make_run(root, "tabular", TABULAR, 97)
    dqn_full, dqn_cut = make_run(root, "dqn", DQN), make_run(root, "dqn", DQN, 263)
    runs = [("tabular", tab_cut, tab_full), ("dqn", dqn_cut, dqn_full)]
    families = {
        "checkpoint bytes (cut, flipped)": checkpoint_bytes(rng, tab_cut, root, int(60 * scale)),
        "resume-state fields": resume_states(rng, tab_cut, root, int(60 * scale)),
        "returns.csv (cut, changed)": returns_csvs(rng, tab_full, int(40 * scale)),
        "metrics.json fields": metrics_files(rng, tab_full, int(30 * scale)),
        "final-write faults": final_write_faults(rng, runs, root, int(24 * scale)),
    }
    total, failures = {"used": 0, "refused": 0, "failed": 0}, []
    for family, cases in families.items():
        counts = {"used": 0, "refused": 0, "failed": 0}
        for name, case in cases:
            outcome = one_line_refusal(case)
            if outcome in counts:
                counts[outcome] += 1
            else:
                counts["failed"] += 1
                failures.append(f"{family}: {name}: {outcome}")
        print(
            f"{family:34s} {sum(counts.values()):4d} cases: {counts['used']:4d} used, "
            f"{counts['refused']:4d} refused in one line, {counts['failed']:3d} failed"
        )
        for k in total:
            total[k] += counts[k]
    print(
        f"{'total':34s} {sum(total.values()):4d} cases: {total['used']:4d} used, "
        f"{total['refused']:4d} refused in one line, {total['failed']:3d} failed"
    )
    for failure in failures:
        print("FAILED", failure)
    shutil.rmtree(root, ignore_errors=True)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
