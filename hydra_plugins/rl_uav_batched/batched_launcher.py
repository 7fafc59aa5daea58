"""``hydra/launcher=batched``: a sweep's jobs that differ only in their seeds, in one process.

    python -m rl_uav.train -m hydra/launcher=batched +experiment=ra_qagc seed=0,1,2,3,4 scenario.seed=0,1,2

The jobs whose overrides are the same but for ``seed`` and ``scenario.seed`` form a group;
a group whose scheme trains as a batch of runs (``rl_uav.experiment.batched.BATCHED``) is
trained first, in this process, by ``rl_uav.experiment.batched.train_jobs`` (its runs'
checkpoints and TensorBoard scalars land in their own job dirs). Then every job runs, in
order, exactly as the basic launcher runs it (``run_job``: ``.hydra/``, the job's log,
results.json, figures): a trained job finds its training done and only evaluates. A
scheme that cannot be batched runs job by job, with one line saying why. With
``train.resume=auto`` a rerun after a kill resumes every run from its own checkpoint.
"""

import copy
import logging
import os
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from hydra.core.utils import JobReturn, configure_log, filter_overrides, run_job, setup_globals
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, OmegaConf, open_dict, read_write

from rl_uav.experiment.preflight import PLAIN_SEED  # a seed override applied to a copy of the group's composed config

log = logging.getLogger(__name__)

#: the overrides a group's jobs may differ in
SEED_KEYS = ("seed", "scenario.seed")


@dataclass
class BatchedLauncherConf:
    _target_: str = "hydra_plugins.rl_uav_batched.batched_launcher.BatchedLauncher"


ConfigStore.instance().store(group="hydra/launcher", name="batched", node=BatchedLauncherConf, provider="rl_uav")


def override_key(override: str) -> str:
    """``seed`` of ``seed=3``, ``+seed=3`` or ``++seed=3``."""
    return override.split("=", 1)[0].lstrip("+~")


def group_key(overrides: Sequence[str]) -> Tuple[str, ...]:
    return tuple(sorted(o for o in overrides if override_key(o) not in SEED_KEYS))


class GroupComposer:
    """Hydra's ``load_sweep_config`` for a sweep's jobs, composed once per group.

    The jobs of a group differ only in ``seed=<int>`` and ``scenario.seed=<int>``: plain values,
    no config-group choice, so their composed configs differ in those two values and in the
    overrides' bookkeeping (``hydra.overrides.task``, ``hydra.job.override_dirname``). The first
    job of a group is composed by Hydra; every other is a copy of it with those fields set as
    Hydra sets them (a test checks the copy equals Hydra's own composition, key for key). Hydra's
    sweeper composes every job once to validate the batch and the launcher again to run it, 0.4 s
    a composition: a batch of R jobs cost 2R of them, and now one per group."""

    def __init__(self, compose) -> None:
        self.compose = compose  # the config loader's own load_sweep_config
        self.composed: Dict[tuple, DictConfig] = {}  # (master config, overrides) -> its config
        self.firsts: Dict[tuple, Tuple[str, ...]] = {}  # (master config, group key) -> its first job's overrides

    def __call__(self, master_config: DictConfig, sweep_overrides: List[str]) -> DictConfig:
        overrides = tuple(sweep_overrides)
        key = (id(master_config), overrides)
        if key not in self.composed:
            first = self.firsts.setdefault((id(master_config), group_key(overrides)), overrides)
            copied = None if first == overrides else self.seeded_copy(self.composed[(id(master_config), first)], first, overrides)
            self.composed[key] = copied if copied is not None else self.compose(master_config, list(overrides))
        return copy.deepcopy(self.composed[key])  # the caller may change it

    @staticmethod
    def seeded_copy(config: DictConfig, first: Tuple[str, ...], overrides: Tuple[str, ...]) -> Optional[DictConfig]:
        """``config`` (composed for ``first``) as Hydra composes it for ``overrides``, or None
        unless the two differ only in plain integer seed overrides at the same places."""
        from hydra._internal.config_loader_impl import get_overrides_dirname
        from hydra.core.override_parser.overrides_parser import OverridesParser

        if len(first) != len(overrides):
            return None
        values, replaced = {}, {}
        for was, now in zip(first, overrides):
            if was == now:
                continue
            a, b = PLAIN_SEED.match(was), PLAIN_SEED.match(now)
            if a is None or b is None or a.group(1) != b.group(1):
                return None
            values[b.group(1)], replaced[was] = int(b.group(2)), now
        out = copy.deepcopy(config)
        with read_write(out), open_dict(out):
            for key, value in values.items():
                OmegaConf.update(out, key, value, merge=True)
            task = [replaced.get(o, o) for o in OmegaConf.to_container(out.hydra.overrides.task)]
            out.hydra.overrides.task = task
            names = out.hydra.job.config.override_dirname
            out.hydra.job.override_dirname = get_overrides_dirname(
                overrides=OverridesParser.create().parse_overrides(task), kv_sep=names.kv_sep,
                item_sep=names.item_sep, exclude_keys=list(names.exclude_keys))
        return out


