"""Rainbow and Rainbow minus each of its six components (Hessel et al. 2018, Figure 4's
idea, at classic-control scale; issue 27).

    OPENBLAS_NUM_THREADS=1 nice -n 10 python benchmarks/rainbow_ablation.py
        [--envs CartPole-v1 Acrobot-v1 MountainCar-v0 LunarLander-v3] [--seeds 0-4]
        [--steps N] [--variants ...] [--set FIELD=VALUE ...] [--jobs 2] [--report] [--log FILE]

Per env, per seed: ``dqn`` is the env's DQN recipe, ``qr`` and ``c51`` that recipe with
QR-DQN's or C51's head (``qlearn.envs.recipes.QR_DQN``, ``C51``: what ``--env ID
--distributional qr|c51`` gives), for comparison; ``rainbow`` is ``--rainbow`` over
the env's DQN recipe (``qlearn.dqn.default_config(env, rainbow=True)``, settings in
qlearn/envs/recipes.py, ``RAINBOW``), and each ``no-X`` is that with one component taken
out, the way Hessel et al. take it out (``--set FIELD=VALUE ...`` puts config fields over
every variant, to try a setting: give it its own ``--log``):

- ``no-double``: max_a' over the target net's own values (``double=False``);
- ``no-dueling``: a plain head (``dueling=False``);
- ``no-prioritized``: uniform replay (``prioritized=False``);
- ``no-n-step``: one-step targets (``n_step=1``);
- ``no-noisy``: plain layers and the recipe's epsilon-greedy schedule (``noisy=False``);
- ``no-distributional``: one Q-value per action and the recipe's loss
  (``distributional="none"``).

Measured per run: the greedy score at the end (mean return of 100 episodes from reset seed
10000 + seed, on the mean weights of a noisy net, as the recipes are scored); a greedy
evaluation of 10 episodes (from reset seed 20000 + seed + step) every tenth of the
budget, for the curves; the CPU seconds of training (the evaluations excluded). Each
finished run is appended to benchmarks/results/rainbow_ablation.jsonl, or ``--log FILE``
there (one file per set of recipe settings tried: rows are keyed by env, variant, seed and
steps only; an interrupted sweep keeps what it did; delete the file to start over); the
tables and benchmarks/results/rainbow_ablation.png come from its rows for the envs,
variants, seeds and budget asked for. ``--report`` only prints and draws. Each process is
single-threaded.
"""

import argparse
import dataclasses
import json
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before NumPy loads BLAS

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from grid_runs import machine_line, run_logged  # noqa: E402  (this folder's)

from qlearn.dqn import DQNConfig, default_config, greedy_evaluate, train  # noqa: E402
from qlearn.envs import make  # noqa: E402
from qlearn.envs.recipes import C51, QR_DQN  # noqa: E402
from qlearn.harness.run import Run, TrainingDiverged  # noqa: E402

RESULTS = Path(__file__).parent / "results"
EVAL_EPISODES, EVAL_SEED = 100, 10_000
CURVE_EPISODES, CURVE_SEED = 10, 20_000
ENVS = ("CartPole-v1", "Acrobot-v1", "MountainCar-v0", "LunarLander-v3")


def base_config(name, env_id):
    """Rainbow over the env's DQN recipe, or for ``dqn`` and ``qr`` the recipe alone."""
    return default_config(env_id, rainbow=name not in ("dqn", "qr", "c51"))


def variant_settings(name, env_id):
    """The config fields a variant changes from its :func:`base_config`."""
    recipe = default_config(env_id)  # without Rainbow: the recipe's own epsilon
    return {
        "dqn": {},
        "qr": QR_DQN.get(env_id, dict(distributional="qr")),  # no recipe: the head alone
        "c51": C51.get(env_id, dict(distributional="c51")),
        "rainbow": {},
        "no-double": dict(double=False),
        "no-dueling": dict(dueling=False),
        "no-prioritized": dict(prioritized=False),
        "no-n-step": dict(n_step=1),
        "no-noisy": dict(noisy=False, epsilon=recipe.epsilon),
        "no-distributional": dict(distributional="none"),  # the recipe's loss (mse, huber)
    }[name]


