"""Tests of formfind.formats: every format round-trips its numbers; designers' sources (COMPAS JSON, Rhino .3dm,
DXF) written with their own libraries read back; units; typed errors for missing libraries and bad files."""
from __future__ import annotations

import json
import sys
import warnings

import numpy as np
import pytest

from formfind import formats as F
from formfind.dual import compas_form_diagram_data, write_compas_json
from formfind.errors import FileFormatError, FormfindWarning, MeshError, OptionError
from formfind.mesh import PolygonMesh


# ---------------------------------------------------------------------------------------------------- fixtures
def polygon_mesh(lines: bool = False) -> PolygonMesh:
    """Triangles, quads and hexagons (one non-convex), full 17-digit coordinates, optional face-less lines."""
    plan = np.array([[0, 0], [1, 0], [2, 0], [3, -0.3], [4, 0],
                     [0, 1], [1, 1], [2, 1], [3, 1.3], [4, 1],
                     [0, 2], [1, 1.5], [2, 2], [3, 2], [4, 2]], dtype=float)
    rng = np.random.default_rng(11)
    v = np.column_stack([plan * np.pi / 3 + rng.normal(0, 1e-3, plan.shape), rng.uniform(0.1, 0.9, len(plan))])
    faces = [[0, 1, 6, 5], [1, 2, 7], [1, 7, 6], [2, 3, 4, 9, 8, 7], [5, 6, 7, 12, 11, 10],
             [7, 8, 13, 12], [8, 9, 14, 13]]
    ln = None
    if lines:
        v = np.vstack([v, [[5.1, 2.2, 0.3], [6.3, 2.9, 1.0 / 3.0]]])
        ln = [[14, 15], [15, 16]]
    return PolygonMesh.from_faces(v, faces, lines=ln)


def tri_mesh() -> PolygonMesh:
    rng = np.random.default_rng(3)
    x, y = np.meshgrid(np.linspace(0, 1, 4), np.linspace(0, 1, 4))
    v = np.column_stack([x.ravel(), y.ravel(), rng.uniform(0, 0.3, 16)]) * np.e
    tris = []
    for j in range(3):
        for i in range(3):
            a = 4 * j + i
            tris += [[a, a + 1, a + 5], [a, a + 5, a + 4]]
    return PolygonMesh.from_faces(v, tris)


def canon_lines(lines) -> list:
    return sorted(map(tuple, np.sort(np.asarray(lines), axis=1).tolist()))


def assert_same(a: PolygonMesh, b: PolygonMesh, lines: bool = True):
    assert a.vertices.shape == b.vertices.shape
    assert a.vertices.tobytes() == b.vertices.tobytes()  # bit for bit
    assert [f.tolist() for f in a.faces] == [f.tolist() for f in b.faces]
    if lines:
        assert canon_lines(a.lines) == canon_lines(b.lines)


def face_coordinate_set(m: PolygonMesh) -> set:
    """Faces as tuples of corner coordinates, rotated to start at their smallest corner (order-free)."""
    out = set()
    for f in m.faces:
        pts = [tuple(m.vertices[i].tolist()) for i in f]
        k = pts.index(min(pts))
        out.add(tuple(pts[k:] + pts[:k]))
    return out


# ---------------------------------------------------------------------------------------------------- round trips
@pytest.mark.parametrize("suffix", [".obj", ".off", ".ply", ".vtp", ".vtk", ".vtu", ".dxf"])
def test_polygons_and_lines_round_trip_exactly(tmp_path, suffix):
    m = polygon_mesh(lines=True)
    p = F.write_any(tmp_path / f"m{suffix}", m)
    back = F.read_any(p)
    assert_same(m, back)
    assert not list(tmp_path.glob(".*")), "temporary files left behind"


def test_compas_json_round_trip(tmp_path):
    m = polygon_mesh()
    back = F.read_mesh_file(F.write_any(tmp_path / "m.json", m))
    assert back.format == "compas"
    assert_same(m, back.mesh)
    assert back.supports is None and back.loads is None and back.force_densities is None


