"""qlearn/cli/commands.py: the parser's words and defaults, what each command hands to the
module that does its work, and how main turns an error into one line and an exit code.

The commands' work is tested where it is done (test_cli.py, test_experiment.py, ...); here
it is stood in for, so that each case is the parser and its plumbing alone, in this process.
"""

import os
import subprocess
import sys

import command_line
import numpy as np
import pytest

from qlearn.cli import commands, compare, experiment, play, saved_run, sweep, terminal


@pytest.fixture(autouse=True)
def wide(monkeypatch):
    monkeypatch.setenv("COLUMNS", "1000")  # argparse wraps help to the terminal's width


def words(text):
    return " ".join(text.split())


def help_of(*argv, capsys):
    with pytest.raises(SystemExit) as exit:
        commands.main([*argv, "-h"])
    assert exit.value.code == 0
    return words(capsys.readouterr().out)


def parsed(*argv):
    return commands.build_parser().parse_args(list(argv))


class Calls:
    """A stand-in that records the arguments of each call and returns ``value``."""

    def __init__(self, value=0):
        self.value, self.calls = value, []

    def __call__(self, *args, **kwargs):
        self.calls.append((args, kwargs))
        if isinstance(self.value, BaseException):
            raise self.value
        return self.value


# -- what -h says -------------------------------------------------------------------------------
def test_the_top_level_help_names_every_command_with_its_one_line_summary(capsys):
    out = help_of(capsys=capsys)
    assert out.startswith(
        "usage: python -m qlearn [-h] COMMAND ... python -m qlearn: train, evaluate, plot, "
        "play, sweep, check and grade from the shell. positional arguments: COMMAND "
        "train train an agent and write a run folder "
        "evaluate greedy episodes of a trained agent "
        "plot learning curves of several runs on one figure "
        "play watch a trained agent; optionally save a GIF "
        "sweep a grid of settings x seeds, in parallel processes check "
    )


THREADS = (
    "--threads N BLAS threads for the network's matrix products [default: 1, or what "
    "OPENBLAS_NUM_THREADS / OMP_NUM_THREADS / MKL_NUM_THREADS say if you set one]; networks "
    "this small run fastest on one"
)
BEST = "--best load best.npz: the weights of the best evaluation during training"


def test_evaluate_play_and_plot_say_what_they_do_and_each_flags_default(capsys):
    assert help_of("evaluate", capsys=capsys) == (
        "usage: python -m qlearn evaluate [-h] [--episodes EPISODES] [--seed SEED] "
        "[--threads N] [--best] run Load a run folder or checkpoint.npz and run greedy "
        "episodes (no exploration); prints mean, std, min, max. positional arguments: run a "
        "run folder or its checkpoint.npz options: -h, --help show this help message and exit "
        "--episodes EPISODES episodes to run [default: 100] --seed SEED first reset's seed "
        f"[default: run seed + 10000] {THREADS} {BEST}"
    )
    assert help_of("play", capsys=capsys) == (
        "usage: python -m qlearn play [-h] [--episodes EPISODES] [--seed SEED] [--gif GIF] "
        "[--max-frames MAX_FRAMES] [--threads N] [--best] run Run greedy episodes of a "
        "trained agent and print each one's return; one episode also prints its first 20 "
        "steps (Q-values and action). With --gif, save the first episode's frames beside its "
        "Q-values as an animation (the whole episode unless --max-frames). positional "
        "arguments: run a run folder or its checkpoint.npz options: -h, --help show this "
        "help message and exit --episodes EPISODES episodes to run [default: 1] --seed SEED "
        "seed of the first reset [default: 0] --gif GIF write the first episode as this .gif "
        "--max-frames MAX_FRAMES GIF steps [default: the whole episode] "
        f"{THREADS} {BEST}"
    )
    assert help_of("plot", capsys=capsys) == (
        "usage: python -m qlearn plot [-h] --out OUT [--window WINDOW] runs [runs ...] "
        "Learning curves (moving mean of the return) of run folders, each labelled by the "
        "setting that sets it apart (or its folder); runs that differ only in the seed are "
        "one curve, their IQM with its 95% bootstrap interval; the env's reference returns "
        "are drawn as lines. positional arguments: runs run folders options: -h, --help show "
        "this help message and exit --out OUT the .png to write --window WINDOW moving-mean "
        "window [default: 100]"
    )


