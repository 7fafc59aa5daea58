"""The comparison report on synthetic multirun dirs made from known numbers."""

import csv
import json
import math

import numpy as np
import pytest
import yaml
from scipy.stats import bootstrap, trim_mean

from rl_uav.reporting.runs import collect_runs
from rl_uav.reporting.stats import iqm, iqm_interval, probability_of_improvement
from rl_uav.reporting.tables import claim_rows, improvement_rows, paper_name, scheme_name, summary_rows

K, T, N = 6, 5, 3
FIGURES = ["fig1_total_throughput", "fig2_deployments", "fig3_rate_cdf", "fig4_sum_rate_over_slots", "fig5_priority_throughput",
           "fig6_trajectories", "learning_curves"]


def results_of(scheme, seed, scenario_seed, total, moving=False):
    part = {"total_mbps": total, "priority_mbps": total / 4, "utility": total, "outage_fraction": 0.1, "jain": 0.5,
            "per_user_mbps": [total / K] * K}
    r = {"scheme": scheme, "algo": "iql", "graph": "g", "seed": seed, "scenario_seed": scenario_seed, "episodes": 40,
         "time_avg": part, "final": part, "train_seconds": 1.0, "per_slot_total_mbps": [total] * T,
         "trajectory_xy": [[[100.0 * n, 100.0 + t] for n in range(N)] for t in range(T + 1)],
         "priority": [1, 1, 0, 0, 0, 0], "users_xy": [[50.0 * k, 60.0] for k in range(K)]}
    if moving:
        r["users_xy_slots"] = [[[50.0 * k + t, 60.0] for k in range(K)] for t in range(T)]
    return r


