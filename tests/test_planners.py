"""The yardsticks against brute force, on cases small enough to enumerate.

Brute force here goes through the physics from positions (``path_loss_db`` of every
waypoint, then ``uplink_from_gains``), not through the planners' gain table, so the two
paths check each other.
"""

import itertools
import json

import pytest
import torch

from rl_uav.condensation import GraphConfig, condense
from rl_uav.condensation.graph import build_graph
from rl_uav.experiment.configs import EvalConfig
from rl_uav.experiment.evaluation import policy_evaluation
from rl_uav.experiment.training import Task
from rl_uav.physics import (ChannelConfig, Scenario, ScenarioConfig, make_scenario, path_loss_db, tier_weights, uplink_from_gains,
                            weighted_utility_mbps)
from rl_uav.planners import Oracle, OracleConfig, StaticBest, StaticBestConfig, Tracker, TrackerConfig, without_hop_limit

CH = ChannelConfig(fading="none")


def jumping_task(num_uavs: int = 2, horizon: int = 4) -> Task:
    """5 waypoints on a cross (hop 150 m: the centre reaches all, the arms only the centre),
    12 users that jump between the north-west and the south-east corner every slot."""
    cfg = ScenarioConfig(num_uavs=num_uavs, num_users=12, horizon=horizon, priority_ratio=0.25)
    g = torch.Generator().manual_seed(5)
    corner = torch.tensor([[150.0, 850.0], [850.0, 150.0]])
    spread = torch.randn(12, 2, generator=g) * 60
    users = torch.stack([(corner[t % 2] + spread).clamp(0, 1000) for t in range(horizon)])  # [S, K, 2]
    priority = torch.zeros(12, dtype=torch.bool)
    priority[:3] = True
    points = torch.tensor([[500.0, 500.0], [380.0, 590.0], [620.0, 410.0], [380.0, 410.0], [620.0, 590.0]])
    graph = build_graph(points, cfg.hop_m, points)
    return Task(Scenario(cfg, users, priority), CH, graph)


def utility_at(task: Task, ids, slot: int) -> float:
    """U of UAVs at waypoints ``ids`` in ``slot``, from positions through the physics.

    Each waypoint's gains are computed once and gathered, as the environment does: two UAVs
    on one waypoint then have bitwise equal gains and tie exactly (served by the first). The
    same gains computed in two places of one tensor can differ by an ulp on some CPUs (the
    vectorised pow's lanes), which would break the tie at random."""
    sc = task.scenario
    loss = path_loss_db(task.graph.waypoints, sc.users[sc.snapshot_index(slot)], sc.cfg.altitude_m, CH)  # [M, K]
    up = uplink_from_gains((10.0 ** (-loss / 10.0))[torch.as_tensor(list(ids))], CH)
    return float(weighted_utility_mbps(up.rate_bps, tier_weights(sc.priority, CH)))


def legal_moves(task: Task, w: int) -> list[int]:
    pts = task.graph.waypoints
    return [m for m in range(pts.shape[0]) if float((pts[m] - pts[w]).norm()) <= task.graph.hop_m]


def test_the_one_step_tracker_takes_the_best_joint_legal_move():
    task = jumping_task()
    tracker = Tracker(TrackerConfig(horizon=1), task, 0)
    m = task.graph.num_waypoints
    states = torch.tensor(list(itertools.product(range(m), repeat=2)))
    for slot in range(task.scenario.cfg.horizon):
        chosen = tracker.next_waypoints(states, slot)
        for state, move in zip(states.tolist(), chosen.tolist()):
            best = max(utility_at(task, joint, slot + 1) for joint in itertools.product(*(legal_moves(task, w) for w in state)))
            assert all(nxt in legal_moves(task, w) for w, nxt in zip(state, move))
            assert utility_at(task, move, slot + 1) == pytest.approx(best, rel=1e-5)


