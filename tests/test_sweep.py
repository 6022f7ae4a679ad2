"""qlearn.cli.sweep: the cells of a grid, which of them run, and a real sweep."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from qlearn import dqn
from qlearn.cli import agents, commands, experiment, flags, run_folder, sweep
from qlearn.dqn import DQNConfig
from qlearn.harness import checkpoint
from qlearn.harness.config import to_dict

TINY = {"steps": 300, "learning_starts": 100, "eval_episodes": 2, "hidden": [8]}


def test_plan_builds_every_cell_and_checks_values_before_anything_runs(tmp_path):
    grid = flags.parse_grid(DQNConfig, ["lr=1e-3,2e-3", "n_step=1,3,5"])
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
    bad = flags.parse_grid(DQNConfig, ["gamma=0.9,1.5"])
    with pytest.raises(ValueError, match=r"gamma=1.5: gamma=1.5 must be in \[0, 1\]"):
        sweep.plan("dqn", {}, bad, [0], tmp_path / "never")
    assert not (tmp_path / "never").exists()


def test_a_switch_in_the_grid_becomes_its_flag_and_parses_back(tmp_path):
    grid = flags.parse_grid(DQNConfig, ["double=true,false"])
    on, off = sweep.plan("dqn", {"steps": 300}, grid, [0], tmp_path)
    assert (on.config.double, off.config.double) == (True, False)
    assert "--double" in on.args and "--no-double" in off.args
    for cell in (on, off):  # what a worker (or --print-commands) runs gives the same config
        parsed = commands.build_parser().parse_args(cell.args)
        values = flags.given(parsed, DQNConfig)
        assert experiment.resolve_config("dqn", None, values) == cell.config


def one_cell(tmp_path, **settings):
    grid = [(k, [(str(v), v)]) for k, v in settings.items()]
    return sweep.plan("dqn", dict(TINY), grid, [0], tmp_path)[0]


def write_run(cell, metrics=None, header_resume=None):
    """A hand-made run folder: config.json, and metrics.json / checkpoint.npz if given; a
    finished or diverged run's metrics come with its checkpoint, as a real run's do."""
    cell.out.mkdir(parents=True, exist_ok=True)
    run_folder.write_json(cell.out / "config.json", {"agent": "dqn", **to_dict(cell.config)})
    if metrics is not None:
        run_folder.write_json(cell.out / "metrics.json", metrics)
    extra = None
    if header_resume is not None:
        extra = {"resume": header_resume}
    elif metrics is not None and "diverged" in metrics:
        extra = {"diverged": metrics["diverged"]}
    elif metrics is not None and "eval_mean_return" in metrics:
        extra = {}
    if extra is not None:
        checkpoint.save(
            cell.out / "checkpoint.npz",
            {"x": np.zeros(2)},
            agent="dqn",
            env=cell.config.env,
            config=to_dict(cell.config),
            **extra,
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
    with pytest.raises(ValueError, match=r"other settings \(agent\)"):
        sweep.state(dataclasses.replace(cell, agent="tabular"))


@pytest.mark.parametrize(
    "text, found", [("[1, 2]", "an array"), ("null", "null"), ("7", "a number")]
)
def test_a_folder_whose_config_json_is_not_an_object_is_restarted_not_a_crash(
    tmp_path, text, found
):
    cell = one_cell(tmp_path, n_step=1)
    write_run(cell)
    (cell.out / "config.json").write_text(text)  # like malformed JSON: not a run of ours
    assert sweep.state(cell) == ("restart", "")
    with pytest.raises(ValueError, match=f"config.json: expected a JSON object, found {found}"):
        run_folder.read_json(cell.out / "config.json")


def test_finished_and_failed_cells_are_not_run_again(tmp_path, monkeypatch):
    done, failed = one_cell(tmp_path, n_step=1), one_cell(tmp_path, n_step=2)
    write_run(done, {"eval_mean_return": 1.0})
    write_run(failed, {"diverged": "boom"})

    def no_process(*args, **kwargs):
        raise AssertionError(f"started a process for a finished cell: {args}")

    monkeypatch.setattr(sweep.subprocess, "Popen", no_process)
    errors, stopped = sweep.train_cells([done, failed], jobs=2, log_dir=tmp_path / "logs")
    assert errors == {1: "boom"} and not stopped


def test_print_commands_says_when_every_cell_has_run(tmp_path, capsys):
    done, failed = one_cell(tmp_path, n_step=1), one_cell(tmp_path, n_step=2)
    write_run(done, {"eval_mean_return": 1.0})
    write_run(failed, {"diverged": "boom"})
    sweep.print_commands([done, failed])
    out, err = capsys.readouterr()
    assert out == "" and err == "all 2 cells have run: nothing left to print\n"


def test_print_commands_gives_each_unfinished_cells_train_line(tmp_path, capsys):
    code = commands.main(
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
        "dqn", dict(TINY), flags.parse_grid(DQNConfig, ["learning_starts=100,150,400"]), [0], out
    )
    spec = agents.AGENTS["dqn"]

    def stop_early(env, config, run):  # as if Ctrl-C came at step 120
        calls = iter(range(10**6))
        run.stop = lambda: next(calls) >= 120
        return dqn.train(env, config, run=run)

    monkeypatch.setitem(agents.AGENTS, "dqn", dataclasses.replace(spec, train=stop_early))
    assert experiment.start("dqn", cells[0].config, cells[0].out) == 130
    monkeypatch.setitem(agents.AGENTS, "dqn", spec)
    assert sweep.state(cells[0])[0] == "resume"
    capsys.readouterr()

    code = commands.main(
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


@pytest.mark.parametrize("jobs, window, says", [(0, 20, "--jobs 0"), (2, 0, "--window 0")])
def test_a_bad_jobs_or_window_is_named_alone(jobs, window, says, tmp_path):
    with pytest.raises(ValueError) as e:
        sweep.main("tabular", {}, [], "0", out=tmp_path / "sw", jobs=jobs, window=window)
    assert str(e.value) == f"{says} must be a positive integer"


def test_threads_reach_every_cell_and_its_resume_command(tmp_path):
    grid = flags.parse_grid(DQNConfig, ["lr=1e-3,2e-3"])
    cells = sweep.plan("dqn", dict(TINY), grid, [0], tmp_path, save_every=5.0, threads=2)
    for cell in cells:
        assert cell.args[-4:] == ["--save-every", "5.0", "--threads", "2"], cell.args
        assert sweep.command(cell, "resume")[-4:] == ["--save-every", "5.0", "--threads", "2"]
    # without --threads the cells say nothing, and each starts on one thread by itself
    plain = sweep.plan("dqn", dict(TINY), grid, [0], tmp_path)
    assert all("--threads" not in cell.args for cell in plain)


# -- train_cells and main, each cell's process a stand-in ---------------------------------------
class FakeTrain:
    """Stands in for ``subprocess.Popen`` of a cell's ``python -m qlearn train``: the cell
    (found by its ``--out``, as ``SETTING/seedN``) ends as ``outcomes`` says once it has been
    polled ``polls`` times: ``("score", x)`` writes a metrics.json that scores x and exits 0,
    ``("exit", code, log)`` writes ``log`` to the cell's log and exits with ``code``."""

    def __init__(self, outcomes, polls=1):
        self.outcomes, self.polls = outcomes, polls
        self.started, self.alive, self.most_alive, self.signals = [], 0, 0, []

    def __call__(self, argv, stdout, stderr, env):
        assert stderr is subprocess.STDOUT
        self.alive += 1
        self.most_alive = max(self.most_alive, self.alive)
        process = SimpleNamespace(argv=argv, env=env, log=stdout, returncode=None)
        out = Path(argv[argv.index("--out") + 1] if "--out" in argv else argv[5])
        polls = self.polls if isinstance(self.polls, int) else self.polls[out.parent.name]
        left = [polls]

        def poll():
            left[0] -= 1
            if left[0] < 0 and process.returncode is None:
                what = self.outcomes[f"{out.parent.name}/{out.name}"]
                if what[0] == "score":
                    run_folder.write_json(out / "metrics.json", {"eval_mean_return": what[1]})
                    process.returncode = 0
                else:
                    stdout.write(what[2].encode())
                    stdout.flush()
                    process.returncode = what[1]
                self.alive -= 1
            return process.returncode

        def wait():
            process.returncode = 130

        process.poll, process.wait, process.send_signal = poll, wait, self.signals.append
        self.started.append(process)
        return process


