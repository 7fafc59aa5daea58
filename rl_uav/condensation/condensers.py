"""Every way rl_uav turns the continuous area into a waypoint graph.

A condenser is ``fn(ctx) -> WaypointGraph``, registered in ``CONDENSERS`` under the
name that ``graph=<name>`` selects. The shared context draws the N0 candidate pool
from ``graph.seed`` and builds its gain table and pre-screen once.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import cached_property

import numpy as np
import torch

from rl_uav.condensation.annealing import anneal
from rl_uav.condensation.energy import DeploymentEnergy
from rl_uav.condensation.exhaustive import best_subset, exhaustive_best
from rl_uav.condensation.graph import WaypointGraph, build_graph
from rl_uav.condensation.prescreen import nominate, prescreen, single_uav_uplink
from rl_uav.errors import ConfigError, check_choice, check_finite_fields, check_range
from rl_uav.physics import CandidateGainTable, ChannelConfig, Scenario
from rl_uav.physics.channel import city_of

# Bump when any condenser's output for the same config changes: cached graphs made
# by older code are then not reused.
CONDENSER_VERSION = 3


@dataclass
class GraphConfig:
    """Stage-1 settings; defaults are the paper's Algorithm 1 (docs/concepts/model.md: Interpretations)."""

    name: str = "ra_qagc"
    n0: int = 1000
    n_cand: int = 200
    m: int = 100
    prescreen: str = "nominate"  # nominate | global
    lam: float = 0.5  # lambda, weight of the mean interference [dB] in J
    fading_samples: int = 0  # 0: J on the mean channel; F > 0: F common Rayleigh draws
    chains: int = 32
    n_swap: int = 2
    t0: float = 1.0
    rho: float = 0.9985
    i_max: int = 3000
    p_tunnel: float = 0.05
    grid_spacing_m: float | None = None  # grid condenser; default hop / 3 (~400 nodes on 1 km^2)
    compute_optimum: bool = True  # exhaustive optimum for the gap in summary.json
    exhaustive_chunk: int = 65536
    exhaustive_limit: int = 20_000_000  # the exhaustive optimum refuses larger searches (C(200,3) = 1.3e6)
    seed: int = 0  # candidate pool and annealing
    cache_dir: str | None = ".rl_uav_cache"  # reuse graphs made with the same config; null: never

    def validate(self, num_uavs: int, prefix: str = "graph") -> GraphConfig:
        check_finite_fields(self, prefix)
        check_choice(f"{prefix}.name", self.name, list(CONDENSERS))
        check_range(f"{prefix}.n0", self.n0, 1, 1_000_000)
        check_range(f"{prefix}.n_cand", self.n_cand, 1, self.n0)
        if self.n_cand > self.n0:
            raise ConfigError(f"{prefix}.n_cand", f"must be <= graph.n0={self.n0}", self.n_cand)
        if self.m > self.n_cand:
            raise ConfigError(f"{prefix}.m", f"must be <= graph.n_cand={self.n_cand}", self.m)
        check_range(f"{prefix}.m", self.m, 1, self.n_cand)
        if num_uavs > self.m:
            raise ConfigError("scenario.num_uavs", f"must be <= graph.m={self.m}", num_uavs)
        if num_uavs > self.n_cand:
            raise ConfigError("scenario.num_uavs", f"must be <= graph.n_cand={self.n_cand}", num_uavs)
        check_choice(f"{prefix}.prescreen", self.prescreen, ["nominate", "global"])
        check_range(f"{prefix}.lam", self.lam, 0, None)
        check_range(f"{prefix}.fading_samples", self.fading_samples, 0, 10_000)
        check_range(f"{prefix}.chains", self.chains, 1, 100_000)
        check_range(f"{prefix}.n_swap", self.n_swap, 1, num_uavs)
        check_range(f"{prefix}.t0", self.t0, 0, None, lo_open=True)
        check_range(f"{prefix}.rho", self.rho, 0, 1, lo_open=True)
        check_range(f"{prefix}.i_max", self.i_max, 0, 10_000_000)
        check_range(f"{prefix}.p_tunnel", self.p_tunnel, 0, 1)
        if self.grid_spacing_m is not None:
            check_range(f"{prefix}.grid_spacing_m", self.grid_spacing_m, 0, None, lo_open=True)
        check_range(f"{prefix}.exhaustive_chunk", self.exhaustive_chunk, 1, 10_000_000)
        check_range(f"{prefix}.exhaustive_limit", self.exhaustive_limit, 1, 10**15)
        check_range(f"{prefix}.seed", self.seed, 0, 2**63 - 1)
        return self


