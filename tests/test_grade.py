"""``python -m qlearn grade``: what its help says, and which limits, jobs and overwrite its
flags hand to the grader. Grading itself, and the command's bad input: test_gradebook.py."""

import os

import pytest

from qlearn.cli import commands
from qlearn.grading import gradebook, sandbox


def test_grade_says_what_it_does_and_each_flags_default(capsys):
    with pytest.raises(SystemExit) as exit:
        commands.main(["-h"])
    assert exit.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "grade grade a class: every student's exercise files, each in a sandbox" in out
    with pytest.raises(SystemExit) as exit:
        commands.main(["grade", "-h"])
    assert exit.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert out == (
        "usage: python -m qlearn grade [-h] --out OUT [--jobs JOBS] [--time-limit S] "
        "[--memory-limit GB] [--overwrite] ROSTER_DIR Grade a class: ROSTER_DIR holds one "
        "folder per student with their my_NAME.py files. Each student is graded in a process "
        "of their own, in a scratch copy of their folder, under the sandbox this machine "
        "offers (printed first: bubblewrap, a uid of its own, resource limits, a wall clock). "
        "The gradebook has a row per student and a column per exercise (checks passed/total), "
        "with a feedback file per student beside it (gradebook-feedback/NAME.txt); neither is "
        "replaced without --overwrite. positional arguments: ROSTER_DIR one sub-folder per "
        "student options: -h, --help show this help message and exit --out OUT the gradebook "
        "to write, a .csv --jobs JOBS students at a time [default: the number of cores] "
        "--time-limit S seconds of wall clock per exercise [default: 5] --memory-limit GB "
        "address space of a student's process [default: 2] --overwrite let --out replace a "
        "gradebook"
    )  # the defaults are Limits' documented 5 s and 2 GB


@pytest.fixture
def handed(monkeypatch):
    """What ``grade`` hands to :func:`gradebook.grade_class`, which grades nothing here."""
    calls = []

    def grade_class(roster, out, limits, jobs=1, overwrite=False):
        calls.append((roster, out, limits, jobs, overwrite))

    monkeypatch.setattr(gradebook, "grade_class", grade_class)
    return calls


def test_the_flags_reach_the_grader_and_jobs_default_to_the_cores(handed, monkeypatch):
    assert commands.main(["grade", "r", "--out", "g.csv"]) == 0
    assert handed.pop() == ("r", "g.csv", sandbox.Limits(), os.cpu_count(), False)
    args = ["grade", "r", "--out", "g.csv", "--jobs", "3", "--time-limit", "2.5"]
    assert commands.main([*args, "--memory-limit", "0.5", "--overwrite"]) == 0
    limits = sandbox.Limits(time=2.5, memory_gb=0.5)
    assert handed.pop() == ("r", "g.csv", limits, 3, True)
    monkeypatch.setattr(os, "cpu_count", lambda: None)  # a machine that cannot tell
    assert commands.main(["grade", "r", "--out", "g.csv"]) == 0
    assert handed.pop()[3] == 1
    monkeypatch.setattr(os, "cpu_count", lambda: 7)
    assert commands.main(["grade", "r", "--out", "g.csv", "--jobs", "2"]) == 0
    assert handed.pop()[3] == 2  # --jobs wins over the cores


def test_a_flag_grade_does_not_know_is_named_with_the_one_it_has(handed, capsys):
    with pytest.raises(SystemExit) as exit:
        commands.main(["grade", "r", "--out", "g.csv", "--job", "2"])
    assert exit.value.code == 2 and not handed
    assert capsys.readouterr().err == (
        "qlearn: error: unrecognized arguments: --job 2; did you mean --jobs? "
        "(see: python -m qlearn grade --help)\n"
    )
