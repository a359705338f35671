"""``formfind bench``: how fast is the update, and how far from the linear-algebra floor?

For each structure and size the benchmark measures

* **setup**: mesh generation + network + :class:`~formfind.laplacian.LaplacianSystem` creation (pattern, scatter
  matrix, symbolic analysis);
* the **accelerated run** (``--repeats N`` times, the figures from the run of median wall time, the repeats
  checked to agree bit for bit; Anderson on log-weights, :func:`formfind.thrust.form_find` or, for the planar grid,
  :func:`formfind.perfect.perfect_laplacian`): iterations, evaluations (one factorisation + solve each), status,
  and the time per iteration split into assembly / factorisation / solve (from ``LaplacianSystem.timings``) and
  update (the rest of the loop: right-hand sides, scale, residual, Anderson), and the total wall time;
* the **floor**: one numeric factorisation of the final matrix (median of 3, after a warm-up call) with the
  backend the run used, and for reference with every other installed backend; the ratio per-iteration / floor
  (target, measured and never asserted: <= 1.2 from 1e4 vertices up);
* the **plain run** (``accel="none"``) up to ``--plain-max-size``, for the iteration ratio plain / accelerated
  (target >= 10 on the vaults) and the distance between the two end states (same fixed point?);
* **peak memory**: ``ru_maxrss`` of the case's own process (every case runs in a fresh subprocess, so the
  figure belongs to that case; the figure after the imports is recorded too) and the ``tracemalloc`` peak of a
  short traced repeat of the run (10 iterations: the allocation pattern repeats every iteration, and tracing is
  kept out of the timed run);
* with ``--peers``: the IPOPT baseline (:func:`formfind.baseline.ipopt_form_find`, while it finishes within the
  time limit; larger sizes of a structure are skipped once it did not) and compas_tna when installed (up to
  ``TNA_MAX_VERTICES`` = 5000 vertices: it has no time limit), with the wall-time ratios peer / formfind.

Structures: ``vault`` (catalogue ``pavilion-vault``, a quad grid), ``dome`` (``dome-tri``, triangles), ``shell``
(``hex-shell``, hexagons) and ``planar`` (a graded planar tensor-product quad grid, perfect Laplacian with the
boundary fixed; run by default, ``--no-planar`` drops it). Sizes are target vertex counts; the row records the
actual count.

OpenBLAS: where ``OPENBLAS_CORETYPE`` / ``OPENBLAS_L2_SIZE`` are set, the case processes run without them (the
output says so; ``--keep-openblas-env`` keeps them). This process and the test suite never change them.

Output: ``OUTDIR/bench.json`` (machine info, options, one row per case; a failed case is a row with its
``error``) and ``OUTDIR/bench.md`` (the table), written into a temporary sibling folder and renamed into place.
Exit code 0 when every row was written, 2 for bad usage, 130 when interrupted.

Run as ``formfind bench ...`` or, from a fresh clone, ``python -m formfind.bench ...``.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .errors import OptionError
from .io import check_output_dir
from .options import did_you_mean, flag, positive_number, whole_number
from .options import parse_sizes as _parse_sizes

__all__ = ["add_arguments", "main", "run_bench", "run_case", "parse_sizes", "STRUCTURES"]

STRUCTURES = {
    "vault": "pavilion-vault",
    "dome": "dome-tri",
    "shell": "hex-shell",
    "planar": None,
}
OPENBLAS_VARS = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")
TRACE_ITERS = 10
FLOOR_REPEATS = 3
# compas_tna has no time limit of its own (its horizontal equilibrium is a Python loop over the vertices, kmax 500
# iterations); above this size it would run for tens of minutes and the case process, with the whole row, would
# be killed, so it is skipped there (the comparison is the 40 x 40 vault, 1.7e3 vertices)
TNA_MAX_VERTICES = 5000
SCHEMA_VERSION = 1


class _UsageError(ValueError):
    pass


# ================================================================================================ arguments
def parse_sizes(text: str) -> list[int]:
    """``--sizes`` as a list of target vertex counts (:func:`formfind.options.parse_sizes`)."""
    return _parse_sizes(text, example="1e3,1e4", error=_UsageError)


def _check_sizes_fit(sizes) -> None:
    """Refuse (:class:`OptionError`, before the first case) a size whose run cannot fit in this machine's memory
    (:func:`formfind.structures.check_size_fits`; the planar grid of 1e9 vertices was generated until the kernel
    killed its case)."""
    from .structures import check_size_fits
    for size in sizes:
        check_size_fits(int(size), "--sizes")


def _parse_structures(text: str) -> list[str]:
    names = [s.strip() for s in str(text).split(",") if s.strip()]
    bad = [s for s in names if s not in STRUCTURES]
    if bad or not names:
        hint = did_you_mean(bad[0], STRUCTURES) if bad else ""
        raise _UsageError(f"--structures: unknown {', '.join(bad) or '(empty)'}{hint}; choose from "
                          f"{', '.join(STRUCTURES)}")
    return names


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``bench`` options to ``parser`` (shared names: ``-o/--out``, ``--tol``, ``--max-iters``)."""
    parser.add_argument("--sizes", default="1e3,1e4,1e5,1e6",
                        help="comma list of target vertex counts, 1e3 notation accepted (default 1e3,1e4,1e5,1e6)")
    parser.add_argument("--structures", default="vault,dome,shell",
                        help="comma list of vault (pavilion-vault, quads), dome (dome-tri, triangles), shell "
                             "(hex-shell, hexagons), planar (perfect Laplacian of a planar grid); "
                             "default vault,dome,shell (+ planar unless --no-planar)")
    parser.add_argument("--no-planar", action="store_true", help="do not add the planar perfect-Laplacian grid")
    parser.add_argument("--peers", action="store_true", help="also run the IPOPT baseline and compas_tna")
    parser.add_argument("--tol", type=float, default=1e-6, help="stopping tolerance (default 1e-6)")
    parser.add_argument("--max-iters", type=int, default=5000, help="iteration cap of the accelerated run")
    parser.add_argument("--plain-max-iters", type=int, default=100000, help="iteration cap of the plain run")
    parser.add_argument("--backend", default="auto", help="factorisation backend of the runs (default auto)")
    parser.add_argument("--plain-max-size", default="1e4",
                        help="run the plain update (iteration ratio) only up to this many vertices (default 1e4)")
    parser.add_argument("--time-limit", type=float, default=300.0,
                        help="seconds per run (accelerated, plain, each peer); default 300")
    parser.add_argument("--repeats", type=int, default=1,
                        help="run formfind's accelerated solve this many times per case and report the run of "
                             "median time (the lower one for an even count; checks that the repeats agree bit "
                             "for bit); default 1")
    parser.add_argument("--keep-openblas-env", action="store_true",
                        help="keep OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE for the case processes")
    parser.add_argument("-o", "--out", default="bench-out", help="output folder (default bench-out)")
    talk = parser.add_mutually_exclusive_group()
    talk.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    talk.add_argument("--verbose", action="store_true",
                      help="under each progress line, the plain run, each peer and a failed case's traceback")
    parser.add_argument("--json", action="store_true", help="print bench.json on stdout instead of the table")
    parser.add_argument("--run-case", default=None, help=argparse.SUPPRESS)   # internal: one case, JSON spec
    parser.add_argument("--case-out", default=None, help=argparse.SUPPRESS)   # internal: where the row goes
    return parser


