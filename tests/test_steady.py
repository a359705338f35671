"""The steady state of the update as a convex program (formfind.steady) and the jump to it (steady=...).

Checked against closed forms (a two-link arch), against the update's own fixed point reached without the
jump (the KKT identity the module rests on), and for what the jump must not change: every returned iterate is an
exact compression-only pair, and the fixed point reached is the same.
"""
from __future__ import annotations

import numpy as np
import pytest

from formfind import PolygonMesh
from formfind.errors import OptionError
from formfind.metrics import residual_max_rel
from formfind.steady import SteadyStateProgram, clarabel_available
from formfind.structures import load_structure
from formfind.thrust import (ThrustNetwork, _find_scale, _scale_position_error, _scale_tolerance_for_positions,
                              form_find)

SOLVERS = ["interior", pytest.param("clarabel", marks=pytest.mark.skipif(not clarabel_available(),
                                                                         reason="clarabel not installed"))]


def _grid_vault(size=81):
    """The catalogue's pavilion vault (a quad grid supported on its boundary) at ``size`` vertices."""
    return ThrustNetwork.from_structure(load_structure("pavilion-vault", size=size))


def _grid_quads(nx: int, ny: int) -> list:
    """Counter-clockwise quads of an nx x ny vertex grid numbered ``ny * i + j`` (i along x, j along y)."""
    return [[ny * i + j, ny * (i + 1) + j, ny * (i + 1) + j + 1, ny * i + j + 1]
            for i in range(nx - 1) for j in range(ny - 1)]


def _program(net):
    mesh = net.mesh
    supp = net.support_mask
    active = ~(supp[mesh.edges[:, 0]] & supp[mesh.edges[:, 1]])
    free = np.flatnonzero(~supp)
    prog = SteadyStateProgram(mesh.vertices, mesh.edges[active], free, mesh.edge_lengths()[active])
    return prog, active, free


@pytest.mark.parametrize("solver", SOLVERS)
def test_two_link_arch_closed_form(solver):
    """Supports at (+-a, 0, 0), one free vertex with load P, links of input length L: at scale c the vertex stands
    at height h = sqrt(c^2 L^2 - a^2) on the axis and each link carries w = P / (2 h)."""
    a, h0, P = 3.0, 4.0, 7.0
    V = np.array([[-a, 0, 0], [0, 0, h0], [a, 0, 0]], dtype=float)
    mesh = PolygonMesh.from_faces(V, [], lines=np.array([[0, 1], [1, 2]]))
    L = np.hypot(a, h0)
    prog = SteadyStateProgram(V, mesh.edges, np.array([1]), mesh.edge_lengths())
    for c in (0.8, 1.0, 1.3):
        st = prog.solve(c, np.array([P]), solver=solver)
        h = np.sqrt((c * L) ** 2 - a ** 2)
        np.testing.assert_allclose(st.x[1], [0.0, 0.0, h], atol=1e-7 * L)
        np.testing.assert_allclose(st.w, P / (2 * h), rtol=1e-5)
        assert not st.slack.any()
    # links too short to span the supports: no steady state
    assert prog.solve(0.5 * a / L, np.array([P]), solver=solver) is None
    with pytest.raises(OptionError, match="solver"):
        prog.solve(1.0, np.array([P]), solver="simplex")


@pytest.mark.skipif(not clarabel_available(), reason="clarabel not installed")
@pytest.mark.parametrize("name,c", [("dome-tri", 0.99935), ("barrel-vault", 1.001), ("cross-vault", 0.98)])
def test_interior_point_agrees_with_clarabel(name, c):
    """formfind's interior point (reduced 3 n_free-row Newton systems) against Clarabel's cone program, an
    independent solver of the same program: same positions and slack links, and after the Newton refinement the
    same steady state to the rounding level."""
    net = ThrustNetwork.from_structure(load_structure(name, size=300))
    prog, active, free = _program(net)
    F = net.vertex_loads()[free]
    ours, ref = prog.solve(c, F), prog.solve(c, F, solver="clarabel")
    assert ours is not None and ref is not None
    diag = net.mesh.bbox_diagonal
    assert np.abs(ours.x - ref.x).max() <= 1e-6 * diag
    assert np.abs(ours.w - ref.w).max() <= 1e-4 * ref.w.max()
    assert np.array_equal(ours.slack, ref.slack)
    a, b = prog.refine(ours, c, F), prog.refine(ref, c, F)
    assert np.abs(a.x - b.x).max() <= 1e-11 * diag
    assert np.abs(a.w - b.w).max() <= 1e-9 * b.w.max()


