"""qlearn/tuning/report.py: what a study leaves, from a study made by hand (no training)."""

import datetime
import json
import re
import time

import pytest

optuna = pytest.importorskip("optuna", reason="tune needs the [tune] extra (Optuna)")

from qlearn.tuning import report  # noqa: E402


def made_study(values):
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.RandomSampler(0))
    study.set_user_attr("env", "Toy-v0")
    for i, value in enumerate(values):
        trial = study.ask({"alpha": optuna.distributions.FloatDistribution(0.01, 1.0)})
        trial.set_user_attr("config", json.dumps({"env": "Toy-v0", "seed": i}))
        trial.set_user_attr("seed", i)
        if value is None:
            study.tell(trial, state=optuna.trial.TrialState.PRUNED)
        else:
            study.tell(trial, value)
    return study


def test_best_json_is_the_highest_trials_config_and_tune_md_ranks_the_trials(tmp_path):
    study = made_study([3.0, 7.5, None, 5.0])
    best = report.write(tmp_path, study, "tabular", {"alpha": ("log", 0.01, 1.0)}, {}, 12.0)
    assert best.number == 1 and best.value == 7.5
    assert json.loads((tmp_path / "best.json").read_text()) == {
        "agent": "tabular",
        "env": "Toy-v0",
        "seed": 1,
    }
    text = (tmp_path / "tune.md").read_text()
    assert "Trials: 3 complete, 1 pruned." in text and "this command ran 12 s" in text
    rows = [line for line in text.splitlines() if line.startswith("| ") and "|---" not in line]
    ranked = [row.split(" | ")[0] for row in rows[1:4]]
    assert ranked == ["| 1", "| 3", "| 0"], rows  # best first
    assert "`best.json` is trial 1's config" in text
    assert "| alpha | log [0.01, 1.0] |" in text
    for name in report.FIGURES:  # Optuna's figures, drawn without a display
        assert (tmp_path / f"{name}.png").stat().st_size > 1000, name


def test_a_study_with_no_finished_trial_writes_tune_md_but_no_best_json(tmp_path):
    study = made_study([None])
    assert report.write(tmp_path, study, "dqn", {}, {"steps": 5}, 1.0) is None
    assert not (tmp_path / "best.json").exists()
    text = (tmp_path / "tune.md").read_text()
    assert "Trials: 1 pruned." in text and "| steps | fixed at 5 |" in text
    assert not list(tmp_path.glob("*.png"))  # nothing to draw from no finished trial


def frozen(number, value, alpha, hidden, seconds, host):
    """A trial as a study keeps it, with its own start and end times."""
    start = datetime.datetime(2026, 12, 21, 10, 0, 0)
    state = optuna.trial.TrialState
    return optuna.trial.FrozenTrial(
        number=number,
        state=state.PRUNED if value is None else state.COMPLETE,
        value=value,
        datetime_start=start,
        datetime_complete=start + datetime.timedelta(seconds=seconds),
        params={"alpha": alpha, "hidden": hidden},
        distributions={
            "alpha": optuna.distributions.FloatDistribution(0.01, 1.0, log=True),
            "hidden": optuna.distributions.CategoricalDistribution(["[64]", "[64, 64]"]),
        },
        user_attrs={
            "config": json.dumps({"env": "Toy-v0", "seed": number}),
            "seed": number,
            "run": f"runs/t{number}",
            "host": host,
        },
        system_attrs={},
        intermediate_values={},
        trial_id=number,
    )


TRIALS = [  # number, score (None: pruned), alpha, hidden, seconds, host
    (0, 3.0, 0.123456, "[64]", 10.0, "h1"),
    (1, 7.5, 0.5, "[64, 64]", 20.4, "h2"),
    (2, None, 0.2, "[64]", 5.0, "h1"),
    (3, 1.0, 0.01, "[64]", 1.0, "h1"),
    (4, 5.25, 0.9, "[64, 64]", 1.0, "h2"),
    (5, 2.0, 0.3, "[64]", 1.0, "h2"),
    (6, 6.0, 0.05, "[64, 64]", 1.0, "h1"),
]

