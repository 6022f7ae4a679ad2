"""qlearn/bellman.py against hand-worked numbers and the properties the update must have."""

import math

import numpy as np
import pytest

from qlearn.bellman import (
    categorical_projection,
    double_td_target,
    epsilon_greedy_probs,
    expected_sarsa_target,
    q_update,
    sarsa_target,
    td_target,
    td_update,
)
from qlearn.dynamic_programming import value_iteration
from qlearn.envs import RobotArmEnv


def test_td_target_hand_worked_scalar():
    # r + gamma * max(next_q) = -1 + 0.9 * 3 = 1.7
    assert td_target(-1.0, np.array([1.0, 3.0, 2.0]), False, 0.9) == pytest.approx(1.7)


def test_td_target_hand_worked_batch():
    reward = np.array([1.0, 0.0, -2.0])
    next_q = np.array([[0.5, 1.5], [4.0, -1.0], [10.0, 20.0]])
    terminated = np.array([False, False, True])
    expected = np.array([1.0 + 0.5 * 1.5, 0.0 + 0.5 * 4.0, -2.0])  # worked by hand
    np.testing.assert_allclose(td_target(reward, next_q, terminated, 0.5), expected)


def test_terminal_transition_does_not_bootstrap():
    huge = np.array([1e6, 2e6])
    assert td_target(3.0, huge, terminated=True, gamma=0.99) == 3.0
    assert td_target(3.0, huge, terminated=1, gamma=0.99) == 3.0


def test_truncated_transition_bootstraps():
    # A time-limit truncation is passed as terminated=False: the future still counts.
    next_q = np.array([2.0, 5.0])
    assert td_target(1.0, next_q, terminated=False, gamma=0.9) == pytest.approx(1.0 + 4.5)


def test_td_target_accepts_float32_batches_and_keeps_shape():
    y = td_target(np.ones(4, np.float32), np.ones((4, 2), np.float32), np.zeros(4), 0.9)
    assert y.shape == (4,)
    np.testing.assert_allclose(y, 1.9, rtol=1e-6)


def test_bool_terminated_with_float32_q_values_gives_a_float32_target():
    # A replay batch holds bool `terminated` and float32 rewards and Q-values; the targets
    # the deep code uses must stay float32 (the loss and the network are float32): 1 - bool
    # would be an int64 mask and turn them float64. Hand-worked: 1 + 0.5 * 3 = 2.5, and 0.
    # (Expected SARSA is not in the list: its epsilon-greedy probabilities are float64.)
    reward = np.array([1.0, 0.0], np.float32)
    next_q = np.array([[1.0, 3.0], [4.0, 2.0]], np.float32)
    terminated = np.array([False, True])
    for name, y in [
        ("td_target", td_target(reward, next_q, terminated, 0.5)),
        ("sarsa_target", sarsa_target(reward, next_q, np.array([1, 0]), terminated, 0.5)),
        ("double_td_target", double_td_target(reward, next_q, next_q, terminated, 0.5)),
    ]:
        assert y.dtype == np.float32, f"{name}: dtype {y.dtype}, expected float32"
        np.testing.assert_array_equal(y, np.array([2.5, 0.0], np.float32), err_msg=name)


def test_a_scalar_transition_gives_a_python_float():
    # One transition in, one Python float out (what the tabular loop stores and prints);
    # a batch of one stays an array of shape (1,). Hand-worked: 1 + 0.9 * 5 = 5.5.
    next_q = np.array([2.0, 5.0])
    for name, y in [
        ("td_target", td_target(1.0, next_q, False, 0.9)),
        ("sarsa_target", sarsa_target(1.0, next_q, 1, False, 0.9)),
        ("expected_sarsa_target", expected_sarsa_target(1.0, next_q, False, 0.9, 0.0)),
        ("double_td_target", double_td_target(1.0, next_q, next_q, False, 0.9)),
    ]:
        assert type(y) is float, f"{name}: {type(y).__name__}, expected float"
        assert y == pytest.approx(5.5), f"{name}: {y} vs 5.5 by hand"
    y = td_target(np.array([1.0]), next_q[None], np.array([False]), 0.9)
    assert isinstance(y, np.ndarray) and y.shape == (1,), f"batch of one gave {y!r}"


def test_double_td_target_equals_td_target_when_networks_agree():
    rng = np.random.default_rng(0)
    next_q = rng.normal(size=(16, 3))
    reward, terminated = rng.normal(size=16), rng.random(16) < 0.3
    np.testing.assert_allclose(
        double_td_target(reward, next_q, next_q, terminated, 0.9),
        td_target(reward, next_q, terminated, 0.9),
    )
    # Same argmax but different values: still the target net's value at that argmax.
    online = next_q * 2.0 + 1.0
    np.testing.assert_allclose(
        double_td_target(reward, online, next_q, terminated, 0.9),
        td_target(reward, next_q, terminated, 0.9),
    )


