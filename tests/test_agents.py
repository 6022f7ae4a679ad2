"""qlearn/cli/agents.py: what each entry checks before anything is written, against numbers
worked by hand (a time limit's return, a replay buffer's bytes)."""

import gymnasium
import numpy as np
import pytest

from qlearn.cli.agents import MAX_BYTES, NO_LIMIT_STEPS, agent_kind
from qlearn.dqn import DQNConfig
from qlearn.nn import state_dict
from qlearn.rollout import rollout
from qlearn.tabular import TabularConfig


def test_an_unknown_agent_names_the_valid_ones():
    with pytest.raises(ValueError, match="unknown agent 'ppo'; valid: tabular, dqn"):
        agent_kind("ppo")


def test_a_tabular_env_registered_without_a_time_limit_gets_one():
    assert gymnasium.spec("CliffWalking-v1").max_episode_steps is None
    env = agent_kind("tabular").make_env(TabularConfig(env="CliffWalking-v1"))
    # From the start (bottom left) "left" (action 3) bumps the wall at -1 a step, forever:
    # only the added limit ends the episode, after NO_LIMIT_STEPS steps (the outer 20,000
    # is this test's guard: without the limit it ends there instead of running forever).
    ret, length = rollout(lambda obs: 3, gymnasium.wrappers.TimeLimit(env, 20_000), seed=0)
    assert (ret, length) == (-float(NO_LIMIT_STEPS), NO_LIMIT_STEPS) == (-10_000.0, 10_000)
    frozen = agent_kind("tabular").make_env(TabularConfig(env="FrozenLake-v1"))
    assert frozen.spec.max_episode_steps == 100  # its own limit is kept


def test_double_q_learnings_two_tables_are_counted_before_the_env_is_used():
    # CartPole binned 70 ways per dimension: 70^4 x 2 actions = 48M entries. One float64
    # table + visits is 16 bytes an entry (0.77 GB, allowed); Double's two, 24 (1.15 GB).
    binned = dict(
        env="CartPole-v1", bins=[70] * 4, low=[-2.4, -3, -0.21, -3], high=[2.4, 3, 0.21, 3]
    )
    agent_kind("tabular").make_env(TabularConfig(**binned))
    with pytest.raises(
        ValueError, match=r"^2 Q-tables of shape \(70, 70, 70, 70, 2\) would need 1.2 GB"
    ):
        agent_kind("tabular").make_env(TabularConfig(**binned, algorithm="double_q_learning"))


def test_a_replay_buffer_over_4_gib_is_refused_before_it_is_allocated():
    # CartPole: obs_dim 4, so (8 * 4 + 24) = 56 bytes a transition; 4 GiB / 56 = 76,695,844.6.
    assert MAX_BYTES == 4 * 2**30
    make_env = agent_kind("dqn").make_env
    make_env(DQNConfig(buffer_size=76_695_844))  # 4,294,967,264 bytes: allowed, not allocated
    with pytest.raises(ValueError, match=r"replay buffer would need 4\.3 GB.*--buffer-size"):
        make_env(DQNConfig(buffer_size=76_695_845))  # 4,294,967,320 bytes


def test_a_noisy_agents_q_values_are_those_of_its_mean_weights_which_it_acts_on():
    # Q(s, .) by hand: relu(s W_mu0 + b_mu0) W_mu2 + b_mu2, the noise left out. The noise
    # drawn when the agent was built (or by any later act) must not show in the values
    # that `play` prints beside the action and `doctor` holds against the returns.
    kind = agent_kind("dqn")
    config = DQNConfig(noisy=True, epsilon="0", hidden=[8])
    result = kind.empty(config, kind.make_env(config))
    p = state_dict(result.agent.online)
    q_values, policy = kind.q_values(result), kind.policy(result)
    for obs in np.random.default_rng(3).normal(size=(20, 4)).astype(np.float32):
        result.agent.act(obs)  # a new noise sample each time
        hidden = np.maximum(obs @ p["0.W_mu"] + p["0.b_mu"], 0.0)
        by_hand = hidden @ p["2.W_mu"] + p["2.b_mu"]
        np.testing.assert_allclose(q_values(obs), by_hand, rtol=1e-5, atol=1e-6)
        assert policy(obs) == int(np.argmax(by_hand))
