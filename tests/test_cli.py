"""python -m qlearn: commands, run folders, bad input (exit 2, one line, nothing lost)."""

import functools
import json
import re
import signal
import subprocess
import sys

import command_line
import numpy as np
import pytest
from command_line import ENV

from qlearn.cli import saved_run
from qlearn.harness.checkpoint import CheckpointError, load, save

TINY_DQN = [
    "--steps",
    "1500",
    "--learning-starts",
    "200",
    "--hidden",
    "16",
    "--eval-episodes",
    "3",
]


qlearn = functools.partial(command_line.run_here, check=True)


def assert_refused(result, *fragments):
    assert result.returncode == 2, (result.returncode, result.stdout, result.stderr)
    assert "Traceback" not in result.stderr, result.stderr
    for fragment in fragments:
        assert fragment in result.stderr, (fragment, result.stderr)


@pytest.fixture(scope="module")
def tabular_run(tmp_path_factory):
    # the first command a learner types, in a real `python -m qlearn` process; the other
    # commands of this file run in the test's own process (tests/command_line.py)
    cwd = tmp_path_factory.mktemp("tab")
    out = command_line.qlearn(
        "train", "tabular", "--episodes", "50", "--out", "run", cwd=cwd, check=True
    ).stdout
    (cwd / "train_stdout.txt").write_text(out)
    return cwd, cwd / "run"


@pytest.fixture(scope="module")
def dqn_run(tmp_path_factory):
    cwd = tmp_path_factory.mktemp("dqn")
    out = qlearn("train", "dqn", *TINY_DQN, "--out", "run", cwd=cwd).stdout
    (cwd / "train_stdout.txt").write_text(out)
    return cwd, cwd / "run"


def printed_numbers(line, *words):
    """The number after each of ``words`` in a printed line."""
    return [float(re.search(rf"{w}\s+(-?[\d.]+)", line).group(1)) for w in words]


def test_train_writes_the_run_folder_and_prints_what_it_saved(tabular_run, dqn_run):
    for cwd, run in (tabular_run, dqn_run):
        out = (cwd / "train_stdout.txt").read_text()
        assert {p.name for p in run.iterdir()} >= {
            "config.json",
            "metrics.json",
            "returns.csv",
            "learning_curve.png",
            "checkpoint.npz",
        }
        metrics = json.loads((run / "metrics.json").read_text())
        config = json.loads((run / "config.json").read_text())
        # the line printed at the end is the number in metrics.json ...
        line = next(x for x in out.splitlines() if x.startswith("greedy evaluation"))
        optimum = metrics.get("eval_optimal_mean_return")  # envs with a model
        assert line == (
            f"greedy evaluation over {config['eval_episodes']} episodes: "
            f"{metrics['eval_mean_return']:.2f} +- "
            f"{metrics['eval_std_return']:.2f}"
            + (
                ""
                if optimum is None
                else f"; optimal {optimum:.2f} (value iteration's policy)"  # deterministic
            )
        ), (line, metrics)
        # RobotArm has a model: its optimum is value iteration's, -32.387 worked in
        # tests/test_plots.py
        assert config["agent"] == "dqn" or optimum == pytest.approx(-32.387, abs=1e-3)
        # ... which is what the saved agent scores on the seeds the run says it used
        returns, _, seed = saved_run.evaluate_run(run, config["eval_episodes"])
        assert seed == config["seed"] + 10_000 and metrics["eval_episodes"] == len(returns)
        assert metrics["eval_mean_return"] == pytest.approx(returns.mean(), abs=1e-12)
        assert metrics["eval_std_return"] == pytest.approx(returns.std(), abs=1e-12)
        # and the history adds up
        rows = [r.split(",") for r in (run / "returns.csv").read_text().splitlines()]
        assert rows[0] == ["episode", "return", "length"]
        assert [int(r[0]) for r in rows[1:]] == list(range(1, metrics["episodes"] + 1))
        steps_in_rows = sum(int(r[2]) for r in rows[1:])
        if config["agent"] == "tabular":  # 50 whole episodes
            assert metrics["episodes"] == 50 and metrics["env_steps"] == steps_in_rows
        else:  # 1500 steps; the last episode unfinished
            assert metrics["env_steps"] == 1500 and steps_in_rows <= 1500
        # the last lines: what the score is to be read against (issue 24)
        if config["agent"] == "tabular":  # RobotArm: no threshold; its optimum is above
            assert out.splitlines()[-1].startswith(
                "this run trained 50 episodes; the qlearn/RobotArm-v0 recipe trains 500 and "
                "scored -32.387"
            ), out
        else:
            assert out.splitlines()[-2:] == [
                "solved: 475 (gymnasium's reward_threshold for CartPole-v1); the most "
                "possible: 500",
                "this run trained 1500 env steps; the CartPole-v1 recipe trains 150000 and "
                "scored a median of 500.0 over seeds 100-119 (worst 408.5; best.npz's 496.0); "
                "on unseen seeds 700-719 an IQM of 500.0 [500.0, 500.0] (95% CI; 20 of 20 at "
                "475 or more, best.npz's too) "
                "(python -m qlearn train dqn --env CartPole-v1)",
            ], out
            assert "/1500 |" in out  # progress shows the budget


