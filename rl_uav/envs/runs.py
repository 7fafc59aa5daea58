"""``RunsGraphEnv``: R independent runs of one scenario as the rows of one ``GraphEnv``.

The batch is ``[R * B]``, run-major: rows ``r * B .. (r + 1) * B - 1`` are run r's B
parallel episodes. The scenario, channel and graph are shared (the runs differ in their
learning seed only), so the physics of a slot is one batched computation; what is random
is drawn run by run, each from its own ``torch.Generator`` seeded as the separate run's
env is (``GraphEnv(..., seed=seed_r)``), in the same shapes and the same order. Run r's
rows therefore see exactly the start waypoints and fading draws that the separate run
sees: the batched run is bit-identical to the R runs made one by one.

Exactness of the physics. Stacking runs changes no bit of elementwise arithmetic but one:
``pow`` of a tensor runs vector code on whole SIMD steps and scalar code on the last
``numel mod SIMD_BLOCK`` elements, and the two differ in the last bit. So the slot's ``pow``
is taken block by block as each run alone takes it (``rl_uav.simd``: every run's
whole steps together, every run's tail together by scalar code), and the slot's physics is
one batched computation whatever B x K is. That needs one thread (a multi-threaded op splits
a tensor at chunk boundaries of its own) and a known vector width; otherwise each run's slot
is computed on its own rows (``slot_metrics``), exact by construction, and only the rest of
the step (observations, masks, policy, learning, the collector) is batched.
"""

from __future__ import annotations

import torch

from rl_uav.condensation import WaypointGraph
from rl_uav.envs.graph_env import GraphEnv
from rl_uav.physics import ChannelConfig, Scenario, rayleigh_fading
from rl_uav.simd import exact_by_blocks


class RunsGraphEnv(GraphEnv):
    def __init__(self, graph: WaypointGraph, scenario: Scenario, channel: ChannelConfig, runs_batch: int, seeds: list[int], **options):
        """``runs_batch``: B, each run's parallel episodes; ``seeds``: one per run (R of them);
        ``options``: GraphEnv's (reward, reward_channel, fixed_start, user_features)."""
        if options.get("resample") or options.get("teacher") is not None:
            raise ValueError("RunsGraphEnv: resampled layouts and teachers draw per episode from the env's stream; run those jobs one by one")
        self.runs, self.runs_batch = len(seeds), int(runs_batch)
        super().__init__(graph, scenario, channel, self.runs * self.runs_batch, int(seeds[0]), **options)
        self.generators = [torch.Generator().manual_seed(int(s)) for s in seeds]
        self._drawing: int | None = None  # the run whose slot is being computed alone

    @property
    def batched_physics(self) -> bool:
        """Whether one batched slot computation is bit-identical to the runs' own (see above)."""
        return exact_by_blocks()

    @property
    def physics_blocks(self) -> int:
        """The independent blocks of the rows being computed: every run, or the one run alone."""
        return self.runs if getattr(self, "_drawing", None) is None else 1

    def slot_metrics(self, waypoint: torch.Tensor, slot: torch.Tensor) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
        if self.batched_physics or self.runs == 1:
            return super().slot_metrics(waypoint, slot)
        rows, parts = self.runs_batch, []
        try:
            for r in range(self.runs):
                self._drawing = r
                parts.append(super().slot_metrics(waypoint[r * rows:(r + 1) * rows], slot[r * rows:(r + 1) * rows]))
        finally:
            self._drawing = None
        return {k: torch.cat([m[k] for m, _ in parts]) for k in parts[0][0]}, torch.cat([reward for _, reward in parts])

    def per_run(self, shape: tuple[int, ...], draw) -> torch.Tensor:
        """``draw(shape_r, generator_r)`` for every run, concatenated along the rows."""
        rows = shape[0] // self.runs
        return torch.cat([draw((rows, *shape[1:]), g) for g in self.generators])

    def draw_fading(self, shape: torch.Size) -> torch.Tensor:
        if self._drawing is not None:  # one run's slot: its rows only
            return rayleigh_fading(shape, self.generators[self._drawing])
        return self.per_run(tuple(shape), rayleigh_fading)

    def start_waypoints(self, which: torch.Tensor) -> torch.Tensor:
        if self.fixed_start is not None:
            return super().start_waypoints(which)
        m = self.graph.num_waypoints
        counts = which.view(self.runs, self.runs_batch).sum(1).tolist()  # each run's episodes that reset
        u = torch.cat([torch.rand(int(c), m, generator=g) for c, g in zip(counts, self.generators)])
        return u.argsort(-1)[:, : self.num_agents]


