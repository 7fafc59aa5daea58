"""``python -m rl_uav.benchmark.sweeps FILE``: the benchmark's ``train -m`` sweeps, one after another, in one process.

FILE holds a JSON list of argument lists, each what ``python -m rl_uav.train`` would be given
(``-m`` and the overrides). A benchmark of one scheme is a dozen or more sweeps (per task: the
normalisers and the scheme, the yardsticks with their settings), and each ``python -m`` pays
torch's, TorchRL's and Hydra's imports again: seconds a sweep, most of a smoke run. Here they
are paid once. Every job still runs as Hydra runs it (its launcher, its run dir, ``.hydra/``,
results.json), and seeds itself, so a job's results are those of the same sweep run alone
(the batched launcher's tests check jobs sharing one process against jobs alone). The first
sweep that fails ends the process with its exit status.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def run(sweeps: list[list[str]]) -> int:
    import rl_uav.train as train

    for argv in sweeps:
        print("$ python -m rl_uav.train " + " ".join(argv), flush=True)
        sys.argv = ["rl_uav.train", *argv]
        try:
            train.main()
        except SystemExit as e:  # Hydra's and our one-line errors end a sweep with sys.exit
            if e.code not in (None, 0):
                return e.code if isinstance(e.code, int) else 1
    return 0


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m rl_uav.benchmark.sweeps FILE  (a JSON list of train -m argument lists)", file=sys.stderr)
        return 2
    sweeps = json.loads(Path(args[0]).read_text())
    if not isinstance(sweeps, list) or not all(isinstance(a, list) and all(isinstance(x, str) for x in a) for a in sweeps):
        print(f"error: {args[0]} must hold a JSON list of argument lists", file=sys.stderr)
        return 2
    return run(sweeps)


if __name__ == "__main__":
    sys.exit(main())
