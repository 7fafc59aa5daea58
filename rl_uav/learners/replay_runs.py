"""``ReplayRuns``: R independent runs of a replay learner (``dqn``: JUTAP; ``vdn``: VDN, QMIX) as one batch.

The R runs share one config and differ in their learning seed; run r acts on the env rows
``r * B .. (r + 1) * B - 1`` (``rl_uav.envs.runs.RunsGraphEnv``). What is arithmetic is
batched, what is random or stateful is each run's own:

* **networks**: each trained module (DQN's value head; VDN's agent network and QMIX's
  mixer) is the R runs' modules with their parameters stacked on a leading run dimension
  (``StackedModule``: an MLP or the dueling head runs as itself with ``RunsLinear`` layers,
  one ``baddbmm`` per layer for the R runs; another module, QMIX's mixer, is mapped over the
  runs by ``torch.vmap`` of ``functional_call``). TorchRL's own loss
  (``DQNLoss``, ``QMixerLoss``) runs on a sample ``[R, batch_size]``, its per-sample loss
  reduced to the sum over runs of each run's mean: run r's gradient is the gradient of its
  own mean, as in its separate job;
* **optimiser and clipping**: Adam is elementwise, so one Adam over the stacked parameters
  is R Adams; the gradient norm is clipped run by run (each run's own norm, as
  ``clip_grad_norm_`` takes it over the run's parameters); the soft target update is
  elementwise;
* **random draws and state**: each run keeps its separate learner (``members[r]``): its
  replay buffer, its n-step window, its epsilon-greedy module, and the process-wide RNG
  state its separate job would have (seeded for training, then drawn from by exploration
  and by the replay sampler). Those draws are made run by run with that
  state swapped in, in the separate job's shapes and order.

So a run's parameters never depend on another run's data (``test_replay_runs``: perturb
one run, the others stay equal to the last bit), and a run follows its separate job's
arithmetic up to the order of floating-point sums in the batched matmuls (in float64,
within 1e-9 after 100 updates). ``run_state_dict(r)`` is the separate job's checkpoint,
so a batched run resumes alone and a separate run resumes in a batch.
"""

from __future__ import annotations

import copy
from contextlib import contextmanager
from functools import cached_property, reduce

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn

from rl_uav.learners.base import EnvInfo
from rl_uav.learners.replay import ReplayLearner, updates_due


class RunsLinear(nn.Module):
    """R ``nn.Linear`` layers as one: ``weight [R, out, in]``, ``bias [R, out]``, inputs
    ``[R, ..., in]``: one ``baddbmm`` (``torch.vmap`` of ``F.linear`` over stacked weights took
    1.4-1.7x as long at JUTAP's and VDN's layer sizes on this project's 2-core machine)."""

    def __init__(self, layers: list[nn.Linear]):
        super().__init__()
        self.weight = nn.Parameter(torch.stack([layer.weight.detach() for layer in layers]).clone())
        self.bias = nn.Parameter(torch.stack([layer.bias.detach() for layer in layers]).clone()) if layers[0].bias is not None else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        flat = x.reshape(x.shape[0], -1, x.shape[-1])
        w = self.weight.transpose(1, 2)
        out = torch.bmm(flat, w) if self.bias is None else torch.baddbmm(self.bias.unsqueeze(1), flat, w)
        return out.reshape(*x.shape[:-1], out.shape[-1])


def batches_leading_dims(module: nn.Module) -> bool:
    """Whether every op of ``module`` but its linear layers acts on the last dims only, so R
    stacked copies run as the module itself on ``[R, ...]`` inputs (with ``RunsLinear``
    layers): an MLP (linear layers and activations), or a module that says so
    (``leading_dims_are_batch = True``, e.g. DQN's dueling head)."""
    if getattr(type(module), "leading_dims_are_batch", False):
        return True
    return isinstance(module, nn.Sequential) and all(isinstance(m, (nn.Linear, *ELEMENTWISE)) for m in module)


#: activations that act elementwise (so on any leading dims); not Softmax and its kin, which take a dim
ELEMENTWISE = (nn.ReLU, nn.LeakyReLU, nn.ELU, nn.GELU, nn.SiLU, nn.Tanh, nn.Sigmoid, nn.Identity, nn.Softplus, nn.Mish)


