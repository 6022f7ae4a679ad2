"""The discounted returns LunarLander-v3 gives, to choose C51's support (issue 27, point 6):
G_t = r_t + gamma G_{t+1} at every step t of episodes played by a uniformly random policy
(an untrained agent) and by gymnasium's hand-written heuristic lander (a policy that lands:
gymnasium.envs.box2d.lunar_lander.heuristic), reset seeds 1000, 1001, ...  Prints, per
policy, the undiscounted episode return, G_0 (the value of the start state) and every G_t's
quantiles: the support [v_min, v_max] should hold the G_t of both.

    OPENBLAS_NUM_THREADS=1 python benchmarks/lunar_returns.py          # ~3 CPU s
    OPENBLAS_NUM_THREADS=1 python benchmarks/lunar_returns.py --gamma 0.995 --episodes 20
"""

import argparse
import sys

import gymnasium as gym
import numpy as np
from gymnasium.envs.box2d.lunar_lander import heuristic


def discounted(rewards, gamma):
    """G_t = r_t + gamma G_{t+1}, G_T = 0, for every t (a backward loop).

    >>> discounted([1.0, 1.0, -100.0], 0.5).tolist()
    [-23.5, -49.0, -100.0]
    """
    g, out = 0.0, []
    for r in reversed(rewards):
        g = r + gamma * g
        out.append(g)
    return np.array(out[::-1])


def play(env, policy, seed):
    """One episode from reset(seed=seed): its rewards."""
    obs, _ = env.reset(seed=seed)
    rewards = []
    while True:
        obs, r, terminated, truncated, _ = env.step(policy(obs))
        rewards.append(float(r))
        if terminated or truncated:
            return rewards


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=100, help="per policy [default: 100]")
    p.add_argument("--gamma", type=float, default=0.99, help="[default: 0.99, the recipe's]")
    args = p.parse_args()
    env = gym.make("LunarLander-v3")
    rng = np.random.default_rng(0)
    policies = {
        "random": lambda obs: int(rng.integers(env.action_space.n)),
        "heuristic": lambda obs: int(heuristic(env.unwrapped, obs)),
    }
    print(f"LunarLander-v3, gamma {args.gamma}, {args.episodes} episodes a policy, seeds 1000-")
    print(
        "| policy | return: median [min, max] | G_0: median [min, max] "
        "| every G_t: min, 1%, 50%, 99%, max |"
    )
    print("| --- | --- | --- | --- |")
    for name, policy in policies.items():
        episodes = [play(env, policy, 1000 + i) for i in range(args.episodes)]
        totals = np.array([sum(rs) for rs in episodes])
        gs = [discounted(rs, args.gamma) for rs in episodes]
        g0 = np.array([g[0] for g in gs])
        q = np.percentile(np.concatenate(gs), [0, 1, 50, 99, 100])
        print(
            f"| {name} | {np.median(totals):.1f} [{totals.min():.1f}, {totals.max():.1f}] | "
            f"{np.median(g0):.1f} [{g0.min():.1f}, {g0.max():.1f}] | "
            + ", ".join(f"{x:.1f}" for x in q)
            + " |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
