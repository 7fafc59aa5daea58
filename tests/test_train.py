"""The train command end to end: outputs, errors, resume, multirun."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from tests.conftest import cli_env

# figures off: drawing them costs a few seconds a run, and one test checks them (it turns them on)
TINY = [
    "scenario.num_users=30", "scenario.horizon=10", "graph.n0=300", "graph.n_cand=30", "graph.m=20",
    "graph.i_max=200", "graph.chains=4", "eval.fading_draws=4", "logger.figures=false", "train.num_envs=4", "algo.eps_decay_episodes=40",
]
WITH_FIGURES = [a if a != "logger.figures=false" else "logger.figures=true" for a in TINY]


# small networks: the resume tests check exactness, not learning
ALGO = {
    "iql": ["+algo=iql", "algo.eps_decay_episodes=40"],
    "dqn": ["+algo=dqn", "algo.eps_decay_episodes=40", "algo.hidden=32", "algo.batch_size=32", "algo.buffer_size=2000", "algo.warmup_slots=2"],
    "gnn_ac": ["+algo=gnn_ac", "algo.hidden=8", "algo.epochs=1", "algo.minibatch_size=20"],
    # n-step returns here: their pending slots must survive a checkpoint (dqn covers n_step=1)
    "vdn": ["+algo=vdn", "algo.eps_decay_episodes=40", "algo.hidden=16", "algo.batch_size=32", "algo.buffer_size=2000", "algo.warmup_slots=2",
            "algo.n_step=3"],
}
EPISODES = {"iql": 300, "vdn": 200, "iql_moving": 300}
# moving users (crowds migrating between venues), IQL with the slot's phase in its state and the
# step sizes and mean-channel reward of the moving-users variants: the SIGKILL test runs it too
MOVING = ["+algo=iql", "algo.eps_decay_episodes=40", "scenario.mobility=migration", "scenario.venue_distance_m=300",
          "scenario.user_speed_mps=1.4", "scenario.slot_s=60", "scenario.v_max_mps=2.5", "algo.state=waypoint_phase", "algo.phases=3",
          "algo.step_size=visits", "algo.reward_channel=mean"]


def results(d):
    return json.loads((Path(d) / "results.json").read_text())


def reference_and_background(run, tmp_path, args, name, **popen):
    """An uninterrupted reference run, then the same run started in the background in ``name``."""
    ref = run("rl_uav.train", *args, f"hydra.run.dir={tmp_path / 'ref'}", cwd=tmp_path)
    assert ref.returncode == 0, ref.stderr[-3000:]
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    cmd = [sys.executable, "-m", "rl_uav.train", *args, f"hydra.run.dir={tmp_path / name}"]
    return subprocess.Popen(cmd, cwd=tmp_path, env=env, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL), **popen)


def test_train_end_to_end_writes_events_results_checkpoint_and_figures(tmp_path, run):
    r = run("rl_uav.train", "+algo=iql", *WITH_FIGURES, "train.episodes=40", f"hydra.run.dir={tmp_path / 'run'}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    out = tmp_path / "run"
    res = results(out)
    keys = {"total_mbps", "priority_mbps", "per_user_mbps", "outage_fraction", "jain", "utility"}
    assert set(res["time_avg"]) == keys and set(res["final"]) == keys
    assert res["train_seconds"] > 0 and res["episodes"] == 40
    assert len(res["time_avg"]["per_user_mbps"]) == 30
    events = list((out / "tb").glob("events.out.tfevents.*"))
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tags, scalars = set(), {}
    for e in events:
        acc = EventAccumulator(str(e))
        acc.Reload()
        tags |= set(acc.Tags()["scalars"]) | set(acc.Tags()["images"])
        scalars.update({t: acc.Scalars(t) for t in acc.Tags()["scalars"]})
    for tag in ("train/reward", "train/total_mbps", "train/priority_mbps", "train/epsilon", "train/td_error", "train/episode_seconds", "eval/final/total_mbps"):
        assert tag in tags
    # one point per episode boundary (40 episodes / 4 parallel), epsilon on its linear schedule
    assert [ev.step for ev in scalars["train/reward"]] == list(range(4, 44, 4))
    assert [round(ev.value, 4) for ev in scalars["train/epsilon"]][:2] == [1.0, round(1 - 0.95 * 4 / 40, 4)]
    assert scalars["eval/final/total_mbps"][0].value == pytest.approx(res["final"]["total_mbps"], rel=1e-6)
    assert {"figures/deployment_map", "figures/rate_cdf", "figures/trajectories"} <= tags
    import matplotlib.image as mpimg

    for f in ("deployment_map", "rate_cdf", "trajectories"):
        img = mpimg.imread(out / "figures" / f"{f}.png")
        assert img.ndim == 3 and min(img.shape[:2]) >= 300 and float(img[..., :3].std()) > 0.01  # a drawn picture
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
    assert r.stderr.strip() == "error: algo is required: add +algo=<iql|dqn|gnn_ac|static|vdn|mappo|static_best|tracker|oracle|random_moves>"


def test_the_forked_cli_runner_gives_what_a_real_subprocess_gives(run, tmp_path):
    # the CLI tests run commands forked from a process with torch imported (tests/cli_runner.py):
    # a refusal and a finished run must look the same as from `python -m` in a fresh interpreter
    cases = {"refused": (["+algo=iql", "algo.alpha=2"], 2), "ok": (["+algo=iql", *TINY, "train.episodes=8", "train.progress=false"], 0)}
    for name, (args, status) in cases.items():
        forked = run("rl_uav.train", *args, f"hydra.run.dir={tmp_path / name / 'forked'}", cwd=tmp_path)
        real = subprocess.run([sys.executable, "-m", "rl_uav.train", *args, f"hydra.run.dir={tmp_path / name / 'real'}"], cwd=tmp_path,
                              env=cli_env(), capture_output=True, text=True, timeout=300)
        assert forked.returncode == real.returncode == status, real.stderr[-2000:]
        if name == "refused":
            assert forked.stderr == real.stderr and forked.stdout == real.stdout
            continue
        a, b = results(tmp_path / name / "forked"), results(tmp_path / name / "real")
        assert a["time_avg"] == b["time_avg"] and a["trajectory"] == b["trajectory"]

        def summary(r):  # the last stdout line: the run's summary, but for its folder and timing
            return {k: v for k, v in json.loads(r.stdout.strip().splitlines()[-1]).items() if k not in ("dir", "train_seconds")}

        assert summary(forked) == summary(real)


def test_algo_name_must_match_its_group(run, tmp_path):
    r = run("rl_uav.train", "+algo=iql", "algo.name=static", f"hydra.run.dir={tmp_path}", cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.strip() == "error: algo.name is static but the algo group is iql: choose the algorithm with +algo=static, not algo.name"
    r = run("rl_uav.train", "+algo=iql", "algo.name=dqn", f"hydra.run.dir={tmp_path}", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.strip().startswith("error: algo.name is dqn but the algo group is iql")
    r = run("rl_uav.train", "+algo=iql", "algo.name=sarsa", f"hydra.run.dir={tmp_path}", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.strip() == "error: algo.name must be one of iql, dqn, gnn_ac, static, vdn, mappo, static_best, tracker, oracle, random_moves, got 'sarsa'"


def test_bad_algo_value_is_one_line(run, tmp_path):
    r = run("rl_uav.train", "+algo=iql", "algo.alpha=2", f"hydra.run.dir={tmp_path}", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.strip() == "error: algo.alpha must be in (0, 1], got 2.0"


# a fresh user layout every episode (drawn from the env's seeded stream, which the checkpoint holds)
RESAMPLE = [*ALGO["vdn"], "scenario.resample=episode"]
# kickstarted from static_best on fresh layouts: the teacher's weight reaches 0 after the stop
TEACHER = [*ALGO["gnn_ac"], "scenario.resample=episode", "algo.teacher=static_best", "algo.teacher_episodes=32"]
# with the map in the actor and the critic, and the teacher's own passes
MAP = [*TEACHER, "algo.global_view=true", "algo.teacher_epochs=1"]
# the fleet's deployment, picked in sequence, taught the teacher's with teacher-forced passes (its own generator)
# on layouts replayed from all training so far (the replay is in the checkpoint), then not
DEPLOYMENT = [*TEACHER, "algo.action=deployment", "algo.deployment_layers=1", "algo.teacher_epochs=1", "algo.teacher_replay=16",
              "algo.teacher_replay_batch=4"]


@pytest.mark.parametrize("algo", [*ALGO, "vdn_resample", "gnn_ac_teacher", "gnn_ac_map", "gnn_ac_deployment"])
def test_resume_after_a_stop_equals_an_uninterrupted_run(tmp_path, run, algo):
    a_ = {**ALGO, "vdn_resample": RESAMPLE, "gnn_ac_teacher": TEACHER, "gnn_ac_map": MAP, "gnn_ac_deployment": DEPLOYMENT}[algo]
    full = run("rl_uav.train", *a_, *TINY[:-1], "train.episodes=48", f"hydra.run.dir={tmp_path / 'full'}", cwd=tmp_path)
    assert full.returncode == 0, full.stderr[-3000:]
    half = run("rl_uav.train", *a_, *TINY[:-1], "train.episodes=24", f"hydra.run.dir={tmp_path / 'half'}", cwd=tmp_path)
    assert half.returncode == 0
    rest = run("rl_uav.train", *a_, *TINY[:-1], "train.episodes=48", f"train.resume={tmp_path / 'half'}", f"hydra.run.dir={tmp_path / 'rest'}", cwd=tmp_path)
    assert rest.returncode == 0, rest.stderr[-3000:]
    a, b = results(tmp_path / "full"), results(tmp_path / "rest")
    assert a["time_avg"] == b["time_avg"] and a["final"] == b["final"] and a["trajectory"] == b["trajectory"]


def wait_for_checkpoint(path: Path, after_episode: int = 0, timeout: float = 180) -> int:
    """Block until ``path`` holds a checkpoint past ``after_episode``; return its episode count."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        if path.exists():
            try:
                episodes = int(torch.load(path, weights_only=True)["episodes"])
            except Exception:  # never half-written (atomic), but it may vanish under an os.replace
                episodes = -1
            if episodes > after_episode:
                return episodes
        time.sleep(0.02)
    raise AssertionError(f"no checkpoint past episode {after_episode} at {path}")


