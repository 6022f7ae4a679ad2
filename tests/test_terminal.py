"""qlearn/cli/terminal.py: progress lines against the mean they must print, and Ctrl-C/SIGTERM as a
stop request (never an exception), also when it arrived while signals were held."""

import io
import os
import signal
import threading

import numpy as np
import pytest

from qlearn.cli import terminal
from qlearn.cli.terminal import Progress, StopOnSignal, signals_held


def test_progress_prints_every_k_episodes_the_mean_of_the_last_100_returns():
    history = list(np.arange(95.0))  # a resumed run's first 95 returns: 0, 1, ..., 94
    stream = io.StringIO()
    progress = Progress(5, history, stream=stream)
    steps = 0
    for episode in range(96, 106):  # returns 1000 + episode, 10 steps each
        steps += 10
        progress(
            dict(
                episode=episode,
                length=10,
                env_steps=steps,
                epsilon=0.5,
                **{"return": 1000.0 + episode},
            )
        )
    lines = stream.getvalue().splitlines()
    assert [int(ln.split("|")[0].split()[1]) for ln in lines] == [100, 105], lines
    returns = history + [1000.0 + e for e in range(96, 106)]
    for line, n in zip(lines, (100, 105)):
        mine = float(line.split("|")[1].split()[1])
        reference = np.mean(returns[:n][-100:])
        assert mine == pytest.approx(reference, abs=0.005), (line, reference)
        assert "epsilon 0.500" in line


@pytest.fixture
def sigterm_recorder():
    """SIGTERM recorded instead of killing pytest, whatever the test does."""
    got = []
    previous = signal.signal(signal.SIGTERM, lambda s, f: got.append(s))
    yield got
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    signal.signal(signal.SIGTERM, previous)


def test_a_signal_is_a_stop_request_and_the_old_handler_comes_back(sigterm_recorder):
    with StopOnSignal() as stop:
        assert not stop()
        os.kill(os.getpid(), signal.SIGINT)  # would be KeyboardInterrupt without it
        assert stop() and stop.requested
        os.kill(os.getpid(), signal.SIGTERM)  # a second one is ignored, not fatal
    assert sigterm_recorder == [] and stop()
    os.kill(os.getpid(), signal.SIGTERM)
    assert sigterm_recorder == [signal.SIGTERM]  # the handler from before is back


def test_a_signal_says_what_it_does_now(sigterm_recorder, capsys):
    # During training a stop saves and ends; once training is over (its evaluation and
    # files), the run only finishes, and must not promise a stop that does not come.
    for doing in (None, "training is over: finishing its evaluation and saving, then done"):
        with StopOnSignal() as stop:
            if doing:
                stop.doing = doing
            os.kill(os.getpid(), signal.SIGINT)
        said = capsys.readouterr().out
        assert said == f"\nSIGINT: {doing or 'stopping after this step and saving'}\n", said


def test_a_signal_held_while_the_folder_is_made_lands_as_a_stop(sigterm_recorder):
    with signals_held():  # it holds them in this thread: send it to this thread
        signal.pthread_kill(threading.get_ident(), signal.SIGTERM)
        assert signal.SIGTERM in signal.sigpending() and sigterm_recorder == []
        with StopOnSignal() as stop:  # unblocks: the held signal lands here
            assert stop()
    assert sigterm_recorder == [] and signal.SIGTERM not in signal.sigpending()


@pytest.mark.parametrize(
    "total, says",
    [
        # 10 env steps per episode, one second per episode (a fake clock): 10 steps/s
        (("steps", 1000), ["steps       50/1000 ", "1 min 35 s left", "1 min 30 s left"]),
        (
            ("episodes", 20),
            ["episode      5/20 |", "15 s left", "episode     10/20 |", "10 s left"],
        ),
    ],
)
def test_progress_shows_the_budget_and_the_time_left_at_the_pace_so_far(total, says, monkeypatch):
    clock = [0.0]
    monkeypatch.setattr("qlearn.cli.terminal.time.perf_counter", lambda: clock[0])
    stream = io.StringIO()
    progress = Progress(5, stream=stream, total=total)
    for episode in range(1, 11):
        clock[0] += 1.0
        progress(
            dict(
                episode=episode, length=10, env_steps=10 * episode, epsilon=None, **{"return": 1.0}
            )
        )
    text = stream.getvalue()
    for fragment in says:  # steps: (1000 - 50) / 10 = 95 s, then (1000 - 100) / 10 = 90 s
        assert fragment in text, (fragment, text)


