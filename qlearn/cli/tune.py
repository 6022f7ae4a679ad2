"""``python -m qlearn tune AGENT --env ENV --trials N --jobs J``: search for better settings.

    python -m qlearn tune dqn --env Acrobot-v1 --steps 50000 --trials 40 --jobs 2
    python -m qlearn tune tabular --env Taxi-v4 --trials 30 --out runs/tune-taxi
    python -m qlearn tune dqn --env Acrobot-v1 --trials 200 \\
        --storage postgresql://USER@HOST/DB        # the same command on every machine

Each trial trains an ordinary run folder ``OUT/trial_NNNN`` (its output in
``OUT/logs/``); the study is in ``OUT/study.db`` or ``--storage``. Any setting given as a
flag (``--steps 50000``, ``--double``) is fixed for every trial and leaves the search. The
end: ``OUT/best.json`` (``train AGENT --config OUT/best.json`` repeats the best trial),
``OUT/tune.md`` and Optuna's figures. :mod:`qlearn.tuning` holds the study's machinery.
"""

import json
import multiprocessing
import os
import signal
import socket
import time
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path
from types import SimpleNamespace

from qlearn import dqn, tabular
from qlearn.cli import experiment, flags
from qlearn.cli.agents import AGENTS
from qlearn.cli.terminal import say
from qlearn.harness.config import check_positive_int, to_dict
from qlearn.rollout import evaluate
from qlearn.tuning import need_optuna, report
from qlearn.tuning import study as studies
from qlearn.tuning.space import encode, searched, suggest

SPACES = {"tabular": tabular.SEARCH, "dqn": dqn.SEARCH}  # each declared beside its config
EVALUATIONS = 10  # greedy evaluations per trial for the pruner, at every tenth of the budget
PRUNE_EPISODES = 10  # episodes in each
PRUNE_SEED_OFFSET = 20_000  # their seeds: neither training's nor the final evaluation's


def add_command(sub, parser_class):
    tune = sub.add_parser(
        "tune",
        help="search for better settings with Optuna (the [tune] extra)",
        description="Search for better settings with Optuna's TPE sampler and a median "
        "pruner. Each trial trains an ordinary run folder OUT/trial_NNNN (its output in "
        "OUT/logs/); the study is the database OUT/study.db, or --storage URL, and the same "
        "command again continues it. A setting given as a flag (--steps 50000, --double) is "
        "fixed for every trial. At the end: OUT/best.json (train AGENT --config "
        "OUT/best.json repeats the best trial), OUT/tune.md and Optuna's figures.",
    )
    agents = tune.add_subparsers(
        dest="agent", metavar="AGENT", required=True, parser_class=parser_class
    )
    for name in SPACES:
        p = agents.add_parser(
            name,
            help=f"tune {name}",
            description=f"Other flags are fixed settings of every trial (as for train {name}).",
        )
        p.add_argument("--trials", type=int, default=20, help="trials in all [default: 20]")
        p.add_argument("--jobs", type=int, default=1, help="worker processes [default: 1]")
        p.add_argument("--out", help=f"study folder [default: runs/tune-{name}-ENV]")
        p.add_argument("--storage", help="a database URL [default: sqlite:///OUT/study.db]")
        p.add_argument("--study", help="the study's name [default: AGENT-ENV]")
        p.add_argument(
            "--seed",
            dest="study_seed",
            metavar="SEED",  # as the help names it, not the dest
            type=int,
            default=0,
            help="the study's seed: trial k trains with seed SEED + k [default: 0]",
        )
        p.add_argument("--no-prune", action="store_true", help="run every trial to the end")
        p.add_argument("--threads", type=int, metavar="N", help="BLAS threads per worker")
        flags.add_config_flags(p, AGENTS[name].config, skip=("seed",))
        p.set_defaults(func=cmd_tune, parser=p)


