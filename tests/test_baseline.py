"""Tests of the IPOPT baseline (formfind/baseline.py): convergence, bounds, warm start, honest failure, errors."""
from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("casadi")

from formfind.baseline import (BaselineOutcome, balance_horizontal, equilibrium_positions, ipopt_form_find,
                               least_squares_force_densities)
from formfind.errors import LoadError, OptionError, SupportError
from formfind.mesh import PolygonMesh
from formfind.metrics import active_edge_mask, residual_max_rel

AREA_LOAD = 2.0  # kN/m², applied on each vertex's tributary (3D) area


def quad_grid(nx, ny, span_x=6.0, span_y=8.0, rise=1.5, shape="paraboloid"):
    """An ``nx x ny`` quad grid over a rectangle lifted to a vault; boundary supported; tributary-area loads.

    Returns mesh, input positions (n, 3), fixed (n,) bool, loads (n,) kN.
    """
    gx, gy = np.linspace(0.0, span_x, nx), np.linspace(0.0, span_y, ny)
    X, Y = np.meshgrid(gx, gy, indexing="ij")
    x, y = X.ravel(), Y.ravel()
    u, v = 2 * x / span_x - 1, 2 * y / span_y - 1
    if shape == "paraboloid":
        z = rise * (1.0 - 0.5 * (u ** 2 + v ** 2))
    else:  # a sine dome: not funicular for these loads, so the network must move
        z = rise * np.cos(0.5 * np.pi * u) * np.cos(0.5 * np.pi * v)
    V = np.column_stack([x, y, z])
    faces = [[ny * a + b, ny * (a + 1) + b, ny * (a + 1) + b + 1, ny * a + b + 1]
             for a in range(nx - 1) for b in range(ny - 1)]
    mesh = PolygonMesh.from_faces(V, faces)
    fixed = mesh.boundary_vertex_mask.copy()
    area = np.linalg.norm(mesh.face_vector_areas(V), axis=1)
    loads = AREA_LOAD * np.bincount(mesh.face_indices, weights=np.repeat(area / 4, 4), minlength=len(V))
    return mesh, V, fixed, loads


def thrust_target(loads):
    t = np.zeros((len(loads), 3))
    t[:, 2] = -np.asarray(loads)
    return t


def check_state(mesh, out: BaselineOutcome, V, fixed, loads):
    """The identities every returned state must satisfy (CONTRACT.md)."""
    free = ~fixed
    active = active_edge_mask(mesh.edges, fixed)
    res = residual_max_rel(out.vertices, out.weights, mesh.edges, free, thrust_target(loads))
    assert res <= 1e-9
    assert out.residual_max_rel == pytest.approx(res, abs=1e-15)
    assert out.weights[active].min() >= -1e-12
    assert np.all(out.weights[~active] == 0.0)
    np.testing.assert_array_equal(out.vertices[fixed], V[fixed])


def input_plan_reference(mesh, V, fixed, loads):
    """The plain input-plan solution: least-squares w, horizontally balanced on the input plan, heights solved."""
    w = least_squares_force_densities(mesh, V, fixed, loads)
    w = balance_horizontal(mesh, w, V, fixed)
    x = equilibrium_positions(mesh, w, V, fixed, loads, coords=(2,))
    res = residual_max_rel(x, w, mesh.edges, ~fixed, thrust_target(loads))
    objective = float(np.sum((x[~fixed, 2] - V[~fixed, 2]) ** 2))
    return x, w, res, objective


