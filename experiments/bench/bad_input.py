"""How fast a bad command is answered: wall time, exit status and lines of each refusal.

    python experiments/bench/bad_input.py               # median of 3 per command
    python experiments/bench/bad_input.py --src DIR     # the same, with the rl_uav package of another checkout

The goal: a bad override answered in under 3 s, in one line, exit 2. Group choices and
the seed are checked before torch loads (``rl_uav/experiment/preflight.py``); unknown keys,
types and constant ranges too once any run has loaded the schemas and cached their fields
(the state of a machine that has run anything). The bench warms that cache with one
refusal first (not timed); ``--cold`` measures with an empty cache instead, the very
first command after an install or an edit of the package, which pays torch's import.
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
COMMANDS = [
    ("unknown group option", ["+algo=nope"]),
    ("missing +", ["algo=iql"]),
    ("seed out of range", ["+algo=iql", "seed=-1"]),
    ("unknown key", ["+algo=iql", "train.nosuch=1"]),
    ("wrong type", ["+algo=iql", "train.episodes=abc"]),
    ("out-of-range value", ["+algo=iql", "scenario.num_users=-3"]),
    ("out-of-range learner value", ["+algo=iql", "algo.alpha=2"]),
]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--src", type=Path, help="put this checkout's rl_uav first on the path (a before/after comparison)")
    parser.add_argument("--jsonl", type=Path, help="also write the table here, one JSON line per command (overwritten)")
    parser.add_argument("--cold", action="store_true", help="an empty schema cache for every command (the first command after an edit)")
    args = parser.parse_args(argv)
    env = dict(os.environ, PYTHONWARNINGS="ignore", HYDRA_FULL_ERROR="0")
    if args.src:
        env["PYTHONPATH"] = str(args.src.resolve())
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"1-min load {load:.2f}; {args.repeats} runs per command, median wall time; schema cache {'cold' if args.cold else 'warm'}\n")
    print("| what | command | seconds | exit | stderr lines | first line |")
    print("|---|---|---|---|---|---|")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        if not args.cold:  # one refusal that loads the schemas leaves the cache, as any run does
            subprocess.run([sys.executable, "-m", "rl_uav.train", "+algo=iql", "train.nosuch=1"], cwd=tmp, env=env, capture_output=True, timeout=600)
        for what, overrides in COMMANDS:
            times = []
            for i in range(args.repeats):
                if args.cold:  # a cache folder of its own each time: every refusal loads the schemas
                    env["XDG_CACHE_HOME"] = str(Path(tmp) / f"cache-{what}-{i}")
                t = time.perf_counter()
                done = subprocess.run([sys.executable, "-m", "rl_uav.train", *overrides], cwd=tmp, env=env, capture_output=True, text=True, timeout=600)
                times.append(time.perf_counter() - t)
            lines = done.stderr.strip().splitlines()
            first = (lines[0] if lines else "").replace("|", "\\|")[:110]
            print(f"| {what} | `{' '.join(overrides)}` | {statistics.median(times):.2f} | {done.returncode} | {len(lines)} | {first} |")
            rows.append({"what": what, "command": " ".join(overrides), "cache": "cold" if args.cold else "warm", "seconds": statistics.median(times),
                         "exit": done.returncode, "lines": len(lines), "load_before": round(load, 2), "repeats": args.repeats,
                         "first_line": lines[0] if lines else ""})
    if args.jsonl:
        args.jsonl.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