def test_train_says_how_to_resume_and_names_its_agents(capsys):
    assert help_of("train", capsys=capsys) == (
        "usage: python -m qlearn train [-h] [--resume RUN_DIR] [--log-every LOG_EVERY] "
        "[--save-every SECONDS] [--threads N] AGENT ... Train an agent: tabular, dqn, linear. "
        "The tabular agent's --algorithm picks its TD target. positional arguments: AGENT "
        "tabular tabular Q-learning dqn dqn Q-learning linear linear Q-learning options: -h, "
        "--help show this help message and exit --resume RUN_DIR continue an interrupted run "
        "in its folder, exactly where it stopped; with a larger --steps (dqn) or --episodes "
        "(tabular), train a stopped or finished run on to that budget --log-every LOG_EVERY "
        "episodes between progress lines [default: 100 for tabular, 20 for dqn] --save-every "
        "SECONDS seconds of training between periodic checkpoints, which --resume continues "
        f"from after a crash [default: 60] {THREADS}"
    )


@pytest.mark.parametrize(
    "agent, budget, log_every", [("tabular", "episodes", 100), ("dqn", "steps", 20)]
)
def test_each_agents_train_names_its_own_budget_and_progress_default(
    agent, budget, log_every, capsys
):
    out = help_of("train", agent, capsys=capsys)
    # the config class's docstring, without its ``markup``, is the description
    doc = words(commands.AGENTS[agent].config.__doc__.replace("``", ""))
    assert "[--overwrite] [--resume RUN_DIR] [--log-every LOG_EVERY]" in out
    assert doc in out and "``" not in out
    for line in (
        "--config CONFIG JSON file of settings (flags win over it)",
        "--out OUT run folder (default: a new folder under runs/)",
        "--overwrite let --out replace a run",
        f"--resume RUN_DIR continue a stopped run, or extend a finished one with a larger "
        f"--{budget}; only --{budget}, --save-every, --log-every and --threads may change",
        f"--log-every LOG_EVERY episodes between progress lines [default: {log_every}]",
        THREADS,
    ):
        assert line in out, line


def test_sweep_says_its_seeds_grid_jobs_and_window(capsys):
    out = help_of("sweep", capsys=capsys)
    assert (
        "Run every setting of --grid on every seed of --seeds, --jobs at a time; each cell is "
        "a run folder under --out. Give the same command again to continue a stopped sweep. "
        "Writes summary.csv, summary.md and curves.png in --out. positional arguments: AGENT "
        "tabular sweep tabular dqn sweep dqn linear sweep linear"
    ) in out
    out = help_of("sweep", "dqn", capsys=capsys)
    for line in (
        "Other flags are fixed settings of every cell (as for train dqn).",
        "--seeds SEEDS seeds, e.g. 0-4 or 0,3,7 [default: 0-2]",
        "--grid [NAME=V1,V2 ...] settings to vary, e.g. lr=1e-3,2.3e-3 n_step=1,20 (lists in "
        "brackets: hidden=[64],[64,64])",
        "--jobs JOBS runs at a time [default: the number of cores]",
        "--out OUT sweep folder [default: runs/sweep-dqn-ENV]",
        "--save-every SECONDS as for train",
        "--window WINDOW moving mean in curves.png [default: 20]",
        "--print-commands print each unfinished cell's command",
        THREADS,
    ):
        assert line in out, line
    assert "--seed " not in out  # --seeds instead


