"""The thread policy of every entry point: one intra-op thread per process by default.

Measured (docs/performance.md, ``experiments/bench/contention.py``): the main job's
tensors are small, so a second OpenMP thread buys nothing alone, and beside other
busy processes torch's threads wait on each other (a 4.6-21x slowdown where the fair
share is 2x). So each process gets one thread, idle OpenMP threads sleep instead of
spinning (``OMP_WAIT_POLICY=PASSIVE``), and parallel jobs (the launchers) fill the
cores with processes, not threads.

Only what the user has not set is set: an explicit ``OMP_NUM_THREADS=4`` (or MKL's)
is kept, and ``RL_UAV_THREAD_POLICY=off`` leaves torch's own defaults (what the
contention benchmark compares against). The environment must be set before torch
is imported (OpenMP reads it when the library loads); :func:`apply_thread_policy`
also sets ``torch.set_num_threads`` when torch is already loaded.
"""

from __future__ import annotations

import os
import sys

#: set where unset: every BLAS/OpenMP runtime torch or numpy may load
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
#: ``off``: leave every variable and torch's thread count alone
POLICY_VARIABLE = "RL_UAV_THREAD_POLICY"


def available_cores() -> int:
    """The cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def threads_per_job(jobs: int, cores: int | None = None) -> int:
    """Each of ``jobs`` parallel processes' share of the cores (at least one thread)."""
    cores = available_cores() if cores is None else cores
    return max(1, cores // max(1, jobs))


def policy_enabled() -> bool:
    return os.environ.get(POLICY_VARIABLE, "").strip().lower() not in ("off", "0", "false", "no")


def apply_thread_policy(threads: int = 1) -> dict[str, str]:
    """Set the thread variables the user left unset to ``threads`` and the OpenMP wait
    policy to passive; return what was set. Call it before importing torch (every
    ``rl_uav`` entry point does so first). A no-op under ``RL_UAV_THREAD_POLICY=off``."""
    if not policy_enabled():
        return {}
    chosen = {name: str(threads) for name in THREAD_VARIABLES}
    chosen["OMP_WAIT_POLICY"] = "PASSIVE"
    applied = {name: value for name, value in chosen.items() if name not in os.environ}
    os.environ.update(applied)
    if "torch" in sys.modules and "OMP_NUM_THREADS" in applied:  # loaded already (a library user, a test)
        import torch

        torch.set_num_threads(threads)
    return applied


def threads_of_launcher(launcher, cores: int | None = None) -> int:
    """The per-job threads a Hydra launcher's config leaves each job: the joblib launcher's
    ``n_jobs`` processes share the cores (``-1``: one job per core), submitit's jobs get
    ``cpus_per_task``; any other launcher runs one job at a time (the whole machine)."""
    cores = available_cores() if cores is None else cores
    get = launcher.get if hasattr(launcher, "get") else lambda key, default=None: getattr(launcher, key, default)
    n_jobs = get("n_jobs", None)
    if n_jobs is not None:
        n_jobs = int(n_jobs)
        return threads_per_job(cores if n_jobs < 0 else n_jobs, cores) if n_jobs != 0 else 1
    cpus = get("cpus_per_task", None)
    if cpus is not None:
        return max(1, int(cpus))
    return cores
