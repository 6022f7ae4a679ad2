"""qlearn/harness/run.py: the hooks both loops share, and exact resume through the API.

A run is cut by ``stop()`` at a step the test chooses (``stop`` is polled once per env step,
so "the k-th poll" is "after env step k"), resumed from its snapshot with a fresh env, and
compared array by array with the same run never cut: mid-episode, after learning started,
with n-step transitions pending, with and without prioritized replay, tabular and DQN.
"""

import copy

import gymnasium as gym
import numpy as np
import pytest

import qlearn  # noqa: F401  (registers qlearn/RobotArm-v0)
import qlearn.harness.run as run_module
from qlearn import dqn, tabular
from qlearn.harness.run import ResumeError, Run, TrainingDiverged, arrays_of, load_arrays


def stop_after(k):
    """A ``stop()`` that says yes on its k-th poll, i.e. after env step k of this call."""
    polls = []

    def stop():
        polls.append(None)
        return len(polls) == k

    return stop


def assert_same_arrays(mine, reference, what):
    assert sorted(mine) == sorted(reference), f"{what}: {sorted(mine)} vs {sorted(reference)}"
    for name in reference:
        np.testing.assert_array_equal(
            np.asarray(mine[name]),
            np.asarray(reference[name]),
            err_msg=f"{what}: {name} (resumed vs uncut)",
        )


def assert_same_snapshot(mine, reference):
    assert_same_arrays(mine[0], reference[0], "snapshot arrays")
    assert mine[1] == reference[1], f"snapshot meta: {mine[1]} vs {reference[1]}"


# -- DQN --------------------------------------------------------------------------------------
DQN_SETTINGS = dict(
    steps=400,
    learning_starts=100,
    train_every=25,
    gradient_steps=4,
    batch_size=16,
    n_step=5,
    hidden=[16],
    target_update_every=50,
    buffer_size=1000,
    epsilon="linear(1.0, 0.1, 300)",
    eval_episodes=1,
)
CUT, LATER = 237, 331  # a mid-episode step after learning started, and a later one


def cartpole():
    return gym.make("CartPole-v1")


def dqn_final_arrays(result):
    return (
        result.agent.state()
        | {f"buffer.{k}": v for k, v in result.buffer.state().items()}
        | {
            "returns": np.array(result.returns),
            "lengths": np.array(result.lengths),
            "losses": np.array(result.losses),
            "env_steps": np.array(result.env_steps),
        }
    )


RAINBOW_VARIANTS = {  # noisy nets draw noise from the run's generator, which a snapshot keeps
    "noisy-c51-prioritized": dict(noisy=True, distributional="c51", prioritized=True, atoms=11),
    "qr-double-dueling": dict(distributional="qr", double=True, dueling=True, quantiles=5),
    "noisy-double": dict(noisy=True, double=True),
}


@pytest.mark.parametrize("variant", RAINBOW_VARIANTS)
def test_rainbow_variants_cut_mid_episode_resume_exactly(variant):
    settings = DQN_SETTINGS | RAINBOW_VARIANTS[variant]
    if settings.get("noisy"):
        del settings["epsilon"]  # noisy networks refuse an epsilon schedule
    test_dqn_cut_mid_episode_with_n_step_pending_resumes_exactly(None, settings)


