"""Quantum-inspired annealing over deployments (paper Algorithm 1 lines 2-10).

Several independent chains run as one tensor program: the state is ``[chains, N]``
distinct candidate ids; each step n_swap random agents take random candidates not
held by the chain, and the move is accepted with
P = max(exp(-dJ/T), p_tunnel * T / T0) (always when dJ <= 0); T <- rho T.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from rl_uav.progress import bar


def acceptance_probability(delta: torch.Tensor, temperature: float, t0: float, p_tunnel: float) -> torch.Tensor:
    """max(exp(-dJ/T), p_tunnel T/T0), and 1 for downhill moves."""
    metropolis = torch.exp(-delta.clamp_min(0.0) / temperature)  # = 1 when dJ <= 0
    return torch.maximum(metropolis, torch.full_like(delta, p_tunnel * temperature / t0))


def temperature_after(steps: int, t0: float, rho: float) -> float:
    return t0 * rho**steps


@dataclass
class AnnealResult:
    best_state: torch.Tensor  # [N] candidate ids of the best configuration seen
    best_energy: float
    chain_best_energy: torch.Tensor  # [chains]
    candidate_best_energy: torch.Tensor  # [C] lowest J of any visited state holding each candidate
    energy_trace: torch.Tensor  # [I_max, chains] energy of the current states
    temperature_trace: torch.Tensor  # [I_max]
    accepted: int
    uphill_accepted: int
    tunnelled: int  # uphill moves accepted only thanks to the tunnelling floor
    final_temperature: float


def anneal(
    energy,
    num_candidates: int,
    num_uavs: int,
    generator: torch.Generator,
    chains: int = 32,
    n_swap: int = 2,
    t0: float = 1.0,
    rho: float = 0.9985,
    i_max: int = 3000,
    p_tunnel: float = 0.05,
) -> AnnealResult:
    """Minimise ``energy`` (a callable on ``[B, N]`` ids) over distinct N-subsets."""
    c, n = num_candidates, num_uavs
    n_swap = min(n_swap, n)
    rows = torch.arange(chains)
    state = torch.rand(chains, c, generator=generator).argsort(1)[:, :n]
    j = energy(state)
    cand_best = torch.full((c,), float("inf"))
    cand_best.scatter_reduce_(0, state.reshape(-1), j.repeat_interleave(n), "amin")
    best_j, best_state = j.clone(), state.clone()
    e_trace = torch.empty(i_max, chains)
    t_trace = torch.empty(i_max)
    accepted = uphill = tunnelled = 0
    temperature = t0
    for it in bar(range(i_max), desc=f"stage 1: annealing {chains} chains", unit="step"):
        # n_swap distinct agents per chain, each given a candidate no agent holds
        agents = torch.rand(chains, n, generator=generator).argsort(1)[:, :n_swap]
        # top-k of iid uniform keys = a uniform random subset; held ids get key -1
        keys = torch.rand(chains, c, generator=generator)
        keys[rows.unsqueeze(1), state] = -1.0
        new_ids = keys.topk(n_swap, dim=1).indices
        proposal = state.scatter(1, agents, new_ids)
        j_prop = energy(proposal)
        delta = j_prop - j
        p = acceptance_probability(delta, temperature, t0, p_tunnel)
        accept = torch.rand(chains, generator=generator) < p
        up = accept & (delta > 0)
        accepted += int(accept.sum())
        uphill += int(up.sum())
        tunnelled += int((up & (torch.exp(-delta / temperature) < p_tunnel * temperature / t0)).sum())
        state = torch.where(accept.unsqueeze(1), proposal, state)
        j = torch.where(accept, j_prop, j)
        cand_best.scatter_reduce_(0, state.reshape(-1), j.repeat_interleave(n), "amin")
        better = j < best_j
        best_j = torch.where(better, j, best_j)
        best_state = torch.where(better.unsqueeze(1), state, best_state)
        e_trace[it] = j
        t_trace[it] = temperature
        temperature *= rho
    k = int(best_j.argmin())
    return AnnealResult(
        best_state[k], float(best_j[k]), best_j, cand_best, e_trace, t_trace, accepted, uphill, tunnelled, temperature
    )
