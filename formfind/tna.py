"""Thrust Network Analysis through compas_tna (RhinoVAULT's engine) as a third method of the comparison.

:func:`tna_form_find` runs the classic compas_tna pipeline on a :class:`formfind.thrust.ThrustNetwork` and returns
the same :class:`formfind.results.ThrustResult` as the multiplicative update, with every figure computed by
:mod:`formfind.metrics` from the positions and force densities compas_tna returns:

1. **form diagram** from the same mesh (vertices, faces) and the same supports (``is_support``), then
   ``FormDiagram.update_boundaries()`` (it closes openings and the boundary segments between supports with
   unloaded faces and switches off the support-to-support boundary edges, like formfind's inactive edges);
2. **force diagram** ``ForceDiagram.from_formdiagram(form)``;
3. **horizontal equilibrium** ``horizontal_nodal(form, force, alpha=alpha, kmax=kmax)`` (``alpha = 100`` keeps
   the plan of the form diagram and moves only the force diagram; smaller values let the plan move);
4. **vertical equilibrium** ``vertical_from_zmax(form, zmax, kmax=..., xtol=..., rtol=..., density=0)`` with
   ``pz`` = formfind's vertex loads (``density=0``, otherwise compas_tna adds its own self-weight from its
   tributary areas) and ``zmax = min support z + rise`` (its ``zmax`` is an absolute height; formfind's ``rise``
   is ``max free z - min support z``). Its default tolerances ``xtol=1e-2`` (m, on ``zmax``) and ``rtol=1e-3``
   (kN, on the vertical residual norm) are tightened to ``1e-9 x`` the bounding-box diagonal and
   ``1e-12 x`` the total load.

Conventions (compas_tna 0.9): positive ``pz`` is *downward* in its vertical solver (``C^T Q C z = p_z``), which
is CONTRACT.md's ``sum_j w_ij (z_j - z_i) = -F_i`` with ``w = q`` and ``pz = F``; its ``q`` is the force density
``F / L_thrust = H / L_form`` (kN/m), so formfind's ``weights`` are its ``q`` on the same canonical edges.
``horizontal_numpy`` memoises its LU factorisation under a fixed key for the life of the process (a second
network would reuse the first one's factors); only ``horizontal_nodal`` (and ``horizontal_nodal_numpy``, which
caches nothing) are used here.

compas_tna reports no convergence flag. The result is ``converged`` when the CONTRACT.md residual
(:func:`formfind.metrics.residual_max_rel`, horizontal and vertical together) is ``<= 1e-9`` **and** no edge
turned to tension. Its ``horizontal_nodal`` stores only ``|q|`` (the length ratio of force to form edge), so an
edge whose force-diagram edge points the wrong way (angle ``_a > 90`` degrees between the form edge and the
rotated force edge) is a tension edge that the positive ``q`` hides; those edges are counted in
``extra["n_tension_edges"]``, and ``extra["max_angle_deviation_deg"]`` is RhinoVAULT's horizontal-equilibrium
measure. ``horizontal_nodal`` has no stopping test: it always runs ``kmax`` iterations.

compas_tna is an optional extra (``pip install "formfind[compare]"``, tested with compas_tna 0.9.0); without it
:func:`tna_form_find` raises :class:`formfind.errors.OptionError` saying how to install it.

Examples
--------
>>> from formfind.structures import load_structure             # doctest: +SKIP
>>> from formfind.thrust import ThrustNetwork                   # doctest: +SKIP
>>> net = ThrustNetwork.from_structure(load_structure("pavilion-vault", size=400))  # doctest: +SKIP
>>> r = tna_form_find(net, kmax=500)                            # doctest: +SKIP
>>> r.residual_max_rel, r.extra["n_tension_edges"]              # doctest: +SKIP
"""
from __future__ import annotations

import importlib.util
import math
import numbers
import time
from dataclasses import replace

import numpy as np

from . import metrics
from .errors import LoadError, MeshError, OptionError, SupportError
from .options import did_you_mean, positive_number, whole_number
from .mesh import PolygonMesh, local_frame_origin
from .results import ThrustResult, in_input_frame

__all__ = ["tna_form_find", "tna_available", "check_tna_options", "TESTED_VERSION", "HORIZONTAL"]

TESTED_VERSION = "0.9.0"
"""The compas_tna version this adapter was written and tested against (the ``compare`` extra pins it)."""

HORIZONTAL = ("nodal", "nodal_numpy")
"""Horizontal solvers offered: ``horizontal_nodal`` (pure Python, compas_tna's reference) and
``horizontal_nodal_numpy`` (same iteration, numpy edge vectors)."""

