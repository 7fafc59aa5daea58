"""Uplink air-to-ground channel of the RA-QAGC paper (Section II).

Pure physics: torch only, no RL. Every function works on a leading batch of
deployments. Internally links are laid out ``[..., N, K]`` (UAV before user) so the
reductions over users run along the contiguous axis; per-user outputs are ``[..., K]``.

Two ways in:
* :func:`path_loss_db` from free UAV positions ``[..., N, 2]`` and users ``[..., K, 2]``;
* :class:`CandidateGainTable`, which precomputes the mean gain from a fixed set of
  candidate points to every user once and then evaluates index deployments
  ``[..., N]`` by a gather (stage 1, the exhaustive search and the environment).
Both end in :func:`uplink_from_gains`, the single implementation of association,
power control, interference, SINR and rates.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import NamedTuple

import torch

from rl_uav.errors import ConfigError, check_choice, check_finite_fields, check_range
from rl_uav.physics.city import City, CityConfig, city_for
from rl_uav.simd import pow_by_blocks

SPEED_OF_LIGHT = 299_792_458.0
INTERFERENCE = ("inter_cell", "co_channel", "all")
#: where a link's LoS state comes from: the sigmoid's probability (the paper) or an explicit city
LOS_MODELS = ("sigmoid", "city")

# Al-Hourani et al. (2014) sigmoid parameters (a, b) of the LoS probability.
LOS_PRESETS: dict[str, tuple[float, float]] = {
    "suburban": (4.88, 0.43),
    "urban": (9.61, 0.16),
    "dense_urban": (12.08, 0.11),
    "highrise": (27.23, 0.08),
}


@dataclass
class ChannelConfig:
    """Channel and utility parameters (paper Table 1; the defaults where it is silent: docs/concepts/model.md, Interpretations)."""

    carrier_ghz: float = 2.0
    bandwidth_mhz: float = 20.0
    path_loss_exponent: float = 2.5
    los: str = "urban"  # a LOS_PRESETS key, or "custom" with los_a / los_b
    los_a: float | None = None  # overrides the preset's a when set
    los_b: float | None = None  # overrides the preset's b when set
    chi_los_db: float = 0.0
    chi_nlos_db: float = 20.0
    p_max_dbm: float = 20.0
    p0_dbm: float = -90.0
    alpha_ol: float = 0.9
    n_rb: int = 100
    noise_dbm: float = -90.0
    sinr_th_db: float = -15.0
    fading: str = "rayleigh"  # rayleigh | none (mean channel)
    association: str = "average"  # average (large-scale gain) | instantaneous (faded)
    interference: str = "inter_cell"  # inter_cell | co_channel | all (the paper's literal sum)
    w_pr: float = 4.0
    w_nr: float = 1.0
    # sigmoid: the mean over LoS and NLoS weighted by P_LoS (the paper); city: each link is
    # LoS or NLoS as an explicit city drawn per scenario seed says (rl_uav.physics.city)
    los_model: str = "sigmoid"
    city: CityConfig = field(default_factory=CityConfig)

    def validate(self, prefix: str = "channel") -> ChannelConfig:
        check_finite_fields(self, prefix)
        check_range(f"{prefix}.carrier_ghz", self.carrier_ghz, 0, 300, lo_open=True)
        check_range(f"{prefix}.bandwidth_mhz", self.bandwidth_mhz, 0, None, lo_open=True)
        check_range(f"{prefix}.path_loss_exponent", self.path_loss_exponent, 1.5, 6)
        check_choice(f"{prefix}.los", self.los, [*LOS_PRESETS, "custom"])
        if self.los == "custom" and (self.los_a is None or self.los_b is None):
            raise ConfigError(f"{prefix}.los", "is custom, so los_a and los_b must both be set")
        if self.los_a is not None:
            check_range(f"{prefix}.los_a", self.los_a, 0, None, lo_open=True)
        if self.los_b is not None:
            check_range(f"{prefix}.los_b", self.los_b, 0, None, lo_open=True)
        check_range(f"{prefix}.chi_los_db", self.chi_los_db, 0, 100)
        check_range(f"{prefix}.chi_nlos_db", self.chi_nlos_db, 0, 100)
        check_range(f"{prefix}.p_max_dbm", self.p_max_dbm, -50, 50)
        check_range(f"{prefix}.p0_dbm", self.p0_dbm, -150, 0)
        check_range(f"{prefix}.alpha_ol", self.alpha_ol, 0, 1)
        check_range(f"{prefix}.n_rb", self.n_rb, 1, 10_000)
        check_range(f"{prefix}.noise_dbm", self.noise_dbm, -200, 0)
        check_range(f"{prefix}.sinr_th_db", self.sinr_th_db, -100, 100)
        check_choice(f"{prefix}.fading", self.fading, ["rayleigh", "none"])
        check_choice(f"{prefix}.association", self.association, ["average", "instantaneous"])
        check_choice(f"{prefix}.interference", self.interference, INTERFERENCE)
        check_range(f"{prefix}.w_pr", self.w_pr, 0, None)
        check_range(f"{prefix}.w_nr", self.w_nr, 0, None)
        check_choice(f"{prefix}.los_model", self.los_model, LOS_MODELS)
        self.city.validate(f"{prefix}.city", self.los, used=self.los_model == "city")
        return self

    def graph_key(self) -> dict:
        """The fields a stage-1 graph depends on: without the city unless the condensers know it
        (a graph built on the sigmoid is the same graph in every city), so the sigmoid's graphs
        keep their cache keys."""
        out = asdict(self)
        if self.los_model == "sigmoid" or self.city.condensers == "textbook":
            out.pop("los_model")
            out.pop("city")
        return out

    @property
    def los_ab(self) -> tuple[float, float]:
        a, b = LOS_PRESETS.get(self.los, (math.nan, math.nan))
        return (self.los_a if self.los_a is not None else a, self.los_b if self.los_b is not None else b)


def dbm_to_watt(dbm):
    return 10.0 ** ((dbm - 30.0) / 10.0)


def free_space_k0_db(carrier_hz: float) -> float:
    """K0 = 20 log10(4 pi f_c / c): free-space loss at 1 m."""
    return 20.0 * math.log10(4.0 * math.pi * carrier_hz / SPEED_OF_LIGHT)


def los_probability(elevation_deg: torch.Tensor, a: float, b: float) -> torch.Tensor:
    """Al-Hourani sigmoid P_LoS = 1 / (1 + a exp(-b (theta - a))), theta in degrees."""
    return 1.0 / (1.0 + a * torch.exp(-b * (elevation_deg - a)))


def horizontal_sq_distance(uav_xy: torch.Tensor, users_xy: torch.Tensor) -> torch.Tensor:
    """Squared horizontal UAV-user distances ``[..., N, K]``.

    ``uav_xy`` ``[..., N, 2]``; ``users_xy`` ``[K, 2]`` or ``[..., K, 2]`` (broadcast).
    Per coordinate, so no ``[..., N, K, 2]`` intermediate is built.
    """
    dx = uav_xy[..., :, 0:1] - users_xy[..., None, :, 0]
    dy = uav_xy[..., :, 1:2] - users_xy[..., None, :, 1]
    return dx * dx + dy * dy


def path_loss_db(uav_xy: torch.Tensor, users_xy: torch.Tensor, altitude_m: float, cfg: ChannelConfig,
                 city: City | None = None) -> torch.Tensor:
    """Effective large-scale path loss L_eff [dB], shape ``[..., N, K]``: the sigmoid's mean,
    or, with a ``city``, each link's own (its LoS state and shadowing)."""
    if city is None:
        return path_loss_from_sq_distance(horizontal_sq_distance(uav_xy, users_xy), altitude_m, cfg)
    return city_path_loss_db(uav_xy, users_xy, altitude_m, cfg, city)


