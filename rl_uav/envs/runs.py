"""``RunsGraphEnv``: R independent runs of one scenario as the rows of one ``GraphEnv``.

The batch is ``[R * B]``, run-major: rows ``r * B .. (r + 1) * B - 1`` are run r's B
parallel episodes. The scenario, channel and graph are shared (the runs differ in their
learning seed only), so the physics of a slot is one batched computation; what is random
is drawn run by run, each from its own ``torch.Generator`` seeded as the separate run's
env is (``GraphEnv(..., seed=seed_r)``), in the same shapes and the same order. Run r's
rows therefore see exactly the start waypoints and fading draws that the separate run
sees: the batched run is bit-identical to the R runs made one by one.

Exactness of the physics. An elementwise op on a contiguous tensor runs SIMD code on
whole vectors and scalar code on the last ``numel mod width`` elements, and the two give
transcendental functions (log, pow) that differ in the last bit; a multi-threaded op
also splits the tensor at chunk boundaries, each with a tail of its own. A run's slot
computed as rows of a bigger tensor is therefore bit-identical to the separate run's
only when no run's block has such a tail: each run's B x K (and so B x N x K) elements a
multiple of ``SIMD_BLOCK``, with one thread. Then the slot's physics is one batched
computation; otherwise it is computed run by run (``slot_metrics``), exact by
construction, and only the rest of the step (observations, masks, policy, learning,
the collector) is batched.
"""

from __future__ import annotations

import torch

from rl_uav.condensation import WaypointGraph
from rl_uav.envs.graph_env import GraphEnv
from rl_uav.physics import ChannelConfig, Scenario, rayleigh_fading

#: floats that torch's vectorised elementwise loop takes per step (two vectors) on this CPU:
#: a block of a multiple of this many elements is computed by vector code alone (unknown: 64)
SIMD_BLOCK = {"AVX512": 32, "AVX2": 16}.get(torch.backends.cpu.get_cpu_capability(), 64)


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
        return torch.get_num_threads() == 1 and (self.runs_batch * self.scenario.num_users) % SIMD_BLOCK == 0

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
