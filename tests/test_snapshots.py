"""qlearn/exploring/snapshots.py: the table every K episodes, each equal to the table of a
run trained for exactly that many episodes, and resumed exactly after a stop."""

import re
import shutil

import numpy as np
import pytest
import test_experiment

from qlearn import tabular
from qlearn.cli import experiment
from qlearn.cli.commands import main
from qlearn.exploring.snapshots import TableSnapshots, read_snapshots
from qlearn.harness.checkpoint import load, save
from qlearn.harness.run import Run

stop_after = test_experiment.stop_after  # the fixture that stands in for Ctrl-C
ARM = test_experiment.SETTINGS["tabular"]  # a 4x3 RobotArm, 25 episodes from random starts


def test_each_snapshot_is_the_table_of_a_run_trained_for_exactly_that_many_episodes():
    config = experiment.resolve_config("tabular", flags=ARM)
    env = experiment.agent_kind("tabular").make_env(config)
    run = Run(watchers={"snapshots": TableSnapshots(every=6)})
    result = tabular.train(env, config, run=run)
    episodes, env_steps, q, visits = read_snapshots(run.pack()[0])
    assert episodes.tolist() == [6, 12, 18, 24]
    for k, n in enumerate(episodes.tolist()):
        short = tabular.train(env, config, episodes=n)  # the reference: a run that stops at n
        np.testing.assert_array_equal(q[k], short.q.astype(np.float32), err_msg=f"episode {n}")
        np.testing.assert_array_equal(visits[k], short.visits, err_msg=f"episode {n}")
        assert env_steps[k] == short.env_steps == sum(result.lengths[:n])
    assert q.dtype == np.float32 and visits.dtype == np.int32


