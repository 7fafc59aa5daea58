"""GraphEnv: specs, masks, transitions, seeding."""

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from rl_uav.condensation import CONDENSERS, GraphConfig, condense
from rl_uav.condensation.graph import adjacency
from rl_uav.envs import GraphEnv
from rl_uav.experiment.training import Task
from rl_uav.learners import IQL, IQLConfig
from rl_uav.physics import ChannelConfig, ScenarioConfig, make_scenario

SMALL = dict(n0=300, n_cand=40, m=20, i_max=100, chains=4, cache_dir=None)


@pytest.fixture(scope="module")
def scenario():
    return make_scenario(ScenarioConfig(num_users=30, seed=1, horizon=12))


@pytest.fixture(scope="module")
def graphs(scenario):
    return {name: condense(scenario, ChannelConfig(), GraphConfig(name=name, **SMALL))[0] for name in CONDENSERS}


@pytest.mark.parametrize("batch", [1, 5])
@pytest.mark.parametrize("name", list(CONDENSERS))
def test_check_env_specs_every_condenser(name, batch, graphs, scenario):
    env = GraphEnv(graphs[name], scenario, ChannelConfig(), batch_size=batch, seed=0)
    check_env_specs(env)
    td = env.rollout(3)
    assert td.batch_size == (batch, 3)
    assert td["agents"].batch_size == (batch, 3, scenario.cfg.num_uavs)
    assert td["next", "agents", "reward"].shape == (batch, 3, scenario.cfg.num_uavs, 1)


def test_random_moves_are_legal_and_follow_edges(graphs, scenario):
    g = graphs["ra_qagc"]
    env = GraphEnv(g, scenario, ChannelConfig(), batch_size=100, seed=0)
    torch.manual_seed(0)
    td = env.rollout(100, break_when_any_done=False)  # 10^4 env steps with random legal actions
    before, after = td["agents", "waypoint"], td["next", "agents", "waypoint"]
    action, mask = td["agents", "action"], td["agents", "action_mask"]
    assert mask.gather(-1, action.unsqueeze(-1)).all()  # no illegal move taken
    adj = adjacency(g.waypoints, g.hop_m)
    assert adj[before, after].all()  # the next waypoint is always a neighbour of the last
    # within an episode the next state is the next observation's state
    same_episode = ~td["next", "done"].squeeze(-1)[:, :-1]
    assert torch.equal(after[:, :-1][same_episode], before[:, 1:][same_episode])


def test_illegal_action_is_refused(graphs, scenario):
    g = graphs["random"]
    # by default an illegal move hovers (tests/test_env_standard.py); a policy held to the mask asks for raise
    env = GraphEnv(g, scenario, ChannelConfig(), batch_size=1, seed=0, illegal_action="raise")
    td = env.reset()
    bad = (~td["agents", "action_mask"]).float().argmax(-1)
    if not (~td["agents", "action_mask"]).any():
        pytest.skip("every waypoint of this graph has full degree")
    td["agents", "action"] = bad
    with pytest.raises(ValueError, match="action_mask"):
        env.step(td)


def test_reward_is_the_weighted_utility_recomputed_from_positions_and_done_at_horizon(graphs, scenario):
    from rl_uav.physics import tier_weights, uplink_rates, weighted_utility_mbps

    ch = ChannelConfig(fading="none")
    g = graphs["ra_qagc"]
    env = GraphEnv(g, scenario, ch, batch_size=2, seed=3)
    torch.manual_seed(0)
    td = env.rollout(scenario.cfg.horizon, break_when_any_done=False)
    reward = td["next", "agents", "reward"]
    assert torch.equal(reward, reward[..., :1, :].expand_as(reward))  # one global reward
    # independently: free-position physics at the waypoints the UAVs moved to
    xy = g.waypoints[td["next", "agents", "waypoint"]]  # [2, T, N, 2]
    up = uplink_rates(xy, scenario.users[0], scenario.cfg.altitude_m, ch)
    expect = weighted_utility_mbps(up.rate_bps, tier_weights(scenario.priority, ch))
    torch.testing.assert_close(reward[..., 0, 0], expect, rtol=1e-5, atol=1e-4)
    torch.testing.assert_close(td["next", "total_mbps"].squeeze(-1), up.rate_bps.sum(-1) * 1e-6, rtol=1e-5, atol=1e-4)
    done = td["next", "done"].squeeze(-1)
    assert done[:, -1].all() and not done[:, :-1].any()
    assert (td["next", "truncated"] == td["next", "done"]).all()
    assert td["next", "per_user_mbps"].shape == (2, scenario.cfg.horizon, scenario.num_users)