# ================================================================================================ machine info
def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or ""


def _versions() -> dict:
    from importlib import metadata
    out = {}
    for dist in ("formfind", "numpy", "scipy", "pypardiso", "mkl", "qdldl", "cholespy", "scikit-sparse",
                 "casadi", "compas_tna", "threadpoolctl"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            pass
    return out


def _blas_info() -> dict:
    info = {}
    try:
        import numpy as np
        cfg = np.show_config(mode="dicts")
        deps = cfg.get("Build Dependencies", {})
        info["numpy_blas"] = {k: deps.get("blas", {}).get(k) for k in ("name", "version", "openblas configuration")}
        info["numpy_lapack"] = deps.get("lapack", {}).get("name")
    except Exception as exc:  # show_config's format is not a stable API
        info["numpy_blas_error"] = str(exc)
    try:
        import threadpoolctl
        info["threadpoolctl"] = [{k: p.get(k) for k in ("user_api", "internal_api", "version", "num_threads",
                                                        "architecture")}
                                 for p in threadpoolctl.threadpool_info()]
    except ImportError:
        info["threadpoolctl"] = "not installed"
    return info


def machine_info(openblas_note: str) -> dict:
    try:
        affinity = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        affinity = None
    try:
        load = list(os.getloadavg())
    except OSError:
        load = None
    return {
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "platform": platform.platform(), "machine": platform.machine(), "cpu": _cpu_model(),
        "nproc": os.cpu_count(), "affinity_cpus": affinity, "load_average_start": load,
        "python": platform.python_version(), "versions": _versions(), "blas": _blas_info(),
        "threads_env": {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS",
                                                       "OPENBLAS_NUM_THREADS") if k in os.environ},
        "openblas_env": {k: os.environ.get(k) for k in OPENBLAS_VARS if k in os.environ},
        "openblas_note": openblas_note,
    }


# ================================================================================================ problems
def _planar_grid(size: int):
    """A planar quad grid of exactly ``k*k`` vertices (``k = round(sqrt(size))``) on [0, 10]², graded
    non-uniformly in x and y (``s + 0.15 sin(2 pi s)``).

    A tensor-product grid is a regular subdivision (the convex lift ``z = phi(x) + psi(y)`` has planar quads), so
    a perfect Laplacian exists and the fixed point is the input itself; with non-uniform spacing the update
    from ``w = 1`` has real work to do. (A randomly perturbed quad grid is not regular: its weights vanish in a
    slow cascade, Section 3.3, and it measures that cascade rather than the solver.)
    """
    import numpy as np
    from .mesh import PolygonMesh
    k = max(3, int(round(math.sqrt(size))))
    s = np.linspace(0.0, 1.0, k)
    g = 10.0 * (s + 0.15 * np.sin(2.0 * np.pi * s))
    xx, yy = np.meshgrid(g, g)
    v = np.column_stack([xx.ravel(), yy.ravel(), np.zeros(k * k)])
    i, j = np.meshgrid(np.arange(k - 1), np.arange(k - 1))
    a = (j * k + i).ravel()
    quads = np.column_stack([a, a + 1, a + 1 + k, a + k]).astype(np.int64)
    return PolygonMesh.from_faces(v, quads)


