"""qlearn/cli/agents.py: what each entry checks before anything is written, against numbers
worked by hand (a time limit's return, a replay buffer's bytes)."""

import argparse

import gymnasium
import numpy as np
import pytest

from qlearn import linear
from qlearn.cli import saved_run
from qlearn.cli.agents import MAX_BYTES, NO_LIMIT_STEPS, agent_kind
from qlearn.dqn import DQNConfig
from qlearn.harness import checkpoint
from qlearn.harness.config import to_dict
from qlearn.linear import LinearConfig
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


def test_learning_must_start_before_the_last_step():
    make_env = agent_kind("dqn").make_env
    make_env(DQNConfig(steps=100, learning_starts=99))  # one step learns
    with pytest.raises(ValueError) as e:
        make_env(DQNConfig(steps=100, learning_starts=100))
    assert str(e.value) == (
        "learning_starts=100 >= steps=100: nothing would be learned; lower "
        "--learning-starts or raise --steps"
    )


@pytest.mark.parametrize("agent", ["tabular", "dqn", "linear"])
def test_the_env_is_built_with_the_configs_env_kwargs_and_the_render_mode(agent):
    # Sutton and Barto's CartPole reward: 0 a step until the pole falls (gymnasium's: 1)
    bounds = dict(low=[-2.4, -3, -0.21, -3], high=[2.4, 3, 0.21, 3])
    more = {"tabular": dict(bounds, bins=[3] * 4), "dqn": {}, "linear": bounds}[agent]
    config = agent_kind(agent).config(
        env="CartPole-v1", env_kwargs={"sutton_barto_reward": True}, **more
    )
    env = agent_kind(agent).make_env(config, "rgb_array")
    assert env.render_mode == "rgb_array"
    env.reset(seed=0)
    assert env.step(0)[1] == 0.0
    assert agent_kind(agent).make_env(config).render_mode is None


def test_the_network_is_counted_at_20_bytes_a_weight_or_bias():
    # CartPole, one hidden layer of h: 4h + h + 2h + 2 = 7h + 2 weights and biases, 4
    # bytes each in the online and target nets, the gradients and Adam's m and v: 20.
    make_env = agent_kind("dqn").make_env
    make_env(DQNConfig(hidden=[30_678_337]))  # 20 * 214,748,361 = 4,294,967,220 bytes
    for h, gb in ((30_678_338, "4.3"), (31_785_714, "4.5")):  # 4,294,967,360; 4.45e9
        with pytest.raises(ValueError) as e:
            make_env(DQNConfig(hidden=[h]))
        assert str(e.value) == (
            f"the network would need {gb} GB of memory; make it smaller (--hidden)"
        )


class FiveNumbers(gymnasium.Env):
    """An env with a 5-number observation: 8 * 5 + 24 = 64 bytes a transition."""

    observation_space = gymnasium.spaces.Box(-1.0, 1.0, (5,), np.float32)
    action_space = gymnasium.spaces.Discrete(2)


def test_a_replay_buffer_of_exactly_4_gib_is_allowed_and_one_transition_more_is_not():
    if "test_agents/FiveNumbers-v0" not in gymnasium.registry:
        gymnasium.register("test_agents/FiveNumbers-v0", entry_point=FiveNumbers)
    make_env = agent_kind("dqn").make_env
    env = "test_agents/FiveNumbers-v0"
    make_env(DQNConfig(env=env, buffer_size=2**26))  # 2^26 x 64 = 2^32 bytes: allowed
    with pytest.raises(ValueError) as e:
        make_env(DQNConfig(env=env, buffer_size=2**26 + 1))
    assert str(e.value) == (
        "the replay buffer would need 4.3 GB of memory; make it smaller (--buffer-size)"
    )


