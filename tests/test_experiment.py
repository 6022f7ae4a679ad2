"""qlearn/cli/experiment.py: settings resolved in order, a stopped run folder resumed to exactly
the folder of the run never stopped, refusals, and agents loaded back from checkpoints."""

import contextlib
import dataclasses
import io
import json
import math
import re
import shutil
import types

import gymnasium
import numpy as np
import pytest

from qlearn import tabular
from qlearn.cli import agents, experiment, run_folder, saved_run
from qlearn.cli.agents import agent_kind
from qlearn.harness import checkpoint
from qlearn.harness.checkpoint import load, save
from qlearn.harness.config import to_dict


class StopAfter:
    """Stands in for Ctrl-C: ``stop()`` is True from the k-th poll (env step k) on."""

    k = None

    def __init__(self):
        self.polls = 0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def __call__(self):
        self.polls += 1
        return StopAfter.k is not None and self.polls >= StopAfter.k


@pytest.fixture
def stop_after(monkeypatch):
    monkeypatch.setattr(experiment, "StopOnSignal", StopAfter)

    def set_k(k):
        StopAfter.k = k

    yield set_k
    StopAfter.k = None


SETTINGS = {
    "tabular": {
        "env_kwargs": {"width": 4, "height": 3, "target": [3, 2], "start": None, "max_steps": 20},
        "episodes": 25,
        "eval_episodes": 5,
    },
    "dqn": {
        "steps": 400,
        "learning_starts": 100,
        "train_every": 25,
        "gradient_steps": 4,
        "batch_size": 16,
        "n_step": 5,
        "hidden": [16],
        "prioritized": True,
        "eval_episodes": 2,
    },
}


def folder_contents(run):
    arrays, header = load(run / "checkpoint.npz")
    metrics = json.loads((run / "metrics.json").read_text())
    metrics.pop("wall_seconds")
    header.pop("wall_seconds")  # the time it took, which a stop and a resume change
    return arrays, header, metrics, (run / "returns.csv").read_text()


@pytest.mark.parametrize("agent, cut", [("tabular", 97), ("dqn", 263)])
def test_a_stopped_run_resumed_ends_as_the_run_never_stopped(
    agent, cut, tmp_path, stop_after, capsys
):
    config = experiment.resolve_config(agent, flags=SETTINGS[agent])
    assert experiment.start(agent, config, tmp_path / "full") == 0
    stop_after(cut)
    assert experiment.start(agent, config, tmp_path / "cut") == 130
    arrays, header = load(tmp_path / "cut" / "checkpoint.npz")
    assert header["resume"]["env_steps"] == cut and len(arrays["episode_actions"]) > 0
    assert json.loads((tmp_path / "cut" / "metrics.json").read_text())["interrupted"] is True
    stop_after(None)
    assert experiment.resume(tmp_path / "cut") == 0
    assert f"train --resume {tmp_path / 'cut'}" in capsys.readouterr().out
    full, resumed = folder_contents(tmp_path / "full"), folder_contents(tmp_path / "cut")
    assert sorted(resumed[0]) == sorted(full[0])
    for name in full[0]:
        np.testing.assert_array_equal(resumed[0][name], full[0][name], err_msg=name)
    assert resumed[1] == full[1]
    assert resumed[2] == full[2] and resumed[3] == full[3]


def test_resume_refuses_a_finished_run_and_an_edited_config(tmp_path, stop_after):
    config = experiment.resolve_config("tabular", flags=SETTINGS["tabular"])
    experiment.start("tabular", config, tmp_path / "done")
    with pytest.raises(ValueError, match="that run finished"):
        experiment.resume(tmp_path / "done")
    stop_after(10)
    experiment.start("tabular", config, tmp_path / "cut")
    saved = json.loads((tmp_path / "cut" / "config.json").read_text())
    (tmp_path / "cut" / "config.json").write_text(json.dumps(saved | {"gamma": 0.5}))
    with pytest.raises(ValueError, match=r"disagrees with the checkpoint on \['gamma'\]"):
        experiment.resume(tmp_path / "cut")


def test_settings_come_from_the_recipe_then_the_file_then_the_flags():
    recipe = tabular.default_config("CartPole-v1")
    config = experiment.resolve_config(
        "tabular", {"env": "CartPole-v1", "episodes": 7, "gamma": 0.5}, {"gamma": 0.8}
    )
    assert (config.episodes, config.gamma) == (7, 0.8)
    assert (config.bins, config.alpha) == (recipe.bins, recipe.alpha)  # from the recipe
    assert experiment.resolve_config("dqn").steps == 150_000  # CartPole-v1's DQN recipe
    with pytest.raises(ValueError, match="env=3 must be a string"):
        experiment.resolve_config("tabular", {"env": 3})
    with pytest.raises(ValueError, match="unknown agent 'ppo'; valid: tabular, dqn"):
        experiment.resolve_config("ppo")


