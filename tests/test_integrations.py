"""rl_uav from other libraries: PettingZoo's API test, BenchMARL's task class."""

import importlib.util
import warnings

import numpy as np
import pytest

from rl_uav.condensation import GraphConfig, condense
from rl_uav.envs import GraphEnv
from rl_uav.physics import ChannelConfig, ScenarioConfig, make_scenario

SMALL = dict(n0=300, n_cand=30, m=20, i_max=200, chains=4, cache_dir=None)


@pytest.fixture(scope="module")
def parts():
    scenario = make_scenario(ScenarioConfig(num_users=30, seed=1, horizon=8))
    graph, _ = condense(scenario, ChannelConfig(), GraphConfig(name="kmeans", **SMALL))
    return graph, scenario


def test_the_pettingzoo_view_passes_the_parallel_api_and_seed_tests(parts):
    pytest.importorskip("pettingzoo", reason="pettingzoo is not installed (pip install rl-uav[pettingzoo])")
    from pettingzoo.test import parallel_api_test, parallel_seed_test

    from rl_uav.integrations.pettingzoo import GraphParallelEnv

    graph, scenario = parts

    def make():
        return GraphParallelEnv(GraphEnv(graph, scenario, ChannelConfig(), batch_size=1, seed=0))

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # PettingZoo reports most API slips as warnings
        parallel_api_test(make(), num_cycles=100)
    parallel_seed_test(make, num_cycles=50)


def test_the_pettingzoo_view_carries_masks_rewards_and_the_horizon(parts):
    pytest.importorskip("pettingzoo", reason="pettingzoo is not installed (pip install rl-uav[pettingzoo])")
    from rl_uav.integrations.pettingzoo import GraphParallelEnv

    graph, scenario = parts
    env = GraphParallelEnv(GraphEnv(graph, scenario, ChannelConfig(), batch_size=1, seed=0))
    obs, _ = env.reset(seed=4)
    again, _ = env.reset(seed=4)
    assert all(np.array_equal(obs[a]["observation"], again[a]["observation"]) for a in env.agents)  # seeded
    d = graph.max_degree
    steps = 0
    while env.agents:
        first = obs["agent_0"]
        assert first["observation"].shape == (d + 3,) and first["action_mask"].dtype == np.int8
        assert np.array_equal(first["observation"][3:], first["action_mask"].astype(np.float32))
        illegal = np.flatnonzero(first["action_mask"] == 0)
        actions = {a: int(np.flatnonzero(obs[a]["action_mask"])[-1]) for a in env.agents}
        if illegal.size:
            actions["agent_0"] = int(illegal[0])  # hovers, and the infos count it
        obs, rewards, term, trunc, infos = env.step(actions)
        steps += 1
        assert infos["agent_0"]["illegal_moves"] == float(illegal.size > 0)
        assert len(set(rewards.values())) == 1 and rewards["agent_0"] == pytest.approx(infos["agent_0"]["utility"], rel=1e-6)  # the global reward
        assert not any(term.values()) and all(trunc.values()) == (steps == scenario.cfg.horizon)
    assert steps == scenario.cfg.horizon
    with pytest.raises(RuntimeError, match="call reset"):
        env.step({})
