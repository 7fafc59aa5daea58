"""Tabular Independent Q-Learning on the waypoint graph (paper Eq. 9, Algorithm 1).

One Q-table per UAV, ``Q[n, s, a]`` with s the waypoint (``state: waypoint``) or
(waypoint, slot) (``state: waypoint_time``, which moving users need), a the index
into the waypoint's neighbour list. Every agent learns from the one global reward:

    Q_n(s, a) <- Q_n(s, a) + alpha [ r + gamma max_{a' legal in s'} Q_n(s', a') - Q_n(s, a) ]

The horizon T is a time limit (the env reports it as ``truncated``). With
``state: waypoint`` the agent cannot see the slot, so it bootstraps past T as in
the infinite-horizon discounted problem (Pardo et al., "Time Limits in RL", 2018);
with ``state: waypoint_time`` the slot is in the state and T is terminal.

Online, as Algorithm 1 (``update: slot``, the default). B parallel episodes step
one slot, Q is updated from that slot's B x N transitions, and the next slot acts
on the updated table. Within a slot several of the B episodes may update the same
(n, s, a); those k colliding updates count as k sequential Eq. 9 steps towards
their mean target y:

    Q <- Q + (1 - (1 - alpha)^k) (y - Q)

which is what k sequential updates give when their targets are equal (exact when
k = 1; with B = 1 it is Eq. 9 itself). ``update: episode`` is the batch variant:
the policy is frozen while B whole episodes are collected, then their slots are
applied in order t = 0..T-1 with the same rule.

Beyond the paper (``reward``, ``explore``): ``reward: difference`` learns from
T - T(without UAV n) instead of T (the environment computes it exactly), which
keeps T the potential of the game while removing the other agents' noise from
each agent's signal. ``explore: round_robin`` is a final phase: from
``round_robin_start`` of the epsilon schedule on, one agent at a time explores
(agent n for ``explore_block`` episodes, then agent n+1) while the others act
greedily, so an agent improves against a fixed team instead of a moving one.

For moving users (``state``, ``step_size``, ``reward_channel``; beyond the paper):
``state: waypoint_phase`` puts the slot in the state coarsely, as one of ``phases``
equal phases of the horizon (M x P states instead of M x (T+1): time dependence
learnt from P times fewer samples per state); like ``waypoint_time`` it treats T
as terminal. ``step_size: visits`` steps each Q cell by
max(alpha_min, n^-omega) on its n-th update (n^-omega with omega in (1/2, 1] is the
classic schedule under which tabular Q-learning converges with noisy rewards;
Even-Dar and Mansour 2003), instead of the constant alpha that keeps Q noisy.
``reward_channel: mean`` asks the environment for the reward on the mean channel
(the metrics stay faded).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase

from rl_uav.errors import check_choice, check_finite_fields, check_range
from rl_uav.learners.base import EnvInfo, Learner, masked_greedy, random_legal
from rl_uav.simd import pow_by_segments


@dataclass
class IQLConfig:
    name: str = "iql"
    alpha: float = 0.25
    gamma: float = 0.95
    eps_start: float = 1.0
    eps_end: float = 0.05
    eps_decay_episodes: int = 5000  # linear decay from eps_start to eps_end
    state: str = "waypoint"  # waypoint | waypoint_time | waypoint_phase
    phases: int = 10  # waypoint_phase: the horizon in this many equal phases
    q_init: float = 0.0
    update: str = "slot"  # slot (online, Algorithm 1) | episode (policy frozen per batch of episodes)
    reward: str = "global"  # global (the paper: T) | difference (T - T without the agent)
    explore: str = "independent"  # independent (every agent) | round_robin (one agent at a time)
    explore_block: int = 20  # round_robin: episodes per agent's turn
    round_robin_start: float = 0.5  # round_robin: from this fraction of eps_decay_episodes on (before: independent)
    step_size: str = "constant"  # constant (alpha, the paper) | visits (max(alpha_min, n^-omega) on a cell's n-th update)
    omega: float = 0.7
    alpha_min: float = 0.01
    reward_channel: str = "faded"  # faded (the paper) | mean: the reward on the mean channel

    def validate(self, prefix: str = "algo") -> IQLConfig:
        check_finite_fields(self, prefix)
        check_range(f"{prefix}.alpha", self.alpha, 0, 1, lo_open=True)
        check_range(f"{prefix}.gamma", self.gamma, 0, 1)
        check_range(f"{prefix}.eps_start", self.eps_start, 0, 1)
        check_range(f"{prefix}.eps_end", self.eps_end, 0, self.eps_start)
        check_range(f"{prefix}.eps_decay_episodes", self.eps_decay_episodes, 1, 10**9)
        check_choice(f"{prefix}.state", self.state, ["waypoint", "waypoint_time", "waypoint_phase"])
        check_range(f"{prefix}.phases", self.phases, 1, 100_000)
        check_range(f"{prefix}.q_init", self.q_init, -1e9, 1e9)
        check_choice(f"{prefix}.update", self.update, ["slot", "episode"])
        check_choice(f"{prefix}.reward", self.reward, ["global", "difference"])
        check_choice(f"{prefix}.explore", self.explore, ["independent", "round_robin"])
        check_range(f"{prefix}.explore_block", self.explore_block, 1, 10**9)
        check_range(f"{prefix}.round_robin_start", self.round_robin_start, 0, 1)
        check_choice(f"{prefix}.step_size", self.step_size, ["constant", "visits"])
        check_range(f"{prefix}.omega", self.omega, 0.5, 1, lo_open=True)
        check_range(f"{prefix}.alpha_min", self.alpha_min, 0, 1)
        check_choice(f"{prefix}.reward_channel", self.reward_channel, ["faded", "mean"])
        return self


class IQL(Learner):
    config_class = IQLConfig

    def __init__(self, cfg: IQLConfig, info: EnvInfo, seed: int):
        super().__init__(cfg, info, seed)
        times = {"waypoint": 1, "waypoint_time": info.horizon + 1, "waypoint_phase": cfg.phases}[cfg.state]
        self.q = torch.full((info.num_agents, info.num_waypoints * times, info.max_degree), float(cfg.q_init))
        self.visits = torch.zeros_like(self.q) if cfg.step_size == "visits" else None
        self.epsilon = cfg.eps_start
        self._agents = torch.arange(info.num_agents)
        self.explorer = None  # round_robin: the one agent that explores now

    def env_options(self) -> dict:
        return {"reward": self.cfg.reward, "reward_channel": self.cfg.reward_channel}

    def slots_per_batch(self, horizon: int) -> int:
        return 1 if self.cfg.update == "slot" else horizon

    def state_index(self, agents_td: TensorDictBase) -> torch.Tensor:
        """Row of the Q-table of each agent, ``[..., N]``."""
        s = agents_td.get("waypoint")
        if self.cfg.state == "waypoint_time":
            s = agents_td.get("slot").squeeze(-1) * self.info.num_waypoints + s
        elif self.cfg.state == "waypoint_phase":  # slot 0..T -> phase 0..P-1 (slot T joins the last phase)
            phase = (agents_td.get("slot").squeeze(-1) * self.cfg.phases // self.info.horizon).clamp_max(self.cfg.phases - 1)
            s = phase * self.info.num_waypoints + s
        return s

    def q_values(self, agents_td: TensorDictBase) -> torch.Tensor:
        """``Q_n(s_n, .)`` of each agent, ``[..., N, D]``."""
        return self.q[self._agents, self.state_index(agents_td)]

    def policy(self, td: TensorDictBase, explore: bool) -> TensorDictBase:
        agents = td.get("agents")
        mask = agents.get("action_mask")
        action = masked_greedy(self.q_values(agents), mask)
        if explore and self.epsilon > 0:
            explore_now = torch.rand(action.shape, generator=self.rng) < self.epsilon
            if self.explorer is not None:
                explore_now &= self._agents == self.explorer
            action = torch.where(explore_now, random_legal(mask, self.rng), action)
        td.set(("agents", "action"), action)
        return td

    def set_progress(self, episodes_done: int) -> dict[str, float]:
        c = self.cfg
        frac = min(1.0, episodes_done / c.eps_decay_episodes)
        self.epsilon = c.eps_start + frac * (c.eps_end - c.eps_start)
        if c.explore == "round_robin" and episodes_done >= c.round_robin_start * c.eps_decay_episodes:
            self.explorer = (episodes_done // c.explore_block) % self.info.num_agents
        return {"epsilon": self.epsilon}

    def update(self, rollout: TensorDictBase) -> dict[str, float]:
        td_abs = []
        for t in range(rollout.shape[1]):  # slots in order; agents and episodes batched
            step = rollout[:, t]
            td_abs.append(self.td_update(step))
        return {"td_error": float(torch.cat(td_abs).abs().mean())}

    def td_update(self, step: TensorDictBase) -> torch.Tensor:
        """Eq. 9 for one slot of B episodes; returns the TD errors ``[B * N]``."""
        nxt = step.get("next")
        s = self.state_index(step.get("agents"))  # [B, N]
        a = step.get(("agents", "action"))
        r = nxt.get(("agents", "reward")).squeeze(-1)  # [B, N] (the same for every agent)
        q_next = self.q_values(nxt.get("agents")).masked_fill(~nxt.get(("agents", "action_mask")), float("-inf")).amax(-1)
        end = nxt.get("terminated")
        if self.cfg.state != "waypoint":  # the slot is in the state: the horizon is terminal
            end = end | nxt.get("truncated")
        alive = ~end.expand_as(r)
        target = r + self.cfg.gamma * torch.where(alive, q_next, torch.zeros_like(q_next))
        flat = self.cells(s, a)  # [B * N] cells of Q
        q_flat = self.q.view(-1)
        # k colliding updates of one cell: k sequential steps towards their mean target.
        # The touched cells (sorted) and their sums and counts come from the B x N updates
        # alone: zero arrays the size of the whole table cost O(N M D) a slot at scale
        cells, inverse = torch.unique(flat, sorted=True, return_inverse=True)
        targets = target.reshape(-1)
        sums = targets.new_zeros(cells.shape[0]).index_add_(0, inverse, targets)
        k = targets.new_zeros(cells.shape[0]).index_add_(0, inverse, torch.ones_like(targets))
        error = targets - q_flat[flat]
        q_flat[cells] += self.step_fractions(cells, k) * (sums / k - q_flat[cells])
        return error

    def step_fractions(self, cells: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
        """``1 - (1 - alpha)^k`` of each touched cell, its ``k`` updates of this slot; with
        ``step_size: visits`` from the cell's visit count, which advances by ``k``."""
        alpha, runs = self.cfg.alpha, self.cells_per_run(cells)
        if self.visits is not None:  # the cell's step size at its next update, from its visit count
            seen = self.visits.view(-1)
            alpha = pow_by_segments(seen[cells] + 1, -self.cfg.omega, runs).clamp_min(self.cfg.alpha_min)
            seen[cells] += k
        return 1.0 - pow_by_segments(1.0 - alpha, k, runs)

    def cells_per_run(self, cells: torch.Tensor) -> torch.Tensor | None:
        """How many of the touched (sorted) ``cells`` are each independent run's, in order: a
        batch of runs takes each run's ``pow`` as the run alone does (``rl_uav.simd``). None: one run."""
        return None

    def cells(self, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        """Flat indices into ``self.q`` of the cells (agent n, state ``s``, action ``a``), ``[B * N]``."""
        n_states, d = self.q.shape[-2:]
        return ((self._agents * n_states + s) * d + a).reshape(-1)

    def state_dict(self) -> dict[str, torch.Tensor]:
        state = {**super().state_dict(), "q": self.q.clone(), "epsilon": torch.tensor(self.epsilon, dtype=torch.float64)}
        if self.visits is not None:
            state["visits"] = self.visits.clone()
        return state

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        super().load_state_dict(state)
        self.q.copy_(state["q"])
        if self.visits is not None:
            self.visits.copy_(state["visits"])
        self.epsilon = float(state["epsilon"])
