"""qlearn/exploring/ and qlearn/cli/explore.py: each grid's cells are where the env moves
the agent, the page carries the run's own numbers and loads nothing, it stays small, and
bad input is one line (the page in a browser: tests/test_explorer_browser.py)."""

import base64
import contextlib
import io
import json
import os
import re
import zlib
from importlib import resources

import gymnasium
import numpy as np
import pytest
from PIL import Image

from qlearn.cli.commands import main
from qlearn.cli.explore import explorer_html
from qlearn.cli.saved_run import load_agent
from qlearn.dynamic_programming import value_iteration
from qlearn.exploring.grids import grid_of
from qlearn.harness.checkpoint import load

GRIDS = [
    ("qlearn/RobotArm-v0", {"width": 4, "height": 3, "target": (3, 2)}),
    ("FrozenLake-v1", {"is_slippery": False}),
    ("CliffWalking-v1", {}),
    ("Taxi-v4", {}),
    ("qlearn/DynaMaze-v0", {}),
    ("qlearn/WindyGridworld-v0", {}),
]


def put(env, state, grid):
    """Put the agent in flat ``state`` (its cell in layer 0)."""
    u = env.unwrapped
    env.reset(seed=0)
    if type(u).__name__ == "RobotArmEnv":
        env.reset(options={"start": np.unravel_index(state, (u.width, u.height))})
    else:
        u.s = state