def test_interior_point_warm_start():
    """Started from the exact steady state at a nearby scale (the root search's continuation) the interior point
    needs a few iterations, not a cold start's 10-20, and finds the same optimum."""
    net = ThrustNetwork.from_structure(load_structure("dome-tri", size=300))
    prog, active, free = _program(net)
    F = net.vertex_loads()[free]
    cold = prog.solve(0.9994, F)
    near = prog.refine(prog.solve(0.9993, F), 0.9993, F)
    warm = prog.solve(0.9994, F, start=near)
    assert cold is not None and warm is not None and near is not None
    assert warm.iterations < cold.iterations
    assert np.abs(warm.x - cold.x).max() <= 1e-6 * net.mesh.bbox_diagonal


def test_refinement_makes_the_interior_point_exact():
    """Newton on the active set takes the interior point (multipliers to ~1e-6) to the rounding level: the two-link
    arch's force density exactly, and on a dome whose lower hoops vanish the links that carry force at exactly
    c |ê| and in balance to 1e-12 of the largest edge force."""
    a, h0, P = 3.0, 4.0, 7.0
    V = np.array([[-a, 0, 0], [0, 0, h0], [a, 0, 0]], dtype=float)
    mesh = PolygonMesh.from_faces(V, [], lines=np.array([[0, 1], [1, 2]]))
    prog = SteadyStateProgram(V, mesh.edges, np.array([1]), mesh.edge_lengths())
    c = 0.8
    exact = prog.refine(prog.solve(c, np.array([P])), c, np.array([P]))
    h = np.sqrt((c * np.hypot(a, h0)) ** 2 - a ** 2)
    np.testing.assert_allclose(exact.w, P / (2 * h), rtol=1e-13)
    np.testing.assert_allclose(exact.x[1], [0.0, 0.0, h], rtol=0, atol=1e-14 * h)

    net = ThrustNetwork.from_structure(load_structure("dome-tri", size=150))
    prog, active, free = _program(net)
    F = net.vertex_loads()[free]
    c = 0.99935
    rough = prog.solve(c, F)
    st = prog.refine(rough, c, F)
    assert st is not None and st.slack.sum() >= 24
    e = st.x[prog.edges[:, 1]] - st.x[prog.edges[:, 0]]
    length = np.linalg.norm(e, axis=1)
    carrying = ~st.slack
    np.testing.assert_allclose(length[carrying], c * prog.length_hat[carrying], rtol=1e-12)
    assert np.all(length[st.slack] <= c * prog.length_hat[st.slack] * (1 + 3e-6))
    assert np.all(st.w >= 0)
    balance = prog._balance(prog.incidence_free, st.w, e, F)
    assert np.abs(balance).max() <= 1e-12 * np.abs(st.w[:, None] * e).max()
    assert np.abs(st.x - rough.x).max() <= 1e-5 * net.mesh.bbox_diagonal


def test_program_optimum_satisfies_the_fixed_point_conditions():
    """KKT of the program = fixed point of eq. 8: equilibrium under the loads with w >= 0, every link no longer
    than c |ê|, and the links that carry force at exactly c |ê|."""
    net = _grid_vault()
    prog, active, free = _program(net)
    F = net.vertex_loads()
    c = 0.995
    st = prog.solve(c, F[free])
    E = prog.edges
    e = st.x[E[:, 1]] - st.x[E[:, 0]]
    length = np.linalg.norm(e, axis=1)
    assert np.all(st.w >= 0)
    assert np.all(length <= c * prog.length_hat * (1 + 1e-7))
    carrying = st.w > 1e-3 * st.w.max()
    np.testing.assert_allclose(length[carrying], c * prog.length_hat[carrying], rtol=1e-6)
    w_full = np.zeros(net.mesh.n_edges)
    w_full[active] = st.w
    target = np.zeros((net.mesh.n_vertices, 3))
    target[free, 2] = -F[free]
    assert residual_max_rel(st.x, w_full, net.mesh.edges, ~net.support_mask, target) <= 1e-5   # interior point


def test_program_reproduces_the_updates_own_fixed_point():
    """Without the jump the update converges (tol 1e-10) on the grid vault; the program at that thrust scale
    has the same positions and force densities (to the interior-point tolerance)."""
    net = _grid_vault()
    r = form_find(net, tol=1e-10, steady="off")
    assert r.converged and r.extra["steady_state"] == {}
    prog, active, free = _program(net)
    c = 1.0 / r.extra["thrust_scale"]
    st = prog.solve(c, r.loads[free])
    diag = net.mesh.bbox_diagonal
    assert np.abs(st.x - r.vertices).max() <= 1e-6 * diag
    w = r.weights[active]
    heavy = w > 1e-3 * w.max()
    np.testing.assert_allclose(st.w[heavy], w[heavy], rtol=1e-4)