def test_double_td_target_uses_online_argmax_and_target_value():
    online = np.array([[1.0, 0.0], [0.0, 1.0]])  # chooses action 0, then action 1
    target = np.array([[3.0, 7.0], [8.0, -2.0]])
    y = double_td_target(np.array([1.0, 1.0]), online, target, np.array([0, 0]), 0.5)
    np.testing.assert_allclose(y, [1.0 + 0.5 * 3.0, 1.0 + 0.5 * -2.0])
    # Plain DQN would take the target's own max: 1 + 0.5 * 7 and 1 + 0.5 * 8.
    np.testing.assert_allclose(td_target(np.array([1.0, 1.0]), target, [0, 0], 0.5), [4.5, 5.0])
    assert double_td_target(1.0, online[0], target[0], True, 0.5) == 1.0


def test_q_update_hand_worked_and_returns_td_error():
    q = np.zeros((2, 2, 3))
    q[1, 1] = [1.0, 4.0, 2.0]
    q[0, 1, 2] = 1.0
    td_error = q_update(
        q, (0, 1), 2, reward=-1.0, next_state=(1, 1), terminated=False, alpha=0.25, gamma=0.5
    )
    # target = -1 + 0.5 * 4 = 1; td_error = 1 - 1 = 0  -> nothing moves
    assert td_error == pytest.approx(0.0)
    td_error = q_update(
        q, (0, 0), 0, reward=2.0, next_state=(1, 1), terminated=False, alpha=0.25, gamma=0.5
    )
    assert td_error == pytest.approx(4.0)  # 2 + 0.5 * 4 - 0
    assert q[0, 0, 0] == pytest.approx(1.0)  # 0 + 0.25 * 4


def test_q_update_alpha_zero_is_refused_and_leaves_the_table_alone():
    # alpha = 0 would learn nothing, silently: refused like any alpha outside (0, 1].
    rng = np.random.default_rng(1)
    q = rng.normal(size=(5, 2))
    before = q.copy()
    with pytest.raises(ValueError, match=r"alpha=0.0 must be in \(0, 1\]"):
        q_update(q, 3, 1, 1.0, 4, False, alpha=0.0, gamma=0.9)
    np.testing.assert_array_equal(q, before)


def test_q_update_alpha_one_sets_q_to_target():
    rng = np.random.default_rng(2)
    q = rng.normal(size=(5, 2))
    expected = 0.7 + 0.9 * q[4].max()
    q_update(q, 3, 1, 0.7, 4, False, alpha=1.0, gamma=0.9)
    assert q[3, 1] == pytest.approx(expected)


def test_q_update_changes_only_q_s_a():
    rng = np.random.default_rng(3)
    q = rng.normal(size=(4, 3, 2))
    before = q.copy()
    q_update(q, np.array([2, 1]), 0, 1.0, (0, 0), False, alpha=0.5, gamma=0.9)
    changed = np.argwhere(q != before)
    np.testing.assert_array_equal(changed, [[2, 1, 0]])


def test_q_update_is_a_no_op_at_q_star():
    env = RobotArmEnv(width=4, height=3, target=(2, 1))
    q_star = value_iteration(env, gamma=0.9)
    next_state, reward, terminated = env.model()
    q = q_star.copy()
    for x, y, a in np.ndindex(q.shape):
        td_error = q_update(
            q,
            (x, y),
            a,
            reward[x, y, a],
            tuple(next_state[x, y, a]),
            terminated[x, y, a],
            alpha=1.0,
            gamma=0.9,
        )
        assert abs(td_error) < 1e-8, f"TD error {td_error} at Q*({x},{y},{a})"
    np.testing.assert_allclose(q, q_star, atol=1e-8)


# --- SARSA, Expected SARSA, the epsilon-greedy probabilities, td_update ---------------------


def test_sarsa_target_uses_the_action_taken_next_not_the_max():
    next_q = np.array([2.0, 5.0, -1.0])
    # r + gamma * Q(s', a') with a' = 2: -1 + 0.5 * -1 = -1.5 (Q-learning would use 5: 1.5)
    assert sarsa_target(-1.0, next_q, 2, False, 0.5) == pytest.approx(-1.5)
    assert td_target(-1.0, next_q, False, 0.5) == pytest.approx(1.5)
    batch = sarsa_target(
        np.array([1.0, 0.0]),
        np.array([[1.0, 3.0], [4.0, 2.0]]),
        np.array([1, 1]),
        np.array([False, False]),
        0.5,
    )
    np.testing.assert_allclose(batch, [1.0 + 0.5 * 3.0, 0.0 + 0.5 * 2.0])


def test_sarsa_terminated_masks_and_truncated_bootstraps():
    next_q = np.array([2.0, 5.0])
    assert sarsa_target(1.0, next_q, 1, terminated=True, gamma=0.9) == 1.0
    # a time limit is terminated=False: 1 + 0.9 * 5
    assert sarsa_target(1.0, next_q, 1, terminated=False, gamma=0.9) == pytest.approx(5.5)


