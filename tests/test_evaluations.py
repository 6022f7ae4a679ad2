"""qlearn/cli/evaluations.py: evaluation during training. Each row against the same greedy
episodes run by hand on a run trained that far; the weights of a run with evaluation
against those of one without (bit for bit); the best weights against the best row; a cut
and resumed run against an uncut one; the run folder's files and the CLI's flags."""

import csv
import re

import gymnasium as gym
import numpy as np
import pytest
from test_experiment import greedy_returns_by_hand  # first-argmax play, written out

import qlearn  # noqa: F401  (registers qlearn/RobotArm-v0)
from qlearn import dqn, linear, tabular
from qlearn.cli import commands, evaluations, experiment, saved_run
from qlearn.cli.evaluations import (
    EPISODES,
    VALIDATION_SEED_OFFSET,
    Evaluator,
    read_evaluations,
)
from qlearn.dqn_agent import DQNAgent
from qlearn.harness import checkpoint
from qlearn.harness.run import Run, arrays_of, load_arrays
from qlearn.rollout import rollout

ARM = {"width": 4, "height": 3, "start": [0, 0], "target": [3, 2]}
TABULAR = dict(env="qlearn/RobotArm-v0", env_kwargs=ARM, episodes=60, eval_every=10, epsilon="0.3")
DQN = dict(
    steps=600,
    learning_starts=100,
    train_every=25,
    gradient_steps=4,
    batch_size=16,
    hidden=[16],
    target_update_every=50,
    buffer_size=1000,
    eval_every=150,
    eval_episodes=1,
)


def arm():
    return gym.make("qlearn/RobotArm-v0", **ARM)


def stop_after(k):
    polls = []
    return lambda: polls.append(None) or len(polls) == k


def test_each_evaluation_is_the_greedy_return_of_the_table_trained_that_far():
    config = tabular.TabularConfig(**TABULAR)
    ev = Evaluator("tabular", config)
    result = tabular.train(arm(), config, run=Run(watchers={"evaluation": ev}))
    assert ev.rows[:, 3].tolist() == [10] * 6
    lengths = np.cumsum(result.lengths)
    for k, (step, mean, std, _) in enumerate(ev.rows, start=1):
        # a run of 10 k episodes is the first 10 k episodes of this one (constant alpha)
        shorter = tabular.train(arm(), config, episodes=10 * k)
        returns = greedy_returns_by_hand(
            shorter.q, arm(), 10, config.seed + VALIDATION_SEED_OFFSET
        )
        assert step == lengths[10 * k - 1], (step, lengths[10 * k - 1])
        assert (mean, std) == pytest.approx((returns.mean(), returns.std())), (k, mean, returns)


class Kept:
    """Another watcher: the agent's arrays at every ``every`` env steps."""

    def __init__(self, every):
        self.every, self.arrays = every, []

    def after_step(self, run):
        if run.env_steps % self.every == 0:
            self.arrays.append(arrays_of({"agent": run.agent}))


def test_each_dqn_evaluation_is_the_greedy_episodes_of_the_net_trained_that_far():
    config = dqn.DQNConfig(steps=2000, eval_every=500, eval_episodes=1)  # the recipe, short
    ev, kept = Evaluator("dqn", config), Kept(config.eval_every)
    dqn.train(gym.make("CartPole-v1"), config, run=Run(watchers={"evaluation": ev, "kept": kept}))
    agent = DQNAgent(4, 2, config, np.random.default_rng(0))
    seeds = config.seed + VALIDATION_SEED_OFFSET + np.arange(EPISODES["dqn"])
    assert len(ev.rows) == len(kept.arrays) == 4
    for row, arrays in zip(ev.rows, kept.arrays):
        load_arrays({"agent": agent}, arrays)
        # one episode after another, one observation at a time: episode i from seed + 20000 + i
        returns = np.array(
            [rollout(agent.greedy_action, gym.make("CartPole-v1"), seed=int(s))[0] for s in seeds]
        )
        np.testing.assert_array_equal(row[1:], [returns.mean(), returns.std(), len(seeds)])
    assert ev.rows[-1, 1] > 50 > ev.rows[0, 1] and ev.rows[-1, 2] > 0  # it learns; lengths vary


