"""The perfect Laplacian of a polygon mesh (Herholz et al., Algorithm 1, Sections 3.1-3.3 and 4).

Planar meshes (eq. 4): fixed boundary, zero right-hand side, weights normalised each iteration (line 5).
Meshes in space (eq. 9-10): right-hand side = the integrated mean-curvature normal of the input with eq. 1's sign,
so the input with its reference weights satisfies it exactly — ``(L_cot x̂)_i`` for triangle meshes (libigl's
cotangent Laplacian), minus the area gradient for polygon meshes (the two agree on triangles). A spatial run is
not normalised: with a fixed non-zero right-hand side, rescaling the weights would move the solution.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np
import scipy.sparse as sp

from . import metrics
from .accel import Evaluation, IterationOptions, check_iteration_options, iterate_weights, resolve_accel
from .errors import MeshError, NumericalBreakdown, OptionError, SupportError
from .laplacian import LaplacianSystem
from .mesh import PolygonMesh, check_mesh, local_frame_origin
# make_options is re-exported (formfind.perfect.make_options)
from .options import callable_or_none, did_you_mean, flag, make_options, start_log_weights  # noqa: F401
from .results import PerfectResult, in_input_frame, moved_callback
from .supports import vertex_selection

__all__ = ["PerfectOptions", "perfect_laplacian", "mean_curvature_normal", "existence_lp", "flipped_faces",
           "is_planar"]


STEADY_MODES = ("auto", "start", "off")


@dataclass(frozen=True)
class PerfectOptions:
    """Options of :func:`perfect_laplacian` (one default each; unknown names raise).

    tol, max_iters, accel, memory, weight_floor, time_limit, record_iterates : see
    :class:`formfind.accel.IterationOptions`.
    normalise : apply line 5 of Algorithm 1 (None: planar yes, spatial no).
    backend : factorisation backend (``auto``, ``pardiso``, ``cholmod``, ``qdldl``, ``splu``, ``cholespy``).
    check_existence : run the existence LP of Section 4 (None: when the mesh has <= 20000 free vertices).
    steady : planar meshes (zero right-hand side): ``"auto"`` / ``"start"`` try, before the first step, the
        positive weights under which the input is its own Tutte embedding (linear precision,
        :mod:`formfind.precision`), the steady state of every planar mesh that admits a perfect Laplacian;
        found, the run jumps there and the update verifies it; ``"off"`` never tries (the weights then depend
        on the iteration path). Ignored for meshes in space and with ``accel="none"`` (the plain update stays
        plain).
    """

    tol: float = 1e-6
    max_iters: int = 5000
    accel: str = "anderson"
    memory: int = 6
    weight_floor: float = 1e-15
    time_limit: float | None = None
    record_iterates: bool = False
    normalise: bool | None = None
    backend: str = "auto"
    check_existence: bool | None = None
    steady: str = "auto"

    def __post_init__(self):
        check_iteration_options(self)
        flag("record_iterates", self.record_iterates)
        flag("normalise", self.normalise, allow_none=True)
        flag("check_existence", self.check_existence, allow_none=True)
        if self.steady not in STEADY_MODES:
            raise OptionError(f"unknown steady {self.steady!r}{did_you_mean(self.steady, STEADY_MODES)}; "
                              f"choose one of {', '.join(STEADY_MODES)}")

    def iteration(self, rescue_after: int | None = None) -> IterationOptions:
        return IterationOptions(tol=self.tol, max_iters=self.max_iters, accel=self.accel, memory=self.memory,
                                weight_floor=self.weight_floor, time_limit=self.time_limit,
                                record_iterates=self.record_iterates, rescue_after=rescue_after)


def is_planar(vertices: np.ndarray, rel_tol: float = 1e-10) -> bool:
    """True when all points lie in one plane (smallest singular value of the centred points ~ 0)."""
    v = np.asarray(vertices, dtype=np.float64)
    if len(v) < 4:
        return True
    c = v - v.mean(axis=0)
    s = np.linalg.svd(c, compute_uv=False)
    return bool(s[-1] <= rel_tol * max(s[0], 1e-300))


def mean_curvature_normal(mesh: PolygonMesh, vertices: np.ndarray | None = None) -> np.ndarray:
    """(n, 3) integrated mean-curvature normal with eq. 1's sign: ``(L x̂)_i`` (eq. 9).

    Triangle meshes: libigl's cotangent Laplacian applied to the positions (``igl.cotmatrix``); polygon meshes:
    minus the gradient of the total area ``sum_f |A_f|`` with ``A_f`` the vector area, i.e.
    ``-1/2 sum_f n_f x (x_prev - x_next)`` — the same vector for triangles.
    """
    v = mesh.vertices if vertices is None else np.asarray(vertices, dtype=np.float64)
    if mesh.n_faces and np.all(mesh.face_degrees == 3):
        try:
            import igl
            F = mesh.face_indices.reshape(-1, 3)
            local = v - 0.5 * (v.min(axis=0) + v.max(axis=0))   # L's rows sum to 0: the same, without the
            L = igl.cotmatrix(local, F)                          # cancellation of site coordinates
            return np.asarray(L @ local)
        except ImportError:  # pragma: no cover - libigl is a dependency
            pass
    return -area_gradient(mesh, v)


def area_gradient(mesh: PolygonMesh, v: np.ndarray) -> np.ndarray:
    """(n, 3) gradient of the total surface area ``sum_f |A_f|`` (vector areas) with respect to the positions."""
    va = mesh.face_vector_areas(v)
    nrm = np.linalg.norm(va, axis=1)
    unit = va / np.where(nrm > 0, nrm, 1.0)[:, None]
    he = mesh.halfedges
    # dA_f/dx_a from half-edge (a -> b): 1/2 (b x n_f) ; from the previous half-edge (p -> a): 1/2 (n_f x p)
    nf = unit[mesh.halfedge_face]
    a, b = he[:, 0], he[:, 1]
    # positions relative to the face's first corner: the corner's terms cancel within each face, exactly, where
    # the absolute coordinates of a site (2.6e6 m) would cancel only in the sums, to their rounding
    rel_a, rel_b = mesh.halfedge_ends_from_face_corner(v)
    contrib_a = 0.5 * np.cross(rel_b, nf)   # d/dx_a of 1/2 n.(x_a x x_b) = 1/2 x_b x n
    contrib_b = 0.5 * np.cross(nf, rel_a)   # d/dx_b of 1/2 n.(x_a x x_b) = 1/2 n x x_a
    g = np.zeros((mesh.n_vertices, 3))
    for k in range(3):
        g[:, k] = (np.bincount(a, weights=contrib_a[:, k], minlength=mesh.n_vertices)
                   + np.bincount(b, weights=contrib_b[:, k], minlength=mesh.n_vertices))
    return g


def flipped_faces(mesh: PolygonMesh, vertices: np.ndarray) -> dict:
    """Faces whose signed plan area changed sign relative to the input orientation (CONTRACT.md).

    Returns ``{"flipped": [...], "degenerate": [...]}``: flipped when the signed area (in the input's sense) is
    below ``-1e-12 * mean |area|``, degenerate when its magnitude is below that threshold.
    """
    a0 = mesh.face_plan_areas()
    a = mesh.face_plan_areas(vertices)
    sign = np.where(a0 >= 0, 1.0, -1.0)
    s = a * sign
    thr = 1e-12 * float(np.mean(np.abs(a))) if len(a) else 0.0
    return {"flipped": np.flatnonzero(s < -thr).tolist(), "degenerate": np.flatnonzero(np.abs(s) <= thr).tolist()}


def existence_lp(mesh: PolygonMesh, fixed: np.ndarray, target: np.ndarray | None = None,
                 w_max: float = 1.0, zero_tol: float = 1e-9) -> dict:
    """Section 4: does the input admit a perfect Laplacian as it stands? A linear program (HiGHS).

    Maximise ``t`` subject to linear precision ``sum_j w_ij (x̂_j - x̂_i) = g_i`` at every free vertex,
    ``t <= w_ij <= w_max`` on the active edges. Verdict ``strict`` when ``t > zero_tol``; otherwise a second LP
    maximises ``sum_e min(w_e, w_max/100)`` over ``w >= 0`` to find which edges can carry weight: ``nonnegative``
    if some nonzero solution exists (the edges that must be 0 are listed), else ``none``.

    Returns
    -------
    dict with ``verdict``, ``min_weight`` (the optimal t), ``zero_edges`` (edge indices forced to 0).
    """
    from scipy.optimize import linprog

    x = mesh.vertices
    edges = mesh.edges
    fixed = np.asarray(fixed, dtype=bool)
    free = ~fixed & mesh.referenced
    act = np.flatnonzero(metrics.active_edge_mask(edges, ~free))
    fidx = np.flatnonzero(free)
    pos = -np.ones(mesh.n_vertices, dtype=np.int64)
    pos[fidx] = np.arange(len(fidx))
    e = edges[act]
    d = x[e[:, 1]] - x[e[:, 0]]  # x_j - x_i
    dims = [0, 1] if is_planar(x) and target is None else [0, 1, 2]
    if is_planar(x) and target is None:
        # work in the plane's own 2D coordinates
        c = x - x.mean(axis=0)
        _, _, vt = np.linalg.svd(c, full_matrices=False)
        d = d @ vt[:2].T
        dims = [0, 1]
    rows, cols, vals = [], [], []
    nd = len(dims)
    for k in range(nd):
        for end, sgn in ((0, 1.0), (1, -1.0)):
            vtx = e[:, end]
            ok = free[vtx]
            rows.append(pos[vtx[ok]] * nd + k)
            cols.append(np.flatnonzero(ok))
            vals.append(sgn * d[ok, k])
    A = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(len(fidx) * nd, len(act)))
    g = np.zeros((len(fidx), nd)) if target is None else np.asarray(target)[fidx][:, dims]
    b = g.ravel()
    na = len(act)
    # LP 1: max t
    A1 = sp.hstack([A, sp.csr_matrix((A.shape[0], 1))]).tocsr()
    ub_rows = sp.hstack([-sp.eye(na), sp.csr_matrix(np.ones((na, 1)))]).tocsr()  # t - w <= 0
    cost = np.zeros(na + 1)
    cost[-1] = -1.0
    res = linprog(cost, A_ub=ub_rows, b_ub=np.zeros(na), A_eq=A1, b_eq=b,
                  bounds=[(0, w_max)] * na + [(0, w_max)], method="highs")
    if res.status == 0 and -res.fun > zero_tol:
        return {"verdict": "strict", "min_weight": float(-res.fun), "zero_edges": []}
    tmin = float(-res.fun) if res.status == 0 else 0.0
    # LP 2: which edges can be positive
    cap = w_max / 100.0
    A2 = sp.hstack([A, sp.csr_matrix((A.shape[0], na))]).tocsr()
    ub2 = sp.hstack([-sp.eye(na), sp.eye(na)]).tocsr()  # s - w <= 0
    cost2 = np.concatenate([np.zeros(na), -np.ones(na)])
    res2 = linprog(cost2, A_ub=ub2, b_ub=np.zeros(na), A_eq=A2, b_eq=b,
                   bounds=[(0, w_max)] * na + [(0, cap)] * na, method="highs")
    if res2.status != 0:
        return {"verdict": "none", "min_weight": tmin, "zero_edges": act.tolist()}
    s = res2.x[na:]
    if s.max() <= zero_tol:
        return {"verdict": "none", "min_weight": tmin, "zero_edges": act.tolist()}
    zero = act[s <= zero_tol * cap]
    # nonnegative needs the positive edges to hold every free vertex (a spanning structure)
    pos_edges = edges[act[s > zero_tol * cap]]
    held = np.zeros(mesh.n_vertices, dtype=bool)
    held[pos_edges.ravel()] = True
    if not held[fidx].all():
        return {"verdict": "none", "min_weight": tmin, "zero_edges": zero.tolist()}
    return {"verdict": "nonnegative", "min_weight": tmin, "zero_edges": zero.tolist()}


def _nonconvex_fixed_loops(mesh: PolygonMesh, fixed: np.ndarray) -> list[str]:
    """Warnings for fixed boundary loops that are not convex in their plane (Tutte's guarantee is then void)."""
    out = []
    v = mesh.vertices
    c = v[mesh.referenced] - v[mesh.referenced].mean(axis=0)
    basis = np.linalg.svd(c, full_matrices=False)[2][:2]
    for loop in mesh.boundary_loops:
        if len(loop) < 4 or not fixed[loop].all():
            continue
        p = v[loop] @ basis.T
        a = np.roll(p, -1, axis=0) - p
        b = np.roll(a, -1, axis=0)
        turn = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        scale = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
        sign = np.sign(_shoelace2(p))
        reflex = np.flatnonzero(turn * sign < -1e-12 * scale)
        if reflex.size:
            vtx = int(loop[(reflex[0] + 1) % len(loop)])
            out.append(f"the fixed boundary loop through vertex {vtx} is not convex ({reflex.size} reflex "
                       f"vertices, first {vtx}): Tutte's guarantee against flipped faces is void; flips are "
                       f"checked and reported")
    return out


def _shoelace2(p: np.ndarray) -> float:
    return 0.5 * float(np.dot(p[:, 0], np.roll(p[:, 1], -1)) - np.dot(np.roll(p[:, 0], -1), p[:, 1]))


def _default_fixed(mesh: PolygonMesh) -> np.ndarray:
    fixed = mesh.boundary_vertex_mask.copy()
    if not fixed.any():
        raise SupportError("the mesh has no boundary (closed mesh): give the fixed vertices explicitly "
                           "(--fixed RULE), e.g. --fixed 0+1+2")
    return fixed


def _check_fixed(mesh: PolygonMesh, fixed: np.ndarray) -> None:
    ref = mesh.referenced
    if not (fixed & ref).any():
        raise SupportError("no fixed vertex: the system would be singular; fix some vertices (--fixed RULE)")
    if (fixed | ~ref).all():
        raise SupportError(f"every vertex is fixed: nothing to solve for; free some vertices{mesh.unwelded_note()}")
    bad = mesh.unheld_components(fixed)
    if bad:
        c, v = bad[0]
        raise SupportError(f"connected component {c} (containing vertex {v}) has no fixed vertex: the "
                           f"system would be singular; fix at least one of its vertices{mesh.unwelded_note()}")


class _LaplaceJacobian:
    """Directional derivative ``J v`` of the fixed-point residual ``R(u) = G(u) - u`` of one evaluation of
    Algorithm 1 on log-weights ``u`` (eq. 8), for Newton-Krylov steps (``accel="newton"``).

    ``R_e = log(|e(x(u))| / |e_0|)``, less ``log ||exp(u)||`` when the weights are normalised (planar, eq. 4
    with ``g = 0``: ``x`` does not change with the scale of ``w``). With ``dw = w * v``, eq. 4 differentiated at
    the free vertices gives ``K dX = -B_f^T (dw * (X_j - X_i))`` over the solved columns (one triangular solve
    with this evaluation's factor, no factorisation; ``g`` does not depend on ``w``), then
    ``dR_e = e . de / |e|^2`` (less ``sum_e w_e^2 v_e`` for normalised ``w``, ``|w| = 1``). Valid only while
    the system still holds this evaluation's factor.

    Shapes: ``w``, ``length`` (m_active,); ``d`` (m_active, 3) edge vectors ``x_j - x_i``; ``solved`` the
    coordinate columns eq. 4 is solved for.
    """

    def __init__(self, system, incidence, incidence_t_free, free_idx, solved, w, d, length, normalised):
        self.system, self.incidence, self.bt_free = system, incidence, incidence_t_free
        self.free_idx, self.solved, self.w, self.d = free_idx, list(solved), w, d
        self.len2 = length * length
        self.normalised = bool(normalised)
        self.generation = system.n_factorisations

    def __call__(self, v: np.ndarray) -> np.ndarray:
        """``dR = J v`` for a direction ``v`` (m_active,) in log-weights."""
        if self.system.n_factorisations != self.generation:
            raise RuntimeError("stale Jacobian: the Laplacian was refactorised since this evaluation")
        dw = self.w * v
        dR = np.zeros(len(v))
        if self.solved:
            cols = self.d[:, self.solved]
            dX = self.system.solve_free(-(self.bt_free @ (dw[:, None] * cols)), refine=False)
            dx = np.zeros((self.incidence.shape[1], len(self.solved)))
            dx[self.free_idx] = dX
            de = self.incidence @ dx
            dR = np.einsum("ij,ij->i", cols, de) / self.len2
        if self.normalised:
            dR = dR - float((self.w * self.w) @ v)
        return dR


def perfect_laplacian(mesh: PolygonMesh, fixed=None, rhs="auto", w0=None, options: PerfectOptions | None = None,
                      callback=None, observe=None, **kwargs) -> PerfectResult:
    """Compute a perfect Laplacian of a polygon mesh by the multiplicative update (Algorithm 1, eq. 8).

    Parameters
    ----------
    mesh : PolygonMesh (planar or in space; faces of any degree).
    fixed : (n,) bool mask or index array of held vertices, or a support rule (``"outer"``, ``"corners"``,
        ``"box:..."``, ... as ``formfind perfect --fixed``); default every boundary vertex (all loops).
    rhs : ``"auto"`` (planar: 0; spatial: :func:`mean_curvature_normal` of the input, eq. 10, which needs faces:
        a mesh in space with line edges only is a MeshError), ``"zero"``, or an (n, 3) array ``g`` of
        ``sum_j w_ij (x_j - x_i) = g_i``.
    w0 : (m,) initial weights (default 1, the paper's choice).
    options : :class:`PerfectOptions`; keyword arguments override its fields (unknown names raise OptionError).
    callback : ``callback(info) -> bool`` after each iteration (True stops).
    observe : optional ``observe(system, w) -> (n, k)`` array (m) computed from every iterate's factorisation
        (``system``: the :class:`~formfind.laplacian.LaplacianSystem` just factorised with the active weights
        ``w``), whose step the stopping rule watches as it watches the positions': a flat thrust network's
        heights, which the plan alone does not fix (:func:`formfind.thrust.form_find` with a flat input).

    Returns
    -------
    PerfectResult
        positions ``vertices`` (n, 3) and the weights ``weights`` (m,) they solved with (every iterate is an exact
        solve of eq. 4), history, ``converged``/``status``/``message``, ``mu``, ``existence`` (LP verdict),
        ``vanishing_edges``, deviation and residual (CONTRACT.md).
        A mesh far from the origin (site coordinates) is solved in a frame at its centre and returned in the
        input's (:func:`formfind.mesh.local_frame_origin`; ``extra["local_frame_origin"]``).

    Examples
    --------
    >>> import numpy as np
    >>> from formfind import PolygonMesh
    >>> from formfind.perfect import perfect_laplacian
    >>> V = [[0, 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0], [1, 1.2, 0]]
    >>> m = PolygonMesh.from_faces(V, [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    >>> r = perfect_laplacian(m, tol=1e-10)
    >>> r.converged, bool(np.allclose(r.vertices, V, atol=1e-8))
    (True, True)
    """
    if "supports" in kwargs:
        # the command line takes --supports for --fixed; in Python the held vertices are the argument fixed
        raise OptionError("supports: not an option of perfect_laplacian; its held vertices are fixed= (a rule "
                          "such as 'outer', indices or a mask), e.g. perfect_laplacian(mesh, fixed='outer')")
    opts = make_options(PerfectOptions, options, **kwargs)
    check_mesh(mesh)
    callable_or_none("callback", callback)
    callable_or_none("observe", observe)
    if isinstance(fixed, str):   # a rule, resolved on the input's own coordinates (near:, box: and below: name them)
        from .supports import resolve_supports
        fixed = resolve_supports(mesh, fixed)
    origin = local_frame_origin(mesh)
    if origin is not None:   # site coordinates: solved in a frame at the mesh's centre, returned in the input's
        local = perfect_laplacian(mesh.with_vertices(mesh.vertices - origin), fixed, rhs, w0, opts,
                                  moved_callback(callback, origin), observe)
        return in_input_frame(local, mesh, origin)
    if isinstance(rhs, str) and rhs == "auto" and not mesh.n_faces and not is_planar(mesh.vertices[mesh.referenced]):
        # no faces, no mean-curvature normal: the target would be 0 and the network would collapse onto its
        # fixed vertices (a result's network.vtp, a line network, gave deviation 0.72 and "converged")
        raise MeshError(f"the mesh lies in space and has no faces ({mesh.n_edges} line edges only, as a result's "
                        f"network.vtp): the perfect Laplacian of a mesh in space is the input's mean-curvature "
                        f"normal (eq. 9-10), which needs faces; give the mesh with its faces (a result's "
                        f"network.obj), or in Python rhs='zero' for L x = 0 (a collapse onto the fixed vertices)")
    t0 = time.perf_counter()
    n = mesh.n_vertices
    if fixed is None:
        fixed_mask = _default_fixed(mesh)
    else:
        fixed_mask = np.zeros(n, dtype=bool)
        f = vertex_selection(fixed, n, "fixed", mask="fixed mask")
        bad = f[(f < 0) | (f >= n)]
        if bad.size:
            raise SupportError(f"fixed vertex {int(bad[0])} does not exist (valid 0..{n - 1})")
        fixed_mask[f] = True
    _check_fixed(mesh, fixed_mask)
    held = fixed_mask | ~mesh.referenced
    planar = is_planar(mesh.vertices[mesh.referenced])
    if isinstance(rhs, str):
        if rhs == "auto":
            g = np.zeros((n, 3)) if planar else mean_curvature_normal(mesh)
        elif rhs == "zero":
            g = np.zeros((n, 3))
        else:
            raise OptionError(f"rhs must be 'auto', 'zero' or an (n, 3) array, got {rhs!r}")
    else:
        try:
            g = np.asarray(rhs, dtype=np.float64)
        except (TypeError, ValueError):
            raise OptionError(f"rhs must be 'auto', 'zero' or a ({n}, 3) array of numbers, got "
                              f"{type(rhs).__name__} that is not numbers") from None
        if g.shape != (n, 3):
            raise OptionError(f"rhs has shape {g.shape}, expected ({n}, 3)")
        bad = np.flatnonzero(~np.isfinite(g).all(axis=1) & ~held)
        if bad.size:     # it reached the first solve as "non-finite positions (singular system?)"
            raise OptionError(f"rhs must be finite at the free vertices: vertex {int(bad[0])} has "
                              f"{g[bad[0]].tolist()} ({bad.size} such vertices)")
    g = np.where(held[:, None], 0.0, g)
    normalise = planar and not np.any(g) if opts.normalise is None else bool(opts.normalise)
    if normalise and np.any(g):
        raise OptionError("normalise=True with a non-zero right-hand side would move the solution "
                          "(Section 3.2); use normalise=False for meshes in space")
    system = LaplacianSystem(n, mesh.edges, fixed_mask, inert=~mesh.referenced, backend=opts.backend)
    active = system.active
    x_hat = mesh.vertices
    len_hat = mesh.edge_lengths()[active]
    edges_act = mesh.edges[active]
    free = system.free
    diag = mesh.bbox_diagonal

    def full_w(wa):
        w = np.zeros(mesh.n_edges)
        w[active] = wa
        return w

    residual = metrics.ResidualEvaluator(edges_act, n, free)   # inactive edges carry no force
    incidence = metrics.edge_incidence(edges_act, n)           # (m_active, n): e = incidence @ x
    free_idx = system.free_index
    g_free = g[free_idx]
    g_norm = np.sqrt(np.einsum("ij,ij->i", g_free, g_free))
    # a coordinate that is constant over the referenced vertices with no load stays constant exactly (each
    # row of eq. 4 reads sum_j w_ij (c - c) = 0): it needs no solve
    ref = mesh.referenced
    solved = [k for k in range(3) if np.any(g_free[:, k]) or np.ptp(x_hat[ref, k]) > 0]

    incidence_t_free = incidence.T.tocsr()[free_idx]           # (n_free, m_active)

    def evaluate(u):
        w = np.exp(u)
        if normalise:
            w = w / np.linalg.norm(w)
        system.factor(full_w(w))
        defect = np.zeros((len(free_idx), 3))
        x = x_hat.copy()
        if solved:
            b = system.rhs(x_hat[:, solved], g[:, solved])
            sol, lin_res = system.solve_free(b, return_residual=True)
            x[np.ix_(free_idx, solved)] = sol
            defect[:, solved] = lin_res      # b - K x = sum_j w_ij (x_j - x_i) - g_i at the free vertices
        ev_vec = incidence @ x
        length = np.sqrt(np.einsum("ij,ij->i", ev_vec, ev_vec))
        if np.any(length <= 0) or not np.isfinite(length).all():
            raise NumericalBreakdown("an edge collapsed to zero length")
        res = residual.from_defect(defect, w, length, g_norm)
        extra = {"jvp": _LaplaceJacobian(system, incidence, incidence_t_free, free_idx, solved, w, ev_vec, length,
                                         normalise)}
        if observe is not None:
            extra["observed"] = observe(system, w)
        return Evaluation(x=x, w=w, f=np.log(length / len_hat), residual=res, extra=extra)

    if w0 is None:
        u0 = np.zeros(int(active.sum()))
    else:
        u0 = start_log_weights(w0, mesh.edges, active)

    def deviation(x):
        dx = x - x_hat
        return float(np.sqrt(np.einsum("ij,ij->i", dx, dx).max()) / (diag if diag > 0 else 1.0))

    steady_info: dict = {}
    jump = None
    if planar and normalise and not np.any(g) and opts.steady != "off" and opts.accel != "none" and len(edges_act):
        def jump(ev):
            """Log-weights (m_active,) with linear precision (the input is then the fixed point), or None."""
            from .precision import LinearPrecision
            t_begin = time.perf_counter()
            found = LinearPrecision.of_mesh(x_hat, edges_act, free_idx, opts.backend).positive_weights(ev.w)
            steady_info.update({k: v for k, v in found.items() if k != "weights"})
            steady_info["time_s"] = time.perf_counter() - t_begin
            return None if found["weights"] is None else np.log(found["weights"])

    outcome = iterate_weights(evaluate, u0, diag, opts.iteration(rescue_after=0 if jump else None),
                              callback=callback, deviation=deviation, rescue=jump)
    ev = outcome.evaluation
    message = outcome.message
    if outcome.rescued_at is not None:
        message += (f" (jumped before the first step to positive weights with linear precision: "
                    f"{steady_info['steps']} affine-scaling steps, {steady_info['time_s']:.3g} s)")
    if steady_info:
        steady_info["jumped_at"] = outcome.rescued_at
    w = full_w(ev.w)
    ratio = np.exp(ev.f)
    alive = ev.w >= 1e-12 * ev.w.max()
    mu = float(1.0 / np.median(ratio[alive])) if alive.any() else float("nan")
    check = opts.check_existence if opts.check_existence is not None else (int(free.sum()) <= 20000)
    existence = None
    if check:
        try:
            existence = existence_lp(mesh, fixed_mask, None if not np.any(g) else g,
                                     w_max=1.0 if not np.any(g) else 1e6)
        except Exception as exc:  # the LP is a report, never a reason to lose the result
            existence = {"verdict": None, "min_weight": None, "zero_edges": [], "error": str(exc)}
    warnings_ = list(mesh.validation_warnings)
    if planar:
        warnings_ += _nonconvex_fixed_loops(mesh, fixed_mask)
    extra = {"backend": system.backend_name, "rejected_steps": outcome.rejected_steps, **outcome.stats,
             "timings": {k: float(v) for k, v in system.timings.items()}, "steady_state": steady_info}
    if planar:
        flips = flipped_faces(mesh, ev.x)
        extra["flipped_faces"] = flips["flipped"]
        extra["degenerate_faces"] = flips["degenerate"]
        if flips["flipped"]:
            warnings_.append(f"{len(flips['flipped'])} faces flipped (first: face {flips['flipped'][0]}); "
                             f"the fixed boundary is probably not convex (Tutte's guarantee needs a convex one)")
    result = PerfectResult(
        kind="perfect", method=("update" if opts.accel == "none" else
                                f"update+{resolve_accel(opts.accel, int(active.sum()))}")
        + ("+steady" if outcome.rescued_at is not None else ""), mesh=mesh,
        vertices=ev.x, weights=w, fixed=held, target=g, converged=outcome.converged, status=outcome.status,
        message=message, iterations=outcome.iterations, time_s=time.perf_counter() - t0,
        history=outcome.history, evaluations=outcome.evaluations, iterates=outcome.iterates,
        options={k: v for k, v in asdict(opts).items()}, warnings=warnings_, extra=extra,
        mu=mu, planar=planar, existence=existence)
    return result
