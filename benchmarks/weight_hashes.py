"""SHA-256 of the weights the default runs train (seed 0), to show that a refactor changed
no arithmetic: run it on two commits on the same machine and NumPy build, and compare.

    OPENBLAS_NUM_THREADS=1 python benchmarks/weight_hashes.py     # about 40 s
"""

import hashlib
import sys

import gymnasium as gym
import numpy as np

import qlearn
from qlearn import dqn, tabular


def digest(*arrays):
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def main():
    rows = []
    for env_id in ("qlearn/RobotArm-v0", "FrozenLake-v1", "CliffWalking-v1"):
        config = tabular.default_config(env_id)
        env = gym.make(env_id)
        if env.spec.max_episode_steps is None:
            env = gym.wrappers.TimeLimit(env, 10_000)
        r = tabular.train(env, config, seed=0)
        rows.append((f"tabular {env_id}", digest(r.q, r.visits), r.env_steps))
    # DQNConfig's defaults (the row's name since before CartPole's recipe trained longer),
    # then the recipe (`train dqn --env CartPole-v1`)
    for name, config in (
        ("dqn CartPole-v1", dqn.DQNConfig()),
        ("dqn CartPole-v1 recipe", dqn.default_config("CartPole-v1")),
    ):
        r = dqn.train(gym.make(config.env), config, seed=0)
        rows.append((name, digest(*r.agent.online.params), r.env_steps))
    print(f"qlearn {qlearn.__version__}, numpy {np.__version__}")
    for name, h, steps in rows:
        print(f"{name:32s} {h}  ({steps} env steps)")


if __name__ == "__main__":
    sys.exit(main())