@pytest.mark.parametrize("name", ["dome-tri", "dome-quad", "pavilion-vault-noisy"])
def test_jump_reaches_the_same_fixed_point_exactly(name):
    """dome-tri stalled (and dome-quad, the noisy vault took 100-150 iterations) without the jump; with it, at the
    start or once edges vanish, the runs converge to the same fixed point, and every iterate is exact."""
    net = ThrustNetwork.from_structure(load_structure(name, size=150))
    runs = {}
    for mode in ("auto", "start"):
        seen = []
        r = form_find(net, steady=mode, max_iters=3000,
                      callback=lambda info: seen.append((info["residual"], info["w"].min())) and False)
        assert r.converged, (mode, r.message)
        assert r.method.endswith("+steady") and "jumped to the steady state" in r.message
        info = r.extra["steady_state"]
        assert info["status"] == "solved" and info["jumped_at"] >= 1 and info["programs"] >= 1
        assert info["scale_mismatch"] <= 1e-6
        assert max(s[0] for s in seen) <= 1e-9 and min(s[1] for s in seen) > 0
        assert r.residual_max_rel <= 1e-9 and r.weights[r.active].min() > 0
        runs[mode] = r
    assert runs["start"].extra["steady_state"]["jumped_at"] == 1
    dx = np.abs(runs["auto"].vertices - runs["start"].vertices).max() / net.mesh.bbox_diagonal
    assert dx <= 5e-6


def test_stalled_dome_converges_with_the_jump_and_not_without():
    net = ThrustNetwork.from_structure(load_structure("dome-tri", size=150))
    off = form_find(net, steady="off", max_iters=3000, backend="splu")
    on = form_find(net, max_iters=3000, backend="splu")
    assert not off.converged and off.status in ("stalled", "max_iters")   # which: rounding (test_thrust)
    assert on.converged and on.iterations < 200
    # the stalled state was near (it is an exact pair, just not the fixed point yet)
    assert np.abs(on.vertices - off.vertices).max() <= 1e-3 * net.mesh.bbox_diagonal


def test_jump_with_a_rise():
    net = _grid_vault()
    r = form_find(net, rise=3.0, steady="start")
    assert r.converged and r.extra["steady_state"]["status"] == "solved"
    assert r.rise == pytest.approx(3.0, rel=1e-9)
    ref = form_find(net, rise=3.0, steady="off", tol=1e-9)
    assert np.abs(r.vertices - ref.vertices).max() <= 5e-6 * net.mesh.bbox_diagonal


def test_plain_update_stays_plain_and_unknown_mode_is_refused():
    net = _grid_vault(size=25)
    r = form_find(net, accel="none", steady="start")
    assert r.extra["steady_state"] == {} and r.method == "update"
    with pytest.raises(OptionError, match="steady"):
        form_find(net, steady="always")


def test_find_scale_brackets_steep_and_infeasible_gaps():
    calls = []

    def gap(c):                      # t(c) - c, decreasing, steep, no solution below c = 0.9
        calls.append(c)
        return None if c < 0.9 else -20.0 * (c - 0.99731)

    c = _find_scale(gap, 0.5, 30, 1e-10)
    assert c == pytest.approx(0.99731, rel=1e-9)
    assert len(calls) <= 30
    assert _find_scale(lambda c: None, 1.0, 5, 1e-10) is None       # nothing solvable at the input's lengths
    linear = _find_scale(lambda c: 0.5 * (1.2 - c), 1.0, 10, 1e-12)
    assert linear == pytest.approx(1.2, rel=1e-11)
    # curved like dome-tri's t(c) - c near its root: once bracketed, the secant of the last two scales finishes
    # (regula falsi with the stale first scale needed one more)
    calls.clear()

    def curved(c):
        calls.append(c)
        return -2.2 * (c - 0.99877) - 400.0 * (c - 0.99877) ** 2

    assert _find_scale(curved, 0.99733, 30, 1e-12) == pytest.approx(0.99877, rel=1e-12)
    assert len(calls) <= 8


    # with the slope the first program's tangent predicts, the first step is a Newton step: the linear gap's root
    # in the second evaluation (a tenth of the gap would take four), and a wrong sign falls back to that tenth
    calls.clear()
    line = lambda c: calls.append(c) or -2.2 * (c - 0.99877)      # noqa: E731
    assert _find_scale(line, 0.99733, 30, 1e-12, slope_at=lambda c: -2.2) == pytest.approx(0.99877, rel=1e-12)
    assert len(calls) == 2
    calls.clear()
    assert _find_scale(line, 0.99733, 30, 1e-12, slope_at=lambda c: 3.0) == pytest.approx(0.99877, rel=1e-12)
    assert calls[1] == pytest.approx(0.99733 + 0.1 * 2.2 * (0.99877 - 0.99733), rel=1e-14)