def cmd_tune(args):
    optuna = need_optuna()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    check_positive_int("--trials", args.trials)
    check_positive_int("--jobs", args.jobs)
    if args.study_seed < 0:
        raise ValueError(f"--seed {args.study_seed} must be an integer >= 0")
    kind = AGENTS[args.agent]
    fixed = flags.given(args, kind.config)
    base = experiment.resolve_config(args.agent, {}, fixed)  # a bad fixed value fails here
    space = searched(kind.config, SPACES[args.agent], fixed)
    out = Path(args.out or f"runs/tune-{args.agent}-{base.env.replace('/', '-')}")
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file, not a folder")
    (out / "logs").mkdir(parents=True, exist_ok=True)
    url = args.storage or f"sqlite:///{out / 'study.db'}"
    name = args.study or f"{args.agent}-{base.env}"
    storage = studies.open_storage(url)
    study = studies.load(storage, name, args.study_seed, prune=not args.no_prune)
    identity = {"agent": args.agent, "env": base.env, "fixed": fixed, "seed": args.study_seed}
    _same_study(study, identity, name, url)
    queued = studies.recover(study)
    if not study.get_trials(deepcopy=False):  # the recipe first: the search starts from it
        leftover = sorted(out.glob("trial_*"))
        if leftover:  # a trial would find its folder taken: refuse before any trial runs
            raise ValueError(
                f"--out {out} holds {leftover[0].name} and more of a study that is not "
                f"{name} in {url}; choose another --out (nothing was changed)"
            )
        study.enqueue_trial(encode(space, to_dict(base)), user_attrs={"recipe": True})
    plan = dict(
        agent=args.agent,
        fixed=fixed,
        space=space,
        url=url,
        name=name,
        seed=args.study_seed,
        trials=args.trials,
        out=str(out),
        prune=not args.no_prune,
        threads=args.threads,
    )
    running = len(study.get_trials(deepcopy=False, states=(_state("RUNNING"),)))
    remaining = args.trials - studies.done(study) - running
    say(
        f"study {name} in {url}: {studies.done(study)} of {args.trials} trials done"
        + (f", {queued} cut trial(s) queued again" if queued else "")
        + (f", {running} running elsewhere" if running else "")
        + (f"; {remaining} more on {min(args.jobs, remaining)} worker(s)" if remaining > 0 else "")
    )
    t0, code = time.perf_counter(), 0
    if remaining > 0:
        code = _run_workers(plan, remaining, min(args.jobs, remaining))
    best = report.write(out, study, args.agent, space, fixed, time.perf_counter() - t0)
    if best is not None:
        say(
            f"best: trial {best.number}, {best.value:.3f}. Repeat it: python -m qlearn train "
            f"{args.agent} --config {out / 'best.json'}; the study: {out / 'tune.md'}"
        )
    if code == 130:
        say("interrupted: the same command continues the study (cut trials run again)")
    return code


def _state(name):
    return getattr(need_optuna().trial.TrialState, name)


def _same_study(study, identity, name, url):
    """A study continues only with the command that began it."""
    saved = study.user_attrs.get("identity")
    if saved is None:
        study.set_user_attr("identity", identity)
        study.set_user_attr("env", identity["env"])
    elif saved != json.loads(json.dumps(identity)):
        differ = sorted(k for k in identity if saved.get(k) != identity[k])
        began = ", ".join(f"{k}={saved.get(k)!r}" for k in differ)
        raise ValueError(
            f"study {name} in {url} was begun with {began}; "
            "give the same settings to continue it, or another --study or --out"
        )