def test_a_run_with_evaluation_learns_exactly_what_it_learns_without():
    config = tabular.TabularConfig(**TABULAR)
    plain = tabular.train(arm(), config)
    watched = tabular.train(
        arm(), config, run=Run(watchers={"evaluation": Evaluator("tabular", config)})
    )
    np.testing.assert_array_equal(watched.q, plain.q)
    assert watched.returns == plain.returns
    config = dqn.DQNConfig(**DQN)
    plain = dqn.train(gym.make("CartPole-v1"), config)
    ev = Evaluator("dqn", config)
    watched = dqn.train(gym.make("CartPole-v1"), config, run=Run(watchers={"evaluation": ev}))
    assert ev.rows[:, 0].tolist() == [150, 300, 450, 600]
    for name, array in plain.agent.state().items():
        np.testing.assert_array_equal(watched.agent.state()[name], array, err_msg=name)
    assert watched.returns == plain.returns


LINEAR = dict(env="MountainCar-v0", episodes=6, eval_every=2)


def test_a_linear_run_is_evaluated_on_its_weights_of_that_episode_and_learns_the_same():
    config = linear.LinearConfig(**LINEAR)
    plain = linear.train(gym.make("MountainCar-v0"), config)
    ev = Evaluator("linear", config)
    watched = linear.train(
        gym.make("MountainCar-v0"), config, run=Run(watchers={"evaluation": ev})
    )
    np.testing.assert_array_equal(watched.w, plain.w)  # evaluation changes no training
    ends = np.cumsum(plain.lengths)
    assert ev.rows[:, 0].tolist() == [ends[1], ends[3], ends[5]]
    for k, (_, mean, std, episodes) in enumerate(ev.rows, start=1):
        shorter = linear.train(gym.make("MountainCar-v0"), config, episodes=2 * k)
        tiles = linear.make_coder(gym.make("MountainCar-v0"), config)
        env, returns = gym.make("MountainCar-v0"), []
        for i in range(5):  # greedy on sum_i w[a, tile_i(s)], the first reset seeded
            obs, _ = env.reset(seed=config.seed + VALIDATION_SEED_OFFSET if i == 0 else None)
            total, done = 0.0, False
            while not done:
                a = int(np.argmax(shorter.w[:, tiles.indices(obs)].sum(axis=1)))
                obs, r, terminated, truncated, _ = env.step(a)
                total, done = total + r, terminated or truncated
            returns.append(total)
        assert episodes == 5 and (mean, std) == pytest.approx((np.mean(returns), np.std(returns)))
    best = int(np.flatnonzero(ev.rows[:, 1] == ev.rows[:, 1].max())[-1])
    best_w = linear.train(gym.make("MountainCar-v0"), config, episodes=2 * (best + 1)).w
    np.testing.assert_array_equal(ev.best["w"], best_w)


def test_the_best_weights_are_those_of_the_highest_evaluation_the_latest_of_equals():
    config = tabular.TabularConfig(**TABULAR)
    ev = Evaluator("tabular", config)
    tabular.train(arm(), config, run=Run(watchers={"evaluation": ev}))
    best = int(np.flatnonzero(ev.rows[:, 1] == ev.rows[:, 1].max())[-1])
    shorter = tabular.train(arm(), config, episodes=10 * (best + 1))
    np.testing.assert_array_equal(ev.best["q"], shorter.q)


