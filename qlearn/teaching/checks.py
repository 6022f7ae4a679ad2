"""Learning by test: each "write it yourself" exercise and the checks that hold a learner's
version to the library's own.

:data:`EXERCISES` names each exercise: its lesson, what the learner writes and where the
library's own version lives; :func:`check` runs its checks (:mod:`qlearn.teaching.exercises`)
on the learner's own file, or on the library's code. That is
``python -m qlearn check NAME [--file F]``; :mod:`qlearn.teaching.templates` writes the
starter file (``--template``).
"""

import importlib
import importlib.util
import inspect
import sys
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from qlearn.teaching.exercises import features, memory, networks, rainbow, tables, targets
from qlearn.teaching.exercises import traces as multi_step

EXERCISES = {
    "td_target": ("qlearn.bellman", ("td_target",), (), 1),
    "q_update": ("qlearn.bellman", ("q_update",), (), 14),
    "double_td_target": ("qlearn.bellman", ("double_td_target",), (), 11),
    "value_iteration": ("qlearn", ("value_iteration",), (), 2),
    "epsilon_greedy": ("qlearn.tabular", ("greedy_action", "epsilon_greedy"), (), 3),
    "discretize": ("qlearn.envs.wrappers", ("DiscretizeObservation",), ("observation",), 5),
    "tile_cells": ("qlearn.tiles", ("tile_cells",), (), 6),
    "semi_gradient_update": ("qlearn.linear", ("semi_gradient_update",), (), 6),
    "tdc_step": ("qlearn.off_policy", ("tdc_step",), (), 7),
    "dense_backward": ("qlearn.nn", ("Dense",), ("backward",), 8),
    "relu_backward": ("qlearn.nn", ("ReLU",), ("backward",), 8),
    "adam": ("qlearn.optim", ("Adam",), ("__init__", "step"), 9),
    "huber_loss": ("qlearn.losses", ("huber_loss",), (), 10),
    "dqn_targets": ("qlearn.dqn_agent", ("DQNAgent",), ("targets",), 10),
    "n_step": ("qlearn.replay", ("NStep",), ("push",), 10),
    "dueling_head": ("qlearn.nn", ("DuelingHead",), ("forward", "backward"), 12),
    "sum_tree": ("qlearn.prioritized", ("SumTree",), ("update", "find"), 13),
    "importance_weights": ("qlearn.prioritized", ("PrioritizedReplayBuffer",), ("sample",), 13),
    "policy_evaluation": ("qlearn.dynamic_programming", ("policy_evaluation",), (), 16),
    "sarsa_target": ("qlearn.bellman", ("sarsa_target",), (), 17),
    "dyna_planning": ("qlearn.planning", ("DynaQ",), ("plan",), 20),
    "expected_sarsa_target": (
        "qlearn.bellman",
        ("expected_sarsa_target", "epsilon_greedy_probs"),
        (),
        17,
    ),
    "n_step_return": ("qlearn.returns", ("n_step_return",), (), 21),
    "sarsa_lambda": ("qlearn.traces", ("backward_step", "sarsa_lambda_update"), (), 21),
    "categorical_projection": ("qlearn.bellman", ("categorical_projection",), (), 22),
    "quantile_huber_loss": ("qlearn.losses", ("quantile_huber_loss",), (), 22),
    "noisy_backward": ("qlearn.noisy", ("NoisyDense",), ("backward",), 22),
}
CHECKS = (
    targets.CHECKS
    | tables.CHECKS
    | networks.CHECKS
    | memory.CHECKS
    | multi_step.CHECKS
    | features.CHECKS
    | rainbow.CHECKS
)  # exercise: [check functions]


def exercise(name):
    if name not in EXERCISES:
        raise ValueError(f"no exercise called {name!r}; valid: {', '.join(sorted(EXERCISES))}")
    return EXERCISES[name]


def what_to_write(name):
    """``"Adam.__init__, Adam.step"`` or ``"td_target"``: the definitions you write."""
    _, names, methods, _ = exercise(name)
    return ", ".join(f"{n}.{m}" for n in names for m in methods) if methods else ", ".join(names)


def titles(name):
    """Each check of exercise ``name`` as one line: its docstring, what the checks print."""
    exercise(name)
    return [" ".join(fn.__doc__.split()) for fn in CHECKS[name]]


def print_exercises():
    """The table ``python -m qlearn check`` prints: each exercise, its lesson, what to write."""
    width = max(map(len, EXERCISES))
    for name, (_, _, _, lesson) in EXERCISES.items():
        print(f"{name:{width}s}  lesson {lesson:2d}  write {what_to_write(name)}")
    print(
        "\npython -m qlearn check NAME --template   writes my_NAME.py to fill in\n"
        "python -m qlearn check NAME --file my_NAME.py   checks your file"
    )


