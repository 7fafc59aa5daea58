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

Scored like any scheme (:func:`train_and_score`): BenchMARL trains on the task for the task's
budget in env steps, then rl_uav evaluates the policy with its own protocol (the greedy
policy from the fixed starts, one rollout per fading draw) and writes an rl_uav job into the
benchmark's store, ``<store>/<task hash>/benchmarl_<algo>/s<S>_l<L>/``, which
``python -m rl_uav.benchmark row=benchmarl_mappo run=false`` then scores and publishes:

    python experiments/integrations/benchmarl_run.py --algo mappo --task paper --store benchmark_runs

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

__all__ = ["RlUavClass", "RlUavTask", "DEFAULT_CONFIG", "ALGORITHMS", "train_and_score"]

#: BenchMARL's discrete-action algorithms (``benchmarl.algorithms.<Name>Config``)
ALGORITHMS = ("mappo", "ippo", "qmix", "masac", "iql", "vdn", "isac")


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


def _plain(config: dict) -> dict:
    """A BenchMARL config as YAML can hold it: classes (``layer_class``, ``activation_class``) by
    their import path, anything else not JSON by its ``str``."""
    import json

    return json.loads(json.dumps(config, default=lambda o: f"{o.__module__}.{o.__qualname__}" if isinstance(o, type) else str(o)))


class _TrainedPolicy:
    """What rl_uav's evaluation reads of a learner, for a policy trained elsewhere: no
    extra env options, the shared fixed starts, the policy itself (greedy when evaluated
    under ``ExplorationType.DETERMINISTIC``)."""

    def __init__(self, module):
        self.module = module

    def env_options(self) -> dict:
        return {}

    def eval_start(self):
        return None

    def as_module(self, explore: bool):
        return self.module


def experiment_config(frames: int, horizon: int, num_envs: int, save_folder: str):
    """BenchMARL's default ExperimentConfig with rl_uav's budget: ``frames`` env steps (one per
    env and slot, as rl_uav counts a task's budget), ``num_envs`` episodes per collected batch
    (rl_uav's ``train.num_envs``), the updates per collected frame BenchMARL's default, its own
    evaluation off (rl_uav scores the policy)."""
    from benchmarl.experiment import ExperimentConfig

    cfg = ExperimentConfig.get_from_yaml()
    default_batch = cfg.off_policy_collected_frames_per_batch
    batch = num_envs * horizon
    cfg.max_n_frames = max(frames, batch)
    cfg.on_policy_collected_frames_per_batch = cfg.off_policy_collected_frames_per_batch = batch
    cfg.on_policy_n_envs_per_worker = cfg.off_policy_n_envs_per_worker = num_envs
    cfg.on_policy_minibatch_size = min(cfg.on_policy_minibatch_size, batch)
    # BenchMARL's defaults make off_policy_n_optimizer_steps updates per collected batch of its
    # default size: scaled with the batch, the updates per collected frame stay its default
    cfg.off_policy_n_optimizer_steps = max(1, round(cfg.off_policy_n_optimizer_steps * batch / default_batch))
    cfg.off_policy_memory_size = min(cfg.off_policy_memory_size, cfg.max_n_frames)
    cfg.exploration_anneal_frames = cfg.max_n_frames // 2  # epsilon over half the budget, as rl_uav's value learners
    cfg.evaluation = False
    cfg.render = False
    cfg.loggers = ["csv"]
    cfg.save_folder = save_folder
    cfg.checkpoint_at_end = False
    return cfg