@pytest.mark.parametrize("shape", ["paraboloid", "sine"])
@pytest.mark.parametrize("mode", ["all", "heights"])
def test_both_modes_converge_and_beat_the_input_plan_solution(mode, shape):
    mesh, V, fixed, loads = quad_grid(7, 8, shape=shape)
    out = ipopt_form_find(mesh, V, fixed, loads, mode=mode)
    assert out.converged, out.message
    assert out.status == "Solve_Succeeded"
    check_state(mesh, out, V, fixed, loads)
    if mode == "heights":
        np.testing.assert_array_equal(out.vertices[:, :2], V[:, :2])
    # the reference is a feasible point of both problems: the optimum cannot be worse
    x_ref, w_ref, res_ref, obj_ref = input_plan_reference(mesh, V, fixed, loads)
    active = active_edge_mask(mesh.edges, fixed)
    assert res_ref <= 1e-9 and w_ref[active].min() >= 0.0
    assert out.objective <= obj_ref * (1 + 1e-9) + 1e-15
    expected = np.sum((out.vertices - V)[~fixed] ** 2) if mode == "all" else np.sum((out.vertices - V)[~fixed, 2] ** 2)
    assert out.objective == pytest.approx(expected, rel=1e-12, abs=1e-15)
    if shape == "sine":  # a non-funicular input really moves, and strictly improves on the reference
        assert out.objective > 1e-6
        assert out.objective < obj_ref


def test_all_mode_is_a_relaxation_of_heights_mode():
    mesh, V, fixed, loads = quad_grid(7, 7, shape="sine")
    heights = ipopt_form_find(mesh, V, fixed, loads, mode="heights")
    full = ipopt_form_find(mesh, V, fixed, loads, mode="all")
    assert heights.converged and full.converged
    assert full.objective <= heights.objective * (1 + 1e-8)


def test_funicular_input_is_reproduced():
    """An input that already is a compression equilibrium (w = 1) is its own closest thrust network."""
    mesh, V, fixed, loads = quad_grid(6, 6)
    X = equilibrium_positions(mesh, np.ones(mesh.n_edges), V, fixed, loads, coords=(2,))
    for mode in ("all", "heights"):
        out = ipopt_form_find(mesh, X, fixed, loads, mode=mode)
        assert out.converged, out.message
        check_state(mesh, out, X, fixed, loads)
        diag = np.linalg.norm(np.ptp(X, axis=0))
        assert np.abs(out.vertices - X).max() <= 1e-6 * diag


def test_warm_start_from_an_exact_equilibrium_takes_few_iterations():
    mesh, V, fixed, loads = quad_grid(6, 7)
    w = np.ones(mesh.n_edges)
    X = equilibrium_positions(mesh, w, V, fixed, loads, coords=(2,))
    out = ipopt_form_find(mesh, X, fixed, loads, x0=X, w0=w)
    assert out.converged, out.message
    assert out.iterations <= 3
    assert out.ipopt_stats["warm_start"] is True
    assert out.objective <= 1e-12
    check_state(mesh, out, X, fixed, loads)


@pytest.mark.parametrize("mode", ["all", "heights"])
def test_warm_start_from_the_solution_takes_fewer_iterations(mode):
    mesh, V, fixed, loads = quad_grid(7, 7, shape="sine")
    cold = ipopt_form_find(mesh, V, fixed, loads, mode=mode)
    warm = ipopt_form_find(mesh, V, fixed, loads, mode=mode, x0=cold.vertices, w0=cold.weights)
    assert cold.converged and warm.converged, warm.message
    assert warm.iterations <= 5
    assert warm.iterations < cold.iterations
    assert warm.objective == pytest.approx(cold.objective, rel=1e-6)


@pytest.mark.parametrize("mode", ["all", "heights"])
def test_bounds_are_respected(mode):
    mesh, V, fixed, loads = quad_grid(7, 7, shape="sine")
    free_run = ipopt_form_find(mesh, V, fixed, loads, mode=mode)
    w_max = 0.8 * float(free_run.weights.max())
    z_max = 0.95 * float(free_run.vertices[:, 2].max())
    z_min = 0.3
    out = ipopt_form_find(mesh, V, fixed, loads, mode=mode, w_max=w_max, z_max=z_max, z_min=z_min)
    assert out.converged, out.message
    check_state(mesh, out, V, fixed, loads)
    assert out.weights.max() <= w_max + 1e-9
    assert out.vertices[~fixed, 2].max() <= z_max + 1e-9
    assert out.vertices[~fixed, 2].min() >= z_min - 1e-9
    assert out.weights.max() >= w_max * (1 - 1e-6) or out.vertices[~fixed, 2].max() >= z_max - 1e-6  # active
    assert out.objective >= free_run.objective * (1 - 1e-9)


