"""R runs of one scheme in one process (``hydra/launcher=batched``) against R separate jobs.

    python experiments/bench/batched.py                                # ra_qagc, R = 1, 5, 15, the paper's 5000 episodes
    python experiments/bench/batched.py --runs 1,5,15 --scenario-seeds 5   # R = 15 as 5 scenario x 3 learning seeds
    python experiments/bench/batched.py --episodes 40 --runs 1,2       # a smoke test
    python experiments/bench/batched.py --scheme jutap --runs 1,5 --episodes 200   # a replay learner, a short budget
    bash experiments/reproduce/batched_runs.sh                          # the committed record (docs/batched_runs.md)

For each R, side by side in one invocation: a multirun of R jobs (learning seeds 0..R/S-1
on each of S scenario seeds) with ``hydra/launcher=batched``, timed as a whole process
(start-up, stage 1 from the cache, training, evaluation, writing). R = 1 is the separate
job (a group of one runs as the basic launcher runs it). Printed per R: the process's
wall time, the wall time per run, the speed-up over R separate jobs (R x the R = 1 wall
time / the batched wall time), and the training time per run (each batched run's
results.json holds its 1/R share of its batch's training time). Scenario seeds stack into
the same batch (each run on its own scenario's graph).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch  # (only to name the CPU's vector unit: the physics' SIMD steps depend on it)


def multirun(scheme: str, seeds: int, scenario_seeds: int, episodes: int, out: Path, extra: list[str]) -> tuple[float, list[dict]]:
    """Wall seconds of one batched multirun and its jobs' results."""
    cmd = [sys.executable, "-m", "rl_uav.train", "-m", "hydra/launcher=batched", f"+experiment={scheme}",
           f"seed={','.join(map(str, range(seeds)))}", f"scenario.seed={','.join(map(str, range(scenario_seeds)))}",
           f"train.episodes={episodes}", "logger.figures=false", "train.progress=false", f"hydra.sweep.dir={out}", *extra]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1")})
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        sys.exit(f"error: {' '.join(cmd)} failed (exit {done.returncode}):\n{done.stderr[-2000:]}")
    results = [json.loads(p.read_text()) for p in sorted(out.glob("*/results.json"))]
    if len(results) != seeds * scenario_seeds:
        sys.exit(f"error: {out} holds {len(results)} results.json, expected {seeds * scenario_seeds}")
    return wall, results


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scheme", default="ra_qagc", help="+experiment=<scheme> (batched: the IQL schemes, jutap, vdn and QMIX; others run job by job)")
    p.add_argument("--runs", default="1,5,15", help="comma-separated R (1, the separate job, or multiples of --scenario-seeds)")
    p.add_argument("--scenario-seeds", type=int, default=1, help="S: R runs = S scenario seeds x R/S learning seeds")
    p.add_argument("--episodes", type=int, default=5000)
    p.add_argument("--json", type=Path, help="also append one JSON line per R to this file (a committed record)")
    p.add_argument("--label", default=None, help="the scheme's name in the JSON lines (default: --scheme and the overrides)")
    p.add_argument("overrides", nargs="*", help="more Hydra overrides for every job, e.g. train.num_envs=20")
    args = p.parse_args()
    try:
        runs = sorted({int(r) for r in args.runs.split(",")})
    except ValueError:
        sys.exit(f"error: --runs must be comma-separated integers, got {args.runs!r}")
    if args.scenario_seeds < 1:
        sys.exit(f"error: --scenario-seeds must be >= 1, got {args.scenario_seeds}")
    if any(r < 1 or (r > 1 and r % args.scenario_seeds) for r in runs):  # R = 1 is the separate job
        sys.exit(f"error: --runs must be 1 or positive multiples of --scenario-seeds={args.scenario_seeds}, got {args.runs}")
    if args.episodes < 1:
        sys.exit(f"error: --episodes must be >= 1, got {args.episodes}")
    if 1 not in runs:
        runs = [1, *runs]  # the separate job: what the speed-up is measured against
    rows = []
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="bench_batched_") as tmp:
        for r in runs:
            s = args.scenario_seeds if r > 1 else 1
            wall, results = multirun(args.scheme, r // s, s, args.episodes, Path(tmp) / f"R{r}", args.overrides)
            rows.append((r, wall, sum(x["train_seconds"] for x in results) / r))
    one = rows[0][1]
    print(f"{args.scheme}, {args.episodes} episodes a run, OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', '1')}"
          f" (R > 1: {args.scenario_seeds} scenario seed(s) x R/{args.scenario_seeds} learning seeds)")
    print(f"{'R':>4} {'wall s':>9} {'wall s / run':>13} {'speed-up':>9} {'train s / run':>14}")
    for r, wall, train in rows:
        print(f"{r:>4} {wall:>9.1f} {wall / r:>13.2f} {r * one / wall:>8.2f}x {train:>14.2f}")
    if args.json is not None:
        label = args.label or " ".join([args.scheme, *args.overrides])
        with args.json.open("a") as f:
            for r, wall, train in rows:
                s = args.scenario_seeds if r > 1 else 1
                f.write(json.dumps({"scheme": label, "episodes": args.episodes, "runs": r, "scenario_seeds": s,
                                    "wall_s": round(wall, 1), "wall_s_per_run": round(wall / r, 2),
                                    "over_one_run": round(wall / one, 2), "speed_up": round(r * one / wall, 2),
                                    "train_s_per_run": round(train, 2), "load_before": round(load_before, 2),
                                    "cpu": torch.backends.cpu.get_cpu_capability()}) + "\n")


if __name__ == "__main__":
    main()
