"""The "write it yourself" checks really fail on a wrong answer.

Each case copies the package and its tests into a temporary folder, plants a typical
learner's mistake in one function, and runs that exercise's check there: it must fail.
The unmodified copy must pass, so a failure is the mistake's doing."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from qlearn.teaching import CHECKS, pytest_args

ROOT = Path(__file__).resolve().parent.parent

MISTAKES = {
    # exercise: (file, correct text, mistaken text)
    "td_target": ("qlearn/bellman.py",
                  "y = reward + gamma * not_done * np.max(next_q, axis=-1)",
                  "y = reward + gamma * np.max(next_q, axis=-1)"),          # bootstraps terminals
    "dense_backward": ("qlearn/nn.py",
                       "np.matmul(self.x.T, dy, out=self.dW)",
                       "np.matmul(self.x.T, dy, out=self.dW); self.dW *= 0.5"),
    "relu_backward": ("qlearn/nn.py", "return dy * (self.y > 0)", "return dy"),
    "dueling_head": ("qlearn/nn.py",
                     "return self.v + self.a - self.a.mean(axis=-1, keepdims=True)",
                     "return self.v + self.a - self.a.mean()"),            # the batch-mean bug
    "adam": ("qlearn/optim.py",
             "c1, c2 = 1.0 - b1 ** self.t, 1.0 - b2 ** self.t",
             "c1, c2 = 1.0, 1.0"),                                           # no bias correction
    "sum_tree": ("qlearn/prioritized.py", "go_right = u >= left", "go_right = u > left + 1e-3"),
    "huber_loss": ("qlearn/losses.py", "grad = np.clip(d, -delta, delta)", "grad = d"),
    "n_step": ("qlearn/replay.py", "self.gamma ** m))", "self.gamma ** self.n))"),   # wrong gamma^m
}


def copy_project(dest):
    for name in ("qlearn", "tests"):
        shutil.copytree(ROOT / name, dest / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", dest / "pyproject.toml")


def run_check(folder, exercise):
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider",
           *pytest_args(exercise)]
    return subprocess.run(cmd, cwd=folder, capture_output=True, text=True, timeout=120)


def test_every_mistake_names_a_known_exercise():
    assert set(MISTAKES) <= set(CHECKS)


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pristine")
    copy_project(folder)
    return folder


@pytest.mark.parametrize("exercise", sorted(MISTAKES))
def test_check_passes_on_the_real_code_and_fails_on_a_typical_mistake(exercise, pristine,
                                                                       tmp_path):
    assert run_check(pristine, exercise).returncode == 0, f"{exercise} fails unmodified"
    copy_project(tmp_path)
    file, right, wrong = MISTAKES[exercise]
    source = (tmp_path / file).read_text()
    assert right in source, f"{file} no longer contains {right!r}; update MISTAKES"
    (tmp_path / file).write_text(source.replace(right, wrong))
    result = run_check(tmp_path, exercise)
    assert result.returncode != 0, f"the {exercise} check passed a wrong answer:\n{result.stdout}"
