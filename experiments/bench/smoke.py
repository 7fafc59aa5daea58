"""How long ``python -m rl_uav.benchmark +experiment=NAME budget=smoke|full`` takes, per scheme.

    python experiments/bench/smoke.py                                # ra_qagc, static_best, iql_grid, mappo on suite v2
    python experiments/bench/smoke.py --schemes ra_qagc --per-sweep  # also with one process per sweep (the old way)
    python experiments/bench/smoke.py --schemes ra_qagc --suite v1 --budget full --batched --workers 2 --reuse-leaderboard
    python experiments/bench/smoke.py --out experiments/results/bench/smoke.jsonl   # append the JSON lines there

The goals: a smoke run of any built-in scheme in under 3 minutes on 2 cores; the full suite
v1 of ``+experiment=ra_qagc`` in under 8 minutes with batched runs. Each scheme runs into a
fresh store (nothing reused: no committed leaderboard either) with the stage-1 graphs cached
(a machine that has run the task once), so the normalisers (random moves, static_best) run
too, as for a user's first score; ``--per-sweep`` times the same command with every ``train
-m`` sweep in its own process, as the benchmark launched them before
``rl_uav.benchmark.sweeps``, side by side in the same run; ``--batched`` runs every sweep on
``hydra/launcher=batched`` (each task's runs as one batch); ``--workers 2`` runs two tasks side
by side (the benchmark's ``workers=2``); ``--reuse-leaderboard`` gives the
benchmark the committed leaderboards' runs less the scheme's own, as a user scoring a new scheme
has them (the normalisers and reference lines are not run again: only the scheme's jobs). The
1-min load average before each command is recorded: compare rows of one run only.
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

ROOT = Path(__file__).resolve().parents[2]

#: the old launch: each sweep its own ``python -m rl_uav.train`` (a driver file of one sweep per process)
PER_SWEEP = """
import json, subprocess, sys
from rl_uav.benchmark import jobs
def launch(sweeps, log, on_poll=None):
    for argv in sweeps:
        with open(log, "a") as out:
            rc = subprocess.run([sys.executable, "-m", "rl_uav.benchmark.sweeps"], input=json.dumps([argv]), text=True,
                                stdout=out, stderr=subprocess.STDOUT).returncode
        if rc:
            raise jobs.JobFailed(f"exit {rc}")
        if on_poll:
            on_poll()
jobs.launch = launch
import runpy
sys.argv = ["rl_uav.benchmark", *sys.argv[1:]]
from rl_uav.benchmark.__main__ import rewrite_argv
sys.argv = rewrite_argv(sys.argv)
runpy.run_module("rl_uav.benchmark", run_name="__main__")
"""


def leaderboard_without(scheme: str, folder: Path) -> Path:
    """The committed leaderboards' runs less ``scheme``'s, as leaderboards under ``folder``."""
    from rl_uav.benchmark.records import read_jsonl_gz, write_jsonl_gz

    for runs in sorted((ROOT / "experiments" / "leaderboard").glob("*/runs.jsonl.gz")):
        (folder / runs.parent.name).mkdir(parents=True, exist_ok=True)
        write_jsonl_gz(folder / runs.parent.name / "runs.jsonl.gz", [r for r in read_jsonl_gz(runs) if r["scheme"] != scheme])
    return folder


def one(scheme: str, suite: str, per_sweep: bool, budget: str = "smoke", batched: bool = False, reuse: bool = False,
        workers: int = 1) -> dict:
    store = Path(tempfile.mkdtemp(prefix=f"{budget}_store_"))
    board = leaderboard_without(scheme, store / "leaderboard") if reuse else store / "no_leaderboard"
    args = [f"+experiment={scheme}", f"suite={suite}", f"budget={budget}", f"store={store}", "progress=false", f"out={store / 'card'}",
            f"leaderboard={board}", f"workers={workers}", *(['launcher=["hydra/launcher=batched"]'] if batched else [])]
    cmd = [sys.executable, "-c", PER_SWEEP, *args] if per_sweep else [sys.executable, "-m", "rl_uav.benchmark", *args]
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    seconds = time.perf_counter() - t0
    line = json.loads(r.stdout.strip().splitlines()[-1]) if r.returncode == 0 else {}
    launch = "a process per sweep" if per_sweep else f"{workers} processes side by side" if workers > 1 else "one process"
    launch += ", batched launcher" if batched else ""
    return {"scheme": scheme, "suite": suite, "budget": budget, "launch": launch,
            "reused": "the leaderboard's other runs" if reuse else "nothing",
            "seconds": round(seconds, 1), "exit": r.returncode, "tasks": len(line.get("tasks", {})),
            "aggregate_iqm": line.get("aggregate_iqm"), "load_before": round(load, 2), "error": r.stderr.strip().splitlines()[-1:] if r.returncode else []}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--schemes", nargs="*", default=["ra_qagc", "static_best", "iql_grid", "mappo"])
    p.add_argument("--suite", default="v2")
    p.add_argument("--per-sweep", action="store_true", help="also time each scheme with a process per sweep")
    p.add_argument("--budget", choices=("smoke", "full"), default="smoke")
    p.add_argument("--batched", action="store_true", help="every sweep on hydra/launcher=batched (with --per-sweep: that one too)")
    p.add_argument("--workers", type=int, default=1, help="the benchmark's workers=N: tasks side by side")
    p.add_argument("--reuse-leaderboard", action="store_true", help="the committed leaderboards' runs less the scheme's own are reused")
    p.add_argument("--out", type=Path, default=None, help="append the JSON lines to this file")
    args = p.parse_args(argv)
    rows = []
    for scheme in args.schemes:
        for per_sweep in ([False, True] if args.per_sweep else [False]):
            rows.append(one(scheme, args.suite, per_sweep, args.budget, args.batched, args.reuse_leaderboard, args.workers))
            print(json.dumps(rows[-1]), flush=True)
    print(f"\n| scheme | launch | tasks | seconds | aggregate IQM ({args.budget}) | load before |\n|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['scheme']} | {r['launch']} | {r['tasks']} | {r['seconds']} | {r['aggregate_iqm']} | {r['load_before']} |")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        with open(args.out, "a") as f:
            f.writelines(json.dumps(r) + "\n" for r in rows)
    return 0 if all(r["exit"] == 0 for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
