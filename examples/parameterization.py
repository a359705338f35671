#!/usr/bin/env python
"""Flip-free parameterization by the perfect Laplacian (Herholz et al., Section 6, Figure 6), as pictures.

For each mesh (a quad grid with one dart-shaped non-convex quad, where libigl's polygon Laplacian flips a face; a
bumpy triangle surface, where the cotangent Laplacian flips; and a noisy spherical cap of quads) it runs
:func:`formfind.param.parameterize` with the circle boundary and writes into ``-o OUTDIR``:

* ``<mesh>.png``: left, the mesh in space textured with a checkerboard through the perfect-Laplacian UV map;
  middle, the perfect UV layout over the same checkerboard; right, the competitor's UV layout (libigl polygon
  Laplacian, or the cotangent Laplacian on triangle meshes) with its flipped faces in red;
* ``<mesh>.obj``: the mesh with the perfect map as ``vt`` records;
* ``parameterization.md``: the metrics table of every mesh.

The checkerboard is drawn by subdividing every face (fan triangles, ``--subdiv`` steps per side) and colouring
each small triangle by the checker cell of its UV centroid, so it works with matplotlib alone (Agg, headless).

Usage::

    python examples/parameterization.py -o out/param-example
    python examples/parameterization.py --fast -o /tmp/pe       # smaller meshes, fewer iterations
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from formfind import testing as T
from formfind.io import atomic_output_dir, atomic_write_text, write_obj
from formfind.mesh import PolygonMesh
from formfind.param import parameterize


def dart_grid(n: int = 5) -> PolygonMesh:
    """``n`` x ``n`` quad grid of the unit square; the vertex next to the far corner pushed into the corner quad,
    which becomes a dart (non-convex)."""
    m = T.planar_grid(n)
    V = m.vertices.copy()
    v = (n + 1) * (n + 1) - 1 - (n + 1) - 1        # diagonal neighbour of the last corner
    V[v, :2] += 0.9 / n * np.array([1.0, 1.0])
    return PolygonMesh.from_faces(V, [f.tolist() for f in m.faces])


def bumpy_triangles(n: int = 6, seed: int = 3, amplitude: float = 0.25) -> PolygonMesh:
    """``n`` x ``n`` triangle grid with random heights: obtuse triangles in space, negative cotangent weights."""
    m = T.planar_grid(n, triangles=True)
    V = m.vertices.copy()
    V[:, 2] = amplitude * np.random.default_rng(seed).standard_normal(len(V))
    return PolygonMesh.from_faces(V, [f.tolist() for f in m.faces])


def checker_triangles(mesh: PolygonMesh, uv: np.ndarray, subdiv: int, cells: int = 8):
    """Fan-triangulate every face, subdivide each triangle ``subdiv`` times per side (barycentric grid, vectorised).

    Returns
    -------
    P : (t, 3, 3) small triangles in space; Q : (t, 3, 2) the same in UV; colour : (t,) 0/1 checker cell.
    """
    off, idx = mesh.face_offsets, mesh.face_indices
    deg = np.diff(off)
    # fan triangles (first corner, k, k + 1) of every face
    f_of = np.repeat(np.arange(mesh.n_faces), deg - 2)
    k = np.arange(len(f_of)) - np.repeat(np.cumsum(deg - 2) - (deg - 2), deg - 2)
    tri = np.column_stack([idx[off[f_of]], idx[off[f_of] + k + 1], idx[off[f_of] + k + 2]])
    # barycentric sub-triangles of a triangle: up and down triangles of the grid
    s = subdiv
    ij = [(i, j) for i in range(s) for j in range(s - i)]
    up = np.array([[(i, j), (i + 1, j), (i, j + 1)] for i, j in ij], dtype=float)
    dn = np.array([[(i + 1, j), (i + 1, j + 1), (i, j + 1)] for i, j in ij if i + j + 1 < s], dtype=float)
    sub = np.concatenate([up, dn]) / s                        # (q, 3, 2) barycentric (b1, b2)
    bary = np.concatenate([1 - sub.sum(axis=2, keepdims=True), sub], axis=2)   # (q, 3, 3)
    X, U = mesh.vertices[tri], uv[tri]                        # (t, 3, 3), (t, 3, 2)
    P = np.einsum("qcb,tbd->tqcd", bary, X).reshape(-1, 3, 3)
    Q = np.einsum("qcb,tbd->tqcd", bary, U).reshape(-1, 3, 2)
    c = Q.mean(axis=1)
    colour = (np.floor(c[:, 0] * cells) + np.floor(c[:, 1] * cells)).astype(int) % 2
    return P, Q, colour


def render(path: Path, name: str, mesh: PolygonMesh, result, competitor: str, subdiv: int) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = Figure(figsize=(13.5, 4.6), dpi=110)
    FigureCanvasAgg(fig)
    uv = result.uv
    P, Q, colour = checker_triangles(mesh, uv, subdiv)
    pal = np.array([[0.95, 0.95, 0.95, 1.0], [0.15, 0.25, 0.55, 1.0]])
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    ax.add_collection3d(Poly3DCollection(P, facecolors=pal[colour], edgecolors="none"))
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    mid, r = 0.5 * (lo + hi), 0.5 * float((hi - lo).max())
    ax.set_xlim(mid[0] - r, mid[0] + r)
    ax.set_ylim(mid[1] - r, mid[1] + r)
    ax.set_zlim(mid[2] - r, mid[2] + r)
    ax.view_init(elev=35, azim=-60)
    ax.set_axis_off()
    ax.set_title(f"{name}: checkerboard through the perfect map", fontsize=9)
    off, idx = mesh.face_offsets, mesh.face_indices
    polys = lambda u: [u[idx[off[f]:off[f + 1]]] for f in range(mesh.n_faces)]  # noqa: E731
    ax = fig.add_subplot(1, 3, 2)
    ax.add_collection(PolyCollection(Q, facecolors=pal[colour], edgecolors="none"))
    ax.add_collection(PolyCollection(polys(uv), facecolors="none", edgecolors=(0.9, 0.5, 0.1), linewidths=0.5))
    p = result.maps["perfect"]
    ax.set_title(f"perfect: {len(p.flipped)} flipped, conformal {p.distortion['conformal_mean']:.3f}", fontsize=9)
    m = result.maps[competitor]
    ax2 = fig.add_subplot(1, 3, 3)
    if m.uv is not None:
        col = np.full((mesh.n_faces, 4), (0.82, 0.88, 0.95, 1.0))
        col[m.degenerate] = (1.0, 0.6, 0.0, 1.0)
        col[m.flipped] = (0.9, 0.1, 0.1, 1.0)
        ax2.add_collection(PolyCollection(polys(m.uv), facecolors=col, edgecolors=(0.2, 0.2, 0.3), linewidths=0.4))
        bad = [m.uv[idx[off[f]:off[f + 1]]] for f in m.flipped]
        if bad:  # flipped faces are often slivers: outline them and ring their centres so they can be seen
            ax2.add_collection(PolyCollection(bad, facecolors=(0.9, 0.1, 0.1, 0.6), edgecolors="red",
                                              linewidths=2.0, zorder=3))
            cen = np.array([b.mean(axis=0) for b in bad])
            ax2.scatter(cen[:, 0], cen[:, 1], s=260, facecolors="none", edgecolors="red", linewidths=1.5, zorder=4)
        c = m.distortion.get("conformal_mean")
        ax2.set_title(f"{competitor}: {len(m.flipped)} flipped (red)" + (f", conformal {c:.3f}" if c else ""),
                      fontsize=9)
    else:
        ax2.set_title(f"{competitor}: failed ({m.message})", fontsize=9)
    for a in (ax, ax2):
        a.set_xlim(-0.05, 1.05)
        a.set_ylim(-0.05, 1.05)
        a.set_aspect("equal")
        a.set_xticks([])
        a.set_yticks([])
    tmp = path.with_name(path.name + ".part.png")
    fig.savefig(tmp)
    tmp.replace(path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--out", default="out/param-example", help="output folder (written atomically)")
    ap.add_argument("--fast", action="store_true", help="small meshes, 150 iterations, coarse texture")
    ap.add_argument("--subdiv", type=int, default=None, help="texture subdivisions per triangle side")
    args = ap.parse_args(argv)
    subdiv = args.subdiv or (4 if args.fast else 10)
    max_iters = 150 if args.fast else 2000
    meshes = {"dart_quads": (dart_grid(5 if args.fast else 8), "igl-polygon"),
              "bumpy_triangles": (bumpy_triangles(6 if args.fast else 10), "cotan"),
              "cap_quads": (T.spherical_cap_quads(6 if args.fast else 12, rng=0), "igl-polygon")}
    lines = ["# Parameterization example (circle boundary)", ""]
    with atomic_output_dir(args.out) as tmp:
        for name, (mesh, competitor) in meshes.items():
            r = parameterize(mesh, boundary="circle", max_iters=max_iters)
            render(tmp / f"{name}.png", name, mesh, r, competitor, subdiv)
            write_obj(tmp / f"{name}.obj", mesh, uv=r.uv)
            lines += [f"## {name} ({mesh.n_vertices} vertices, {mesh.n_faces} faces; {r.n_floored} weights "
                      f"floored)", "", r.table()]
            flips = {k: len(v.flipped) for k, v in r.maps.items()}
            print(f"{name}: flipped faces {flips}", file=sys.stderr)
        atomic_write_text(tmp / "parameterization.md", "\n".join(lines) + "\n")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
