"""``python -m qlearn doctor RUN``: is my run normal? What a run's own records say about
the failures that "my DQN doesn't learn" usually turns out to be, each with what to change.

    python -m qlearn doctor runs/dqn-CartPole-v1-seed0

It reads the run folder (config.json, metrics.json, returns.csv, checkpoint.npz with its
losses, evaluations.csv) and, where it can load the agent, runs a few greedy episodes. Each
check below is a function of those records that returns a :class:`Finding` or None:

- training ended before ``learning_starts``: no gradient step was ever taken (DQN);
- epsilon never decayed: still >= 0.5 at the budget's end, the replay full of random play
  (DQN);
- epsilon decayed before anything was learned: at its floor before ``learning_starts``;
- the learning rate too high: the run diverged, or the loss spiked to 100x its median;
- Q-values far above the returns earned: predicted ``Q(s_t, a_t)`` against the discounted
  return actually collected from ``t`` (:func:`qlearn.rollout.q_estimate_vs_return`'s
  measure, on the greedy episodes of the agent as saved), more than 50% too high;
- the horizon of gamma too short for the reward: -1 on every step (Acrobot, MountainCar)
  and the last episodes much longer than ``1 / (1 - gamma)`` steps, so every state looks
  equally bad from where the agent stands;
- catastrophic forgetting: the last evaluation during training fell more than half-way
  from the best back to the worst.

A run is placed against its recipe's reference curves (:mod:`qlearn.envs.references`) where
they exist: at each of its evaluations, the percentile of the reference seeds it beats, and
"below every reference seed from step S on" is a finding. Without them the report says "no
reference for ENV: diagnoses only". (A time limit treated as terminal is not a finding
here: qlearn's loops never mask the bootstrap at truncation.)
"""

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from qlearn.cli import run_folder
from qlearn.cli.evaluations import read_evaluations
from qlearn.cli.saved_run import EVAL_SEED_OFFSET, config_of, load_agent
from qlearn.envs.references import recipe_of, reference
from qlearn.harness import checkpoint
from qlearn.rollout import rollout
from qlearn.schedules import parse

SPIKE = 100.0  # a loss window this many times the median window is a spike
OVERESTIMATE = 0.5  # predicted Q above the realised return by more than this fraction
FORGOT = 0.5  # the last evaluation fell this fraction of the way from the best to the worst


@dataclass
class Finding:
    """One diagnosis: its name, what the records show, and what to change."""

    name: str
    shows: str
    change: str


@dataclass
class Records:
    """What a run folder holds, read and checked."""

    folder: Path
    agent: str
    config: object
    metrics: dict
    returns: np.ndarray
    lengths: np.ndarray
    losses: np.ndarray
    evaluations: np.ndarray | None  # (k, 4): step, mean, std, episodes


def read_records(folder):
    """The records of run folder ``folder``; a folder that holds no run is one line."""
    folder = Path(folder)
    path = folder / "checkpoint.npz"
    if not folder.is_dir() or not path.is_file():
        raise ValueError(f"doctor: {folder} holds no run (no checkpoint.npz); give a run folder")
    arrays, header = checkpoint.load(path)
    agent, config = config_of(path, header)
    returns, lengths = run_folder.read_returns_csv(folder / "returns.csv")
    try:
        metrics = run_folder.read_metrics(folder / "metrics.json")
    except OSError:
        metrics = {}  # a run stopped before it wrote one
    evals = folder / "evaluations.csv"
    return Records(
        folder,
        agent,
        config,
        metrics,
        np.array(returns, float),
        np.array(lengths, int),
        np.asarray(arrays.get("losses", np.zeros(0)), float),
        read_evaluations(evals) if evals.is_file() else None,
    )


def env_steps(r):
    return int(r.metrics.get("env_steps", r.lengths.sum()))


def before_learning_starts(r):
    if r.agent != "dqn" or env_steps(r) > r.config.learning_starts:
        return None
    return Finding(
        "training ended before learning_starts",
        f"the run took {env_steps(r)} env steps and learning starts after "
        f"{r.config.learning_starts}: no gradient step was taken",
        "train for more --steps, or lower --learning-starts",
    )


def epsilon_never_decayed(r):
    if r.agent != "dqn":
        return None  # a table learns Q* off-policy from any behaviour, even epsilon = 1
    end = parse(r.config.epsilon)(r.config.steps)  # the schedule, over the whole budget
    if end < 0.5 or r.config.noisy:
        return None
    return Finding(
        "epsilon never decayed",
        f"epsilon is still {end:.2f} at the budget's last step {r.config.steps}: the replay "
        "holds mostly random play, and the training returns are of a random policy",
        "let epsilon fall within the budget, e.g. --epsilon 'linear(1.0, 0.05, N)' with N "
        "a tenth to a third of --steps",
    )