def test_3dm_round_trip_numbers(tmp_path):
    m = polygon_mesh(lines=True)
    with pytest.warns(FormfindWarning, match="fan-triangulated"):
        p = F.write_any(tmp_path / "m.3dm", m)
    r = F.read_mesh_file(p)
    assert r.format == "3dm" and r.declared_units == "m" and r.units == "m"
    assert r.mesh.vertices.tobytes() == m.vertices.tobytes()  # double-precision vertices, order kept
    assert canon_lines(r.mesh.lines) == canon_lines(m.lines)
    # the hexagons became 4 triangles each; triangles and quads are kept as they are
    assert r.mesh.n_faces == 5 + 2 * 4
    assert [f.tolist() for f in r.mesh.faces[:5]] == [f.tolist() for f in m.faces if len(f) <= 4]


def test_stl_round_trip_numbers(tmp_path):
    m = tri_mesh()
    back = F.read_mesh_file(F.write_any(tmp_path / "m.stl", m))
    assert back.format == "stl"
    assert back.mesh.n_vertices == m.n_vertices and back.mesh.n_faces == m.n_faces
    assert face_coordinate_set(back.mesh) == face_coordinate_set(m)  # exact coordinates, same triangles
    # polygons are fan-triangulated: every vertex and the total area survive
    pm = polygon_mesh()
    tri = F.read_any(F.write_any(tmp_path / "p.stl", pm))
    assert sorted(map(tuple, tri.vertices.tolist())) == sorted(map(tuple, pm.vertices.tolist()))
    assert tri.n_faces == int(np.sum(pm.face_degrees - 2))
    assert np.isclose(tri.face_plan_areas().sum(), pm.face_plan_areas().sum(), rtol=1e-12)


def test_binary_stl_from_meshio_reads(tmp_path):
    meshio = pytest.importorskip("meshio")
    m = tri_mesh()
    p = tmp_path / "b.stl"
    meshio.write(str(p), meshio.Mesh(m.vertices, [("triangle", np.vstack(m.faces))]), binary=True)
    with pytest.warns(FormfindWarning, match="give --units m;"):
        back = F.read_any(p, units="mm")
    assert back.n_faces == m.n_faces
    np.testing.assert_allclose(np.sort(back.vertices, axis=0), np.sort(m.vertices * 1e-3, axis=0), rtol=1e-6)


def test_result_vertices_written_with_input_faces(tmp_path):
    m = polygon_mesh()
    x = m.vertices + np.array([0.0, 0.0, 0.25])
    back = F.read_any(F.write_any(tmp_path / "r.vtp", m, vertices=x))
    assert back.vertices.tobytes() == x.tobytes()


# ---------------------------------------------------------------------------------------------------- units
@pytest.mark.parametrize("suffix", [".obj", ".vtp", ".stl", ".json"])
def test_units_scale_once(tmp_path, suffix):
    m = tri_mesh()
    p = F.write_any(tmp_path / f"m{suffix}", m)
    with pytest.warns(FormfindWarning, match="give --units m;"):   # a 2.7 m mesh read in mm is 2.7 mm across
        mm = F.read_mesh_file(p, units="mm")
    m1 = F.read_mesh_file(p)
    assert mm.units == "mm" and m1.units == "m"
    np.testing.assert_allclose(mm.mesh.vertices, m1.mesh.vertices * 1e-3, rtol=1e-15)


def test_unknown_units_is_option_error(tmp_path):
    p = F.write_any(tmp_path / "m.vtp", tri_mesh())
    with pytest.raises(OptionError, match="mm, cm or m"):
        F.read_any(p, units="inch")


