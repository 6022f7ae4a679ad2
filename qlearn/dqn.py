"""Deep Q-learning (Mnih et al. 2015) with the NumPy network, and its three variants as flags.

A network ``Q(s, .; theta)`` replaces the table. Each update samples a mini-batch from the
replay buffer and takes one gradient step on

    loss = mean_i (Q(s_i, a_i; theta) - y_i)^2                       (or Huber: ``loss``)
    y_i  = R_i + gamma^m * (1 - terminated_i) * max_a' Q(s'_i, a'; theta_target)

where ``R_i = sum_{k<m} gamma^k r_{t+k}`` sums ``m = n_step`` rewards (fewer at an episode's
end; ``n_step=1`` is Mnih et al.'s one-step target) and ``theta_target`` is a lagged copy of
``theta`` (the *target network*), synced every ``target_update_every`` steps so that the
target does not move with every step it chases. The target comes from
:func:`qlearn.bellman.td_target`; this file never writes one of its own.

Variants (each a flag on the same agent):

- ``double=True``: van Hasselt et al. 2016, ``y`` from :func:`qlearn.bellman.double_td_target`;
  the online net picks ``a'``, the target net values it.
- ``dueling=True``: Wang et al. 2016, the last layer is a :class:`qlearn.nn.DuelingHead`.
- ``prioritized=True``: Schaul et al. 2016, :class:`qlearn.prioritized.PrioritizedReplayBuffer`;
  the loss is weighted by the importance weights and priorities follow the new TD errors.

Where the defaults come from (``DQNConfig``; measured in benchmarks/dqn_cartpole.py):

- From Stable-Baselines3's RL-Zoo recipe for CartPole-v1: Adam at lr 2.3e-3, batch 64, a
  100k buffer, 1,000 steps of collection first, gamma 0.99, training in bursts of 128
  gradient steps every 256 env steps with the target synced once per burst, epsilon from
  1 to 0.04 over the first 8,000 steps, gradient-norm clipping at 10.
- Ours, measured in that recipe before n-step returns were added (seeds reaching a
  greedy 475): PyTorch's default weight init (5 of 6 seeds, He init 4 of 6); MSE instead
  of Huber (8 of 10 seeds, Huber 2 of 10); a 64-64 network instead of 256-256 (8x
  cheaper per update in NumPy; 128-128 also gave 8 of 10). Then 20-step returns
  (Sutton & Barto 2018, ch. 7; Hessel et al. 2018): 19 of seeds 0-19, against 12, and 20
  of fresh seeds 20-39. Without them the failing runs balance the pole but let the cart
  drift off the track: with ~200 target syncs in 50k steps, one-step backups cannot carry
  the end of an episode back the ~150 steps over which the drift builds up. The n-step
  returns are uncorrected for exploration, so they are biased toward the epsilon-greedy
  policy's values: fine here, but set ``n_step=1`` when the fixed point must be exactly Q*.

Where that departs from Mnih et al. 2015 (an Atari recipe): an MLP on the 4-d state
instead of a conv net on frames; Adam instead of RMSProp; a 100k buffer instead of 1M;
epsilon annealed over 8k steps instead of 1M, to 0.04 instead of 0.1; the target synced
every 256 env steps instead of 10k; bursts of updates instead of one every 4 steps;
n-step returns; gradient-norm clipping in place of clipping the error term; no reward
clipping or frame skip.
"""

import math
import time
from dataclasses import dataclass, field

import numpy as np
from gymnasium import spaces

from qlearn.bellman import double_td_target, td_target
from qlearn.config import check_in, check_positive_int, doc
from qlearn.losses import huber_loss, mse_loss
from qlearn.nn import MLP, hard_update, load_state_dict, soft_update, state_dict
from qlearn.optim import Adam, clip_grad_norm
from qlearn.prioritized import PrioritizedReplayBuffer
from qlearn.replay import NStep, ReplayBuffer
from qlearn.schedules import check_range, parse
from qlearn.snapshot import EpisodeTape, TrainingDiverged
from qlearn.tabular import evaluate


