"""Fixed-plan force densities: a convex QP with exact horizontal equilibrium (TNA's fixed form diagram).

With the plan ``p = (x, y)`` kept exactly, horizontal equilibrium at every free vertex ``i``

    sum_j w_ij (p_j - p_i) = 0                                          (2 equations per free vertex)

is LINEAR in the force densities ``w`` (compression ``w >= 0``, CONTRACT.md sign convention). The vertical
equation ``sum_j w_ij (z_j - z_i) = -F_i`` is linear in ``w`` too once the heights are fixed at the target, so

    minimise   || A_z(z_target) w + F ||^2 + ridge * s * ||w||^2
    subject to A_h w = 0,  w >= 0

is a convex QP (``s`` = mean squared column norm of ``A_z``, so ``ridge`` is relative; the strictly convex
ridge makes the minimiser unique, hence symmetric for symmetric input). Without target heights (a flat form
diagram with a given rise) the QP is the projection of the uniform force density onto the compression cone,
``minimise ||w - 1||^2`` s.t. ``A_h w = 0, w >= 0, sum w = m_active``; the caller's vertical solve then sets
the thrust scale from the rise.

Steps
-----
1. Feasibility LP (``scipy.optimize.linprog``, HiGHS): ``max sum u`` s.t. ``A_h w = 0, 0 <= u <= 1, u <= w,
   w >= 0``. Its optimum has ``u_e = 1`` exactly on the *maximal support* -- the edges that carry compression
   in some horizontal equilibrium of this plan. A free vertex with no such edge (outside the convex hull of its
   neighbours in plan, a corner of a free boundary, ...) cannot be held by compression: status
   ``"infeasible"``; the default (moving-plan) method is the way to go. Tension or a wrong shape is never
   returned.
2. The QP, scaled (plan and heights by the rms active edge length, loads by their mean), solved by a
   primal-dual active-set method started from the LP's support: each round is one sparse KKT solve on the
   variables off the bound (quasi-definite regularisation, ``scipy.sparse.linalg.splu``, iterative refinement
   against the unregularised KKT, so dependent equilibrium rows are harmless); variables that turn negative go
   to the bound, bound variables with a negative multiplier come off it. On smooth vaults the start is already
   optimal (one round). If it does not settle within 15 rounds, IPOPT (interior point), casadi's OSQP and then
   casadi's HiGHS QP give the support, and the same KKT solves polish it (see :func:`_solve_qp`).
3. Every accepted solution is KKT-certified at round-off (primal ``w >= 0``, bound multipliers ``>= 0``, the
   equality rows), hence the unique global optimum (or IPOPT's own optimum to 1e-12 where the equations are
   too nearly dependent for the active set, its rows checked vertex by vertex); the horizontal defect is at
   round-off (``~1e-16`` relative), which the vertical solve and the CONTRACT residual (``<= 1e-9``) need -- a
   first-order QP solver alone leaves ``~1e-6``.
4. Stranded vertices. A free vertex whose incident weights all vanish (``< 1e-12 max w``) would make the
   vertical system singular. If it carries load the fixed plan cannot hold it at the target heights:
   ``"infeasible"``. If it carries no load, the weights are floored by adding ``1e-12 max(w) / max(w_lp)``
   times the (polished, exactly equilibrated) maximal-support LP solution ``w_lp`` -- every edge that can carry
   compression then carries at least a trace of it, and horizontal equilibrium stays exact because the floor
   is itself an equilibrium. The floored edges are listed in ``info["floored_edges"]``.

``zero_edges`` lists the active edges with ``w < 1e-12 max w`` in the QP solution (e.g. the inward edge at a
free vertex on a straight free edge). Inactive edges (both ends supported) get ``w = 0`` and are not listed.
"""
from __future__ import annotations

import contextlib
import os
import sys
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.optimize import linprog

from .metrics import active_edge_mask

__all__ = ["fixed_plan_weights"]