def test_find_scale_from_an_infeasible_start_goes_to_the_input_lengths_then_newton():
    """A first scale whose program is not solved (links too short to span the supports) sent the search halfway
    to c = 1 each time (0.950, 0.975, 0.988 when the root was at 0.996: three failures, and the search gave up).
    It now evaluates c = 1 (the input's own lengths, always feasible) next, and from there Newton's step on the
    program's tangent where that stays above the infeasible scale."""
    calls = []

    def gap(c):                      # nothing solvable below 0.99, the root at 0.996
        calls.append(c)
        return None if c < 0.99 else -2.0 * (c - 0.996)

    c = _find_scale(gap, 0.95, 20, 1e-12, slope_at=lambda c: -2.0)
    assert c == pytest.approx(0.996, rel=1e-12)
    assert calls[:3] == [0.95, 1.0, pytest.approx(0.996, rel=1e-12)]
    assert sum(x < 0.99 for x in calls) == 1                 # one infeasible program, not three
    # a Newton step from c = 1 that lands below the infeasible scale is not taken: halfway instead
    calls.clear()
    assert _find_scale(gap, 0.985, 20, 1e-12, slope_at=lambda c: -0.1) == pytest.approx(0.996, rel=1e-12)
    assert calls[:3] == [0.985, 1.0, pytest.approx(0.9925)]


def test_scale_tangent_closed_form_and_finite_differences():
    """dw/dc of the interior point's solution: the two-link arch has w(c) = P / (2 h), h = sqrt(c^2 L^2 - a^2), so
    dw/dc = -P c L^2 / (2 h^3); on the pavilion vault it matches central differences of two programs on the
    links that carry force to a few percent."""
    a, h0, P = 3.0, 4.0, 7.0
    V = np.array([[-a, 0, 0], [0, 0, h0], [a, 0, 0]], dtype=float)
    mesh = PolygonMesh.from_faces(V, [], lines=np.array([[0, 1], [1, 2]]))
    L = np.hypot(a, h0)
    prog = SteadyStateProgram(V, mesh.edges, np.array([1]), mesh.edge_lengths())
    assert prog.scale_tangent(1.0, np.array([P])) is None            # nothing solved yet
    for c in (0.8, 1.0, 1.3):
        prog.solve(c, np.array([P]))
        h = np.sqrt((c * L) ** 2 - a ** 2)
        # the central path's tangent at the interior point's last iterate: the optimum's to about 1e-4
        np.testing.assert_allclose(prog.scale_tangent(c, np.array([P])), -P * c * L ** 2 / (2 * h ** 3), rtol=1e-3)
    net = _grid_vault(size=81)
    prog, active, free = _program(net)
    loads = net.vertex_loads()[free]
    c, dc = 1.0, 1e-5
    st = prog.solve(c, loads)
    tangent = prog.scale_tangent(c, loads)
    hi, lo = prog.solve(c + dc, loads), prog.solve(c - dc, loads)
    central = (hi.w - lo.w) / (2 * dc)
    carrying = ~st.slack & ~hi.slack & ~lo.slack & (st.w > 1e-3 * st.w.max())
    assert carrying.sum() > 0.5 * len(st.w)
    # the reduced matrix's condition grows like 1 / mu at the last iterate: a few digits only (1.1e-2 measured),
    # plenty for a Newton step on the scale
    error = np.linalg.norm(tangent[carrying] - central[carrying]) / np.linalg.norm(central[carrying])
    assert error <= 0.05, error


def test_search_gives_up_and_the_run_goes_on_as_without_the_jump(monkeypatch):
    """Where the interior point does not solve the program (nearly infeasible near the scale searched), the search
    stops (here after the iterate's scale and the input's lengths, c = 1, beyond which it does not search up) and
    the run continues exactly as it would without the jump."""
    import formfind.steady as steady

    net = ThrustNetwork.from_structure(load_structure("dome-quad", size=150))
    off = form_find(net, steady="off", max_iters=3000)
    monkeypatch.setattr(steady.SteadyStateProgram, "solve", lambda self, c, loads, time_limit=None, **kw: None)
    r = form_find(net, max_iters=3000)
    info = r.extra["steady_state"]
    # two scales tried, each warm-started from the iterate and then cold from the input
    assert info["programs"] == 4 and info["status"].startswith("not used") and info["jumped_at"] is None
    assert not r.method.endswith("+steady") and r.status == off.status
    assert np.array_equal(r.vertices, off.vertices) and np.array_equal(r.weights, off.weights)


