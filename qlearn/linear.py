"""Linear action values over tile-coded (or Fourier) features: semi-gradient SARSA, n-step
SARSA, Q-learning and SARSA(lambda) (Sutton & Barto 2018, sections 10.1, 10.2 and 12.7).

The table becomes a weight vector per action, ``q(s, a) = w_a . x(s)``, with ``x(s)`` the
binary tile features of :class:`qlearn.tiles.TileCoder`. Since ``x`` holds ``n_tilings``
ones, ``q(s, a) = w[a, active].sum()``. The semi-gradient update (eq. 10.1) moves ``q(s, a)``
toward a target ``y`` that is held fixed (not differentiated: "semi"):

    w_a <- w_a + alpha * (y - q(s, a)) * grad_w q(s, a)      with grad_w q(s, a) = x(s)

so only the ``n_tilings`` active weights of action ``a`` change. ``alpha`` here is the
step of one weight; the book (and :class:`LinearConfig`) writes it ``alpha / n_tilings``
so that one update moves ``q(s, a)`` a fraction ``alpha`` of the way to ``y``.

The targets are :mod:`qlearn.bellman`'s, as for the table and DQN:

- ``q_learning``: ``y = r + gamma * (1 - terminated) * max_a' q(s', a')``;
- ``sarsa`` with ``n_step = n`` (section 10.2, eq. 10.4): ``y = G + gamma^n (1 -
  terminated) q(S_{t+n}, A_{t+n})`` with ``G = sum_{k<n} gamma^k R_{t+k+1}``; fewer than n
  rewards at an episode's end. ``n = 1`` is episodic semi-gradient SARSA (section 10.1);
- ``sarsa_lambda`` (section 12.7, the box for binary features): the SARSA TD error moves
  every weight by its eligibility trace, ``w <- w + alpha * td_error * z``, with ``z`` set
  to 1 (``replacing``) or raised by 1 (``accumulating``) on the active weights of (S, A)
  and decayed by ``gamma * lam`` each step (:func:`qlearn.traces.backward_step`, the
  table's own); cleared at every episode end. Figure 12.10 uses replacing traces.

At a *truncation* (a time limit) the pending updates still bootstrap from ``q(s', a')``.

``features="fourier"`` puts :class:`qlearn.fourier.FourierBasis` in place of the tiles: a
dense ``x(s)``, ``q = w @ x``, every weight of ``a`` moving by its own ``alpha_c`` (the same
loop; :func:`feature_map` picks the three functions that differ).

Where this departs from the book's Mountain Car: the tiles are not hashed by default (8
tilings of 9 x 9 cells, 648 features per action, where the book's code folds them into a
4096-entry table), greedy ties are broken at random with the run's generator, and
``tiles + 1`` cells per dimension cover the box under every offset.

>>> import gymnasium as gym
>>> env = gym.make("MountainCar-v0")
>>> result = train(env, episodes=2, seed=0)
>>> result.lengths            # the 200-step limit: Mountain Car is not solved in 2 episodes
[200, 200]
>>> result.w.shape            # 3 actions x 8 tilings of 9 x 9 cells
(3, 648)
"""

from dataclasses import dataclass, field

import numpy as np
from gymnasium import spaces

from qlearn import fourier
from qlearn.bellman import sarsa_target, td_target
from qlearn.envs.recipes import LINEAR as RECIPES
from qlearn.harness.config import check_fields, configure, doc
from qlearn.harness.run import Run
from qlearn.returns import n_step_return
from qlearn.schedules import parse
from qlearn.tabular import epsilon_greedy
from qlearn.tiles import TileCoder
from qlearn.traces import backward_step

ALGORITHMS = ("sarsa", "q_learning", "sarsa_lambda")
FEATURES = ("tiles", "fourier")
LINEAR_TRACES = ("replacing", "accumulating")  # dutch is the table's only (one-hot features)


