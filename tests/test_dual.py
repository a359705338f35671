"""Tests of formfind.dual: force diagram, closure, cuts, Airy lift, exports.

Every network is built here in exact horizontal equilibrium: fix some vertices, pick arbitrary positive force
densities and solve ``sum_j w_ij (p_j - p_i) = 0`` at the free vertices with scipy.sparse (and heights from
``sum_j w_ij (z_j - z_i) = -F_i`` for a lifted version).
"""
from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from formfind.dual import (AiryLift, ForceDiagram, airy_lift, compas_force_diagram_data, compas_form_diagram_data,
                           force_diagram, rotate_j, write_compas_json, write_diagrams)
from formfind.errors import FormfindInputError, OptionError, SupportError
from formfind.mesh import PolygonMesh
from formfind.metrics import active_edge_mask

TOL = 1e-9


# ------------------------------------------------------------------------------------------------ builders
def grid(nx: int, ny: int, h: float = 1.0, skip=()):
    """Quad grid of nx by ny cells (spacing h); cells in ``skip`` (col, row) are left out (holes)."""
    v = np.array([[i * h, j * h, 0.0] for j in range(ny + 1) for i in range(nx + 1)], dtype=float)
    faces = []
    for j in range(ny):
        for i in range(nx):
            if (i, j) in skip:
                continue
            a = j * (nx + 1) + i
            faces.append([a, a + 1, a + nx + 2, a + nx + 1])
    used = np.unique(np.concatenate(faces))
    remap = -np.ones(len(v), dtype=int)
    remap[used] = np.arange(len(used))
    return PolygonMesh.from_faces(v[used], [remap[f] for f in faces])


def honeycomb(rings: int = 2, r: float = 1.0):
    """A patch of regular hexagons (hexagon centres on a triangular lattice within ``rings``)."""
    centres = []
    for q in range(-rings, rings + 1):
        for s in range(-rings, rings + 1):
            if abs(q + s) <= rings:
                centres.append((np.sqrt(3) * r * (q + s / 2), 1.5 * r * s))
    keys, verts, faces = {}, [], []
    for cx, cy in centres:
        face = []
        for k in range(6):
            ang = np.pi / 6 + k * np.pi / 3
            pt = (cx + r * np.cos(ang), cy + r * np.sin(ang))
            key = (round(pt[0], 6), round(pt[1], 6))
            if key not in keys:
                keys[key] = len(verts)
                verts.append([pt[0], pt[1], 0.0])
            face.append(keys[key])
        faces.append(face)
    return PolygonMesh.from_faces(np.array(verts), faces)


