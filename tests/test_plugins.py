"""Algorithms from outside the package: entry points, ``_target_``, the example package."""

import importlib.util
import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf

from rl_uav.errors import ConfigError
from rl_uav.learners import registry
from tests.conftest import ROOT, cli_env, greedy_and_random_utility

EXAMPLE = ROOT / "examples" / "custom_learner"
TINY = ["scenario.num_users=30", "scenario.horizon=10", "graph.n0=300", "graph.n_cand=30", "graph.m=20", "graph.i_max=200",
        "graph.chains=4", "eval.fading_draws=4", "logger.figures=false", "train.num_envs=4", "train.progress=false"]


def fake_distribution(where: Path, dist: str, groups: dict[str, dict[str, str]], modules: dict[str, str] = {}) -> Path:
    """A minimal installed distribution under ``where`` (``<dist>.dist-info`` with its entry
    points, and the modules it ships): what ``pip install`` leaves, without building anything."""
    info = where / f"{dist}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("".join(f"[{g}]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()) for g, eps in groups.items()))
    for name, source in modules.items():
        (where / f"{name}.py").write_text(textwrap.dedent(source))
    return where


PLANNER_MODULE = """
    from dataclasses import dataclass
    from rl_uav.planners.base import Planner

    @dataclass
    class HoldConfig:
        name: str = "hold"

    class Hold(Planner):
        '''Stays where it starts (a planner from a plugin: built with the whole task).'''
        config_class = HoldConfig

        def next_waypoints(self, waypoint, slot):
            return waypoint
"""


@pytest.fixture
def on_path(monkeypatch):
    """Puts folders on sys.path for this test only (entry points are read from sys.path)."""

    def add(path: Path):
        monkeypatch.syspath_prepend(str(path))
        importlib.invalidate_caches()

    return add


def test_an_entry_point_learner_and_planner_are_discovered_once_despite_a_duplicate_dist_info(tmp_path, on_path):
    groups = {"rl_uav.learners": {"bandit": "rl_uav_bandit:EpsilonGreedyBandit"}, "rl_uav.planners": {"hold": "hold_planner:Hold"}}
    # the same distribution seen twice (a stale install beside the current one): one entry each
    for copy in ("a", "b"):
        on_path(fake_distribution(tmp_path / copy, "fake_plugins", groups, {"hold_planner": PLANNER_MODULE}))
    on_path(EXAMPLE)
    found = registry.plugins()
    assert isinstance(found["bandit"], registry.Algorithm) and found["bandit"].kind == "learner"
    assert found["bandit"].cls.__module__ == "rl_uav_bandit"
    assert isinstance(found["hold"], registry.Algorithm) and found["hold"].kind == "planner"
    assert list(registry.available()) == [*registry.builtin(), "bandit", "hold"]


def test_an_entry_point_planner_plans_on_the_task(grid_task, tmp_path, on_path):
    on_path(fake_distribution(tmp_path, "holder", {"rl_uav.planners": {"hold": "hold_planner:Hold"}}, {"hold_planner": PLANNER_MODULE}))
    algo = registry.available()["hold"]
    planner = registry.build(algo, algo.cls.config_class(), grid_task, seed=0)
    env = grid_task.env(3, seed=1)
    td = env.rollout(4, planner.as_module(explore=False), break_when_any_done=False)
    assert torch.equal(td["next", "agents", "waypoint"], td["agents", "waypoint"][:, :1].expand_as(td["next", "agents", "waypoint"]))


def test_two_packages_claiming_one_name_and_a_plugin_shadowing_a_builtin(tmp_path, on_path):
    on_path(fake_distribution(tmp_path / "x", "one", {"rl_uav.learners": {"twice": "mod_a:A", "iql": "mod_a:A"}}))
    on_path(fake_distribution(tmp_path / "y", "two", {"rl_uav.learners": {"twice": "mod_b:B"}}))
    found = registry.plugins()
    assert isinstance(found["twice"], ConfigError) and "twice" in str(found["twice"]) and "one" in str(found["twice"]) and "two" in str(found["twice"])
    assert "iql" not in found and registry.available()["iql"].origin == "built-in"
    with pytest.raises(ConfigError, match="registered twice"):
        registry.resolve(OmegaConf.create({"name": "twice"}))


def test_unknown_names_and_bad_targets_are_one_line():
    with pytest.raises(ConfigError, match=r"algo.name must be one of iql, dqn, .*oracle"):
        registry.resolve(OmegaConf.create({"name": "nope"}))
    with pytest.raises(ConfigError, match=r"algo._target_ cannot be imported"):
        registry.resolve(OmegaConf.create({"_target_": "no_such_package.Learner", "name": "x"}))
    with pytest.raises(ConfigError, match=r"algo._target_ is not a subclass of rl_uav.learners.base.Learner"):
        registry.resolve(OmegaConf.create({"_target_": "collections.OrderedDict", "name": "x"}))