def test_without_out_a_new_folder_under_runs_each_time(tmp_path):
    for _ in range(2):
        qlearn("train", "tabular", "--episodes", "3", "--eval-episodes", "1", cwd=tmp_path)
    assert len(list((tmp_path / "runs").iterdir())) == 2


def test_config_file_repeats_a_run_and_flags_win(tabular_run):
    cwd, run = tabular_run
    qlearn("train", "tabular", "--config", run / "config.json", "--out", "again", cwd=cwd)
    assert (cwd / "again" / "returns.csv").read_text() == (run / "returns.csv").read_text()
    qlearn(
        "train",
        "tabular",
        "--config",
        run / "config.json",
        "--episodes",
        "7",
        "--out",
        "shorter",
        cwd=cwd,
    )
    assert json.loads((cwd / "shorter" / "config.json").read_text())["episodes"] == 7


def test_evaluate_prints_the_saved_agents_mean_std_min_max(tabular_run, dqn_run):
    for cwd, run in (tabular_run, dqn_run):
        out = qlearn("evaluate", run, "--episodes", "3", "--seed", "1", cwd=cwd).stdout
        first, numbers = out.splitlines()[:2]
        assert first.endswith(": 3 greedy episodes from seed 1"), first
        returns, _, _ = saved_run.evaluate_run(run, 3, seed=1)
        expected = [returns.mean(), returns.std(), returns.min(), returns.max()]
        np.testing.assert_allclose(
            printed_numbers(numbers, "mean", "std", "min", "max"), expected, atol=0.005
        )
    # With the run's own seed and episode count, evaluate repeats the training run's number.
    cwd, run = dqn_run
    out = qlearn("evaluate", run / "checkpoint.npz", "--episodes", "3", cwd=cwd).stdout
    (mean,) = printed_numbers(out.splitlines()[1], "mean")
    metrics = json.loads((run / "metrics.json").read_text())
    assert mean == pytest.approx(metrics["eval_mean_return"], abs=0.005), (mean, metrics)


def test_plot_writes_a_figure_and_play_records_and_replays_the_greedy_episodes(
    tabular_run, dqn_run, tmp_path
):
    from matplotlib.image import imread
    from PIL import Image

    from qlearn.rollout import rollout

    qlearn("plot", tabular_run[1], dqn_run[1], "--out", tmp_path / "curves.png", cwd=tmp_path)
    height, width, _ = imread(tmp_path / "curves.png").shape  # the curves' content: test_plots
    assert height > 200 and width > 300, (height, width)
    for run, gif in ((dqn_run[1], "cartpole.gif"), (tabular_run[1], "arm.gif")):
        qlearn("play", run, "--gif", tmp_path / gif, "--max-frames", "5", cwd=tmp_path)
        with Image.open(tmp_path / gif) as image:
            assert image.format == "GIF" and image.n_frames == 5, (gif, image.n_frames)
    # The returns play prints are those of the saved greedy policy, from reset seeds 0 and 1.
    out = qlearn("play", tabular_run[1], "--episodes", "2", cwd=tmp_path).stdout
    printed = [float(x) for x in re.findall(r"episode \d+: return (-?[\d.]+)", out)]
    policy, env, _, _ = saved_run.load_agent(tabular_run[1])
    expected = [rollout(policy, env, seed=seed)[0] for seed in (0, 1)]
    np.testing.assert_allclose(printed, expected, atol=0.005)


def test_a_reader_that_stops_reading_ends_play_quietly(tabular_run):
    # python -m qlearn play RUN --episodes 50000 | head -1: no "Broken pipe" error, and the
    # shell's code for a closed pipe (128 + SIGPIPE), as head's other writers give.
    cwd, run = tabular_run
    command = [sys.executable, "-m", "qlearn", "play", str(run), "--episodes", "50000"]
    with subprocess.Popen(
        command, cwd=cwd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    ) as proc:
        assert proc.stdout.readline().startswith(b"episode 1: return ")
        proc.stdout.close()
        err = proc.stderr.read().decode()
        assert proc.wait(timeout=60) == 141 and err == "", err


