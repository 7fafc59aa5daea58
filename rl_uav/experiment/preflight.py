"""The checks an entry point makes before torch loads: answers to a bad command in seconds.

Importing torch, tensordict and torchrl takes 4-12 s on a busy 2-core machine; the
config schemas live beside the code that needs them (and so import torch). What
needs no schema is checked first, by Hydra itself: the command line's config-group
choices (``+algo=nope``, ``graph=nosuch``, ``algo=iql`` without its ``+``) are composed
against the packaged YAML files with empty stand-ins for the schemas, and the top-level
``seed`` is range-checked. Once any run has loaded the real schemas, their fields
(names, simple types, defaults) are kept in a small cache keyed by the package's own
files (:func:`remember_schemas`), and the stand-ins are built from it: then unknown keys
and wrong types are answered before torch loads too. The cache also keeps each schema's
constant ranges, read from its ``validate`` method's source (:func:`constant_bounds`:
``check_range(f"{prefix}.x", self.x, 0, 1)`` with literal bounds, unconditional or
guarded only by ``self.x is not None``), so an out-of-range value is answered before
torch too, with the message the schema's own check prints. A mistake is one line and
exit 2; what only the real code can judge (ranges that depend on other fields or on the
context, cross-field checks) is checked afterwards by the full composition and the
schemas' own checks, in the same one-line form.
"""

from __future__ import annotations

import copy
import os
import re
import sys
from pathlib import Path

from rl_uav.threads import apply_thread_policy

#: a plain seed override (``seed=3``, ``scenario.seed=0``): what a batch of runs varies, so what
#: the preflight composes at its extremes only and the batched launcher sets on copies of one
#: composed config (``hydra_plugins.rl_uav_batched``)
PLAIN_SEED = re.compile(r"^(seed|scenario\.seed)=(-?[0-9]+)$")

#: Hydra's flags after which its own handling is wanted (help, shell completion, other configs)
_HYDRA_OWN = ("-h", "--help", "--hydra-help", "--info", "-i", "-cp", "--config-path", "-cn", "--config-name",
              "-cd", "--config-dir", "--shell-completion", "-sc", "--experimental-rerun")


def preflight(config_name: str, argv: list[str] | None = None) -> None:
    """Apply the thread policy, then refuse a bad group choice or seed in one line (exit 2)."""
    apply_thread_policy()
    argv = sys.argv[1:] if argv is None else argv
    if os.environ.get("HYDRA_FULL_ERROR") == "1" or any(a.split("=")[0] in _HYDRA_OWN for a in argv):
        return
    overrides = [a for a in argv if not a.startswith("-")]
    line = group_choice_error(config_name, overrides)
    if line is None and not {"-m", "--multirun"} & set(argv):
        line = busy_run_dir(overrides)
    if line:
        print(line, file=sys.stderr)
        sys.exit(2)


