"""Held-out tuning of the deep learners: scenario seeds the report never shows.

    python experiments/studies/tune_deep.py --out /tmp/tune [--jobs 2] [--schemes igcvis,jutap,vdn]
    python experiments/studies/tune_deep.py --out /tmp/tune --cells jutap_n3,vdn_n3     # only these cells
    python experiments/studies/tune_deep.py --out /tmp/tune --table-only     # the table of what has finished
    python experiments/studies/tune_deep.py --out /tmp/tune --cells vdn,vdn_id --grid   # 9 runs per cell, to settle a near tie

Every cell (a scheme and one setting of its hyperparameters, ``CELLS``) is trained on
the held-out scenario seeds 100, 101, 102, each with its own learning seed (0, 1, 2):
three users layouts and three learning seeds per cell, none of them in the comparison
(scenario seeds 0-19). Beside them, the references RA-QAGC (IQL) and ``static_best`` on the
same scenarios. Each job is ``python -m rl_uav.train +experiment=<scheme> <setting>`` into
``OUT/<cell>/scenario<S>_seed<L>`` (a finished job is skipped on a rerun), ``--jobs`` at a
time with one thread each. The table: per cell the interquartile mean (whole-run trim, as
the report) of the time-averaged total throughput over its runs, its worst run, and its
mean training time; the chosen cell is the best IQM of each scheme among its cells with
every run finished, unless it beats the default (the scheme's first cell) by no more than
``MARGIN`` (1 %): a tie keeps the default. ``--grid`` trains every held-out scenario with
every learning seed (3 x 3 = 9 runs per cell, the 3 runs above among them) and chooses on
those; it is for cells whose 3-run IQMs are too close to tell apart.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from rl_uav.reporting import stats

# scheme -> {cell name: overrides}; the first cell of each scheme is its default
# (the defaults are the cells this sweep chose: igcvis with 2 epochs, vdn with lr 1e-3)
CELLS = {
    "igcvis": {"igcvis": [], "igcvis_epochs4": ["algo.epochs=4"], "igcvis_epochs4_ent0.003": ["algo.epochs=4", "algo.entropy_coef=0.003"],
               "igcvis_id": ["algo.agent_id=true"],  # the actor reads a one-hot of the UAV's index
               "igcvis_coverage": ["algo.coverage=true"]},  # links carry the gain above the best other UAV's
    "jutap": {"jutap": [], "jutap_h128": ["algo.hidden=128"], "jutap_n3": ["algo.n_step=3"],
              "jutap_rr3.2": ["algo.batch_size=256"]},  # half the replay ratio: 256 x 1 / (20 x 4) = 3.2 samples per transition
    "vdn": {"vdn": [], "vdn_lr5e-4": ["algo.lr=5e-4"], "vdn_n3": ["algo.n_step=3"], "vdn_id": ["algo.agent_id=true"]},
    "qmix": {"qmix": []},
    "ra_qagc": {"ra_qagc": []},
    "static_best": {"static_best": []},
}
RUNS = [(100, 0), (101, 1), (102, 2)]  # (held-out scenario seed, learning seed)
GRID = [(s, l) for s, _ in RUNS for _, l in RUNS]  # --grid: every scenario of RUNS with every learning seed of RUNS
# a cell replaces its scheme's default only when its IQM is higher by more than this fraction:
# three runs per cell resolve a few per cent at best, so a smaller lead is a tie, and a tie keeps
# the default (every earlier choice cleared it: 2 epochs for igcvis by 7 %, lr 1e-3 for vdn by 1.1 %)
MARGIN = 0.01


def job_dir(out: Path, cell: str, scenario: int, seed: int) -> Path:
    return out / cell / f"scenario{scenario}_seed{seed}"


def run_job(scheme: str, cell: str, overrides: list[str], scenario: int, seed: int, out: Path, extra: list[str]) -> int:
    d = job_dir(out, cell, scenario, seed)
    if (d / "results.json").is_file():
        return 0
    cmd = [sys.executable, "-m", "rl_uav.train", f"+experiment={scheme}", *overrides, f"scenario.seed={scenario}", f"seed={seed}",
           *extra, "train.progress=false", "logger.figures=false", "train.resume=auto", f"hydra.run.dir={d}"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    d.mkdir(parents=True, exist_ok=True)
    with open(d.parent / f"{d.name}.log", "w") as log:
        rc = subprocess.call(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
    print(f"[{cell} s{scenario} l{seed}] exit {rc}", flush=True)
    return rc


def iqm(x: list[float]) -> float:
    return float(stats.iqm(np.asarray(x))) if x else float("nan")


def table(out: Path, schemes: list[str], runs: list[tuple[int, int]] = RUNS) -> str:
    lines = ["| scheme | cell | overrides | runs | IQM time-avg total [Mbps] | worst run | mean training [s] | chosen |",
             "|---|---|---|---|---|---|---|---|"]
    for scheme in schemes:
        rows = []
        for cell, overrides in CELLS[scheme].items():
            res = [json.loads(p.read_text()) for s, l in runs if (p := job_dir(out, cell, s, l) / "results.json").is_file()]
            totals = [r["time_avg"]["total_mbps"] for r in res]
            rows.append((cell, overrides, totals, np.mean([r.get("train_seconds", 0.0) for r in res]) if res else float("nan")))
        # only a cell with every run can be chosen (an IQM of fewer runs is not comparable), and
        # another cell replaces the default (the first) only when it beats it by over MARGIN
        complete = [r for r in rows if len(r[2]) == len(runs)]
        best = max(complete, key=lambda r: iqm(r[2]))[0] if complete else None
        by_cell, default = {r[0]: r[2] for r in rows}, rows[0][0]
        if best is not None and len(by_cell[default]) == len(runs) and iqm(by_cell[best]) <= (1 + MARGIN) * iqm(by_cell[default]):
            best = default
        for cell, overrides, totals, secs in rows:
            worst = f"{min(totals):.1f}" if totals else ""
            mark = "yes" if cell == best and len(rows) > 1 else ""
            lines.append(f"| {scheme} | {cell} | {' '.join(overrides) or '(default)'} | {len(totals)} | {iqm(totals):.1f} | {worst} | {secs:.0f} | {mark} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--schemes", default=",".join(CELLS), help="comma-separated, of " + ", ".join(CELLS))
    p.add_argument("--cells", default=None, help="comma-separated cells to run (default: every cell of the schemes); the table shows what has finished")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--table-only", action="store_true")
    p.add_argument("--grid", action="store_true", help="every held-out scenario with every learning seed (9 runs per cell, not 3)")
    p.add_argument("extra", nargs="*", help="more overrides for every job")
    args = p.parse_args(argv)
    schemes = args.schemes.split(",")
    unknown = [s for s in schemes if s not in CELLS]
    if unknown:
        p.error(f"--schemes: unknown {', '.join(unknown)}; choose from {', '.join(CELLS)}")
    failed, runs = 0, GRID if args.grid else RUNS
    if not args.table_only:
        cells = args.cells.split(",") if args.cells else None
        known = {c for s in schemes for c in CELLS[s]}
        if cells and set(cells) - known:
            p.error(f"--cells: unknown {', '.join(sorted(set(cells) - known))}; the schemes' cells are {', '.join(sorted(known))}")
        jobs = [(s, c, o, sc, l) for s in schemes for c, o in CELLS[s].items() for sc, l in runs if cells is None or c in cells]
        with ThreadPoolExecutor(args.jobs) as pool:
            failed = sum(1 for rc in pool.map(lambda j: run_job(*j, args.out, args.extra), jobs) if rc != 0)
    text = table(args.out, schemes, runs)
    print(text)
    (args.out / "tuning.md").parent.mkdir(parents=True, exist_ok=True)
    (args.out / ("tuning_grid.md" if args.grid else "tuning.md")).write_text(text + "\n")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