def test_a_loaded_agent_acts_and_values_as_the_trained_one(tmp_path):
    config = experiment.resolve_config("tabular", flags=SETTINGS["tabular"])
    experiment.start("tabular", config, tmp_path / "run")
    env = agent_kind("tabular").make_env(config)
    q = tabular.train(env, config).q
    policy, _, header, q_values = saved_run.load_agent(tmp_path / "run")
    assert header["config"] == to_dict(config)
    for x, y in np.ndindex(4, 3):
        obs = np.array([x, y])
        np.testing.assert_array_equal(q_values(obs), q[x, y])
        assert policy(obs) == int(np.argmax(q[x, y]))
    for name in ("config.json", "returns.csv"):  # a file of the folder, not the agent
        with pytest.raises(ValueError) as e:
            saved_run.load_agent(tmp_path / "run" / name)
        assert str(e.value) == (
            f"{tmp_path / 'run' / name} is one of its run's files; give the run folder "
            f"({tmp_path / 'run'}) or its checkpoint.npz"
        )
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    returns, _, seed = saved_run.evaluate_run(tmp_path / "run", 5)
    assert seed == config.seed + saved_run.EVAL_SEED_OFFSET
    assert metrics["eval_mean_return"] == pytest.approx(returns.mean(), abs=1e-12)


def test_a_stopped_double_q_learning_run_acts_on_the_mean_of_its_two_tables(tmp_path, stop_after):
    # Finished, the run's policy is greedy in (q1 + q2) / 2; stopped, its checkpoint keeps
    # q1 (as "q") and q2 apart so that it can resume. Loaded, it must act as the mean does.
    flags = SETTINGS["tabular"] | {"algorithm": "double_q_learning"}
    config = experiment.resolve_config("tabular", flags=flags)
    stop_after(150)
    assert experiment.start("tabular", config, tmp_path / "cut") == 130
    arrays, _ = load(tmp_path / "cut" / "checkpoint.npz")
    q1, q2 = arrays["q"], arrays["q2"]
    assert q2.shape == q1.shape and not np.array_equal(q1, q2)
    _, env, _, q_values = saved_run.load_agent(tmp_path / "cut")
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        np.testing.assert_array_equal(q_values(obs), ((q1 + q2) / 2)[tuple(obs)])
        obs, *_ = env.step(int(np.argmax(q_values(obs))))


def returns_by_hand(policy, env, episodes, seed):
    """Undiscounted returns of ``policy``, written out: the first reset seeded, the later
    ones continuing the env's stream."""
    returns = []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed if i == 0 else None)
        g, done = 0.0, False
        while not done:
            obs, r, terminated, truncated, _ = env.step(policy(obs))
            g, done = g + r, terminated or truncated
        returns.append(g)
    return np.array(returns)


def greedy_returns_by_hand(q, env, episodes, seed):
    """:func:`returns_by_hand` of first-argmax play on the table ``q`` (an integer
    observation or a grid cell)."""
    return returns_by_hand(
        lambda obs: int(np.argmax(q[tuple(np.atleast_1d(obs))])), env, episodes, seed
    )


def test_the_evaluation_reports_the_mean_and_standard_deviation_of_the_greedy_returns(
    tmp_path, capsys
):
    from qlearn.cli.commands import main
    from qlearn.envs import make

    config = experiment.resolve_config("tabular", flags=SETTINGS["tabular"])
    experiment.start("tabular", config, tmp_path / "run")
    q = tabular.train(agent_kind("tabular").make_env(config), config).q
    env = make(config.env, config.env_kwargs)
    seed = config.seed + saved_run.EVAL_SEED_OFFSET
    returns = greedy_returns_by_hand(q, env, config.eval_episodes, seed)
    std = np.std(returns)  # the population std (ddof 0), not the variance
    assert std > 0 and abs(std - std**2) > 0.01, "returns that cannot tell std from variance"
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["eval_mean_return"] == pytest.approx(np.mean(returns), abs=1e-12)
    assert metrics["eval_std_return"] == pytest.approx(std, abs=1e-12), (metrics, returns)
    capsys.readouterr()
    assert main(["evaluate", str(tmp_path / "run"), "--episodes", "7", "--seed", "3"]) == 0
    printed = capsys.readouterr().out.splitlines()[-1]
    again = greedy_returns_by_hand(q, env, 7, 3)
    assert printed == (
        f"mean {np.mean(again):.2f}  std {np.std(again):.2f}  min {np.min(again):.2f}  "
        f"max {np.max(again):.2f}"
    )
    assert f"{np.std(again):.2f}" != f"{np.var(again):.2f}"


def test_a_resumed_run_counts_the_training_time_before_the_stop(tmp_path, stop_after):
    from qlearn.harness.checkpoint import save

    config = experiment.resolve_config("tabular", flags=SETTINGS["tabular"])
    stop_after(60)
    assert experiment.start("tabular", config, tmp_path / "cut") == 130
    arrays, header = load(tmp_path / "cut" / "checkpoint.npz")
    assert 0 < header["wall_seconds"] < 1000
    # as if the first part had trained for 1000 s: the finished run says 1000 s and more
    save(tmp_path / "cut" / "checkpoint.npz", arrays, **(header | {"wall_seconds": 1000.0}))
    stop_after(None)
    assert experiment.resume(tmp_path / "cut") == 0
    wall = json.loads((tmp_path / "cut" / "metrics.json").read_text())["wall_seconds"]
    assert 1000.0 <= wall < 1060.0, wall


