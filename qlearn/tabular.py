"""Tabular Q-learning (Watkins 1989; Sutton & Barto 2018, section 6.5, "Q-learning:
Off-policy TD Control"): Q* learned from experience alone,

    Q(s, a) <- Q(s, a) + alpha * (r + gamma * (1 - terminated) * max_a' Q(s', a') - Q(s, a))

acting epsilon-greedily: a random action with probability ``epsilon``, else the greedy one
(ties broken at random, so an all-zero table does not always pick action 0). The exact
answer it is held to, value iteration, is in :mod:`qlearn.dynamic_programming`.

>>> from qlearn.envs import RobotArmEnv
>>> env = RobotArmEnv(width=3, height=1, target=(2, 0))
>>> result = train(env, episodes=50, alpha=0.5, gamma=0.9, epsilon=0.2, seed=0)
>>> result.q[1, 0].round(3)    # at x=1: up, right, down, left
array([-0.938,  0.   , -0.969, -2.662])
>>> from qlearn.dynamic_programming import value_iteration
>>> value_iteration(env, gamma=0.9)[1, 0].round(3)       # the exact Q* it is heading for
array([-1. ,  0. , -1. , -2.9])

"Right" reaches the target and is learned exactly; the rest are on their way.
"""

from dataclasses import dataclass, field

import numpy as np
from gymnasium import spaces

from qlearn.bellman import q_update
from qlearn.config import check_fields, configure, doc
from qlearn.run import Run
from qlearn.schedules import parse

MAX_TABLE_BYTES = 2**30             # Q-table + visit counts; beyond this, refuse up front


@dataclass
class TabularConfig:
    """Settings of ``python -m qlearn train tabular``; each field is also a ``--flag``."""

    env: str = doc("qlearn/RobotArm-v0", "gymnasium env id")
    env_kwargs: dict = doc({}, "keyword arguments for gymnasium.make")
    episodes: int = doc(500, "training episodes", low=1)
    alpha: str = doc("0.5", "step size: a number or a schedule of the episode, e.g. "
                     "log(0.1, 25)", low=0, high=1, low_open=True, schedule=True)
    gamma: float = doc(0.9, "discount factor in [0, 1]", low=0, high=1)
    epsilon: str = doc("0.2", "exploration rate: a number or a schedule of the episode",
                       low=0, high=1, schedule=True)
    seed: int = doc(0, "seed of the env resets and of exploration", low=0)
    terminal_penalty: float = doc(0.0, "added to the reward of terminated steps only "
                                  "(not truncation)")
    bins: list = doc([], "bins per observation dimension, for a Box observation", items=int)
    low: list = doc([], "lower edge of the bins per dimension", items=float)
    high: list = doc([], "upper edge of the bins per dimension", items=float)
    eval_episodes: int = doc(100, "greedy evaluation episodes at the end", low=1)

    def __post_init__(self):
        check_fields(self, horizon=self.episodes if isinstance(self.episodes, int) else 1)


@dataclass
class TabularResult:
    """What :func:`train` returns."""

    q: np.ndarray                                   # the learned table, (*S, n_actions)
    visits: np.ndarray                              # N(s, a): updates of each entry
    returns: list = field(default_factory=list)     # undiscounted return of each episode
    lengths: list = field(default_factory=list)     # steps in each episode
    env_steps: int = 0                              # total env steps taken
    snapshot: tuple | None = None                   # (arrays, meta) if stopped early


def train(env, config=None, seed=None, *, progress=None, callback=None, stop=None,
          resume=None, save=None, save_every=60.0, **settings):
    """Q-learning on ``env`` for ``config.episodes`` episodes, epsilon-greedy.

    ``config`` is a :class:`TabularConfig`; keyword ``settings`` override its fields, so
    ``train(env, episodes=2000, alpha=0.5, gamma=0.9, epsilon=0.3, seed=0)`` works too.
    ``alpha`` and ``epsilon`` may be numbers, schedule specs or callables of the episode.
    ``seed`` (default ``config.seed``) seeds the first ``env.reset`` and the exploration
    generator: same seed, same numbers. ``progress``, ``callback``, ``stop``, ``resume``,
    ``save`` and ``save_every`` are the hooks of :class:`qlearn.run.Run` (``callback(env_steps, q)``).
    """
    config = configure(TabularConfig, config, settings)
    seed = config.seed if seed is None else seed
    alpha, epsilon = parse(config.alpha), parse(config.epsilon)
    rng = np.random.default_rng(seed)
    q = np.zeros(q_table_shape(env))                                   # (*S, A)
    visits = np.zeros(q.shape, np.int64)
    run = Run(progress, callback, stop, resume, save, save_every)
    _, obs = run.start(env, seed, rng=rng, q=q, visits=visits)
    while len(run.returns) < config.episodes:
        episode = len(run.returns)
        eps = epsilon(episode)
        s = state_index(obs)
        action = epsilon_greedy(q[s], eps, rng)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        run.record(action, reward)
        learn_reward = reward + config.terminal_penalty if terminated else reward
        # truncated is not passed: a time limit ends the episode, not the MDP
        td_error = q_update(q, s, action, learn_reward, state_index(next_obs), terminated,
                            alpha(episode), config.gamma)
        run.check_finite(td_error, what="TD error", hint="; rewards this large need "
                         "gamma < 1 or a smaller alpha")
        visits[s + (action,)] += 1
        obs = next_obs                                                 # easy to overlook
        if terminated or truncated:
            obs = run.end_episode(env, eps)
        if run.should_stop():
            break
    return TabularResult(q, visits, run.returns, run.lengths, run.env_steps, run.snapshot)