VARIANTS = (
    "dqn",
    "qr",
    "c51",
    "rainbow",
    "no-double",
    "no-dueling",
    "no-prioritized",
    "no-n-step",
    "no-noisy",
    "no-distributional",
)


def one_run(task):
    """Train one (env, variant, seed, steps); returns its row."""
    env_id, variant, seed, steps, extra = task
    settings = variant_settings(variant, env_id) | extra | dict(steps=steps)
    eval_every = steps // 10
    curve, holder, eval_cpu = [], {}, [0.0]

    def probe(env_steps, agent):
        holder["agent"] = agent
        if env_steps % eval_every == 0:
            c0 = time.process_time()
            returns = greedy_evaluate(
                agent, make(env_id), CURVE_EPISODES, CURVE_SEED + seed + env_steps
            )
            curve.append((env_steps, float(returns.mean())))
            eval_cpu[0] += time.process_time() - c0

    c0 = time.process_time()
    diverged = False
    try:
        train(
            make(env_id),
            base_config(variant, env_id),
            seed,
            run=Run(callback=probe),
            **settings,
        )
    except TrainingDiverged:
        diverged = True
    cpu = time.process_time() - c0 - eval_cpu[0]
    returns = greedy_evaluate(holder["agent"], make(env_id), EVAL_EPISODES, EVAL_SEED + seed)
    return dict(
        env=env_id,
        variant=variant,
        seed=seed,
        steps=steps,
        settings=settings,
        score=float(returns.mean()),
        curve=curve,
        diverged=diverged,
        cpu_seconds=cpu,
    )


def overrides(pairs):
    """``["quantiles=10", "gamma=0.999"]`` as config fields: a str field (lr, epsilon)
    keeps its text, any other is read as JSON (``hidden=[256,256]``)."""
    kinds = {f.name: f.type for f in dataclasses.fields(DQNConfig)}
    out = {}
    for pair in pairs:
        name, sep, value = pair.partition("=")
        if not sep or name not in kinds:
            raise ValueError(f"--set {pair!r}: expected FIELD=VALUE with FIELD a DQNConfig field")
        out[name] = value if kinds[name] in (str, "str") else json.loads(value)
    return out


def seed_list(text):
    out = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += range(int(lo), int(hi or lo) + 1)
    return out


