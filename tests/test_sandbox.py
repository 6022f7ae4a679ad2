"""The sandbox: the limits it accepts, the bubblewrap command it builds, what it finds it
can use here, and a child's output read under a deadline and a size cap, its whole process
group (and uid) killed. Hostile students end to end: tests/test_gradebook.py."""

import os
import signal
import subprocess
import sys
import time

import pytest

from qlearn.grading import sandbox


def _uid_and_parent(pid):
    """``(real uid, parent pid)`` of ``pid`` from /proc, or None once it is gone (read here,
    not with sandbox's own helpers, which mutation testing changes)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            fields = dict(line.split(":", 1) for line in f if ":" in line)
    except OSError:
        return None
    return int(fields["Uid"].split()[0]), int(fields["PPid"])


def _ours(pid):
    """True if a test may signal ``pid``: gone, a descendant of this process, or running as
    one of the children's own uids (FIRST_UID and the 64 after it)."""
    if pid <= 0:
        return False  # a process group or every process: never
    status = _uid_and_parent(pid)
    if status is None:
        return True  # nothing to hit (ProcessLookupError)
    if sandbox.FIRST_UID <= status[0] < sandbox.FIRST_UID + 64:
        return True
    while status is not None and pid > 1:
        if pid == os.getpid():
            return True
        pid = status[1]
        status = _uid_and_parent(pid)
    return False


@pytest.fixture(autouse=True)
def signals_only_to_the_tests_own_processes(monkeypatch):
    """Every signal a grading test sends goes to a process of its own or of a child's uid,
    or the test fails before it is sent. The grader runs as root, where one wrong pid list
    (mutation testing plants ``!=`` for ``==`` in kill_uid) SIGKILLs every process of the
    machine; this is where such a bug fails instead."""
    kill, killpg = os.kill, os.killpg

    def checked(send):
        def guarded(pid, number):
            if not _ours(pid):
                status = _uid_and_parent(pid)
                raise AssertionError(f"signal {number} to pid {pid} {status}: not this test's")
            return send(pid, number)

        return guarded

    monkeypatch.setattr(os, "kill", checked(kill))
    monkeypatch.setattr(os, "killpg", checked(killpg))


@pytest.mark.parametrize(
    "field, value, flag",
    [
        ("time", 0, "--time-limit 0"),
        ("time", -1.5, "--time-limit -1.5"),
        ("memory_gb", float("inf"), "--memory-limit inf"),
        ("memory_gb", float("nan"), "--memory-limit nan"),
        ("output_mb", "1", "the output limit 1"),
        ("file_mb", 0, "the file size limit 0"),
        ("processes", -3, "the process limit -3"),
        ("startup", 0.0, "the startup limit 0.0"),
    ],
)
def test_a_limit_that_is_not_a_positive_number_is_refused_naming_it(field, value, flag):
    with pytest.raises(ValueError, match=f"^{flag}: must be a positive number$"):
        sandbox.Limits(**{field: value})


def test_the_smallest_limits_are_accepted_and_the_defaults_are_the_documented_ones():
    sandbox.Limits(time=1e-3, memory_gb=1e-3, output_mb=1e-3, file_mb=1e-3, processes=1)
    limits = sandbox.Limits()
    assert (limits.time, limits.memory_gb, limits.output_mb, limits.file_mb) == (5, 2, 1, 64)
    assert (limits.processes, limits.startup) == (64, 60)


def test_the_cpu_limit_is_every_exercises_wall_clock_and_the_startup_rounded_up():
    assert sandbox.Limits(time=2, startup=10).cpu_seconds(3) == 16
    assert sandbox.Limits(time=1.5, startup=10).cpu_seconds(1) == 12
    assert sandbox.Limits(time=0.25, startup=0.5).cpu_seconds(2) == 1