def test_settings_differ_names_each_changed_or_missing_setting_and_ignores_extra_keys():
    config = tabular.TabularConfig()
    saved = {"agent": "tabular", **to_dict(config)}
    assert experiment.settings_differ(saved, "tabular", config) == []
    # keys beyond the config's fields (a note a user added) are not settings
    assert experiment.settings_differ(saved | {"note": "x"}, "tabular", config) == []
    changed = saved | {"gamma": 0.5, "episodes": 7}
    assert experiment.settings_differ(changed, "tabular", config) == ["episodes", "gamma"]
    missing = {k: v for k, v in saved.items() if k != "seed"}
    assert experiment.settings_differ(missing, "tabular", config) == ["seed"]
    assert experiment.settings_differ(saved | {"agent": "dqn"}, "tabular", config) == ["agent"]
    # a value of another type that compares equal is the same setting (JSON reads 1.0 as 1.0)
    assert experiment.settings_differ(saved | {"gamma": 0.9}, "tabular", config) == []


def test_noisy_alone_replaces_a_recipes_epsilon_schedule_and_an_explicit_one_is_refused():
    recipe = experiment.resolve_config("dqn", flags={"env": "Acrobot-v1"})
    assert recipe.epsilon == "linear(1.0, 0.1, 12000)"  # the recipe's, for epsilon-greedy
    noisy = experiment.resolve_config("dqn", flags={"env": "Acrobot-v1", "noisy": True})
    assert noisy.epsilon == "0" and noisy.lr == recipe.lr  # only epsilon changes
    with pytest.raises(ValueError, match="with noisy=True"):
        experiment.resolve_config(
            "dqn", flags={"env": "Acrobot-v1", "noisy": True, "epsilon": "0.1"}
        )


# -- what the first mutation run of experiment.py left untested (issue 33, eleventh pass) --
@pytest.fixture(scope="module")
def arm_runs(tmp_path_factory):
    """A finished 25-episode run ("done") and one stopped at env step 97 ("cut"), trained
    once for the tests below, which copy them; with what each printed."""
    root, said = tmp_path_factory.mktemp("arm"), {}
    config = experiment.resolve_config("tabular", flags=SETTINGS["tabular"])
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(experiment, "StopOnSignal", StopAfter)
        for name, k, code in (("done", None, 0), ("cut", 97, 130)):
            StopAfter.k, out = k, io.StringIO()
            with contextlib.redirect_stdout(out):
                assert experiment.start("tabular", config, root / name, log_every=5) == code
            said[name] = out.getvalue().splitlines()
        StopAfter.k = None
    return root, config, said


def copy_of(arm_runs, name, tmp_path, to=None):
    out = tmp_path / (to or name)
    shutil.copytree(arm_runs[0] / name, out)
    return out


def test_a_run_says_what_it_trains_where_each_kth_episode_and_what_it_wrote(arm_runs):
    root, config, said = arm_runs
    done, cut = root / "done", root / "cut"
    assert said["done"][0] == f"training tabular on qlearn/RobotArm-v0 (seed 0) -> {done}"
    progress = [line for line in said["done"] if line.startswith("episode ")]
    assert [line.split("|")[0] for line in progress] == [
        f"episode {k:6d}/25 " for k in (5, 10, 15, 20, 25)
    ]  # log_every=5; the default, 100, says nothing in 25 episodes
    assert said["done"][7] == (
        f"wrote {done}/ (config.json, metrics.json, returns.csv, learning_curve.png, "
        "checkpoint.npz, evaluations.csv, best.npz)"
    )
    assert said["cut"][-1] == (
        f"stopped after 97 env steps; saved to {cut}/. Continue with: python -m qlearn "
        f"train --resume {cut}"
    )


