"""python -m qlearn: train, evaluate, plot and play from the shell.

    python -m qlearn train dqn --env CartPole-v1 --seed 0
    python -m qlearn train tabular --env qlearn/RobotArm-v0 --episodes 500 --seed 0
    python -m qlearn evaluate RUN_DIR --episodes 100 --seed 1

Every hyperparameter is a flag named after its config field (``--alpha``, ``--gamma``,
``--epsilon``, ...), or comes from ``--config FILE.json``; flags win over the file, and the
settings used are written to ``RUN_DIR/config.json`` so that ``--config RUN_DIR/config.json``
repeats the run. Bad input prints one line naming the bad value and exits with code 2.
"""

import argparse
import dataclasses
import json
import sys
import time

from pathlib import Path

import numpy as np

from qlearn import checkpoint, dqn, play, plots, runs, tabular, teaching
from qlearn.config import from_dict, to_dict
from qlearn.envs import make
from qlearn.plots import plot_learning_curve
from qlearn.snapshot import StopOnInterrupt, TrainingDiverged

ALGOS = {"tabular": (tabular.TabularConfig, tabular.default_config),
         "dqn": (dqn.DQNConfig, lambda env_id: dqn.DQNConfig(env=env_id))}
EVAL_SEED_OFFSET = 10_000         # evaluation seeds are never the training seeds


class Progress:
    """Prints ``episode | mean return of the last 100 | epsilon | steps/s`` every
    ``every`` episodes."""

    def __init__(self, every, stream=sys.stdout):
        self.every, self.stream = every, stream
        self.returns, self.t0, self.steps0 = [], time.perf_counter(), 0

    def __call__(self, info):
        self.returns.append(info["return"])
        if info["episode"] % self.every:
            return
        now = time.perf_counter()
        rate = (info["env_steps"] - self.steps0) / max(now - self.t0, 1e-9)
        self.t0, self.steps0 = now, info["env_steps"]
        print(f"episode {info['episode']:6d} | return(100) {np.mean(self.returns[-100:]):9.2f}"
              f" | epsilon {info['epsilon']:.3f} | steps {info['env_steps']:8d}"
              f" | {rate:8.0f} steps/s", file=self.stream, flush=True)


def _parse_field(f):
    """An argparse ``type`` for a config field."""
    if f.type is bool:
        return lambda text: {"true": True, "1": True, "false": False, "0": False}[text.lower()]
    if f.type is int:
        return int
    if f.type is float:
        return float
    if f.type in (list, dict):
        def parse(text):
            try:
                value = json.loads(text if f.type is dict or text.startswith("[")
                                   else f"[{text}]")
            except json.JSONDecodeError as e:
                raise argparse.ArgumentTypeError(f"{text!r} is not valid JSON: {e}")
            return value
        return parse
    return str


def _add_config_flags(parser, cls):
    for f in dataclasses.fields(cls):
        hint = {list: " (comma-separated, e.g. 64,64)", dict: " (JSON)"}.get(f.type, "")
        if f.type is bool:                                  # --double, --no-double
            parser.add_argument(f"--{f.name.replace('_', '-')}", dest=f.name,
                                action=argparse.BooleanOptionalAction,
                                default=argparse.SUPPRESS,
                                help=f"{f.metadata['help']} [default: {f.default}]")
            continue
        parser.add_argument(f"--{f.name.replace('_', '-')}", dest=f.name, type=_parse_field(f),
                            default=argparse.SUPPRESS,
                            help=f"{f.metadata['help']}{hint} [default: {f.default!s}]"
                            if f.default is not dataclasses.MISSING else
                            f"{f.metadata['help']}{hint}")


