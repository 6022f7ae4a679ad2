"""Checks for the tabular exercises: the Bellman target, the Q-learning step, value
iteration, epsilon-greedy and binning. References are worked by hand in the comments."""

import gymnasium as gym
import numpy as np

from qlearn.envs import RobotArmEnv
from qlearn.exercises import expect_close

BOOTSTRAP_HINT = "a terminated s' has no future: multiply the bootstrap by (1 - terminated)"


def td_target_hand_worked(td_target):
    """r + gamma * max_a' Q(s', a') on a scalar and on a batch"""
    expect_close(
        td_target(-1.0, np.array([1.0, 3.0, 2.0]), False, 0.9),
        1.7,
        "td_target(-1, [1, 3, 2], False, 0.9)",
        "-1 + 0.9 * max(1, 3, 2)",
    )
    expect_close(
        td_target(
            np.array([1.0, 0.0]),
            np.array([[0.5, 1.5], [4.0, -1.0]]),
            np.array([False, False]),
            0.5,
        ),
        [1.75, 2.0],
        "a batch of two transitions",
        "one target per row: max over the last axis",
    )


def td_target_does_not_bootstrap_terminal(td_target):
    """a terminated transition's target is just r"""
    expect_close(
        td_target(3.0, np.array([1e6, 2e6]), True, 0.99),
        3.0,
        "td_target(3, [1e6, 2e6], terminated=True, 0.99)",
        BOOTSTRAP_HINT,
    )
    expect_close(
        td_target(
            np.array([1.0, -2.0]), np.array([[0.5, 1.5], [10.0, 20.0]]), np.array([0, 1]), 0.5
        ),
        [1.75, -2.0],
        "a batch whose second row is terminated",
        BOOTSTRAP_HINT,
    )


def td_target_truncated_bootstraps(td_target):
    """terminated=False (e.g. a time limit) still bootstraps"""
    expect_close(
        td_target(1.0, np.array([2.0, 5.0]), False, 0.9),
        5.5,
        "td_target(1, [2, 5], terminated=False, 0.9)",
        "1 + 0.9 * 5",
    )


def double_td_target_online_chooses_target_values(double_td_target):
    """the online net picks a', the target net values it"""
    online = np.array([[1.0, 0.0], [0.0, 1.0]])  # picks action 0, then action 1
    target = np.array([[3.0, 7.0], [8.0, -2.0]])
    expect_close(
        double_td_target(np.array([1.0, 1.0]), online, target, np.array([0, 0]), 0.5),
        [1.0 + 0.5 * 3.0, 1.0 + 0.5 * -2.0],
        "double_td_target on two rows",
        "a' = argmax of next_q_online, valued by next_q_target[a'] (not its max)",
    )
    expect_close(
        double_td_target(2.0, online[0], target[0], True, 0.5),
        2.0,
        "a terminated transition",
        BOOTSTRAP_HINT,
    )


def q_update_hand_worked(q_update):
    """Q(s, a) += alpha * (y - Q(s, a)) in place, returning the TD error"""
    q = np.zeros((3, 2))
    q[1] = [4.0, 2.0]
    td_error = q_update(q, 0, 1, reward=1.0, next_state=1, terminated=False, alpha=0.5, gamma=0.9)
    expect_close(
        td_error,
        4.6,
        "the returned TD error",
        "y - Q(s, a) = 1 + 0.9 * 4 - 0, measured before the update",
    )
    expect_close(
        q,
        [[0.0, 2.3], [4.0, 2.0], [0.0, 0.0]],
        "the table after the update",
        "only Q(0, 1) moves, by alpha * td_error = 0.5 * 4.6",
    )
    q = np.zeros((2, 2, 2))  # a grid: states are (x, y) tuples
    q[1, 1] = [6.0, 1.0]
    q_update(q, (0, 1), 0, reward=-1.0, next_state=(1, 1), terminated=True, alpha=0.5, gamma=0.9)
    expect_close(
        q[0, 1], [-0.5, 0.0], "Q((0, 1), .) after a terminated step on a grid", BOOTSTRAP_HINT
    )


class Corridor:
    """States 0..3 in a line, actions 0 left / 1 right (walls at the ends). Every step
    that lands on state 3 earns 1 and terminates, also a step from state 3 itself."""

    def __init__(self):
        self.unwrapped = self

    def model(self):
        nxt = np.array([[max(s - 1, 0), min(s + 1, 3)] for s in range(4)])  # (4, 2)
        return nxt[..., None], (nxt == 3).astype(float), nxt == 3


