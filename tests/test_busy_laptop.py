"""Fast and safe on a busy laptop: one run per folder, one-line errors in seconds, the thread policy."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import ROOT, cli_env

#: a tiny training: 20 users on the 100 m grid, no figures, checkpoints every batch
TINY = ["+algo=iql", "graph=grid", "scenario.num_users=20", "scenario.horizon=10", "logger.figures=false",
        "train.progress=false", "train.num_envs=20", "train.checkpoint_every=20", f"graph.cache_dir={ROOT / '.rl_uav_cache'}"]


def start_train(run_dir: Path, *extra: str) -> subprocess.Popen:
    """``python -m rl_uav.train`` as a real process (it is signalled and raced against)."""
    return subprocess.Popen([sys.executable, "-m", "rl_uav.train", *TINY, f"hydra.run.dir={run_dir}", *extra],
                            cwd=ROOT, env=cli_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.2)


def results_of(run_dir: Path) -> dict:
    res = json.loads((run_dir / "results.json").read_text())
    res.pop("train_seconds")  # wall time: the only field two equal runs may differ in
    return res


@pytest.mark.slow
def test_a_second_run_into_a_busy_folder_refuses_in_one_line_and_the_first_is_intact(run, tmp_path):
    first_dir = tmp_path / "run"
    first = start_train(first_dir, "train.episodes=4000", "seed=0")
    try:
        wait_for(lambda: (first_dir / "run.lock").is_file() and (first_dir / "run.lock").stat().st_size > 0, 120, "the first run's lock")
        holder = json.loads((first_dir / "run.lock").read_text())
        assert holder["pid"] == first.pid
        second = run("rl_uav.train", *TINY, f"hydra.run.dir={first_dir}", "train.episodes=20", "seed=1", cwd=tmp_path)
        assert first.poll() is None, "the first run must still be running while the second is refused"
    finally:
        out, err = first.communicate(timeout=600)
    assert second.returncode == 2
    lines = second.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: hydra.run.dir {first_dir} is in use by another run (pid {first.pid} on host ")
    assert first.returncode == 0, err
    results = json.loads((first_dir / "results.json").read_text())
    assert results["seed"] == 0 and results["episodes"] == 4000  # the first run's own results
    assert json.loads(out.strip().splitlines()[-1])["dir"] == str(first_dir)
    assert not (first_dir / "run.lock").exists()  # a finished run leaves no lock
    assert "seed: 0" in (first_dir / ".hydra" / "config.yaml").read_text()  # the second wrote nothing there
    assert "seed=1" not in (first_dir / "train.log").read_text() and "in use" not in (first_dir / "train.log").read_text()


@pytest.mark.slow
def test_a_killed_runs_stale_lock_is_refused_without_resume_and_taken_over_by_resume(run, tmp_path):
    killed_dir = tmp_path / "killed"
    victim = start_train(killed_dir, "train.episodes=6000")
    checkpoint = killed_dir / "checkpoints" / "last.pt"
    try:
        wait_for(lambda: checkpoint.is_file(), 300, "the first checkpoint")
    finally:
        victim.send_signal(signal.SIGKILL)
        victim.wait()
    assert json.loads((killed_dir / "run.lock").read_text())["pid"] == victim.pid  # left behind: stale
    saved = tmp_path / "saved.pt"
    saved.write_bytes(checkpoint.read_bytes())  # the checkpoint the resumes below start from

    refused = run("rl_uav.train", *TINY, f"hydra.run.dir={killed_dir}", "train.episodes=6000", cwd=tmp_path)
    assert refused.returncode == 2
    lines = refused.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f"error: hydra.run.dir {killed_dir} holds the run.lock of a run that is no longer running (pid {victim.pid} on host ")
    assert "resume it with train.resume=auto" in lines[0]
    assert json.loads((killed_dir / "run.lock").read_text())["pid"] == victim.pid  # the evidence stays

    episodes = "train.episodes=200"
    taken = run("rl_uav.train", *TINY, f"hydra.run.dir={killed_dir}", episodes, "train.resume=auto", cwd=tmp_path)
    assert taken.returncode == 0, taken.stderr
    assert not (killed_dir / "run.lock").exists()
    fresh_dir = tmp_path / "fresh"  # today's resume: the same checkpoint, named, into a new folder
    fresh = run("rl_uav.train", *TINY, f"hydra.run.dir={fresh_dir}", episodes, f"train.resume={saved}", cwd=tmp_path)
    assert fresh.returncode == 0, fresh.stderr
    assert results_of(killed_dir) == results_of(fresh_dir)


@pytest.mark.parametrize(
    "override, message",
    [
        ("+algo=nope", "error: +algo=nope: algo has no option 'nope'; choose one of "),  # unknown group option
        ("graph=nosuch", "error: graph=nosuch: graph has no option 'nosuch'; choose one of "),
        ("algo=iql", "error: algo=iql: the algo group has no default here; choose it with +algo=iql"),  # missing +
        ("train.nosuch=1", "error: train.nosuch=1: train has no key 'nosuch'; its keys are episodes, num_envs, "),  # unknown key
        ("train.episodes=abc", "error: train.episodes=abc: train.episodes must be int, got 'abc'"),  # wrong type
        ("train.episodes=-5", "error: train.episodes must be in [0, 1000000000], got -5"),  # out of range
        ("seed=-1", "error: seed must be in [0, 9223372036854775807], got -1"),
        ("seed=x", "error: seed must be a whole number in [0, 9223372036854775807], got 'x'"),
    ],
)
def test_a_bad_override_is_one_line_and_exit_2(override, message, run, tmp_path):
    # a tiny budget first (were the override wrongly accepted, the run would be short), the override last
    base = [a for a in TINY if not a.startswith("+algo")] + ["train.episodes=20"]
    args = [*base, override] if override.startswith(("+algo", "algo=")) else ["+algo=iql", *base, override]
    r = run("rl_uav.train", *args, f"hydra.run.dir={tmp_path / 'out'}", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(message), r.stderr
    assert "Traceback" not in r.stderr and "HYDRA_FULL_ERROR" not in r.stderr


@pytest.mark.slow
def test_hydra_full_error_keeps_hydras_own_detail(run, tmp_path):
    env_run = subprocess.run([sys.executable, "-m", "rl_uav.train", "+algo=iql", "train.nosuch=1"], cwd=tmp_path,
                             env=dict(cli_env(), HYDRA_FULL_ERROR="1"), capture_output=True, text=True, timeout=300)
    assert env_run.returncode == 1 and "Traceback" in env_run.stderr and "Key 'nosuch' not in 'TrainConfig'" in env_run.stderr


@pytest.mark.parametrize("override", ["+algo=nope", "algo=iql", "seed=-1"])
def test_a_bad_group_choice_is_answered_before_torch_loads(override, tmp_path):
    """The preflight answers without importing torch (the import costs 4-12 s on a busy machine)."""
    code = ("import sys, runpy; sys.argv = ['rl_uav.train', %r]\n"
            "try:\n    runpy.run_module('rl_uav.train', run_name='__main__')\n"
            "except SystemExit as e:\n    print('torch' in sys.modules, e.code)\n") % override
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=cli_env(), capture_output=True, text=True, timeout=120)
    assert r.stdout.split() == ["False", "2"], r.stdout + r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and r.stderr.startswith("error: ")


def test_the_thread_policy_sets_only_what_the_user_left_unset(monkeypatch):
    from rl_uav import threads

    for name in (*threads.THREAD_VARIABLES, "OMP_WAIT_POLICY", threads.POLICY_VARIABLE):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "3")
    monkeypatch.setattr(sys, "modules", {k: v for k, v in sys.modules.items() if k != "torch"})  # as before torch loads
    applied = threads.apply_thread_policy()
    assert applied == {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "OMP_WAIT_POLICY": "PASSIVE"}
    assert os.environ["MKL_NUM_THREADS"] == "3"
    monkeypatch.delenv("OMP_NUM_THREADS")
    monkeypatch.setenv(threads.POLICY_VARIABLE, "off")
    assert threads.apply_thread_policy() == {} and "OMP_NUM_THREADS" not in os.environ


@pytest.mark.parametrize(
    "launcher, cores, threads",
    [({"n_jobs": -1}, 8, 1), ({"n_jobs": 2}, 8, 4), ({"n_jobs": 3}, 8, 2), ({"n_jobs": 16}, 8, 1),
     ({"cpus_per_task": 2}, 8, 2), ({"_target_": "basic"}, 8, 8)],
)
def test_a_launchers_jobs_share_the_cores(launcher, cores, threads):
    from rl_uav.threads import threads_of_launcher

    assert threads_of_launcher(launcher, cores) == threads


def test_the_run_lock_names_its_holder_and_refuses_a_second_process(tmp_path):
    from rl_uav.experiment import runlock

    assert runlock.acquire(tmp_path) is None
    holder = json.loads((tmp_path / runlock.RUN_LOCK).read_text())
    assert holder["pid"] == os.getpid()
    code = ("import sys; from pathlib import Path; from rl_uav.experiment import runlock\n"
            "try:\n    runlock.acquire(Path(sys.argv[1]))\nexcept runlock.FolderBusy as e:\n    print(e)\n")
    other = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert other.stdout.startswith(f"hydra.run.dir {tmp_path} is in use by another run (pid {os.getpid()} on host "), other.stderr
    runlock.release(tmp_path)
    assert not (tmp_path / runlock.RUN_LOCK).exists()
    done = subprocess.run([sys.executable, "-c", code.replace("print(e)", "print(e)\nelse:\n    print('took it')"), str(tmp_path)],
                          capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert done.stdout.strip() == "took it"


@pytest.mark.slow
def test_a_report_into_a_folder_another_report_writes_refuses_in_one_line(tmp_path, run):
    from rl_uav.experiment import runlock
    from tests.test_report import make_multirun, results_of

    jobs = [([f"+experiment={s}", f"seed={seed}"], results_of(s, seed, 0, base + seed)) for s, base in [("ra_qagc", 60.0), ("random", 20.0)] for seed in range(2)]
    make_multirun(tmp_path / "mr", jobs, ["+experiment=ra_qagc,random", "seed=0,1"], curves=False)
    out = tmp_path / "report"
    runlock.acquire(out, runlock.REPORT_LOCK, field="the report folder")  # this test process writes a report there
    try:
        r = run("rl_uav.report", str(out), str(tmp_path / "mr"), cwd=tmp_path)
    finally:
        runlock.release(out, runlock.REPORT_LOCK)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: the report folder {out} is in use by another run (pid {os.getpid()} on host ")
    assert not (out / "results.md").exists()
    r = run("rl_uav.report", str(out), str(tmp_path / "mr"), cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (out / "results.md").is_file() and not (out / runlock.REPORT_LOCK).exists()


class Terminal(__import__("io").StringIO):
    """A stderr that says it is a terminal (tqdm writes there)."""

    def isatty(self):
        return True


@pytest.mark.parametrize("terminal, on, shown", [(True, True, True), (True, False, False), (False, True, False)])
def test_stage_1_shows_a_bar_only_on_a_terminal_and_when_progress_is_on(terminal, on, shown, monkeypatch):
    import io

    import torch

    from rl_uav import progress
    from rl_uav.condensation.annealing import anneal
    from rl_uav.condensation.exhaustive import exhaustive_best

    stream = Terminal() if terminal else io.StringIO()
    monkeypatch.setattr(sys, "stderr", stream)
    monkeypatch.setattr(progress, "DELAY_S", 0.0)
    monkeypatch.setattr(progress, "_enabled", on)
    energy = lambda ids: ids.float().sum(-1)  # noqa: E731 (the lowest ids win)
    result = anneal(energy, 12, 3, torch.Generator().manual_seed(0), chains=4, i_max=50)
    ids, best, count = exhaustive_best(energy, 12, 3, chunk=50)
    assert ids.tolist() == [0, 1, 2] and best == 3.0 and count == 220 and result.best_energy >= 3.0
    text = stream.getvalue()
    assert (("stage 1: annealing 4 chains" in text and "/50 [" in text and "step/s" in text and "stage 1: exhaustive search" in text and "/220 [" in text) if shown else text == ""), text


@pytest.mark.slow
def test_a_multirun_rerun_with_resume_auto_takes_over_a_killed_jobs_stale_lock(run, tmp_path):
    sweep = tmp_path / "sweep"
    args = ["-m", *TINY, "train.episodes=20", "seed=0,1", f"hydra.sweep.dir={sweep}", "train.resume=auto"]
    first = run("rl_uav.train", *args, cwd=tmp_path)
    assert first.returncode == 0, first.stderr[-2000:]
    jobs = sorted(p.parent for p in sweep.rglob("results.json"))  # (the cache path in the overrides nests the folders)
    assert len(jobs) == 2 and not any((j / "run.lock").exists() for j in jobs)
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True).stdout.strip()
    killed, done = jobs
    kept = (done / "results.json").read_text()
    (killed / "results.json").unlink()  # as a job killed mid-training leaves it: no results, its lock behind
    (killed / "run.lock").write_text(json.dumps({"pid": int(dead), "host": __import__("socket").gethostname(), "start": "earlier"}))
    again = run("rl_uav.train", *args, cwd=tmp_path)
    assert again.returncode == 0, again.stderr[-2000:]
    assert (killed / "results.json").is_file() and not (killed / "run.lock").exists()
    assert (done / "results.json").read_text() == kept  # the finished job was skipped


@pytest.mark.parametrize("override, message", [
    ("train.nosuch=1", "error: train.nosuch=1: train has no key 'nosuch'; its keys are episodes, num_envs, "),
    ("train.episodes=abc", "error: train.episodes=abc: train.episodes must be int, got 'abc'"),
    ("algo.alpha=x", "error: algo.alpha=x: algo.alpha must be float, got 'x'"),
    ("scenario.num_users=-3", "error: scenario.num_users must be in [1, 1000000], got -3"),  # out of range
    ("algo.alpha=2", "error: algo.alpha must be in (0, 1], got 2"),
    ("seed=3 train.episodes=-5", "error: train.episodes must be in [0, 1000000000], got -5"),
])
def test_once_a_run_loaded_the_schemas_a_bad_key_or_type_is_answered_before_torch_loads(override, message, tmp_path):
    from rl_uav.experiment.configs import register
    from rl_uav.experiment.preflight import cached_schemas, remember_schemas

    env = dict(cli_env(), XDG_CACHE_HOME=str(tmp_path / "cache"))
    code = ("import sys, runpy; sys.argv = ['rl_uav.train', '+algo=iql', *%r.split()]\n"
            "try:\n    runpy.run_module('rl_uav.train', run_name='__main__')\n"
            "except SystemExit as e:\n    print('torch' in sys.modules, e.code)\n") % override
    os.environ["XDG_CACHE_HOME"] = env["XDG_CACHE_HOME"]
    try:
        register()
        remember_schemas()  # what any run (or refusal) that loaded the schemas leaves
        assert cached_schemas()["train/schema"]["class"] == "TrainConfig"
    finally:
        del os.environ["XDG_CACHE_HOME"]
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert r.stdout.split() == ["False", "2"], r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(message), r.stderr


def test_a_process_without_the_schemas_leaves_no_cache_and_an_incomplete_cache_is_ignored(tmp_path, monkeypatch):
    """The benchmark's and the report's processes never register the train schemas: what they
    would remember is empty, and empty stand-ins would refuse every valid key (a regression:
    ``algo.reward_channel=mean`` refused as unknown after a benchmark ran)."""
    import json

    from hydra.core.config_store import ConfigStore

    from rl_uav.experiment import preflight

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    with monkeypatch.context() as m:
        m.setattr(ConfigStore.instance(), "repo", {})  # a process that registered nothing
        preflight.remember_schemas()
    path = preflight._cache_path()
    assert not path.exists()
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps({}))  # what such a process wrote before
    assert preflight.cached_schemas() is None
    assert preflight.group_choice_error("train", ["+experiment=ra_qagc", "algo.reward_channel=mean"]) is None


@pytest.mark.parametrize("overrides", [
    ["-m", "+experiment=tracker,oracle", "algo.exhaustive_limit=5"],  # a key of the swept group
    ["-m", "+algo=iql,vdn", "algo.gamma=0.9", "seed=0,1"],
])
def test_a_valid_sweep_is_not_refused_with_the_schemas_cached(overrides, tmp_path, monkeypatch):
    """Each trial the preflight composes is a job of the sweep: the fixed keys never go without
    the swept group they belong to (a regression: ``algo: no top-level key 'algo'``)."""
    from rl_uav.experiment.configs import register
    from rl_uav.experiment.preflight import cached_schemas, group_choice_error, remember_schemas

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    register()
    remember_schemas()
    assert cached_schemas() is not None
    args = [a for a in overrides if a != "-m"]
    assert group_choice_error("train", args) is None
    bad = [a.replace("0.9", "2").replace("=5", "=0") for a in args]  # the same sweep out of range is still refused
    assert group_choice_error("train", bad).startswith("error: algo.")


def test_a_seed_sweep_is_judged_by_its_extremes_and_still_refuses_a_bad_seed(monkeypatch, tmp_path):
    """A sweep of plain integer seeds composes its smallest and largest values only (a seed's
    bounds are a range), so a bad seed anywhere in it is still refused in one line."""
    from rl_uav.experiment import preflight
    from rl_uav.experiment.configs import register

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    register()
    preflight.remember_schemas()  # as the first run on a machine leaves them: every override is judged
    assert preflight.cached_schemas() is not None

    assert preflight.group_choice_error("train", ["+algo=iql", "seed=0,7,-1,3"]) == \
        "error: seed must be in [0, 9223372036854775807], got -1"
    own, trials = preflight._compose_each, []
    monkeypatch.setattr(preflight, "_compose_each", lambda name, t, schemas=None: trials.extend(t) or own(name, t, schemas))
    assert preflight.group_choice_error("train", ["+algo=iql", "seed=4,0,9,2", "scenario.seed=1,2,3"]) is None
    seeds = sorted({o for t in trials for o in t if o.startswith(("seed=", "scenario.seed="))})
    assert seeds == ["scenario.seed=1", "scenario.seed=3", "seed=0", "seed=9"]