def test_only_prioritized_replay_keeps_a_longer_budget_from_matching_a_longer_run():
    assert agent_kind("dqn").budget_bound(DQNConfig(prioritized=True)) == (
        "prioritized replay anneals beta to 1 over --steps (beta0 + (1 - beta0) * step / "
        "steps), so the steps already taken used a beta the longer budget would not have: "
        "the numbers differ from a run of that many steps from the start"
    )
    assert agent_kind("dqn").budget_bound(DQNConfig()) is None
    assert agent_kind("tabular").budget_bound(TabularConfig()) is None
    assert agent_kind("linear").budget_bound(LinearConfig()) is None


def test_the_snapshot_flag_takes_an_integer_k_and_says_what_it_keeps():
    parser = argparse.ArgumentParser(prog="train tabular")
    agent_kind("tabular").add_flags(parser)
    assert parser.parse_args(["--snapshot-every", "5"]).snapshot_every == 5
    assert parser.parse_args([]).snapshot_every is None
    assert " ".join(parser.format_help().split()).endswith(
        "--snapshot-every K keep the Q-table every K episodes, for `python -m qlearn explore "
        "RUN`; 0 keeps none [default: about 100 over the run; a resumed run keeps its own]"
    )


def test_a_linear_env_whose_observation_cannot_be_coded_is_refused_before_any_file():
    make_env = agent_kind("linear").make_env
    with pytest.raises(ValueError, match=r"^tile coding needs a 1-D Box observation space"):
        make_env(LinearConfig(env="FrozenLake-v1"))
    with pytest.raises(
        ValueError, match=r"^tile coding needs finite bounds; dimension\(s\) \[1, 3\]"
    ):
        make_env(LinearConfig(env="CartPole-v1"))


@pytest.mark.parametrize("features, n_features", [("tiles", 8 * 9 * 9), ("fourier", (3 + 1) ** 2)])
def test_a_loaded_linear_agent_values_and_acts_as_the_weights_its_checkpoint_holds(
    features, n_features, tmp_path
):
    # Mountain Car: 8 tilings of (8 + 1) x (8 + 1) tiles, or the (order + 1)^2 cosines;
    # q(s, a) = w[a] . x(s) with x(s) the dense features, the greedy action its argmax
    config = LinearConfig(features=features)
    w = np.random.default_rng(1).normal(size=(3, n_features))
    path = tmp_path / "checkpoint.npz"
    checkpoint.save(path, {"w": w}, agent="linear", env=config.env, config=to_dict(config))
    policy, env, _, q_values = saved_run.load_agent(path)
    coder = linear.make_coder(env, config)
    low, high = env.observation_space.low, env.observation_space.high
    for obs in np.random.default_rng(0).uniform(low, high, size=(20, 2)):
        by_hand = w @ coder.features(obs)
        np.testing.assert_allclose(q_values(obs), by_hand, rtol=1e-12)
        assert policy(obs) == int(np.argmax(by_hand))


@pytest.mark.parametrize("algorithm", ["sarsa", "expected_sarsa", "n_step_sarsa", "sarsa_lambda"])
def test_an_on_policy_learner_is_told_when_epsilon_is_still_1_at_its_last_episode(algorithm):
    # linear(0, 1, 10) is t / 10 up to episode 10: 0.9 at episode 9, 1 at episode 10. The
    # last of 11 episodes (0 to 10) acts at random; the last of 10 does not.
    notes = agent_kind("tabular").notes
    rising = "linear(0.0, 1.0, 10)"
    assert notes(TabularConfig(algorithm=algorithm, epsilon=rising, episodes=10)) == []
    assert notes(TabularConfig(algorithm=algorithm, epsilon=rising, episodes=11)) == [
        f"{algorithm} learns the values of the policy it follows, and epsilon={rising} "
        "still acts at random at the last episode: it learns what random play is worth, "
        "and the greedy policy of those values is rarely good. Q-learning (the default) "
        "learns Q* even from random play; for an on-policy learner try --epsilon 0.1"
    ]
    assert notes(TabularConfig(algorithm="q_learning", epsilon=rising, episodes=11)) == []