def test_per_vertex_height_bounds():
    mesh, V, fixed, loads = quad_grid(6, 6, shape="sine")
    z_max = np.full(mesh.n_vertices, np.inf)
    centre = int(np.argmax(np.where(fixed, -np.inf, V[:, 2])))
    z_max[centre] = V[centre, 2] - 0.2
    out = ipopt_form_find(mesh, V, fixed, loads, mode="heights", z_max=z_max)
    assert out.converged, out.message
    assert out.vertices[centre, 2] <= z_max[centre] + 1e-9


def test_time_limit_too_short_is_an_honest_failure():
    mesh, V, fixed, loads = quad_grid(30, 30, shape="sine")
    out = ipopt_form_find(mesh, V, fixed, loads, time_limit=1e-3)
    assert not out.converged
    assert out.status in ("Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded")
    assert "time limit" in out.message
    assert np.isfinite(out.vertices).all() and np.isfinite(out.weights).all()
    np.testing.assert_array_equal(out.vertices[fixed], V[fixed])


def test_iteration_limit_gives_a_polished_consistent_state():
    """Stopped early, the returned (x, w) still solve the linear system together (CONTRACT.md)."""
    mesh, V, fixed, loads = quad_grid(8, 8, shape="sine")
    for mode in ("all", "heights"):
        out = ipopt_form_find(mesh, V, fixed, loads, mode=mode, max_iter=1)
        assert not out.converged
        assert out.status == "Maximum_Iterations_Exceeded"
        assert "not converged" in out.message
        assert out.polished and "polished" in out.message
        check_state(mesh, out, V, fixed, loads)


def test_a_polish_that_throws_the_geometry_out_is_rejected(monkeypatch):
    """Cold IPOPT on the 100-vertex cross vault ends infeasible with force densities whose exact positions lie
    5.9e14 diagonals (8.4e15 m) out, and that geometry was saved as the polished state. A polish that moves a
    vertex more than POLISH_MAX_MOVE diagonals is rejected now (said in the message): the state is IPOPT's last
    iterate. Here the linear solve is made to throw the positions 1e6 diagonals out."""
    import formfind.baseline as B
    mesh, V, fixed, loads = quad_grid(8, 8, shape="sine")
    real = B.equilibrium_positions
    diagonal = float(np.linalg.norm(np.ptp(V, axis=0)))

    def thrown_out(*args, **kwargs):
        x = real(*args, **kwargs)
        return np.where(fixed[:, None], x, x + 1e6 * diagonal)
    monkeypatch.setattr(B, "equilibrium_positions", thrown_out)
    out = ipopt_form_find(mesh, V, fixed, loads, mode="all", max_iter=1)
    assert not out.converged and not out.polished
    assert "polish rejected: the exact solve for positions with IPOPT's force densities moves vertices 1e+06" \
        in out.message and "state is IPOPT's last iterate" in out.message
    assert np.abs(out.vertices - V).max() < 10 * diagonal       # IPOPT's iterate, near the input
    monkeypatch.setattr(B, "equilibrium_positions", real)
    assert ipopt_form_find(mesh, V, fixed, loads, mode="all", max_iter=1).polished


def test_equilibrium_start_converges_to_the_same_optimum():
    mesh, V, fixed, loads = quad_grid(7, 7, shape="sine")
    a = ipopt_form_find(mesh, V, fixed, loads, mode="heights")
    b = ipopt_form_find(mesh, V, fixed, loads, mode="heights", start="equilibrium")
    assert a.converged and b.converged, b.message
    assert b.objective == pytest.approx(a.objective, rel=1e-6)


