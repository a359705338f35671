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
with ``rho`` the largest of the last few step ratios of the positions *and* of the heavy edges' largest
fixed-point residual (:func:`_heavy_ratio`: a slow mode of the force densities shows in the residual's ratio
before it shows in the positions' steps); the run converges when that estimate is ``<= tol``.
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

from .errors import FormfindWarning, NumericalBreakdown, OptionError
from .options import did_you_mean, positive_number, whole_number

__all__ = ["IterationOptions", "Evaluation", "IterationOutcome", "iterate_weights", "AndersonMemory", "ACCEL_METHODS"]

ACCEL_METHODS = ("auto", "anderson", "newton", "none")
NEWTON_AUTO_MAX_EDGES = 5000   # "auto": Newton-Krylov steps up to this many active edges, Anderson above
SAFEGUARD_GROWTH = 3.0   # an accelerated step is rejected if it multiplies the fixed-point residual by more
STALL_ITERATIONS = 1000  # accelerated iterations without a new best residual before falling back to plain
ROUNDING_CHANGE = 64 * np.finfo(float).eps   # a relative step this small is rounding noise
POLISH_STEPS = 50        # plain steps after a rescue (jump to the steady state) before accelerating again
VERIFY_STEPS = 8         # plain steps at most to verify an accelerated convergence claim
SMALL_STEP_SHARE = 1e-3  # accelerated steps this share of tol or less, twice in a row, are verified by plain steps
                         # once even where their own ratios (noise) give no distance estimate: a run resumed from a
                         # converged state took 24-30 such steps (changes ~1e-11, estimate inf) to claim
STALL_PROBE = 50         # plain steps after a stagnation before the steps still needed are predicted
TOL_BELOW_ROUNDING = 1e-15   # a tol below this warns: the positions' rounding (1e-16 of the diagonal, more after
                             # each solve) is about as large, and tol 1e-20 stalled after 1199 iterations (a 100-vertex
                             # vault; tol 1e-14 converged in 28-511 on three catalogue structures, 1e-15 in some)


def check_iteration_options(opts) -> None:
    """OptionError for an option of ``opts`` (IterationOptions, or the method options that build one) of the
    wrong kind: ``tol`` and ``time_limit`` (or None) positive numbers, ``max_iters`` and ``memory`` whole
    numbers >= 1, ``weight_floor`` in (0, 1e-6), ``accel`` one of :data:`ACCEL_METHODS`."""
    positive_number("tol", opts.tol)
    whole_number("max_iters", opts.max_iters)
    whole_number("memory", opts.memory)
    positive_number("time_limit", opts.time_limit, allow_none=True)
    positive_number("weight_floor", opts.weight_floor)
    if not opts.weight_floor < 1e-6:
        raise OptionError(f"weight_floor must be in (0, 1e-6), got {opts.weight_floor}")
    if opts.accel not in ACCEL_METHODS:
        raise OptionError(f"unknown accel {opts.accel!r}{did_you_mean(opts.accel, ACCEL_METHODS)}; "
                          f"choose one of {', '.join(ACCEL_METHODS)}")


@dataclass(frozen=True)
class IterationOptions:
    """Options of the weight iteration (one default each).

    Parameters
    ----------
    tol : estimated remaining distance to the fixed point (relative to the bbox diagonal), default 1e-6.
    max_iters : cap on accepted iterations.
    accel : "auto", "newton" (damped Newton-Krylov with Anderson fallback; needs ``Evaluation.extra["jvp"]``),
        "anderson" (safeguarded Anderson acceleration on log-weights) or "none" (the plain eq. 8 update).
    memory : Anderson memory (number of previous steps).
    weight_floor : weights are kept >= weight_floor * max(w) (no underflow; such edges are vanishing).
    max_log_step : largest change of a log-weight in one accelerated step.
    time_limit : seconds, or None.
    record_iterates : keep the positions of every accepted iterate (for figures and the viewer).
    detect_divergence : thrust networks: refuse a convergence claim while force densities still grow, and stop
        when the largest force density exceeds 1e13 times the median (no equilibrium with finite forces).
    rescue_after : with a ``rescue`` callable (:func:`iterate_weights`), the iteration after which a run that
        has not converged asks it once for log-weights near the fixed point (0: before the first step; None:
        never) ...
    rescue_vanishing_after : ... or the earlier iteration from which it asks as soon as an edge's force density
        has fallen below ``VANISHING_SHARE`` of the largest (the coarsening has begun, Section 3.3: the update
        approaches such a fixed point slowly, one group of vanishing edges after another). None: not earlier.
    rescue_wait : ... and in either case up to this many iterations later while the estimated distance to the
        fixed point is within ``RESCUE_NEAR`` tol or a convergence claim is being verified (a run about to
        converge on its own).
    divergence_fix : what the message of a ``diverged`` run advises (a thrust network: more supports, or a rise;
        a larger one where a rise was given).
    check_claims : a run that meets the stopping rule before the rescue was asked asks it then, as
        ``rescue(ev, from_claim=True)``, and claims convergence only if the log-weights it returns solve to
        positions within tol of the claim; otherwise it jumps there and goes on. The stopping rule sees the
        modes that dominate the last steps; one the update contracts by ``1 - 1e-5`` an iteration can hide
        under them (a 4 x 6 grid vault claimed at tol 1e-6 2.4e-5 of the diagonal from its fixed point).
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
    rescue_after: int | None = None
    rescue_vanishing_after: int | None = None
    rescue_wait: int = 10
    check_claims: bool = False
    divergence_fix: str = "add supports, or give a rise"

    def __post_init__(self):
        check_iteration_options(self)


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
    stats: dict = field(default_factory=dict)
    rescued_at: int | None = None      # the iteration that jumped to the rescue's log-weights, if any


def _jump_evaluation(run, target: np.ndarray, options) -> tuple | None:
    """``(target, evaluation, G, R, |R|)`` of the rescue's log-weights ``target``, or None where they break down."""
    try:
        ev_new = run(target)
    except NumericalBreakdown:
        return None
    g_new = _fixed_point_map(ev_new, options.weight_floor)
    r_new = g_new - target
    return target, ev_new, g_new, r_new, float(np.linalg.norm(r_new))


def _fixed_point_map(ev: Evaluation, floor: float):
    lw = np.log(ev.w)
    lfloor = float(lw.max()) + np.log(floor)
    return np.maximum(lw + ev.f, lfloor)


GRAM_CUTOFF = 1e-12   # eigenvalues of the scaled Gram matrix below this (singular values below 1e-6) are dropped


class AndersonMemory:
    """The last ``capacity`` secant pairs of the fixed-point map on log-weights, for Anderson (type II) steps.

    Stores ``dG_i = G(u_{i+1}) - G(u_i)`` and ``dR_i = dG_i - (u_{i+1} - u_i)`` as rows of two preallocated
    (capacity, m) arrays and keeps their Gram matrix ``dR dR^T`` up to date: a push costs ``capacity`` dot
    products, an extrapolation one more set of them plus a (capacity x capacity) eigen-solve, so nothing on the
    hot path copies the history or factorises a tall (m x capacity) matrix.

    Entries of ``dR`` outside the ``alive`` mask (edges held at the weight floor, which sit at a bound) are
    zeroed, so the least squares ``min |r - dR^T gamma|`` runs over the alive edges only; a push with a
    different mask starts a new window.
    """

    def __init__(self, m: int, capacity: int):
        self.capacity = int(capacity)
        self.dG = np.empty((self.capacity, m))
        self.dR = np.empty((self.capacity, m))
        self.gram = np.zeros((self.capacity, self.capacity))
        self.size = 0
        self._head = 0
        self._last_u = None
        self._last_g = None
        self._alive = None

    def clear(self) -> None:
        """Forget every pair and the last point."""
        self.size = self._head = 0
        self._last_u = self._last_g = None

    def restart(self, u: np.ndarray, g: np.ndarray) -> None:
        """Forget every pair; ``(u, g)`` is the base point of the next secant."""
        self.size = self._head = 0
        self._last_u, self._last_g = u.copy(), g.copy()

    def push(self, u: np.ndarray, g: np.ndarray, alive: np.ndarray) -> None:
        """Add the point ``(u, G(u))`` (m,) log-weights; ``alive`` (m,) bool marks edges above the floor."""
        if self._alive is not None and not np.array_equal(alive, self._alive):
            self.size = self._head = 0
            self._last_u = None
        if self._last_u is not None:
            slot = self._head
            np.subtract(g, self._last_g, out=self.dG[slot])
            dr = self.dR[slot]
            np.subtract(self.dG[slot], u, out=dr)
            dr += self._last_u
            if not alive.all():
                dr[~alive] = 0.0
            self._head = (self._head + 1) % self.capacity
            self.size = min(self.size + 1, self.capacity)
            dots = self.dR[:self.size] @ dr
            self.gram[slot, :self.size] = dots
            self.gram[:self.size, slot] = dots
        self._last_u, self._last_g = u, g      # the caller never writes into its iterates
        self._alive = alive

    def extrapolate(self) -> np.ndarray:
        """Anderson candidate ``g - gamma @ dG`` at the last pushed point ``(u, g)``, with
        ``gamma = argmin |r - dR^T gamma|`` (alive edges, ``r = g - u``) solved through the column-scaled Gram
        matrix, eigenvalues below ``GRAM_CUTOFF`` dropped (a truncated pseudo-inverse, like ``lstsq``'s rcond)."""
        k = self.size
        g = self._last_g
        dR, dG = self.dR[:k], self.dG[:k]
        gram = self.gram[:k, :k]
        b = dR @ (g - self._last_u)
        scale = np.sqrt(np.diag(gram))
        use = scale > 0
        gamma = np.zeros(k)
        if use.any():
            s = scale[use]
            evals, evecs = np.linalg.eigh(gram[np.ix_(use, use)] / np.outer(s, s))
            keep = evals > GRAM_CUTOFF * max(float(evals.max()), 0.0)
            if keep.any():
                vk = evecs[:, keep]
                gamma[use] = (vk @ ((vk.T @ (b[use] / s)) / evals[keep])) / s
        return g - gamma @ dG


NEWTON_KRYLOV = 40       # largest Krylov space (Jacobian-vector products, one triangular solve each) per step
NEWTON_PAUSE = 5          # Anderson iterations after a failed Newton step (doubling up to NEWTON_PAUSE_MAX)
NEWTON_PAUSE_MAX = 160
NEWTON_TRIALS = 3         # damped steps tried (each one evaluation) before falling back to the plain step
NEWTON_DAMPING_START = 0.0
NEWTON_DAMPING_MIN = 1e-3
NEWTON_DAMPING_FACTOR = 4.0
NEWTON_VANISH_REL = 1e-2  # an edge lighter than this (relative) that Newton sends far down goes to the floor


def _arnoldi(product, b: np.ndarray, kmax: int, rtol: float):
    """Arnoldi process on ``b`` with the operator ``product`` (classical Gram-Schmidt, twice).

    Returns ``(V, H, beta)``: ``V`` (k+1, n) orthonormal rows, ``H`` (k+1, k) Hessenberg with
    ``J V[:k].T = V.T H``, ``beta = |b|``; stops when the unshifted least-squares residual is ``<= rtol beta``.
    The Krylov space does not depend on a shift, so :func:`_shifted_solution` solves ``(J - mu I) d = b`` in it
    for any ``mu`` at no further product.
    """
    n = b.size
    beta = float(np.linalg.norm(b))
    if not (np.isfinite(beta) and beta > 0):
        raise NumericalBreakdown("no residual to reduce")
    V = np.zeros((kmax + 1, n))
    H = np.zeros((kmax + 1, kmax))
    V[0] = b / beta
    e1 = np.zeros(kmax + 1)
    e1[0] = beta
    k = 0
    for j in range(kmax):
        w = product(V[j])
        if not np.isfinite(w).all():
            if j == 0:
                raise NumericalBreakdown("non-finite Jacobian product")
            break
        h = V[:j + 1] @ w
        w -= h @ V[:j + 1]
        h2 = V[:j + 1] @ w
        w -= h2 @ V[:j + 1]
        H[:j + 1, j] = h + h2
        H[j + 1, j] = float(np.linalg.norm(w))
        if not np.isfinite(H[:j + 2, j]).all():
            H[:j + 2, j] = 0.0
            if j == 0:
                raise NumericalBreakdown("non-finite Jacobian product")
            break
        k = j + 1
        y = np.linalg.lstsq(H[:j + 2, :j + 1], e1[:j + 2], rcond=None)[0]
        res = float(np.linalg.norm(e1[:j + 2] - H[:j + 2, :j + 1] @ y))
        if res <= rtol * beta or H[j + 1, j] <= 1e-14 * beta:
            break
        V[j + 1] = w / H[j + 1, j]
    return V[:k + 1], H[:k + 1, :k], beta


def _shifted_solution(V, H, beta, mu):
    """``d`` in the Krylov space of ``V`` minimising ``|b - (J - mu I) d|`` (``mu >= 0`` damps the step)."""
    k = H.shape[1]
    Hs = H.copy()
    Hs[:k, :k] -= mu * np.eye(k)
    e1 = np.zeros(k + 1)
    e1[0] = beta
    y = np.linalg.lstsq(Hs, e1, rcond=None)[0]
    return y @ V[:k]


def _newton_step(run, ev, u, r, rnorm, alive, options, stats):
    """One safeguarded, damped Newton-Krylov step on ``R(u) = G(u) - u = 0`` over the ``alive`` edges.

    The evaluation ``ev`` supplies ``J v`` (``ev.extra["jvp"]``: one triangular solve with its factor, no
    factorisation). An Arnoldi process builds the Krylov space of ``J`` on ``R`` (at most ``NEWTON_KRYLOV``
    products, relative tolerance ``min(0.1, sqrt(|R|))``); the step solves ``(J - mu I) delta = -R`` in it,
    a Levenberg-Marquardt damping: ``mu = 0`` is Newton's step, a large ``mu`` a short plain step (the plain
    update is ``J ~ -I``). ``mu`` shrinks after an accepted step and grows after a rejected one, so near a
    near-mechanism (eigenvalues of the plain map close to 1, ``J`` close to singular) the step stays where the
    linear model holds. Edges held at the floor stay there; light edges the step sends down by more than
    ``max_log_step`` go to the floor; the step is clipped to ``max_log_step`` per edge. A step is accepted only
    if the fixed-point residual decreases (``|R_new| <= (1 - 1e-4) |R|``); after ``NEWTON_TRIALS`` rejections
    the caller takes the plain step. Returns ``(candidate, evaluation, G, R, |R|)`` or None.
    """
    jvp = ev.extra["jvp"]
    idx = np.flatnonzero(alive)
    if idx.size == 0:
        return None
    m = len(u)

    def product(va):
        v = np.zeros(m)
        v[idx] = va
        stats["krylov_products"] += 1
        return jvp(v)[idx]

    try:
        V, H, beta = _arnoldi(product, -r[idx], min(NEWTON_KRYLOV, idx.size), min(0.1, float(np.sqrt(rnorm))))
    except (NumericalBreakdown, np.linalg.LinAlgError):
        stats["newton_failures"] += 1
        return None
    rel = u - float(u.max())
    light = rel < np.log(NEWTON_VANISH_REL)
    mu = stats.setdefault("damping", NEWTON_DAMPING_START)
    for _ in range(NEWTON_TRIALS):
        delta = np.zeros(m)
        try:
            delta[idx] = _shifted_solution(V, H, beta, mu)
        except np.linalg.LinAlgError:
            break
        if not np.isfinite(delta).all():
            break
        cand = u + np.clip(delta, -options.max_log_step, options.max_log_step)
        lfloor = float(cand.max()) + np.log(options.weight_floor)
        # light edges the linear model sends far down are vanishing (Section 3.3): they go to the floor at once
        cand[(delta < -options.max_log_step) & light] = lfloor
        cand = np.maximum(cand, lfloor)
        try:
            ev_new = run(cand)
            g_new = _fixed_point_map(ev_new, options.weight_floor)
            r_new = g_new - cand
            rn_new = float(np.linalg.norm(r_new))
        except NumericalBreakdown:
            rn_new = np.inf
        if rn_new <= (1.0 - 1e-4) * rnorm:
            stats["newton_steps"] += 1
            stats["damping"] = mu / NEWTON_DAMPING_FACTOR if mu > NEWTON_DAMPING_MIN else 0.0
            return cand, ev_new, g_new, r_new, rn_new
        mu = max(mu * NEWTON_DAMPING_FACTOR, NEWTON_DAMPING_MIN * NEWTON_DAMPING_FACTOR)
    stats["damping"] = mu
    stats["newton_failures"] += 1
    return None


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


def _plain_steps_needed(ratios: list, change: float, tol: float):
    """Plain steps still needed to reach ``tol`` at the observed contraction, after Anderson stagnated.

    ``rho`` is the median of the last ``STALL_PROBE`` step ratios (the typical ratio, not the worst: the prediction
    only ends a hopeless run early, it never supports a convergence claim); the remaining distance is
    ``d = change rho / (1 - rho)`` (as in the stopping rule) and the steps needed ``log(tol / d) / log(rho)``.

    Returns
    -------
    (steps, rho), or None before ``STALL_PROBE`` plain ratios were observed; steps is ``inf`` for ``rho >= 1``.
    """
    if len(ratios) < STALL_PROBE:
        return None
    rho = float(np.median(ratios[-STALL_PROBE:]))
    if not rho < 1.0:
        return np.inf, rho
    d = change * rho / (1.0 - rho)
    if d <= tol or rho <= 0.0:
        return 0.0, rho
    return float(np.log(tol / d) / np.log(rho)), rho


def _stalled_message(k, stalled_at, steps, rho, left, n_floored):
    """The message of a run ended because the plain update cannot reach tol within the iterations left."""
    need = "an unbounded number of" if not np.isfinite(steps) else f"about {int(np.ceil(steps))}"
    # a typical step ratio of 1 or more is no contraction: the plain steps stay as large or grow
    rate = (f"contracts by only about {rho:.6g} per iteration" if rho < 1.0 else
            f"does not contract (the ratio of successive steps is about {rho:.6g})")
    return (f"stalled at iteration {k}: Anderson acceleration stagnated at iteration {stalled_at} and the plain "
            f"update {rate} (observed), so reaching tol needs {need} more iterations, more "
            f"than the {left} left; {n_floored} edges have vanished (force density at the floor): what is left is "
            f"typically a near-mechanism held by weak edges, whose fixed point the update approaches far too "
            f"slowly (see README, Known limitations); the last exact state is returned; use --method ipopt, or "
            f"raise --max-iters")


GROWTH_TOL = 1e-4      # a log-weight still rising by more than this per iteration has not settled
MAX_LOG_SPREAD = float(np.log(1e13))   # largest / median force density beyond this: diverging forces


GROWTH_WINDOW = 20

HEAVY_EDGE = 1e-3        # edges heavier than this (of the largest force density) must have settled for a claim
SETTLED_RESIDUAL = 1e-12  # a heavy-edge fixed-point residual this small counts as settled (rounding level)
HEAVY_RATIO_MIN = 1e-9    # below this the heavy-edge residual's step ratios are rounding noise (1e-12 at 1e3 edges)


def _step_change(ev_new: Evaluation, ev: Evaluation, diag: float) -> float:
    """Largest move of a vertex coordinate between two iterates, relative to ``diag``: the positions and, where
    the evaluation supplies them (``extra["observed"]``, e.g. a flat thrust network's heights while its plan
    is iterated), the observed per-vertex quantities - the stopping rule bounds the distance of both."""
    change = float(np.abs(ev_new.x - ev.x).max() / diag)
    a, b = ev_new.extra.get("observed"), ev.extra.get("observed")
    if a is not None and b is not None:
        change = max(change, float(np.abs(a - b).max() / diag))
    return change


NOISE_WINDOW = 10              # steps looked at to tell rounding noise from a slow mode
NOISE_SETTLED_RESIDUAL = 1e-10  # heavy edges' fixed-point residual (log-weight) at the rounding level
NOISE_STEP = 1e-3              # ... and steps below this share of tol
NOISE_SPREAD = 0.25            # ... whose step ratios scatter (std of their logs) at least this much


def _rounding_noise_distance(changes: list, heavy_residual: list, tol: float):
    """Distance bound ``100 x`` the largest recent step when the last ``NOISE_WINDOW`` steps are rounding noise,
    else None.

    Noise, not a slow mode: the heavy edges' fixed-point residual stayed at the rounding level (the weights are
    at their fixed point: a mode contracting by ``rho`` leaves at most ``residual / (1 - rho)`` in log-weight),
    every step is below ``NOISE_STEP * tol``, and the step ratios scatter (a slow mode's ratios are steady; noise
    ratios jump between 0.3 and 3). Without this an exact input (the funicular arch at 1000 vertices, steps of
    1e-13, ten times ``ROUNDING_CHANGE``) waited 590 iterations for three ratios below 1 in a row.
    """
    if len(changes) < NOISE_WINDOW + 1 or len(heavy_residual) < NOISE_WINDOW:
        return None
    c = np.asarray(changes[-NOISE_WINDOW - 1:], dtype=np.float64)
    if not (np.all(c > 0) and c.max() <= NOISE_STEP * tol):
        return None
    if max(heavy_residual[-NOISE_WINDOW:]) > NOISE_SETTLED_RESIDUAL:
        return None
    if float(np.std(np.log(c[1:] / c[:-1]))) < NOISE_SPREAD:
        return None
    return 100.0 * float(c.max())


OUTLIER_SPREAD = 100.0   # force densities this many times the median are outliers (the catalogue's spreads: 1-35)
OUTLIER_RESIDUAL = 1e-12   # ... whose fixed-point residual (log-weight) above this says it still grows
OUTLIER_CREEP = 1e-6     # ... and an outlying largest force density that rose by more than this per iteration (log)
OUTLIER_WINDOW = 50      # ... over the last this many iterations has not settled


def _outlier_still_growing(u: np.ndarray, r: np.ndarray, max_weight: list | None = None) -> bool:
    """True when an edge whose force density is ``OUTLIER_SPREAD`` times the median or more still grows by more
    than ``NOISE_SETTLED_RESIDUAL`` per iteration in log-weight (``u``, ``r``: (m_active,) log-weights and
    fixed-point residuals).

    That is the sublinear tail of a free vertex on a nearly straight free edge between supports: its force
    density creeps up like ``k^(1/3)`` (the residual falls like ``1 / w^2``), the plain steps contract steadily
    for a few iterations and the distance estimate believes them, while the sag (``~1 / w``) still moves: claims
    at tol 1e-8 were 1e-5 of the diagonal from a run at tol 1e-13. Outliers only: on the catalogue's vaults
    heavy residuals of 1e-9 and more persist after the positions have converged.

    ``max_weight`` (the largest force density of every iterate so far): the tail also creeps by accelerated
    steps while the plain residual is at the rounding level (1e-11) and the positions stand still between them:
    an outlying largest force density that grew by more than ``OUTLIER_CREEP`` per iteration over the last
    ``OUTLIER_WINDOW`` iterations counts as still growing (the free-edge tail grew 8.6e-4 an iteration at a
    residual of 1.4e-11, in bursts 20-40 iterations apart: with 20 iterations its claims at tol 1e-8 and 1e-13
    came 1.3e-7 apart). Both tests also guard the claims made on steps at the rounding level."""
    if u.size == 0:
        return False
    median = float(np.median(u))
    outlier = u >= median + np.log(OUTLIER_SPREAD)
    if bool(np.any(r[outlier] > OUTLIER_RESIDUAL)):
        return True
    if max_weight is None or not outlier.any():
        return False
    window = min(OUTLIER_WINDOW, len(max_weight) - 1)
    if window < 1:
        return False
    then, now = float(max_weight[-window - 1]), float(max_weight[-1])
    return bool(then > 0 and np.log(now / then) > window * OUTLIER_CREEP)


def _heavier_than(u: np.ndarray, share: float) -> np.ndarray:
    """(m_active,) mask of the edges whose force density exceeds ``share`` of the largest (``u``: log-weights)."""
    return u > float(u.max()) + np.log(share)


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


def _heavy_ratio(heavy_residual: list):
    """Ratio of the last two heavy-edge fixed-point residuals (the contraction of the slowest weight mode), or
    None where the residual is below ``HEAVY_RATIO_MIN`` (its ratios are rounding noise; a slow mode that small
    is at most ``1e-9 / (1 - rho)`` in log-weight from its fixed point) or no ratio exists yet.

    The distance estimate takes the larger of this and the positions' step ratio: on a near-mechanism the
    positions' steps are dominated, over a few iterations, by faster modes that die out, while a heavy force
    density still creeps by a factor ``1 - 1e-4`` per step; its residual contracts at that slow rate and shows it.
    """
    if len(heavy_residual) < 2 or heavy_residual[-1] <= HEAVY_RATIO_MIN or heavy_residual[-2] <= 0.0:
        return None
    return heavy_residual[-1] / heavy_residual[-2]


def _shrinking_note(u: np.ndarray, r: np.ndarray) -> str:
    """Message suffix on the heavy edges (above ``HEAVY_EDGE`` of the largest force density) that are still
    shrinking at the end of a run that did not converge (``u``, ``r``: (m_active,) log-weights and fixed-point
    residuals), or "" when there are none."""
    if u.size == 0:
        return ""
    heavy = _heavier_than(u, HEAVY_EDGE)
    shrinking = np.flatnonzero(heavy & (r < -HEAVY_RATIO_MIN))
    if shrinking.size == 0:
        return ""
    worst = shrinking[np.argmin(r[shrinking])]
    share = float(np.exp(u[worst] - u.max()))
    fast = int((r[shrinking] <= 0.1 * r[worst]).sum())
    return (f"; {fast} edges heavier than {HEAVY_EDGE:g} of the largest force density still shrink by at least "
            f"{-0.1 * r[worst]:.2g} per iteration in log-weight (the fastest, at {share:.2g} of the largest, by "
            f"{-r[worst]:.2g}): if this persists it is a slow cascade of vanishing edges (README, Known limitations)")


def _max_weight_growing(max_weight: list) -> bool:
    """True when the largest force density rose at every one of the last ``GROWTH_WINDOW`` iterations, by more
    than ``GROWTH_TOL`` per iteration on average (exponential growth: no finite fixed point)."""
    if len(max_weight) <= GROWTH_WINDOW:
        return False
    mw = np.asarray(max_weight[-GROWTH_WINDOW - 1:])
    # still growing now: a converging Newton run also raises the largest weight at every step, but by ever less
    return bool(np.all(np.diff(mw) > 0) and np.log(mw[-1] / mw[0]) / GROWTH_WINDOW > GROWTH_TOL
                and np.log(mw[-1] / mw[-2]) > GROWTH_TOL)


def _growing_edges(u, r, options, heavier_than: float) -> np.ndarray:
    """Edges heavier than ``heavier_than`` times the largest force density whose log-weight still rises by
    more than ``GROWTH_TOL`` per iteration."""
    heavy = _heavier_than(u, heavier_than)
    return np.flatnonzero(heavy & (r > GROWTH_TOL))


def _unclaimed_reason(u, r, max_weight: list, heavy_residual: list, options, verifying: int,
                      claim_check_distance: float | None) -> str:
    """Why a run whose last distance estimate was within tol claimed no convergence (``u``, ``r``: (m_active,)
    log-weights and fixed-point residuals of the last iterate; ``max_weight``, ``heavy_residual``: the histories
    the claim tests read): the first of the stopping rule's further checks that does not hold, for the message."""
    if _outlier_still_growing(u, r, max_weight):
        return (f"the force density of an edge at {OUTLIER_SPREAD:g} times the median or more was still growing (a "
                f"nearly straight free edge: its sag still moves)")
    growing = _growing_edges(u, r, options, heavier_than=1e-6)
    if growing.size:
        return f"the force densities of {growing.size} edges were still growing"
    if not _weights_settling(heavy_residual):
        return "the heavy edges' fixed-point residual was not yet decreasing (force densities still redistributing)"
    if claim_check_distance is not None and claim_check_distance > options.tol:
        return (f"an earlier claim was {claim_check_distance:.2g} from the steady state of the convex program and "
                f"the update had not claimed again")
    if verifying:
        return "the claim was still being verified by plain steps"
    return "the estimate had not yet held on the steps the stopping rule asks for"


VANISHING_SHARE = 1e-6   # a force density below this share of the largest: the edge is vanishing
RESCUE_NEAR = 100.0      # an estimated distance within this many tol: the run is about to converge, the rescue waits


def _rescue_due(k: int, u: np.ndarray, dist: float, verifying: bool, options: IterationOptions) -> bool:
    """Whether iteration ``k`` (log-weights ``u``), with the estimated distance ``dist`` to the fixed point and a
    convergence claim being ``verifying`` or not, is the time to ask the rescue (see :class:`IterationOptions`)."""
    due = []        # the iterations from which the triggers that hold are due
    if options.rescue_after is not None and k >= options.rescue_after:
        due.append(options.rescue_after)
    early = options.rescue_vanishing_after
    if (early is not None and k >= early and u.size > 0
            and bool(np.any(u < float(u.max()) + np.log(VANISHING_SHARE)))):
        due.append(early)
    if not due:
        return False
    near = verifying or dist <= RESCUE_NEAR * options.tol
    return k >= min(due) + options.rescue_wait or not near


def resolve_accel(accel: str, n_edges: int) -> str:
    """The acceleration ``accel`` stands for on a network with ``n_edges`` active edges.

    ``"auto"`` is ``"newton"`` (damped Newton-Krylov steps with Anderson steps as fallback) up to
    ``NEWTON_AUTO_MAX_EDGES`` edges and ``"anderson"`` above: measured on the catalogue, Newton-Krylov
    converges in 2-20x fewer iterations at 150-1000 vertices, while at 1e4 vertices its unpreconditioned
    Krylov spaces need ~40 products per step and cost 7x Anderson's time (pavilion vault: 21.9 s vs 3.2 s,
    measured before the heavy-edge residual entered the stopping rule; with it neither reaches tol 1e-6 there).
    An evaluation that supplies no Jacobian (``Evaluation.extra["jvp"]``) gets Anderson steps either way.
    """
    if accel == "auto":
        return "newton" if n_edges <= NEWTON_AUTO_MAX_EDGES else "anderson"
    return accel


def single_threaded_vector_blas():
    """Context in which numpy's and scipy's OpenBLAS run on one thread (MKL, which PARDISO uses, keeps its own).

    The iteration's BLAS calls are level 1 and 2 on vectors of length m (dot products, norms, the Anderson
    products): far too small to gain from threads, and on a loaded machine OpenBLAS's worker threads wait for a
    core, which turned a 0.01 ms dot product of 1e5 numbers into 8-12 ms (measured on the 2-core machine with
    other jobs running). :mod:`threadpoolctl` switches the thread count of the loaded library and restores it.
    """
    from threadpoolctl import ThreadpoolController
    return ThreadpoolController().select(internal_api="openblas").limit(limits=1)


def iterate_weights(evaluate: Callable[[np.ndarray], Evaluation], u0: np.ndarray, diagonal: float,
                    options: IterationOptions, callback: Callable | None = None,
                    deviation: Callable[[np.ndarray], float] | None = None,
                    rescue: Callable[[Evaluation], np.ndarray | None] | None = None) -> IterationOutcome:
    """Run the (accelerated) multiplicative update from log-weights ``u0`` until the stopping rule holds.

    Runs with single-threaded vector BLAS (:func:`single_threaded_vector_blas`); see :func:`_iterate_weights`
    for the parameters. A ``tol`` below :data:`TOL_BELOW_ROUNDING` warns (:class:`FormfindWarning`, once a run:
    the options were checked as each options object was built, two or three times a run).
    """
    if options.tol < TOL_BELOW_ROUNDING:
        import warnings
        warnings.warn(f"tol {options.tol:g} is below the float64 rounding of the positions (about 1e-16 of the "
                      f"diagonal, more after each solve): the distance estimate cannot certify it, so the run will "
                      f"most likely stall rather than converge; give tol >= 1e-14", FormfindWarning, stacklevel=3)
    with single_threaded_vector_blas():
        return _iterate_weights(evaluate, u0, diagonal, options, callback, deviation, rescue)


def _iterate_weights(evaluate: Callable[[np.ndarray], Evaluation], u0: np.ndarray, diagonal: float,
                     options: IterationOptions, callback: Callable | None = None,
                     deviation: Callable[[np.ndarray], float] | None = None,
                     rescue: Callable[[Evaluation], np.ndarray | None] | None = None) -> IterationOutcome:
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
    rescue : optional ``rescue(ev) -> u | None``, asked once, after ``options.rescue_after`` iterations without
        convergence, for log-weights near the fixed point (the thrust network's steady-state program,
        :mod:`formfind.steady`). The run jumps there (an accepted iterate like any other: it comes out of a
        solve), forgets its secants and takes up to ``POLISH_STEPS`` plain steps before accelerating again: near
        the fixed point the plain map contracts cleanly and its contraction is what the stopping rule measures.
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
    memory = AndersonMemory(len(u), options.memory)
    memory.push(u, g, u > float(u.max()) + np.log(options.weight_floor) + 1e-9)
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
    plain_heavy_ratios: list[float | None] = []   # heavy-edge residual ratios over the verification steps
    heavy_ratios: list[float | None] = []         # ... over plain steps (accelerated steps off)
    resolved = resolve_accel(options.accel, len(u))
    accel_on = resolved in ("anderson", "newton")     # Newton falls back to Anderson steps
    newton_on = resolved == "newton"
    newton_stats = {"krylov_products": 0, "newton_steps": 0, "newton_failures": 0}
    newton_wait, newton_pause = 0, NEWTON_PAUSE
    rescue_asked, rescued_at = False, None
    polish, resume = 0, (accel_on, newton_on)
    pending_jump = None    # a claim's check found the fixed point farther than tol: jump there next
    small_step_check = True   # one verification of accelerated steps far below tol whose estimate is inf
    claim_note = ""
    while k < options.max_iters:
        if options.time_limit is not None and time.perf_counter() - t_start > options.time_limit:
            status, message = "time_limit", f"stopped at the time limit of {options.time_limit} s"
            break
        newton = None
        jumped = False
        if pending_jump is not None:
            newton, pending_jump, jumped = pending_jump, None, True
        elif rescue is not None and not rescue_asked and _rescue_due(k, u, dist, verifying > 0, options):
            rescue_asked = True
            target = rescue(ev)
            if target is None:
                # the rescue solved other weights: solve this iterate again so its factor (and Jacobian) holds
                ev = run(u)
            else:
                newton = _jump_evaluation(run, target, options)
                jumped = newton is not None
        if jumped:
            rescued_at = k + 1
            memory.clear()
            if accel_on:
                resume, polish = (accel_on, newton_on), POLISH_STEPS
                accel_on, newton_on = False, False
            verifying, ratios, heavy_ratios, heavy_residual = 0, [], [], []
            plain_ratios, plain_heavy_ratios, prev_change = [], [], None
            drift[:] = 0
        if not jumped and newton_on and verifying == 0 and newton_wait == 0 and ev.extra.get("jvp") is not None:
            newton = _newton_step(run, ev, u, r, rnorm, ~prev_floored, options, newton_stats)
            if newton is None:
                # the linear model does not hold here: Anderson steps for a while, longer after each failure
                newton_wait, newton_pause = newton_pause, min(2 * newton_pause, NEWTON_PAUSE_MAX)
                newton_stats["damping"] = NEWTON_DAMPING_START
            else:
                newton_pause = NEWTON_PAUSE
        elif newton_wait:
            newton_wait -= 1
        if newton is not None:
            candidate, ev_new, g_new, r_new, rn_new = newton
            accelerated, pushed = True, False
        else:
            candidate, accelerated = g, False
            if accel_on and verifying == 0 and memory.size >= 1:
                cand = memory.extrapolate()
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
                memory.restart(u, g)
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
        if jumped:
            best_rnorm, best_k = rn_new, k
        elif polish:
            polish -= 1
            if polish == 0 and stalled_at is None:
                accel_on, newton_on = resume     # plain steps did not converge near the fixed point: accelerate
                best_rnorm, best_k = rn_new, k
        if accel_on:
            if rn_new < best_rnorm * (1.0 - 1e-3):
                best_rnorm, best_k = rn_new, k
            elif k - best_k > STALL_ITERATIONS:
                # Anderson stopped reducing the fixed-point residual: fall back to the plain update for good
                accel_on, newton_on, verifying, stalled_at = False, False, 0, k
                ratios, heavy_ratios = [], []
        change = _step_change(ev_new, ev, diag)
        ratio = change / prev_change if (prev_change is not None and prev_change > 0) else None
        if ratio is not None:
            ratios.append(ratio)
        prev_change = None if jumped else change     # the jump's size says nothing about contraction
        # drift counter: consecutive iterations with a clearly negative residual (edge shrinking away)
        drift = np.where(r_new < -1e-3, drift + 1, 0)
        u, g, r, rnorm, ev = candidate, g_new, r_new, rn_new, ev_new
        floored = (u <= float(u.max()) + np.log(options.weight_floor) + 1e-9) & (r <= 0)
        if pushed or not np.array_equal(floored, prev_floored):
            # the map changed where the floor binds (or edges were pushed): old secants no longer describe it
            memory.clear()
        prev_floored = floored
        memory.push(u, g, ~floored)
        heavy = _heavier_than(u, HEAVY_EDGE)
        heavy_residual.append(float(np.abs(r[heavy]).max()) if heavy.any() else 0.0)
        heavy_ratio = _heavy_ratio(heavy_residual)
        if change <= ROUNDING_CHANGE:
            # steps at the rounding level: the ratio of two rounding errors says nothing about contraction
            dist = 100.0 * change
        elif not accel_on:
            # the heavy ratios of the same last steps as the position ratios: a step whose heavy residual is at
            # the rounding level (None) gives no ratio, and must not leave an older one in the window (the first
            # step after a jump, 1.36 from 7.5e-10 to 1.0e-9, held the estimate at inf for the 50 plain steps
            # after the jump: dome-tri at 175 vertices with update_loads, 85 iterations)
            heavy_ratios.append(heavy_ratio)
            if len(ratios) >= 2:
                rho = max(ratios[-3:] + [h for h in heavy_ratios[-3:] if h is not None])
                dist = change * rho / (1.0 - rho) if rho < 1.0 else np.inf
            else:
                dist = np.inf
        elif verifying:
            # contraction of the plain map, observed on consecutive plain steps only
            if ratio is not None and verifying >= 2:
                plain_ratios.append(ratio)
                plain_heavy_ratios.append(heavy_ratio)     # None: at the rounding level (as above)
            if len(plain_ratios) >= 2:
                rho = max(plain_ratios[-2:] + [h for h in plain_heavy_ratios[-2:] if h is not None])
                dist = change * rho / (1.0 - rho) if rho < 1.0 else np.inf
            else:
                dist = np.inf
        else:
            if len(ratios) >= 2:
                rho = max(ratios[-3:])
                dist = change * rho / (1.0 - rho) if rho < 1.0 else np.inf
            else:
                dist = np.inf
        rounding_noise = change <= ROUNDING_CHANGE
        if not rounding_noise:
            noise = _rounding_noise_distance(hist["change"][-NOISE_WINDOW:] + [change], heavy_residual, options.tol)
            if noise is not None:
                dist, rounding_noise = min(dist, noise), True
        record(ev, change, dist, rnorm, accelerated)
        # consulted only for a claim (dist <= tol), so the outlier test's median stays off the other iterations
        weights_settling = (dist <= options.tol and _weights_settling(heavy_residual)
                            and not _outlier_still_growing(u, r, hist["max_weight"]))
        if callback is not None:
            stop = callback({"iteration": k, "x": ev.x, "w": ev.w, "residual": ev.residual, "change": change,
                             "distance": dist})
            if stop:
                status, message = "stopped", f"stopped by the callback at iteration {k}"
                break
        if (rounding_noise and dist <= options.tol and k >= 2
                and not _outlier_still_growing(u, r, hist["max_weight"])):
            # steps at the rounding level, unless an outlier's force density still creeps up (the sublinear tail
            # of a straight free edge: its positions stand still for tens of steps between moves)
            converged, status = True, "converged"
        elif accel_on and verifying:
            verifying += 1
            settled = len(plain_ratios) >= 3 and abs(plain_ratios[-1] - plain_ratios[-2]) <= 0.05 * plain_ratios[-1]
            # an estimate that grows while the steps shrink: a slower mode is coming out under the one the ratios
            # saw (a claim 2 tol short on a network with force densities 6e14 times the median: ratios 0.960,
            # 0.968, 0.973, estimates 5.5e-7, 6.1e-7, while its update went on by 2.0e-6)
            previous = hist["distance"][-2] if len(hist["distance"]) >= 2 else np.inf
            emerging = bool(np.isfinite(previous) and dist > previous)
            if (len(plain_ratios) >= 2 and dist <= options.tol and (settled or verifying > VERIFY_STEPS)
                    and weights_settling and not emerging):
                converged, status = True, "converged"
            elif emerging and verifying <= VERIFY_STEPS:
                pass                   # go on verifying: the estimate has not stopped growing
            elif settled or verifying > VERIFY_STEPS:
                verifying = 0          # the claim did not hold: back to accelerated steps
                plain_ratios, plain_heavy_ratios = [], []
        elif dist <= options.tol and k >= 2:
            if accel_on:
                verifying = 1          # verify with plain steps before claiming convergence
                plain_ratios, plain_heavy_ratios = [], []
            elif weights_settling:
                converged, status = True, "converged"
        elif (accel_on and small_step_check and k >= 3
              and max(hist["change"][-2:]) <= SMALL_STEP_SHARE * options.tol):
            # the accelerated steps are far below tol but too noisy for a contraction ratio (a resumed run): the
            # plain steps' own ratios decide, once
            small_step_check, verifying = False, 1
            plain_ratios, plain_heavy_ratios = [], []
        if converged and options.detect_divergence:
            if _max_weight_growing(hist["max_weight"]):
                # the positions settled but the largest force densities keep growing: there is no fixed point
                # with finite forces (e.g. a straight free edge between supports, a flat arch)
                converged, status = False, "diverged"
                diverged_edges = _growing_edges(u, r, options, heavier_than=1e-2)
                message = (f"no equilibrium with finite forces: the largest force density keeps growing "
                           f"(x{hist['max_weight'][-1] / hist['max_weight'][-GROWTH_WINDOW - 1]:.4g} over the last "
                           f"{GROWTH_WINDOW} iterations) while the positions settle; the supports cannot carry the "
                           f"load compression-only near this shape ({options.divergence_fix})")
                break
            if _growing_edges(u, r, options, heavier_than=1e-6).size:
                # force densities still redistributing although the positions barely move: not there yet
                converged, status = False, "max_iters"
                verifying, plain_ratios, plain_heavy_ratios = 0, [], []
        if converged and options.check_claims and rescue is not None and not rescue_asked:
            rescue_asked = True
            target = rescue(ev, from_claim=True)
            check = _jump_evaluation(run, target, options) if target is not None else None
            moved = None if check is None else _step_change(check[1], ev, diag)
            if moved is not None:
                newton_stats["claim_check_distance"] = moved
            if moved is not None and moved > options.tol:
                converged, status, pending_jump = False, "max_iters", check
                verifying, plain_ratios, plain_heavy_ratios = 0, [], []
            else:
                ev = run(u)          # the claim stands; the rescue's solves replaced its factor and state
                claim_note = (" (not checked against the steady state: no exact one was found from here)"
                              if moved is None else f" (the steady state of the convex program is {moved:.2g} from it)")
        if converged:
            message = (f"converged in {k} iterations: estimated distance to the fixed point {dist:.3g} "
                       f"<= tol {options.tol:g}{claim_note}")
            break
        if (options.detect_divergence and _max_weight_growing(hist["max_weight"])
                and (spread := float(u.max() - np.median(u))) > MAX_LOG_SPREAD):
            status = "diverged"
            diverged_edges = np.flatnonzero(u > float(u.max()) - 1.0)
            message = (f"no equilibrium with finite forces: at iteration {k} the largest force density is "
                       f"{np.exp(spread):.3g} times the median and still growing ({diverged_edges.size} edges); "
                       f"the supports cannot carry the load compression-only near this shape "
                       f"({options.divergence_fix})")
            break
        if stalled_at is not None:
            # after a stagnation only plain steps follow: end now if they cannot reach tol in the budget left
            need = _plain_steps_needed(ratios, change, options.tol)
            if need is not None and need[0] > options.max_iters - k:
                status = "stalled"
                n_vanished = int((ev.w < 1e-12 * ev.w.max()).sum()) if ev.w.size else 0   # CONTRACT.md
                message = _stalled_message(k, stalled_at, need[0], need[1], options.max_iters - k, n_vanished)
                break
    if status == "max_iters" and dist <= options.tol:
        # the estimate alone would have claimed: say which check held the claim back, not "distance > tol"
        reason = _unclaimed_reason(u, r, hist["max_weight"], heavy_residual, options, verifying,
                                   newton_stats.get("claim_check_distance"))
        message = (f"did not converge in {k} iterations: the estimated distance to the fixed point {dist:.3g} is "
                   f"within tol {options.tol:g}, but {reason}, so convergence is not claimed; raise --max-iters")
        message += _shrinking_note(u, r)
    elif status == "max_iters":
        message = (f"did not converge in {k} iterations: estimated distance to the fixed point {dist:.3g} > tol "
                   f"{options.tol:g}; raise --max-iters or loosen --tol")
        message += _shrinking_note(u, r)
    if stalled_at is not None and status != "stalled":
        message += (f" (Anderson acceleration stagnated and was switched off at iteration {stalled_at}; "
                    f"plain steps after that)")
    history = {key: np.asarray(val) for key, val in hist.items()}
    return IterationOutcome(ev, converged, status, message, k, n_eval, rejected, history, iterates, float(dist),
                            diverged_edges, dict(newton_stats), rescued_at)