def test_epsilon_greedy_probs_hand_worked_with_ties():
    # 4 actions, epsilon 0.4: 0.1 each for exploring; the greedy 0.6 split over the two maxima.
    pi = epsilon_greedy_probs(np.array([3.0, 1.0, 3.0, 2.0]), 0.4)
    np.testing.assert_allclose(pi, [0.1 + 0.3, 0.1, 0.1 + 0.3, 0.1])
    batch = epsilon_greedy_probs(np.array([[0.0, 0.0], [1.0, 0.0]]), 0.0)
    np.testing.assert_allclose(batch, [[0.5, 0.5], [1.0, 0.0]])
    np.testing.assert_allclose(epsilon_greedy_probs(np.array([9.0, 0.0, 0.0]), 1.0), [1 / 3] * 3)


def test_epsilon_greedy_probs_match_the_sampling_rule_of_tabular_epsilon_greedy():
    # The same policy as qlearn.tabular.epsilon_greedy (ties at random), sampled 40,000 times.
    from qlearn.tabular import epsilon_greedy

    rng = np.random.default_rng(0)
    q_s = np.array([1.0, 3.0, 3.0, 0.0])
    picks = np.array([epsilon_greedy(q_s, 0.3, rng) for _ in range(40_000)])
    freq = np.bincount(picks, minlength=4) / picks.size
    pi = epsilon_greedy_probs(q_s, 0.3)
    se = np.sqrt(pi * (1 - pi) / picks.size)
    assert np.all(np.abs(freq - pi) < 4 * se), f"sampled {freq} vs pi {pi}"


def test_expected_sarsa_target_hand_worked():
    # next_q = [2, 5, 5]: epsilon 0.3 -> pi = [0.1, 0.45, 0.45]; E[Q] = 0.2 + 2.25 + 2.25 = 4.7
    next_q = np.array([2.0, 5.0, 5.0])
    assert expected_sarsa_target(1.0, next_q, False, 0.5, 0.3) == pytest.approx(1 + 0.5 * 4.7)
    assert expected_sarsa_target(1.0, next_q, True, 0.5, 0.3) == 1.0  # terminated
    y = expected_sarsa_target(
        np.array([0.0, 1.0]),
        np.array([[2.0, 4.0], [6.0, 0.0]]),
        np.array([False, False]),
        1.0,
        0.5,
    )
    # pi = [0.25, 0.75] and [0.75, 0.25]: 0.5 + 3 = 3.5 and 1 + 4.5 = 5.5
    np.testing.assert_allclose(y, [3.5, 5.5])


def test_expected_sarsa_is_q_learning_at_epsilon_0_and_the_mean_at_epsilon_1():
    rng = np.random.default_rng(4)
    reward, next_q, term = rng.normal(size=8), rng.normal(size=(8, 3)), rng.random(8) < 0.3
    np.testing.assert_allclose(
        expected_sarsa_target(reward, next_q, term, 0.9, 0.0), td_target(reward, next_q, term, 0.9)
    )
    np.testing.assert_allclose(
        expected_sarsa_target(reward, next_q, term, 0.9, 1.0),
        reward + 0.9 * ~term * next_q.mean(axis=1),
    )


def test_td_update_hand_worked_and_q_update_is_td_target_then_td_update():
    q = np.zeros((3, 2))
    q[0, 1] = 2.0
    assert td_update(q, 0, 1, target=6.0, alpha=0.25) == pytest.approx(4.0)  # 6 - 2
    assert q[0, 1] == pytest.approx(3.0)  # 2 + 0.25 * 4
    rng = np.random.default_rng(5)
    a = rng.normal(size=(4, 3))
    b = a.copy()
    e1 = q_update(a, 1, 2, 0.5, 3, False, alpha=0.5, gamma=0.9)
    e2 = td_update(b, 1, 2, td_target(0.5, b[3], False, 0.9), alpha=0.5)
    assert e1 == e2
    np.testing.assert_array_equal(a, b)


def test_tabular_double_q_learning_step_as_in_the_docstring():
    # Sutton & Barto 6.7: the learning table picks argmax at s', the other table values it.
    q1, q2 = np.zeros((2, 2)), np.zeros((2, 2))
    q1[1], q2[1] = [1.0, 0.0], [3.0, 7.0]
    y = double_td_target(0.5, q1[1], q2[1], False, 0.9)  # q1 learns: 0.5 + 0.9 * 3
    td_update(q1, 0, 0, y, alpha=0.5)
    assert q1[0, 0] == pytest.approx(0.5 * (0.5 + 0.9 * 3.0))
    y = double_td_target(0.5, q2[1], q1[1], False, 0.9)  # q2 learns: 0.5 + 0.9 * 0
    td_update(q2, 0, 0, y, alpha=0.5)
    assert q2[0, 0] == pytest.approx(0.5 * 0.5)


