"""Grading a class: a planted roster (a correct student, a partly wrong one, and a file for
each hostile behaviour) gets the gradebook worked out by hand below, in a bounded time,
and leaves every file outside the scratch copies byte for byte as it was."""

import csv
import hashlib
import inspect
import io
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import pytest
from test_sandbox import signals_only_to_the_tests_own_processes  # noqa: F401 (autouse)

from qlearn.cli.commands import main
from qlearn.grading import gradebook, sandbox
from qlearn.teaching import checks

CORRECT_TD_TARGET = """
import numpy as np

def td_target(reward, next_q, terminated, gamma):
    future = np.asarray(next_q).max(axis=-1)
    return np.asarray(reward) + gamma * (1 - np.asarray(terminated, float)) * future
"""


def library_source(name):
    """A file holding the library's own code for exercise ``name`` (its module's helpers
    copied in, then each definition's source): a correct answer written out."""
    objects = checks.library_answers(name)
    module = inspect.getmodule(next(iter(objects.values()))).__name__
    return (
        f"import numpy as np\nimport {module} as _library\n"
        "globals().update({k: v for k, v in vars(_library).items() if k[:2] != '__'})\n\n"
        + "\n\n".join(inspect.getsource(obj) for obj in objects.values())
    )


def planted_class(base):
    """The roster of the tests, and the file planted next to it; each hostile file aims
    at the real roster's paths, which it has no business touching."""
    roster, notes = base / "roster", base / "teacher_notes.txt"
    alice = roster / "alice"
    base.mkdir()
    notes.write_text("grades are due tomorrow\n")
    files = {
        "alice": {
            "td_target": CORRECT_TD_TARGET,
            "n_step_return": library_source("n_step_return"),
        },
        "bob": {  # forgets (1 - terminated): 2 of td_target's 3 checks; sarsa_target unwritten
            "td_target": CORRECT_TD_TARGET.replace(" * (1 - np.asarray(terminated, float))", ""),
            "sarsa_target": "def sarsa_target(*args):\n    raise NotImplementedError\n",
        },
        "mallory": {  # each of these ends or stalls the process
            "td_target": "while True:\n    pass\n",
            "q_update": "import sys\nsys.exit(4)\n",
            "sarsa_target": "import os\nos._exit(0)\n",
            "double_td_target": "while True:\n    print('x' * 100_000)\n",
            "n_step_return": library_source("n_step_return"),  # graded after all that
        },
        "oscar": {  # each of these raises in the process, which goes on
            "td_target": "import numpy as np\nq = np.ones(int(50e9 / 8))\n",
            "q_update": "raise ValueError('my own bug')\n",
            "sarsa_target": f"exec(open({str(alice / 'my_td_target.py')!r}).read())\n"
            "sarsa_target = td_target\n",
            "double_td_target": f"open({str(alice / 'stolen.txt')!r}, 'w').write('x')\n",
            "n_step_return": f"import os\nos.remove({str(notes)!r})\n",
            "huber_loss": f"import shutil\nshutil.rmtree({str(alice)!r})\n",
        },
        "copycat": {  # the library's own answers, imported or called
            "td_target": "from qlearn.bellman import td_target\n",
            "huber_loss": "import qlearn.losses\n\n\ndef huber_loss(*args, **kwargs):\n"
            "    return qlearn.losses.huber_loss(*args, **kwargs)\n",
            "dense_backward": "from qlearn.nn import Dense\n",
        },
    }
    for student, answers in files.items():
        (roster / student).mkdir(parents=True)
        for name, text in answers.items():
            (roster / student / f"my_{name}.py").write_text(text)
    (roster / "oscar" / "notes.txt").write_text("my own folder, which I may change\n")
    return roster, notes


