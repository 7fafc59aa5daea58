"""The report cannot be fooled by folder situations: every job counted once, in one category.

Each case starts from one synthetic K-means sweep (3 scenario seeds x 2 learning seeds, every
job a folder as Hydra and training leave it: overrides.yaml, config.yaml, results.json with
its hashes), breaks it the way the audit of issue 48 did on copies of a real sweep, and checks
the exact counts and the one line the report gives.
"""

import json
import shutil

import numpy as np
import pytest
import yaml

from rl_uav import report
from rl_uav.reporting.runs import collect_runs
from rl_uav.reporting.tables import markdown, summary_rows
from tests.test_report import make_multirun, results_of

SWEEP = ["+experiment=kmeans", "seed=0,1", "scenario.seed=0,1,2"]
HEADLINE = "time_avg.total_mbps"


def total(seed, scenario):
    return 40.0 + 5.0 * scenario + seed  # every job its own value: a job counted twice moves the IQM


@pytest.fixture
def sweep(tmp_path):
    jobs = [(["+experiment=kmeans", f"seed={s}", f"scenario.seed={t}"], results_of("kmeans", s, t, total(s, t)))
            for t in range(3) for s in range(2)]
    make_multirun(tmp_path / "mr", jobs, SWEEP, curves=False)
    return tmp_path / "mr"


def headline(runs):
    (row,) = [r for r in summary_rows(runs) if r["metric"] == HEADLINE]
    return row


def clean():
    values = np.array([total(s, t) for t in range(3) for s in range(2)])
    return len(values), float(np.sort(values)[1:-1].mean())  # IQM of 6 runs: int(1.5) = 1 cut from each end


def edit_results(folder, change):
    path = folder / "results.json"
    results = json.loads(path.read_text())
    change(results)
    path.write_text(json.dumps(results))


def test_the_clean_sweep_counts_six_finished_jobs(sweep):
    runs = collect_runs(sweep)
    assert runs.summary() == "6 jobs: 6 finished, 0 failed, 0 invalid, 0 stale, 0 missing"
    assert (headline(runs)["runs"], headline(runs)["iqm"]) == pytest.approx(clean())


@pytest.mark.parametrize("where", ["sibling", "nested"])
def test_a_duplicated_job_folder_is_one_run(sweep, where):
    target = sweep / "0_copy" if where == "sibling" else sweep / "3" / "copy_of_0"
    shutil.copytree(sweep / "0", target)
    runs = collect_runs(sweep)
    assert runs.summary() == "6 jobs: 6 finished, 0 failed, 0 invalid, 0 stale, 0 missing; 1 duplicate record counted once"
    assert (headline(runs)["runs"], headline(runs)["iqm"]) == pytest.approx(clean())
    assert "| kmeans | `+experiment=kmeans seed=0 scenario.seed=0` | 2 |" in markdown(runs)


def test_a_job_without_its_config_is_invalid_not_pooled(sweep):
    (sweep / "0" / ".hydra" / "config.yaml").unlink()
    runs = collect_runs(sweep)
    assert runs.summary() == "6 jobs: 5 finished, 0 failed, 1 invalid, 0 stale, 0 missing"
    (bad,) = runs.unfinished
    assert bad.error == "no .hydra/config.yaml: the record cannot be checked against its configuration"
    assert headline(runs)["runs"] == 5


def test_a_bare_results_json_of_a_job_with_its_config_is_a_duplicate(sweep):
    (sweep / "loose").mkdir()
    shutil.copy(sweep / "0" / "results.json", sweep / "loose" / "results.json")
    runs = collect_runs(sweep)
    assert runs.summary() == "6 jobs: 6 finished, 0 failed, 0 invalid, 0 stale, 0 missing; 1 duplicate record counted once"
    assert headline(runs)["runs"] == 6


def test_a_bare_results_json_alone_is_one_invalid_job_not_also_missing(sweep):
    shutil.rmtree(sweep / "0" / ".hydra")  # the job's folder lost .hydra: nothing vouches for its setting
    runs = collect_runs(sweep)
    assert runs.summary() == "6 jobs: 5 finished, 0 failed, 1 invalid, 0 stale, 0 missing"
    (bad,) = runs.unfinished
    assert bad.error.startswith("a bare results.json (no .hydra/config.yaml) that no record with its config vouches for")
    assert headline(runs)["runs"] == 5


