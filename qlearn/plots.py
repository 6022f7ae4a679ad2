"""Pictures with matplotlib: learning curves and policy maps.

A learning curve answers "is this good?" only beside a reference: the env's maximum or
solved threshold (:data:`REFERENCE_RETURNS`), or on an env with a model the return of the
optimal policy from value iteration (:func:`reference_lines`). Legends sit below the axes,
off the curves; a binary map gets a legend of its colours, not a colorbar.

These draw on a ``matplotlib.axes.Axes`` you pass (so lessons can lay out their own
figures) or on a new :class:`matplotlib.figure.Figure` that needs no display: saving a
figure works on a headless machine and never touches pyplot's global state.
"""

import tempfile

import gymnasium as gym
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from qlearn.dynamic_programming import value_iteration
from qlearn.rollout import evaluate
from qlearn.tabular import greedy_policy


def moving_mean(x, window=100):
    """Mean of the last ``window`` values at each index (fewer at the start)."""
    x = np.asarray(x, dtype=np.float64)
    c = np.concatenate([[0.0], np.cumsum(x)])
    idx = np.arange(1, len(x) + 1)
    lo = np.maximum(0, idx - window)
    return (c[idx] - c[lo]) / (idx - lo)


def _axes(ax, **fig_kw):
    if ax is not None:
        return ax.figure, ax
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


def model_optimum(env, gamma, episodes=100, seed=0):
    """The mean undiscounted return of the optimal greedy policy (value iteration's Q*) on
    an env with a model, e.g. RobotArm: the line a learning curve should approach."""
    q_star = value_iteration(env, gamma)
    return float(np.mean(evaluate(greedy_policy(q_star), env, episodes, seed)))


def reference_lines(env_id, env=None, gamma=None):
    """``[(return, label)]`` worth drawing on ``env_id``'s learning curve: the known maximum
    and solved threshold; else, given ``env`` with a model and ``gamma``, the optimum; else
    the ``reward_threshold`` of the env's gymnasium spec, if it has one."""
    if env_id in REFERENCE_RETURNS:
        return list(REFERENCE_RETURNS[env_id])
    if env is not None and gamma is not None and hasattr(env.unwrapped, "model"):
        y = model_optimum(env, gamma)
        return [(y, f"optimal policy ({y:.2f}, value iteration)")]
    spec = gym.registry.get(env_id)  # other envs: their own threshold
    if spec is not None and spec.reward_threshold is not None:
        return [(float(spec.reward_threshold), f"solved ({spec.reward_threshold:g})")]
    return []


def curve_title(env=None, algo=None, variants=(), seed=None):
    """``"dqn (double, dueling) on CartPole-v1, seed 0"``, from whichever parts are given."""
    text = (algo or "") + (f" ({', '.join(variants)})" if variants else "")
    text += f" on {env}" if env else ""
    return (text + (f", seed {seed}" if seed is not None else "")).strip() or "Learning curve"


def _draw_references(ax, reference):
    if reference is None:
        return
    if np.isscalar(reference):
        reference = [(float(reference), f"reference ({float(reference):g})")]
    for (y, label), style in zip(reference, ("--", ":", "-.", "--")):
        ax.axhline(y, color="black", ls=style, lw=1.2, label=label)


def _legend_below(ax):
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
    algo=None,
    variants=(),
    seed=None,
    reference=None,
):
    """Episode returns (faint), their ``window``-episode moving mean, and the reference
    lines that say what good is: ``reference`` is a number or ``[(return, label)]``;
    by default the known lines of ``env`` (:data:`REFERENCE_RETURNS`). Without ``title``,
    the title names ``algo``, its ``variants`` (e.g. ``["double"]``), ``env`` and ``seed``."""
    fig, ax = _axes(ax, figsize=(7, 4.4), layout="constrained")
    episodes = np.arange(1, len(returns) + 1)
    (line,) = ax.plot(episodes, returns, alpha=0.25, lw=0.8, label="return of each episode")
    ax.plot(
        episodes,
        moving_mean(returns, window),
        color=line.get_color(),
        label=label or f"mean of the last {window} episodes",
    )
    _draw_references(ax, REFERENCE_RETURNS.get(env) if reference is None else reference)
    ax.set(
        xlabel="episode",
        ylabel="return (undiscounted)",
        title=title or curve_title(env, algo, variants, seed),
    )
    _legend_below(ax)
    ax.grid(alpha=0.3)
    return fig


def plot_runs(curves, ax=None, window=100, title=None, reference=None):
    """Several runs on one figure. ``curves`` maps a label to a list of return sequences
    (one per seed); with several seeds it draws the mean of their moving means and a band
    from the lowest to the highest seed. ``reference`` as in :func:`plot_learning_curve`."""
    fig, ax = _axes(ax, figsize=(7, 4.8), layout="constrained")
    banded = False  # the band is labelled once
    for label, runs in curves.items():
        n = min(len(r) for r in runs)
        means = np.stack([moving_mean(r[:n], window) for r in runs])  # (seeds, n)
        x = np.arange(1, n + 1)
        (line,) = ax.plot(x, means.mean(0), label=label)
        if len(runs) > 1:
            ax.fill_between(
                x,
                means.min(0),
                means.max(0),
                color=line.get_color(),
                alpha=0.2,
                label=None if banded else "range over seeds",
            )
            banded = True
    _draw_references(ax, reference)
    ax.set(
        xlabel="episode",
        ylabel=f"return (mean of the last {window} episodes)",
        title=title or "Learning curves",
    )
    _legend_below(ax)
    ax.grid(alpha=0.3)
    return fig


