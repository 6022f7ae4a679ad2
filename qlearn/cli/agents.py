"""The agents ``python -m qlearn train AGENT`` can train, each one :class:`AgentKind` entry.

An entry says what is particular to one kind of agent (``tabular``: a Q-table; ``dqn``: a
network): its config class and per-env recipe, how to build its env and check the env's
spaces (and the memory it would need) before any file is written, its ``train``, which of
its parts a checkpoint keeps, and how to act from a checkpoint. Every field is a named
function of this file or of the textbook, so a reader can jump to it.
:mod:`qlearn.cli.experiment` does everything else the same way for every entry, and the
command line offers one ``train AGENT`` and ``sweep AGENT`` per entry.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from gymnasium.wrappers import TimeLimit

from qlearn import dqn, dynamic_programming, linear, tabular
from qlearn.envs import make
from qlearn.exploring.snapshots import TableSnapshots, default_every
from qlearn.noisy import mean_weights
from qlearn.schedules import parse as parse_schedule
from qlearn.tabular import q_table_shape, state_index


def _no_optimum(env):
    return None


def _no_notes(config):
    return []


def _nothing_more(result, arrays):
    return None


def _no_flags(parser):
    return None


def _no_watchers(config, options):
    return {}


def _tabular_flags(parser):
    parser.add_argument(
        "--snapshot-every",
        type=int,
        metavar="K",
        help="keep the Q-table every K episodes, for `python -m qlearn explore RUN`; 0 keeps "
        "none [default: about 100 over the run; a resumed run keeps its own]",
    )


def _tabular_watchers(config, options):
    """The table every K episodes (:mod:`qlearn.exploring.snapshots`), K from
    ``options["snapshot_every"]`` (0: none) or about 100 snapshots over the run."""
    every = options.get("snapshot_every")
    if every == 0:
        return {}
    if every is None:
        return {"snapshots": TableSnapshots(default_every(config.episodes), chosen=False)}
    return {"snapshots": TableSnapshots(every)}


def _tabular_budget_bound(config):  # and the linear agent's
    return None  # its schedules count episodes on their own clocks, never the budget


def _dqn_budget_bound(config):
    """Why a run of ``config`` stretched to a larger ``steps`` differs from one given that
    many from the start, or None: prioritized replay's beta rises to 1 over the budget."""
    if config.prioritized:
        return (
            "prioritized replay anneals beta to 1 over --steps (beta0 + (1 - beta0) * "
            "step / steps), so the steps already taken used a beta the longer budget would "
            "not have: the numbers differ from a run of that many steps from the start"
        )
    return None


@dataclass(frozen=True)
class AgentKind:
    """What the experiment layer needs to know about one kind of agent."""

    config: type  # its config dataclass
    default_config: Callable  # env id -> the recipe for that env
    make_env: Callable  # (config, render_mode) -> env, its spaces checked
    train: Callable  # (env, config, run=Run) -> result
    keeps: Callable  # result -> {name: part} that every checkpoint keeps
    empty: Callable  # (config, env) -> a result to load a checkpoint into
    policy: Callable  # result -> greedy policy, obs -> action
    q_values: Callable  # result -> (obs -> Q(s, .))
    log_every: int  # episodes between progress lines
    budget: str  # the config field that says how long training lasts ("episodes", "steps")
    # config -> why extending the budget of a run cannot match a longer run exactly, or None
    budget_bound: Callable
    optimal: Callable = _no_optimum  # env -> its optimal policy, None without a model
    notes: Callable = _no_notes  # config -> what to tell the user before training
    # (result, arrays) -> None: what a mid-run checkpoint holds beyond `keeps` that acting
    # needs (Double Q-learning's second table)
    after_load: Callable = _nothing_more
    add_flags: Callable = _no_flags  # parser -> None: the flags of this kind's watchers
    # (config, options) -> {name: watcher} that look on as it trains (Run's watchers);
    # options: the command line's, e.g. {"snapshot_every": 5}
    watchers: Callable = _no_watchers


NO_LIMIT_STEPS = 10_000  # a greedy policy that walks into a wall must still end
MAX_BYTES = 4 * 2**30  # refuse a replay buffer or network larger than this


def _tabular_env(config, render_mode=None):
    kwargs = dict(bins=config.bins, low=config.low, high=config.high)
    env = make(config.env, config.env_kwargs, render_mode=render_mode, **kwargs)
    if env.spec is not None and env.spec.max_episode_steps is None:
        env = TimeLimit(env, NO_LIMIT_STEPS)  # CliffWalking-v1 registers no time limit
    q_table_shape(env, tables=config.n_tables)
    return env


def _dqn_env(config, render_mode=None):
    if config.learning_starts >= config.steps:
        raise ValueError(
            f"learning_starts={config.learning_starts} >= steps={config.steps}: "
            "nothing would be learned; lower --learning-starts or raise --steps"
        )
    env = make(config.env, config.env_kwargs, render_mode=render_mode)
    obs_dim, n_actions = dqn.check_spaces(env)
    sizes = [obs_dim, *config.hidden, n_actions]
    weights = sum(a * b + b for a, b in zip(sizes, sizes[1:]))
    for what, flag, n_bytes in (
        # float32 obs and next_obs, then ~24 bytes of action, reward, terminated, discount
        ("replay buffer", "--buffer-size", config.buffer_size * (8 * obs_dim + 24)),
        # 4 bytes x (online, target, gradients, Adam's m and v)
        ("network", "--hidden", 20 * weights),
    ):
        if n_bytes > MAX_BYTES:
            raise ValueError(
                f"the {what} would need {n_bytes / 1e9:.1f} GB of memory; make it smaller ({flag})"
            )
    return env


