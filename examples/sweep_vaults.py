"""Sweep a family of pavilion vaults over rise, shell thickness and support layout (examples/sweep_vaults.toml).

Every variant is a thrust network found by the multiplicative update (eq. 12 of Herholz et al.); the sweep runs
on a local Dask cluster (or serially with ``--workers 0``, or on an existing cluster with ``--scheduler``) and
writes ``OUTDIR/sweep.csv``, ``sweep.parquet``, ``summary.png``, ``contact_sheet.png`` and one result folder per
variant. Rerunning the same command resumes: finished variants are skipped.

Under self-weight alone every load scales with the thickness, so the form found is the same and the thrust is
proportional to it: the script checks that ``total_thrust / total_load`` does not depend on the thickness, and
prints it per rise and support layout (a shallower vault pushes harder: roughly ``1 / rise``).

    python examples/sweep_vaults.py -o out/sweep_vaults            # 18 variants at 400 vertices
    python examples/sweep_vaults.py --fast -o out/sweep_vaults     # 8 variants at 80 vertices (the test)
"""
from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

HERE = Path(__file__).resolve().parent


def build_spec(fast: bool) -> dict:
    raw = tomllib.loads((HERE / "sweep_vaults.toml").read_text(encoding="utf-8"))
    if fast:
        raw["base"]["size"] = 80
        raw["parameters"]["generator.rise"] = [1.5, 3.5]
        raw["parameters"]["thickness"] = [0.05, 0.2]
    return raw


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-o", "--out", default="out/sweep_vaults", help="output folder (resumed if it exists)")
    p.add_argument("--fast", action="store_true", help="8 small variants (80 vertices) instead of 18 at 400")
    p.add_argument("--workers", type=int, default=None, help="local Dask workers (default one per core; 0 = serial)")
    p.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")
    args = p.parse_args(argv)

    from formfind.sweep import read_sweep_spec, run_sweep

    spec = read_sweep_spec(build_spec(args.fast), base_dir=HERE)
    res = run_sweep(spec, args.out, workers=args.workers, scheduler=args.scheduler,
                    command=f"python examples/sweep_vaults.py {' '.join(sys.argv[1:])}")
    print(f"{res.n_variants} variants ({res.n_run} run now, {res.n_skipped} done before, {res.n_failed} failed) "
          f"in {res.time_s:.1f} s -> {res.files['csv']}")
    ok = [r for r in res.rows if r["converged"]]
    print(f"{'supports':38s} {'rise (m)':>8s} {'thrust/load':>12s} {'spread over thickness':>22s}")
    worst = 0.0
    groups: dict[tuple, list[float]] = {}
    for r in ok:
        groups.setdefault((r["supports"], r["generator.rise"]), []).append(r["total_thrust"] / r["total_load"])
    for (sup, rise), ratios in sorted(groups.items()):
        spread = (max(ratios) - min(ratios)) / max(ratios)
        worst = max(worst, spread)
        print(f"{sup:38s} {rise:8.2f} {sum(ratios) / len(ratios):12.4f} {spread:22.1e}")
    for r in res.rows:
        if not r["converged"]:
            print(f"not converged: {r['label']}: {r['status']} {r['error']}")
    print(f"summary plot: {res.files['summary_plot']}; contact sheet: {res.files['contact_sheet']}")
    if worst > 1e-4:  # the same fixed point, each run stopped within tol = 1e-6
        print(f"thrust / load varies by {worst:.2e} with the thickness: expected a constant", file=sys.stderr)
        return 1
    return 0 if len(ok) == res.n_variants else 1


if __name__ == "__main__":  # the guard matters: Dask starts its worker processes by spawning
    raise SystemExit(main())