def laplacian(mesh: PolygonMesh, w: np.ndarray) -> sp.csr_matrix:
    """(n, n) matrix of ``x -> sum_j w_ij (x_j - x_i)``."""
    n = mesh.n_vertices
    e = mesh.edges
    W = sp.coo_matrix((np.r_[w, w], (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(n, n)).tocsr()
    return (W - sp.diags(np.asarray(W.sum(axis=1)).ravel())).tocsr()


def equilibrate(mesh: PolygonMesh, w: np.ndarray, fixed: np.ndarray, load: float | None = None,
                perturb_plan: float = 0.0, seed: int = 0):
    """Positions with exact horizontal (and vertical, with ``load``) equilibrium at the free vertices."""
    rng = np.random.default_rng(seed)
    x = mesh.vertices.copy()
    x[fixed, :2] += perturb_plan * rng.standard_normal((int(fixed.sum()), 2))
    L = laplacian(mesh, w)
    fr = np.flatnonzero(~fixed)
    fx = np.flatnonzero(fixed)
    A = L[fr][:, fr].tocsc()
    for k in range(2):
        x[fr, k] = spla.spsolve(A, -L[fr][:, fx] @ x[fx, k])
    if load is not None:
        F = np.full(mesh.n_vertices, load)
        x[fr, 2] = spla.spsolve(A, -F[fr] - L[fr][:, fx] @ x[fx, 2])
    return x


def random_weights(mesh: PolygonMesh, fixed: np.ndarray, seed: int = 1):
    rng = np.random.default_rng(seed)
    w = rng.uniform(0.5, 2.0, mesh.n_edges)
    return np.where(active_edge_mask(mesh.edges, fixed), w, 0.0)


def boundary_fixed(mesh: PolygonMesh) -> np.ndarray:
    return mesh.boundary_vertex_mask.copy()


def case(name: str):
    """(mesh, x, w, fixed) for named equilibrium test cases."""
    if name == "grid":
        mesh = grid(6, 5, 1.3)
        fixed = boundary_fixed(mesh)
    elif name == "grid_lifted":
        mesh = grid(5, 5, 1.0)
        fixed = boundary_fixed(mesh)
        w = random_weights(mesh, fixed, seed=3)
        return mesh, equilibrate(mesh, w, fixed, load=1.5, perturb_plan=0.2), w, fixed
    elif name == "honeycomb":
        mesh = honeycomb(3)
        fixed = boundary_fixed(mesh)
    elif name == "hole_free":  # oculus: the hole's ring is free
        mesh = grid(7, 7, 1.0, skip={(3, 3), (3, 4), (4, 3), (4, 4)})
        fixed = np.zeros(mesh.n_vertices, dtype=bool)
        fixed[mesh.boundary_loops[0]] = True
    elif name == "hole_fixed":  # hole ring supported
        mesh = grid(7, 7, 1.0, skip={(3, 3), (3, 4), (4, 3), (4, 4)})
        fixed = boundary_fixed(mesh)
    elif name == "column":
        mesh = grid(8, 8, 1.0)
        fixed = boundary_fixed(mesh)
        fixed[3 * 9 + 3] = True
        fixed[5 * 9 + 6] = True
    elif name == "free_edges":  # two opposite sides supported, the other two free (free boundary vertices)
        mesh = grid(6, 4, 1.0)
        v = mesh.vertices
        fixed = np.isclose(v[:, 0], 0.0) | np.isclose(v[:, 0], 6.0)
    elif name == "one_support_column":  # a free outer loop with one support, plus columns
        mesh = grid(6, 6, 1.0)
        fixed = np.zeros(mesh.n_vertices, dtype=bool)
        fixed[[0, 1 * 7 + 5, 5 * 7 + 5, 4 * 7 + 1]] = True
    else:
        raise KeyError(name)
    w = random_weights(mesh, fixed)
    x = equilibrate(mesh, w, fixed, perturb_plan=0.15)
    return mesh, x, w, fixed


CASES = ["grid", "grid_lifted", "honeycomb", "hole_free", "hole_fixed", "column", "free_edges",
         "one_support_column"]


# ------------------------------------------------------------------------------------------------ diagram
@pytest.mark.parametrize("name", CASES)
def test_dual_edges_are_perpendicular_with_horizontal_force_length(name):
    mesh, x, w, fixed = case(name)
    fd = force_diagram(mesh, x, w, fixed)
    assert isinstance(fd, ForceDiagram)
    e = mesh.edges[fd.form_edge]
    t = x[e[:, 1], :2] - x[e[:, 0], :2]
    g = fd.edge_vectors
    cos = np.abs(np.einsum("ij,ij->i", g, t)) / (np.linalg.norm(g, axis=1) * np.linalg.norm(t, axis=1))
    assert cos.max() <= TOL
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), w[fd.form_edge] * np.linalg.norm(t, axis=1),
                               rtol=1e-9, atol=0)
    np.testing.assert_allclose(fd.horizontal_force, np.linalg.norm(g, axis=1), rtol=1e-9)
    # every active edge with a face has exactly one dual edge; inactive edges none
    active = active_edge_mask(mesh.edges, fixed) & (mesh.edge_face_count > 0)
    assert sorted(fd.form_edge.tolist()) == np.flatnonzero(active).tolist()