# ---------------------------------------------------------------------------------------------------- Rhino
def test_3dm_written_by_rhino3dm(tmp_path):
    rhino3dm = pytest.importorskip("rhino3dm")
    model = rhino3dm.File3dm()
    model.Settings.ModelUnitSystem = rhino3dm.UnitSystem.Millimeters
    pts = np.array([[0, 0, 0], [1000, 0, 100], [1000, 1000, 250.125], [0, 1000, 100], [2000, 500, 1 / 3]])
    mesh = rhino3dm.Mesh()
    for p in pts.tolist():
        mesh.Vertices.AddPoint3d(*p)
    mesh.Vertices.UseDoublePrecisionVertices = True
    mesh.Faces.AddFace(0, 1, 2, 3)
    mesh.Faces.AddFace(1, 4, 2)
    model.Objects.AddMesh(mesh)
    # a second mesh object sharing the edge 1-4 (welded), and a line curve (a line edge)
    other = rhino3dm.Mesh()
    for p in [[1000, 0, 100], [2000, -500, 0], [2000, 500, 1 / 3]]:
        other.Vertices.AddPoint3d(*p)
    other.Vertices.UseDoublePrecisionVertices = True
    other.Faces.AddFace(0, 1, 2)
    model.Objects.AddMesh(other)
    model.Objects.AddLine(rhino3dm.Point3d(2000, 500, 1 / 3), rhino3dm.Point3d(3000, 500, 0))
    path = tmp_path / "model.3dm"
    assert model.Write(str(path), 7)

    r = F.read_mesh_file(path)  # the model's millimetres
    assert r.declared_units == "mm" and r.units == "mm"
    expected = np.vstack([pts, [[2000, -500, 0], [3000, 500, 0]]]) * 1e-3
    np.testing.assert_array_equal(r.mesh.vertices, expected)
    assert [f.tolist() for f in r.mesh.faces] == [[0, 1, 2, 3], [1, 4, 2], [1, 5, 4]]
    assert canon_lines(r.mesh.lines) == [(4, 6)]
    with pytest.warns(FormfindWarning, match="declares its lengths in mm"), \
            pytest.warns(FormfindWarning, match="spans 3000 m in plan read in m"):
        r_m = F.read_mesh_file(path, units="m")
    np.testing.assert_array_equal(r_m.mesh.vertices, expected * 1e3)


def test_3dm_without_meshes_is_named(tmp_path):
    rhino3dm = pytest.importorskip("rhino3dm")
    model = rhino3dm.File3dm()
    model.Objects.AddPoint(rhino3dm.Point3d(0, 0, 0))
    path = tmp_path / "points.3dm"
    model.Write(str(path), 7)
    with pytest.raises(FileFormatError, match="no mesh"):
        F.read_any(path)


def test_not_a_3dm_file(tmp_path):
    pytest.importorskip("rhino3dm")
    p = tmp_path / "bad.3dm"
    p.write_bytes(b"this is not a rhino file at all")
    with pytest.raises(FileFormatError, match="bad.3dm.*rhino3dm cannot read"):
        F.read_any(p)