class StackedModule(nn.Module):
    """R copies of one module as one, the parameters stacked on a leading run dimension.
    ``inner`` holds them under the original names (so TorchRL's ``to_module`` swaps them as
    it swaps any module's). Modules whose ops act on the last dims run as themselves with
    their linear layers made ``RunsLinear``; any other module is mapped over dim 0 of every
    input (``torch.func.functional_call`` under ``torch.vmap``)."""

    def __init__(self, modules: list[nn.Module]):
        super().__init__()
        self.inner = copy.deepcopy(modules[0])
        self.direct = batches_leading_dims(modules[0])
        if self.direct:
            for name, layer in list(self.inner.named_modules()):
                if isinstance(layer, nn.Linear):
                    owner, leaf = self.owner(name)
                    setattr(owner, leaf, RunsLinear([m.get_submodule(name) for m in modules]))
            if any(not isinstance(m, RunsLinear) for m in self.inner.modules() if any(True for _ in m.parameters(recurse=False))):
                raise ValueError(f"StackedModule: {type(modules[0]).__name__} has parameters outside its linear layers")
            return
        params, buffers = torch.func.stack_module_state(modules)
        if buffers:  # (the template's would be shared by every run)
            raise ValueError(f"StackedModule: {type(modules[0]).__name__} has buffers; only parameters are stacked")
        self.names = list(params)
        # what the forward calls, with the parameters of the moment: not a submodule (its own
        # parameters are never read or trained)
        object.__setattr__(self, "template", copy.deepcopy(modules[0]).requires_grad_(False))
        for name, value in params.items():
            owner, leaf = self.owner(name)
            delattr(owner, leaf)
            owner.register_parameter(leaf, nn.Parameter(value.detach().clone()))

    def owner(self, name: str) -> tuple[nn.Module, str]:
        *path, leaf = name.split(".")
        return reduce(getattr, path, self.inner), leaf

    def forward(self, *inputs):
        if self.direct:
            return self.inner(*inputs)
        # read the current tensors (the loss swaps target parameters in by setattr)
        params = {name: getattr(*self.owner(name)) for name in self.names}
        return torch.vmap(lambda p, *x: torch.func.functional_call(self.template, p, x))(params, *inputs)


@contextmanager
def global_rng(states: list[torch.Tensor], r: int):
    """Run r's process-wide RNG state swapped in, and kept when the block ends."""
    outer = torch.get_rng_state()
    torch.set_rng_state(states[r])
    try:
        yield
    finally:
        states[r] = torch.get_rng_state()
        torch.set_rng_state(outer)


