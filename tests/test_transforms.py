"""The transforms of a GraphEnv: the teacher's labels (``rl_uav.envs.transforms``)."""

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from rl_uav.condensation import GraphConfig, condense
from rl_uav.envs import GraphEnv
from rl_uav.envs.transforms import TeacherLabels, with_teacher_labels
from rl_uav.experiment.training import Task
from rl_uav.physics import ChannelConfig, ScenarioConfig, make_scenario
from rl_uav.planners.teacher import StaticBestTeacher


def resampled(horizon: int):
    sc = make_scenario(ScenarioConfig(num_users=30, seed=2, horizon=horizon, resample="episode"))
    ch = ChannelConfig(fading="none")
    g, _ = condense(sc, ch, GraphConfig(name="grid", grid_spacing_m=200.0, cache_dir=None))  # 45 waypoints, a diameter under 20 hops
    return sc, ch, g


def test_the_teacher_labels_every_state_with_static_bests_move_on_each_environments_layout():
    from rl_uav.condensation.exhaustive import greedy_swap_best
    from rl_uav.physics import Scenario, tier_weights, uplink_from_gains, weighted_utility_mbps

    sc, ch, g = resampled(horizon=20)
    env = with_teacher_labels(GraphEnv(g, sc, ch, batch_size=3, seed=4, user_features=True, resample=True), StaticBestTeacher(g, ch, sc.cfg.num_uavs))
    check_env_specs(env)  # (its random actions are legal: the wrapper keeps the action mask)
    td = env.reset()
    labels: TeacherLabels = env.transform[0]
    users = td["users"][..., :2] * sc.cfg.area_m  # [B, K, 2]
    weights = tier_weights(sc.priority, ch)
    for b in range(3):  # each layout's deployment is static_best's greedy search on its own users
        one = Task(Scenario(sc.cfg, users[b:b + 1], sc.priority), ch, g)

        def energy(ids):
            return -weighted_utility_mbps(uplink_from_gains(one.env(1, 0).table.gains(ids), ch).rate_bps, weights)

        assert torch.equal(labels.deployment[b], greedy_swap_best(energy, g.num_waypoints, sc.cfg.num_uavs))
    assert not torch.equal(labels.deployment[0], labels.deployment[1])
    # following the labels (the last of each UAV's ties, where static_best takes the first) flies every
    # UAV to the deployment and holds it; the labels are legal moves
    for _ in range(sc.cfg.horizon):
        moves = td["agents", "teacher_moves"]
        assert bool(moves.any(-1).all()) and not bool((moves & ~td["agents", "action_mask"]).any())
        last = moves.shape[-1] - 1 - moves.flip(-1).float().argmax(-1)
        td = env.step(td.set(("agents", "action"), last))["next"]
    assert torch.equal(td["agents", "waypoint"].sort(-1).values, labels.deployment)
    assert torch.equal(td["agents", "teacher_target"], td["agents", "waypoint"])  # each UAV is at the target it is told
    hover = torch.zeros_like(td["agents", "teacher_moves"])
    hover[..., 0] = True
    assert torch.equal(td["agents", "teacher_moves"], hover)  # once there: hover (listed first) alone
    # the environment itself knows no teacher
    assert "teacher_moves" not in env.base_env.reset()["agents"].keys()


def test_a_teacher_is_refused_for_moving_users_in_one_line():
    from rl_uav.errors import ConfigError

    sc = make_scenario(ScenarioConfig(num_users=20, horizon=4, mobility="hotspot_cycle"))
    ch = ChannelConfig(fading="none")
    g, _ = condense(sc, ch, GraphConfig(name="grid", grid_spacing_m=200.0, cache_dir=None))
    with pytest.raises(ConfigError, match=r"^algo.teacher is static_best, which holds one deployment per episode: it needs static users"):
        with_teacher_labels(GraphEnv(g, sc, ch), StaticBestTeacher(g, ch, sc.cfg.num_uavs))


def test_a_collectors_batch_keeps_the_teachers_labels_of_the_layout_it_observed():
    """A Collector may hold a step's observation until after the next reset, which draws new
    layouts and deployments in place: the labels must be copies, not views of the transform's state."""
    from torchrl.collectors import Collector

    from rl_uav.learners import RandomLegalPolicy
    from rl_uav.physics import CandidateGainTable, tier_weights

    sc, ch, g = resampled(horizon=6)
    teacher = StaticBestTeacher(g, ch, sc.cfg.num_uavs)
    env = with_teacher_labels(GraphEnv(g, sc, ch, batch_size=3, seed=4, user_features=True, resample=True), teacher)
    batches = iter(Collector(env, RandomLegalPolicy(0), frames_per_batch=3 * sc.cfg.horizon, total_frames=-1, auto_register_policy_transforms=False))
    for _ in range(2):
        batch = next(batches)  # [3, T]: one episode per environment, the next layouts already drawn
        users = batch["users"][:, 0, :, :2] * sc.cfg.area_m
        table = CandidateGainTable(g.waypoints, users, sc.cfg.altitude_m, ch)
        deployment = teacher.deployments(table, torch.arange(3), tier_weights(sc.priority, ch))
        target = batch["agents", "teacher_target"]  # [3, T, N]
        assert torch.equal(target.sort(-1).values, deployment.unsqueeze(1).expand_as(target))
        moves = torch.stack([teacher.moves(batch["agents", "waypoint"][:, t], deployment) for t in range(sc.cfg.horizon)], 1)
        assert torch.equal(moves, batch["agents", "teacher_moves"])


def test_static_users_keep_one_teacher_deployment_for_every_environment():
    sc = make_scenario(ScenarioConfig(num_users=30, seed=2, horizon=4))
    ch = ChannelConfig(fading="none")
    g, _ = condense(sc, ch, GraphConfig(name="grid", grid_spacing_m=200.0, cache_dir=None))
    env = with_teacher_labels(GraphEnv(g, sc, ch, batch_size=4, seed=1, user_features=True), StaticBestTeacher(g, ch, sc.cfg.num_uavs))
    env.rollout(8, break_when_any_done=False)  # random legal moves, through a reset: the deployment stays the layout's
    deployment = env.transform[0].deployment
    assert torch.equal(deployment, deployment[:1].expand_as(deployment))
    first = env.reset()["agents", "teacher_target"]
    assert torch.equal(first.sort(-1).values, deployment.sort(-1).values)