def test_translation_invariance():
    mesh, V, fixed, loads = quad_grid(6, 7, shape="sine")
    shift = np.array([120.0, -35.0, 4.0])
    a = ipopt_form_find(mesh, V, fixed, loads)
    b = ipopt_form_find(mesh.with_vertices(V + shift), V + shift, fixed, loads)
    assert a.converged and b.converged
    diag = np.linalg.norm(np.ptp(V, axis=0))
    assert np.abs(b.vertices - shift - a.vertices).max() <= 1e-7 * diag
    assert b.objective == pytest.approx(a.objective, rel=1e-6)


def test_stats_are_sparse_and_json_serialisable():
    mesh, V, fixed, loads = quad_grid(10, 10)
    out = ipopt_form_find(mesh, V, fixed, loads)
    s = out.ipopt_stats
    json.dumps(s)
    nf, ma = int((~fixed).sum()), int(active_edge_mask(mesh.edges, fixed).sum())
    assert s["n_variables"] == 3 * nf + ma and s["n_constraints"] == 3 * nf
    assert 0 < s["nnz_jac_g"] < 0.05 * s["dense_jac_g"]
    assert 0 < s["nnz_hess_lag"] < 0.05 * s["dense_hess_lag_triu"]
    assert out.iterations == s["iter_count"] and out.solver_time_s > 0 and out.time_s >= out.solver_time_s
    assert len(s["history"]["inf_pr"]) == out.iterations + 1


def test_helpers_give_exact_equilibria():
    mesh, V, fixed, loads = quad_grid(6, 6, shape="sine")
    w = least_squares_force_densities(mesh, V, fixed, loads)
    active = active_edge_mask(mesh.edges, fixed)
    assert w[active].min() >= 0 and np.all(w[~active] == 0)
    x = equilibrium_positions(mesh, w, V, fixed, loads)
    assert residual_max_rel(x, w, mesh.edges, ~fixed, thrust_target(loads)) <= 1e-12
    wb = balance_horizontal(mesh, w, V, fixed)
    xb = equilibrium_positions(mesh, wb, V, fixed, loads, coords=(2,))
    np.testing.assert_array_equal(xb[:, :2], V[:, :2])
    assert residual_max_rel(xb, wb, mesh.edges, ~fixed, thrust_target(loads)) <= 1e-12


def test_bad_input_raises_typed_errors():
    mesh, V, fixed, loads = quad_grid(5, 5)
    with pytest.raises(OptionError, match="unknown mode"):
        ipopt_form_find(mesh, V, fixed, loads, mode="plan")
    with pytest.raises(OptionError, match="unknown start"):
        ipopt_form_find(mesh, V, fixed, loads, start="random")
    with pytest.raises(OptionError, match="coordinate_weights"):
        ipopt_form_find(mesh, V, fixed, loads, coordinate_weights=(1, -1, 1))
    with pytest.raises(OptionError, match="z_min > z_max"):
        ipopt_form_find(mesh, V, fixed, loads, z_min=2.0, z_max=1.0)
    with pytest.raises(OptionError, match="w0"):
        ipopt_form_find(mesh, V, fixed, loads, w0=np.ones(3))
    with pytest.raises(OptionError, match="IPOPT rejected"):
        ipopt_form_find(mesh, V, fixed, loads, ipopt_options={"no_such_option": 1})
    bad = loads.copy()
    bad[12] = -1.0
    with pytest.raises(LoadError, match="vertex 12"):
        ipopt_form_find(mesh, V, fixed, bad)
    with pytest.raises(LoadError, match="zero"):
        ipopt_form_find(mesh, V, fixed, np.where(fixed, loads, 0.0))
    with pytest.raises(SupportError, match="every referenced vertex is fixed"):
        ipopt_form_find(mesh, V, np.ones(mesh.n_vertices, dtype=bool), loads)
    with pytest.raises(SupportError, match="bool"):
        ipopt_form_find(mesh, V, fixed.astype(int), loads)


