"""qlearn/rollout.py: one episode's undiscounted return and length, worked by hand on small
RobotArm grids; evaluate runs the policy it is given, seeds the first reset and continues
the stream, as a plain loop of the same policy does; evaluate_side_by_side plays, in
lockstep, the episodes a plain loop plays one after the other, and not a step more."""

import gymnasium as gym
import numpy as np
import pytest

from qlearn.dynamic_programming import value_iteration
from qlearn.envs import RobotArmEnv
from qlearn.rollout import (
    evaluate,
    evaluate_side_by_side,
    greedy_episode,
    q_estimate_vs_return,
    rollout,
)
from qlearn.tabular import greedy_policy


def return_from(env, policy, start):
    """A plain loop: the undiscounted return of ``policy`` from ``start``."""
    obs, _ = env.reset(options={"start": start})
    g, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        g, done = g + reward, terminated or truncated
    return g


def test_evaluate_runs_the_policy_it_is_given():
    # 3 cells in a row, start x=0, target x=2, 5 steps at most. Hand-worked undiscounted
    # returns: "right" twice scores -1 then 0; "left" bumps the wall 5 times at distance 2.
    env = RobotArmEnv(width=3, height=1, target=(2, 0), start=(0, 0), max_steps=5)
    np.testing.assert_array_equal(evaluate(lambda obs: 1, env, 3, seed=0), [-1.0] * 3)
    np.testing.assert_array_equal(evaluate(lambda obs: 3, env, 2, seed=0), [-10.0] * 2)
    # From x=1 "right" is one step to the target.
    np.testing.assert_array_equal(
        evaluate(greedy_policy(value_iteration(env, 0.9)), env, 2, seed=0), [-1.0] * 2
    )


def test_rollout_returns_the_undiscounted_return_and_length_and_shows_every_step():
    env = RobotArmEnv(width=4, height=1, target=(3, 0), start=(0, 0), max_steps=10)
    steps = []
    ret, length = rollout(
        lambda obs: 1,
        env,
        seed=0,
        on_step=lambda t, obs, a, r: steps.append((t, int(obs[0]), a, r)),
    )
    # right x3: distances 2, 1, 0 after each step
    assert (ret, length) == (-3.0, 3)
    assert steps == [(0, 0, 1, -2.0), (1, 1, 1, -1.0), (2, 2, 1, 0.0)]
    assert rollout(lambda obs: 3, env, seed=0) == (-30.0, 10)  # truncated at 10 steps


def test_evaluate_seeds_the_first_reset_and_continues_the_stream():
    # Random starts: episode i of evaluate(seed=s) starts where the i-th reset of an env
    # seeded with s does, and scores what a plain loop of the same policy scores from there.
    env = RobotArmEnv(width=4, height=3, target=(3, 2), start=None)
    policy = greedy_policy(value_iteration(env, 0.9))
    returns = evaluate(policy, env, 6, seed=3)
    probe = RobotArmEnv(width=4, height=3, target=(3, 2), start=None)
    starts = [probe.reset(seed=3)[0]] + [probe.reset()[0] for _ in range(5)]
    expected = [return_from(probe, policy, tuple(s)) for s in starts]
    np.testing.assert_allclose(returns, expected, atol=1e-12)
    assert len(set(map(tuple, starts))) > 1
    with pytest.raises(ValueError, match="episodes=0"):
        evaluate(policy, env, 0, seed=0)
    with pytest.raises(ValueError, match="seed=-1"):
        evaluate(policy, env, 1, seed=-1)


# qlearn/rollout.py: predicted Q against the discounted return actually earned, on a


class FixedQ:
    """An agent whose Q(s, .) is the same everywhere: [0, 3, 1, 2], so greedy is 1 (right)."""

    class config:
        gamma = 0.5

    def q_values(self, obs_batch):
        return np.tile([0.0, 3.0, 1.0, 2.0], (len(obs_batch), 1))


def env():
    # 4 cells in a row, start x=0, target x=3: "right" x3 scores -2, -1, 0 (terminated).
    return RobotArmEnv(width=4, height=1, target=(3, 0), start=(0, 0), max_steps=10)


def test_greedy_episode_records_the_chosen_q_and_each_reward():
    qs, rewards = greedy_episode(FixedQ(), env(), seed=0)
    assert qs == [3.0, 3.0, 3.0] and rewards == [-2.0, -1.0, 0.0]


def test_predicted_q_is_compared_with_the_discounted_return_to_go():
    # Returns to go with gamma 0.5: G2 = 0, G1 = -1 + 0.5 * 0 = -1, G0 = -2 + 0.5 * -1 = -2.5.
    predicted, realised = q_estimate_vs_return(FixedQ(), env(), episodes=2, seed=0)
    assert predicted == 3.0 and realised == pytest.approx((-2.5 - 1.0 + 0.0) / 3)
    # horizon=2 keeps only the first two steps of each episode
    _, first_two = q_estimate_vs_return(FixedQ(), env(), episodes=1, seed=0, horizon=2)
    assert first_two == pytest.approx((-2.5 - 1.0) / 2)