def group_choice_error(config_name: str, overrides: list[str]) -> str | None:
    """One ``error: ...`` line for the first bad config-group choice or seed, else None."""
    try:
        from hydra.core.override_parser.overrides_parser import OverridesParser
        from hydra.errors import HydraException

        parsed = OverridesParser.create().parse_overrides(overrides)
    except Exception:  # a malformed override: the full composition reports it
        return None
    groups = _groups()
    for ov in parsed:
        if ov.key_or_group == "seed" and not ov.is_delete() and (not ov.is_sweep_override() or ov.is_choice_sweep()):
            from rl_uav.errors import ConfigError, check_seed

            try:  # every seed of a sweep: no trial below composes them all
                for value in (ov.sweep_iterator() if ov.is_sweep_override() else [ov.value()]):
                    check_seed(value)
            except ConfigError as e:
                return f"error: {e}"
    if any(ov.key_or_group == "hydra.searchpath" for ov in parsed):
        return None  # config folders of the user's own: only the full composition sees their options
    if any(ov.key_or_group == "algo" and not ov.is_sweep_override() and str(ov.value()) in _plugin_names() for ov in parsed):
        return None  # a plug-in's algo config is stored when its package loads: the full composition judges it
    schemas = cached_schemas()
    # with the cached schemas every override is checked (Hydra's own keys aside), else the group choices only
    chosen = [ov for ov in parsed if (ov.key_or_group in groups or (schemas is not None and not ov.key_or_group.startswith("hydra.")))]
    fixed = [ov.input_line for ov in chosen if not ov.is_sweep_override()]
    swept = []  # each swept override's choices as override strings (ranges, globs: Hydra's own)
    for ov in chosen:
        if ov.is_sweep_override():
            if not ov.is_choice_sweep():
                return None  # a range or glob: only the full composition expands it
            prefix = "+" if ov.is_add() else "++" if ov.is_force_add() else ""
            values = list(ov.sweep_string_iterator())
            if all(PLAIN_SEED.match(f"{ov.key_or_group}={v}") for v in values):
                # a seed's bounds are a range: its smallest and largest values judge every one
                # (a sweep of 15 seeds composes 2 trials, not 15: 0.4 s each)
                values = sorted({min(values, key=int), max(values, key=int)}, key=int)
            swept.append([f"{prefix}{ov.key_or_group}={v}" for v in values])
    # each option of each swept override, beside the fixed choices and the first option of every
    # other swept one: a job of the sweep (never the fixed choices alone, which can lack a swept
    # group that a fixed key needs: -m +algo=iql,vdn algo.gamma=0.9)
    trials = [] if swept else [fixed]
    for i, options in enumerate(swept):
        others = [opts[0] for j, opts in enumerate(swept) if j != i]
        trials += [[*fixed, *others, v] for v in options]
    from rl_uav.experiment.launchers import expose_launcher_plugin

    expose_launcher_plugin()  # hydra/launcher=batched is a choice too
    try:
        composed = _compose_each(config_name, trials, schemas)
    except HydraException as ex:
        from hydra.errors import MissingConfigException
        from rl_uav.experiment.cli import composition_summary

        # only what the stand-ins judge as the real schemas would: a group choice, a key, a type
        cause = ex.__cause__
        judged = isinstance(ex, MissingConfigException) or "No match in the defaults list" in str(ex) or (
            cause is not None and getattr(cause, "full_key", None) and getattr(cause, "object_type", None) is not None)
        line = composition_summary(ex, overrides) if judged else None
        if line and ": algo has no option " in line and "; choose one of " in line:  # the installed plug-ins are options too
            head, listed = line.rsplit("; choose one of ", 1)
            line = f"{head}; choose one of {', '.join(sorted({*listed.split(', '), *_plugin_names()}))}"
        return line
    except Exception:
        return None  # not a group choice's fault: the full composition says what is wrong
    if schemas is not None:
        for cfg in composed:
            line = bounds_error(cfg, schemas)
            if line:
                return line
    return None


def bounds_error(cfg, schemas: dict) -> str | None:
    """One ``error: ...`` line for the first value of a composed config outside its schema's
    cached constant bounds (the top-level groups: ``scenario``, ``algo``, ...), else None."""
    from omegaconf import OmegaConf

    from rl_uav.errors import ConfigError, check_range

    bounds: dict[str, dict] = {}
    for schema in schemas.values():  # by class name, as the stand-ins are named; a name held twice
        got = bounds.setdefault(schema["class"], schema.get("bounds", {}))  # with other bounds: neither is used
        if got != schema.get("bounds", {}):
            bounds[schema["class"]] = {}
    for group in cfg:
        node = cfg.get(group)
        if not OmegaConf.is_dict(node) or not bounds.get(getattr(OmegaConf.get_type(node), "__name__", None)):
            continue
        for field_name, (lo, hi, lo_open, hi_open) in bounds[OmegaConf.get_type(node).__name__].items():
            try:
                value = node.get(field_name)
            except Exception:  # an interpolation only the full composition resolves
                continue
            if value is None or isinstance(value, bool) or not isinstance(value, (int, float)):
                continue  # None is the schema's own business (e.g. "from the CSV"); types were checked
            try:
                check_range(f"{group}.{field_name}", value, lo, hi, lo_open=lo_open, hi_open=hi_open)
            except ConfigError as e:
                return f"error: {e}"
    return None


