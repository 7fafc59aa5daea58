"""IQL's greedy policy against the exhaustive best static deployment and a random walk.

    python experiments/iql_vs_static.py --seeds 8

Small scenario of the IQL test (K=30, M=20 RA-QAGC graph, mean channel, 300 episodes,
8 parallel episodes per batch, epsilon decaying over the 300). Prints per scenario
seed the final-slot and time-averaged utility as a fraction of the best static
deployment on the same graph (exhaustive over all waypoint triples).
"""

from __future__ import annotations

import argparse
import statistics

import torch

from rl_uav.condensation import GraphConfig, condense
from rl_uav.condensation.exhaustive import exhaustive_best
from rl_uav.experiment.configs import EvalConfig
from rl_uav.experiment.training import Task, fixed_start, greedy_evaluation
from rl_uav.learners import IQL, IQLConfig
from rl_uav.physics import CandidateGainTable, ChannelConfig, ScenarioConfig, make_scenario, tier_weights
from rl_uav.physics.channel import weighted_utility_mbps


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--num-envs", type=int, default=8)
    args = ap.parse_args()
    rows = []
    print(f"{'seed':>4} {'best static':>11} {'IQL final':>9} {'IQL t-avg':>9} {'walk final':>10} {'walk t-avg':>10}   (fractions of best static)")
    for seed in range(args.seeds):
        sc = make_scenario(ScenarioConfig(num_users=30, seed=seed))
        ch = ChannelConfig(fading="none")
        graph, _ = condense(sc, ch, GraphConfig(name="ra_qagc", n0=300, n_cand=40, m=20, i_max=300, chains=8, cache_dir=None))
        table = CandidateGainTable(graph.waypoints, sc.users, sc.cfg.altitude_m, ch)
        w = tier_weights(sc.priority, ch)
        _, neg, _ = exhaustive_best(lambda idx: -weighted_utility_mbps(table.uplink(idx).rate_bps, w), graph.num_waypoints, sc.cfg.num_uavs)
        best = -neg
        task = Task(sc, ch, graph)
        learner = IQL(IQLConfig(eps_decay_episodes=args.episodes), task.env_info(), seed=0)
        env, policy, episodes = task.env(args.num_envs, seed=0), learner.as_module(explore=True), 0
        while episodes < args.episodes:
            learner.set_progress(episodes)
            learner.update(env.rollout(sc.cfg.horizon, policy=policy, break_when_any_done=False))
            episodes += args.num_envs
        ev = EvalConfig(fading_draws=1)
        greedy = greedy_evaluation(task, learner, ev, seed=0)
        walk = task.env(32, seed=1, fixed_start=fixed_start(task, learner, ev))
        torch.manual_seed(0)
        walked = walk.rollout(sc.cfg.horizon, break_when_any_done=False)["next", "utility"]
        row = (greedy["final"]["utility"] / best, greedy["time_avg"]["utility"] / best,
               float(walked[:, -1].mean()) / best, float(walked.mean()) / best)
        rows.append(row)
        print(f"{seed:>4} {best:>11.1f} " + " ".join(f"{x:>9.2f} " for x in row))
    finals = [r[0] for r in rows]
    print(f"IQL final / best static: min {min(finals):.2f}, median {statistics.median(finals):.2f}, max {max(finals):.2f};"
          f" >= 0.9 on {sum(f >= 0.9 for f in finals)} of {len(finals)} seeds")


if __name__ == "__main__":
    main()
