"""Property-based tests of the thrust solve (issue 8) on random valid polygon meshes (formfind.strategies).

Invariants, each over random planar and spatial meshes with holes, hexagons, free edges, interior columns and
random loads (at most 60 vertices, ``tol = 1e-8``, at most ``MAX_ITERS`` iterations):

* the returned force densities are positive on every active edge and exactly 0 on the inactive ones;
* the returned pair ``(x, w)`` solves eq. 12: ``residual_max_rel <= 1e-9``;
* reactions plus load vectors sum to zero (relative to the force scale of the network);
* no input is mutated (mesh arrays, supports, load arrays, ``w0``);
* a vertex permutation commutes with the solve;
* a translation and a rotation about the vertical axis commute with the solve (a general rotation does not:
  gravity fixes the vertical).

The invariances compare positions (to 1e-6 of the diagonal: the stopping rule's quantity) and force densities
(to 1e-2 of the largest). Free edges are in: half of them arched, half nearly straight between supports, where
the force densities reach 1e6-1e13 times the median and the geometry no longer determines them - two converged
runs then differ by up to a third of the largest force density, by a self-stress of the common geometry (its
free-vertex forces 1e-7 of its edge forces or less), which :func:`assert_same_state` checks instead. Flat
inputs (form diagrams with a rise): the plan does not fix their force densities. Where the plan admits positive
weights with linear precision the run takes those found from w = 1 (formfind.precision), which depend on the
plan alone, and the invariances hold to rounding; for other plans (free boundary vertices, vanishing edges) the
converged plan's self-stress is found from w = 1 the same way, and the invariances hold to the stopping
tolerance (before, two vertex orders converged to heights up to 3.7e-4 of the diagonal apart). With
``fixed_plan=True`` (a unique QP choice of the force densities) they commute exactly.

A generated case that does not converge within ``MAX_ITERS`` is not a failure of the property as long as it
reports it honestly: status ``max_iters`` (or ``diverged`` when the force densities grow without bound),
``converged`` False, a message that says so, and a returned state that is still an exact pair
(residual <= 1e-9). Two runs of an invariance are compared when both converged. How often that happens is counted and printed at the end
(``pytest -s`` shows it).
"""
from __future__ import annotations

import warnings
from collections import Counter

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from formfind.errors import FormfindWarning, NumericalBreakdown, SupportError
from formfind.solvers import available_backends
from formfind.strategies import permute_network, rigid_motion_network, thrust_cases
from formfind.thrust import form_find

TOL = 1e-8
MAX_ITERS = 400
# the smallest-overhead direct solver for these tiny systems (every backend gives the same result)
BACKEND = "qdldl" if "qdldl" in available_backends() else "splu"
COUNTS: Counter = Counter()
SETTINGS = dict(deadline=None, database=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow,
                                                                     HealthCheck.data_too_large])


def solve(case, network=None, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FormfindWarning)
        return form_find(network if network is not None else case.network, tol=TOL, max_iters=MAX_ITERS,
                         backend=BACKEND, **case.solve_kwargs(), **kw)


def honest(result, what: str) -> bool:
    """True when the run converged; otherwise check that it says so honestly, count it, and return False."""
    COUNTS[f"{what}: runs"] += 1
    assert result.residual_max_rel <= 1e-9, result.message
    if result.converged:
        assert result.status == "converged"
        return True
    COUNTS[f"{what}: {result.status}"] += 1
    assert result.status in ("max_iters", "diverged"), (result.status, result.message)
    if result.status == "max_iters":
        assert result.iterations == MAX_ITERS
        assert "did not converge" in result.message and str(MAX_ITERS) in result.message
    else:
        # every diverged status (forces growing without bound, loaded vertices stranded on vanishing force
        # densities) says what it found in the same words
        assert result.message.startswith("no equilibrium with finite forces"), result.message
    return False


def force_scale(result) -> float:
    """Total load plus the sum of |w_e| |e| over the edges (kN): the scale of every force in the network."""
    e = result.mesh.edges
    d = np.linalg.norm(result.vertices[e[:, 1]] - result.vertices[e[:, 0]], axis=1)
    return float(result.loads.sum() + np.sum(np.abs(result.weights) * d))


def edge_map(mesh_a, mesh_b, perm):
    """Index in ``mesh_b.edges`` of each edge of ``mesh_a`` after renaming vertex k as perm[k]."""
    n = mesh_a.n_vertices
    e = np.sort(perm[mesh_a.edges], axis=1)
    keys_b = mesh_b.edges[:, 0] * n + mesh_b.edges[:, 1]
    idx = np.searchsorted(keys_b, e[:, 0] * n + e[:, 1])
    assert np.array_equal(mesh_b.edges[idx], e)
    return idx


def comparable(ra, rb, what) -> bool:
    """Both converged. Runs stopped at the cap are not compared: over a slow run the rounding differences of
    a permuted factorisation grow to ~1e-4 of the force densities (counted, not failed)."""
    ok_a, ok_b = honest(ra, what), honest(rb, what)
    if ok_a and ok_b:
        COUNTS[f"{what}: compared (both converged)"] += 1
        return True
    COUNTS[f"{what}: not compared (a run stopped at the cap)"] += 1
    return False


def self_stress_share(result, dw: np.ndarray) -> float:
    """How far ``dw`` (m,) is from a self-stress of ``result``'s geometry: the largest free-vertex force of the
    force densities ``dw`` (``sum_j dw_ij (x_j - x_i)``, eq. 12 without the load) over the largest edge force
    ``|dw_e| |e|``. Near 0, two force-density sets that differ by ``dw`` balance the same loads at the same
    positions: the geometry does not determine them (e.g. a nearly straight free edge between supports, whose
    force densities of 1e6-1e8 times the median grow like 1 / sag), and no solver can."""
    from formfind.metrics import laplacian_apply
    e = result.mesh.edges
    x = result.vertices
    free = ~result.fixed
    acc = np.linalg.norm(laplacian_apply(x, dw, e)[free], axis=1).max()
    scale = float(np.max(np.abs(dw) * np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1)))
    return float(acc / scale) if scale > 0 else 0.0


def assert_same_state(ra, rb, xb_in_a, w_map, what):
    """Two runs of the same problem: same positions, and the same force densities up to what the geometry
    determines (a difference that is a self-stress of the common geometry is not the solver's to resolve)."""
    diag = ra.mesh.bbox_diagonal
    dx = float(np.abs(xb_in_a - ra.vertices).max()) / diag
    assert dx <= 1e-6, f"{what}: positions differ by {dx:.2e} of the diagonal ({ra.status}, {rb.status})"
    wa, wb = ra.weights, rb.weights[w_map]
    dw = float(np.abs(wa - wb).max()) / float(wa.max())
    COUNTS[f"{what}: max position difference"] = max(COUNTS[f"{what}: max position difference"], dx)
    # force densities near the floor are ill-determined at tol = 1e-8: converged runs differ up to ~1e-3
    if dw > 1e-2:
        share = self_stress_share(ra, wa - wb)
        assert share <= 1e-5, (f"{what}: force densities differ by {dw:.2e} of the largest and the difference is "
                               f"no self-stress of the geometry (share {share:.2e}) ({ra.status}, {rb.status})")
        COUNTS[f"{what}: force densities differ by a self-stress"] += 1


