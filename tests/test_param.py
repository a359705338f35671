"""formfind.param: flip-free parameterization by the perfect Laplacian (Section 6) and its comparison.

The meshes that make libigl's polygon Laplacian (Bunge et al. 2020) / the cotangent Laplacian flip are built here:
a quad grid with one dart-shaped (non-convex) quad, a triangle grid with one near-180° sliver, and bumpy surfaces
in space (the cotangent weights of their obtuse triangles are negative). Every test asserts that the competitor
really flips on at least one of them, so the claim "perfect never flips" is tested where it can fail.
"""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from formfind import testing as T
from formfind.errors import MeshError, OptionError
from formfind.mesh import PolygonMesh
from formfind.param import (boundary_positions, face_distortion, harmonic_map, parameterize, uv_flipped_faces,
                            write_param_folder)

FAST = dict(max_iters=80)      # any iterate has positive weights: the guarantee does not need convergence
FULL = dict(max_iters=400)      # distortion is compared at the converged weights


# ------------------------------------------------------------------------------------------------ test meshes
def dart_grid() -> PolygonMesh:
    """5 x 5 quad grid; interior vertex 28 pushed towards the corner: the corner quad becomes a dart (non-convex)."""
    m = T.planar_grid(5)
    V = m.vertices.copy()
    V[28, :2] += 0.9 * 0.2 * np.array([1.0, 1.0])
    return PolygonMesh.from_faces(V, [f.tolist() for f in m.faces])


def sliver_grid() -> PolygonMesh:
    """6 x 6 triangle grid; vertex 8 moved to 99 % of the way to the opposite edge of face 0 (angle ~ 180°)."""
    m = T.planar_grid(6, triangles=True)
    V = m.vertices.copy()
    F = [f.tolist() for f in m.faces]
    a, b = [x for x in F[0] if x != 8]
    V[8] = V[8] + 0.99 * (0.5 * (V[a] + V[b]) - V[8])
    return PolygonMesh.from_faces(V, F)


def bumpy_triangles(seed: int) -> PolygonMesh:
    """6 x 6 triangle grid with random heights (std 0.25): obtuse triangles in space."""
    m = T.planar_grid(6, triangles=True)
    V = m.vertices.copy()
    V[:, 2] = 0.25 * np.random.default_rng(seed).standard_normal(len(V))
    return PolygonMesh.from_faces(V, [f.tolist() for f in m.faces])


def bumpy_quads(seed: int = 29) -> PolygonMesh:
    """5 x 5 quad grid with random heights (std 0.3): non-planar quads in space."""
    m = T.planar_grid(5)
    V = m.vertices.copy()
    V[:, 2] = 0.3 * np.random.default_rng(seed).standard_normal(len(V))
    return PolygonMesh.from_faces(V, [f.tolist() for f in m.faces])


ADVERSARIAL = {"dart": dart_grid, "sliver": sliver_grid, "bumpy_tri_3": lambda: bumpy_triangles(3),
               "bumpy_quads_29": bumpy_quads}
OTHER = {"cap_quads": lambda: T.spherical_cap_quads(6, rng=0), "cap_tri": lambda: T.spherical_cap_triangles(60),
         "delaunay_disc": lambda: T.delaunay_disc(50, rng=1), "polygon_nonconvex":
         lambda: T.polygon_mesh("square", 50, False, 0.25, rng=2), "schoenhardt": T.schoenhardt_shadow,
         "flipped_square": lambda: T.flipped_delaunay("square", 50, 0.2, rng=3)}


