"""The study: where it is stored, how it continues after a cut, and the pruner's eyes.

Optuna keeps the study in a relational database (``RDBStorage``): SQLite in a file by
default, or any server SQLAlchemy reaches, which is how many machines share one study. Each
worker process runs trials one after another; Optuna's TPE sampler proposes settings from
the trials so far, and the median pruner stops a trial whose greedy evaluation at some point
is below the median of the earlier trials at that point.

A trial that is cut (Ctrl-C, SIGTERM, or kill -9 of its worker) is marked failed and queued
again with the same settings and the same seed; only finished and pruned trials count
towards ``--trials``, so a cut trial is never counted twice. A worker's heartbeat tells the
others that its trial is alive: one that stops beating for :data:`GRACE` seconds is failed
by whichever worker looks next; a worker killed on this machine is found at once by its pid.
"""

import contextlib
import os
import socket
import time
import warnings

try:
    import fcntl
except ImportError:  # Windows
    fcntl = None

from qlearn.tuning import need_optuna

HEARTBEAT, GRACE = 5, 20  # seconds between a running trial's heartbeats; silence that fails it


def open_storage(url, attempts=5):
    """Optuna's RDB storage at ``url`` (a SQLAlchemy URL), with heartbeats; a URL that does
    not parse or a database that does not answer is one line naming it.

    A new database gets its tables from the first process to open it, and SQLAlchemy's
    ``create_all`` looks before it creates (sqlalchemy#4936): two processes opening a new
    study at once both see no table and one fails ("table studies already exists"). The
    one who loses that race (a worker, another machine, a dashboard) is simply waited out:
    the tables are there when it looks again.
    """
    optuna = need_optuna()
    for attempt in range(1, attempts + 1):
        try:
            with warnings.catch_warnings():  # heartbeats are 'experimental', and say so
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                return optuna.storages.RDBStorage(
                    url,
                    heartbeat_interval=HEARTBEAT,
                    grace_period=GRACE,
                    heartbeat_stale_trial_callback=requeue,  # the trial has failed by then
                )
        except Exception as e:  # SQLAlchemy's errors for a bad URL or a database that is down
            if attempt < attempts and lost_the_race_to_create(e):
                time.sleep(0.2 * attempt)
                continue
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            message = f"--storage {url}: cannot open the study's database: {first}"
            raise ValueError(message) from None


def lost_the_race_to_create(error):
    """Whether ``error`` says another process made the study's tables while we made them."""
    text = str(error)  # SQLite's words, then PostgreSQL's
    return any(
        words in text
        for words in ("already exists", "UNIQUE constraint failed", "duplicate key value")
    )


def sqlite_lock(url):
    """``FILE.lock`` beside a SQLite study's file, or None (a server, memory, or no fcntl)."""
    prefix = "sqlite:///"
    if not url.startswith(prefix) or url == prefix + ":memory:":
        return None
    if fcntl is None:  # not POSIX: there, the workers of one SQLite study may race
        return None
    return url[len(prefix) :] + ".lock"