def test_resume_refuses_in_one_line_naming_the_folder_and_the_way_on(arm_runs, tmp_path):
    fresh = tmp_path / "fresh"  # killed before its first checkpoint: config.json alone
    fresh.mkdir()
    shutil.copy(arm_runs[0] / "done" / "config.json", fresh)
    with pytest.raises(ValueError) as e:
        experiment.resume(fresh)
    assert str(e.value) == (
        f"--resume {fresh}: no checkpoint yet (the run stopped before its first save, "
        "which comes after --save-every seconds); start it again with: python -m qlearn "
        f"train tabular --config {fresh}/config.json --out {fresh} --overwrite"
    )
    (fresh / "config.json").write_text("{}")
    with pytest.raises(ValueError, match=r"train AGENT --config"):
        experiment.resume(fresh)
    spaced = copy_of(arm_runs, "cut", tmp_path, to="my run")
    with pytest.raises(ValueError) as e:
        experiment.resume(spaced, agent="dqn")
    assert str(e.value) == (
        f"--resume {spaced} holds a tabular run, not dqn; continue it with: python -m "
        f"qlearn train --resume '{spaced}'"
    )
    (spaced / "config.json").write_text("not json")
    with pytest.raises(
        ValueError, match=rf"^--resume {re.escape(str(spaced))}: not a run folder \("
    ):
        experiment.resume(spaced)
    done = copy_of(arm_runs, "done", tmp_path)
    with pytest.raises(ValueError) as e:
        experiment.resume(done, overrides={"episodes": 25, "gamma": 0.9})  # no change
    assert str(e.value) == (
        f"--resume {done}: that run finished its 25 episodes; to train it longer, give "
        f"more: python -m qlearn train --resume {done} --episodes N"
    )
    arrays, header = load(done / "checkpoint.npz")
    del header["resume"]  # a run finished before checkpoints kept their resume state
    save(done / "checkpoint.npz", arrays, **header)
    with pytest.raises(ValueError) as e:
        experiment.resume(done)
    assert str(e.value) == (
        f"--resume {done}: that run finished before qlearn kept what extending it needs; "
        "train a new run with the budget you want"
    )


@pytest.mark.parametrize("wall", [True, -1.0, math.inf, "7", None])
def test_a_checkpoints_training_time_must_be_a_number_of_seconds_at_least_0(
    wall, arm_runs, tmp_path
):
    cut = copy_of(arm_runs, "cut", tmp_path)
    arrays, header = load(cut / "checkpoint.npz")
    save(cut / "checkpoint.npz", arrays, **(header | {"wall_seconds": wall}))
    with pytest.raises(checkpoint.CheckpointError) as e:
        experiment.resume(cut)
    assert str(e.value) == f"{cut / 'checkpoint.npz'}: wall_seconds={wall!r} must be a number >= 0"


def test_a_resumed_runs_budget_may_only_grow_and_no_other_setting_change(
    arm_runs, tmp_path, capsys
):
    done = copy_of(arm_runs, "done", tmp_path)
    with pytest.raises(ValueError) as e:
        experiment.resume(done, overrides={"gamma": 0.5, "env_kwargs": {}, "episodes": 30})
    assert str(e.value) == (
        f"--resume {done}: --env-kwargs, --gamma cannot change in a resumed run (the run "
        "so far was trained with its settings); what can: --episodes (more than the 25 "
        "done), --save-every, --log-every, --threads; for other settings start a new run"
    )
    with pytest.raises(ValueError) as e:
        experiment.resume(done, overrides={"episodes": 20})
    assert str(e.value) == (
        f"--resume {done}: --episodes 20 must be more than the 25 episodes already done"
    )
    cut = copy_of(arm_runs, "cut", tmp_path)
    episodes = len(load(cut / "checkpoint.npz")[0]["returns"])  # whole episodes before the stop
    with pytest.raises(
        ValueError, match=rf"--episodes {episodes} must be more than the {episodes} episodes"
    ):
        experiment.resume(cut, overrides={"episodes": episodes})
    capsys.readouterr()
    assert experiment.resume(done, overrides={"episodes": 27}) == 0
    assert capsys.readouterr().out.splitlines()[0] == (
        f"extending tabular on qlearn/RobotArm-v0 (seed 0) in {done} from 25 to 27 episodes"
    )
    longer = dataclasses.replace(arm_runs[1], episodes=27)
    assert json.loads((done / "config.json").read_text()) == {
        "agent": "tabular",
        **to_dict(longer),
    }
    before = load(arm_runs[0] / "done" / "checkpoint.npz")[0]["returns"]
    after = load(done / "checkpoint.npz")[0]["returns"]
    assert len(after) == 27 and np.array_equal(after[:25], before)


class InfiniteRewardAt(gymnasium.Wrapper):
    """The env, but its ``k``-th step (counted over episodes) pays an infinite reward."""

    def __init__(self, env, k):
        super().__init__(env)
        self.k, self.steps = k, 0

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        return obs, math.inf if self.steps == self.k else reward, terminated, truncated, info


def test_a_run_whose_td_error_overflows_stops_saved_and_replaces_the_run_it_overwrote(
    arm_runs, tmp_path, monkeypatch
):
    spec = agents.AGENTS["tabular"]
    diverging = dataclasses.replace(
        spec, make_env=lambda *args: InfiniteRewardAt(spec.make_env(*args), 30)
    )
    monkeypatch.setitem(agents.AGENTS, "tabular", diverging)
    out = copy_of(arm_runs, "done", tmp_path, to="run")  # overwritten by the run that diverges
    with pytest.raises(ValueError) as e:
        experiment.start("tabular", arm_runs[1], out, overwrite=True)
    why = "the TD error became inf at env step 30; rewards this large need gamma < 1 or a "
    why += "smaller alpha"
    assert str(e.value) == f"training stopped: {why}. What was learned so far is in {out}/"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # the old run is gone
    header = checkpoint.read_header(out / "checkpoint.npz")
    assert header["diverged"] == why and "resume" not in header
    with np.load(out / "checkpoint.npz", allow_pickle=False) as arrays:
        assert np.isinf(arrays["q"]).any()  # what was learned, the overflow included
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["diverged"] == why and "eval_mean_return" not in metrics
    assert run_folder.status(out) == ("failed", why)


