"""Linear semi-gradient control against hand-worked updates, finite differences and a
tabular n-step SARSA / Q-learning written from the book's pseudocode (one-hot tiles make
the linear learner a table)."""

import re

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from qlearn import linear
from qlearn.harness.run import Run
from qlearn.linear import LinearConfig, q_values, semi_gradient_update


class Corridor(gym.Env):
    """Positions 0..4 as a 1-D Box; the last action steps right (action 1 of two, the only
    one of a 1-action corridor), any other stays; reward -1 - position / 10; terminated at
    4, truncated after ``max_steps``; starts uniformly in 0..3."""

    def __init__(self, n_actions=2, max_steps=50):
        self.observation_space = spaces.Box(0.0, 4.0, shape=(1,))
        self.action_space = spaces.Discrete(n_actions)
        self.n_actions, self.max_steps, self.log = n_actions, max_steps, []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos, self.t = int(self.np_random.integers(4)), 0
        self.log.append([self.pos])  # an episode: s0, a0, r1, s1, a1, ...
        return np.array([self.pos], np.float32), {}

    def step(self, action):
        reward = -1.0 - self.pos / 10
        self.pos += int(action == self.n_actions - 1)
        self.t += 1
        terminated, truncated = self.pos == 4, self.t >= self.max_steps and self.pos != 4
        self.log[-1] += [int(action), reward, self.pos]
        return np.array([self.pos], np.float32), reward, terminated, truncated, {}


ONE_HOT = dict(n_tilings=1, tiles=[4])  # position p -> tile p of 5: a table


def reference_n_step(log, n, alpha, gamma, n_actions, max_steps, sarsa=True, next_actions=None):
    """Sutton & Barto's n-step SARSA (section 7.2 box) on a table, replaying logged episodes;
    at a truncation the return bootstraps from Q(S_T, A_T); Q-learning: n = 1 with max."""
    q = np.zeros((5, n_actions))
    for e, ep in enumerate(log):
        states, actions, rewards = ep[0::3], ep[1::3], [0.0] + ep[2::3]
        big_t = len(actions)  # steps taken
        terminated = states[-1] == 4
        a_last = 0 if terminated else next_actions[e]  # A_T (never taken)
        actions = actions + [a_last]
        for tau in range(big_t):
            end = min(tau + n, big_t)
            g = sum(gamma ** (i - tau - 1) * rewards[i] for i in range(tau + 1, end + 1))
            if not (end == big_t and terminated):
                s_end = states[end]
                nxt = q[s_end, actions[end]] if sarsa else q[s_end].max()
                g += gamma ** (end - tau) * nxt
            s, a = states[tau], actions[tau]
            q[s, a] += alpha * (g - q[s, a])
    return q


def test_one_update_moves_only_the_active_weights_of_the_action_by_alpha_delta():
    w = np.arange(12.0).reshape(2, 6)
    active = np.array([0, 2, 5])
    # q(s, 1) = 6 + 8 + 11 = 25; target 1: delta = -24; each active weight of action 1 moves
    # by 0.1 * -24 = -2.4
    td_error = semi_gradient_update(w, active, 1, target=1.0, alpha=0.1)
    assert td_error == pytest.approx(-24.0)
    reference = np.arange(12.0).reshape(2, 6)
    reference[1, [0, 2, 5]] -= 2.4
    np.testing.assert_allclose(w, reference)


def test_a_repeated_hashed_index_is_a_feature_of_value_two():
    # x = (0, 0, 0, 2): q = 2 w_3, gradient x, so w_3 moves by alpha * delta * 2
    w = np.zeros((1, 4))
    semi_gradient_update(w, np.array([3, 3]), 0, target=1.0, alpha=0.25)
    np.testing.assert_allclose(w, [[0.0, 0.0, 0.0, 0.5]])
    assert q_values(w, np.array([3, 3]))[0] == pytest.approx(1.0)


