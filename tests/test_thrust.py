"""Thrust networks (eq. 12): closed forms, exactness at every iterate, invariances, corpus, catalogue."""
from __future__ import annotations

import os
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from formfind import PolygonMesh
from formfind.errors import FormfindWarning, LoadError, OptionError, SupportError
from formfind.loads import LoadCase
from formfind.structures import list_structures, load_structure
from formfind.thrust import ThrustNetwork, form_find


def grid_vault(n=9, span=10.0, rise=2.5):
    u = np.linspace(0, span, n)
    X, Y = np.meshgrid(u, u)
    Z = rise * np.sin(np.pi * X / span) * np.sin(np.pi * Y / span)
    V = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    idx = np.arange(n * n).reshape(n, n)
    F = np.column_stack([idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()])
    m = PolygonMesh.from_faces(V, F)
    return ThrustNetwork(m, np.flatnonzero(m.boundary_vertex_mask), LoadCase())


def arch_chain(n=41, span=10.0, rise=3.0):
    x = np.linspace(0, span, n)
    z = 4 * rise * x * (span - x) / span ** 2 * (1 + 0.1 * np.sin(3 * np.pi * x / span))
    V = np.column_stack([x, np.zeros(n), z])
    lines = np.column_stack([np.arange(n - 1), np.arange(1, n)])
    m = PolygonMesh.from_faces(V, [], lines=lines)
    return m


def test_every_iterate_exact_and_compressive():
    net = grid_vault()
    seen = []

    def cb(info):
        seen.append((info["residual"], info["w"].min()))
        return False

    r = form_find(net, callback=cb, tol=1e-8)
    assert r.converged and r.status == "converged"
    assert len(seen) == r.iterations
    assert max(s[0] for s in seen) <= 1e-9
    assert min(s[1] for s in seen) > 0
    s = r.summary()
    assert s["residual_max_rel"] <= 1e-9
    np.testing.assert_allclose(np.sum(r.reactions, axis=0) + np.array([0, 0, -r.loads.sum()]), 0, atol=1e-9)
    assert s["min_force"] > 0


def test_arch_with_fixed_plan_is_the_parabola():
    """A load uniform in plan on an arch: the funicular is a parabola through the supports."""
    m = arch_chain()
    x = m.vertices[:, 0]
    loads = np.full(m.n_vertices, 1.0)
    loads[[0, -1]] = 0.5
    net = ThrustNetwork(m, [0, m.n_vertices - 1], LoadCase(self_weight=False, point_loads=loads))
    r = form_find(net, fixed_plan=True, rise=3.0)
    assert r.converged, r.message
    span = x[-1]
    parabola = 4 * 3.0 * x * (span - x) / span ** 2
    np.testing.assert_allclose(r.vertices[:, 2], parabola, atol=1e-8)
    np.testing.assert_allclose(r.vertices[:, :2], m.vertices[:, :2], atol=0)


def test_arch_moving_plan_reaches_funicular_of_its_loads():
    """Default method: every iterate is exact, so the converged arch is the funicular polygon of its loads."""
    m = arch_chain(n=21)
    net = ThrustNetwork(m, [0, m.n_vertices - 1], LoadCase(self_weight=False, line_load=5.0, line_load_per="plan"))
    r = form_find(net, tol=1e-9)
    assert r.converged
    # horizontal thrust constant along the arch, compression everywhere
    h = r.forces["horizontal_force"]
    np.testing.assert_allclose(h, h.mean(), rtol=1e-9)
    assert r.residual_max_rel <= 1e-9


def test_symmetric_vault_keeps_symmetry():
    net = grid_vault(n=11)
    r = form_find(net, tol=1e-9)
    x = r.vertices
    n = 11
    X = x[:, 0].reshape(n, n)
    Z = x[:, 2].reshape(n, n)
    np.testing.assert_allclose(Z, Z[:, ::-1], atol=1e-7)
    np.testing.assert_allclose(Z, Z.T, atol=1e-7)
    np.testing.assert_allclose(X + X[:, ::-1], 10.0, atol=1e-7)


def test_accelerated_and_plain_reach_same_fixed_point():
    net = grid_vault(n=7)
    a = form_find(net, accel="anderson", tol=1e-9)
    p = form_find(net, accel="none", tol=1e-9, max_iters=100000)
    assert a.converged and p.converged
    assert a.iterations * 5 < p.iterations
    diag = net.mesh.bbox_diagonal
    assert np.abs(a.vertices - p.vertices).max() / diag < 1e-6


@pytest.mark.parametrize("angle", [0.0, 0.7, 2.0])
def test_translation_and_vertical_rotation_commute(angle):
    net = grid_vault(n=7)
    r0 = form_find(net, tol=1e-10)
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    t = np.array([3.0, -2.0, 1.5])
    m2 = net.mesh.with_vertices(net.mesh.vertices @ R.T + t)
    r1 = form_find(ThrustNetwork(m2, net.supports, net.loads), tol=1e-10)
    np.testing.assert_allclose(r1.vertices, r0.vertices @ R.T + t, atol=1e-7)