def test_the_child_gets_none_of_the_graders_environment(monkeypatch):
    monkeypatch.setenv("SECRET_TOKEN", "x")
    env = sandbox.child_env()
    assert set(env) == {"PATH", "LANG", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"} | {
        "MKL_NUM_THREADS",
        "MPLBACKEND",
    }
    assert env["PATH"] == "/usr/local/bin:/usr/bin:/bin" and env["OPENBLAS_NUM_THREADS"] == "1"
    assert (env["LANG"], env["OMP_NUM_THREADS"], env["MKL_NUM_THREADS"]) == ("C.UTF-8", "1", "1")
    assert env["MPLBACKEND"] == "Agg"


def test_the_child_is_this_python_isolated_with_qlearns_folder_put_on_its_path():
    argv = sandbox.child_command(["--probe", 3])
    assert argv[:3] == [sys.executable, "-I", "-c"] and argv[4:] == [
        str(sandbox.QLEARN_ROOT),
        "--probe",
        "3",
    ]
    assert (sandbox.QLEARN_ROOT / "qlearn" / "grading" / "child.py").is_file()
    assert argv[3] == (
        "import sys; sys.path.insert(0, sys.argv.pop(1)); import qlearn.grading.child as c"
        "; c.main()"
    )


def test_without_bwrap_the_command_is_the_child_itself():
    assert sandbox.Protections().command(["a"], "/s") == sandbox.child_command(["a"])


def test_the_bwrap_command_hides_folders_binds_python_and_the_copy_then_makes_them_read_only(
    monkeypatch,
):
    monkeypatch.setattr(sandbox, "HOMES", ["/home"])
    monkeypatch.setattr(sandbox, "python_folders", lambda: ["/py"])
    argv = sandbox.Protections("/bin/bwrap").command(["x"], "/s/ann", ["/r", "/s"])
    box = argv[: argv.index(sys.executable)]
    assert box == [
        "/bin/bwrap", "--die-with-parent", "--new-session", "--unshare-all", "--cap-drop",
        "ALL", "--ro-bind", "/", "/", "--dev", "/dev", "--proc", "/proc", "--tmpfs", "/tmp",
        "--tmpfs", "/home", "--tmpfs", "/r", "--tmpfs", "/s", "--ro-bind", "/py", "/py",
        "--bind", "/s/ann", "/s/ann", "--remount-ro", "/home", "--remount-ro", "/r",
        "--remount-ro", "/s", "--chdir", "/s/ann",
    ]  # fmt: skip
    assert argv[len(box) :] == sandbox.child_command(["x"])


def test_with_a_uid_bwrap_makes_no_user_namespace_and_setpriv_drops_to_the_uid(monkeypatch):
    monkeypatch.setattr(sandbox, "HOMES", [])
    monkeypatch.setattr(sandbox, "python_folders", lambda: [])
    argv = sandbox.Protections("/bin/bwrap", 64000).command(["x"], "/s/ann", [], 64003)
    box = argv[: argv.index(sys.executable)]
    assert box == [
        "/bin/bwrap", "--die-with-parent", "--new-session", "--unshare-pid", "--unshare-net",
        "--unshare-ipc", "--unshare-uts", "--unshare-cgroup-try", "--ro-bind", "/", "/",
        "--dev", "/dev", "--proc", "/proc", "--tmpfs", "/tmp", "--bind", "/s/ann", "/s/ann",
        "--chdir", "/s/ann", "setpriv", "--reuid=64003", "--regid=64003", "--clear-groups",
        "--inh-caps=-all", "--bounding-set=-all", "--",
    ]  # fmt: skip


def test_python_and_qlearn_stay_in_view_and_the_homes_are_hidden():
    folders = sandbox.python_folders()
    assert os.path.realpath(sys.prefix) in folders and str(sandbox.QLEARN_ROOT) in folders
    assert os.path.realpath(sys.base_prefix) in folders and folders == sorted(set(folders))
    assert sandbox.HOMES == [h for h in ("/home", "/root") if os.path.isdir(h)]


