"""A finished job rebuilt from its folder: the probes and diagnostics of ``experiments/studies/`` start here.

A job folder is one ``python -m rl_uav.train`` run: ``.hydra/overrides.yaml`` (what was asked),
``checkpoints/last.pt`` (what it learnt). ``rebuild_run`` composes the job's configuration again
from its overrides, so it gets the same scenario, graph (from the stage-1 cache when present) and a
fresh learner of the job's config; the caller loads the checkpoint if it wants the trained weights.
"""

from __future__ import annotations

from pathlib import Path

import yaml


def rebuild_run(job: Path):
    """(config, task, fresh learner) of a job folder, composed from its ``.hydra/overrides.yaml``: any learner."""
    from hydra import compose, initialize_config_module

    from rl_uav.experiment.cli import typed
    from rl_uav.experiment.configs import register
    from rl_uav.experiment.training import Task
    from rl_uav.learners import LEARNERS

    job = Path(job)
    register()  # the config schemas (idempotent)
    with initialize_config_module("rl_uav.conf", version_base="1.3"):
        cfg = compose("train", overrides=yaml.safe_load((job / ".hydra" / "overrides.yaml").read_text()))
    task = Task.from_config(cfg)
    return cfg, task, LEARNERS[cfg.algo.name](typed(cfg.algo, "algo"), task.env_info(), int(cfg.seed))
