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
state are its slack links. An interior point therefore reaches the steady state in 10-20 steps where the update
needs thousands on a near-mechanism (a triangulated dome: edges vanish one group after another, each decaying at a
rate of 1e-4 per iteration).

formfind solves it with its own primal-dual interior point (:class:`_InteriorPoint`): read as a convex
quadratically constrained program (``|e|^2 <= (c |ê|)^2``) its Newton systems reduce to one SPD 3 x 3 block
Laplacian of the free vertices per iteration (3 n_free rows, factorised by :mod:`formfind.solvers` with the
symbolic analysis done once), where a general cone solver's KKT system has 3 n_free + 4 m rows; at 1e4 vertices
that is 1-2 s a program against Clarabel's 15-18 s. Clarabel (optional, ``solver="clarabel"``) stays as an
independent reference the tests compare with.

:class:`SteadyStateProgram` builds the program once per network and solves it for any ``c``; the thrust scale of the
steady state itself (the height fit or the rise of :mod:`formfind.thrust`) is found around it by a root search
there. The interior point is accurate to about 1e-10 in the positions and 1e-6 in the multipliers;
:meth:`SteadyStateProgram.refine` makes it exact (Newton's method on the active set, to 1e-13), and continues it to
a nearby scale without a new program. Even so it is only a starting point: the update takes over from its force
densities and returns an exact pair, as at every iterate.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import metrics
from .errors import OptionError
from .options import did_you_mean, positive_number

__all__ = ["SteadyState", "SteadyStateProgram", "clarabel_available"]

CLARABEL_SOLVED = ("Solved", "AlmostSolved")
QDLDL_MAX_CONES = 20000   # Clarabel: its qdldl KKT solver up to this many cones, faer above
REFINE_ROUNDS = 10    # active-set corrections of the Newton refinement
REFINE_STEPS = 12     # Newton steps per round
REFINE_MAX_SOLVES = 30   # Newton systems at most per refinement (all rounds)
CONTINUE_MAX_SOLVES = 6  # ... when continuing an exact state to another scale: past that a warm-started interior
                         # point and a refinement from its active set are cheaper (dome-tri at 1e4: a continuation
                         # that used up 30 solves took 8.8 s; the program 0.5 s and its refinement 1.2 s)
REFINE_DEGENERATE = 1e-6   # a link whose force density is within this (relative) of 0 is degenerate ...
REFINE_STRETCH = 1e-10     # ... but a slack link stretched by more than this (relative length) joins the active set:
                           # the update cannot take it back (its weight, at the floor, grows by the stretch per
                           # iteration), and near a mechanism it moves the state far (a 4 x 6 grid vault: a slack
                           # link 8.1e-7 too long, tolerated as degenerate under 1e-6, ended a run claimed at tol
                           # 1e-8 1.2e-5 of the diagonal from the steady state, all of whose links carry force)
REFINE_TOL = 1e-13    # relative balance (of the largest load or edge force) and length residual: done
REFINE_ACCEPT = 1e-10  # ... where Newton stops gaining, still accepted up to this
SADDLE_TOL = 1e-13          # backward error of a Newton system solve (Newton needs no more)
SADDLE_REFINEMENTS = 10     # ... in at most this many steps of iterative refinement
SADDLE_SUPERLU_MAX = 20000  # rows up to which SuperLU backs qdldl up
SADDLE_AUGMENTED_MIN = 20000   # rows from which the Newton systems are solved by augmented-Lagrangian iterations
                               # on one SPD factorisation (see _AugmentedSolver; 1e4 vertices: 0.14-0.5 s against
                               # 0.3-0.7 s a refinement with qdldl)
AUGMENTED_PENALTY = 1e6        # the links' penalty, relative to their force densities per length squared
AUGMENTED_ITERATIONS = 40
AUGMENTED_TOL = 1e-13          # backward error of a step: done ...
AUGMENTED_FORCING = 0.1        # ... or, an inexact Newton step, each block's residual within the refinement's
                               # current residual (at most this) of its right-hand side (Dembo, Eisenstat &
                               # Steihaug: still quadratic; dome-tri at 1e4 vertices: the same 7 Newton steps
                               # with 85 triangular solves instead of 220, 0.73 s instead of 1.24 s)
AUGMENTED_ACCEPT = 1e-10       # ... accepted where the iteration stops gaining (the penalty's conditioning)
SADDLE_PARDISO_MIN = 150000  # rows from which PARDISO (symmetric indefinite) factorises instead of qdldl
                            # (5e4 rows, 1e4 vertices: 0.66 vs 0.53 s a refinement; 5e5 rows: 8.6 s vs over 60 s)
CLARABEL_MAX_ITER = 50
CLARABEL_TOL = 1e-10   # gap and feasibility; the multipliers (force densities) come out to ~1e-6


def clarabel_available() -> bool:
    """True when the optional reference solver (the ``clarabel`` package) can be imported."""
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

    def __repr__(self) -> str:
        """One line: status, iterations, time and the slack links (the dataclass default printed every
        position and force density)."""
        return (f"<SteadyState {self.status}: {self.iterations} iterations, {self.time_s:.3g} s; {len(self.x)} "
                f"vertices, {len(self.w)} links, {int(np.count_nonzero(self.slack))} slack>")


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
        self.x_hat, self.edges, self.free_index = x_hat, edges, np.asarray(free_index, dtype=np.int64)
        self.length_hat = np.asarray(length_hat, dtype=np.float64)
        span = float(np.linalg.norm(np.ptp(x_hat, axis=0))) if n else 1.0
        self.unit = span if span > 0 else 1.0
        # B @ x = x_j - x_i; its free columns act on the unknowns, its held ones give constants
        incidence = metrics.edge_incidence(edges, n).tocsc()
        held = np.ones(n, dtype=bool)
        held[self.free_index] = False
        self.incidence_free = incidence[:, self.free_index].tocsr()      # (m, n_free)
        self._held_offsets = incidence[:, held] @ x_hat[held]                  # (m, 3) m: e = B_free x_free + this
        self._interior = None     # formfind's interior point, built on first use (its pattern analysed once)
        self._clarabel = None     # (A, b, P) of the cone program for Clarabel, built on first use

    def solve(self, c: float, loads_free: np.ndarray, time_limit: float | None = None, *,
              start: SteadyState | None = None, backend: str = "auto", solver: str = "interior") -> SteadyState | None:
        """The steady state at thrust scale ``c`` under the downward loads ``loads_free`` (n_free,) kN.

        Parameters
        ----------
        c : thrust scale: every link is at most ``c |ê|`` long.
        loads_free : (n_free,) kN, the free vertices' loads (downward, > 0 somewhere).
        time_limit : seconds, or None.
        start : a nearby equilibrium (the update's iterate, or the steady state at another scale) to warm-start
            formfind's interior point from; default the input positions.
        backend : factorisation backend of :mod:`formfind.solvers` for the interior point's Newton systems.
        solver : ``"interior"`` (default): formfind's primal-dual interior point (:class:`_InteriorPoint`), one
            3 n_free-row SPD factorisation per iteration; ``"clarabel"``: the same program as a second-order cone
            program for Clarabel (``pip install clarabel``; its KKT system has 3 n_free + 4 m rows, 8-10x slower
            at 1e4 vertices), kept as an independent reference.

        Returns None where the solver does not reach an (almost) solved program: for ``c`` too small the links
        cannot span the supports (infeasible), and a solver failure is no steady state either. The force
        densities come out to about 1e-6 (the interior point's multipliers); :meth:`refine` makes them exact.
        """
        if solver not in ("interior", "clarabel"):
            raise OptionError(f"unknown steady-state solver {solver!r}"
                              f"{did_you_mean(solver, ('interior', 'clarabel'))}; choose interior or clarabel")
        positive_number("c (the thrust scale)", c)    # c <= 0 used to solve the program of |c| (same l^2)
        loads_free = np.asarray(loads_free, dtype=np.float64)
        f_max = float(loads_free.max()) if loads_free.size else 0.0
        if not f_max > 0:
            return None
        t0 = time.perf_counter()
        if solver == "clarabel":
            if self._interior is not None:
                self._interior.last = None      # no tangent for another solver's solution
            out = self._solve_clarabel(c, loads_free, f_max, time_limit)
        else:
            base = self.x_hat if start is None else start.x
            w0 = None if start is None else start.w * self.unit / f_max
            out = self._interior_point(backend).solve(base[self.free_index] / self.unit, c * self.length_hat / self.unit,
                                       loads_free / f_max, time_limit, w0)
        elapsed = time.perf_counter() - t0
        if out is None:
            return None
        X, w_scaled, iterations, status = out
        x = self.x_hat.copy()
        x[self.free_index] = X * self.unit
        e = x[self.edges[:, 1]] - x[self.edges[:, 0]]
        length = np.sqrt(np.einsum("ij,ij->i", e, e))
        if not (np.isfinite(x).all() and np.isfinite(w_scaled).all() and np.all(length > 0)):
            return None
        # scaled balance B^T (w' e') = phi with e' = e / unit and phi = F / f_max: w = w' f_max / unit in kN/m
        w = np.maximum(w_scaled, 0.0) * f_max / self.unit
        gap = 1.0 - length / (c * self.length_hat)
        share = w / w.max() if w.size and w.max() > 0 else np.zeros_like(w)
        slack = gap > share      # complementarity: a slack link's gap exceeds its multiplier's share
        return SteadyState(x=x, w=w, slack=slack, status=status, iterations=iterations, time_s=elapsed)

    def scale_tangent(self, c: float, loads_free: np.ndarray) -> np.ndarray | None:
        """``dw / dc`` (m_active,) kN/m per unit of ``c``: the sensitivity of the force densities of the last
        :meth:`solve` (formfind's interior point, at this ``c`` and these loads) to the thrust scale, on its
        active set (:meth:`_InteriorPoint.scale_tangent`), or None where there is none (another solver, no
        solution, a singular matrix)."""
        positive_number("c (the thrust scale)", c)
        if self._interior is None:
            return None
        f_max = float(np.max(loads_free)) if len(loads_free) else 0.0
        dw = self._interior.scale_tangent()
        if dw is None or not f_max > 0:
            return None
        return dw * f_max / (self.unit * c)

    def _interior_point(self, backend: str = "auto") -> "_InteriorPoint":
        """formfind's interior point for this program, built once (its block matrix's pattern is analysed once and
        serves the refinement's augmented-Lagrangian steps too); ``backend`` applies when it is first built."""
        if self._interior is None:
            self._interior = _InteriorPoint(self.incidence_free, self._held_offsets / self.unit, backend)
        return self._interior

    def _solve_clarabel(self, c, loads_free, f_max, time_limit):
        """The program as a second-order cone program for Clarabel: (X, w scaled, iterations, status) or None."""
        import clarabel

        nf = len(self.free_index)
        if self._clarabel is None:
            # cone k: s_k = b_k - A_k X = (c |ê_k|, x_j - x_i) / unit in the second-order cone of dimension 4,
            # with X the free coordinates (3 v + d); the rows of B_free (x) [0; I3] are cone k's last three rows
            A = -sp.kron(self.incidence_free, np.vstack([np.zeros((1, 3)), np.eye(3)]), format="csc")
            b = np.zeros((len(self.edges), 4))
            b[:, 1:] = self._held_offsets / self.unit
            self._clarabel = (A, b, sp.csc_matrix((3 * nf, 3 * nf)))
        A, b, P = self._clarabel
        q = np.zeros(3 * nf)
        q[2::3] = -np.asarray(loads_free) / f_max
        b = b.copy()
        b[:, 0] = c * self.length_hat / self.unit
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        # a solved program takes 10-25 iterations; near the smallest feasible scale (a thin feasible set) the
        # solver can run to hundreds, 90 s at 1e4 vertices, for no use: stop early and report no solution
        settings.max_iter = CLARABEL_MAX_ITER
        settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = CLARABEL_TOL
        # Clarabel's simplicial LDL (qdldl) beats its supernodal one (faer) on small programs, and loses from
        # about 2e4 cones up (pavilion vault, 1860 cones: 0.19 s vs 0.60 s; 3e4 cones: 13.0 s vs 7.9 s)
        settings.direct_solve_method = "qdldl" if len(self.edges) <= QDLDL_MAX_CONES else "faer"
        if time_limit is not None:
            settings.time_limit = float(max(time_limit, 1e-3))
        cones = [clarabel.SecondOrderConeT(4)] * len(self.edges)
        solution = clarabel.DefaultSolver(P, q, A, b.ravel(), cones, settings).solve()
        status = str(solution.status).split(".")[-1]
        if status not in CLARABEL_SOLVED:
            return None
        X = np.asarray(solution.x).reshape(nf, 3)
        z = np.asarray(solution.z).reshape(-1, 4)
        # the cone multipliers z_k = (|z_k|, ...) balance q with scaled force densities |z_k| / |e_k / unit|
        e = self.incidence_free @ X + self._held_offsets / self.unit
        length = np.sqrt(np.einsum("ij,ij->i", e, e))
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.linalg.norm(z[:, 1:], axis=1) / length
        return X, w, int(solution.iterations), status

    def refine(self, state: SteadyState, c: float, loads_free: np.ndarray,
               max_solves: int = REFINE_MAX_SOLVES) -> SteadyState | None:
        """The interior-point steady state ``state`` made exact by Newton's method on its active set.

        On the links that carry force (``~state.slack``) the fixed point solves the square system
        ``sum_j w_ij (x_j - x_i) = (0, 0, -F_i)`` at the free vertices and ``|x_j - x_i|^2 = (c |ê_ij|)^2`` on
        the links, for the positions and those force densities (3 n_free + a unknowns); Newton's method from the
        interior-point point converges in a few steps to the rounding level (the interior point leaves about
        1e-6 in the multipliers, which a near-mechanism amplifies in the positions). A link whose force density
        comes out negative leaves the active set, a slack link stretched beyond ``c |ê|`` joins it, and the
        solve is repeated (at most ``REFINE_ROUNDS`` times). Returns None where the system is singular (a
        mechanism of the active links) or Newton does not converge: the caller keeps the interior point.

        "Stretched" means by more than ``REFINE_STRETCH``; where the active set does not settle at that (a
        degenerate link, slack and 8e-7 too long, active and clearly pulling the wrong way), the refinement is
        repeated with links stretched by up to ``REFINE_DEGENERATE`` let pass as degenerate, as before
        2026-12-20 (a 24-vertex network: jump refined, converged in 34 iterations, against 550 from the
        unrefined interior point).
        """
        positive_number("c (the thrust scale)", c)
        refined, settled = self._refine(state, c, loads_free, max_solves, REFINE_STRETCH)
        if refined is None and not settled:
            refined, _ = self._refine(state, c, loads_free, max_solves, REFINE_DEGENERATE)
        return refined

    def _refine(self, state, c, loads_free, max_solves, stretch_tol):
        """:meth:`refine` with slack links stretched by more than ``stretch_tol`` joining the active set.
        Returns ``(state or None, False where the active set did not settle, else True)``."""
        loads_free = np.asarray(loads_free, dtype=np.float64)
        E = self.edges
        nf = len(self.free_index)
        target = (c * self.length_hat) ** 2
        f_scale = float(np.abs(loads_free).max()) if loads_free.size else 1.0
        active = ~state.slack & (state.w > 0)
        x = state.x.copy()
        w_all = np.where(active, state.w, 0.0)
        solves = 0
        moved_before = np.inf        # links that changed sides in the last round
        for _ in range(REFINE_ROUNDS):
            A = np.flatnonzero(active)
            B = self.incidence_free[A]                      # (a, n_free)
            w = w_all[A]
            solver = _AugmentedSolver(self._interior_point()) if 3 * nf + len(A) >= SADDLE_AUGMENTED_MIN else None
            fallback = None
            converged, previous = False, np.inf
            for _ in range(REFINE_STEPS):
                e = x[E[A, 1]] - x[E[A, 0]]
                r1 = self._balance(B, w, e, loads_free)
                r2 = 0.5 * (np.einsum("ij,ij->i", e, e) - target[A])
                force_scale = max(f_scale, float(np.abs(w[:, None] * e).max(initial=0.0)))
                res = max(np.abs(r1).max(initial=0.0) / force_scale, np.abs(r2 / target[A]).max(initial=0.0))
                if res <= REFINE_TOL:
                    converged = True
                    break
                if res > 0.5 * previous:       # no longer quadratic: at the rounding floor, or not converging
                    converged = res <= REFINE_ACCEPT
                    break
                previous = res
                solves += 1
                if solves > max_solves:   # a budget: the active set is not settling, leave it to the caller
                    return None, True
                rhs = np.concatenate([-r1.ravel(), r2])
                L, G = self._newton_blocks(B, w, e)
                delta = None
                if solver is not None:
                    delta = solver.solve(L, G, A, w, x[E[:, 1]] - x[E[:, 0]], rhs,
                                         forcing=min(AUGMENTED_FORCING, max(res, 0.5 * REFINE_TOL / res)))
                if delta is None:     # small systems, or the augmented iteration did not converge
                    if fallback is None:
                        fallback = _SaddleSolver()
                    delta = fallback.solve(sp.bmat([[-L, -G.T], [-G, None]], format="csc"), rhs, 3 * nf,
                                           float(np.median(target[A])) / max(float(w.max()), 1e-300))
                if delta is None:
                    return None, True
                x[self.free_index] += delta[:3 * nf].reshape(nf, 3)
                w = w + delta[3 * nf:]
            if not converged:
                return None, True
            w_all = np.zeros(len(E))
            w_all[A] = w
            e_all = x[E[:, 1]] - x[E[:, 0]]
            # degenerate links (force density and gap both ~0, as where an edge vanishes sublinearly) may sit
            # on the active side with a force density a little below 0 (returned as slack, at its length); a
            # slack link longer than its length joins the active set (a stretch the update would not undo)
            w_max = float(w_all.max()) if w_all.size else 0.0
            stretched = ~active & (np.einsum("ij,ij->i", e_all, e_all) > target * (1.0 + 2.0 * stretch_tol))
            negative = active & (w_all < -REFINE_DEGENERATE * w_max)
            moved = int(stretched.sum() + negative.sum())
            if not moved:
                slack = ~active | (w_all <= 0)
                return SteadyState(x=x, w=np.maximum(w_all, 0.0), slack=slack, status=state.status.split("+")[0] + "+refined",
                                   iterations=state.iterations, time_s=state.time_s), True
            if moved > 0.5 * moved_before:
                # the active set is not settling: each round stretches as many slack links as the last (the
                # 1e4-vertex barrel vault: 132 a round, gaps of 1e-6, ten rounds for nothing); give up
                return None, False
            moved_before = moved
            active = (active & ~negative) | stretched
            w_all = np.maximum(w_all, 0.0)
        return None, False

    @staticmethod
    def _balance(B, w, e, loads_free):
        """(n_free, 3) residual ``sum_j w_ij (x_j - x_i) + (0, 0, F_i)`` of eq. 12 at the free vertices, with ``B``
        the links' incidence on the free vertices (``-B^T (w e)``: ``+w e`` at a link's first end)."""
        out = -(B.T @ (w[:, None] * e))
        out[:, 2] += loads_free
        return out

    @staticmethod
    def _newton_blocks(B, w, e):
        """Blocks ``(L, G)`` of the active-set Newton matrix ``[[-L, -G^T], [-G, 0]]`` (see :meth:`refine`):
        ``L = L_w (x) I3`` with ``L_w = B^T W B`` the weighted Laplacian of the free vertices and ``G[k, 3 v + d] =
        B[k, v] e_k[d]`` the lengths' derivative, from the links' incidence ``B`` (a, n_free) on them; CSR."""
        L3 = sp.kron((B.T @ sp.diags(w) @ B), sp.identity(3), format="csr")
        G = sp.kron(B, np.ones((1, 3)), format="coo")
        G.data *= e[G.row, G.col % 3]
        return L3, G.tocsr()


class _SaddleSolver:
    """Solves the Newton systems ``J d = b`` of :meth:`SteadyStateProgram.refine` for one active set.

    ``-J = [[L, G^T], [G, 0]]`` with ``L`` (the free vertices' weighted Laplacian, three copies) positive
    definite: regularised to the quasi-definite ``[[L, G^T], [G, -delta I]]`` it has an LDL^T factorisation under
    any symmetric ordering (qdldl, symbolic analysis kept across the Newton steps; a step first tries the last
    step's factor, refactorising only if refinement with it does not converge), and iterative refinement
    against the unregularised matrix removes what the regularisation changed (``delta`` = 1e-10 of the typical
    ``|e|^2 / w``). From ``SADDLE_PARDISO_MIN`` rows PARDISO's symmetric indefinite factorisation (pivoting,
    supernodal, multithreaded) replaces qdldl where installed. Where refinement does not reach ``SADDLE_TOL``
    SuperLU solves ``J`` directly, up to ``SADDLE_SUPERLU_MAX`` rows (it is 5x slower at 1e4 vertices). Returns
    None for a singular system (a mechanism of the active links) or where neither succeeds. Large networks go
    through :class:`_AugmentedSolver` first.
    """

    def __init__(self):
        self._factor = None      # object with .solve(rhs), for the pattern self._pattern
        self._refresh = None     # refactorises it for new values on that pattern
        self._pattern = None

    def _refined_solution(self, K, rhs, norm_k):
        """Iterative refinement of ``K d = rhs`` with the current factor, or None if it does not reach a backward
        error of ``SADDLE_TOL`` (against what rounding leaves of ``|K| |d|`` and ``|rhs|``)."""
        d = self._factor.solve(rhs)
        for _ in range(SADDLE_REFINEMENTS):
            res = rhs - K @ d
            if not np.isfinite(res).all():
                return None
            if float(np.abs(res).max()) <= SADDLE_TOL * (float(np.abs(rhs).max()) + norm_k * float(np.abs(d).max())):
                return d
            d = d + self._factor.solve(res)
        return None

    def _new_factor(self, upper):
        """Factorise ``upper`` (the regularised matrix's upper triangle): PARDISO's supernodal, multithreaded
        symmetric indefinite factorisation from ``SADDLE_PARDISO_MIN`` rows up where installed, else qdldl."""
        from .errors import NumericalBreakdown
        from .solvers import make_indefinite_factorization

        if upper.shape[0] >= SADDLE_PARDISO_MIN:
            try:
                factor = make_indefinite_factorization(upper.tocsr())
                if factor is not None:
                    factor.factor(_csr_data(upper))

                    def refresh(new_upper):
                        factor.factor(_csr_data(new_upper))

                    return factor, refresh
            except NumericalBreakdown:
                pass
        import qdldl
        factor = qdldl.Solver(upper)
        return factor, factor.update

    def solve(self, J, b, n_positions: int, length2_per_weight: float):
        import warnings

        import scipy.sparse.linalg as spla

        from .errors import NumericalBreakdown

        K = (-J).tocsc()
        rhs = -b
        a = K.shape[0] - n_positions
        reg = sp.diags(np.concatenate([np.zeros(n_positions), np.full(a, -1e-10 * length2_per_weight)]))
        upper = sp.triu(K + reg, format="csc")
        upper.sort_indices()
        pattern = (upper.indptr.tobytes(), upper.indices.tobytes())
        norm_k = float(abs(K).sum(axis=1).max())
        try:
            if self._factor is not None and self._pattern == pattern:
                # the last Newton step's factor first (a chord step: no factorisation), refreshed if needed
                d = self._refined_solution(K, rhs, norm_k)
                if d is not None:
                    return d
                self._refresh(upper)
            else:
                self._factor, self._refresh = self._new_factor(upper)
                self._pattern = pattern
            d = self._refined_solution(K, rhs, norm_k)
            if d is not None:
                return d
        except (ValueError, RuntimeError, NumericalBreakdown, ImportError):
            self._factor = None
        if K.shape[0] > SADDLE_SUPERLU_MAX:
            return None                  # SuperLU takes seconds here (1.6 s at 5e4 rows); give up instead
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            try:
                d = spla.spsolve(K, rhs)
            except (RuntimeError, Warning, ValueError):
                return None
        return d if np.isfinite(d).all() else None



IPM_MAX_ITER = 80
IPM_TOL = 1e-9          # relative stationarity, length feasibility and complementarity: done
IPM_ACCEPT = 1e-6       # ... the best iterate is still returned up to this where rounding stops progress
IPM_WARM_MARGIN = 1e-3  # a warm start's smallest slack (of l^2) and force density (of the largest)
IPM_BACKTRACKS = 8      # halvings of a step that would increase the residuals ...
IPM_GROWTH = 4.0        # ... by more than this factor
IPM_PATIENCE = 25       # iterations without a new best before giving up
IPM_STEP_TO_BOUNDARY = 0.99
TANGENT_SLACK_FLOOR = 1e-10   # the scale tangent's smallest slack, of l^2


class _InteriorPoint:
    """Primal-dual interior point for the steady-state program in scaled units (Mehrotra predictor-corrector;
    Nocedal & Wright, Numerical Optimization, 2nd ed., Sections 14.2 and 19.3).

    The program ``min q . X  s.t.  (|e_k|^2 - l_k^2) / 2 + s_k = 0, s_k >= 0`` with ``e_k = (B X + h)_k`` (the
    links' vectors, ``B`` (m, n_free) the links' incidence on the free vertices, ``h`` the held ends' part) and
    ``q = (0, 0, -phi)`` per free vertex, is a convex QCQP. Its multipliers ``w_k >= 0`` are the force densities:
    stationarity ``q + B^T (w e) = 0`` is the balance of eq. 12. The Newton step of the perturbed KKT system
    (``w_k s_k = sigma mu``) reduces, by eliminating ``ds`` and ``dw``, to

        M dX = -r_d - B^T (e (w r_p - r_c) / s),    M = sum_k B_k^T (w_k I3 + (w_k / s_k) e_k e_k^T) B_k,

    a 3 x 3 block Laplacian of the free vertices: SPD while ``w, s > 0``, with the sparsity of the edge graph,
    3 n_free rows (Clarabel's KKT system of the same program has 3 n_free + 4 m). The pattern, and with it the
    backend's symbolic analysis, is fixed, so every iteration is one numeric factorisation and two solves
    (predictor and corrector). Positions, slacks and force densities take one step length (stationarity is
    bilinear in ``w`` and ``X``: separate primal and dual lengths stall it at ~1e-6). The start may be
    infeasible (``r_p != 0``): steps that would blow the residuals up by more than ``IPM_GROWTH`` are halved. Near the optimum the matrix's condition grows like ``1 / mu`` and the
    factorisation eventually fails or stops gaining; the best iterate is then returned as ``AlmostSolved`` if it
    is within ``IPM_ACCEPT`` (the Newton refinement finishes it), otherwise None: an infeasible scale (links too
    short to span the supports) ends that way after ``IPM_PATIENCE`` iterations without progress.
    """

    def __init__(self, incidence_free: sp.csr_matrix, held_offsets: np.ndarray, backend: str = "auto"):
        self.B = incidence_free.tocsr()
        self.Bt = self.B.T.tocsr()
        self.h = np.asarray(held_offsets, dtype=np.float64)
        self.backend = backend
        m, nf = self.B.shape
        self.m, self.nf = m, nf
        coo = self.B.tocoo()
        ends = np.full((m, 2), -1, dtype=np.int64)    # local free index of each link's first / second end, or -1
        second = coo.data > 0
        ends[coo.row[~second], 0] = coo.col[~second]
        ends[coo.row[second], 1] = coo.col[second]
        rows, cols, flat, sign = [], [], [], []
        ab = [(a, b) for a in range(3) for b in range(3)]
        upper_ab = [(a, b) for a, b in ab if a <= b]
        for end in (0, 1):                         # diagonal blocks: + A_k, upper triangle of each 3 x 3 block
            k = np.flatnonzero(ends[:, end] >= 0)
            v = ends[k, end]
            for a, b in upper_ab:
                rows.append(3 * v + a), cols.append(3 * v + b), flat.append(9 * k + 3 * a + b)
                sign.append(np.ones(len(k)))
        k = np.flatnonzero((ends[:, 0] >= 0) & (ends[:, 1] >= 0))   # off-diagonal blocks: - A_k
        lo, hi = np.minimum(ends[k, 0], ends[k, 1]), np.maximum(ends[k, 0], ends[k, 1])
        for a, b in ab:
            rows.append(3 * lo + a), cols.append(3 * hi + b), flat.append(9 * k + 3 * a + b)
            sign.append(-np.ones(len(k)))
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        flat, sign = np.concatenate(flat), np.concatenate(sign)
        size = 3 * nf
        keys, slot = np.unique(rows * size + cols, return_inverse=True)
        indptr = np.zeros(size + 1, dtype=np.int64)
        np.cumsum(np.bincount(keys // size, minlength=size), out=indptr[1:])
        self._indptr, self._indices = indptr, (keys % size).astype(np.int64)
        self._nnz = len(keys)
        # the matrix's values from the links' 3 x 3 blocks (flattened, (9 m,)) in one sparse product: the scatter of
        # block entries to their slots, summed where blocks overlap (dome-tri at 1e4: 1.5 ms, a bincount 6 ms)
        self._assembly = sp.csr_matrix((sign, (slot.ravel(), flat)), shape=(self._nnz, 9 * m))
        self.factor = None       # the backend's factorisation of the last matrix :meth:`factorise` was given

    def factorise(self, w, stiffness, e):
        """Factorise ``sum_k B_k^T (w_k I3 + stiffness_k e_k e_k^T) B_k`` over all links (``w``, ``stiffness``
        (m,), ``e`` (m, 3); zeros drop a link) on the fixed pattern, the backend's analysis done on first use.
        The interior point's matrix has ``stiffness = w / s``; then :attr:`factor` solves with it."""
        from .solvers import make_factorization

        if self.factor is None:
            pattern = sp.csr_matrix((np.ones(self._nnz), self._indices, self._indptr), shape=(3 * self.nf,) * 2)
            self.factor = make_factorization(pattern, self.backend)
        A = stiffness[:, None, None] * (e[:, :, None] * e[:, None, :])
        A[:, [0, 1, 2], [0, 1, 2]] += w[:, None]
        self.factor.factor(self._assembly @ A.ravel())

    def solve(self, X0, lengths, phi, time_limit=None, w0=None):
        """(X, w, iterations, status) at ``lengths`` (m,) under ``phi`` (n_free,), or None.

        ``X0`` (n_free, 3) starts the positions; ``w0`` (m,) the force densities (scaled), else a uniform guess.
        """
        from .errors import NumericalBreakdown

        t_begin = time.perf_counter()
        B, Bt, h = self.B, self.Bt, self.h
        q = np.zeros((self.nf, 3))
        q[:, 2] = -phi
        l2 = lengths ** 2
        X = np.array(X0, dtype=np.float64)
        e = B @ X + h
        if w0 is None:
            s = np.maximum(0.5 * (l2 - np.einsum("ij,ij->i", e, e)), 0.05 * l2)
            # force densities of a uniform start that carries the total load in the typical link: the size of
            # the thrust, up to the structure's aspect ratio
            w = np.full(self.m, max(float(phi.sum()), 1e-300) / max(float(np.sqrt(l2.sum())), 1e-300))
        else:
            # a nearby equilibrium (the update's iterate, or the steady state at another scale): its links are
            # near their lengths, so start the slacks just inside and the force densities off the floor
            s = np.maximum(0.5 * (l2 - np.einsum("ij,ij->i", e, e)), IPM_WARM_MARGIN * l2)
            w = np.maximum(np.asarray(w0, dtype=np.float64), IPM_WARM_MARGIN * float(np.max(w0)))
        q_scale = max(float(np.abs(phi).max()), 1e-300)
        self.last = None
        best = (np.inf, None, None, 0, None)
        for iteration in range(1, IPM_MAX_ITER + 1):
            if time_limit is not None and time.perf_counter() - t_begin > time_limit:
                return None
            r_d = q + Bt @ (w[:, None] * e)
            r_p = 0.5 * (np.einsum("ij,ij->i", e, e) - l2) + s
            mu = float(w @ s) / self.m
            force = max(q_scale, float(np.abs(w[:, None] * e).max()))
            error = max(float(np.abs(r_d).max()) / force, float(np.abs(r_p / l2).max()),
                        float(np.max(w * s / lengths)) / force)
            if error <= IPM_TOL:
                self.last = (X, s, w, l2)
                return X, w, iteration, "Solved"
            if error < best[0]:
                best = (error, X, w, iteration, s)
            elif (best[0] <= IPM_ACCEPT and error > 1e3 * best[0]) or iteration - best[3] >= IPM_PATIENCE:
                break       # lost to rounding (the reduced matrix's condition grows like 1 / mu)
            try:
                self.factorise(w, w / s, e)
            except NumericalBreakdown:
                break       # not numerically positive definite any more: as ill-conditioned as it gets

            def direction(r_c):
                rhs = -r_d - Bt @ (e * ((w * r_p - r_c) / s)[:, None])
                dX = self.factor.solve(rhs.reshape(-1, 1)).reshape(self.nf, 3)
                g = np.einsum("ij,ij->i", e, B @ dX)
                ds = -r_p - g
                dw = (-r_c + w * r_p + w * g) / s
                return dX, ds, dw

            def longest(v, dv):
                neg = dv < 0
                return min(1.0, float(np.min(-v[neg] / dv[neg]))) if neg.any() else 1.0

            dX, ds, dw = direction(w * s)                     # predictor (affine scaling)
            a_p, a_d = longest(s, ds), longest(w, dw)
            mu_aff = float((s + a_p * ds) @ (w + a_d * dw)) / self.m
            sigma = (mu_aff / mu) ** 3 if mu > 0 else 0.0
            dX, ds, dw = direction(w * s - sigma * mu + ds * dw)   # corrector
            # one step length for positions, slacks and force densities: stationarity B^T (w e) is bilinear in
            # w and X, so only a common step reduces it by (1 - alpha) (separate lengths leave it at ~1e-6)
            a_p = a_d = IPM_STEP_TO_BOUNDARY * min(longest(s, ds), longest(w, dw))
            if not (np.isfinite(dX).all() and np.isfinite(dw).all()):
                break
            # infeasible start on quadratic constraints: a full step can overshoot (r_p picks up |B dX|^2 / 2), so
            # halve it while the stationarity and length residuals would grow by more than IPM_GROWTH (late steps
            # may raise them a little on the way to a much smaller complementarity: no monotone merit)
            previous = max(float(np.abs(r_d).max()) / force, float(np.abs(r_p / l2).max()))
            for _ in range(IPM_BACKTRACKS):
                X_new, s_new, w_new = X + a_p * dX, s + a_p * ds, w + a_d * dw
                e_new = B @ X_new + h
                r_d_new = q + Bt @ (w_new[:, None] * e_new)
                r_p_new = 0.5 * (np.einsum("ij,ij->i", e_new, e_new) - l2) + s_new
                force_new = max(q_scale, float(np.abs(w_new[:, None] * e_new).max()))
                centrality = float(np.max(w_new * s_new / lengths)) / force_new
                if max(float(np.abs(r_d_new).max()) / force_new, float(np.abs(r_p_new / l2).max())) <= \
                        max(IPM_GROWTH * previous, centrality, IPM_TOL):
                    break
                a_p, a_d = 0.5 * a_p, 0.5 * a_d
            X, s, w, e = X_new, s_new, w_new, e_new
        if best[0] <= IPM_ACCEPT:
            self.last = (best[1], best[4], best[2], l2)
            return best[1], best[2], best[3], "AlmostSolved"
        return None

    def scale_tangent(self):
        """``dw / d ln c`` (m,) at the last solution :meth:`solve` returned: the derivative of its force densities
        (scaled units) along the central path as every link length ``l`` scales with ``c``, or None.

        Differentiating stationarity ``q + B^T (w e) = 0``, the lengths ``|e|^2 / 2 - l^2 / 2 + s = 0`` and the
        complementarity products ``w s`` (held) in ``ln c`` (``d l^2 / d ln c = 2 l^2``) gives the Newton system
        of the interior point with right-hand side ``(0, -l^2, 0)``: one factorisation at the solution and one
        solve. At a solution of small complementarity it is the optimum's sensitivity on its active set, to a few
        digits only (the matrix's condition grows like ``1 / mu``: 1e-4 relative on a two-link arch, 1e-2 on the
        pavilion vault), which is plenty for the scale search's first step (:func:`formfind.thrust._find_scale`)."""
        from .errors import NumericalBreakdown

        if self.last is None:
            return None
        X, s, w, l2 = self.last
        if s is None or not (np.all(s > 0) and np.all(w > 0)):
            return None
        # links whose slack fell to rounding level (1e-20 of l^2 on the cross vault) would make the matrix
        # numerically singular: a floor turns their constraint into a stiff penalty (exact to about the floor)
        s = np.maximum(s, TANGENT_SLACK_FLOOR * l2)
        e = self.B @ X + self.h
        try:
            self.factorise(w, w / s, e)
        except NumericalBreakdown:
            return None
        r_p = -l2
        rhs = -(self.Bt @ (e * (w * r_p / s)[:, None]))
        dX = self.factor.solve(rhs.reshape(-1, 1)).reshape(self.nf, 3)
        g = np.einsum("ij,ij->i", e, self.B @ dX)
        dw = (w * r_p + w * g) / s
        return dw if np.isfinite(dw).all() else None


class _AugmentedSolver:
    """The Newton systems of :meth:`SteadyStateProgram.refine` for large networks, by the method of multipliers.

    ``J [dX; dw] = [b1; b2]`` with ``J = [[-L, -G^T], [-G, 0]]`` means ``L dX + G^T dw = -b1`` and ``G dX = -b2``.
    With a penalty ``D`` per link (``AUGMENTED_PENALTY`` times its force density over its length squared) the
    iteration ``(L + G^T D G) dX = -b1 - G^T (dw + D b2)``, ``dw <- dw + D (G dX + b2)`` converges to the solution,
    the error in ``dw`` shrinking by ``(I + D G L^-1 G^T)^-1`` per step, and each step is two triangular solves
    with one SPD factorisation of the free vertices' 3 x 3 block matrix ``L + G^T D G``: the interior point's
    matrix with ``D`` for ``w / s`` and the slack links at zero, so it is factorised by the interior point's own
    :meth:`_InteriorPoint.factorise` on its pattern (3 n_free rows, analysed once per program, whatever the
    active set). At 1e5 vertices that is about 1 s where PARDISO's symmetric indefinite factorisation of ``J``
    (3 n_free + a rows) takes 5-7 s. The last factor is tried first for the next Newton step (a chord step).
    """

    def __init__(self, interior: "_InteriorPoint"):
        self._interior = interior
        self._factored = False    # whether the interior point's factor holds this solver's last matrix

    def solve(self, L, G, active, w, e_all, b, forcing: float = 0.0):
        """``[dX; dw]`` of the Newton system with blocks ``L``, ``G`` (:meth:`SteadyStateProgram._newton_blocks`)
        on the links ``active`` (a,) with force densities ``w`` (a,), from the vectors ``e_all`` (m, 3) of every
        link, or None where the iteration does not converge."""
        from .errors import NumericalBreakdown

        nf = L.shape[0] // 3
        a = len(active)
        Gt = G.T.tocsr()
        b1, b2 = b[:3 * nf], b[3 * nf:]
        norm_j = float(max(abs(L).sum(axis=1).max() + abs(Gt).sum(axis=1).max(), abs(G).sum(axis=1).max()))
        scale = float(np.abs(b).max())
        b1_max, b2_max = float(np.abs(b1).max(initial=0.0)), float(np.abs(b2).max(initial=0.0))
        e = e_all[active]
        typical = float(np.median(np.abs(w))) if a else 1.0
        penalty = AUGMENTED_PENALTY * np.maximum(np.abs(w), 1e-3 * typical) / np.einsum("ij,ij->i", e, e)

        def iterate():
            dX = np.zeros(3 * nf)
            dw = np.zeros(a)
            best = (np.inf, None)
            for k in range(AUGMENTED_ITERATIONS):
                res1 = -b1 - L @ dX - Gt @ dw
                res2 = -b2 - G @ dX
                if not (np.isfinite(res1).all() and np.isfinite(res2).all()):
                    break
                size = float(max(np.abs(dX).max(initial=0.0), np.abs(dw).max(initial=0.0)))
                error = max(float(np.abs(res1).max()), float(np.abs(res2).max())) / (scale + norm_j * size)
                if error <= AUGMENTED_TOL or (float(np.abs(res1).max(initial=0.0)) <= forcing * b1_max
                                              and float(np.abs(res2).max(initial=0.0)) <= forcing * b2_max):
                    return np.concatenate([dX, dw])
                if error < 0.5 * best[0]:
                    best = (error, np.concatenate([dX, dw]), k)
                elif k - best[2] >= 5:
                    break        # at the rounding floor of the penalised matrix
                # correction of the current (dX, dw) against the residuals: the same iteration on the error
                dX = dX + self._interior.factor.solve((res1 + Gt @ (penalty * res2))[:, None])[:, 0]
                dw = dw + penalty * (G @ dX + b2)
            # an inexact Newton step: its backward error relative to the right-hand side (which falls with the
            # Newton residual) still gives a quadratic-enough step where it is this small
            return best[1] if best[0] <= AUGMENTED_ACCEPT else None

        try:
            if self._factored:
                d = iterate()
                if d is not None:
                    return d
            # L + G^T D G: the interior point's block matrix over the active links, D in place of w / s
            m = len(e_all)
            w_full, penalty_full = np.zeros(m), np.zeros(m)
            w_full[active], penalty_full[active] = w, penalty
            self._interior.factorise(w_full, penalty_full, e_all)
            self._factored = True
            return iterate()
        except NumericalBreakdown:
            self._factored = False
            return None


def _csr_data(upper) -> np.ndarray:
    """The values of ``upper`` (a sparse upper triangle) in sorted CSR order, the order of a
    :class:`formfind.solvers.Factorization` built on its pattern."""
    csr = sp.csr_matrix(upper)
    csr.sort_indices()
    return csr.data
