"""qlearn/tabular.py: value iteration against hand-worked values, Q-learning against Q*,
and the default recipe balancing CartPole-v1."""

import numpy as np
import pytest
from gymnasium import spaces

from qlearn.cli.agents import _tabular_notes
from qlearn.drawing.plots import moving_mean
from qlearn.dynamic_programming import value_iteration
from qlearn.envs import RobotArmEnv, make
from qlearn.harness.run import Run
from qlearn.rollout import evaluate
from qlearn.tabular import (
    MAX_TABLE_BYTES,
    TabularConfig,
    default_config,
    epsilon_greedy,
    greedy_action,
    greedy_policy,
    q_table_shape,
    state_index,
    train,
)


def discounted_return_from(env, policy, start, gamma):
    """Roll the policy out from ``start``: sum_t gamma^t r_t (the thing V* measures)."""
    obs, _ = env.reset(options={"start": start})
    g, discount, done = 0.0, 1.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        g += discount * reward
        discount *= gamma
        done = terminated or truncated
    return g


def test_greedy_policy_is_optimal_from_every_start_state():
    env = RobotArmEnv(start=None)  # 10x10, random starts
    gamma = 0.9
    q_star = value_iteration(env, gamma)
    result = train(env, episodes=2000, alpha=0.5, gamma=gamma, epsilon=0.3, seed=0)
    policy = greedy_policy(result.q)
    for x, y in np.ndindex(10, 10):
        if (x, y) == (5, 5):
            continue
        mine = discounted_return_from(env, policy, (x, y), gamma)
        assert mine == pytest.approx(q_star[x, y].max(), abs=1e-9), (
            f"start {(x, y)}: greedy return {mine:.6f} vs V* {q_star[x, y].max():.6f}"
        )


def test_q_converges_to_q_star_on_visited_state_actions():
    # Q-learning is off-policy: even a uniformly random behaviour policy learns Q*.
    env = RobotArmEnv(start=None)
    q_star = value_iteration(env, gamma=0.9)
    errors = []
    for episodes in (50, 100, 300):
        r = train(env, episodes=episodes, alpha=0.5, gamma=0.9, epsilon=1.0, seed=1)
        visited = r.visits > 0
        errors.append(np.abs(r.q - q_star)[visited].max())
    assert errors[0] > errors[1] > errors[2], errors
    assert errors[2] < 1e-3, f"max |Q - Q*| over visited after 300 episodes: {errors[2]}"


def test_same_seed_same_numbers():
    env = RobotArmEnv(start=None)
    a = train(env, episodes=30, alpha=0.5, gamma=0.9, epsilon=0.2, seed=7)
    b = train(env, episodes=30, alpha=0.5, gamma=0.9, epsilon=0.2, seed=7)
    np.testing.assert_array_equal(a.q, b.q)
    assert a.returns == b.returns
    c = train(env, episodes=30, alpha=0.5, gamma=0.9, epsilon=0.2, seed=8)
    assert a.returns != c.returns
    # no seed argument: the config's seed
    d = train(env, TabularConfig(episodes=30, alpha="0.5", gamma=0.9, epsilon="0.2", seed=7))
    assert d.returns == a.returns


def test_visits_count_every_update_of_each_entry():
    env = RobotArmEnv(width=3, height=2, target=(2, 1), start=None, max_steps=10)
    counts = np.zeros((3, 2, 4), np.int64)
    last = {}

    class Recorder:
        def __getattr__(self, name):
            return getattr(env, name)

        def reset(self, **kw):
            obs, info = env.reset(**kw)
            last["obs"] = obs
            return obs, info

        def step(self, action):
            counts[tuple(last["obs"]) + (int(action),)] += 1
            out = env.step(action)
            last["obs"] = out[0]
            return out

    r = train(Recorder(), episodes=20, alpha=0.5, gamma=0.9, epsilon=0.5, seed=2)
    assert r.visits.dtype == np.int64
    np.testing.assert_array_equal(r.visits, counts)
    assert r.visits.sum() == r.env_steps == sum(r.lengths)


def test_an_exploding_td_error_stops_with_the_step_and_a_hint():
    from qlearn.harness.run import TrainingDiverged

    class Huge(RobotArmEnv):
        def step(self, action):
            obs, reward, terminated, truncated, info = super().step(action)
            return obs, reward * 1e308, terminated, truncated, info

    with pytest.raises(
        TrainingDiverged,
        match=r"^the TD error became -?inf at env step \d+; "
        r"rewards this large need gamma < 1 or a "
        r"smaller alpha$",
    ):
        train(
            Huge(width=5, height=1, target=(4, 0)),
            episodes=5,
            alpha=1.0,
            gamma=1.0,
            epsilon=0.5,
            seed=0,
        )


def test_schedules_are_checked_over_the_episodes_that_will_run():
    # alpha = linear(0.5 -> 0 over 2000 episodes) stays > 0 for a 500-episode run, but
    # reaches 0 (invalid) within a 3000-episode one.
    assert TabularConfig(episodes=500, alpha="linear(0.5, 0.0, 2000)").episodes == 500
    with pytest.raises(ValueError, match=r"alpha=linear\(0.5, 0.0, 2000\) gives 0.0 at t=2999"):
        TabularConfig(episodes=3000, alpha="linear(0.5, 0.0, 2000)")


def test_schedules_are_called_with_the_episode_index():
    seen = []
    env = RobotArmEnv(width=3, height=1, target=(2, 0))
    r = train(
        env, episodes=4, alpha=0.5, gamma=0.9, epsilon=lambda ep: seen.append(ep) or 0.1, seed=0
    )
    # Once per step, with the index of the episode that step is in (earlier calls: the
    # up-front range check).
    expected = np.repeat(np.arange(4), r.lengths).tolist()
    assert seen[-r.env_steps :] == expected, (seen[-r.env_steps :], expected)