def epsilon_decayed_before_learning(r):
    if r.agent != "dqn" or r.config.noisy:
        return None
    epsilon, start = parse(r.config.epsilon), r.config.learning_starts
    first, floor = epsilon(0), epsilon(r.config.steps)
    if start == 0 or first - floor < 0.1 or epsilon(start) - floor > 0.05 * (first - floor):
        return None
    return Finding(
        "epsilon decayed before anything was learned",
        f"epsilon was already {epsilon(start):.3f} (its floor {floor:.3f}) at learning_starts "
        f"= {start}: exploration was over before the first update",
        "make epsilon's schedule last well beyond --learning-starts",
    )


def learning_rate_too_high(r):
    if "diverged" in r.metrics:
        return Finding(
            "the learning rate too high: the run diverged",
            r.metrics["diverged"],
            "lower --lr (a third, then a tenth), or use --loss huber and --grad-clip",
        )
    n = len(r.losses)
    if n < 100:
        return None
    w = n // 100
    windows = r.losses[: w * 100].reshape(100, w).mean(axis=1)  # 100 windows of w steps
    median = float(np.median(windows))
    if median <= 0 or windows.max() <= SPIKE * median:
        return None
    at = int(windows.argmax()) * w
    return Finding(
        "the learning rate too high: the loss spiked",
        f"the loss rose to {windows.max():.3g} around gradient step {at}, "
        f"{windows.max() / median:.0f} times its median {median:.3g}",
        "lower --lr, or use --loss huber and --grad-clip",
    )


def greedy_q_and_returns(policy, q_values, env, gamma, seed, horizon):
    """Along one greedy episode from ``seed``: ``Q(s_t, a_t)`` predicted, and the
    discounted return earned from ``t`` on, for the first ``horizon`` steps."""
    qs, rewards = [], []

    def act(obs):
        qs.append(float(np.max(q_values(obs))))
        return policy(obs)

    rollout(act, env, seed=seed, on_step=lambda t, obs, a, reward: rewards.append(reward))
    g, to_go = 0.0, []
    for reward in reversed(rewards):
        g = reward + gamma * g  # G_t = r_t + gamma G_{t+1}
        to_go.append(g)
    return qs[:horizon], to_go[::-1][:horizon]


def overestimation(r, episodes=5, horizon=100):
    try:
        policy, env, _, q_values = load_agent(r.folder)
    except (ValueError, OSError):
        return None  # no agent to load: nothing to measure
    predicted, realised = [], []
    for i in range(episodes):
        seed = r.config.seed + EVAL_SEED_OFFSET + i
        qs, to_go = greedy_q_and_returns(policy, q_values, env, r.config.gamma, seed, horizon)
        predicted, realised = predicted + qs, realised + to_go
    q, g = float(np.mean(predicted)), float(np.mean(realised))
    if q - g <= OVERESTIMATE * max(abs(g), 1.0):
        return None
    return Finding(
        "Q-values far above the returns earned (overestimation)",
        f"along {episodes} greedy episodes the agent predicts Q = {q:.3g} on average, and "
        f"the discounted return it earns from there is {g:.3g}",
        OVERESTIMATION_CHANGE[r.agent],
    )


OVERESTIMATION_CHANGE = {  # the agent's own flags
    "dqn": "try --double (Double DQN), a slower target (--target-update-every, --tau), or a "
    "lower --lr",
    "tabular": "try --algorithm double_q_learning (two tables, van Hasselt 2010), or a "
    "smaller --alpha",
    "linear": "q starts at --q-init (0 is above all returns if each step pays -1: that "
    "optimism explores at epsilon 0) and falls only where it goes; train longer, or lower it",
}