def city_path_loss_db(uav_xy: torch.Tensor, users_xy: torch.Tensor, altitude_m: float, cfg: ChannelConfig, city: City) -> torch.Tensor:
    """L = K0 + 10 alpha log10(d) + (chi_LoS if the link clears every building else chi_NLoS)
    + shadowing, ``[..., N, K]``; d as in the sigmoid model (ground users, SPEC 2)."""
    d_sq = horizontal_sq_distance(uav_xy, users_xy) + altitude_m**2
    shape = d_sq.shape
    if uav_xy.dim() == 2 or (uav_xy.dim() == 3 and uav_xy.shape[0] == 1 and users_xy.dim() == 3):
        # one set of points (a candidate table) against every user snapshot: cached in the city
        los = city.los(uav_xy.reshape(-1, 2), users_xy, altitude_m).view(shape)
    else:  # free positions of a batch of deployments
        los = city.los_links(uav_xy, users_xy, altitude_m)
    k0 = free_space_k0_db(cfg.carrier_ghz * 1e9)
    excess = torch.where(los, cfg.chi_los_db, cfg.chi_nlos_db)
    return k0 + 5.0 * cfg.path_loss_exponent * torch.log10(d_sq) + excess + city.shadowing_db(uav_xy, users_xy)


def city_of(cfg: ChannelConfig, scenario) -> City | None:
    """The city of ``scenario`` under ``cfg`` (None with the sigmoid), drawn once and kept."""
    if cfg.los_model != "city":
        return None
    return city_for(cfg.city, cfg.los, scenario.cfg.area_m, scenario.cfg.seed)