@settings(max_examples=25, **SETTINGS)
@given(thrust_cases(), st.booleans())
def test_weights_positive_residual_tiny_reactions_balance_inputs_untouched(case, with_w0):
    net = case.network
    mesh = net.mesh
    before = {"vertices": mesh.vertices.copy(), "offsets": mesh.face_offsets.copy(),
              "indices": mesh.face_indices.copy(), "lines": mesh.lines.copy(), "supports": net.supports.copy()}
    point = None if net.loads.point_loads is None else np.array(net.loads.point_loads, copy=True)
    w0 = np.full(mesh.n_edges, 2.0) if with_w0 else None
    w0_before = None if w0 is None else w0.copy()
    r = solve(case, w0=w0)
    honest(r, "balance")
    # weights: positive on the active edges, exactly zero on the inactive ones (both ends held)
    act = r.active
    assert np.all(r.weights[act] > 0), "a force density is not positive"
    assert np.all(r.weights[~act] == 0)
    assert np.isfinite(r.vertices).all() and np.isfinite(r.weights).all()
    # THE residual of the returned pair (CONTRACT.md)
    assert r.residual_max_rel <= 1e-9
    # reactions + loads = 0
    s = r.reactions.sum(axis=0) + np.array([0.0, 0.0, -r.loads.sum()])
    assert np.abs(s).max() <= 1e-9 * force_scale(r), s
    assert r.loads.sum() > 0 and np.all(r.loads >= 0)
    # no input mutated
    assert np.array_equal(mesh.vertices, before["vertices"])
    assert np.array_equal(mesh.face_offsets, before["offsets"])
    assert np.array_equal(mesh.face_indices, before["indices"])
    assert np.array_equal(mesh.lines, before["lines"])
    assert np.array_equal(net.supports, before["supports"])
    if point is not None:
        assert np.array_equal(net.loads.point_loads, point)
    if w0 is not None:
        assert np.array_equal(w0, w0_before)
    # supports stay where they were
    assert np.array_equal(r.vertices[net.supports], mesh.vertices[net.supports])


@settings(max_examples=30, **SETTINGS)
@given(thrust_cases(planar=False), st.randoms(use_true_random=False))
def test_vertex_permutation_commutes_with_the_solve(case, rnd):
    n = case.network.mesh.n_vertices
    perm = np.arange(n)
    rnd.shuffle(perm)
    perm = np.asarray(perm, dtype=np.int64)
    net_p = permute_network(case.network, perm)
    ra = solve(case)
    rb = solve(case, net_p)
    # the loads are computed per vertex, so they permute exactly up to rounding
    assert np.allclose(rb.loads[perm], ra.loads, rtol=1e-12, atol=1e-12 * ra.loads.max())
    if comparable(ra, rb, "permutation"):
        assert_same_state(ra, rb, rb.vertices[perm], edge_map(ra.mesh, rb.mesh, perm), "permutation")


@settings(max_examples=30, **SETTINGS)
@given(thrust_cases(planar=False), st.floats(-np.pi, np.pi),
       st.tuples(*[st.floats(-50.0, 50.0)] * 3))
def test_translation_and_vertical_rotation_commute_with_the_solve(case, angle, shift):
    shift = np.asarray(shift)
    moved = rigid_motion_network(case.network, angle, shift)
    ra = solve(case)
    rb = solve(case, moved)
    assert np.allclose(rb.loads, ra.loads, rtol=1e-9, atol=1e-12 * ra.loads.max())
    if not comparable(ra, rb, "rigid motion"):
        return
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    back = (rb.vertices - shift) @ R          # R^T applied to each row
    assert_same_state(ra, rb, back, np.arange(ra.mesh.n_edges), "rigid motion")


@settings(max_examples=25, **SETTINGS)
@given(thrust_cases(planar=True), st.randoms(use_true_random=False), st.floats(-np.pi, np.pi),
       st.tuples(*[st.floats(-50.0, 50.0)] * 3))
def test_flat_input_with_a_fixed_plan_commutes_with_permutations_and_rigid_motions(case, rnd, angle, shift):
    """Flat inputs with ``fixed_plan=True``: the force densities are the unique minimiser of a strictly convex QP
    of the plan, so a vertex order or a rigid motion cannot change them (measured: 2.7e-15 of the diagonal over 72
    pairs). A plan that cannot stand in compression is refused (SupportError) for every copy alike; near-degenerate
    plans may end in an honest breakdown instead."""
    net = case.network
    perm = np.arange(net.mesh.n_vertices)
    rnd.shuffle(perm)
    perm = np.asarray(perm, dtype=np.int64)
    shift = np.asarray(shift)

    def fixed_plan(network):
        """The result, or the reason there is none: "refused" (no compression-only equilibrium on the plan) or
        "solver failed" (the QP's solvers could not certify an optimum)."""
        try:
            return form_find(network, fixed_plan=True, **case.solve_kwargs())
        except SupportError as exc:
            assert "no compression-only equilibrium on this fixed plan" in str(exc)
            return "refused"
        except NumericalBreakdown as exc:
            assert "did not reach a KKT-certified optimum" in str(exc)
            return "solver failed"
    runs = [fixed_plan(n) for n in (net, permute_network(net, perm), rigid_motion_network(net, angle, shift))]
    outcomes = [r if isinstance(r, str) else r.status for r in runs]
    COUNTS[f"fixed plan: {outcomes[0]}"] += 1
    if outcomes != ["converged"] * 3:
        # honest either way: a refusal or a failure names itself, and a state short of the residual is not called
        # converged (plans within 1e-8 of a straight chain, where exact horizontal equilibrium is ill-conditioned:
        # "breakdown" at residuals of 1e-8); the copies must agree where the plan is not that close to degenerate,
        # which the LP's verdict shows: a refusal is the same for every copy
        for r in runs:
            assert isinstance(r, str) or (not r.converged and r.status == "breakdown" and r.residual_max_rel > 1e-9)
        if "refused" in outcomes:
            assert outcomes == ["refused"] * 3, outcomes
        return
    ra, rb, rc = runs
    assert ra.residual_max_rel <= 1e-9 and rb.residual_max_rel <= 1e-9 and rc.residual_max_rel <= 1e-9
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    diag = net.mesh.bbox_diagonal
    assert float(np.abs(rb.vertices[perm] - ra.vertices).max()) / diag <= 1e-9
    assert float(np.abs((rc.vertices - shift) @ R - ra.vertices).max()) / diag <= 1e-9
    np.testing.assert_allclose(rb.weights[edge_map(ra.mesh, rb.mesh, perm)], ra.weights, rtol=1e-7,
                               atol=1e-9 * float(ra.weights.max()))


