"""Issue 33, point 3: every module arrives with its mutation score at the bar. The record is
the table at the top of tests/MUTATIONS.md ("Every module, its latest score"); these tests
hold it to the package as it is, so a new module without a score, or a score below its bar,
fails here (the scores themselves come from mutmut runs, which are not in CI)."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RECORD = ROOT / "tests" / "MUTATIONS.md"
TEXTBOOK_BAR, MACHINERY_BAR = 0.95, 0.90


def modules_with_code():
    """Every module of qlearn/ that defines a function or a class, as ``bellman``,
    ``cli/flags``, ``teaching/__init__``: mutmut plants its mutants inside functions and
    methods only, so a module of imports and names (most ``__init__.py``, and envs' gymnasium
    registrations at import) has nothing to mutate."""
    found = set()
    for path in sorted((ROOT / "qlearn").rglob("*.py")):
        body = ast.parse(path.read_text()).body
        if any(isinstance(n, (ast.FunctionDef, ast.ClassDef)) for n in body):
            found.add(path.relative_to(ROOT / "qlearn").with_suffix("").as_posix())
    return found


def record_rows():
    """The summary table's rows: module -> (bar as written, killed, non-equivalent,
    finished), the score of the mutants run; a score that starts "not finished: " is of a
    module whose mutants have not all been run."""
    text = RECORD.read_text()
    section = re.search(r"^## Every module, its latest score\n(.*?)(?=^## )", text, re.S | re.M)
    assert section, "tests/MUTATIONS.md has no '## Every module, its latest score' section"
    rows = {}
    for line in section.group(1).splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 3 or not cells[0].startswith("`"):
            continue
        module = cells[0].strip("`")
        assert module not in rows, f"{module} has two rows"
        score = re.match(r"(not finished: )?(?:(\d+)/(\d+) = |none run)", cells[2])
        assert score, f"{module}: score {cells[2]!r} is not 'killed/non-equivalent = N%'"
        killed, total = (int(n) if n else 0 for n in score.group(2, 3))
        rows[module] = (cells[1], killed, total, score.group(1) is None)
    return rows


def test_every_module_with_code_has_exactly_one_row_and_no_row_names_a_module_gone():
    rows, modules = record_rows(), modules_with_code()
    assert sorted(modules - set(rows)) == [], "modules with no mutation score"
    assert sorted(set(rows) - modules) == [], "rows for modules that are not in qlearn/"


def test_every_score_is_at_its_modules_bar_textbook_95_machinery_90():
    for module, (bar, killed, total, finished) in record_rows().items():
        textbook = "/" not in module  # the textbook sits on top of qlearn/
        assert bar == ("textbook, 95%" if textbook else "machinery, 90%"), module
        if not finished:
            continue  # its mutants not all run or triaged yet: the xfail below names it
        assert 0 < total and killed <= total, module
        assert killed / total >= (TEXTBOOK_BAR if textbook else MACHINERY_BAR), (
            f"{module}: {killed}/{total} is below its bar"
        )


def test_the_scan_finds_code_in_an_init_and_passes_over_one_that_only_re_exports():
    modules = modules_with_code()
    assert "teaching/__init__" in modules  # show(), describe(), ...
    assert "drawing/__init__" not in modules  # a docstring and imports
    assert "envs/__init__" not in modules  # registrations at import, no function
    assert {"bellman", "cli/flags", "grading/sandbox"} <= modules
    assert "__init__" not in modules  # qlearn's own: the textbook's names, re-exported


def test_every_modules_mutants_have_all_been_run():
    unfinished = [module for module, row in record_rows().items() if not row[3]]
    assert unfinished == []
