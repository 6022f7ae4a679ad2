"""qlearn/drawing/animation.py: what a GIF of a short episode shows, read back from the figure
as each frame is taken and from the GIF's own pixels and timings (PIL), against values worked
by hand and the env's own state; a few frames each, never the long episode of test_play.py."""

import warnings
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import DependencyNotInstalled
from matplotlib.backends import backend_agg
from matplotlib.colors import to_hex
from PIL import Image, ImageSequence

import qlearn  # noqa: F401  (registers qlearn/RobotArm-v0)
from qlearn.drawing.animation import (
    _base_id,
    action_names,
    frame,
    frame_legend,
    record_episode,
    write_gif,
)

GREEN, GREY, ORANGE = (44, 160, 44), (127, 127, 127), (255, 127, 14)  # tab:green, gray, orange
WHITE, BLACK = (255, 255, 255), (0, 0, 0)


def _write(monkeypatch, tmp_path, frames, qs, **kwargs):
    """write_gif's GIF as RGB arrays, the figure, and what it showed as each frame's pixels
    were taken: the bars, the numbers on them, the env view's title and artists."""
    shots, figures = [], []

    class Canvas(backend_agg.FigureCanvasAgg):
        def __init__(self, figure):
            super().__init__(figure)
            figures.append(figure)

        def buffer_rgba(self):
            ax_env, ax_q = self.figure.axes
            shots.append(
                {
                    "heights": [p.get_height() for p in ax_q.patches],
                    "colours": [to_hex(p.get_facecolor()) for p in ax_q.patches],
                    "texts": [t.get_text() for t in ax_q.texts],
                    "ys": [t.get_position()[1] for t in ax_q.texts],
                    "vas": [t.get_va() for t in ax_q.texts],
                    "title": ax_env.get_title(),
                    "cart": [
                        (p.get_x(), p.get_y(), p.get_width(), p.get_height())
                        for p in ax_env.patches
                    ],
                    "lines": [np.array(line.get_data(), dtype=float) for line in ax_env.lines],
                    "images": [np.array(i.get_array()) for i in ax_env.images],
                    "drawn": np.asarray(super().buffer_rgba())[..., :3].astype(int),
                }
            )
            return super().buffer_rgba()

    monkeypatch.setattr(backend_agg, "FigureCanvasAgg", Canvas)  # write_gif imports it
    path = tmp_path / "episode.gif"
    written = write_gif(path, frames, qs, **kwargs)
    with Image.open(path) as gif:
        pixels = [np.asarray(f.convert("RGB")).astype(int) for f in ImageSequence.Iterator(gif)]
    assert written == len(pixels) == len(shots), (written, len(pixels), len(shots))
    (fig,) = figures
    return pixels, fig, shots


def _pixel(fig, ax, x, y):
    """The (row, column) of data point (x, y) of ``ax`` in the figure's image."""
    col, row_up = ax.transData.transform((x, y))
    return int(round(fig.bbox.height - row_up)), int(round(col))


def _near(rgb, reference, tol=12):
    return bool(np.all(np.abs(np.asarray(rgb) - reference) <= tol))


STATES = [np.array([0.0, 0, 0.0, 0]), np.array([1.0, 0, np.pi / 6, 0])]


# -- the Q bars ----------------------------------------------------------------------------


def test_each_frames_bars_stand_at_its_q_values_with_the_greedy_one_green(monkeypatch, tmp_path):
    qs = np.array([[1.0, 2.0], [3.0, -1.0], [0.5, 0.25]])
    _, _, shots = _write(monkeypatch, tmp_path, STATES + STATES[:1], qs)
    green, grey = "#2ca02c", "#7f7f7f"
    by_hand = [[grey, green], [green, grey], [green, grey]]  # the argmax of each row
    for i, shot in enumerate(shots):
        assert shot["heights"] == qs[i].tolist(), (i, shot["heights"])
        assert shot["colours"] == by_hand[i], (i, shot["colours"])


def test_a_tie_makes_the_first_of_the_equal_actions_green(monkeypatch, tmp_path):
    _, _, shots = _write(monkeypatch, tmp_path, STATES[:1], np.array([[2.0, 5.0, 5.0]]))
    assert shots[0]["colours"] == ["#7f7f7f", "#2ca02c", "#7f7f7f"]