@settings(max_examples=40, **SETTINGS)
@given(thrust_cases(planar=True), st.randoms(use_true_random=False), st.floats(-np.pi, np.pi),
       st.tuples(*[st.floats(-50.0, 50.0)] * 3))
def test_flat_input_with_the_moving_plan_commutes_with_permutations_and_rigid_motions(case, rnd, angle, shift):
    """Flat inputs with the moving plan. The plan does not fix the force densities (its self-stresses), so
    the heights would depend on the iteration path; they are chosen from the plan alone instead. Where the
    input plan admits positive weights with linear precision the run jumps to those found from w = 1 by affine
    scaling (formfind.precision): vertex orders and rigid motions then agree to rounding. Otherwise the
    converged plan's self-stress is found from w = 1 the same way (formfind.thrust._canonical_self_stress, on
    the edges settled at their length, across-chain equations of straight chains dropped): they agree to the
    stopping tolerance. Runs whose self-stress step was not used are compared the same way and counted."""
    ra = solve(case)
    jumped = ra.extra.get("plan_steady_state", {}).get("jumped_at") is not None
    kind = "jumped" if jumped else ra.extra["plan_weights"].get("self_stress", {}).get("status", "-").split(":")[0]
    COUNTS[f"flat moving plan: {kind}"] += 1
    n = case.network.mesh.n_vertices
    perm = np.arange(n)
    rnd.shuffle(perm)
    perm = np.asarray(perm, dtype=np.int64)
    rb = solve(case, permute_network(case.network, perm))
    rc = solve(case, rigid_motion_network(case.network, angle, np.asarray(shift)))
    if jumped:
        for r in (rb, rc):
            assert r.extra["plan_steady_state"]["jumped_at"] is not None, r.extra["plan_steady_state"]
    what = f"flat moving plan ({'jumped' if jumped else 'converged plan'})"
    if not (comparable(ra, rb, what) and comparable(ra, rc, what)):
        return
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    if jumped:
        diag = case.network.mesh.bbox_diagonal
        dx = max(float(np.abs(rb.vertices[perm] - ra.vertices).max()),
                 float(np.abs((rc.vertices - np.asarray(shift)) @ R - ra.vertices).max())) / diag
        COUNTS[f"{what}: max position difference"] = max(COUNTS[f"{what}: max position difference"], dx)
        assert dx <= 1e-9
        np.testing.assert_allclose(rb.weights[edge_map(ra.mesh, rb.mesh, perm)], ra.weights, rtol=1e-7,
                                   atol=1e-9 * float(ra.weights.max()))
        np.testing.assert_allclose(rc.weights, ra.weights, rtol=1e-7, atol=1e-9 * float(ra.weights.max()))
        return
    assert_same_state(ra, rb, rb.vertices[perm], edge_map(ra.mesh, rb.mesh, perm), what)
    assert_same_state(ra, rc, (rc.vertices - np.asarray(shift)) @ R, np.arange(len(ra.weights)), what)


FLAT_V = np.array([[x, y, 0.0] for x in (0.0, 1.0, 2.0) for y in (0.0, 0.75, 1.5, 2.25, 3.0)])
FLAT_F = [[0, 5, 6, 1], [1, 6, 7, 2], [3, 8, 9, 4], [5, 10, 11, 6], [6, 11, 12, 7], [8, 13, 14, 9],
          [2, 7, 12, 13, 8, 3]]


def test_flat_input_permutation_commutes_with_the_solve():
    """Found by the permutation property (hypothesis shrank it to this 15-vertex form diagram).

    Three edges vanish (5-6, 6-7, 8-9) and leave three arches 1-6-11, 2-7-12, 3-8-13 held independently: the plan
    fixes each arch's force densities only up to a scale of its own, and the accelerated update ended at
    path-dependent scales (0.42 : 1 : 0.65 in one vertex order), so the heights differed by 3e-4 of the diagonal
    between vertex orders. Each independently held part is now given the rise (reported)."""
    from formfind.loads import LoadCase
    from formfind.mesh import PolygonMesh
    from formfind.thrust import ThrustNetwork
    net = ThrustNetwork(PolygonMesh.from_faces(FLAT_V, FLAT_F), [0, 1, 2, 3, 4, 5, 9, 10, 11, 12, 13, 14],
                        LoadCase(thickness=0.25, unit_weight=10.0))
    ra = form_find(net, tol=1e-8, rise=0.5, backend="splu")
    assert ra.converged and ra.residual_max_rel <= 1e-9
    assert ra.extra["plan_weights"]["applied"] and ra.extra["plan_weights"]["n_parts"] == 3
    assert any("parts held independently" in w for w in ra.warnings)
    # every arch reaches the rise (supports at z = 0), and the vanished edges stay positive (at the floor)
    np.testing.assert_allclose(ra.vertices[[6, 7, 8], 2], 0.5, rtol=1e-12)
    assert np.all(ra.weights[ra.active] > 0)
    worst = 0.0
    for seed in range(3):
        perm = np.random.default_rng(seed).permutation(net.mesh.n_vertices)
        rb = form_find(permute_network(net, perm), tol=1e-8, rise=0.5, backend="splu")
        assert rb.converged and rb.residual_max_rel <= 1e-9
        worst = max(worst, float(np.abs(rb.vertices[perm] - ra.vertices).max()) / net.mesh.bbox_diagonal)
    assert worst <= 1e-6, f"heights differ by {worst:.2e} of the diagonal between vertex orders"


# found by the moving-plan invariance property (hypothesis, 2026-12-18): a flat 5 x 7 form diagram with four
# hexagons, 23 supports and its drawn loads (full precision: rounded to 4 digits the same network falls on the
# other side of the vanished-edge test in one vertex order, its parts differ, and the heights 5.7e-2 apart with
# or without the self-stress step - Known limitations); nine edges vanish and leave vertices on straight chains
SELF_STRESS_X = [0.0, 0.5000025, 1.000005, 1.5000075000000002, 2.00001]
SELF_STRESS_Y = [0.0, 1.1280202343923702, 2.2560404687847404, 3.3840607031771106, 4.512080937569481, 5.640101171961851,
                 6.768121406354221]
SELF_STRESS_V = np.array([[x, y, 0.0] for x in SELF_STRESS_X for y in SELF_STRESS_Y])
SELF_STRESS_F = [[0, 7, 8, 1], [1, 8, 9, 2], [2, 9, 10, 3], [3, 10, 11, 4], [4, 11, 12, 5], [7, 14, 15, 8],
                 [8, 15, 16, 9], [9, 16, 17, 10], [11, 18, 19, 12], [14, 21, 22, 15], [15, 22, 23, 16],
                 [16, 23, 24, 17], [21, 28, 29, 22], [22, 29, 30, 23], [23, 30, 31, 24], [26, 33, 34, 27],
                 [5, 12, 19, 20, 13, 6], [24, 31, 32, 33, 26, 25], [10, 17, 24, 25, 18, 11], [18, 25, 26, 27, 20, 19]]