def test_the_update_is_minus_alpha_times_the_gradient_of_the_squared_error_target_fixed():
    # semi-gradient: d/dw 0.5 (y - q(s, a; w))^2 with y held fixed, by centred differences
    rng = np.random.default_rng(0)
    w, active, y, alpha = rng.normal(size=(3, 10)), np.array([1, 4, 4, 9]), 0.7, 0.01

    def loss(v):
        return 0.5 * (y - q_values(v, active)[2]) ** 2

    numeric = np.zeros_like(w)
    for i in np.ndindex(w.shape):
        e = np.zeros_like(w)
        e[i] = 1e-6
        numeric[i] = (loss(w + e) - loss(w - e)) / 2e-6
    new = w.copy()
    semi_gradient_update(new, active, 2, y, alpha)
    np.testing.assert_allclose((new - w) / -alpha, numeric, atol=1e-8)


def test_the_first_mountain_car_step_is_worked_by_hand():
    # w = 0, so q(s, .) = 0 and y = -1 + 1 * 0: delta = -1, and each of the 8 active weights
    # of the action taken moves by (0.5 / 8) * -1
    seen = []
    env = gym.make("MountainCar-v0")
    result = linear.train(
        env,
        episodes=1,
        seed=3,
        run=Run(callback=lambda t, w: seen.append(w.copy()) if t == 1 else None),
    )
    w1 = seen[0]
    obs0, _ = gym.make("MountainCar-v0").reset(seed=3)
    active = result.coder.indices(obs0)
    (a,) = np.flatnonzero(w1.any(axis=1))
    assert sorted(np.flatnonzero(w1[a])) == sorted(active.tolist())
    np.testing.assert_allclose(w1[a, active], -0.5 / 8)


def test_q_init_spreads_over_the_tilings_and_the_first_update_starts_from_it():
    # q_init 8 over 8 tilings: every weight 1, q(s, .) = 8; y = -1 + 8 = 7, delta = -1, so
    # each active weight of the action taken moves to 1 - 0.5 / 8
    seen = []
    env = gym.make("MountainCar-v0")
    result = linear.train(
        env,
        episodes=1,
        seed=3,
        q_init=8.0,
        run=Run(callback=lambda t, w: seen.append(w.copy()) if t == 1 else None),
    )
    obs0, _ = gym.make("MountainCar-v0").reset(seed=3)
    active = result.coder.indices(obs0)
    moved = seen[0] != 1.0
    (a,) = np.flatnonzero(moved.any(axis=1))
    assert sorted(np.flatnonzero(moved[a])) == sorted(active.tolist())
    np.testing.assert_allclose(seen[0][a, active], 1 - 0.5 / 8)


def test_the_cartpole_recipe_is_chosen_by_the_env_id_alone():
    config = linear.default_config("CartPole-v1")
    assert config.env == "CartPole-v1" and config.q_init == 100.0 and config.tiles == [1, 4, 6, 6]
    assert linear.default_config("MountainCar-v0") == LinearConfig()


@pytest.mark.parametrize("n", [1, 3, 8])
def test_n_step_sarsa_with_one_hot_tiles_is_the_books_tabular_n_step_sarsa(n):
    # one action, so A_T after a truncation is 0; short time limit: both episode ends occur
    env = Corridor(n_actions=1, max_steps=3)
    result = linear.train(
        env, LinearConfig(n_step=n, alpha=0.5, gamma=0.9, episodes=20, **ONE_HOT), seed=1
    )
    ends = [ep[-1] == 4 for ep in env.log[:-1]]
    assert any(ends) and not all(ends)  # terminations and truncations both tested
    q = reference_n_step(env.log[:-1], n, 0.5, 0.9, 1, 3, next_actions=[0] * 20)
    np.testing.assert_allclose(result.w[:, :5].T, q, err_msg="mine vs the book's n-step SARSA")


