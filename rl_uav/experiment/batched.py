"""Many runs in one process: jobs that differ only in their seeds trained as one batch.

``train_jobs(cfgs, outs)`` takes the configurations of jobs that differ only in ``seed``
and ``scenario.seed`` (what ``hydra/launcher=batched`` groups) and trains them in this
process: the jobs at the same episode (after a resume) form one batch, R runs stepped as
the ``[R * B]`` rows of one env (``RunsGraphEnv`` for one scenario, ``StackedRunsEnv`` for
several) by one batch-of-runs learner (``IQLRuns``; ``ReplayRuns`` for DQN and VDN). Each run gets what its separate job would write
while training: its TensorBoard scalars in its own run dir, its own checkpoint
(``checkpoints/last.pt``, the separate job's format: a separate ``train.resume`` can
continue it) at the same episodes. Each run's final state is then handed over
(``checkpoints.hand_over``) to the job itself, which the launcher runs next in the same
process: it finds its training done, evaluates, and writes results.json and its
figures exactly as the separate job (``rl_uav.train``) does.

A tabular run is bit-identical to the separate job: the arithmetic is batched, the random draws
are made run by run from generators seeded as the separate job's (see
``rl_uav.envs.runs`` and ``rl_uav.learners.iql_runs``); a replay learner's run follows its
separate job's arithmetic up to the order of the batched matmuls' sums
(``rl_uav.learners.replay_runs``). Scenario seeds stack into the same
batch (``StackedRunsEnv``: each scenario's physics on its own users and graph, the graphs
padded to the largest) when their scenarios have as many users (and, for a learner that sees
the users' features, graphs of as many moves per waypoint); else each such group is a
batch of its own, in the same process.
``train_seconds`` of a batched run is its share (1 / R) of the batch's training time.
"""

from __future__ import annotations

import json
import logging
import time
from collections import defaultdict
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.collectors import Collector
from tqdm import tqdm

from rl_uav import progress as progress_bars  # quiet where stderr is no terminal (logs, CI, pipes)
from rl_uav.envs.runs import RunsGraphEnv, StackedRunsEnv
from rl_uav.experiment import runlock
from rl_uav.experiment.checkpoints import CHECKPOINT, fingerprint, hand_over, save_checkpoint
from rl_uav.experiment.cli import typed
from rl_uav.experiment.configs import LoggerConfig, TrainConfig
from rl_uav.experiment.loop import Interrupted, StopRequest
from rl_uav.experiment.training import Task, finished_results, resume_state_for
from rl_uav.learners.iql_runs import IQLRuns
from rl_uav.learners.replay_runs import DQNRuns, ReplayRuns, VDNRuns


#: the learners that train as a batch of runs: ``algo.name`` -> the batch-of-runs class
BATCHED = {"iql": IQLRuns, "dqn": DQNRuns, "vdn": VDNRuns}
log_ = logging.getLogger("rl_uav.batched")


def not_batched_because(cfg: DictConfig) -> str | None:
    """Why this job's scheme cannot train in a batch of runs (None when it can)."""
    algo = OmegaConf.select(cfg, "algo.name")
    if algo not in BATCHED:
        return f"algo {algo} has no batch-of-runs learner (batched: {', '.join(BATCHED)})"
    if OmegaConf.select(cfg, "algo.device", default="cpu") != "cpu":
        return f"algo.device={OmegaConf.select(cfg, 'algo.device')} (a batch of runs trains on the CPU)"
    if OmegaConf.select(cfg, "scenario.resample") == "episode":
        return "scenario.resample=episode draws a layout per episode from each env's stream"
    resume = OmegaConf.select(cfg, "train.resume")
    if resume not in (None, "", "auto"):
        return f"train.resume={resume} names one checkpoint (batched: null or auto)"
    return None