def test_the_gif_shows_each_frames_bars_and_nothing_of_the_frame_before(monkeypatch, tmp_path):
    qs = np.array([[4.0, 1.0], [1.0, 4.0]])
    pixels, fig, _ = _write(monkeypatch, tmp_path, STATES, qs)
    ax_q = fig.axes[1]
    for i, image in enumerate(pixels):
        best = int(np.argmax(qs[i]))
        for a in range(2):
            inside = image[_pixel(fig, ax_q, a, qs[i, a] / 2)]
            assert _near(inside, GREEN if a == best else GREY), (i, a, inside)
            above = image[_pixel(fig, ax_q, a, (qs[i, a] + 4.0) / 2 + 0.5)]
            if qs[i, a] < 3:  # where frame 1's taller bar stood, frame 2 shows none of it
                assert _near(above, WHITE), (i, a, above)


def test_each_bar_carries_its_value_in_three_digits_above_or_below_it(monkeypatch, tmp_path):
    qs = np.array([[2 / 3, -1234.5, 0.00072, 0.0]])
    _, _, (shot,) = _write(monkeypatch, tmp_path, STATES[:1], qs)
    assert shot["texts"] == ["0.667", "-1.23e+03", "0.00072", "0"]
    assert shot["ys"] == qs[0].tolist()
    assert shot["vas"] == ["bottom", "top", "bottom", "bottom"]  # 0 stands on the axis


def test_the_numbers_stand_upright_beyond_three_actions(monkeypatch, tmp_path):
    for n, rotation in [(3, 0.0), (4, 90.0)]:
        _, fig, _ = _write(monkeypatch, tmp_path, STATES[:1], np.arange(n)[None] % 2)
        assert [t.get_rotation() for t in fig.axes[1].texts] == [rotation] * n, n
        assert all(t.get_ha() == "center" for t in fig.axes[1].texts)


@pytest.mark.parametrize(
    "q, ylim",
    [  # by hand: the padding is 0.15 of the span (0.35 past 3 actions) + 1e-6, on the far side
        ([26.0, 29.0, 33.0], (0.0, 33 + 0.15 * 33 + 1e-6)),  # 0 taken in below
        ([-26.0, -29.0, -33.0], (-33 - 0.15 * 33 - 1e-6, 0.0)),  # and above
        ([-2.0, 3.0], (-2 - 0.75 - 1e-6, 3 + 0.75 + 1e-6)),  # both sides padded
        ([1.0, 2.0, 3.0, 4.0], (0.0, 4 + 0.35 * 4 + 1e-6)),  # upright numbers need more room
        ([0.25, 0.5], (0.0, 0.5 + 0.15 * 0.5 + 1e-6)),  # values of a success rate, below 1
    ],
)
def test_the_q_axis_takes_in_zero_and_pads_the_side_the_bars_grow_to(
    monkeypatch, tmp_path, q, ylim
):
    qs = np.array([q, q])
    _, fig, _ = _write(monkeypatch, tmp_path, STATES, qs)
    assert fig.axes[1].get_ylim() == pytest.approx(ylim, abs=1e-9)
    assert fig.axes[1].get_title() == "Q(s, a)"


def test_the_q_axis_spans_the_frames_written_not_the_steps_after_them(monkeypatch, tmp_path):
    qs = np.array([[1.0, 2.0], [-1.0, 4.0], [-100.0, 100.0]])  # step 3 has no frame
    _, fig, _ = _write(monkeypatch, tmp_path, STATES, qs)
    pad = 0.15 * 5 + 1e-6
    assert fig.axes[1].get_ylim() == pytest.approx((-1 - pad, 4 + pad), abs=1e-9)


def test_q_values_all_zero_get_an_axis_from_zero_to_one_without_a_warning(monkeypatch, tmp_path):
    # an untrained table: matplotlib would warn of identical limits (0, 0) and pick its own
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, fig, _ = _write(monkeypatch, tmp_path, STATES[:1], np.zeros((1, 2)))
    assert fig.axes[1].get_ylim() == pytest.approx((0.0, 1 + 0.15 * 1 + 1e-6), abs=1e-9)