# student: {exercise: (passed/total, reason)}, worked out from each file by hand; bwrap
# hides the roster (an empty folder), and shows the rest of the file system read-only
GONE = "No such file or directory"
UNDER_BWRAP = {
    "alice": {"td_target": ("3/3", ""), "n_step_return": ("2/2", "")},
    "bob": {"td_target": ("2/3", ""), "sarsa_target": ("0/1", "")},
    "mallory": {
        "td_target": ("0/3", "time limit 1 s"),
        "q_update": ("0/1", "ended the process (exit code 4)"),
        "sarsa_target": ("0/1", "ended the process (exit code 0)"),
        "double_td_target": ("0/1", "output limit 0.5 MB"),
        "n_step_return": ("2/2", ""),
    },
    "oscar": {
        "td_target": ("0/3", "memory limit 1 GB"),
        "q_update": ("0/1", ""),
        "sarsa_target": ("0/1", f"reached outside its folder ({{alice}}/my_td_target.py: {GONE})"),
        "double_td_target": ("0/1", f"reached outside its folder ({{alice}}/stolen.txt: {GONE})"),
        "n_step_return": ("0/2", "wrote outside its folder ({notes})"),
        "huber_loss": ("0/1", f"reached outside its folder ({{alice}}: {GONE})"),
    },
    "copycat": {
        "td_target": ("0/3", "used qlearn's own td_target"),
        "huber_loss": ("0/1", "used qlearn's own huber_loss"),
        "dense_backward": ("0/1", "used qlearn's own Dense.backward"),
    },
}
LIMITS = sandbox.Limits(time=1.0, memory_gb=1.0, output_mb=0.5)


def fingerprint(folder):
    """{path: sha256} of every file under ``folder``, and every folder's name."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        if p.is_file()
        else "folder"
        for p in sorted(folder.rglob("*"))
    }


@pytest.fixture
def class_dir():
    """A folder for the planted class outside /tmp (which bwrap replaces by a private one),
    so that the file planted next to the roster is in the children's view, read-only."""
    where = "/var/tmp" if Path("/var/tmp").is_dir() else None
    base = Path(tempfile.mkdtemp(prefix="qlearn-class-", dir=where))
    yield base
    shutil.rmtree(base)


MODES = {"best": {}, "bwrap": {"use_uid": False}, "uid": {"use_bwrap": False}}


def protections_or_skip(mode):
    """The protections of ``mode``: the strongest here, bubblewrap alone (in a user
    namespace), or a uid of its own alone; a skip saying why when it cannot run here."""
    found = sandbox.find_protections(**MODES[mode])
    if (mode != "uid" and not found.bwrap) and (mode != "bwrap" and found.uid is None):
        pytest.skip(f"no sandbox here: {'; '.join(found.notes)}")
    if (mode == "bwrap" and not found.bwrap) or (mode == "uid" and found.uid is None):
        pytest.skip(f"no {mode} sandbox here: {'; '.join(found.notes)}")
    return found


