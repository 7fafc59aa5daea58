"""Where ``+algo=<name>`` finds its algorithm: built-ins, installed plugins, or a ``_target_``.

Three ways an algorithm enters ``python -m rl_uav.train``, none of which edits ``rl_uav/``:

* **built-in**: the learners of :mod:`rl_uav.learners` and the planners of :mod:`rl_uav.planners`;
* **entry point**: an installed package declares, in its ``pyproject.toml``,
  ``[project.entry-points."rl_uav.learners"] bandit = "my_package:Bandit"`` (or group
  ``rl_uav.planners``); the class's ``config_class`` is stored as ``algo/<name>`` (its
  defaults) and ``algo/<name>_schema``, so ``+algo=bandit algo.epsilon=0.2`` composes and
  Hydra validates the node against the dataclass;
* **_target_**: an algo YAML (in a ``--config-dir`` or a ``hydra.searchpath`` entry) with
  ``_target_: my_package.Bandit``; the node, less ``_target_``, is merged into the class's
  ``config_class`` (unknown keys and wrong types are refused by that merge).

Discovery keeps one entry per (name, value): a venv that sees two ``*.dist-info`` of one
distribution (an editable install beside an older one) lists its entry points twice.
"""

from __future__ import annotations

import dataclasses
import importlib
import logging
from dataclasses import dataclass
from importlib import metadata

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from rl_uav.errors import ConfigError

GROUPS = {"learner": "rl_uav.learners", "planner": "rl_uav.planners"}
log = logging.getLogger("rl_uav.registry")


@dataclass(frozen=True)
class Algorithm:
    """One algorithm ``+algo=`` may choose: its class, and whether it is a planner (built
    with the whole task: it knows the model) or a learner (built with ``EnvInfo`` only)."""

    name: str
    cls: type
    kind: str  # "learner" | "planner"
    origin: str  # "built-in", "entry point <dist>: <module:attr>", or "_target_ <path>"


def builtin() -> dict[str, Algorithm]:
    from rl_uav.learners import LEARNERS
    from rl_uav.planners import PLANNERS

    out = {n: Algorithm(n, c, "learner", "built-in") for n, c in LEARNERS.items()}
    out.update({n: Algorithm(n, c, "planner", "built-in") for n, c in PLANNERS.items()})
    return out


def _entry_points(group: str) -> dict[str, list[metadata.EntryPoint]]:
    """The entry points of ``group`` by name, duplicates (same name, same value) dropped."""
    found: dict[str, list[metadata.EntryPoint]] = {}
    for ep in metadata.entry_points(group=group):
        same = found.setdefault(ep.name, [])
        if all(e.value != ep.value for e in same):
            same.append(ep)
    return found


