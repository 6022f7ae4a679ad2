"""Learning curves with matplotlib: one run, several runs, and the lines that say what good is.

A learning curve answers "is this good?" only beside a reference: the env's maximum or
solved threshold (:data:`REFERENCE_RETURNS`), or on an env with a model the return of the
optimal policy from value iteration (:func:`reference_lines`). Legends sit below the axes,
off the curves. Pictures of a Q-table itself are in :mod:`qlearn.drawing.policy_maps`.

These draw on a ``matplotlib.axes.Axes`` you pass (so lessons can lay out their own
figures) or on a new :class:`matplotlib.figure.Figure` that needs no display: saving a
figure works on a headless machine and never touches pyplot's global state.
"""

import json
import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np

from qlearn.dynamic_programming import optimal_policy
from qlearn.envs import make
from qlearn.rollout import evaluate
from qlearn.statistics import bootstrap_ci, iqm


def moving_mean(x, window=100):
    """Mean of the last ``window`` values at each index (fewer at the start)."""
    x = np.asarray(x, dtype=np.float64)
    c = np.concatenate([[0.0], np.cumsum(x)])
    idx = np.arange(1, len(x) + 1)
    lo = np.maximum(0, idx - window)
    return (c[idx] - c[lo]) / (idx - lo)


def figure_and_axes(ax, **fig_kw):
    """``(figure, axes)``: those of ``ax`` if given, else a new display-free Figure's."""
    if ax is not None:
        return ax.figure, ax
    # matplotlib loads here, not at import: the commands that draw nothing (check,
    # evaluate, --help) start without it
    from matplotlib.figure import Figure

    fig = Figure(**fig_kw)
    return fig, fig.subplots()


REFERENCE_RETURNS = {  # env id: [(return, what it means)], from Gymnasium's docs and specs
    "CartPole-v1": [(500.0, "maximum (500 steps)"), (475.0, "solved (475)")],
    "CartPole-v0": [(200.0, "maximum (200 steps)"), (195.0, "solved (195)")],
    "Acrobot-v1": [(-100.0, "solved (-100)")],
    "MountainCar-v0": [(-110.0, "solved (-110)")],
    "LunarLander-v3": [(200.0, "solved (200)")],
    "LunarLander-v2": [(200.0, "solved (200)")],
}
VARIANT_FLAGS = ("double", "dueling", "prioritized")


def variants(config):
    """What a title names beside the algorithm, from a run's settings (a dict): DQN's
    variant switches that are on, and a tabular TD target other than Q-learning's."""
    named = [f for f in VARIANT_FLAGS if config.get(f)]
    target = config.get("algorithm", "q_learning")
    return named + ([target] if target != "q_learning" else [])


def model_optimum(env, episodes=100, seed=0):
    """The mean undiscounted return of the optimal policy
    (:func:`qlearn.dynamic_programming.optimal_policy`, from value iteration, the one a
    run's metrics compare against) on an env with a model, e.g. RobotArm: the line a
    learning curve should approach; None where there is none."""
    policy = optimal_policy(env)  # None: value iteration found no undiscounted optimum
    return None if policy is None else float(np.mean(evaluate(policy, env, episodes, seed)))


def reference_lines(env_id, env=None, optimum=None):
    """``[(return, label)]`` worth drawing on ``env_id``'s learning curve: the known maximum
    and solved threshold; else the optimum, ``optimum`` if given (a run's metrics measured
    it) or, for ``env`` with a ``model()``, :func:`model_optimum`, and the
    ``reward_threshold`` of the env's gymnasium spec, if it has one."""
    if env_id in REFERENCE_RETURNS:
        return list(REFERENCE_RETURNS[env_id])
    if optimum is None and env is not None:  # None where value iteration finds no model
        optimum = model_optimum(env)
    lines = (
        [] if optimum is None else [(optimum, f"optimal policy ({optimum:.2f}, value iteration)")]
    )
    spec = gym.registry.get(env_id)  # other envs: their own threshold
    if spec is not None and spec.reward_threshold is not None:
        lines.append((float(spec.reward_threshold), f"solved ({spec.reward_threshold:g})"))
    return lines


def common_reference(envs):
    """The reference lines (:func:`reference_lines`) of the one env that several runs share,
    given each run's ``(env id, env_kwargs)``; None when they do not all run the same env
    made the same way (whose lines would they be?)."""
    made = {(env_id, json.dumps(kwargs or {}, sort_keys=True)) for env_id, kwargs in envs}
    if len(made) != 1:
        return None
    env_id, kwargs = envs[0]
    return reference_lines(env_id, make(env_id, kwargs or {}))


