"""Newton-Krylov steps and the Gram-matrix Anderson memory (formfind.accel), and the thrust Jacobian."""
import numpy as np
import pytest

import formfind.accel as accel
from formfind.accel import AndersonMemory, _arnoldi, _shifted_solution, resolve_accel
from formfind.structures import load_structure
from formfind.thrust import ThrustNetwork, form_find


def _captured_evaluate(monkeypatch, run):
    """The ``evaluate`` closure a solver hands to the iteration, and its ``u0``; ``run()`` starts the solver."""
    box = {}
    original = accel._iterate_weights

    def spy(evaluate, u0, *a, **k):
        box["evaluate"], box["u0"] = evaluate, u0
        return original(evaluate, u0, *a, **k)

    monkeypatch.setattr(accel, "_iterate_weights", spy)
    run()
    return box["evaluate"], box["u0"]


def _check_jvp_against_central_differences(evaluate, u0, seed):
    """``J v`` of ``R(u) = log w + f - u`` against central differences at a random point; returns the evaluation."""
    rng = np.random.default_rng(seed)
    u = u0 + rng.normal(0.0, 0.3, len(u0))
    v = rng.normal(0.0, 1.0, len(u))

    def residual(uu):
        ev = evaluate(uu)
        return np.log(ev.w) + ev.f - uu

    h = 1e-6
    fd = (residual(u + h * v) - residual(u - h * v)) / (2 * h)
    ev = evaluate(u)
    jv = ev.extra["jvp"](v)
    assert np.abs(jv - fd).max() <= 1e-6 * np.abs(fd).max()
    return ev


@pytest.mark.parametrize("name,rise", [("pavilion-vault", None), ("fan-vault", None), ("barrel-vault", 2.0)])
def test_thrust_jacobian_matches_central_differences(monkeypatch, name, rise):
    net = ThrustNetwork.from_structure(load_structure(name, size=120))
    evaluate, u0 = _captured_evaluate(monkeypatch, lambda: form_find(net, max_iters=1, rise=rise))
    ev = _check_jvp_against_central_differences(evaluate, u0, seed=3)
    # R(u + s) = R(u) - s: scaling every weight leaves G unchanged (the thrust scale absorbs it)
    assert np.allclose(ev.extra["jvp"](np.ones(len(u0))), -1.0, atol=1e-8)


@pytest.mark.parametrize("kind", ["planar", "space"])
def test_laplace_jacobian_matches_central_differences(monkeypatch, kind):
    """perfect_laplacian's J v (Algorithm 1 on log-weights): planar (normalised weights, g = 0) and in space
    (eq. 10's mean-curvature right-hand side, weights not normalised)."""
    from formfind.perfect import perfect_laplacian
    from formfind.testing import delaunay_square, spherical_cap_quads
    mesh = delaunay_square(60, rng=1) if kind == "planar" else spherical_cap_quads(6, rng=2)
    evaluate, u0 = _captured_evaluate(monkeypatch, lambda: perfect_laplacian(mesh, max_iters=1))
    ev = _check_jvp_against_central_differences(evaluate, u0, seed=0)
    if kind == "planar":
        # x does not change with the scale of w, and the normalisation absorbs it: R(u + s) = R(u) - s
        assert np.allclose(ev.extra["jvp"](np.ones(len(u0))), -1.0, atol=1e-8)


def test_newton_on_a_planar_grid_reaches_the_anderson_fixed_point_in_fewer_iterations():
    """The bench's graded tensor-product grid (a regular subdivision: the fixed point is the input). The
    update itself is compared (``steady="off"``): by default both jump to linear-precision weights first."""
    from formfind.bench import _planar_grid
    from formfind.perfect import perfect_laplacian
    mesh = _planar_grid(400)
    fixed = mesh.boundary_vertex_mask.copy()
    runs = {a: perfect_laplacian(mesh, fixed=fixed, tol=1e-8, accel=a, check_existence=False, steady="off")
            for a in ("newton", "anderson", "none")}
    runs["jump"] = perfect_laplacian(mesh, fixed=fixed, tol=1e-8, check_existence=False)
    assert all(r.converged for r in runs.values())
    assert runs["newton"].iterations * 3 <= runs["anderson"].iterations
    assert runs["jump"].iterations * 3 <= runs["newton"].iterations
    for r in runs.values():   # every one returns the input: the plan of a regular subdivision is its own fixed point
        assert r.deviation["deviation_max"] <= 1e-7


