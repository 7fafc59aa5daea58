"""What every Hydra app shares: one-line errors and typed config objects."""

from __future__ import annotations

import functools
import sys

from omegaconf import DictConfig, OmegaConf

from rl_uav.errors import ConfigError


def one_line_errors(fn):
    """Turn a ConfigError into ``error: <field> ...`` on stderr and exit status 2."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except ConfigError as e:
            print(f"error: {e}", file=sys.stderr)
            sys.exit(2)

    return wrapper


def typed(node: DictConfig, prefix: str, **context):
    """The dataclass behind a structured config group, validated (``context``: what
    the check needs from other groups, e.g. ``num_uavs``)."""
    obj = OmegaConf.to_object(node)
    return obj.validate(prefix=prefix, **context) if hasattr(obj, "validate") else obj
