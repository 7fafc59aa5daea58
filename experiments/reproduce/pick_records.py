"""Pick the job records of a committed report that another report reuses.

    python experiments/reproduce/pick_records.py OUT.jsonl.gz SRC/runs.jsonl.gz \
        [--scenario-seeds 0-4] [--where channel.alpha_ol=0.8,1.0 ...] [--schemes ra_qagc,kmeans]

A report built from several studies (the deep learners beside the cheap schemes of the
ten-seed comparison on the same seeds, say) need not train those cheap jobs again: their
records are committed in that comparison's ``runs.jsonl.gz``. This writes the records of
SRC that match every filter, unchanged, one JSON line each, into OUT, which
``python -m rl_uav.report NEW OUT MORE`` reads in place of a folder. The report checks each
record again against its stored config, so a picked record vouches for nothing its folder
would not.

Filters (all must hold): ``--scenario-seeds`` and ``--seeds`` take ``A-B`` or ``A,B,C``;
``--where KEY=V1,V2`` keeps records whose resolved config has KEY (dotted) equal to one of
the values (compared as text, so ``0.8`` matches 0.8); ``--schemes`` matches the record's
``scheme``. A filter that matches no record is an error: a typo must not give an empty pick.
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
from pathlib import Path


def whole_numbers(text: str) -> set[int]:
    """argparse type: ``A-B`` (inclusive) or ``A,B,C``."""
    try:
        if "-" in text:
            low, high = (int(x) for x in text.split("-"))
            if low > high:
                raise ValueError
            return set(range(low, high + 1))
        return {int(x) for x in text.split(",")}
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be A-B or A,B,C (whole numbers), got {text!r}") from None


def condition(text: str) -> tuple[str, set[str]]:
    """argparse type: ``KEY=V1,V2``."""
    key, sep, values = text.partition("=")
    if not sep or not key or not values:
        raise argparse.ArgumentTypeError(f"must be KEY=VALUE[,VALUE...], got {text!r}")
    return key, set(values.split(","))


def lookup(config: dict | None, dotted: str):
    node = config
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def as_text(value) -> str:
    return json.dumps(value) if isinstance(value, (dict, list, bool)) or value is None else str(value)


def matches(record: dict, args) -> bool:
    results = record.get("results") or {}
    config = record.get("config")
    if args.scenario_seeds is not None and results.get("scenario_seed") not in args.scenario_seeds:
        return False
    if args.seeds is not None and results.get("seed") not in args.seeds:
        return False
    if args.schemes is not None and results.get("scheme") not in args.schemes:
        return False
    return all(as_text(lookup(config, key)) in values for key, values in args.where)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out", type=Path, help="the picked records (a .jsonl.gz the report reads)")
    p.add_argument("src", type=Path, nargs="+", help="committed runs.jsonl.gz archives")
    p.add_argument("--scenario-seeds", type=whole_numbers)
    p.add_argument("--seeds", type=whole_numbers)
    p.add_argument("--schemes", type=lambda t: set(t.split(",")))
    p.add_argument("--where", type=condition, action="append", default=[])
    args = p.parse_args(argv)
    picked, total = [], 0
    for src in args.src:
        if not src.is_file():
            print(f"error: {src}: no such archive", file=sys.stderr)
            return 2
        with gzip.open(src, "rt") as f:
            for n, line in enumerate(f, 1):
                total += 1
                try:
                    record = json.loads(line)
                except ValueError:
                    print(f"error: {src} line {n}: not a JSON record", file=sys.stderr)
                    return 2
                if matches(record, args):
                    picked.append(line if line.endswith("\n") else line + "\n")
    if not picked:
        print(f"error: no record of {total} in {', '.join(map(str, args.src))} matches the filters", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(args.out.name + ".tmp")
    with open(tmp, "wb") as raw, gzip.GzipFile(filename="", fileobj=raw, mode="wb", mtime=0) as f:
        f.write("".join(picked).encode())
    tmp.replace(args.out)
    print(f"{len(picked)} of {total} records -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