# the kill tests the checkpoint's atomicity and completeness: tabular state (static and moving
# users) and a deep learner's with a replay buffer; every learner's exact resume is tested above
@pytest.mark.parametrize("algo", ["iql", "iql_moving", "vdn"])
def test_sigkill_after_a_checkpoint_then_resume_equals_uninterrupted(tmp_path, run, algo):
    args = [*{**ALGO, "iql_moving": MOVING}[algo], *TINY[:-1], f"train.episodes={EPISODES[algo]}", "train.checkpoint_every=8", "train.progress=false"]
    proc = reference_and_background(run, tmp_path, args, "killed", stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ckpt = tmp_path / "killed" / "checkpoints" / "last.pt"
    first = wait_for_checkpoint(ckpt)
    wait_for_checkpoint(ckpt, after_episode=first)  # a second one: training is under way
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    state = torch.load(ckpt, weights_only=True)  # the checkpoint survived the kill intact
    assert first < state["episodes"] < EPISODES[algo]  # killed mid-run
    res = run("rl_uav.train", *args, f"train.resume={ckpt}", f"hydra.run.dir={tmp_path / 'resumed'}", cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    a, b = results(tmp_path / "ref"), results(tmp_path / "resumed")
    assert a["time_avg"] == b["time_avg"] and a["final"] == b["final"] and a["episodes"] == b["episodes"]
    assert a["trajectory"] == b["trajectory"]


def test_the_tier_ablation_scores_the_run_as_it_was_and_hides_only_the_tier_from_the_policy(tmp_path, run, monkeypatch):
    """``experiments/studies/ablate_tier.py``: with the observation as it is, the trained policy scores
    what the run's own zero-shot evaluation wrote; the hidden-tier wrapper changes only the
    tier column of what the policy sees (zeroed, or permuted among the users), never the
    environment's observation; a learner that does not observe the users is refused in one line."""
    import importlib.util

    import torch
    from tensordict import TensorDict
    from tensordict.nn import TensorDictModuleBase

    spec = importlib.util.spec_from_file_location("ablate_tier", Path(__file__).resolve().parents[1] / "experiments" / "studies" / "ablate_tier.py")
    ablate_tier = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ablate_tier)
    monkeypatch.chdir(tmp_path)  # (the graph cache of the in-process evaluation goes here)
    args = ["+experiment=igcvis", *ALGO["gnn_ac"][1:], *TINY[:-1], "train.episodes=8", "eval.scenario_seeds=[3]"]
    trained = run("rl_uav.train", *args, f"hydra.run.dir={tmp_path / 'gnn'}", cwd=tmp_path)
    assert trained.returncode == 0, trained.stderr[-3000:]
    scores = ablate_tier.ablate(tmp_path / "gnn", None)
    zero_shot = results(tmp_path / "gnn")["zero_shot"]["3"]["time_avg"]
    assert scores["as_is"] == [(zero_shot["total_mbps"], zero_shot["priority_mbps"], zero_shot["utility"])]
    assert set(scores) == {"as_is", "zero", "shuffle"} and all(len(v) == 1 for v in scores.values())

    class Seen(TensorDictModuleBase):  # records the tiers it is shown, moves every UAV to its first neighbour
        in_keys, out_keys = ["users"], [("agents", "action")]

        def forward(self, td):
            self.tiers = td.get("users")[..., 2].clone()
            td.set(("agents", "action"), torch.zeros(2, 3, dtype=torch.long))
            return td

    tiers = torch.tensor([[1.0, 0.0, 0.0, 1.0, 0.0]]).expand(2, 5)
    users = torch.cat([torch.rand(2, 5, 2), tiers.unsqueeze(-1)], -1)
    for mode in ("zero", "shuffle"):
        td = TensorDict({"users": users.clone()}, batch_size=[2])
        inner = Seen()
        hide = ablate_tier.HiddenTiers(inner, mode, num_users=5, seed=0)
        out = hide(td)
        assert torch.equal(out.get("users"), users) and out.get(("agents", "action")).shape == (2, 3)  # the env's own: unchanged
        if mode == "zero":
            assert not inner.tiers.any()
        else:  # the same priority users' tiers, permuted among the users (this permutation moves them)
            assert torch.equal(inner.tiers, tiers[..., hide.order]) and not torch.equal(inner.tiers, tiers)
    iql = run("rl_uav.train", "+algo=iql", *TINY, "train.episodes=4", f"hydra.run.dir={tmp_path / 'iql'}", cwd=tmp_path)
    assert iql.returncode == 0, iql.stderr[-3000:]
    with pytest.raises(SystemExit, match="does not observe the users"):
        ablate_tier.ablate(tmp_path / "iql", None)

def test_a_checkpoint_written_before_a_field_existed_matches_only_that_fields_old_value():
    """Every gnn_ac option added later (agent ids, coverage links) is off in the runs written
    before it: their checkpoints resume, and are scored again, as that value."""
    from rl_uav.experiment.checkpoints import same_run

    old = {"algo": {"name": "gnn_ac", "hidden": 64}, "seed": 0}
    later = {"agent_id": (False, True), "coverage": (False, True), "global_view": (False, True), "teacher": ("none", "static_best"),
             "teacher_coef": (1.0, 2.0), "teacher_episodes": (2500, 100), "teacher_epochs": (0, 4), "action": ("move", "deployment"),
             "deployment_layers": (3, 1), "teacher_replay": (0, 100), "teacher_replay_batch": (64, 8)}
    for field, (then, other) in later.items():
        now = {"algo": {"name": "gnn_ac", "hidden": 64, **{f: v[0] for f, v in later.items()}}, "seed": 0}
        assert same_run(json.dumps(old), json.dumps(now)), field
        now["algo"][field] = other
        assert not same_run(json.dumps(old), json.dumps(now)), field
    # the options removed for measuring no lift: a checkpoint of a run that had the value today's code
    # repeats resumes; one that had another value is of a run today's code cannot repeat
    removed = {"teacher_assignment": ("slot", "episode"), "teacher_goal_coef": (0.0, 1.0), "map_layers": (0, 2), "deployment_marginal": (False, True)}
    now = {"algo": {"name": "gnn_ac", "hidden": 64}, "seed": 0}
    for field, (kept, other) in removed.items():
        assert same_run(json.dumps({"algo": {"name": "gnn_ac", "hidden": 64, field: kept}, "seed": 0}), json.dumps(now)), field
        assert not same_run(json.dumps({"algo": {"name": "gnn_ac", "hidden": 64, field: other}, "seed": 0}), json.dumps(now)), field

def test_resume_with_another_config_is_refused(tmp_path, run):
    first = run("rl_uav.train", "+algo=iql", *TINY, "train.episodes=8", f"hydra.run.dir={tmp_path / 'a'}", cwd=tmp_path)
    assert first.returncode == 0
    r = run("rl_uav.train", "+algo=iql", *TINY, "seed=5", f"train.resume={tmp_path / 'a'}", f"hydra.run.dir={tmp_path / 'b'}", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.strip().startswith("error: train.resume holds a checkpoint of a different configuration")


def test_a_finished_run_is_scored_again_with_its_behaviour_policy_without_training(tmp_path, run):
    """``train.resume=<checkpoint> eval.policy=behaviour``: the evaluation settings are not part
    of the run's identity, so the trained policy is scored again, sampled, with no training;
    the sampled rollouts are seeded (the same twice) and reported as a scheme of their own."""
    from rl_uav.reporting.schemes import named_scheme
    from rl_uav.reporting.tables import paper_name

    args = ["+experiment=igcvis", *ALGO["gnn_ac"][1:], *TINY[:-1], "train.episodes=8"]
    first = run("rl_uav.train", *args, f"hydra.run.dir={tmp_path / 'greedy'}", cwd=tmp_path)
    assert first.returncode == 0, first.stderr[-3000:]
    again = run("rl_uav.train", *args, "eval.policy=behaviour", f"train.resume={tmp_path / 'greedy'}", f"hydra.run.dir={tmp_path / 'b1'}",
                cwd=tmp_path)
    assert again.returncode == 0, again.stderr[-3000:]
    # the same through experiments/reproduce/rescore.py, which reruns a folder of runs with their own overrides
    rescore = [sys.executable, str(Path(__file__).resolve().parents[1] / "experiments" / "reproduce" / "rescore.py"), str(tmp_path / "greedy"), str(tmp_path / "b2")]
    r = subprocess.run([*rescore, "eval.policy=behaviour"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    refused = subprocess.run([*rescore, "seed=3"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert refused.returncode == 2 and "only eval.* settings" in refused.stderr.strip().splitlines()[-1]
    greedy, b1, b2 = results(tmp_path / "greedy"), results(tmp_path / "b1"), results(tmp_path / "b2")
    assert b1["episodes"] == greedy["episodes"] == 8 and b1["train_seconds"] == greedy["train_seconds"]  # nothing trained
    assert b1["time_avg"] == b2["time_avg"] and b1["trajectory"] == b2["trajectory"]
    assert b1["trajectory"] != greedy["trajectory"]  # sampled moves, not the argmax
    assert (greedy["eval_policy"], b1["eval_policy"]) == ("greedy", "behaviour")
    assert named_scheme(b1) == "igcvis/behaviour" and paper_name(named_scheme(b1)) == "iGCVis (GVis&Comm), behaviour policy"
    from rl_uav.errors import ConfigError
    from rl_uav.experiment.configs import EvalConfig

    with pytest.raises(ConfigError, match="eval.policy"):
        EvalConfig(policy="sampled").validate()


def test_multirun_sweep_writes_results_per_job(tmp_path, run):
    r = run("rl_uav.train", "-m", "+algo=iql,static", "graph=ra_qagc,kmeans", "seed=0,1", *TINY[:-1], "train.episodes=8",
            f"hydra.sweep.dir={tmp_path / 'sweep'}", cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    found = sorted((tmp_path / "sweep").glob("*/results.json"))
    assert len(found) == 8
    seen = {(json.loads(p.read_text())["algo"], json.loads(p.read_text())["graph"], json.loads(p.read_text())["seed"]) for p in found}
    assert seen == {(a, g, s) for a in ("iql", "static") for g in ("ra_qagc", "kmeans") for s in (0, 1)}
    table = run("rl_uav.report", str(tmp_path / "sweep"))
    assert table.returncode == 0, table.stderr
    # jobs without +experiment are named <algo>@<graph>, shown by the paper's row names
    for name in ("RA-QAGC", "GC-km", "extra: static on ra_qagc", "extra: static on kmeans"):
        assert f"| {name} | 2 |" in table.stdout
    empty = run("rl_uav.report", str(tmp_path / "nothing-here"))
    assert empty.returncode == 2 and empty.stderr.startswith("error: ") and "nothing-here: not a directory" in empty.stderr


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_stops_at_an_episode_boundary_and_resume_equals_uninterrupted(sig, status, tmp_path, run):
    args = ["+algo=iql", *TINY, "train.episodes=400", "train.checkpoint_every=100", "train.progress=false"]
    proc = reference_and_background(run, tmp_path, args, "int", stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ckpt = tmp_path / "int" / "checkpoints" / "last.pt"
    first = wait_for_checkpoint(ckpt)  # the periodic checkpoint at episode 100
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == status, out[-2000:]
    assert "continue with train.resume=" in out and "Traceback" not in out
    state = torch.load(ckpt, weights_only=True)
    assert first <= state["episodes"] < 400 and state["episodes"] % 4 == 0  # written on the signal, at a boundary
    res = run("rl_uav.train", *args, f"train.resume={tmp_path / 'int'}", f"hydra.run.dir={tmp_path / 'resumed'}", cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    a, b = results(tmp_path / "ref"), results(tmp_path / "resumed")
    assert a["time_avg"] == b["time_avg"] and a["final"] == b["final"]


def test_ctrl_c_during_stage_1_is_one_line(tmp_path):
    # a long exhaustive search: Hydra has made the run dir, the app is in stage 1
    run_dir = tmp_path / "opt"
    cmd = [sys.executable, "-m", "rl_uav.condense", "graph=optimal", "graph.n0=2000", "graph.n_cand=1000",
           "graph.exhaustive_limit=1000000000000", "graph.cache_dir=null", f"hydra.run.dir={run_dir}"]
    # a shell that runs the suite in the background starts it with SIGINT ignored, and
    # the child would inherit that: give it the default disposition, as a terminal would
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=dict(os.environ, PYTHONWARNINGS="ignore"), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        marker = run_dir / ".hydra" / "overrides.yaml"
        deadline = time.time() + 120
        while not marker.exists() and proc.poll() is None and time.time() < deadline:
            time.sleep(0.02)
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        time.sleep(1.0)  # past Hydra's own start-up, inside the search (which takes minutes)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130
    assert err.strip().splitlines()[-1].startswith("interrupted (Ctrl-C)") and "Traceback" not in err
    assert not (run_dir / "summary.json").exists()


def test_resume_refuses_an_edited_users_csv_and_the_graph_cache_follows_its_content(tmp_path, run):
    csv = tmp_path / "users.csv"
    csv.write_text((Path(__file__).resolve().parents[1] / "examples" / "users.csv").read_text())
    args = ["+algo=iql", "scenario=csv", f"scenario.users_csv={csv}", *TINY[1:], "train.episodes=8"]
    a = run("rl_uav.train", *args, f"hydra.run.dir={tmp_path / 'a'}", cwd=tmp_path)
    assert a.returncode == 0, a.stderr[-2000:]
    again = run("rl_uav.train", *args, f"hydra.run.dir={tmp_path / 'a2'}", cwd=tmp_path)
    assert "reusing" in again.stdout + again.stderr
    lines = csv.read_text().splitlines()
    csv.write_text("\n".join(lines[:1] + ["5.0,5.0,1"] + lines[2:]) + "\n")  # one user moved, same count and tier
    r = run("rl_uav.train", *args, f"train.resume={tmp_path / 'a'}", f"hydra.run.dir={tmp_path / 'b'}", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.strip().startswith("error: train.resume holds a checkpoint of a different configuration")
    fresh = run("rl_uav.train", *args, f"hydra.run.dir={tmp_path / 'c'}", cwd=tmp_path)
    assert fresh.returncode == 0 and "reusing" not in fresh.stdout + fresh.stderr  # a new graph for the new users


def test_moving_users_with_time_in_the_state_end_to_end(tmp_path, run):
    r = run("rl_uav.train", "+algo=iql", *TINY, "scenario.mobility=hotspot_cycle", "algo.state=waypoint_time", "train.episodes=8",
            f"hydra.run.dir={tmp_path / 'm'}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    state = torch.load(tmp_path / "m" / "checkpoints" / "last.pt", weights_only=True)
    res = results(tmp_path / "m")
    assert state["learner"]["q"].shape[1] == res["num_waypoints"] * 11  # (waypoint, slot) rows, slots 0..10
    assert len(res["per_slot_total_mbps"]) == 10


def test_wheel_in_a_fresh_venv_runs_from_an_empty_folder(tmp_path):
    """``pip install`` of the built wheel (not the checkout) finds its configs from any folder."""
    root = Path(__file__).resolve().parents[1]
    wheel_dir = tmp_path / "wheel"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(wheel_dir), str(root)],
                   check=True, capture_output=True, timeout=300)
    wheel = next(wheel_dir.glob("rl_uav-*.whl"))
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    # the dependencies come from this interpreter's site-packages (a path entry, so no
    # editable-install hook of the checkout is loaded); rl_uav itself only from the wheel
    import site

    deps = [p for p in site.getsitepackages() if Path(p).is_dir()]
    purelib = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                  check=True, capture_output=True, text=True).stdout.strip())
    (purelib / "deps.pth").write_text("\n".join(deps) + "\n")
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(purelib), str(wheel)],
                   check=True, capture_output=True, timeout=300)
    empty = tmp_path / "empty"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    env["PYTHONWARNINGS"] = "ignore"
    where = subprocess.run([str(py), "-c", "import rl_uav, rl_uav.conf; print(rl_uav.__file__)"], cwd=empty, env=env,
                           capture_output=True, text=True, check=True)
    assert str(purelib) in where.stdout  # the wheel's copy, not the checkout
    ev = subprocess.run([str(py), "-m", "rl_uav.evaluate", "channel.fading=none"], cwd=empty, env=env, capture_output=True, text=True, timeout=300)
    assert ev.returncode == 0, ev.stderr[-2000:]
    assert set(json.loads(ev.stdout)) == {"total_mbps", "priority_mbps", "per_user_mbps", "outage_fraction", "jain", "utility"}
    tr = subprocess.run([str(py), "-m", "rl_uav.train", "+algo=iql", *TINY, "train.episodes=8", "train.progress=false"],
                        cwd=empty, env=env, capture_output=True, text=True, timeout=300)
    assert tr.returncode == 0, tr.stderr[-2000:]
    assert len(list(empty.glob("outputs/*/*/results.json"))) == 1


@pytest.mark.parametrize("args, message", [
    (["+algo=dqn", "algo.lr=0"], "error: algo.lr must be in (0, 1], got 0.0"),
    (["+algo=dqn", "algo.buffer_size=10"], "error: algo.buffer_size must be in [512, 100000000], got 10"),
    (["+algo=gnn_ac", "algo.clip_epsilon=2"], "error: algo.clip_epsilon must be in (0, 1], got 2.0"),
    (["+algo=gnn_ac", "algo.epochs=0"], "error: algo.epochs must be in [1, 1000], got 0"),
    (["+algo=gnn_ac", "algo.action=target"], "error: algo.action must be one of move, deployment, got 'target'"),  # (removed: no lift)
    (["+algo=gnn_ac", "algo.action=fly"], "error: algo.action must be one of move, deployment, got 'fly'"),
    (["+algo=gnn_ac", "algo.action=deployment", "algo.deployment_layers=0"], "error: algo.deployment_layers must be in [1, 16], got 0"),
    (["+algo=gnn_ac", "algo.action=deployment", "algo.teacher_replay=100"],
     "error: algo.teacher_replay is above 0, which replays labelled layouts in the teacher-forced passes: it needs algo.action=deployment, "
     "a teacher (algo.teacher) and algo.teacher_epochs above 0"),
    (["+algo=dqn", "graph=grid"], "error: algo.max_joint_actions is 4096, but this graph's joint action space is D^N = 29^3 = 24389"),
])
def test_deep_learner_nonsense_is_one_line(args, message, run, tmp_path):
    r = run("rl_uav.train", *args, "scenario.num_users=20", f"hydra.run.dir={tmp_path}", cwd=tmp_path)
    assert r.returncode == 2, r.stderr[-2000:]
    assert r.stderr.strip().startswith(message) and len(r.stderr.strip().splitlines()) == 1


def test_gnn_ac_diagnosis_reads_a_finished_job(tmp_path):
    # experiments/studies/diagnose_gnn_ac.py rebuilds the job from its overrides and reloads its checkpoint
    tiny = [t for t in TINY if not t.startswith("algo.eps")]
    args = [*ALGO["gnn_ac"], *tiny, "train.episodes=40"]
    train = subprocess.run([sys.executable, "-m", "rl_uav.train", *args, f"hydra.run.dir={tmp_path / 'job'}"], cwd=tmp_path,
                           capture_output=True, text=True, timeout=300)
    assert train.returncode == 0, train.stderr[-3000:]
    script = Path(__file__).resolve().parents[1] / "experiments" / "studies" / "diagnose_gnn_ac.py"
    r = subprocess.run([sys.executable, str(script), str(tmp_path / "job")], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    rows = [line.split("|")[1:-1] for line in r.stdout.splitlines()[2:]]
    assert [row[1].strip() for row in rows] == ["initial", "trained"]
    spread = [float(row[2]) for row in rows]
    assert all(0 <= s < 1e3 for s in spread) and spread[0] != spread[1]  # the checkpoint's weights were loaded
    assert all(0 <= float(row[3]) <= 1 for row in rows)
    bad = subprocess.run([sys.executable, str(script), str(tmp_path)], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and bad.stderr.strip().endswith("no checkpoint")


def test_a_checkpoint_from_before_a_field_existed_matches_only_that_fields_old_value():
    """Checkpoints written before ``algo.n_step`` (or with the evaluation settings still in
    their fingerprint) resume where the field has its old value, and only there."""
    import json

    from rl_uav.experiment.checkpoints import same_run

    current = {"algo": {"name": "dqn", "lr": 0.001, "n_step": 1}, "seed": 0}
    old = json.dumps({"algo": {"name": "dqn", "lr": 0.001}, "seed": 0, "eval": {"fading_draws": 32}})
    assert same_run(old, json.dumps(current))
    assert not same_run(old, json.dumps({**current, "algo": {**current["algo"], "n_step": 3}}))
    assert not same_run(old, json.dumps({**current, "seed": 1}))
    assert not same_run(json.dumps({"algo": {"name": "dqn", "lr": 0.002}, "seed": 0}), json.dumps(current))
    assert not same_run("not json", json.dumps(current)) and not same_run(None, json.dumps(current))


def test_the_cloning_probe_lowers_the_teachers_cross_entropy_on_its_training_states(tmp_path, monkeypatch, capsys):
    """``experiments/studies/imitate_teacher.py`` reads only a job's configuration: it clones the teacher's
    moves into a fresh actor (the cross-entropy on its training states falls), scores the clone
    on the job's evaluation layouts, and refuses a job without a teacher in one line."""
    import importlib.util

    import yaml

    spec = importlib.util.spec_from_file_location("imitate_teacher", Path(__file__).resolve().parents[1] / "experiments" / "studies" / "imitate_teacher.py")
    probe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(probe)
    monkeypatch.chdir(tmp_path)  # (the graph cache goes here)
    overrides = ["+experiment=igcvis_generalist_teacher", "algo.hidden=8", "algo.minibatch_size=40", "algo.lr=0.01", "algo.global_view=true",
                 *[a for a in TINY if not a.startswith("algo.eps")], "graph=grid_coarse", "eval.scenario_seeds=[3]"]
    for name, extra in (("taught", []), ("plain", ["algo.teacher=none"])):
        (tmp_path / name / ".hydra").mkdir(parents=True)
        (tmp_path / name / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides + extra))
    probe.clone(tmp_path / "taught", layouts=4, steps=100)
    out = capsys.readouterr().out
    rows = [line.split("|")[1:6] for line in out.splitlines() if line.startswith("| ") and line.split("|")[1].strip().isdigit()]
    assert [int(r[0]) for r in rows] == [0, 100]
    assert float(rows[-1][1]) < 0.9 * float(rows[0][1])  # the training states' cross-entropy falls
    assert "cloned policy, greedy, time-avg total on layouts [3]" in out
    with pytest.raises(SystemExit, match="nothing to clone"):
        probe.clone(tmp_path / "plain", layouts=4, steps=1)


def test_the_deployment_probe_learns_the_teachers_deployments_and_flies_them(tmp_path, monkeypatch, capsys):
    """``experiments/studies/predict_deployment.py``: the teacher forcing marks a prefix of the teacher's
    waypoints and labels the rest; training lowers the cross-entropy and raises the predicted
    deployments' utility on unseen layouts; decoded deployments are N distinct waypoints; both
    deployments are flown on the evaluation layouts; moving users are refused in one line."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("predict_deployment", Path(__file__).resolve().parents[1] / "experiments" / "studies" / "predict_deployment.py")
    probe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(probe)
    gen = torch.Generator().manual_seed(0)
    deployments = torch.tensor([[1, 4, 7], [0, 2, 9]])
    chosen, rest = probe.teacher_forced(deployments, 10, gen)
    for row, c, r in zip(deployments, chosen, rest):
        assert not (c & r).any() and ((c | r).nonzero().squeeze(-1) == row).all() and r.sum() >= 1
    logits = torch.zeros(2, 10)
    assert torch.isclose(probe.cross_entropy(logits, rest), torch.log(torch.tensor(10.0)))  # uniform: log M

    monkeypatch.chdir(tmp_path)  # (the graph cache goes here)
    overrides = ["+experiment=igcvis_generalist_teacher", "scenario.num_users=30", "scenario.horizon=10", "graph=grid_coarse",
                 "graph.grid_spacing_m=200", "eval.fading_draws=2", "eval.starts=2", "eval.scenario_seeds=[3,4]"]
    out = probe.run(overrides, layouts=40, unseen=20, steps=150, hidden=16, layers=1, every=150, seed=0)
    first, last = out["rows"][0], out["rows"][-1]
    assert [first["step"], last["step"]] == [0, 150]
    assert last["u_ratio"] > first["u_ratio"] + 0.05 and last["ce_train"] < 3.0
    assert all(len(out[k][name]) == 2 for k in ("flown", "flown_utility", "flown_priority") for name in ("predicted", "teacher"))
    assert all(u >= t for u, t in zip(out["flown_utility"]["teacher"], out["flown"]["teacher"]))  # weights 4 and 1: U >= total
    light = probe.run(overrides, layouts=40, unseen=20, steps=150, hidden=16, layers=1, every=150, seed=0, conditioning="light")
    # (on this small grid its random start happens to deploy well: the share of the teacher's waypoints it picks is what rises)
    assert light["rows"][-1]["hit"] > light["rows"][0]["hit"] + 0.05 and light["rows"][-1]["ce_train"] < 3.0
    net = probe.DeploymentScorer(torch.rand(25, 2), hidden=8, layers=1)
    ids = net.decode(torch.rand(5, 25, probe.NUM_FEATURES), num_uavs=3)
    assert ids.shape == (5, 3) and all(len(set(row.tolist())) == 3 for row in ids)
    with pytest.raises(SystemExit, match="needs static users"):
        probe.run(["+experiment=igcvis", "scenario=walk", "graph=grid_coarse"], layouts=2, unseen=2, steps=1, hidden=8, layers=1, every=1, seed=0)
    assert "teacher deployment flown from the fixed starts" in capsys.readouterr().out
    # --jobs: a trained gnn_ac deployment job's greedy deployments, held against the teacher's on the same unseen layouts
    job = tmp_path / "job"
    tiny_job = ["+experiment=igcvis_generalist_deployment", *overrides[1:5], "train.episodes=8", "train.num_envs=4", "algo.hidden=8",
                "algo.deployment_layers=1", "algo.minibatch_size=20", "eval.scenario_seeds=[3]", "logger.figures=false", f"hydra.run.dir={job}"]
    trained = subprocess.run([sys.executable, "-m", "rl_uav.train", *tiny_job], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert trained.returncode == 0, trained.stderr[-3000:]
    scored = probe.run(overrides, layouts=1, unseen=20, steps=1, hidden=8, layers=1, every=1, seed=0, jobs=[job])[str(job)]
    assert 0 < scored["u_ratio"] <= 1.5 and 0 < scored["total_ratio"] <= 1.5 and 0 <= scored["hit"] <= 1
    with pytest.raises(SystemExit, match="pass the overrides it was trained with"):
        probe.run([*overrides, "scenario.seed=7"], layouts=1, unseen=5, steps=1, hidden=8, layers=1, every=1, seed=0, jobs=[job])
