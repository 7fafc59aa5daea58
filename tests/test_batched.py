"""Many runs in one process: IQL batched over seeds, and ``hydra/launcher=batched``.

The batched runs must be the separate runs to the last bit: results.json (all but the
training time, which is a share of the batch's), the Q-tables and every stream in the
checkpoints, the TensorBoard scalars."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

TINY = [
    "scenario.num_users=30", "scenario.horizon=10", "graph.n0=300", "graph.n_cand=30", "graph.m=20",
    "graph.i_max=200", "graph.chains=4", "eval.fading_draws=4", "logger.figures=false", "train.num_envs=4",
    "algo.eps_decay_episodes=40", "train.progress=false",
]
# every branch of IQL's random draws and updates: the collision rule, visit counts, round-robin
# exploration (one agent's coins), the difference reward, the slot in the state
VARIANTS = {
    "paper": [],
    "variants": ["algo.step_size=visits", "algo.explore=round_robin", "algo.explore_block=4", "algo.reward=difference",
                 "algo.state=waypoint_time"],
}


@pytest.mark.parametrize("lengths", [[2000] * 5, [21] * 7, [64] * 3, [5, 37, 64, 0, 100, 31]])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_pow_by_blocks_gives_every_block_the_bits_it_gets_alone(lengths, dtype):
    """Stacked blocks of lengths with and without SIMD tails: ``pow`` of the stack equals each
    block's own ``pow`` bit for bit, where a plain ``pow`` of the float32 stack (the reason for
    the module) does not when a block before the last has a tail."""
    from rl_uav.simd import exact_by_blocks, pow_by_blocks, pow_by_segments, simd_block

    torch.set_num_threads(1)
    if not exact_by_blocks():
        pytest.skip("this CPU's vector width is unknown to rl_uav.simd")
    x = torch.rand(sum(lengths), generator=torch.Generator().manual_seed(3), dtype=dtype) * 1e-6 + 1e-9
    alone = torch.cat([part.clone().pow(-0.7) for part in x.split(lengths)])
    assert torch.equal(pow_by_segments(x, -0.7, torch.tensor(lengths)), alone)
    if len(set(lengths)) == 1:
        assert torch.equal(pow_by_blocks(x.view(len(lengths), -1), -0.7, len(lengths)).view(-1), alone)
    if dtype == torch.float32 and any(n % simd_block(dtype) for n in lengths[:-1]):  # (float64's two codes agree more often)
        assert not torch.equal(x.pow(-0.7), alone)


@pytest.mark.parametrize("batched", [True, False])
@pytest.mark.parametrize("users", [30, 32])
def test_the_runs_env_steps_each_run_as_its_separate_env(users, batched, monkeypatch):
    """R = 3 runs of B = 4 rows against three separate GraphEnvs, the same moves: every key of
    every slot equal to the last bit, with the physics batched and run by run, for B x K = 128
    (whole SIMD steps on any CPU) and 120 (a tail: ``pow`` taken block by block)."""
    from rl_uav.condensation import GraphConfig, condense
    from rl_uav.envs import GraphEnv
    from rl_uav.envs.runs import RunsGraphEnv
    from rl_uav.simd import SIMD_BLOCK, exact_by_blocks
    from rl_uav.learners import RandomLegalPolicy
    from rl_uav.physics import ChannelConfig, ScenarioConfig, make_scenario

    sc = make_scenario(ScenarioConfig(num_users=users, seed=2, horizon=10))
    ch = ChannelConfig()  # Rayleigh fading: a draw per slot from each run's stream
    graph, _ = condense(sc, ch, GraphConfig(name="grid", grid_spacing_m=100.0, cache_dir=None))
    seeds, rows = [0, 5, 9], 4
    torch.set_num_threads(1)
    runs = RunsGraphEnv(graph, sc, ch, rows, seeds, reward="difference")
    if batched and not exact_by_blocks():
        pytest.skip("this CPU's vector width is unknown to rl_uav.simd: the runs' physics is computed run by run")
    assert runs.batched_physics == exact_by_blocks() and ((rows * users) % SIMD_BLOCK == 0) == (users == 32)
    monkeypatch.setattr(RunsGraphEnv, "batched_physics", property(lambda self: batched))
    alone = [GraphEnv(graph, sc, ch, rows, s, reward="difference") for s in seeds]
    td, tds = runs.reset(), [e.reset() for e in alone]
    moves = RandomLegalPolicy(3)
    for _ in range(sc.cfg.horizon):
        action = moves(td).get(("agents", "action"))
        for r, t in enumerate(tds):
            t.set(("agents", "action"), action[r * rows:(r + 1) * rows])
        td = runs.step(td).get("next")
        tds = [e.step(t).get("next") for e, t in zip(alone, tds)]
        together = torch.cat(tds)
        for key in together.keys(include_nested=True, leaves_only=True):
            assert torch.equal(td.get(key), together.get(key)), key


def results_of(d: Path) -> dict:
    res = json.loads((d / "results.json").read_text())
    res.pop("train_seconds")  # a batched run's is its share of its batch's training time
    return res


def checkpoint_of(d: Path) -> dict:
    return torch.load(d / "checkpoints" / "last.pt", weights_only=True)


def assert_same_checkpoint(a: dict, b: dict) -> None:
    assert a["episodes"] == b["episodes"] and a["fingerprint"] == b["fingerprint"]
    assert torch.equal(a["env_rng"], b["env_rng"]) and torch.equal(a["global_rng"]["torch"], b["global_rng"]["torch"])
    assert_same_state(filled(a["learner"]), filled(b["learner"]), "learner")


def filled(state: dict) -> dict:
    """A learner's state with its replay storage cut to the rows written (the rest of a
    ``LazyTensorStorage`` is allocated, never written: whatever memory held)."""
    if "buffer" not in state:
        return state
    n = int(state["buffer"]["_writer"]["_write_count"])  # (a full storage: every row, n past its end)

    def cut(x):
        return {k: cut(v) for k, v in x.items()} if isinstance(x, dict) else x[:n] if torch.is_tensor(x) and x.dim() else x

    storage = {**state["buffer"]["_storage"], "_storage": cut(state["buffer"]["_storage"]["_storage"])}
    return {**state, "buffer": {**state["buffer"], "_storage": storage}}


def assert_same_state(a, b, where: str) -> None:
    """Two (nested) state dicts equal to the last bit: tensors, numbers, the dicts' keys."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for k in a:
            assert_same_state(a[k], b[k], f"{where}.{k}")
    elif torch.is_tensor(a):
        assert torch.is_tensor(b) and torch.equal(a, b), where
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same_state(x, y, f"{where}[{i}]")
    else:
        assert a == b, where