def _tabular_empty(config, env):
    shape = q_table_shape(env)
    return tabular.TabularResult(np.zeros(shape), np.zeros(shape, np.int64))


def _tabular_after_load(result, arrays):
    """A stopped Double Q-learning run keeps q1 (as ``q``) and q2 apart, to resume; it acts
    greedily in their mean, as the finished run does (``TabularResult.q``)."""
    q2 = arrays.get("q2")
    if q2 is not None and q2.size:
        result.q[...] = (result.q + q2) / 2


def _dqn_empty(config, env):
    agent = dqn.DQNAgent(*dqn.check_spaces(env), config, np.random.default_rng(0))
    return dqn.DQNResult(agent, buffer=None)


def _tabular_notes(config):
    """What to tell a learner before training with ``config``: SARSA, Expected SARSA and
    their multi-step kin learn the values of the policy they follow (on-policy), so with
    epsilon ending at 1 they learn random play's values, and a greedy policy from those is
    rarely good. (The
    FrozenLake recipes explore at random throughout, which suits Q-learning: off-policy,
    it learns Q* from any behaviour that visits every state-action.)"""
    if config.algorithm in ("sarsa", "expected_sarsa", "n_step_sarsa", "sarsa_lambda"):
        final = parse_schedule(config.epsilon)(config.episodes - 1)
        if final >= 1.0:
            return [
                f"{config.algorithm} learns the values of the policy it follows, and "
                f"epsilon={config.epsilon} still acts at random at the last episode: it "
                "learns what random play is worth, and the greedy policy of those values "
                "is rarely good. Q-learning (the default) learns Q* even from random play; "
                "for an on-policy learner try --epsilon 0.1"
            ]
    return []


def _tabular_keeps(result):
    return {"q": result.q, "visits": result.visits}


def _tabular_policy(result):
    return tabular.greedy_policy(result.q)


def _tabular_q_values(result):
    def q_values(obs):
        return result.q[state_index(obs)]

    return q_values


def _dqn_keeps(result):
    return {"agent": result.agent}


def _dqn_policy(result):
    return result.agent.greedy_action  # a noisy net acts greedily on its mean weights


def _dqn_q_values(result):
    def q_values(obs):  # a noisy net's on the mean weights it acts on, not a noise sample
        with mean_weights(result.agent.online):
            return result.agent.q_values(obs[None])[0]

    return q_values


def _linear_env(config, render_mode=None):
    env = make(config.env, config.env_kwargs, render_mode=render_mode)
    linear.make_coder(env, config)  # a non-Box or unbounded observation is refused here
    return env


def _linear_empty(config, env):
    coder = linear.make_coder(env, config)
    return linear.LinearResult(np.zeros((int(env.action_space.n), coder.n_features)), coder)


def _linear_keeps(result):
    return {"w": result.w}


def _linear_policy(result):
    return linear.greedy_policy(result.w, result.coder)


def _linear_q_values(result):
    encode, value, _ = linear.feature_map(result.coder)  # tiles or Fourier

    def q_values(obs):
        return value(result.w, encode(obs))

    return q_values


AGENTS = {
    "tabular": AgentKind(
        tabular.TabularConfig,
        tabular.default_config,
        _tabular_env,
        tabular.train,
        keeps=_tabular_keeps,
        empty=_tabular_empty,
        policy=_tabular_policy,
        q_values=_tabular_q_values,
        log_every=100,
        budget="episodes",
        budget_bound=_tabular_budget_bound,
        optimal=dynamic_programming.optimal_policy,
        notes=_tabular_notes,
        after_load=_tabular_after_load,
        add_flags=_tabular_flags,
        watchers=_tabular_watchers,
    ),
    "dqn": AgentKind(
        dqn.DQNConfig,
        dqn.default_config,
        _dqn_env,
        dqn.train,
        keeps=_dqn_keeps,
        empty=_dqn_empty,
        policy=_dqn_policy,
        q_values=_dqn_q_values,
        log_every=20,
        budget="steps",
        budget_bound=_dqn_budget_bound,
    ),
    "linear": AgentKind(
        linear.LinearConfig,
        linear.default_config,
        _linear_env,
        linear.train,
        keeps=_linear_keeps,
        empty=_linear_empty,
        policy=_linear_policy,
        q_values=_linear_q_values,
        log_every=50,
        budget="episodes",
        budget_bound=_tabular_budget_bound,  # its schedules count episodes, not the budget
    ),
}


def agent_kind(name):
    """The entry for ``name``, or a one-line error naming the valid ones."""
    if name not in AGENTS:
        raise ValueError(f"unknown agent {name!r}; valid: {', '.join(AGENTS)}")
    return AGENTS[name]
