"""qlearn/teaching/checks.py: the machinery behind ``python -m qlearn check``, in process:
what it refuses, what it prints, and where it says a learner's file broke."""

import io
import sys

import pytest

from qlearn.teaching import checks


def test_an_unknown_exercise_is_refused_listing_the_valid_ones_in_order():
    with pytest.raises(ValueError) as refused:
        checks.exercise("nope")
    assert str(refused.value).startswith(
        "no exercise called 'nope'; valid: adam, categorical_projection, dense_backward, "
    )


def test_what_to_write_names_methods_by_their_class_and_functions_alone():
    assert checks.what_to_write("td_target") == "td_target"
    assert checks.what_to_write("adam") == "Adam.__init__, Adam.step"
    assert (
        checks.what_to_write("expected_sarsa_target")
        == "expected_sarsa_target, epsilon_greedy_probs"
    )


def test_the_exercise_table_pads_names_to_the_longest_and_ends_with_the_two_commands(capsys):
    checks.print_exercises()
    lines = capsys.readouterr().out.splitlines()
    # the longest name is categorical_projection, 22 characters
    assert lines[0] == "td_target" + " " * 13 + "  lesson  1  write td_target"
    assert "adam" + " " * 18 + "  lesson  9  write Adam.__init__, Adam.step" in lines
    assert lines[-3:] == [
        "",
        "python -m qlearn check NAME --template   writes my_NAME.py to fill in",
        "python -m qlearn check NAME --file my_NAME.py   checks your file",
    ]


def test_a_learners_file_imports_its_own_helper_and_leaves_sys_path_as_it_was(tmp_path):
    (tmp_path / "my_helper.py").write_text("def td_target(*args):\n    return 7\n")
    answer = tmp_path / "answer.py"
    answer.write_text("from my_helper import td_target\n")
    before = list(sys.path)
    assert checks.load_answers("td_target", answer)["td_target"]() == 7
    assert sys.path == before


def test_a_helper_the_learner_edits_is_imported_afresh_by_the_next_check(tmp_path):
    # a notebook runs check, the learner fixes their helper file, and runs check again
    (tmp_path / "my_helper.py").write_text("def td_target(*args):\n    return 7\n")
    answer = tmp_path / "answer.py"
    answer.write_text("from my_helper import td_target\n")
    assert checks.load_answers("td_target", answer)["td_target"]() == 7
    assert "my_helper" not in sys.modules
    (tmp_path / "my_helper.py").write_text("def td_target(*args):\n    return 80\n")
    assert checks.load_answers("td_target", answer)["td_target"]() == 80


def test_a_file_missing_a_definition_is_refused_naming_what_it_needs(tmp_path):
    answer = tmp_path / "empty.py"
    answer.write_text("def greedy_action(q_s, rng):\n    return 0\n")
    with pytest.raises(ValueError) as refused:
        checks.load_answers("epsilon_greedy", answer)
    assert str(refused.value) == (
        f"{answer} defines no epsilon_greedy; the epsilon_greedy check needs "
        "greedy_action, epsilon_greedy"
    )


SINGULAR = "np.linalg.inv(np.zeros((2, 2)))"  # raises inside numpy's own Python code


DEDENT = "textwrap.dedent(None)"  # a TypeError inside textwrap's own code
DEDENT_SAYS = "expected string or bytes-like object, got 'NoneType'"


def test_a_file_that_breaks_at_import_inside_the_standard_library_is_blamed_on_its_own_line(
    tmp_path,
):
    answer = tmp_path / "answer.py"
    answer.write_text(f"import textwrap\n\n{DEDENT}\n")
    outcome = checks.run_checks("td_target", answer)
    assert (outcome.exercise, outcome.total, outcome.passed) == ("td_target", 3, 0)
    assert outcome.message == (
        f"{answer} does not run: TypeError: {DEDENT_SAYS} (answer.py line 3: {DEDENT})"
    )
    assert outcome.hint == outcome.message


def test_a_check_that_breaks_inside_numpy_is_blamed_on_the_learners_line(tmp_path):
    answer = tmp_path / "answer.py"
    answer.write_text(
        "import numpy as np\n\ndef td_target(reward, next_q, terminated, gamma):\n"
        f"    return {SINGULAR}\n"
    )
    outcome = checks.run_checks("td_target", answer)
    assert outcome.hint == f"LinAlgError: Singular matrix (answer.py line 4: return {SINGULAR})"


def test_a_bare_not_implemented_error_is_not_written_yet(tmp_path):
    answer = tmp_path / "answer.py"
    answer.write_text(
        "def td_target(reward, next_q, terminated, gamma):\n    raise NotImplementedError\n"
    )
    outcome = checks.run_checks("td_target", answer)
    assert outcome.hint == "NotImplementedError: not written yet"


class Recorder(io.StringIO):
    def __init__(self):
        super().__init__()
        self.flushed = []

    def flush(self):
        self.flushed.append(self.getvalue())


def test_check_names_the_library_module_and_flushes_each_line_as_it_goes():
    stream = Recorder()
    assert checks.check("td_target", stream=stream) == 0
    lines = stream.getvalue().splitlines()
    assert lines[0] == "checking td_target from the library (qlearn.bellman)"
    assert stream.flushed[0] == lines[0] + "\n"  # the first line is out before any check runs
    assert len(stream.flushed) == 5  # the heading, three checks, the verdict


def test_a_learners_own_value_error_at_import_is_does_not_run_not_bad_input(tmp_path, capsys):
    # qlearn's refusals (no file, a missing name) are bad input, exit 2; an error the
    # learner's code raises, even a ValueError like numpy's LinAlgError, is their file
    # not running: a failed check, exit 1
    from qlearn.cli.commands import main

    answer = tmp_path / "answer.py"
    answer.write_text(f"import numpy as np\n\n{SINGULAR}\n")
    outcome = checks.run_checks("td_target", answer)
    assert (outcome.total, outcome.passed) == (3, 0)
    assert outcome.message == (
        f"{answer} does not run: LinAlgError: Singular matrix (answer.py line 3: {SINGULAR})"
    )
    answer.write_text('raise ValueError("my own")\n')
    assert main(["check", "td_target", "--file", str(answer)]) == 1
    out = capsys.readouterr().out
    assert f"FAIL: {answer} does not run: ValueError: my own (answer.py line 1: " in out, out
    answer.write_text("x = 1\n")
    with pytest.raises(checks.NotAnswered):  # still bad input: a file that defines nothing
        checks.run_checks("td_target", answer)
