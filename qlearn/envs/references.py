"""Reference curves: what a recipe's runs look like, seed by seed, to hold a run against.

For an env with a recipe, ``benchmarks/references.py`` trains the recipe on 10 seeds that
it was not chosen on (100-109; DQN CartPole's on 20, 100-119), with evaluation during
training (``qlearn/cli/evaluations.py``), and stores each seed's evaluations here as a
small CSV, ``references/AGENT-ENV.csv`` (``/`` in an env id becomes ``_``): a first line
saying which commit made it, when and in how long, then ``seed, step, mean, std,
episodes`` rows. :func:`reference` reads one (``qlearn.reference("Acrobot-v1")``; name
the agent where two have one, ``qlearn.reference("CartPole-v1", "dqn")``):

>>> import qlearn
>>> ref = qlearn.reference("CliffWalking-v1")
>>> len(ref.seeds), bool((ref.at(10_000) == -13).all())   # the optimal path on every seed
(10, True)

A learner's own curve can then be drawn on the reference band, and ``qlearn doctor``
says at which percentile of the reference seeds a run sits at each of its evaluations.
"""

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FOLDER = Path(__file__).resolve().parent / "references"
COLUMNS = ["seed", "step", "mean", "std", "episodes"]


@dataclass
class Reference:
    """The evaluation curves of a recipe's reference seeds."""

    env: str
    agent: str
    made: str  # which commit made it, when, and how long it took
    seeds: np.ndarray  # (n,)
    steps: list  # per seed, the env steps of its evaluations
    means: list  # per seed, the mean greedy return of each evaluation

    def at(self, step):
        """Each seed's evaluation mean at env step ``step``, linearly interpolated
        between its evaluations; NaN before its first or after its last."""
        return np.array(
            [
                np.interp(step, s, m) if s[0] <= step <= s[-1] else np.nan
                for s, m in zip(self.steps, self.means)
            ]
        )

    def percentile(self, step, score):
        """The percentage of reference seeds that ``score`` at ``step`` beats (ties count
        half), of those with an evaluation around that step; NaN if none has."""
        ref = self.at(step)
        ref = ref[np.isfinite(ref)]
        if not ref.size:
            return float("nan")
        return float(100 * ((ref < score).mean() + 0.5 * (ref == score).mean()))

    def band(self, points=100):
        """``(steps, median, q25, q75)`` over seeds on ``points`` steps, for a picture."""
        grid = np.linspace(max(s[0] for s in self.steps), min(s[-1] for s in self.steps), points)
        curves = np.stack([np.interp(grid, s, m) for s, m in zip(self.steps, self.means)])
        q25, median, q75 = np.percentile(curves, [25, 50, 75], axis=0)
        return grid, median, q25, q75


def recipe_of(agent, config):
    """The name of the recipe a run of ``agent`` with ``config`` stands beside: the agent's,
    or a DQN head's (``dqn+qr``, ``dqn+c51``), or ``None`` for Rainbow, which has no recipe.

    >>> from qlearn.dqn import DQNConfig
    >>> recipe_of("dqn", DQNConfig()), recipe_of("dqn", DQNConfig(distributional="qr"))
    ('dqn', 'dqn+qr')
    """
    if getattr(config, "rainbow", False):
        return None
    head = getattr(config, "distributional", "none")
    return agent if head == "none" else f"{agent}+{head}"


def path_of(env_id, agent, folder=FOLDER):
    return Path(folder) / f"{agent}-{env_id.replace('/', '_')}.csv"


def available():
    """``[(agent, env_id)]`` of every stored reference."""
    found = []
    for p in sorted(FOLDER.glob("*.csv")):
        agent, _, env = p.stem.partition("-")
        found.append((agent, env.replace("_", "/", 1) if env.startswith("qlearn_") else env))
    return found


def reference(env_id, agent=None, folder=FOLDER):
    """The reference curves of ``agent``'s recipe on ``env_id`` (``None``: the one agent
    with a reference there; CartPole-v1 has two, so it must be named); ``None`` if there
    are none; a damaged file is a ``ValueError`` of one line naming it."""
    if agent is None:
        agents = sorted({p.stem.partition("-")[0] for p in Path(folder).glob("*.csv")})
        agents = [a for a in agents if path_of(env_id, a, folder).is_file()]
        if len(agents) > 1:
            raise ValueError(
                f"{env_id} has a reference for each of {', '.join(agents)}: name one "
                f"(agent={agents[0]!r})"
            )
        agent = agents[0] if agents else "tabular"
    path = path_of(env_id, agent, folder)
    if not path.is_file():
        return None
    try:
        lines = path.read_text().splitlines()
        made = lines[0].lstrip("# ")
        rows = list(csv.reader(lines[1:]))
        if rows[0] != COLUMNS:
            raise ValueError(f"its header is {rows[0]}, not {COLUMNS}")
        data = np.array([[float(v) for v in r] for r in rows[1:]]).reshape(-1, 5)
    except (ValueError, IndexError) as e:
        raise ValueError(f"reference {path} is damaged ({e}); restore it from git") from None
    if not len(data) or not np.isfinite(data).all():
        raise ValueError(f"reference {path} is damaged (no rows, or a value not finite)")
    seeds = np.unique(data[:, 0]).astype(int)
    steps = [data[data[:, 0] == s, 1] for s in seeds]
    if any(len(s) < 2 or (np.diff(s) <= 0).any() for s in steps):
        raise ValueError(f"reference {path} is damaged: a seed's steps do not rise")
    means = [data[data[:, 0] == s, 2] for s in seeds]
    return Reference(env_id, agent, made, seeds, steps, means)
