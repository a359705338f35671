#!/usr/bin/env python
"""Rerun the experiments of Section 5 of Herholz, Kyprianidis, Alexa, "Perfect Laplacians for Polygon Meshes".

For every mesh class (random Delaunay triangulations of the unit square and the unit disc, the same with about 20 %
of the interior edges flipped, polygon meshes with convex and with non-convex faces; about 50 vertices each) it
generates ``--count`` random meshes (seeded: mesh ``i`` of class ``c`` uses ``numpy.random.default_rng([seed, c,
i])``), runs Algorithm 1 with the plain update (``accel="none"``, the paper's) and with the accelerated update
(``accel="anderson"``) to ``--tol`` (default 1e-6, formfind's estimated distance to the fixed point relative to the
bounding-box diagonal), runs the existence LP of Section 4 once per mesh, and writes into ``-o OUTDIR``:

* ``section5.md`` / ``section5.csv``: one row per class (and one for the Schönhardt shadow of Figure 2): converged
  share (plain, accelerated), iterations to tol (median / max; over the converged runs), the iteration at which
  the paper's own criterion ``max |x^k - x^(k-1)| < tol`` (relative) was first met, displacement of the plain
  result from the input (``deviation_max``, median / max), mean number of vanishing edges, runs with flipped
  faces, and the LP verdict counts;
* ``runs.csv``: one row per mesh;
* ``figure1_<class>.png`` and ``figure2_schoenhardt.png``: the input and iterations 1, 5, 20 (Figure 2: 1, 5, 10,
  50) of the plain update, faces drawn as polygons, flipped faces in red. Iteration ``k`` is the embedding of the
  ``k``-th solve (iteration 1 is the Tutte embedding with all weights 1).

Usage::

    python examples/reproduce_section5.py                  # 1000 meshes per class
    python examples/reproduce_section5.py --count 200 -j 2
    python examples/reproduce_section5.py --fast -o /tmp/s5  # 10 per class, quick check

Every file is written to a temporary name and renamed into place, so a file on disk is whole.
"""
from __future__ import annotations

import argparse
import csv
import io
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from formfind import testing as T
from formfind.perfect import existence_lp, flipped_faces, perfect_laplacian

CLASSES = {
    "delaunay_square": "Delaunay, unit square",
    "delaunay_disc": "Delaunay, unit disc",
    "flipped": "Delaunay with 20% edges flipped (square/disc alternating)",
    "polygon_convex": "polygon mesh, convex faces",
    "polygon_nonconvex": "polygon mesh, non-convex faces",
}
CLASS_INDEX = {name: k for k, name in enumerate(CLASSES)}


def make_mesh(cls: str, i: int, seed: int):
    rng = np.random.default_rng([seed, CLASS_INDEX[cls], i])
    if cls == "flipped":
        return T.flipped_delaunay("square" if i % 2 == 0 else "disc", 50, 0.2, rng)
    return T.make_class_mesh(cls, rng)


def _paper_iterations(history: dict, tol: float):
    """First iteration with max |x^k - x^(k-1)| / diag < tol (Algorithm 1, line 6), or None."""
    ch = np.asarray(history["change"], dtype=float)
    hit = np.flatnonzero(ch[1:] < tol)
    return int(hit[0] + 1) if hit.size else None


def run_mesh(mesh, tol: float, max_iters: int, backend: str) -> dict:
    common = dict(tol=tol, max_iters=max_iters, backend=backend, check_existence=False)
    plain = perfect_laplacian(mesh, accel="none", **common)
    acc = perfect_laplacian(mesh, accel="anderson", **common)
    ex = existence_lp(mesh, mesh.boundary_vertex_mask)
    w = plain.weights[plain.active]
    return {
        "n_vertices": mesh.n_vertices, "n_faces": mesh.n_faces, "max_degree": int(mesh.face_degrees.max()),
        "n_nonconvex_input": int(len(T.nonconvex_faces(mesh))),
        "plain_converged": bool(plain.converged), "plain_status": plain.status,
        "plain_iterations": int(plain.iterations),
        "paper_iterations": _paper_iterations(plain.history, tol),
        "accel_converged": bool(acc.converged), "accel_status": acc.status,
        "accel_iterations": int(acc.iterations),
        "displacement": float(plain.deviation["deviation_max"]),
        "displacement_accel": float(acc.deviation["deviation_max"]),
        "vanishing_edges": int(len(plain.vanishing_edges)),
        "min_weight_rel": float(w.min() / w.max()) if w.size else float("nan"),
        "flipped_faces": int(len(plain.extra.get("flipped_faces", []))),
        "nonconvex_output": int(len(T.nonconvex_faces(mesh, plain.vertices, tol=1e-6))),
        "residual": float(plain.residual_max_rel),
        "lp_verdict": ex["verdict"],
    }


