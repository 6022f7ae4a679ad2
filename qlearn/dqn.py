"""Deep Q-learning (Mnih et al. 2015) with the NumPy network, and its three variants as flags.

A network ``Q(s, .; theta)`` replaces the table. Each update samples a mini-batch from the
replay buffer and takes one gradient step on

    loss = mean_i (Q(s_i, a_i; theta) - y_i)^2                       (or Huber: ``loss``)
    y_i  = R_i + gamma^m * (1 - terminated_i) * max_a' Q(s'_i, a'; theta_target)

where ``R_i = sum_{k<m} gamma^k r_{t+k}`` sums ``m = n_step`` rewards (fewer at an episode's
end; ``n_step=1`` is Mnih et al.'s one-step target) and ``theta_target`` is a lagged copy of
``theta`` (the *target network*), synced every ``target_update_every`` steps so that the
target does not move with every step it chases (``target_update_every=0`` removes it: each
gradient step bootstraps on the online net itself, as in benchmarks/deadly_triad.py). The
target comes from :func:`qlearn.bellman.td_target`; this file never writes one of its own.

Variants (each a flag on the same agent):

- ``double=True``: van Hasselt et al. 2016, ``y`` from :func:`qlearn.bellman.double_td_target`;
  the online net picks ``a'``, the target net values it.
- ``dueling=True``: Wang et al. 2016, the last layer is a :class:`qlearn.nn.DuelingHead`.
- ``prioritized=True``: Schaul et al. 2016, :class:`qlearn.prioritized.PrioritizedReplayBuffer`;
  the loss is weighted by the importance weights and priorities follow the new TD errors.
- ``noisy=True``: Fortunato et al. 2018, every linear layer a :class:`qlearn.noisy.NoisyDense`;
  epsilon-greedy is off, the online net draws new noise before each acting step, and the
  online and target nets each draw their own before each update; greedy evaluation uses
  the mean weights.
- ``distributional="c51"`` or ``"qr"``: Bellemare et al. 2017 / Dabney et al. 2018, a
  :mod:`qlearn.distributional` head; the target is a distribution
  (:func:`qlearn.distributional.distributional_target`) and the loss compares
  distributions; Double DQN picks a* by the online net's mean, and prioritized replay's
  priorities come from the loss.

``rainbow=True`` (``--rainbow``) is all six at once with Hessel et al. 2018's settings
scaled to classic control, :data:`qlearn.envs.recipes.RAINBOW`, put over the env's recipe
by :func:`default_config` (and by the command line, under any flag given with it).

The defaults (:class:`DQNConfig`, every field also a ``--flag``, checked once when built)
are the CartPole-v1 recipe; ``qlearn.envs.recipes.DQN`` holds what other envs change. They
are Stable-Baselines3's RL-Zoo recipe (Adam at lr 2.3e-3, batch 64, bursts of 128 gradient
steps every 256 env steps, epsilon 1 -> 0.04 over 8,000 steps, gradient-norm clipping at 10)
with PyTorch's weight init, MSE, a 64-64 network and 20-step returns, each measured in
benchmarks/dqn_cartpole.py; how each was chosen, and where this departs from Mnih et al.
2015, is in benchmarks/README.md. The n-step returns are uncorrected for exploration, so
biased toward the epsilon-greedy policy's values: set ``n_step=1`` when the fixed point must
be exactly Q*.

Rainbow's two other pieces (issue 27): ``noisy`` follows Fortunato et al. 2018 (sigma0 =
0.5, factorised noise) and sets epsilon to 0; ``distributional="c51"`` uses Bellemare et
al.'s 51 atoms on [v_min, v_max] = [0, 100] (CartPole's reward 1 per step at gamma = 0.99
is worth at most 1 / (1 - 0.99) = 100; the paper's [-10, 10] is for Atari's clipped
rewards), and ``"qr"`` 25 quantiles (RL-Zoo's QR-DQN has 10 for CartPole and 25 for
Acrobot and MountainCar; Dabney et al.'s 200 makes each update ~40x dearer here:
benchmarks/README.md) with kappa = 1. ``--rainbow`` (recipes.RAINBOW) sets all six at once.
"""

