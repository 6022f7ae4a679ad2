"""python -m qlearn: train, evaluate, plot, play, sweep, check and grade from the shell.

    python -m qlearn train dqn --env CartPole-v1 --seed 0
    python -m qlearn train tabular --env qlearn/RobotArm-v0 --episodes 500 --seed 0
    python -m qlearn evaluate RUN_DIR --episodes 100 --seed 1

Every hyperparameter is a flag named after its config field (``--alpha``, ``--gamma``,
``--epsilon``, ...), or comes from ``--config FILE.json``; flags win over the file, and the
settings used are written to ``RUN_DIR/config.json`` so that ``--config RUN_DIR/config.json``
repeats the run. ``train --resume RUN_DIR`` continues a stopped run, and with a larger
``--steps`` / ``--episodes`` extends a finished one; ``--threads N`` sets the BLAS threads
(one by default). Flags are never abbreviated. Bad input prints one line naming the bad
value and exits with code 2. This
file holds the parser and one ``cmd_*`` function per command; the work is done in
:mod:`qlearn.cli.experiment` (train, evaluate), :mod:`qlearn.cli.compare` (plot),
:mod:`qlearn.cli.play` and :mod:`qlearn.cli.sweep`. ``check`` (:mod:`qlearn.cli.check`) and
``grade`` (:mod:`qlearn.cli.grade`) are modules of their own (:data:`MORE_COMMANDS`).
"""

import argparse
import importlib
import os
import sys

from qlearn.cli import compare, experiment, flags, play, run_folder, saved_run, sweep, terminal
from qlearn.cli.agents import AGENTS
from qlearn.harness.threads import limit_blas_threads

# Commands that live in a module of their own, qlearn/cli/NAME.py: each has
# ``add_command(sub, Parser)``, which adds its subparser with ``set_defaults(func=...,
# parser=...)``. A new command goes here.
MORE_COMMANDS = ("check", "grade", "tune", "doctor", "explore")


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors: the bad value and where to look, no usage block, and
    no abbreviations: ``--eps 0.1`` would otherwise be taken for ``--epsilon 0.1`` in
    silence; a name qlearn does not know gets a "did you mean" instead
    (:func:`qlearn.cli.flags.unrecognized`)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs, allow_abbrev=False)

    def error(self, message):
        self.exit(2, f"qlearn: error: {message} (see: {self.prog} --help)\n")


def _add_run_flags(parser, log_every):
    """``--log-every`` and ``--save-every``, on ``train`` and on each ``train AGENT``. A flag
    not given is absent (SUPPRESS), so ``train AGENT`` keeps what ``train`` got."""
    parser.add_argument(
        "--log-every",
        type=int,
        default=argparse.SUPPRESS,
        help=f"episodes between progress lines [default: {log_every}]",
    )
    parser.add_argument(
        "--save-every",
        type=float,
        default=argparse.SUPPRESS,
        metavar="SECONDS",
        help="seconds of training between periodic checkpoints, which --resume continues "
        "from after a crash [default: 60]",
    )


def _add_threads_flag(parser, default=None):
    parser.add_argument(
        "--threads",
        type=int,
        default=default,
        metavar="N",
        help="BLAS threads for the network's matrix products [default: 1, or what "
        "OPENBLAS_NUM_THREADS / OMP_NUM_THREADS / MKL_NUM_THREADS say if you set one]; "
        "networks this small run fastest on one",
    )


