"""qlearn/harness/config.py: the self-checking config fields, on a small dataclass of its own.

Each check is pinned at its boundary (the last valid value and the first invalid one, worked
out from the stated range) and each refusal by its whole message, since the message is what a
user reads when a flag or a JSON file is wrong.
"""

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pytest

from qlearn.harness.config import (
    UNBOUNDED,
    check_fields,
    check_number,
    check_positive_int,
    check_schedule,
    check_search,
    check_seed,
    check_type,
    configure,
    doc,
    from_dict,
    to_dict,
)
from qlearn.schedules import parse


@dataclass
class Demo:
    gamma: float = doc(0.9, "discount factor", low=0, high=1)
    lr: float = doc(0.5, "step size", low=0, low_open=True)
    steps: int = doc(10, "env steps", low=1)
    epsilon: str = doc("linear(1.0, 0.1, 8)", "exploration", low=0, high=1, schedule=parse)
    loss: str = doc("mse", "'mse' or 'huber'", choices=("mse", "huber"))
    hidden: list = doc([4, 4], "hidden sizes", items=int)
    kwargs: dict = doc({"a": 1}, "keyword arguments")
    double: bool = doc(False, "a flag")
    alpha: str = doc("0.5", "step size schedule", low=0, high=1, low_open=True, schedule=parse)
    ceiling: float = doc(1.0, "a number with only an upper bound", high=5)

    def __post_init__(self):
        check_fields(self, horizon=self.steps if isinstance(self.steps, int) else 1)


@dataclass
class Plain:
    epsilon: str = doc("0.1", "exploration", low=0, high=1, schedule=parse)

    def __post_init__(self):
        check_fields(self)  # the default horizon, 10,000


class Spike:
    """A schedule equal to 0.5 except ``value`` at the times in ``at``."""

    def __init__(self, at, value=2.0):
        self.at, self.value = set(at), value

    def __call__(self, t):
        return self.value if t in self.at else 0.5

    def __str__(self):
        return f"spike{sorted(self.at)}"


def test_doc_keeps_the_default_the_help_and_the_bounds_as_field_metadata():
    f = {f.name: f for f in dataclasses.fields(Demo)}
    assert Demo().gamma == 0.9 and f["gamma"].default == 0.9
    assert dict(f["gamma"].metadata) == {
        "help": "discount factor",
        "low": 0,
        "high": 1,
        "low_open": False,
        "schedule": None,
        "items": None,
        "choices": None,
    }
    assert f["lr"].metadata["low_open"] is True
    assert f["epsilon"].metadata["schedule"] is parse
    assert f["hidden"].metadata["items"] is int
    assert f["loss"].metadata["choices"] == ("mse", "huber")


def test_list_and_dict_defaults_are_fresh_copies_for_every_instance():
    a, b = Demo(), Demo()
    assert a.hidden == [4, 4] and a.kwargs == {"a": 1}
    a.hidden.append(8)
    a.kwargs["b"] = 2
    assert b.hidden == [4, 4] and b.kwargs == {"a": 1}, (b.hidden, b.kwargs)
    assert Demo().hidden == [4, 4] and Demo().kwargs == {"a": 1}
    assert type(Demo().kwargs) is dict and type(Demo().hidden) is list


def test_to_dict_and_from_dict_round_trip_and_apply_values_over_a_base():
    config = Demo(gamma=0.5, hidden=[8])
    assert to_dict(config) == {
        "gamma": 0.5,
        "lr": 0.5,
        "steps": 10,
        "epsilon": "linear(1.0, 0.1, 8)",
        "loss": "mse",
        "hidden": [8],
        "kwargs": {"a": 1},
        "double": False,
        "alpha": "0.5",
        "ceiling": 1.0,
    }
    assert from_dict(Demo, to_dict(config)) == config
    # values over a base: the base's other fields stay; without a base, the defaults
    assert from_dict(Demo, {"steps": 3}, base=config) == Demo(gamma=0.5, hidden=[8], steps=3)
    assert from_dict(Demo, {"steps": 3}) == Demo(steps=3)