def constant_bounds(cls) -> dict[str, list]:
    """``{field: [lo, hi, lo_open, hi_open]}`` of the range checks in ``cls.validate`` that hold
    whatever the context: ``check_range(f"{prefix}.x", self.x, LO, HI, ...)`` with literal bounds
    (numbers, None, ``2**63 - 1``), as a statement of the method's body, or under
    ``if self.x is not None`` (alone or as the first term of an ``or``). A bound that reads
    another field or the context (``n_swap <= num_uavs``) is left to the real check."""
    import ast
    import inspect
    import textwrap

    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls.validate)))
    except (OSError, TypeError, SyntaxError, AttributeError):
        return {}
    func = tree.body[0]
    if not isinstance(func, ast.FunctionDef):
        return {}

    def literal(node):
        if isinstance(node, ast.Constant) and (node.value is None or (isinstance(node.value, (int, float)) and not isinstance(node.value, bool))):
            return node.value
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return -literal(node.operand)
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Pow, ast.Mult, ast.Add, ast.Sub)):
            a, b = literal(node.left), literal(node.right)
            ops = {ast.Pow: lambda: a**b, ast.Mult: lambda: a * b, ast.Add: lambda: a + b, ast.Sub: lambda: a - b}
            return ops[type(node.op)]()
        raise ValueError("not a literal")

    def checked(stmt) -> tuple[str, list] | None:
        call = stmt.value if isinstance(stmt, ast.Expr) else None
        if not (isinstance(call, ast.Call) and isinstance(call.func, ast.Name) and call.func.id == "check_range" and len(call.args) >= 2):
            return None
        name, value = call.args[0], call.args[1]
        if not (isinstance(name, ast.JoinedStr) and len(name.values) == 2 and isinstance(name.values[0], ast.FormattedValue)
                and isinstance(name.values[0].value, ast.Name) and name.values[0].value.id == "prefix"
                and isinstance(name.values[1], ast.Constant) and str(name.values[1].value).startswith(".")):
            return None
        field_name = name.values[1].value[1:]
        if not (isinstance(value, ast.Attribute) and isinstance(value.value, ast.Name) and value.value.id == "self" and value.attr == field_name):
            return None
        try:
            lo, hi = (literal(a) for a in (list(call.args[2:4]) + [ast.Constant(None)] * 2)[:2])
            opens = {k.arg: k.value.value if isinstance(k.value, ast.Constant) else None for k in call.keywords}  # True/False only
        except (ValueError, TypeError, KeyError):
            return None
        if set(opens) - {"lo_open", "hi_open"} or not all(isinstance(v, bool) for v in opens.values()):
            return None
        return field_name, [lo, hi, opens.get("lo_open", False), opens.get("hi_open", False)]

    def guards(test, field_name: str) -> bool:
        """``self.<field> is not None`` (or it ``or`` anything): the check runs whenever a value is given."""
        if isinstance(test, ast.BoolOp) and isinstance(test.op, ast.Or):
            test = test.values[0]
        return (isinstance(test, ast.Compare) and len(test.ops) == 1 and isinstance(test.ops[0], ast.IsNot)
                and isinstance(test.comparators[0], ast.Constant) and test.comparators[0].value is None
                and isinstance(test.left, ast.Attribute) and isinstance(test.left.value, ast.Name)
                and test.left.value.id == "self" and test.left.attr == field_name)

    out = {}
    for stmt in func.body:
        if isinstance(stmt, ast.If) and not stmt.orelse:
            for inner in stmt.body:
                got = checked(inner)
                if got and guards(stmt.test, got[0]):
                    out.setdefault(*got)
        else:
            got = checked(stmt)
            if got:
                out.setdefault(*got)
    return out


def _plugin_names() -> set[str]:
    """The names installed packages register in the entry-point groups ``rl_uav.learners`` and
    ``rl_uav.planners`` (read from their metadata: nothing is imported)."""
    from importlib import metadata

    return {ep.name for group in ("rl_uav.learners", "rl_uav.planners") for ep in metadata.entry_points(group=group)}