def test_a_cut_run_resumes_with_its_evaluations_and_best_weights_exactly():
    config = tabular.TabularConfig(**TABULAR)
    uncut = Evaluator("tabular", config)
    steps = tabular.train(arm(), config, run=Run(watchers={"evaluation": uncut})).env_steps
    first = Evaluator("tabular", config)
    cut = tabular.train(  # mid-run: after some evaluations, before the others
        arm(), config, run=Run(stop=stop_after(steps // 2), watchers={"evaluation": first})
    )
    assert 0 < len(first.rows) < len(uncut.rows)
    again = Evaluator("tabular", config)
    tabular.train(arm(), config, run=Run(resume=cut.snapshot, watchers={"evaluation": again}))
    np.testing.assert_array_equal(again.rows, uncut.rows)
    np.testing.assert_array_equal(again.best["q"], uncut.best["q"])


def test_a_cut_dqn_run_resumes_with_its_evaluations_and_best_weights_exactly():
    config, cartpole = dqn.DQNConfig(**DQN), lambda: gym.make("CartPole-v1")
    uncut = Evaluator("dqn", config)
    dqn.train(cartpole(), config, run=Run(watchers={"evaluation": uncut}))
    first = Evaluator("dqn", config)
    cut = dqn.train(  # after 2 of the 4 evaluations
        cartpole(), config, run=Run(stop=stop_after(400), watchers={"evaluation": first})
    )
    assert 0 < len(first.rows) < len(uncut.rows)
    again = Evaluator("dqn", config)
    dqn.train(cartpole(), config, run=Run(resume=cut.snapshot, watchers={"evaluation": again}))
    np.testing.assert_array_equal(again.rows, uncut.rows)
    for name, array in uncut.best.items():
        np.testing.assert_array_equal(again.best[name], array, err_msg=name)


def test_the_run_folder_holds_evaluations_csv_and_best_npz_that_evaluate_best_loads(
    tmp_path, capsys
):
    config = experiment.resolve_config("tabular", flags=TABULAR)
    assert experiment.start("tabular", config, out=tmp_path / "run") == 0
    with open(tmp_path / "run" / "evaluations.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["step", "mean", "std", "episodes"] and len(rows) == 7
    table = read_evaluations(tmp_path / "run" / "evaluations.csv")
    best = table[np.flatnonzero(table[:, 1] == table[:, 1].max())[-1]]
    _, header = checkpoint.load(tmp_path / "run" / "best.npz")
    assert header["evaluation"] == dict(zip(evaluations.COLUMNS, best.tolist()))
    returns, _, seed = saved_run.evaluate_run(
        tmp_path / "run", 10, seed=config.seed + VALIDATION_SEED_OFFSET, best=True
    )
    assert returns.mean() == pytest.approx(best[1])  # the same episodes as its evaluation
    # a run named by its checkpoint file gets the best.npz beside it, not the checkpoint
    from_file, _, _ = saved_run.evaluate_run(
        tmp_path / "run" / "checkpoint.npz",
        10,
        seed=config.seed + VALIDATION_SEED_OFFSET,
        best=True,
    )
    np.testing.assert_array_equal(from_file, returns)
    assert saved_run.best_checkpoint(tmp_path / "run" / "checkpoint.npz", False) == (
        tmp_path / "run" / "checkpoint.npz"
    )
    assert "evaluations.csv, best.npz" in capsys.readouterr().out
    assert commands.main(["evaluate", str(tmp_path / "run"), "--best", "--episodes", "2"]) == 0
    assert commands.main(["play", str(tmp_path / "run"), "--best"]) == 0


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["train", "tabular", "--eval-every", "0"], "eval_every=0"),
        (["evaluate", "NOWHERE", "--best"], "--best: NOWHERE has no best.npz"),
    ],
)
def test_bad_input_is_one_line(argv, fragment, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert commands.main(argv) == 2
    err = capsys.readouterr().err
    assert fragment in err and "Traceback" not in err, err


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("step,mean\n1,2\n3,4\n", "its header is [['step', 'mean']], not"),
        ("step,mean,std,episodes\n10,1.0,0.0,5\n5,1.0,0.0,5\n", "steps must rise"),
        ("step,mean,std,episodes\n10,1.0,0.0,5\n10,1.0,0.0,5\n", "steps must rise"),
        ("step,mean,std,episodes\n10,x,0.0,5\n", "could not convert"),
    ],
)
def test_a_damaged_evaluations_csv_is_one_line_naming_it(tmp_path, text, fragment):
    path = tmp_path / "evaluations.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=re.escape(fragment)):
        read_evaluations(path)


def test_an_evaluations_csv_whose_steps_rise_by_one_reads_back_as_written(tmp_path):
    path = tmp_path / "evaluations.csv"
    path.write_text("step,mean,std,episodes\n1,-3.5,0.5,2\n2,-2.0,0.0,2\n")
    np.testing.assert_array_equal(read_evaluations(path), [[1, -3.5, 0.5, 2], [2, -2.0, 0.0, 2]])


def test_a_run_saved_before_evaluations_resumes_with_none_and_bad_rows_are_refused():
    ev = Evaluator("tabular", tabular.TabularConfig(**TABULAR))
    ev.load_state({})  # a checkpoint from before evaluation during training
    assert ev.rows.shape == (0, 4) and ev.best == {}
    with pytest.raises(ValueError, match=r"evaluation rows \(\(3,\)\) must be finite"):
        ev.load_state({"rows": np.zeros(3)})
    with pytest.raises(ValueError, match=r"evaluation rows \(\(1, 4\)\) must be finite"):
        ev.load_state({"rows": np.array([[10.0, np.nan, 0.0, 10.0]])})  # the right shape