@pytest.mark.parametrize("path", ["augmented", "pardiso-indefinite"])
@pytest.mark.parametrize("name,c", [("dome-tri", 0.99935), ("barrel-vault", 1.001)])
def test_large_network_newton_paths_agree_with_the_saddle_factorisation(monkeypatch, path, name, c):
    """From 2e4 rows the refinement's Newton systems go through augmented-Lagrangian iterations on the SPD
    block matrix, and where those stop short (or below that size) through the saddle-point factorisation, which
    is PARDISO's symmetric indefinite one from 1.5e5 rows: forced here on a small network, each gives the qdldl
    saddle path's exact steady state."""
    import formfind.steady as steady
    from formfind.solvers import available_backends

    if path == "pardiso-indefinite" and "pardiso" not in available_backends():
        pytest.skip("pypardiso not installed")
    net = ThrustNetwork.from_structure(load_structure(name, size=300))
    prog, active, free = _program(net)
    F = net.vertex_loads()[free]
    rough = prog.solve(c, F)
    reference = prog.refine(rough, c, F)
    if path == "augmented":
        monkeypatch.setattr(steady, "SADDLE_AUGMENTED_MIN", 0)
    else:
        monkeypatch.setattr(steady, "SADDLE_PARDISO_MIN", 0)
    other = prog.refine(rough, c, F)
    assert reference is not None and other is not None
    assert np.array_equal(other.slack, reference.slack)
    assert np.abs(other.x - reference.x).max() <= 1e-12 * net.mesh.bbox_diagonal
    assert np.abs(other.w - reference.w).max() <= 1e-9 * reference.w.max()


# found by a random property run (2026-12-20): a 4 x 6 grid vault supported all round, its eight free vertices
# lifted and perturbed in plan (a narrow strip: 1 m between the two free rows, 12 m long)
STRIP_V = np.array([
    [0, 0, 0], [0, 2.4, 0], [0, 4.8, 0], [0, 7.2, 0], [0, 9.6, 0], [0, 12, 0], [1, 0, 0],
    [1.00255471, 2.40534771, 0.85584737], [0.9964694, 4.79451449, 1.27724459], [1.00273333, 7.19873428, 1.28185715],
    [1.00099584, 9.59291779, 0.85564547], [1, 12, 0], [2, 0, 0], [1.9975495, 2.39994877, 0.85436264],
    [2.00202708, 4.80074732, 1.27876638], [1.99692875, 7.20686599, 1.28134657], [1.99718484, 9.59886858, 0.85483318],
    [2, 12, 0], [3, 0, 0], [3, 2.4, 0], [3, 4.8, 0], [3, 7.2, 0], [3, 9.6, 0], [3, 12, 0]], dtype=float)
STRIP_FREE_VERTICES = (7, 8, 9, 10, 13, 14, 15, 16)


def _strip_vault():
    from formfind.loads import LoadCase
    faces = _grid_quads(4, 6)
    supports = [k for k in range(24) if k not in STRIP_FREE_VERTICES]
    return ThrustNetwork(PolygonMesh.from_faces(STRIP_V, faces), supports,
                         LoadCase(thickness=0.05078125, unit_weight=10.0))


def test_jump_leaves_no_slack_link_stretched():
    """Section 3.3: at the steady state a vanished edge is no longer than ``c |ê|`` (it would shrink further);
    a longer one would grow back, from the weight floor by its stretch per iteration - in effect never. The
    refinement's continuation to a new scale let a slack link end 8.1e-7 too long (its tolerance for degenerate
    links was 1e-6), and the run claimed convergence at tol 1e-8 one iteration later, 1.2e-5 of the diagonal from
    the steady state, in which every link of this vault carries force. Now the link joins the active set."""
    net = _strip_vault()
    e = net.mesh.edges
    length_hat = net.mesh.edge_lengths()
    runs = {accel: form_find(net, tol=1e-8, max_iters=400, accel=accel, backend="splu")
            for accel in ("anderson", "newton")}
    for accel, r in runs.items():
        assert r.converged and r.extra["steady_state"]["jumped_at"] is not None, (accel, r.message)
        ratio = np.linalg.norm(r.vertices[e[:, 1]] - r.vertices[e[:, 0]], axis=1) / length_hat
        w = r.weights / r.weights.max()
        carrying = r.active & (w > 1e-6)
        c = float(np.median(ratio[carrying]))
        vanished = r.active & ~carrying
        assert np.all(ratio[vanished] <= c * (1.0 + 1e-9)), (accel, ratio[vanished] / c - 1.0)
    d = np.abs(runs["anderson"].vertices - runs["newton"].vertices).max() / net.mesh.bbox_diagonal
    assert d <= 1e-6, d


