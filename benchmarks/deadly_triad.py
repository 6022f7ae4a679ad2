"""The deadly triad inside DQN: the recipe with its target network, its replay, or both
removed, and what that does to the greedy score and to the largest |Q| (issue 25, point 5).

    OPENBLAS_NUM_THREADS=1 nice -n 10 python benchmarks/deadly_triad.py
        [--envs CartPole-v1 Acrobot-v1] [--seeds 0-9] [--variants recipe no-target ...]
        [--jobs 2] [--report]

DQN bootstraps (the TD target), learns off-policy (from replayed epsilon-greedy data) and
approximates (a network): Sutton & Barto's deadly triad (section 11.3). van Hasselt et al.
(2018), "Deep Reinforcement Learning and the Deadly Triad", call Q-values that grow far
beyond any possible return *soft divergence*, and measured how often it comes when the
target network and replay are weakened. Here, per env (its recipe from
qlearn/envs/recipes.py and its budget), per seed:

- ``recipe``: the recipe as it is;
- ``no-target``: no target network, ``target_update_every=0``: every gradient step
  bootstraps on the online net as it is (``sync-every-step``, ``target_update_every=1``,
  is NOT that with these recipes: updates come in bursts between which the online net is
  still, so a sync every env step leaves each burst's targets from one frozen copy; on
  CartPole it is the recipe bit for bit);
- ``no-replay``: a buffer of one batch (``buffer_size = batch_size``): each update sees
  only the latest transitions;
- ``neither``: both removed.

Measured per run: the greedy score (mean return of 100 episodes from reset seed 10000 +
seed, as the recipes are scored), the largest |Q(s, a)| of the online network over the
states the agent visited (every ``PROBE_EVERY`` env steps the net is evaluated on all the
states visited since the last look), and the CPU seconds of training. Each finished run
is appended to benchmarks/results/deadly_triad.jsonl (so an interrupted run keeps what it
did; delete the file to start over); the tables and benchmarks/results/deadly_triad.png
come from every row in it for the envs and variants asked for. ``--report`` only redraws.
Processes run in parallel only with ``--jobs``; each is single-threaded.
"""

import argparse
import json
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before NumPy loads BLAS

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
from grid_runs import machine_line, run_logged  # noqa: E402  (this folder's)

from qlearn.dqn import default_config, greedy_evaluate, train  # noqa: E402
from qlearn.envs import make  # noqa: E402
from qlearn.harness.run import Run, TrainingDiverged  # noqa: E402

RESULTS = Path(__file__).parent / "results"
EVAL_EPISODES, EVAL_SEED, PROBE_EVERY = 100, 10_000, 250
ENVS = ("CartPole-v1", "Acrobot-v1")


def variant_settings(name, config):
    """The config fields a variant changes, given the env's recipe."""
    no_replay = dict(buffer_size=config.batch_size)
    return {
        "recipe": {},
        "sync-every-step": dict(target_update_every=1, tau=1.0),
        "no-target": dict(target_update_every=0),
        "no-replay": no_replay,
        "neither": dict(target_update_every=0, **no_replay),
    }[name]


VARIANTS = ("recipe", "sync-every-step", "no-target", "no-replay", "neither")


class Visited(gym.Wrapper):
    """Keeps every observation the agent sees, for the |Q| probe."""

    def __init__(self, env):
        super().__init__(env)
        self.seen = []

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.seen.append(obs)
        return obs, info

    def step(self, action):
        out = self.env.step(action)
        self.seen.append(out[0])
        return out


def one_run(task):
    """Train one (env, variant, seed); returns its row."""
    env_id, variant, seed = task
    config = default_config(env_id)
    settings = variant_settings(variant, config)
    env = Visited(make(env_id))
    largest, curve, holder = [0.0], [], {}

    def probe(env_steps, agent):
        holder["agent"] = agent
        if env_steps % PROBE_EVERY == 0 or env_steps == config.steps:
            q = np.abs(agent.q_values(np.array(env.seen)))  # (visited, A)
            env.seen.clear()
            top = float(q.max()) if np.isfinite(q).all() else float("inf")
            largest[0] = max(largest[0], top)
            curve.append((env_steps, top))

    c0 = time.process_time()
    diverged = False
    try:
        train(env, config, seed, run=Run(callback=probe), **settings)
    except TrainingDiverged:
        diverged, largest[0] = True, float("inf")
    cpu = time.process_time() - c0
    returns = greedy_evaluate(holder["agent"], make(env_id), EVAL_EPISODES, EVAL_SEED + seed)
    return dict(
        env=env_id,
        variant=variant,
        seed=seed,
        settings=settings,
        score=float(returns.mean()),
        largest_q=largest[0],
        final_q=curve[-1][1] if curve else None,
        curve=curve,
        diverged=diverged,
        cpu_seconds=cpu,
    )


def seed_list(text):
    out = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += range(int(lo), int(hi or lo) + 1)
    return out


