"""qlearn/compare.py: the labels and title of several runs on one figure, against the
labels a reader needs (what sets each group apart, its seeds)."""

from qlearn.compare import describe_runs


def config(**changes):
    return {
        "algo": "dqn",
        "env": "CartPole-v1",
        "lr": "1e-3",
        "seed": 0,
        "double": False,
    } | changes


def test_describe_runs_groups_seeds_and_names_what_differs():
    labels, title = describe_runs([config(), config(seed=1), config(lr="2e-3")], ["a", "b", "c"])
    assert labels == ["lr=1e-3 (2 seeds: 0, 1)", "lr=1e-3 (2 seeds: 0, 1)", "lr=2e-3 (seed 0)"]
    assert title == "Learning curves: dqn on CartPole-v1"
    labels, _ = describe_runs([config(), config(seed=4)], ["runs/a", "runs/b"])
    assert labels == ["runs/a, runs/b (2 seeds: 0, 4)"] * 2
    _, title = describe_runs([config(), config(double=True)], ["d", "dd"])
    assert title == "Learning curves: dqn on CartPole-v1"
    labels, title = describe_runs(
        [config(), config(double=True), config(algo="tabular")], ["d", "dd", "t"]
    )
    assert labels == [
        "dqn on CartPole-v1: d (seed 0)",
        "dqn (double) on CartPole-v1: dd (seed 0)",
        "tabular on CartPole-v1: t (seed 0)",
    ]
    assert title == "Learning curves: CartPole-v1"