def test_from_dict_refuses_a_non_object_and_unknown_keys_listing_the_valid_ones():
    with pytest.raises(ValueError, match=r"^settings for Demo must be a JSON object, not list$"):
        from_dict(Demo, [1, 2])
    valid = "alpha, ceiling, double, epsilon, gamma, hidden, kwargs, loss, lr, steps"
    with pytest.raises(ValueError) as e:
        from_dict(Demo, {"zeta": 1, "beta": 2, "gamma": 0.5})
    assert str(e.value) == f"unknown setting(s) ['beta', 'zeta'] for Demo; valid: {valid}"
    with pytest.raises(ValueError, match=r"^gamma=2 must be in \[0, 1\]$"):
        from_dict(Demo, {"gamma": 2})  # values are checked too


def test_configure_returns_the_config_itself_the_defaults_or_a_copy_with_settings():
    config = Demo(steps=5)
    assert configure(Demo, config, {}) is config  # nothing to change: the same object
    assert configure(Demo, None, {}) == Demo()
    changed = configure(Demo, config, {"gamma": 0.1})
    assert changed == Demo(steps=5, gamma=0.1) and config.gamma == 0.9  # original untouched
    assert configure(Demo, None, {"gamma": 0.1}) == Demo(gamma=0.1)
    with pytest.raises(TypeError) as e:
        configure(Demo, {"gamma": 0.1}, {})
    assert str(e.value) == (
        "config must be a Demo, not dict {'gamma': 0.1}; pass settings by name, e.g. episodes=500"
    )


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("gamma", 1.5, "gamma=1.5 must be in [0, 1]"),
        ("gamma", -0.1, "gamma=-0.1 must be in [0, 1]"),
        ("gamma", True, "gamma=True must be a number (finite)"),
        ("gamma", "0.5", "gamma='0.5' must be a number (finite)"),
        ("gamma", float("nan"), "gamma=nan must be a number (finite)"),
        ("lr", 0, "lr=0 must be > 0"),
        ("lr", float("inf"), "lr=inf must be a number (finite)"),
        ("steps", 0, "steps=0 must be a positive integer"),
        ("steps", 2.0, "steps=2.0 must be an integer"),
        ("steps", False, "steps=False must be an integer"),
        ("loss", "l1", "loss='l1'; valid: 'mse', 'huber'"),
        ("loss", 3, "loss=3 must be a string"),
        ("hidden", (4,), "hidden=(4,) must be a list"),
        ("hidden", [4, 2.5], "hidden[1]=2.5 must be an integer"),
        ("kwargs", [], "kwargs=[] must be a JSON object"),
        ("double", 1, "double=1 must be true or false"),
        ("epsilon", "linear(1.0, 2.0, 8)", "epsilon=linear(1.0, 2.0, 8) gives 1.125 at t=1; "),
        ("epsilon", True, "epsilon=True must be a number or a schedule such as "),
        ("epsilon", "-0.5", "epsilon=-0.5 gives -0.5 at t=0; it must be in [0, 1]"),
        ("alpha", "0", "alpha=0.0 gives 0.0 at t=0; it must be in (0, 1]"),
        ("ceiling", 5.5, "ceiling=5.5 must be "),
    ],
)
def test_every_field_is_checked_when_the_config_is_built(field, value, message):
    with pytest.raises(ValueError) as e:
        Demo(**{field: value})
    assert str(e.value).startswith(message), f"mine {str(e.value)!r} vs {message!r}"


def test_schedules_are_probed_up_to_the_horizon_the_config_gives_and_10000_by_default():
    # Demo passes horizon = steps: with 10 steps t = 5000 is never reached, so a schedule
    # that is out of range only there is fine; check_fields' default horizon of 10,000
    # probes t = 9,999 (and check_schedule's default the same).
    assert Demo(steps=10, epsilon=Spike(at=[5000])).steps == 10
    with pytest.raises(ValueError, match=r"^epsilon=spike\[5000\] gives 2.0 at t=5000;"):
        Demo(steps=10_000, epsilon=Spike(at=[5000]))
    with pytest.raises(ValueError, match=r"^epsilon=spike\[9999\] gives 2.0 at t=9999;"):
        Plain(epsilon=Spike(at=[9999]))
    with pytest.raises(ValueError, match=r"gives 2.0 at t=9999;"):
        check_schedule("epsilon", Spike(at=[9999]), parse, 0, 1)
    assert Plain(epsilon=Spike(at=[10_000])).epsilon(0) == 0.5  # t = 10,000 is past the end


