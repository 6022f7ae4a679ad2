"""Which evaluation schedule picks best weights that pass? (issue 28, point 5; what chose
``EPISODES["dqn"]`` and ``DQNConfig.eval_every``, qlearn/cli/evaluations.py.)

The oracle: the default DQN CartPole recipe trained on each seed with no evaluator, its
weights kept every ``--every`` env steps; each snapshot scored on the 100 test episodes of
``qlearn evaluate`` (seed + 10000, the stream of one env, here replayed side by side:
CartPole's steps draw no random number; checked against the plain loop on the first seed)
and on ``--validation`` validation episodes (episode i from ``reset(seed=seed + 20000 +
i)``, as the evaluator runs them). Prints each seed's test score at every snapshot and
saves the arrays (``--out``).

The schedules: every ``every`` steps, ``K`` validation episodes, the best the highest mean
(the latest of equals), as the evaluator chooses. Each snapshot's episodes are resampled
(with replacement, 200 times, from its validation and test episodes pooled: the spread of
its returns) to give the expected number of seeds whose pick misses 475, **of which the
last weights pass** (the misses the choice itself causes), and the validation env steps a
run spends (CartPole pays 1 a step: a return is a length).

    OPENBLAS_NUM_THREADS=1 nice -n 10 python benchmarks/eval_oracle.py --seeds 200-219
    python benchmarks/eval_oracle.py --load /tmp/eval_oracle.npz        # the schedules again
"""

import argparse
import sys
import time

import gymnasium as gym
import numpy as np

from qlearn import dqn
from qlearn.cli.evaluations import VALIDATION_SEED_OFFSET
from qlearn.cli.saved_run import EVAL_SEED_OFFSET
from qlearn.dqn_agent import DQNAgent
from qlearn.harness.run import Run, arrays_of, load_arrays
from qlearn.rollout import evaluate, evaluate_side_by_side, play_side_by_side

ENV = "CartPole-v1"
GOAL = 475
SCHEDULES = [(every, k) for every in (5000, 10_000, 12_500) for k in (2, 5, 10, 15, 20)]


class Snapshots:
    """A watcher: the agent's arrays every ``every`` env steps."""

    def __init__(self, every):
        self.every, self.kept = every, []

    def after_step(self, run):
        if run.env_steps % self.every == 0:
            self.kept.append(arrays_of({"agent": run.agent}))


def test_stream(act, episodes, seed):
    """The returns of ``evaluate(policy, env, episodes, seed)``, the episodes side by side:
    env i reset ``i + 1`` times from ``seed`` starts where the i-th episode starts."""
    envs, obs = [gym.make(ENV) for _ in range(episodes)], []
    for i, env in enumerate(envs):
        o, _ = env.reset(seed=seed)
        for _ in range(i):
            o, _ = env.reset()
        obs.append(o)
    return play_side_by_side(act, envs, obs)


def oracle(seeds, every, validation):
    """``test (S, J, 100)`` and ``val (S, J, validation)`` returns of each seed's snapshots."""
    config, tests, vals, t0 = dqn.default_config(ENV), [], [], time.process_time()
    for seed in seeds:
        snaps = Snapshots(every)
        dqn.train(gym.make(ENV), config, seed=seed, run=Run(watchers={"snapshots": snaps}))
        agent = DQNAgent(4, 2, config, np.random.default_rng(0))
        venvs = [gym.make(ENV) for _ in range(validation)]
        vseeds = range(seed + VALIDATION_SEED_OFFSET, seed + VALIDATION_SEED_OFFSET + validation)
        test, val = [], []
        for arrays in snaps.kept:
            load_arrays({"agent": agent}, arrays)
            test.append(test_stream(agent.greedy_actions, 100, seed + EVAL_SEED_OFFSET))
            val.append(evaluate_side_by_side(agent.greedy_actions, venvs, vseeds))
        if seed == seeds[0]:  # the replay is the test of `qlearn evaluate`, to the bit
            plain = evaluate(agent.greedy_action, gym.make(ENV), 100, seed + EVAL_SEED_OFFSET)
            assert np.array_equal(plain, test[-1]), (plain.mean(), test[-1].mean())
        tests.append(test)
        vals.append(val)
        means = " ".join(f"{m:.0f}" for m in np.mean(test, axis=1))
        print(f"seed {seed}: {means} ({time.process_time() - t0:.0f} CPU s)", flush=True)
    return np.array(tests), np.array(vals)


def schedule(test, pool, every, stride, k, repeats, rng):
    """Expected misses, misses the choice causes, mean pick and validation steps a run."""
    score = test.mean(axis=2)  # (S, J)
    js = np.arange(stride // every - 1, score.shape[1], stride // every)
    misses = caused = picked = steps = 0.0
    for s in range(score.shape[0]):
        draws = rng.integers(pool.shape[2], size=(repeats, len(js), k))
        means = pool[s, js[None, :, None], draws].mean(axis=2)  # (repeats, evaluations)
        # the highest mean, the latest of equals: the last maximum
        at = js[len(js) - 1 - np.argmax(means[:, ::-1], axis=1)]
        picks = score[s, at]
        misses += (picks < GOAL).mean()
        caused += (picks < GOAL).mean() if score[s, -1] >= GOAL else 0.0
        picked += picks.mean() / score.shape[0]
        steps += pool[s, js[None, :, None], draws].sum(axis=(1, 2)).mean() / score.shape[0]
    return misses, caused, picked, steps


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="200-219", help="first-last")
    p.add_argument("--every", type=int, default=2500, help="env steps between snapshots")
    p.add_argument("--validation", type=int, default=20, help="validation episodes kept")
    p.add_argument("--out", default="/tmp/eval_oracle.npz")
    p.add_argument("--load", help="an --out file: the schedules alone, nothing trained")
    args = p.parse_args()
    if args.load:
        data = np.load(args.load)
        test, val, every = data["test"], data["val"], int(data["every"])
    else:
        first, last = map(int, args.seeds.split("-"))
        test, val = oracle(list(range(first, last + 1)), args.every, args.validation)
        every = args.every
        np.savez(args.out, test=test, val=val, every=every)
    score = test.mean(axis=2)
    print(
        f"\n{score.shape[0]} seeds: the last weights reach {GOAL} on "
        f"{int((score[:, -1] >= GOAL).sum())}, some snapshot on "
        f"{int((score.max(axis=1) >= GOAL).sum())}"
    )
    pool = np.concatenate([val, test], axis=2)
    rng = np.random.default_rng(0)
    print("| every | K | expected misses | caused by the choice | mean pick | validation steps |")
    print("| --- | --- | --- | --- | --- | --- |")
    for stride, k in SCHEDULES:
        if stride % every == 0 and k <= val.shape[2]:
            m, c, mean, steps = schedule(test, pool, every, stride, k, 200, rng)
            print(f"| {stride} | {k} | {m:.2f} | {c:.2f} | {mean:.1f} | {steps:.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
