"""An example rl_uav learner shipped as a package of its own (see docs/learner_api.md).

``EpsilonGreedyBandit``: every UAV keeps, for each (waypoint, move) it has tried, the
mean of the reward that move earned in the next slot, and picks the best-valued legal
move (a random legal one with probability epsilon, untried moves first while it
explores). It is a contextual bandit (discount 0): it climbs towards the waypoints whose
immediate reward is highest, which on static users is where a good deployment sits.
It reads only the env's observations: ``("agents", "waypoint")``, the mask and the reward.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase

from rl_uav.errors import check_finite_fields, check_range
from rl_uav.learners import EnvInfo, Learner
from rl_uav.learners.base import masked_greedy, random_legal

__all__ = ["BanditConfig", "EpsilonGreedyBandit"]

#: the value of an untried move in the greedy policy: below every tried one, above an illegal one
UNTRIED = -1e30


@dataclass
class BanditConfig:
    name: str = "bandit"
    eps_start: float = 1.0
    eps_end: float = 0.05
    eps_decay_episodes: int = 2000  # linear decay from eps_start to eps_end

    def validate(self, prefix: str = "algo") -> BanditConfig:
        check_finite_fields(self, prefix)
        check_range(f"{prefix}.eps_start", self.eps_start, 0, 1)
        check_range(f"{prefix}.eps_end", self.eps_end, 0, 1)
        check_range(f"{prefix}.eps_decay_episodes", self.eps_decay_episodes, 1, 10**9)
        return self


class EpsilonGreedyBandit(Learner):
    config_class = BanditConfig

    def __init__(self, cfg: BanditConfig, info: EnvInfo, seed: int):
        super().__init__(cfg, info, seed)
        shape = (info.num_agents, info.num_waypoints, info.max_degree)
        self.value = torch.zeros(shape)  # mean next-slot reward of (agent, waypoint, move)
        self.count = torch.zeros(shape)
        self.epsilon = cfg.eps_start
        self._agents = torch.arange(info.num_agents)

    def policy(self, td: TensorDictBase, explore: bool) -> TensorDictBase:
        waypoint, mask = td.get(("agents", "waypoint")), td.get(("agents", "action_mask"))  # [B, N], [B, N, D]
        tried = self.count[self._agents, waypoint] > 0
        value = self.value[self._agents, waypoint]
        if explore:  # untried moves first, then the best; epsilon of the time a random legal one
            action = masked_greedy(torch.where(tried, value, torch.inf), mask)
            random = random_legal(mask, self.rng)
            action = torch.where(torch.rand(action.shape, generator=self.rng) < self.epsilon, random, action)
        else:
            action = masked_greedy(torch.where(tried, value, UNTRIED), mask)
        td.set(("agents", "action"), action)
        return td

    def slots_per_batch(self, horizon: int) -> int:
        return 1  # online: every slot's reward is folded in before the next move

    def update(self, rollout: TensorDictBase) -> dict[str, float]:
        # rollout [B, T]: (agent, waypoint, move) -> running mean of the reward it earned
        waypoint = rollout.get(("agents", "waypoint"))  # [B, T, N]
        action = rollout.get(("agents", "action"))
        reward = rollout.get(("next", "agents", "reward")).squeeze(-1)
        _, m, d = self.value.shape
        cell = (self._agents * m + waypoint) * d + action  # flat index into [N, M, D]
        flat_count, flat_value = self.count.view(-1), self.value.view(-1)
        added = torch.zeros_like(flat_count).index_add_(0, cell.reshape(-1), torch.ones(cell.numel()))
        summed = torch.zeros_like(flat_value).index_add_(0, cell.reshape(-1), reward.reshape(-1).float())
        seen = added > 0
        flat_value[seen] += (summed[seen] - added[seen] * flat_value[seen]) / (flat_count[seen] + added[seen])
        flat_count += added
        return {"tried_fraction": float((self.count > 0).float().mean())}

    def set_progress(self, episodes_done: int) -> dict[str, float]:
        frac = min(1.0, episodes_done / self.cfg.eps_decay_episodes)
        self.epsilon = self.cfg.eps_start + frac * (self.cfg.eps_end - self.cfg.eps_start)
        return {"epsilon": self.epsilon}

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {**super().state_dict(), "value": self.value.clone(), "count": self.count.clone()}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        super().load_state_dict(state)
        self.value.copy_(state["value"])
        self.count.copy_(state["count"])