def test_scale_position_error_is_the_gap_over_its_slope_times_the_positions_sensitivity():
    """Linear model: gap(c) = -s (c - c*), positions x(c) = x* + k (c - c*) v with |v|_max = 1 on a diagonal D.
    The estimate from the two nearest scales is exactly k |gap / s| / D, and the tolerance asked brings it to
    half the share asked for; a position error within the share asks for nothing."""
    c_star, s, k, D = 0.98, 2.5, 400.0, 2.0
    v = np.array([[0.0, 0.0, 0.0], [0.3, -1.0, 0.5]])

    def entry(c):
        return (None, -s * (c - c_star), 0, k * (c - c_star) * v)

    found = {c: entry(c) for c in (0.9, c_star + 1e-9, c_star + 4e-9)}
    err = _scale_position_error(found, D)
    assert err == pytest.approx(k * 1e-9 / D, rel=1e-6)
    mismatch = s * 1e-9 / (c_star + 1e-9)
    asked = _scale_tolerance_for_positions(found, D, 3e-9, rtol=3e-9)
    assert asked == pytest.approx(0.5 * mismatch * 3e-9 / err, rel=1e-9)
    assert _scale_tolerance_for_positions(found, D, 1e-6, rtol=3e-9) is None
    assert _scale_position_error({0.9: entry(0.9)}, D) is None
    # a single scale: slope and sensitivity from its program's tangent
    single = {c_star + 1e-9: entry(c_star + 1e-9)}
    assert _scale_position_error(single, D, {c_star + 1e-9: (-s, k * 1.0 / D)}) == pytest.approx(err, rel=1e-6)
    assert _scale_position_error(single, D, {0.5: (-s, k / D)}) is None


def test_find_scale_continued_from_a_previous_scale_takes_the_secant_at_once():
    calls = []
    line = lambda c: calls.append(c) or -2.2 * (c - 0.99877)      # noqa: E731
    c = _find_scale(line, 0.99870, 10, 1e-14, previous=(0.99860, -2.2 * (0.99860 - 0.99877)))
    assert c == pytest.approx(0.99877, rel=1e-14)
    assert len(calls) == 2          # the start, then the secant through it and the previous scale: the root


def test_scale_searched_until_the_positions_it_moves_are_within_tolerance(monkeypatch):
    """The strip vault's positions move 830 diagonals per unit of the thrust scale, and the update contracts by
    only 1 - 1e-5 along it: a claim at tol 1e-8 from a scale 2.3e-9 off (the search's old end, 0.3 tol) was
    1.6e-7 of the diagonal from the fixed point. The search now goes on while its estimated position error is
    over 0.3 tol: both accelerations claim within tol of a run whose scale is 1e-15 off, and the estimate
    reported in steady_state is within 0.3 tol."""
    import formfind.thrust as thrust
    net = _strip_vault()
    diag = net.mesh.bbox_diagonal
    claims = {accel: form_find(net, tol=1e-8, max_iters=400, accel=accel, backend="splu")
              for accel in ("newton", "anderson")}
    monkeypatch.setattr(thrust, "STEADY_SCALE_TOL", 1e-14)
    monkeypatch.setattr(thrust, "STEADY_SCALE_SHARE", 1e-9)
    reference = form_find(net, tol=1e-8, max_iters=400, backend="splu")
    assert reference.converged and reference.extra["steady_state"]["scale_mismatch"] <= 1e-13
    for accel, r in claims.items():
        assert r.converged, (accel, r.message)
        assert r.extra["steady_state"]["scale_position_error"] <= 0.3e-8, r.extra["steady_state"]
        d = float(np.abs(r.vertices - reference.vertices).max()) / diag
        assert d <= 1e-8, (accel, d)


def test_a_claim_before_the_jump_is_checked_against_the_steady_state():
    """At tol 1e-6 the strip vault met the stopping rule after 18 iterations, before any jump, 2.4e-5 of the
    diagonal from its fixed point: its heavy links' length ratios still spread 1.4e-7, on a mode the update
    contracts by 1 - 1e-5 an iteration (10000 plain steps bring the spread only to 1.2e-7), under a faster one
    the stopping rule's ratios saw. The claim is now checked against the steady state of the convex program (a
    refinement from the claim where that converges, else the program): here 2.4e-5 away, so the run jumps and
    claims within tol. With ``steady="off"`` there is no check and the old claim stands (documented)."""
    net = _strip_vault()
    r = form_find(net, tol=1e-6, max_iters=400, backend="splu")
    reference = form_find(net, tol=1e-10, max_iters=400, backend="splu")
    unchecked = form_find(net, tol=1e-6, max_iters=400, backend="splu", steady="off")
    assert r.converged and reference.converged and unchecked.converged
    assert r.extra["claim_check_distance"] > 1e-5 and r.extra["steady_state"]["jumped_at"] is not None
    diag = net.mesh.bbox_diagonal
    assert float(np.abs(r.vertices - reference.vertices).max()) / diag <= 1e-6
    assert float(np.abs(unchecked.vertices - reference.vertices).max()) / diag > 1e-5
    assert "claim_check_distance" not in unchecked.extra