def test_the_optimum_is_evaluated_on_the_same_seed_and_the_gap_of_chance_is_two_errors(arm_runs):
    from qlearn.dynamic_programming import optimal_policy
    from qlearn.envs import make

    root, config, said = arm_runs
    env = make(config.env, config.env_kwargs)
    seed, n = config.seed + saved_run.EVAL_SEED_OFFSET, config.eval_episodes
    q = load(root / "done" / "checkpoint.npz")[0]["q"]
    greedy = greedy_returns_by_hand(q, env, n, seed)
    best = returns_by_hand(optimal_policy(env), env, n, seed)
    metrics = json.loads((root / "done" / "metrics.json").read_text())
    assert metrics["eval_optimal_mean_return"] == pytest.approx(best.mean(), abs=1e-12)
    gap = 2 * math.sqrt((greedy.var() + best.var()) / n)  # two standard errors of the difference
    assert said["done"][6] == (
        f"greedy evaluation over {n} episodes: {greedy.mean():.2f} +- {greedy.std():.2f}; "
        f"optimal {best.mean():.2f} (value iteration's policy; gaps under {gap:.2f}, two "
        "standard errors, are chance)"
    )


def progress_of(lines):
    """``{episode: (its "k/total" field, its return(100) field)}`` of the progress lines."""
    fields = [line.split("|") for line in lines if line.startswith("episode ")]
    return {int(f[0].split()[1].split("/")[0]): (f[0], f[1]) for f in fields}


def test_progress_goes_on_with_the_moving_mean_of_every_episode_so_far_after_a_resume(
    arm_runs, tmp_path, capsys
):
    cut = copy_of(arm_runs, "cut", tmp_path)
    before = len(load(cut / "checkpoint.npz")[0]["returns"])
    capsys.readouterr()
    assert experiment.resume(cut, log_every=5) == 0
    returns = load(cut / "checkpoint.npz")[0]["returns"]
    said = capsys.readouterr().out.splitlines()
    assert said[0] == f"resuming tabular on qlearn/RobotArm-v0 (seed 0) in {cut}"
    for lines, first in ((said, before + 1), (arm_runs[2]["done"], 1)):
        shown = progress_of(lines)
        assert sorted(shown) == [k for k in (5, 10, 15, 20, 25) if k >= first]
        for k, (episode, mean) in shown.items():  # the mean of the last 100: all k here
            assert (episode, mean) == (
                f"episode {k:6d}/25 ",
                f" return(100) {np.mean(returns[:k]):9.2f} ",
            )


def test_a_new_runs_folder_is_named_after_it_and_its_watchers_are_checked_before_any_file(
    arm_runs, tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match="snapshot"):
        experiment.start("tabular", arm_runs[1], watch={"snapshot_every": -1})
    assert not any(tmp_path.iterdir())
    assert experiment.start("tabular", arm_runs[1]) == 0
    (made,) = (tmp_path / "runs").iterdir()  # runs/AGENT-ENV-seedS-YYYYmmdd-HHMMSS
    assert re.fullmatch(r"tabular-qlearn_RobotArm-v0-seed0-\d{8}-\d{6}", made.name), made
    assert run_folder.status(made) == ("done", "")


def test_a_config_json_from_before_eval_every_existed_is_not_a_difference():
    config = tabular.TabularConfig(eval_every=7)
    older = {k: v for k, v in {"agent": "tabular", **to_dict(config)}.items() if k != "eval_every"}
    assert experiment.settings_differ(older, "tabular", config) == []
    assert experiment.settings_differ(older | {"eval_every": 8}, "tabular", config) == [
        "eval_every"
    ]
    assert experiment.settings_differ(older | {"gamma": 0.5}, "tabular", config) == ["gamma"]


def test_a_run_new_resumed_or_trained_on_its_own_saves_every_60_seconds_unless_told(
    arm_runs, tmp_path, monkeypatch
):
    told = []

    class Told(Exception):
        pass

    def run(**kwargs):  # what each run is told, and no training
        told.append(kwargs["save_every"])
        raise Told

    monkeypatch.setattr(experiment, "Run", run)
    config = experiment.resolve_config("tabular", flags=ARM)
    env = agent_kind("tabular").make_env(config)
    for call in (
        lambda: experiment.start("tabular", arm_runs[1], tmp_path / "new"),
        lambda: experiment.resume(copy_of(arm_runs, "cut", tmp_path)),
        lambda: experiment.start("tabular", arm_runs[1], tmp_path / "often", save_every=5.0),
        lambda: experiment.resume(tmp_path / "cut", save_every=7.0),
        lambda: experiment.train_and_save("tabular", config, env, tmp_path / "alone"),
    ):
        with pytest.raises(Told):
            call()
    assert told == [60.0, 60.0, 5.0, 7.0, 60.0]  # train_and_save's own default too