class ReplayRuns:
    """R runs of ``learner_class`` (a ``ReplayLearner``: DQN or VDN) as one batch."""

    #: their networks read every move of every UAV (their input size is the graph's moves per
    #: waypoint): runs of several scenarios share a batch when their graphs have as many
    #: (``rl_uav.experiment.batched``)
    stacks_by_moves = True

    def __init__(self, learner_class: type[ReplayLearner], cfg, info: EnvInfo | list[EnvInfo], seeds: list[int]):
        infos = list(info) if isinstance(info, (list, tuple)) else [info] * len(seeds)
        if len(infos) != len(seeds):
            raise ValueError("ReplayRuns: one EnvInfo per run")
        self.cfg, self.runs = cfg, len(seeds)
        self.members: list[ReplayLearner] = []
        self.rng_states: list[torch.Tensor] = []
        for i, seed in zip(infos, seeds):  # each run's learner, built as its separate job builds it
            with torch.random.fork_rng(devices=[]):
                self.members.append(learner_class(cfg, i, int(seed)))  # (it seeds the process's stream for its initialisation)
                # the separate job seeds the process's stream again before it trains
                # (``rl_uav.experiment.training.train_and_evaluate``): training draws from there
                torch.manual_seed(int(seed))
                self.rng_states.append(torch.get_rng_state())
        # the batch: a learner of the same class whose trained modules are the runs' stacked,
        # with TorchRL's loss, target and optimiser built over them
        with torch.random.fork_rng(devices=[]):
            self.batch = learner_class(cfg, infos[0], int(seeds[0]))
        for k, module in enumerate(self.batch.trained_modules):
            inner = [m.trained_modules[k].module for m in self.members]
            if any(True for _ in inner[0].parameters()):  # (VDN's sum has none: it is the runs' already)
                module.module = StackedModule(inner)
        self.batch.make_loss()
        self.batch.loss._reduce_loss = self.reduce_per_run  # (an instance attribute: this loss only)
        self.slots_seen = 0
        self.run_loss: torch.Tensor | None = None

    # -- the loss: each run's mean, summed --------------------------------------------
    def reduce_per_run(self, loss: torch.Tensor, tensordict: TensorDictBase | None = None, *, mask=None, reduction=None,
                       weights=None) -> torch.Tensor:
        """Replaces the loss's ``_reduce_loss``: each run's mean over its sample, summed."""
        masked = tensordict is not None and any(tensordict.get(k, None) is not None for k in self.batch.loss._loss_mask_keys())
        if mask is not None or weights is not None or masked:
            raise ValueError("ReplayRuns: a masked or weighted loss (prioritised replay) is not batched over runs; run these jobs one by one")
        per_run = loss.reshape(self.runs, -1).mean(-1)
        self.run_loss = per_run.detach()
        return per_run.sum()

    # -- what the loop and the environment need ------------------------------------
    def slots_per_batch(self, horizon: int) -> int:
        return 1

    def env_options(self) -> dict:
        return self.batch.env_options()

    def set_progress(self, episodes_done: int) -> dict[str, list[float]]:
        """The runs advance in lockstep: one schedule, every run's egreedy set to it."""
        eps = [m.set_progress(episodes_done)["epsilon"] for m in self.members]
        return {"epsilon": eps}

    def as_module(self, explore: bool) -> TensorDictModuleBase:
        return RunsPolicy(self, explore)

    def act(self, td: TensorDictBase, explore: bool) -> TensorDictBase:
        """The batch's greedy moves for every run's rows, then each run's exploration drawn
        from its own state (``td`` ``[R * B]``)."""
        runs = td.reshape(self.runs, -1)
        with torch.no_grad():
            self.batch.value_net(runs)
        if explore:
            action_key = self.members[0].egreedy.action_key
            explored = []
            for r, member in enumerate(self.members):
                own = runs[r]
                with global_rng(self.rng_states, r):
                    member.egreedy(own)
                explored.append(own.get(action_key))
            runs.set(action_key, torch.stack(explored))
        if hasattr(self.batch, "decode"):
            self.batch.decode(runs)
        return td.update(runs.reshape(td.shape))

    def update(self, batch: TensorDictBase) -> dict[str, list[float]]:
        c = self.cfg
        stored = self.batch.transitions(batch)  # [R * B]: the features of the runs' rows, computed at once
        rows = stored.shape[0] // self.runs
        for r, member in enumerate(self.members):
            member.store(stored[r * rows:(r + 1) * rows])
        self.slots_seen += 1
        if not updates_due(c, self.slots_seen):
            return {}
        loss_sum, norm_sum = torch.zeros(self.runs, dtype=torch.float64), torch.zeros(self.runs, dtype=torch.float64)
        params = [p for p in self.batch.loss.parameters()]
        for _ in range(c.updates_per_round):
            samples = []
            for r, member in enumerate(self.members):
                with global_rng(self.rng_states, r):
                    samples.append(member.buffer.sample())
            loss = self.batch.loss(torch.stack(samples).to(self.batch.device))["loss"]
            self.batch.optimiser.zero_grad()
            loss.backward()
            norms = clip_grad_norm_per_run(params, c.grad_clip, self.runs)
            self.batch.optimiser.step()
            self.batch.target_update.step()
            loss_sum += self.run_loss.double() / c.updates_per_round
            norm_sum += norms.double() / c.updates_per_round
        return {"loss": loss_sum.tolist(), "grad_norm": norm_sum.tolist()}

    # -- one run's view: what the separate run's checkpoint holds ---------------------
    def sync_member(self, r: int) -> ReplayLearner:
        """Run r's separate learner with the batch's run-r parameters, target and optimiser state."""
        member = self.members[r]
        batch_sd, member_sd = self.batch.loss.state_dict(), member.loss.state_dict()
        for key, batch_key in self.key_map.items():
            member_sd[key].copy_(batch_sd[batch_key][r])
        member.loss.load_state_dict(member_sd)
        opt = self.batch.optimiser.state_dict()
        state = {i: {k: (v if k == "step" else v[r]).clone() for k, v in s.items()} for i, s in opt["state"].items()}
        member.optimiser.load_state_dict({"state": state, "param_groups": opt["param_groups"]})
        member.slots_seen = self.slots_seen
        return member

    @cached_property
    def key_map(self) -> dict[str, str]:
        """A separate run's loss state-dict key -> the batch loss's, for every stacked parameter
        (online and target: the stacked modules hold them under ``inner``); the loss's other
        entries (its value estimator's constants) are the same in every run."""
        batch = {k.replace(".inner.", "."): k for k in self.batch.loss.state_dict() if ".inner." in k}
        keys = {k: batch[k] for k in self.members[0].loss.state_dict() if k in batch}
        if len(keys) != len(batch):
            raise RuntimeError(f"ReplayRuns: stacked parameters without a separate run's key: {sorted(set(batch) - set(keys))}")
        return keys

    def run_state_dict(self, r: int) -> dict:
        return self.sync_member(r).state_dict()

    def load_run_state_dict(self, r: int, state: dict) -> None:
        member = self.members[r]
        member.load_state_dict(state)
        batch_sd = self.batch.loss.state_dict()
        member_sd = member.loss.state_dict()
        for key, batch_key in self.key_map.items():
            batch_sd[batch_key][r].copy_(member_sd[key])
        opt = self.batch.optimiser.state_dict()
        own = member.optimiser.state_dict()["state"]
        for i, s in own.items():
            target = opt["state"].setdefault(i, {})
            for k, v in s.items():
                if k == "step":
                    target[k] = v.clone()
                else:
                    if k not in target:
                        target[k] = torch.zeros((self.runs, *v.shape), dtype=v.dtype)
                    target[k][r].copy_(v)
        self.batch.optimiser.load_state_dict(opt)
        self.slots_seen = member.slots_seen

    def global_rng_state(self, r: int) -> dict[str, torch.Tensor]:
        """Run r's process-wide RNG state: what its separate job's checkpoint holds."""
        return {"torch": self.rng_states[r].clone()}

    def load_global_rng_state(self, r: int, state: dict[str, torch.Tensor]) -> None:
        self.rng_states[r] = state["torch"].clone()