class LeftByColumn:
    """Q(s, .) = [0, 0, 0, 1 + x]: greedy is always "left", valued by the column x."""

    class config:
        gamma = 0.9

    def q_values(self, obs_batch):
        x = np.asarray(obs_batch)[:, 0].astype(float)
        return np.stack([0 * x, 0 * x, 0 * x, 1.0 + x], axis=1)


def test_each_episode_is_reset_at_seed_plus_its_index_and_every_episode_is_pooled():
    # random starts, 120-step episodes into the left wall: episode i starts where
    # reset(seed=seed + i) puts it, and the means pool the first 100 steps of every episode
    def walls():
        return RobotArmEnv(width=5, height=3, target=(4, 2), start=None, max_steps=120)

    predicted, realised = [], []
    for i in range(3):
        env = walls()
        obs, _ = env.reset(seed=7 + i)
        qs, rewards, done = [], [], False
        while not done:
            qs.append(1.0 + obs[0])
            obs, r, terminated, truncated, _ = env.step(3)
            rewards.append(r)
            done = terminated or truncated
        g = [0.0] * len(rewards)
        for t in reversed(range(len(rewards))):
            g[t] = rewards[t] + 0.9 * (g[t + 1] if t + 1 < len(rewards) else 0.0)
        predicted += qs[:100]
        realised += g[:100]
    assert len({p for p in predicted}) > 1  # the starts differ, so the episodes do
    mine = q_estimate_vs_return(LeftByColumn(), walls(), episodes=3, seed=7)
    assert mine == pytest.approx((np.mean(predicted), np.mean(realised)), rel=1e-12)


def test_a_greedy_path_counts_its_steps_to_the_goal_and_none_when_cut_or_looping():
    import gymnasium

    from qlearn.rollout import greedy_path_length

    env = gymnasium.make("FrozenLake-v1", is_slippery=False)  # the shortest path: 6 moves
    q = value_iteration(env, 0.9)
    assert greedy_path_length(env, q, 100) == 6
    assert greedy_path_length(env, q, 5) is None  # not there in 5 steps
    cut = gymnasium.make("FrozenLake-v1", is_slippery=False, max_episode_steps=4)
    assert greedy_path_length(cut, q, 100) is None  # truncated by the time limit, not ended
    assert greedy_path_length(env, np.zeros_like(q), 100) is None  # "left" into the wall


class CountedSteps(gym.Wrapper):
    """Counts the steps taken on the env it wraps."""

    steps = 0

    def step(self, action):
        self.steps += 1
        return self.env.step(action)


def lean_towards_the_pole(obs):
    """A batch of CartPole observations: push the way the pole leans (it falls within
    30 to 50 steps, its angular velocity left out)."""
    return (obs[:, 2] > 0).astype(int)


def test_side_by_side_episodes_are_those_a_plain_loop_plays_one_seed_after_another():
    seeds = [3, 40, 500, 6, 77, 8]
    envs = [CountedSteps(gym.make("CartPole-v1")) for _ in seeds]
    returns = evaluate_side_by_side(lean_towards_the_pole, envs, seeds)
    plain = []
    for seed in seeds:  # a plain loop, one episode at a time, one observation at a time
        env = gym.make("CartPole-v1")
        obs, _ = env.reset(seed=seed)
        g, done = 0.0, False
        while not done:
            obs, r, terminated, truncated, _ = env.step(int(lean_towards_the_pole(obs[None])[0]))
            g, done = g + r, terminated or truncated
        plain.append(g)
    np.testing.assert_array_equal(returns, plain)
    assert len(set(plain)) > 3  # episodes of different lengths: some end while others run
    # CartPole pays 1 a step: every env was stepped exactly its episode's length, so none
    # was stepped after its end (a vector env's autoreset would have started another)
    assert [e.steps for e in envs] == [int(g) for g in plain]


def test_side_by_side_needs_one_seed_per_env():
    with pytest.raises(ValueError, match="2 envs and 1 seeds"):
        evaluate_side_by_side(lean_towards_the_pole, [gym.make("CartPole-v1")] * 2, [0])


# -- issue 33, fifth mutation pass ----------------------------------------------------------


def test_a_greedy_path_starts_from_the_reset_at_seed_0_and_may_take_all_max_steps():
    import gymnasium

    from qlearn.rollout import greedy_path_length

    env = gymnasium.make("Taxi-v4")  # a random start: the seed decides the path
    q = value_iteration(env, 0.9)

    def plain(seed):  # the greedy policy played by hand from reset(seed)
        obs, _ = env.reset(seed=seed)
        for step in range(1, 101):
            obs, _, terminated, truncated, _ = env.step(int(np.argmax(q[obs])))
            if terminated or truncated:
                return step

    assert plain(0) != plain(1)
    assert greedy_path_length(env, q, 100) == plain(0)
    assert greedy_path_length(env, q, plain(0)) == plain(0)  # ends on its last allowed step
    assert greedy_path_length(env, q, plain(0) - 1) is None


def test_side_by_side_refuses_a_negative_seed_in_one_sentence():
    with pytest.raises(ValueError) as e:
        evaluate_side_by_side(lean_towards_the_pole, [gym.make("CartPole-v1")], [-1])
    assert str(e.value) == "seed=-1 must be an integer >= 0"