def test_values_on_each_boundary_are_accepted():
    # gamma in [0, 1] (both ends), lr > 0 (any positive), steps >= 1, an int for a float
    config = Demo(gamma=0, lr=1e-300, steps=1, loss="huber", hidden=[], kwargs={})
    assert (config.gamma, config.lr, config.steps) == (0, 1e-300, 1)
    assert Demo(gamma=1.0, epsilon=0).gamma == 1.0
    assert Demo(alpha="1.0", ceiling=5).ceiling == 5 and Demo(ceiling=-1e300).ceiling == -1e300
    assert Demo(epsilon="linear(1.0, 0.0, 8)", steps=1).epsilon == "linear(1.0, 0.0, 8)"


@pytest.mark.parametrize(
    "kind, good, bad, message",
    [
        (float, [0, -3, 2.5, np.float64(1.5)], [True, "1", None, float("inf")], "a number"),
        (int, [0, -3, 10**20], [True, 1.0, "1", None], "an integer"),
        (bool, [True, False], [0, 1, "true", None], "true or false"),
        (str, ["", "a"], [1, None, b"a"], "a string"),
        (list, [[], [1]], [(), "ab", None], "a list"),
        (dict, [{}, {"a": 1}], [[], None], "a JSON object"),
    ],
)
def test_check_type_accepts_its_kind_and_names_the_kind_it_wanted(kind, good, bad, message):
    for value in good:
        check_type("x", value, kind)
    for value in bad:
        with pytest.raises(ValueError) as e:
            check_type("x", value, kind)
        expected = f"x={value!r} must be {message}" + (" (finite)" if kind is float else "")
        assert str(e.value) == expected, f"mine {str(e.value)!r} vs {expected!r}"


def test_check_type_checks_list_items_by_index_and_names_an_unlisted_kind():
    check_type("sizes", [1, 2], list, int)
    check_type("edges", [1, 2.5], list, float)
    with pytest.raises(ValueError, match=r"^sizes\[2\]=True must be an integer$"):
        check_type("sizes", [1, 2, True], list, int)
    with pytest.raises(ValueError, match=r"^x=1 must be tuple$"):
        check_type("x", 1, tuple)


@pytest.mark.parametrize(
    "low, high, low_open, good, bad, valid",
    [
        (0, 1, False, [0, 0.5, 1], [-1e-9, 1.000001], "in [0, 1]"),
        (0, 1, True, [1e-12, 1], [0, -1], "in (0, 1]"),
        (0.5, None, False, [0.5, 1e9], [0.49, float("inf")], ">= 0.5"),
        (0.5, None, True, [0.51], [0.5], "> 0.5"),
        (None, 3, False, [-1e9, 3], [3.5], "a finite number <= 3"),
        (0, float("inf"), True, [1e300], [0, float("inf")], "in (0, inf]"),
    ],
)
def test_check_number_bounds_at_their_edges(low, high, low_open, good, bad, valid):
    for value in good:
        check_number("x", value, low, high, low_open=low_open)
    for value in bad + [float("nan"), True, "1"]:
        with pytest.raises(ValueError) as e:
            check_number("x", value, low, high, low_open=low_open)
        assert str(e.value) == f"x={value!r} must be {valid}", f"mine {str(e.value)!r}"


def test_check_number_refuses_infinity_whatever_the_bounds():
    # "finite" (the docstring): +inf without an upper bound, at high = inf, above a finite
    # high; -inf below a low bound.
    with pytest.raises(ValueError, match=r"^x=inf must be >= 0$"):
        check_number("x", float("inf"), 0)
    with pytest.raises(ValueError, match=r"^x=inf must be in \[0, 1\]$"):
        check_number("x", float("inf"), 0, 1)
    with pytest.raises(ValueError, match=r"^x=-inf must be in \(0, inf\]$"):
        check_number("x", float("-inf"), 0, float("inf"), low_open=True)


def test_check_number_refuses_minus_infinity_without_a_lower_bound():
    with pytest.raises(ValueError, match=r"^x=-inf must be a finite number <= 1$"):
        check_number("x", float("-inf"), None, 1)


def test_integer_messages_say_positive_integer_or_integer_at_least_0():
    for name, value, low, valid in [
        ("n", 0, 1, "a positive integer"),
        ("n", -1, 0, "an integer >= 0"),
        ("n", 1, 2, ">= 2"),  # other bounds are stated as numbers
        ("n", 0.5, 1, ">= 1"),  # a float is not called an integer
    ]:
        with pytest.raises(ValueError) as e:
            check_number(name, value, low)
        assert str(e.value) == f"{name}={value!r} must be {valid}", f"mine {str(e.value)!r}"
    with pytest.raises(ValueError, match=r"^n=0 must be > 0$"):
        check_number("n", 0, 0, low_open=True)
    with pytest.raises(ValueError, match=r"^n=0 must be in \[1, 5\]$"):
        check_number("n", 0, 1, 5)


