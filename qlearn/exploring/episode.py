"""A network's run (DQN, linear) as a page: one greedy episode, frame by frame, with the
Q-values of every action under each frame, and the evaluation curve beside it.

The frames are the env's ``rgb_array`` images (:func:`qlearn.drawing.animation.record_episode`),
each shrunk to :data:`FRAME_WIDTH` pixels and stored as a PNG of at most 64 colours, in
base64 inside the page; the Q-values are recorded for every step even when the frames
stop at ``max_frames``. The curve is ``evaluations.csv`` (columns ``step, mean, std,
episodes``: greedy evaluations during training) when the run folder has one, and
otherwise the training episodes' returns, which the page then says.
"""

import base64
import csv
import io
import math

import numpy as np
from PIL import Image

from qlearn.drawing.animation import action_names, record_episode

MAX_FRAMES = 500  # frames kept of the episode (its Q-values are kept for every step)
FRAME_WIDTH = 300  # pixels: enough to see the pole's angle, small enough to mail


def png_base64(frame, width=FRAME_WIDTH):
    """An ``(H, W, 3)`` uint8 frame as base64 of a PNG, shrunk to ``width`` pixels wide
    and quantised to 64 colours (the envs' frames are flat drawings: nothing is lost).

    >>> png_base64(np.zeros((4, 6, 3), np.uint8), width=3)[:8]   # the PNG signature
    'iVBORw0K'
    """
    image = Image.fromarray(np.asarray(frame, np.uint8))
    if image.width > width:
        height = max(1, round(image.height * width / image.width))  # a strip stays a row
        image = image.resize((width, height), Image.BILINEAR)
    buffer = io.BytesIO()
    image.quantize(64).save(buffer, format="PNG")
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def read_evaluations(path):
    """``evaluations.csv`` as ``{"x", "mean", "std", "episodes"}`` lists, or None if
    ``path`` does not exist; a malformed file is a one-line ``ValueError`` naming it."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except FileNotFoundError:
        return None
    curve = {"x": [], "mean": [], "std": [], "episodes": []}
    for line, row in enumerate(rows, start=2):
        try:
            values = [float(row[k]) for k in ("step", "mean", "std", "episodes")]
        except (KeyError, TypeError, ValueError):
            raise ValueError(
                f"{path}, line {line}: needs numbers in columns step, mean, std, episodes"
            ) from None
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"{path}, line {line}: {values} holds a non-finite number")
        for key, value in zip(curve, values):
            curve[key].append(value)
    return curve if curve["x"] else None


def training_curve(returns, lengths):
    """The training episodes' returns against the env step each ended at."""
    return {
        "x": np.cumsum(lengths).tolist(),
        "mean": [float(r) for r in returns],
        "std": None,
        "episodes": None,
    }


def episode_data(policy, q_values, env, *, seed, title, config, curve, max_frames=MAX_FRAMES):
    """What the episode page shows, as a JSON-ready dict: the greedy episode of ``policy``
    from ``env.reset(seed=seed)`` (``env`` renders ``rgb_array``), ``q_values(obs)`` at each
    step, and ``curve`` (:func:`read_evaluations` or :func:`training_curve`, with
    ``"kind"``: ``evaluation`` or ``training``)."""
    frames, qs, ret = record_episode(policy, q_values, env, seed, max_frames)
    return {
        "title": title,
        "env": config["env"],
        "seed": config.get("seed"),
        "agent": config.get("agent", ""),
        "actions": action_names(env),
        "frames": [png_base64(f) for f in frames],
        "q": [[float(v) for v in row] for row in qs],  # (steps, n_actions)
        "episode_seed": seed,
        "return": float(ret),
        "curve": curve,
    }
