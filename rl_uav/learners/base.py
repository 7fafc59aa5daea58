"""The small interface every stage-2 learner implements (IQL, static; later DQN, GNN-AC).

The experiment loop is algorithm-agnostic: a collector steps B parallel episodes
with ``policy(td, explore=True)``, hands each batch ``[B, slots_per_batch]`` to
``update`` (so an online learner's next slot acts on the updated policy), calls
``set_progress`` with the episodes done at every episode boundary (for schedules),
checkpoints ``state_dict`` and evaluates with ``policy(td, explore=False)`` from
``eval_start()`` (or the experiment's fixed start when that is None).
A learner sees only the environment's observations and specs, never the channel.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase


@dataclass
class EnvInfo:
    """What a learner may know about its environment."""

    num_agents: int
    num_waypoints: int
    max_degree: int
    horizon: int
    deployment: torch.Tensor | None  # the condenser's static deployment, if any
    num_users: int = 0
    waypoint_position: torch.Tensor | None = None  # [M, 2] every waypoint of the graph / the area's side: the map
    neighbours: torch.Tensor | None = None  # [M, D] the graph's neighbour table (padded with the node itself) ...
    neighbour_mask: torch.Tensor | None = None  # ... [M, D] True where a move is real

    @cached_property
    def hops(self) -> torch.Tensor:
        """Fewest hops between every pair of waypoints ``[M, M]`` (computed when first read)."""
        if self.neighbours is None:
            raise ValueError("EnvInfo has no neighbour table, so no hop distances")
        from rl_uav.condensation.graph import fewest_hops

        return fewest_hops(self.neighbours, self.neighbour_mask)


class Learner(ABC):
    #: the dataclass of this learner's config (registered as ``algo/<name>_schema``)
    config_class: type

    def __init__(self, cfg, info: EnvInfo, seed: int):
        self.cfg, self.info = cfg, info
        self.rng = torch.Generator().manual_seed(int(seed))

    @abstractmethod
    def policy(self, td: TensorDictBase, explore: bool) -> TensorDictBase:
        """Write ``("agents", "action")`` into ``td`` (legal moves only) and return it."""

    def update(self, rollout: TensorDictBase) -> dict[str, float]:
        """Learn from a batch of transitions ``[B, T]``; returns scalars to log."""
        return {}

    def set_progress(self, episodes_done: int) -> dict[str, float]:
        """Advance schedules (e.g. epsilon); returns scalars to log."""
        return {}

    def eval_start(self) -> torch.Tensor | None:
        """Waypoints ``[N]`` that evaluation starts from, or None for the experiment's."""
        return None

    @property
    def trains(self) -> bool:
        return True

    def slots_per_batch(self, horizon: int) -> int:
        """Slots of the B parallel episodes in each batch handed to ``update`` (a divisor of
        the horizon): 1 for online learners, ``horizon`` for whole-episode learners."""
        return horizon

    def env_options(self) -> dict:
        """What the environment must compute for this learner (``GraphEnv`` keyword
        arguments: ``reward``, ``user_features``)."""
        return {"reward": getattr(self.cfg, "reward", "global")}

    def as_module(self, explore: bool) -> LearnerPolicy:
        """This learner's policy as a TensorDict module (for ``env.rollout`` and collectors)."""
        return LearnerPolicy(self, explore)

    #: keys of ``state_dict`` that only training reads: a resume with nothing left to train
    #: leaves them out of ``load_state_dict``
    training_only_state: tuple[str, ...] = ()

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {"rng": self.rng.get_state()}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.rng.set_state(state["rng"])


class ModuleLearner(Learner):
    """A learner whose policy *is* a TensorDict module (``as_module``), e.g. a network."""

    def policy(self, td: TensorDictBase, explore: bool) -> TensorDictBase:
        with torch.no_grad():
            return self.as_module(explore)(td)


def masked_greedy(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Argmax over legal actions (the first of equal maxima)."""
    return values.masked_fill(~mask, float("-inf")).argmax(-1)


def random_legal(mask: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """A uniformly random legal action per row of ``mask`` ``[..., D]``.

    It is ``torch.multinomial(mask.float(), 1)``'s own draw: for one sample, multinomial takes
    argmax(p / q) with one q ~ Exp(1) per entry. Written out, it skips multinomial's checks of
    its input (a third of its time here), and the same generator state gives the same moves
    and leaves the generator where multinomial leaves it (``test_learners``)."""
    return legal_draw(mask.float(), torch.empty(mask.shape).exponential_(1, generator=generator))


def legal_draw(p: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """The move of ``random_legal`` from the legal moves ``p`` (1. / 0.) and the Exp(1) draws ``q``."""
    return (p / q).argmax(-1)


class LearnerPolicy(TensorDictModuleBase):
    """Adapts ``Learner.policy`` to TorchRL's policy protocol."""

    in_keys = [("agents", "waypoint"), ("agents", "slot"), ("agents", "action_mask")]
    out_keys = [("agents", "action")]

    def __init__(self, learner: Learner, explore: bool):
        super().__init__()
        self.learner, self.explore = learner, explore

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self.learner.policy(tensordict, self.explore)


class RandomLegalPolicy(TensorDictModuleBase):
    """Uniformly random legal moves read from ``("agents", "action_mask")`` (seeded).

    Use it instead of a ``Collector``'s default random policy, whose copy of the
    action spec never sees the mask the environment updates.
    """

    in_keys = [("agents", "action_mask")]
    out_keys = [("agents", "action")]

    def __init__(self, seed: int = 0):
        super().__init__()
        self.rng = torch.Generator().manual_seed(int(seed))

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set(("agents", "action"), random_legal(tensordict.get(("agents", "action_mask")), self.rng))
        return tensordict


class OnDevice(TensorDictModuleBase):
    """Runs ``module`` on ``device`` for a CPU environment: inputs go there, the
    per-agent action (and everything the module wrote) comes back to the CPU."""

    def __init__(self, module: TensorDictModuleBase, device: torch.device):
        super().__init__()
        self.module, self.device = module, device
        self.in_keys, self.out_keys = list(module.in_keys), list(module.out_keys)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        out = self.module(tensordict.to(self.device))
        return tensordict.update(out.to(tensordict.device if tensordict.device is not None else "cpu"))


def on_device(module: TensorDictModuleBase, device: torch.device) -> TensorDictModuleBase:
    return module if device.type == "cpu" else OnDevice(module, device)
