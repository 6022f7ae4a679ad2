"""Tabular Q-learning and its exact reference, value iteration.

Q-learning (Watkins 1989; Sutton & Barto 2018, section 6.5, "Q-learning: Off-policy TD
Control") learns Q* from experience alone:

    Q(s, a) <- Q(s, a) + alpha * (r + gamma * (1 - terminated) * max_a' Q(s', a') - Q(s, a))

acting epsilon-greedily: a random action with probability ``epsilon``, else the greedy one
(ties broken at random, so an all-zero table does not always pick action 0).

Value iteration (Sutton & Barto, section 4.4) applies the *same* target to every
state-action at once, using the env's model instead of samples, until nothing changes. That
gives the exact Q* that the tests hold Q-learning to.

>>> from qlearn.envs import RobotArmEnv
>>> env = RobotArmEnv(width=3, height=1, target=(2, 0))
>>> q_star = value_iteration(env, gamma=0.9)
>>> q_star[1, 0].round(3)    # at x=1: up, right, down, left
array([-1. ,  0. , -1. , -2.9])

Up and down bump the wall: -1 now, then V*(1) = 0. Left: -2 now, then V*(0) = -1 + 0.9 * 0.
>>> result = train(env, episodes=50, alpha=0.5, gamma=0.9, epsilon=0.2, seed=0)
>>> bool(np.allclose(result.q[1, 0, 1], q_star[1, 0, 1]))   # "right" learned exactly
True
"""

import math
from dataclasses import dataclass, field

import numpy as np
from gymnasium import spaces

from qlearn.bellman import q_update, td_target
from qlearn.config import check_in, check_positive_int, doc
from qlearn.schedules import check_range, parse
from qlearn.snapshot import EpisodeTape, TrainingDiverged


def q_table_shape(env):
    """``(*n_states_per_axis, n_actions)`` for a Discrete/MultiDiscrete observation space."""
    obs, act = env.observation_space, env.action_space
    if not isinstance(act, spaces.Discrete):
        raise ValueError(f"tabular Q-learning needs a Discrete action space; got {act}")
    if isinstance(obs, spaces.Discrete):
        return (int(obs.n), int(act.n))
    if isinstance(obs, spaces.MultiDiscrete) and obs.nvec.ndim == 1:
        return (*(int(n) for n in obs.nvec), int(act.n))
    raise ValueError(f"tabular Q-learning needs a Discrete or MultiDiscrete observation "
                     f"space; got {obs}. Wrap a Box observation with "
                     "qlearn.envs.DiscretizeObservation")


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
    return lambda obs: int(np.argmax(q[tuple(np.atleast_1d(obs))]))


@dataclass
class TabularResult:
    """What :func:`train` returns."""
    q: np.ndarray                                   # the learned table, (*S, n_actions)
    visits: np.ndarray                              # N(s, a): updates of each entry
    returns: list = field(default_factory=list)     # undiscounted return of each episode
    lengths: list = field(default_factory=list)     # steps in each episode
    env_steps: int = 0                              # total env steps taken
    snapshot: tuple | None = None                   # (arrays, meta) if stopped early