@dataclass
class LinearConfig:
    """Settings of a linear learner on tile features; the defaults are Sutton & Barto's
    Mountain Car (Figure 10.2's best: 8 tilings of 8 x 8, alpha = 0.5/8, epsilon = 0)."""

    env: str = doc("MountainCar-v0", "gymnasium env id (1-D Box observation, Discrete actions)")
    env_kwargs: dict = doc({}, "keyword arguments for gymnasium.make")
    algorithm: str = doc(
        "sarsa",
        "the target: sarsa (the next action taken, n_step rewards), q_learning (max) or "
        "sarsa_lambda (eligibility traces)",
        choices=ALGORITHMS,
    )
    n_step: int = doc(1, "rewards summed before bootstrapping (sarsa only)", low=1)
    lam: float = doc(0.9, "sarsa_lambda: trace decay lambda", low=0, high=1)
    trace: str = doc("replacing", "sarsa_lambda: trace kind", choices=LINEAR_TRACES)
    episodes: int = doc(500, "training episodes", low=1)
    alpha: float = doc(
        0.5,
        "step size of q(s, a); each active tile's weight moves by alpha / n_tilings, "
        "each Fourier weight by alpha (/ ||c||: scaled_alpha)",
        low=0,
        low_open=True,
    )
    gamma: float = doc(1.0, "discount factor in [0, 1]", low=0, high=1)
    epsilon: str = doc(
        "0.0",
        "exploration rate: a number or a schedule of the episode",
        low=0,
        high=1,
        schedule=parse,
    )
    features: str = doc(
        "tiles",
        "the feature map: tiles (sparse, section 9.5.4) or fourier (dense, Konidaris et al.)",
        choices=FEATURES,
    )
    order: int = doc(3, "fourier: the largest coefficient, (order + 1)^d features", low=0)
    scaled_alpha: bool = doc(True, "fourier: each weight's step alpha / ||c|| (alpha at c = 0)")
    n_tilings: int = doc(8, "tilings (offset grids)", low=1)
    tiles: list = doc(
        [8], "tiles per dimension: one value for all, or one per dimension", items=int
    )
    low: list = doc([], "lower bound per dimension; omitted: the space's own", items=float)
    high: list = doc([], "upper bound per dimension; omitted: the space's own", items=float)
    hash_size: int = doc(0, "fold the tiles into this many indices (0: no hashing)", low=0)
    q_init: float = doc(
        0.0,
        "initial q(s, a) everywhere (each tile's weight q_init / n_tilings; fourier: the "
        "constant feature's weight); above the true values it is optimism, which explores",
    )
    seed: int = doc(0, "seed of the env resets and of exploration's tie-breaks", low=0)
    eval_episodes: int = doc(100, "greedy evaluation episodes at the end", low=1)
    eval_every: int = doc(50, "episodes between greedy evaluations during training", low=1)

    def __post_init__(self):
        check_fields(self, horizon=self.episodes if isinstance(self.episodes, int) else 1)
        if self.n_step > 1 and self.algorithm != "sarsa":
            raise ValueError(
                f"n_step={self.n_step} needs algorithm='sarsa'; n-step Q-learning needs "
                "importance sampling or tree backup (Sutton & Barto 7.3, 7.5)"
            )
        if not self.tiles or min(self.tiles) < 1:
            raise ValueError(f"tiles={self.tiles!r} must be a non-empty list of positive ints")
        if self.algorithm == "sarsa_lambda" and self.features != "tiles":
            raise ValueError(
                f"algorithm='sarsa_lambda' needs features='tiles' (its traces mark the active "
                f"tiles), not {self.features!r}; with Fourier features use sarsa or q_learning"
            )


def make_coder(env, config):
    """The feature map ``config`` asks for on ``env``'s observation space: a
    :class:`TileCoder` or a :class:`qlearn.fourier.FourierBasis`."""
    space, low, high = env.observation_space, config.low or None, config.high or None
    if config.features == "fourier":
        return fourier.FourierBasis(space, config.order, low=low, high=high)
    tiles = config.tiles[0] if len(config.tiles) == 1 else config.tiles
    hashed = config.hash_size or None
    return TileCoder(space, config.n_tilings, tiles, low=low, high=high, hash_size=hashed)