# --- refusals (issue 13, item 5): each names the argument and what is valid -------------------


def test_reward_shaped_b_by_1_is_refused_instead_of_broadcasting_to_b_by_b():
    with pytest.raises(ValueError, match=r"reward \(4, 1\).*shaped \(4,\)"):
        td_target(np.ones((4, 1)), np.ones((4, 2)), np.zeros(4), 0.9)
    with pytest.raises(ValueError, match="terminated"):
        td_target(np.ones(4), np.ones((4, 2)), np.zeros((4, 1)), 0.9)
    with pytest.raises(ValueError, match="reward"):
        expected_sarsa_target(np.ones((4, 1)), np.ones((4, 2)), np.zeros(4), 0.9, 0.1)


def test_a_misshaped_argument_is_named_with_every_shape_in_the_message():
    # The message prints each argument's own shape and the one expected, so the caller sees
    # which of reward, terminated and gamma broke the batch: here reward (4, 1) against
    # next_q (4, 2), with terminated (4,) and a per-sample gamma (4,) that are fine.
    r, next_q, t, g = np.ones((4, 1)), np.ones((4, 2)), np.zeros(4), np.full(4, 0.9)
    expected = (
        r"^reward \(4, 1\), terminated \(4,\) and gamma \(4,\) must each be a scalar or "
        r"shaped \(4,\) \(one per row of next_q \(4, 2\)\)$"
    )
    for call in (
        lambda: td_target(r, next_q, t, g),
        lambda: sarsa_target(r, next_q, np.array([0, 1, 0, 1]), t, g),
        lambda: expected_sarsa_target(r, next_q, t, g, 0.1),
        lambda: double_td_target(r, next_q, next_q, t, g),
    ):
        with pytest.raises(ValueError, match=expected):
            call()
    # One transition (next_q of shape (2,)) expects scalars: "shaped ()".
    with pytest.raises(ValueError, match=r"shaped \(\) \(one per row of next_q \(2,\)\)"):
        td_target(np.ones(3), np.ones(2), False, 0.9)


def test_per_sample_gamma_accepts_0_and_1_and_refuses_a_single_bad_entry():
    # n-step gamma^m per sample: 0 and 1 are valid discounts (the bounds are inclusive), and
    # a one-element array is checked like any other. Hand-worked: 1 + 0 * 3 = 1, 2 + 1 * 4 = 6.
    next_q = np.array([[1.0, 3.0], [4.0, 2.0]])
    y = td_target(np.array([1.0, 2.0]), next_q, np.zeros(2), np.array([0.0, 1.0]))
    np.testing.assert_allclose(y, [1.0, 6.0])
    with pytest.raises(ValueError, match=r"gamma=array\(\[1.5\]\) must be in \[0, 1\]"):
        td_target(np.ones(1), np.ones((1, 2)), np.zeros(1), np.array([1.5]))


def test_sarsa_batch_with_action_0_and_refusals_of_float_or_too_large_actions():
    # Hand-worked: row 0 takes action 0 (value 1), row 1 action 1 (value 2):
    # 1 + 0.5 * 1 = 1.5 and 0 + 0.5 * 2 = 1.
    next_q = np.array([[1.0, 3.0], [4.0, 2.0]])
    y = sarsa_target(np.array([1.0, 0.0]), next_q, np.array([0, 1]), np.zeros(2), 0.5)
    np.testing.assert_allclose(y, [1.5, 1.0])
    assert sarsa_target(1.0, np.array([2.0, 5.0]), 0, False, 0.5) == pytest.approx(2.0)
    with pytest.raises(ValueError, match=r"next_action=2 must be an integer in \[0, 2\)"):
        sarsa_target(1.0, np.array([1.0, 2.0]), 2, False, 0.9)
    with pytest.raises(ValueError, match=r"next_action must hold integers in \[0, 2\)"):
        sarsa_target(np.ones(2), next_q, np.array([0.0, 1.0]), np.zeros(2), 0.9)


def test_targets_of_a_stack_of_batches_are_the_targets_of_each_batch():
    # Leading axes are batch axes (next_q is (..., n_actions)): a (2, 3, 4) stack gives the
    # targets of its two (3, 4) batches, each computed by the loop over rows below.
    rng = np.random.default_rng(6)
    next_q, other = rng.normal(size=(2, 3, 4)), rng.normal(size=(2, 3, 4))
    reward, term = rng.normal(size=(2, 3)), rng.random((2, 3)) < 0.3
    action = rng.integers(4, size=(2, 3))
    by_row = np.array(
        [
            [
                (
                    reward[i, j] + 0.9 * (1 - term[i, j]) * next_q[i, j, action[i, j]],
                    reward[i, j] + 0.9 * (1 - term[i, j]) * next_q[i, j, other[i, j].argmax()],
                )
                for j in range(3)
            ]
            for i in range(2)
        ]
    )  # (2, 3, 2): SARSA, Double
    np.testing.assert_allclose(sarsa_target(reward, next_q, action, term, 0.9), by_row[..., 0])
    np.testing.assert_allclose(double_td_target(reward, other, next_q, term, 0.9), by_row[..., 1])


