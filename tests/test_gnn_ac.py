"""The GNN actor-critic: symmetry of the network, legal moves, learning, any graph."""

import pytest
import torch

from tests.conftest import greedy_and_random_utility
from rl_uav.condensation import GraphConfig, condense
from rl_uav.experiment.configs import TrainConfig
from rl_uav.experiment.loop import train
from rl_uav.experiment.training import Task
from rl_uav.learners import GNNAC, GNNACConfig
from rl_uav.learners.gnn_ac import AGENT_IN


@pytest.fixture(scope="module")
def task(grid_task):
    return grid_task


def inputs(td):
    return [td.get(k) for k in AGENT_IN] + [td.get("users")]


def test_gnn_is_equivariant_in_the_uavs_and_invariant_to_the_order_of_users(task):
    learner = GNNAC(GNNACConfig(hidden=16), task.env_info(), seed=0)
    env = task.env(4, seed=0, **learner.env_options())
    td = env.rollout(3, break_when_any_done=False)[:, -1]  # states with moved UAVs
    actor, critic = learner.actor_net.module, learner.critic.module
    x = inputs(td)
    logits, value = actor(*x), critic(*x)
    uav_perm = torch.tensor([2, 0, 1])
    xp = [v[:, uav_perm] for v in x[:5]] + [x[5]]
    torch.testing.assert_close(actor(*xp), logits[:, uav_perm], rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(critic(*xp), value[:, uav_perm], rtol=1e-5, atol=1e-5)
    user_perm = torch.randperm(30, generator=torch.Generator().manual_seed(0))
    xu = [x[0], x[1], x[2][..., user_perm], x[3], x[4][..., user_perm], x[5][:, user_perm]]
    torch.testing.assert_close(actor(*xu), logits, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(critic(*xu), value, rtol=1e-5, atol=1e-5)
    assert torch.equal(value, value[:, :1].expand_as(value))  # one team value


def plain_candidates(gnn, position, slot, gain_db, nb_position, nb_gain_db, users):
    """The candidate embeddings written the obvious way: every link's features
    materialised, one query per candidate, one concatenation into ``cand_out``."""
    b, n, _ = position.shape
    uav, _ = gnn(position, slot, gain_db, nb_position, nb_gain_db, users, candidates=False)
    usr = gnn.user_in(users)
    keys, values = gnn.key(usr), gnn.value(usr)
    d = nb_position.shape[2]
    dist = (users[:, None, None, :, :2] - nb_position.unsqueeze(-2)).norm(dim=-1)
    edge = torch.stack([(nb_gain_db + 100.0) / 10.0, dist], -1)  # [B, N, D, K, 2]
    q = gnn.query_c(uav).unsqueeze(2).expand(b, n, d, -1)
    score = torch.einsum("bndh,bkh->bndk", q, keys) * gnn.scale + gnn.edge_score_c(edge).squeeze(-1)
    w = torch.softmax(score, -1)
    seen = torch.einsum("bndk,bkh->bndh", w, values) + gnn.edge_value_c(torch.einsum("bndk,bndkc->bndc", w, edge))
    team = ((uav.sum(1, keepdim=True) - uav) / (n - 1)).unsqueeze(2).expand(b, n, d, -1)
    return gnn.cand_out(torch.cat([uav.unsqueeze(2).expand(b, n, d, -1), seen, team, nb_position - position.unsqueeze(2)], -1))


def test_factored_candidate_attention_equals_the_plain_form(task):
    learner = GNNAC(GNNACConfig(hidden=16), task.env_info(), seed=0)
    env = task.env(4, seed=0, **learner.env_options())
    x = inputs(env.rollout(3, break_when_any_done=False)[:, -1])
    gnn = learner.actor_net.module.gnn
    with torch.no_grad():  # random weights, so every term counts (a zero bias would hide a dropped one)
        for p in gnn.parameters():
            p.normal_(0, 0.5)
    _, cand = gnn(*x)
    torch.testing.assert_close(cand, plain_candidates(gnn, *x), rtol=1e-4, atol=1e-4)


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


def test_the_same_actor_runs_on_a_condensed_graph_with_another_degree(task):
    learner = GNNAC(GNNACConfig(hidden=16), task.env_info(), seed=0)
    g, _ = condense(task.scenario, task.channel, GraphConfig(name="ra_qagc", n0=300, n_cand=40, m=20, i_max=100, chains=4, cache_dir=None))
    assert g.max_degree != task.graph.max_degree
    other = Task(task.scenario, task.channel, g)
    td = other.env(2, seed=0, **learner.env_options()).rollout(5, policy=learner.as_module(explore=True), break_when_any_done=False)
    assert td["agents", "logits"].shape[-1] == g.max_degree


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gnn_ac_learns_beyond_a_random_policy_on_a_tiny_scenario(task, seed):
    learner = GNNAC(GNNACConfig(hidden=32, lr=1e-3, entropy_coef=0.01, minibatch_size=80), task.env_info(), seed=seed)
    torch.manual_seed(seed)
    # 800 episodes: from 8 evaluation starts, 400 left seed 0 only 7 % above random (2.5x at 800)
    train(learner, task.env(8, seed, **learner.env_options()), TrainConfig(episodes=800, num_envs=8, progress=False))
    greedy, walked = greedy_and_random_utility(task, learner, seed)
    # margin: at least 25 % above the random policy's time-averaged utility from the same starts
    assert greedy > 1.25 * walked, (greedy, walked)