# ---------------------------------------------------------------------------------------------------- DXF
def test_dxf_written_by_ezdxf(tmp_path):
    ezdxf = pytest.importorskip("ezdxf")
    doc = ezdxf.new("R2010")
    doc.units = 4  # mm
    msp = doc.modelspace()
    # polyface mesh: a quad and a triangle sharing an edge
    pf = msp.add_polyface()
    pf.append_face([(0, 0, 0), (1000, 0, 0), (1000, 1000, 500), (0, 1000, 0)])
    pf.append_face([(1000, 0, 0), (2000, 0, 0), (1000, 1000, 500)])
    pf.optimize()
    # a 3DFACE triangle (4th corner = 3rd) and a quad sharing vertices with the polyface
    msp.add_3dface([(2000, 0, 0), (2000, 1000, 1 / 3), (1000, 1000, 500)])
    msp.add_3dface([(0, 1000, 0), (1000, 1000, 500), (1000, 2000, 0), (0, 2000, 0)])
    # a MESH with a pentagon
    m = msp.add_mesh()
    with m.edit_data() as d:
        d.vertices = [(1000, 1000, 500), (2000, 1000, 1 / 3), (2500, 1500, 0), (2000, 2000, 0), (1000, 2000, 0)]
        d.faces = [(0, 1, 2, 3, 4)]
    # lines: a LINE and an LWPOLYLINE at elevation 0 (two segments)
    msp.add_line((2500, 1500, 0), (3500, 1500, 0))
    msp.add_lwpolyline([(3500, 1500), (4500, 1500), (4500, 2500)])
    path = tmp_path / "drawing.dxf"
    doc.saveas(path)

    r = F.read_mesh_file(path)
    assert r.declared_units == "mm" and r.units == "mm"
    mesh = r.mesh
    assert mesh.n_faces == 5
    assert sorted(mesh.face_degrees.tolist()) == [3, 3, 4, 4, 5]
    assert mesh.n_vertices == 13  # welded across entities (5 polyface, 3 more faces add 5, lines add 3)
    assert len(mesh.lines) == 3
    assert face_coordinate_set(mesh) >= {((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 1.0, 0.5), (0.0, 1.0, 0.0))}
    assert (1 / 3) * 1e-3 in mesh.vertices[:, 2].tolist()  # full precision through the DXF text
    # the polygon-mesh POLYLINE (M x N grid of quads)
    doc2 = ezdxf.new("R2010")
    g = doc2.modelspace().add_polymesh(size=(3, 4))
    for i in range(3):
        for j in range(4):
            g.set_mesh_vertex((i, j), (float(i), float(j), 0.1 * i * j))
    p2 = tmp_path / "grid.dxf"
    doc2.saveas(p2)
    grid = F.read_mesh_file(p2)
    assert grid.declared_units is None or grid.declared_units == "m"
    assert grid.mesh.n_faces == 2 * 3 and grid.mesh.n_vertices == 12
    assert set(np.unique(grid.mesh.face_degrees).tolist()) == {4}


def test_dxf_without_geometry_is_named(tmp_path):
    ezdxf = pytest.importorskip("ezdxf")
    doc = ezdxf.new("R2010")
    doc.modelspace().add_text("hello")
    p = tmp_path / "text.dxf"
    doc.saveas(p)
    with pytest.raises(FileFormatError, match="text.dxf.*no MESH"):
        F.read_any(p)


# ---------------------------------------------------------------------------------------------------- COMPAS
def test_compas_form_diagram_is_read_back(tmp_path):
    """The inverse of formfind.dual.compas_form_diagram_data: geometry, supports, loads and q."""
    m = polygon_mesh()
    rng = np.random.default_rng(5)
    fixed = m.boundary_vertex_mask & (np.arange(m.n_vertices) % 2 == 0)
    w = rng.uniform(0.5, 2.0, m.n_edges)
    loads = rng.uniform(0.1, 1.0, m.n_vertices)
    doc = compas_form_diagram_data(m, m.vertices, w, fixed, loads=loads)
    p = write_compas_json(tmp_path / "form.json", doc)
    r = F.read_mesh_file(p)
    assert_same(m, r.mesh)
    np.testing.assert_array_equal(r.supports, np.flatnonzero(fixed))
    np.testing.assert_array_equal(r.loads, loads)
    both_fixed = fixed[m.edges[:, 0]] & fixed[m.edges[:, 1]]
    np.testing.assert_array_equal(r.force_densities, np.where(both_fixed, 0.0, w))
    # in millimetres the force densities (kN/m) scale by 1000, loads (kN) not at all
    with pytest.warns(FormfindWarning, match="give --units m;"):
        r_mm = F.read_mesh_file(p, units="mm")
    np.testing.assert_allclose(r_mm.force_densities, r.force_densities * 1e3)
    np.testing.assert_array_equal(r_mm.loads, loads)


