"""Score finished runs again under other evaluation settings, without training them again.

    python experiments/reproduce/rescore.py SRC OUT eval.policy=behaviour [more eval.* overrides]

For every run under SRC (a folder of ``python -m rl_uav.train`` runs, e.g. a multirun or a
part of ``experiments/reproduce/paper_comparison.py``) that holds a results.json and its checkpoint,
reruns the same command (``.hydra/overrides.yaml``) with the given overrides and
``train.resume=<its checkpoint>`` into OUT, under the same relative path. The evaluation
settings are not part of a run's identity, so the trained learner is loaded as it ended,
trains nothing, and is scored under the new settings. A run whose OUT folder already has a
results.json is skipped, so an interrupted rescore continues where it stopped.
Only ``eval.*`` overrides are accepted: anything else would be another run.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import yaml

DROP = ("train.resume=", "hydra.", "train.progress=")  # set here, not copied from the run


def quoted(path: Path) -> str:
    """A path as a Hydra override value: run folders of multiruns hold '=' and ','."""
    return "'" + str(path).replace("\\", "\\\\").replace("'", "\\'") + "'"


def runs(src: Path) -> list[Path]:
    """Run folders under ``src`` with a results.json, a checkpoint and their overrides."""
    return sorted(f.parent for f in src.rglob("results.json")
                  if (f.parent / "checkpoints" / "last.pt").is_file() and (f.parent / ".hydra" / "overrides.yaml").is_file())


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("src", type=Path, help="folder of finished runs")
    p.add_argument("out", type=Path, help="where the rescored runs go (same relative paths)")
    p.add_argument("overrides", nargs="+", help="eval.* overrides, e.g. eval.policy=behaviour")
    args = p.parse_args(argv)
    bad = [o for o in args.overrides if not o.lstrip("+").startswith("eval.")]
    if bad:
        p.error(f"overrides: only eval.* settings can change without training again, got {', '.join(bad)}")
    found = runs(args.src)
    if not found:
        p.error(f"src: no finished run (results.json, checkpoints/last.pt, .hydra/overrides.yaml) under {args.src}")
    failed = 0
    for run in found:
        dest = args.out / run.relative_to(args.src)
        if (dest / "results.json").is_file():
            print(f"[skip] {dest} (done)", flush=True)
            continue
        given = [o for o in yaml.safe_load((run / ".hydra" / "overrides.yaml").read_text()) if not o.startswith(DROP)]
        cmd = [sys.executable, "-m", "rl_uav.train", *given, *args.overrides, f"train.resume={quoted(run / 'checkpoints' / 'last.pt')}",
               "train.progress=false", f"hydra.run.dir={quoted(dest)}"]
        rc = subprocess.call(cmd)
        print(f"[{'ok' if rc == 0 else f'exit {rc}'}] {dest}", flush=True)
        failed += rc != 0
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
