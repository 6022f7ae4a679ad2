"""RobotArm: the tutorial's grid "robot arm" as a small, exactly solvable gymnasium env.

## Description
An arm's tip moves on a ``width x height`` grid and must reach a target cell. It is the
Keras tutorial's ``RobotArmEnv``, made a real MDP: the border is a wall, episodes end, and
the whole model is available as arrays so that value iteration can solve it exactly
(:meth:`RobotArmEnv.model`), as FrozenLake exposes ``P[s][a]``.

## Action Space
``Discrete(4)``: 0 up (y+1), 1 right (x+1), 2 down (y-1), 3 left (x-1). A move into the
border leaves the position unchanged.

## Observation Space
``MultiDiscrete([width, height])``: the position ``(x, y)`` as an int64 array, so a
Q-table has shape ``(width, height, 4)`` and is indexed ``q[x, y]``.

## Rewards
``-||new_position - target||`` (Euclidean): 0 on reaching the target, more negative the
further away the arm ends the step.

## Starting State
``start`` (default ``(0, 0)``); with ``start=None`` a uniformly random non-target cell at
each reset. ``reset(options={"start": (x, y)})`` starts from a given cell.

## Episode End
``terminated`` when the new position is the target. ``truncated`` after ``max_steps``
steps: a time limit, not a property of the MDP.

## Arguments
``RobotArmEnv(width=10, height=10, target=(5, 5), start=(0, 0), max_steps=100,
render_mode=None)``; ``render_mode`` is ``"ansi"`` (text) or ``"rgb_array"`` (an image).

>>> env = RobotArmEnv(width=3, height=2, target=(2, 1), render_mode="ansi")
>>> obs, info = env.reset(seed=0)
>>> obs
array([0, 0])
>>> obs, reward, terminated, truncated, info = env.step(1)     # right
>>> obs, round(reward, 4), terminated, truncated
(array([1, 0]), -1.4142, False, False)
>>> print(env.render())
. . T
. A .
"""

import gymnasium as gym
import numpy as np
from gymnasium import spaces

UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3
MOVES = np.array([[0, 1], [1, 0], [0, -1], [-1, 0]])  # (4, 2): action -> (dx, dy)
ACTION_ARROWS = "^>v<"


class RobotArmEnv(gym.Env):
    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(
        self, width=10, height=10, target=(5, 5), start=(0, 0), max_steps=100, render_mode=None
    ):
        for name, v in (("width", width), ("height", height), ("max_steps", max_steps)):
            if not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name}={v!r} must be a positive integer")
        if width * height < 2:
            raise ValueError(f"a {width}x{height} grid has no room for a start and a target")
        self.width, self.height, self.max_steps = int(width), int(height), int(max_steps)
        self.target = self._cell("target", target)
        self.start = None if start is None else self._cell("start", start)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}; valid: None, 'ansi', 'rgb_array'")
        self.render_mode = render_mode
        self.observation_space = spaces.MultiDiscrete([self.width, self.height])
        self.action_space = spaces.Discrete(4)
        self._pos = self.start if self.start is not None else np.zeros(2, np.int64)
        self._steps = 0

    def _cell(self, name, cell):
        """Validate a grid cell: inside the grid and, for a start, not the target."""
        c = np.asarray(cell)
        if c.shape != (2,) or not np.issubdtype(c.dtype, np.integer):
            raise ValueError(f"{name}={cell!r} must be a pair of integers (x, y)")
        if not (0 <= c[0] < self.width and 0 <= c[1] < self.height):
            raise ValueError(
                f"{name}={tuple(int(i) for i in c)} is off the "
                f"{self.width}x{self.height} grid; x must be in "
                f"[0, {self.width - 1}] and y in [0, {self.height - 1}]"
            )
        if name != "target" and np.array_equal(c, self.target):
            raise ValueError(
                f"{name}={tuple(int(i) for i in c)} is the target; "
                "the arm must start somewhere else"
            )
        return c.astype(np.int64)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        start = (options or {}).get("start")
        if start is not None:
            self._pos = self._cell("start", start)
        elif self.start is not None:
            self._pos = self.start.copy()
        else:  # uniform over the width*height - 1 non-target cells
            k = self.np_random.integers(self.width * self.height - 1)
            k += k >= self.target[0] * self.height + self.target[1]  # skip the target
            self._pos = np.array(divmod(int(k), self.height), dtype=np.int64)
        self._steps = 0
        return self._pos.copy(), {}

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(
                f"action={action!r}; valid actions are 0 (up), 1 (right), 2 (down), 3 (left)"
            )
        self._pos = self._move(self._pos, int(action))
        self._steps += 1
        reward = -float(np.linalg.norm(self._pos - self.target))
        terminated = bool(np.array_equal(self._pos, self.target))
        truncated = self._steps >= self.max_steps and not terminated
        return self._pos.copy(), reward, terminated, truncated, {}

    def _move(self, pos, action):
        limit = (self.width - 1, self.height - 1)
        return np.clip(pos + MOVES[action], 0, limit)

    def model(self):
        """The MDP as arrays, for dynamic programming (the dynamics are deterministic):

        - ``next_state``: ``(width, height, 4, 2)`` int, the cell each action leads to;
        - ``reward``: ``(width, height, 4)``, the reward of that step;
        - ``terminated``: ``(width, height, 4)`` bool, whether that step ends the MDP.
        """
        x, y = np.meshgrid(np.arange(self.width), np.arange(self.height), indexing="ij")
        cells = np.stack([x, y], axis=-1)  # (W, H, 2)
        limit = np.array([self.width - 1, self.height - 1])
        next_state = np.clip(cells[:, :, None, :] + MOVES, 0, limit)  # (W, H, 4, 2)
        reward = -np.linalg.norm(next_state - self.target, axis=-1)  # (W, H, 4)
        terminated = np.all(next_state == self.target, axis=-1)  # (W, H, 4)
        return next_state, reward, terminated

    def render(self):
        if self.render_mode == "ansi":
            return self._render_text()
        if self.render_mode == "rgb_array":
            return self._render_image()
        return None

    def _render_text(self):
        rows = []
        for y in reversed(range(self.height)):  # y grows upward, as in the tutorial
            row = []
            for x in range(self.width):
                cell = (x, y)
                row.append(
                    "A" if cell == tuple(self._pos) else "T" if cell == tuple(self.target) else "."
                )
            rows.append(" ".join(row))
        return "\n".join(rows)

    def _render_image(self, cell=24):
        img = np.full((self.height * cell, self.width * cell, 3), 245, dtype=np.uint8)
        img[::cell, :] = img[:, ::cell] = 200  # grid lines

        def paint(pos, color, margin):
            row = (self.height - 1 - pos[1]) * cell  # image rows run downward
            col = pos[0] * cell
            img[row + margin : row + cell - margin, col + margin : col + cell - margin] = color

        paint(self.target, (60, 170, 75), 2)
        paint(self._pos, (215, 50, 40), 6)
        return img