def q_table_shape(env):
    """``(*n_states_per_axis, n_actions)`` for a ``Discrete``, ``MultiDiscrete`` or
    ``Tuple``-of-``Discrete`` observation space and ``Discrete`` actions."""
    obs, act = env.observation_space, env.action_space
    if not isinstance(act, spaces.Discrete):
        raise ValueError(f"tabular Q-learning needs a Discrete action space; got {act}")
    if isinstance(obs, spaces.Discrete) and obs.start == 0:
        shape = (int(obs.n),)
    elif isinstance(obs, spaces.MultiDiscrete) and obs.nvec.ndim == 1 and not obs.start.any():
        shape = tuple(int(n) for n in obs.nvec)
    elif isinstance(obs, spaces.Tuple) and all(
            isinstance(s, spaces.Discrete) and s.start == 0 for s in obs.spaces):
        shape = tuple(int(s.n) for s in obs.spaces)
    else:
        raise ValueError(f"tabular Q-learning needs a Discrete, MultiDiscrete or Tuple of "
                         f"Discrete observation space (starting at 0); got {obs}. Wrap a Box "
                         "observation with qlearn.envs.DiscretizeObservation (--bins)")
    shape += (int(act.n),)
    gb = 16 * np.prod(shape, dtype=np.float64) / 1e9               # Q (float64) + visits
    if gb * 1e9 > MAX_TABLE_BYTES:
        raise ValueError(f"a Q-table of shape {shape} would need {gb:.1f} GB of memory; "
                         "use fewer bins (--bins) or a smaller observation space")
    return shape


def state_index(obs):
    """An observation (an int, a tuple of ints or an integer array) as a tuple of ints that
    indexes the Q-table's state axes: ``q[state_index(obs)]`` is ``Q(s, .)``."""
    if isinstance(obs, (int, np.integer)):
        return (int(obs),)
    return tuple(int(i) for i in (obs if isinstance(obs, tuple) else np.ravel(obs)))


def greedy_action(q_s, rng):
    """argmax_a q_s[a], ties broken uniformly at random with ``rng``."""
    best = np.flatnonzero(q_s == q_s.max())
    return int(best[0]) if best.size == 1 else int(rng.choice(best))


def epsilon_greedy(q_s, epsilon, rng):
    """A uniformly random action with probability ``epsilon``, else :func:`greedy_action`."""
    if rng.random() < epsilon:
        return int(rng.integers(q_s.shape[-1]))
    return greedy_action(q_s, rng)


def greedy_policy(q):
    """The policy ``obs -> argmax_a q[obs]`` (first maximum: deterministic, no exploration)."""
    return lambda obs: int(np.argmax(q[state_index(obs)]))


# Known-good settings per env; `python -m qlearn train tabular --env ID` starts from these.
RECIPES = {
    # Only the pole matters: x and x_dot get 1 bin (ignored); theta gets 6 bins over the
    # +-12 degree failure range and theta_dot 3 bins over +-50 degrees/s. alpha and epsilon
    # both follow max(min, min(1, 1 - log10((episode + 1) / 25))); epsilon falls to 0.01
    # (not 0.1) so the training mean itself can reach 475. gamma = 1: an episode's worth
    # is how long the pole stays up. Measured in benchmarks/tabular_cartpole.py: all of
    # seeds 0-9 end with a greedy 500, the median reaching a 475 training mean in ~290
    # episodes.
    "CartPole-v1": dict(
        episodes=400, alpha="log(0.1, 25)", epsilon="log(0.01, 25)", gamma=1.0,
        bins=[1, 1, 6, 3], low=[-2.4, -0.5, -0.2095, -0.8727],
        high=[2.4, 0.5, 0.2095, 0.8727]),
}


def default_config(env_id):
    """The :class:`TabularConfig` a user gets for ``env_id`` with no other setting."""
    return TabularConfig(env=env_id, **RECIPES.get(env_id, {}))