@pytest.mark.parametrize("prioritized", [False, True], ids=["uniform", "prioritized"])
def test_dqn_cut_mid_episode_with_n_step_pending_resumes_exactly(prioritized, settings=None):
    settings = settings or DQN_SETTINGS | {"prioritized": prioritized}
    config = dqn.DQNConfig(**settings)
    prioritized = config.prioritized
    uncut = dqn.train(cartpole(), config, seed=3)
    uncut_later = dqn.train(cartpole(), config, seed=3, run=Run(stop=stop_after(LATER))).snapshot

    cut = dqn.train(cartpole(), config, seed=3, run=Run(stop=stop_after(CUT)))
    arrays, meta = cut.snapshot
    # The cut is where resume is hard, or the test proves little:
    assert meta["env_steps"] == cut.env_steps == CUT
    assert len(arrays["episode_actions"]) > 0, "cut at an episode boundary"
    assert len(arrays["window.action"]) > 0, "no n-step transitions pending"
    assert len(arrays["losses"]) > 0, "learning had not started"
    if prioritized:
        assert float(arrays["buffer.max_priority"]) > 1.0, "max_priority still at its start"

    resumed_later = dqn.train(
        cartpole(), config, seed=3, run=Run(resume=cut.snapshot, stop=stop_after(LATER - CUT))
    ).snapshot
    assert_same_snapshot(resumed_later, uncut_later)
    resumed = dqn.train(cartpole(), config, seed=3, run=Run(resume=resumed_later))
    assert resumed.snapshot is None and resumed.env_steps == config.steps
    assert_same_arrays(dqn_final_arrays(resumed), dqn_final_arrays(uncut), "final result")


# -- tabular ------------------------------------------------------------------------------------
TABULAR_SETTINGS = dict(
    env_kwargs={"width": 5, "height": 4, "target": [4, 3], "start": None, "max_steps": 25},
    episodes=30,
    alpha="log(0.1, 5)",
    epsilon="log(0.05, 5)",
    gamma=0.9,
)


def robot_arm():
    return gym.make("qlearn/RobotArm-v0", **TABULAR_SETTINGS["env_kwargs"])


def tabular_final_arrays(result):
    return {
        "q": result.q,
        "visits": result.visits,
        "returns": np.array(result.returns),
        "lengths": np.array(result.lengths),
        "env_steps": np.array(result.env_steps),
    }


@pytest.mark.parametrize("cut", [3, 151], ids=["first episode", "later episode"])
def test_tabular_cut_mid_episode_resumes_exactly(cut):
    # The first episode is replayed from the seed, a later one from the env's saved
    # generator state: two paths through Run._restore.
    config = tabular.TabularConfig(**TABULAR_SETTINGS)
    uncut = tabular.train(robot_arm(), config, seed=5)
    later = cut + 40
    uncut_later = tabular.train(
        robot_arm(), config, seed=5, run=Run(stop=stop_after(later))
    ).snapshot
    first = tabular.train(robot_arm(), config, seed=5, run=Run(stop=stop_after(cut)))
    arrays, meta = first.snapshot
    assert meta["env_steps"] == cut and len(arrays["episode_actions"]) > 0
    assert (len(arrays["returns"]) == 0) == (cut == 3)
    resumed_later = tabular.train(
        robot_arm(), config, seed=5, run=Run(resume=first.snapshot, stop=stop_after(later - cut))
    ).snapshot
    assert_same_snapshot(resumed_later, uncut_later)
    resumed = tabular.train(robot_arm(), config, seed=5, run=Run(resume=resumed_later))
    assert_same_arrays(tabular_final_arrays(resumed), tabular_final_arrays(uncut), "final result")


# -- tabular: planning, n-step windows and traces ---------------------------------------------
# Each family keeps state beyond the table (the model and its visited pairs, the priority
# queue, the n-step window, the traces); cut where that state is under way, it must resume
# to the bit. RobotArm's (x, y) states also exercise the flat view planning works on.
FAMILIES = {  # name: (settings, a step where the state is under way, mid-episode)
    "dyna_q": (dict(algorithm="dyna_q", planning_steps=5), 151),
    "prioritized_sweeping": (
        dict(algorithm="prioritized_sweeping", planning_steps=5, theta=0.0),
        151,
    ),
    "n_step_sarsa": (dict(algorithm="n_step_sarsa", n=4), 151),
    "tree_backup": (dict(algorithm="tree_backup", n=3), 151),
    "sarsa_lambda replacing": (dict(algorithm="sarsa_lambda", lam=0.8, trace="replacing"), 151),
    # Watkins's traces are cut at every exploratory action, so often empty mid-episode
    "watkins_q_lambda dutch": (dict(algorithm="watkins_q_lambda", lam=0.9, trace="dutch"), 158),
}


