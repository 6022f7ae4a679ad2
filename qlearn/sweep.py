"""Sweeps: a grid of settings x seeds, each cell an ordinary run folder, run side by side.

    python -m qlearn sweep dqn --env Acrobot-v1 --seeds 0-4 --grid lr=1e-3,2.3e-3 n_step=1,20

makes ``OUT/lr=1e-3_n_step=1/seed0/`` ... ``OUT/lr=2.3e-3_n_step=20/seed4/``: 2 x 2 settings
x 5 seeds = 20 runs, each the folder ``python -m qlearn train`` writes, because each cell
*is* that command (:func:`command`), run in its own process, ``jobs`` at a time. So a sweep
that was stopped (Ctrl-C saves every running cell) or crashed continues when the same
command is given again: finished cells are skipped, half-finished ones resumed with
``train --resume``. ``--print-commands`` prints those command lines instead, for a cluster
scheduler to run. A cell that fails (a bad setting, divergence) is reported in the summary
with its message; the others go on.

The summary gives, per setting, the median, the interquartile range (IQR = q75 - q25), the
min and the max over seeds of the greedy evaluation score (``eval_mean_return`` of each
run): with 3-5 seeds, two settings whose seed ranges overlap have not been told apart.
"""

import csv
import io
import itertools
import json
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from qlearn import checkpoint, experiment, runs
from qlearn.config import to_dict
from qlearn.plots import moving_mean


@dataclass
class Cell:
    """One run of the sweep: a setting (its grid values) and a seed."""

    setting: str  # e.g. "lr=1e-3 n_step=20"; "default" for an empty grid
    seed: int
    out: Path  # its run folder
    args: list  # the arguments of ``python -m qlearn train`` that make it
    config: object  # the checked config it will run with


def parse_seeds(text):
    """``"0-4"`` -> [0, 1, 2, 3, 4]; ``"0,2,7"`` and ``"0-2,9"`` also work."""
    seeds = []
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m or (m[2] is not None and int(m[2]) < int(m[1])):
            raise ValueError(f"--seeds {text!r}: expected integers >= 0 like 0-4 or 0,2,7")
        seeds += range(int(m[1]), int(m[2] or m[1]) + 1)
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds {text!r} names a seed twice")
    return seeds


def split_values(text):
    """Split on commas outside brackets: ``"[64],[64,64]"`` -> ``["[64]", "[64,64]"]``,
    ``"linear(1,0.1,5000),0.1"`` -> ``["linear(1,0.1,5000)", "0.1"]``."""
    values, depth, start = [], 0, 0
    for i, ch in enumerate(text):
        depth += ch in "([{"
        depth -= ch in ")]}"
        if ch == "," and depth == 0:
            values.append(text[start:i])
            start = i + 1
    return values + [text[start:]]


def parse_value(f, text):
    """Text -> a value of config field ``f``'s type (its range is checked later, when the
    config is built)."""
    try:
        if f.type is bool:
            return {"true": True, "1": True, "false": False, "0": False}[text.lower()]
        if f.type is int:
            number = float(text)  # 1e5 is an integer too
            if number != int(number):
                raise ValueError
            return int(number)
        if f.type is float:
            return float(text)
        if f.type is list:
            return json.loads(text if text.startswith("[") else f"[{text}]")
        if f.type is dict:
            return json.loads(text)
    except (KeyError, ValueError):
        kind = {
            bool: "true or false",
            int: "an integer",
            float: "a number",
            list: "a list like [64,64]",
            dict: "a JSON object",
        }[f.type]
        raise ValueError(f"--grid {f.name}={text}: {text!r} is not {kind}") from None
    return text


