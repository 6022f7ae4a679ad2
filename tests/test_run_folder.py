"""qlearn/cli/run_folder.py: a run folder is never reused by accident, its files read back what was
written (returns exactly, to the last bit), and a bad --config file is named."""

import dataclasses
import io
import json
import time
from pathlib import Path
from types import SimpleNamespace

import matplotlib
import numpy as np
import pytest

from qlearn.cli import run_folder
from qlearn.harness import checkpoint


def test_an_existing_run_is_refused_unless_overwrite_and_says_what_can_be_done(tmp_path):
    out = tmp_path / "run"
    assert run_folder.new_run_dir(out, agent="dqn", env="CartPole-v1", seed=0) == (out, None)

    def saved(**header):  # a checkpoint.npz, resumable when its header has "resume"
        checkpoint.save(
            out / "checkpoint.npz", {"x": np.zeros(2)}, agent="dqn", env="CartPole-v1",
            config={}, **header,
        )  # fmt: skip

    refusal = {}
    for state, metrics, header in (
        ("stopped", {"interrupted": True, "episodes": 3}, {"resume": {"step": 5}}),
        ("killed after a periodic save", None, {"resume": {"step": 5}}),  # no metrics.json
        ("finished", {"eval_mean_return": 1.0, "episodes": 3}, {}),
        ("unreadable", "{not json", {}),
    ):
        (out / "metrics.json").unlink(missing_ok=True)
        if isinstance(metrics, dict):
            run_folder.write_json(out / "metrics.json", metrics)
        elif metrics is not None:
            (out / "metrics.json").write_text(metrics)
        saved(**header)
        with pytest.raises(run_folder.RunExistsError, match="already holds a run") as e:
            run_folder.new_run_dir(out, agent="dqn", env="CartPole-v1", seed=0)
        refusal[state] = str(e.value)
    # Only a run that can be continued is pointed at --resume, which refuses a finished one.
    resume = f"continue it with: python -m qlearn train --resume {out}"
    assert refusal["stopped"].endswith(resume)
    assert refusal["killed after a periodic save"].endswith(resume)
    assert refusal["finished"].endswith(f"see it with: python -m qlearn evaluate {out}")
    assert refusal["unreadable"].endswith("--overwrite to replace it")
    before = (out / "checkpoint.npz").read_bytes()
    with pytest.raises(run_folder.RunExistsError):
        run_folder.new_run_dir(out, agent="dqn", env="CartPole-v1", seed=0)
    assert (out / "checkpoint.npz").read_bytes() == before  # nothing touched
    aside = tmp_path / "run.replaced"  # the old run, whole, until the new one has a checkpoint
    made = run_folder.new_run_dir(out, agent="dqn", env="CartPole-v1", seed=0, overwrite=True)
    assert made == (out, aside)
    assert list(out.iterdir()) == [] and (aside / "checkpoint.npz").read_bytes() == before
    (tmp_path / "file").write_text("x")
    with pytest.raises(run_folder.RunExistsError, match="is a file, not a folder"):
        run_folder.new_run_dir(tmp_path / "file", agent="dqn", env="CartPole-v1", seed=0)


def test_fresh_folders_name_the_run_and_never_collide(tmp_path):
    made = [
        run_folder.new_run_dir(agent="tabular", env="qlearn/RobotArm-v0", seed=3, root=tmp_path)[0]
        for _ in range(3)
    ]
    assert len(set(made)) == 3 and all(p.is_dir() for p in made)
    assert all(p.name.startswith("tabular-qlearn_RobotArm-v0-seed3-") for p in made)


def test_returns_csv_round_trips_every_bit(tmp_path):
    returns, lengths = [0.1 + 0.2, -1e-300, 500.0, 1 / 3], [3, 1, 500, 7]
    run_folder.write_returns_csv(tmp_path / "returns.csv", returns, lengths)
    assert run_folder.read_returns_csv(tmp_path / "returns.csv") == (returns, lengths)
    assert (tmp_path / "returns.csv").read_text().splitlines()[:2] == [
        "episode,return,length",
        "1,0.30000000000000004,3",
    ]


