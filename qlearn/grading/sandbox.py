"""Running a student's code where it cannot hang, exhaust or change the grader's machine.

The operating system does the work; this file only asks for it, and finds out at the start
of a grade run what it can have here (:func:`find_protections`, which tries each for real):

- **bubblewrap** (``bwrap``, Debian's ``bubblewrap``), when it runs here: the child gets new
  user, mount, pid, network, IPC and UTS namespaces (``--unshare-all``), the whole file
  system read-only (``--ro-bind / /``) but its own scratch copy (``--bind``), a private
  ``/tmp``, a fresh ``/dev`` and ``/proc``, the roster and the other scratch copies hidden
  behind empty folders (``--tmpfs``), no capabilities, no network, and it dies with the
  grader (``--die-with-parent``);
- **an unprivileged uid** of its own (when the grader runs as root), under bwrap or, where
  bwrap is absent, instead of it: then the files outside its scratch copy (chowned to it)
  are protected by their permissions alone;
- **always**: the environment stripped (:func:`child_env`), its own session, killed with its
  whole process group (and, with a uid of its own, every process of that uid) at the
  wall-clock limit, its output capped; the resource limits of :class:`Limits` the child
  sets on itself before it loads any student's file (:mod:`qlearn.grading.child`).
"""

import functools
import math
import os
import pwd
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field, fields
from pathlib import Path

from qlearn.grading import uids

HOMES = [home for home in ("/home", "/root") if os.path.isdir(home)]  # hidden under bwrap
FIRST_UID = 64000  # children run as FIRST_UID + their job slot (unassigned on Debian)
QLEARN_ROOT = Path(__file__).resolve().parents[2]  # the folder the child imports qlearn from
MARK = b"\x1eqlearn-grade "  # starts each line the child writes for the grader
READY = MARK + b"ready\n"  # the child started and imported qlearn


@dataclass(frozen=True)
class Limits:
    """What one student's child may use; each a positive number."""

    time: float = 5.0  # wall-clock seconds per exercise (--time-limit)
    memory_gb: float = 2.0  # address space, in GB of 10^9 bytes (--memory-limit)
    output_mb: float = 1.0  # MB an exercise may print
    file_mb: float = 64.0  # the largest file it may write, MB
    processes: int = 64  # processes and threads of its uid, when it has a uid of its own
    startup: float = 60.0  # seconds to start Python and import qlearn, before any student code

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, (int, float)) and 0 < value < math.inf):
                raise ValueError(f"{FLAGS[f.name]} {value}: must be a positive number")

    def cpu_seconds(self, n_exercises):
        """RLIMIT_CPU for a child that checks ``n_exercises``: their wall-clock time and the
        startup, so that only a child that outlives its wall clock meets it."""
        return math.ceil(self.time * n_exercises + self.startup)


FLAGS = {
    "time": "--time-limit",
    "memory_gb": "--memory-limit",
    "output_mb": "the output limit",
    "file_mb": "the file size limit",
    "processes": "the process limit",
    "startup": "the startup limit",
}


def child_env():
    """All the child's environment: nothing of the grader's (no HOME, no tokens, no
    PYTHON* variables), one BLAS thread, no display."""
    return {
        "PATH": "/usr/local/bin:/usr/bin:/bin",
        "LANG": "C.UTF-8",
        "OPENBLAS_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "MPLBACKEND": "Agg",
    }


def child_command(args):
    """The child: this Python in isolated mode (``-I``: no PYTHON* variables, no user site,
    not even the working directory on ``sys.path``, so a student's ``numpy.py`` shadows
    nothing), with qlearn's own folder put on the path by hand."""
    boot = "import sys; sys.path.insert(0, sys.argv.pop(1)); import qlearn.grading.child as c"
    boot += "; c.main()"
    return [sys.executable, "-I", "-c", boot, str(QLEARN_ROOT), *map(str, args)]


def python_folders():
    """The folders the child's Python and qlearn live in, which bwrap keeps in view even
    under a hidden folder (a venv under /home, Python under /root)."""
    folders = {os.path.realpath(p) for p in (sys.prefix, sys.base_prefix, QLEARN_ROOT)}
    return sorted(folders)


