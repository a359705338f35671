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
MIN_WEIGHT_SHARE = 1e-12      # the answer's smallest weight relative to its largest (CONTRACT.md's vanishing
                              # threshold): below it an edge is vanishing, not a positive weight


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
        # A (2 n_free, m): the free end i of edge (i, j) gets +d, the free end j gets -d
        rows, cols, vals = [], [], []
        for end, sign in ((0, 1.0), (1, -1.0)):
            k = np.flatnonzero(ends[:, end] >= 0)
            for a in range(2):
                rows.append(2 * ends[k, end] + a)
                cols.append(k)
                vals.append(sign * d[k, a])
        self.A = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                               shape=(2 * self.n_free, m))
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
        return cls(d, local[edges], len(free_index), backend)

    def defect(self, w: np.ndarray) -> float:
        """``max |A w|`` relative to ``max |A| max |w|`` (0: the mesh is in equilibrium under ``w``)."""
        w = np.asarray(w, dtype=np.float64)
        return float(np.abs(self.A @ w).max() / (self._scale * max(float(np.abs(w).max()), 1e-300)))

    def _factorise(self, D: np.ndarray) -> None:
        from .solvers import make_factorization
        data = np.bincount(self._slot, weights=self._value * D[self._edge_of], minlength=len(self._indices))
        # a flexible framework (fewer edges than 2 n_free, e.g. hexagons) makes A D A^T singular: the tiny
        # diagonal shift keeps the factorisation defined, and the defect check below decides
        data[self._diag] += 1e-13 * float(data[self._diag].max())
        t0 = time.perf_counter()
        if self._factor is None:
            pattern = sp.csr_matrix((np.ones(len(data)), self._indices, self._indptr), shape=(2 * self.n_free,) * 2)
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

    def positive_weights(self, w_start: np.ndarray, max_steps: int = MAX_STEPS) -> dict:
        """Positive weights with linear precision, by affine scaling from ``w_start`` (m,) > 0.

        Returns a dict: ``weights`` (m,) scaled to a largest weight of 1, or None where none was found;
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
        w /= w.max()
        try:
            for _ in range(max_steps):
                if self.defect(w) <= PRECISION_TOL:
                    break
                D = w * w
                self._factorise(D)
                out["steps"] += 1
                delta = -D * (self.At @ self._solve(self.A @ w))
                # one step of iterative refinement with the same factor: the full step's defect to rounding
                full = w + delta
                full = full - D * (self.At @ self._solve(self.A @ full))
                if not (np.isfinite(full).all() and self.defect(full) <= SINGULAR_DEFECT):
                    out["status"] = ("not used: the equations A w = 0 are singular here (fewer independent edges "
                                     "than 2 per free vertex, e.g. hexagons): no projection onto them")
                    break
                if full.min() > MIN_WEIGHT_SHARE * full.max() > 0:
                    w = full / full.max()
                    out["step_lengths"].append(1.0)
                    continue
                delta = full - w
                shrink = delta < 0
                alpha = FRACTION_TO_BOUNDARY * float(np.min(-w[shrink] / delta[shrink])) if shrink.any() else 1.0
                if not (np.isfinite(alpha) and alpha >= MIN_STEP):
                    out["status"] = (f"not used: no positive weights with linear precision near the start (step "
                                     f"{alpha:.2g} of the way; some edges must vanish, Section 3.3)")
                    break
                out["step_lengths"].append(min(alpha, 1.0))
                w = w + min(alpha, 1.0) * delta
                w /= w.max()
        except NumericalBreakdown as exc:
            out["status"] = f"not used: the factorisation of A D A^T failed ({exc})"
        out["defect"] = self.defect(w)
        out["min_weight_share"] = float(w.min() / w.max())
        if not out["status"]:
            if out["defect"] <= PRECISION_TOL and w.min() > MIN_WEIGHT_SHARE:
                out.update(status="solved", weights=w)
            else:
                out["status"] = (f"not used: linear precision not reached in {out['steps']} steps (defect "
                                 f"{out['defect']:.2g})")
        out["time_s"] = time.perf_counter() - t0
        return out