def _thrust_network(key: str, size: int):
    """The network of ``key`` at ``size``: the catalogue structure, or (catalogue unreachable) its generator with
    the rim supported and the default loads."""
    from .thrust import ThrustNetwork
    name = STRUCTURES[key]
    try:
        from .structures import load_structure
        return ThrustNetwork.from_structure(load_structure(name, size=size)), f"catalogue:{name}"
    except (ImportError, ModuleNotFoundError, FileNotFoundError) as exc:  # fresh clone without the catalogue
        import numpy as np
        from .mesh import PolygonMesh
        from .structures import generate
        v, faces, lines = generate(name, size)
        mesh = PolygonMesh.from_faces(v, faces, lines)
        return ThrustNetwork(mesh, np.flatnonzero(mesh.boundary_vertex_mask), name=name), \
            f"generator:{name} (catalogue unavailable: {exc})"


def _rss_mb() -> float:
    import resource
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r / 1024.0 if sys.platform != "darwin" else r / 2 ** 20


def _time_factor(system, w, repeats=FLOOR_REPEATS, budget=60.0, n_rhs=4) -> dict:
    """Median time of the numeric factorisation (``Factorization.factor``) of the matrix of weights ``w``, and of
    one triangular solve with the method's ``n_rhs`` right-hand sides (the issue's floor: one factorisation
    plus the triangular solves)."""
    data = system.scatter @ w
    t0 = time.perf_counter()
    system._fact.factor(data)            # warm-up (qdldl does its symbolic step on the first call)
    warm = time.perf_counter() - t0
    times = []
    if warm < budget:
        for _ in range(repeats if warm < 1.0 else 1):   # slow (reference) backends: one timed call
            t0 = time.perf_counter()
            system._fact.factor(data)
            times.append(time.perf_counter() - t0)
    else:
        times = [warm]
    import numpy as np
    b = np.asfortranarray(np.ones((system.n_free, n_rhs)))
    solves = []
    for _ in range(repeats if warm < 1.0 else 1):
        t0 = time.perf_counter()
        system._fact.solve(b)
        solves.append(time.perf_counter() - t0)
    return {"factor_s": statistics.median(times), "factor_all_s": times, "warmup_s": warm,
            "solve_s": statistics.median(solves), "n_rhs": int(n_rhs),
            "reuses_symbolic": bool(getattr(system._fact, "reuses_symbolic", False))}


def _floors(n, edges, fixed, inert, w, used: str, time_limit: float, n_rhs: int = 4) -> dict:
    from .laplacian import LaplacianSystem
    from .solvers import available_backends
    out = {}
    for name in [used] + [b for b in available_backends() if b != used]:
        try:
            s = LaplacianSystem(n, edges, fixed, inert=inert, backend=name)
            out[name] = _time_factor(s, w, budget=min(60.0, time_limit), n_rhs=n_rhs)
            out[name]["analysis_s"] = s.timings["analysis"]
            del s
        except Exception as exc:
            out[name] = {"error": f"{type(exc).__name__}: {exc}"}
    return out


def _split(result, loop_time: float) -> dict:
    t = result.extra.get("timings", {})
    it = max(int(result.iterations), 1)
    ev = max(int(result.evaluations), 1)
    asm, fac, sol = (float(t.get(k, 0.0)) for k in ("assembly", "factorisation", "solve"))
    upd = max(loop_time - asm - fac - sol, 0.0)
    return {"loop_s": loop_time, "per_iteration_s": loop_time / it, "per_evaluation_s": loop_time / ev,
            "assembly_s": asm / it, "factorisation_s": fac / it, "solve_s": sol / it, "update_s": upd / it,
            "in_run_analysis_s": float(t.get("analysis", 0.0))}


