"""Single-process against multi-process collection for the deep learners, on this machine's cores.

    python experiments/bench/bench_collector.py                  # igcvis on the paper scenario, 2 workers
    python experiments/bench/bench_collector.py --workers 4 --preset scale

Collects ``--batches`` full training batches (B = 20 episodes x 50 slots, what one ``gnn_ac``
update learns from) with the exploring policy, through TorchRL's ``Collector`` (one process,
the B episodes batched in one ``GraphEnv``) and through ``MultiSyncCollector`` (``--workers``
processes, B / workers episodes each, the policy's weights shared), and prints env-steps/s
of each beside the learner's update time for the same batch: the share of a training step
that collection is, and so the most multi-process collection could save.
"""

from __future__ import annotations

import argparse
import functools
import time

import torch
from hydra import compose, initialize_config_module

from rl_uav.condensation import condense
from rl_uav.experiment.cli import typed
from rl_uav.experiment.configs import register
from rl_uav.experiment.training import Task
from rl_uav.learners import LEARNERS
from rl_uav.physics import make_scenario


def make_env(task: Task, batch: int, seed: int, options: dict):
    torch.set_num_threads(1)
    return task.env(batch, seed, **options)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scheme", default="igcvis")
    p.add_argument("--preset", default=None, help="e.g. scale (default: the paper scenario)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--batches", type=int, default=3)
    args = p.parse_args()
    torch.set_num_threads(1)
    register()
    with initialize_config_module(config_module="rl_uav.conf", version_base="1.3"):
        cfg = compose("train", overrides=[f"+experiment={args.scheme}", *([f"+preset={args.preset}"] if args.preset else [])])
    scenario = make_scenario(typed(cfg.scenario, "scenario"))
    channel = typed(cfg.channel, "channel")
    graph, _ = condense(scenario, channel, typed(cfg.graph, "graph", num_uavs=scenario.cfg.num_uavs))
    task = Task(scenario, channel, graph)
    algo = typed(cfg.algo, "algo")
    learner = LEARNERS[algo.name](algo, task.env_info(), 0)
    b, horizon = int(cfg.train.num_envs), scenario.cfg.horizon
    frames = b * horizon
    options = learner.env_options()
    from torchrl.collectors import Collector, MultiSyncCollector

    rows = {}
    single = Collector(make_env(task, b, 0, options), learner.as_module(explore=True), frames_per_batch=frames, total_frames=-1,
                       auto_register_policy_transforms=False)
    it = iter(single)
    batch = next(it)  # warm-up
    t = time.perf_counter()
    for _ in range(args.batches):
        batch = next(it)
    rows["Collector (1 process)"] = args.batches * frames / (time.perf_counter() - t)
    single.shutdown()
    t = time.perf_counter()
    learner.update(batch.reshape(b, horizon) if batch.dim() == 1 else batch)
    update_s = time.perf_counter() - t
    per = b // args.workers
    multi = MultiSyncCollector([functools.partial(make_env, task, per, i, options) for i in range(args.workers)],
                               learner.as_module(explore=True), frames_per_batch=frames, total_frames=-1, num_threads=1)
    it = iter(multi)
    next(it)
    t = time.perf_counter()
    for _ in range(args.batches):
        next(it)
    rows[f"MultiSyncCollector ({args.workers} processes)"] = args.batches * frames / (time.perf_counter() - t)
    multi.shutdown()
    print(f"{args.scheme}{' +preset=' + args.preset if args.preset else ''}: batch of B = {b} x {horizon} slots; torch threads 1 per process")
    print(f"{'collector':<32} | {'env-steps/s':>11} | {'collect s/batch':>15} | {'update s/batch':>14} | collect share")
    for name, rate in rows.items():
        collect = frames / rate
        print(f"{name:<32} | {rate:>11.0f} | {collect:>15.2f} | {update_s:>14.2f} | {collect / (collect + update_s):.0%}")


if __name__ == "__main__":
    main()