@dataclass
class Protections:
    """What isolates a child here: ``bwrap`` (its path, or None) and ``uid`` (the first of
    the children's own uids, or None: they run as the grader); ``notes`` say why a
    stronger protection is not in force."""

    bwrap: str | None = None
    uid: int | None = None
    notes: list = field(default_factory=list)

    def command(self, args, scratch, hidden=(), uid=None):
        """The argv that runs the child with ``args`` in the folder ``scratch``, as ``uid``
        (this one's uid + the job slot) when the children have uids of their own. With
        bwrap and a uid, bwrap runs as root without a user namespace (a user namespace made
        by root maps its root to the real root) and ``setpriv`` drops to the uid inside."""
        argv = child_command(args)
        if self.bwrap is None:
            return argv  # a uid is set by Child, as Popen's user
        box = [self.bwrap, "--die-with-parent", "--new-session"]
        if uid is None:
            box += ["--unshare-all", "--cap-drop", "ALL"]
        else:
            box += ["--unshare-pid", "--unshare-net", "--unshare-ipc", "--unshare-uts"]
            box += ["--unshare-cgroup-try"]
        box += ["--ro-bind", "/", "/", "--dev", "/dev", "--proc", "/proc", "--tmpfs", "/tmp"]
        hidden = [*HOMES, *map(str, hidden)]
        for folder in hidden:  # an empty folder in its place, read-only once the copy is in
            box += ["--tmpfs", folder]
        for folder in python_folders():  # what the child imports, back in view (read-only)
            box += ["--ro-bind", folder, folder]
        box += ["--bind", str(scratch), str(scratch)]
        for folder in hidden:
            box += ["--remount-ro", folder]
        box += ["--chdir", str(scratch)]
        if uid is not None:
            box += ["setpriv", f"--reuid={uid}", f"--regid={uid}", "--clear-groups"]
            box += ["--inh-caps=-all", "--bounding-set=-all", "--"]
        return [*box, *argv]

    def describe(self, limits):
        """The lines a grade run starts with: each protection in force, then what is not."""
        lines = []
        if self.bwrap:
            spaces = "mount" if self.uid is not None else "user, mount"
            lines.append(
                f"sandbox: bubblewrap ({self.bwrap}): {spaces}, pid, network, IPC and UTS "
                "namespaces; the file system read-only but the student's scratch copy; the "
                f"roster, the other copies and {' and '.join(HOMES) or 'the homes'} hidden; "
                "a private /tmp; no network"
            )
        if self.uid is not None:
            lines.append(
                f"sandbox: each child runs as an unprivileged uid of its own ({self.uid} + its "
                "job slot), its scratch copy the only folder it owns"
            )
        elif os.geteuid() == 0 and self.bwrap:
            lines.append(
                "sandbox: children are root inside the user namespace, without capabilities; "
                "the kernel counts no process limit for uid 0"
            )
        elif os.geteuid() == 0:
            lines.append("sandbox: children run as root: only the limits below hold them")
        lines.append(
            f"limits: {limits.time:g} s wall clock per exercise, {limits.memory_gb:g} GB of "
            f"address space, {limits.output_mb:g} MB of output per exercise, files up to "
            f"{limits.file_mb:g} MB, "
            + (
                f"{limits.processes} processes"
                if self.uid is not None
                else "processes not limited (no uid of its own)"
            )
            + "; environment stripped; the whole process group killed at the limit"
        )
        return lines + [f"not in force: {note}" for note in self.notes]


@functools.cache
def find_protections(use_bwrap=True, use_uid=True):
    """The strongest :class:`Protections` under which a child starts here, each tried for
    real (once a process): bwrap with a uid of its own, bwrap alone; only when bwrap is
    absent or cannot run, the uid alone, then neither."""
    bwrap = shutil.which("bwrap") if use_bwrap else None
    root = use_uid and os.geteuid() == 0
    notes = []
    if use_bwrap and bwrap is None:
        notes.append("bubblewrap: no bwrap on PATH (Debian: apt-get install bubblewrap)")
    if use_uid and os.geteuid() != 0:
        notes.append("a uid of its own: the grader is not root, so children run as its user")
    if root and uid_taken(FIRST_UID):
        notes.append(f"a uid of its own: uid {FIRST_UID} is {uid_taken(FIRST_UID)}'s")
        root = False
    tries = [(bwrap, FIRST_UID), (bwrap, None)] if bwrap else []
    tries += [(None, FIRST_UID), (None, None)]
    for box, uid in tries:
        if uid is not None and not root:
            continue
        trial = Protections(box, uid, notes)
        failure = _try(trial)
        if failure is None:
            return trial
        if box and uid is not None:
            notes.append(f"a uid of its own under bubblewrap (through setpriv): {failure}")
        else:
            what = "bubblewrap" if box else "without a sandbox" if uid is None else f"uid {uid}"
            notes.append(f"{what}: {failure}")
    raise OSError(f"no child could start here: {'; '.join(notes)}")


