"""Checks for the multi-step exercises: the n-step return and one SARSA(lambda) step with
its eligibility traces. References are worked by hand in the comments."""

import numpy as np

from qlearn.teaching.exercises import expect_close

BOOTSTRAP_HINT = "a terminated S_{t+m} has no future: multiply the bootstrap by (1 - terminated)"


def n_step_return_hand_worked(n_step_return):
    """sum_k gamma^k R_{t+k+1} + gamma^m V(S_{t+m}), the rewards discounted from k = 0"""
    # 1 + 0.9 * -2 + 0.81 * 3 + 0.729 * 10 = 1 - 1.8 + 2.43 + 7.29
    expect_close(
        n_step_return([1.0, -2.0, 3.0], 10.0, False, 0.9),
        8.92,
        "n_step_return([1, -2, 3], bootstrap=10, terminated=False, gamma=0.9)",
        "the first reward is not discounted (gamma^0), the bootstrap gets gamma^m, m = 3",
    )


def n_step_return_at_episode_ends(n_step_return):
    """a termination stops the bootstrap; a truncation keeps it, with gamma^m for the m
    rewards actually seen"""
    expect_close(
        n_step_return([1.0, -2.0], 1e6, True, 0.9),
        -0.8,
        "two rewards, then a terminal state",
        BOOTSTRAP_HINT,
    )
    # a time limit after 2 steps: 1 - 1.8 + 0.81 * 5
    expect_close(
        n_step_return([1.0, -2.0], 5.0, False, 0.9),
        3.25,
        "two rewards, then a time limit (terminated=False)",
        "gamma^m with m the number of rewards given (2 here), not n",
    )


def backward_step_hand_worked(backward_step):
    """mark the trace, move every entry by alpha * td_error * z, then decay z"""
    q, z = np.zeros(3), np.array([0.5, 0.0, 0.25])
    backward_step(q, z, 1, 2.0, 0.1, 0.9, "accumulating")
    expect_close(
        q,
        [0.1, 0.2, 0.05],
        "Q after td_error = 2, alpha = 0.1, z = [0.5, 0 -> 1, 0.25]",
        "update Q with the marked trace, then decay: Q += alpha * td_error * z, z *= decay",
    )
    expect_close(z, [0.45, 0.9, 0.225], "z after the step", "z *= decay (gamma * lam) after Q")
    # revisit entry 0 after a decay by 0.5: accumulating 0.5 + 1, replacing 1, dutch
    # (1 - alpha) * 0.5 + 1 with alpha = 0.25
    for trace, value in (("accumulating", 1.5), ("replacing", 1.0), ("dutch", 1.375)):
        q, z = np.zeros(2), np.array([0.5, 0.0])
        backward_step(q, z, 0, 0.0, 0.25, 1.0, trace)
        expect_close(
            z[0],
            value,
            f"a {trace} trace of 0.5 on a revisit",
            "accumulating: z += 1; replacing: z = 1; dutch: z = (1 - alpha) z + 1",
        )


def sarsa_lambda_update_hand_worked(sarsa_lambda_update):
    """SARSA's TD error, spread back along the traces; cleared at the episode's end"""
    # chain 0 -> 1 -> 2 (terminal), one action, alpha = 0.5, gamma = 1, lam = 0.5
    q, z = np.zeros((3, 1)), np.zeros((3, 1))
    sarsa_lambda_update(q, z, 0, 0, 0.0, 1, 0, False, False, 0.5, 1.0, 0.5)
    expect_close(z[:, 0], [0.5, 0.0, 0.0], "z after the first step", "z *= gamma * lam")
    td_error = sarsa_lambda_update(q, z, 1, 0, 1.0, 2, 0, True, False, 0.5, 1.0, 0.5)
    expect_close(td_error, 1.0, "the second TD error", BOOTSTRAP_HINT)
    expect_close(
        q[:, 0],
        [0.25, 0.5, 0.0],
        "Q after the episode",
        "every entry moves by alpha * td_error * z: state 0 by 0.5 * 1 * 0.5",
    )
    expect_close(z, np.zeros((3, 1)), "z after a terminated step", "clear the traces (z = 0)")
    # Q(S', A') of the next action, not the max nor an entry of S: Q = [[1, 3], [4, 2]],
    # 0 -> 1, a' = 1: 1 + 0.9 * 2 - 1 = 1.8 (the max: 3.6; Q(S, A): 0.9; Q(S, A'): 2.7)
    q, z = np.array([[1.0, 3.0], [4.0, 2.0]]), np.zeros((2, 2))
    td_error = sarsa_lambda_update(q, z, 0, 0, 1.0, 1, 1, False, False, 0.5, 0.9, 0.5)
    expect_close(
        td_error,
        1.8,
        "TD error with a' = 1",
        "SARSA bootstraps from Q(S', A') of the next action taken",
    )
    # a time limit still bootstraps: Q(0, 0) is 1 + 0.5 * 1.8 = 1.9 now, 0 + 0.9 * 2 - 1.9
    td_error = sarsa_lambda_update(q, z, 0, 0, 0.0, 1, 1, False, True, 0.5, 0.9, 0.5)
    expect_close(
        td_error,
        -0.1,
        "TD error of a truncated step",
        "a time limit keeps the bootstrap: only terminated zeroes gamma Q(S', A')",
    )
    expect_close(z, np.zeros((2, 2)), "z after a truncated step", "clear the traces (z = 0)")


CHECKS = {
    "n_step_return": [n_step_return_hand_worked, n_step_return_at_episode_ends],
    "sarsa_lambda": [backward_step_hand_worked, sarsa_lambda_update_hand_worked],
}
