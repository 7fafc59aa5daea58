"""BenchMARL task classes for the suite's tasks (BenchMARL 1.5.2's ``TaskClass`` API).

BenchMARL 1.5.2 needs torchrl<0.12 and rl_uav torchrl 0.15, so this module runs in a venv
of its own (``experiments/integrations/benchmarl_venv.sh``; docs/integrations.md):

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig
    from rl_uav.integrations.benchmarl import RlUavTask

    task = RlUavTask.PAPER.get_task()          # or get_task({"scenario_seed": 3, "overrides": [...]})
    Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(), model_config=MlpConfig.get_from_yaml(),
               critic_model_config=MlpConfig.get_from_yaml(), seed=0, config=ExperimentConfig.get_from_yaml()).run()

Every suite task of ``conf/suite/v2.yaml`` is a member (its name upper-cased). The env is
:func:`rl_uav.make_env`'s GraphEnv as it is, no adapter: the models read
``("agents", "observation")`` (position, slot / horizon, mask), the policies mask with
``("agents", "action_mask")``, and the per-agent dones are the env's own.
"""

from __future__ import annotations

import copy
from typing import Any, Callable

from benchmarl.environments.common import Task, TaskClass
from torchrl.data import Composite
from torchrl.envs import EnvBase

from rl_uav.envs.graph_env import GROUP
from rl_uav.integrations.factory import suite_tasks

__all__ = ["RlUavClass", "RlUavTask", "DEFAULT_CONFIG"]

#: a task's config: make_env's arguments besides the task's name and the batch
DEFAULT_CONFIG: dict[str, Any] = {"scenario_seed": 0, "graph": None, "overrides": [], "env_options": {}}


class RlUavClass(TaskClass):
    """How BenchMARL builds and reads an rl_uav task (``self.name``: the suite task, upper case)."""

    def __init__(self, name: str, config: dict[str, Any] | None):
        unknown = set(config or {}) - set(DEFAULT_CONFIG)
        if unknown:
            raise ValueError(f"rl_uav task config: unknown keys {sorted(unknown)}; allowed: {', '.join(DEFAULT_CONFIG)}")
        super().__init__(name, {**copy.deepcopy(DEFAULT_CONFIG), **(config or {})})

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None, device) -> Callable[[], EnvBase]:
        from rl_uav.integrations.factory import make_env

        if continuous_actions:
            raise ValueError("rl_uav tasks have discrete actions (moves on the waypoint graph) only")
        config = copy.deepcopy(self.config)
        task = self.name.lower()
        return lambda: make_env(task, scenario_seed=config["scenario_seed"], batch_size=num_envs, graph=config["graph"],
                                overrides=list(config["overrides"]), seed=int(seed or 0), **config["env_options"])

    def supports_continuous_actions(self) -> bool:
        return False

    def supports_discrete_actions(self) -> bool:
        return True

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return int(env.horizon)

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return env.group_map

    def observation_spec(self, env: EnvBase) -> Composite:
        # what the models read: the flat observation only (the env's other agent keys are ids and masks)
        spec = env.full_observation_spec_unbatched
        return Composite({GROUP: Composite({"observation": spec[GROUP, "observation"].clone()}, shape=spec[GROUP].shape)})

    def info_spec(self, env: EnvBase) -> Composite | None:
        return None

    def state_spec(self, env: EnvBase) -> Composite | None:
        return None  # centralised critics read every agent's observation

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        spec = env.full_observation_spec_unbatched
        return Composite({GROUP: Composite({"action_mask": spec[GROUP, "action_mask"].clone()}, shape=spec[GROUP].shape)})

    @staticmethod
    def env_name() -> str:
        return "rl_uav"

    @staticmethod
    def log_info(batch) -> dict[str, float]:
        """The slot metrics of the collected batch, beside BenchMARL's reward curves."""
        nxt = batch.get("next")
        return {f"rl_uav/{k}": float(nxt.get(k).float().mean()) for k in ("total_mbps", "priority_mbps", "illegal_moves") if k in nxt.keys()}


def _task_enum() -> type[Task]:
    members = {name.upper(): None for name in suite_tasks()}
    enum = Task("RlUavTask", members, module=__name__)
    enum.associated_class = staticmethod(lambda: RlUavClass)
    enum.get_from_yaml = _defaults_or_yaml
    enum.__doc__ = "The suite's tasks (conf/suite/v2.yaml) as a BenchMARL Task enum."
    return enum


def _defaults_or_yaml(self, path: str | None = None) -> TaskClass:
    """BenchMARL loads a task's config from its own conf/task/ folder; an rl_uav task has
    none there: the defaults (:data:`DEFAULT_CONFIG`), or a YAML file's keys over them."""
    if path is None:
        return self.get_task(config={})
    from benchmarl.utils import _read_yaml_config

    return self.get_task(config=_read_yaml_config(path))


RlUavTask = _task_enum()
