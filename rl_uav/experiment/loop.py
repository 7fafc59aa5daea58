"""The training loop, the same for every learner.

A TorchRL ``Collector`` steps B parallel episodes; the learner says how many slots
each batch holds (``Learner.slots_per_batch``: one slot for online learners such as
IQL as Algorithm 1, a whole episode for on-policy learners) and learns from every
batch in ``update``. Episodes of one batch run in lockstep (the horizon is fixed),
so episode boundaries are the same for all B: there the loop advances the
learner's schedules, logs, checkpoints and resets the collector.

Exactness of resume: the checkpoint is written at an episode boundary, with the
env's and the process's RNG states, and the collector is reset right after it on
both paths (the uninterrupted run and the resumed one), so the start waypoints
of the next episodes are drawn from the same stream either way.
"""

from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

from torchrl.collectors import Collector
from tqdm import tqdm

from rl_uav import progress as progress_bars  # quiet where stderr is no terminal (logs, CI, pipes)
from rl_uav.signals import StopRequest
from rl_uav.experiment.checkpoints import global_rng_state, restore_global_rng, save_checkpoint
from rl_uav.experiment.configs import TrainConfig
from rl_uav.learners import Learner


@dataclass
class Progress:
    episodes: int = 0
    train_seconds: float = 0.0


class Interrupted(SystemExit):
    """The loop stopped on request after writing its checkpoint."""


def train(
    learner: Learner, env, tc: TrainConfig, logger=None, ckpt: Path | None = None, fingerprint: str = "",
    resume_state: dict | None = None, log=print,
) -> Progress:
    """Train ``learner`` on ``env`` for ``tc.episodes`` episodes (none for learners that do not train).

    ``logger`` (a TorchRL logger) and ``ckpt`` (the checkpoint path) are optional, for
    experiments that only need the trained learner.
    """
    progress = Progress()
    horizon = env.horizon
    slots = learner.slots_per_batch(horizon)
    if horizon % slots:
        raise ValueError(f"{type(learner).__name__}.slots_per_batch must divide the horizon {horizon}")
    collector = Collector(
        env, learner.as_module(explore=True), frames_per_batch=env.batch_size[0] * slots, total_frames=-1,
        auto_register_policy_transforms=False,
    )
    if resume_state is not None:
        state = resume_state["learner"]
        if int(resume_state["episodes"]) >= (tc.episodes if learner.trains else 0):
            # nothing left to train (a finished run scored again): what only training reads, a
            # replay buffer (6.7 GB at N = 20), is not copied in
            state = {k: v for k, v in state.items() if k not in learner.training_only_state}
        learner.load_state_dict(state)
        env.rng.set_state(resume_state["env_rng"])
        restore_global_rng(resume_state["global_rng"])
        progress = Progress(int(resume_state["episodes"]), float(resume_state["train_seconds"]))
        collector.reset()

    def checkpoint():
        if ckpt is None:
            return
        save_checkpoint(ckpt, {
            "learner": learner.state_dict(), "env_rng": env.rng.get_state(), "global_rng": global_rng_state(),
            "episodes": progress.episodes, "train_seconds": progress.train_seconds, "fingerprint": fingerprint,
        })

    budget = tc.episodes if learner.trains else 0
    last_ckpt = progress.episodes // tc.checkpoint_every
    bar = tqdm(total=budget, initial=min(progress.episodes, budget), unit="ep", disable=not tc.progress or not progress_bars.enabled() or budget == 0, dynamic_ncols=True)
    sums, slot_in_episode, t_episode = defaultdict(float), 0, 0.0
    schedule = learner.set_progress(progress.episodes)
    batches = iter(collector)
    with StopRequest() as stop, bar:
        while progress.episodes < budget:
            t0 = time.perf_counter()
            batch = next(batches)  # [B, slots]
            stats = learner.update(batch)
            t_episode += time.perf_counter() - t0
            nxt = batch.get("next")
            sums["reward"] += float(nxt.get(("agents", "reward")).mean(-2).sum(1).mean())
            sums["total_mbps"] += float(nxt.get("total_mbps").sum(1).mean())
            sums["priority_mbps"] += float(nxt.get("priority_mbps").sum(1).mean())
            for k, v in stats.items():
                sums[k] += v * slots
            slot_in_episode += slots
            if slot_in_episode < horizon:
                continue
            # episode boundary: every one of the B episodes has ended
            progress.episodes += env.batch_size[0]
            progress.train_seconds += t_episode
            scalars = {f"train/{k}": v / horizon for k, v in sums.items()}
            scalars.update({f"train/{k}": v for k, v in schedule.items()})
            scalars["train/episode_seconds"] = t_episode / env.batch_size[0]
            for k, v in scalars.items():
                if logger is not None:
                    logger.log_scalar(k, v, step=progress.episodes)
            bar.update(env.batch_size[0])
            bar.set_postfix(reward=f"{scalars['train/reward']:.1f}", total=f"{scalars['train/total_mbps']:.1f}")
            sums, slot_in_episode, t_episode = defaultdict(float), 0, 0.0
            schedule = learner.set_progress(progress.episodes)
            if progress.episodes // tc.checkpoint_every > last_ckpt or progress.episodes >= budget or stop.requested:
                last_ckpt = progress.episodes // tc.checkpoint_every
                checkpoint()
            collector.reset()
            if stop.requested:
                bar.close()
                if logger is not None:
                    logger.experiment.flush()
                log(f"stopped at episode {progress.episodes}: checkpoint {ckpt}; continue with train.resume={ckpt}")
                raise Interrupted(stop.exit_status)
    collector.shutdown()
    if budget == 0:
        checkpoint()
    return progress
