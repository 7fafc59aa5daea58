"""Named schemes, multiruns under the parallel and cluster launchers, resumable reruns."""

import json
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_module

from rl_uav.reporting.tables import SCHEMES

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf" / "experiment"
# tiny budgets: these tests check the plumbing, not the numbers
TINY = ["scenario.num_users=20", "scenario.horizon=5", "graph.n0=200", "graph.n_cand=20", "graph.m=12", "graph.i_max=100",
        "graph.chains=2", "eval.fading_draws=2", "train.num_envs=4", "train.episodes=8", "train.progress=false", "logger.figures=false"]


@pytest.mark.parametrize("scheme", sorted(SCHEMES))
def test_each_scheme_config_sets_its_algo_graph_and_name(scheme):
    from rl_uav.experiment.configs import register

    register()
    _, algo, graph = SCHEMES[scheme]
    with initialize_config_module(config_module="rl_uav.conf", version_base="1.3"):
        cfg = compose("train", overrides=[f"+experiment={scheme}"])
    assert cfg.scheme == scheme and cfg.algo.name == algo and cfg.graph.name == graph
    if scheme in ("igcvis", "jutap", "iql_grid"):
        assert cfg.graph.grid_spacing_m == 100.0  # the deep learners' 100 m grid, for the ablation too
    assert {p.stem for p in CONF.glob("*.yaml")} == set(SCHEMES)