def stand_ins(monkeypatch, outcomes, polls=1, step=30.0, sleep=None):
    """sweep's processes are FakeTrain's, its clock reads 0, step, 2 step, ... and its
    sleep takes no time (or does ``sleep``); nothing outside sweep.py is touched."""
    fake = FakeTrain(outcomes, polls)
    monkeypatch.setattr(sweep, "subprocess", SimpleNamespace(Popen=fake, STDOUT=subprocess.STDOUT))
    ticks = iter(np.arange(10_000) * step)
    clock = SimpleNamespace(perf_counter=lambda: float(next(ticks)), sleep=sleep or (lambda s: 0))
    monkeypatch.setattr(sweep, "time", clock)
    return fake


def sigterm(seconds):  # `kill` of the sweep while it waits for its cells
    signal.raise_signal(signal.SIGTERM)


def test_a_cells_process_is_python_m_qlearn_its_command_on_one_blas_thread(
    tmp_path, monkeypatch, capsys
):
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        monkeypatch.delenv(name, raising=False)
    cells = [one_cell(tmp_path, n_step=1), one_cell(tmp_path, n_step=2)]
    fake = stand_ins(
        monkeypatch, {"n_step=1/seed0": ("score", 5.0), "n_step=2/seed0": ("score", -1.5)}
    )
    errors, stopped = sweep.train_cells(cells, jobs=1, log_dir=tmp_path / "logs")
    assert (errors, stopped) == ({}, False)
    assert [p.argv for p in fake.started] == [
        [sys.executable, "-m", "qlearn", *c.args] for c in cells
    ]
    assert all(p.env["OPENBLAS_NUM_THREADS"] == "1" for p in fake.started)
    logs = sorted(f.name for f in (tmp_path / "logs").iterdir())
    assert logs == ["n_step=1-seed0.log", "n_step=2-seed0.log"]
    assert all(p.log.closed for p in fake.started)
    # the clock: cell 1 runs from 0 to 30 s, cell 2 from 60 to 90 s; the ETA is the mean
    # time so far x the cells left
    assert capsys.readouterr().out.splitlines() == [
        "0 of 2 runs already finished; 0 to resume, 2 to start",
        "[1 done | 0 running | 1 left | ETA 0m30s] n_step=1 seed 0: 5.00 "
        "(30 s with start-up and evaluation)",
        "[2 done | 0 running | 0 left | ETA 0m00s] n_step=2 seed 0: -1.50 "
        "(30 s with start-up and evaluation)",
    ]
    monkeypatch.setenv("OMP_NUM_THREADS", "3")  # the user's choice is passed on as it is
    fake.started.clear()
    for cell in cells:
        (cell.out / "metrics.json").unlink()
    sweep.train_cells(cells, jobs=1, log_dir=tmp_path / "logs")
    assert [p.env.get("OPENBLAS_NUM_THREADS") for p in fake.started] == [None, None]
    assert fake.started[0].env["OMP_NUM_THREADS"] == "3"


