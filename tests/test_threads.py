"""One BLAS thread in qlearn's own processes, unless the user chose (qlearn/harness/threads.py).

The reference is threadpoolctl's own report of the BLAS library NumPy loaded
(``threadpool_info``), read in a child process started with a clean environment, so that
neither this test run's variables nor its thread pools decide the answer.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from qlearn.harness.threads import USER_VARIABLES, limit_blas_threads, user_chose_threads

ROOT = Path(__file__).resolve().parent.parent
CLEAN = {k: v for k, v in os.environ.items() if k not in USER_VARIABLES} | {
    "PYTHONPATH": str(ROOT),
    "MPLBACKEND": "Agg",
}
REPORT = (
    "from threadpoolctl import threadpool_info; import json; "
    "print(json.dumps([p['num_threads'] for p in threadpool_info() if p['user_api'] == 'blas']))"
)


def blas_threads(*steps, **env):
    """The BLAS thread counts a child reports after each of ``steps`` (lines of Python),
    run in order in one process whose environment is :data:`CLEAN` plus ``env``."""
    code = "\n".join(f"{step}\n{REPORT}" for step in steps)
    result = subprocess.run(
        [sys.executable, "-c", code],
        env=CLEAN | env,
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert result.returncode == 0, result.stderr
    return [json.loads(line) for line in result.stdout.splitlines() if line.startswith("[")]


def cli(*argv):
    """The command line's main on ``argv`` (its exit code does not matter here: the threads
    are set before the command runs)."""
    return f"from qlearn.cli.commands import main; main({list(argv)!r})"


def test_qlearns_processes_run_blas_on_one_thread_and_the_library_leaves_it_alone():
    default, library, lesson, asked, again = blas_threads(
        "import numpy",
        "import qlearn",  # a library user's process: theirs to set
        "import qlearn.teaching",  # what every lesson and notebook imports
        cli("evaluate", "no-such-run", "--threads", "2"),
        cli("evaluate", "no-such-run"),
    )
    if max(default) < 2:
        pytest.skip("this machine's BLAS starts one thread: nothing to tell apart")
    assert library == default
    assert lesson == [1] * len(default)
    assert asked == [2] * len(default)
    assert again == [1] * len(default)


def test_a_variable_the_user_set_wins_over_the_default():
    assert blas_threads(cli("evaluate", "no-such-run"), OPENBLAS_NUM_THREADS="2") == [[2]]
    assert blas_threads("import qlearn.teaching", OMP_NUM_THREADS="2") == [[2]]


def test_the_book_build_starts_its_kernels_on_one_thread():
    report = "import numpy\n" + REPORT
    (threads,) = blas_threads(
        "import subprocess, sys; sys.path.insert(0, 'docs'); import hooks; "
        "hooks.on_startup(command='build', dirty=False); "
        f"subprocess.run([sys.executable, '-c', {report!r}])"
    )[:1]
    assert threads == [1]


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_a_thread_count_that_is_not_a_positive_integer_is_refused(bad):
    with pytest.raises(ValueError, match=f"--threads {bad} must be a positive integer"):
        limit_blas_threads(bad)


def test_an_empty_variable_is_no_choice():
    assert not user_chose_threads({"OPENBLAS_NUM_THREADS": ""})
    assert user_chose_threads({"MKL_NUM_THREADS": "3"})


# In this process (where mutation testing can reach the module): threadpoolctl's own report
# of this process's BLAS pool is the reference; each test puts the pool back as it was.


@pytest.fixture
def blas_pool(monkeypatch):
    """The BLAS thread counts of this process, as a function; no user variable set; the
    pool restored afterwards."""
    import numpy  # noqa: F401  (its BLAS must be loaded for threadpoolctl to see it)
    from threadpoolctl import threadpool_info, threadpool_limits

    def counts():
        return [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]

    for name in USER_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    before = counts()
    if not before:
        pytest.skip("no BLAS pool that threadpoolctl can see")
    yield counts
    threadpool_limits(before[0], user_api="blas")


def test_in_process_the_blas_pool_gets_the_threads_asked_for_and_one_by_default(blas_pool):
    assert limit_blas_threads(2) == 2 and set(blas_pool()) == {2}
    assert limit_blas_threads() == 1 and set(blas_pool()) == {1}
    assert limit_blas_threads(1) == 1 and set(blas_pool()) == {1}  # 1 is a valid count


def test_in_process_a_variable_the_user_set_leaves_the_pool_alone(blas_pool, monkeypatch):
    limit_blas_threads(2)
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    assert user_chose_threads()  # read from os.environ when no mapping is given
    assert limit_blas_threads() is None and set(blas_pool()) == {2}
    assert limit_blas_threads(1) == 1 and set(blas_pool()) == {1}  # an explicit count wins
    monkeypatch.delenv("OMP_NUM_THREADS")
    assert not user_chose_threads()
