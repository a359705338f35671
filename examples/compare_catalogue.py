"""A comparison study over the catalogue: every structure through the multiplicative update and IPOPT.

Writes ``comparison.csv``, ``comparison.md``, ``comparison.json``, ``comparison.png`` (RMS deviation against
time) and ``convergence.png`` into OUTDIR, and prints the Markdown table. Every figure comes from
``formfind.metrics``, so both methods are measured by the same definitions.

Run::

    python examples/compare_catalogue.py -o out/compare            # all 12 structures at ~150 vertices
    python examples/compare_catalogue.py --fast -o out/compare     # 3 structures at ~80 vertices (test suite)
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from formfind.compare import compare
from formfind.structures import list_structures

FAST = ("pavilion-vault", "hex-shell", "fan-vault")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                epilog="example: python examples/compare_catalogue.py --fast -o out/compare")
    p.add_argument("-o", "--out", default="out/compare", help="output folder")
    p.add_argument("--fast", action="store_true", help="3 structures, small meshes, no warm-up")
    p.add_argument("--size", type=int, default=None, help="target vertex count (default 150, fast 80)")
    p.add_argument("--time-limit", type=float, default=120.0, help="seconds per variant")
    args = p.parse_args(argv)
    names = list(FAST) if args.fast else [s.name for s in list_structures()]
    size = args.size or (80 if args.fast else 150)
    out = compare(names, sizes=[size], methods=("update", "ipopt"), time_limit=args.time_limit,
                  outdir=args.out, warm_start=True, warm_up=not args.fast,
                  command="python examples/compare_catalogue.py " + " ".join(argv or sys.argv[1:]))
    print((Path(args.out) / "comparison.md").read_text())
    bad = [r for r in out["rows"] if r["method"] == "update" and not r["converged"]]
    return 0 if not bad else 1


if __name__ == "__main__":
    raise SystemExit(main())
