"""qlearn/cli/yardstick.py: the lines a run ends with, against gymnasium's registered
thresholds and the scores measured in benchmarks/README.md."""

import re
from pathlib import Path

from qlearn.cli.experiment import resolve_config
from qlearn.cli.yardstick import yardstick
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
        "the CartPole-v1 recipe (150000 env steps) scored a median of 500.0 (worst 498.3) "
        "over seeds 100-119; on unseen seeds 500-519 and 600-619 IQMs of 500.0 [499.8, 500.0] "
        "and 500.0 [498.6, 500.0] (95% CI; 20 and 19 of 20 at 475 or more)",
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
