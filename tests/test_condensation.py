"""Stage 1: acceptance rule, exhaustive search, graph invariants, seeding, errors."""

import itertools
import json
import math

import pytest
import torch

from rl_uav.condensation import CONDENSERS, GraphConfig, WaypointGraph, condense
from rl_uav.condensation.annealing import acceptance_probability, anneal, temperature_after
from rl_uav.condensation.energy import DeploymentEnergy
from rl_uav.condensation.exhaustive import exhaustive_best, unrank_combinations
from rl_uav.condensation.graph import adjacency, component_labels
from rl_uav.errors import ConfigError
from rl_uav.physics import CandidateGainTable, ChannelConfig, ScenarioConfig, make_scenario

SMALL = ScenarioConfig(num_users=30, seed=1)
FAST = dict(n0=300, n_cand=40, m=20, i_max=300, chains=8)


def test_downhill_always_accepted():
    p = acceptance_probability(torch.tensor([-5.0, -1e-6, 0.0]), 0.3, 1.0, 0.05)
    assert torch.equal(p, torch.ones(3))


def test_uphill_accepted_with_the_computed_probability():
    t, dj = 0.5, 0.4
    expected = math.exp(-dj / t)  # 0.449 > p_tunnel * T / T0 = 0.025
    p = acceptance_probability(torch.tensor([dj]), t, 1.0, 0.05)
    assert float(p[0]) == pytest.approx(expected)


def _two_site_rate(dj: float, t0: float, p_tunnel: float, chains: int = 40_000):
    """Run the annealer itself for one step at T = T0 on two sites with J = (0, dj) and one UAV:
    every proposal moves to the other site. Returns (uphill acceptance rate, result)."""
    energy = lambda idx: idx.squeeze(-1).float() * dj  # noqa: E731
    res = anneal(energy, 2, 1, torch.Generator().manual_seed(1), chains=chains, n_swap=1, t0=t0, rho=1.0, i_max=1, p_tunnel=p_tunnel)
    downhill = res.accepted - res.uphill_accepted  # every chain that started on site 1 moved down
    started_low = chains - downhill
    return res.uphill_accepted / started_low, res, started_low


@pytest.mark.parametrize("dj, t, p_tunnel, tunnels", [(0.4, 0.5, 0.05, False), (10.0, 0.2, 0.05, True)])
def test_annealer_accepts_uphill_moves_at_the_rule_s_rate(dj, t, p_tunnel, tunnels):
    rate, res, n = _two_site_rate(dj, t, p_tunnel)
    expected = max(math.exp(-dj / t), p_tunnel)  # T = T0: the floor is p_tunnel itself
    sigma = math.sqrt(expected * (1 - expected) / n)
    assert abs(rate - expected) < 5 * sigma
    # uphill moves accepted only thanks to the floor are counted as tunnelled
    assert res.tunnelled == (res.uphill_accepted if tunnels else 0)


def test_tunnelling_floor_applies_when_metropolis_is_smaller():
    t, t0, pt = 0.2, 1.0, 0.05
    p = acceptance_probability(torch.tensor([10.0]), t, t0, pt)  # exp(-50) ~ 2e-22
    assert float(p) == pytest.approx(pt * t / t0)


def test_temperature_after_i_max_steps():
    g = torch.Generator().manual_seed(0)
    table = CandidateGainTable(torch.rand(12, 2, generator=g) * 1000, torch.rand(10, 2, generator=g) * 1000, 100.0, ChannelConfig())
    energy = DeploymentEnergy(table, torch.zeros(10, dtype=torch.bool), ChannelConfig())
    res = anneal(energy, 12, 2, g, chains=2, i_max=500, rho=0.99)
    assert res.final_temperature == pytest.approx(temperature_after(500, 1.0, 0.99), rel=1e-9)
    assert res.final_temperature == pytest.approx(0.99**500, rel=1e-9)
    assert float(res.temperature_trace[0]) == 1.0
    assert res.tunnelled <= res.uphill_accepted <= res.accepted


def test_paper_schedule_final_temperature():
    assert temperature_after(3000, 1.0, 0.9985) == pytest.approx(0.011072, rel=1e-4)


def _tiny_energy():
    g = torch.Generator().manual_seed(3)
    table = CandidateGainTable(torch.rand(12, 2, generator=g) * 1000, torch.rand(25, 2, generator=g) * 1000, 100.0, ChannelConfig())
    prio = torch.arange(25) % 4 == 0
    return DeploymentEnergy(table, prio, ChannelConfig())