import math
import time
from dataclasses import dataclass, field

import numpy as np
from gymnasium import spaces

from qlearn.dqn_agent import DQNAgent
from qlearn.envs.recipes import DQN as RECIPES  # noqa: F401 (qlearn.dqn.RECIPES: lessons, tests)
from qlearn.envs.recipes import dqn_settings
from qlearn.harness.config import check_fields, check_seed, configure, doc
from qlearn.harness.run import Run
from qlearn.prioritized import PrioritizedReplayBuffer
from qlearn.replay import NStep, ReplayBuffer
from qlearn.rollout import evaluate
from qlearn.schedules import parse

UNIT = dict(low=0, high=1)  # [0, 1]
FRACTION = dict(low=0, high=1, low_open=True)  # (0, 1]
POSITIVE = dict(low=0, low_open=True)  # > 0
INITS = ("pytorch", "he", "glorot")
DISTRIBUTIONAL = ("none", "c51", "qr")
EPSILON = "linear(1.0, 0.04, 8000)"  # the default schedule; a noisy agent replaces it by 0
EPSILONS = tuple(f"linear(1.0, {e}, {t})" for e in (0.02, 0.1) for t in (5000, 12000))


@dataclass
class DQNConfig:
    """Settings of ``python -m qlearn train dqn``; the defaults solve CartPole-v1 in 50k
    env steps on most seeds (benchmarks/dqn_cartpole.py), and CartPole's recipe trains them
    150k with the lr falling to a tenth (qlearn/envs/recipes.py). Each field is a ``--flag``."""

    env: str = doc("CartPole-v1", "gymnasium env id (Box observation, Discrete actions)")
    env_kwargs: dict = doc({}, "keyword arguments for gymnasium.make")
    steps: int = doc(50_000, "total env steps", low=1)
    seed: int = doc(0, "seeds the init, exploration, replay and env resets", low=0)
    lr: str = doc("2.3e-3", "Adam's lr, or a schedule", schedule=parse, high=math.inf, **POSITIVE)
    batch_size: int = doc(64, "transitions per gradient step", low=1)
    buffer_size: int = doc(100_000, "replay capacity (transitions)", low=1)
    gamma: float = doc(0.99, "discount factor in [0, 1]", low=0, high=1)
    learning_starts: int = doc(1_000, "env steps of pure collection before learning", low=0)
    train_every: int = doc(256, "env steps between bursts of updates", low=1)
    gradient_steps: int = doc(128, "gradient steps per burst", low=1)
    n_step: int = doc(20, "rewards summed over n steps before bootstrapping", low=1)
    target_update_every: int = doc(
        256, "env steps between target-network syncs (0: no target network)", low=0
    )
    tau: float = doc(1.0, "target <- (1 - tau) target + tau online; 1 copies", **FRACTION)
    epsilon: str = doc(EPSILON, "exploration schedule (noisy: 0)", schedule=parse, **UNIT)
    loss: str = doc(
        "mse", "'mse' or 'huber' (c51 and qr have their own)", choices=("mse", "huber")
    )
    grad_clip: float = doc(10.0, "max global gradient norm (0: no clipping)", low=0)
    hidden: list = doc([64, 64], "hidden layer sizes", items=int)
    init: str = doc("pytorch", "weight init (see qlearn.nn.Dense)", choices=INITS)
    double: bool = doc(False, "Double DQN targets (van Hasselt et al. 2016)")
    dueling: bool = doc(False, "dueling head (Wang et al. 2016)")
    prioritized: bool = doc(False, "prioritized replay (Schaul et al. 2016)")
    noisy: bool = doc(False, "noisy networks (Fortunato et al. 2018); epsilon-greedy off")
    sigma0: float = doc(0.5, "noisy networks: sigma = sigma0 / sqrt(fan-in)", low=0)
    distributional: str = doc("none", "'c51', 'qr' or 'none'", choices=DISTRIBUTIONAL)
    atoms: int = doc(51, "c51: atoms of the support", low=2)
    v_min: float = doc(0.0, "c51: the lowest return on the support")
    v_max: float = doc(100.0, "c51: the highest return (1 / (1 - gamma) for reward 1)")
    quantiles: int = doc(25, "qr: quantiles per action", low=1)
    kappa: float = doc(1.0, "qr: Huber threshold kappa (0: the plain quantile loss)", low=0)
    rainbow: bool = doc(
        False,
        "start from the Rainbow preset (qlearn.envs.recipes.RAINBOW: double, dueling, "
        "prioritized, n_step 3, noisy, c51); flags given with it win",
    )
    per_alpha: float = doc(0.6, "prioritized replay: priority exponent alpha", **UNIT)
    per_beta0: float = doc(0.4, "prioritized replay: importance exponent, -> 1", **UNIT)
    per_eps: float = doc(1e-6, "prioritized replay: eps in p = |delta| + eps", **POSITIVE)
    terminal_penalty: float = doc(0.0, "added to the reward of terminated steps only")
    eval_episodes: int = doc(100, "greedy evaluation episodes at the end", low=1)
    eval_every: int = doc(12_500, "env steps between greedy evaluations during training", low=1)

    def __post_init__(self):
        check_fields(self, horizon=self.steps if isinstance(self.steps, int) else 1)
        if self.distributional == "c51" and not self.v_min < self.v_max:
            raise ValueError(f"v_min={self.v_min!r} must be below v_max={self.v_max!r}")
        if self.noisy and self.epsilon == EPSILON:
            self.epsilon = "0"  # noisy networks explore by themselves
        elif self.noisy and str(self.epsilon).strip() not in ("0", "0.0"):
            raise ValueError(
                f"epsilon={self.epsilon!r} with noisy=True: noisy networks explore by "
                "themselves; leave epsilon at its default (it becomes 0) or set 0"
            )
        parts = (self.double, self.dueling, self.prioritized, self.noisy, self.distributional)
        if self.rainbow and parts == (False, False, False, False, "none"):
            raise ValueError(  # DQNConfig(rainbow=True) alone turns nothing on
                "rainbow=True with none of Rainbow's components on: the preset is "
                "applied by qlearn.dqn.default_config(env, rainbow=True) or --rainbow"
            )
        if not self.hidden or min(self.hidden) < 1:
            raise ValueError(
                f"hidden={self.hidden!r} must be a non-empty list of positive integers"
            )