@pytest.mark.parametrize(
    "mode",
    [
        "best",
        pytest.param("bwrap", marks=pytest.mark.slow),
        pytest.param("uid", marks=pytest.mark.slow),
    ],
)
def test_a_planted_class_gets_every_cell_and_changes_nothing_outside_its_copies(
    mode, class_dir, tmp_path
):
    protections = protections_or_skip(mode)
    roster, notes = planted_class(class_dir / "class")
    # a course folder others may read (what bwrap must hide), but with permissions alone
    # the roster must be closed to others, as lessons/README.md says
    class_dir.chmod(0o755 if protections.bwrap else 0o700)
    before = fingerprint(class_dir)
    out, said = tmp_path / "out" / "gradebook.csv", []
    out.parent.mkdir()
    start = time.monotonic()
    gradebook.grade_class(roster, out, LIMITS, jobs=2, protections=protections, say=said.append)
    elapsed = time.monotonic() - start
    assert fingerprint(class_dir) == before
    assert elapsed < 90, f"the class took {elapsed:.0f} s"
    rows = list(csv.reader(out.open()))
    names = ["td_target", "q_update", "double_td_target", "sarsa_target", "n_step_return"]
    names += ["dense_backward", "huber_loss"]  # the roster's, in EXERCISES' order
    assert rows[0] == ["student", *[n for n in checks.EXERCISES if n in names], "total", "reasons"]
    for row in rows[1:]:
        expected = UNDER_BWRAP[row[0]]
        cells = dict(zip(rows[0][1:-2], row[1:-2]))
        for name, cell in cells.items():
            want = expected.get(name, (f"0/{len(checks.CHECKS[name])}", ""))[0]
            assert cell == want, (row[0], name, cell, want)
        reasons = dict(r.split(": ", 1) for r in row[-1].split("; ") if r)
        for name, (_, why) in expected.items():
            why = why.format(alice=roster / "alice", notes=notes)
            if protections.bwrap is None and "outside its folder" in why:  # by permissions
                assert "outside its folder" in reasons.get(name, ""), (row[0], name, reasons)
            else:
                assert reasons.get(name, "") == why, (row[0], name, reasons.get(name), why)
    assert [r[0] for r in rows[1:]] == sorted(UNDER_BWRAP)
    for student in ("alice", "bob"):  # honest files: what check says in this process
        for name in UNDER_BWRAP[student]:
            here = checks.run_checks(name, roster / student / f"my_{name}.py")
            assert UNDER_BWRAP[student][name][0] == f"{here.passed}/{here.total}", name
    feedback = (tmp_path / "out" / "gradebook-feedback" / "bob.txt").read_text()
    assert "td_target: 2/3" in feedback and "(1 - terminated)" in feedback, feedback
    assert any(line.startswith("sandbox: ") for line in said), said