def test_terminal_penalty_applies_to_terminated_steps_only():
    # 2 cells, target at x=1; one step right terminates. With alpha=1 the learned value is
    # exactly the (penalised) reward 0 + penalty; the recorded return stays unpenalised.
    env = RobotArmEnv(width=2, height=1, target=(1, 0), max_steps=3)
    r = train(env, episodes=1, alpha=1.0, gamma=0.9, epsilon=0.0, seed=0, terminal_penalty=-10.0)
    assert r.q[0, 0, 1] == pytest.approx(-10.0)
    # Every step before the last bumped a wall at distance 1 (reward -1); the last scored 0.
    assert r.returns[-1] == -(r.lengths[-1] - 1)
    # A truncated episode (always bump the wall) is never penalised.
    env = RobotArmEnv(width=3, height=1, target=(2, 0), max_steps=2)
    q = train(env, episodes=1, alpha=1.0, gamma=0.0, epsilon=0.0, seed=0, terminal_penalty=-10.0).q
    assert q.min() >= -2.0


def test_greedy_action_breaks_ties_at_random():
    rng = np.random.default_rng(0)
    picks = [greedy_action(np.zeros(4), rng) for _ in range(400)]
    assert set(picks) == {0, 1, 2, 3}
    picks = [greedy_action(np.array([0.0, 2.0, -1.0, 2.0]), rng) for _ in range(200)]
    assert set(picks) == {1, 3}  # a two-way tie
    before = rng.bit_generator.state
    assert greedy_action(np.array([0.0, 1.0, 1.0 - 1e-9]), rng) == 1
    assert rng.bit_generator.state == before, "a unique maximum must not draw from rng"


def test_default_config_is_the_recipe_for_cartpole_and_the_defaults_elsewhere():
    config = default_config("CartPole-v1")
    assert (config.env, config.episodes, config.gamma, config.bins) == (
        "CartPole-v1",
        400,
        1.0,
        [1, 1, 6, 3],
    )
    assert (config.alpha, config.epsilon) == ("log(0.1, 25)", "log(0.01, 25)")
    arm = default_config("qlearn/RobotArm-v0")
    assert arm.env == "qlearn/RobotArm-v0" and (arm.episodes, arm.alpha, arm.bins) == (
        500,
        "0.5",
        [],
    )


def test_epsilon_greedy_explores_at_rate_epsilon():
    rng = np.random.default_rng(0)
    q_s = np.array([0.0, 1.0, 0.0, 0.0])
    picks = np.array([epsilon_greedy(q_s, 0.4, rng) for _ in range(20000)])
    # greedy w.p. 1 - eps + eps / 4 = 0.7
    assert abs(np.mean(picks == 1) - 0.7) < 0.015


def test_the_alpha_schedule_sets_each_episodes_step_size():
    # Two cells, start x=0, target x=1, one step per episode (max_steps=1), gamma=0 and
    # uniformly random actions: Q(0, a) only ever averages the reward of a. "right" scores
    # 0; up, down and left bump a wall at distance 1 (-1). After the updates of a at
    # episodes e_1, e_2, ..., Q(0, a) = -(1 - prod_k (1 - alpha(e_k))).
    env = RobotArmEnv(width=2, height=1, target=(1, 0), start=(0, 0), max_steps=1)
    alpha = lambda episode: 0.9 if episode % 2 == 0 else 0.2  # noqa: E731
    episodes = 12
    actions = []

    class Recorder:
        def __getattr__(self, name):
            return getattr(env, name)

        def step(self, action):
            actions.append(int(action))
            return env.step(action)

    r = train(Recorder(), episodes=episodes, alpha=alpha, gamma=0.0, epsilon=1.0, seed=4)
    assert r.lengths == [1] * episodes
    for a in range(4):
        keep = np.prod([1 - alpha(e) for e, taken in enumerate(actions) if taken == a])
        expected = 0.0 if a == 1 else -(1 - keep)
        assert r.q[0, 0, a] == pytest.approx(expected, abs=1e-12), (a, r.q[0, 0], expected)
    assert len(set(actions[::2])) > 1 and len(set(actions[1::2])) > 1


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"gamma": 1.5}, "gamma=1.5 must be in \\[0, 1\\]"),
        ({"alpha": 0.0}, "alpha=0.0 gives 0.0"),
        ({"alpha": -0.1}, "alpha="),
        ({"epsilon": 1.2}, "epsilon=1.2"),
        ({"epsilon": "bogus(1)"}, "schedule 'bogus\\(1\\)' is not valid"),
        ({"episodes": 0}, "episodes=0 must be a positive integer"),
    ],
)
def test_bad_hyperparameters_raise_value_error_naming_them(kwargs, fragment):
    args = dict(episodes=5, alpha=0.5, gamma=0.9, epsilon=0.1, seed=0) | kwargs
    with pytest.raises(ValueError, match=fragment):
        train(RobotArmEnv(), episodes=args.pop("episodes"), **args)


def test_box_observation_is_refused_with_a_hint():
    import gymnasium

    with pytest.raises(ValueError, match="DiscretizeObservation"):
        train(gymnasium.make("CartPole-v1"), episodes=1, alpha=0.5, gamma=0.9, epsilon=0.1, seed=0)


# -- CartPole-v1 with the default discretisation -------------------------------------------
def cartpole_run(config, seed, episodes=None):
    env = make(config.env, bins=config.bins, low=config.low, high=config.high)
    return env, train(env, config, seed, episodes=episodes or config.episodes)


def test_default_recipe_balances_the_pole_greedily():
    """The headline claim: the CartPole-v1 recipe, one fixed seed, a greedy 475+."""
    env, result = cartpole_run(default_config("CartPole-v1"), seed=0)
    returns = evaluate(greedy_policy(result.q), env, 20, seed=10_000)
    assert result.q.shape == (1, 1, 6, 3, 2)
    assert returns.mean() >= 475, f"greedy evaluation {returns.mean():.1f} < 475"


