#!/usr/bin/env python
"""A cross vault on its four corners and a fan vault on columns: thrust networks, reactions and pictures.

Two classic masonry tasks from the catalogue:

* ``cross-vault`` - a groin vault on a 10 m square, rise 2.5 m, standing on four corner supports only (its edges
  are free arches), with a 5 kN crown load besides the self-weight;
* ``fan-vault`` - a shell over a 12 m square carried by four interior columns at (+-3, +-3) and the four corners
  (conoids rising from each column, free boundary arches).

Each is form-found (the multiplicative update of Herholz et al., eq. 12, accelerated), and the script writes into
``-o OUTDIR``:

* ``<name>/`` - the result folder of CONTRACT.md (result.json, network.obj/.vtp, forces.csv, reactions.csv, force
  diagram, ``network.png``, ``force_diagram.png``, ``convergence.png``, ``report.html``);
* ``<name>_displacement.png`` - displacement from the input geometry;
* ``columns.md`` / ``columns.csv`` - per structure the reaction at every support (kN): what each column or corner
  carries vertically and the horizontal thrust it must resist (buttress or tie);
* ``cross_vault_and_fan_vault.png`` - all pictures on one sheet.

Usage::

    python examples/cross_vault_and_dome_on_columns.py -o out/columns          # catalogue sizes (~1000 vertices)
    python examples/cross_vault_and_dome_on_columns.py --fast -o /tmp/columns   # 100-170 vertices

Exit code 0 when both runs converged, 1 otherwise (every file is still written).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from formfind import viz
from formfind.io import atomic_write_text
from formfind.output import write_result_folder
from formfind.structures import load_structure
from formfind.thrust import ThrustNetwork, form_find

STRUCTURES = ("cross-vault", "fan-vault")
#: Sizes of --fast (the fan vault's grid must have vertices at its columns, +-3 m: 13 x 13 over 12 m).
FAST_SIZES = {"cross-vault": 100, "fan-vault": 169}


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                epilog="example: python examples/cross_vault_and_dome_on_columns.py --fast "
                                       "-o /tmp/columns")
    p.add_argument("-o", "--out", default="out/columns", help="output folder (default out/columns)")
    p.add_argument("--fast", action="store_true", help="small meshes (100-170 vertices) for a quick check")
    p.add_argument("--size", type=int, default=None, help="target vertex count (default: the catalogue's)")
    p.add_argument("--tol", type=float, default=1e-6, help="tolerance of the update (default 1e-6)")
    return p.parse_args(argv)


def support_table(name: str, result) -> list[dict]:
    """One row per support: position (m), vertical reaction and horizontal thrust (kN)."""
    x = result.vertices[result.supports]
    r = result.reactions
    return [{"structure": name, "vertex": int(s), "x": float(p[0]), "y": float(p[1]), "z": float(p[2]),
             "vertical_kN": float(q[2]), "horizontal_kN": float(np.hypot(q[0], q[1]))}
            for s, p, q in zip(result.supports.tolist(), x, r)]


def main(argv=None) -> int:
    args = parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    command = " ".join([Path(sys.argv[0]).name] + (sys.argv[1:] if argv is None else list(argv)))
    rows, pictures, labels, ok = [], [], [], True
    for name in STRUCTURES:
        size = args.size or (FAST_SIZES[name] if args.fast else None)
        structure = load_structure(name, size=size)
        result = form_find(ThrustNetwork.from_structure(structure), tol=args.tol,
                           max_iters=2000 if args.fast else 5000)
        ok &= bool(result.converged)
        s = write_result_folder(result, out / name, command=command)
        viz.render_displacement(out / f"{name}_displacement.png", structure.mesh, result.vertices,
                                structure.mesh.vertices, title=f"{name}: displacement from the input (m)",
                                size=(800, 600) if args.fast else (1200, 900))
        rows += support_table(name, result)
        pictures += [out / name / "network.png", out / name / "force_diagram.png", out / f"{name}_displacement.png"]
        labels += [f"{name}: thrust network", f"{name}: form | force", f"{name}: displacement"]
        print(f"{name}: {structure.mesh.n_vertices} vertices, {len(result.supports)} supports, {result.status} in "
              f"{result.iterations} iterations, residual {s['residual_max_rel']:.2e}, deviation_max "
              f"{s['deviation_max']:.3g}, total load {s['total_load']:.4g} kN, max force {s['max_force']:.4g} kN")
    viz.contact_sheet(out / "cross_vault_and_fan_vault.png", pictures, labels=labels, ncols=3,
                      title="cross vault on corners, fan vault on columns")

    header = ["structure", "vertex", "x", "y", "z", "vertical_kN", "horizontal_kN"]
    atomic_write_text(out / "columns.csv", "\n".join([",".join(header)] + [
        ",".join(repr(r[k]) if isinstance(r[k], float) else str(r[k]) for k in header) for r in rows]) + "\n")
    md = ["| structure | vertex | x (m) | y (m) | vertical (kN) | horizontal thrust (kN) |",
          "| --- | ---: | ---: | ---: | ---: | ---: |"]
    md += [f"| {r['structure']} | {r['vertex']} | {r['x']:.3f} | {r['y']:.3f} | {r['vertical_kN']:.3f} | "
           f"{r['horizontal_kN']:.3f} |" for r in rows]
    atomic_write_text(out / "columns.md", "\n".join(md) + "\n")
    print(f"wrote {out} ({time.perf_counter() - t0:.1f} s)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
