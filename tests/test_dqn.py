"""qlearn/dqn.py: the update step by step against td_target, episode ends, the exact
optimum on a tiny grid, and CartPole-v1 solved."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

from qlearn.bellman import categorical_projection, td_target
from qlearn.dqn import DQNAgent, DQNConfig, burst, greedy_evaluate, make_buffer, train
from qlearn.dynamic_programming import value_iteration
from qlearn.envs import OneHotObservation, RobotArmEnv
from qlearn.harness.run import Run
from qlearn.losses import cross_entropy_loss, quantile_huber_loss
from qlearn.noisy import mean_weights, noisy_layers
from qlearn.replay import Batch

VARIANTS = {
    "dqn": {},
    "double": {"double": True},
    "dueling": {"dueling": True},
    "prioritized": {"prioritized": True},
    "all three": {"double": True, "dueling": True, "prioritized": True},
}


def manual_forward(params, x):
    """The target network's Q-values by plain matrix algebra, independent of nn.py."""
    (w1, b1, w2, b2, w3, b3) = params
    h = np.maximum(x @ w1 + b1, 0)
    h = np.maximum(h @ w2 + b2, 0)
    return h @ w3 + b3


def make_batch(rng, n=8, obs_dim=4, terminated=None):
    term = rng.random(n) < 0.5 if terminated is None else np.asarray(terminated)
    return Batch(
        obs=rng.normal(size=(n, obs_dim)).astype(np.float32),
        action=rng.integers(2, size=n),
        reward=rng.normal(size=n).astype(np.float32),
        next_obs=rng.normal(size=(n, obs_dim)).astype(np.float32),
        terminated=term.astype(np.float32),
        indices=np.arange(n),
    )


def make_agent(seed=0, **overrides):
    config = DQNConfig(hidden=[16, 16], **overrides)
    return DQNAgent(4, 2, config, np.random.default_rng(seed))


def test_targets_equal_td_target_from_the_target_network():
    rng = np.random.default_rng(0)
    agent = make_agent()
    for p in agent.online.params:  # make online and target differ
        p += rng.normal(scale=0.5, size=p.shape).astype(p.dtype)
    batch = make_batch(rng)
    next_q = manual_forward(agent.target.params, batch.next_obs)
    expected = batch.reward + 0.99 * (1 - batch.terminated) * next_q.max(axis=1)
    np.testing.assert_allclose(agent.targets(batch), expected, rtol=1e-5)
    np.testing.assert_allclose(
        agent.targets(batch), td_target(batch.reward, next_q, batch.terminated, 0.99), rtol=1e-5
    )


def twin_agents(config, rows, reward_scale):
    """Two agents and buffers made the same from seed 0, each buffer filled with the same
    ``rows`` random transitions (rewards N(0, 1), or U[0, reward_scale)), the target nets
    halved so that they differ from the online ones."""
    agents, buffers = [], []
    for _ in range(2):
        rng = np.random.default_rng(0)
        agents.append(DQNAgent(4, 2, config, rng))
        buffers.append(make_buffer(config, 4, rng))
        data = np.random.default_rng(1)
        for _ in range(rows):
            obs, action = data.normal(size=4), data.integers(2)
            reward = data.normal() if reward_scale is None else reward_scale * data.random()
            buffers[-1].add(obs, action, reward, data.normal(size=4), data.random() < 0.1, 0.99)
    for p in agents[0].target.params + agents[1].target.params:  # target != online
        p *= 0.5
    return agents, buffers


@pytest.mark.parametrize(
    "double, batch, pieces",
    [
        # 2**15 activations // (64 rows x 256 units) = 2 batches a piece: 128 + 128 + 64 rows
        (False, 64, [128, 128, 64]),
        (False, 128, [128] * 5),  # 2**15 // (128 x 256) = 1: one batch a piece
        (True, 64, [64] * 5),  # Double DQN: each batch's targets in its own update
    ],
)
def test_a_burst_is_its_updates_one_after_another(double, batch, pieces):
    """burst() draws all batches first and computes their targets in pieces; the plain
    loop (draw a batch, update on it, repeat) must give the same network."""
    config = DQNConfig(hidden=[256, 256], batch_size=batch, gradient_steps=5, double=double)
    agents, buffers = twin_agents(config, 300, reward_scale=None)
    losses = []
    for _ in range(5):
        loss, _ = agents[0].update(buffers[0].sample(batch), lr=1e-3)
        losses.append(loss)
    run, rows_per_forward = Run(), []
    predict = agents[1].target.predict
    agents[1].target.predict = lambda x: rows_per_forward.append(len(x)) or predict(x)
    burst(agents[1], buffers[1], config, 1e-3, run, hint="")
    assert rows_per_forward == pieces  # the rows of every target-network forward
    np.testing.assert_allclose(run.losses, losses, rtol=1e-5)
    np.testing.assert_allclose(
        agents[1].online.flat_params, agents[0].online.flat_params, rtol=1e-5, atol=1e-7
    )


def test_the_update_sets_the_gradients_of_mse_on_the_taken_actions_bit_for_bit():
    # By hand: dL/dQ(s_i, a_i) = 2 (Q(s_i, a_i) - y_i) / B on the taken actions, 0 elsewhere,
    # in float32, backpropagated through an identical network (grad_clip=0: left as set).
    rng = np.random.default_rng(11)
    agent, reference = make_agent(grad_clip=0.0), make_agent(grad_clip=0.0)
    batch = make_batch(rng, n=8)
    y = agent.targets(batch)
    q = reference.online.forward(batch.obs)
    rows = np.arange(8)
    dq = np.zeros_like(q)
    dq[rows, batch.action] = 2 * (q[rows, batch.action] - y) / 8
    reference.online.backward(dq)
    agent.update(batch)
    assert agent.online.flat_grads.dtype == np.float32
    np.testing.assert_array_equal(agent.online.flat_grads, reference.online.flat_grads)


def test_terminal_rows_do_not_bootstrap_and_truncated_rows_do():
    rng = np.random.default_rng(1)
    agent = make_agent()
    # Rows 0-3 terminated; rows 4-7 are truncations, stored with terminated = 0.
    batch = make_batch(rng, terminated=[1, 1, 1, 1, 0, 0, 0, 0])
    y = agent.targets(batch)
    np.testing.assert_allclose(y[:4], batch.reward[:4], rtol=1e-6)
    next_q = manual_forward(agent.target.params, batch.next_obs[4:])
    np.testing.assert_allclose(y[4:], batch.reward[4:] + 0.99 * next_q.max(axis=1), rtol=1e-5)


def test_double_targets_use_online_argmax_valued_by_target():
    rng = np.random.default_rng(2)
    agent = make_agent(double=True)
    for p in agent.online.params:
        p += rng.normal(scale=0.5, size=p.shape).astype(p.dtype)
    batch = make_batch(rng, n=32)
    online_q = manual_forward(agent.online.params, batch.next_obs)
    target_q = manual_forward(agent.target.params, batch.next_obs)
    a_star = online_q.argmax(axis=1)
    expected = batch.reward + 0.99 * (1 - batch.terminated) * target_q[np.arange(32), a_star]
    np.testing.assert_allclose(agent.targets(batch), expected, rtol=1e-5)
    assert np.any(a_star != target_q.argmax(axis=1)), "hand-built case must disagree somewhere"


def test_one_small_update_moves_q_toward_its_target_and_not_the_target_net():
    rng = np.random.default_rng(3)
    agent = make_agent(lr=1e-4, loss="mse")
    batch = make_batch(rng, n=16)
    target_before = [p.copy() for p in agent.target.params]
    y = agent.targets(batch)
    rows = np.arange(16)
    gap_before = np.abs(agent.q_values(batch.obs)[rows, batch.action] - y)
    agent.update(batch)
    gap_after = np.abs(agent.q_values(batch.obs)[rows, batch.action] - y)
    assert gap_after.mean() < gap_before.mean(), (gap_before.mean(), gap_after.mean())
    for p, b in zip(agent.target.params, target_before):
        np.testing.assert_array_equal(p, b)
    agent.sync_target()
    for p, o in zip(agent.target.params, agent.online.params):
        np.testing.assert_array_equal(p, o)