def build_parser():
    parser = argparse.ArgumentParser(prog="python -m qlearn", description=__doc__.split("\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    train = sub.add_parser("train", help="train an agent and write a run folder",
                           description="Train an agent. Algorithms: " + ", ".join(ALGOS))
    train.add_argument("--resume", metavar="RUN_DIR",
                       help="continue an interrupted run in its folder, exactly where it stopped")
    train.add_argument("--log-every", type=int, default=None, help="episodes between progress "
                       "lines [default: 100 for tabular, 20 for dqn]")
    train.set_defaults(func=cmd_train, algo=None)
    train_algos = train.add_subparsers(dest="algo", metavar="ALGO")
    for name, (cls, _) in ALGOS.items():
        p = train_algos.add_parser(name, help=f"{name} Q-learning",
                                   description=cls.__doc__)
        p.add_argument("--config", help="JSON file of settings (flags win over it)")
        p.add_argument("--out", help="run folder (default: a new folder under runs/)")
        p.add_argument("--overwrite", action="store_true",
                       help="allow --out to replace an existing run")
        p.add_argument("--log-every", type=int, default=argparse.SUPPRESS,
                       help="episodes between progress lines [default: "
                       f"{100 if name == 'tabular' else 20}]")
        _add_config_flags(p, cls)
        p.set_defaults(func=cmd_train)

    ev = sub.add_parser("evaluate", help="greedy episodes of a trained agent",
                        description="Load a run folder or checkpoint.npz and run greedy "
                        "episodes (no exploration); prints mean, std, min, max.")
    ev.add_argument("run", help="a run folder or its checkpoint.npz")
    ev.add_argument("--episodes", type=int, default=100, help="episodes to run [default: 100]")
    ev.add_argument("--seed", type=int, default=None,
                    help="seed of the first reset [default: the run's seed + 10000]")
    ev.set_defaults(func=cmd_evaluate)

    pl = sub.add_parser("plot", help="learning curves of several runs on one figure",
                        description="Learning curves (moving mean of the return) of run "
                        "folders, each labelled by the setting that sets it apart (or its "
                        "folder); runs that differ only in the seed are averaged, with their "
                        "spread; the env's reference returns are drawn as lines.")
    pl.add_argument("runs", nargs="+", help="run folders")
    pl.add_argument("--out", required=True, help="the .png to write")
    pl.add_argument("--window", type=int, default=100, help="moving-mean window [default: 100]")
    pl.set_defaults(func=cmd_plot)

    py = sub.add_parser("play", help="watch a trained agent; optionally save a GIF",
                        description="Run greedy episodes of a trained agent, printing each "
                        "step's Q-values; with --gif, save the first episode's frames beside "
                        "its Q-values as an animation (the whole episode unless --max-frames).")
    py.add_argument("run", help="a run folder or its checkpoint.npz")
    py.add_argument("--episodes", type=int, default=1, help="episodes to run [default: 1]")
    py.add_argument("--seed", type=int, default=0, help="seed of the first reset [default: 0]")
    py.add_argument("--gif", help="write the first episode as this .gif")
    py.add_argument("--max-frames", type=int, default=None,
                    help="stop the GIF after this many steps [default: the whole episode]")
    py.set_defaults(func=cmd_play)

    ck = sub.add_parser("check", help="check an exercise you wrote yourself",
                        description="Check a lesson exercise and say PASS or FAIL: the "
                        "functions in your own file (--file), or the library's code if you "
                        "edited it in place. --template writes a starter file. Exercises: "
                        + ", ".join(sorted(teaching.EXERCISES)))
    ck.add_argument("exercise", nargs="?", help="the exercise; omit it to list them all")
    ck.add_argument("--file", help="your answer, e.g. my_adam.py (the library is not touched)")
    ck.add_argument("--template", action="store_true", help="write a starter file (to --file "
                    "or my_EXERCISE.py) with the signatures and docstrings; never overwrites")
    ck.set_defaults(func=cmd_check)
    return parser


def resolve_config(algo, args):
    """Defaults for the env, then the config file, then the flags."""
    cls, default_config = ALGOS[algo]
    names = [f.name for f in dataclasses.fields(cls)]
    values = {}
    if getattr(args, "config", None):
        try:
            values = runs.read_json(args.config)
        except (OSError, json.JSONDecodeError) as e:
            raise ValueError(f"--config {args.config}: {e}") from None
        if not isinstance(values, dict):
            raise ValueError(f"--config {args.config}: expected a JSON object of settings")
        file_algo = values.pop("algo", algo)              # a run's config.json names its algo
        if file_algo != algo:
            raise ValueError(f"--config {args.config} is for algo={file_algo!r}, not {algo!r}")
    values |= {n: getattr(args, n) for n in names if hasattr(args, n)}
    config = from_dict(cls, values, base=default_config(values.get("env", cls().env)))
    config.validate()
    return config


def make_env(algo, config, render_mode=None):
    """The env an algorithm trains on, its spaces checked (ValueError if unsuitable)."""
    if algo == "tabular":
        env = make(config.env, config.env_kwargs, render_mode=render_mode, bins=config.bins,
                   low=config.low, high=config.high)
        tabular.q_table_shape(env)
    else:
        env = make(config.env, config.env_kwargs, render_mode=render_mode)
        dqn.check_spaces(env)
    return env


def fit(algo, env, config, progress, stop=None, resume=None):
    """Train; returns the result and the greedy policy ``obs -> action``."""
    if algo == "tabular":
        result = tabular.train(env, config.episodes, alpha=config.alpha, gamma=config.gamma,
                               epsilon=config.epsilon, seed=config.seed,
                               terminal_penalty=config.terminal_penalty, progress=progress,
                               stop=stop, resume=resume)
        return result, tabular.greedy_policy(result.q)
    result = dqn.train(env, config, progress=progress, stop=stop, resume=resume)
    return result, lambda obs: result.agent.act(obs, 0.0)


def agent_checkpoint_arrays(algo, result):
    if algo == "tabular":
        return {"q": result.q, "visits": result.visits}
    return dqn.agent_arrays(result.agent)


def cmd_train(args):
    if args.resume:
        return resume_training(args)
    if args.algo is None:
        raise ValueError("train needs an algorithm (tabular or dqn), or --resume RUN_DIR")
    config = resolve_config(args.algo, args)
    env = make_env(args.algo, config)                     # fail on a bad env before any file
    out = runs.new_run_dir(args.out, algo=args.algo, env=config.env, seed=config.seed,
                           overwrite=args.overwrite)
    print(f"training {args.algo} on {config.env} (seed {config.seed}) -> {out}")
    runs.write_json(out / "config.json", {"algo": args.algo, **to_dict(config)})
    return run_training(args.algo, config, env, out, args.log_every)


def resume_training(args):
    out = Path(args.resume)
    try:
        saved = runs.read_json(out / "config.json")
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"--resume {out}: not a run folder ({e})") from None
    algo = saved.pop("algo", None)
    if algo not in ALGOS:
        raise ValueError(f"--resume {out}: config.json names algo={algo!r}")
    config = from_dict(ALGOS[algo][0], saved)
    arrays, header = checkpoint.load(out / "checkpoint.npz", algo=algo, env=config.env)
    if "resume" not in header:
        raise ValueError(f"--resume {out}: that run finished (or has no resume state); "
                         "nothing to continue")
    snapshot = ({k[len("resume."):]: v for k, v in arrays.items() if k.startswith("resume.")},
                header["resume"])
    print(f"resuming {algo} on {config.env} (seed {config.seed}) in {out}")
    return run_training(algo, config, make_env(algo, config), out, args.log_every,
                        resume=snapshot, wall_before=header.get("wall_seconds", 0.0))


