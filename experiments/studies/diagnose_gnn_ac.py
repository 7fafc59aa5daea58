"""Why a ``gnn_ac`` run did (not) learn: how much its actor's logits tell the moves apart.

    python experiments/studies/diagnose_gnn_ac.py JOB_DIR [JOB_DIR ...]

For each finished job (a folder with ``.hydra/overrides.yaml`` and ``checkpoints/last.pt``)
it rebuilds the job's scenario, graph and learner, then on 10 slots of 16 environments
driven by random legal moves prints, at initialisation and after training:

- the spread of the actor's logits over each UAV's legal moves (max - min, mean over
  UAVs and slots): near 0 is a uniform policy, whose policy gradient is near 0 too;
- the fraction of the score head's hidden tanh units not saturated (|pre-activation| < 3)
  on at least one of them: a saturated unit passes no gradient back.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from rl_uav.experiment.rebuild import rebuild_run
from rl_uav.experiment.training import Task


def rebuild(job: Path):
    cfg, task, learner = rebuild_run(job)
    if cfg.algo.name != "gnn_ac":
        raise SystemExit(f"error: {job}: algo is {cfg.algo.name}, this looks at gnn_ac runs only")
    return task, learner


@torch.no_grad()
def logit_statistics(task: Task, learner, slots: int = 10, envs: int = 16) -> tuple[float, float]:
    env = task.env(envs, 0, **learner.env_options())
    hidden = {}
    first = learner.actor_net.module.score[1][0]  # the score head: LayerNorm, then an MLP whose first layer this is
    hook = first.register_forward_hook(lambda m, i, o: hidden.__setitem__("pre", o))
    spread, active = [], []
    td = env.reset()
    for _ in range(slots):
        out = learner.actor_net(td.clone())
        logits, mask = out.get(("agents", "logits")), out.get(("agents", "action_mask"))
        top = logits.masked_fill(~mask, -float("inf")).amax(-1)
        bottom = logits.masked_fill(~mask, float("inf")).amin(-1)
        spread.append((top - bottom).mean().item())
        active.append((hidden["pre"].abs() < 3).flatten(0, -2).any(0).float().mean().item())
        td = env.rand_step(td)["next"]
    hook.remove()
    return sum(spread) / slots, sum(active) / slots


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("jobs", nargs="+", type=Path)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    print("| job | weights | logit spread over legal moves | score-head units not saturated |")
    print("|---|---|---|---|")
    for job in args.jobs:
        checkpoint = job / "checkpoints" / "last.pt"
        if not checkpoint.is_file():
            print(f"error: {checkpoint}: no checkpoint", file=sys.stderr)
            return 2
        task, learner = rebuild(job)
        for weights in ("initial", "trained"):
            if weights == "trained":
                learner.load_state_dict(torch.load(checkpoint, weights_only=False)["learner"])
            spread, active = logit_statistics(task, learner)
            print(f"| {job.name} | {weights} | {spread:.3g} | {active:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