def test_compas_library_mesh_json(tmp_path):
    compas_ds = pytest.importorskip("compas.datastructures")
    mesh = compas_ds.Mesh.from_vertices_and_faces([[0, 0, 0], [1, 0, 0], [1, 1, 0.5], [0, 1, 0], [2, 0.5, 0.25]],
                                                   [[0, 1, 2, 3], [1, 4, 2]])
    mesh.edge_attribute((0, 1), "q", 2.5)
    p = tmp_path / "compas_mesh.json"
    mesh.to_json(str(p))
    r = F.read_mesh_file(p)
    assert [f.tolist() for f in r.mesh.faces] == [[0, 1, 2, 3], [1, 4, 2]]
    np.testing.assert_array_equal(r.mesh.vertices[2], [1, 1, 0.5])
    k = int(np.flatnonzero((r.mesh.edges == [0, 1]).all(axis=1))[0])
    assert r.force_densities[k] == 2.5 and np.isnan(np.delete(r.force_densities, k)).all()
    # and our own COMPAS mesh JSON opens in COMPAS
    ours = F.write_any(tmp_path / "ours.json", polygon_mesh())
    back = compas_ds.Mesh.from_json(str(ours))
    assert back.number_of_faces() == 7 and back.number_of_vertices() == 15


def test_compas_1_layout(tmp_path):
    doc = {"dtype": "compas.datastructures/Mesh",
           "value": {"dva": {"x": 0.0, "y": 0.0, "z": 0.0}, "dea": {"q": 1.0},
                     "vertex": {"10": {"x": 0, "y": 0}, "11": {"x": 1, "y": 0}, "12": {"x": 1, "y": 1, "z": 1},
                                "13": {"x": 0, "y": 1}},
                     "face": {"0": [10, 11, 12, 13]}, "edgedata": {"10-11": {"q": 3.0}}}}
    p = tmp_path / "c1.json"
    p.write_text(json.dumps(doc))
    r = F.read_mesh_file(p)
    assert r.mesh.faces[0].tolist() == [0, 1, 2, 3]
    assert r.extra["vertex_keys"].tolist() == [10, 11, 12, 13]
    assert sorted(r.force_densities.tolist()) == [1.0, 1.0, 1.0, 3.0]


@pytest.mark.parametrize("content,match", [
    ("{not json", "not a JSON document"),
    ("[1, 2]", "not a COMPAS mesh document"),
    ('{"data": {"vertex": {}}}', "no 'vertex' and 'face'"),
    ('{"data": {"vertex": {"0": {"x": 0}, "1": {"x": 1}, "2": {"y": 1}}, "face": {"0": [0, 1, 7]}}}',
     "face 0 names vertex key 7"),
    ('{"data": {"vertex": {"0": {"x": "a"}}, "face": {}}}', "not a number"),
])
def test_compas_bad_documents(tmp_path, content, match):
    p = tmp_path / "bad.json"
    p.write_text(content)
    with pytest.raises(FileFormatError, match=match):
        F.read_any(p)


# ---------------------------------------------------------------------------------------------------- VTK data
def test_network_vtp_of_a_result_folder_carries_supports_loads_and_force_densities(tmp_path):
    from formfind.output import write_result_folder
    from formfind.structures import load_structure
    from formfind.thrust import ThrustNetwork, form_find

    res = form_find(ThrustNetwork.from_structure(load_structure("pavilion-vault", size=100)), tol=1e-6)
    write_result_folder(res, tmp_path / "out", pictures=False, diagrams=False, command="test")
    r = F.read_mesh_file(tmp_path / "out" / "network.vtp")
    assert r.mesh.n_faces == 0 and r.mesh.n_edges == res.mesh.n_edges
    np.testing.assert_array_equal(r.mesh.vertices, res.vertices)
    np.testing.assert_array_equal(r.mesh.edges, res.edges)
    np.testing.assert_array_equal(r.supports, res.supports)
    np.testing.assert_array_equal(r.loads, res.loads)
    np.testing.assert_array_equal(r.force_densities, res.weights)