# ------------------------------------------------------------------------------------------------ the guarantee
@pytest.mark.parametrize("boundary", ["circle", "square"])
def test_perfect_map_never_flips_where_libigl_does(boundary):
    competitor_flips = {}
    for name, make in {**ADVERSARIAL, **OTHER}.items():
        mesh = make()
        if boundary == "square" and len(mesh.boundary_loops[0]) < 4:
            continue
        r = parameterize(mesh, boundary=boundary, **FAST)
        p = r.maps["perfect"]
        assert p.status == "ok"
        assert len(p.flipped) == 0 and len(p.degenerate) == 0, (name, p.flipped, p.degenerate)
        assert r.flip_free
        assert np.all(uv_flipped_faces(mesh, r.uv)["area"] > 0)
        assert len(r.maps["uniform"].flipped) == 0  # any positive weights: Tutte / Floater
        competitor_flips[name] = (len(r.maps["igl-polygon"].flipped),
                                  len(r.maps["cotan"].flipped) if "cotan" in r.maps else None)
    if boundary == "circle":
        # the claim is only tested if the competitor does flip: libigl's polygon Laplacian on the dart quad and on
        # the spatial quads, the cotangent Laplacian on the sliver and the bumpy triangles
        assert competitor_flips["dart"][0] >= 1
        assert competitor_flips["bumpy_quads_29"][0] >= 1
        assert competitor_flips["sliver"][1] >= 1
        assert competitor_flips["bumpy_tri_3"][1] >= 1
    assert sum(v[0] for v in competitor_flips.values()) >= 1


def test_competitors_have_negative_coefficients_on_the_adversarial_meshes():
    r = parameterize(dart_grid(), compare=True, **FAST)
    assert r.maps["igl-polygon"].n_negative_weights > 0
    assert r.maps["perfect"].n_negative_weights == 0
    assert np.all(r.weights[r.perfect.active] > 0)


def test_bumpy_triangle_surfaces_cotan_flips_perfect_does_not():
    flips = 0
    for seed in range(4):
        r = parameterize(bumpy_triangles(seed), **FAST)
        assert len(r.maps["perfect"].flipped) == 0 and len(r.maps["perfect"].degenerate) == 0
        flips += len(r.maps["cotan"].flipped)
        # libigl's polygon Laplacian is the cotangent Laplacian on triangles (one virtual vertex per triangle)
        np.testing.assert_allclose(r.maps["igl-polygon"].uv, r.maps["cotan"].uv, atol=1e-9)
    assert flips >= 4


def test_weights_are_floored_and_counted():
    mesh = dart_grid()
    r = parameterize(mesh, compare=False, weight_floor=1e-10, **FAST)
    act = r.perfect.active
    raw = r.perfect.weights[act]
    assert r.n_floored == int((raw < 1e-10 * raw.max()).sum()) and r.n_floored > 0
    assert r.weights[act].min() >= 1e-10 * raw.max() * (1 - 1e-12)
    assert r.summary()["n_floored"] == r.n_floored
    r0 = parameterize(mesh, compare=False, weight_floor=0.0, **FAST)
    assert r0.n_floored == 0


# ------------------------------------------------------------------------------------------------ distortion
WELL_SHAPED = {"cap30": lambda: T.spherical_cap_triangles(30), "cap60": lambda: T.spherical_cap_triangles(60),
               "cap90": lambda: T.spherical_cap_triangles(90, 6), "disc0": lambda: T.delaunay_disc(60, rng=0),
               "disc1": lambda: T.delaunay_disc(60, rng=1)}


@pytest.mark.parametrize("boundary", ["circle", "square"])
def test_distortion_within_small_factor_of_cotan_on_well_shaped_meshes(boundary):
    """Measured (2 boundaries x 5 meshes): conformal_mean ratio perfect/cotan <= 1.0042, area ratio <= 1.13.

    Asserted with margin: 1.02 and 1.25 (+1e-3 absolute on the area measure). Uniform weights, for scale, are
    1.2-1.8x worse in conformal distortion on the same meshes.
    """
    for name, make in WELL_SHAPED.items():
        r = parameterize(make(), boundary=boundary, **FULL)
        assert r.perfect.converged, name
        p, c, u = (r.maps[k].distortion for k in ("perfect", "cotan", "uniform"))
        assert p["conformal_mean"] <= 1.02 * c["conformal_mean"], name
        assert p["area_log_mean"] <= 1.25 * c["area_log_mean"] + 1e-3, name
        assert u["conformal_mean"] > p["conformal_mean"], name  # geometry aware, unlike Tutte's weights


