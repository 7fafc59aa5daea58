"""MAPPO and IPPO (TorchRL's multi-agent recipe): observation, critics, legal moves, resume, learning."""

import json
from dataclasses import replace

import pytest
import torch

from tests.conftest import greedy_and_random_utility
from rl_uav.errors import ConfigError
from rl_uav.experiment.checkpoints import load_checkpoint
from rl_uav.experiment.configs import EvalConfig, TrainConfig
from rl_uav.experiment.evaluation import policy_evaluation
from rl_uav.experiment.loop import train
from rl_uav.learners import LEARNERS
from rl_uav.envs.graph_env import flat_observation
from rl_uav.learners.mappo import MAPPO, MAPPOConfig

SMALL = dict(hidden=16, minibatch_size=40)


@pytest.fixture(scope="module")
def task(grid_task):
    return grid_task


def states(task, learner, batch=4, slots=3):
    with torch.no_grad():
        return task.env(batch, seed=0, **learner.env_options()).rollout(slots, learner.as_module(explore=True), break_when_any_done=False)


def observe(td, task):
    """The env's observation of an edited state (what the networks read is that key)."""
    td["agents", "observation"] = flat_observation(td["agents", "position"], td["agents", "slot"], task.scenario.cfg.horizon, td["agents", "action_mask"])


@pytest.mark.parametrize("agent_id", [False, True])
def test_the_observation_is_position_slot_over_horizon_and_the_mask_as_floats(task, agent_id):
    learner = MAPPO(MAPPOConfig(agent_id=agent_id, **SMALL), task.env_info(), seed=0)
    td = states(task, learner)[:, -1]
    obs = flat_observation(td["agents", "position"], td["agents", "slot"], task.scenario.cfg.horizon, td["agents", "action_mask"])
    assert torch.equal(td["agents", "observation"], obs)  # the env's key is that layout
    d = task.graph.max_degree
    assert obs.dtype == torch.float32 and obs.shape == (4, 3, 3 + d)
    torch.testing.assert_close(obs[..., :2], td["agents", "position"])
    torch.testing.assert_close(obs[..., 2], torch.full((4, 3), 2 / 10))  # the third slot of 10
    assert torch.equal(obs[..., 3:], td["agents", "action_mask"].float())
    seen = td["agents", "policy_input"]  # what the networks read: the observation, then the UAV's one-hot with algo.agent_id
    assert torch.equal(seen[..., :3 + d], obs)
    if agent_id:
        assert torch.equal(seen[..., 3 + d:], torch.eye(3).expand(4, 3, 3))
    else:
        assert seen.shape[-1] == 3 + d


@pytest.mark.parametrize("centralised", [True, False])
def test_the_ippo_critic_sees_only_its_uav_and_the_mappo_critic_every_uav(task, centralised):
    learner = MAPPO(MAPPOConfig(centralised_critic=centralised, **SMALL), task.env_info(), seed=0)
    td = states(task, learner)[:, -1].clone()
    moved = td.clone()
    moved["agents", "position"][:, 1] = 1.0 - moved["agents", "position"][:, 1]  # UAV 1 elsewhere
    observe(moved, task)
    with torch.no_grad():
        value = learner.critic(td.clone())["agents", "state_value"]
        value_moved = learner.critic(moved)["agents", "state_value"]
    others = [0, 2]
    assert (value_moved[:, 1] - value[:, 1]).abs().amax() > 1e-5  # UAV 1's value reads UAV 1
    changed = (value_moved[:, others] - value[:, others]).abs().amax()
    if centralised:  # one team value of all observations, the same for every UAV
        assert changed > 1e-5
        assert torch.equal(value, value[:, :1].expand_as(value))
    else:
        assert changed == 0


def test_the_actor_is_decentralised_and_shared_unless_told_otherwise_or_reading_agent_ids(task):
    td = states(task, MAPPO(MAPPOConfig(**SMALL), task.env_info(), seed=0))[:, -1].clone()
    stacked = td.clone()
    for key in ("position", "slot", "action_mask"):  # UAV 1 observes what UAV 0 does
        stacked["agents", key][:, 1] = stacked["agents", key][:, 0]
    observe(stacked, task)
    for share, agent_id in ((True, False), (False, False), (True, True)):
        learner = MAPPO(MAPPOConfig(share_params=share, agent_id=agent_id, **SMALL), task.env_info(), seed=0)
        net = learner.actor_net  # the observation and the MLP: the logits
        with torch.no_grad():
            logits = net(stacked.clone())["agents", "logits"]
            moved = stacked.clone()
            moved["agents", "position"][:, 2] = 1.0 - moved["agents", "position"][:, 2]
            observe(moved, task)
            logits_moved = net(moved)["agents", "logits"]
        assert not torch.equal(logits_moved[:, 2], logits[:, 2])  # UAV 2's own logits read its move
        assert torch.equal(logits_moved[:, :2], logits[:, :2])  # no UAV's logits read another's observation
        apart = (logits[:, 0] - logits[:, 1]).abs().amax()
        # one shared actor gives two UAVs that observe the same the same moves, forever
        assert (apart == 0) if share and not agent_id else (apart > 1e-4)


