"""Baird's counterexample and the off-policy updates on it: the expected updates against
hand-worked first steps and against the sampled rule averaged over every transition; the
divergence of semi-gradient TD and DP and of linear Q-learning; TDC's and SARSA's
convergence, with bounds measured over seeds."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import qlearn  # noqa: F401  registers the env ids
from qlearn.envs.baird import (
    BEHAVIOUR,
    FEATURES,
    GAMMA,
    TARGET,
    W0,
    BairdCounterexampleEnv,
    solid_model,
)
from qlearn.off_policy import (
    baird_control,
    expected_td_step,
    expected_tdc_step,
    off_policy_td_step,
    projected_bellman_error,
    tdc_step,
    value_error,
)

P_PI, R_PI, MU = solid_model()


def test_the_env_passes_gymnasiums_checker_and_is_registered():
    check_env(BairdCounterexampleEnv())
    env = gym.make("qlearn/BairdCounterexample-v0")
    np.testing.assert_array_equal(env.unwrapped.features, FEATURES)


def test_the_features_are_figure_11_1s():
    # upper state i: 2 w_i + w_8; lower: w_7 + 2 w_8 (the book's numbering from 1)
    w = np.arange(1.0, 9.0)  # w_1..w_8 = 1..8
    np.testing.assert_allclose(FEATURES @ w, [2 * i + 8 for i in range(1, 7)] + [7 + 16])


def test_solid_goes_to_the_lower_state_and_dashed_uniformly_to_an_upper_one():
    env = BairdCounterexampleEnv(max_steps=10_000)
    env.reset(seed=0)
    assert all(env.step(1)[:3] == (6, 0.0, False) for _ in range(20))
    dashed = [env.step(0)[0] for _ in range(6000)]
    counts = np.bincount(dashed, minlength=7)
    assert counts[6] == 0 and np.all(np.abs(counts[:6] - 1000) < 100), counts  # 3 sigma ~ 87


def test_the_first_semi_gradient_dp_step_is_worked_by_hand():
    # v(upper) = 2 + 1 = 3, v(lower) = 10 + 2 = 12; delta = 0.99 * 12 - v:
    # upper 8.88, lower -0.12; mu = 1/7, alpha = 0.01:
    # w_i += 0.01/7 * 8.88 * 2; w_7 += 0.01/7 * -0.12; w_8 += 0.01/7 * (6 * 8.88 - 2 * 0.12)
    w = expected_td_step(W0, FEATURES, P_PI, R_PI, MU, alpha=0.01, gamma=GAMMA)
    a = 0.01 / 7
    reference = [1 + a * 17.76] * 6 + [10 - a * 0.12, 1 + a * 53.04]
    np.testing.assert_allclose(w, reference, rtol=1e-12)


def test_the_first_expected_tdc_step_is_worked_by_hand():
    # u = 0, so the correction term vanishes: w moves as TD at alpha 0.005, and
    # u = beta * sum_s mu(s) delta(s) x(s) with the same deltas as above
    w, u = expected_tdc_step(W0, np.zeros(8), FEATURES, P_PI, R_PI, MU, 0.005, 0.05, GAMMA)
    a, b = 0.005 / 7, 0.05 / 7
    np.testing.assert_allclose(w, [1 + a * 17.76] * 6 + [10 - a * 0.12, 1 + a * 53.04])
    np.testing.assert_allclose(u, [b * 17.76] * 6 + [-b * 0.12, b * 53.04])


def averaged_sampled_update(step, w, u=None):
    """The sampled rule's update averaged exactly over s ~ mu, a ~ b, s' ~ p(. | s, a)."""
    total_w, total_u = np.zeros(8), np.zeros(8)
    for s in range(7):
        for a, s_nexts in ((0, range(6)), (1, [6])):
            for s_next in s_nexts:
                p = MU[s] * BEHAVIOUR[a] / len(s_nexts)
                rho = TARGET[a] / BEHAVIOUR[a]
                w1, u1 = w.copy(), None if u is None else u.copy()
                args = (FEATURES[s], FEATURES[s_next], 0.0, rho)
                if u is None:
                    step(w1, *args, alpha=0.01, gamma=GAMMA)
                else:
                    step(w1, u1, *args, alpha=0.005, beta=0.05, gamma=GAMMA)
                    total_u += p * (u1 - u)
                total_w += p * (w1 - w)
    return total_w, total_u


def test_the_expected_updates_are_the_sampled_rules_averaged_over_every_transition():
    rng = np.random.default_rng(0)
    w, u = rng.normal(size=8), rng.normal(size=8)  # not the start: u's term is live
    dw, _ = averaged_sampled_update(off_policy_td_step, w)
    np.testing.assert_allclose(expected_td_step(w, FEATURES, P_PI, R_PI, MU, 0.01, GAMMA) - w, dw)
    dw, du = averaged_sampled_update(tdc_step, w, u)
    w_new, u_new = expected_tdc_step(w, u, FEATURES, P_PI, R_PI, MU, 0.005, 0.05, GAMMA)
    np.testing.assert_allclose(w_new - w, dw)
    np.testing.assert_allclose(u_new - u, du)


def test_semi_gradient_dp_diverges_over_1000_sweeps():
    # Figure 11.2 (right): w_8 climbs past 300 by sweep 1000 (measured 335), and keeps going
    w, norms = W0.copy(), []
    for _ in range(1000):
        w = expected_td_step(w, FEATURES, P_PI, R_PI, MU, 0.01, GAMMA)
        norms.append(np.linalg.norm(w))
    assert w[7] > 300 and np.all(np.diff(norms[-500:]) > 0), w


def sampled(seed, steps, tdc):
    env = BairdCounterexampleEnv(max_steps=steps)
    rng = np.random.default_rng(seed)
    s, _ = env.reset(seed=seed)
    w, u = W0.copy(), np.zeros(8)
    for _ in range(steps):
        a = int(rng.random() < BEHAVIOUR[1])
        s_next = env.step(a)[0]
        args = (FEATURES[s], FEATURES[s_next], 0.0, TARGET[a] / BEHAVIOUR[a])
        if tdc:
            tdc_step(w, u, *args, alpha=0.005, beta=0.05, gamma=GAMMA)
        else:
            off_policy_td_step(w, *args, alpha=0.01, gamma=GAMMA)
        s = s_next
    return w


@pytest.mark.parametrize("seed", range(5))
def test_sampled_off_policy_td_diverges_and_tdc_does_not(seed):
    # 1000 steps, seeds 0-4: TD's largest weight reached 242-345 (bound 150);
    # TDC's sqrt(VE) fell from 5.32 to 1.92-1.94 (bound 2.5)
    assert np.abs(sampled(seed, 1000, tdc=False)).max() > 150
    assert value_error(sampled(seed, 1000, tdc=True), FEATURES, MU, 0.0) < 2.5


def test_expected_tdc_drives_the_projected_bellman_error_to_zero_and_the_value_error_down():
    # Figure 11.5 (right): sqrt(PBE) -> 0; sqrt(VE) falls from 5.32 (measured 1.94 at 1000)
    w, u, errors = W0.copy(), np.zeros(8), []
    for _ in range(1000):
        w, u = expected_tdc_step(w, u, FEATURES, P_PI, R_PI, MU, 0.005, 0.05, GAMMA)
        errors.append(value_error(w, FEATURES, MU, 0.0))
    assert value_error(W0, FEATURES, MU, 0.0) == pytest.approx(np.sqrt((6 * 9 + 144) / 7))
    assert errors[-1] < 2.0 and errors[-1] < errors[499] < errors[0]
    assert projected_bellman_error(w, FEATURES, P_PI, R_PI, MU, GAMMA) < 0.02


@pytest.mark.parametrize("seed", range(5))
def test_linear_q_learning_off_policy_diverges_where_on_policy_sarsa_does_not(seed):
    # 5000 steps of b, alpha 0.01, both starting at W0 (largest weight 10): measured over
    # seeds 0-9, Q-learning's largest |w| reached 120-169 and was still growing (1000 at
    # 10,000 steps); SARSA's fell to 6.8-7.1
    env = gym.make("qlearn/BairdCounterexample-v0", max_steps=5000)
    largest_q, _ = baird_control(env, "q_learning", 5000, 0.01, seed, W0)
    largest_sarsa, w = baird_control(env, "sarsa", 5000, 0.01, seed, W0)
    assert largest_q[-1] > 80 and largest_q[-1] > 2 * largest_q[2499], largest_q[[2499, -1]]
    assert largest_sarsa[-1] < 8 and np.abs(w @ FEATURES.T).max() < 3


def test_the_value_error_is_the_mu_weighted_root_mean_square_against_v_pi():
    # two states, one-hot features: v = w; errors 0.5 and -1 under mu = (0.25, 0.75)
    features, w = np.eye(2), np.array([1.0, 2.0])
    error = value_error(w, features, np.array([0.25, 0.75]), np.array([0.5, 3.0]))
    assert error == pytest.approx(np.sqrt(0.25 * 0.5**2 + 0.75 * 1.0**2))


def test_baird_controls_first_step_is_worked_by_hand_from_its_seed():
    # seed 3: the env's reset(seed=3) starts in state 5 and default_rng(3).random() = 0.086
    # < 1/7 takes solid (action 1) to the lower state 6. q(5, 1) = W0 . x(5) = 2 + 1 = 3;
    # q(6, .) = 10 + 2 = 12; Q-learning's y = 0.99 * 12, so w[1] += 0.01 (11.88 - 3) x(5)
    env = gym.make("qlearn/BairdCounterexample-v0")
    largest, w = baird_control(env, "q_learning", 1, 0.01, 3, W0)
    expected = W0.copy()
    expected[[5, 7]] += 0.01 * 8.88 * np.array([2.0, 1.0])
    np.testing.assert_allclose(w, [W0, expected])
    assert largest.tolist() == [10.0]


def test_baird_control_is_reproduced_by_its_seed_alone():
    def run(seed):
        env = gym.make("qlearn/BairdCounterexample-v0", max_steps=50)  # a fresh env each time
        return baird_control(env, "q_learning", 200, 0.01, seed, W0)

    (largest, w), (again, w_again), (other, _) = run(4), run(4), run(5)
    np.testing.assert_array_equal(largest, again)
    np.testing.assert_array_equal(w, w_again)
    assert not np.array_equal(largest, other)


def test_the_model_under_pi_takes_every_state_to_the_lower_one_and_mu_is_bs_stationary():
    p_pi, r_pi, mu = solid_model()  # called here, not at import: a test sees what it returns
    np.testing.assert_array_equal(p_pi, [[0, 0, 0, 0, 0, 0, 1]] * 7)
    np.testing.assert_array_equal(r_pi, np.zeros(7))
    # b by hand: dashed (6/7) to each upper state with 1/6, solid (1/7) to the lower one
    p_b = np.array([[6 / 7 / 6] * 6 + [1 / 7]] * 7)
    np.testing.assert_allclose(mu, np.full(7, 1 / 7), rtol=1e-15)
    np.testing.assert_allclose(mu @ p_b, mu, rtol=1e-15)


@pytest.mark.parametrize("max_steps", [1, 3, 1000])
def test_every_episode_is_truncated_on_its_max_steps_th_step_and_never_terminated(max_steps):
    env = BairdCounterexampleEnv() if max_steps == 1000 else BairdCounterexampleEnv(max_steps)
    for episode in range(2):  # a reset starts the count again
        env.reset(seed=episode)
        ends = [env.step(episode % 2)[2:4] for _ in range(max_steps)]
        assert ends == [(False, False)] * (max_steps - 1) + [(False, True)]


@pytest.mark.parametrize("max_steps", [0, -1, 2.0, True, "3", None])
def test_a_max_steps_that_is_not_a_positive_integer_is_refused_naming_it(max_steps):
    with pytest.raises(ValueError, match=rf"^max_steps={max_steps!r} must be a positive integer$"):
        BairdCounterexampleEnv(max_steps)


def test_the_two_actions_are_dashed_and_solid_and_any_other_is_refused():
    env = BairdCounterexampleEnv()
    assert env.action_space == gym.spaces.Discrete(2)
    env.reset(seed=0)
    for action in (2, -1):
        with pytest.raises(ValueError, match=rf"^action={action}; valid: 0 \(dashed\) or 1"):
            env.step(action)
