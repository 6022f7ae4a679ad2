"""python -m qlearn: train, evaluate, plot and play from the shell.

    python -m qlearn train dqn --env CartPole-v1 --seed 0
    python -m qlearn train tabular --env qlearn/RobotArm-v0 --episodes 500 --seed 0
    python -m qlearn evaluate RUN_DIR --episodes 100 --seed 1

Every hyperparameter is a flag named after its config field (``--alpha``, ``--gamma``,
``--epsilon``, ...), or comes from ``--config FILE.json``; flags win over the file, and the
settings used are written to ``RUN_DIR/config.json`` so that ``--config RUN_DIR/config.json``
repeats the run. Bad input prints one line naming the bad value and exits with code 2. This
file holds the parser and one ``cmd_*`` function per command; the work is done in
:mod:`qlearn.experiment`.
"""

import argparse
import dataclasses
import json
import os
import sys
from pathlib import Path

import numpy as np

from qlearn import checkpoint, experiment, play, plots, runs, sweep, teaching
from qlearn.envs import make
from qlearn.experiment import ALGORITHMS, load_agent
from qlearn.rollout import rollout


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors: the bad value and where to look, no usage block."""

    def error(self, message):
        self.exit(2, f"qlearn: error: {message} (see: {self.prog} --help)\n")


def _parse_field(f):
    """An argparse ``type`` for a config field."""
    if f.type is bool:
        return lambda text: {"true": True, "1": True, "false": False, "0": False}[text.lower()]
    if f.type in (int, float):

        def number(text):
            try:
                return f.type(text)
            except ValueError:
                raise argparse.ArgumentTypeError(
                    f"{text!r} is not {'an integer' if f.type is int else 'a number'}"
                ) from None

        return number
    if f.type in (list, dict):

        def parse(text):
            try:
                value = json.loads(text if f.type is dict or text.startswith("[") else f"[{text}]")
            except (json.JSONDecodeError, RecursionError) as e:
                raise argparse.ArgumentTypeError(
                    f"{text[:40]!r} is not valid JSON: "
                    f"{e if isinstance(e, ValueError) else 'nested too deeply'}"
                ) from None
            return value

        return parse
    return str


def _add_config_flags(parser, cls):
    for f in dataclasses.fields(cls):
        hint = {list: " (comma-separated, e.g. 64,64)", dict: " (JSON)"}.get(f.type, "")
        if f.type is bool:  # --double, --no-double
            parser.add_argument(
                f"--{f.name.replace('_', '-')}",
                dest=f.name,
                action=argparse.BooleanOptionalAction,
                default=argparse.SUPPRESS,
                help=f"{f.metadata['help']} [default: {f.default}]",
            )
            continue
        parser.add_argument(
            f"--{f.name.replace('_', '-')}",
            dest=f.name,
            type=_parse_field(f),
            default=argparse.SUPPRESS,
            help=f"{f.metadata['help']}{hint} [default: {f.default!s}]"
            if f.default is not dataclasses.MISSING
            else f"{f.metadata['help']}{hint}",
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
        description="Train an agent. Algorithms: " + ", ".join(ALGORITHMS),
    )
    train.add_argument(
        "--resume",
        metavar="RUN_DIR",
        help="continue an interrupted run in its folder, exactly where it stopped",
    )
    train.add_argument(
        "--log-every",
        type=int,
        default=None,
        help="episodes between progress lines [default: 100 for tabular, 20 for dqn]",
    )
    train.add_argument(
        "--save-every",
        type=float,
        default=60.0,
        metavar="SECONDS",
        help="seconds of training between periodic checkpoints, which "
        "--resume continues from after a crash [default: 60]",
    )
    train.set_defaults(func=cmd_train, algo=None)
    train_algos = train.add_subparsers(dest="algo", metavar="ALGO", parser_class=Parser)
    for name, spec in ALGORITHMS.items():
        cls = spec.config
        p = train_algos.add_parser(name, help=f"{name} Q-learning", description=cls.__doc__)
        p.add_argument("--config", help="JSON file of settings (flags win over it)")
        p.add_argument("--out", help="run folder (default: a new folder under runs/)")
        p.add_argument(
            "--overwrite", action="store_true", help="allow --out to replace an existing run"
        )
        p.add_argument(
            "--log-every",
            type=int,
            default=argparse.SUPPRESS,
            help=f"episodes between progress lines [default: {spec.log_every}]",
        )
        p.add_argument(
            "--save-every",
            type=float,
            default=argparse.SUPPRESS,
            metavar="SECONDS",
            help="seconds between periodic checkpoints [default: 60]",
        )
        _add_config_flags(p, cls)
        p.set_defaults(func=cmd_train)

    ev = sub.add_parser(
        "evaluate",
        help="greedy episodes of a trained agent",
        description="Load a run folder or checkpoint.npz and run greedy "
        "episodes (no exploration); prints mean, std, min, max.",
    )
    ev.add_argument("run", help="a run folder or its checkpoint.npz")
    ev.add_argument("--episodes", type=int, default=100, help="episodes to run [default: 100]")
    ev.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of the first reset [default: the run's seed + 10000]",
    )
    ev.set_defaults(func=cmd_evaluate)

    pl = sub.add_parser(
        "plot",
        help="learning curves of several runs on one figure",
        description="Learning curves (moving mean of the return) of run "
        "folders, each labelled by the setting that sets it apart (or its "
        "folder); runs that differ only in the seed are averaged, with their "
        "spread; the env's reference returns are drawn as lines.",
    )
    pl.add_argument("runs", nargs="+", help="run folders")
    pl.add_argument("--out", required=True, help="the .png to write")
    pl.add_argument("--window", type=int, default=100, help="moving-mean window [default: 100]")
    pl.set_defaults(func=cmd_plot)

    py = sub.add_parser(
        "play",
        help="watch a trained agent; optionally save a GIF",
        description="Run greedy episodes of a trained agent, printing each "
        "step's Q-values; with --gif, save the first episode's frames beside "
        "its Q-values as an animation (the whole episode unless --max-frames).",
    )
    py.add_argument("run", help="a run folder or its checkpoint.npz")
    py.add_argument("--episodes", type=int, default=1, help="episodes to run [default: 1]")
    py.add_argument("--seed", type=int, default=0, help="seed of the first reset [default: 0]")
    py.add_argument("--gif", help="write the first episode as this .gif")
    py.add_argument(
        "--max-frames",
        type=int,
        default=None,
        help="stop the GIF after this many steps [default: the whole episode]",
    )
    py.set_defaults(func=cmd_play)

    sw = sub.add_parser(
        "sweep",
        help="a grid of settings x seeds, in parallel processes",
        description="Run every setting of --grid on every seed of --seeds, "
        "--jobs at a time; each cell is a run folder under --out. Give the same "
        "command again to continue a stopped sweep. Writes summary.csv, "
        "summary.md and curves.png in --out.",
    )
    sweep_algos = sw.add_subparsers(
        dest="algo", metavar="ALGO", required=True, parser_class=Parser
    )
    for name, spec in ALGORITHMS.items():
        p = sweep_algos.add_parser(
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
            help="settings to vary, e.g. lr=1e-3,2.3e-3 n_step=1,20 (lists in "
            "brackets: hidden=[64],[64,64])",
        )
        p.add_argument(
            "--jobs", type=int, default=None, help="runs at a time [default: the number of cores]"
        )
        p.add_argument(
            "--out", default=None, help=f"sweep folder [default: runs/sweep-{name}-ENV]"
        )
        p.add_argument(
            "--save-every",
            type=float,
            default=None,
            metavar="SECONDS",
            help="seconds between each run's periodic checkpoints [default: 60]",
        )
        p.add_argument(
            "--window",
            type=int,
            default=20,
            help="episodes in the moving mean of curves.png [default: 20]",
        )
        p.add_argument(
            "--print-commands",
            action="store_true",
            help="print each unfinished cell's command line instead of running it",
        )
        _add_config_flags(p, spec.config)
        p.set_defaults(func=cmd_sweep)

    ck = sub.add_parser(
        "check",
        help="check an exercise you wrote yourself",
        description="Check a lesson exercise and say PASS or FAIL: the "
        "functions in your own file (--file), or the library's code if you "
        "edited it in place. --template writes a starter file. Exercises: "
        + ", ".join(sorted(teaching.EXERCISES)),
    )
    ck.add_argument("exercise", nargs="?", help="the exercise; omit it to list them all")
    ck.add_argument("--file", help="your answer, e.g. my_adam.py (the library is not touched)")
    ck.add_argument(
        "--template",
        action="store_true",
        help="write a starter file (to --file "
        "or my_EXERCISE.py) with the signatures and docstrings; never overwrites",
    )
    ck.set_defaults(func=cmd_check)
    return parser


def cmd_train(args):
    if args.log_every is not None and args.log_every < 1:
        raise ValueError(f"--log-every {args.log_every} must be a positive integer")
    if not args.save_every > 0 or args.save_every == float("inf"):
        raise ValueError(f"--save-every {args.save_every} must be a positive number of seconds")
    if args.resume:
        if args.algo is not None:
            raise ValueError(
                "--resume RUN_DIR continues a run with the settings stored in its "
                "checkpoint; it takes no algorithm or other settings"
            )
        return experiment.resume(args.resume, args.log_every, args.save_every)
    if args.algo is None:
        raise ValueError("train needs an algorithm (tabular or dqn), or --resume RUN_DIR")
    file_values = {}
    if args.config:
        try:
            file_values = runs.read_json(args.config)
        except (OSError, ValueError) as e:
            raise ValueError(f"--config {args.config}: {e}") from None
        if not isinstance(file_values, dict):
            raise ValueError(f"--config {args.config}: expected a JSON object of settings")
        file_algo = file_values.pop("algo", args.algo)  # a run's config.json names its algo
        if file_algo != args.algo:
            raise ValueError(
                f"--config {args.config} is for algo={file_algo!r}, not {args.algo!r}"
            )
    names = [f.name for f in dataclasses.fields(ALGORITHMS[args.algo].config)]
    flags = {n: getattr(args, n) for n in names if hasattr(args, n)}
    config = experiment.resolve_config(args.algo, file_values, flags)
    return experiment.start(
        args.algo, config, args.out, args.overwrite, args.log_every, args.save_every
    )


def cmd_evaluate(args):
    returns, header, seed = experiment.evaluate_run(args.run, args.episodes, args.seed)
    print(f"{header['algo']} on {header['env']}: {args.episodes} greedy episodes from seed {seed}")
    print(
        f"mean {returns.mean():.2f}  std {returns.std():.2f}  min {returns.min():.2f}  "
        f"max {returns.max():.2f}"
    )
    return 0


def cmd_plot(args):
    if args.window < 1:
        raise ValueError(f"--window {args.window} must be a positive integer")
    out = plots.check_output_path(args.out, ".png", "--out")
    configs, curves = [], []
    for run in map(Path, args.runs):
        try:
            configs.append(runs.read_json(run / "config.json"))
            curves.append(runs.read_returns_csv(run / "returns.csv"))
        except (OSError, KeyError, ValueError) as e:
            raise ValueError(f"{run} is not a readable run folder ({e})") from None
    labels, title = plots.describe_runs(configs, [Path(r).name or r for r in args.runs])
    grouped = {}
    for label, returns in zip(labels, curves):
        grouped.setdefault(label, []).append(returns)
    reference = None
    if len({c.get("env") for c in configs}) == 1:  # draw what good is
        c = configs[0]
        gammas = {x.get("gamma") for x in configs}
        env = make(c["env"], c.get("env_kwargs") or {})
        reference = plots.reference_lines(
            c["env"], env, gammas.pop() if len(gammas) == 1 else None
        )
    fig = plots.plot_runs(grouped, window=args.window, title=title, reference=reference)
    try:
        checkpoint.atomic_write(out, lambda f: fig.savefig(f, format="png", dpi=100))
    except OSError as e:
        raise ValueError(f"--out {out}: cannot write it ({e.strerror})") from None
    print(f"wrote {out} ({len(configs)} runs, {len(grouped)} curves)")
    return 0


def cmd_play(args):
    if args.episodes < 1:
        raise ValueError(f"--episodes {args.episodes} must be a positive integer")
    if args.max_frames is not None and args.max_frames < 1:
        raise ValueError(
            f"--max-frames {args.max_frames} must be a positive integer "
            "(omit it to record the whole episode)"
        )
    if args.gif:
        plots.check_output_path(args.gif, ".gif", "--gif")
    policy, env, header, q_values = load_agent(
        args.run, render_mode="rgb_array" if args.gif else None
    )
    if not args.gif and "ansi" in env.unwrapped.metadata.get("render_modes", []):
        spec = ALGORITHMS[header["algo"]]
        env = spec.make_env(spec.config(**header["config"]), "ansi")  # RobotArm: text frames
    names = play.action_names(env)
    for episode in range(args.episodes):
        seed = args.seed + episode
        if args.gif and episode == 0:
            frames, qs, ret = play.record_episode(policy, q_values, env, seed, args.max_frames)
            flags = [f for f in ("double", "dueling", "prioritized") if header["config"].get(f)]
            title = (
                f"{plots.curve_title(header['env'], header['algo'], flags)}: greedy episode "
                f"(reset seed {seed}), return {ret:.2f}"
            )
            try:
                play.write_gif(
                    args.gif, frames, qs, names, title=title, legend=play.frame_legend(env)
                )
            except OSError as e:
                raise ValueError(f"--gif {args.gif}: cannot write it ({e.strerror})") from None
            if len(frames) < len(qs):
                print(
                    f"wrote {args.gif}: the first {len(frames)} of the episode's {len(qs)} "
                    f"steps (stopped early by --max-frames {args.max_frames}; omit it for "
                    "the whole episode)"
                )
            else:
                print(f"wrote {args.gif}: the whole episode, {len(frames)} steps")
        else:
            shown = 20 if args.episodes == 1 else 0
            ret, _ = rollout(_printing(policy, q_values, env, names, shown), env, seed=seed)
        print(f"episode {episode + 1}: return {ret:.2f}")
    return 0


def _printing(policy, q_values, env, names, shown):
    """``policy`` that also prints its first ``shown`` steps: the env, Q(s, .), the action."""
    steps = []

    def act(obs):
        action = policy(obs)
        if len(steps) < shown:
            if env.render_mode == "ansi":
                print(env.render(), "\n")
            print(
                f"  step {len(steps):3d}  Q = {np.round(q_values(obs), 3)}  "
                f"action {action} ({names[action]})"
            )
        steps.append(action)
        return action

    return act


def cmd_sweep(args):
    names = [f.name for f in dataclasses.fields(ALGORITHMS[args.algo].config)]
    flags = {n: getattr(args, n) for n in names if hasattr(args, n)}
    if "seed" in flags:
        raise ValueError("sweep takes --seeds (e.g. 0-4), not --seed")
    jobs = len(os.sched_getaffinity(0)) if args.jobs is None else args.jobs
    if jobs < 1 or args.window < 1:
        raise ValueError(f"--jobs {jobs} and --window {args.window} must be positive integers")
    env_id = experiment.resolve_config(args.algo, None, flags).env
    out = Path(args.out or f"runs/sweep-{args.algo}-{env_id.replace('/', '_')}")
    grid = sweep.parse_grid(ALGORITHMS[args.algo].config, args.grid)
    cells = sweep.plan(args.algo, flags, grid, sweep.parse_seeds(args.seeds), out, args.save_every)
    ALGORITHMS[args.algo].make_env(cells[0].config)  # a bad env id: one line, now
    if args.print_commands:
        sweep.print_commands(cells)
        return 0
    n_settings = len(cells) // len({c.seed for c in cells})
    print(
        f"sweep: {n_settings} setting(s) x {len(cells) // n_settings} seed(s) = "
        f"{len(cells)} runs, {jobs} at a time -> {out}/",
        flush=True,
    )
    errors, stopped = sweep.run(cells, jobs, out / "logs")
    text = sweep.write_summary(out, sweep.summarize(cells, errors))
    fig = sweep.plot_sweep(cells, window=args.window)
    fig.axes[0].set_title(f"{args.algo} on {env_id}")
    checkpoint.atomic_write(out / "curves.png", lambda f: fig.savefig(f, format="png", dpi=100))
    print(text + f"wrote {out}/summary.csv, summary.md, curves.png")
    if stopped:
        print("stopped; give the same command again to continue")
        return 130
    return 1 if errors else 0


def cmd_check(args):
    if args.exercise is None:
        if args.file or args.template:
            raise ValueError("name the exercise, e.g. python -m qlearn check adam --template")
        for name, (_, _, _, lesson) in teaching.EXERCISES.items():
            print(f"{name:20s} lesson {lesson:2d}  write {teaching.what_to_write(name)}")
        print(
            "\npython -m qlearn check NAME --template   writes my_NAME.py to fill in\n"
            "python -m qlearn check NAME --file my_NAME.py   checks your file"
        )
        return 0
    if args.template:
        path = teaching.write_template(args.exercise, args.file)
        print(
            f"wrote {path}: fill in the bodies, then run: python -m qlearn check "
            f"{args.exercise} --file {path}"
        )
        return 0
    return teaching.check(args.exercise, args.file)


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as e:  # includes CheckpointError, RunExistsError
        print(f"qlearn: error: {e}", file=sys.stderr)
        return 2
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