def path_loss_from_sq_distance(horizontal_sq_m2: torch.Tensor, altitude_m: float, cfg: ChannelConfig) -> torch.Tensor:
    """L_eff = K0 + 10 alpha log10(d) + chi_LoS P_LoS + chi_NLoS (1 - P_LoS)."""
    d_sq = horizontal_sq_m2 + altitude_m**2
    elevation_deg = torch.rad2deg(torch.asin(altitude_m * torch.rsqrt(d_sq)))
    a, b = cfg.los_ab
    p_los = los_probability(elevation_deg, a, b)
    k0 = free_space_k0_db(cfg.carrier_ghz * 1e9)
    # 10 alpha log10(d) = 5 alpha log10(d^2): no square root needed
    return (
        (k0 + cfg.chi_nlos_db)
        + 5.0 * cfg.path_loss_exponent * torch.log10(d_sq)
        + (cfg.chi_los_db - cfg.chi_nlos_db) * p_los
    )


def rayleigh_fading(shape, generator: torch.Generator | None, dtype=torch.float32, device=None) -> torch.Tensor:
    """|f|^2 ~ Exp(1), drawn from the caller's generator (reproducible)."""
    u = torch.rand(shape, generator=generator, dtype=dtype, device=device)
    # -log(1-u) keeps u=0 finite; u < 1 always, so the result is finite and >= 0
    # (in place: the draw is B x N x K floats a slot, and two copies of it cost as much as the draw)
    return u.neg_().log1p_().neg_()


class Uplink(NamedTuple):
    """Per-user uplink state of a batch of deployments; all ``[..., K]``."""

    rate_bps: torch.Tensor  # equal-share Shannon rate, 0 in outage
    sinr: torch.Tensor  # linear
    interference_w: torch.Tensor  # interference at the serving UAV [W]
    serving: torch.Tensor  # index of the serving UAV (long)
    outage: torch.Tensor  # bool: sinr < gamma_th
    tx_power_w: torch.Tensor