def test_check_positive_int_and_check_seed():
    check_positive_int("episodes", 1)
    for value, message in [
        (0, "episodes=0 must be a positive integer"),
        (True, "episodes=True must be an integer"),
        (2.0, "episodes=2.0 must be an integer"),
    ]:
        with pytest.raises(ValueError) as e:
            check_positive_int("episodes", value)
        assert str(e.value) == message, f"mine {str(e.value)!r} vs {message!r}"
    for seed in (0, 7, np.int64(3), np.uint8(0)):
        check_seed("seed", seed)
    for seed in (-1, np.int64(-1), True, 1.0, "0", None):
        with pytest.raises(ValueError) as e:
            check_seed("seed", seed)
        assert str(e.value) == f"seed={seed!r} must be an integer >= 0", str(e.value)


def test_check_schedule_returns_the_parsed_schedule():
    s = check_schedule("epsilon", "linear(1.0, 0.0, 10)", parse, 0, 1, horizon=100)
    assert (s(0), s(5), s(10)) == (1.0, 0.5, 0.0)  # halfway: 1 + (5/10)(0 - 1)
    assert check_schedule("lr", 0.25, parse, 0, None, low_open=True)(1234) == 0.25
    spike = Spike(at=[])
    assert check_schedule("epsilon", spike, parse, 0, 1) is spike  # a callable is used as it is


@pytest.mark.parametrize("horizon, t", [(10_000, 0), (10_000, 1), (10_000, 10), (10_000, 100)])
def test_check_schedule_probes_the_early_times(horizon, t):
    check_schedule(
        "epsilon", Spike(at=[t + 1_000_000]), parse, 0, 1, horizon=horizon
    )  # never probed
    with pytest.raises(ValueError) as e:
        check_schedule("epsilon", Spike(at=[t]), parse, 0, 1, horizon=horizon)
    assert str(e.value) == f"epsilon=spike[{t}] gives 2.0 at t={t}; it must be in [0, 1]"