def episodes_to_reach(returns, level, window=50):
    mean = moving_mean(returns, window)
    hits = np.flatnonzero(mean >= level)
    return int(hits[0]) + 1 if hits.size else len(returns) + 1


@pytest.mark.slow
def test_coarse_bins_learn_faster_than_bins_on_the_cart_too():
    # Ignoring the cart, (1, 1, 6, 6) has 36 cells; binning x and x_dot as well,
    # (3, 3, 6, 6) has 324, each visited 9x less often. Measured on seeds 0-3: the coarse
    # table reaches a 50-episode mean of 150 in 129-148 episodes, the fine one in 163-183.
    # (Splitting only the pole finer, 12 x 12, did *not* slow learning with this schedule.)
    coarse = default_config("CartPole-v1")
    coarse.bins = [1, 1, 6, 6]
    fine = default_config("CartPole-v1")
    fine.bins, fine.low, fine.high = (
        [3, 3, 6, 6],
        [-2.4, -1.0, -0.2095, -0.8727],
        [2.4, 1.0, 0.2095, 0.8727],
    )
    for seed in (0, 1):
        fast = episodes_to_reach(cartpole_run(coarse, seed, episodes=250)[1].returns, 150)
        slow = episodes_to_reach(cartpole_run(fine, seed, episodes=250)[1].returns, 150)
        assert fast < slow, f"seed {seed}: coarse took {fast} episodes, fine {slow}"


def test_moving_mean_hand_worked():
    np.testing.assert_allclose(moving_mean([1, 2, 3, 4], window=2), [1, 1.5, 2.5, 3.5])


# -- Issue 14: SARSA, Expected SARSA and Double Q-learning through the same loop ---------------
# A two-state world whose every transition the env itself logs, so each update of `train`
# can be worked by hand from what actually happened (the actions, the coin flips seen in
# which table moved) with plain-float formulas that share no code with qlearn.bellman.

import gymnasium  # noqa: E402

A, B = 0, 1
R_A = (0.0, -0.5)  # from A, either action leads to B with this reward


class TwoStates(gymnasium.Env):
    """A -> B (reward R_A[a]); from B, action 0 *terminates* (+1) and action 1 is
    *truncated* (+0.5, next observation A: a time limit, so its target bootstraps)."""

    observation_space = gymnasium.spaces.Discrete(2)
    action_space = gymnasium.spaces.Discrete(2)

    def __init__(self):
        self.log, self.s = [], A  # (s, a, r, s_next, terminated, truncated)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.s = A
        return A, {}

    def step(self, a):
        if self.s == A:
            step = (A, a, R_A[a], B, False, False)
        else:
            step = (B, a, 1.0, A, True, False) if a == 0 else (B, a, 0.5, A, False, True)
        self.log.append(step)
        self.s = step[3]
        return step[3], step[2], step[4], step[5], {}


ALPHA, GAMMA, EPS = 0.5, 0.9, 0.6


def by_hand(algorithm, log, snapshots, history=None):
    """The table each algorithm must hold after the logged steps, updated with scalars:
    Q(s, a) += alpha * (r + gamma * (1 - terminated) * v_next - Q(s, a)). ``history``
    (a list) gets the tables ``(q, q2)`` as they were before each step."""
    q = [[0.0, 0.0], [0.0, 0.0]]
    q2 = [[0.0, 0.0], [0.0, 0.0]]
    for t, (s, a, r, s_next, terminated, truncated) in enumerate(log):
        if history is not None:
            history.append((np.array(q), np.array(q2)))
        learn, other = q, q2
        if terminated:
            v_next = 0.0
        elif algorithm == "q_learning":
            v_next = max(q[s_next])
        elif algorithm == "sarsa":
            if not truncated:  # the action actually taken next
                v_next = q[s_next][log[t + 1][1]]
            else:  # a' was drawn but the episode ended: either
                candidates = [r + GAMMA * q[s_next][b] for b in (0, 1)]
                done = snapshots[t][s][a]
                target = min(candidates, key=lambda y: abs(q[s][a] + ALPHA * (y - q[s][a]) - done))
                v_next = (target - r) / GAMMA
        elif algorithm == "expected_sarsa":
            best = [b for b in (0, 1) if q[s_next][b] == max(q[s_next])]
            pi = [EPS / 2 + (1 - EPS) * (b in best) / len(best) for b in (0, 1)]
            v_next = pi[0] * q[s_next][0] + pi[1] * q[s_next][1]
        if algorithm == "double_q_learning":
            # which table learned: the one whose entry moved (q1 is what callback sees)
            if snapshots[t][s][a] == q[s][a]:
                learn, other = q2, q
            pick = 0 if learn[s_next][0] >= learn[s_next][1] else 1
            v_next = 0.0 if terminated else other[s_next][pick]
        learn[s][a] += ALPHA * (r + GAMMA * v_next - learn[s][a])
    return np.array(q), np.array(q2)


@pytest.mark.parametrize(
    "algorithm", ["q_learning", "sarsa", "expected_sarsa", "double_q_learning"]
)
def test_each_algorithm_step_matches_the_hand_worked_update(algorithm):
    env, snapshots = TwoStates(), []
    result = train(
        env,
        episodes=8,
        algorithm=algorithm,
        alpha=ALPHA,
        gamma=GAMMA,
        epsilon=EPS,
        seed=2,
        run=Run(callback=lambda n, q: snapshots.append(q.tolist())),
    )
    kinds = {(s, term, trunc) for s, _, _, _, term, trunc in env.log}
    assert kinds == {(A, False, False), (B, True, False), (B, False, True)}, (
        f"seed 2 must cover a plain, a terminated and a truncated step; got {kinds}"
    )
    q, q2 = by_hand(algorithm, env.log, snapshots)
    if algorithm == "double_q_learning":
        q1_mine, q2_mine = result.tables
        np.testing.assert_allclose(q1_mine, q, err_msg="q1: mine vs by hand")
        np.testing.assert_allclose(q2_mine, q2, err_msg="q2: mine vs by hand")
        np.testing.assert_allclose(result.q, (q + q2) / 2, err_msg="result.q is the average")
        assert q.any() and q2.any(), "both tables must have learned in this run"
    else:
        np.testing.assert_allclose(result.q, q, err_msg=f"{algorithm}: mine vs by hand")