@pytest.mark.parametrize("name", CASES)
def test_dual_faces_of_free_vertices_close(name):
    mesh, x, w, fixed = case(name)
    fd = force_diagram(mesh, x, w, fixed)
    assert fd.dual_closure_max <= TOL
    assert fd.integration_error_max <= TOL
    # one closed dual face per free vertex of degree >= 3 (a free degree-2 corner has a flat 2-gon)
    assert sorted(fd.face_form_vertex.tolist()) == np.flatnonzero(~fixed & (mesh.vertex_degree >= 3)).tolist()
    # drawn dual faces: consecutive vertices are joined by the dual edges of the free vertex's edges
    lengths = {}
    for r, k in enumerate(fd.form_edge.tolist()):
        lengths.setdefault(k, []).append(fd.horizontal_force[r])
    for i, face in zip(fd.face_form_vertex.tolist(), fd.faces):
        ring = fd.vertices[face]
        sides = np.linalg.norm(np.roll(ring, -1, axis=0) - ring, axis=1)
        at_i = np.flatnonzero((mesh.edges == i).any(axis=1))
        expect = np.sort(w[at_i] * np.linalg.norm(x[mesh.edges[at_i, 1], :2] - x[mesh.edges[at_i, 0], :2], axis=1))
        np.testing.assert_allclose(np.sort(sides), expect, rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("name,expect_cuts", [("grid", False), ("hole_free", False), ("free_edges", False),
                                              ("hole_fixed", True), ("column", True),
                                              ("one_support_column", True)])
def test_cuts_exactly_where_the_plan_is_multiply_connected(name, expect_cuts):
    mesh, x, w, fixed = case(name)
    fd = force_diagram(mesh, x, w, fixed)
    assert (len(fd.cut_edges) > 0) == expect_cuts
    if expect_cuts:
        # the cut dual edges do not close the fans of the supports: their ends are cut copies
        assert fd.edge_is_cut.any()
        assert np.all(fd.vertex_kind[fd.edges[fd.edge_is_cut, 1]] == 2)


def test_column_reaction_is_the_cut_mismatch():
    mesh, x, w, fixed = case("column")
    fd = force_diagram(mesh, x, w, fixed)
    interior_sup = np.flatnonzero(fixed & ~mesh.boundary_vertex_mask)
    assert np.linalg.norm(fd.reactions_h[interior_sup], axis=1).min() > 1e-3
    # one cut path per column, each reaching the supported boundary
    assert len(fd.cut_edges) >= len(interior_sup)


def test_regular_grid_uniform_density_has_a_regular_grid_dual():
    nx, ny, h, wv = 5, 4, 1.5, 2.5
    mesh = grid(nx, ny, h)
    fixed = boundary_fixed(mesh)
    w = np.where(active_edge_mask(mesh.edges, fixed), wv, 0.0)
    x = equilibrate(mesh, w, fixed)
    np.testing.assert_allclose(x, mesh.vertices, atol=1e-12)  # a uniform grid is already in equilibrium
    fd = force_diagram(mesh, x, w, fixed)
    d = fd.vertices[:mesh.n_faces].reshape(ny, nx, 2)  # faces are row-major (col fastest)
    dx = d[:, 1:] - d[:, :-1]
    dy = d[1:, :] - d[:-1, :]
    np.testing.assert_allclose(np.abs(dx[..., 0]), wv * h, rtol=1e-12)
    np.testing.assert_allclose(dx[..., 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.abs(dy[..., 1]), wv * h, rtol=1e-12)
    np.testing.assert_allclose(dy[..., 0], 0.0, atol=1e-12)
    assert fd.dual_closure_max <= 1e-12


def test_parallel_convention_is_parallel():
    mesh, x, w, fixed = case("honeycomb")
    fd = force_diagram(mesh, x, w, fixed, convention="parallel")
    e = mesh.edges[fd.form_edge]
    t = x[e[:, 1], :2] - x[e[:, 0], :2]
    g = fd.edge_vectors
    cross = np.abs(g[:, 0] * t[:, 1] - g[:, 1] * t[:, 0]) / (np.linalg.norm(g, axis=1) * np.linalg.norm(t, axis=1))
    assert cross.max() <= TOL
    assert fd.dual_closure_max <= TOL


def test_non_equilibrium_input_fails_the_closure_check():
    mesh, x, w, fixed = case("grid")
    free = np.flatnonzero(~fixed)
    y = x.copy()
    y[free[len(free) // 2], :2] += [0.05, -0.03]
    fd = force_diagram(mesh, y, w, fixed)
    assert fd.dual_closure_max > 1e-6
    assert fd.integration_error_max > 1e-6


def test_inactive_edge_weights_are_ignored():
    mesh, x, w, fixed = case("grid")
    w2 = w.copy()
    w2[~active_edge_mask(mesh.edges, fixed)] = 7.0
    a = force_diagram(mesh, x, w, fixed)
    b = force_diagram(mesh, x, w2, fixed)
    np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-12)


def test_rigid_motion_rotates_the_diagram():
    mesh, x, w, fixed = case("honeycomb")
    th = 0.7
    R = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]])
    a = force_diagram(mesh, x, w, fixed)
    b = force_diagram(mesh, x @ R.T + [3.0, -2.0, 1.0], w, fixed)
    np.testing.assert_allclose(b.edge_vectors, a.edge_vectors @ R[:2, :2].T, atol=1e-10)


