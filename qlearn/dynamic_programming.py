"""Dynamic programming (Sutton & Barto 2018, chapter 4): the exact answers learning is
held to, computed from the env's model instead of from samples.

>>> from qlearn.envs import RobotArmEnv
>>> env = RobotArmEnv(width=3, height=1, target=(2, 0))
>>> q_star = value_iteration(env, gamma=0.9)
>>> q_star[1, 0].round(3)    # at x=1: up, right, down, left
array([-1. ,  0. , -1. , -2.9])

Up and down bump the wall: -1 now, then V*(1) = 0. Left: -2 now, then V*(0) = -1 + 0.9 * 0.
"""

import numpy as np

from qlearn.bellman import td_target


def value_iteration(env, gamma, tol=1e-10, max_iterations=100_000):
    """Exact Q* of a deterministic model-exposing env (``env.unwrapped.model()`` returning
    ``next_state, reward, terminated``; see :meth:`RobotArmEnv.model`), by iterating

        Q(s, a) <- reward(s, a) + gamma * (1 - terminated(s, a)) * max_a' Q(next(s, a), a')

    until the largest change is below ``tol``. Returns an array shaped like the Q-table.
    """
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma={gamma!r} must be in [0, 1]")
    next_state, reward, terminated = env.unwrapped.model()
    next_index = tuple(np.moveaxis(next_state, -1, 0))        # one index array per state axis
    q = np.zeros(reward.shape)
    for _ in range(max_iterations):
        q_new = td_target(reward, q[next_index], terminated, gamma)   # (*S, A)
        if np.max(np.abs(q_new - q)) < tol:
            return q_new
        q = q_new
    raise RuntimeError(f"value iteration did not converge to tol={tol} in "
                       f"{max_iterations} sweeps (gamma={gamma}); try gamma < 1")
