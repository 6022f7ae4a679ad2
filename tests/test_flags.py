"""qlearn/cli/flags.py: config values from command-line text (--grid, --seeds, the train
flags) and back (as_flag), each against the value it must give."""

import argparse
import dataclasses

import pytest

from qlearn.cli import commands, flags
from qlearn.cli.agents import AGENTS
from qlearn.cli.tune import SPACES
from qlearn.dqn import DQNConfig
from qlearn.harness.config import doc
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
        (["steps=inf"], "'inf' is not an integer"),
        (["steps=1e99"], "'1e99' is not an integer"),  # past 2^53: not every integer exact
        (["double=maybe"], "'maybe' is not true or false"),
        (["lr"], "expected NAME=VALUE1,VALUE2"),
        (["lr=1", "lr=2"], "names 'lr' twice"),
        (["lr=1e-3,2e-3,1e-3"], "gives the value '1e-3' twice"),
        (["n_step=3,3.0"], "gives the value '3.0' twice"),  # the same number, two spellings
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


@pytest.mark.parametrize(
    "argv, says",
    [
        # each names the command's own help, and what was probably meant
        (["train", "tabular", "--steps", "9"], "train tabular counts --episodes, not --steps"),
        (["train", "dqn", "--episodes", "9"], "train dqn counts --steps, not --episodes"),
        (["train", "dqn", "--double", "yes"], "yes; --double is a switch and takes no value"),
        (["train", "dqn", "--lrr", "0.1"], "--lrr 0.1; did you mean --lr?"),
        (["sweep", "tabular", "--gama", "0.9"], "did you mean --gamma?"),
        (["evaluate", "run", "--zzz"], "unrecognized arguments: --zzz (see"),
    ],
)
def test_an_unrecognized_argument_is_named_with_what_was_meant(argv, says, capsys):
    with pytest.raises(SystemExit) as e:
        commands.main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 2 and says in err, err
    command = " ".join(argv[:2] if argv[0] != "evaluate" else argv[:1])
    assert err.endswith(f"(see: python -m qlearn {command} --help)\n"), err


def test_sweep_has_no_seed_flag_of_its_own(capsys):
    with pytest.raises(SystemExit):  # no abbreviation: --seed is not taken for --seeds
        commands.main(["sweep", "dqn", "--seed", "3"])
    assert "--seed 3; did you mean --seeds?" in capsys.readouterr().err


def every_parser(parser=None):
    """The command line's parser and every subparser under it, at every depth."""
    parser = parser or commands.build_parser()
    yield parser
    for action in parser._actions:  # argparse keeps no public list of its subparsers
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                yield from every_parser(sub)


def test_no_parser_takes_an_abbreviation():
    parsers = list(every_parser())
    # main; train ... sweep; the commands of modules of their own (check, ...); train, sweep
    # AGENT; and tune AGENT for each agent tune can tune
    assert len(parsers) == 1 + 5 + len(commands.MORE_COMMANDS) + 2 * len(AGENTS) + len(SPACES)
    assert all(p.allow_abbrev is False for p in parsers), [p.prog for p in parsers]