# ------------------------------------------------- form_find(method="ipopt"), `formfind solve --method ipopt`
def small_vault_network():
    from formfind.structures import load_structure
    from formfind.thrust import ThrustNetwork
    return ThrustNetwork.from_structure(load_structure("pavilion-vault", size=64))


def test_form_find_ipopt_is_the_baseline_program():
    """The main API's ``method="ipopt"`` is :func:`ipopt_form_find` on the network's mesh, supports and loads (the
    same state, deterministic), wrapped into a ThrustResult with the contract's metrics; ``fixed_plan`` keeps the
    plan (heights only)."""
    from formfind.thrust import form_find
    net = small_vault_network()
    r = form_find(net, method="ipopt")
    direct = ipopt_form_find(net.mesh, net.mesh.vertices, r.fixed, net.vertex_loads(), mode="all", tol=1e-9)
    assert r.converged and r.status == "converged" and r.method == "ipopt" and r.kind == "thrust"
    assert r.residual_max_rel <= 1e-9 and r.extra["ipopt_status"] == "Solve_Succeeded"
    np.testing.assert_array_equal(r.vertices, direct.vertices)
    np.testing.assert_array_equal(r.weights, direct.weights)
    assert r.iterations == direct.iterations and r.deviation["deviation_max"] > 0
    heights = form_find(net, method="ipopt", fixed_plan=True)
    assert heights.converged and heights.residual_max_rel <= 1e-9
    np.testing.assert_array_equal(heights.vertices[:, :2], net.mesh.vertices[:, :2])
    assert np.abs(heights.vertices[:, 2] - net.mesh.vertices[:, 2]).max() > 0


def test_form_find_ipopt_honours_max_iters(tmp_path):
    """``max_iters`` caps IPOPT's iterations (it used to be ignored: IPOPT ran to its own 3000); the capped run is
    not converged, says why, and still returns an exact state; the CLI saves it and exits 1."""
    from formfind.cli import main
    from formfind.thrust import form_find
    net = small_vault_network()
    r = form_find(net, method="ipopt", max_iters=2)
    assert not r.converged and r.status == "max_iters" and r.iterations <= 2
    assert r.extra["ipopt_status"] == "Maximum_Iterations_Exceeded"
    assert "max_iter" in r.message and r.residual_max_rel <= 1e-9
    out = tmp_path / "capped"
    assert main(["solve", "pavilion-vault", "--size", "64", "--method", "ipopt", "--max-iters", "2", "-o", str(out),
                 "--no-pictures", "--quiet"]) == 1
    saved = json.loads((out / "result.json").read_text())
    assert saved["method"] == "ipopt" and not saved["converged"] and saved["iterations"] <= 2
    # its status is one of the contract's, so the folder passes formfind's own result schema (it failed with
    # IPOPT's "Maximum_Iterations_Exceeded")
    assert saved["status"] == "max_iters" and main(["schema", str(out)]) == 0
    ok = tmp_path / "ok"
    assert main(["solve", "pavilion-vault", "--size", "64", "--method", "ipopt", "-o", str(ok), "--no-pictures",
                 "--quiet"]) == 0
    assert json.loads((ok / "result.json").read_text())["residual_max_rel"] <= 1e-9