def run_case(spec: dict, checkpoint=None) -> dict:
    """One row: ``spec`` has structure, size, tol, max_iters, plain_max_iters, backend, time_limit, plain, peers.

    ``checkpoint(row)``, when given, is called with the row so far before the plain run and before the peers,
    so a case process killed while they run (the parent's hard timeout) still leaves formfind's own figures."""
    import tracemalloc

    import numpy as np
    row = {"structure": spec["structure"], "size_requested": spec["size"], "ok": False,
           "rss_after_imports_mb": _rss_mb()}
    key, size, tl = spec["structure"], int(spec["size"]), float(spec["time_limit"])
    backend = spec["backend"]
    t0 = time.perf_counter()
    if key == "planar":
        from .perfect import perfect_laplacian
        mesh = _planar_grid(size)
        fixed = mesh.boundary_vertex_mask.copy()
        source = "generated planar grid (graded tensor product, a regular subdivision)"

        def runner(accel, max_iters, time_limit=tl):
            return perfect_laplacian(mesh, fixed=fixed, tol=spec["tol"], max_iters=max_iters, accel=accel,
                                     backend=backend, time_limit=time_limit, check_existence=False)
        kind = "perfect"
    else:
        from .thrust import form_find
        net, source = _thrust_network(key, size)
        mesh = net.mesh
        fixed = net.support_mask

        def runner(accel, max_iters, time_limit=tl):
            return form_find(net, accel=accel, tol=spec["tol"], max_iters=max_iters, backend=backend,
                             time_limit=time_limit)
        kind = "thrust"
    t_gen = time.perf_counter() - t0
    from .laplacian import LaplacianSystem
    inert = ~mesh.referenced
    t1 = time.perf_counter()
    sys0 = LaplacianSystem(mesh.n_vertices, mesh.edges, fixed, inert=inert, backend=backend)
    t_sys = time.perf_counter() - t1
    row.update({"kind": kind, "source": source, "n_vertices": int(mesh.n_vertices), "n_edges": int(mesh.n_edges),
                "n_faces": int(mesh.n_faces), "n_free": int(sys0.n_free), "nnz_upper": int(sys0.pattern.nnz),
                "setup_s": t_gen + t_sys, "setup_generation_s": t_gen, "setup_system_s": t_sys,
                "setup_analysis_s": float(sys0.timings["analysis"])})
    del sys0
    # ---------------------------------------------------------------- accelerated run (timed, untraced)
    # ``repeats`` runs of the product's default acceleration; the row's figures are the run of median wall time
    # (single runs on a loaded 2-core machine vary by +-20 %), and every repeat must give the same bits
    runs = []
    for _ in range(max(int(spec.get("repeats", 1)), 1)):
        t2 = time.perf_counter()
        res = runner("auto", int(spec["max_iters"]))
        runs.append((time.perf_counter() - t2, res))
    totals = [t for t, _ in runs]
    total, res = sorted(runs, key=lambda tr: tr[0])[(len(runs) - 1) // 2]
    identical = all(np.array_equal(r.vertices, res.vertices) and np.array_equal(r.weights, res.weights)
                    and r.iterations == res.iterations for _, r in runs)
    del runs
    loop = float(res.history["time"][-1]) if len(res.history.get("time", [])) else total
    # the steady-state jump (thrust networks: the convex program; planar: linear-precision weights) is no
    # per-iteration cost: its time is reported on its own and taken out of the per-iteration split, so
    # iteration / floor still compares one iteration with one solve
    steady = res.extra.get("steady_state") or {}
    steady_s = float(steady.get("time_s", 0.0) or 0.0)
    # a claim checked against the steady state without a jump was checked after the last iterate's time
    steady_in_loop = steady_s if steady.get("jumped_at") is not None else 0.0
    row["accelerated"] = {"iterations": int(res.iterations), "evaluations": int(res.evaluations),
                          "converged": bool(res.converged), "status": res.status, "message": res.message,
                          "total_s": total, "repeat_totals_s": totals, "repeats_identical": identical,
                          "backend": res.extra.get("backend"),
                          "rejected_steps": int(res.extra.get("rejected_steps", 0)),
                          "method": res.method, "krylov_products": int(res.extra.get("krylov_products", 0)),
                          "newton_steps": int(res.extra.get("newton_steps", 0)),
                          "residual_max_rel": float(res.residual_max_rel),
                          "steady_s": steady_s, "steady_jumped_at": steady.get("jumped_at"),
                          "steady_programs": int(steady.get("programs", 0) or 0),
                          **_split(res, max(loop - steady_in_loop, 0.0))}
    used = res.extra.get("backend")
    diag = float(mesh.bbox_diagonal) or 1.0
    # ---------------------------------------------------------------- floor
    # right-hand sides per solve: thrust x, y, z_h, z_p; planar perfect x, y (z is constant, not solved)
    n_rhs = 4 if kind == "thrust" else (2 if not np.ptp(mesh.vertices[mesh.referenced, 2]) else 3)
    floors = _floors(mesh.n_vertices, mesh.edges, fixed, inert, np.asarray(res.weights, dtype=np.float64), used, tl,
                     n_rhs=n_rhs)
    row["floor"] = floors
    fu = floors.get(used, {}).get("factor_s")
    fs = floors.get(used, {}).get("solve_s")
    row["floor_with_solve_s"] = fu + fs if (fu and fs is not None) else None
    good = {k: v["factor_s"] for k, v in floors.items() if "factor_s" in v}
    fastest = min(good, key=good.get) if good else None
    row["floor_used_s"] = fu
    row["floor_fastest_backend"] = fastest
    row["floor_fastest_s"] = good.get(fastest) if fastest else None
    per_it = row["accelerated"]["per_iteration_s"]
    per_ev = row["accelerated"]["per_evaluation_s"]
    row["ratio_per_iteration_floor"] = per_it / fu if fu else None
    row["ratio_per_evaluation_floor"] = per_ev / fu if fu else None
    row["ratio_per_iteration_fastest_floor"] = per_it / row["floor_fastest_s"] if row["floor_fastest_s"] else None
    row["ratio_per_iteration_floor_with_solve"] = (per_it / row["floor_with_solve_s"]
                                                   if row["floor_with_solve_s"] else None)
    # ---------------------------------------------------------------- traced repeat (memory)
    tracemalloc.start()
    try:
        runner("auto", min(TRACE_ITERS, int(spec["max_iters"])))
        row["tracemalloc_peak_mb"] = tracemalloc.get_traced_memory()[1] / 2 ** 20
    finally:
        tracemalloc.stop()
    row["maxrss_mb"] = _rss_mb()
    # ---------------------------------------------------------------- plain run
    if checkpoint is not None:
        checkpoint({**row, "ok": True, "incomplete": "the plain run did not finish"})
    if spec.get("plain"):
        try:
            t3 = time.perf_counter()
            r0 = runner("none", int(spec["plain_max_iters"]))
            tp = time.perf_counter() - t3
            gap = float(np.linalg.norm(r0.vertices - res.vertices, axis=1).max() / diag)
            ratio = r0.iterations / max(res.iterations, 1)
            row["plain"] = {"iterations": int(r0.iterations), "evaluations": int(r0.evaluations),
                            "converged": bool(r0.converged), "status": r0.status, "total_s": tp,
                            "per_iteration_s": tp / max(r0.iterations, 1),
                            "distance_to_accelerated": gap,
                            "iteration_ratio": ratio,
                            "iteration_ratio_is_lower_bound": not r0.converged,
                            "time_ratio": tp / total if total > 0 else None}
        except Exception as exc:
            row["plain"] = {"error": f"{type(exc).__name__}: {exc}"}
        row["maxrss_mb"] = _rss_mb()
    # ---------------------------------------------------------------- peers
    if spec.get("peers") and kind == "thrust":
        if checkpoint is not None:
            checkpoint({**row, "ok": True, "incomplete": "the peers did not finish",
                        "peers": {"killed": {"error": "the case process was killed while the peers ran"}}})
        row["peers"] = _run_peers(net, res, total, tl, diag)
        row["maxrss_mb"] = _rss_mb()
    row["ok"] = True
    return row


def _run_peers(net, res, our_time, time_limit, diag) -> dict:
    import importlib.util

    import numpy as np
    peers = {}
    try:
        from .baseline import ipopt_form_find
    except Exception as exc:
        peers["ipopt"] = {"skipped": f"formfind.baseline.ipopt_form_find not importable ({type(exc).__name__}: "
                                     f"{exc})"}
    else:
        try:
            t0 = time.perf_counter()
            out = ipopt_form_find(net.mesh, net.mesh.vertices, net.support_mask, net.vertex_loads(), mode="all",
                                  time_limit=time_limit)
            t = time.perf_counter() - t0
            peers["ipopt"] = {"time_s": t, "converged": bool(out.converged), "status": out.status,
                              "iterations": int(out.iterations), "residual_max_rel": float(out.residual_max_rel),
                              "speed_ratio": t / our_time if our_time > 0 else None,
                              "finished": out.status not in ("Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded",
                                                             "error"),
                              "distance_to_formfind": float(np.linalg.norm(out.vertices - res.vertices, axis=1).max()
                                                            / diag),
                              "note": "IPOPT solves the closest-network NLP, a different fixed point",
                              "message": str(out.message)}
        except Exception as exc:
            peers["ipopt"] = {"error": f"{type(exc).__name__}: {exc}", "finished": False}
    if importlib.util.find_spec("compas_tna") is None:
        peers["compas_tna"] = {"skipped": "compas_tna not installed"}
    elif net.mesh.n_vertices > TNA_MAX_VERTICES:
        peers["compas_tna"] = {"skipped": f"above {TNA_MAX_VERTICES} vertices (compas_tna has no time limit; its "
                                          f"Python horizontal loop would outlast the case process)"}
    else:
        try:
            from .tna import tna_form_find
            t0 = time.perf_counter()
            out = tna_form_find(net)
            t = time.perf_counter() - t0
            peers["compas_tna"] = {"time_s": t, "converged": bool(out.converged), "status": out.status,
                                   "speed_ratio": t / our_time if our_time > 0 else None,
                                   "message": str(out.message)}
        except Exception as exc:
            peers["compas_tna"] = {"skipped": f"{type(exc).__name__}: {exc}"}
    return peers


# ================================================================================================ orchestration
def _case_env(keep_openblas: bool) -> tuple[dict, str]:
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    present = [k for k in OPENBLAS_VARS if k in env]
    if not present:
        note = "OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE not set"
    elif keep_openblas:
        note = f"{', '.join(f'{k}={env[k]}' for k in present)} kept for the case processes (--keep-openblas-env)"
    else:
        note = (f"{', '.join(f'{k}={env[k]}' for k in present)} set in the environment: unset for the benchmark's "
                f"own case processes only")
        for k in OPENBLAS_VARS:
            env.pop(k, None)
    return env, note


def _run_one(spec: dict, env: dict, hard_timeout: float) -> dict:
    with tempfile.TemporaryDirectory(prefix="formfind-bench-case-") as tmp:
        out = Path(tmp) / "row.json"
        cmd = [sys.executable, "-m", "formfind.bench", "--run-case", json.dumps(spec), "--case-out", str(out)]
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=hard_timeout)
        except subprocess.TimeoutExpired:
            if out.is_file():   # the row checkpointed before the plain run or the peers
                row = json.loads(out.read_text())
                row["incomplete"] = (f"{row.get('incomplete', 'the case did not finish')} (case process killed "
                                     f"after {hard_timeout:.0f} s)")
                row["case_wall_s"] = time.perf_counter() - t0
                return row
            return {**_base_row(spec), "error": f"case process killed after {hard_timeout:.0f} s"}
        if out.is_file():
            row = json.loads(out.read_text())
        else:
            tail = (proc.stderr or "").strip().splitlines()[-3:]
            row = {**_base_row(spec), "error": f"case process exited with {proc.returncode}: {' | '.join(tail)}"}
        row["case_wall_s"] = time.perf_counter() - t0
        return row


