"""qlearn/exploring/grids.py: each world's description, cell by cell, against the env's own
map (FrozenLake's desc, CliffWalking's cliff, Taxi's map, the gridworld's layout) worked by
hand; where each state is drawn (the moves against the env: tests/test_explore.py)."""

import gymnasium
import numpy as np
import pytest

from qlearn.envs.gridworld import GridWorldEnv
from qlearn.exploring.grids import cell_of_states, grid_of

PLAIN = {"walls": [], "labels": {}, "wind": None, "note": "", "coords": "rc"}


def names_and_moves(grid):
    return [(a["name"], a["move"]) for a in grid["actions"]]


def test_robot_arm_is_drawn_y_up_from_its_target_and_start_named_by_x_and_y():
    env = gymnasium.make("qlearn/RobotArm-v0", width=3, height=4, target=(1, 2), start=(2, 1))
    grid = grid_of(env)
    assert (grid["rows"], grid["cols"], grid["coords"]) == (4, 3, "xy")
    assert grid["kinds"] == ["...", ".G.", "..S", "..."]  # y = 3 on top, y = 0 at the bottom
    # the state of (x, y) is x * height + y: top row y = 3, bottom row y = 0
    assert grid["layers"] == [{"name": "", "states": [3, 7, 11, 2, 6, 10, 1, 5, 9, 0, 4, 8]}]
    assert names_and_moves(grid) == [
        ("up", [-1, 0]),
        ("right", [0, 1]),
        ("down", [1, 0]),
        ("left", [0, -1]),
    ]
    assert {k: grid[k] for k in PLAIN} == {**PLAIN, "coords": "xy"}
    free = gymnasium.make("qlearn/RobotArm-v0", width=2, height=2, target=(1, 1), start=None)
    assert grid_of(free)["kinds"] == [".G", ".."]  # random starts: no S


def test_frozen_lake_is_its_map_with_frozen_cells_free_and_its_actions_left_down_right_up():
    grid = grid_of(gymnasium.make("FrozenLake-v1"))
    assert (grid["rows"], grid["cols"]) == (4, 4)
    assert grid["kinds"] == ["S...", ".H.H", "...H", "H..G"]
    assert grid["layers"] == [{"name": "", "states": list(range(16))}]
    assert names_and_moves(grid) == [
        ("left", [0, -1]),
        ("down", [1, 0]),
        ("right", [0, 1]),
        ("up", [-1, 0]),
    ]
    assert {k: grid[k] for k in PLAIN} == PLAIN


def test_cliff_walking_is_a_cliff_between_start_and_goal_on_the_bottom_row():
    grid = grid_of(gymnasium.make("CliffWalking-v1"))
    assert (grid["rows"], grid["cols"]) == (4, 12)
    assert grid["kinds"] == ["." * 12] * 3 + ["S" + "C" * 10 + "G"]
    assert grid["layers"][0]["states"] == list(range(48))
    assert [a["name"] for a in grid["actions"]] == ["up", "right", "down", "left"]


def test_taxi_is_five_by_five_with_its_stands_its_walls_and_pickup_and_dropoff():
    grid = grid_of(gymnasium.make("Taxi-v4"))
    assert (grid["rows"], grid["cols"], grid["kinds"]) == (5, 5, ["....."] * 5)
    assert names_and_moves(grid) == [
        ("down", [1, 0]),
        ("up", [-1, 0]),
        ("right", [0, 1]),
        ("left", [0, -1]),
        ("pickup", [0, 0]),
        ("dropoff", [0, 0]),
    ]
    # Taxi's map: R at (0, 0), G at (0, 4), Y at (4, 0), B at (4, 3)
    assert grid["labels"] == {"0": "R", "4": "G", "20": "Y", "23": "B"}
    # the '|' of its map, right of these cells: "|R: | : :G|" has one after column 1, ...
    walls = [[0, 1], [1, 1], [3, 0], [3, 2], [4, 0], [4, 2]]
    assert grid["walls"] == [[r, c, "right"] for r, c in walls]
    assert len(grid["layers"]) == 16
    first, last = grid["layers"][0], grid["layers"][-1]
    assert first["name"] == "passenger at R, going to G"
    assert first["states"][:2] == [1, 21] and first["states"][24] == 24 * 20 + 1
    assert last["name"] == "passenger in the taxi, going to B"
    assert last["states"][0] == 4 * 4 + 3
    names = [layer["name"] for layer in grid["layers"]]
    assert "passenger at Y, going to R" in names and "passenger at Y, going to Y" not in names
    assert (grid["wind"], grid["note"], grid["coords"]) == (None, "", "rc")


