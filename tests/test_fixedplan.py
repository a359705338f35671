"""Fixed-plan force densities (formfind.fixedplan): exact horizontal equilibrium, compression, symmetry,
infeasibility and the flat-input rise, alone and through ``form_find(..., fixed_plan=True)``."""
from __future__ import annotations

import numpy as np
import pytest

from formfind.errors import SupportError

from formfind import metrics
from formfind.fixedplan import fixed_plan_weights
from formfind.loads import LoadCase
from formfind.mesh import PolygonMesh
from formfind.thrust import ThrustNetwork, form_find

SPAN, NGRID, RISE, LOAD = 10.0, 11, 2.5, 2.0


def _grid(n=NGRID, span=SPAN):
    g = np.linspace(-span / 2, span / 2, n)
    X, Y = np.meshgrid(g, g, indexing="ij")
    idx = np.arange(n * n).reshape(n, n)
    faces = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], axis=-1).reshape(-1, 4)
    return X.ravel(), Y.ravel(), faces, idx


def _pavilion():
    """11 x 11 quad grid, 10 m square, paraboloid heights rise 2.5 m, zero on the whole boundary."""
    x, y, faces, _ = _grid()
    a = SPAN / 2
    z = RISE * (1 - (x / a) ** 2) * (1 - (y / a) ** 2)
    mesh = PolygonMesh.from_faces(np.column_stack([x, y, z]), faces)
    return mesh, mesh.boundary_vertex_mask


def _network(mesh, supp, loads):
    return ThrustNetwork(mesh, np.flatnonzero(supp), LoadCase(self_weight=False, point_loads=loads))


def _horizontal_rel(mesh, supp, w):
    """CONTRACT residual form of the horizontal equilibrium alone."""
    x = mesh.vertices.copy()
    x[:, 2] = 0.0
    free = ~supp & mesh.referenced
    return metrics.residual_max_rel(x, w, mesh.edges, free, np.zeros_like(x))


def test_pavilion_vault_weights_and_form_find():
    mesh, supp = _pavilion()
    loads = np.full(mesh.n_vertices, LOAD)
    r = fixed_plan_weights(mesh, supp, loads, mesh.vertices[:, 2])
    assert r["status"] == "ok", r["message"]
    w = r["weights"]
    active = metrics.active_edge_mask(mesh.edges, supp)
    assert w.shape == (mesh.n_edges,)
    assert np.all(w >= 0) and np.all(w[~active] == 0) and w[active].max() > 0
    assert _horizontal_rel(mesh, supp, w) <= 1e-10
    assert r["info"]["horizontal_defect_max"] <= 1e-10
    assert r["info"]["solver"] and r["info"]["vertical_defect"] is not None

    res = form_find(_network(mesh, supp, loads), fixed_plan=True)
    assert res.converged, res.message
    assert np.abs(res.vertices[:, :2] - mesh.vertices[:, :2]).max() <= 1e-12
    assert res.residual_max_rel <= 1e-9
    assert np.all(res.weights >= 0)
    # the QP's vertical defect at the target is small, so the heights stay near the input
    assert np.abs(res.vertices[:, 2] - mesh.vertices[:, 2]).max() < 0.05 * RISE


def _mirror_edge_map(mesh, perm):
    """Edge index of the image of every edge under the vertex permutation ``perm``."""
    e = np.sort(perm[mesh.edges], axis=1)
    key = {tuple(k): i for i, k in enumerate(mesh.edges.tolist())}
    return np.array([key[tuple(k)] for k in e.tolist()])


def test_symmetric_input_gives_symmetric_weights():
    mesh, supp = _pavilion()
    loads = np.full(mesh.n_vertices, LOAD)
    w = fixed_plan_weights(mesh, supp, loads, mesh.vertices[:, 2])["weights"]
    _, _, _, idx = _grid()
    scale = w.max()
    for perm in (idx[::-1, :].ravel(), idx[:, ::-1].ravel(), idx.T.ravel()):  # x -> -x, y -> -y, x <-> y
        img = _mirror_edge_map(mesh, perm)
        assert np.abs(w[img] - w).max() <= 1e-8 * scale


