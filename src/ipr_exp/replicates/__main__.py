"""``python -m ipr_exp.replicates results/<profile>/replicates [--seeds 0,1,2]
[--also 0=results/<profile>]``: aggregate (again) the seed folders a replicate sweep wrote,
and any plain run's results folder given as a seed, without running anything."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ipr_exp.replicates.aggregate import aggregate


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ipr_exp.replicates", description=__doc__)
    ap.add_argument("replicates_dir", type=Path)
    ap.add_argument("--seeds", default=None, help="comma-separated (default: every seed<k>)")
    ap.add_argument("--level", type=float, default=0.95)
    ap.add_argument("--also", action="append", default=[], metavar="SEED=FOLDER",
                    help="a results folder of another run, as that seed (repeatable)")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")] if args.seeds else None
    try:
        also = {}
        for item in args.also:
            seed, sep, folder = item.partition("=")
            if not sep or not seed.strip().lstrip("-").isdigit():
                raise ValueError(f"--also {item!r}: expected SEED=FOLDER")
            also[int(seed)] = Path(folder)
        tables = aggregate(args.replicates_dir, seeds, args.level, also)
    except (FileNotFoundError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(tables["claims"][["claim", "estimate", "ci_low", "ci_high", "verdict"]]
          .to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
