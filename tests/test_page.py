"""qlearn/exploring/page.py on a 4 x 4 FrozenLake worked by hand: the arrays as their bytes,
the greedy episode the env plays, the frames the page steps through, Q* from the book's
discounting, and the page's marks filled once (the whole runs: tests/test_explore.py)."""

import base64
import json
import re
import zlib
from importlib import resources

import gymnasium
import numpy as np
import pytest
from gymnasium.envs.toy_text.frozen_lake import FrozenLakeEnv

from qlearn.exploring import page
from qlearn.exploring.grids import grid_of
from qlearn.exploring.page import (
    encode,
    explore_training,
    greedy_episode,
    optimal_q,
    page_data,
    render,
    tables_page,
)
from qlearn.tabular import TabularConfig

LEFT, DOWN, RIGHT, UP = range(4)
# SFFF / FHFH / FFFH / HFFG: right, right, down, down, down, right reaches G in six steps
PATH = {0: RIGHT, 1: RIGHT, 2: DOWN, 6: DOWN, 10: DOWN, 14: RIGHT}


def lake():
    return gymnasium.make("FrozenLake-v1", is_slippery=False)


def path_table(value=1.0):
    q = np.zeros((16, 4))
    for s, a in PATH.items():
        q[s, a] = value
    return q


def decoded(array):
    raw = zlib.decompress(base64.b64decode(array["b64"]))
    return np.frombuffer(raw, dtype="<" + np.dtype(array["dtype"]).str[1:]).reshape(array["shape"])


def embedded(html):
    text = re.search(r'<script id="run-data" type="application/json">(.*?)</script>', html, re.S)
    return json.loads(text.group(1).replace("<\\/", "</"))


def test_an_array_is_encoded_as_zlib_of_its_little_endian_bytes_in_base64():
    big_endian = np.array([[1.5, -2.0, 3.0], [0.0, 4.0, 2.0**-3]], ">f8")
    encoded = encode(big_endian, "<f4")
    assert (encoded["dtype"], encoded["shape"]) == ("float32", [2, 3])
    raw = zlib.decompress(base64.b64decode(encoded["b64"].encode("ascii")))
    # float32 1.5 is 0x3fc00000, written low byte first
    assert raw[:4] == bytes([0x00, 0x00, 0xC0, 0x3F]) and len(raw) == 6 * 4
    np.testing.assert_array_equal(np.frombuffer(raw, "<f4").reshape(2, 3), big_endian)
    strided = np.arange(12, dtype="<i4").reshape(3, 4)[:, ::2]  # not contiguous
    np.testing.assert_array_equal(decoded(encode(strided, "<i4")), [[0, 2], [4, 6], [8, 10]])


