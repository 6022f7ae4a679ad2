"""Experiments: from settings to a finished run folder, the same way for every agent.

What is particular to a kind of agent is its entry in :data:`qlearn.cli.agents.AGENTS`.
Everything else is shared: settings resolved from defaults, a file and flags
(:func:`resolve_config`); a run that Ctrl-C or SIGTERM stops saved and resumable
(:func:`train_and_save`, :func:`resume`); the greedy evaluation on seeds training never used;
the run folder (:mod:`qlearn.cli.run_folder`).
"""

import math
import shlex
import time
from pathlib import Path

from qlearn.cli import evaluations, run_folder
from qlearn.cli.agents import agent_kind
from qlearn.cli.saved_run import EVAL_SEED_OFFSET, config_of, expected_arrays
from qlearn.cli.terminal import Progress, StopOnSignal, say, signals_held
from qlearn.cli.yardstick import evaluation_line, yardstick
from qlearn.envs.recipes import presets
from qlearn.harness import checkpoint
from qlearn.harness.config import from_dict, to_dict
from qlearn.harness.run import (
    ResumeError,
    Run,
    TrainingDiverged,
    arrays_of,
    check_resume,
)
from qlearn.rollout import evaluate


def resolve_config(agent, file_values=None, flags=None):
    """The recipe for the env (with ``rainbow`` or ``distributional``, the presets of
    :func:`qlearn.envs.recipes.presets` over it), then a config file, then flags: checked."""
    values = dict(file_values or {}) | dict(flags or {})
    kind = agent_kind(agent)
    env_id = values.get("env", kind.config.__dataclass_fields__["env"].default)
    if not isinstance(env_id, str):
        raise ValueError(f"env={env_id!r} must be a string, a gymnasium env id")
    values = presets(env_id, values) | values  # --rainbow, a head's recipe: under file, flags
    if values.get("noisy") is True and "epsilon" not in values:
        # a recipe's epsilon schedule is for epsilon-greedy; noisy networks explore by
        # themselves, so --noisy alone replaces it (an --epsilon given with it is refused)
        values["epsilon"] = "0"
    return from_dict(kind.config, values, base=kind.default_config(env_id))