def test_the_time_left_reads_as_a_person_says_it():
    from qlearn.cli.terminal import duration

    assert [duration(s) for s in (0.4, 59.4, 60, 3599, 3600, 7500)] == [
        "0 s", "59 s", "1 min 00 s", "59 min 59 s", "1 h 00 min", "2 h 05 min"
    ]  # fmt: skip


class ClosedStdout:
    """A stdout whose reader went away: each write raises ``error``; its file descriptor is
    a scratch file's, so that pointing it at /dev/null touches no real stream."""

    def __init__(self, fd, error=BrokenPipeError):
        self.fd, self.error, self.writes = fd, error, 0

    def write(self, text):
        self.writes += 1
        raise self.error(32, "Broken pipe") if self.error is BrokenPipeError else self.error()

    def flush(self):
        pass

    def fileno(self):
        return self.fd


@pytest.fixture
def closed_stdout(tmp_path, monkeypatch):
    """Call it in the test (pytest sets its own sys.stdout again between a fixture and the
    test): ``(stdout, stderr)``, a closed stdout and a stderr to read."""
    fd = os.open(tmp_path / "out", os.O_WRONLY | os.O_CREAT)

    def close():
        stdout, stderr = ClosedStdout(fd), io.StringIO()
        monkeypatch.setattr("sys.stdout", stdout)
        monkeypatch.setattr("sys.stderr", stderr)
        return stdout, stderr

    yield close
    terminal.forget_closed_stdout()
    os.close(fd)


def test_say_prints_a_line_on_stdout(capsys):
    terminal.say("one line")
    assert capsys.readouterr() == ("one line\n", "")


def test_once_stdout_is_closed_say_writes_to_stderr_stops_the_run_and_silences_stdout(
    closed_stdout,
):
    stdout, stderr = closed_stdout()
    stop = StopOnSignal()
    terminal.say("episode 5", stop)
    assert stop() and stderr.getvalue() == (
        "episode 5\nqlearn: stdout was closed (the reader went away): "
        "stopping after this step and saving\n"
    )
    assert os.path.samestat(os.fstat(stdout.fd), os.stat(os.devnull))  # fd 1's place
    terminal.say("episode 6", stop)  # stdout is not tried again, nor the stop said again
    assert stdout.writes == 1 and stderr.getvalue().endswith("saving\nepisode 6\n")
    terminal.forget_closed_stdout()  # the next command tries stdout afresh
    terminal.say("next command")
    assert stdout.writes == 2


def test_a_closed_stdout_without_a_run_to_stop_only_moves_the_line_to_stderr(closed_stdout):
    stdout, stderr = closed_stdout()
    stdout.error = OSError  # EIO from a closed terminal
    terminal.say("a line")
    stop = StopOnSignal()
    stop.requested = True  # a stop already asked for is not said again
    terminal.say("another", stop)
    assert stderr.getvalue() == "a line\nanother\n"


def test_a_line_printed_from_inside_a_signal_handlers_print_is_dropped(closed_stdout):
    stdout, stderr = closed_stdout()
    stdout.error = RuntimeError  # "reentrant call": print re-entered
    stop = StopOnSignal()
    terminal.say("dropped", stop)
    assert stderr.getvalue() == "" and not stop()
    stdout.error = BrokenPipeError
    terminal.say("moved")  # stdout is still tried: the drop was no closed stdout
    assert stdout.writes == 2 and stderr.getvalue() == "moved\n"


def test_say_survives_stdout_and_stderr_both_gone(closed_stdout, monkeypatch):
    stdout, _ = closed_stdout()
    monkeypatch.setattr("sys.stderr", ClosedStdout(stdout.fd))

    def no_fileno():
        raise OSError("no file descriptor")

    monkeypatch.setattr(stdout, "fileno", no_fileno)
    terminal.say("lost")  # nothing raised: the run's files still say it all


def test_a_second_signal_is_not_said_again_and_an_exception_in_the_block_propagates(
    sigterm_recorder, capsys
):
    with pytest.raises(KeyError):
        with StopOnSignal() as stop:
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGHUP)
            raise KeyError("not swallowed")
    assert stop() and capsys.readouterr().out == (
        "\nSIGINT: stopping after this step and saving\n"
    )