SELF_STRESS_SUPPORTS = [0, 1, 2, 3, 4, 5, 6, 7, 13, 14, 18, 20, 21, 22, 26, 27, 28, 29, 30, 31, 32, 33, 34]
SELF_STRESS_LOADS = [0.3763253585730713, 0.7526507171461426, 0.7526507171461424, 0.7526507171461426,
                     0.7526507171461424, 1.2657958425500233, 0.5017671447640952, 0.7526507171461424,
                     1.5053014342922848, 1.5053014342922848, 1.6307432204833088, 1.6307432204833086,
                     1.2544178619102375, 0.5017671447640952, 0.7526507171461424, 1.5053014342922846,
                     2.2260739707155617, 1.2544178619102375, 1.3798596481012613, 1.3798596481012615,
                     1.0035342895281905, 0.7526507171461424, 4.3778317055234615, 1.5053014342922848,
                     1.7561850066743327, 1.5053014342922855, 1.3798596481012615, 0.8780925033371664,
                     0.37632535857307137, 0.7526507171461427, 0.7526507171461424, 0.8780925033371664,
                     0.5017671447640952, 0.8780925033371664, 0.3763253585730711]
SELF_STRESS_PERM = [2, 13, 20, 19, 28, 15, 6, 4, 16, 24, 8, 18, 0, 26, 1, 12, 10, 21, 27, 9, 11, 33, 23, 3, 25, 29,
                    17, 31, 30, 14, 34, 22, 32, 7, 5]


def test_flat_input_self_stress_of_the_converged_plan_is_chosen_from_the_plan_alone(monkeypatch):
    """The converged plan admits a cone of force densities (its free vertices on straight chains, four parts);
    the update ended at path-dependent ones, and two vertex orders converged to heights 1e-4 of the diagonal
    apart. The self-stress is now found from w = 1 by affine scaling on the plan's own equilibrium (across-
    chain equations dropped), and the two orders agree to the stopping tolerance."""
    from formfind import thrust as thrust_module
    from formfind.loads import LoadCase
    from formfind.mesh import PolygonMesh
    from formfind.thrust import ThrustNetwork
    net = ThrustNetwork(PolygonMesh.from_faces(SELF_STRESS_V, SELF_STRESS_F), SELF_STRESS_SUPPORTS,
                        LoadCase(thickness=0.0, point_loads=np.array(SELF_STRESS_LOADS)))
    perm = np.array(SELF_STRESS_PERM)
    kw = dict(tol=1e-8, max_iters=400, rise=0.4002359930798995, backend=BACKEND)
    diag = net.mesh.bbox_diagonal

    def both():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FormfindWarning)
            return form_find(net, **kw), form_find(permute_network(net, perm), **kw)

    ra, rb = both()
    assert ra.converged and rb.converged and max(ra.residual_max_rel, rb.residual_max_rel) <= 1e-9
    stress = ra.extra["plan_weights"]["self_stress"]
    assert stress["status"] == "solved" and stress["collinear_vertices"] > 0, stress
    assert stress["plan_shift"] <= 100 * kw["tol"]
    assert np.all(ra.weights[ra.active] > 0)
    new = float(np.abs(rb.vertices[perm] - ra.vertices).max()) / diag
    other = rb.extra["plan_weights"]
    if other["self_stress"]["status"] != "solved":
        # README, Known limitations (flat plans): on some processors (OPENBLAS_CORETYPE=Haswell, 2026-12-20) the
        # permuted run ends with three settled edges of force density ~1e-6 of the largest that the first run
        # had vanished; their vertices are no longer on straight chains, affine scaling stalls at a defect of
        # 9e-7, the step is not used, and the plans split into 3 and 4 parts (heights 2.5e-2 of the diagonal
        # apart). The result says so (the parts' warning, the step's status); the agreement is then not claimed
        assert other["n_vanished"] != ra.extra["plan_weights"]["n_vanished"]
        assert any("held independently" in w for w in rb.warnings), rb.warnings
        pytest.xfail(f"known limitation: the permuted run's self-stress step was {other['self_stress']['status']!r}"
                     f" and the two orders are {new:.2g} of the diagonal apart")
    assert new <= 1e-6, new
    # the update's own force densities (the step switched off) depend on the vertex order
    monkeypatch.setattr(thrust_module, "_canonical_self_stress", lambda *a, **k: {"status": "switched off"})
    oa, ob = both()
    assert oa.converged and ob.converged
    old = float(np.abs(ob.vertices[perm] - oa.vertices).max()) / diag
    assert old >= 1e-5 and old >= 100 * new, (old, new)


# found by the balance property: a flat 7 x 7 form diagram with 9 hexagons and two interior columns (9, 15)
SPLIT_F = [[1, 8, 9, 2], [2, 9, 10, 3], [3, 10, 11, 4], [4, 11, 12, 5], [5, 12, 13, 6], [8, 15, 16, 9],
           [9, 16, 17, 10], [16, 23, 24, 17], [22, 29, 30, 23], [23, 30, 31, 24], [24, 31, 32, 25], [26, 33, 34, 27],
           [30, 37, 38, 31], [31, 38, 39, 32], [35, 42, 43, 36], [37, 44, 45, 38], [38, 45, 46, 39], [39, 46, 47, 40],
           [10, 17, 24, 25, 18, 11], [21, 28, 35, 36, 29, 22], [25, 32, 39, 40, 33, 26], [33, 40, 47, 48, 41, 34],
           [18, 25, 26, 27, 20, 19], [14, 21, 22, 23, 16, 15], [11, 18, 19, 20, 13, 12], [0, 7, 14, 15, 8, 1],
           [29, 36, 43, 44, 37, 30]]
SPLIT_S = [0, 1, 2, 3, 4, 5, 6, 7, 9, 13, 14, 15, 20, 21, 27, 28, 34, 35, 41, 42, 43, 44, 45, 46, 47, 48]