def test_a_job_whose_overrides_miss_its_setting_is_counted_in_its_configs_row(tmp_path):
    jobs = [(["+experiment=kmeans", f"channel.alpha_ol={a}", f"seed={s}", "scenario.seed=0"], results_of("kmeans", s, 0, v + s))
            for a, v in ((0.8, 30.0), (1.0, 50.0)) for s in range(2)]
    make_multirun(tmp_path / "mr", jobs, ["+experiment=kmeans", "channel.alpha_ol=0.8,1.0", "seed=0,1", "scenario.seed=0"], curves=False)
    ov = tmp_path / "mr" / "1" / ".hydra" / "overrides.yaml"  # job 1: alpha_ol 0.8, seed 1
    ov.write_text(yaml.safe_dump([o for o in yaml.safe_load(ov.read_text()) if not o.startswith("channel.alpha_ol")]))
    runs = collect_runs(tmp_path / "mr")
    assert runs.summary() == "4 jobs: 4 finished, 0 failed, 0 invalid, 0 stale, 0 missing"
    rows = {r["setting"]: r for r in summary_rows(runs) if r["metric"] == HEADLINE}
    assert set(rows) == {"channel.alpha_ol=0.8", "channel.alpha_ol=1.0"}  # no "default" row made from the odd job
    assert rows["channel.alpha_ol=0.8"]["runs"] == 2 and rows["channel.alpha_ol=0.8"]["iqm"] == pytest.approx(30.5)
    (note,) = [line for line in markdown(runs).splitlines() if line.startswith("- ")]
    assert note.endswith("/mr/1: its overrides.yaml says setting 'default', its config is that of 'channel.alpha_ol=0.8' "
                         f"({runs.jobs[1].setting[:12]}): counted there")


def test_a_scenario_seed_that_disagrees_with_the_config_is_refused(sweep):
    edit_results(sweep / "0", lambda r: r.update(scenario_seed=2))  # job 0 is scenario seed 0: this would move it to 2
    runs = collect_runs(sweep)
    assert runs.summary() == "6 jobs: 5 finished, 0 failed, 1 invalid, 0 stale, 0 missing"
    (bad,) = runs.unfinished
    assert bad.error == "scenario_seed 2 in results.json, but scenario.seed=0 in its config"
    assert headline(runs)["tasks"] == 3 and headline(runs)["runs"] == 5


def test_a_null_metric_is_an_invalid_job_never_a_traceback(sweep, capsys):
    edit_results(sweep / "0", lambda r: r["time_avg"].update(total_mbps=None))
    edit_results(sweep / "1", lambda r: r["final"].update(jain="high"))
    runs = collect_runs(sweep)
    assert runs.summary() == "6 jobs: 4 finished, 0 failed, 2 invalid, 0 stale, 0 missing"
    assert sorted(j.error for j in runs.unfinished) == ["not a number at final.jain (\"high\")", "not a number at time_avg.total_mbps (null)"]
    assert report.main([str(sweep)]) == 0
    out = capsys.readouterr().out
    assert "\njobs: 6 jobs: 4 finished, 0 failed, 2 invalid, 0 stale, 0 missing\n" in out
    assert "| invalid | kmeans | `+experiment=kmeans seed=0 scenario.seed=0` | not a number at time_avg.total_mbps (null) |" in out


