"""The main job alone and beside CPU-bound neighbours, torch's default threads vs the thread policy.

    python experiments/bench/contention.py                       # 1000 IQL episodes, 0/1/2/4 neighbours
    python experiments/bench/contention.py --episodes 40 --neighbours 0 1 --repeats 1   # a smoke run

Each row runs ``python -m rl_uav.train +algo=iql train.episodes=E train.progress=false``
(a fresh folder each time) while N busy loops (``while True: pass``, one process each)
run beside it, and reads the job's own training seconds from its results line. Two
policies: ``old`` = torch's defaults (``RL_UAV_THREAD_POLICY=off``, the OpenMP variables
removed from the environment: one thread per core, active waiting) and ``new`` = the
entry point's thread policy (``rl_uav/threads.py``). The slowdown is against the same
policy alone, beside the ideal ``1 + N / cores`` (a fair share of the cores); the last
column is the new policy's slowdown over the ideal (the goal: at most 1.2 beside 2
neighbours on 2 cores). Run it on an otherwise idle machine: other load is counted too.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BUSY_LOOP = "while True:\n    pass\n"
THREAD_ENV = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "OMP_WAIT_POLICY", "RL_UAV_THREAD_POLICY")


def policy_env(policy: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in THREAD_ENV}
    env["PYTHONWARNINGS"] = "ignore"
    if policy == "old":
        env["RL_UAV_THREAD_POLICY"] = "off"
    return env


def run_job(args, policy: str, workdir: Path) -> float:
    """The job's training seconds (from its JSON results line)."""
    command = [sys.executable, "-m", "rl_uav.train", *args.job, f"train.episodes={args.episodes}", "train.progress=false",
               "logger.figures=false", f"hydra.run.dir={workdir}", f"graph.cache_dir={args.cache_dir}"]
    done = subprocess.run(command, cwd=ROOT, env=policy_env(policy), capture_output=True, text=True, timeout=args.timeout)
    if done.returncode != 0:
        raise SystemExit(f"error: the job failed ({' '.join(command)}):\n{done.stderr[-2000:]}")
    return float(json.loads(done.stdout.strip().splitlines()[-1])["train_seconds"])


def beside(neighbours: int, fn):
    """``fn()`` while ``neighbours`` busy-loop processes run."""
    loops = [subprocess.Popen([sys.executable, "-c", BUSY_LOOP]) for _ in range(neighbours)]
    try:
        time.sleep(0.5 if neighbours else 0.0)  # let them take their cores
        return fn()
    finally:
        for p in loops:
            p.kill()
        for p in loops:
            p.wait()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--neighbours", type=int, nargs="+", default=[0, 1, 2, 4])
    parser.add_argument("--repeats", type=int, default=2, help="runs per cell; the median is shown")
    parser.add_argument("--policies", nargs="+", default=["old", "new"], choices=["old", "new"])
    parser.add_argument("--timeout", type=float, default=1800.0, help="seconds per job")
    parser.add_argument("--cache-dir", default=str(ROOT / ".rl_uav_cache"), help="stage 1's cache (built by the first run)")
    parser.add_argument("--jsonl", type=Path, help="also write the table here, one JSON line per row (overwritten)")
    parser.add_argument("job", nargs="*", default=["+algo=iql"], help="the job's overrides (default: +algo=iql)")
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.repeats < 1 or any(n < 0 for n in args.neighbours):
        print("error: --episodes and --repeats must be >= 1 and --neighbours >= 0", file=sys.stderr)
        return 2
    from rl_uav.threads import available_cores

    cores = available_cores()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"{cores} cores, 1-min load {load:.2f} before the runs; job: rl_uav.train {' '.join(args.job)} train.episodes={args.episodes}; "
          f"median of {args.repeats} per cell")
    with tempfile.TemporaryDirectory() as tmp:
        run_job(args, "new", Path(tmp) / "warm")  # builds stage 1's cache outside the timed runs
        seconds: dict[tuple[str, int], float] = {}
        spread: dict[tuple[str, int], tuple[float, float]] = {}
        for n in args.neighbours:
            for policy in args.policies:
                times = [beside(n, lambda i=i: run_job(args, policy, Path(tmp) / f"{policy}-{n}-{i}")) for i in range(args.repeats)]
                seconds[policy, n], spread[policy, n] = statistics.median(times), (min(times), max(times))
    header = f"| neighbours | ideal | " + " | ".join(f"{p} [s] | {p} slowdown" for p in args.policies)
    header += " | new / ideal |" if "new" in args.policies else " |"
    print("\n" + header)
    print("|" + "---|" * (header.count("|") - 1))
    rows = []
    for n in args.neighbours:
        ideal = 1 + n / cores
        cells = []
        row = {"job": " ".join(args.job), "episodes": args.episodes, "cores": cores, "load_before": round(load, 2),
               "repeats": args.repeats, "neighbours": n, "ideal": ideal}
        for p in args.policies:
            alone = seconds.get((p, 0), seconds[p, min(args.neighbours)])
            slowdown = seconds[p, n] / alone
            row[f"{p}_seconds"], row[f"{p}_slowdown"] = seconds[p, n], slowdown
            row[f"{p}_range"] = "{:.2f}-{:.2f}".format(*spread[p, n])
            cells.append(f"{seconds[p, n]:.2f} | {slowdown:.2f}x")
        line = f"| {n} | {ideal:.2f}x | " + " | ".join(cells)
        if "new" in args.policies:
            row["new_over_ideal"] = row["new_slowdown"] / ideal
        line += f" | {row['new_over_ideal']:.2f} |" if "new" in args.policies else " |"
        print(line)
        rows.append(row)
    if args.jsonl:
        args.jsonl.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
