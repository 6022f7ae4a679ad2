"""qlearn.sweep: grid parsing, which cells run, the summary statistics, and a real sweep."""

import csv
import dataclasses
import json
import os

import numpy as np
import pytest

from qlearn import checkpoint, cli, dqn, experiment, runs, sweep
from qlearn.config import to_dict
from qlearn.dqn import DQNConfig

TINY = {"steps": 300, "learning_starts": 100, "eval_episodes": 2, "hidden": [8]}


def test_seeds_ranges_and_lists():
    for text, want in (
        ("0-4", [0, 1, 2, 3, 4]),
        ("3", [3]),
        ("0,2,7", [0, 2, 7]),
        ("0-1,5", [0, 1, 5]),
    ):
        assert sweep.parse_seeds(text) == want, (text, sweep.parse_seeds(text), want)
    for bad in ("4-1", "a", "-1", "0,0", ""):
        with pytest.raises(ValueError, match="--seeds"):
            sweep.parse_seeds(bad)


def test_values_split_on_commas_outside_brackets():
    assert sweep.split_values("1e-3,2.3e-3") == ["1e-3", "2.3e-3"]
    assert sweep.split_values("[64],[64,64]") == ["[64]", "[64,64]"]
    assert sweep.split_values("linear(1,0.1,500),0.1") == ["linear(1,0.1,500)", "0.1"]


def test_grid_values_take_the_config_fields_types():
    grid = dict(
        sweep.parse_grid(
            DQNConfig,
            [
                "lr=1e-3,2.3e-3",
                "n_step=1,20",
                "hidden=[64],[32,32]",
                "double=true,false",
                "gamma=0.98",
                "buffer-size=1e4",
            ],
        )
    )
    assert [v for _, v in grid["lr"]] == ["1e-3", "2.3e-3"]  # a schedule: kept as text
    assert [v for _, v in grid["n_step"]] == [1, 20]
    assert [v for _, v in grid["hidden"]] == [[64], [32, 32]]
    assert [v for _, v in grid["double"]] == [True, False]
    assert [v for _, v in grid["gamma"]] == [0.98]
    assert [v for _, v in grid["buffer_size"]] == [10_000]


@pytest.mark.parametrize(
    "items, fragment",
    [
        (["lrr=1"], "unknown setting 'lrr'; valid: env, env_kwargs, steps"),
        (["seed=1,2"], "use --seeds"),
        (["n_step=1.5"], "'1.5' is not an integer"),
        (["double=maybe"], "'maybe' is not true or false"),
        (["lr"], "expected NAME=VALUE1,VALUE2"),
        (["lr=1", "lr=2"], "names 'lr' twice"),
    ],
)
def test_bad_grid_items_are_one_line_errors(items, fragment):
    with pytest.raises(ValueError) as e:
        sweep.parse_grid(DQNConfig, items)
    assert fragment in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_plan_builds_every_cell_and_checks_values_before_anything_runs(tmp_path):
    grid = sweep.parse_grid(DQNConfig, ["lr=1e-3,2e-3", "n_step=1,3,5"])
    cells = sweep.plan("dqn", {"env": "CartPole-v1", "steps": 300}, grid, [0, 1], tmp_path)
    assert len(cells) == 2 * 3 * 2, len(cells)
    assert len({c.out for c in cells}) == len(cells)
    first = cells[0]
    assert (first.config.lr, first.config.n_step, first.config.seed, first.config.steps) == (
        "1e-3",
        1,
        0,
        300,
    )
    assert first.args == [
        "train",
        "dqn",
        "--env",
        "CartPole-v1",
        "--steps",
        "300",
        "--lr",
        "1e-3",
        "--n-step",
        "1",
        "--seed",
        "0",
        "--out",
        str(first.out),
    ]
    bad = sweep.parse_grid(DQNConfig, ["gamma=0.9,1.5"])
    with pytest.raises(ValueError, match=r"gamma=1.5: gamma=1.5 must be in \[0, 1\]"):
        sweep.plan("dqn", {}, bad, [0], tmp_path / "never")
    assert not (tmp_path / "never").exists()