@pytest.mark.parametrize("site", [(2.6e6, 1.2e6, 430.0), (5.0e5, 5.2e6, 0.0)])
def test_site_coordinates_solve_as_at_the_origin(site):
    """A vault in site coordinates (Swiss LV95 2.6e6 m; UTM 5e5, 5.2e6 m) is solved in a frame at its centre and
    returned in the input's: as many iterations as at the origin (469 instead of 34 before, at 2.6e6 m), the same
    shape and force densities up to the float64 rounding of the input itself, the supports bit for bit, the frame
    recorded, and the callback and recorded iterates in the input's coordinates."""
    net = ThrustNetwork.from_structure(load_structure("cross-vault", size=400))
    r0 = form_find(net)
    site = np.asarray(site)
    moved = ThrustNetwork(net.mesh.with_vertices(net.mesh.vertices + site), net.supports, net.loads)
    seen = []
    r1 = form_find(moved, callback=lambda info: seen.append(info["x"].copy()) and False, record_iterates=True)
    assert r0.converged and r1.converged
    assert r1.iterations == r0.iterations
    assert r1.mesh is moved.mesh
    np.testing.assert_array_equal(r1.vertices[net.supports], moved.mesh.vertices[net.supports])
    np.testing.assert_allclose(r1.vertices - site, r0.vertices, rtol=0, atol=1e-8)
    active = r0.weights > 0
    np.testing.assert_allclose(r1.weights[active], r0.weights[active], rtol=1e-6)
    # at 5.2e6 m float64 rounds a coordinate to 9.3e-10 m, and the positions' residual is 1.5e-9: warned
    assert r1.residual_max_rel <= 1e-8 and bool(r1.warnings) == (r1.residual_max_rel > 1e-9)
    assert r1.extra["local_frame_origin"][:2] == pytest.approx(site[:2], rel=1e-5)
    assert np.abs(seen[-1] - r1.vertices).max() < 1e-6 and np.abs(r1.iterates[-1] - r1.vertices).max() < 1e-6


def test_an_inert_vertex_far_from_a_site_mesh_comes_back_as_it_was():
    """An unreferenced vertex at the origin beside a mesh at 2.6e6 m: moved to the mesh's frame and back it came
    out 9e-11 m off (0.1 - 2.6e6 + 2.6e6 rounds); held vertices are now returned as the input has them."""
    net = grid_vault(n=7)
    site = np.array([2.6e6, 1.2e6, 430.0])
    v = np.vstack([net.mesh.vertices + site, [[0.1, 0.2, 0.3]]])
    mesh = PolygonMesh(v, net.mesh.face_offsets, net.mesh.face_indices, net.mesh.lines)
    with pytest.warns(FormfindWarning, match="unreferenced"):
        mesh = mesh.validate()
    r = form_find(ThrustNetwork(mesh, net.supports, net.loads), record_iterates=True)
    assert r.converged and r.vertices[-1].tolist() == [0.1, 0.2, 0.3] and r.iterates[0][-1].tolist() == [0.1, 0.2, 0.3]
    np.testing.assert_array_equal(r.vertices[net.supports], mesh.vertices[net.supports])


def test_self_weight_and_plan_areas_do_not_depend_on_where_the_mesh_lies():
    """Face areas were shoelace sums of the absolute coordinates: at 2.6e6 m a vault's self-weight came out 8e-4
    off (and the flip test's plan areas with it). Summed from each face's first corner they are the origin's."""
    net = ThrustNetwork.from_structure(load_structure("pavilion-vault", size=400))
    site = np.array([2.6e6, 1.2e6, 430.0])
    far = ThrustNetwork(net.mesh.with_vertices(net.mesh.vertices + site), net.supports, net.loads)
    near = ThrustNetwork(far.mesh.with_vertices(far.mesh.vertices - site), net.supports, net.loads)   # exact
    np.testing.assert_allclose(far.vertex_loads(), near.vertex_loads(), rtol=1e-12)
    np.testing.assert_allclose(far.mesh.face_plan_areas(), near.mesh.face_plan_areas(), rtol=1e-12)
    np.testing.assert_allclose(far.mesh.face_vector_areas(), near.mesh.face_vector_areas(), rtol=1e-12,
                               atol=1e-15)


def test_coordinates_too_far_for_float64_warn_of_the_residual_they_allow():
    """At 1e9 m float64 rounds a coordinate to 1.2e-7 m: the returned positions cannot balance the loads to 1e-9,
    and a warning says that the rounding, not the solve, limits them; the shape is that of the origin's."""
    net = grid_vault(n=7)
    r0 = form_find(net)
    site = np.array([1e9, 0.0, 0.0])
    r1 = form_find(ThrustNetwork(net.mesh.with_vertices(net.mesh.vertices + site), net.supports, net.loads))
    assert r1.converged and r1.iterations == r0.iterations
    assert r1.residual_max_rel > 1e-9
    assert any("the mesh lies 1e+09 m from the origin, where float64 rounds a coordinate to 1.2e-07 m" in w
               for w in r1.warnings)
    np.testing.assert_allclose(r1.vertices - site, r0.vertices, rtol=0, atol=1e-6)
    # a state that is not exact in its own frame (here moved by 1 mm) is not blamed on the rounding
    from dataclasses import replace
    from formfind.results import in_input_frame
    inexact = replace(r0, vertices=r0.vertices + 1e-3 * r0.free[:, None])
    back = in_input_frame(inexact, r1.mesh, site)
    assert back.residual_max_rel > 1e-6 and not any("float64 rounds" in w for w in back.warnings)
    assert any("float64 rounds" in w for w in in_input_frame(r0, r1.mesh, site).warnings)