def test_target_network_changes_only_at_its_sync():
    env = gym.make("CartPole-v1")
    config = short_config(learning_starts=10, target_update_every=50, n_step=DQNConfig.n_step)
    snapshots = {}

    def record(step, agent):
        snapshots[step] = agent.target.params[0].copy()

    train(env, config, seed=0, run=Run(callback=record))
    changed = [s for s in range(2, 121) if not np.array_equal(snapshots[s], snapshots[s - 1])]
    assert changed == [50, 100]


def test_without_a_target_network_each_update_of_a_burst_bootstraps_on_the_online_net():
    """target_update_every=0: every update's targets come from the online net as the
    update before it left it, by plain matrix algebra (no copy lags behind)."""
    config = DQNConfig(hidden=[16, 16], batch_size=8, gradient_steps=3, target_update_every=0)
    agent = DQNAgent(4, 2, config, np.random.default_rng(0))
    buffer = make_buffer(config, 4, np.random.default_rng(1))
    rng = np.random.default_rng(2)
    for _ in range(20):
        b = make_batch(rng, n=1)
        buffer.add(b.obs[0], b.action[0], b.reward[0], b.next_obs[0], b.terminated[0], 0.99)
    pairs, real_targets = [], agent.targets

    def spy(batch):
        q_next = manual_forward(agent.online.params, batch.next_obs)  # the online net now
        want = batch.reward + batch.discount * (1 - batch.terminated) * q_next.max(axis=1)
        pairs.append((real_targets(batch), want, agent.online.params[0].copy()))
        return pairs[-1][0]

    agent.targets = spy
    burst(agent, buffer, config, 1e-2, Run(), "")
    assert len(pairs) == 3  # one target computation per update, not one per burst
    for mine, want, _ in pairs:
        np.testing.assert_allclose(mine, want, rtol=1e-5)
    assert not np.array_equal(pairs[0][2], pairs[2][2])  # the net they came from moved


class StepRecorder(gym.Wrapper):
    """Keeps what every env.step returned, to compare with what the buffer stored."""

    def __init__(self, env):
        super().__init__(env)
        self.steps = []

    def step(self, action):
        out = self.env.step(action)
        self.steps.append((out[0].copy(), out[1], out[2], out[3]))
        return out


def test_truncation_stores_the_real_next_obs_and_is_not_terminal():
    # max_steps=2 on a 4-cell line: from x=0 the target at x=3 is out of reach, so every
    # episode ends by truncation, right after which the env is reset.
    env = StepRecorder(
        OneHotObservation(RobotArmEnv(width=4, height=1, target=(3, 0), max_steps=2))
    )
    config = DQNConfig(steps=8, learning_starts=7, hidden=[4], buffer_size=8, n_step=1)
    buf = train(env, config, seed=0).buffer
    for i, (next_obs, _, terminated, _truncated) in enumerate(env.steps):
        np.testing.assert_array_equal(buf.next_obs[i], next_obs)  # the real s'
        assert buf.terminated[i] == terminated == 0.0
    assert sum(truncated for *_, truncated in env.steps) == 4
    # the obs after a truncation is the reset one (x=0), not the s' stored before it
    np.testing.assert_array_equal(buf.obs[2], [1, 0, 0, 0])


def test_n_step_truncation_bootstraps_from_the_real_last_state():
    # The default n_step=20 window, flushed by a time limit every 2 steps: from x=0 the
    # target at x=3 is out of reach, so each episode ends truncated and hands the buffer
    # two transitions, (s0, a0, r0 + gamma r1, s2, gamma^2) and (s1, a1, r1, s2, gamma),
    # both bootstrapping (terminated = 0) from the real s2, not from the reset state.
    env = StepRecorder(
        OneHotObservation(RobotArmEnv(width=4, height=1, target=(3, 0), max_steps=2))
    )
    gamma = 0.9
    config = DQNConfig(steps=8, learning_starts=7, hidden=[4], buffer_size=8, gamma=gamma)
    assert config.n_step == 20
    buf = train(env, config, seed=0).buffer
    assert len(buf) == 8 and [s[3] for s in env.steps] == [False, True] * 4
    np.testing.assert_array_equal(buf.terminated, np.zeros(8))
    np.testing.assert_allclose(buf.discount, [gamma**2, gamma] * 4, rtol=1e-6)
    rewards = np.array([s[1] for s in env.steps])
    for e in range(4):
        r0, r1 = rewards[2 * e], rewards[2 * e + 1]
        np.testing.assert_allclose(buf.reward[2 * e : 2 * e + 2], [r0 + gamma * r1, r1], rtol=1e-6)
        for i in (2 * e, 2 * e + 1):
            np.testing.assert_array_equal(buf.next_obs[i], env.steps[2 * e + 1][0])


def test_terminal_penalty_is_applied_to_terminated_steps_only():
    env = StepRecorder(
        OneHotObservation(RobotArmEnv(width=2, height=1, target=(1, 0), max_steps=3))
    )
    config = DQNConfig(
        steps=60,
        learning_starts=59,
        terminal_penalty=-10.0,
        hidden=[4],
        buffer_size=60,
        n_step=1,
    )
    buf = train(env, config, seed=0).buffer
    rewards = np.array([r for _, r, _, _ in env.steps])
    terminated = np.array([t for _, _, t, _ in env.steps])
    assert terminated.any() and (~terminated).any()
    np.testing.assert_array_equal(buf.reward[terminated], rewards[terminated] - 10.0)
    np.testing.assert_array_equal(buf.reward[~terminated], rewards[~terminated])


def greedy_return_from(agent, env, start, gamma):
    obs, _ = env.reset(options={"start": start})
    g, discount, done = 0.0, 1.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(agent.act(obs))
        g += discount * reward
        discount *= gamma
        done = terminated or truncated
    return g


@pytest.mark.parametrize("variant", VARIANTS)
def test_greedy_policy_reaches_the_value_iteration_optimum_on_a_tiny_grid(variant):
    width, height, target, gamma = 4, 3, (3, 2), 0.9
    grid = RobotArmEnv(width=width, height=height, target=target, start=None, max_steps=20)
    q_star = value_iteration(grid, gamma)
    config = DQNConfig(
        env="tiny",
        steps=3000,
        learning_starts=200,
        train_every=1,
        gradient_steps=1,
        target_update_every=100,
        batch_size=32,
        lr=1e-3,
        buffer_size=5000,
        gamma=gamma,
        epsilon="linear(1.0, 0.1, 1500)",
        hidden=[32],
        n_step=1,
        loss="huber",
        init="he",
        **VARIANTS[variant],
    )
    # n_step=1: one-step Q-learning, whose fixed point is Q*. (Uncorrected n-step returns
    # from epsilon-greedy data are biased toward the exploring policy's values.)
    result = train(OneHotObservation(grid), config, seed=0)
    env = OneHotObservation(
        RobotArmEnv(width=width, height=height, target=target, start=None, max_steps=50)
    )
    for x, y in np.ndindex(width, height):
        if (x, y) == target:
            continue
        mine = greedy_return_from(result.agent, env, (x, y), gamma)
        assert mine == pytest.approx(q_star[x, y].max(), abs=1e-6), (
            f"{variant}, start {(x, y)}: greedy return {mine:.4f} vs V* {q_star[x, y].max():.4f}"
        )


def test_same_seed_same_numbers():
    env = gym.make("CartPole-v1")
    config = DQNConfig(steps=1500, learning_starts=200, hidden=[16])
    a, b = train(env, config, seed=4), train(env, config, seed=4)
    assert a.returns == b.returns and a.losses == b.losses
    for p, q in zip(a.agent.online.params, b.agent.online.params):
        np.testing.assert_array_equal(p, q)


@pytest.mark.parametrize(
    "env_id, fragment",
    [
        ("MountainCarContinuous-v0", "Discrete action space"),
    ],
)
def test_unsupported_spaces_are_refused(env_id, fragment):
    with pytest.raises(ValueError, match=fragment):
        train(gym.make(env_id), DQNConfig(steps=10), seed=0)
    with pytest.raises(ValueError, match="1-D Box observation"):
        train(RobotArmEnv(), DQNConfig(steps=10), seed=0)


