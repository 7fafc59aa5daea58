"""How fast a bad command is answered: wall time, exit status and lines of each refusal.

    python experiments/bench/bad_input.py               # median of 3 per command
    python experiments/bench/bad_input.py --src DIR     # the same, with the rl_uav package of another checkout

The goal (issue 47): a bad override answered in under 3 s, in one line, exit 2. Group
choices and the seed are checked before torch loads (``rl_uav/experiment/preflight.py``);
unknown keys, types and ranges after the schemas load (torch's import time).
"""

from __future__ import annotations

import argparse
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
]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--src", type=Path, help="put this checkout's rl_uav first on the path (a before/after comparison)")
    args = parser.parse_args(argv)
    env = dict(os.environ, PYTHONWARNINGS="ignore", HYDRA_FULL_ERROR="0")
    if args.src:
        env["PYTHONPATH"] = str(args.src.resolve())
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"1-min load {load:.2f}; {args.repeats} runs per command, median wall time\n")
    print("| what | command | seconds | exit | stderr lines | first line |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for what, overrides in COMMANDS:
            times = []
            for _ in range(args.repeats):
                t = time.perf_counter()
                done = subprocess.run([sys.executable, "-m", "rl_uav.train", *overrides], cwd=tmp, env=env, capture_output=True, text=True, timeout=600)
                times.append(time.perf_counter() - t)
            lines = done.stderr.strip().splitlines()
            first = (lines[0] if lines else "").replace("|", "\\|")[:110]
            print(f"| {what} | `{' '.join(overrides)}` | {statistics.median(times):.2f} | {done.returncode} | {len(lines)} | {first} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
