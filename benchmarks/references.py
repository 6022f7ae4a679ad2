"""The reference curves stored in qlearn/envs/references/ (issue 28, point 2), and each
recipe's score on seeds it was not chosen on (point 5), from the same runs.

Each recipe is trained on the seeds given with evaluation during training (its recipe's
--eval-every, on the validation seeds seed + 20000). Each seed's evaluations are written as
CSV rows, the file's first line naming the commit, the date and how long it took (wall and
CPU seconds, and the load average). Then the final weights and the best evaluation's
weights are each scored greedily on the recipe's eval_episodes from seed + 10000: the test
episodes of `qlearn evaluate`, never the validation episodes that chose the best; and so
is what best.npz in a run folder keeps after the last look (the best evaluation's weights
or the last, qlearn/cli/evaluations.py). Prints one row per seed, then per env the last
evaluation and the test scores over the seeds (IQM with its 95% stratified bootstrap
interval, median, min, max) and how many seeds reach the env's reward_threshold.

    OPENBLAS_NUM_THREADS=1 nice -n 10 python benchmarks/references.py            # tabular
    OPENBLAS_NUM_THREADS=1 nice -n 10 python benchmarks/references.py --agent dqn \\
        --env CartPole-v1 --seeds 100-119
    OPENBLAS_NUM_THREADS=1 python benchmarks/references.py --env Taxi-v4 --seeds 100-109 \\
        --no-store                                         # the scores alone, nothing written
    OPENBLAS_NUM_THREADS=1 python benchmarks/references.py --agent dqn --env CartPole-v1 \\
        --seeds 204,217,200-202 --set steps=60000 --no-store   # a candidate change, screened

``--set FIELD=VALUE`` (repeatable; the value read as a ``train`` flag's) puts a setting over
the recipe, as that flag would: for trying a change before it is a recipe (nothing is
stored).
"""

import argparse
import dataclasses
import datetime
import os
import subprocess
import sys
import time

import gymnasium as gym

from qlearn.cli.agents import agent_kind
from qlearn.cli.evaluations import Evaluator
from qlearn.cli.experiment import resolve_config
from qlearn.cli.flags import parse_value
from qlearn.cli.saved_run import EVAL_SEED_OFFSET
from qlearn.envs import recipes
from qlearn.envs.references import COLUMNS, FOLDER, path_of, recipe_of
from qlearn.harness.run import Run, load_arrays
from qlearn.rollout import evaluate
from qlearn.statistics import summary

CHEAP = ["qlearn/RobotArm-v0", "CliffWalking-v1", "Taxi-v4", "FrozenLake-v1", "CartPole-v1"]


def commit():
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True
        )
        return out.stdout.strip() or "unknown"
    except OSError:
        return "unknown"


def one_seed(agent, env_id, seed, head=None, changes=None):
    """The recipe trained on ``seed`` (``head``: a DQN head's recipe, as ``train dqn
    --distributional HEAD`` gives it; ``changes``: settings over it, as flags): its
    evaluation rows ``(k, 4)``, the test score of its last and of its best weights, the step
    of the best evaluation, wall and CPU seconds."""
    kind = agent_kind(agent)
    flags = {"env": env_id, "seed": seed} | head_flags(head) | dict(changes or {})
    config = resolve_config(agent, flags=flags)
    evaluator = Evaluator(agent, config)
    wall, cpu = time.perf_counter(), time.process_time()
    result = kind.train(kind.make_env(config), config, run=Run(watchers={"evaluation": evaluator}))
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    env, test = kind.make_env(config), seed + EVAL_SEED_OFFSET
    last = evaluate(kind.policy(result), env, config.eval_episodes, seed=test).mean()
    evaluator.last_look(kind, result)  # best.npz's weights: the best evaluation's or the last
    kept = "last" if evaluator.look is not None and evaluator.look["kept"] == "last" else "best"
    load_arrays(kind.keeps(result), evaluator.best)  # the best evaluation's weights, in place
    best = evaluate(kind.policy(result), env, config.eval_episodes, seed=test).mean()
    rows = evaluator.rows
    at = int(rows[evaluator.best_row(), 0])
    kept_score = last if kept == "last" else best
    return dict(rows=rows, last=last, best=best, at=at, kept=kept_score, wall=wall, cpu=cpu)


def head_flags(head):
    return {} if head is None else {"distributional": head}


def seed_list(text):
    """``"204,217,200-202"`` -> ``[204, 217, 200, 201, 202]``."""
    seeds = []
    for part in text.split(","):
        first, _, last = part.partition("-")
        if not (first.strip().isdigit() and (last.strip() or first).strip().isdigit()):
            raise ValueError(
                f"--seeds {text!r}: expected first-last or a list like 204,217,300-302"
            )
        seeds.extend(range(int(first), int(last or first) + 1))
    return seeds


