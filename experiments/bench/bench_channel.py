"""Deployment evaluations per second of the uplink model.

    python experiments/bench/bench_channel.py [--repeat 5]

Free positions: uplink_rates on [B, N, 2] UAV positions (path loss computed).
Candidate table: CandidateGainTable.uplink on [B, N] indices (path loss precomputed).
Mean channel (stage 1's J) and Rayleigh fading (drawn inside the timed region).
Goals on a 2-core machine at B=1e5, N=3, K=100: >= 2e5/s free, >= 1e6/s table.

A second table times the association's first argmax over UAVs (``first_argmax``: the
maxima found by arithmetic) against the same argmax found with a bool comparison
(``x == max``, the form it replaced), on the link shapes of a batched env step.
"""

from __future__ import annotations

import argparse
import time

import torch

from rl_uav.physics import CandidateGainTable, ChannelConfig, rayleigh_fading, uplink_rates
from rl_uav.physics.channel import first_argmax


def argmax_by_comparison(x):
    """The first argmax over axis -2 with a bool comparison: the reference ``first_argmax`` replaced."""
    n = x.shape[-2]
    top = x.amax(-2, keepdim=True)
    rank = torch.arange(n, 0, -1, dtype=x.dtype).unsqueeze(-1)
    return top.squeeze(-2), (n - torch.where(x == top, rank, 0.0).amax(-2)).long()


def rate_per_s(fn, batch, repeat):
    fn()  # warm-up
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return batch / best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--chunk", type=int, default=1024, help="deployments per call inside a large batch")
    args = ap.parse_args()
    g = torch.Generator().manual_seed(0)
    rows = []
    for n, k, batches in [(3, 100, [1, 1_000, 100_000]), (10, 1000, [1, 1_000, 10_000])]:
        users = torch.rand(k, 2, generator=g) * 1000
        cand = torch.rand(200, 2, generator=g) * 1000
        for fading in ["none", "rayleigh"]:
            cfg = ChannelConfig(fading=fading)
            table = CandidateGainTable(cand, users, 100.0, cfg)
            for b in batches:
                pos = torch.rand(b, n, 2, generator=g) * 1000
                idx = torch.randint(200, (b, n), generator=g)

                def chunks(fn):
                    def run():
                        for s in range(0, b, args.chunk):
                            e = min(b, s + args.chunk)
                            f = rayleigh_fading((e - s, n, k), g) if fading == "rayleigh" else None
                            fn(s, e, f)
                    return run

                free = chunks(lambda s, e, f: uplink_rates(pos[s:e], users, 100.0, cfg, f).rate_bps)
                tab = chunks(lambda s, e, f: table.uplink(idx[s:e], fading=f).rate_bps)
                with torch.inference_mode():
                    rows.append((n, k, fading, b, rate_per_s(free, b, args.repeat), rate_per_s(tab, b, args.repeat)))
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}, chunk {args.chunk}")
    print(f"{'N':>3} {'K':>5} {'fading':>8} {'batch':>8} {'free [dep/s]':>14} {'table [dep/s]':>14}")
    for n, k, f, b, r1, r2 in rows:
        print(f"{n:>3} {k:>5} {f:>8} {b:>8} {r1:>14.3g} {r2:>14.3g}")
    print(f"\n{'links [B, N, K]':>22} {'comparison [ms]':>16} {'arithmetic [ms]':>16} {'speed-up':>9}")
    for shape in [(1024, 3, 100), (20, 10, 1000), (20, 20, 2000), (20, 9, 10, 1000)]:
        x = 10.0 ** (-8.0 - 5.0 * torch.rand(shape, generator=g))
        assert torch.equal(first_argmax(x)[1], argmax_by_comparison(x)[1])
        old, new = (1e3 / rate_per_s(lambda f=f: f(x), 1, 20 * args.repeat) for f in (argmax_by_comparison, first_argmax))
        print(f"{str(list(shape)):>22} {old:>16.3f} {new:>16.3f} {old / new:>8.1f}x")


if __name__ == "__main__":
    main()