def test_an_on_policy_learner_that_never_stops_exploring_gets_a_note():
    # SARSA's target follows the behaviour policy, so epsilon 1 to the end learns what
    # random play is worth; Q-learning's max learns Q* from the same behaviour.
    note = _tabular_notes(TabularConfig(algorithm="sarsa", epsilon="1.0", episodes=50))
    assert len(note) == 1 and "--epsilon 0.1" in note[0] and "epsilon=1.0" in note[0], note
    assert _tabular_notes(TabularConfig(algorithm="expected_sarsa", epsilon="1.0")) != []
    assert _tabular_notes(TabularConfig(algorithm="q_learning", epsilon="1.0")) == []
    assert _tabular_notes(TabularConfig(algorithm="double_q_learning", epsilon="1.0")) == []
    assert _tabular_notes(TabularConfig(algorithm="sarsa_lambda", epsilon="1.0")) != []
    assert _tabular_notes(TabularConfig(algorithm="tree_backup", epsilon="1.0")) == []
    # a schedule that ends below 1 is fine; one that reaches 1 by the last episode is not
    decaying = TabularConfig(algorithm="sarsa", epsilon="linear(1.0, 0.1, 40)", episodes=50)
    rising = TabularConfig(algorithm="sarsa", epsilon="linear(0.1, 1.0, 40)", episodes=50)
    assert _tabular_notes(decaying) == [] and len(_tabular_notes(rising)) == 1


def test_an_alpha_schedule_counted_in_visits_must_hold_at_every_count():
    # With the episode clock, linear(0.5, -0.1, 1000) over 300 episodes never leaves
    # (0, 1]; counted in N(s, a), which has no bound, it would reach -0.1.
    TabularConfig(alpha="linear(0.5, -0.1, 1000)", episodes=300)
    with pytest.raises(ValueError) as e:
        TabularConfig(alpha="linear(0.5, -0.1, 1000)", episodes=300, alpha_clock="visits")
    assert "gives -0.1 at t=" in str(e.value) and "alpha_clock='visits'" in str(e.value)
    TabularConfig(alpha="exp(0.5, 0.01, 1.0001)", episodes=10)  # 0.5005 at t = 9
    with pytest.raises(ValueError, match="gives inf at t="):  # 1.0001^(5e8): past any float
        TabularConfig(alpha="exp(0.5, 0.01, 1.0001)", episodes=10, alpha_clock="visits")
    TabularConfig(alpha="log(0.1, 25)", alpha_clock="visits")  # falls to 0.1 and stays


# qlearn/tabular.py: the table's shape for every space it can index, the memory limit


class Spaces:
    """Just the two spaces q_table_shape looks at."""

    def __init__(self, observation_space, action_space=None):
        self.observation_space = observation_space
        self.action_space = spaces.Discrete(3) if action_space is None else action_space


@pytest.mark.parametrize(
    "obs_space, shape",
    [
        (spaces.Discrete(5), (5, 3)),
        (spaces.MultiDiscrete([4, 2]), (4, 2, 3)),
        (spaces.Tuple((spaces.Discrete(2), spaces.Discrete(6))), (2, 6, 3)),
    ],
)
def test_q_table_shape_is_states_per_axis_then_actions(obs_space, shape):
    assert q_table_shape(Spaces(obs_space)) == shape


def test_a_table_of_exactly_the_memory_limit_is_allowed():
    # 8192 x 2048 x 4 entries x 16 bytes (Q float64 + visits int64) = 2^30 bytes: the limit
    assert MAX_TABLE_BYTES == 2**30
    assert q_table_shape(Spaces(spaces.MultiDiscrete([8192, 2048]), spaces.Discrete(4))) == (
        8192,
        2048,
        4,
    )
    with pytest.raises(ValueError, match="would need 1.3 GB"):
        q_table_shape(Spaces(spaces.MultiDiscrete([8192, 2048]), spaces.Discrete(5)))


def test_double_q_learnings_second_table_counts_against_the_limit():
    # 8192 x 2048 x 4 entries x 24 bytes (two float64 tables + visits) = 1.5 * 2^30 bytes
    space = Spaces(spaces.MultiDiscrete([8192, 2048]), spaces.Discrete(4))
    with pytest.raises(
        ValueError, match=r"^2 Q-tables of shape \(8192, 2048, 4\) would need 1.6 GB"
    ):
        q_table_shape(space, tables=2)
    assert q_table_shape(Spaces(spaces.MultiDiscrete([4096, 2048]), spaces.Discrete(4)), tables=2)


