"""Does a trained policy read the users' priority tier? Score it again with the tier hidden.

    python experiments/studies/ablate_tier.py RUN_DIR [RUN_DIR ...] [--scenario-seeds 0,1,2,3,4]

For every finished run (a folder of ``python -m rl_uav.train`` with its checkpoint) of a
learner that observes the users (``gnn_ac``; the ``"users"`` observation holds x / area,
y / area and the tier of every user), the trained policy is scored by the run's own
evaluation three times: with the observation as it is, with every user shown as
non-priority (``zero``), and with the tiers shuffled among the users (``shuffle``: the same
number of priority users, in the wrong places). Only what the policy sees changes: the
environment, its rewards and metrics keep the true tiers. A policy that uses the tier loses
utility without it; one that scores the same has learnt to ignore it.

``--scenario-seeds`` scores on those layouts (default: the run's ``zero_shot`` layouts if it
has them, else its own). Prints the mean over runs and layouts of the time-averaged total,
priority throughput and utility U per mode.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

MODES = ("as_is", "zero", "shuffle")


class HiddenTiers(TensorDictModuleBase):
    """Runs ``policy`` on a copy of the observation whose tier column is zeroed or shuffled
    (one fixed permutation of the users); only the action comes back."""

    def __init__(self, policy: TensorDictModuleBase, mode: str, num_users: int, seed: int = 0):
        super().__init__()
        self.policy, self.mode = policy, mode
        self.in_keys, self.out_keys = list(policy.in_keys), [("agents", "action")]
        self.register_buffer("order", torch.randperm(num_users, generator=torch.Generator().manual_seed(seed)), persistent=False)

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        users = td.get("users").clone()
        users[..., 2] = 0.0 if self.mode == "zero" else users[..., 2][..., self.order]
        seen = td.clone(False)  # a shallow copy: the environment's own observation is not touched
        seen.set("users", users)
        td.set(("agents", "action"), self.policy(seen).get(("agents", "action")))
        return td


def load_run(run: Path):
    """(task, learner, eval config, seed) of a finished run, its learner loaded from the checkpoint."""
    from rl_uav.experiment.rebuild import rebuild_run
    from rl_uav.experiment.checkpoints import load_checkpoint
    from rl_uav.experiment.cli import typed

    cfg, task, learner = rebuild_run(run)
    learner.load_state_dict(load_checkpoint(str(run))["learner"])
    return task, learner, typed(cfg.eval, "eval"), int(cfg.seed)


def ablate(run: Path, scenario_seeds: list[int] | None) -> dict[str, list[tuple[float, float, float]]]:
    """mode -> [(time-avg total, priority, utility)] over the layouts."""
    from rl_uav.experiment.evaluation import policy_evaluation
    from rl_uav.experiment.training import Task
    from rl_uav.physics import make_scenario

    task, learner, ev, seed = load_run(run)
    module = learner.as_module(explore=False)
    if "users" not in module.in_keys:
        raise SystemExit(f"error: {run}: its learner ({type(learner).__name__}) does not observe the users, so it cannot read their tier")
    if scenario_seeds is None:
        results = json.loads((run / "results.json").read_text())
        scenario_seeds = [int(s) for s in results.get("zero_shot", {})] or [task.scenario.cfg.seed]
    own = learner.as_module
    scores: dict[str, list[tuple[float, float, float]]] = {m: [] for m in MODES}
    for mode in MODES:
        learner.as_module = own if mode == "as_is" else (lambda explore, m=mode: HiddenTiers(own(explore), m, task.scenario.num_users))
        for s in scenario_seeds:
            layout = Task(make_scenario(replace(task.scenario.cfg, seed=s, resample="none")), task.channel, task.graph)
            t = policy_evaluation(layout, learner, ev, seed)["time_avg"]
            scores[mode].append((t["total_mbps"], t["priority_mbps"], t["utility"]))
    learner.as_module = own
    return scores


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("runs", type=Path, nargs="+")
    p.add_argument("--scenario-seeds", default=None, help="comma-separated layouts to score on")
    args = p.parse_args(argv)
    seeds = [int(s) for s in args.scenario_seeds.split(",")] if args.scenario_seeds else None
    pooled: dict[str, list] = {m: [] for m in MODES}
    for run in args.runs:
        for mode, rows in ablate(run, seeds).items():
            pooled[mode] += rows
    print(f"{len(args.runs)} run(s), {len(pooled['as_is'])} scores per mode (mean)")
    print("| tiers the policy sees | time-avg total [Mbps] | priority [Mbps] | utility U |\n|---|---|---|---|")
    for mode in MODES:
        total, priority, utility = torch.tensor(pooled[mode]).mean(0).tolist()
        print(f"| {mode} | {total:.1f} | {priority:.1f} | {utility:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