def test_exhaustive_equals_brute_force_in_python():
    energy = _tiny_energy()
    brute = min(itertools.combinations(range(12), 2), key=lambda c: float(energy(torch.tensor([c]))))
    ids, j, count = exhaustive_best(energy, 12, 2, chunk=7)
    assert count == math.comb(12, 2) == 66
    assert sorted(ids.tolist()) == list(brute)
    assert j == pytest.approx(float(energy(torch.tensor([brute]))), rel=1e-5)  # float32, batch-size rounding


def test_chunked_exhaustive_equals_unchunked():
    energy = _tiny_energy()
    a = exhaustive_best(energy, 12, 3, chunk=5)
    b = exhaustive_best(energy, 12, 3, chunk=10_000)
    assert torch.equal(a[0], b[0]) and a[1] == b[1] and a[2] == b[2] == 220


def test_unrank_enumerates_every_combination_once():
    combos = unrank_combinations(torch.arange(math.comb(9, 4)), 9, 4)
    assert {tuple(c) for c in combos.tolist()} == set(itertools.combinations(range(9), 4))


def test_annealing_finds_the_tiny_optimum():
    energy = _tiny_energy()
    _, j_opt, _ = exhaustive_best(energy, 12, 2)
    res = anneal(energy, 12, 2, torch.Generator().manual_seed(0), chains=4, i_max=400)
    assert res.best_energy == pytest.approx(j_opt)
    assert len(set(res.best_state.tolist())) == 2


@pytest.fixture(scope="module")
def small_scenario():
    return make_scenario(SMALL)


@pytest.mark.parametrize("name", list(CONDENSERS))
def test_every_condenser_graph_is_connected_short_and_holds_its_deployment(name, small_scenario):
    graph, _ = condense(small_scenario, ChannelConfig(), GraphConfig(name=name, **FAST))
    hop = SMALL.hop_m
    labels = component_labels(adjacency(graph.waypoints, hop))
    assert labels.unique().numel() == 1 and graph.meta["components"] == 1
    src = torch.arange(graph.num_waypoints).unsqueeze(1).expand_as(graph.neighbours)
    length = (graph.waypoints[src] - graph.waypoints[graph.neighbours]).norm(dim=-1)
    assert (length[graph.mask] <= hop + 1e-3).all()
    assert (graph.neighbours[:, 0] == torch.arange(graph.num_waypoints)).all() and graph.mask[:, 0].all()  # hover
    # the table lists every edge of the hop graph exactly once
    assert graph.num_edges == int(adjacency(graph.waypoints, hop).sum())
    if name != "grid":
        assert graph.deployment is not None and graph.deployment.numel() == SMALL.num_uavs
        assert int(graph.deployment.max()) < graph.num_waypoints
        assert graph.deployment.unique().numel() == SMALL.num_uavs


def test_the_grid_graph_reads_no_prescreen_or_chains_setting(small_scenario):
    # the report compares grid-graph schemes under these settings through their default runs
    from rl_uav.reporting.tables import IGNORED_BY_GRAPH

    assert set(IGNORED_BY_GRAPH["grid"]) == {"graph.prescreen", "graph.chains"}
    base, _ = condense(small_scenario, ChannelConfig(), GraphConfig(name="grid", **FAST))
    for changed in ({"prescreen": "global"}, {"chains": 1}):
        other, _ = condense(small_scenario, ChannelConfig(), GraphConfig(name="grid", **(FAST | changed)))
        assert torch.equal(base.waypoints, other.waypoints) and torch.equal(base.neighbours, other.neighbours)
        assert torch.equal(base.mask, other.mask) and other.deployment is None
    # ...whereas the condensed graph does read them
    ra, _ = condense(small_scenario, ChannelConfig(), GraphConfig(name="ra_qagc", **FAST))
    ra_global, _ = condense(small_scenario, ChannelConfig(), GraphConfig(name="ra_qagc", **(FAST | {"prescreen": "global"})))
    assert not torch.equal(ra.waypoints, ra_global.waypoints)


