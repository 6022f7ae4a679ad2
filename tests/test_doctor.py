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


def test_a_fall_within_the_last_evaluations_spread_is_not_forgetting(healthy_tabular, tmp_path):
    # CartPole's recipe, seed 0: 500 at every evaluation, then 495.1 with a std of 10.0
    # over its 10 episodes (one episode short of 500): noise, not forgetting
    run = copy_run(healthy_tabular, tmp_path / "dip")
    rows = [(25_000 * i, 500.0, 0.0, 10) for i in range(1, 6)] + [(150_000, 495.1, 10.0, 10)]
    with open(run / "evaluations.csv", "w", newline="") as f:
        csv.writer(f).writerows([("step", "mean", "std", "episodes"), *rows])
    assert names(run) == []
    rows[-1] = (150_000, 495.1, 4.8, 10)  # the same fall, beyond its spread: it counts
    with open(run / "evaluations.csv", "w", newline="") as f:
        csv.writer(f).writerows([("step", "mean", "std", "episodes"), *rows])
    found = the_finding(run, "catastrophic forgetting")
    # the latest of the equal best evaluations, as best.npz keeps it
    assert found.shows == "the best evaluation scored 500 at env step 125000; the last, 495"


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


# Each finding's whole text, worked out by hand from the planted records, and each
# threshold on both of its sides: what a learner reads is the doctor's output.


def hand_references(tmp_path, monkeypatch, **scores):
    """Reference files made by hand under tmp_path/refs, one per ``recipe-env`` name, each
    3 seeds whose score at step t (100, 200, 300) is base + 10 seed + t / 100; the doctor
    reads them instead of the package's."""
    from qlearn.envs import references

    (tmp_path / "refs").mkdir()
    for name, base in scores.items():
        (tmp_path / "refs" / f"{name.replace('__', '+')}.csv").write_text(
            "# made by hand\nseed,step,mean,std,episodes\n"
            + "".join(
                f"{s},{t},{base + 10 * s + t / 100},0,5\n"
                for s in range(3)
                for t in (100, 200, 300)
            )
        )
    monkeypatch.setattr(
        doctor, "reference", lambda env, agent: references.reference(env, agent, tmp_path / "refs")
    )


def the_finding(folder, name):
    found = doctor.diagnose(folder)[1]
    assert [f.name for f in found] == [name], found
    return found[0]


def test_a_healthy_runs_report_is_its_line_its_percentiles_and_no_failure(tmp_path, monkeypatch):
    hand_references(tmp_path, monkeypatch, **{"dqn-CartPole-v1": 0.0})
    # the seeds score 1, 11, 21 at step 100; 2, 12, 22 at 200; 3, 13, 23 at 300
    run = dqn_run(tmp_path / "ok", evaluations=(5.0, 15.0, 30.0))
    assert doctor.report(run) == (
        "dqn on CartPole-v1 (seed 0), 5000 env steps, greedy score 200.00\n"
        "against the reference (3 seeds of the dqn recipe; made by hand), the percentile of "
        "its seeds beaten at each env step: 100: 33, 200: 67, 300: 100\n"
        "no failure this doctor knows of shows in the run's records"
    )


def test_env_steps_are_the_metrics_count_else_the_episodes_lengths_and_no_score(tmp_path):
    # 5030 steps: 100 episodes of 50, and 30 steps of one that never ended
    run = dqn_run(tmp_path / "cut", metrics={"env_steps": 5030})
    assert doctor.report(run).startswith("dqn on CartPole-v1 (seed 0), 5030 env steps, greedy")
    (run / "metrics.json").unlink()  # a run stopped before it wrote one: returns.csv's 5000
    first = doctor.report(run).splitlines()[0]
    assert first == "dqn on CartPole-v1 (seed 0), 5000 env steps"


def test_a_reference_without_evaluations_to_hold_against_it_says_so(tmp_path):
    run = dqn_run(tmp_path / "no-evals")
    (run / "evaluations.csv").unlink()
    assert doctor.diagnose(run)[0].evaluations is None
    line = doctor.report(run).splitlines()[1]
    assert line == "a reference for CartPole-v1, but the run has no evaluations.csv"