def value_iteration_hand_worked(value_iteration):
    """Q* of a 4-state corridor, worked by hand, and the Bellman optimality equation on
    RobotArm"""
    g = 0.9
    # Right from 2 earns 1: Q*(2, R) = 1; then Q*(1, R) = g, Q*(0, R) = g^2; going left
    # loses a step: Q*(0, L) = g * V*(0) = g^3, Q*(1, L) = g^3, Q*(2, L) = g * V*(1) = g^2,
    # Q*(3, L) = g * V*(2) = g; Q*(3, R) bumps the wall, lands on 3 and ends: 1.
    reference = [[g**3, g**2], [g**3, g], [g**2, 1.0], [g, 1.0]]
    expect_close(
        value_iteration(Corridor(), gamma=g),
        reference,
        "Q* of the corridor (rows: states 0-3, columns: left, right)",
        BOOTSTRAP_HINT + " (state 3's row would grow to 1 / (1 - gamma))",
        rtol=1e-6,
    )
    env = RobotArmEnv(width=4, height=3, target=(3, 1))
    q = value_iteration(env, gamma=0.8)
    next_state, reward, terminated = env.model()
    backup = reward + 0.8 * ~terminated * q[tuple(np.moveaxis(next_state, -1, 0))].max(-1)
    expect_close(
        q,
        backup,
        "RobotArm 4x3: Q vs r + gamma (1 - terminated) max Q(next)",
        "iterate until the largest change is tiny",
        rtol=1e-6,
        atol=1e-6,
    )


def greedy_action_breaks_ties_at_random(greedy_action):
    """argmax, with ties drawn uniformly with rng"""
    rng = np.random.default_rng(0)
    mine = greedy_action(np.array([1.0, 3.0, 2.0]), rng)
    assert mine == 1, f"greedy_action([1, 3, 2]): mine {mine} vs reference 1"
    picks = np.array([greedy_action(np.array([0.0, 5.0, 5.0, 1.0]), rng) for _ in range(2000)])
    counts = np.bincount(picks, minlength=4)
    assert counts[0] == counts[3] == 0 and min(counts[1:3]) > 850, (
        f"greedy_action([0, 5, 5, 1]) 2000 times chose actions 0-3 {counts.tolist()} times; "
        "reference: only actions 1 and 2, about 1000 each (break ties with rng.choice, "
        "np.argmax always takes the first)"
    )


def epsilon_greedy_explores_at_rate_epsilon(epsilon_greedy):
    """epsilon = 0 is greedy; otherwise P(greedy) = 1 - epsilon + epsilon / n_actions"""
    rng = np.random.default_rng(1)
    q_s = np.array([0.0, 1.0, 0.0, 0.0])
    picks = [epsilon_greedy(q_s, 0.0, rng) for _ in range(200)]
    assert set(picks) == {1}, f"epsilon=0 chose {sorted(set(picks))}; reference: always 1"
    n = 4000
    for epsilon in (0.3, 1.0):
        counts = (
            np.bincount([epsilon_greedy(q_s, epsilon, rng) for _ in range(n)], minlength=4) / n
        )
        p = np.full(4, epsilon / 4)
        p[1] += 1 - epsilon
        tol = 4 * np.sqrt(p * (1 - p) / n) + 1e-3
        assert np.all(np.abs(counts - p) <= tol), (
            f"epsilon={epsilon}: action frequencies mine {np.round(counts, 3).tolist()} vs "
            f"reference {p.tolist()} (explore uniformly over ALL actions, the greedy one "
            "included)"
        )


def discretize_matches_floor_and_clip(DiscretizeObservation):
    """index = floor((obs - low) / (high - low) * bins), clipped into [0, bins - 1]"""
    low, high, bins = (
        np.array([-2.4, -3.0, -0.21, -2.0]),
        np.array([2.4, 3.0, 0.21, 2.0]),
        np.array([3, 1, 6, 4]),
    )
    env = DiscretizeObservation(gym.make("CartPole-v1"), bins=bins, low=low, high=high)
    rng = np.random.default_rng(0)
    cases = np.concatenate([rng.uniform(low, high, (50, 4)), [low, high, 3 * low, 3 * high]])
    for obs in cases:
        mine = np.asarray(env.observation(obs))
        reference = [
            0
            if n == 1
            else min(
                max(int(np.searchsorted(np.linspace(lo, hi, n + 1)[1:-1], v, side="right")), 0),
                n - 1,
            )
            for v, lo, hi, n in zip(obs, low, high, bins)
        ]
        expect_close(
            mine,
            reference,
            f"bins {bins.tolist()} of obs {np.round(obs, 3).tolist()}",
            "floor, not round; then clip into [0, bins - 1], so values outside "
            "[low, high] go into the edge bins (clip) and a 1-bin dimension is 0",
        )
        assert np.issubdtype(mine.dtype, np.integer), f"the bins are {mine.dtype}, not integers"