def test_each_progress_line_is_the_episode_mean_epsilon_steps_and_pace(monkeypatch):
    clock = [0.0]
    monkeypatch.setattr("qlearn.cli.terminal.time.perf_counter", lambda: clock[0])
    stream = io.StringIO()
    progress = Progress(2, history=[-4.0], stream=stream)
    for episode, length, epsilon in ((1, 10, 0.25), (2, 30, 0.125), (3, 5, None), (4, 15, None)):
        clock[0] += 2.0
        steps = {1: 10, 2: 40, 3: 45, 4: 60}[episode]
        progress(
            dict(
                episode=episode, length=length, env_steps=steps, epsilon=epsilon,
                **{"return": float(episode)},
            )
        )  # fmt: skip
    # episode 2: 40 steps in 4 s; episode 4: 20 more steps in the 4 s since
    assert stream.getvalue() == (
        "episode      2 | return(100)     -0.33 | epsilon 0.125 | steps       40 |"
        "       10 steps/s\n"
        "episode      4 | return(100)      1.20 | steps       60 |        5 steps/s\n"
    )


def test_progress_without_a_stream_says_its_line_and_stops_the_run_if_nobody_reads(
    closed_stdout,
):
    _, stderr = closed_stdout()
    stop = StopOnSignal()
    progress = Progress(1, stop=stop)
    progress(dict(episode=1, length=3, env_steps=3, epsilon=None, **{"return": 2.0}))
    assert stderr.getvalue().startswith("episode      1 | return(100)      2.00 | steps")
    assert stop()


def test_the_mean_is_of_the_last_100_returns_and_no_time_left_is_said_once_done(monkeypatch):
    clock = [0.0]
    monkeypatch.setattr("qlearn.cli.terminal.time.perf_counter", lambda: clock[0])
    stream = io.StringIO()
    progress = Progress(101, history=[1000.0] + [0.0] * 99, stream=stream, total=("episodes", 101))
    clock[0] = 1.0
    progress(dict(episode=101, length=1, env_steps=1, epsilon=None, **{"return": 50.0}))
    # the last 100: 99 zeros and 50 (1000 has left the window); 101 of 101: nothing left
    assert stream.getvalue() == (
        "episode    101/101 | return(100)      0.50 | steps        1 |        1 steps/s\n"
    )


def test_the_time_left_counts_from_where_this_process_began_a_resumed_run(monkeypatch):
    clock = [0.0]
    monkeypatch.setattr("qlearn.cli.terminal.time.perf_counter", lambda: clock[0])
    for total, says in ((("steps", 1400), "1 min 25 s left"), (("episodes", 30), "20 s left")):
        stream, clock[0] = io.StringIO(), 0.0
        progress = Progress(5, stream=stream, total=total)
        for episode in range(6, 11):  # resumed after 5 episodes and 500 steps: 10 a second
            clock[0] += 1.0
            steps = 500 + 10 * (episode - 5)
            progress(
                dict(episode=episode, length=10, env_steps=steps, epsilon=None, **{"return": 0.0})
            )
        # steps: (1400 - 550) / (50 steps / 5 s) = 85 s; episodes: (30 - 10) / (5 / 5 s)
        assert says in stream.getvalue(), stream.getvalue()


class Recorder(io.StringIO):
    """A stream that counts its flushes: a line must reach a pipe or a file as it is said."""

    flushes = 0

    def flush(self):
        self.flushes += 1
        super().flush()


def test_every_line_said_or_shown_is_flushed_at_once(monkeypatch, closed_stdout):
    out = Recorder()
    monkeypatch.setattr("sys.stdout", out)
    terminal.say("one")
    assert (out.getvalue(), out.flushes) == ("one\n", 1)
    stream = Recorder()
    Progress(1, stream=stream)(
        dict(episode=1, length=1, env_steps=1, epsilon=None, **{"return": 0.0})
    )
    assert stream.flushes == 1
    stdout, _ = closed_stdout()
    err = Recorder()
    monkeypatch.setattr("sys.stderr", err)
    terminal.say("to stderr")
    assert (err.getvalue(), err.flushes) == ("to stderr\n", 1)


def test_the_pace_is_measured_over_intervals_shorter_than_a_second_from_any_clock(monkeypatch):
    clock = [100.0]  # perf_counter's zero is anywhere
    monkeypatch.setattr("qlearn.cli.terminal.time.perf_counter", lambda: clock[0])
    stream = io.StringIO()
    progress = Progress(1, stream=stream, total=("steps", 40))
    clock[0] += 0.25
    progress(dict(episode=1, length=10, env_steps=10, epsilon=None, **{"return": 0.0}))
    # 10 steps in 0.25 s: 40 a second; 30 steps left at 40 a second: 0.75 s, said as 1 s
    assert stream.getvalue().endswith("|       40 steps/s | 1 s left\n"), stream.getvalue()