def test_seeded_rollouts_are_reproducible(graphs, scenario):
    task = Task(scenario, ChannelConfig(), graphs["ra_qagc"])

    def roll(seed):
        learner = IQL(IQLConfig(), task.env_info(), seed)
        return task.env(4, seed).rollout(10, policy=learner.as_module(explore=True), break_when_any_done=False)

    a, b, c = roll(7), roll(7), roll(8)
    assert torch.equal(a["next", "utility"], b["next", "utility"])
    assert torch.equal(a["agents", "waypoint"], b["agents", "waypoint"])
    assert not torch.equal(a["next", "utility"], c["next", "utility"])


def test_moving_users_reward_is_recomputed_from_each_slot_s_snapshot():
    from rl_uav.learners import Static, StaticConfig
    from rl_uav.physics import tier_weights, uplink_rates, weighted_utility_mbps

    sc = make_scenario(ScenarioConfig(num_users=30, seed=1, horizon=10, mobility="hotspot_cycle"))
    ch = ChannelConfig(fading="none")
    g, _ = condense(sc, ch, GraphConfig(name="random", **SMALL))
    env = GraphEnv(g, sc, ch, batch_size=1, seed=0, fixed_start=g.deployment)
    learner = Static(StaticConfig(), Task(sc, ch, g).env_info(), 0)
    td = env.rollout(10, policy=learner.as_module(False))
    assert (td["agents", "waypoint"] == g.deployment).all()  # hovering
    # the step into slot t+1 is scored on user snapshot (t+1) mod T, users where they are then
    xy = g.waypoints[g.deployment]
    w = tier_weights(sc.priority, ch)
    expect = torch.stack([weighted_utility_mbps(uplink_rates(xy, sc.users[(t + 1) % 10], 100.0, ch).rate_bps, w) for t in range(10)])
    torch.testing.assert_close(td["next", "utility"].view(10), expect, rtol=1e-5, atol=1e-4)


def test_difference_reward_is_t_minus_t_without_the_uav_recomputed_from_positions():
    from rl_uav.condensation import WaypointGraph
    from rl_uav.condensation.graph import neighbour_table
    from rl_uav.physics import tier_weights, uplink_rates, weighted_utility_mbps

    sc = make_scenario(ScenarioConfig(num_users=25, seed=4, horizon=6))
    ch = ChannelConfig(fading="none")
    pts = torch.tensor([[200.0, 200.0], [300.0, 200.0], [700.0, 650.0], [800.0, 650.0], [450.0, 450.0], [550.0, 450.0]])
    nb, mk = neighbour_table(pts, 150.0)
    g = WaypointGraph(pts, nb, mk, 150.0)
    # waypoints 0, 2, 2: UAVs 1 and 2 are exact duplicates
    env = GraphEnv(g, sc, ch, batch_size=2, seed=0, fixed_start=torch.tensor([0, 2, 2]), reward="difference")
    td = env.reset()
    td["agents", "action"] = torch.zeros(2, 3, dtype=torch.long)  # hover
    reward = env.step(td)["next", "agents", "reward"].squeeze(-1)  # [2, 3]
    w = tier_weights(sc.priority, ch)

    def utility(xy):
        return float(weighted_utility_mbps(uplink_rates(xy, sc.users[0], 100.0, ch).rate_bps, w))

    xy = pts[[0, 2, 2]]
    t_all = utility(xy)
    expected = [t_all - utility(xy[[j for j in range(3) if j != n]]) for n in range(3)]
    torch.testing.assert_close(reward[0], torch.tensor(expected), rtol=1e-5, atol=1e-4)
    assert reward[0, 1] == 0 and reward[0, 2] == 0  # a co-located duplicate earns nothing
    assert reward[0, 0] > 0
    # with one UAV the difference is T itself (nobody else serves)
    one = make_scenario(ScenarioConfig(num_users=25, seed=4, horizon=6, num_uavs=1))
    env1 = GraphEnv(g, one, ch, batch_size=1, seed=0, fixed_start=torch.tensor([4]), reward="difference")
    td1 = env1.reset()
    td1["agents", "action"] = torch.zeros(1, 1, dtype=torch.long)
    out = env1.step(td1)["next"]
    torch.testing.assert_close(out["agents", "reward"].view(1), out["utility"].view(1))


