"""The weight iteration's helpers (formfind.accel): the prediction that ends a stagnated run early, and the test
that tells rounding noise from a slow mode."""
from __future__ import annotations

import numpy as np
import pytest

from formfind.accel import STALL_PROBE, _plain_steps_needed, _stalled_message


def test_plain_steps_needed_closed_form():
    # contraction 0.5: remaining distance change * rho / (1 - rho) = change; halving it 10 times reaches 1e-3 of it
    steps, rho = _plain_steps_needed([0.5] * STALL_PROBE, 1e-3, 1e-6)
    assert rho == 0.5
    np.testing.assert_allclose(steps, np.log(1e-3) / np.log(0.5), rtol=1e-12)


def test_stalled_message_counts_whole_iterations():
    """It said "reaching tol needs about 5.29 more iterations, more than the 5 left"."""
    msg = _stalled_message(4995, 2599, 5.29, 0.997804, 5, 6)
    assert "needs about 6 more iterations, more than the 5 left" in msg and "6 edges have vanished" in msg
    assert "an unbounded number of more" in _stalled_message(10, 5, np.inf, 1.0, 90, 0)
    assert "about 12346 more" in _stalled_message(10, 5, 12345.2, 0.9999, 90, 0)


def test_stalled_message_does_not_call_growing_steps_a_contraction():
    """Two collinear supports (a network folding into their plane): the plain steps grew by 1.22 an iteration and
    the message said the update "contracts by only about 1.22475 per iteration"."""
    msg = _stalled_message(1136, 1087, np.inf, 1.22475, 3864, 2)
    assert "contracts" not in msg and "does not contract (the ratio of successive steps is about 1.22475)" in msg
    assert "update contracts by only about 0.9999 per iteration" in _stalled_message(10, 5, 12345.2, 0.9999, 90, 0)


def test_plain_steps_needed_uses_the_typical_ratio_and_waits_for_enough_steps():
    assert _plain_steps_needed([0.9] * (STALL_PROBE - 1), 1e-3, 1e-6) is None
    ratios = [0.9] * (STALL_PROBE - 2) + [5.0, 5.0]   # two outliers do not make the run hopeless
    steps, rho = _plain_steps_needed(ratios, 1e-3, 1e-6)
    assert rho == 0.9 and np.isfinite(steps)
    assert _plain_steps_needed([1.0] * STALL_PROBE, 1e-3, 1e-6)[0] == np.inf
    assert _plain_steps_needed([0.9] * STALL_PROBE, 1e-9, 1e-6)[0] == 0.0


def _two_mode_map(c_slow: float):
    """A synthetic update on two log-weights: a fast mode (contraction 0.5) that moves the positions a lot and a
    slow mode (contraction 1 - 1e-4, a near-mechanism) that moves them by ``c_slow`` per unit of log-weight."""
    from formfind.accel import Evaluation
    target = np.array([0.0, -0.5])

    def evaluate(u):
        f = -np.array([0.5, 1e-4]) * (u - target)
        x = np.array([[u[0], c_slow * u[1], 0.0], [0.0, 0.0, 0.0]])
        return Evaluation(x=x, w=np.exp(u), f=f, residual=0.0)
    return evaluate, target


def test_slow_weight_mode_blocks_a_premature_claim():
    """The positions' step ratios over a few steps see the fast mode; the heavy-edge residual contracts at the
    slow mode's rate. With that rate in the distance estimate, the plain update does not claim convergence while
    the slow mode is still 5e-5 (50 tol) from its fixed point."""
    from formfind.accel import IterationOptions, _heavy_ratio, iterate_weights
    evaluate, target = _two_mode_map(c_slow=1e-4)
    u0 = np.array([1.0, 0.0])
    out = iterate_weights(evaluate, u0, 1.0, IterationOptions(tol=1e-6, max_iters=400, accel="none",
                                                              detect_divergence=False))
    u_end = np.log(out.evaluation.w)
    true_distance = 1e-4 * abs(u_end[1] - target[1])      # position distance of the slow mode
    assert true_distance > 1e-5
    assert not out.converged and out.status == "max_iters", out.message
    assert "1 edges heavier than 0.001 of the largest force density still shrink" in out.message, out.message
    assert _heavy_ratio([1e-3, 0.5e-3]) == 0.5
    assert _heavy_ratio([1e-3, 1e-10]) is None            # rounding level: no contraction read off noise


