"""What a run's score is read against: the lines ``train`` ends with.

A greedy mean return alone says nothing to a learner ("-495.32 +- 33.20": good or bad?).
:func:`evaluation_line` puts the optimum beside it where the env has a model (value
iteration's policy, evaluated on the same episodes); :func:`yardstick` adds the env's
solved threshold and what its recipe scored at its own budget (``qlearn.envs.recipes``'
``SCORES``, measured in benchmarks/), with that budget when the run trained less; a run with
a distributional head (or ``--rainbow``) is read against that head's recipe (``HEAD_SCORES``),
never the plain DQN recipe's, and told where there is none.
"""

import gymnasium as gym

from qlearn.cli.agents import agent_kind
from qlearn.drawing.plots import REFERENCE_RETURNS
from qlearn.envs.recipes import HEAD_SCORES, SCORES


def evaluation_line(metrics, noise=None):
    """The line ``train`` prints about the greedy evaluation, with the optimum where the
    env has a model (``noise``: two standard errors of the difference, when known)."""
    mean, std = metrics["eval_mean_return"], metrics["eval_std_return"]
    digits = 3 if abs(mean) < 1 else 2  # Blackjack's -0.048
    episodes = metrics["eval_episodes"]
    noun = "episode" if episodes == 1 else "episodes"
    line = f"greedy evaluation over {episodes} {noun}: {mean:.{digits}f} +- {std:.{digits}f}"
    optimum = metrics.get("eval_optimal_mean_return")
    if optimum is None:
        return line
    line += f"; optimal {optimum:.{digits}f} (value iteration's policy"
    if noise and round(noise, digits) > 0:  # ~0 in a deterministic world: one episode
        line += f"; gaps under {noise:.{digits}f}, two standard errors, are chance"
    return line + ")"


def yardstick(agent, config):
    """The lines after a run's evaluation that say what to read its score against: the
    env's solved threshold (gymnasium's ``reward_threshold``) and most possible return,
    and what the env's recipe scored at its own budget, with that budget when this run
    trained less (the optimum, where the env has a model, is on the evaluation line).

    >>> from qlearn.cli.experiment import resolve_config
    >>> config = resolve_config("dqn", flags={"env": "Acrobot-v1", "steps": 20000})
    >>> for line in yardstick("dqn", config):  # doctest: +ELLIPSIS
    ...     print(line)
    solved: -100 (gymnasium's reward_threshold for Acrobot-v1)
    this run trained 20000 env steps; the Acrobot-v1 recipe trains 100000 and scored a median ...
    """
    kind, lines = agent_kind(agent), []
    spec = gym.registry.get(config.env)
    threshold = None if spec is None else spec.reward_threshold
    most = [y for y, label in REFERENCE_RETURNS.get(config.env, []) if label.startswith("max")]
    if threshold is not None:
        line = f"solved: {threshold:g} (gymnasium's reward_threshold for {config.env})"
        lines.append(line + (f"; the most possible: {most[0]:g}" if most else ""))
    head = recipe_head(config)
    if head is None:
        score, recipe, flags, asked = SCORES.get(agent, {}).get(config.env), "", "", {}
    else:  # QR-DQN, C51, Rainbow: their own recipe's score or none, never the DQN one's
        score, recipe = HEAD_SCORES.get(head, {}).get(config.env), f" {HEAD_NAMES[head]}"
        flags = " --rainbow" if head == "rainbow" else f" --distributional {head}"
        asked = dict(rainbow=True) if head == "rainbow" else dict(distributional=head)
        if score is None:
            lines.append(
                f"no reference: no{recipe} recipe for {config.env} has been measured "
                "(the plain DQN recipe's score is not its own)"
            )
    if score is not None:
        budget = kind.budget
        ran = getattr(config, budget)
        full = getattr(kind.default_config(config.env, **asked), budget)
        unit = "env steps" if budget == "steps" else budget
        if ran < full:
            lines.append(
                f"this run trained {ran} {unit}; the {config.env}{recipe} recipe trains {full} "
                f"and scored {score} (python -m qlearn train {agent} --env {config.env}{flags})"
            )
        else:
            lines.append(f"the {config.env}{recipe} recipe ({full} {unit}) scored {score}")
    return lines


HEAD_NAMES = {"qr": "QR-DQN", "c51": "C51", "rainbow": "Rainbow"}


def recipe_head(config):
    """Which recipe other than the agent's own a run is read against: ``"rainbow"`` for a
    ``--rainbow`` run, ``"qr"`` or ``"c51"`` for a distributional head, else None."""
    if getattr(config, "rainbow", False) is True:
        return "rainbow"
    head = getattr(config, "distributional", "none")
    return head if head in HEAD_SCORES else None
