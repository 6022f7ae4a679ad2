"""qlearn/envs/random_walk.py: dynamics, the exact values, its model, gymnasium's checks."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import qlearn.envs  # noqa: F401  (registers qlearn/RandomWalk-v0)
from qlearn.dynamic_programming import policy_evaluation
from qlearn.envs.random_walk import RandomWalkEnv, true_values


def test_passes_gymnasiums_env_checker():
    # made through the registry: with a spec, the checker also tries the other render modes
    for kwargs in ({}, {"n_states": 5, "left_reward": 0.0, "render_mode": "ansi"}):
        env = gymnasium.make("qlearn/RandomWalk-v0", **kwargs).unwrapped
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a checker warning is a failure
            check_env(env, skip_render_check=False)


def test_registered_id_makes_the_19_state_walk():
    env = gymnasium.make("qlearn/RandomWalk-v0")
    obs, _ = env.reset(seed=0)
    assert obs == 10 and env.observation_space.n == 21 and env.action_space.n == 1


def test_each_step_moves_one_cell_and_only_the_exits_pay():
    env = RandomWalkEnv()
    obs, _ = env.reset(seed=3)
    for _ in range(10_000):
        next_obs, reward, terminated, truncated, _ = env.step(0)
        assert abs(next_obs - obs) == 1 and not truncated
        expected = -1.0 if next_obs == 0 else 1.0 if next_obs == 20 else 0.0
        assert reward == expected and terminated == (next_obs in (0, 20)), (obs, next_obs)
        obs = env.reset()[0] if terminated else next_obs


def test_left_and_right_are_equally_likely():
    env = RandomWalkEnv(n_states=3)
    env.reset(seed=0)
    rights = 0
    for _ in range(20_000):
        env._state = 2  # the middle, so every step is a fair coin away from an exit
        rights += env.step(0)[0] == 3
    assert abs(rights / 20_000 - 0.5) < 0.01  # 4.5 standard errors of a fair coin


def test_same_seed_same_episode():
    def episode(seed):
        env = RandomWalkEnv()
        obs, _ = env.reset(seed=seed)
        states = [obs]
        while True:
            obs, _, terminated, _, _ = env.step(0)
            states.append(obs)
            if terminated:
                return states

    assert episode(7) == episode(7) and episode(7) != episode(8)


@pytest.mark.parametrize("n_states, left_reward", [(19, -1.0), (5, 0.0), (4, -1.0), (1, 0.5)])
def test_true_values_equal_policy_evaluation_on_the_model(n_states, left_reward):
    env = RandomWalkEnv(n_states=n_states, left_reward=left_reward)
    v, _ = policy_evaluation(env, np.zeros(n_states + 2, np.int64), gamma=1.0)
    mine = true_values(n_states, left_reward)
    np.testing.assert_allclose(mine, v, atol=1e-12, err_msg="true_values vs policy_evaluation")


def test_true_values_of_the_books_walks():
    # Example 6.2: A..E are worth 1/6 .. 5/6; Example 7.1: -18/20, -16/20, ..., 18/20
    np.testing.assert_allclose(true_values(5, left_reward=0.0)[1:-1], np.arange(1, 6) / 6)
    np.testing.assert_allclose(true_values(19)[1:-1], np.arange(-18, 19, 2) / 20)


def test_monte_carlo_returns_agree_with_true_values():
    env = RandomWalkEnv(n_states=5, left_reward=0.0)
    env.reset(seed=1)
    wins = []
    for _ in range(4000):
        obs, _ = env.reset()
        while True:
            obs, reward, terminated, _, _ = env.step(0)
            if terminated:
                wins.append(reward)
                break
    assert abs(np.mean(wins) - 0.5) < 0.03  # V(C) = 1/2; the standard error is 0.008


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"n_states": 0}, "n_states=0 must be a positive integer"),
        ({"n_states": 2.5}, "n_states=2.5 must be a positive integer"),
        ({"render_mode": "human"}, "render_mode='human'"),
    ],
)
def test_bad_arguments_are_refused_with_their_name(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RandomWalkEnv(**kwargs)


def test_an_action_other_than_0_is_refused():
    env = RandomWalkEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action=1"):
        env.step(1)


def test_the_default_true_values_are_example_7_1s_nineteen_states():
    # V(k) = -1 + 2 k / 20 for k = 1..19, and 0 at the two exits
    np.testing.assert_allclose(true_values(), [0.0, *np.arange(-18, 19, 2) / 20, 0.0])


@pytest.mark.parametrize("n_states, start", [(1, 1), (2, 1), (4, 2), (5, 3), (19, 10)])
def test_the_walk_starts_in_the_middle_cell_the_left_one_of_two(n_states, start):
    assert RandomWalkEnv(n_states).reset(seed=0)[0] == start


def test_the_model_of_a_two_cell_walk_written_out_by_hand():
    env = RandomWalkEnv(n_states=2, left_reward=-0.5, right_reward=2.0)
    assert env.P == {
        0: {0: [(1.0, 0, 0.0, True)]},  # an exit loops on itself, terminal, reward 0
        3: {0: [(1.0, 3, 0.0, True)]},
        1: {0: [(0.5, 0, -0.5, True), (0.5, 2, 0.0, False)]},
        2: {0: [(0.5, 1, 0.0, False), (0.5, 3, 2.0, True)]},
    }


def test_the_ansi_drawing_shows_the_walker_in_its_cell_and_no_walker_once_out():
    env = RandomWalkEnv(n_states=3, render_mode="ansi")
    env.reset(seed=0)
    drawn = {env._state: env.render()}
    while len(drawn) < 5:  # every cell, and the exits, seen by walking from the middle
        if env._state in (0, 4):  # out: a new episode from the middle
            env.reset()
        env.step(0)
        drawn[env._state] = env.render()
    assert drawn == {
        0: "[ . . . ]",
        1: "[ * . . ]",
        2: "[ . * . ]",
        3: "[ . . * ]",
        4: "[ . . . ]",
    }
    assert RandomWalkEnv(n_states=3).render() is None  # no render_mode: nothing drawn