def test_double_td_target_refuses_mismatched_shapes():
    with pytest.raises(ValueError, match=r"next_q_online has shape \(5, 2\).*\(5, 3\)"):
        double_td_target(np.ones(5), np.ones((5, 2)), np.ones((5, 3)), np.zeros(5), 0.9)


@pytest.mark.parametrize("gamma", [2.0, -0.1, float("nan"), np.array([0.9, 1.5])])
def test_gamma_outside_0_1_or_nan_is_refused_by_every_target(gamma):
    next_q, r, t = np.ones((2, 3)), np.ones(2), np.zeros(2)
    for call in (
        lambda: td_target(r, next_q, t, gamma),
        lambda: sarsa_target(r, next_q, np.array([0, 1]), t, gamma),
        lambda: expected_sarsa_target(r, next_q, t, gamma, 0.1),
        lambda: double_td_target(r, next_q, next_q, t, gamma),
        lambda: q_update(np.zeros((2, 3)), 0, 0, 1.0, 1, False, 0.5, gamma),
    ):
        with pytest.raises(ValueError, match=r"gamma=.* must be in \[0, 1\]"):
            call()


@pytest.mark.parametrize(
    "kwargs, error, fragment",
    [
        ({"state": -1}, ValueError, r"state=-1 is outside the table"),
        ({"state": 3}, ValueError, r"state=3 is outside the table"),
        ({"next_state": -1}, ValueError, r"next_state=-1 is outside the table"),
        ({"next_state": 3}, ValueError, r"next_state=3 is outside"),
        ({"state": 1.7}, TypeError, r"state=1.7 must hold integers"),
        ({"state": np.array([1.0])}, TypeError, r"must hold integers"),
        ({"state": (1, 0)}, ValueError, r"has 2 indices; the table \(3, 2\) needs 1"),
        ({"action": -1}, ValueError, r"action=-1 must be an integer in \[0, 2\)"),
        ({"action": 2}, ValueError, r"action=2 must be an integer in \[0, 2\)"),
        ({"action": 1.0}, ValueError, r"action=1.0 must be an integer"),
        ({"alpha": -1.0}, ValueError, r"alpha=-1.0 must be in \(0, 1\]"),
        ({"alpha": 1.5}, ValueError, r"alpha=1.5"),
        ({"alpha": float("nan")}, ValueError, r"alpha=nan"),
    ],
)
def test_q_update_refuses_indices_that_would_wrap_or_truncate_and_bad_alpha(
    kwargs, error, fragment
):
    q = np.arange(6.0).reshape(3, 2)
    before = q.copy()
    args = (
        dict(state=0, action=1, reward=1.0, next_state=2, terminated=False, alpha=0.5, gamma=0.9)
        | kwargs
    )
    with pytest.raises(error, match=fragment):
        q_update(q, **args)
    np.testing.assert_array_equal(q, before)  # nothing was written


def test_td_update_refuses_an_integer_table_and_bad_indices():
    with pytest.raises(
        TypeError,
        match=r"^q has dtype int64; it must be a float table \(an integer table would round "
        r"every update away\)$",
    ):
        td_update(np.zeros((3, 2), np.int64), 0, 0, target=0.4, alpha=0.5)
    with pytest.raises(ValueError, match="state=-1"):
        td_update(np.zeros((3, 2)), -1, 0, target=1.0, alpha=0.5)
    with pytest.raises(ValueError, match=r"state=array\(\[0, 5\]\) is outside"):
        td_update(np.zeros((3, 4, 2)), np.array([0, 5]), 0, target=1.0, alpha=0.5)


def test_sarsa_refuses_a_next_action_outside_the_actions_and_bad_epsilon():
    with pytest.raises(ValueError, match=r"next_action=-1 must be an integer in \[0, 2\)"):
        sarsa_target(1.0, np.array([1.0, 2.0]), -1, False, 0.9)
    with pytest.raises(ValueError, match=r"next_action must hold integers in \[0, 2\)"):
        sarsa_target(np.ones(2), np.ones((2, 2)), np.array([0, 2]), np.zeros(2), 0.9)
    with pytest.raises(ValueError, match=r"epsilon=1.5 must be in \[0, 1\]"):
        expected_sarsa_target(1.0, np.array([1.0, 2.0]), False, 0.9, 1.5)


