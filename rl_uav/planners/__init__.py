"""Yardsticks that need no learning: model-based planners that know the users.

They read the physics (the mean-channel utility of any deployment in any slot), which
learners never do, and run through the same ``+experiment=`` entry, greedy evaluation
and results.json as the learners, so every learner is judged beside them.
"""

from rl_uav.planners.base import Planner
from rl_uav.planners.oracle import Oracle, OracleConfig, without_hop_limit
from rl_uav.planners.random_moves import RandomMoves, RandomMovesConfig
from rl_uav.planners.static_best import StaticBest, StaticBestConfig
from rl_uav.planners.tracker import Tracker, TrackerConfig
from rl_uav.planners.utility import SlotUtility

PLANNERS: dict[str, type[Planner]] = {"static_best": StaticBest, "tracker": Tracker, "oracle": Oracle, "random_moves": RandomMoves}

__all__ = ["PLANNERS", "Oracle", "OracleConfig", "Planner", "RandomMoves", "RandomMovesConfig", "SlotUtility", "StaticBest", "StaticBestConfig", "Tracker", "TrackerConfig", "without_hop_limit"]