def test_exploring_and_greedy_moves_are_legal_and_greedy_is_the_best_legal_logit(task):
    from torchrl.collectors import Collector

    learner = MAPPO(MAPPOConfig(**SMALL), task.env_info(), seed=0)
    env = task.env(50, seed=1, **learner.env_options())
    collector = Collector(env, learner.as_module(explore=True), frames_per_batch=50 * 70, total_frames=-1, auto_register_policy_transforms=False)
    batch = next(iter(collector))
    collector.shutdown()
    moves, mask = batch["agents", "action"], batch["agents", "action_mask"]
    assert moves.numel() >= 10_000 and mask.gather(-1, moves.unsqueeze(-1)).all()
    assert (~mask).any()  # some moves were illegal to take
    logp = batch["agents", "action_log_prob"]
    assert torch.isfinite(logp).all() and (logp <= 0).all()
    # a move illegal somewhere is made every state's best logit (the output bias: size D, the hidden layers' 16)
    illegal = int((~mask).flatten(0, -2).any(0).nonzero()[0])
    with torch.no_grad():  # greedy: the best legal logit, on every state of the batch
        next(p for p in learner.actor_net.parameters() if p.shape == (task.graph.max_degree,))[illegal] += 10.0
        td = batch.reshape(-1).exclude("next", ("agents", "action"), ("agents", "logits"))
        greedy = learner.policy(td.clone(), explore=False)["agents", "action"]
        logits = learner.actor_net(td.clone())["agents", "logits"]
    best = logits.masked_fill(~td["agents", "action_mask"], float("-inf")).argmax(-1)
    assert torch.equal(greedy, best)
    assert (logits.argmax(-1) != best).any()  # somewhere the best logit is an illegal move: the mask decided


def test_the_value_target_bootstraps_nothing_past_the_horizon(task):
    learner = MAPPO(MAPPOConfig(gae_lambda=0.0, **SMALL), task.env_info(), seed=0)
    env = task.env(4, seed=0, **learner.env_options())
    with torch.no_grad():
        batch = env.rollout(env.horizon, learner.as_module(explore=True), break_when_any_done=False)
    assert batch["next", "done"][:, -1].all() and not batch["next", "terminated"].any()  # the env: a time limit
    learner.targets(batch)
    reward, target = batch["next", "agents", "reward"], batch["agents", "value_target"]
    with torch.no_grad():
        v_last = learner.critic(batch["next"][:, -1].clone())["agents", "state_value"]
        v_2 = learner.critic(batch["next"][:, 2].clone())["agents", "state_value"]
    assert (v_last.abs() > 1e-3).all()  # bootstrapping past the horizon would change the last target
    torch.testing.assert_close(target[:, -1], reward[:, -1])
    torch.testing.assert_close(target[:, 2], reward[:, 2] + 0.95 * v_2)  # inside: one-step TD (lambda = 0)


def test_the_value_target_at_lambda_one_is_the_discounted_return_over_the_slots(task):
    """GAE runs along the slots of each UAV (not along the UAVs): at lambda = 1 the first slot's
    target is the episode's discounted return."""
    learner = MAPPO(MAPPOConfig(gamma=0.9, gae_lambda=1.0, **SMALL), task.env_info(), seed=0)
    with torch.no_grad():
        batch = task.env(4, seed=0, **learner.env_options()).rollout(10, learner.as_module(explore=True), break_when_any_done=False)
    learner.targets(batch)
    reward = batch["next", "agents", "reward"]  # [B, T, N, 1], scaled by algo.reward_scale
    discounted = (reward * (0.9 ** torch.arange(10.0)).view(1, 10, 1, 1)).sum(1)
    torch.testing.assert_close(batch["agents", "value_target"][:, 0], discounted)


def test_update_logs_the_ppo_diagnostics(task):
    learner = MAPPO(MAPPOConfig(**SMALL), task.env_info(), seed=0)
    with torch.no_grad():
        batch = task.env(4, seed=0, **learner.env_options()).rollout(10, learner.as_module(explore=True), break_when_any_done=False)
    stats = learner.update(batch)
    for key in ("kl_approx", "clip_fraction", "explained_variance", "entropy", "grad_norm", "loss_objective", "loss_critic"):
        assert key in stats and torch.isfinite(torch.tensor(stats[key])), key
    assert 0 <= stats["clip_fraction"] <= 1 and stats["grad_norm"] > 0
    assert 0 < stats["entropy"] <= torch.log(torch.tensor(float(task.graph.max_degree)))


def run_for(task, episodes, ckpt=None, resume_state=None, **cfg):
    learner = MAPPO(MAPPOConfig(**{**SMALL, **cfg}), task.env_info(), seed=0)
    torch.manual_seed(0)  # as train_and_evaluate seeds the process
    env = task.env(4, 0, **learner.env_options())
    train(learner, env, TrainConfig(episodes=episodes, num_envs=4, checkpoint_every=8, progress=False), ckpt=ckpt, resume_state=resume_state)
    return learner


