"""qlearn/bellman.py against hand-worked numbers and the properties the update must have."""

import numpy as np
import pytest

from qlearn.bellman import double_td_target, q_update, td_target
from qlearn.envs import RobotArmEnv
from qlearn.dynamic_programming import value_iteration


def test_td_target_hand_worked_scalar():
    # r + gamma * max(next_q) = -1 + 0.9 * 3 = 1.7
    assert td_target(-1.0, np.array([1.0, 3.0, 2.0]), False, 0.9) == pytest.approx(1.7)


def test_td_target_hand_worked_batch():
    reward = np.array([1.0, 0.0, -2.0])
    next_q = np.array([[0.5, 1.5], [4.0, -1.0], [10.0, 20.0]])
    terminated = np.array([False, False, True])
    expected = np.array([1.0 + 0.5 * 1.5, 0.0 + 0.5 * 4.0, -2.0])   # worked by hand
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


def test_double_td_target_equals_td_target_when_networks_agree():
    rng = np.random.default_rng(0)
    next_q = rng.normal(size=(16, 3))
    reward, terminated = rng.normal(size=16), rng.random(16) < 0.3
    np.testing.assert_allclose(double_td_target(reward, next_q, next_q, terminated, 0.9),
                               td_target(reward, next_q, terminated, 0.9))
    # Same argmax but different values: still the target net's value at that argmax.
    online = next_q * 2.0 + 1.0
    np.testing.assert_allclose(double_td_target(reward, online, next_q, terminated, 0.9),
                               td_target(reward, next_q, terminated, 0.9))


def test_double_td_target_uses_online_argmax_and_target_value():
    online = np.array([[1.0, 0.0], [0.0, 1.0]])      # chooses action 0, then action 1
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
    td_error = q_update(q, (0, 1), 2, reward=-1.0, next_state=(1, 1), terminated=False,
                        alpha=0.25, gamma=0.5)
    # target = -1 + 0.5 * 4 = 1; td_error = 1 - 1 = 0  -> nothing moves
    assert td_error == pytest.approx(0.0)
    td_error = q_update(q, (0, 0), 0, reward=2.0, next_state=(1, 1), terminated=False,
                        alpha=0.25, gamma=0.5)
    assert td_error == pytest.approx(4.0)               # 2 + 0.5 * 4 - 0
    assert q[0, 0, 0] == pytest.approx(1.0)             # 0 + 0.25 * 4


def test_q_update_alpha_zero_changes_nothing():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(5, 2))
    before = q.copy()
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
        td_error = q_update(q, (x, y), a, reward[x, y, a], tuple(next_state[x, y, a]),
                            terminated[x, y, a], alpha=1.0, gamma=0.9)
        assert abs(td_error) < 1e-8, f"TD error {td_error} at Q*({x},{y},{a})"
    np.testing.assert_allclose(q, q_star, atol=1e-8)