def under_way(family, arrays, cut):
    """What must be in flight at the cut for the resume to prove anything."""
    if family == "dyna_q":  # planning has started: more updates than real steps
        return int(arrays["updates"][0]) > cut and int(arrays["planner.model.n_seen"]) > 1
    if family == "prioritized_sweeping":  # pairs wait in the queue
        return int(arrays["updates"][0]) > 0 and arrays["planner.queue.priority"].any()
    if family in ("n_step_sarsa", "tree_backup"):  # steps wait in the window
        return len(arrays["window.action"]) > 0
    return bool(arrays["z"].any())  # the traces of this episode


@pytest.mark.parametrize("family", FAMILIES)
def test_planning_n_step_and_trace_runs_cut_mid_episode_resume_exactly(family):
    settings, cut = FAMILIES[family]
    config, later = tabular.TabularConfig(**TABULAR_SETTINGS | settings), cut + 40
    uncut = tabular.train(robot_arm(), config, seed=5)
    uncut_later = tabular.train(
        robot_arm(), config, seed=5, run=Run(stop=stop_after(later))
    ).snapshot
    first = tabular.train(robot_arm(), config, seed=5, run=Run(stop=stop_after(cut)))
    arrays, meta = first.snapshot
    assert meta["env_steps"] == cut and len(arrays["episode_actions"]) > 0, "not mid-episode"
    assert under_way(family, arrays, cut), f"{family}: nothing under way at the cut"
    resumed_later = tabular.train(
        robot_arm(), config, seed=5, run=Run(resume=first.snapshot, stop=stop_after(later - cut))
    ).snapshot
    assert_same_snapshot(resumed_later, uncut_later)  # every array: q, planner, window, z
    resumed = tabular.train(robot_arm(), config, seed=5, run=Run(resume=resumed_later))
    assert_same_arrays(tabular_final_arrays(resumed), tabular_final_arrays(uncut), "final result")


def test_dyna_q_plus_cut_after_the_blocking_maze_changed_resumes_exactly():
    # The maze's clock is env state (a component of the run, "world"): cut after the change
    # at step 150 and mid-episode, the resumed run must see the changed maze and the model's
    # stale entries, and end as the uncut one did.
    def maze():
        return gym.make("qlearn/BlockingMaze-v0", change_at=150, max_steps=40)

    config = tabular.TabularConfig(
        algorithm="dyna_q_plus", planning_steps=5, kappa=1e-3, episodes=12, alpha="1.0",
        gamma=0.95, epsilon="0.1",
    )  # fmt: skip
    uncut = tabular.train(maze(), config, seed=3)
    first = tabular.train(maze(), config, seed=3, run=Run(stop=stop_after(220)))
    arrays, _ = first.snapshot
    assert len(arrays["episode_actions"]) > 0 and int(arrays["world.steps_at_reset"]) > 150
    resumed = tabular.train(maze(), config, seed=3, run=Run(resume=first.snapshot))
    assert uncut.env_steps > 220
    assert_same_arrays(tabular_final_arrays(resumed), tabular_final_arrays(uncut), "final result")


# -- the hooks ----------------------------------------------------------------------------------
def test_stop_and_callback_are_called_once_per_env_step():
    polls, seen = [], []
    result = tabular.train(
        robot_arm(),
        tabular.TabularConfig(**TABULAR_SETTINGS),
        seed=0,
        run=Run(
            stop=lambda: polls.append(None) or False, callback=lambda step, q: seen.append(step)
        ),
    )
    assert result.env_steps == sum(result.lengths) and result.snapshot is None
    assert len(polls) == result.env_steps
    assert seen == list(range(1, result.env_steps + 1))