def _write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary sibling and a rename (a reader never sees half a row)."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def _base_row(spec):
    return {"structure": spec["structure"], "size_requested": spec["size"], "ok": False}


def run_bench(sizes=(1000, 10000, 100000, 1000000), structures=("vault", "dome", "shell", "planar"), *, peers=False,
              tol=1e-6, max_iters=5000, plain_max_iters=100000, backend="auto", plain_max_size=10000,
              time_limit=300.0, keep_openblas_env=False, repeats=1, progress=None, verbose=False) -> dict:
    """Run every (structure, size) case, each in a fresh subprocess; return the bench.json content.

    ``repeats`` runs formfind's accelerated solve that many times per case and reports the run of median wall
    time (the peers and the plain update run once). ``progress(text)``, if given, is called after each case with
    its one-line summary; with ``verbose`` the text also holds the plain run, each peer and a failed case's
    traceback tail, one indented line each."""
    # the command line checks its own options; from Python, repeats=0 was a raw ValueError and an unknown
    # structure, tol=0, sizes=(5,) or peers="no" ran (each case failing in its subprocess, or a truthy string)
    sizes, structures = list(sizes), list(structures)
    for size in sizes:
        whole_number("sizes", size, minimum=10)
    unknown = [s for s in structures if s not in STRUCTURES]
    if unknown:
        raise OptionError(f"structures: unknown {', '.join(map(repr, unknown))}"
                          f"{did_you_mean(str(unknown[0]), STRUCTURES)}; choose from {', '.join(STRUCTURES)}")
    positive_number("tol", tol)
    positive_number("time_limit", time_limit, unit="seconds")
    for name, value in (("max_iters", max_iters), ("plain_max_iters", plain_max_iters), ("repeats", repeats)):
        whole_number(name, value)
    whole_number("plain_max_size", plain_max_size, minimum=0)
    for name, value in (("peers", peers), ("keep_openblas_env", keep_openblas_env), ("verbose", verbose)):
        flag(name, value)
    _check_sizes_fit(sizes)
    env, note = _case_env(keep_openblas_env)
    info = machine_info(note)
    options = {"sizes": list(sizes), "structures": list(structures), "peers": bool(peers), "tol": tol,
               "max_iters": max_iters, "plain_max_iters": plain_max_iters, "backend": backend,
               "plain_max_size": plain_max_size, "time_limit": time_limit,
               "keep_openblas_env": bool(keep_openblas_env), "repeats": int(repeats)}
    rows = []
    ipopt_gave_up = set()
    for size in sizes:
        for key in structures:
            spec = {"structure": key, "size": int(size), "tol": tol, "max_iters": max_iters,
                    "plain_max_iters": plain_max_iters, "backend": backend, "time_limit": time_limit,
                    "plain": size <= plain_max_size, "peers": bool(peers) and key not in ipopt_gave_up,
                    "repeats": int(repeats)}
            n_runs = 1 + int(repeats) + spec["plain"] + 2 * spec["peers"]
            row = _run_one(spec, env, hard_timeout=n_runs * time_limit + 600.0)
            if peers and key != "planar":
                ip = (row.get("peers") or {}).get("ipopt", {})
                if key in ipopt_gave_up:
                    row.setdefault("peers", {})["ipopt"] = {"skipped": "did not finish within the time limit at "
                                                                       "a smaller size"}
                elif not ip.get("finished", False):
                    ipopt_gave_up.add(key)
            rows.append(row)
            if progress:
                progress("\n".join([_progress_line(row)] + (_detail_lines(row) if verbose else [])))
    try:
        info["load_average_end"] = list(os.getloadavg())
    except OSError:
        pass
    return {"schema_version": SCHEMA_VERSION, "kind": "bench", "date": info["date"], "machine": info,
            "options": options, "targets": {"per_iteration_over_floor_max": 1.2, "from_vertices": 10000,
                                            "iteration_ratio_plain_over_accelerated_min": 10.0,
                                            "asserted": False},
            "notes": [note, "per-iteration time = loop wall time / accepted iterations; update = loop - assembly - "
                            "factorisation - solve; floor = median of 3 numeric factorisations of the final matrix "
                            "after a warm-up call (splu and cholespy redo their symbolic step every call); "
                            "floor + solve adds the median triangular solve with the method's right-hand sides "
                            "(4 for thrust networks, 2 for a planar perfect Laplacian)",
                      "tracemalloc peak from a 10-iteration traced repeat; maxrss of the case's own process"],
            "rows": rows}