ZERO_RELATIVE = 1e-12
HIGHS_QP_ITERATIONS = 20000   # HiGHS's QP solver: at most this many iterations ...
HIGHS_QP_SECONDS = 60.0       # ... and seconds (it can cycle forever on ill-conditioned problems); IPOPT's too
IPOPT_QP_ITERATIONS = 500     # the interior point's iteration cap (hex.sss of the corpus: 0.06 s)
KKT_GMRES_CYCLES = 5          # GMRES restart cycles after the stationary refinement of a KKT solve stalls ...
KKT_GMRES_RESTART = 100       # ... each of this many iterations
EQUALITY_CERTIFIED = 1e-10    # a polished QP solution is certified only where |A w - b| <= this * |A| |w|
_SUGGEST = ("use the default method (moving plan: fixed_plan=False / no --fixed-plan), which moves the plan to a "
            "compression-only equilibrium")


# ----------------------------------------------------------------------------------------------------------------
# assembly
# ----------------------------------------------------------------------------------------------------------------

def _incidence_rows(edges_act, pos, values, n_free):
    """Sparse (n_free * k, m_a) matrix with rows ``sum_j w_ij v_e`` (``+v`` at end i, ``-v`` at end j).

    ``values`` is (m_a, k): per-edge vectors ``x_j - x_i`` (k components); rows are vertex-major
    (row = k * position + component). Only free ends get a row.
    """
    m_a, k = values.shape
    rows, cols, vals = [], [], []
    e_idx = np.arange(m_a)
    for end, sign in ((0, 1.0), (1, -1.0)):
        p = pos[edges_act[:, end]]
        ok = p >= 0
        for c in range(k):
            rows.append(k * p[ok] + c)
            cols.append(e_idx[ok])
            vals.append(sign * values[ok, c])
    A = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(k * n_free, m_a))
    A.sum_duplicates()
    return A


def _vertex_list(bad, show=10):
    """'free vertex 3' / 'free vertices 3, 7, 9 (3 in all)' / first ``show`` and a count."""
    bad = [int(b) for b in bad]
    if len(bad) == 1:
        return f"free vertex {bad[0]}"
    head = ", ".join(map(str, bad[:show])) + (", ..." if len(bad) > show else "")
    return f"free vertices {head} ({len(bad)} in all)"


# ----------------------------------------------------------------------------------------------------------------
# exact equality-constrained solves and the active-set polish
# ----------------------------------------------------------------------------------------------------------------

def _kkt_solve(H, g, A, b, delta=1e-10, max_refine=30, gmres=True):
    """Solve ``min 1/2 w'Hw + g'w  s.t. A w = b`` (H SPD) by one sparse KKT factorisation.

    The quasi-definite system ``[H A'; A -d I]`` (``d`` relative to the diagonal of H) is factorised once and
    used to refine against the exact KKT system, which converges also when rows of ``A`` are dependent
    (consistent). Where ``A`` has singular values near ``sqrt(d)`` the stationary refinement contracts only by
    ``d / (d + sigma^2)`` a step (a quad plan from the corpus, ``hex.sss``: smallest singular value 1.9e-6,
    horizontal defect 1e-6 after 30 steps); with ``gmres`` it then goes on as GMRES on the exact system with the
    same factorisation as preconditioner, which removes those few directions in a few dozen iterations (an
    inconsistent system, as the active set's trial supports can give, gains nothing from it). Returns
    ``(w, lam)`` with ``H w + g + A' lam = 0``.
    """
    nv, nc = H.shape[0], A.shape[0]
    if nc == 0:
        lu = spla.splu(sp.csc_matrix(H))
        w = lu.solve(-g)
        for _ in range(3):
            w = w + lu.solve(-g - H @ w)
        return w, np.zeros(0)
    d = delta * max(float(np.abs(H.diagonal()).max()), 1.0)
    K_exact = sp.bmat([[H, A.T], [A, None]], format="csc")
    K_reg = sp.bmat([[H, A.T], [A, -d * sp.eye(nc)]], format="csc")
    lu = spla.splu(K_reg, permc_spec="COLAMD")
    rhs = np.concatenate([-g, b])
    sol = np.zeros(nv + nc)
    scale = max(float(np.abs(rhs).max()), 1e-300)
    for _ in range(max_refine):
        r = rhs - K_exact @ sol
        if float(np.abs(r).max()) <= 1e-15 * scale:
            return sol[:nv], sol[nv:]
        sol = sol + lu.solve(r)
    if not gmres:
        return sol[:nv], sol[nv:]
    preconditioner = spla.LinearOperator(K_exact.shape, matvec=lu.solve, dtype=np.float64)
    for _ in range(KKT_GMRES_CYCLES):
        r = rhs - K_exact @ sol
        if float(np.abs(r).max()) <= 1e-15 * scale:
            break
        step, _info = spla.gmres(K_exact, r, M=preconditioner, rtol=1e-14, atol=0.0, restart=KKT_GMRES_RESTART,
                                 maxiter=1)
        if not np.isfinite(step).all():
            break
        sol = sol + step
    return sol[:nv], sol[nv:]