def run_training(algo, config, env, out, log_every, resume=None, wall_before=0.0):
    """Train, then write the run folder; on Ctrl-C or divergence save what there is."""
    header = dict(algo=algo, env=config.env, config=to_dict(config))
    log_every = log_every or (100 if algo == "tabular" else 20)
    if log_every < 1:
        raise ValueError(f"--log-every {log_every} must be a positive integer")
    t0 = time.perf_counter()
    try:
        with StopOnInterrupt() as stop:
            result, policy = fit(algo, env, config, Progress(log_every), stop, resume)
    except TrainingDiverged as e:
        wall = wall_before + time.perf_counter() - t0
        checkpoint.save(out / "checkpoint.npz", agent_checkpoint_arrays(algo, e.result),
                        diverged=str(e), **header)
        _write_history(out, algo, config, e.result, {"diverged": str(e)}, wall)
        raise ValueError(f"training stopped: {e}. What was learned so far is in {out}/") from None
    wall = wall_before + time.perf_counter() - t0
    if result.snapshot is not None:
        arrays, meta = result.snapshot
        checkpoint.save(out / "checkpoint.npz", agent_checkpoint_arrays(algo, result)
                        | {f"resume.{k}": v for k, v in arrays.items()},
                        resume=meta, wall_seconds=wall, **header)
        _write_history(out, algo, config, result, {"interrupted": True}, wall)
        print(f"stopped after {result.env_steps} env steps; saved to {out}/. "
              f"Continue with: python -m qlearn train --resume {out}")
        return 130
    returns = tabular.evaluate(policy, env, config.eval_episodes,
                               seed=config.seed + EVAL_SEED_OFFSET)
    metrics = {"eval_mean_return": float(returns.mean()), "eval_std_return": float(returns.std()),
               "eval_episodes": config.eval_episodes}
    checkpoint.save(out / "checkpoint.npz", agent_checkpoint_arrays(algo, result), **header)
    _write_history(out, algo, config, result, metrics, wall)
    print(f"greedy evaluation over {config.eval_episodes} episodes: "
          f"{metrics['eval_mean_return']:.2f} +- {metrics['eval_std_return']:.2f}")
    print(f"wrote {out}/ (config.json, metrics.json, returns.csv, learning_curve.png, "
          "checkpoint.npz)")
    return 0


