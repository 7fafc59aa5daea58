"""The experiment: stage 1, training, greedy evaluation, results, for any learner.

Independent of the algorithm (a ``Learner``), the task (scenario + graph) and the
logger. Checkpoints hold only tensors and plain numbers (``weights_only=True``)
and are written atomically; a resumed run continues the same random streams, so it
ends with the same results as an uninterrupted one.
"""

from __future__ import annotations

import json
import signal
import time
from dataclasses import dataclass
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from rl_uav.atomic import atomic_write
from rl_uav.condensation import WaypointGraph
from rl_uav.envs import GraphEnv
from rl_uav.errors import ConfigError
from rl_uav.experiment.configs import EvalConfig, LoggerConfig, TrainConfig
from rl_uav.learners import EnvInfo, Learner
from rl_uav.physics import ChannelConfig, Scenario
from rl_uav.physics.metrics import jain_fairness, to_jsonable
from rl_uav.reporting import figures

CHECKPOINT = "checkpoints/last.pt"


@dataclass
class Task:
    """What a learner is trained on: the users, the channel, the graph."""

    scenario: Scenario
    channel: ChannelConfig
    graph: WaypointGraph

    def env(self, batch: int, seed: int, fixed_start: torch.Tensor | None = None) -> GraphEnv:
        return GraphEnv(self.graph, self.scenario, self.channel, batch, seed, fixed_start)

    def env_info(self) -> EnvInfo:
        g = self.graph
        return EnvInfo(self.scenario.cfg.num_uavs, g.num_waypoints, g.max_degree, self.scenario.cfg.horizon, g.deployment)


# -- checkpoints ---------------------------------------------------------------------
def save_checkpoint(path: Path, learner: Learner, env: GraphEnv, episodes: int, train_seconds: float, fingerprint: str) -> None:
    state = {
        "learner": learner.state_dict(),
        "env_rng": env.rng.get_state(),
        "episodes": episodes,
        "train_seconds": train_seconds,
        "fingerprint": fingerprint,
    }
    atomic_write(path, lambda tmp: torch.save(state, tmp))  # a crash keeps the previous checkpoint


def load_checkpoint(resume: str) -> dict:
    path = Path(resume)
    if path.is_dir():
        path = path / CHECKPOINT
    if not path.is_file():
        raise ConfigError("train.resume", "must be a checkpoint file or a run dir holding checkpoints/last.pt", resume)
    return torch.load(path, weights_only=True)


def fingerprint(cfg: DictConfig) -> str:
    """Everything that must match for a resume to continue the same run."""
    keep = {k: v for k, v in OmegaConf.to_container(cfg, resolve=True).items() if k not in ("train", "logger")}
    keep["num_envs"] = cfg.train.num_envs
    return json.dumps(keep, sort_keys=True, default=str)


# -- evaluation -------------------------------------------------------------------------
def fixed_start(task: Task, learner: Learner, ev: EvalConfig) -> torch.Tensor:
    start = learner.eval_start()
    if start is None:
        g = torch.Generator().manual_seed(int(ev.start_seed))
        start = torch.rand(task.graph.num_waypoints, generator=g).argsort()[: task.scenario.cfg.num_uavs]
    return start


@torch.no_grad()
def greedy_evaluation(task: Task, learner: Learner, ev: EvalConfig, seed: int) -> dict:
    """Greedy rollouts from the fixed start, one per fading draw: time-averaged and final-slot metrics."""
    draws = 1 if task.channel.fading == "none" else ev.fading_draws
    env = task.env(draws, seed=seed + 1_000_003, fixed_start=fixed_start(task, learner, ev))
    td = env.rollout(env.horizon, policy=learner.as_module(explore=False), break_when_any_done=False)
    nxt = td.get("next")
    per_user = nxt.get("per_user_mbps")  # [D, T, K]
    per_slot = {k: nxt.get(k).squeeze(-1) for k in ("total_mbps", "priority_mbps", "outage_fraction", "utility")}
    per_slot["jain"] = jain_fairness(per_user)
    per_slot["per_user_mbps"] = per_user

    def reduce(dims):
        return to_jsonable({k: v.float().mean(dims) for k, v in per_slot.items()})

    waypoints = torch.cat([td.get(("agents", "waypoint"))[:, :1], nxt.get(("agents", "waypoint"))], 1)  # [D, T+1, N]
    final = {k: v[:, -1] for k, v in per_slot.items()}
    return {
        "time_avg": reduce((0, 1)),
        "final": to_jsonable({k: v.float().mean(0) for k, v in final.items()}),
        "per_slot_total_mbps": per_slot["total_mbps"].mean(0).tolist(),
        "trajectory": waypoints[0].tolist(),  # waypoint ids of draw 0, [T+1, N]
    }


# -- the loop ---------------------------------------------------------------------------
class StopRequest:
    """Ctrl-C / SIGTERM (cluster pre-emption) ask the loop to stop after the current batch.

    Stopping between batches keeps the checkpoint consistent (a batch is either fully
    learned from or not at all), so the resumed run is the uninterrupted one. A second
    Ctrl-C leaves at once; the checkpoint on disk is then the previous one, intact.
    """

    def __init__(self):
        self.requested = False
        self._old = {}

    def _handler(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._handler)
            except ValueError:  # not the main thread: leave signals alone
                pass
        return self

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)
        return False