@pytest.mark.parametrize(
    "overrides, fragment",
    [
        ({"steps": 0}, "steps=0 must be a positive integer"),
        ({"steps": -5}, "steps=-5"),
        ({"gamma": 1.5}, r"gamma=1.5 must be in \[0, 1\]"),
        ({"lr": 0.0}, r"lr=0.0 gives 0.0 at t=0; it must be in \(0, inf\]"),
        ({"epsilon": "1.5"}, "epsilon=1.5"),
        ({"loss": "l1"}, "loss='l1'"),
        ({"hidden": []}, "hidden=\\[\\]"),
    ],
)
def test_bad_config_is_refused_with_the_value_named(overrides, fragment):
    with pytest.raises(ValueError, match=fragment):
        train(gym.make("CartPole-v1"), DQNConfig(**overrides), seed=0)


def test_default_config_solves_cartpole():
    """The headline claim: the default recipe, one fixed seed, a greedy 475+."""
    env = gym.make("CartPole-v1")
    result = train(env, DQNConfig(), seed=0)
    returns = greedy_evaluate(result.agent, env, 20, seed=10_000)
    assert returns.mean() >= 475, f"greedy evaluation mean {returns.mean():.1f} < 475"


def test_n_step_transitions_hand_worked():
    from qlearn.replay import NStep

    window = NStep(3, gamma=0.5)
    steps = [(1.0, False, False), (2.0, False, False), (4.0, False, False), (8.0, True, True)]
    out = []
    for t, (r, terminated, done) in enumerate(steps):
        out += window.push(f"s{t}", t, r, f"s{t + 1}", terminated, done)
    # (obs, action, sum_k gamma^k r, s_{t+m}, terminated, gamma^m), worked by hand:
    assert out == [
        ("s0", 0, 1 + 0.5 * 2 + 0.25 * 4, "s3", False, 0.125),
        ("s1", 1, 2 + 0.5 * 4 + 0.25 * 8, "s4", True, 0.125),
        ("s2", 2, 4 + 0.5 * 8, "s4", True, 0.25),
        ("s3", 3, 8.0, "s4", True, 0.5),
    ]
    assert not window.pending


def test_n_step_truncation_inside_the_window_still_bootstraps_with_gamma_m():
    from qlearn.replay import NStep

    window = NStep(5, gamma=0.9)
    assert window.push("a", 0, 1.0, "b", False, False) == []
    out = window.push("b", 1, 1.0, "c", False, True)  # truncated after 2 steps
    assert out == [
        ("a", 0, 1.0 + 0.9, "c", False, pytest.approx(0.81)),
        ("b", 1, 1.0, "c", False, pytest.approx(0.9)),
    ]


def test_training_waits_for_the_first_n_step_transition():
    # One update per step from step 5 on, but only once the buffer holds a transition: the
    # 20-step window delivers its first one after step index 19, or at the end of the first
    # episode if that comes sooner (CartPole under random actions: ~20 steps).
    config = DQNConfig(
        steps=60,
        learning_starts=5,
        train_every=1,
        gradient_steps=1,
        n_step=20,
        hidden=[4],
        batch_size=4,
    )
    result = train(gym.make("CartPole-v1"), config, seed=0)
    first = min(19, result.lengths[0] - 1) if result.lengths else 19
    expected = 60 - max(5, first)
    assert len(result.losses) == expected, (len(result.losses), expected, result.lengths)


def test_n_step_targets_use_the_stored_discount():
    rng = np.random.default_rng(7)
    agent = make_agent(n_step=3)
    batch = make_batch(rng)._replace(discount=np.full(8, 0.99**3, np.float32))
    next_q = manual_forward(agent.target.params, batch.next_obs)
    expected = batch.reward + 0.99**3 * (1 - batch.terminated) * next_q.max(axis=1)
    np.testing.assert_allclose(agent.targets(batch), expected, rtol=1e-5)


def test_any_box_observation_discrete_action_env_works():
    # Acrobot-v1: a 6-d Box observation and 3 actions; nothing CartPole-specific may leak in.
    env = gym.make("Acrobot-v1")
    result = train(
        env,
        DQNConfig(
            env="Acrobot-v1",
            steps=600,
            learning_starts=100,
            train_every=50,
            gradient_steps=4,
            hidden=[16],
        ),
        seed=0,
    )
    assert result.agent.q_values(np.zeros((2, 6))).shape == (2, 3)
    # Bursts of 4 at steps 100, 150, ..., 550 (Acrobot's episodes last 500 steps, so the
    # 20-step window has delivered transitions long before step 100): 10 x 4 updates.
    assert result.env_steps == 600 and len(result.losses) == 10 * 4, len(result.losses)
    # Acrobot pays -1 per step and 0 for the step that swings up; its time limit is 500.
    for ret, length in zip(result.returns, result.lengths):
        assert ret == -(length if length == 500 else length - 1), (ret, length)


def test_prioritized_training_feeds_the_td_errors_back_as_priorities():
    # With lr = 1e-12 the network does not move, so the TD error of every stored transition
    # is the same now as when it was learned from: recomputed by plain matrix algebra,
    # p_i^alpha = (|y_i - Q(s_i, a_i)| + eps)^alpha must be what the sum tree holds for the
    # replayed slots (and a slot never replayed keeps the max priority it arrived with).
    config = DQNConfig(
        steps=300,
        learning_starts=50,
        train_every=1,
        gradient_steps=1,
        batch_size=16,
        n_step=3,
        hidden=[8, 8],
        lr=1e-12,
        prioritized=True,
        per_alpha=0.6,
    )
    result = train(gym.make("CartPole-v1"), config, seed=0)
    buf, agent = result.buffer, result.agent
    n = len(buf)
    next_q = manual_forward(agent.target.params, buf.next_obs[:n])
    y = buf.reward[:n] + buf.discount[:n] * (1 - buf.terminated[:n]) * next_q.max(axis=1)
    q_sa = manual_forward(agent.online.params, buf.obs[:n])[np.arange(n), buf.action[:n]]
    expected = (np.abs(y - q_sa) + config.per_eps) ** config.per_alpha
    leaves = buf.tree.values(np.arange(n))
    replayed = np.isclose(leaves, expected, rtol=1e-4)
    assert replayed.mean() > 0.8, (
        f"only {replayed.sum()} of {n} priorities are "
        f"(|delta| + eps)^alpha; leaves {leaves[:5]} vs "
        f"{expected[:5]}"
    )
    assert buf.max_priority == pytest.approx(max(1.0, (leaves ** (1 / 0.6)).max()), rel=1e-6)


def test_prioritized_beta_is_annealed_from_beta0_to_one():
    # Schaul et al. 2016: beta rises linearly from beta0 at step 0 to 1 at the end. Every
    # draw of a burst at env step t gets beta0 + (1 - beta0) * t / steps.
    from qlearn.prioritized import PrioritizedReplayBuffer

    betas = []
    original = PrioritizedReplayBuffer.sample

    def spy(self, batch_size, *, beta=0.4):
        betas.append(beta)
        return original(self, batch_size, beta=beta)

    config = DQNConfig(
        steps=200,
        learning_starts=20,
        train_every=10,
        gradient_steps=2,
        batch_size=8,
        n_step=1,
        hidden=[8],
        prioritized=True,
        per_beta0=0.3,
    )
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(PrioritizedReplayBuffer, "sample", spy)
        train(gym.make("CartPole-v1"), config, seed=0)
    expected = [0.3 + 0.7 * t / 200 for t in range(20, 200, 10) for _ in range(2)]
    np.testing.assert_allclose(betas, expected, rtol=1e-12)


