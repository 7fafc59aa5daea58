"""Exhaustive optimum over all C(C, N) deployments of a candidate set, in chunks.

The work is bounded: above ``limit`` deployments the search refuses in one line
(the caller says how to skip it). Counting is overflow-free: Python integers for
the total, and the int64 rank table saturates far above any rank that is searched.
"""

from __future__ import annotations

import math

import torch

from rl_uav.errors import ConfigError
from rl_uav.progress import bar

_SATURATE = 2**62  # above every searched rank (ranks < limit): keeps the table monotone, never overflows


def unrank_combinations(ranks: torch.Tensor, n: int, k: int) -> torch.Tensor:
    """The k-subsets of range(n) with colex ranks ``ranks`` ``[B]``, as ``[B, k]`` ascending ids.

    Combinatorial number system: rank = sum_j binom(c_j, j+1), c_0 < ... < c_{k-1}.
    The loop runs over the k digits of a combination, not over data.
    """
    table = torch.tensor([[min(math.comb(c, j), _SATURATE) for c in range(n + 1)] for j in range(k + 1)], dtype=torch.long)
    out = torch.empty(ranks.shape[0], k, dtype=torch.long)
    r = ranks.clone()
    for j in range(k, 0, -1):
        # largest c with binom(c, j) <= r
        c = torch.searchsorted(table[j], r, right=True) - 1
        out[:, j - 1] = c
        r -= table[j][c]
    return out


def check_exhaustive_size(num_candidates: int, num_uavs: int, limit: int, skip_hint: str) -> int:
    """C(num_candidates, num_uavs), or a one-line ConfigError when it exceeds ``limit``."""
    total = math.comb(num_candidates, num_uavs)
    if total > limit:
        raise ConfigError(
            "graph.exhaustive_limit",
            f"is {limit:.3g}, but the exhaustive search over C({num_candidates}, {num_uavs}) = {total:.3g} deployments exceeds it; "
            f"raise graph.exhaustive_limit or {skip_hint}",
        )
    return total


def exhaustive_best(energy, num_candidates: int, num_uavs: int, chunk: int = 65536, limit: int | None = None,
                    skip_hint: str = "set graph.compute_optimum=false") -> tuple[torch.Tensor, float, int]:
    """(best ids [N], its energy, number evaluated) over every N-subset of the candidates."""
    total = check_exhaustive_size(num_candidates, num_uavs, limit, skip_hint) if limit is not None else math.comb(num_candidates, num_uavs)
    best_j, best_idx = float("inf"), None
    with bar(total=total, desc="stage 1: exhaustive search", unit="deployment", unit_scale=True) as progress:
        for start in range(0, total, chunk):
            ids = unrank_combinations(torch.arange(start, min(total, start + chunk)), num_candidates, num_uavs)
            j = energy(ids)
            k = int(j.argmin())
            if float(j[k]) < best_j:
                best_j, best_idx = float(j[k]), ids[k]
            progress.update(ids.shape[0])
    return best_idx, best_j, total


def greedy_swap_best(energy, num_candidates: int, num_uavs: int) -> torch.Tensor:
    """A local optimum of ``energy`` over N-subsets: greedy additions, then best single swaps
    until none improves. Each round is one batched call over all candidates."""
    chosen: list[int] = []
    cand = torch.arange(num_candidates)
    for _ in range(num_uavs):
        free = cand[~torch.isin(cand, torch.tensor(chosen, dtype=torch.long))]
        trial = torch.cat([torch.tensor(chosen, dtype=torch.long).expand(free.shape[0], len(chosen)), free.unsqueeze(1)], 1)
        chosen.append(int(free[energy(trial).argmin()]))
    state = torch.tensor(chosen)
    best = float(energy(state.unsqueeze(0)))
    progress = bar(desc="greedy swaps", unit="round")  # no known total: rounds until no swap improves
    while True:
        progress.update()
        free = cand[~torch.isin(cand, state)]
        trial = state.expand(num_uavs * free.shape[0], num_uavs).clone()  # slot n takes candidate f
        trial[torch.arange(trial.shape[0]), torch.arange(num_uavs).repeat_interleave(free.shape[0])] = free.repeat(num_uavs)
        j = energy(trial)
        k = int(j.argmin())
        if float(j[k]) >= best - 1e-12 * abs(best):
            progress.close()
            return state.sort().values
        state, best = trial[k], float(j[k])


def best_subset(energy, num_candidates: int, num_uavs: int, cfg) -> torch.Tensor:
    """Exhaustive when C(candidates, N) <= ``cfg.exhaustive_limit``, else :func:`greedy_swap_best`."""
    if math.comb(num_candidates, num_uavs) <= cfg.exhaustive_limit:
        return exhaustive_best(energy, num_candidates, num_uavs, cfg.exhaustive_chunk)[0]
    return greedy_swap_best(energy, num_candidates, num_uavs)
