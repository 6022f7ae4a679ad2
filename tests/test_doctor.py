"""qlearn/cli/doctor.py: each diagnosis found in a run planted to show it, and in no
healthy run: a real tabular run, and a hand-made DQN run whose records are all in order."""

import csv

import numpy as np
import pytest

from qlearn.cli import commands, doctor, experiment, run_folder
from qlearn.dqn import DQNConfig
from qlearn.harness import checkpoint
from qlearn.harness.config import to_dict

ARM = {"width": 4, "height": 3, "start": [0, 0], "target": [3, 2]}
TABULAR = dict(env="qlearn/RobotArm-v0", env_kwargs=ARM, episodes=200, eval_every=20)


@pytest.fixture(scope="module")
def healthy_tabular(tmp_path_factory):
    out = tmp_path_factory.mktemp("doctor") / "tabular"
    config = experiment.resolve_config("tabular", flags=TABULAR)
    assert experiment.start("tabular", config, out=out) == 0
    return out


def names(folder):
    return [f.name for f in doctor.diagnose(folder)[1]]


def copy_run(src, dst):
    dst.mkdir()
    for f in src.iterdir():
        (dst / f.name).write_bytes(f.read_bytes())
    return dst


def write_evaluations(folder, means):
    with open(folder / "evaluations.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step", "mean", "std", "episodes"])
        for i, m in enumerate(means, start=1):
            w.writerow([100 * i, m, 0.0, 5])


def test_a_healthy_tabular_run_gets_no_diagnosis(healthy_tabular, capsys):
    assert names(healthy_tabular) == []
    assert commands.main(["doctor", str(healthy_tabular)]) == 0
    out = capsys.readouterr().out
    assert "no reference for the tabular recipe on qlearn/RobotArm-v0 with {" in out  # not its env
    assert "diagnoses only" in out
    assert "no failure this doctor knows of" in out


def test_forgetting_is_the_last_evaluation_far_below_the_best(healthy_tabular, tmp_path):
    run = copy_run(healthy_tabular, tmp_path / "forgot")
    write_evaluations(run, [-20.0, -3.0, -18.0])  # fell 15 of the 17 from best to worst
    assert names(run) == ["catastrophic forgetting"]
    write_evaluations(run, [-20.0, -3.0, -10.0])  # 7 of 17: less than half-way
    assert names(run) == []


def test_q_values_far_above_the_returns_earned_are_overestimation(healthy_tabular, tmp_path):
    run = copy_run(healthy_tabular, tmp_path / "over")
    arrays, header = checkpoint.load(run / "checkpoint.npz")
    arrays["q"] = arrays["q"] + 50.0  # every Q-value 50 above what the policy earns
    checkpoint.save(run / "checkpoint.npz", arrays, **header)
    assert names(run) == ["Q-values far above the returns earned (overestimation)"]


def test_minus_one_per_step_over_many_horizons_of_gamma(healthy_tabular, tmp_path):
    run = copy_run(healthy_tabular, tmp_path / "horizon")
    lengths = [100] * 50  # gamma 0.9 (the run's) looks ~10 steps ahead
    run_folder.write_returns_csv(run / "returns.csv", [-float(n) for n in lengths], lengths)
    assert names(run) == ["gamma's horizon too short for the reward"]
    lengths = [25] * 50  # 2.5 horizons: not flagged
    run_folder.write_returns_csv(run / "returns.csv", [-float(n) for n in lengths], lengths)
    assert names(run) == []


HEALTHY_DQN = dict(steps=5000, learning_starts=500, epsilon="linear(1.0, 0.05, 2000)")


