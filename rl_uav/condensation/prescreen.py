"""Pre-screening of the N0 random candidates by user nomination.

The same mechanics serve RA-QAGC (votes weighted by tier, ties by rate) and the
GC-SNRP baseline (every vote equal, ties by SNR): only what is scored differs.
"""

from __future__ import annotations

from dataclasses import replace

import torch

from rl_uav.physics.channel import CandidateGainTable, ChannelConfig, tier_weights, uplink_from_gains, weighted_utility_mbps


def single_uav_uplink(table: CandidateGainTable, channel: ChannelConfig):
    """The uplink of one UAV alone at each candidate (interference-free, mean channel): ``[S, C, K]``."""
    return uplink_from_gains(table.gain.unsqueeze(-2), replace(channel, fading="none"))


def single_uav_utility(table: CandidateGainTable, priority: torch.Tensor, channel: ChannelConfig) -> torch.Tensor:
    """Weighted utility [Mbps] one UAV alone at each candidate gives all users, ``[C]``,
    averaged over user snapshots."""
    return weighted_utility_mbps(single_uav_uplink(table, channel).rate_bps, tier_weights(priority, channel)).mean(0)


def nominate(loss_db: torch.Tensor, votes_per_user: torch.Tensor, count: int, tie_break: torch.Tensor) -> torch.Tensor:
    """Ids of the ``count`` most-nominated candidates, best first.

    Each user k votes ``votes_per_user[k]`` for each of its q lowest-loss candidates
    (``loss_db`` ``[C, K]``); q grows from 1 until at least ``count`` candidates have
    a vote. Ties in votes go to the higher ``tie_break`` ``[C]``.
    """
    ranked = loss_db.argsort(0)  # [C, K]: candidates by loss, per user
    c = loss_db.shape[0]
    for q in range(1, c + 1):
        votes = torch.zeros(c).scatter_add_(0, ranked[:q].reshape(-1), votes_per_user.repeat(q))
        if int((votes > 0).sum()) >= count:
            break
    # lexicographic (votes, tie_break): sort by the tie-break first, then stably by votes
    by_tie = tie_break.argsort(descending=True)
    return by_tie[votes[by_tie].argsort(descending=True, stable=True)][:count]


def prescreen(table: CandidateGainTable, priority: torch.Tensor, channel: ChannelConfig, n_cand: int, mode: str = "nominate") -> torch.Tensor:
    """RA-QAGC's pre-screen: ids of the N_cand kept candidates, best first.

    ``global``: the N_cand best by single-UAV utility.
    ``nominate``: users vote with their tier weight for their best-channel candidates
    (:func:`nominate`); ties by single-UAV utility.
    """
    score = single_uav_utility(table, priority, channel)
    if mode == "global":
        return score.argsort(descending=True)[:n_cand]
    return nominate(table.loss_db.mean(0), tier_weights(priority, channel), n_cand, score)
