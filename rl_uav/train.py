"""``python -m rl_uav.train +algo=iql``: stage 1 (cached), training, greedy evaluation.

Writes into Hydra's output dir: TensorBoard events (``tb/``), ``results.json``,
``checkpoints/last.pt`` and ``figures/*.png``.

    python -m rl_uav.train +algo=iql
    python -m rl_uav.train +algo=static graph=optimal
    python -m rl_uav.train -m +algo=iql,static graph=ra_qagc,kmeans,snr seed=0,1,2
    python -m rl_uav.train +algo=iql train.resume=outputs/<date>/<time>
    python -m rl_uav.train -m +experiment=ra_qagc,gc_kmeans seed=0,1 hydra.sweep.dir=D train.resume=auto
        (rerun the same command to finish an interrupted multirun: done jobs are skipped)
"""

from __future__ import annotations

if __name__ == "__main__":  # before torch loads: the thread policy, and a bad group choice answered in seconds
    from rl_uav.experiment.preflight import preflight

    preflight("train")

import json
import logging
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from rl_uav.errors import ConfigError, check_seed
from rl_uav.experiment.cli import hydra_app, typed
from rl_uav.experiment.configs import register
from rl_uav.experiment.stage1 import graph_for
from rl_uav.experiment.training import Task, finished_results, resume_state_for, train_and_evaluate
from rl_uav.learners import registry
from rl_uav.physics import make_scenario
from rl_uav.planners import without_hop_limit

register()
log = logging.getLogger("rl_uav.train")


@hydra_app("train")
def main(cfg: DictConfig) -> float:
    """Returns the time-averaged total throughput: the objective a sweeper (Optuna) maximises."""
    if "algo" not in cfg:
        raise ConfigError("algo", f"is required: add +algo=<{'|'.join(registry.available())}>")
    seed = check_seed(cfg.seed)
    scenario = make_scenario(typed(cfg.scenario, "scenario"))
    channel = typed(cfg.channel, "channel")
    graph_cfg = typed(cfg.graph, "graph", num_uavs=scenario.cfg.num_uavs)
    # a built-in, an installed plugin (entry point) or a _target_ class (rl_uav.learners.registry)
    algo, algo_cfg = registry.resolve(cfg.algo)
    out = Path(HydraConfig.get().runtime.output_dir)
    done = finished_results(cfg, out)
    if done is not None:
        log.info("already finished in %s (train.resume=auto): skipped", out)
        return float(done["time_avg"]["total_mbps"])
    resume_state = resume_state_for(cfg, out, log=log.info)
    graph = graph_for(scenario, channel, graph_cfg, log=log.info)
    if algo.kind == "planner" and not algo.cls.hop_limited:
        graph = without_hop_limit(graph)
    task = Task(scenario, channel, graph)
    # a planner knows the model (users, channel and graph); a learner sees the env's observations and specs only
    learner = registry.build(algo, algo_cfg, task, seed)
    results = train_and_evaluate(cfg, task, learner, out, resume_state, log=log.info)
    if cfg.logger.figures:
        save_figures(task, results, out, cfg.logger.exp_name)
    ta, fi = results["time_avg"], results["final"]
    log.info(
        "%s on %s: time-avg total %.2f / priority %.2f Mbps; final total %.2f / priority %.2f Mbps; %.1f s training",
        results["algo"], results["graph"], ta["total_mbps"], ta["priority_mbps"], fi["total_mbps"], fi["priority_mbps"], results["train_seconds"],
    )
    print(json.dumps({"time_avg_total_mbps": ta["total_mbps"], "final_total_mbps": fi["total_mbps"], "final_priority_mbps": fi["priority_mbps"], "train_seconds": results["train_seconds"], "dir": str(out)}))
    return float(ta["total_mbps"])


def save_figures(task, results: dict, out: Path, exp_name: str) -> None:
    """PNGs under figures/ and the same figures in the run's TensorBoard events."""
    from torch.utils.tensorboard import SummaryWriter

    from rl_uav.reporting import figures  # matplotlib: loaded only by runs that draw

    made = figures.training_figures(task.scenario, task.graph, results)
    with SummaryWriter(str(out / exp_name)) as writer:
        for name, fig in made.items():
            writer.add_figure(f"figures/{name}", fig, global_step=results["episodes"], close=False)
            figures.save(fig, out / "figures" / f"{name}.png")


if __name__ == "__main__":
    main()