def test_sarsa_and_q_learning_over_two_actions_match_their_tabular_references():
    for algorithm, n in (("sarsa", 4), ("q_learning", 1)):
        env = Corridor(n_actions=2, max_steps=1000)  # epsilon 1: actions independent of w
        config = LinearConfig(
            algorithm=algorithm,
            n_step=n,
            alpha=0.5,
            gamma=0.9,
            epsilon="1.0",
            episodes=15,
            **ONE_HOT,
        )
        result = linear.train(env, config, seed=2)
        assert all(ep[-1] == 4 for ep in env.log[:-1])  # every episode terminated
        q = reference_n_step(env.log[:-1], n, 0.5, 0.9, 2, 1000, sarsa=algorithm == "sarsa")
        np.testing.assert_allclose(result.w[:, :5].T, q, err_msg=f"{algorithm}: mine vs book")


def reference_sarsa_lambda(log, lam, alpha, gamma, n_actions, trace, next_actions):
    """Sutton & Barto's SARSA(lambda) box for binary features (section 12.7) on a table,
    replaying logged episodes: z = 0 at each start; at a truncation the TD error still
    bootstraps from Q(S_T, A_T)."""
    q = np.zeros((5, n_actions))
    for e, ep in enumerate(log):
        states, actions, rewards = ep[0::3], ep[1::3], ep[2::3]
        big_t, z = len(actions), np.zeros_like(q)
        for t in range(big_t):
            s, a = states[t], actions[t]
            delta = rewards[t] - q[s, a]
            z[s, a] = 1.0 if trace == "replacing" else z[s, a] + 1.0
            if t == big_t - 1 and states[-1] == 4:  # S' terminal
                q += alpha * delta * z
                break
            a_next = actions[t + 1] if t + 1 < big_t else next_actions[e]
            delta += gamma * q[states[t + 1], a_next]
            q += alpha * delta * z
            z *= gamma * lam
    return q


@pytest.mark.parametrize("trace", ["replacing", "accumulating"])
@pytest.mark.parametrize("n_actions, max_steps", [(2, 1000), (1, 3)], ids=["two", "truncated"])
def test_sarsa_lambda_with_one_hot_tiles_is_the_books_sarsa_lambda_box(
    trace, n_actions, max_steps
):
    # two actions at epsilon 1 (the actions do not depend on w): every episode terminates;
    # one action under a 3-step limit: terminations and truncations both occur
    env = Corridor(n_actions=n_actions, max_steps=max_steps)
    config = LinearConfig(
        algorithm="sarsa_lambda", lam=0.8, trace=trace, alpha=0.5, gamma=0.9,
        epsilon="1.0", episodes=15, **ONE_HOT,
    )  # fmt: skip
    result = linear.train(env, config, seed=2)
    ends = [ep[-1] == 4 for ep in env.log[:-1]]
    assert all(ends) if n_actions == 2 else (any(ends) and not all(ends)), ends
    q = reference_sarsa_lambda(env.log[:-1], 0.8, 0.5, 0.9, n_actions, trace, [0] * 15)
    np.testing.assert_allclose(
        result.w[:, :5].T, q, rtol=0, atol=1e-12, err_msg="mine vs the book's SARSA(lambda)"
    )


def test_a_sarsa_lambda_run_cut_mid_episode_with_its_traces_resumes_exactly():
    config = LinearConfig(algorithm="sarsa_lambda", lam=0.9, epsilon="0.1", episodes=2)
    uncut = linear.train(gym.make("MountainCar-v0"), config, seed=4)
    first = linear.train(gym.make("MountainCar-v0"), config, seed=4, run=Run(stop=stop_after(260)))
    assert first.snapshot[0]["z"].any(), "the traces were empty at the cut"
    resumed = linear.train(
        gym.make("MountainCar-v0"), config, seed=4, run=Run(resume=first.snapshot)
    )
    np.testing.assert_array_equal(resumed.w, uncut.w)
    assert resumed.lengths == uncut.lengths and resumed.returns == uncut.returns


def stop_after(k):
    polls = []
    return lambda: polls.append(None) or len(polls) == k