def train(env, episodes, *, alpha, gamma, epsilon, seed, terminal_penalty=0.0,
          progress=None, stop=None, resume=None):
    """Q-learning for ``episodes`` episodes with epsilon-greedy exploration.

    Args:
        env: a gymnasium env with Discrete/MultiDiscrete observations and Discrete actions.
        episodes: number of episodes (> 0).
        alpha: step size in (0, 1]: a float, a schedule spec, or a callable of the episode.
        gamma: discount factor in [0, 1].
        epsilon: exploration rate in [0, 1]: a float, spec or callable of the episode.
        seed: seeds the first ``env.reset`` and the exploration generator: same seed,
            same numbers.
        terminal_penalty: added to the reward of *terminated* steps only (the tutorial's
            -10 when the pole falls); 0 by default. Never applied on truncation, which is
            not a failure. Returns are recorded without it.
        progress: optional ``progress(info)`` called after every episode with a dict of
            ``episode``, ``return``, ``length``, ``env_steps``, ``epsilon``.
        stop, resume: as in :func:`qlearn.dqn.train`: stop after the current step when
            ``stop()`` is true, leaving ``result.snapshot``; continue from it exactly.
    """
    validate(episodes=episodes, alpha=alpha, gamma=gamma, epsilon=epsilon)
    alpha, epsilon = parse(alpha), parse(epsilon)
    rng = np.random.default_rng(seed)
    shape = q_table_shape(env)
    result = TabularResult(q=np.zeros(shape), visits=np.zeros(shape, dtype=np.int64))
    first, tape = 0, EpisodeTape()
    if resume is not None:
        first, tape, obs, ret, length = _restore(resume, env, rng, result)
    for episode in range(first, episodes):
        if resume is None or episode > first:
            obs, _ = tape.reset(env, seed=seed if episode == 0 else None)
            ret, length = 0.0, 0
        eps, a_t = epsilon(episode), alpha(episode)
        done = False
        while not done:
            action = epsilon_greedy(result.q[tuple(obs)], eps, rng)
            tape.record(action)
            next_obs, reward, terminated, truncated, _ = env.step(action)
            learn_reward = reward + terminal_penalty if terminated else reward
            # truncated is not passed: a time limit ends the episode, not the MDP
            td_error = q_update(result.q, obs, action, learn_reward, next_obs, terminated,
                                a_t, gamma)
            if not math.isfinite(td_error):
                raise TrainingDiverged(f"the TD error became {td_error} in episode "
                                       f"{episode + 1}; rewards this large need gamma < 1 "
                                       "or a smaller alpha", result)
            result.visits[tuple(obs) + (action,)] += 1
            ret, length = ret + reward, length + 1
            obs = next_obs                                 # easy to overlook
            done = terminated or truncated
            if not done and stop is not None and stop():
                result.snapshot = _snapshot(result, rng, tape, episode, result.env_steps + length)
                result.env_steps += length
                return result
        result.returns.append(ret)
        result.lengths.append(length)
        result.env_steps += length
        if progress is not None:
            progress({"episode": episode + 1, "return": ret, "length": length,
                      "env_steps": result.env_steps, "epsilon": eps})
        if stop is not None and stop() and episode + 1 < episodes:
            obs, _ = tape.reset(env)                        # the next episode's start
            result.snapshot = _snapshot(result, rng, tape, episode + 1, result.env_steps)
            return result
    return result


def _snapshot(result, rng, tape, episode, env_steps):
    tape_meta, actions = tape.state()
    arrays = {"q": result.q, "visits": result.visits,
              "returns": np.array(result.returns, np.float64),
              "lengths": np.array(result.lengths, np.int64), "episode_actions": actions}
    meta = {"episode": episode, "env_steps": env_steps, "rng": rng.bit_generator.state,
            "tape": tape_meta}
    return arrays, meta


def _restore(snapshot, env, rng, result):
    arrays, meta = snapshot
    result.q[...], result.visits[...] = arrays["q"], arrays["visits"]
    result.returns, result.lengths = arrays["returns"].tolist(), arrays["lengths"].tolist()
    tape, obs, ret, length = EpisodeTape.replay(env, meta["tape"], arrays["episode_actions"])
    result.env_steps = meta["env_steps"] - length
    rng.bit_generator.state = meta["rng"]
    return meta["episode"], tape, obs, ret, length


def evaluate(policy, env, episodes, seed):
    """Undiscounted return of each of ``episodes`` episodes of ``policy`` (``obs -> action``)
    with no exploration. The first reset uses ``seed``; later ones continue its stream."""
    check_positive_int("episodes", episodes)
    returns = []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed if i == 0 else None)
        ret, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(policy(obs))
            ret += reward
            done = terminated or truncated
        returns.append(ret)
    return np.array(returns)


def validate(*, episodes, alpha, gamma, epsilon):
    """Check hyperparameters up front with messages that name the bad value."""
    check_positive_int("episodes", episodes)
    check_in("gamma", gamma, 0, 1)
    check_range("alpha", parse(alpha), 0, 1, low_open=True)
    check_range("epsilon", parse(epsilon), 0, 1)


@dataclass
class TabularConfig:
    """Settings of ``python -m qlearn train tabular``; each field is also a ``--flag``."""
    env: str = doc("qlearn/RobotArm-v0", "gymnasium env id")
    env_kwargs: dict = doc({}, "keyword arguments for gymnasium.make")
    episodes: int = doc(500, "training episodes")
    alpha: str = doc("0.5", "step size: a number or a schedule of the episode, e.g. log(0.1, 25)")
    gamma: float = doc(0.9, "discount factor in [0, 1]")
    epsilon: str = doc("0.2", "exploration rate: a number or a schedule of the episode")
    seed: int = doc(0, "seed of the env resets and of exploration")
    terminal_penalty: float = doc(0.0, "added to the reward of terminated steps only "
                                       "(not truncation)")
    bins: list = doc([], "bins per observation dimension, for a Box observation")
    low: list = doc([], "lower edge of the bins per dimension")
    high: list = doc([], "upper edge of the bins per dimension")
    eval_episodes: int = doc(100, "greedy evaluation episodes at the end")

    def validate(self):
        validate(episodes=self.episodes, alpha=self.alpha, gamma=self.gamma,
                 epsilon=self.epsilon)
        check_positive_int("eval_episodes", self.eval_episodes)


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