def test_ra_qagc_deployment_is_at_least_as_good_as_its_chains_and_m_is_respected(small_scenario):
    graph, ctx = condense(small_scenario, ChannelConfig(), GraphConfig(name="ra_qagc", **FAST))
    assert graph.num_waypoints == FAST["m"] + graph.meta["bridging_added"]
    # the deployment's J recomputed on the screened table equals what the annealer reported
    ids = torch.nonzero((ctx.screened_table.candidates.unsqueeze(0) == graph.waypoints[graph.deployment].unsqueeze(1)).all(-1))[:, 1]
    assert float(ctx.screened_energy(ids.unsqueeze(0))) == pytest.approx(graph.meta["energy"], rel=1e-5)
    assert graph.meta["energy"] == pytest.approx(float(graph.diagnostics["chain_best_energy"].min()))
    _, j_opt, _ = ctx.optimum()
    assert graph.meta["energy"] >= j_opt - 1e-4


def test_same_seed_same_waypoints_different_seed_different_candidates(small_scenario):
    a, ca = condense(small_scenario, ChannelConfig(), GraphConfig(name="ra_qagc", seed=5, **FAST))
    b, _ = condense(small_scenario, ChannelConfig(), GraphConfig(name="ra_qagc", seed=5, **FAST))
    c, cc = condense(small_scenario, ChannelConfig(), GraphConfig(name="ra_qagc", seed=6, **FAST))
    assert torch.equal(a.waypoints, b.waypoints) and torch.equal(a.deployment, b.deployment)
    assert not torch.equal(ca.pool, cc.pool)
    assert not torch.equal(a.waypoints, c.waypoints)


def test_graph_save_load_roundtrip(tmp_path, small_scenario):
    graph, _ = condense(small_scenario, ChannelConfig(), GraphConfig(name="ra_qagc", **FAST))
    graph.save(tmp_path / "g.safetensors")
    back = WaypointGraph.load(tmp_path / "g.safetensors")
    for k in ("waypoints", "neighbours", "mask", "deployment"):
        assert torch.equal(getattr(graph, k), getattr(back, k))
    assert torch.equal(graph.diagnostics["energy_trace"], back.diagnostics["energy_trace"])
    assert back.meta == json.loads(json.dumps(graph.meta)) and back.hop_m == graph.hop_m


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(m=50, n_cand=40), "graph.m must be <= graph.n_cand=40"),
        (dict(n_cand=400, n0=300), "graph.n_cand must be"),
        (dict(m=2), "scenario.num_uavs must be <= graph.m=2"),
        (dict(prescreen="best"), "graph.prescreen must be one of"),
        (dict(name="voronoi"), "graph.name must be one of"),
    ],
)
def test_graph_config_errors(kwargs, field):
    with pytest.raises(ConfigError) as e:
        GraphConfig(**{**FAST, **kwargs}).validate(num_uavs=3)
    assert str(e.value).startswith(field)


def test_hop_radius_too_small_is_a_one_line_error(small_scenario):
    tiny = make_scenario(ScenarioConfig(num_users=30, seed=1, v_max_mps=0.1, slot_s=1.0))
    with pytest.raises(ConfigError, match=r"^scenario.v_max_mps x scenario.slot_s = 0.1 m \(the hop radius\) leaves waypoint \d+ with no neighbour but itself"):
        condense(tiny, ChannelConfig(), GraphConfig(name="ra_qagc", **FAST))


