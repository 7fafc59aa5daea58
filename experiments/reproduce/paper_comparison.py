"""The paper's comparison end to end: every scheme over seeds, the robustness sweeps, the report.

    python experiments/reproduce/paper_comparison.py --out runs/paper10 --launcher batched
    python experiments/reproduce/paper_comparison.py --out /tmp/smoke --smoke           # minutes: tiny budgets
    python experiments/reproduce/paper_comparison.py --out D --parts main deep --launcher submitit_slurm

Each part is one Hydra multirun (``python -m rl_uav.train -m ...``) into ``OUT/<part>``
with ``train.resume=auto``: rerunning the same command skips finished jobs and resumes
interrupted ones from their checkpoints, so a comparison too long for one sitting is
done in several. Then ``python -m rl_uav.report OUT/<part> ...`` pools every part
into ``OUT/results.md``, ``results.csv`` and ``figures/``.

Parts (the schemes are ``conf/experiment/<scheme>.yaml``):

- ``main``: the cheap schemes (static and tabular) over ``--seeds`` learning seeds and
  ``--scenario-seeds`` scenarios;
- ``yardsticks``: the schemes that need no learning (``static_best``: the best single
  deployment, flown to from the fixed starts as the learners start; ``static_best_hold``:
  held from slot 0 as the static schemes are; ``tracker``: a planner that knows the users)
  over ``--scenario-seeds``, ``--yardstick-seeds`` evaluation seeds each (they learn nothing);
- ``deep``: the deep-RL schemes (minutes per run) over ``--deep-seeds`` x ``--deep-scenario-seeds``;
- ``generalist``: ``igcvis`` trained on a fresh user layout every episode
  (``scenario.resample=episode``) and scored zero-shot on the deep part's scenarios;
- ``deep_coverage``, ``generalist_coverage``: per-layout ``igcvis_coverage`` and the generalist
  with the same coverage link feature, for that comparison on one network
  (``experiments/studies/generalist.py GEN PER --scheme igcvis_coverage``);
- ``generalist_teacher``: that generalist kickstarted from the ``static_best`` planner's moves in
  training (``algo.teacher=static_best``), against the same per-layout runs;
- ``deep_ra_qagc``: the ablation ``igcvis_ra_qagc`` (the GNN on the RA-QAGC graph, whose
  55-wide neighbour table makes it the slowest scheme) over ``--ablation-seeds`` on scenario 0;
- ``robust_<name>``: the paper's pairwise conclusions under the choices it leaves open
  (each part changes one setting from its default; the default is the ``main`` part);
- ``robust_deep_<name>``: the deep schemes under the channel settings of ``robust_<name>``
  over ``--robust-deep-seeds`` x ``--scenario-seeds``;
- ``robust_yardsticks_<name>``: static_best, its hold from slot 0 and the tracker under the same
  channel settings, over ``--robust-scenario-seeds`` (``--yardstick-seeds`` evaluation seeds), so
  every learner there stands beside the yardsticks as in the ``main`` part;
- ``mobility_<kind>``: moving users, on every mobility preset (``MOBILE``: the paper's Fig. 6
  cycle, migrating crowds, walkers, vehicles) over ``--mobility-seeds`` x ``--scenario-seeds``:
  ``mobility_yardsticks`` (static_best, its hold from slot 0, the tracker, the oracle),
  ``mobility_static`` (the static schemes), ``mobility_tabular`` (the IQL schemes with the
  slot in the state) and ``mobility_deep`` (over ``--robust-deep-seeds``);
- ``scale_<kind>``, ``scale20_<kind>``: the fleet at N = 10 and N = 20 (``+preset=scale`` and
  ``scale20``, each under co_channel and inter_cell) over ``--scale-scenario-seeds``:
  ``_static`` (random, K-means, the annealed deployment, static_best and its hold), ``_tracker``
  (the tracker one slot ahead), ``_iql``
  (RA-QAGC and GC-K-means over ``--scale-seeds``), ``_vdn`` and ``_gnn_ac`` (each with and without
  agent ids, over ``--scale-deep-seeds``); ``experiments/reproduce/scale_table.py`` tabulates them. ``--scale-budget E``
  gives every learner of the N = 10 parts E episodes (and its exploration schedule E), as the
  N = 20 parts give 1000: the same budget for the deep learners and IQL where 5000 episodes of
  the deep ones do not fit; ``--scale-interference`` runs one setting of the two.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

CHEAP = ["ra_qagc", "gc_kmeans", "kmeans", "gc_snrp", "random", "optimal", "static_ra_qagc", "iql_grid"]
DEEP = ["igcvis", "jutap", "vdn"]
CLAIMED = ["ra_qagc", "gc_kmeans", "kmeans", "gc_snrp", "random"]  # the schemes of the paper's ordering
# one setting changed from its default per part; the defaults (inter_cell, 0.9, nominate, 32) are the main part
ROBUST = {
    "robust_co_channel": ["channel.interference=co_channel"],
    "robust_alpha_0.8": ["channel.alpha_ol=0.8"],
    "robust_alpha_1.0": ["channel.alpha_ol=1.0"],
    "robust_prescreen_global": ["graph.prescreen=global"],
    "robust_chains_1": ["graph.chains=1"],
}
# the deep schemes under the channel settings: their grid graph reads neither graph.prescreen
# nor graph.chains, so under those two settings their runs are the default ones (the report
# borrows them, and says so)
ROBUST_DEEP = {name.replace("robust_", "robust_deep_"): setting for name, setting in ROBUST.items()
               if setting[0].startswith("channel.")}
# the yardsticks under the same channel settings: every learner there is judged beside them too
ROBUST_YARDSTICKS = {name.replace("robust_deep_", "robust_yardsticks_"): setting for name, setting in ROBUST_DEEP.items()}
MOBILE = ["paper_mobile", "migration", "walk", "vehicle"]  # conf/scenario/<preset>.yaml
YARDSTICKS = ["static_best", "static_best_hold", "tracker", "oracle"]
STATIC_USER_YARDSTICKS = YARDSTICKS[:3]  # the oracle (the best deployment of every slot) is run with moving users only
TABULAR = ["ra_qagc", "gc_kmeans", "gc_snrp", "iql_grid"]
STATIC = ["kmeans", "random", "static_ra_qagc"]
# the fleet at scale (conf/preset/): N = 10 (K = 1000) and N = 20 (K = 2000), each under co_channel
# and inter_cell. N = 20 trains 1000 episodes (every learner's exploration schedule shortened to
# match): 5000 would cost every learner about five times its N = 10 run (docs/findings/scale.md)
SCALE = {"scale": {"co_channel": "scale", "inter_cell": "scale_inter_cell"},
         "scale20": {"co_channel": "scale20", "inter_cell": "scale20_inter_cell"}}
SCALE_BUDGET = {"scale": [], "scale20": ["train.episodes=1000"]}
# "++algo.": a multirun over several +experiment values first composes its config without the
# swept values, where no algo exists yet; a plain algo.<key> override fails there, ++ sets it
SCHEDULE_KEY = {"iql": "eps_decay_episodes", "vdn": "eps_decay_episodes", "gnn_ac": "anneal_episodes"}  # each learner's schedule length


def schedule_for(episodes: int) -> dict[str, list[str]]:
    """Every learner's exploration or learning-rate schedule set to a budget of ``episodes``."""
    return {algo: [f"++algo.{key}={episodes}"] for algo, key in SCHEDULE_KEY.items()}