def _polish(H, g, A, b, w0, max_rounds=50, gmres=True):
    """Exact solution of ``min 1/2 w'Hw + g'w  s.t. A w = b, w >= 0`` from an approximate one.

    Primal-dual active-set iterations started from the support of ``w0``: solve the equality QP with the
    bounded variables at zero, move negative variables to the bound and variables with a negative bound
    multiplier off it (``gmres``: see :func:`_kkt_solve`). Returns ``(w, rounds, ok)``.
    """
    nv = H.shape[0]
    wmax = max(float(w0.max()), 1e-300)
    free = w0 > 1e-7 * wmax
    H = sp.csc_matrix(H)
    A = sp.csc_matrix(A)
    w = np.zeros(nv)
    if not free.any():
        free[:] = True
    for rounds in range(1, max_rounds + 1):
        idx = np.flatnonzero(free)
        As = A[:, idx]
        # drop structurally empty constraint rows (vertices whose every edge sits on the bound)
        nz = np.diff(sp.csr_matrix(As).indptr) > 0
        As = sp.csr_matrix(As)[nz]
        bs = b[nz]
        ws, lam_s = _kkt_solve(H[idx][:, idx], g[idx], As, bs, gmres=gmres)
        lam = np.zeros(A.shape[0])
        lam[nz] = lam_s
        w = np.zeros(nv)
        w[idx] = ws
        mu = H @ w + g + A.T @ lam  # bound multipliers (zero on the free set up to round-off)
        tol_w = 1e-12 * max(float(np.abs(ws).max()) if ws.size else 0.0, 1e-300)
        tol_mu = 1e-12 * max(float(np.abs(g).max()), float(np.abs(H @ w).max()), 1e-300)
        neg = free & (w < -tol_w)
        bad_mu = ~free & (mu < -tol_mu)
        if not neg.any() and not bad_mu.any():
            w[idx] = np.maximum(ws, 0.0)
            # certified only where the equality rows hold too: a reduced system the KKT solve could not meet
            # (rows that the bound variables leave inconsistent) is no optimum, however its signs look
            return w, rounds, _equality_holds(A, b, w)
        free = (free & ~neg) | bad_mu
        if not free.any():
            break
    return np.maximum(w, 0.0), max_rounds, False