def first_argmax(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(max, index of the first max) along the UAV axis -2 of ``[..., N, K]``.

    ``torch.argmax`` over a non-innermost axis is ~20x slower than ``amax`` on CPU;
    ranking the maxima keeps argmax's tie rule (lowest index, e.g. for co-located
    UAVs) at the cost of a few cheap passes. ``x`` is finite (gains are).

    The maxima are found by arithmetic, not by ``x == top``: on CPU a comparison that
    writes bools costs about as much as the four float passes together. For finite
    floats x - top is 0 exactly when x == top, and negative otherwise, so
    sign(x - top) + 1 is 1 at the maxima and 0 elsewhere.
    """
    n = x.shape[-2]
    top = x.amax(-2, keepdim=True)
    rank = torch.arange(n, 0, -1, dtype=x.dtype, device=x.device).unsqueeze(-1)  # n .. 1
    first = n - (x - top).sign_().add_(1.0).mul_(rank).amax(-2)  # the highest rank among the maxima
    return top.squeeze(-2), first.long()


def uplink_from_gains(
    mean_gain: torch.Tensor,
    cfg: ChannelConfig,
    fading: torch.Tensor | None = None,
    blocks: int = 1,
) -> Uplink:
    """Association, power control, interference, SINR and rates from link gains.

    ``mean_gain`` is the linear large-scale gain 10^(-L_eff/10), ``[..., N, K]``;
    ``fading`` (same shape, or None for the mean channel) multiplies it.
    Only three passes touch the ``[..., N, K]`` links (association, the fading
    product and the received-power sum per UAV); the rest is per user or per UAV.
    ``blocks``: the leading dimension is that many independent blocks (a batch of runs),
    each block's results the bits it gets alone (:mod:`rl_uav.simd`).
    """
    gain = mean_gain if fading is None else mean_gain * fading
    n = mean_gain.shape[-2]
    # A user's own power is the same towards every UAV, so the argmax of received
    # power is the argmax of gain: association does not depend on power control.
    if cfg.association == "instantaneous":
        serving_gain, serving = first_argmax(gain)
        serving_mean_gain = _pick(mean_gain, serving)
    else:
        serving_mean_gain, serving = first_argmax(mean_gain)
        serving_gain = serving_mean_gain if fading is None else _pick(gain, serving)

    # Open-loop fractional power control on the serving link's mean path loss,
    # P = min(P_max, P0 + alpha L + 10 log10 N_RB) [dBm], done in watts: one pow.
    p_open_w = dbm_to_watt(cfg.p0_dbm + 10.0 * math.log10(cfg.n_rb))
    tx_w = torch.clamp(p_open_w * pow_by_blocks(serving_mean_gain, -cfg.alpha_ol, blocks), max=dbm_to_watt(cfg.p_max_dbm))  # [..., K]

    signal = serving_gain * tx_w  # [..., K]
    zeros = signal.new_zeros(*signal.shape[:-1], n)
    users_per_uav = zeros.scatter_add(-1, serving, torch.ones_like(signal))  # [..., N]
    if cfg.interference in ("inter_cell", "all"):  # (co_channel never needs the total: not computed there)
        total_at_uav = torch.matmul(gain, tx_w.unsqueeze(-1)).squeeze(-1)  # [..., N]
    if cfg.interference == "inter_cell":
        # users of the same UAV share its band orthogonally: only other cells interfere
        in_cell = zeros.scatter_add(-1, serving, signal)
        interference = (total_at_uav - in_cell).gather(-1, serving)
    elif cfg.interference == "co_channel":
        # a resource of cell n carries, on average, one co-scheduled user of every
        # other cell j: cell j contributes the mean power its users put into UAV n
        received = gain * tx_w.unsqueeze(-2)  # [..., N (receiving UAV), K]
        by_cell = received.new_zeros(*received.shape[:-1], n).scatter_add_(-1, serving.unsqueeze(-2).expand_as(received), received)
        mean_by_cell = by_cell / users_per_uav.clamp_min(1.0).unsqueeze(-2)  # [..., N, N (cell)]
        other_cells = mean_by_cell.sum(-1) - mean_by_cell.diagonal(dim1=-2, dim2=-1)  # [..., N]
        interference = other_cells.gather(-1, serving)
    else:  # "all": the paper's literal sum over every j != k
        interference = total_at_uav.gather(-1, serving) - signal
    interference = interference.clamp_min(0.0)  # round-off of the subtractions

    noise_w = dbm_to_watt(cfg.noise_dbm)
    sinr = signal / (noise_w + interference)
    share = cfg.bandwidth_mhz * 1e6 / users_per_uav.gather(-1, serving)  # >= 1 user: k itself
    outage = sinr < 10.0 ** (cfg.sinr_th_db / 10.0)
    rate = (share * torch.log2(1.0 + sinr)).masked_fill_(outage, 0.0)
    return Uplink(rate, sinr, interference, serving, outage, tx_w)


def _pick(links: torch.Tensor, serving: torch.Tensor) -> torch.Tensor:
    """``links[..., serving[k], k]``: each user's value on its serving link, ``[..., K]``."""
    return links.gather(-2, serving.unsqueeze(-2)).squeeze(-2)