def clip_grad_norm_per_run(params: list[torch.Tensor], max_norm: float, runs: int) -> torch.Tensor:
    """``torch.nn.utils.clip_grad_norm_`` run by run over stacked parameters ``[R, ...]``:
    each run's total norm over its own slices, each run's gradients scaled by its own
    coefficient. Returns the R norms (before clipping)."""
    grads = [p.grad for p in params if p.grad is not None]
    norms = torch.stack([torch.linalg.vector_norm(g.reshape(runs, -1), dim=1) for g in grads])  # [P, R]
    total = torch.linalg.vector_norm(norms, dim=0)
    coef = (max_norm / (total + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(coef.view(-1, *[1] * (g.dim() - 1)))
    return total


class RunsPolicy(TensorDictModuleBase):
    """``ReplayRuns.act`` as a TensorDict module (for the collector)."""

    def __init__(self, batch_of_runs: ReplayRuns, explore: bool):
        super().__init__()
        self.batch_of_runs, self.explore = batch_of_runs, explore
        module = batch_of_runs.batch.as_module(explore)
        self.in_keys, self.out_keys = list(module.in_keys), list(module.out_keys)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self.batch_of_runs.act(tensordict, self.explore)


class DQNRuns(ReplayRuns):
    """``+algo=dqn`` (JUTAP) over R runs."""

    def __init__(self, cfg, info, seeds):
        from rl_uav.learners.dqn import DQN

        super().__init__(DQN, cfg, info, seeds)


class VDNRuns(ReplayRuns):
    """``+algo=vdn`` (VDN, QMIX) over R runs."""

    def __init__(self, cfg, info, seeds):
        from rl_uav.learners.vdn import VDN

        super().__init__(VDN, cfg, info, seeds)