@pytest.mark.parametrize("cut", [7, 260])
def test_a_run_cut_mid_episode_with_n_step_updates_pending_resumes_exactly(cut):
    config = LinearConfig(n_step=4, epsilon="0.1", episodes=3)
    uncut = linear.train(gym.make("MountainCar-v0"), config, seed=4)
    first = linear.train(gym.make("MountainCar-v0"), config, seed=4, run=Run(stop=stop_after(cut)))
    assert first.snapshot[0]["pending"][0] == 4 - 1  # updates were pending at the cut
    resumed = linear.train(
        gym.make("MountainCar-v0"), config, seed=4, run=Run(resume=first.snapshot)
    )
    np.testing.assert_array_equal(resumed.w, uncut.w)
    assert resumed.lengths == uncut.lengths and resumed.returns == uncut.returns


@pytest.mark.parametrize(
    "settings, message",
    [
        (dict(algorithm="q_learning", n_step=3), "n_step=3 needs algorithm='sarsa'"),
        (dict(n_tilings=0), "n_tilings=0"),
        (dict(alpha=0.0), "alpha=0.0"),
        (dict(tiles=[]), "tiles=\\[\\]"),
        (dict(algorithm="sarsa_lambda", lam=1.5), "lam=1.5 must be in \\[0, 1\\]"),
        (dict(trace="dutch"), "trace='dutch'; valid: 'replacing', 'accumulating'"),
    ],
)
def test_bad_settings_are_one_line_naming_the_setting(settings, message):
    with pytest.raises(ValueError, match=message) as e:
        LinearConfig(**settings)
    assert "\n" not in str(e.value)


def test_a_discrete_observation_is_refused_by_the_tile_coder():
    with pytest.raises(ValueError, match="1-D Box"):
        linear.train(gym.make("FrozenLake-v1"), episodes=1)


@pytest.mark.slow
def test_mountain_car_is_learned_in_100_episodes_without_a_time_limit():
    # Figure 10.2 (alpha 0.5/8): ~150 steps per episode by episode 100; measured on seeds
    # 0-2 the mean of episodes 91-100 was 132-134 (bound: 200)
    for seed in range(3):
        result = linear.train(gym.make("MountainCar-v0").env, episodes=100, seed=seed)
        assert np.mean(result.lengths[-10:]) < 200, (seed, result.lengths[-10:])


@pytest.mark.slow
def test_sarsa_lambda_on_mountain_car_learns_faster_early_with_traces_figure_12_10():
    # Figure 12.10 (replacing traces, 8 tilings, epsilon 0, steps per episode over the first
    # 50 episodes, alpha x 8 = 1): measured on seeds 0-4, lambda 0 228-236, lambda 0.9
    # 181-198 (benchmarks/README.md); bounds with room, and lambda 0.9 ahead on every seed
    for seed in range(3):
        mean = {}
        for lam in (0.0, 0.9):
            env = gym.wrappers.TimeLimit(gym.make("MountainCar-v0").unwrapped, 5000)
            result = linear.train(
                env, algorithm="sarsa_lambda", lam=lam, trace="replacing", alpha=1.0,
                episodes=50, seed=seed,
            )  # fmt: skip
            mean[lam] = np.mean(result.lengths)
        assert 215 <= mean[0.0] <= 250 and 170 <= mean[0.9] <= 215, (seed, mean)
        assert mean[0.9] < mean[0.0], (seed, mean)


# -- settings, and what reaches the feature map -------------------------------------------


def test_the_epsilon_schedule_is_checked_over_the_episodes_of_the_run():
    # 0.5 -> -0.5 over 1000 episodes: 0.001 at episode 499, -0.499 at 999
    assert LinearConfig(epsilon="linear(0.5, -0.5, 1000)", episodes=500).episodes == 500
    with pytest.raises(
        ValueError, match=r"^epsilon=linear\(0.5, -0.5, 1000\) gives -0.499 at t=999"
    ):
        LinearConfig(epsilon="linear(0.5, -0.5, 1000)", episodes=1000)


@pytest.mark.parametrize("algorithm", ["q_learning", "sarsa_lambda"])
def test_two_steps_or_more_need_sarsa_said_in_one_whole_sentence(algorithm):
    with pytest.raises(ValueError) as e:
        LinearConfig(algorithm=algorithm, n_step=2)
    assert str(e.value) == (
        "n_step=2 needs algorithm='sarsa'; n-step Q-learning needs importance sampling or "
        "tree backup (Sutton & Barto 7.3, 7.5)"
    )


