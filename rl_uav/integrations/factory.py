"""``make_env``: a GraphEnv from a suite task's name (or config overrides), in one call.

    env = rl_uav.make_env("paper", scenario_seed=0, batch_size=8)
    env = rl_uav.make_env(None, overrides=["scenario=walk", "channel.fading=none"], graph="kmeans")

It composes ``conf/train.yaml`` exactly as ``python -m rl_uav.train`` does (the task's
overrides, then yours), so the env is the one a training run of that task steps; the
graph comes from the stage-1 cache when a run (or an earlier call) already made it.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from importlib import resources

import yaml

from rl_uav.errors import ConfigError, check_range, check_seed

SUITE = "v2"


@lru_cache(maxsize=None)
def suite_tasks(version: str = SUITE) -> dict[str, dict]:
    """The tasks of ``conf/suite/<version>.yaml`` by name: each has ``overrides`` (Hydra
    overrides of ``conf/train.yaml``) and ``reference_graph`` (a ``conf/graph/`` name)."""
    path = resources.files("rl_uav.conf") / "suite" / f"{version}.yaml"
    if not path.is_file():
        raise ConfigError("suite", f"has no version {version} (no conf/suite/{version}.yaml)")
    tasks = yaml.safe_load(path.read_text())["tasks"]
    for name, task in tasks.items():
        if not isinstance(task.get("overrides"), list) or not isinstance(task.get("reference_graph"), str):
            raise ConfigError(f"suite.{version}.{name}", "needs overrides (a list) and reference_graph (a graph name)")
    return tasks


def compose_config(task: str | None = "paper", scenario_seed: int | None = 0, graph: str | None = None, overrides: Sequence[str] = ()):
    """The composed ``train`` config of a suite task (or of the defaults when ``task`` is None),
    with ``scenario.seed``, the graph (default: the task's reference graph) and ``overrides``."""
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from rl_uav.experiment.configs import register

    tasks = suite_tasks()
    if task is not None and task not in tasks:
        raise ConfigError("task", f"must be one of {', '.join(tasks)} (or None with overrides)", task)
    if isinstance(overrides, str):
        raise ConfigError("overrides", "must be a list of Hydra overrides, e.g. ['scenario=walk'], not one string", overrides)
    spec = tasks[task] if task is not None else {"overrides": [], "reference_graph": None}
    graph = graph or spec["reference_graph"]
    full = [*spec["overrides"], *([f"graph={graph}"] if graph else []), *([f"scenario.seed={check_seed(scenario_seed, 'scenario_seed')}"] if scenario_seed is not None else []), *overrides]
    register()
    try:
        if GlobalHydra.instance().is_initialized():  # inside a Hydra app: its search path holds rl_uav.conf
            return compose("train", overrides=full)
        with initialize_config_module("rl_uav.conf", version_base="1.3"):
            return compose("train", overrides=full)
    except (HydraException, OmegaConfBaseException) as e:
        raise ConfigError("overrides", f"do not compose ({str(e).strip().splitlines()[0]})", full) from None


def make_env(task: str | None = "paper", scenario_seed: int | None = 0, batch_size: int = 8, graph: str | None = None,
             overrides: Sequence[str] = (), seed: int = 0, **env_options):
    """A :class:`~rl_uav.envs.GraphEnv` of suite task ``task`` (``rl_uav.integrations.suite_tasks()``
    lists them; None: the defaults of ``conf/train.yaml``) with ``batch_size`` parallel episodes.

    ``scenario_seed`` fixes the users (``scenario.seed``; None keeps the task's), ``graph`` the
    condenser (a ``conf/graph/`` name; default the task's reference graph), ``overrides`` any
    further Hydra overrides (``"channel.fading=none"``, ``"scenario.num_uavs=4"``), ``seed`` the
    env's own draws (starts, fading). ``env_options`` go to ``GraphEnv`` (``reward``,
    ``user_features``, ``reward_channel``, ``illegal_action``, ``fixed_start``). The graph is
    built by stage 1, or loaded from its cache (``graph.cache_dir``)."""
    from rl_uav.experiment.training import Task

    check_range("batch_size", batch_size, 1, 1_000_000)
    cfg = compose_config(task, scenario_seed, graph, overrides)
    fixed_start = env_options.pop("fixed_start", None)
    return Task.from_config(cfg).env(int(batch_size), check_seed(seed), fixed_start, **env_options)