def test_expected_sarsa_keeps_float32_q_values_float32():
    # pi = [0.1, 0.9] on [2, 5]: 1 + 0.9 * (0.1 * 2 + 0.9 * 5) = 5.23, as in float64.
    next_q = np.array([[2.0, 5.0], [1.0, 1.0]], np.float32)
    pi = epsilon_greedy_probs(next_q, 0.2)
    assert pi.dtype == np.float32, pi.dtype
    np.testing.assert_allclose(pi, [[0.1, 0.9], [0.5, 0.5]], rtol=1e-6)
    y = expected_sarsa_target(np.float32([1.0, 0.0]), next_q, np.float32([0, 1]), 0.9, 0.2)
    assert y.dtype == np.float32, y.dtype
    np.testing.assert_allclose(y, [5.23, 0.0], rtol=1e-6)


# -- multi-step targets ------------------------------------------------------------------


# --- categorical_projection (Bellemare et al. 2017, Algorithm 1) -------------------------


def projection_by_algorithm_1(reward, next_probs, terminated, gamma, support):
    """Algorithm 1 written as the paper's loop over atoms, one row at a time, in Python
    floats, with the ``l == u`` case as its own branch (all the mass to that point)."""
    v_min, v_max, k = float(support[0]), float(support[-1]), len(support)
    dz = (v_max - v_min) / (k - 1)
    gammas = np.broadcast_to(gamma, np.shape(reward))
    out = np.zeros((len(reward), k))
    for row in range(len(reward)):
        for j in range(k):
            g = 0.0 if terminated[row] else float(gammas[row])
            tz = min(max(float(reward[row]) + g * float(support[j]), v_min), v_max)
            b = (tz - v_min) / dz
            lo, up = math.floor(b), math.ceil(b)
            p = float(next_probs[row, j])
            if lo == up:
                out[row, lo] += p
            else:
                out[row, lo] += p * (up - b)
                out[row, up] += p * (b - lo)
    return out


def projection_by_triangles(reward, next_probs, terminated, gamma, support):
    """The same projection as a kernel (Rowland et al. 2018): atom z_i receives
    ``p_j * max(0, 1 - |Tz_j - z_i| / dz)`` from every atom j; no floor, no ceil."""
    dz = support[1] - support[0]
    g = np.broadcast_to(gamma, np.shape(reward)) * (1 - np.asarray(terminated, float))
    tz = np.clip(reward[:, None] + g[:, None] * support, support[0], support[-1])  # (B, K)
    kernel = np.clip(1 - np.abs(tz[:, :, None] - support[None, None, :]) / dz, 0, 1)
    return np.einsum("bj,bji->bi", next_probs, kernel)


def random_case(rng, rows=64, k=11, v=(-10.0, 10.0)):
    support = np.linspace(*v, k)
    probs = rng.dirichlet(np.ones(k), size=rows)
    reward = rng.uniform(-15, 15, rows)  # some beyond v_min and v_max
    terminated = rng.random(rows) < 0.25
    gamma = rng.uniform(0.5, 1.0, rows)
    return reward, probs, terminated, gamma, support


def test_projection_matches_the_loop_of_algorithm_1_and_the_triangle_kernel_on_random_rows():
    rng = np.random.default_rng(0)
    for seed_case in range(5):
        case = random_case(rng, k=[2, 5, 11, 51, 51][seed_case])
        mine = categorical_projection(*case)
        for name, ref in [
            ("algorithm 1", projection_by_algorithm_1(*case)),
            ("triangles", projection_by_triangles(*case)),
        ]:
            err = np.abs(mine - ref).max()
            assert err < 1e-12, f"case {seed_case}: mine vs {name}: max difference {err:.2e}"


def test_atoms_landing_exactly_on_support_points_keep_their_mass():
    # gamma = 1 and a reward of one whole atom spacing: every Tz_j = z_j + 1 is a support
    # point (b_j whole, l == u). Hand-worked: the mass shifts up one atom and the top two
    # atoms' mass piles on z_4 = 2 (Tz_4 = 3 is clipped to v_max).
    support = np.linspace(-2.0, 2.0, 5)
    probs = np.array([[0.1, 0.2, 0.3, 0.25, 0.15]])
    m = categorical_projection(np.array([1.0]), probs, np.array([False]), 1.0, support)
    np.testing.assert_allclose(m, [[0.0, 0.1, 0.2, 0.3, 0.4]], atol=1e-15)
    ref = projection_by_algorithm_1(np.array([1.0]), probs, np.array([False]), 1.0, support)
    np.testing.assert_allclose(m, ref, atol=1e-15)
    # the paper's u = ceil(b) without the branch would have lost every atom's mass here
    b = (np.clip(1.0 + support, -2, 2) + 2.0) / 1.0
    kept_by_ceil = probs[0] * ((np.ceil(b) - b) + (b - np.floor(b)))
    assert kept_by_ceil.sum() == 0.0 and m.sum() == pytest.approx(1.0, abs=1e-15)


