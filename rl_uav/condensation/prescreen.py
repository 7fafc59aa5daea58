"""Rate-aware pre-screening of the N0 random candidates to N_cand (SPEC 3.2)."""

from __future__ import annotations

from dataclasses import replace

import torch

from rl_uav.physics.channel import CandidateGainTable, ChannelConfig, tier_weights, uplink_from_gains, weighted_utility_mbps


def single_uav_utility(table: CandidateGainTable, priority: torch.Tensor, channel: ChannelConfig) -> torch.Tensor:
    """Weighted utility [Mbps] one UAV alone at each candidate gives all users, ``[C]``.

    Interference-free (one cell), mean channel, averaged over user snapshots.
    """
    up = uplink_from_gains(table.gain.unsqueeze(-2), replace(channel, fading="none"))  # [S, C, K]
    return weighted_utility_mbps(up.rate_bps, tier_weights(priority, channel)).mean(0)


def prescreen(table: CandidateGainTable, priority: torch.Tensor, channel: ChannelConfig, n_cand: int, mode: str = "nominate") -> torch.Tensor:
    """Ids of the N_cand kept candidates, best first.

    ``global``: the N_cand best by single-UAV utility.
    ``nominate``: each user votes, with its tier weight, for its q lowest-loss
    candidates; q grows from 1 until at least N_cand candidates have a vote; the
    N_cand with the most weighted votes are kept (ties: single-UAV utility).
    """
    score = single_uav_utility(table, priority, channel)
    if mode == "global":
        return score.argsort(descending=True)[:n_cand]
    loss = table.loss_db.mean(0)  # [C, K] snapshot-averaged mean-channel loss
    ranked = loss.argsort(0)  # [C, K]: candidates by loss, per user
    weights = tier_weights(priority, channel)
    c = loss.shape[0]
    for q in range(1, c + 1):
        votes = torch.zeros(c).scatter_add_(0, ranked[:q].reshape(-1), weights.repeat(q))
        if int((votes > 0).sum()) >= n_cand:
            break
    # lexicographic (votes, score): sort by the tie-break first, then stably by votes
    by_score = score.argsort(descending=True)
    order = by_score[votes[by_score].argsort(descending=True, stable=True)]
    return order[:n_cand]
