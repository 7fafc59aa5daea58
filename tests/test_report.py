"""The comparison report on synthetic multirun dirs made from known numbers."""

import csv
import json
import math

import numpy as np
import pytest
import yaml
from scipy.stats import bootstrap, trim_mean

from rl_uav.reporting.runs import collect_runs
from rl_uav.reporting.schemes import SCHEMES
from rl_uav.reporting.stats import iqm, iqm_interval, probability_of_improvement
from rl_uav.reporting.tables import claim_rows, improvement_rows, markdown, paper_name, scheme_name, summary_rows, to_csv

K, T, N = 6, 5, 3
FIGURES = ["fig1_total_throughput", "fig2_deployments", "fig3_rate_cdf", "fig4_sum_rate_over_slots", "fig5_priority_throughput",
           "fig6_trajectories", "learning_curves"]


def results_of(scheme, seed, scenario_seed, total, moving=False):
    part = {"total_mbps": total, "priority_mbps": total / 4, "utility": total, "outage_fraction": 0.1, "jain": 0.5,
            "per_user_mbps": [total / K] * K}
    _, algo, graph = SCHEMES.get(scheme, ("", "iql", "g"))
    r = {"scheme": scheme, "algo": algo, "graph": graph, "seed": seed, "scenario_seed": scenario_seed, "episodes": 40,
         "time_avg": part, "final": part, "train_seconds": 1.0, "per_slot_total_mbps": [total] * T,
         "trajectory_xy": [[[100.0 * n, 100.0 + t] for n in range(N)] for t in range(T + 1)],
         "priority": [1, 1, 0, 0, 0, 0], "users_xy": [[50.0 * k, 60.0] for k in range(K)]}
    if moving:
        r["users_xy_slots"] = [[[50.0 * k + t, 60.0] for k in range(K)] for t in range(T)]
    return r


PAPER_CONFIG = {
    "scenario": {"name": "paper", "area_m": 1000.0, "num_uavs": 3, "num_users": 100, "priority_ratio": 0.3, "layout": "hotspots",
                 "mobility": "static", "horizon": 50, "users_csv": None, "seed": 0},
    "channel": {"alpha_ol": 0.9, "interference": "inter_cell", "fading": "rayleigh", "bandwidth_mhz": 20.0, "carrier_ghz": 2.0,
                "path_loss_exponent": 2.5, "w_pr": 4.0, "w_nr": 1.0, "sinr_th_db": -15.0, "association": "average"},
    "train": {"episodes": 40, "resume": "auto", "progress": False}, "eval": {"policy": "greedy"},
}


def config_of(overrides, results):
    """A job's .hydra/config.yaml as training would leave it: the paper's setting, the record's
    scheme, algo, graph and seeds, and every dotted override (``channel.alpha_ol=0.8``) applied."""
    import copy

    cfg = copy.deepcopy(PAPER_CONFIG)
    cfg.update(scheme=results.get("scheme"), seed=results.get("seed"), algo={"name": results.get("algo")}, graph={"name": results.get("graph")})
    cfg["scenario"]["seed"] = results.get("scenario_seed")
    for o in overrides:
        key, _, value = o.lstrip("+~").partition("=")
        if "." in key and key not in ("scenario.seed",):
            node = cfg
            *parents, leaf = key.split(".")
            for part in parents:
                node = node.setdefault(part, {})
            node[leaf] = yaml.safe_load(value)
    return cfg


def with_config(overrides, results, config=None):
    """(config, results carrying the hashes training gives that config)."""
    from omegaconf import OmegaConf

    from rl_uav.experiment.results import RECORD_VERSION, config_sha256, setting_sha256

    config = config_of(overrides, results) if config is None else config
    results = dict(results, config_sha256=config_sha256(OmegaConf.create(config)), setting_sha256=setting_sha256(config),
                   record_version=RECORD_VERSION)
    return config, results