def test_sarsa_lambda_with_fourier_features_is_refused_in_one_whole_sentence():
    with pytest.raises(ValueError) as e:
        LinearConfig(algorithm="sarsa_lambda", features="fourier")
    assert str(e.value) == (
        "algorithm='sarsa_lambda' needs features='tiles' (its traces mark the active tiles), "
        "not 'fourier'; with Fourier features use sarsa or q_learning"
    )


BOX = dict(low=[-1.0, -0.05], high=[0.5, 0.05])  # inside Mountain Car's own box


def test_the_bounds_tiles_and_hash_size_of_the_config_reach_the_feature_map():
    env = gym.make("MountainCar-v0")
    basis = linear.make_coder(env, LinearConfig(features="fourier", order=1, **BOX))
    np.testing.assert_array_equal(basis.low, BOX["low"])
    np.testing.assert_array_equal(basis.high, BOX["high"])
    coder = linear.make_coder(env, LinearConfig(n_tilings=2, tiles=[2, 3], **BOX))
    np.testing.assert_array_equal(coder.low, BOX["low"])
    np.testing.assert_array_equal(coder.high, BOX["high"])
    assert coder.tiles.tolist() == [2, 3]
    assert coder.n_features == 2 * (2 + 1) * (3 + 1)  # tiles + 1 cells per dimension
    hashed = linear.make_coder(env, LinearConfig(hash_size=7))
    assert hashed.n_features == 7 and hashed.indices(np.array([-0.5, 0.0])).max() < 7


def test_a_continuous_action_space_is_refused_naming_it():
    with pytest.raises(ValueError, match=r"^linear Q needs a Discrete action space; got Box\("):
        linear.train(gym.make("MountainCarContinuous-v0"), episodes=1)


# -- the run: seeds, exploration draws, what it reports and saves --------------------------


def test_a_run_is_seeded_by_the_configs_seed_unless_one_is_passed():
    config = LinearConfig(epsilon="0.5", episodes=5, seed=5, **ONE_HOT)
    by_config = linear.train(Corridor(), config)
    by_argument = linear.train(Corridor(), config, seed=5)
    other = linear.train(Corridor(), config, seed=6)
    np.testing.assert_array_equal(by_config.w, by_argument.w)
    assert by_config.lengths == by_argument.lengths
    assert by_config.lengths != other.lengths or not np.array_equal(by_config.w, other.w)


class OneStep(gym.Env):
    """One observation; every step of either action ends the episode with reward 1."""

    observation_space = spaces.Box(0.0, 1.0, shape=(1,))
    action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.taken = getattr(self, "taken", []) + [int(action)]
        return np.zeros(1, np.float32), 1.0, True, False, {}


@pytest.mark.parametrize("algorithm", linear.ALGORITHMS)
def test_each_action_is_one_epsilon_greedy_draw_and_a_terminal_step_draws_none(algorithm):
    # epsilon = 1: each step draws u ~ U(0, 1) (< 1: explore) and then the action; nothing
    # else draws, and each episode's first action is drawn at its start, not carried over
    env = OneStep()
    linear.train(env, LinearConfig(algorithm=algorithm, epsilon="1.0", episodes=40), seed=3)
    rng = np.random.default_rng(3)
    expected = []
    for _ in range(40):
        assert rng.random() < 1.0
        expected.append(int(rng.integers(2)))
    assert env.taken == expected
    assert 0 < sum(expected) < 40


def test_the_result_and_the_progress_report_each_episodes_return_length_and_epsilon():
    env, seen = Corridor(), []
    config = LinearConfig(epsilon="linear(1.0, 0.0, 4)", episodes=6, **ONE_HOT)
    result = linear.train(env, config, seed=0, run=Run(progress=seen.append))
    episodes = env.log[:-1]  # the last entry is the reset after the sixth episode
    returns = [sum(ep[2::3]) for ep in episodes]  # s0, a0, r1, s1, ...
    lengths = [len(ep[1::3]) for ep in episodes]
    assert result.returns == pytest.approx(returns) and result.lengths == lengths
    assert result.env_steps == sum(lengths)
    assert [info["epsilon"] for info in seen] == [1.0, 0.75, 0.5, 0.25, 0.0, 0.0]
    assert [info["return"] for info in seen] == pytest.approx(returns)