def test_resume_checks_the_checkpoints_agent_and_arrays_naming_the_file(arm_runs, tmp_path):
    cut = copy_of(arm_runs, "cut", tmp_path)
    path = cut / "checkpoint.npz"
    arrays, header = load(path)
    save(path, {k: v for k, v in arrays.items() if k != "visits"}, **header)
    with pytest.raises(checkpoint.CheckpointError) as e:
        experiment.resume(cut)
    assert str(e.value) == f"{path} has no array 'visits', which its agent needs"
    save(path, arrays | {"visits": arrays["visits"][:2]}, **header)  # another shape
    with pytest.raises(checkpoint.CheckpointError, match=r"'visits' has shape \(2, 3, 4\)"):
        experiment.resume(cut)
    save(path, arrays, **(header | {"agent": "ppo"}))
    with pytest.raises(checkpoint.CheckpointError) as e:
        experiment.resume(cut)
    assert str(e.value) == f"{path} holds agent='ppo'; qlearn can load tabular, dqn, linear"


def test_a_setting_missing_from_config_json_differs_unless_the_checkpoint_lacks_it_too(
    arm_runs, tmp_path
):
    cut = copy_of(arm_runs, "cut", tmp_path)
    saved = json.loads((cut / "config.json").read_text())
    (cut / "config.json").write_text(json.dumps({k: v for k, v in saved.items() if k != "gamma"}))
    with pytest.raises(ValueError, match=r"disagrees with the checkpoint on \['gamma'\]"):
        experiment.resume(cut)
    # a setting qlearn gained after the run was made is in neither file: it has its default
    older = {k: v for k, v in saved.items() if k != "alpha_clock"}
    (cut / "config.json").write_text(json.dumps(older))
    arrays, header = load(cut / "checkpoint.npz")
    header["config"].pop("alpha_clock")
    save(cut / "checkpoint.npz", arrays, **header)
    assert experiment.resume(cut) == 0


def test_a_dqn_checkpoint_past_its_step_budget_is_refused_and_an_extension_says_why_it_differs(
    tmp_path, stop_after, capsys
):
    config = experiment.resolve_config("dqn", flags=SETTINGS["dqn"])
    stop_after(150)
    assert experiment.start("dqn", config, tmp_path / "cut") == 130
    path = tmp_path / "cut" / "checkpoint.npz"
    arrays, header = load(path)
    header["config"]["steps"] = 140  # as if the run had been given 140 steps
    save(path, arrays, **header)
    saved = json.loads((tmp_path / "cut" / "config.json").read_text())
    (tmp_path / "cut" / "config.json").write_text(json.dumps(saved | {"steps": 140}))
    with pytest.raises(checkpoint.CheckpointError) as e:
        experiment.resume(tmp_path / "cut")
    assert str(e.value) == f"{path}: resume.env_steps=150 is beyond the run's budget of 140"
    header["config"]["steps"] = 400
    save(path, arrays, **header)
    (tmp_path / "cut" / "config.json").write_text(json.dumps(saved))
    with pytest.raises(ValueError) as e:  # DQN's budget counts env steps, not episodes
        experiment.resume(tmp_path / "cut", overrides={"steps": 150})
    assert str(e.value).endswith(": --steps 150 must be more than the 150 steps already done")
    stop_after(1)  # extended, then stopped at once
    assert experiment.resume(tmp_path / "cut", overrides={"steps": 420}) == 130
    said = capsys.readouterr().out.splitlines()
    i = said.index(
        f"extending dqn on CartPole-v1 (seed 0) in {tmp_path / 'cut'} from 400 to 420 steps"
    )
    assert said[i + 1] == f"note: {agents.AGENTS['dqn'].budget_bound(config)}"  # prioritized


def test_a_checkpoint_from_before_wall_seconds_was_kept_resumes_from_0_seconds(
    arm_runs, tmp_path, monkeypatch
):
    cut = copy_of(arm_runs, "cut", tmp_path)
    arrays, header = load(cut / "checkpoint.npz")
    del header["wall_seconds"]
    save(cut / "checkpoint.npz", arrays, **header)
    monkeypatch.setattr(experiment, "time", types.SimpleNamespace(perf_counter=lambda: 5.0))
    assert experiment.resume(cut) == 0  # a clock that stands still: no time passes in it
    assert json.loads((cut / "metrics.json").read_text())["wall_seconds"] == 0.0


# -- cli/experiment's survivors, issue 33's twelfth pass (h-exx) -------------------------------
ARM = SETTINGS["tabular"]


@pytest.fixture
def drawn(monkeypatch):
    """The learning curves the run folder draws, as the keywords each was drawn with; each
    saved as a stand-in file (the drawing is not what these tests are about, and costs)."""
    calls = []

    def plot(returns, **kwargs):
        calls.append(kwargs)
        return types.SimpleNamespace(savefig=lambda f, **_: f.write(b"png"))

    monkeypatch.setattr(run_folder, "plot_learning_curve", plot)
    return calls


