"""How many episodes the last look needs (qlearn/cli/evaluations.py, issue 28).

At the end of a finished run whose best evaluation is not its last weights, the last look
scores both on fresh episodes and best.npz keeps the better. Is the look's choice the one
the test episodes (100, from seed + 10000, as `references.py` scores) would make? Each
seed is trained once with its recipe; then the best evaluation's and the last weights are
scored by looks of each size given (episode i from seed + 30000 + i, the look's own), and
by the test. Printed per seed: the test scores and what each look kept; then per look size
how often its choice was the test's better one, and the sum over seeds of the test score
of what it kept minus that of the best evaluation's weights alone (what the look gains).

    OPENBLAS_NUM_THREADS=1 nice -n 10 python benchmarks/last_look.py --env Acrobot-v1 \\
        --seeds 100-109 --looks 10,30,100
"""

import argparse
import os
import time

from references import seed_list  # benchmarks/, this script's folder

from qlearn.cli.agents import agent_kind
from qlearn.cli.evaluations import LAST_LOOK_SEED_OFFSET, Evaluator
from qlearn.cli.experiment import resolve_config
from qlearn.cli.saved_run import EVAL_SEED_OFFSET
from qlearn.harness.run import Run, arrays_of, load_arrays
from qlearn.rollout import evaluate_side_by_side

TEST_EPISODES = 100


def trained(env_id, seed):
    """The DQN recipe trained on ``seed``: its env maker's envs, the agent, and the last and
    best evaluation's weights (None when the best evaluation was the last weights)."""
    kind = agent_kind("dqn")
    config = resolve_config("dqn", flags={"env": env_id, "seed": seed})
    evaluator = Evaluator("dqn", config)
    result = kind.train(kind.make_env(config), config, run=Run(watchers={"evaluation": evaluator}))
    at = int(evaluator.rows[evaluator.best_row(), 0])
    last_is_best = evaluator.best_row() == len(evaluator.rows) - 1 and at == result.env_steps
    keeps = kind.keeps(result)
    best = None if last_is_best else evaluator.best
    return kind, config, result, keeps, arrays_of(keeps), best, at


def score(result, envs, first_seed, episodes):
    seeds = range(first_seed, first_seed + episodes)
    return float(evaluate_side_by_side(result.agent.greedy_actions, envs[:episodes], seeds).mean())


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="Acrobot-v1")
    p.add_argument("--seeds", default="100-109")
    p.add_argument("--looks", default="10,30,100", help="look sizes, in episodes")
    args = p.parse_args()
    looks = [int(n) for n in args.looks.split(",")]
    print(f"{args.env}, seeds {args.seeds}, looks of {looks} episodes, test {TEST_EPISODES}")
    print(
        "| seed | best at | last (test) | best (test) | "
        + " | ".join(f"look {n}" for n in looks)
        + " |"
    )
    print("| --- " * (4 + len(looks)) + "|")
    tally = {n: [0, 0.0, 0] for n in looks}  # right choices, gain over best alone, looks run
    wall, cpu = time.perf_counter(), time.process_time()
    for seed in seed_list(args.seeds):
        kind, config, result, keeps, last, best, at = trained(args.env, seed)
        if best is None:
            print(f"| {seed} | {at} (the last) | | | " + " | ".join("" for _ in looks) + " |")
            continue
        envs = [kind.make_env(config) for _ in range(max(TEST_EPISODES, *looks))]
        test, look_seed = seed + EVAL_SEED_OFFSET, seed + LAST_LOOK_SEED_OFFSET
        sides = {}
        for name, weights in (("last", last), ("best", best)):
            load_arrays(keeps, weights)
            sides[name] = dict(
                test=score(result, envs, test, TEST_EPISODES),
                looks={n: score(result, envs, look_seed, n) for n in looks},
            )
        cells = []
        for n in looks:
            kept = "last" if sides["last"]["looks"][n] >= sides["best"]["looks"][n] else "best"
            other = "best" if kept == "last" else "last"
            right = sides[kept]["test"] >= sides[other]["test"]
            tally[n][0] += right
            tally[n][1] += sides[kept]["test"] - sides["best"]["test"]
            tally[n][2] += 1
            cells.append(f"{kept} ({'right' if right else 'wrong'})")
        print(
            f"| {seed} | {at} | {sides['last']['test']:.2f} | {sides['best']['test']:.2f} | "
            + " | ".join(cells)
            + " |"
        )
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    print(f"\n{wall:.0f} s, {cpu:.0f} CPU s, load average {os.getloadavg()[0]:.1f} at the end")
    print("| look | right choices | test score gained over the best evaluation's weights |")
    print("| --- | --- | --- |")
    for n in looks:
        right, gain, ran = tally[n]
        print(f"| {n} episodes | {right} of {ran} | {gain:+.2f} |")


if __name__ == "__main__":
    main()