def train_scalars(d: Path) -> dict[str, list[tuple[int, float]]]:
    """Every ``train/*`` scalar of the run dir's TensorBoard events (all event files), by step."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    out = {}
    for events in sorted({p.parent for p in d.rglob("events.out.tfevents.*")}):
        acc = EventAccumulator(str(events), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            if tag.startswith("train/") and tag != "train/episode_seconds":  # a time
                out.setdefault(tag, []).extend((e.step, e.value) for e in acc.Scalars(tag))
    return {k: sorted(v) for k, v in out.items()}


def compose(overrides: list[str]):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module

    from rl_uav.experiment.configs import register

    register()
    with initialize_config_module(config_module="rl_uav.conf", version_base="1.3"):
        return hydra_compose("train", overrides=overrides)


def job_in_process(cfg, out: Path, resume_state=None) -> dict:
    """What ``rl_uav.train`` does for one job, in this process."""
    from rl_uav.experiment.cli import typed
    from rl_uav.experiment.stage1 import graph_for
    from rl_uav.experiment.training import Task, train_and_evaluate
    from rl_uav.learners import LEARNERS
    from rl_uav.physics import make_scenario

    scenario = make_scenario(typed(cfg.scenario, "scenario"))
    channel = typed(cfg.channel, "channel")
    graph = graph_for(scenario, channel, typed(cfg.graph, "graph", num_uavs=scenario.cfg.num_uavs), log=lambda *_: None)
    learner = LEARNERS[cfg.algo.name](typed(cfg.algo, "algo"), Task(scenario, channel, graph).env_info(), int(cfg.seed))
    return train_and_evaluate(cfg, Task(scenario, channel, graph), learner, out, resume_state, log=lambda *_: None)


def assert_runs_equal_their_separate_jobs(cfgs, outs: list[Path], alone: list[Path]) -> None:
    """Each batched run's final state, handed over to its job, gives the separate job's
    results.json, checkpoint and TensorBoard scalars (40 episodes)."""
    from rl_uav.experiment.training import resume_state_for

    for cfg, out, separate in zip(cfgs, outs, alone, strict=True):
        handed = resume_state_for(cfg, out)  # the batch's final state, handed over to the job
        assert handed is not None and int(handed["episodes"]) == 40
        job_in_process(cfg, out, handed)
        assert results_of(out) == results_of(separate)
        assert_same_checkpoint(checkpoint_of(out), checkpoint_of(separate))
        assert train_scalars(out) == train_scalars(separate) != {}


def test_a_batch_refuses_a_job_that_another_process_is_running_and_trains_nothing(tmp_path, monkeypatch):
    """The batched launcher takes each job's folder lock as the separate job does: a job
    another live process holds (a second multirun over the same folders) is refused in one
    line naming the holder, before any run of the batch trains or writes."""
    import subprocess
    import sys

    from rl_uav.experiment import runlock
    from rl_uav.experiment.batched import train_jobs

    monkeypatch.chdir(tmp_path)
    cfgs = [compose(["+algo=iql", *TINY, "train.episodes=40", f"seed={s}"]) for s in (0, 1)]
    outs = [tmp_path / f"job{s}" for s in range(2)]
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time; from pathlib import Path; from rl_uav.experiment import runlock\n"
                               "runlock.acquire(Path(sys.argv[1])); print('held', flush=True); time.sleep(60)", str(outs[1])],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(runlock.FolderBusy, match=f"{outs[1]} is in use by another run \\(pid {holder.pid} "):
            train_jobs(cfgs, outs, log=lambda *_: None)
    finally:
        holder.kill()
        holder.wait()
        runlock.release(outs[0])
    assert not (outs[0] / "checkpoints").exists() and not (outs[1] / "checkpoints").exists()


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_iql_batched_over_three_seeds_equals_the_three_separate_runs(tmp_path, monkeypatch, variant):
    from rl_uav.experiment.batched import train_jobs

    monkeypatch.chdir(tmp_path)  # the graph cache
    cfgs = [compose(["+algo=iql", *TINY, *VARIANTS[variant], "train.episodes=40", f"seed={s}"]) for s in (0, 1, 2)]
    for s, cfg in enumerate(cfgs):
        job_in_process(cfg, tmp_path / f"alone{s}")
    outs = [tmp_path / f"batched{s}" for s in range(3)]
    assert train_jobs(cfgs, outs, log=lambda *_: None) == 3  # one batch of three runs
    assert_runs_equal_their_separate_jobs(cfgs, outs, [tmp_path / f"alone{s}" for s in range(3)])
    # the seeds did learn different tables: the equality above is run by run, not one run thrice
    assert not torch.equal(checkpoint_of(outs[0])["learner"]["q"], checkpoint_of(outs[1])["learner"]["q"])


# 4 envs x 32 users: each run's block aligned to the vector width, one physics computation for the stack
@pytest.mark.parametrize("variant, users", [("paper", 30), ("variants", 30), ("paper", 32)])
def test_iql_stacked_over_scenario_seeds_equals_the_separate_runs(tmp_path, monkeypatch, variant, users):
    """Two scenario seeds x two learning seeds as one batch (``StackedRunsEnv``), on graphs of
    different sizes: every run is its separate job, to the last bit."""
    from rl_uav.experiment.batched import train_jobs
    from rl_uav.experiment.training import Task

    monkeypatch.chdir(tmp_path)  # the graph cache
    pairs = [(sc, s) for sc in (0, 3) for s in (0, 1)]
    cfgs = [compose(["+algo=iql", *TINY, *VARIANTS[variant], "train.episodes=40", f"scenario.num_users={users}", f"scenario.seed={sc}",
                     f"seed={s}"]) for sc, s in pairs]
    graphs = [Task.from_config(cfgs[i]).graph for i in (0, 2)]
    assert graphs[0].neighbours.shape != graphs[1].neighbours.shape  # the padding is exercised
    for i, cfg in enumerate(cfgs):
        job_in_process(cfg, tmp_path / f"alone{i}")
    outs = [tmp_path / f"batched{i}" for i in range(4)]
    notes: list[str] = []
    assert train_jobs(cfgs, outs, log=notes.append) == 4
    assert [n for n in notes if n.startswith("batched:")] == ["batched: 4 runs of iql (scenario seeds [0, 3], seeds [0, 1]) in one batch"]
    assert_runs_equal_their_separate_jobs(cfgs, outs, [tmp_path / f"alone{i}" for i in range(4)])


def test_a_replay_learner_stacks_scenario_seeds_on_graphs_of_as_many_moves(tmp_path, monkeypatch):
    """VDN over 2 scenario seeds x 2 learning seeds: one batch on the grid (the same moves per
    waypoint in every scenario), one batch per scenario on condensed graphs with other numbers
    of moves (scenario seeds 0 and 3: D = 12 and 10); every job gets its results.json, and a
    run's process stream is its separate job's."""
    from rl_uav.experiment.batched import train_jobs
    from rl_uav.experiment.training import resume_state_for

    monkeypatch.chdir(tmp_path)  # the graph cache
    small = ["algo.hidden=16", "algo.batch_size=16", "algo.warmup_slots=4", "train.episodes=8"]
    grid = [a for a in TINY if not a.startswith("graph.")] + ["graph=grid", "graph.grid_spacing_m=200"]
    for graph, batches in ((grid, 1), ([*TINY, "graph=ra_qagc"], 2)):
        cfgs = [compose(["+algo=vdn", *graph, *small, f"scenario.seed={sc}", f"seed={s}"]) for sc in (0, 3) for s in (0, 1)]
        outs = [tmp_path / f"{batches}_{i}" for i in range(4)]
        notes: list[str] = []
        assert train_jobs(cfgs, outs, log=notes.append) == 4
        assert len([n for n in notes if n.startswith("batched:")]) == batches
        states = [resume_state_for(c, o) for c, o in zip(cfgs, outs)]
        assert all(st is not None and int(st["episodes"]) == 8 for st in states)
        for cfg, out, st in zip(cfgs, outs, states):
            job_in_process(cfg, out, st)
            assert (out / "results.json").is_file()
    # a run's process stream is its separate job's: the same draws (exploration, replay samples)
    job_in_process(cfgs[3], tmp_path / "alone")
    assert torch.equal(checkpoint_of(tmp_path / "alone")["global_rng"]["torch"], states[3]["global_rng"]["torch"])
    assert not torch.equal(states[0]["global_rng"]["torch"], states[1]["global_rng"]["torch"])


@pytest.mark.parametrize("users", [30, 32])  # 4 rows x 30 users: each run's block has a SIMD tail
@pytest.mark.parametrize("users_seen", [False, True])
def test_the_stacked_env_steps_each_scenarios_runs_as_their_separate_envs(users_seen, users):
    """Runs of two scenarios against their separate GraphEnvs, the same moves: every key equal
    to the last bit. Without user features, on graphs of different sizes: the graph's per-move
    keys padded to the larger graph with moves that are never legal. With them (the replay
    learners' observations: each scenario's users and gains), on grids of as many moves."""
    from rl_uav.condensation import GraphConfig, condense
    from rl_uav.envs import GraphEnv
    from rl_uav.envs.runs import RunsGraphEnv, StackedRunsEnv
    from rl_uav.simd import exact_by_blocks
    from rl_uav.learners import RandomLegalPolicy
    from rl_uav.physics import ChannelConfig, ScenarioConfig, make_scenario

    ch, rows = ChannelConfig(), 4
    torch.set_num_threads(1)
    setups = []
    for scenario_seed, spacing, seeds in ((2, 100.0, [0, 5]), (7, 100.0 if users_seen else 150.0, [3])):
        sc = make_scenario(ScenarioConfig(num_users=users, seed=scenario_seed, horizon=10))
        graph, _ = condense(sc, ch, GraphConfig(name="grid", grid_spacing_m=spacing, cache_dir=None))
        setups.append((sc, graph, seeds))
    assert (setups[0][1].neighbours.shape == setups[1][1].neighbours.shape) == users_seen
    env = StackedRunsEnv([RunsGraphEnv(g, sc, ch, rows, seeds, reward="difference", user_features=users_seen) for sc, g, seeds in setups])
    assert env.parts[0].batched_physics == exact_by_blocks() and env.physics_blocks == 3
    alone = [GraphEnv(g, sc, ch, rows, s, reward="difference", user_features=users_seen) for sc, g, seeds in setups for s in seeds]
    d = env.observation_spec["agents", "action_mask"].shape[-1]
    td, tds = env.reset(), [e.reset() for e in alone]
    moves = RandomLegalPolicy(3)
    for _ in range(10):
        action = moves(td).get(("agents", "action"))
        for r, t in enumerate(tds):
            t.set(("agents", "action"), action[r * rows:(r + 1) * rows])
        td = env.step(td).get("next")
        tds = [e.step(t).get("next") for e, t in zip(alone, tds)]
        assert (("agents", "neighbour_gain_db") in tds[0].keys(include_nested=True)) == users_seen
        assert set(td.keys(include_nested=True, leaves_only=True)) == set(tds[0].keys(include_nested=True, leaves_only=True))
        for key in tds[0].keys(include_nested=True, leaves_only=True):
            parts = [t.get(key) for t in tds]
            if key in (("agents", "neighbours"), ("agents", "action_mask"), ("agents", "observation")):
                got = td.get(key).split(rows)
                for p, g in zip(parts, got):  # the run's own moves, then padding
                    own = p.shape[-1]
                    assert torch.equal(g[..., :own], p), key
                    if key == ("agents", "action_mask"):
                        assert not g[..., own:].any() and g.shape[-1] == d
            else:
                assert torch.equal(td.get(key), torch.cat(parts)), key


def multirun(run, tmp_path: Path, name: str, *args: str) -> Path:
    sweep = tmp_path / name
    r = run("rl_uav.train", "-m", *args, f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    return sweep


def job_dirs(sweep: Path) -> dict[str, Path]:
    return {p.name: p for p in sweep.iterdir() if p.is_dir()}


def test_the_batched_launcher_writes_the_same_four_job_folders_as_the_basic_launcher(tmp_path, run):
    args = ["+algo=iql", *TINY, "train.episodes=40", "seed=0,1", "scenario.seed=0,1"]
    basic = job_dirs(multirun(run, tmp_path, "basic", *args))
    batched = job_dirs(multirun(run, tmp_path, "batched", "hydra/launcher=batched", *args))
    assert len(basic) == 4 and basic.keys() == batched.keys()
    for name in basic:
        a, b = basic[name], batched[name]
        assert results_of(a) == results_of(b)
        assert_same_checkpoint(checkpoint_of(a), checkpoint_of(b))
        for f in ("config.yaml", "overrides.yaml"):  # the job's own config, as the basic launcher writes it
            assert (a / ".hydra" / f).read_text() == (b / ".hydra" / f).read_text()
        assert (b / ".hydra" / "hydra.yaml").is_file()
        assert train_scalars(a) == train_scalars(b) != {}


def test_the_launcher_composes_a_group_once_and_its_copies_equal_hydras_composition():
    """Each job of a group but its first is a copy of the first's config with the seeds set:
    key for key Hydra's own composition (the bookkeeping of the overrides included)."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl
    from hydra._internal.utils import create_config_search_path
    from hydra.types import RunMode
    from omegaconf import OmegaConf

    from hydra_plugins.rl_uav_batched.batched_launcher import GroupComposer
    from rl_uav.experiment.configs import register
    from rl_uav.experiment.launchers import expose_launcher_plugin

    register()
    expose_launcher_plugin()
    loader = ConfigLoaderImpl(config_search_path=create_config_search_path("pkg://rl_uav.conf"))
    master = loader.load_configuration("train", overrides=["hydra/launcher=batched", "hydra.sweep.dir=sweep"], run_mode=RunMode.MULTIRUN)
    calls = []

    def hydras(master_config, overrides):
        calls.append(overrides)
        return loader.load_sweep_config(master_config, overrides)

    composer = GroupComposer(hydras)
    jobs = [[f"+experiment={e}", f"scenario.seed={s}", f"seed={l}", "train.episodes=40"] for e in ("ra_qagc", "gc_kmeans")
            for s in (0, 3) for l in (0, 12)]
    jobs.append(["+experiment=ra_qagc", "scenario.seed=0", "seed=+1", "train.episodes=40"])  # not a plain integer: composed
    copies = [composer(master, j) for j in jobs]
    assert calls == [jobs[0], jobs[4], jobs[8]]  # one composition per group, and the one it could not copy
    assert composer(master, jobs[1]) is not composer(master, jobs[1])  # every caller gets its own
    for job, config in zip(jobs, copies):
        hydra_own = loader.load_sweep_config(master, job)
        assert OmegaConf.to_yaml(config) == OmegaConf.to_yaml(hydra_own), job
    assert copies[5].seed == 12 and copies[5].scenario.seed == 0 and copies[5].hydra.job.override_dirname == \
        "+experiment=gc_kmeans,scenario.seed=0,seed=12,train.episodes=40"