def test_the_greedy_episode_is_the_path_the_env_walks_cell_by_cell_to_the_goal():
    episode = greedy_episode(lake(), path_table(), 7, grid_of(lake()))
    assert episode == {
        "cells": [[0, s] for s in (0, 1, 2, 6, 10, 14, 15)],
        "actions": [RIGHT, RIGHT, DOWN, DOWN, DOWN, RIGHT],
        "rewards": [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        "end": "terminated",
        "seed": 7,
    }
    assert all(type(r) is float for r in episode["rewards"])


def test_the_greedy_episode_takes_the_first_best_action_and_ends_in_a_hole_or_at_the_limit():
    down_first = np.zeros((16, 4))
    down_first[:, [DOWN, UP]] = 1.0  # a tie: down, the first of the best, is taken
    episode = greedy_episode(lake(), down_first, 0, grid_of(lake()))
    assert episode["cells"] == [[0, 0], [0, 4], [0, 8], [0, 12]]  # 12 is a hole
    assert (episode["actions"], episode["end"]) == ([DOWN] * 3, "terminated")
    # all zeros: left from the corner stays there; cut after max_steps, or by the TimeLimit
    cut = greedy_episode(lake(), np.zeros((16, 4)), 0, grid_of(lake()), max_steps=3)
    assert cut["cells"] == [[0, 0]] * 4 and cut["actions"] == [LEFT] * 3
    assert (cut["rewards"], cut["end"]) == ([0.0] * 3, "cut")
    limited = greedy_episode(lake(), np.zeros((16, 4)), 0, grid_of(lake()))  # 100 steps
    assert (len(limited["actions"]), len(limited["cells"]), limited["end"]) == (
        100,
        101,
        "truncated",
    )
    assert page.MAX_EPISODE_STEPS == 500  # the default cut: past FrozenLake's 100 steps


def test_q_star_is_value_iteration_or_a_note_saying_why_there_is_none(monkeypatch):
    q_star, why = optimal_q(lake(), 0.9)
    assert why is None and q_star[0, RIGHT] == pytest.approx(0.9**5)  # six steps to +1
    assert optimal_q(lake(), 1.5) == (None, "no Q*: gamma=1.5 must be in [0, 1]")

    def diverges(env, gamma):
        raise RuntimeError("did not converge")

    monkeypatch.setattr(page, "value_iteration", diverges)
    assert optimal_q(lake(), 1.0) == (None, "no Q*: did not converge")


def snapshots_of(tables):
    q = np.stack(tables)
    visits = np.arange(q.size, dtype=np.int64).reshape(q.shape)
    return [2 * (k + 1) for k in range(len(q))], [10 * (k + 1) for k in range(len(q))], q, visits


def test_the_page_data_is_the_runs_settings_its_frames_q_star_and_colours():
    config = {"env": "FrozenLake-v1", "algorithm": "sarsa", "gamma": 0.9, "seed": 3}
    config["episodes"] = 50
    snapshots = snapshots_of([np.zeros((16, 4)), np.full((16, 4), 0.5)])
    final = (5, 25, path_table(), np.ones((16, 4), np.int64))  # newer: a third frame
    data = page_data(lake(), config, snapshots, final, [0.0, 1.0], title="t", episode_seed=11)
    assert (data["title"], data["env"], data["algorithm"], data["seed"]) == (
        "t",
        "FrozenLake-v1",
        "sarsa",
        3,
    )
    assert (data["gamma"], data["episodes_planned"], data["visits_known"]) == (0.9, 50, True)
    assert data["grid"] == grid_of(lake())
    frames = data["snapshots"]
    assert (frames["episodes"], frames["env_steps"]) == ([2, 4, 5], [10, 20, 25])
    np.testing.assert_array_equal(decoded(frames["q"]), [*snapshots[2], path_table()])
    assert frames["q"]["dtype"] == "float32" and frames["visits"]["dtype"] == "int32"
    np.testing.assert_array_equal(decoded(frames["visits"]), [*snapshots[3], np.ones((16, 4))])
    np.testing.assert_array_equal(decoded(data["returns"]), [0.0, 1.0])
    assert data["returns"]["dtype"] == "float32"
    q_star = decoded(data["q_star"])
    assert q_star.shape == (16, 4) and q_star.dtype == np.float64
    assert q_star[0, RIGHT] == pytest.approx(0.9**5) and q_star[14, RIGHT] == 1.0
    assert data["q_star_note"] == "value iteration on the env's model, gamma = 0.9"
    # the episode is the final table's (the snapshots' would stay in the corner)
    assert data["episode"]["end"] == "terminated" and data["episode"]["seed"] == 11
    assert data["episode"]["cells"][-1] == [0, 15]
    # 17 samples of viridis from its first colour to its last
    colours = data["viridis"]
    assert len(colours) == 17 and (colours[0], colours[-1]) == ("#440154", "#fde725")
    assert colours[8] == "#21918c" and all(re.fullmatch("#[0-9a-f]{6}", c) for c in colours)


def test_a_final_table_no_newer_than_the_last_snapshot_adds_no_frame():
    snapshots = snapshots_of([np.zeros((16, 4)), path_table()])
    final = (4, 20, path_table(), np.zeros((16, 4), np.int64))  # taken at the same episode
    data = page_data(
        lake(), {"env": "x", "gamma": 0.5}, snapshots, final, [], title="t", episode_seed=0
    )
    assert data["snapshots"]["episodes"] == [2, 4] and data["snapshots"]["env_steps"] == [10, 20]
    assert decoded(data["snapshots"]["q"]).shape == (2, 16, 4)
    assert data["episode"]["cells"][-1] == [0, 15]  # the last frame's table plays
    assert (data["algorithm"], data["seed"], data["episodes_planned"]) == ("", None, None)
    three = snapshots_of([np.zeros((16, 4)), np.zeros((16, 4)), path_table()])
    nothing = page_data(
        lake(), {"env": "x", "gamma": 0.5}, three, None, [], title="t", episode_seed=0
    )
    assert nothing["snapshots"]["episodes"] == [2, 4, 6]  # no final: the last frame plays
    assert nothing["episode"]["cells"][-1] == [0, 15]


def arm():
    return gymnasium.make("qlearn/RobotArm-v0", width=3, height=2, target=(2, 1), start=None)


def test_a_table_of_several_state_axes_plays_from_the_seeds_start_to_the_target():
    # RobotArm 3 x 2: Q[x, y, action]; right (1) along y = 0, then up (0) at x = 2
    q = np.zeros((3, 2, 4))
    q[:, 0, 1], q[2, :, 0] = 1.0, 2.0
    grid = grid_of(arm())
    for seed in range(4):
        reference = arm()
        obs, _ = reference.reset(seed=seed)
        where = {(x, y): (1 - y) * 3 + x for x in range(3) for y in range(2)}  # row 0: y = 1
        expected = [[0, where[tuple(obs)]]]
        while tuple(obs) != (2, 1):
            obs = reference.step(0 if obs[0] == 2 else 1)[0]
            expected.append([0, where[tuple(obs)]])
        assert greedy_episode(arm(), q, seed, grid)["cells"] == expected, seed
    starts = {greedy_episode(arm(), q, seed, grid)["cells"][0][1] for seed in range(12)}
    assert len(starts) > 1  # the start is the seed's: several seeds, several starts


def test_the_page_of_a_table_of_several_state_axes_plays_its_final_table(monkeypatch):
    q = np.zeros((3, 2, 4))
    q[:, 0, 1], q[2, :, 0] = 1.0, 2.0
    snapshots = ([1], [4], np.zeros((1, 3, 2, 4)), np.zeros((1, 3, 2, 4), np.int64))
    final = (2, 9, q, np.ones((3, 2, 4), np.int64))
    data = page_data(
        arm(), {"env": "a", "gamma": 0.9}, snapshots, final, [], title="t", episode_seed=0
    )
    assert decoded(data["snapshots"]["q"]).shape == (2, 6, 4)
    assert data["episode"]["cells"][-1] == [0, 2] and data["episode"]["end"] == "terminated"
    monkeypatch.setattr(page, "optimal_q", lambda env, gamma: (None, "no Q*: a reason"))
    data = page_data(
        arm(), {"env": "a", "gamma": 0.9}, snapshots, final, [], title="t", episode_seed=0
    )
    assert data["q_star"] is None and data["q_star_note"] == "no Q*: a reason"


def test_explore_training_keeps_every_kth_table_and_the_final_one_as_the_last_frame():
    result, html = explore_training(lake(), episodes=6, alpha=0.5, gamma=0.9, seed=2, every=4)
    data = embedded(html)
    assert data["snapshots"]["episodes"] == [4, 6]  # episode 4's table, then the final
    assert data["snapshots"]["env_steps"][-1] == result.env_steps
    np.testing.assert_array_equal(decoded(data["snapshots"]["q"])[-1], result.q.astype(np.float32))
    np.testing.assert_array_equal(decoded(data["returns"]), result.returns)
    assert data["title"] == "q_learning on FrozenLake-v1" and data["episodes_planned"] == 6
    assert (data["seed"], data["episode"]["seed"], data["gamma"]) == (2, 10_002, 0.9)
    assert data["env"] == "FrozenLake-v1" and data["algorithm"] == "q_learning"
    config = TabularConfig(episodes=2, seed=1, algorithm="sarsa")  # a config, not settings
    _, html = explore_training(FrozenLakeEnv(is_slippery=False), config)
    data = embedded(html)
    assert (data["title"], data["env"], data["seed"]) == (
        "sarsa on FrozenLakeEnv",
        "FrozenLakeEnv",
        1,
    )
    assert data["snapshots"]["episodes"] == [1, 2] and data["episodes_planned"] == 2
    _, html = explore_training(lake(), episodes=3, seed=0, title="mine")
    data = embedded(html)
    assert data["snapshots"]["episodes"] == [1, 2, 3] and data["title"] == "mine"  # K = 1
    with pytest.raises(ValueError, match=r"^every=7 is more than the run's 6 episodes$"):
        explore_training(lake(), episodes=6, seed=0, every=7)


def test_a_page_of_hand_kept_tables_names_an_env_without_a_spec_by_its_class():
    tables = [np.zeros((16, 4)), path_table()]
    html = tables_page(
        FrozenLakeEnv(is_slippery=False),
        tables,
        [2, 1, 0, 0],
        [1, 1, 5],
        gamma=0.9,
        title="t",
        seed=4,
    )
    data = embedded(html)
    assert (data["env"], data["algorithm"], data["seed"]) == ("FrozenLakeEnv", "Dyna-Q", 4)
    assert data["snapshots"]["episodes"] == [1, 2] and data["snapshots"]["env_steps"] == [1, 2]
    assert decoded(data["returns"]).tolist() == [2.0, 1.0]  # the first step is episode 1's
    assert data["episode"]["seed"] == 10_004 and data["episode"]["cells"][-1] == [0, 15]
    assert not decoded(data["snapshots"]["visits"]).any() and data["visits_known"] is False
    data = embedded(tables_page(lake(), tables, [0, 1], [1, 1], gamma=0.9, title="t"))
    assert (data["env"], data["seed"], data["episode"]["seed"]) == ("FrozenLake-v1", 0, 10_000)


@pytest.mark.parametrize("kind", ["explorer", "episode"])
def test_the_page_is_its_html_with_style_scripts_and_data_inline_and_the_title_escaped(kind):
    files = resources.files("qlearn.exploring")
    data = {"title": 'Q & "V" <b>', "note": "</script><script>alert(1)</script>"}
    html = render(data, kind)
    template = (files / f"{kind}.html").read_text(encoding="utf-8")
    assert html.count('<title>Q &amp; "V" &lt;b&gt;</title>') == 1 and "TITLE" not in html
    assert html.count('<h1>Q &amp; "V" &lt;b&gt;</h1>') == 1
    style, charts, script = (
        (files / name).read_text(encoding="utf-8")
        for name in ("explorer.css", "charts.js", f"{kind}.js")
    )
    assert f"<style>{style}</style>" in html
    assert f"<script>{charts}\n{script}</script>" in html  # one script, the two files
    assert "/*STYLE*/" not in html and "/*SCRIPT*/" not in html and "/*DATA*/" not in html
    assert embedded(html) == data and html.count("</script>") == template.count("</script>")
    assert len(html) > len(template)


@pytest.mark.parametrize("kind", ["explorer", "episode"])
def test_a_title_that_holds_the_templates_marks_stays_a_title(kind):
    # a learner's own title may say anything; the data and the scripts still go where the
    # template's marks are, and the title's text is not searched for marks
    title = "my /*DATA*/ run /*SCRIPT*/ TITLE"
    html = render({"title": title}, kind)
    assert html.count(f"<title>{title}</title>") == 1 and html.count(f"<h1>{title}</h1>") == 1
    assert embedded(html) == {"title": title}