def uid_taken(uid):
    """The name of the account that has ``uid``, or None."""
    try:
        return pwd.getpwuid(uid).pw_name
    except KeyError:
        return None


def _try(protections):
    """None if a child starts under ``protections`` (imports qlearn, answers), else the
    last line it wrote, which says why not."""
    with tempfile.TemporaryDirectory(prefix="qlearn-probe-") as folder:
        scratch = Path(folder) / "probe"
        scratch.mkdir()
        own_folder(scratch, protections.uid)
        try:
            child = Child(protections, ["--probe"], scratch, uid=protections.uid)
        except OSError as e:  # it cannot even start Python
            return f"{e.filename}: {e.strerror}"
        said, deadline = [], time.monotonic() + Limits().startup
        try:
            while (line := child.read_line(deadline, 1 << 16)) not in (b"", READY):
                said.append(line)
        except (TimeoutError, OverflowError):
            return f"no answer within {Limits().startup:g} s"
        finally:
            child.kill()
        if line == READY:
            return None
        text = b"".join(said).decode(errors="replace").strip().splitlines()
        return text[-1] if text else f"the child ended ({child.proc.returncode}) unheard"


def own_folder(folder, uid):
    """Give ``folder`` (and all in it) to ``uid``, alone, and let it reach the folder
    through its parent (which it may enter but not list)."""
    if uid is None:
        return
    for path in [folder, *Path(folder).rglob("*")]:
        os.lchown(path, uid, uid)
    os.chmod(folder, 0o700)
    os.chmod(Path(folder).parent, 0o711)


class Child:
    """A sandboxed child whose output the grader reads line by line, under a deadline."""

    def __init__(self, protections, args, scratch, hidden=(), uid=None):
        self.uid, self.buffer, self.printed = uid, b"", 0
        self.under_bwrap = protections.bwrap is not None
        drop = {"user": uid, "group": uid, "extra_groups": []}  # bwrap: setpriv does it
        drop = {} if uid is None or self.under_bwrap else drop
        self.held = uids.hold(uid)  # until kill(), this uid is ours alone
        try:
            self.proc = subprocess.Popen(
                protections.command(args, scratch, hidden, uid),
                cwd=scratch,
                env=child_env(),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                start_new_session=True,  # its own process group, killed whole
                **drop,
            )
        except BaseException:  # a child that never started holds no uid
            uids.release(self.held)
            raise

    def read_line(self, deadline, max_bytes):
        """The next line (with its newline; at the end, what is left, then b""). Raises
        TimeoutError at ``deadline`` (a :func:`time.monotonic` time), OverflowError once over
        ``max_bytes`` came since :attr:`printed` was reset (their lines read first)."""
        fd = self.proc.stdout.fileno()
        while b"\n" not in self.buffer:
            if self.printed > max_bytes:
                raise OverflowError
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError
            if not select.select([fd], [], [], left)[0]:
                continue
            chunk = os.read(fd, 1 << 16)
            if not chunk:
                line, self.buffer = self.buffer, b""
                return line
            self.printed += len(chunk)
            self.buffer += chunk
        line, _, self.buffer = self.buffer.partition(b"\n")
        return line + b"\n"

    def kill(self):
        """End the child, its group and (with a uid of its own) its uid's processes; wait."""
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass  # it had ended
        if self.uid is not None:
            kill_uid(self.uid)
        self.proc.wait()
        self.proc.stdout.close()
        uids.release(self.held)  # every process of its uid has ended: another may take it
        self.held = None  # a second kill() releases nothing

    def exit_signal(self):
        """The signal that ended the child, or None (bwrap reports one as 128 + its number)."""
        code = self.proc.returncode
        if code is not None and code < 0:
            return -code
        if self.under_bwrap and code is not None and 128 < code < 128 + 65:
            return code - 128
        return None


def kill_uid(uid):
    """SIGKILL every process whose real uid is ``uid``, until none is left: a process that
    left the group (``setsid``) is found by its uid."""
    for _ in range(20):
        found = [pid for pid in _pids() if _real_uid(pid) == uid]
        if not found:
            return
        for pid in found:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def _pids():
    return [int(name) for name in os.listdir("/proc") if name.isdigit()]


def _real_uid(pid):
    try:
        with open(f"/proc/{pid}/status") as f:
            return next(int(line.split()[1]) for line in f if line.startswith("Uid:"))
    except (OSError, StopIteration):
        return None