def test_a_snapshot_before_the_first_evaluation_holds_no_rows_and_no_weights():
    ev = Evaluator("tabular", tabular.TabularConfig(**TABULAR))
    state = ev.state()  # a run stopped before its first evaluation
    assert list(state) == ["rows"] and state["rows"].shape == (0, 4)
    ev.last_look(None, None)  # nothing evaluated: nothing to look at
    assert ev.look is None and ev.kept is None


def test_the_best_weights_come_back_from_the_snapshot_under_their_own_names():
    q, visits = np.arange(12.0).reshape(4, 3, 1) * np.ones(4), np.ones((4, 3, 4), np.int64)
    saved = {"rows": np.array([[10.0, -5.0, 1.0, 10.0]]), "best.q": q, "best.visits": visits}
    ev = Evaluator("tabular", tabular.TabularConfig(**TABULAR))
    ev.load_state(saved)
    assert sorted(ev.best) == ["q", "visits"]
    np.testing.assert_array_equal(ev.best["q"], q)
    np.testing.assert_array_equal(ev.best["visits"], visits)
    assert ev.rows.dtype == np.float64


def test_double_q_learning_is_evaluated_on_the_mean_of_its_two_tables():
    from types import SimpleNamespace

    rng = np.random.default_rng(0)
    q, q2 = rng.normal(size=(4, 3, 4)), rng.normal(size=(4, 3, 4))
    ev = Evaluator("tabular", tabular.TabularConfig(**TABULAR))
    run = SimpleNamespace(components={"q": q, "q2": q2})
    np.testing.assert_allclose(ev.table(run), 0.5 * q + 0.5 * q2, rtol=0, atol=1e-15)
    single = SimpleNamespace(components={"q": q, "q2": np.zeros(0)})
    assert ev.table(single) is q  # plain Q-learning: its one table


def test_an_env_with_no_time_limit_is_cut_at_the_evaluation_step_limit():
    # CliffWalking has no TimeLimit; a greedy table of zeros always goes up (action 0): from
    # the start it climbs to the top row and then pushes against the wall, -1 a step
    from types import SimpleNamespace

    config = tabular.TabularConfig(env="CliffWalking-v1", episodes=1, eval_every=1)
    ev = Evaluator("tabular", config)
    run = SimpleNamespace(components={"q": np.zeros((48, 4)), "q2": np.zeros(0)})
    returns = ev.returns(run)
    assert returns.tolist() == [-float(evaluations.EVAL_STEP_LIMIT)] * ev.episodes
    assert evaluations.EVAL_STEP_LIMIT == 1_000


def test_only_agents_that_evaluate_get_an_evaluator_and_the_files_line_says_what_was_written():
    config = tabular.TabularConfig(**TABULAR)
    assert set(evaluations.watchers("tabular", config)) == {"evaluation"}
    assert evaluations.watchers("ppo", config) == {}  # not an agent that evaluates
    assert evaluations.watchers("tabular", object()) == {}  # a config with no eval_every
    assert evaluations.written(None) == ""
    ev = Evaluator("tabular", config)
    assert evaluations.written(ev) == ", evaluations.csv"  # no evaluation yet: no best.npz
    ev.best = {"q": np.zeros(1)}
    assert evaluations.written(ev) == ", evaluations.csv, best.npz"
    ev.look = dict(kept="last", best_step=100, best_mean=-40.5, last_mean=-32.0)
    assert evaluations.written(ev) == (
        ", evaluations.csv, best.npz (the last weights: -32.00 on fresh episodes, step 100's "
        "weights -40.50)"
    )
    ev.look |= dict(kept="best", best_mean=-30.0)
    assert evaluations.written(ev) == (
        ", evaluations.csv, best.npz (step 100's weights: -30.00 on fresh episodes, the last "
        "weights -32.00)"
    )


