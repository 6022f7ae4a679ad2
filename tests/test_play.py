"""qlearn/play.py: a GIF holds the whole episode (or says where it stopped), actions carry
their names, and a failed write leaves no file behind."""

import gymnasium as gym
import numpy as np
import pytest
from PIL import Image

import qlearn  # noqa: F401  (registers qlearn/RobotArm-v0)
from qlearn.play import action_names, frame_legend, record_episode, write_gif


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
        ("FrozenLake-v1", ["0", "1", "2", "3"]),  # not in the table: the index
    ],
)
def test_actions_are_named_as_the_env_docs_name_them(env_id, names):
    assert action_names(gym.make(env_id)) == names


def test_the_whole_episode_is_recorded_and_written_by_default(tmp_path):
    env = gym.make("CartPole-v1", render_mode="rgb_array")
    frames, qs, ret = record_episode(balance, q_values, env, seed=0)
    assert ret == 500.0 and len(frames) == len(qs) == 500  # truncated at the time limit
    written = write_gif(tmp_path / "cartpole.gif", frames, qs, ["left", "right"], title="t")
    with Image.open(tmp_path / "cartpole.gif") as gif:
        assert written == gif.n_frames == 500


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
