"""qlearn/cli/play.py: a GIF holds the whole episode (or says where it stopped), actions carry
their names, and a failed write leaves no file behind."""

import contextlib
import errno
import io
import os
import re
import shutil

import gymnasium as gym
import numpy as np
import pytest
from PIL import Image

import qlearn  # noqa: F401  (registers qlearn/RobotArm-v0)
from qlearn.cli.commands import main
from qlearn.cli.play import action_names, frame_legend, play, record_episode, write_gif
from qlearn.cli.saved_run import load_agent


def balance(obs):
    """Push toward where the pole is falling: keeps CartPole up for all 500 steps."""
    return int(obs[2] + 0.5 * obs[3] > 0)


def q_values(obs):
    return np.array([-obs[2], obs[2]])


@pytest.mark.parametrize(
    "env_id, names",
    [
        ("CartPole-v1", ["left", "right"]),
        ("qlearn/RobotArm-v0", ["up", "right", "down", "left"]),
        ("Acrobot-v1", ["torque -1", "torque 0", "torque +1"]),
        ("MountainCar-v0", ["accelerate left", "don't accelerate", "accelerate right"]),
        ("FrozenLake-v1", ["left", "down", "right", "up"]),
        ("Blackjack-v1", ["stick", "hit"]),
        ("FrozenLake8x8-v1", ["0", "1", "2", "3"]),  # not in the table: the index
    ],
)
def test_actions_are_named_as_the_env_docs_name_them(env_id, names):
    assert action_names(gym.make(env_id)) == names


def _moves(env_id, row, col, **kwargs):
    """{action name: (row, col) change} of one step from cell (row, col), which has safe
    room on every side: the names checked against what each action does, not against the
    docs' list."""
    env = gym.make(env_id, **kwargs)
    grid = env.unwrapped
    moves = {}
    for action, name in enumerate(action_names(env)[:4]):
        env.reset(seed=0)
        if env_id.startswith("Taxi"):
            grid.s = grid.encode(row, col, 0, 1)
            new_row, new_col = list(grid.decode(env.step(action)[0]))[:2]
        else:
            width = grid.ncol if hasattr(grid, "ncol") else grid.shape[1]
            grid.s = row * width + col
            new_row, new_col = divmod(int(env.step(action)[0]), width)
        moves[name] = (new_row - row, new_col - col)
    return moves


@pytest.mark.parametrize(
    "env_id, cell, kwargs",
    [
        ("FrozenLake-v1", (2, 2), {"is_slippery": False}),  # frozen, next to ice only
        ("CliffWalking-v1", (1, 1), {}),  # two rows above the cliff
        ("Taxi-v4", (2, 2), {}),  # mid-grid, clear of walls
    ],
)
def test_grid_action_names_say_where_the_agent_moves(env_id, cell, kwargs):
    step = {"up": (-1, 0), "down": (1, 0), "left": (0, -1), "right": (0, 1)}
    step |= {"north": (-1, 0), "south": (1, 0), "east": (0, 1), "west": (0, -1)}
    moves = _moves(env_id, *cell, **kwargs)
    assert moves == {name: step[name] for name in moves}, moves


@pytest.mark.parametrize("limit", [120, pytest.param(500, marks=pytest.mark.slow)])
def test_the_whole_episode_is_recorded_and_written_by_default(tmp_path, limit):
    # 120 steps in the default run (a GIF of 500 frames takes 10 s to write), 500 in the slow one
    env = gym.make("CartPole-v1", render_mode="rgb_array", max_episode_steps=limit)
    frames, qs, ret = record_episode(balance, q_values, env, seed=0)
    assert ret == limit and len(frames) == len(qs) == limit  # truncated at the time limit
    written = write_gif(tmp_path / "cartpole.gif", frames, qs, ["left", "right"], title="t")
    with Image.open(tmp_path / "cartpole.gif") as gif:
        assert written == gif.n_frames == limit