def test_planar_mesh_on_its_own_square_is_reproduced():
    """A planar mesh of the unit square mapped to the unit square: corners land on the input corners and the
    perfect weights (linear precision) reproduce the input: no distortion."""
    mesh = T.delaunay_square(50, rng=0)
    r = parameterize(mesh, boundary="square", **FAST)
    corners = mesh.vertices[r.boundary_info["corners"], :2]
    assert sorted(map(tuple, np.round(corners, 12))) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    # the square may be turned (the first corner in loop order goes to (0, 0)): compare edge lengths
    lengths = mesh.edge_lengths()
    np.testing.assert_allclose(mesh.edge_lengths(np.column_stack([r.uv, np.zeros(len(r.uv))])), lengths, atol=1e-5)
    assert r.maps["perfect"].distortion["conformal_max"] < 1 + 1e-4
    uv_c = r.maps["cotan"].uv
    np.testing.assert_allclose(mesh.edge_lengths(np.column_stack([uv_c, np.zeros(len(uv_c))])), lengths, atol=1e-10)


def test_face_distortion_closed_forms():
    mesh = T.planar_grid(3)
    V = mesh.vertices
    # a similarity: conformal 1, area log 0
    ang = 0.3
    R = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    uv = 0.2 + 0.7 * V[:, :2] @ R.T
    d = face_distortion(mesh, uv)
    np.testing.assert_allclose(d["conformal"], 1.0, atol=1e-12)
    np.testing.assert_allclose(d["log_area"], 0.0, atol=1e-12)
    np.testing.assert_allclose(d["angle_error"], 0.0, atol=1e-10)
    # stretch by 2 along x: singular values 2c, c -> conformal 2
    uv2 = V[:, :2] * np.array([2.0, 1.0])
    d2 = face_distortion(mesh, uv2)
    np.testing.assert_allclose(d2["conformal"], 2.0, rtol=1e-12)
    assert np.all(d2["det"] > 0)
    # mirror: every face flips
    fl = uv_flipped_faces(mesh, V[:, :2] * np.array([-1.0, 1.0]))
    assert len(fl["flipped"]) == mesh.n_faces
    # the same grid lifted in space (rigid motion): still no distortion against its own plane
    Q, _ = np.linalg.qr(np.random.default_rng(0).standard_normal((3, 3)))
    d3 = face_distortion(mesh, V[:, :2] @ R.T, vertices=V @ Q.T)
    np.testing.assert_allclose(d3["conformal"], 1.0, atol=1e-10)


# ------------------------------------------------------------------------------------------------ boundary
def test_circle_boundary_by_arc_length_counter_clockwise():
    mesh = T.spherical_cap_quads(6, rng=1)
    loop, uv, _ = boundary_positions(mesh, "circle")
    np.testing.assert_allclose(np.linalg.norm(uv - 0.5, axis=1), 0.5, atol=1e-14)
    seg3 = np.linalg.norm(np.roll(mesh.vertices[loop], -1, 0) - mesh.vertices[loop], axis=1)
    ang = np.mod(np.diff(np.unwrap(np.arctan2(uv[:, 1] - 0.5, uv[:, 0] - 0.5))), 2 * np.pi)
    np.testing.assert_allclose(ang / (2 * np.pi), seg3[:-1] / seg3.sum(), atol=1e-12)
    x, y = uv[:, 0], uv[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0


def test_square_corners_avoid_chords_on_a_side():
    """A triangle grid has 'ear' triangles at two corners (three boundary vertices, one chord): those corner
    vertices must become square corners, otherwise the ear collapses onto a side."""
    m = T.planar_grid(4, triangles=True)
    # rotate the grid by 45 degrees and squash it so that arc-length quarter points miss the ears
    V = m.vertices.copy()
    V[:, 0] *= 1.7
    mesh = PolygonMesh.from_faces(V, [f.tolist() for f in m.faces])
    r = parameterize(mesh, boundary="square", **FAST)
    assert r.boundary_info["square_guarantee"]
    loop = r.boundary_info["loop"]
    bnd = np.zeros(mesh.n_vertices, bool)
    bnd[loop] = True
    ears = [f for f in mesh.faces if bnd[f].all()]
    assert ears, "the test mesh must have an ear"
    for m_ in r.maps.values():
        assert len(m_.degenerate) == 0 and len(m_.flipped) == 0, m_.method
    # a bad corner choice really degenerates the ear: put all corners away from the ear vertices
    from formfind.param import _square_constraints, _bad_counts
    sets = _square_constraints(mesh, loop)
    k = len(loop)
    assert _bad_counts(np.array([[1, 4, 7, 10]]) % k, sets, k)[0] + \
        _bad_counts(np.array([[0, 3, 6, 9]]) % k, sets, k)[0] >= 1


def test_square_reports_when_no_corner_choice_works():
    """Five ears (triangles of three consecutive boundary vertices) around a fan of five triangles: all five ear
    tips would have to be corners; the result says the square cannot be guaranteed and still counts the faces."""
    k = 10
    ang = 2 * np.pi * np.arange(k) / k
    V = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(k)])
    V = np.vstack([V, [0, 0, 0]])
    # ears at every other boundary vertex: triangles (i, i+1, i+2) for even i, fan to centre on the rest
    F = [[i, i + 1, (i + 2) % k] for i in range(0, k, 2)] + [[i, (i + 2) % k, k] for i in range(0, k, 2)]
    mesh = PolygonMesh.from_faces(V, F)
    r = parameterize(mesh, boundary="square", **FAST)
    assert not r.boundary_info["square_guarantee"]
    assert r.summary()["square_guarantee"] is False
    assert any("square boundary" in w for w in r.warnings)
    assert len(r.maps["perfect"].degenerate) >= 1
    rc = parameterize(mesh, boundary="circle", **FAST)
    assert rc.flip_free