def train_and_save(
    agent,
    config,
    env,
    out,
    log_every=None,
    resume=None,
    wall_before=0.0,
    save_every=60.0,
    replaced=None,
    watchers=None,
    watch=None,
):
    """Train, evaluate and write the run folder ``out``. A stop (Ctrl-C, SIGTERM) saves a
    resumable checkpoint instead and returns 130; so does every ``save_every`` seconds of
    training, so that a crash or kill -9 loses at most that much. Signals during the final
    evaluation and writes are held until the run is saved. Divergence saves what was
    learned and raises ``ValueError``. ``replaced``: the folder the run that ``out`` held
    was moved to (``--overwrite``), removed once this run has its first checkpoint.
    ``watchers``: more :class:`qlearn.harness.run.Run` watchers (``tune``'s pruner);
    ``watch``: the options of the agent's own watchers (``{"snapshot_every": K}``)."""
    kind = agent_kind(agent)
    aside = [replaced]

    def forget_replaced():
        run_folder.remove_replaced(aside[0])
        aside[0] = None

    header = dict(agent=agent, env=config.env, config=to_dict(config))
    history = [] if resume is None else resume[0]["returns"].tolist()
    total = (kind.budget, getattr(config, kind.budget))  # progress lines say how far and how long
    watching = evaluations.watchers(agent, config)  # greedy evaluation during training
    evaluator = watching.get("evaluation")
    t0 = time.perf_counter()

    def save(snapshot):
        arrays, meta = snapshot
        checkpoint.save(
            out / "checkpoint.npz",
            arrays,
            resume=meta,
            wall_seconds=wall_before + time.perf_counter() - t0,
            **header,
        )
        forget_replaced()  # this run has a checkpoint: the one it replaced can go

    with StopOnSignal() as stop:
        progress = Progress(log_every or kind.log_every, history, stop=stop, total=total)
        try:
            hooks = Run(
                progress=progress,
                stop=stop,
                resume=resume,
                save=save,
                save_every=save_every,
                watchers=watching | kind.watchers(config, watch or {}) | (watchers or {}),
            )
            result = kind.train(env, config, run=hooks)
        except TrainingDiverged as e:
            wall = wall_before + time.perf_counter() - t0
            run = e.result
            checkpoint.save(
                out / "checkpoint.npz", arrays_of(run.components), diverged=str(e), **header
            )
            forget_replaced()
            run_folder.write_history(
                out, agent, config, run, {"diverged": str(e)}, wall, env, evaluator
            )
            raise ValueError(
                f"training stopped: {e}. What was learned so far is in {out}/"
            ) from None
        wall = wall_before + time.perf_counter() - t0
        stop.doing = "training is over: finishing its evaluation and saving, then done"
        if result.snapshot is not None:
            arrays, meta = result.snapshot
            checkpoint.save(
                out / "checkpoint.npz", arrays, resume=meta, wall_seconds=wall, **header
            )
            forget_replaced()
            run_folder.write_history(
                out, agent, config, result, {"interrupted": True}, wall, env, evaluator
            )
            say(
                f"stopped after {result.env_steps} env steps; saved to {out}/. "
                f"Continue with: python -m qlearn train --resume {shlex.quote(str(out))}"
            )
            return 130
        # What the run needs to go on, packed before the evaluations step the env (a maze's
        # clock is env state); then which weights best.npz keeps, the best or the last.
        arrays, meta = hooks.pack()
        if evaluator is not None:
            evaluator.last_look(kind, result)
        returns = evaluate(
            kind.policy(result), env, config.eval_episodes, seed=config.seed + EVAL_SEED_OFFSET
        )
        metrics = {
            "eval_mean_return": float(returns.mean()),
            "eval_std_return": float(returns.std()),
            "eval_episodes": config.eval_episodes,
        }
        optimal = kind.optimal(env)  # the model's optimum, evaluated the same way
        noise = None
        if optimal is not None:
            best = evaluate(
                optimal, env, config.eval_episodes, seed=config.seed + EVAL_SEED_OFFSET
            )
            metrics["eval_optimal_mean_return"] = float(best.mean())
            # Only the first reset is shared: in a random world the later episodes differ
            # (they start from wherever the env's generator got to), so two means differ
            # by chance; two standard errors of their difference say by how much.
            noise = 2 * math.sqrt((returns.var() + best.var()) / config.eval_episodes)
        # Every final file is written under a temporary name first, then all are renamed,
        # the checkpoint that says "finished" last: until then the folder is the stopped
        # run it was (the last periodic checkpoint), after it the finished run, whole; a
        # full disk or a crash in between loses nothing. The finished checkpoint keeps the
        # state at its last step (`train --resume RUN --steps N` extends it).
        with checkpoint.StagedWrites() as files:
            run_folder.write_history(
                out, agent, config, result, metrics, wall, env, evaluator, files
            )
            checkpoint.save(
                out / "checkpoint.npz",
                arrays,
                resume=meta,
                finished=True,
                wall_seconds=wall,
                files=files,
                **header,
            )
        forget_replaced()
    say(evaluation_line(metrics, noise))
    say(
        f"wrote {out}/ (config.json, metrics.json, returns.csv, learning_curve.png, "
        f"checkpoint.npz{evaluations.written(evaluator)})"
    )
    for line in yardstick(agent, config):  # last: what the score above is to be read against
        say(line)
    return 0


def start(
    agent,
    config,
    out=None,
    overwrite=False,
    log_every=None,
    save_every=60.0,
    watchers=None,
    watch=None,
):
    """A new run: check the env, make the folder, write ``config.json``, train."""
    kind = agent_kind(agent)
    env = kind.make_env(config)  # fail on a bad env before any file
    kind.watchers(config, watch or {})  # and on a bad --snapshot-every
    with signals_held():
        out, replaced = run_folder.new_run_dir(
            out, agent=agent, env=config.env, seed=config.seed, overwrite=overwrite
        )
        try:
            say(f"training {agent} on {config.env} (seed {config.seed}) -> {out}")
            if replaced is not None:
                say(
                    f"note: the run that was in {out} is moved to {replaced} until this one "
                    "has its first checkpoint; if this one is killed before that, bring it "
                    f"back with: {run_folder.restore_command(out, replaced)}"
                )
            for note in kind.notes(config):
                say(f"note: {note}")
            run_folder.write_json(out / "config.json", {"agent": agent, **to_dict(config)})
            return train_and_save(
                agent,
                config,
                env,
                out,
                log_every,
                save_every=save_every,
                replaced=replaced,
                watchers=watchers,
                watch=watch,
            )
        except BaseException:  # failed before its first checkpoint: the old run goes back
            run_folder.put_back(out, replaced)
            raise