def _run_workers(plan, remaining, jobs):
    """``jobs`` worker processes (or this one, for one), sharing ``remaining`` trials."""
    quotas = [remaining // jobs + (i < remaining % jobs) for i in range(jobs)]
    if jobs == 1:
        return work(plan, 0, quotas[0])
    context = multiprocessing.get_context("spawn")
    workers = [context.Process(target=work, args=(plan, i, q)) for i, q in enumerate(quotas)]
    for w in workers:
        w.start()

    def forward(signum, frame):  # `kill PID` of this process stops every worker's trial
        for w in workers:
            if w.is_alive():
                os.kill(w.pid, signum)

    previous = signal.signal(signal.SIGTERM, forward)
    interrupted = False
    try:
        for w in workers:
            while w.is_alive():
                try:
                    w.join()
                except KeyboardInterrupt:  # the workers got it too: they save and stop
                    interrupted = True
    finally:
        signal.signal(signal.SIGTERM, previous)
    for i, w in enumerate(workers):
        if w.exitcode not in (0, 130):
            say(f"worker {i} ended with exit code {w.exitcode}; its trial runs again next time")
    return 130 if interrupted or any(w.exitcode == 130 for w in workers) else 0


def work(plan, worker, quota):
    """One worker: ``quota`` trials (fewer if the study is full), one after another."""
    optuna = need_optuna()
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    from qlearn.harness.threads import limit_blas_threads

    limit_blas_threads(plan["threads"])
    study = studies.load(
        studies.open_storage(plan["url"]), plan["name"], plan["seed"], worker, prune=plan["prune"]
    )
    full = optuna.study.MaxTrialsCallback(
        plan["trials"], states=(_state("COMPLETE"), _state("PRUNED"))
    )
    try:
        study.optimize(_objective(plan), n_trials=quota, callbacks=[full], catch=(ValueError,))
    except KeyboardInterrupt:
        return 130
    return 0


def _objective(plan):
    kind = AGENTS[plan["agent"]]
    out = Path(plan["out"])

    def objective(trial):
        optuna = need_optuna()
        for key, value in (("pid", os.getpid()), ("host", socket.gethostname())):
            trial.set_user_attr(key, value)
        number = studies.origin(trial)
        values = plan["fixed"] | suggest(trial, kind.config, plan["space"])
        config = experiment.resolve_config(
            plan["agent"], {}, values | {"seed": plan["seed"] + number}
        )
        folder = out / f"trial_{trial.number:04d}"
        trial.set_user_attr("run", str(folder))
        trial.set_user_attr("seed", config.seed)
        trial.set_user_attr("config", json.dumps(to_dict(config)))
        budget = getattr(config, kind.budget)
        clock = "env_steps" if kind.budget == "steps" else "episodes"
        env = kind.make_env(config)

        def greedy_score(run):  # the live agent, as a finished result would hold it
            policy = kind.policy(SimpleNamespace(q=run.agent, agent=run.agent))
            seed = config.seed + PRUNE_SEED_OFFSET
            return evaluate(policy, env, PRUNE_EPISODES, seed=seed).mean()

        pruning = studies.Pruning(
            trial, greedy_score, max(budget // EVALUATIONS, 1), clock, budget
        )
        t0, failure = time.perf_counter(), None
        with open(out / "logs" / f"{folder.name}.log", "w") as log:
            with redirect_stdout(log), redirect_stderr(log):
                try:
                    code = experiment.start(
                        plan["agent"],
                        config,
                        folder,
                        log_every=10**9,
                        watchers={"pruning": pruning},
                    )
                except ValueError as e:  # it diverged, or these settings cannot run
                    failure = e
        if failure is not None:  # failed for its settings: not queued again
            trial.set_user_attr("why", str(failure))
            say(f"trial {trial.number}: failed: {failure}")
            raise failure
        took = f"{time.perf_counter() - t0:.0f} s"
        if pruning.pruned_at is not None:
            at, score = pruning.scores[-1]
            where = clock.replace("_", " ")
            say(f"trial {trial.number}: pruned at {where} {at} ({score:.2f}), {took}")
            raise optuna.TrialPruned()
        if code == 130:
            studies.mark_cut(trial)
            say(f"trial {trial.number}: cut; it runs again when the study continues")
            raise KeyboardInterrupt
        score = json.loads((folder / "metrics.json").read_text())["eval_mean_return"]
        say(f"trial {trial.number}: {score:.3f} (seed {config.seed}, {took}) {folder}")
        return score

    return objective