def parse_grid(cls, items):
    """``["lr=1e-3,2.3e-3", "n_step=1,20"]`` -> ``[("lr", [("1e-3", "1e-3"), ...]), ...]``:
    each setting with the (text, value) pairs of its values."""
    by_name = {f.name: f for f in fields(cls)}
    grid = []
    for item in items:
        name, sep, values = item.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or not values:
            raise ValueError(f"--grid {item!r}: expected NAME=VALUE1,VALUE2,...")
        if name not in by_name or name == "seed":
            hint = "; use --seeds for seeds" if name == "seed" else ""
            raise ValueError(
                f"--grid {item!r}: unknown setting {name!r}{hint}; valid: "
                f"{', '.join(n for n in by_name if n != 'seed')}"
            )
        if name in (n for n, _ in grid):
            raise ValueError(f"--grid names {name!r} twice; give all its values in one item")
        texts = split_values(values)
        grid.append((name, [(t, parse_value(by_name[name], t)) for t in texts]))
    return grid


def as_flag(name, value):
    """A config value as the ``train`` flag that gives it."""
    flag = f"--{name.replace('_', '-')}"
    if isinstance(value, bool):
        return [flag if value else f"--no-{name.replace('_', '-')}"]
    if isinstance(value, list):
        return [flag, ",".join(str(v) for v in value)]
    if isinstance(value, dict):
        return [flag, json.dumps(value)]
    return [flag, str(value)]


def plan(algo, flags, grid, seeds, out, save_every=None):
    """Every cell of the grid x seeds, its config built and checked (a bad value raises
    here, before anything runs)."""
    base = [a for name, value in flags.items() for a in as_flag(name, value)]
    extra = [] if save_every is None else ["--save-every", str(save_every)]
    cells = []
    for combo in itertools.product(*[[(name, t, v) for t, v in vals] for name, vals in grid]):
        setting = " ".join(f"{name}={t}" for name, t, _ in combo) or "default"
        folder = re.sub(r"[^\w.=,+-]", "-", setting.replace(" ", "_"))
        values = {name: v for name, _, v in combo}
        for seed in seeds:
            try:
                config = experiment.resolve_config(algo, None, flags | values | {"seed": seed})
            except (ValueError, TypeError) as e:
                raise ValueError(f"{setting}: {e}") from None
            run_dir = Path(out) / folder / f"seed{seed}"
            args = [
                "train",
                algo,
                *base,
                *[a for n, t, _ in combo for a in as_flag(n, t)],
                "--seed",
                str(seed),
                "--out",
                str(run_dir),
                *extra,
            ]
            cells.append(Cell(setting, seed, run_dir, args, config))
    return cells


def state(cell):
    """``(state, message)`` of a cell's folder: "new", "done", "failed" (diverged),
    "resume" (stopped with a checkpoint to continue) or "restart" (crashed before its
    first checkpoint). A folder that holds another config raises ``ValueError``."""
    if not cell.out.is_dir() or not any(cell.out.iterdir()):
        return "new", ""
    try:
        saved = runs.read_json(cell.out / "config.json")
    except (OSError, ValueError):
        return "restart", ""
    mine = {"algo": saved.get("algo"), **to_dict(cell.config)}
    differ = sorted(k for k in set(saved) | set(mine) if saved.get(k) != mine.get(k))
    if differ:
        raise ValueError(
            f"{cell.out} holds a run with other settings ({', '.join(differ)}); "
            "choose another --out or remove it"
        )
    try:
        metrics = runs.read_json(cell.out / "metrics.json")
    except (OSError, ValueError):
        metrics = {}
    if "eval_mean_return" in metrics:
        return "done", ""
    if "diverged" in metrics:
        return "failed", metrics["diverged"]
    try:
        _, header = checkpoint.load(cell.out / "checkpoint.npz")
    except checkpoint.CheckpointError:
        return "restart", ""
    return ("resume", "") if "resume" in header else ("restart", "")


def command(cell, status):
    """The ``python -m qlearn ...`` arguments that bring the cell to "done"."""
    if status == "resume":
        return ["train", "--resume", str(cell.out)] + cell.args[cell.args.index("--out") + 2 :]
    return cell.args + (["--overwrite"] if status == "restart" else [])