def test_a_single_uav_tracker_plans_the_best_path_over_its_horizon():
    task = jumping_task(num_uavs=1, horizon=4)
    tracker = Tracker(TrackerConfig(horizon=4, init="hover"), task, 0)
    for start in range(task.graph.num_waypoints):
        plan = tracker.coordinate_ascent(torch.tensor([[start]]), 0, 4)[0, :, 0].tolist()  # slots 1..4
        paths = [p for p in itertools.product(range(task.graph.num_waypoints), repeat=4)
                 if all(b in legal_moves(task, a) for a, b in zip((start, *p[:-1]), p))]
        best = max(sum(utility_at(task, [w], t + 1) for t, w in enumerate(p)) for p in paths)
        assert sum(utility_at(task, [w], t + 1) for t, w in enumerate(plan)) == pytest.approx(best, rel=1e-5)


def test_static_best_is_the_exhaustive_best_time_averaged_deployment():
    task = jumping_task(num_uavs=2, horizon=4)
    planner = StaticBest(StaticBestConfig(), task, 0)
    slots = range(1, task.scenario.cfg.horizon + 1)
    value = {d: sum(utility_at(task, d, t) for t in slots) / len(slots)
             for d in itertools.combinations_with_replacement(range(task.graph.num_waypoints), 2)}
    best = max(value.values())
    assert value[tuple(sorted(planner.deployment.tolist()))] == pytest.approx(best, rel=1e-5)
    assert planner.summary()["mean_channel_utility"] == pytest.approx(best, rel=1e-5)


def test_the_greedy_search_above_the_limit_is_a_local_optimum_of_the_same_objective():
    task = jumping_task(num_uavs=2, horizon=4)
    exhaustive = StaticBest(StaticBestConfig(), task, 0)
    greedy = StaticBest(StaticBestConfig(exhaustive_limit=1), task, 0)
    assert greedy.summary()["search"] == "greedy_swap" and exhaustive.summary()["search"] == "exhaustive"
    assert greedy.summary()["mean_channel_utility"] <= exhaustive.summary()["mean_channel_utility"] + 1e-4


@pytest.mark.parametrize("seed,mobility", [(0, "random_waypoint"), (1, "hotspot_cycle"), (2, "static")])
def test_the_oracle_bounds_the_tracker_and_static_best_in_every_slot(seed, mobility):
    sc = make_scenario(ScenarioConfig(num_users=20, horizon=6, seed=seed, mobility=mobility, user_speed_mps=20.0, cycle_radius_m=250.0,
                                      v_max_mps=45.0))
    graph, _ = condense(sc, CH, GraphConfig(name="grid", grid_spacing_m=200.0, cache_dir=None))  # 25 waypoints, 225 m hops
    task, free = Task(sc, CH, graph), Task(sc, CH, without_hop_limit(graph))
    ev = EvalConfig(fading_draws=1, starts=3)
    oracle = policy_evaluation(free, Oracle(OracleConfig(), free, 0), ev, 0)["per_slot_utility"]
    for planner in (StaticBest(StaticBestConfig(), task, 0), Tracker(TrackerConfig(horizon=1), task, 0),
                    Tracker(TrackerConfig(horizon=3), task, 0), StaticBest(StaticBestConfig(start="deployment"), task, 0)):
        other = policy_evaluation(task, planner, ev, 0)["per_slot_utility"]
        assert all(o >= p - 1e-4 * abs(o) for o, p in zip(oracle, other)), (type(planner).__name__, oracle, other)


def test_static_best_flies_the_fewest_hops_to_its_deployment_then_holds():
    sc = make_scenario(ScenarioConfig(num_users=20, horizon=12, seed=3))
    graph, _ = condense(sc, CH, GraphConfig(name="grid", grid_spacing_m=150.0, cache_dir=None))  # 49 waypoints
    task = Task(sc, CH, graph)
    planner = StaticBest(StaticBestConfig(), task, 0)
    res = policy_evaluation(task, planner, EvalConfig(fading_draws=1, starts=4), 0)
    path = torch.tensor(res["trajectory"])  # [T+1, N], from the first fixed start
    target = sorted(planner.deployment.tolist())
    arrived = next(t for t in range(path.shape[0]) if sorted(path[t].tolist()) == target)
    hops = planner.hops[path[0].unsqueeze(1), planner.deployment.unsqueeze(0)]  # [N, N]: start -> target
    fewest = min(max(hops[i, p].item() for i, p in enumerate(perm)) for perm in itertools.permutations(range(3)))
    assert arrived >= fewest  # no faster than physics allows
    assert all(sorted(path[t].tolist()) == target for t in range(arrived, path.shape[0]))  # then it holds
    assert arrived <= int(hops.max())  # and on a fewest-hop path