def test_a_checkpoint_of_an_unknown_agent_is_refused_naming_its_file(tmp_path):
    run = dqn_run(tmp_path / "odd")
    checkpoint.save(run / "checkpoint.npz", {}, agent="nope", env="x", config={})
    with pytest.raises(ValueError, match=f"^{run / 'checkpoint.npz'} holds agent='nope'"):
        doctor.read_records(run)


def test_a_checkpoint_without_a_loss_record_gets_no_learning_rate_finding(tmp_path):
    run = dqn_run(tmp_path / "no-losses")
    _, header = checkpoint.load(run / "checkpoint.npz")
    checkpoint.save(run / "checkpoint.npz", {}, **header)  # no "losses" array at all
    assert len(doctor.diagnose(run)[0].losses) == 0 and names(run) == []


def test_a_run_that_ended_at_learning_starts_took_no_gradient_step(tmp_path):
    # dqn.train updates at env step index >= learning_starts (counted from 0): the first
    # update comes in the 501st env step, so a run of 500 took none, a run of 501 one
    found = the_finding(
        dqn_run(tmp_path / "500", metrics={"env_steps": 500}),
        "training ended before learning_starts",
    )
    assert found.shows == (
        "the run took 500 env steps and learning starts after 500: no gradient step was taken"
    )
    assert found.change == "train for more --steps, or lower --learning-starts"
    assert names(dqn_run(tmp_path / "501", metrics={"env_steps": 501})) == []


def test_epsilon_at_one_half_when_the_budget_ends_never_decayed(tmp_path):
    found = the_finding(dqn_run(tmp_path / "half", epsilon="0.5"), "epsilon never decayed")
    assert found.shows == (
        "epsilon is still 0.50 at the budget's last step 5000: the replay holds mostly "
        "random play, and the training returns are of a random policy"
    )
    assert found.change == (
        "let epsilon fall within the budget, e.g. --epsilon 'linear(1.0, 0.05, N)' with N "
        "a tenth to a third of --steps"
    )
    assert names(dqn_run(tmp_path / "less", epsilon="0.49")) == []


def test_epsilon_at_its_floor_at_learning_starts_reads_its_values(tmp_path):
    # linear(1.0, 0.05, 300): at its floor 0.05 from step 300, before learning starts at 500
    found = the_finding(
        dqn_run(tmp_path / "early", epsilon="linear(1.0, 0.05, 300)"),
        "epsilon decayed before anything was learned",
    )
    assert found.shows == (
        "epsilon was already 0.050 (its floor 0.050) at learning_starts = 500: exploration "
        "was over before the first update"
    )
    assert found.change == "make epsilon's schedule last well beyond --learning-starts"


@pytest.mark.parametrize(
    "epsilon, learning_starts, at_floor",
    [
        ("linear(0.5, 0.1, 1000)", 960, True),  # 0.116: 4% of the fall 0.4 above the floor
        ("linear(0.5, 0.1, 1000)", 940, False),  # 0.124: 6% above, still exploring
        ("linear(0.9, 0.1, 100)", 95, True),  # 0.14: 5% of 0.8 exactly (so in floats too)
        ("linear(1.0, 0.05, 1)", 1, True),  # at the floor from step 1, learning from step 1
        ("linear(0.1, 0.0, 300)", 500, True),  # a fall of 0.1 is a fall
        ("linear(0.1, 0.01, 300)", 500, False),  # 0.09 is not: epsilon barely moved
    ],
)
def test_epsilon_within_five_percent_of_its_fall_above_the_floor_is_at_it(
    tmp_path, epsilon, learning_starts, at_floor
):
    run = dqn_run(tmp_path / "eps", epsilon=epsilon, learning_starts=learning_starts)
    assert names(run) == (["epsilon decayed before anything was learned"] if at_floor else [])