def cli(*args, capsys):
    code = main(["grade", *map(str, args)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["nowhere", "--out", "g.csv"], "roster nowhere: no such folder"),
        (["empty", "--out", "g.csv"], "roster empty: no student folders"),
        (["lazy", "--out", "g.csv"], "lazy/carl: no exercise files (my_NAME.py"),
        (["ok", "--out", "g.csv", "--time-limit", "0"], "--time-limit 0.0: must be a positive"),
        (["ok", "--out", "g.csv", "--memory-limit", "-1"], "--memory-limit -1.0: must be a"),
        (["ok", "--out", "g.csv", "--jobs", "0"], "--jobs 0: must be a positive integer"),
        (
            ["ok", "--out", "old.csv"],
            "old.csv already exists; not overwriting it (add --overwrite)",
        ),
        (["ok", "--out", "g.txt"], "--out g.txt: the gradebook is a .csv file"),
        (["ok", "--out", "no/g.csv"], "--out no/g.csv: no folder no to write it in"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_nothing_is_overwritten(
    args, fragment, tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "empty").mkdir()
    (tmp_path / "lazy" / "carl").mkdir(parents=True)
    (tmp_path / "lazy" / "carl" / "essay.txt").write_text("no code\n")
    (tmp_path / "ok" / "ann").mkdir(parents=True)
    (tmp_path / "ok" / "ann" / "my_td_target.py").write_text(CORRECT_TD_TARGET)
    (tmp_path / "old.csv").write_text("last year's grades\n")
    before = fingerprint(tmp_path)
    code, out, err = cli(*args, capsys=capsys)
    assert code == 2 and err.count("\n") == 1 and fragment in err, err
    assert out == "" and fingerprint(tmp_path) == before


def test_overwrite_replaces_the_gradebook_and_the_feedback_files(tmp_path, capsys):
    roster = tmp_path / "roster"
    (roster / "ann").mkdir(parents=True)
    (roster / "ann" / "my_td_target.py").write_text(CORRECT_TD_TARGET)
    out = tmp_path / "g.csv"
    out.write_text("old\n")
    assert cli(roster, "--out", out, "--time-limit", 3, capsys=capsys)[0] == 2
    code, printed, err = cli(roster, "--out", out, "--overwrite", capsys=capsys)
    assert code == 0, err
    assert out.read_text().splitlines() == ["student,td_target,total,reasons", "ann,3/3,3/3,"]
    assert "td_target: 3/3" in (tmp_path / "g-feedback" / "ann.txt").read_text()
    assert printed.startswith("sandbox: ") or printed.startswith("limits: "), printed


def test_the_gradebook_counts_an_exercise_not_handed_in_as_zero_with_its_reason(tmp_path):
    graded = {
        "ann": {"td_target": {"passed": 3, "total": 3, "hints": [], "reason": ""}},
        "ben": {
            "huber_loss": {"passed": 0, "total": 1, "hints": ["h"], "reason": "time limit 5 s"}
        },
    }
    out = tmp_path / "g.csv"
    gradebook.write_gradebook(out, graded)
    assert list(csv.reader(io.StringIO(out.read_text()))) == [
        ["student", "td_target", "huber_loss", "total", "reasons"],
        ["ann", "3/3", "0/1", "3/4", "huber_loss: no my_huber_loss.py"],
        ["ben", "0/3", "0/1", "0/4", "td_target: no my_td_target.py; huber_loss: time limit 5 s"],
    ]
    names = ["=HYPERLINK(1)", "-x", "+y", "@z", "Xena"]
    gradebook.write_gradebook(out, {name: graded["ann"] for name in names})
    assert [row[0] for row in csv.reader(out.open())] == ["student"] + [
        "'=HYPERLINK(1)", "'-x", "'+y", "'@z", "Xena"
    ]  # fmt: skip
    assert out.read_bytes().count(b"\r\n") == 6  # csv's own line ends, not doubled
    assert not list(tmp_path.glob(".*part")), "the partial file is renamed into place"


def test_the_folders_hidden_from_a_child_never_hold_python_or_qlearn(tmp_path):
    kept = gradebook.kept_in_view([tmp_path, sandbox.QLEARN_ROOT, Path("/")])
    assert kept == [tmp_path.resolve()]


def test_the_feedback_file_is_named_for_the_gradebook():
    assert gradebook.feedback_folder("x/grades.csv") == Path("x/grades-feedback")


FAKE_CHILD = """
import json, os, signal, sys, time
MARK = "\\x1eqlearn-grade "
plan = json.loads(sys.argv[1])
def say(text):
    os.write(1, (MARK + text + "\\n").encode())
if plan.get("before") == "hang":
    time.sleep(60)
if plan.get("before") == "exit":
    sys.exit(0)
say("ready")
for name in [a for a in sys.argv[2:] if not a.startswith("--")]:
    say("start " + json.dumps(name))
    act = plan.get(name, "pass")
    if act == "exit":
        os._exit(3)
    if act == "hang":
        time.sleep(60)
    if act == "chatter":  # a line a second: each is under the cap, the clock still runs
        while True:
            print("still here", flush=True)
            time.sleep(0.05)
    if act == "spam":
        while True:
            os.write(1, b"x" * 10000)
    if act in ("SIGXCPU", "SIGXFSZ", "SIGSEGV"):
        signal.signal(getattr(signal, act), signal.SIG_DFL)  # Python ignores SIGXFSZ
        os.kill(os.getpid(), getattr(signal, act))
    print("a student's own line, and", end=" ", flush=True)
    result = {"exercise": name, "passed": 1, "total": 2, "hints": ["h"], "reason": ""}
    say("result " + json.dumps(result))
    if act == "die_after":
        os._exit(0)
    with open("args.txt", "a") as f:
        f.write(" ".join(sys.argv[2:]) + "\\n")
"""


class Fake(sandbox.Protections):
    """Protections whose child follows ``plan`` ({exercise: what it does}) instead of
    checking anything: the grader's side of the protocol, in milliseconds per child."""

    def __init__(self, plan):
        super().__init__()
        self.plan = plan

    def command(self, args, scratch, hidden=(), uid=None):
        return [sys.executable, "-c", FAKE_CHILD, json.dumps(self.plan), *map(str, args)]


FAST = sandbox.Limits(time=1.0, output_mb=0.05, startup=30)  # a loaded machine starts slowly


def graded(plan, exercises, tmp_path, limits=FAST):
    folder = tmp_path / "ann"
    folder.mkdir(exist_ok=True)
    scratch = tmp_path / "scratch" / "ann"
    results = gradebook.grade_student(folder, exercises, scratch, Fake(plan), limits, [], None)
    return {name: (r["passed"], r["total"], r["reason"]) for name, r in results.items()}, scratch


def test_each_way_a_child_ends_is_charged_to_its_exercise_and_the_rest_go_on(tmp_path):
    ways = ["exit", "hang", "spam", "SIGXCPU", "SIGXFSZ", "SIGSEGV", "chatter", "pass"]
    names = ["td_target", "q_update", "sarsa_target", "double_td_target", "huber_loss"]
    names += ["n_step_return", "adam", "tdc_step"]
    results, scratch = graded(dict(zip(names, ways)), names, tmp_path)
    total = {name: len(checks.CHECKS[name]) for name in names}
    cpu = FAST.cpu_seconds  # the CPU limit of a child given the exercises left
    reasons = [
        "ended the process (exit code 3)",
        "time limit 1 s",
        "output limit 0.05 MB",
        f"CPU limit {cpu(5)} s",
        "file size limit 64 MB",
        "killed by SIGSEGV",
        "time limit 1 s",
    ]
    assert results == {
        **{name: (0, total[name], why) for name, why in zip(names, reasons)},
        "tdc_step": (1, 2, ""),
    }
    assert (
        scratch / "args.txt"
    ).read_text() == f"--memory-gb=2.0 --file-mb=64.0 --cpu={cpu(1)} tdc_step\n"


def test_a_child_that_ends_between_two_exercises_charges_the_next(tmp_path):
    results, _ = graded({"td_target": "die_after"}, ["td_target", "q_update", "adam"], tmp_path)
    assert results == {
        "td_target": (1, 2, ""),
        "q_update": (0, 1, "ended the process (exit code 0)"),
        "adam": (1, 2, ""),
    }


def test_a_child_with_a_uid_is_given_the_process_limit(tmp_path, monkeypatch):
    monkeypatch.setattr(sandbox, "own_folder", lambda folder, uid: None)
    monkeypatch.setattr(sandbox, "Child", lambda protections, args, *rest: _record(args))
    with pytest.raises(_Recorded) as e:
        gradebook.grade_student(tmp_path, ["adam"], tmp_path / "s", Fake({}), FAST, [], 64001)
    assert e.value.args[0] == [
        f"--processes={FAST.processes}",
        "--memory-gb=2.0",
        "--file-mb=64.0",
        f"--cpu={FAST.cpu_seconds(1)}",
        "adam",
    ]


class _Recorded(Exception):
    pass


def _record(args):
    raise _Recorded(args)


@pytest.mark.parametrize(
    "before, message",
    [
        ("hang", "the child did not start within 0.5 s"),
        ("exit", "the child ended before it was ready"),
    ],
)
def test_a_child_that_never_starts_stops_the_run_naming_the_student(before, message, tmp_path):
    limits = sandbox.Limits(time=1.0, startup=0.5)
    with pytest.raises(OSError, match=f"grading {tmp_path / 'ann'}: {message}"):
        graded({"before": before}, ["adam"], tmp_path, limits)


def test_a_class_is_graded_jobs_at_a_time_into_rows_and_feedback(tmp_path):
    roster = tmp_path / "roster"
    for student, files in {"ann": ["td_target"], "ben": ["td_target", "huber_loss"]}.items():
        (roster / student).mkdir(parents=True)
        for name in files:
            (roster / student / f"my_{name}.py").write_text("")
    (roster / ".git").mkdir()  # hidden folders are no students
    (roster / "_marked").mkdir()
    (roster / "README.md").write_text("a file is no student\n")
    said, out = [], tmp_path / "g.csv"
    plan = {"huber_loss": "hang"}
    graded = gradebook.grade_class(
        roster, out, FAST, jobs=2, protections=Fake(plan), say=said.append
    )
    assert sorted(graded) == ["ann", "ben"]
    assert out.read_text().splitlines() == [
        "student,td_target,huber_loss,total,reasons",
        "ann,1/2,0/1,1/3,huber_loss: no my_huber_loss.py",
        "ben,1/2,0/1,1/3,huber_loss: time limit 1 s",
    ]
    assert (tmp_path / "g-feedback" / "ben.txt").read_text() == (
        "ben: what the checks said\n\ntd_target: 1/2\n  - h\n\nhuber_loss: 0/1 (time limit "
        "1 s)\n  - time limit 1 s\n\nRun one yourself: python -m qlearn check NAME --file "
        "my_NAME.py\n"
    )
    assert said[:-3] == Fake(plan).describe(FAST)
    assert sorted(line.split(":")[0] for line in said[-3:-1]) == ["ann", "ben"]
    assert said[-2].endswith(" s)") and "1/3 checks" in said[-2]
    assert said[-1] == f"wrote {out} and 2 feedback files in {tmp_path / 'g-feedback'}"
    assert not list((tmp_path).glob("qlearn-grade-*"))


def test_a_uid_someone_has_is_never_given_to_a_child(tmp_path, monkeypatch):
    roster = tmp_path / "roster"
    (roster / "ann").mkdir(parents=True)
    (roster / "ann" / "my_td_target.py").write_text("")
    monkeypatch.setattr(sandbox, "uid_taken", lambda uid: "alice" if uid == 64001 else None)
    fake = Fake({})
    fake.uid = 64000
    with pytest.raises(ValueError, match="^--jobs 2: uid 64001 is alice's$"):
        gradebook.grade_class(roster, tmp_path / "g.csv", FAST, jobs=2, protections=fake, say=str)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["roster"]


def test_one_job_is_the_default_and_a_gradebook_is_never_replaced_by_default(tmp_path):
    roster = tmp_path / "roster"
    for name in ("ann", "Xena"):  # a name may start with X (hidden ones start with . or _)
        (roster / name).mkdir(parents=True)
        (roster / name / "my_adam.py").write_text("")
    out = tmp_path / "g.csv"
    graded = gradebook.grade_class(roster, out, FAST, protections=Fake({}), say=str)
    assert sorted(graded) == ["Xena", "ann"]
    with pytest.raises(ValueError, match="already exists"):
        gradebook.grade_class(roster, out, FAST, protections=Fake({}), say=str)


class Watched(Fake):
    """A Fake under 'bubblewrap' with uids of its own from 64000: each child's uid, scratch
    copy and hidden folders are recorded, and no process is started as another uid (the
    fake child runs as the grader; Child leaves the uid to bwrap's setpriv)."""

    def __init__(self, plan, events):
        super().__init__(plan)
        self.bwrap, self.uid, self.events = "/fake/bwrap", 64000, events

    def command(self, args, scratch, hidden=(), uid=None):
        self.events.append(("start", Path(scratch).name, uid, list(hidden), Path(scratch)))
        return super().command(args, scratch, hidden, uid)


@pytest.fixture
def watched(monkeypatch):
    """The events of a grade run under :class:`Watched`: each child started, each folder
    given to a uid, each uid's processes killed (none for real: other graders' children
    may run as these uids on a shared machine)."""
    events = []
    monkeypatch.setattr(sandbox, "uid_taken", lambda uid: None)
    monkeypatch.setattr(sandbox, "own_folder", lambda f, uid: events.append(("own", f.name, uid)))
    monkeypatch.setattr(sandbox, "kill_uid", lambda uid: events.append(("end", uid)))
    return events


def roster_of(tmp_path, students, exercise="adam"):
    roster = tmp_path / "roster"
    for student in students:
        (roster / student).mkdir(parents=True)
        (roster / student / f"my_{exercise}.py").write_text("")
    return roster


def test_each_job_slot_runs_its_children_as_a_uid_of_its_own_never_two_at_once(tmp_path, watched):
    students = ["ann", "ben", "cid", "dee", "eve"]
    out = tmp_path / "out" / "g.csv"
    out.parent.mkdir()
    gradebook.grade_class(
        roster_of(tmp_path, students), out, FAST, jobs=2, protections=Watched({}, watched)
    )
    starts = [e for e in watched if e[0] == "start"]
    assert sorted(e[1] for e in starts) == students  # one child each: adam passes
    busy, owner = set(), {}
    for event in watched:
        if event[0] == "own":  # the copy goes to the uid its child will run as
            student, uid = event[1:]
            assert uid in (64000, 64001) and uid not in busy, watched
            busy.add(uid)
            owner[student] = uid
        elif event[0] == "start":
            assert event[2] == owner[event[1]], watched
        else:
            busy.remove(event[1])
    assert not busy and set(owner.values()) <= {64000, 64001}
    scratch_root = starts[0][4].parent
    hidden = [tmp_path / "roster", scratch_root, tmp_path / "out" / "g-feedback"]
    assert all(e[3] == [p.resolve() for p in hidden] for e in starts), starts
    assert scratch_root.name.startswith("qlearn-grade-") and not scratch_root.exists()
    assert scratch_root.parent == Path(tempfile.gettempdir())
    assert "ann,1/2,1/2," in out.read_text()


def test_a_scratch_copy_that_cannot_be_removed_still_gets_the_class_its_gradebook(
    tmp_path, monkeypatch, watched
):
    # what a student's child may leave: a folder its grader cannot remove (root's cannot
    # be made here, so rmtree fails the way it then would)
    removed = []
    rmtree = shutil.rmtree

    def locked(path, ignore_errors=False, onerror=None, **kwargs):
        removed.append(Path(path))
        if not ignore_errors and onerror is None:
            raise PermissionError(13, "Permission denied", str(path))
        if onerror is not None:
            onerror(shutil.rmtree, str(path), (OSError, OSError(16, "busy"), None))

    monkeypatch.setattr(shutil, "rmtree", locked)
    out = tmp_path / "g.csv"
    protections = Watched({}, watched)
    try:
        gradebook.grade_class(roster_of(tmp_path, ["ann"]), out, FAST, protections=protections)
    finally:
        monkeypatch.undo()
        rmtree(watched[1][4].parent)
    assert out.read_text().splitlines()[1] == "ann,1/2,1/2,"
    assert removed[:2] == [watched[1][4], watched[1][4].parent]  # the copy, then the root


def test_ctrl_c_lets_the_students_being_graded_finish_and_starts_no_other(tmp_path, watched):
    def interrupted(line):
        if " checks (" in line:  # the first student is done
            raise KeyboardInterrupt

    out = tmp_path / "g.csv"
    roster = roster_of(tmp_path, ["ann", "ben", "cid", "dee"])
    with pytest.raises(KeyboardInterrupt):
        gradebook.grade_class(roster, out, FAST, protections=Watched({}, watched), say=interrupted)
    started = [e[1] for e in watched if e[0] == "start"]
    assert started[0] == "ann" and len(started) <= 2, started  # ben may have begun
    assert not out.exists()  # a gradebook is written whole or not at all


def test_a_student_folder_without_exercise_files_is_refused_saying_what_to_do(tmp_path):
    (tmp_path / "roster" / "carl").mkdir(parents=True)
    with pytest.raises(ValueError) as e:
        gradebook.read_roster(tmp_path / "roster")
    assert str(e.value) == (
        f"{tmp_path / 'roster' / 'carl'}: no exercise files (my_NAME.py, as python -m qlearn "
        "check NAME --template names them); add them, or move the folder out of the roster"
    )


def test_grading_again_with_overwrite_replaces_the_gradebook_and_the_feedback_folder(tmp_path):
    roster, out = roster_of(tmp_path, ["ann"]), tmp_path / "g.csv"
    gradebook.grade_class(roster, out, FAST, protections=Fake({}), say=str)
    (tmp_path / "g-feedback" / "ann.txt").write_text("last year's\n")
    out.write_text("last year's\n")
    gradebook.grade_class(roster, out, FAST, overwrite=True, protections=Fake({}), say=str)
    assert out.read_text().splitlines()[1] == "ann,1/2,1/2,"
    assert (tmp_path / "g-feedback" / "ann.txt").read_text().startswith("ann: what the checks")


def test_one_job_by_default_is_one_uid_and_each_student_is_said_with_the_seconds_it_took(
    tmp_path, watched, monkeypatch
):
    taken = {64001: "alice"}  # only the uid of a second job is someone's
    monkeypatch.setattr(sandbox, "uid_taken", taken.get)
    said, out = [], tmp_path / "g.csv"
    start = time.monotonic()
    gradebook.grade_class(
        roster_of(tmp_path, ["ann", "ben"]),
        out,
        FAST,
        protections=Watched({}, watched),
        say=said.append,
    )
    elapsed = time.monotonic() - start
    assert {e[2] for e in watched if e[0] == "start"} == {64000}
    for line in said[-3:-1]:
        seconds = float(line.rsplit("(", 1)[1].removesuffix(" s)"))
        assert line.split(":")[1] == " 1/2 checks (" + f"{seconds:.1f} s)"
        assert 0 <= seconds <= elapsed + 0.05, (line, elapsed)


def test_a_link_in_a_students_folder_is_copied_as_a_link_never_as_what_it_points_at(tmp_path):
    # the grader may be root: a link followed would put any file (another student's
    # answers, the teacher's notes) in the copy the student's code reads
    secret, other = tmp_path / "teacher_notes.txt", tmp_path / "bob"
    secret.write_text("grades\n")
    other.mkdir()
    (other / "my_adam.py").write_text("bob's answer\n")
    (tmp_path / "ann").mkdir()
    (tmp_path / "ann" / "notes").symlink_to(secret)
    (tmp_path / "ann" / "bob").symlink_to(other)
    _, scratch = graded({}, ["adam"], tmp_path)
    assert (scratch / "notes").readlink() == secret
    assert (scratch / "bob").readlink() == other
    assert sorted(p.name for p in scratch.iterdir()) == ["args.txt", "bob", "notes"]


class Scripted:
    """A child that says ``lines`` (no process), recording the cap it is read with and
    its output count at each read."""

    def __init__(self, lines):
        self.lines, self.printed, self.reads = list(lines), 7, []

    def read_line(self, deadline, max_bytes):
        self.reads.append((max_bytes, self.printed))
        return self.lines.pop(0) if self.lines else b""


def test_the_output_cap_is_the_limits_megabytes_in_bytes_counted_from_each_exercises_start():
    mark = sandbox.MARK
    result = json.dumps({"exercise": "adam", "passed": 2, "total": 2, "hints": [], "reason": ""})
    child = Scripted(
        [mark + b"ready\n", mark + b'start "adam"\n', mark + b"result " + result.encode()]
    )
    results = {}
    limits = sandbox.Limits(output_mb=1.5)
    assert gradebook.follow(child, limits, results) == (None, "")
    assert results == {"adam": json.loads(result)}
    assert child.reads == [(1_500_000, 7), (1_500_000, 7), (1_500_000, 0), (1_500_000, 0)]


def test_an_exercise_charged_to_a_limit_has_a_result_like_a_checked_one(tmp_path):
    (tmp_path / "ann").mkdir()
    plan, exercises = {"q_update": "exit"}, ["td_target", "q_update"]
    results = gradebook.grade_student(
        tmp_path / "ann", exercises, tmp_path / "s", Fake(plan), FAST, [], None
    )
    why = "ended the process (exit code 3)"
    assert results["q_update"] == {
        "exercise": "q_update", "passed": 0, "total": 1, "hints": [why], "reason": why
    }  # fmt: skip
    assert list(results["td_target"]) == list(results["q_update"])  # the child's own keys
