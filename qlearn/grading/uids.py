"""One uid, one grader: a child's uid is held with an exclusive lock while the child lives.

Children run as ``FIRST_UID`` + their job slot, and ending a child ends every process of its
uid (:func:`qlearn.grading.sandbox.kill_uid`: a student's process may have left the group).
Two graders on one machine (two teachers, or two test workers) would pick the same uids and
end each other's children; the lock makes the second wait for the first's child to end.
"""

import fcntl
import os
import tempfile


def hold(uid):
    """Wait for, then take, the lock on ``uid``; returns what :func:`release` lets go (None
    for no uid: a child that runs as the grader holds nothing). The lock file (empty, left
    in the temp folder for the next run) is the grader's own, never followed through a link."""
    if uid is None:
        return None
    path = os.path.join(tempfile.gettempdir(), f"qlearn-grading-uid-{int(uid)}.lock")
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
    except BaseException:
        os.close(fd)
        raise
    return fd


def release(fd):
    """Let go of a lock :func:`hold` took (closing its file drops the lock); None: nothing."""
    if fd is not None:
        os.close(fd)