def test_doubling_loads_doubles_forces_same_shape():
    net = grid_vault(n=7)
    r1 = form_find(net, tol=1e-10)
    net2 = ThrustNetwork(net.mesh, net.supports, LoadCase(unit_weight=40.0))
    r2 = form_find(net2, tol=1e-10)
    np.testing.assert_allclose(r2.vertices, r1.vertices, atol=1e-8)
    np.testing.assert_allclose(r2.forces["force"], 2 * r1.forces["force"], rtol=1e-7, atol=1e-9)


def test_total_thrust_of_a_two_bar_arch_is_the_closed_form(tmp_path):
    """result.json's total_thrust = sum over supports of |R_h| (kN) and max_horizontal_reaction: a symmetric two-bar
    arch of half-span L and rise h under P at its apex pushes P L / (2 h) on each support; bbox_diagonal (m) turns
    the relative deviations into metres. The report's first table shows them with their units."""
    from formfind.output import write_result_folder
    half_span, h, load = 3.0, 1.2, 10.0
    V = np.array([[-half_span, 0.0, 0.0], [0.0, 0.0, h], [half_span, 0.0, 0.0]])
    mesh = PolygonMesh.from_faces(V, [], lines=[[0, 1], [1, 2]])
    net = ThrustNetwork(mesh, [0, 2], LoadCase(self_weight=False, point_loads=np.array([0.0, load, 0.0])))
    s = form_find(net).summary()
    assert s["total_thrust"] == pytest.approx(load * half_span / h, rel=1e-12)
    assert s["max_horizontal_reaction"] == pytest.approx(load * half_span / (2 * h), rel=1e-12)
    assert s["bbox_diagonal"] == pytest.approx(np.hypot(2 * half_span, h), rel=1e-15)
    write_result_folder(form_find(net), tmp_path / "arch", pictures=False)
    report = (tmp_path / "arch" / "report.html").read_text()
    key = report[report.index("Key figures"):report.index("Warnings")]
    assert "total horizontal thrust</th><td>25 kN" in key and "rise</th><td>1.2 m" in key
    assert "bounding-box diagonal</th><td>6.119 m" in key and "of the diagonal = " in key


def test_rise_option_sets_the_rise():
    net = grid_vault(n=7)
    r = form_find(net, rise=4.0, tol=1e-8)
    assert r.converged
    assert abs(r.rise - 4.0) < 1e-9


def test_flat_input_needs_rise_and_then_moves_plan_by_planar_update():
    net = grid_vault(n=7, rise=0.0)
    with pytest.raises(OptionError, match="--rise"):
        form_find(net)
    r = form_find(net, rise=2.0, tol=1e-9)
    assert r.converged and abs(r.rise - 2.0) < 1e-9
    assert r.residual_max_rel <= 1e-9
    assert r.weights[r.active].min() > 0


def test_update_loads_balances_its_own_loads():
    net = grid_vault(n=7)
    r = form_find(net, update_loads=True, tol=1e-9)
    assert r.converged
    np.testing.assert_allclose(r.loads, net.vertex_loads(r.vertices), rtol=1e-6)
    assert r.residual_max_rel <= 1e-9


def _plain_self_weight(vertices, faces, thickness, unit_weight, live_load):
    """Tributary self-weight and plan-area live load per vertex by a plain loop over faces (independent of
    formfind.loads): each face's 3D / plan area split equally among its corners."""
    loads = np.zeros(len(vertices))
    for face in faces:
        p = vertices[face]
        vector_area = 0.5 * sum(np.cross(p[k], p[(k + 1) % len(face)]) for k in range(len(face)))
        loads[face] += (np.linalg.norm(vector_area) * thickness * unit_weight
                        + abs(vector_area[2]) * live_load) / len(face)
    return loads


def _plain_residual(x, w, edges, loads, free):
    """CONTRACT.md residual of eq. 12 by hand: max_i |sum_j w_ij (x_j - x_i) + F_i e_z| / max(F_i, sum_j |..|)."""
    force = w[:, None] * (x[edges[:, 1]] - x[edges[:, 0]])
    r = np.zeros_like(x)
    np.add.at(r, edges[:, 0], force)
    np.add.at(r, edges[:, 1], -force)
    r[:, 2] += loads
    size = np.zeros(len(x))
    np.add.at(size, edges.ravel(), np.repeat(np.linalg.norm(force, axis=1), 2))
    return float((np.linalg.norm(r, axis=1) / np.maximum(loads, size))[free].max())