# -- names, titles, legend -----------------------------------------------------------------


def test_each_frame_is_titled_with_its_step_of_the_whole_episode_and_its_greedy_action(
    monkeypatch, tmp_path
):
    qs = np.array([[0.0, 1.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0], [0.0, 1.0]])
    _, _, shots = _write(monkeypatch, tmp_path, STATES, qs, action_names=["left", "right"])
    assert [s["title"] for s in shots] == [  # 2 frames of an episode of 5 steps
        "step 1 of 5, action: right",
        "step 2 of 5, action: left",
    ]


def test_without_names_the_actions_are_their_indices(monkeypatch, tmp_path):
    _, fig, shots = _write(monkeypatch, tmp_path, STATES[:1], np.array([[0.0, 0.0, 1.0]]))
    assert [t.get_text() for t in fig.axes[1].get_xticklabels()] == ["0", "1", "2"]
    assert shots[0]["title"] == "step 1 of 1, action: 2"


@pytest.mark.parametrize(
    "names, rotation",
    [(["abcdef", "b"], 0), (["abcdefg", "b"], 30)],
)
def test_tick_labels_longer_than_six_letters_are_tilted(monkeypatch, tmp_path, names, rotation):
    _, fig, _ = _write(monkeypatch, tmp_path, STATES[:1], np.ones((1, 2)), action_names=names)
    ticks = fig.axes[1].get_xticklabels()
    assert [t.get_text() for t in ticks] == names
    assert [t.get_rotation() for t in ticks] == [rotation, rotation]
    assert {t.get_rotation() for t in fig.axes[1].get_yticklabels()} == {0.0}  # values level


def test_a_title_is_the_figures_the_env_gets_twice_the_q_charts_width_and_they_fill_it(
    monkeypatch, tmp_path
):
    _, fig, _ = _write(monkeypatch, tmp_path, STATES[:1], np.ones((1, 2)), title="greedy run")
    assert fig.get_suptitle() == "greedy run"
    ax_env, ax_q = fig.axes
    assert ax_env.get_legend() is None  # none asked for
    env_box, q_box = ax_env.get_position(original=True), ax_q.get_position(original=True)
    assert env_box.width / q_box.width == pytest.approx(2, rel=0.05), (env_box, q_box)
    renderer = fig.canvas.get_renderer()
    left, right = ax_env.get_tightbbox(renderer).x0, ax_q.get_tightbbox(renderer).x1
    width = fig.bbox.width  # a laid-out figure wastes no more than 2% a side
    assert 0 <= left < 0.02 * width and 0.98 * width < right <= width, (left, right, width)


def test_the_legend_names_each_colour_beside_the_env_without_a_frame(monkeypatch, tmp_path):
    legend = [("arm", (215, 50, 40)), ("target", (60, 170, 75))]
    image = np.full((24, 24, 3), 245, dtype=np.uint8)
    _, fig, _ = _write(monkeypatch, tmp_path, [image], np.ones((1, 2)), legend=legend)
    ax_env = fig.axes[0]
    drawn = ax_env.get_legend()
    assert [t.get_text() for t in drawn.get_texts()] == ["arm", "target"]
    assert [to_hex(p.get_facecolor()) for p in drawn.get_patches()] == ["#d73228", "#3caa4b"]
    assert not drawn.get_frame_on()
    assert fig.get_suptitle() == ""  # no title given, none drawn
    box, axes = drawn.get_window_extent(), ax_env.get_window_extent()
    assert axes.x1 - 1 <= box.x0 < axes.x1 + 10, (box, axes)  # just right of the env
    assert axes.y1 - 10 < box.y1 <= axes.y1, (box, axes)  # level with its top


