"""An episode as pictures: frames of the env beside the agent's Q-values, as a GIF.

Frames come from the env's ``rgb_array`` renderer. CartPole's renderer needs pygame, which
qlearn does not depend on; without it, a CartPole frame is drawn from the state instead
(cart, pole, track), which shows the same thing. Actions are named where the env's docs
name them (:data:`ACTION_NAMES`), by index otherwise. ``python -m qlearn play``
(:mod:`qlearn.cli.play`) shows a saved agent with them.
"""

import io

import numpy as np
from gymnasium.error import DependencyNotInstalled
from PIL import Image

from qlearn.harness import checkpoint
from qlearn.rollout import rollout

ACTION_NAMES = {  # env id without its version: the names of its Discrete actions, in order
    "CartPole": ("left", "right"),  # push the cart
    "qlearn/RobotArm": ("up", "right", "down", "left"),
    "Acrobot": ("torque -1", "torque 0", "torque +1"),
    "MountainCar": ("accelerate left", "don't accelerate", "accelerate right"),
    "LunarLander": ("do nothing", "fire left engine", "fire main engine", "fire right engine"),
    "FrozenLake": ("left", "down", "right", "up"),
    "CliffWalking": ("up", "right", "down", "left"),
    "Taxi": ("south", "north", "east", "west", "pick up", "drop off"),
    "Blackjack": ("stick", "hit"),
}

FRAME_LEGENDS = {  # env id without its version: what the colours of its rgb frames mean
    "qlearn/RobotArm": (("arm", (215, 50, 40)), ("target", (60, 170, 75))),
}


def _base_id(env):
    return env.spec.id.rsplit("-v", 1)[0] if env.spec else None


def frame_legend(env):
    """``[(label, (r, g, b))]`` for the colours of ``env``'s frames (empty if unknown)."""
    return list(FRAME_LEGENDS.get(_base_id(env), ()))


def action_names(env):
    """The names of ``env``'s actions (``"0"``, ``"1"``, ... for an env not in the table)."""
    n = int(env.action_space.n)
    names = ACTION_NAMES.get(_base_id(env))
    return list(names) if names and len(names) == n else [str(a) for a in range(n)]