def is_success_or_failure(returns):
    """True when every return is 0 or 1 (FrozenLake: the goal reached or not), where a
    curve of returns is a wall of bars and the rolling mean is a success rate."""
    returns = np.asarray(returns)
    return returns.size > 0 and bool(np.isin(returns, (0.0, 1.0)).all())


def plateau_limits(curves, reference=(), share=0.5):
    """``(low, high)`` of a y-axis that shows where ``curves`` (moving means) settle: from
    the lowest value of their last ``share`` to the highest value anywhere, widened to hold
    the ``reference`` returns, with a margin. The first episodes of a run (-2000 on the
    cliff, against plateaus of -28 and -50) would otherwise set the scale and flatten the
    gaps that matter.

    >>> plateau_limits([np.array([-2000.0, -60, -50, -50]), np.array([-1900.0, -30, -28, -28])])
    (-52.2, -25.8)
    """
    tails = [c[int(len(c) * (1 - share)) :] for c in curves if len(c)]
    low = min(float(t.min()) for t in tails)
    high = max(float(np.max(c)) for c in curves if len(c))
    for y, _ in reference or ():
        low, high = min(low, y), max(high, y)
    margin = 0.1 * (high - low) or 1.0
    return round(low - margin, 6), round(high + margin, 6)


def curve_title(env=None, agent=None, variants=(), seed=None):
    """``"dqn (double, dueling) on CartPole-v1, seed 0"``, from whichever parts are given."""
    text = (agent or "") + (f" ({', '.join(variants)})" if variants else "")
    text += f" on {env}" if env else ""
    return (text + (f", seed {seed}" if seed is not None else "")).strip() or "Learning curve"


def draw_references(ax, reference):
    """Draw ``reference`` (``[(return, label)]`` or one number) as horizontal lines."""
    if reference is None:
        return
    if np.isscalar(reference):
        reference = [(float(reference), f"reference ({float(reference):g})")]
    for (y, label), style in zip(reference, ("--", ":", "-.", "--")):
        ax.axhline(y, color="black", ls=style, lw=1.2, label=label)


def legend_below(ax):
    """The legend under the axes, so it never covers a curve."""
    labels = ax.get_legend_handles_labels()[1]
    ncol = 1 if max(map(len, labels)) > 40 else 2 if max(map(len, labels)) > 25 else 3
    return ax.legend(
        loc="upper center",
        bbox_to_anchor=(0.5, -0.16),
        ncol=min(len(labels), ncol),
        frameon=False,
        fontsize="small",
    )


def plot_learning_curve(
    returns,
    ax=None,
    window=100,
    label=None,
    title=None,
    *,
    env=None,
    agent=None,
    variants=(),
    seed=None,
    reference=None,
    greedy=None,
    evaluations=None,
):
    """Episode returns (faint), their ``window``-episode moving mean, and the reference
    lines that say what good is: ``reference`` is a number or ``[(return, label)]``;
    by default the known lines of ``env`` (:data:`REFERENCE_RETURNS`). Without ``title``,
    the title names ``agent``, its ``variants`` (e.g. ``["double"]``), ``env`` and ``seed``.
    ``greedy=(mean, episodes)`` marks the greedy evaluation after training, after the last
    episode: the curve is of exploring episodes, and can sit far below it.
    ``evaluations=(episode, mean, std)``, the greedy evaluations during training, are the
    line that matters, drawn over the training curve, which is then fainter; none yet
    (a run cut before its first) is drawn as no evaluations."""
    if evaluations is not None and len(evaluations[0]) == 0:
        evaluations = None
    fig, ax = figure_and_axes(ax, figsize=(7, 4.4), layout="constrained")
    episodes = np.arange(1, len(returns) + 1)
    binary = is_success_or_failure(returns)  # 0/1 returns: each one is a bar, say the rate
    if binary:
        (line,) = ax.plot(
            episodes,
            moving_mean(returns, window),
            label=label or f"success rate of the last {window} training episodes (exploring)",
        )
        ax.set_ylim(-0.03, 1.03)
    else:
        (line,) = ax.plot(
            episodes, returns, alpha=0.25, lw=0.8, label="return of each training episode"
        )
        ax.plot(
            episodes,
            moving_mean(returns, window),
            color=line.get_color(),
            alpha=0.5 if evaluations is not None else 1.0,
            label=label or f"mean of the last {window} episodes",
        )
    if evaluations is not None:
        at, mean, std = (np.asarray(a, float) for a in evaluations)
        label = "greedy evaluation during training (held-out seeds)"
        ax.plot(at, mean, "o-", color="k", ms=3, label=label)
        ax.fill_between(at, mean - std, mean + std, color="k", alpha=0.12, label="+- its std")
    if greedy is not None:
        mean, n = greedy
        ax.plot(
            [len(returns) + 1],
            [mean],
            marker="*",
            markersize=14,
            linestyle="none",
            color="tab:red",
            label=f"greedy after training: {mean:.2f} ({n} episode{'s' * (n != 1)}, "
            "no exploration)",
        )
    draw_references(ax, REFERENCE_RETURNS.get(env) if reference is None else reference)
    ax.set(
        xlabel="episode",
        ylabel="success rate (return 1: goal reached)" if binary else "return (undiscounted)",
        title=title or curve_title(env, agent, variants, seed),
    )
    legend_below(ax)
    ax.grid(alpha=0.3)
    return fig


