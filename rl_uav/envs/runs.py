"""``RunsGraphEnv``: R independent runs of one scenario as the rows of one ``GraphEnv``.

The batch is ``[R * B]``, run-major: rows ``r * B .. (r + 1) * B - 1`` are run r's B
parallel episodes. The scenario, channel and graph are shared (the runs differ in their
learning seed only), so the physics of a slot is one batched computation; what is random
is drawn run by run, each from its own ``torch.Generator`` seeded as the separate run's
env is (``GraphEnv(..., seed=seed_r)``), in the same shapes and the same order. Run r's
rows therefore see exactly the start waypoints and fading draws that the separate run
sees: the batched run is bit-identical to the R runs made one by one.
"""

from __future__ import annotations

import torch

from rl_uav.condensation import WaypointGraph
from rl_uav.envs.graph_env import GraphEnv
from rl_uav.physics import ChannelConfig, Scenario, rayleigh_fading


class RunsGraphEnv(GraphEnv):
    def __init__(self, graph: WaypointGraph, scenario: Scenario, channel: ChannelConfig, runs_batch: int, seeds: list[int], **options):
        """``runs_batch``: B, each run's parallel episodes; ``seeds``: one per run (R of them);
        ``options``: GraphEnv's (reward, reward_channel, fixed_start, user_features)."""
        if options.get("resample") or options.get("teacher") is not None:
            raise ValueError("RunsGraphEnv: resampled layouts and teachers draw per episode from the env's stream; run those jobs one by one")
        self.runs, self.runs_batch = len(seeds), int(runs_batch)
        super().__init__(graph, scenario, channel, self.runs * self.runs_batch, int(seeds[0]), **options)
        self.generators = [torch.Generator().manual_seed(int(s)) for s in seeds]

    def per_run(self, shape: tuple[int, ...], draw) -> torch.Tensor:
        """``draw(shape_r, generator_r)`` for every run, concatenated along the rows."""
        rows = shape[0] // self.runs
        return torch.cat([draw((rows, *shape[1:]), g) for g in self.generators])

    def draw_fading(self, shape: torch.Size) -> torch.Tensor:
        return self.per_run(tuple(shape), rayleigh_fading)

    def start_waypoints(self, which: torch.Tensor) -> torch.Tensor:
        if self.fixed_start is not None:
            return super().start_waypoints(which)
        m = self.graph.num_waypoints
        counts = which.view(self.runs, self.runs_batch).sum(1).tolist()  # each run's episodes that reset
        u = torch.cat([torch.rand(int(c), m, generator=g) for c, g in zip(counts, self.generators)])
        return u.argsort(-1)[:, : self.num_agents]