def feature_map(coder):
    """``(encode, q_values, update)`` for a feature map: the active tiles' indices and the
    sparse sums of this module, or the Fourier basis's dense ``x(s)``, ``w @ x`` and update."""
    if isinstance(coder, fourier.FourierBasis):
        return coder.features, fourier.q_values, fourier.semi_gradient_update
    return coder.indices, q_values, semi_gradient_update


def q_values(w, active):
    """``q(s, .) = w[:, active].sum(axis=1)``, i.e. ``w_a . x(s)`` for every action."""
    return w[:, active].sum(axis=1)  # (n_actions,)


def semi_gradient_update(w, active, action, target, alpha):
    """``w_a <- w_a + alpha * (target - w_a . x(s)) * x(s)``, in place, touching only the
    active weights of ``action``; returns the TD error ``target - q(s, a)`` before it.

    >>> w = np.zeros((2, 6))
    >>> semi_gradient_update(w, np.array([1, 4]), 0, target=2.0, alpha=0.25)
    2.0
    >>> w[0]                        # each active weight: 0 + 0.25 * 2; q(s, 0) is now 1
    array([0. , 0.5, 0. , 0. , 0.5, 0. ])
    """
    td_error = target - w[action, active].sum()
    np.add.at(w[action], active, alpha * td_error)  # add.at: a hashed index may repeat
    return float(td_error)


@dataclass
class LinearResult:
    """What :func:`train` returns."""

    w: np.ndarray  # (n_actions, n_features): q(s, a) = w[a] . x(s)
    coder: TileCoder | fourier.FourierBasis  # x(s)
    returns: list = field(default_factory=list)  # undiscounted return of each episode
    lengths: list = field(default_factory=list)  # steps in each episode
    env_steps: int = 0
    snapshot: tuple | None = None  # (arrays, meta) if stopped early


