"""The checks an entry point makes before torch loads: answers to a bad command in seconds.

Importing torch, tensordict and torchrl takes 4-12 s on a busy 2-core machine; the
config schemas live beside the code that needs them (and so import torch). What
needs no schema is checked first, by Hydra itself: the command line's config-group
choices (``+algo=nope``, ``graph=nosuch``, ``algo=iql`` without its ``+``) are composed
against the packaged YAML files with empty stand-ins for the schemas, and the top-level
``seed`` is range-checked. A mistake there is one line and exit 2 before any heavy
import; everything else (unknown keys, types, ranges) is checked by the full
composition and the schemas' own checks afterwards, in the same one-line form.
"""

from __future__ import annotations

import copy
import os
import sys
from pathlib import Path

from rl_uav.threads import apply_thread_policy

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
        if ov.key_or_group == "seed" and not ov.is_sweep_override() and not ov.is_delete():
            from rl_uav.errors import ConfigError, check_seed

            try:
                check_seed(ov.value())
            except ConfigError as e:
                return f"error: {e}"
    chosen = [ov for ov in parsed if ov.key_or_group in groups]
    fixed = [ov.input_line for ov in chosen if not ov.is_sweep_override()]
    trials = [fixed]
    for ov in chosen:  # each option of a swept group, beside the fixed choices
        if ov.is_sweep_override():
            values = list(ov.sweep_string_iterator()) if ov.is_choice_sweep() else []  # ranges, globs: Hydra's own
            prefix = "+" if ov.is_add() else "++" if ov.is_force_add() else ""
            trials += [[*fixed, f"{prefix}{ov.key_or_group}={v}"] for v in values]
    try:
        _compose_each(config_name, trials)
    except HydraException as ex:
        from rl_uav.experiment.cli import composition_summary

        return composition_summary(ex, overrides)
    except Exception:
        return None  # not a group choice's fault: the full composition says what is wrong
    return None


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


def _compose_each(config_name: str, trials: list[list[str]]) -> None:
    """Hydra's composition of each trial's group choices, the schemas empty stand-ins
    (removed after: the full composition stores the real ones)."""
    from hydra import compose, initialize_config_module
    from hydra.core.config_store import ConfigStore
    from hydra.core.global_hydra import GlobalHydra

    store = ConfigStore.instance()
    added = []
    try:
        for group, name in _schema_names():
            node = store.repo
            for part in group.split("/"):
                node = node.setdefault(part, {})
            if f"{name}.yaml" not in node:
                store.store(group=group, name=name, node={})
                added.append((node, f"{name}.yaml", node[f"{name}.yaml"]))
        for overrides in trials:
            GlobalHydra.instance().clear()
            with initialize_config_module(config_module="rl_uav.conf", version_base="1.3"):
                compose(config_name, overrides=overrides)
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