def _job(args):
    cls, i, seed, tol, max_iters, backend = args
    t0 = time.perf_counter()
    mesh = make_mesh(cls, i, seed)
    row = {"class": cls, "index": i}
    row.update(run_mesh(mesh, tol, max_iters, backend))
    row["time_s"] = time.perf_counter() - t0
    return row


# ---------------------------------------------------------------------------------------------- tables
def _med_max(vals):
    v = [x for x in vals if x is not None]
    if not v:
        return "-", "-"
    return f"{np.median(v):g}", f"{np.max(v):g}"


def summarise(rows: list[dict], label: str) -> dict:
    n = len(rows)
    pc = [r for r in rows if r["plain_converged"]]
    ac = [r for r in rows if r["accel_converged"]]
    verdicts = [r["lp_verdict"] for r in rows]
    disp = [r["displacement"] for r in rows]
    out = {
        "class": label, "meshes": n,
        "converged_plain": len(pc) / n, "converged_accel": len(ac) / n,
        "iters_plain_median": _med_max([r["plain_iterations"] for r in pc])[0],
        "iters_plain_max": _med_max([r["plain_iterations"] for r in pc])[1],
        "iters_accel_median": _med_max([r["accel_iterations"] for r in ac])[0],
        "iters_accel_max": _med_max([r["accel_iterations"] for r in ac])[1],
        "iters_paper_median": _med_max([r["paper_iterations"] for r in rows])[0],
        "iters_paper_max": _med_max([r["paper_iterations"] for r in rows])[1],
        "displacement_median": f"{np.median(disp):.3g}", "displacement_max": f"{np.max(disp):.3g}",
        "vanishing_edges_mean": f"{np.mean([r['vanishing_edges'] for r in rows]):.3g}",
        "runs_with_flipped_faces": sum(r["flipped_faces"] > 0 for r in rows),
        "lp_strict": verdicts.count("strict"), "lp_nonnegative": verdicts.count("nonnegative"),
        "lp_none": verdicts.count("none"),
    }
    return out


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_tables(outdir: Path, summary: list[dict], rows: list[dict], meta: str) -> None:
    keys = list(summary[0])
    buf = io.StringIO()
    wr = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    wr.writeheader()
    for s in summary:
        wr.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in s.items()})
    _atomic_write_text(outdir / "section5.csv", buf.getvalue())
    rkeys = list(rows[0])
    buf = io.StringIO()
    wr = csv.DictWriter(buf, fieldnames=rkeys, lineterminator="\n")
    wr.writeheader()
    for r in rows:
        wr.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    _atomic_write_text(outdir / "runs.csv", buf.getvalue())
    head = ["class", "meshes", "converged (plain / accel)", "iters to tol, plain (median / max)",
            "iters to tol, accel (median / max)", "paper criterion iters (median / max)",
            "displacement (median / max)", "vanishing edges (mean)", "runs with flipped faces",
            "LP strict / nonneg / none"]
    lines = ["# Section 5 reproduction", "", meta, "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in summary:
        lines.append("| " + " | ".join([
            s["class"], str(s["meshes"]), f"{s['converged_plain']:.3f} / {s['converged_accel']:.3f}",
            f"{s['iters_plain_median']} / {s['iters_plain_max']}", f"{s['iters_accel_median']} / {s['iters_accel_max']}",
            f"{s['iters_paper_median']} / {s['iters_paper_max']}",
            f"{s['displacement_median']} / {s['displacement_max']}", s["vanishing_edges_mean"],
            str(s["runs_with_flipped_faces"]),
            f"{s['lp_strict']} / {s['lp_nonnegative']} / {s['lp_none']}"]) + " |")
    lines += ["", "Iterations to tol count converged runs only (formfind's stopping rule: estimated distance to the "
              "fixed point <= tol, relative to the bounding-box diagonal). The paper criterion column is the first "
              "iteration of the plain run whose step max |x^k - x^(k-1)| is below tol (Algorithm 1, line 6). "
              "Displacement: deviation_max of the plain result from the input.", ""]
    _atomic_write_text(outdir / "section5.md", "\n".join(lines))


# ---------------------------------------------------------------------------------------------- pictures
def figure(path: Path, mesh, iterations=(1, 5, 20), title: str = "", backend: str = "splu") -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    last = max(iterations)
    res = perfect_laplacian(mesh, accel="none", tol=1e-15, max_iters=last, record_iterates=True,
                            backend=backend, check_existence=False)
    its = res.iterates  # its[k - 1]: positions of the k-th solve
    panels = [("input", mesh.vertices)]
    for k in iterations:
        panels.append((f"iteration {k}", its[min(k, len(its)) - 1]))
    fig = Figure(figsize=(3.0 * len(panels), 3.2))
    FigureCanvasAgg(fig)
    faces = mesh.faces
    for p, (label, x) in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), p + 1)
        flips = set(flipped_faces(mesh, x)["flipped"]) if p else set()
        polys = [x[f, :2] for f in faces]
        colors = ["#e04040" if t in flips else "#cfe0f5" for t in range(len(faces))]
        ax.add_collection(PolyCollection(polys, facecolors=colors, edgecolors="#203050", linewidths=0.6))
        ax.plot(x[:, 0], x[:, 1], "o", ms=1.5, color="#203050")
        lo, hi = mesh.vertices[:, :2].min(axis=0), mesh.vertices[:, :2].max(axis=0)
        pad = 0.05 * (hi - lo).max()
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_title(label + (f" ({len(flips)} flipped)" if flips else ""), fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}.png")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)