def test_vtu_volume_cells_are_refused(tmp_path):
    pv = pytest.importorskip("pyvista")
    grid = pv.ImageData(dimensions=(3, 3, 3)).cast_to_unstructured_grid()
    p = tmp_path / "vol.vtu"
    grid.save(str(p))
    with pytest.raises(FileFormatError, match="extract the surface"):
        F.read_any(p)


def test_vtk_polyline_becomes_segments(tmp_path):
    pv = pytest.importorskip("pyvista")
    pts = np.array([[0, 0, 0], [1, 0, 0.5], [2, 0, 0.25], [3, 0, 0.0]])
    poly = pv.PolyData(pts, lines=np.array([4, 0, 1, 2, 3]))
    p = tmp_path / "chain.vtp"
    poly.save(str(p))
    m = F.read_any(p)
    assert m.lines.tolist() == [[0, 1], [1, 2], [2, 3]]


# ---------------------------------------------------------------------------------------------------- errors
def test_unknown_suffix(tmp_path):
    p = tmp_path / "m.xyz123"
    p.write_text("1 2 3\n")
    with pytest.raises(FileFormatError, match="unknown mesh file suffix"):
        F.read_any(p)
    with pytest.raises(OptionError, match="unknown mesh suffix"):
        F.write_any(tmp_path / "m.xyz123", tri_mesh())


def test_missing_file_and_empty_file(tmp_path):
    with pytest.raises(FileFormatError, match="no such file"):
        F.read_any(tmp_path / "absent.vtp")
    (tmp_path / "empty.stl").write_bytes(b"")
    with pytest.raises(FileFormatError, match="empty"):
        F.read_any(tmp_path / "empty.stl")


def test_garbage_stl_and_vtp(tmp_path):
    (tmp_path / "g.stl").write_text("solid x\n facet normal 0 0 1\n outer loop\n vertex 0 0\n endsolid\n")
    with pytest.raises(FileFormatError, match="g.stl"):
        F.read_any(tmp_path / "g.stl")
    (tmp_path / "g.vtp").write_text("<VTKFile garbage")
    with pytest.raises(FileFormatError, match="g.vtp"):
        F.read_any(tmp_path / "g.vtp")


@pytest.mark.parametrize("lib,suffix", [("rhino3dm", ".3dm"), ("ezdxf", ".dxf"), ("meshio", ".stl")])
def test_missing_library_names_the_pip_extra(tmp_path, monkeypatch, lib, suffix):
    p = tmp_path / f"m{suffix}"
    p.write_bytes(b"something")
    monkeypatch.setitem(sys.modules, lib, None)  # makes `import lib` raise ImportError
    with pytest.raises(FileFormatError, match=r'formfind\[formats\]'):
        F.read_any(p)
    with pytest.raises(OptionError, match=r'formfind\[formats\]'):
        F.write_any(tmp_path / f"out{suffix}", tri_mesh() if suffix == ".stl" else polygon_mesh())


def test_invalid_mesh_in_file_is_mesh_error_naming_the_file(tmp_path):
    pv = pytest.importorskip("pyvista")
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    poly = pv.PolyData(pts, faces=np.array([3, 0, 1, 2, 3, 2, 1, 0]))  # the same triangle twice
    p = tmp_path / "dup.vtp"
    poly.save(str(p))
    with pytest.raises(MeshError, match="dup.vtp.*duplicates"):
        F.read_any(p)


def test_write_rejects_bad_vertices(tmp_path):
    m = tri_mesh()
    with pytest.raises(MeshError, match="rows"):
        F.write_any(tmp_path / "x.vtp", m, vertices=np.zeros((3, 3)))
    bad = m.vertices.copy()
    bad[2, 1] = np.nan
    with pytest.raises(MeshError, match="vertex 2"):
        F.write_any(tmp_path / "x.stl", m, vertices=bad)
    assert not (tmp_path / "x.stl").exists()