def test_jobs_cells_run_at_once_and_each_ending_is_reported(tmp_path, monkeypatch, capsys):
    cells = [one_cell(tmp_path, n_step=n) for n in (1, 2, 3, 4)]
    write_run(cells[3], {"interrupted": True}, header_resume={"step": 5})
    outcomes = {
        "n_step=1/seed0": ("exit", 2, "starting\nqlearn: error: lr=x is not a number\nbye\n"),
        "n_step=2/seed0": ("exit", 1, "Traceback\n  line\nRuntimeError: boom\n"),
        "n_step=3/seed0": ("exit", 0, ""),  # ended well, but wrote no metrics.json
        "n_step=4/seed0": ("score", 2.0),
    }
    fake = stand_ins(monkeypatch, outcomes, polls=2, step=1.0)
    errors, stopped = sweep.train_cells(cells, jobs=2, log_dir=tmp_path / "logs")
    assert fake.most_alive == 2 and len(fake.started) == 4 and not stopped
    assert fake.started[3].argv[3:6] == ["train", "--resume", str(cells[3].out)]
    assert errors[0] == "lr=x is not a number" and errors[1] == "RuntimeError: boom"
    assert errors[2].startswith("finished, but its metrics.json cannot be read (")
    assert set(errors) == {0, 1, 2}
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "0 of 4 runs already finished; 1 to resume, 3 to start"
    assert f"n_step=3 seed 0: FAILED: {errors[2]} (" in lines[3]
    # cells 1 and 2 start at 0 and 1 s and end at 2 and 3 s: 2 s each, 3 cells to go
    assert lines[1] == (
        "[1 done | 1 running | 2 left | ETA 0m03s] n_step=1 seed 0: FAILED: lr=x is not a "
        "number (2 s with start-up and evaluation)"
    )
    assert lines[4].startswith("[4 done | 0 running | 0 left | ETA 0m00s] n_step=4 seed 0: 2.00")