def test_bad_input_raises():
    mesh, x, w, fixed = case("grid")
    with pytest.raises(OptionError, match="convention"):
        force_diagram(mesh, x, w, fixed, convention="sideways")
    with pytest.raises(FormfindInputError, match="weights must have shape"):
        force_diagram(mesh, x, w[:-1], fixed)
    with pytest.raises(SupportError, match="fixed"):
        force_diagram(mesh, x, w, fixed[:-1])
    bad = w.copy()
    bad[0] = np.nan
    with pytest.raises(FormfindInputError, match="not finite"):
        force_diagram(mesh, x, bad, fixed)


# ------------------------------------------------------------------------------------------------ Airy
@pytest.mark.parametrize("name", CASES)
def test_airy_lift_is_continuous_convex_and_jumps_by_the_dual_edges(name):
    mesh, x, w, fixed = case(name)
    lift = airy_lift(mesh, x, w, fixed)
    assert isinstance(lift, AiryLift)
    assert lift.continuity_error_max <= TOL
    e = mesh.edges
    ef = mesh.edge_faces
    both = (ef[:, 0] >= 0) & (ef[:, 1] >= 0)
    uncut = both & ~np.isin(np.arange(mesh.n_edges), lift.cut_edges)
    # gradient jumps equal w J (p_j - p_i) (orientation s: counter-clockwise faces here)
    assert lift.orientation == 1
    g = w[:, None] * rotate_j(x[e[:, 1], :2] - x[e[:, 0], :2])
    scale = np.linalg.norm(g, axis=1).max()
    assert np.abs(lift.jumps[uncut] - g[uncut]).max() <= TOL * scale
    # convex creases: positive where w > 0, and each neighbour's plane lies below the face at its centroid
    pos = uncut & (w > 0)
    assert np.all(lift.creases[pos] > 0)
    cen = np.array([x[f, :2].mean(axis=0) for f in mesh.faces])
    L, R = ef[pos, 0], ef[pos, 1]
    phi = lambda f, q: np.einsum("ij,ij->i", lift.gradients[f], q) + lift.offsets[f]
    if mesh.face_plan_areas(x).min() > 0:  # a flipped plan (supports all inside) is not a convex lift
        assert np.all(phi(L, cen[R]) < phi(R, cen[R]))
        assert np.all(phi(R, cen[L]) < phi(L, cen[L]))
    # heights continuous across uncut edges: both faces give the same heights at the edge ends
    for col in (0, 1):
        q = x[e[uncut, col], :2]
        np.testing.assert_allclose(phi(ef[uncut, 0], q), phi(ef[uncut, 1], q),
                                   atol=TOL * (np.abs(lift.vertices[:, 2]).max() + 1))


