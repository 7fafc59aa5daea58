"""Reported metrics (unweighted, as in the paper's figures) from per-user rates.

All functions reduce the last (user) axis and keep any leading batch / slot axes,
so "per slot" is just calling them on ``[T, K]`` and "mean" is ``.mean(0)``.
"""

from __future__ import annotations

import torch

METRIC_KEYS = ("total_mbps", "priority_mbps", "per_user_mbps", "outage_fraction", "jain", "utility")


def jain_fairness(rate: torch.Tensor) -> torch.Tensor:
    """(sum R)^2 / (K sum R^2), in [1/K, 1]; 0 when every rate is 0."""
    k = rate.shape[-1]
    num = rate.sum(-1).square()
    den = k * rate.square().sum(-1)
    return torch.where(den > 0, num / den.clamp_min(1e-30), torch.zeros_like(num))


def uplink_metrics(
    rate_bps: torch.Tensor, outage: torch.Tensor, priority: torch.Tensor, weights: torch.Tensor, with_jain: bool = True
) -> dict[str, torch.Tensor]:
    """Metrics of ``[..., K]`` rates: totals in Mbps, outage fraction, Jain, weighted utility.

    ``with_jain=False`` skips the fairness index (the environment's per-step hot path).
    """
    mbps = rate_bps * 1e-6
    out = {
        "total_mbps": mbps.sum(-1),
        "priority_mbps": (mbps * priority).sum(-1),
        "per_user_mbps": mbps,
        "outage_fraction": outage.float().mean(-1),
        "utility": (mbps * weights).sum(-1),
    }
    if with_jain:
        out["jain"] = jain_fairness(mbps)
    return out


def mean_over(metrics: dict[str, torch.Tensor], dims) -> dict[str, torch.Tensor]:
    """Average each metric over leading ``dims`` (draws, slots, seeds)."""
    return {k: v.float().mean(dim=dims) for k, v in metrics.items()}


def to_jsonable(metrics: dict[str, torch.Tensor]) -> dict:
    """Plain floats (and a list for per-user rates), in METRIC_KEYS order."""
    out = {}
    for k in METRIC_KEYS:
        v = metrics[k].detach().cpu()
        out[k] = v.tolist() if k == "per_user_mbps" else float(v)
    return out