def run(cells, jobs, log_dir, stream=None):
    """Run the unfinished cells, ``jobs`` processes at a time, printing progress. Returns
    ``{index: error message}`` of the cells that failed in this call, and whether it was
    stopped (Ctrl-C / SIGTERM: the running cells save themselves, the rest wait)."""
    todo, errors, durations, stream = [], {}, [], stream or sys.stdout
    for i, cell in enumerate(cells):
        status, message = state(cell)
        if status == "failed":
            errors[i] = message
        elif status != "done":
            todo.append((i, status))
    running, stopped, total = {}, False, len(cells)
    resumed = sum(status == "resume" for _, status in todo)
    print(
        f"{total - len(todo)} of {total} runs already finished; {resumed} to resume, "
        f"{len(todo) - resumed} to start",
        file=stream,
        flush=True,
    )

    def on_term(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, on_term)
    env = dict(os.environ, OPENBLAS_NUM_THREADS=os.environ.get("OPENBLAS_NUM_THREADS", "1"))
    Path(log_dir).mkdir(parents=True, exist_ok=True)
    try:
        while todo or running:
            while todo and len(running) < jobs and not stopped:
                i, status = todo.pop(0)
                log = open(
                    Path(log_dir) / f"{cells[i].out.parent.name}-seed{cells[i].seed}.log", "ab"
                )
                argv = [sys.executable, "-m", "qlearn", *command(cells[i], status)]
                proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=env)
                running[i] = (proc, log, time.perf_counter())
            time.sleep(0.1)
            for i, (proc, log, t0) in list(running.items()):
                if proc.poll() is None:
                    continue
                log.close()
                del running[i]
                durations.append(time.perf_counter() - t0)
                cell = cells[i]
                if proc.returncode == 0:
                    score = runs.read_json(cell.out / "metrics.json")["eval_mean_return"]
                    what = f"{score:.2f}"
                elif proc.returncode == 130:
                    what = "stopped, saved"
                else:
                    errors[i] = _last_error(log.name)
                    what = f"FAILED: {errors[i]}"
                left = len(todo)
                eta = np.mean(durations) * (left + len(running)) / jobs
                print(
                    f"[{total - left - len(running)} done | {len(running)} running | {left} "
                    f"left | ETA {_clock(eta)}] {cell.setting} seed {cell.seed}: {what} "
                    f"({durations[-1]:.0f} s)",
                    file=stream,
                    flush=True,
                )
    except KeyboardInterrupt:
        stopped = True
        print(
            f"stopping: waiting for {len(running)} running cell(s) to save",
            file=stream,
            flush=True,
        )
        for proc, _, _ in running.values():
            proc.send_signal(signal.SIGINT)
        for proc, log, _ in running.values():
            proc.wait()
            log.close()
    finally:
        signal.signal(signal.SIGTERM, previous)
    return errors, stopped


def _last_error(log_path):
    lines = Path(log_path).read_text(errors="replace").strip().splitlines() or ["no output"]
    errs = [ln for ln in lines if ln.startswith("qlearn: error:")]
    return (errs or lines)[-1].removeprefix("qlearn: error: ")[:300]


def _clock(seconds):
    seconds = int(round(seconds))
    return (
        f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"
        if seconds >= 3600
        else f"{seconds // 60}m{seconds % 60:02d}s"
    )


def summarize(cells, errors=None):
    """One row per setting: seeds run, finished, median / q25 / q75 / IQR / min / max of the
    greedy score over finished seeds, median wall seconds, and failures with messages."""
    rows = {}
    for i, cell in enumerate(cells):
        row = rows.setdefault(
            cell.setting,
            {"setting": cell.setting, "seeds": 0, "scores": [], "walls": [], "failed": []},
        )
        row["seeds"] += 1
        try:
            metrics = runs.read_json(cell.out / "metrics.json")
        except (OSError, ValueError):
            metrics = {}
        if "eval_mean_return" in metrics:
            row["scores"].append(metrics["eval_mean_return"])
            row["walls"].append(metrics.get("wall_seconds", float("nan")))
        elif errors and i in errors:
            row["failed"].append(f"seed {cell.seed}: {errors[i]}")
    table = []
    for row in rows.values():
        s = np.array(row.pop("scores"), float)
        walls = row.pop("walls")
        q25, q50, q75 = np.percentile(s, [25, 50, 75]) if len(s) else [np.nan] * 3
        table.append(
            row
            | {
                "finished": len(s),
                "median": q50,
                "q25": q25,
                "q75": q75,
                "iqr": q75 - q25,
                "min": s.min() if len(s) else np.nan,
                "max": s.max() if len(s) else np.nan,
                "wall_median": float(np.median(walls)) if walls else np.nan,
            }
        )
    return table


