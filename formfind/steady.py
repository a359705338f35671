"""The steady state of the multiplicative update on a thrust network, as a convex program (Sections 3.3 and 6).

At a fixed point of eq. 8 with thrust scale ``c`` (:mod:`formfind.thrust`), every edge that carries force has
``|e_ij| = c |ê_ij|`` and every vanished edge ``|e_ij| <= c |ê_ij|`` (it would shrink further, Section 3.3), while
the free vertices are in equilibrium ``sum_j w_ij (x_j - x_i) = (0, 0, -F_i)`` with ``w_ij >= 0`` (eq. 12). These are
exactly the optimality (KKT) conditions of the second-order cone program

    maximise  sum_i F_i z_i   over the free vertices' positions,
    subject to  |x_j - x_i| <= c |ê_ij|  for every active edge (supports fixed),

with the force densities ``w_ij`` as the multipliers of the length constraints: Hooke's inverted hanging chain, a
net of inextensible links of lengths ``c |ê|`` whose loads stand as high as the links let them. The program is
convex, so every fixed point of the update at that ``c`` is an optimum of it, and the vanished edges of the steady
state are its slack links. An interior-point solve (Clarabel) therefore reaches the steady state in 10-20 steps
where the update needs thousands on a near-mechanism (a triangulated dome: edges vanish one group after another,
each decaying at a rate of 1e-4 per iteration).

:class:`SteadyStateProgram` builds the program once per network and solves it for any ``c``; the thrust scale of the
steady state itself (the height fit or the rise of :mod:`formfind.thrust`) is found around it by a secant
iteration there. The solution is accurate to the interior-point tolerance (about 1e-8), not to machine
precision, so it is only a starting point: the update takes over from its force densities and returns an exact
pair, as at every iterate.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["SteadyState", "SteadyStateProgram", "steady_state_available"]

SOLVED = ("Solved", "AlmostSolved")
QDLDL_MAX_CONES = 20000
INTERIOR_POINT_TOL = 1e-10   # gap and feasibility; the multipliers (force densities) come out to ~1e-6


def steady_state_available() -> bool:
    """True when the interior-point solver (the ``clarabel`` package) can be imported."""
    try:
        import clarabel  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass
class SteadyState:
    """One solve of the steady-state program at thrust scale ``c``.

    Attributes
    ----------
    x : (n, 3) m, positions (supported and inert vertices at their input positions).
    w : (m_active,) kN/m, force densities (the multipliers of the length constraints), >= 0.
    slack : (m_active,) bool, links shorter than ``c |ê|`` (vanishing edges of the steady state).
    status : the interior-point solver's status.
    iterations : interior-point iterations.
    time_s : seconds in the solver.
    """

    x: np.ndarray
    w: np.ndarray
    slack: np.ndarray
    status: str
    iterations: int
    time_s: float


class SteadyStateProgram:
    """The steady-state cone program of a thrust network, built once, solved for any thrust scale ``c``.

    Parameters
    ----------
    x_hat : (n, 3) m, input positions (held vertices stay there).
    edges : (m_active, 2) int64, the edges with at least one free end.
    free_index : (n_free,) int64, the free vertices.
    length_hat : (m_active,) m, input edge lengths ``|ê|``.

    Variables are the free vertices' coordinates in units of the input's bounding-box diagonal, and the objective
    is scaled by the largest load, so the solver sees numbers of order one whatever the units.
    """

    def __init__(self, x_hat: np.ndarray, edges: np.ndarray, free_index: np.ndarray, length_hat: np.ndarray):
        x_hat = np.asarray(x_hat, dtype=np.float64)
        edges = np.asarray(edges, dtype=np.int64)
        n = len(x_hat)
        m = len(edges)
        nf = len(free_index)
        self.x_hat, self.edges, self.free_index = x_hat, edges, np.asarray(free_index, dtype=np.int64)
        self.length_hat = np.asarray(length_hat, dtype=np.float64)
        span = float(np.linalg.norm(np.ptp(x_hat, axis=0))) if n else 1.0
        self.unit = span if span > 0 else 1.0
        position = -np.ones(n, dtype=np.int64)
        position[self.free_index] = np.arange(nf)
        # cone k: s_k = b_k - A_k X = (c |ê_k|, x_j - x_i) / unit in the second-order cone of dimension 4
        rows, cols, vals = [], [], []
        constant = np.zeros((m, 3))
        for end, sign in ((1, 1.0), (0, -1.0)):
            v = edges[:, end]
            is_free = position[v] >= 0
            k = np.flatnonzero(is_free)
            for d in range(3):
                rows.append(4 * k + 1 + d)
                cols.append(3 * position[v[is_free]] + d)
                vals.append(np.full(k.size, -sign))
            constant[~is_free] += sign * x_hat[v[~is_free]] / self.unit
        self.A = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                               shape=(4 * m, 3 * nf))
        self.b = np.zeros((m, 4))
        self.b[:, 1:] = constant
        self.P = sp.csc_matrix((3 * nf, 3 * nf))

    def solve(self, c: float, loads_free: np.ndarray, time_limit: float | None = None) -> SteadyState | None:
        """The steady state at thrust scale ``c`` under the downward loads ``loads_free`` (n_free,) kN.

        Returns None when the solver reports anything but an (almost) solved program: for ``c`` too small the
        links cannot span the supports (infeasible), and a solver failure is no steady state either.
        """
        import clarabel

        loads_free = np.asarray(loads_free, dtype=np.float64)
        f_max = float(loads_free.max()) if loads_free.size else 0.0
        if not f_max > 0:
            return None
        nf = len(self.free_index)
        q = np.zeros(3 * nf)
        q[2::3] = -loads_free / f_max
        b = self.b.copy()
        b[:, 0] = c * self.length_hat / self.unit
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.max_iter = 200
        settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = INTERIOR_POINT_TOL
        # Clarabel's simplicial LDL (qdldl) beats its supernodal one (faer) on small programs, and loses from
        # about 2e4 cones up (pavilion vault, 1860 cones: 0.19 s vs 0.60 s; 3e4 cones: 13.0 s vs 7.9 s)
        settings.direct_solve_method = "qdldl" if len(self.edges) <= QDLDL_MAX_CONES else "faer"
        if time_limit is not None:
            settings.time_limit = float(max(time_limit, 1e-3))
        cones = [clarabel.SecondOrderConeT(4)] * len(self.edges)
        t0 = time.perf_counter()
        solution = clarabel.DefaultSolver(self.P, q, self.A, b.ravel(), cones, settings).solve()
        elapsed = time.perf_counter() - t0
        status = str(solution.status).split(".")[-1]
        if status not in SOLVED:
            return None
        x = self.x_hat.copy()
        x[self.free_index] = np.asarray(solution.x).reshape(nf, 3) * self.unit
        z = np.asarray(solution.z).reshape(-1, 4)
        e = x[self.edges[:, 1]] - x[self.edges[:, 0]]
        length = np.sqrt(np.einsum("ij,ij->i", e, e))
        if not (np.isfinite(x).all() and np.all(length > 0)):
            return None
        # stationarity in the scaled variables: the cone multipliers z_k = (|z_k|, ...) balance q with force densities
        # |z_k| / |e_k / unit|; back in kN and m that is w = |z_k| f_max / |e_k|
        w = np.linalg.norm(z[:, 1:], axis=1) * f_max / length
        gap = 1.0 - length / (c * self.length_hat)
        share = w / w.max() if w.size and w.max() > 0 else np.zeros_like(w)
        slack = gap > share      # complementarity: a slack link's gap exceeds its multiplier's share
        return SteadyState(x=x, w=w, slack=slack, status=status, iterations=int(solution.iterations),
                           time_s=elapsed)
