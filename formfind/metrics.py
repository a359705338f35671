"""The one implementation of residuals, deviations, forces and reactions (CONTRACT.md).

Every method (multiplicative update, IPOPT baseline, compas_tna) and the comparison harness call these, so a
comparison never compares two definitions.

Sign convention (eq. 1 / eq. 4 / eq. 12): at a free vertex ``i``
``sum_j w_ij (x_j - x_i) = g_i``, where ``g_i`` is the target (planar: 0; spatial: the mean-curvature normal;
thrust: ``(0, 0, -F_i)`` with ``F_i >= 0`` the downward load in kN). ``w_ij > 0`` is compression for thrust
networks (the strut pushes its ends apart), a pulling spring for planar perfect Laplacians.
"""
from __future__ import annotations

import numpy as np

__all__ = [
    "edge_vectors",
    "laplacian_apply",
    "equilibrium_defect",
    "residual_max_rel",
    "ResidualEvaluator",
    "deviations",
    "axial_forces",
    "reactions",
    "vanishing_edge_mask",
    "face_nonplanarity",
    "active_edge_mask",
    "RESIDUAL_TARGET",
]

VANISHING_RELATIVE = 1e-12
RESIDUAL_TARGET = 1e-9
"""CONTRACT.md target for ``residual_max_rel`` of every returned state."""