def seeded_global_state(seed: int) -> dict[str, torch.Tensor]:
    """The process-wide RNG state right after ``torch.manual_seed(seed)``: what a separate
    job's checkpoint holds (its training loop draws nothing from the process's stream)."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed))
        return {"torch": torch.get_rng_state()}


def batch_key(cfg: DictConfig, episodes: int) -> str:
    """Jobs of one batch share everything but ``seed`` and ``scenario.seed``, and start at the
    same episode; runs of another scenario share the batch when they have as many users."""
    keep = {k: v for k, v in OmegaConf.to_container(cfg, resolve=True).items() if k != "seed"}
    scenario = dict(keep.get("scenario") or {})
    scenario.pop("seed", None)
    keep["scenario"] = scenario
    return json.dumps([keep, episodes], sort_keys=True, default=str)


def train_jobs(cfgs: list[DictConfig], outs: list[Path], log=log_.info) -> int:
    """Train the jobs ``cfgs`` (run dirs ``outs``) as batches of runs; returns the runs trained.

    Jobs already finished (``train.resume=auto`` and a results.json of theirs) are left out,
    as the job itself would skip them; a job with a checkpoint of its own resumes from it."""
    from rl_uav.errors import check_seed

    batches: dict[str, list] = defaultdict(list)
    for cfg, out in zip(cfgs, outs):
        reason = not_batched_because(cfg)
        if reason is not None:
            raise ValueError(f"train_jobs: {reason}")
        check_seed(cfg.seed)
        # the job's folder lock, as its separate job takes it: a live run there (another
        # process training the same job) is refused in one line, not trained twice
        if runlock.acquire(out) and not OmegaConf.select(cfg, "train.resume"):
            runlock.refuse_stale(out)  # only a resume continues what a killed run left
        if finished_results(cfg, out) is not None:
            continue
        state = resume_state_for(cfg, out, log=log)
        batches[batch_key(cfg, int(state["episodes"]) if state else 0)].append((cfg, out, state))
    trained = 0
    for members in batches.values():
        by_scenario: dict[int, list] = defaultdict(list)
        for member in members:
            by_scenario[int(member[0].scenario.seed)].append(member)
        stacks: dict[tuple, list] = defaultdict(list)  # scenarios with as many users stack into one batch
        # a learner whose network reads every move also needs as many moves per waypoint in
        # every scenario of its batch (its input size)
        by_moves = BATCHED[members[0][0].algo.name].stacks_by_moves
        for _, part in sorted(by_scenario.items()):
            task = Task.from_config(part[0][0], log=log)
            stacks[(task.scenario.num_users, task.graph.max_degree if by_moves else None)].append((task, part))
        for stack in stacks.values():
            trained += train_stack(stack, log)
    return trained


def train_stack(stack: list[tuple[Task, list]], log=log_.info) -> int:
    """Train one batch: ``stack`` holds, per scenario, its task and its jobs (config, run dir,
    resume state); each scenario's runs are one part of the env (a ``RunsGraphEnv``)."""
    members = [m for _, part in stack for m in part]  # row order: scenario seeds, then learning seeds
    cfg0 = members[0][0]
    algo_cfg = typed(cfg0.algo, "algo")
    tc: TrainConfig = OmegaConf.to_object(cfg0.train).validate()
    seeds = [int(c.seed) for c, _, _ in members]
    learner = BATCHED[algo_cfg.name](algo_cfg, [task.env_info() for task, part in stack for _ in part], seeds)
    parts = [RunsGraphEnv(task.graph, task.scenario, task.channel, tc.num_envs, [int(c.seed) for c, _, _ in part], **learner.env_options())
             for task, part in stack]
    env = parts[0] if len(parts) == 1 else StackedRunsEnv(parts)
    log(f"batched: {len(members)} runs of {cfg0.get('scheme') or cfg0.algo.name} (scenario seeds "
        f"{sorted({int(c.scenario.seed) for c, _, _ in members})}, seeds {sorted(set(seeds))}) in one batch")
    finals = train_batch(learner, env, tc, [c for c, _, _ in members], [o for _, o, _ in members], [s for _, _, s in members], log)
    for (_, out, _), state in zip(members, finals):
        hand_over(out, state)
    return len(members)


