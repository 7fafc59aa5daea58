"""What every Hydra app shares: the packaged configs, one-line errors, typed config objects."""

from __future__ import annotations

import functools
import sys

import hydra
from omegaconf import DictConfig, OmegaConf

from rl_uav.errors import ConfigError
from rl_uav.experiment.results import NonFiniteResults

#: the configs ship inside the package (``conf/`` mapped to ``rl_uav.conf``), so an
#: installed wheel runs from any folder
CONFIG_PATH = "pkg://rl_uav.conf"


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


def composition_summary(ex: BaseException) -> str | None:
    """One line for a Hydra composition error (unknown key or group option, bad override), else None."""
    from hydra.errors import ConfigCompositionException, MissingConfigException, OverrideParseException

    if isinstance(ex, MissingConfigException):
        options = [o for o in (getattr(ex, "options", None) or []) if not o.endswith("schema")]  # not the typed bases
        name = getattr(ex, "missing_cfg_file", None) or str(ex).splitlines()[0]
        choices = f"; choose one of {', '.join(options)}" if options else ""
        return f"error: no config {name}{choices}"
    if isinstance(ex, (ConfigCompositionException, OverrideParseException)):
        first = str(ex).strip().splitlines()[0] if str(ex).strip() else type(ex).__name__
        cause = str(ex.__cause__).strip().splitlines()[0] if ex.__cause__ is not None and str(ex.__cause__).strip() else ""
        return f"error: {first}" + (f" ({cause})" if cause else "")
    return None


def hydra_app(config_name: str):
    """``hydra.main`` on the packaged configs, whose composition errors start with one summary line."""

    def decorate(task):
        app = hydra.main(config_path=CONFIG_PATH, config_name=config_name, version_base="1.3")(one_line_errors(task))

        @functools.wraps(app)
        def entry(*args, **kwargs):
            import hydra._internal.utils as hydra_utils

            report = hydra_utils.run_and_report

            def run_and_report(func):
                def summarised():
                    try:
                        return func()
                    except Exception as ex:
                        line = composition_summary(ex)
                        if line:
                            print(line, file=sys.stderr)
                        raise

                return report(summarised)

            hydra_utils.run_and_report = run_and_report  # Hydra prints its own details below our line
            try:
                return app(*args, **kwargs)
            finally:
                hydra_utils.run_and_report = report

        return entry

    return decorate


def typed(node: DictConfig, prefix: str, **context):
    """The dataclass behind a structured config group, validated (``context``: what
    the check needs from other groups, e.g. ``num_uavs``)."""
    obj = OmegaConf.to_object(node)
    return obj.validate(prefix=prefix, **context) if hasattr(obj, "validate") else obj