def _equality_holds(A, b, w, per_row: bool = False) -> bool:
    """``|A w - b| <= EQUALITY_CERTIFIED * scale``: the scale of the terms, not of b (the horizontal rows have
    b = 0), the largest over all rows, or with ``per_row`` each row's own ``max(|b_i|, (|A| |w|)_i)`` (the
    CONTRACT.md residual's form: a vertex whose forces are small is held to its own scale)."""
    terms = abs(A) @ np.abs(w)
    if per_row:
        scale = np.maximum(np.abs(b), terms)
        return bool(np.all(np.abs(A @ w - b) <= EQUALITY_CERTIFIED * scale + 1e-300))
    scale = max(float(np.abs(b).max()) if b.size else 0.0, float(terms.max()), 1e-300)
    return float(np.abs(A @ w - b).max()) <= EQUALITY_CERTIFIED * scale


@contextlib.contextmanager
def _c_stdout_silenced():
    """File descriptor 1 pointed at the null device for the duration (what compiled solvers print with printf,
    which ``sys.stdout`` redirection does not catch); Python's own buffer is flushed first."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError, AttributeError):     # no real stdout (embedded interpreters): nothing to guard
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _qp_casadi(name, H, g, A, b, w_start):
    """The QP ``min 1/2 w'Hw + g'w, A w = b, w >= 0`` by a casadi conic plugin. Returns ``(w, iterations, ok)``
    (``w`` None where the plugin is not installed)."""
    import casadi

    def dm(M):
        M = sp.csc_matrix(M, copy=True)
        M.sum_duplicates()
        M.sort_indices()
        return casadi.DM(M)

    # HiGHS's QP solver can cycle forever on ill-conditioned problems (a flat grid perturbed by 1e-8 with a degree-3
    # vertex on a nearly straight chain: no end, "dimension mismatch" printed millions of times; HiGHS issues
    # #1000, #1583, #2489), so it gets an iteration and a time limit
    opts = {"ipopt": {"nlpsol": "ipopt", "nlpsol_options": {"ipopt.print_level": 0, "ipopt.sb": "yes",
                                                             "print_time": False, "ipopt.tol": 1e-12,
                                                             "ipopt.max_iter": IPOPT_QP_ITERATIONS,
                                                             "ipopt.max_cpu_time": HIGHS_QP_SECONDS,
                                                             # w >= 0 exactly, not relaxed by 1e-8
                                                             "ipopt.bound_relax_factor": 0.0,
                                                             "ipopt.honor_original_bounds": "yes"}},
            "osqp": {"osqp": {"verbose": False, "eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 100000,
                              "polish": True}, "warm_start_primal": True},
            "highs": {"highs": {"output_flag": False, "primal_feasibility_tolerance": 1e-10,
                                "dual_feasibility_tolerance": 1e-10, "qp_iteration_limit": HIGHS_QP_ITERATIONS,
                                "time_limit": HIGHS_QP_SECONDS}}}[name]
    plugin = "nlpsol" if name == "ipopt" else name
    if not casadi.has_conic(plugin):
        return None, 0, False
    Hc, Ac = dm(H), dm(A)
    solver = casadi.conic("fixedplan", plugin, {"h": Hc.sparsity(), "a": Ac.sparsity()},
                          dict(opts, error_on_fail=False))
    with _c_stdout_silenced():     # the solvers' own prints would land in the CLI's stdout (--json)
        r = solver(h=Hc, g=g, a=Ac, lba=b, uba=b, lbx=0.0, ubx=np.inf, x0=w_start)
    st = solver.stats()
    w = np.asarray(r["x"]).ravel()
    it = {"osqp": st.get("iter", -1), "ipopt": (st.get("solver_stats") or {}).get("iter_count", -1)}.get(
        name, st.get("qp_iteration_count", st.get("iter_count", -1)))
    return w, int(it if it is not None else -1), bool(st.get("success", False)) and bool(np.isfinite(w).all())


def _solve_qp(H, g, A, b, w_start):
    """Exact, KKT-certified solution of the strictly convex QP ``min 1/2 w'Hw + g'w, A w = b, w >= 0``.

    First the primal-dual active-set method started from ``w_start`` (one sparse KKT solve per round; on smooth
    vaults the start support is already optimal and one round suffices). If it does not settle in a few rounds,
    IPOPT (an interior point, through casadi's ``nlpsol`` conic: it finds the support where the plan's equations
    are nearly dependent and the active set cycles; ``hex.sss`` of the corpus: 0.06 s), then casadi's OSQP (ADMM)
    and HiGHS's QP solver (active set) provide the support (a solver that stopped short still gives one to try),
    polished exactly by the same KKT solves; last, the active set from ``w_start`` again, longer, with GMRES. A
    returned ``ok`` means the KKT conditions hold at round-off, equality rows included (the global optimum).
    Returns ``(w, solver, iterations, polish_rounds, ok)``.
    """
    # the first pass from the LP's support without GMRES: where it does not settle, its trial supports are often
    # inconsistent systems, and the interior point below finds the support faster than refining them
    w, rounds, ok = _polish(H, g, A, b, w_start, max_rounds=15, gmres=False)
    if ok:
        return w, "active-set (scipy splu KKT)", rounds, rounds, True
    best = (w, "active-set (scipy splu KKT)", rounds, rounds, False)
    for name in ("ipopt", "osqp", "highs"):
        try:
            w0, it, ok0 = _qp_casadi(name, H, g, A, b, w_start)
        except Exception:  # pragma: no cover - plugin failure: try the next one
            continue
        if w0 is None or not (np.isfinite(w0).all() and float(w0.max(initial=0.0)) > 0):
            continue       # not installed, or nothing to polish (HiGHS returns zeros where it gives up)
        w_pos = np.maximum(w0, 0.0)       # IPOPT keeps w >= 0 (bound_relax_factor 0) up to round-off
        w, rounds, ok = _polish(H, g, A, b, w_pos)
        label = f"{name} (casadi{'' if ok0 else ', stopped short'}) + active-set polish"
        if ok:
            return w, label, it, rounds, True
        best = (w, label, it, rounds, False)
        if name == "ipopt" and ok0 and _equality_holds(A, b, w_pos, per_row=True):
            # the active set cannot polish where the plan's equations are dependent to ~1e-8 (a grid perturbed by
            # 1e-8: every trial support is an inconsistent system), but the interior point's own point is optimal
            # to its tolerance, on the bounds exactly and on the equality rows at round-off: accepted as it is
            return w_pos, "ipopt (casadi, interior point to 1e-12)", it, 0, True
    # last: the active set from the LP's support again, longer and with GMRES in its KKT solves
    w, rounds, ok = _polish(H, g, A, b, w_start, max_rounds=50, gmres=True)
    if ok:
        return w, "active-set (scipy splu KKT + GMRES)", rounds, rounds, True
    return best


# ----------------------------------------------------------------------------------------------------------------
# the public function
# ----------------------------------------------------------------------------------------------------------------

def _maximal_support(A_h, m_a, n, free, ea, nf, info):
    """The feasibility LP of :func:`fixed_plan_weights`: the maximal compression-only support of the plan's
    horizontal equilibrium ``A_h`` (2 n_free, m_active) and its exact equilibrium (the floor), ``(can, w_lp,
    None)``; or ``(None, None, message)`` where the plan admits no compression-only equilibrium. Fills ``info``'s
    LP fields. It does not depend on the loads."""
    # ---- 1. feasibility LP: maximal compression support
    t_lp = time.perf_counter()
    Z = sp.csr_matrix((A_h.shape[0], m_a))
    I = sp.eye(m_a, format="csr")
    lp = linprog(np.concatenate([np.zeros(m_a), -np.ones(m_a)]),
                 A_ub=sp.hstack([-I, I], format="csr"), b_ub=np.zeros(m_a),
                 A_eq=sp.hstack([A_h, Z], format="csr"), b_eq=np.zeros(A_h.shape[0]),
                 bounds=[(0, None)] * m_a + [(0, 1)] * m_a, method="highs")
    info["lp_time_s"] = time.perf_counter() - t_lp
    if lp.status != 0:
        return None, None, f"the feasibility LP failed ({lp.message}); " + _SUGGEST
    info["lp_iterations"] = int(getattr(lp, "nit", 0))
    can = lp.x[m_a:] > 0.5  # u_e = 1 exactly on the maximal support
    info["lp_support"] = int(can.sum())
    held_by = np.zeros(n, dtype=bool)
    held_by[ea[can, 0]] = True
    held_by[ea[can, 1]] = True
    stranded = free & ~held_by
    if stranded.any():
        bad = np.flatnonzero(stranded)
        info["unheld_vertices"] = bad.tolist()
        if m_a < 2 * nf and not can.any():
            why = (f"the plan has {m_a} active edges for the {2 * nf} horizontal equations of its {nf} free "
                   f"vertices, fewer than 2 edges per free vertex as in a plan of hexagons, and no compression-only "
                   f"self-stress at all")
        else:
            why = ("no compression-only self-stress of the plan reaches them: e.g. a vertex outside the convex hull "
                   "of its neighbours, such as a reflex or corner vertex of a free edge")
        return None, None, (f"no compression-only equilibrium on this fixed plan: {_vertex_list(bad)} "
                            f"cannot be held by compression-only force densities in this plan ({why}); " + _SUGGEST)
    # exact maximal-support equilibrium (used as the floor)
    w_lp, _, _ = _polish(sp.eye(m_a, format="csc"), -lp.x[:m_a], A_h, np.zeros(A_h.shape[0]),
                         np.where(can, lp.x[:m_a], 0.0))
    return can, w_lp, None


def fixed_plan_weights(mesh, supported, loads, target_z=None, ridge: float = 1e-8, start: dict | None = None) -> dict:
    """Compression-only force densities that hold the input plan exactly (convex QP, see module docstring).

    Parameters
    ----------
    mesh : PolygonMesh (plan from ``vertices[:, :2]``).
    supported : (n,) bool, supported vertices (unreferenced vertices are inert, never free).
    loads : (n,) downward loads (kN) at the free vertices (``>= 0``).
    target_z : (n,) target heights (m), or None for a flat form diagram (uniform force density projection).
    ridge : relative weight of the ridge ``||w||^2`` (uniqueness, symmetry).
    start : the dict an earlier call returned (status "ok") for the same mesh, supports, target heights and ridge,
        under other loads (``update_loads``: the loads of the newest heights): its feasibility LP, which does not
        depend on the loads (the plan's horizontal equilibrium), is reused and its QP solution starts the active
        set. The QP is strictly convex, so the optimum is the same as from a cold start (the pavilion vault with
        noise at 300 vertices: 12 re-solves, 3.7 s cold, where the active set from the LP's support cycles and IPOPT
        finishes each).

    Returns
    -------
    dict
        ``status`` ("ok"; "infeasible": the plan admits no compression-only equilibrium; "failed": the QP's
        solvers could not certify an optimum), ``message``, ``weights`` (m,) force densities (kN/m for a target,
        dimensionless with ``sum = m_active`` without one; ``>= 0``; 0 on inactive edges), ``zero_edges``
        (active edges with ``w < 1e-12 max w``), ``info`` (solver, iterations, time_s, horizontal_defect_max
        (relative, CONTRACT residual form), horizontal_defect_abs, vertical_defect (``||A_z w + F|| / ||F||``
        at the target heights, None without target), lp_support, floored_edges, polish_rounds, ...).
    """
    t0 = time.perf_counter()
    V = np.asarray(mesh.vertices, dtype=np.float64)
    n, m = mesh.n_vertices, mesh.n_edges
    edges = np.asarray(mesh.edges, dtype=np.int64)
    supported = np.asarray(supported, dtype=bool).reshape(n)
    loads = np.asarray(loads, dtype=np.float64).reshape(n)
    held = supported | ~mesh.referenced
    free = ~held
    free_idx = np.flatnonzero(free)
    nf = len(free_idx)
    pos = -np.ones(n, dtype=np.int64)
    pos[free_idx] = np.arange(nf)
    active = active_edge_mask(edges, held)
    act_idx = np.flatnonzero(active)
    ea = edges[act_idx]
    m_a = len(act_idx)
    info = {"solver": None, "iterations": 0, "time_s": 0.0, "horizontal_defect_max": None,
            "horizontal_defect_abs": None, "vertical_defect": None, "n_active": int(m_a), "n_free": int(nf)}

    def result(status, message, w_full=None, zero=()):
        info["time_s"] = time.perf_counter() - t0
        return {"status": status, "message": message,
                "weights": np.zeros(m) if w_full is None else w_full, "zero_edges": [int(e) for e in zero],
                "info": info}

    if nf == 0 or m_a == 0:
        return result("infeasible", "no free vertex or no active edge: nothing for the fixed-plan QP to hold")

    # ---- scaling: lengths by the rms active plan edge length, loads by their mean over free vertices
    d = V[ea[:, 1]] - V[ea[:, 0]]
    plan_len = np.linalg.norm(d[:, :2], axis=1)
    L = float(np.sqrt(np.mean(plan_len ** 2)))
    if not L > 0:
        return result("infeasible", "every active edge is vertical (zero plan length): the plan cannot carry a "
                                    "horizontal equilibrium; " + _SUGGEST)
    Fs = float(loads[free_idx].mean())
    Fs = Fs if Fs > 0 else 1.0
    A_h = _incidence_rows(ea, pos, d[:, :2] / L, nf)  # (2 nf, m_a)
    warm = start.get("_start") if isinstance(start, dict) else None
    if warm is not None and not np.array_equal(warm["plan"], d[:, :2]):
        warm = None        # another plan (or network): start cold
    if warm is not None:
        can, w_lp = warm["can"], warm["w_lp"]
        info.update(lp_time_s=0.0, lp_iterations=0, lp_support=int(can.sum()), lp_reused=True)
    else:
        can, w_lp, refusal = _maximal_support(A_h, m_a, n, free, ea, nf, info)
        if refusal is not None:
            return result("infeasible", refusal)

    # ---- 2. the QP (scaled)
    if target_z is not None:
        tz = np.asarray(target_z, dtype=np.float64).reshape(n)
        dz = (tz[ea[:, 1]] - tz[ea[:, 0]]) / L
        A_z = _incidence_rows(ea, pos, dz[:, None], nf)  # (nf, m_a)
        s = float(A_z.multiply(A_z).sum()) / m_a
    else:
        A_z, s = None, 0.0
    has_target = A_z is not None and s > 0
    if has_target:
        Ft = loads[free_idx] / Fs
        H = 2.0 * (A_z.T @ A_z + ridge * s * sp.eye(m_a))
        g = 2.0 * (A_z.T @ Ft)
        A = sp.csr_matrix(A_h)
        b = np.zeros(A.shape[0])
        w_start = w_lp / max(float(w_lp.max()), 1e-300)
        if warm is not None and warm["has_target"]:
            w_start = warm["w_scaled"] * (warm["scale_load"] / Fs)    # the earlier optimum, in this scaling
        mode = "target"
    else:
        H = 2.0 * sp.eye(m_a, format="csc")
        g = -2.0 * np.ones(m_a)
        A = sp.vstack([A_h, sp.csr_matrix(np.ones((1, m_a)))], format="csr")
        b = np.concatenate([np.zeros(A_h.shape[0]), [float(m_a)]])
        w_start = w_lp * (m_a / max(float(w_lp.sum()), 1e-300))
        if warm is not None and not warm["has_target"]:
            w_start = warm["w_scaled"]      # no loads in this QP: the earlier optimum is this one
        mode = "uniform"
    H = sp.csc_matrix(H)
    w_s, solver, iters, rounds, ok_pol = _solve_qp(H, g, A, b, w_start)
    warm_next = {"plan": d[:, :2], "can": can, "w_lp": w_lp, "w_scaled": w_s, "scale_load": Fs,
                 "has_target": has_target}
    info.update(solver=solver, iterations=iters, polish_rounds=rounds, kkt_certified=ok_pol, mode=mode,
                ridge=float(ridge), scale_length=L, scale_load=Fs)
    if not ok_pol:
        return result("failed", "the fixed-plan QP did not reach a KKT-certified optimum (active-set, IPOPT, OSQP "
                                "and HiGHS failed); " + _SUGGEST)
    wmax = float(w_s.max()) if m_a else 0.0
    if not wmax > 0:
        return result("infeasible",
                      "no compression-only force densities reduce the vertical defect at the target heights "
                      "(does the input rise above its supports?); " + _SUGGEST)
    zero = w_s < ZERO_RELATIVE * wmax

    # ---- 4. stranded vertices in the QP solution
    strong = ~zero
    touched = np.zeros(n, dtype=bool)
    touched[ea[strong, 0]] = True
    touched[ea[strong, 1]] = True
    loose = free & ~touched
    floored = []
    if loose.any():
        loaded = loose & (loads > 0)
        if loaded.any():
            bad = np.flatnonzero(loaded)
            info["unheld_vertices"] = bad.tolist()
            return result("infeasible",
                          f"no compression-only equilibrium on this fixed plan at the target heights: loaded "
                          f"{_vertex_list(bad)} left without force (the plan allows compression there only "
                          f"along edges whose target heights give no lift); " + _SUGGEST)
        w_floor = ZERO_RELATIVE * wmax * w_lp / max(float(w_lp.max()), 1e-300)
        floored = np.flatnonzero(zero & (w_floor > 0)).tolist()
        w_s = w_s + w_floor
        info["floored_edges"] = [int(act_idx[k]) for k in floored]
        info["floored_vertices"] = np.flatnonzero(loose).tolist()

    # ---- unscale, report
    w_act = w_s * (Fs / L) if has_target else w_s
    w_full = np.zeros(m)
    w_full[act_idx] = w_act
    A_h_raw = _incidence_rows(ea, pos, d[:, :2], nf)
    hres = (A_h_raw @ w_act).reshape(nf, 2)
    habs = np.linalg.norm(hres, axis=1)
    ssum = np.zeros(n)
    mag = w_act * plan_len
    np.add.at(ssum, ea[:, 0], mag)
    np.add.at(ssum, ea[:, 1], mag)
    ssum = ssum[free_idx]
    with np.errstate(divide="ignore", invalid="ignore"):
        hrel = np.where(ssum > 0, habs / np.where(ssum > 0, ssum, 1.0), np.where(habs > 0, np.inf, 0.0))
    info["horizontal_defect_max"] = float(hrel.max()) if nf else 0.0
    info["horizontal_defect_abs"] = float(habs.max()) if nf else 0.0
    if has_target:
        vres = A_z @ w_s * Fs + loads[free_idx]
        fn = float(np.linalg.norm(loads[free_idx]))
        info["vertical_defect"] = float(np.linalg.norm(vres) / fn) if fn > 0 else float(np.linalg.norm(vres))
        info["vertical_defect_max_kN"] = float(np.abs(vres).max())
    info["min_weight"] = float(w_act.min())
    info["max_weight"] = float(w_act.max())
    zero_edges = act_idx[zero]
    msg = (f"fixed plan: {m_a} active edges, {len(zero_edges)} without force, horizontal defect "
           f"{info['horizontal_defect_max']:.1e} (QP by {solver}, {iters} iterations, {rounds} polish rounds)")
    out = result("ok", msg, w_full, zero_edges)
    out["_start"] = warm_next      # for a re-solve under other loads (``start``); not part of the report
    return out
