"""The Bellman update: the one formula every learner in qlearn is built on.

Q-learning (Watkins 1989; Sutton & Barto 2018, section 6.5) moves Q(s, a) toward the
*TD target*

    y = r + gamma * (1 - terminated) * max_a' Q(s', a')

Double Q-learning (van Hasselt et al. 2016) picks a' with one estimate and values it with
another, which removes the upward bias of the max:

    y = r + gamma * (1 - terminated) * Q_target(s', argmax_a' Q_online(s', a'))

``terminated`` is required everywhere and means "the MDP ended here" (the pole fell, the
arm reached the target). A *truncated* episode (a time limit) also ends, but the state after
it still has a future, so its target **does** bootstrap: pass ``terminated=False`` for it.

These are pure functions on NumPy arrays: a scalar transition or a batch with a leading
axis. The tabular code and the deep code both call them; nothing else writes a target.
"""

import numpy as np


def td_target(reward, next_q, terminated, gamma):
    """``y = reward + gamma * (1 - terminated) * max_a next_q[..., a]``.

    Args:
        reward: r, shape ``(B,)`` or scalar.
        next_q: Q(s', .) for every action, shape ``(B, n_actions)`` or ``(n_actions,)``.
        terminated: 1/True where s' is terminal (no bootstrap), shape like ``reward``.
        gamma: discount factor in [0, 1]; per sample ``(B,)`` for n-step returns, where
            ``reward`` is ``sum_k gamma^k r_k`` over m steps and ``gamma`` is ``gamma^m``.

    >>> td_target(1.0, np.array([2.0, 5.0]), terminated=False, gamma=0.9)
    5.5
    >>> td_target(1.0, np.array([2.0, 5.0]), terminated=True, gamma=0.9)
    1.0
    >>> td_target(np.array([0.0, 1.0]), np.array([[1.0, 3.0], [4.0, 2.0]]),
    ...           np.array([0, 1]), 0.5)
    array([1.5, 1. ])
    """
    next_q = np.asarray(next_q)
    not_done = 1 - np.asarray(terminated, dtype=next_q.dtype)    # keeps float32 as float32
    y = reward + gamma * not_done * np.max(next_q, axis=-1)
    return y.item() if np.ndim(y) == 0 else y


def double_td_target(reward, next_q_online, next_q_target, terminated, gamma):
    """``y = reward + gamma * (1 - terminated) * next_q_target[..., argmax_a next_q_online]``.

    The online network *chooses* the next action, the target network *values* it
    (van Hasselt, Guez & Silver 2016, eq. 4). When both agree on the argmax this equals
    :func:`td_target` on ``next_q_target``.

    >>> double_td_target(0.0, np.array([1.0, 0.0]), np.array([3.0, 7.0]), False, 1.0)
    3.0
    >>> td_target(0.0, np.array([3.0, 7.0]), False, 1.0)  # plain DQN takes the max: 7
    7.0
    """
    next_q_online = np.asarray(next_q_online)
    a_star = np.argmax(next_q_online, axis=-1)                              # (B,)
    next_q_target = np.asarray(next_q_target)
    value = np.take_along_axis(next_q_target, np.expand_dims(a_star, -1), axis=-1)[..., 0]  # (B,)
    not_done = 1 - np.asarray(terminated, dtype=next_q_target.dtype)
    y = reward + gamma * not_done * value
    return y.item() if np.ndim(y) == 0 else y


def q_update(q, state, action, reward, next_state, terminated, alpha, gamma):
    """One tabular Q-learning step, in place:
    ``Q(s, a) <- Q(s, a) + alpha * (td_target - Q(s, a))``.

    ``q`` is a table whose leading axes index the (discrete) state and whose last axis is
    the action, e.g. shape ``(width, height, n_actions)`` for a grid. ``state`` and
    ``next_state`` are an int or a tuple of ints. Returns the TD error
    ``td_target - Q(s, a)`` measured *before* the update.

    >>> q = np.zeros((3, 2))           # 3 states, 2 actions
    >>> q[1] = [4.0, 2.0]
    >>> q_update(q, 0, 1, reward=1.0, next_state=1, terminated=False, alpha=0.5, gamma=0.9)
    4.6
    >>> q[0]                           # 0 + 0.5 * (1 + 0.9 * 4 - 0)
    array([0. , 2.3])
    """
    s, s_next = _index(state), _index(next_state)
    target = td_target(reward, q[s_next], terminated, gamma)
    td_error = target - q[s + (action,)]
    q[s + (action,)] += alpha * td_error
    return float(td_error)


def _index(state):
    """An int, a tuple of ints or an integer array -> a tuple usable as ``q[...]``."""
    return tuple(int(i) for i in np.atleast_1d(state))