def test_flat_input_split_into_parts_returns_an_exact_pair():
    """The plan splits into two independently held parts (12 edges vanish; one part is a single vertex) whose
    scales end 2.6e6 apart. Each part was scaled to the rise but the plan kept from before the scaling: the floored
    edges' share of the balance changed, and the returned pair missed the CONTRACT residual (1.2e-9 with qdldl,
    9.5e-9 with SuperLU). The plan is now solved again with the final force densities."""
    from formfind.loads import LoadCase
    from formfind.mesh import PolygonMesh
    from formfind.thrust import ThrustNetwork
    g = np.linspace(0.0, 2.0, 7)
    V = np.array([[x, y, 0.0] for x in g for y in g])
    net = ThrustNetwork(PolygonMesh.from_faces(V, SPLIT_F), SPLIT_S, LoadCase(thickness=0.25, unit_weight=10.0))
    for backend in sorted({"splu", BACKEND}):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FormfindWarning)
            r = form_find(net, tol=1e-8, max_iters=150, rise=0.5, backend=backend)
        assert r.extra["plan_weights"]["applied"] and r.extra["plan_weights"]["n_parts"] == 2
        assert r.residual_max_rel <= 1e-9, (backend, r.residual_max_rel)
        assert np.all(r.weights[r.active] > 0)


# found by searching flat thrust_cases for claims far from a tighter run: a 5 x 6 form diagram, two columns
HEIGHTS_F = [[0, 6, 7, 1], [2, 8, 9, 3], [3, 9, 10, 4], [4, 10, 11, 5], [8, 14, 15, 9], [9, 15, 16, 10],
             [13, 19, 20, 14], [14, 20, 21, 15], [18, 24, 25, 19], [19, 25, 26, 20], [22, 28, 29, 23],
             [20, 26, 27, 28, 22, 21], [10, 16, 22, 23, 17, 11], [6, 12, 18, 19, 13, 7], [1, 7, 13, 14, 8, 2]]
HEIGHTS_S = [0, 1, 2, 3, 4, 5, 6, 11, 12, 14, 17, 18, 19, 23, 24, 25, 26, 27, 28, 29]


def test_flat_input_heights_enter_the_stopping_rule():
    """The plan settled (6e-7 of the diagonal from a run at tol 1e-13) while vanishing edges still moved the
    heights, which the plan alone does not fix: the run claimed convergence at tol 1e-8 with heights 6.75e-2 of
    the diagonal from where the tight run (453 iterations) ended. The heights are now watched as the positions
    are (``perfect_laplacian(observe=...)``): the same run no longer claims, or claims within 10 tol."""
    from formfind.loads import LoadCase
    from formfind.mesh import PolygonMesh
    from formfind.thrust import ThrustNetwork
    xs, ys = np.linspace(0.0, 8.531002131221868, 5), np.linspace(0.0, 9.842249768675938, 6)
    V = np.array([[x, y, 0.0] for x in xs for y in ys])
    net = ThrustNetwork(PolygonMesh.from_faces(V, HEIGHTS_F), HEIGHTS_S,
                        LoadCase(thickness=0.3, unit_weight=19.13428330823972, live_load=2.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FormfindWarning)
        r = form_find(net, tol=1e-8, max_iters=150, rise=1.9953525983257898, backend="splu")
        tight = form_find(net, tol=1e-13, max_iters=3000, rise=1.9953525983257898, backend="splu")
    assert r.residual_max_rel <= 1e-9 and tight.residual_max_rel <= 1e-9
    dist = float(np.abs(r.vertices - tight.vertices).max()) / net.mesh.bbox_diagonal
    assert not r.converged or dist <= 1e-7, f"converged at {r.iterations}, {dist:.2e} from the tight run"
    if not r.converged:
        assert r.status in ("max_iters", "stalled") and r.message


STRANDED_V = np.array([
    [0.0, 0.0, 0.0], [0.0, 3.3194178977172237, 0.0], [0.0, 6.6388357954344475, 0.0], [0.5, 0.0, 0.0],
    [0.5382481025352305, 3.6539791441798752, 0.0], [0.5, 6.6388357954344475, 0.0], [1.0, 0.0, 0.0],
    [1.0130194815054216, 3.5054375658416275, 0.0], [1.0, 6.6388357954344475, 0.0], [1.5, 0.0, 0.0],
    [1.5053263059744444, 3.6720681837871902, 0.0], [1.5, 6.6388357954344475, 0.0], [2.0, 0.0, 0.0],
    [2.0, 3.3194178977172237, 0.0], [2.0, 6.6388357954344475, 0.0]])
STRANDED_F = [[0, 3, 4, 1], [1, 4, 5, 2], [4, 7, 8, 5], [7, 10, 11, 8], [9, 12, 13, 10], [10, 13, 14, 11],
              [3, 6, 9, 10, 7, 4]]


def test_flat_input_with_a_stranded_vertex_is_not_called_converged():
    """Found by searching flat thrust_cases: a 15-vertex form diagram with two free vertices (7, 10) and a
    column at 4. The plan update leaves vertex 7 held only by force densities at the floor (1e-15 of the
    largest): the pair is exact (residual ~1e-15), but its load needs forces without bound and its height is
    set by floored force densities. It was reported converged; it now ends ``diverged`` and names vertex 7."""
    from formfind.loads import LoadCase
    from formfind.mesh import PolygonMesh
    from formfind.thrust import ThrustNetwork
    net = ThrustNetwork(PolygonMesh.from_faces(STRANDED_V, STRANDED_F), [0, 1, 2, 3, 4, 5, 6, 8, 9, 11, 12, 13, 14],
                        LoadCase(thickness=0.05, unit_weight=10.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FormfindWarning)
        r = form_find(net, tol=1e-8, max_iters=400, rise=0.2, backend="splu")
    assert not r.converged and r.status == "diverged"
    assert r.residual_max_rel <= 1e-9
    assert r.extra["stranded_vertices"] == [7]
    assert "held only by vanishing force densities" in r.message
    e, w = r.mesh.edges, r.weights
    assert w[(e == 7).any(axis=1)].max() < 1e-12 * w.max() and r.loads[7] > 0


# found by the rigid-motion property: free vertex 9 on a nearly straight free edge 4-9-14 (z ~ 1e-17)
STRAIGHT_V = np.array([
    [0.0, 0.0, 0.0], [0.0, 2.7360955163217406, 0.0], [0.0, 5.472191032643481, 0.0], [0.0, 8.208286548965223, 0.0],
    [0.0, 10.944382065286963, 0.0], [2.3791845566783234, 0.0, 0.0],
    [2.2820830711763977, 2.804819232908333, 1.3440511184828683],
    [2.441142557219672, 5.365361117139015, -3.103742804036688e-17],
    [2.053025045840967, 8.081137979483438, 1.0450634096015161],
    [2.3791845566783234, 10.944382065286963, -3.103742804036688e-17], [4.758369113356647, 0.0, 0.0],
    [4.758369113356647, 2.7360955163217406, -4.4993686951301376e-18],
    [4.758369113356647, 5.472191032643481, -5.510137470674926e-34],
    [4.758369113356647, 8.208286548965223, 4.4993686951301376e-18],
    [4.758369113356647, 10.944382065286963, 1.1020274941349853e-33]])
STRAIGHT_F = [[1, 6, 7, 2], [2, 7, 8, 3], [6, 11, 12, 7], [7, 12, 13, 8], [0, 5, 10, 11, 6, 1], [3, 8, 13, 14, 9, 4]]


def test_a_nearly_straight_free_edge_is_converged_but_warned_and_its_force_densities_are_a_self_stress_apart():
    """Converged (a finite fixed point exists: the input's free edge is 1e-17 from straight) with the free edge's
    force densities 6e6 times the median - forces of 1e8 kN. Two runs, the second translated and rotated, agree on
    the positions to 4e-9 of the diagonal but not on those force densities (34 % apart): their difference is a
    self-stress of the geometry. The spread warning (1e6 times the median) tells the designer."""
    from formfind.loads import LoadCase
    from formfind.mesh import PolygonMesh
    from formfind.thrust import ThrustNetwork
    point = np.zeros(15)
    point[7] = 2.93811791
    net = ThrustNetwork(PolygonMesh.from_faces(STRAIGHT_V, STRAIGHT_F), [0, 1, 2, 3, 4, 5, 7, 10, 11, 12, 13, 14],
                        LoadCase(thickness=0.2971575805122091, unit_weight=25.0, point_loads=point))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FormfindWarning)
        ra = form_find(net, tol=1e-8, max_iters=150, backend="splu")
        moved = rigid_motion_network(net, 0.7, np.array([40.0, -30.0, 5.0]))
        rb = form_find(moved, tol=1e-8, max_iters=150, backend="splu")
    assert ra.converged and rb.converged
    assert any("times the median" in w for w in ra.warnings), ra.warnings
    c, s = np.cos(0.7), np.sin(0.7)
    back = (rb.vertices - np.array([40.0, -30.0, 5.0])) @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    assert float(np.abs(back - ra.vertices).max()) / net.mesh.bbox_diagonal <= 1e-6
    dw = ra.weights - rb.weights
    if float(np.abs(dw).max()) > 1e-2 * float(ra.weights.max()):
        assert self_stress_share(ra, dw) <= 1e-5


# found by searching thrust_cases (free edges) for claims far from a much tighter run: free vertex 6 on the straight
# free edge 0-6-12 (z = 0) between supports, a 6 m bay each side
TAIL_V = np.array([
    [0.0, 0.0, 0.0], [0.0, 0.9529858035910765, 0.0], [0.0, 1.905971607182153, 0.0], [0.0, 2.85895741077323, 0.0],
    [0.0, 3.811943214364306, 0.0], [0.0, 4.7649290179553825, 0.0], [6.0, 0.0, 0.0],
    [6.0, 0.9529858035910765, 1.3056279364707217], [6.0, 1.905971607182153, 1.9584419047060821],
    [6.0, 2.85895741077323, 0.0], [6.0, 3.811943214364306, 1.3056279364707213], [6.0, 4.7649290179553825, 0.0],
    [12.0, 0.0, 0.0], [12.0, 0.9529858035910765, 1.7783515135194848e-17],
    [12.0, 1.905971607182153, 2.8774331928193445e-17], [12.0, 2.85895741077323, 2.8774331928193445e-17],
    [12.0, 3.811943214364306, 1.778351513519485e-17], [12.0, 4.7649290179553825, 0.0]])
TAIL_F = [[0, 6, 7, 1], [2, 8, 9, 3], [3, 9, 10, 4], [4, 10, 11, 5], [6, 12, 13, 7], [8, 14, 15, 9], [9, 15, 16, 10],
          [10, 16, 17, 11], [1, 7, 13, 14, 8, 2]]


def test_a_sublinear_tail_on_a_straight_free_edge_is_not_claimed_early():
    """The free edge's force density (edges 0-6, 6-12) grows without settling, ever more slowly (residual ~1/w^2):
    a few plain steps contract steadily at 0.93 and the estimate claimed convergence at tol 1e-8 with the state
    1.2e-5 of the diagonal from a run at tol 1e-13. A claim now also needs the outliers (force densities 100 times
    the median and more) to have stopped growing: the claim comes 14 iterations later, 3.9e-8 from there."""
    from formfind.loads import LoadCase
    from formfind.mesh import PolygonMesh
    from formfind.thrust import ThrustNetwork
    net = ThrustNetwork(PolygonMesh.from_faces(TAIL_V, TAIL_F), [0, 1, 2, 3, 4, 5, 9, 11, 12, 13, 14, 15, 16, 17],
                        LoadCase(thickness=0.20067143171433982, unit_weight=12.554380219320034, live_load=0.5))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FormfindWarning)
        r = form_find(net, tol=1e-8, max_iters=150, backend="qdldl" if BACKEND == "qdldl" else "splu")
        tight = form_find(net, tol=1e-13, max_iters=5000, backend="qdldl" if BACKEND == "qdldl" else "splu")
    assert r.residual_max_rel <= 1e-9
    dist = float(np.abs(r.vertices - tight.vertices).max()) / net.mesh.bbox_diagonal
    assert not r.converged or dist <= 1e-7, f"converged at {r.iterations}, {dist:.2e} from the tight run"