def test_rewards_beyond_v_max_or_v_min_put_all_mass_on_the_edge_atom():
    support = np.linspace(0.0, 10.0, 11)
    probs = np.full((2, 11), 1 / 11)
    m = categorical_projection(
        np.array([50.0, -50.0]), probs, np.array([False, True]), 0.9, support
    )
    np.testing.assert_allclose(m[0], np.eye(11)[10], atol=1e-15)  # all above v_max
    np.testing.assert_allclose(m[1], np.eye(11)[0], atol=1e-15)  # terminal, below v_min


def test_a_terminal_row_is_the_reward_alone_split_between_its_two_neighbours():
    # terminated: Z(s') is ignored, every atom goes to Tz_j = r = 1.3 (between z_1 = 1 and
    # z_2 = 2): 0.7 to z_1, 0.3 to z_2 by hand, whatever next_probs says.
    support = np.linspace(0.0, 4.0, 5)
    for probs in (np.eye(5)[[0]], np.eye(5)[[4]], np.full((1, 5), 0.2)):
        m = categorical_projection(np.array([1.3]), probs, np.array([True]), 0.99, support)
        np.testing.assert_allclose(m, [[0.0, 0.7, 0.3, 0.0, 0.0]], atol=1e-12)


def test_projected_mass_is_one_to_1e_6_in_float32_and_the_mean_is_kept_without_clipping():
    rng = np.random.default_rng(1)
    reward, probs, terminated, gamma, support = random_case(rng, rows=256, k=51)
    m = categorical_projection(
        reward.astype(np.float32),
        probs.astype(np.float32),
        terminated,
        gamma.astype(np.float32),
        support.astype(np.float32),
    )
    assert m.dtype == np.float32 and np.abs(m.sum(axis=1) - 1).max() < 1e-6
    # rewards small enough that no Tz_j is clipped: the split keeps the mean, E[m] = E[Tz]
    reward = rng.uniform(-1, 1, 256)
    gamma = 0.5
    m = categorical_projection(reward, probs, terminated, gamma, support)
    expected = reward + gamma * (1 - terminated) * (probs @ support)
    np.testing.assert_allclose(m @ support, expected, atol=1e-12)


def test_per_sample_gamma_is_each_row_with_its_own_scalar_gamma():
    rng = np.random.default_rng(2)
    reward, probs, terminated, gamma, support = random_case(rng, rows=8)
    together = categorical_projection(reward, probs, terminated, gamma, support)
    for i in range(8):
        alone = categorical_projection(
            reward[i : i + 1], probs[i : i + 1], terminated[i : i + 1], float(gamma[i]), support
        )
        np.testing.assert_allclose(together[i], alone[0], atol=1e-15)


@pytest.mark.parametrize(
    "change, fragment",
    [
        (dict(support=np.array([1.0])), r"support \(1,\) must hold K >= 2 atoms"),
        (dict(support=np.array([0.0, 1.0, 3.0])), "support must be evenly spaced"),
        (dict(support=np.array([2.0, 1.0, 0.0])), "support must be evenly spaced"),
        (dict(reward=np.zeros((2, 1))), r"reward \(2, 1\), terminated \(2,\)"),
        (dict(gamma=np.ones(3)), r"gamma \(3,\) must each be shaped \(2,\)"),
        (dict(gamma=1.5), "gamma=1.5 must be in"),
    ],
)
def test_projection_refuses_a_bad_support_shape_or_gamma(change, fragment):
    args = dict(
        reward=np.zeros(2),
        next_probs=np.full((2, 3), 1 / 3),
        terminated=np.zeros(2, bool),
        gamma=0.9,
        support=np.linspace(0, 1, 3),
    )
    with pytest.raises(ValueError, match=fragment):
        categorical_projection(**(args | change))


def test_projection_of_integer_probabilities_is_float64_and_gamma_0_projects_the_reward():
    support = np.array([0.0, 1.0, 2.0])
    # one-hot int probabilities at z_1, r = 0.25, gamma 0.5: Tz_1 = 0.75, split 1/4 and 3/4
    m = categorical_projection(np.array([0.25]), np.array([[0, 1, 0]]), np.array([False]),
                               0.5, support)  # fmt: skip
    assert m.dtype == np.float64 and m.tolist() == [[0.25, 0.75, 0.0]]
    # gamma = 0 (an int, like the plain number a user types): every atom lands on r = 1.5
    m = categorical_projection(np.array([1.5]), np.full((1, 3), 1 / 3), np.array([False]),
                               0, support)  # fmt: skip
    np.testing.assert_allclose(m, [[0.0, 0.5, 0.5]], rtol=1e-12)


