"""The rate-aware energy J of a deployment (paper Eq. 5).

J(s) = -(w_pr R_pri + w_nr R_nr) [Mbps] + lambda * mean_k 10 log10(I_k + 1e-12),
on the mean channel or a fixed set of common fading samples, averaged over the
user snapshots of one mobility cycle ("time-averaged interference").
"""

from __future__ import annotations

from dataclasses import replace

import torch

from rl_uav.physics.channel import CandidateGainTable, ChannelConfig, tier_weights, uplink_from_gains, weighted_utility_mbps


class DeploymentEnergy:
    """J of index deployments ``[..., N]`` into a candidate table, batched."""

    def __init__(
        self,
        table: CandidateGainTable,
        priority: torch.Tensor,
        channel: ChannelConfig,
        lam: float = 0.5,
        fading_samples: int = 0,
        generator: torch.Generator | None = None,
    ):
        self.table = table
        self.cfg = replace(channel, fading="none")
        self.lam = lam
        self.weights = tier_weights(priority, channel)
        self.fading = None
        if fading_samples > 0:
            # common random numbers: every deployment sees the same draws, so
            # differences in J are not fading noise. A draw belongs to a (candidate,
            # user) link, not to a UAV's slot in the state, so J is a function of the
            # set of positions: permuting the UAVs leaves it unchanged.
            s, c, k = table.gain.shape
            self.fading = torch.empty(fading_samples, s, c, k).exponential_(generator=generator)

    def terms(self, idx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(weighted utility [Mbps], mean interference [dB]) of ``idx`` ``[B, N]``."""
        # index_select on the flat ids: the same gather as gain[:, idx], about 2x faster
        gains = self.table.gain.index_select(1, idx.reshape(-1)).view(self.table.gain.shape[0], *idx.shape, -1)  # [S, B, N, K]
        fading = None
        if self.fading is not None:
            fading = self.fading[:, :, idx]  # [F, S, B, N, K]: each link's own draws
            gains = gains.unsqueeze(0).expand(fading.shape)
        up = uplink_from_gains(gains, self.cfg, fading)
        utility = weighted_utility_mbps(up.rate_bps, self.weights)
        interf_db = (10.0 * torch.log10(up.interference_w + 1e-12)).mean(-1)
        lead = tuple(range(utility.dim() - 1))
        return utility.mean(lead), interf_db.mean(lead)

    def __call__(self, idx: torch.Tensor) -> torch.Tensor:
        flat = idx.reshape(-1, idx.shape[-1])
        utility, interf_db = self.terms(flat)
        return (-utility + self.lam * interf_db).view(idx.shape[:-1])