@dataclass
class DQNConfig:
    """Settings of ``python -m qlearn train dqn``; the defaults solve CartPole-v1 in 50k
    env steps (benchmarks/dqn_cartpole.py). Each field is also a ``--flag``."""
    env: str = doc("CartPole-v1", "gymnasium env id (Box observation, Discrete actions)")
    env_kwargs: dict = doc({}, "keyword arguments for gymnasium.make")
    steps: int = doc(50_000, "total env steps")
    seed: int = doc(0, "seed of the network init, exploration, replay and env resets")
    lr: str = doc("2.3e-3", "Adam learning rate: a number or a schedule of the env step")
    batch_size: int = doc(64, "transitions per gradient step")
    buffer_size: int = doc(100_000, "replay capacity (transitions)")
    gamma: float = doc(0.99, "discount factor in [0, 1]")
    learning_starts: int = doc(1_000, "env steps of pure collection before the first update")
    train_every: int = doc(256, "env steps between bursts of updates")
    gradient_steps: int = doc(128, "gradient steps per burst")
    n_step: int = doc(20, "n-step returns: rewards summed over n steps before bootstrapping")
    target_update_every: int = doc(256, "env steps between target-network syncs")
    tau: float = doc(1.0, "target sync: 1.0 copies; < 1 is Polyak averaging, "
                          "target <- (1 - tau) target + tau online")
    epsilon: str = doc("linear(1.0, 0.04, 8000)", "exploration schedule of the env step")
    loss: str = doc("mse", "'mse' or 'huber'")
    grad_clip: float = doc(10.0, "max global gradient norm (0 disables clipping)")
    hidden: list = doc([64, 64], "hidden layer sizes")
    init: str = doc("pytorch", "weight init: 'pytorch', 'he' or 'glorot' (see qlearn.nn.Dense)")
    double: bool = doc(False, "Double DQN targets (van Hasselt et al. 2016)")
    dueling: bool = doc(False, "dueling head (Wang et al. 2016)")
    prioritized: bool = doc(False, "prioritized replay (Schaul et al. 2016)")
    per_alpha: float = doc(0.6, "prioritized replay: priority exponent alpha")
    per_beta0: float = doc(0.4, "prioritized replay: initial importance exponent, annealed to 1")
    per_eps: float = doc(1e-6, "prioritized replay: eps in p = |delta| + eps")
    terminal_penalty: float = doc(0.0, "added to the reward of terminated steps only "
                                       "(not truncation)")
    eval_episodes: int = doc(100, "greedy evaluation episodes at the end")

    def validate(self):
        for name in ("steps", "batch_size", "buffer_size", "train_every", "gradient_steps",
                     "n_step", "target_update_every", "eval_episodes"):
            check_positive_int(name, getattr(self, name))
        if isinstance(self.learning_starts, bool) or not isinstance(self.learning_starts, int) \
                or self.learning_starts < 0:
            raise ValueError(f"learning_starts={self.learning_starts!r} must be an integer >= 0")
        check_in("gamma", self.gamma, 0, 1)
        check_range("lr", parse(self.lr), 0, float("inf"), low_open=True,
                    horizon=(0, self.steps // 2, max(self.steps - 1, 0)))
        check_in("tau", self.tau, 0, 1, low_open=True)
        check_in("grad_clip", self.grad_clip, 0, float("inf"))
        check_range("epsilon", parse(self.epsilon), 0, 1)
        if self.loss not in ("huber", "mse"):
            raise ValueError(f"loss={self.loss!r}; valid: 'huber', 'mse'")
        if not self.hidden or any(not isinstance(h, int) or h < 1 for h in self.hidden):
            raise ValueError(f"hidden={self.hidden!r} must be a non-empty list of positive "
                             "integers")
        check_in("per_alpha", self.per_alpha, 0, 1)
        check_in("per_beta0", self.per_beta0, 0, 1)


def check_spaces(env):
    """DQN needs a flat ``Box`` observation and a ``Discrete`` action space."""
    obs, act = env.observation_space, env.action_space
    if not isinstance(act, spaces.Discrete):
        raise ValueError(f"DQN needs a Discrete action space; {env.spec.id if env.spec else env} "
                         f"has {act}")
    if not isinstance(obs, spaces.Box) or len(obs.shape) != 1:
        raise ValueError(f"DQN needs a 1-D Box observation; got {obs} (wrap a grid env in "
                         "qlearn.envs.OneHotObservation)")
    return obs.shape[0], int(act.n)


class DQNAgent:
    """An online network, its target copy and Adam. ``rng`` draws the initial weights and
    the exploration."""

    def __init__(self, obs_dim, n_actions, config, rng):
        sizes = [obs_dim, *config.hidden, n_actions]
        self.config, self.rng, self.n_actions = config, rng, n_actions
        self.online = MLP(sizes, rng=rng, init=config.init, dueling=config.dueling)
        self.target = MLP(sizes, rng=rng, init=config.init, dueling=config.dueling)
        hard_update(self.target.params, self.online.params)
        self.lr_schedule = parse(config.lr)
        self.optimizer = Adam(self.online.params, lr=self.lr_schedule(0))
        self.loss_fn = huber_loss if config.loss == "huber" else mse_loss
        self.td_errors = None                          # of the last update, for priorities

    def q_values(self, obs_batch):
        """``Q(s, .)`` of the online network, ``(B, n_actions)``."""
        return self.online.forward(np.asarray(obs_batch, np.float32))

    def act(self, obs, epsilon=0.0):
        """Epsilon-greedy on the online network; ``epsilon=0`` is greedy."""
        if epsilon > 0.0 and self.rng.random() < epsilon:
            return int(self.rng.integers(self.n_actions))
        return int(self.online.forward(obs).argmax())   # .argmax(): np.argmax costs more

    def targets(self, batch):
        """The TD targets ``y`` (B,) the update regresses Q(s, a) on, from the target net."""
        gamma = self.config.gamma if batch.discount is None else batch.discount  # n-step: gamma^m
        next_q_target = self.target.forward(batch.next_obs)                   # (B, A)
        if self.config.double:
            next_q_online = self.online.forward(batch.next_obs)               # (B, A)
            return double_td_target(batch.reward, next_q_online, next_q_target,
                                    batch.terminated, gamma)
        return td_target(batch.reward, next_q_target, batch.terminated, gamma)

    def update(self, batch):
        """One gradient step on the batch; returns the loss."""
        y = self.targets(batch)                                               # (B,)
        q = self.online.forward(batch.obs)           # (B, A); after targets(): its cache is used
        rows = np.arange(len(y))
        q_sa = q[rows, batch.action]                                          # (B,)
        loss, dq_sa = self.loss_fn(q_sa, y, weights=batch.weights)
        dq = np.zeros_like(q)
        dq[rows, batch.action] = dq_sa               # only the taken actions get a gradient
        self.online.backward(dq)
        if self.config.grad_clip > 0:
            clip_grad_norm(self.online.grads, self.config.grad_clip)
        self.optimizer.step(self.online.grads)
        self.td_errors = y - q_sa
        return loss

    def sync_target(self):
        if self.config.tau >= 1.0:
            hard_update(self.target.params, self.online.params)
        else:
            soft_update(self.target.params, self.online.params, self.config.tau)


@dataclass
class DQNResult:
    """What :func:`train` returns."""
    agent: DQNAgent
    buffer: ReplayBuffer                            # the replay memory at the end
    returns: list = field(default_factory=list)     # undiscounted return of each finished episode
    lengths: list = field(default_factory=list)     # steps of each finished episode
    losses: list = field(default_factory=list)      # loss of each gradient step
    env_steps: int = 0
    wall_seconds: float = 0.0
    snapshot: tuple | None = None                   # (arrays, meta) if stopped early


def train(env, config, seed=None, progress=None, callback=None, stop=None, resume=None):
    """Train a DQN agent on ``env`` for ``config.steps`` env steps.

    ``seed`` (default ``config.seed``) seeds the one generator behind the weights,
    exploration and replay sampling, and the first ``env.reset``. ``progress(info)`` is
    called at every episode end; ``callback(step, agent)`` after every env step (the
    benchmark's periodic evaluation). If ``stop()`` turns true the loop ends after that
    step and ``result.snapshot`` holds everything needed to continue; pass it back as
    ``resume`` (with a fresh env) and the run ends with exactly the numbers it would have
    had uninterrupted. Raises :class:`qlearn.snapshot.TrainingDiverged` on a non-finite
    loss.
    """
    config.validate()
    seed = config.seed if seed is None else seed
    obs_dim, n_actions = check_spaces(env)
    rng = np.random.default_rng(seed)
    agent = DQNAgent(obs_dim, n_actions, config, rng)
    n_step = NStep(config.n_step, config.gamma) if config.n_step > 1 else None
    store_discount = n_step is not None                  # n-step transitions carry gamma^m
    if config.prioritized:
        buffer = PrioritizedReplayBuffer(config.buffer_size, (obs_dim,), rng=rng,
                                         alpha=config.per_alpha, eps=config.per_eps,
                                         store_discount=store_discount)
    else:
        buffer = ReplayBuffer(config.buffer_size, (obs_dim,), rng=rng,
                              store_discount=store_discount)
    epsilon = parse(config.epsilon)
    result = DQNResult(agent, buffer)
    t0 = time.perf_counter()

    if resume is None:
        start, tape = 0, EpisodeTape()
        obs, _ = tape.reset(env, seed=seed)
        episode_return, episode_length = 0.0, 0
    else:
        start, tape, obs, episode_return, episode_length = _restore(resume, env, rng, result,
                                                                    n_step)
    for step in range(start, config.steps):
        eps = epsilon(step)
        action = agent.act(obs, eps)
        tape.record(action)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        learn_reward = reward + config.terminal_penalty if terminated else reward
        # Store the real next_obs even at a truncation, and only `terminated` as "done":
        # a time limit must not teach the agent that the state after it is worthless.
        if n_step is None:
            buffer.add(obs, action, learn_reward, next_obs, terminated)
        else:
            for transition in n_step.push(obs, action, learn_reward, next_obs, terminated,
                                          terminated or truncated):
                buffer.add(*transition)
        obs = next_obs                                              # easy to overlook
        episode_return += reward
        episode_length += 1
        if terminated or truncated:
            result.returns.append(episode_return)
            result.lengths.append(episode_length)
            if progress is not None:
                progress({"episode": len(result.returns), "return": episode_return,
                          "length": episode_length, "env_steps": step + 1, "epsilon": eps})
            obs, _ = tape.reset(env)
            episode_return, episode_length = 0.0, 0

        # len(buffer): with n-step returns the first transition arrives n steps late
        if step >= config.learning_starts and step % config.train_every == 0 and len(buffer):
            agent.optimizer.lr = agent.lr_schedule(step)
            beta = config.per_beta0 + (1.0 - config.per_beta0) * step / config.steps  # PER: -> 1
            for _ in range(config.gradient_steps):
                if config.prioritized:
                    batch = buffer.sample(config.batch_size, beta)
                else:
                    batch = buffer.sample(config.batch_size)
                loss = agent.update(batch)
                if not math.isfinite(loss):
                    result.env_steps = step + 1
                    hint = ("" if config.grad_clip
                            else ", and gradient clipping is off (grad_clip=0)")
                    raise TrainingDiverged(
                        f"the loss became {loss} at env step {step + 1} (gradient step "
                        f"{len(result.losses) + 1}); the learning rate ({config.lr}) is "
                        f"probably too high{hint}", result)
                result.losses.append(loss)
                if config.prioritized:
                    buffer.update_priorities(batch.indices, agent.td_errors)
        if (step + 1) % config.target_update_every == 0:
            agent.sync_target()
        if callback is not None:
            callback(step + 1, agent)
        if stop is not None and stop() and step + 1 < config.steps:
            result.env_steps = step + 1
            result.snapshot = _snapshot(result, rng, tape, step + 1, n_step)
            break
    else:
        result.env_steps = config.steps
    result.wall_seconds = time.perf_counter() - t0
    return result


def _snapshot(result, rng, tape, step, n_step=None):
    """Everything :func:`train` needs to continue from ``step``, as (arrays, meta)."""
    tape_meta, actions = tape.state()
    pending = list(n_step.pending) if n_step is not None else []
    obs_dim = result.buffer.obs.shape[1:]
    arrays = agent_arrays(result.agent)
    arrays |= {f"buffer.{k}": v for k, v in result.buffer.state().items()}
    arrays |= {"returns": np.array(result.returns, np.float64),
               "lengths": np.array(result.lengths, np.int64),
               "losses": np.array(result.losses, np.float64), "episode_actions": actions,
               "pending.obs": np.array([o for o, _, _ in pending],
                                       np.float32).reshape(-1, *obs_dim),
               "pending.action": np.array([a for _, a, _ in pending], np.int64),
               "pending.reward": np.array([r for _, _, r in pending], np.float64)}
    meta = {"step": step, "rng": rng.bit_generator.state, "tape": tape_meta}
    return arrays, meta


def _restore(snapshot, env, rng, result, n_step=None):
    arrays, meta = snapshot
    if n_step is not None:
        n_step.pending.extend(zip(arrays["pending.obs"], arrays["pending.action"].tolist(),
                                  arrays["pending.reward"].tolist()))
    load_agent_arrays(result.agent, arrays)
    result.buffer.load_state({k[7:]: v for k, v in arrays.items() if k.startswith("buffer.")})
    result.returns = arrays["returns"].tolist()
    result.lengths = arrays["lengths"].tolist()
    result.losses = arrays["losses"].tolist()
    tape, obs, episode_return, episode_length = EpisodeTape.replay(env, meta["tape"],
                                                                   arrays["episode_actions"])
    rng.bit_generator.state = meta["rng"]         # after replay, which draws nothing from it
    return meta["step"], tape, obs, episode_return, episode_length


def greedy_evaluate(agent, env, episodes, seed):
    """Returns of ``episodes`` greedy episodes (no exploration), first reset at ``seed``."""
    return evaluate(lambda obs: agent.act(obs, 0.0), env, episodes, seed)


def agent_arrays(agent):
    """Everything that defines a trained agent, as named arrays for a checkpoint."""
    return (state_dict(agent.online, "online.") | state_dict(agent.target, "target.")
            | {f"adam.{k}": v for k, v in agent.optimizer.state().items()})


def load_agent_arrays(agent, arrays):
    """The inverse of :func:`agent_arrays`, into an existing agent (names and shapes are
    checked; a mismatch raises :class:`qlearn.checkpoint.CheckpointError`)."""
    load_state_dict(agent.online, arrays, "online.")
    load_state_dict(agent.target, arrays, "target.")
    agent.optimizer.load_state({k[5:]: v for k, v in arrays.items() if k.startswith("adam.")})


def agent_from_arrays(arrays, config, obs_dim, n_actions):
    """A :class:`DQNAgent` rebuilt from a checkpoint saved by :func:`agent_arrays`."""
    agent = DQNAgent(obs_dim, n_actions, config, np.random.default_rng(0))
    load_agent_arrays(agent, arrays)
    return agent


def q_estimate_vs_return(agent, env, episodes, seed, horizon=100):
    """How far the agent's value estimates are from what its greedy policy really earns.

    Runs greedy episodes and, for each of the first ``horizon`` steps, compares the
    predicted ``Q(s_t, a_t)`` with the discounted return actually collected from ``t`` on.
    Returns ``(mean predicted Q, mean realised return)``; a positive difference is
    overestimation. (Episodes cut by a time limit make the realised return slightly short;
    keeping ``t`` below ``horizon`` keeps that error under ``gamma ** (T - horizon)``.)
    """
    gamma, predicted, realised = agent.config.gamma, [], []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        qs, rewards, done = [], [], False
        while not done:
            q = agent.q_values(obs[None])[0]
            action = int(q.argmax())
            qs.append(float(q[action]))
            obs, reward, terminated, truncated, _ = env.step(action)
            rewards.append(reward)
            done = terminated or truncated
        g, returns_to_go = 0.0, []
        for r in reversed(rewards):
            g = r + gamma * g
            returns_to_go.append(g)
        returns_to_go.reverse()
        predicted += qs[:horizon]
        realised += returns_to_go[:horizon]
    return float(np.mean(predicted)), float(np.mean(realised))