SEARCH = dict(  # where `qlearn tune dqn` looks: RL-Zoo's DQN search, scaled down
    lr=("log", 1e-4, 1e-2),
    batch_size=("choice", (32, 64, 128, 256)),
    buffer_size=("choice", (10_000, 50_000, 100_000)),
    gamma=("choice", (0.95, 0.98, 0.99, 0.995, 0.999)),
    learning_starts=("choice", (0, 1_000, 5_000)),
    train_every=("choice", (1, 4, 16, 64, 256)),
    gradient_steps=("per", "train_every", (0.25, 0.5, 1.0)),
    n_step=("choice", (1, 3, 5, 10)),
    target_update_every=("choice", (1, 250, 1_000, 5_000)),
    epsilon=("choice", EPSILONS),
    loss=("choice", ("mse", "huber")),
    hidden=("choice", ([64, 64], [128, 128], [256, 256])),
)


def check_spaces(env):
    """DQN needs a flat ``Box`` observation and a ``Discrete`` action space."""
    obs, act = env.observation_space, env.action_space
    if not isinstance(act, spaces.Discrete):
        raise ValueError(
            f"DQN needs a Discrete action space; {env.spec.id if env.spec else env} has {act}"
        )
    if not isinstance(obs, spaces.Box) or len(obs.shape) != 1:
        raise ValueError(
            f"DQN needs a 1-D Box observation; got {obs} (wrap a grid env in "
            "qlearn.envs.OneHotObservation)"
        )
    return obs.shape[0], int(act.n)