def test_a_diverged_run_is_told_what_diverged_and_to_lower_the_learning_rate(tmp_path):
    run = dqn_run(tmp_path / "nan", metrics={"diverged": "the loss became nan at step 7"})
    found = the_finding(run, "the learning rate too high: the run diverged")
    assert found.shows == "the loss became nan at step 7"
    assert (
        found.change == "lower --lr (a third, then a tenth), or use --loss huber and --grad-clip"
    )


def spiked(n, at, height, base=1.0):
    losses = np.full(n, base)
    losses[at] = height
    return losses


def test_a_loss_spike_is_named_with_its_height_its_step_and_its_ratio_to_the_median(tmp_path):
    losses = np.full(2000, 2.0)
    losses[1000:1020] = 1e5  # the 51st of 100 windows of 20 steps
    found = the_finding(
        dqn_run(tmp_path / "spike", losses=losses), "the learning rate too high: the loss spiked"
    )
    assert found.shows == (
        "the loss rose to 1e+05 around gradient step 1000, 50000 times its median 2"
    )
    assert found.change == "lower --lr, or use --loss huber and --grad-clip"


@pytest.mark.parametrize(
    "losses, shows",
    [
        (
            spiked(100, 50, 101.0),
            "the loss rose to 101 around gradient step 50, 101 times its median 1",
        ),
        (
            spiked(150, 20, 1e3),
            "the loss rose to 1e+03 around gradient step 20, 1000 times its median 1",
        ),
        (spiked(99, 50, 1e5), None),  # fewer than 100 losses: too few windows to tell
        (spiked(100, 50, 100.0), None),  # 100 times the median is not more than 100 times
        (spiked(2000, 50, 300.0, base=2.0), None),  # one window of 20: 16.9, 8.5 times 2
        (spiked(100, 50, 150.0, base=2.0), None),  # 75 times the median 2
        (spiked(100, 50, 1.0, base=0.0), None),  # a median of 0: no scale to spike against
    ],
)
def test_a_spike_is_a_window_more_than_100_times_the_median_window(tmp_path, losses, shows):
    found = [f.shows for f in doctor.diagnose(dqn_run(tmp_path / "l", losses=losses))[1]]
    assert found == ([] if shows is None else [shows])


class Corridor:
    """A stand-in env: one step for each of ``rewards``, paying it, then terminated; the
    observation is ``10 * seed + t``; every reset's seed is kept in ``seeds``."""

    def __init__(self, rewards):
        self.rewards, self.seeds = list(rewards), []

    def reset(self, seed=None):
        self.seeds.append(seed)
        self.seed, self.t = seed, 0
        return 10 * seed, {}

    def step(self, action):
        reward, self.t = self.rewards[self.t], self.t + 1
        return 10 * self.seed + self.t, reward, self.t == len(self.rewards), False, {}


def test_the_greedy_episodes_q_is_the_max_and_its_return_is_discounted_from_each_step():
    env = Corridor([1.0, 2.0, 3.0])
    qs, to_go = doctor.greedy_q_and_returns(
        lambda obs: 0, lambda obs: np.array([obs - 1.0, float(obs)]), env, 0.5, 7, horizon=2
    )
    assert env.seeds == [7]
    assert qs == [70.0, 71.0]  # max Q at the first two states, 10 * 7 + t
    # G_2 = 3, G_1 = 2 + 0.5 * 3 = 3.5, G_0 = 1 + 0.5 * 3.5 = 2.75: the first two kept
    assert to_go == [2.75, 3.5]


def planted_agent(monkeypatch, length, reward, q):
    """doctor.load_agent gives a greedy agent whose Q is ``q`` everywhere, on a Corridor."""
    env = Corridor([reward] * length)
    monkeypatch.setattr(
        doctor, "load_agent", lambda folder: (lambda obs: 0, env, {}, lambda obs: np.array([q]))
    )
    return env


