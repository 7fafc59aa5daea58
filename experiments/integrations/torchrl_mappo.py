"""TorchRL's multi-agent PPO recipe (sota-implementations/multiagent/mappo_ippo.py) on an
rl_uav task, with no adapter: the env from ``rl_uav.make_env`` is used as TorchRL's recipe
uses a VMAS env (``("agents", "observation")``, ``n_agents``, per-agent dones, the mask).

    python experiments/integrations/torchrl_mappo.py --task paper --iters 10 [--ippo]

It prints the mean training reward and ``total_mbps`` per iteration (the recipe's own
loop, shortened; hyperparameters are the recipe's defaults, not tuned for this task).
"""

from __future__ import annotations

import argparse

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer, SamplerWithoutReplacement
from torchrl.envs import RewardSum, TransformedEnv
from torchrl.modules import MaskedCategorical, MultiAgentMLP, ProbabilisticActor
from torchrl.objectives import ClipPPOLoss, ValueEstimators

import rl_uav


def main(argv=None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="paper")
    p.add_argument("--iters", type=int, default=10)
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--ippo", action="store_true", help="decentralised critic (IPPO) instead of MAPPO's centralised one")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--override", action="append", default=[], help="a Hydra override of the task (repeatable)")
    a = p.parse_args(argv)
    torch.manual_seed(a.seed)

    env = rl_uav.make_env(a.task, batch_size=a.envs, seed=a.seed, overrides=a.override)
    env = TransformedEnv(env, RewardSum(in_keys=[env.reward_key], out_keys=[("agents", "episode_reward")]))
    obs_dim = env.observation_spec["agents", "observation"].shape[-1]
    n_actions = env.full_action_spec["agents", "action"].space.n
    frames = a.envs * env.base_env.horizon

    # --- the recipe's actor and critic (categorical actions, masked by the env's mask key) ---
    actor_net = MultiAgentMLP(n_agent_inputs=obs_dim, n_agent_outputs=n_actions, n_agents=env.n_agents, centralised=False,
                              share_params=True, depth=2, num_cells=256, activation_class=nn.Tanh)
    policy = ProbabilisticActor(
        TensorDictModule(actor_net, in_keys=[("agents", "observation")], out_keys=[("agents", "logits")]),
        in_keys={"logits": ("agents", "logits"), "mask": ("agents", "action_mask")}, out_keys=[env.action_key],
        distribution_class=MaskedCategorical, return_log_prob=True, log_prob_key=("agents", "action_log_prob"),
    )
    critic_net = MultiAgentMLP(n_agent_inputs=obs_dim, n_agent_outputs=1, n_agents=env.n_agents, centralised=not a.ippo,
                               share_params=True, depth=2, num_cells=256, activation_class=nn.Tanh)
    critic = TensorDictModule(critic_net, in_keys=[("agents", "observation")], out_keys=[("agents", "state_value")])

    collector = Collector(env, policy, frames_per_batch=frames, total_frames=frames * a.iters)
    buffer = ReplayBuffer(storage=LazyTensorStorage(frames), sampler=SamplerWithoutReplacement(), batch_size=frames // 4)
    loss = ClipPPOLoss(actor_network=policy, critic_network=critic, clip_epsilon=0.2, entropy_coeff=1e-4, normalize_advantage=False)
    loss.set_keys(reward=env.reward_key, action=env.action_key, sample_log_prob=("agents", "action_log_prob"),
                  value=("agents", "state_value"), done=("agents", "done"), terminated=("agents", "terminated"))
    loss.make_value_estimator(ValueEstimators.GAE, gamma=0.99, lmbda=0.9)
    optim = torch.optim.Adam(loss.parameters(), 3e-4)

    log = []
    for i, batch in enumerate(collector):
        with torch.no_grad():
            loss.value_estimator(batch, params=loss.critic_network_params, target_params=loss.target_critic_network_params)
        buffer.extend(batch.reshape(-1))
        for _ in range(4 * 4):  # 4 epochs of 4 minibatches
            out = loss(buffer.sample())
            total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
            total.backward()
            nn.utils.clip_grad_norm_(loss.parameters(), 1.0)
            optim.step()
            optim.zero_grad()
        collector.update_policy_weights_()
        row = {"iter": i, "reward": float(batch["next", "agents", "reward"].mean()), "total_mbps": float(batch["next", "total_mbps"].mean()),
               "illegal_moves": float(batch["next", "illegal_moves"].sum())}
        log.append(row)
        print(row, flush=True)
    collector.shutdown()
    return log


if __name__ == "__main__":
    main()
