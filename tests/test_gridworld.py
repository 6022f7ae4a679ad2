"""qlearn/envs/gridworld.py: layouts, wind, walls, the changing mazes, the model for DP."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import qlearn.envs  # noqa: F401  (registers the grid worlds)
from qlearn.dynamic_programming import value_iteration
from qlearn.envs.gridworld import (
    DYNA_MAZE,
    WINDY,
    GridWorldEnv,
    blocking_maze,
    dyna_maze,
    scale_layout,
    shortcut_maze,
    windy_gridworld,
)
from qlearn.harness.run import Run

IDS = ["qlearn/WindyGridworld-v0", "qlearn/DynaMaze-v0", "qlearn/BlockingMaze-v0",
       "qlearn/ShortcutMaze-v0"]  # fmt: skip
UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3


def cell(env, row, col):
    return row * env.cols + col


def walk(env, start, actions):
    """The cells ``actions`` visit from ``start`` (row, col), as (row, col) pairs."""
    env.reset(seed=0)
    env.s = cell(env, *start)
    return [divmod(int(env.step(a)[0]), env.cols) for a in actions]


@pytest.mark.parametrize("env_id", IDS)
def test_every_registered_world_passes_gymnasiums_checks(env_id):
    check_env(gymnasium.make(env_id).unwrapped, skip_render_check=True)


def test_wind_pushes_up_by_the_strength_of_the_column_being_left():
    env = windy_gridworld()  # wind 0001112210
    assert walk(env, (3, 2), [RIGHT]) == [(3, 3)]  # column 2: no wind
    assert walk(env, (3, 3), [RIGHT]) == [(2, 4)]  # column 3 blows 1
    assert walk(env, (3, 6), [RIGHT]) == [(1, 7)]  # column 6 blows 2
    assert walk(env, (3, 6), [DOWN]) == [(2, 6)]  # down 1, up 2
    assert walk(env, (3, 8), [LEFT]) == [(2, 7)]  # column 8 blows 1
    assert walk(env, (3, 9), [UP]) == [(2, 9)]  # column 9: no wind


def test_edges_clip_the_move_and_the_wind():
    env = windy_gridworld()
    assert walk(env, (0, 6), [UP]) == [(0, 6)]  # up 1 and wind 2 against the top
    assert walk(env, (1, 6), [RIGHT]) == [(0, 7)]  # the wind of 2 stops at the top
    assert walk(env, (3, 0), [LEFT]) == [(3, 0)]
    assert walk(env, (6, 0), [DOWN]) == [(6, 0)]
    assert walk(env, (6, 4), [DOWN]) == [(6, 4)]  # 6 + 1 (down) - 1 (wind), then the clip


def test_walls_block_and_the_goal_ends_the_maze_with_reward_one():
    env = GridWorldEnv(DYNA_MAZE, step_reward=0.0, goal_reward=1.0)
    assert walk(env, (2, 1), [RIGHT]) == [(2, 1)]  # into the wall at (2, 2)
    assert walk(env, (4, 4), [RIGHT, UP]) == [(4, 4), (3, 4)]  # the wall at (4, 5)
    env.reset(seed=0)
    env.s = cell(env, 1, 8)
    assert env.step(UP)[1:4] == (1.0, True, False)
    env.s = cell(env, 2, 8)
    assert env.step(LEFT)[1:4] == (0.0, False, False)  # (2, 7) is a wall: stays


def test_king_moves_go_diagonally_and_stay_does_not_move():
    env = windy_gridworld(king_moves=True, stay=True)
    assert env.action_space.n == 9
    assert walk(env, (3, 1), [4, 5, 6, 7, 8]) == [(2, 2), (3, 3), (3, 2), (2, 1), (2, 1)]


def test_stochastic_wind_blows_one_more_the_same_or_one_less_a_third_each():
    env = windy_gridworld(stochastic_wind=True)
    outcomes = sorted((s, p) for p, s, _, _ in env.P[cell(env, 3, 6)][RIGHT])
    assert [s for s, _ in outcomes] == [cell(env, r, 7) for r in (0, 1, 2)]  # winds 3, 2, 1
    assert [p for _, p in outcomes] == pytest.approx([1 / 3] * 3)
    assert len(env.P[cell(env, 3, 1)][RIGHT]) == 1  # a calm column stays deterministic
    # the env samples from that same P: the three outcomes, each about a third
    counts = np.zeros(env.observation_space.n)
    env.reset(seed=1)
    for _ in range(3000):
        env.s = cell(env, 3, 6)
        counts[env.step(RIGHT)[0]] += 1
    freq = counts[[cell(env, r, 7) for r in (0, 1, 2)]] / 3000
    assert np.allclose(freq, 1 / 3, atol=0.03), freq


@pytest.mark.parametrize(
    "kwargs, optimum",
    [({}, 15), ({"king_moves": True}, 7), ({"king_moves": True, "stay": True}, 7)],
)
def test_value_iteration_finds_the_books_optimal_windy_path(kwargs, optimum):
    env = gymnasium.make("qlearn/WindyGridworld-v0", **kwargs)
    q = value_iteration(env, gamma=1.0)
    assert q[env.unwrapped.start].max() == -optimum  # -1 a step
    obs, _ = env.reset(seed=0)  # and walking its greedy policy takes that many steps
    steps, terminated = 0, False
    while not terminated and steps < 100:
        obs, _, terminated, _, _ = env.step(int(np.argmax(q[obs])))
        steps += 1
    assert steps == optimum == env.unwrapped.shortest_path()


def test_value_iteration_on_the_stochastic_wind_matches_monte_carlo_returns():
    env = gymnasium.make("qlearn/WindyGridworld-v0", king_moves=True, stochastic_wind=True)
    q = value_iteration(env, gamma=1.0)
    returns = []
    env.reset(seed=0)
    for _ in range(2000):  # the greedy policy of Q*, played for real
        obs, _ = env.reset()
        ret, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(int(np.argmax(q[obs])))
            ret, done = ret + reward, terminated or truncated
        returns.append(ret)
    se = np.std(returns) / np.sqrt(len(returns))
    v_start = q[env.unwrapped.start].max()
    assert abs(np.mean(returns) - v_start) < 4 * se, (np.mean(returns), v_start, se)
    assert v_start < -7  # the gusts cost steps against the calm optimum


def test_the_maze_changes_after_change_at_env_steps_counted_across_episodes():
    def positions(change_at):
        env = GridWorldEnv("S..G", changed_layout="S.#G", change_at=change_at)
        env.reset(seed=0)
        return [int(env.step(a)[0]) for a in (RIGHT, LEFT, RIGHT, RIGHT)]

    assert positions(4) == [1, 0, 1, 2]
    assert positions(3) == [1, 0, 1, 1]  # the 4th step meets the new wall
    env = GridWorldEnv("S..G", changed_layout="S.#G", change_at=3)
    env.reset(seed=0)
    env.step(RIGHT), env.step(RIGHT)
    env.reset()  # a reset does not restart the maze's clock
    assert env.total_steps == 2 and [int(env.step(a)[0]) for a in (RIGHT, RIGHT)] == [1, 1]


def test_the_books_blocking_maze_switches_at_step_1000():
    env = gymnasium.make("qlearn/BlockingMaze-v0").unwrapped
    assert env.shortest_path() == 10  # round the right end of the wall
    env.reset(seed=0)
    for _ in range(1000):
        env.step(LEFT)
    assert not env.walls[3, 8] and env.shortest_path() == 10
    env.step(LEFT)
    assert env.walls[3, 8] and not env.walls[3, 0] and env.shortest_path() == 16
    shortcut = gymnasium.make("qlearn/ShortcutMaze-v0").unwrapped
    assert shortcut.change_at == 3000 and shortcut.shortest_path() == 16


def test_a_replay_after_load_state_reproduces_the_changing_maze():
    # the run's way of resuming: put the clock back, reset with the saved seed, replay the
    # episode under way, go on
    env = blocking_maze(change_at=30, max_steps=10)  # episodes of 10 steps at most
    rng = np.random.default_rng(0)
    env.reset(seed=7)
    episode = []  # the actions of the episode under way
    for _ in range(25):
        episode.append(int(rng.integers(4)))
        if any(env.step(episode[-1])[2:4]):
            env.reset()
            episode = []
    assert env.steps_at_reset == 20 and len(episode) == 5
    saved, more = env.state(), [int(a) for a in rng.integers(4, size=20)]
    trace = [env.step(a)[0] for a in more]  # crosses the change at step 30
    resumed = blocking_maze(change_at=30, max_steps=10)
    resumed.load_state(saved)
    resumed.reset(seed=7)
    for a in episode:
        resumed.step(a)
    assert [resumed.step(a)[0] for a in more] == trace
    assert resumed.total_steps == env.total_steps == 45
    assert np.array_equal(resumed.walls, env.walls)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"layout": "S.\nG"}, "equal length"),
        ({"layout": "S.S\n..G"}, "exactly one S"),
        ({"layout": "S.x\n..G"}, "only"),
        ({"layout": "S.G\n01"}, "wind line"),
        ({"layout": "S.G", "change_at": 5}, "go together"),
        ({"layout": "S.G", "changed_layout": "S#G", "change_at": -1}, "change_at=-1"),
        ({"layout": "S.G", "max_steps": 0}, "max_steps=0"),
    ],
)
def test_bad_arguments_are_refused_naming_them(kwargs, match):
    with pytest.raises(ValueError, match=match):
        GridWorldEnv(**kwargs)


def test_the_time_limit_truncates_and_does_not_terminate():
    env = GridWorldEnv(WINDY, max_steps=2)
    env.reset(seed=0)
    assert [env.step(LEFT)[2:4] for _ in range(2)] == [(False, False), (False, True)]


@pytest.mark.slow
def test_sarsa_on_the_windy_gridworld_reproduces_figure_6_3():
    # Figure 6.3: SARSA (alpha 0.5, epsilon 0.1) completes about 170 episodes in 8000 steps.
    # Measured over seeds 0..19: 135-175 episodes; the greedy path at the end is the optimal
    # 15 on 9 of them (16-17 on 4, a loop on 7: SARSA's values are not yet converged)
    from qlearn.rollout import greedy_path_length
    from qlearn.tabular import train

    episodes, greedy = [], []
    for seed in range(5):
        env, seen = gymnasium.make("qlearn/WindyGridworld-v0", max_steps=None).unwrapped, [0]
        result = train(
            env,
            algorithm="sarsa",
            alpha=0.5,
            epsilon=0.1,
            gamma=1.0,
            episodes=100_000,
            seed=seed,
            run=Run(
                callback=lambda t, q, seen=seen: seen.__setitem__(0, t),
                stop=lambda seen=seen: seen[0] >= 8000,
            ),
        )
        episodes.append(int(np.sum(np.cumsum(result.lengths) <= 8000)))
        greedy.append(greedy_path_length(env, result.q, 100))
    assert all(130 <= e <= 185 for e in episodes), episodes
    assert greedy.count(15) >= 3 and all(g is None or g >= 15 for g in greedy), greedy


# -- layouts, their refusals, and the builders' settings -------------------------------------


@pytest.mark.parametrize(
    "layout, message",
    [
        ("", "layout='' must be rows of equal length"),
        ("S.X\n..G", "layout='S.X\\n..G' may hold only . # S G (and a last line of digits)"),
        ("S..\n...", "layout='S..\\n...' needs exactly one S and at least one G"),
    ],
)
def test_a_layout_that_is_empty_has_an_unknown_mark_or_no_goal_is_refused_whole(layout, message):
    with pytest.raises(ValueError) as e:
        GridWorldEnv(layout)
    assert str(e.value) == message


def test_scaling_makes_each_cell_a_block_with_the_start_alone_at_its_top_left():
    assert scale_layout("S#\n.G", 3).splitlines() == [
        "S..###",
        "...###",
        "...###",
        "...GGG",
        "...GGG",
        "...GGG",
    ]
    assert scale_layout("S#\n.G", 1) == "S#\n.G"


@pytest.mark.parametrize("k", [0, -2, 1.5])
def test_a_scale_that_is_not_a_positive_integer_is_refused_naming_it(k):
    with pytest.raises(ValueError) as e:
        scale_layout("S.G", k)
    assert str(e.value) == f"scale={k!r} must be a positive integer"


def test_a_plain_world_has_four_deterministic_moves():
    env = GridWorldEnv(WINDY)
    assert env.action_space.n == 4 and windy_gridworld().action_space.n == 4
    assert windy_gridworld(king_moves=True).action_space.n == 8
    assert all(len(env.P[s][a]) == 1 for s in env.P for a in env.P[s])  # no gusts


def test_a_goal_is_an_absorbing_terminal_state_of_reward_0_in_the_model():
    env = GridWorldEnv(DYNA_MAZE, step_reward=0.0, goal_reward=1.0)
    (goal,) = np.flatnonzero(env.goals)
    assert all(env.P[goal][a] == [(1.0, goal, 0.0, True)] for a in range(4))


def test_the_smallest_time_limit_and_change_time_are_allowed():
    env = GridWorldEnv("S..G", max_steps=1, changed_layout="S#.G", change_at=0)
    env.reset(seed=0)
    assert env.step(RIGHT)[0:4] == (0, -1.0, False, True)  # the wall is there at step 0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"change_at": 5}, "changed_layout and change_at go together: give both or neither"),
        ({"changed_layout": "S..G\n....", "change_at": 1}, "changed_layout must have the"),
        ({"changed_layout": ".S.G", "change_at": 1}, "changed_layout must have the"),
        ({"render_mode": "human"}, "render_mode='human'; valid: None, 'ansi'"),
    ],
)
def test_settings_that_do_not_fit_the_layout_are_refused_in_one_whole_sentence(kwargs, message):
    with pytest.raises(ValueError) as e:
        GridWorldEnv("S..G", **kwargs)
    whole = "changed_layout must have the layout's size and start"
    assert str(e.value) == (whole if message == "changed_layout must have the" else message)


def test_an_action_outside_the_space_is_refused_naming_the_valid_ones():
    env = windy_gridworld()
    env.reset(seed=0)
    with pytest.raises(ValueError) as e:
        env.step(4)
    assert str(e.value) == "action=4; valid actions are 0..3"


def test_a_one_wind_column_gusts_too_and_merged_outcomes_are_sampled_by_their_weight():
    env = windy_gridworld(stochastic_wind=True)
    # column 3 (wind 1) from row 3, right: blows 0, 1, 2 -> rows 3, 2, 1 of column 4
    outcomes = sorted((s, p) for p, s, _, _ in env.P[cell(env, 3, 3)][RIGHT])
    assert outcomes == [(cell(env, r, 4), pytest.approx(1 / 3)) for r in (1, 2, 3)]
    # column 6 (wind 2) from row 2, right: blows 1, 2, 3 -> row 1, then row 0 twice (clipped)
    merged = dict((s, p) for p, s, _, _ in env.P[cell(env, 2, 6)][RIGHT])
    assert merged == {cell(env, 1, 7): pytest.approx(1 / 3), cell(env, 0, 7): pytest.approx(2 / 3)}
    env.reset(seed=2)
    tops = 0
    for _ in range(2000):
        env.s = cell(env, 2, 6)
        tops += env.step(RIGHT)[0] == cell(env, 0, 7)
    assert abs(tops / 2000 - 2 / 3) < 4 * np.sqrt(2 / 9 / 2000), tops  # not 1/2


def test_the_ansi_render_draws_the_walls_the_goal_and_the_agent():
    env = GridWorldEnv("S.#\n..G", render_mode="ansi")
    env.reset(seed=0)
    assert env.render() == "A.#\n..G"
    env.step(DOWN)
    assert env.render() == "..#\nA.G"
    assert GridWorldEnv("S.#\n..G").render() is None  # no render mode: nothing drawn


BUILDERS = {"windy": windy_gridworld, "dyna": dyna_maze, "blocking": blocking_maze,
            "shortcut": shortcut_maze}  # fmt: skip


@pytest.mark.parametrize("name", BUILDERS)
def test_each_builder_passes_on_its_time_limit_and_render_mode_and_pays_the_books_rewards(name):
    env = BUILDERS[name](max_steps=2, render_mode="ansi")
    env.reset(seed=0)
    step, goal = (-1.0, -1.0) if name == "windy" else (0.0, 1.0)
    assert env.step(LEFT)[1:4] == (step, False, False)
    assert env.step(LEFT)[1:4] == (step, False, True)  # the time limit of 2
    assert "A" in env.render()
    env.reset(seed=0)
    # into the goal: windy from (4, 8) left, blown up 1 by column 8; a maze's from below
    env.s = cell(env, 4, 8) if name == "windy" else cell(env, 1, 8)
    assert env.step(LEFT if name == "windy" else UP)[1:3] == (goal, True)


def test_the_dyna_maze_is_figure_8_2s_six_by_nine_unless_scaled():
    assert (dyna_maze().rows, dyna_maze().cols, dyna_maze().shortest_path()) == (6, 9, 14)
    assert (dyna_maze(scale=2).rows, dyna_maze(scale=2).cols) == (12, 18)