# ------------------------------------------------------------------------------------------------ errors
def test_errors():
    with pytest.raises(OptionError, match="boundary must be one of"):
        parameterize(T.spherical_cap_triangles(), boundary="hexagon")
    with pytest.raises(OptionError, match="method must be one of"):
        parameterize(T.spherical_cap_triangles(), method="lscm")
    with pytest.raises(OptionError, match="needs a triangle mesh"):
        parameterize(T.spherical_cap_quads(4, rng=0), method="cotan")
    # a line network with a triangle-only method was numpy's "zero-size array to reduction operation maximum"
    # (the largest face degree of no faces), found by the random option run on `formfind param arch --method cotan`
    from formfind.structures import load_structure
    for method in ("cotan", "perfect"):
        with pytest.raises(MeshError, match=r"the mesh has no faces: a parameterization needs a polygon mesh"):
            parameterize(load_structure("arch", size=20).mesh, method=method)
    with pytest.raises(OptionError, match="unknown option"):
        parameterize(T.spherical_cap_triangles(), weight_flor=1e-9)
    with pytest.raises(OptionError, match="weight_floor"):
        parameterize(T.spherical_cap_triangles(), weight_floor=-1.0)
    # a grid with a hole: two boundary loops
    m = T.planar_grid(3)
    faces = [f.tolist() for i, f in enumerate(m.faces) if i != 4]
    with pytest.raises(MeshError, match="boundary loops"):
        parameterize(PolygonMesh.from_faces(m.vertices, faces))
    # closed: an octahedron
    V = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    F = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
    with pytest.raises(MeshError, match="closed"):
        parameterize(PolygonMesh.from_faces(V, F))
    with pytest.raises(MeshError, match="line edges"):
        parameterize(PolygonMesh.from_faces(m.vertices, [f.tolist() for f in m.faces], lines=[[0, 15]]))


def test_harmonic_map_reports_singular_systems():
    from formfind.errors import NumericalBreakdown
    import scipy.sparse as sp
    mesh = T.planar_grid(2, triangles=True)
    L = sp.csr_matrix((mesh.n_vertices, mesh.n_vertices))
    loop = mesh.boundary_loops[0]
    free = np.ones(mesh.n_vertices, bool)
    free[loop] = False
    with pytest.raises(NumericalBreakdown):
        harmonic_map(L, loop, np.zeros((len(loop), 2)), free)


