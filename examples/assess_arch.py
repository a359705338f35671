"""Heyman's semicircular arch: minimum thickness (t/R ~ 0.1075, Milankovitch) and the thrust extremes.

Run ``python examples/assess_arch.py [-o OUTDIR] [--fast]``. Writes ``min_thickness.png``, ``min_thrust.png``,
``max_thrust.png`` (the thrust line inside the arch) and ``assess_arch.json`` (the figures) into OUTDIR.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from formfind.assess import (AssessOptions, arch_min_thickness, plot_section, semicircular_arch,
                             thrust_extremes)
from formfind.io import atomic_output_dir, atomic_write_text

CLASSICAL = 0.1075  # Milankovitch (1907); Heyman's approximate analysis gives 0.106


def run(outdir, fast=False) -> dict:
    n = 40 if fast else 200
    t0 = time.perf_counter()
    ratio, st_min, arch = arch_min_thickness(n_voussoirs=n)
    fig = {"n_voussoirs": n, "min_thickness_ratio": ratio, "classical": CLASSICAL,
           "relative_error": ratio / CLASSICAL - 1.0, "min_thickness_time_s": time.perf_counter() - t0,
           "min_thickness_thrust_kN": st_min.thrust}
    thick = semicircular_arch(n, 1.0, 0.15)
    lo, hi = thrust_extremes(thick, AssessOptions(pattern="fixed"))
    fig.update({"t_over_R": 0.15, "min_thrust_kN": lo.thrust, "max_thrust_kN": hi.thrust,
                "residual_max_rel": max(st_min.residual_max_rel, lo.residual_max_rel, hi.residual_max_rel),
                "bounds_ok": bool(st_min.bounds_ok and lo.bounds_ok and hi.bounds_ok)})
    with atomic_output_dir(outdir) as tmp:
        tmp = Path(tmp)
        plot_section(tmp / "min_thickness.png", arch, st_min,
                     title=f"minimum thickness t/R = {ratio:.5f} (classical {CLASSICAL})")
        plot_section(tmp / "min_thrust.png", thick, lo, title=f"t/R = 0.15: minimum thrust {lo.thrust:.4g} kN")
        plot_section(tmp / "max_thrust.png", thick, hi, title=f"t/R = 0.15: maximum thrust {hi.thrust:.4g} kN")
        atomic_write_text(tmp / "assess_arch.json", json.dumps(fig, indent=2) + "\n")
    return fig


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-o", "--out", default="out/assess_arch")
    p.add_argument("--fast", action="store_true", help="40 voussoirs instead of 200 (for the test)")
    a = p.parse_args()
    print(json.dumps(run(a.out, a.fast), indent=2))