def busy_run_dir(overrides: list[str]) -> str | None:
    """One line when ``hydra.run.dir=D`` names a folder a live run holds (``rl_uav.experiment.runlock``)."""
    from rl_uav.experiment import runlock

    given = [o.split("=", 1)[1] for o in overrides if o.lstrip("+").split("=", 1)[0] == "hydra.run.dir" and "=" in o]
    if not given or "${" in given[-1]:
        return None
    holder = runlock.busy_holder(Path(given[-1]).expanduser())
    if holder is None:
        return None
    return f"error: hydra.run.dir {runlock.busy_message(given[-1], holder)}"


def _groups() -> set[str]:
    """The config groups of the packaged configs (folders under conf/), e.g. ``algo``, ``hydra/launcher``."""
    from importlib.resources import files

    root = files("rl_uav.conf")
    found = set()

    def walk(node, prefix):
        for child in node.iterdir():
            if child.is_dir() and not child.name.startswith(("_", ".")):
                found.add(prefix + child.name)
                walk(child, prefix + child.name + "/")

    walk(root, "")
    return found


def _compose_each(config_name: str, trials: list[list[str]], schemas: dict | None = None) -> list:
    """Hydra's composition of each trial's overrides (returned), the schemas stand-ins (built from
    the cache where there is one, else empty), removed after: the full composition stores the real ones."""
    from hydra import compose, initialize_config_module
    from hydra.core.config_store import ConfigStore
    from hydra.core.global_hydra import GlobalHydra

    store = ConfigStore.instance()
    added = []
    try:
        stand_ins = _stand_ins(schemas) if schemas is not None else {}
        for group, name in sorted({*_schema_names(), *stand_ins}):
            node = store.repo
            for part in group.split("/"):
                node = node.setdefault(part, {})
            if f"{name}.yaml" not in node:
                store.store(group=group, name=name, node=stand_ins.get((group, name), {}))
                added.append((node, f"{name}.yaml", node[f"{name}.yaml"]))
        composed = []
        for overrides in trials:
            GlobalHydra.instance().clear()
            with initialize_config_module(config_module="rl_uav.conf", version_base="1.3"):
                composed.append(compose(config_name, overrides=overrides))
        return composed
    finally:
        GlobalHydra.instance().clear()
        for node, name, stand_in in added:
            if node.get(name) is stand_in:  # what another import stored meanwhile stays
                node.pop(name)


def _schema_names() -> list[tuple[str, str]]:
    """(group, name) of every defaults entry of a packaged YAML that names no YAML file:
    the schemas the ConfigStore holds (``schema``, ``iql_schema``, ...)."""
    from importlib.resources import files

    import yaml

    names = []
    root = files("rl_uav.conf")
    for group in sorted(g for g in _groups() if not g.startswith("hydra")):  # Hydra's plugins store their own
        node = root
        for part in group.split("/"):
            node = node / part
        yamls = {f.name[:-5] for f in node.iterdir() if f.name.endswith(".yaml")}
        for f in node.iterdir():
            if not f.name.endswith(".yaml"):
                continue
            try:
                doc = yaml.safe_load(f.read_text()) or {}
            except yaml.YAMLError:
                continue
            for entry in doc.get("defaults", []) if isinstance(doc, dict) else []:
                if isinstance(entry, str) and entry != "_self_" and not entry.startswith("/") and entry not in yamls:
                    names.append((group, entry))
    return names


#: the field types a stand-in keeps (anything else is checked only by the real schema)
_TYPES = {"int": int, "float": float, "str": str, "bool": bool}


def _type_name(hint) -> str:
    """``int``, ``float | None``, ``list[int]``, ... for the simple types; else ``any``."""
    import typing

    if hint in _TYPES.values():
        return hint.__name__
    args = typing.get_args(hint)
    if type(None) in args and len(args) == 2:
        inner = _type_name(next(a for a in args if a is not type(None)))
        return f"{inner} | None" if inner in _TYPES else "any"
    if typing.get_origin(hint) is list and len(args) == 1 and args[0] in _TYPES.values():
        return f"list[{args[0].__name__}]"
    return "any"


def _type_of(name: str):
    from typing import Any, Optional

    if name.endswith(" | None"):
        return Optional[_TYPES[name[:-7]]]
    if name.startswith("list[") and name[5:-1] in _TYPES:
        return list[_TYPES[name[5:-1]]]
    return _TYPES.get(name, Any)


