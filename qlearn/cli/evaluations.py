"""Evaluation during training: greedy episodes every so often on held-out seeds, and the
best evaluation's weights kept beside the last (as Stable-Baselines3's ``EvalCallback``).

    python -m qlearn train dqn --env CartPole-v1 --eval-every 12500  # env steps for dqn
    python -m qlearn train tabular --env Taxi-v4 --eval-every 200    # episodes for tables
    python -m qlearn evaluate runs/dqn-CartPole-v1-seed0 --best      # the best weights

The training curve is of exploring episodes; what the agent can do is its greedy return.
Every ``config.eval_every`` env steps (DQN) or episodes (tabular, linear) the :class:`Evaluator`
runs ``EPISODES[agent]`` greedy episodes of the agent as it is, on envs of its own, from
seeds that neither training (``seed``) nor the final evaluation (``seed + 10000``) uses:
the same episodes at every evaluation, so that two evaluations differ only by the agent.
DQN's episode ``i`` starts from ``reset(seed=config.seed + VALIDATION_SEED_OFFSET + i)``,
on an env of its own, and all run side by side, one batched forward pass a step
(:func:`qlearn.rollout.evaluate_side_by_side`); a table's or a linear learner's episodes
are one env's, the first reset seeded ``config.seed + VALIDATION_SEED_OFFSET``, the rest
continuing its stream. Greedy acting draws no random number of the agent's, and the envs
are not the training env, so a run with evaluation learns exactly what it would without
(tests/test_evaluations.py).

How many episodes, and how often: the best weights are chosen among the evaluations, and
the more evaluations there are, the more chances a lucky few episodes have to choose
weights that do worse than the last (the winner's curse). On the default DQN CartPole run,
2 episodes every 6,250 steps chose, on seed 104, weights that score 429 where the last
score 480. With 10 episodes at each of 4 evaluations (every 12,500 steps), the expected
number of seeds of 20 on which the choice misses 475 while the last weights pass is 0.07,
against 0.23 to 0.43 with 2 episodes at each of 4 to 10 evaluations (benchmarks/
eval_oracle.py, seeds 200-219); it costs 5% of the run (benchmarks/eval_cost.py;
benchmarks/README.md, "Evaluation during training").

It is a :class:`qlearn.harness.run.Run` watcher: its rows and the best weights are part of
every snapshot, so a stopped run resumes with its evaluations, exactly (each evaluation
resets its envs from their seeds: nothing else to keep). The run folder gets
``evaluations.csv`` (``step, mean, std, episodes``: ``step`` counts env steps for every
agent) and ``best.npz``, which ``evaluate --best`` and ``play --best`` load: the weights of
the highest mean (the latest of equal ones), or at the end of a finished run the last
weights, if they do at least as well at the :meth:`Evaluator.last_look`.

The last look: the highest of several noisy means is biased upward, so the best
evaluation's weights can be worse than the last weights even where their validation mean
was higher (seed 507 of the CartPole recipe: 472.5 on the test episodes, the last weights
487.9; benchmarks/README.md, "A recipe that learns on every seed"). At the end of a run
whose best evaluation is not its last weights, both are scored on the same fresh episodes,
which chose neither (from ``seed + LAST_LOOK_SEED_OFFSET``), and best.npz keeps the better.
"""

import csv
import io

import numpy as np
from gymnasium.wrappers import TimeLimit

from qlearn import linear
from qlearn.cli.agents import NO_LIMIT_STEPS, agent_kind
from qlearn.harness import checkpoint
from qlearn.harness.run import arrays_of, load_arrays
from qlearn.rollout import evaluate, evaluate_side_by_side
from qlearn.tabular import greedy_policy

VALIDATION_SEED_OFFSET = 20_000  # evaluations during training: not the final's 10000
LAST_LOOK_SEED_OFFSET = 30_000  # the last look's episodes: neither validation's nor the test's
# greedy episodes per evaluation (SB3's default is 5). DQN: 10, side by side, at the 4
# evaluations of DQNConfig's CartPole run (eval_every 12,500 of 50,000 steps) cost it 5.0% of
# its CPU time (2 at 8, one after another: 2.4%); 20 of 5 one after another cost 23%
# (benchmarks/eval_cost.py; benchmarks/README.md, "Evaluation during training")
# linear: 5, at its recipes' 6-10 evaluations, cost 5.0-5.7% of a run (eval_cost.py)
EPISODES = {"dqn": 10, "tabular": 10, "linear": 5}
COLUMNS = ("step", "mean", "std", "episodes")
# an env with no time limit of its own (CliffWalking) is cut at this many steps here, not
# at NO_LIMIT_STEPS: an early greedy policy that walks into a wall would cost 10,000 steps
# per episode, more than the training itself
EVAL_STEP_LIMIT = 1_000