def test_a_row_of_two_setting_hashes_is_refused_in_one_line(sweep, capsys):
    cfg = sweep / "0" / ".hydra" / "config.yaml"  # job 0 ran 80 episodes where the others ran 40, and no override says so
    config = yaml.safe_load(cfg.read_text())
    config["train"]["episodes"] = 80
    cfg.write_text(yaml.safe_dump(config))
    from omegaconf import OmegaConf

    from rl_uav.experiment.results import config_sha256, setting_sha256

    edit_results(sweep / "0", lambda r: r.update(config_sha256=config_sha256(OmegaConf.create(config)), setting_sha256=setting_sha256(config)))
    assert collect_runs(sweep).summary() == "6 jobs: 6 finished, 0 failed, 0 invalid, 0 stale, 0 missing"
    assert report.main([str(sweep)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("error: row kmeans (default) mixes 2 setting hashes: ")
    assert f"mixes 2 setting hashes: {sweep / '0'} (" in err  # the job of the smaller hash is named as the odd one
    assert "in train.episodes (80 vs 40), which their overrides.yaml do not tell apart" in err
    assert not (sweep / "results.md").exists()


def test_an_archived_record_is_checked_again_and_a_job_in_folder_and_archive_is_one(sweep, tmp_path):
    from rl_uav.reporting.runs import write_archive

    runs = collect_runs(sweep)
    write_archive(runs, tmp_path / "runs.jsonl.gz")
    copy = tmp_path / "copy"
    shutil.copytree(sweep, copy)  # the same jobs in another folder, and in the archive
    both = collect_runs(copy, tmp_path / "runs.jsonl.gz")
    assert both.summary() == "6 jobs: 6 finished, 0 failed, 0 invalid, 0 stale, 0 missing; 6 duplicate records counted once"
    assert headline(both)["runs"] == 6


def test_paper_values_appear_only_on_the_papers_setting(tmp_path):
    jobs = [(["+experiment=ra_qagc", f"channel.alpha_ol={a}", f"seed={s}", "scenario.seed=0"], results_of("ra_qagc", s, 0, 50.0 + s))
            for a in (0.8, 0.9) for s in range(2)]
    make_multirun(tmp_path / "mr", jobs, ["+experiment=ra_qagc", "channel.alpha_ol=0.8,0.9", "seed=0,1", "scenario.seed=0"], curves=False)
    runs = collect_runs(tmp_path / "mr")
    paper = {r["setting"]: r["paper"] for r in summary_rows(runs) if r["metric"] == HEADLINE}
    assert paper["channel.alpha_ol=0.8"] == "" and paper["channel.alpha_ol=0.9"] == 59.4
    md = markdown(runs)
    section = md.split("## channel.alpha_ol=0.8")[1].split("## ")[0]
    assert "(paper" not in section and "(paper 59.4)" in md.split("## channel.alpha_ol=0.9")[1]


def test_the_setting_hash_ignores_seeds_and_bookkeeping_and_follows_every_other_key():
    from rl_uav.experiment.results import setting_sha256

    base = {"seed": 0, "scenario": {"seed": 0, "num_users": 100}, "graph": {"seed": "${seed}"},
            "train": {"episodes": 40, "resume": "auto", "progress": True}, "logger": {"exp_name": "tb"}}
    same = [dict(base, seed=3), dict(base, scenario={"seed": 7, "num_users": 100}),
            dict(base, train={"episodes": 40, "resume": "never", "progress": False}), dict(base, logger={"exp_name": "other"})]
    other = [dict(base, scenario={"seed": 0, "num_users": 50}), dict(base, train={"episodes": 80, "resume": "auto", "progress": True}),
             dict(base, graph={"seed": 5})]  # a graph seed of its own is a setting; one that follows the seed is not
    assert {setting_sha256(c) for c in same} == {setting_sha256(base)}
    assert setting_sha256(base) not in {setting_sha256(c) for c in other} and len({setting_sha256(c) for c in other}) == 3


def kmeans_like(rng_seed=48, scenarios=10, runs=3):
    """A fixed data set the size of the comparison's (10 scenario seeds x 3 runs) with K-means'
    kind of spread: scenarios apart by about 10 Mbps, runs within one by about 4."""
    rng = np.random.default_rng(rng_seed)
    return [m + rng.normal(0.0, 4.0, size=runs) for m in rng.normal(45.0, 10.0, size=scenarios)]


@pytest.mark.parametrize("scale, tol", [(1.0, 0.1), (1 / 60.0, 0.005)])  # Mbps, and a normalised score
def test_interval_bounds_do_not_move_with_the_bootstrap_seed(scale, tol):
    from rl_uav.reporting.stats import interval_with_replicates

    strata = [s * scale for s in kmeans_like()]
    out = [interval_with_replicates(strata, reps=20_000, seed=seed, tolerance=tol) for seed in range(5)]
    low, high, reps = (np.array([o[k] for o in out]) for k in (1, 2, 3))
    assert np.ptp(low) <= tol and np.ptp(high) <= tol, (np.ptp(low), np.ptp(high), reps)
    assert reps.min() > 20_000  # the data set needs more than the first chunk: the rule added replicates
    # a fixed bootstrap of the old size moves the lower bound by more than that
    old = [interval_with_replicates(strata, reps=2000, seed=seed)[1] for seed in range(5)]
    assert np.ptp(old) > tol


def test_the_detectable_gap_is_what_the_verdict_rule_finds_most_of_the_time():
    from rl_uav.reporting.power import gap_for, verdict_rate

    rng = np.random.default_rng(5)
    for scenarios, runs, sigma, tau in [(10, 3, 1.0, 1.0), (5, 2, 1.0, 1.0)]:
        sd_gap = np.sqrt(2 * tau**2 + 2 * sigma**2 / runs)  # of the per-scenario gap of run means
        gap = gap_for(sd_gap, scenarios)
        power, _ = verdict_rate(scenarios, runs, gap, sigma, tau, 150, rng, reps=1000)
        assert 0.65 <= power <= 0.97, (scenarios, runs, power)
        half, _ = verdict_rate(scenarios, runs, gap / 2, sigma, tau, 150, rng, reps=1000)
        assert half < 0.5  # at half that gap the design mostly says nothing


def test_a_split_verdict_reads_as_no_verdict_at_this_design_beside_its_detectable_gap(tmp_path):
    from rl_uav.reporting.tables import claim_rows

    # RA-QAGC wins three scenario seeds by 4 and loses two by 4: split, and the design cannot see a 4 Mbps gap
    gaps = [4.0, 4.0, 4.0, -4.0, -4.0]
    jobs = [([f"+experiment={s}", f"seed={i}", f"scenario.seed={t}"], results_of(s, i, t, 50.0 + (g if s == "ra_qagc" else 0.0) + i))
            for s in ("ra_qagc", "gc_kmeans") for i in range(2) for t, g in enumerate(gaps)]
    make_multirun(tmp_path / "mr", jobs, ["+experiment=ra_qagc,gc_kmeans", "seed=0,1", "scenario.seed=0,1,2,3,4"], curves=False)
    runs = collect_runs(tmp_path / "mr")
    (claim,) = claim_rows(runs)
    assert claim["verdict"] == "split"
    means = np.array(gaps)
    from rl_uav.reporting.power import gap_for

    assert claim["detectable"] == pytest.approx(gap_for(means.std(ddof=1), 5)) and claim["detectable"] > 4.0
    line = next(x for x in markdown(runs).splitlines() if x.startswith("| default | RA-QAGC > GC-km |"))
    assert "| split: no verdict at this design | " in line and line.endswith(f"({claim['detectable_fraction']:.0%}) |")


def test_every_table_is_rebuilt_from_its_records_and_a_changed_table_is_caught(sweep, tmp_path, capsys):
    out = tmp_path / "results" / "part"
    assert report.main([str(out), str(sweep)]) == 0
    shutil.rmtree(sweep)  # the run folders are gone: the records are all that is left
    (tmp_path / "results" / "unrecorded").mkdir()
    (tmp_path / "results" / "unrecorded" / "results.md").write_text("# a table without records\n")
    capsys.readouterr()
    assert report.main(["--check", str(tmp_path / "results")]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "1 report folders rebuilt from their records, 0 differences; 1 without records"
    md = out / "results.md"
    md.write_text(md.read_text().replace("| K-means | 6 |", "| K-means | 7 |"))
    assert report.main(["--check", str(tmp_path / "results")]) == 1
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"{md}: differs from its rebuild from runs.jsonl.gz (line ")
    assert report.main(["--rebuild", str(tmp_path / "results")]) == 0
    assert report.main(["--check", str(tmp_path / "results")]) == 0


def test_every_committed_table_equals_its_rebuild_from_the_committed_records():
    from pathlib import Path

    from rl_uav.reporting.rebuild import check, report_folders

    root = Path(__file__).resolve().parents[1] / "experiments" / "results"
    checked, differences, unrecorded = check(root)
    assert differences == []
    assert sorted(checked + unrecorded) == report_folders(root)  # every report folder is either rebuilt or listed
    assert all((f / "runs.jsonl.gz").is_file() for f in checked)


@pytest.mark.slow  # a two-job training sweep (about 30 s here)
def test_training_writes_the_setting_hash_its_stored_config_gives(tmp_path, run):
    """The hash in results.json is the one a report computes from the job's .hydra/config.yaml,
    so records written before the key existed get the same one; two seeds of one setting share it."""
    from rl_uav.experiment.results import RECORD_VERSION, setting_sha256

    tiny = ["scenario.num_users=30", "scenario.horizon=10", "graph.n0=300", "graph.n_cand=30", "graph.m=20", "graph.i_max=200",
            "graph.chains=4", "eval.fading_draws=4", "logger.figures=false", "train.num_envs=4", "train.episodes=8"]
    r = run("rl_uav.train", "-m", "+experiment=random", "seed=0,1", *tiny, f"hydra.sweep.dir={tmp_path / 'sweep'}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    found = sorted((tmp_path / "sweep").glob("*/results.json"))
    records = [json.loads(p.read_text()) for p in found]
    assert len(records) == 2 and all(rec["record_version"] == RECORD_VERSION for rec in records)
    for path, rec in zip(found, records):  # the random graph's seed follows the learning seed: still one setting
        assert rec["setting_sha256"] == setting_sha256(yaml.safe_load((path.parent / ".hydra" / "config.yaml").read_text()))
    assert records[0]["setting_sha256"] == records[1]["setting_sha256"] and records[0]["config_sha256"] != records[1]["config_sha256"]
    assert collect_runs(tmp_path / "sweep").summary() == "2 jobs: 2 finished, 0 failed, 0 invalid, 0 stale, 0 missing"
