"""The explicit city against the sigmoid it is meant to follow: LoS fraction per elevation bin.

    python experiments/studies/city_los.py                      # 200 cities per environment -> experiments/results/city_los/
    python experiments/studies/city_los.py --table-only         # the table again from the committed records
    python experiments/studies/city_los.py --cities 20 --out /tmp/city_los   # a quick look

For each ITU-R P.1410 environment (rl_uav.physics.city.ENVIRONMENTS), ``--cities`` fresh
cities are drawn (one seeded stream per environment); in each, ``--links`` links per
5-degree elevation bin from a street-level user (outdoors) to a UAV at ``--altitude`` m,
azimuth uniform. The records (records.json) hold, per environment and bin, the links drawn,
how many were LoS and the sigmoid's mean P_LoS over the same links' elevations, with the
per-city LoS counts (for a spread over cities); table.md is made from them alone.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

from rl_uav.physics.channel import LOS_PRESETS, los_probability
from rl_uav.physics.city import ENVIRONMENTS, elevation_sample
from rl_uav.reporting.docs import put_between_markers
from rl_uav.reporting.cities import los_table

MARKER = "city_los"  # the table's place in docs/findings/cities.md
HERE = Path(__file__).resolve().parents[1] / "results" / "city_los"
TOLERANCE = 0.05  # the issue's: each bin's LoS fraction within 0.05 of the sigmoid


def measure(environment: str, cities: int, links: int, altitude_m: float, seed: int, bin_deg: float = 5.0) -> dict:
    edges = torch.arange(bin_deg, 90.0 + 1e-9, bin_deg)
    gen = torch.Generator().manual_seed(seed)
    theta, los, _ = elevation_sample(environment, cities, links, edges, altitude_m, gen)
    a, b = LOS_PRESETS[environment]
    return {
        "environment": environment,
        "itu": dict(zip(("alpha", "beta", "gamma"), ENVIRONMENTS[environment])),
        "sigmoid": {"a": a, "b": b},
        "bins_deg": [[float(lo), float(hi)] for lo, hi in zip(edges[:-1], edges[1:])],
        "links_per_bin": cities * links,
        "los_links": los.sum((0, 2)).tolist(),
        "sigmoid_mean": los_probability(theta, a, b).mean((0, 2)).tolist(),
        "los_per_city": los.sum(2).T.tolist(),  # [bin][city]
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--cities", type=int, default=200)
    p.add_argument("--links", type=int, default=50, help="links per city and elevation bin")
    p.add_argument("--altitude", type=float, default=100.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=HERE)
    p.add_argument("--docs", type=Path, default=None, help="also put the table into this page, between its markers")
    p.add_argument("--table-only", action="store_true", help="rewrite table.md from the records in --out")
    args = p.parse_args(argv)
    for name, value, lo in (("--cities", args.cities, 1), ("--links", args.links, 1), ("--altitude", args.altitude, 2)):
        if value < lo:
            print(f"{name} must be >= {lo}, got {value}", file=sys.stderr)
            return 2
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "records.json"
    if args.table_only:
        if not path.is_file():
            print(f"--table-only: no records at {path}", file=sys.stderr)
            return 2
        records = json.loads(path.read_text())
    else:
        t0 = time.perf_counter()
        envs = [measure(env, args.cities, args.links, args.altitude, args.seed + i) for i, env in enumerate(ENVIRONMENTS)]
        records = {"cities": args.cities, "links": args.links, "altitude_m": args.altitude, "seed": args.seed,
                   "tolerance": TOLERANCE, "seconds": time.perf_counter() - t0, "environments": envs}
        path.write_text(json.dumps(records) + "\n")
    text = los_table(records)
    (args.out / "table.md").write_text(text)
    if args.docs is not None:
        put_between_markers(args.docs, MARKER, text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