def test_out_refuses_an_existing_run_unless_overwrite(tabular_run):
    cwd, run = tabular_run
    before = (run / "checkpoint.npz").read_bytes()
    assert_refused(
        qlearn("train", "tabular", "--out", run, cwd=cwd, check=False),
        "already holds a run",
        "--overwrite",
    )
    assert (run / "checkpoint.npz").read_bytes() == before
    qlearn("train", "tabular", "--episodes", "5", "--out", cwd / "copy", cwd=cwd)
    qlearn("train", "tabular", "--episodes", "6", "--out", cwd / "copy", "--overwrite", cwd=cwd)
    assert json.loads((cwd / "copy" / "metrics.json").read_text())["episodes"] == 6


@pytest.mark.parametrize(
    "args, fragments",
    [
        (["train", "tabular", "--env", "NoSuchEnv-v0"], ["unknown env id 'NoSuchEnv-v0'"]),
        (["train", "ppo"], ["invalid choice: 'ppo'"]),
        (["train", "dqn", "--env", "MountainCarContinuous-v0"], ["Discrete action space"]),
        (["train", "dqn", "--steps", "0"], ["steps=0 must be a positive integer"]),
        (["train", "dqn", "--steps", "-3"], ["steps=-3"]),
        (["train", "tabular", "--episodes", "0"], ["episodes=0 must be a positive integer"]),
        (["train", "tabular", "--gamma", "1.5"], ["gamma=1.5 must be in [0, 1]"]),
        (["train", "dqn", "--gamma", "-0.1"], ["gamma=-0.1 must be in [0, 1]"]),
        (["train", "tabular", "--alpha", "0"], ["alpha=0"]),
        (["train", "dqn", "--lr=-1e-3"], ["lr=-0.001 gives -0.001", "(0, inf]"]),
        (["train", "tabular", "--epsilon", "1.5"], ["epsilon=1.5"]),
        (
            ["train", "dqn", "--epsilon", "linear(1.0, -0.1, 100)"],
            ["epsilon=linear(1.0, -0.1, 100)"],
        ),
        (
            ["train", "tabular", "--env", "CartPole-v1", "--bins", "1,6,3"],
            ["bins=[1, 6, 3] has 3 entries; the observation has 4"],
        ),
        (["train", "tabular", "--env", "CartPole-v1", "--bins", "[]"], ["DiscretizeObservation"]),
        (["train", "tabular", "--config", "missing.json"], ["--config missing.json"]),
        (["evaluate", "no_such_run"], ["no checkpoint at no_such_run"]),
        (["train", "linear", "--features", "fourier", "--order", "-1"], ["order=-1"]),
    ],
)
def test_bad_input_is_one_clear_line_and_exit_2(args, fragments, tmp_path):
    result = qlearn(*args, cwd=tmp_path, check=False)
    assert_refused(result, *fragments)
    assert not (tmp_path / "runs").exists(), "a refused run must not leave a folder behind"


def test_checkpoint_refusals(tmp_path, dqn_run):
    good = dqn_run[1] / "checkpoint.npz"
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:200])
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file at all" * 10)
    pickled = tmp_path / "pickled.npz"
    np.savez(
        pickled,
        # a header that passes (read first), then a member that is a pickle
        __header__=np.array(json.dumps({"format_version": 3, "agent": "dqn", "config": {}})),
        evil=np.array([{"a": 1}], dtype=object),
    )
    newer = tmp_path / "newer.npz"
    np.savez(newer, __header__=np.array(json.dumps({"format_version": 99, "agent": "dqn"})))
    for path, fragment in (
        (truncated, "truncated or corrupted"),
        (garbage, "truncated or corrupted"),
        (pickled, "pickled Python objects"),
        (newer, "format version 99"),
    ):
        with pytest.raises(CheckpointError, match=fragment):
            load(path)
        assert_refused(qlearn("evaluate", path, cwd=tmp_path, check=False), fragment)
    with pytest.raises(CheckpointError, match="agent='dqn', not agent='tabular'"):
        load(good, agent="tabular")
    with pytest.raises(CheckpointError, match="env='CartPole-v1', not env='Acrobot-v1'"):
        load(good, env="Acrobot-v1")