COLUMNS = [
    "setting",
    "seeds",
    "finished",
    "median",
    "q25",
    "q75",
    "iqr",
    "min",
    "max",
    "wall_median",
]


def write_summary(out, table):
    """``OUT/summary.csv`` and ``OUT/summary.md`` (a Markdown table, failures below it)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS + ["failed"])
    for row in table:
        w.writerow([row[c] for c in COLUMNS] + ["; ".join(row["failed"])])
    checkpoint.atomic_write(Path(out) / "summary.csv", lambda f: f.write(buf.getvalue().encode()))
    lines = [
        "| setting | seeds done | median | IQR (q25..q75) | min | max | wall s (median) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in table:
        lines.append(
            f"| {r['setting']} | {r['finished']}/{r['seeds']} | {r['median']:.2f} | "
            f"{r['iqr']:.2f} ({r['q25']:.2f}..{r['q75']:.2f}) | {r['min']:.2f} | "
            f"{r['max']:.2f} | {r['wall_median']:.1f} |"
        )
    failed = [f"- {r['setting']} {msg}" for r in table for msg in r["failed"]]
    text = "\n".join(lines + (["", "Failed:", *failed] if failed else [])) + "\n"
    checkpoint.atomic_write(Path(out) / "summary.md", lambda f: f.write(text.encode()))
    return text


def plot_sweep(cells, window=20, ax=None, points=200):
    """Learning curves against env steps: per setting the median over seeds of the
    ``window``-episode moving mean, and a band from the lowest to the highest seed."""
    if ax is None:
        fig = Figure(figsize=(7, 4), layout="constrained")
        ax = fig.subplots()
    curves = {}
    for cell in cells:
        try:
            with open(cell.out / "returns.csv") as f:
                rows = list(csv.DictReader(f))
        except OSError:
            continue
        if rows:
            steps = np.cumsum([int(r["length"]) for r in rows])
            curves.setdefault(cell.setting, []).append(
                (steps, moving_mean([float(r["return"]) for r in rows], window))
            )
    for setting, seed_curves in curves.items():
        x = np.linspace(0, max(s[-1] for s, _ in seed_curves), points)
        ys = np.stack([np.where(x <= s[-1], np.interp(x, s, y), np.nan) for s, y in seed_curves])
        keep = np.isfinite(ys).any(0) & (x >= min(s[0] for s, _ in seed_curves))
        with np.errstate(all="ignore"):
            mid, lo, hi = np.nanmedian(ys, 0), np.nanmin(ys, 0), np.nanmax(ys, 0)
        (line,) = ax.plot(x[keep], mid[keep], label=f"{setting} ({len(seed_curves)} seeds)")
        ax.fill_between(x[keep], lo[keep], hi[keep], color=line.get_color(), alpha=0.2)
    ax.set(xlabel="env steps", ylabel=f"return ({window}-episode mean)")
    if curves:
        ax.legend(loc="lower right", fontsize="small")
    ax.grid(alpha=0.3)
    return ax.figure


def print_commands(cells, stream=None):
    """The command line of every unfinished cell, one per line."""
    for cell in cells:
        status, _ = state(cell)
        stream = stream or sys.stdout
        if status not in ("done", "failed"):
            print(shlex.join(["python", "-m", "qlearn", *command(cell, status)]), file=stream)