def test_max_frames_caps_the_frames_but_the_q_values_cover_the_episode():
    env = gym.make("CartPole-v1", render_mode="rgb_array")
    frames, qs, ret = record_episode(balance, q_values, env, seed=0, max_frames=40)
    assert (len(frames), len(qs), ret) == (40, 500, 500.0)
    with pytest.raises(ValueError, match="max_frames=0 must be a positive integer"):
        record_episode(balance, q_values, env, seed=0, max_frames=0)


def test_robot_arm_frames_are_images_with_a_legend_of_their_colours(tmp_path):
    env = gym.make("qlearn/RobotArm-v0", render_mode="rgb_array")
    frames, qs, _ = record_episode(
        lambda obs: 1 if obs[0] < 5 else 0, lambda obs: np.zeros(4), env, seed=0
    )
    assert len(frames) == 10 and frames[0].ndim == 3  # 5 right, then 5 up
    assert [label for label, _ in frame_legend(env)] == ["arm", "target"]
    assert (
        write_gif(tmp_path / "arm.gif", frames, qs, action_names(env), legend=frame_legend(env))
        == 10
    )


def test_a_failed_write_leaves_no_file(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(OSError):
        write_gif(blocker / "x.gif", [np.zeros(4)], np.zeros((1, 2)))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


# -- the command itself: play() on small saved runs -------------------------------------------
ARM = ["--env-kwargs", '{"width": 3, "height": 2, "target": [2, 1]}', "--log-every", "1000"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A tabular RobotArm 3 x 2 (drawn as text) trained 20 episodes and one trained 1, and
    tabular CartPole (not drawn as text), 1 episode."""
    root = tmp_path_factory.mktemp("play")
    quiet = ["--eval-episodes", "1", "--snapshot-every", "0", "--out"]
    with contextlib.redirect_stdout(io.StringIO()):
        for name, args in (
            ("arm", [*ARM, "--episodes", "20"]),
            ("raw", [*ARM, "--episodes", "1"]),
            ("pole", ["--env", "CartPole-v1", "--episodes", "1"]),
        ):
            assert main(["train", "tabular", *args, *quiet, root / name]) == 0
    return root


def by_hand(run, seed, render_mode=None, shown=20):
    """The greedy episode of the saved table from reset seed ``seed``, played step by step:
    (the step lines play prints, the return)."""
    policy, env, header, q_values = load_agent(run, render_mode=render_mode)
    names = action_names(env)
    obs, _ = env.reset(seed=seed)
    lines, ret, done = [], 0.0, False
    while not done:
        action = policy(obs)
        if len(lines) < shown:
            drawn = f"{env.render()} \n\n" if render_mode == "ansi" else ""
            q = np.round(q_values(obs), 3)
            lines.append(
                f"{drawn}  step {len(lines):3d}  Q = {q}  action {action} ({names[action]})\n"
            )
        obs, reward, terminated, truncated, _ = env.step(action)
        ret, done = ret + reward, terminated or truncated
    return "".join(lines), ret


def test_one_episode_prints_its_first_steps_drawn_as_text_then_its_return(runs, capsys):
    assert play(runs / "arm", seed=3) == 0
    steps, ret = by_hand(runs / "arm", 3, "ansi")
    assert capsys.readouterr().out == f"{steps}episode 1: return {ret:.2f}\n"
    play(runs / "pole", seed=1)  # CartPole draws no text: the step lines alone, 20 at most
    steps, ret = by_hand(runs / "pole", 1)
    assert capsys.readouterr().out == f"{steps}episode 1: return {ret:.2f}\n"
    assert 0 < steps.count("\n") <= 20


def test_the_first_episode_starts_from_reset_seed_0_by_default(runs, capsys):
    play(runs / "arm")
    steps, ret = by_hand(runs / "arm", 0, "ansi")
    assert capsys.readouterr().out == f"{steps}episode 1: return {ret:.2f}\n"


def test_several_episodes_print_a_return_each_from_consecutive_reset_seeds(runs, capsys):
    assert play(runs / "arm", episodes=3, seed=5) == 0
    returns = [by_hand(runs / "arm", seed)[1] for seed in (5, 6, 7)]
    assert capsys.readouterr().out == "".join(
        f"episode {k + 1}: return {r:.2f}\n" for k, r in enumerate(returns)
    )


def test_best_plays_the_weights_in_best_npz(runs, capsys):
    shutil.copy(runs / "raw" / "checkpoint.npz", runs / "arm" / "best.npz")
    try:
        play(runs / "arm", seed=3, best=True)
    finally:
        (runs / "arm" / "best.npz").unlink()
    steps, ret = by_hand(runs / "raw", 3, "ansi")
    assert steps != by_hand(runs / "arm", 3, "ansi")[0]  # the two tables differ
    assert capsys.readouterr().out == f"{steps}episode 1: return {ret:.2f}\n"
    with pytest.raises(ValueError, match=r"^--best: .*arm has no best.npz \(training writes"):
        play(runs / "arm", best=True)


def test_a_gif_is_the_first_episode_drawn_with_its_title_and_legend(runs, capsys, monkeypatch):
    written = {}

    def write_gif(path, frames, qs, names, title, legend):
        written.update(path=path, frames=len(frames), qs=len(qs), names=names, title=title)
        written["legend"] = [label for label, _ in legend]

    monkeypatch.setattr("qlearn.cli.play.write_gif", write_gif)
    monkeypatch.setenv("SDL_VIDEODRIVER", "offscreen")  # one the user chose is kept
    gif = runs / "arm.gif"
    play(runs / "arm", episodes=2, seed=3, gif=gif)
    _, first = by_hand(runs / "arm", 3)
    _, second = by_hand(runs / "arm", 4)
    length = written["qs"]
    assert written == {
        "path": gif,
        "frames": length,
        "qs": length,
        "names": ["up", "right", "down", "left"],
        "title": "tabular on qlearn/RobotArm-v0: greedy episode (reset seed 3), "
        f"return {first:.2f}",
        "legend": ["arm", "target"],
    }
    assert capsys.readouterr().out == (
        f"wrote {gif}: the whole episode, {length} steps\n"
        f"episode 1: return {first:.2f}\nepisode 2: return {second:.2f}\n"
    )
    assert os.environ["SDL_VIDEODRIVER"] == "offscreen"


def test_a_gif_cut_by_max_frames_says_so_and_the_steps_are_printed_as_without_it(
    runs, capsys, monkeypatch, tmp_path
):
    monkeypatch.delenv("SDL_VIDEODRIVER", raising=False)
    gif = tmp_path / "cut.gif"
    steps, ret = by_hand(runs / "arm", 0, "rgb_array")
    length = steps.count("\n")
    assert length >= 2, steps
    play(runs / "arm", seed=0, gif=gif, max_frames=1)
    assert capsys.readouterr().out == (
        f"{steps}wrote {gif}: the first 1 of the episode's {length} steps (stopped early by "
        f"--max-frames 1; omit it for the whole episode)\nepisode 1: return {ret:.2f}\n"
    )
    with Image.open(gif) as image:
        assert image.n_frames == 1
    assert os.environ["SDL_VIDEODRIVER"] == "dummy"  # pygame draws off screen


def test_a_failed_gif_write_is_an_os_error_naming_the_gif(runs, monkeypatch, tmp_path):
    def full_disk(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr("qlearn.cli.play.write_gif", full_disk)
    with pytest.raises(OSError) as raised:
        play(runs / "arm", gif=tmp_path / "x.gif")
    error = raised.value
    assert (error.errno, error.strerror, error.filename) == (
        errno.ENOSPC,
        "No space left on device",
        str(tmp_path / "x.gif"),
    )


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"episodes": 0}, "--episodes 0 must be a positive integer"),
        ({"seed": -1}, "--seed -1 must be an integer >= 0"),
        (
            {"max_frames": 0},
            "--max-frames 0 must be a positive integer (omit it to record the whole episode)",
        ),
        ({"gif": "a.png"}, "--gif a.png must end in .gif"),
    ],
)
def test_bad_arguments_are_refused_before_anything_is_loaded(kwargs, message, tmp_path):
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        play(tmp_path / "no run", **kwargs)
