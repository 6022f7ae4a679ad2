"""Config dataclasses whose fields document themselves.

Each hyperparameter is declared as ``name: type = doc(default, "what it means")``; the
help text lives next to the default, the CLI turns it into ``--name`` with that help, and
``config.json`` stores the dataclass as a plain dict.
"""

import dataclasses
import math


def doc(default, help):
    """A dataclass field with a default and its one-line documentation."""
    if isinstance(default, (list, dict)):
        return dataclasses.field(default_factory=lambda: type(default)(default),
                                 metadata={"help": help})
    return dataclasses.field(default=default, metadata={"help": help})


def to_dict(config):
    return dataclasses.asdict(config)


def from_dict(cls, values, base=None):
    """``cls`` with ``values`` applied over ``base`` (or the defaults); unknown keys are an
    error that lists the valid ones."""
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ValueError(f"unknown setting(s) {unknown} for {cls.__name__}; valid: "
                         f"{', '.join(sorted(names))}")
    return dataclasses.replace(base if base is not None else cls(), **values)


def check_positive_int(name, value):
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name}={value!r} must be a positive integer")


def check_in(name, value, low, high, *, low_open=False):
    ok = isinstance(value, (int, float)) and math.isfinite(value) and (
        low < value <= high if low_open else low <= value <= high)
    if not ok:
        raise ValueError(f"{name}={value!r} must be in {'(' if low_open else '['}{low}, {high}]")