@pytest.mark.parametrize("horizon", [9, 10, 4001, 10_000])
def test_check_schedule_probes_half_the_horizon_and_its_last_step(horizon):
    # probed: 0, 1, 10, 100, horizon // 2 and horizon - 1 (e.g. 5 and 9 for horizon 10)
    for t in (horizon // 2, horizon - 1):
        with pytest.raises(ValueError, match=rf"gives 2.0 at t={t};"):
            check_schedule("epsilon", Spike(at=[t]), parse, 0, 1, horizon=horizon)
    unprobed = set(range(2, horizon + 1)) - {10, 100, horizon // 2, horizon - 1}
    check_schedule("epsilon", Spike(at=unprobed), parse, 0, 1, horizon=horizon)


def test_check_schedule_reports_the_earliest_bad_time_and_the_bracket_of_the_bound():
    with pytest.raises(ValueError) as e:
        check_schedule(
            "lr", Spike(at=[1, 100], value=0.0), parse, 0, 1, low_open=True, horizon=1000
        )
    assert str(e.value) == "lr=spike[1, 100] gives 0.0 at t=1; it must be in (0, 1]"


def test_check_schedule_of_a_short_run_probes_no_negative_time():
    # horizon 0 or 1: the probes are t = 0, 1, 10, 100 only; at t = -1 this linear schedule
    # would give 1 + (-1/10)(0 - 1) = 1.1, outside [0, 1].
    for horizon in (0, 1):
        check_schedule("epsilon", "linear(1.0, 0.0, 10)", parse, 0, 1, horizon=horizon)
        check_schedule("epsilon", Spike(at=[-1]), parse, 0, 1, horizon=horizon)


def test_check_schedule_refusals_name_the_field():
    for spec, message in [
        (
            [0.1],
            "epsilon=[0.1] must be a number or a schedule such as 'linear(1.0, 0.05, 1000)'",
        ),
        (False, "epsilon=False must be a number or a schedule such as "),
        (None, "epsilon=None must be a number or a schedule such as "),
        ("cosine(1, 2)", "epsilon: schedule 'cosine(1, 2)' is not valid; use a number or "),
        ("1.5", "epsilon=1.5 gives 1.5 at t=0; it must be in [0, 1]"),
    ]:
        with pytest.raises(ValueError) as e:
            check_schedule("epsilon", spec, parse, 0, 1)
        assert str(e.value).startswith(message), f"mine {str(e.value)!r} vs {message!r}"
    with pytest.raises(ValueError) as e:  # the parser's error, without its traceback
        check_schedule("epsilon", "linear(1, 2)", parse, 0, 1)
    assert str(e.value) == (
        "epsilon: schedule 'linear(1, 2)': linear takes 3 numbers (start, end, duration)"
    )
    assert e.value.__suppress_context__, "raised without 'from None'"


@dataclass
class Visits:
    alpha: str = doc("0.5", "step size", low=0, high=1, low_open=True, schedule=parse)
    epsilon: str = doc("0.1", "exploration", low=0, high=1, schedule=parse)

    def __post_init__(self):
        check_fields(self, horizon=10, unbounded={"alpha": "t counts visits"})


def test_a_schedule_on_a_clock_without_end_is_probed_up_to_a_billion_and_says_so():
    # alpha's clock has no end: its probes go up to UNBOUNDED - 1 = 999,999,999 (half of it
    # too); epsilon keeps the run's horizon of 10, so t = 5 and 9 are its last probes
    assert UNBOUNDED == 10**9
    for t in (500_000_000, 999_999_999):
        with pytest.raises(ValueError) as e:
            Visits(alpha=Spike(at=[t]))
        assert str(e.value) == (
            f"alpha=spike[{t}] gives 2.0 at t={t}; it must be in (0, 1] (t counts visits, "
            "which has no bound, so alpha must stay in range at every t)"
        )
    assert Visits(epsilon=Spike(at=[500_000_000, 999_999_999])).alpha == "0.5"
    with pytest.raises(ValueError) as e:
        Visits(epsilon=Spike(at=[9]))
    assert str(e.value) == "epsilon=spike[9] gives 2.0 at t=9; it must be in [0, 1]"


def test_a_schedule_that_overflows_is_refused_as_infinite_at_that_time():
    # 1.5 ** t passes 1.8e308 (a float's largest) near t = 1751: OverflowError, read as inf
    with pytest.raises(ValueError) as e:
        check_schedule(
            "lr", "exp(1.0, 0.1, 1.5)", parse, 0, math.inf, low_open=True, horizon=10**9
        )
    assert str(e.value) == "lr=exp(1.0, 0.1, 1.5) gives inf at t=500000000; it must be in (0, inf]"


FORMS = (
    "must be ('log'|'uniform'|'int', low, high), ('choice', (values...)) or "
    "('per', other field, (fractions...))"
)


def test_a_search_not_of_the_five_forms_is_refused_saying_what_they_are():
    for search in [["log", 0.1, 0.5], (), ("log", 0.1), ("choice", (0.5,), 1), ("normal", 0, 1)]:
        with pytest.raises(ValueError) as e:
            check_search(Demo, "gamma", search)
        assert str(e.value) == f"gamma: search {search!r} {FORMS}", str(e.value)


def test_a_range_search_needs_low_below_high_and_above_0_on_a_log_scale():
    for name, search in [
        ("gamma", ("log", 1e-3, 1)),
        ("gamma", ("uniform", 0, 1)),  # 0 is a valid gamma: fine on a linear scale
        ("steps", ("int", 1, 5)),
        ("alpha", ("log", 1e-3, 1)),  # a schedule field's numbers, checked as specs
        ("loss", ("choice", ("mse", "huber"))),
    ]:
        check_search(Demo, name, search)
    for name, search in [
        ("gamma", ("uniform", 0.5, 0.5)),
        ("gamma", ("uniform", 0.5, 0.25)),
        ("gamma", ("log", 0, 0.5)),
        ("ceiling", ("log", -1, 1)),
    ]:
        with pytest.raises(ValueError) as e:
            check_search(Demo, name, search)
        assert str(e.value) == f"{name}: search {search!r} needs low < high (low > 0 for log)"
    with pytest.raises(ValueError) as e:
        check_search(Demo, "alpha", ("uniform", 0.5, 2))
    assert str(e.value) == (
        "alpha: search ('uniform', 0.5, 2) leaves the valid range: alpha=2.0 gives 2.0 at t=0; "
        "it must be in (0, 1]"
    )
