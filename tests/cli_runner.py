"""``python -m MODULE ARGS`` for the tests, in a fresh process that skips the imports.

Most CLI tests spend more time importing torch, tensordict and torchrl (about 6 s a
process here) than running. A forkserver imports them once per test worker; every run
is a new process forked from it, so each still starts from a clean interpreter state
(its own argv, cwd, environment, Hydra and logging state, signal handlers) and only the
module imports are shared. The forkserver itself never runs a torch operation, so no
OpenMP thread pool exists at the fork. Tests that need the interpreter's own start-up
(a fresh venv, signals sent to a child) start a real subprocess instead.
"""

from __future__ import annotations

import multiprocessing
import os
import subprocess
import sys
import tempfile

# imported once in the forkserver: what every CLI entry point loads before it runs
PRELOAD = ["torch", "tensordict", "torchrl", "hydra", "omegaconf", "rl_uav.experiment.training", "rl_uav.learners", "rl_uav.planners"]
_context = None


def _forkserver():
    global _context
    if _context is None:
        _context = multiprocessing.get_context("forkserver")
        _context.set_forkserver_preload(PRELOAD)
    return _context


def _child(module: str, args: list[str], cwd: str, env: dict[str, str], out_path: str, err_path: str) -> None:
    """The forked process: become ``python -m module args`` with stdout/stderr in files."""
    import runpy
    import traceback
    import warnings

    os.chdir(cwd)
    os.environ.clear()
    os.environ.update(env)
    if env.get("PYTHONWARNINGS") == "ignore":  # read at interpreter start-up only: apply it here
        warnings.simplefilter("ignore")
    for fd, path in ((1, out_path), (2, err_path)):
        f = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
        os.dup2(f, fd)
        os.close(f)
    sys.stdout = open(1, "w", encoding="utf-8", closefd=False)
    sys.stderr = open(2, "w", encoding="utf-8", closefd=False)
    sys.argv = [module, *args]
    code = 0
    try:
        runpy.run_module(module, run_name="__main__", alter_sys=True)
    except SystemExit as ex:  # as the interpreter maps it to an exit status
        if ex.code is None or isinstance(ex.code, int):
            code = ex.code or 0
        else:
            print(ex.code, file=sys.stderr)
            code = 1
    except BaseException:  # an uncaught exception: the traceback, status 1
        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def run_module(module: str, *args: str, cwd=None, env: dict[str, str], timeout: float = 300) -> subprocess.CompletedProcess:
    """Run ``python -m module args`` in ``cwd`` with environment ``env``; CompletedProcess (text)."""
    with tempfile.TemporaryDirectory() as tmp:
        out, err = os.path.join(tmp, "stdout"), os.path.join(tmp, "stderr")
        proc = _forkserver().Process(target=_child, args=(module, list(args), str(cwd), env, out, err))
        proc.start()
        proc.join(timeout)
        if proc.is_alive():
            proc.kill()
            proc.join()
            raise subprocess.TimeoutExpired([module, *args], timeout)
        with open(out, encoding="utf-8", errors="replace") as f_out, open(err, encoding="utf-8", errors="replace") as f_err:
            stdout, stderr = f_out.read(), f_err.read()
    return subprocess.CompletedProcess([sys.executable, "-m", module, *args], proc.exitcode, stdout, stderr)