def test_difference_reward_keeps_t_as_the_potential():
    # a unilateral move changes the mover's difference reward and T by the same amount
    sc = make_scenario(ScenarioConfig(num_users=30, seed=1, horizon=12))
    g, _ = condense(sc, ChannelConfig(), GraphConfig(name="ra_qagc", **SMALL))
    env = GraphEnv(g, sc, ChannelConfig(fading="none"), batch_size=1, seed=0, reward="difference")
    wp = torch.tensor([[0, 5, 9]])
    moved = wp.clone()
    moved[0, 1] = int(g.neighbours[5][g.mask[5]][-1])
    metrics_a, r_a = env.slot_metrics(wp, torch.zeros(1, dtype=torch.long))
    metrics_b, r_b = env.slot_metrics(moved, torch.zeros(1, dtype=torch.long))
    torch.testing.assert_close(r_b[0, 1] - r_a[0, 1], metrics_b["utility"][0] - metrics_a["utility"][0], rtol=1e-4, atol=1e-3)


def test_reward_option_is_checked():
    sc = make_scenario(ScenarioConfig(num_users=10, seed=1, horizon=3))
    g, _ = condense(sc, ChannelConfig(), GraphConfig(name="random", **SMALL))
    with pytest.raises(ValueError, match="algo.reward must be one of global, difference"):
        GraphEnv(g, sc, ChannelConfig(), reward="local")


def test_wrapped_and_batched_envs_pass_check_env_specs_with_the_mask_transform(graphs, scenario):
    from torchrl.envs import ParallelEnv, SerialEnv, TransformedEnv

    from rl_uav.envs import masked

    g = graphs["kmeans"]

    def make():
        return GraphEnv(g, scenario, ChannelConfig(), batch_size=2, seed=0)

    for env in (masked(make()), masked(TransformedEnv(make())), masked(SerialEnv(2, make))):
        torch.manual_seed(0)
        check_env_specs(env)
        td = env.rollout(40, break_when_any_done=False)  # random actions from the wrapper's spec
        assert td["agents", "action_mask"].gather(-1, td["agents", "action"].unsqueeze(-1)).all()
    par = masked(ParallelEnv(2, make))
    try:
        check_env_specs(par)
    finally:
        par.close()


def test_a_collector_with_the_mask_reading_random_policy_takes_only_legal_moves(graphs, scenario):
    from torchrl.collectors import Collector

    from rl_uav.learners import RandomLegalPolicy

    g = graphs["ra_qagc"]
    env = GraphEnv(g, scenario, ChannelConfig(), batch_size=50, seed=0)
    collector = Collector(env, RandomLegalPolicy(seed=1), frames_per_batch=50 * 100, total_frames=-1, auto_register_policy_transforms=False)
    batch = next(iter(collector))  # 10^4 steps
    collector.shutdown()
    assert batch.numel() == 5000
    assert batch["agents", "action_mask"].gather(-1, batch["agents", "action"].unsqueeze(-1)).all()
    adj = adjacency(g.waypoints, g.hop_m)
    assert adj[batch["agents", "waypoint"], batch["next", "agents", "waypoint"]].all()


def test_user_features_are_the_gain_table_in_db(graphs, scenario):
    from rl_uav.physics import path_loss_db

    g = graphs["ra_qagc"]
    env = GraphEnv(g, scenario, ChannelConfig(), batch_size=3, seed=0, user_features=True)
    check_env_specs(env)
    td = env.rollout(4, break_when_any_done=False)
    wp = td["next", "agents", "waypoint"][:, -1]  # [3, N]
    gain_db = td["next", "agents", "user_gain_db"][:, -1]  # [3, N, K]
    torch.testing.assert_close(gain_db, -path_loss_db(g.waypoints[wp], scenario.users[0], 100.0, ChannelConfig()), rtol=1e-5, atol=1e-3)
    nb = td["next", "agents", "neighbour_gain_db"][:, -1]  # [3, N, D, K]; move 0 is hovering
    torch.testing.assert_close(nb[:, :, 0], gain_db)
    far = g.neighbours[wp][..., -1]  # the last listed move of every UAV
    torch.testing.assert_close(nb[:, :, -1], -path_loss_db(g.waypoints[far], scenario.users[0], 100.0, ChannelConfig()), rtol=1e-5, atol=1e-3)
    torch.testing.assert_close(td["next", "agents", "neighbour_position"][:, -1], g.waypoints[g.neighbours[wp]] / scenario.cfg.area_m)
    users = td["next", "users"][:, -1]
    torch.testing.assert_close(users[0, :, :2], scenario.users[0] / scenario.cfg.area_m)
    assert torch.equal(users[0, :, 2].bool(), scenario.priority)
    assert "user_gain_db" not in GraphEnv(g, scenario, ChannelConfig()).reset()["agents"].keys()