def test_checkpoint_from_another_env_is_refused(tmp_path):
    arrays = {"q": np.zeros((10, 10, 4)), "visits": np.zeros((10, 10, 4), np.int64)}
    config = {
        "env": "qlearn/RobotArm-v0",
        "env_kwargs": {"width": 3, "height": 3, "target": [2, 2]},
    }
    save(
        tmp_path / "checkpoint.npz",
        arrays,
        agent="tabular",
        env="qlearn/RobotArm-v0",
        config=config,
    )
    assert_refused(
        qlearn("evaluate", tmp_path, cwd=tmp_path, check=False),
        "array 'q' has shape (10, 10, 4)",
        "its config needs shape (3, 3, 4)",
    )


def test_divergence_stops_with_the_step_and_the_likely_cause(tmp_path):
    result = qlearn(
        "train",
        "dqn",
        "--steps",
        "3000",
        "--learning-starts",
        "100",
        "--lr",
        "1e10",
        "--grad-clip",
        "0",
        "--loss",
        "mse",
        "--hidden",
        "16",
        "--out",
        "run",
        cwd=tmp_path,
        check=False,
    )
    assert_refused(result, "at env step", "learning rate", "gradient clipping is off")
    assert (tmp_path / "run" / "checkpoint.npz").exists()
    assert "diverged" in json.loads((tmp_path / "run" / "metrics.json").read_text())


def interrupt_and_resume(algo_args, tmp_path):
    """Run once uninterrupted; run again, Ctrl-C it once it prints progress, resume it."""
    qlearn("train", *algo_args, "--out", "full", cwd=tmp_path)
    proc = subprocess.Popen(
        [sys.executable, "-m", "qlearn", "train", *algo_args, "--out", "cut", "--log-every", "1"],
        cwd=tmp_path,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    for line in proc.stdout:  # wait for a few episodes, then Ctrl-C
        if line.startswith("episode") and int(line.split()[1].split("/")[0]) >= 5:
            proc.send_signal(signal.SIGINT)
            break
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (out, err)
    assert "python -m qlearn train --resume" in out
    assert json.loads((tmp_path / "cut" / "metrics.json").read_text())["interrupted"]
    qlearn("train", "--resume", tmp_path / "cut", cwd=tmp_path)
    full, _ = load(tmp_path / "full" / "checkpoint.npz")
    resumed, _ = load(tmp_path / "cut" / "checkpoint.npz")
    assert sorted(full) == sorted(resumed)
    for name in full:
        np.testing.assert_array_equal(resumed[name], full[name], err_msg=name)
    assert (tmp_path / "cut" / "returns.csv").read_text() == (
        tmp_path / "full" / "returns.csv"
    ).read_text()
    m_full, m_cut = (
        json.loads((tmp_path / d / "metrics.json").read_text()) for d in ("full", "cut")
    )
    assert {k: v for k, v in m_full.items() if k != "wall_seconds"} == {
        k: v for k, v in m_cut.items() if k != "wall_seconds"
    }


@pytest.mark.slow
def test_interrupted_tabular_run_resumes_bit_for_bit(tmp_path):
    # The Ctrl-C path end to end on tabular CartPole (600 episodes, the slowest CLI test):
    # tests/test_cli_robustness.py runs the same path (signal, exit 130, the printed
    # command, --resume, every array equal) on every run of the suite; exact resume at
    # chosen steps (mid-episode, n-step pending, PER) is pinned in tests/test_run.py.
    interrupt_and_resume(["tabular", "--env", "CartPole-v1", "--episodes", "600"], tmp_path)


@pytest.mark.slow
def test_interrupted_dqn_run_resumes_bit_for_bit(tmp_path):
    interrupt_and_resume(
        [
            "dqn",
            "--steps",
            "8000",
            "--learning-starts",
            "300",
            "--hidden",
            "16",
            "--prioritized",
            "--eval-episodes",
            "3",
        ],
        tmp_path,
    )


def test_dqn_cli_on_another_env(tmp_path):
    qlearn(
        "train",
        "dqn",
        "--env",
        "Acrobot-v1",
        "--steps",
        "400",
        "--learning-starts",
        "100",
        "--hidden",
        "8",
        "--eval-episodes",
        "1",
        "--out",
        "acro",
        cwd=tmp_path,
    )
    assert json.loads((tmp_path / "acro" / "metrics.json").read_text())["env_steps"] == 400


# ---- check, plot and play ------------------------------------------------------------------


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["plot", "{tab}", "--window", "-1", "--out", "c.png"], "--window -1 must be a positive"),
        (["plot", "{tab}", "--out", "/etc/passwd/x.png"], "/etc/passwd is a file, not a folder"),
        (["plot", "{tab}", "--out", "c.jpg"], "--out c.jpg must end in .png"),
        (["play", "{tab}", "--max-frames", "0", "--gif", "a.gif"], "--max-frames 0 must be a"),
        (["play", "{tab}", "--gif", "/etc/passwd/x.gif"], "/etc/passwd is a file, not a folder"),
        (["play", "{tab}", "--gif", "a.png"], "--gif a.png must end in .gif"),
        (["play", "{tab}", "--seed", "-1"], "--seed -1 must be an integer >= 0"),
        (["check", "no_such"], "no exercise called 'no_such'"),
        (["check", "adam", "--file", "missing.py"], "--file missing.py: no such file"),
    ],
)
def test_bad_plot_play_check_input_is_one_line_exit_2_and_writes_nothing(
    args, fragment, tabular_run, tmp_path
):
    args = [a.format(tab=tabular_run[1]) for a in args]
    result = qlearn(*args, cwd=tmp_path, check=False)
    assert_refused(result, fragment)
    assert result.stderr.count("\n") == 1, result.stderr
    assert list(tmp_path.iterdir()) == [], "a refused command must not write anything"


