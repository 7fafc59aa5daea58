"""The replay learners (DQN: JUTAP; VDN, QMIX) batched over runs: ``ReplayRuns``.

On a tiny synthetic task (observations drawn from each run's own generator, not the
process's), R runs in one batch against the R separate learners, each trained alone from
its own process-wide RNG stream as its separate job is: in float64 the batch follows the
separate runs within 1e-9 after 100 updates (the same moves at every slot, the same
parameters); perturbing one run's data leaves the other runs' moves and parameters equal
to the last bit; and a batch restored from its runs' checkpoints (the separate learner's
format: a separate learner loads one) goes on as the uninterrupted batch.
"""

from __future__ import annotations

import io

import pytest
import torch
from tensordict import TensorDict

from rl_uav.learners import DQN, DQNConfig, EnvInfo, VDN, VDNConfig
from rl_uav.learners.replay_runs import ReplayRuns

N, M, D, K, HORIZON, B = 2, 6, 3, 4, 5, 3
INFO = EnvInfo(num_agents=N, num_waypoints=M, max_degree=D, horizon=HORIZON, deployment=None, num_users=K)
SMALL = dict(hidden=16, layers=2, batch_size=8, buffer_size=64, warmup_slots=2, eps_decay_episodes=40, lr=1e-2)
SCHEMES = {
    "dqn": (DQN, lambda: DQNConfig(**SMALL)),
    "vdn": (VDN, lambda: VDNConfig(**SMALL)),
    "qmix": (VDN, lambda: VDNConfig(**SMALL, mixer="qmix", mixing_embed_dim=8)),
}


def observations(g: torch.Generator, slot: int, users: bool) -> TensorDict:
    """One slot of B envs' observations, drawn from ``g`` (default dtype)."""
    mask = torch.rand(B, N, D, generator=g) < 0.7
    mask[..., 0] = True  # hovering is always legal
    agents = {
        "position": torch.rand(B, N, 2, generator=g), "slot": torch.full((B, N, 1), slot), "action_mask": mask,
        "user_gain_db": -60 - 40 * torch.rand(B, N, K, generator=g), "neighbour_position": torch.rand(B, N, D, 2, generator=g),
        "neighbour_gain_db": -60 - 40 * torch.rand(B, N, D, K, generator=g),
    }
    td = TensorDict({"agents": TensorDict(agents, [B, N])}, [B])
    if users:
        td.set("users", torch.rand(B, K, 3, generator=g))
    return td