def test_rounding_noise_is_told_from_a_slow_mode():
    """Steps at 1e-13 whose ratios scatter, with the heavy edges' residual at the rounding level, are noise
    (bounded by 100 x the largest); the same size of steps contracting steadily (a slow mode), or with the weights
    still moving, is not."""
    from formfind.accel import NOISE_WINDOW, _rounding_noise_distance
    rng = np.random.default_rng(0)
    noise = list(1e-13 * np.exp(rng.normal(0.0, 0.8, NOISE_WINDOW + 1)))
    settled = [1e-12] * NOISE_WINDOW
    d = _rounding_noise_distance(noise, settled, tol=1e-6)
    assert d is not None and d == pytest.approx(100.0 * max(noise))
    slow = list(1e-13 * 0.9999 ** np.arange(NOISE_WINDOW + 1))
    assert _rounding_noise_distance(slow, settled, tol=1e-6) is None
    assert _rounding_noise_distance(noise, [1e-12] * (NOISE_WINDOW - 1) + [1e-6], tol=1e-6) is None
    assert _rounding_noise_distance([1e-8] + noise[1:], settled, tol=1e-6) is None   # a step above 1e-3 tol
    assert _rounding_noise_distance(noise[:3], settled, tol=1e-6) is None             # too few steps


def test_an_exact_funicular_arch_is_called_converged_at_once():
    """The catalogue's arch is its own funicular: the weights settle in 3 iterations and every later step is
    rounding noise (1e-13 of the span at 1000 vertices, above ROUNDING_CHANGE). It took 590 iterations before
    the noise was recognised; now a handful."""
    from formfind.structures import load_structure
    from formfind.thrust import ThrustNetwork, form_find
    r = form_find(ThrustNetwork.from_structure(load_structure("arch", size=1000)), max_iters=3000)
    assert r.converged and r.iterations <= 30, (r.iterations, r.message)
    assert r.deviation["deviation_max"] <= 1e-10 and r.residual_max_rel <= 1e-9


def test_rescue_waits_while_the_run_is_about_to_converge():
    """The jump is asked for at ``rescue_after`` (or at ``rescue_vanishing_after`` once an edge vanishes) unless
    the run is about to converge on its own (estimated distance within RESCUE_NEAR tol, or a claim being
    verified); then up to ``rescue_wait`` iterations later."""
    from formfind.accel import RESCUE_NEAR, VANISHING_SHARE, IterationOptions, _rescue_due
    opts = IterationOptions(tol=1e-6, rescue_after=20, rescue_wait=10)
    u = np.zeros(5)
    assert not _rescue_due(19, u, np.inf, False, opts)
    assert _rescue_due(20, u, np.inf, False, opts)
    assert _rescue_due(20, u, 2.0 * RESCUE_NEAR * 1e-6, False, opts)
    assert not _rescue_due(20, u, 2e-6, False, opts)            # 2 tol at 20: about to converge
    assert not _rescue_due(22, u, np.inf, True, opts)           # plain verification steps report no distance yet
    assert _rescue_due(30, u, 2e-6, True, opts)
    assert not _rescue_due(1000, u, np.inf, False, IterationOptions(rescue_after=None))
    assert _rescue_due(0, u, np.inf, False, IterationOptions(rescue_after=0))
    # the earlier trigger: once an edge's force density is below VANISHING_SHARE of the largest
    early = IterationOptions(tol=1e-6, rescue_after=30, rescue_vanishing_after=20)
    vanishing = np.array([0.0, np.log(0.1 * VANISHING_SHARE)])
    assert not _rescue_due(25, u, np.inf, False, early) and _rescue_due(20, vanishing, np.inf, False, early)
    assert not _rescue_due(19, vanishing, np.inf, False, early) and _rescue_due(30, u, np.inf, False, early)
    assert not _rescue_due(20, vanishing, 2e-6, False, early) and _rescue_due(30, vanishing, 2e-6, False, early)