def test_straight_free_edge_zero_weights_reported():
    """A barrel vault supported on two sides: the straight free edges force the axial edges to carry nothing."""
    x, y, faces, idx = _grid()
    z = RISE * (1 - (x / (SPAN / 2)) ** 2)
    mesh = PolygonMesh.from_faces(np.column_stack([x, y, z]), faces)
    supp = np.zeros(mesh.n_vertices, dtype=bool)
    supp[idx[0, :]] = supp[idx[-1, :]] = True  # the two springing lines x = +-5
    loads = np.full(mesh.n_vertices, LOAD)
    r = fixed_plan_weights(mesh, supp, loads, z)
    assert r["status"] == "ok", r["message"]
    w = r["weights"]
    assert _horizontal_rel(mesh, supp, w) <= 1e-10 and np.all(w >= 0)
    axial = np.abs(mesh.vertices[mesh.edges[:, 0], 0] - mesh.vertices[mesh.edges[:, 1], 0]) < 1e-12
    active = metrics.active_edge_mask(mesh.edges, supp)
    assert set(r["zero_edges"]) == set(np.flatnonzero(axial & active).tolist())
    res = form_find(_network(mesh, supp, loads), fixed_plan=True)
    assert res.converged, res.message
    assert np.abs(res.vertices[:, :2] - mesh.vertices[:, :2]).max() <= 1e-12
    assert res.residual_max_rel <= 1e-9