SCALE_SCHEDULE = {"scale": {}, "scale20": schedule_for(1000)}
SCALE_STATIC = ["random", "kmeans", "static_ra_qagc", "static_best", "static_best_hold"]
# the tracker one slot ahead: its default 10-slot plan scores B x 10 x M deployments per UAV and
# round (about 2 s per UAV at N = 10, hours per run); one slot ahead it scores each UAV's D moves
SCALE_TRACKER = ["+experiment=tracker", "++algo.horizon=1"]
# the shared-network learners with and without agent ids (at scale their greedy UAVs stack up without)
SCALE_LEARNERS = {"iql": ["ra_qagc", "gc_kmeans"], "vdn": ["vdn", "vdn_id"], "gnn_ac": ["igcvis", "igcvis_id"]}
SCALE_REFUSED = ["jutap"]  # the joint DQN: D^N actions (experiments/reproduce/scale_table.py prints its one-line refusal)
SMOKE = ["train.episodes=40", "train.num_envs=20", "graph.i_max=200", "eval.fading_draws=8", "logger.figures=false"]


def count(text: str) -> int:
    """argparse type: a whole number >= 1 (a seed count, a job count)."""
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}")
    return int(text)


def seeds(n: int, first: int = 0) -> str:
    return ",".join(str(first + i) for i in range(n))


