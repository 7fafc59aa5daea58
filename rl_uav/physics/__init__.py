"""Pure physics: channel, scenarios and metrics. Imports no RL."""

from rl_uav.physics.channel import (
    CandidateGainTable,
    ChannelConfig,
    Uplink,
    path_loss_db,
    rayleigh_fading,
    tier_weights,
    uplink_from_gains,
    uplink_rates,
    weighted_utility_mbps,
)
from rl_uav.physics.metrics import METRIC_KEYS, uplink_metrics
from rl_uav.physics.scenario import Scenario, ScenarioConfig, draw_layouts, make_scenario

__all__ = [
    "METRIC_KEYS",
    "CandidateGainTable",
    "ChannelConfig",
    "Scenario",
    "ScenarioConfig",
    "Uplink",
    "make_scenario",
    "draw_layouts",
    "path_loss_db",
    "rayleigh_fading",
    "tier_weights",
    "uplink_from_gains",
    "uplink_metrics",
    "uplink_rates",
    "weighted_utility_mbps",
]