def test_weld_merges_only_coincident_points():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 1e-13], [1, 0, 0], [0.5, 0, 0]], dtype=float)
    from formfind.mesh import weld_points
    u, inv = weld_points(p)
    assert inv.tolist() == [0, 1, 0, 1, 2]
    np.testing.assert_array_equal(u, p[[0, 1, 4]])


def test_meshio_generic_format(tmp_path):
    meshio = pytest.importorskip("meshio")
    m = polygon_mesh()
    quads = np.vstack([f for f in m.faces if len(f) == 4])
    p = tmp_path / "m.msh"
    meshio.write(str(p), meshio.Mesh(m.vertices, [("quad", quads)]), file_format="gmsh22", binary=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # unreferenced vertices
        r = F.read_mesh_file(p)
    assert r.format == "meshio:msh"
    assert [f.tolist() for f in r.mesh.faces] == quads.tolist()


def test_a_mesh_drawn_in_millimetres_and_read_in_metres_warns(tmp_path):
    """A 10 m vault exported in mm and read in m (the CLI's default) solved silently as a 10 km vault with 1e6
    times its load; a plan beyond any shell built warns, saying what each smaller unit would give."""
    from formfind.cli import main
    from formfind.structures import load_structure

    mesh = load_structure("pavilion-vault", size=100).mesh

    def scaled(factor, name):
        return F.write_any(tmp_path / name, mesh, mesh.vertices * factor)

    in_mm, far, big = scaled(1000, "vault_mm.obj"), scaled(1e4, "far.off"), scaled(25, "big.ply")
    with pytest.warns(FormfindWarning, match=r"vault_mm.obj: the mesh spans 1e\+04 m in plan read in m, more than "
                                             r"any shell built; read in cm it spans 100 m: give --units cm; read in "
                                             r"mm it spans 10 m: give --units mm$"):
        F.read_mesh_file(in_mm)
    with pytest.warns(FormfindWarning, match=r"far.off: the mesh spans 1000 m in plan read in cm, more than any "
                                             r"shell built; read in mm it spans 100 m: give --units mm$"):
        F.read_mesh_file(far, units="cm")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert F.read_mesh_file(in_mm, units="mm").mesh.bbox_diagonal == pytest.approx(mesh.bbox_diagonal)
        F.read_mesh_file(big)                                                   # 250 m: a large shell, no warning
    with pytest.warns(FormfindWarning):                        # and into the result of a Python run
        from formfind.thrust import ThrustNetwork, form_find
        assert "give --units mm" in form_find(ThrustNetwork.from_file(in_mm)).warnings[0]
    out = tmp_path / "out"
    assert main(["solve", str(in_mm), "-o", str(out), "--no-pictures", "--quiet"]) == 0
    assert any("give --units mm" in w for w in json.loads((out / "result.json").read_text())["warnings"])


def test_a_mesh_drawn_in_metres_and_read_in_millimetres_warns(tmp_path):
    """The other side: a 10 m vault drawn in m and read with --units mm solved silently as a 1 cm vault with 1e-6
    times its load. Read in mm or cm, a plan below 10 cm warns and says what each larger unit gives; read in m
    nothing is too small (a small model drawn in m)."""
    from formfind.structures import load_structure

    mesh = load_structure("pavilion-vault", size=100).mesh
    in_m = F.write_any(tmp_path / "vault_m.obj", mesh, mesh.vertices)
    with pytest.warns(FormfindWarning, match=r"vault_m.obj: the mesh spans 0.01 m in plan read in mm, less than 10 "
                                             r"cm, smaller than any shell or model; read in m it spans 10 m: give "
                                             r"--units m; read in cm it spans 0.1 m: give --units cm$"):
        F.read_mesh_file(in_m, units="mm")
    model = F.write_any(tmp_path / "model.off", mesh, mesh.vertices * 0.5)     # 5 m drawn in m, read in cm
    with pytest.warns(FormfindWarning, match=r"read in cm, less than 10 cm.*; read in m it spans 5 m: give --units "
                                             r"m$"):
        F.read_mesh_file(model, units="cm")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        F.read_mesh_file(in_m)                                         # 10 m read in m
        F.read_mesh_file(model)
        tiny = F.write_any(tmp_path / "tiny.ply", mesh, mesh.vertices * 0.005)   # 5 cm drawn and read in m
        F.read_mesh_file(tiny)
        F.read_mesh_file(F.write_any(tmp_path / "mm.obj", mesh, mesh.vertices * 200), units="mm")  # 2 m in mm


def test_the_warnings_of_reading_reach_a_python_result(tmp_path):
    """A file read in another unit than it declares warned on stderr, and the CLI put that line in result.json,
    but form_find(ThrustNetwork.from_file(...)).warnings said nothing: the reading warnings travel with the mesh
    (each once, as the validation's own notes do)."""
    pytest.importorskip("rhino3dm")
    from formfind.structures import load_structure
    from formfind.thrust import ThrustNetwork, form_find

    path = F.write_3dm(tmp_path / "vault.3dm", load_structure("pavilion-vault", size=100).mesh)   # declares m
    with pytest.warns(FormfindWarning, match="declares its lengths in m, but they are read in cm"):
        net = ThrustNetwork.from_file(path, units="cm")
    assert [w.startswith(f"{path}: the file declares its lengths in m") for w in net.mesh.validation_warnings] \
        == [True]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = form_find(net)
    assert [w for w in res.warnings if "declares its lengths" in w] == list(net.mesh.validation_warnings)


def test_a_y_up_file_reads_z_up_with_up_y(tmp_path):
    """Blender, Maya and glTF write y up: such a vault read z up stands on its side (its ground in the plane
    y = 0), and formfind solved it so. up="y" turns it z up by the proper rotation (x, y, z) -> (x, -z, y), the
    same mesh to the last bit; read without --up it warns, naming --up y; up is refused for .sss files."""
    from formfind.structures import load_structure
    from formfind.testing import sss_text

    mesh = load_structure("pavilion-vault", size=100).mesh
    v = mesh.vertices
    y_up = F.write_any(tmp_path / "vault_y_up.obj", mesh, np.column_stack([v[:, 0], v[:, 2], -v[:, 1]]))
    turned = F.read_mesh_file(y_up, up="y").mesh
    np.testing.assert_array_equal(turned.vertices, v)
    assert [f.tolist() for f in turned.faces] == [f.tolist() for f in mesh.faces]
    with pytest.warns(FormfindWarning, match=r"vault_y_up.obj: a boundary of the mesh lies in the vertical plane "
                                             r"y = 0 m, .*give --up y"):
        F.read_mesh_file(y_up)
    dome = load_structure("dome-oculus", size=100).mesh                 # its ground loop only: the oculus is above
    d = dome.vertices
    with pytest.warns(FormfindWarning, match=r"dome_y_up.obj: a boundary of the mesh lies in the vertical plane"):
        F.read_mesh_file(F.write_any(tmp_path / "dome_y_up.obj", dome, np.column_stack([d[:, 0], d[:, 2], -d[:, 1]])))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        F.read_mesh_file(y_up, up="z")                                      # said so: as it is, no warning
        F.read_mesh_file(F.write_any(tmp_path / "vault.obj", mesh))         # z up: its ground is horizontal
    with pytest.raises(OptionError, match="up='x' is not an up axis; use --up z .* or --up y"):
        F.read_mesh_file(y_up, up="x")
    (tmp_path / "net.sss").write_text(sss_text(mesh, np.zeros(mesh.n_vertices), mesh.boundary_vertex_mask))
    with pytest.raises(OptionError, match=r"net.sss is a .sss file, whose format fixes its frame .*drop --up"):
        F.read_mesh_file(tmp_path / "net.sss", up="y")