def test_yardsticks_run_as_named_schemes_and_report_beside_the_learners(tmp_path, run):
    tiny = ["scenario.num_users=30", "scenario.horizon=6", "scenario.mobility=hotspot_cycle", "graph.n0=300", "graph.n_cand=30",
            "graph.m=20", "graph.i_max=200", "graph.chains=4", "eval.fading_draws=4", "logger.figures=false", "train.progress=false",
            "train.episodes=8", "train.num_envs=4"]
    r = run("rl_uav.train", "-m", "+experiment=static_best,static_best_hold,tracker,oracle", *tiny, f"hydra.sweep.dir={tmp_path / 'y' / 'plan'}", "hydra.sweep.subdir=${hydra.job.num}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    r = run("rl_uav.train", "-m", "+experiment=ra_qagc", "algo.state=waypoint_phase", *tiny,
            f"hydra.sweep.dir={tmp_path / 'y' / 'learn'}", "hydra.sweep.subdir=${hydra.job.num}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    by = {r_["scheme"]: r_ for r_ in (json.loads(p.read_text()) for p in (tmp_path / "y").rglob("results.json"))}
    assert set(by) == {"static_best", "static_best_hold", "tracker", "oracle", "ra_qagc"}
    assert by["tracker"]["planner"]["horizon"] == 10 and by["static_best"]["planner"]["search"] == "exhaustive"
    rep = run("rl_uav.report", str(tmp_path / "y"), cwd=tmp_path)
    assert rep.returncode == 0, rep.stderr[-2000:]
    md = (tmp_path / "y" / "results.md").read_text()
    for name in ("extra: static_best", "extra: static_best held from slot 0", "extra: tracker (clairvoyant)", "extra: oracle"):
        assert f"| {name} |" in md
    # the learner, with its own algo.state, is judged against the yardsticks of its scenario
    against = md.split("## Against the yardsticks")[1].split("\n## ")[0]
    assert "| default | extra: static_best | 1 |" in against and "| 1.00 |" in against.split("extra: static_best |")[1].split("\n")[0]
    assert "| algo.state=waypoint_phase | RA-QAGC | 1 |" in against
    assert (tmp_path / "y" / "figures" / "fig6_trajectories.png").is_file()


@pytest.mark.parametrize("seed", [0, 1])
def test_the_one_slot_best_move_equals_the_search_over_every_waypoint(seed):
    """Coordinate ascent one slot ahead scores only each UAV's legal moves: the same moves
    and values as the M-wide dynamic programme it replaces for H = 1."""
    sc = make_scenario(ScenarioConfig(num_users=40, num_uavs=4, horizon=6, seed=seed))
    graph, _ = condense(sc, ChannelConfig(fading="none"), GraphConfig(name="ra_qagc", n0=400, n_cand=60, m=40, i_max=100, chains=4, cache_dir=None,
                                                                       compute_optimum=False))
    task = Task(sc, ChannelConfig(fading="none"), graph)
    tracker = Tracker(TrackerConfig(horizon=1), task, 0)
    g = torch.Generator().manual_seed(seed)
    waypoint = torch.rand(6, graph.num_waypoints, generator=g).argsort(-1)[:, :4]
    plan = waypoint.unsqueeze(1).clone()
    for agent in range(4):
        fast, fast_value = tracker.best_move(waypoint, plan, agent, 2)
        m = graph.num_waypoints  # the M-wide search, written out for one slot
        trial = plan.unsqueeze(2).expand(6, 1, m, 4).clone()
        trial[..., agent] = torch.arange(m)
        u = tracker.utility(trial, torch.tensor([[[3]]]))[:, 0]  # [B, M]
        here = waypoint[:, agent]
        first = u.gather(1, graph.neighbours[here]).masked_fill(~graph.mask[here], float("-inf"))
        total, pick = first.max(-1)
        assert torch.equal(fast[:, 0], graph.neighbours[here].gather(1, pick.unsqueeze(1))[:, 0])
        assert torch.allclose(fast_value, total, rtol=1e-6)