class KilledHere(Exception):
    """Stands in for kill -9: raised from the stop poll of env step ``k``."""


def killed_at(k):
    class KillAt(StopAfter):
        def __call__(self):
            self.polls += 1
            if self.polls == k:
                raise KilledHere
            return False

    return KillAt


def test_a_periodic_snapshot_is_the_checkpoint_a_resume_continues_from_with_the_wall_clock(
    arm_runs, tmp_path, drawn
):
    config, out = arm_runs[1], tmp_path / "run"
    clock = iter([1000.0])  # the first reading starts the run; every later one is 3 s on
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(experiment, "StopOnSignal", killed_at(40))
        mp.setattr(
            experiment, "time", types.SimpleNamespace(perf_counter=lambda: next(clock, 1003.0))
        )
        with pytest.raises(KilledHere):  # save_every=0: a snapshot after every env step
            experiment.start("tabular", config, out, save_every=0.0)
    assert sorted(p.name for p in out.iterdir()) == ["checkpoint.npz", "config.json"]
    header = checkpoint.read_header(out / "checkpoint.npz")
    assert (header["agent"], header["env"]) == ("tabular", "qlearn/RobotArm-v0")
    assert header["config"] == to_dict(config)
    assert header["resume"]["env_steps"] == 40  # the snapshot of the step it was killed at
    assert header["wall_seconds"] == 3.0  # 0 s before this run, 1003 - 1000 in it
    assert run_folder.status(out)[0] == "resume"
    assert experiment.resume(out) == 0
    done, resumed = folder_contents(arm_runs[0] / "done"), folder_contents(out)
    assert sorted(resumed[0]) == sorted(done[0])
    for name in done[0]:
        np.testing.assert_array_equal(resumed[0][name], done[0][name], err_msg=name)
    assert resumed[1:] == done[1:]


def test_a_closed_stdout_stops_the_run_saved_at_its_first_progress_line(
    tmp_path, monkeypatch, capsys, drawn
):
    class Closed(io.StringIO):  # a pipe whose reader went away
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def fileno(self):
            raise io.UnsupportedOperation("fileno")

    from qlearn.cli import terminal

    monkeypatch.setattr(terminal, "_stdout_gone", False)
    monkeypatch.setattr("sys.stdout", Closed())
    config = experiment.resolve_config("tabular", flags=ARM)
    assert experiment.start("tabular", config, tmp_path / "run", log_every=5) == 130
    arrays, header = load(tmp_path / "run" / "checkpoint.npz")
    assert len(arrays["returns"]) == 5  # stopped at the step that ended episode 5, its line
    assert header["resume"]["env_steps"] == int(arrays["lengths"].sum())
    assert (
        "qlearn: stdout was closed (the reader went away): stopping after this step and saving"
        in capsys.readouterr().err.splitlines()
    )


class Episodes:
    """A watcher that counts the episodes it saw end."""

    def __init__(self):
        self.seen = 0

    def after_episode(self, run):
        self.seen += 1


def test_a_finished_run_writes_its_evaluations_last_look_snapshots_and_yardstick(
    tmp_path, monkeypatch, capsys, drawn
):
    import os
    import signal

    evaluate = experiment.evaluate

    def ctrl_c_then_evaluate(*args, **kwargs):  # Ctrl-C once training is over
        if not sent:
            sent.append(os.kill(os.getpid(), signal.SIGINT))
        return evaluate(*args, **kwargs)

    sent = []
    monkeypatch.setattr(experiment, "evaluate", ctrl_c_then_evaluate)
    config = experiment.resolve_config("tabular", flags=ARM | {"eval_every": 2})
    out, counted = tmp_path / "run", Episodes()
    code = experiment.start(
        "tabular", config, out, watchers={"count": counted}, watch={"snapshot_every": 5}
    )
    said = capsys.readouterr().out.splitlines()
    assert code == 0 and run_folder.status(out) == ("done", "")
    assert "SIGINT: training is over: finishing its evaluation and saving, then done" in said
    assert counted.seen == 25  # the watchers given are the run's
    arrays, header = load(out / "checkpoint.npz")
    assert int(arrays["watcher.snapshots.every"]) == 5  # and so is --snapshot-every
    np.testing.assert_array_equal(arrays["watcher.snapshots.episodes"], [5, 10, 15, 20, 25])
    rows = np.loadtxt(out / "evaluations.csv", delimiter=",", skiprows=1, ndmin=2)
    ends = np.cumsum(arrays["lengths"])  # an evaluation at the end of every 2nd episode
    np.testing.assert_array_equal(rows[:, 0], ends[1::2])
    best = checkpoint.read_header(out / "best.npz")
    assert (best["agent"], best["env"]) == ("tabular", "qlearn/RobotArm-v0")
    assert "last_look" in best  # its best evaluation was not its last weights: both scored
    assert [d["agent"] for d in drawn] == ["tabular"]
    assert said[-1].startswith(
        "this run trained 25 episodes; the qlearn/RobotArm-v0 recipe trains 500 and scored"
    )


