"""The README's reading order is the import order: each module imports only those above."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def readme_modules():
    return re.findall(r"^\| `(qlearn/[\w/]+\.py)` \|", (ROOT / "README.md").read_text(), re.M)


def qlearn_imports(path):
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("qlearn"):
            names.add(node.module)
            names |= {f"{node.module}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            names |= {a.name for a in node.names if a.name.startswith("qlearn")}
    return names


def test_every_module_is_in_the_readme():
    listed = set(readme_modules())
    present = {
        str(p.relative_to(ROOT))
        for p in (ROOT / "qlearn").rglob("*.py")
        if p.name not in ("__init__.py", "__main__.py")
    }
    assert present == listed, f"missing from README: {present - listed}; stale: {listed - present}"


def test_each_module_imports_only_modules_listed_before_it():
    order = readme_modules()
    as_module = [m[:-3].replace("/", ".") for m in order]
    for i, path in enumerate(order):
        later = set(as_module[i + 1 :])
        bad = sorted(n for n in qlearn_imports(ROOT / path) if n in later)
        assert not bad, f"{path} imports {bad}, listed after it in the README"
