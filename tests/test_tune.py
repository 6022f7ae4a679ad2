"""python -m qlearn tune: Optuna's search over ordinary run folders, on a real database.

The studies here are small tabular ones (a trial is a second or two), but every part is the
real thing: SQLite and a PostgreSQL server that the test starts itself, two worker
processes on one study, a worker killed with SIGKILL in the middle of a trial, and the same
command again continuing the study without losing or double-counting a trial.
"""

import contextlib
import functools
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import command_line
import numpy as np
import pytest

from qlearn.cli import agents, saved_run
from qlearn.cli.commands import main

optuna = pytest.importorskip("optuna", reason="tune needs the [tune] extra (Optuna)")

SMALL = [
    "tune",
    "tabular",
    "--env",
    "qlearn/RobotArm-v0",
    "--eval-episodes",
    "20",
    "--episodes",
    "40",
]


qlearn = functools.partial(command_line.qlearn, check=True, timeout=240)


def trials_of(url, name):
    return optuna.load_study(study_name=name, storage=url).get_trials(deepcopy=False)


def states(trials):
    tally = {}
    for t in trials:
        tally[t.state.name] = tally.get(t.state.name, 0) + 1
    return tally


# -- a study, end to end -----------------------------------------------------------------------
def in_process(*args, cwd, capsys):
    """``python -m qlearn ARGS`` in this process (no start-up cost): (exit code, out, err)."""
    here = os.getcwd()
    os.chdir(cwd)
    try:
        code = main([str(a) for a in args])
    finally:
        os.chdir(here)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory):
    cwd = tmp_path_factory.mktemp("tune")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main([*SMALL, "--trials", "4", "--epsilon", "0.2", "--out", str(cwd / "study")])
    assert code == 0, printed.getvalue()
    return cwd, cwd / "study", printed.getvalue()


def test_each_trial_is_an_ordinary_run_folder_and_best_json_repeats_the_best(study_dir):
    cwd, out, result = study_dir
    trials = trials_of(f"sqlite:///{out / 'study.db'}", "tabular-qlearn/RobotArm-v0")
    assert states(trials).get("COMPLETE", 0) + states(trials).get("PRUNED", 0) == 4
    first = trials[0]
    assert first.user_attrs["recipe"] and first.params["alpha"] == 0.5  # the recipe first
    assert [t.user_attrs["seed"] for t in trials] == [0, 1, 2, 3]  # study seed 0 + number
    finished = [t for t in trials if t.state.name == "COMPLETE"]
    best = max(finished, key=lambda t: t.value)
    # `evaluate` works on a trial's folder and gives the trial's own score
    returns, _, _ = saved_run.evaluate_run(out / f"trial_{best.number:04d}", 20, None)
    assert returns.mean() == pytest.approx(best.value, abs=1e-12)
    # best.json trains the same weights again, so the same score on the same seed
    with contextlib.redirect_stdout(io.StringIO()):
        main(["train", "tabular", "--config", str(out / "best.json"), "--out", str(cwd / "again")])
    again = json.loads((cwd / "again" / "metrics.json").read_text())["eval_mean_return"]
    assert again == best.value
    text = (out / "tune.md").read_text()
    assert (
        f"| {best.number} | {best.value:.3f} |" in text and "| epsilon | fixed at '0.2' |" in text
    )
    assert f"best: trial {best.number}" in result


def test_a_flag_given_to_tune_is_fixed_for_every_trial_and_leaves_the_search(study_dir):
    _, out, _ = study_dir
    for t in trials_of(f"sqlite:///{out / 'study.db'}", "tabular-qlearn/RobotArm-v0"):
        assert "epsilon" not in t.params and set(t.params) == {"alpha", "gamma"}
        assert json.loads(t.user_attrs["config"])["epsilon"] == "0.2"


def test_the_same_command_continues_the_study_and_other_settings_are_refused(study_dir, capsys):
    cwd, out, _ = study_dir
    url = f"sqlite:///{out / 'study.db'}"
    before = {t.number: t.value for t in trials_of(url, "tabular-qlearn/RobotArm-v0")}
    code, _, _ = in_process(
        *SMALL, "--trials", "5", "--epsilon", "0.2", "--out", "study", cwd=cwd, capsys=capsys
    )
    after = trials_of(url, "tabular-qlearn/RobotArm-v0")
    assert code == 0 and len(after) == 5
    assert {t.number: t.value for t in after[:4]} == before
    code, _, err = in_process(*SMALL, "--trials", "6", "--out", "study", cwd=cwd, capsys=capsys)
    assert code == 2 and "was begun with fixed=" in err, err


def test_a_new_study_refuses_a_folder_that_holds_another_studys_trials(tmp_path, capsys):
    (tmp_path / "s" / "trial_0000").mkdir(parents=True)
    (tmp_path / "s" / "trial_0000" / "config.json").write_text("{}")
    code, _, err = in_process(*SMALL, "--out", "s", cwd=tmp_path, capsys=capsys)
    assert code == 2 and "holds trial_0000" in err and "choose another --out" in err, err
    assert (tmp_path / "s" / "trial_0000" / "config.json").read_text() == "{}"