# -- the defaults the help promises -------------------------------------------------------------
def test_each_command_parses_to_the_defaults_its_help_promises():
    args = parsed("evaluate", "r")
    assert (args.run, args.episodes, args.seed, args.threads, args.best) == (
        "r",
        100,
        None,
        None,
        False,
    )
    args = parsed("play", "r")
    assert (args.episodes, args.seed, args.gif, args.max_frames, args.best) == (
        1,
        0,
        None,
        None,
        False,
    )
    args = parsed("plot", "a", "b", "--out", "c.png")
    assert (args.runs, args.out, args.window) == (["a", "b"], "c.png", 100)
    args = parsed("sweep", "tabular")
    assert (args.seeds, args.grid, args.jobs, args.out, args.save_every) == (
        "0-2",
        [],
        None,
        None,
        None,
    )
    assert (args.window, args.print_commands, args.threads) == (20, False, None)
    args = parsed("train")
    assert (args.agent, args.resume, args.log_every, args.save_every, args.threads) == (
        None,
        None,
        None,
        60.0,
        None,
    )
    args = parsed("train", "tabular")
    assert (args.config, args.out, args.overwrite, args.resume) == (None, None, False, None)
    assert (args.log_every, args.save_every, args.threads) == (None, 60.0, None)


def test_a_run_flag_given_before_the_agent_is_kept_and_after_it_wins():
    args = parsed("train", "--log-every", "3", "--save-every", "2.5", "--threads", "2", "dqn")
    assert (args.log_every, args.save_every, args.threads) == (3, 2.5, 2)
    args = parsed("train", "--log-every", "3", "dqn", "--log-every", "4", "--threads", "5")
    assert (args.log_every, args.threads) == (4, 5)
    with pytest.raises(SystemExit):
        parsed("sweep")  # an agent is needed


def test_flags_are_never_abbreviated_and_errors_are_one_line_naming_the_help(capsys):
    with pytest.raises(SystemExit) as exit:
        commands.main(["evaluate", "r", "--episode", "3"])
    assert exit.value.code == 2
    err = capsys.readouterr().err
    assert err == (
        "qlearn: error: unrecognized arguments: --episode 3; did you mean --episodes? "
        "(see: python -m qlearn evaluate --help)\n"
    )


# -- what each command hands on -----------------------------------------------------------------
def test_evaluate_prints_the_agent_env_seed_and_mean_std_min_max_of_the_returns(
    monkeypatch, capsys
):
    evaluate = Calls((np.array([1.0, 2.0, 6.0]), {"agent": "tabular", "env": "E-v0"}, 13))
    monkeypatch.setattr(saved_run, "evaluate_run", evaluate)
    assert commands.main(["evaluate", "r", "--episodes", "3", "--seed", "13", "--best"]) == 0
    assert evaluate.calls == [(("r", 3, 13, True), {})]
    # mean 3, std sqrt((4 + 1 + 9) / 3) = 2.1602, by hand
    assert capsys.readouterr().out == (
        "tabular on E-v0: 3 greedy episodes from seed 13\n"
        "mean 3.00  std 2.16  min 1.00  max 6.00\n"
    )


def test_play_plot_and_sweep_hand_their_flags_to_the_module_that_does_the_work(monkeypatch):
    for module, name in ((play, "play"), (compare, "main"), (sweep, "main")):
        monkeypatch.setattr(module, name, Calls(7))
    argv = ["play", "r", "--episodes", "2", "--seed", "4", "--gif", "a.gif"]
    assert commands.main([*argv, "--max-frames", "9", "--best"]) == 7
    assert play.play.calls == [(("r", 2, 4, "a.gif", 9, True), {})]
    assert commands.main(["plot", "a", "b", "--out", "c.png", "--window", "5"]) == 7
    assert compare.main.calls == [((["a", "b"], "c.png", 5), {})]
    argv = ["sweep", "tabular", "--seeds", "0,3", "--grid", "alpha=0.1,0.2", "--jobs", "2"]
    argv += ["--out", "o", "--save-every", "9", "--window", "4", "--threads", "3"]
    assert commands.main([*argv, "--print-commands", "--gamma", "0.5"]) == 7
    ((args, options),) = sweep.main.calls
    assert args == ("tabular", {"gamma": 0.5}, ["alpha=0.1,0.2"], "0,3", True)
    assert options == {"out": "o", "jobs": 2, "save_every": 9.0, "window": 4, "threads": 3}


