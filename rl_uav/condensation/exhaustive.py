"""Exhaustive optimum over all C(C, N) deployments of a candidate set, in chunks."""

from __future__ import annotations

import math

import torch


def unrank_combinations(ranks: torch.Tensor, n: int, k: int) -> torch.Tensor:
    """The k-subsets of range(n) with colex ranks ``ranks`` ``[B]``, as ``[B, k]`` ascending ids.

    Combinatorial number system: rank = sum_j binom(c_j, j+1), c_0 < ... < c_{k-1}.
    The loop runs over the k digits of a combination, not over data.
    """
    table = torch.tensor([[math.comb(c, j) for c in range(n + 1)] for j in range(k + 1)], dtype=torch.long)
    out = torch.empty(ranks.shape[0], k, dtype=torch.long)
    r = ranks.clone()
    for j in range(k, 0, -1):
        # largest c with binom(c, j) <= r
        c = torch.searchsorted(table[j], r, right=True) - 1
        out[:, j - 1] = c
        r -= table[j][c]
    return out


def exhaustive_best(energy, num_candidates: int, num_uavs: int, chunk: int = 65536) -> tuple[torch.Tensor, float, int]:
    """(best ids [N], its energy, number evaluated) over every N-subset of the candidates."""
    total = math.comb(num_candidates, num_uavs)
    best_j, best_idx = float("inf"), None
    for start in range(0, total, chunk):
        ids = unrank_combinations(torch.arange(start, min(total, start + chunk)), num_candidates, num_uavs)
        j = energy(ids)
        k = int(j.argmin())
        if float(j[k]) < best_j:
            best_j, best_idx = float(j[k]), ids[k]
    return best_idx, best_j, total