@pytest.mark.parametrize(
    "flags, named",
    [
        (["--trials", "0"], "--trials=0 must be a positive integer"),
        (["--jobs", "-1"], "--jobs=-1"),
        (["--storage", "not a url"], "--storage not a url: cannot open"),
        (["--storage", "postgresql://nobody@127.0.0.1:1/none"], "cannot open the study's"),
        (["--alpha", "2"], "alpha=2"),
    ],
)
def test_bad_input_is_one_line_naming_the_setting(tmp_path, capsys, flags, named):
    code, out, err = in_process(*SMALL, "--out", "s", *flags, cwd=tmp_path, capsys=capsys)
    assert code == 2, (out, err)
    assert named in err and len(err.strip().splitlines()) == 1, err


# -- a new study opened by several processes at once -----------------------------------------
def open_at(url, start, outsider, results):
    """Open ``url`` at the moment ``start`` (qlearn's way, or plainly with Optuna's, as a
    dashboard would) and put "ok" or the first line of the error in ``results``."""
    from qlearn.tuning import study as studies

    while time.time() < start:
        pass
    try:
        if outsider:
            optuna.storages.RDBStorage(url)
        else:
            studies.open_storage(url)
        results.put((outsider, "ok"))
    except Exception as error:
        results.put((outsider, str(error).splitlines()[0]))


def new_databases(backend, tmp_path, request, rounds):
    """``rounds`` URLs of databases that hold nothing yet: SQLite files, or databases made
    on a PostgreSQL server of the test's own."""
    if backend == "sqlite":
        return [f"sqlite:///{tmp_path / f'round{i}.db'}" for i in range(rounds)]
    server = request.getfixturevalue("postgres")
    import psycopg

    with psycopg.connect(server, autocommit=True) as connection:
        for i in range(rounds):
            connection.execute(f"CREATE DATABASE round{i}")
    return [server.rsplit("/", 1)[0] + f"/round{i}" for i in range(rounds)]


@pytest.mark.parametrize("backend", ["sqlite", "postgresql"])
def test_processes_opening_a_new_study_at_once_all_open_it(tmp_path, request, backend):
    # Optuna's tables are made by whoever opens a new database first; two at once both see
    # none and one fails (sqlalchemy#4936). Four rounds of three qlearn openers and one plain
    # Optuna one, started together on a new database: without the second look,
    # most rounds lose an opener (on SQLite, 8 of 12 with four plain openers, measured).
    import multiprocessing

    context = multiprocessing.get_context("fork")  # optuna already imported: a fast start
    for round_, url in enumerate(new_databases(backend, tmp_path, request, 4)):
        results, start = context.Queue(), time.time() + 0.5
        openers = [
            context.Process(target=open_at, args=(url, start, outsider, results))
            for outsider in (False, False, False, True)
        ]
        for p in openers:
            p.start()
        got = [results.get(timeout=60) for _ in openers]
        for p in openers:
            p.join(timeout=60)
        ours = [message for outsider, message in got if not outsider]
        assert ours == ["ok"] * 3, (round_, got)
        assert not optuna.get_all_study_summaries(url)  # opened, no study made in it


@pytest.mark.parametrize(
    "words, lost",
    [  # the first lines seen when the race was lost (SQLite twice, then PostgreSQL)
        ("(sqlite3.OperationalError) table studies already exists", True),
        ("(sqlite3.IntegrityError) UNIQUE constraint failed: alembic_version.version_num", True),
        (
            "(psycopg.errors.UniqueViolation) duplicate key value violates unique constraint "
            '"pg_type_typname_nsp_index"',
            True,
        ),
        ('connection to server at "127.0.0.1", port 1 failed: Connection refused', False),
        ("(sqlite3.OperationalError) unable to open database file", False),
    ],
)
def test_only_the_race_to_make_the_tables_is_taken_for_a_lost_race(words, lost):
    from qlearn.tuning import study as studies

    assert studies.lost_the_race_to_create(RuntimeError(words)) is lost


def test_losing_the_race_is_waited_out_a_bounded_number_of_times(monkeypatch):
    from qlearn.tuning import study as studies

    calls, naps = [], []

    def always(message):
        def refuse(*args, **kwargs):
            calls.append(args[0])
            raise RuntimeError(message)

        return refuse

    monkeypatch.setattr(studies.time, "sleep", naps.append)
    monkeypatch.setattr(
        optuna.storages,
        "RDBStorage",
        always("(sqlite3.OperationalError) table studies already exists"),
    )
    with pytest.raises(
        ValueError,
        match="^--storage postgresql://x/y: cannot open the study's "
        r"database: \(sqlite3.OperationalError\) table studies already exists$",
    ):
        studies.open_storage("postgresql://x/y")
    assert len(calls) == 5 and naps == pytest.approx([0.2, 0.4, 0.6, 0.8])
    calls.clear()
    monkeypatch.setattr(optuna.storages, "RDBStorage", always("could not connect to server"))
    with pytest.raises(ValueError, match="could not connect to server$"):
        studies.open_storage("postgresql://x/y")
    assert len(calls) == 1  # a database that does not answer is not asked again