@pytest.mark.parametrize("name, flat, options", [
    ("barrel-vault", False, {}), ("dome-oculus", False, {}),
    ("dome-oculus", False, {"fixed_plan": True}), ("pavilion-vault", True, {"rise": 2.5}),
    ("pavilion-vault", True, {"rise": 2.5, "fixed_plan": True})])
def test_update_loads_state_balances_the_self_weight_of_its_own_geometry(name, flat, options):
    """The last solve of the load update used the loads of the iterate before it: the returned network balanced
    the self-weight of its own geometry only to 4.4e-9 (barrel vault at 300 vertices, above CONTRACT.md's 1e-9)
    while reporting 3e-15; the fixed plan and a flat input ignored update_loads altogether (the input's loads:
    0.6 % off on the domed oculus with the fixed plan). The state is now solved again with the loads of the newest
    geometry until it balances its own self-weight to 1e-11, checked by hand here."""
    from formfind.structures import load_structure
    st = load_structure(name, size=300)
    mesh = st.mesh.with_vertices(np.column_stack([st.mesh.vertices[:, :2], np.zeros(st.mesh.n_vertices)])) \
        if flat else st.mesh
    net = ThrustNetwork(mesh, st.supports, ThrustNetwork.from_structure(st).loads)
    r = form_find(net, update_loads=True, **options)
    assert r.converged and r.residual_max_rel <= 1e-9 and r.extra["update_loads"] is True
    own = _plain_self_weight(r.vertices, mesh.faces, st.thickness, st.unit_weight, st.live_load or 0.0)
    free = ~net.support_mask & mesh.referenced
    by_hand = _plain_residual(r.vertices, r.weights, mesh.edges, own, free)
    assert by_hand <= 1e-10
    assert 1 <= r.extra["load_resolves"] <= 50 and r.extra["load_defect"] <= 1e-11
    assert abs(np.log10(by_hand) - np.log10(r.extra["load_defect"])) < 0.5       # the same figure
    np.testing.assert_allclose(r.reactions[:, 2].sum(), own.sum(), rtol=1e-10)   # reactions carry that weight
    if "rise" in options:
        assert abs(r.rise - options["rise"]) <= 1e-9


def test_update_loads_reaches_its_fixed_point_by_jumps():
    """With update_loads the steady-state jump was made once, under the loads of that moment; the update then
    crawled to the loads' own fixed point (the quad dome at 300 vertices: 4740 iterations, 7.3 s; dome-tri at 1e4
    vertices: 5000 iterations, not converged). The jump is now repeated under the loads of each jump's geometry
    until they settle: the same fixed point as the update alone (steady='off') at a tolerance 1000x tighter."""
    from formfind.structures import load_structure
    net = ThrustNetwork.from_structure(load_structure("dome-quad", size=150))
    jumped = form_find(net, update_loads=True)
    assert jumped.converged and jumped.iterations <= 100
    assert jumped.extra["steady_state"]["load_jumps"] >= 2 and jumped.extra["load_defect"] <= 1e-11
    crawled = form_find(net, update_loads=True, steady="off", tol=1e-9, max_iters=20000)
    assert crawled.converged
    gap = np.linalg.norm(jumped.vertices - crawled.vertices, axis=1).max() / net.mesh.bbox_diagonal
    assert gap <= 1e-6                                            # the run's tolerance (measured 2.1e-8)


def test_update_loads_scale_search_from_an_infeasible_scale_goes_to_the_input_lengths():
    """The vault with openings at 200 vertices under updated loads jumped at iteration 31 from a thrust scale of
    0.950, which the links cannot span; the search halved towards the input's lengths (c = 1), gave up after
    three programs that did not finish (0.950, 0.975, 0.988; the root is at 0.996) and the run stalled after 4995
    iterations. From an infeasible scale the search now goes to c = 1 and takes Newton's step from there."""
    from formfind.structures import load_structure
    st = load_structure("vault-openings", size=200)
    net = ThrustNetwork.from_structure(st)
    r = form_find(net, update_loads=True)
    assert r.converged and r.iterations <= 100, (r.status, r.iterations)
    assert r.extra["steady_state"]["status"] == "solved" and r.extra["steady_state"]["jumped_at"] is not None
    own = _plain_self_weight(r.vertices, net.mesh.faces, st.thickness, st.unit_weight, st.live_load or 0.0)
    free = ~net.support_mask & net.mesh.referenced
    assert _plain_residual(r.vertices, r.weights, net.mesh.edges, own, free) <= 1e-10


def test_resume_of_a_converged_run_claims_in_a_few_iterations():
    """Resumed from its own converged weights, the quad dome took 24 iterations to claim again: its accelerated
    steps were ~1e-11 (tol 1e-6) but too noisy for a contraction ratio, so the estimate stayed inf until the
    steady-state jump. Such steps are now verified by plain steps once. With update_loads the resumed run also
    started under the input's loads, which pulled the converged state away (the pavilion vault: 41 iterations,
    as many as from w = 1); it now starts under the loads of its starting geometry."""
    from formfind.structures import load_structure
    for name, options, most in (("dome-quad", {}, 10), ("pavilion-vault", {"update_loads": True}, 15)):
        net = ThrustNetwork.from_structure(load_structure(name, size=300))
        first = form_find(net, **options)
        again = form_find(net, w0=first.weights, **options)
        assert first.converged and again.converged
        assert again.iterations <= most, (name, again.iterations)
        moved = np.linalg.norm(again.vertices - first.vertices, axis=1).max() / net.mesh.bbox_diagonal
        assert moved <= 1e-6, (name, moved)
        if options:
            assert again.extra["start_load_resolves"] >= 1 and again.extra["load_defect"] <= 1e-11


