"""The benchmark: suites and task hashes, the normalised score, the scorecard's statistics
(against rliable), pooling, the CLI end to end on the tiny suite, and the committed leaderboard."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rl_uav.benchmark import records, score, scorecard
from rl_uav.benchmark.leaderboard import DEFAULT, differences
from rl_uav.benchmark.leaderboard import main as leaderboard_main
from rl_uav.benchmark.suite import load_suite, task_hash
from tests.conftest import ROOT, cli_env


def matrix_records(scores_by_scheme: dict, task_hashes: dict, seeds_per_scenario: int = 3) -> list[dict]:
    """Records whose normalised scores are the given ``[runs, tasks]`` matrices: random_moves
    at U = 10 and static_best at U = 20 on every seed pair, each scheme's U = 10 + 10 s."""
    out = []
    tasks = list(task_hashes)
    runs = next(iter(scores_by_scheme.values())).shape[0]
    for j, task in enumerate(tasks):
        for i in range(runs):
            s, l = divmod(i, seeds_per_scenario)
            base = {"task": task, "task_hash": task_hashes[task], "graph": "ref", "scenario_seed": s, "seed": l, "wall_seconds": 1.0}
            out.append({**base, "scheme": "random_moves", "utility": 10.0})
            out.append({**base, "scheme": "static_best", "utility": 20.0})
            for scheme, m in scores_by_scheme.items():
                out.append({**base, "scheme": scheme, "utility": 10.0 + 10.0 * float(m[i, j])})
    return out


def card_of(recs: list[dict], task_hashes: dict, runs: int, focus=None) -> dict:
    tasks = [{"name": t, "hash": h, "reference_graph": "ref", "runs_expected": runs} for t, h in task_hashes.items()]
    return scorecard.build(recs, tasks, "test", focus=focus)


def test_a_planner_given_the_city_owes_runs_on_the_city_tasks_only():
    """A reference that plans on the true city exists on a task with a city map only: complete
    there, it is no longer provisional, while a scheme missing a task's runs still is."""
    hashes = {"paper": "h1", "city": "h2"}
    recs = matrix_records({"x": np.full((15, 2), 0.5), "y": np.full((15, 2), 0.4), "tracker+city_map": np.full((15, 2), 0.9)}, hashes)
    recs = [dict(r, scheme="static_best+city_map") if r["task"] == "city" and r["scheme"] == "static_best" else r for r in recs
            if not (r["task"] == "paper" and r["scheme"] == "tracker+city_map") and not (r["task"] == "city" and r["scheme"] == "y")]
    tasks = [{"name": "paper", "hash": "h1", "reference_graph": "ref", "runs_expected": 15},
             {"name": "city", "hash": "h2", "reference_graph": "ref", "runs_expected": 15, "unit": "static_best+city_map"}]
    card = scorecard.build(recs, tasks, "test")
    rows = card["rows"]
    assert not rows["tracker+city_map"]["provisional"] and rows["tracker+city_map"]["runs_expected"] == 15
    assert rows["y"]["provisional"] and rows["y"]["runs_expected"] == 30 and not rows["x"]["provisional"]
    table = scorecard.leaderboard_table(card)
    assert "| 15 | - | 0.90 |" in table and "| 15/30 provisional | 0.40 | - |" in table
    assert "| paper | h1 | - | none asked (no city map) | - |" in scorecard.scheme_markdown(card, "tracker+city_map")


def test_random_moves_scores_zero_and_static_best_one_by_construction():
    hashes = {"a": "h1", "b": "h2"}
    card = card_of(matrix_records({"x": np.full((6, 2), 0.5)}, hashes), hashes, 6)
    for t in hashes:
        assert card["rows"]["random_moves"]["tasks"][t]["iqm"] == 0.0
        assert card["rows"]["static_best"]["tasks"][t]["iqm"] == 1.0
    assert score.normalised(15.0, 10.0, 20.0) == 0.5
    assert np.isnan(score.normalised(15.0, 20.0, 20.0))  # no span: no score, never a division by zero


