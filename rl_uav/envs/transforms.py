"""TorchRL transforms of a ``GraphEnv``: what a learner's training adds to its observations.

``TeacherLabels`` labels every state with a teacher planner's moves (the generalist's
``algo.teacher``; training only). The environment knows nothing of teachers: the transform
holds the planner, which may read the model (the gain table of each episode's layout, as any
planner does), and writes

    ("agents", "teacher_moves")   bool [B, N, D]  the moves the teacher would make in this state (its ties)
    ("agents", "teacher_target")  long [B, N]     the waypoint the teacher flies each UAV to from here

The teacher of an episode holds one deployment of that episode's users (drawn at its reset,
with ``scenario.resample=episode``; else the scenario's one layout), so it needs static users.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, Composite
from torchrl.envs import ActionMask, Compose, EnvBase, Transform, TransformedEnv

from rl_uav.errors import ConfigError

TEACHER_KEYS = (("agents", "teacher_moves"), ("agents", "teacher_target"))


class TeacherLabels(Transform):
    """The ``teacher``'s labels of every state (reset and step) of a ``GraphEnv``'s episodes.

    ``teacher``: a planner with ``deployments(table, snapshots, weights)`` (the deployment of each
    environment's layout ``[E, N]``), ``moves(waypoint, deployment)`` and ``assigned(waypoint,
    deployment)``, e.g. :class:`rl_uav.planners.teacher.StaticBestTeacher`."""

    def __init__(self, teacher):
        super().__init__(in_keys=[("agents", "waypoint")], out_keys=list(TEACHER_KEYS))
        self.teacher = teacher
        self.deployment: torch.Tensor | None = None  # [B, N]: each environment's teacher deployment

    def graph_env(self):
        """The ``GraphEnv`` under this transform (its layouts' gain table of the statistical model, as a planner without a city map plans, and tier weights)."""
        return self.parent.base_env

    def _reset(self, tensordict: TensorDictBase | None, tensordict_reset: TensorDictBase) -> TensorDictBase:
        env = self.graph_env()
        b = env.batch_size[0]
        if self.deployment is None:
            self.deployment = torch.zeros(b, env.num_agents, dtype=torch.long)
            if not env.resample:  # the scenario's own layout: one deployment for all environments, all run
                self.deployment[:] = self.teacher.deployments(env.model_table, torch.zeros(1, dtype=torch.long), env.weights)
        if env.resample:  # snapshot b of the table is environment b's layout, drawn at this reset
            which = torch.ones(b, dtype=torch.bool)
            if tensordict is not None and "_reset" in tensordict.keys():
                which = tensordict.get("_reset").reshape(b)
            self.deployment[which] = self.teacher.deployments(env.model_table, which.nonzero().squeeze(-1), env.weights)
        return self.labelled(tensordict_reset)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        return self.labelled(next_tensordict)

    def labelled(self, td: TensorDictBase) -> TensorDictBase:
        waypoint = td.get(("agents", "waypoint"))
        td.set(("agents", "teacher_moves"), self.teacher.moves(waypoint, self.deployment))
        td.set(("agents", "teacher_target"), self.teacher.assigned(waypoint, self.deployment))
        return td

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        agents = observation_spec["agents"]
        mask = agents["action_mask"]
        agents["teacher_moves"] = Categorical(2, shape=mask.shape, dtype=torch.bool, device=mask.device)
        agents["teacher_target"] = Categorical(self.teacher.graph.num_waypoints, shape=agents.shape, dtype=torch.long, device=mask.device)
        return observation_spec


def with_teacher_labels(env: EnvBase, teacher) -> TransformedEnv:
    """``env`` (a ``GraphEnv``) with :class:`TeacherLabels` of ``teacher``, and TorchRL's ``ActionMask``
    so that random actions of the wrapper's spec stay legal, as the environment's own are; refused
    in one line for moving users, whose layout changes within an episode."""
    if env.scenario.num_snapshots > 1:
        raise ConfigError("algo.teacher", f"is {teacher.name}, which holds one deployment per episode: it needs static users (scenario.mobility=static)")
    return TransformedEnv(env, Compose(TeacherLabels(teacher), ActionMask(action_key=("agents", "action"), mask_key=("agents", "action_mask"))))