def test_a_scheme_that_cannot_be_batched_runs_job_by_job_with_a_note(tmp_path, run):
    args = ["+algo=static", *(a for a in TINY if not a.startswith("algo.")), "seed=0,1"]
    sweep = tmp_path / "static"
    r = run("rl_uav.train", "-m", "hydra/launcher=batched", *args, f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    notes = [line for line in (r.stdout + r.stderr).splitlines() if "run one by one" in line]
    assert len(notes) == 1 and "static" in notes[0]
    basic = job_dirs(multirun(run, tmp_path, "basic", *args))
    batched = job_dirs(sweep)
    assert basic.keys() == batched.keys() and len(basic) == 2
    assert all(results_of(basic[n]) == results_of(batched[n]) for n in basic)


def test_bad_input_in_a_batched_sweep_is_one_line_and_exit_2(tmp_path, run):
    r = run("rl_uav.train", "-m", "hydra/launcher=batched", "+algo=iql", *TINY, "algo.alpha=2", "seed=0,1",
            f"hydra.sweep.dir={tmp_path / 's'}", cwd=tmp_path)
    assert r.returncode == 2
    errors = [line for line in r.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "algo.alpha" in errors[0]
    assert "Traceback" not in r.stderr


def wait_for_checkpoints(paths: list[Path], after_episode: int, timeout: float = 180) -> list[int]:
    """Block until every path holds a checkpoint past ``after_episode``; their episode counts."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        seen = []
        for path in paths:
            try:
                seen.append(int(torch.load(path, weights_only=True)["episodes"]))
            except Exception:  # not there yet (written atomically, never half)
                seen.append(-1)
        if min(seen) > after_episode:
            return seen
        time.sleep(0.02)
    raise AssertionError(f"no checkpoints past episode {after_episode} at {paths}")


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["iql", "vdn"])
def test_sigkill_mid_batch_then_resume_auto_equals_uninterrupted(tmp_path, run, algo):
    """IQL: the resumed batch equals the separate jobs. VDN (a replay learner, whose batched
    matmuls sum in another order than a separate job's): the resumed batch, whose runs may
    resume as batches of other sizes, equals the uninterrupted batch."""
    episodes = 400 if algo == "iql" else 120
    learner = ["algo.hidden=16", "algo.batch_size=16", "algo.warmup_slots=4"] if algo == "vdn" else []
    args = [f"+algo={algo}", *TINY, *learner, f"train.episodes={episodes}", "train.checkpoint_every=8", "seed=0,1,2",
            "train.resume=auto", "hydra.sweep.subdir=${hydra.job.num}"]  # (the override names make too long a folder name)
    # uninterrupted: the separate jobs (IQL), the batch (VDN)
    reference = job_dirs(multirun(run, tmp_path, "reference", *args, *(["hydra/launcher=batched"] if algo == "vdn" else [])))
    sweep = tmp_path / "killed"
    cmd = [sys.executable, "-m", "rl_uav.train", "-m", "hydra/launcher=batched", *args, f"hydra.sweep.dir={sweep}"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=dict(os.environ, PYTHONWARNINGS="ignore"), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    ckpts = [sweep / name / "checkpoints" / "last.pt" for name in reference]
    first = min(wait_for_checkpoints(ckpts, 0))
    wait_for_checkpoints(ckpts, first)  # training is under way in every run of the batch
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed_at = [int(torch.load(p, weights_only=True)["episodes"]) for p in ckpts]
    assert first < min(killed_at) and max(killed_at) < episodes  # killed mid-batch
    assert not any((p.parents[1] / "results.json").exists() for p in ckpts)
    resumed = job_dirs(multirun(run, tmp_path, "killed", "hydra/launcher=batched", *args))
    assert resumed.keys() == reference.keys()
    for name in reference:
        assert results_of(resumed[name]) == results_of(reference[name])
        assert_same_checkpoint(checkpoint_of(resumed[name]), checkpoint_of(reference[name]))


def test_seed_free_planners_of_a_batched_sweep_equal_their_separate_jobs(tmp_path, run):
    """The model-based planners share their searches and decisions across the learning seeds
    of one process (``Planner.seed_free``); each job's results.json is still its separate job's."""
    common = ["scenario=paper_mobile", *(a for a in TINY if not a.startswith("algo."))]
    args = ["+experiment=tracker,oracle,static_best", *common, "seed=0,1,2"]
    basic = job_dirs(multirun(run, tmp_path, "basic", *args))
    batched = job_dirs(multirun(run, tmp_path, "batched", "hydra/launcher=batched", *args))
    assert len(basic) == 9 and basic.keys() == batched.keys()
    for name in basic:
        assert results_of(basic[name]) == results_of(batched[name]), name
    # the basic launcher runs its jobs in one process too (and shares as well): the reference is a
    # job alone in its own process, one that comes after another seed in the sweep
    for scheme, seed in [("tracker", 2), ("oracle", 1)]:
        alone = tmp_path / f"alone_{scheme}"
        r = run("rl_uav.train", f"+experiment={scheme}", *common, f"seed={seed}", f"hydra.run.dir={alone}", cwd=tmp_path)
        assert r.returncode == 0, r.stderr[-3000:]
        twin = next(d for n, d in batched.items() if f"+experiment={scheme}," in n and f",seed={seed}," in n + ",")
        assert results_of(alone) == results_of(twin), scheme


def test_planners_of_one_task_share_one_utility_and_plan_each_state_once(monkeypatch):
    from rl_uav.condensation import GraphConfig, condense
    from rl_uav.experiment.training import Task
    from rl_uav.physics import ChannelConfig, ScenarioConfig, make_scenario
    from rl_uav.planners import RandomMoves, RandomMovesConfig, Tracker, TrackerConfig

    scenario = make_scenario(ScenarioConfig(num_users=30, horizon=6, mobility="hotspot_cycle"))
    channel = ChannelConfig()
    graph, _ = condense(scenario, channel, GraphConfig(name="kmeans", n0=300, n_cand=30, m=12, cache_dir=None))
    task = Task(scenario, channel, graph)
    a, b = (Tracker(TrackerConfig(horizon=2, max_rounds=2), task, seed) for seed in (0, 1))
    assert a.utility is b.utility  # the same task's content: one gain table, one set of searches
    planned = []
    real = Tracker.next_waypoints
    monkeypatch.setattr(Tracker, "next_waypoints", lambda self, w, s: planned.append(s) or real(self, w, s))
    states = graph.deployment.view(1, -1)
    first = a.decide(states, 0)
    assert planned == [0] and torch.equal(b.decide(states, 0), first) and planned == [0]  # b reused a's plan
    assert b.warm.keys() == a.warm.keys() != set()  # with the warm starts a's planning left
    other = Tracker(TrackerConfig(horizon=3, max_rounds=2), task, 0)  # another config: its own decisions
    other.decide(states, 0)
    assert planned == [0, 0]
    r = RandomMoves(RandomMovesConfig(), task, 0)  # draws from its seed: never shares
    assert not r.seed_free and r.utility is not a.utility

    class NoisyTracker(Tracker):  # a plug-in's subclass that may draw from its seed
        pass

    assert Tracker.seed_free and not NoisyTracker.seed_free and NoisyTracker(TrackerConfig(horizon=2), task, 0).utility is not a.utility