def test_overestimation_is_q_against_the_return_earned_over_100_steps_of_5_episodes(
    tmp_path, monkeypatch
):
    env = planted_agent(monkeypatch, length=101, reward=1.0, q=10.0)
    run = dqn_run(tmp_path / "over", gamma=0.5, seed=3)
    found = the_finding(run, "Q-values far above the returns earned (overestimation)")
    assert env.seeds == [10_003, 10_004, 10_005, 10_006, 10_007]  # seed + 10000 + i
    # the return earned from step t of 101 steps of reward 1: the sum of 0.5^k, k < 101 - t,
    # at the first 100 steps only (1.99 on average; with step 100 too, 1.98)
    g = np.mean([sum(0.5**k for k in range(101 - t)) for t in range(100)])
    assert f"{g:.3g}" == "1.99"
    assert found.shows == (
        "along 5 greedy episodes the agent predicts Q = 10 on average, and the discounted "
        "return it earns from there is 1.99"
    )
    assert found.change == (
        "try --double (Double DQN), a slower target (--target-update-every, --tau), or a "
        "lower --lr"
    )


@pytest.mark.parametrize(
    "reward, q, over",
    [
        (1.0, 2.5, False),  # 0.51 above a return of 1.99: not half of it
        (1.0, 3.0, True),  # 1.01 above 1.99: more than half
        (0.0, 0.5, False),  # a return of 0: Q is held against at least 1; 0.5 is not above
        (0.0, 0.75, True),  # 0.75 is
    ],
)
def test_q_more_than_half_the_return_above_it_is_overestimation(
    tmp_path, monkeypatch, reward, q, over
):
    planted_agent(monkeypatch, length=101, reward=reward, q=q)
    found = names(dqn_run(tmp_path / "q", gamma=0.5))
    assert found == (["Q-values far above the returns earned (overestimation)"] if over else [])


def minus_one_a_step(run, lengths, others=()):
    """returns.csv of episodes that pay -1 a step, but those in ``others``, which pay 0."""
    returns = [0.0 if i in others else -float(n) for i, n in enumerate(lengths)]
    run_folder.write_returns_csv(run / "returns.csv", returns, lengths)


def test_gammas_horizon_finding_reads_the_episode_length_and_the_gamma_that_fits(tmp_path):
    run = dqn_run(tmp_path / "h", gamma=0.9)
    minus_one_a_step(run, [100] * 50)
    found = the_finding(run, "gamma's horizon too short for the reward")
    assert found.shows == (  # 0.9^100 = exp(100 ln 0.9) = exp(-10.54) = 2.66e-05
        "every step pays -1 and the last episodes last 100 steps (median), but gamma = 0.9 "
        "looks about 10 steps ahead: ending an episode sooner counts gamma^100 = 2.7e-05 "
        "from its start"
    )
    assert found.change == "raise --gamma towards 0.990 (a horizon of the episode length)"


@pytest.mark.parametrize(
    "lengths, others, short",
    [
        ([12] * 50, (), False),  # gamma 0.75 looks 1 / 0.25 = 4 steps ahead: 3 horizons
        ([13] * 50, (), True),  # more than 3 horizons
        ([13] * 50, range(45), True),  # only the last tenth, 5 of 50, is read
        ([13] * 50, (45,), False),  # and all of it
        ([13] * 5, range(4), True),  # the last tenth of 5 episodes is the last one
    ],
)
def test_minus_one_a_step_in_the_last_tenth_over_3_horizons_is_too_short(
    tmp_path, lengths, others, short
):
    run = dqn_run(tmp_path / "h", gamma=0.75)
    minus_one_a_step(run, lengths, others)
    assert names(run) == (["gamma's horizon too short for the reward"] if short else [])


def test_forgetting_names_the_best_evaluation_its_step_and_the_last(healthy_tabular, tmp_path):
    run = copy_run(healthy_tabular, tmp_path / "forgot")
    write_evaluations(run, [-20.0, -3.0, -18.0])  # at env steps 100, 200, 300
    found = the_finding(run, "catastrophic forgetting")
    assert found.shows == "the best evaluation scored -3 at env step 200; the last, -18"
    assert found.change == (
        "keep the best weights (evaluate --best, play --best: best.npz), and lower --lr "
        "or let it decay (--lr 'linear(A, A/10, STEPS)')"
    )
    write_evaluations(run, [-20.0, -4.0, -12.0])  # exactly half-way back: not more
    assert names(run) == []
    write_evaluations(run, [0.0, 1.0, 0.1])  # 0.9 of a range of 1: it is the fraction
    assert names(run) == ["catastrophic forgetting"]


