"""Tabular IQL: the Eq. 9 update by hand, the collision rule, and that it learns."""

import pytest
import torch
from tensordict import TensorDict

from rl_uav.condensation import GraphConfig, condense
from rl_uav.condensation.graph import neighbour_table
from rl_uav.experiment.configs import EvalConfig
from rl_uav.experiment.evaluation import policy_evaluation
from rl_uav.experiment.training import Task
from rl_uav.learners import IQL, EnvInfo, IQLConfig
from rl_uav.physics import CandidateGainTable, ChannelConfig, ScenarioConfig, make_scenario, tier_weights
from rl_uav.physics.channel import weighted_utility_mbps

# a line of three waypoints, 100 m apart, hop 150 m: 0 - 1 - 2 (plus hovering)
LINE = torch.tensor([[0.0, 0.0], [100.0, 0.0], [200.0, 0.0]])
NEIGHBOURS, MASK = neighbour_table(LINE, 150.0)


def test_toy_graph_table():
    assert NEIGHBOURS.tolist() == [[0, 1, 0], [1, 0, 2], [2, 1, 2]]
    assert MASK.tolist() == [[True, True, False], [True, True, True], [True, True, False]]


def transitions(steps, batch=1):
    """[B, T] TensorDict of one agent's (s, a, r, s', truncated) tuples; steps: list over t of lists over b."""
    def field(fn, dtype):
        return torch.tensor([[fn(steps[t][b]) for t in range(len(steps))] for b in range(batch)], dtype=dtype)

    s, a, r, s2, trunc = (field(lambda x, i=i: x[i], dt) for i, dt in enumerate([torch.long, torch.long, torch.float, torch.long, torch.bool]))
    b, t = s.shape
    slot = torch.arange(t).expand(b, t)
    agents = lambda w, sl: TensorDict({"waypoint": w.unsqueeze(-1), "slot": sl.view(b, t, 1, 1), "action_mask": MASK[w].unsqueeze(-2)}, batch_size=(b, t, 1))
    nxt_agents = agents(s2, slot + 1)
    nxt_agents["reward"] = r.view(b, t, 1, 1)
    cur = agents(s, slot)
    cur["action"] = a.unsqueeze(-1)
    nxt = TensorDict({"agents": nxt_agents, "terminated": torch.zeros(b, t, 1, dtype=torch.bool), "truncated": trunc.unsqueeze(-1)}, batch_size=(b, t))
    return TensorDict({"agents": cur, "next": nxt}, batch_size=(b, t))


INFO = EnvInfo(num_agents=1, num_waypoints=3, max_degree=3, horizon=3, deployment=None)
EPISODE = [[(0, 1, 10.0, 1, False)], [(1, 2, 20.0, 2, False)], [(2, 0, 30.0, 2, True)]]


def test_iql_update_equals_hand_computed_q_table():
    learner = IQL(IQLConfig(alpha=0.25, gamma=0.95), INFO, seed=0)
    learner.q[0, 2, 2] = 1000.0  # a padded (illegal) entry: must never enter the max
    learner.update(transitions(EPISODE))
    expected = torch.zeros(1, 3, 3)
    expected[0, 2, 2] = 1000.0
    expected[0, 0, 1] = 0.25 * 10  # 10 + 0.95 * max Q(1, .) = 10
    expected[0, 1, 2] = 0.25 * 20
    expected[0, 2, 0] = 0.25 * 30  # legal max of Q(2, .) is 0: the 1000 is masked
    torch.testing.assert_close(learner.q, expected)
    learner.update(transitions(EPISODE))
    expected[0, 0, 1] = 2.5 + 0.25 * (10 + 0.95 * 5.0 - 2.5)  # 5.5625
    expected[0, 1, 2] = 5.0 + 0.25 * (20 + 0.95 * 7.5 - 5.0)  # 10.53125
    expected[0, 2, 0] = 7.5 + 0.25 * (30 + 0.95 * 7.5 - 7.5)  # bootstraps past the time limit: 14.90625
    torch.testing.assert_close(learner.q, expected)
    assert float(expected[0, 0, 1]) == 5.5625 and float(expected[0, 2, 0]) == 14.90625


def test_colliding_updates_count_as_sequential_steps_to_the_mean_target():
    learner = IQL(IQLConfig(alpha=0.25, gamma=0.95), INFO, seed=0)
    learner.update(transitions([[(0, 1, 10.0, 1, False), (0, 1, 30.0, 1, False)]], batch=2))
    # k = 2 updates of Q(0, 1) towards the mean target 20: Q = (1 - 0.75^2) * 20
    assert float(learner.q[0, 0, 1]) == pytest.approx((1 - 0.75**2) * 20.0)
    assert int((learner.q != 0).sum()) == 1
    one = IQL(IQLConfig(), INFO, seed=0)
    one.update(transitions([[(0, 1, 20.0, 1, False)]]))
    one.update(transitions([[(0, 1, 20.0, 1, False)]]))
    assert float(one.q[0, 0, 1]) == pytest.approx(float(learner.q[0, 0, 1]))  # same as two in a row


def test_waypoint_time_state_ends_at_the_horizon():
    learner = IQL(IQLConfig(state="waypoint_time"), INFO, seed=0)
    assert learner.q.shape == (1, 3 * 4, 3)
    learner.q[0, 3 * 3 + 2, 0] = 50.0  # Q at (waypoint 2, slot 3): unreachable by bootstrap
    learner.update(transitions([[(2, 0, 30.0, 2, True)]]))
    assert float(learner.q[0, 2, 0]) == pytest.approx(0.25 * 30.0)