def test_iqm_and_probability_of_improvement_equal_rliables_on_the_same_score_matrix():
    from rliable import metrics

    rng = np.random.default_rng(4)
    x, y = rng.normal(0.8, 0.3, size=(15, 3)), rng.normal(0.6, 0.3, size=(15, 3))
    hashes = {"a": "h1", "b": "h2", "c": "h3"}
    card = card_of(matrix_records({"x": x, "y": y}, hashes, 3), hashes, 15, focus="x")
    # the records store U = 10 + 10 s, so the scores come back through the normalisers with rounding only
    assert card["rows"]["x"]["aggregate"]["iqm"] == pytest.approx(metrics.aggregate_iqm(x), abs=1e-9)
    assert card["rows"]["y"]["aggregate"]["iqm"] == pytest.approx(metrics.aggregate_iqm(y), abs=1e-9)
    for j, t in enumerate(hashes):
        assert card["rows"]["x"]["tasks"][t]["iqm"] == pytest.approx(metrics.aggregate_iqm(x[:, j : j + 1]), abs=1e-9)
    assert card["improvement"]["x"]["y"]["poi"] == pytest.approx(metrics.probability_of_improvement(x, y), abs=1e-9)
    low, high = card["rows"]["x"]["aggregate"]["low"], card["rows"]["x"]["aggregate"]["high"]
    assert low < card["rows"]["x"]["aggregate"]["iqm"] < high


