"""Perfect Laplacians (Herholz et al., Algorithm 1 and Sections 3-5): properties checked with tolerances.

Meshes come from :mod:`formfind.testing` (seeded). The factorisation backend is ``splu`` throughout (fastest for
meshes of ~50 vertices; the result does not depend on it) except in one test that runs the default backend.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from formfind import testing as T
from formfind.errors import OptionError, SupportError
from formfind.laplacian import LaplacianSystem
from formfind.mesh import PolygonMesh
from formfind import metrics
from formfind.perfect import (area_gradient, existence_lp, flipped_faces, mean_curvature_normal,
                              perfect_laplacian)

BE = dict(backend="splu")
# seeds of flipped_delaunay("disc", 50, 0.2, seed) whose LP verdict is strict / none (checked in the tests)
FLIP_STRICT = ("disc", 50, 0.2, 0)
FLIP_NONE = ("disc", 50, 0.2, 5)


def _dev(res):
    return res.deviation["deviation_max"]


def _planar_meshes():
    return {
        "delaunay_square": T.delaunay_square(50, 1),
        "delaunay_disc": T.delaunay_disc(50, 2),
        "flipped": T.flipped_delaunay(*FLIP_NONE),
        "polygon_convex": T.polygon_mesh("square", 50, True, 0.25, 3),
        "polygon_nonconvex": T.polygon_mesh("square", 50, False, 0.25, 4),
        "schoenhardt": T.schoenhardt_shadow(),
        "grid": T.planar_grid(5),
    }


PLANAR = _planar_meshes()


# ---------------------------------------------------------------------------------------------- generators
def test_generators_are_valid_and_seeded():
    for kind in ("square", "disc"):
        m = T.delaunay(kind, 50, 7)
        assert 40 <= m.n_vertices <= 60
        assert np.all(m.face_degrees == 3)
        assert np.all(m.face_plan_areas() > 0), "faces must be counter-clockwise"
        assert np.allclose(m.vertices, T.delaunay(kind, 50, 7).vertices)
        f, nflip = T.flip_edges(m, 0.2, 7, return_count=True)
        n_int = int((~m.boundary_edge_mask).sum())
        assert abs(nflip - 0.2 * n_int) <= 1
        assert np.all(f.face_plan_areas() > 0)
        assert np.array_equal(np.sort(f.boundary_loops[0]), np.sort(m.boundary_loops[0]))
    conv = PLANAR["polygon_convex"]
    assert conv.face_degrees.max() > 3 and len(T.nonconvex_faces(conv)) == 0
    assert len(T.nonconvex_faces(PLANAR["polygon_nonconvex"])) > 0
    assert np.all(PLANAR["polygon_nonconvex"].face_plan_areas() > 0)


# ---------------------------------------------------------------------------------------------- every iterate
@pytest.mark.parametrize("name", ["delaunay_square", "flipped", "polygon_nonconvex", "schoenhardt"])
@pytest.mark.parametrize("accel", ["none", "anderson"])
def test_weights_positive_and_exact_equilibrium_at_every_iterate(name, accel):
    mesh = PLANAR[name]
    seen = []

    def cb(info):
        seen.append((info["w"].copy(), info["residual"]))

    res = perfect_laplacian(mesh, accel=accel, max_iters=300, callback=cb, check_existence=False, **BE)
    assert len(seen) == res.iterations > 0
    for w, r in seen:
        assert np.all(np.isfinite(w)) and np.all(w > 0)
        assert r <= 1e-12
    assert res.residual_max_rel <= 1e-12


@pytest.mark.parametrize("name", sorted(PLANAR))
def test_planar_iterates_never_flip_and_faces_come_out_convex(name):
    mesh = PLANAR[name]
    res = perfect_laplacian(mesh, accel="none", max_iters=200, record_iterates=True, check_existence=False, **BE)
    assert len(res.iterates) == res.iterations + 1
    for k, x in enumerate(res.iterates):
        assert flipped_faces(mesh, x)["flipped"] == [], f"iterate {k} flipped a face"
        # Tutte/Floater: with positive weights and a convex boundary every face is convex
        assert len(T.nonconvex_faces(mesh, x, tol=1e-6)) == 0, f"iterate {k} has a non-convex face"
    assert res.extra["flipped_faces"] == []


# ---------------------------------------------------------------------------------------------- convergence
@pytest.mark.parametrize("kind", ["square", "disc"])
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("accel", ["none", "anderson"])
def test_random_delaunay_converges_back_to_the_input(kind, seed, accel):
    mesh = T.delaunay(kind, 50, seed)
    r6 = perfect_laplacian(mesh, accel=accel, check_existence=False, **BE)
    assert r6.converged and r6.status == "converged"
    assert _dev(r6) < 1e-3
    r10 = perfect_laplacian(mesh, accel=accel, tol=1e-10, check_existence=False, **BE)
    assert r10.converged
    assert _dev(r10) < 1e-8
    assert len(r10.vanishing_edges) == 0


def test_default_backend_agrees():
    mesh = T.delaunay_square(50, 0)
    a = perfect_laplacian(mesh, tol=1e-10)
    b = perfect_laplacian(mesh, tol=1e-10, **BE)
    assert a.existence["verdict"] == "strict"
    assert np.abs(a.vertices - b.vertices).max() < 1e-8 * mesh.bbox_diagonal


def test_flipped_strict_displacement_vanishes_with_tol():
    mesh = T.flipped_delaunay(*FLIP_STRICT)
    assert existence_lp(mesh, mesh.boundary_vertex_mask)["verdict"] == "strict"
    devs = []
    for tol in (1e-6, 1e-10):
        r = perfect_laplacian(mesh, tol=tol, check_existence=False, **BE)
        assert r.converged
        devs.append(_dev(r))
    assert devs[0] < 1e-3
    assert devs[-1] < 1e-8
    assert devs[-1] <= devs[0]
    r = perfect_laplacian(mesh, accel="none", check_existence=False, **BE)
    assert r.converged and _dev(r) < 1e-3


def _check_none_run(r):
    assert r.status != "breakdown"
    w = r.weights[r.active]
    assert np.all(np.isfinite(r.vertices)) and np.all(np.isfinite(w)) and np.all(w > 0)
    assert _dev(r) > 1e-3, "a mesh without a perfect Laplacian must move"
    assert len(r.vanishing_edges) > 0 or w.min() < 1e-4 * w.max()   # some weights go to ~0
    assert r.residual_max_rel <= 1e-12


def test_flipped_without_perfect_laplacian_moves_and_coarsens():
    mesh = T.flipped_delaunay(*FLIP_NONE)
    assert existence_lp(mesh, mesh.boundary_vertex_mask)["verdict"] == "none"
    r = perfect_laplacian(mesh, max_iters=600, check_existence=False, **BE)
    _check_none_run(r)


@pytest.mark.xfail(strict=True, reason="known: on non-regular meshes whose weights vanish in a slow cascade the "
                   "estimated-distance stopping rule is not met within 1000 (nor 5000) iterations (sublinear convergence, "
                   "status max_iters); reported to the solver owner")
def test_flipped_without_perfect_laplacian_converges():
    mesh = T.flipped_delaunay(*FLIP_NONE)
    r = perfect_laplacian(mesh, max_iters=1000, check_existence=False, **BE)
    assert r.status == "converged"


@pytest.mark.parametrize("accel", ["none", "anderson"])
def test_schoenhardt_shadow(accel):
    mesh = T.schoenhardt_shadow()
    r = perfect_laplacian(mesh, accel=accel, **BE)
    assert r.existence["verdict"] == "none"
    assert r.converged and r.status == "converged"
    _check_none_run(r)
    assert r.extra["flipped_faces"] == []


def test_noisy_spherical_cap_with_quads():
    mesh = T.spherical_cap_quads(8, 60.0, 0.02, rng=0)
    assert mesh.face_degrees.max() == 4
    r = perfect_laplacian(mesh, **BE)   # boundary fixed (default), b = mean-curvature normal of the input
    assert not r.planar
    assert r.converged
    w = r.weights[r.active]
    assert np.all(w > 0) and np.all(np.isfinite(w))
    assert r.residual_max_rel <= 1e-9
    print(f"noisy quad cap: {r.iterations} iterations, displacement deviation_max = {_dev(r):.3e}, "
          f"min/max weight {w.min():.3g}/{w.max():.3g}, LP {r.existence['verdict']}")
    assert _dev(r) < 0.05


# ---------------------------------------------------------------------------------------------- spatial rhs
def _cot_edge_weights(mesh):
    import igl
    L = sp.coo_matrix(igl.cotmatrix(mesh.vertices, mesh.face_indices.reshape(-1, 3)))
    L = L.tocsr()
    e = mesh.edges
    return np.asarray(L[e[:, 0], e[:, 1]]).ravel()


@pytest.mark.parametrize("noise", [0.0, 0.05])
def test_mean_curvature_normal_is_minus_area_gradient(noise):
    mesh = T.spherical_cap_triangles(60.0, 4)
    if noise:
        rng = np.random.default_rng(1)
        mesh = mesh.with_vertices(mesh.vertices + noise * 0.1 * rng.standard_normal(mesh.vertices.shape))
    H = mean_curvature_normal(mesh)
    G = area_gradient(mesh, mesh.vertices)
    assert np.abs(H + G).max() <= 1e-12 * max(1.0, np.abs(G).max())
    # the input with its cotangent weights satisfies eq. 9 exactly
    w = _cot_edge_weights(mesh)
    free = ~mesh.boundary_vertex_mask
    assert metrics.residual_max_rel(mesh.vertices, w, mesh.edges, free, H) <= 1e-12


# ---------------------------------------------------------------------------------------------- invariance
def _rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((3, 3)))
    return q if np.linalg.det(q) > 0 else -q


def _run(mesh, **kw):
    opts = dict(accel="none", max_iters=60, tol=1e-14, check_existence=False)
    opts.update(kw)
    return perfect_laplacian(mesh, **opts, **BE)


@pytest.mark.parametrize("name", ["schoenhardt", "polygon_nonconvex"])
def test_planar_invariance(name):
    mesh = PLANAR[name]
    base = _run(mesh)
    x0 = base.vertices
    diag = mesh.bbox_diagonal
    assert _dev(base) > 1e-3  # a non-trivial result (the input is not a fixed point)
    R, t = _rotation(3), np.array([0.3, -2.0, 5.0])
    moved = _run(mesh.with_vertices(mesh.vertices @ R.T + t))
    assert np.abs(moved.vertices - (x0 @ R.T + t)).max() <= 1e-8 * diag
    s = 3.7
    scaled = _run(mesh.with_vertices(s * mesh.vertices))
    assert np.abs(scaled.vertices - s * x0).max() <= 1e-8 * s * diag
    # permuting the vertex indices permutes the result
    perm = np.random.default_rng(5).permutation(mesh.n_vertices)   # new vertex k = old vertex perm[k]
    inv = np.argsort(perm)
    faces = [inv[f] for f in mesh.faces][::-1]
    pm = PolygonMesh.from_faces(mesh.vertices[perm], faces)
    permuted = _run(pm)
    assert np.abs(permuted.vertices - x0[perm]).max() <= 1e-8 * diag
    if name != "schoenhardt":
        return
    # and the converged, accelerated results agree the same way
    a = perfect_laplacian(mesh, tol=1e-10, check_existence=False, **BE)
    b = perfect_laplacian(mesh.with_vertices(mesh.vertices @ R.T + t), tol=1e-10, check_existence=False, **BE)
    assert np.abs(b.vertices - (a.vertices @ R.T + t)).max() <= 1e-6 * diag


def test_spatial_invariance_under_rigid_motions():
    mesh = T.spherical_cap_quads(6, 60.0, 0.03, rng=2)
    base = _run(mesh, max_iters=40)
    R, t = _rotation(11), np.array([1.0, 2.0, -3.0])
    moved = _run(mesh.with_vertices(mesh.vertices @ R.T + t), max_iters=40)
    assert np.abs(moved.vertices - (base.vertices @ R.T + t)).max() <= 1e-8 * mesh.bbox_diagonal


# ---------------------------------------------------------------------------------------------- line 5 in space
def test_spatial_update_is_not_normalised():
    cap = T.spherical_cap_triangles(60.0, 5)
    r = perfect_laplacian(cap, **BE)      # normalise=None -> False in space; b = L_cot x̂
    assert not r.planar and r.options["normalise"] is None
    assert r.converged
    assert _dev(r) < 1e-3
    with pytest.raises(OptionError, match="normalise"):
        perfect_laplacian(cap, normalise=True, **BE)
    # what line 5 would do: the same update with w / |w| each iteration moves the cap by far more than 0.5 diag
    fixed = cap.boundary_vertex_mask
    g = np.where(fixed[:, None], 0.0, mean_curvature_normal(cap))
    system = LaplacianSystem(cap.n_vertices, cap.edges, fixed, backend="splu")
    l0 = cap.edge_lengths()
    w = np.ones(cap.n_edges)
    for _ in range(100):
        system.factor(w)
        x = system.solve(cap.vertices, g)
        w = w * cap.edge_lengths(x) / l0
        w = w / np.linalg.norm(w)
    moved = np.linalg.norm(x - cap.vertices, axis=1).max() / cap.bbox_diagonal
    assert moved > 0.5


# ---------------------------------------------------------------------------------------------- errors
def test_closed_mesh_without_fixed_raises():
    v = [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]
    f = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
    octa = PolygonMesh.from_faces(v, f)
    with pytest.raises(SupportError, match="closed mesh"):
        perfect_laplacian(octa)
    r = perfect_laplacian(octa, fixed=[4, 5], max_iters=50, **BE)   # with fixed vertices it runs
    assert np.all(np.isfinite(r.vertices))


def test_unknown_option_raises():
    with pytest.raises(OptionError, match="unknown option.*bogus"):
        perfect_laplacian(T.planar_grid(3), bogus=1)
    with pytest.raises(OptionError, match="accel"):
        perfect_laplacian(T.planar_grid(3), accel="magic")


def test_a_line_network_in_space_is_refused_where_a_planar_one_solves(tmp_path, capsys):
    """A mesh in space without faces (a result's network.vtp: its edges as lines) has no mean-curvature normal
    (eq. 9-10): the target became 0, the network collapsed onto its fixed vertices and the run said "converged"
    with deviation 0.72. It is a MeshError naming the fix now (CLI: exit 2, one line, no folder); a planar line
    network is a Tutte embedding of a graph and still solves, and rhs="zero" still asks for the collapse."""
    from formfind.cli import main
    from formfind.errors import MeshError
    from formfind.io import write_obj
    V = np.array([[x, y, 0.0] for y in range(5) for x in range(5)], dtype=float)
    edges = [(5 * j + i, 5 * j + i + 1) for j in range(5) for i in range(4)]
    edges += [(5 * j + i, 5 * j + i + 5) for j in range(4) for i in range(5)]
    rim = [i for i in range(25) if i % 5 in (0, 4) or i // 5 in (0, 4)]
    flat = PolygonMesh.from_faces(V, [], lines=edges)
    r = perfect_laplacian(flat, fixed=rim, tol=1e-10)
    assert r.converged and np.abs(r.vertices - V).max() < 1e-8        # the grid is its own Tutte embedding
    V3 = V.copy()
    V3[[6, 7, 8, 11, 12, 13, 16, 17, 18], 2] = 1.0
    raised = PolygonMesh.from_faces(V3, [], lines=edges)
    with pytest.raises(MeshError, match=r"lies in space and has no faces \(40 line edges only.*network\.obj"):
        perfect_laplacian(raised, fixed=rim)
    assert perfect_laplacian(raised, fixed=rim, rhs="zero", tol=1e-10).converged
    path = tmp_path / "lines.obj"
    write_obj(path, raised)
    capsys.readouterr()
    out = tmp_path / "out"
    assert main(["perfect", str(path), "--fixed", ",".join(map(str, rim)), "-o", str(out), "--no-pictures"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("formfind: error: the mesh lies in space and has no faces") and err.count("\n") == 1
    assert not out.exists()


def test_a_right_hand_side_that_is_not_finite_numbers_is_an_option_error():
    """``perfect_laplacian(mesh, rhs=...)`` with NaN at a free vertex reached the first solve and ended as a
    NumericalBreakdown ("non-finite positions (singular system?)"); text ended in numpy's raw ValueError. Both
    are OptionErrors naming the vertex or the type now; a non-finite value at a held vertex (zeroed) is fine."""
    V = np.array([[x, y, 0.1 * x * y] for y in range(4) for x in range(4)], dtype=float)
    faces = [[4 * j + i, 4 * j + i + 1, 4 * j + i + 5, 4 * j + i + 4] for j in range(3) for i in range(3)]
    mesh = PolygonMesh.from_faces(V, faces)
    g = np.zeros((16, 3))
    g[5] = [0.0, np.nan, 0.0]
    with pytest.raises(OptionError, match=r"rhs must be finite at the free vertices: vertex 5 has \[0\.0, nan, 0\.0\]"):
        perfect_laplacian(mesh, rhs=g)
    g[5] = 0.0
    g[0] = np.inf                       # vertex 0 is on the boundary, held: its right-hand side is not used
    assert perfect_laplacian(mesh, rhs=g, tol=1e-10).converged
    with pytest.raises(OptionError, match=r"a \(16, 3\) array of numbers, got list"):
        perfect_laplacian(mesh, rhs=[["a", "b", "c"]] * 16)


@pytest.mark.parametrize("steady", ["auto", "off"])
def test_site_coordinates_solve_as_at_the_origin(steady):
    """A planar mesh and a cap in site coordinates (2.6e6, 1.2e6 m) are solved in a frame at their centre: the
    planar update took 176 iterations there instead of 75 (133 instead of 2 with the jump); now the iterations are
    the origin's, the fixed vertices come back bit for bit and the positions agree to the rounding of the input."""
    grid = T.spherical_cap_quads(8, 60.0, 0.0, rng=3)
    v = grid.vertices.copy()
    v[:, 2] = 0.0
    rng = np.random.default_rng(4)
    v[:, :2] += 0.02 * rng.standard_normal((len(v), 2)) * (~grid.boundary_vertex_mask)[:, None]
    site = np.array([2.6e6, 1.2e6, 430.0])
    # the cap's update does not settle (eq. 9-10 unnormalised): compared after 40 iterations, as the rigid motions
    for mesh, cap in ((grid.with_vertices(v), 200), (T.spherical_cap_quads(6, 60.0, 0.03, rng=2), 40)):
        base = perfect_laplacian(mesh, steady=steady, max_iters=cap)
        far = perfect_laplacian(mesh.with_vertices(mesh.vertices + site), steady=steady, max_iters=cap)
        assert far.converged == base.converged and far.iterations == base.iterations
        held = mesh.boundary_vertex_mask
        np.testing.assert_array_equal(far.vertices[held], mesh.vertices[held] + site)
        assert np.abs(far.vertices - site - base.vertices).max() <= 1e-8 * mesh.bbox_diagonal
        assert far.extra["local_frame_origin"][:2] == pytest.approx(site[:2], rel=1e-3)


def test_mean_curvature_normal_does_not_depend_on_where_the_mesh_lies():
    """eq. 9's target at site coordinates: libigl's L x and the polygon area gradient cancelled the absolute
    coordinates only in their sums (L's rows sum to 0); from the mesh's centre and each face's corner they are
    the origin's."""
    site = np.array([2.6e6, 1.2e6, 430.0])
    for mesh in (T.spherical_cap_triangles(60.0, 5), T.spherical_cap_quads(6, 60.0, 0.03, rng=2)):
        far = mesh.with_vertices(mesh.vertices + site)
        near = far.with_vertices(far.vertices - site)       # exact: the same mesh, at the origin
        a, b = mean_curvature_normal(far), mean_curvature_normal(near)
        assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()


def test_fixed_takes_a_support_rule_as_the_command_line_does():
    """``formfind perfect --fixed corners`` took a rule, perfect_laplacian(mesh, fixed="corners") refused it
    ("fixed must be integer vertex indices"); the rule now resolves on the input's own coordinates (also at
    site coordinates, where the solve moves the mesh to a local frame)."""
    from formfind.structures import load_structure
    from formfind.supports import resolve_supports
    mesh = load_structure("pavilion-vault", size=50).mesh
    by_rule = perfect_laplacian(mesh, fixed="boundary-all+near:0,0,2.5:0.5", max_iters=50)
    by_index = perfect_laplacian(mesh, fixed=resolve_supports(mesh, "boundary-all+near:0,0,2.5:0.5"), max_iters=50)
    assert np.array_equal(by_rule.fixed, by_index.fixed) and np.array_equal(by_rule.vertices, by_index.vertices)
    assert by_rule.fixed.sum() > mesh.boundary_vertex_mask.sum()       # the crown vertex is held too
    site = mesh.with_vertices(mesh.vertices + [2.6e6, 1.2e6, 430.0])
    assert np.array_equal(perfect_laplacian(site, fixed="below:430.01", max_iters=50).fixed,
                          perfect_laplacian(mesh, fixed="below:0.01", max_iters=50).fixed)
    with pytest.raises(OptionError, match=r"unknown support rule 'outr' \(did you mean 'outer'\?\)"):
        perfect_laplacian(mesh, fixed="outr")