def test_below_every_seed_at_the_last_two_evaluations_is_a_finding_from_where_it_began(
    tmp_path, monkeypatch
):
    hand_references(tmp_path, monkeypatch, **{"dqn-CartPole-v1": 0.0})
    # the seeds score 1, 11, 21 at step 100; 2, 12, 22 at 200; 3, 13, 23 at 300
    found = the_finding(
        dqn_run(tmp_path / "all", evaluations=(0.5, 1.5)), "below every reference seed"
    )
    assert found.shows == (
        "from env step 100 on, every evaluation scored below all 3 seeds of the recipe's reference"
    )
    assert found.change == (
        "compare the run's settings with the recipe's (python -m qlearn train dqn --env "
        "CartPole-v1 starts from it); a bug or a setting, not bad luck"
    )
    assert names(dqn_run(tmp_path / "one", evaluations=(0.5,))) == []  # one is too few
    assert names(dqn_run(tmp_path / "dip", evaluations=(0.0, 2.5, 2.0))) == []  # one dip


def tabular_run(folder, env, evaluations):
    """A hand-made tabular run folder: its records only (no Q-table to load)."""
    from qlearn.tabular import TabularConfig

    folder.mkdir()
    config = TabularConfig(env=env)
    losses = {"losses": np.zeros(0)}
    checkpoint.save(
        folder / "checkpoint.npz", losses, agent="tabular", env=env, config=to_dict(config)
    )
    run_folder.write_json(folder / "config.json", {"agent": "tabular", **to_dict(config)})
    run_folder.write_returns_csv(folder / "returns.csv", [-13.0], [13])
    write_evaluations(folder, evaluations)
    return folder


def test_below_its_reference_a_run_is_pointed_at_its_own_recipe_with_its_head(
    tmp_path, monkeypatch
):
    hand_references(
        tmp_path, monkeypatch, **{"dqn__qr-CartPole-v1": 0.0, "tabular-CliffWalking-v1": 0.0}
    )
    qr = dqn_run(tmp_path / "qr", evaluations=(0.5, 1.5, 2.5), distributional="qr")
    assert the_finding(qr, "below every reference seed").change.startswith(
        "compare the run's settings with the recipe's (python -m qlearn train dqn --env "
        "CartPole-v1 --distributional qr starts from it)"
    )
    table = tabular_run(tmp_path / "table", "CliffWalking-v1", (0.5, 1.5, 2.5))
    assert the_finding(table, "below every reference seed").change.startswith(
        "compare the run's settings with the recipe's (python -m qlearn train tabular --env "
        "CliffWalking-v1 starts from it)"
    )


def test_doctor_says_what_it_reads_and_refuses_a_flag_it_does_not_know(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit:
        commands.main(["-h"])
    assert exit.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "doctor what a run's records say about why it does (not) learn" in out
    with pytest.raises(SystemExit) as exit:
        commands.main(["doctor", "-h"])
    assert exit.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert out == (
        "usage: python -m qlearn doctor [-h] run Read a run folder's records and name the "
        "common failures seen in them (training ended before learning_starts, epsilon, the "
        "learning rate, overestimation, gamma's horizon, forgetting), each with what to "
        "change. positional arguments: run a run folder options: -h, --help show this help "
        "message and exit"
    )
    with pytest.raises(SystemExit) as exit:
        commands.main(["doctor", str(dqn_run(tmp_path / "ok")), "--bogus"])
    assert exit.value.code == 2
    err = capsys.readouterr().err
    assert "unrecognized arguments: --bogus (see: python -m qlearn doctor --help)" in err
