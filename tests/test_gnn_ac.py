"""The GNN actor-critic: symmetry of the network, legal moves, learning, any graph."""

import pytest
import torch

from tests.conftest import greedy_and_random_utility
from rl_uav.condensation import GraphConfig, condense
from rl_uav.experiment.configs import TrainConfig
from rl_uav.experiment.loop import train
from rl_uav.experiment.training import Task
from rl_uav.errors import ConfigError
from rl_uav.learners import GNNAC, GeneralistConfig, GeneralistGNNAC, GNNACConfig
from rl_uav.learners.deployment import FlyTowards
from rl_uav.learners.generalist import progress_towards, users_near
from rl_uav.learners.gnn_ac import AGENT_IN, GNNInputs, coverage_feature, others_best_gain_db


@pytest.fixture(scope="module")
def task(grid_task):
    return grid_task


def inputs(td):
    return [td.get(k) for k in AGENT_IN] + [td.get("users")]


def gnn_inputs(x):
    """:func:`inputs` (the actor's, in its keys' order) as the GNN's ``GNNInputs``."""
    return GNNInputs(*x[:4], x[7], *x[4:7])


def rows(env, slots=3):
    with torch.no_grad():
        return env.rollout(slots, break_when_any_done=False)


@pytest.mark.parametrize("coverage,global_view", [(False, False), (True, False), (True, True)])
def test_gnn_is_equivariant_in_the_uavs_and_invariant_to_the_order_of_users(task, coverage, global_view):
    learner = GeneralistGNNAC(GeneralistConfig(hidden=16, coverage=coverage, global_view=global_view), task.env_info(), seed=0)
    env = task.env(4, seed=0, **learner.env_options())
    td = rows(env)[:, -1]  # states with moved UAVs
    actor, critic = learner.actor_net.module, learner.critic.module
    x = inputs(td)

    def critic_of(x):  # the critic reads no candidate moves
        return critic(*x[:4], x[7])

    logits, value = actor(*x), critic_of(x)
    uav_perm = torch.tensor([2, 0, 1])
    xp = [v[:, uav_perm] for v in x[:7]] + [x[7]]
    torch.testing.assert_close(actor(*xp), logits[:, uav_perm], rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(critic_of(xp), value[:, uav_perm], rtol=1e-5, atol=1e-5)
    user_perm = torch.randperm(30, generator=torch.Generator().manual_seed(0))
    xu = [x[0], x[1], x[2], x[3][..., user_perm], x[4], x[5], x[6][..., user_perm], x[7][:, user_perm]]
    torch.testing.assert_close(actor(*xu), logits, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(critic_of(xu), value, rtol=1e-5, atol=1e-5)
    assert torch.equal(value, value[:, :1].expand_as(value))  # one team value


def test_two_uavs_on_one_waypoint_score_alike_unless_the_actor_reads_agent_ids(task):
    """Why greedy iGCVis can end with its UAVs stacked: the shared actor gives co-located UAVs
    the same logits, so the same argmax, forever. One-hot agent ids (algo.agent_id) part them."""
    env = task.env(4, seed=0, user_features=True)
    x = inputs(rows(env)[:, -1])
    stacked = [v.clone() for v in x]
    for i in range(7):  # UAV 1 is where UAV 0 is, with the same moves and links
        stacked[i][:, 1] = stacked[i][:, 0]
    for agent_id in (False, True):
        learner = GNNAC(GNNACConfig(hidden=16, agent_id=agent_id), task.env_info(), seed=0)
        with torch.no_grad():
            logits = learner.actor_net.module(*stacked)
        apart = (logits[:, 0] - logits[:, 1]).abs().amax()
        if agent_id:
            assert apart > 1e-4  # (the output layer's gain is 0.01: logits are small at the start)
        else:
            assert apart <= 1e-6


def plain_forward(gnn, position, slot, waypoint, gain_db, neighbours, nb_position, nb_gain_db, users):
    """The GNN written the obvious way: the user tower on every row, every waypoint's view
    computed for every UAV and move that looks from it with its links materialised, one
    concatenation into each first layer. Returns (uav [B, N, H], candidates [B, N, D, H])."""
    b, n, _ = position.shape
    usr = gnn.user_in(users)
    keys, values = gnn.key(usr), gnn.value(usr)  # [B, K, H]
    # coverage: for UAV i and user k, the best gain of the UAVs other than i, by masking i out
    not_me = (~torch.eye(n, dtype=torch.bool)).view(1, n, n, 1)
    others_best = gain_db.unsqueeze(1).masked_fill(~not_me, float("-inf")).amax(2)  # [B, N (me), K]

    def view(pos, gain, others):  # pos [B, R, 2], gain and others [B, R, K]: the view from each of R waypoints
        emb = gnn.waypoint_in(pos)
        dist = (users[:, None, :, :2] - pos.unsqueeze(-2)).norm(dim=-1)
        features = [(gain + 100.0) / 10.0, dist]
        if gnn.coverage:
            features.append(((gain - others) / 10.0).clamp(0.0, 3.0))
        edge = torch.stack(features, -1)  # [B, R, K, 2 or 3]
        score = torch.einsum("brh,bkh->brk", gnn.query_w(emb), keys) * gnn.scale + gnn.edge_score(edge).squeeze(-1)
        w = torch.softmax(score, -1)
        seen = torch.einsum("brk,bkh->brh", w, values) + gnn.edge_value(torch.einsum("brk,brkc->brc", w, edge))
        return gnn.norm(emb + seen)

    here = view(position, gain_db, others_best)
    d = nb_position.shape[2]
    others_of_move = others_best.unsqueeze(2).expand(b, n, d, -1).reshape(b, n * d, -1)
    cand = view(nb_position.reshape(b, n * d, 2), nb_gain_db.reshape(b, n * d, -1), others_of_move).view(b, n, d, -1)
    uav = gnn.uav_in(torch.cat([position, slot.float() / gnn.horizon], -1)) + here
    pair = torch.cat([uav.unsqueeze(2).expand(b, n, n, -1), uav.unsqueeze(1).expand(b, n, n, -1), position.unsqueeze(1) - position.unsqueeze(2)], -1)
    others = ~torch.eye(n, dtype=torch.bool)
    uav = uav + (gnn.uav_uav(pair) * others.view(1, n, n, 1)).sum(2) / (n - 1)
    team = (uav.sum(1, keepdim=True) - uav) / (n - 1)
    move = nb_position - position.unsqueeze(2)
    longest = move.norm(dim=-1).amax(-1).clamp_min(1e-6)
    grow = lambda t: t.unsqueeze(2).expand(b, n, d, -1)  # noqa: E731
    x = torch.cat([grow(uav), cand, cand - grow(here), grow(team), move / longest[..., None, None]], -1)
    return uav, torch.tanh(gnn.cand_out(x))


def several_snapshots(x):
    """The inputs with every third row seeing other users (as moving users do)."""
    users = x[7].clone()
    users[::3, :, :2] = torch.rand_like(users[::3, :, :2])
    return [*x[:7], users]


@pytest.mark.parametrize("coverage", [False, True])
def test_the_fast_gnn_forward_equals_the_plain_one(task, coverage):
    learner = GNNAC(GNNACConfig(hidden=16, coverage=coverage), task.env_info(), seed=0)
    env = task.env(6, seed=0, **learner.env_options())
    x = inputs(rows(env).reshape(-1))  # 18 rows, one snapshot of users
    gnn = learner.actor_net.module.gnn
    with torch.no_grad():  # random weights, so every term counts (a zero bias would hide a dropped one)
        for p in gnn.parameters():
            p.normal_(0, 0.5)
    for xs in (x, several_snapshots(x)):
        out = {}
        for name, forward in (("fast", gnn), ("plain", lambda *a: plain_forward(gnn, *a))):
            gnn.zero_grad()
            uav, cand = forward(*xs) if name == "plain" else forward(gnn_inputs(xs))
            (uav.square().sum() + cand.square().sum()).backward()
            out[name] = (uav.detach(), cand.detach(), [p.grad.clone() for p in gnn.parameters()])
        torch.testing.assert_close(out["fast"][0], out["plain"][0], rtol=1e-4, atol=1e-5)
        torch.testing.assert_close(out["fast"][1], out["plain"][1], rtol=1e-4, atol=1e-5)
        for a, b in zip(out["fast"][2], out["plain"][2], strict=True):
            torch.testing.assert_close(a, b, rtol=1e-3, atol=1e-4)


def test_the_coverage_feature_is_the_gain_above_the_best_other_uav():
    # 3 UAVs, 3 users: user 0 has a tie between UAVs 0 and 1, user 2 a unique best (UAV 2)
    gain_db = torch.tensor([[[-90.0, -100.0, -95.0],
                             [-90.0, -80.0, -120.0],
                             [-110.0, -85.0, -70.0]]])
    others = others_best_gain_db(gain_db)
    expected = torch.tensor([[[-90.0, -80.0, -70.0],    # UAV 0: the others' best per user
                              [-90.0, -85.0, -70.0],    # UAV 1 (its own -80 is left out)
                              [-90.0, -80.0, -95.0]]])  # UAV 2
    assert torch.equal(others, expected)
    # a tied user is nobody's to take over; the gain above the others is in 10 dB, capped at 3
    excess = coverage_feature(gain_db, others)
    assert torch.equal(excess, torch.tensor([[[0.0, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 2.5]]]))
    assert torch.equal(coverage_feature(torch.tensor([-60.0]), torch.tensor([-200.0])), torch.tensor([3.0]))
    # one UAV has no others: every user counts as fully its own
    alone = others_best_gain_db(gain_db[:, :1])
    assert torch.isneginf(alone).all() and torch.equal(coverage_feature(gain_db[:, :1], alone), torch.full((1, 1, 3), 3.0))


def test_the_critic_bootstraps_nothing_past_the_horizon(task):
    # the learner sees the slot: the state after the last slot is terminal, so the last
    # slot's value target is its reward alone, although the critic values that state
    learner = GNNAC(GNNACConfig(hidden=16, gae_lambda=0.0), task.env_info(), seed=0)
    env = task.env(4, seed=0, **learner.env_options())
    with torch.no_grad():
        batch = env.rollout(env.horizon, learner.as_module(explore=True), break_when_any_done=False)
    assert batch["next", "done"][:, -1].all() and not batch["next", "terminated"].any()  # the env: a time limit
    learner.gae(batch)
    reward, target = batch["next", "agents", "reward"], batch["agents", "value_target"]
    with torch.no_grad():
        v_next = learner.critic(batch["next"][:, -1].clone())["agents", "state_value"]
    assert (v_next.abs() > 0.1).all()  # bootstrapping past the horizon would change the target
    torch.testing.assert_close(target[:, -1], reward[:, -1])
    # and inside the episode it does bootstrap (lambda = 0: one-step TD targets)
    v_2 = learner.critic(batch["next"][:, 2].clone())["agents", "state_value"]
    torch.testing.assert_close(target[:, 2], reward[:, 2] + 0.95 * v_2.detach())


def test_exploring_actor_never_takes_an_illegal_move(task):
    from torchrl.collectors import Collector

    learner = GNNAC(GNNACConfig(hidden=16), task.env_info(), seed=0)
    env = task.env(50, seed=1, **learner.env_options())
    collector = Collector(env, learner.as_module(explore=True), frames_per_batch=50 * 70, total_frames=-1, auto_register_policy_transforms=False)
    batch = next(iter(collector))
    collector.shutdown()
    moves = batch["agents", "action"]
    assert moves.numel() >= 10_000
    assert batch["agents", "action_mask"].gather(-1, moves.unsqueeze(-1)).all()
    logp = batch["agents", "action_log_prob"]
    assert torch.isfinite(logp).all() and (logp <= 0).all()


@pytest.mark.parametrize("global_view", [False, True])
def test_the_same_actor_runs_on_a_condensed_graph_with_another_degree(task, global_view):
    g, _ = condense(task.scenario, task.channel, GraphConfig(name="ra_qagc", n0=300, n_cand=40, m=20, i_max=100, chains=4, cache_dir=None))
    assert g.max_degree != task.graph.max_degree
    other = Task(task.scenario, task.channel, g)
    # with the global view the map is the graph's own waypoints, so the network is built for the graph
    learner = GeneralistGNNAC(GeneralistConfig(hidden=16, global_view=global_view), (other if global_view else task).env_info(), seed=0)
    with torch.no_grad():
        td = other.env(2, seed=0, **learner.env_options()).rollout(5, policy=learner.as_module(explore=True), break_when_any_done=False)
    assert td["agents", "logits"].shape[-1] == g.max_degree
    assert torch.isfinite(td["agents", "logits"]).all()


def test_the_map_counts_users_and_priority_users_near_each_waypoint():
    # 2 waypoints, 4 users at distances 0.05, 0.15, 0.25, 0.5 (x the area's side) of waypoint 0,
    # users 1 and 3 priority; waypoint 1 has user 3 at 0.05 and the rest beyond 0.3
    dist = torch.tensor([[[0.05, 0.15, 0.25, 0.5], [0.45, 0.35, 0.6, 0.05]]])
    prio = torch.tensor([[0.0, 1.0, 0.0, 1.0]])
    near = users_near(dist, prio)  # radii 0.1, 0.2, 0.3: users, then priority users
    torch.testing.assert_close(near[0, 0], torch.tensor([0.25, 0.5, 0.75, 0.0, 0.25, 0.25]))
    torch.testing.assert_close(near[0, 1], torch.tensor([0.25, 0.25, 0.25, 0.25, 0.25, 0.25]))


def test_a_move_progresses_by_how_much_closer_it_brings_the_uav_to_where_it_attends():
    # one UAV at the origin; moves: hover, 0.1 east, 0.1 north, 0.1 west; map: (1, 0) and (0, 1)
    position = torch.zeros(1, 1, 2)
    nb = torch.tensor([[[[0.0, 0.0], [0.1, 0.0], [0.0, 0.1], [-0.1, 0.0]]]])
    xy = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    side = (1.0 - (1.0 + 0.01) ** 0.5) / 0.1  # a move at right angles to the target: a little farther
    east = progress_towards(torch.tensor([[[1.0, 0.0]]]), position, nb, xy)
    torch.testing.assert_close(east[0, 0], torch.tensor([0.0, 1.0, side, -1.0]))
    halves = progress_towards(torch.tensor([[[0.5, 0.5]]]), position, nb, xy)
    torch.testing.assert_close(halves[0, 0], torch.tensor([0.0, 0.5 * (1.0 + side), 0.5 * (1.0 + side), 0.5 * (side - 1.0)]))


def test_the_global_view_needs_the_waypoint_positions(task):
    from dataclasses import replace

    with pytest.raises(ConfigError, match="algo.global_view"):
        GeneralistGNNAC(GeneralistConfig(hidden=16, global_view=True), replace(task.env_info(), waypoint_position=None), seed=0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gnn_ac_learns_beyond_a_random_policy_on_a_tiny_scenario(task, seed):
    learner = GNNAC(GNNACConfig(hidden=32, lr=1e-3, anneal_episodes=800, minibatch_size=80), task.env_info(), seed=seed)
    torch.manual_seed(seed)
    # 800 episodes: from 8 evaluation starts, 400 left seed 0 only 7 % above random (2.5x at 800)
    train(learner, task.env(8, seed, **learner.env_options()), TrainConfig(episodes=800, num_envs=8, progress=False))
    greedy, walked = greedy_and_random_utility(task, learner, seed)
    # margin: at least 25 % above the random policy's time-averaged utility from the same starts
    assert greedy > 1.25 * walked, (greedy, walked)


def test_the_kickstart_loss_adds_the_teachers_cross_entropy_on_ppos_own_pass_and_pulls_the_policy_to_the_teacher(task):
    from torchrl.objectives import ClipPPOLoss

    from rl_uav.learners.generalist import KickstartPPOLoss, move_cross_entropy

    cfg = GeneralistConfig(hidden=16, teacher="static_best", teacher_coef=5.0, teacher_episodes=10**6, minibatch_size=40)
    learner = GeneralistGNNAC(cfg, task.env_info(), seed=0)
    assert isinstance(learner.loss, KickstartPPOLoss) and isinstance(learner.loss, ClipPPOLoss)
    assert type(GeneralistGNNAC(GeneralistConfig(hidden=16), task.env_info(), seed=0).loss) is ClipPPOLoss  # no teacher: PPO's alone
    env = task.env(4, seed=0, **learner.env_options())
    with torch.no_grad():
        batch = env.rollout(env.horizon, learner.as_module(explore=True), break_when_any_done=False)
    learner.gae(batch)
    mb = batch.reshape(-1)[:20]
    # the loss's teacher term, read from the logits of PPO's pass, is the weighted cross-entropy of a
    # pass of its own, with its gradient; the loss keeps nothing of the pass once it returns
    params = list(learner.actor_net.parameters())
    out = learner.loss(mb)
    assert learner.loss._policy_pass is None
    own_logits = learner.actor_net(mb.select(*learner.actor_net.in_keys).clone())["agents", "logits"]
    own, agreement = move_cross_entropy(own_logits, mb["agents", "action_mask"], mb["agents", "teacher_moves"])
    torch.testing.assert_close(out["loss_teacher"], 5.0 * own)
    torch.testing.assert_close(out["teacher_cross_entropy"], own.detach())
    assert float(out["teacher_agreement"]) == pytest.approx(agreement)
    for a, b in zip(torch.autograd.grad(out["loss_teacher"], params, allow_unused=True), torch.autograd.grad(5.0 * own, params, allow_unused=True)):
        assert (a is None) == (b is None) and (a is None or torch.allclose(a, b, atol=1e-6))
    # the set's cross-entropy: -log of the probability the policy gives the teacher's moves
    log_p = own_logits.masked_fill(~mb["agents", "action_mask"], float("-inf")).log_softmax(-1)
    by_hand = -torch.stack([log_p[r, i][mb["agents", "teacher_moves"][r, i]].exp().sum().log() for r in range(20) for i in range(3)]).mean()
    torch.testing.assert_close(own, by_hand)
    learner.loss.teacher_weight = 0.0  # after teacher_episodes: PPO's terms alone
    assert "loss_teacher" not in learner.loss(mb).keys()

    def agreement(learner):  # how often the greedy policy takes the teacher's move in its own states
        with torch.no_grad():
            td = task.env(8, seed=5, **learner.env_options()).rollout(10, learner.as_module(explore=False), break_when_any_done=False)
        return float(td["agents", "teacher_moves"].gather(-1, td["agents", "action"].unsqueeze(-1)).float().mean())

    tc = TrainConfig(episodes=96, num_envs=8, progress=False)
    fast = dict(hidden=16, minibatch_size=40, lr=1e-2)  # a large step: the labels' pull shows in 48 gradient steps
    taught = GeneralistGNNAC(GeneralistConfig(**fast, teacher="static_best", teacher_coef=5.0, teacher_episodes=10**6), task.env_info(), seed=0)
    train(taught, task.env(8, 0, **taught.env_options()), tc)
    alone = GeneralistGNNAC(GeneralistConfig(**fast), task.env_info(), seed=0)
    train(alone, task.env(8, 0, **alone.env_options()), tc)
    alone.cfg.teacher = "static_best"  # only to have the evaluation env label its states
    assert agreement(taught) > 0.35 and agreement(taught) > agreement(alone) + 0.25, (agreement(taught), agreement(alone))  # 0.47 and 0.06 here
    # the weight falls linearly to 0 at teacher_episodes, then PPO alone trains
    sched = GeneralistGNNAC(GeneralistConfig(teacher="static_best", teacher_coef=2.0, teacher_episodes=100), task.env_info(), seed=0)
    assert [sched.set_progress(e)["teacher_weight"] for e in (0, 50, 100, 200)] == [2.0, 1.0, 0.0, 0.0]
    assert sched.loss.teacher_weight == 0.0
    assert "teacher_weight" not in alone.set_progress(0) or alone.cfg.teacher == "static_best"


def test_fly_towards_takes_a_fewest_hop_move_nearest_the_target_and_hovers_there(task):
    info = task.env_info()
    hops, xy = info.hops, info.waypoint_position
    env = task.env(16, seed=3, user_features=True)
    td = rows(env, slots=2)[:, -1]
    targets = torch.randint(0, info.num_waypoints, (16, 3), generator=torch.Generator().manual_seed(0))
    targets[0] = td["agents", "waypoint"][0]  # the first environment's UAVs are at their targets
    td.set(("agents", "target"), targets)
    move = FlyTowards(hops, xy)(td.clone())["agents", "action"]
    nb, mask, here = td["agents", "neighbours"], td["agents", "action_mask"], td["agents", "waypoint"]
    assert mask.gather(-1, move.unsqueeze(-1)).all()
    to = nb.gather(-1, move.unsqueeze(-1)).squeeze(-1)  # the waypoint each UAV moves to
    assert torch.equal(to[0], here[0])  # at the target: hover
    left, before = hops[to, targets], hops[here, targets]
    assert torch.equal(left, (before - 1).clamp_min(0))  # one hop closer, every UAV
    # of the moves one hop closer, the one nearest the target in the plane
    for b in range(16):
        for n in range(3):
            closer = [int(nb[b, n, d]) for d in range(nb.shape[-1]) if mask[b, n, d] and hops[nb[b, n, d], targets[b, n]] == left[b, n]]
            dist = [float((xy[w] - xy[targets[b, n]]).norm()) for w in closer]
            assert float((xy[to[b, n]] - xy[targets[b, n]]).norm()) == pytest.approx(min(dist))
    # on the 100 m grid a UAV at a corner heads for the opposite corner diagonally
    corner, far = int(xy.sum(-1).argmin()), int(xy.sum(-1).argmax())
    assert hops[corner, far] == 9


def deployment_learner(task, **kw):
    cfg = GeneralistConfig(hidden=16, action="deployment", deployment_layers=1, **kw)
    return GeneralistGNNAC(cfg, task.env_info(), seed=0)


def test_the_deployment_actor_picks_distinct_waypoints_and_flies_them_by_fewest_hops(task):
    import itertools

    from torchrl.collectors import Collector

    learner = deployment_learner(task)
    env = task.env(8, seed=1, **learner.env_options())
    collector = Collector(env, learner.as_module(explore=True), frames_per_batch=8 * 10, total_frames=-1, auto_register_policy_transforms=False)
    batch = next(iter(collector)).reshape(-1)
    collector.shutdown()
    picks, target, move = batch["agents", "deployment_pick"], batch["agents", "target"], batch["agents", "action"]
    assert picks.shape == (80, 3) and picks.max() < 100
    assert all(len(set(row.tolist())) == 3 for row in picks)  # a deployment: three distinct waypoints
    assert picks.unique().numel() > 50  # near-uniform over the map at first
    # every UAV heads for one of the picks, the fleet for all of them, with the fewest total hops
    assert torch.equal(target.sort(-1).values, picks.sort(-1).values)
    hops, here = task.env_info().hops, batch["agents", "waypoint"]
    for r in range(0, 80, 7):
        best = min(sum(int(hops[here[r, i], picks[r, p[i]]]) for i in range(3)) for p in itertools.permutations(range(3)))
        assert sum(int(hops[here[r, i], target[r, i]]) for i in range(3)) == best
    assert batch["agents", "action_mask"].gather(-1, move.unsqueeze(-1)).all()
    to = batch["agents", "neighbours"].gather(-1, move.unsqueeze(-1)).squeeze(-1)
    assert torch.equal(hops[to, target], (hops[here, target] - 1).clamp_min(0))
    # the sampled picks' log-probabilities are what PPO's pass (each pick given those before it) gives them
    logits = learner.actor_net(batch.select(*learner.actor_net.in_keys))["agents", "deployment_logits"]
    torch.testing.assert_close(batch["agents", "action_log_prob"], torch.distributions.Categorical(logits=logits).log_prob(picks))
    for q in range(3):  # and no pick can take a waypoint picked before it
        assert torch.isinf(logits[:, q].gather(-1, picks[:, :q])).all()
    # greedy: the best waypoint left, pick after pick, the same all episode (it reads only the users)
    with torch.no_grad():
        td = env.rollout(4, learner.as_module(explore=False), break_when_any_done=False)
    greedy = td["agents", "deployment_pick"]
    assert torch.equal(greedy, greedy[:, :1].expand_as(greedy))
    logits = learner.actor_net(td.select(*learner.actor_net.in_keys))["agents", "deployment_logits"]
    assert torch.equal(logits.argmax(-1), greedy)


def test_the_deployment_reads_the_users_as_a_set_and_the_picks_so_far_as_a_set(task):
    learner = deployment_learner(task)
    head = learner.actor_net.module
    for p in head.parameters():  # weights large enough that the picks matter
        torch.nn.init.normal_(p, 0, 0.3)
    env = task.env(4, seed=0, **learner.env_options())
    users = env.reset()["users"]
    picks = torch.tensor([[5, 40, 77], [12, 13, 90], [0, 99, 50], [64, 3, 21]])
    logits = head(users, picks)
    user_perm = torch.randperm(30, generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(head(users[:, user_perm], picks), logits, rtol=1e-5, atol=1e-5)
    # the third pick sees the first two as a set: in either order, the same logits
    swapped = picks[:, [1, 0, 2]]
    torch.testing.assert_close(head(users, swapped)[:, 2], logits[:, 2], rtol=1e-5, atol=1e-5)
    encoded, layout = head.encode(users)
    torch.testing.assert_close(head.next_pick(encoded, layout, picks[:, [1, 0]]), head.next_pick(encoded, layout, picks[:, :2]), rtol=1e-5, atol=1e-5)
    # the picks so far change the next one (the conditioning is live), and rows of one layout share its encoder
    assert not torch.allclose(logits[:, 1], logits[:, 0].masked_fill(torch.isinf(logits[:, 1]), float("-inf")))
    same = head(users[:1].expand(4, -1, -1), picks)
    torch.testing.assert_close(same[0], logits[0])


def test_the_deployment_teachers_term_is_the_cross_entropy_to_its_waypoints_left(task):
    from rl_uav.learners.deployment import deployment_cross_entropy, teacher_forced

    logits = torch.randn(2, 3, 6, generator=torch.Generator().manual_seed(0))
    picks = torch.tensor([[4, 1, 0], [2, 5, 3]])
    teacher = torch.tensor([[1, 2, 3], [3, 2, 5]])
    ce, agreement = deployment_cross_entropy(logits, picks, teacher)
    by_hand, hits = [], []
    for r in range(2):
        for q in range(3):
            left = [w for w in teacher[r].tolist() if w not in picks[r, :q].tolist()]
            log_p = logits[r, q].log_softmax(-1)
            by_hand.append(-sum(log_p[w] for w in left) / len(left))
            hits.append(int(logits[r, q].argmax()) in left)
    torch.testing.assert_close(ce, torch.stack(by_hand).mean())
    assert agreement == pytest.approx(sum(hits) / 6)
    forced = teacher_forced(teacher.repeat(50, 1), torch.Generator().manual_seed(0))
    assert torch.equal(forced.sort(-1).values, teacher.repeat(50, 1).sort(-1).values)  # the teacher's set ...
    assert len({tuple(row) for row in forced[::2].tolist()}) > 1  # ... in random orders


def test_the_deployment_actor_learns_the_teachers_deployment(task):
    from rl_uav.learners.deployment import deployment_cross_entropy

    learner = deployment_learner(task, teacher="static_best", teacher_coef=5.0, teacher_episodes=10**6, teacher_epochs=2, minibatch_size=40, lr=1e-2)
    env = task.env(4, seed=0, **learner.env_options())
    with torch.no_grad():
        batch = env.rollout(env.horizon, learner.as_module(explore=True), break_when_any_done=False)
    mb = batch.reshape(-1)[:20]
    teacher = mb["agents", "teacher_target"]

    def cross_entropy():  # every pick, given the teacher's waypoints before it
        inputs = mb.select(*learner.actor_net.in_keys).clone()
        inputs.set(("agents", "deployment_pick"), teacher)
        with torch.no_grad():
            return deployment_cross_entropy(learner.actor_net(inputs)["agents", "deployment_logits"], teacher, teacher)[0]

    before = float(cross_entropy())
    assert before == pytest.approx(torch.tensor([100.0, 99.0, 98.0]).log().mean().item(), rel=0.02)  # near-uniform start
    for _ in range(8):
        learner.update(batch.clone())
    assert float(cross_entropy()) < 0.8 * before


def test_the_teacher_replay_keeps_each_layout_once_with_its_label_and_resumes_exactly(task):
    import copy

    kw = dict(teacher="static_best", teacher_episodes=10**6, teacher_epochs=1, minibatch_size=40, teacher_replay=6, teacher_replay_batch=5)
    learner = deployment_learner(task, **kw)
    env = task.env(4, seed=0, resample=True, **learner.env_options())

    def batch():
        with torch.no_grad():
            return env.rollout(env.horizon, learner.as_module(explore=True), break_when_any_done=False)

    def layouts(td):  # each episode's users and the teacher's deployment of them, as sets
        return [(u, set(t.tolist())) for u, t in zip(td["users"][:, 0], td["agents", "teacher_target"][:, 0])]

    def stored():
        rows = learner.layouts[:len(learner.layouts)]
        return [(u, set(t.tolist())) for u, t in zip(rows["users"], rows["agents", "teacher_target"])]

    def holds(rows, layout):
        return any(torch.equal(u, layout[0]) and t == layout[1] for u, t in rows)

    first = batch()
    learner.update(first.clone())
    assert len(learner.layouts) == 4  # one row per episode's layout, not one per slot
    assert all(holds(stored(), layout) for layout in layouts(first))
    second = batch()
    learner.update(second.clone())
    assert len(learner.layouts) == 6  # at most teacher_replay: the newest are kept
    assert all(holds(stored(), layout) for layout in layouts(second))
    assert sum(holds(stored(), layout) for layout in layouts(first)) == 2
    # the replay is in the checkpoint: a restored learner takes the same teacher-forced steps, one without it does not
    state = copy.deepcopy(learner.state_dict())
    resumed, without = deployment_learner(task, **kw), deployment_learner(task, **kw)
    resumed.load_state_dict(copy.deepcopy(state))
    without.load_state_dict({k: v for k, v in copy.deepcopy(state).items() if k != "teacher_replay"})
    third = batch()
    for one in (learner, resumed, without):
        one.update(third.clone())
    params = [torch.cat([p.detach().flatten() for p in one.actor_net.parameters()]) for one in (learner, resumed, without)]
    assert torch.equal(params[0], params[1])
    assert not torch.equal(params[0], params[2])


def test_deployment_actions_need_a_neighbour_table_and_waypoints_and_take_no_map_layers(task):
    from dataclasses import replace

    with pytest.raises(ConfigError, match="algo.deployment_layers"):
        GeneralistConfig(action="deployment", deployment_layers=0).validate()
    with pytest.raises(ConfigError, match="algo.teacher_replay"):  # the replay's labels are deployments, taught in teacher-forced passes
        GeneralistConfig(action="move", teacher="static_best", teacher_epochs=1, teacher_replay=10).validate()
    with pytest.raises(ConfigError, match="algo.teacher_replay"):
        GeneralistConfig(action="deployment", teacher="static_best", teacher_replay=10).validate()
    with pytest.raises(ConfigError, match=r"^algo.action must be one of move, deployment"):  # (target measured no lift: removed)
        GeneralistConfig(action="target").validate()
    with pytest.raises(ConfigError, match="algo.action"):
        GeneralistGNNAC(GeneralistConfig(hidden=16, action="deployment"), replace(task.env_info(), neighbours=None), seed=0)
    with pytest.raises(ConfigError, match="algo.action"):
        GeneralistGNNAC(GeneralistConfig(hidden=16, action="deployment"), replace(task.env_info(), waypoint_position=None), seed=0)


def test_the_generalist_with_its_options_off_is_the_per_layout_baseline(task):
    """The generalist extends the baseline: with its defaults, the same network, the same updates."""
    learners = [GNNAC(GNNACConfig(hidden=16, minibatch_size=40, coverage=True), task.env_info(), seed=3),
                GeneralistGNNAC(GeneralistConfig(hidden=16, minibatch_size=40, coverage=True), task.env_info(), seed=3)]
    assert learners[0].env_options() == {"user_features": True} and learners[1].env_options() == {"user_features": True, "teacher": None}
    env = task.env(4, seed=0, user_features=True)
    with torch.no_grad():
        batch = env.rollout(env.horizon, learners[0].as_module(explore=True), break_when_any_done=False)
    stats = [one.update(batch.clone()) for one in learners]
    assert stats[0] == stats[1]
    params = [torch.cat([p.detach().flatten() for p in one.actor_params + one.critic_params]) for one in learners]
    assert torch.equal(params[0], params[1])


def test_an_update_returns_ppos_diagnostics_and_training_logs_them(task):
    """Approximate KL, clip fraction, explained variance, entropy and gradient norms, averaged over the
    update's gradient steps. On the batch's own first pass the policy is the one that collected it:
    KL and clip fraction are 0; after more epochs at a large step they are not."""
    from rl_uav.learners.gnn_ac import PPO_DIAGNOSTICS

    env = task.env(4, seed=0, user_features=True)
    one_pass = GNNAC(GNNACConfig(hidden=16, epochs=1, minibatch_size=4 * env.horizon), task.env_info(), seed=0)
    with torch.no_grad():
        batch = env.rollout(env.horizon, one_pass.as_module(explore=True), break_when_any_done=False)
    stats = one_pass.update(batch.clone())
    assert set(PPO_DIAGNOSTICS) <= set(stats) and all(isinstance(v, float) for v in stats.values())
    assert stats["kl_approx"] == 0.0 and stats["clip_fraction"] == 0.0
    assert stats["grad_norm"] > 0 and stats["critic_grad_norm"] > 0 and 0 < stats["entropy"] <= torch.tensor(9.0).log()
    # explained variance is 1 - Var(target - value) / Var(target) of the critic on the minibatch
    fresh = GNNAC(GNNACConfig(hidden=16, epochs=1, minibatch_size=4 * env.horizon), task.env_info(), seed=0)
    td = fresh.gae(batch.clone()).reshape(-1)
    with torch.no_grad():
        value = fresh.critic(td.select(*fresh.critic.in_keys).clone())["agents", "state_value"]
    target = td["agents", "value_target"]
    by_hand = (1 - (target - value).var(0, correction=0) / (target.var(0, correction=0) + torch.finfo(target.dtype).eps)).mean()
    assert fresh.update(batch.clone())["explained_variance"] == pytest.approx(float(by_hand), abs=1e-5)
    many = GNNAC(GNNACConfig(hidden=16, epochs=8, minibatch_size=10, lr=1e-2), task.env_info(), seed=0)
    stats = many.update(batch.clone())
    assert stats["clip_fraction"] > 0 and stats["kl_approx"] != 0.0

    class Recorder:
        def __init__(self):
            self.names = set()

        def log_scalar(self, name, value, step):
            self.names.add(name)

    recorder = Recorder()
    train(one_pass, task.env(4, 0, **one_pass.env_options()), TrainConfig(episodes=4, num_envs=4, progress=False), logger=recorder)
    assert {f"train/{k}" for k in PPO_DIAGNOSTICS} <= recorder.names
