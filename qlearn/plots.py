"""Pictures with matplotlib: learning curves and policy maps.

These draw on a ``matplotlib.axes.Axes`` you pass (so lessons can lay out their own
figures) or on a new :class:`matplotlib.figure.Figure` that needs no display: saving a
figure works on a headless machine and never touches pyplot's global state.
"""

import numpy as np
from matplotlib.figure import Figure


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


def plot_learning_curve(returns, ax=None, window=100, label=None, title="Learning curve"):
    """Episode returns (faint) and their ``window``-episode moving mean."""
    fig, ax = _axes(ax, figsize=(7, 4), layout="constrained")
    episodes = np.arange(1, len(returns) + 1)
    line, = ax.plot(episodes, returns, alpha=0.25, lw=0.8)
    ax.plot(episodes, moving_mean(returns, window), color=line.get_color(),
            label=label or f"{window}-episode mean")
    ax.set(xlabel="episode", ylabel="return", title=title)
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    return fig


def plot_runs(curves, ax=None, window=100):
    """Several runs on one figure. ``curves`` maps a label to a list of return sequences
    (one per seed); with several seeds it draws the mean of their moving means and a band
    from the lowest to the highest seed."""
    fig, ax = _axes(ax, figsize=(7, 4), layout="constrained")
    for label, runs in curves.items():
        n = min(len(r) for r in runs)
        means = np.stack([moving_mean(r[:n], window) for r in runs])      # (seeds, n)
        x = np.arange(1, n + 1)
        line, = ax.plot(x, means.mean(0), label=f"{label} ({len(runs)} run"
                        f"{'s' if len(runs) > 1 else ''})")
        if len(runs) > 1:
            ax.fill_between(x, means.min(0), means.max(0), color=line.get_color(), alpha=0.2)
    ax.set(xlabel="episode", ylabel=f"return ({window}-episode mean)")
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    return fig


def plot_policy_grid(q, ax=None, arrows="^>v<", title="Greedy policy and V*"):
    """A grid Q-table ``(width, height, 4)``: V = max_a Q as a heatmap, the greedy action as
    an arrow in each cell (y grows upward, as in the RobotArm env)."""
    fig, ax = _axes(ax, figsize=(5, 4.5), layout="constrained")
    v = q.max(-1).T                                                     # (height, width)
    im = ax.imshow(v, origin="lower", cmap="viridis")
    fig.colorbar(im, ax=ax, label="max_a Q(s, a)")
    for x, y in np.ndindex(q.shape[:2]):
        ax.text(x, y, arrows[int(np.argmax(q[x, y]))], ha="center", va="center",
                color="white", fontsize=10)
    ax.set(xlabel="x", ylabel="y", title=title)
    return fig


def plot_policy_heatmap(q, xaxis, yaxis, ax=None, labels=("theta bin", "theta_dot bin"),
                        action_names=("left", "right")):
    """The greedy action of a discretised Q-table over two observation axes (others at
    their middle bin, e.g. CartPole's (theta, theta_dot)); unvisited cells (all-equal Q)
    are blank."""
    fig, ax = _axes(ax, figsize=(5, 4), layout="constrained")
    index = [s // 2 for s in q.shape[:-1]]
    index[xaxis] = index[yaxis] = slice(None)
    table = q[tuple(index)]                                  # (n_x, n_y, n_actions)
    if xaxis > yaxis:
        table = table.transpose(1, 0, 2)
    greedy = np.argmax(table, -1).astype(float)
    greedy[np.ptp(table, axis=-1) == 0] = np.nan             # never updated: no preference
    im = ax.imshow(greedy.T, origin="lower", cmap="coolwarm", vmin=0,
                   vmax=len(action_names) - 1, aspect="auto")
    cbar = fig.colorbar(im, ax=ax, ticks=range(len(action_names)))
    cbar.ax.set_yticklabels(action_names)
    ax.set(xlabel=labels[0], ylabel=labels[1], title="Greedy action")
    return fig