TUNE_MD = """\
# Study s1: tabular on Toy-v0

Written 2026-12-21 12:00:00. Trials: 6 complete, 1 pruned, 1 running. Time in trials: 39 s \
(all workers); this command ran 12 s.

## Best trials

| trial | score | seed | settings | run folder |
|---|---|---|---|---|
| 1 | 7.500 | 1 | alpha=0.5, hidden=[64, 64] | runs/t1 (h2) |
| 6 | 6.000 | 6 | alpha=0.05, hidden=[64, 64] | runs/t6 (h1) |
| 4 | 5.250 | 4 | alpha=0.9, hidden=[64, 64] | runs/t4 (h2) |
| 0 | 3.000 | 0 | alpha=0.1235, hidden=[64] | runs/t0 (h1) |
| 5 | 2.000 | 5 | alpha=0.3, hidden=[64] | runs/t5 (h2) |

`best.json` is trial 1's config. Its score was measured on the seed it was chosen on, after \
many trials: expect less on fresh seeds. Re-run it on seeds no trial used before you believe \
it: `python -m qlearn train tabular --config best.json --seed S` for a few new S.

## The search space

| setting | searched over |
|---|---|
| alpha | log [0.01, 1.0] |
| hidden | choice [[64], [64, 64]] |
| gamma | fixed at 0.9 |
| steps | fixed at 5 |

## Parameter importances (Optuna's fANOVA)

| setting | importance |
|---|---|
"""


def test_tune_md_is_the_tally_the_five_best_trials_the_space_and_the_figures_line_by_line(
    tmp_path, monkeypatch
):
    # eight trials by hand: 6 complete, 1 pruned, 39.4 s in all, and one still running (no
    # end time: not counted in the time); the five best by score, alpha to 4 significant
    # digits; the figures drawn are listed (drawing them is test_best_json_...'s: seconds)
    study = optuna.create_study(study_name="s1", direction="maximize")
    study.set_user_attr("env", "Toy-v0")
    for row in TRIALS:
        study.add_trial(frozen(*row))
    study.ask()  # a trial under way
    real = time.strftime  # the clock stopped at noon, the format the module's own
    noon = (2026, 12, 21, 12, 0, 0, 0, 355, 0)
    monkeypatch.setattr(report.time, "strftime", lambda fmt: real(fmt, noon))
    monkeypatch.setattr(report, "_figures", lambda out, study, finished: ["param_importances"])
    space = {"alpha": ("log", 0.01, 1.0), "hidden": ("choice", ([64], [64, 64]))}
    best = report.write(tmp_path, study, "tabular", space, {"steps": 5, "gamma": 0.9}, 12.0)
    assert best.number == 1
    assert (tmp_path / "best.json").read_text() == (
        '{\n  "agent": "tabular",\n  "env": "Toy-v0",\n  "seed": 1\n}\n'
    )
    text = (tmp_path / "tune.md").read_text()
    assert text.startswith(TUNE_MD), text
    rest = text[len(TUNE_MD) :].splitlines()
    assert sorted(line.split(" | ")[0] for line in rest[:2]) == ["| alpha", "| hidden"]
    assert all(re.fullmatch(r"\| \w+ \| \d\.\d{3} \|", line) for line in rest[:2]), rest
    assert rest[2:] == ["", "## Figures", "", "![param importances](param_importances.png)"]


def test_importances_need_two_finished_trials_and_two_are_enough():
    study = optuna.create_study(direction="maximize")
    for row in TRIALS[:2]:
        study.add_trial(frozen(*row[:3], "[64]", *row[4:]))  # alpha alone varies
    finished = study.get_trials()
    assert len(finished) == 2
    ranked = report.importances(study, finished)
    assert set(ranked) == {"alpha", "hidden"} and sum(ranked.values()) == pytest.approx(1.0)
    assert report.importances(study, finished[:1]) == {}


def test_a_study_that_never_named_its_env_is_titled_with_a_question_mark(tmp_path):
    study = optuna.create_study(study_name="s2", direction="maximize")
    report.write(tmp_path, study, "dqn", {}, {}, 1.0)
    assert (tmp_path / "tune.md").read_text().splitlines()[0] == "# Study s2: dqn on ?"