def one_cell(tmp_path, **settings):
    grid = [(k, [(str(v), v)]) for k, v in settings.items()]
    return sweep.plan("dqn", dict(TINY), grid, [0], tmp_path)[0]


def write_run(cell, metrics=None, header_resume=None):
    """A hand-made run folder: config.json, and metrics.json / checkpoint.npz if given."""
    cell.out.mkdir(parents=True, exist_ok=True)
    runs.write_json(cell.out / "config.json", {"algo": "dqn", **to_dict(cell.config)})
    if metrics is not None:
        runs.write_json(cell.out / "metrics.json", metrics)
    if header_resume is not None:
        checkpoint.save(
            cell.out / "checkpoint.npz",
            {"x": np.zeros(2)},
            algo="dqn",
            env=cell.config.env,
            config=to_dict(cell.config),
            resume=header_resume,
        )


def test_state_of_hand_made_run_folders(tmp_path):
    cell = one_cell(tmp_path, n_step=1)
    assert sweep.state(cell) == ("new", "")
    write_run(cell)  # crashed before any checkpoint
    assert sweep.state(cell) == ("restart", "")
    assert sweep.command(cell, "restart")[-1] == "--overwrite"
    write_run(cell, {"interrupted": True}, header_resume={"step": 5})
    assert sweep.state(cell) == ("resume", "")
    assert sweep.command(cell, "resume") == ["train", "--resume", str(cell.out)]
    write_run(cell, {"diverged": "loss is nan at env step 7"})
    assert sweep.state(cell) == ("failed", "loss is nan at env step 7")
    write_run(cell, {"eval_mean_return": 9.0})
    assert sweep.state(cell) == ("done", "")
    other = dataclasses.replace(cell, config=dataclasses.replace(cell.config, steps=400))
    with pytest.raises(ValueError, match=r"other settings \(steps\)"):
        sweep.state(other)


def test_finished_and_failed_cells_are_not_run_again(tmp_path, monkeypatch):
    done, failed = one_cell(tmp_path, n_step=1), one_cell(tmp_path, n_step=2)
    write_run(done, {"eval_mean_return": 1.0})
    write_run(failed, {"diverged": "boom"})

    def no_process(*args, **kwargs):
        raise AssertionError(f"started a process for a finished cell: {args}")

    monkeypatch.setattr(sweep.subprocess, "Popen", no_process)
    errors, stopped = sweep.run([done, failed], jobs=2, log_dir=tmp_path / "logs")
    assert errors == {1: "boom"} and not stopped


def test_summary_statistics_against_hand_worked_quartiles(tmp_path):
    # 5 scores 1, 2, 3, 4, 10: quartiles at positions 1, 2, 3 of the sorted list (linear
    # interpolation, positions (n - 1) * q): q25 = 2, median = 3, q75 = 4, IQR = 2.
    # 4 scores 0, 10, 20, 40: positions 0.75, 1.5, 2.25: q25 = 7.5, median 15, q75 = 25.
    grid = sweep.parse_grid(DQNConfig, ["n_step=1,2"])
    cells = sweep.plan("dqn", dict(TINY), grid, [0, 1, 2, 3, 4], tmp_path)
    scores = {1: [4, 1, 10, 3, 2], 2: [0, 40, 10, 20, None]}
    for cell in cells:
        score = scores[cell.config.n_step][cell.seed]
        if score is not None:
            write_run(cell, {"eval_mean_return": score, "wall_seconds": cell.seed + 1.0})
    errors = {
        i: "bad setting" for i, c in enumerate(cells) if c.config.n_step == 2 and c.seed == 4
    }
    table = sweep.summarize(cells, errors)
    want = [
        ("n_step=1", 5, 3.0, 2.0, 4.0, 2.0, 1.0, 10.0, 3.0),
        ("n_step=2", 4, 15.0, 7.5, 25.0, 17.5, 0.0, 40.0, 2.5),
    ]
    for row, (setting, n, med, q25, q75, iqr, lo, hi, wall) in zip(table, want, strict=True):
        mine = tuple(
            row[k]
            for k in (
                "setting",
                "finished",
                "median",
                "q25",
                "q75",
                "iqr",
                "min",
                "max",
                "wall_median",
            )
        )
        assert mine == (setting, n, med, q25, q75, iqr, lo, hi, wall), (mine, "reference:", want)
    assert table[1]["failed"] == ["seed 4: bad setting"]
    text = sweep.write_summary(tmp_path, table)
    assert "| n_step=2 | 4/5 | 15.00 | 17.50 (7.50..25.00) | 0.00 | 40.00 | 2.5 |" in text
    assert "n_step=2 seed 4: bad setting" in (tmp_path / "summary.md").read_text()
    with open(tmp_path / "summary.csv") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["median"]) for r in rows] == [3.0, 15.0], rows


