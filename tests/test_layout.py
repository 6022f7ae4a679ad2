"""The package's layout, by folder: the textbook on top of qlearn/, in the lessons' order,
the bottom layer below it, drawing and teaching beside it, the command line over all.

The rules name folders, not modules, so that adding a module needs no edit here:

- ``envs/`` and ``harness/`` (the bottom) import only themselves: ``envs`` nothing else
  of qlearn, ``harness`` at most ``envs``;
- a top-level module (the textbook) imports only the textbook and the bottom;
- ``drawing/`` and ``teaching/`` import the textbook, the bottom and ``drawing/``;
  ``tuning/`` the textbook and the bottom;
- ``exploring/`` (the HTML explorer) imports the textbook, the bottom and ``drawing/``;
- ``grading/`` (a class's files, graded) imports the textbook, the bottom and ``teaching/``;
- ``cli/`` may import anything, and nothing in the package imports it but ``__main__``.
"""

import ast
import importlib
import re
from pathlib import Path

import qlearn

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "qlearn"
TEXTBOOK = sorted(p.stem for p in PACKAGE.glob("*.py") if not p.stem.startswith("__"))
FOLDERS = sorted(p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists())
# what each part of the package may import, besides itself
MAY_IMPORT = {
    "envs": set(),
    "harness": {"envs"},
    "textbook": {"envs", "harness"},
    "drawing": {"envs", "harness", "textbook"},
    "teaching": {"envs", "harness", "textbook", "drawing"},
    "tuning": {"envs", "harness", "textbook"},
    "exploring": {"envs", "harness", "textbook", "drawing"},
    "grading": {"envs", "harness", "textbook", "teaching"},
}


def part(module):
    """``qlearn.cli.sweep`` -> ``cli``, ``qlearn.dqn`` -> ``textbook``, ``qlearn`` itself."""
    parts = module.split(".")
    if len(parts) == 1:
        return "qlearn"
    return "textbook" if parts[1] in TEXTBOOK else parts[1]