class CondenseContext:
    """What condensers share: the candidate pool, its gain table, the pre-screen, J."""

    def __init__(self, scenario: Scenario, channel: ChannelConfig, cfg: GraphConfig):
        self.scenario, self.channel, self.cfg = scenario, channel, cfg
        self.n = scenario.cfg.num_uavs
        self.hop = scenario.cfg.hop_m
        self.generator = torch.Generator().manual_seed(int(cfg.seed))
        area = scenario.cfg.area_m
        self.pool = torch.rand(cfg.n0, 2, generator=self.generator) * area
        self._optimum = None
        # in a city the graph is built on the statistical sigmoid unless channel.city.condensers=city
        known = channel.los_model == "city" and channel.city.condensers == "city"
        self.city = city_of(channel, scenario) if known else None

    @cached_property
    def table(self) -> CandidateGainTable:
        return CandidateGainTable(self.pool, self.scenario.users, self.scenario.cfg.altitude_m, self.channel, self.city)

    @cached_property
    def screened(self) -> torch.Tensor:
        """Pool ids of the N_cand pre-screened candidates, best first."""
        return prescreen(self.table, self.scenario.priority, self.channel, self.cfg.n_cand, self.cfg.prescreen)

    @cached_property
    def screened_table(self) -> CandidateGainTable:
        return self.table.subset(self.screened)

    def energy_on(self, table: CandidateGainTable) -> DeploymentEnergy:
        # a fresh generator: the fading samples of J are the same for every table
        g = torch.Generator().manual_seed(int(self.cfg.seed) + 1)
        return DeploymentEnergy(table, self.scenario.priority, self.channel, self.cfg.lam, self.cfg.fading_samples, g)

    @cached_property
    def screened_energy(self) -> DeploymentEnergy:
        return self.energy_on(self.screened_table)

    def energy_of_positions(self, xy: torch.Tensor) -> float:
        """J of UAVs at free positions ``[N, 2]``."""
        t = CandidateGainTable(xy, self.scenario.users, self.scenario.cfg.altitude_m, self.channel, self.city)
        return float(self.energy_on(t)(torch.arange(xy.shape[0]).unsqueeze(0)))

    def optimum(self) -> tuple[torch.Tensor, float, int]:
        """Exhaustive best over all C(N_cand, N) deployments of the pre-screened candidates."""
        if self._optimum is None:  # computed once per graph (graph=optimal and the summary share it)
            hint = "use another graph" if self.cfg.name == "optimal" else "set graph.compute_optimum=false"
            self._optimum = exhaustive_best(self.screened_energy, self.cfg.n_cand, self.n, self.cfg.exhaustive_chunk,
                                            self.cfg.exhaustive_limit, hint)
        return self._optimum

    def graph(self, points, deployment=None, diagnostics=None, **meta) -> WaypointGraph:
        meta = {"condenser": self.cfg.name, **meta}
        return build_graph(points, self.hop, self.pool, deployment, diagnostics, meta)


def ra_qagc(ctx: CondenseContext) -> WaypointGraph:
    """Pre-screen, anneal, then extract M waypoints by the best energy they were part of."""
    cfg = ctx.cfg
    res = anneal(
        ctx.screened_energy, cfg.n_cand, ctx.n, ctx.generator, cfg.chains, cfg.n_swap, cfg.t0, cfg.rho, cfg.i_max, cfg.p_tunnel
    )
    # rank: lowest J of any visited configuration that held the candidate; never
    # visited ones (inf) keep their pre-screen order thanks to the stable sort
    rank = res.candidate_best_energy.argsort(stable=True)
    rest = rank[~torch.isin(rank, res.best_state)]
    ids = torch.cat([res.best_state, rest])[: cfg.m]
    diagnostics = {"energy_trace": res.energy_trace, "temperature_trace": res.temperature_trace, "chain_best_energy": res.chain_best_energy}
    return ctx.graph(
        ctx.screened_table.candidates[ids],
        torch.arange(ctx.n),
        diagnostics,
        energy=res.best_energy,
        accepted=res.accepted,
        uphill_accepted=res.uphill_accepted,
        tunnelled=res.tunnelled,
        final_temperature=res.final_temperature,
        iterations=cfg.i_max,
        chains=cfg.chains,
    )


def _nearest_distinct(points: np.ndarray, targets: np.ndarray) -> torch.Tensor:
    """For each target (in order) the nearest point not already taken."""
    taken: list[int] = []
    for t in targets:  # N targets: the fleet size, a handful
        d = np.linalg.norm(points - t, axis=1)
        d[taken] = np.inf
        taken.append(int(d.argmin()))
    return torch.tensor(taken)


def _kmeans(x: np.ndarray, k: int, seed: int, weight: np.ndarray | None = None) -> np.ndarray:
    # imported here: scikit-learn (and the SciPy it loads) is ~2 s of start-up that a run
    # whose graph comes from the cache, or that uses no K-means, never needs
    from sklearn.cluster import KMeans

    return KMeans(n_clusters=k, n_init=4, random_state=seed).fit(x, sample_weight=weight).cluster_centers_


