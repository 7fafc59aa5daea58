"""How well tabular learners coordinate: greedy utility against the exhaustive best static deployment.

    python experiments/studies/coordination.py --scenario small            # K=30, M=20, 300 episodes, mean channel
    python experiments/studies/coordination.py --scenario paper            # Table 1, RA-QAGC graph, 5000 episodes, fading
    python experiments/studies/coordination.py --scenario small --variants iql,iql_difference --seeds 5 --scenario-seeds 8

For every scenario seed the exhaustive best static deployment over all waypoint
N-subsets of the graph is the yardstick (mean channel). Each variant is trained with
the experiment's own loop for each learning seed; its greedy rollout from the fixed
start is scored by the mean-channel utility of its last 10 joint configurations
(the policy sees only waypoints, so its trajectory does not depend on fading),
as a fraction of the yardstick. A run "cycles" when those 10 slots hold more than
one joint configuration, and is "co-located" when two UAVs share a waypoint there.
Prints one row per scenario seed and variant (median and range over learning
seeds, counts) and a summary per variant.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from rl_uav.condensation import GraphConfig, condense
from rl_uav.condensation.exhaustive import exhaustive_best
from rl_uav.experiment.configs import EvalConfig, TrainConfig
from rl_uav.experiment.evaluation import policy_evaluation
from rl_uav.experiment.loop import train
from rl_uav.experiment.training import Task
from rl_uav.learners import IQL, IQLConfig
from rl_uav.physics import CandidateGainTable, ChannelConfig, ScenarioConfig, make_scenario, tier_weights, weighted_utility_mbps

VARIANTS = {
    "iql": {},  # the paper's Algorithm 1: online, global reward
    "iql_episode": {"update": "episode"},
    "iql_difference": {"reward": "difference"},
    "iql_round_robin": {"explore": "round_robin"},
    "iql_difference_round_robin": {"reward": "difference", "explore": "round_robin"},
}
SCENARIOS = {
    # name: (scenario config, channel, graph config, episodes, parallel episodes)
    "small": (dict(num_users=30), dict(fading="none"), dict(n0=300, n_cand=40, m=20, i_max=300, chains=8), 300, 8),
    "paper": (dict(), dict(), dict(), 5000, 20),
}
TAIL = 10


def yardstick(task: Task) -> tuple[CandidateGainTable, torch.Tensor, float]:
    sc, g = task.scenario, task.graph
    ch = ChannelConfig(**{**task.channel.__dict__, "fading": "none"})
    table = CandidateGainTable(g.waypoints, sc.users, sc.cfg.altitude_m, ch)
    w = tier_weights(sc.priority, ch)
    _, neg, _ = exhaustive_best(lambda idx: -weighted_utility_mbps(table.uplink(idx).rate_bps, w), g.num_waypoints, sc.cfg.num_uavs)
    return table, w, -neg


def score(trajectory: torch.Tensor, table, w, best: float) -> tuple[float, bool, bool]:
    tail = trajectory[-TAIL:]  # [TAIL, N] waypoint ids
    utility = weighted_utility_mbps(table.uplink(tail).rate_bps, w).mean()
    cycling = tail.unique(dim=0).shape[0] > 1
    colocated = bool((tail.sort(-1).values.diff(dim=-1) == 0).any())
    return float(utility) / best, cycling, colocated


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", choices=list(SCENARIOS), default="small")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--scenario-seeds", type=int, default=8)
    ap.add_argument("--seeds", type=int, default=5, help="learning seeds per scenario")
    ap.add_argument("--episodes", type=int, default=None, help="default: the scenario's budget")
    ap.add_argument("--num-envs", type=int, default=None, help="parallel episodes; default: the scenario's")
    args = ap.parse_args()
    sc_kw, ch_kw, g_kw, episodes, num_envs = SCENARIOS[args.scenario]
    episodes = args.episodes or episodes
    num_envs = args.num_envs or num_envs
    variants = args.variants.split(",")
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise SystemExit(f"error: --variants: unknown {','.join(unknown)}; known: {','.join(VARIANTS)}")
    tc = TrainConfig(episodes=episodes, num_envs=num_envs, checkpoint_every=10**9, progress=False)
    ev = EvalConfig(fading_draws=1, starts=1)  # one rollout from the single fixed start
    per_variant = {v: [] for v in variants}
    print(f"scenario {args.scenario}: {episodes} episodes x {num_envs} parallel; fraction of the best static utility over the last {TAIL} slots")
    print(f"{'seed':>4} {'variant':<28} {'best':>7} {'median':>6} {'min':>6} {'max':>6} {'cyc':>4} {'coloc':>5} {'s/run':>6}")
    for s in range(args.scenario_seeds):
        sc = make_scenario(ScenarioConfig(**sc_kw, seed=s))
        ch = ChannelConfig(**ch_kw)
        graph, _ = condense(sc, ch, GraphConfig(name="ra_qagc", cache_dir=None, **g_kw))
        task = Task(sc, ch, graph)
        table, w, best = yardstick(task)
        for v in variants:
            rows, t0 = [], time.perf_counter()
            for seed in range(args.seeds):
                torch.manual_seed(seed)
                cfg = IQLConfig(eps_decay_episodes=episodes, **VARIANTS[v]).validate()
                learner = IQL(cfg, task.env_info(), seed=seed)
                train(learner, task.env(num_envs, seed, **learner.env_options()), tc)
                traj = torch.tensor(policy_evaluation(task, learner, ev, seed)["trajectory"])
                rows.append(score(traj, table, w, best))
            fr = [r[0] for r in rows]
            per_variant[v].append((statistics.median(fr), rows))
            print(f"{s:>4} {v:<28} {best:>7.1f} {statistics.median(fr):>6.3f} {min(fr):>6.3f} {max(fr):>6.3f} "
                  f"{sum(r[1] for r in rows):>4} {sum(r[2] for r in rows):>5} {(time.perf_counter() - t0) / args.seeds:>6.1f}", flush=True)
    print("\n| variant | median of per-scenario medians | min / max run | scenarios with median >= 0.95 | runs cycling | runs co-located |")
    print("|---|---|---|---|---|---|")
    for v, res in per_variant.items():
        meds = [m for m, _ in res]
        runs = [r for _, rs in res for r in rs]
        print(f"| {v} | {statistics.median(meds):.3f} | {min(r[0] for r in runs):.3f} / {max(r[0] for r in runs):.3f} | "
              f"{sum(m >= 0.95 for m in meds)} of {len(meds)} | {sum(r[1] for r in runs)} of {len(runs)} | {sum(r[2] for r in runs)} of {len(runs)} |")


if __name__ == "__main__":
    main()