# ---------------------------------------------------------------------------------------------- main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--count", type=int, default=1000, help="random meshes per class (default 1000)")
    ap.add_argument("--fast", action="store_true", help="10 meshes per class, max 1000 iterations")
    ap.add_argument("-o", "--out", default="out/section5", help="output folder (default out/section5)")
    ap.add_argument("--tol", type=float, default=1e-6)
    ap.add_argument("--max-iters", type=int, default=None, help="default 3000 (1000 with --fast)")
    ap.add_argument("--seed", type=int, default=2017)
    ap.add_argument("--backend", default="splu", help="factorisation backend (default splu: fastest for ~50 "
                    "vertices)")
    ap.add_argument("-j", "--jobs", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--classes", default=",".join(CLASSES), help="comma-separated subset of " + ", ".join(CLASSES))
    ap.add_argument("--no-figures", action="store_true")
    args = ap.parse_args(argv)
    count = 10 if args.fast else args.count
    max_iters = args.max_iters or (1000 if args.fast else 3000)
    classes = [c for c in args.classes.split(",") if c]
    for c in classes:
        if c not in CLASSES:
            print(f"error: unknown class {c!r}; choose from {', '.join(CLASSES)}", file=sys.stderr)
            return 2
    outdir = Path(args.out)
    outdir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    jobs = [(c, i, args.seed, args.tol, max_iters, args.backend) for c in classes for i in range(count)]
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as pool:
            rows = list(pool.map(_job, jobs, chunksize=4))
    else:
        rows = [_job(j) for j in jobs]
    summary = [summarise([r for r in rows if r["class"] == c], c) for c in classes]
    # the Schönhardt shadow (one fixed mesh)
    sch = T.schoenhardt_shadow()
    srow = {"class": "schoenhardt", "index": 0}
    srow.update(run_mesh(sch, args.tol, max_iters, args.backend))
    rows.append(srow)
    summary.append(summarise([srow], "schoenhardt"))
    elapsed = time.perf_counter() - t0
    meta = (f"{count} meshes per class (about 50 vertices), tol {args.tol:g}, max_iters {max_iters}, seed "
            f"{args.seed}, backend {args.backend}; {elapsed:.0f} s with {args.jobs} processes.")
    write_tables(outdir, summary, rows, meta)
    if not args.no_figures:
        for c in classes:
            figure(outdir / f"figure1_{c}.png", make_mesh(c, 0, args.seed), (1, 5, 20), CLASSES[c], args.backend)
        figure(outdir / "figure2_schoenhardt.png", sch, (1, 5, 10, 50), "Schönhardt shadow", args.backend)
    print((outdir / "section5.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
