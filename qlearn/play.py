"""Watching a trained agent: frames of the env beside the agent's Q-values, as a GIF.

Frames come from the env's ``rgb_array`` renderer. CartPole's renderer needs pygame, which
qlearn does not depend on; without it, a CartPole frame is drawn from the state instead
(cart, pole, track), which shows the same thing.
"""

import numpy as np
from gymnasium.error import DependencyNotInstalled
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle


def cartpole_frame(state, ax):
    """Draw CartPole's state ``(x, x_dot, theta, theta_dot)`` on ``ax``."""
    x, _, theta, _ = state
    ax.clear()
    ax.plot([-2.4, 2.4], [0, 0], color="gray", lw=2)                      # the track
    ax.add_patch(Rectangle((x - 0.25, -0.1), 0.5, 0.2, color="black"))    # the cart
    ax.plot([x, x + np.sin(theta)], [0.1, 0.1 + np.cos(theta)], color="tab:orange", lw=6)
    ax.set(xlim=(-2.6, 2.6), ylim=(-0.4, 1.4), aspect="equal", xticks=[], yticks=[])


def frame(env):
    """The env's ``rgb_array`` image; for CartPole without pygame, its state to draw."""
    try:
        return env.render()
    except DependencyNotInstalled:
        if env.spec is None or not env.spec.id.startswith("CartPole"):
            raise ValueError(f"rendering {env.spec.id if env.spec else env} needs "
                             "pygame: pip install 'gymnasium[classic-control]'") from None
        return np.array(env.unwrapped.state, dtype=np.float64)


def record_episode(policy, q_values, env, seed, max_frames=300):
    """Run one greedy episode to its end; returns its first ``max_frames`` frames, their
    Q-values, and the whole episode's return."""
    obs, _ = env.reset(seed=seed)
    frames, qs, ret, done = [], [], 0.0, False
    while not done:
        if len(frames) < max_frames:
            frames.append(frame(env))
            qs.append(np.asarray(q_values(obs), dtype=np.float64))
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        ret += reward
        done = terminated or truncated
    return frames, np.array(qs), ret


def write_gif(path, frames, qs, action_names=None, fps=30):
    """Animate ``frames`` with a bar chart of the Q-values beside each; saves ``path``."""
    fig = Figure(figsize=(7, 3), layout="constrained")
    ax_env, ax_q = fig.subplots(1, 2, width_ratios=[2, 1])
    names = action_names or [str(a) for a in range(qs.shape[1])]
    lo, hi = float(qs.min()), float(qs.max())
    pad = 0.1 * (hi - lo) + 1e-6

    def draw(i):
        frame = frames[i]
        if frame.ndim == 1:
            cartpole_frame(frame, ax_env)
        else:
            ax_env.clear()
            ax_env.imshow(frame)
            ax_env.set(xticks=[], yticks=[])
        ax_env.set_title(f"step {i}")
        ax_q.clear()
        colors = ["tab:green" if a == int(np.argmax(qs[i])) else "tab:gray"
                  for a in range(len(names))]
        ax_q.bar(names, qs[i], color=colors)
        ax_q.set(ylim=(lo - pad, hi + pad), title="Q(s, a)")
        return []

    FuncAnimation(fig, draw, frames=len(frames)).save(path, writer=PillowWriter(fps=fps))