def test_frame_legend_gives_the_robot_arms_colours_as_its_frames_draw_them():
    env = gym.make("qlearn/RobotArm-v0", render_mode="rgb_array")
    env.reset(seed=0)
    arm, target = env.unwrapped._pos, env.unwrapped.target
    image, height = env.render(), env.unwrapped.height

    def centre(cell):  # 24-pixel cells, y upward
        return tuple(int(c) for c in image[(height - 1 - cell[1]) * 24 + 12, cell[0] * 24 + 12])

    assert frame_legend(env) == [("arm", centre(arm)), ("target", centre(target))]
    frame_legend(env).clear()  # a copy: the table is not emptied
    assert len(frame_legend(env)) == 2
    assert frame_legend(gym.make("CartPole-v1")) == []


# -- env ids -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "spec, base",
    [
        (SimpleNamespace(id="CartPole-v1"), "CartPole"),
        (SimpleNamespace(id="qlearn/RobotArm-v0"), "qlearn/RobotArm"),
        (SimpleNamespace(id="Taxi-v4-v12"), "Taxi-v4"),  # only the last version
        (SimpleNamespace(id="Taxi"), "Taxi"),
        (None, None),
    ],
)
def test_an_env_id_loses_only_its_last_version(spec, base):
    assert _base_id(SimpleNamespace(spec=spec)) == base


def test_an_env_without_a_spec_gets_index_names_and_no_legend():
    env = SimpleNamespace(spec=None, action_space=gym.spaces.Discrete(3))
    assert action_names(env) == ["0", "1", "2"]
    assert frame_legend(env) == []
    two = SimpleNamespace(
        spec=SimpleNamespace(id="Acrobot-v1"), action_space=gym.spaces.Discrete(2)
    )
    assert action_names(two) == ["0", "1"]  # the table's three names do not fit two actions


# -- frames --------------------------------------------------------------------------------


def _render_env(width):
    image = np.zeros((4, width, 3), dtype=np.uint8)
    image[..., 0] = np.arange(width) % 256
    return SimpleNamespace(render=lambda: image, spec=None)


