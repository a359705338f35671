"""Comparison baseline: thrust-network form finding as a nonlinear program solved by IPOPT (through CasADi).

The problem (CONTRACT.md sign convention, eq. 12): find free-vertex positions ``x`` and force densities ``w >= 0``
(kN/m, compression positive) of the active edges that minimise the weighted distance to the input geometry
``x_hat``

    minimise    sum_{i free} sum_k c_k (x_ik - x_hat_ik)^2
    subject to  sum_j w_ij (x_j - x_i) = (0, 0, -F_i)   at every free vertex i   (eq. 12, bilinear in (x, w))
                0 <= w <= w_max,   z_min <= z_i <= z_max,

with the fixed vertices held at their input positions. ``mode="all"`` frees all three coordinates of the free
vertices; ``mode="heights"`` keeps the plan at the input (a thrust-network-analysis style problem: the
horizontal equilibrium is then linear in ``w`` alone).

The problem is built in vectorised form with sparse incidence matrices: with ``C`` the ``(m_a, n)`` edge-vertex
incidence of the active edges (``(C x)_e = x_j - x_i``) split into free and other columns ``C = [C_f, C_b]``,
the constraint reads ``C_f^T diag(w) (C_f X_f + C_b X_b) - [0, 0, F_f] = 0``. CasADi differentiates it to a sparse
exact Jacobian and a sparse exact Hessian of the Lagrangian, which IPOPT (MUMPS) factorises.

Scaling: coordinates are centred and divided by the input's bounding-box diagonal ``L``; loads by the mean
free-vertex load ``F_ref``; force densities by ``F_ref / L``. In these units the equilibrium equations have the
same form and entries of order one, so IPOPT's absolute constraint tolerance is a relative one.

After IPOPT, the CONTRACT.md residual (:func:`formfind.metrics.residual_max_rel`) is evaluated at the returned
``(x, w)``; if it is above ``1e-9`` one exact polish is made: ``w`` is kept (clipped to its bounds) and the linear
equilibrium is solved for ``x`` (mode ``"all"``: all three coordinates; mode ``"heights"``: ``w`` first gets the
smallest ``w``-weighted correction that restores horizontal equilibrium on the fixed plan, then the heights are
solved), so that the returned pair ``(x, w)`` solves the linear system together.

Examples
--------
>>> import numpy as np
>>> from formfind.mesh import PolygonMesh
>>> from formfind.baseline import ipopt_form_find
>>> g = np.linspace(0.0, 4.0, 5)
>>> X, Y = np.meshgrid(g, g, indexing="ij")
>>> V = np.column_stack([X.ravel(), Y.ravel(), 1.0 - ((X.ravel() - 2) ** 2 + (Y.ravel() - 2) ** 2) / 8])
>>> F = [[5 * a + b, 5 * (a + 1) + b, 5 * (a + 1) + b + 1, 5 * a + b + 1] for a in range(4) for b in range(4)]
>>> mesh = PolygonMesh.from_faces(V, F)
>>> fixed = mesh.boundary_vertex_mask
>>> out = ipopt_form_find(mesh, V, fixed, np.where(fixed, 0.0, 2.0))
>>> out.converged, out.residual_max_rel <= 1e-9
(True, True)
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .errors import LoadError, MeshError, OptionError, SupportError
from .metrics import RESIDUAL_TARGET, active_edge_mask, residual_max_rel
from .options import did_you_mean

__all__ = [
    "BaselineOutcome",
    "contract_status",
    "ipopt_form_find",
    "least_squares_force_densities",
    "equilibrium_positions",
    "balance_horizontal",
]


NEGATIVE_WEIGHT_TOL = 1e-12
"""A force density below ``-1e-12`` counts as tension (not converged)."""

BOUND_TOL = 1e-9
"""Tolerance (absolute, in kN/m for ``w_max`` and m for ``z_min``/``z_max``) for bounds of a converged state."""

POLISH_MAX_MOVE = 1e3
"""The exact polish (positions solved for IPOPT's force densities) is kept only where no vertex moves more than
this many input bounding-box diagonals: cold IPOPT on the 100-vertex cross vault ended infeasible with force
densities whose exact positions lay 5.9e14 diagonals (8.4e15 m) out, and that geometry was saved."""

MODES = ("all", "heights")
STARTS = ("input", "equilibrium")

OBJECTIVE_SCALE = 1e4
"""IPOPT ``obj_scaling_factor`` for the objective in scaled units (deviations measured in 1 % of the diagonal)."""

_STATUS_MESSAGES = {
    "Solve_Succeeded": "IPOPT solved the problem",
    "Solved_To_Acceptable_Level": "IPOPT stopped at its acceptable level (not its tight tolerance)",
    "Maximum_Iterations_Exceeded": "IPOPT stopped: max_iter reached",
    "Maximum_CpuTime_Exceeded": "IPOPT stopped: the CPU time limit was reached",
    "Maximum_WallTime_Exceeded": "IPOPT stopped: the time limit was reached",
    "Infeasible_Problem_Detected": "IPOPT found the problem locally infeasible (bounds too tight?)",
    "Restoration_Failed": "IPOPT's feasibility restoration failed",
    "Error_In_Step_Computation": "IPOPT could not compute a step",
    "Search_Direction_Becomes_Too_Small": "IPOPT's search direction became too small",
    "Diverging_Iterates": "IPOPT's iterates diverged",
    "Invalid_Number_Detected": "IPOPT met a NaN or inf in a function evaluation",
}


# IPOPT's return statuses as the statuses of formfind's results (CONTRACT.md; the result schema's list); the raw
# status stays in BaselineOutcome.status and a result's extra["ipopt_status"]
_CONTRACT_STATUS = {
    "Maximum_Iterations_Exceeded": "max_iters",
    "Maximum_CpuTime_Exceeded": "time_limit",
    "Maximum_WallTime_Exceeded": "time_limit",
    "Infeasible_Problem_Detected": "infeasible",
    "Diverging_Iterates": "diverged",
    "User_Requested_Stop": "stopped",
    "Invalid_Number_Detected": "breakdown",
    "Error_In_Step_Computation": "breakdown",
    "Not_Enough_Degrees_Of_Freedom": "breakdown",
    "Insufficient_Memory": "breakdown",
    "Internal_Error": "breakdown",
    "error": "breakdown",
}


def contract_status(outcome: "BaselineOutcome") -> str:
    """The CONTRACT.md status of an IPOPT outcome: ``converged``; ``max_iters`` / ``time_limit`` at its limits;
    ``infeasible``, ``diverged``, ``stopped`` as IPOPT says; ``breakdown`` where IPOPT failed numerically or
    claimed success with a state that does not check (residual, bounds, tension); ``stalled`` where it stopped
    short of its tolerance without progress (``Search_Direction_Becomes_Too_Small``, ``Restoration_Failed``,
    ``Solved_To_Acceptable_Level`` and the rest)."""
    if outcome.converged:
        return "converged"
    if outcome.status == "Solve_Succeeded":
        return "breakdown"
    return _CONTRACT_STATUS.get(outcome.status, "stalled")


@dataclass(frozen=True, eq=False)
class BaselineOutcome:
    """Result of :func:`ipopt_form_find`.

    Attributes
    ----------
    vertices : (n, 3) float64
        Result positions (m). Fixed and unreferenced vertices are at their input positions.
    weights : (m,) float64
        Force densities (kN/m, compression positive) per canonical edge; 0 on inactive edges (both ends fixed).
    converged : bool
        IPOPT succeeded AND ``residual_max_rel <= 1e-9`` AND ``min(weights) >= -1e-12`` AND the bounds hold
        (to ``1e-9``).
    status : str
        IPOPT's return status (e.g. ``"Solve_Succeeded"``, ``"Maximum_WallTime_Exceeded"``), or ``"error"`` when
        the solver raised.
    message : str
        What happened in words: the IPOPT outcome, whether the state was polished, and why it did not converge.
    iterations : int
        IPOPT's iteration count.
    time_s : float
        Wall time of the whole call (s): problem set-up, initial least squares, IPOPT, polish.
    solver_time_s : float
        IPOPT's own wall time (``t_wall_total`` from CasADi's stats, s).
    ipopt_stats : dict
        JSON-serialisable subset of the solver statistics: scalar CasADi stats, the problem size
        (``n_variables``, ``n_constraints``), the sparsity (``nnz_jac_g``, ``nnz_hess_lag`` of the upper
        triangle, and their dense counterparts), the scaling used (``length_scale`` m, ``load_scale`` kN,
        ``weight_scale`` kN/m), the IPOPT options, and the per-iteration history (``obj``, ``inf_pr``,
        ``inf_du``, ``mu`` in scaled units).
    residual_max_rel : float
        CONTRACT.md residual at ``(vertices, weights)``.
    objective : float
        ``sum_i c . (x_i - x_hat_i)^2`` over free vertices at the returned state (m²).
    polished : bool
        Whether the exact linear polish was applied after IPOPT.
    mode : str
        ``"all"`` or ``"heights"``.
    """

    vertices: np.ndarray
    weights: np.ndarray
    converged: bool
    status: str
    message: str
    iterations: int
    time_s: float
    solver_time_s: float
    ipopt_stats: dict
    residual_max_rel: float
    objective: float
    polished: bool = False
    mode: str = "all"


# ---------------------------------------------------------------------------------------------------- helpers
def _incidence(edges: np.ndarray, n: int) -> sp.csr_matrix:
    """(m, n) sparse incidence with ``(C x)_e = x_j - x_i`` for edge ``e = (i, j)``."""
    m = len(edges)
    rows = np.repeat(np.arange(m, dtype=np.int64), 2)
    cols = edges.ravel()
    vals = np.tile(np.array([-1.0, 1.0]), m)
    return sp.csr_matrix((vals, (rows, cols)), shape=(m, n))


def _free_mask(mesh, fixed: np.ndarray) -> np.ndarray:
    return ~np.asarray(fixed, dtype=bool) & mesh.referenced


def _bound_array(value, n: int, name: str) -> np.ndarray | None:
    if value is None:
        return None
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise OptionError(f"{name} must be a scalar or an (n,) = ({n},) array, got shape {arr.shape}")
    if np.isnan(arr).any():
        raise OptionError(f"{name} contains NaN (vertex {int(np.flatnonzero(np.isnan(arr))[0])}); "
                          f"use +-inf for no bound")
    return arr


def _check_common(mesh, x, fixed, loads):
    n = mesh.n_vertices
    x = np.asarray(x, dtype=np.float64)
    if x.shape != (n, 3):
        raise MeshError(f"positions must be an (n, 3) = ({n}, 3) array, got shape {x.shape}")
    if not np.isfinite(x).all():
        k = int(np.flatnonzero(~np.isfinite(x).all(axis=1))[0])
        raise MeshError(f"vertex {k} has a non-finite coordinate; fix the input positions")
    fixed = np.asarray(fixed)
    if fixed.shape != (n,) or fixed.dtype != bool:
        raise SupportError(f"fixed must be an (n,) = ({n},) bool array, got shape {fixed.shape} and dtype "
                           f"{fixed.dtype}; pass a boolean mask of supported vertices")
    loads = np.asarray(loads, dtype=np.float64)
    if loads.shape != (n,):
        raise LoadError(f"loads must be an (n,) = ({n},) array of downward loads (kN), got shape {loads.shape}")
    bad = ~np.isfinite(loads) | (loads < 0)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise LoadError(f"load at vertex {k} is {loads[k]!r}; loads must be finite and >= 0 (kN, downward)")
    free = _free_mask(mesh, fixed)
    if not free.any():
        raise SupportError("every referenced vertex is fixed: there is nothing to form-find; free some vertices")
    ncomp, labels = mesh.component_labels
    supported = np.zeros(ncomp, dtype=bool)
    supported[labels[fixed & mesh.referenced]] = True
    lonely = free & ~supported[labels]
    if lonely.any():
        k = int(np.flatnonzero(lonely)[0])
        raise SupportError(f"vertex {k} is in a part of the network without any fixed vertex, so equilibrium "
                           f"is singular there; fix at least one vertex of every component")
    return x, fixed, loads, free


# ---------------------------------------------------------------------------------------------------- linear pieces
# caps (trust-region iterations, LSMR iterations inside each) of the least-squares start: a start, not a solve;
# 0.35 s on the 1e3 dome and 0.95 s on the 1e4 dome (uncapped: 9.4 s and > 10 minutes)
START_LSQ_ITERS = (20, 200)


def least_squares_force_densities(mesh, x, fixed, loads, *, w_max=None, tol=1e-12, max_iter=2000,
                                  lsmr_maxiter=None) -> np.ndarray:
    """Force densities ``w >= 0`` that best balance the loads at fixed positions (bounded linear least squares).

    Solves ``min || sum_j w_ij (x_j - x_i) - (0, 0, -F_i) ||^2`` over free vertices ``i`` subject to
    ``0 <= w <= w_max`` (eq. 12 read as linear equations in ``w``), with :func:`scipy.optimize.lsq_linear`
    on the sparse system, in the scaled units of :func:`ipopt_form_find`.

    Parameters
    ----------
    mesh : PolygonMesh
    x : (n, 3) float64
        Positions (m) at which the equilibrium is evaluated.
    fixed : (n,) bool
        Supported vertices.
    loads : (n,) float64
        Downward loads (kN, >= 0).
    w_max : float, optional
        Upper bound on the force densities (kN/m).
    tol : float
        ``lsq_linear`` tolerance.
    max_iter, lsmr_maxiter : int or None
        ``lsq_linear``'s caps on its trust-region iterations and on the LSMR iterations inside each. Uncapped, a
        start for IPOPT cost 9.4 s on the 1e3 dome (52 iterations) and more than 10 minutes on the 1e4 dome,
        outside IPOPT's time limit; :func:`ipopt_form_find` caps it (``START_LSQ_ITERS``).

    Returns
    -------
    w : (m,) float64
        Force densities (kN/m) per canonical edge, 0 on inactive edges.
    """
    from scipy.optimize import lsq_linear

    x, fixed, loads, free = _check_common(mesh, x, fixed, loads)
    edges = mesh.edges
    active = active_edge_mask(edges, fixed)
    length, load = _scales(x, mesh.referenced, loads, free)
    xi = (x - x[mesh.referenced].mean(axis=0)) / length
    A, b = _weight_system(edges[active], mesh.n_vertices, free, xi, loads / load)
    ub = np.inf if w_max is None else float(w_max) * length / load
    res = lsq_linear(A, b, bounds=(0.0, ub), method="trf", tol=tol, lsmr_tol="auto", max_iter=max_iter,
                     lsmr_maxiter=lsmr_maxiter)
    w = np.zeros(len(edges))
    w[active] = np.clip(res.x, 0.0, ub) * load / length
    return w


def _weight_system(edges_a, n, free, xi, phi):
    """Sparse ``A w = b``: eq. 12 at the free vertices as linear equations in the active-edge ``w`` (scaled)."""
    C = _incidence(edges_a, n)
    Cf_T = C[:, free].T.tocsr()
    D = C @ xi
    blocks = [Cf_T @ sp.diags(D[:, k]) for k in range(3)]
    A = sp.vstack(blocks).tocsr()
    nf = int(free.sum())
    b = np.concatenate([np.zeros(2 * nf), phi[free]])
    return A, b


def _scales(x, referenced, loads, free):
    v = x[referenced] if referenced.any() else x
    length = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    length = length if length > 0 else 1.0
    fl = loads[free]
    if not (fl > 0).any():
        raise LoadError("the total load on the free vertices is zero; a thrust network needs a load "
                        "(give positive loads F_i in kN at free vertices)")
    return length, float(fl[fl > 0].mean())


def _factor_solve(K: sp.csc_matrix, B: np.ndarray) -> np.ndarray:
    """Solve ``K X = B`` with one sparse LU and one step of iterative refinement (raises on singular ``K``)."""
    lu = spla.splu(K.tocsc())
    X = lu.solve(B)
    X = X + lu.solve(B - K @ X)
    if not np.isfinite(X).all():
        raise np.linalg.LinAlgError("singular equilibrium matrix")
    return X


def equilibrium_positions(mesh, w, x, fixed, loads, *, coords=(0, 1, 2)) -> np.ndarray:
    """Positions in exact equilibrium for given force densities (the linear force-density solve, eq. 12).

    With ``w`` fixed, ``sum_j w_ij (x_j - x_i) = (0, 0, -F_i)`` is linear in the free positions; the reduced
    system ``K_ff x_f = b_f - K_fb x_b`` (fixed vertices eliminated) is solved per coordinate in ``coords`` with
    one sparse LU (:func:`scipy.sparse.linalg.splu`) and one step of iterative refinement.

    Parameters
    ----------
    mesh : PolygonMesh
    w : (m,) float64
        Force densities (kN/m) per canonical edge (inactive edges are ignored).
    x : (n, 3) float64
        Positions (m): fixed vertices and the coordinates not in ``coords`` are kept.
    fixed : (n,) bool
    loads : (n,) float64
        Downward loads (kN).
    coords : sequence of int
        Coordinates to solve for (``(2,)``: heights only, the plan kept).

    Returns
    -------
    x : (n, 3) float64
        New positions (m).

    Raises
    ------
    numpy.linalg.LinAlgError
        When ``w`` leaves a free vertex without a load path to the supports (singular system).
    """
    x, fixed, loads, free = _check_common(mesh, x, fixed, loads)
    w = np.asarray(w, dtype=np.float64)
    if w.shape != (mesh.n_edges,):
        raise OptionError(f"w must be an (m,) = ({mesh.n_edges},) array, got shape {w.shape}")
    edges = mesh.edges
    active = active_edge_mask(edges, fixed)
    length, load = _scales(x, mesh.referenced, loads, free)
    centre = x[mesh.referenced].mean(axis=0)
    xi = (x - centre) / length
    ws = w[active] * length / load
    C = _incidence(edges[active], mesh.n_vertices)
    Cf, Cb = C[:, free], C[:, ~free]
    Wm = sp.diags(ws)
    K = (Cf.T @ Wm @ Cf).tocsc()
    rhs = np.zeros((int(free.sum()), 3))
    rhs[:, 2] = loads[free] / load
    rhs -= Cf.T @ (Wm @ (Cb @ xi[~free]))
    coords = list(coords)
    sol = _factor_solve(K, rhs[:, coords])
    out = x.copy()  # fixed vertices and the other coordinates stay bit for bit
    out[np.ix_(free, coords)] = sol * length + centre[coords]
    return out


def balance_horizontal(mesh, w, x, fixed, *, w_max=None) -> np.ndarray:
    """Smallest ``w``-weighted change of the force densities that restores horizontal equilibrium on a fixed plan.

    Horizontal equilibrium ``H w = 0`` (the x and y rows of eq. 12 at the free vertices) is linear in ``w`` for a
    given plan. This returns ``w + delta`` with ``delta = -D H^T (H D H^T)^{-1} H w``, ``D = diag(w)``: edges
    with ``w = 0`` keep 0 and the others change in proportion to their size; one step of iterative refinement.

    Parameters
    ----------
    mesh : PolygonMesh
    w : (m,) float64
        Force densities (kN/m).
    x : (n, 3) float64
        Positions (m); only the plan (x, y) is used.
    fixed : (n,) bool
    w_max : float, optional
        Only used for clipping: the result is clipped to ``[0, w_max]``.

    Returns
    -------
    w : (m,) float64
        Balanced force densities (kN/m), clipped to their bounds (check the residual if clipping was active).

    Raises
    ------
    numpy.linalg.LinAlgError
        When ``H D H^T`` is singular.
    """
    x = np.asarray(x, dtype=np.float64)
    fixed = np.asarray(fixed, dtype=bool)
    free = _free_mask(mesh, fixed)
    edges = mesh.edges
    active = active_edge_mask(edges, fixed)
    w = np.asarray(w, dtype=np.float64)
    length = max(float(np.linalg.norm(np.ptp(x[mesh.referenced], axis=0))), 1e-300)
    wa = np.clip(w[active], 0.0, None)
    wref = float(wa.max()) if wa.size and wa.max() > 0 else 1.0
    ws = wa / wref
    xi = x / length
    C = _incidence(edges[active], mesh.n_vertices)
    Cf_T = C[:, free].T.tocsr()
    D = C @ xi
    H = sp.vstack([Cf_T @ sp.diags(D[:, k]) for k in range(2)]).tocsr()
    M = (H @ sp.diags(ws) @ H.T).tocsc()
    wn = ws.copy()
    for _ in range(2):  # the correction and one refinement step
        lam = _factor_solve(M, H @ wn)
        wn = wn - ws * (H.T @ lam)
    out = np.zeros(len(edges))
    out[active] = np.clip(wn * wref, 0.0, np.inf if w_max is None else float(w_max))
    return out


# ---------------------------------------------------------------------------------------------------- the NLP
def ipopt_form_find(mesh, target, fixed, loads, *, mode="all", coordinate_weights=(1.0, 1.0, 1.0), w_max=None,
                    z_min=None, z_max=None, x0=None, w0=None, tol=1e-9, max_iter=3000, time_limit=None,
                    print_level=0, start="input", ipopt_options=None) -> BaselineOutcome:
    """Closest compression-only thrust network to the input by IPOPT (nonlinear program, exact sparse derivatives).

    Minimises ``sum_i c . (x_i - x_hat_i)^2`` over free vertices subject to eq. 12
    ``sum_j w_ij (x_j - x_i) = (0, 0, -F_i)`` at every free vertex and ``w >= 0`` (see the module docstring).

    Parameters
    ----------
    mesh : PolygonMesh
        The form diagram's combinatorics (edges in canonical order).
    target : (n, 3) float64
        Input positions ``x_hat`` (m); the fixed vertices stay here, and in mode ``"heights"`` the plan too.
    fixed : (n,) bool
        Supported vertices.
    loads : (n,) float64
        Downward loads ``F_i >= 0`` (kN). Loads at fixed vertices go straight to the supports.
    mode : {"all", "heights"}
        ``"all"``: all coordinates of free vertices are variables; ``"heights"``: only their z.
    coordinate_weights : (3,) float
        ``c = (c_x, c_y, c_z) >= 0`` of the objective (only ``c_z`` matters in mode ``"heights"``).
    w_max : float, optional
        Upper bound on every force density (kN/m).
    z_min, z_max : float or (n,) float64, optional
        Bounds on the heights of free vertices (m); ``+-inf`` entries mean no bound.
    x0 : (n, 3) float64, optional
        Initial positions (m), default the input. In mode ``"heights"`` only their z is used.
    w0 : (m,) float64, optional
        Initial force densities (kN/m), default: :func:`least_squares_force_densities` at ``x0``. Giving ``x0``
        or ``w0`` makes it a warm start: barrier parameter ``1e-8``, bound pushes ``1e-8`` and IPOPT's
        least-squares multiplier estimate, meant for a start close to the solution, e.g. the
        multiplicative-update result (a far start still converges, in more iterations than a cold start).
    tol : float
        IPOPT's ``tol`` (scaled NLP error). The constraint tolerance is ``min(tol, 1e-11)`` in scaled units
        (loads of order one), so that the CONTRACT.md residual ``<= 1e-9`` is met by IPOPT itself.
    max_iter : int
        IPOPT's iteration limit.
    time_limit : float, optional
        Wall-time budget (s) for the whole call; what is left after the set-up is IPOPT's ``max_wall_time``
        (at least 1e-6 s). The set-up (least squares, symbolic problem) is not interrupted, so a budget shorter
        than the set-up is overrun by it; the outcome is then ``Maximum_WallTime_Exceeded`` and says so.
    print_level : int
        IPOPT's print level (0 silent, 5 the usual log).
    start : {"input", "equilibrium"}
        Where the cold start (no ``x0``) begins: ``"input"`` (default): the input positions with the least-squares
        force densities (infeasible in general); ``"equilibrium"``: those force densities (floored at
        ``1e-3`` times their median, horizontally balanced in mode ``"heights"``) with the positions in exact
        equilibrium for them (:func:`equilibrium_positions`), a feasible start on the input plan.
    ipopt_options : dict, optional
        Extra IPOPT options that override the defaults (e.g. ``{"linear_solver": "ma27"}``); IPOPT rejects
        unknown names.

    Returns
    -------
    BaselineOutcome
        The state ``(vertices, weights)``, ``converged``, IPOPT ``status`` and ``message``, ``iterations``,
        timings, statistics (sparsity, scaling, history), ``residual_max_rel`` and ``objective``. A time limit or
        an IPOPT failure gives ``converged=False`` with the best point reached (polished if needed); it never
        raises for those.

    Raises
    ------
    OptionError, MeshError, SupportError, LoadError
        Bad input (unknown mode, wrong shapes, negative loads, no load, a component without support, ...).

    Notes
    -----
    Variables: the free coordinates and the active-edge force densities, both scaled (module docstring).
    The constraint ``C_f^T diag(w) (C_f X_f + C_b X_b) = [0, 0, F_f]`` is written with sparse incidence
    matrices (no per-edge Python loop); CasADi builds the exact sparse Jacobian and Lagrangian Hessian. In mode
    ``"heights"`` a horizontal row whose edges all have a zero component along it on the fixed plan (the y rows
    of an arch in the x-z plane) is ``0 = 0`` and left out; if the rows left still outnumber the unknowns
    (fewer than 2 active edges per free vertex, a plan of hexagons) an :class:`OptionError` says so (IPOPT
    would refuse it with ``Not_Enough_Degrees_Of_Freedom``).
    """
    t_start = time.perf_counter()

    # ---------------------------------------------------------------- validation
    if mode not in MODES:
        raise OptionError(f"unknown mode {mode!r}{did_you_mean(mode, MODES)}; use one of {', '.join(MODES)}")
    if start not in STARTS:
        raise OptionError(f"unknown start {start!r}{did_you_mean(start, STARTS)}; use one of {', '.join(STARTS)}")
    target, fixed, loads, free = _check_common(mesh, target, fixed, loads)
    n = mesh.n_vertices
    c = np.asarray(coordinate_weights, dtype=np.float64).ravel()
    if c.shape != (3,) or not np.isfinite(c).all() or (c < 0).any():
        raise OptionError(f"coordinate_weights must be three finite numbers >= 0, got {coordinate_weights!r}")
    if not (np.isfinite(tol) and tol > 0):
        raise OptionError(f"tol must be a positive number, got {tol!r}")
    if int(max_iter) < 0:
        raise OptionError(f"max_iter must be >= 0, got {max_iter!r}")
    if time_limit is not None and not (time_limit > 0):
        raise OptionError(f"time_limit must be a positive number of seconds, got {time_limit!r}")
    if w_max is not None and not (np.isscalar(w_max) and w_max > 0):
        raise OptionError(f"w_max must be a positive number (kN/m), got {w_max!r}")
    zlo = _bound_array(z_min, n, "z_min")
    zhi = _bound_array(z_max, n, "z_max")
    if zlo is not None and zhi is not None and (zlo[free] > zhi[free]).any():
        k = int(np.flatnonzero(free & (zlo > zhi))[0])
        raise OptionError(f"z_min > z_max at vertex {k}; give z_min <= z_max")
    warm = x0 is not None or w0 is not None
    x_init = target.copy() if x0 is None else np.asarray(x0, dtype=np.float64).copy()
    if x_init.shape != (n, 3) or not np.isfinite(x_init).all():
        raise OptionError(f"x0 must be a finite (n, 3) = ({n}, 3) array")
    x_init[~free] = target[~free]
    if mode == "heights":
        x_init[:, :2] = target[:, :2]

    edges = mesh.edges
    m = len(edges)
    active = active_edge_mask(edges, fixed)
    ea = edges[active]
    ma = len(ea)
    nf = int(free.sum())
    # the equilibrium rows handed to IPOPT, (nf, 3) in its column-major order (all x rows, all y, all z): with the
    # plan fixed, a horizontal row whose edges all have a zero component along it is 0 = 0 for every w (an arch in
    # the x-z plane: every y row), and IPOPT counts it against the unknowns, so it is left out
    rows_kept = np.ones((nf, 3), dtype=bool)
    if mode == "heights":
        along = (target[ea[:, 1], :2] != target[ea[:, 0], :2]).astype(np.float64)  # (ma, 2): a plan component
        rows_kept[:, :2] = abs(_incidence(ea, n)[:, free]).T @ along > 0          # some edge at the vertex has one
        n_rows = int(rows_kept.sum())
        if nf + ma < n_rows:
            # IPOPT refuses an over-determined equality system outright (Not_Enough_Degrees_Of_Freedom, with no
            # iterate to return): say so before building it
            raise OptionError(f"mode 'heights' (the plan fixed) has {nf + ma} unknowns ({nf} heights and {ma} force "
                              f"densities) for the {n_rows} equilibrium equations of its {nf} free vertices: fewer "
                              f"than 2 active edges per free vertex (as in a plan of hexagons), so IPOPT cannot "
                              f"solve it; free the plan (mode 'all', no --fixed-plan)")

    # ---------------------------------------------------------------- scaling
    length, load = _scales(target, mesh.referenced, loads, free)
    centre = target[mesh.referenced].mean(axis=0)
    xi_hat = (target - centre) / length
    xi_init = (x_init - centre) / length
    phi = loads / load
    if w0 is None:
        w_start = least_squares_force_densities(mesh, x_init, fixed, loads, w_max=w_max, max_iter=START_LSQ_ITERS[0],
                                                lsmr_maxiter=START_LSQ_ITERS[1])[active]
    else:
        w0 = np.asarray(w0, dtype=np.float64)
        if w0.shape != (m,) or not np.isfinite(w0).all():
            raise OptionError(f"w0 must be a finite (m,) = ({m},) array of force densities (kN/m)")
        w_start = np.clip(w0[active], 0.0, np.inf if w_max is None else float(w_max))
    start_note = ""
    if start == "equilibrium" and x0 is None:
        try:
            pos = w_start[w_start > 0]
            floor = 1e-3 * float(np.median(pos)) if pos.size else load / length
            w_full = np.zeros(m)
            w_full[active] = np.maximum(w_start, floor)
            if w_max is not None:
                w_full[active] = np.minimum(w_full[active], float(w_max))
            if mode == "heights":
                w_full = balance_horizontal(mesh, w_full, target, fixed, w_max=w_max)
            x_eq = equilibrium_positions(mesh, w_full, target, fixed, loads,
                                         coords=(0, 1, 2) if mode == "all" else (2,))
            x_init, w_start = x_eq, w_full[active]
            x_init[~free] = target[~free]
            xi_init = (x_init - centre) / length
            start_note = " from the equilibrium start"
        except (np.linalg.LinAlgError, RuntimeError, ValueError) as exc:
            start_note = f" from the input (the equilibrium start failed: {exc})"
    # the unit of the w variables (kN/m): the median starting force density, so that the variables are O(1)
    wscale = float(np.median(w_start[w_start > 0])) if (w_start > 0).any() else load / length
    alpha = wscale * length / load  # scaled equilibrium: alpha * C_f^T diag(w) C xi = phi
    w_ub = np.inf if w_max is None else float(w_max) / wscale
    w_init = w_start / wscale

    # ---------------------------------------------------------------- the NLP (vectorised, sparse)
    import casadi as ca

    C = _incidence(ea, n)
    Cf = C[:, free].tocsc()
    Db = C[:, ~free] @ xi_hat[~free]  # (ma, 3) constant part of the edge vectors
    Cf_dm = ca.DM(Cf)
    CfT_dm = ca.DM(Cf.T.tocsc())
    wv = ca.SX.sym("w", ma)
    if mode == "all":
        xv = ca.SX.sym("x", nf, 3)
        Xf = xv
        pos_vars = ca.vec(xv)  # column-major: all x, then all y, then all z
        dev = xv - ca.DM(xi_hat[free])
        f = sum(float(c[k]) * ca.sumsqr(dev[:, k]) for k in range(3) if c[k] > 0)
        pos_init = xi_init[free].T.ravel()
        lbx_pos = np.full((3, nf), -np.inf)
        ubx_pos = np.full((3, nf), np.inf)
        if zlo is not None:
            lbx_pos[2] = (zlo[free] - centre[2]) / length
        if zhi is not None:
            ubx_pos[2] = (zhi[free] - centre[2]) / length
        lbx_pos, ubx_pos = lbx_pos.ravel(), ubx_pos.ravel()
    else:
        zv = ca.SX.sym("z", nf)
        Xf = ca.horzcat(ca.DM(xi_hat[free, :2]), zv)
        pos_vars = zv
        f = float(c[2]) * ca.sumsqr(zv - ca.DM(xi_hat[free, 2]))
        pos_init = xi_init[free, 2].copy()
        lbx_pos = np.full(nf, -np.inf) if zlo is None else (zlo[free] - centre[2]) / length
        ubx_pos = np.full(nf, np.inf) if zhi is None else (zhi[free] - centre[2]) / length
    if isinstance(f, (int, float)):
        f = ca.SX(float(f))
    edge_vec = ca.mtimes(Cf_dm, Xf) + ca.DM(Db)  # (ma, 3)
    forces = edge_vec * ca.repmat(alpha * wv, 1, 3)  # w_e (x_j - x_i)
    rhs = np.zeros((nf, 3))
    rhs[:, 2] = phi[free]
    G = ca.mtimes(CfT_dm, forces) - ca.DM(rhs)  # (nf, 3): C_f^T W C x - (0, 0, F)
    g = ca.vec(G)
    if not rows_kept.all():
        g = g[np.flatnonzero(rows_kept.T.ravel()).tolist()]
    nlp = {"x": ca.vertcat(pos_vars, wv), "f": f, "g": g}
    lbx = np.concatenate([lbx_pos, np.zeros(ma)])
    ubx = np.concatenate([ubx_pos, np.full(ma, w_ub)])
    v_init = np.concatenate([np.clip(pos_init, lbx_pos, ubx_pos), np.clip(w_init, 0.0, w_ub)])

    ipopt_opts = {
        "tol": float(tol),
        "constr_viol_tol": float(min(tol, 1e-11)),
        "acceptable_tol": float(max(tol, 1e-7)),
        "acceptable_constr_viol_tol": 1e-10,
        "acceptable_iter": 15,
        "max_iter": int(max_iter),
        "print_level": int(print_level),
        "sb": "yes",
        "linear_solver": "mumps",
        "bound_relax_factor": 0.0,
        "honor_original_bounds": "yes",
        "hessian_approximation": "exact",
        # deviations count in units of 1 % of the bounding-box diagonal: without this the barrier term
        # -mu sum log(w) outweighs the small objective and drives w up and the network flat (a poor local optimum)
        "obj_scaling_factor": OBJECTIVE_SCALE,
    }
    if warm:
        # A given start is meant to be close to the answer (e.g. the multiplicative update's result). No
        # multipliers come with it, so IPOPT's own least-squares multiplier estimate (warm_start_init_point
        # "no") beats its warm-start mode with zero multipliers; a small barrier parameter and small bound
        # pushes keep the point where it is (measured: 2-3 iterations from an exact optimum instead of 6-11).
        ipopt_opts.update({
            "warm_start_init_point": "no",
            "mu_init": 1e-8,
            "bound_push": 1e-8,
            "bound_frac": 1e-8,
            "slack_bound_push": 1e-8,
            "slack_bound_frac": 1e-8,
        })
    if ipopt_options:
        ipopt_opts.update(dict(ipopt_options))
    if time_limit is not None:  # what the set-up (least squares, symbolic problem) left of the budget
        ipopt_opts["max_wall_time"] = max(float(time_limit) - (time.perf_counter() - t_start), 1e-6)
    try:
        solver = ca.nlpsol("formfind_baseline", "ipopt", nlp,
                           {"ipopt": ipopt_opts, "print_time": False, "record_time": True, "verbose_init": False})
    except RuntimeError as exc:
        detail = str(exc).strip().splitlines()[-1]
        raise OptionError(f"IPOPT rejected its options ({detail}); check the names and types in "
                          f"ipopt_options") from None
    setup_note = ""
    if time_limit is not None and time.perf_counter() - t_start >= float(time_limit):
        setup_note = f" (the set-up alone used up the {float(time_limit):g} s time limit)"

    stats_extra = _sparsity_stats(solver, nf * (3 if mode == "all" else 1) + ma, int(rows_kept.sum()))
    status = "error"
    message_parts = []
    try:
        sol = solver(x0=v_init, lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
        v = np.asarray(sol["x"]).ravel()
        st = solver.stats()
        status = str(st.get("return_status", "unknown"))
        success = bool(st.get("success", False))
        message_parts.append(_STATUS_MESSAGES.get(status, f"IPOPT returned {status}") + start_note + setup_note)
    except RuntimeError as exc:  # evaluation errors, MUMPS failures: honest failure, start point returned
        st = {}
        try:
            st = solver.stats()
        except Exception:  # pragma: no cover - stats unavailable after a hard failure
            pass
        v = v_init.copy()
        success = False
        status = str(st.get("return_status", "error"))
        message_parts.append(f"IPOPT raised: {exc}".splitlines()[0])
    if not np.isfinite(v).all():
        v = v_init.copy()
        success = False
        message_parts.append("IPOPT returned non-finite values; the start point is returned")

    # ---------------------------------------------------------------- unscale
    npos = len(pos_init)
    x = target.copy()  # fixed vertices (and the plan in mode "heights") stay bit for bit
    if mode == "all":
        x[free] = v[:npos].reshape(3, nf).T * length + centre
    else:
        x[free, 2] = v[:npos] * length + centre[2]
    wa = np.clip(v[npos:], 0.0, w_ub) * wscale
    w = np.zeros(m)
    w[active] = wa
    target_rhs = np.zeros((n, 3))
    target_rhs[:, 2] = -loads
    res = residual_max_rel(x, w, edges, free, target_rhs)

    # ---------------------------------------------------------------- exact polish
    polished = False
    if not res <= RESIDUAL_TARGET:
        try:
            w_p = w
            if mode == "heights":
                w_p = balance_horizontal(mesh, w, x, fixed, w_max=w_max)
            x_p = equilibrium_positions(mesh, w_p, x, fixed, loads, coords=(0, 1, 2) if mode == "all" else (2,))
            res_p = residual_max_rel(x_p, w_p, edges, free, target_rhs)
            diagonal = mesh.bbox_diagonal
            moved = float(np.abs(x_p - mesh.vertices).max()) / diagonal if diagonal > 0 else 0.0
            if not (np.isfinite(x_p).all() and moved <= POLISH_MAX_MOVE):
                message_parts.append(f"polish rejected: the exact solve for positions with IPOPT's force densities "
                                     f"moves vertices {moved:.3g} diagonals from the input (no equilibrium near it "
                                     f"with these force densities), so the state is IPOPT's last iterate, "
                                     f"residual {res:.3g}")
            else:
                message_parts.append(f"polished: residual {res:.3g} after IPOPT, {res_p:.3g} after the exact "
                                     f"linear solve for {'x' if mode == 'all' else 'w (horizontal balance) and z'}")
                x, w, res, polished = x_p, w_p, res_p, True
        except (np.linalg.LinAlgError, RuntimeError, ValueError) as exc:
            message_parts.append(f"polish failed ({exc}); residual {res:.3g} left as IPOPT returned it")

    objective = float(sum(c[k] * np.sum((x[free, k] - target[free, k]) ** 2) for k in range(3)
                          if mode == "all" or k == 2))

    # ---------------------------------------------------------------- verdict
    problems = []
    if not success:
        problems.append(f"IPOPT status {status}")
    if not res <= RESIDUAL_TARGET:
        problems.append(f"residual_max_rel {res:.3g} > {RESIDUAL_TARGET:g}")
    wmin = float(w[active].min()) if ma else 0.0
    if wmin < -NEGATIVE_WEIGHT_TOL:
        problems.append(f"min force density {wmin:.3g} < 0 (tension)")
    if w_max is not None and ma and float(w[active].max()) > float(w_max) + BOUND_TOL:
        problems.append(f"max force density {float(w[active].max()):.17g} > w_max {w_max}")
    if zhi is not None and (x[free, 2] > zhi[free] + BOUND_TOL).any():
        problems.append(f"z_max violated by {float((x[free, 2] - zhi[free]).max()):.3g} m")
    if zlo is not None and (x[free, 2] < zlo[free] - BOUND_TOL).any():
        problems.append(f"z_min violated by {float((zlo[free] - x[free, 2]).max()):.3g} m")
    converged = not problems
    if problems:
        message_parts.append("not converged: " + "; ".join(problems))

    stats = _json_stats(st)
    stats.update(stats_extra)
    stats.update({"length_scale": length, "load_scale": load, "weight_scale": wscale,
                  "objective_scale": OBJECTIVE_SCALE, "warm_start": warm, "start": "given" if x0 is not None else start,
                  "n_free": nf, "n_active_edges": ma,
                  "ipopt_options": {k: (float(v_) if isinstance(v_, float) else v_) for k, v_ in ipopt_opts.items()}})
    return BaselineOutcome(
        vertices=x, weights=w, converged=converged, status=status, message="; ".join(message_parts),
        iterations=max(int(st.get("iter_count", 0)), 0), time_s=time.perf_counter() - t_start,
        solver_time_s=float(st.get("t_wall_total", 0.0)), ipopt_stats=stats, residual_max_rel=float(res),
        objective=objective, polished=polished, mode=mode)


def _sparsity_stats(solver, nx: int, ng: int) -> dict:
    """nnz of the constraint Jacobian and of the Lagrangian Hessian (upper triangle) that IPOPT factorises."""
    out = {"n_variables": int(nx), "n_constraints": int(ng),
           "dense_jac_g": int(nx) * int(ng), "dense_hess_lag_triu": int(nx) * (int(nx) + 1) // 2}
    try:
        out["nnz_jac_g"] = int(solver.get_function("nlp_jac_g").sparsity_out(1).nnz())
        out["nnz_hess_lag"] = int(solver.get_function("nlp_hess_l").sparsity_out(0).nnz())
    except Exception:  # pragma: no cover - CasADi versions without these names
        pass
    return out


def _json_stats(st: dict) -> dict:
    """Scalar CasADi stats plus a compact per-iteration history, all JSON-serialisable."""
    out = {}
    for k, v in st.items():
        if isinstance(v, (bool, np.bool_)):
            out[k] = bool(v)
        elif isinstance(v, (int, np.integer)):
            out[k] = int(v)
        elif isinstance(v, (float, np.floating)):
            out[k] = float(v)
        elif isinstance(v, str):
            out[k] = v
    it = st.get("iterations")
    if isinstance(it, dict):
        out["history"] = {key: [float(a) for a in it[key]] for key in ("obj", "inf_pr", "inf_du", "mu")
                          if key in it}
    return out