def test_the_evaluation_files_land_with_the_run_folders_other_files_not_before(tmp_path):
    ev = Evaluator("tabular", tabular.TabularConfig(**TABULAR))
    ev.rows = np.array([[10.0, -5.0, 1.0, 10.0], [20.0, -7.0, 1.0, 10.0]])
    ev.best = {"q": np.zeros((4, 3, 4)), "visits": np.zeros((4, 3, 4), np.int64)}
    header = dict(agent="tabular", env=ev.config.env, config={})
    with checkpoint.StagedWrites() as files:
        ev.write(tmp_path, header, files)
        assert not (tmp_path / "evaluations.csv").exists()  # staged, not yet in place
        assert not (tmp_path / "best.npz").exists()
    raw = (tmp_path / "evaluations.csv").read_bytes()
    assert raw == b"step,mean,std,episodes\n10,-5.0,1.0,10\n20,-7.0,1.0,10\n"  # no \r\n
    _, saved = checkpoint.load(tmp_path / "best.npz")
    assert "last_look" not in saved  # no look was made: the header says none


def test_a_run_folder_from_before_eval_every_is_not_a_disagreement():
    config = tabular.TabularConfig(**TABULAR)
    saved = {"agent": "tabular", **experiment.to_dict(config)}
    assert experiment.settings_differ(saved, "tabular", config) == []
    del saved["eval_every"]  # a config.json written before the field existed
    assert experiment.settings_differ(saved, "tabular", config) == []
    assert experiment.settings_differ(saved | {"eval_every": 7}, "tabular", config) == [
        "eval_every"
    ]


def test_a_run_with_a_single_evaluation_draws_it_on_its_learning_curve(tmp_path, monkeypatch):
    from qlearn.cli import run_folder

    drawn, plot = [], run_folder.plot_learning_curve
    monkeypatch.setattr(
        run_folder, "plot_learning_curve", lambda *a, **k: drawn.append(k) or plot(*a, **k)
    )
    config = experiment.resolve_config("tabular", flags=TABULAR | {"episodes": 10})
    assert experiment.start("tabular", config, out=tmp_path / "run") == 0
    rows = read_evaluations(tmp_path / "run" / "evaluations.csv")
    episode, mean, std = drawn[-1]["evaluations"]
    assert len(rows) == 1 and episode.tolist() == [10]  # at the end of the 10th episode
    assert (mean.tolist(), std.tolist()) == (rows[:, 1].tolist(), rows[:, 2].tolist())


# -- the last look: best.npz keeps the best evaluation's weights or the last -----------------
def end_of_a_run(best_q, last_q, rows):
    """An evaluator at the end of a RobotArm run whose best evaluation (the highest of
    ``rows``, the latest of equals) held ``best_q`` and whose final table is ``last_q``."""
    from types import SimpleNamespace

    from qlearn.cli.agents import agent_kind

    config = tabular.TabularConfig(**TABULAR)
    ev = Evaluator("tabular", config)
    ev.rows = np.array(rows, float)
    visits = np.zeros(best_q.shape, np.int64)
    ev.best = {"q": best_q.copy(), "visits": visits.copy()}
    result = SimpleNamespace(q=last_q.copy(), visits=visits.copy(), env_steps=int(ev.rows[-1, 0]))
    return ev, agent_kind("tabular"), result


def q_star_and_a_table_that_never_arrives():
    """Q* of the 4 x 3 arm by value iteration, and Q* with its greedy action made the worst:
    a table whose greedy policy never reaches the target (the 200-step limit, -1 a step)."""
    from qlearn.dynamic_programming import value_iteration

    q_star = value_iteration(arm(), gamma=0.99)
    wrong = q_star.copy()
    best = q_star.argmax(axis=-1)
    np.put_along_axis(wrong, best[..., None], q_star.min() - 1.0, axis=-1)
    return q_star, wrong


def look_by_hand(q, ev):
    return greedy_returns_by_hand(q, arm(), ev.episodes, ev.config.seed + 30_000).mean()


def test_the_last_look_keeps_the_last_weights_when_the_best_evaluation_was_a_fluke():
    good, bad = q_star_and_a_table_that_never_arrives()
    # the bad table's evaluation at step 100 was the highest (a lucky draw, say)
    ev, kind, result = end_of_a_run(bad, good, [[100, -10.0, 0, 10], [200, -20.0, 0, 10]])
    rows, best_q = ev.rows.copy(), ev.best["q"].copy()
    ev.last_look(kind, result)
    assert ev.look == dict(
        kept="last",
        best_step=100,
        best_mean=pytest.approx(look_by_hand(bad, ev)),
        last_step=200,
        last_mean=pytest.approx(look_by_hand(good, ev)),
        episodes=10,
        seed=ev.config.seed + 30_000,
    )
    assert ev.look["last_mean"] > ev.look["best_mean"]
    np.testing.assert_array_equal(ev.kept["q"], good)  # best.npz: the last weights
    np.testing.assert_array_equal(result.q, good)  # and the run's own final table, restored
    np.testing.assert_array_equal(ev.rows, rows)  # the evaluator's state is as it was
    np.testing.assert_array_equal(ev.best["q"], best_q)