def test_a_claim_near_the_steady_state_is_checked_by_a_refinement_alone():
    """The pavilion vault claims without a jump; the check refines the claim itself (no interior point) and
    finds the steady state within tol: same iterations and positions as without the check."""
    net = _grid_vault(size=144)
    r = form_find(net, tol=1e-6, backend="splu")
    assert r.converged and r.extra["steady_state"].get("jumped_at") is None
    assert r.extra["steady_state"]["programs"] == 0 and r.extra["steady_state"]["claim_refined"]
    assert r.extra["claim_check_distance"] <= 1e-6 and "steady state of the convex program is" in r.message


# found by sampling claims against their own update (2026-12-20): a 4 x 4 grid supported all round, its four
# free vertices lifted and moved in plan
STEEP_FREE = {5: [0.6562451183419946, 2.569965978076154, 0.23414804954062238],
              6: [0.6751143672980012, 5.134983703283197, 0.24073112008570427],
              9: [1.326527350267681, 2.6361916132161243, 0.24023155561758672],
              10: [1.3220824754348968, 5.1697055149587285, 0.23965745580106554]}


def test_a_steep_scale_gap_is_bracketed_until_the_jump_can_be_made():
    """``t(c) - c`` has a slope of about 10 here: at tol 1e-6 the bracket closed 3e-7 wide with the gap still
    2.9e-6, over the 1e-6 a jump needs, so the run went on without it and stopped at 3000 iterations. The search
    now narrows the bracket further; one more continuation finds the root (2.3e-10) and the run converges in 35
    iterations, at the fixed point a run at tol 1e-10 reaches."""
    from formfind.loads import LoadCase
    xs, ys = np.linspace(0.0, 2.0, 4), np.linspace(0.0, 7.775954545569929, 4)
    V = np.array([[x, y, 0.0] for x in xs for y in ys])
    for k, p in STEEP_FREE.items():
        V[k] = p
    faces = _grid_quads(4, 4)
    net = ThrustNetwork(PolygonMesh.from_faces(V, faces), [k for k in range(16) if k not in STEEP_FREE],
                        LoadCase(thickness=0.05, unit_weight=10.0))
    r = form_find(net, tol=1e-6, max_iters=400, backend="splu")
    tight = form_find(net, tol=1e-10, max_iters=400, backend="splu")
    assert r.converged and r.extra["steady_state"]["status"] == "solved", r.extra["steady_state"]
    assert r.extra["steady_state"]["scale_mismatch"] <= 1e-6
    assert float(np.abs(r.vertices - tight.vertices).max()) / net.mesh.bbox_diagonal <= 1e-6


# found by the same sample: a 3 x 8 grid, the middle row's last four vertices free (one on the free edge y = 2)
DEGENERATE_V = np.array([
    [0.0, 0.0, 0.0], [0.0, 0.2857142857142857, 0.0], [0.0, 0.5714285714285714, 0.0], [0.0, 0.8571428571428571, 0.0],
    [0.0, 1.1428571428571428, 0.0], [0.0, 1.4285714285714284, 0.0], [0.0, 1.7142857142857142, 0.0], [0.0, 2.0, 0.0],
    [2.3045048776569503, 0.0, 0.0], [2.3045048776569503, 0.2857142857142857, -9.838810802016605e-18],
    [2.3045048776569503, 0.5714285714285714, -9.838810802016605e-18],
    [2.3045048776569503, 0.8571428571428571, -9.838810802016605e-18],
    [2.3045048776569503, 1.1428571428571428, 0.6112335222347273],
    [2.3045048776569503, 1.4285714285714284, 0.48472267642607375],
    [2.3045048776569503, 1.7142857142857142, 0.2829251490161926], [2.3045048776569503, 2.0, 0.4609009755313901],
    [4.609009755313901, 0.0, 0.0], [4.609009755313901, 0.2857142857142857, 7.421902176927907e-18],
    [4.609009755313901, 0.5714285714285714, 9.254960635415367e-18],
    [4.609009755313901, 0.8571428571428571, 4.118844968643105e-18],
    [4.609009755313901, 1.1428571428571428, -4.118844968643104e-18],
    [4.609009755313901, 1.4285714285714284, -9.254960635415364e-18],
    [4.609009755313901, 1.7142857142857142, -7.421902176927907e-18],
    [4.609009755313901, 2.0, -2.3251068672413566e-33],
])