def test_heights_mode_with_too_few_edges_is_refused_up_front():
    """A plan of hexagons has fewer unknowns than equations with the plan fixed: IPOPT used to stop with
    Not_Enough_Degrees_Of_Freedom, an uninitialised iteration count (-288429024) and the start state (residual
    0.07) saved as the result; now the call is refused with the counts and the fix, and mode "all" solves it."""
    from formfind.structures import load_structure
    from formfind.thrust import ThrustNetwork, form_find
    net = ThrustNetwork.from_structure(load_structure("hex-shell", size=200))
    held = net.support_mask
    with pytest.raises(OptionError, match=r"mode 'heights' \(the plan fixed\) has 390 unknowns \(150 heights and "
                                          r"240 force densities\) for the 450 equilibrium equations .* free the "
                                          r"plan \(mode 'all', no --fixed-plan\)"):
        ipopt_form_find(net.mesh, net.mesh.vertices, held, net.vertex_loads(), mode="heights")
    with pytest.raises(OptionError, match=r"has 390 unknowns"):
        form_find(net, method="ipopt", fixed_plan=True)
    r = form_find(net, method="ipopt")
    assert r.converged and r.residual_max_rel <= 1e-9 and r.iterations > 0


def test_heights_mode_solves_an_arch_in_its_vertical_plane():
    """A chain in the x-z plane under equal loads at vertices evenly spaced in plan: its y rows are 0 = 0 for any
    force densities. IPOPT counted them against the unknowns and refused the heights mode (444 equations for 297
    unknowns at 150 vertices); they are left out, and the result is the closed form: on the parabola through the
    ends and the crown every link carries the horizontal thrust H = q span^2 / (8 rise), q = P / dx."""
    from formfind.loads import LoadCase
    from formfind.structures import arch
    from formfind.thrust import ThrustNetwork, form_find
    span, rise, n, P = 10.0, 3.0, 21, 2.0
    V, _, lines = arch(n, span=span, rise=rise)
    mesh = PolygonMesh.from_faces(V, [], lines)
    fixed = np.zeros(n, dtype=bool)
    fixed[[0, n - 1]] = True
    loads = np.where(fixed, 0.0, P)
    out = ipopt_form_find(mesh, V, fixed, loads, mode="heights")
    assert out.converged, out.message
    assert out.ipopt_stats["n_constraints"] == 2 * (n - 2)          # x and z rows only
    check_state(mesh, out, V, fixed, loads)
    np.testing.assert_allclose(out.vertices, V, atol=1e-9 * span)   # the input is the funicular
    H = P / (span / (n - 1)) * span ** 2 / (8 * rise)
    dx = np.abs(np.diff(V[:, 0]))
    np.testing.assert_allclose(out.weights * dx, H, rtol=1e-8)      # w_e |dx_e| = H on every link
    net = ThrustNetwork(mesh, np.flatnonzero(fixed), LoadCase(self_weight=False, point_loads=loads))
    r = form_find(net, method="ipopt", fixed_plan=True)
    assert r.converged and r.residual_max_rel <= 1e-9
    np.testing.assert_allclose(r.weights * dx, H, rtol=1e-8)


def test_ipopt_statuses_map_to_the_contract():
    """Every IPOPT return status becomes one of the result schema's statuses (the raw one is kept)."""
    import dataclasses

    from formfind.baseline import contract_status
    from formfind.schema import _STATUS
    mesh, V, fixed, loads = quad_grid(5, 5)
    out = ipopt_form_find(mesh, V, fixed, loads)
    assert out.converged and contract_status(out) == "converged"
    expected = {"Maximum_Iterations_Exceeded": "max_iters", "Maximum_WallTime_Exceeded": "time_limit",
                "Maximum_CpuTime_Exceeded": "time_limit", "Infeasible_Problem_Detected": "infeasible",
                "Diverging_Iterates": "diverged", "User_Requested_Stop": "stopped",
                "Invalid_Number_Detected": "breakdown", "Error_In_Step_Computation": "breakdown",
                "Solve_Succeeded": "breakdown",        # success claimed, but the state did not check
                "Search_Direction_Becomes_Too_Small": "stalled", "Restoration_Failed": "stalled",
                "Solved_To_Acceptable_Level": "stalled", "Some_Future_Status": "stalled"}
    for ipopt_status, status in expected.items():
        failed = dataclasses.replace(out, converged=False, status=ipopt_status)
        assert contract_status(failed) == status and status in _STATUS, ipopt_status