def test_each_protection_is_said_in_full(monkeypatch):
    limits = sandbox.Limits()
    monkeypatch.setattr(sandbox, "HOMES", ["/home", "/root"])
    boxed, uid = sandbox.Protections("/b", 64000).describe(limits)[:2]
    assert boxed == (
        "sandbox: bubblewrap (/b): mount, pid, network, IPC and UTS namespaces; the file "
        "system read-only but the student's scratch copy; the roster, the other copies and "
        "/home and /root hidden; a private /tmp; no network"
    )
    assert uid == (
        "sandbox: each child runs as an unprivileged uid of its own (64000 + its job slot), "
        "its scratch copy the only folder it owns"
    )
    monkeypatch.setattr(sandbox, "HOMES", [])
    assert (
        "the other copies and the homes hidden;" in sandbox.Protections("/b").describe(limits)[0]
    )
    monkeypatch.setattr(sandbox.os, "geteuid", lambda: 0)
    assert sandbox.Protections("/b").describe(limits)[1] == (
        "sandbox: children are root inside the user namespace, without capabilities; the "
        "kernel counts no process limit for uid 0"
    )
    assert sandbox.Protections().describe(limits)[1] == (
        "limits: 5 s wall clock per exercise, 2 GB of address space, 1 MB of output per "
        "exercise, files up to 64 MB, processes not limited (no uid of its own); environment "
        "stripped; the whole process group killed at the limit"
    )


def test_a_uid_is_someones_only_when_the_system_has_an_account_for_it():
    assert sandbox.uid_taken(0) == "root"
    assert sandbox.uid_taken(2**31 - 7) is None


def test_the_probe_is_a_child_that_says_ready_or_the_last_line_it_said(tmp_path):
    ready = sandbox.READY.decode()
    assert sandbox._try(Script(f"print('starting'); print({ready!r}, end='')")) is None
    said = sandbox._try(Script("print('importing'); print('ModuleNotFoundError: numpy')"))
    assert said == "ModuleNotFoundError: numpy"
    assert sandbox._try(Script("import sys; sys.exit(3)")) == "the child ended (3) unheard"


def test_the_protections_line_says_what_is_and_is_not_in_force():
    limits = sandbox.Limits(time=3, memory_gb=1.5, output_mb=2, file_mb=8, processes=5)
    both = sandbox.Protections("/usr/bin/bwrap", 64000, ["x: y"]).describe(limits)
    assert both[0].startswith("sandbox: bubblewrap (/usr/bin/bwrap): mount, pid, network,")
    alone = sandbox.Protections("/usr/bin/bwrap").describe(limits)
    assert alone[0].startswith("sandbox: bubblewrap (/usr/bin/bwrap): user, mount, pid,")
    assert both[1].startswith("sandbox: each child runs as an unprivileged uid of its own (64000")
    assert both[2] == (
        "limits: 3 s wall clock per exercise, 1.5 GB of address space, 2 MB of output per "
        "exercise, files up to 8 MB, 5 processes; environment stripped; the whole process "
        "group killed at the limit"
    )
    assert both[3:] == ["not in force: x: y"]
    bare = sandbox.Protections().describe(limits)
    assert not any("bubblewrap" in line for line in bare)
    assert "processes not limited (no uid of its own)" in bare[-1]
    root = ["sandbox: children run as root: only the limits below hold them"]
    assert (bare[:-1] == root) == (os.geteuid() == 0)
    boxed = sandbox.Protections("/b").describe(limits)
    assert ("without capabilities" in boxed[1]) == (os.geteuid() == 0), boxed


def test_what_is_found_here_is_the_strongest_that_starts_a_child():
    found = sandbox.find_protections()
    assert found.bwrap or found.uid is not None or found.notes, found
    if found.bwrap is None and sandbox.shutil.which("bwrap"):
        assert any(n.startswith("bubblewrap: ") for n in found.notes), found.notes
    none = sandbox.find_protections(use_bwrap=False, use_uid=False)
    assert (none.bwrap, none.uid, none.notes) == (None, None, [])


def test_a_missing_bwrap_is_named_with_the_package_to_install(monkeypatch):
    monkeypatch.setattr(sandbox.shutil, "which", lambda name: None)
    found = sandbox.find_protections.__wrapped__(use_uid=False)  # not the cached one
    assert found.bwrap is None
    assert found.notes[0] == "bubblewrap: no bwrap on PATH (Debian: apt-get install bubblewrap)"


