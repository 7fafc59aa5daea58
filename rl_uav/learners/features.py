"""Observation features the learners share: what each candidate move would change, and the
distinct rows of a batch (the user layouts, which repeat across its slots).

All from the environment's observations (``user_features=True``), never from the channel:
``user_gain_db`` [*B, N, K] (each UAV's mean-channel gain to every user, where it is),
``neighbour_gain_db`` [*B, N, D, K] (the same from each candidate move),
``neighbour_position`` [*B, N, D, 2] and ``position`` [*B, N, 2].
"""

from __future__ import annotations

import torch

#: features per candidate move (see ``move_features``)
MOVE_FEATURES = 6


def move_features(position, gain_db, nb_position, nb_gain_db, mask) -> torch.Tensor:
    """``[*B, N, D, 6]``: for every UAV and move, relative to where the UAV is, not absolute dB:

    - the move vector, scaled so the UAV's longest move has length 1 (2);
    - the mean and the max over users of the gain change, candidate minus current, / 10 dB (2);
    - the mean over users of how far the candidate's gain exceeds the best of the *other*
      UAVs' current gains (positive part, / 10 dB): the users this move would newly serve (1);
    - whether the move is legal (1).
    """
    n = position.shape[-2]
    move = nb_position - position.unsqueeze(-2)
    move = move / move.norm(dim=-1, keepdim=True).amax(-2, keepdim=True).clamp_min(1e-6)
    change = (nb_gain_db - gain_db.unsqueeze(-2)) / 10.0  # [*B, N, D, K]
    if n > 1:
        others = gain_db.unsqueeze(-3).expand(*gain_db.shape[:-2], n, n, gain_db.shape[-1])
        own = torch.eye(n, dtype=torch.bool, device=gain_db.device).unsqueeze(-1)
        best_other = others.masked_fill(own, float("-inf")).amax(-2)  # [*B, N, K]
    else:
        best_other = torch.full_like(gain_db, float("-inf"))
    new = ((nb_gain_db - best_other.unsqueeze(-2)) / 10.0).clamp_min(0.0)
    return torch.cat([move, change.mean(-1, keepdim=True), change.amax(-1, keepdim=True), new.mean(-1, keepdim=True),
                      mask.unsqueeze(-1).to(move.dtype)], -1)


def gain_feature(gain_db: torch.Tensor) -> torch.Tensor:
    return (gain_db + 100.0) / 10.0  # ~[-1, 2] for gains of -110..-80 dB


def agent_ids(position: torch.Tensor, expected: int) -> torch.Tensor:
    """A one-hot of each UAV's index ``[*B, N, N]`` (MAPPO's agent id), for a network built for
    ``expected`` UAVs: it breaks the symmetry of a shared network between co-located UAVs."""
    n = position.shape[-2]
    if n != expected:
        raise ValueError(f"agent ids: the network was built for {expected} UAVs, given {n}")
    return torch.eye(n, dtype=position.dtype, device=position.device).expand(*position.shape[:-2], n, n)


def distinct_rows(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(the distinct rows of ``x`` [R, ...], the index of each row's one), sorted, so deterministic."""
    if bool((x == x[:1]).all()):  # static users: one snapshot (and no sort)
        return x[:1], torch.zeros(x.shape[0], dtype=torch.long, device=x.device)
    distinct, inverse = torch.unique(x.reshape(x.shape[0], -1), dim=0, return_inverse=True)
    return distinct.view(-1, *x.shape[1:]), inverse