def library_answers(name):
    """The library's own objects for exercise ``name``, by the names a learner's file uses."""
    module, names, _, _ = exercise(name)
    return {n: getattr(importlib.import_module(module), n) for n in names}


class NotAnswered(ValueError):
    """The learner's file is missing, or lacks a name the exercise needs: bad input (one
    line), unlike an error their own code raises, even a ValueError (it does not run)."""


def load_answers(name, path):
    """Import the learner's file ``path`` (not the library) and take the exercise's names."""
    path = Path(path)
    if not path.is_file():
        raise NotAnswered(
            f"--file {path}: no such file (python -m qlearn check {name} --template "
            f"--file {path} writes a starter there)"
        )
    spec = importlib.util.spec_from_file_location(f"qlearn_answer_{name}", path)
    module = importlib.util.module_from_spec(spec)
    folder = path.resolve().parent
    before = set(sys.modules)
    sys.path.insert(0, str(folder))  # its own helper files import too
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.pop(0)
        _forget_helpers(set(sys.modules) - before, folder)
    names = exercise(name)[1]
    missing = [n for n in names if not hasattr(module, n)]
    if missing:
        raise NotAnswered(
            f"{path} defines no {', '.join(missing)}; the {name} check needs {', '.join(names)}"
        )
    return {n: getattr(module, n) for n in names}


def _forget_helpers(names, folder):
    """Drop the learner's own helper modules from ``sys.modules``, so that the next check in
    the same Python (a notebook) imports the file as it is now, edits and all."""
    for n in names:
        where = getattr(sys.modules[n], "__file__", None)
        if where and Path(where).resolve().is_relative_to(folder):
            del sys.modules[n]


def _where_it_broke(error, path):
    """The last line of the learner's file in the traceback, or the error's last frame."""
    frames = traceback.extract_tb(error.__traceback__)
    mine = [f for f in frames if path and Path(f.filename).resolve() == Path(path).resolve()]
    f = (mine or frames)[-1]
    return f"{Path(f.filename).name} line {f.lineno}: {f.line}"


@dataclass
class Outcome:
    """What one exercise's checks said of one file: ``error`` when it could not be checked
    at all (it does not run), else ``failures``, one ``(title, message, exception)`` per
    failed check; the exceptions let the grader tell a memory limit from a wrong answer."""

    exercise: str
    total: int
    failures: list = field(default_factory=list)
    error: BaseException | None = None
    message: str = ""  # the error's line, as check() prints it

    @property
    def passed(self):
        return 0 if self.error is not None else self.total - len(self.failures)

    @property
    def hint(self):
        """The first failure's message (what the score table shows), or "" when all pass."""
        return self.message if self.error is not None else (self.failures or [("", "")])[0][1]


def run_checks(name, file=None, say=lambda text: None):
    """Run exercise ``name``'s checks on the objects in ``file`` (the learner's own file)
    or, without ``file``, on the library's code; ``say`` gets each line that :func:`check`
    prints. A missing file or definition raises :class:`NotAnswered` (a ``ValueError``)."""
    exercise(name)
    total = len(CHECKS[name])
    try:
        answers = load_answers(name, file) if file else library_answers(name)
    except NotAnswered:
        raise
    except Exception as e:  # the file does not even import
        # a SyntaxError names its own file and line; a traceback's frames are importlib's
        where = "" if isinstance(e, SyntaxError) else f" ({_where_it_broke(e, file)})"
        message = f"{file} does not run: {type(e).__name__}: {e}{where}"
        say(f"FAIL: {message}")
        return Outcome(name, total, error=e, message=message)
    where = file or f"the library ({exercise(name)[0]})"
    say(f"checking {what_to_write(name)} from {where}")
    outcome = Outcome(name, total)
    for fn, title in zip(CHECKS[name], titles(name)):
        try:
            fn(**{p: answers[p] for p in inspect.signature(fn).parameters})
            say(f"  ok    {title}")
            continue
        except AssertionError as e:
            error, message = e, str(e)
        except NotImplementedError as e:
            error, message = e, f"{str(e) or 'NotImplementedError'}: not written yet"
        except Exception as e:
            error, message = e, f"{type(e).__name__}: {e} ({_where_it_broke(e, file)})"
        outcome.failures.append((title, message, error))
        say(f"  FAIL  {title}\n        {message}")
    failed = len(outcome.failures)
    say(f"\n{name}: " + ("PASS" if not failed else f"FAIL ({failed} of {total} checks)"))
    return outcome


def check(name, file=None, stream=None):
    """Run exercise ``name``'s checks on the objects in ``file`` (the learner's own file)
    or, without ``file``, on the library's code; print each (to ``stream``, by default the
    ``sys.stdout`` of the moment), return 0 if all pass else 1."""
    outcome = run_checks(
        name, file, lambda text: print(text, file=stream or sys.stdout, flush=True)
    )
    return 0 if outcome.passed == outcome.total else 1