def test_read_config_takes_a_runs_own_config_json_or_a_plain_object(tmp_path):
    run_folder.write_json(tmp_path / "run.json", {"agent": "dqn", "lr": 1e-3})
    assert run_folder.read_config(tmp_path / "run.json", "dqn") == {"lr": 1e-3}
    (tmp_path / "plain.json").write_text(json.dumps({"gamma": 0.9}))
    assert run_folder.read_config(tmp_path / "plain.json", "tabular") == {"gamma": 0.9}
    with pytest.raises(ValueError, match="is for agent='dqn', not 'tabular'"):
        run_folder.read_config(tmp_path / "run.json", "tabular")
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match="list.json: expected a JSON object, found an array"):
        run_folder.read_config(tmp_path / "list.json", "dqn")
    (tmp_path / "bad.json").write_text("{lr: 1}")
    with pytest.raises(ValueError, match="bad.json is not valid JSON"):
        run_folder.read_config(tmp_path / "bad.json", "dqn")
    with pytest.raises(ValueError, match="--config .*missing.json"):
        run_folder.read_config(tmp_path / "missing.json", "dqn")


# --- in-process tests of every function (issue 33, sixth pass): the CLI's subprocess tests
# in test_cli.py reach this module in another process, where no mutant is ever active.


def test_a_given_out_is_made_with_its_parents_and_an_empty_one_is_reused(tmp_path):
    nested = tmp_path / "a" / "b" / "run"
    assert run_folder.new_run_dir(str(nested), agent="dqn", env="CartPole-v1", seed=0) == (
        nested,
        None,
    )
    assert nested.is_dir()
    # an empty folder holds no run: it is used as it is, with or without --overwrite
    for overwrite in (False, True):
        made = run_folder.new_run_dir(
            nested, agent="dqn", env="CartPole-v1", seed=0, overwrite=overwrite
        )
        assert made == (nested, None)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]  # nothing moved aside


