"""qlearn/envs/robot_arm.py: dynamics, episode ends, the model, gymnasium's checks."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import qlearn  # noqa: F401  (registers qlearn/RobotArm-v0)
from qlearn.envs import RobotArmEnv


def test_actions_move_as_documented_and_walls_block():
    env = RobotArmEnv(width=3, height=3, target=(2, 2), start=(0, 0))
    env.reset(seed=0)
    moves = {0: [0, 1], 1: [1, 1], 2: [1, 0], 3: [0, 0]}  # up, right, down, left
    for action, expected in moves.items():
        obs, *_ = env.step(action)
        np.testing.assert_array_equal(obs, expected)
    obs, *_ = env.step(3)  # into the left wall
    np.testing.assert_array_equal(obs, [0, 0])
    obs, *_ = env.step(2)  # into the bottom wall
    np.testing.assert_array_equal(obs, [0, 0])


def test_reward_is_minus_distance_and_target_terminates():
    env = RobotArmEnv(width=3, height=3, target=(2, 2), start=(0, 2))
    env.reset(seed=0)
    obs, reward, terminated, truncated, _ = env.step(1)  # to (1, 2)
    assert reward == pytest.approx(-1.0) and not terminated and not truncated
    obs, reward, terminated, truncated, _ = env.step(1)  # to (2, 2) = target
    assert reward == 0.0 and terminated and not truncated


def test_time_limit_truncates_and_does_not_terminate():
    env = RobotArmEnv(width=4, height=4, target=(3, 3), start=(0, 0), max_steps=5)
    env.reset(seed=0)
    flags = [env.step(3)[2:4] for _ in range(5)]  # bump the wall 5 times
    assert flags[:4] == [(False, False)] * 4
    assert flags[4] == (False, True)


def test_reset_restarts_the_time_limit():
    # Each episode gets its own max_steps: after a truncation and a reset the next episode
    # again runs 3 steps before truncating, not 0 or 1.
    env = RobotArmEnv(width=4, height=4, target=(3, 3), start=(0, 0), max_steps=3)
    for episode in range(3):
        env.reset(seed=episode)
        flags = [env.step(3)[3] for _ in range(3)]  # bump the left wall
        assert flags == [False, False, True], (episode, flags)
    env.reset()
    env.step(1)
    env.reset()  # reset mid-episode too
    assert [env.step(3)[3] for _ in range(3)] == [False, False, True]


def test_random_start_is_uniform_over_non_target_cells_and_seeded():
    env = RobotArmEnv(width=3, height=2, target=(1, 1), start=None)
    env.reset(seed=5)
    starts = [tuple(env.reset()[0]) for _ in range(5000)]
    counts = {c: starts.count(c) for c in set(starts)}
    assert (1, 1) not in counts and len(counts) == 5
    assert all(abs(n / 5000 - 0.2) < 0.03 for n in counts.values()), counts
    a = [tuple(env.reset(seed=9)[0]) for _ in range(3)]
    b = [tuple(env.reset(seed=9)[0]) for _ in range(3)]
    assert a == b


def test_random_start_skips_a_target_off_the_diagonal():
    # The non-target cells are numbered x * height + y with the target's number skipped;
    # a target with x != y checks that numbering.
    for target in ((0, 1), (2, 0), (1, 0)):
        env = RobotArmEnv(width=3, height=2, target=target, start=None)
        env.reset(seed=1)
        starts = [env.reset()[0] for _ in range(600)]
        cells = {tuple(int(i) for i in s) for s in starts}
        assert target not in cells and len(cells) == 5, (target, cells)
        assert all(s.dtype == np.int64 for s in starts)


def test_default_arguments_are_the_documented_ones():
    env = RobotArmEnv()
    assert (env.width, env.height, env.max_steps) == (10, 10, 100)
    assert tuple(env.target) == (5, 5) and tuple(env.start) == (0, 0)


def test_reset_option_start():
    env = RobotArmEnv(start=None)
    obs, _ = env.reset(seed=0, options={"start": (7, 2)})
    np.testing.assert_array_equal(obs, [7, 2])
    assert obs.dtype == np.int64 and env.observation_space.contains(obs)


def test_model_matches_step():
    env = RobotArmEnv(width=4, height=3, target=(1, 2), start=None)
    next_state, reward, terminated = env.model()
    for x, y, a in np.ndindex(4, 3, 4):
        if (x, y) == (1, 2):
            continue
        env.reset(options={"start": (x, y)})
        obs, r, term, _, _ = env.step(a)
        np.testing.assert_array_equal(obs, next_state[x, y, a])
        assert r == pytest.approx(reward[x, y, a]) and term == terminated[x, y, a]


@pytest.mark.parametrize("render_mode", [None, "ansi", "rgb_array"])
def test_passes_gymnasium_env_checker(render_mode):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "no spec" note for a bare instance
        check_env(RobotArmEnv(start=None, render_mode=render_mode))


def test_registered_with_gymnasium_make():
    env = gymnasium.make(
        "qlearn/RobotArm-v0", width=5, height=4, target=(4, 3), render_mode="rgb_array"
    )
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=0)
    assert env.observation_space == gymnasium.spaces.MultiDiscrete([5, 4])
    assert env.render().shape == (4 * 24, 5 * 24, 3)


def test_ansi_render_draws_arm_and_target():
    env = RobotArmEnv(width=3, height=2, target=(2, 1), start=(0, 0), render_mode="ansi")
    env.reset(seed=0)
    assert env.render() == ". . T\nA . ."


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"target": (10, 0)}, "target=(10, 0) is off the 10x10 grid"),
        ({"target": (-1, 3)}, "target=(-1, 3) is off"),
        ({"width": 0}, "width=0 must be a positive integer"),
        ({"height": 0}, "^height=0 must be a positive integer$"),
        ({"max_steps": 0}, "^max_steps=0 must be a positive integer$"),
        ({"start": (5, 5)}, "start=(5, 5) is the target"),
        ({"width": 1, "height": 1, "target": (0, 0)}, "no room"),
        ({"render_mode": "human"}, "render_mode='human'"),
        (
            {"target": (10, 0)},
            "target=(10, 0) is off the 10x10 grid; x must be in [0, 9] and y in [0, 9]$",
        ),
        (
            {"width": 4, "height": 3, "target": (0, 3)},
            "target=(0, 3) is off the 4x3 grid; x must be in [0, 3] and y in [0, 2]$",
        ),
        ({"start": (1.5, 2)}, "^start=(1.5, 2) must be a pair of integers (x, y)$"),
        ({"start": (1, 2, 3)}, "^start=(1, 2, 3) must be a pair of integers"),
        ({"start": (5, 5)}, "^start=(5, 5) is the target; the arm must start somewhere else$"),
    ],
)
def test_bad_arguments_name_the_value(kwargs, fragment):
    pattern = (
        fragment.replace("(", r"\(")
        .replace(")", r"\)")
        .replace("[", r"\[")
        .replace("]", r"\]")
        .replace(".", r"\.")
    )
    with pytest.raises(ValueError, match=pattern):
        RobotArmEnv(**kwargs)


def test_a_bad_start_in_reset_options_is_named_as_the_start():
    env = RobotArmEnv()
    with pytest.raises(ValueError, match=r"^start=\(5, 5\) is the target"):
        env.reset(options={"start": (5, 5)})
    with pytest.raises(ValueError, match=r"^start=\(0, 10\) is off the 10x10 grid"):
        env.reset(options={"start": (0, 10)})


def test_bad_action_names_valid_actions():
    env = RobotArmEnv()
    env.reset(seed=0)
    with pytest.raises(
        ValueError,
        match=r"^action=4; valid actions are 0 \(up\), 1 \(right\), "
        r"2 \(down\), 3 \(left\)$",
    ):
        env.step(4)


def test_rgb_render_paints_the_documented_picture():
    # 24-pixel cells on a 245 background with 200 grid lines every 24 pixels; y grows
    # upward, so cell (x, y) is image rows (H - 1 - y) * 24 ...; the target (2, 1) is a
    # green square 2 pixels in from its cell's edges, the arm (0, 0) a red one 6 pixels in.
    env = RobotArmEnv(width=3, height=3, target=(2, 1), start=(0, 0), render_mode="rgb_array")
    env.reset(seed=0)
    expected = np.full((72, 72, 3), 245, np.uint8)
    expected[::24, :] = 200
    expected[:, ::24] = 200
    expected[24 + 2 : 48 - 2, 48 + 2 : 72 - 2] = (60, 170, 75)  # target: image row 1
    expected[48 + 6 : 72 - 6, 0 + 6 : 24 - 6] = (215, 50, 40)  # arm: image row 2
    image = env.render()
    assert image.dtype == np.uint8
    np.testing.assert_array_equal(image, expected)
    env.step(0)  # up to (0, 1)
    moved = env.render()
    np.testing.assert_array_equal(moved[30:42, 6:18], np.full((12, 12, 3), (215, 50, 40)))


def test_reaching_the_target_on_the_last_allowed_step_is_terminated_not_truncated():
    # target three cells right, max_steps=3: the third step both reaches it and uses the
    # last step; the MDP ended (terminated), so the time limit did not cut it (truncated)
    env = RobotArmEnv(width=4, height=1, target=(3, 0), start=(0, 0), max_steps=3)
    env.reset(seed=0)
    ends = [env.step(1)[2:4] for _ in range(3)]
    assert ends == [(False, False), (False, False), (True, False)], ends


def test_no_step_is_both_terminated_and_truncated_on_random_walks():
    env = RobotArmEnv(width=3, height=2, target=(2, 1), start=None, max_steps=4)
    rng = np.random.default_rng(0)
    seen = set()
    for episode in range(300):
        env.reset(seed=episode)
        done, steps = False, 0
        while not done:
            _, _, terminated, truncated, _ = env.step(int(rng.integers(4)))
            steps += 1
            assert not (terminated and truncated), f"episode {episode}: both at once"
            seen.add((terminated, truncated, steps))
            done = terminated or truncated
    # the walks did reach the target on the last step, and were cut there otherwise
    assert (True, False, 4) in seen and (False, True, 4) in seen, sorted(seen)


def test_the_smallest_grid_is_two_cells_a_start_and_a_target():
    env = RobotArmEnv(width=2, height=1, target=(1, 0), start=(0, 0))
    obs, _ = env.reset(seed=0)
    assert obs.tolist() == [0, 0]
    obs, reward, terminated, truncated, _ = env.step(1)  # right
    assert (obs.tolist(), reward, terminated, truncated) == ([1, 0], 0.0, True, False)
    with pytest.raises(ValueError, match="a 1x1 grid has no room for a start and a target"):
        RobotArmEnv(width=1, height=1, target=(0, 0))
