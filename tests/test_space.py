"""qlearn/tuning/space.py: each agent's declared search space, held to its fields' ranges, and
a trial's settings drawn from it, against what Optuna is handed and what a config takes."""

import pytest

from qlearn import dqn, tabular
from qlearn.harness.config import check_search_space

optuna = pytest.importorskip("optuna", reason="tune needs the [tune] extra (Optuna)")

from qlearn.tuning.space import decode, encode, searched, suggest  # noqa: E402


def test_every_declared_search_stays_inside_its_fields_valid_values():
    check_search_space(tabular.TabularConfig, tabular.SEARCH)
    check_search_space(dqn.DQNConfig, dqn.SEARCH)


@pytest.mark.parametrize(
    "space, named",
    [
        ({"lr": ("log", 0.0, 1e-2)}, "lr"),  # a log scale cannot start at 0
        ({"gamma": ("choice", (0.99, 1.5))}, "gamma=1.5 must be in [0, 1]"),
        ({"batch_size": ("int", 0, 64)}, "batch_size=0"),
        ({"lr": ("uniform", 1e-2, 1e-3)}, "low < high"),
        ({"lerning_rate": ("log", 1e-4, 1e-2)}, "lerning_rate"),
        ({"lr": ("normal", 0, 1)}, "'log'|'uniform'|'int'"),
    ],
)
def test_a_search_outside_the_fields_range_is_refused_naming_it(space, named):
    with pytest.raises(ValueError, match=named.replace("[", r"\[").replace("|", r"\|")):
        check_search_space(dqn.DQNConfig, space)


def test_a_trial_gets_rates_as_their_spec_strings_and_lists_back_as_lists():
    space = {key: dqn.SEARCH[key] for key in ("lr", "hidden", "batch_size", "epsilon")}
    trial = optuna.trial.FixedTrial(
        {
            "lr": 0.00063,
            "hidden": "[128, 128]",
            "batch_size": 64,
            "epsilon": dqn.SEARCH["epsilon"][1][0],
        }
    )
    values = suggest(trial, dqn.DQNConfig, space)
    assert values == {
        "lr": "0.00063",
        "hidden": [128, 128],
        "batch_size": 64,
        "epsilon": "linear(1.0, 0.02, 5000)",
    }
    assert decode(dqn.DQNConfig, "gamma", 0.99) == 0.99


def test_each_search_reaches_optuna_as_the_distribution_it_declares():
    space = {
        "lr": ("log", 1e-4, 1e-2),
        "learning_starts": ("int", 0, 5000),
        "tau": ("uniform", 0.1, 1.0),
        "hidden": ("choice", ([64], [64, 64])),
    }
    trial = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0)).ask()
    values = suggest(trial, dqn.DQNConfig, space)
    d = optuna.distributions
    assert trial.distributions == {
        "lr": d.FloatDistribution(1e-4, 1e-2, log=True),
        "learning_starts": d.IntDistribution(0, 5000),
        "tau": d.FloatDistribution(0.1, 1.0),
        "hidden": d.CategoricalDistribution(["[64]", "[64, 64]"]),
    }
    assert values["lr"] == repr(trial.params["lr"]) and isinstance(values["learning_starts"], int)
    assert values["tau"] == trial.params["tau"] and values["hidden"] in ([64], [64, 64])


def test_a_setting_the_user_fixed_leaves_the_search_and_the_rest_stays():
    space = searched(dqn.DQNConfig, dqn.SEARCH, {"lr": "1e-3", "steps": 50_000})
    assert set(space) == set(dqn.SEARCH) - {"lr"}
    with pytest.raises(ValueError, match="gamma"):
        searched(dqn.DQNConfig, {"gamma": ("uniform", 0.5, 2.0)}, {})


def test_encode_keeps_values_inside_the_space_edges_included_and_ints_as_ints():
    space = {"a": ("uniform", 0.0, 1.0), "n": ("int", 1, 5), "r": ("log", 1e-3, 1e-1)}
    assert encode(space, {"a": "1.0", "n": 5.0, "r": 1e-3}) == {"a": 1.0, "n": 5, "r": 1e-3}
    assert isinstance(encode(space, {"n": 5.0})["n"], int)
    assert encode(space, {"a": 1.5, "n": 0, "r": 0.5}) == {}  # each just outside
    assert encode(space, {"a": -0.01, "n": 6, "r": 1e-4}) == {}
    assert encode(space, {"a": None}) == {}


