"""The train command end to end: outputs, errors, resume, multirun."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import torch

TINY = [
    "scenario.num_users=30", "scenario.horizon=10", "graph.n0=300", "graph.n_cand=30", "graph.m=20",
    "graph.i_max=200", "graph.chains=4", "eval.fading_draws=4", "train.num_envs=4", "algo.eps_decay_episodes=40",
]


def results(d):
    return json.loads((Path(d) / "results.json").read_text())


def reference_and_background(run, tmp_path, args, name, **popen):
    """An uninterrupted reference run, then the same run started in the background in ``name``."""
    ref = run("rl_uav.train", *args, f"hydra.run.dir={tmp_path / 'ref'}", cwd=tmp_path)
    assert ref.returncode == 0, ref.stderr[-3000:]
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    cmd = [sys.executable, "-m", "rl_uav.train", *args, f"hydra.run.dir={tmp_path / name}"]
    return subprocess.Popen(cmd, cwd=tmp_path, env=env, **popen)


def test_train_end_to_end_writes_events_results_checkpoint_and_figures(tmp_path, run):
    r = run("rl_uav.train", "+algo=iql", *TINY, "train.episodes=40", f"hydra.run.dir={tmp_path / 'run'}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    out = tmp_path / "run"
    res = results(out)
    keys = {"total_mbps", "priority_mbps", "per_user_mbps", "outage_fraction", "jain", "utility"}
    assert set(res["time_avg"]) == keys and set(res["final"]) == keys
    assert res["train_seconds"] > 0 and res["episodes"] == 40
    assert len(res["time_avg"]["per_user_mbps"]) == 30
    events = list((out / "tb").glob("events.out.tfevents.*"))
    assert events and sum(e.stat().st_size for e in events) > 1000
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tags = set()
    for e in events:
        acc = EventAccumulator(str(e))
        acc.Reload()
        tags |= set(acc.Tags()["scalars"]) | set(acc.Tags()["images"])
    for tag in ("train/reward", "train/total_mbps", "train/priority_mbps", "train/epsilon", "train/td_error", "train/episode_seconds", "eval/final/total_mbps"):
        assert tag in tags
    assert {"figures/deployment_map", "figures/rate_cdf", "figures/trajectories"} <= tags
    for f in ("deployment_map", "rate_cdf", "trajectories"):
        assert (out / "figures" / f"{f}.png").stat().st_size > 10_000
    state = torch.load(out / "checkpoints" / "last.pt", weights_only=True)
    assert state["episodes"] == 40 and state["learner"]["q"].shape[0] == 3
    assert "reusing" not in r.stdout + r.stderr  # first run made the graph ...
    r2 = run("rl_uav.train", "+algo=static", *TINY[:-1], f"hydra.run.dir={tmp_path / 'static'}", cwd=tmp_path)
    assert r2.returncode == 0 and "reusing" in r2.stdout + r2.stderr  # ... the second one reused it
    st = results(tmp_path / "static")
    assert st["episodes"] == 0 and st["train_seconds"] == 0


def test_missing_algo_is_one_line(run, tmp_path):
    r = run("rl_uav.train", f"hydra.run.dir={tmp_path}", cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.strip() == "error: algo is required: add +algo=<iql|static>"


def test_bad_algo_value_is_one_line(run, tmp_path):
    r = run("rl_uav.train", "+algo=iql", "algo.alpha=2", f"hydra.run.dir={tmp_path}", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.strip() == "error: algo.alpha must be in (0, 1], got 2.0"


def test_resume_after_a_stop_equals_an_uninterrupted_run(tmp_path, run):
    full = run("rl_uav.train", "+algo=iql", *TINY, "train.episodes=48", f"hydra.run.dir={tmp_path / 'full'}", cwd=tmp_path)
    assert full.returncode == 0, full.stderr[-3000:]
    half = run("rl_uav.train", "+algo=iql", *TINY, "train.episodes=24", f"hydra.run.dir={tmp_path / 'half'}", cwd=tmp_path)
    assert half.returncode == 0
    rest = run("rl_uav.train", "+algo=iql", *TINY, "train.episodes=48", f"train.resume={tmp_path / 'half'}", f"hydra.run.dir={tmp_path / 'rest'}", cwd=tmp_path)
    assert rest.returncode == 0, rest.stderr[-3000:]
    a, b = results(tmp_path / "full"), results(tmp_path / "rest")
    assert a["time_avg"] == b["time_avg"] and a["final"] == b["final"] and a["trajectory"] == b["trajectory"]


def test_sigkill_at_any_point_then_resume_equals_uninterrupted(tmp_path, run):
    args = ["+algo=iql", *TINY, "train.episodes=1200", "train.checkpoint_every=8", "train.progress=false"]
    proc = reference_and_background(run, tmp_path, args, "killed", stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ckpt = tmp_path / "killed" / "checkpoints" / "last.pt"
    deadline = time.time() + 120
    while not ckpt.exists() and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)  # somewhere in the middle of training
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    state = torch.load(ckpt, weights_only=True)  # the checkpoint survived the kill intact
    assert 0 < state["episodes"] < 1200  # killed mid-run
    res = run("rl_uav.train", *args, f"train.resume={ckpt}", f"hydra.run.dir={tmp_path / 'resumed'}", cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    a, b = results(tmp_path / "ref"), results(tmp_path / "resumed")
    assert a["time_avg"] == b["time_avg"] and a["final"] == b["final"] and a["episodes"] == b["episodes"]


def test_resume_with_another_config_is_refused(tmp_path, run):
    first = run("rl_uav.train", "+algo=iql", *TINY, "train.episodes=8", f"hydra.run.dir={tmp_path / 'a'}", cwd=tmp_path)
    assert first.returncode == 0
    r = run("rl_uav.train", "+algo=iql", *TINY, "seed=5", f"train.resume={tmp_path / 'a'}", f"hydra.run.dir={tmp_path / 'b'}", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.strip().startswith("error: train.resume holds a checkpoint of a different configuration")


def test_multirun_sweep_writes_results_per_job(tmp_path, run):
    r = run("rl_uav.train", "-m", "+algo=iql,static", "graph=ra_qagc,kmeans", "seed=0,1", *TINY[:-1], "train.episodes=8", "logger.figures=false",
            f"hydra.sweep.dir={tmp_path / 'sweep'}", cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    found = sorted((tmp_path / "sweep").glob("*/results.json"))
    assert len(found) == 8
    seen = {(json.loads(p.read_text())["algo"], json.loads(p.read_text())["graph"], json.loads(p.read_text())["seed"]) for p in found}
    assert seen == {(a, g, s) for a in ("iql", "static") for g in ("ra_qagc", "kmeans") for s in (0, 1)}
    table = run("rl_uav.report", str(tmp_path / "sweep"))
    assert table.returncode == 0, table.stderr
    for algo in ("iql", "static"):
        for graph in ("ra_qagc", "kmeans"):
            assert f"| {algo} | {graph} | 2 |" in table.stdout
    empty = run("rl_uav.report", str(tmp_path / "nothing-here"))
    assert empty.returncode == 2 and empty.stderr.startswith("error: no results.json under")


def test_ctrl_c_stops_between_batches_and_resume_equals_uninterrupted(tmp_path, run):
    args = ["+algo=iql", *TINY, "train.episodes=3000", "train.checkpoint_every=100000", "train.progress=false"]
    proc = reference_and_background(run, tmp_path, args, "int", stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    events = tmp_path / "int" / "tb"
    deadline = time.time() + 120
    while not (events.exists() and any(events.iterdir())) and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)  # training is under way; the only checkpoint would be the final one
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, out[-2000:]
    assert "continue with train.resume=" in out
    state = torch.load(tmp_path / "int" / "checkpoints" / "last.pt", weights_only=True)
    assert 0 < state["episodes"] < 3000  # written on the interrupt, not at the end
    res = run("rl_uav.train", *args, f"train.resume={tmp_path / 'int'}", f"hydra.run.dir={tmp_path / 'resumed'}", cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    a, b = results(tmp_path / "ref"), results(tmp_path / "resumed")
    assert a["time_avg"] == b["time_avg"] and a["final"] == b["final"]
