"""qlearn/teaching/templates.py: a starter file holds the library's signatures and docstrings,
fails every check as "not written yet", and never overwrites a learner's file."""

import ast
import inspect
import io
import textwrap

import pytest

from qlearn.teaching import checks, templates


def run(exercise, file):
    out = io.StringIO()
    code = checks.check(exercise, file, stream=out)
    return code, out.getvalue()


@pytest.mark.parametrize("exercise", sorted(checks.EXERCISES))
def test_the_template_fails_as_not_written_yet(exercise, tmp_path):
    path = templates.write_template(exercise, tmp_path / f"my_{exercise}.py")
    code, out = run(exercise, path)
    assert code == 1, out
    assert "not written yet" in out and f"{exercise}: FAIL" in out


def test_template_names_the_signature_and_refuses_to_overwrite(tmp_path):
    path = templates.write_template("td_target", tmp_path / "mine.py")
    text = path.read_text()
    assert "def td_target(reward, next_q, terminated, gamma):" in text
    assert "raise NotImplementedError" in text and "y = reward + gamma" in text
    path.write_text("my work")
    with pytest.raises(ValueError, match="mine.py already exists"):
        templates.write_template("td_target", path)
    assert path.read_text() == "my work"


# The library's answer in the words its docstrings write it in (its code lines are found
# by the test below): a template that showed them would leave nothing to work out.
SPELLED_OUT = {
    "dense_backward": ["x.T @ dy", "dy.sum(0)", "dy @ W.T"],
    "relu_backward": ["(y > 0)", "(x > 0)"],
    "dueling_head": ["dq.sum(", "dq.mean(", "dq - ", "backward(dV)", "backward(dA)"],
    "huber_loss": ["clip(d_i", "clip(d,"],
}


def _lines_of_the_answer(exercise):
    """The code lines (no docstring, no comment) of each definition the learner writes."""
    _, names, methods, _ = checks.exercise(exercise)
    lib = checks.library_answers(exercise)
    objs = [getattr(lib[n], m) for n in names for m in methods] if methods else list(lib.values())
    lines = []
    for obj in objs:
        (node,) = ast.parse(textwrap.dedent(inspect.getsource(obj))).body
        body = node.body[1:] if ast.get_docstring(node) else node.body
        lines += [ast.unparse(statement).splitlines()[0] for statement in body]
    return [line for line in lines if len(line) >= 12 and not line.startswith(("if ", "raise "))]


@pytest.mark.parametrize("exercise", sorted(checks.EXERCISES))
def test_the_template_leaves_the_part_to_be_learned_to_the_learner(exercise):
    text = " ".join(templates.template_text(exercise).split())
    shown = [s for s in SPELLED_OUT.get(exercise, []) if s in text]
    shown += [line for line in _lines_of_the_answer(exercise) if " ".join(line.split()) in text]
    assert not shown, f"the {exercise} template spells out {shown}"


RELU_TEMPLATE = '''"""Exercise relu_backward (lesson 8): write ReLU.backward yourself.

Check it with:  python -m qlearn check relu_backward --file THIS_FILE.py
The library is not touched: the check imports this file.
"""

import numpy as np

from qlearn.nn import ReLU as LibraryReLU


class ReLU(LibraryReLU):
    """``y = max(x, 0)``, element by element.

    ``backward`` gets ``dy = dL/dy`` and returns ``dx = dL/dx``: work out the slope of
    max(x, 0) (take 0 at the kink x = 0).
    """

    def backward(self, dy):
        """``dy = dL/dy`` -> ``dx``; ``forward`` kept its output as ``self.y``."""
        raise NotImplementedError("write ReLU.backward")
'''


def test_a_method_template_is_the_header_the_subclass_its_doc_and_a_one_line_stub():
    # written out by hand: the class's doc on its own closing line, the method's on one line
    assert templates.template_text("relu_backward") == RELU_TEMPLATE


def test_a_function_template_imports_numpy_alone_or_with_the_helpers_it_names():
    td = templates.template_text("td_target")
    assert '"""\n\nimport numpy as np\n\n\ndef td_target(reward, next_q,' in td
    q = templates.template_text("q_update")
    assert "import numpy as np\n\nfrom qlearn.bellman import td_target\n\n\ndef q_update(" in q


def test_a_class_whose_init_is_the_exercise_is_written_whole_with_the_modules_math():
    adam = templates.template_text("adam")
    assert "import numpy as np\n\n\nclass Adam:\n" in adam and "Library" not in adam
    assert '    """Optimizers, kept apart from the layers' in adam  # Adam's own doc is None
    assert "m_hat = m / (1 - beta1^t)" in adam and "XXXX" not in adam


@pytest.mark.parametrize(
    "exercise, own, module",
    [
        ("sum_tree", "Leaves ``tree[n + i]`` hold the values", "Prioritized experience replay"),
        ("importance_weights", "in proportion to ``p_i^alpha``", "Prioritized experience replay"),
        ("dense_backward", "``y = x @ W + b``", "A neural network from scratch"),
    ],
)
def test_the_prioritized_templates_add_their_modules_doc_after_the_classs_own_and_others_do_not(
    exercise, own, module
):
    text = templates.template_text(exercise)
    assert own in text
    if exercise == "dense_backward":  # its class doc is the whole story: no module doc
        assert module not in text
    else:
        assert text.index(own) < text.index(module)


def _docless():
    pass


def _with_backslash():
    r"""Solve a \ b, with \n kept as two characters."""


def test_a_stub_keeps_a_docstrings_backslashes_and_an_empty_one_stays_empty():
    for fn, doc in [
        (_docless, ""),
        (_with_backslash, r"Solve a \ b, with \n kept as two characters."),
    ]:
        namespace = {}
        exec(templates._stub("f", fn, ""), namespace)
        assert namespace["f"].__doc__ == doc
        with pytest.raises(NotImplementedError, match=fn.__qualname__):
            namespace["f"]()


def test_an_existing_file_or_a_missing_folder_is_refused_saying_what_to_do(tmp_path):
    path = tmp_path / "mine.py"
    path.write_text("my work")
    with pytest.raises(ValueError) as refused:
        templates.write_template("td_target", path)
    assert str(refused.value) == (
        f"{path} already exists; not overwriting it (remove it, or choose another file with "
        "--file)"
    )
    missing = tmp_path / "no_such_folder" / "mine.py"
    with pytest.raises(ValueError) as refused:
        templates.write_template("td_target", missing)
    assert str(refused.value) == f"cannot write {missing}: No such file or directory"