class BatchedLauncher(Launcher):
    def __init__(self) -> None:
        super().__init__()
        self.config: Optional[DictConfig] = None
        self.task_function: Optional[TaskFunction] = None
        self.hydra_context: Optional[HydraContext] = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        self.config, self.hydra_context, self.task_function = config, hydra_context, task_function
        # the sweeper validates the batch through the same config loader: it composes once per group too
        loader = hydra_context.config_loader
        if not isinstance(loader.load_sweep_config, GroupComposer):
            loader.load_sweep_config = GroupComposer(loader.load_sweep_config)

    def sweep_config(self, overrides: Sequence[str], idx: int) -> DictConfig:
        """The job's full config, as the basic launcher makes it."""
        sweep_config = self.hydra_context.config_loader.load_sweep_config(self.config, list(overrides))
        with open_dict(sweep_config):
            sweep_config.hydra.job.id = idx
            sweep_config.hydra.job.num = idx
        return sweep_config

    @staticmethod
    def job_dir_and_config(sweep_config: DictConfig) -> Tuple[Path, DictConfig]:
        """The job's output dir (as ``run_job`` computes it) and the config its task function gets."""
        HydraConfig.instance().set_config(sweep_config)
        out = Path(os.path.abspath(os.path.join(str(OmegaConf.select(sweep_config, "hydra.sweep.dir")),
                                                str(OmegaConf.select(sweep_config, "hydra.sweep.subdir")))))
        task_cfg = copy.deepcopy(sweep_config)
        with read_write(task_cfg), open_dict(task_cfg):
            del task_cfg["hydra"]
        return out, task_cfg

    def train_group(self, jobs: List[Tuple[int, Sequence[str]]], sweep_configs: Dict[int, DictConfig]) -> None:
        """Train one group's jobs as batches of runs, or say why they run one by one."""
        from rl_uav.errors import ConfigError
        from rl_uav.experiment.batched import not_batched_because, train_jobs

        outs, cfgs = [], []
        for idx, _ in jobs:
            sweep_config = copy.deepcopy(sweep_configs[idx])
            if sweep_config.hydra.job.get("chdir"):
                log.info("batched: hydra.job.chdir=true: %d jobs run one by one", len(jobs))
                return
            out, cfg = self.job_dir_and_config(sweep_config)
            outs.append(out)
            cfgs.append(cfg)
        reason = not_batched_because(cfgs[0])
        if reason is not None:
            log.info("batched: %d jobs of %s run one by one: %s", len(jobs), cfgs[0].get("scheme") or OmegaConf.select(cfgs[0], "algo.name"), reason)
            return
        try:
            train_jobs(cfgs, outs, log=log.info)
        except ConfigError as e:  # bad input: each job reports it itself, in one line, when it runs
            log.info("batched: not trained as a batch (%s); the jobs run one by one", e)

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        setup_globals()
        assert self.hydra_context is not None and self.config is not None and self.task_function is not None
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        Path(str(self.config.hydra.sweep.dir)).mkdir(parents=True, exist_ok=True)
        jobs = [(initial_job_idx + i, list(o)) for i, o in enumerate(job_overrides)]
        groups: Dict[Tuple[str, ...], list] = defaultdict(list)
        for job in jobs:
            groups[group_key(job[1])].append(job)
        log.info("Launching %d jobs in %d groups (batched over seed, scenario.seed)", len(jobs), len(groups))
        sweep_configs = {idx: self.sweep_config(overrides, idx) for idx, overrides in jobs}  # composed once
        for members in groups.values():
            if len(members) > 1:
                self.train_group(members, sweep_configs)
                configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        runs = []
        for idx, overrides in jobs:
            log.info("\t#%d : %s", idx, " ".join(filter_overrides(overrides)))
            ret = run_job(hydra_context=self.hydra_context, task_function=self.task_function, config=sweep_configs.pop(idx),
                          job_dir_key="hydra.sweep.dir", job_subdir_key="hydra.sweep.subdir")
            runs.append(ret)
            configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        return runs
