"""Evaluate fixed deployments on a scenario: the yardstick every scheme shares."""

from __future__ import annotations

import torch

from rl_uav.errors import ConfigError
from rl_uav.physics import ChannelConfig, Scenario, rayleigh_fading, tier_weights, uplink_metrics, uplink_rates
from rl_uav.physics.metrics import mean_over


def check_positions(positions, scenario: Scenario, field: str = "positions") -> torch.Tensor:
    """Validate a user-given deployment: num_uavs rows of [x, y] inside the area."""
    cfg = scenario.cfg
    try:
        xy = torch.as_tensor(positions, dtype=torch.float32)
    except (TypeError, ValueError):
        raise ConfigError(field, "must be a list of [x, y] pairs in metres", positions) from None
    if xy.dim() != 2 or xy.shape[-1] != 2 or xy.shape[0] != cfg.num_uavs:
        raise ConfigError(field, f"must hold scenario.num_uavs={cfg.num_uavs} pairs [x, y]", positions)
    if not torch.isfinite(xy).all() or (xy < 0).any() or (xy > cfg.area_m).any():
        raise ConfigError(field, f"coordinates must be in [0, {cfg.area_m:g}] m", positions)
    return xy


def evaluate_deployment(
    xy: torch.Tensor, scenario: Scenario, channel: ChannelConfig, fading_draws: int, seed: int
) -> dict[str, torch.Tensor]:
    """Metrics of UAVs held at ``xy`` ``[N, 2]``, averaged over user snapshots and fading draws.

    With ``channel.fading == "none"`` the mean channel is evaluated once.
    """
    users = scenario.users  # [S, K, 2]
    draws = 1 if channel.fading == "none" else fading_draws
    uav = xy.expand(draws, users.shape[0], *xy.shape)  # [D, S, N, 2]
    fading = None
    if channel.fading != "none":
        g = torch.Generator().manual_seed(int(seed))
        fading = rayleigh_fading((draws, users.shape[0], xy.shape[0], users.shape[1]), g)
    up = uplink_rates(uav, users, scenario.cfg.altitude_m, channel, fading)
    m = uplink_metrics(up.rate_bps, up.outage, scenario.priority, tier_weights(scenario.priority, channel))
    return mean_over(m, (0, 1))