def resume(out, log_every=None, save_every=60.0, agent=None, overrides=None, watch=None):
    """Continue the stopped run in folder ``out`` exactly where it stopped, or extend a
    finished one. The config stored in the checkpoint is the truth; a ``config.json`` that
    disagrees is refused. ``overrides`` (``{field: value}``, from flags) may change only
    the budget (:func:`extended_config`); ``agent``, if given, must be the run's."""
    out, wanted = Path(out), agent
    if not (out / "checkpoint.npz").exists() and (out / "config.json").is_file():
        name = run_folder.read_json(out / "config.json").get("agent", "AGENT")
        raise ValueError(
            f"--resume {out}: no checkpoint yet (the run stopped before its first save, "
            f"which comes after --save-every seconds); start it again with: python -m qlearn "
            f"train {name} --config {out}/config.json --out {out} --overwrite"
        )
    path = out / "checkpoint.npz"
    arrays, header = checkpoint.load(path, expect=expected_arrays(path))
    agent, config = config_of(path, header)
    try:
        saved = run_folder.read_json(out / "config.json")
    except (OSError, ValueError) as e:
        raise ValueError(f"--resume {out}: not a run folder ({e})") from None
    # A setting qlearn gained after this run was made is in neither file: it has its default.
    stored = header.get("config") or {}
    newer = {k: v for k, v in to_dict(config).items() if k not in stored}
    differ = settings_differ(newer | saved, agent, config)
    if differ:
        raise ValueError(
            f"--resume {out}: config.json disagrees with the checkpoint on "
            f"{differ}; restore it or start a new run"
        )
    if wanted is not None and wanted != agent:
        raise ValueError(
            f"--resume {out} holds a {agent} run, not {wanted}; continue it with: "
            f"python -m qlearn train --resume {shlex.quote(str(out))}"
        )
    if "resume" not in header:
        raise ValueError(
            f"--resume {out}: that run finished before qlearn kept what extending it needs; "
            f"train a new run with the budget you want"
        )
    finished = run_folder.status(out)[0] == "done"
    before = config
    config = extended_config(out, agent, config, header["resume"], arrays, overrides or {})
    budget = agent_kind(agent).budget
    if finished and config == before:
        raise ValueError(
            f"--resume {out}: that run finished its {getattr(config, budget)} {budget}; to "
            f"train it longer, give more: python -m qlearn train --resume {out} --{budget} N"
        )
    env = agent_kind(agent).make_env(config)
    try:
        check_resume(
            header["resume"],
            arrays,
            n_actions=int(env.action_space.n),
            max_env_steps=getattr(before, "steps", None),
            max_episodes=getattr(before, "episodes", None),
        )
    except ValueError as e:
        raise checkpoint.CheckpointError(f"{path}: {e}") from None
    wall = header.get("wall_seconds", 0.0)
    if isinstance(wall, bool) or not isinstance(wall, (int, float)) or not 0 <= wall < math.inf:
        raise checkpoint.CheckpointError(f"{path}: wall_seconds={wall!r} must be a number >= 0")
    if config != before:
        say(
            f"extending {agent} on {config.env} (seed {config.seed}) in {out} from "
            f"{getattr(before, budget)} to {getattr(config, budget)} {budget}"
        )
        bound = agent_kind(agent).budget_bound(config)
        if bound:
            say(f"note: {bound}")
        run_folder.write_json(out / "config.json", {"agent": agent, **to_dict(config)})
    else:
        say(f"resuming {agent} on {config.env} (seed {config.seed}) in {out}")
    state = (arrays, header["resume"])
    try:
        return train_and_save(
            agent, config, env, out, log_every, state, wall, save_every=save_every, watch=watch
        )
    except ResumeError as e:
        raise checkpoint.CheckpointError(f"{path}: {e}") from None


def extended_config(out, agent, config, meta, arrays, overrides):
    """``config`` with the ``overrides`` a resumed run may take: a budget (``steps`` for
    DQN, ``episodes`` for tabular) larger than what was done. Any other setting would
    make the run so far one of different settings, so it is refused, in one line naming
    what can change. A value equal to the run's is no change."""
    kind = agent_kind(agent)
    budget = kind.budget
    changed = {k: v for k, v in overrides.items() if v != getattr(config, k)}
    refused = sorted(k for k in changed if k != budget)
    done = len(arrays["returns"]) if budget == "episodes" else int(meta["env_steps"])
    if refused:
        names = ", ".join(f"--{k.replace('_', '-')}" for k in refused)
        raise ValueError(
            f"--resume {out}: {names} cannot change in a resumed run (the run so far was "
            f"trained with its settings); what can: --{budget} (more than the {done} done), "
            f"--save-every, --log-every, --threads; for other settings start a new run"
        )
    if budget not in changed:
        return config
    if changed[budget] <= done:
        raise ValueError(
            f"--resume {out}: --{budget} {changed[budget]} must be more than the {done} "
            f"{budget} already done"
        )
    return from_dict(kind.config, to_dict(config) | {budget: changed[budget]})


def settings_differ(saved, agent, config):
    """The settings on which a run folder's ``config.json`` (``saved``, as read) and
    ``agent`` with ``config`` disagree, sorted; ``[]`` when it is theirs. Keys that
    ``config.json`` holds beyond ``agent`` and the config's fields are not compared, nor
    ``eval_every`` missing from a run made before it existed (it changes no training)."""
    mine = {"agent": agent, **to_dict(config)}
    saved = {"eval_every": mine.get("eval_every")} | saved
    return sorted(k for k, v in mine.items() if k not in saved or saved[k] != v)
