"""What every Hydra app shares: the packaged configs, one-line errors, typed config objects."""

from __future__ import annotations

import functools
import os
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from rl_uav.errors import ConfigError
from rl_uav.experiment import runlock
from rl_uav.experiment.results import NonFiniteResults
from rl_uav import progress
from rl_uav.threads import threads_of_launcher

#: the configs ship inside the package (``conf/`` mapped to ``rl_uav.conf``), so an
#: installed wheel runs from any folder
CONFIG_PATH = "pkg://rl_uav.conf"
#: the apps whose output folder holds one run at a time (evaluate writes no folder)
LOCKED_APPS = ("train", "condense")


def one_line_errors(fn):
    """Turn a ConfigError into ``error: <field> ...`` on stderr (exit 2), a run that ended in
    NaN into one line (exit 1), Ctrl-C into one line (exit 130)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except ConfigError as e:
            print(f"error: {e}", file=sys.stderr)
            sys.exit(2)
        except NonFiniteResults as e:  # the run itself went wrong, not its input
            print(f"error: {e}", file=sys.stderr)
            sys.exit(1)
        except KeyboardInterrupt:
            print("interrupted (Ctrl-C): files already written are complete; nothing half-written was left", file=sys.stderr)
            sys.exit(130)

    return wrapper


def composition_summary(ex: BaseException, overrides: list[str] | None = None) -> str | None:
    """One line for a Hydra composition error naming the override, the key and what is
    allowed (unknown group option, group not in the defaults list, unknown key, wrong
    type, bad override syntax), else None (not a composition error: a bug keeps its traceback)."""
    import re
    from dataclasses import fields, is_dataclass

    from hydra.errors import ConfigCompositionException, MissingConfigException, OverrideParseException

    overrides = list(sys.argv[1:] if overrides is None else overrides)

    def given(key: str) -> str:  # the command line's override of key (the last one: Hydra's), else key itself
        return next((o for o in reversed(overrides) if o.lstrip("+~").split("=", 1)[0] == key), key)

    if isinstance(ex, MissingConfigException):
        missing = getattr(ex, "missing_cfg_file", None) or ""
        options = [o for o in (getattr(ex, "options", None) or []) if not o.endswith("schema")]  # not the typed bases
        if "/" in missing:
            group, value = missing.rsplit("/", 1)
            choices = f"; choose one of {', '.join(options)}" if options else ""
            return f"error: {given(group)}: {group} has no option {value!r}{choices}"
        return f"error: no config {missing or str(ex).splitlines()[0]}"
    if isinstance(ex, OverrideParseException):
        return f"error: cannot parse the override {getattr(ex, 'override', '') or ''}: {str(ex).strip().splitlines()[0]}".replace("  ", " ")
    if not isinstance(ex, ConfigCompositionException):
        return None
    first = str(ex).strip().splitlines()[0] if str(ex).strip() else type(ex).__name__
    m = re.match(r"Could not override '([^']+)'\. No match in the defaults list", first)
    if m:
        group = m.group(1)
        add = next((f"+{o}" for o in overrides if o.split("=", 1)[0] == group), f"+{group}=<option>")
        return f"error: {given(group)}: the {group} group has no default here; choose it with {add}"
    cause = ex.__cause__
    key = getattr(cause, "full_key", None)
    if cause is not None and key:
        from omegaconf.errors import ConfigAttributeError, ConfigKeyError, ValidationError

        owner = getattr(cause, "object_type", None)
        leaf = str(getattr(cause, "key", key.rsplit(".", 1)[-1]))
        parent = key.rsplit(".", 1)[0] if "." in key else ""
        if isinstance(cause, (ConfigAttributeError, ConfigKeyError)):
            if is_dataclass(owner):
                keys = [f.name for f in fields(owner)]
            else:
                node = getattr(cause, "parent_node", None)
                keys = [str(k) for k in node.keys() if k != "hydra"] if node is not None and hasattr(node, "keys") else []
            where = f"{parent} has no key {leaf!r}" if parent else f"no top-level key {leaf!r}"
            return f"error: {given(key)}: {where}" + (f"; its keys are {', '.join(keys)}" if keys else "")
        if isinstance(cause, ValidationError):
            kind = {f.name: getattr(f.type, "__name__", None) if isinstance(f.type, type) else str(f.type)
                    for f in fields(owner)}.get(leaf) if is_dataclass(owner) else None
            value = given(key).split("=", 1)[1] if "=" in given(key) else "?"
            detail = str(cause).strip().splitlines()[0]
            return f"error: {given(key)}: {key} must be {kind or 'of its type'}, got {value!r} ({detail})"
    detail = str(cause).strip().splitlines()[0] if cause is not None and str(cause).strip() else ""
    return f"error: {first}" + (f" ({detail})" if detail else "")


def hydra_app(config_name: str):
    """``hydra.main`` on the packaged configs: composition errors as one line and exit 2
    (Hydra's own detail with HYDRA_FULL_ERROR=1), one run per output folder (a live run
    already there is refused before Hydra writes into it), the launcher's thread share."""

    def decorate(task):
        @functools.wraps(task)
        def job(cfg: DictConfig):
            out = Path(HydraConfig.get().runtime.output_dir)
            _cap_threads_to_launcher_share()
            progress.set_enabled(OmegaConf.select(cfg, "train.progress", default=True))  # stage 1's and the planners' bars too
            from rl_uav.experiment.preflight import remember_schemas

            remember_schemas()  # the next bad key or type is answered before torch loads
            if config_name not in LOCKED_APPS:
                return task(cfg)
            stale = runlock.acquire(out)  # already held when run_job's hook took it
            if stale and "train" in cfg and not OmegaConf.select(cfg, "train.resume"):
                runlock.refuse_stale(out)  # only a resume continues what a killed run left
            try:
                return task(cfg)
            finally:
                runlock.release(out)

        app = hydra.main(config_path=CONFIG_PATH, config_name=config_name, version_base="1.3")(one_line_errors(job))

        @functools.wraps(task)
        def entry(*args, **kwargs):
            import hydra._internal.utils as hydra_utils
            import hydra.core.utils as hydra_core_utils

            report, configure_log = hydra_utils.run_and_report, hydra_core_utils.configure_log

            def run_and_report(func):
                def summarised():
                    try:
                        return func()
                    except runlock.FolderBusy as e:
                        print(f"error: {e}", file=sys.stderr)
                        sys.exit(2)
                    except Exception as ex:
                        line = None if os.environ.get("HYDRA_FULL_ERROR") == "1" else composition_summary(ex)
                        if line:
                            from rl_uav.experiment.preflight import remember_schemas

                            remember_schemas()  # loaded for this answer: the next one comes before torch
                            print(line, file=sys.stderr)
                            sys.exit(2)
                        raise

                return report(summarised)

            def lock_then_configure_log(*a, **kw):
                # run_job calls this after making the output folder and before it writes
                # .hydra/ and the log there: a live run in the folder is refused first
                job_logging = HydraConfig.get().job_logging if HydraConfig.initialized() else None
                # run_job's own call (a launcher also calls it for Hydra's logging, with no job set up);
                # a stale lock is judged by the job, which knows train.resume
                if config_name in LOCKED_APPS and a and job_logging is not None and a[0] is not None and a[0] == job_logging:
                    runlock.acquire(Path(HydraConfig.get().runtime.output_dir))
                return configure_log(*a, **kw)

            hydra_utils.run_and_report = run_and_report
            hydra_core_utils.configure_log = lock_then_configure_log
            try:
                return app(*args, **kwargs)
            finally:
                hydra_utils.run_and_report = report
                hydra_core_utils.configure_log = configure_log

        return entry

    return decorate


def _cap_threads_to_launcher_share() -> None:
    """In a parallel multirun, each job's threads at most its share of the cores
    (``rl_uav.threads``): an explicit OMP_NUM_THREADS=4 under 2 joblib jobs on 4 cores gets 2."""
    hc = HydraConfig.get()
    if str(hc.mode) != "RunMode.MULTIRUN":
        return
    share = threads_of_launcher(hc.launcher)
    import torch

    if torch.get_num_threads() > share:
        torch.set_num_threads(share)


def typed(node: DictConfig, prefix: str, **context):
    """The dataclass behind a structured config group, validated (``context``: what
    the check needs from other groups, e.g. ``num_uavs``)."""
    obj = OmegaConf.to_object(node)
    return obj.validate(prefix=prefix, **context) if hasattr(obj, "validate") else obj