def test_perfect_map_invariant_under_rigid_motion_and_scale():
    mesh = bumpy_quads()
    Q, _ = np.linalg.qr(np.random.default_rng(5).standard_normal((3, 3)))
    moved = mesh.with_vertices(3.0 * mesh.vertices @ Q.T + np.array([1.0, -2.0, 0.5]))
    a = parameterize(mesh, compare=False, **FAST)
    b = parameterize(moved, compare=False, **FAST)
    np.testing.assert_array_equal(a.boundary_info["loop"], b.boundary_info["loop"])
    np.testing.assert_allclose(a.uv, b.uv, atol=1e-6)


# ------------------------------------------------------------------------------------------------ output / CLI
def test_folder_and_cli(tmp_path):
    from formfind.io import read_obj, write_obj
    src = tmp_path / "dart.obj"
    write_obj(src, dart_grid())
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "formfind.param", str(src), "-o", str(out), "--max-iters", "200",
                           "--json", "--quiet"], capture_output=True, text=True, timeout=120)
    assert proc.returncode in (0, 1), proc.stderr
    summary = json.loads(proc.stdout)
    rows = {r["method"]: r for r in summary["maps"]}
    assert rows["perfect"]["n_flipped"] == 0 and rows["igl-polygon"]["n_flipped"] >= 1
    assert set(rows) == {"perfect", "igl-polygon", "uniform"}
    for name in ("uv.obj", "uv_perfect.obj", "uv_igl-polygon.obj", "uv_uniform.obj", "param.json", "param.md",
                 "uv_layouts.png"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "uv_layouts.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = (out / "uv.obj").read_text()
    assert text.count("\nvt ") == dart_grid().n_vertices and "f 1/1 " in text
    back = read_obj(out / "uv.obj")
    np.testing.assert_array_equal(back.face_indices, dart_grid().face_indices)
    saved = json.loads((out / "param.json").read_text())
    assert saved["n_floored"] == summary["n_floored"] and "param.json" in saved["files"]
    assert "| perfect | ok | 0 |" in (out / "param.md").read_text()
    assert not list(tmp_path.glob(".*tmp*"))
    # bad input: one line, exit 2, no folder
    bad = tmp_path / "bad"
    proc = subprocess.run([sys.executable, "-m", "formfind.param", str(src), "-o", str(bad), "--method", "cotan"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and not bad.exists()
    assert len(proc.stderr.strip().splitlines()) == 1 and "triangle mesh" in proc.stderr


def test_cli_takes_a_catalogue_name_and_every_mesh_format(tmp_path):
    """``formfind param dome-tri`` said "unknown mesh file suffix '(none)'" and a meshio or VTK file was refused
    (only OBJ / OFF / PLY were read), while ``perfect`` and ``solve`` read them: the same input rule now, the
    same map from the catalogue name, its mesh written to OBJ, and the same mesh as VTK."""
    from formfind.cli import main
    from formfind.formats import write_any
    from formfind.structures import load_structure
    mesh = load_structure("dome-tri", size=150).mesh
    write_any(tmp_path / "dome.obj", mesh)
    write_any(tmp_path / "dome.vtp", mesh)
    uv = {}
    for name, source in (("named", ["dome-tri", "--size", "150"]), ("obj", [str(tmp_path / "dome.obj")]),
                         ("vtp", [str(tmp_path / "dome.vtp")])):
        out = tmp_path / name
        assert main(["param", *source, "-o", str(out), "--no-compare", "--no-pictures", "--quiet"]) == 0
        uv[name] = np.array([[float(t) for t in line.split()[1:3]] for line in (out / "uv.obj").read_text()
                             .splitlines() if line.startswith("vt ")])
    assert uv["named"].shape == (mesh.n_vertices, 2)
    np.testing.assert_allclose(uv["obj"], uv["named"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(uv["vtp"], uv["named"], rtol=0, atol=1e-12)


def test_write_param_folder_without_pictures(tmp_path):
    r = parameterize(T.spherical_cap_triangles(), boundary="square", **FAST)
    out = write_param_folder(r, tmp_path / "p", pictures=False)
    saved = r.save(tmp_path / "q", pictures=False)           # the same folder from the result
    assert sorted(f.name for f in saved.iterdir()) == sorted(f.name for f in out.iterdir())
    assert (saved / "uv.obj").read_text() == (out / "uv.obj").read_text()
    assert not (out / "uv_layouts.png").exists()
    s = json.loads((out / "param.json").read_text())
    assert s["boundary"] == "square" and len(s["corners"]) == 4 and s["flip_free"] is True
    assert {m["method"] for m in s["maps"]} == {"perfect", "igl-polygon", "cotan", "uniform"}
    # pictures="no" drew the pictures (a truthy string), and command=5 was written as the command
    with pytest.raises(OptionError, match=r"pictures must be True or False, got 'no'"):
        r.save(tmp_path / "r", pictures="no")
    with pytest.raises(OptionError, match=r"command must be the command line as text \(or None\), not int"):
        write_param_folder(r, tmp_path / "r", pictures=False, command=5)
    assert not (tmp_path / "r").exists()


def test_a_mesh_in_site_coordinates_maps_as_at_the_origin():
    """The UV maps do not depend on where the mesh lies, but libigl's polygon Laplacian of the absolute
    coordinates at (2.6e6, 1.2e6, 430) m gave a map 9e-4 off (of the unit disc); the maps are now the origin's."""
    mesh = T.spherical_cap_quads(8, 60.0, 0.03, rng=5)
    site = np.array([2.6e6, 1.2e6, 430.0])
    far = mesh.with_vertices(mesh.vertices + site)
    near = far.with_vertices(far.vertices - site)       # exact: the same mesh, at the origin
    a, b = parameterize(far), parameterize(near)
    assert a.mesh is far
    for name in ("igl-polygon", "uniform"):
        assert np.abs(a.maps[name].uv - b.maps[name].uv).max() < 1e-12
    # the perfect map's update is path-sensitive on such a cap (moved by (0.1, 0.2, 0.3) m at the origin: 186
    # iterations instead of 304, 8e-7 apart), so its map agrees to its convergence, not to rounding
    assert a.perfect.converged and np.abs(a.maps["perfect"].uv - b.maps["perfect"].uv).max() < 1e-4


def test_cli_line_says_how_the_weights_ended(tmp_path, capsys):
    """The summary line printed the conformal mean as a bare float (``1.1454077397332216``) and said nothing of the
    perfect weights' run, so an exit code 1 for weights stopped at ``--max-iters`` had no reason on its line."""
    from formfind.cli import main
    out = tmp_path / "uv"
    code = main(["param", "dome-tri", "--size", "150", "-o", str(out), "--no-compare", "--no-pictures",
                 "--max-iters", "2"])
    line = capsys.readouterr().err.splitlines()[0]
    assert code == 1
    assert line.startswith("param [perfect, circle]: flip-free, 0 flipped, 0 degenerate, conformal mean ")
    assert "; perfect weights max_iters in 2 iterations, 0 floored -> " in line
    mean = line.split("conformal mean ")[1].split(";")[0]
    assert len(mean) <= 6 and float(mean) > 1.0


def test_cli_refuses_perfect_run_options_where_no_perfect_run_is_made(tmp_path, capsys):
    """``formfind param ... --method uniform --no-compare --max-iters 3`` makes no perfect-Laplacian run, so
    --max-iters, --tol and --weight-floor were dropped without a word; refused now. With the comparison (the
    perfect map is then made) or with --method perfect they apply."""
    from formfind.cli import main
    base = ["param", "pavilion-vault", "--size", "100", "--no-pictures", "-o", str(tmp_path / "p")]
    capsys.readouterr()
    assert main([*base, "--method", "uniform", "--no-compare", "--max-iters", "3", "--tol", "1e-8"]) == 2
    err = capsys.readouterr().err
    assert ("--tol, --max-iters: options of the perfect-Laplacian run, which --method uniform --no-compare does "
            "not make: drop --tol and --max-iters, or drop --no-compare") in err, err
    assert not (tmp_path / "p").exists()
    assert main([*base, "--method", "uniform", "--no-compare", "--quiet"]) == 0
    assert main([*base, "--method", "uniform", "--weight-floor", "1e-9", "--quiet"]) == 0
    assert json.loads((tmp_path / "p" / "param.json").read_text())["weight_floor"] == 1e-9