@pytest.mark.parametrize(
    "obs_space, action_space, fragment",
    [
        (
            spaces.Discrete(5),
            spaces.Box(-1, 1, (2,)),
            r"^tabular Q-learning needs a Discrete action space; got Box",
        ),
        (spaces.Discrete(5, start=1), spaces.Discrete(2), "starting at 0"),
        (spaces.MultiDiscrete([3, 3], start=[1, 0]), spaces.Discrete(2), "starting at 0"),
        (
            spaces.Tuple((spaces.Discrete(2), spaces.Box(0, 1, (1,)))),
            spaces.Discrete(2),
            r"flatten it with gymnasium.wrappers.FlattenObservation, then bin it with "
            r"qlearn.envs.DiscretizeObservation$",
        ),
        (
            spaces.Box(0, 1, (2,)),
            spaces.Discrete(2),
            r"got Box of shape \(2,\), float32: wrap a Box observation with "
            r"qlearn.envs.DiscretizeObservation \(--bins\)$",  # its shape, not its bounds
        ),
        (
            spaces.MultiDiscrete([1000, 1000, 1000]),
            spaces.Discrete(2),
            r"would need 32.0 GB of memory; use fewer bins",
        ),
        (
            spaces.MultiDiscrete([10**7] * 3),
            spaces.Discrete(2),  # past int64: no overflow
            r"would need 32000000000000.0 GB",
        ),
    ],
)
def test_q_table_shape_refuses_what_a_table_cannot_index(obs_space, action_space, fragment):
    with pytest.raises(ValueError, match=fragment):
        q_table_shape(Spaces(obs_space, action_space))


def test_state_index_of_every_observation_kind():
    assert state_index(3) == (3,) and state_index(np.int64(2)) == (2,)
    assert state_index(np.array(4)) == (4,)  # a 0-d array
    assert state_index((1, 2)) == (1, 2) and state_index(np.array([5, 0, 1])) == (5, 0, 1)
    assert all(type(i) is int for i in state_index(np.array([5, 0])))


class OneStepBandit(gymnasium.Env):
    """From state 0, action 0 pays +1 and action 1 pays -1; either leads to state 1, whose
    values are never learned (no step starts there). Under a one-step TimeLimit every
    episode is that single step, truncated: the learner must pick each episode's action
    afresh in state 0, not reuse an a' it drew for state 1."""

    observation_space = gymnasium.spaces.Discrete(2)
    action_space = gymnasium.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return 0, {}

    def step(self, action):
        return 1, 1.0 if action == 0 else -1.0, False, False, {}


class ActionLog(gymnasium.Wrapper):
    def __init__(self, env):
        super().__init__(env)
        self.actions = []

    def step(self, action):
        self.actions.append(int(action))
        return self.env.step(action)


@pytest.mark.parametrize("algorithm", ["sarsa", "expected_sarsa", "q_learning"])
def test_the_first_action_after_a_truncation_is_chosen_in_the_new_episodes_state(algorithm):
    env = ActionLog(gymnasium.wrappers.TimeLimit(OneStepBandit(), max_episode_steps=1))
    result = train(env, episodes=30, algorithm=algorithm, alpha=0.5, gamma=0.9, epsilon=0.0)
    # Greedy from a zero table: the first action is a coin flip; after it, Q(0, 0) > 0 or
    # Q(0, 1) < 0, so greedy on state 0 takes action 0 every time (an a' carried over
    # from state 1, whose values stay 0, would be a coin flip each episode)
    assert env.actions[1:] == [0] * 29, env.actions
    # Q(0, 0) by hand: k updates toward r + gamma * Q(1, a') = 1 + 0 from 0, alpha = 1/2
    k = env.actions.count(0)
    np.testing.assert_allclose(result.q[0, 0], 1 - 0.5**k)
    np.testing.assert_array_equal(result.q[1], [0.0, 0.0])


@pytest.mark.parametrize(
    "settings",
    [
        {"algorithm": "sarsa"},
        {"algorithm": "double_q_learning"},
        {"algorithm": "expected_sarsa", "alpha_clock": "visits"},
        {"algorithm": "dyna_q"},
        {"algorithm": "n_step_sarsa"},
        {"algorithm": "sarsa_lambda"},
    ],
    ids=[
        "sarsa",
        "double_q_learning",
        "expected_sarsa with the visits clock",
        "dyna_q",
        "n_step_sarsa",
        "sarsa_lambda",
    ],
)
def test_a_resumed_run_ends_with_the_uninterrupted_runs_tables_to_the_bit(settings):
    # SARSA's pending a', Double Q-learning's second table, the visit counts of the
    # visits clock, a planner's model, an n-step window and the eligibility traces are
    # state too: each must come back with the snapshot
    config = TabularConfig(
        env_kwargs={"width": 4, "height": 3, "target": [3, 2], "start": None, "max_steps": 15},
        episodes=25,
        alpha="log(0.2, 5)",
        epsilon="0.3",
        gamma=0.9,
        **settings,
    )

    def env():
        return make("qlearn/RobotArm-v0", config.env_kwargs)

    uncut = train(env(), config, seed=4)
    polls = []
    cut = train(env(), config, seed=4, run=Run(stop=lambda: polls.append(0) or len(polls) == 94))
    arrays, meta = cut.snapshot
    assert meta["env_steps"] == 94 and len(arrays["episode_actions"]) > 0, "cut mid-episode"
    if settings["algorithm"] == "sarsa":
        assert arrays["next_action"][0] >= 0, "no a' pending at the cut"
    resumed = train(env(), config, seed=4, run=Run(resume=cut.snapshot))
    np.testing.assert_array_equal(resumed.q, uncut.q)
    np.testing.assert_array_equal(resumed.visits, uncut.visits)
    for mine, reference in zip(resumed.tables, uncut.tables, strict=True):
        np.testing.assert_array_equal(mine, reference)
    assert resumed.returns == uncut.returns and resumed.env_steps == uncut.env_steps


# Each bounded field's lowest value, from its meaning (not read from its doc()):
# (lowest, excluded?). alpha = 0 would never learn; epsilon = 0 is pure greed.
TABULAR_LOWEST = {
    "episodes": (1, False),
    "alpha": (0.0, True),
    "gamma": (0.0, False),
    "epsilon": (0.0, False),
    "seed": (0, False),
    "eval_episodes": (1, False),
    "eval_every": (1, False),
    "planning_steps": (0, False),  # 0: Dyna-Q is Q-learning
    "kappa": (0.0, False),  # 0: Dyna-Q+ is Dyna-Q on all actions
    "theta": (0.0, False),  # 0: every nonzero error is queued
    "n": (1, False),  # 1: one-step SARSA / Expected SARSA
    "lam": (0.0, False),  # 0: one-step SARSA / Q-learning
}


