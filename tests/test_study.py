"""qlearn/tuning/study.py: the study's bookkeeping in this process (a dead worker's trial, the
queue of cut trials, the seeds of two workers) and the pruner's periodic evaluations."""

import fcntl
import os
import socket
import subprocess
import sys
import threading

import pytest

optuna = pytest.importorskip("optuna", reason="tune needs the [tune] extra (Optuna)")

from qlearn.tuning import study as studies  # noqa: E402

# A study asked by hand (not through optimize) is told that heartbeats are for optimize.
pytestmark = pytest.mark.filterwarnings("ignore:Heartbeat of storage is supposed")


def test_pruning_stops_trials_below_the_median(monkeypatch):
    # The pruner's eyes by hand: evaluations 1, 2, 3... reported at every tenth of the
    # budget, and a trial told to stop stops at that point.
    reported = []

    class Trial:
        def report(self, value, step):
            reported.append((step, value))

        def should_prune(self):
            return len(reported) == 3

    class FakeRun:
        env_steps, returns = 0, []

    watcher = studies.Pruning(Trial(), lambda run: len(reported) + 1.0, 10, "env_steps", 100)
    run = FakeRun()
    for step in range(1, 101):
        run.env_steps = step
        watcher.after_step(run)
        if watcher.stop_run:
            break
    assert reported == [(1, 1.0), (2, 2.0), (3, 3.0)]  # Optuna's step: the evaluation's number
    assert watcher.pruned_at == 30 and run.env_steps == 30
    assert watcher.scores == [(10, 1.0), (20, 2.0), (30, 3.0)]


def test_a_trial_below_every_other_is_pruned_at_its_third_evaluation_not_before(tmp_path):
    # Optuna's MedianPruner is the reference: n_warmup_steps=3 allows pruning from the
    # third intermediate value on, so the step reported must count evaluations (reported
    # in env steps, 10,000 is past any warmup of 3 and a slow starter died at its first).
    study = studies.load(
        studies.open_storage(f"sqlite:///{tmp_path / 's.db'}"), "s", seed=0, n_startup_trials=1
    )

    class FakeRun:
        env_steps, returns = 0, []

    def watched(trial, score):
        watcher = studies.Pruning(trial, lambda run: score, 10_000, "env_steps", 100_000)
        run = FakeRun()
        while not watcher.stop_run and run.env_steps < 100_000:
            run.env_steps += 1
            watcher.after_step(run)
        return watcher

    good = study.ask()
    assert len(watched(good, -100.0).scores) == 9  # the first trial: never pruned
    study.tell(good, -100.0)
    low = watched(study.ask(), -500.0)
    assert low.pruned_at == 30_000 and len(low.scores) == 3


def dead_pid():
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid  # gone, and not reused this soon


def test_recover_fails_a_dead_workers_trial_and_queues_it_again_once(tmp_path):
    storage = studies.open_storage(f"sqlite:///{tmp_path / 's.db'}")
    study = studies.load(storage, "s", seed=0)
    host = socket.gethostname()
    for pid in (dead_pid(), os.getpid()):  # a dead worker's trial, and a live one's
        trial = study.ask({"alpha": optuna.distributions.FloatDistribution(0.01, 1.0)})
        trial.set_user_attr("pid", pid)
        trial.set_user_attr("host", host)
    done_trial = study.ask()
    study.tell(done_trial, 1.5)
    assert studies.recover(study) == 1
    first, live, finished, queued = study.get_trials(deepcopy=False)
    assert first.state.name == "FAIL" and first.user_attrs["cut"] is True
    assert live.state.name == "RUNNING"  # its worker (this process) is alive
    assert finished.state.name == "COMPLETE"
    assert queued.state.name == "WAITING" and queued.user_attrs["repeats"] == first.number
    assert studies.recover(study) == 0  # queued once, not again
    assert studies.counts(study) == {"FAIL": 1, "RUNNING": 1, "COMPLETE": 1, "WAITING": 1}
    assert studies.done(study) == 1
    again = study.ask({"alpha": optuna.distributions.FloatDistribution(0.01, 1.0)})
    assert again.number == queued.number and again.params == first.params  # the same settings


def test_a_failed_trial_that_was_not_cut_is_not_queued_again(tmp_path):
    # A trial whose settings made it fail (it diverged) would only fail again.
    study = studies.load(studies.open_storage(f"sqlite:///{tmp_path / 's.db'}"), "s", seed=0)
    trial = study.ask()
    study.tell(trial, state=optuna.trial.TrialState.FAIL)
    assert studies.recover(study) == 0 and studies.counts(study) == {"FAIL": 1}