def test_a_wall_of_taxis_map_is_drawn_after_whichever_column_it_follows():
    # a 2 x 5 map of Taxi's form, with a wall between columns 3 and 4 (Taxi's own has none)
    text = ["+---------+", "|R: : : |G|", "|Y: : :B: |", "+---------+"]
    taxi = type("TaxiEnv", (), {})()
    taxi.unwrapped, taxi.locs = taxi, [(0, 0), (0, 4), (1, 0), (1, 3)]
    taxi.desc = np.asarray(text, dtype="c")
    grid = grid_of(taxi)
    assert (grid["rows"], grid["cols"]) == (2, 5)
    assert grid["walls"] == [[0, 3, "right"]]
    assert grid["labels"] == {"0": "R", "4": "G", "5": "Y", "8": "B"}
    assert grid["layers"][0]["states"][6] == ((1 * 5 + 1) * 5 + 0) * 4 + 1


def test_the_windy_gridworld_is_its_layout_with_the_books_wind_per_column():
    grid = grid_of(gymnasium.make("qlearn/WindyGridworld-v0"))
    assert (grid["rows"], grid["cols"]) == (7, 10)
    assert grid["kinds"] == ["." * 10] * 3 + ["S......G.."] + ["." * 10] * 3
    assert grid["wind"] == [0, 0, 0, 1, 1, 1, 2, 2, 1, 0]
    assert grid["note"] == "" and grid["layers"][0]["states"] == list(range(70))
    king = grid_of(gymnasium.make("qlearn/WindyGridworld-v0", king_moves=True, stay=True))
    assert [a["name"] for a in king["actions"]] == [
        "up",
        "right",
        "down",
        "left",
        "up-right",
        "down-right",
        "down-left",
        "up-left",
        "stay",
    ]


def test_a_maze_has_its_walls_goal_and_start_and_no_wind():
    grid = grid_of(gymnasium.make("qlearn/DynaMaze-v0"))
    assert grid["kinds"] == [
        ".......#G",
        "..#....#.",
        "S.#....#.",
        "..#......",
        ".....#...",
        ".........",
    ]
    assert grid["wind"] is None and grid["note"] == ""
    small = grid_of(GridWorldEnv("S#\n.G"))
    assert small["kinds"] == ["S#", ".G"] and small["wind"] is None


def test_a_changing_maze_says_when_it_changes_and_is_drawn_as_before():
    grid = grid_of(gymnasium.make("qlearn/BlockingMaze-v0", change_at=7))
    assert grid["note"] == "the maze changes after 7 env steps; drawn: before"
    assert grid["kinds"][3] == "########."
    assert grid["kinds"][5] == "...S....." and grid["kinds"][0] == "........G"


def test_an_env_that_is_not_a_grid_is_refused_naming_it():
    from gymnasium.envs.classic_control import CartPoleEnv

    said = (
        " is not a grid world the explorer can draw; it draws RobotArm, FrozenLake, "
        "CliffWalking, Taxi and qlearn's windy gridworld and mazes"
    )
    for env, name in (
        (gymnasium.make("CartPole-v1"), "CartPole-v1"),
        (CartPoleEnv(), "CartPoleEnv"),
    ):
        with pytest.raises(ValueError) as refused:
            grid_of(env)
        assert str(refused.value) == name + said  # an env made without gymnasium: its class


def test_each_state_is_drawn_in_its_layer_and_cell_and_others_nowhere():
    grid = {"layers": [{"states": [2, -1, 0]}, {"states": [5, 1, 6, 9]}]}  # 6, 9: no state
    where = cell_of_states(grid, 6)
    assert where.dtype == np.int64
    #            state 0   1       2       3         4         5
    assert where.tolist() == [[0, 2], [1, 1], [0, 0], [-1, -1], [-1, -1], [1, 0]]
    assert cell_of_states(grid, 0).shape == (0, 2)