def test_print_commands_gives_each_unfinished_cells_train_line(tmp_path, capsys):
    code = cli.main(
        [
            "sweep",
            "dqn",
            "--steps",
            "300",
            "--learning-starts",
            "100",
            "--seeds",
            "0-1",
            "--grid",
            "n_step=1,3",
            "--out",
            str(tmp_path / "sw"),
            "--print-commands",
        ]
    )
    lines = capsys.readouterr().out.splitlines()
    assert code == 0 and len(lines) == 4, lines
    assert lines[0] == (
        f"python -m qlearn train dqn --steps 300 --learning-starts 100 --n-step 1 "
        f"--seed 0 --out "
        f"{tmp_path / 'sw' / 'n_step=1' / 'seed0'}"
    )
    assert not (tmp_path / "sw").exists()


def test_a_real_sweep_resumes_a_stopped_cell_and_reports_a_failing_one(
    tmp_path, monkeypatch, capsys
):
    """Three cells through the CLI: one stopped half-way before the sweep (it is resumed and
    ends as an uninterrupted run does), one new, and one whose setting fails."""
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv(
        "PYTHONPATH",
        os.pathsep.join(
            [
                str(experiment.Path(__file__).resolve().parent.parent),
                os.environ.get("PYTHONPATH", ""),
            ]
        ),
    )
    base = ["--steps", "300", "--hidden", "8", "--eval-episodes", "2"]
    out = tmp_path / "sw"
    cells = sweep.plan(
        "dqn", dict(TINY), sweep.parse_grid(DQNConfig, ["learning_starts=100,150,400"]), [0], out
    )
    spec = experiment.ALGORITHMS["dqn"]

    def stop_early(env, config, stop=None, **hooks):  # as if Ctrl-C came at step 120
        calls = iter(range(10**6))
        return dqn.train(env, config, stop=lambda: next(calls) >= 120, **hooks)

    monkeypatch.setitem(experiment.ALGORITHMS, "dqn", dataclasses.replace(spec, train=stop_early))
    assert experiment.start("dqn", cells[0].config, cells[0].out) == 130
    monkeypatch.setitem(experiment.ALGORITHMS, "dqn", spec)
    assert sweep.state(cells[0])[0] == "resume"
    capsys.readouterr()

    code = cli.main(
        [
            "sweep",
            "dqn",
            *base,
            "--seeds",
            "0",
            "--grid",
            "learning_starts=100,150,400",
            "--jobs",
            "2",
            "--out",
            str(out),
        ]
    )
    printed = capsys.readouterr().out
    assert code == 1, printed  # one cell failed
    assert "resuming" in (out / "logs" / "learning_starts=100-seed0.log").read_text()
    assert [sweep.state(c)[0] for c in cells[:2]] == ["done", "done"]
    summary = (out / "summary.md").read_text()
    assert "learning_starts=400 seed 0: learning_starts=400 >= steps=300" in summary, summary
    assert "| learning_starts=150 | 1/1 |" in summary and (out / "curves.png").is_file()

    experiment.start("dqn", cells[0].config, tmp_path / "uninterrupted")
    mine, ref = (
        json.loads((d / "metrics.json").read_text())
        for d in (cells[0].out, tmp_path / "uninterrupted")
    )
    assert (mine["eval_mean_return"], mine["env_steps"], mine["episodes"]) == (
        ref["eval_mean_return"],
        ref["env_steps"],
        ref["episodes"],
    ), (mine, ref)