def load(path, envs, variants, seeds, steps):
    rows = [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []
    return [
        r
        for r in rows
        if r["env"] in envs
        and r["variant"] in variants
        and r["seed"] in seeds
        and r["steps"] == steps.get(r["env"], default_config(r["env"]).steps)
    ]


def table(rows, env_id, variants):
    """The markdown table of one env: greedy scores per variant, and against Rainbow."""
    mine = [r for r in rows if r["env"] == env_id]
    if not mine:
        return ""
    base = np.median([r["score"] for r in mine if r["variant"] == "rainbow"] or [np.nan])
    lines = [
        f"{env_id}, {mine[0]['steps']:,} env steps, greedy score (100 episodes) per seed:",
        "",
        "| variant | seeds | median | IQR | min | max | median - rainbow's | scores by seed "
        "| CPU s median |",
        "| --- " * 9 + "|",
    ]
    for v in variants:
        r = sorted((x for x in mine if x["variant"] == v), key=lambda x: x["seed"])
        if not r:
            continue
        s = np.array([x["score"] for x in r])
        q25, q75 = np.percentile(s, [25, 75])
        by_seed = ", ".join(f"{x['score']:.0f}" + ("(nan)" if x["diverged"] else "") for x in r)
        cpu = np.median([x["cpu_seconds"] for x in r])
        lines.append(
            f"| {v} | {len(r)} | {np.median(s):.1f} | {q25:.1f} to {q75:.1f} | {s.min():.1f} "
            f"| {s.max():.1f} | {'' if np.isnan(base) else f'{np.median(s) - base:+.1f}'} "
            f"| {by_seed} | {cpu:.1f} |"
        )
    return "\n".join(lines)


def figure(rows, envs, variants, path):
    """Per env (a row): left, the final greedy score of each seed per variant (dots, the bar
    their median); right, the periodic greedy evaluations, median over seeds and their
    range, per variant (Hessel et al.'s Figure 4 draws such curves)."""
    import matplotlib.pyplot as plt

    envs = [e for e in envs if any(r["env"] == e for r in rows)]
    fig, axes = plt.subplots(len(envs), 2, figsize=(13, 4.5 * len(envs)), squeeze=False)
    jitter = np.random.default_rng(0)
    for row, env_id in enumerate(envs):
        mine = [r for r in rows if r["env"] == env_id]
        shown = [v for v in variants if any(r["variant"] == v for r in mine)]
        ax = axes[row, 0]
        for i, v in enumerate(shown):
            y = np.array([r["score"] for r in mine if r["variant"] == v])
            ax.plot(i + jitter.uniform(-0.15, 0.15, len(y)), y, "o", color=f"C{i}", alpha=0.6)
            ax.plot([i - 0.3, i + 0.3], [np.median(y)] * 2, "k-", linewidth=2)
        ax.set_xticks(range(len(shown)), shown, rotation=20)
        ax.set(ylabel="greedy score (100 episodes)", title=f"{env_id}: one dot a seed")
        ax = axes[row, 1]
        for i, v in enumerate(shown):
            curves = [r["curve"] for r in mine if r["variant"] == v]
            n = min(len(c) for c in curves)
            x = np.array([p[0] for p in curves[0][:n]])
            y = np.array([[p[1] for p in c[:n]] for c in curves])  # (seeds, points)
            style = dict(color=f"C{i}", linewidth=2.5 if v == "rainbow" else 1.2)
            ax.plot(x, np.median(y, axis=0), label=v, **style)
            ax.fill_between(x, y.min(axis=0), y.max(axis=0), color=f"C{i}", alpha=0.08)
        ax.set(
            xlabel="env steps",
            ylabel="greedy score (10 episodes)",
            title=f"{env_id}: median over seeds, shaded their range",
        )
        ax.legend(fontsize=8)
    fig.suptitle("Rainbow, and Rainbow without each component")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def describe(r):
    return (
        f"{r['env']:>12} {r['variant']:>18} seed {r['seed']}: score {r['score']:7.1f}, "
        f"{r['cpu_seconds']:5.1f} CPU s"
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--envs", nargs="+", default=["CartPole-v1"], choices=list(ENVS))
    parser.add_argument("--seeds", default="0-4", help="seeds [default: 0-4]")
    parser.add_argument("--steps", type=int, help="env steps per run [default: the recipe's]")
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    parser.add_argument("--set", nargs="+", default=[], help="FIELD=VALUE over every variant")
    parser.add_argument("--jobs", type=int, default=1, help="processes [default: 1]")
    parser.add_argument("--report", action="store_true", help="only the tables and figure")
    parser.add_argument(
        "--log", default="rainbow_ablation.jsonl", help="rows file in benchmarks/results/"
    )
    args = parser.parse_args()
    log, seeds, extra = RESULTS / args.log, seed_list(args.seeds), overrides(args.set)
    steps = {e: args.steps or default_config(e).steps for e in args.envs}
    RESULTS.mkdir(parents=True, exist_ok=True)
    print(machine_line(args.jobs), flush=True)
    if not args.report:
        done = {
            (r["env"], r["variant"], r["seed"])
            for r in load(log, args.envs, VARIANTS, seeds, steps)
        }
        tasks = [
            (e, v, s, steps[e], extra)
            for e in args.envs
            for s in seeds
            for v in args.variants
            if (e, v, s) not in done
        ]
        run_logged(one_run, tasks, log, args.jobs, describe)
    rows = load(log, args.envs, args.variants, seeds, steps)
    if not rows:
        sys.exit(f"no runs in {log} for these envs, variants and seeds: run without --report")
    for env_id in args.envs:
        print("\n" + table(rows, env_id, args.variants))
    figure(rows, args.envs, args.variants, RESULTS / "rainbow_ablation.png")
    print(f"\nfigure: {RESULTS / 'rainbow_ablation.png'}")


if __name__ == "__main__":
    main()