def test_epsilon_decays_linearly_and_exploration_stays_legal():
    learner = IQL(IQLConfig(eps_start=1.0, eps_end=0.1, eps_decay_episodes=100), INFO, seed=0)
    assert learner.set_progress(0)["epsilon"] == 1.0
    assert learner.set_progress(50)["epsilon"] == pytest.approx(0.55)
    assert learner.set_progress(500)["epsilon"] == pytest.approx(0.1)
    learner.epsilon = 1.0
    td = transitions([[(0, 1, 0.0, 1, False)]] * 1, batch=1)[:, 0]
    td = td.expand(2000).clone()
    td["agents", "waypoint"] = torch.randint(3, (2000, 1))
    td["agents", "action_mask"] = MASK[td["agents", "waypoint"]]
    out = learner.policy(td, explore=True)
    assert td["agents", "action_mask"].gather(-1, out["agents", "action"].unsqueeze(-1)).all()


@pytest.mark.parametrize("mode", ["slot", "episode"])
def test_online_iql_acts_on_the_updated_table_in_the_next_slot(mode):
    from rl_uav.condensation import WaypointGraph
    from rl_uav.envs import GraphEnv
    from rl_uav.experiment.configs import TrainConfig
    from rl_uav.experiment.loop import train

    # one UAV on the 3-waypoint line, 2 slots, greedy (epsilon 0), optimistic Q = 1e6:
    # slot 0 hovers (the first of equal maxima); its update lowers Q(0, hover) below
    # 1e6 (r + 0.95e6 < 1e6), so online the greedy action of slot 1 must be "move"
    sc = make_scenario(ScenarioConfig(num_users=10, seed=0, horizon=2, num_uavs=1))
    ch = ChannelConfig(fading="none")
    graph = WaypointGraph(LINE, NEIGHBOURS, MASK, 150.0)
    task = Task(sc, ch, graph)
    learner = IQL(IQLConfig(eps_start=0.0, eps_end=0.0, q_init=1e6, update=mode), task.env_info(), seed=0)
    env = GraphEnv(graph, sc, ch, batch_size=1, seed=0, fixed_start=torch.tensor([0]))
    train(learner, env, TrainConfig(episodes=1, num_envs=1, progress=False))
    hover, move = float(learner.q[0, 0, 0]), float(learner.q[0, 0, 1])
    assert hover < 1e6
    if mode == "slot":
        assert move < 1e6  # slot 1 acted on the table updated after slot 0
    else:
        assert move == 1e6  # policy frozen for the episode: slot 1 hovered again
        assert hover < 1e6 - 0.25 * 5e4  # two updates of Q(0, hover)


@pytest.mark.parametrize("scenario_seed", [0, 1, 2])
def test_single_uav_iql_ends_on_the_best_waypoint(scenario_seed):
    # one agent and static users: a stationary MDP whose optimal policy goes to the
    # waypoint of highest utility and hovers there; online IQL must find it. (With the
    # paper's alpha and gamma the top waypoints' Q differ by T0 - T1, ~0.2 % of Q, so it
    # takes ~1000 episodes on this 20-node graph: at 300-400 it still cycles.)
    from rl_uav.experiment.configs import TrainConfig
    from rl_uav.experiment.loop import train

    sc = make_scenario(ScenarioConfig(num_users=30, seed=scenario_seed, num_uavs=1, horizon=20))
    ch = ChannelConfig(fading="none")
    graph, _ = condense(sc, ch, GraphConfig(name="ra_qagc", n0=300, n_cand=40, m=20, i_max=200, chains=4, n_swap=1, cache_dir=None))
    task = Task(sc, ch, graph)
    learner = IQL(IQLConfig(eps_decay_episodes=1200), task.env_info(), seed=0)
    train(learner, task.env(16, seed=0), TrainConfig(episodes=1600, num_envs=16, progress=False))
    traj = policy_evaluation(task, learner, EvalConfig(fading_draws=1), seed=0)["trajectory"]
    table = CandidateGainTable(graph.waypoints, sc.users, sc.cfg.altitude_m, ch)
    utility = weighted_utility_mbps(table.uplink(torch.arange(graph.num_waypoints).unsqueeze(-1)).rate_bps, tier_weights(sc.priority, ch))
    best = int(utility.argmax())
    assert [row[0] for row in traj[-5:]] == [best] * 5, (traj[-5:], best)


def test_random_legal_is_torch_multinomials_draw_and_leaves_the_generator_where_multinomial_does():
    """random_legal writes out multinomial's one-sample draw (argmax p / q, q ~ Exp(1)): every
    committed tabular result depends on it drawing exactly what multinomial draws."""
    from rl_uav.learners.base import random_legal

    shapes = torch.Generator().manual_seed(3)
    for trial in range(40):
        rows, n, d = (int(torch.randint(1, 30, (1,), generator=shapes)), int(torch.randint(1, 4, (1,), generator=shapes)),
                      int(torch.randint(1, 30, (1,), generator=shapes)))
        mask = torch.rand(rows, n, d, generator=shapes) < 0.4
        mask[..., 0] = True  # hovering is legal everywhere
        ours, theirs = torch.Generator().manual_seed(trial), torch.Generator().manual_seed(trial)
        move = random_legal(mask, ours)
        expected = torch.multinomial(mask.reshape(-1, d).float(), 1, generator=theirs).view(rows, n)
        assert torch.equal(move, expected)
        assert bool(mask.gather(-1, move.unsqueeze(-1)).all())
        assert torch.equal(ours.get_state(), theirs.get_state())