def test_a_target_node_is_checked_against_the_classes_config(on_path):
    on_path(EXAMPLE)
    algo, cfg = registry.resolve(OmegaConf.create({"_target_": "rl_uav_bandit.EpsilonGreedyBandit", "name": "bandit", "eps_end": 0.1}))
    assert type(cfg).__name__ == "BanditConfig" and cfg.eps_end == 0.1 and cfg.eps_start == 1.0 and algo.kind == "learner"
    with pytest.raises(ConfigError, match=r"^algo.epsilon is refused by BanditConfig"):
        registry.resolve(OmegaConf.create({"_target_": "rl_uav_bandit.EpsilonGreedyBandit", "name": "bandit", "epsilon": 0.1}))
    with pytest.raises(ConfigError, match=r"^algo.eps_end must be in \[0, 1\]"):
        registry.resolve(OmegaConf.create({"_target_": "rl_uav_bandit.EpsilonGreedyBandit", "name": "bandit", "eps_end": 3.0}))


def test_the_example_bandit_learns_to_beat_random_legal_moves(grid_task, on_path):
    from rl_uav.experiment.configs import TrainConfig
    from rl_uav.experiment.loop import train

    on_path(EXAMPLE)
    from rl_uav_bandit import BanditConfig, EpsilonGreedyBandit

    learner = EpsilonGreedyBandit(BanditConfig(eps_decay_episodes=200), grid_task.env_info(), seed=0)
    before, random_walk = greedy_and_random_utility(grid_task, learner, seed=0)
    train(learner, grid_task.env(20, seed=0), TrainConfig(episodes=300, num_envs=20, progress=False), log=lambda *_: None)
    after, _ = greedy_and_random_utility(grid_task, learner, seed=0)
    assert after > 1.1 * random_walk, (after, random_walk)
    assert after > before


def installed_example(tmp_path: Path) -> Path:
    """The example package pip-installed (no deps) into a folder of its own (from a copy: a
    build leaves build/ and *.egg-info beside the sources)."""
    source, target = tmp_path / "src", tmp_path / "site"
    shutil.copytree(EXAMPLE, source, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", "--target", str(target), str(source)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return target


def train_cli(tmp_path: Path, site: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(cli_env(), PYTHONPATH=str(site))
    return subprocess.run([sys.executable, "-m", "rl_uav.train", *args, *TINY], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_the_installed_example_runs_through_train_by_entry_point_and_by_target(tmp_path):
    site = installed_example(tmp_path)
    assert (site / "rl_uav_bandit-0.1.0.dist-info" / "entry_points.txt").is_file()
    by_name = train_cli(tmp_path, site, "+algo=bandit", "algo.eps_decay_episodes=40", "train.episodes=40", f"hydra.run.dir={tmp_path / 'ep'}")
    assert by_name.returncode == 0, by_name.stderr[-3000:]
    by_target = train_cli(tmp_path, site, "hydra.searchpath=[pkg://rl_uav_bandit.conf]", "+algo=bandit_target", "algo.eps_decay_episodes=40",
                          "train.episodes=40", f"hydra.run.dir={tmp_path / 'tg'}")
    assert by_target.returncode == 0, by_target.stderr[-3000:]
    ep, tg = (json.loads((tmp_path / d / "results.json").read_text()) for d in ("ep", "tg"))
    assert ep["algo"] == tg["algo"] == "bandit" and ep["episodes"] == 40
    assert ep["time_avg"] == tg["time_avg"]  # one learner, one seed, two ways in
    # Hydra validated the entry point's node against its dataclass at composition
    bad = train_cli(tmp_path, site, "+algo=bandit", "algo.epsilon=0.1", f"hydra.run.dir={tmp_path / 'bad'}")
    assert bad.returncode != 0 and bad.stderr.splitlines()[0].startswith("error:") and "epsilon" in bad.stderr.splitlines()[0]
    unknown = train_cli(tmp_path, site, "+algo=nope", f"hydra.run.dir={tmp_path / 'bad'}")
    assert unknown.returncode != 0 and "choose one of bandit, dqn" in unknown.stderr.splitlines()[0]


@pytest.mark.slow
def test_the_installed_example_runs_through_the_smoke_benchmark(tmp_path):
    if importlib.util.find_spec("rl_uav.benchmark") is None:
        pytest.skip("rl_uav.benchmark is not in this checkout (the benchmark helper's module)")
    site = installed_example(tmp_path)
    env = dict(cli_env(), PYTHONPATH=str(site))
    # the tiny test suite (two tasks of 30 users and 10 slots): what a plugin author's smoke run does, in seconds
    r = subprocess.run([sys.executable, "-m", "rl_uav.benchmark", "suite=tiny", "budget=smoke", "+algo=bandit", f"store={tmp_path / 'bench'}",
                        f"leaderboard={tmp_path / 'no_leaderboard'}", "progress=false"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    line = json.loads(r.stdout.strip().splitlines()[-1])  # the scorecard's one JSON line
    assert "bandit" in json.dumps(line)
    assert "smoke" in json.dumps(line)