def test_the_last_look_keeps_the_best_evaluations_weights_when_they_do_better(tmp_path):
    good, bad = q_star_and_a_table_that_never_arrives()
    ev, kind, result = end_of_a_run(good, bad, [[100, -10.0, 0, 10], [200, -20.0, 0, 10]])
    ev.last_look(kind, result)
    assert ev.look["kept"] == "best" and ev.kept is None
    assert ev.look["best_mean"] == pytest.approx(look_by_hand(good, ev))
    np.testing.assert_array_equal(result.q, bad)  # the final table is left as it was
    ev.write(tmp_path, dict(agent="tabular", env=ev.config.env, config={}))
    arrays, header = checkpoint.load(tmp_path / "best.npz")
    np.testing.assert_array_equal(arrays["q"], good)
    assert header["evaluation"]["step"] == 100 and header["last_look"]["kept"] == "best"


def test_a_tie_at_the_last_look_goes_to_the_last_weights_written_with_the_last_row(tmp_path):
    good, _ = q_star_and_a_table_that_never_arrives()
    later = good + 1.0  # another table with the same greedy policy: the same returns
    rows = [[100, -10.0, 0, 10], [200, -30.0, 0, 10], [300, -20.0, 0, 10]]
    ev, kind, result = end_of_a_run(good, later, rows)
    ev.last_look(kind, result)
    assert ev.look["best_mean"] == ev.look["last_mean"] and ev.look["kept"] == "last"
    ev.write(tmp_path, dict(agent="tabular", env=ev.config.env, config={}))
    arrays, header = checkpoint.load(tmp_path / "best.npz")
    np.testing.assert_array_equal(arrays["q"], later)
    assert header["evaluation"] == {"step": 300, "mean": -20.0, "std": 0.0, "episodes": 10}


@pytest.mark.parametrize(
    "rows, steps, look",
    [
        ([[100, -20.0, 0, 10], [200, -10.0, 0, 10]], 200, False),  # the best is the last
        ([[100, -10.0, 0, 10], [200, -10.0, 0, 10]], 200, False),  # equal: the latest
        ([[100, -20.0, 0, 10], [200, -10.0, 0, 10]], 250, True),  # trained on after it
    ],
)
def test_there_is_a_last_look_only_when_the_best_evaluation_is_not_the_final_weights(
    rows, steps, look
):
    good, bad = q_star_and_a_table_that_never_arrives()
    ev, kind, result = end_of_a_run(bad, good, rows)
    result.env_steps = steps
    ev.last_look(kind, result)
    assert (ev.look is not None) == look and (ev.kept is not None) == look


def test_a_dqn_last_look_plays_episode_i_from_seed_plus_i_for_both_and_restores_the_net():
    from qlearn.cli.agents import agent_kind

    config = dqn.DQNConfig(**DQN)
    ev = Evaluator("dqn", config)
    result = dqn.train(gym.make("CartPole-v1"), config, run=Run(watchers={"evaluation": ev}))
    ev.rows[0, 1] = ev.rows[:, 1].max() + 1.0  # as if the first evaluation had been the best
    best, final = dict(ev.best), arrays_of({"agent": result.agent})

    def by_hand(arrays):
        load_arrays({"agent": result.agent}, arrays)
        returns = []
        for i in range(ev.episodes):
            env = gym.make("CartPole-v1")
            obs, _ = env.reset(seed=config.seed + 30_000 + i)
            total, done = 0.0, False
            while not done:
                obs, r, terminated, truncated, _ = env.step(result.agent.greedy_action(obs))
                total, done = total + r, terminated or truncated
            returns.append(total)
        return np.mean(returns)

    ev.last_look(agent_kind("dqn"), result)
    for name, array in arrays_of({"agent": result.agent}).items():  # the final net, to the bit
        np.testing.assert_array_equal(array, final[name], err_msg=name)
    look = dict(ev.look)
    assert look["best_mean"] == pytest.approx(by_hand(best))
    assert look["last_mean"] == pytest.approx(by_hand(final))
    assert look["kept"] == ("last" if look["last_mean"] >= look["best_mean"] else "best")