def test_a_float32_support_of_many_atoms_counts_as_evenly_spaced():
    # np.linspace(-100, 100, 2001) in float32: its steps of 0.1 differ by up to 7.6e-5
    # relative (float32 rounding), inside the check's 1e-4
    support = np.linspace(-100, 100, 2001).astype(np.float32)
    probs = np.zeros((1, 2001), np.float32)
    probs[0, 1000] = 1.0  # all mass on z = 0
    m = categorical_projection(np.array([0.05]), probs, np.array([True]), 0.9, support)
    np.testing.assert_allclose(m[0, 1000:1002], [0.5, 0.5], atol=1e-3)  # halfway to 0.1


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(support=np.array([1.0]), next_probs=np.ones((2, 1))),
         r"support \(1,\) must hold K >= 2 atoms and next_probs \(2, 1\) be \(B, K\)"),
        (dict(support=np.zeros((3, 1))),
         r"support \(3, 1\) must hold K >= 2 atoms and next_probs \(2, 3\) be \(B, K\)"),
        (dict(next_probs=np.full((2, 4), 0.25)),
         r"support \(3,\) must hold K >= 2 atoms and next_probs \(2, 4\) be \(B, K\)"),
        (dict(next_probs=np.full((2, 3, 1), 1 / 3)),
         r"support \(3,\) must hold K >= 2 atoms and next_probs \(2, 3, 1\) be \(B, K\)"),
        (dict(support=np.ones(3)),
         r"support must be evenly spaced and increasing \(np.linspace\(v_min, v_max, K\)\); "
         "got steps from 0.0 to 0.0"),
        (dict(support=np.array([0.0, 1e-9, 3e-9])),  # tiny steps are judged relatively
         r"support must be evenly spaced and increasing .*; got steps from 1e-09 to 1\.9+7?e-09"),
    ],
)  # fmt: skip
def test_projection_refuses_a_support_or_next_probs_of_the_wrong_shape_in_one_sentence(
    change, message
):
    args = dict(reward=np.zeros(2), next_probs=np.full((2, 3), 1 / 3),
                terminated=np.zeros(2, bool), gamma=0.9, support=np.linspace(0, 1, 3))  # fmt: skip
    with pytest.raises(ValueError, match=f"^{message}$"):
        categorical_projection(**(args | change))


@pytest.mark.parametrize(
    "support, even",
    [
        # steps of 10000 and 10001: 1 apart, exactly 1e-4 of the first step: still even
        (np.array([0.0, 10_000.0, 20_001.0]), True),
        # the last step 1.00005 beyond the first: over 1e-4 of the first, though within
        # 1e-4 of itself (the tolerance is the first step's)
        (np.array([0.0, 10_000.0, 20_001.00005]), False),
        (np.array([0.0, 1.0, 2.0005, 3.0005]), False),  # a step 5e-4 longer
        (np.array([0.0, 1.0, 1.9995, 2.9995]), False),  # a step 5e-4 shorter
        (np.array([0.0, 1.0, 2.00009, 3.00009]), True),  # 9e-5: float rounding's kind
        (np.array([-np.inf, 0.0, 1.0]), False),  # an infinite end: no atom's value
        (np.array([0.0, 1.0, np.inf]), False),
        (np.array([-np.inf, 0.0, np.inf]), False),  # steps inf and inf: "equal" to allclose
    ],
)
def test_a_support_is_even_when_every_step_is_within_1e_4_of_the_first_and_all_finite(
    support, even
):
    k = len(support)
    args = dict(reward=np.zeros(1), next_probs=np.full((1, k), 1 / k),
                terminated=np.ones(1, bool), gamma=0.9, support=support)  # fmt: skip
    if even:
        m = categorical_projection(**args)  # terminal, r = 0: all mass on the atom at 0
        assert m[0, 0] == pytest.approx(1.0)
    else:
        with pytest.raises(ValueError, match="support must be evenly spaced and increasing"):
            categorical_projection(**args)


def test_epsilon_greedy_probs_of_integer_q_values_are_float_probabilities():
    # 0.3 / 3 = 0.1 to each action; the two tied maxima share 1 - 0.3 = 0.7
    pi = epsilon_greedy_probs(np.array([1, 3, 3]), 0.3)
    assert pi.dtype == np.float64
    np.testing.assert_allclose(pi, [0.1, 0.45, 0.45], rtol=1e-12)


def test_expected_sarsa_on_float32_q_values_stays_float32_whatever_terminated_is():
    # boolean flags must not promote a float32 batch to float64; values worked by hand:
    # pi = [0.1, 0.9] on [2, 5] -> 4.7; row 0: 1 + 0.9 * 4.7 = 5.23, row 1 terminal: 1
    next_q = np.array([[2.0, 5.0], [2.0, 5.0]], np.float32)
    for terminated in (np.array([False, True]), [0, 1], np.array([0.0, 1.0], np.float32)):
        y = expected_sarsa_target(np.ones(2, np.float32), next_q, terminated, 0.9, 0.2)
        assert y.dtype == np.float32, terminated
        np.testing.assert_allclose(y, [5.23, 1.0], rtol=1e-6)