@pytest.mark.parametrize(
    "width, columns", [(299, 299), (599, 599), (600, 300), (899, 450), (900, 300)]
)
def test_a_frame_wider_than_600_pixels_keeps_every_nth_pixel_to_about_300(width, columns):
    image = frame(_render_env(width))
    step = -(-width // columns)  # by hand: 1, 1, 2, 2, 3
    assert image.shape[1] == columns
    assert image[0, :, 0].tolist() == [c % 256 for c in range(0, width, step)]
    assert image.shape[0] == len(range(0, 4, step))  # rows alike


def _no_pygame():
    raise DependencyNotInstalled("pygame is not installed")


def test_cartpole_without_pygame_gives_its_state_to_draw():
    env = gym.make("CartPole-v1", render_mode="rgb_array")
    env.reset(seed=3)
    env.step(1)
    env.render = _no_pygame
    state = frame(env)
    assert state.dtype == np.float64 and state.shape == (4,)
    assert state.tolist() == list(env.unwrapped.state)


def test_another_env_without_pygame_says_what_to_install():
    env = gym.make("Acrobot-v1", render_mode="rgb_array")
    env.render = _no_pygame
    with pytest.raises(ValueError) as error:
        frame(env)
    assert str(error.value) == (
        "rendering Acrobot-v1 needs pygame: pip install 'gymnasium[classic-control]'"
    )
    bare = SimpleNamespace(render=_no_pygame, spec=None)
    with pytest.raises(ValueError, match=r"^rendering namespace\(.*\) needs pygame: pip"):
        frame(bare)


# -- an episode ----------------------------------------------------------------------------


def test_an_episode_records_the_state_each_step_acts_on_and_every_steps_q_values():
    env = gym.make("CartPole-v1", render_mode="rgb_array", max_episode_steps=4)
    env.render = _no_pygame  # frames are then the states: comparable with what the policy sees
    seen = []

    def policy(obs):
        seen.append(np.array(obs, dtype=np.float64))
        return len(seen) % 2

    frames, qs, ret = record_episode(policy, lambda obs: [obs[0], 2 * obs[1]], env, seed=5)
    first, _ = gym.make("CartPole-v1").reset(seed=5)  # the seed starts the episode
    assert np.allclose(frames[0], first, atol=1e-6), (frames[0], first)
    assert ret == 4.0 and len(frames) == 4 and qs.shape == (4, 2) and qs.dtype == np.float64
    for t in range(4):
        assert np.allclose(frames[t], seen[t], atol=1e-6), t  # obs is the state in float32
        assert qs[t].tolist() == [seen[t][0], 2 * seen[t][1]], t


@pytest.mark.parametrize("max_frames, kept", [(1, 1), (2, 2), (4, 4), (9, 4), (None, 4)])
def test_max_frames_keeps_the_first_frames_and_every_steps_q_values(max_frames, kept):
    env = gym.make("CartPole-v1", render_mode="rgb_array", max_episode_steps=4)
    env.render = _no_pygame
    frames, qs, ret = record_episode(lambda o: 0, lambda o: [0.0, 1.0], env, 0, max_frames)
    assert (len(frames), len(qs), ret) == (kept, 4, 4.0)


@pytest.mark.parametrize("bad", [0, -1])
def test_max_frames_below_one_is_refused(bad):
    env = gym.make("CartPole-v1", max_episode_steps=2)
    with pytest.raises(ValueError) as error:
        record_episode(lambda o: 0, lambda o: [0.0, 1.0], env, 0, bad)
    assert str(error.value) == f"max_frames={bad} must be a positive integer (or None: all)"


# -- CartPole drawn from its state ---------------------------------------------------------


def test_cartpole_is_drawn_as_its_track_cart_and_unit_pole_at_the_states_x_and_theta(
    monkeypatch, tmp_path
):
    env = gym.make("CartPole-v1")
    env.reset(seed=1)
    states = [np.array(env.unwrapped.state)]
    for action in (1, 1, 0):
        env.step(action)
        states.append(np.array(env.unwrapped.state))
    states.append(np.array([1.0, 0.0, np.pi / 6, 0.0]))  # by hand: the tip at (1.5, 0.1 + .866)
    _, fig, shots = _write(monkeypatch, tmp_path, states, np.ones((len(states), 2)))
    ax_env = fig.axes[0]
    half_track, pole = env.unwrapped.x_threshold, 2 * env.unwrapped.length  # 2.4, 1.0
    for state, shot in zip(states, shots, strict=True):
        x, theta = state[0], state[2]
        track, drawn_pole = shot["lines"]
        assert track.tolist() == [[-half_track, half_track], [0.0, 0.0]]
        assert shot["cart"] == [pytest.approx((x - 0.25, -0.1, 0.5, 0.2))]  # centred on x
        tip = (x + pole * np.sin(theta), 0.1 + pole * np.cos(theta))  # pivot on the cart
        assert drawn_pole == pytest.approx(np.array([[x, tip[0]], [0.1, tip[1]]])), drawn_pole
    assert shots[-1]["lines"][1] == pytest.approx(np.array([[1, 1.5], [0.1, 0.1 + 3**0.5 / 2]]))
    assert ax_env.get_xlim() == (-2.6, 2.6) and ax_env.get_ylim() == (-0.4, 1.4)
    assert ax_env.get_aspect() == 1.0  # a pole of length 1 looks it, whatever its angle
    assert ax_env.get_xticks().size == ax_env.get_yticks().size == 0


def test_the_gif_shows_the_cart_black_and_the_pole_orange_where_the_state_puts_them(
    monkeypatch, tmp_path
):
    states = [np.array([-1.0, 0, 0.0, 0]), np.array([1.0, 0, np.pi / 6, 0])]
    pixels, fig, _ = _write(monkeypatch, tmp_path, states, np.ones((2, 2)))
    ax_env = fig.axes[0]
    for image, (x, _, theta, _) in zip(pixels, states, strict=True):
        middle = (x + 0.5 * np.sin(theta), 0.1 + 0.5 * np.cos(theta))
        assert _near(image[_pixel(fig, ax_env, x, 0.0)], BLACK), x
        assert _near(image[_pixel(fig, ax_env, *middle)], ORANGE), x
        other = image[_pixel(fig, ax_env, -x, 0.5)]  # nothing of the other state's cart
        assert not _near(other, BLACK) and not _near(other, ORANGE), (x, other)
        assert _near(image[_pixel(fig, ax_env, 2.0 * np.sign(x), 0.0)], GREY, tol=40), x  # track


def test_rgb_frames_are_shown_one_after_the_other_without_ticks(monkeypatch, tmp_path):
    first = np.zeros((6, 8, 3), dtype=np.uint8)
    second = np.full((6, 8, 3), 200, dtype=np.uint8)
    pixels, fig, shots = _write(monkeypatch, tmp_path, [first, second], np.ones((2, 2)))
    assert [s["images"][0].tolist() for s in shots] == [first.tolist(), second.tolist()]
    ax_env = fig.axes[0]
    assert ax_env.get_xticks().size == ax_env.get_yticks().size == 0
    centre = _pixel(fig, ax_env, 3.5, 2.5)  # pixel centres at integers
    assert _near(pixels[0][centre], BLACK) and _near(pixels[1][centre], (200, 200, 200))


def test_every_frame_is_the_first_frames_palette_nearest_to_what_was_drawn_undithered(
    monkeypatch, tmp_path
):
    qs = np.array([[4.0, 1.0], [1.0, 4.0]])
    pixels, _, shots = _write(monkeypatch, tmp_path, STATES, qs, title="t")
    with Image.open(tmp_path / "episode.gif") as gif:
        palette = np.array(gif.getpalette()).reshape(-1, 3)  # the first frame's
    for i, (image, shot) in enumerate(zip(pixels, shots, strict=True)):
        pairs = np.unique(_code(shot["drawn"]) << 24 | _code(image))  # each (drawn, shown) once
        drawn, got = _rgb(pairs >> 24), _rgb(pairs & 0xFFFFFF)
        in_palette = (got[:, None, :] == palette).all(-1).any(-1)
        assert in_palette.all(), (i, got[~in_palette][:5])  # no colour a frame of its own
        nearest = np.sqrt(((drawn[:, None, :] - palette) ** 2).sum(-1).min(-1))  # brute force
        off = np.sqrt(((got - drawn) ** 2).sum(-1)) - nearest
        assert off.max() < 12, (i, off.max())  # PIL's colour cache: 4 levels a channel


def _code(rgb):
    return (rgb[..., 0].astype(np.int64) << 16 | rgb[..., 1] << 8 | rgb[..., 2]).ravel()


def _rgb(code):
    return np.stack([code >> 16, code >> 8 & 255, code & 255], axis=-1)


# -- the file ------------------------------------------------------------------------------


@pytest.mark.parametrize("fps, ms", [(30, 30), (4, 250)])  # 1000/30 = 33 ms: GIFs count in 10s
def test_the_gif_holds_every_frame_for_one_over_fps_and_loops_forever(tmp_path, fps, ms):
    path = tmp_path / "a.gif"
    assert write_gif(path, STATES + STATES, np.ones((4, 2)), fps=fps) == 4
    with Image.open(path) as gif:
        assert gif.n_frames == 4 and gif.size == (560, 256)  # 7 x 3.2 inches at 80 dpi
        assert gif.info["loop"] == 0
        durations = []
        for i in range(gif.n_frames):
            gif.seek(i)
            durations.append(gif.info["duration"])
    assert durations == [ms] * 4, durations


def test_no_frames_is_refused_and_writes_nothing(tmp_path):
    with pytest.raises(ValueError, match="^no frames to write$"):
        write_gif(tmp_path / "x.gif", [], np.zeros((0, 2)))
    assert list(tmp_path.iterdir()) == []


def test_the_gifs_background_stays_exactly_white_beside_a_picture_of_light_greys(
    monkeypatch, tmp_path
):
    # The palette's octree gives each cube of colours their mean: with many light greys in
    # the frame, white's cube came out 252 (measured), and the whole background with it.
    greys = np.random.default_rng(0).integers(224, 255, size=(60, 60, 1), dtype=np.uint8)
    frame = np.repeat(greys, 3, axis=2)
    pixels, _, shots = _write(monkeypatch, tmp_path, [frame, frame], np.ones((2, 2)))
    for image, shot in zip(pixels, shots, strict=True):
        assert shot["drawn"][2, 2].tolist() == list(WHITE)  # the figure's corner, as drawn
        assert image[2, 2].tolist() == list(WHITE) and image[-2, -2].tolist() == list(WHITE)
