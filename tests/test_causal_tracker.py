"""The causal trackers (``algo.forecast=hold|velocity``) never read a slot beyond the current one."""

import itertools

import pytest
import torch

from rl_uav.condensation.graph import build_graph
from rl_uav.experiment.training import Task
from rl_uav.physics import ChannelConfig, Scenario, ScenarioConfig
from rl_uav.planners import Tracker, TrackerConfig

CH = ChannelConfig(fading="none")
HORIZON, SEEN = 8, 3  # the plans of slots 0..SEEN may read the users of slots 0..SEEN only


def drifting_task(future_corner) -> Task:
    """A 3 x 3 lattice of waypoints (hop 150 m); 12 users drifting east in slots 0..SEEN, then
    (slots SEEN+1..) gathered at ``future_corner``: two tasks that differ in the future only."""
    cfg = ScenarioConfig(num_uavs=2, num_users=12, horizon=HORIZON, priority_ratio=0.25)
    g = torch.Generator().manual_seed(3)
    spread = torch.randn(12, 2, generator=g) * 50
    seen = [(torch.tensor([200.0 + 60 * t, 500.0]) + spread) for t in range(SEEN + 1)]
    future = [(torch.tensor(future_corner) + spread) for _ in range(SEEN + 1, HORIZON)]
    users = torch.stack(seen + future).clamp(0, 1000)  # [T, K, 2]
    priority = torch.zeros(12, dtype=torch.bool)
    priority[:3] = True
    points = torch.tensor([[x, y] for x in (380.0, 500.0, 620.0) for y in (380.0, 500.0, 620.0)])
    return Task(Scenario(cfg, users, priority), CH, build_graph(points, cfg.hop_m, points))


def moves(task: Task, forecast: str) -> list:
    """The tracker's moves from every joint state in slots 0..SEEN."""
    tracker = Tracker(TrackerConfig(horizon=4, forecast=forecast), task, 0)
    states = torch.tensor(list(itertools.product(range(task.graph.num_waypoints), repeat=2)))
    return [tracker.next_waypoints(states, slot).tolist() for slot in range(SEEN + 1)]


@pytest.mark.parametrize("forecast", ["hold", "velocity"])
def test_changing_the_future_users_leaves_the_causal_trackers_moves_unchanged(forecast):
    north_west, south_east = drifting_task([150.0, 850.0]), drifting_task([850.0, 150.0])
    assert not torch.equal(north_west.scenario.users, south_east.scenario.users)
    assert moves(north_west, forecast) == moves(south_east, forecast)


def test_the_clairvoyant_tracker_reads_the_future_so_the_check_can_fail():
    north_west, south_east = drifting_task([150.0, 850.0]), drifting_task([850.0, 150.0])
    assert moves(north_west, "clairvoyant") != moves(south_east, "clairvoyant")


def test_the_velocity_forecast_differs_from_hold_on_moving_users():
    task = drifting_task([850.0, 150.0])
    assert moves(task, "velocity") != moves(task, "hold")


def test_a_wrong_forecast_is_refused_naming_the_field():
    from rl_uav.errors import ConfigError

    with pytest.raises(ConfigError, match="algo.forecast"):
        TrackerConfig(forecast="psychic").validate()