def test_every_bounded_tabular_field_is_in_the_table_of_lowest_values():
    from dataclasses import fields

    bounded = {f.name for f in fields(TabularConfig) if f.metadata.get("low") is not None}
    assert bounded == set(TABULAR_LOWEST), bounded ^ set(TABULAR_LOWEST)


@pytest.mark.parametrize("name", sorted(TABULAR_LOWEST))
def test_each_tabular_field_accepts_its_lowest_value_and_refuses_the_one_below(name):
    lowest, excluded = TABULAR_LOWEST[name]
    below = lowest - 1 if isinstance(lowest, int) else lowest - 1e-9
    schedule = TabularConfig.__dataclass_fields__[name].metadata.get("schedule")
    at, below = (str(lowest), str(below)) if schedule else (lowest, below)
    with pytest.raises(ValueError, match=rf"^{name}="):
        TabularConfig(**{name: below})
    if excluded:
        with pytest.raises(ValueError, match=rf"^{name}="):
            TabularConfig(**{name: at})
        assert TabularConfig(**{name: "1e-9"}).alpha == "1e-9"
    else:
        assert getattr(TabularConfig(**{name: at}), name) == at


@pytest.mark.parametrize(
    "settings, message",
    [
        ({"planning_steps": -1}, "planning_steps=-1 must be an integer >= 0"),
        ({"lam": 1.5}, "lam=1.5 must be in [0, 1]"),
        ({"lam": -0.1}, "lam=-0.1 must be in [0, 1]"),
        ({"n": 0}, "n=0 must be a positive integer"),
        ({"trace": "eligible"}, "trace='eligible'; valid: 'accumulating', 'replacing', 'dutch'"),
        ({"theta": -1.0}, "theta=-1.0 must be >= 0"),
        ({"kappa": float("nan")}, "kappa=nan must be a number (finite)"),
        (
            {"algorithm": "prioritized_sweeping", "planning_steps": 0},
            "planning_steps=0 must be >= 1 for prioritized_sweeping",
        ),
        (
            {"algorithm": "dyna_q", "alpha_clock": "visits"},
            "alpha_clock='visits' needs a one-step algorithm",
        ),
    ],
)
def test_bad_planning_and_trace_settings_are_one_line_naming_the_setting(settings, message):
    with pytest.raises(ValueError) as e:
        TabularConfig(**settings)
    assert str(e.value).startswith(message) and "\n" not in str(e.value), str(e.value)


@pytest.mark.parametrize("algorithm", ["dyna_q", "prioritized_sweeping"])
def test_planning_through_the_loop_reaches_value_iterations_q_star_on_a_deterministic_grid(
    algorithm,
):
    # A deterministic world's model is exact once tried, and alpha = 1 makes each update
    # an exact backup: planning is value iteration on the tried pairs, and every one of them
    # ends at Q* (the reference). RobotArm's (x, y) states check the planners' flat view.
    env = RobotArmEnv(width=4, height=3, target=(3, 2), max_steps=30)
    result = train(
        env, algorithm=algorithm, episodes=30, alpha="1.0", epsilon="0.2", gamma=0.9, seed=1,
        planning_steps=5, theta=0.0,
    )  # fmt: skip
    tried = result.visits > 0
    q_star = value_iteration(env, gamma=0.9)
    assert tried.sum() == 44, tried.sum()  # all but the target's 4 (terminal) pairs
    error = np.abs(result.q - q_star)[tried].max()
    assert error < 1e-12, f"max |Q - Q*| over the tried pairs: mine {error} vs reference 0"


class GoalAtTheLimit(gymnasium.Env):
    """A -> B (reward 0), B -> A (reward 1, terminated: the goal). Under a TimeLimit of 2
    steps gymnasium's wrapper marks the goal step truncated as well, as it does for
    FrozenLake's goal reached on the last allowed step (tests/test_toytext.py)."""

    observation_space = gymnasium.spaces.Discrete(2)
    action_space = gymnasium.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.s = A
        return A, {}

    def step(self, action):
        self.s = B if self.s == A else A
        return self.s, 0.0 if self.s == B else 1.0, self.s == A, False, {}


@pytest.mark.parametrize("algorithm", ["q_learning", "sarsa", "expected_sarsa"])
def test_a_step_both_terminated_and_truncated_is_learned_as_terminal(algorithm):
    env = gymnasium.wrappers.TimeLimit(GoalAtTheLimit(), max_episode_steps=2)
    result = train(env, episodes=40, algorithm=algorithm, alpha=0.5, gamma=0.9, epsilon=0.0)
    # Q(B, a) by hand: each update moves it half way to r = 1, never to 1 + gamma Q(A, .)
    # (A's values are positive by then: bootstrapping at the goal would push Q(B) above 1)
    assert result.q[B].max() <= 1.0 and result.q[A].max() > 0, result.q
    visits = result.visits[B]
    np.testing.assert_allclose(result.q[B], 1 - 0.5**visits, err_msg=f"visits {visits}")
    assert result.lengths == [2] * 40


def test_a_save_hook_is_called_every_save_every_seconds_of_training(monkeypatch):
    # a fake clock reading one second per env step (the callback runs before the check)
    import qlearn.harness.run

    clock, saves = [0.0], []
    monkeypatch.setattr(qlearn.harness.run.time, "monotonic", lambda: clock[0])

    def tick(env_steps, q):
        clock[0] = float(env_steps)

    env = RobotArmEnv(width=3, height=1, target=(2, 0), max_steps=4)
    hooks = Run(callback=tick, save=saves.append, save_every=7.0)
    result = train(env, episodes=20, epsilon=1.0, seed=0, run=hooks)
    steps = [meta["env_steps"] for _, meta in saves]
    assert steps == list(range(7, result.env_steps + 1, 7)) and len(steps) >= 3, steps
    # each save is the run as it stood then: its step count and the episodes finished
    for arrays, meta in saves:
        assert int(np.sum(arrays["lengths"])) + len(arrays["episode_actions"]) == meta["env_steps"]


