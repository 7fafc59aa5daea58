"""What the two replay-based value learners (``dqn``, ``vdn``) share: the online loop.

One slot of B environments per batch goes into the replay buffer (``transitions``:
features computed once, the team reward at the root, the horizon terminal; with
``n_step`` > 1 as n-step transitions, ``n_step_transition``); every
``update_every`` slots, after ``warmup_slots``, ``updates_per_round`` gradient steps on
``batch_size`` samples, each followed by the soft target update; epsilon falls linearly
per episode. Subclasses build ``features``, ``buffer`` and ``egreedy``, name
``state_keys`` and ``action_key``, list their ``trained_modules`` (the TensorDictModules
that hold parameters) and build ``loss``, ``target_update`` and ``optimiser`` over them in
``make_loss()``: a batch of runs (``rl_uav.learners.replay_runs``) stacks those modules and
calls ``make_loss()`` again.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase

from rl_uav.errors import ConfigError, check_choice, check_finite_fields, check_range
from rl_uav.learners.base import ModuleLearner


class ReplayLearner(ModuleLearner):
    def __init__(self, cfg, info, seed: int):
        super().__init__(cfg, info, seed)
        self.slots_seen = 0
        self.epsilon = cfg.eps_start
        self.pending: list[TensorDictBase] = []  # the last n_step - 1 one-step transitions, oldest first

    @property
    def bootstrap_gamma(self) -> float:
        """The discount of the bootstrapped value: gamma^n after n rewards (the loss's TD(0) gamma)."""
        return self.cfg.gamma**self.cfg.n_step

    def slots_per_batch(self, horizon: int) -> int:
        return 1

    def env_options(self) -> dict:
        return {"user_features": True}

    def set_progress(self, episodes_done: int) -> dict[str, float]:
        c = self.cfg
        frac = min(1.0, episodes_done / c.eps_decay_episodes)
        self.epsilon = c.eps_start + frac * (c.eps_end - c.eps_start)
        self.egreedy.eps.fill_(self.epsilon)  # the schedule is ours (per episode), not EGreedy's per-frame one
        return {"epsilon": self.epsilon}

    #: set by subclasses: the module writing the features from the observations, the
    #: features and mask a state is stored as, and the action key
    features: object
    state_keys: list
    action_key: object

    @property
    def trained_modules(self) -> list:
        """The TensorDictModules whose inner modules hold the trained parameters."""
        raise NotImplementedError

    def make_loss(self) -> None:
        """Build ``loss``, ``target_update`` and ``optimiser`` over ``trained_modules``."""
        raise NotImplementedError

    def transitions(self, batch: TensorDictBase) -> TensorDictBase:
        """What the replay buffer stores of a batch ``[B, 1]``, flattened: the state's features
        (computed once here, not in every pass of every update), the action, the shared reward
        at the root, scaled, and the horizon as a terminal state: these learners see the slot,
        so there is no future past it to bootstrap from."""
        nxt = batch.get("next")
        nxt.set("reward", nxt.get(("agents", "reward"))[..., 0, :] * self.cfg.reward_scale)
        nxt.set("terminated", nxt.get("terminated") | nxt.get("done"))
        with torch.no_grad():
            self.features(nxt)
            if self.state_keys[0] not in batch.keys(True):  # (acting wrote them already)
                self.features(batch)
        nested = [("next", *((k,) if isinstance(k, str) else k)) for k in self.state_keys]
        keys = [self.action_key, *self.state_keys, *nested, ("next", "reward"), ("next", "done"), ("next", "terminated")]
        return batch.select(*keys).reshape(-1)

    def n_step_transition(self, step: TensorDictBase) -> TensorDictBase | None:
        """The n-step transition of the oldest pending slot, once ``n_step`` slots are pending
        (None before). Its reward is sum_k gamma^k r_k over the n slots, cut after the first
        that ends its episode; its next state is the one n slots on, or that terminal one
        (where the loss bootstraps nothing: the horizon is terminal). A transition reaches
        the buffer n - 1 slots after it happened; the pending slots are in the checkpoint,
        so a resumed run stores the same transitions."""
        self.pending.append(step.clone())  # (its own memory: the collector's batch may be reused)
        if len(self.pending) < self.cfg.n_step:
            return None
        first = self.pending.pop(0)
        nxt = first.get("next")
        reward = nxt.get("reward").clone()
        alive = ~nxt.get("done").reshape(-1)  # [B]: no episode end yet in this environment's window
        for k, later in enumerate(self.pending, start=1):
            later_next = later.get("next")
            reward = reward + self.cfg.gamma**k * alive.unsqueeze(-1) * later_next.get("reward")
            nxt = later_next.where(alive, nxt)
            alive = alive & ~later_next.get("done").reshape(-1)
        nxt.set("reward", reward)
        first.set("next", nxt)
        return first

    def store(self, transitions: TensorDictBase) -> None:
        """Into the replay buffer: one-step transitions, or the n-step ones once ready."""
        if self.cfg.n_step > 1:
            transitions = self.n_step_transition(transitions)
        if transitions is not None:
            self.buffer.extend(transitions)

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        c = self.cfg
        self.store(self.transitions(batch))
        self.slots_seen += 1
        if not updates_due(c, self.slots_seen):
            return {}
        stats = {"loss": 0.0, "grad_norm": 0.0}
        for _ in range(c.updates_per_round):
            sample = self.buffer.sample().to(self.device)
            loss = self.loss(sample)["loss"]
            self.optimiser.zero_grad()
            loss.backward()
            grad_norm = torch.nn.utils.clip_grad_norm_(self.loss.parameters(), c.grad_clip)
            self.optimiser.step()
            self.target_update.step()
            stats["loss"] += float(loss.detach()) / c.updates_per_round
            stats["grad_norm"] += float(grad_norm) / c.updates_per_round
        return stats

    def state_dict(self) -> dict:
        return {
            **super().state_dict(),
            "loss": self.loss.state_dict(),  # online and target parameters
            "optimiser": self.optimiser.state_dict(),
            "buffer": self.buffer.state_dict(),
            "slots_seen": torch.tensor(self.slots_seen),
            "epsilon": torch.tensor(self.epsilon, dtype=torch.float64),
            "pending": torch.stack(self.pending).state_dict() if self.pending else {},
        }

    training_only_state = ("buffer",)

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.loss.load_state_dict(state["loss"])
        self.optimiser.load_state_dict(state["optimiser"])
        if "buffer" in state:  # (left out when the run is only scored again)
            self.buffer.load_state_dict(state["buffer"])
        self.slots_seen = int(state["slots_seen"])
        self.epsilon = float(state["epsilon"])
        self.egreedy.eps.fill_(self.epsilon)
        pending = state.get("pending") or {}
        self.pending = list(TensorDict().load_state_dict(pending, strict=False).clone().unbind(0)) if pending else []


def updates_due(cfg, slots_seen: int) -> bool:
    """Whether slot ``slots_seen`` (counted from 1) is followed by a round of gradient steps:
    past the warm-up, every ``update_every`` slots."""
    return not (slots_seen <= cfg.warmup_slots or cfg.updates_per_round == 0 or slots_seen % cfg.update_every)


def check_replay_fields(cfg, prefix: str) -> None:
    """The checks of the fields every replay learner's config has (one line per bad value)."""
    check_finite_fields(cfg, prefix)
    check_range(f"{prefix}.hidden", cfg.hidden, 1, 65536)
    check_range(f"{prefix}.layers", cfg.layers, 1, 16)
    check_range(f"{prefix}.lr", cfg.lr, 0, 1, lo_open=True)
    check_range(f"{prefix}.gamma", cfg.gamma, 0, 1)
    check_range(f"{prefix}.n_step", cfg.n_step, 1, 100)
    check_range(f"{prefix}.batch_size", cfg.batch_size, 1, 1_000_000)
    check_range(f"{prefix}.buffer_size", cfg.buffer_size, cfg.batch_size, 100_000_000)
    check_range(f"{prefix}.warmup_slots", cfg.warmup_slots, 0, 10**9)
    check_range(f"{prefix}.update_every", cfg.update_every, 1, 10**6)
    check_range(f"{prefix}.updates_per_round", cfg.updates_per_round, 0, 1000)
    check_range(f"{prefix}.tau", cfg.tau, 0, 1, lo_open=True)
    check_range(f"{prefix}.eps_start", cfg.eps_start, 0, 1)
    check_range(f"{prefix}.eps_end", cfg.eps_end, 0, cfg.eps_start)
    check_range(f"{prefix}.eps_decay_episodes", cfg.eps_decay_episodes, 1, 10**9)
    check_range(f"{prefix}.reward_scale", cfg.reward_scale, 0, None, lo_open=True)
    check_range(f"{prefix}.grad_clip", cfg.grad_clip, 0, None, lo_open=True)
    check_choice(f"{prefix}.device", cfg.device, ["cpu", "cuda"])
    if cfg.device == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"{prefix}.device", "is cuda, but torch sees no CUDA device here: use algo.device=cpu")