def imports(path):
    """Every qlearn module ``path`` imports (``from qlearn import x`` names ``qlearn.x``)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("qlearn"):
            if node.module == "qlearn":
                names |= {f"qlearn.{a.name}" for a in node.names}
            else:
                names.add(node.module)
        elif isinstance(node, ast.Import):
            names |= {a.name for a in node.names if a.name.startswith("qlearn")}
    return names


def package_modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        dotted = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        yield path, dotted.removesuffix(".__init__")


def test_no_import_points_up():
    bad = []
    for path, module in package_modules():
        mine = part(module)
        if mine in ("cli", "qlearn") or module == "qlearn.__main__":
            continue
        for name in imports(path):
            theirs = part(name)
            if theirs != mine and theirs not in MAY_IMPORT[mine]:
                bad.append(f"{module} ({mine}) imports {name} ({theirs})")
    assert not bad, "\n".join(bad)


def test_only_main_imports_the_command_line():
    bad = [
        f"{module} imports {name}"
        for path, module in package_modules()
        if part(module) != "cli" and module != "qlearn.__main__"
        for name in imports(path)
        if part(name) == "cli"
    ]
    assert not bad, bad


def test_the_package_imports_only_the_textbook_and_the_bottom():
    parts = {part(name) for name in imports(PACKAGE / "__init__.py")}
    assert parts <= {"textbook", "envs", "harness"}, parts


def test_every_folder_is_a_known_layer_named_for_what_is_inside():
    assert set(FOLDERS) == set(MAY_IMPORT) - {"textbook"} | {"cli"}, FOLDERS
    vague = {"utils", "util", "common", "misc", "helpers", "core"}
    names = {p.stem for p in PACKAGE.rglob("*.py")} | {p.name for p in PACKAGE.rglob("*/")}
    assert not names & vague, names & vague


def lesson_uses(lesson):
    """The textbook modules a lesson uses, in order of first use: through its imports and
    through ``qlearn.name`` (resolved to the module that defines ``name``)."""
    found = []
    for node in ast.walk(ast.parse(lesson.read_text())):
        modules = []
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("qlearn"):
            named = [_module_of(_imported(node.module, a.name)) for a in node.names]
            modules = named if node.module == "qlearn" else [node.module, *named]
        elif isinstance(node, ast.Import):
            modules = [a.name for a in node.names if a.name.startswith("qlearn.")]
        elif isinstance(node, ast.Attribute) and getattr(node.value, "id", None) == "qlearn":
            if hasattr(qlearn, node.attr):
                modules = [_module_of(getattr(qlearn, node.attr))]
        found += [(node.lineno, m) for m in modules if part(m) == "textbook"]
    return [m.split(".")[1] for _, m in sorted(found)]


def _imported(module, name):
    """What ``from module import name`` gives: an attribute, or a submodule."""
    source = importlib.import_module(module)
    if hasattr(source, name):
        return getattr(source, name)
    return importlib.import_module(f"{module}.{name}")


def _module_of(obj):
    """The module that defines ``obj`` (a module is its own)."""
    if isinstance(obj, type(qlearn)):
        return obj.__name__
    return getattr(obj, "__module__", None) or "qlearn"


def first_lesson():
    """textbook module -> the number of the first lesson that uses it."""
    first = {}
    for lesson in sorted((ROOT / "lessons").glob("[0-9][0-9]_*.py")):
        for module in lesson_uses(lesson):
            first.setdefault(module, int(lesson.name[:2]))
    return first


def readme_rows():
    """(path, first column after it) of every ``| `qlearn/...py` |`` row of the README."""
    text = (ROOT / "README.md").read_text()
    return re.findall(r"^\| `(qlearn/[\w/]+\.py)` \|(?: lesson (\d+) \|)?", text, re.M)


def test_every_top_level_module_is_taught_by_a_lesson():
    assert set(TEXTBOOK) == set(first_lesson()), set(TEXTBOOK) ^ set(first_lesson())


def test_the_readmes_textbook_is_in_the_lessons_order():
    taught, first = [], first_lesson()
    for path, lesson in readme_rows():
        if path.count("/") == 1:
            module = path[len("qlearn/") : -3]
            assert lesson and int(lesson) == first[module], (path, lesson, first[module])
            taught.append(first[module])
    assert len(taught) == len(TEXTBOOK)
    assert taught == sorted(taught), taught


def test_every_module_is_in_the_readme():
    listed = {path for path, _ in readme_rows()}
    present = {
        str(p.relative_to(ROOT))
        for p in PACKAGE.rglob("*.py")
        if p.name not in ("__init__.py", "__main__.py")
    }
    assert present == listed, f"missing from README: {present - listed}; stale: {listed - present}"


def test_the_packages_own_reading_order_is_the_readmes():
    # qlearn/__init__.py lists the textbook for help(qlearn); it must not drift from the table
    doc = qlearn.__doc__
    named = [
        name
        for line in doc.splitlines()
        if line.startswith("- ")
        for name in re.findall(r"``(\w+)``", line.split(":")[0])
    ]
    table = [path[len("qlearn/") : -3] for path, _ in readme_rows() if path.count("/") == 1]
    assert named == table, (named, table)


def test_every_path_a_readme_names_exists():
    # a path in backticks or a link, under one of the repository's own folders
    pattern = r"(?<![\w/.])((?:qlearn|tests|lessons|benchmarks|docs|\.ci)/[\w./-]*[\w/])"
    missing = []
    for doc in sorted(ROOT.glob("*.md")) + sorted(ROOT.glob("*/README.md")):
        for path in set(re.findall(pattern, doc.read_text())):
            if re.search(r"NN_|NAME|TOPIC|\.\.\.", path) or path.endswith((".ipynb", "_")):
                continue  # a pattern a reader fills in, or a notebook the lessons generate
            if path.startswith(("benchmarks/results", "lessons/figures")):
                continue  # what a script writes (git-ignored), not part of the repository
            if re.fullmatch(r"qlearn/[A-Z]\w*-v\d+", path):
                continue  # a gymnasium env id, not a path
            if not (ROOT / path).exists() and not (doc.parent / path).exists():
                missing.append(f"{doc.relative_to(ROOT)}: {path}")
    assert not missing, missing


HELPERS_CHECK = """
import importlib, sys
sys.path.insert(0, "tests")
import qlearn, qlearn.cli.commands
def names():
    return {(m, k): id(v) for m, mod in list(sys.modules.items()) if m.startswith("qlearn")
            for k, v in list(vars(mod).items())}
before = names()
for helper in sys.argv[1:]:
    importlib.import_module(helper)
after = names()
print(sorted(f"{m}.{k}" for (m, k), v in before.items() if after.get((m, k), v) != v))
"""


def test_importing_the_scripts_beside_the_tests_changes_nothing_in_qlearn():
    # pytest's --doctest-modules imports every .py file under tests/ into each worker, so a
    # script that stands something in at import would do it for the whole suite
    import subprocess
    import sys

    helpers = sorted(
        p.stem
        for p in (ROOT / "tests").glob("*.py")
        if not p.name.startswith(("test_", "conftest"))
    )
    assert "adversarial_runs" in helpers
    done = subprocess.run(
        [sys.executable, "-c", HELPERS_CHECK, *helpers],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg", "PATH": "/usr/bin:/bin"},
    )
    assert (done.returncode, done.stdout) == (0, "[]\n"), done.stderr[-2000:]
