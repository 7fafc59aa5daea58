"""Can a ``gnn_ac`` actor learn the teacher's moves at all? Behaviour cloning, no reward.

    python experiments/studies/imitate_teacher.py JOB_DIR [JOB_DIR ...] [--layouts 200] [--steps 600]

For each job folder (a run of ``gnn_ac`` with ``algo.teacher=static_best`` and
``scenario.resample=episode``, e.g. ``+experiment=igcvis_generalist_teacher``; only its
configuration is read), it rebuilds the job's scenario, graph and a fresh actor, then:

1. collects ``--layouts`` training layouts' states (environments driven by random legal
   moves, each state labelled with the teacher's set of moves) and as many states of
   other, unseen layouts;
2. trains the actor on the cross-entropy to the teacher's set alone (Adam, the job's lr
   and minibatch size, its gradient clip) for ``--steps`` steps;
3. prints, every 100 steps, the cross-entropy and the agreement (the share of UAVs whose
   greedy move is one of the teacher's) on the training and the unseen layouts' states,
   and at the end the cloned policy's greedy time-averaged total on the layouts of the
   job's ``eval.scenario_seeds`` (as the job's own evaluation scores it).

It separates the two reasons a student can stay below its teacher: the actor cannot
express the teacher's moves on unseen layouts (unseen agreement stays low, even though
training agreement rises), or the reinforcement-learning loop keeps it from them.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import torch


def collect(task, learner, layouts: int, seed: int, envs: int = 20):
    """``layouts`` episodes' worth of labelled states (random legal moves), flattened."""
    env = task.env(envs, seed, resample=True, **learner.env_options())
    parts = []
    with torch.no_grad():
        for _ in range(max(1, layouts // envs)):
            parts.append(env.rollout(task.scenario.cfg.horizon, break_when_any_done=False).reshape(-1))
            env.reset()
    keys = [*learner.actor_net.in_keys, ("agents", "action_mask"), learner.loss.label_key]
    return torch.cat([p.select(*keys) for p in parts])


def clone(job: Path, layouts: int, steps: int) -> None:
    from rl_uav.experiment.rebuild import rebuild_run
    from rl_uav.experiment.cli import typed
    from rl_uav.experiment.evaluation import policy_evaluation
    from rl_uav.experiment.training import Task
    from rl_uav.physics import make_scenario

    run_cfg, task, learner = rebuild_run(job)
    cfg = learner.cfg
    if run_cfg.algo.name != "gnn_ac" or cfg.teacher == "none":
        raise SystemExit(f"error: {job}: not a gnn_ac run with algo.teacher set: there is nothing to clone")
    seed = int(run_cfg.seed)
    torch.manual_seed(seed)
    train_set, unseen = collect(task, learner, layouts, seed), collect(task, learner, layouts, seed + 10**6)
    opt = torch.optim.Adam(learner.actor_net.parameters(), lr=cfg.lr, eps=cfg.adam_eps)
    gen = torch.Generator().manual_seed(seed)

    def score(data):
        with torch.no_grad():
            ce, agree = learner.loss.teacher_term(data, learner.actor_net(data.select(*learner.actor_net.in_keys))[learner.logits_key])
        return float(ce), agree

    print(f"{job}: {train_set.shape[0]} training states ({layouts} layouts), {unseen.shape[0]} unseen; global_view={cfg.global_view}, action={cfg.action}")
    print("| step | CE train | agreement train | CE unseen | agreement unseen |\n|---|---|---|---|---|")
    for step in range(steps + 1):
        if step % 100 == 0:
            (ct, at), (cu, au) = score(train_set[:4000]), score(unseen[:4000])
            print(f"| {step} | {ct:.3f} | {at:.3f} | {cu:.3f} | {au:.3f} |", flush=True)
        if step == steps:
            break
        mb = train_set[torch.randint(0, train_set.shape[0], (cfg.minibatch_size,), generator=gen)]
        ce, _ = learner.loss.teacher_term(mb, learner.actor_net(mb.select(*learner.actor_net.in_keys))[learner.logits_key])
        opt.zero_grad()
        ce.backward()
        torch.nn.utils.clip_grad_norm_(learner.actor_params, cfg.grad_clip)
        opt.step()
    ev = typed(run_cfg.eval, "eval")
    totals = []
    for s in ev.scenario_seeds or [task.scenario.cfg.seed]:
        layout = Task(make_scenario(replace(task.scenario.cfg, seed=int(s), resample="none")), task.channel, task.graph)
        totals.append(policy_evaluation(layout, learner, ev, seed)["time_avg"]["total_mbps"])
    print(f"cloned policy, greedy, time-avg total on layouts {ev.scenario_seeds}: {[round(t, 1) for t in totals]}, mean {sum(totals) / len(totals):.1f}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("jobs", type=Path, nargs="+")
    p.add_argument("--layouts", type=int, default=200, help="training layouts (and as many unseen ones)")
    p.add_argument("--steps", type=int, default=600, help="gradient steps")
    args = p.parse_args(argv)
    for job in args.jobs:
        clone(job, args.layouts, args.steps)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