def test_the_recipe_becomes_the_first_trials_parameters():
    # Acrobot's recipe, by hand: every searched value it holds is inside the space.
    recipe = {
        "lr": "6.3e-4",
        "batch_size": 128,
        "hidden": [128, 128],
        "gamma": 0.99,
        "epsilon": "linear(1.0, 0.1, 12000)",
        "loss": "huber",
        "n_step": 1,
    }
    params = encode(dqn.SEARCH, recipe)
    assert params == {
        "lr": 6.3e-4,
        "batch_size": 128,
        "hidden": "[128, 128]",
        "gamma": 0.99,
        "epsilon": "linear(1.0, 0.1, 12000)",
        "loss": "huber",
        "n_step": 1,
    }
    # a schedule that is not a plain number, or a value outside the space, is left out
    assert encode(dqn.SEARCH, {"lr": "linear(4e-3, 4e-4, 1000)", "batch_size": 7}) == {}


def test_gradient_steps_are_drawn_as_a_fraction_of_train_every_never_more_than_one_per_step():
    space = {key: dqn.SEARCH[key] for key in ("train_every", "gradient_steps")}
    for train_every in (1, 4, 16, 64, 256):
        for fraction in (0.25, 0.5, 1.0):
            trial = optuna.trial.FixedTrial(
                {"train_every": train_every, "gradient_steps/train_every": fraction}
            )
            values = suggest(trial, dqn.DQNConfig, space)
            assert values["gradient_steps"] == max(1, round(fraction * train_every))
            assert values["gradient_steps"] <= train_every
    # the recipe's 4 and 4 (Acrobot) and 256 and 128 (CartPole) are in the space
    assert (
        encode(space, {"train_every": 4, "gradient_steps": 4})["gradient_steps/train_every"] == 1
    )
    assert encode(space, {"train_every": 256, "gradient_steps": 128}) == {
        "train_every": 256,
        "gradient_steps/train_every": 0.5,
    }
    # with train_every fixed by a flag, the fractions become that value's choices
    left = searched(dqn.DQNConfig, space, {"train_every": 16})
    assert left == {"gradient_steps": ("choice", (4, 8, 16))}


def test_a_fraction_search_must_follow_its_field_and_have_positive_fractions():
    with pytest.raises(ValueError, match="must come after 'train_every'"):
        check_search_space(dqn.DQNConfig, {"gradient_steps": ("per", "train_every", (0.5,))})
    with pytest.raises(ValueError, match="must come after 'train_every'"):  # in it, but later
        check_search_space(
            dqn.DQNConfig,
            {"gradient_steps": ("per", "train_every", (0.5,)), "train_every": ("choice", (4,))},
        )
    with pytest.raises(ValueError, match="fractions > 0"):
        check_search_space(
            dqn.DQNConfig,
            {"train_every": ("choice", (4,)), "gradient_steps": ("per", "train_every", (0,))},
        )


def test_a_fraction_of_a_fixed_value_of_one_is_one_update_never_two():
    # train_every fixed at 1: 0.25, 0.5 and 1.0 of it round to 0, 0 (or 1) and 1, all at
    # least one gradient step, and none more than one per env step
    space = {key: dqn.SEARCH[key] for key in ("train_every", "gradient_steps")}
    assert searched(dqn.DQNConfig, space, {"train_every": 1}) == {
        "gradient_steps": ("choice", (1,))
    }


def test_the_fields_after_a_fraction_are_drawn_too():
    space = {key: dqn.SEARCH[key] for key in ("train_every", "gradient_steps", "gamma")}
    assert list(space)[-1] == "gamma"
    trial = optuna.trial.FixedTrial(
        {"train_every": 16, "gradient_steps/train_every": 0.5, "gamma": 0.98}
    )
    assert suggest(trial, dqn.DQNConfig, space) == {
        "train_every": 16,
        "gradient_steps": 8,
        "gamma": 0.98,
    }


def test_a_fraction_is_encoded_only_when_both_values_are_given():
    space = {key: dqn.SEARCH[key] for key in ("train_every", "gradient_steps")}
    assert encode(space, {"gradient_steps": 4}) == {}  # no train_every to divide by
    assert encode(space, {"train_every": 4}) == {"train_every": 4}
    assert encode(space, {"train_every": 4, "gradient_steps": None}) == {"train_every": 4}