class Evaluator:
    """Greedy evaluation of a training run every ``every`` env steps (``clock="steps"``)
    or episodes (``clock="episodes"``); ``rows`` ``(k, 4)``: step, mean, std, episodes;
    ``best``: the weights (``{name: array}``) of the best evaluation so far."""

    def __init__(self, agent, config):
        self.agent, self.config = agent, config
        self.every, self.episodes = config.eval_every, EPISODES[agent]
        self.clock = agent_kind(agent).budget  # "steps" or "episodes"
        # never the training env; DQN: one for each episode, the episodes run side by side
        self.envs = [self.make_env() for _ in range(self.episodes if agent == "dqn" else 1)]
        self.env = self.envs[0]
        if agent == "linear":
            self.coder = linear.make_coder(self.env, config)  # the features training uses
        self.seed = config.seed + VALIDATION_SEED_OFFSET
        self.rows = np.zeros((0, 4))
        self.best = {}
        self.kept, self.look = None, None  # set by last_look at the end of a finished run

    def make_env(self):
        env = agent_kind(self.agent).make_env(self.config)
        if getattr(env, "_max_episode_steps", None) == NO_LIMIT_STEPS:
            env = TimeLimit(env.env, EVAL_STEP_LIMIT)
        return env

    # -- the watcher hooks -----------------------------------------------------------------
    def after_step(self, run):
        if self.clock == "steps" and run.env_steps % self.every == 0:
            self.evaluate_now(run)

    def after_episode(self, run):
        if self.clock == "episodes" and len(run.returns) % self.every == 0:
            self.evaluate_now(run)

    def state(self):
        return {"rows": self.rows} | {f"best.{k}": v for k, v in self.best.items()}

    def load_state(self, arrays):
        rows = arrays.get("rows", np.zeros((0, 4)))  # none: a run from before evaluations
        if rows.ndim != 2 or rows.shape[1] != 4 or not np.isfinite(rows).all():
            raise ValueError(f"the saved evaluation rows ({rows.shape}) must be finite, (k, 4)")
        self.rows = rows.astype(np.float64)
        self.best = {k[len("best.") :]: v for k, v in arrays.items() if k.startswith("best.")}
        self.kept, self.look = None, None

    # -- one evaluation ----------------------------------------------------------------------
    def evaluate_now(self, run):
        """Run the greedy episodes now; keep the weights if their mean is the best yet."""
        returns = self.returns(run)
        row = [run.env_steps, returns.mean(), returns.std(), self.episodes]
        if not len(self.rows) or returns.mean() >= self.rows[:, 1].max():
            self.best = self.weights(run)
        self.rows = np.vstack([self.rows, row])

    def returns(self, run):
        """The validation episodes' returns. DQN: episode ``i`` from ``reset(seed=self.seed
        + i)``, all side by side (one forward pass a step for all that still run); tables
        and linear learners:
        one env, the first reset seeded, the rest continuing its stream. Greedy acting
        draws no random number (a noisy net acts on its mean weights)."""
        if self.agent == "dqn":
            seeds = range(self.seed, self.seed + self.episodes)
            return evaluate_side_by_side(run.agent.greedy_actions, self.envs, seeds)
        if self.agent == "linear":
            policy = linear.greedy_policy(run.components["w"], self.coder)
        else:
            policy = greedy_policy(self.table(run))
        return evaluate(policy, self.env, self.episodes, seed=self.seed)

    def table(self, run):
        """The table a tabular agent acts on: Double Q-learning's is the mean of its two."""
        q, q2 = run.components["q"], run.components["q2"]
        return (q + q2) / 2 if q2.size else q

    def last_look(self, kind, result):
        """At the end of a finished run (``result``, of :func:`agent_kind` ``kind``): if its
        best evaluation is not its last weights, score both on ``self.episodes`` fresh
        episodes from the same seed; best.npz keeps the last weights if they score at least
        as well. ``self.look`` says what was seen. The rows and ``best`` stay as they were (a
        run extended later goes on as if there had been no look), and so do the final
        weights."""
        at = int(self.rows[self.best_row(), 0]) if self.best else None
        if at is None or (self.best_row() == len(self.rows) - 1 and at == result.env_steps):
            return
        keeps = kind.keeps(result)
        last, seed = arrays_of(keeps), self.config.seed + LAST_LOOK_SEED_OFFSET

        def score():  # DQN: episode i from reset(seed=seed + i) for both, as validation's
            if self.agent == "dqn":
                seeds = range(seed, seed + self.episodes)
                return float(
                    evaluate_side_by_side(result.agent.greedy_actions, self.envs, seeds).mean()
                )
            return float(evaluate(kind.policy(result), self.env, self.episodes, seed=seed).mean())

        last_mean = score()
        load_arrays(keeps, self.best)
        best_mean = score()
        load_arrays(keeps, last)  # the final weights back, to the bit
        kept = "last" if last_mean >= best_mean else "best"
        self.kept = last if kept == "last" else None
        self.look = dict(
            kept=kept, best_step=at, best_mean=best_mean, last_step=result.env_steps,
            last_mean=last_mean, episodes=self.episodes, seed=seed,
        )  # fmt: skip

    def best_row(self):
        """The index of the best evaluation: the highest mean, the latest of equal ones."""
        return int(np.flatnonzero(self.rows[:, 1] == self.rows[:, 1].max())[-1])

    def weights(self, run):
        """What ``best.npz`` holds: the arrays a finished run's checkpoint keeps."""
        if self.agent == "dqn":
            return arrays_of({"agent": run.agent})
        if self.agent == "linear":
            return {"w": run.components["w"].copy()}
        return {"q": self.table(run).copy(), "visits": run.components["visits"].copy()}

    # -- the run folder ----------------------------------------------------------------------
    def write(self, out, header, files=None):
        """``OUT/evaluations.csv`` and, after the first evaluation, ``OUT/best.npz``; with
        ``files`` (:class:`qlearn.harness.checkpoint.StagedWrites`), when ``files`` lands."""
        write = checkpoint.atomic_write if files is None else files.write
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(COLUMNS)
        for step, mean, std, episodes in self.rows:
            w.writerow([int(step), repr(float(mean)), repr(float(std)), int(episodes)])
        write(out / "evaluations.csv", lambda f: f.write(buf.getvalue().encode()))
        if self.best:
            last = self.look is not None and self.look["kept"] == "last"
            best = dict(zip(COLUMNS, self.rows[-1 if last else self.best_row()].tolist()))
            look = {} if self.look is None else {"last_look": self.look}
            weights = self.kept if last else self.best
            checkpoint.save(
                out / "best.npz", weights, evaluation=best, files=files, **look, **header
            )

    def curve(self, lengths):
        """``(episode, mean, std)`` of each evaluation, the episode being the one under way
        at its env step (for the learning curve, drawn against episodes)."""
        ends = np.cumsum(lengths)  # env steps at the end of each episode
        episode = np.searchsorted(ends, self.rows[:, 0]) + 1
        return episode, self.rows[:, 1], self.rows[:, 2]


