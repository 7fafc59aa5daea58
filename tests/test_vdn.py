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


def test_two_uavs_on_one_waypoint_have_the_same_values_unless_they_read_agent_ids(task):
    """The shared Q network gives co-located UAVs the same values, so the same greedy move;
    one-hot agent ids (algo.agent_id) let it tell them apart."""
    env = task.env(4, seed=0, user_features=True)
    with torch.no_grad():
        td = env.rollout(3, break_when_any_done=False)[:, -1]
    for key in [("agents", k) for k in ("position", "slot", "action_mask", "user_gain_db", "neighbour_position", "neighbour_gain_db")]:
        td.get(key)[:, 1] = td.get(key)[:, 0]  # UAV 1 is where UAV 0 is, with the same moves and links
    for agent_id in (False, True):
        learner = VDN(VDNConfig(hidden=16, agent_id=agent_id), task.env_info(), seed=0)
        with torch.no_grad():
            values = learner.value_net(td.clone()).get(("agents", "action_value"))
        apart = (values[:, 0] - values[:, 1]).abs().amax()
        assert (apart > 1e-4) if agent_id else (apart <= 1e-6)


def test_without_gain_features_nothing_of_the_gain_table_reaches_the_network(task):
    """algo.gain_features=false (the feature-worth study): other gains, the same inputs; with
    the features on, the same change of gains changes them."""
    env = task.env(4, seed=0, user_features=True)
    with torch.no_grad():
        td = env.rollout(3, break_when_any_done=False)[:, -1]
    other = td.clone()
    for key in (("agents", "user_gain_db"), ("agents", "neighbour_gain_db")):
        other.set(key, other.get(key) + torch.randn_like(other.get(key)) * 10.0)
    for gain_features in (True, False):
        learner = VDN(VDNConfig(hidden=16, gain_features=gain_features), task.env_info(), seed=0)
        with torch.no_grad():
            a, b = (learner.features(x.clone()).get(("agents", "vdn_features")) for x in (td, other))
        assert a.shape == b.shape
        assert torch.equal(a, b) != gain_features


def test_qmix_team_value_rises_with_every_uavs_value_and_depends_on_the_state(task):
    learner = VDN(VDNConfig(hidden=16, mixer="qmix"), task.env_info(), seed=0)
    env = task.env(8, seed=0, **learner.env_options())
    with torch.no_grad():
        td = env.rollout(3, learner.as_module(explore=True), break_when_any_done=False)[:, -1]
        td = learner.q_net(td)
    local = td["agents", "chosen_action_value"].clone().requires_grad_(True)
    td.set(("agents", "chosen_action_value"), local)
    team = learner.mixer(td)["chosen_action_value"]
    (grad,) = torch.autograd.grad(team.sum(), local)
    assert (grad >= 0).all()  # monotonic: a UAV's greedy move is the team's
    assert not torch.allclose(grad, torch.ones_like(grad))  # not VDN's plain sum
    other = td.clone()
    other.set(("agents", "vdn_features"), td["agents", "vdn_features"].roll(1, 0))  # the same values in other states
    assert not torch.allclose(learner.mixer(other)["chosen_action_value"], team)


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


def test_n_step_transitions_sum_the_rewards_and_stop_at_the_episode_end(task):
    from tensordict import TensorDict

    learner = VDN(VDNConfig(hidden=16, gamma=0.5, n_step=3), task.env_info(), seed=0)
    assert learner.loss.value_estimator.gamma == 0.125  # the bootstrap after 3 rewards is discounted by gamma^3
    # two environments, five slots; environment 1's episode ends at slot 1 and a new one starts at slot 2
    reward = torch.tensor([[1.0, 2.0, 4.0, 8.0, 16.0], [3.0, 5.0, 7.0, 11.0, 13.0]])
    done = torch.zeros(2, 5, dtype=torch.bool)
    done[1, 1] = True
    emitted = []
    for t in range(5):
        step = TensorDict({"action": torch.full((2, 1), t), "next": {"reward": reward[:, t:t + 1], "done": done[:, t:t + 1],
                           "terminated": done[:, t:t + 1], "state": torch.full((2, 1), t + 1)}}, [2])
        out = learner.n_step_transition(step)
        assert (out is None) == (t < 2)  # a slot's transition is complete 2 slots later
        emitted += [out] if out is not None else []
    first, second, third = emitted
    assert first["action"].flatten().tolist() == [0, 0] and third["action"].flatten().tolist() == [2, 2]
    # environment 0: three rewards, the state 3 slots on
    assert first["next", "reward"][0].item() == 1 + 0.5 * 2 + 0.25 * 4 and first["next", "state"][0].item() == 3
    assert second["next", "reward"][0].item() == 2 + 0.5 * 4 + 0.25 * 8 and not second["next", "done"][0]
    # environment 1: cut at its episode's end (terminal there), nothing of the next episode added
    assert first["next", "reward"][1].item() == 3 + 0.5 * 5 and first["next", "state"][1].item() == 2 and first["next", "terminated"][1]
    assert second["next", "reward"][1].item() == 5 and second["next", "state"][1].item() == 2 and second["next", "done"][1]
    assert third["next", "reward"][1].item() == 7 + 0.5 * 11 + 0.25 * 13 and third["next", "state"][1].item() == 5
    assert not third["next", "done"][1]
    assert len(learner.pending) == 2  # slots 3 and 4 wait for theirs (and are in the checkpoint)
    restored = VDN(VDNConfig(hidden=16, gamma=0.5, n_step=3), task.env_info(), seed=0)
    restored.load_state_dict(learner.state_dict())
    assert len(restored.pending) == 2 and all((a == b).all() for a, b in zip(restored.pending, learner.pending))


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


def test_a_finished_run_scored_again_leaves_its_replay_buffer_on_disk_and_acts_the_same(task):
    """Resumed with nothing left to train, a replay learner loads its networks but not its
    buffer (what makes a rescore at N = 20 fit in memory); with episodes left it loads both."""
    from rl_uav.experiment.checkpoints import global_rng_state
    from rl_uav.experiment.configs import EvalConfig
    from rl_uav.experiment.evaluation import policy_evaluation

    def vdn():
        return VDN(VDNConfig(warmup_slots=2, batch_size=16, buffer_size=400), task.env_info(), 0)

    trained = vdn()
    env = task.env(4, 0, **trained.env_options())
    progress = train(trained, env, TrainConfig(episodes=8, num_envs=4, progress=False))
    state = {"learner": trained.state_dict(), "env_rng": env.rng.get_state(), "global_rng": global_rng_state(),
             "episodes": progress.episodes, "train_seconds": 0.0}
    assert len(trained.buffer) > 0
    ev = EvalConfig(fading_draws=2, starts=2)
    scored = vdn()
    train(scored, task.env(4, 0, **scored.env_options()), TrainConfig(episodes=8, num_envs=4, progress=False), resume_state=state)
    assert len(scored.buffer) == 0
    assert policy_evaluation(task, scored, ev, 3) == policy_evaluation(task, trained, ev, 3)
    continued = vdn()
    train(continued, task.env(4, 0, **continued.env_options()), TrainConfig(episodes=8, num_envs=4, progress=False),
          resume_state={**state, "episodes": 4})  # as if stopped half way: training goes on, from the stored buffer
    assert len(continued.buffer) >= len(trained.buffer)