def uplink_rates(
    uav_xy: torch.Tensor,
    users_xy: torch.Tensor,
    altitude_m: float,
    cfg: ChannelConfig,
    fading: torch.Tensor | None = None,
    city: City | None = None,
) -> Uplink:
    """Uplink of free UAV positions ``[..., N, 2]`` to users ``[K, 2]``.

    Co-located UAVs tie (the first serves) only when their gains are bitwise equal. Here each
    UAV's gains are computed where it sits in the tensor, and on some CPUs the vectorised
    pow differs by an ulp between lanes, so such a tie may break either way. Gains computed
    once per point and gathered (:class:`CandidateGainTable`, as the environment does) tie exactly."""
    loss = path_loss_db(uav_xy, users_xy, altitude_m, cfg, city)
    return uplink_from_gains(10.0 ** (-loss / 10.0), cfg, fading)


def tier_weights(priority: torch.Tensor, cfg: ChannelConfig, dtype=torch.float32) -> torch.Tensor:
    """w_pr for priority users, w_nr for the rest, ``[K]``."""
    return torch.where(priority, torch.tensor(cfg.w_pr, dtype=dtype), torch.tensor(cfg.w_nr, dtype=dtype))


def weighted_utility_mbps(rate_bps: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """T = w_pr sum_pri R + w_nr sum_nr R, in Mbps, ``[...]``."""
    return (rate_bps * weights).sum(-1) * 1e-6


class CandidateGainTable:
    """Mean gains from a fixed set of candidate points to every user, for fast lookup.

    ``candidates`` ``[C, 2]``; ``users`` ``[K, 2]`` or ``[S, K, 2]`` (S user snapshots,
    e.g. one mobility cycle). ``gain`` is ``[S, C, K]``. :meth:`uplink` evaluates
    deployments given as candidate indices ``[..., N]`` against snapshot ``s``.
    """

    def __init__(self, candidates: torch.Tensor, users: torch.Tensor, altitude_m: float, cfg: ChannelConfig,
                 city: City | None = None):
        """``city``: the links' true LoS states and shadowing (None: the sigmoid's mean)."""
        if users.dim() == 2:
            users = users.unsqueeze(0)
        self.cfg = cfg
        self.candidates = candidates
        self.loss_db = path_loss_db(candidates.unsqueeze(0), users, altitude_m, cfg, city)
        self.gain = 10.0 ** (-self.loss_db / 10.0)  # [S, C, K]

    def subset(self, ids: torch.Tensor) -> CandidateGainTable:
        """The table restricted to candidates ``ids`` (no recomputation)."""
        sub = object.__new__(CandidateGainTable)
        sub.cfg, sub.candidates = self.cfg, self.candidates[ids]
        sub.loss_db, sub.gain = self.loss_db[:, ids], self.gain[:, ids]
        return sub

    @property
    def num_snapshots(self) -> int:
        return self.gain.shape[0]

    def gains(self, idx: torch.Tensor, snapshot: int | torch.Tensor = 0) -> torch.Tensor:
        """Mean gains ``[..., N, K]`` of index deployments ``[..., N]``.

        ``snapshot`` is one int, or a long tensor broadcastable to ``idx.shape[:-1]``.
        """
        if isinstance(snapshot, int):
            # index_select on the flat ids is ~2x faster than advanced indexing
            return self.gain[snapshot].index_select(0, idx.reshape(-1)).view(*idx.shape, -1)
        return self.gain[snapshot.unsqueeze(-1), idx]

    def uplink(self, idx: torch.Tensor, snapshot: int | torch.Tensor = 0, fading: torch.Tensor | None = None) -> Uplink:
        return uplink_from_gains(self.gains(idx, snapshot), self.cfg, fading)