@pytest.mark.parametrize(
    "agent, given, meant",
    [
        # the traps of issue 24: --eps was silently --epsilon, --learning-rate offered
        # --learning-starts
        ("dqn", "--eps", "--epsilon"),
        ("dqn", "--learning-rate", "--lr"),
        ("tabular", "--learning-rate", "--alpha"),
        ("dqn", "--discount", "--gamma"),
        ("tabular", "--discount", "--gamma"),
        ("dqn", "--total-timesteps", "--steps"),
        ("tabular", "--total-timesteps", "--episodes"),
        ("dqn", "--batch", "--batch-size"),
        ("dqn", "--buffer", "--buffer-size"),
        ("dqn", "--hidden-sizes", "--hidden"),
        ("dqn", "--target-update-interval", "--target-update-every"),
        ("dqn", "--max-grad-norm", "--grad-clip"),
        ("dqn", "--learning_rate", "--lr"),  # underscores and capitals are the same name
        ("dqn", "--Exploration-Fraction", "--epsilon"),
        ("tabular", "--lr", "--alpha"),
        ("dqn", "--alpha", "--lr"),
    ],
)
def test_a_common_name_of_a_setting_is_answered_with_qlearns(agent, given, meant, capsys):
    with pytest.raises(SystemExit) as e:
        commands.main(["train", agent, given, "0.5"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and f"{given} 0.5; did you mean {meant}?" in err, err


def test_every_common_name_points_at_a_real_flag_and_none_is_one():
    real = {o for p in every_parser() for a in p._actions for o in a.option_strings}
    for name, meant in flags.COMMON_NAMES.items():
        assert set(meant) <= real, (name, meant)
    # a name that is itself a flag somewhere is only a hint where that command lacks it
    assert {n for n in flags.COMMON_NAMES if n in real} == {"--lr", "--alpha", "--seed", "--seeds"}


def test_train_flags_read_integers_as_the_grid_does_and_show_their_defaults(capsys):
    parser = commands.build_parser()
    train = ["train", "dqn"]
    assert parser.parse_args([*train, "--steps", "1e5"]).steps == 100_000
    assert parser.parse_args([*train, "--steps", "12345678901"]).steps == 12_345_678_901
    for bad, says in (
        ("2.5", "'2.5' is not an integer"),
        ("inf", "'inf' is not an integer"),
        ("nan", "'nan' is not an integer"),
        ("1e99", "'1e99' is not an integer"),
    ):
        with pytest.raises(SystemExit):
            parser.parse_args([*train, "--steps", bad])
        assert f"argument --steps: {says}" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parser.parse_args([*train, "--hidden", "64x64"])
    assert "'64x64' is not a comma-separated list, e.g. 64,64" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parser.parse_args(["train", "tabular", "--low", "abc"])  # a list of floats
    assert "'abc' is not a comma-separated list, e.g. -2.4,0.5" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parser.parse_args([*train, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "hidden layer sizes (comma-separated, e.g. 64,64) [default: 64,64]" in text
    with pytest.raises(SystemExit):
        parser.parse_args(["train", "tabular", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert (
        "lower edge of the bins per dimension; omitted: the space's own bounds "
        "(comma-separated, e.g. -2.4,0.5) --high" in text
    )  # an empty list has no default to show


def test_a_list_of_negative_numbers_after_its_flag_is_its_value():
    # argparse alone refuses --low -2.4,-3.0 ("expected one argument"): the help's own example
    argv = ["train", "tabular", "--low", "-2.4,-3.0", "--high", "2.4,3", "--gamma", "-0.5"]
    assert flags.join_negative_values(argv) == [
        "train", "tabular", "--low=-2.4,-3.0", "--high", "2.4,3", "--gamma=-0.5"
    ]  # fmt: skip
    args = commands.build_parser().parse_args(flags.join_negative_values(argv))
    assert (args.low, args.high, args.gamma) == ([-2.4, -3.0], [2.4, 3], -0.5)
    assert flags.join_negative_values(["--low=-1", "-v", "--seeds", "0-4"]) == [
        "--low=-1", "-v", "--seeds", "0-4"
    ]  # fmt: skip


def parsed(*words):
    """What ``python -m qlearn`` hands to the command: the words as main() reads them."""
    return commands.build_parser().parse_args(flags.join_negative_values(list(words)))


@pytest.mark.parametrize(
    "words, field, value",
    [
        (["--gamma", "-0.5"], "gamma", -0.5),
        (["--gamma", "-.5"], "gamma", -0.5),
        (["--grad-clip", "-1e-3"], "grad_clip", -0.001),
        (["--terminal-penalty", "-1E-3"], "terminal_penalty", -0.001),
        (["--terminal-penalty", "-2"], "terminal_penalty", -2.0),
        (["--lr", "-0.5"], "lr", "-0.5"),  # a schedule field: the text, a number later
        (["--learning-starts", "-1"], "learning_starts", -1),
        (["--seed", "-3"], "seed", -3),
    ],
)
def test_a_negative_number_after_its_flag_is_parsed_as_that_number(words, field, value):
    got = getattr(parsed("train", "dqn", *words), field)
    assert got == value and type(got) is type(value), (words, got, value)


@pytest.mark.parametrize(
    "words, message",
    [
        (["--lr", "-0.5"], r"lr=-0.5 gives -0.5 at t=0; it must be in (0, inf]"),
        (["--gamma", "-0.5"], "gamma=-0.5 must be in [0, 1]"),
        (["--grad-clip", "-1e-3"], "grad_clip=-0.001 must be >= 0"),
        (["--learning-starts", "-1"], "learning_starts=-1 must be an integer >= 0"),
    ],
)
def test_a_negative_number_out_of_range_is_refused_by_the_range_naming_the_number(
    words, message, capsys
):
    assert commands.main(["train", "dqn", *words, "--out", "/nonexistent/never"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"qlearn: error: {message}"), err


@pytest.mark.parametrize(
    "text, value",
    [("true", True), ("True", True), ("TRUE", True), ("1", True)]
    + [("false", False), ("False", False), ("0", False)],
)
def test_grid_booleans_are_true_false_1_or_0_in_any_case(text, value):
    f = DQNConfig.__dataclass_fields__["double"]
    assert flags.parse_value(f, text) is value
    assert flags.parse_grid(DQNConfig, [f"dueling={text}"]) == [("dueling", [(text, value)])]


@pytest.mark.parametrize("text", ["yes", "no", "on", "off", "2", "-1", "t", ""])
def test_other_boolean_spellings_are_refused_by_the_grid(text):
    f = DQNConfig.__dataclass_fields__["double"]
    with pytest.raises(
        ValueError, match=rf"^--grid double={text}: '{text}' is not true or false$"
    ):
        flags.parse_value(f, text)


def test_a_train_switch_is_on_named_and_off_with_no_and_absent_when_not_given():
    assert parsed("train", "dqn", "--double").double is True
    assert parsed("train", "dqn", "--no-double").double is False
    assert parsed("train", "dqn", "--double", "--no-double").double is False  # the last wins
    assert not hasattr(parsed("train", "dqn"), "double")  # the config's default applies
    assert flags.as_flag("double", True) == ["--double"]
    assert flags.as_flag("double", False) == ["--no-double"]


@pytest.mark.xfail(
    strict=True,
    reason="a list's items are read as JSON, which has no .5: --low -.5,-.25 is refused as "
    "'not a comma-separated list' though --gamma -.5 is -0.5 (a known gap, tests/README.md)",
)
def test_a_list_of_negative_decimals_without_leading_zeros_is_its_flags_value():
    # one "-.5" argparse takes as a number by itself; "-.5,-.25" it would take for a flag
    # were it not joined to it, and then JSON must read the items
    args = parsed("train", "tabular", "--low", "-.5,-.25", "--high", "-1e-3,2")
    assert (args.low, args.high) == ([-0.5, -0.25], [-0.001, 2])


# -- issue 33, fifth mutation pass: what test_flags.py did not reach -----------------------


def field_of(cls, name):
    return next(f for f in dataclasses.fields(cls) if f.name == name)


def dqn_parser():
    parser = argparse.ArgumentParser(prog="qlearn train dqn")
    flags.add_config_flags(parser, DQNConfig, skip=("env",))
    return parser


def help_of(parser, dest):
    return next(a.help for a in parser._actions if a.dest == dest)


def test_a_bad_number_integer_or_list_flag_is_named_in_one_sentence():
    number, integer = (flags._parse_field(field_of(DQNConfig, n)) for n in ("gamma", "steps"))
    hidden, kwargs = (flags._parse_field(field_of(DQNConfig, n)) for n in ("hidden", "env_kwargs"))
    for parse, text, message in [
        (number, "abc", "'abc' is not a number"),
        (integer, "2.5", "'2.5' is not an integer"),
        (hidden, "6" * 50 + ",x", f"'{'6' * 40}' is not a comma-separated list, e.g. 64,64"),
        (kwargs, "{" + "x" * 50, f"'{{{'x' * 39}' is not valid JSON: Expecting property name "
         "enclosed in double quotes: line 1 column 2 (char 1)"),
        (kwargs, "[" * 100_000, f"'{'[' * 40}' is not valid JSON: nested too deeply"),
    ]:  # fmt: skip
        with pytest.raises(argparse.ArgumentTypeError) as e:
            parse(text)
        assert str(e.value) == message, (str(e.value), message)
    assert hidden("[64, 32]") == [64, 32] and hidden("64,32") == [64, 32]


def test_an_integer_written_as_a_float_must_be_below_2_to_the_53():
    assert flags._integer("9.007199254740991e15") == 2**53 - 1
    for text in ("9.007199254740992e15", "1e16", "2.5"):  # 2^53 itself: not every integer
        with pytest.raises(ValueError) as e:
            flags._integer(text)
        assert str(e.value) == text


@dataclasses.dataclass
class Little:
    """A config of the field kinds qlearn's configs lack: a two-word bool, a dict default."""

    use_this: bool = doc(False, "a switch")
    extra: dict = doc({"a": 1}, "a dict")
    size: int = doc(3, "an integer")
    seed: int = doc(0, "a seed, which --grid leaves to --seeds")


def test_each_flag_has_its_help_hint_and_default_and_skipping_one_keeps_the_rest():
    parser = dqn_parser()
    assert help_of(parser, "steps") == "total env steps [default: 50000]"
    assert help_of(parser, "env_kwargs") == "keyword arguments for gymnasium.make (JSON)"
    assert (
        help_of(parser, "double")
        == "Double DQN targets (van Hasselt et al. 2016) [default: False]"
    )
    assert vars(parser.parse_args(["--steps", "5", "--double"])) == {"steps": 5, "double": True}
    little = argparse.ArgumentParser()
    flags.add_config_flags(little, Little)
    assert help_of(little, "extra") == 'a dict (JSON) [default: {"a": 1}]'
    assert vars(little.parse_args(["--no-use-this"])) == {"use_this": False}
    assert flags.as_flag("use_this", False) == ["--no-use-this"]
    assert flags.as_flag("gamma", 0.9) == ["--gamma", "0.9"]


def test_a_word_already_joined_with_its_flag_is_not_joined_again():
    assert flags.join_negative_values(["--low=-1,-2", "-3"]) == ["--low=-1,-2", "-3"]


def test_unrecognized_words_get_one_hint_each_from_what_stands_before_them():
    parser, u = dqn_parser(), "unrecognized arguments: "
    switch, mean = "--double is a switch and takes no value", "did you mean --"
    long = "--gama=0.123456789"  # split at '=': the value would hide the name
    two = ["--gama", "--stepz"]
    cases = [
        (["yes"], ["yes", "--double"], u + "yes"),  # nothing stands before it
        (["yes"], ["--double", "yes"], f"{u}yes; {switch}"),
        (["--foo"], [], u + "--foo"),  # a word not in argv
        (["--dubble"], ["--double", "--dubble"], f"{u}--dubble; {mean}double?"),
        ([long], [long], f"{u}{long}; {mean}gamma?"),
        (two, two, f"{u}--gama --stepz; {mean}gamma?; {mean}steps?"),
    ]  # fmt: skip
    for words, argv, message in cases:
        assert flags.unrecognized(parser, words, argv) == message


def test_grid_values_split_on_commas_outside_brackets_whatever_the_letters():
    assert flags.split_values("X1,X2") == ["X1", "X2"]
    hidden, kwargs = field_of(DQNConfig, "hidden"), field_of(DQNConfig, "env_kwargs")
    assert flags.parse_value(hidden, "64,64") == [64, 64]
    assert flags.parse_value(kwargs, '{"a": 1}') == {"a": 1}
    for f, text, kind in [
        (field_of(DQNConfig, "gamma"), "x", "a number"),
        (hidden, "[", "a list like [64,64]"),
        (kwargs, "{", "a JSON object"),
    ]:
        with pytest.raises(ValueError) as e:
            flags.parse_value(f, text)
        assert str(e.value) == f"--grid {f.name}={text}: {text!r} is not {kind}"
    assert flags.parse_seeds("3-3") == [3]


def test_a_grid_item_splits_at_its_first_equals_sign_and_names_what_is_wrong():
    assert flags.parse_grid(DQNConfig, ["env=A=1,B=2"]) == [
        ("env", [("A=1", "A=1"), ("B=2", "B=2")])
    ]
    with pytest.raises(ValueError) as e:
        flags.parse_grid(DQNConfig, ["gamma="])
    assert str(e.value) == "--grid 'gamma=': expected NAME=VALUE1,VALUE2,..."
    with pytest.raises(ValueError) as e:
        flags.parse_grid(Little, ["seed=1,2"])
    assert str(e.value) == (
        "--grid 'seed=1,2': unknown setting 'seed'; use --seeds for seeds; valid: "
        "use_this, extra, size"
    )