def describe_runs(configs, folders):
    """Labels for run folders (their ``config.json`` dicts) and a title for them together.
    Runs whose settings differ only in the seed share a label (:func:`plot_runs` averages
    them); a label names the settings that set its group apart, or else its folders."""

    def key(c):
        return tuple(sorted((k, repr(v)) for k, v in c.items() if k != "seed"))

    groups = {}
    for c, folder in zip(configs, folders):
        groups.setdefault(key(c), []).append((c, str(folder)))
    firsts = [g[0][0] for g in groups.values()]
    keys = sorted({k for c in firsts for k in c} - {"seed"})
    differ = [k for k in keys if len({repr(c.get(k)) for c in firsts}) > 1]

    def name(c):
        flags = [f for f in VARIANT_FLAGS if c.get(f)]
        return c.get("algo", "?") + (f" ({', '.join(flags)})" if flags else "")

    labels = {}
    for k, members in groups.items():
        c = members[0][0]
        if len(groups) == 1 or not differ or len(differ) > 3 or {"algo", "env"} & set(differ):
            text = ", ".join(f for _, f in members)
            if {"algo", "env"} & set(differ) or set(VARIANT_FLAGS) & set(differ):
                text = f"{name(c)} on {c.get('env')}: {text}"
        else:
            text = ", ".join(f"{d}={c.get(d)}" for d in differ)
        seeds = sorted(m[0].get("seed") for m in members)
        labels[k] = text + (
            f" (seed {seeds[0]})"
            if len(seeds) == 1
            else f" ({len(seeds)} seeds: {', '.join(map(str, seeds))})"
        )
    envs, algos = {c.get("env") for c in configs}, {c.get("algo", "?") for c in configs}
    title = (f"{algos.pop()} on " if len(algos) == 1 else "") + ", ".join(sorted(map(str, envs)))
    return [labels[key(c)] for c in configs], f"Learning curves: {title}"


def check_output_path(path, suffix, flag):
    """Refuse, before any work, an output file that cannot be written: wrong suffix, a
    parent that is a file, or a folder where a file cannot be created (read-only, no
    permission)."""
    from pathlib import Path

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


def plot_policy_grid(q, ax=None, arrows="^>v<", title="Greedy policy and V*"):
    """A grid Q-table ``(width, height, 4)``: V = max_a Q as a heatmap, the greedy action as
    an arrow in each cell (y grows upward, as in the RobotArm env)."""
    fig, ax = _axes(ax, figsize=(5, 4.5), layout="constrained")
    v = q.max(-1).T  # (height, width)
    im = ax.imshow(v, origin="lower", cmap="viridis")
    fig.colorbar(im, ax=ax, label="max_a Q(s, a)")
    for x, y in np.ndindex(q.shape[:2]):
        ax.text(
            x,
            y,
            arrows[int(np.argmax(q[x, y]))],
            ha="center",
            va="center",
            color="white",
            fontsize=10,
        )
    ax.set(xlabel="x", ylabel="y", title=title)
    return fig


def plot_policy_heatmap(
    q, xaxis, yaxis, ax=None, labels=("theta bin", "theta_dot bin"), action_names=("left", "right")
):
    """The greedy action of a discretised Q-table over two observation axes (others at
    their middle bin, e.g. CartPole's (theta, theta_dot)); unvisited cells (all-equal Q)
    are blank."""
    fig, ax = _axes(ax, figsize=(5, 4), layout="constrained")
    index = [s // 2 for s in q.shape[:-1]]
    index[xaxis] = index[yaxis] = slice(None)
    table = q[tuple(index)]  # (n_x, n_y, n_actions)
    if xaxis > yaxis:
        table = table.transpose(1, 0, 2)
    greedy = np.argmax(table, -1).astype(float)
    greedy[np.ptp(table, axis=-1) == 0] = np.nan  # never updated: no preference
    colors = ["tab:blue", "tab:red", "tab:green", "tab:orange"][: len(action_names)]
    cmap = ListedColormap(colors).with_extremes(bad="white")
    ax.imshow(
        greedy.T,
        origin="lower",
        cmap=cmap,
        vmin=-0.5,
        vmax=len(action_names) - 0.5,
        aspect="auto",
        interpolation="nearest",
    )
    handles = [Patch(color=c, label=name) for c, name in zip(colors, action_names)]
    handles.append(Patch(facecolor="white", edgecolor="gray", label="never updated"))
    ax.legend(
        handles=handles,
        title="greedy action",
        loc="upper left",
        bbox_to_anchor=(1.02, 1.0),
        frameon=False,
    )
    ax.set(
        xlabel=labels[0],
        ylabel=labels[1],
        title="Greedy action",
        xticks=range(greedy.shape[0]),
        yticks=range(greedy.shape[1]),
    )
    return fig
