"""Deployment evaluations per second of the uplink model.

    python experiments/bench_channel.py [--repeat 5]

Free positions: uplink_rates on [B, N, 2] UAV positions (path loss computed).
Candidate table: CandidateGainTable.uplink on [B, N] indices (path loss precomputed).
Mean channel (stage 1's J) and Rayleigh fading (drawn inside the timed region).
Goals on a 2-core machine at B=1e5, N=3, K=100: >= 2e5/s free, >= 1e6/s table.
"""

from __future__ import annotations

import argparse
import time

import torch

from rl_uav.physics import CandidateGainTable, ChannelConfig, rayleigh_fading, uplink_rates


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


if __name__ == "__main__":
    main()