def _reflex():
    """Pavilion grid with one side's inner vertices free and its middle vertex pulled outward in plan."""
    mesh, _ = _pavilion()
    _, _, faces, idx = _grid()
    v = mesh.vertices.copy()
    supp = mesh.boundary_vertex_mask.copy()
    side = idx[1:-1, -1]  # y = +5, corners stay supported
    supp[side] = False
    k = int(idx[NGRID // 2, -1])
    v[k, 1] += 0.3  # beyond the line through its two edge neighbours: outside their convex hull
    return PolygonMesh.from_faces(v, faces), supp, k


def test_reflex_free_vertex_is_infeasible():
    mesh, supp, k = _reflex()
    loads = np.full(mesh.n_vertices, LOAD)
    r = fixed_plan_weights(mesh, supp, loads, mesh.vertices[:, 2])
    assert r["status"] == "infeasible"
    assert "no compression-only equilibrium" in r["message"] and "cannot be held" in r["message"]
    # pulling k out unholds it, and then its free-edge neighbours in turn (the chain needs tension)
    assert k in r["info"]["unheld_vertices"] and f"{k}" in r["message"]
    assert "moving plan" in r["message"]
    assert np.all(r["weights"] == 0)
    # form_find has no state to return (w = 0 is no equilibrium: it used to come back as an "infeasible" result
    # with zero forces and residual 1): the request is refused, with the vertices and the way out
    with pytest.raises(SupportError, match=r"no compression-only equilibrium on this fixed plan: .*"
                                           rf"vert.*\b{k}\b.*moving plan"):
        form_find(_network(mesh, supp, loads), fixed_plan=True)


def test_plan_of_hexagons_is_infeasible_for_its_edge_count():
    """A hexagonal plan (every vertex of degree 3) has 1.5 edges per vertex for 2 horizontal equations per free
    vertex: no self-stress, and the message says that rather than blaming convex hulls."""
    from formfind.structures import load_structure
    net = ThrustNetwork.from_structure(load_structure("hex-shell", size=200))
    with pytest.raises(SupportError) as refused:
        form_find(net, fixed_plan=True)
    message = str(refused.value)
    assert "240 active edges for the 300 horizontal equations of its 150 free vertices" in message
    assert "convex hull" not in message and "moving plan" in message
    moving = form_find(net)
    assert moving.converged and moving.residual_max_rel <= 1e-9
    # the cross vault has fewer than 2 edges per free vertex too (264 for 140), but some of its vertices are held:
    # the count is not the reason there
    with pytest.raises(SupportError) as refused:
        form_find(ThrustNetwork.from_structure(load_structure("cross-vault", size=150)), fixed_plan=True)
    message = str(refused.value)
    assert "(100 in all)" in message
    assert "edges per free vertex" not in message and "self-stress of the plan reaches them" in message


def test_cli_refuses_an_infeasible_fixed_plan(tmp_path, capsys):
    """Exit 2, one line naming the vertices and the way out, no output folder (it used to write a folder of
    zero forces, residual 1, exit 1)."""
    from formfind.cli import main
    out = tmp_path / "cross"
    capsys.readouterr()
    assert main(["solve", "cross-vault", "--size", "150", "--fixed-plan", "-o", str(out), "--no-pictures"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no compression-only equilibrium on this fixed plan" in err
    assert err.count("no compression-only equilibrium") == 1, err      # it said so twice ("the fixed plan admits ...")
    assert "moving plan" in err and not out.exists()


def test_reflex_without_the_pull_is_feasible():
    """Control for the test above: the same free edge, straight, is held (its inward edges carry nothing)."""
    mesh, supp, k = _reflex()
    v = mesh.vertices.copy()
    v[k, 1] -= 0.3
    a = SPAN / 2
    v[:, 2] = RISE * (1 - (v[:, 0] / a) ** 2) * (1 - 0.5 * (v[:, 1] / a) ** 2)  # the free edge is an arch
    mesh = mesh.with_vertices(v)
    r = fixed_plan_weights(mesh, supp, np.full(mesh.n_vertices, LOAD), v[:, 2])
    assert r["status"] == "ok", r["message"]
    assert _horizontal_rel(mesh, supp, r["weights"]) <= 1e-10
    assert r["zero_edges"]  # the inward edges at the straight free edge
    res = form_find(_network(mesh, supp, np.full(mesh.n_vertices, LOAD)), fixed_plan=True)
    assert res.converged and res.residual_max_rel <= 1e-9


def test_flat_input_with_rise():
    """A flat, smoothly distorted grid (w = 1 is not an equilibrium) with rise 2 m on a fixed plan."""
    x, y, faces, _ = _grid()
    a = SPAN / 2
    xd = x + 0.4 * np.sin(np.pi * x / a) * np.cos(0.5 * np.pi * y / a)
    yd = y + 0.3 * np.sin(np.pi * y / a) * (1 + 0.5 * x / a)
    mesh = PolygonMesh.from_faces(np.column_stack([xd, yd, np.zeros_like(x)]), faces)
    supp = mesh.boundary_vertex_mask
    loads = np.full(mesh.n_vertices, LOAD)
    r = fixed_plan_weights(mesh, supp, loads, None)
    assert r["status"] == "ok", r["message"]
    active = metrics.active_edge_mask(mesh.edges, supp)
    assert r["weights"][active].sum() == pytest.approx(active.sum(), rel=1e-12)
    assert _horizontal_rel(mesh, supp, r["weights"]) <= 1e-10
    res = form_find(_network(mesh, supp, loads), fixed_plan=True, rise=2.0)
    assert res.converged, res.message
    assert np.abs(res.vertices[:, :2] - mesh.vertices[:, :2]).max() <= 1e-12
    z = res.vertices[:, 2]
    assert abs((z[~supp].max() - z[supp].min()) - 2.0) <= 1e-9
    assert res.residual_max_rel <= 1e-9


@pytest.mark.parametrize("failing, expected", [((), "ipopt"), (("ipopt",), "osqp"), (("ipopt", "osqp"), "highs")])
def test_casadi_fallback_agrees(monkeypatch, failing, expected):
    """Forcing the active-set start to fail, IPOPT (casadi's nlpsol conic) + polish reaches the same certified
    optimum; with IPOPT failing too, OSQP; with both failing, HiGHS."""
    import formfind.fixedplan as fp
    mesh, supp = _pavilion()
    loads = np.full(mesh.n_vertices, LOAD)
    ref = fixed_plan_weights(mesh, supp, loads, mesh.vertices[:, 2])["weights"]
    polish, qp_casadi = fp._polish, fp._qp_casadi

    def failing_first(H, g, A, b, w0, max_rounds=50, gmres=True):
        if max_rounds == 15:
            return np.zeros_like(w0), max_rounds, False
        return polish(H, g, A, b, w0, max_rounds, gmres)

    def failing_solvers(name, H, g, A, b, w_start):
        if name in failing:
            return np.zeros_like(w_start), 0, False
        return qp_casadi(name, H, g, A, b, w_start)

    monkeypatch.setattr(fp, "_polish", failing_first)
    monkeypatch.setattr(fp, "_qp_casadi", failing_solvers)
    r = fixed_plan_weights(mesh, supp, loads, mesh.vertices[:, 2])
    assert r["status"] == "ok" and r["info"]["solver"].startswith(expected)
    assert np.abs(r["weights"] - ref).max() <= 1e-9 * ref.max()


def test_nearly_dependent_plan_from_the_corpus():
    """``hex.sss`` (a quad vault of the self-supporting-surfaces corpus) with its plan kept: the plan's 1004
    horizontal equations have singular values down to 1.9e-6, the active set cycled from the LP's support, the
    KKT solves' stationary refinement left a horizontal defect of 1e-6, OSQP stopped short and HiGHS failed, so
    the fixed plan ended in a breakdown after 6.4 s. IPOPT now finds the support and GMRES on the KKT system
    makes it exact: compression only, exact equilibrium, every equality row at round-off."""
    import os
    import warnings
    from pathlib import Path
    from formfind.io import read_sss
    from formfind.loads import LoadCase
    from formfind.thrust import ThrustNetwork, form_find
    base = Path(os.environ.get("FORMFIND_SHARED") or Path(__file__).resolve().parents[1].parent / "shared")
    path = base / "corpus" / "selfsupporting-sss" / "hex.sss"
    if not path.is_file():
        pytest.skip("../shared/corpus is absent")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")      # its two unreferenced vertices (kept inert; tested in test_thrust)
        s = read_sss(path)
    net = ThrustNetwork(s.mesh, np.flatnonzero(s.pinned), LoadCase(given=s.loads))
    qp = fixed_plan_weights(s.mesh, net.support_mask, net.vertex_loads(), s.mesh.vertices[:, 2])
    assert qp["status"] == "ok" and qp["info"]["kkt_certified"]
    assert qp["info"]["horizontal_defect_max"] <= 1e-12
    r = form_find(net, fixed_plan=True)
    assert r.converged and r.residual_max_rel <= 1e-12 and r.weights.min() >= 0
    np.testing.assert_array_equal(r.vertices[:, :2], s.mesh.vertices[:, :2])      # the plan kept exactly


HIGHS_CYCLE_SCRIPT = r"""
import sys
import numpy as np
import formfind.fixedplan as fp
from formfind.mesh import PolygonMesh
# a 6 x 6 flat grid perturbed by 1e-8, two faces merged into a hexagon: vertices of degree 3 on nearly straight
# chains, an ill-conditioned QP on which HiGHS's QP solver cycled forever printing "dimension mismatch"
k, h = 6, 0.4
rng = np.random.default_rng(11)
g = np.arange(k) * h
X, Y = np.meshgrid(g, g, indexing="ij")
V = np.column_stack([X.ravel(), Y.ravel(), np.zeros(k * k)])
V[:, :2] += 1e-8 * rng.standard_normal((k * k, 2))
at = lambda i, j: i * k + j
faces = [[at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)] for i in range(k - 1) for j in range(k - 1)]
faces = [f for f in faces if f not in ([at(1, 2), at(2, 2), at(2, 3), at(1, 3)], [at(2, 2), at(3, 2), at(3, 3), at(2, 3)])]
faces.append([at(1, 2), at(2, 2), at(3, 2), at(3, 3), at(2, 3), at(1, 3)])
mesh = PolygonMesh.from_faces(V, faces)
captured = []
solve_qp = fp._solve_qp
fp._solve_qp = lambda *a: captured.append(a) or solve_qp(*a)
fp.fixed_plan_weights(mesh, mesh.boundary_vertex_mask, np.where(mesh.boundary_vertex_mask, 0.0, 1.0), None)
w, iterations, ok = fp._qp_casadi("highs", *captured[0])
sys.stderr.write(f"RETURNED iterations={iterations} ok={ok}\n")
"""


def test_highs_qp_fallback_is_bounded_and_silent():
    """The QP fallbacks run under an iteration and a time limit with the solvers' own prints kept off stdout: in a
    subprocess, so that a regression fails here instead of hanging the suite."""
    import subprocess
    import sys
    pytest.importorskip("casadi")
    p = subprocess.run([sys.executable, "-c", HIGHS_CYCLE_SCRIPT], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "RETURNED" in p.stderr and p.stdout == "", p.stdout[:200]


def test_a_re_solve_under_other_loads_starts_from_the_earlier_solution():
    """update_loads re-solves the fixed-plan QP under the loads of each new geometry (8-23 times). Each started
    cold: the feasibility LP again (it does not depend on the loads) and the active set from the LP's support,
    which cycles on the noisy pavilion vault and leaves every re-solve to IPOPT (12 re-solves, 3.7 s). Started
    from the earlier result, the LP is reused and the active set starts at the earlier optimum: the same
    optimum (strictly convex QP), the whole update_loads run 0.6 s, bit-identical."""
    from formfind.structures import load_structure
    st = load_structure("pavilion-vault-noisy", size=300)
    net = ThrustNetwork.from_structure(st)
    mesh, supp, z = net.mesh, net.support_mask, net.mesh.vertices[:, 2]
    loads = net.vertex_loads()
    first = fixed_plan_weights(mesh, supp, loads, z)
    assert first["status"] == "ok"
    other = loads * (1.0 + 0.02 * np.sin(np.arange(mesh.n_vertices)))       # the loads of another geometry
    cold = fixed_plan_weights(mesh, supp, other, z)
    warm = fixed_plan_weights(mesh, supp, other, z, start=first)
    assert cold["status"] == warm["status"] == "ok"
    assert warm["info"].get("lp_reused") and not cold["info"].get("lp_reused")
    np.testing.assert_allclose(warm["weights"], cold["weights"], rtol=1e-10, atol=1e-12 * cold["weights"].max())
    assert warm["info"]["horizontal_defect_max"] <= 1e-12 and warm["info"]["kkt_certified"]
    assert "ipopt" in cold["info"]["solver"] and warm["info"]["solver"].startswith("active-set"), \
        (cold["info"]["solver"], warm["info"]["solver"])
    # a start from another network is not used
    small = ThrustNetwork.from_structure(load_structure("pavilion-vault", size=64))
    again = fixed_plan_weights(mesh, supp, other, z, start=fixed_plan_weights(
        small.mesh, small.support_mask, small.vertex_loads(), small.mesh.vertices[:, 2]))
    assert not again["info"].get("lp_reused")
    np.testing.assert_allclose(again["weights"], cold["weights"], rtol=1e-10, atol=1e-12 * cold["weights"].max())
    # the report (result.json's extra.qp) carries no arrays
    assert "_start" not in warm["info"]