def parts(args) -> dict[str, list[str]]:
    """part name -> the overrides of its multirun."""
    main_seeds = [f"seed={seeds(args.seeds)}", f"scenario.seed={seeds(args.scenario_seeds)}"]
    robust_seeds = [f"seed={seeds(args.robust_seeds)}", f"scenario.seed={seeds(args.robust_scenario_seeds)}"]
    out = {
        "main": [f"+experiment={','.join(CHEAP)}", *main_seeds],
        "yardsticks": [f"+experiment={','.join(STATIC_USER_YARDSTICKS)}", f"seed={seeds(args.yardstick_seeds)}", f"scenario.seed={seeds(args.scenario_seeds)}"],
        "deep": [f"+experiment={args.deep_schemes}", f"seed={seeds(args.deep_seeds)}", f"scenario.seed={seeds(args.deep_scenario_seeds)}"],
        "deep_ra_qagc": ["+experiment=igcvis_ra_qagc", f"seed={seeds(args.ablation_seeds)}", "scenario.seed=0"],
        # one policy for any layout: trained on a fresh layout every episode, scored zero-shot on the
        # deep part's scenarios (experiments/studies/generalist.py compares it with per-layout training)
        "generalist": ["+experiment=igcvis_generalist", f"seed={seeds(args.deep_seeds)}", f"eval.scenario_seeds=[{seeds(args.deep_scenario_seeds)}]"],
        # the same two with the coverage link feature (which users the other UAVs serve), each
        # against the other: per-layout igcvis on the deep part's scenarios, and the generalist
        "deep_coverage": ["+experiment=igcvis_coverage", f"seed={seeds(args.deep_seeds)}", f"scenario.seed={seeds(args.deep_scenario_seeds)}"],
        "generalist_coverage": ["+experiment=igcvis_generalist_coverage", f"seed={seeds(args.deep_seeds)}", f"eval.scenario_seeds=[{seeds(args.deep_scenario_seeds)}]"],
        # that generalist kickstarted from the static_best planner (its moves as labels in training)
        "generalist_teacher": ["+experiment=igcvis_generalist_teacher", f"seed={seeds(args.deep_seeds)}", f"eval.scenario_seeds=[{seeds(args.deep_scenario_seeds)}]"],
    }
    mobile = [f"scenario={','.join(MOBILE)}", f"scenario.seed={seeds(args.scenario_seeds)}"]
    out["mobility_yardsticks"] = [f"+experiment={','.join(YARDSTICKS)}", *mobile, f"seed={seeds(args.mobility_seeds)}"]
    out["mobility_static"] = [f"+experiment={','.join(STATIC)}", *mobile, f"seed={seeds(args.mobility_seeds)}"]
    # the slot in the state: with moving users the best move depends on the time
    out["mobility_tabular"] = [f"+experiment={','.join(TABULAR)}", "++algo.state=waypoint_time", *mobile, f"seed={seeds(args.mobility_seeds)}"]
    out["mobility_deep"] = [f"+experiment={args.deep_schemes}", *mobile, f"seed={seeds(args.robust_deep_seeds)}"]
    budget = dict(SCALE_BUDGET)
    schedule = dict(SCALE_SCHEDULE)
    if args.scale_budget is not None:  # N = 10 on a budget of its own, every learner's schedule with it
        budget["scale"] = [f"train.episodes={args.scale_budget}"]
        schedule["scale"] = schedule_for(args.scale_budget)
    for size, by_interference in SCALE.items():
        chosen = by_interference.values() if args.scale_interference == "both" else [by_interference[args.scale_interference]]
        presets = [f"+preset={','.join(chosen)}"]
        scale_seeds = [f"scenario.seed={seeds(args.scale_scenario_seeds)}"]
        out[f"{size}_static"] = [f"+experiment={','.join(SCALE_STATIC)}", *presets, *scale_seeds, f"seed={seeds(args.yardstick_seeds)}"]
        out[f"{size}_tracker"] = [*SCALE_TRACKER, *presets, *scale_seeds, f"seed={seeds(args.yardstick_seeds)}"]
        for algo, schemes in SCALE_LEARNERS.items():
            out[f"{size}_{algo}"] = [f"+experiment={','.join(schemes)}", *presets, *scale_seeds, *budget[size],
                                     *schedule[size].get(algo, []), f"seed={seeds(args.scale_seeds if algo == 'iql' else args.scale_deep_seeds)}"]
    for name, setting in ROBUST.items():
        out[name] = [f"+experiment={','.join(CLAIMED)}", *setting, *robust_seeds]
    for name, setting in ROBUST_DEEP.items():
        out[name] = [f"+experiment={args.deep_schemes}", *setting, f"seed={seeds(args.robust_deep_seeds)}", f"scenario.seed={seeds(args.robust_scenario_seeds)}"]
    for name, setting in ROBUST_YARDSTICKS.items():
        out[name] = [f"+experiment={','.join(STATIC_USER_YARDSTICKS)}", *setting, f"seed={seeds(args.yardstick_seeds)}", f"scenario.seed={seeds(args.robust_scenario_seeds)}"]
    return out