# ================================================================================================ output
def _fmt(x, scale=1.0, digits=3):
    if x is None:
        return "-"
    try:
        v = float(x) * scale
    except (TypeError, ValueError):
        return str(x)
    if not math.isfinite(v):
        return str(v)
    if v == 0:
        return "0"
    return f"{v:.{digits}g}"


def _progress_line(row) -> str:
    if not row.get("ok"):
        return f"{row['structure']:>6} {row['size_requested']:>8}: FAILED {row.get('error', '')}"
    a = row["accelerated"]
    return (f"{row['structure']:>6} n={row['n_vertices']:>8} {a['status']} in {a['iterations']} it "
            f"{_fmt(a['total_s'])} s, {_fmt(a['per_iteration_s'], 1e3)} ms/it, floor {_fmt(row['floor_used_s'], 1e3)}"
            f" ms ({a['backend']}), ratio {_fmt(row['ratio_per_iteration_floor'])}")


def _detail_lines(row) -> list[str]:
    """The ``--verbose`` lines under a case's progress line: why it is incomplete, the plain run, each peer (with
    its message where it did not converge), and the last lines of a failed case's traceback (indented, one
    fact a line)."""
    lines = []
    if row.get("incomplete"):
        lines.append(f"    incomplete: {row['incomplete']}")
    p = row.get("plain")
    if p is not None:
        if "error" in p:
            lines.append(f"    plain: error {p['error']}")
        else:
            lines.append(f"    plain: {p['status']} in {p['iterations']} it, {_fmt(p['total_s'])} s; iterations "
                         f"{'>=' if p['iteration_ratio_is_lower_bound'] else ''}{_fmt(p['iteration_ratio'])}x the "
                         f"accelerated; distance to it {_fmt(p['distance_to_accelerated'])} (diagonals)")
    for name, pr in (row.get("peers") or {}).items():
        if "skipped" in pr:
            lines.append(f"    {name}: skipped, {pr['skipped']}")
        elif "error" in pr:
            lines.append(f"    {name}: error {pr['error']}")
        else:
            its = f" in {pr['iterations']} it" if "iterations" in pr else ""
            why = "" if pr.get("converged", True) or not pr.get("message") else f"; {pr['message']}"
            lines.append(f"    {name}: {pr.get('status')}{its}, {_fmt(pr.get('time_s'))} s, "
                         f"{_fmt(pr.get('speed_ratio'))}x formfind's time{why}")
    lines += ["    " + t for t in str(row.get("traceback", "")).strip().splitlines()[-4:]]
    return lines