def train(
    env,
    config=None,
    seed=None,
    *,
    run=None,
    **settings,
):
    """``config.algorithm`` with linear tile features on ``env`` for ``config.episodes``.

    ``config`` is a :class:`LinearConfig` (keyword ``settings`` override its fields).
    ``seed`` (default ``config.seed``) seeds the first ``env.reset`` and the generator of
    exploration and greedy tie-breaks. The weights start at 0 (optimistic on Mountain Car,
    whose rewards are all -1: that is its exploration at epsilon = 0). ``run`` is the
    :class:`qlearn.harness.run.Run` whose hooks the loop calls (a callback ``(env_steps, w)``
    each step, progress, stop, resume, periodic saves); its snapshot holds ``w``, the pending
    n-step window and the generator, so a resumed run continues bit for bit.
    """
    config = configure(LinearConfig, config, settings)
    seed = config.seed if seed is None else seed
    if not isinstance(env.action_space, spaces.Discrete):
        raise ValueError(f"linear Q needs a Discrete action space; got {env.action_space}")
    coder = make_coder(env, config)
    encode, value, update = feature_map(coder)
    n, gamma, sarsa = config.n_step, config.gamma, config.algorithm != "q_learning"
    traced = config.algorithm == "sarsa_lambda"
    epsilon, rng = parse(config.epsilon), np.random.default_rng(seed)
    w = np.zeros((int(env.action_space.n), coder.n_features))  # (A, F)
    if config.features == "fourier":  # q_init on the constant feature x_0 = 1
        alpha = coder.step_sizes(config.alpha, config.scaled_alpha)  # (F,) per weight
        w[:, 0] = config.q_init
    else:  # n_tilings ones in x(s): each weight a share of alpha and of q_init
        alpha = config.alpha / config.n_tilings
        w[:] = config.q_init / config.n_tilings
    # the last n steps not yet updated: (x(S_k), A_k, R_{k+1}), oldest first
    x = encode(coder.low)  # (n_tilings,) indices or (F,) dense: the window's row
    window_x = np.zeros((n, *x.shape), x.dtype)
    window_a, window_r = np.zeros(n, np.int64), np.zeros(n)
    pending = np.zeros(1, np.int64)  # how many of the window's rows are in use
    next_action = np.array([-1])  # SARSA's A_{t+1}, chosen before the update; -1: none
    z = np.zeros(w.shape)  # SARSA(lambda)'s eligibility traces, (A, F)
    run = Run() if run is None else run
    window = dict(window_x=window_x, window_a=window_a, window_r=window_r, pending=pending)
    traces = {"z": z} if traced else {}
    _, obs = run.start(env, seed, rng=rng, w=w, **window, next_action=next_action, **traces)
    x = encode(obs)  # x(S_t)
    while len(run.returns) < config.episodes:
        eps = epsilon(len(run.returns))
        if next_action[0] >= 0:  # SARSA: A_t was chosen at the last step
            a = int(next_action[0])
        else:
            a = epsilon_greedy(value(w, x), eps, rng)
        next_obs, reward, terminated, truncated, _ = env.step(a)
        run.record(a, reward)
        x_next = encode(next_obs)
        q_next = value(w, x_next)  # (A,) q(S_{t+1}, .)
        done = terminated or truncated
        if sarsa:  # A_{t+1}: chosen now, taken next step (masked when terminated)
            a_next = 0 if terminated else epsilon_greedy(q_next, eps, rng)
            next_action[0] = -1 if done else a_next
        if traced:  # section 12.7: the TD error of (S_t, A_t) moves every weight by its trace
            td_error = sarsa_target(reward, q_next, a_next, terminated, gamma) - value(w, x)[a]
            backward_step(w, z, (a, x), td_error, alpha, gamma * config.lam, config.trace)
            run.check_finite(td_error, what="TD error", hint="; try a smaller alpha")
            if done:
                z[...] = 0.0  # the next episode's traces start from zero
        else:
            k = int(pending[0])
            window_x[k], window_a[k], window_r[k], pending[0] = x, a, reward, k + 1
        # -- the updates due now: the oldest step once n rewards are in; all at the end
        while not traced and (pending[0] == n or (done and pending[0] > 0)):
            m = int(pending[0])  # rewards in this step's return
            if sarsa:  # G_{t:t+m} + gamma^m (1 - terminated) q(S_{t+m}, A_{t+m}), eq. 10.4
                y = n_step_return(window_r[:m], q_next[a_next], terminated, gamma)
            else:
                y = td_target(window_r[0], q_next, terminated, gamma)  # m = 1
            td_error = update(w, window_x[0], int(window_a[0]), y, alpha)
            run.check_finite(td_error, what="TD error", hint="; try a smaller alpha")
            window_x[:-1], window_a[:-1], window_r[:-1] = window_x[1:], window_a[1:], window_r[1:]
            pending[0] = m - 1
            if done:  # more updates follow: q(S_{t+1}, .) with the weights just moved
                q_next = value(w, x_next)
        obs, x = next_obs, x_next  # easy to overlook
        if done:
            obs = run.end_episode(env, eps)
            x = encode(obs)
        if run.should_stop():
            break
    return LinearResult(w, coder, run.returns, run.lengths, run.env_steps, run.snapshot)


def greedy_policy(w, coder):
    """``obs -> argmax_a q(obs, a)`` (first maximum: deterministic, no exploration)."""
    encode, value, _ = feature_map(coder)
    return lambda obs: int(np.argmax(value(w, encode(obs))))


def cost_to_go(w, coder, grid=50):
    """``-max_a q(s, a)`` on a ``grid x grid`` mesh of a 2-D observation box (Figure 10.1's
    surface for Mountain Car): ``(xs, ys, cost)`` with ``cost[i, j]`` at ``(xs[i], ys[j])``."""
    encode, value, _ = feature_map(coder)
    xs = np.linspace(coder.low[0], coder.high[0], grid)
    ys = np.linspace(coder.low[1], coder.high[1], grid)
    cost = np.array([[-value(w, encode(np.array([a, b]))).max() for b in ys] for a in xs])
    return xs, ys, cost


def default_config(env_id):
    """The :class:`LinearConfig` a user gets for ``env_id`` with no other setting."""
    return LinearConfig(**({"env": env_id} | RECIPES.get(env_id, {})))