def edge_vectors(x: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(m, 3) vectors ``x_j - x_i`` for canonical edges ``(i, j)``."""
    return x[edges[:, 1]] - x[edges[:, 0]]


def active_edge_mask(edges: np.ndarray, fixed: np.ndarray) -> np.ndarray:
    """(m,) bool: edges with at least one free end (edges with both ends fixed are inactive)."""
    fixed = np.asarray(fixed, dtype=bool)
    return ~(fixed[edges[:, 0]] & fixed[edges[:, 1]])


def laplacian_apply(x: np.ndarray, w: np.ndarray, edges: np.ndarray, absolute: bool = False) -> np.ndarray:
    """(n, d) ``sum_j w_ij (x_j - x_i)`` per vertex (eq. 1); with ``absolute`` the sum of norms ``|w_ij (x_j - x_i)|``.

    Parameters
    ----------
    x : (n, d) positions; w : (m,) weights; edges : (m, 2) canonical edges.
    """
    n = x.shape[0]
    ev = edge_vectors(x, edges) * w[:, None]
    if absolute:
        nrm = np.linalg.norm(ev, axis=1)
        return (np.bincount(edges[:, 0], weights=nrm, minlength=n)
                + np.bincount(edges[:, 1], weights=nrm, minlength=n))
    out = np.zeros((n, x.shape[1]))
    for k in range(x.shape[1]):
        out[:, k] = (np.bincount(edges[:, 0], weights=ev[:, k], minlength=n)
                     - np.bincount(edges[:, 1], weights=ev[:, k], minlength=n))
    return out


def equilibrium_defect(x, w, edges, target) -> np.ndarray:
    """(n, d) ``r_i = sum_j w_ij (x_j - x_i) - g_i`` (zero at an exact equilibrium)."""
    return laplacian_apply(x, w, edges) - target


class ResidualEvaluator:
    """CONTRACT.md residual for a fixed network (edges, free set), evaluated many times.

    Precomputes the signed vertex-edge incidence ``D`` (n, m) so that ``sum_j w_ij (x_j - x_i) = D @ (w e)``
    and ``sum_j |w_ij (x_j - x_i)| = |D| @ |w e|`` are two sparse products (no per-call index work).
    :func:`residual_max_rel` is this class applied once: one implementation for every method.
    """

    def __init__(self, edges: np.ndarray, n_vertices: int, free: np.ndarray):
        import scipy.sparse as sp
        edges = np.asarray(edges, dtype=np.int64)
        m = len(edges)
        self.edges = edges
        self.free = np.flatnonzero(np.asarray(free, dtype=bool))
        rows = np.concatenate([edges[:, 0], edges[:, 1]])
        cols = np.concatenate([np.arange(m), np.arange(m)])
        vals = np.concatenate([np.ones(m), -np.ones(m)])
        D = sp.csr_matrix((vals, (rows, cols)), shape=(int(n_vertices), m))
        self._D = D[self.free]
        self._absD = abs(self._D)

    def __call__(self, x: np.ndarray, w: np.ndarray, target: np.ndarray) -> float:
        if self.free.size == 0:
            return 0.0
        x = np.asarray(x, dtype=np.float64)
        w = np.asarray(w, dtype=np.float64)
        if not (np.isfinite(x).all() and np.isfinite(w).all()):
            return float("inf")
        e = x[self.edges[:, 1]] - x[self.edges[:, 0]]
        return self.from_edge_vectors(e, np.sqrt(np.einsum("ij,ij->i", e, e)), w, target)

    def from_edge_vectors(self, e: np.ndarray, length: np.ndarray, w: np.ndarray, target: np.ndarray) -> float:
        """The same residual from precomputed edge vectors ``e = x_j - x_i`` (m, 3) and their lengths (m,)
        (a solver that already has them for eq. 8 saves a gather and a norm per iteration)."""
        if self.free.size == 0:
            return 0.0
        if not (np.isfinite(e).all() and np.isfinite(w).all()):
            return float("inf")
        lap = self._D @ (e * w[:, None])
        tf = np.asarray(target, dtype=np.float64)[self.free]
        d = lap - tf
        r = np.sqrt(np.einsum("ij,ij->i", d, d))
        scale = np.maximum(np.sqrt(np.einsum("ij,ij->i", tf, tf)), self._absD @ (np.abs(w) * length))
        return _relative_max(r, scale)

    def from_defect(self, defect: np.ndarray, w: np.ndarray, length: np.ndarray, target_norm: np.ndarray) -> float:
        """The same residual from the defect ``r_i = sum_j w_ij (x_j - x_i) - g_i`` (n_free, 3) at the free
        vertices (in this evaluator's free order) as a linear solve returns it (``b - K x``), the edge lengths (m,)
        and ``|g_i|`` (n_free,): only the scale ``sum_j |w_ij| |e_ij|`` is summed over the edges."""
        if self.free.size == 0:
            return 0.0
        if not (np.isfinite(defect).all() and np.isfinite(w).all()):
            return float("inf")
        r = np.sqrt(np.einsum("ij,ij->i", defect, defect))
        scale = np.maximum(np.abs(target_norm), self._absD @ (np.abs(w) * length))
        return _relative_max(r, scale)


def edge_incidence(edges: np.ndarray, n_vertices: int):
    """(m, n) signed incidence ``B`` (CSR) with ``B @ x = x[edges[:, 1]] - x[edges[:, 0]]``: one sparse product
    instead of two fancy-index gathers (several times faster on (n, 3) float arrays)."""
    import scipy.sparse as sp
    edges = np.asarray(edges, dtype=np.int64)
    m = len(edges)
    rows = np.repeat(np.arange(m), 2)
    cols = edges[:, ::-1].ravel()
    vals = np.tile([1.0, -1.0], m)
    return sp.csr_matrix((vals, (rows, cols)), shape=(m, int(n_vertices)))


def _relative_max(defect_norm: np.ndarray, scale: np.ndarray) -> float:
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(scale > 0, defect_norm / np.where(scale > 0, scale, 1.0),
                       np.where(defect_norm > 0, np.inf, 0.0))
    return float(rel.max()) if rel.size else 0.0


def residual_max_rel(x: np.ndarray, w: np.ndarray, edges: np.ndarray, free: np.ndarray,
                     target: np.ndarray) -> float:
    """CONTRACT.md residual: ``max_i |r_i| / max(|g_i|, sum_j |w_ij (x_j - x_i)|)`` over free vertices.

    Parameters
    ----------
    x : (n, 3) positions (m); w : (m,) force densities (kN/m) or weights; edges : (m, 2);
    free : (n,) bool mask of free vertices (unreferenced vertices are never free);
    target : (n, 3) right-hand side ``g`` (for thrust networks ``(0, 0, -F_i)``).

    Returns
    -------
    float
        The worst relative equilibrium defect (0 for an exact state; target ``<= 1e-9``). ``inf`` when a
        free vertex has a defect but nothing to compare it with or the input is not finite; never NaN.
    """
    free = np.asarray(free, dtype=bool)
    if not free.any():
        return 0.0
    return ResidualEvaluator(edges, len(free), free)(x, w, target)


def deviations(x: np.ndarray, x_input: np.ndarray, diagonal: float | None = None) -> dict:
    """Distances between result and input relative to the input's bounding-box diagonal (CONTRACT.md).

    Returns ``deviation_max``, ``deviation_rms``, ``height_deviation_max`` (z alone) and
    ``plan_deviation_max`` (x, y alone).
    """
    x = np.asarray(x, dtype=np.float64)
    x0 = np.asarray(x_input, dtype=np.float64)
    if diagonal is None:
        diagonal = float(np.linalg.norm(x0.max(axis=0) - x0.min(axis=0))) if len(x0) else 1.0
    diagonal = diagonal if diagonal > 0 else 1.0
    d = x - x0
    dist = np.linalg.norm(d, axis=1)
    return {
        "deviation_max": float(dist.max() / diagonal) if len(dist) else 0.0,
        "deviation_rms": float(np.sqrt(np.mean(dist ** 2)) / diagonal) if len(dist) else 0.0,
        "height_deviation_max": float(np.abs(d[:, 2]).max() / diagonal) if len(dist) else 0.0,
        "plan_deviation_max": float(np.linalg.norm(d[:, :2], axis=1).max() / diagonal) if len(dist) else 0.0,
    }


def axial_forces(x: np.ndarray, w: np.ndarray, edges: np.ndarray) -> dict:
    """Per-edge forces: ``force = w |e|`` (axial, compression positive, kN) and ``horizontal_force = w |e_xy|``."""
    ev = edge_vectors(x, edges)
    return {
        "force_density": np.asarray(w, dtype=np.float64),
        "force": w * np.linalg.norm(ev, axis=1),
        "horizontal_force": w * np.linalg.norm(ev[:, :2], axis=1),
    }


def reactions(x: np.ndarray, w: np.ndarray, edges: np.ndarray, supports: np.ndarray,
              loads: np.ndarray) -> np.ndarray:
    """(s, 3) force each support exerts on the network (kN), in the order of ``supports`` (indices).

    ``R_s = sum_j w_sj (x_j - x_s) + (0, 0, F_s)``: the struts push on the support, and the support also
    carries its own load. Over the whole network, reactions plus load vectors ``(0, 0, -F_i)`` sum to zero.
    Pass ``w`` with zeros on inactive edges (both ends supported).
    """
    lap = laplacian_apply(x, w, edges)
    out = lap[supports].copy()
    out[:, 2] += np.asarray(loads, dtype=np.float64)[supports]
    return out


def vanishing_edge_mask(w: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
    """(m,) bool: active edges with ``w < 1e-12 max(w)`` (CONTRACT.md)."""
    w = np.asarray(w)
    act = np.ones(len(w), dtype=bool) if active is None else np.asarray(active, dtype=bool)
    if not act.any():
        return np.zeros(len(w), dtype=bool)
    wmax = float(w[act].max())
    return act & (w < VANISHING_RELATIVE * wmax)


def face_nonplanarity(x: np.ndarray, face_offsets: np.ndarray, face_indices: np.ndarray) -> np.ndarray:
    """(f,) largest distance of a face's vertices from its least-squares plane, over the face's mean edge length.

    Triangles are 0. Vectorised by face degree.
    """
    deg = np.diff(face_offsets)
    out = np.zeros(len(deg))
    for d in np.unique(deg):
        if d <= 3:
            continue
        sel = np.flatnonzero(deg == d)
        idx = face_indices[face_offsets[sel][:, None] + np.arange(d)[None, :]]
        p = x[idx]  # (k, d, 3)
        c = p.mean(axis=1, keepdims=True)
        q = p - c
        _, _, vt = np.linalg.svd(q, full_matrices=False)
        normal = vt[:, 2, :]
        dist = np.abs(np.einsum("kdj,kj->kd", q, normal)).max(axis=1)
        elen = np.linalg.norm(np.roll(p, -1, axis=1) - p, axis=2).mean(axis=1)
        out[sel] = dist / np.where(elen > 0, elen, 1.0)
    return out
