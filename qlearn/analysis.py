"""Looking inside a trained agent: how its value estimates compare with what it earns.

Used by lesson 9 and ``benchmarks/dqn_variants.py`` to measure overestimation (van Hasselt
et al. 2016): a positive gap between predicted Q and the realised return.
"""

import numpy as np


def q_estimate_vs_return(agent, env, episodes, seed, horizon=100):
    """How far the agent's value estimates are from what its greedy policy really earns.

    Runs greedy episodes and, for each of the first ``horizon`` steps, compares the
    predicted ``Q(s_t, a_t)`` with the discounted return actually collected from ``t`` on.
    Returns ``(mean predicted Q, mean realised return)``; a positive difference is
    overestimation. (Episodes cut by a time limit make the realised return slightly short;
    keeping ``t`` below ``horizon`` keeps that error under ``gamma ** (T - horizon)``.)
    """
    gamma, predicted, realised = agent.config.gamma, [], []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        qs, rewards, done = [], [], False
        while not done:
            q = agent.q_values(obs[None])[0]
            action = int(q.argmax())
            qs.append(float(q[action]))
            obs, reward, terminated, truncated, _ = env.step(action)
            rewards.append(reward)
            done = terminated or truncated
        g, returns_to_go = 0.0, []
        for r in reversed(rewards):
            g = r + gamma * g
            returns_to_go.append(g)
        returns_to_go.reverse()
        predicted += qs[:horizon]
        realised += returns_to_go[:horizon]
    return float(np.mean(predicted)), float(np.mean(realised))