@pytest.mark.parametrize("ending", ["interrupted", "diverged"])
def test_a_stopped_or_diverged_run_keeps_its_evaluations_and_time_and_draws_the_optimum(
    ending, tmp_path, monkeypatch, stop_after, drawn
):
    config = experiment.resolve_config("tabular", flags=ARM | {"eval_every": 2})
    out, clock = tmp_path / "run", iter([1000.0])  # the run starts at 1000 s, then 1003 s
    monkeypatch.setattr(
        experiment, "time", types.SimpleNamespace(perf_counter=lambda: next(clock, 1003.0))
    )
    if ending == "interrupted":
        stop_after(100)
        assert experiment.start("tabular", config, out) == 130
    else:
        spec, made = agents.AGENTS["tabular"], []

        def make_env(*args):  # the first env made trains; the evaluations' is as it was
            made.append(spec.make_env(*args))
            return InfiniteRewardAt(made[0], 100) if len(made) == 1 else made[-1]

        monkeypatch.setitem(agents.AGENTS, "tabular", dataclasses.replace(spec, make_env=make_env))
        with pytest.raises(ValueError, match="TD error became inf at env step 100"):
            experiment.start("tabular", config, out)
    returns = np.loadtxt(out / "returns.csv", delimiter=",", skiprows=1, ndmin=2)
    ends = np.cumsum(returns[:, -1])  # the episodes done; an evaluation after every 2nd
    assert len(ends) >= 4 and ends[-1] < 100
    rows = np.loadtxt(out / "evaluations.csv", delimiter=",", skiprows=1, ndmin=2)
    np.testing.assert_array_equal(rows[:, 0], ends[1::2])
    best = checkpoint.read_header(out / "best.npz")
    assert (best["agent"], best["env"]) == ("tabular", "qlearn/RobotArm-v0")
    assert json.loads((out / "metrics.json").read_text())["wall_seconds"] == 3.0
    ((curve,),) = [drawn]
    assert curve["agent"] == "tabular"
    assert [label.split(" (")[0] for _, label in curve["reference"]] == ["optimal policy"]


@pytest.mark.parametrize("failing", ["the finished checkpoint's write", "metrics.json's rename"])
def test_a_finish_that_fails_to_land_leaves_no_file_that_says_finished(
    failing, tmp_path, monkeypatch, drawn
):
    import os

    if failing == "the finished checkpoint's write":  # a full disk, as it is written
        save_as_it_was = checkpoint.save

        def save_unless_finished(*args, **kwargs):
            if kwargs.get("finished"):
                raise OSError(28, "No space left on device")
            return save_as_it_was(*args, **kwargs)

        monkeypatch.setattr(checkpoint, "save", save_unless_finished)
    else:  # a crash between the renames
        replace = os.replace

        def replace_but_metrics(src, dst):
            if os.path.basename(dst) == "metrics.json":
                raise OSError(5, "Input/output error")
            return replace(src, dst)

        monkeypatch.setattr(os, "replace", replace_but_metrics)
    config = experiment.resolve_config("tabular", flags=ARM | {"episodes": 4, "eval_every": 2})
    out = tmp_path / "run"
    with pytest.raises(OSError):
        experiment.start("tabular", config, out)
    landed = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    if failing == "the finished checkpoint's write":  # nothing of the finish landed
        assert landed == ["config.json"]
    else:  # the files before it in rename order did; the checkpoint, last, did not
        assert landed == ["best.npz", "config.json", "evaluations.csv", "returns.csv"]
    assert run_folder.status(out)[0] != "done"


def test_a_new_run_refuses_a_folder_that_holds_one_and_an_overwrite_that_fails_puts_it_back(
    tmp_path, capsys
):
    out = tmp_path / "run"
    out.mkdir()
    (out / "old.txt").write_text("the run that was here")
    config = experiment.resolve_config(
        "tabular", flags=ARM | {"algorithm": "sarsa", "epsilon": "1"}
    )
    with pytest.raises(run_folder.RunExistsError, match="already holds a run"):
        experiment.start("tabular", config, out)  # without overwrite=True

    class FailsAtOnce:  # the new run fails before its first checkpoint
        def after_step(self, run):
            raise RuntimeError("the machine ran out of memory")

    capsys.readouterr()
    with pytest.raises(RuntimeError, match="out of memory"):
        experiment.start("tabular", config, out, overwrite=True, watchers={"x": FailsAtOnce()})
    said = capsys.readouterr().out.splitlines()
    assert said[1] == (
        f"note: the run that was in {out} is moved to {out}.replaced until this one has its "
        "first checkpoint; if this one is killed before that, bring it back with: "
        f"rm -r {out} && mv {out}.replaced {out}"
    )
    assert said[2].startswith(
        "note: sarsa learns the values of the policy it follows, and epsilon=1 still acts "
        "at random at the last episode"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert sorted(p.name for p in out.iterdir()) == ["old.txt"]
    assert (out / "old.txt").read_text() == "the run that was here"