def sarsa_target_hand_worked(sarsa_target):
    """r + gamma * Q(s', a') with a' the action actually taken next; no bootstrap past a
    terminal state"""
    next_q = np.array([-5.0, -2.0, -2.0, -9.0])
    expect_close(
        sarsa_target(-1.0, next_q, 3, False, 1.0),
        -10.0,
        "sarsa_target(-1, [-5, -2, -2, -9], next_action=3, False, 1)",
        "-1 + Q(s', 3) = -1 - 9: the action actually taken, not the max",
    )
    expect_close(
        sarsa_target(-1.0, next_q, 3, True, 1.0), -1.0, "the same, terminated", BOOTSTRAP_HINT
    )
    expect_close(
        sarsa_target(
            np.array([0.0, 1.0]),
            np.array([[1.0, 2.0], [3.0, 4.0]]),
            np.array([1, 0]),
            np.array([False, True]),
            0.5,
        ),
        [1.0, 1.0],
        "a batch: actions [1, 0], the second row terminated",
        "row 0: 0 + 0.5 * Q(s', 1) = 0.5 * 2; row 1: just r",
    )


def expected_sarsa_target_hand_worked(expected_sarsa_target, epsilon_greedy_probs):
    """pi epsilon-greedy with ties split evenly; r + gamma * sum_a pi(a|s') Q(s', a)"""
    next_q = np.array([-5.0, -2.0, -2.0, -9.0])
    expect_close(
        epsilon_greedy_probs(next_q, 0.1),
        [0.025, 0.475, 0.475, 0.025],
        "epsilon_greedy_probs([-5, -2, -2, -9], 0.1)",
        "0.1 / 4 to every action, and 1 - 0.1 split evenly between the two tied maxima",
    )
    # -1 + (0.025 * -5 + 0.475 * -2 + 0.475 * -2 + 0.025 * -9) = -1 - 2.25
    expect_close(
        expected_sarsa_target(-1.0, next_q, False, 1.0, 0.1),
        -3.25,
        "expected_sarsa_target(-1, [-5, -2, -2, -9], False, 1, epsilon=0.1)",
        "the expectation of Q(s', .) under the epsilon-greedy pi",
    )
    expect_close(
        expected_sarsa_target(-1.0, next_q, True, 1.0, 0.1),
        -1.0,
        "the same, terminated",
        BOOTSTRAP_HINT,
    )


def policy_evaluation_hand_worked(policy_evaluation):
    """V^pi and Q^pi of 'always right' on the 4-state corridor, worked by hand"""
    g = 0.9
    # Right from 2 lands on 3: V(2) = 1, then V(1) = g, V(0) = g^2; from 3 right ends: 1.
    # Q(s, left) = 0 + g V(left of s): Q(0, L) = g V(0) = g^3, Q(1, L) = g^3, Q(2, L) = g^2,
    # Q(3, L) = g V(2) = g.
    v, q = policy_evaluation(Corridor(), np.array([1, 1, 1, 1]), g)
    expect_close(
        v,
        [g**2, g, 1.0, 1.0],
        "V of 'always right' (gamma 0.9)",
        "V(s) = r + gamma V(next) under the policy: solve (I - gamma P_pi) V = r_pi",
    )
    expect_close(
        q,
        [[g**3, g**2], [g**3, g], [g**2, 1.0], [g, 1.0]],
        "Q of 'always right' (rows: states 0-3; columns: left, right)",
        "Q(s, a) = r(s, a) + gamma V(next(s, a))",
    )


CHECKS = {
    "sarsa_target": [sarsa_target_hand_worked],
    "expected_sarsa_target": [expected_sarsa_target_hand_worked],
    "policy_evaluation": [policy_evaluation_hand_worked],
    "td_target": [
        td_target_hand_worked,
        td_target_does_not_bootstrap_terminal,
        td_target_truncated_bootstraps,
    ],
    "double_td_target": [double_td_target_online_chooses_target_values],
    "q_update": [q_update_hand_worked],
    "value_iteration": [value_iteration_hand_worked],
    "epsilon_greedy": [
        greedy_action_breaks_ties_at_random,
        epsilon_greedy_explores_at_rate_epsilon,
    ],
    "discretize": [discretize_matches_floor_and_clip],
}
