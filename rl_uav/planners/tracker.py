"""``tracker``: a model-based planner that knows the users ``horizon`` slots ahead.

What a practitioner would try before RL. Every slot t, from the joint position p, it
plans the UAVs' next H = min(horizon, T - t) positions to maximise
sum_{h=1..H} U(p_{t+h}, t+h) under the hop limit (each UAV moves to a neighbour of
its waypoint, or hovers), takes the first move and plans again next slot (a receding
horizon).

- ``horizon: 1`` with at most ``joint_limit`` joint moves (D^N): exhaustive over them,
  so the move is the best joint legal move for the next slot.
- Otherwise, coordinate ascent over UAVs: each UAV in turn takes its best H-slot path
  against the others' planned paths (exact for one UAV: dynamic programming over the
  graph, H x M utilities), until a round improves no UAV's path (or ``max_rounds``).
  The search starts from the best of three plans: the previous slot's plan (its
  tail, held at the end), the one-step tracker rolled over the window, and ``init``:
  ``static_best`` (default) flies the fewest-hop path to the ``static_best``
  deployment and holds, so with the whole episode as the horizon the tracker is never
  below ``static_best`` in mean-channel utility, and every re-plan is at least as good
  as keeping the old plan; ``hover`` starts from staying put (a weaker local search).

``forecast``: what the plans believe about the users' future.
- ``clairvoyant`` (default): the users' true future positions (the scenario's snapshots): an
  upper reference, not a deployable system.
- ``hold``: causal; users stay where they were seen in the current slot.
- ``velocity``: causal; each user keeps the velocity of its last two seen slots (hold in
  slot 0), clipped to the area.
A causal tracker's ``init=static_best`` is the best deployment for the users as last seen
(the cycle's static_best would read the future), so it never reads a slot beyond the current one.

Decisions use the mean channel, so they do not depend on the fading draw.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from rl_uav.errors import check_choice, check_finite_fields, check_range
from rl_uav.planners.base import Planner
from rl_uav.planners.utility import tensor_digest
from rl_uav.planners.static_best import StaticBest, StaticBestConfig
from rl_uav.physics import CandidateGainTable
from rl_uav.planners.utility import CHANNEL_MODELS, SlotUtility

FORECASTS = ["clairvoyant", "hold", "velocity"]


@dataclass
class TrackerConfig:
    name: str = "tracker"
    horizon: int = 1  # slots planned ahead (receding horizon); >= scenario.horizon: the whole remaining episode
    joint_limit: int = 20_000  # horizon 1: exhaustive over the D^N joint moves up to this many
    max_rounds: int = 10  # coordinate-ascent rounds per plan
    init: str = "static_best"  # static_best: start the search from the flight to static_best | hover
    exhaustive_limit: int = 20_000_000  # init=static_best: its search (exhaustive up to C(M, N) = this)
    channel_model: str = "textbook"  # in a city: plan on the sigmoid (textbook) or on the city (city)
    forecast: str = "clairvoyant"  # the users' future: clairvoyant (true) | hold | velocity (causal)

    def validate(self, prefix: str = "algo") -> TrackerConfig:
        check_finite_fields(self, prefix)
        check_range(f"{prefix}.horizon", self.horizon, 1, 100_000)
        check_range(f"{prefix}.joint_limit", self.joint_limit, 1, 10**8)
        check_range(f"{prefix}.max_rounds", self.max_rounds, 1, 10_000)
        check_choice(f"{prefix}.init", self.init, ["static_best", "hover"])
        check_range(f"{prefix}.exhaustive_limit", self.exhaustive_limit, 1, 10**15)
        check_choice(f"{prefix}.channel_model", self.channel_model, CHANNEL_MODELS)
        check_choice(f"{prefix}.forecast", self.forecast, FORECASTS)
        return self


class Tracker(Planner):
    config_class = TrackerConfig
    seed_free = True  # plans on the mean channel of the task: the same decisions in every run

    def __init__(self, cfg: TrackerConfig, task, seed: int, utility=None):
        super().__init__(cfg, task, seed, utility)
        self.warm: dict[tuple, torch.Tensor] = {}  # (slot, joint position) -> the plan made for it one slot earlier
        self.static = None
        self.seen: dict[int, tuple] = {}  # causal: snapshot seen -> (its hold utility, the static init on it)
        if cfg.init == "static_best" and cfg.forecast == "clairvoyant":
            self.static = StaticBest(StaticBestConfig(exhaustive_limit=cfg.exhaustive_limit, channel_model=cfg.channel_model), task, seed, self.utility)

    def decision_key(self, states: torch.Tensor, slot: int) -> tuple:
        """The warm starts the planning of these states would begin from are part of the decision:
        they hold the history of the run's rollouts (a shared decision needs the same history)."""
        warm = [self.warm.get((slot, tuple(row))) for row in states.tolist()]
        held = [w for w in warm if w is not None]
        return (*super().decision_key(states, slot), tensor_digest(*held, text=str([w is not None for w in warm])))

    def decide(self, states: torch.Tensor, slot: int) -> torch.Tensor:
        """A shared decision also brings the warm starts its planning left (what this run's own
        planning would have left), so the run's later plans and its summary are its own."""
        memo, key = self.utility.searches, self.decision_key(states, slot)
        if key in memo:
            self.warm.update(memo[(*key, "warm")])
            return super().decide(states, slot)
        before = dict(self.warm)
        out = super().decide(states, slot)
        memo[(*key, "warm")] = {k: v for k, v in self.warm.items() if before.get(k) is not v}
        return out

    def next_waypoints(self, waypoint: torch.Tensor, slot: int) -> torch.Tensor:
        if self.cfg.forecast == "clairvoyant":
            return self.plan(waypoint, slot)
        # causal: this decision plans on a utility built from the slots seen so far only
        truth, static = self.utility, self.static
        self.utility, self.static = self.forecast_utility(slot)
        try:
            return self.plan(waypoint, slot)
        finally:
            self.utility, self.static = truth, static

    def forecast_utility(self, slot: int) -> tuple:
        """(the utility of the forecast users for slots slot + 1.., the static init on the users seen now)."""
        truth, sc = self.utility, self.task.scenario
        now = int(sc.snapshot_index(slot))
        if now not in self.seen:
            hold = ForecastUtility(truth, sc.users[now].unsqueeze(0), slot)
            init = None
            if self.cfg.init == "static_best":
                init = StaticBest(StaticBestConfig(exhaustive_limit=self.cfg.exhaustive_limit, channel_model=self.cfg.channel_model), self.task, 0, hold)
            self.seen[now] = (hold, init)
        hold, init = self.seen[now]
        if self.cfg.forecast == "hold" or slot == 0:
            return ForecastUtility.moved(hold, slot), init
        h = max(1, min(self.cfg.horizon, self.info.horizon - slot))
        here, before = sc.users[now], sc.users[int(sc.snapshot_index(slot - 1))]
        steps = torch.arange(1, h + 1, dtype=here.dtype).view(h, 1, 1)
        ahead = (here + steps * (here - before)).clamp(0.0, sc.cfg.area_m)  # [H, K, 2]
        return ForecastUtility(truth, ahead, slot), init

    def plan(self, waypoint: torch.Tensor, slot: int) -> torch.Tensor:
        h = min(self.cfg.horizon, self.info.horizon - slot)
        if h < 1:  # past the horizon (a rollout longer than T): hover
            return waypoint
        if h == 1:
            return self.one_step(waypoint, slot)
        plan = self.coordinate_ascent(waypoint, slot, h)  # [B, H, N]
        for path in plan:  # remember each plan's tail for the next slot (one per distinct state)
            self.warm[(slot + 1, tuple(path[0].tolist()))] = path[1:]
        return plan[:, 0]

    def one_step(self, waypoint: torch.Tensor, slot: int) -> torch.Tensor:
        """The one-step tracker's move: exhaustive over the D^N joint moves within
        ``joint_limit``, else coordinate ascent over UAVs for the next slot."""
        if self.graph.max_degree ** waypoint.shape[1] <= self.cfg.joint_limit:
            return self.best_joint_move(waypoint, slot)
        return self.coordinate_ascent(waypoint, slot, 1)[:, 0]

    def best_joint_move(self, waypoint: torch.Tensor, slot: int) -> torch.Tensor:
        """The legal joint move ``[B, N]`` with the highest U in slot + 1 (exhaustive)."""
        b, n = waypoint.shape
        d = self.graph.max_degree
        digits = torch.cartesian_prod(*[torch.arange(d)] * n).view(-1, n) if n > 1 else torch.arange(d).unsqueeze(1)
        agents = torch.arange(n)
        nb, mask = self.graph.neighbours[waypoint], self.graph.mask[waypoint]  # [B, N, D]
        joint = nb[:, agents, digits]  # [B, D^N, N]
        legal = mask[:, agents, digits].all(-1)
        u = self.utility(joint, slot + 1).masked_fill(~legal, float("-inf"))
        return joint[torch.arange(b), u.argmax(-1)]

    def initial_plan(self, waypoint: torch.Tensor, slot: int, h: int) -> tuple[torch.Tensor, torch.Tensor]:
        """(plan ``[B, H, N]``, its value ``[B]``): the better of ``init`` and the tail of last
        slot's plan for this state (held at the end)."""
        if self.static is None:
            plan = waypoint.unsqueeze(1).expand(-1, h, -1).clone()
        else:  # the flight to static_best, then holding it
            steps, here = [], waypoint
            for t in range(slot, slot + h):
                here = self.static.next_waypoints(here, t)
                steps.append(here)
            plan = torch.stack(steps, 1)
        value = self.plan_value(plan, slot)
        if h > 1:  # the one-step tracker rolled over the window: the H-slot plan is never worse than it
            steps, here = [], waypoint
            for t in range(slot, slot + h):
                here = self.one_step(here, t)
                steps.append(here)
            greedy = torch.stack(steps, 1)
            greedy_value = self.plan_value(greedy, slot)
            better = greedy_value > value
            plan[better], value[better] = greedy[better], greedy_value[better]
        tails = [self.warm.get((slot, tuple(row.tolist()))) for row in waypoint]
        have = [i for i, tail in enumerate(tails) if tail is not None and tail.shape[0] > 0]
        if have:
            warm = plan[have].clone()
            for j, i in enumerate(have):
                tail = tails[i][:h]
                warm[j] = torch.cat([tail, tail[-1:].expand(h - tail.shape[0], -1)])
            warm_value = self.plan_value(warm, slot)
            better = warm_value > value[have]
            rows = torch.tensor(have)[better]
            plan[rows], value[rows] = warm[better], warm_value[better]
        return plan, value

    def plan_value(self, plan: torch.Tensor, slot: int) -> torch.Tensor:
        slots = slot + 1 + torch.arange(plan.shape[1])
        return self.utility(plan, slots.unsqueeze(0)).sum(-1)  # [B]

    def coordinate_ascent(self, waypoint: torch.Tensor, slot: int, h: int) -> torch.Tensor:
        plan, value = self.initial_plan(waypoint, slot, h)
        for _ in range(self.cfg.max_rounds):
            improved = torch.zeros(waypoint.shape[0], dtype=torch.bool)
            # Gauss-Seidel over UAVs: each best-responds to the others' latest paths (a
            # joint DP is M^N states; one UAV's is M)
            for agent in range(waypoint.shape[1]):
                path, new_value = self.best_path(waypoint, plan, agent, slot)
                better = new_value > value + 1e-6 * value.abs().clamp_min(1.0)
                plan[better, :, agent] = path[better]
                value = torch.where(better, new_value, value)
                improved |= better
            if not bool(improved.any()):
                break
        return plan

    def best_path(self, waypoint: torch.Tensor, plan: torch.Tensor, agent: int, slot: int) -> tuple[torch.Tensor, torch.Tensor]:
        """UAV ``agent``'s best H-slot path ``[B, H]`` from its waypoint against the others'
        paths in ``plan`` ``[B, H, N]``, and the plan's value with it ``[B]`` (Viterbi)."""
        b, h, n = plan.shape
        m = self.graph.num_waypoints
        if h == 1:  # one slot: only the UAV's D moves can be its next waypoint, so only they are scored
            return self.best_move(waypoint, plan, agent, slot)
        trial = plan.unsqueeze(2).expand(b, h, m, n).clone()
        trial[..., agent] = torch.arange(m)
        slots = (slot + 1 + torch.arange(h)).view(1, h, 1)
        u = self.utility(trial, slots)  # [B, H, M]: U with this UAV at m in slot t+1+h
        nb, mask = self.graph.neighbours, self.graph.mask  # [M, D]
        value = u[:, -1]  # best value from slot t+h on, per waypoint there
        step = []
        for i in range(h - 2, -1, -1):  # backward over the plan's slots
            best, arg = value[:, nb].masked_fill(~mask, float("-inf")).max(-1)  # [B, M]
            step.append(nb[torch.arange(m).unsqueeze(0), arg])  # [B, M]: the next waypoint from each m
            value = u[:, i] + best
        step.reverse()
        rows = torch.arange(b)
        here = waypoint[:, agent]
        first = value[rows.unsqueeze(1), nb[here]].masked_fill(~mask[here], float("-inf"))  # [B, D]
        total, pick = first.max(-1)
        path = [nb[here, pick]]
        for nxt in step:
            path.append(nxt[rows, path[-1]])
        return torch.stack(path, 1), total

    def best_move(self, waypoint: torch.Tensor, plan: torch.Tensor, agent: int, slot: int) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`best_path` for a one-slot plan ``[B, 1, N]``: U of the D legal moves of UAV
        ``agent`` instead of all M waypoints (the same result, M / D times fewer deployments;
        ties go to the first move in the neighbour table, as the M-wide search breaks them)."""
        here = waypoint[:, agent]
        nb, mask = self.graph.neighbours[here], self.graph.mask[here]  # [B, D]
        trial = plan[:, 0].unsqueeze(1).expand(-1, nb.shape[1], -1).clone()  # [B, D, N]
        trial[..., agent] = nb
        u = self.utility(trial, slot + 1).masked_fill(~mask, float("-inf"))  # [B, D]
        best, pick = u.max(-1)
        return nb.gather(1, pick.unsqueeze(1)), best

    def summary(self) -> dict:
        return {"horizon": self.cfg.horizon, "init": self.cfg.init, "forecast": self.cfg.forecast, "plans_cached": len(self.warm)}


class ForecastUtility(SlotUtility):
    """U(D, t) against forecast users ``[F, K, 2]`` made at slot ``made_at``: slot
    made_at + 1 + i uses forecast i (the last one beyond F), so a causal planner's
    utility holds only what it has seen. Shares the truth's channel, weights and waypoints."""

    def __init__(self, truth: SlotUtility, users: torch.Tensor, made_at: int):
        self.scenario, self.channel, self.weights = truth.scenario, truth.channel, truth.weights
        self.city = truth.city  # the planner's channel model: forecasts are planned on it too
        self.table = CandidateGainTable(truth.table.candidates, users, truth.scenario.cfg.altitude_m, truth.channel, self.city)
        self.horizon, self.num_uavs = truth.horizon, truth.num_uavs
        self.made_at = made_at
        self.searches: dict = {}

    @classmethod
    def moved(cls, forecast: ForecastUtility, made_at: int) -> ForecastUtility:
        """The same forecast users and table (and its searches), read from slot ``made_at``."""
        out = object.__new__(cls)
        out.__dict__.update(forecast.__dict__, made_at=made_at)
        return out

    def snapshot(self, slot):
        last = self.table.num_snapshots - 1
        if isinstance(slot, int):
            return min(max(slot - self.made_at - 1, 0), last)
        return (torch.as_tensor(slot) - self.made_at - 1).clamp(0, last)