# --- issue 33, fifth mutation pass: what tabular.py's own tests did not reach -------------


class Spy:
    """A learner that learns nothing and records what train hands it at each step."""

    def __init__(self, on_policy=False):
        self.on_policy, self.parts, self.steps = on_policy, {}, []

    def learn(self, q, s, a, r, s_next, a_next, terminated, truncated, alpha, epsilon, rng):
        self.steps.append((s, a, r, s_next, a_next, terminated, truncated, alpha, epsilon))
        return 0.0


def episode_of_each_step(log):
    """The episode index of each logged step: a new episode after each end."""
    episodes, k = [], 0
    for *_, terminated, truncated in log:
        episodes.append(k)
        k += bool(terminated or truncated)
    return episodes


def test_a_learner_given_by_hand_is_handed_each_step_as_the_env_returned_it():
    # alpha linear(0.5, 0.1, 10) of the episode: 0.5 - 0.04 k; epsilon 0.6 throughout
    env, spy = TwoStates(), Spy()
    train(env, episodes=6, alpha="linear(0.5, 0.1, 10)", epsilon=EPS, seed=2, learner=spy)
    assert len(spy.steps) == len(env.log) and any(step[5] for step in env.log)  # a truncation
    for mine, step, k in zip(spy.steps, env.log, episode_of_each_step(env.log), strict=True):
        s, a, r, s_next, terminated, truncated = step
        assert mine[:4] == ((s,), a, r, (s_next,)) and mine[5:7] == (terminated, truncated)
        assert mine[7] == pytest.approx(0.5 - 0.04 * k) and mine[8] == EPS, (mine, k)


def test_an_on_policy_learners_next_action_is_the_action_taken_next_action_0_too():
    env, spy = TwoStates(), Spy(on_policy=True)
    train(env, episodes=12, epsilon=EPS, seed=2, learner=spy)
    ongoing = [t for t, step in enumerate(env.log) if not (step[4] or step[5])]
    assert {spy.steps[t][4] for t in ongoing} == {0, 1}, "both actions chosen as a'"
    for t in ongoing:
        assert spy.steps[t][4] == env.log[t + 1][1], (t, spy.steps[t], env.log[t + 1])


def test_the_visits_clock_gives_each_update_alpha_of_its_entrys_updates_so_far():
    # alpha linear(0.5, 0.1, 10) of N(s, a): 0.5 - 0.04 n for n < 10, then 0.1
    env, spy, counts = TwoStates(), Spy(), {}
    settings = dict(alpha="linear(0.5, 0.1, 10)", alpha_clock="visits", epsilon=EPS, seed=2)
    result = train(env, episodes=20, learner=spy, **settings)
    for (s, a, *_), mine in zip(env.log, spy.steps, strict=True):
        n = counts.get((s, a), 0)
        assert mine[7] == pytest.approx(0.5 - 0.04 * n if n < 10 else 0.1), (s, a, n, mine)
        counts[s, a] = n + 1
    assert max(counts.values()) > 10 and result.visits[A].sum() == 20


def test_progress_reports_each_episodes_epsilon():
    records = []  # epsilon linear(0.6, 0.1, 5) of the episode: 0.6 - 0.1 k, then 0.1
    train(TwoStates(), episodes=7, epsilon="linear(0.6, 0.1, 5)", run=Run(progress=records.append))
    assert [r["episode"] for r in records] == list(range(1, 8))
    expected = [0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.1]
    np.testing.assert_allclose([r["epsilon"] for r in records], expected, atol=1e-12)


def test_double_q_learning_acts_greedily_on_the_sum_of_its_two_tables():
    env = TwoStates()
    settings = dict(alpha=ALPHA, gamma=GAMMA, epsilon=0.0, seed=2)
    snapshots, history = [], []
    run = Run(callback=lambda n, q: snapshots.append(q.tolist()))
    result = train(env, episodes=30, algorithm="double_q_learning", run=run, **settings)
    q, q2 = by_hand("double_q_learning", env.log, snapshots, history)
    np.testing.assert_allclose(result.tables[0], q)
    np.testing.assert_allclose(result.tables[1], q2)
    for (s, a, *_), (q1_t, q2_t) in zip(env.log, history, strict=True):
        both = q1_t[s] + q2_t[s]
        assert both[a] == both.max(), (s, a, q1_t, q2_t)
    assert {a for s, a, *_ in env.log if s == A} == {0, 1}, "tried both actions at A"


class OneAction(gymnasium.Env):
    """A single action: 0 -> 1 (reward 1), then 1 -> 2, terminal (reward 1). A terminal
    step's next action is masked, but it must still be a valid action: 0."""

    observation_space = gymnasium.spaces.Discrete(3)
    action_space = gymnasium.spaces.Discrete(1)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.s = 0
        return 0, {}

    def step(self, action):
        self.s += 1
        return self.s, 1.0, self.s == 2, False, {}


@pytest.mark.parametrize(
    "algorithm", ["sarsa", "n_step_sarsa", "sarsa_lambda", "watkins_q_lambda"]
)
def test_on_policy_learners_train_on_an_env_of_one_action(algorithm):
    result = train(OneAction(), episodes=3, algorithm=algorithm, alpha=0.5, gamma=0.9, n=1)
    if algorithm == "sarsa":  # by hand, episode by episode
        q0 = q1 = 0.0
        for _ in range(3):
            q0 += 0.5 * (1 + 0.9 * q1 - q0)
            q1 += 0.5 * (1 - q1)
        np.testing.assert_allclose(result.q[:, 0], [q0, q1, 0.0])
    assert result.lengths == [2, 2, 2]