def test_plain_steps_after_a_jump_estimate_their_distance():
    """After the steady-state jump, the domed oculus at 175 vertices under updated loads took 50 plain steps far
    below tol 1e-6 with an infinite distance estimate: the heavy edges' residual ratio of the first step after the
    jump (1.43, from 2.6e-9 to 3.7e-9) stayed in the estimate's window while the later ones were at the rounding
    level (not recorded), so only the return to accelerated steps ended the run (85 iterations; dome-quad and
    dome-tri at 800 vertices alike). A step at the rounding level now leaves the window too: 40 iterations, the
    same fixed point."""
    from formfind.structures import load_structure
    net = ThrustNetwork.from_structure(load_structure("dome-oculus", size=175))
    r = form_find(net, update_loads=True)
    assert r.converged and r.extra["steady_state"]["jumped_at"] is not None
    assert r.iterations <= r.extra["steady_state"]["jumped_at"] + 20, r.iterations
    tight = form_find(net, update_loads=True, tol=1e-11)
    assert tight.converged
    assert np.linalg.norm(r.vertices - tight.vertices, axis=1).max() / net.mesh.bbox_diagonal <= 1e-6


def test_a_load_case_refuses_bad_values_where_it_is_made():
    """``LoadCase(thickness=-1)`` was accepted and failed only at the solve, away from the cell that made the
    mistake; each field is checked where the case is made (the lengths of per-vertex arrays at the solve)."""
    import dataclasses
    for fields, match in (({"thickness": -1.0}, r"thickness must be a finite number >= 0 \(m\), got -1.0"),
                          ({"unit_weight": float("nan")}, "unit_weight must be a finite number >= 0, got nan"),
                          ({"live_load": "2"}, "live_load must be a number, got text"),
                          ({"point_loads": np.ones((2, 2))}, r"point_loads has shape \(2, 2\); give one value per "
                                                              r"vertex$"),
                          ({"given": np.array([np.nan, -1.0])}, "given loads at vertex 1 is -1.0"),
                          ({"self_weight": 1}, "self_weight must be True or False, got 1"),
                          ({"line_load_per": "area"}, "line_load_per must be 'length' or 'plan'"),
                          # these ended in a raw AttributeError ('dict' object has no attribute 'item')
                          ({"point_loads": {5: 10.0}}, r"point_loads is one value per vertex \(\(n,\) kN\), not a "
                                                       r"mapping; .* p = np\.zeros\(mesh\.n_vertices\); p\[\[5, 9\]\]"),
                          ({"given": {5: 10.0}}, r"not a mapping; .* np\.full\(mesh\.n_vertices, np\.nan\)"),
                          ({"unit_weight": None}, "unit_weight must be a number, got None$"),
                          ({"thickness": {0.1, 0.2}}, r"thickness must be a number, got set \{0\.1, 0\.2\}$")):
        with pytest.raises(LoadError, match=match):
            LoadCase(**fields)
    with pytest.raises(LoadError, match="thickness must be"):
        dataclasses.replace(LoadCase(), thickness=-0.1)
    case = LoadCase(thickness=np.full(7, 0.1), given=np.array([np.nan, 2.0]))   # lengths: checked at the solve
    net = grid_vault(n=5)
    with pytest.raises(LoadError, match=r"thickness has shape \(7,\); give a number or one value per vertex \(25\)"):
        form_find(ThrustNetwork(net.mesh, net.supports, case))


@pytest.mark.parametrize("option, value, nearest", [
    ("accel", "andersen", "anderson"), ("method", "updte", "update"), ("backend", "pardisso", "pardiso"),
    ("steady", "atuo", "auto"),
])
def test_a_mistyped_choice_gets_the_nearest(option, value, nearest):
    net = grid_vault(n=5)
    with pytest.raises(OptionError, match=rf"unknown .*'{value}' \(did you mean '{nearest}'\?\); choose"):
        form_find(net, **{option: value})


def test_bad_input_errors():
    net = grid_vault(n=5)
    with pytest.raises(LoadError, match="total load is zero"):
        form_find(ThrustNetwork(net.mesh, net.supports, LoadCase(unit_weight=0.0)))
    with pytest.raises(LoadError, match="thickness"):
        form_find(ThrustNetwork(net.mesh, net.supports, LoadCase(thickness=-1.0)))
    with pytest.raises(SupportError, match="no supports"):
        form_find(ThrustNetwork(net.mesh, [], LoadCase()))
    with pytest.raises(SupportError, match="every vertex"):
        form_find(ThrustNetwork(net.mesh, np.arange(net.mesh.n_vertices), LoadCase()))
    with pytest.raises(SupportError, match="not a vertex"):
        ThrustNetwork(net.mesh, [10_000], LoadCase())
    with pytest.raises(OptionError, match="unknown option"):
        form_find(net, tolerance=1e-3)