def test_play_gif_holds_the_whole_episode_unless_capped_and_then_says_so(dqn_run, tmp_path):
    from PIL import Image

    out = qlearn("play", dqn_run[1], "--gif", "whole.gif", cwd=tmp_path).stdout
    steps = int(out.split("the whole episode, ")[1].split(" steps")[0])
    assert f"episode 1: return {steps:.2f}" in out  # CartPole: return = steps
    with Image.open(tmp_path / "whole.gif") as gif:
        assert gif.n_frames == steps
    # the first 20 steps are printed, as the help promises, the same as without --gif
    plain = qlearn("play", dqn_run[1], cwd=tmp_path).stdout
    step_lines = [line for line in out.splitlines() if line.startswith("  step ")]
    assert len(step_lines) == min(20, steps), out
    assert step_lines == [line for line in plain.splitlines() if line.startswith("  step ")]
    out = qlearn("play", dqn_run[1], "--gif", "cut.gif", "--max-frames", "5", cwd=tmp_path).stdout
    assert f"the first 5 of the episode's {steps} steps" in out and "--max-frames" in out, out
    with Image.open(tmp_path / "cut.gif") as gif:
        assert gif.n_frames == 5


def test_play_names_the_actions(tabular_run, tmp_path):
    out = qlearn("play", tabular_run[1], cwd=tmp_path).stdout
    assert any(f"({name})" in out for name in ("up", "right", "down", "left")), out


# -- linear on tile features (issue 25) ---------------------------------------------------------
def test_linear_trains_evaluates_and_plays_from_its_run_folder(tmp_path):
    qlearn(
        "train",
        "linear",
        "--env",
        "MountainCar-v0",
        "--episodes",
        "3",
        "--eval-episodes",
        "2",
        "--out",
        "run",
        cwd=tmp_path,
    )
    arrays, _ = load(tmp_path / "run" / "checkpoint.npz")
    assert arrays["w"].shape == (3, 648)
    out = qlearn("evaluate", "run", "--episodes", "2", cwd=tmp_path).stdout
    assert "linear on MountainCar-v0" in out
    assert "return" in qlearn("play", "run", cwd=tmp_path).stdout


def test_linear_on_fourier_features_trains_and_evaluates_from_its_run_folder(tmp_path):
    qlearn(
        *["train", "linear", "--features", "fourier", "--order", "3", "--alpha", "0.05"],
        *["--episodes", "3", "--eval-episodes", "2", "--out", "run"],
        cwd=tmp_path,
    )
    arrays, _ = load(tmp_path / "run" / "checkpoint.npz")
    assert arrays["w"].shape == (3, 16)  # 3 actions x (3 + 1)^2 coefficient vectors
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    assert config["features"] == "fourier" and config["order"] == 3
    out = qlearn("evaluate", "run", "--episodes", "2", cwd=tmp_path).stdout
    assert "linear on MountainCar-v0: 2 greedy episodes" in out and "mean -200.00" in out


@pytest.mark.slow
def test_interrupted_linear_run_with_n_step_pending_resumes_bit_for_bit(tmp_path):
    interrupt_and_resume(
        [
            "linear",
            "--env",
            "MountainCar-v0",
            "--episodes",
            "40",
            "--n-step",
            "4",
            "--epsilon",
            "0.05",
            "--eval-episodes",
            "3",
        ],
        tmp_path,
    )