def frame(env):
    """The env's ``rgb_array`` image (every other pixel if wider than 600), or for CartPole
    without pygame its state to draw."""
    try:
        image = env.render()  # (H, W, 3)
        step = max(1, image.shape[1] // 300)  # <= ~300 px wide: 500 frames fit in memory
        return image[::step, ::step]
    except DependencyNotInstalled:
        if env.spec is None or not env.spec.id.startswith("CartPole"):
            raise ValueError(
                f"rendering {env.spec.id if env.spec else env} needs "
                "pygame: pip install 'gymnasium[classic-control]'"
            ) from None
        return np.array(env.unwrapped.state, dtype=np.float64)


def record_episode(policy, q_values, env, seed, max_frames=None):
    """Run one greedy episode to its end. Returns the first ``max_frames`` frames (all of
    them by default), the Q-values of **every** step ``(length, n_actions)`` (so
    ``len(qs)`` is the episode's length even when the frames stop early), and the return."""
    if max_frames is not None and max_frames < 1:
        raise ValueError(f"max_frames={max_frames} must be a positive integer (or None: all)")
    frames, qs = [], []

    def act(obs):  # sees each state before its step: the frame and Q-values it acts on
        if max_frames is None or len(frames) < max_frames:
            frames.append(frame(env))
        qs.append(np.asarray(q_values(obs), dtype=np.float64))
        return policy(obs)

    ret, _ = rollout(act, env, seed=seed)
    return frames, np.array(qs), ret


class _CartPole:
    """CartPole's state ``(x, x_dot, theta, theta_dot)`` as a track, a cart and a pole."""

    def __init__(self, ax):
        from matplotlib.patches import Rectangle

        ax.plot([-2.4, 2.4], [0, 0], color="gray", lw=2)  # the track
        self.cart = ax.add_patch(Rectangle((-0.25, -0.1), 0.5, 0.2, color="black"))
        (self.pole,) = ax.plot([0, 0], [0.1, 1.1], color="tab:orange", lw=6)
        self.artists = [self.cart, self.pole]
        ax.set(xlim=(-2.6, 2.6), ylim=(-0.4, 1.4), aspect="equal", xticks=[], yticks=[])

    def draw(self, state):
        x, _, theta, _ = state
        self.cart.set_x(x - 0.25)
        self.pole.set_data([x, x + np.sin(theta)], [0.1, 0.1 + np.cos(theta)])


class _Image:
    def __init__(self, ax, first):
        self.image = ax.imshow(first)
        self.artists = [self.image]
        ax.set(xticks=[], yticks=[])

    def draw(self, frame):
        self.image.set_data(frame)


def _white_kept(quantized):
    """``quantized`` with the palette entry nearest white made exactly white. The octree
    gives each cube of colours their mean, so the background's white, sharing its cube with
    the light greys of anti-aliased edges and text, can come out a grey: the whole GIF's
    background with it."""
    colours = np.array(quantized.getpalette(), dtype=np.int64).reshape(-1, 3)
    colours[int(np.abs(colours - 255).sum(axis=1).argmin())] = 255
    quantized.putpalette(colours.astype(np.uint8).ravel().tolist())
    return quantized


def write_gif(path, frames, qs, action_names=None, fps=30, title=None, legend=()):
    """Animate ``frames`` with a bar chart of each step's Q-values beside them (the greedy
    action in green, named by ``action_names``); each frame says ``step i of T`` with ``T =
    len(qs)`` the whole episode; ``legend`` is :func:`frame_legend`'s list. ``path`` is
    written atomically (never a partial file). Returns the number of frames written."""
    if len(frames) == 0:
        raise ValueError("no frames to write")
    # matplotlib loads here, not at import (plots.figure_and_axes says why)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    fig = Figure(figsize=(7, 3.2), dpi=80, layout="constrained")
    canvas = FigureCanvasAgg(fig)
    ax_env, ax_q = fig.subplots(1, 2, width_ratios=[2, 1])
    names = list(action_names or [str(a) for a in range(qs.shape[1])])
    env_view = _CartPole(ax_env) if np.ndim(frames[0]) == 1 else _Image(ax_env, frames[0])
    # The axis takes in 0, so that a bar's height is its value: on an axis cut at 26, 29
    # would look like half of 33. Nearly equal Q-values then look nearly equal, which is
    # what they are; the number on each bar tells them apart.
    lo, hi = min(0.0, float(qs[: len(frames)].min())), max(0.0, float(qs[: len(frames)].max()))
    hi = hi if hi > lo else 1.0  # all zero (an untrained table): an axis from 0 to 1
    # Beyond 3 bars a number like 0.00072 is wider than its bar: it stands upright.
    upright = len(names) > 3
    pad = (0.35 if upright else 0.15) * (hi - lo) + 1e-6
    bars = ax_q.bar(names, qs[0], color="tab:gray")
    values = [
        ax_q.text(a, 0, "", ha="center", fontsize="small", rotation=90 * upright)
        for a in range(len(names))
    ]
    ax_q.set(ylim=(lo - pad * (lo < 0), hi + pad * (hi > 0)), title="Q(s, a)")
    ax_q.tick_params(axis="x", labelrotation=30 if max(map(len, names)) > 6 else 0)
    if title:
        fig.suptitle(title)
    if legend:
        ax_env.legend(
            handles=[Patch(color=np.array(rgb) / 255, label=label) for label, rgb in legend],
            loc="upper left",
            bbox_to_anchor=(1.0, 1.0),
            frameon=False,
            fontsize="small",
        )
    # Draw what never changes once (layout included), then only the moving artists on it.
    moving = [*env_view.artists, *bars, *values, ax_env.title]
    for artist in moving:
        artist.set_animated(True)
    canvas.draw()
    fig.set_layout_engine("none")
    background = canvas.copy_from_bbox(fig.bbox)
    images, palette = [], None
    for i, f in enumerate(frames):
        canvas.restore_region(background)
        env_view.draw(f)
        best = int(np.argmax(qs[i]))
        for a, (bar, value) in enumerate(zip(bars, values, strict=True)):
            bar.set_height(qs[i, a])
            bar.set_color("tab:green" if a == best else "tab:gray")
            value.set(y=qs[i, a], text=f"{qs[i, a]:.3g}", va="bottom" if qs[i, a] >= 0 else "top")
        ax_env.set_title(f"step {i + 1} of {len(qs)}, action: {names[best]}")
        for artist in moving:
            fig.draw_artist(artist)
        image = Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3])
        # One palette for every frame, from the first (which has all the colours): fast.
        palette = palette or _white_kept(image.quantize(method=Image.Quantize.FASTOCTREE))
        images.append(image.quantize(palette=palette, dither=Image.Dither.NONE))

    def save(file):
        buffer = io.BytesIO()  # encode fully before the file is touched
        images[0].save(
            buffer,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=round(1000 / fps),
            loop=0,
        )
        file.write(buffer.getvalue())

    checkpoint.atomic_write(path, save)
    return len(images)