def load(path, envs, variants, seeds):
    rows = [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []
    return [
        r for r in rows if r["env"] in envs and r["variant"] in variants and r["seed"] in seeds
    ]


def table(rows, env_id, variants):
    """The markdown table of one env."""
    gamma = default_config(env_id).gamma
    lines = [
        f"{env_id}, {default_config(env_id).steps:,} env steps (|Q| can be at most "
        f"1 / (1 - gamma) = {1 / (1 - gamma):.0f}):",
        "",
        "| variant | seeds | score median | IQR | min | max | largest abs Q median | max "
        f"| looks with abs Q > {1.5 / (1 - gamma):.0f} | last look's abs Q, median "
        "| CPU s median |",
        "| --- " * 11 + "|",
    ]
    for v in variants:
        r = [x for x in rows if x["env"] == env_id and x["variant"] == v]
        if not r:
            continue
        s = np.array([x["score"] for x in r])
        q = np.array([x["largest_q"] for x in r])
        cpu = np.median([x["cpu_seconds"] for x in r])
        q25, q75 = np.percentile(s, [25, 75])
        looks = np.array([q for x in r for _, q in x["curve"]])  # every look of every seed
        above = np.mean(looks > 1.5 / (1 - gamma))
        final = np.median([x["final_q"] for x in r])
        lines.append(
            f"| {v} | {len(r)} | {np.median(s):.1f} | {q25:.1f} to {q75:.1f} | {s.min():.1f} | "
            f"{s.max():.1f} | {np.median(q):.1f} | {q.max():.1f} | {above:.1%} | {final:.1f} "
            f"| {cpu:.1f} |"
        )
    return "\n".join(lines)


def figure(rows, envs, variants, path):
    """Per env (a column): the score of each seed per variant (dots, the bar their median),
    and below, each seed's largest |Q| on a log axis (a diverged run, nan, as an x on top)."""
    import matplotlib.pyplot as plt
    from matplotlib import ticker

    envs = [e for e in envs if any(r["env"] == e for r in rows)]
    fig, axes = plt.subplots(2, len(envs), figsize=(5.5 * len(envs), 7.5), squeeze=False)
    jitter = np.random.default_rng(0)
    for col, env_id in enumerate(envs):
        bound = 1 / (1 - default_config(env_id).gamma)
        mine = [r for r in rows if r["env"] == env_id]
        shown = [v for v in variants if any(r["variant"] == v for r in mine)]
        finite = [r["largest_q"] for r in mine if np.isfinite(r["largest_q"])]
        top = 3 * max(finite + [bound])  # where a diverged run's x goes
        for row, key in ((0, "score"), (1, "largest_q")):
            ax = axes[row, col]
            for i, v in enumerate(shown):
                y = np.array([r[key] for r in mine if r["variant"] == v])
                x = i + jitter.uniform(-0.15, 0.15, len(y))
                ok = np.isfinite(y)
                ax.plot(x[ok], y[ok], "o", color=f"C{i}", alpha=0.6, markersize=5)
                ax.plot(x[~ok], [top] * (~ok).sum(), "x", color=f"C{i}", markersize=7)
                ax.plot([i - 0.3, i + 0.3], [np.median(y)] * 2, "k-", linewidth=2)
            ax.set_xticks(range(len(shown)), shown, rotation=15)
        axes[0, col].set(ylabel="greedy score (100 episodes)", title=f"{env_id}: one dot a seed")
        ax = axes[1, col]
        ax.set(yscale="log", ylabel="largest |Q| over visited states")
        ax.axhline(bound, color="grey", linestyle="--", linewidth=1)
        ax.text(-0.4, bound * 0.93, f"1 / (1 - gamma) = {bound:.0f}: the largest |return|",
                va="top", color="grey", fontsize=8)  # fmt: skip
        ax.set_ylim(bound / 3, top * 2)
        ax.yaxis.set_major_locator(ticker.LogLocator(subs=(1, 2, 5)))
        ax.yaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        ax.yaxis.set_minor_formatter(ticker.NullFormatter())
    fig.suptitle("DQN without its target network, its replay, or both")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def describe(r):
    return (
        f"{r['env']:>12} {r['variant']:>16} seed {r['seed']}: score {r['score']:7.1f}, "
        f"largest |Q| {r['largest_q']:8.1f}, {r['cpu_seconds']:5.1f} CPU s"
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--envs", nargs="+", default=list(ENVS), choices=list(ENVS))
    parser.add_argument("--seeds", default="0-9", help="seeds [default: 0-9]")
    parser.add_argument(
        "--variants",
        nargs="+",
        default=["recipe", "no-target", "no-replay", "neither"],
        choices=VARIANTS,
    )
    parser.add_argument("--jobs", type=int, default=1, help="processes [default: 1]")
    parser.add_argument("--report", action="store_true", help="only the tables and figure")
    args = parser.parse_args()
    log, seeds = RESULTS / "deadly_triad.jsonl", seed_list(args.seeds)
    RESULTS.mkdir(parents=True, exist_ok=True)
    print(machine_line(args.jobs), flush=True)
    if not args.report:
        done = {(r["env"], r["variant"], r["seed"]) for r in load(log, args.envs, VARIANTS, seeds)}
        tasks = [
            (e, v, s)
            for e in sorted(args.envs, key=lambda e: default_config(e).steps, reverse=True)
            for s in seeds
            for v in args.variants
            if (e, v, s) not in done
        ]
        run_logged(one_run, tasks, log, args.jobs, describe)
    rows = load(log, args.envs, args.variants, seeds)
    if not rows:
        sys.exit(f"no runs in {log} for these envs, variants and seeds: run without --report")
    for env_id in args.envs:
        print("\n" + table(rows, env_id, args.variants))
    figure(rows, args.envs, args.variants, RESULTS / "deadly_triad.png")
    print(f"\nfigure: {RESULTS / 'deadly_triad.png'}")


if __name__ == "__main__":
    main()
