"""What evaluation during training costs (qlearn/cli/evaluations.py, issue 28: at most 10%
of a default run): each run trained with the recipe's evaluator watching and without,
interleaved, the same seeds; the medians of the CPU times (one BLAS thread) and their
ratio, and (**inside**) the median of the CPU time spent inside the evaluations as a share
of the rest of the same run. Also checks that both trained the same weights.

    OPENBLAS_NUM_THREADS=1 nice -n 10 python benchmarks/eval_cost.py            # ~15 min
    OPENBLAS_NUM_THREADS=1 python benchmarks/eval_cost.py --env LunarLander-v3 --repeats 1
    OPENBLAS_NUM_THREADS=1 python benchmarks/eval_cost.py --repeats 1 --only tabular
"""

import argparse
import platform
import sys
import time

import gymnasium as gym
import numpy as np

from qlearn.cli.agents import agent_kind
from qlearn.cli.evaluations import EPISODES, Evaluator
from qlearn.harness.run import Run

RUNS = [  # (agent, env id): the default DQN run and the other DQN recipes, then the others
    ("dqn", "CartPole-v1"),
    ("dqn", "Acrobot-v1"),
    ("dqn", "MountainCar-v0"),
    ("dqn", "LunarLander-v3"),
    ("tabular", "CartPole-v1"),
    ("tabular", "FrozenLake-v1"),
    ("linear", "MountainCar-v0"),
    ("linear", "CartPole-v1"),
]


class TimedEvaluator(Evaluator):
    """The evaluator, counting the CPU time spent inside its evaluations: a share of the
    same run, which the load of other jobs on the machine changes far less than the
    difference between two runs."""

    spent = 0.0

    def evaluate_now(self, run):
        t0 = time.process_time()
        super().evaluate_now(run)
        self.spent += time.process_time() - t0


def timed(agent, config, evaluated):
    kind = agent_kind(agent)
    env = kind.make_env(config)
    evaluator = TimedEvaluator(agent, config)
    watchers = {"evaluation": evaluator} if evaluated else {}
    t0 = time.process_time()  # CPU seconds: on a shared machine, wall time is others' too
    result = kind.train(env, config, run=Run(watchers=watchers))
    wall = time.process_time() - t0
    if evaluated:
        print(
            f"  {agent} {config.env}: {evaluator.spent:.2f} of {wall:.2f} CPU s inside the "
            f"evaluations, {evaluator.spent / (wall - evaluator.spent):+.1%} of the rest"
        )
    if agent == "dqn":
        weights = np.concatenate([p.ravel() for p in result.agent.online.params])
    elif agent == "linear":
        weights = result.w.ravel()
    else:
        weights = result.q.ravel()
    return wall, weights, evaluator.spent / (wall - evaluator.spent) if evaluated else 0.0


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3, help="interleaved pairs per run")
    p.add_argument("--only", choices=("dqn", "tabular", "linear"), help="one agent's runs")
    p.add_argument("--env", help="one env's runs")
    args = p.parse_args()
    print(
        f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, "
        f"numpy {np.__version__}, gymnasium {gym.__version__}"
    )
    print("| run | evaluations | with (CPU s) | without (CPU s) | cost | inside | same weights |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for agent, env_id in RUNS:
        if (args.only and agent != args.only) or (args.env and env_id != args.env):
            continue
        config = agent_kind(agent).default_config(env_id)  # the recipe, seed 0
        walls = {True: [], False: []}
        same = True
        for r in range(args.repeats):
            for evaluated in (r % 2 == 0, r % 2 == 1):  # interleaved, alternating first
                walls[evaluated].append(timed(agent, config, evaluated))
            same &= np.array_equal(walls[True][-1][1], walls[False][-1][1])
        with_, without = (np.median([w for w, _, _ in walls[k]]) for k in (True, False))
        inside = np.median([share for _, _, share in walls[True]])
        budget = getattr(config, agent_kind(agent).budget)
        n = budget // config.eval_every
        print(
            f"| {agent} {env_id} | {n} x {EPISODES[agent]} episodes | {with_:.2f} | "
            f"{without:.2f} | {with_ / without - 1:+.1%} | {inside:+.1%} | {same} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
