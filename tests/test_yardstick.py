"""qlearn/cli/yardstick.py: the lines a run ends with, against gymnasium's registered
thresholds and the scores measured in benchmarks/README.md."""

import re
from dataclasses import replace
from pathlib import Path

from qlearn.cli.experiment import resolve_config
from qlearn.cli.yardstick import evaluation_line, yardstick
from qlearn.envs.recipes import C51, DQN, HEAD_SCORES, LINEAR, QR_DQN, SCORES, TABULAR


def test_a_short_run_is_told_the_solved_line_and_what_the_recipe_scored_at_its_budget():
    config = resolve_config("dqn", flags={"env": "Acrobot-v1", "steps": 20_000})
    assert yardstick("dqn", config) == [
        # gymnasium's Acrobot-v1 registers reward_threshold=-100 (its docs: "solved")
        "solved: -100 (gymnasium's reward_threshold for Acrobot-v1)",
        "this run trained 20000 env steps; the Acrobot-v1 recipe trains 100000 and scored "
        "a median of -78.3 (worst -81.5) over seeds 0-4; on unseen seeds 100-109 an IQM of "
        "-78.8 [-83.5, -76.6] (95% CI) (python -m qlearn train dqn --env Acrobot-v1)",
    ]
    full = resolve_config("dqn", flags={"env": "CartPole-v1"})
    assert yardstick("dqn", full) == [
        "solved: 475 (gymnasium's reward_threshold for CartPole-v1); the most possible: 500",
        "the CartPole-v1 recipe (150000 env steps) scored a median of 500.0 over seeds "
        "100-119 (worst 408.5; best.npz's 496.0); on unseen seeds 700-719 an IQM of 500.0 "
        "[500.0, 500.0] (95% CI; 20 of 20 at 475 or more, best.npz's too)",
    ]
    # an env with neither a threshold nor a recipe: nothing to say, nothing made up
    assert yardstick("dqn", resolve_config("dqn", flags={"env": "Pendulum-v1"})) == []


def test_every_recipe_score_is_a_number_of_the_benchmark_tables():
    """recipes.SCORES quotes benchmarks/README.md, where each was measured."""
    tables = (Path(__file__).resolve().parent.parent / "benchmarks" / "README.md").read_text()
    for agent, scores in SCORES.items():
        recipes = {"dqn": DQN, "tabular": TABULAR, "linear": {"MountainCar-v0": 0} | LINEAR}[agent]
        for env_id, text in scores.items():
            assert env_id in recipes or env_id == "qlearn/RobotArm-v0", env_id
            for number in re.findall(r"-?\d+\.\d+|-13\b", text):
                assert number in tables, (agent, env_id, number)
    for head, scores in HEAD_SCORES.items():
        for env_id, text in scores.items():
            assert env_id in {"qr": QR_DQN, "c51": C51}[head], (head, env_id)
            for number in re.findall(r"-?\d+\.\d+", text):
                assert number in tables, (head, env_id, number)


def test_a_distributional_run_is_read_against_its_heads_recipe_or_told_there_is_none():
    qr = resolve_config("dqn", flags={"env": "CartPole-v1", "distributional": "qr"})
    c51 = {"env": "CartPole-v1", "distributional": "c51", "steps": 9}
    short = resolve_config("dqn", flags=c51)
    # benchmarks/README.md, "QR-DQN and C51 recipes": seeds 100-104 of each head's recipe
    assert yardstick("dqn", qr)[1:] == [
        "the CartPole-v1 QR-DQN recipe (50000 env steps) scored a median of 499.9 (worst "
        "497.0) over seeds 100-104"
    ]
    assert yardstick("dqn", short)[1:] == [
        "this run trained 9 env steps; the CartPole-v1 C51 recipe trains 50000 and scored a "
        "median of 500.0 (worst 498.2) over seeds 100-104 (python -m qlearn train dqn --env "
        "CartPole-v1 --distributional c51)"
    ]
    # no head recipe on Pendulum, and none is measured for Rainbow: never the DQN recipe's
    for flags, name in [
        (dict(env="Pendulum-v1", distributional="c51"), "C51 recipe for Pendulum-v1"),
        (dict(env="Acrobot-v1", rainbow=True), "Rainbow recipe for Acrobot-v1"),
    ]:
        assert yardstick("dqn", resolve_config("dqn", flags=flags))[-1] == (
            f"no reference: no {name} has been measured (the plain DQN recipe's score is "
            "not its own)"
        )


