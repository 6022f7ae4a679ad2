"""Config fields as command-line text, and back.

Every field of a config dataclass is a flag named after it (``--buffer-size`` sets
``buffer_size``), with the field's own help and default (:func:`add_config_flags`):
booleans are ``--double`` / ``--no-double``, lists are comma-separated (``--hidden 64,64``)
and dicts JSON. A sweep's ``--grid lr=1e-3,2.3e-3 n_step=1,20`` gives several values of
each field in one word (:func:`parse_grid`), its ``--seeds 0-4`` a list of seeds
(:func:`parse_seeds`), and :func:`as_flag` turns a value back into the ``train`` flag that
gives it, so that each cell of a sweep is an ordinary command line. Only the text is
handled here: a value's range is checked once, when the config is built
(:mod:`qlearn.config`).
"""

import argparse
import dataclasses
import json
import re


def _parse_field(f):
    """An argparse ``type`` for a config field that is not a bool (those are on/off flags)."""
    if f.type in (int, float):

        def number(text):
            try:
                return f.type(text)
            except ValueError:
                raise argparse.ArgumentTypeError(
                    f"{text!r} is not {'an integer' if f.type is int else 'a number'}"
                ) from None

        return number
    if f.type in (list, dict):

        def parse(text):
            try:
                value = json.loads(text if f.type is dict or text.startswith("[") else f"[{text}]")
            except (json.JSONDecodeError, RecursionError) as e:
                raise argparse.ArgumentTypeError(
                    f"{text[:40]!r} is not valid JSON: "
                    f"{e if isinstance(e, ValueError) else 'nested too deeply'}"
                ) from None
            return value

        return parse
    return str


def add_config_flags(parser, cls):
    """A ``--flag`` for every field of config class ``cls``, with the field's help and
    default; a flag not given is absent from the parsed arguments (see :func:`given`)."""
    for f in dataclasses.fields(cls):
        hint = {list: " (comma-separated, e.g. 64,64)", dict: " (JSON)"}.get(f.type, "")
        if f.type is bool:  # --double, --no-double
            parser.add_argument(
                f"--{f.name.replace('_', '-')}",
                dest=f.name,
                action=argparse.BooleanOptionalAction,
                default=argparse.SUPPRESS,
                help=f"{f.metadata['help']} [default: {f.default}]",
            )
            continue
        parser.add_argument(
            f"--{f.name.replace('_', '-')}",
            dest=f.name,
            type=_parse_field(f),
            default=argparse.SUPPRESS,
            help=f"{f.metadata['help']}{hint} [default: {f.default!s}]"
            if f.default is not dataclasses.MISSING
            else f"{f.metadata['help']}{hint}",
        )


def given(args, cls):
    """``{field: value}`` of the flags of :func:`add_config_flags` that ``args`` holds."""
    return {
        f.name: getattr(args, f.name) for f in dataclasses.fields(cls) if hasattr(args, f.name)
    }


def split_values(text):
    """Split on commas outside brackets: ``"[64],[64,64]"`` -> ``["[64]", "[64,64]"]``,
    ``"linear(1,0.1,5000),0.1"`` -> ``["linear(1,0.1,5000)", "0.1"]``."""
    values, depth, start = [], 0, 0
    for i, ch in enumerate(text):
        depth += ch in "([{"
        depth -= ch in ")]}"
        if ch == "," and depth == 0:
            values.append(text[start:i])
            start = i + 1
    return values + [text[start:]]


def parse_value(f, text):
    """A ``--grid`` value's text -> a value of config field ``f``'s type (its range is checked
    later, when the config is built). As a ``train`` flag's text, except that a bool is
    true/false/1/0 (a flag is ``--x`` or ``--no-x``) and an integer may be written ``1e5``."""
    try:
        if f.type is bool:
            return {"true": True, "1": True, "false": False, "0": False}[text.lower()]
        if f.type is int:
            number = float(text)  # 1e5 is an integer too
            if number != int(number):
                raise ValueError
            return int(number)
        if f.type is float:
            return float(text)
        if f.type is list:
            return json.loads(text if text.startswith("[") else f"[{text}]")
        if f.type is dict:
            return json.loads(text)
    except (KeyError, ValueError):
        kind = {
            bool: "true or false",
            int: "an integer",
            float: "a number",
            list: "a list like [64,64]",
            dict: "a JSON object",
        }[f.type]
        raise ValueError(f"--grid {f.name}={text}: {text!r} is not {kind}") from None
    return text


def parse_seeds(text):
    """``"0-4"`` -> [0, 1, 2, 3, 4]; ``"0,2,7"`` and ``"0-2,9"`` also work."""
    seeds = []
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m or (m[2] is not None and int(m[2]) < int(m[1])):
            raise ValueError(f"--seeds {text!r}: expected integers >= 0 like 0-4 or 0,2,7")
        seeds += range(int(m[1]), int(m[2] or m[1]) + 1)
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds {text!r} names a seed twice")
    return seeds


def parse_grid(cls, items):
    """``["lr=1e-3,2.3e-3", "n_step=1,20"]`` -> ``[("lr", [("1e-3", "1e-3"), ...]), ...]``:
    each setting with the (text, value) pairs of its values."""
    by_name = {f.name: f for f in dataclasses.fields(cls)}
    grid = []
    for item in items:
        name, sep, values = item.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or not values:
            raise ValueError(f"--grid {item!r}: expected NAME=VALUE1,VALUE2,...")
        if name not in by_name or name == "seed":
            hint = "; use --seeds for seeds" if name == "seed" else ""
            raise ValueError(
                f"--grid {item!r}: unknown setting {name!r}{hint}; valid: "
                f"{', '.join(n for n in by_name if n != 'seed')}"
            )
        if name in (n for n, _ in grid):
            raise ValueError(f"--grid names {name!r} twice; give all its values in one item")
        texts = split_values(values)
        grid.append((name, [(t, parse_value(by_name[name], t)) for t in texts]))
    return grid


def as_flag(name, value):
    """A config value as the ``train`` flag that gives it."""
    flag = f"--{name.replace('_', '-')}"
    if isinstance(value, bool):
        return [flag if value else f"--no-{name.replace('_', '-')}"]
    if isinstance(value, list):
        text = ",".join(str(v) for v in value)
    else:
        text = json.dumps(value) if isinstance(value, dict) else str(value)
    # argparse reads "--low -2.4,-3" as two flags; "--low=-2.4,-3" cannot be misread
    return [f"{flag}={text}"] if text.startswith("-") else [flag, text]
