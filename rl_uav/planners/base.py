"""The planner interface: a model-based policy that the experiment runs like a learner.

A planner is constructed with the whole task (users, channel, graph), because knowing
the model is what makes it a yardstick; it does not train (``trains`` is False), and
it is scored by the same greedy rollouts, fixed starts and fading draws as every
learner. Its decisions use the mean channel only, so they are the same in every
fading draw.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from rl_uav.learners.base import Learner
from rl_uav.planners.utility import SlotUtility, planning_city, shared_utility, tensor_digest


class Planner(Learner):
    #: False: the planner may jump anywhere (the oracle); the experiment then runs it on
    #: the same waypoints with every pair connected
    hop_limited = True
    #: True: the decisions depend on the task, the config and the state only, never on the run's
    #: seed (the built-in model-based planners). The runs of one process that plan on the same
    #: task (a batched multirun's learning seeds) then share their searches and decisions, made
    #: once: the same moves each run would make alone, since each run meets the same states
    #: (the fixed starts, the same decisions) and only its fading draws differ. A plug-in
    #: planner that draws from its seed leaves it False.
    seed_free = False

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        # a subclass (a plug-in's NoisyTracker(Tracker) drawing from its seed) is seed-free only if it says so itself
        if "seed_free" not in cls.__dict__:
            cls.seed_free = False

    def __init__(self, cfg, task, seed: int, utility: SlotUtility | None = None):
        """``utility``: one to share with other planners on the same task (and its searches)."""
        super().__init__(cfg, task.env_info(), seed)
        self.task = task
        self.graph = task.graph
        # in a city: the textbook sigmoid unless algo.channel_model=city (planning_city)
        city = planning_city(getattr(cfg, "channel_model", "textbook"), task)
        self.utility = utility or (shared_utility if self.seed_free else SlotUtility)(task.graph, task.scenario, task.channel, city)

    @property
    def trains(self) -> bool:
        return False

    def env_options(self) -> dict:
        return {"reward": "global"}

    def next_waypoints(self, waypoint: torch.Tensor, slot: int) -> torch.Tensor:
        """Where the UAVs at ``waypoint`` ``[B, N]`` go for slot ``slot + 1``, ``[B, N]``."""
        raise NotImplementedError

    def policy(self, td: TensorDictBase, explore: bool) -> TensorDictBase:
        agents = td.get("agents")
        waypoint = agents.get("waypoint")
        slots = agents.get("slot")[..., 0, 0]
        if not bool((slots == slots[0]).all()):
            raise ValueError(f"{type(self).__name__}: the parallel episodes must step in lockstep (one slot for all)")
        # rollouts in the same state take the same decision: plan once per distinct state
        states, inverse = torch.unique(waypoint, dim=0, return_inverse=True)
        target = self.decide(states, int(slots[0]))[inverse]
        td.set(("agents", "action"), action_towards(agents.get("neighbours"), agents.get("action_mask"), target))
        return td


    def decide(self, states: torch.Tensor, slot: int) -> torch.Tensor:
        """``next_waypoints``, made once per (planner, config, graph, slot, states) on a shared
        utility when the planner is seed-free (see ``seed_free``)."""
        if not self.seed_free:
            return self.next_waypoints(states, slot)
        key = self.decision_key(states, slot)
        if key not in self.utility.searches:
            self.utility.searches[key] = self.next_waypoints(states, slot)
        return self.utility.searches[key].clone()

    def decision_key(self, states: torch.Tensor, slot: int) -> tuple:
        if not hasattr(self, "_graph_key"):
            kind = f"{type(self).__module__}.{type(self).__qualname__}"
            self._graph_key = tensor_digest(self.graph.neighbours, self.graph.mask, text=f"{kind};{self.cfg!r}")
        return ("decisions", self._graph_key, slot, tensor_digest(states))


def action_towards(neighbours: torch.Tensor, mask: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """The action index ``[B, N]`` whose neighbour is ``target`` ``[B, N]`` (it must be legal)."""
    hit = (neighbours == target.unsqueeze(-1)) & mask
    if not bool(hit.any(-1).all()):
        raise ValueError("planner: a target waypoint is not a legal move")
    return hit.float().argmax(-1)