def test_the_origin_of_a_repeat_is_the_trial_it_repeats_and_its_seed_follows():
    class Trial:
        number, user_attrs = 9, {"repeats": 4}

    assert studies.origin(Trial()) == 4
    Trial.user_attrs = {}
    assert studies.origin(Trial()) == 9


def test_two_workers_draw_different_first_trials_and_pruning_can_be_off(tmp_path):
    storage = studies.open_storage(f"sqlite:///{tmp_path / 's.db'}")
    space = {"x": optuna.distributions.FloatDistribution(0.0, 1.0)}
    a = studies.load(storage, "s", seed=3, worker=0).ask(space).params
    b = studies.load(storage, "s", seed=3, worker=1).ask(space).params
    assert a != b  # seeded seed + worker, not both seed
    assert isinstance(
        studies.load(storage, "s", seed=3, prune=False).pruner, optuna.pruners.NopPruner
    )
    pruner = studies.load(storage, "s", seed=3).pruner
    assert isinstance(pruner, optuna.pruners.MedianPruner)


def test_on_sqlite_a_worker_waits_its_turn_to_take_a_queued_trial(tmp_path):
    # SQLite cannot lock the queued trial's row, and two workers took the same one and ran
    # it twice (both told Optuna, and one worker died of "Cannot tell a FAIL trial"): the
    # next trial is taken under an OS lock beside the database, held here by another hand.
    url = f"sqlite:///{tmp_path / 'study.db'}"
    study = studies.load(studies.open_storage(url), "s", seed=0)
    study.enqueue_trial({"alpha": 0.5})
    taken = []
    with open(tmp_path / "study.db.lock", "a") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        worker = threading.Thread(target=lambda: taken.append(study.ask()))
        worker.start()
        worker.join(1.0)
        assert worker.is_alive() and taken == []  # waiting for the lock, the trial still queued
        waiting = optuna.trial.TrialState.WAITING
        assert [t.number for t in study.get_trials(states=(waiting,))] == [0]
    worker.join(30)
    assert [t.number for t in taken] == [0] and study.ask().number == 1  # its turn came


def test_a_database_server_locks_its_own_rows_and_is_left_to_it():
    class Study:
        def ask(self):
            return "asked"

    study = Study()
    for url in ("postgresql://u@127.0.0.1:5432/db", "sqlite:///:memory:"):
        assert studies.take_in_turn(study, url) is study and "ask" not in vars(study)


# -- issue 33, fifth mutation pass: what test_study.py did not reach -----------------------

SPACE = {"x": optuna.distributions.FloatDistribution(0.0, 1.0)}


def sqlite(tmp_path):
    return studies.open_storage(f"sqlite:///{tmp_path / 's.db'}")


def test_the_storage_beats_every_5_seconds_and_requeues_a_trial_silent_for_20(tmp_path):
    storage = sqlite(tmp_path)
    assert (storage.heartbeat_interval, storage.grace_period) == (5, 20)
    assert storage.heartbeat_stale_trial_callback is studies.requeue


def test_a_database_that_cannot_be_opened_is_named_with_the_errors_first_line(monkeypatch):
    def refuse(error):
        def storage(*args, **kwargs):
            raise error

        monkeypatch.setattr(optuna.storages, "RDBStorage", storage)

    refuse(RuntimeError("connection refused\n(details on a second line)"))
    with pytest.raises(ValueError) as e:
        studies.open_storage("postgresql://db/x")
    assert str(e.value) == (
        "--storage postgresql://db/x: cannot open the study's database: connection refused"
    )
    refuse(RuntimeError("  "))  # no words: the error's kind
    with pytest.raises(ValueError) as e:
        studies.open_storage("postgresql://db/x")
    assert str(e.value).endswith("cannot open the study's database: RuntimeError")


def test_only_optunas_experimental_warning_is_hidden_when_the_storage_opens(monkeypatch):
    import warnings

    def storage(*args, **kwargs):
        warnings.warn("heartbeat", optuna.exceptions.ExperimentalWarning, stacklevel=1)
        warnings.warn("something else", UserWarning, stacklevel=1)
        return "storage"

    monkeypatch.setattr(optuna.storages, "RDBStorage", storage)
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        assert studies.open_storage("sqlite://") == "storage"
    assert [str(w.message) for w in said] == ["something else"]