def make_multirun(root, jobs, expected_sweep, failed=(), curves=True):
    """A Hydra-like multirun: multirun.yaml with the sweep, one folder per job (.hydra/overrides.yaml, results.json)."""
    root.mkdir(parents=True)
    (root / "multirun.yaml").write_text(yaml.safe_dump({"hydra": {"sweeper": {"_target_": "hydra._internal.core_plugins.basic_sweeper.BasicSweeper"},
                                                                  "overrides": {"task": expected_sweep}}}))
    for i, (overrides, res) in enumerate(jobs):
        d = root / str(i)
        (d / ".hydra").mkdir(parents=True)
        (d / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
        (d / "results.json").write_text(json.dumps(res))
        if curves:
            from torch.utils.tensorboard import SummaryWriter

            with SummaryWriter(str(d / "tb")) as w:
                for step in (20, 40):
                    w.add_scalar("train/total_mbps", res["time_avg"]["total_mbps"] * step / 40, step)
    for j, overrides in enumerate(failed):
        d = root / f"failed{j}"
        (d / ".hydra").mkdir(parents=True)
        (d / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
        (d / "train.log").write_text("[INFO] - stage 1 ...\nRuntimeError: out of memory\n")


def test_iqm_is_the_mean_of_the_middle_half_and_its_interval_matches_scipys_bootstrap():
    x = np.arange(1.0, 9.0)  # 1..8: the middle half is 3, 4, 5, 6
    assert iqm(x) == pytest.approx(4.5)
    point, low, high = iqm_interval([x], reps=4000)
    ref = bootstrap((x,), lambda s, axis: trim_mean(s, 0.25, axis=axis), n_resamples=4000, method="percentile", rng=np.random.default_rng(1))
    assert point == pytest.approx(4.5)
    assert low == pytest.approx(ref.confidence_interval.low, abs=0.3) and high == pytest.approx(ref.confidence_interval.high, abs=0.3)
    assert low < 4.5 < high


def test_the_bootstrap_is_stratified_by_scenario():
    # no spread within a scenario: every stratified resample is the same set of runs, so the
    # interval collapses onto the IQM (a pooled bootstrap would mix 10s and 20s and spread)
    point, low, high = iqm_interval([np.full(3, 10.0), np.full(3, 20.0)])
    assert point == pytest.approx(15.0) and low == pytest.approx(15.0) and high == pytest.approx(15.0)


def test_probability_of_improvement_counts_ties_as_half_and_averages_over_tasks():
    p, low, high, tasks = probability_of_improvement({0: [2.0, 3.0], 1: [5.0]}, {0: [1.0, 1.0], 1: [5.0]})
    assert tasks == 2 and p == pytest.approx((1.0 + 0.5) / 2)
    assert probability_of_improvement({0: [1.0]}, {1: [0.0]})[3] == 0  # no common scenario: nothing to compare


def test_report_gives_the_known_iqm_keeps_swept_settings_apart_and_lists_failed_and_missing_jobs(tmp_path):
    totals = {("ra_qagc", "inter_cell"): [50.0, 60.0, 70.0, 80.0], ("ra_qagc", "co_channel"): [100.0, 110.0, 120.0, 130.0],
              ("random", "inter_cell"): [10.0, 20.0, 30.0, 40.0], ("random", "co_channel"): [60.0, 70.0, 80.0, 90.0]}
    jobs = []
    for (scheme, interference), values in totals.items():
        for i, v in enumerate(values):
            seed, scen = i % 2, i // 2
            jobs.append(([f"+experiment={scheme}", f"channel.interference={interference}", f"seed={seed}", f"scenario.seed={scen}"],
                         results_of(scheme, seed, scen, v)))
    sweep = ["+experiment=ra_qagc,random", "channel.interference=inter_cell,co_channel", "seed=0,1,2", "scenario.seed=0,1"]
    failed = [["+experiment=random", "channel.interference=inter_cell", "seed=2", "scenario.seed=0"]]
    make_multirun(tmp_path / "mr", jobs, sweep, failed, curves=False)
    runs = collect_runs(tmp_path / "mr")
    assert runs.swept_keys() == ["channel.interference"]
    assert len(runs.finished) == 16 and [j.status for j in runs.unfinished].count("failed") == 1
    assert [j.status for j in runs.unfinished].count("missing") == 24 - 16 - 1  # seed 2 never ran elsewhere
    rows = {(r["scheme"], r["setting"], r["metric"]): r for r in summary_rows(runs)}
    ra = rows["ra_qagc", "channel.interference=co_channel", "time_avg.total_mbps"]
    assert ra["runs"] == 4 and ra["tasks"] == 2 and ra["iqm"] == pytest.approx(115.0)  # middle half of 100..130
    assert ra["paper"] == 59.4 and ra["ci_low"] <= 115.0 <= ra["ci_high"]
    assert rows["ra_qagc", "channel.interference=inter_cell", "time_avg.total_mbps"]["iqm"] == pytest.approx(65.0)
    assert rows["random", "channel.interference=inter_cell", "time_avg.median_rate_priority_mbps"]["iqm"] == pytest.approx(25.0 / K)
    poi = {(r["setting"], r["y"], r["metric"]): r for r in improvement_rows(runs)}
    assert poi["channel.interference=inter_cell", "random", "time_avg.total_mbps"]["p"] == pytest.approx(1.0)
    claims = claim_rows(runs)
    assert claims == [] or all(c["claim"] == "RA-QAGC > Random" for c in claims)  # only one claimed pair ran


def test_report_cli_writes_csv_md_and_every_figure(tmp_path, run):
    jobs = []
    for scheme, base in [("ra_qagc", 60.0), ("igcvis", 40.0), ("jutap", 30.0), ("gc_kmeans", 50.0), ("random", 20.0)]:
        for seed in range(3):
            jobs.append(([f"+experiment={scheme}", f"seed={seed}"], results_of(scheme, seed, 0, base + seed, moving=(scheme == "ra_qagc" and seed == 0))))
    make_multirun(tmp_path / "mr", jobs, ["+experiment=ra_qagc,igcvis,jutap,gc_kmeans,random", "seed=0,1,2"], failed=[["+experiment=jutap", "seed=3"]])
    r = run("rl_uav.report", str(tmp_path / "mr"), cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    out = tmp_path / "mr"
    with open(out / "results.csv") as f:
        table = list(csv.DictReader(f))
    assert {"scheme", "metric", "runs", "iqm", "ci_low", "ci_high", "paper"} <= set(table[0])
    ra = next(t for t in table if t["scheme"] == "ra_qagc" and t["metric"] == "final.total_mbps")
    assert float(ra["iqm"]) == pytest.approx(61.0) and ra["runs"] == "3" and float(ra["paper"]) == 59.4
    md = (out / "results.md").read_text()
    assert "| RA-QAGC | 3 | 61.00 [" in md and "Probability of improvement" in md
    assert "| failed | jutap | `+experiment=jutap seed=3` | RuntimeError: out of memory |" in md
    assert "RA-QAGC > GC-km | 1.00" in md  # 60..62 always beats 50..52
    for name in FIGURES:
        assert (out / "figures" / f"{name}.png").stat().st_size > 1000, name
    assert any((out / "report_tb").glob("events.out.tfevents.*"))


def test_report_without_finished_jobs_is_a_one_line_error(tmp_path, run):
    (tmp_path / "empty").mkdir()
    r = run("rl_uav.report", str(tmp_path / "empty"), cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.strip().startswith("error: no finished job") and len(r.stderr.strip().splitlines()) == 1


def test_scheme_names_follow_the_paper():
    assert scheme_name("iql", "kmeans") == "GC-km" and scheme_name("iql", "snr") == "GC-SNRP"
    assert scheme_name("static", "kmeans_static") == "K-means" and scheme_name("static", "random") == "Random"
    assert scheme_name("static", "kmeans") == "extra: static on kmeans"  # the snapped-centroid row is not the paper's K-means
    assert paper_name("jutap") == "JUTAP" and paper_name("iql@ra_qagc") == "RA-QAGC" and paper_name("x") == "extra: x"
    assert not math.isnan(iqm([1.0]))


def test_a_claim_with_one_run_per_scenario_only_leans(tmp_path):
    jobs = [([f"+experiment={s}", f"scenario.seed={t}"], results_of(s, 0, t, v + t)) for s, v in [("ra_qagc", 60.0), ("gc_kmeans", 50.0)] for t in range(3)]
    make_multirun(tmp_path / "mr", jobs, ["+experiment=ra_qagc,gc_kmeans", "scenario.seed=0,1,2"], curves=False)
    (claim,) = claim_rows(collect_runs(tmp_path / "mr"))
    assert claim["p"] == pytest.approx(1.0) and claim["verdict"] == "leans holds (1 run per scenario)"


def test_a_grid_graph_scheme_absent_under_a_graph_setting_is_compared_through_its_default_runs(tmp_path):
    # the grid graph reads no graph.prescreen: iGCVis's default runs stand for it there, said so;
    # a channel setting changes every scheme, so there nothing is borrowed
    main = [([f"+experiment={s}", f"seed={i}", f"scenario.seed={t}"], results_of(s, i, t, v + i))
            for s, v in [("ra_qagc", 60.0), ("igcvis", 40.0)] for i in range(2) for t in range(2)]
    make_multirun(tmp_path / "main", main, ["+experiment=ra_qagc,igcvis", "seed=0,1", "scenario.seed=0,1"], curves=False)
    for name, setting, v in [("pre", "graph.prescreen=global", 30.0), ("co", "channel.interference=co_channel", 90.0)]:
        jobs = [(["+experiment=ra_qagc", setting, f"seed={i}", f"scenario.seed={t}"], results_of("ra_qagc", i, t, v + i)) for i in range(2) for t in range(2)]
        make_multirun(tmp_path / name, jobs, ["+experiment=ra_qagc", setting, "seed=0,1", "scenario.seed=0,1"], curves=False)
    runs = collect_runs(tmp_path / "main", tmp_path / "pre", tmp_path / "co")
    claims = {(c["setting"], c["claim"]): c for c in claim_rows(runs)}
    assert set(claims) == {("", "RA-QAGC > iGCVis (GVis&Comm)"), ("graph.prescreen=global", "RA-QAGC > iGCVis (GVis&Comm)")}
    assert claims["", "RA-QAGC > iGCVis (GVis&Comm)"]["verdict"] == "holds"
    borrowed = claims["graph.prescreen=global", "RA-QAGC > iGCVis (GVis&Comm)"]
    assert borrowed["p"] == pytest.approx(0.0) and borrowed["verdict"].startswith("reversed (iGCVis (GVis&Comm): the default runs")
    poi = {(r["setting"], r["y"]): r for r in improvement_rows(runs) if r["metric"] == "time_avg.total_mbps"}
    assert poi["graph.prescreen=global", "igcvis"]["borrowed"] and not poi["", "igcvis"]["borrowed"]
    assert ("channel.interference=co_channel", "igcvis") not in poi