def settings_of(agent, items):
    """``["steps=60000", "lr=linear(1e-3, 1e-4, 60000)"]`` -> the config fields they set,
    each value read as a ``train`` flag's text for that field (its range is checked when
    the config is built)."""
    fields = {f.name: f for f in dataclasses.fields(agent_kind(agent).config)}
    settings = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or name not in fields:
            raise ValueError(
                f"--set {item!r}: expected FIELD=VALUE with FIELD one of {', '.join(fields)}"
            )
        try:
            settings[name] = parse_value(fields[name], text.strip())
        except ValueError as e:
            raise ValueError(str(e).replace("--grid", "--set")) from None
    return settings


def line(name, scores, goal):
    s = summary(scores, seed=0)
    reached = "" if goal is None else f"; {sum(x >= goal for x in scores)} reach {goal:g}"
    return (
        f"{name}: IQM {s['iqm']:.3f} [{s['ci_low']:.3f}, {s['ci_high']:.3f}], median "
        f"{s['median']:.3f}, min {s['min']:.3f}, max {s['max']:.3f}{reached}"
    )


def write(path, made, runs):
    lines = [made, ",".join(COLUMNS)]
    for seed, r in runs.items():
        for step, mean, std, episodes in r["rows"]:
            lines.append(f"{seed},{int(step)},{float(mean)!r},{float(std)!r},{int(episodes)}")
    path.write_text("\n".join(lines) + "\n")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--agent", default="tabular", choices=("tabular", "dqn", "linear"))
    p.add_argument("--env", action="append", help="env id (repeatable) [default: the cheap ones]")
    p.add_argument("--seeds", default="0-9", help="first-last or a,b,c-d [default: 0-9]")
    p.add_argument("--head", choices=("qr", "c51"), help="dqn: a distributional head's recipe")
    p.add_argument(
        "--store",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="write the curves to qlearn/envs/references/ [default: yes]",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="a setting over the recipe (repeatable); implies --no-store",
    )
    args = p.parse_args()
    try:
        seeds, changes = seed_list(args.seeds), settings_of(args.agent, args.set)
    except ValueError as e:
        p.error(str(e))  # one line, exit code 2
    every = {  # LinearConfig's own env (MountainCar-v0), then the linear recipes
        "tabular": CHEAP,
        "dqn": list({"qr": recipes.QR_DQN, "c51": recipes.C51}.get(args.head, recipes.DQN)),
        "linear": ["MountainCar-v0", *recipes.LINEAR],
    }
    envs = args.env or every[args.agent]
    name = recipe_of(args.agent, resolve_config(args.agent, flags=head_flags(args.head)))
    for env_id in envs:
        goal = gym.spec(env_id).reward_threshold
        print(f"\n{name} {env_id}, seeds {args.seeds} (goal: {goal}) {changes or ''}")
        print(
            "| seed | last eval. (validation) | last (test) | best (test) | best at step "
            "| best.npz (test) | wall s | CPU s |"
        )
        print("| --- | --- | --- | --- | --- | --- | --- | --- |")
        runs = {}
        for seed in seeds:
            r = runs[seed] = one_seed(args.agent, env_id, seed, args.head, changes)
            print(
                f"| {seed} | {r['rows'][-1, 1]:.3f} | {r['last']:.3f} | {r['best']:.3f} | "
                f"{r['at']} | {r['kept']:.3f} | {r['wall']:.0f} | {r['cpu']:.1f} |",
                flush=True,
            )
        wall = sum(r["wall"] for r in runs.values())
        cpu = sum(r["cpu"] for r in runs.values())
        load = os.getloadavg()[0]
        made = (
            f"# {name} recipe{f' with {changes}' if changes else ''} on {env_id}, seeds "
            f"{args.seeds}: made by "
            f"benchmarks/references.py at commit {commit()} on "
            f"{datetime.date.today().isoformat()} in {wall:.0f} s ({cpu:.0f} CPU s; load "
            f"average {load:.1f} at the end)"
        )
        if args.store and not changes:
            FOLDER.mkdir(exist_ok=True)
            write(path_of(env_id, name), made, runs)
        print(made[2:])
        print(
            line("last evaluation (validation)", [r["rows"][-1, 1] for r in runs.values()], None)
        )
        print(line("last weights (test)", [r["last"] for r in runs.values()], goal))
        print(line("best weights (test)", [r["best"] for r in runs.values()], goal))
        print(
            line("best.npz, after the last look (test)", [r["kept"] for r in runs.values()], goal)
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
