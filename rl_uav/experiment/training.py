"""The experiment: training then greedy evaluation and results, for any learner.

Independent of the algorithm (a ``Learner``), the task (scenario + graph) and the
logger. The pieces live by concern: ``checkpoints`` (what a resume needs),
``loop`` (the collector-driven training loop), ``evaluation`` (greedy rollouts),
``results`` (results.json and the final logging). Figures are made by the entry
point from the saved results.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from rl_uav.condensation import WaypointGraph
from rl_uav.envs import GraphEnv
from rl_uav.errors import ConfigError
from rl_uav.experiment.checkpoints import CHECKPOINT, fingerprint, load_checkpoint, same_run, take_handed_over
from rl_uav.experiment.configs import EvalConfig, LoggerConfig, TrainConfig
from rl_uav.experiment.evaluation import policy_evaluation
from rl_uav.experiment.loop import train
from rl_uav.experiment.results import RECORD_VERSION, check_finite_results, config_sha256, log_final, setting_sha256, write_json_atomic
from rl_uav.learners import EnvInfo, Learner
from rl_uav.physics import ChannelConfig, Scenario, make_scenario


@dataclass
class Task:
    """What a learner is trained on: the users, the channel, the graph."""

    scenario: Scenario
    channel: ChannelConfig
    graph: WaypointGraph

    @classmethod
    def from_config(cls, cfg: DictConfig, log=lambda *_: None) -> Task:
        """The task a composed ``train`` config describes: its scenario, channel and the graph
        stage 1 condenses (or loads from its cache)."""
        from rl_uav.experiment.cli import typed
        from rl_uav.experiment.stage1 import graph_for

        scenario = make_scenario(typed(cfg.scenario, "scenario"))
        channel = typed(cfg.channel, "channel")
        return cls(scenario, channel, graph_for(scenario, channel, typed(cfg.graph, "graph", num_uavs=scenario.cfg.num_uavs), log=log))

    def env(self, batch: int, seed: int, fixed_start: torch.Tensor | None = None, **options) -> GraphEnv:
        """``options``: a learner's ``env_options()`` (reward, user_features, and teacher: None or
        the planner, ``"static_best"``, whose labels a transform adds to every state)."""
        teacher = options.pop("teacher", None)
        env = GraphEnv(self.graph, self.scenario, self.channel, batch, seed, fixed_start, **options)
        if teacher is None:
            return env
        from rl_uav.envs.transforms import with_teacher_labels  # the planner that labels the learner's states (training only)
        from rl_uav.planners.teacher import StaticBestTeacher

        return with_teacher_labels(env, StaticBestTeacher(self.graph, self.channel, self.scenario.cfg.num_uavs))

    def env_info(self) -> EnvInfo:
        g, sc = self.graph, self.scenario
        return EnvInfo(sc.cfg.num_uavs, g.num_waypoints, g.max_degree, sc.cfg.horizon, g.deployment, sc.num_users,
                       g.waypoints / sc.cfg.area_m, g.neighbours, g.mask)


def resume_state_for(cfg: DictConfig, out: Path | None = None, log=print) -> dict | None:
    """The checkpoint ``train.resume`` names, refused unless it is of this very configuration.

    ``train.resume=auto`` resumes from this run dir's own checkpoint when there is one
    (and starts afresh when there is none): what a rerun of a multirun uses.
    Called before stage 1, so a refused resume costs nothing.
    """
    tc: TrainConfig = OmegaConf.to_object(cfg.train).validate()
    handed = take_handed_over(out)  # trained in this process as one of a batch of runs (hydra/launcher=batched)
    if handed is not None and same_run(handed.get("fingerprint"), fingerprint(cfg)):
        return handed
    if not tc.resume:
        return None
    resume = tc.resume
    if resume == "auto":
        if out is None or not (out / CHECKPOINT).is_file():
            return None
        resume = str(out / CHECKPOINT)
    state = load_checkpoint(resume)
    if not same_run(state.get("fingerprint"), fingerprint(cfg)):
        raise ConfigError("train.resume", "holds a checkpoint of a different configuration (scenario, users CSV, graph, algo, seed or train.num_envs differ)")
    log(f"resuming from {resume} at episode {int(state['episodes'])}")
    return state


def finished_results(cfg: DictConfig, out: Path) -> dict | None:
    """With ``train.resume=auto``: this run dir's results.json when it is of this very
    configuration (the job is done and a rerun skips it), else None."""
    path = out / "results.json"
    if cfg.train.get("resume") != "auto" or not path.is_file():
        return None
    try:
        results = json.loads(path.read_text())
    except ValueError:
        return None  # unreadable: the job is rerun (from its checkpoint if it has one)
    return results if results.get("config_sha256") == config_sha256(cfg) else None


def scheme_of(cfg: DictConfig) -> str:
    """The named scheme (``+experiment=<scheme>``), else ``<algo>@<graph>``."""
    # a planner given the true city (an upper reference), not the textbook model, says so
    city_map = "+city_map" if cfg.algo.get("channel_model") == "city" and cfg.channel.get("los_model") == "city" else ""
    scheme = cfg.get("scheme")
    if scheme:
        return f"{scheme}{city_map}"
    return f"{cfg.algo.name}{city_map}@{cfg.graph.name}"


def run_results(cfg: DictConfig, task: Task, evaluation: dict, episodes: int, train_seconds: float) -> dict:
    """A job's results.json from its config and its policy's evaluation (``policy_evaluation``):
    what every report and the benchmark read, whoever trained the policy (an rl_uav learner,
    or BenchMARL through ``rl_uav.integrations.benchmarl``)."""
    results = {
        "scheme": scheme_of(cfg),
        "config_sha256": config_sha256(cfg),
        "setting_sha256": setting_sha256(cfg),  # the job is this setting plus seed and scenario_seed
        "record_version": RECORD_VERSION,
        "algo": cfg.algo.name,
        "graph": cfg.graph.name,
        "seed": int(cfg.seed),
        "scenario_seed": int(cfg.scenario.seed),
        "episodes": episodes,
        "eval_policy": str(cfg.eval.policy),
        **{k: evaluation[k] for k in ("time_avg", "final")},
        "train_seconds": train_seconds,
        **{k: evaluation[k] for k in ("per_slot_total_mbps", "per_slot_utility", "trajectory")},
        "trajectory_xy": task.graph.waypoints[torch.tensor(evaluation["trajectory"])].tolist(),  # [T+1, N, 2] m
        "num_waypoints": task.graph.num_waypoints,
        "priority": task.scenario.priority.int().tolist(),  # per user, for the per-tier statistics
        "users_xy": task.scenario.users[0].tolist(),  # first snapshot, [K, 2] m
    }
    if task.scenario.users.shape[0] > 1:  # moving users: where they are in each slot, [T, K, 2] m
        slots = task.scenario.snapshot_index(torch.arange(1, task.scenario.cfg.horizon + 1))
        results["users_xy_slots"] = task.scenario.users[slots].tolist()
    return results


def train_and_evaluate(cfg: DictConfig, task: Task, learner: Learner, out: Path, resume_state: dict | None = None, log=print) -> dict:
    tc: TrainConfig = OmegaConf.to_object(cfg.train).validate()
    ev: EvalConfig = OmegaConf.to_object(cfg.eval).validate()
    lc: LoggerConfig = OmegaConf.to_object(cfg.logger).validate()
    seed = int(cfg.seed)
    torch.manual_seed(seed)  # the process-wide RNG too: one seed fixes every stream of the run
    print_ = fingerprint(cfg)
    from torchrl.record.loggers import TensorboardLogger

    logger = TensorboardLogger(exp_name=lc.exp_name, log_dir=str(out))
    # scenario.resample=episode: training draws a fresh layout every episode; evaluation is on the scenario's own
    env = task.env(tc.num_envs, seed, resample=task.scenario.cfg.resample == "episode", **learner.env_options())
    progress = train(learner, env, tc, logger, out / CHECKPOINT, print_, resume_state, log)

    evaluation = policy_evaluation(task, learner, ev, seed)  # a planner plans here
    results = run_results(cfg, task, evaluation, progress.episodes, progress.train_seconds)
    if ev.scenario_seeds:  # zero-shot: the same policy on other layouts of the same distribution, same graph
        results["zero_shot"] = {}
        for s in ev.scenario_seeds:
            other = Task(make_scenario(replace(task.scenario.cfg, seed=int(s), resample="none")), task.channel, task.graph)
            scored = policy_evaluation(other, learner, ev, seed)
            results["zero_shot"][str(s)] = {k: scored[k] for k in ("time_avg", "final")}
    if hasattr(learner, "summary"):  # a planner: what it found (deployment, its mean-channel U, the search)
        results["planner"] = learner.summary()
    check_finite_results(results)  # a diverged run fails here, and no NaN reaches a report
    write_json_atomic(out / "results.json", results)
    log_final(logger, cfg, results)
    logger.experiment.flush()
    return results