def train_and_score(algorithm: str, task: str, scenario_seed: int, seed: int, store, budget: str = "full", num_envs: int = 20,
                    configure=None, name: str | None = None, log=print) -> dict:
    """Train BenchMARL's ``algorithm`` on suite task ``task`` (one reported seed pair) for the
    task's budget in env steps, score its policy with rl_uav's protocol, and write the job
    (``.hydra/config.yaml``, ``results.json``, BenchMARL's outputs under ``benchmarl/``) into
    ``store`` where the benchmark collects it. ``configure(algorithm_config, experiment_config)``
    may change BenchMARL's settings first (they are recorded in the job's config); such a row
    needs a ``name`` of its own (its scheme ``benchmarl_<algo>_<name>``), so that it never pools
    with the runs at BenchMARL's defaults. Returns the results; a finished job is not trained again."""
    import dataclasses
    import json
    import time
    from pathlib import Path

    import benchmarl.algorithms as algorithms
    import torch
    from benchmarl.experiment import Experiment
    from benchmarl.models import MlpConfig
    from omegaconf import OmegaConf, open_dict
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from rl_uav.benchmark.scorecard import BENCHMARL
    from rl_uav.benchmark.suite import compose_train, episodes_for, load_suite, task_hash
    from rl_uav.errors import ConfigError, check_choice
    from rl_uav.experiment.evaluation import policy_evaluation
    from rl_uav.experiment.results import check_finite_results, write_json_atomic
    from rl_uav.experiment.training import Task as TrainTask
    from rl_uav.experiment.training import run_results
    from rl_uav.integrations.factory import SUITE

    check_choice("algorithm", algorithm, list(ALGORITHMS))
    check_choice("budget", budget, ["full", "smoke"])
    suite = load_suite(SUITE, smoke=budget == "smoke")
    t = suite.task(task)
    if scenario_seed not in t.scenario_seeds or seed not in t.learning_seeds:
        raise ConfigError("seeds", f"of task {task} are scenario seeds {list(t.scenario_seeds)} x learning seeds {list(t.learning_seeds)}",
                          (scenario_seed, seed))
    if (configure is None) != (name is None):
        raise ConfigError("name", "names the settings configure sets (both or neither): a row of BenchMARL's defaults has none", name)
    if name is not None and not name.replace("-", "").isalnum():
        raise ConfigError("name", "must be letters, digits and '-' (it becomes part of the row's scheme)", name)
    scheme = f"{BENCHMARL}{algorithm}" + (f"_{name}" if name else "")  # labelled "BenchMARL <ALGO> (<name> | its default hyperparameters)"
    out = Path(store) / task_hash(t) / scheme / f"s{scenario_seed}_l{seed}"
    if (out / "results.json").is_file():
        return json.loads((out / "results.json").read_text())
    cfg = compose_train(t.train_overrides() + [f"graph={t.reference_graph}", f"train.episodes={episodes_for(t)}",
                                               f"scenario.seed={scenario_seed}", f"seed={seed}"]).copy()
    horizon = int(cfg.scenario.horizon)
    out.mkdir(parents=True, exist_ok=True)
    algo_cfg = getattr(algorithms, f"{algorithm.capitalize()}Config").get_from_yaml()
    exp_cfg = experiment_config(int(cfg.train.episodes) * horizon, horizon, num_envs, str(out / "benchmarl"))
    (out / "benchmarl").mkdir(exist_ok=True)
    if configure is not None:
        configure(algo_cfg, exp_cfg)
    model_cfg = MlpConfig.get_from_yaml()
    with open_dict(cfg):
        cfg.scheme = scheme
        cfg.train.num_envs = num_envs
        cfg.algo = OmegaConf.create(_plain({"name": scheme, "algorithm": dataclasses.asdict(algo_cfg), "model": dataclasses.asdict(model_cfg),
                                            "experiment": {k: v for k, v in dataclasses.asdict(exp_cfg).items() if k != "save_folder"}}))
    (out / ".hydra").mkdir(exist_ok=True)
    OmegaConf.save(cfg, out / ".hydra" / "config.yaml")

    bm_task = RlUavTask[task.upper()].get_task({"scenario_seed": scenario_seed, "graph": t.reference_graph})
    experiment = Experiment(task=bm_task, algorithm_config=algo_cfg, model_config=model_cfg, critic_model_config=MlpConfig.get_from_yaml(),
                            seed=seed, config=exp_cfg)
    started = time.perf_counter()
    experiment.run()
    train_seconds = time.perf_counter() - started
    log(f"{scheme} on {task} s{scenario_seed}_l{seed}: {experiment.total_frames} frames in {train_seconds:.1f} s")

    rl_task = TrainTask.from_config(cfg)
    ev = OmegaConf.to_object(cfg.eval).validate()
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        evaluation = policy_evaluation(rl_task, _TrainedPolicy(experiment.policy), ev, seed)
    episodes = int(experiment.total_frames) // horizon
    results = run_results(cfg, rl_task, evaluation, episodes, train_seconds)
    check_finite_results(results)
    write_json_atomic(out / "results.json", results)
    return results