def test_resampled_layouts_differ_per_episode_and_environment_and_repeat_per_seed():
    from rl_uav.physics import draw_layouts
    from rl_uav.physics.channel import path_loss_db

    sc = make_scenario(ScenarioConfig(num_users=30, seed=2, horizon=3, resample="episode"))
    ch = ChannelConfig(fading="none")
    g, _ = condense(sc, ch, GraphConfig(name="grid", grid_spacing_m=100.0, cache_dir=None))

    def episodes(seed, count=3):
        env = GraphEnv(g, sc, ch, batch_size=4, seed=seed, user_features=True, resample=True)
        out = []
        for _ in range(count):
            td = env.rollout(3, break_when_any_done=False)
            users = td["users"][:, 0, :, :2] * sc.cfg.area_m  # [B, K, 2] at each episode's first slot
            assert torch.equal(td["users"][:, -1], td["users"][:, 0])  # static within the episode
            # the reward and the gain observations are of these users, not the scenario's
            wp = td["agents", "waypoint"][:, 0]
            expect = -path_loss_db(g.waypoints[wp], users.unsqueeze(1).expand(-1, 3, -1, -1)[:, 0], sc.cfg.altitude_m, ch)
            torch.testing.assert_close(td["agents", "user_gain_db"][:, 0], expect, rtol=1e-4, atol=1e-3)
            out.append(users)
        return torch.stack(out)  # [episodes, B, K, 2]

    a, b, c = episodes(0), episodes(0), episodes(1)
    assert torch.equal(a, b) and not torch.equal(a, c)  # reproducible per seed
    assert not torch.equal(a[0], a[1]) and not torch.equal(a[0, 0], a[0, 1])  # a fresh layout per episode and environment
    assert not torch.equal(a[0, 0], sc.users[0])
    # each drawn layout is make_scenario's for its seed, its users ordered so the tiers are the scenario's
    seeds = torch.tensor([5, 6])
    drawn = draw_layouts(sc, seeds)
    for i, s in enumerate(seeds.tolist()):
        ref = make_scenario(ScenarioConfig(num_users=30, seed=s, horizon=3))
        for tier in (True, False):
            mine = drawn[i][sc.priority == tier]
            theirs = ref.users[0][ref.priority == tier]
            assert torch.equal(mine, theirs)


def test_resample_is_refused_for_moving_users_in_one_line():
    from rl_uav.errors import ConfigError

    with pytest.raises(ConfigError, match="scenario.resample is episode"):
        ScenarioConfig(resample="episode", mobility="migration", user_speed_mps=10.0).validate()


def test_the_evaluation_rollout_equals_torchrl_rollout_on_the_keys_it_keeps(grid_task):
    """``lean_rollout`` drops the observations slot by slot; it must make the same draws
    (the fading stream and a policy sampling from the global stream) and give the same
    slot metrics and waypoints as ``env.rollout``."""
    from tensordict.nn import TensorDictModuleBase

    from rl_uav.experiment.evaluation import EVAL_KEYS, lean_rollout
    from rl_uav.experiment.training import Task
    from rl_uav.learners.base import random_legal
    from rl_uav.physics import ChannelConfig

    class GlobalStreamPolicy(TensorDictModuleBase):
        in_keys, out_keys = [("agents", "action_mask")], [("agents", "action")]

        def forward(self, td):
            td.set(("agents", "action"), random_legal(td.get(("agents", "action_mask")), None))
            return td

    faded = Task(grid_task.scenario, ChannelConfig(), grid_task.graph)  # Rayleigh: the env draws every slot
    runs = []
    for lean in (False, True):
        env = faded.env(3, seed=11, user_features=True)
        torch.manual_seed(5)
        steps = faded.scenario.cfg.horizon
        td = lean_rollout(env, GlobalStreamPolicy(), steps) if lean else env.rollout(steps, GlobalStreamPolicy(), break_when_any_done=False)
        runs.append(td)
    full, lean = runs
    assert set(lean.keys(True, True)) == set(EVAL_KEYS) and lean.batch_size == full.batch_size == (3, steps)
    assert ("agents", "neighbour_gain_db") in full.keys(True, True)
    for key in EVAL_KEYS:
        assert torch.equal(lean.get(key), full.get(key)), key
    assert full["next", "agents", "waypoint"][:, 1:].ne(full["next", "agents", "waypoint"][:, :1]).any()  # the UAVs moved
