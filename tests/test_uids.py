"""qlearn/grading/uids.py: a child's uid is one grader's alone while the child lives, so two
graders on one machine (or two test workers) never end each other's children. The reference
is flock(2): a second open file's LOCK_EX | LOCK_NB on a held lock fails with EWOULDBLOCK."""

import fcntl
import os
import sys
import threading
import time

import pytest

from qlearn.grading import sandbox, uids


@pytest.fixture
def lock_dir(tmp_path, monkeypatch):
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    return tmp_path


def is_held(path):
    """flock's own answer: can another open file take the lock now?"""
    fd = os.open(path, os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False


def test_a_held_uid_is_locked_until_released_and_only_that_uid(lock_dir):
    fd = uids.hold(64010)
    path = lock_dir / "qlearn-grading-uid-64010.lock"
    assert is_held(path) and oct(path.stat().st_mode & 0o777) == "0o600"
    other = uids.hold(64011)  # another uid is free to take
    uids.release(other)
    uids.release(fd)
    assert not is_held(path)


def test_a_second_grader_waits_for_the_first_to_let_go(lock_dir):
    first = uids.hold(64012)
    took = []
    second = threading.Thread(target=lambda: took.append(uids.hold(64012)))
    second.start()
    time.sleep(0.2)
    assert took == []  # still waiting
    uids.release(first)
    second.join(timeout=10)
    assert len(took) == 1
    uids.release(took[0])


def test_a_link_planted_where_the_lock_goes_is_not_followed(lock_dir):
    target = lock_dir / "teachers_notes.txt"
    target.write_text("notes\n")
    (lock_dir / "qlearn-grading-uid-64013.lock").symlink_to(target)
    with pytest.raises(OSError):
        uids.hold(64013)
    assert target.read_text() == "notes\n"


class Quiet(sandbox.Protections):
    """Protections whose child prints one line and ends (and never changes uid: the uid
    given is only the one the grader holds and sweeps)."""

    def command(self, args, scratch, hidden=(), uid=None):
        return [sys.executable, "-c", "print('hi')"]


def test_a_child_holds_its_uid_from_its_start_until_it_is_killed(lock_dir, monkeypatch):
    monkeypatch.setattr(sandbox, "kill_uid", lambda uid: None)  # no process has this uid
    drop = {}
    monkeypatch.setattr(sandbox.subprocess, "Popen", _popen_without(drop))
    child = sandbox.Child(Quiet(), [], lock_dir, uid=64014)
    path = lock_dir / "qlearn-grading-uid-64014.lock"
    assert is_held(path)
    child.kill()
    assert not is_held(path) and drop == {"user": 64014, "group": 64014, "extra_groups": []}


def test_a_child_that_cannot_start_lets_its_uid_go(lock_dir, monkeypatch):
    def cannot(*args, **kwargs):
        raise FileNotFoundError(2, "No such file or directory", "bwrap")

    monkeypatch.setattr(sandbox.subprocess, "Popen", cannot)
    with pytest.raises(FileNotFoundError):
        sandbox.Child(Quiet(), [], lock_dir, uid=64015)
    assert not is_held(lock_dir / "qlearn-grading-uid-64015.lock")


def _popen_without(dropped):
    """Popen that records and leaves out the uid drop (a test need not run as root)."""
    real = sandbox.subprocess.Popen

    def popen(*args, **kwargs):
        for key in ("user", "group", "extra_groups"):
            if key in kwargs:
                dropped[key] = kwargs.pop(key)
        return real(*args, **kwargs)

    return popen


def test_a_wait_that_is_interrupted_leaves_no_file_open(lock_dir, monkeypatch):
    def interrupted(fd, how):
        raise KeyboardInterrupt  # ^C while waiting for another grader

    before = sorted(os.listdir("/proc/self/fd"))
    monkeypatch.setattr(fcntl, "flock", interrupted)
    with pytest.raises(KeyboardInterrupt):
        uids.hold(64016)
    assert sorted(os.listdir("/proc/self/fd")) == before


def test_a_child_without_a_uid_of_its_own_holds_no_lock(lock_dir):
    assert uids.hold(None) is None
    uids.release(None)  # nothing to let go
    assert list(lock_dir.iterdir()) == []


def test_a_second_kill_lets_go_of_nothing_the_child_no_longer_holds(lock_dir, monkeypatch):
    monkeypatch.setattr(sandbox, "kill_uid", lambda uid: None)  # no process has this uid
    monkeypatch.setattr(sandbox.subprocess, "Popen", _popen_without({}))
    child = sandbox.Child(Quiet(), [], lock_dir, uid=64017)
    child.kill()
    after = uids.hold(64017)  # the next child of the uid (its file may reuse the number)
    try:
        child.kill()  # the first child again: it ended, and holds nothing now
        assert is_held(lock_dir / "qlearn-grading-uid-64017.lock")
    finally:
        uids.release(after)