def test_a_snapshot_holds_the_pending_windows_actions_and_rewards():
    env = Corridor(max_steps=1000)
    config = LinearConfig(n_step=4, epsilon="1.0", episodes=50, **ONE_HOT)
    cut = linear.train(env, config, seed=1, run=Run(stop=stop_after(5)))
    arrays = cut.snapshot[0]
    episode = env.log[-1]  # the one in progress at the cut: s0, a0, r1, s1, ...
    actions, rewards = episode[1::3], episode[2::3]
    pending = int(arrays["pending"][0])
    assert len(actions) == 5 and pending == 3  # one update made, three waiting
    assert arrays["window_a"][:pending].tolist() == actions[-pending:]
    np.testing.assert_allclose(arrays["window_r"][:pending], rewards[-pending:])


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("algorithm", ["sarsa", "sarsa_lambda"])
def test_a_diverging_run_names_the_td_error_and_suggests_a_smaller_alpha(algorithm):
    # alpha = 1e300: the first update moves a weight to about -1e300, the next overflows
    from qlearn.harness.run import TrainingDiverged

    config = LinearConfig(algorithm=algorithm, alpha=1e300, episodes=5, **ONE_HOT)
    with pytest.raises(TrainingDiverged) as e:
        linear.train(Corridor(n_actions=1), config, seed=0)
    assert re.fullmatch(
        r"the TD error became -?(inf|nan) at env step \d+; try a smaller alpha", str(e.value)
    ), str(e.value)


# -- reading the learned weights ------------------------------------------------------------


def test_the_greedy_policy_is_the_first_action_of_largest_q_for_tiles_and_fourier():
    coder = linear.make_coder(Corridor(), LinearConfig(**ONE_HOT))  # position p -> tile p
    w = np.zeros((3, 5))
    w[:, 1] = [0.0, 2.0, 1.0]  # position 1: action 1
    w[:, 2] = [3.0, 1.0, 3.0]  # position 2: a tie of 0 and 2, the first wins
    w[:, 3] = [-1.0, -2.0, -0.5]  # position 3: action 2
    policy = linear.greedy_policy(w, coder)
    assert [policy(np.array([p], np.float32)) for p in (1, 2, 3)] == [1, 0, 2]
    basis = linear.make_coder(Corridor(), LinearConfig(features="fourier", order=0))
    assert linear.greedy_policy(np.array([[1.0], [4.0], [2.0]]), basis)(np.zeros(1)) == 1


def test_the_cost_to_go_is_minus_the_largest_q_at_each_mesh_point_of_the_box():
    # one tiling of 2 x 2 tiles over [1, 3] x [-2, 0]: the 3 x 3 mesh points each in a cell
    # of their own; q(s, 0) = 10 x + y, q(s, 1) = 10 x + y - 5, so the cost is -(10 x + y)
    box = spaces.Box(np.array([1, -2], np.float32), np.array([3, 0], np.float32))
    coder = linear.TileCoder(box, n_tilings=1, tiles=2)
    w = np.zeros((2, coder.n_features))
    for x in (1.0, 2.0, 3.0):
        for y in (-2.0, -1.0, 0.0):
            (cell,) = coder.indices(np.array([x, y]))
            w[:, cell] = [10 * x + y, 10 * x + y - 5]
    xs, ys, cost = linear.cost_to_go(w, coder, grid=3)
    np.testing.assert_allclose(xs, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(ys, [-2.0, -1.0, 0.0])
    np.testing.assert_allclose(cost, -(10 * xs[:, None] + ys[None, :]))
    assert linear.cost_to_go(w, coder)[2].shape == (50, 50)  # the default mesh