def test_updates_clip_the_global_gradient_norm():
    # What the optimizer is handed is g * min(1, c / ||g||): read back from Adam's first
    # moment after one step (m = (1 - beta1) g), against an unclipped twin.
    rng = np.random.default_rng(5)
    batch = make_batch(rng, n=16)
    grads = {}
    for clip in (0.0, 1e-3, 1e9):
        agent = make_agent(seed=1, grad_clip=clip)
        agent.update(batch)
        grads[clip] = agent.optimizer.m / (1 - agent.optimizer.beta1)
    raw = grads[0.0]
    norm = np.linalg.norm(raw)
    assert norm > 1e-3, norm
    np.testing.assert_allclose(grads[1e-3], raw * 1e-3 / norm, rtol=1e-4)
    assert np.linalg.norm(grads[1e-3]) == pytest.approx(1e-3, rel=1e-4)
    np.testing.assert_array_equal(grads[1e9], raw)  # under the limit: untouched


def test_the_agent_is_built_from_its_config():
    agent = make_agent(lr="linear(0.01, 0.001, 100)", loss="mse")
    assert agent.optimizer.lr == 0.01  # the schedule at step 0
    assert make_agent().optimizer.lr == pytest.approx(2.3e-3)
    # mse: the loss of an update is mean (Q(s, a) - y)^2, whatever the TD errors' size
    rng = np.random.default_rng(8)
    batch = make_batch(rng, n=16)._replace(reward=np.full(16, 50.0, np.float32))
    q_sa = manual_forward(agent.online.params, batch.obs)[np.arange(16), batch.action]
    loss, td = agent.update(batch)
    assert loss == pytest.approx(np.mean(td**2), rel=1e-5) and np.abs(td).min() > 10
    np.testing.assert_allclose(td, agent.targets(batch) - q_sa, rtol=1e-5)
    assert agent.q_values(np.zeros((2, 4))).dtype == np.float32


def test_a_dueling_agent_has_a_dueling_target_network():
    agent = make_agent(dueling=True)
    assert agent.target.param_names() == agent.online.param_names()
    obs = np.random.default_rng(0).normal(size=(5, 4)).astype(np.float32)
    np.testing.assert_array_equal(agent.target.predict(obs), agent.online.predict(obs))


def test_polyak_sync_moves_the_target_by_tau():
    agent = make_agent(tau=0.1)
    rng = np.random.default_rng(9)
    for p in agent.online.params:
        p += rng.normal(size=p.shape).astype(p.dtype)
    before = [t.copy() for t in agent.target.params]
    agent.sync_target()
    for t, b, o in zip(agent.target.params, before, agent.online.params):
        np.testing.assert_allclose(t, 0.9 * b + 0.1 * o, rtol=1e-5, atol=1e-6)


def test_greedy_acting_draws_nothing_and_epsilon_explores_at_its_rate():
    agent = make_agent()
    obs = np.ones(4, np.float32)
    greedy = int(agent.q_values(obs[None])[0].argmax())
    before = agent.rng.bit_generator.state
    assert agent.act(obs, 0.0) == greedy and agent.rng.bit_generator.state == before
    picks = np.array([agent.act(obs, 0.3) for _ in range(4000)])
    # greedy with probability 1 - 0.3 + 0.3 / 2 = 0.85
    assert abs(np.mean(picks == greedy) - 0.85) < 0.025, np.mean(picks == greedy)


def short_config(**overrides):
    """A few hundred CartPole steps with an update every env step: milliseconds."""
    settings = dict(
        steps=120,
        learning_starts=20,
        train_every=1,
        gradient_steps=1,
        batch_size=8,
        hidden=[8],
        n_step=1,
    )
    return DQNConfig(**(settings | overrides))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("grad_clip", [0.0, 10.0])
def test_divergence_names_the_env_step_and_the_likely_cause(grad_clip):
    # lr = 1e10: the first Adam step moves every weight by ~1e10, so the second loss is
    # inf. Updates start at step index 20 (env step 21); the second is at env step 22.
    from qlearn.harness.run import TrainingDiverged

    config = short_config(lr="1e10", grad_clip=grad_clip)
    with pytest.raises(TrainingDiverged) as e:
        train(gym.make("CartPole-v1"), config, seed=0)
    expected = (
        "the loss became inf at env step 22 (gradient step 2); the learning rate (1e10) is "
        "probably too high"
        + (", and gradient clipping is off (grad_clip=0)" if not grad_clip else "")
    )
    assert str(e.value) == expected, f"mine {str(e.value)!r} vs {expected!r}"
    assert len(e.value.result.losses) == 1  # what was learned before it


def test_the_config_seed_is_used_unless_a_seed_is_passed_and_settings_override_fields():
    env = gym.make("CartPole-v1")
    by_config = train(env, short_config(seed=3))
    by_argument = train(env, short_config(), seed=3)
    other = train(env, short_config(seed=3), seed=0)
    assert by_config.losses == by_argument.losses and by_config.returns == by_argument.returns
    np.testing.assert_array_equal(
        by_config.agent.online.flat_params, by_argument.agent.online.flat_params
    )
    assert other.losses != by_config.losses  # the argument wins over config.seed
    # keyword settings over the config: 50 steps with the first update at step index 20
    result = train(env, short_config(), seed=0, steps=50)
    assert result.env_steps == 50 and len(result.losses) == 30, (result.env_steps, result.losses)


def test_the_result_reports_episodes_env_steps_and_the_wall_time():
    import time

    env = gym.make("CartPole-v1")
    t0 = time.perf_counter()
    result = train(env, short_config(steps=200), seed=1)
    elapsed = time.perf_counter() - t0
    assert result.env_steps == 200 and len(result.losses) == 180
    assert 0 < result.wall_seconds <= elapsed, (result.wall_seconds, elapsed)
    # CartPole pays 1 per step: each finished episode's return is its length
    assert result.returns == [float(n) for n in result.lengths] and len(result.lengths) >= 2
    assert sum(result.lengths) <= 200 and result.snapshot is None
    assert len(result.buffer) == 200  # n_step=1: one transition per env step, none pending


def test_default_config_applies_the_recipe_of_the_env_and_defaults_elsewhere():
    from qlearn.dqn import default_config

    acrobot = default_config("Acrobot-v1")
    # from the Acrobot-v1 recipe (RL-Zoo's settings, qlearn/envs/recipes.py)
    assert (acrobot.env, acrobot.steps, acrobot.lr, acrobot.loss, acrobot.n_step) == (
        "Acrobot-v1",
        100_000,
        "6.3e-4",
        "huber",
        1,
    )
    # CartPole's recipe: the defaults three times as long (150k steps), the lr falling to a tenth
    cartpole = default_config("CartPole-v1")
    assert (cartpole.steps, cartpole.lr, cartpole.eval_every) == (
        3 * DQNConfig().steps,
        "linear(2.3e-3, 2.3e-4, 150000)",
        25_000,
    )
    assert (
        dataclasses.replace(cartpole, steps=50_000, lr="2.3e-3", eval_every=12_500) == DQNConfig()
    )
    assert default_config("qlearn/Unknown-v0") == DQNConfig(env="qlearn/Unknown-v0")


def test_space_refusals_say_what_dqn_needs():
    from qlearn.dqn import check_spaces

    with pytest.raises(ValueError) as e:
        check_spaces(gym.make("MountainCarContinuous-v0"))
    assert str(e.value).startswith(
        "DQN needs a Discrete action space; MountainCarContinuous-v0 has Box("
    ), str(e.value)
    with pytest.raises(ValueError) as e:
        check_spaces(RobotArmEnv())
    assert str(e.value).startswith("DQN needs a 1-D Box observation; got MultiDiscrete("), str(
        e.value
    )
    assert str(e.value).endswith("(wrap a grid env in qlearn.envs.OneHotObservation)")
    assert check_spaces(gym.make("Acrobot-v1")) == (6, 3)


