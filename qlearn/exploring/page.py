"""The explorer page: one self-contained HTML file that steps through a tabular run.

:func:`page_data` gathers what the page shows, as plain JSON: the grid
(:func:`qlearn.exploring.grids.grid_of`), the snapshots of Q and N(s, a) taken during
training (:mod:`qlearn.exploring.snapshots`), the returns of every episode, Q* from value
iteration where the env has a model (:func:`qlearn.dynamic_programming.value_iteration`,
at the run's gamma), and one greedy episode of the final table. Arrays travel as base64 of
their little-endian bytes, zlib-compressed (:func:`encode`; float32 for the snapshots).

:func:`render` pours that into ``explorer.html`` with ``explorer.css``, ``charts.js`` and
``explorer.js`` (package data, beside this file) inline: the page fetches nothing, needs
no server and opens from disk, from an e-mail or inside the book.
"""

import base64
import json
import re
import zlib
from importlib import resources

import numpy as np

from qlearn import tabular
from qlearn.dynamic_programming import value_iteration
from qlearn.exploring.grids import cell_of_states, grid_of
from qlearn.exploring.snapshots import TableSnapshots, default_every
from qlearn.harness.config import configure, to_dict
from qlearn.harness.run import Run
from qlearn.tabular import state_index

MAX_EPISODE_STEPS = 500  # a greedy episode is drawn up to this many steps
COLOURS = 17  # samples of viridis the page interpolates between
EPISODE_SEED_OFFSET = 10_000  # the greedy episode's reset seed: the run's + this, as the
# evaluation's (qlearn.cli.saved_run.EVAL_SEED_OFFSET): a start training never used


def encode(array, dtype):
    """``{"dtype", "shape", "b64"}``: ``array`` as ``dtype`` (little-endian), compressed with
    zlib (the page inflates it with the browser's own ``DecompressionStream``), in base64.
    Tables change little between snapshots and hold many equal entries, so this is often a
    tenth of the raw bytes or less.

    >>> encoded = encode(np.zeros(1000), "<f4")
    >>> encoded["dtype"], encoded["shape"], len(encoded["b64"]) < 100
    ('float32', [1000], True)
    >>> np.frombuffer(zlib.decompress(base64.b64decode(encoded["b64"])), "<f4").shape
    (1000,)
    """
    a = np.ascontiguousarray(array, dtype=dtype)
    return {
        "dtype": a.dtype.name,
        "shape": list(a.shape),
        "b64": base64.b64encode(zlib.compress(a.tobytes(), 9)).decode("ascii"),
    }


def greedy_episode(env, q, seed, grid, max_steps=MAX_EPISODE_STEPS):
    """One episode of the greedy policy of ``q`` (first best action) from
    ``env.reset(seed=seed)``: ``{"cells": [[layer, cell], ...] (one more than the steps),
    "actions", "rewards", "end"}``, ``end`` being ``terminated``, ``truncated`` or
    ``cut`` (still going after ``max_steps``)."""
    table = q.reshape(-1, q.shape[-1])  # (S, A)
    shape = q.shape[:-1]
    where = cell_of_states(grid, len(table))
    obs, _ = env.reset(seed=seed)
    states, actions, rewards, end = [], [], [], "cut"
    for _ in range(max_steps):
        s = int(np.ravel_multi_index(state_index(obs), shape))
        states.append(s)
        action = int(np.argmax(table[s]))
        obs, reward, terminated, truncated, _ = env.step(action)
        actions.append(action)
        rewards.append(float(reward))
        if terminated or truncated:
            end = "terminated" if terminated else "truncated"
            break
    states.append(int(np.ravel_multi_index(state_index(obs), shape)))
    return {
        "cells": where[states].tolist(),
        "actions": actions,
        "rewards": rewards,
        "end": end,
        "seed": seed,
    }


def optimal_q(env, gamma):
    """``(Q*, None)`` from value iteration, or ``(None, why not)``."""
    try:
        return value_iteration(env, gamma), None
    except ValueError as e:
        return None, f"no Q*: {e}"
    except RuntimeError as e:
        return None, f"no Q*: {e}"