def multirun(run, tmp_path, launcher, name):
    sweep = tmp_path / name
    r = run("rl_uav.train", "-m", f"hydra/launcher={launcher}", "+experiment=random,gc_kmeans", "seed=0,1", *TINY,
            "train.resume=auto", f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    return sweep


@pytest.mark.parametrize("launcher", ["local", "slurm_local"])
def test_two_schemes_by_two_seeds_under_a_launcher_end_with_a_report(tmp_path, run, launcher):
    sweep = multirun(run, tmp_path, launcher, launcher)
    done = sorted(sweep.rglob("results.json"))
    assert len(done) == 4
    assert {json.loads(p.read_text())["scheme"] for p in done} == {"random", "gc_kmeans"}
    r = run("rl_uav.report", str(sweep), cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    md = (sweep / "results.md").read_text()
    assert "| GC-km | 2 |" in md and "| Random | 2 |" in md and "0 not used" in md


def test_a_rerun_with_resume_auto_skips_finished_jobs(tmp_path, run):
    sweep = multirun(run, tmp_path, "basic", "basic")
    first = {p: p.read_bytes() for p in sweep.rglob("results.json")}
    stamp = {p: p.stat().st_mtime_ns for p in first}
    victim = next(p for p in first if "gc_kmeans" in str(p) and "seed=1" in str(p))
    victim.unlink()  # as if that job had been killed before it finished
    again = multirun(run, tmp_path, "basic", "basic")
    assert again == sweep
    for p, content in first.items():
        assert p.read_bytes() == content  # the rerun job ends with the same results (resumed from its checkpoint)
        if p != victim:
            assert p.stat().st_mtime_ns == stamp[p]  # finished jobs were skipped, not rewritten
    skipped = next(d for d in sweep.iterdir() if "random" in d.name and "seed=0" in d.name)
    assert "already finished" in (skipped / "train.log").read_text()


@pytest.mark.parametrize("preset, interference, size", [("scale", "co_channel", (10, 1000, 3000.0, 500)), ("scale_inter_cell", "inter_cell", (10, 1000, 3000.0, 500)),
                                                       ("scale20", "co_channel", (20, 2000, 4000.0, 1000)), ("scale20_inter_cell", "inter_cell", (20, 2000, 4000.0, 1000))])
def test_scale_presets_compose_beyond_the_paper(preset, interference, size):
    from rl_uav.experiment.cli import typed
    from rl_uav.experiment.configs import register

    register()
    with initialize_config_module(config_module="rl_uav.conf", version_base="1.3"):
        cfg = compose("train", overrides=[f"+preset={preset}", "+experiment=ra_qagc"])
    sc = typed(cfg.scenario, "scenario")
    assert (sc.num_uavs, sc.num_users, sc.area_m, cfg.graph.m) == size
    assert cfg.channel.interference == interference and not cfg.graph.compute_optimum
    typed(cfg.graph, "graph", num_uavs=sc.num_uavs)  # a valid graph config for 10 UAVs


def experiment_script(name: str):
    """``experiments/<purpose>/<name>.py`` loaded as a module (the scripts are not a package)."""
    import importlib.util

    (path,) = (ROOT / "experiments").glob(f"*/{name}.py")  # reproduce/, bench/ or studies/
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def paper_comparison_parts(seeds: int, scenario_seeds: int, **counts):
    """``experiments/reproduce/paper_comparison.py`` loaded as a module, and its parts for these seed counts
    (``seeds`` and ``scenario_seeds`` for every part unless ``counts`` names one)."""
    import argparse

    pc = experiment_script("paper_comparison")
    keys = ["seeds", "scenario_seeds", "robust_seeds", "robust_scenario_seeds", "robust_deep_seeds", "deep_seeds", "deep_scenario_seeds",
            "ablation_seeds", "mobility_seeds", "yardstick_seeds", "scale_seeds", "scale_deep_seeds", "scale_scenario_seeds"]
    values = {k: scenario_seeds if "scenario" in k else seeds for k in keys}
    values.update(counts)
    args = argparse.Namespace(deep_schemes=values.pop("deep_schemes", "igcvis"), scale_budget=values.pop("scale_budget", None),
                              scale_interference=values.pop("scale_interference", "both"), **values)
    return pc, args


def test_paper_comparison_runs_the_deep_schemes_under_the_channel_settings_only_and_checks_its_counts():
    pc, args = paper_comparison_parts(5, 10, robust_seeds=2, robust_scenario_seeds=3, robust_deep_seeds=1, deep_scenario_seeds=3, ablation_seeds=3,
                                      mobility_seeds=3, yardstick_seeds=1, deep_schemes="igcvis,vdn", scale_seeds=3, scale_deep_seeds=1,
                                      scale_scenario_seeds=3)
    deep = {name: ov for name, ov in pc.parts(args).items() if name.startswith("robust_deep_")}
    mobile = {name: ov for name, ov in pc.parts(args).items() if name.startswith("mobility_")}
    assert sorted(mobile) == ["mobility_deep", "mobility_static", "mobility_tabular", "mobility_yardsticks"]
    assert mobile["mobility_yardsticks"][:2] == ["+experiment=static_best,static_best_hold,tracker,oracle", "scenario=paper_mobile,migration,walk,vehicle"]
    assert "++algo.state=waypoint_time" in mobile["mobility_tabular"]  # the slot in the state, as moving users need
    assert sorted(deep) == ["robust_deep_alpha_0.8", "robust_deep_alpha_1.0", "robust_deep_co_channel"]
    # --deep-schemes: the deep part and the deep robustness and mobility parts
    assert deep["robust_deep_co_channel"] == ["+experiment=igcvis,vdn", "channel.interference=co_channel", "seed=0", "scenario.seed=0,1,2"]
    assert pc.parts(args)["deep"][0] == "+experiment=igcvis,vdn" and mobile["mobility_deep"][0] == "+experiment=igcvis,vdn"
    # the generalist is scored zero-shot on the deep part's scenarios
    assert pc.parts(args)["generalist"] == ["+experiment=igcvis_generalist", "seed=0,1,2,3,4", "eval.scenario_seeds=[0,1,2]"]
    # and with the coverage feature, both sides of that comparison on the same network
    assert pc.parts(args)["generalist_coverage"] == ["+experiment=igcvis_generalist_coverage", "seed=0,1,2,3,4", "eval.scenario_seeds=[0,1,2]"]
    assert pc.parts(args)["deep_coverage"] == ["+experiment=igcvis_coverage", "seed=0,1,2,3,4", "scenario.seed=0,1,2"]
    assert pc.parts(args)["generalist_teacher"] == ["+experiment=igcvis_generalist_teacher", "seed=0,1,2,3,4", "eval.scenario_seeds=[0,1,2]"]
    with pytest.raises(SystemExit) as e:
        pc.main(["--out", "unused", "--robust-deep-seeds", "0"])
    assert e.value.code == 2
    table = pc.parts(args)
    assert table["yardsticks"] == ["+experiment=static_best,static_best_hold,tracker", "seed=0", "scenario.seed=0,1,2,3,4,5,6,7,8,9"]
    assert table["robust_alpha_0.8"][-1] == "scenario.seed=0,1,2"  # the robustness parts' own scenario count
    # the yardsticks under each channel setting, on the robustness parts' scenarios
    assert sorted(n for n in table if n.startswith("robust_yardsticks_")) == ["robust_yardsticks_alpha_0.8", "robust_yardsticks_alpha_1.0",
                                                                             "robust_yardsticks_co_channel"]
    assert table["robust_yardsticks_alpha_1.0"] == ["+experiment=static_best,static_best_hold,tracker", "channel.alpha_ol=1.0", "seed=0", "scenario.seed=0,1,2"]
    # at scale: N = 10 at the full budget, N = 20 at 1000 episodes with every learner's schedule shortened to match
    assert table["scale_iql"] == ["+experiment=ra_qagc,gc_kmeans", "+preset=scale,scale_inter_cell", "scenario.seed=0,1,2", "seed=0,1,2"]
    assert table["scale20_gnn_ac"][-3:] == ["train.episodes=1000", "++algo.anneal_episodes=1000", "seed=0"]
    assert table["scale20_vdn"][-3:] == ["train.episodes=1000", "++algo.eps_decay_episodes=1000", "seed=0"]
    # N = 10 on a budget of its own: every learner and its schedule, one interference setting
    _, args = paper_comparison_parts(1, 3, scale_budget=800, scale_interference="co_channel")
    budget = pc.parts(args)
    assert budget["scale_vdn"] == ["+experiment=vdn,vdn_id", "+preset=scale", "scenario.seed=0,1,2", "train.episodes=800", "++algo.eps_decay_episodes=800", "seed=0"]
    assert budget["scale_iql"][-2:] == ["++algo.eps_decay_episodes=800", "seed=0"] and budget["scale_gnn_ac"][-2] == "++algo.anneal_episodes=800"
    assert budget["scale20_vdn"][1] == "+preset=scale20" and budget["scale20_vdn"][3] == "train.episodes=1000"  # N = 20 keeps its 1000
    assert "static_best" in table["scale20_static"][0] and table["scale20_tracker"][:2] == ["+experiment=tracker", "++algo.horizon=1"]


@pytest.mark.parametrize("part", ["mobility_tabular", "scale20_iql"])
def test_a_part_that_sets_algo_keys_over_several_schemes_runs(part, tmp_path, run):
    """A multirun over several +experiment values composes a config without them first: its
    algo settings must survive that (a plain algo.<key> override fails there)."""
    pc, args = paper_comparison_parts(1, 1)
    overrides = pc.parts(args)[part]
    schemes = overrides[0].split("=", 1)[1].split(",")[:2]  # two schemes keep it a sweep over +experiment
    rest = [o.split(",")[0] for o in overrides[1:]]  # the first value of every other sweep
    tiny = ["scenario.num_uavs=3", "scenario.num_users=30", "scenario.area_m=1000", "scenario.horizon=5", "graph.n0=300", "graph.n_cand=30", "graph.m=20",
            "graph.i_max=50", "graph.chains=2", "graph.cache_dir=null", "eval.fading_draws=1", "eval.starts=1", "train.episodes=4",
            "train.num_envs=4", "logger.figures=false", "train.progress=false"]
    r = run("rl_uav.train", "-m", f"+experiment={','.join(schemes)}", *rest, *tiny, f"hydra.sweep.dir={tmp_path}",
            "hydra.sweep.subdir=${hydra.job.num}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    key, value = next(o.lstrip("+").split("=") for o in rest if o.startswith("++algo."))
    for job in ("0", "1"):
        cfg = yaml.safe_load((tmp_path / job / ".hydra" / "config.yaml").read_text())
        assert str(cfg["algo"][key.split(".", 1)[1]]) == value  # the setting reached every scheme's job


def test_the_tuning_sweep_keeps_the_default_on_a_tie_and_chooses_on_the_runs_it_is_given(tmp_path):
    td = experiment_script("tune_deep")

    def finish(cell, totals, runs):
        for (s, l), total in zip(runs, totals):
            d = td.job_dir(tmp_path, cell, s, l)
            d.mkdir(parents=True)
            (d / "results.json").write_text(json.dumps({"time_avg": {"total_mbps": total}, "train_seconds": 1.0}))

    def chosen(runs):
        rows = [line.split(" | ") for line in td.table(tmp_path, ["vdn"], runs).splitlines()[2:]]
        return [r[1] for r in rows if r[-1].strip(" |") == "yes"]

    # 3 runs each: vdn_id leads by 1.4 % (past the 1 % margin)
    finish("vdn", [70.0, 71.1, 72.0], td.RUNS)
    finish("vdn_id", [71.0, 72.1, 73.0], td.RUNS)
    assert chosen(td.RUNS) == ["vdn_id"]
    # the grid chooses only among cells with all 9 runs: none yet, so no choice
    assert chosen(td.GRID) == []
    rest = [r for r in td.GRID if r not in td.RUNS]
    finish("vdn", [70.0, 71.0, 72.0, 70.5, 71.5, 72.5], rest)
    finish("vdn_id", [70.2, 71.2, 72.2, 70.6, 71.6, 72.1], rest)  # now within 1 % of the default
    assert chosen(td.GRID) == ["vdn"]
    assert len(td.GRID) == 9 and set(td.RUNS) <= set(td.GRID)


def test_the_generalist_table_compares_the_chosen_metric_with_per_layout_runs_and_planners(tmp_path, capsys):
    gen = experiment_script("generalist")

    def scored(total, utility):
        return {"time_avg": {"total_mbps": total, "utility": utility, "priority_mbps": (utility - total) / 3}}

    def run(folder, results, overrides=()):
        folder.mkdir(parents=True)
        (folder / "results.json").write_text(json.dumps(results))
        (folder / ".hydra").mkdir()
        (folder / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(list(overrides)))

    # one generalist scored zero-shot on layouts 0 and 1; per-layout runs on both and on layout 7 (not scored)
    run(tmp_path / "gen" / "a", {"zero_shot": {"0": scored(60.0, 100.0), "1": scored(40.0, 80.0)}})
    for i, (s, total, utility) in enumerate([(0, 80.0, 200.0), (1, 50.0, 100.0), (7, 10.0, 10.0)]):
        run(tmp_path / "per" / str(i), {"scheme": "igcvis", "scenario_seed": s, **scored(total, utility)})
    run(tmp_path / "per" / "other", {"scheme": "vdn", "scenario_seed": 0, **scored(1.0, 1.0)})  # another scheme: ignored
    for s, utility in ((0, 125.0), (1, 100.0)):
        run(tmp_path / "plan" / str(s), {"scheme": "tracker", "scenario_seed": s, **scored(1.0, utility)},
            ["+experiment=tracker", "algo.horizon=1", "seed=0"])
    assert gen.main([str(tmp_path / "gen"), str(tmp_path / "per"), "--metric", "time_avg.utility", "--yardsticks", str(tmp_path / "plan")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "time_avg.utility, IQM over runs"
    assert "| tracker algo.horizon=1 | generalist / tracker algo.horizon=1 |" in lines[1]
    assert lines[3] == "| 0 | 200.0 (1) | 100.0 (1) | 0.50 | 125.0 | 0.80 |"
    assert lines[4] == "| 1 | 100.0 (1) | 80.0 (1) | 0.80 | 100.0 | 0.80 |"
    assert lines[5] == "| all 2 with both | 150.0 (2) | 90.0 (2) | 0.60 | 112.5 | 0.80 |"
    gen.main([str(tmp_path / "gen"), str(tmp_path / "per")])  # the default metric: the time-averaged total
    assert capsys.readouterr().out.splitlines()[5] == "| all 2 with both | 65.0 (2) | 50.0 (2) | 0.77 |"