def test_train_hands_the_agent_its_settings_folder_and_clocks(monkeypatch, tmp_path):
    start = Calls(0)
    monkeypatch.setattr(experiment, "start", start)
    argv = ["train", "tabular", "--episodes", "7", "--out", "o", "--overwrite", "--log-every"]
    assert commands.main([*argv, "1", "--save-every", "0.5", "--gamma", "0.5"]) == 0
    ((args, kwargs),) = start.calls
    agent, config, out, overwrite, log_every, save_every = args
    assert (agent, config.episodes, config.gamma, config.alpha) == ("tabular", 7, 0.5, "0.5")
    assert (out, overwrite, log_every, save_every) == ("o", True, 1, 0.5)
    assert kwargs["watch"]["snapshot_every"] is None  # the agent's own flags, for its watchers
    (tmp_path / "c.json").write_text('{"episodes": 9, "gamma": 0.25}')
    start.calls.clear()
    assert (
        commands.main(["train", "tabular", "--config", tmp_path / "c.json", "--gamma", "0.75"])
        == 0
    )
    ((args, _),) = start.calls
    assert (args[1].episodes, args[1].gamma, args[2:]) == (9, 0.75, (None, False, None, 60.0))


@pytest.mark.parametrize(
    "flags, bad",
    [
        (["--log-every", "0"], "--log-every 0 must be a positive integer"),
        (["--save-every", "0"], "--save-every 0.0 must be a positive number of seconds"),
        (["--save-every", "-1"], "--save-every -1.0 must be a positive number of seconds"),
        (["--save-every", "inf"], "--save-every inf must be a positive number of seconds"),
        (["--save-every", "nan"], "--save-every nan must be a positive number of seconds"),
    ],
)
def test_a_clock_that_is_not_positive_is_refused_before_any_work(flags, bad, monkeypatch, capsys):
    monkeypatch.setattr(experiment, "start", Calls(0))
    monkeypatch.setattr(experiment, "resume", Calls(0))
    for argv in (["train", "tabular", *flags], ["train", "--resume", "r", *flags]):
        assert commands.main(argv) == 2
        assert capsys.readouterr().err == f"qlearn: error: {bad}\n"
    assert experiment.start.calls == experiment.resume.calls == []


def test_the_smallest_clocks_are_taken(monkeypatch):
    monkeypatch.setattr(experiment, "start", Calls(0))
    assert commands.main(["train", "dqn", "--log-every", "1", "--save-every", "1e-9"]) == 0
    assert experiment.start.calls[0][0][4:] == (1, 1e-9)


def test_resume_hands_on_the_folder_clocks_agent_and_the_flags_given(monkeypatch, tmp_path):
    resume = Calls(0)
    monkeypatch.setattr(experiment, "resume", resume)
    assert commands.main(["train", "--resume", "r"]) == 0
    assert resume.calls[0][0] == ("r", None, 60.0, None, {})
    resume.calls.clear()
    (tmp_path / "config.json").write_text('{"agent": "dqn"}')  # the folder names its agent
    argv = ["train", "--resume", tmp_path, "--steps", "9", "--log-every", "2", "--save-every"]
    assert commands.main([*argv, "3"]) == 0
    ((args, kwargs),) = resume.calls
    assert args == (str(tmp_path), 2, 3.0, "dqn", {"steps": 9})
    assert kwargs["watch"]["resume"] == str(tmp_path)


@pytest.mark.parametrize("flag", [["--config", "c.json"], ["--out", "o"], ["--overwrite"]])
def test_resume_refuses_a_flag_that_would_start_another_run(flag, monkeypatch, capsys):
    monkeypatch.setattr(experiment, "resume", Calls(0))
    assert commands.main(["train", "dqn", "--resume", "r", *flag]) == 2
    assert capsys.readouterr().err == (
        "qlearn: error: --resume r continues the run in its own folder with its own settings; "
        f"{flag[0]} does not go with it\n"
    )
    assert experiment.resume.calls == []