class Tally:
    """A watcher that keeps, in its state, the step counts it saw at each episode end and a
    sum of the Q-table at every step: a stand-in for periodic evaluation."""

    def __init__(self):
        self.ends, self.q_sum = [], 0.0

    def after_step(self, run):
        self.q_sum += float(run.agent.sum())

    def after_episode(self, run):
        self.ends.append(run.env_steps)

    def state(self):
        return {"ends": np.array(self.ends, np.int64), "q_sum": np.array(self.q_sum)}

    def load_state(self, arrays):
        self.ends, self.q_sum = arrays["ends"].tolist(), float(arrays["q_sum"])


def test_watchers_see_every_step_and_episode_and_resume_where_they_were():
    config = tabular.TabularConfig(**TABULAR_SETTINGS)
    uncut = Tally()
    result = tabular.train(robot_arm(), config, seed=2, run=Run(watchers={"tally": uncut}))
    assert uncut.ends == np.cumsum(result.lengths).tolist()  # one call per episode, in order
    first = tabular.train(
        robot_arm(), config, seed=2, run=Run(stop=stop_after(100), watchers={"tally": Tally()})
    )
    arrays, _ = first.snapshot
    assert {"watcher.tally.ends", "watcher.tally.q_sum"} <= set(arrays)
    resumed = Tally()
    tabular.train(
        robot_arm(), config, seed=2, run=Run(resume=first.snapshot, watchers={"tally": resumed})
    )
    assert resumed.ends == uncut.ends and resumed.q_sum == uncut.q_sum  # to the bit


def test_progress_reports_every_episode_end():
    infos = []
    result = tabular.train(
        robot_arm(),
        tabular.TabularConfig(**TABULAR_SETTINGS),
        seed=1,
        run=Run(progress=infos.append),
    )
    assert [i["episode"] for i in infos] == list(range(1, 31))
    assert [i["return"] for i in infos] == result.returns
    assert [i["length"] for i in infos] == result.lengths
    assert [i["env_steps"] for i in infos] == np.cumsum(result.lengths).tolist()
    eps = tabular.parse(TABULAR_SETTINGS["epsilon"])
    assert [i["epsilon"] for i in infos] == [eps(e) for e in range(30)]


def test_snapshots_keep_the_history_dtypes_even_when_empty():
    # The checkpoint format: after step 1 no episode has ended; at the end of the first
    # episode no action of the next one has been taken.
    config = tabular.TabularConfig(**TABULAR_SETTINGS)
    first_length = tabular.train(robot_arm(), config, seed=0).lengths[0]
    dtypes = {
        "returns": np.float64,
        "lengths": np.int64,
        "losses": np.float64,
        "episode_actions": np.int64,
    }
    for k, empty in (
        (1, ("returns", "lengths", "losses")),
        (first_length, ("losses", "episode_actions")),
    ):
        arrays, _ = tabular.train(
            robot_arm(), config, seed=0, run=Run(stop=stop_after(k))
        ).snapshot
        assert {name: arrays[name].dtype for name in dtypes} == dtypes, (k, arrays)
        assert all(arrays[name].size == 0 for name in empty), (k, arrays)


def test_a_resumed_run_cut_again_in_the_same_episode_keeps_its_actions():
    config = tabular.TabularConfig(**TABULAR_SETTINGS)
    uncut = tabular.train(robot_arm(), config, seed=6, run=Run(stop=stop_after(45))).snapshot
    first = tabular.train(robot_arm(), config, seed=6, run=Run(stop=stop_after(44))).snapshot
    assert len(first[0]["episode_actions"]) >= 2
    again = tabular.train(robot_arm(), config, seed=6, run=Run(resume=first, stop=stop_after(1)))
    assert_same_snapshot(again.snapshot, uncut)


def test_the_snapshot_is_a_copy_not_a_view_of_the_live_arrays():
    result = tabular.train(
        robot_arm(),
        tabular.TabularConfig(**TABULAR_SETTINGS),
        seed=0,
        run=Run(stop=stop_after(60)),
    )
    arrays, _ = result.snapshot
    np.testing.assert_array_equal(arrays["q"], result.q)
    result.q[...] = 123.0
    assert not np.any(arrays["q"] == 123.0)