class Script(sandbox.Protections):
    """Protections whose child is a given Python snippet, not qlearn's child."""

    def __init__(self, code):
        super().__init__()
        self.code = code

    def command(self, args, scratch, hidden=(), uid=None):
        return [sys.executable, "-c", self.code]


def child_of(code, tmp_path):
    return sandbox.Child(Script(code), [], tmp_path)


def test_lines_are_read_whole_and_the_end_is_empty(tmp_path):
    c = child_of("import sys; sys.stdout.write('a\\nbc\\nlast')", tmp_path)
    later = time.monotonic() + 30
    assert [c.read_line(later, 100) for _ in range(4)] == [b"a\n", b"bc\n", b"last", b""]
    c.kill()
    assert c.printed == 9


def running(pid):
    """True while ``pid`` runs (a killed process may stay a zombie until it is reaped)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_a_silent_child_times_out_at_the_deadline_and_is_killed_whole(tmp_path):
    c = child_of(
        "import subprocess, sys, time; p = subprocess.Popen(['sleep', '60']); "
        "print(p.pid, flush=True); time.sleep(60)",
        tmp_path,
    )
    grandchild = int(c.read_line(time.monotonic() + 30, 100))
    start = time.monotonic()
    with pytest.raises(TimeoutError):
        c.read_line(start + 0.3, 100)
    assert 0.3 <= time.monotonic() - start < 5
    c.kill()
    assert c.proc.returncode == -signal.SIGKILL and c.exit_signal() == signal.SIGKILL
    time.sleep(0.1)
    assert not running(grandchild)  # the group went with it


def test_the_lines_that_came_before_the_cap_was_passed_are_still_read(tmp_path):
    c = child_of(
        "import sys; sys.stdout.write('a\\nb\\n' + 'x' * 5000); sys.stdout.flush()", tmp_path
    )
    later = time.monotonic() + 30
    assert c.read_line(later, 100) == b"a\n"  # one read brought all 5004 bytes
    assert c.read_line(later, 100) == b"b\n"
    with pytest.raises(OverflowError):
        c.read_line(later, 100)
    c.kill()


def test_a_child_that_prints_past_the_cap_is_stopped_there(tmp_path):
    c = child_of("import sys\nwhile True: sys.stdout.write('x' * 1000)", tmp_path)
    with pytest.raises(OverflowError):
        c.read_line(time.monotonic() + 30, 50_000)
    assert 50_000 < c.printed <= 50_000 + (1 << 16)
    c.kill()


def test_an_exit_status_is_a_signal_only_when_it_is_one():
    class Ended:
        def __init__(self, code, bwrap):
            self.proc, self.under_bwrap = subprocess.CompletedProcess([], code), bwrap

    def signal_of(code, bwrap):
        return sandbox.Child.exit_signal(Ended(code, bwrap))

    assert signal_of(-9, False) == 9 and signal_of(-24, True) == 24
    assert signal_of(137, True) == 9 and signal_of(128 + 64, True) == 64
    assert signal_of(129, True) == 1  # SIGHUP, the first
    assert signal_of(137, False) is None and signal_of(128, True) is None
    assert signal_of(128 + 65, True) is None and signal_of(3, True) is None
    assert signal_of(0, False) is None and signal_of(None, True) is None


root_only = pytest.mark.skipif(
    os.geteuid() != 0, reason="needs root (to start a process as another uid)"
)


@root_only
def test_kill_uid_ends_a_process_that_left_its_group(tmp_path):
    uid = sandbox.FIRST_UID + 7
    escaped = subprocess.Popen(["sleep", "60"], user=uid, group=uid, start_new_session=True)
    time.sleep(0.05)
    assert sandbox._real_uid(escaped.pid) == uid
    sandbox.kill_uid(uid)
    assert escaped.wait(5) == -signal.SIGKILL
    assert sandbox._real_uid(escaped.pid) is None


@root_only
def test_a_students_copy_is_given_to_its_uid_alone(tmp_path):
    copy = tmp_path / "root" / "ann"
    (copy / "sub").mkdir(parents=True)
    (copy / "sub" / "my_td_target.py").write_text("x\n")
    (copy / "link").symlink_to("/etc/passwd")
    sandbox.own_folder(copy, 64005)
    for path in (copy, copy / "sub", copy / "sub" / "my_td_target.py", copy / "link"):
        assert os.lstat(path).st_uid == os.lstat(path).st_gid == 64005, path
    assert os.stat("/etc/passwd").st_uid == 0  # the link, not what it points at
    assert oct(copy.stat().st_mode & 0o777) == "0o700"
    assert oct(copy.parent.stat().st_mode & 0o777) == "0o711"


def test_no_uid_leaves_the_copy_as_it_is(tmp_path):
    before = tmp_path.stat()
    sandbox.own_folder(tmp_path, None)
    after = tmp_path.stat()
    assert (before.st_uid, before.st_mode) == (after.st_uid, after.st_mode)


class Shell(sandbox.Protections):
    """Protections whose child is a shell command (any uid can run /bin/sh)."""

    def __init__(self, line):
        super().__init__()
        self.line = line

    def command(self, args, scratch, hidden=(), uid=None):
        return ["/bin/sh", "-c", self.line]


@root_only
def test_a_child_with_a_uid_of_its_own_writes_its_copy_and_nothing_of_the_graders(tmp_path):
    # the fallback without bwrap, with a shell for the student (this machine's Python may
    # sit where other uids cannot read it): permissions alone keep the rest as it was
    teacher = tmp_path / "teacher.txt"
    teacher.write_text("grades\n")
    copy = tmp_path / "scratch" / "ann"
    copy.mkdir(parents=True)
    sandbox.own_folder(copy, 64006)
    line = f"id -u; echo mine > own.txt; echo x >> {teacher}; rm -f {teacher}; echo done"
    c = sandbox.Child(Shell(line), [], copy, uid=64006)
    out = b"".join(iter(lambda: c.read_line(time.monotonic() + 30, 10_000), b""))
    c.kill()
    assert out.startswith(b"64006\n") and out.endswith(b"done\n"), out
    assert b"Permission denied" in out
    assert teacher.read_text() == "grades\n" and (copy / "own.txt").read_text() == "mine\n"


def test_kill_uid_signals_every_process_of_the_uid_and_none_other_until_none_is_left(
    monkeypatch,
):
    # a made-up machine: pid -> real uid; a pid killed is gone at the next look, and pid 5
    # forks pid 6 as it dies
    world = {1: 0, 2: 64000, 3: 1000, 4: 64000, 5: 64000, 7: 64001}
    sent = []

    def kill(pid, number):
        sent.append((pid, number))
        if world.pop(pid, None) is None:
            raise ProcessLookupError(pid)
        if pid == 5:
            world[6] = 64000

    monkeypatch.setattr(sandbox, "_pids", lambda: sorted(world))
    monkeypatch.setattr(sandbox, "_real_uid", world.get)
    monkeypatch.setattr(sandbox.os, "kill", kill)
    sandbox.kill_uid(64000)
    assert sent == [(2, 9), (4, 9), (5, 9), (6, 9)] and world == {1: 0, 3: 1000, 7: 64001}
    # a uid whose processes fork as fast as they die: twenty rounds, then it gives up
    sent.clear()
    monkeypatch.setattr(sandbox, "_pids", lambda: [8])
    monkeypatch.setattr(sandbox, "_real_uid", lambda pid: 64002)
    monkeypatch.setattr(sandbox.os, "kill", lambda pid, number: sent.append(pid))
    sandbox.kill_uid(64002)
    assert sent == [8] * 20
    monkeypatch.setattr(sandbox, "_real_uid", lambda pid: None)  # a pid that is gone
    sandbox.kill_uid(64002)
    assert sent == [8] * 20


@root_only
def test_kill_uid_finds_a_setuid_program_by_its_real_uid(tmp_path):
    # a student's process may run a setuid program (without bwrap): its effective uid is
    # the program owner's, its real uid still the student's
    uid = sandbox.FIRST_UID + 8
    setuid = subprocess.Popen(
        ["sleep", "60"], preexec_fn=lambda: os.setresuid(uid, 0, 0), start_new_session=True
    )
    time.sleep(0.05)
    assert sandbox._real_uid(setuid.pid) == uid
    sandbox.kill_uid(uid)
    assert setuid.wait(5) == -signal.SIGKILL


def test_the_real_uid_is_read_from_the_processes_status():
    assert sandbox._real_uid(os.getpid()) == os.getuid()
    assert sandbox._real_uid(2**22 + 1) is None  # above Linux's highest pid: no such process
    assert os.getpid() in sandbox._pids() and all(pid > 0 for pid in sandbox._pids())


def found_with(monkeypatch, root, bwrap, fails, taken=None, **use):
    """What find_protections chooses (uncached) on a made-up machine: ``root`` or not,
    ``bwrap``'s path or None, ``fails`` {(bwrap, uid): why a child does not start so},
    ``taken`` the account that has FIRST_UID; and the trials, in the order made."""
    trials = []

    def trial(protections):
        trials.append((protections.bwrap, protections.uid))
        return fails.get(trials[-1])

    monkeypatch.setattr(sandbox.os, "geteuid", lambda: 0 if root else 1000)
    monkeypatch.setattr(sandbox.shutil, "which", lambda name: bwrap)
    monkeypatch.setattr(sandbox, "uid_taken", lambda uid: taken if uid == 64000 else None)
    monkeypatch.setattr(sandbox, "_try", trial)
    found = sandbox.find_protections.__wrapped__(**use)
    return (found.bwrap, found.uid, found.notes), trials


def test_the_strongest_protection_that_starts_is_chosen_and_each_one_passed_over_says_why(
    monkeypatch,
):
    b, u = "/usr/bin/bwrap", 64000
    assert found_with(monkeypatch, True, b, {}) == ((b, u, []), [(b, u)])
    setpriv = "a uid of its own under bubblewrap (through setpriv): no setpriv"
    got = found_with(monkeypatch, True, b, {(b, u): "no setpriv"})
    assert got == ((b, None, [setpriv]), [(b, u), (b, None)])
    got = found_with(monkeypatch, True, b, {(b, u): "no setpriv", (b, None): "no userns"})
    assert got == ((None, u, [setpriv, "bubblewrap: no userns"]), [(b, u), (b, None), (None, u)])
    missing = "bubblewrap: no bwrap on PATH (Debian: apt-get install bubblewrap)"
    assert found_with(monkeypatch, True, None, {}) == ((None, u, [missing]), [(None, u)])
    taken = "a uid of its own: uid 64000 is alice's"
    got = found_with(monkeypatch, True, b, {}, taken="alice")
    assert got == ((b, None, [taken]), [(b, None)])
    not_root = "a uid of its own: the grader is not root, so children run as its user"
    assert found_with(monkeypatch, False, b, {}) == ((b, None, [not_root]), [(b, None)])
    got = found_with(monkeypatch, False, None, {}, use_bwrap=False)
    assert got == ((None, None, [not_root]), [(None, None)])
    # nothing starts: every reason in one line
    fails = {(b, u): "e1", (b, None): "e2", (None, u): "e3", (None, None): "e4"}
    with pytest.raises(OSError) as e:
        found_with(monkeypatch, True, b, fails)
    assert str(e.value) == (
        "no child could start here: a uid of its own under bubblewrap (through setpriv): e1; "
        "bubblewrap: e2; uid 64000: e3; without a sandbox: e4"
    )
    # asked for neither: the bare child, no notes, neither looked for
    got = found_with(monkeypatch, True, b, {}, use_bwrap=False, use_uid=False)
    assert got == ((None, None, []), [(None, None)])
    got = found_with(monkeypatch, True, b, {}, use_uid=False)
    assert got == ((b, None, []), [(b, None)])
