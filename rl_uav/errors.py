"""One error type for bad user input, so every entry point can print it as one line."""

import dataclasses
import math


class ConfigError(ValueError):
    """A configuration value outside its allowed range.

    The message always starts with the dotted field name, e.g.
    ``scenario.priority_ratio must be in [0, 1], got 1.5``.
    """

    def __init__(self, field: str, requirement: str, got=None):
        self.field = field
        msg = f"{field} {requirement}"
        if got is not None:
            msg += f", got {got!r}"
        super().__init__(msg)


def check_range(field: str, value, lo=None, hi=None, *, lo_open=False, hi_open=False):
    """Raise ConfigError unless lo <= value <= hi (open ends where asked)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(field, "must be a number", value)
    if isinstance(value, float) and not math.isfinite(value):  # NaN passes every comparison
        raise ConfigError(field, "must be a finite number", value)
    bad = (lo is not None and (value <= lo if lo_open else value < lo)) or (
        hi is not None and (value >= hi if hi_open else value > hi)
    )
    if bad:
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        lo_s = "-inf" if lo is None else _num(lo)
        hi_s = "inf" if hi is None else _num(hi)
        raise ConfigError(field, f"must be in {left}{lo_s}, {hi_s}{right}", value)


def check_choice(field: str, value, choices):
    if value not in choices:
        raise ConfigError(field, f"must be one of {', '.join(map(str, choices))}", value)


def _num(x) -> str:
    """A bound as written: whole numbers exactly (``9223372036854775807``, not ``9.22337e+18``)."""
    if isinstance(x, int):
        return str(x)
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def check_finite_fields(config, prefix: str) -> None:
    """Refuse NaN and infinity in every number of a dataclass config, lists of numbers
    included (a field is never allowed to mean infinity: none is documented so), before
    any range check of its own: so no field can be forgotten."""
    for field, value in non_finite(dataclasses.asdict(config), prefix):
        raise ConfigError(field, "must be a finite number", value)


def non_finite(obj, prefix: str = ""):
    """(dotted path, value) of every NaN or infinite number in a JSON-like object (lists by index)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        yield prefix or ".", obj
    elif isinstance(obj, (dict, list, tuple)):
        items = obj.items() if isinstance(obj, dict) else enumerate(obj)
        for k, v in items:
            yield from non_finite(v, f"{prefix}.{k}" if prefix else str(k))


def check_seed(value, field: str = "seed") -> int:
    """A seed: a whole number in [0, 2^63 - 1] (the top-level ``seed`` has no schema to type it)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(field, f"must be a whole number in [0, {_num(2**63 - 1)}]", value)
    check_range(field, value, 0, 2**63 - 1)
    return value