def test_a_cell_stopped_by_its_own_signal_is_saved_not_failed(tmp_path, monkeypatch, capsys):
    stand_ins(monkeypatch, {"n_step=1/seed0": ("exit", 130, "")})
    cell = one_cell(tmp_path, n_step=1)
    assert sweep.train_cells([cell], jobs=1, log_dir=tmp_path / "logs") == ({}, False)
    assert (
        capsys.readouterr()
        .out.splitlines()[-1]
        .endswith("n_step=1 seed 0: stopped, saved (30 s with start-up and evaluation)")
    )


def test_sigterm_stops_the_sweep_and_each_running_cell_gets_ctrl_c(tmp_path, monkeypatch, capsys):
    cells = [one_cell(tmp_path, n_step=n) for n in (1, 2, 3)]
    outcomes = {f"n_step={n}/seed0": ("score", 1.0) for n in (1, 2, 3)}
    fake = stand_ins(monkeypatch, outcomes, sleep=sigterm)
    before = signal.getsignal(signal.SIGTERM)
    errors, stopped = sweep.train_cells(cells, jobs=2, log_dir=tmp_path / "logs")
    assert (errors, stopped) == ({}, True) and signal.getsignal(signal.SIGTERM) is before
    assert len(fake.started) == 2 and fake.signals == [signal.SIGINT, signal.SIGINT]
    assert all(p.returncode == 130 and p.log.closed for p in fake.started)  # waited for
    assert capsys.readouterr().out.splitlines()[-1] == (
        "stopping: waiting for 2 running cell(s) to save"
    )


@pytest.mark.parametrize(
    "seconds, shown",
    [
        (0.4, "0m00s"),
        (59.6, "1m00s"),
        (754, "12m34s"),
        (3599.4, "59m59s"),
        (3600, "1h00m"),
        (2 * 3600 + 5 * 60 + 59, "2h05m"),
        (3600 + 59 * 60, "1h59m"),
    ],
)
def test_the_eta_clock_reads_minutes_and_seconds_then_hours_and_minutes(seconds, shown):
    assert sweep._clock(seconds) == shown


def test_a_logs_last_error_is_its_last_qlearn_error_line_else_its_last_line(tmp_path):
    log = tmp_path / "a.log"
    for text, error in [
        ("qlearn: error: a\nqlearn: error: b\nqlearn: error: c\nafter\n", "c"),
        ("one\n  two  \nthree\n\n", "three"),
        ("zero\none\n  two  \n\n", "  two"),
        ("", "no output"),
        ("x" * 400, "x" * 300),
    ]:
        log.write_text(text)
        assert sweep._last_error(log) == error
    log.write_bytes(b"qlearn: error: a \xff byte\n")  # not UTF-8: still read
    assert sweep._last_error(log) == "a \ufffd byte"