# -- train --resume RUN: the agent its folder names --------------------------------------------
@pytest.fixture
def folders(tmp_path):
    named = (
        ("dqn", '{"agent": "dqn"}'),
        ("a=b", '{"agent": "linear"}'),
        ("odd", '{"agent": "ppo"}'),
    )
    for name, text in (*named, ("bad", "{")):
        (tmp_path / name).mkdir()
        (tmp_path / name / "config.json").write_text(text)
    (tmp_path / "none").mkdir()
    return tmp_path


def test_train_resume_gets_the_agent_its_folders_config_names(folders):
    d = str(folders / "dqn")
    resumed = commands._with_resumed_agent
    assert resumed(["train", "--resume", d]) == ["train", "dqn", "--resume", d]  # last word
    e = str(folders / "a=b")  # after --resume=, the rest of the word is the folder
    assert resumed(["train", f"--resume={e}"]) == ["train", "linear", f"--resume={e}"]
    assert resumed(["train", "--resume", d, "--steps", "9"]) == [
        "train",
        "dqn",
        "--resume",
        d,
        "--steps",
        "9",
    ]
    assert resumed(["train", "--threads", "2", f"--resume={d}"]) == [
        "train",
        "dqn",
        "--threads",
        "2",
        f"--resume={d}",
    ]
    for unchanged in (
        ["train", "tabular", "--resume", d],  # an agent already named
        ["evaluate", "--resume", d],
        ["train", "--resume"],  # no folder after it: argparse says so
        ["train", "--resume", str(folders / "odd")],  # not an agent: resume says why
        ["train", "--resume", str(folders / "bad")],  # not JSON
        ["train", "--resume", str(folders / "none")],  # no config.json
        ["train", "--out", d],
        ["train"],
    ):
        assert resumed(list(unchanged)) == unchanged, unchanged


# -- main: one line and an exit code ------------------------------------------------------------
@pytest.mark.parametrize(
    "error, code, line",
    [
        (ValueError("bad value"), 2, "qlearn: error: bad value"),
        (
            OSError(28, "No space left on device", "r/checkpoint.npz"),
            1,
            "qlearn: error: r/checkpoint.npz: No space left on device (files already saved "
            "are untouched)",
        ),
        (
            OSError("no words of its own"),
            1,
            "qlearn: error: no words of its own (files already saved are untouched)",
        ),
        (KeyboardInterrupt(), 130, "qlearn: interrupted"),
    ],
)
def test_an_error_is_one_line_on_stderr_and_its_exit_code(error, code, line, monkeypatch, capsys):
    monkeypatch.setattr(saved_run, "evaluate_run", Calls(error))
    assert commands.main(["evaluate", "r"]) == code
    captured = capsys.readouterr()
    assert (captured.out, captured.err) == ("", line + "\n")


def test_a_closed_pipe_is_exit_141_with_stdout_pointed_at_devnull(monkeypatch, capsys):
    monkeypatch.setattr(saved_run, "evaluate_run", Calls(BrokenPipeError()))
    opened, duped = [], []
    monkeypatch.setattr(os, "open", lambda path, flags: opened.append((path, flags)) or 99)
    monkeypatch.setattr(os, "dup2", lambda a, b: duped.append((a, b)))
    monkeypatch.setattr(sys, "stdout", type("Out", (), {"fileno": lambda self: 1})())
    assert commands.main(["evaluate", "r"]) == 141
    assert opened == [(os.devnull, os.O_WRONLY)] and duped == [(99, 1)]
    assert capsys.readouterr().err == ""


