"""VDN: the team's value is the sum of the UAVs', it finds a joint optimum, it runs where the joint DQN cannot."""

import pytest
import torch

from tests.conftest import assert_targets_stop_at_the_horizon
from rl_uav.condensation import GraphConfig, condense
from rl_uav.errors import ConfigError
from rl_uav.experiment.configs import TrainConfig
from rl_uav.experiment.loop import train
from rl_uav.experiment.training import Task
from rl_uav.learners import DQN, VDN, DQNConfig, VDNConfig


@pytest.fixture(scope="module")
def task(grid_task):
    return grid_task


def test_the_team_value_is_the_sum_of_the_uavs_values(task):
    learner = VDN(VDNConfig(hidden=16), task.env_info(), seed=0)
    env = task.env(4, seed=0, **learner.env_options())
    with torch.no_grad():
        td = env.rollout(3, learner.as_module(explore=True), break_when_any_done=False)[:, -1]
        team = learner.team_value(td)
        mlp = learner.q_net[0].module
        by_hand = torch.zeros(4)
        for b in range(4):
            for n in range(task.scenario.cfg.num_uavs):  # each UAV's own network output, at its own move
                by_hand[b] += mlp(td["agents", "vdn_features"][b, n])[td["agents", "action"][b, n]]
    torch.testing.assert_close(team, by_hand)


def test_vdn_bootstraps_nothing_past_the_horizon(task):
    learner = VDN(VDNConfig(hidden=16, gamma=0.5, reward_scale=1.0), task.env_info(), seed=0)
    env = task.env(1, seed=0, **learner.env_options())
    with torch.no_grad():
        batch = env.rollout(env.horizon, learner.as_module(explore=True), break_when_any_done=False)
    stored = learner.transitions(batch.clone())
    with torch.no_grad():
        q = learner.team_value(stored)
        greedy_next = learner.q_net(stored["next"].clone())
        q_next = learner.mixer(greedy_next)["chosen_action_value"].squeeze(-1)  # the sum of the UAVs' legal maxima
    assert_targets_stop_at_the_horizon(learner, stored, q, q_next, env.horizon, gamma=0.5)


def test_vdn_runs_on_a_graph_whose_joint_action_space_the_dqn_refuses(task):
    g, _ = condense(task.scenario, task.channel, GraphConfig(name="grid", grid_spacing_m=70.0, cache_dir=None))  # D = 21
    wide = Task(task.scenario, task.channel, g)
    assert g.max_degree ** task.scenario.cfg.num_uavs > DQNConfig().max_joint_actions
    with pytest.raises(ConfigError, match="max_joint_actions"):
        DQN(DQNConfig(), wide.env_info(), seed=0)
    learner = VDN(VDNConfig(hidden=16, batch_size=16, warmup_slots=1), wide.env_info(), seed=0)
    learner.set_progress(0)  # epsilon 1: random legal moves (the environment refuses any other)
    train(learner, wide.env(4, 0, **learner.env_options()), TrainConfig(episodes=8, num_envs=4, progress=False))
    assert learner.slots_seen == 2 * task.scenario.cfg.horizon and len(learner.buffer) == 8 * task.scenario.cfg.horizon
    assert learner.q_net(learner.buffer.sample())["agents", "action_value"].shape[-1] == g.max_degree  # N x D outputs, not D^N


def test_vdn_reaches_the_joint_optimum_of_a_two_uav_toy(tmp_path):
    from rl_uav.physics import ChannelConfig, ScenarioConfig, make_scenario

    # two crowds of users (12 and 8) far apart: the best deployment puts one UAV over each
    g = torch.Generator().manual_seed(0)
    rows = ["x,y,priority"]
    for cx, cy, k in ((250, 250, 12), (750, 750, 8)):
        for i in range(k):
            x, y = (torch.tensor([cx, cy]) + 30 * torch.randn(2, generator=g)).tolist()
            rows.append(f"{x:.1f},{y:.1f},{int(i % 4 == 0)}")
    (tmp_path / "users.csv").write_text("\n".join(rows) + "\n")
    sc = make_scenario(ScenarioConfig(num_uavs=2, layout="csv", users_csv=str(tmp_path / "users.csv"), num_users=None, priority_ratio=None, horizon=8))
    ch = ChannelConfig(fading="none")
    graph, _ = condense(sc, ch, GraphConfig(name="grid", grid_spacing_m=500.0, cache_dir=None))
    toy = Task(sc, ch, graph)
    m = graph.num_waypoints
    pairs = torch.cartesian_prod(torch.arange(m), torch.arange(m))
    utility = toy.env(1, 0).slot_metrics(pairs, torch.ones(len(pairs), dtype=torch.long))[0]["utility"]
    top = utility.argsort(descending=True)
    best = pairs[top[0]].sort().values
    assert torch.equal(pairs[top[1]].sort().values, best) and utility[top[2]] < 0.97 * utility[top[0]]  # unique, by 3 %
    learner = VDN(VDNConfig(hidden=64, lr=1e-3, batch_size=64, buffer_size=5000, warmup_slots=2, update_every=1, updates_per_round=2,
                            eps_decay_episodes=400), toy.env_info(), seed=0)
    torch.manual_seed(0)
    train(learner, toy.env(8, 0, **learner.env_options()), TrainConfig(episodes=600, num_envs=8, progress=False))
    with torch.no_grad():  # greedy, from 16 random starts
        out = toy.env(16, 100, **learner.env_options()).rollout(8, learner.as_module(explore=False), break_when_any_done=False)
    final = out["next", "agents", "waypoint"][:, -1].sort(-1).values
    assert (final == best).all(-1).sum() >= 14, final.tolist()
