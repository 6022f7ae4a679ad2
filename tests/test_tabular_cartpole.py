"""Tabular Q-learning balances CartPole-v1 with the default discretisation."""

import time

import numpy as np

from qlearn.envs import make
from qlearn.plots import moving_mean
from qlearn.rollout import evaluate
from qlearn.tabular import default_config, greedy_policy, train


def run(config, seed, episodes=None):
    env = make(config.env, bins=config.bins, low=config.low, high=config.high)
    result = train(env, config, seed, episodes=episodes or config.episodes)
    return env, result


def test_default_recipe_balances_the_pole_greedily():
    config = default_config("CartPole-v1")
    t0 = time.perf_counter()
    env, result = run(config, seed=0)
    returns = evaluate(greedy_policy(result.q), env, 20, seed=10_000)
    assert result.q.shape == (1, 1, 6, 3, 2)
    assert returns.mean() >= 475, (f"greedy evaluation {returns.mean():.1f} < 475 "
                                   f"after {time.perf_counter() - t0:.1f}s")


def episodes_to_reach(returns, level, window=50):
    mean = moving_mean(returns, window)
    hits = np.flatnonzero(mean >= level)
    return int(hits[0]) + 1 if hits.size else len(returns) + 1


def test_coarse_bins_learn_faster_than_bins_on_the_cart_too():
    # Ignoring the cart, (1, 1, 6, 6) has 36 cells; binning x and x_dot as well,
    # (3, 3, 6, 6) has 324, each visited 9x less often. Measured on seeds 0-3: the coarse
    # table reaches a 50-episode mean of 150 in 129-148 episodes, the fine one in 163-183.
    # (Splitting only the pole finer, 12 x 12, did *not* slow learning with this schedule.)
    coarse = default_config("CartPole-v1")
    coarse.bins = [1, 1, 6, 6]
    fine = default_config("CartPole-v1")
    fine.bins, fine.low, fine.high = ([3, 3, 6, 6], [-2.4, -1.0, -0.2095, -0.8727],
                                      [2.4, 1.0, 0.2095, 0.8727])
    for seed in (0, 1):
        fast = episodes_to_reach(run(coarse, seed, episodes=250)[1].returns, 150)
        slow = episodes_to_reach(run(fine, seed, episodes=250)[1].returns, 150)
        assert fast < slow, f"seed {seed}: coarse took {fast} episodes, fine {slow}"


def test_moving_mean_hand_worked():
    np.testing.assert_allclose(moving_mean([1, 2, 3, 4], window=2), [1, 1.5, 2.5, 3.5])