def test_airy_lift_duplicates_vertices_along_cuts_only():
    mesh, x, w, fixed = case("column")
    lift = airy_lift(mesh, x, w, fixed)
    assert lift.multivalued
    assert len(lift.vertices) > mesh.n_vertices
    dup = np.bincount(lift.vertex_source, minlength=mesh.n_vertices)
    on_cut = np.zeros(mesh.n_vertices, dtype=bool)
    on_cut[mesh.edges[lift.cut_edges].ravel()] = True
    assert np.all(on_cut[dup > 1])
    mesh2, x2, w2, fixed2 = case("hole_free")
    lift2 = airy_lift(mesh2, x2, w2, fixed2)
    assert not lift2.multivalued and len(lift2.vertices) == mesh2.n_vertices


# ------------------------------------------------------------------------------------------------ files
def read_obj(path):
    v, f, l = [], [], []
    for line in open(path):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        if parts[0] == "v":
            v.append([float(a) for a in parts[1:]])
        elif parts[0] == "f":
            f.append([int(a) - 1 for a in parts[1:]])
        elif parts[0] == "l":
            l.append([int(a) - 1 for a in parts[1:]])
    return np.array(v), f, np.array(l, dtype=int).reshape(-1, 2)


@pytest.mark.parametrize("name", ["grid_lifted", "column"])
def test_write_diagrams_round_trips(tmp_path, name):
    mesh, x, w, fixed = case(name)
    closure = write_diagrams(tmp_path, mesh, x, w, fixed)
    fd = force_diagram(mesh, x, w, fixed)
    lift = airy_lift(mesh, x, w, fixed)
    assert closure == fd.dual_closure_max <= TOL
    for fn in ("force_diagram.obj", "force_diagram.svg", "diagrams.json", "airy.obj", "force_diagram.vtp"):
        assert (tmp_path / fn).is_file(), fn
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp files left

    rec = json.loads((tmp_path / "diagrams.json").read_text())
    np.testing.assert_array_equal(np.array(rec["force"]["vertices"]), fd.vertices)
    np.testing.assert_array_equal(np.array(rec["force"]["edges"]), fd.edges)
    np.testing.assert_array_equal(np.array(rec["edges"]["form_edge"]), fd.form_edge)
    np.testing.assert_array_equal(np.array(rec["edges"]["force_density"]), fd.force_density)
    np.testing.assert_array_equal(np.array(rec["edges"]["horizontal_force"]), fd.horizontal_force)
    np.testing.assert_array_equal(np.array(rec["edges"]["axial_force"]), fd.axial_force)
    np.testing.assert_array_equal(np.array(rec["form"]["vertices"]), x[:, :2])
    np.testing.assert_array_equal(np.array(rec["form"]["edges"]), mesh.edges)
    assert rec["cut_edges"] == fd.cut_edges.tolist()
    np.testing.assert_array_equal(np.array(rec["airy"]["vertices"]), lift.vertices)

    v, faces, lines = read_obj(tmp_path / "force_diagram.obj")
    np.testing.assert_array_equal(v[:, :2], fd.vertices)
    np.testing.assert_array_equal(lines, fd.edges)
    assert [list(f) for f in fd.faces] == faces

    v, faces, _ = read_obj(tmp_path / "airy.obj")
    np.testing.assert_array_equal(v, lift.vertices)
    assert [list(f) for f in lift.faces] == faces

    import pyvista as pv
    poly = pv.read(tmp_path / "force_diagram.vtp")
    assert poly.n_cells == len(fd.edges)
    np.testing.assert_array_equal(poly.cell_data["form_edge"], fd.form_edge)
    np.testing.assert_allclose(poly.cell_data["horizontal_force"], fd.horizontal_force, rtol=1e-15)

    svg = (tmp_path / "force_diagram.svg").read_text()
    assert svg.startswith("<svg") and svg.rstrip().endswith("</svg>")
    assert svg.count("<line") >= 2 * len(fd.edges)
    import xml.etree.ElementTree as ET
    ET.fromstring(svg)  # well-formed


