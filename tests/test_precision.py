"""Linear-precision weights (formfind.precision) and the planar perfect Laplacian's jump to them."""
from __future__ import annotations

import numpy as np
import pytest

from formfind.bench import _planar_grid
from formfind.errors import OptionError
from formfind.laplacian import LaplacianSystem
from formfind.mesh import PolygonMesh
from formfind.perfect import perfect_laplacian
from formfind.precision import LinearPrecision


def _equations(mesh, fixed):
    system = LaplacianSystem(mesh.n_vertices, mesh.edges, fixed, backend="splu")
    edges = mesh.edges[system.active]
    return system, edges, LinearPrecision.of_mesh(mesh.vertices, edges, system.free_index, backend="splu")


def _solve_with(system, mesh, w_active):
    w = np.zeros(mesh.n_edges)
    w[system.active] = w_active
    system.factor(w)
    return system.solve(mesh.vertices)


def test_tensor_grid_weights_reproduce_the_grid_and_have_its_closed_form():
    """A graded tensor-product grid: eq. 4 at vertex (i, j) reads w_right dx_i = w_left dx_(i-1) along x and the
    same along y, so every perfect Laplacian has w dx constant along each grid row (and w dy along each column).
    The affine-scaling answer from w = 1 must have that form, be positive, and solve back to the input."""
    mesh = _planar_grid(144)                                   # 12 x 12, graded 30 : 1
    fixed = mesh.boundary_vertex_mask.copy()
    system, edges, lp = _equations(mesh, fixed)
    found = lp.positive_weights(np.ones(len(edges)))
    assert found["status"] == "solved" and found["steps"] == 1
    w = found["weights"]
    assert w.min() > 0 and w.max() == 1.0 and found["defect"] <= 1e-13
    x = _solve_with(system, mesh, w)
    assert np.abs(x - mesh.vertices).max() <= 1e-12 * mesh.bbox_diagonal
    d = mesh.vertices[edges[:, 1]] - mesh.vertices[edges[:, 0]]
    horizontal = np.abs(d[:, 1]) < 1e-12
    for axis, sel in ((0, horizontal), (1, ~horizontal)):
        line = np.round(mesh.vertices[edges[sel, 0], 1 - axis], 9)      # the row (column) the edge lies on
        tension = w[sel] * np.abs(d[sel, axis])
        for value in np.unique(line):
            on = line == value
            interior = ~(fixed[edges[sel][on]].all(axis=1))
            t = tension[on][interior]
            assert np.ptp(t) <= 1e-12 * t.max()


def test_the_answer_does_not_depend_on_the_vertex_order():
    mesh = _planar_grid(100)
    rng = np.random.default_rng(3)
    perm = rng.permutation(mesh.n_vertices)             # vertex k becomes perm[k]
    inverse = np.argsort(perm)
    faces = [perm[np.asarray(f)] for f in mesh.faces]
    permuted = PolygonMesh.from_faces(mesh.vertices[inverse], faces)
    results = []
    for m in (mesh, permuted):
        fixed = m.boundary_vertex_mask.copy()
        system, edges, lp = _equations(m, fixed)
        w = lp.positive_weights(np.ones(len(edges)))["weights"]
        key = np.sort(edges, axis=1)
        if m is permuted:
            key = np.sort(inverse[edges], axis=1)
        order = np.lexsort((key[:, 1], key[:, 0]))
        results.append(w[order])
    np.testing.assert_allclose(results[0], results[1], rtol=0, atol=1e-13)


def _perturbed_grid(share, seed=0):
    mesh = _planar_grid(49)                                    # 7 x 7, spacing h = 10 / 6
    rng = np.random.default_rng(seed)
    v = mesh.vertices.copy()
    inner = ~mesh.boundary_vertex_mask
    h = 10.0 / 6.0
    v[inner, :2] += rng.uniform(-share * h, share * h, (int(inner.sum()), 2))
    return mesh.with_vertices(v)


def test_partial_steps_find_the_weights_the_existence_lp_says_exist():
    """Perturbed by 15 % of the spacing, the grid still admits a perfect Laplacian (the LP of Section 4 says
    strict); the full step from w = 1 overshoots, fractions of it (affine scaling) get there."""
    from formfind.perfect import existence_lp
    mesh = _perturbed_grid(0.15)
    fixed = mesh.boundary_vertex_mask.copy()
    assert existence_lp(mesh, fixed)["verdict"] == "strict"
    system, edges, lp = _equations(mesh, fixed)
    found = lp.positive_weights(np.ones(len(edges)))
    assert found["status"] == "solved" and found["steps"] > 1
    assert found["weights"].min() > 0 and found["defect"] <= 1e-13
    assert np.abs(_solve_with(system, mesh, found["weights"]) - mesh.vertices).max() <= 1e-12 * mesh.bbox_diagonal


def test_a_perturbed_grid_has_no_positive_weights_and_the_run_goes_on_as_without_the_jump():
    """Perturbed by 30 % of the spacing, the grid is not a regular subdivision (the LP says none; Section 3.3: its
    weights vanish in a slow cascade): the affine scaling finds no positive weights, says so, and the update
    then runs exactly as with ``steady="off"`` (one more evaluation, the same iterates)."""
    from formfind.perfect import existence_lp
    mesh = _perturbed_grid(0.3)
    fixed = mesh.boundary_vertex_mask.copy()
    assert existence_lp(mesh, fixed)["verdict"] != "strict"
    _, edges, lp = _equations(mesh, fixed)
    found = lp.positive_weights(np.ones(len(edges)))
    assert found["weights"] is None and found["status"].startswith("not used")
    on = perfect_laplacian(mesh, tol=1e-8, max_iters=300, backend="splu", check_existence=False)
    off = perfect_laplacian(mesh, tol=1e-8, max_iters=300, backend="splu", check_existence=False, steady="off")
    assert on.extra["steady_state"]["jumped_at"] is None and "+steady" not in on.method
    assert on.iterations == off.iterations and on.evaluations == off.evaluations + 1
    assert np.array_equal(on.vertices, off.vertices) and np.array_equal(on.weights, off.weights)