TABLE_HEADER = ["structure", "n", "backend", "method", "setup s", "iters (evals, Krylov)", "status", "ms/iter",
                "asm / fac / sol / upd ms", "total s", "floor ms", "fastest floor ms", "iter/floor",
                "iter/(floor+solve)",
                "plain iters", "plain/accel", "maxrss MB", "traced MB", "peers (time ratio)"]


def _total_cell(a: dict) -> str:
    """The total seconds, with the range over the repeats (and a flag where they disagreed) when repeated."""
    totals = a.get("repeat_totals_s") or []
    cell = _fmt(a["total_s"])
    if len(totals) > 1:
        cell += f" ({_fmt(min(totals))}-{_fmt(max(totals))}, {len(totals)} runs)"
    if a.get("repeats_identical") is False:
        cell += " NOT IDENTICAL"
    return cell


def markdown_table(bench: dict) -> str:
    lines = ["| " + " | ".join(TABLE_HEADER) + " |", "|" + "---|" * len(TABLE_HEADER)]
    for row in bench["rows"]:
        if not row.get("ok"):
            cells = [row["structure"], str(row.get("n_vertices", row["size_requested"])), "-", "-", "-",
                     "error: " + str(row.get("error", "?")).replace("|", "/")[:120]] + ["-"] * 13
            lines.append("| " + " | ".join(cells) + " |")
            continue
        a = row["accelerated"]
        split = " / ".join(_fmt(a[k], 1e3) for k in ("assembly_s", "factorisation_s", "solve_s", "update_s"))
        p = row.get("plain")
        if p is None:
            plain = "killed" if str(row.get("incomplete", "")).startswith("the plain run") else "-"
            ratio = "-"
        elif "error" in p:
            plain, ratio = "error", "-"
        else:
            plain = str(p["iterations"]) + ("" if p["converged"] else f" ({p['status']})")
            ratio = ((">=" if p["iteration_ratio_is_lower_bound"] else "") + _fmt(p["iteration_ratio"]))
        peers = []
        for name, pr in (row.get("peers") or {}).items():
            if "speed_ratio" in pr:
                peers.append(f"{name} {_fmt(pr['speed_ratio'])}x" + ("" if pr.get("converged") else
                                                                     f" ({pr.get('status')})"))
            elif "skipped" in pr or "error" in pr:
                peers.append(f"{name} skipped" if "skipped" in pr else f"{name} error")
        fast = row.get("floor_fastest_backend")
        cells = [row["structure"], str(row["n_vertices"]), str(a["backend"]),
                 str(a.get("method", "-")).replace("update+", "")
                 + (f" (jump {_fmt(a['steady_s'])} s)" if a.get("steady_s") else ""), _fmt(row["setup_s"]),
                 f"{a['iterations']} ({a['evaluations']}, {a.get('krylov_products', 0)})", a["status"], _fmt(a["per_iteration_s"], 1e3), split,
                 _total_cell(a), _fmt(row["floor_used_s"], 1e3),
                 f"{_fmt(row['floor_fastest_s'], 1e3)} ({fast})" if fast else "-",
                 _fmt(row["ratio_per_iteration_floor"]), _fmt(row.get("ratio_per_iteration_floor_with_solve")),
                 plain, ratio, _fmt(row.get("maxrss_mb"), digits=4),
                 _fmt(row.get("tracemalloc_peak_mb")), "; ".join(peers) or "-"]
        lines.append("| " + " | ".join(cells) + " |")
    m = bench["machine"]
    head = (f"formfind bench, {bench['date']}: {m['cpu']}, {m['nproc']} CPUs, {m['platform']}, numpy "
            f"{m['versions'].get('numpy')}, scipy {m['versions'].get('scipy')}; load average at start "
            f"{m.get('load_average_start')}. {m['openblas_note']}.")
    return head + "\n\n" + "\n".join(lines) + "\n"


