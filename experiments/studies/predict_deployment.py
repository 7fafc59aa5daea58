"""How well can a network predict ``static_best``'s deployment of a layout it has not seen?

    python experiments/studies/predict_deployment.py [OVERRIDE ...] [--layouts 5000] [--steps 6000]

The generalist (``scenario.resample=episode``) must decide, from the users it observes,
where on an unseen layout the fleet belongs. This probe asks that question without
reinforcement learning, flight or fading, as directly as it can be asked: supervised
learning of the teacher's answer (``algo.teacher=static_best``: greedy additions and swaps
on the mean-channel utility, one deployment per layout) from the users alone.

1. It draws ``--layouts`` training layouts and ``--unseen`` others from the scenario of the
   configuration the overrides compose (by default ``+experiment=igcvis_generalist_teacher``),
   and labels each with the teacher's deployment.
With ``--jobs DIR [DIR ...]`` it trains nothing: it scores the greedy deployments of trained
``gnn_ac`` jobs with ``algo.action=deployment`` on the same unseen layouts, against the teacher's.

2. Every waypoint of the graph gets fixed features of the users around it: the share of users,
   and of priority users, within 8 radii, and 4 Gaussian kernel densities of each; a small
   transformer over the waypoints (``--hidden``, ``--layers``) scores them.
3. The deployment is predicted one waypoint at a time, trained on the cross-entropy to the
   teacher's waypoints not yet chosen. ``--conditioning full``: the waypoints already chosen are
   marked in the transformer's input (a random number of the teacher's marked first, in random
   order; one encoder pass per pick, :class:`DeploymentScorer`). ``light``: the generalist's own
   head (``rl_uav.learners.deployment.DeploymentHead``: the encoder once per layout, the picks after
   it), teacher-forced as the generalist's teacher-forced passes are (the teacher's deployment in a
   random order, every prefix at once). Decoding takes the best unchosen waypoint N times.
4. Every ``--every`` steps it prints the cross-entropy on the training layouts, and on the unseen
   ones the mean-channel U and total of the predicted deployments held against the teacher's,
   and the share of predicted waypoints that are the teacher's.
5. At the end it flies the predicted deployment of each layout of ``eval.scenario_seeds`` from
   the fixed starts, as ``static_best`` flies its own (the same planner, the same greedy,
   faded rollouts), and prints its time-averaged total beside the teacher's deployment flown
   the same way.

No gain is read and no learner is trained: the answer shows how much, at least, an
observation of the users can tell about where ``static_best`` deploys (this network's
share; a better one could tell more).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import torch
from torch import nn

from rl_uav.learners.deployment import NUM_FEATURES, DeploymentHead, deployment_cross_entropy, waypoint_features
from rl_uav.learners.deployment import teacher_forced as teacher_ordered
from rl_uav.planners import StaticBest, StaticBestConfig


class DeploymentScorer(nn.Module):
    """Scores every waypoint as the next one of the deployment, given the ones already chosen, which
    are marked in the transformer's input (``--conditioning full``: one encoder pass per pick; the
    light conditioning is the generalist's ``DeploymentHead``)."""

    def __init__(self, waypoints: torch.Tensor, hidden: int, layers: int):
        super().__init__()
        self.register_buffer("waypoints", waypoints)
        self.inputs = nn.Sequential(nn.Linear(3 + NUM_FEATURES, hidden), nn.ReLU(), nn.Linear(hidden, hidden))
        layer = nn.TransformerEncoderLayer(hidden, 4 if hidden % 4 == 0 else 1, 2 * hidden, dropout=0.0, batch_first=True, norm_first=True)
        self.encoder = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.score = nn.Sequential(nn.LayerNorm(hidden), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, 1))

    def forward(self, features: torch.Tensor, chosen: torch.Tensor) -> torch.Tensor:
        """Logits ``[B, M]`` for ``features`` ``[B, M, F]`` and the chosen waypoints ``chosen`` ``[B, M]`` (bool)."""
        # the features are shares of at most 1: x10 brings the small radii's to order one
        xy = self.waypoints.expand(features.shape[0], -1, -1)
        x = self.encoder(self.inputs(torch.cat([xy, chosen.unsqueeze(-1).float(), 10 * features], -1)))
        return self.score(x).squeeze(-1).masked_fill(chosen, float("-inf"))

    @torch.no_grad()
    def decode(self, features: torch.Tensor, num_uavs: int) -> torch.Tensor:
        """The predicted deployment ``[B, N]``: the best unchosen waypoint, N times."""
        chosen = torch.zeros(features.shape[:2], dtype=torch.bool)
        picks = []
        for _ in range(num_uavs):  # one pass per UAV of the fleet, each seeing the picks before it
            pick = self(features, chosen).argmax(-1)
            chosen[torch.arange(features.shape[0]), pick] = True
            picks.append(pick)
        return torch.stack(picks, 1)


