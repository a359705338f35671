"""The reduced weighted-Laplacian system of eq. 4 / eq. 12, assembled from a fixed sparsity pattern.

For weights ``w`` (one per edge, ``> 0``) and fixed vertices held at their positions, the free positions solve

    K_ff(w) x_f = W_fs(w) x_s - g_f,        K = D - W  (positive definite on the free block)

which is ``sum_j w_ij (x_j - x_i) = g_i`` at every free vertex (eq. 1 / 4 / 12). The pattern of ``K_ff`` never
changes, so its assembly is one sparse mat-vec (``data = S @ w``) and the symbolic factorisation is done once.
This module knows nothing of loads or files: it takes weights and returns positions.
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from .errors import NumericalBreakdown, SupportError
from .solvers import Factorization, make_factorization

__all__ = ["LaplacianSystem"]


class LaplacianSystem:
    """Stateful solver for eq. 4: factorises once per weight vector, solves many right-hand sides.

    Parameters
    ----------
    n_vertices : int
    edges : (m, 2) int64 canonical edges.
    fixed : (n,) bool, vertices held in place (supports / boundary).
    inert : (n,) bool, optional, vertices in no edge (kept where they are, never free).
    backend : str, factorisation backend (see :mod:`formfind.solvers`).

    Attributes
    ----------
    free_index : (n_free,) int64 vertex index of each free unknown.
    active : (m,) bool, edges with at least one free end (both ends fixed: inactive, no force).
    timings : dict, accumulated seconds in ``assembly``, ``factorisation`` and ``solve``.
    """

    def __init__(self, n_vertices: int, edges: np.ndarray, fixed: np.ndarray, inert: np.ndarray | None = None,
                 backend: str = "auto"):
        n = int(n_vertices)
        edges = np.asarray(edges, dtype=np.int64)
        fixed = np.asarray(fixed, dtype=bool).copy()
        if inert is not None:
            fixed = fixed | np.asarray(inert, dtype=bool)
        self.n = n
        self.edges = edges
        self.fixed = fixed
        self.free = ~fixed
        self.free_index = np.flatnonzero(self.free)
        nf = len(self.free_index)
        if nf == 0:
            raise SupportError("every vertex is fixed or supported: nothing to solve for; free some vertices")
        self.n_free = nf
        pos = -np.ones(n, dtype=np.int64)
        pos[self.free_index] = np.arange(nf)
        self.position = pos
        i, j = edges[:, 0], edges[:, 1]
        fi, fj = self.free[i], self.free[j]
        self.active = fi | fj
        m = len(edges)
        ff = np.flatnonzero(fi & fj)
        # pattern: diagonal + free-free off-diagonal (upper)
        rows = np.concatenate([np.arange(nf), np.minimum(pos[i[ff]], pos[j[ff]])])
        cols = np.concatenate([np.arange(nf), np.maximum(pos[i[ff]], pos[j[ff]])])
        pattern = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(nf, nf))
        pattern.sum_duplicates()
        pattern.sort_indices()
        self.pattern = pattern
        # scatter matrix S: data = S @ w
        nnz = pattern.nnz
        diag_slot = self._slot(pattern, np.arange(nf), np.arange(nf))
        self._diag_slot = diag_slot
        off_slot = self._slot(pattern, rows[nf:], cols[nf:])
        s_rows, s_cols, s_vals = [], [], []
        for end, is_free in ((i, fi), (j, fj)):
            e = np.flatnonzero(is_free & self.active)
            s_rows.append(diag_slot[pos[end[e]]])
            s_cols.append(e)
            s_vals.append(np.ones(len(e)))
        s_rows.append(off_slot)
        s_cols.append(ff)
        s_vals.append(-np.ones(len(ff)))
        self.scatter = sp.csr_matrix((np.concatenate(s_vals), (np.concatenate(s_rows), np.concatenate(s_cols))),
                                     shape=(nnz, m))
        # coupling to fixed vertices: rhs_f += sum_{e: one end fixed} w_e x_fixedend
        ef = np.flatnonzero(fi ^ fj)
        free_end = np.where(fi[ef], i[ef], j[ef])
        fixed_end = np.where(fi[ef], j[ef], i[ef])
        self._coupling_edges = ef
        self._coupling_fixed_end = fixed_end
        self.coupling = sp.csr_matrix((np.ones(len(ef)), (pos[free_end], np.arange(len(ef)))), shape=(nf, len(ef)))
        # full symmetric pattern for K_ff @ x in one product: full.data = upper.data[self._full_from_upper]
        up = pattern.tocoo()
        strict = up.row != up.col
        f_rows = np.concatenate([up.row, up.col[strict]])
        f_cols = np.concatenate([up.col, up.row[strict]])
        upper_pos = np.concatenate([np.arange(nnz), np.flatnonzero(strict)])
        order = np.lexsort((f_cols, f_rows))
        self._full_indices = f_cols[order].astype(np.int32)
        self._full_indptr = np.concatenate([[0], np.cumsum(np.bincount(f_rows, minlength=nf))]).astype(np.int32)
        self._full_from_upper = upper_pos[order]
        self.backend = backend
        self._fact: Factorization | None = None
        self._weights = None
        self._data = None
        self.timings = {"assembly": 0.0, "factorisation": 0.0, "solve": 0.0}
        self.n_factorisations = 0
        t0 = time.perf_counter()
        self._fact = make_factorization(pattern, backend)
        self.timings["analysis"] = time.perf_counter() - t0
        self.backend_name = self._fact.name

    @staticmethod
    def _slot(pattern: sp.csr_matrix, r: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Position in ``pattern.data`` of entries (r, c) (they must exist)."""
        indptr, indices = pattern.indptr, pattern.indices
        # entries within a row are sorted: search per entry with a global key
        key = r.astype(np.int64) * pattern.shape[1] + c
        row_of = np.repeat(np.arange(pattern.shape[0], dtype=np.int64), np.diff(indptr))
        all_keys = row_of * pattern.shape[1] + indices
        return np.searchsorted(all_keys, key)

    # ------------------------------------------------------------------ factor / solve
    def factor(self, w: np.ndarray) -> None:
        """Assemble ``K_ff(w)`` (one mat-vec) and factorise it numerically (symbolic analysis reused)."""
        w = np.asarray(w, dtype=np.float64)
        t0 = time.perf_counter()
        data = self.scatter @ w
        t1 = time.perf_counter()
        if not np.isfinite(data).all():
            raise NumericalBreakdown("non-finite weights in the Laplacian")
        try:
            self._fact.factor(data)
        except NumericalBreakdown:
            raise
        except Exception as exc:  # backends raise their own types (qdldl RuntimeError, cholespy ValueError)
            raise NumericalBreakdown(f"{self.backend_name} factorisation failed: {exc} (a free vertex whose "
                                     f"weights are all zero makes the system singular)") from None
        t2 = time.perf_counter()
        self.timings["assembly"] += t1 - t0
        self.timings["factorisation"] += t2 - t1
        self.n_factorisations += 1
        self._weights = w
        self._data = data
        self._full = sp.csr_matrix((data[self._full_from_upper], self._full_indices, self._full_indptr),
                                   shape=(self.n_free, self.n_free))

    def matrix(self) -> sp.csr_matrix:
        """The full symmetric ``K_ff`` of the last :meth:`factor` call."""
        return self._full.copy()

    def matvec(self, x: np.ndarray, absolute: bool = False) -> np.ndarray:
        """``K_ff @ x`` (``|K_ff| @ x`` with ``absolute``) for the last :meth:`factor` call, one sparse product."""
        if absolute:
            return abs(self._full) @ x
        return self._full @ x

    def rhs(self, fixed_positions: np.ndarray, target: np.ndarray | None = None) -> np.ndarray:
        """Right-hand side ``W_fs x_s - g_f`` for the last weights.

        fixed_positions : (n, d) positions (only fixed rows are read); target : (n, d) ``g`` or None (zero).
        """
        x = np.asarray(fixed_positions, dtype=np.float64)
        we = self._weights[self._coupling_edges]
        b = self.coupling @ (we[:, None] * x[self._coupling_fixed_end])
        if target is not None:
            b = b - np.asarray(target, dtype=np.float64)[self.free_index]
        return b

    def solve_free(self, b: np.ndarray, refine: bool = True, return_residual: bool = False):
        """Solve ``K_ff X = b`` for (n_free, k) ``b`` with one step of iterative refinement when it helps.

        With ``return_residual`` also returns ``R = b - K_ff X`` (n_free, k) of the returned ``X``: at a free
        vertex that is ``sum_j w_ij (x_j - x_i) - g_i``, the equilibrium defect of eq. 4 / eq. 12, which callers
        use for the CONTRACT residual without another pass over the edges.
        """
        t0 = time.perf_counter()
        b = np.asarray(b, dtype=np.float64)
        try:
            x = self._fact.solve(b)
        except Exception as exc:
            raise NumericalBreakdown(f"{self.backend_name} solve failed: {exc}") from None
        r = None
        if refine or return_residual:
            r = b - self.matvec(x)
        if refine:
            # one step of iterative refinement when the direct solve is short of 1e-14 relative; the scale
            # bound uses |K| |x| <= 2 max(diag) max|x| (a Laplacian's absolute row sum is twice its diagonal)
            scale = max(float(np.abs(b).max()) if b.size else 0.0,
                        2.0 * float(self._data[self._diag_slot].max()) * (float(np.abs(x).max()) if x.size else 0.0))
            if scale > 0 and np.abs(r).max() > 1e-14 * scale:
                x = x + self._fact.solve(r)
                if return_residual:
                    r = b - self.matvec(x)
        self.timings["solve"] += time.perf_counter() - t0
        if not np.isfinite(x).all():
            raise NumericalBreakdown("the linear solve produced non-finite positions (singular system?)")
        return (x, r) if return_residual else x

    def solve(self, positions: np.ndarray, target: np.ndarray | None = None, refine: bool = True) -> np.ndarray:
        """Full positions ``(n, d)``: fixed rows copied from ``positions``, free rows solved (eq. 4)."""
        x = np.array(positions, dtype=np.float64, copy=True)
        x[self.free_index] = self.solve_free(self.rhs(positions, target), refine=refine)
        return x
