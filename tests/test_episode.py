"""qlearn/exploring/episode.py: the frames are small PNGs of at most 64 colours, the
evaluation curve is evaluations.csv's numbers or a one-line error naming its line, and the
episode page holds the greedy episode the env plays, step by step (the page itself:
tests/test_explore.py)."""

import base64
import io

import gymnasium
import numpy as np
import pytest
from PIL import Image

from qlearn.exploring.episode import episode_data, png_base64, read_evaluations, training_curve


def decoded(text):
    return Image.open(io.BytesIO(base64.b64decode(text, validate=True)))


def test_a_wide_frame_is_shrunk_to_the_width_keeping_its_aspect_and_a_narrow_one_is_kept():
    image = decoded(png_base64(np.zeros((10, 6, 3), np.uint8), width=3))
    assert image.format == "PNG" and image.size == (3, 5)  # 10 * 3 / 6 rows
    assert decoded(png_base64(np.zeros((7, 6, 3), np.uint8), width=4)).size == (4, 5)  # 4.67
    assert decoded(png_base64(np.zeros((10, 6, 3), np.uint8), width=6)).size == (6, 10)
    assert decoded(png_base64(np.zeros((2, 400, 3), np.uint8))).size == (300, 2)  # the default
    assert decoded(png_base64(np.zeros((1, 4, 3), np.uint8), width=2)).size == (2, 1)  # not 0


def test_a_frame_is_shrunk_by_the_bilinear_filter_worked_by_hand():
    # 0, 255, 0, 255 to two pixels: PIL's triangle filter widened 2x weighs the input
    # pixels at 0.5 and 1.5 from the output's centre 0.75 each and the one at 2.5 0.25:
    # 255 * 0.75 / 1.75 = 109.3, and (255 * 0.25 + 255 * 0.75) / 1.75 = 145.7
    frame = np.zeros((2, 4, 3), np.uint8)
    frame[:, 1::2] = 255
    pixels = np.asarray(decoded(png_base64(frame, width=2)).convert("RGB"))
    assert pixels[0, :, 0].tolist() == [109, 146] and pixels.shape == (1, 2, 3)


def test_a_frame_given_as_lists_of_ints_is_drawn_as_its_uint8_array():
    frame = [[[255, 0, 0], [0, 0, 255]]]
    assert decoded(png_base64(frame)).convert("RGB").getpixel((1, 0)) == (0, 0, 255)


def test_a_frame_of_many_colours_keeps_64_and_a_flat_drawing_all_of_its_own():
    many = np.arange(10 * 10 * 3, dtype=np.uint8).reshape(10, 10, 3) * 2  # 100 colours
    assert len(decoded(png_base64(many, width=10)).convert("RGB").getcolors()) == 64
    flat = np.zeros((4, 4, 3), np.uint8)
    flat[:2] = (255, 0, 0)
    colours = decoded(png_base64(flat)).convert("RGB").getcolors()
    assert sorted(c for _, c in colours) == [(0, 0, 0), (255, 0, 0)]


def write(path, text):
    path.write_text(text)
    return path


def test_evaluations_csv_is_read_as_floats_column_by_column(tmp_path):
    text = "step,mean,std,episodes\n100,-5.5,1.25,10\n200,3,0,10\n"
    curve = read_evaluations(write(tmp_path / "e.csv", text))
    assert curve == {
        "x": [100.0, 200.0],
        "mean": [-5.5, 3.0],
        "std": [1.25, 0.0],
        "episodes": [10.0, 10.0],
    }
    assert all(type(v) is float for values in curve.values() for v in values)
    assert read_evaluations(tmp_path / "none.csv") is None  # no file: no curve
    assert read_evaluations(write(tmp_path / "h.csv", "step,mean,std,episodes\n")) is None


@pytest.mark.parametrize(
    "rows, said",
    [
        ("1,2,3,4\n5,x,6,7\n", "line 3: needs numbers in columns step, mean, std, episodes"),
        ("1,2,3\n", "line 2: needs numbers"),  # a short row: std or episodes missing
        ("1,2,3,4,5\n1,2,3,4\n", None),  # a longer row: its extra field is no column
        ("1,nan,3,4\n", r"line 2: \[1.0, nan, 3.0, 4.0\] holds a non-finite number"),
        ("1,2,inf,4\n", "line 2: .* holds a non-finite number"),
    ],
)
def test_a_malformed_evaluations_csv_is_one_line_naming_the_file_and_line(tmp_path, rows, said):
    path = write(tmp_path / "e.csv", "step,mean,std,episodes\n" + rows)
    if said is None:
        assert read_evaluations(path)["x"] == [1.0, 1.0]
        return
    with pytest.raises(ValueError, match=f"^{path}, {said}"):
        read_evaluations(path)


def test_a_file_without_a_column_is_refused(tmp_path):
    path = write(tmp_path / "e.csv", "step,mean,std\n1,2,3\n")
    with pytest.raises(ValueError, match="line 2: needs numbers"):
        read_evaluations(path)


def test_the_training_curve_is_each_return_at_the_env_step_its_episode_ended():
    curve = training_curve(np.array([1.5, -2.0, 3.0], np.float32), [4, 6, 1])
    assert curve == {"x": [4, 10, 11], "mean": [1.5, -2.0, 3.0], "std": None, "episodes": None}
    assert all(type(v) is float for v in curve["mean"])


def test_the_episode_page_is_the_greedy_episode_the_env_plays_with_each_steps_q_values():
    make = dict(width=3, height=1, target=(2, 0), render_mode="rgb_array")
    env = gymnasium.make("qlearn/RobotArm-v0", **make)

    def q_values(obs):
        return [float(obs[0]), 0.5, -1.0, 2.0]

    right = 1  # up, right, down, left
    data = episode_data(
        lambda obs: right,
        q_values,
        env,
        seed=3,
        title="a title",
        config={"env": "qlearn/RobotArm-v0", "seed": 7, "agent": "dqn"},
        curve={"kind": "training"},
    )
    # the reference: the env played by hand from the same seed, two steps right to the target
    reference = gymnasium.make("qlearn/RobotArm-v0", **make)
    reference.reset(seed=3)
    rewards = [reference.step(right)[1] for _ in range(2)]
    assert data["return"] == sum(rewards) and type(data["return"]) is float
    assert data["q"] == [[0.0, 0.5, -1.0, 2.0], [1.0, 0.5, -1.0, 2.0]]
    assert len(data["frames"]) == 2 and decoded(data["frames"][0]).format == "PNG"
    assert data["actions"] == ["up", "right", "down", "left"]
    assert (data["title"], data["env"], data["seed"], data["agent"]) == (
        "a title",
        "qlearn/RobotArm-v0",
        7,
        "dqn",
    )
    assert data["episode_seed"] == 3 and data["curve"] == {"kind": "training"}
    short = episode_data(
        lambda obs: right,
        q_values,
        env,
        seed=3,
        title="",
        config={"env": "x"},
        curve=None,
        max_frames=1,
    )
    assert len(short["frames"]) == 1 and len(short["q"]) == 2  # Q-values of every step
    assert (short["seed"], short["agent"]) == (None, "")