def test_resume_from_saved_weights_is_immediate():
    net = grid_vault(n=7)
    r = form_find(net, tol=1e-9)
    r2 = form_find(net, w0=r.weights, tol=1e-8)
    assert r2.converged and r2.iterations < r.iterations
    assert np.abs(r2.vertices - r.vertices).max() < 1e-7


def test_deterministic():
    net = grid_vault(n=7)
    a = form_find(net)
    b = form_find(net)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.weights, b.weights)


SMALL = {"arch": 41}


@pytest.mark.parametrize("name", [i.name for i in list_structures()])
def test_catalogue_structure_converges(name):
    """Every catalogue structure, dome-tri included: its update alone stalls (see below), and the steady-state
    jump (formfind.steady) takes it to the fixed point."""
    st = load_structure(name, size=SMALL.get(name, 150))
    net = ThrustNetwork.from_structure(st)
    r = form_find(net, max_iters=3000)
    assert r.converged, (name, r.message)
    assert r.residual_max_rel <= 1e-9
    assert r.weights[r.active].min() > 0
    np.testing.assert_allclose(r.reactions.sum(axis=0)[2], r.loads.sum(), rtol=1e-9)


def test_near_mechanism_dome_ends_stalled_with_exact_state():
    """dome-tri: a spherical cap of half-angle ~70 deg (beyond the 51.8 deg where a membrane dome's hoops go into
    tension). The compression-only state drops the lower hoop edges and what is left is a near-mechanism: Anderson
    stagnates and the plain update is far too slow, so the run ends early with status "stalled", not converged,
    naming the vanishing edges, and returns the last exact state. (The default run jumps to the steady state of
    the convex program and converges; this is the update without that jump.)"""
    net = ThrustNetwork.from_structure(load_structure("dome-tri", size=150))
    # the trajectory on a near-mechanism depends on rounding; SuperLU pins one on which the stall shows in time
    r = form_find(net, max_iters=3000, backend="splu", steady="off")
    assert not r.converged and r.status in ("stalled", "max_iters"), r.message
    if r.status == "stalled":
        assert r.iterations < 3000
        assert "Anderson acceleration stagnated" in r.message and "vanishing edges:" in r.message
        assert len(r.vanishing_edges) >= 24
        assert f"{len(r.vanishing_edges)} edges have vanished" in r.message
    else:
        # with OPENBLAS_CORETYPE=Haswell (2026-12-20) even SuperLU's trajectory keeps finding new best residuals
        # now and then, so the acceleration never counts as stagnated and the cap comes first: the message then
        # names the slow cascade instead
        assert r.iterations == 3000 and "still shrink" in r.message and "slow cascade" in r.message
    assert r.residual_max_rel <= 1e-9
    assert r.weights[r.active].min() > 0
    np.testing.assert_allclose(r.reactions.sum(axis=0)[2], r.loads.sum(), rtol=1e-9)


def _corpus():
    env = os.environ.get("FORMFIND_SHARED")
    base = Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared"
    return base / "corpus" / "selfsupporting-sss"


# hex.sss has two vertices no face uses: the reader keeps them inert and says so (issue 8's warning)
_CORPUS_WARNINGS = {"hex.sss": r"2 unreferenced vertices \(first: 632\) are kept as inert vertices"}


@pytest.mark.parametrize("fname", ["twocirc.sss", "vault-pillar.sss", "hex.sss"])
def test_corpus_networks_converge(fname):
    path = _corpus() / fname
    if not path.exists():
        pytest.skip("shared corpus not present")
    from formfind.io import read_sss
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FormfindWarning)
        s = read_sss(path)
    said = [str(w.message) for w in caught if issubclass(w.category, FormfindWarning)]
    if fname in _CORPUS_WARNINGS:
        assert any(re.search(_CORPUS_WARNINGS[fname], m) for m in said), said
    else:
        assert not said, said
    net = ThrustNetwork(s.mesh, np.flatnonzero(s.pinned), LoadCase(given=s.loads))
    kw = {"rise": 0.3 * s.mesh.bbox_diagonal} if s.flat else {}
    r = form_find(net, max_iters=5000, **kw)
    assert r.converged, r.message
    assert r.residual_max_rel <= 1e-9
    assert r.weights[r.active].min() > 0