class StackedRunsEnv(GraphEnv):
    """The runs of several scenarios (scenario seeds) as the rows of one env: ``parts``, one
    ``RunsGraphEnv`` per scenario, each holding its runs (their learning seeds) on its own graph.

    Rows are part-major, then run-major as in each part. What a step reads of the graph (the
    masks, the moves, the positions) is gathered from every row's own graph, padded to the
    largest (``M`` waypoints, ``D`` moves: padded moves are never legal, padded waypoints
    never reached); the links' gains, the start waypoints and the fading draws are each part's
    own (its users, its gain table, its generators), and so are the users' features of a
    learner that sees them (``user_observation``; the parts' graphs then have as many moves per
    waypoint). The physics of a slot is one computation over every part's rows, each row with
    its scenario's priorities and weights, where every run's block is aligned to the vector
    width (see the module's note); else each part computes its own. Every run therefore steps
    exactly as its separate job's env does."""

    def __init__(self, parts: list[RunsGraphEnv]):
        first = parts[0]
        for key in ("num_agents", "horizon", "runs_batch", "reward_mode", "reward_channel", "illegal_action"):
            if len({getattr(p, key) for p in parts}) > 1:
                raise ValueError(f"StackedRunsEnv: the parts differ in {key}; stack runs of one setting only")
        if len({p.scenario.num_users for p in parts}) > 1 or any(p.fixed_start is not None for p in parts):
            raise ValueError("StackedRunsEnv: the parts need the same number of users, and no fixed start")
        if len({p.user_features for p in parts}) > 1 or (first.user_features and len({p.graph.max_degree for p in parts}) > 1):
            raise ValueError("StackedRunsEnv: with user features, every part needs them and graphs of as many moves per waypoint")
        self.parts, self.runs_batch = list(parts), first.runs_batch
        self.runs = sum(p.runs for p in parts)
        super().__init__(first.graph, first.scenario, first.channel, self.runs * self.runs_batch, 0, reward=first.reward_mode,
                         reward_channel=first.reward_channel, illegal_action=first.illegal_action, user_features=first.user_features)
        m = max(p.graph.num_waypoints for p in parts)
        d = max(p.graph.max_degree for p in parts)
        self.declare_specs(self.runs * self.runs_batch, m, d, first.scenario.num_users)
        itself = torch.arange(m).unsqueeze(-1).expand(m, d)  # a padded move leads nowhere but its own waypoint
        mask, neighbours, position = torch.zeros(len(parts), m, d, dtype=torch.bool), itself.repeat(len(parts), 1, 1), torch.zeros(len(parts), m, 2)
        for g, p in enumerate(parts):
            mg, dg = p.graph.neighbours.shape
            mask[g, :mg, :dg], neighbours[g, :mg, :dg], position[g, :mg] = p.graph.mask, p.graph.neighbours, p.norm_xy
        # flat, one graph after another: a row's waypoint w is entry part * M + w (one index to gather)
        self.waypoint_tables = {"mask": mask.flatten(0, 1), "neighbours": neighbours.flatten(0, 1), "position": position.flatten(0, 1)}
        sizes = [p.runs * p.runs_batch for p in parts]
        self.part_of_row = torch.repeat_interleave(torch.arange(len(parts)), torch.tensor(sizes))  # [R * B]
        self.row_base = (self.part_of_row * m).unsqueeze(-1)  # [R * B, 1]
        self.part_rows = list(zip(torch.tensor([0, *sizes]).cumsum(0)[:-1].tolist(), torch.tensor(sizes).cumsum(0).tolist()))
        # each row's users' priorities and utility weights [R * B, K]: its scenario's
        self.row_priority = torch.cat([p.scenario.priority.expand(n, -1) for p, n in zip(parts, sizes)])
        self.row_weights = torch.cat([p.weights.expand(n, -1) for p, n in zip(parts, sizes)])
        self.physics_blocks = self.runs  # every run's slot its own bits, computed together

    @property
    def generators(self) -> list[torch.Generator]:
        """Every run's generator, in row order."""
        return [g for p in self.parts for g in p.generators]

    def at_waypoints(self, table: str, waypoint: torch.Tensor) -> torch.Tensor:
        return self.waypoint_tables[table][self.row_base + waypoint]

    def per_part(self, method: str, *rows: torch.Tensor):
        """``method`` of every part on its own rows of ``rows``, the outputs concatenated in row
        order (a tensor, or a tuple of tensors and ``{name: tensor}`` dicts, as the part returns)."""
        outs = [getattr(p, method)(*(x[a:b] for x in rows)) for p, (a, b) in zip(self.parts, self.part_rows)]

        def joined(pieces):
            if isinstance(pieces[0], dict):
                return {k: torch.cat([piece[k] for piece in pieces]) for k in pieces[0]}
            return torch.cat(pieces)

        return tuple(map(joined, zip(*outs))) if isinstance(outs[0], tuple) else joined(outs)

    def slot_metrics(self, waypoint: torch.Tensor, slot: torch.Tensor) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
        """One batched computation over every scenario's rows when each run's block is one of
        vector code alone (``RunsGraphEnv.batched_physics``, the same for every part: as many
        users and rows per run): each part's gains and fading draws, stacked, with each row's
        priorities and weights. Otherwise each part computes its own rows."""
        if not self.parts[0].batched_physics:
            return self.per_part("slot_metrics", waypoint, slot)
        gains = self.per_part("slot_gains", waypoint, slot)
        fading = None
        if self.channel.fading != "none":
            fading = torch.cat([p.draw_fading(torch.Size((b - a, *gains.shape[1:]))) for p, (a, b) in zip(self.parts, self.part_rows)])
        return self.metrics_of_links(gains, fading, self.row_priority, self.row_weights)

    def start_waypoints(self, which: torch.Tensor) -> torch.Tensor:
        return self.per_part("start_waypoints", which)

    def user_observation(self, wp: torch.Tensor, slot: torch.Tensor) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
        """Each part's users, gains and moves for its own rows (its graphs' moves per waypoint
        are as many: checked at construction)."""
        return self.per_part("user_observation", wp, slot)