def test_snapshot_holds_history_step_count_and_the_episode_so_far():
    env = robot_arm()
    result = tabular.train(
        env, tabular.TabularConfig(**TABULAR_SETTINGS), seed=2, run=Run(stop=stop_after(80))
    )
    arrays, meta = result.snapshot
    np.testing.assert_array_equal(arrays["returns"], result.returns)
    np.testing.assert_array_equal(arrays["lengths"], result.lengths)
    assert meta["env_steps"] == 80 == sum(result.lengths) + len(arrays["episode_actions"])
    assert arrays["episode_actions"].dtype == np.int64
    assert set(arrays["episode_actions"].tolist()) <= {0, 1, 2, 3}


class Counter:
    """A component with ``state()`` / ``load_state()``, as a replay buffer is."""

    def __init__(self, n=0):
        self.n = n

    def state(self):
        return {"n": np.array(self.n)}

    def load_state(self, arrays):
        self.n = int(arrays["n"])


def test_arrays_of_and_load_arrays_round_trip_arrays_and_objects():
    table, counter = np.arange(6.0).reshape(2, 3), Counter(7)
    arrays = arrays_of({"table": table, "counter": counter})
    assert sorted(arrays) == ["counter.n", "table"]
    fresh_table, fresh_counter = np.zeros((2, 3)), Counter()
    load_arrays({"table": fresh_table, "counter": fresh_counter}, arrays)
    np.testing.assert_array_equal(fresh_table, table)
    assert fresh_counter.n == 7


def test_load_arrays_refuses_a_missing_or_misshapen_array():
    with pytest.raises(
        ValueError,
        match=r"saved q does not fit: it has shape \(2, 3\), "
        r"needs \(3, 3\)",
    ):
        load_arrays({"q": np.zeros((3, 3))}, {"q": np.zeros((2, 3))})
    with pytest.raises(ValueError, match=r"saved q does not fit: it has shape None"):
        load_arrays({"q": np.zeros((3, 3))}, {"visits": np.zeros((3, 3))})


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_a_non_finite_loss_raises_with_the_step_and_keeps_the_run(bad):
    run = Run()
    run.record(0, 1.0)
    run.record(1, 1.0)
    run.record_loss(0.5)
    with pytest.raises(
        TrainingDiverged,
        match=f"the loss became {bad} at env step 2 "
        r"\(gradient step 2\); hint",
    ) as e:
        run.record_loss(bad, "; hint")
    assert e.value.result is run and run.losses == [0.5]
    with pytest.raises(TrainingDiverged, match=r"became nan at env step 2 \(gradient step 2\)$"):
        run.record_loss(float("nan"))  # no hint: nothing appended
    run.check_finite(1e300)  # large but finite is fine
    with pytest.raises(TrainingDiverged, match="^the TD error became nan at env step 2$"):
        run.check_finite(float("nan"), what="TD error")


def test_record_sums_the_episode_return_and_end_episode_resets_it():
    env = robot_arm()
    run = Run()
    _, obs = run.start(env, 0, rng=np.random.default_rng(0))
    for action, reward in ((1, -2.0), (0, -1.5)):
        run.record(action, reward)
    run.end_episode(env)
    run.record(3, -4.0)
    run.end_episode(env)
    assert run.returns == [-3.5, -4.0] and run.lengths == [2, 1] and run.env_steps == 3
    assert run.actions == [] and run.episode_return == 0.0


# -- the hooks, one call at a time ----------------------------------------------------------
def started(env=None, **options):
    """A Run started on a RobotArm with a Q-table (its agent) and one more array."""
    env = robot_arm() if env is None else env
    run, q = Run(**options), np.zeros((5, 4, 4))
    run.start(env, 0, rng=np.random.default_rng(0), q=q, other=np.zeros(2))
    return run, q, env