def _dist_name(ep: metadata.EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    return getattr(dist, "name", None) or "?"


def plugins() -> dict[str, Algorithm | ConfigError]:
    """Installed algorithms by name; a name that cannot be used (two packages claim it, it
    shadows a built-in, its class does not load or lacks ``config_class``) maps to the
    error a run choosing it gets, so one broken plugin does not stop the others."""
    taken = builtin()
    out: dict[str, Algorithm | ConfigError] = {}
    for kind, group in GROUPS.items():
        for name, eps in _entry_points(group).items():
            where = ", ".join(f"{_dist_name(e)} ({e.value})" for e in eps)
            if name in taken or name in out:
                err = ConfigError("algo", f"{name} from entry point group {group} ({where}) is also a {'built-in' if name in taken else 'plugin'}: the plugin is ignored")
                log.warning("%s", err)
                continue
            if len(eps) > 1:
                out[name] = ConfigError("algo", f"{name} is registered twice in entry point group {group}: {where}; uninstall one")
                continue
            try:
                cls = eps[0].load()
            except Exception as e:  # a plugin's own import error, reported when it is chosen
                out[name] = ConfigError("algo", f"{name} (entry point {eps[0].value}) failed to import: {type(e).__name__}: {e}")
                continue
            problem = _interface_problem(cls, kind)
            out[name] = ConfigError("algo", f"{name} (entry point {eps[0].value}) {problem}") if problem else Algorithm(name, cls, kind, f"entry point {_dist_name(eps[0])}: {eps[0].value}")
    return out


def _interface_problem(cls, kind: str) -> str | None:
    from rl_uav.learners.base import Learner
    from rl_uav.planners.base import Planner

    base = Planner if kind == "planner" else Learner
    if not (isinstance(cls, type) and issubclass(cls, base)):
        return f"is not a subclass of {base.__module__}.{base.__name__}"
    config = getattr(cls, "config_class", None)
    if not (isinstance(config, type) and dataclasses.is_dataclass(config)):
        return "has no dataclass config_class"
    if "name" not in {f.name for f in dataclasses.fields(config)}:
        return f"has a config_class ({config.__name__}) without a name field"
    return None


def available() -> dict[str, Algorithm]:
    """Every usable algorithm: built-ins first, then the installed plugins."""
    return {**builtin(), **{n: a for n, a in plugins().items() if isinstance(a, Algorithm)}}


def names_line(algos: dict[str, Algorithm] | None = None) -> str:
    algos = available() if algos is None else algos
    return ", ".join(algos)


def store_plugin_configs(cs) -> None:
    """Each usable plugin's config in the ConfigStore: ``algo/<name>`` (its defaults, named
    ``name``) and ``algo/<name>_schema`` (what a shipped YAML lists in its defaults)."""
    for name, algo in plugins().items():
        if not isinstance(algo, Algorithm):
            continue
        cs.store(group="algo", name=f"{name}_schema", node=algo.cls.config_class)
        cs.store(group="algo", name=name, node=OmegaConf.merge(OmegaConf.structured(algo.cls.config_class), {"name": name}))


def import_target(path: str) -> type:
    """The class that ``_target_: package.module.Class`` names."""
    module, _, attr = str(path).rpartition(".")
    if not module:
        raise ConfigError("algo._target_", "must be a dotted path package.module.Class", path)
    try:
        obj = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as e:
        raise ConfigError("algo._target_", f"cannot be imported ({type(e).__name__}: {e})", path) from None
    return obj


def resolve(node: DictConfig) -> tuple[Algorithm, object]:
    """(the algorithm, its typed and validated config object) of a composed ``algo`` node."""
    if "_target_" in node:
        target = node["_target_"]
        cls = import_target(target)
        kind = "planner" if _is_planner(cls) else "learner"
        problem = _interface_problem(cls, kind)
        if problem:
            raise ConfigError("algo._target_", problem, target)
        fields = OmegaConf.to_container(node, resolve=True)
        fields.pop("_target_")
        if "name" not in fields:
            raise ConfigError("algo.name", f"is required beside _target_ (the name results.json and the scheme carry), e.g. name: {getattr(cls.config_class, 'name', 'mine')}")
        cfg = _typed(cls.config_class, fields)
        return Algorithm(str(getattr(cfg, "name")), cls, kind, f"_target_ {target}"), cfg
    name = node.get("name", None)
    algos = available()
    if name not in algos:
        broken = plugins().get(name)
        if isinstance(broken, ConfigError):
            raise broken
        raise ConfigError("algo.name", f"must be one of {names_line(algos)}", name)
    algo = algos[name]
    cfg = OmegaConf.to_object(node)
    if type(cfg) is not algo.cls.config_class:
        chosen = next((n for n, a in algos.items() if a.cls.config_class is type(cfg)), type(cfg).__name__)
        raise ConfigError("algo.name", f"is {name} but the algo group is {chosen}: choose the algorithm with +algo={name}, not algo.name")
    return algo, (cfg.validate(prefix="algo") if hasattr(cfg, "validate") else cfg)


def _is_planner(cls) -> bool:
    from rl_uav.planners.base import Planner

    return isinstance(cls, type) and issubclass(cls, Planner)


def _typed(config_class: type, fields: dict):
    """``fields`` merged into ``config_class``'s defaults: a key it lacks or a value of the
    wrong type becomes one line naming the field."""
    try:
        merged = OmegaConf.merge(OmegaConf.structured(config_class), fields)
    except OmegaConfBaseException as e:
        key = getattr(e, "full_key", None) or getattr(e, "key", None) or "?"
        reason = str(e).strip().splitlines()[0]
        raise ConfigError(f"algo.{key}", f"is refused by {config_class.__name__}: {reason}") from None
    cfg = OmegaConf.to_object(merged)
    return cfg.validate(prefix="algo") if hasattr(cfg, "validate") else cfg


def build(algo: Algorithm, cfg, task, seed: int):
    """The learner (from ``EnvInfo`` only) or planner (from the whole task) ``algo`` names."""
    if algo.kind == "planner":
        return algo.cls(cfg, task, seed)
    return algo.cls(cfg, task.env_info(), seed)
