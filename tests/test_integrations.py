"""rl_uav from other libraries: PettingZoo's API test, BenchMARL's task class."""

import importlib.util
import os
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


TINY_TASK = ["scenario.horizon=5", "graph.n0=300", "graph.n_cand=30", "graph.m=20", "graph.i_max=200", "graph.chains=4"]


def tiny_task_overrides(name: str) -> list[str]:
    from tests.conftest import ROOT

    if name == "trace":  # users and slots come from the trace file (the suite's path is relative to the repository)
        return [o for o in TINY_TASK if not o.startswith("scenario.horizon")] + [f"scenario.users_csv={ROOT / 'examples' / 'trace.csv'}"]
    if name in ("migration", "city_mobile"):  # the crowds need the whole horizon to walk between the venues and back
        return [o for o in TINY_TASK if not o.startswith("scenario.horizon")] + ["scenario.num_users=30"]
    if name == "scale10":  # 20 waypoints over 3 km: hops long enough to connect them
        return [*TINY_TASK, "scenario.num_users=30", "scenario.v_max_mps=200"]
    return [*TINY_TASK, "scenario.num_users=30"]


def skip_without_benchmarl() -> None:
    """Skipped with a one-line reason where BenchMARL is not installed; a failure instead where
    ``RL_UAV_REQUIRE_BENCHMARL=1`` says it must be (CI's BenchMARL venv step)."""
    if importlib.util.find_spec("benchmarl") is None:
        if os.environ.get("RL_UAV_REQUIRE_BENCHMARL") == "1":
            pytest.fail("RL_UAV_REQUIRE_BENCHMARL=1 but BenchMARL is not importable here")
        pytest.skip("BenchMARL is not installed here (its venv: experiments/integrations/benchmarl_venv.sh)")


def test_the_benchmarl_task_class_builds_and_steps_every_suite_task(tmp_path, monkeypatch):
    skip_without_benchmarl()
    import torch
    from torchrl.envs.utils import check_env_specs

    from rl_uav.integrations.benchmarl import RlUavClass, RlUavTask
    from rl_uav.integrations.factory import suite_tasks

    monkeypatch.chdir(tmp_path)  # the stage-1 cache lands here
    assert [t.name for t in RlUavTask] == [n.upper() for n in suite_tasks()]
    assert RlUavTask.env_name() == "rl_uav" and isinstance(RlUavTask.PAPER.get_from_yaml(), RlUavClass)
    for member in RlUavTask:
        task = member.get_task({"overrides": tiny_task_overrides(member.name.lower()), "scenario_seed": 1})
        env = task.get_env_fun(num_envs=2, continuous_actions=False, seed=0, device="cpu")()
        n, d = env.n_agents, env.graph.max_degree
        assert task.group_map(env) == {"agents": [f"agent_{i}" for i in range(n)]} and task.max_steps(env) == env.horizon
        assert task.observation_spec(env)["agents", "observation"].shape == (n, d + 3)
        assert list(task.observation_spec(env)["agents"].keys()) == ["observation"]
        assert task.action_mask_spec(env)["agents", "action_mask"].shape == (n, d)
        assert task.action_spec(env)["agents", "action"].shape == (n,)
        if member in (RlUavTask.PAPER, RlUavTask.WALK):
            check_env_specs(env)
        td = env.rollout(env.horizon, break_when_any_done=False)
        assert td["next", "agents", "done"][:, -1].all()
        logged = task.log_info(td)
        assert logged["rl_uav/total_mbps"] == pytest.approx(float(td["next", "total_mbps"].mean())) and torch.isfinite(torch.tensor(list(logged.values()))).all()
    with pytest.raises(ValueError, match="discrete actions"):
        RlUavTask.PAPER.get_task().get_env_fun(2, True, 0, "cpu")
    with pytest.raises(ValueError, match="unknown keys"):
        RlUavTask.PAPER.get_task({"num_users": 3})


def test_torchrls_mappo_recipe_runs_on_make_env_with_no_adapter(tmp_path, monkeypatch):
    import runpy

    from tests.conftest import ROOT

    monkeypatch.chdir(tmp_path)
    recipe = runpy.run_path(str(ROOT / "experiments" / "integrations" / "torchrl_mappo.py"))
    overrides = [f"--override={o}" for o in [*TINY_TASK, "scenario.num_users=30"]]
    log = recipe["main"](["--iters", "2", "--envs", "4", *overrides])
    assert len(log) == 2 and all(np.isfinite(row["reward"]) and row["total_mbps"] > 0 for row in log)
    assert all(row["illegal_moves"] == 0 for row in log)  # the masked categorical reads the env's mask


@pytest.mark.parametrize("algo", ["mappo", "qmix"])
def test_a_benchmarl_run_is_scored_by_rl_uavs_protocol_into_the_benchmark_store(algo, tmp_path, monkeypatch):
    skip_without_benchmarl()
    import runpy

    from rl_uav.benchmark.__main__ import collect
    from rl_uav.benchmark.suite import load_suite
    from tests.conftest import ROOT

    monkeypatch.chdir(tmp_path)
    script = runpy.run_path(str(ROOT / "experiments" / "integrations" / "benchmarl_run.py"))
    store = tmp_path / "store"
    rows = script["main"](["--algo", algo, "--task", "paper", "--budget", "smoke", "--pairs", "0:0", "--envs", "4", "--store", str(store)])
    assert len(rows) == 1 and rows[0]["utility"] > 0
    # the smoke budget (1000 env steps) in batches of 4 envs x 50 slots: 5 iterations, each within the mask
    illegal = list(store.rglob("rl_uav_illegal_moves.csv"))
    assert len(illegal) == 1
    logged = [line.split(",") for line in illegal[0].read_text().split() if line]
    assert len(logged) == 5 and all(float(v) == 0.0 for _, v in logged)  # BenchMARL's policies read the env's mask
    # the job is where the benchmark collects its runs, as a record of the task's reference graph
    records = [r for r in collect(load_suite("v2", smoke=True), store) if r["scheme"] == f"benchmarl_{algo}"]
    assert len(records) == 1 and records[0]["task"] == "paper" and records[0]["episodes"] == 20
    assert records[0]["utility"] == pytest.approx(rows[0]["utility"])
    again = script["main"](["--algo", algo, "--task", "paper", "--budget", "smoke", "--pairs", "0:0", "--envs", "4", "--store", str(store)])
    assert again == rows  # a finished job is read back, not trained again
