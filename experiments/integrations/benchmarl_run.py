"""One BenchMARL algorithm on one rl_uav suite task, with a small budget (run it in the
BenchMARL venv: experiments/integrations/benchmarl_venv.sh).

    python experiments/integrations/benchmarl_run.py --algo mappo --task paper --frames 4000 --out DIR

Writes BenchMARL's own outputs (its CSV logs and JSON) under ``--out`` and prints the last
evaluation's mean episode reward and the last batch's mean total_mbps. BenchMARL's default
hyperparameters; the budget is set by ``--frames`` (frames = env steps x episodes).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

ALGORITHMS = ("mappo", "ippo", "qmix", "masac", "iql", "vdn", "isac")


def main(argv=None) -> dict:
    import benchmarl.algorithms as algorithms
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig

    from rl_uav.integrations.benchmarl import RlUavTask

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algo", choices=ALGORITHMS, default="mappo")
    p.add_argument("--task", default="paper", help="a suite task: " + ", ".join(t.name.lower() for t in RlUavTask))
    p.add_argument("--frames", type=int, default=4000)
    p.add_argument("--envs", type=int, default=8)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="benchmarl_outputs")
    p.add_argument("--override", action="append", default=[], help="a Hydra override of the task (repeatable)")
    a = p.parse_args(argv)
    names = {t.name.lower(): t for t in RlUavTask}
    if a.task not in names:
        p.error(f"--task must be one of {', '.join(names)}")

    task = names[a.task].get_task({"overrides": a.override, "scenario_seed": 0})
    algo_config = getattr(algorithms, f"{a.algo.capitalize()}Config").get_from_yaml()  # MappoConfig, QmixConfig, ...
    cfg = ExperimentConfig.get_from_yaml()
    probe = task.get_env_fun(1, False, a.seed, "cpu")()
    horizon = task.max_steps(probe)
    batch = a.envs * horizon
    cfg.max_n_frames = max(a.frames, batch)
    cfg.on_policy_collected_frames_per_batch = cfg.off_policy_collected_frames_per_batch = batch
    cfg.on_policy_n_envs_per_worker = cfg.off_policy_n_envs_per_worker = a.envs
    cfg.on_policy_minibatch_size = min(cfg.on_policy_minibatch_size, batch)
    cfg.on_policy_n_minibatch_iters = 4
    cfg.off_policy_n_optimizer_steps = 20
    cfg.off_policy_memory_size = max(cfg.max_n_frames, batch)
    cfg.evaluation_interval = batch * max(1, cfg.max_n_frames // batch // 2)
    cfg.evaluation_episodes = 2
    cfg.render = False
    cfg.loggers = ["csv"]
    Path(a.out).mkdir(parents=True, exist_ok=True)  # BenchMARL makes only its own run folder inside
    cfg.save_folder = a.out
    cfg.checkpoint_at_end = False
    experiment = Experiment(task=task, algorithm_config=algo_config, model_config=MlpConfig.get_from_yaml(),
                            critic_model_config=MlpConfig.get_from_yaml(), seed=a.seed, config=cfg)
    experiment.run()
    summary = {"algo": a.algo, "task": a.task, "frames": experiment.total_frames, "iterations": experiment.n_iters_performed}
    print(json.dumps(summary))
    return summary


if __name__ == "__main__":
    main()