def train_and_evaluate(cfg: DictConfig, task: Task, learner: Learner, out: Path, log=print) -> dict:
    tc: TrainConfig = OmegaConf.to_object(cfg.train).validate()
    ev: EvalConfig = OmegaConf.to_object(cfg.eval).validate()
    lc: LoggerConfig = OmegaConf.to_object(cfg.logger).validate()
    seed = int(cfg.seed)
    print_ = fingerprint(cfg)
    from torchrl.record.loggers import TensorboardLogger

    logger = TensorboardLogger(exp_name=lc.exp_name, log_dir=str(out))
    env = task.env(tc.num_envs, seed)
    episodes, train_seconds = 0, 0.0
    if tc.resume:
        state = load_checkpoint(tc.resume)
        if state["fingerprint"] != print_:
            raise ConfigError("train.resume", "holds a checkpoint of a different configuration (scenario, graph, algo, seed or train.num_envs differ)")
        learner.load_state_dict(state["learner"])
        env.rng.set_state(state["env_rng"])
        episodes, train_seconds = int(state["episodes"]), float(state["train_seconds"])
        log(f"resumed from {tc.resume} at episode {episodes}")
    budget = tc.episodes if learner.trains else 0
    ckpt = out / CHECKPOINT
    last_ckpt = episodes // tc.checkpoint_every

    policy = learner.as_module(explore=True)
    bar = tqdm(total=budget, initial=min(episodes, budget), unit="ep", disable=not tc.progress or budget == 0, dynamic_ncols=True)
    with StopRequest() as stop, bar:
        while episodes < budget:
            schedule = learner.set_progress(episodes)
            t0 = time.perf_counter()
            rollout = env.rollout(env.horizon, policy=policy, break_when_any_done=False)
            stats = learner.update(rollout)
            dt = time.perf_counter() - t0
            train_seconds += dt
            episodes += tc.num_envs
            nxt = rollout.get("next")
            scalars = {
                "train/reward": float(nxt.get(("agents", "reward"))[..., 0, 0].mean()),
                "train/total_mbps": float(nxt.get("total_mbps").mean()),
                "train/priority_mbps": float(nxt.get("priority_mbps").mean()),
                "train/episode_seconds": dt / tc.num_envs,
                **{f"train/{k}": v for k, v in {**stats, **schedule}.items()},
            }
            for k, v in scalars.items():
                logger.log_scalar(k, v, step=episodes)
            bar.update(tc.num_envs)
            bar.set_postfix(reward=f"{scalars['train/reward']:.1f}", total=f"{scalars['train/total_mbps']:.1f}")
            if episodes // tc.checkpoint_every > last_ckpt or episodes >= budget or stop.requested:
                last_ckpt = episodes // tc.checkpoint_every
                save_checkpoint(ckpt, learner, env, episodes, train_seconds, print_)
            if stop.requested:
                bar.close()
                logger.experiment.flush()
                log(f"stopped at episode {episodes}: checkpoint {ckpt}; continue with train.resume={ckpt}")
                raise SystemExit(130)
    if budget == 0:
        save_checkpoint(ckpt, learner, env, episodes, train_seconds, print_)

    evaluation = greedy_evaluation(task, learner, ev, seed)
    results = {
        "algo": cfg.algo.name,
        "graph": cfg.graph.name,
        "seed": seed,
        "scenario_seed": int(cfg.scenario.seed),
        "episodes": episodes,
        "time_avg": evaluation["time_avg"],
        "final": evaluation["final"],
        "train_seconds": train_seconds,
        "per_slot_total_mbps": evaluation["per_slot_total_mbps"],
        "trajectory": evaluation["trajectory"],
        "num_waypoints": task.graph.num_waypoints,
    }
    write_json_atomic(out / "results.json", results)
    log_final(logger, cfg, results)
    if lc.figures:
        make_figures(task, results, out, logger, episodes)
    logger.experiment.flush()
    return results


def write_json_atomic(path: Path, obj) -> None:
    atomic_write(path, lambda tmp: Path(tmp).write_text(json.dumps(obj, indent=2)))


def flat_config(cfg: DictConfig) -> dict:
    """Dotted keys, TensorBoard-HParams-able values (None -> "None")."""
    out = {}

    def walk(prefix, node):
        for k, v in node.items():
            key = f"{prefix}{k}"
            if isinstance(v, dict):
                walk(key + ".", v)
            elif isinstance(v, (bool, int, float, str)):
                out[key] = v
            else:
                out[key] = str(v)

    walk("", OmegaConf.to_container(cfg, resolve=True))
    return out


def log_final(logger, cfg: DictConfig, results: dict) -> None:
    metrics = {}
    for part in ("time_avg", "final"):
        for k, v in results[part].items():
            if k != "per_user_mbps":
                metrics[f"hparam/{part}/{k}"] = v
                logger.log_scalar(f"eval/{part}/{k}", v, step=results["episodes"])
    metrics["hparam/train_seconds"] = results["train_seconds"]
    # run_name "." keeps the hparams next to the scalars, so HParams lists one row per run
    logger.experiment.add_hparams(flat_config(cfg), metrics, run_name=".")


def make_figures(task: Task, results: dict, out: Path, logger, step: int) -> None:
    fig_dir = out / "figures"
    fig_dir.mkdir(exist_ok=True)
    sc, g = task.scenario, task.graph
    traj = torch.tensor(results["trajectory"])
    final_xy = g.waypoints[traj[-1]]
    made = {
        "deployment_map": figures.deployment_map(
            sc.users[0], sc.priority, g.waypoints, g.neighbours, g.mask, final_xy, sc.cfg.area_m,
            f"{results['graph']} + {results['algo']}: final positions",
        ),
        "rate_cdf": figures.rate_cdf(results["time_avg"]["per_user_mbps"], sc.priority, "Per-user rate CDF (time-averaged, greedy)"),
        "trajectories": figures.trajectories(sc.users[0], sc.priority, g.waypoints, g.waypoints[traj], sc.cfg.area_m),
    }
    for name, fig in made.items():
        logger.experiment.add_figure(f"figures/{name}", fig, global_step=step, close=False)
        figures.save(fig, fig_dir / f"{name}.png")