def test_a_changing_grid_resumes_on_its_own_clock():
    """GridWorld's layout changes after change_at env steps counted across episodes: the
    snapshot must hold that clock, or the resumed run walks the old layout."""
    from qlearn.envs.gridworld import GridWorldEnv

    def env():
        return GridWorldEnv("S...\n....\n...G", changed_layout="S...\n.###\n...G", change_at=40)

    config = TabularConfig(episodes=12, epsilon="0.3", alpha="0.5", gamma=0.9)
    uncut = train(env(), config, seed=1)
    polls = []
    cut = train(env(), config, seed=1, run=Run(stop=lambda: polls.append(0) or len(polls) == 60))
    resumed = train(env(), config, seed=1, run=Run(resume=cut.snapshot))
    np.testing.assert_array_equal(resumed.q, uncut.q)
    assert resumed.returns == uncut.returns and resumed.lengths == uncut.lengths


def test_a_bad_seed_and_a_visits_clock_for_a_planner_are_refused_in_one_sentence():
    with pytest.raises(ValueError) as e:
        train(TwoStates(), episodes=1, seed=-1)
    assert str(e.value) == "seed=-1 must be an integer >= 0"
    with pytest.raises(ValueError) as e:
        TabularConfig(algorithm="dyna_q", alpha_clock="visits")
    assert str(e.value) == (
        "alpha_clock='visits' needs a one-step algorithm (q_learning, sarsa, expected_sarsa, "
        "double_q_learning); dyna_q also updates pairs other than the one visited"
    )
    with pytest.raises(ValueError) as e:
        TabularConfig(alpha="linear(0.5, -0.1, 1000)", alpha_clock="visits")
    assert str(e.value).endswith(
        " (alpha_clock='visits': t counts one entry's updates, which has no bound, so alpha "
        "must stay in range at every t)"
    ), str(e.value)


def test_train_counts_double_q_learnings_second_table_against_the_memory_limit():
    # one table of 8192 x 2048 x 4 is 2^30 bytes with its visits, exactly the limit; two
    # are 1.5 * 2^30 (test_double_q_learnings_second_table_counts_against_the_limit)
    space = Spaces(spaces.MultiDiscrete([8192, 2048]), spaces.Discrete(4))
    with pytest.raises(ValueError, match=r"^2 Q-tables of shape \(8192, 2048, 4\) would need"):
        train(space, algorithm="double_q_learning")


def test_refusals_name_the_space_and_the_table_in_one_sentence():
    with pytest.raises(ValueError) as e:
        q_table_shape(Spaces(spaces.Discrete(3, start=1)))
    assert str(e.value) == (
        "tabular Q-learning needs a Discrete, MultiDiscrete or Tuple of Discrete observation "
        "space (starting at 0); got Discrete(3, start=1): wrap a Box observation with "
        "qlearn.envs.DiscretizeObservation (--bins)"
    )
    # 2^26 + 1 states x 1 action x 16 bytes = 1,073,741,840 bytes: 1.1 GB
    with pytest.raises(ValueError) as e:
        q_table_shape(Spaces(spaces.Discrete(2**26 + 1), spaces.Discrete(1)))
    assert str(e.value) == (
        "a Q-table of shape (67108865, 1) would need 1.1 GB of memory; use fewer bins "
        "(--bins) or a smaller observation space"
    )


@pytest.mark.parametrize("obs", [1.5, np.array([2, 0.5]), (1, 2.5), np.nan, np.array([np.inf])])
def test_an_observation_that_is_not_integer_cells_is_refused_in_one_sentence(obs):
    with pytest.raises(ValueError) as e:
        state_index(obs)
    assert str(e.value) == (
        f"observation {obs!r} is not integer cells; a Q-table is indexed by discrete "
        "states (discretise a Box observation with bins)"
    )


def test_the_greedy_policy_takes_the_first_largest_q_of_the_observed_state():
    q = np.zeros((2, 3, 3))
    q[1, 2] = [0.5, 2.0, 2.0]  # a tie: the first of the two
    q[0, 1] = [-1.0, -3.0, -0.5]
    policy = greedy_policy(q)
    assert policy((1, 2)) == 1 and policy(np.array([0, 1])) == 2 and policy((0, 0)) == 0
    assert greedy_policy(np.array([[0.0, 1.0], [3.0, 2.0]]))(1) == 0  # an int state


def test_make_learner_builds_each_algorithm_with_the_configs_settings():
    from qlearn.planning import DynaQ, PrioritizedSweeping
    from qlearn.tabular import make_learner

    shape = (3, 2)

    def learner(**settings):
        return make_learner(TabularConfig(**settings), np.zeros(0), shape)

    plus = learner(algorithm="dyna_q_plus", kappa=0.01, planning_steps=7, gamma=0.8)
    assert isinstance(plus.planner, DynaQ) and plus.planner.kappa == 0.01
    assert plus.planner.planning_steps == 7 and plus.gamma == 0.8
    sweeping = learner(algorithm="prioritized_sweeping", theta=0.3)
    assert isinstance(sweeping.planner, PrioritizedSweeping) and sweeping.planner.theta == 0.3
    backup, n_step = learner(algorithm="tree_backup", n=3), learner(algorithm="n_step_sarsa")
    assert (backup.tree_backup, backup.on_policy, backup.window.n) == (True, False, 3)
    assert (n_step.tree_backup, n_step.on_policy, n_step.window.n) == (False, True, 4)
    settings = dict(gamma=0.7, lam=0.6, trace="replacing")
    watkins = learner(algorithm="watkins_q_lambda", **settings)
    assert (watkins.watkins, watkins.gamma, watkins.lam, watkins.trace) == (
        True, 0.7, 0.6, "replacing",
    )  # fmt: skip
    assert learner(algorithm="sarsa_lambda").watkins is False