def test_a_worker_samples_as_optunas_tpe_seeded_seed_plus_worker_and_starts_after_5(tmp_path):
    storage = sqlite(tmp_path)

    def first_params(seed):  # Optuna itself, seeded by hand: the reference
        sampler = optuna.samplers.TPESampler(seed=seed)
        return optuna.create_study(sampler=sampler).ask(SPACE).params

    assert studies.load(storage, "a", seed=3).ask(SPACE).params == first_params(3)  # worker 0
    assert studies.load(storage, "b", seed=3, worker=2).ask(SPACE).params == first_params(5)
    study = studies.load(storage, "c", seed=3)
    assert study.sampler._n_startup_trials == 5 and study.pruner._n_startup_trials == 5
    assert study.pruner._n_warmup_steps == 3


def test_a_study_is_the_named_one_in_the_storage_and_loading_it_again_continues_it(tmp_path):
    storage = sqlite(tmp_path)
    study = studies.load(storage, "mine", seed=0)
    study.tell(study.ask(), 1.0)
    again = studies.load(storage, "mine", seed=0)
    assert again.study_name == "mine" and [t.value for t in again.trials] == [1.0]
    assert optuna.study.get_all_study_names(storage) == ["mine"]


def test_a_trial_asked_in_turn_on_sqlite_keeps_its_fixed_distributions(tmp_path):
    study = studies.load(sqlite(tmp_path), "s", seed=0)
    assert set(study.ask(fixed_distributions=SPACE).params) == {"x"}


def test_counts_tally_each_state_and_done_is_the_finished_and_pruned(tmp_path):
    study = studies.load(sqlite(tmp_path), "s", seed=0)
    pruned = study.ask()
    study.tell(pruned, state=optuna.trial.TrialState.PRUNED)
    assert studies.done(study) == 1  # no finished trial yet
    for value in (1.0, 2.0):
        study.tell(study.ask(), value)
    study.tell(study.ask(), state=optuna.trial.TrialState.FAIL)
    assert studies.counts(study) == {"PRUNED": 1, "COMPLETE": 2, "FAIL": 1}
    assert studies.done(study) == 3


def test_two_cut_trials_are_both_queued_and_counted(tmp_path):
    study = studies.load(sqlite(tmp_path), "s", seed=0)
    for _ in range(2):
        trial = study.ask(SPACE)
        studies.mark_cut(trial)
        assert trial.user_attrs == {"cut": True}
        study.tell(trial, state=optuna.trial.TrialState.FAIL)
    assert studies.recover(study) == 2
    queued = [t for t in study.trials if t.state.name == "WAITING"]
    assert [t.user_attrs["repeats"] for t in queued] == [0, 1]


def test_a_worker_that_is_someone_elses_process_counts_as_alive(monkeypatch):
    def kill(pid, signal):
        raise PermissionError(pid)

    monkeypatch.setattr(os, "kill", kill)
    assert studies._alive(12345) is True


@pytest.mark.parametrize("clock", ["env_steps", "episodes"])
def test_the_pruner_evaluates_the_run_on_its_own_clock_only(clock):
    reported = []

    class Trial:
        def report(self, value, step):
            reported.append((step, value))

        def should_prune(self):
            return False

    class FakeRun:
        env_steps, returns, score = 0, [], 7.0

    watcher = studies.Pruning(Trial(), lambda run: run.score, 2, clock, 10)
    run = FakeRun()
    for t in range(1, 7):  # six steps that each end an episode
        run.env_steps, run.returns = t, [0.0] * t
        watcher.after_step(run)
        watcher.after_episode(run)
    assert watcher.scores == [(2, 7.0), (4, 7.0), (6, 7.0)] and len(reported) == 3


# -- issue 33, eleventh mutation pass -----------------------------------------------------------


def test_recover_only_asks_whether_a_live_worker_is_there_and_leaves_it_running(tmp_path):
    # The worker is a process of its own that takes SIGHUP's default (dying), whatever this
    # one was started with (nohup ignores SIGHUP, and an ignored signal is inherited): a
    # look that sent it a real signal would end the worker it was asking about.
    code = "import signal, time; signal.signal(signal.SIGHUP, signal.SIG_DFL); "
    code += "print(1, flush=True); time.sleep(60)"
    worker = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE)
    try:
        assert worker.stdout.readline() == b"1\n"  # its SIGHUP is the default by now
        study = studies.load(sqlite(tmp_path), "s", seed=0)
        trial = study.ask(SPACE)
        trial.set_user_attr("pid", worker.pid)
        trial.set_user_attr("host", socket.gethostname())
        assert studies.recover(study) == 0
        assert study.trials[0].state.name == "RUNNING"
        assert worker.poll() is None  # still running: asked, not signalled
    finally:
        worker.kill()
        worker.wait()