def watchers(agent, config):
    """``{"evaluation": Evaluator}`` for an agent that evaluates during training, else ``{}``."""
    if agent not in EPISODES or not hasattr(config, "eval_every"):
        return {}
    return {"evaluation": Evaluator(agent, config)}


def written(evaluator):
    """What the evaluator adds to a run folder, for the line that lists its files."""
    if evaluator is None:
        return ""
    look = evaluator.look
    if look is not None:  # the last look, and what it kept
        best = f"step {look['best_step']}'s weights", look["best_mean"]
        last = "the last weights", look["last_mean"]
        (kept, score), (other, against) = (last, best) if look["kept"] == "last" else (best, last)
        return (
            f", evaluations.csv, best.npz ({kept}: {score:.2f} on fresh episodes, "
            f"{other} {against:.2f})"
        )
    return ", evaluations.csv" + (", best.npz" if evaluator.best else "")


def read_evaluations(path):
    """``evaluations.csv`` as a ``(k, 4)`` array (step, mean, std, episodes), each row
    checked: a damaged file is one line naming it."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        if not rows or tuple(rows[0]) != COLUMNS:
            raise ValueError(f"its header is {rows[:1]}, not {list(COLUMNS)}")
        data = np.array([[float(v) for v in r] for r in rows[1:]], float).reshape(-1, 4)
    except ValueError as e:
        raise ValueError(f"{path} is damaged: {e}") from None
    if not np.isfinite(data).all() or (np.diff(data[:, 0]) <= 0).any():
        raise ValueError(f"{path} is damaged: steps must rise and every value be finite")
    return data