def test_flat_input_held_as_one_part_keeps_the_update_pair_bit_for_bit():
    """The per-part rise of flat input applies only when the plan splits into independently held parts; a plan
    held as one part returns the update's own force densities (no change at all)."""
    from formfind.perfect import PerfectOptions, perfect_laplacian
    from formfind.thrust import _vertical_solve
    rng = np.random.default_rng(3)
    n = 6
    P = np.array([[x, y, 0.0] for x in np.linspace(0, 6, n) for y in np.linspace(0, 6, n)])
    F = [[i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1, i * n + j + 1] for i in range(n - 1) for j in range(n - 1)]
    mesh = PolygonMesh.from_faces(P, F)
    inner = ~mesh.boundary_vertex_mask
    P[inner, :2] += rng.uniform(-0.25, 0.25, (int(inner.sum()), 2))
    mesh = PolygonMesh.from_faces(P, F)
    net = ThrustNetwork(mesh, np.flatnonzero(mesh.boundary_vertex_mask), LoadCase())
    r = form_find(net, rise=1.5, tol=1e-9, backend="splu")
    assert r.converged and not r.extra["plan_weights"]["applied"] and r.extra["plan_weights"]["n_parts"] == 1
    plan_mesh = mesh.with_vertices(np.column_stack([P[:, :2], np.zeros(len(P))]))
    pres = perfect_laplacian(plan_mesh, fixed=net.support_mask, rhs="zero", normalise=True,
                             options=PerfectOptions(tol=1e-9, backend="splu", check_existence=False))
    x, w, _, _ = _vertical_solve(net, pres.weights, np.column_stack([pres.vertices[:, :2], P[:, 2]]),
                                 net.vertex_loads(), 1.5, "splu")
    assert np.array_equal(r.vertices, x) and np.array_equal(r.weights, w)


def test_flat_input_split_into_parts_gives_each_part_the_rise():
    """Two arches of different span, joined by an edge a-b that vanishes in plan (nothing balances it in y):
    the plan fixes each arch's force densities only up to its own scale, so each arch is given the rise; the
    state stays an exact pair with positive force densities, and the split is reported."""
    V = np.array([[1.0, 0, 0], [2.0, 0, 0], [3.0, 0, 0], [0.0, 1, 0], [2.0, 1, 0], [4.0, 1, 0]])
    lines = np.array([[0, 1], [1, 2], [3, 4], [4, 5], [1, 4]])   # a = 1 (span 2), b = 4 (span 4)
    mesh = PolygonMesh.from_faces(V, [], lines=lines)
    loads = LoadCase(point_loads=np.array([0.0, 3.0, 0.0, 0.0, 5.0, 0.0]))
    net = ThrustNetwork(mesh, [0, 2, 3, 5], loads)
    for perm in (np.arange(6), np.array([5, 3, 1, 0, 4, 2])):
        from formfind.strategies import permute_network
        r = form_find(permute_network(net, perm), rise=1.0, tol=1e-8, backend="splu")
        assert r.converged and r.residual_max_rel <= 1e-9
        assert r.extra["plan_weights"]["applied"] and r.extra["plan_weights"]["n_parts"] == 2
        assert any("parts held independently" in w for w in r.warnings)
        assert np.all(r.weights[r.active] > 0)
        np.testing.assert_allclose(r.vertices[perm[[1, 4]], 2], 1.0, rtol=1e-9)
        np.testing.assert_allclose(r.vertices[perm[[1, 4]], :2], V[[1, 4], :2], atol=1e-6)


def test_form_find_takes_a_catalogue_structure_and_names_anything_else():
    s = load_structure("pavilion-vault", size=81)
    a = form_find(s, tol=1e-8, backend="splu")
    b = form_find(ThrustNetwork.from_structure(s), tol=1e-8, backend="splu")
    assert a.converged and np.array_equal(a.vertices, b.vertices) and np.array_equal(a.weights, b.weights)
    with pytest.raises(OptionError, match=r"form_find takes a ThrustNetwork .* not PolygonMesh"):
        form_find(s.mesh)


@pytest.mark.parametrize("name", ["pavilion-vault", "dome-tri", "hex-shell"])
def test_a_result_is_its_own_fixed_point(tmp_path, name):
    """Fixed-point identity through the result folder: a converged network, written out (17 digits), read back
    and solved again as the input under the same loads, is returned where it is: every edge is then at the ratio 1
    of eq. 8, so the update starting from w = 1 comes back to it (to 1e-11 of the diagonal measured; 1e-9 asked)."""
    from formfind.output import read_result_folder, write_result_folder
    net = ThrustNetwork.from_structure(load_structure(name, size=200))
    first = form_find(net, tol=1e-10)
    assert first.converged
    write_result_folder(first, tmp_path / "first", pictures=False)
    saved = read_result_folder(tmp_path / "first")
    state = np.load(tmp_path / "first" / "state.npz")
    mesh = saved["mesh"].with_vertices(state["vertices"])
    again = form_find(ThrustNetwork(mesh, net.supports, LoadCase(given=net.vertex_loads())), tol=1e-10)
    assert again.converged and again.residual_max_rel <= 1e-9
    assert np.abs(again.vertices - first.vertices).max() <= 1e-9 * mesh.bbox_diagonal
    assert again.deviation["deviation_max"] <= 1e-9