def test_pooling_two_result_sets_with_different_task_hashes_is_refused_in_one_line(tmp_path, capsys):
    one = matrix_records({"x": np.full((3, 1), 0.5)}, {"paper": "aaaaaaaaaaaa"})
    two = matrix_records({"x": np.full((3, 1), 0.7)}, {"paper": "bbbbbbbbbbbb"})
    with pytest.raises(records.PoolRefused, match="aaaaaaaaaaaa and bbbbbbbbbbbb"):
        records.check_poolable(one + two)
    records.write_jsonl_gz(tmp_path / "v1" / "runs.jsonl.gz", records.merge(one, two))
    assert leaderboard_main(["--root", str(tmp_path), "--suite", "v1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "task paper" in err and "aaaaaaaaaaaa" in err and "bbbbbbbbbbbb" in err


def test_a_row_with_fewer_runs_than_the_suite_asks_is_provisional():
    hashes = {"a": "h1"}
    card = card_of(matrix_records({"x": np.full((3, 1), 0.5)}, hashes), hashes, 15)
    assert card["rows"]["x"]["provisional"]
    assert "3/15 provisional" in scorecard.leaderboard_table(card)
    assert not card_of(matrix_records({"x": np.full((15, 1), 0.5)}, hashes), hashes, 15)["rows"]["x"]["provisional"]


def test_suite_v1_fixes_every_task_and_its_hash_ignores_the_seeds_only():
    import dataclasses

    suite = load_suite("v1")
    assert [t.name for t in suite.tasks] == ["paper", "paper_mobile", "migration", "walk", "vehicle", "trace", "scale10"]
    paper = suite.task("paper")
    assert paper.budget_env_steps == 5000 * 50 and paper.reference_graph in paper.graphs
    for t in suite.tasks:
        assert len(t.learning_seeds) >= 3 and not set(t.tuning_scenario_seeds) & set(t.scenario_seeds)
        assert len(t.scenario_seeds) >= 5 or t.name == "trace"  # a trace's file fixes its users
    h = task_hash(paper)
    assert task_hash(dataclasses.replace(paper, scenario_seeds=(7, 8), learning_seeds=(9,))) == h
    assert task_hash(dataclasses.replace(paper, budget_env_steps=1000)) != h
    assert task_hash(dataclasses.replace(paper, overrides=("scenario=paper", "channel.w_pr=2.0"))) != h
    assert task_hash(load_suite("v1", smoke=True).task("paper")) != h  # smoke runs never pool with full ones


def test_suite_v2_keeps_v1s_tasks_and_adds_two_cities_scored_against_static_best_given_the_city():
    v1, v2 = load_suite("v1"), load_suite("v2")
    assert [t.name for t in v2.tasks] == [t.name for t in v1.tasks] + ["city", "city_mobile"]
    for t in v1.tasks:  # their records carry over: the same hashes
        assert task_hash(v2.task(t.name)) == task_hash(t) and v2.task(t.name).unit == "static_best"
    for name in ("city", "city_mobile"):
        t = v2.task(name)
        assert "channel=city" in t.overrides and t.unit == "static_best+city_map" and "static_best" in t.map_yardsticks
        assert len(t.scenario_seeds) >= 5 and len(t.learning_seeds) >= 3


def test_a_city_task_scores_against_its_unit_and_the_textbook_planner_is_a_reference_line():
    # on task "c" the unit is static_best given the city (U = 30); static_best (the textbook
    # model's, U = 20) is then a reference line scored (20 - 10) / (30 - 10) = 0.5
    recs = []
    for s in range(2):
        for l in range(3):
            base = {"task": "c", "task_hash": "hc", "graph": "ref", "scenario_seed": s, "seed": l, "wall_seconds": 1.0}
            recs += [{**base, "scheme": "random_moves", "utility": 10.0}, {**base, "scheme": "static_best@static_best@grid", "utility": 20.0},
                     {**base, "scheme": "static_best+city_map", "utility": 30.0}, {**base, "scheme": "x", "utility": 25.0}]
    tasks = [{"name": "c", "hash": "hc", "reference_graph": "ref", "unit": "static_best+city_map", "runs_expected": 6}]
    card = scorecard.build(recs, tasks, "test")
    assert card["rows"]["static_best+city_map"]["tasks"]["c"]["iqm"] == 1.0
    assert card["rows"]["static_best"]["tasks"]["c"]["iqm"] == 0.5 and card["rows"]["static_best"]["reference"]
    assert card["rows"]["x"]["tasks"]["c"]["iqm"] == 0.75 and card["rows"]["static_best+city_map"]["reference"]
    assert "given the city" in card["rows"]["static_best+city_map"]["label"]
    # the same records under the default unit: static_best is the 1 again
    card = scorecard.build(recs, [{**tasks[0], "unit": "static_best"}], "test")
    assert card["rows"]["static_best"]["tasks"]["c"]["iqm"] == 1.0 and card["rows"]["x"]["tasks"]["c"]["iqm"] == 1.5


def test_the_feature_worth_table_pairs_each_learner_with_itself_without_features_per_seed_pair():
    from rl_uav.benchmark.cities import feature_worth_table

    # task "p" (textbook channel): vdn U = 16, vdn_blind U = 12 on 2 x 2 seed pairs, ratio 4/3;
    # task "c" (a city, unit static_best+city_map): the same on one pair only, and a pair where
    # only vdn ran, which the ratio leaves out
    recs = []
    for task, h, pairs in (("p", "hp", [(0, 0), (0, 1), (1, 0), (1, 1)]), ("c", "hc", [(0, 0)])):
        for s, l in pairs + ([(1, 0)] if task == "c" else []):
            base = {"task": task, "task_hash": h, "graph": "ref", "scenario_seed": s, "seed": l, "wall_seconds": 1.0}
            recs += [{**base, "scheme": "random_moves", "utility": 10.0}, {**base, "scheme": "static_best", "utility": 20.0},
                     {**base, "scheme": "static_best+city_map", "utility": 20.0}, {**base, "scheme": "vdn", "utility": 16.0}]
            if (s, l) in pairs:
                recs.append({**base, "scheme": "vdn_blind", "utility": 12.0})
    tasks = [{"name": "p", "hash": "hp", "reference_graph": "ref", "runs_expected": 4},
             {"name": "c", "hash": "hc", "reference_graph": "ref", "unit": "static_best+city_map", "runs_expected": 4}]
    rows = [line for line in feature_worth_table(recs, tasks).splitlines() if line.startswith("| p") or line.startswith("| c")]
    assert len(rows) == 2
    assert "1.333 [1.333, 1.333] (4)" in rows[0] and "the textbook model" in rows[0] and "0.60 (4) | 0.20 (4)" in rows[0]
    assert rows[1].startswith("| c |") and "(1)" in rows[1] and "a city" in rows[1] and "0.60 (2) | 0.20 (1)" in rows[1]


@pytest.mark.parametrize("change, field", [({"unit": "oracle"}, "unit"), ({"unit": "static_best+city_map", "map_yardsticks": ["oracle"]}, "unit"),
                                           ({"map_yardsticks": ["random_moves"]}, "map_yardsticks")])
def test_a_bad_unit_or_map_yardstick_is_refused_naming_the_field(change, field):
    from rl_uav.benchmark.suite import parse_suite
    from rl_uav.errors import ConfigError

    task = {"overrides": ["scenario=paper"], "graphs": ["g"], "reference_graph": "g", "scenario_seeds": [0], "learning_seeds": [0],
            "budget_env_steps": 10}
    with pytest.raises(ConfigError, match=f"suite.tasks.t.{field}"):
        parse_suite({"version": "x", "tasks": {"t": {**task, **change}}})
    assert parse_suite({"version": "x", "tasks": {"t": task}}).task("t").unit == "static_best"


def test_a_planner_given_the_city_needs_a_city_channel():
    import dataclasses

    from rl_uav.benchmark import jobs
    from rl_uav.errors import ConfigError

    paper = dataclasses.replace(load_suite("v1").task("paper"), map_yardsticks=("static_best",))
    with pytest.raises(ConfigError, match="map_yardsticks.*channel=city"):
        jobs.job_overrides(paper, jobs.Scheme("static_best", "experiment", city_map=True))
    city = load_suite("v2").task("city")
    overrides = jobs.job_overrides(city, jobs.Scheme("static_best", "experiment", city_map=True))
    assert "algo.channel_model=city" in overrides and "graph=grid_coarse" in overrides
    assert jobs.Scheme("static_best", "experiment", city_map=True).label == "static_best+city_map"


def test_a_reference_run_off_the_reference_graph_is_a_row_of_its_own_never_the_unit_or_the_zero():
    from rl_uav.reporting.schemes import named_scheme

    # a planner given the city keeps its graph in its name, as every named scheme does off its own graph
    assert named_scheme({"scheme": "static_best+city_map", "algo": "static_best", "graph": "grid"}) == "static_best+city_map@static_best@grid"
    assert named_scheme({"scheme": "static_best+city_map", "algo": "static_best", "graph": "ra_qagc"}) == "static_best+city_map"
    recs = []
    for l in range(3):
        base = {"task": "c", "task_hash": "hc", "scenario_seed": 0, "seed": l, "wall_seconds": 1.0}
        recs += [{**base, "graph": "grid_coarse", "scheme": "random_moves@random_moves@grid", "utility": 10.0},
                 {**base, "graph": "grid_coarse", "scheme": "static_best+city_map@static_best@grid", "utility": 30.0},
                 # the same yardsticks on another of the task's graphs: they must not be taken for the 0 and the 1
                 {**base, "graph": "ra_qagc", "scheme": "random_moves", "utility": 0.0},
                 {**base, "graph": "ra_qagc", "scheme": "static_best+city_map", "utility": 50.0},
                 {**base, "graph": "kmeans", "scheme": "x", "utility": 20.0}]
    tasks = [{"name": "c", "hash": "hc", "reference_graph": "grid_coarse", "unit": "static_best+city_map", "runs_expected": 3}]
    card = scorecard.build(records.merge(recs), tasks, "test")
    assert card["rows"]["x"]["tasks"]["c"]["iqm"] == 0.5
    assert card["rows"]["static_best+city_map"]["tasks"]["c"]["iqm"] == 1.0
    assert card["rows"]["static_best+city_map@ra_qagc"]["tasks"]["c"]["iqm"] == 2.0
    assert card["rows"]["random_moves@ra_qagc"]["tasks"]["c"]["iqm"] == -0.5


def test_a_city_task_always_plans_its_unit_and_the_other_planners_given_the_city_only_as_references():
    from rl_uav.benchmark import jobs
    from rl_uav.benchmark.__main__ import plan
    from rl_uav.benchmark.suite import Suite

    city = load_suite("v2").task("city")
    scheme = jobs.Scheme("ra_qagc", "experiment")
    ids = [g["id"] for g in plan(Suite("v2", (city,)), scheme, references=False)]
    assert ids == ["random_moves", "static_best", "static_best+city_map", "ra_qagc"]
    ids = [g["id"] for g in plan(Suite("v2", (city,)), scheme, references=True)]
    assert {f"{y}+city_map" for y in city.map_yardsticks} <= set(ids) and "tracker_hold" in ids and len(ids) == len(set(ids))


def test_the_sweeps_of_a_benchmark_run_in_one_process_and_the_first_failure_stops_them(tmp_path):
    from rl_uav.benchmark import jobs
    from rl_uav.benchmark.sweeps import parse

    assert parse('[["-m", "+algo=iql"]]') == [["-m", "+algo=iql"]] and parse('{"a": 1}') is None and parse("not json") is None
    log = tmp_path / "benchmark.log"
    log.write_text("error: a stale line of an earlier launch\n")
    bad = ["-m", "+algo=no_such_learner", f"hydra.sweep.dir={tmp_path / 'a'}"]
    with pytest.raises(jobs.JobFailed) as e:
        jobs.launch([bad, ["-m", "+algo=iql", f"hydra.sweep.dir={tmp_path / 'b'}"]], log)
    assert "no_such_learner" in str(e.value) and "stale" not in str(e.value) and "exited 2" in str(e.value)
    text = log.read_text()
    assert text.count("$ python -m rl_uav.train ") == 1  # the second sweep never ran
    assert not (tmp_path / "b").exists() and sorted(p.name for p in tmp_path.iterdir()) == ["benchmark.log"]  # no file left behind


@pytest.mark.slow
def test_jobs_sharing_the_one_benchmark_process_give_the_results_of_separate_processes(tmp_path):
    from rl_uav.benchmark import jobs
    from rl_uav.benchmark.__main__ import batches, plan
    from rl_uav.benchmark.suite import Suite

    moving = load_suite("tiny", smoke=True).task("moving")
    groups = plan(Suite("tiny", (moving,)), jobs.Scheme("iql", "algo"), references=True)  # a learner and every planner
    sweeps = []
    for members, missing in batches(groups, set()):
        overrides = jobs.merged([g["overrides"] for g in members]) if len(members) > 1 else members[0]["overrides"]
        subdir = jobs.SCHEME_SUBDIR if len(members) > 1 else f"{members[0]['scheme'].label}/{jobs.SUBDIR}"
        sweeps += [(overrides, members[0]["hash"], subdir, ss, ls) for ss, ls in jobs.sweeps(missing)]
    assert len(sweeps) >= 4
    jobs.launch([jobs.sweep_argv(o, tmp_path / "one" / h, sub, ss, ls, []) for o, h, sub, ss, ls in sweeps], tmp_path / "one.log")
    for o, h, sub, ss, ls in sweeps:  # each its own process, as python -m rl_uav.train
        r = subprocess.run([sys.executable, "-m", "rl_uav.train", *jobs.sweep_argv(o, tmp_path / "own" / h, sub, ss, ls, [])],
                           cwd=ROOT, env=cli_env(), capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-2000:]
    one = sorted((tmp_path / "one").rglob("results.json"))
    assert len(one) == sum(len(g["pairs"]) for g in groups) == len(groups)
    for path in one:
        a, b = json.loads(path.read_text()), json.loads((tmp_path / "own" / path.relative_to(tmp_path / "one")).read_text())
        assert a["time_avg"] == b["time_avg"] and a["final"] == b["final"], path


def run_benchmark(*args, timeout=600):
    """A real subprocess (the SIGKILL test needs its pid)."""
    cmd = [sys.executable, "-m", "rl_uav.benchmark", *args]
    return subprocess.Popen(cmd, cwd=ROOT, env=cli_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def scores_only(card: dict) -> dict:
    """The scorecard without wall times (which differ between two runs of the same jobs)."""
    return {s: {t: {k: v for k, v in c.items() if k != "wall_seconds"} for t, c in row["tasks"].items()} | {"agg": row["aggregate"]}
            for s, row in card["rows"].items()}


@pytest.mark.slow
def test_smoke_on_the_tiny_suite_end_to_end_and_resumed_after_sigkill_to_the_same_scorecard(tmp_path):
    common = ["+experiment=static_best", "suite=tiny", "budget=smoke", f"leaderboard={tmp_path / 'none'}", "progress=false"]
    clean = run_benchmark(*common, f"store={tmp_path / 'a'}")
    out, err = clean.communicate(timeout=600)
    assert clean.returncode == 0, err[-3000:]
    line = json.loads(out.strip().splitlines()[-1])
    assert line["budget"] == "smoke" and line["comparable"] is False
    card = json.loads((tmp_path / "a" / "scorecards" / "tiny-smoke" / "static_best" / "scorecard.json").read_text())
    assert "smoke: not comparable" in (tmp_path / "a" / "scorecards" / "tiny-smoke" / "static_best" / "scorecard.md").read_text()
    # by running them: the normalisers score exactly 0 and 1 on their own runs, on both tasks
    for t in ("still", "moving"):
        assert card["rows"]["random_moves"]["tasks"][t]["iqm"] == 0.0
        assert card["rows"]["static_best"]["tasks"][t]["iqm"] == 1.0
    assert (tmp_path / "a" / "scorecards" / "tiny-smoke" / "static_best" / "profile.png").is_file()
    assert list((tmp_path / "a" / "scorecards" / "tiny-smoke" / "static_best" / "tb").glob("events.*"))

    killed = run_benchmark(*common, f"store={tmp_path / 'b'}")
    deadline = time.time() + 500
    while not list((tmp_path / "b").rglob("results.json")) and time.time() < deadline and killed.poll() is None:
        time.sleep(0.5)
    assert killed.poll() is None, "the benchmark finished before it could be killed"
    os.killpg(killed.pid, signal.SIGKILL)  # the benchmark and the training jobs it started, as a crash would
    killed.communicate()
    resumed = run_benchmark(*common, f"store={tmp_path / 'b'}")
    out, err = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, err[-3000:]
    again = json.loads((tmp_path / "b" / "scorecards" / "tiny-smoke" / "static_best" / "scorecard.json").read_text())
    assert scores_only(again) == scores_only(card)


@pytest.mark.slow
def test_two_workers_run_each_tasks_sweeps_in_a_process_of_their_own_to_the_same_scorecard(tmp_path):
    """workers=2: the tiny suite's two tasks side by side, each task's sweeps in one process
    with its own log; the scores are those of one worker. A failing sweep is reported in one
    line naming its log, after the other task's sweeps ran to the end."""
    from rl_uav.benchmark import jobs

    common = ["+experiment=static_best", "suite=tiny", "budget=smoke", f"leaderboard={tmp_path / 'none'}", "progress=false"]
    cards = {}
    for workers in (1, 2):
        bench = run_benchmark(*common, f"store={tmp_path / str(workers)}", f"workers={workers}")
        out, err = bench.communicate(timeout=600)
        assert bench.returncode == 0, err[-3000:]
        cards[workers] = json.loads((tmp_path / str(workers) / "scorecards" / "tiny-smoke" / "static_best" / "scorecard.json").read_text())
    assert scores_only(cards[2]) == scores_only(cards[1])
    task_logs = sorted(p.parent.name for p in (tmp_path / "2").glob("*/benchmark.log"))
    assert len(task_logs) == 2 and not list((tmp_path / "1").glob("*/benchmark.log"))
    assert (tmp_path / "2" / "benchmark.log").read_text().count("sweeps of one task; its log: ") == 2

    bad = ["-m", "+algo=no_such_learner", f"hydra.sweep.dir={tmp_path / 'x' / 'a'}"]
    good = ["-m", "+algo=iql", "scenario.num_users=30", "scenario.horizon=4", "graph=grid", "graph.grid_spacing_m=250",
            "graph.cache_dir=null", "eval.fading_draws=2", "train.episodes=2", "train.num_envs=2", "logger.figures=false",
            "train.progress=false", f"hydra.sweep.dir={tmp_path / 'x' / 'b'}"]
    with pytest.raises(jobs.JobFailed) as e:
        jobs.launch([bad, good], tmp_path / "x" / "benchmark.log", workers=2)
    assert "no_such_learner" in str(e.value) and str(tmp_path / "x" / "a" / "benchmark.log") in str(e.value)
    assert list((tmp_path / "x" / "b").rglob("results.json"))  # the other task's sweep ran to its end


@pytest.mark.slow
def test_a_signal_to_the_benchmark_alone_stops_its_jobs_at_their_checkpoints_and_the_same_command_continues(tmp_path):
    """SIGINT to the benchmark's process only (``kill -INT``, not a terminal's Ctrl-C to the
    group): it passes the signal on to its jobs, waits for them, says so in one line and exits
    130, leaving no process behind; SIGKILL to it alone kills its jobs too. Rerun, both give
    the clean run's scorecard."""
    common = ["+experiment=ra_qagc", "suite=tiny", "budget=smoke", f"leaderboard={tmp_path / 'none'}", "progress=false"]
    clean = run_benchmark(*common, f"store={tmp_path / 'a'}")
    assert clean.wait(timeout=600) == 0
    card = json.loads((tmp_path / "a" / "scorecards" / "tiny-smoke" / "ra_qagc" / "scorecard.json").read_text())
    for name, sig in (("int", signal.SIGINT), ("kill", signal.SIGKILL)):
        store = tmp_path / name
        bench = run_benchmark(*common, f"store={store}")
        deadline, jobs = time.time() + 300, []
        while not jobs and time.time() < deadline and bench.poll() is None:
            time.sleep(0.2)
            jobs = [int(p) for p in subprocess.run(["pgrep", "-P", str(bench.pid)], capture_output=True, text=True).stdout.split()]
        assert jobs and bench.poll() is None, "the benchmark finished before it could be signalled"
        time.sleep(2.0)  # the jobs are under way
        bench.send_signal(sig)  # to the benchmark's process alone
        out, err = bench.communicate(timeout=300)
        if sig == signal.SIGINT:
            assert bench.returncode == 130
            assert [line for line in err.splitlines() if line.startswith("stopped by signal 2")] != [], err[-2000:]
            assert "Traceback" not in err
        deadline = time.time() + 10
        while any(Path(f"/proc/{p}").exists() for p in jobs) and time.time() < deadline:
            time.sleep(0.1)
        assert not any(Path(f"/proc/{p}").exists() for p in jobs), "a job outlived the benchmark"
        again = run_benchmark(*common, f"store={store}")
        assert again.wait(timeout=600) == 0
        resumed = json.loads((store / "scorecards" / "tiny-smoke" / "ra_qagc" / "scorecard.json").read_text())
        assert scores_only(resumed) == scores_only(card), name


def test_the_picks_rank_complete_learners_first_and_compare_the_best_with_the_better_causal_tracker():
    from rl_uav.benchmark.picks import picks_table

    # one task, 2 x 2 seed pairs: iql (complete, U = 18) and vdn (1 run, U = 19) learn; the
    # trackers plan (hold U = 15, velocity U = 16); kmeans is a static deployment, no learner
    recs = []
    for s in range(2):
        for l in range(2):
            base = {"task": "a", "task_hash": "ha", "graph": "ref", "scenario_seed": s, "seed": l, "wall_seconds": 1.0}
            recs += [{**base, "scheme": "random_moves", "algo": "random_moves", "utility": 10.0},
                     {**base, "scheme": "static_best", "algo": "static_best", "utility": 20.0},
                     {**base, "scheme": "tracker_hold", "algo": "tracker", "utility": 15.0},
                     {**base, "scheme": "tracker_velocity", "algo": "tracker", "utility": 16.0},
                     {**base, "scheme": "kmeans", "algo": "static", "utility": 19.5},
                     {**base, "scheme": "ra_qagc", "algo": "iql", "utility": 18.0}]
            if (s, l) == (0, 0):
                recs.append({**base, "scheme": "vdn", "algo": "vdn", "utility": 19.0})
    row = [line for line in picks_table(recs, [{"name": "a", "hash": "ha", "reference_graph": "ref", "runs_expected": 4}]).splitlines()
           if line.startswith("| a |")][0]
    assert row.index("RA-QAGC 0.80 (4)") < row.index("VDN 0.90 (1, provisional)") and "K-means" not in row
    assert "tracker (causal, velocity) 0.60" in row and "RA-QAGC: **1.125 [1.125, 1.125] (4)**" in row


def fake_job(store, task, scheme: str, scenario_seed: int, seed: int, utility: float) -> None:
    """A finished job of ``scheme`` on a tiny-suite task, as a run made outside the benchmark
    leaves it (``rl_uav.integrations.benchmarl``): its config and a results.json."""
    from omegaconf import OmegaConf

    from rl_uav.benchmark.suite import compose_train, episodes_for

    cfg = compose_train(task.train_overrides() + [f"graph={task.reference_graph}", f"train.episodes={episodes_for(task)}",
                                                  f"scenario.seed={scenario_seed}", f"seed={seed}"])
    out = store / task_hash(task) / scheme / f"s{scenario_seed}_l{seed}"
    (out / ".hydra").mkdir(parents=True)
    OmegaConf.save(cfg, out / ".hydra" / "config.yaml")
    res = {"scheme": scheme, "algo": scheme, "graph": task.reference_graph, "scenario_seed": scenario_seed, "seed": seed,
           "episodes": episodes_for(task), "train_seconds": 1.0,
           "time_avg": {"utility": utility, "total_mbps": utility, "priority_mbps": utility / 2}}
    (out / "results.json").write_text(json.dumps(res))


def test_a_row_of_runs_made_elsewhere_is_scored_without_running_it(run, tmp_path):
    suite = load_suite("tiny", smoke=True)
    still = suite.task("still")
    s, l = still.scenario_seeds[0], still.learning_seeds[0]
    for scheme, u in (("random_moves", 10.0), ("static_best", 20.0), ("benchmarl_mappo", 17.5)):
        fake_job(tmp_path / "store", still, scheme, s, l, u)
    common = ["suite=tiny", "budget=smoke", "tasks=[still]", "run=false", f"store={tmp_path / 'store'}",
              f"leaderboard={tmp_path / 'none'}", "progress=false"]
    r = run("rl_uav.benchmark", "row=benchmarl_mappo", *common, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    line = json.loads(r.stdout.strip().splitlines()[-1])
    assert line["scheme"] == "benchmarl_mappo" and line["tasks"] == {"still": 0.75} and line["runs"] == 1
    card = (tmp_path / "store" / "scorecards" / "tiny-smoke" / "benchmarl_mappo" / "scorecard.md").read_text()
    assert "BenchMARL MAPPO (its default hyperparameters)" in card
    # a row with no runs, and a row beside a scheme: one line each, naming the field
    for args in (["row=benchmarl_qmix"], ["row=benchmarl_mappo", "+experiment=ippo"]):
        r = run("rl_uav.benchmark", *args, *common, timeout=300)
        errors = [x for x in r.stderr.strip().splitlines() if x.startswith("error:")]
        assert r.returncode == 2 and len(errors) == 1 and "row" in errors[0] and "Traceback" not in r.stderr, r.stderr[-2000:]


@pytest.mark.parametrize("args, field", [(["+experiment=ra_qagc", "budget=huge"], "budget"),
                                         (["suite=tiny"], "scheme"),
                                         (["+experiment=no_such_scheme", "suite=tiny"], "overrides")])
def test_bad_input_is_one_line_and_exit_2(run, args, field, tmp_path):
    r = run("rl_uav.benchmark", *args, f"store={tmp_path}", timeout=300)
    assert r.returncode == 2, r.stderr[-2000:]
    lines = [x for x in r.stderr.strip().splitlines() if x.startswith("error:")]
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in r.stderr


COMMITTED = sorted(p.parent.name for p in DEFAULT.glob("*/runs.jsonl.gz"))


def test_every_suite_version_has_its_committed_leaderboard():
    assert {"v1", "v2"} <= set(COMMITTED)


@pytest.mark.parametrize("version", COMMITTED)
def test_the_committed_leaderboard_regenerates_from_its_runs_without_a_difference(version):
    assert differences(DEFAULT / version, version) == []


def test_the_readme_region_gets_the_generated_aggregate_table_and_the_rest_is_kept(tmp_path):
    import shutil

    (tmp_path / "v1").mkdir()
    shutil.copy(DEFAULT / "v1" / "runs.jsonl.gz", tmp_path / "v1" / "runs.jsonl.gz")
    readme = tmp_path / "README.md"
    readme.write_text("# intro\n<!-- leaderboard:v1 -->\nold table\n<!-- leaderboard:v1 -->\n## after\n")
    assert leaderboard_main(["--root", str(tmp_path), "--readme", str(readme)]) == 0
    text = readme.read_text()
    table = (tmp_path / "v1" / "leaderboard.md").read_text().split("\n\n")[3]  # the aggregate table of leaderboard.md
    assert "old table" not in text and text.startswith("# intro\n") and text.endswith("## after\n")
    assert table.strip() in text and table.count("\n") >= 3
    readme.write_text("no markers\n")
    assert leaderboard_main(["--root", str(tmp_path), "--readme", str(readme)]) == 2


def test_a_new_suite_version_keeps_the_hash_of_an_unchanged_task_and_changes_a_changed_ones():
    from omegaconf import OmegaConf

    from rl_uav.benchmark.suite import CONF, parse_suite

    raw = OmegaConf.to_container(OmegaConf.load(CONF / "suite" / "tiny.yaml"), resolve=True)
    v2 = {**raw, "version": "tiny2", "tasks": {**raw["tasks"], "moving": {**raw["tasks"]["moving"], "budget_env_steps": 800}}}
    old, new = parse_suite(raw), parse_suite(v2)
    assert task_hash(new.task("still")) == task_hash(old.task("still"))  # its runs (store dirs, leaderboard records) are reused
    assert task_hash(new.task("moving")) != task_hash(old.task("moving"))  # run afresh
