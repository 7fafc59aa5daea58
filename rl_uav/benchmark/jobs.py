"""The jobs of one scheme on one task, and running them through ``python -m rl_uav.train -m``.

Every job's run dir is ``<store>/<task hash>/<scheme>/s<scenario seed>_l<learning seed>``:
keyed by the task's hash, so a new suite version whose task is unchanged finds its
finished jobs there (``train.resume=auto`` skips them), and a changed task starts afresh.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from rl_uav.benchmark.suite import CITY_MAP, YARDSTICKS, Task, allowed_graph, compose_train, episodes_for
from rl_uav.errors import ConfigError
from rl_uav.signals import StopRequest

SUBDIR = "s${scenario.seed}_l${seed}"
#: the sub dir of a sweep over several named schemes: each job's own scheme (conf/experiment sets it)
SCHEME_SUBDIR = "${scheme}/" + SUBDIR


class Stopped(RuntimeError):
    """The benchmark was asked to stop (SIGINT / SIGTERM): its jobs stopped at their checkpoints."""

    def __init__(self, message: str, status: int):
        super().__init__(message)
        self.status = status


class SignalsPassedOn(StopRequest):
    """While in the block, SIGINT and SIGTERM to this process are passed on to every running
    process of ``procs`` (the jobs' processes, each in a session of its own), which stop at
    their next checkpoint; a second signal is passed on too (the jobs then leave at once, their
    last checkpoint intact). ``procs`` (a list, or a dict keyed by process) may change while
    in the block: a signal reaches the processes in it then."""

    def __init__(self, procs):
        super().__init__()
        self.procs = procs

    def _handler(self, signum, frame):
        self.signal = signum
        for proc in list(self.procs):
            if proc.poll() is None:
                proc.send_signal(signum)


def die_with_parent() -> None:
    """In the jobs' process before it starts: SIGKILL when its parent dies (Linux's
    PR_SET_PDEATHSIG; elsewhere nothing)."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class JobFailed(RuntimeError):
    """A training job exited non-zero (its log says why)."""


@dataclass(frozen=True)
class Scheme:
    """``+experiment=<name>`` (a named scheme) or ``+algo=<name>`` (a learner on the task's reference graph)."""

    name: str
    kind: str  # experiment | algo
    city_map: bool = False  # a yardstick planning on the true city (algo.channel_model=city)

    @property
    def label(self) -> str:
        return (self.name + (CITY_MAP if self.city_map else "")) if self.kind == "experiment" else f"algo_{self.name}"

    def overrides(self, task: Task) -> list[str]:
        if self.kind == "algo":  # no experiment config: the task fixes the graph
            return [f"+algo={self.name}", f"graph={task.reference_graph}"]
        out = [f"+experiment={self.name}"]
        if self.name in YARDSTICKS:  # yardsticks run on the reference graph, at the task's settings
            out.append(f"graph={task.reference_graph}")
        if self.city_map:
            out.append("algo.channel_model=city")
        return out


def job_overrides(task: Task, scheme: Scheme) -> list[str]:
    """Everything but the seeds and the bookkeeping, checked against the task's rules."""
    base = task.train_overrides() + scheme.overrides(task) + [f"train.episodes={episodes_for(task)}"]
    cfg = compose_train(base)
    if scheme.city_map and cfg.channel.get("los_model") != "city":
        raise ConfigError(f"suite.tasks.{task.name}.map_yardsticks", "needs a city channel (channel=city in the task's overrides)",
                          cfg.channel.get("los_model"))
    if allowed_graph(task, cfg) is None:
        raise ConfigError("graph", f"of {scheme.label} is not one task {task.name} allows ({', '.join(task.graphs)})", cfg.graph.name)
    algo = str(cfg.algo.name)
    settings = task.yardsticks.get(algo, {})
    return base + [f"algo.{k}={v}" for k, v in settings.items()]


def run_dir(store: Path, task_hash: str, scheme: Scheme, scenario_seed: int, seed: int) -> Path:
    return store / task_hash / scheme.label / f"s{scenario_seed}_l{seed}"


def sweeps(pairs: list[tuple[int, int]]) -> list[tuple[list[int], list[int]]]:
    """The missing (scenario seed, seed) pairs as few cartesian sweeps: one when they form a
    product, else one per scenario seed."""
    ss, ls = sorted({s for s, _ in pairs}), sorted({l for _, l in pairs})
    if len(pairs) == len(ss) * len(ls):
        return [(ss, ls)] if pairs else []
    return [([s], sorted(l for s2, l in pairs if s2 == s)) for s in ss]


def merged(overrides: list[list[str]]) -> list[str] | None:
    """Several named schemes' overrides as one sweep (``+experiment=a,b``) when they differ in
    the ``+experiment`` choice only, else None."""
    rest = [[o for o in ov if not o.startswith("+experiment=")] for ov in overrides]
    names = [next((o.split("=", 1)[1] for o in ov if o.startswith("+experiment=")), None) for ov in overrides]
    if None in names or any(r != rest[0] for r in rest):
        return None
    return [f"+experiment={','.join(names)}", *rest[0]]