def test_a_watcher_sees_each_step_with_its_reward_before_the_callback_sees_the_agent():
    events = []

    class Look:
        def after_step(self, run):
            events.append(("step", run.env_steps, run.reward))

        def after_episode(self, run):
            events.append(("episode", run.env_steps, run.returns[-1]))

    def callback(step, agent):
        events.append(("callback", step, agent))

    run, q, env = started(watchers={"look": Look(), "idle": object()}, callback=callback)
    run.record(2, -1.5)
    assert run.should_stop() is False
    run.record(1, -0.5)
    assert run.should_stop() is False
    run.end_episode(env)
    assert events == [
        ("step", 1, -1.5),
        ("callback", 1, q),
        ("step", 2, -0.5),
        ("callback", 2, q),
        ("episode", 2, -2.0),
    ]
    assert events[1][2] is q  # the first component itself, not a copy


def test_a_watcher_that_sets_stop_run_stops_the_run_at_the_end_of_that_step():
    class Pruner:
        stop_run = False

    pruner = Pruner()
    run, _, _ = started(watchers={"quiet": object(), "pruner": pruner})
    run.record(0, -1.0)
    assert run.should_stop() is False and run.snapshot is None
    pruner.stop_run = True
    run.record(3, -1.0)
    assert run.should_stop() is True
    arrays, meta = run.snapshot
    assert meta["env_steps"] == 2 and arrays["episode_actions"].tolist() == [0, 3]


class Clock:
    """Stands in for the time module: ``monotonic()`` is whatever the test set."""

    def __init__(self, now):
        self.now = now

    def monotonic(self):
        return self.now


def test_a_snapshot_is_saved_every_sixty_seconds_of_training_by_default(monkeypatch):
    clock = Clock(1000.0)
    monkeypatch.setattr(run_module, "time", clock)
    saved = []
    run, _, _ = started(save=saved.append)
    for now, count in ((1059.9, 0), (1060.0, 1), (1119.9, 1), (1120.0, 2), (1121.0, 2)):
        clock.now = now
        run.record(1, -1.0)
        assert run.should_stop() is False
        assert len(saved) == count, (now, len(saved))
    assert [meta["env_steps"] for _, meta in saved] == [2, 4]  # the step each was taken at
    assert saved[1][0]["episode_actions"].tolist() == [1, 1, 1, 1]
    unsaved, _, _ = started()  # no save: nothing to call however long it runs
    clock.now = 5000.0
    unsaved.record(1, -1.0)
    assert unsaved.should_stop() is False


def test_the_history_is_float64_whatever_type_the_rewards_and_losses_come_in():
    # a float32 reward added to 0.0 stays float32 under NumPy 2, as a float32 net's loss is
    run, _, env = started(stop=lambda: True)
    run.record(0, np.float32(-1.25))
    run.record_loss(np.float32(0.5))
    run.end_episode(env)
    run.record(1, np.float32(-1.0))
    assert run.should_stop() is True
    arrays, _ = run.snapshot
    assert (arrays["returns"].dtype, arrays["losses"].dtype) == (np.float64, np.float64)
    assert arrays["returns"].tolist() == [-1.25] and arrays["losses"].tolist() == [0.5]


def test_the_snapshot_replays_the_first_episode_from_its_seed_and_later_ones_from_the_env_state():
    run, _, env = started()
    run.record(0, -1.0)
    _, meta = run.pack()
    assert meta["first_seed"] == 0 and meta["env_rng"] is None
    before = copy.deepcopy(env.unwrapped.np_random.bit_generator.state)
    run.end_episode(env)
    _, meta = run.pack()
    assert meta["first_seed"] is None and meta["env_rng"] == before


def test_a_resume_state_that_does_not_fit_is_a_resume_error_naming_what():
    run, _, _ = started(stop=lambda: True)
    run.record(0, -1.0)
    run.should_stop()
    arrays, meta = run.snapshot
    del arrays["q"]
    with pytest.raises(ResumeError) as e:
        started(resume=(arrays, meta))
    assert str(e.value) == (
        "resume state: the saved q does not fit: it has shape None, needs (5, 4, 4)"
    )