def dqn_run(folder, losses=None, metrics=None, evaluations=(10.0, 100.0, 200.0), **settings):
    """A hand-made DQN run folder: its records only (no loadable agent)."""
    folder.mkdir()
    config = DQNConfig(**HEALTHY_DQN | settings)
    rng = np.random.default_rng(0)
    if losses is None:
        losses = rng.lognormal(0.0, 0.5, size=2000)  # noisy but steady
    checkpoint.save(
        folder / "checkpoint.npz",
        {"losses": np.asarray(losses, float)},
        agent="dqn",
        env=config.env,
        config=to_dict(config),
    )
    run_folder.write_json(folder / "config.json", {"agent": "dqn", **to_dict(config)})
    steps = (metrics or {}).get("env_steps", config.steps)
    lengths = [50] * (steps // 50)
    run_folder.write_returns_csv(folder / "returns.csv", [50.0] * len(lengths), lengths)
    base = {"eval_mean_return": 200.0, "eval_std_return": 0.0, "eval_episodes": 5}
    run_folder.write_json(folder / "metrics.json", base | {"env_steps": steps} | (metrics or {}))
    write_evaluations(folder, evaluations)
    return folder


def test_a_healthy_dqn_run_gets_no_diagnosis(tmp_path):
    assert names(dqn_run(tmp_path / "ok")) == []


@pytest.mark.parametrize(
    "planted, finding",
    [
        (dict(metrics={"env_steps": 400}), "training ended before learning_starts"),
        (dict(epsilon="0.9"), "epsilon never decayed"),
        (dict(epsilon="linear(1.0, 0.05, 300)"), "epsilon decayed before anything was learned"),
        (dict(losses=np.r_[np.ones(1000), [1e5] * 10, np.ones(990)]), "the loss spiked"),
        (dict(metrics={"diverged": "the loss became nan"}), "the run diverged"),
    ],
)
def test_each_planted_dqn_failure_is_named_and_only_it(tmp_path, planted, finding):
    found = names(dqn_run(tmp_path / "planted", **planted))
    assert len(found) == 1 and finding in found[0], found


def test_a_folder_that_holds_no_run_is_one_line(tmp_path, capsys):
    assert commands.main(["doctor", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "holds no run" in err and "Traceback" not in err, err


def test_below_every_reference_seed_from_a_step_on_is_a_finding(tmp_path, monkeypatch):
    from qlearn.envs import references

    (tmp_path / "refs").mkdir()
    (tmp_path / "refs" / "dqn-CartPole-v1.csv").write_text(
        "# made by hand\nseed,step,mean,std,episodes\n"
        + "".join(f"{s},{t},{10 * s + t / 100},0,5\n" for s in range(3) for t in (100, 200, 300))
    )
    monkeypatch.setattr(
        doctor, "reference", lambda env, agent: references.reference(env, agent, tmp_path / "refs")
    )
    # the reference seeds score 1, 11, 21 at step 100, then 2, 12, 22 and 3, 13, 23
    run = dqn_run(tmp_path / "low", evaluations=(1.5, 1.6, 2.5))  # below all from step 200
    found = doctor.diagnose(run)[1]
    assert [f.name for f in found] == ["below every reference seed"], found
    assert "from env step 200 on" in found[0].shows
    assert "100: 33, 200: 0, 300: 0" in doctor.report(run)  # 1.5 beats 1 of the 3 seeds
    assert names(dqn_run(tmp_path / "ok", evaluations=(5.0, 15.0, 30.0))) == []


def test_a_dqn_cartpole_run_is_placed_against_the_stored_reference(tmp_path):
    from qlearn.envs.references import reference

    ref = reference("CartPole-v1", "dqn")  # benchmarks/references.py's, in the package
    steps = ref.steps[0][-3:]  # the recipe's last three evaluation steps
    run = dqn_run(tmp_path / "low")
    low = min(np.nanmin(ref.at(s)) for s in steps) - 1.0  # below every reference seed
    with open(run / "evaluations.csv", "w", newline="") as f:
        rows = [["step", "mean", "std", "episodes"]] + [[int(s), low, 0.0, 2] for s in steps]
        csv.writer(f).writerows(rows)
    found = doctor.diagnose(run)[1]
    assert [f.name for f in found] == ["below every reference seed"], found
    text = doctor.report(run)
    assert f"{len(ref.seeds)} seeds of the dqn recipe; dqn recipe on CartPole-v1" in text, text


def test_a_distributional_run_is_held_against_its_heads_recipe_and_rainbow_against_none(
    tmp_path, monkeypatch
):
    from qlearn.envs import references

    (tmp_path / "refs").mkdir()
    for recipe, score in (("dqn", 400.0), ("dqn+qr", 100.0)):  # the QR reference is lower
        (tmp_path / "refs" / f"{recipe}-CartPole-v1.csv").write_text(
            f"# {recipe} by hand\nseed,step,mean,std,episodes\n"
            + "".join(f"{s},{t},{score + s},0,5\n" for s in range(3) for t in (100, 200, 300))
        )
    monkeypatch.setattr(
        doctor, "reference", lambda env, agent: references.reference(env, agent, tmp_path / "refs")
    )
    qr = dqn_run(tmp_path / "qr", evaluations=(150.0, 150.0, 150.0), distributional="qr")
    assert "3 seeds of the dqn+qr recipe; dqn+qr by hand" in doctor.report(qr)
    assert names(qr) == []  # above every QR seed, though below every plain DQN seed
    plain = dqn_run(tmp_path / "plain", evaluations=(150.0, 150.0, 150.0))
    assert names(plain) == ["below every reference seed"]
    rainbow = dqn_run(
        tmp_path / "rainbow",
        rainbow=True,
        double=True,
        noisy=True,
        epsilon="0",
        distributional="c51",
    )
    assert "no reference for a Rainbow run: diagnoses only" in doctor.report(rainbow)


def test_overestimation_in_a_linear_run_names_the_linear_learners_own_settings(tmp_path):
    # Mountain Car's w = 0 is optimistic on purpose: the advice is the linear learner's
    # (its q_init, more episodes), not DQN's target network or Double DQN
    out = tmp_path / "lin"
    assert commands.main(["train", "linear", "--episodes", "2", "--out", str(out)]) == 0
    found = doctor.diagnose(out)[1]
    over = [f for f in found if "overestimation" in f.name]
    assert over and "--q-init" in over[0].change and "--double" not in over[0].change, found


def test_a_run_stopped_before_its_first_episode_ended_has_no_horizon_to_judge(tmp_path):
    # no row in returns.csv: no episode length to hold against gamma's horizon (the median
    # of no lengths is NaN, which once read as "the last episodes last nan steps")
    run = dqn_run(tmp_path / "cut", metrics={"env_steps": 30})
    run_folder.write_returns_csv(run / "returns.csv", [], [])
    assert names(run) == ["training ended before learning_starts"]