def horizon_too_short(r):
    tail = max(1, len(r.returns) // 10)
    returns, lengths = r.returns[-tail:], r.lengths[-tail:]
    if r.config.gamma >= 1 or not len(returns) or not np.allclose(returns, -lengths):
        return None  # not -1 on every step, or no episode has ended yet
    horizon, length = 1 / (1 - r.config.gamma), float(np.median(lengths))
    if length <= 3 * horizon:
        return None
    return Finding(
        "gamma's horizon too short for the reward",
        f"every step pays -1 and the last episodes last {length:.0f} steps (median), but "
        f"gamma = {r.config.gamma} looks about {horizon:.0f} steps ahead: ending an episode "
        f"sooner counts gamma^{length:.0f} = {r.config.gamma**length:.2g} from its start",
        f"raise --gamma towards {1 - 1 / length:.3f} (a horizon of the episode length)",
    )


def forgetting(r):
    rows = r.evaluations
    if rows is None or len(rows) < 3:
        return None
    means = rows[:, 1]
    best, worst, last = means.max(), means.min(), means[-1]
    if best - worst <= 0 or best - last <= max(FORGOT * (best - worst), rows[-1, 2]):
        return None  # not half-way back to the worst, or within its last episodes' spread
    at = int(rows[np.flatnonzero(means == best)[-1], 0])  # the latest of equal bests
    return Finding(
        "catastrophic forgetting",
        f"the best evaluation scored {best:.3g} at env step {at}; the last, {last:.3g}",
        "keep the best weights (evaluate --best, play --best: best.npz), and lower --lr "
        "or let it decay (--lr 'linear(A, A/10, STEPS)')",
    )


def reference_of(r):
    """The recipe's reference for the run's env, if the run is on that env (no env_kwargs):
    the reference of its head's recipe for a distributional DQN run (``dqn+qr``)."""
    recipe = recipe_of(r.agent, r.config)
    if r.config.env_kwargs or recipe is None:
        return None
    return reference(r.config.env, recipe)


def head_flag(r):
    """The flag that picks a distributional DQN run's head recipe, or ``""``."""
    head = getattr(r.config, "distributional", "none")
    return "" if head == "none" else f" --distributional {head}"


def percentiles(r, ref):
    """At each of the run's evaluations, the percentile of reference seeds it beats."""
    return np.array([ref.percentile(step, mean) for step, mean, *_ in r.evaluations])


def below_every_reference_seed(r):
    ref = reference_of(r)
    if ref is None or r.evaluations is None or len(r.evaluations) < 2:
        return None
    below = percentiles(r, ref) == 0  # NaN (no reference seed there) is not below
    if not below[-2:].all():
        return None
    first = len(below) - np.argmin(below[::-1]) if not below.all() else 0
    return Finding(
        "below every reference seed",
        f"from env step {int(r.evaluations[first, 0])} on, every evaluation scored below all "
        f"{len(ref.seeds)} seeds of the recipe's reference",
        f"compare the run's settings with the recipe's (python -m qlearn train {r.agent} "
        f"--env {r.config.env}{head_flag(r)} starts from it); a bug or a setting, not bad luck",
    )


CHECKS = (
    before_learning_starts,
    epsilon_never_decayed,
    epsilon_decayed_before_learning,
    learning_rate_too_high,
    overestimation,
    horizon_too_short,
    forgetting,
    below_every_reference_seed,
)


def diagnose(folder):
    """``(records, findings)`` of the run in ``folder``."""
    records = read_records(folder)
    return records, [f for f in (check(records) for check in CHECKS) if f is not None]


def report(folder):
    """The doctor's text: the reference line, then each finding and what to change."""
    r, findings = diagnose(folder)
    score = r.metrics.get("eval_mean_return")
    lines = [
        f"{r.agent} on {r.config.env} (seed {r.config.seed}), {env_steps(r)} env steps"
        + ("" if score is None or not math.isfinite(score) else f", greedy score {score:.2f}"),
    ]
    ref = reference_of(r)
    if ref is None:
        kwargs = f" with {r.config.env_kwargs}" if r.config.env_kwargs else ""
        recipe = recipe_of(r.agent, r.config)
        what = "a Rainbow run" if recipe is None else f"the {recipe} recipe on {r.config.env}"
        lines.append(f"no reference for {what}{kwargs}: diagnoses only")
    elif r.evaluations is None:
        lines.append(f"a reference for {r.config.env}, but the run has no evaluations.csv")
    else:
        where = ", ".join(
            f"{int(step)}: {p:.0f}" for (step, *_), p in zip(r.evaluations, percentiles(r, ref))
        )
        lines.append(
            f"against the reference ({len(ref.seeds)} seeds of the {ref.agent} recipe; "
            f"{ref.made}), the percentile of its seeds beaten at each env step: {where}"
        )
    for f in findings:
        lines += [f"- {f.name}: {f.shows}.", f"  change: {f.change}."]
    if not findings:
        lines.append("no failure this doctor knows of shows in the run's records")
    return "\n".join(lines)


def cmd_doctor(args):
    print(report(args.run))
    return 0


def add_command(sub, parser_class):
    p = sub.add_parser(
        "doctor",
        help="what a run's records say about why it does (not) learn",
        description="Read a run folder's records and name the common failures seen in "
        "them (training ended before learning_starts, epsilon, the learning rate, "
        "overestimation, gamma's horizon, forgetting), each with what to change.",
    )
    p.add_argument("run", help="a run folder")
    p.set_defaults(func=cmd_doctor, parser=p)