def test_a_refinement_that_does_not_settle_strictly_lets_degenerate_stretches_pass():
    """With slack links joining the active set from a stretch of 1e-10 one degenerate link flipped sides every
    round (8.4e-7 too long when slack, pulling the wrong way when active), the refinement gave up and the jump
    used the interior point's state: 550 iterations. Repeated letting stretches up to 1e-6 pass (the rule before
    2026-12-20) it settles, and the run converges in 34."""
    from formfind.loads import LoadCase
    faces = _grid_quads(3, 8)
    point_loads = np.zeros(24)
    point_loads[6], point_loads[12] = 2.68443495536409, 0.2828227488481355
    supports = [k for k in range(24) if k not in (12, 13, 14, 15)]
    net = ThrustNetwork(PolygonMesh.from_faces(DEGENERATE_V, faces), supports,
                        LoadCase(thickness=0.2, unit_weight=16.55315685829541, live_load=0.5, point_loads=point_loads))
    r = form_find(net, tol=1e-6, max_iters=3000, backend="splu")
    assert r.converged and r.extra["steady_state"]["refined"] >= 1, r.extra["steady_state"]
    assert r.iterations <= 100, r.iterations


# found by sampling claims against their own update (2026-12-20): a 3 x 4 grid with a hexagon, two free vertices
LOOSE_V = np.array([
    [0.0, 0.0, 0.0], [0.0, 3.693013456108313, 0.0], [0.0, 7.386026912216626, 1.4586535664947962],
    [0.0, 11.07904036832494, 0.0], [4.1903198056194855, 0.0, 0.0],
    [4.342066813016715, 3.8509291508878727, 4.144816138265837],
    [4.160741046988375, 7.643149202559842, -4.5091493000689147e-17],
    [4.1903198056194855, 11.07904036832494, -6.376389460489115e-33], [8.380639611238971, 0.0, 0.0],
    [8.380639611238971, 3.693013456108313, -4.5091493000689147e-17],
    [8.380639611238971, 7.386026912216626, 4.5091493000689134e-17],
    [8.380639611238971, 11.07904036832494, 1.275277892097823e-32]])


def test_a_claim_is_refuted_only_by_an_exact_steady_state():
    """The claim at tol 1e-6 (17 iterations) is 5.0e-7 of the diagonal from the fixed point. Its check did not
    refine the claim, and the program's interior point state, left unrefined (force densities ~1e-6 off, no
    slack link found where the steady state has two), lay 4.5e-6 from it: taken as a refutation, the run
    jumped there and claimed 5.0e-6 from the fixed point. Only an exact state refutes a claim now."""
    from formfind.loads import LoadCase
    faces = [[0, 4, 5, 1], [1, 5, 6, 2], [2, 6, 7, 3], [4, 8, 9, 5], [5, 9, 10, 11, 7, 6]]
    net = ThrustNetwork(PolygonMesh.from_faces(LOOSE_V, faces), [0, 1, 3, 4, 6, 7, 8, 9, 10, 11],
                        LoadCase(thickness=0.1270833166621865, unit_weight=16.618430078885865, live_load=2.0))
    r = form_find(net, tol=1e-6, max_iters=400, backend="splu")
    tight = form_find(net, tol=1e-12, max_iters=400, backend="splu")
    assert r.converged and tight.converged
    assert float(np.abs(r.vertices - tight.vertices).max()) / net.mesh.bbox_diagonal <= 1e-6
    assert "not made exact" in r.extra["steady_state"]["status"], r.extra["steady_state"]


def test_a_thrust_scale_that_is_not_positive_is_refused():
    """``c`` is a length ratio: ``solve(-1.0)`` solved the program of ``|c| = 1`` (the same squared lengths) and
    called it solved, ``solve(0.0)`` divided by zero; each is now an OptionError naming ``c``, in solve, refine
    and scale_tangent alike."""
    net = _grid_vault()
    prog, _, free = _program(net)
    loads = net.vertex_loads()[free]
    good = prog.solve(0.99, loads)
    assert good is not None and good.status == "Solved"
    for c in (-1.0, 0.0, float("nan"), float("inf")):
        with pytest.raises(OptionError, match=r"c \(the thrust scale\) must be a positive number"):
            prog.solve(c, loads)
        with pytest.raises(OptionError, match=r"c \(the thrust scale\) must be a positive number"):
            prog.refine(good, c, loads)
        with pytest.raises(OptionError, match=r"c \(the thrust scale\) must be a positive number"):
            prog.scale_tangent(c, loads)