# -- cut trials: kill -9, then the same command ----------------------------------------------
def wait_for(condition, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return
        time.sleep(0.1)
    raise AssertionError(f"waited {timeout} s for {what}")


def stopped(pid, timeout=30):
    """Wait until ``pid`` has stopped: SIGSTOP takes effect when the process leaves the
    system call it is in (an fsync of the study's commit, say), not when it is sent."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        stat = Path(f"/proc/{pid}/stat").read_text()
        if stat[stat.rindex(")") + 2] in "tT":  # the state field, after the name in brackets
            return
        time.sleep(0.01)
    raise AssertionError(f"process {pid} did not stop in {timeout} s")


def freeze_a_running_trial(db, name, parent, timeout):
    """Stop (SIGSTOP) the worker of a trial seen running, and return that trial.

    A tabular trial lasts about a second and a look at the study can take a few tenths, so
    a trial seen running may have ended by the time it is acted on. Its worker is frozen
    first (and seen stopped: mid-commit, it would have finished the commit) and the study
    read again: only a trial still running once its worker cannot move is returned;
    otherwise the worker goes on and the search goes on.
    """
    url, deadline, last_error = f"sqlite:///{db}", time.monotonic() + timeout, None
    while time.monotonic() < deadline:
        if parent.poll() is not None:
            out, err = parent.communicate()
            raise AssertionError(f"the study ended first ({parent.returncode}):\n{out}\n{err}")
        try:  # not before the study makes its file: a look would make an empty one
            live = db.exists() and [t for t in trials_of(url, name) if t.state.name == "RUNNING"]
        except Exception as error:  # the study is being created, or is locked for a moment
            live, last_error = [], error
        for trial in live or []:
            pid = trial.user_attrs.get("pid")
            if pid is None:
                continue
            os.kill(pid, signal.SIGSTOP)
            stopped(pid)
            try:
                now = next(t for t in trials_of(url, name) if t.number == trial.number)
            except Exception as error:  # frozen while writing: the database is locked
                now, last_error = None, error
            if now is not None and now.state.name == "RUNNING" and "seed" in now.user_attrs:
                return now
            os.kill(pid, signal.SIGCONT)
        time.sleep(0.05)
    raise AssertionError(f"no trial seen running in {timeout} s (last error: {last_error!r})")


def test_two_workers_a_worker_killed_mid_trial_and_the_study_resumed(tmp_path):
    url = f"sqlite:///{tmp_path / 'out' / 'study.db'}"
    name = "tabular-qlearn/RobotArm-v0"
    command = [*SMALL[:-1], "150", "--trials", "2", "--jobs", "2", "--no-prune", "--out", "out"]
    parent = command_line.start(*command, cwd=tmp_path)
    try:
        victim = freeze_a_running_trial(tmp_path / "out" / "study.db", name, parent, 120)
    except BaseException:
        parent.kill()
        raise
    os.kill(victim.user_attrs["pid"], signal.SIGKILL)
    parent.communicate(timeout=240)
    cut = next(t for t in trials_of(url, name) if t.number == victim.number)
    assert cut.state.name == "RUNNING"  # nobody could say otherwise: its worker is gone
    second = command_line.run_here(*command, cwd=tmp_path, check=True)  # one trial: no worker
    assert "1 cut trial(s) queued again" in second.stdout, second.stdout
    trials = trials_of(url, name)
    tally = states(trials)
    assert tally.get("COMPLETE", 0) + tally.get("PRUNED", 0) == 2 and tally["FAIL"] == 1
    again = [t for t in trials if t.user_attrs.get("repeats") == victim.number]
    assert len(again) == 1 and again[0].state.name == "COMPLETE"
    assert again[0].params == cut.params  # the same settings and the same seed: study seed 0
    assert again[0].user_attrs["seed"] == cut.user_attrs["seed"] == victim.number


# -- PostgreSQL: a server of its own, several processes on one study ---------------------------
def postgres_bin():
    found = sorted(Path("/usr/lib/postgresql").glob("*/bin/initdb"))
    return found[-1].parent if found else None


@pytest.fixture
def postgres():
    bin_dir = postgres_bin()
    if bin_dir is None:
        pytest.skip("no PostgreSQL server binaries (Debian's postgresql package)")
    pytest.importorskip("psycopg", reason="PostgreSQL needs psycopg (the [tune] extra)")
    home = Path(tempfile.mkdtemp(prefix="qlearn-pg-"))
    as_user = []
    if os.geteuid() == 0:  # PostgreSQL refuses to run as root
        shutil.chown(home, "postgres")
        as_user = ["runuser", "-u", "postgres", "--"]
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    data = home / "data"
    subprocess.run(
        [*as_user, bin_dir / "initdb", "-D", data, "-U", "qlearn", "--auth=trust"],
        check=True,
        capture_output=True,
    )
    subprocess.run(
        [
            *as_user,
            bin_dir / "pg_ctl",
            "-D",
            data,
            "-l",
            home / "log",
            "-w",
            "-o",
            f"-p {port} -k {home} -c listen_addresses=127.0.0.1",
            "start",
        ],
        check=True,
        capture_output=True,
    )
    try:
        yield f"postgresql://qlearn@127.0.0.1:{port}/postgres"
    finally:
        subprocess.run(
            [*as_user, bin_dir / "pg_ctl", "-D", data, "-m", "immediate", "stop"],
            capture_output=True,
        )
        shutil.rmtree(home, ignore_errors=True)


def test_many_workers_on_a_postgresql_study_share_its_trials(tmp_path, postgres):
    # Two "machines" (folders of their own), one with two workers, on one study.
    common = [*SMALL, "--trials", "2", "--storage", postgres, "--study", "shared"]
    qlearn(*common, "--jobs", "2", "--out", "a", cwd=tmp_path)  # a trial each, at once
    # the second machine's one trial in this process: no worker is started for it
    command_line.run_here(
        *common[:-6], "--trials", "3", *common[-4:], "--out", "b", cwd=tmp_path, check=True
    )
    trials = trials_of(postgres, "shared")
    tally = states(trials)
    assert tally.get("COMPLETE", 0) + tally.get("PRUNED", 0) == 3, tally
    folders = sorted(Path(t.user_attrs["run"]).parent.name for t in trials)
    assert folders.count("a") == 2 and folders.count("b") == 1
    assert sorted(t.number for t in trials) == [0, 1, 2]  # numbered by the database


def test_sigterm_cuts_the_running_trial_saved_and_marked_to_run_again(tmp_path):
    url = f"sqlite:///{tmp_path / 'out' / 'study.db'}"
    command = [*SMALL[:-1], "5000", "--trials", "2", "--no-prune", "--out", "out"]
    parent = command_line.start(*command, cwd=tmp_path)

    def started():
        folder = tmp_path / "out" / "trial_0000"
        return (folder / "config.json").exists()

    wait_for(started, 120, "the first trial's run folder")
    parent.send_signal(signal.SIGTERM)
    stdout, _ = parent.communicate(timeout=120)
    assert parent.returncode == 130, stdout
    assert "the same command continues the study" in stdout
    trial = trials_of(url, "tabular-qlearn/RobotArm-v0")[0]
    assert trial.state.name == "FAIL" and trial.user_attrs["cut"] is True
    # the trial's own folder is a stopped run that `train --resume` could continue
    status = json.loads((tmp_path / "out" / "trial_0000" / "metrics.json").read_text())
    assert status.get("interrupted") is True


def test_without_optuna_tune_says_which_extra_to_install(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "optuna", None)  # import optuna now fails
    code, _, err = in_process(*SMALL, "--out", "s", cwd=tmp_path, capsys=capsys)
    assert code == 2 and 'pip install -e ".[tune]"' in err and len(err.splitlines()) == 1


# -- cmd_tune and a trial's objective, training a stand-in (no run, no figures) --------------
class FakeTraining:
    """Stands in for ``experiment.start`` in tune's trials: trial k (by its seed, study seed
    + k) ends as ``outcomes[k]`` says: a number is the run's eval_mean_return, "prune" has
    the pruner stop it at episode 12 with a score of -2.5, 130 is a run cut by a signal, an
    exception is raised. ``report.write`` is recorded and gives the best finished trial."""

    def __init__(self, monkeypatch, outcomes, seed=0):
        from qlearn.cli import tune

        self.outcomes, self.seed, self.started, self.reports = outcomes, seed, [], []
        monkeypatch.setattr(tune.experiment, "start", self.start)
        monkeypatch.setattr(tune.report, "write", self.write)

    def start(self, agent, config, out, log_every, watchers):
        self.started.append(
            SimpleNamespace(
                agent=agent, config=config, out=out, watchers=watchers, log_every=log_every
            )
        )
        print("training", config.seed)  # into the trial's log, not the terminal
        sys.stderr.write(f"warned {config.seed}\n")  # and so is what goes to stderr
        out.mkdir(parents=True)
        what = self.outcomes[config.seed - self.seed]
        if isinstance(what, Exception):
            raise what
        if what == "prune":  # after its third look
            watchers["pruning"].pruned_at = 12
            watchers["pruning"].scores += [(4, -1.0), (8, -2.0), (12, -2.5)]
            return 0
        if what == 130:
            return 130
        (out / "metrics.json").write_text(json.dumps({"eval_mean_return": what}))
        return 0

    def write(self, out, study, agent, space, fixed, wall_seconds):
        self.reports.append((out, agent, space, fixed, wall_seconds))
        finished = [t for t in study.get_trials() if t.state.name == "COMPLETE"]
        return max(finished, key=lambda t: t.value) if finished else None


TINY = ["tune", "tabular", "--env", "qlearn/RobotArm-v0", "--episodes", "40", "--out", "s"]


def test_trial_k_trains_its_own_folder_with_seed_study_seed_plus_k_and_scores_its_run(
    tmp_path, capsys
):
    from qlearn.cli import tune

    monkeypatch = pytest.MonkeyPatch()
    with monkeypatch.context() as m:
        fake = FakeTraining(m, [-3.0, -1.25, -2.0], seed=5)
        ticks = iter(range(100, 200, 4))  # tune's clock: 4 s from each look to the next
        m.setattr(tune, "time", SimpleNamespace(perf_counter=lambda: float(next(ticks))))
        code, out, err = in_process(
            *TINY, "--trials", "3", "--seed", "5", "--epsilon", "0.2", cwd=tmp_path, capsys=capsys
        )
    assert (code, err) == (0, ""), err
    s, url, name = tmp_path / "s", "sqlite:///s/study.db", "tabular-qlearn/RobotArm-v0"
    lines = out.splitlines()
    assert lines[0] == f"study {name} in {url}: 0 of 3 trials done; 3 more on 1 worker(s)"
    assert [line.split(" (")[0] for line in lines[1:4]] == [
        "trial 0: -3.000",
        "trial 1: -1.250",
        "trial 2: -2.000",
    ]
    # each trial's own time (its start to its end: 4 s), the whole study's below
    assert lines[2] == "trial 1: -1.250 (seed 6, 4 s) s/trial_0001"
    assert lines[4] == (
        "best: trial 1, -1.250. Repeat it: python -m qlearn train tabular --config "
        "s/best.json; the study: s/tune.md"
    )
    assert len(lines) == 5
    for k, run in enumerate(fake.started):
        assert run.agent == "tabular" and run.out == Path("s") / f"trial_{k:04d}"
        assert (run.config.seed, run.config.epsilon, run.config.episodes) == (5 + k, "0.2", 40)
        pruning = run.watchers["pruning"]  # a greedy look every tenth of the 40 episodes
        assert (pruning.every, pruning.clock, pruning.budget) == (4, "episodes", 40)
        assert type(pruning.trial.study.pruner).__name__ == "MedianPruner"
        assert (s / "logs" / f"trial_{k:04d}.log").read_text() == (
            f"training {5 + k}\nwarned {5 + k}\n"
        )
        assert run.log_every >= 10**9  # no progress lines in a trial's log, whatever its budget
    study = optuna.load_study(study_name=name, storage=f"sqlite:///{s / 'study.db'}")
    assert study.user_attrs["env"] == "qlearn/RobotArm-v0"
    identity = study.user_attrs["identity"]
    assert (identity["agent"], identity["env"], identity["seed"]) == (
        "tabular",
        "qlearn/RobotArm-v0",
        5,
    )
    assert identity["fixed"]["epsilon"] == "0.2" and "seed" not in identity["fixed"]
    for k, t in enumerate(study.get_trials()):
        assert t.value == [-3.0, -1.25, -2.0][k]
        assert t.user_attrs["run"] == str(Path("s") / f"trial_{k:04d}")
        assert (
            t.user_attrs["seed"] == 5 + k and json.loads(t.user_attrs["config"])["seed"] == 5 + k
        )
        assert (t.user_attrs["pid"], t.user_attrs["host"]) == (os.getpid(), socket.gethostname())
    assert study.get_trials()[0].user_attrs["recipe"] is True
    ((where, agent, space, fixed, wall),) = fake.reports
    # the study's start to its end: 7 looks at the clock apart (a start and an end per trial)
    assert (where, agent, set(space), fixed["epsilon"], wall) == (
        Path("s"),
        "tabular",
        {"alpha", "gamma"},
        "0.2",
        28.0,
    )


@pytest.mark.slow  # a study of its own: about 1.5 s of CPU each
def test_the_same_command_runs_only_the_trials_left_and_other_settings_are_refused(
    tmp_path, capsys
):
    with pytest.MonkeyPatch().context() as m:
        fake = FakeTraining(m, [-1.0, -2.0, -3.0])
        assert in_process(*TINY, "--trials", "2", cwd=tmp_path, capsys=capsys)[0] == 0
        code, out, _ = in_process(
            *TINY, "--trials", "3", "--jobs", "4", cwd=tmp_path, capsys=capsys
        )
        assert code == 0 and ": 2 of 3 trials done; 1 more on 1 worker(s)" in out.splitlines()[0]
        code, out, _ = in_process(*TINY, "--trials", "3", cwd=tmp_path, capsys=capsys)
        assert code == 0 and out.splitlines()[0].endswith(": 3 of 3 trials done")
        assert len(fake.started) == 3 and len(fake.reports) == 3  # nothing run, still reported
        code, _, err = in_process(
            *TINY, "--trials", "3", "--seed", "1", cwd=tmp_path, capsys=capsys
        )
        assert code == 2 and err == (
            "qlearn: error: study tabular-qlearn/RobotArm-v0 in sqlite:///s/study.db was begun "
            "with seed=0; give the same settings to continue it, or another --study or --out\n"
        )
        code, _, err = in_process(
            *TINY, "--seed", "1", "--gamma", "0.5", cwd=tmp_path, capsys=capsys
        )
    fixed = "{'env': 'qlearn/RobotArm-v0', 'episodes': 40}"
    assert code == 2 and f"was begun with fixed={fixed}, seed=0; give the same" in err, err


@pytest.mark.slow  # a study of its own: about 1.5 s of CPU each
def test_a_failed_a_pruned_and_a_cut_trial_are_each_said_and_kept_apart(tmp_path, capsys):
    with pytest.MonkeyPatch().context() as m:
        FakeTraining(m, [-1.0, ValueError("loss is nan"), "prune", 130])
        code, out, _ = in_process(*TINY, "--trials", "4", cwd=tmp_path, capsys=capsys)
    assert code == 130
    lines = out.splitlines()
    assert lines[2] == "trial 1: failed: loss is nan"
    assert lines[3].startswith("trial 2: pruned at episodes 12 (-2.50), ") and lines[3].endswith(
        " s"
    )
    assert lines[4] == "trial 3: cut; it runs again when the study continues"
    assert lines[-1] == "interrupted: the same command continues the study (cut trials run again)"
    trials = trials_of(f"sqlite:///{tmp_path / 's' / 'study.db'}", "tabular-qlearn/RobotArm-v0")
    assert [t.state.name for t in trials] == ["COMPLETE", "FAIL", "PRUNED", "FAIL"]
    assert trials[1].user_attrs["why"] == "loss is nan" and "cut" not in trials[1].user_attrs
    assert trials[3].user_attrs["cut"] is True and "why" not in trials[3].user_attrs
    with pytest.MonkeyPatch().context() as m:
        fake = FakeTraining(m, [-1.0, None, None, -4.0, None, -5.0])
        code, out, _ = in_process(*TINY, "--trials", "4", cwd=tmp_path, capsys=capsys)
    assert code == 0 and "2 of 4 trials done, 1 cut trial(s) queued again; 2 more" in out
    assert [run.config.seed for run in fake.started] == [3, 5]  # the cut one's seed again


@pytest.mark.slow  # a study of its own: about 1.5 s of CPU each
def test_the_pruner_scores_the_live_agent_greedily_on_its_own_seeds(tmp_path, capsys):
    from qlearn import tabular
    from qlearn.rollout import evaluate

    with pytest.MonkeyPatch().context() as m:
        fake = FakeTraining(m, [0.0])
        args = ["tune", "tabular", "--env", "FrozenLake-v1", "--episodes", "25", "--trials", "1"]
        assert in_process(*args, "--no-prune", "--out", "s", cwd=tmp_path, capsys=capsys)[0] == 0
    ((run,),) = [fake.started]
    pruning = run.watchers["pruning"]
    assert (pruning.every, pruning.budget) == (2, 25)  # 25 // 10
    q = np.random.default_rng(0).normal(size=(16, 4))
    env = agents.AGENTS["tabular"].make_env(run.config)
    want = evaluate(tabular.greedy_policy(q), env, 10, seed=run.config.seed + 20_000).mean()
    assert pruning.evaluate(SimpleNamespace(agent=q)) == want
    assert type(pruning.trial.study.pruner).__name__ == "NopPruner"  # --no-prune


@pytest.mark.slow  # a study of its own: about 1.5 s of CPU each
def test_a_dqn_trials_pruner_counts_env_steps_and_scores_the_agents_greedy_action(
    tmp_path, capsys
):
    from qlearn.rollout import evaluate

    with pytest.MonkeyPatch().context() as m:
        fake = FakeTraining(m, ["prune"])
        args = ["tune", "dqn", "--steps", "50", "--learning-starts", "10", "--trials", "1"]
        code, out, _ = in_process(*args, "--out", "s", cwd=tmp_path, capsys=capsys)
    assert code == 0 and out.splitlines()[1].startswith("trial 0: pruned at env steps 12 (-2.50)")
    (run,) = fake.started
    pruning = run.watchers["pruning"]
    assert (pruning.every, pruning.clock, pruning.budget) == (5, "env_steps", 50)
    # a network agent is scored by its own greedy action (here always 0: push left)
    env = agents.AGENTS["dqn"].make_env(run.config)
    want = evaluate(lambda obs: 0, env, 10, seed=run.config.seed + 20_000).mean()
    left = SimpleNamespace(greedy_action=lambda obs: 0)
    assert pruning.evaluate(SimpleNamespace(agent=left)) == want


@pytest.mark.slow  # a study of its own: about 1.5 s of CPU each
def test_the_default_folder_and_study_are_named_for_the_agent_and_env(tmp_path, capsys):
    with pytest.MonkeyPatch().context() as m:
        fake = FakeTraining(m, [-1.0])
        args = [
            "tune",
            "tabular",
            "--env",
            "qlearn/RobotArm-v0",
            "--episodes",
            "5",
            "--trials",
            "1",
        ]
        code, out, _ = in_process(*args, cwd=tmp_path, capsys=capsys)
    assert fake.started[0].watchers["pruning"].every == 1  # 5 episodes: a look after each
    folder = "runs/tune-tabular-qlearn-RobotArm-v0"
    assert code == 0 and (tmp_path / folder / "study.db").is_file()
    assert out.startswith(f"study tabular-qlearn/RobotArm-v0 in sqlite:///{folder}/study.db: ")
    (tmp_path / "file").write_text("")
    code, _, err = in_process(*TINY[:-1], "file", cwd=tmp_path, capsys=capsys)
    assert code == 2 and "--out file is a file, not a folder" in err
    code, _, err = in_process(*TINY, "--seed", "-1", cwd=tmp_path, capsys=capsys)
    assert code == 2 and "--seed -1 must be an integer >= 0" in err


class FakeWorkers:
    """A stand-in for multiprocessing's spawn context: each worker "runs" when it is
    started, exits with ``codes[i]``, and records what it was given."""

    def __init__(self, codes, on_join=None):
        self.codes, self.on_join, self.made = codes, on_join, []

    def Process(self, target, args):
        fake, i = self, len(self.made)
        worker = SimpleNamespace(target=target, args=args, pid=1000 + i, exitcode=None)
        worker.alive = False
        worker.start = lambda: setattr(worker, "alive", True)
        worker.is_alive = lambda: worker.alive

        def join():
            if fake.on_join is not None:
                fake.on_join(worker)
            worker.alive, worker.exitcode = False, fake.codes[i]

        worker.join = join
        self.made.append(worker)
        return worker


def test_workers_share_the_trials_left_and_a_lost_worker_is_said(monkeypatch, capsys):
    from qlearn.cli import tune

    fake, asked = FakeWorkers([0, 1, 0]), []
    monkeypatch.setattr(tune.multiprocessing, "get_context", lambda how: asked.append(how) or fake)
    assert tune._run_workers({"plan": 1}, 8, 3) == 0
    # spawned, not forked: a fork would share the parent's database connections
    assert asked == ["spawn"] and all(w.target is tune.work for w in fake.made)
    assert [w.args for w in fake.made] == [
        ({"plan": 1}, 0, 3),
        ({"plan": 1}, 1, 3),
        ({"plan": 1}, 2, 2),
    ]
    assert capsys.readouterr().out == (
        "worker 1 ended with exit code 1; its trial runs again next time\n"
    )
    fake = FakeWorkers([0, 130])
    monkeypatch.setattr(tune.multiprocessing, "get_context", lambda how: fake)
    assert tune._run_workers({}, 2, 2) == 130 and capsys.readouterr().out == ""


def test_a_kill_of_tune_reaches_every_live_worker_and_ctrl_c_is_waited_out(monkeypatch, capsys):
    from qlearn.cli import tune

    killed, before = [], signal.getsignal(signal.SIGTERM)
    monkeypatch.setattr(tune.os, "kill", lambda pid, signum: killed.append((pid, signum)))

    def kill_then_ctrl_c(worker):
        if not killed:
            signal.raise_signal(signal.SIGTERM)  # `kill` of tune: passed on, then...
            raise KeyboardInterrupt  # ...Ctrl-C: the workers save and stop; tune waits

    fake = FakeWorkers([0, 0], kill_then_ctrl_c)  # exit 0: each had finished, yet Ctrl-C came
    monkeypatch.setattr(tune.multiprocessing, "get_context", lambda how: fake)
    assert tune._run_workers({}, 2, 2) == 130
    assert killed == [(1000, signal.SIGTERM), (1001, signal.SIGTERM)]
    assert signal.getsignal(signal.SIGTERM) is before and capsys.readouterr().out == ""


# -- what tune -h says, and what its flags parse to ---------------------------------------------
def help_of(*argv, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "1000")  # argparse wraps help to the terminal's width
    with pytest.raises(SystemExit) as exit:
        main([*argv, "-h"])
    assert exit.value.code == 0
    return " ".join(capsys.readouterr().out.split())


def test_tune_says_what_a_study_writes_and_each_flag_and_its_default(capsys, monkeypatch):
    top = help_of(capsys=capsys, monkeypatch=monkeypatch)
    assert "tune search for better settings with Optuna (the [tune] extra)" in top
    assert help_of("tune", capsys=capsys, monkeypatch=monkeypatch) == (
        "usage: python -m qlearn tune [-h] AGENT ... Search for better settings with Optuna's "
        "TPE sampler and a median pruner. Each trial trains an ordinary run folder "
        "OUT/trial_NNNN (its output in OUT/logs/); the study is the database OUT/study.db, or "
        "--storage URL, and the same command again continues it. A setting given as a flag "
        "(--steps 50000, --double) is fixed for every trial. At the end: OUT/best.json (train "
        "AGENT --config OUT/best.json repeats the best trial), OUT/tune.md and Optuna's "
        "figures. positional arguments: AGENT tabular tune tabular dqn tune dqn options: -h, "
        "--help show this help message and exit"
    )
    for agent in ("tabular", "dqn"):
        out = help_of("tune", agent, capsys=capsys, monkeypatch=monkeypatch)
        assert out.startswith(
            f"usage: python -m qlearn tune {agent} [-h] [--trials TRIALS] [--jobs JOBS] "
            "[--out OUT] [--storage STORAGE] [--study STUDY] [--seed SEED] [--no-prune] "
            "[--threads N] "
        )
        for line in (
            f"Other flags are fixed settings of every trial (as for train {agent}).",
            "--trials TRIALS trials in all [default: 20]",
            "--jobs JOBS worker processes [default: 1]",
            f"--out OUT study folder [default: runs/tune-{agent}-ENV]",
            "--storage STORAGE a database URL [default: sqlite:///OUT/study.db]",
            "--study STUDY the study's name [default: AGENT-ENV]",
            "--seed SEED the study's seed: trial k trains with seed SEED + k [default: 0]",
            "--no-prune run every trial to the end",
            "--threads N BLAS threads per worker",
        ):
            assert line in out, line


def test_tunes_flags_parse_to_the_defaults_its_help_promises(capsys):
    from qlearn.cli import commands, tune

    for agent in ("tabular", "dqn"):
        args = commands.build_parser().parse_args(["tune", agent])
        assert (args.trials, args.jobs, args.out, args.storage, args.study) == (
            20,
            1,
            None,
            None,
            None,
        )
        assert (args.study_seed, args.no_prune, args.threads, args.func) == (
            0,
            False,
            None,
            tune.cmd_tune,
        )
        assert not hasattr(args, "seed")  # each trial's seed comes from the study's
    args = commands.build_parser().parse_args(["tune", "dqn", "--threads", "2", "--no-prune"])
    assert (args.threads, args.no_prune) == (2, True)
    with pytest.raises(SystemExit) as exit:
        main(["tune"])
    assert exit.value.code == 2
    assert "the following arguments are required: AGENT" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit:
        main([*TINY, "--zzz"])
    assert exit.value.code == 2 and capsys.readouterr().err == (
        "qlearn: error: unrecognized arguments: --zzz "
        "(see: python -m qlearn tune tabular --help)\n"
    )


# -- the workers, their trials and their threads --------------------------------------------
def test_a_trial_running_on_another_machine_is_counted_and_left_to_it(tmp_path, capsys):
    with pytest.MonkeyPatch().context() as m:
        fake = FakeTraining(m, [-1.0, None, -3.0])
        assert in_process(*TINY, "--trials", "1", cwd=tmp_path, capsys=capsys)[0] == 0
        study = optuna.load_study(
            study_name="tabular-qlearn/RobotArm-v0",
            storage=f"sqlite:///{tmp_path / 's' / 'study.db'}",
        )
        elsewhere = study.ask()  # trial 1, taken by a worker on another machine
        elsewhere.set_user_attr("host", "another-machine")
        elsewhere.set_user_attr("pid", 1)
        code, out, _ = in_process(*TINY, "--trials", "3", cwd=tmp_path, capsys=capsys)
    assert code == 0 and out.splitlines()[0].endswith(
        ": 1 of 3 trials done, 1 running elsewhere; 1 more on 1 worker(s)"
    )
    assert [run.config.seed for run in fake.started] == [0, 2]
    assert out.splitlines()[1].startswith("trial 2: -3.000")


def test_threads_reach_every_worker(tmp_path, capsys):
    from qlearn.cli import commands
    from qlearn.harness import threads

    calls = []
    with pytest.MonkeyPatch().context() as m:
        FakeTraining(m, [-1.0])
        m.setattr(commands, "limit_blas_threads", calls.append)  # this process's...
        m.setattr(threads, "limit_blas_threads", calls.append)  # ...and its worker's
        code, _, _ = in_process(
            *TINY, "--trials", "1", "--threads", "3", cwd=tmp_path, capsys=capsys
        )
    assert code == 0 and calls == [3, 3]


def test_one_job_is_worker_0_with_every_trial_left_in_this_process(monkeypatch):
    from qlearn.cli import tune

    calls = []
    monkeypatch.setattr(tune, "work", lambda *args: calls.append(args) or 0)
    monkeypatch.setattr(tune.multiprocessing, "get_context", None)  # no process is made
    assert tune._run_workers({"plan": 1}, 3, 1) == 0
    assert calls == [({"plan": 1}, 0, 3)]


def plan_of(tmp_path, capsys, *flags):
    """The plan a ``tune`` command hands its workers (``TINY`` and ``flags``)."""
    from qlearn.cli import tune

    plans = []
    with pytest.MonkeyPatch().context() as m:
        FakeTraining(m, [])
        m.setattr(tune, "_run_workers", lambda plan, remaining, jobs: plans.append(plan) or 0)
        assert in_process(*TINY, *flags, cwd=tmp_path, capsys=capsys)[0] == 0
    return plans[0]


def fresh(plan, folder, **changes):
    """``plan`` on a new study of its own in ``folder``."""
    (folder / "logs").mkdir(parents=True)
    return plan | {"url": f"sqlite:///{folder / 'study.db'}", "out": str(folder)} | changes


@pytest.mark.slow  # new databases of their own: about 1.5 s of CPU each
def test_a_worker_stops_at_its_quota_or_when_the_study_is_full(tmp_path, capsys):
    from qlearn.cli import tune

    plan = plan_of(tmp_path, capsys)
    done = optuna.trial.TrialState
    with pytest.MonkeyPatch().context() as m:
        fake = FakeTraining(m, [-1.0] * 12)
        # full: 3 trials, and other machines have finished one and pruned one
        full = fresh(plan, tmp_path / "full", trials=3)
        study = optuna.create_study(study_name=plan["name"], storage=full["url"])
        study.add_trial(optuna.trial.create_trial(state=done.COMPLETE, value=0.0))
        study.add_trial(optuna.trial.create_trial(state=done.PRUNED))
        assert tune.work(full, 0, 5) == 0 and len(fake.started) == 1
        # its quota: 2 of a study of 10
        assert tune.work(fresh(plan, tmp_path / "quota", trials=10), 0, 2) == 0
        assert len(fake.started) == 3


@pytest.mark.slow  # new databases of their own: about 1.5 s of CPU each
def test_each_worker_and_each_study_seed_draws_its_own_settings_and_the_same_again(
    tmp_path, capsys
):
    from qlearn.cli import tune

    plan = plan_of(tmp_path, capsys)
    drawn = {}
    with pytest.MonkeyPatch().context() as m:
        fake = FakeTraining(m, [-1.0] * 8)
        for i, (seed, worker) in enumerate([(0, 0), (0, 1), (7, 0), (0, 0)]):
            assert tune.work(fresh(plan, tmp_path / str(i), seed=seed), worker, 1) == 0
            config = fake.started[-1].config
            drawn.setdefault((seed, worker), []).append((config.alpha, config.gamma))
    assert drawn[0, 0][0] == drawn[0, 0][1]  # the same draw again
    firsts = {key: draws[0] for key, draws in drawn.items()}
    assert len(set(firsts.values())) == 3, firsts  # two workers, or two seeds, never alike