def test_airy_obj_scales_phi(tmp_path):
    """``write_airy_obj(z_scale=s)`` writes z = s * phi (the header says so) and the plan as it is, floats read
    back bit for bit; ``force_diagram.obj``'s vertices have z = 0."""
    from formfind.dual import write_airy_obj, write_force_diagram_obj
    mesh, x, w, fixed = case("grid_lifted")
    lift = airy_lift(mesh, x, w, fixed)
    write_airy_obj(tmp_path / "a.obj", lift, z_scale=0.37)
    v, faces, _ = read_obj(tmp_path / "a.obj")
    np.testing.assert_array_equal(v[:, :2], lift.vertices[:, :2])
    np.testing.assert_array_equal(v[:, 2], 0.37 * lift.vertices[:, 2])
    assert [list(f) for f in lift.faces] == faces
    assert "times 0.37" in (tmp_path / "a.obj").read_text().splitlines()[0]
    fd = force_diagram(mesh, x, w, fixed)
    write_force_diagram_obj(tmp_path / "f.obj", fd)
    v, _, _ = read_obj(tmp_path / "f.obj")
    assert v.shape == (len(fd.vertices), 3) and not v[:, 2].any()


def _panel_lines_by_loop(segs, values, vmax, ox, dashed, box=(560.0, 470.0)):
    """The SVG panel's edge elements as the first implementation wrote them, one edge at a time: the reference
    for the vectorised writer (same scale, same colour ramp with Python's round, same formatting)."""
    import math
    ramp = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=float)

    def colour(u):
        u = min(max(u, 0.0), 1.0) * (len(ramp) - 1)
        k = min(int(u), len(ramp) - 2)
        c = ramp[k] + (u - k) * (ramp[k + 1] - ramp[k])
        return "#%02x%02x%02x" % tuple(int(round(v)) for v in c)

    pts = segs.reshape(-1, 2)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    ext = hi - lo
    k = min(box[0] / ext[0] if ext[0] > 0 else math.inf, box[1] / ext[1] if ext[1] > 0 else math.inf)
    if not math.isfinite(k):
        k = 1.0
    cx, cy = ox + 20 + 0.5 * (box[0] - k * (hi[0] - lo[0])), 60 + 0.5 * (box[1] - k * (hi[1] - lo[1]))
    out = []
    for r in np.argsort(values, kind="stable").tolist():
        (x1, y1), (x2, y2) = [(cx + k * (q[0] - lo[0]), cy + k * (hi[1] - q[1])) for q in segs[r]]
        u = values[r] / vmax if vmax > 0 else 0.0
        dash = ' stroke-dasharray="4 3"' if dashed[r] else ""
        out.append(f'<line x1="{x1:.2f}" y1="{y1:.2f}" x2="{x2:.2f}" y2="{y2:.2f}" stroke="{colour(u)}" '
                   f'stroke-width="{0.5 + 4.5 * u:.2f}"{dash}/>')
    return out


@pytest.mark.parametrize("seed", range(4))
def test_svg_panel_writes_what_the_edge_loop_wrote(seed):
    """The force diagram SVG's edges, formatted in one pass over all of them, are byte for byte the elements
    the edge-by-edge loop wrote: ties in force (stable order), forces at ramp stops (u = 0.25: half-even
    rounding of the channels), zero forces (vmax 0), dashed cut edges, a degenerate (vertical) extent."""
    from formfind.dual import _panel
    rng = np.random.default_rng(seed)
    m = 300
    segs = rng.normal(size=(m, 2, 2)) * 10.0 ** rng.uniform(-3, 3)
    if seed == 3:
        segs[:, :, 0] = 1.5   # no horizontal extent
    values = np.round(rng.uniform(0, 4, m), 1 if seed == 1 else 12)   # seed 1: many ties and ramp stops
    if seed == 2:
        values[:] = 0.0
    vmax = float(values.max())
    dashed = rng.random(m) < 0.2
    ox = 600.0 * (seed % 2)
    got = [line for chunk in _panel(segs, values, vmax, ox, "t", "m", dashed) for line in chunk.split("\n")
           if line.startswith("<line") and "stroke-linecap" not in line and 'stroke="black"' not in line]
    assert got == _panel_lines_by_loop(segs, values, vmax, ox, dashed)