def run_steps(act, learn, progress, data: list[torch.Generator], steps: int, users: bool, perturb: int | None = None):
    """``steps`` slots: each run's observations from its own generator in ``data``; the
    moves ``act`` chose, slot by slot."""
    moves = []
    for step in range(steps):
        if step % HORIZON == 0:
            progress(step // HORIZON * B)
        slot = step % HORIZON
        now = [observations(g, slot, users) for g in data]
        nxt = [observations(g, slot + 1, users) for g in data]
        for r, (td, g) in enumerate(zip(nxt, data)):
            reward = torch.rand(B, 1, 1, generator=g).expand(B, N, 1).clone()
            if r == perturb:
                reward = reward * 3 + 1
            td.set(("agents", "reward"), reward)
            td.set("done", torch.full((B, 1), slot + 1 == HORIZON))
            td.set("terminated", torch.zeros(B, 1, dtype=torch.bool))
        acted = act(torch.cat(now))
        moves.append(acted.get(("agents", "action")).clone())
        acted.set("next", torch.cat(nxt))
        learn(acted.unsqueeze(1))
    return torch.stack(moves)  # [steps, R * B, N]


def separate(cls, cfg, seeds, steps, users):
    """Each run alone, one after the other, as separate jobs (each its own process stream)."""
    learners, moves = [], []
    for r, seed in enumerate(seeds):
        with torch.random.fork_rng(devices=[]):
            learner = cls(cfg, INFO, seed)
            torch.manual_seed(seed)  # as the job does before it trains
            moves.append(run_steps(lambda td: learner.policy(td, explore=True), learner.update, learner.set_progress,
                                   [torch.Generator().manual_seed(100 + r)], steps, users))
        learners.append(learner)
    return learners, torch.cat(moves, 1)


def batched(cls, cfg, seeds, steps, users, perturb=None):
    runs = ReplayRuns(cls, cfg, INFO, seeds)
    policy = runs.as_module(explore=True)
    moves = run_steps(policy, runs.update, runs.set_progress, [torch.Generator().manual_seed(100 + r) for r in range(len(seeds))],
                      steps, users, perturb)
    return runs, moves


def on_disk(state: dict) -> dict:
    """``state`` written and read back, as a checkpoint is (a state dict holds live tensors)."""
    buffer = io.BytesIO()
    torch.save(state, buffer)
    buffer.seek(0)
    return torch.load(buffer, weights_only=False)


def parameters(state: dict) -> dict[str, torch.Tensor]:
    return {k: v for k, v in state["loss"].items() if torch.is_tensor(v) and v.is_floating_point()}


@pytest.fixture
def float64():
    before = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    yield
    torch.set_default_dtype(before)


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_replay_runs_follow_the_separate_runs_within_1e_9_in_float64(scheme, float64):
    cls, make = SCHEMES[scheme]
    seeds, steps = [3, 7], 102  # 100 updates after the warm-up
    alone, moves_alone = separate(cls, make(), seeds, steps, users=cls is DQN)
    runs, moves = batched(cls, make(), seeds, steps, users=cls is DQN)
    assert torch.equal(moves, moves_alone)
    for r, learner in enumerate(alone):
        mine, theirs = parameters(runs.run_state_dict(r)), parameters(learner.state_dict())
        assert mine.keys() == theirs.keys()
        for k in theirs:
            assert mine[k].dtype == torch.float64
            assert torch.allclose(mine[k], theirs[k], rtol=0, atol=1e-9), (r, k, float((mine[k] - theirs[k]).abs().max()))
        with torch.random.fork_rng(devices=[]):
            start = parameters(cls(make(), INFO, seeds[r]).state_dict())
        assert sum(not torch.equal(start[k], mine[k]) for k in mine) >= 4  # it learnt: online and target layers moved


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_a_run_in_the_batch_never_depends_on_another_runs_data(scheme):
    cls, make = SCHEMES[scheme]
    seeds, steps = [0, 1, 2], 40
    runs, moves = batched(cls, make(), seeds, steps, users=cls is DQN)
    other, moves_other = batched(cls, make(), seeds, steps, users=cls is DQN, perturb=1)
    rows, rows_other = moves.view(steps, 3, B, N), moves_other.view(steps, 3, B, N)
    assert torch.equal(rows[:, [0, 2]], rows_other[:, [0, 2]])
    states = [(parameters(runs.run_state_dict(r)), parameters(other.run_state_dict(r))) for r in range(3)]
    assert not all(torch.equal(a[k], b[k]) for a, b in states[1:2] for k in a)  # the perturbed run learnt otherwise
    for r in (0, 2):
        mine, theirs = states[r]
        for k in mine:
            assert torch.equal(mine[k], theirs[k]), (r, k)


@pytest.mark.parametrize("scheme", ["dqn", "qmix"])
def test_a_batch_restored_from_its_runs_checkpoints_goes_on_as_the_uninterrupted_batch(scheme):
    """Each run's checkpoint (``run_state_dict``, the separate job's format, and its process
    RNG state) restores the batch: it learns on to the same parameters, to the last bit."""
    cls, make = SCHEMES[scheme]
    seeds = [4, 5]
    data = [torch.Generator().manual_seed(100 + r) for r in range(2)]
    runs = ReplayRuns(cls, make(), INFO, seeds)
    run_steps(runs.as_module(explore=True), runs.update, runs.set_progress, data, 30, users=cls is DQN)
    saved = [(on_disk(runs.run_state_dict(r)), runs.global_rng_state(r)) for r in range(2)]
    data_state = [g.get_state() for g in data]
    go_on = run_steps(runs.as_module(explore=True), runs.update, runs.set_progress, data, 20, users=cls is DQN)

    restored = ReplayRuns(cls, make(), INFO, seeds)
    for r, (state, rng) in enumerate(saved):
        restored.load_run_state_dict(r, state)
        restored.load_global_rng_state(r, rng)
    for g, s in zip(data, data_state):
        g.set_state(s)
    again = run_steps(restored.as_module(explore=True), restored.update, restored.set_progress, data, 20, users=cls is DQN)
    assert torch.equal(go_on, again)
    for r in range(2):
        a, b = runs.run_state_dict(r), restored.run_state_dict(r)
        assert a["optimiser"]["state"].keys() == b["optimiser"]["state"].keys() != set()
        for k, v in parameters(a).items():
            assert torch.equal(v, parameters(b)[k]), (r, k)
        # the separate job's format: a separate learner loads it, parameters and Adam's state
        alone = cls(make(), INFO, seeds[r])
        alone.load_state_dict(on_disk(a))
        assert all(torch.equal(v, parameters(alone.state_dict())[k]) for k, v in parameters(a).items())
        for i, s in alone.optimiser.state_dict()["state"].items():
            assert all(torch.equal(v, a["optimiser"]["state"][i][key]) for key, v in s.items())