def test_the_refusals_of_new_run_dir_are_whole_sentences(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(run_folder.RunExistsError) as e:
        run_folder.new_run_dir(tmp_path / "file", agent="dqn", env="CartPole-v1", seed=0)
    assert str(e.value) == f"--out {tmp_path / 'file'} is a file, not a folder"
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("mine")  # no checkpoint: nothing to resume or evaluate
    with pytest.raises(run_folder.RunExistsError) as e:
        run_folder.new_run_dir(out, agent="dqn", env="CartPole-v1", seed=0)
    assert str(e.value) == (
        f"--out {out} already holds a run; choose another folder or pass --overwrite to replace it"
    )


def _at_noon(monkeypatch):
    """time.strftime of 2026-12-21 12:34:56, whatever the format it is asked for."""
    real, noon = run_folder.time.strftime, (2026, 12, 21, 12, 34, 56, 0, 355, 0)
    monkeypatch.setattr(run_folder.time, "strftime", lambda fmt, t=noon: real(fmt, t))


def test_fresh_folders_are_agent_env_seed_and_the_time_then_a_count_under_runs(
    tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    _at_noon(monkeypatch)
    stem = "tabular-qlearn_RobotArm-v0-seed3-20261221-123456"
    made = [
        run_folder.new_run_dir(agent="tabular", env="qlearn/RobotArm-v0", seed=3) for _ in range(3)
    ]
    assert made == [(Path("runs") / name, None) for name in (stem, f"{stem}-1", f"{stem}-2")]
    assert all((tmp_path / p).is_dir() for p, _ in made)
    # a root that does not exist yet is made with its parents
    root = tmp_path / "deep" / "runs"
    assert run_folder.new_run_dir(agent="dqn", env="CartPole-v1", seed=0, root=root)[0] == (
        root / "dqn-CartPole-v1-seed0-20261221-123456"
    )


def test_the_real_clock_names_a_fresh_folder_to_the_second(tmp_path):
    before = time.time()
    path, _ = run_folder.new_run_dir(agent="dqn", env="CartPole-v1", seed=7, root=tmp_path)
    after = time.time()
    stamp = path.name.removeprefix("dqn-CartPole-v1-seed7-")
    assert len(stamp) == len("20261221-123456"), path.name
    at = time.mktime(time.strptime(stamp, "%Y%m%d-%H%M%S"))
    assert int(before) <= at <= after, (stamp, before, after)


def test_a_thousand_fresh_folders_of_one_second_are_the_most(tmp_path, monkeypatch):
    _at_noon(monkeypatch)
    stem = "dqn-CartPole-v1-seed0-20261221-123456"
    (tmp_path / stem).mkdir()
    for k in range(1, 999):
        (tmp_path / f"{stem}-{k}").mkdir()
    assert run_folder.new_run_dir(agent="dqn", env="CartPole-v1", seed=0, root=tmp_path)[0] == (
        tmp_path / f"{stem}-999"
    )
    with pytest.raises(run_folder.RunExistsError) as e:  # stem, stem-1 ... stem-999 taken
        run_folder.new_run_dir(agent="dqn", env="CartPole-v1", seed=0, root=tmp_path)
    assert str(e.value) == f"could not find a free run folder under {tmp_path}/"


def test_a_run_moved_aside_goes_whole_to_the_first_free_replaced_name(tmp_path):
    out = tmp_path / "run"
    names = []
    for i in range(3):
        out.mkdir()
        (out / "returns.csv").write_text(f"run {i}")
        aside = run_folder.move_aside(out)
        names.append(aside.name)
        assert not out.exists() and (aside / "returns.csv").read_text() == f"run {i}"
    assert names == ["run.replaced", "run.replaced-2", "run.replaced-3"]


def test_at_most_999_runs_are_moved_aside_beside_one_folder(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (tmp_path / "run.replaced").mkdir()
    for k in range(2, 999):
        (tmp_path / f"run.replaced-{k}").mkdir()
    assert run_folder.move_aside(out) == tmp_path / "run.replaced-999"
    out.mkdir()
    with pytest.raises(run_folder.RunExistsError) as e:
        run_folder.move_aside(out)
    assert str(e.value) == f"--overwrite {out}: too many run.replaced-* folders beside it"
    assert out.is_dir()  # refused: left where it was


def test_the_replaced_run_is_removed_once_and_nothing_is_done_for_none(tmp_path):
    aside = tmp_path / "run.replaced"
    (aside / "sub").mkdir(parents=True)
    (aside / "sub" / "checkpoint.npz").write_bytes(b"old")
    run_folder.remove_replaced(None)
    assert aside.is_dir()
    run_folder.remove_replaced(aside)
    assert not aside.exists()
    run_folder.remove_replaced(aside)  # already gone (a second call): no error


def test_put_back_restores_the_old_run_over_the_failed_one(tmp_path):
    out, aside = tmp_path / "run", tmp_path / "run.replaced"
    for folder, text in ((out, "new, failed"), (aside, "old")):
        folder.mkdir()
        (folder / "config.json").write_text(text)
    (out / "returns.csv").write_text("new")  # a non-empty folder cannot be renamed over
    run_folder.put_back(out, aside)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert [p.name for p in out.iterdir()] == ["config.json"]
    assert (out / "config.json").read_text() == "old"
    # the failed run left no folder at all: the old one still comes back
    out.rename(aside)
    run_folder.put_back(out, aside)
    assert (out / "config.json").read_text() == "old" and not aside.exists()


def test_put_back_leaves_the_new_run_alone_when_nothing_was_moved_or_it_is_gone(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "checkpoint.npz").write_bytes(b"new")
    run_folder.put_back(out, None)  # nothing was moved aside
    run_folder.put_back(out, tmp_path / "run.replaced")  # removed at the first checkpoint
    assert (out / "checkpoint.npz").read_bytes() == b"new"


def test_the_restore_command_quotes_both_folders_for_the_shell(tmp_path):
    out = tmp_path / "my run"
    assert run_folder.restore_command(out, tmp_path / "my run.replaced") == (
        f"rm -r '{tmp_path}/my run' && mv '{tmp_path}/my run.replaced' '{tmp_path}/my run'"
    )
    assert run_folder.restore_command("a", "b") == "rm -r a && mv b a"


def _checkpoint(out, **header):
    checkpoint.save(
        out / "checkpoint.npz", {"x": np.zeros(2)}, agent="dqn", env="CartPole-v1", config={},
        **header,
    )  # fmt: skip


def test_status_reads_what_a_folder_holds(tmp_path):
    out = tmp_path / "run"
    assert run_folder.status(out) == ("new", "")  # absent
    out.mkdir()
    assert run_folder.status(out) == ("new", "")  # empty
    (out / "config.json").write_text("{}")  # stopped before its first checkpoint
    assert run_folder.status(out) == ("restart", "")
    (out / "checkpoint.npz").write_bytes(b"PK\x03\x04 cut")
    assert run_folder.status(out) == ("restart", "")
    _checkpoint(out, diverged="the TD error reached 1e+30 at step 12")
    assert run_folder.status(out) == ("failed", "the TD error reached 1e+30 at step 12")
    _checkpoint(out, resume={"step": 5})
    assert run_folder.status(out) == ("resume", "")
    _checkpoint(out, resume={"step": 5}, finished=False)
    assert run_folder.status(out) == ("resume", "")


def test_a_finished_checkpoint_is_done_only_beside_metrics_with_its_evaluation(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    for header in ({"resume": {"step": 5}, "finished": True}, {}):  # {}: before the flag
        _checkpoint(out, **header)
        (out / "metrics.json").unlink(missing_ok=True)
        assert run_folder.status(out) == ("restart", ""), header  # no metrics.json
        (out / "metrics.json").write_text('{"episodes": 3}')  # no evaluation in it
        assert run_folder.status(out) == ("restart", ""), header
        (out / "metrics.json").write_text('{"eval_mean_return": "high"}')  # damaged
        assert run_folder.status(out) == ("restart", ""), header
        (out / "metrics.json").write_text('{"eval_mean_return": 0.5, "eval_episodes": 10}')
        assert run_folder.status(out) == ("done", ""), header


def test_a_stopped_run_with_a_space_in_its_path_is_pointed_at_resume_quoted(tmp_path):
    out = tmp_path / "my run"
    out.mkdir()
    _checkpoint(out, resume={"step": 5})
    with pytest.raises(run_folder.RunExistsError) as e:
        run_folder.new_run_dir(out, agent="dqn", env="CartPole-v1", seed=0)
    assert str(e.value).endswith(
        f"; it was stopped: continue it with: python -m qlearn train --resume '{out}'"
    )


def test_json_is_written_with_two_spaces_and_a_final_newline(tmp_path):
    run_folder.write_json(tmp_path / "a.json", {"agent": "dqn", "lr": [1, 2]})
    assert (tmp_path / "a.json").read_text() == (
        '{\n  "agent": "dqn",\n  "lr": [\n    1,\n    2\n  ]\n}\n'
    )
    got = {}
    run_folder.write_json("x.json", {}, write=lambda path, w: got.update(path=path, w=w))
    buf = io.BytesIO()
    got["w"](buf)
    assert got["path"] == "x.json" and buf.getvalue() == b"{}\n"  # through the given writer


def test_read_json_names_what_stands_at_the_top_of_a_file_that_is_not_an_object(tmp_path):
    path = tmp_path / "x.json"
    for text, found in (
        ("[1]", "an array"),
        ('"run"', "a string"),
        ("true", "true or false"),
        ("false", "true or false"),
        ("null", "null"),
        ("3", "a number"),
        ("-2.5e3", "a number"),
    ):
        path.write_text(text)
        with pytest.raises(ValueError) as e:
            run_folder.read_json(path)
        assert str(e.value) == f"{path}: expected a JSON object, found {found}", text


def test_read_json_refuses_bad_text_naming_the_file_and_the_error(tmp_path):
    path = tmp_path / "x.json"
    path.write_text('{"a": 1,}')
    with pytest.raises(ValueError) as e:
        run_folder.read_json(path)
    with pytest.raises(json.JSONDecodeError) as reason:  # the reference: json's own words
        json.loads('{"a": 1,}')
    assert str(e.value) == f"{path} is not valid JSON: {reason.value}"
    path.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ValueError) as e:
        run_folder.read_json(path)
    assert str(e.value) == f"{path} is not valid JSON: nested too deeply"


def test_a_config_json_from_before_format_3_names_its_agent_agent(tmp_path):
    path = tmp_path / "config.json"
    path.write_text('{"algo": "dqn", "lr": 0.001}')
    assert run_folder.read_json(path) == {"agent": "dqn", "lr": 0.001}
    path.write_text('{"algo": "old", "agent": "dqn"}')  # both: agent is the truth, kept
    assert run_folder.read_json(path) == {"algo": "old", "agent": "dqn"}


def test_read_metrics_takes_every_known_field_of_its_type(tmp_path):
    path = tmp_path / "metrics.json"
    good = {
        "eval_mean_return": -13,  # an integer is a number
        "eval_std_return": 0.5,
        "eval_optimal_mean_return": 1e300,
        "eval_episodes": 0,  # a count may be 0
        "episodes": 0,
        "env_steps": 12,
        "wall_seconds": 0.0,
        "interrupted": True,
        "diverged": "the TD error was NaN",
        "note": [1, "anything"],  # a field qlearn does not know: passed on
    }
    path.write_text(json.dumps(good))
    assert run_folder.read_metrics(path) == good


@pytest.mark.parametrize(
    "key, text, kind",
    [
        ("eval_mean_return", "true", "a finite number"),
        ("eval_mean_return", "NaN", "a finite number"),
        ("wall_seconds", "Infinity", "a finite number"),
        ("eval_std_return", '"0.5"', "a finite number"),
        ("episodes", "-1", "an integer >= 0"),
        ("episodes", "2.5", "an integer >= 0"),
        ("env_steps", "3.0", "an integer >= 0"),
        ("eval_episodes", "true", "an integer >= 0"),
        ("interrupted", "1", "true or false"),
        ("diverged", "3", "text"),
    ],
)
def test_read_metrics_refuses_a_field_of_the_wrong_type_naming_it(tmp_path, key, text, kind):
    path = tmp_path / "metrics.json"
    # the known fields before it are absent: each is skipped, and the check goes on
    path.write_text(f'{{"{key}": {text}}}')
    with pytest.raises(ValueError) as e:
        run_folder.read_metrics(path)
    shown = {"true": "True", "NaN": "nan", "Infinity": "inf"}.get(text, text)
    shown = "'0.5'" if text == '"0.5"' else shown
    assert str(e.value) == f"{path}: {key}={shown} is not {kind}"


def test_returns_csv_is_written_with_unix_line_ends_and_python_floats(tmp_path):
    path = tmp_path / "returns.csv"
    run_folder.write_returns_csv(path, [np.float32(0.1), 2], [np.int64(4), 1.0])
    assert path.read_bytes() == b"episode,return,length\n1,0.10000000149011612,4\n2,2.0,1\n"


def _refusal(path, text):
    path.write_text(text, newline="")
    with pytest.raises(ValueError) as e:
        run_folder.read_returns_csv(path)
    return str(e.value)


def test_a_returns_csv_without_its_header_is_refused_in_one_sentence(tmp_path):
    path = tmp_path / "returns.csv"
    no_header = f"{path} is not a returns.csv: line 1 is not episode,return,length"
    assert _refusal(path, "") == no_header
    assert _refusal(path, "episode,return\n1,0.5\n") == no_header
    assert _refusal(path, "1,0.5,3\n") == no_header
    path.write_bytes(b"episode,return,length\n1,\xff,3\n")
    with pytest.raises(ValueError) as e:
        run_folder.read_returns_csv(path)
    assert str(e.value).startswith(f"{path} is not a returns.csv: 'utf-8' codec can't decode")


@pytest.mark.parametrize(
    "row",
    [
        "2,0.5,3",  # out of order: episode 1 is missing
        "1,0.5,3,9",  # a field too many
        "1,0.5",  # cut mid-row
        "1,nan,3",
        "1,-inf,3",
        "1,high,3",
        "1,0.5,0",  # an episode of no steps
        "1,0.5,2.5",
        "x,0.5,3",
    ],
)
def test_a_damaged_returns_row_is_named_with_its_line_and_episode(tmp_path, row):
    path = tmp_path / "returns.csv"
    text = f"episode,return,length\n{row}\n"
    assert _refusal(path, text) == (
        f"{path} line 2 is not 'episode,return,length' for episode 1 "
        f"(cut mid-row or damaged): {row!r}"
    )


def test_a_returns_csv_is_read_row_by_row_and_quotes_a_later_damaged_row_as_written(tmp_path):
    path = tmp_path / "returns.csv"
    text = 'episode,return,length\r\n1,0.5,3\r\n2,-1,1\r\n4,"7\r\n",2\r\n'
    assert _refusal(path, text) == (
        f"{path} line 4 is not 'episode,return,length' for episode 3 "
        f"(cut mid-row or damaged): {'4,7' + chr(13) + chr(10) + ',2'!r}"
    )
    path.write_text(text[: text.index("4,")], newline="")  # Windows line ends: read alike
    assert run_folder.read_returns_csv(path) == ([0.5, -1.0], [3, 1])


# --- write_history: the files a run leaves, and the learning curve drawn from them


class Recorder:
    """An evaluator's side of write_history: what it is handed, and a curve of its own."""

    def __init__(self):
        self.calls = []

    def write(self, out, header, files):
        self.calls.append(("write", out, header, files))

    def curve(self, lengths):
        self.calls.append(("curve", list(lengths)))
        return [2, 3], [0.25, 0.75], [0.125, 0.25]


def _drawn(monkeypatch):
    """The figures write_history draws, kept as the real plot_learning_curve draws them."""
    figures, draw = [], run_folder.plot_learning_curve
    monkeypatch.setattr(
        run_folder,
        "plot_learning_curve",
        lambda *a, **k: figures.append(draw(*a, **k)) or figures[-1],
    )
    return figures


def _labels(fig):
    return [line.get_label() for line in fig.axes[0].get_lines()]


def _at_100_dpi(fig):
    """The pixels of ``fig`` at matplotlib's default 100 dpi: what learning_curve.png is."""
    return tuple(
        round(v * matplotlib.rcParamsDefault["figure.dpi"]) for v in fig.get_size_inches()
    )


def _png_size(path):
    data = path.read_bytes()  # the PNG signature, then the IHDR chunk: width, height
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


LAKE = dict(env="FrozenLake-v1", env_kwargs={"is_slippery": False}, algorithm="sarsa", seed=3)


def test_a_finished_runs_history_lands_with_its_staged_files_and_draws_its_evaluations(
    tmp_path, monkeypatch
):
    from qlearn.envs import make
    from qlearn.tabular import TabularConfig

    config = TabularConfig(episodes=3, **LAKE)
    result = SimpleNamespace(returns=[0.0, 0.0, 1.0], lengths=[4, 2, 6], env_steps=12)
    # the run's own measured optimum, 0.5, not the model's 1.0: the line must be the run's
    metrics = {"eval_mean_return": 1.0, "eval_std_return": 0.0, "eval_episodes": 5}
    metrics["eval_optimal_mean_return"] = 0.5
    figures, evaluator = _drawn(monkeypatch), Recorder()
    env = make("FrozenLake-v1", {"is_slippery": False})
    with checkpoint.StagedWrites() as files:
        run_folder.write_history(
            tmp_path, "tabular", config, result, metrics, 1.23456, env, evaluator, files
        )
        assert [p for p in tmp_path.iterdir() if not p.name.startswith(".")] == []
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "learning_curve.png",
        "metrics.json",
        "returns.csv",
    ]
    assert json.loads((tmp_path / "metrics.json").read_text()) == metrics | {
        "episodes": 3,
        "env_steps": 12,
        "wall_seconds": 1.235,  # to the millisecond
    }
    assert (tmp_path / "returns.csv").read_text() == (
        "episode,return,length\n1,0.0,4\n2,0.0,2\n3,1.0,6\n"
    )
    header = {"agent": "tabular", "env": "FrozenLake-v1", "config": dataclasses.asdict(config)}
    assert header["config"]["algorithm"] == "sarsa" and header["config"]["episodes"] == 3
    assert evaluator.calls == [("write", tmp_path, header, files), ("curve", [4, 2, 6])]
    (fig,) = figures
    assert fig.axes[0].get_title() == "tabular (sarsa) on FrozenLake-v1, seed 3"
    labels = _labels(fig)
    for label in (
        "greedy evaluation during training (held-out seeds)",
        "greedy after training: 1.00 (5 episodes, no exploration)",
        "optimal policy (0.50, value iteration)",
        "solved (0.7)",
    ):
        assert label in labels, (label, labels)
    evaluations = fig.axes[0].get_lines()[
        labels.index("greedy evaluation during training (held-out seeds)")
    ]
    assert list(evaluations.get_xdata()) == [2, 3] and list(evaluations.get_ydata()) == [
        0.25,
        0.75,
    ]
    assert _png_size(tmp_path / "learning_curve.png") == _at_100_dpi(fig)


def test_a_stopped_runs_history_lands_at_once_with_the_models_optimum_in_a_100_dpi_png_any_rc(
    tmp_path, monkeypatch
):
    from qlearn.envs import make
    from qlearn.tabular import TabularConfig

    config = TabularConfig(episodes=10, **LAKE)
    result = SimpleNamespace(returns=[0.0, 1.0], lengths=[3, 6], env_steps=9)
    figures = _drawn(monkeypatch)
    env = make("FrozenLake-v1", {"is_slippery": False})  # its one path: 6 steps, return 1
    # a matplotlibrc of the user's own must not change the picture: a PNG at 100 dpi
    mine = {"savefig.format": "svg", "savefig.dpi": 50, "figure.dpi": 72}
    with matplotlib.rc_context(mine):
        run_folder.write_history(
            tmp_path, "tabular", config, result, {"interrupted": True}, 0.0004, env
        )
    assert json.loads((tmp_path / "metrics.json").read_text()) == {
        "interrupted": True,
        "episodes": 2,
        "env_steps": 9,
        "wall_seconds": 0.0,
    }
    assert run_folder.read_returns_csv(tmp_path / "returns.csv") == ([0.0, 1.0], [3, 6])
    (fig,) = figures
    labels = _labels(fig)
    assert "optimal policy (1.00, value iteration)" in labels, labels
    assert not any(label.startswith("greedy") for label in labels), labels
    assert _png_size(tmp_path / "learning_curve.png") == _at_100_dpi(fig)  # whatever the rc


def test_a_tiny_tabular_run_leaves_a_done_folder_whose_files_agree(tmp_path):
    from qlearn.cli import experiment

    config = experiment.resolve_config(
        "tabular",
        flags={"env": "FrozenLake-v1", "episodes": 6, "eval_every": 3, "eval_episodes": 2},
    )
    out = tmp_path / "run"
    assert experiment.start("tabular", config, out=out) == 0
    assert run_folder.status(out) == ("done", "")
    returns, lengths = run_folder.read_returns_csv(out / "returns.csv")
    metrics = run_folder.read_metrics(out / "metrics.json")
    assert len(returns) == metrics["episodes"] == 6
    assert sum(lengths) == metrics["env_steps"] and metrics["eval_episodes"] == 2
    assert run_folder.read_json(out / "config.json")["agent"] == "tabular"
    assert (out / "evaluations.csv").read_text().count("\n") == 3  # a header, episodes 3 and 6