def test_a_whole_sweep_tells_its_size_and_its_exit_code_says_how_it_ended(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sweep.os, "sched_getaffinity", lambda pid: {0, 1, 2})
    outcomes = {f"alpha={a}/seed{s}": ("score", 1.0) for a in ("0.1", "0.5") for s in (0, 1)}
    stand_ins(monkeypatch, outcomes)
    small = {"env": "qlearn/RobotArm-v0", "episodes": 5}
    assert sweep.main("tabular", small, ["alpha=0.1,0.5"], "0-1") == 0
    out = capsys.readouterr().out
    where = "runs/sweep-tabular-qlearn_RobotArm-v0"
    assert out.startswith(f"sweep: 2 setting(s) x 2 seed(s) = 4 runs, 3 at a time -> {where}/\n")
    assert out.endswith(f"wrote {where}/summary.csv, summary.md, curves.png\n")
    summary = (tmp_path / where / "summary.md").read_text()
    assert "| alpha=0.5 | 2/2 | 1.00 [1.00, 1.00] |" in summary
    outcomes["alpha=0.5/seed1"] = ("exit", 1, "qlearn: error: no\n")
    for name in outcomes:
        (tmp_path / where / name / "metrics.json").unlink()
    assert sweep.main("tabular", small, ["alpha=0.1,0.5"], "0-1", jobs=1) == 1
    assert "- alpha=0.5 seed 1: no" in (tmp_path / where / "summary.md").read_text()
    stand_ins(monkeypatch, outcomes, sleep=sigterm)
    assert sweep.main("tabular", small, ["alpha=0.1,0.5"], "0-1", out="b") == 130
    assert capsys.readouterr().out.endswith("stopped; give the same command again to continue\n")
    assert (tmp_path / "b" / "summary.md").is_file()