@contextlib.contextmanager
def in_turn(url):
    """Hold the OS lock of a SQLite study (released when the file closes, or the process
    dies), so that this machine's workers take their turn; nothing for a server."""
    path = sqlite_lock(url)
    if path is None:
        yield
        return
    with open(path, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def load(storage, name, seed, worker=0, n_startup_trials=5, n_warmup_steps=3, prune=True):
    """The study ``name`` (made if new), with a TPE sampler seeded ``seed + worker`` (two
    workers must not draw the same random first trials) and a median pruner that waits for
    ``n_startup_trials`` finished trials, and prunes a trial at its ``n_warmup_steps``-th
    evaluation at the earliest (a third of the way: early scores say little)."""
    optuna = need_optuna()
    sampler = optuna.samplers.TPESampler(seed=seed + worker, n_startup_trials=n_startup_trials)
    pruner = (
        optuna.pruners.MedianPruner(
            n_startup_trials=n_startup_trials, n_warmup_steps=n_warmup_steps
        )
        if prune
        else optuna.pruners.NopPruner()
    )
    study = optuna.create_study(
        study_name=name,
        storage=storage,
        sampler=sampler,
        pruner=pruner,
        direction="maximize",
        load_if_exists=True,
    )
    return take_in_turn(study, storage.url)


def take_in_turn(study, url):
    """``study`` whose workers take their next trial one at a time, where the database
    cannot see to it: SQLite has no row locks, so two workers may both take the same queued
    trial (the recipe's, or a cut one queued again) and run it twice (Optuna's FAQ on
    SQLite; optuna#4002). For a SQLite file, ``study.ask`` (what ``optimize`` calls for each
    trial) first takes an OS lock on ``FILE.lock`` beside it: the workers of one machine,
    from any number of ``tune`` commands, then take trials in turn. Servers lock the row."""
    if sqlite_lock(url) is None:
        return study
    ask = study.ask

    def ask_in_turn(*args, **kwargs):
        with in_turn(url):
            return ask(*args, **kwargs)

    study.ask = ask_in_turn
    return study


def counts(study):
    """``{state name: trials}``, e.g. ``{"COMPLETE": 12, "PRUNED": 7, "FAIL": 1}``."""
    tally = {}
    for t in study.get_trials(deepcopy=False):
        tally[t.state.name] = tally.get(t.state.name, 0) + 1
    return tally


def done(study):
    """Trials that count towards ``--trials``: finished and pruned."""
    c = counts(study)
    return c.get("COMPLETE", 0) + c.get("PRUNED", 0)


def origin(trial):
    """The trial number whose settings and seed this trial repeats (its own if new)."""
    return trial.user_attrs.get("repeats", trial.number)


def requeue(study, trial):
    """Queue a cut trial again: the same settings, the same seed (through its origin)."""
    study.enqueue_trial(trial.params, user_attrs={"repeats": origin(trial)})


def mark_cut(trial):
    """Say that ``trial`` failed because it was cut, not because of its settings."""
    trial.set_user_attr("cut", True)


def recover(study):
    """Before new work: fail the running trials whose worker on this machine is gone
    (kill -9), and queue again every cut trial not queued yet. Returns how many were
    queued. Run it once per ``tune`` command, before its workers start."""
    optuna = need_optuna()
    host = socket.gethostname()
    storage = study._storage  # Optuna's own way of changing another process's trial
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        pid = t.user_attrs.get("pid")
        if t.user_attrs.get("host") == host and pid is not None and not _alive(pid):
            storage.set_trial_user_attr(t._trial_id, "cut", True)
            storage.set_trial_state_values(t._trial_id, optuna.trial.TrialState.FAIL)
    trials = study.get_trials(deepcopy=False)
    repeated = {t.user_attrs["repeats"] for t in trials if "repeats" in t.user_attrs}
    queued = 0
    for t in trials:
        failed = t.state == optuna.trial.TrialState.FAIL
        if failed and t.user_attrs.get("cut") and origin(t) not in repeated:
            requeue(study, t)
            repeated.add(origin(t))
            queued += 1
    return queued


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, someone else's
        return True
    return True


class Pruning:
    """A :class:`qlearn.harness.run.Run` watcher: every ``every`` ticks of ``clock``
    (``"env_steps"`` or ``"episodes"``) before ``budget``, ``evaluate(run)`` gives a greedy
    score that goes to Optuna's ``trial`` as the k-th intermediate value; when the pruner
    says so, ``stop_run`` stops the run (saved, as a stop would save it) and ``pruned_at``
    says at which tick of ``clock``."""

    def __init__(self, trial, evaluate, every, clock, budget):
        self.trial, self.evaluate, self.every = trial, evaluate, every
        self.clock, self.budget = clock, budget
        self.stop_run, self.pruned_at, self.scores = False, None, []

    def _tick(self, run, t):
        if t % self.every or t >= self.budget or self.stop_run:
            return
        score = float(self.evaluate(run))
        self.scores.append((t, score))
        # Optuna's step is the evaluation's number (1, 2, ...), not the env step: the
        # pruner's n_warmup_steps counts in it, and every trial of a study has the same ones
        self.trial.report(score, len(self.scores))
        if self.trial.should_prune():
            self.stop_run, self.pruned_at = True, t

    def after_step(self, run):
        if self.clock == "env_steps":
            self._tick(run, run.env_steps)

    def after_episode(self, run):
        if self.clock == "episodes":
            self._tick(run, len(run.returns))
