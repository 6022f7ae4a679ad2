"""Helpers for the lessons and for learning by test.

- :func:`fast_mode` reads ``QLEARN_FAST=1``: lessons shrink their episode and step counts
  with it (the test suite runs every lesson that way), never by editing the file.
- :func:`show` saves a figure under ``$QLEARN_FIGURES`` (default ``runs/figures/``, which
  git ignores), displays it inline in a Jupyter notebook, and opens it when matplotlib
  has a window to open it in.
- :data:`CHECKS` maps each "write it yourself" exercise to ``(function, test file, -k
  expression)``: the tests that check it, for ``python -m qlearn check NAME``.
"""

import os
import shlex
import subprocess
import sys
from pathlib import Path

CHECKS = {          # exercise: (the function to write, its test file, pytest -k expression)
    "td_target": ("qlearn/bellman.py::td_target", "tests/test_bellman.py", "td_target"),
    "q_update": ("qlearn/bellman.py::q_update", "tests/test_bellman.py", "q_update"),
    "double_td_target": ("qlearn/bellman.py::double_td_target", "tests/test_bellman.py",
                         "double"),
    "value_iteration": ("qlearn/tabular.py::value_iteration", "tests/test_tabular.py",
                        "value_iteration"),
    "epsilon_greedy": ("qlearn/tabular.py::epsilon_greedy, greedy_action",
                       "tests/test_tabular.py", "greedy"),
    "discretize": ("qlearn/envs/wrappers.py::DiscretizeObservation.observation",
                   "tests/test_wrappers.py", None),
    "dense_backward": ("qlearn/nn.py::Dense.backward", "tests/test_nn.py", "dense or mlp"),
    "relu_backward": ("qlearn/nn.py::ReLU.backward", "tests/test_nn.py", "relu or mlp"),
    "huber_loss": ("qlearn/losses.py::huber_loss", "tests/test_losses.py", "huber"),
    "adam": ("qlearn/optim.py::Adam.step", "tests/test_optim.py", "adam"),
    "dueling_head": ("qlearn/nn.py::DuelingHead", "tests/test_nn.py", "dueling"),
    "sum_tree": ("qlearn/prioritized.py::SumTree.find, SumTree.update",
                 "tests/test_prioritized.py", "sum_tree"),
    "importance_weights": ("qlearn/prioritized.py::PrioritizedReplayBuffer.sample",
                           "tests/test_prioritized.py", "weights or frequencies"),
    "dqn_targets": ("qlearn/dqn.py::DQNAgent.targets", "tests/test_dqn.py",
                    "targets or bootstrap"),
    "n_step": ("qlearn/replay.py::NStep.push", "tests/test_dqn.py", "n_step"),
}


def fast_mode():
    """True when ``QLEARN_FAST=1``: run a lesson in seconds, with smaller counts."""
    return os.environ.get("QLEARN_FAST", "") == "1"


def figure_dir():
    path = Path(os.environ.get("QLEARN_FIGURES", "runs/figures"))
    path.mkdir(parents=True, exist_ok=True)
    return path


def show(fig, name):
    """Save ``fig`` as ``figure_dir()/name``; display it inline in a notebook, or in a window.

    In a Jupyter kernel (a lesson opened as a notebook, or the book's build) the saved PNG
    is displayed as the cell's output whatever the matplotlib backend, so ``MPLBACKEND=Agg``
    cannot hide it, and the figure is closed so it is not drawn twice. Returns None, so a
    notebook cell that ends with ``show(...)`` prints nothing more.
    """
    import matplotlib
    import matplotlib.pyplot as plt
    path = figure_dir() / name
    fig.savefig(path, dpi=100, bbox_inches="tight")
    print(f"figure saved to {path}")
    if _in_jupyter_kernel():
        from IPython.display import Image, display
        display(Image(filename=str(path)))
        plt.close(fig)
    elif matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo", "template"):
        plt.show()
    else:
        plt.close(fig)


def _in_jupyter_kernel():
    """True inside a Jupyter kernel (not a plain script, not a terminal IPython)."""
    ipython = sys.modules.get("IPython")
    shell = ipython.get_ipython() if ipython is not None else None
    return shell is not None and hasattr(shell, "kernel")


def pytest_args(name):
    """The pytest arguments that check exercise ``name``."""
    if name not in CHECKS:
        raise ValueError(f"no check called {name!r}; valid: {', '.join(sorted(CHECKS))}")
    _, path, keyword = CHECKS[name]
    return [path] + (["-k", keyword] if keyword else [])


def check(name):
    """Run the tests behind exercise ``name``; returns pytest's exit code (0 = pass)."""
    args = pytest_args(name)
    cmd = [sys.executable, "-m", "pytest", "-q", "--no-header", "-p", "no:cacheprovider", *args]
    print(f"checking {CHECKS[name][0]} with: pytest {shlex.join(args)}")
    code = subprocess.call(cmd)
    print(f"\n{name}: {'PASS' if code == 0 else 'FAIL'}"
          + ("" if code == 0 else " (the first failure above names mine vs the reference)"))
    return code