def test_schedules_are_checked_over_the_run_length_and_hidden_sizes_must_be_positive():
    # lr linear from 1e-3 to -1e-3 over 400 steps is 1e-3 - 2e-3 t / 400: still
    # 5e-6 > 0 at t = 199, the last step of a 200-step run, but 0 at t = 200.
    assert DQNConfig(steps=200, lr="linear(0.001, -0.001, 400)").steps == 200
    with pytest.raises(ValueError, match=r"gives 0.0 at t=200; it must be in \(0, inf\]$"):
        DQNConfig(steps=201, lr="linear(0.001, -0.001, 400)")
    with pytest.raises(ValueError) as e:
        DQNConfig(hidden=[8, 0])
    expected = "hidden=[8, 0] must be a non-empty list of positive integers"
    assert str(e.value) == expected, f"mine {str(e.value)!r} vs {expected!r}"


def test_an_env_without_a_spec_is_named_by_its_repr_when_refused():
    # An env built directly (no gymnasium.make) has spec None: the message shows the env.
    class BoxActions(gym.Env):
        observation_space = gym.spaces.Box(-1.0, 1.0, (3,))
        action_space = gym.spaces.Box(-1.0, 1.0, (1,))

    env = BoxActions()
    from qlearn.dqn import check_spaces

    with pytest.raises(ValueError) as e:
        check_spaces(env)
    expected = f"DQN needs a Discrete action space; {env} has {env.action_space}"
    assert str(e.value) == expected, f"mine {str(e.value)!r} vs {expected!r}"


def test_greedy_evaluate_plays_the_argmax_of_q_from_the_seeded_reset_on():
    # The reference: the same episodes played by hand, the action the argmax of Q computed
    # by plain matrix algebra, the first reset seeded and the later ones continuing.
    agent = make_agent(seed=2)
    env = gym.make("CartPole-v1")
    mine = greedy_evaluate(agent, env, 3, seed=5)
    by_hand = []
    for i in range(3):
        obs, _ = env.reset(seed=5 if i == 0 else None)
        ret, done = 0.0, False
        while not done:
            action = int(manual_forward(agent.online.params, obs[None]).argmax())
            obs, reward, terminated, truncated, _ = env.step(action)
            ret, done = ret + reward, terminated or truncated
        by_hand.append(ret)
    np.testing.assert_array_equal(mine, by_hand)


def test_the_prioritized_buffer_gets_the_configured_alpha_eps_and_capacity():
    from qlearn.dqn import make_buffer

    config = DQNConfig(prioritized=True, per_alpha=0.3, per_eps=0.01, buffer_size=5)
    buf = make_buffer(config, 3, np.random.default_rng(0))
    assert (buf.alpha, buf.eps) == (0.3, 0.01), (buf.alpha, buf.eps)
    for i in range(7):  # two more than it holds
        buf.add(np.full(3, i), 0, 1.0, np.zeros(3), False, 0.5)
    assert len(buf) == 5
    batch = buf.sample(4, beta=1.0)
    np.testing.assert_array_equal(batch.discount, np.full(4, 0.5, np.float32))


def test_a_hidden_layer_of_one_unit_is_allowed():
    assert DQNConfig(hidden=[1]).hidden == [1]
    agent = DQNAgent(4, 2, DQNConfig(hidden=[1, 1]), np.random.default_rng(0))
    assert agent.q_values(np.zeros((2, 4))).shape == (2, 2)


def test_progress_reports_each_episode_with_the_epsilon_of_its_last_step():
    # epsilon linear from 1 to 0 over 100 steps: the episode that ends at env step n
    # (step index n - 1) reports 1 - (n - 1) / 100. CartPole returns equal lengths.
    records = []
    config = short_config(steps=100, epsilon="linear(1.0, 0.0, 100)")
    result = train(gym.make("CartPole-v1"), config, seed=0, run=Run(progress=records.append))
    assert len(records) == len(result.lengths) >= 2
    ends = np.cumsum(result.lengths)
    for k, (record, end) in enumerate(zip(records, ends)):
        assert record["episode"] == k + 1 and record["env_steps"] == end
        assert record["length"] == result.lengths[k] and record["return"] == result.returns[k]
        assert record["epsilon"] == pytest.approx(1 - (end - 1) / 100), (record, end)


def test_the_learning_rate_schedule_is_followed_step_by_step():
    # lr linear from 0.01 to 0.001 over 100 steps; the last update is at step index 49:
    # 0.01 + (49 / 100) (0.001 - 0.01) = 0.00559.
    result = train(gym.make("CartPole-v1"), short_config(steps=50, lr="linear(0.01, 0.001, 100)"))
    assert result.agent.optimizer.lr == pytest.approx(0.00559, rel=1e-12)


def test_a_save_hook_is_called_every_60_seconds_by_default_or_every_save_every(monkeypatch):
    # A fake clock that reads one second per env step (set by the callback, which runs
    # before the save check): saves at env steps 60 and 120 of 130.
    import qlearn.harness.run

    clock, saves = [0.0], []
    monkeypatch.setattr(qlearn.harness.run.time, "monotonic", lambda: clock[0])

    def tick(env_steps, agent):
        clock[0] = float(env_steps)

    train(
        gym.make("CartPole-v1"), short_config(steps=130), run=Run(callback=tick, save=saves.append)
    )
    assert [arrays_meta[1]["env_steps"] for arrays_meta in saves] == [60, 120]
    # and every save_every seconds when it is given: 25 s, so at 25, 50, 75, 100 and 125
    clock[0], saves[:] = 0.0, []
    train(
        gym.make("CartPole-v1"),
        short_config(steps=130),
        run=Run(callback=tick, save=saves.append, save_every=25.0),
    )
    assert [arrays_meta[1]["env_steps"] for arrays_meta in saves] == [25, 50, 75, 100, 125]


# DQNConfig: the defaults are the CartPole-v1 recipe its docstring cites, and a bad value


# RL-Zoo's CartPole-v1 entry (rl-baselines3-zoo, hyperparams/dqn.yml), the source the
# docstring names: n_timesteps 5e4, learning_rate 2.3e-3, batch_size 64, buffer_size 1e5,
# learning_starts 1000, gamma 0.99, train_freq 256, gradient_steps 128,
# exploration_fraction 0.16 (of 5e4 steps: 8,000), exploration_final_eps 0.04; SB3's
# default max_grad_norm 10.
RL_ZOO_CARTPOLE = dict(
    steps=50_000,
    lr="2.3e-3",
    batch_size=64,
    buffer_size=100_000,
    learning_starts=1_000,
    gamma=0.99,
    train_every=256,
    gradient_steps=128,
    epsilon=f"linear(1.0, 0.04, {int(0.16 * 50_000)})",
    grad_clip=10.0,
)


def test_defaults_are_rl_zoos_cartpole_recipe():
    config = DQNConfig()
    mine = {k: getattr(config, k) for k in RL_ZOO_CARTPOLE}
    assert mine == RL_ZOO_CARTPOLE


def test_every_field_has_one_line_of_help():
    for f in dataclasses.fields(DQNConfig):
        help_text = f.metadata.get("help", "")
        assert help_text and "\n" not in help_text, f.name


@pytest.mark.parametrize(
    "overrides, fragment",
    [
        ({"steps": 0}, "steps=0 must be a positive integer"),
        ({"gamma": 1.5}, r"gamma=1.5 must be in \[0, 1\]"),
        ({"lr": 0.0}, r"lr=0.0 gives 0.0 at t=0; it must be in \(0, inf\]"),
        ({"lr": "linear(1e-3, 0, 100)"}, r"lr=.* gives 0.0 at t=\d+"),
        ({"tau": 0.0}, r"tau=0.0 must be in \(0, 1\]"),
        ({"per_alpha": 1.5}, r"per_alpha=1.5 must be in \[0, 1\]"),
        ({"per_eps": 0.0}, "per_eps=0.0 must be > 0"),
        ({"epsilon": "linear(1.0, -0.1, 100)"}, "epsilon=.* gives -0.1"),
        ({"init": "xavier"}, "init='xavier'; valid: 'pytorch', 'he', 'glorot'"),
        ({"hidden": [64, 0]}, r"hidden=\[64, 0\] must be a non-empty list"),
    ],
)
def test_a_bad_value_is_refused_naming_it_and_what_is_valid(overrides, fragment):
    with pytest.raises(ValueError, match=fragment):
        DQNConfig(**overrides)


