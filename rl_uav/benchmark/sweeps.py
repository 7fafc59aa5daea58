"""``python -m rl_uav.benchmark.sweeps``: the benchmark's ``train -m`` sweeps, one after another, in one process.

Standard input holds a JSON list of argument lists, each what ``python -m rl_uav.train``
would be given (``-m`` and the overrides). A benchmark of one scheme is a dozen or more
sweeps (per task: the normalisers and the scheme, the yardsticks with their settings), and
each ``python -m`` pays torch's, TorchRL's and Hydra's imports again: seconds a sweep, most of
a smoke run. Here they are paid once. Every job still runs as Hydra runs it (its launcher,
its run dir, ``.hydra/``, results.json) and seeds itself; Hydra sets its per-job state up
anew for each job, so jobs sharing a process give the results of jobs alone (as the batched
launcher's jobs do; ``test_jobs_sharing_the_one_benchmark_process_give_the_results_of_separate_processes``
compares every job of a benchmark run both ways).
The first sweep that fails ends the process with its exit status.
"""

from __future__ import annotations

if __name__ == "__main__":  # before torch loads, as every entry point does
    from rl_uav.threads import apply_thread_policy

    apply_thread_policy()

import json
import sys


def run(sweeps: list[list[str]]) -> int:
    """Run the sweeps in order; the exit status of the first that fails (0 when none does)."""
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


def parse(text: str) -> list[list[str]] | None:
    """The sweeps of a JSON text, or None when it is not a list of argument lists."""
    try:
        sweeps = json.loads(text)
    except ValueError:
        return None
    if not isinstance(sweeps, list) or not all(isinstance(a, list) and all(isinstance(x, str) for x in a) for a in sweeps):
        return None
    return sweeps


def main() -> int:
    sweeps = parse(sys.stdin.read())
    if sweeps is None:
        print("error: standard input must hold a JSON list of train -m argument lists", file=sys.stderr)
        return 2
    return run(sweeps)


if __name__ == "__main__":
    sys.exit(main())
