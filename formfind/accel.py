"""The multiplicative update (eq. 8) as a fixed-point iteration on log-weights, plain or accelerated.

Let ``u = log w`` on the active edges. One *evaluation* solves the weighted Laplace system for ``w = exp(u)``
(eq. 4 / eq. 12) and returns the exact pair ``(x, w_used)`` — ``w_used`` may differ from ``exp(u)`` by the
uniform scale of Algorithm 1, line 5, or the thrust scale — plus the log length ratios
``f = log(|e(x)| / |ê|)``. The update of eq. 8 is the map

    G(u) = max(log w_used + f, u_floor),    u_floor = log(max w_used) + log(weight_floor)

The floor keeps vanishing weights (Section 3.3: the coarsening) from underflowing or making the system singular:
an edge at the floor whose length still asks for a smaller weight is at a bound, and its residual is 0.

Acceleration: Anderson (type II, memory ``m``) on ``G``, safeguarded — a step is accepted only if its fixed-point
residual ``|G(u) - u|`` is below ``SAFEGUARD_GROWTH`` times the previous one (Anderson's residual is not monotone,
so a strict decrease test rejects nearly every step on slow vaults); otherwise the memory is cleared and the plain step is taken
(one extra solve). Candidate steps are clipped to ``max_log_step`` per edge so no weight jumps by more than a
factor ``exp(max_log_step)``. Every accepted iterate is an exact equilibrium (it came out of a solve).

Stopping rule (CONTRACT.md): the remaining distance to the fixed point is estimated from the observed
contraction ``rho`` of the position changes, ``d_k rho / (1 - rho)`` (max-norm, relative to the input diagonal),
with ``rho`` the largest of the last few step ratios; the run converges when that estimate is ``<= tol``.
Accelerated steps do not contract at the plain rate, so an accelerated run that meets the test is *verified*:
it takes plain steps (at most ``VERIFY_STEPS``) and converges only if the distance estimated from the plain
steps' own contraction is ``<= tol``; otherwise it returns to accelerated steps. The positions alone can
mislead: a slow mode of the force densities (heavy weights creeping by a near-constant factor per step, e.g. at a
nearly straight free edge) moves them by less per step than the decaying fast mode, so a claim (plain or
verified) also needs the largest fixed-point residual over the heavy edges (above ``HEAVY_EDGE`` of the largest
force density) to have decreased over the last two iterations (:func:`_weights_settling`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .errors import NumericalBreakdown, OptionError

__all__ = ["IterationOptions", "Evaluation", "IterationOutcome", "iterate_weights", "ACCEL_METHODS"]

ACCEL_METHODS = ("anderson", "none")
SAFEGUARD_GROWTH = 3.0   # an accelerated step is rejected if it multiplies the fixed-point residual by more
STALL_ITERATIONS = 1000  # accelerated iterations without a new best residual before falling back to plain
ROUNDING_CHANGE = 64 * np.finfo(float).eps   # a relative step this small is rounding noise
VERIFY_STEPS = 8         # plain steps at most to verify an accelerated convergence claim


@dataclass(frozen=True)
class IterationOptions:
    """Options of the weight iteration (one default each).

    Parameters
    ----------
    tol : estimated remaining distance to the fixed point (relative to the bbox diagonal), default 1e-6.
    max_iters : cap on accepted iterations.
    accel : "anderson" (safeguarded Anderson acceleration on log-weights) or "none" (the plain eq. 8 update).
    memory : Anderson memory (number of previous steps).
    weight_floor : weights are kept >= weight_floor * max(w) (no underflow; such edges are vanishing).
    max_log_step : largest change of a log-weight in one accelerated step.
    time_limit : seconds, or None.
    record_iterates : keep the positions of every accepted iterate (for figures and the viewer).
    detect_divergence : thrust networks: refuse a convergence claim while force densities still grow, and stop
        when the largest force density exceeds 1e13 times the median (no equilibrium with finite forces).
    """

    tol: float = 1e-6
    max_iters: int = 5000
    accel: str = "anderson"
    memory: int = 6
    weight_floor: float = 1e-15
    max_log_step: float = 4.0
    time_limit: float | None = None
    record_iterates: bool = False
    detect_divergence: bool = False

    def __post_init__(self):
        if not (np.isfinite(self.tol) and self.tol > 0):
            raise OptionError(f"tol must be a positive number, got {self.tol}")
        if int(self.max_iters) < 1:
            raise OptionError(f"max_iters must be >= 1, got {self.max_iters}")
        if self.accel not in ACCEL_METHODS:
            raise OptionError(f"unknown accel {self.accel!r}; choose one of {', '.join(ACCEL_METHODS)}")
        if int(self.memory) < 1:
            raise OptionError(f"memory must be >= 1, got {self.memory}")
        if not (0 < self.weight_floor < 1e-6):
            raise OptionError(f"weight_floor must be in (0, 1e-6), got {self.weight_floor}")


@dataclass
class Evaluation:
    """One exact solve: positions ``x`` (n, 3), the weights ``w`` (m_active,) they solved with, log ratios ``f``."""

    x: np.ndarray
    w: np.ndarray
    f: np.ndarray
    residual: float
    extra: dict = field(default_factory=dict)


@dataclass
class IterationOutcome:
    """Final evaluation and history of :func:`iterate_weights`."""

    evaluation: Evaluation
    converged: bool
    status: str
    message: str
    iterations: int
    evaluations: int
    rejected_steps: int
    history: dict
    iterates: list | None
    distance_estimate: float
    diverged_edges: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def _fixed_point_map(ev: Evaluation, floor: float):
    lw = np.log(ev.w)
    lfloor = float(lw.max()) + np.log(floor)
    return np.maximum(lw + ev.f, lfloor)


DRIFT_STEPS = 8           # an edge whose residual stayed negative this long is vanishing (Section 3.3)


def _push_drifting(candidate, u, r, drift, options):
    """Vanishing edges drift linearly to -inf in log space, which Anderson cannot extrapolate (their residual
    stays constant until they reach the floor). Edges that drifted for ``DRIFT_STEPS`` iterations and already
    weigh less than 1e-3 of the largest are moved down by ``max_log_step`` at once."""
    rel = candidate - candidate.max()
    mask = (drift >= DRIFT_STEPS) & (rel < np.log(1e-3))
    if not mask.any():
        return candidate
    out = candidate.copy()
    out[mask] = np.maximum(out[mask] - options.max_log_step, candidate.max() + np.log(options.weight_floor))
    return out


GROWTH_TOL = 1e-4      # a log-weight still rising by more than this per iteration has not settled
MAX_LOG_SPREAD = float(np.log(1e13))   # largest / median force density beyond this: diverging forces


GROWTH_WINDOW = 20

HEAVY_EDGE = 1e-3        # edges heavier than this (of the largest force density) must have settled for a claim
SETTLED_RESIDUAL = 1e-12  # a heavy-edge fixed-point residual this small counts as settled (rounding level)


def _weights_settling(heavy_residual: list) -> bool:
    """True when the largest fixed-point residual ``|G(u) - u|`` over the heavy edges (force density above
    ``HEAVY_EDGE`` of the largest) decreased over the last two iterations, or is at the rounding level.

    The distance estimate watches the positions only. A slow mode of the weights (heavy force densities
    creeping up or down by a nearly constant factor per iteration, e.g. near a free edge that is almost straight)
    moves the positions by less per step than the decaying fast mode, so the positions contract geometrically
    while the fixed point is still far; the residual of the heavy edges then stays flat or grows. Light edges
    are left out: a vanishing edge keeps a constant residual until it reaches the floor, and no longer matters.
    """
    if len(heavy_residual) < 3:
        return False
    a, b, c = heavy_residual[-3:]
    return c <= SETTLED_RESIDUAL or (c < b < a)


def _max_weight_growing(max_weight: list) -> bool:
    """True when the largest force density rose at every one of the last ``GROWTH_WINDOW`` iterations, by more
    than ``GROWTH_TOL`` per iteration on average (exponential growth: no finite fixed point)."""
    if len(max_weight) <= GROWTH_WINDOW:
        return False
    mw = np.asarray(max_weight[-GROWTH_WINDOW - 1:])
    return bool(np.all(np.diff(mw) > 0) and np.log(mw[-1] / mw[0]) / GROWTH_WINDOW > GROWTH_TOL)


def _growing_edges(u, r, options, heavier_than: float) -> np.ndarray:
    """Edges heavier than ``heavier_than`` times the largest force density whose log-weight still rises by
    more than ``GROWTH_TOL`` per iteration."""
    heavy = u > float(u.max()) + np.log(heavier_than)
    return np.flatnonzero(heavy & (r > GROWTH_TOL))


def iterate_weights(evaluate: Callable[[np.ndarray], Evaluation], u0: np.ndarray, diagonal: float,
                    options: IterationOptions, callback: Callable | None = None,
                    deviation: Callable[[np.ndarray], float] | None = None) -> IterationOutcome:
    """Run the (accelerated) multiplicative update from log-weights ``u0`` until the stopping rule holds.

    Parameters
    ----------
    evaluate : u (m_active,) -> :class:`Evaluation` (one factorisation and solve); may raise NumericalBreakdown.
    u0 : (m_active,) initial log-weights (``0`` for ``w = 1``).
    diagonal : input bounding-box diagonal (m), for the relative distances.
    options : :class:`IterationOptions`.
    callback : called as ``callback(info)`` after every accepted iterate with a dict (iteration, x, w,
        residual, change, distance); returning True stops the run (status "stopped").
    deviation : optional x -> relative deviation from the input, recorded in the history.
    """
    t_start = time.perf_counter()
    diag = diagonal if diagonal > 0 else 1.0
    hist = {k: [] for k in ("change", "distance", "residual", "fixed_point_residual", "min_weight",
                            "max_weight", "deviation", "time", "accelerated")}
    iterates = [] if options.record_iterates else None
    n_eval = 0
    rejected = 0

    def run(u):
        nonlocal n_eval
        n_eval += 1
        return evaluate(u)

    u = np.asarray(u0, dtype=np.float64).copy()
    try:
        ev = run(u)
    except NumericalBreakdown as exc:
        raise NumericalBreakdown(f"the first solve failed: {exc}", iteration=0) from None
    g = _fixed_point_map(ev, options.weight_floor)
    r = g - u
    rnorm = float(np.linalg.norm(r))
    mem_u, mem_g = [u.copy()], [g.copy()]
    ratios: list[float] = []
    prev_change = None
    status, message = "max_iters", ""
    converged = False
    dist = np.inf
    k = 0

    def record(ev, change, dist, rn, accelerated):
        hist["change"].append(change)
        hist["distance"].append(dist)
        hist["residual"].append(ev.residual)
        hist["fixed_point_residual"].append(rn)
        hist["min_weight"].append(float(ev.w.min()) if ev.w.size else 0.0)
        hist["max_weight"].append(float(ev.w.max()) if ev.w.size else 0.0)
        hist["deviation"].append(float(deviation(ev.x)) if deviation is not None else np.nan)
        hist["time"].append(time.perf_counter() - t_start)
        hist["accelerated"].append(bool(accelerated))
        if iterates is not None:
            iterates.append(ev.x.copy())

    record(ev, np.nan, np.inf, rnorm, False)
    if iterates is not None:
        pass
    drift = np.zeros(len(u), dtype=np.int64)
    prev_floored = np.zeros(len(u), dtype=bool)
    heavy_residual: list[float] = []
    best_rnorm, best_k, stalled_at = rnorm, 0, None
    diverged_edges = np.zeros(0, dtype=np.int64)
    verifying = 0          # > 0: plain steps taken to verify an accelerated convergence claim
    plain_ratios: list[float] = []
    accel_on = options.accel == "anderson"
    while k < options.max_iters:
        if options.time_limit is not None and time.perf_counter() - t_start > options.time_limit:
            status, message = "time_limit", f"stopped at the time limit of {options.time_limit} s"
            break
        candidate, accelerated = g, False
        if accel_on and verifying == 0 and len(mem_u) >= 2:
            U = np.asarray(mem_u)   # (k, m) rows: iterates; small k, so the stack is cheap
            Gm = np.asarray(mem_g)
            dG = np.diff(Gm, axis=0)
            dR = dG - np.diff(U, axis=0)
            # least squares min |r - dR^T gamma| through the small Gram matrix (k-1 x k-1), Tikhonov-regularised
            # least squares min |r - dR^T gamma| over the edges above the floor (floored edges sit at a bound)
            alive = u > float(u.max()) + np.log(options.weight_floor) + 1e-9
            if alive.all():   # the common case: no masked copy of the history
                gamma, *_ = np.linalg.lstsq(dR.T, r, rcond=1e-10)
            else:
                gamma, *_ = np.linalg.lstsq(dR[:, alive].T, r[alive], rcond=1e-10)
            cand = g - gamma @ dG
            if np.isfinite(cand).all():
                step = np.clip(cand - u, -options.max_log_step, options.max_log_step)
                cand = u + step
                lfloor = float(cand.max()) + np.log(options.weight_floor)
                candidate, accelerated = np.maximum(cand, lfloor), True
        pushed = False
        if accel_on and verifying == 0:
            pushed_candidate = _push_drifting(candidate, u, r, drift, options)
            pushed = pushed_candidate is not candidate
            candidate = pushed_candidate
        try:
            ev_new = run(candidate)
            g_new = _fixed_point_map(ev_new, options.weight_floor)
            r_new = g_new - candidate
            rn_new = float(np.linalg.norm(r_new))
            ok = (not accelerated) or rn_new < SAFEGUARD_GROWTH * rnorm
        except NumericalBreakdown as exc:
            if not accelerated:
                status, message = "breakdown", f"numerical breakdown at iteration {k + 1}: {exc}"
                break
            ok = False
        if not ok:
            rejected += 1
            mem_u, mem_g = [u.copy()], [g.copy()]
            candidate = g
            try:
                ev_new = run(candidate)
            except NumericalBreakdown as exc:
                status, message = "breakdown", f"numerical breakdown at iteration {k + 1}: {exc}"
                break
            g_new = _fixed_point_map(ev_new, options.weight_floor)
            r_new = g_new - candidate
            rn_new = float(np.linalg.norm(r_new))
            accelerated = False
        k += 1
        if accel_on:
            if rn_new < best_rnorm * (1.0 - 1e-3):
                best_rnorm, best_k = rn_new, k
            elif k - best_k > STALL_ITERATIONS:
                # Anderson stopped reducing the fixed-point residual: fall back to the plain update for good
                accel_on, verifying, stalled_at = False, 0, k
                ratios = []
        change = float(np.abs(ev_new.x - ev.x).max() / diag)
        ratio = change / prev_change if (prev_change is not None and prev_change > 0) else None
        if ratio is not None:
            ratios.append(ratio)
        prev_change = change
        # drift counter: consecutive iterations with a clearly negative residual (edge shrinking away)
        drift = np.where(r_new < -1e-3, drift + 1, 0)
        u, g, r, rnorm, ev = candidate, g_new, r_new, rn_new, ev_new
        floored = u <= float(u.max()) + np.log(options.weight_floor) + 1e-9
        if pushed or not np.array_equal(floored, prev_floored):
            # the map changed where the floor binds (or edges were pushed): old secants no longer describe it
            mem_u, mem_g = [], []
        prev_floored = floored
        mem_u.append(u.copy())
        mem_g.append(g.copy())
        if len(mem_u) > options.memory + 1:
            mem_u.pop(0)
            mem_g.pop(0)
        if change <= ROUNDING_CHANGE:
            # steps at the rounding level: the ratio of two rounding errors says nothing about contraction
            dist = 100.0 * change
        elif not accel_on:
            if len(ratios) >= 2:
                rho = max(ratios[-3:])
                dist = change * rho / (1.0 - rho) if rho < 1.0 else np.inf
            else:
                dist = np.inf
        elif verifying:
            # contraction of the plain map, observed on consecutive plain steps only
            if ratio is not None and verifying >= 2:
                plain_ratios.append(ratio)
            if len(plain_ratios) >= 2:
                rho = max(plain_ratios[-2:])
                dist = change * rho / (1.0 - rho) if rho < 1.0 else np.inf
            else:
                dist = np.inf
        else:
            if len(ratios) >= 2:
                rho = max(ratios[-3:])
                dist = change * rho / (1.0 - rho) if rho < 1.0 else np.inf
            else:
                dist = np.inf
        record(ev, change, dist, rnorm, accelerated)
        heavy = u > float(u.max()) + np.log(HEAVY_EDGE)
        heavy_residual.append(float(np.abs(r[heavy]).max()) if heavy.any() else 0.0)
        weights_settling = _weights_settling(heavy_residual)
        if callback is not None:
            stop = callback({"iteration": k, "x": ev.x, "w": ev.w, "residual": ev.residual, "change": change,
                             "distance": dist})
            if stop:
                status, message = "stopped", f"stopped by the callback at iteration {k}"
                break
        if change <= ROUNDING_CHANGE and dist <= options.tol and k >= 2:
            converged, status = True, "converged"
        elif accel_on and verifying:
            verifying += 1
            settled = len(plain_ratios) >= 3 and abs(plain_ratios[-1] - plain_ratios[-2]) <= 0.05 * plain_ratios[-1]
            if (len(plain_ratios) >= 2 and dist <= options.tol and (settled or verifying > VERIFY_STEPS)
                    and weights_settling):
                converged, status = True, "converged"
            elif settled or verifying > VERIFY_STEPS:
                verifying = 0          # the claim did not hold: back to accelerated steps
                plain_ratios = []
        elif dist <= options.tol and k >= 2:
            if accel_on:
                verifying = 1          # verify with plain steps before claiming convergence
                plain_ratios = []
            elif weights_settling:
                converged, status = True, "converged"
        if converged and options.detect_divergence:
            if _max_weight_growing(hist["max_weight"]):
                # the positions settled but the largest force densities keep growing: there is no fixed point
                # with finite forces (e.g. a straight free edge between supports, a flat arch)
                converged, status = False, "diverged"
                diverged_edges = _growing_edges(u, r, options, heavier_than=1e-2)
                message = (f"no equilibrium with finite forces: the largest force density keeps growing "
                           f"(x{hist['max_weight'][-1] / hist['max_weight'][-GROWTH_WINDOW - 1]:.4g} over the last "
                           f"{GROWTH_WINDOW} iterations) while the positions settle; the supports cannot carry the "
                           f"load compression-only near this shape (add supports, or give a rise)")
                break
            if _growing_edges(u, r, options, heavier_than=1e-6).size:
                # force densities still redistributing although the positions barely move: not there yet
                converged, status = False, "max_iters"
                verifying, plain_ratios = 0, []
        if converged:
            message = (f"converged in {k} iterations: estimated distance to the fixed point {dist:.3g} "
                       f"<= tol {options.tol:g}")
            break
        spread = float(u.max() - np.median(u))
        if options.detect_divergence and spread > MAX_LOG_SPREAD and _max_weight_growing(hist["max_weight"]):
            status = "diverged"
            diverged_edges = np.flatnonzero(u > float(u.max()) - 1.0)
            message = (f"no equilibrium with finite forces: at iteration {k} the largest force density is "
                       f"{np.exp(spread):.3g} times the median and still growing ({diverged_edges.size} edges); "
                       f"the supports cannot carry the load compression-only near this shape (add supports, "
                       f"or give a rise)")
            break
    if status == "max_iters":
        message = (f"did not converge in {k} iterations: estimated distance to the fixed point {dist:.3g} > tol "
                   f"{options.tol:g}; raise --max-iters or loosen --tol")
    if stalled_at is not None:
        message += (f" (Anderson acceleration stagnated and was switched off at iteration {stalled_at}; "
                    f"plain steps after that)")
    history = {key: np.asarray(val) for key, val in hist.items()}
    return IterationOutcome(ev, converged, status, message, k, n_eval, rejected, history, iterates, float(dist),
                            diverged_edges)