def gc_kmeans(ctx: CondenseContext) -> WaypointGraph:
    """GC-K-means (channel-blind): M centroids of the pool weighted by users within one hop."""
    users = ctx.scenario.users.reshape(-1, 2)
    near = (torch.cdist(ctx.pool, users) <= ctx.hop).sum(1).double() / ctx.scenario.num_snapshots
    centroids = _kmeans(ctx.pool.double().numpy(), ctx.cfg.m, ctx.cfg.seed, (near + 1e-3).numpy())
    fleet = _kmeans(users.double().numpy(), ctx.n, ctx.cfg.seed)
    deployment = _nearest_distinct(centroids, fleet)
    return ctx.graph(torch.tensor(centroids, dtype=torch.float32), deployment)


def gc_snr(ctx: CondenseContext) -> WaypointGraph:
    """GC-SNRP (interference- and tier-blind), with RA-QAGC's pre-screen mechanics.

    Every user nominates its best-SNR candidates with one equal vote (the best SNR
    is the lowest loss: under open-loop power control the received SNR grows with
    the gain); the M most-nominated pool points are the waypoints. The deployment
    maximises the interference-free spectral efficiency sum_k log2(1 + max_n SNR_kn)
    over N of them, so the UAVs spread over the user groups.
    """
    snr = single_uav_uplink(ctx.table, ctx.channel).sinr  # [S, C, K]: one UAV, so SINR = SNR
    spectral = torch.log2(1.0 + snr)
    ids = nominate(ctx.table.loss_db.mean(0), torch.ones(ctx.scenario.num_users), ctx.cfg.m, spectral.mean(0).sum(-1))
    chosen = spectral[:, ids]  # [S, M, K]

    def neg_sum_spectral(dep: torch.Tensor) -> torch.Tensor:  # dep [B, N] -> [B]
        return -chosen[:, dep].amax(-2).sum(-1).mean(0)

    deployment = best_subset(neg_sum_spectral, ctx.cfg.m, ctx.n, ctx.cfg)
    return ctx.graph(ctx.pool[ids], deployment)


def grid(ctx: CondenseContext) -> WaypointGraph:
    """No condensation: a regular lattice of cell centres over the whole area."""
    area = ctx.scenario.cfg.area_m
    spacing = ctx.cfg.grid_spacing_m or ctx.hop / 3
    per_side = max(1, math.ceil(area / spacing))
    axis = (torch.arange(per_side) + 0.5) * (area / per_side)
    pts = torch.cartesian_prod(axis, axis)
    return ctx.graph(pts, None, spacing_m=area / per_side)


def random_static(ctx: CondenseContext) -> WaypointGraph:
    """Static: N uniform random positions."""
    xy = torch.rand(ctx.n, 2, generator=ctx.generator) * ctx.scenario.cfg.area_m
    return ctx.graph(xy, torch.arange(ctx.n), energy=ctx.energy_of_positions(xy))


def kmeans_static(ctx: CondenseContext) -> WaypointGraph:
    """Static: N K-means centroids of the user positions."""
    xy = torch.tensor(_kmeans(ctx.scenario.users.reshape(-1, 2).double().numpy(), ctx.n, ctx.cfg.seed), dtype=torch.float32)
    return ctx.graph(xy, torch.arange(ctx.n), energy=ctx.energy_of_positions(xy))


def optimal_static(ctx: CondenseContext) -> WaypointGraph:
    """Static: the exhaustive best of all C(N_cand, N) pre-screened deployments."""
    ids, j, count = ctx.optimum()
    return ctx.graph(ctx.screened_table.candidates[ids], torch.arange(ctx.n), energy=j, evaluated=count)


CONDENSERS = {
    "ra_qagc": ra_qagc,
    "kmeans": gc_kmeans,
    "snr": gc_snr,
    "grid": grid,
    "random": random_static,
    "kmeans_static": kmeans_static,
    "optimal": optimal_static,
}


def condense(scenario: Scenario, channel: ChannelConfig, cfg: GraphConfig) -> tuple[WaypointGraph, CondenseContext]:
    """Run the condenser ``cfg.name``; its graph carries the configs that made it."""
    cfg.validate(scenario.cfg.num_uavs)
    ctx = CondenseContext(scenario, channel, cfg)
    graph = CONDENSERS[cfg.name](ctx)
    graph.meta["config"] = {"scenario": asdict(scenario.cfg), "channel": asdict(channel), "graph": asdict(cfg)}
    if graph.deployment is not None and "energy" not in graph.meta:
        graph.meta["energy"] = ctx.energy_of_positions(graph.waypoints[graph.deployment])
    return graph, ctx