# found by searching thrust_cases(free_edges=True) for converged runs far from a much tighter run: two free
# vertices, 16 on a straight free edge 15-16-17 between supports (its force densities keep creeping up)
SLOW_V = np.array([
    [0.0, 0.0, 0.0], [0.0, 0.4660823700359048, 0.0], [0.0, 0.9321647400718096, 0.0],
    [0.0, 1.3982471101077145, 0.0], [0.0, 1.8643294801436192, 0.0], [0.0, 2.330411850179524, 0.0],
    [1.0491029634108109, 0.0, 0.0], [0.9931256746045747, 0.4947051954179382, -5.318335738092017e-18],
    [1.1181152730864419, 0.9564818006446382, -5.318335738092017e-18],
    [1.1412637860947947, 1.3480015321006749, -5.318335738092017e-18],
    [0.9484962702799299, 1.914657821019298, 0.3493038813215555],
    [1.0491029634108109, 2.330411850179524, -2.52823193933345e-18], [2.0982059268216218, 0.0, 0.0],
    [2.0982059268216218, 0.4660823700359048, -5.318335738092017e-18],
    [2.0982059268216218, 0.9321647400718096, -4.772969698039126e-18],
    [2.0982059268216218, 1.3982471101077145, -3.6013223178094555e-20],
    [2.0982059268216218, 1.8643294801436192, 2.3462208414620165e-18],
    [2.0982059268216218, 2.330411850179524, 6.773227248699079e-34]])
SLOW_F = [[2, 8, 9, 3], [3, 9, 10, 4], [4, 10, 11, 5], [8, 14, 15, 9], [9, 15, 16, 10], [10, 16, 17, 11],
          [0, 6, 12, 13, 7, 1], [1, 7, 13, 14, 8, 2]]