def launcher_overrides(args) -> list[str]:
    if args.launcher == "basic":
        return []
    extra = [f"hydra.launcher.n_jobs={args.jobs}"] if args.launcher == "joblib" else []
    if args.launcher == "submitit_local":
        extra = ["hydra.launcher.tasks_per_node=1", f"hydra.launcher.timeout_min={args.timeout_min}"]
    return [f"hydra/launcher={args.launcher}", *extra]


def run_part(name: str, overrides: list[str], args) -> int:
    cmd = [sys.executable, "-m", "rl_uav.train", "-m", *overrides, *(SMOKE if args.smoke else []), *args.extra,
           "train.resume=auto", "train.progress=false", f"hydra.sweep.dir={args.out / name}", *launcher_overrides(args)]
    print(f"[{name}] {' '.join(cmd[1:])}", flush=True)
    env = dict(os.environ)
    if args.launcher in ("batched", "joblib", "submitit_local"):
        env.setdefault("OMP_NUM_THREADS", "1")  # one thread per job: jobs, not threads, fill the cores
    t0 = time.perf_counter()
    rc = subprocess.call(cmd, env=env)
    print(f"[{name}] exit {rc} after {time.perf_counter() - t0:.0f} s", flush=True)
    return rc


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", type=Path, required=True, help="one folder per part goes here; the report too")
    p.add_argument("--parts", nargs="*", default=None, help="default: all of " + ", ".join(
        ["main", "yardsticks", "deep", "generalist", "deep_coverage", "generalist_coverage", "deep_ra_qagc", *ROBUST, *ROBUST_DEEP, *ROBUST_YARDSTICKS, "mobility_yardsticks", "mobility_static", "mobility_tabular", "mobility_deep",
         *(f"{size}_{kind}" for size in SCALE for kind in ["static", "tracker", *SCALE_LEARNERS])]))
    # the defaults follow the power table (experiments/studies/power_table.py; docs/findings/paper_comparison.md): with the measured
    # run-to-run and scheme-by-scenario spreads of the paper's learners, 20 scenario seeds x 5
    # learning seeds find a 10 % difference in 85 % of simulated comparisons (10 x 3: 32 %)
    p.add_argument("--seeds", type=count, default=5, help="learning seeds of the main part")
    p.add_argument("--scenario-seeds", type=count, default=20, help="scenario seeds of the main, yardsticks and mobility parts")
    p.add_argument("--robust-seeds", type=count, default=2, help="learning seeds of each robustness part")
    p.add_argument("--robust-scenario-seeds", type=count, default=5, help="scenario seeds of each robustness part")
    p.add_argument("--robust-deep-seeds", type=count, default=1, help="learning seeds of each robust_deep part")
    p.add_argument("--mobility-seeds", type=count, default=3, help="learning seeds of each mobility part but the deep one")
    p.add_argument("--yardstick-seeds", type=count, default=1, help="evaluation seeds of each yardstick (a planner learns nothing)")
    p.add_argument("--deep-seeds", type=count, default=5)
    p.add_argument("--deep-scenario-seeds", type=count, default=3)
    p.add_argument("--scale-seeds", type=count, default=3, help="learning seeds of the tabular learners at scale")
    p.add_argument("--scale-deep-seeds", type=count, default=1, help="learning seeds of the deep learners at scale")
    p.add_argument("--scale-scenario-seeds", type=count, default=3, help="scenario seeds at scale")
    p.add_argument("--scale-budget", type=count, default=None, help="episodes of every learner at N = 10 (default: the learners' own, 5000)")
    p.add_argument("--scale-interference", choices=["both", "co_channel", "inter_cell"], default="both", help="the scale parts' interference settings")
    p.add_argument("--deep-schemes", default=",".join(DEEP), help="comma-separated: the schemes of the deep, robust_deep and mobility_deep parts")
    p.add_argument("--ablation-seeds", type=count, default=3, help="learning seeds of deep_ra_qagc")
    p.add_argument("--launcher", default="joblib", choices=["basic", "batched", "joblib", "submitit_local", "submitit_slurm", "ray"])
    p.add_argument("--jobs", type=count, default=max(1, os.cpu_count() or 1), help="joblib: parallel jobs")
    p.add_argument("--timeout-min", type=count, default=60, help="submitit_local: per-job limit")
    p.add_argument("--smoke", action="store_true", help="tiny budgets: checks the pipeline in minutes, numbers mean nothing")
    p.add_argument("--no-report", action="store_true")
    p.add_argument("extra", nargs="*", help="more overrides for every job, e.g. channel.fading=none")
    args = p.parse_args(argv)
    table = parts(args)
    chosen = args.parts or list(table)
    unknown = [c for c in chosen if c not in table]
    if unknown:
        p.error(f"--parts: unknown {', '.join(unknown)}; choose from {', '.join(table)}")
    failed = [name for name in chosen if run_part(name, table[name], args) != 0]
    if not args.no_report:
        dirs = [str(args.out / name) for name in table if (args.out / name).is_dir()]
        report_dir = args.out / "report"
        report_dir.mkdir(parents=True, exist_ok=True)
        # the report writes into its first dir: a folder of its own, with every part after it
        subprocess.call([sys.executable, "-m", "rl_uav.report", str(report_dir), *dirs])
    if failed:
        print(f"parts with failed jobs: {', '.join(failed)} (rerun the same command to retry them)", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