def train_batch(learner: IQLRuns | ReplayRuns, env: RunsGraphEnv | StackedRunsEnv, tc: TrainConfig, cfgs: list[DictConfig], outs: list[Path],
                resume_states: list[dict | None], log=log_.info) -> list[dict]:
    """``rl_uav.experiment.loop.train`` for R runs at once; returns each run's final checkpoint.

    Per run, the same scalars at the same steps, the same checkpoints at the same episodes as
    the separate run's loop (the bookkeeping reads each run's rows; the learning is batched)."""
    from torchrl.record.loggers import TensorboardLogger

    runs, rows = env.runs, env.runs_batch
    lc: LoggerConfig = OmegaConf.to_object(cfgs[0].logger).validate()
    loggers = [TensorboardLogger(exp_name=lc.exp_name, log_dir=str(out)) for out in outs]
    prints = [fingerprint(c) for c in cfgs]
    own_global = hasattr(learner, "global_rng_state")  # a learner drawing from the process's stream keeps one per run
    global_states = [seeded_global_state(int(c.seed)) for c in cfgs]
    horizon = env.horizon
    slots = learner.slots_per_batch(horizon)
    collector = Collector(env, learner.as_module(explore=True), frames_per_batch=runs * rows * slots, total_frames=-1,
                          auto_register_policy_transforms=False)
    episodes, train_seconds = 0, [0.0] * runs
    if resume_states[0] is not None:  # every run of a batch is at the same episode (batch_key)
        for r, state in enumerate(resume_states):
            learner.load_run_state_dict(r, state["learner"])
            env.generators[r].set_state(state["env_rng"])
            if own_global:
                learner.load_global_rng_state(r, state["global_rng"])
            train_seconds[r] = float(state["train_seconds"])
        episodes = int(resume_states[0]["episodes"])
        collector.reset()
    finals: list[dict] = [dict(s) for s in resume_states] if resume_states[0] is not None else [None] * runs

    def checkpoint():
        for r in range(runs):
            finals[r] = {"learner": learner.run_state_dict(r), "env_rng": env.generators[r].get_state(),
                         "global_rng": learner.global_rng_state(r) if own_global else global_states[r], "episodes": episodes, "train_seconds": train_seconds[r],
                         "fingerprint": prints[r]}
            save_checkpoint(outs[r] / CHECKPOINT, finals[r])

    budget = tc.episodes
    last_ckpt = episodes // tc.checkpoint_every
    bar = tqdm(total=budget, initial=min(episodes, budget), unit="ep", disable=not tc.progress or not progress_bars.enabled(), dynamic_ncols=True)
    sums, slot_in_episode, t_episode = [defaultdict(float) for _ in range(runs)], 0, 0.0
    schedule = learner.set_progress(episodes)
    batches = iter(collector)
    with StopRequest() as stop, bar:
        while episodes < budget:
            t0 = time.perf_counter()
            batch = next(batches)  # [R * B, slots]
            stats = learner.update(batch)
            t_episode += time.perf_counter() - t0
            nxt = batch.get("next")
            # each run's scalars from its own rows [B, slots, ...], reduced as the separate loop
            # reduces them, for all runs at once
            per_run = {"reward": nxt.get(("agents", "reward")).mean(-2), "total_mbps": nxt.get("total_mbps"),
                       "priority_mbps": nxt.get("priority_mbps")}
            for k, v in per_run.items():
                values = v.reshape(runs, rows, *v.shape[1:]).sum(2).flatten(1).mean(1).tolist()
                for r in range(runs):
                    sums[r][k] += values[r]
            for k, v in stats.items():
                for r in range(runs):
                    sums[r][k] += v[r] * slots
            slot_in_episode += slots
            if slot_in_episode < horizon:
                continue
            episodes += rows
            share = t_episode / runs  # each run's share of the batch's time
            for r in range(runs):
                train_seconds[r] += share
                scalars = {f"train/{k}": v / horizon for k, v in sums[r].items()}
                scalars.update({f"train/{k}": v[r] for k, v in schedule.items()})
                scalars["train/episode_seconds"] = share / rows
                for k, v in scalars.items():
                    loggers[r].log_scalar(k, v, step=episodes)
            bar.update(rows)
            sums, slot_in_episode, t_episode = [defaultdict(float) for _ in range(runs)], 0, 0.0
            schedule = learner.set_progress(episodes)
            if episodes // tc.checkpoint_every > last_ckpt or episodes >= budget or stop.requested:
                last_ckpt = episodes // tc.checkpoint_every
                checkpoint()
            collector.reset()
            if stop.requested:
                bar.close()
                for lg in loggers:
                    lg.experiment.flush()
                log(f"stopped at episode {episodes}: checkpoints in {', '.join(str(o) for o in outs)}; continue with train.resume=auto")
                raise Interrupted(stop.exit_status)
    collector.shutdown()
    for lg in loggers:
        lg.experiment.close()
    if finals[0] is None:  # nothing was trained (episodes=0): the runs' states as they start
        checkpoint()
    return finals
