"""The book's Results page, from the stored reference curves (:mod:`qlearn.envs.references`):
per recipe, the median and interquartile band of its seeds' evaluations against env steps,
and a table of each seed's last evaluation over the seeds (the IQM with its 95% stratified
bootstrap interval, :func:`qlearn.statistics.summary`, then median, min and max) with the
training time the file records. Nothing here trains: it reads and draws.

>>> from qlearn.envs.references import reference
>>> row = final_row(reference("CliffWalking-v1"))
>>> row["iqm"], row["min"], row["seeds"]    # the optimal 13-step path on every seed
(-13.0, -13.0, 10)
"""

import re

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from qlearn.statistics import summary


def finals(ref):
    """Each seed's last evaluation mean ``(n,)``: the score a run ends its training with."""
    return np.array([m[-1] for m in ref.means])


def seconds_per_run(ref):
    """``(wall, cpu)`` seconds of one seed's run, from the file's first line ("in W s (C
    CPU s; ..."); ``cpu`` is None where the file records wall time alone."""
    wall = re.search(r" in (\d+(?:\.\d+)?) s\b", ref.made)
    cpu = re.search(r"\((\d+(?:\.\d+)?) CPU s", ref.made)
    n = len(ref.seeds)
    return (
        float(wall[1]) / n if wall else None,
        float(cpu[1]) / n if cpu else None,
    )


def final_row(ref):
    """The table's row of ``ref``: :func:`qlearn.statistics.summary` of :func:`finals`, with
    the number of seeds, their range, and the seconds of one run."""
    wall, cpu = seconds_per_run(ref)
    seeds = f"{ref.seeds.min()}-{ref.seeds.max()}"
    return summary(finals(ref), seed=0) | dict(
        env=ref.env, agent=ref.agent, seeds=len(ref.seeds), range=seeds, wall=wall, cpu=cpu
    )


def table(refs, anchors):
    """A plain-text table, one row per reference; ``anchors``: ``{(agent, env): (value,
    label)}``, the published or exact figure to read the row against."""
    head = ("recipe", "seeds", "IQM [95% CI]", "median", "min", "max", "s/run", "anchor")
    rows = [head]
    for ref in refs:
        r = final_row(ref)
        s = "-" if r["wall"] is None else f"{r['wall']:.0f} wall"  # a file with no times
        s = s if r["cpu"] is None else f"{r['cpu']:.1f} CPU"
        anchor = anchors.get((ref.agent, ref.env))
        rows.append(
            (
                f"{ref.agent} {ref.env}",
                r["range"],
                f"{r['iqm']:.4g} [{r['ci_low']:.4g}, {r['ci_high']:.4g}]",
                f"{r['median']:.4g}",
                f"{r['min']:.4g}",
                f"{r['max']:.4g}",
                s,
                anchor[1] if anchor else "-",
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(head))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in rows)


def draw_bands(refs, anchors, columns=3):
    """One panel per reference: the median over seeds of the evaluation mean against env
    steps, the band between the 25th and 75th percentiles, each seed faint, and the
    anchor as a dashed line."""
    rows = -(-len(refs) // columns)
    fig = Figure(figsize=(4.2 * columns, 3.0 * rows), layout="constrained")
    axes = fig.subplots(rows, columns, squeeze=False).ravel()
    for ax, ref in zip(axes, refs):
        for s, m in zip(ref.steps, ref.means):
            ax.plot(s, m, color="0.6", lw=0.5, alpha=0.5)
        steps, median, q25, q75 = ref.band()
        ax.fill_between(steps, q25, q75, color="C0", alpha=0.3, label="25th-75th percentile")
        ax.plot(steps, median, color="C0", lw=2, label=f"median of {len(ref.seeds)} seeds")
        anchor = anchors.get((ref.agent, ref.env))
        if anchor:
            ax.axhline(anchor[0], color="C3", ls="--", lw=1, label=anchor[1])
        ax.set_title(f"{ref.agent} {ref.env}", fontsize=10)
        ax.set_xlabel("env steps")
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x / 1000:g}k"))
        ax.set_ylabel("greedy evaluation return")
        ax.legend(fontsize=7, loc="lower right")
    for ax in axes[len(refs) :]:
        ax.set_visible(False)
    return fig
