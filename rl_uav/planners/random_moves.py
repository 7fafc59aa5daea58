"""``random_moves``: uniformly random legal moves every slot, seeded by the run.

The zero of the benchmark's score (``rl_uav.benchmark``): what a policy that knows nothing
achieves on the task's graph from the same fixed starts. It is not the paper's ``random``
scheme, which holds N random positions. The moves are those of ``RandomLegalPolicy``
(uniform over the legal actions of ``("agents", "action_mask")``), drawn from the run's
seed; it reads neither the users nor the channel, and does not train.
"""

from __future__ import annotations

from dataclasses import dataclass

from tensordict import TensorDictBase

from rl_uav.errors import check_finite_fields
from rl_uav.learners.base import random_legal
from rl_uav.planners.base import Planner


@dataclass
class RandomMovesConfig:
    name: str = "random_moves"

    def validate(self, prefix: str = "algo") -> RandomMovesConfig:
        check_finite_fields(self, prefix)
        return self


class RandomMoves(Planner):
    config_class = RandomMovesConfig

    def policy(self, td: TensorDictBase, explore: bool) -> TensorDictBase:
        # every rollout draws its own moves (no planning per distinct state, unlike the planners)
        td.set(("agents", "action"), random_legal(td.get(("agents", "action_mask")), self.rng))
        return td

    def summary(self) -> dict:
        return {}
