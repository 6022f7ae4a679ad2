"""qlearn/flags.py: config values from command-line text (--grid, --seeds, the train
flags) and back (as_flag), each against the value it must give."""

import argparse
import dataclasses

import pytest

from qlearn import flags
from qlearn.dqn import DQNConfig
from qlearn.tabular import TabularConfig


def test_seeds_ranges_and_lists():
    for text, want in (
        ("0-4", [0, 1, 2, 3, 4]),
        ("3", [3]),
        ("0,2,7", [0, 2, 7]),
        ("0-1,5", [0, 1, 5]),
    ):
        assert flags.parse_seeds(text) == want, (text, flags.parse_seeds(text), want)
    for bad in ("4-1", "a", "-1", "0,0", ""):
        with pytest.raises(ValueError, match="--seeds"):
            flags.parse_seeds(bad)


def test_values_split_on_commas_outside_brackets():
    assert flags.split_values("1e-3,2.3e-3") == ["1e-3", "2.3e-3"]
    assert flags.split_values("[64],[64,64]") == ["[64]", "[64,64]"]
    assert flags.split_values("linear(1,0.1,500),0.1") == ["linear(1,0.1,500)", "0.1"]


def test_grid_values_take_the_config_fields_types():
    grid = dict(
        flags.parse_grid(
            DQNConfig,
            [
                "lr=1e-3,2.3e-3",
                "n_step=1,20",
                "hidden=[64],[32,32]",
                "double=true,false",
                "gamma=0.98",
                "buffer-size=1e4",
            ],
        )
    )
    assert [v for _, v in grid["lr"]] == ["1e-3", "2.3e-3"]  # a schedule: kept as text
    assert [v for _, v in grid["n_step"]] == [1, 20]
    assert [v for _, v in grid["hidden"]] == [[64], [32, 32]]
    assert [v for _, v in grid["double"]] == [True, False]
    assert [v for _, v in grid["gamma"]] == [0.98]
    assert [v for _, v in grid["buffer_size"]] == [10_000]


@pytest.mark.parametrize(
    "items, fragment",
    [
        (["lrr=1"], "unknown setting 'lrr'; valid: env, env_kwargs, steps"),
        (["seed=1,2"], "use --seeds"),
        (["n_step=1.5"], "'1.5' is not an integer"),
        (["double=maybe"], "'maybe' is not true or false"),
        (["lr"], "expected NAME=VALUE1,VALUE2"),
        (["lr=1", "lr=2"], "names 'lr' twice"),
    ],
)
def test_bad_grid_items_are_one_line_errors(items, fragment):
    with pytest.raises(ValueError) as e:
        flags.parse_grid(DQNConfig, items)
    assert fragment in str(e.value) and "\n" not in str(e.value), str(e.value)


@pytest.mark.parametrize(
    "cls, changes",
    [
        (DQNConfig, {"double": True, "hidden": [32], "env_kwargs": {"max_episode_steps": 50}}),
        (
            TabularConfig,
            {"bins": [3, 1], "low": [-2.4, -3.0], "terminal_penalty": -1e3, "gamma": 0.5},
        ),
    ],
)
def test_as_flag_gives_train_flags_that_parse_back_to_the_same_values(cls, changes):
    parser = argparse.ArgumentParser()
    flags.add_config_flags(parser, cls)
    values = {f.name: getattr(cls(), f.name) for f in dataclasses.fields(cls)} | changes
    argv = [a for name, value in values.items() for a in flags.as_flag(name, value)]
    assert flags.given(parser.parse_args(argv), cls) == values, argv
    assert flags.given(parser.parse_args([]), cls) == {}  # a flag not given is absent