def build_parser():
    parser = Parser(
        prog="python -m qlearn",
        description=__doc__.split("\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=Parser
    )
    train = sub.add_parser(
        "train",
        help="train an agent and write a run folder",
        description="Train an agent: "
        + ", ".join(AGENTS)
        + ". The tabular agent's --algorithm picks its TD target.",
    )
    train.add_argument(
        "--resume",
        metavar="RUN_DIR",
        help="continue an interrupted run in its folder, exactly where it stopped; with a "
        "larger --steps (dqn) or --episodes (tabular), train a stopped or finished run on to "
        "that budget",
    )
    _add_run_flags(train, "100 for tabular, 20 for dqn")  # for --resume
    _add_threads_flag(train)
    train.set_defaults(func=cmd_train, parser=train, agent=None, log_every=None, save_every=60.0)
    train_agents = train.add_subparsers(dest="agent", metavar="AGENT", parser_class=Parser)
    for name, kind in AGENTS.items():
        cls = kind.config
        doc = cls.__doc__.replace("``", "")  # the docstring without its markup
        p = train_agents.add_parser(name, help=f"{name} Q-learning", description=doc)
        p.add_argument("--config", help="JSON file of settings (flags win over it)")
        p.add_argument("--out", help="run folder (default: a new folder under runs/)")
        p.add_argument("--overwrite", action="store_true", help="let --out replace a run")
        p.add_argument(
            "--resume",
            metavar="RUN_DIR",
            default=argparse.SUPPRESS,
            help=f"continue a stopped run, or extend a finished one with a larger "
            f"--{kind.budget}; only --{kind.budget}, --save-every, --log-every and --threads "
            "may change",
        )
        _add_run_flags(p, kind.log_every)
        _add_threads_flag(p, argparse.SUPPRESS)
        flags.add_config_flags(p, cls)
        kind.add_flags(p)  # its watchers' (tabular: --snapshot-every)
        p.set_defaults(func=cmd_train, parser=p)

    ev = sub.add_parser(
        "evaluate",
        help="greedy episodes of a trained agent",
        description="Load a run folder or checkpoint.npz and run greedy episodes (no "
        "exploration); prints mean, std, min, max.",
    )
    ev.add_argument("run", help="a run folder or its checkpoint.npz")
    ev.add_argument("--episodes", type=int, default=100, help="episodes to run [default: 100]")
    ev.add_argument("--seed", type=int, help="first reset's seed [default: run seed + 10000]")
    _add_threads_flag(ev)
    ev.set_defaults(func=cmd_evaluate, parser=ev)

    pl = sub.add_parser(
        "plot",
        help="learning curves of several runs on one figure",
        description="Learning curves (moving mean of the return) of run folders, each "
        "labelled by the setting that sets it apart (or its folder); runs that differ only "
        "in the seed are one curve, their IQM with its 95% bootstrap interval; the env's "
        "reference returns are drawn as lines.",
    )
    pl.add_argument("runs", nargs="+", help="run folders")
    pl.add_argument("--out", required=True, help="the .png to write")
    pl.add_argument("--window", type=int, default=100, help="moving-mean window [default: 100]")
    pl.set_defaults(func=cmd_plot, parser=pl)

    py = sub.add_parser(
        "play",
        help="watch a trained agent; optionally save a GIF",
        description="Run greedy episodes of a trained agent and print each one's return; "
        "one episode also prints its first 20 steps (Q-values and action). With --gif, "
        "save the first episode's frames beside its Q-values as an animation (the whole "
        "episode unless --max-frames).",
    )
    py.add_argument("run", help="a run folder or its checkpoint.npz")
    py.add_argument("--episodes", type=int, default=1, help="episodes to run [default: 1]")
    py.add_argument("--seed", type=int, default=0, help="seed of the first reset [default: 0]")
    py.add_argument("--gif", help="write the first episode as this .gif")
    py.add_argument("--max-frames", type=int, help="GIF steps [default: the whole episode]")
    _add_threads_flag(py)
    py.set_defaults(func=cmd_play, parser=py)
    for p in (ev, py):
        p.add_argument("--best", action="store_true", help=saved_run.BEST_HELP)

    sw = sub.add_parser(
        "sweep",
        help="a grid of settings x seeds, in parallel processes",
        description="Run every setting of --grid on every seed of --seeds, --jobs at a "
        "time; each cell is a run folder under --out. Give the same command again to "
        "continue a stopped sweep. Writes summary.csv, summary.md and curves.png in --out.",
    )
    sweep_agents = sw.add_subparsers(
        dest="agent", metavar="AGENT", required=True, parser_class=Parser
    )
    for name, kind in AGENTS.items():
        p = sweep_agents.add_parser(
            name,
            help=f"sweep {name}",
            description=f"Other flags are fixed settings of every cell (as for train {name}).",
        )
        p.add_argument("--seeds", default="0-2", help="seeds, e.g. 0-4 or 0,3,7 [default: 0-2]")
        p.add_argument(
            "--grid",
            nargs="*",
            default=[],
            metavar="NAME=V1,V2",
            help="settings to vary, e.g. lr=1e-3,2.3e-3 n_step=1,20 (lists in brackets: "
            "hidden=[64],[64,64])",
        )
        p.add_argument("--jobs", type=int, help="runs at a time [default: the number of cores]")
        p.add_argument("--out", help=f"sweep folder [default: runs/sweep-{name}-ENV]")
        p.add_argument("--save-every", type=float, metavar="SECONDS", help="as for train")
        p.add_argument(
            "--window", type=int, default=20, help="moving mean in curves.png [default: 20]"
        )
        p.add_argument(
            "--print-commands", action="store_true", help="print each unfinished cell's command"
        )
        _add_threads_flag(p)
        flags.add_config_flags(p, kind.config, skip=("seed",))  # --seeds instead
        p.set_defaults(func=cmd_sweep, parser=p)

    for name in MORE_COMMANDS:
        importlib.import_module(f"qlearn.cli.{name}").add_command(sub, Parser)
    return parser


def cmd_train(args):
    if args.log_every is not None and args.log_every < 1:
        raise ValueError(f"--log-every {args.log_every} must be a positive integer")
    if not args.save_every > 0 or args.save_every == float("inf"):
        raise ValueError(f"--save-every {args.save_every} must be a positive number of seconds")
    if args.resume:
        overrides = {}
        if args.agent is not None:
            for flag in ("config", "out", "overwrite"):
                if getattr(args, flag):
                    raise ValueError(
                        f"--resume {args.resume} continues the run in its own folder with "
                        f"its own settings; --{flag} does not go with it"
                    )
            overrides = flags.given(args, AGENTS[args.agent].config)
        return experiment.resume(
            args.resume, args.log_every, args.save_every, args.agent, overrides, watch=vars(args)
        )
    if args.agent is None:
        raise ValueError(f"train needs an agent ({', '.join(AGENTS)}), or --resume RUN_DIR")
    file_values = run_folder.read_config(args.config, args.agent) if args.config else {}
    values = flags.given(args, AGENTS[args.agent].config)
    config = experiment.resolve_config(args.agent, file_values, values)
    return experiment.start(
        args.agent,
        config,
        args.out,
        args.overwrite,
        args.log_every,
        args.save_every,
        watch=vars(args),
    )


def cmd_evaluate(args):
    returns, header, seed = saved_run.evaluate_run(args.run, args.episodes, args.seed, args.best)
    print(
        f"{header['agent']} on {header['env']}: {args.episodes} greedy episodes from seed {seed}"
    )
    print(
        f"mean {returns.mean():.2f}  std {returns.std():.2f}  min {returns.min():.2f}  "
        f"max {returns.max():.2f}"
    )
    return 0


def cmd_plot(args):
    return compare.main(args.runs, args.out, args.window)


def cmd_play(args):
    return play.play(args.run, args.episodes, args.seed, args.gif, args.max_frames, args.best)


def cmd_sweep(args):
    settings = flags.given(args, AGENTS[args.agent].config)
    options = dict(out=args.out, jobs=args.jobs, save_every=args.save_every, window=args.window)
    options["threads"] = args.threads
    return sweep.main(args.agent, settings, args.grid, args.seeds, args.print_commands, **options)


def _with_resumed_agent(argv):
    """``train --resume RUN ...`` -> ``train AGENT --resume RUN ...`` with the agent that
    RUN's ``config.json`` names, so that the flags after it (``--steps 80000``) are that
    agent's; unchanged when the folder names none (:func:`experiment.resume` then says
    why)."""
    if argv[:1] != ["train"] or (len(argv) > 1 and argv[1] in AGENTS):
        return argv
    for i, word in enumerate(argv):
        folder = argv[i + 1] if word == "--resume" and i + 1 < len(argv) else None
        if word.startswith("--resume="):
            folder = word.partition("=")[2]
        if folder is not None:
            try:
                agent = run_folder.read_json(os.path.join(folder, "config.json")).get("agent")
            except (OSError, ValueError):
                return argv
            return ["train", agent, *argv[1:]] if agent in AGENTS else argv
    return argv


def main(argv=None):
    argv = flags.join_negative_values(sys.argv[1:] if argv is None else map(str, argv))
    argv = _with_resumed_agent(argv)
    args, extra = build_parser().parse_known_args(argv)
    if extra:  # named by the command's own parser, which can say what was meant
        args.parser.error(flags.unrecognized(args.parser, extra, argv))
    terminal.forget_closed_stdout()  # each command finds out afresh (tests call main in turn)
    try:
        limit_blas_threads(getattr(args, "threads", None))  # one, unless the user chose
        return args.func(args)
    except ValueError as e:  # includes CheckpointError, RunExistsError
        print(f"qlearn: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader stopped reading (| head): the Unix way, quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # for the exit flush
        return 141
    except OSError as e:  # a full disk, a read-only place, ...
        where = f"{e.filename}: " if e.filename else ""
        print(
            f"qlearn: error: {where}{e.strerror or e} (files already saved are untouched)",
            file=sys.stderr,
        )
        return 1
    except KeyboardInterrupt:  # outside training, where nothing is at stake
        print("qlearn: interrupted", file=sys.stderr)
        return 130