def page_data(env, config, snapshots, final, returns, *, title, episode_seed, visits_known=True):
    """Everything the page shows, as a JSON-ready dict. ``config``: the run's settings
    (a dict with ``env``, ``algorithm``, ``gamma``, ``seed``, ``episodes``); ``snapshots``:
    ``(episodes, env_steps, q, visits)`` (:func:`~qlearn.exploring.snapshots.read_snapshots`);
    ``final``: ``(episode, env_steps, q, visits)`` of the table at the end, added as the last
    frame when the last snapshot is older; ``returns``: every episode's return;
    ``visits_known``: the visit counts are the run's (the page greys out cells not yet
    visited), not zeros standing in for counts no one kept."""
    grid = grid_of(env)
    episodes, env_steps, q, visits = snapshots
    n_actions = q.shape[-1]
    episodes, env_steps = list(map(int, episodes)), list(map(int, env_steps))
    q, visits = q.reshape(len(q), -1, n_actions), visits.reshape(len(visits), -1, n_actions)
    if final is not None and final[0] > episodes[-1]:
        episodes.append(int(final[0]))
        env_steps.append(int(final[1]))
        q = np.concatenate([q, final[2].reshape(1, -1, n_actions)])
        visits = np.concatenate([visits, final[3].reshape(1, -1, n_actions)])
    last_q = q[-1].reshape(*final[2].shape) if final is not None else q[-1]
    q_star, why = optimal_q(env, config["gamma"])
    from matplotlib import colormaps  # here, not at import (plots.figure_and_axes says why)

    viridis = colormaps["viridis"](np.linspace(0, 1, COLOURS))[:, :3]
    return {
        "title": title,
        "env": config["env"],
        "algorithm": config.get("algorithm", ""),
        "seed": config.get("seed"),
        "gamma": config["gamma"],
        "episodes_planned": config.get("episodes"),
        "grid": grid,
        "visits_known": visits_known,
        "snapshots": {
            "episodes": episodes,
            "env_steps": env_steps,
            "q": encode(q, "<f4"),
            "visits": encode(visits, "<i4"),
        },
        "returns": encode(np.asarray(returns), "<f4"),
        "q_star": None if q_star is None else encode(q_star.reshape(-1, n_actions), "<f8"),
        "q_star_note": why or f"value iteration on the env's model, gamma = {config['gamma']}",
        "episode": greedy_episode(env, last_q, episode_seed, grid),
        "viridis": ["#" + "".join(f"{round(255 * c):02x}" for c in rgb) for rgb in viridis],
    }


def explore_training(env, config=None, *, every=None, title=None, **settings):
    """Train as :func:`qlearn.tabular.train` does (same arguments, same numbers), keeping
    the table every ``every`` episodes (default: about 100 snapshots); returns
    ``(result, html)``, the page of that run. What a lesson calls to show its own run::

        result, html = explore_training(env, episodes=500, alpha=0.5, gamma=0.9, seed=0)
    """
    config = configure(tabular.TabularConfig, config, settings)
    watcher = TableSnapshots(default_every(config.episodes) if every is None else every)
    result = tabular.train(env, config, run=Run(watchers={"snapshots": watcher}))
    state = watcher.state()
    snapshots = (state["episodes"], state["env_steps"], state["q"], state["visits"])
    if not len(snapshots[0]):
        raise ValueError(f"every={every} is more than the run's {config.episodes} episodes")
    final = (len(result.returns), result.env_steps, result.q, result.visits)
    name = env.spec.id if env.spec is not None else type(env.unwrapped).__name__
    data = page_data(
        env,
        to_dict(config) | {"env": name},
        snapshots,
        final,
        result.returns,
        title=title or f"{config.algorithm} on {name}",
        episode_seed=config.seed + EPISODE_SEED_OFFSET,
    )
    return result, render(data)


def tables_page(env, tables, rewards, lengths, *, gamma, title, seed=0):
    """The page of a run whose tables were kept by hand, one after every episode: for a
    loop that is not :func:`qlearn.tabular.train` (Dyna-Q's ``train_dyna(..., until=...)``).
    ``rewards``: every env step's, ``lengths``: every episode's steps. No visit counts are
    known: they show as 0."""
    q = np.stack([np.asarray(t, np.float32) for t in tables])  # (episodes, S, A)
    ends = np.cumsum(lengths[: len(q)])
    returns = [float(np.sum(rewards[a:b])) for a, b in zip([0, *ends[:-1]], ends)]
    episodes = np.arange(1, len(q) + 1)
    snapshots = (episodes, ends, q, np.zeros(q.shape, np.int32))
    config = {"env": env.spec.id if env.spec else type(env.unwrapped).__name__, "gamma": gamma}
    data = page_data(
        env,
        config | {"seed": seed, "algorithm": "Dyna-Q"},
        snapshots,
        None,
        returns,
        title=title,
        episode_seed=seed + EPISODE_SEED_OFFSET,
        visits_known=False,
    )
    return render(data)


def render(data, page="explorer"):
    """The page: ``{page}.html`` with ``explorer.css``, ``charts.js`` (what the pages
    share) and ``{page}.js`` inline, and ``data`` as JSON; ``page`` is ``explorer`` (a
    tabular run) or ``episode`` (a recorded episode of a network's run)."""
    files = resources.files("qlearn.exploring")
    html = (files / f"{page}.html").read_text(encoding="utf-8")
    style = (files / "explorer.css").read_text(encoding="utf-8")
    script = "\n".join(
        (files / name).read_text(encoding="utf-8") for name in ("charts.js", f"{page}.js")
    )
    # "</" inside a <script> element would end it early; JSON may write it as "<\/"
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    fill = {
        "TITLE": _escape(data["title"]),
        "/*STYLE*/": style,
        "/*SCRIPT*/": script,
        "/*DATA*/": payload,
    }
    # one pass over the template: what goes in (a title, the data) is never searched for
    # marks, so a learner's title that holds "/*DATA*/" stays a title
    return re.sub("|".join(map(re.escape, fill)), lambda m: fill[m.group(0)], html)


def _escape(text):
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
