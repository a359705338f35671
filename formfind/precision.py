"""Linear precision: positive weights under which a planar mesh is its own Tutte embedding (Section 4).

A planar mesh with its boundary fixed is a steady state of Algorithm 1 exactly when some positive weights
``w`` reproduce it: ``sum_j w_ij (x̂_j - x̂_i) = 0`` at every free vertex (eq. 4 with ``x = x̂``), i.e. ``A w = 0``
with ``A`` (2 n_free, m) the in-plane edge vectors ``x̂_j - x̂_i`` of the active edges (the existence LP of
:func:`formfind.perfect.existence_lp` asks the same question). Where such weights exist the update converges to
the input itself, but slowly on large meshes (a graded 1e6-vertex grid: > 200 Anderson iterations), and the
weights it ends at are one of many (``A w = 0`` has a cone of positive solutions; on a tensor-product grid each
row and each column has a scale of its own), chosen by the iteration path.

:class:`LinearPrecision` finds such weights directly, by affine scaling (Dikin's method) from the current weights
``w``: the step ``delta = -D A^T (A D A^T)^-1 A w`` with ``D = diag(w^2)`` is the smallest change of ``w`` *relative
to itself* (``sum (delta / w)^2``) that gives ``A (w + delta) = 0``. If ``w + delta`` is positive it is the answer
(the positive weights nearest the start in that metric); otherwise a fraction of the step that keeps every
weight at least ``1 - FRACTION_TO_BOUNDARY`` of itself is taken (``A w`` shrinks by the same fraction) and the
scaling is repeated, at most ``MAX_STEPS`` times. Each step is one factorisation of ``A D A^T``: a 2 x 2 block
Laplacian of the free vertices (2 n_free rows, the mesh's sparsity), pattern and symbolic analysis fixed.
From ``w = 1`` the answer depends on the mesh alone (not on the vertex order): the canonical perfect Laplacian
nearest the combinatorial one.

:class:`ReducedEquilibrium` applies the same affine scaling to a converged plan's horizontal equilibrium
(a flat form diagram's self-stress, :func:`formfind.thrust._canonical_plan_weights`), with the forces of edges
held fixed on the right-hand side and the across-chain equations of vertices on straight chains dropped.
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from .errors import NumericalBreakdown

MAX_STEPS = 5                 # affine-scaling steps at most (each one factorisation; perturbed grids that admit
                              # weights needed 2-4, and a mesh that does not keeps taking steps of ~0.5 towards a
                              # weight of 0)
SINGULAR_DEFECT = 1e-9        # a full step that leaves this much defect: A D A^T is singular
FRACTION_TO_BOUNDARY = 0.9    # a partial step keeps every weight at least 10 % of itself
MIN_STEP = 1e-3               # ... and one shorter than this means no positive solution near: give up
PRECISION_TOL = 1e-13         # |A w| <= this * max|A| |w| (relative): linear precision reached
SETTLED_STEP = 1e-12          # until_settled: a step this small (relative to the largest weight) ends the iteration
ROUNDING_DEFECT = 1e-15       # ... as does a defect at the rounding level
VANISHING_SHARE = 1e-9        # allow_vanishing: a weight driven below this share leaves (near sqrt of the 1e-13
                              # diagonal shift of A D A^T the steps stop moving it: it would stall there)
MIN_WEIGHT_SHARE = 1e-12      # the answer's smallest weight relative to its largest (CONTRACT.md's vanishing
                              # threshold): below it an edge is vanishing, not a positive weight


def _equilibrium_matrix(d: np.ndarray, ends: np.ndarray, n_free: int) -> sp.csr_matrix:
    """A (2 n_free, m), rows ``(2 i, 2 i + 1)`` the x and y equilibrium of free vertex ``i``: the free end i of
    edge (i, j) gets ``+d``, the free end j gets ``-d`` (``d`` (m, 2) the edge vectors ``x_j - x_i``)."""
    rows, cols, vals = [], [], []
    for end, sign in ((0, 1.0), (1, -1.0)):
        k = np.flatnonzero(ends[:, end] >= 0)
        for a in range(2):
            rows.append(2 * ends[k, end] + a)
            cols.append(k)
            vals.append(sign * d[k, a])
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(2 * n_free, len(d)))


class LinearPrecision:
    """The linear-precision equations ``A w = 0`` of a planar mesh and their positive solutions.

    Parameters
    ----------
    plane_vectors : (m, 2) in-plane vectors ``x̂_j - x̂_i`` (m) of the active edges (at least one free end).
    ends_free : (m, 2) int64, the local free index (0..n_free-1) of each edge's first / second end, -1 if held.
    n_free : number of free vertices.
    backend : factorisation backend for ``A D A^T`` (:func:`formfind.solvers.make_factorization`).
    """

    def __init__(self, plane_vectors: np.ndarray, ends_free: np.ndarray, n_free: int, backend: str = "auto"):
        d = np.asarray(plane_vectors, dtype=np.float64)
        ends = np.asarray(ends_free, dtype=np.int64)
        m = len(d)
        self.m, self.n_free, self.backend = m, int(n_free), backend
        self.A = _equilibrium_matrix(d, ends, self.n_free)
        self.At = self.A.T                  # CSC view: products only
        self._scale = float(np.abs(d).max()) if m else 1.0
        self._build_normal_pattern(d, ends)
        self._factor = None
        self.timings = {"factorisation": 0.0, "solve": 0.0, "analysis": 0.0}

    def _build_normal_pattern(self, d: np.ndarray, ends: np.ndarray) -> None:
        """The upper triangle's pattern of ``A D A^T = sum_k D_k a_k a_k^T`` (2 x 2 blocks on the scalar pattern of
        the free vertices' adjacency) the slots, edges and values with ``data = bincount(slot, value * D[edge])``.

        Edge k = (i, j) adds ``D_k d d^T`` to the diagonal blocks of its free ends and ``-D_k d d^T`` to block
        (i, j). In block row ``2i`` the scalar row's entries ``q = 0, 1, ...`` (the diagonal first) take slots
        ``2q, 2q + 1``; in row ``2i + 1`` the diagonal block keeps only ``(2i+1, 2i+1)``, so slots ``2q - 1 + b``.
        """
        nf = self.n_free
        e0, e1 = ends[:, 0], ends[:, 1]
        both = np.flatnonzero((e0 >= 0) & (e1 >= 0))
        lo, hi = np.minimum(e0[both], e1[both]), np.maximum(e0[both], e1[both])
        keys, inverse = np.unique(np.concatenate([np.arange(nf, dtype=np.int64) * (nf + 1), lo * nf + hi]),
                                  return_inverse=True)
        count = np.bincount(keys // nf, minlength=nf)
        sptr = np.concatenate([[0], np.cumsum(count)])
        scol = keys % nf
        block_len = np.empty(2 * nf, dtype=np.int64)
        block_len[0::2], block_len[1::2] = 2 * count, 2 * count - 1
        bptr = np.concatenate([[0], np.cumsum(block_len)])
        nnz = int(bptr[-1])
        srow = np.repeat(np.arange(nf, dtype=np.int64), count)
        q = np.arange(len(keys), dtype=np.int64) - sptr[srow]
        indices = np.empty(nnz, dtype=np.int64)
        indices[bptr[2 * srow] + 2 * q] = 2 * scol
        indices[bptr[2 * srow] + 2 * q + 1] = 2 * scol + 1
        off = q > 0
        indices[bptr[2 * srow[off] + 1] + 2 * q[off] - 1] = 2 * scol[off]
        indices[bptr[2 * srow + 1] + 2 * q] = 2 * scol + 1       # q = 0: the diagonal (2i+1, 2i+1) at offset 0
        slots, edge_of, values = [], [], []
        for end in (0, 1):                                       # diagonal blocks: (0,0), (0,1), (1,1)
            k = np.flatnonzero(ends[:, end] >= 0)
            v = ends[k, end]
            for at, (a, b) in ((bptr[2 * v], (0, 0)), (bptr[2 * v] + 1, (0, 1)), (bptr[2 * v + 1], (1, 1))):
                slots.append(at)
                edge_of.append(k)
                values.append(d[k, a] * d[k, b])
        qk = inverse[nf:] - sptr[lo]                             # the off-diagonal block (lo, hi)
        for a in (0, 1):
            for b in (0, 1):
                slots.append(bptr[2 * lo + a] + 2 * qk - a + b)
                edge_of.append(both)
                values.append(-d[both, a] * d[both, b])
        self._indptr, self._indices = bptr, indices
        # data = bincount(slot, value * D[edge]): cheaper to set up than a sparse S (2e7 entries at 1e6 vertices)
        # for the few factorisations an answer takes
        self._slot, self._edge_of = np.concatenate(slots), np.concatenate(edge_of)
        self._value = np.concatenate(values)
        self._diag = np.empty(2 * nf, dtype=np.int64)
        self._diag[0::2], self._diag[1::2] = bptr[0:-1:2], bptr[1::2]

    @classmethod
    def of_mesh(cls, vertices: np.ndarray, edges: np.ndarray, free_index: np.ndarray, backend: str = "auto"):
        """The equations of a planar mesh: ``vertices`` (n, 3) in one plane, ``edges`` (m, 2) the active edges,
        ``free_index`` (n_free,) the free vertices. Works in the plane's own 2D coordinates."""
        x = np.asarray(vertices, dtype=np.float64)
        used = np.zeros(len(x), dtype=bool)
        used[edges.ravel()] = True
        centred = x[used] - x[used].mean(axis=0)
        basis = np.linalg.svd(centred, full_matrices=False)[2][:2]
        d = (x[edges[:, 1]] - x[edges[:, 0]]) @ basis.T
        local = -np.ones(len(x), dtype=np.int64)
        local[free_index] = np.arange(len(free_index))
        out = cls(d, local[edges], len(free_index), backend)
        out.basis = basis                   # (2, 3): the plane's axes, in which A's rows are written
        return out

    def defect(self, w: np.ndarray, rhs: np.ndarray | None = None) -> float:
        """``max |A w - rhs|`` relative to ``max |A| max |w|`` (0: the mesh is in equilibrium under ``w``)."""
        w = np.asarray(w, dtype=np.float64)
        r = self.A @ w if rhs is None else self.A @ w - rhs
        return float(np.abs(r).max() / (self._scale * max(float(np.abs(w).max()), 1e-300))) if len(r) else 0.0

    def _factorise(self, D: np.ndarray) -> None:
        from .solvers import make_factorization
        data = np.bincount(self._slot, weights=self._value * D[self._edge_of], minlength=len(self._indices))
        # a flexible framework (fewer edges than 2 n_free, e.g. hexagons) makes A D A^T singular: the tiny
        # diagonal shift keeps the factorisation defined, and the defect check below decides
        data[self._diag] += 1e-13 * float(data[self._diag].max())
        t0 = time.perf_counter()
        if self._factor is None:
            rows = len(self._indptr) - 1
            pattern = sp.csr_matrix((np.ones(len(data)), self._indices, self._indptr), shape=(rows, rows))
            self._factor = make_factorization(pattern, self.backend)
            t1 = time.perf_counter()
            self.timings["analysis"] += t1 - t0
            t0 = t1
        self._factor.factor(data)
        self.timings["factorisation"] += time.perf_counter() - t0

    def _solve(self, b: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        y = np.asarray(self._factor.solve(b), dtype=np.float64).reshape(-1)
        self.timings["solve"] += time.perf_counter() - t0
        return y

    def positive_weights(self, w_start: np.ndarray, max_steps: int = MAX_STEPS, rhs: np.ndarray | None = None,
                         precision_tol: float = PRECISION_TOL, allow_vanishing: bool = False,
                         until_settled: bool = False) -> dict:
        """Positive weights with linear precision, by affine scaling from ``w_start`` (m,) > 0.

        ``rhs`` (rows of A,), optional: solve ``A w = rhs`` instead (forces of other edges, held fixed, that
        these weights must balance); the answer is then not rescaled, so the start should be of the right scale.
        ``precision_tol``: the relative defect (:meth:`defect`) at which the equations count as solved.
        ``allow_vanishing``: weights that the steps drive below ``VANISHING_SHARE`` of the largest are set to 0
        and leave the iteration (edges every solution near the start must lose: affine scaling approaches such a
        face of the cone by a factor of about 10 per step); the answer then has zeros, counted in ``vanished``.
        ``until_settled``: do not stop at the first iterate within ``precision_tol`` but where a step changes
        the weights by less than ``SETTLED_STEP`` of the largest (or after ``max_steps``): the answer is then
        the iteration's limit, not the iterate that crossed a threshold (two nearby inputs cross it at
        different steps).

        Returns a dict: ``weights`` (m,) scaled to a largest weight of 1 (with ``rhs``: as found), or None where
        none was found;
        ``status`` (``"solved"`` or why not), ``steps`` (factorisations), ``defect`` (:meth:`defect` of the
        answer or of the last iterate), ``min_weight_share`` (smallest / largest weight), ``time_s``.
        """
        t0 = time.perf_counter()
        w = np.asarray(w_start, dtype=np.float64).copy()
        out = {"weights": None, "status": "", "steps": 0, "defect": float("nan"), "min_weight_share": 0.0,
               "step_lengths": []}
        if self.m == 0 or not (np.isfinite(w).all() and w.min() > 0):
            out.update(status="not used: no active edges or non-positive start", time_s=0.0)
            return out
        homogeneous = rhs is None
        b = np.zeros(self.A.shape[0]) if homogeneous else np.asarray(rhs, dtype=np.float64)

        def rescale(v):
            return v / v.max() if homogeneous else v

        w = rescale(w)
        frozen = np.zeros(self.m, dtype=bool)

        def settled(w_before) -> bool:
            """Freeze the weights that vanish (``allow_vanishing``, in place); True where the iteration has
            settled (``until_settled``: a small step that froze nothing)."""
            newly = False
            if allow_vanishing:
                low = w < VANISHING_SHARE * w.max()
                newly = bool(np.any(low & ~frozen))
                frozen[:] |= low
                w[frozen] = 0.0
            return until_settled and not newly and np.abs(w - w_before).max() <= SETTLED_STEP * w.max()
        try:
            for _ in range(max_steps):
                if self.defect(w, b) <= (ROUNDING_DEFECT if until_settled else precision_tol):
                    break
                w_before = w
                D = w * w
                self._factorise(D)
                out["steps"] += 1
                delta = -D * (self.At @ self._solve(self.A @ w - b))
                # one step of iterative refinement with the same factor: the full step's defect to rounding
                full = w + delta
                full = full - D * (self.At @ self._solve(self.A @ full - b))
                if not (np.isfinite(full).all() and self.defect(full, b) <= SINGULAR_DEFECT):
                    out["status"] = ("not used: the equations A w = 0 are singular here (fewer independent edges "
                                     "than 2 per free vertex, e.g. hexagons): no projection onto them")
                    break
                if full[~frozen].min() > MIN_WEIGHT_SHARE * full.max() > 0:
                    w = rescale(np.where(frozen, 0.0, full))
                    out["step_lengths"].append(1.0)
                    if settled(w_before):
                        break
                    continue
                delta = np.where(frozen, 0.0, full - w)
                shrink = delta < 0
                alpha = FRACTION_TO_BOUNDARY * float(np.min(-w[shrink] / delta[shrink])) if shrink.any() else 1.0
                if not (np.isfinite(alpha) and alpha >= MIN_STEP):
                    out["status"] = (f"not used: no positive weights with linear precision near the start (step "
                                     f"{alpha:.2g} of the way; some edges must vanish, Section 3.3)")
                    break
                out["step_lengths"].append(min(alpha, 1.0))
                w = rescale(w + min(alpha, 1.0) * delta)
                if settled(w_before):
                    break
        except NumericalBreakdown as exc:
            out["status"] = f"not used: the factorisation of A D A^T failed ({exc})"
        out["defect"] = self.defect(w, b)
        out["min_weight_share"] = float(w[~frozen].min() / w.max())
        out["vanished"] = int(frozen.sum())
        if not out["status"]:
            if out["defect"] <= precision_tol and w[~frozen].min() > MIN_WEIGHT_SHARE * w.max():
                out.update(status="solved", weights=w)
            else:
                out["status"] = (f"not used: linear precision not reached in {out['steps']} steps (defect "
                                 f"{out['defect']:.2g})")
        out["time_s"] = time.perf_counter() - t0
        return out


class ReducedEquilibrium(LinearPrecision):
    """The horizontal equilibrium of a plan with the degenerate directions of nearly collinear vertices dropped.

    At a free vertex whose edges are all (nearly) collinear - a vertex on a straight chain, the usual end of
    edges vanishing in a form diagram's plan - the equation across the chain has coefficients of the size of
    the chain's kink, which at a converged plan is rounding or the stopping tolerance: that equation says
    nothing a solver can use, and keeping it makes ``A D A^T`` nearly singular. Each free vertex's two rows are
    written in the frame of its edge directions' principal axes (``M_i = sum_e u_e u_e^T`` over the vertex's
    edges, ``u_e`` unit): both rows are kept where ``lambda_min(M_i) / lambda_max(M_i) >= collinear``, only the
    one along the chain otherwise, none at a vertex without edges. Then :meth:`positive_weights` as for
    :class:`LinearPrecision` (same affine scaling), on the kept rows.

    Parameters
    ----------
    plane_vectors : (m, 2) in-plane edge vectors ``x_j - x_i`` (m); ends_free : (m, 2) local free index or -1;
    n_free : free vertices; collinear : the eigenvalue ratio below which a vertex counts as on a straight chain.
    """

    def __init__(self, plane_vectors: np.ndarray, ends_free: np.ndarray, n_free: int, collinear: float,
                 backend: str = "auto"):
        d = np.asarray(plane_vectors, dtype=np.float64)
        ends = np.asarray(ends_free, dtype=np.int64)
        m, nf = len(d), int(n_free)
        self.m, self.n_free, self.backend = m, nf, backend
        # principal axes of each free vertex's edge directions (2 x 2 symmetric, closed form)
        u = d / np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
        M = np.zeros((nf, 3))                                  # (xx, xy, yy)
        for end in (0, 1):
            k = np.flatnonzero(ends[:, end] >= 0)
            for c, (a, b) in enumerate(((0, 0), (0, 1), (1, 1))):
                M[:, c] += np.bincount(ends[k, end], weights=u[k, a] * u[k, b], minlength=nf)
        half_gap = np.hypot(0.5 * (M[:, 0] - M[:, 2]), M[:, 1])
        mean = 0.5 * (M[:, 0] + M[:, 2])
        lam_max, lam_min = mean + half_gap, mean - half_gap
        angle = 0.5 * np.arctan2(2.0 * M[:, 1], M[:, 0] - M[:, 2])    # of the major axis
        cos, sin = np.cos(angle), np.sin(angle)
        keep_major = lam_max > 0
        keep_minor = keep_major & (lam_min >= collinear * lam_max)
        self.collinear_vertices = np.flatnonzero(keep_major & ~keep_minor)
        self.kept_rows = np.flatnonzero(np.column_stack([keep_major, keep_minor]).ravel())
        # T (2 nf, 2 nf) block diagonal: vertex i's rows (major, minor) = [[cos, sin], [-sin, cos]] (x, y)
        rows = np.repeat(np.arange(2 * nf), 2)
        cols = (2 * np.repeat(np.arange(nf), 2)[:, None] + np.array([0, 1])).ravel()
        vals = np.column_stack([cos, sin, -sin, cos]).ravel()
        self._frames = sp.csr_matrix((vals, (rows, cols)), shape=(2 * nf, 2 * nf))
        self.A = (self._frames @ _equilibrium_matrix(d, ends, nf))[self.kept_rows].tocsr()
        self.At = self.A.T
        self._scale = float(np.abs(d).max()) if m else 1.0
        self._build_general_pattern()
        self._factor = None
        self.timings = {"factorisation": 0.0, "solve": 0.0, "analysis": 0.0}

    def rotate(self, vectors: np.ndarray) -> np.ndarray:
        """(n_free, 2) vectors in the plane's axes -> the kept rows' components (len(kept_rows),)."""
        return (self._frames @ np.asarray(vectors, dtype=np.float64).ravel())[self.kept_rows]

    def _build_general_pattern(self) -> None:
        """The slots of ``A D A^T = sum_e D_e a_e a_e^T`` (upper triangle, every diagonal entry present) for any A."""
        r = self.A.shape[0]
        At = sp.csc_matrix(self.A)
        col_of = np.repeat(np.arange(self.m), np.diff(At.indptr))
        row, val = At.indices.astype(np.int64), At.data
        # all pairs of nonzeros within a column (at most 4 per column here: two vertices, two rows each)
        start = np.repeat(At.indptr[:-1], np.diff(At.indptr))
        count = np.repeat(np.diff(At.indptr), np.diff(At.indptr))
        pos = np.arange(len(row)) - start
        p_idx, q_idx = [], []
        for offset in range(int(count.max()) if len(count) else 0):
            ok = pos + offset < count
            p_idx.append(np.flatnonzero(ok))
            q_idx.append(np.flatnonzero(ok) + offset)
        p = np.concatenate(p_idx) if p_idx else np.zeros(0, dtype=np.int64)
        q = np.concatenate(q_idx) if q_idx else np.zeros(0, dtype=np.int64)
        lo, hi = np.minimum(row[p], row[q]), np.maximum(row[p], row[q])
        keys = np.concatenate([np.arange(r, dtype=np.int64) * (r + 1), lo * r + hi])
        uniq, inverse = np.unique(keys, return_inverse=True)
        self._indices = (uniq % r).astype(np.int64)
        self._indptr = np.concatenate([[0], np.cumsum(np.bincount(uniq // r, minlength=r))]).astype(np.int64)
        self._diag = inverse[:r]
        self._slot = inverse[r:]
        self._edge_of = col_of[p]
        self._value = val[p] * val[q]