def test_write_diagrams_forces_travel_with_the_edges(tmp_path):
    mesh, x, w, fixed = case("grid_lifted")
    forces = np.arange(mesh.n_edges, dtype=float) + 0.5
    write_diagrams(tmp_path, mesh, x, w, fixed, forces=forces)
    rec = json.loads((tmp_path / "diagrams.json").read_text())
    fe = np.array(rec["edges"]["form_edge"])
    np.testing.assert_array_equal(np.array(rec["edges"]["axial_force"]), forces[fe])


def test_axial_force_default_is_w_times_3d_length():
    mesh, x, w, fixed = case("grid_lifted")
    fd = force_diagram(mesh, x, w, fixed)
    e = mesh.edges[fd.form_edge]
    np.testing.assert_allclose(fd.axial_force, w[fd.form_edge] * np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1))
    assert np.all(fd.axial_force >= fd.horizontal_force)


def test_compas_json_follows_the_mesh_schema(tmp_path):
    mesh, x, w, fixed = case("column")
    fd = force_diagram(mesh, x, w, fixed)
    form = compas_form_diagram_data(mesh, x, w, fixed, loads=np.ones(mesh.n_vertices))
    force = compas_force_diagram_data(fd)
    required = {"attributes", "default_vertex_attributes", "default_edge_attributes", "default_face_attributes",
                "vertex", "face", "facedata", "edgedata", "max_vertex", "max_face"}
    for doc, dtype in ((form, "compas_tna.diagrams/FormDiagram"), (force, "compas_tna.diagrams/ForceDiagram")):
        assert doc["dtype"] == dtype
        assert required <= set(doc["data"])
        data = doc["data"]
        assert all(k.isdigit() for k in data["vertex"]) and all(k.isdigit() for k in data["face"])
        for key in data["edgedata"]:
            u, v = (int(a) for a in key.strip("()").split(", "))
            assert u < v and key == f"({u}, {v})"
        assert all(len(f) >= 3 and all(str(i) in data["vertex"] for i in f) for f in data["face"].values())
    i, j = mesh.edges[0]
    assert form["data"]["edgedata"][f"({i}, {j})"]["q"] == w[0]
    assert len(form["data"]["face"]) == mesh.n_faces
    path = write_compas_json(tmp_path / "form.json", form)
    assert json.loads(path.read_text()) == form


def test_clockwise_faces_give_the_same_diagram_and_convex_creases():
    mesh, x, w, fixed = case("hole_fixed")
    rev = PolygonMesh.from_faces(x, [f[::-1] for f in mesh.faces])
    assert np.array_equal(rev.edges, mesh.edges)
    a = force_diagram(mesh, x, w, fixed)
    b = force_diagram(rev, x, w, fixed)
    assert (a.orientation, b.orientation) == (1, -1)
    assert b.dual_closure_max <= TOL and b.integration_error_max <= TOL
    np.testing.assert_allclose(np.sort(b.horizontal_force), np.sort(a.horizontal_force), rtol=1e-12)
    lift = airy_lift(rev, x, w, fixed)
    both = (rev.edge_faces >= 0).all(axis=1) & ~np.isin(np.arange(rev.n_edges), lift.cut_edges) & (w > 0)
    assert np.all(lift.creases[both] > 0) and lift.continuity_error_max <= TOL


def test_faceless_line_edges_have_no_dual_edge_and_show_as_open_faces():
    base, x, w, fixed = case("grid")
    free = np.flatnonzero(~fixed)
    i = int(free[0])
    j = int(np.flatnonzero(fixed)[-1])
    mesh = PolygonMesh.from_faces(x, base.faces, lines=[[i, j]])
    k = int(np.flatnonzero((mesh.edges == sorted([i, j])).all(axis=1))[0])
    w2 = np.insert(w, k, 0.0)  # a line with zero force keeps the equilibrium
    fd = force_diagram(mesh, x, w2, fixed)
    assert k not in fd.form_edge.tolist()
    assert i not in fd.face_form_vertex.tolist()  # its dual edges do not go all the way round
    assert fd.dual_closure_max <= TOL
    w2[k] = 1.0  # a loaded line breaks the closure of i's dual face
    assert force_diagram(mesh, x, w2, fixed).closure_gaps[i] > 1e-3
