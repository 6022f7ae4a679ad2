"""python -m qlearn check --all: a folder's exercise files as a score table, JSON and JUnit
XML, exit 0 only when every check passes; the counts are worked out from the files."""

import json
import xml.etree.ElementTree as ET

import pytest

from qlearn.cli.commands import main
from qlearn.teaching import checks, templates

CORRECT_TD_TARGET = """
import numpy as np

def td_target(reward, next_q, terminated, gamma):
    future = np.asarray(next_q).max(axis=-1)
    return np.asarray(reward) + gamma * (1 - np.asarray(terminated, float)) * future
"""
NO_MASK = CORRECT_TD_TARGET.replace(" * (1 - np.asarray(terminated, float))", "")


def check(*args, capsys):
    code = main(["check", *map(str, args)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture
def folder(tmp_path):
    """td_target without the terminal mask (2 of 3 checks), huber_loss's template (0 of 1:
    not written yet), a q_update file that defines no q_update, and a file no exercise
    is called (ignored)."""
    (tmp_path / "my_td_target.py").write_text(NO_MASK)
    templates.write_template("huber_loss", tmp_path / "my_huber_loss.py")
    (tmp_path / "my_q_update.py").write_text("x = 1\n")
    (tmp_path / "my_notes.py").write_text("raise SystemExit('not an exercise')\n")
    return tmp_path


def test_the_score_table_gives_each_files_checks_passed_and_its_first_hint(folder, capsys):
    code, out, err = check("--all", "--dir", folder, capsys=capsys)
    assert code == 1 and err == "", err
    lines = out.splitlines()
    assert lines[0].split() == ["exercise", "passed", "first", "failure"]
    rows = {line.split()[0]: line.split(None, 2)[1:] for line in lines[1:5]}
    assert list(rows) == ["td_target", "q_update", "huber_loss", "total"]  # lessons' order
    assert rows["td_target"][0] == "2/3" and "(1 - terminated)" in rows["td_target"][1]
    assert rows["q_update"] == [
        "0/1",
        f"{folder}/my_q_update.py defines no q_update; the q_update check needs q_update",
    ]
    assert rows["huber_loss"][0] == "0/1" and "not written yet" in rows["huber_loss"][1]
    assert rows["total"] == ["2/5", "0 of 3 exercises pass"]
    assert "python -m qlearn check NAME --file FILE" in out


def test_a_folder_whose_every_check_passes_exits_0(tmp_path, capsys):
    (tmp_path / "my_td_target.py").write_text(CORRECT_TD_TARGET)
    code, out, _ = check("--all", "--dir", tmp_path, capsys=capsys)
    assert code == 0, out
    assert out.splitlines() == [
        "exercise   passed  first failure",
        "td_target  3/3",
        "total      3/3     1 of 1 exercises pass",
    ]


def test_json_holds_every_check_of_every_file(folder, capsys):
    code, out, _ = check("--all", "--dir", folder, "--json", capsys=capsys)
    report = json.loads(out)
    assert code == 1 and (report["passed"], report["total"], report["ok"]) == (2, 5, False)
    td, q, huber = report["exercises"]
    assert [c["ok"] for c in td["checks"]] == [True, False, True]
    assert [c["check"] for c in td["checks"]] == checks.titles("td_target")
    assert td["checks"][0]["message"] is None and "(1 - terminated)" in td["checks"][1]["message"]
    assert (q["passed"], q["total"], q["file"]) == (0, 1, str(folder / "my_q_update.py"))
    assert "defines no q_update" in q["error"] and not q["checks"][0]["ok"]
    assert huber["error"] is None and "not written yet" in huber["checks"][0]["message"]


def test_junit_has_a_case_per_check_a_failure_per_wrong_one_an_error_per_unrun_one(
    folder, tmp_path, capsys
):
    report = tmp_path / "report.xml"
    code, out, _ = check("--all", "--dir", folder, "--junit", report, capsys=capsys)
    assert code == 1 and out.startswith("exercise"), out  # the table still printed
    suites = ET.parse(report).getroot()
    summary = [(s.get("name"), s.get("tests"), s.get("failures"), s.get("errors")) for s in suites]
    assert summary == [
        ("td_target", "3", "1", "0"),
        ("q_update", "1", "0", "1"),
        ("huber_loss", "1", "1", "0"),
    ]
    td = suites[0]
    assert [case.get("name") for case in td] == checks.titles("td_target")
    assert [child.tag for case in td for child in case] == ["failure"]
    assert "(1 - terminated)" in td[1][0].get("message")
    assert suites[1][0][0].tag == "error"


def test_one_exercise_can_be_reported_as_json_too(tmp_path, capsys):
    answer = tmp_path / "mine.py"
    answer.write_text(CORRECT_TD_TARGET)
    code, out, _ = check("td_target", "--file", answer, "--json", capsys=capsys)
    assert code == 0 and json.loads(out)["exercises"][0]["passed"] == 3


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["td_target", "--all"], "--all checks every file in --dir; td_target does not go"),
        (["--all", "--file", "x.py"], "--all checks every file in --dir; --file does not go"),
        (["--all", "--template"], "--template does not go with it"),
        (["td_target", "--dir", "."], "--dir goes with --all"),
        (["--all", "--dir", "nowhere"], "--dir nowhere: no such folder"),
        (["--all", "--dir", "."], ". holds no exercise files: each is named my_NAME.py"),
        (["--json"], "name the exercise"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, fragment, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, out, err = check(*args, capsys=capsys)
    assert code == 2 and err.count("\n") == 1 and fragment in err, err
    assert list(tmp_path.iterdir()) == []


# -- issue 33, eleventh mutation pass: what the tests above did not reach ----------------------


def test_check_help_says_what_each_flag_does_and_lists_every_exercise_sorted(monkeypatch, capsys):
    monkeypatch.setenv("COLUMNS", "1000")  # argparse wraps help to the terminal's width
    with pytest.raises(SystemExit) as exit:
        main(["check", "-h"])
    assert exit.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert out == (
        "usage: python -m qlearn check [-h] [--file FILE] [--template] [--all] [--dir DIR] "
        "[--json] [--junit FILE] [exercise] Check a lesson exercise and say PASS or FAIL: "
        "the functions in your own file (--file), or the library's code if you edited it in "
        "place. --template writes a starter file; --all checks every my_NAME.py in a folder. "
        f"Exercises: {', '.join(sorted(checks.EXERCISES))} positional arguments: exercise the "
        "exercise; omit it to list them all options: -h, --help show this help message and "
        "exit --file FILE your answer, e.g. my_adam.py (the library is not touched) "
        "--template write a starter file (to --file or my_EXERCISE.py) with the signatures "
        "and docstrings; never overwrites --all check every exercise whose file (my_NAME.py) "
        "is in --dir; print a score table --dir DIR the folder --all looks in [default: this "
        "one] --json print the results as JSON instead --junit FILE also write the results "
        "as JUnit XML (replaced if there)"
    )
    assert "adam, categorical_projection, dense_backward" in out  # sorted, not the lessons'


def test_check_alone_lists_the_exercises_and_refuses_a_flag_that_needs_one(capsys):
    code, out, err = check(capsys=capsys)
    assert code == 0 and err == ""
    assert out.split()[0] == "td_target"  # the table of exercises, in the lessons' order
    for flags in (["--file", "x.py"], ["--template"], ["--junit", "r.xml"]):
        code, out, err = check(*flags, capsys=capsys)
        assert (code, out) == (2, "")
        assert err == (
            "qlearn: error: name the exercise, e.g. python -m qlearn check adam --template\n"
        )


def test_template_writes_my_exercise_py_or_the_file_named_and_says_how_to_check_it(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    code, out, err = check("huber_loss", "--template", capsys=capsys)
    assert (code, err) == (0, "")
    assert out == (
        "wrote my_huber_loss.py: fill in the bodies, then run: python -m qlearn check "
        "huber_loss --file my_huber_loss.py\n"
    )
    assert "def huber_loss(" in (tmp_path / "my_huber_loss.py").read_text()
    (tmp_path / "sub").mkdir()
    code, out, _ = check("td_target", "--template", "--file", "sub/mine.py", capsys=capsys)
    assert code == 0 and out == (
        "wrote sub/mine.py: fill in the bodies, then run: python -m qlearn check td_target "
        "--file sub/mine.py\n"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["my_huber_loss.py", "sub"]
    assert [p.name for p in (tmp_path / "sub").iterdir()] == ["mine.py"]


@pytest.mark.parametrize("under", ["afile/my_adam.py", "afile/deeper/my_adam.py"])
def test_a_template_under_a_file_is_a_file_system_error_exit_1(
    under, tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("")
    code, out, err = check("adam", "--template", "--file", under, capsys=capsys)
    assert (code, out) == (1, "")
    assert err == (
        f"qlearn: error: {under}: Not a directory (files already saved are untouched)\n"
    )
    assert (tmp_path / "afile").read_text() == ""


def test_one_exercise_to_junit_writes_the_file_and_prints_no_table(tmp_path, capsys):
    answer, report = tmp_path / "mine.py", tmp_path / "report.xml"
    answer.write_text(NO_MASK)
    code, out, _ = check("td_target", "--file", answer, "--junit", report, capsys=capsys)
    assert (code, out) == (1, "")  # one check of three fails
    (suite,) = ET.parse(report).getroot()
    assert (suite.get("name"), suite.get("tests"), suite.get("failures")) == (
        "td_target",
        "3",
        "1",
    )
    assert report.read_text().startswith("<?xml version='1.0' encoding='utf-8'?>\n")
    assert report.read_text().endswith("</testsuites>\n")


def test_the_library_in_place_is_reported_with_no_file(capsys):
    code, out, _ = check("td_target", "--json", capsys=capsys)
    report = json.loads(out)
    assert code == 0 and report["exercises"][0]["file"] is None
    assert (report["passed"], report["total"], report["ok"]) == (3, 3, True)


def test_the_table_ends_with_how_to_see_why_and_the_json_is_indented_one_space(folder, capsys):
    _, out, _ = check("--all", "--dir", folder, capsys=capsys)
    assert out.splitlines()[-2:] == [
        "",
        "why: python -m qlearn check NAME --file FILE prints every check of one file",
    ]
    _, out, _ = check("--all", "--dir", folder, "--json", capsys=capsys)
    assert out.startswith('{\n "exercises": [\n  {\n   "exercise": "td_target",\n   "file": ')


def test_the_junit_file_is_indented_xml_with_each_case_classed_by_its_exercise(
    folder, tmp_path, capsys
):
    report = tmp_path / "report.xml"
    check("--all", "--dir", folder, "--junit", report, capsys=capsys)
    lines = report.read_text().splitlines()
    assert lines[:3] == [
        "<?xml version='1.0' encoding='utf-8'?>",
        '<testsuites name="qlearn check">',
        '  <testsuite name="td_target" tests="3" failures="1" errors="0">',
    ]
    suites = ET.parse(report).getroot()
    assert [c.get("classname") for s in suites for c in s] == ["td_target"] * 3 + [
        "q_update",
        "huber_loss",
    ]
    assert "defines no q_update" in suites[1][0][0].get("message")


def test_all_without_dir_checks_the_folder_it_is_run_in(folder, monkeypatch, capsys):
    monkeypatch.chdir(folder)
    code, out, _ = check("--all", capsys=capsys)
    assert code == 1 and out.splitlines()[-3] == "total       2/5     0 of 3 exercises pass"


def test_the_refusals_that_say_what_to_type_instead_are_given_in_full(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    for args, message in (
        (
            ["td_target", "--dir", "."],
            "--dir goes with --all (python -m qlearn check --all --dir DIR)",
        ),
        (
            ["--all", "--dir", "."],
            ". holds no exercise files: each is named my_NAME.py, as python -m qlearn check "
            "NAME --template writes it (e.g. my_td_target.py)",
        ),
    ):
        code, _, err = check(*args, capsys=capsys)
        assert (code, err) == (2, f"qlearn: error: {message}\n")


def test_a_junit_suite_holds_testcases_only(folder, tmp_path, capsys):
    report = tmp_path / "report.xml"
    check("--all", "--dir", folder, "--junit", report, capsys=capsys)
    suites = ET.parse(report).getroot()
    assert suites.tag == "testsuites" and {s.tag for s in suites} == {"testsuite"}
    assert {case.tag for s in suites for case in s} == {"testcase"}


def test_check_is_listed_with_its_summary_and_refuses_a_flag_it_does_not_know(monkeypatch, capsys):
    monkeypatch.setenv("COLUMNS", "1000")
    with pytest.raises(SystemExit):
        main(["-h"])
    assert "  check     check an exercise you wrote yourself\n" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit:
        main(["check", "td_target", "--bogus"])
    assert exit.value.code == 2
    assert capsys.readouterr().err == (
        "qlearn: error: unrecognized arguments: --bogus (see: python -m qlearn check --help)\n"
    )