def metrics(mean, std, episodes, optimum=None):
    found = {"eval_mean_return": mean, "eval_std_return": std, "eval_episodes": episodes}
    return found if optimum is None else found | {"eval_optimal_mean_return": optimum}


def test_the_evaluation_line_has_two_decimals_or_three_under_one_and_its_episodes():
    assert evaluation_line(metrics(-495.316, 33.204, 10)) == (
        "greedy evaluation over 10 episodes: -495.32 +- 33.20"
    )
    assert evaluation_line(metrics(-1.0, 0.5, 2)) == (  # |mean| 1: two
        "greedy evaluation over 2 episodes: -1.00 +- 0.50"
    )
    assert evaluation_line(metrics(-0.0484, 0.9516, 1)) == (  # Blackjack's: three
        "greedy evaluation over 1 episode: -0.048 +- 0.952"
    )


def test_the_optimum_is_beside_the_score_with_the_noise_that_makes_a_gap_chance():
    line = "greedy evaluation over 100 episodes: 0.700 +- 0.458; optimal 0.740 "
    frozen = metrics(0.7, 0.4583, 100, optimum=0.74)
    assert evaluation_line(frozen) == line + "(value iteration's policy)"
    assert evaluation_line(frozen, noise=0.1234) == (
        line + "(value iteration's policy; gaps under 0.123, two standard errors, are chance)"
    )
    # noise that rounds to 0 at the line's digits is a deterministic world's: not said
    assert evaluation_line(frozen, noise=0.0004) == line + "(value iteration's policy)"
    assert evaluation_line(frozen, noise=0.0006).endswith(
        "gaps under 0.001, two standard errors, are chance)"
    )
    cliff = metrics(-13.0, 0.0, 1, optimum=-13.0)
    assert evaluation_line(cliff, noise=0.004) == (
        "greedy evaluation over 1 episode: -13.00 +- 0.00; optimal -13.00 (value "
        "iteration's policy)"
    )
    assert evaluation_line(cliff, noise=0.006).endswith(
        "(value iteration's policy; gaps under 0.01, two standard errors, are chance)"
    )


def test_a_short_tabular_run_is_told_its_budget_in_episodes():
    config = resolve_config("tabular", flags={"env": "CliffWalking-v1", "episodes": 10})
    assert yardstick("tabular", config) == [
        # gymnasium registers no reward_threshold for CliffWalking: no solved line
        "this run trained 10 episodes; the CliffWalking-v1 recipe trains 500 and scored -13 "
        "on every one of seeds 0-9 and of unseen seeds 100-109 (python -m qlearn train "
        "tabular --env CliffWalking-v1)"
    ]


def test_an_env_gymnasium_does_not_know_has_nothing_to_be_read_against():
    config = replace(resolve_config("dqn", flags={"env": "Acrobot-v1"}), env="Nowhere-v0")
    assert yardstick("dqn", config) == []


def test_a_measured_rainbow_score_would_be_quoted_with_the_rainbow_flag(monkeypatch):
    monkeypatch.setitem(HEAD_SCORES, "rainbow", {"Acrobot-v1": "a median of -70.0"})
    short = resolve_config("dqn", flags={"env": "Acrobot-v1", "rainbow": True, "steps": 9})
    assert yardstick("dqn", short)[1:] == [
        "this run trained 9 env steps; the Acrobot-v1 Rainbow recipe trains 100000 and scored "
        "a median of -70.0 (python -m qlearn train dqn --env Acrobot-v1 --rainbow)"
    ]