def test_the_greedy_action_is_the_argmax_of_the_online_network_whatever_the_target_holds():
    agent = make_agent()
    rng = np.random.default_rng(1)
    for p in agent.target.params:  # a target net that disagrees with the online one
        p[...] = rng.normal(scale=2.0, size=p.shape)
    obs = rng.normal(size=(64, 4)).astype(np.float32)
    online_best = manual_forward(agent.online.params, obs).argmax(axis=1)
    target_best = manual_forward(agent.target.params, obs).argmax(axis=1)
    assert (online_best != target_best).any()  # the test can tell the two nets apart
    acted = np.array([agent.act(o, 0.0) for o in obs])
    np.testing.assert_array_equal(acted, online_best)
    np.testing.assert_allclose(agent.q_values(obs), manual_forward(agent.online.params, obs))


def trained_agent(updates, seed=0):
    """An agent after ``updates`` gradient steps on seeded batches, and the batch generator."""
    agent = make_agent(seed)
    rng = np.random.default_rng(100 + seed)
    for _ in range(updates):
        agent.update(make_batch(rng))
    return agent, rng


def test_a_resumed_agent_takes_the_uninterrupted_agents_next_update_to_the_bit(tmp_path):
    from qlearn.harness.checkpoint import load, save

    uncut, rng = trained_agent(3)
    save(tmp_path / "c.npz", uncut.state(), agent="dqn", env="e", config={})
    arrays, _ = load(tmp_path / "c.npz", agent="dqn")
    resumed = make_agent(seed=7)  # other weights, a fresh Adam: all from the file
    resumed.load_state(arrays)
    assert resumed.optimizer.t == 3
    batch = make_batch(rng)
    for agent in (uncut, resumed):
        agent.update(batch)
    assert uncut.optimizer.t == resumed.optimizer.t == 4
    for name, array in uncut.state().items():  # online, target, adam.m, adam.v, adam.t
        np.testing.assert_array_equal(resumed.state()[name], array, err_msg=name)
    # a resume that restored the weights only (a fresh Adam) would take another step
    fresh = make_agent(seed=7)
    fresh.load_state(
        {k: v for k, v in arrays.items() if not k.startswith("adam.")}
        | {
            "adam.m": np.zeros_like(arrays["adam.m"]),
            "adam.v": np.zeros_like(arrays["adam.v"]),
            "adam.t": np.array(0),
        }
    )
    fresh.update(batch)
    assert not np.array_equal(fresh.online.flat_params, uncut.online.flat_params)


def test_a_checkpoint_holds_adams_moments_and_step_count_as_they_are():
    agent, _ = trained_agent(2)
    state = agent.state()
    np.testing.assert_array_equal(state["adam.m"], agent.optimizer.m)
    np.testing.assert_array_equal(state["adam.v"], agent.optimizer.v)
    assert int(state["adam.t"]) == 2 and np.abs(state["adam.v"]).sum() > 0
    other = make_agent(seed=5)
    other.load_state(state)
    np.testing.assert_array_equal(other.optimizer.m, agent.optimizer.m)
    np.testing.assert_array_equal(other.optimizer.v, agent.optimizer.v)
    assert other.optimizer.t == 2
    np.testing.assert_array_equal(other.target.flat_params, agent.target.flat_params)


