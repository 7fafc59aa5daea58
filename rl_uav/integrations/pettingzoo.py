"""A PettingZoo ``ParallelEnv`` view of one GraphEnv episode stream (``pip install rl-uav[pettingzoo]``).

    from rl_uav.integrations.pettingzoo import parallel_env
    env = parallel_env("paper")                       # make_env's arguments, batch of one
    obs, infos = env.reset(seed=0)
    obs["agent_0"]["observation"], obs["agent_0"]["action_mask"]

PettingZoo's conventions: agents ``agent_0 .. agent_{N-1}`` (GraphEnv's ``group_map``);
each observation a dict ``{"observation": float32 [D + 3], "action_mask": int8 [D]}`` (the
flat observation of GraphEnv, see ``rl_uav.envs.graph_env``, and the legal moves, which
``action_space(agent).sample(mask=...)`` reads); ``Discrete(D)`` actions; the episode ends
at the horizon with every agent truncated (a time limit, not a terminal state), after which
``agents`` is empty until the next ``reset``. An illegal move hovers and is counted in the
infos' ``illegal_moves``. Reward: each agent's ``("agents", "reward")``; infos carry the
slot's ``total_mbps``, ``priority_mbps``, ``outage_fraction`` and ``utility``.
"""

from __future__ import annotations

import functools

import numpy as np
import torch
from gymnasium import spaces
from pettingzoo.utils.env import ParallelEnv
from tensordict import TensorDict

from rl_uav.envs import GraphEnv
from rl_uav.envs.graph_env import GROUP, INFO_KEYS

__all__ = ["GraphParallelEnv", "parallel_env"]


class GraphParallelEnv(ParallelEnv):
    metadata = {"name": "rl_uav_graph_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, env: GraphEnv):
        if env.batch_size != (1,):
            raise ValueError(f"GraphParallelEnv steps one episode at a time: make the GraphEnv with batch_size=1, got {tuple(env.batch_size)}")
        self.env = env
        self.render_mode = None
        self.possible_agents = list(env.group_map[GROUP])
        self.agents: list[str] = []
        d = env.graph.max_degree
        self._observation_space = spaces.Dict({
            "observation": spaces.Box(0.0, 1.0, shape=(d + 3,), dtype=np.float32),
            "action_mask": spaces.Box(0, 1, shape=(d,), dtype=np.int8),
        })
        self._action_space = spaces.Discrete(d)
        self._td: TensorDict | None = None

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> spaces.Space:
        return self._observation_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> spaces.Space:
        return self._action_space

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:  # the env's own stream (starts, fading) and the spaces' samplers
            self.env.set_seed(int(seed))
            for i, agent in enumerate(self.possible_agents):
                self.action_space(agent).seed(int(seed) + i)
        self._td = self.env.reset()
        self.agents = list(self.possible_agents)
        return self._observations(self._td), {a: {} for a in self.agents}

    def step(self, actions: dict[str, int]):
        if not self.agents:
            raise RuntimeError("GraphParallelEnv.step after the episode ended: call reset()")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"GraphParallelEnv.step needs an action for every live agent; missing {missing}")
        action = torch.tensor([[int(actions[a]) for a in self.possible_agents]], dtype=torch.long)
        self._td.set((GROUP, "action"), action)
        nxt = self.env.step(self._td).get("next")
        self._td = nxt.exclude(("agents", "reward"), "done", "terminated", "truncated", (GROUP, "done"), (GROUP, "terminated"), (GROUP, "truncated"))
        reward = nxt.get((GROUP, "reward"))[0, :, 0].tolist()
        terminated = nxt.get((GROUP, "terminated"))[0, :, 0].tolist()
        truncated = nxt.get((GROUP, "truncated"))[0, :, 0].tolist()
        info = {key: float(nxt.get(key)[0, 0]) for key in (*INFO_KEYS, "illegal_moves")}
        agents = self.possible_agents
        out = (
            self._observations(nxt),
            {a: float(r) for a, r in zip(agents, reward)},
            {a: bool(t) for a, t in zip(agents, terminated)},
            {a: bool(t) for a, t in zip(agents, truncated)},
            {a: dict(info) for a in agents},
        )
        self.agents = [a for a, te, tr in zip(agents, terminated, truncated) if not (te or tr)]
        return out

    def _observations(self, td) -> dict[str, dict[str, np.ndarray]]:
        obs = td.get((GROUP, "observation"))[0].numpy().astype(np.float32)
        mask = td.get((GROUP, "action_mask"))[0].numpy().astype(np.int8)
        return {a: {"observation": obs[i], "action_mask": mask[i]} for i, a in enumerate(self.possible_agents)}

    def state(self) -> np.ndarray:
        """Every agent's flat observation, concatenated (PettingZoo's global state)."""
        return self._td.get((GROUP, "observation"))[0].reshape(-1).numpy().astype(np.float32)

    def close(self) -> None:
        pass


def parallel_env(task: str | None = "paper", **make_env_kwargs) -> GraphParallelEnv:
    """:func:`rl_uav.make_env`'s env (a batch of one) as a PettingZoo ParallelEnv."""
    from rl_uav.integrations.factory import make_env

    make_env_kwargs.pop("batch_size", None)
    return GraphParallelEnv(make_env(task, batch_size=1, **make_env_kwargs))