def sweep_argv(overrides: list[str], sweep_dir: Path, subdir: str, scenario_seeds: list[int], seeds: list[int], launcher: list[str]) -> list[str]:
    """The arguments of one ``python -m rl_uav.train -m`` over the seeds, its jobs in ``sweep_dir/subdir``."""
    return ["-m", *overrides, f"scenario.seed={','.join(map(str, scenario_seeds))}", f"seed={','.join(map(str, seeds))}",
            "train.resume=auto", "train.progress=false", f"hydra.sweep.dir={sweep_dir}", f"hydra.sweep.subdir={subdir}", *launcher]


def sweep_dir(argv: list[str]) -> str:
    """The ``hydra.sweep.dir`` of a sweep's arguments (its task's folder in the store)."""
    return next((a.split("=", 1)[1] for a in argv if a.startswith("hydra.sweep.dir=")), "")


def by_task(sweeps: list[list[str]]) -> list[list[list[str]]]:
    """The sweeps grouped by their task's folder, in order of first appearance."""
    groups: dict[str, list[list[str]]] = {}
    for argv in sweeps:
        groups.setdefault(sweep_dir(argv), []).append(argv)
    return list(groups.values())


def launch(sweeps: list[list[str]], log: Path, on_poll=None, workers: int = 1) -> None:
    """Run the sweeps (``sweep_argv`` lists) in ``rl_uav.benchmark.sweeps`` processes (the imports
    paid once a process): with one worker all in order in one process; with more, each task's
    sweeps in a process of their own (its stage-1 graphs built once, its planners' searches
    shared), up to ``workers`` at once, the next task starting as one ends. ``on_poll()`` is
    called every second while they run (the progress bar counts finished jobs). The output goes
    to ``log`` (with several workers, each task's to ``benchmark.log`` in its task folder, and
    ``log`` names them); a failure raises ``JobFailed`` with the first error line of the
    failing launch, after the other running launches finished."""
    import json

    if not sweeps:
        return
    log.parent.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "rl_uav.benchmark.sweeps"]
    env = dict(os.environ)
    env.setdefault("OMP_NUM_THREADS", "1")  # one thread per job: the launcher fans jobs out over the cores
    env.setdefault("MKL_NUM_THREADS", "1")
    queue = [sweeps] if workers <= 1 else by_task(sweeps)
    running: dict[subprocess.Popen, tuple[Path, int, object]] = {}  # process: (its log, where its output starts, file)
    failed: tuple[Path, int, int] | None = None

    def start(group: list[list[str]]) -> None:
        own = log if workers <= 1 else Path(sweep_dir(group[0])) / "benchmark.log"
        own.parent.mkdir(parents=True, exist_ok=True)
        if own != log:
            with open(log, "a") as main_log:
                main_log.write(f"$ {' '.join(cmd)}  ({len(group)} sweeps of one task; its log: {own})\n")
        out = open(own, "a")
        begin = out.tell()
        out.write(f"$ {' '.join(cmd)}  ({len(group)} sweeps on standard input)\n")
        out.flush()
        # a session of its own: a Ctrl-C (or a scheduler's SIGTERM) reaches the jobs once, through
        # this process, which passes it on and waits while they checkpoint at the next episode; and
        # if this process dies (SIGKILL, a crash), so do they, never left running beside a rerun
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=out, stderr=subprocess.STDOUT, env=env, text=True,
                                start_new_session=True, preexec_fn=die_with_parent)
        proc.stdin.write(json.dumps(group))
        proc.stdin.close()
        running[proc] = (own, begin, out)

    with SignalsPassedOn(running) as passed:
        while queue or running:
            while queue and len(running) < max(1, workers) and failed is None and passed.signal is None:
                start(queue.pop(0))
            if not running:
                break
            time.sleep(1.0)
            for proc in [p for p in running if p.poll() is not None]:
                own, begin, out = running.pop(proc)
                out.close()
                if proc.returncode != 0 and failed is None:
                    failed = (own, begin, proc.returncode)
            if on_poll:
                on_poll()
    if on_poll:
        on_poll()
    if passed.signal is not None:
        raise Stopped(f"stopped by signal {passed.signal}: every job stopped at its checkpoint; the same command continues them "
                      f"(train.resume=auto; log: {log})", 128 + passed.signal)
    if failed is not None:
        own, begin, code = failed
        with open(own) as f:
            f.seek(begin)
            mine = f.read().splitlines()
        sweep = next((line[2:] for line in reversed(mine) if line.startswith("$ python -m rl_uav.train ")), "")
        errors = [line for line in mine if line.startswith("error:")]
        why = f": {errors[-1]}" if errors else ""
        raise JobFailed(f"training jobs exited {code}{why} (sweep: {sweep[:300]}; log: {own})")