def _write_atomic(outdir: Path, bench: dict, table: str) -> None:
    outdir = Path(outdir)
    parent = outdir.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{outdir.name}.tmp-", dir=parent))
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)
        (tmp / "bench.json").write_text(json.dumps(bench, indent=1, default=_json_default) + "\n", encoding="utf-8")
        (tmp / "bench.md").write_text(table, encoding="utf-8")
        old = None
        if outdir.exists():
            old = parent / f".{outdir.name}.old-{os.getpid()}"
            os.replace(outdir, old)
        os.replace(tmp, outdir)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _json_default(o):
    try:
        import numpy as np
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
    except ImportError:
        pass
    return str(o)


# ================================================================================================ entry points
def main(args) -> int:
    """Run ``formfind bench`` for parsed ``args`` (see :func:`add_arguments`); return the exit code."""
    if getattr(args, "run_case", None):
        return _case_main(args)
    try:
        sizes = parse_sizes(args.sizes)
        structures = _parse_structures(args.structures)
        if not args.no_planar and "planar" not in structures:
            structures.append("planar")
        plain_max = _parse_sizes(args.plain_max_size, example="1e4", error=_UsageError, option="--plain-max-size")
        if len(plain_max) != 1:
            raise _UsageError(f"--plain-max-size takes one vertex count (e.g. 1e4), got {args.plain_max_size!r}")
        plain_max = plain_max[0]
        _check_sizes_fit(sizes)
        if not (args.tol > 0 and math.isfinite(args.tol)):
            raise _UsageError(f"--tol must be a positive number, got {args.tol}")
        if args.max_iters < 1 or args.plain_max_iters < 1:
            raise _UsageError("--max-iters and --plain-max-iters must be >= 1")
        if not (args.time_limit > 0):
            raise _UsageError(f"--time-limit must be positive seconds, got {args.time_limit}")
        if args.repeats < 1:
            raise _UsageError(f"--repeats must be >= 1, got {args.repeats}")
        check_output_dir(args.out)
        from .solvers import BACKENDS, available_backends
        if args.backend != "auto":
            if args.backend not in BACKENDS:
                raise _UsageError(f"--backend: unknown {args.backend!r}; choose auto, {', '.join(BACKENDS)}")
            if args.backend not in available_backends():
                raise _UsageError(f"--backend {args.backend} is not installed here; installed: "
                                  f"{', '.join(available_backends())}")
    except (_UsageError, OptionError) as exc:     # ours, and the shared checks' (sizes, output folder)
        print(f"formfind bench: error: {exc}", file=sys.stderr)
        return 2
    progress = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    try:
        bench = run_bench(sizes, structures, peers=args.peers, tol=args.tol, max_iters=args.max_iters,
                          plain_max_iters=args.plain_max_iters, backend=args.backend, plain_max_size=plain_max,
                          time_limit=args.time_limit, keep_openblas_env=args.keep_openblas_env,
                          repeats=args.repeats, progress=progress, verbose=args.verbose)
        table = markdown_table(bench)
        _write_atomic(Path(args.out), bench, table)
    except KeyboardInterrupt:
        print("formfind bench: interrupted; no output written", file=sys.stderr)
        return 130
    if args.json:
        from .output import json_text
        sys.stdout.write(json_text(bench, indent=1))
    else:
        print(table)
        print(f"written {Path(args.out) / 'bench.json'} and {Path(args.out) / 'bench.md'}")
    return 0


def _case_main(args) -> int:
    spec = json.loads(args.run_case)

    def checkpoint(partial):
        if args.case_out:
            _write_text_atomic(Path(args.case_out), json.dumps(partial, default=_json_default))

    try:
        row = run_case(spec, checkpoint=checkpoint)
    except KeyboardInterrupt:
        return 130
    except Exception as exc:
        import traceback
        row = {**_base_row(spec), "error": f"{type(exc).__name__}: {exc}",
               "traceback": traceback.format_exc(limit=6)}
    text = json.dumps(row, default=_json_default)
    if args.case_out:
        _write_text_atomic(Path(args.case_out), text)
    else:
        print(text)
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="formfind bench", description=__doc__.split("\n\n")[0])
    return add_arguments(p)


def _module_main(argv=None) -> int:
    """``python -m formfind.bench [ARGS]`` (and a worker's ``--run-case``): the same options, messages and exit
    codes as ``formfind bench``."""
    args = _parser().parse_args(argv)
    if args.run_case:    # a worker of a running bench: its parent checked the output folder (-o is not passed)
        return main(args)
    from .cli import run_command      # the command line's error contract, as `formfind bench` has it
    return run_command(main, args, prog="formfind bench")


if __name__ == "__main__":
    raise SystemExit(_module_main())