@dataclass
class DQNResult:
    """What :func:`train` returns."""

    agent: DQNAgent
    buffer: ReplayBuffer  # the replay memory at the end
    returns: list = field(default_factory=list)  # undiscounted return of each finished episode
    lengths: list = field(default_factory=list)  # steps of each finished episode
    losses: list = field(default_factory=list)  # loss of each gradient step
    env_steps: int = 0
    wall_seconds: float = 0.0
    snapshot: tuple | None = None  # (arrays, meta) if stopped early


def train(
    env,
    config=None,
    seed=None,
    *,
    run=None,
    **settings,
):
    """Train a DQN agent on ``env`` for ``config.steps`` env steps.

    ``config`` is a :class:`DQNConfig` (keyword ``settings`` override its fields). ``seed``
    (default ``config.seed``) seeds the one generator behind the weights, exploration and
    replay sampling, and the first ``env.reset``. ``run`` is the
    :class:`qlearn.harness.run.Run` whose hooks the loop calls (a callback ``(env_steps,
    agent)`` each step, progress, stop, resume, periodic saves). Raises
    :class:`qlearn.harness.run.TrainingDiverged` on a non-finite loss.
    """
    config = configure(DQNConfig, config, settings)
    seed = config.seed if seed is None else seed
    check_seed("seed", seed)
    obs_dim, n_actions = check_spaces(env)
    if config.learning_starts >= config.steps:  # as the command line refuses it
        raise ValueError(
            f"learning_starts={config.learning_starts} >= steps={config.steps}: "
            "nothing would be learned; lower learning_starts or raise steps"
        )
    rng = np.random.default_rng(seed)
    agent = DQNAgent(obs_dim, n_actions, config, rng)
    buffer = make_buffer(config, obs_dim, rng)
    window = NStep(config.n_step, config.gamma)  # n_step=1: plain one-step transitions
    epsilon, lr = parse(config.epsilon), parse(config.lr)
    run = Run() if run is None else run
    start, obs = run.start(env, seed, rng=rng, agent=agent, buffer=buffer, window=window)
    hint = f"; the learning rate ({config.lr}) is probably too high" + (
        "" if config.grad_clip else ", and gradient clipping is off (grad_clip=0)"
    )
    t0 = time.perf_counter()
    for step in range(start, config.steps):
        eps = epsilon(step)
        action = agent.act(obs, eps)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        run.record(action, reward)
        learn_reward = reward + config.terminal_penalty if terminated else reward
        # Store the real next_obs even at a truncation, and only `terminated` as "done":
        # a time limit must not teach the agent that the state after it is worthless.
        for transition in window.push(
            obs, action, learn_reward, next_obs, terminated, done=terminated or truncated
        ):
            buffer.add(*transition)
        obs = next_obs  # easy to overlook
        if terminated or truncated:
            obs = run.end_episode(env, eps)
        # len(buffer): with n-step returns the first transition arrives n steps late
        if step >= config.learning_starts and step % config.train_every == 0 and len(buffer):
            beta = config.per_beta0 + (1.0 - config.per_beta0) * step / config.steps  # PER: -> 1
            step_lr = lr(step)  # one value per burst: the schedule is of the env step
            if config.prioritized:  # each batch's draw depends on the priorities so far
                for _ in range(config.gradient_steps):
                    batch = buffer.sample(config.batch_size, beta=beta)
                    loss, td_errors = agent.update(batch, step_lr)
                    run.record_loss(loss, hint)
                    buffer.update_priorities(batch.indices, td_errors)
            else:
                burst(agent, buffer, config, step_lr, run, hint)
        if config.target_update_every and (step + 1) % config.target_update_every == 0:
            agent.sync_target()
        if run.should_stop():
            break
    return DQNResult(
        agent,
        buffer,
        run.returns,
        run.lengths,
        run.losses,
        run.env_steps,
        time.perf_counter() - t0,
        run.snapshot,
    )


