"""The centralised DQN: legal joint moves, a masked target, learning, exact resume."""

import pytest
import torch
from tensordict import TensorDict

from tests.conftest import assert_targets_stop_at_the_horizon, greedy_and_random_utility
from rl_uav.experiment.configs import EvalConfig, TrainConfig
from rl_uav.experiment.evaluation import policy_evaluation
from rl_uav.experiment.loop import train
from rl_uav.learners import DQN, DQNConfig


@pytest.fixture(scope="module")
def task(grid_task):
    return grid_task


def test_joint_mask_is_the_outer_and_of_the_agents_masks(task):
    learner = DQN(DQNConfig(), task.env_info(), seed=0)
    env = task.env(5, seed=0, **learner.env_options())
    td = learner.value_net(env.reset())
    mask = td["agents", "action_mask"]  # [5, 3, 9]
    joint = td["joint_mask"].view(5, 9, 9, 9)
    expect = mask[:, 0, :, None, None] & mask[:, 1, None, :, None] & mask[:, 2, None, None, :]
    assert torch.equal(joint, expect)
    assert joint.sum() < joint.numel()  # some joint moves are illegal here: the test means something
    digits = learner.joint.digits
    assert digits[123].tolist() == [123 // 81, (123 // 9) % 9, 123 % 9]  # agent 0 most significant


def test_exploring_dqn_never_takes_an_illegal_move_in_ten_thousand_steps(task):
    from torchrl.collectors import Collector

    learner = DQN(DQNConfig(), task.env_info(), seed=0)
    learner.set_progress(0)  # epsilon 1: every move is a random legal joint move
    env = task.env(50, seed=1, **learner.env_options())
    collector = Collector(env, learner.as_module(explore=True), frames_per_batch=50 * 67, total_frames=-1, auto_register_policy_transforms=False)
    batch = next(iter(collector))  # 3350 joint steps = 10^4 UAV moves
    collector.shutdown()
    moves = batch["agents", "action"]
    assert moves.numel() >= 10_000
    assert batch["agents", "action_mask"].gather(-1, moves.unsqueeze(-1)).all()
    assert batch["joint_mask"].gather(-1, batch["joint_action"].unsqueeze(-1)).all()


def test_double_dqn_target_maxes_over_legal_joint_moves_only(task):
    learner = DQN(DQNConfig(gamma=0.5, reward_scale=1.0, dueling=False), task.env_info(), seed=0)
    mlp = learner.value_net[1].module
    last = [m for m in mlp.modules() if isinstance(m, torch.nn.Linear)][-1]
    env = task.env(1, seed=0, **learner.env_options())
    td = env.reset()
    mask = learner.value_net(td.clone())["joint_mask"][0]
    illegal, legal = int((~mask).nonzero()[0]), mask.nonzero().squeeze(-1)
    values = torch.linspace(0.0, 1.0, mask.numel())
    values[illegal] = 100.0  # the unmasked max is illegal
    with torch.no_grad():  # Q(s, .) = these values in every state (online and target alike)
        last.weight.zero_()
        last.bias.copy_(values)
    learner.loss.target_value_network_params.update(learner.loss.value_network_params.clone())  # target = online
    act = learner.value_net(td.clone())
    assert bool(mask[act["joint_action"][0]]) and int(act["joint_action"][0]) == int(legal[values[legal].argmax()])
    # one transition s -> s' (same state), reward 3: target = 3 + 0.5 * max over legal moves
    a = int(legal[0])
    state = {k: act[k] for k in ("dqn_features", "joint_mask")}
    sample = TensorDict({**state, "joint_action": torch.tensor([a])}, batch_size=[1])
    sample["next"] = TensorDict({**state, "reward": torch.tensor([[3.0]]),
                                 "done": torch.zeros(1, 1, dtype=torch.bool), "terminated": torch.zeros(1, 1, dtype=torch.bool)}, batch_size=[1])
    loss = float(learner.loss(sample)["loss"])
    legal_target = 3.0 + 0.5 * float(values[legal].max())
    assert loss == pytest.approx((float(values[a]) - legal_target) ** 2, rel=1e-5)
    assert loss != pytest.approx((float(values[a]) - (3.0 + 0.5 * 100.0)) ** 2, rel=1e-2)


def test_the_dueling_head_is_value_plus_advantage_less_its_legal_mean(task):
    learner = DQN(DQNConfig(hidden=16), task.env_info(), seed=0)
    td = learner.value_net(task.env(3, seed=0, **learner.env_options()).reset())
    head = learner.value_net[1].module
    z = head.trunk(td["dqn_features"])
    v, a, mask = head.value(z), head.advantage(z), td["joint_mask"]
    by_hand = torch.stack([v[i] + a[i] - a[i][mask[i]].mean() for i in range(3)])
    torch.testing.assert_close(td["action_value"][mask], by_hand[mask])  # (QValueModule masks the illegal ones)
    assert not torch.equal(by_hand, v + a - a.mean(-1, keepdim=True))  # the illegal moves would shift it: the test can tell


def test_the_horizon_is_terminal_for_the_dqn(task):
    # the controller sees the slot: a step that ends the episode (a time limit to the env)
    # has the target r alone, while a step inside it bootstraps
    learner = DQN(DQNConfig(gamma=0.5, reward_scale=1.0), task.env_info(), seed=0)
    env = task.env(1, seed=0, **learner.env_options())
    with torch.no_grad():
        batch = env.rollout(env.horizon, learner.as_module(explore=True), break_when_any_done=False)
    assert batch["next", "done"][0, -1].all() and not batch["next", "terminated"].any()
    stored = learner.transitions(batch.clone())
    with torch.no_grad():
        q = learner.q_net(stored.clone())["action_value"].gather(-1, stored["joint_action"].unsqueeze(-1)).squeeze(-1)
        q_next = learner.q_net(stored["next"].clone())["chosen_action_value"].squeeze(-1)  # its max over legal moves
    assert_targets_stop_at_the_horizon(learner, stored, q, q_next, env.horizon, gamma=0.5)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_dqn_learns_beyond_a_random_policy_on_a_tiny_scenario(task, seed):
    learner = DQN(DQNConfig(eps_decay_episodes=150, buffer_size=5000, warmup_slots=5, lr=1e-3, updates_per_round=4), task.env_info(), seed=seed)
    torch.manual_seed(seed)
    train(learner, task.env(8, seed, **learner.env_options()), TrainConfig(episodes=200, num_envs=8, progress=False))
    greedy, walked = greedy_and_random_utility(task, learner, seed)
    # margin: at least 25 % above the random policy's time-averaged utility from the same start
    assert greedy > 1.25 * walked, (greedy, walked)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_dqn_and_gnn_ac_train_on_cuda(task):
    from rl_uav.learners import GNNAC, GNNACConfig

    for learner in (DQN(DQNConfig(device="cuda", warmup_slots=1, batch_size=16), task.env_info(), seed=0),
                    GNNAC(GNNACConfig(device="cuda", hidden=8, minibatch_size=20), task.env_info(), seed=0)):
        train(learner, task.env(4, 0, **learner.env_options()), TrainConfig(episodes=8, num_envs=4, progress=False))
        res = policy_evaluation(task, learner, EvalConfig(fading_draws=1), 0)
        assert len(res["trajectory"]) == task.scenario.cfg.horizon + 1


def test_cuda_without_a_device_is_one_line():
    if torch.cuda.is_available():
        pytest.skip("a CUDA device is present")
    from rl_uav.errors import ConfigError

    with pytest.raises(ConfigError, match="algo.device is cuda, but torch sees no CUDA device here: use algo.device=cpu"):
        DQNConfig(device="cuda").validate()
