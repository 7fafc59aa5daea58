"""Static positioning: the condenser's deployment held for the whole episode (no learning)."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase

from rl_uav.errors import ConfigError, check_finite_fields
from rl_uav.learners.base import EnvInfo, Learner


@dataclass
class StaticConfig:
    name: str = "static"

    def validate(self, prefix: str = "algo") -> StaticConfig:
        check_finite_fields(self, prefix)
        return self


class Static(Learner):
    config_class = StaticConfig

    def __init__(self, cfg: StaticConfig, info: EnvInfo, seed: int):
        super().__init__(cfg, info, seed)
        if info.deployment is None:
            raise ConfigError("algo", "static needs a graph with a deployment (graph=ra_qagc|kmeans|snr|random|kmeans_static|optimal, not grid)")

    def policy(self, td: TensorDictBase, explore: bool) -> TensorDictBase:
        # action 0 is the waypoint itself (hover) in every neighbour list
        mask = td.get(("agents", "action_mask"))
        td.set(("agents", "action"), torch.zeros(mask.shape[:-1], dtype=torch.long))
        return td

    def eval_start(self) -> torch.Tensor:
        return self.info.deployment

    @property
    def trains(self) -> bool:
        return False