def test_condense_command_writes_summary_graph_and_map(tmp_path, run):
    r = run(
        "rl_uav.condense", "graph=ra_qagc", "scenario.num_users=30", "graph.n0=300", "graph.n_cand=30", "graph.m=20",
        "graph.i_max=200", "graph.chains=4", "eval.fading_draws=4", f"hydra.run.dir={tmp_path}", cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads((tmp_path / "summary.json").read_text())
    for k in ("M", "num_edges", "components", "bridging_added", "deployment", "positions", "metrics", "energy", "optimal_energy", "gap_percent"):
        assert k in s
    assert s["components"] == 1 and len(s["deployment"]) == 3 and len(s["positions"]) == 3
    assert set(s["metrics"]) == {"total_mbps", "priority_mbps", "per_user_mbps", "outage_fraction", "jain", "utility"}
    assert s["energy"] >= s["optimal_energy"] - 1e-4
    assert s["gap_percent"] == pytest.approx(100 * (s["energy"] - s["optimal_energy"]) / abs(s["optimal_energy"]))
    a = s["annealing"]
    assert a["uphill_by_metropolis"] + a["tunnelled"] == a["uphill_accepted"] <= a["accepted"]
    assert a["uphill_by_tunnelling_fraction"] == pytest.approx(a["tunnelled"] / a["uphill_accepted"])
    g = WaypointGraph.load(tmp_path / "graph.safetensors")
    assert g.deployment.tolist() == s["deployment"] and g.num_waypoints == s["M"]
    import matplotlib.image as mpimg

    img = mpimg.imread(tmp_path / "deployment.png")
    assert img.ndim == 3 and float(img[..., :3].std()) > 0.01


def test_condense_command_m_above_n_cand_is_one_line(tmp_path, run):
    r = run("rl_uav.condense", "graph.m=300", f"hydra.run.dir={tmp_path}", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.strip() == "error: graph.m must be <= graph.n_cand=200, got 300"


def test_connect_bridges_through_the_pool_or_a_straight_segment():
    from rl_uav.condensation.graph import connect, num_components

    pts = torch.tensor([[0.0, 0.0], [50.0, 0.0], [900.0, 0.0], [950.0, 0.0]])
    line_pool = torch.stack([torch.arange(0, 1000, 100.0), torch.zeros(10)], 1)
    bridged, added = connect(pts, line_pool, 150.0)
    assert num_components(bridged, 150.0) == 1 and added == 7  # pool points 200 .. 800
    assert torch.equal(bridged[:4], pts)  # original points first, ids unchanged
    useless_pool = torch.tensor([[500.0, 900.0]])
    bridged, added = connect(pts, useless_pool, 150.0)
    assert num_components(bridged, 150.0) == 1 and added == 5  # 850 m gap at <= 150 m spacing


@pytest.mark.parametrize("scenario_seed", [0, 1, 2])
def test_snr_deployment_spreads_over_the_user_groups(scenario_seed):
    # GC-SNRP on hotspot users: UAVs more than one hop apart (not one central blob)
    sc = make_scenario(ScenarioConfig(seed=scenario_seed))
    graph, ctx = condense(sc, ChannelConfig(), GraphConfig(name="snr", cache_dir=None))
    xy = graph.waypoints[graph.deployment]
    d = torch.cdist(xy, xy)
    assert float(d[~torch.eye(3, dtype=torch.bool)].min()) > sc.cfg.hop_m
    # the deployment is the exhaustive best of its own criterion over the waypoints:
    # no single swap of one UAV to another nominated waypoint (bridging points, added
    # after for connectivity, are not candidates) raises sum_k log2(1 + max_n SNR)
    from rl_uav.condensation.prescreen import single_uav_uplink

    table = CandidateGainTable(graph.waypoints, sc.users, 100.0, ChannelConfig())
    spectral = torch.log2(1 + single_uav_uplink(table, ChannelConfig()).sinr)[0]  # [M, K]
    best = float(spectral[graph.deployment].amax(0).sum())
    for n in range(3):
        for m in range(graph.num_waypoints - graph.meta["bridging_added"]):
            trial = graph.deployment.clone()
            trial[n] = m
            assert float(spectral[trial].amax(0).sum()) <= best + 1e-3


def test_greedy_swap_matches_exhaustive_on_a_small_case():
    from rl_uav.condensation.exhaustive import greedy_swap_best

    g = torch.Generator().manual_seed(0)
    value = torch.rand(12, 40, generator=g)  # facility-location toy: 12 sites, 40 users
    energy = lambda dep: -value[dep].amax(-2).sum(-1)  # noqa: E731
    ids, j, _ = exhaustive_best(energy, 12, 3)
    local = greedy_swap_best(energy, 12, 3)
    assert float(energy(local.unsqueeze(0))) <= j + 0.05 * abs(j)  # a local optimum, near the global one
    assert local.unique().numel() == 3


def test_exhaustive_refuses_a_search_above_the_limit_in_one_line(small_scenario):
    from rl_uav.condensation.exhaustive import check_exhaustive_size

    with pytest.raises(ConfigError, match=r"graph.exhaustive_limit is 2e\+07, but the exhaustive search over C\(200, 6\) = 8.24e\+10 deployments exceeds it"):
        check_exhaustive_size(200, 6, 20_000_000, "set graph.compute_optimum=false")
    # overflow-free: ranks near the top of a table whose binomials exceed int64
    ids = unrank_combinations(torch.tensor([math.comb(40, 5) - 1]), 40, 5)
    assert ids.tolist() == [[35, 36, 37, 38, 39]]
    big = unrank_combinations(torch.tensor([0, 1]), 200, 100)  # C(200, 100) ~ 9e58
    assert big[0].tolist() == list(range(100)) and big[1].tolist() == list(range(99)) + [100]
    with pytest.raises(ConfigError, match="graph.exhaustive_limit"):
        condense(small_scenario, ChannelConfig(), GraphConfig(name="optimal", exhaustive_limit=1000, **FAST))


def test_random_deployment_is_redrawn_from_the_learning_seed():
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from rl_uav.experiment.configs import register

    register()
    conf = str(__import__("pathlib").Path(__file__).resolve().parents[1] / "conf")
    with initialize_config_dir(config_dir=conf, version_base="1.3"):
        seeds = {s: OmegaConf.to_object(compose("train", [f"seed={s}", "graph=random"]).graph) for s in (0, 1)}
    assert seeds[0].seed == 0 and seeds[1].seed == 1
    sc = make_scenario(SMALL)
    a = condense(sc, ChannelConfig(), seeds[0])[0]
    a2 = condense(sc, ChannelConfig(), seeds[0])[0]
    b = condense(sc, ChannelConfig(), seeds[1])[0]
    assert torch.equal(a.waypoints, a2.waypoints)
    assert not torch.equal(a.waypoints, b.waypoints)


def test_energy_interference_term_and_fading_samples_by_hand():
    from rl_uav.physics import tier_weights, uplink_rates, weighted_utility_mbps

    g = torch.Generator().manual_seed(5)
    cand = torch.rand(6, 2, generator=g, dtype=torch.float64) * 1000
    users = torch.rand(15, 2, generator=g, dtype=torch.float64) * 1000
    prio = torch.arange(15) % 3 == 0
    ch = ChannelConfig(fading="none")
    table = CandidateGainTable(cand, users, 100.0, ch)
    dep = torch.tensor([[0, 3, 5]])
    w = tier_weights(prio, ch, dtype=torch.float64)
    up = uplink_rates(cand[dep[0]], users, 100.0, ch)
    j_hand = -float(weighted_utility_mbps(up.rate_bps, w)) + 0.5 * float((10 * torch.log10(up.interference_w + 1e-12)).mean())
    assert float(DeploymentEnergy(table, prio, ch, lam=0.5)(dep)) == pytest.approx(j_hand, rel=1e-6)
    # F common draws: J is the mean over the draws of each (candidate, user) link's own draw
    fs = DeploymentEnergy(table, prio, ch, lam=0.5, fading_samples=3, generator=torch.Generator().manual_seed(2))
    draws = fs.fading[:, 0][:, dep[0]]  # [F, N, K]
    terms = []
    for f in range(3):
        u = uplink_rates(cand[dep[0]], users, 100.0, ch, draws[f])
        terms.append(-float(weighted_utility_mbps(u.rate_bps, w)) + 0.5 * float((10 * torch.log10(u.interference_w + 1e-12)).mean()))
    assert float(fs(dep)) == pytest.approx(sum(terms) / 3, rel=1e-5)


def test_fading_samples_make_j_a_function_of_the_set_of_positions():
    small = make_scenario(SMALL)
    _, ctx = condense(small, ChannelConfig(), GraphConfig(name="random", fading_samples=8, **FAST))
    energy = ctx.screened_energy
    dep = torch.tensor([[4, 17, 30]])
    perms = torch.tensor([[4, 17, 30], [30, 4, 17], [17, 30, 4], [30, 17, 4]])
    j = energy(perms)
    torch.testing.assert_close(j, energy(dep).expand(4))


def test_prescreens_by_hand():
    from rl_uav.condensation.prescreen import nominate, prescreen, single_uav_utility

    # 4 candidates, 3 users; loss rows: candidate, columns: user
    loss = torch.tensor([[100.0, 120.0, 130.0], [110.0, 100.0, 125.0], [130.0, 130.0, 100.0], [105.0, 105.0, 105.0]])
    weights = torch.tensor([4.0, 1.0, 1.0])
    # q = 1: user 0 -> c0 (4 votes), user 1 -> c1 (1), user 2 -> c2 (1); three candidates voted
    ids = nominate(loss, weights, 3, tie_break=torch.tensor([0.0, 1.0, 2.0, 3.0]))
    assert ids.tolist() == [0, 2, 1]  # c0 by votes, then c2 before c1 by the tie-break
    # 4 wanted: q grows to 2, and c3 (every user's second best) collects 6 votes
    assert nominate(loss, weights, 4, tie_break=torch.zeros(4)).tolist()[0] == 3
    # global: the N_cand best single-UAV utilities
    sc = make_scenario(SMALL)
    table = CandidateGainTable(torch.rand(50, 2, generator=torch.Generator().manual_seed(0)) * 1000, sc.users, 100.0, ChannelConfig())
    score = single_uav_utility(table, sc.priority, ChannelConfig())
    assert prescreen(table, sc.priority, ChannelConfig(), 10, "global").tolist() == score.argsort(descending=True)[:10].tolist()
    # nominate on the table is nominate on its snapshot-averaged loss with tier weights
    ref = nominate(table.loss_db.mean(0), torch.where(sc.priority, 4.0, 1.0), 10, score)
    assert prescreen(table, sc.priority, ChannelConfig(), 10, "nominate").tolist() == ref.tolist()


def _dense_connect(points, pool, hop_m):
    """The bridging search written the plain way (dense adjacency rebuilt per bridge, label
    propagation, breadth-first search over dense rows): the reference for the sparse one."""
    from rl_uav.condensation.graph import _straight_segment

    def adj_of(x):
        return (x.unsqueeze(1) - x.unsqueeze(0)).square().sum(-1) <= hop_m * hop_m * (1 + 1e-9)

    def labels_of(adj):
        m = adj.shape[0]
        labels = torch.arange(m)
        while True:
            new = torch.where(adj, labels.unsqueeze(0).expand(m, m), torch.full((m, m), m)).amin(1)
            if torch.equal(new, labels):
                return labels
            labels = new

    added = 0
    while True:
        labels = labels_of(adj_of(points))
        comps, counts = labels.unique(return_counts=True)
        if comps.numel() == 1:
            return points, added
        in_main = labels == comps[counts.argmax()]
        m = points.shape[0]
        nodes = torch.cat([points, pool])
        adj = adj_of(nodes)
        other = torch.zeros(nodes.shape[0], dtype=torch.bool)
        other[:m] = ~in_main
        parent = torch.full((nodes.shape[0],), -1)
        frontier = torch.zeros_like(other)
        frontier[:m] = in_main
        seen, bridge = frontier.clone(), None
        while frontier.any() and bridge is None:
            reach = adj[frontier].any(0) & ~seen
            src, new = torch.nonzero(frontier).squeeze(1), torch.nonzero(reach).squeeze(1)
            parent[new] = src[adj[src][:, new].float().argmax(0)]
            seen |= reach
            hits = torch.nonzero(reach & other).squeeze(1)
            if hits.numel():
                path, node = [], int(parent[hits[0]])
                while node >= m:
                    path.append(node)
                    node = int(parent[node])
                bridge = nodes[path]
            frontier = reach
        if bridge is None:
            bridge = _straight_segment(points[in_main], points[~in_main], hop_m)
        points = torch.cat([points, bridge])
        added += bridge.shape[0]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_sparse_bridging_equals_the_dense_search(seed):
    from rl_uav.condensation.graph import connect

    g = torch.Generator().manual_seed(seed)
    points, pool = torch.rand(120, 2, generator=g) * 2000, torch.rand(500, 2, generator=g) * 2000
    pool[:100, 1] = pool[:100, 1] * 0.05  # a dense strip and empty regions: pool paths and straight segments
    fast, added = connect(points, pool, 150.0)
    slow, added_slow = _dense_connect(points, pool, 150.0)
    assert added == added_slow > 0 and torch.equal(fast, slow)


def test_the_fast_stage_1_gives_the_paper_scenario_the_same_graph(monkeypatch):
    """Same seed, same J, same deployment and waypoints as stage 1 with the plain bridging search."""
    import rl_uav.condensation.graph as graph_module
    import rl_uav.physics.channel as channel_module

    sc, ch = make_scenario(ScenarioConfig(seed=0)), ChannelConfig()
    cfg = GraphConfig(cache_dir=None, compute_optimum=False)
    fast, _ = condense(sc, ch, cfg)
    monkeypatch.setattr(graph_module, "connect", _dense_connect)

    def plain_first_argmax(x):  # the association's first argmax as a product of the tie mask and the ranks
        n = x.shape[-2]
        top = x.amax(-2, keepdim=True)
        rank = torch.arange(n, 0, -1, dtype=x.dtype).unsqueeze(-1)
        return top.squeeze(-2), (n - ((x == top) * rank).amax(-2)).long()

    monkeypatch.setattr(channel_module, "first_argmax", plain_first_argmax)
    plain, _ = condense(sc, ch, cfg)
    assert fast.meta["energy"] == pytest.approx(plain.meta["energy"], rel=1e-6)
    assert torch.equal(fast.deployment, plain.deployment) and torch.equal(fast.waypoints, plain.waypoints)
    assert torch.equal(fast.neighbours, plain.neighbours) and fast.meta["bridging_added"] == plain.meta["bridging_added"]