def test_a_sweep_over_envs_is_named_for_them_all_and_a_bad_one_is_refused_first(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    grid = ["env=qlearn/RobotArm-v0,FrozenLake-v1"]
    assert sweep.main("tabular", {"episodes": 5}, grid, "0", print_only=True) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2 and lines[1].endswith(
        "--out runs/sweep-tabular-qlearn_RobotArm-v0+FrozenLake-v1/env=FrozenLake-v1/seed0"
    )
    with pytest.raises(ValueError, match="^sweep takes --seeds"):
        sweep.main("tabular", {"seed": 1}, [], "0", print_only=True)
    bad = ["env=FrozenLake-v1,Nowhere-v0"]
    with pytest.raises(ValueError, match="Nowhere-v0"):
        sweep.main("tabular", {"episodes": 5}, bad, "0", print_only=True)
    assert not (tmp_path / "runs").exists()


def test_a_cells_setting_and_folder_name_its_grid_values_as_typed(tmp_path):
    from qlearn.tabular import TabularConfig

    (cell,) = sweep.plan("tabular", {}, [], [3], tmp_path)  # no grid: the defaults
    assert (cell.setting, cell.out) == ("default", tmp_path / "default" / "seed3")
    grid = flags.parse_grid(TabularConfig, ["env=qlearn/RobotArm-v0", "gamma=0.50"])
    (cell,) = sweep.plan("tabular", {}, grid, [0], tmp_path)
    assert cell.setting == "env=qlearn/RobotArm-v0 gamma=0.50"
    assert cell.out == tmp_path / "env=qlearn-RobotArm-v0_gamma=0.50" / "seed0"
    assert cell.args[2:6] == ["--env", "qlearn/RobotArm-v0", "--gamma", "0.50"]
    assert cell.config.gamma == 0.5


def test_a_folder_of_other_settings_is_refused_naming_each_of_them(tmp_path):
    cell = one_cell(tmp_path, n_step=1)
    write_run(cell)
    other = dataclasses.replace(cell.config, steps=400, seed=5)
    with pytest.raises(ValueError) as e:
        sweep.state(dataclasses.replace(cell, config=other))
    assert str(e.value) == (
        f"{cell.out} holds a run with other settings (seed, steps); "
        "choose another --out or remove it"
    )


def test_print_commands_writes_to_its_stream_a_restart_and_a_resume(tmp_path, capsys):
    import io

    restart, resume, new = (one_cell(tmp_path, n_step=n) for n in (1, 2, 3))
    write_run(restart)
    write_run(resume, {"interrupted": True}, header_resume={"step": 5})
    stream = io.StringIO()
    sweep.print_commands([restart, resume, new], stream=stream)
    assert capsys.readouterr() == ("", "")
    lines = stream.getvalue().splitlines()
    assert lines[0].endswith(f"--out {restart.out} --overwrite")
    assert lines[1] == f"python -m qlearn train --resume {resume.out}"
    assert lines[2].endswith(f"--out {new.out}")


def test_a_piped_sweep_shows_its_plan_before_the_first_cell_and_passes_its_options(
    tmp_path, monkeypatch
):
    import io

    class Pipe(io.StringIO):  # what a reader at the other end has been sent
        sent = ""

        def flush(self):
            self.sent = self.getvalue()

    pipe = Pipe()
    monkeypatch.setattr(sys, "stdout", pipe)
    outcomes = {f"env={e}/seed0": ("score", 1.0) for e in ("qlearn-RobotArm-v0", "FrozenLake-v1")}
    fake = stand_ins(monkeypatch, outcomes)
    seen_at_start = []
    start = fake.__call__
    monkeypatch.setattr(
        sweep.subprocess,
        "Popen",
        lambda *a, **k: (seen_at_start.append(pipe.sent), start(*a, **k))[1],
    )
    reports = []
    report = sweep.sweep_summary.report
    monkeypatch.setattr(
        sweep.sweep_summary, "report", lambda *a: (reports.append(a), report(*a))[1]
    )
    grid = ["env=qlearn/RobotArm-v0,FrozenLake-v1"]
    out = tmp_path / "sw"
    code = sweep.main(
        "tabular", {"episodes": 5}, grid, "0", out=out, jobs=1, save_every=5.0, threads=2
    )
    assert code == 0
    assert seen_at_start[0].splitlines() == [
        f"sweep: 2 setting(s) x 1 seed(s) = 2 runs, 1 at a time -> {out}/",
        "0 of 2 runs already finished; 0 to resume, 2 to start",
    ]
    assert fake.started[0].argv[-4:] == ["--save-every", "5.0", "--threads", "2"]
    assert sorted(f.name for f in (out / "logs").iterdir()) == [
        "env=FrozenLake-v1-seed0.log",
        "env=qlearn-RobotArm-v0-seed0.log",
    ]
    (args,) = reports
    assert args[0] == out and [c.out.parent.name for c in args[1]] == [
        "env=qlearn-RobotArm-v0",
        "env=FrozenLake-v1",
    ]
    assert args[2:] == ({}, 20, "tabular on qlearn/RobotArm-v0, FrozenLake-v1")  # window 20
    monkeypatch.chdir(tmp_path)  # a fixed env that is not the agent's default names the folder
    sweep.main("tabular", {"env": "FrozenLake-v1"}, [], "0", print_only=True)
    assert (
        pipe.getvalue()
        .splitlines()[-1]
        .endswith("--out runs/sweep-tabular-FrozenLake-v1/default/seed0")
    )


def test_each_line_of_a_sweep_reaches_its_stream_when_printed_and_cells_get_the_environment(
    tmp_path, monkeypatch
):
    import io

    class Pipe(io.StringIO):
        sent = ""

        def flush(self):
            self.sent = self.getvalue()

    from qlearn.harness.threads import USER_VARIABLES

    for name in USER_VARIABLES:  # not chosen: the cells get one thread and all else
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("QLEARN_TEST_VARIABLE", "passed on")
    cells = [one_cell(tmp_path, n_step=n) for n in (1, 2, 3)]
    outcomes = {f"n_step={n}/seed0": ("score", 1.0) for n in (1, 2, 3)}
    # cell 1 runs long; cell 2, started beside it, ends first and is reported at once
    fake = stand_ins(monkeypatch, outcomes, polls={"n_step=1": 3, "n_step=2": 0, "n_step=3": 0})
    sleeps, sent_at_start = [], []
    sweep.time.sleep = sleeps.append
    start = fake.__call__
    stream = Pipe()
    sweep.subprocess.Popen = lambda *a, **k: (sent_at_start.append(stream.sent), start(*a, **k))[1]
    assert sweep.train_cells(cells, jobs=2, log_dir=tmp_path / "logs", stream=stream) == (
        {},
        False,
    )
    assert set(sleeps) == {0.1}  # a look at the running cells every tenth of a second
    assert all(p.env["QLEARN_TEST_VARIABLE"] == "passed on" for p in fake.started)
    lines = stream.getvalue().splitlines()
    assert [line.split("] ")[1].split(":")[0] for line in lines[1:]] == [
        "n_step=2 seed 0",
        "n_step=3 seed 0",
        "n_step=1 seed 0",
    ]
    assert sent_at_start == [lines[0] + "\n", lines[0] + "\n", "\n".join(lines[:2]) + "\n"]
    assert stream.sent == stream.getvalue()
    sweep.time.sleep = sigterm
    stream = Pipe()
    sweep.train_cells(cells[:1], jobs=1, log_dir=tmp_path / "logs", stream=stream)
    assert stream.sent == stream.getvalue() and stream.sent.endswith("to save\n")