@pytest.mark.parametrize("env_id, kwargs", GRIDS, ids=[g[0] for g in GRIDS])
def test_every_move_lands_where_the_page_draws_it(env_id, kwargs):
    # the reference is the env itself: from each free cell each move lands in the cell the
    # page's move points to, or stays put (a wall, the border) or, with wind, goes higher
    env = gymnasium.make(env_id, **kwargs)
    grid = grid_of(env)
    rows, cols, states = grid["rows"], grid["cols"], grid["layers"][0]["states"]
    kinds = grid["kinds"]
    cell_of = {s: c for c, s in enumerate(states)}
    moved = 0
    for cell, s in enumerate(states):
        if kinds[cell // cols][cell % cols] in "#HCG":
            continue
        for a, action in enumerate(grid["actions"]):
            dr, dc = action["move"]
            if (dr, dc) == (0, 0):
                continue
            put(env, s, grid)
            obs = env.step(a)[0]
            landed = (
                int(np.ravel_multi_index(tuple(np.ravel(obs)), env.observation_space.nvec))
                if isinstance(env.observation_space, gymnasium.spaces.MultiDiscrete)
                else int(obs)
            )
            r, c = divmod(cell_of[landed], cols)
            want = (cell // cols + dr, cell % cols + dc)
            if 0 <= want[0] < rows and 0 <= want[1] < cols and kinds[want[0]][want[1]] == "C":
                continue  # into the cliff: back to the start
            wind = grid["wind"][cell % cols] if grid["wind"] else 0
            ok = (r, c) == want or (r, c) == divmod(cell, cols) or (wind and c == want[1])
            assert ok, f"{env_id}: {action['name']} from {divmod(cell, cols)} landed on {(r, c)}"
            moved += (r, c) == want
    assert moved > 0


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A RobotArm run of 500 episodes (the recipe) and FrozenLake 8x8 with 100 snapshots."""
    root = tmp_path_factory.mktemp("explore")
    quiet = ["--eval-episodes", "1", "--log-every", "100000"]
    main(["train", "tabular", "--out", root / "arm", *quiet])
    lake = ["--env", "FrozenLake8x8-v1", "--episodes", "400", "--snapshot-every", "4"]
    main(["train", "tabular", *lake, "--out", root / "lake", *quiet])
    return root


def embedded(html):
    text = re.search(r'<script id="run-data" type="application/json">(.*?)</script>', html, re.S)
    return json.loads(text.group(1).replace("<\\/", "</"))


def decoded(array):
    raw = zlib.decompress(base64.b64decode(array["b64"]))
    return np.frombuffer(raw, dtype="<" + np.dtype(array["dtype"]).str[1:]).reshape(array["shape"])


def test_the_page_carries_the_checkpoints_snapshots_and_value_iterations_q_star(runs):
    html = explorer_html(runs / "lake")
    data = embedded(html)
    arrays = load(runs / "lake" / "checkpoint.npz")[0]
    saved = arrays["watcher.snapshots.q"].reshape(100, 64, 4)
    np.testing.assert_array_equal(decoded(data["snapshots"]["q"]), saved)
    np.testing.assert_array_equal(
        decoded(data["snapshots"]["visits"]),
        arrays["watcher.snapshots.visits"].reshape(100, 64, 4),
    )
    assert data["snapshots"]["episodes"] == list(range(4, 401, 4))
    q_star = value_iteration(gymnasium.make("FrozenLake8x8-v1"), 0.999)
    np.testing.assert_allclose(decoded(data["q_star"]), q_star, atol=1e-12)
    np.testing.assert_array_equal(decoded(data["returns"]), arrays["returns"].astype(np.float32))


def test_the_greedy_episode_is_the_one_the_env_plays_from_its_seed(runs):
    data = embedded(explorer_html(runs / "arm"))
    episode = data["episode"]
    env = gymnasium.make("qlearn/RobotArm-v0")
    obs, _ = env.reset(seed=episode["seed"])
    cells = [episode["cells"][0]]
    for action in episode["actions"]:
        obs = env.step(action)[0]
        x, y = obs.tolist()
        cells.append([0, (9 - y) * 10 + x])  # row 0 is y = 9
    assert cells == episode["cells"]
    assert episode["end"] == "terminated" and episode["cells"][-1] == [0, 4 * 10 + 5]


def test_the_page_is_one_small_file_that_names_no_other(runs):
    for run, limit in (("arm", 1e6), ("lake", 2e6)):
        html = explorer_html(runs / run)
        assert len(html.encode()) < limit, (run, len(html))
        urls = set(re.findall(r"https?://[^\s\"'<>)]+", html)) - {"http://www.w3.org/2000/svg"}
        assert not urls, urls
        assert not re.search(r"<(link|img|iframe)\b|\bsrc=|@import|url\(", html)


def test_bad_input_is_one_line_and_exit_code_2(runs, tmp_path, capsys):
    quick = ["--episodes", "2", "--eval-episodes", "1"]
    main(["train", "tabular", "--env", "CartPole-v1", *quick, "--out", tmp_path / "pole"])
    bare = ["--env-kwargs", '{"width": 2, "height": 1, "target": [1, 0]}', *quick]
    main(["train", "tabular", *bare, "--snapshot-every", "0", "--out", tmp_path / "bare"])
    (tmp_path / "file").write_text("")
    capsys.readouterr()
    for args, said in (
        ([tmp_path / "pole"], "CartPole-v1 is not a grid world"),
        ([tmp_path / "bare"], "has no snapshots of its table"),
        ([tmp_path], "is not a run folder"),
        ([runs / "arm", "--out", tmp_path / "file" / "page.html"], "is a file, not a folder"),
        ([runs / "arm", "--out", tmp_path / "page.png"], "must end in .html"),
    ):
        assert main(["explore", *args]) == 2
        err = capsys.readouterr().err
        assert said in err and err.count("\n") == 1, err
    assert main(["explore", runs / "arm", "--out", tmp_path / "new" / "page.html"]) == 0
    assert (tmp_path / "new" / "page.html").stat().st_size > 0


def test_a_network_run_shows_its_greedy_episode_q_values_and_its_evaluations(tmp_path, capsys):
    run = tmp_path / "pole"
    flags = ["--steps", "300", "--learning-starts", "100", "--hidden", "8", "--eval-episodes", "1"]
    assert main(["train", "dqn", *flags, "--out", run]) == 0
    data = embedded(explorer_html(run))
    assert data["curve"]["kind"] == "training"  # no evaluations.csv: the training returns
    arrays = load(run / "checkpoint.npz")[0]
    assert data["curve"]["x"] == np.cumsum(arrays["lengths"]).tolist()
    policy, env, _, q_values = load_agent(run)  # the reference: the same episode, replayed
    obs, _ = env.reset(seed=data["episode_seed"])
    for t, shown_q in enumerate(data["q"]):
        np.testing.assert_allclose(shown_q, q_values(obs), rtol=1e-12, err_msg=f"step {t}")
        obs, _, terminated, truncated, _ = env.step(policy(obs))
    assert terminated or truncated
    assert len(data["frames"]) == len(data["q"]) and data["actions"] == ["left", "right"]
    frame = Image.open(io.BytesIO(base64.b64decode(data["frames"][0])))
    assert frame.format == "PNG" and frame.width == 300
    (run / "evaluations.csv").write_text("step,mean,std,episodes\n100,9.5,0.5,10\n300,20,2,10\n")
    curve = embedded(explorer_html(run))["curve"]
    assert curve == {
        "x": [100.0, 300.0],
        "mean": [9.5, 20.0],
        "std": [0.5, 2.0],
        "episodes": [10.0, 10.0],
        "kind": "evaluation",
    }
    (run / "evaluations.csv").write_text("step,mean\n100,nan\n")
    capsys.readouterr()
    assert main(["explore", run, "--out", tmp_path / "p.html"]) == 2
    assert "evaluations.csv, line 2: needs numbers in columns step, mean, std, episodes" in (
        capsys.readouterr().err
    )


def test_taxi_has_a_layer_per_passenger_and_destination_and_every_reachable_state_once():
    # Taxi's own decode is the reference: 5 passenger places (4 stands, in the taxi) x 4
    # destinations, less the 4 with the passenger already there (never a start, and an
    # episode ends on the drop-off): 16 layers of 25 cells
    env = gymnasium.make("Taxi-v4")
    layers = grid_of(env)["layers"]
    assert len(layers) == 16
    seen = []
    for layer in layers:
        decoded = [tuple(env.unwrapped.decode(s)) for s in layer["states"]]
        assert sorted((r, c) for r, c, _, _ in decoded) == [
            (r, c) for r in range(5) for c in range(5)
        ]
        ((passenger, destination),) = {(p, d) for _, _, p, d in decoded}
        assert passenger != destination and "RGYB"[destination] in layer["name"]
        seen += layer["states"]
    assert len(seen) == len(set(seen)) == 400


def test_a_page_of_hand_kept_tables_gives_each_episode_the_sum_of_its_own_rewards():
    from qlearn.exploring.page import tables_page

    env = gymnasium.make("FrozenLake-v1", is_slippery=False)
    tables = [np.full((16, 4), k, np.float32) for k in range(3)]
    rewards, lengths = [0, 0, 0, 1, 0, 0], [3, 1, 2]  # episodes of 3, 1 and 2 steps
    data = embedded(tables_page(env, tables, rewards, lengths, gamma=0.9, title="by hand"))
    assert decoded(data["returns"]).tolist() == [0.0, 1.0, 0.0]
    assert data["snapshots"]["env_steps"] == [3, 4, 6] and data["visits_known"] is False
    assert decoded(data["snapshots"]["q"])[:, 0, 0].tolist() == [0.0, 1.0, 2.0]


# -- small runs, fast: the command's own rules (the pages above are of whole runs) -------------
LAKE = ["--env", "FrozenLake-v1", "--env-kwargs", '{"is_slippery": false}', "--log-every", "1000"]
ARM = ["--env-kwargs", '{"width": 3, "height": 2, "target": [2, 1]}', "--log-every", "1000"]


@pytest.fixture(scope="module")
def small_runs(tmp_path_factory):
    """Tiny runs: FrozenLake 4 x 4 for 5 episodes kept every 2nd (so the final table is a
    frame of its own), Double Q-learning on a 3 x 2 RobotArm (the same), no snapshots, tabular
    CartPole, DQN of 60 steps."""
    root = tmp_path_factory.mktemp("small")
    quiet = ["--eval-episodes", "1", "--out"]
    runs = {
        "lake": ["tabular", *LAKE, "--episodes", "5", "--snapshot-every", "2"],
        "double": [
            "tabular",
            *ARM,
            "--algorithm",
            "double_q_learning",
            "--episodes",
            "3",
            "--snapshot-every",
            "2",
        ],
        "bare": ["tabular", *LAKE, "--episodes", "1", "--snapshot-every", "0"],
        "pole": ["tabular", "--env", "CartPole-v1", "--episodes", "1", "--snapshot-every", "0"],
        "net": ["dqn", "--steps", "60", "--learning-starts", "20", "--hidden", "4"],
    }
    with contextlib.redirect_stdout(io.StringIO()):
        for name, args in runs.items():
            assert main(["train", *args, *quiet, root / name]) == 0
    return root


def test_a_tabular_runs_page_is_its_snapshots_then_its_final_table_and_its_settings(small_runs):
    run = small_runs / "lake"
    arrays, header = load(run / "checkpoint.npz")
    data = embedded(explorer_html(run))
    lengths = np.loadtxt(run / "returns.csv", delimiter=",", skiprows=1)[:, 2]
    assert data["snapshots"]["episodes"] == [2, 4, 5]  # episode 5's table: the final one
    assert data["snapshots"]["env_steps"] == [lengths[:2].sum(), lengths[:4].sum(), lengths.sum()]
    frames, visits = decoded(data["snapshots"]["q"]), decoded(data["snapshots"]["visits"])
    np.testing.assert_array_equal(frames[-1], arrays["q"].reshape(16, 4).astype(np.float32))
    np.testing.assert_array_equal(visits[-1], arrays["visits"].reshape(16, 4))
    assert visits[-1].sum() == lengths.sum()  # one visit a step
    np.testing.assert_array_equal(decoded(data["returns"]), arrays["returns"])
    assert (data["title"], data["env"], data["algorithm"]) == (
        "q_learning on FrozenLake-v1: lake",
        "FrozenLake-v1",
        "q_learning",
    )
    config = json.loads((run / "config.json").read_text())
    assert (data["gamma"], data["seed"], data["episodes_planned"]) == (config["gamma"], 0, 5)
    assert data["episode"]["seed"] == 10_000 and data["visits_known"] is True
    assert header["resume"]["env_steps"] == lengths.sum()
    assert explorer_html(run / "checkpoint.npz") == explorer_html(run)  # named by its file


def test_a_double_q_learning_runs_page_shows_the_mean_of_its_two_tables(small_runs):
    arrays, _ = load(small_runs / "double" / "checkpoint.npz")
    assert arrays["q2"].shape == arrays["q"].shape and not np.array_equal(
        arrays["q"], arrays["q2"]
    )
    data = embedded(explorer_html(small_runs / "double"))
    assert data["snapshots"]["episodes"] == [2, 3]  # the last frame is the checkpoint's
    mean = (arrays["q"] + arrays["q2"]) / 2  # (3, 2, 4): x, y, action
    np.testing.assert_array_equal(
        decoded(data["snapshots"]["q"])[-1], mean.reshape(6, 4).astype(np.float32)
    )


def test_runs_without_snapshots_or_a_grid_and_folders_without_a_run_are_refused(small_runs):
    with pytest.raises(ValueError, match=r"bare has no snapshots of its table \(trained with "):
        explorer_html(small_runs / "bare")
    with pytest.raises(ValueError, match="CartPole-v1 is not a grid world"):  # said first
        explorer_html(small_runs / "pole")
    with pytest.raises(ValueError, match=rf"^{small_runs} is not a run folder \(it has no "):
        explorer_html(small_runs)
    with pytest.raises(ValueError, match=r"config.json is not a run folder"):
        explorer_html(small_runs / "lake" / "config.json")


def test_explore_writes_the_page_beside_the_run_or_to_out_and_says_its_size(small_runs, capsys):
    run = small_runs / "lake"
    capsys.readouterr()
    assert main(["explore", run]) == 0
    page = run / "explorer.html"
    size = page.stat().st_size
    assert capsys.readouterr().out == (
        f"wrote {page} ({size / 1e3:.0f} kB): open it in a browser; it needs no network\n"
    )
    assert page.read_bytes() == explorer_html(run).encode("utf-8")
    out = small_runs / "elsewhere.html"
    assert main(["explore", run, "--out", out]) == 0
    assert out.read_bytes() == page.read_bytes() and str(out) in capsys.readouterr().out


def test_explore_help_says_what_the_page_is_without_rst_marks(capsys):
    for argv in (["explore", "--help"], ["--help"]):
        with pytest.raises(SystemExit):
            main(argv)
    out = " ".join(capsys.readouterr().out.split())
    assert "python -m qlearn explore RUN --out page.html: one self-contained HTML page" in out
    assert "(DQN, linear) with its Q-values under each frame (:mod:`qlearn.exploring`)." in out
    assert "The page holds its script" not in out and "``" not in out  # the first paragraph
    assert (
        "explore an HTML page to step through a run: a tabular run's Q-table over training, "
        "a network's greedy episode"
    ) in out
    assert "run a run folder: tabular on a grid world, or dqn / linear" in out
    assert "--out OUT the .html to write [default: RUN/explorer.html]" in out


def test_a_network_runs_page_is_its_evaluations_else_its_training_returns(small_runs, monkeypatch):
    monkeypatch.setattr("qlearn.exploring.episode.png_base64", lambda frame: "")  # not drawn
    monkeypatch.delenv("SDL_VIDEODRIVER", raising=False)
    run = small_runs / "net"
    arrays, _ = load(run / "checkpoint.npz")
    assert (run / "evaluations.csv").read_text().count("\n") == 1  # a header: none yet
    html = explorer_html(run)
    files = resources.files("qlearn.exploring")
    assert (files / "episode.js").read_text(encoding="utf-8") in html  # the episode page
    assert (files / "explorer.js").read_text(encoding="utf-8") not in html
    data = embedded(html)
    assert (data["title"], data["agent"], data["episode_seed"]) == (
        "dqn on CartPole-v1: net",
        "dqn",
        10_000,
    )
    curve = data["curve"]
    assert curve["kind"] == "training" and curve["x"] == np.cumsum(arrays["lengths"]).tolist()
    assert curve["mean"] == arrays["returns"].tolist()
    assert os.environ["SDL_VIDEODRIVER"] == "dummy"  # pygame draws the frames off screen
    header = (run / "evaluations.csv").read_text()
    (run / "evaluations.csv").write_text(header + "50,9.5,0.5,10\n")
    try:
        assert embedded(explorer_html(run))["curve"] == {
            "x": [50.0],
            "mean": [9.5],
            "std": [0.5],
            "episodes": [10.0],
            "kind": "evaluation",
        }
    finally:
        (run / "evaluations.csv").write_text(header)


def test_a_network_run_that_finished_no_episode_has_nothing_to_draw(tmp_path):
    with contextlib.redirect_stdout(io.StringIO()):
        args = ["--steps", "5", "--learning-starts", "2", "--hidden", "4"]
        assert main(["train", "dqn", *args, "--eval-episodes", "1", "--out", tmp_path / "r"]) == 0
    with pytest.raises(ValueError, match=r"/r has finished no episode yet: nothing to draw$"):
        explorer_html(tmp_path / "r")


def test_explores_own_flags_and_a_bad_out_are_refused_naming_them(small_runs, capsys):
    run = small_runs / "lake"
    with pytest.raises(SystemExit) as raised:
        main(["explore", run, "--bogus"])
    assert raised.value.code == 2
    assert capsys.readouterr().err.endswith(
        "unrecognized arguments: --bogus; did you mean --out? "
        "(see: python -m qlearn explore --help)\n"
    )
    assert main(["explore", run, "--out", small_runs / "page.png"]) == 2
    assert (
        capsys.readouterr().err
        == f"qlearn: error: --out {small_runs / 'page.png'} must end in .html\n"
    )


def test_the_size_said_is_the_pages_in_kilobytes_rounded(tmp_path, monkeypatch, capsys):
    import argparse

    from qlearn.cli import explore

    page = tmp_path / "p.html"
    monkeypatch.setattr(explore, "explore", lambda run, out: page)
    for size, said in ((1500, "2 kB"), (1499, "1 kB"), (12_345_678, "12346 kB")):
        page.write_bytes(b"x" * size)
        assert explore.cmd_explore(argparse.Namespace(run="r", out=None)) == 0
        assert f"wrote {page} ({said}): open it" in capsys.readouterr().out


def test_a_checkpoint_without_resume_counts_give_the_final_frame_the_last_snapshots_steps(
    small_runs, monkeypatch
):
    from qlearn.cli import explore

    real_load = explore.checkpoint.load

    def load_without_resume(path, **kwargs):
        arrays, header = real_load(path, **kwargs)
        return arrays, {k: v for k, v in header.items() if k != "resume"}  # an older header

    monkeypatch.setattr(explore.checkpoint, "load", load_without_resume)
    run = small_runs / "lake"
    lengths = np.loadtxt(run / "returns.csv", delimiter=",", skiprows=1)[:, 2]
    data = embedded(explorer_html(run))
    steps = [lengths[:2].sum(), lengths[:4].sum()]
    assert data["snapshots"]["env_steps"] == [*steps, steps[-1]]  # the final: as episode 4's