@pytest.mark.parametrize("centralised", [True, False])
def test_a_resumed_run_equals_an_unbroken_one(task, tmp_path, centralised):
    ckpt = tmp_path / "last.pt"
    unbroken = run_for(task, 24, centralised_critic=centralised)
    run_for(task, 12, ckpt=ckpt, centralised_critic=centralised)  # the minibatch order, sampling and Adam all carry over
    resumed = run_for(task, 24, resume_state=load_checkpoint(str(ckpt)), centralised_critic=centralised)
    for a, b in zip(unbroken.loss.parameters(), resumed.loss.parameters(), strict=True):
        assert torch.equal(a, b)
    ev = EvalConfig(fading_draws=2, starts=2)
    assert policy_evaluation(task, resumed, ev, 3) == policy_evaluation(task, unbroken, ev, 3)
    fresh = run_for(task, 12, centralised_critic=centralised)
    assert any(not torch.equal(a, b) for a, b in zip(fresh.loss.parameters(), resumed.loss.parameters()))  # training went on


@pytest.mark.parametrize("field, value, message", [
    ("lr", 0.0, "algo.lr must be in (0, 1], got 0.0"),
    ("epochs", 0, "algo.epochs must be in [1, 1000], got 0"),
    ("minibatch_size", 0, "algo.minibatch_size must be in [1, 10000000], got 0"),
    ("clip_epsilon", 1.5, "algo.clip_epsilon must be in (0, 1], got 1.5"),
    ("gae_lambda", -0.1, "algo.gae_lambda must be in [0, 1], got -0.1"),
    ("hidden", 0, "algo.hidden must be in [1, 4096], got 0"),
    ("agent_id", 1, "algo.agent_id must be true or false, got 1"),
    ("max_grad_norm", 0.0, "algo.max_grad_norm must be in (0, inf], got 0.0"),
    ("loss_critic_type", "huber", "algo.loss_critic_type must be one of l1, l2, smooth_l1, got 'huber'"),
    ("centralised_critic", "yes", "algo.centralised_critic must be true or false, got 'yes'"),
    ("gamma", float("nan"), "algo.gamma must be a finite number, got nan"),
])
def test_bad_config_values_are_refused_in_one_line_naming_the_field(field, value, message):
    with pytest.raises(ConfigError) as err:
        replace(MAPPOConfig(), **{field: value}).validate()
    assert str(err.value) == message


@pytest.mark.slow
def test_the_schemes_run_from_the_command_line_and_a_bad_value_is_one_line(tmp_path, run):
    assert LEARNERS["mappo"] is MAPPO
    tiny = ["scenario.num_users=20", "scenario.horizon=5", "train.num_envs=4", "train.episodes=8", "train.progress=false",
            "logger.figures=false", "eval.fading_draws=2", "algo.hidden=16", "algo.minibatch_size=10"]
    for scheme, centralised in (("mappo", True), ("ippo", False)):
        r = run("rl_uav.train", f"+experiment={scheme}", *tiny, f"hydra.run.dir={tmp_path / scheme}", cwd=tmp_path)
        assert r.returncode == 0, r.stderr[-3000:]
        res = json.loads((tmp_path / scheme / "results.json").read_text())
        assert res["scheme"] == scheme and res["algo"] == "mappo" and res["graph"] == "grid" and res["episodes"] == 8
        assert res["num_waypoints"] == 100  # the 100 m grid
        cfg = (tmp_path / scheme / ".hydra" / "config.yaml").read_text()
        assert f"centralised_critic: {str(centralised).lower()}" in cfg
    r = run("rl_uav.train", "+experiment=mappo", "algo.epochs=0", f"hydra.run.dir={tmp_path / 'bad'}", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.strip() == "error: algo.epochs must be in [1, 1000], got 0"


@pytest.mark.slow
@pytest.mark.parametrize("centralised", [True, False])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_mappo_and_ippo_learn_beyond_a_random_walk_on_a_tiny_scenario(task, centralised, seed):
    cfg = MAPPOConfig(centralised_critic=centralised, agent_id=True, hidden=64, lr=1e-3, minibatch_size=80)
    learner = MAPPO(cfg, task.env_info(), seed=seed)
    torch.manual_seed(seed)
    # MAPPO, 1600 episodes: 800 of 8 at a time left seed 0 at 1.06x the random walks, 1600 of 16 at 2.1x.
    # IPPO's per-UAV critic learns slower: at 1600 two seeds of three stayed under the margin
    # (0.91x, 1.08x), at 3200 they reached 3.3x and 2.9x
    episodes = 1600 if centralised else 3200
    train(learner, task.env(16, seed, **learner.env_options()), TrainConfig(episodes=episodes, num_envs=16, progress=False))
    greedy, walked = greedy_and_random_utility(task, learner, seed)
    # margin: at least 25 % above the random walks' time-averaged utility from the same starts
    assert greedy > 1.25 * walked, (greedy, walked)
