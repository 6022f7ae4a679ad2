"""The Bellman update: the one formula every learner in qlearn is built on.

Q-learning (Watkins 1989; Sutton & Barto 2018, section 6.5) moves Q(s, a) toward the
*TD target*

    y = r + gamma * (1 - terminated) * max_a' Q(s', a')

("Target" names two things in DQN: this y, and the *target network* whose Q(s', .) it is
computed from, a copy of the network kept still between syncs.)

Its siblings change only what the next state is worth (Sutton & Barto, sections 6.4-6.7):

- SARSA: ``Q(s', a')`` of the action ``a'`` actually taken next (on-policy);
- Expected SARSA: ``sum_a pi(a | s') Q(s', a)`` under the epsilon-greedy policy;
- Double Q-learning (van Hasselt 2010; van Hasselt et al. 2016): one estimate picks a',
  another values it, which removes the upward bias of the max:
  ``Q_target(s', argmax_a' Q_online(s', a'))``.

``terminated`` is required everywhere and means "the MDP ended here" (the pole fell, the
arm reached the target). A *truncated* episode (a time limit) also ends, but the state after
it still has a future, so its target **does** bootstrap: pass ``terminated=False`` for it.

These are pure functions on NumPy arrays: a scalar transition or a batch with a leading
axis. The tabular code, the deep code and value iteration all call them: no learner writes
a Q-target of its own (policy evaluation's ``r_pi + gamma P_pi V`` is a V-backup, written
in :mod:`qlearn.dynamic_programming`; the multi-step returns, n-step, Tree Backup and the
lambda-return, are :mod:`qlearn.returns`). The last section is the same target for a
*distribution* of returns (C51, Bellemare et al. 2017): :func:`categorical_projection`.
Each refuses what it cannot compute (a reward that would broadcast to the wrong shape,
gamma outside [0, 1], an index that would wrap around) with a few scalar comparisons, so
the checks cost little even once per env step.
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
    check_gamma(gamma)
    not_done = 1 - np.asarray(terminated, dtype=next_q.dtype)  # keeps float32 as float32
    y = reward + gamma * not_done * next_q.max(axis=-1)
    return _checked(y, next_q, reward, terminated, gamma)


def sarsa_target(reward, next_q, next_action, terminated, gamma):
    """``y = reward + gamma * (1 - terminated) * next_q[..., next_action]`` (SARSA, Sutton &
    Barto section 6.4): the value of the action the behaviour policy actually takes in s'.

    When ``terminated`` there is no next action; pass any valid one (it is masked out).

    >>> sarsa_target(1.0, np.array([2.0, 5.0]), next_action=0, terminated=False, gamma=0.9)
    2.8
    >>> sarsa_target(np.array([0.0, 1.0]), np.array([[1.0, 3.0], [4.0, 2.0]]),
    ...              np.array([0, 1]), np.array([False, True]), 0.5)
    array([0.5, 1. ])
    """
    next_q = np.asarray(next_q)
    check_gamma(gamma)
    not_done = 1 - np.asarray(terminated, dtype=next_q.dtype)
    y = reward + gamma * not_done * _take(next_q, next_action, "next_action")
    return _checked(y, next_q, reward, terminated, gamma)


def epsilon_greedy_probs(q_s, epsilon):
    """``pi(a | s)`` of the epsilon-greedy policy on ``q_s`` (shape ``(..., n_actions)``):
    ``epsilon / n_actions`` to every action, plus ``(1 - epsilon)`` split evenly among the
    tied maxima (the greedy choice breaks ties at random).

    >>> epsilon_greedy_probs(np.array([1.0, 3.0, 3.0, 0.0]), epsilon=0.2)
    array([0.05, 0.45, 0.45, 0.05])
    """
    if not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"epsilon={epsilon!r} must be in [0, 1]")
    q_s = np.asarray(q_s)
    dtype = q_s.dtype if q_s.dtype.kind == "f" else np.float64  # float32 stays float32
    greedy = (q_s == q_s.max(axis=-1, keepdims=True)).astype(dtype)  # (..., n_actions)
    n_best = greedy.sum(axis=-1, keepdims=True)  # (..., 1)
    return epsilon / q_s.shape[-1] + (1.0 - epsilon) * greedy / n_best


def expected_sarsa_target(reward, next_q, terminated, gamma, epsilon):
    """``y = reward + gamma * (1 - terminated) * sum_a pi(a | s') next_q[..., a]`` with ``pi``
    epsilon-greedy on ``next_q`` (:func:`epsilon_greedy_probs`; Sutton & Barto section 6.6).
    ``epsilon = 0`` gives :func:`td_target`; ``epsilon = 1`` the mean over actions.

    >>> # pi = [0.1, 0.9]: 1 + 0.9 * (0.1 * 2 + 0.9 * 5) = 1 + 0.9 * 4.7
    >>> expected_sarsa_target(1.0, np.array([2.0, 5.0]), False, gamma=0.9, epsilon=0.2)
    5.23
    """
    next_q = np.asarray(next_q)
    check_gamma(gamma)
    pi = epsilon_greedy_probs(next_q, epsilon)  # (B, n_actions)
    not_done = 1 - np.asarray(terminated, dtype=next_q.dtype)
    y = reward + gamma * not_done * np.sum(pi * next_q, axis=-1)
    return _checked(y, next_q, reward, terminated, gamma)


def double_td_target(reward, next_q_online, next_q_target, terminated, gamma):
    """``y = reward + gamma * (1 - terminated) * next_q_target[..., argmax_a next_q_online]``.

    The online network *chooses* the next action, the target network *values* it
    (van Hasselt, Guez & Silver 2016, eq. 4). When both agree on the argmax this equals
    :func:`td_target` on ``next_q_target``.

    Tabular Double Q-learning (Sutton & Barto section 6.7) is the same target with two
    tables: a coin flip picks the one that learns, which chooses, and the other values::

        learn, other = (q1, q2) if rng.random() < 0.5 else (q2, q1)
        y = double_td_target(r, learn[s_next], other[s_next], terminated, gamma)
        td_update(learn, s, a, y, alpha)

    >>> double_td_target(0.0, np.array([1.0, 0.0]), np.array([3.0, 7.0]), False, 1.0)
    3.0
    >>> td_target(0.0, np.array([3.0, 7.0]), False, 1.0)  # plain DQN takes the max: 7
    7.0
    """
    next_q_online, next_q_target = np.asarray(next_q_online), np.asarray(next_q_target)
    if next_q_online.shape != next_q_target.shape:
        raise ValueError(
            f"next_q_online has shape {next_q_online.shape} and next_q_target "
            f"{next_q_target.shape}; they must be equal"
        )
    check_gamma(gamma)
    a_star = np.argmax(next_q_online, axis=-1)  # (B,)
    value = np.take_along_axis(next_q_target, np.expand_dims(a_star, -1), axis=-1)[..., 0]  # (B,)
    not_done = 1 - np.asarray(terminated, dtype=next_q_target.dtype)
    y = reward + gamma * not_done * value
    return _checked(y, next_q_target, reward, terminated, gamma)


def td_update(q, state, action, target, alpha):
    """``Q(s, a) <- Q(s, a) + alpha * (target - Q(s, a))``, in place on the table ``q``.

    ``q`` is a float table whose leading axes index the (discrete) state and whose last
    axis is the action; ``state`` is an int, a tuple of ints or an integer array, ``alpha``
    in (0, 1]. Returns the TD error ``target - Q(s, a)`` measured *before* the update.

    >>> q = np.zeros((2, 2))
    >>> td_update(q, 0, 1, target=4.0, alpha=0.25)
    4.0
    >>> q[0]                           # 0 + 0.25 * (4 - 0)
    array([0., 1.])
    """
    if not 0.0 < alpha <= 1.0:
        raise ValueError(f"alpha={alpha!r} must be in (0, 1]")
    if q.dtype.kind != "f":
        raise TypeError(
            f"q has dtype {q.dtype}; it must be a float table (an integer "
            "table would round every update away)"
        )
    i = _index(q, state, "state") + (check_action(q, action),)
    td_error = target - q[i]
    q[i] += alpha * td_error
    return float(td_error)


def q_update(q, state, action, reward, next_state, terminated, alpha, gamma):
    """One tabular Q-learning step, in place: :func:`td_target` then :func:`td_update`,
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
    target = td_target(reward, q[_index(q, next_state, "next_state")], terminated, gamma)
    return td_update(q, state, action, target, alpha)


# ---------------------------------------------------------------------------------------
# The distributional target (Bellemare, Dabney & Munos 2017, Algorithm 1)
# ---------------------------------------------------------------------------------------


def categorical_projection(reward, next_probs, terminated, gamma, support):
    """The C51 target: the distribution of ``r + gamma * (1 - terminated) * Z(s')``
    projected back onto the fixed ``support`` z_0 < ... < z_{K-1} (spacing dz).

    ``next_probs[b, j]`` is the probability of return z_j from s' (under the action the
    target picks). Each atom z_j moves to ``Tz_j = clip(r + gamma (1 - terminated) z_j,
    v_min, v_max)``, which lands between two support points; its probability is split
    between them in proportion to closeness (Algorithm 1)::

        b_j = (Tz_j - v_min) / dz          # position in units of atoms, in [0, K - 1]
        l = floor(b_j);  u = l + 1
        m_l += p_j * (u - b_j);  m_u += p_j * (b_j - l)

    Easy to get wrong: the paper writes ``u = ceil(b_j)``. When ``b_j`` is a whole number
    (an atom landing exactly on a support point: every atom of a terminal row with a
    reward on the grid, gamma = 1, or ``Tz_j`` clipped to v_min / v_max) ``ceil`` gives
    ``u == l`` and both shares ``u - b_j`` and ``b_j - l`` are 0: that atom's mass vanishes.
    With ``u = l + 1`` the shares are the same whenever ``b_j`` is fractional, and ``1``
    and ``0`` when it is whole, so the atom keeps all of its mass on z_l. (At
    ``b_j = K - 1`` the index ``u = K`` is off the end but its share is 0; it is clipped
    back to ``K - 1``.) The split preserves the total mass and, without clipping, the mean.

    Args:
        reward: r, shape ``(B,)``; ``terminated`` likewise (1/True: no bootstrap).
        next_probs: ``(B, K)`` probabilities of Z(s'), each row summing to 1.
        gamma: in [0, 1]; a scalar or per sample ``(B,)`` (``gamma^m`` for n-step).
        support: ``(K,)`` finite, evenly spaced atoms, ``K >= 2``.

    Returns the target probabilities m, ``(B, K)``, each row summing to 1.

    >>> support = np.array([0.0, 1.0, 2.0])
    >>> categorical_projection(np.array([0.5]), np.array([[1.0, 0.0, 0.0]]), np.array([True]),
    ...                        0.9, support)          # 0.5 lies halfway between z_0 and z_1
    array([[0.5, 0.5, 0. ]])
    >>> categorical_projection(np.array([1.0]), np.array([[0.2, 0.8, 0.0]]), np.array([False]),
    ...                        1.0, support)          # 1 + z_j: on the grid, l == u for all j
    array([[0. , 0.2, 0.8]])
    """
    next_probs, support = np.asarray(next_probs), np.asarray(support)
    check_gamma(gamma)
    _check_support(support, next_probs)
    n_rows, n_atoms = next_probs.shape
    reward, terminated = np.asarray(reward), np.asarray(terminated)
    shapes = {reward.shape, terminated.shape, np.shape(gamma) or (n_rows,)}
    if shapes != {(n_rows,)}:
        raise ValueError(
            f"reward {reward.shape}, terminated {terminated.shape} and gamma "
            f"{np.shape(gamma)} must each be shaped ({n_rows},), one per row of next_probs "
            f"{next_probs.shape} (gamma may be a scalar)"
        )
    dtype = next_probs.dtype if next_probs.dtype.kind == "f" else np.float64
    v_min, v_max = support[0], support[-1]
    dz = (v_max - v_min) / (n_atoms - 1)
    not_done = 1 - terminated.astype(dtype)  # (B,)
    discount = (np.asarray(gamma, dtype) * not_done)[:, None]  # (B, 1)
    tz = np.clip(reward[:, None] + discount * support, v_min, v_max)  # (B, K) Tz_j
    b = np.clip((tz - v_min) / dz, 0, n_atoms - 1)  # (B, K); clip: rounding past K - 1
    lower = np.floor(b)  # (B, K) l
    upper_share = b - lower  # (B, K) b_j - l, the share of z_{l+1}
    lower_share = 1 - upper_share  # (B, K) u - b_j with u = l + 1 (not ceil: see above)
    rows = np.arange(n_rows)[:, None] * n_atoms  # (B, 1) flat offset of each row
    l_index = (rows + lower.astype(np.intp)).ravel()  # (B K,)
    u_index = (rows + np.minimum(lower + 1, n_atoms - 1).astype(np.intp)).ravel()
    n = n_rows * n_atoms
    m = np.bincount(l_index, (next_probs * lower_share).ravel(), minlength=n)  # m_l += ...
    m += np.bincount(u_index, (next_probs * upper_share).ravel(), minlength=n)  # m_u += ...
    return m.reshape(n_rows, n_atoms).astype(dtype, copy=False)  # (B, K)


def _check_support(support, next_probs):
    k = support.shape[0] if support.ndim == 1 else 0
    if k < 2 or next_probs.ndim != 2 or next_probs.shape[1] != k:
        raise ValueError(
            f"support {support.shape} must hold K >= 2 atoms and next_probs "
            f"{next_probs.shape} be (B, K)"
        )
    steps = np.diff(support)  # finite, and each within 1e-4 of the first, relatively
    evenly = np.isfinite(support).all() and np.allclose(steps, steps[0], rtol=1e-4, atol=0)
    if not (steps.min() > 0 and evenly):
        raise ValueError(
            f"support must be evenly spaced and increasing (np.linspace(v_min, v_max, K)); "
            f"got steps from {steps.min()} to {steps.max()}"
        )


def check_gamma(gamma):
    if isinstance(gamma, (float, int)):  # the common case: 2 comparisons
        ok = 0.0 <= gamma <= 1.0  # False for nan
    else:  # per-sample gamma^m (n-step)
        g = np.asarray(gamma)
        ok = g.size == 0 or bool(0.0 <= g.min() and g.max() <= 1.0)  # False for nan
    if not ok:
        raise ValueError(f"gamma={gamma!r} must be in [0, 1]")


def _checked(y, next_q, reward, terminated, gamma):
    """``y`` as a float or an array, refused unless it has one entry per row of ``next_q``
    (a ``(B, 1)`` reward against ``(B, n_actions)`` would broadcast to ``(B, B)``)."""
    if y.shape != next_q.shape[:-1]:  # y is a NumPy scalar or array
        raise ValueError(
            f"reward {np.shape(reward)}, terminated {np.shape(terminated)} and "
            f"gamma {np.shape(gamma)} must each be a scalar or shaped "
            f"{next_q.shape[:-1]} (one per row of next_q {next_q.shape})"
        )
    return y.item() if y.ndim == 0 else y


def _take(next_q, action, name):
    """``next_q[..., action]`` per row; an action outside [0, n_actions) is refused."""
    n_actions = next_q.shape[-1]
    if np.ndim(action) == 0:
        if not (isinstance(action, (int, np.integer)) and 0 <= action < n_actions):
            raise ValueError(f"{name}={action!r} must be an integer in [0, {n_actions})")
        return next_q[..., action]
    action = np.asarray(action)
    if action.dtype.kind not in "iu" or action.min() < 0 or action.max() >= n_actions:
        raise ValueError(f"{name} must hold integers in [0, {n_actions}); got {action}")
    return np.take_along_axis(next_q, action[..., None], axis=-1)[..., 0]  # (B,)


def check_action(q, action):
    n_actions = q.shape[-1]
    if not (isinstance(action, (int, np.integer)) and 0 <= action < n_actions):
        raise ValueError(f"action={action!r} must be an integer in [0, {n_actions})")
    return action


def _index(q, state, name):
    """An int, a tuple of ints or an integer array -> a tuple usable as ``q[...]``, each
    index an integer inside its axis (-1 would wrap around, 1.7 would be truncated)."""
    s = state.tolist() if isinstance(state, np.ndarray) else state
    s = tuple(s) if isinstance(s, (tuple, list)) else (s,)
    axes = q.shape[:-1]
    if len(s) != len(axes):
        raise ValueError(
            f"{name}={state!r} has {len(s)} indices; the table {q.shape} needs {len(axes)}"
        )
    for i, n in zip(s, axes):
        if not isinstance(i, (int, np.integer)):
            raise TypeError(f"{name}={state!r} must hold integers; got {i!r}")
        if not 0 <= i < n:
            raise ValueError(
                f"{name}={state!r} is outside the table: each index must be "
                f"in [0, n) for n in {axes}"
            )
    return s