BAND = "band: 95% bootstrap CI of the IQM over seeds"


def seed_band(curves, points=200, seed=0):
    """The IQM over seeds at each index of ``curves`` ``(seeds, n)``, and the band of its
    95% stratified bootstrap confidence interval (:mod:`qlearn.statistics`) at up to
    ``points`` indices spread over the curve: ``(iqm, band_x, low, high)``. With 3 seeds
    or fewer the IQM is the mean, and their interval is the range: a resample of 3 is
    three times the lowest seed with probability 1/27, more than the 2.5% cut."""
    curves = np.asarray(curves, float)
    middle = iqm(curves, axis=0)
    at = np.unique(np.linspace(0, curves.shape[1] - 1, points).astype(int))
    low, high = np.array([bootstrap_ci(curves[:, i], iqm, seed=seed) for i in at]).T
    return middle, at, low, high


def plot_runs(curves, ax=None, window=100, title=None, reference=None):
    """Several runs on one figure. ``curves`` maps a label to a list of return sequences
    (one per seed); with several seeds it draws the interquartile mean (IQM) of their
    moving means and the band of its 95% bootstrap confidence interval (:func:`seed_band`;
    Agarwal et al. 2021), labelled as such. ``reference`` as in :func:`plot_learning_curve`.
    The y-axis spans where the curves settle and the reference lines
    (:func:`plateau_limits`), not the first episodes; the x-label says when a curve's
    start lies below it."""
    fig, ax = figure_and_axes(ax, figsize=(7, 4.8), layout="constrained")
    banded = False  # the band is labelled once
    drawn = []  # each curve's IQM, for the axis range
    for label, runs in curves.items():
        n = min(len(r) for r in runs)
        means = np.stack([moving_mean(r[:n], window) for r in runs])  # (seeds, n)
        x = np.arange(1, n + 1)
        middle, at, low, high = seed_band(means) if len(runs) > 1 else (means[0], [], [], [])
        (line,) = ax.plot(x, middle, label=label)
        drawn.append(middle)
        if len(runs) > 1:
            band = None if banded else BAND
            ax.fill_between(x[at], low, high, color=line.get_color(), alpha=0.2, label=band)
            banded = True
    draw_references(ax, reference)
    if np.isscalar(reference):
        reference = [(float(reference), "")]
    low, high = plateau_limits(drawn, reference)
    binary = all(is_success_or_failure(r) for runs in curves.values() for r in runs)
    if binary:
        low, high = -0.03, 1.03
    ax.set_ylim(low, high)
    clipped = any(c.min() < low for c in drawn)
    several = "IQM over seeds of the " if banded else ""
    ax.set(
        xlabel="episode" + (" (the first episodes lie below the axis)" if clipped else ""),
        ylabel=f"{'success rate' if binary else 'return'} ({several}mean of the last "
        f"{window} episodes)",
        title=title or "Learning curves",
    )
    legend_below(ax)
    ax.grid(alpha=0.3)
    return fig


def check_output_path(path, suffix, flag):
    """Refuse, before any work, an output file that cannot be written: wrong suffix, a
    parent that is a file, or a folder where a file cannot be created (read-only, no
    permission)."""
    path = Path(path)
    if path.suffix.lower() != suffix:
        raise ValueError(f"{flag} {path} must end in {suffix}")
    if path.is_dir():
        raise ValueError(f"{flag} {path} is a folder; name the {suffix} file to write")
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"{flag} {path}: {parent} is a file, not a folder")
    try:
        tempfile.TemporaryFile(dir=parent).close()  # the honest test: try it
    except OSError as e:
        raise ValueError(f"{flag} {path}: cannot write in {parent} ({e.strerror})") from None
    return path