def test_a_stopped_run_resumed_takes_the_snapshots_the_uninterrupted_run_took(
    tmp_path,
    stop_after,
):
    config = experiment.resolve_config("tabular", flags=ARM)
    watch = {"snapshot_every": 4}
    assert experiment.start("tabular", config, tmp_path / "full", watch=watch) == 0
    steps = load(tmp_path / "full" / "checkpoint.npz")[1]["resume"]["env_steps"]
    stop_after(steps * 3 // 5)  # past a few snapshots
    assert experiment.start("tabular", config, tmp_path / "cut", watch=watch) == 130
    cut = read_snapshots(load(tmp_path / "cut" / "checkpoint.npz")[0])
    assert 0 < len(cut[0]) < 6, cut[0]
    stop_after(None)
    assert experiment.resume(tmp_path / "cut") == 0  # no flag: the run's own K
    full = read_snapshots(load(tmp_path / "full" / "checkpoint.npz")[0])
    resumed = read_snapshots(load(tmp_path / "cut" / "checkpoint.npz")[0])
    assert full[0].tolist() == [4, 8, 12, 16, 20, 24]
    for name, a, b in zip(("episodes", "env_steps", "q", "visits"), resumed, full):
        np.testing.assert_array_equal(a, b, err_msg=name)


def test_a_plain_run_takes_about_a_hundred_snapshots_and_zero_takes_none(tmp_path, capsys):
    flags = ["--env-kwargs", '{"width": 3, "height": 2, "target": [2, 1]}', "--eval-episodes", "1"]
    assert main(["train", "tabular", "--episodes", "300", "--out", tmp_path / "a", *flags]) == 0
    episodes = read_snapshots(load(tmp_path / "a" / "checkpoint.npz")[0])[0]
    assert episodes.tolist() == list(range(3, 301, 3))
    assert (
        main(["train", "tabular", "--snapshot-every", "0", "--out", tmp_path / "b", *flags]) == 0
    )
    assert read_snapshots(load(tmp_path / "b" / "checkpoint.npz")[0]) is None


def test_resume_refuses_another_k_and_snapshot_arrays_a_run_could_not_have_written(
    tmp_path, stop_after, capsys
):
    config = experiment.resolve_config("tabular", flags=ARM)
    stop_after(60)
    experiment.start("tabular", config, tmp_path / "cut", watch={"snapshot_every": 4})
    stop_after(None)
    with pytest.raises(ValueError, match="snapshot every 4 episodes, not 5"):
        experiment.resume(tmp_path / "cut", watch={"snapshot_every": 5})
    for name, junk, said in (
        ("every", np.array([4, 4]), "snapshot every=array"),
        ("env_steps", np.zeros(7, np.int64), "as long"),
        ("q", np.zeros((2, 3), np.float32), "do not fit"),
    ):
        run = tmp_path / name
        shutil.copytree(tmp_path / "cut", run)
        arrays, header = load(run / "checkpoint.npz")
        arrays[f"watcher.snapshots.{name}"] = junk
        save(run / "checkpoint.npz", arrays, **header)
        with pytest.raises(ValueError, match=said):
            experiment.resume(run)
    assert main(["train", "tabular", "--snapshot-every", "-1", "--out", tmp_path / "bad"]) == 2
    assert "--snapshot-every -1 must be a positive integer" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


class FakeRun:
    """What the watcher reads of a Run: the table, the returns so far, the env steps, the
    components (visits, and Double Q-learning's second table)."""

    def __init__(self, shape=(2, 3), q2=None):
        self.agent, self.returns, self.env_steps = np.zeros(shape), [], 0
        self.components = {"q": self.agent, "visits": np.zeros(shape, np.int64)}
        if q2 is not None:
            self.components["q2"] = q2

    def episode(self, steps=3):
        self.agent += 1.0
        self.components["visits"] += 1
        self.returns.append(0.0)
        self.env_steps += steps


def test_about_a_hundred_snapshots_over_the_run_and_one_per_episode_under_two_hundred():
    from qlearn.exploring.snapshots import default_every

    # episodes // 100, at least 1: worked by hand
    cases = {1: 1, 99: 1, 100: 1, 199: 1, 200: 2, 299: 2, 500: 5, 20_000: 200}
    assert {n: default_every(n) for n in cases} == cases


def test_a_snapshot_after_every_kth_episode_holds_its_episode_steps_table_and_visits():
    run, watcher = FakeRun(), TableSnapshots(every=3)
    for _ in range(10):
        run.episode(steps=5)
        watcher.after_episode(run)
    state = watcher.state()
    assert state["every"].shape == () and int(state["every"]) == 3
    assert state["episodes"].tolist() == [3, 6, 9]
    assert state["env_steps"].tolist() == [15, 30, 45]
    np.testing.assert_array_equal(state["q"][:, 0, 0], [3.0, 6.0, 9.0])
    np.testing.assert_array_equal(state["visits"][:, 1, 2], [3, 6, 9])
    assert state["q"].dtype == np.float32 and state["visits"].dtype == np.int32
    assert state["q"].shape == state["visits"].shape == (3, 2, 3)
    # kept in float32 and int32 meanwhile: 4 bytes a value, half of the float64 table's
    assert [a.nbytes for a in watcher.q + watcher.visits] == [6 * 4] * 6


def test_a_snapshot_is_a_copy_not_a_view_of_the_table_that_goes_on_learning():
    run, watcher = FakeRun(shape=(1, 1)), TableSnapshots(every=1)
    run.agent = run.agent.astype(np.float32)  # astype to float32 of a float32 is a copy too
    run.components["visits"] = run.components["visits"].astype(np.int32)
    run.episode()
    watcher.after_episode(run)
    run.episode()
    assert watcher.state()["q"].ravel().tolist() == [1.0]
    assert watcher.state()["visits"].ravel().tolist() == [1]


def test_no_snapshot_yet_is_empty_arrays_of_the_snapshots_types():
    state = TableSnapshots(every=7).state()
    assert int(state["every"]) == 7
    for key, dtype in (("episodes", np.int64), ("env_steps", np.int64)):
        assert state[key].shape == (0,) and state[key].dtype == dtype
    for key, dtype in (("q", np.float32), ("visits", np.int32)):
        assert state[key].shape == (0,) and state[key].dtype == dtype


def test_double_q_learning_is_snapshot_as_the_mean_of_its_two_tables():
    q2 = np.full((2, 3), 5.0)
    run, watcher = FakeRun(q2=q2), TableSnapshots(every=1)
    run.episode()
    watcher.after_episode(run)
    np.testing.assert_array_equal(watcher.state()["q"][0], np.full((2, 3), 3.0))  # (1 + 5) / 2
    run = FakeRun(q2=np.zeros(0))  # an empty second table: not Double Q-learning
    watcher = TableSnapshots(every=1)
    run.episode()
    watcher.after_episode(run)
    np.testing.assert_array_equal(watcher.state()["q"][0], np.ones((2, 3)))


def test_snapshots_stop_once_one_more_would_pass_max_bytes(monkeypatch):
    from qlearn.exploring import snapshots

    monkeypatch.setattr(snapshots, "MAX_BYTES", 3 * 6 * 8)  # three tables of 6 float64s
    run, watcher = FakeRun(), TableSnapshots(every=1)
    for _ in range(5):
        run.episode()
        watcher.after_episode(run)
    assert watcher.state()["episodes"].tolist() == [1, 2, 3]
    monkeypatch.setattr(snapshots, "MAX_BYTES", 3 * 6 * 8 - 1)
    run, watcher = FakeRun(), TableSnapshots(every=1)
    for _ in range(5):
        run.episode()
        watcher.after_episode(run)
    assert watcher.state()["episodes"].tolist() == [1, 2]


@pytest.mark.parametrize("every", [0, -1, 1.0, True, "2", None])
def test_every_that_is_not_a_positive_integer_is_refused_naming_it(every):
    with pytest.raises(ValueError, match=rf"--snapshot-every {re.escape(repr(every))} must"):
        TableSnapshots(every)


def test_an_every_of_numpys_integer_is_kept_as_a_python_int():
    watcher = TableSnapshots(np.int64(4))
    assert watcher.every == 4 and type(watcher.every) is int and watcher.chosen is True


def test_resumed_snapshots_of_another_table_shape_are_refused_naming_both():
    run, watcher = FakeRun(), TableSnapshots(every=1)
    run.episode()
    watcher.after_episode(run)
    other = FakeRun(shape=(3, 2))
    other.episode()
    with pytest.raises(ValueError, match=r"shape \(2, 3\); this run's is \(3, 2\)"):
        watcher.after_episode(other)


def snapshot_arrays(n=2, every=3, shape=(2, 3)):
    return {
        "every": np.array(every, np.int64),
        "episodes": np.arange(1, n + 1, dtype=np.int64) * every,
        "env_steps": np.arange(1, n + 1, dtype=np.int64) * 10,
        "q": np.arange(n * 6, dtype=np.float64).reshape(n, *shape),
        "visits": np.arange(n * 6, dtype=np.int64).reshape(n, *shape),
    }


def test_loaded_snapshots_go_on_where_they_stopped_in_the_snapshots_types():
    watcher = TableSnapshots(every=1, chosen=False)
    watcher.load_state(snapshot_arrays())
    assert watcher.every == 3 and type(watcher.every) is int
    assert watcher.episodes == [3, 6] and watcher.env_steps == [10, 20]
    assert [q.dtype for q in watcher.q] == [np.float32] * 2
    assert [v.dtype for v in watcher.visits] == [np.int32] * 2
    np.testing.assert_array_equal(watcher.q[1], np.arange(6, 12).reshape(2, 3))
    np.testing.assert_array_equal(watcher.visits[0], np.arange(6).reshape(2, 3))
    run = FakeRun()
    for _ in range(9):
        run.episode()
        watcher.after_episode(run)
    assert watcher.state()["episodes"].tolist() == [3, 6, 3, 6, 9]
    empty = TableSnapshots(every=2)
    empty.load_state(snapshot_arrays(n=0, every=2))
    assert empty.q == [] and empty.visits == [] and empty.episodes == []
    empty.load_state({})  # a checkpoint from before snapshots: none, and no error
    assert empty.every == 2 and empty.q == []
    none = snapshot_arrays(every=2)
    none["episodes"], none["env_steps"] = np.zeros(0, np.int64), np.zeros(0, np.int64)
    empty.load_state(none)  # no episodes: no snapshots, whatever tables are beside them
    assert empty.q == [] and empty.visits == [] and empty.every == 2
    every_episode = TableSnapshots(every=1)  # the smallest K is a K
    every_episode.load_state(snapshot_arrays(every=1))
    assert every_episode.episodes == [1, 2]


LONG = "^snapshot episodes and env_steps must be integer lists, as long$"


@pytest.mark.parametrize(
    "junk, said",
    [
        ({"every": np.array(0, np.int64)}, r"every=array\(0\) must be one integer >= 1"),
        ({"every": np.array(3.0)}, "must be one integer"),
        ({"every": np.array([3])}, "must be one integer"),
        ({"episodes": np.array([[3, 6]])}, LONG),
        ({"episodes": np.array([[3], [6]])}, LONG),  # as long, but 2-D
        ({"episodes": np.array([[3, 6]]), "env_steps": np.array([10])}, "as long"),
        ({"episodes": np.array([3.0, 6.0])}, LONG),
        ({"env_steps": np.array([10.0, 20.0])}, LONG),
        ({"env_steps": np.array([10])}, LONG),
        ({"q": np.zeros((3, 2, 3))}, r"shapes \(3, 2, 3\), \(2, 2, 3\) do not fit 2"),
        ({"visits": np.zeros((2, 3, 2), np.int64)}, r"\(2, 2, 3\), \(2, 3, 2\) do not fit 2"),
        ({"q": np.zeros((2, 6)), "visits": np.zeros((2, 6), np.int64)}, "do not fit"),
    ],
)
def test_snapshot_arrays_a_run_could_not_have_written_are_refused_saying_what(junk, said):
    with pytest.raises(ValueError, match=said):
        TableSnapshots(every=1, chosen=False).load_state(snapshot_arrays() | junk)


def test_a_chosen_every_must_be_the_runs_own_and_an_unchosen_one_takes_it():
    with pytest.raises(ValueError, match="every 3 episodes, not 4; leave out --snapshot-every"):
        TableSnapshots(every=4).load_state(snapshot_arrays())
    TableSnapshots(every=3).load_state(snapshot_arrays())  # the same K: fine
    watcher = TableSnapshots(every=4, chosen=False)
    watcher.load_state(snapshot_arrays())
    assert watcher.every == 3


def test_read_snapshots_gives_the_checkpoints_arrays_or_none_and_refuses_another_table():
    arrays = {f"watcher.snapshots.{k}": v for k, v in snapshot_arrays().items()}
    arrays["q"] = np.zeros((2, 3))
    episodes, env_steps, q, visits = read_snapshots(arrays)
    assert episodes.tolist() == [3, 6] and env_steps.tolist() == [10, 20]
    assert q is arrays["watcher.snapshots.q"] and visits is arrays["watcher.snapshots.visits"]
    del arrays["q"]  # no table of its own to check against: read as they are
    assert read_snapshots(arrays)[0].tolist() == [3, 6]
    arrays["q"] = np.zeros((3, 2))
    with pytest.raises(ValueError, match=r"tables of shape \(2, 3\), the run \(3, 2\)"):
        read_snapshots(arrays)
    assert read_snapshots({"q": np.zeros((2, 3))}) is None
    assert read_snapshots({k: v for k, v in snapshot_arrays(n=0).items()}) is None
    empty = {f"watcher.snapshots.{k}": v for k, v in snapshot_arrays(n=0).items()}
    assert read_snapshots(empty) is None