def test_stale_jacobian_is_refused(monkeypatch):
    net = ThrustNetwork.from_structure(load_structure("pavilion-vault", size=80))
    evaluate, u0 = _captured_evaluate(monkeypatch, lambda: form_find(net, max_iters=1))
    ev = evaluate(u0)
    evaluate(u0 + 0.1)                     # refactorises the shared system
    with pytest.raises(RuntimeError, match="stale"):
        ev.extra["jvp"](np.ones(len(u0)))


def test_arnoldi_solves_a_shifted_linear_system():
    rng = np.random.default_rng(0)
    n = 30
    A = -np.eye(n) + 0.3 * rng.normal(size=(n, n)) / np.sqrt(n)
    b = rng.normal(size=n)
    V, H, beta = _arnoldi(lambda v: A @ v, b, kmax=n, rtol=1e-13)
    for mu in (0.0, 0.5):
        d = _shifted_solution(V, H, beta, mu)
        assert np.allclose((A - mu * np.eye(n)) @ d, b, atol=1e-9 * np.linalg.norm(b))


def test_anderson_memory_matches_least_squares():
    rng = np.random.default_rng(1)
    m, cap = 50, 4
    mem = AndersonMemory(m, cap)
    us = [rng.normal(size=m) for _ in range(cap + 1)]
    gs = [rng.normal(size=m) for _ in range(cap + 1)]
    alive = np.ones(m, dtype=bool)
    for u, g in zip(us, gs):
        mem.push(u, g, alive)
    dG = np.diff(np.asarray(gs), axis=0)
    dR = dG - np.diff(np.asarray(us), axis=0)
    gamma = np.linalg.lstsq(dR.T, gs[-1] - us[-1], rcond=None)[0]
    assert np.allclose(mem.extrapolate(), gs[-1] - gamma @ dG, atol=1e-10)
    # a ring buffer: one more push drops the oldest pair
    u, g = rng.normal(size=m), rng.normal(size=m)
    mem.push(u, g, alive)
    us2, gs2 = us[1:] + [u], gs[1:] + [g]
    dG = np.diff(np.asarray(gs2), axis=0)
    dR = dG - np.diff(np.asarray(us2), axis=0)
    gamma = np.linalg.lstsq(dR.T, g - u, rcond=None)[0]
    assert np.allclose(mem.extrapolate(), g - gamma @ dG, atol=1e-10)


def test_resolve_accel():
    assert resolve_accel("auto", 100) == "newton"
    assert resolve_accel("auto", accel.NEWTON_AUTO_MAX_EDGES + 1) == "anderson"
    assert resolve_accel("none", 10) == "none"


@pytest.mark.parametrize("name", ["pavilion-vault", "fan-vault"])
def test_newton_reaches_the_plain_fixed_point_in_far_fewer_iterations(name):
    net = ThrustNetwork.from_structure(load_structure(name, size=150))
    plain = form_find(net, accel="none", tol=1e-9, max_iters=20000)
    newton = form_find(net, accel="newton", tol=1e-9)
    assert plain.converged and newton.converged
    assert newton.extra["newton_steps"] > 0
    assert newton.method == "update+newton"
    assert np.abs(newton.vertices - plain.vertices).max() <= 1e-7 * net.mesh.bbox_diagonal
    assert newton.residual_max_rel <= 1e-12
    assert newton.iterations * 10 <= plain.iterations, (newton.iterations, plain.iterations)
