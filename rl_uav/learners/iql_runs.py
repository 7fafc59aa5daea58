"""``IQLRuns``: R independent tabular IQL runs as one batch (one config, R learning seeds).

The Q-tables (and visit counts) carry a leading run dimension, ``Q[r, n, s, a]``, and
the epsilon schedule one value per run; run r acts on the env rows ``r * B ..
(r + 1) * B - 1`` (``rl_uav.envs.runs.RunsGraphEnv``). The arithmetic (greedy moves, the
Eq. 9 updates with their collision rule) is one batched computation over all runs:
the runs' cells of Q are disjoint, so an update of one run never reads or writes
another's. The random draws (exploration coins, random legal moves) are made run by
run from each run's own generator, in the shapes and order of ``IQL.policy``, so run r
is bit-identical to ``IQL(cfg, info, seed_r)`` trained alone; ``run_state_dict(r)`` is
the separate run's ``state_dict`` (its checkpoint), and ``run(r)`` the separate learner.

Runs of several scenarios (``rl_uav.envs.runs.StackedRunsEnv``) have graphs of their own
sizes: ``infos`` gives each run's. Then the tables are stored flat, run after run, each in
its separate run's ``[N, S_r, D_r]`` layout, and a run's cell is its separate run's index
plus the run's offset; the values of each run's moves are read padded to the largest D
(the padded moves are never legal, so never chosen and never a max).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from rl_uav.learners.base import EnvInfo, legal_draw, masked_greedy
from rl_uav.learners.iql import IQL, IQLConfig


class IQLRuns(IQL):
    stacks_by_moves = False  # (runs of several scenarios stack into one batch, whatever their graphs)

    def __init__(self, cfg: IQLConfig, info: EnvInfo | list[EnvInfo], seeds: list[int]):
        infos = list(info) if isinstance(info, (list, tuple)) else [info] * len(seeds)
        super().__init__(cfg, infos[0], int(seeds[0]))
        if len(infos) != len(seeds) or len({i.num_agents for i in infos}) > 1:
            raise ValueError("IQLRuns: one EnvInfo per run, all with the same number of agents")
        self.runs = len(seeds)
        self.generators = [torch.Generator().manual_seed(int(s)) for s in seeds]
        times = self.q.shape[1] // infos[0].num_waypoints
        self.shapes = [(i.num_agents, i.num_waypoints * times, i.max_degree) for i in infos]  # each run's own table
        sizes = torch.tensor([n * s * d for n, s, d in self.shapes])
        self.offsets = torch.cat([sizes.new_zeros(1), sizes.cumsum(0)[:-1]])
        self.q = torch.full((int(sizes.sum()),), float(cfg.q_init))  # flat: run after run
        self.visits = torch.zeros_like(self.q) if cfg.step_size == "visits" else None
        self.epsilon = torch.full((self.runs,), float(cfg.eps_start), dtype=torch.float64)
        self.waypoints_of_run = torch.tensor([i.num_waypoints for i in infos])
        self.states_of_run = torch.tensor([s for _, s, _ in self.shapes])
        self.degree_of_run = torch.tensor([d for _, _, d in self.shapes])
        self.max_degree = int(self.degree_of_run.max())

    def run_of_rows(self, rows: int) -> torch.Tensor:
        """The run of each of ``rows`` env rows (run-major), ``[rows, 1]``."""
        return self.rows_of(rows)["run"]

    def rows_of(self, rows: int) -> dict[str, torch.Tensor]:
        """Per row of a batch of ``rows`` (run-major), ``[rows, 1]``: its run, and its run's table
        offset, states, moves and waypoints; made once per batch size (the step's gathers read them)."""
        cache = self.__dict__.setdefault("_rows", {})
        if rows not in cache:
            run = torch.arange(self.runs).repeat_interleave(rows // self.runs).unsqueeze(-1)
            cache[rows] = {"run": run, "offset": self.offsets[run], "states": self.states_of_run[run],
                           "degree": self.degree_of_run[run], "waypoints": self.waypoints_of_run[run]}
        return cache[rows]

    def state_index(self, agents_td: TensorDictBase) -> torch.Tensor:
        """IQL's, with each row's own number of waypoints."""
        s = agents_td.get("waypoint")
        if self.cfg.state == "waypoint":
            return s
        m = self.rows_of(s.shape[0])["waypoints"]  # [R * B, 1]
        slot = agents_td.get("slot").squeeze(-1)
        if self.cfg.state == "waypoint_time":
            return slot * m + s
        return (slot * self.cfg.phases // self.info.horizon).clamp_max(self.cfg.phases - 1) * m + s

    def row_cells(self, s: torch.Tensor) -> torch.Tensor:
        """The flat index of move 0 of every agent's state ``s`` ``[R * B, N]``."""
        row = self.rows_of(s.shape[0])
        return row["offset"] + (self._agents * row["states"] + s) * row["degree"]

    def q_values(self, agents_td: TensorDictBase) -> torch.Tensor:
        base = self.row_cells(self.state_index(agents_td))
        # padded moves read a neighbouring cell (clamped into the table): never legal, so masked
        cells = (base.unsqueeze(-1) + torch.arange(self.max_degree)).clamp_max(self.q.numel() - 1)
        return self.q[cells]

    def policy(self, td: TensorDictBase, explore: bool) -> TensorDictBase:
        agents = td.get("agents")
        mask = agents.get("action_mask")  # [R * B, N, D]
        action = masked_greedy(self.q_values(agents), mask)
        if explore and float(self.epsilon.max()) > 0:
            # the draws, run by run from each run's generator, in IQL.policy's shapes and order
            # (its coins, then random_legal's Exp(1) draws), into one buffer: the rest is batched
            rows = mask.shape[0] // self.runs
            coins, q = torch.zeros(self.runs, rows, *action.shape[1:]), torch.ones(self.runs, rows, *mask.shape[1:])
            for r, (g, eps) in enumerate(zip(self.generators, self.epsilon.tolist())):
                if eps > 0:
                    coins[r].uniform_(generator=g)
                    d = self.shapes[r][2]  # the run's own moves: its draws are the separate run's
                    if d == q.shape[-1]:  # contiguous: drawn in place, as into the separate run's own tensor
                        q[r].exponential_(1, generator=g)
                    else:
                        q[r, ..., :d] = torch.empty(rows, *mask.shape[1:-1], d).exponential_(1, generator=g)
            # compared in float32, as IQL.policy compares its float32 coins with a Python float
            now = (coins < self.epsilon.to(coins.dtype).view(-1, 1, 1)).view(action.shape)  # eps 0: never (nothing drawn)
            if self.explorer is not None:
                now &= self._agents == self.explorer
            action = torch.where(now, legal_draw(mask.float(), q.view(mask.shape)), action)
        td.set(("agents", "action"), action)
        return td

    def set_progress(self, episodes_done: int) -> dict[str, list[float]]:
        """The runs advance in lockstep: the same ``episodes_done`` for every run."""
        epsilon = super(IQLRuns, self).set_progress(episodes_done)["epsilon"]  # IQL's schedule, a float
        self.epsilon = torch.full((self.runs,), epsilon, dtype=torch.float64)
        return {"epsilon": self.epsilon.tolist()}

    def update(self, rollout: TensorDictBase) -> dict[str, list[float]]:
        errors = torch.stack([self.td_update(rollout[:, t]) for t in range(rollout.shape[1])])  # [T, R * B * N]
        per_run = errors.view(errors.shape[0], self.runs, -1).transpose(0, 1)  # [R, T, B * N]
        # each run's mean exactly as IQL.update takes it: over its own [T * B * N] errors
        return {"td_error": [float(per_run[r].reshape(-1).abs().mean()) for r in range(self.runs)]}

    def cells(self, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        """Flat cells of the runs' tables, ``[R * B * N]`` run-major: a run's cells are its
        separate run's plus its offset, so the runs' cells are disjoint, and within a run the
        cells and their order (so the order of their sums in ``IQL.td_update``) are the separate run's."""
        base = self.row_cells(s)
        return (base + a).reshape(-1)

    def cells_per_run(self, cells: torch.Tensor) -> torch.Tensor:
        """Each run's touched cells: its cells are the separate run's plus its offset (sorted, so contiguous)."""
        return torch.bincount(torch.bucketize(cells, self.offsets, right=True) - 1, minlength=self.runs)

    # -- one run's view: what the separate run's checkpoint holds ---------------------
    def run_state_dict(self, r: int) -> dict[str, torch.Tensor]:
        state = {"rng": self.generators[r].get_state(), "q": self.run_table(self.q, r).clone(), "epsilon": self.epsilon[r].clone()}
        if self.visits is not None:
            state["visits"] = self.run_table(self.visits, r).clone()
        return state

    def run_table(self, flat: torch.Tensor, r: int) -> torch.Tensor:
        """Run r's ``[N, S_r, D_r]`` table: a view of the flat storage."""
        n, s, d = self.shapes[r]
        start = int(self.offsets[r])
        return flat[start:start + n * s * d].view(n, s, d)

    def load_run_state_dict(self, r: int, state: dict[str, torch.Tensor]) -> None:
        self.generators[r].set_state(state["rng"])
        self.run_table(self.q, r).copy_(state["q"])
        if self.visits is not None:
            self.run_table(self.visits, r).copy_(state["visits"])
        self.epsilon[r] = float(state["epsilon"])

    def state_dict(self) -> dict[str, torch.Tensor]:
        raise NotImplementedError("IQLRuns: checkpoint each run with run_state_dict(r)")

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        raise NotImplementedError("IQLRuns: restore each run with load_run_state_dict(r, state)")