def burst(agent, buffer, config, lr, run, hint):
    """``config.gradient_steps`` updates on uniform replay, their batches drawn first.

    Neither the buffer nor the target network changes during a burst, so the TD targets
    of several batches can come from one target-network forward and one ``td_target``
    call instead of one per batch: the same targets for less Python and NumPy overhead.
    Double DQN's targets also need the online network, which every update changes, so
    they stay one batch at a time, and so do the targets of an agent without a target
    network (``target_update_every=0``), which bootstraps on the online net as it moves.
    """
    n, b = config.gradient_steps, config.batch_size
    batches = buffer.sample(b, n_batches=n)  # rows k*b on are batch k
    # Pieces of whole batches with at most 2**15 activations per layer (128 KB of
    # float32): whole CartPole runs with bigger pieces were slower (benchmarks/README.md,
    # "Where one run's time goes"), and from ~4,096 rows BLAS may switch to kernels that
    # round the last bit differently from one batch's.
    piece = b * max(1, 2**15 // (b * max(config.hidden)))
    y = None  # Double DQN and noisy nets: each update computes its own batch's targets
    if not (config.double or config.noisy or config.target_update_every == 0):
        pieces = range(0, n * b, piece)
        targets = agent.distributional_targets if agent.distributional else agent.targets
        y = np.concatenate([targets(batches.rows(i, i + piece)) for i in pieces])
    for k in range(0, n * b, b):
        loss, _ = agent.update(batches.rows(k, k + b), lr, None if y is None else y[k : k + b])
        run.record_loss(loss, hint)


MAX_BUFFER_BYTES = 4 * 2**30  # a replay buffer larger than this is refused up front


def make_buffer(config, obs_dim, rng):
    """Uniform or prioritized replay; every transition keeps its own gamma^m (n-step).
    A buffer that would need more than 4 GiB is refused before anything is allocated."""
    n_bytes = config.buffer_size * (8 * obs_dim + 24)  # float32 obs and next_obs, the rest
    if n_bytes > MAX_BUFFER_BYTES:
        raise ValueError(
            f"buffer_size={config.buffer_size}: the replay buffer would need "
            f"{n_bytes / 1e9:.1f} GB of memory; make it smaller"
        )
    if config.prioritized:
        return PrioritizedReplayBuffer(
            config.buffer_size,
            (obs_dim,),
            rng=rng,
            alpha=config.per_alpha,
            eps=config.per_eps,
            store_discount=True,
        )
    return ReplayBuffer(config.buffer_size, (obs_dim,), rng=rng, store_discount=True)


def greedy_evaluate(agent, env, episodes, seed):
    """Returns of ``episodes`` greedy episodes (no exploration; a noisy net's mean
    weights), first reset at ``seed``."""
    return evaluate(agent.greedy_action, env, episodes, seed)


def default_config(env_id, rainbow=False, distributional=None):
    """The :class:`DQNConfig` a user gets for ``env_id`` with no other setting, or with
    ``--rainbow`` / ``--distributional c51|qr`` (:func:`qlearn.envs.recipes.dqn_settings`:
    Rainbow's settings and the head's recipe over the env's, as the command line puts them).

    >>> c = default_config("Acrobot-v1", rainbow=True)
    >>> c.double, c.dueling, c.prioritized, c.n_step, c.noisy, c.distributional, c.epsilon
    (True, True, True, 3, True, 'c51', '0')
    >>> default_config("Acrobot-v1", distributional="qr").quantiles  # RL-Zoo's 25
    25
    """
    return DQNConfig(env=env_id, **dqn_settings(env_id, rainbow, distributional))