def test_main_reads_sys_argv_takes_any_words_and_sets_the_threads_and_stdout_afresh(
    monkeypatch, tmp_path
):
    threads, forgot = Calls(None), Calls(None)
    monkeypatch.setattr(commands, "limit_blas_threads", threads)
    monkeypatch.setattr(terminal, "forget_closed_stdout", forgot)
    monkeypatch.setattr(
        saved_run, "evaluate_run", Calls((np.ones(1), {"agent": "a", "env": "e"}, 0))
    )
    monkeypatch.setattr(sys, "argv", ["qlearn", "evaluate", "r", "--threads", "3"])
    assert commands.main() == 0
    assert commands.main(["evaluate", tmp_path, "--episodes", 2]) == 0  # not only strings
    assert threads.calls == [((3,), {}), ((None,), {})] and len(forgot.calls) == 2
    monkeypatch.setattr(commands, "limit_blas_threads", Calls(ValueError("--threads 0 must be")))
    assert commands.main(["evaluate", "r"]) == 2  # the threads' refusal is one line too


def test_train_without_an_agent_names_every_agent_it_could_train(capsys):
    assert commands.main(["train"]) == 2
    assert capsys.readouterr().err == (
        "qlearn: error: train needs an agent (tabular, dqn, linear), or --resume RUN_DIR\n"
    )


def test_no_command_is_one_line_naming_what_is_missing(capsys):
    with pytest.raises(SystemExit) as exit:
        commands.main([])
    assert exit.value.code == 2
    assert capsys.readouterr().err == (
        "qlearn: error: the following arguments are required: COMMAND "
        "(see: python -m qlearn --help)\n"
    )


def test_the_top_level_description_is_printed_as_written_on_a_narrow_terminal(monkeypatch, capsys):
    monkeypatch.setenv("COLUMNS", "60")  # narrower than the line: it is not rewrapped
    with pytest.raises(SystemExit):
        commands.main(["-h"])
    lines = capsys.readouterr().out.splitlines()
    assert lines[2] == (
        "python -m qlearn: train, evaluate, plot, play, sweep, check and grade from the shell."
    )


def test_resume_before_the_agent_is_still_a_resume_of_that_agent(monkeypatch):
    monkeypatch.setattr(experiment, "start", Calls(0))
    monkeypatch.setattr(experiment, "resume", Calls(0))
    assert commands.main(["train", "--resume", "r", "dqn", "--steps", "9"]) == 0
    assert experiment.start.calls == []
    assert experiment.resume.calls[0][0] == ("r", None, 60.0, "dqn", {"steps": 9})


def test_train_without_an_agent_refuses_an_unknown_flag_naming_trains_help(capsys):
    with pytest.raises(SystemExit) as exit:
        commands.main(["train", "--resume", "r", "--zzz"])
    assert exit.value.code == 2
    assert capsys.readouterr().err == (
        "qlearn: error: unrecognized arguments: --zzz (see: python -m qlearn train --help)\n"
    )


@pytest.mark.parametrize(
    "argv, command",
    [
        (["evaluate", "r"], "evaluate"),
        (["play", "r"], "play"),
        (["plot", "a", "--out", "c.png"], "plot"),
        (["sweep", "dqn"], "sweep dqn"),
        (["train", "tabular"], "train tabular"),
    ],
)
def test_each_commands_unknown_flag_names_that_commands_help(argv, command, capsys):
    with pytest.raises(SystemExit) as exit:
        commands.main([*argv, "--zzz"])
    assert exit.value.code == 2
    assert capsys.readouterr().err.endswith(f" (see: python -m qlearn {command} --help)\n")


def test_evaluates_episodes_and_seed_are_numbers_not_the_words_typed():
    args = parsed("evaluate", "runs/x", "--episodes", "5", "--seed", "-3")
    assert (args.episodes, args.seed) == (5, -3)
    assert type(args.episodes) is int and type(args.seed) is int


def test_the_commands_load_no_plotting_until_one_draws():
    # `check`, `evaluate` and `--help` draw nothing, so they start without loading
    # matplotlib: the functions that draw import it, not the command line's modules
    code = "import sys, qlearn.cli.commands; print([m for m in sys.modules if 'matplotlib' in m])"
    loaded = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=command_line.ENV
    )
    assert (loaded.returncode, loaded.stdout) == (0, "[]\n"), loaded.stderr