def make_multirun(root, jobs, expected_sweep, failed=(), curves=True):
    """A Hydra-like multirun: multirun.yaml with the sweep, one folder per job (.hydra/overrides.yaml, results.json)."""
    root.mkdir(parents=True)
    (root / "multirun.yaml").write_text(yaml.safe_dump({"hydra": {"sweeper": {"_target_": "hydra._internal.core_plugins.basic_sweeper.BasicSweeper"},
                                                                  "overrides": {"task": expected_sweep}}}))
    for i, (overrides, res) in enumerate(jobs):
        d = root / str(i)
        (d / ".hydra").mkdir(parents=True)
        (d / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
        config, res = with_config(overrides, res)
        (d / ".hydra" / "config.yaml").write_text(yaml.safe_dump(config))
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


def test_the_bootstrap_resamples_scenarios_too():
    # no spread within a scenario, but the scenarios differ: resampling runs within fixed
    # scenarios would print a zero-width [15, 15]; drawing the scenarios spans 10 to 20
    point, low, high = iqm_interval([np.full(3, 10.0), np.full(3, 20.0)])
    assert point == pytest.approx(15.0) and low == pytest.approx(10.0) and high == pytest.approx(20.0)
    # one scenario: runs only; a single run: no interval at all
    assert iqm_interval([np.array([1.0, 2.0, 3.0, 4.0])])[1] < 2.5
    assert all(np.isnan(iqm_interval([np.array([7.0])])[1:]))


def test_the_two_level_iqm_matches_a_plain_loop_over_replicates():
    rng = np.random.default_rng(3)
    strata = [rng.normal(size=n) + 3 * i for i, n in enumerate([3, 5, 4])]  # unequal runs per scenario
    from rl_uav.reporting.stats import _nan_iqm, two_level_samples

    samples = two_level_samples(strata, 50, np.random.default_rng(0))
    by_loop = [iqm(row[~np.isnan(row)]) for row in samples]
    assert np.allclose(_nan_iqm(samples), by_loop)
    assert all((~np.isnan(row)).sum() >= 9 for row in samples)  # three strata drawn, each whole


def test_iqm_trims_whole_runs_as_rliable_computes_it():
    # int(n / 4) runs from each end: n = 3 keeps every run (the plain mean), n = 7 keeps the middle 5
    assert iqm([1.0, 2.0, 30.0]) == pytest.approx(11.0)
    assert iqm([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 700.0]) == pytest.approx(4.0)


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
    assert ra["paper"] == "" and ra["ci_low"] <= 115.0 <= ra["ci_high"]  # co_channel is not the paper's setting
    assert rows["ra_qagc", "channel.interference=inter_cell", "time_avg.total_mbps"]["iqm"] == pytest.approx(65.0)
    assert rows["ra_qagc", "channel.interference=inter_cell", "time_avg.total_mbps"]["paper"] == 59.4  # inter_cell is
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


def test_a_claim_with_one_run_per_scenario_is_na_and_no_zero_width_interval_is_printed(tmp_path):
    jobs = [([f"+experiment={s}", f"scenario.seed={t}"], results_of(s, 0, t, v + t)) for s, v in [("ra_qagc", 60.0), ("gc_kmeans", 50.0)] for t in range(3)]
    jobs.append((["+experiment=random", "scenario.seed=0"], results_of("random", 0, 0, 20.0)))  # a single run
    make_multirun(tmp_path / "mr", jobs, ["+experiment=ra_qagc,gc_kmeans,random", "scenario.seed=0,1,2"], curves=False)
    runs = collect_runs(tmp_path / "mr")
    (claim,) = [c for c in claim_rows(runs) if c["claim"] == "RA-QAGC > GC-km"]
    assert claim["p"] == pytest.approx(1.0) and claim["verdict"] == "n/a" and (claim["wins"], claim["tasks"]) == (3, 3)
    md = markdown(runs)
    assert "| RA-QAGC > GC-km | 1.00 | n/a | 3 of 3 | n/a |" in md
    assert "| Random | 1 | 20.00 (no interval) (paper 33.9) |" in md
    lone = [r for r in summary_rows(runs) if r["scheme"] == "random"]
    assert lone and all(math.isnan(r["ci_low"]) for r in lone)
    assert ",20," in to_csv(lone).splitlines()[1] and "nan" not in to_csv(lone)  # empty bounds, never NaN or 20 twice


def claim_case(tmp_path, margins, runs_per_scenario=3):
    """RA-QAGC against GC-km on len(margins) scenario seeds: RA-QAGC's runs are GC-km's plus the
    scenario's margin (run-to-run noise of 1 Mbps either way)."""
    rng = np.random.default_rng(0)
    jobs = []
    for t, margin in enumerate(margins):
        base = 50.0 + 5 * t
        for i in range(runs_per_scenario):
            for scheme, v in [("gc_kmeans", base + rng.normal()), ("ra_qagc", base + margin + rng.normal())]:
                jobs.append(([f"+experiment={scheme}", f"seed={i}", f"scenario.seed={t}"], results_of(scheme, i, t, v)))
    sweep = ["+experiment=ra_qagc,gc_kmeans", f"seed={','.join(map(str, range(runs_per_scenario)))}",
             f"scenario.seed={','.join(map(str, range(len(margins))))}"]
    make_multirun(tmp_path, jobs, sweep, curves=False)
    (claim,) = claim_rows(collect_runs(tmp_path))
    return claim


def test_a_claim_won_on_two_scenarios_and_lost_on_the_third_is_split(tmp_path):
    claim = claim_case(tmp_path / "three", [10.0, 10.0, -10.0])
    # within each scenario the outcome is certain: resampling runs only would give [0.67, 0.67], "holds"
    assert claim["p"] == pytest.approx(2 / 3) and (claim["wins"], claim["losses"], claim["tasks"]) == (2, 1, 3)
    assert claim["ci_low"] < 0.5 < claim["ci_high"] and claim["verdict"] == "split"


def test_a_claim_won_on_all_ten_scenarios_by_a_clear_margin_holds(tmp_path):
    claim = claim_case(tmp_path / "ten", [10.0] * 10)
    assert claim["p"] == pytest.approx(1.0) and claim["wins"] == 10 and claim["verdict"] == "holds"
    assert claim_case(tmp_path / "none", [0.0] * 4)["verdict"] in ("split", "unclear")


@pytest.mark.parametrize("scenarios, runs_per_scenario", [(10, 3), (5, 2)])  # the comparison's and the robustness parts' sizes
def test_the_verdict_rule_rarely_separates_equal_schemes(scenarios, runs_per_scenario):
    # equal schemes with run-to-run noise and a scheme-by-scenario interaction (equal on average
    # over scenarios, not on each): a verdict other than split / unclear is a false one
    rng = np.random.default_rng(7)
    sims, false = 400, 0
    for k in range(sims):
        tau = (0.0, 1.0, 3.0)[k % 3]  # interaction sd, in units of the run-to-run sd
        effect = rng.normal(0, tau, size=(2, scenarios))
        x = {t: effect[0, t] + rng.normal(size=runs_per_scenario) for t in range(scenarios)}
        y = {t: effect[1, t] + rng.normal(size=runs_per_scenario) for t in range(scenarios)}
        p, low, high, _ = probability_of_improvement(x, y, reps=1000, seed=k)
        false += low > 0.5 or high < 0.5
    assert false / sims <= 0.06, false / sims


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


def job_folder(root, name, overrides, results, config=None):
    """One job folder as Hydra leaves it: .hydra/overrides.yaml, .hydra/config.yaml (``config``,
    else made from the overrides, with the results carrying its hashes), results.json."""
    d = root / name
    (d / ".hydra").mkdir(parents=True)
    (d / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
    if config is None:
        config, results = with_config(overrides, results)
    (d / ".hydra" / "config.yaml").write_text(yaml.safe_dump(config))
    (d / "results.json").write_text(json.dumps(results))
    return d


def test_a_results_json_of_another_configuration_is_stale_and_left_out(tmp_path):
    from omegaconf import OmegaConf

    from rl_uav.experiment.results import config_sha256

    now = [{"train": {"episodes": 40, "resume": "auto"}, "scenario": {"seed": 0}, "seed": s} for s in (0, 1)]
    before = {"train": {"episodes": 20, "resume": "auto"}, "scenario": {"seed": 0}, "seed": 1}
    fresh = dict(results_of("ra_qagc", 0, 0, 60.0), config_sha256=config_sha256(OmegaConf.create(now[0])))
    old = dict(results_of("ra_qagc", 1, 0, 90.0), config_sha256=config_sha256(OmegaConf.create(before)))
    job_folder(tmp_path, "0", ["+experiment=ra_qagc", "seed=0"], fresh, now[0])
    job_folder(tmp_path, "1", ["+experiment=ra_qagc", "seed=1"], old, now[1])  # the rerun with `now` failed
    runs = collect_runs(tmp_path)
    assert [j.path.name for j in runs.finished] == ["0"]
    assert [(j.path.name, j.status) for j in runs.unfinished] == [("1", "stale")]
    assert "| stale | ra_qagc |" in markdown(runs)


def test_a_job_reached_through_two_given_directories_counts_once(tmp_path):
    for i in range(3):
        job_folder(tmp_path / "part", str(i), ["+experiment=ra_qagc", f"seed={i}"], results_of("ra_qagc", i, 0, 60.0 + i))
    runs = collect_runs(tmp_path, tmp_path / "part", tmp_path / "part" / ".." / "part")
    assert len(runs.jobs) == 3
    (row,) = [r for r in summary_rows(runs) if r["metric"] == "time_avg.total_mbps"]
    assert row["runs"] == 3


def test_a_named_scheme_with_its_graph_overridden_gets_a_row_of_its_own(tmp_path):
    for i in range(2):
        job_folder(tmp_path, f"a{i}", ["+experiment=ra_qagc", f"seed={i}"], results_of("ra_qagc", i, 0, 60.0))
        moved = dict(results_of("ra_qagc", i, 0, 40.0), graph="kmeans")  # +experiment=ra_qagc graph=kmeans
        job_folder(tmp_path, f"b{i}", ["+experiment=ra_qagc", "graph=kmeans", f"seed={i}"], moved)
    rows = {r["name"]: r for r in summary_rows(collect_runs(tmp_path)) if r["metric"] == "time_avg.total_mbps"}
    assert rows["RA-QAGC"]["iqm"] == pytest.approx(60.0) and rows["RA-QAGC"]["runs"] == 2
    assert rows["extra: RA-QAGC with algo=iql, graph=kmeans"]["iqm"] == pytest.approx(40.0)


def test_a_results_json_without_scenario_seed_is_refused_in_one_line(tmp_path, run):
    res = results_of("ra_qagc", 0, 0, 60.0)
    del res["scenario_seed"]
    job_folder(tmp_path / "mr", "0", ["+experiment=ra_qagc"], res)
    r = run("rl_uav.report", str(tmp_path / "mr"), cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "results.json: no scenario_seed" in r.stderr and not (tmp_path / "mr" / "results.md").exists()


def test_a_results_json_holding_nan_is_invalid_and_left_out(tmp_path):
    job_folder(tmp_path, "0", ["+experiment=ra_qagc", "seed=0"], results_of("ra_qagc", 0, 0, 60.0))
    job_folder(tmp_path, "1", ["+experiment=ra_qagc", "seed=1"], results_of("ra_qagc", 1, 0, float("nan")))  # json writes NaN
    runs = collect_runs(tmp_path)
    assert len(runs.finished) == 1 and runs.unfinished[0].status == "invalid"
    assert "time_avg.total_mbps" in runs.unfinished[0].error


def test_every_claim_row_shows_the_shared_scenario_seeds(tmp_path):
    jobs = [([f"+experiment={s}", f"seed={i}", f"scenario.seed={t}"], results_of(s, i, t, v + i + 3 * t))
            for s, v, ts in [("ra_qagc", 60.0, range(4)), ("gc_kmeans", 50.0, range(2, 6))] for i in range(2) for t in ts]
    make_multirun(tmp_path / "mr", jobs, ["+experiment=ra_qagc,gc_kmeans", "seed=0,1", "scenario.seed=0,1,2,3,4,5"], curves=False)
    (claim,) = claim_rows(collect_runs(tmp_path / "mr"))
    assert claim["tasks"] == 2 and claim["wins"] == 2  # seeds 2 and 3 only
    assert "| RA-QAGC > GC-km | 1.00 |" in markdown(collect_runs(tmp_path / "mr")) and "| 2 of 2 |" in markdown(collect_runs(tmp_path / "mr"))


@pytest.mark.parametrize("tracker, shown", [(120.0, True), (102.0, False)])
def test_the_gap_closed_is_shown_only_where_the_tracker_is_well_ahead_of_static_best(tmp_path, tracker, shown):
    from rl_uav.reporting.tables import yardstick_rows

    jobs = [([f"+experiment={s}", f"seed={i}", f"scenario.seed={t}"], results_of(s, i, t, v + i))
            for s, v in [("static_best", 100.0), ("tracker", tracker), ("ra_qagc", 90.0)] for i in range(2) for t in range(2)]
    make_multirun(tmp_path / "mr", jobs, ["+experiment=static_best,tracker,ra_qagc", "seed=0,1", "scenario.seed=0,1"], curves=False)
    rows = {r["scheme"]: r for r in yardstick_rows(summary_rows(collect_runs(tmp_path / "mr")))}
    assert rows["ra_qagc"]["of_static_best"] == pytest.approx(90.5 / 100.5)
    if shown:
        assert rows["ra_qagc"]["gap_closed"] == pytest.approx((90.5 - 100.5) / (120.5 - 100.5))
    else:
        assert math.isnan(rows["ra_qagc"]["gap_closed"])


def test_a_reports_archive_brings_its_jobs_back_after_their_folders_are_gone(tmp_path, capsys):
    """A committed report keeps its runs (runs.jsonl.gz): passed as a root, it is pooled with new
    runs once the old folders are deleted; a folder is never read for an archive, so a report
    rerun into its own folder, or given the archive and the live folders, counts each job once."""
    import shutil

    from rl_uav import report

    def jobs(seeds):
        return [([f"+experiment={s}", f"seed={seed}", f"scenario.seed={t}"], results_of(s, seed, t, base + seed + 2 * t))
                for s, base in [("ra_qagc", 60.0), ("gc_kmeans", 50.0)] for seed in seeds for t in range(2)]

    def runs_of(folder, scheme="ra_qagc"):
        with open(folder / "results.csv") as f:
            return {row["runs"] for row in csv.DictReader(f) if row["scheme"] == scheme}

    make_multirun(tmp_path / "old", jobs([0, 1]), ["+experiment=ra_qagc,gc_kmeans", "seed=0,1", "scenario.seed=0,1"])
    first = tmp_path / "first"
    first.mkdir()
    assert report.main([str(first), str(tmp_path / "old")]) == 0
    archive = first / "runs.jsonl.gz"
    written = archive.read_bytes()
    assert report.main([str(first), str(tmp_path / "old")]) == 0  # into the folder that holds the archive
    assert archive.read_bytes() == written and runs_of(first) == {"4"}  # the same bytes: no timestamp, no job twice
    both = tmp_path / "both"
    both.mkdir()
    assert report.main([str(both), str(archive), str(tmp_path / "old")]) == 0 and runs_of(both) == {"4"}
    shutil.rmtree(tmp_path / "old")
    again = tmp_path / "again"
    again.mkdir()
    assert report.main([str(again), str(archive)]) == 0
    assert (again / "results.csv").read_text() == (first / "results.csv").read_text()
    assert (again / "figures" / "learning_curves.png").stat().st_size > 1000  # the curves came back with the jobs
    make_multirun(tmp_path / "new", jobs([2]), ["+experiment=ra_qagc,gc_kmeans", "seed=2", "scenario.seed=0,1"])
    pooled = tmp_path / "pooled"  # not made first: a first DIR that does not exist is only the output
    assert report.main([str(pooled), str(archive), str(tmp_path / "new")]) == 0 and runs_of(pooled) == {"6"}
    capsys.readouterr()
    assert report.main([str(archive)]) == 2  # the first argument is where the report goes
    assert "the first argument is the folder the report goes to" in capsys.readouterr().err


def test_a_report_reuses_the_picked_records_of_another_reports_archive(tmp_path, capsys):
    """``experiments/reproduce/pick_records.py`` keeps the archive's records that match every
    filter, unchanged: a report given the pick holds exactly those runs, and a filter that
    matches nothing is a one-line error, not an empty pick."""
    import gzip

    from rl_uav import report
    from tests.test_comparison import experiment_script

    pick = experiment_script("pick_records")
    jobs = [([f"+experiment={s}", f"seed={seed}", f"scenario.seed={t}", f"channel.alpha_ol={a}"], results_of(s, seed, t, 50.0 + seed + t + 10 * a))
            for s in ("ra_qagc", "gc_kmeans") for seed in (0, 1) for t in range(3) for a in (0.8, 0.9)]
    make_multirun(tmp_path / "old", jobs, ["+experiment=ra_qagc,gc_kmeans", "seed=0,1", "scenario.seed=0,1,2", "channel.alpha_ol=0.8,0.9"], curves=False)
    assert report.main([str(tmp_path / "first"), str(tmp_path / "old")]) == 0
    archive = tmp_path / "first" / "runs.jsonl.gz"
    picked = tmp_path / "picked.jsonl.gz"
    capsys.readouterr()
    assert pick.main([str(picked), str(archive), "--scenario-seeds", "0-1", "--where", "channel.alpha_ol=0.8", "--schemes", "ra_qagc"]) == 0
    assert capsys.readouterr().out.strip() == f"4 of 24 records -> {picked}"
    lines = gzip.open(picked, "rt").read().splitlines()
    assert set(lines) <= set(gzip.open(archive, "rt").read().splitlines())  # the records as the archive holds them
    assert report.main([str(tmp_path / "new"), str(picked)]) == 0
    with open(tmp_path / "new" / "results.csv") as f:
        rows = {(r["scheme"], r["setting"], r["runs"], r["tasks"]) for r in csv.DictReader(f) if r["metric"] == "time_avg.total_mbps"}
    assert rows == {("ra_qagc", "", "4", "2")}  # 2 learning seeds x scenario seeds 0 and 1, one setting
    assert pick.main([str(tmp_path / "none.jsonl.gz"), str(archive), "--where", "channel.alpha_ol=0.7"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: no record of 24 in {archive} matches the filters"] and not (tmp_path / "none.jsonl.gz").exists()
    with pytest.raises(SystemExit):
        pick.main([str(picked), str(archive), "--scenario-seeds", "3-1"])
    assert "--scenario-seeds: must be A-B or A,B,C (whole numbers), got '3-1'" in capsys.readouterr().err


def test_a_deep_run_whose_best_batch_never_beats_its_first_by_a_fifth_is_collapsed(tmp_path):
    """``rl_uav.reporting.health`` from a report's archive: per scheme the runs, the collapsed
    ones and the smallest best/first ratio; a behaviour-policy rescore (the same training) and
    a tabular run are left out."""
    import gzip

    from rl_uav.reporting.health import archive_runs, health_rows, health_table

    def record(scheme, algo, curve, policy="greedy", total=50.0):
        results = dict(results_of(scheme, 0, 0, total), algo=algo, eval_policy=policy)
        return {"status": "ok", "results": results, "curve": [[20 * (i + 1), v] for i, v in enumerate(curve)]}

    archive = tmp_path / "runs.jsonl.gz"
    records = [record("vdn", "vdn", [10.0, 11.0, 11.5]), record("vdn", "vdn", [10.0, 30.0, 25.0], total=70.0),
               record("vdn", "vdn", [10.0, 5.0, 5.0], policy="behaviour"), record("ra_qagc", "iql", [10.0, 10.0])]
    with gzip.open(archive, "wt") as f:
        f.writelines(json.dumps(r) + "\n" for r in records)
    rows = health_rows(archive_runs(archive))
    assert [(r["scheme"], r["runs"], r["collapsed"], round(r["smallest"], 3)) for r in rows] == [("vdn", 2, 1, 1.15)]
    assert "| `x` | vdn | 2 | 1 | 1.15 |" in health_table({"`x`": rows})
