#!/usr/bin/env python
"""A designer's freeform polygon mesh made self-supporting: thrust network, force diagram and pictures.

The designer's model here is the catalogue's ``hex-shell`` (hexagonal faces over a 16 m x 12 m elliptical plan,
undulating, rise 4 m), exported as an OBJ drawn in millimetres, as a CAD tool would write it. The script reads it
back like any designer's file (:func:`formfind.formats.read_any` with ``units="mm"``; a ``.3dm``, ``.dxf``,
``.stl``, ``.vtp`` or COMPAS ``.json`` file goes through the same call), supports it on its outer rim, loads it by
its self-weight (8 cm of 20 kN/m³ masonry) and finds the nearest compression-only thrust network (the
multiplicative update of Herholz et al., eq. 12, accelerated). Then it writes into ``-o OUTDIR``:

* ``designer_shell_mm.obj`` - the "designer's file" that was read;
* ``result/`` - the result folder of CONTRACT.md (result.json, network.obj/.vtp, forces.csv, reactions.csv, the
  force diagram as OBJ/SVG/JSON, ``network.png``, ``force_diagram.png``, ``convergence.png``, ``report.html``);
* ``displacement.png`` - the shell coloured by how far each vertex moved from the design (as in the paper's
  Figure 3), ``network_top.png`` - the network seen from above;
* ``freeform_shell.png`` - the pictures side by side.

Usage::

    python examples/freeform_shell.py -o out/freeform_shell          # 1000 vertices
    python examples/freeform_shell.py --fast -o /tmp/freeform         # 120 vertices, quick check

Exit code 0 when the run converged, 1 when it did not (the best exact state is still written).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from formfind import viz
from formfind.formats import read_mesh_file, write_any
from formfind.loads import LoadCase
from formfind.output import write_result_folder
from formfind.structures import load_structure
from formfind.supports import resolve_supports
from formfind.thrust import ThrustNetwork, form_find


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                epilog="example: python examples/freeform_shell.py --fast -o /tmp/freeform")
    p.add_argument("-o", "--out", default="out/freeform_shell", help="output folder (default out/freeform_shell)")
    p.add_argument("--fast", action="store_true", help="small mesh and looser tolerance (a quick check)")
    p.add_argument("--size", type=int, default=None, help="target vertex count (default 1000, --fast 120)")
    p.add_argument("--tol", type=float, default=1e-6, help="tolerance of the update (default 1e-6)")
    p.add_argument("--thickness", type=float, default=0.08, help="shell thickness in m (default 0.08)")
    return p.parse_args(argv)


def designer_file(outdir: Path, size: int) -> Path:
    """Export the catalogue hex-shell as an OBJ in millimetres, as a designer's CAD model would be."""
    shell = load_structure("hex-shell", size=size)
    return write_any(outdir / "designer_shell_mm.obj", shell.mesh, vertices=shell.mesh.vertices * 1000.0)


def main(argv=None) -> int:
    args = parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    size = args.size or (120 if args.fast else 1000)
    picture = (800, 600) if args.fast else (1200, 900)
    t0 = time.perf_counter()

    source = designer_file(out, size)
    model = read_mesh_file(source, units="mm")           # the designer's file, converted to metres once
    mesh = model.mesh
    supports = resolve_supports(mesh, "outer")            # the outer rim rests on the ground
    network = ThrustNetwork(mesh, supports, LoadCase(thickness=args.thickness, unit_weight=20.0),
                            name="freeform hex shell")
    result = form_find(network, tol=args.tol, max_iters=2000 if args.fast else 5000)

    command = " ".join([Path(sys.argv[0]).name] + (sys.argv[1:] if argv is None else list(argv)))
    summary = write_result_folder(result, out / "result", command=command, input_path=source,
                                  extra_summary={"input_units": model.units, "input_file": source.name})
    viz.render_displacement(out / "displacement.png", mesh, result.vertices, mesh.vertices,
                            title="displacement from the design (m)", size=picture)
    viz.render_network(out / "network_top.png", mesh, result.vertices, result.forces["force"], supports,
                       reactions=result.reactions, input_vertices=mesh.vertices, view="top",
                       title="thrust network, plan", size=picture)
    pictures = [out / "result" / "network.png", out / "result" / "force_diagram.png", out / "displacement.png",
                out / "network_top.png"]
    viz.contact_sheet(out / "freeform_shell.png", pictures,
                      labels=["thrust network", "form | force diagram", "displacement", "plan"], ncols=2,
                      title=f"freeform hex shell: {mesh.n_vertices} vertices, {mesh.n_faces} polygon faces")

    degrees = np.bincount(mesh.face_degrees)
    print(f"designer's file {source.name}: {mesh.n_vertices} vertices, {mesh.n_faces} faces "
          f"({', '.join(f'{int(c)} with {d} sides' for d, c in enumerate(degrees) if c)}), read in {model.units}")
    print(f"{result.status}: {result.iterations} iterations, residual {summary['residual_max_rel']:.2e}, "
          f"deviation_max {summary['deviation_max']:.3g} of the diagonal, forces "
          f"{summary['min_force']:.3g}..{summary['max_force']:.3g} kN, total load {summary['total_load']:.4g} kN, "
          f"dual closure {summary.get('dual_closure_max')}")
    print(f"wrote {out} ({time.perf_counter() - t0:.1f} s)")
    return 0 if result.converged else 1


if __name__ == "__main__":
    sys.exit(main())
