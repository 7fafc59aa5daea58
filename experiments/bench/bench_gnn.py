"""What one full training batch of each deep scheme costs, beside RA-QAGC's IQL, in one run.

    python experiments/bench/bench_gnn.py [--schemes igcvis,jutap,vdn,ra_qagc] [--batches 3] [--threads 1] [jutap:algo.hidden=128 ...]

Each scheme is composed exactly as ``python -m rl_uav.train +experiment=<scheme>`` would
compose it (its algo, graph and hyperparameters) on the paper scenario, and trained by
the real loop (``rl_uav.experiment.loop.train``: collector, updates, schedules) for
``--batches`` batches of ``train.num_envs`` episodes, after one warm-up batch. Prints
env-steps/s (one slot of one environment, collection and learning together), the time
per step relative to IQL's, and the projected wall time of the full budget
(``train.episodes``). ``--threads 1`` is how sweeps run (one job per core).
"""

from __future__ import annotations

import argparse
import time

import torch
from hydra import compose, initialize_config_module

from rl_uav.experiment.cli import typed
from rl_uav.experiment.checkpoints import global_rng_state
from rl_uav.experiment.configs import TrainConfig, register
from rl_uav.experiment.loop import train
from rl_uav.experiment.stage1 import graph_for
from rl_uav.experiment.training import Task
from rl_uav.learners import LEARNERS
from rl_uav.physics import make_scenario


def build(scheme: str, overrides: list[str]):
    with initialize_config_module("rl_uav.conf", version_base="1.3"):
        cfg = compose("train", overrides=[f"+experiment={scheme}", *overrides])
    scenario = make_scenario(typed(cfg.scenario, "scenario"))
    channel = typed(cfg.channel, "channel")
    graph = graph_for(scenario, channel, typed(cfg.graph, "graph", num_uavs=scenario.cfg.num_uavs), log=lambda *a: None)
    task = Task(scenario, channel, graph)
    learner = LEARNERS[cfg.algo.name](typed(cfg.algo, "algo"), task.env_info(), int(cfg.seed))
    return cfg, task, learner


def steps_per_s(scheme: str, batches: int, overrides: list[str]) -> tuple[float, int, int]:
    """(env-steps/s, full-budget episodes, horizon) of ``scheme``, timed after one warm-up batch."""
    cfg, task, learner = build(scheme, overrides)
    b, horizon = int(cfg.train.num_envs), task.scenario.cfg.horizon
    env = task.env(b, int(cfg.seed), **learner.env_options())
    quiet = dict(checkpoint_every=10**9, progress=False)
    train(learner, env, TrainConfig(episodes=b, num_envs=b, **quiet), log=lambda *a: None)  # warm-up (allocations, first update)
    state = {"learner": learner.state_dict(), "env_rng": env.rng.get_state(), "global_rng": global_rng_state(),
             "episodes": b, "train_seconds": 0.0}
    t = time.perf_counter()
    train(learner, env, TrainConfig(episodes=b * (batches + 1), num_envs=b, **quiet), resume_state=state, log=lambda *a: None)
    return b * batches * horizon / (time.perf_counter() - t), int(cfg.train.episodes), horizon


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--schemes", default="igcvis,jutap,vdn,ra_qagc", help="comma-separated +experiment names (the last row is the reference)")
    ap.add_argument("--batches", type=int, default=3, help="timed batches of train.num_envs episodes per scheme")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (1: one job per core, as sweeps run)")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides for every scheme (train.num_envs=40) or one (jutap:algo.hidden=128)")
    args = ap.parse_args()
    register()
    torch.set_num_threads(args.threads)
    schemes = args.schemes.split(",")
    def own(scheme):  # "scheme:key=value" is for that scheme only
        return [o.split(":", 1)[1] if ":" in o.split("=")[0] else o for o in args.overrides
                if ":" not in o.split("=")[0] or o.split(":", 1)[0] == scheme]

    rows = [(s, *steps_per_s(s, args.batches, own(s))) for s in schemes]
    ref_name, ref_rate = rows[-1][0], rows[-1][1]
    print(f"{args.batches} timed batch(es) per scheme, {torch.get_num_threads()} thread(s), torch {torch.__version__}")
    print(f"| scheme | env-steps/s | time per step / {ref_name}'s | full budget [min] |\n|---|---|---|---|")
    for name, rate, episodes, horizon in rows:
        print(f"| {name} | {rate:.0f} | {ref_rate / rate:.1f} | {episodes * horizon / rate / 60:.2f} |")


if __name__ == "__main__":
    main()