def _write_history(out, algo, config, result, metrics, wall):
    metrics = metrics | {"episodes": len(result.returns), "env_steps": result.env_steps,
                         "wall_seconds": round(wall, 3)}
    runs.write_returns_csv(out / "returns.csv", result.returns, result.lengths)
    runs.write_json(out / "metrics.json", metrics)
    fig = plot_learning_curve(result.returns, title=f"{algo} on {config.env}")
    checkpoint.atomic_write(out / "learning_curve.png",
                            lambda f: fig.savefig(f, format="png", dpi=100))


def load_agent(path, render_mode=None):
    """``(policy, env, header, q_values)`` from a run folder or a checkpoint file;
    ``q_values(obs)`` gives the agent's Q(s, .) for pictures."""
    path = Path(path)
    if path.is_dir():
        path = path / "checkpoint.npz"
    arrays, header = checkpoint.load(path)
    algo = header.get("algo")
    if algo not in ALGOS:
        raise checkpoint.CheckpointError(f"{path} holds algo={algo!r}; qlearn can load "
                                         f"{', '.join(ALGOS)}")
    config = from_dict(ALGOS[algo][0], header["config"])
    env = make_env(algo, config, render_mode)
    if algo == "tabular":
        shape = tabular.q_table_shape(env)
        if arrays.get("q") is None or arrays["q"].shape != shape:
            raise checkpoint.CheckpointError(f"{path}: the Q-table does not fit {config.env} "
                                             f"(needs shape {shape})")
        q = arrays["q"]
        return tabular.greedy_policy(q), env, header, lambda obs: q[tuple(obs)]
    obs_dim, n_actions = dqn.check_spaces(env)
    agent = dqn.agent_from_arrays(arrays, config, obs_dim, n_actions)
    return (lambda obs: agent.act(obs, 0.0)), env, header, lambda obs: agent.q_values(obs[None])[0]


