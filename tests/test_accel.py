"""The weight iteration's helpers (formfind.accel): the prediction that ends a stagnated run early."""
from __future__ import annotations

import numpy as np

from formfind.accel import STALL_PROBE, _plain_steps_needed


def test_plain_steps_needed_closed_form():
    # contraction 0.5: remaining distance change * rho / (1 - rho) = change; halving it 10 times reaches 1e-3 of it
    steps, rho = _plain_steps_needed([0.5] * STALL_PROBE, 1e-3, 1e-6)
    assert rho == 0.5
    np.testing.assert_allclose(steps, np.log(1e-3) / np.log(0.5), rtol=1e-12)


def test_plain_steps_needed_uses_the_typical_ratio_and_waits_for_enough_steps():
    assert _plain_steps_needed([0.9] * (STALL_PROBE - 1), 1e-3, 1e-6) is None
    ratios = [0.9] * (STALL_PROBE - 2) + [5.0, 5.0]   # two outliers do not make the run hopeless
    steps, rho = _plain_steps_needed(ratios, 1e-3, 1e-6)
    assert rho == 0.9 and np.isfinite(steps)
    assert _plain_steps_needed([1.0] * STALL_PROBE, 1e-3, 1e-6)[0] == np.inf
    assert _plain_steps_needed([0.9] * STALL_PROBE, 1e-9, 1e-6)[0] == 0.0
