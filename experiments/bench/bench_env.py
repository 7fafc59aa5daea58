"""Environment steps per second of GraphEnv on the paper scenario, and where a step's time goes.

    python experiments/bench/bench_env.py [--steps 2000]

N=3, K=100, Rayleigh fading on, the RA-QAGC graph of the paper scenario.
Goals on a 2-core machine: >= 2,000 env-steps/s at B=1 and >= 1e5 at B=1024.
"env-steps/s" counts one step of one environment, so a batched step of B envs is B env-steps.
Columns: rollout (TorchRL env.rollout with a hover policy, everything included),
physics (GraphEnv.slot_metrics alone: gains gather, fading, uplink, metrics),
obs (building the observation TensorDict), and the rest (TorchRL step machinery).
"""

from __future__ import annotations

import argparse
import time

import torch

from rl_uav.condensation import GraphConfig
from rl_uav.experiment.stage1 import graph_for
from rl_uav.experiment.training import Task
from rl_uav.learners import Static, StaticConfig
from rl_uav.physics import ChannelConfig, ScenarioConfig, make_scenario


def per_call(fn, calls):
    fn()
    t = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t) / calls


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=1000, help="slots per measurement (split into episodes)")
    args = ap.parse_args()
    scenario = make_scenario(ScenarioConfig())
    channel = ChannelConfig(fading="rayleigh")
    graph = graph_for(scenario, channel, GraphConfig(name="ra_qagc"), log=lambda *a: None)
    task = Task(scenario, channel, graph)
    policy = Static(StaticConfig(), task.env_info(), 0).as_module(explore=False)
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}, M={graph.num_waypoints}, D={graph.max_degree}")
    print(f"{'B':>5} {'env-steps/s':>12} {'step [us]':>10} {'physics [us]':>13} {'obs [us]':>9} {'rest [us]':>10}")
    with torch.no_grad():
        for b in [1, 64, 1024]:
            env = task.env(b, seed=0)
            horizon = scenario.cfg.horizon
            episodes = max(1, args.steps // horizon if b < 1024 else 4)
            env.rollout(horizon, policy=policy, break_when_any_done=False)  # warm-up
            t = time.perf_counter()
            for _ in range(episodes):
                env.rollout(horizon, policy=policy, break_when_any_done=False)
            step = (time.perf_counter() - t) / (episodes * horizon)
            wp, slot = env._waypoint.clone(), torch.ones(b, dtype=torch.long)
            physics = per_call(lambda: env.slot_metrics(wp, slot), 200 if b < 1024 else 50)
            info = {k: torch.zeros(b, 1) for k in ("total_mbps", "priority_mbps", "outage_fraction", "utility")}
            info["per_user_mbps"] = torch.zeros(b, scenario.num_users)
            obs = per_call(lambda: env._observation(info), 200)
            rest = step - physics - obs
            print(f"{b:>5} {b / step:>12.3g} {step * 1e6:>10.0f} {physics * 1e6:>13.0f} {obs * 1e6:>9.0f} {rest * 1e6:>10.0f}")


if __name__ == "__main__":
    main()
