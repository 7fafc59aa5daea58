"""Explicit cities (rl_uav.physics.city): the segment-box LoS test, its statistics, the option,
and who reads the city (planners with the textbook model and the learners' features never do)."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
import torch

from rl_uav.condensation import GraphConfig, condense
from rl_uav.envs import GraphEnv
from rl_uav.errors import ConfigError
from rl_uav.experiment.training import Task
from rl_uav.physics import CandidateGainTable, ChannelConfig, ScenarioConfig, make_scenario
from rl_uav.physics.channel import LOS_PRESETS, city_of, los_probability
from rl_uav.physics.city import City, CityConfig, city_for, elevation_sample, grid_geometry
from rl_uav.planners import Oracle, OracleConfig, StaticBest, StaticBestConfig, Tracker, TrackerConfig

SPACING, WIDTH = 100.0, 20.0  # hand-built grid: building (i, j) covers [100 i, 100 i + 20] x [100 j, 100 j + 20]


def one_box(height: float, n: int = 4) -> City:
    """A grid of zero-height buildings but one, (1, 1) = [100, 120]^2, of ``height`` m."""
    heights = torch.zeros(1, n, n)
    heights[0, 1, 1] = height
    return City.from_layout(SPACING, WIDTH, torch.zeros(1, 2), heights, side_m=SPACING * n)


def blocked(city: City, user_xyz, uav_xyz) -> bool:
    return bool(city.blocked(torch.tensor([user_xyz], dtype=torch.float64), torch.tensor([uav_xyz], dtype=torch.float64))[0])


# -- hand-built cases ---------------------------------------------------------------

def test_a_link_through_the_box_is_nlos_and_one_over_or_beside_it_los():
    city = one_box(30.0)
    # from the street at x = 90 into the box at x = 100: the segment is 10.5 m up there (< 30 m)
    assert blocked(city, (90, 110, 1.5), (200, 110, 100))
    # the same link with the building 20 m tall passes over its roof: at x = 100 to 120 the segment is >= 26 m up
    assert blocked(city, (90, 110, 1.5), (130, 110, 100))
    assert not blocked(one_box(20.0), (90, 110, 1.5), (130, 110, 100))
    # beside the box (the row y = 110 +- 10 is left at y = 130): clear
    assert not blocked(city, (90, 130, 1.5), (200, 130, 100))
    # the same cases along y (the other dominant axis)
    assert blocked(city, (110, 90, 1.5), (110, 200, 100))
    assert not blocked(city, (130, 90, 1.5), (130, 200, 100))


@pytest.mark.parametrize("swap", [False, True])
def test_a_segment_clipping_the_corner_is_nlos_and_one_passing_it_los(swap):
    # the line y = x + c passes the box's top-left corner (100, 120) at c = 20: it clips the corner
    # for c < 20 and clears it for c > 20; the box is taller than the UAV, so only the plan view decides
    city = one_box(500.0)

    def link(c):
        u, v = (80.0, 80.0 + c), (140.0, 140.0 + c)  # a 45-degree run (|dx| = |dy|)
        if swap:
            u, v = u[::-1], v[::-1]
        return blocked(city, (*u, 1.5), (*v, 100.0))

    assert link(19.5)
    assert not link(20.5)
    # a steep run along y beside the box's left face x = 100: reaching x = 101.5 at y = 150, it
    # crosses the face at y = 105 (NLoS); stopping short of x = 100 it clears the box
    assert blocked(city, (99.5, 90.0, 1.5), (101.5, 150.0, 100.0))
    assert not blocked(city, (99.0, 90.0, 1.5), (99.9, 150.0, 100.0))


def test_a_uav_straight_above_the_user_is_los():
    city = one_box(500.0)
    assert not blocked(city, (60, 60, 1.5), (60, 60, 100))  # a street user
    # a user on the tall building's footprint: its own building does not block (outdoors, at its wall),
    # so straight up is clear, and so is every link not crossing another building
    assert not blocked(city, (110, 110, 1.5), (110, 110, 100))
    assert not blocked(city, (110, 110, 1.5), (300, 300, 100))
    # a street user whose link crosses that building is blocked
    assert blocked(city, (60, 60, 1.5), (300, 300, 100))


def brute_force_blocked(city: City, start: torch.Tensor, end: torch.Tensor) -> torch.Tensor:
    """Every segment against every building (city 0), by the plain slab test, with the same
    conventions (the start's own footprint is transparent; touching is clear)."""
    n = city.heights.shape[-1]
    i, j = torch.meshgrid(torch.arange(n), torch.arange(n), indexing="ij")
    lo = torch.stack([city.origin[0, 0] + i * city.spacing_m, city.origin[0, 1] + j * city.spacing_m], -1).reshape(-1, 2)
    hi = lo + city.width_m
    h = city.heights[0].reshape(-1)
    s, d = start[:, None, :2], (end - start)[:, None, :2]
    ta, tb = (lo - s) / d, (hi - s) / d
    inside = (s >= lo) & (s <= hi)  # for an axis the segment does not move along: in the slab always or never
    t0 = torch.where(d != 0, torch.minimum(ta, tb), torch.where(inside, -math.inf, math.inf))
    t1 = torch.where(d != 0, torch.maximum(ta, tb), torch.where(inside, math.inf, -math.inf))
    t_enter = t0.amax(-1)
    t_exit = t1.amin(-1).clamp(max=1.0)
    t_in = t_enter.clamp_min(0.0)
    z = lambda t: start[:, None, 2] + (end - start)[:, None, 2] * t  # noqa: E731
    hit = (t_enter > 0) & (t_in < t_exit) & (torch.minimum(z(t_in), z(t_exit)) < h)
    return hit.any(-1)


def test_grid_traversal_agrees_with_testing_every_building():
    g = torch.Generator().manual_seed(3)
    for environment in ("urban", "highrise"):
        city = City(environment, 400.0, g)
        start = torch.cat([torch.rand(3000, 2, generator=g, dtype=torch.float64) * 400, torch.full((3000, 1), 1.5, dtype=torch.float64)], -1)
        end = torch.cat([torch.rand(3000, 2, generator=g, dtype=torch.float64) * 400, torch.full((3000, 1), 100.0, dtype=torch.float64)], -1)
        end[:200, :2] = start[:200, :2]  # straight up
        end[200:400, 1] = start[200:400, 1]  # along x exactly
        end[400:600, 0] = start[400:600, 0]  # along y exactly
        fast, slow = city.blocked(start, end), brute_force_blocked(city, start, end)
        assert 0.05 < float(slow.double().mean()) < 0.95  # both outcomes occur, so the comparison means something
        assert torch.equal(fast, slow)


# -- statistics ------------------------------------------------------------------

def test_heights_are_rayleigh_seen_through_a_single_crossing():
    """A link that crosses exactly one building, at height z there, is LoS with probability
    P(h < z) = 1 - exp(-z^2 / (2 gamma^2)) over drawn cities (heights and geometry together)."""
    spacing, width, gamma = grid_geometry("urban")
    drawn = City("urban", 200.0, torch.Generator().manual_seed(0), count=4000)
    city = City.from_layout(spacing, width, torch.zeros(4000, 2), drawn.heights, side_m=200.0)
    xu, xv = width + 0.5 * (spacing - width), spacing + width + 0.25 * (spacing - width)  # street -> box (1, 0) -> street
    y = 0.5 * width
    start = torch.tensor([[xu, y, 1.5]], dtype=torch.float64).expand(4000, 3)
    end = torch.tensor([[xv, y, 40.0]], dtype=torch.float64).expand(4000, 3)
    los = ~city.blocked(start, end, torch.arange(4000))
    z = 1.5 + (40.0 - 1.5) * (spacing - xu) / (xv - xu)  # the segment's height where it enters the box
    expected = 1 - math.exp(-z * z / (2 * gamma**2))
    assert abs(float(los.double().mean()) - expected) < 0.03


@pytest.mark.parametrize("environment", ["urban", "highrise"])
def test_los_fraction_follows_the_sigmoid_at_low_elevation(environment):
    """Stated tolerance: within 0.05 of the environment's sigmoid in the 5-degree bins from 5 to 20
    degrees. Above that the explicit grid blocks more than the sigmoid says in the urban sets
    (a street-level user's nearest block hides part of the sky): experiments/studies/city_los.py
    measures every bin and docs/findings/cities.md shows it."""
    edges = torch.tensor([5.0, 10.0, 15.0, 20.0])
    theta, los, _ = elevation_sample(environment, 60, 30, edges, 100.0, torch.Generator().manual_seed(11))
    a, b = LOS_PRESETS[environment]
    diff = los.double().mean((0, 2)) - los_probability(theta, a, b).mean((0, 2))
    assert diff.abs().max() <= 0.05, diff.tolist()
    assert los.any() and not los.all()


def test_shadowing_is_a_fixed_correlated_field():
    cfg = CityConfig(environment="urban", shadowing_sigma_db=8.0, decorrelation_m=100.0, shadowing_cell_m=50.0)
    city = City("urban", 1000.0, torch.Generator().manual_seed(5), 1, shadowing_sigma_db=8.0, decorrelation_m=100.0, shadowing_cell_m=50.0)
    g = torch.Generator().manual_seed(6)
    uav, users = torch.rand(40, 2, generator=g) * 1000, torch.rand(200, 2, generator=g) * 1000
    s = city.shadowing_db(uav, users)
    assert 6.0 < float(s.std()) < 10.0  # sigma 8 dB (one field: a loose band)
    # the same two points, read in another table, give the same value (a fixed function of the link)
    assert torch.equal(city.shadowing_db(uav[:5], users[:7]), s[:5, :7])
    # neighbouring cells (50 m apart on one axis) are correlated exp(-1/2) ~ 0.61; far ones hardly
    f = city.shadow_db / 8.0
    near = torch.corrcoef(torch.stack([f[:-1].reshape(-1), f[1:].reshape(-1)]))[0, 1]
    far = torch.corrcoef(torch.stack([f[:-8].reshape(-1), f[8:].reshape(-1)]))[0, 1]
    assert abs(float(near) - math.exp(-0.5)) < 0.05 and abs(float(far)) < 0.1
    assert cfg.validate(used=True) is cfg


# -- the option ------------------------------------------------------------------

@pytest.mark.parametrize("field, value, message", [
    ("los_model", "buildings", "channel.los_model must be one of sigmoid, city"),
    ("city.environment", "moon", "channel.city.environment must be one of"),
    ("city.shadowing_sigma_db", -1.0, "channel.city.shadowing_sigma_db must be in [0, 30]"),
    ("city.decorrelation_m", 0.0, "channel.city.decorrelation_m must be in (0, inf]"),
    ("city.condensers", "maybe", "channel.city.condensers must be one of textbook, city"),
])
def test_bad_city_fields_are_one_line_naming_the_field(field, value, message):
    cfg = ChannelConfig(los_model="city")
    if field.startswith("city."):
        setattr(cfg.city, field.split(".")[1], value)
    else:
        setattr(cfg, field, value)
    with pytest.raises(ConfigError) as e:
        cfg.validate()
    assert str(e.value).startswith(message) and "\n" not in str(e.value)


def test_a_custom_sigmoid_needs_the_city_environment_named():
    with pytest.raises(ConfigError, match="channel.city.environment must be set"):
        ChannelConfig(los="custom", los_a=5.0, los_b=0.2, los_model="city").validate()
    ChannelConfig(los="custom", los_a=5.0, los_b=0.2, los_model="city", city=CityConfig(environment="urban")).validate()


def test_the_sigmoid_default_is_untouched_and_the_city_changes_the_links():
    scenario = make_scenario(ScenarioConfig(num_users=40, seed=2))
    points = torch.rand(30, 2, generator=torch.Generator().manual_seed(0)) * 1000
    sigmoid = ChannelConfig().validate()
    assert city_of(sigmoid, scenario) is None
    base = CandidateGainTable(points, scenario.users, 100.0, sigmoid)
    assert torch.equal(base.loss_db, CandidateGainTable(points, scenario.users, 100.0, sigmoid, None).loss_db)
    city_cfg = ChannelConfig(los_model="city").validate()
    city = city_of(city_cfg, scenario)
    assert city is city_of(city_cfg, scenario)  # drawn once per scenario
    true = CandidateGainTable(points, scenario.users, 100.0, city_cfg, city).loss_db
    # each link is LoS or NLoS: its excess over the free-space part is 0 or 20 dB, and both occur
    excess = true - (base.loss_db - (city_cfg.chi_los_db - city_cfg.chi_nlos_db) * los_probability(
        torch.rad2deg(torch.atan2(torch.tensor(100.0), torch.cdist(points, scenario.users[0]))), *city_cfg.los_ab) - city_cfg.chi_nlos_db)
    assert torch.allclose(excess[(excess - 20).abs() > 0.01], torch.zeros(()), atol=0.01)
    assert 0.05 < float((excess > 10).double().mean()) < 0.95
    # another seed offset is another city
    other = city_of(replace(city_cfg, city=CityConfig(seed_offset=1)), scenario)
    assert not torch.equal(other.los(points, scenario.users, 100.0), city.los(points, scenario.users, 100.0))


# -- who reads the city ------------------------------------------------------------

@pytest.fixture(scope="module")
def small_task():
    scenario = make_scenario(ScenarioConfig(num_users=30, num_uavs=2, horizon=6, seed=4))
    channel = ChannelConfig(los_model="city", fading="none").validate()
    graph, _ = condense(scenario, channel, GraphConfig(name="kmeans", m=16, n0=200, n_cand=40).validate(2))
    return Task(scenario, channel, graph)


def plans(task, channel_model: str) -> list:
    """What static_best, the tracker and the oracle plan on ``task`` with ``channel_model``."""
    sb = StaticBest(StaticBestConfig(channel_model=channel_model), task, 0)
    tr = Tracker(TrackerConfig(horizon=3, channel_model=channel_model), task, 0)
    from rl_uav.planners import without_hop_limit

    oracle = Oracle(OracleConfig(channel_model=channel_model), replace(task, graph=without_hop_limit(task.graph)), 0)
    start = torch.arange(2).unsqueeze(0)
    return [sb.deployment.tolist(), tr.next_waypoints(start, 0).tolist(), oracle.searched[0].tolist(),
            float(sb.summary()["mean_channel_utility"])]


def test_planners_with_the_textbook_model_never_read_the_city(small_task):
    swapped = replace(small_task, channel=replace(small_task.channel, city=CityConfig(seed_offset=7)))
    assert city_of(swapped.channel, swapped.scenario) is not city_of(small_task.channel, small_task.scenario)
    textbook = plans(small_task, "textbook")
    assert plans(swapped, "textbook") == textbook  # another city: the same plans, the same planned utility
    # given the city they plan on it, so the swap shows (the test can fail)
    assert plans(swapped, "city") != plans(small_task, "city")


def test_learners_features_come_from_the_model_and_rewards_from_the_city(small_task):
    env = GraphEnv(small_task.graph, small_task.scenario, small_task.channel, batch_size=2, seed=0, user_features=True)
    swapped = replace(small_task.channel, city=CityConfig(seed_offset=7))
    env2 = GraphEnv(small_task.graph, small_task.scenario, swapped, batch_size=2, seed=0, user_features=True)
    td, td2 = env.reset(), env2.reset()
    assert torch.equal(td["agents", "user_gain_db"], td2["agents", "user_gain_db"])
    assert torch.equal(td["agents", "neighbour_gain_db"], td2["agents", "neighbour_gain_db"])
    sigmoid = CandidateGainTable(small_task.graph.waypoints, small_task.scenario.users, 100.0, small_task.channel)
    assert torch.equal(env.model_table.loss_db, sigmoid.loss_db)
    # the rewards are the city's: the two cities pay differently for the same moves
    td.set(("agents", "action"), torch.zeros(2, 2, dtype=torch.long))
    td2.set(("agents", "action"), torch.zeros(2, 2, dtype=torch.long))
    r1, r2 = env.step(td)["next", "agents", "reward"], env2.step(td2)["next", "agents", "reward"]
    assert not torch.equal(r1, r2)
    assert not torch.equal(env.table.loss_db, env.model_table.loss_db)


def test_condensers_build_on_the_sigmoid_unless_the_city_is_known(small_task):
    sc, ch = small_task.scenario, small_task.channel
    cfg = GraphConfig(name="ra_qagc", m=12, n0=150, n_cand=30, i_max=200, chains=2).validate(2)
    sig = condense(sc, replace(ch, los_model="sigmoid"), cfg)[0]
    textbook = condense(sc, ch, cfg)[0]
    assert torch.equal(sig.waypoints, textbook.waypoints)
    known = replace(ch, city=CityConfig(condensers="city"))
    assert not torch.equal(condense(sc, known, cfg)[0].waypoints, sig.waypoints)
    # and the cache key: a graph built on the sigmoid is the sigmoid's graph, whatever the city
    assert ch.graph_key() == replace(ch, los_model="sigmoid").graph_key() == ChannelConfig(fading="none").graph_key()
    assert known.graph_key() != ch.graph_key()


def test_city_for_is_seeded_by_the_scenario_seed_and_offset():
    cfg = CityConfig()
    a, b = city_for(cfg, "urban", 500.0, 3), city_for(CityConfig(seed_offset=0), "urban", 500.0, 3)
    assert a is b
    c = city_for(CityConfig(seed_offset=1), "urban", 500.0, 3)
    fresh = City("urban", 500.0, torch.Generator().manual_seed(4))
    assert torch.equal(c.heights, fresh.heights) and torch.equal(c.origin, fresh.origin)


def test_scheme_labels_say_when_a_planner_was_given_the_city():
    from omegaconf import OmegaConf

    from rl_uav.experiment.training import scheme_of

    cfg = OmegaConf.create({"scheme": None, "algo": {"name": "static_best", "channel_model": "city"}, "graph": {"name": "grid"},
                            "channel": {"los_model": "city"}})
    assert scheme_of(cfg) == "static_best+city_map@grid"
    cfg.scheme = "static_best"
    assert scheme_of(cfg) == "static_best+city_map"
    cfg.algo.channel_model = "textbook"
    assert scheme_of(cfg) == "static_best"
    cfg.algo.channel_model, cfg.channel.los_model = "city", "sigmoid"  # no city: the model is the channel
    assert scheme_of(cfg) == "static_best"