def teacher_forced(deployments: torch.Tensor, num_waypoints: int, gen: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """(chosen ``[B, M]``, still to choose ``[B, M]``): a random number of each teacher deployment
    ``[B, N]``'s waypoints, in random order, marked as chosen; the rest are the labels."""
    b, n = deployments.shape
    order = deployments.gather(1, torch.rand(b, n, generator=gen).argsort(1))
    first = torch.arange(n) < torch.randint(0, n, (b, 1), generator=gen)  # [B, N]
    chosen = torch.zeros(b, num_waypoints, dtype=torch.bool).scatter_(1, order, first)
    rest = torch.zeros(b, num_waypoints, dtype=torch.bool).scatter_(1, order, ~first)
    return chosen, rest


def cross_entropy(logits: torch.Tensor, rest: torch.Tensor) -> torch.Tensor:
    """-log P of the teacher's remaining waypoints, uniform over them (any one of them is right next)."""
    logp = logits.log_softmax(-1).masked_fill(~rest, 0.0)
    return -(logp.sum(-1) / rest.sum(-1)).mean()


class FlyTo(StaticBest):
    """``static_best``'s flight to a deployment it is given instead of its search's (then held)."""

    def __init__(self, task, seed: int, deployment: torch.Tensor):
        super().__init__(StaticBestConfig(), task, seed)
        self.given = deployment

    @property
    def deployment(self) -> torch.Tensor:
        return self.given


def run(overrides: list[str], layouts: int, unseen: int, steps: int, hidden: int, layers: int, every: int, seed: int,
        conditioning: str = "full", jobs: list | None = None) -> dict:
    from hydra import compose, initialize_config_module

    from rl_uav.experiment.cli import typed
    from rl_uav.experiment.configs import register
    from rl_uav.experiment.evaluation import policy_evaluation
    from rl_uav.experiment.stage1 import graph_for
    from rl_uav.experiment.training import Task
    from rl_uav.physics import CandidateGainTable, make_scenario, tier_weights, weighted_utility_mbps
    from rl_uav.physics.scenario import draw_layouts
    from rl_uav.planners.teacher import StaticBestTeacher

    register()
    with initialize_config_module("rl_uav.conf", version_base="1.3"):
        cfg = compose("train", overrides=overrides)
    scenario, channel = make_scenario(typed(cfg.scenario, "scenario")), typed(cfg.channel, "channel")
    if scenario.num_snapshots > 1:
        raise SystemExit("error: scenario.mobility is not static: the teacher holds one deployment per layout, so this needs static users")
    graph = graph_for(scenario, channel, typed(cfg.graph, "graph", num_uavs=scenario.cfg.num_uavs), log=lambda *a: None)
    n, m, side = scenario.cfg.num_uavs, graph.num_waypoints, scenario.cfg.area_m
    weights = tier_weights(scenario.priority, channel)
    teacher = StaticBestTeacher(graph, channel, n)
    waypoints = graph.waypoints / side

    def labelled(seeds: list[int]):
        """(what the network reads of each layout: its waypoints' features (full) or its users [L, K, 3]
        (light, the generalist's observation), the layouts' gain table, the teacher's deployments)."""
        users = draw_layouts(scenario, torch.as_tensor(seeds))
        table = CandidateGainTable(graph.waypoints, users, scenario.cfg.altitude_m, channel)
        chunks = [torch.arange(i, min(i + 200, len(seeds))) for i in range(0, len(seeds), 200)]  # bounded memory
        deployment = torch.cat([teacher.deployments(table, c, weights) for c in chunks])
        if conditioning == "full":
            return waypoint_features(users / side, scenario.priority, waypoints), table, deployment
        return torch.cat([users / side, scenario.priority.float().expand(len(seeds), -1).unsqueeze(-1)], -1), table, deployment

    def held(table, ids):  # mean-channel U and total [Mbps] of deployments ids [L, N], layout l on table's snapshot l
        rate = table.uplink(ids, torch.arange(ids.shape[0])).rate_bps
        return weighted_utility_mbps(rate, weights), rate.sum(-1) * 1e-6

    t0 = time.time()
    if jobs:  # trained gnn_ac jobs with algo.action=deployment: their greedy deployments on the same unseen layouts
        return score_jobs(jobs, scenario, graph, labelled, held, unseen)
    # seeds far from the comparison's scenario seeds (0-9) and the deep tuning's (100-102)
    train_f, _, train_d = labelled(list(range(10**5, 10**5 + layouts)))
    unseen_f, unseen_t, unseen_d = labelled(list(range(2 * 10**5, 2 * 10**5 + unseen)))
    teacher_u, teacher_total = held(unseen_t, unseen_d)
    print(f"{layouts} training layouts and {unseen} unseen ones labelled by the teacher in {time.time() - t0:.0f} s; M = {m}, N = {n}")

    torch.manual_seed(seed)
    net = DeploymentScorer(waypoints, hidden, layers) if conditioning == "full" else DeploymentHead(waypoints, hidden, layers)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    gen = torch.Generator().manual_seed(seed)

    def decode(x):
        if conditioning == "full":
            return net.decode(x, n)
        with torch.no_grad():
            return net.decode(x, n, greedy=True)[0]

    def loss_of(x, deployment):
        if conditioning == "full":
            chosen, rest = teacher_forced(deployment, m, gen)
            return cross_entropy(net(x, chosen), rest)
        picks = teacher_ordered(deployment, gen)
        return deployment_cross_entropy(net(x, picks), picks, deployment)[0]

    print("| step | CE train | U unseen (of the teacher's) | total unseen [Mbps] (of the teacher's) | teacher's waypoints hit |\n|---|---|---|---|---|")
    ce_train, rows = float("nan"), []
    for step in range(steps + 1):
        if step % every == 0 or step == steps:
            pred = decode(unseen_f)
            u, total = held(unseen_t, pred)
            hit = float((pred.unsqueeze(-1) == unseen_d.unsqueeze(-2)).any(-1).float().mean())
            rows.append({"step": step, "ce_train": ce_train, "u_ratio": float(u.mean() / teacher_u.mean()), "total_ratio": float(total.mean() / teacher_total.mean()), "hit": hit})
            print(f"| {step} | {ce_train:.3f} | {u.mean():.1f} ({rows[-1]['u_ratio']:.3f}) | {total.mean():.1f} ({rows[-1]['total_ratio']:.3f}) | {hit:.2f} |", flush=True)
        if step == steps:
            break
        i = torch.randint(0, layouts, (64,), generator=gen)
        loss = loss_of(train_f[i], train_d[i])
        opt.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(net.parameters(), 1.0)
        opt.step()
        ce_train = loss.item()

    ev = typed(cfg.eval, "eval")
    flown = {"predicted": [], "teacher": []}
    flown_u = {"predicted": [], "teacher": []}
    flown_priority = {"predicted": [], "teacher": []}
    eval_seeds = [int(s) for s in (ev.scenario_seeds or [scenario.cfg.seed])]
    eval_f, _, eval_d = labelled(eval_seeds)
    for name, deployments in (("predicted", decode(eval_f)), ("teacher", eval_d)):
        for s, deployment in zip(eval_seeds, deployments):
            task = Task(make_scenario(replace(scenario.cfg, seed=s, resample="none")), channel, graph)
            time_avg = policy_evaluation(task, FlyTo(task, int(cfg.seed), deployment), ev, int(cfg.seed))["time_avg"]
            flown[name].append(time_avg["total_mbps"])
            flown_u[name].append(time_avg["utility"])
            flown_priority[name].append(time_avg["priority_mbps"])
    for name, totals in flown.items():
        u, prio = flown_u[name], flown_priority[name]
        print(f"{name} deployment flown from the fixed starts, time-avg total on layouts {eval_seeds}: {[round(t, 1) for t in totals]}, "
              f"mean {sum(totals) / len(totals):.1f}; utility U mean {sum(u) / len(u):.1f}; priority mean {sum(prio) / len(prio):.1f} Mbps")
    return {"rows": rows, "flown": flown, "flown_utility": flown_u, "flown_priority": flown_priority}


def score_jobs(jobs, scenario, graph, labelled, held, unseen: int) -> dict:
    """The held ratios of each job's greedy deployments (its actor's picks, best first, as its
    evaluation flies them) on the probe's unseen layouts, to the teacher's."""
    from pathlib import Path

    from rl_uav.physics.scenario import draw_layouts

    from rl_uav.experiment.rebuild import rebuild_run

    seeds = list(range(2 * 10**5, 2 * 10**5 + unseen))
    _, table, teacher_d = labelled(seeds)
    teacher_u, teacher_total = held(table, teacher_d)
    side = scenario.cfg.area_m
    users = torch.cat([draw_layouts(scenario, torch.as_tensor(seeds)) / side, scenario.priority.float().expand(unseen, -1).unsqueeze(-1)], -1)
    print("| job | U unseen (of the teacher's) | total unseen [Mbps] (of the teacher's) | teacher's waypoints hit |\n|---|---|---|---|")
    out = {}
    for job in jobs:
        job = Path(job)
        cfg, task, learner = rebuild_run(job)
        if cfg.algo.name != "gnn_ac" or cfg.algo.action != "deployment":
            raise SystemExit(f"error: {job}: not a gnn_ac run with algo.action=deployment")
        if not (torch.equal(task.graph.waypoints, graph.waypoints) and torch.equal(task.scenario.priority, scenario.priority)):
            raise SystemExit(f"error: {job}: its graph or users' tiers are not those of the overrides' scenario: pass the overrides it was trained with")
        learner.load_state_dict(torch.load(job / "checkpoints" / "last.pt", weights_only=False)["learner"])
        with torch.no_grad():
            picks, _ = learner.actor_net.module.decode(users, scenario.cfg.num_uavs, greedy=True)
        u, total = held(table, picks)
        hit = float((picks.unsqueeze(-1) == teacher_d.unsqueeze(-2)).any(-1).float().mean())
        out[str(job)] = {"u_ratio": float(u.mean() / teacher_u.mean()), "total_ratio": float(total.mean() / teacher_total.mean()), "hit": hit}
        print(f"| {job} | {u.mean():.1f} ({out[str(job)]['u_ratio']:.3f}) | {total.mean():.1f} ({out[str(job)]['total_ratio']:.3f}) | {hit:.2f} |", flush=True)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("overrides", nargs="*", default=["+experiment=igcvis_generalist_teacher", "eval.scenario_seeds=[0,1,2,3,4]"],
                   help="Hydra overrides of the configuration whose scenario, channel, graph and eval are used")
    p.add_argument("--layouts", type=int, default=5000, help="training layouts")
    p.add_argument("--unseen", type=int, default=300, help="unseen layouts scored every --every steps")
    p.add_argument("--steps", type=int, default=6000, help="gradient steps (minibatches of 64 layouts)")
    p.add_argument("--hidden", type=int, default=64)
    p.add_argument("--layers", type=int, default=3)
    p.add_argument("--every", type=int, default=500)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--conditioning", choices=["full", "light"], default="full", help="how the waypoints already chosen enter: marked in the input (DeploymentScorer) or after the encoder (the generalist's DeploymentHead)")
    p.add_argument("--jobs", nargs="+", default=None, help="instead: score these trained gnn_ac jobs (algo.action=deployment) on the unseen layouts")
    args = p.parse_args(argv)
    for name in ("layouts", "unseen", "steps", "hidden", "layers", "every"):
        if getattr(args, name) < 1:
            p.error(f"--{name} is {getattr(args, name)}: it must be at least 1")
    run(args.overrides, args.layouts, args.unseen, args.steps, args.hidden, args.layers, args.every, args.seed, args.conditioning, args.jobs)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