def cmd_evaluate(args):
    policy, env, header, _ = load_agent(args.run)
    seed = header["config"]["seed"] + EVAL_SEED_OFFSET if args.seed is None else args.seed
    returns = tabular.evaluate(policy, env, args.episodes, seed=seed)
    print(f"{header['algo']} on {header['env']}: {args.episodes} greedy episodes from seed {seed}")
    print(f"mean {returns.mean():.2f}  std {returns.std():.2f}  min {returns.min():.2f}  "
          f"max {returns.max():.2f}")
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
    if len({c.get("env") for c in configs}) == 1:                 # draw what good is
        c = configs[0]
        gammas = {x.get("gamma") for x in configs}
        env = make(c["env"], c.get("env_kwargs") or {})
        reference = plots.reference_lines(c["env"], env, gammas.pop() if len(gammas) == 1
                                          else None)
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
        raise ValueError(f"--max-frames {args.max_frames} must be a positive integer "
                         "(omit it to record the whole episode)")
    if args.gif:
        plots.check_output_path(args.gif, ".gif", "--gif")
    policy, env, header, q_values = load_agent(args.run,
                                               render_mode="rgb_array" if args.gif else None)
    if not args.gif and "ansi" in env.unwrapped.metadata.get("render_modes", []):
        config = from_dict(ALGOS[header["algo"]][0], header["config"])
        env = make_env(header["algo"], config, render_mode="ansi")   # RobotArm: text frames
    names = play.action_names(env)
    for episode in range(args.episodes):
        seed = args.seed + episode
        if args.gif and episode == 0:
            frames, qs, ret = play.record_episode(policy, q_values, env, seed, args.max_frames)
            flags = [f for f in ("double", "dueling", "prioritized") if header["config"].get(f)]
            title = (f"{plots.curve_title(header['env'], header['algo'], flags)}: greedy episode "
                     f"(reset seed {seed}), return {ret:.2f}")
            try:
                play.write_gif(args.gif, frames, qs, names, title=title,
                               legend=play.frame_legend(env))
            except OSError as e:
                raise ValueError(f"--gif {args.gif}: cannot write it ({e.strerror})") from None
            if len(frames) < len(qs):
                print(f"wrote {args.gif}: the first {len(frames)} of the episode's {len(qs)} "
                      f"steps (stopped early by --max-frames {args.max_frames}; omit it for "
                      "the whole episode)")
            else:
                print(f"wrote {args.gif}: the whole episode, {len(frames)} steps")
        else:
            obs, _ = env.reset(seed=seed)
            ret, done, t = 0.0, False, 0
            while not done:
                action = policy(obs)
                if args.episodes == 1 and t < 20:
                    if env.render_mode == "ansi":
                        print(env.render(), "\n")
                    print(f"  step {t:3d}  Q = {np.round(q_values(obs), 3)}  "
                          f"action {action} ({names[action]})")
                obs, reward, terminated, truncated, _ = env.step(action)
                ret, done, t = ret + reward, terminated or truncated, t + 1
        print(f"episode {episode + 1}: return {ret:.2f}")
    return 0


def cmd_check(args):
    if args.exercise is None:
        if args.file or args.template:
            raise ValueError("name the exercise, e.g. python -m qlearn check adam --template")
        for name, (_, _, _, lesson) in teaching.EXERCISES.items():
            print(f"{name:20s} lesson {lesson:2d}  write {teaching.what_to_write(name)}")
        print("\npython -m qlearn check NAME --template   writes my_NAME.py to fill in\n"
              "python -m qlearn check NAME --file my_NAME.py   checks your file")
        return 0
    if args.template:
        path = teaching.write_template(args.exercise, args.file)
        print(f"wrote {path}: fill in the bodies, then run: python -m qlearn check "
              f"{args.exercise} --file {path}")
        return 0
    return teaching.check(args.exercise, args.file)


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as e:                     # includes CheckpointError, RunExistsError
        print(f"qlearn: error: {e}", file=sys.stderr)
        return 2
