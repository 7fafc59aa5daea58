"""Stage 1: the continuous area -> a small waypoint graph."""

from rl_uav.condensation.condensers import CONDENSERS, GraphConfig, condense
from rl_uav.condensation.graph import WaypointGraph

__all__ = ["CONDENSERS", "GraphConfig", "WaypointGraph", "condense"]