class GoalAtTheLimit(gym.Env):
    """Two cells as one-hot vectors: A -> B (reward 0), B -> A (reward 1, terminated).
    Under a TimeLimit of 2 steps gymnasium marks each goal step truncated as well."""

    observation_space = gym.spaces.Box(0.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.s = 0
        return np.eye(2, dtype=np.float32)[0], {}

    def step(self, action):
        self.s = 1 - self.s
        return np.eye(2, dtype=np.float32)[self.s], float(self.s == 0), self.s == 0, False, {}


@pytest.mark.parametrize("n_step", [1, 3])
def test_a_step_both_terminated_and_truncated_is_stored_as_terminal(n_step):
    env = StepRecorder(gym.wrappers.TimeLimit(GoalAtTheLimit(), max_episode_steps=2))
    config = DQNConfig(steps=8, learning_starts=7, hidden=[4], buffer_size=8, n_step=n_step)
    result = train(env, config, seed=0)
    assert [(term, trunc) for *_, term, trunc in env.steps] == [(False, False), (True, True)] * 4
    # every transition reaches the goal step (n >= 2) or is it (n = 1): from A it ends at
    # the goal within the window, from B it is the goal step; all are terminal, none bootstraps
    stored = result.buffer.terminated[: len(result.buffer)]
    want = [0.0, 1.0] * 4 if n_step == 1 else [1.0] * 8
    np.testing.assert_array_equal(stored, want)


# Each bounded field's lowest value, written out from the meaning of the field (not read
# from its doc()): (lowest, excluded?). A count of steps or episodes starts at 1, a seed,
# a delay or a clipping norm (0: off) at 0; a step size, tau and per_eps must be above 0.
DQN_LOWEST = {
    "steps": (1, False),
    "seed": (0, False),
    "lr": (0.0, True),
    "batch_size": (1, False),
    "buffer_size": (1, False),
    "gamma": (0.0, False),
    "learning_starts": (0, False),
    "train_every": (1, False),
    "gradient_steps": (1, False),
    "n_step": (1, False),
    "target_update_every": (0, False),  # 0: no target network
    "tau": (0.0, True),
    "epsilon": (0.0, False),
    "grad_clip": (0.0, False),
    "per_alpha": (0.0, False),
    "per_beta0": (0.0, False),
    "per_eps": (0.0, True),
    "eval_episodes": (1, False),
    "eval_every": (1, False),
    "sigma0": (0.0, False),  # 0: no noise, the mean weights alone
    "atoms": (2, False),  # a distribution needs two points of support
    "quantiles": (1, False),
    "kappa": (0.0, False),  # 0: the plain quantile loss
}


def at_and_below(cls, name, lowest):
    """The value on the bound and one just below it, of the field's own kind."""
    f = cls.__dataclass_fields__[name]
    below = lowest - 1 if isinstance(lowest, int) else lowest - 1e-9
    if f.metadata.get("schedule"):
        return str(lowest), str(below)
    return lowest, below


def test_every_bounded_field_is_in_the_table_of_lowest_values():
    bounded = {f.name for f in dataclasses.fields(DQNConfig) if f.metadata.get("low") is not None}
    assert bounded == set(DQN_LOWEST), bounded ^ set(DQN_LOWEST)


@pytest.mark.parametrize("name", sorted(DQN_LOWEST))
def test_each_field_accepts_its_lowest_value_and_refuses_the_one_below(name):
    lowest, excluded = DQN_LOWEST[name]
    at, below = at_and_below(DQNConfig, name, lowest)
    with pytest.raises(ValueError, match=rf"^{name}="):
        DQNConfig(**{name: below})
    if excluded:  # 0 is refused, a hair above it is fine
        with pytest.raises(ValueError, match=rf"^{name}="):
            DQNConfig(**{name: at})
        above = "1e-9" if isinstance(at, str) else 1e-9
        assert getattr(DQNConfig(**{name: above}), name) == above
    else:
        assert getattr(DQNConfig(**{name: at}), name) == at


# --- Rainbow's noisy networks and distributional heads, as flags -------------------------

TINY = dict(hidden=[8], batch_size=4, learning_starts=0, n_step=1)


def tiny_agent(**settings):
    config = DQNConfig(**(TINY | settings))
    return DQNAgent(3, 2, config, np.random.default_rng(0))


def tiny_batch(rng, n=4, obs_dim=3):
    return Batch(
        obs=rng.normal(size=(n, obs_dim)).astype(np.float32),
        action=rng.integers(2, size=n),
        reward=rng.normal(size=n).astype(np.float32),
        next_obs=rng.normal(size=(n, obs_dim)).astype(np.float32),
        terminated=np.array([0, 1, 0, 0][:n], np.float32),
        indices=np.arange(n),
    )


def test_noisy_turns_epsilon_off_and_refuses_an_epsilon_schedule():
    assert DQNConfig(noisy=True).epsilon == "0"
    assert DQNConfig(noisy=True, epsilon="0").epsilon == "0"
    with pytest.raises(ValueError, match=r"^epsilon='linear\(1, 0.1, 100\)' with noisy=True"):
        DQNConfig(noisy=True, epsilon="linear(1, 0.1, 100)")


@pytest.mark.parametrize(
    "overrides, fragment",
    [
        ({"distributional": "iqn"}, "distributional='iqn'; valid: 'none', 'c51', 'qr'"),
        ({"distributional": "c51", "atoms": 1}, "atoms=1 must be"),
        ({"distributional": "c51", "v_min": 5.0, "v_max": 5.0}, "v_min=5.0 must be below"),
        ({"distributional": "qr", "quantiles": 0}, "quantiles=0 must be"),
        ({"distributional": "qr", "kappa": -1.0}, "kappa=-1.0 must be"),
        ({"noisy": True, "sigma0": -0.1}, "sigma0=-0.1 must be"),
    ],
)
def test_bad_rainbow_settings_are_refused_in_one_line_naming_the_setting(overrides, fragment):
    with pytest.raises(ValueError, match=fragment) as info:
        DQNConfig(**overrides)
    assert "\n" not in str(info.value)


def noise_of(net):
    return np.concatenate([layer.eps_W.ravel() for layer in noisy_layers(net)])


def test_noisy_agent_draws_online_noise_each_act_and_both_nets_noise_each_update():
    agent = tiny_agent(noisy=True)
    obs = np.zeros(3, np.float32)
    before = noise_of(agent.online)
    agent.act(obs, 0.0)
    after_act = noise_of(agent.online)
    assert not np.array_equal(before, after_act), "acting did not resample the online noise"
    target_before = noise_of(agent.target)
    agent.update(tiny_batch(np.random.default_rng(1)))
    online, target = noise_of(agent.online), noise_of(agent.target)
    assert not np.array_equal(online, after_act) and not np.array_equal(target, target_before)
    assert not np.array_equal(online, target), "online and target nets share their noise"


def test_noisy_greedy_action_uses_the_mean_weights_and_draws_nothing():
    agent = tiny_agent(noisy=True)
    obs = np.random.default_rng(2).normal(size=3).astype(np.float32)
    state = agent.rng.bit_generator.state
    with mean_weights(agent.online):
        expected = int(agent.online.predict(obs).argmax())
    assert agent.greedy_action(obs) == expected
    assert agent.rng.bit_generator.state == state, "greedy evaluation drew from the generator"
    assert not agent.online.layers[0].mean_weights  # back to noisy afterwards


@pytest.mark.parametrize("double", [False, True])
def test_c51_targets_project_the_target_nets_distribution_of_the_chosen_action(double):
    agent = tiny_agent(distributional="c51", atoms=7, v_min=-3.0, v_max=3.0, double=double)
    batch = tiny_batch(np.random.default_rng(3))
    head = agent.target.layers[-1]
    logits = agent.target.predict(batch.next_obs)  # (B, A, K)
    probs = np.exp(logits) / np.exp(logits).sum(axis=-1, keepdims=True)
    chooser = agent.online if double else agent.target
    chooser_logits = chooser.predict(batch.next_obs)
    chooser_probs = np.exp(chooser_logits) / np.exp(chooser_logits).sum(-1, keepdims=True)
    a_star = (chooser_probs @ head.support).argmax(axis=1)  # the greedy action by the mean
    expected = categorical_projection(
        batch.reward, probs[np.arange(4), a_star], batch.terminated, 0.99, head.support
    )
    np.testing.assert_allclose(agent.distributional_targets(batch), expected, rtol=1e-5, atol=1e-7)


def test_qr_targets_are_reward_plus_discounted_target_quantiles_of_the_greedy_action():
    agent = tiny_agent(distributional="qr", quantiles=5)
    batch = tiny_batch(np.random.default_rng(4))
    theta = agent.target.predict(batch.next_obs)  # (B, A, N)
    a_star = theta.mean(axis=2).argmax(axis=1)
    expected = (
        batch.reward[:, None]
        + 0.99 * (1 - batch.terminated[:, None]) * theta[np.arange(4), a_star]
    )
    y = agent.distributional_targets(batch)
    np.testing.assert_allclose(y, expected, rtol=1e-6)
    assert np.array_equal(y[1], np.full(5, batch.reward[1]))  # terminal: r alone


@pytest.mark.parametrize("distributional", ["c51", "qr"])
def test_distributional_update_sets_the_loss_gradient_of_the_taken_actions(distributional):
    agent = tiny_agent(distributional=distributional, atoms=5, quantiles=3, grad_clip=0.0)
    batch = tiny_batch(np.random.default_rng(5))
    y = agent.distributional_targets(batch)
    out = agent.online.predict(batch.obs)
    rows = np.arange(4)
    if distributional == "c51":
        loss_ref, d = cross_entropy_loss(out[rows, batch.action], y)
    else:
        loss_ref, d = quantile_huber_loss(out[rows, batch.action], y)
    dout = np.zeros(out.shape, out.dtype)
    dout[rows, batch.action] = d
    agent.online.forward(batch.obs)
    agent.online.backward(dout)
    expected = agent.online.flat_grads.copy()
    loss, td_errors = agent.update(batch, y=y)
    assert loss == pytest.approx(loss_ref, rel=1e-6) and td_errors.shape == (4,)
    np.testing.assert_allclose(agent.online.flat_grads, expected, rtol=1e-5, atol=1e-8)


# At 20,000 env steps (the default recipe's 50,000 solves CartPole), greedy mean of 20
# episodes on seeds 0, 1, 2: c51 500, 500, 500; qr 500, 500, 500; noisy 281.6, 161.4, 500
# (noisy is the weakest here: its sigma0 = 0.5 explores less at first than epsilon = 1).
RAINBOW_STEPS, RAINBOW_BAR = 20_000, 200


@pytest.mark.parametrize(
    "variant",
    [
        # noisy and c51 learn through the same loop as qr; their heads and losses are held
        # to finite differences and to the paper's formulas in their own files
        pytest.param(dict(noisy=True), marks=pytest.mark.slow),
        pytest.param(dict(distributional="c51"), marks=pytest.mark.slow),
        dict(distributional="qr"),
        pytest.param(
            dict(noisy=True, distributional="c51", double=True, dueling=True, prioritized=True),
            marks=pytest.mark.slow,  # ~20 s: each piece is tested on its own above
        ),
    ],
    ids=["noisy", "c51", "qr", "noisy-c51-double-dueling-per"],
)
def test_each_rainbow_variant_learns_cartpole_on_a_small_budget(variant):
    env = gym.make("CartPole-v1")
    result = train(env, DQNConfig(steps=RAINBOW_STEPS, **variant), seed=0)
    returns = greedy_evaluate(result.agent, env, 10, seed=10_000)
    assert returns.mean() >= RAINBOW_BAR, f"greedy mean {returns.mean():.1f} < {RAINBOW_BAR}"


def largest_visited_q(config, seed):
    """The largest |Q(s, a)| of the online net over the states it visited, looked at every
    250 env steps (as benchmarks/deadly_triad.py measures soft divergence)."""
    env, seen, largest = gym.make("CartPole-v1"), [], [0.0]

    def probe(env_steps, agent):
        seen.append(obs_of[0])
        if env_steps % 250 == 0:
            largest[0] = max(largest[0], float(np.abs(agent.q_values(np.array(seen))).max()))
            seen.clear()

    class Keep(gym.Wrapper):
        def step(self, action):
            out = self.env.step(action)
            obs_of[0] = out[0]
            return out

    obs_of = [None]
    train(Keep(env), config, seed, run=Run(callback=probe))
    return largest[0]


@pytest.mark.slow  # ~25 s: four 50k-step CartPole runs
def test_without_target_network_and_replay_q_grows_past_any_return_where_the_recipe_does_not():
    """Soft divergence (van Hasselt et al. 2018): CartPole's discounted return is at most
    1 / (1 - gamma) = 100. Measured (benchmarks/README.md, seeds 0-9): the recipe's largest
    |Q| 108-121, with neither trick 207-20,512. Bound: 1.5 x the largest return."""
    bound = 1.5 / (1 - DQNConfig.gamma)
    recipe = largest_visited_q(DQNConfig(), seed=0)
    neither = [
        largest_visited_q(DQNConfig(target_update_every=0, buffer_size=64), seed)
        for seed in range(3)
    ]
    assert recipe < bound, f"the recipe's largest |Q| {recipe:.1f} >= {bound}"
    assert sum(q > bound for q in neither) >= 2, f"without both: {neither}, bound {bound}"


# --- issue 33, fifth mutation pass: what dqn.py's own tests did not reach -----------------


def test_a_noisy_agent_takes_epsilon_0_in_either_spelling_and_refuses_others_in_one_sentence():
    assert DQNConfig(noisy=True, epsilon="0.0").epsilon == "0.0"
    assert DQNConfig(noisy=True, epsilon=" 0 ").epsilon == " 0 "
    with pytest.raises(ValueError) as info:
        DQNConfig(noisy=True, epsilon="0.1")
    assert str(info.value) == (
        "epsilon='0.1' with noisy=True: noisy networks explore by themselves; leave "
        "epsilon at its default (it becomes 0) or set 0"
    )


@pytest.mark.parametrize(
    "component",
    [dict(double=True), dict(dueling=True), dict(prioritized=True), dict(noisy=True),
     dict(distributional="c51"), dict(distributional="qr")],
    ids=lambda c: next(iter(c)) + (f"={c['distributional']}" if "distributional" in c else ""),
)  # fmt: skip
def test_rainbow_needs_one_of_its_components_on_and_alone_is_refused_in_one_sentence(component):
    assert DQNConfig(rainbow=True, **component).rainbow is True  # any one component will do
    with pytest.raises(ValueError) as info:
        DQNConfig(rainbow=True)
    assert str(info.value) == (
        "rainbow=True with none of Rainbow's components on: the preset is applied by "
        "qlearn.dqn.default_config(env, rainbow=True) or --rainbow"
    )


def test_a_bad_seed_or_learning_starts_at_the_run_length_is_refused_in_one_sentence():
    env = gym.make("CartPole-v1")
    with pytest.raises(ValueError) as info:
        train(env, short_config(), seed=-1)
    assert str(info.value) == "seed=-1 must be an integer >= 0"
    with pytest.raises(ValueError) as info:  # learning_starts = steps: no update at all
        train(env, short_config(steps=30, learning_starts=30))
    assert str(info.value) == (
        "learning_starts=30 >= steps=30: nothing would be learned; lower learning_starts "
        "or raise steps"
    )
    assert len(train(env, short_config(steps=30, learning_starts=29)).losses) == 1


def test_a_run_stopped_mid_episode_and_resumed_ends_as_the_uninterrupted_run_to_the_bit():
    """Through train's own hooks: the snapshot must hold the replay buffer and the n-step
    window, and the resumed loop must start at the step the cut one stopped after."""
    config = short_config(n_step=3, target_update_every=10)
    whole = train(gym.make("CartPole-v1"), config, seed=2)
    polls = []  # stop() is polled once after each env step: stop after the 57th
    stop = lambda: polls.append(0) or len(polls) == 57  # noqa: E731
    cut = train(gym.make("CartPole-v1"), config, seed=2, run=Run(stop=stop))
    assert cut.env_steps == 57 and cut.snapshot is not None
    arrays, _ = cut.snapshot
    assert len(arrays["window.action"]) > 0, "no n-step transitions pending at the cut"
    rest = train(gym.make("CartPole-v1"), config, seed=2, run=Run(resume=cut.snapshot))
    assert rest.snapshot is None and rest.env_steps == whole.env_steps == 120
    assert rest.losses == whole.losses and rest.returns == whole.returns
    np.testing.assert_array_equal(rest.agent.online.flat_params, whole.agent.online.flat_params)
    mine, reference = rest.buffer.state(), whole.buffer.state()
    assert sorted(mine) == sorted(reference)
    for name in reference:
        np.testing.assert_array_equal(mine[name], reference[name], err_msg=name)


def test_prioritized_training_follows_the_lr_schedule_and_names_it_when_it_diverges():
    # As test_the_learning_rate_schedule_is_followed_step_by_step: 0.00559 at step index 49.
    config = short_config(steps=50, lr="linear(0.01, 0.001, 100)", prioritized=True)
    result = train(gym.make("CartPole-v1"), config)
    assert result.agent.optimizer.lr == pytest.approx(0.00559, rel=1e-12)
    from qlearn.harness.run import TrainingDiverged

    with pytest.raises(TrainingDiverged) as e, np.errstate(all="ignore"):
        train(gym.make("CartPole-v1"), short_config(lr="1e10", prioritized=True), seed=0)
    assert str(e.value) == (
        "the loss became inf at env step 22 (gradient step 2); the learning rate (1e10) is "
        "probably too high"
    )


@pytest.mark.parametrize("distributional", ["c51", "qr"])
def test_a_distributional_burst_is_its_updates_one_after_another(distributional):
    """A C51 or QR burst computes all its batches' target distributions in pieces (the
    head's own targets); the plain loop must give the same network."""
    heads = dict(distributional=distributional, atoms=11, quantiles=5)
    config = DQNConfig(hidden=[16], batch_size=8, gradient_steps=4, **heads)
    agents, buffers = twin_agents(config, 50, reward_scale=50)
    losses = [agents[0].update(buffers[0].sample(8), lr=1e-3)[0] for _ in range(4)]
    run = Run()
    burst(agents[1], buffers[1], config, 1e-3, run, hint="")
    np.testing.assert_allclose(run.losses, losses, rtol=1e-5)
    np.testing.assert_allclose(
        agents[1].online.flat_params, agents[0].online.flat_params, rtol=1e-5, atol=1e-7
    )


def test_the_memory_guard_counts_56_bytes_a_row_for_4_floats_and_refuses_past_4_gib(monkeypatch):
    """A row holds obs and next_obs as float32 (8 bytes per dimension) and 24 bytes of
    action, reward, terminated and discount. No buffer is allocated: the classes are
    replaced by a recorder."""
    import qlearn.dqn

    made = []
    monkeypatch.setattr(qlearn.dqn, "ReplayBuffer", lambda n, shape, **kw: made.append((n, shape)))
    rng = np.random.default_rng(0)
    # obs_dim 1: 32 bytes a row; 2**27 rows are 4 GiB exactly, which is allowed
    make_buffer(DQNConfig(buffer_size=2**27), 1, rng)
    assert made == [(2**27, (1,))]
    # obs_dim 5: 64 bytes a row; 69,531,250 rows are 4,450,000,000 bytes: 4.45 GB, "4.5"
    with pytest.raises(ValueError) as info:
        make_buffer(DQNConfig(buffer_size=69_531_250), 5, rng)
    assert str(info.value) == (
        "buffer_size=69531250: the replay buffer would need 4.5 GB of memory; make it smaller"
    )
    # obs_dim 4: 56 bytes a row; 4 GiB / 56 = 76,695,844.6 rows
    make_buffer(DQNConfig(buffer_size=76_695_844), 4, rng)
    with pytest.raises(ValueError, match="would need 4.3 GB"):
        make_buffer(DQNConfig(buffer_size=76_695_845), 4, rng)


def test_default_config_puts_rainbow_or_a_heads_recipe_over_the_envs():
    from qlearn.dqn import default_config

    c = default_config("Acrobot-v1", rainbow=True)  # Hessel et al. 2018's six, n = 3
    assert (c.rainbow, c.double, c.dueling, c.prioritized, c.noisy) == (True,) * 5
    assert (c.distributional, c.n_step, c.epsilon, c.lr) == ("c51", 3, "0", "6.3e-4")
    qr = default_config("Acrobot-v1", distributional="qr")  # RL-Zoo's QR-DQN: 25 quantiles
    assert (qr.distributional, qr.quantiles, qr.rainbow, qr.double) == ("qr", 25, False, False)