def _stand_ins(schemas: dict) -> dict[tuple[str, str], type]:
    """(group, name) -> a dataclass of the cached fields, named as the real schema (so the messages match)."""
    import dataclasses

    made = {}
    for key, schema in schemas.items():
        group, name = key.rsplit("/", 1)
        fields = []
        for field_name, type_name, default in schema["fields"]:
            if isinstance(default, (list, dict)):
                spec = dataclasses.field(default_factory=lambda d=default: copy.deepcopy(d))
            else:
                spec = dataclasses.field(default=default)
            fields.append((field_name, _type_of(type_name), spec))
        made[group, name] = dataclasses.make_dataclass(schema["class"], fields)
    return made


#: what a cache file holds: 2 = fields and constant bounds
_CACHE_FORMAT = 2


def _cache_path() -> Path | None:
    """``<cache>/rl_uav/schemas-<key>.json``, the key a hash of the package's source and config files
    (their sizes and times), so an edited schema is never checked against its old fields."""
    import hashlib

    import rl_uav

    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    # the cache's format is in the key: a process still running older code writes under another key
    digest = hashlib.sha256(f"{rl_uav.__version__};format {_CACHE_FORMAT}".encode())
    roots = [Path(rl_uav.__file__).parent]
    try:
        from importlib.resources import files

        roots.append(Path(str(files("rl_uav.conf"))))
    except Exception:
        return None
    for root in roots:
        for path in sorted(root.rglob("*")):
            if path.suffix in (".py", ".yaml"):
                st = path.stat()
                digest.update(f"{path.relative_to(root)}:{st.st_size}:{st.st_mtime_ns};".encode())
    return Path(base) / "rl_uav" / f"schemas-{digest.hexdigest()[:16]}.json"


#: the schemas a cache must hold to be used (and to be written): every group's, and IQL's. A
#: process that never registered them (``rl_uav.benchmark``, ``rl_uav.report``) leaves no cache,
#: and a cache without them is ignored: its empty stand-ins would refuse every valid key
_REQUIRED = ("scenario/schema", "channel/schema", "graph/schema", "train/schema", "eval/schema", "logger/schema", "algo/iql_schema")


def cached_schemas() -> dict | None:
    """The cached schema fields of this very package, else None."""
    import json

    try:
        path = _cache_path()
        cache = json.loads(path.read_text()) if path is not None and path.is_file() else None
    except (OSError, ValueError):
        return None
    return cache if isinstance(cache, dict) and all(k in cache for k in _REQUIRED) else None


def remember_schemas() -> None:
    """Write the cache of the ConfigStore's schemas (called by a job, whose schemas are loaded);
    a no-op when it is there already or cannot be written."""
    import dataclasses
    import json
    import typing

    from hydra.core.config_store import ConfigStore
    from omegaconf import OmegaConf

    try:
        path = _cache_path()
        if path is None or cached_schemas() is not None:
            return
        schemas = {}

        def walk(node, prefix):
            for key, value in node.items():
                if isinstance(value, dict):
                    walk(value, f"{prefix}{key}/")
                elif key.endswith("schema.yaml") and prefix and not prefix.startswith("hydra"):
                    cls = OmegaConf.get_type(value.node)
                    if not dataclasses.is_dataclass(cls):
                        continue
                    hints = typing.get_type_hints(cls)
                    defaults = OmegaConf.to_container(value.node, resolve=False)
                    schemas[f"{prefix}{key[:-5]}"] = {"class": cls.__name__, "fields": [
                        [f.name, _type_name(hints.get(f.name)), defaults.get(f.name)] for f in dataclasses.fields(cls)],
                        # a plug-in's ranges are left to its own check: this cache's key hashes rl_uav's files only
                        "bounds": constant_bounds(cls) if cls.__module__.startswith("rl_uav.") else {}}

        walk(ConfigStore.instance().repo, "")
        if not all(k in schemas for k in _REQUIRED):
            return  # this process did not register the schemas: nothing to remember
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(schemas))
        os.replace(tmp, path)
    except Exception:  # a cache: never the reason a run fails
        return