TENSION_ANGLE_DEG = 90.0

_INSTALL_HINT = (f"compas_tna is not installed: install the optional extra with pip install \"formfind[compare]\" "
                 f"(or pip install compas_tna=={TESTED_VERSION}), or leave the tna method out")


def tna_available() -> bool:
    """True when compas_tna can be imported (without importing it)."""
    return importlib.util.find_spec("compas_tna") is not None


def _input_rise(network, held) -> float:
    mesh = network.mesh
    free = ~held
    supp = network.support_mask & mesh.referenced
    return float(mesh.vertices[free, 2].max() - mesh.vertices[supp, 2].min())


def check_tna_options(rise=None, alpha=100.0, kmax=500, vertical_kmax=200, xtol=None, rtol=None,
                      horizontal="nodal") -> None:
    """OptionError for an option of :func:`tna_form_find` of the wrong kind or out of range (without needing
    compas_tna installed: ``formfind compare`` checks its ``--tna-*`` options before the first variant)."""
    if horizontal not in HORIZONTAL:
        raise OptionError(f"unknown horizontal solver {horizontal!r}{did_you_mean(horizontal, HORIZONTAL)}; "
                          f"choose one of {', '.join(HORIZONTAL)}")
    if (isinstance(alpha, bool) or not isinstance(alpha, numbers.Real)
            or not (math.isfinite(alpha) and 0.0 <= alpha <= 100.0)):
        raise OptionError(f"alpha must be in [0, 100] (100 keeps the plan), got {alpha!r}")
    whole_number("kmax", kmax)
    whole_number("vertical_kmax", vertical_kmax)
    positive_number("xtol", xtol, allow_none=True)
    positive_number("rtol", rtol, allow_none=True)
    positive_number("rise", rise, allow_none=True, unit="metres")


def tna_form_find(network, rise: float | None = None, alpha: float = 100.0, kmax: int = 500,
                  vertical_kmax: int = 200, xtol: float | None = None, rtol: float | None = None,
                  horizontal: str = "nodal") -> ThrustResult:
    """Thrust network of ``network`` by compas_tna: horizontal then vertical equilibrium (module docstring).

    Parameters
    ----------
    network : formfind.thrust.ThrustNetwork
        Mesh with faces (a form diagram needs faces; edge-only networks are rejected), supports and loads.
    rise : float, optional
        Target rise (m) ``max free z - min support z``; ``zmax`` passed to compas_tna is
        ``min support z + rise``. Default: the input's rise.
    alpha : float
        compas_tna's ``alpha`` in ``[0, 100]``: 100 keeps the form diagram (plan) and fits the force diagram to
        it, 0 keeps the force diagram.
    kmax : int
        Iterations of the horizontal parallelisation (compas_tna's default is 100; it has no stopping test).
    vertical_kmax : int
        ``kmax`` of ``vertical_from_zmax`` (scale iterations to reach ``zmax``).
    xtol : float, optional
        Absolute tolerance (m) on the highest point against ``zmax``; default ``1e-9 x`` the bbox diagonal
        (compas_tna's default: 1e-2).
    rtol : float, optional
        Tolerance (kN) on the norm of the vertical residual; default ``1e-12 x`` the total load (compas_tna's
        default: 1e-3).
    horizontal : {"nodal", "nodal_numpy"}
        Which horizontal solver of compas_tna runs.

    Returns
    -------
    ThrustResult
        ``method = "tna"``; ``vertices`` (n, 3) m: the form diagram's plan with compas_tna's heights (supports
        and unreferenced vertices at their input positions), ``weights`` (m,) kN/m: its ``q`` per canonical
        edge (0 on inactive edges), ``loads`` (n,) kN. ``status`` is ``converged``, ``tension`` (edges turned to
        tension) or ``residual`` (equilibrium defect above ``1e-9``); ``extra`` holds ``n_tension_edges``,
        ``tension_edges`` (first 20 canonical edge indices), ``max_angle_deviation_deg``, ``zmax``, ``scale``
        (compas_tna's force-diagram scale), the options passed and the compas_tna version.

    Raises
    ------
    OptionError
        compas_tna is not installed, or an option is out of range.
    MeshError
        The mesh has no faces.
    SupportError, LoadError
        No supports, or no load.
    """
    if not tna_available():
        raise OptionError(_INSTALL_HINT)
    check_tna_options(rise=rise, alpha=alpha, kmax=kmax, vertical_kmax=vertical_kmax, xtol=xtol, rtol=rtol,
                      horizontal=horizontal)
    options = dict(rise=rise, alpha=alpha, kmax=kmax, vertical_kmax=vertical_kmax, xtol=xtol, rtol=rtol,
                   horizontal=horizontal)
    origin = _datum(network)
    if origin is not None:
        local = replace(network, mesh=network.mesh.with_vertices(network.mesh.vertices - origin))
        return in_input_frame(_tna_form_find(local, z_origin=float(origin[2]), **options), network.mesh, origin)
    return _tna_form_find(network, **options)