def test_a_slow_weight_mode_is_not_called_converged():
    """The positions contracted geometrically (ratio 0.843 on plain steps) to 1.7e-9 per step, so the estimate
    said 9e-9 <= tol at iteration 1974, while the force densities of the heavy edges still crept (their
    fixed-point residual grew, 4.6e-5 per step): the state was 6.1e-5 of the diagonal from the fixed point a
    run at tol 1e-13 reaches. A claim now also needs the heavy edges' residual to decrease. On another processor
    (OPENBLAS_CORETYPE=Haswell) the free edge's force density crept on at a residual of 2e-11 an iteration (100
    000 times the median, in bursts) while the steps were at the rounding level, and the claim came 4.3e-7 from
    the tight run: outliers above 1e-12 now block claims too, and no run of this case claims (it has no fixed
    point with finite forces: the edge straightens as its force density grows)."""
    from formfind.loads import LoadCase
    from formfind.mesh import PolygonMesh
    from formfind.thrust import ThrustNetwork
    net = ThrustNetwork(PolygonMesh.from_faces(SLOW_V, SLOW_F), [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14, 15, 17],
                        LoadCase(thickness=0.05, unit_weight=10.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FormfindWarning)
        r = form_find(net, tol=1e-8, max_iters=3000, backend="splu")
        tight = form_find(net, tol=1e-13, max_iters=5000, backend="splu")
    assert r.residual_max_rel <= 1e-9 and tight.residual_max_rel <= 1e-9
    dist = float(np.abs(r.vertices - tight.vertices).max()) / net.mesh.bbox_diagonal
    # honest: either within 10 tol of the tight run, or not converged (and it says so)
    assert dist <= 1e-7 or not r.converged, f"converged at {r.iterations} but {dist:.2e} from the fixed point"
    if not r.converged:
        assert r.status in ("max_iters", "stalled") and ("did not converge" in r.message or "stalled" in r.message)


def assert_claim_holds_on_its_own_update(net, tol: float, onward_steps: int = 2000) -> None:
    """What a convergence claim promises: its own (plain) update goes on by at most ``tol`` of the diagonal. Runs
    ``net`` at ``tol``; a run that does not claim must say so (``max_iters`` or ``stalled``)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FormfindWarning)
        r = form_find(net, tol=tol, max_iters=3000, backend=BACKEND)
        onward = form_find(net, tol=1e-15, max_iters=onward_steps, accel="none", steady="off", w0=r.weights,
                           backend=BACKEND)
    assert r.residual_max_rel <= 1e-9 and onward.residual_max_rel <= 1e-9
    if not r.converged:
        assert r.status in ("max_iters", "stalled"), r.status
        return
    moved = float(np.linalg.norm(onward.vertices - r.vertices, axis=1).max()) / net.mesh.bbox_diagonal
    assert moved <= tol, f"claimed at {r.iterations}, and its own update moves on by {moved:.2e} of the diagonal"


# found by re-sampling thrust_cases(free_edges=True) on 2026-12-20 (README, Known limitations): a narrow vault, a
# 4 x 6 grid supported all round, its eight free vertices perturbed; everything else on the regular grid
STRIP_FREE = {
    7: [0.6639838023631754, 1.6331734299312437, 0.6220394351821684],
    8: [0.6648773662002327, 3.285275271042688, 0.9372388512755577],
    9: [0.6676979652911428, 4.92617732688188, 0.9383732266017117],
    10: [0.6643004416952812, 6.563528602201265, 0.6238489366139209],
    13: [1.3335954096535116, 1.641488573372901, 0.6255561281341245],
    14: [1.336092545531378, 3.283810715691902, 0.9364128060653613],
    15: [1.3352083820174454, 4.917125676959042, 0.9371884005732651],
    16: [1.331907902947389, 6.568045970583595, 0.6243337172508963],
}


def _strip_free_network():
    """The narrow vault of ``STRIP_FREE``: a 4 x 6 grid supported all round, its eight free vertices perturbed."""
    from formfind.loads import LoadCase
    from formfind.mesh import PolygonMesh
    from formfind.thrust import ThrustNetwork
    xs, ys = np.array([0.0, 2.0 / 3.0, 4.0 / 3.0, 2.0]), np.arange(6) * (8.202509084054252 / 5.0)
    V = np.array([[x, y, 0.0] for x in xs for y in ys])
    for k, p in STRIP_FREE.items():
        V[k] = p
    faces = [[6 * i + j, 6 * (i + 1) + j, 6 * (i + 1) + j + 1, 6 * i + j + 1] for i in range(3) for j in range(5)]
    supports = [k for k in range(24) if k not in STRIP_FREE]
    return ThrustNetwork(PolygonMesh.from_faces(V, faces), supports,
                         LoadCase(thickness=0.28020300754006733, unit_weight=23.149758871562078, live_load=2.0))


def test_a_claim_on_an_ill_conditioned_fixed_point_is_a_fixed_point_of_its_own_update():
    """At tol 1e-6 the run once claimed convergence after 9 iterations 3.0e-5 of the diagonal from where a run at
    tol 1e-15 ended (5889 iterations), and plain steps from the claim moved it only 3.2e-7. The fixed point is
    isolated but ill-conditioned: the positions move ~140 diagonals per unit of the thrust scale and the update
    contracts along that mode by about 1 - 1e-5 an iteration, so neither run was at it (since 2026-12-20 claims
    at tol 1e-8, 1e-10 and 1e-13, each in 32-34 iterations after a jump, agree to 5e-11). A claim also needs
    the distance estimate to have stopped growing (it rose 6.8e-8, 7.4e-8, 8.0e-8 over those plain steps): the
    run goes on to the jump. Either way what a claim promises must hold: its own update goes no further than
    tol."""
    assert_claim_holds_on_its_own_update(_strip_free_network(), tol=1e-6)


def test_a_claim_from_a_single_scale_has_its_position_error_estimated_from_the_tangent(monkeypatch):
    """The same network at tol 1e-6: one program met the scale search's old end (2.7e-8 off, 0.3 tol asked), and
    the claim was 3.7e-6 of the diagonal from the fixed point (positions move ~140 diagonals per unit of scale
    here; the update barely moves along it). The program's tangent gives the slope and that sensitivity, the
    search continues, and the claim is within 0.3 tol (6.2e-8), as its reported estimate says."""
    import formfind.thrust as thrust
    net = _strip_free_network()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FormfindWarning)
        loose = form_find(net, tol=1e-6, max_iters=3000, backend=BACKEND)
        monkeypatch.setattr(thrust, "STEADY_SCALE_TOL", 1e-14)
        monkeypatch.setattr(thrust, "STEADY_SCALE_SHARE", 1e-9)
        reference = form_find(net, tol=1e-8, max_iters=3000, backend=BACKEND)
    assert reference.converged and reference.extra["steady_state"]["scale_mismatch"] <= 1e-13
    assert loose.converged and loose.extra["steady_state"]["scale_position_error"] <= 0.3e-6
    d = float(np.abs(loose.vertices - reference.vertices).max()) / net.mesh.bbox_diagonal
    assert d <= 0.3e-6, d


# found by sampling how far the plain update goes on from every claim (2026-12-20): a 7 x 8 grid with holes and
# hexagons, a nearly straight free edge (force densities 6e14 times the median)
EMERGE_V = np.array([
    [0.0, 0.0, 0.0], [0.0, 1.614399070170639, 0.0], [0.0, 3.228798140341278, 0.0], [0.0, 4.843197210511917, 0.0],
    [0.0, 6.457596280682556, 0.0], [0.0, 8.071995350853195, 0.0], [0.0, 9.686394421023834, 0.0], [0.0,
    11.300793491194472, 0.0], [0.47040975163028714, 0.0, 0.0], [0.47040975163028714, 1.614399070170639,
    0.41737440342457616], [0.47040975163028714, 3.228798140341278, 0.6804487283026583], [0.47040975163028714,
    4.843197210511917, 0.7824981821735413], [0.47040975163028714, 6.457596280682556, 0.7423652147983308],
    [0.47040975163028714, 8.071995350853195, -2.2655244068974037e-17], [0.47040975163028714, 9.686394421023834,
    0.34505729506135974], [0.47040975163028714, 11.300793491194472, -1.1327622034487019e-17], [0.9408195032605743,
    0.0, 0.0], [0.9408195032605743, 1.614399070170639, 0.6725738117595261], [0.9408195032605743, 3.228798140341278,
    1.0946720014481859], [0.9408195032605743, 4.843197210511917, 1.254646886853682], [0.9408195032605743,
    6.457596280682556, 1.185134548301313], [0.9408195032605743, 8.071995350853195, 0.9384791945143098],
    [0.9408195032605743, 9.686394421023834, 0.5473169058179712], [0.9408195032605743, 11.300793491194472,
    -1.962001689266825e-17], [1.4112292548908614, 0.0, 0.0], [1.4112292548908614, 1.614399070170639,
    0.7585056370005587], [1.4112292548908614, 3.228798140341278, -2.2655244068974037e-17], [1.4112292548908614,
    4.843197210511917, 1.4125100246498954], [1.4112292548908614, 6.457596280682556, 1.3322440898994743],
    [1.4112292548908614, 8.071995350853195, 1.0534695886001473], [1.4112292548908614, 9.686394421023834,
    0.6138714202741259], [1.4112292548908614, 11.300793491194472, -2.2655244068974037e-17], [1.8816390065211486,
    0.0, 0.0], [1.8816390065211486, 1.614399070170639, 0.672573811759526], [1.8816390065211486, 3.228798140341278,
    1.0946720014481859], [1.8816390065211486, 4.843197210511917, 1.2546468868536818], [1.8816390065211486,
    6.457596280682556, 1.185134548301313], [1.8816390065211486, 8.071995350853195, 0.93847919451431],
    [1.8816390065211486, 9.686394421023834, 0.5473169058179711], [1.8816390065211486, 11.300793491194472,
    -1.9620016892668246e-17], [2.3520487581514358, 0.0, 0.0], [2.3520487581514358, 1.614399070170639,
    0.41737440342457605], [2.3520487581514358, 3.228798140341278, 0.6804487283026581], [2.3520487581514358,
    4.843197210511917, 0.782498182173541], [2.3520487581514358, 6.457596280682556, 0.7423652147983305],
    [2.3520487581514358, 8.071995350853195, 0.5902707691739015], [2.3520487581514358, 9.686394421023834,
    0.3450572950613596], [2.3520487581514358, 11.300793491194472, -1.1327622034487017e-17], [2.8224585097817227,
    0.0, 0.0], [2.8224585097817227, 1.614399070170639, 8.856291528060505e-18], [2.8224585097817227,
    3.228798140341278, 1.104361490006725e-17], [2.8224585097817227, 4.843197210511917, 4.91487100363367e-18],
    [2.8224585097817227, 6.457596280682556, -4.9148710036336715e-18], [2.8224585097817227, 8.071995350853195,
    -1.104361490006725e-17], [2.8224585097817227, 9.686394421023834, -8.856291528060506e-18], [2.8224585097817227,
    11.300793491194472, -2.7744672132971112e-33]
])
EMERGE_F = [
    [0, 8, 9, 1], [1, 9, 10, 2], [4, 12, 13, 5], [5, 13, 14, 6], [6, 14, 15, 7], [8, 16, 17, 9], [9, 17, 18, 10],
    [12, 20, 21, 13], [16, 24, 25, 17], [17, 25, 26, 18], [24, 32, 33, 25], [25, 33, 34, 26], [26, 34, 35, 27], [27,
    35, 36, 28], [30, 38, 39, 31], [32, 40, 41, 33], [34, 42, 43, 35], [35, 43, 44, 36], [36, 44, 45, 37], [38, 46,
    47, 39], [40, 48, 49, 41], [42, 50, 51, 43], [43, 51, 52, 44], [44, 52, 53, 45], [45, 53, 54, 46], [46, 54, 55,
    47], [29, 37, 45, 46, 38, 30], [11, 19, 27, 28, 20, 12], [21, 29, 30, 31, 23, 22], [13, 21, 22, 23, 15, 14],
    [10, 18, 26, 27, 19, 11], [33, 41, 49, 50, 42, 34], [2, 10, 11, 12, 4, 3], [20, 28, 36, 37, 29, 21]
]
EMERGE_S = [0, 1, 2, 3, 4, 5, 6, 7, 8, 13, 15, 16, 24, 26, 32, 40, 48, 49, 50, 51, 52, 53, 54, 55]


def test_a_claim_waits_while_the_distance_estimate_still_grows():
    """The verification steps' ratios rose 0.960, 0.968, 0.973 (a slower mode coming out under the faster one),
    the estimate with them (5.5e-7, 6.1e-7), and the run claimed at tol 1e-6 after 396 iterations while its own
    update went on by 2.0e-6 (2 tol). A claim now waits until the estimate stops growing: 410 iterations, and
    the update goes on by 1.4e-7."""
    from formfind.loads import LoadCase
    from formfind.mesh import PolygonMesh
    from formfind.thrust import ThrustNetwork
    net = ThrustNetwork(PolygonMesh.from_faces(EMERGE_V, EMERGE_F), EMERGE_S, LoadCase(thickness=0.05, unit_weight=10.0))
    assert_claim_holds_on_its_own_update(net, tol=1e-6)


def test_zz_report_counts():
    """Print how many generated runs hit the iteration cap (run with -s to see it)."""
    if not COUNTS:
        pytest.skip("the property tests did not run")
    lines = [f"  {k}: {v:.3g}" if isinstance(v, float) else f"  {k}: {v}" for k, v in sorted(COUNTS.items())]
    print("\nproperty runs (max_iters = honest non-convergence):\n" + "\n".join(lines))
    assert COUNTS["balance: runs"] > 0
