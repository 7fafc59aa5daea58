"""GraphEnv as a standard TorchRL multi-agent task: wrappers, collectors, keys, make_env."""

import subprocess
import sys

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs import Compose, ParallelEnv, RewardSum, SerialEnv, StepCounter, TransformedEnv
from torchrl.envs.utils import check_env_specs

from rl_uav.condensation import GraphConfig, condense
from rl_uav.envs import GraphEnv
from rl_uav.physics import ChannelConfig, ScenarioConfig, make_scenario

SMALL = dict(n0=300, n_cand=30, m=20, i_max=200, chains=4, cache_dir=None)
SMALL_OVERRIDES = [f"graph.{k}={v}" for k, v in SMALL.items() if k != "cache_dir"]


@pytest.fixture(scope="module")
def parts():
    scenario = make_scenario(ScenarioConfig(num_users=30, seed=1, horizon=6))
    graph, _ = condense(scenario, ChannelConfig(), GraphConfig(name="kmeans", **SMALL))
    return graph, scenario


def make_env_of(parts, batch=3, **options):
    graph, scenario = parts

    def make():
        return GraphEnv(graph, scenario, ChannelConfig(), batch_size=batch, seed=0, **options)

    return make


def with_counters(env):
    return TransformedEnv(env, Compose(StepCounter(), RewardSum(in_keys=[("agents", "reward")], out_keys=[("agents", "episode_reward")])))


@pytest.mark.parametrize("setting", ["plain", "transformed", "serial"])
def test_check_env_specs_passes_without_the_mask_transform(parts, setting):
    make = make_env_of(parts)
    env = {"plain": make, "transformed": lambda: with_counters(make()), "serial": lambda: SerialEnv(2, make)}[setting]()
    torch.manual_seed(0)
    check_env_specs(env)
    td = env.rollout(20, break_when_any_done=False)  # random actions from the wrapper's own spec
    moved = td["next", "agents", "waypoint"]
    hovered = td["agents", "action_mask"].gather(-1, td["agents", "action"].unsqueeze(-1)).squeeze(-1).logical_not()
    # an illegal move keeps the UAV where it was, and the slot counts it
    assert torch.equal(moved[hovered], td["agents", "waypoint"][hovered])
    assert torch.equal(td["next", "illegal_moves"].squeeze(-1), hovered.sum(-1).float())
    if setting == "plain":  # the env's own spec follows the mask
        assert not hovered.any()
    if setting == "transformed":  # the sum restarts with each episode (horizon 6)
        summed = td["next", "agents", "episode_reward"]
        assert torch.allclose(summed[..., 5, :, :], td["next", "agents", "reward"][..., :6, :, :].sum(-3))
        assert torch.allclose(summed[..., 6, :, :], td["next", "agents", "reward"][..., 6, :, :])


@pytest.mark.slow
def test_check_env_specs_passes_in_a_parallel_env(parts):
    env = ParallelEnv(2, make_env_of(parts))
    try:
        check_env_specs(env)
    finally:
        env.close()


def test_a_collector_with_no_policy_runs(parts):
    env = make_env_of(parts, batch=4)()
    horizon = env.horizon
    collector = Collector(env, policy=None, frames_per_batch=4 * horizon, total_frames=3 * 4 * horizon)
    batches = list(collector)
    collector.shutdown()
    assert len(batches) == 3
    for batch in batches:
        assert batch["next", "agents", "reward"].shape == (4, horizon, env.n_agents, 1)
        assert batch["next", "done"][:, -1].all() and not batch["next", "done"][:, :-1].any()


def test_illegal_moves_raise_when_asked(parts):
    env = make_env_of(parts, batch=1, illegal_action="raise")()
    td = env.reset()
    illegal = ~td["agents", "action_mask"]
    if not illegal.any():
        pytest.skip("every start waypoint has full degree")
    td["agents", "action"] = illegal.float().argmax(-1)
    with pytest.raises(ValueError, match="illegal_action=raise"):
        env.step(td)
    with pytest.raises(ValueError, match="illegal_action must be one of hover, raise"):
        make_env_of(parts, illegal_action="wrap")()


def test_the_observation_layout_the_attributes_and_per_agent_dones(parts):
    env = make_env_of(parts, batch=2)()
    graph, scenario = parts
    n, d = scenario.cfg.num_uavs, graph.max_degree
    assert env.n_agents == n and env.group_map == {"agents": [f"agent_{i}" for i in range(n)]}
    td = env.rollout(env.horizon, break_when_any_done=False)
    obs = td["agents", "observation"]
    assert obs.dtype == torch.float32 and obs.shape == (2, env.horizon, n, d + 3)
    assert env.observation_spec["agents", "observation"].shape == (2, n, d + 3)
    # [position x, y | slot / horizon | the mask as 0./1.]
    assert torch.equal(obs[..., :2], td["agents", "position"])
    assert torch.equal(obs[..., 2:3], td["agents", "slot"].float() / env.horizon)
    assert torch.equal(obs[..., 3:], td["agents", "action_mask"].float())
    nxt = td["next"]
    for key in ("done", "terminated", "truncated"):
        assert nxt["agents", key].shape == (2, env.horizon, n, 1) and nxt["agents", key].dtype == torch.bool
        assert torch.equal(nxt["agents", key], nxt[key].unsqueeze(-2).expand(2, env.horizon, n, 1))
    assert nxt["done"][:, -1].all() and not nxt["done"][:, :-1].any() and not nxt["terminated"].any()


def test_make_env_builds_a_suite_task_and_reuses_the_cached_graph(tmp_path, monkeypatch):
    import rl_uav
    from rl_uav.errors import ConfigError

    monkeypatch.chdir(tmp_path)  # the stage-1 cache (.rl_uav_cache) lands here
    overrides = [*SMALL_OVERRIDES, "scenario.num_users=30", "scenario.horizon=5"]
    env = rl_uav.make_env("paper_mobile", scenario_seed=3, batch_size=2, overrides=overrides)
    assert env.batch_size == (2,) and env.scenario.cfg.seed == 3 and env.scenario.cfg.mobility == "hotspot_cycle"
    assert env.graph.meta.get("condenser") == "ra_qagc"  # the task's reference graph
    cached = list((tmp_path / ".rl_uav_cache").glob("ra_qagc-*.safetensors"))
    assert len(cached) == 1
    again = rl_uav.make_env("paper_mobile", scenario_seed=3, batch_size=2, overrides=overrides)
    assert torch.equal(again.graph.waypoints, env.graph.waypoints)
    assert list((tmp_path / ".rl_uav_cache").glob("*.safetensors")) == cached
    other = rl_uav.make_env(None, graph="kmeans", overrides=[*overrides, "scenario=walk"], batch_size=1)
    assert other.scenario.cfg.mobility == "random_waypoint" and other.graph.meta.get("condenser") == "kmeans"
    with pytest.raises(ConfigError, match=r"^task must be one of paper, paper_mobile, migration, walk, vehicle, trace, scale10"):
        rl_uav.make_env("papers")
    with pytest.raises(ConfigError, match=r"^overrides do not compose"):
        rl_uav.make_env("paper", overrides=["scenario.no_such_key=1"])


def test_import_rl_uav_stays_light():
    code = "import sys, rl_uav; assert callable(rl_uav.__getattr__); print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "False", out.stderr