def test_hexagons_have_too_few_edges_and_fail_cleanly():
    """A hexagonal mesh has fewer edges than 2 n_free equations (A D A^T singular; the LP says none): no
    exception, one factorisation, a reason."""
    from formfind.structures import generate
    v, faces, lines = generate("hex-shell", 150)
    v = np.column_stack([v[:, :2], np.zeros(len(v))])
    mesh = PolygonMesh.from_faces(v, faces, lines)
    _, edges, lp = _equations(mesh, mesh.boundary_vertex_mask.copy())
    found = lp.positive_weights(np.ones(len(edges)))
    assert found["weights"] is None and "singular" in found["status"] and found["steps"] == 1


def test_perfect_laplacian_jumps_on_a_regular_grid_and_lands_on_the_input():
    mesh = _planar_grid(400)
    on = perfect_laplacian(mesh, tol=1e-8, backend="splu", check_existence=False)
    off = perfect_laplacian(mesh, tol=1e-8, backend="splu", check_existence=False, steady="off")
    assert on.converged and off.converged
    assert on.method.endswith("+steady") and on.extra["steady_state"]["status"] == "solved"
    assert on.extra["steady_state"]["jumped_at"] == 1 and "linear precision" in on.message
    assert np.abs(on.vertices - mesh.vertices).max() <= 1e-12 * mesh.bbox_diagonal
    assert on.residual_max_rel <= 1e-12
    # the update reaches the same fixed point in positions (a perfect Laplacian's weights are not unique)
    assert np.abs(off.vertices - mesh.vertices).max() <= 1e-6 * mesh.bbox_diagonal
    assert on.iterations < off.iterations


def test_tilted_plane_and_the_plain_update():
    """A regular grid in a tilted plane jumps as well (the plane's own coordinates); ``accel="none"`` never jumps
    (the plain update stays plain, as the benchmark's plain column needs)."""
    mesh = _planar_grid(100)
    c, s = np.cos(0.7), np.sin(0.7)
    R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    tilted = mesh.with_vertices(mesh.vertices @ R.T + [1.0, 2.0, 3.0])
    r = perfect_laplacian(tilted, tol=1e-8, backend="splu", check_existence=False)
    assert r.converged and r.method.endswith("+steady")
    assert np.abs(r.vertices - tilted.vertices).max() <= 1e-12 * tilted.bbox_diagonal
    plain = perfect_laplacian(mesh, tol=1e-6, max_iters=5, accel="none", backend="splu", check_existence=False)
    assert plain.extra["steady_state"] == {} and plain.method == "update"
    with pytest.raises(OptionError, match="steady"):
        perfect_laplacian(mesh, steady="always")


def test_edges_every_solution_must_lose_vanish_and_the_iteration_runs_to_its_limit():
    """A free vertex at (1, 0) held by edges to (0, 0), (2, 0) and (1, 1): equilibrium forces the transverse
    force density to 0. Plain affine scaling cannot reach a positive answer; with ``allow_vanishing`` the edge
    leaves at the weight floor and the two collinear edges balance (w_1 = w_2, their lengths being equal)."""
    d = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])   # x_j - x_i from the free vertex (end 0) to the supports
    ends = np.array([[0, -1], [0, -1], [0, -1]])
    plain = LinearPrecision(d, ends, 1, backend="splu").positive_weights(np.ones(3))
    assert plain["status"] != "solved"
    found = LinearPrecision(d, ends, 1, backend="splu").positive_weights(
        np.ones(3), max_steps=40, allow_vanishing=True, until_settled=True)
    assert found["status"] == "solved" and found["vanished"] == 1
    w = found["weights"]
    assert w[2] == 0.0 and abs(w[0] - w[1]) <= 1e-12 * w.max() and found["defect"] <= 1e-13


def test_a_straight_chain_drops_its_across_equation():
    """A free vertex on a chain kinked by 1e-9 rad between two supports: the across-chain equation's
    coefficients are 1e-9, so A D A^T is singular to rounding and LinearPrecision gives up; ReducedEquilibrium
    drops that row (one collinear vertex) and balances the chain along it (w_1 |e_1| = w_2 |e_2|)."""
    from formfind.precision import ReducedEquilibrium
    d = np.array([[-1.0, 0.0], [2.0, 2e-9]])
    ends = np.array([[0, -1], [0, -1]])
    assert LinearPrecision(d, ends, 1, backend="splu").positive_weights(np.ones(2))["status"] != "solved"
    eq = ReducedEquilibrium(d, ends, 1, collinear=1e-8, backend="splu")
    assert len(eq.collinear_vertices) == 1 and eq.A.shape == (1, 2)
    found = eq.positive_weights(np.ones(2))
    assert found["status"] == "solved"
    w = found["weights"]
    np.testing.assert_allclose(w[0] * 1.0, w[1] * np.hypot(2.0, 2e-9), rtol=1e-12)