def _datum(network) -> np.ndarray | None:
    """``(3,)`` m: the point of the input's frame compas_tna is given as its origin, or None where that is 0.

    Its ``vertical_from_zmax`` depends on the height of the datum: the pavilion vault with its supports at
    z = 430 m ended at deviation 0.063 of the diagonal instead of 0.030, and with them at z = -1.25 m at 0.89,
    both called converged; so the lowest support is put at z = 0. Site coordinates in plan (2.6e6 m) left its
    horizontal equilibrium at residual 2e-9: they are moved as formfind's own methods move them
    (:func:`formfind.mesh.local_frame_origin`)."""
    mesh = getattr(network, "mesh", None)
    if not isinstance(mesh, PolygonMesh):
        return None
    held = network.support_mask & mesh.referenced
    plan = local_frame_origin(mesh)
    origin = np.zeros(3) if plan is None else np.array([plan[0], plan[1], 0.0])
    origin[2] = float(mesh.vertices[held, 2].min()) if held.any() else 0.0
    return origin if np.any(origin != 0.0) else None


def _tna_form_find(network, rise, alpha, kmax, vertical_kmax, xtol, rtol, horizontal, z_origin=0.0):
    """:func:`tna_form_find` of checked options, in the frame the network's coordinates are in (``z_origin``: the
    height, m, of this frame's 0 in the input's, for the heights the message names)."""
    t0 = time.perf_counter()
    mesh = network.mesh
    if mesh.n_faces == 0:
        raise MeshError(f"{network.name}: compas_tna needs a form diagram with faces; this network has only "
                        f"edges (use the update or ipopt methods)")
    supp = network.support_mask & mesh.referenced
    if not supp.any():
        raise SupportError("the network has no supports; compas_tna needs supports (is_support)")
    held = network.support_mask | ~mesh.referenced
    free = ~held
    if not free.any():
        raise SupportError("every vertex is supported: nothing to find; free some vertices")
    loads = network.vertex_loads()
    total = float(loads.sum())
    if not total > 0:
        raise LoadError("the total load is zero: a thrust network needs a load")
    x_hat = mesh.vertices
    diag = float(mesh.bbox_diagonal) or 1.0
    rise_used = _input_rise(network, held) if rise is None else float(rise)
    if not rise_used > 0:
        raise OptionError("the input's free vertices do not rise above the supports; give rise=H (m)")
    z_support = float(x_hat[supp, 2].min())
    zmax = z_support + rise_used
    xtol = 1e-9 * diag if xtol is None else float(xtol)
    rtol = 1e-12 * total if rtol is None else float(rtol)

    import compas_tna
    from compas_tna.diagrams import ForceDiagram, FormDiagram
    from compas_tna.equilibrium import horizontal_nodal, horizontal_nodal_numpy, vertical_from_zmax

    # ---------------------------------------------------------------- form and force diagrams
    faces = [mesh.face_indices[a:b].tolist() for a, b in zip(mesh.face_offsets[:-1], mesh.face_offsets[1:])]
    used = np.flatnonzero(mesh.referenced)
    form = FormDiagram()
    for k in used.tolist():
        x, y, z = (float(c) for c in x_hat[k])
        form.add_vertex(key=k, x=x, y=y, z=z, pz=float(loads[k]), px=0.0, py=0.0,
                        is_support=bool(network.support_mask[k]))
    for f in faces:
        form.add_face(f)
    form.update_boundaries()
    force = ForceDiagram.from_formdiagram(form)
    t_setup = time.perf_counter() - t0

    # ---------------------------------------------------------------- horizontal, then vertical
    t1 = time.perf_counter()
    if horizontal == "nodal":
        horizontal_nodal(form, force, alpha=float(alpha), kmax=int(kmax))
    else:
        horizontal_nodal_numpy(form, force, alpha=float(alpha), kmax=int(kmax))
    t_h = time.perf_counter() - t1
    t2 = time.perf_counter()
    _, scale = vertical_from_zmax(form, zmax, kmax=int(vertical_kmax), xtol=xtol, rtol=rtol, density=0.0)
    t_v = time.perf_counter() - t2

    # ---------------------------------------------------------------- back to formfind's arrays
    keys = np.fromiter(form.vertices(), dtype=np.int64)
    xyz = np.asarray(form.vertices_attributes("xyz", keys=keys.tolist()), dtype=np.float64).reshape(-1, 3)
    x = x_hat.copy()
    keep = free[keys]  # supports and deleted corner vertices stay at their input positions bit for bit
    x[keys[keep]] = xyz[keep]
    uv = np.array(list(form.edges_where({"_is_edge": True})), dtype=np.int64).reshape(-1, 2)
    q = np.asarray(form.edges_attribute("q", keys=[tuple(e) for e in uv.tolist()]), dtype=np.float64)
    ang = np.asarray(form.edges_attribute("_a", keys=[tuple(e) for e in uv.tolist()]), dtype=np.float64)
    lo, hi = uv.min(axis=1), uv.max(axis=1)
    n = mesh.n_vertices
    ekey = mesh.edges[:, 0] * n + mesh.edges[:, 1]  # canonical edges are sorted, so the keys are increasing
    tkey = lo * n + hi
    pos = np.searchsorted(ekey, tkey)
    pos_c = np.minimum(pos, len(ekey) - 1)
    found = ekey[pos_c] == tkey
    active = metrics.active_edge_mask(mesh.edges, held)
    w = np.zeros(mesh.n_edges)
    w[pos_c[found]] = q[found]
    w[~active] = 0.0
    angle = np.zeros(mesh.n_edges)
    angle[pos_c[found]] = ang[found]
    missing = int((~found).sum())
    uncovered = active.copy()
    uncovered[pos_c[found]] = False
    tension_mask = active & (angle > TENSION_ANGLE_DEG)
    tension = np.flatnonzero(tension_mask)

    # ---------------------------------------------------------------- verdict by formfind's metrics
    target = np.zeros((n, 3))
    target[:, 2] = -loads
    target[held] = 0.0
    res = metrics.residual_max_rel(x, w, mesh.edges, free, target)
    zmax_reached = float(x[free, 2].max())
    problems = []
    if tension.size:
        problems.append(f"{tension.size} edges turned to tension (force-diagram edge reversed; first: edge "
                        f"{int(tension[0])})")
    if not res <= metrics.RESIDUAL_TARGET:
        problems.append(f"residual_max_rel {res:.3g} > {metrics.RESIDUAL_TARGET:g} (horizontal equilibrium not reached "
                        f"in kmax={int(kmax)} parallelisation iterations; max angle deviation "
                        f"{float(angle[active].max()) if active.any() else 0.0:.3g} deg)")
    if uncovered.any():
        problems.append(f"{int(uncovered.sum())} active edges have no edge in compas_tna's form diagram "
                        f"(first: edge {int(np.flatnonzero(uncovered)[0])})")
    converged = not problems
    status = "converged" if converged else ("tension" if tension.size else "residual")
    message = (f"compas_tna {compas_tna.__version__}: horizontal_{horizontal}(alpha={float(alpha):g}, "
               f"kmax={int(kmax)}) then vertical_from_zmax(zmax={zmax + z_origin:.6g} m, xtol={xtol:.3g}, "
               f"rtol={rtol:.3g}, density=0); highest free vertex at {zmax_reached + z_origin:.6g} m")
    if problems:
        message += "; not converged: " + "; ".join(problems)
    extra = {
        "tna_version": compas_tna.__version__,
        "n_tension_edges": int(tension.size),
        "tension_edges": [int(e) for e in tension[:20]],
        "max_angle_deviation_deg": float(angle[active].max()) if active.any() else 0.0,
        "zmax": zmax + z_origin, "zmax_reached": zmax_reached + z_origin, "rise_target": rise_used,
        "scale": float(scale),
        "extra_form_edges": missing,
        "timings": {"setup_s": t_setup, "horizontal_s": t_h, "vertical_s": t_v},
    }
    options = {"rise": rise, "alpha": float(alpha), "kmax": int(kmax), "vertical_kmax": int(vertical_kmax),
               "xtol": xtol, "rtol": rtol, "horizontal": horizontal, "density": 0.0}
    return ThrustResult(kind="thrust", method="tna", mesh=mesh, vertices=x, weights=w, fixed=held, target=target,
                        converged=converged, status=status, message=message, iterations=int(kmax),
                        time_s=time.perf_counter() - t0,
                        history={"residual": np.array([res]), "distance": np.array([np.nan])},
                        evaluations=1, options=options, warnings=[], extra=extra, loads=loads,
                        supports=network.supports)