def test_supports_on_one_line_in_plan_are_warned_before_the_network_folds():
    """A pavilion vault held along one side only folded into that side's vertical plane (every free vertex moved
    up to 10 m) with force densities of 4.4e16 kN/m; the run's only words were the general force-spread warning.
    With vertical loads every free vertex ends in the plan hull of its supports, so supports on one line (or at
    one point) with a free vertex off it get their own warning, naming the line and the farthest vertex; an arch
    (its two supports and every vertex in one vertical plane) and two sides of a barrel vault get none."""
    from formfind.supports import resolve_supports
    from formfind.thrust import _supports_in_a_line_warnings
    st = load_structure("pavilion-vault", size=64)
    base = ThrustNetwork.from_structure(st)
    side = resolve_supports(st.mesh, "box:-5,-5,-1,5,-4.9,1")
    res = form_find(ThrustNetwork(st.mesh, side, base.loads))
    (warning,) = [w for w in res.warnings if "on one straight line in plan" in w]
    far = int(np.argmax(np.abs(st.mesh.vertices[:, 1] + 5)))
    assert warning.startswith(f"the 8 supports of the network stand on one straight line in plan (through vertices "
                              f"{side.min()} and {side.max()}) and free vertex ")
    assert f"is {np.abs(st.mesh.vertices[far, 1] + 5):.3g} m off it" in warning and "--supports" in warning
    assert np.ptp(res.vertices[:, 1]) < 1e-9 * st.mesh.bbox_diagonal     # it did fold, as the warning says
    # a flat form diagram on one line of supports: the moving plan folds just the same
    flat = ThrustNetwork(st.mesh.with_vertices(st.mesh.vertices * [1, 1, 0]), side, base.loads)
    assert any("on one straight line in plan" in w for w in form_find(flat, rise=2.0, max_iters=50).warnings)
    one = np.zeros(st.mesh.n_vertices, dtype=bool)
    one[0] = True
    (point,) = _supports_in_a_line_warnings(st.mesh, one)
    assert point.startswith("the support of the network stands at one point in plan (vertex 0)")
    assert "hangs as a vertical chain" in point
    for name in ("arch", "barrel-vault", "pavilion-vault"):
        net = ThrustNetwork.from_structure(load_structure(name))
        assert _supports_in_a_line_warnings(net.mesh, net.support_mask) == [], name
    two = ThrustNetwork(st.mesh, resolve_supports(st.mesh, "box:-5,-5,-1,5,-4.9,1+box:-5,4.9,-1,5,5,1"), base.loads)
    assert _supports_in_a_line_warnings(two.mesh, two.support_mask) == []


def test_forces_far_beyond_the_total_load_are_warned():
    """A pavilion vault held at its four corners only: its straight free edges must carry their load with a sag
    of almost nothing, so the run converges to forces of ~900 times the total load (2.2e5 kN on a 237 kN vault)
    while the force densities stay within 3.2e4 of their median - under the spread warning's 1e6, so it said
    nothing. The axial-force check names the edge; the catalogue's own structures stay far below (at most 2.4)."""
    from formfind.supports import resolve_supports
    st = load_structure("pavilion-vault", size=100)
    base = ThrustNetwork.from_structure(st)
    corners = form_find(ThrustNetwork(st.mesh, resolve_supports(st.mesh, "corners"), base.loads))
    assert corners.converged and corners.residual_max_rel <= 1e-9
    total = float(corners.loads[~corners.fixed].sum())
    ratio = float(np.abs(corners.forces["force"]).max()) / total
    assert ratio > 100
    (warning,) = [w for w in corners.warnings if "times the total load" in w]
    assert f"{ratio:.3g} times the total load" in warning and "check the supports" in warning
    walls = form_find(base)
    assert walls.converged and not any("times the total load" in w for w in walls.warnings)
    for info in list_structures():
        r = form_find(ThrustNetwork.from_structure(load_structure(info.name, size=150)))
        assert not any("times the total load" in w or "times the median" in w for w in r.warnings), info.name


def test_summary_holds_plain_python_values_only():
    """summary() (and so write_result_folder's returned dict) is what result.json holds: Python numbers, strings,
    lists and dicts, never a numpy scalar (the steady-state jump's scale_position_error was an np.float64)."""
    def numpy_values(value, path="summary"):
        if isinstance(value, dict):
            return [p for key, v in value.items() for p in numpy_values(v, f"{path}.{key}")]
        if isinstance(value, (list, tuple)):
            return [p for i, v in enumerate(value) for p in numpy_values(v, f"{path}[{i}]")]
        return [path] if isinstance(value, (np.generic, np.ndarray)) else []

    res = form_find(ThrustNetwork.from_structure(load_structure("cross-vault", size=200)))
    assert res.summary()["steady_state"]["jumped_at"] is not None
    assert numpy_values(res.summary()) == []


def test_a_tolerance_below_the_rounding_level_is_warned():
    """``tol=1e-20`` ran 1199 iterations into a stall whose message blamed a slow mode; the positions' rounding
    (1e-16 of the diagonal) is as large as such a tol, so it is warned at once, and the run stays honest (not
    converged). A tol the arithmetic can certify gets no warning."""
    net = grid_vault(n=5)
    with pytest.warns(FormfindWarning, match=r"tol 1e-20 is below the float64 rounding of the positions .* give "
                                             r"tol >= 1e-14"):
        res = form_find(net, tol=1e-20, max_iters=30)
    assert not res.converged
    with warnings.catch_warnings():
        warnings.simplefilter("error", FormfindWarning)
        assert form_find(net, tol=1e-12).converged
