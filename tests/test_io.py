"""Tests of formfind.io: readers, writers, .sss networks, atomic output."""
from __future__ import annotations

import os
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest

from formfind.errors import FileFormatError, FormfindWarning, MeshError, OptionError
from formfind.io import (SSSNetwork, atomic_output_dir, atomic_write_bytes, atomic_write_text, read_mesh,
                         read_obj, read_off, read_ply, read_sss, write_mesh, write_obj, write_off, write_ply)
from formfind.mesh import PolygonMesh


# ---------------------------------------------------------------------------------------------------- fixtures

def mixed_mesh(lines: bool = False) -> PolygonMesh:
    """Triangles, quads, a convex hexagon and a non-convex hexagon (reflex corner at vertex 11), all CCW.

    Coordinates carry full 17-digit mantissas so that a lossy writer would be caught.
    """
    plan = np.array([[0, 0], [1, 0], [2, 0], [3, -0.3], [4, 0],
                     [0, 1], [1, 1], [2, 1], [3, 1.3], [4, 1],
                     [0, 2], [1, 1.5], [2, 2], [3, 2], [4, 2]], dtype=float)
    rng = np.random.default_rng(7)
    v = np.column_stack([plan * np.pi / 3 + rng.normal(0, 1e-3, plan.shape), rng.uniform(0.1, 0.9, len(plan))])
    faces = [[0, 1, 6, 5], [1, 2, 7], [1, 7, 6], [2, 3, 4, 9, 8, 7], [5, 6, 7, 12, 11, 10],
             [7, 8, 13, 12], [8, 9, 14, 13]]
    ln = None
    if lines:
        v = np.vstack([v, [[5.1, 2.2, 0.3], [6.3, 2.9, 1.0 / 3.0]]])
        ln = [[14, 15], [15, 16]]
    return PolygonMesh.from_faces(v, faces, lines=ln)


def assert_same(a: PolygonMesh, b: PolygonMesh):
    assert a.vertices.shape == b.vertices.shape
    assert a.vertices.tobytes() == b.vertices.tobytes()  # bit for bit
    assert [f.tolist() for f in a.faces] == [f.tolist() for f in b.faces]
    def canon(lines):
        return sorted(map(tuple, np.sort(lines, axis=1).tolist()))
    assert canon(a.lines) == canon(b.lines)


def shared_dir() -> Path | None:
    env = os.environ.get("FORMFIND_SHARED")
    cands = ([Path(env)] if env else []) + [Path(__file__).resolve().parents[1].parent / "shared"]
    for c in cands:
        if (c / "corpus" / "selfsupporting-sss").is_dir():
            return c / "corpus" / "selfsupporting-sss"
    return None


def write(tmp_path: Path, name: str, content) -> Path:
    p = tmp_path / name
    if isinstance(content, bytes):
        p.write_bytes(content)
    else:
        p.write_text(content)
    return p


# ---------------------------------------------------------------------------------------------------- round trips

def test_mixed_mesh_is_nonconvex_and_mixed():
    m = mixed_mesh()
    assert sorted(set(m.face_degrees.tolist())) == [3, 4, 6]
    # the L-shaped hexagon has a reflex corner (negative cross product) at vertex 11
    f = m.faces[4].tolist()
    p = m.vertices[f, :2]
    cross = [np.cross(p[k] - p[k - 1], p[(k + 1) % 6] - p[k]) for k in range(6)]
    assert min(cross) < 0 < max(cross)


@pytest.mark.parametrize("ext", ["obj", "off", "ply"])
@pytest.mark.parametrize("lines", [False, True])
def test_round_trip(tmp_path, ext, lines):
    m = mixed_mesh(lines)
    p = write_mesh(tmp_path / f"m.{ext}", m)
    back = read_mesh(p)
    assert_same(m, back)
    assert np.array_equal(back.edges, m.edges)


def test_round_trip_twice_is_identical_text(tmp_path):
    m = mixed_mesh(True)
    for ext, w in (("obj", write_obj), ("off", write_off), ("ply", write_ply)):
        a = w(tmp_path / f"a.{ext}", m).read_text()
        b = w(tmp_path / f"b.{ext}", read_mesh(tmp_path / f"a.{ext}")).read_text()
        assert a == b


def test_write_obj_with_other_positions_and_tuple(tmp_path):
    m = mixed_mesh()
    x = m.vertices + 0.125
    back = read_obj(write_obj(tmp_path / "x.obj", m, vertices=x))
    assert back.vertices.tobytes() == x.tobytes()
    back2 = read_obj(write_obj(tmp_path / "t.obj", (m.vertices, m.faces)))
    assert_same(m, back2)
    with pytest.raises(MeshError, match="rows"):
        write_obj(tmp_path / "bad.obj", m, vertices=x[:3])


def test_write_rejects_non_finite(tmp_path):
    m = mixed_mesh()
    x = m.vertices.copy()
    x[4, 1] = np.nan
    with pytest.raises(MeshError, match="vertex 4"):
        write_obj(tmp_path / "nan.obj", m, vertices=x)
    assert not (tmp_path / "nan.obj").exists()


def test_write_obj_uv(tmp_path):
    m = mixed_mesh()
    uv = m.vertices[:, :2] / 7.0
    p = write_obj(tmp_path / "uv.obj", m, uv=uv)
    text = p.read_text()
    assert text.count("\nvt ") == m.n_vertices
    assert "\nf 1/1 2/2 7/7 6/6\n" in text
    vt = np.array([[float(t) for t in ln.split()[1:]] for ln in text.splitlines() if ln.startswith("vt ")])
    assert vt.tobytes() == uv.tobytes()
    assert_same(m, read_obj(p))
    with pytest.raises(OptionError, match="uv"):
        write_obj(tmp_path / "uv2.obj", m, uv=uv[:, :1])


def test_obj_lines_and_polyline(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 2 0 1\nv 3 0 0\nl 1 2 3 4\n"
    m = read_obj(write(tmp_path, "arch.obj", text))
    assert m.n_faces == 0
    assert m.lines.tolist() == [[0, 1], [1, 2], [2, 3]]
    # two polylines: no edge across their ends
    m2 = read_obj(write(tmp_path, "two.obj", text + "v 4 0 0\nv 5 0 0\nl 5 6\n"))
    assert m2.lines.tolist() == [[0, 1], [1, 2], [2, 3], [4, 5]]


def test_obj_index_forms_negative_and_ignored_records(tmp_path):
    text = """# a comment
mtllib x.mtl
o thing
g group1
v 0 0 0
v 1 0 0 1.0
v 1 1 0 0.2 0.3 0.4
v 0 1 0
vt 0 0
vt 1 0
vn 0 0 1
usemtl stone
s off
f 1/1/1 2/2/1 3//1 4 # trailing comment
v 2 0 0
v 2 1 0
f -5/1 -2 -1//3 -4/2/1
"""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # consistent orientation: no re-orientation warning
        m = read_obj(write(tmp_path, "forms.obj", text))
    assert [f.tolist() for f in m.faces] == [[0, 1, 2, 3], [1, 4, 5, 2]]
    assert m.vertices[2].tolist() == [1.0, 1.0, 0.0]  # w / colours ignored
    assert m.n_vertices == 6


def test_line_records_repeating_face_edges_are_dropped(tmp_path):
    # exporters often write every edge as an 'l' record besides the faces
    text = TRI_OBJ + "v 1 1 1\nl 1 2\nl 2 1 3\nl 3 4\n"
    m = read_obj(write(tmp_path, "all.obj", text))
    assert m.lines.tolist() == [[2, 3]]
    # an edge of no face given twice is a duplicate edge (issue 8): refused, naming the edge
    with pytest.raises(FileFormatError, match=r"edge \(2, 3\) is given twice"):
        read_obj(write(tmp_path, "dup.obj", text + "l 4 3\n"))
    off = TRI_OFF.replace("3 1 0", "4 3 0").replace("3 0 1 2\n", "1 1 1\n3 0 1 2\n2 1 0\n2 2 3\n")
    m = read_off(write(tmp_path, "all.off", off))
    assert m.lines.tolist() == [[2, 3]] and m.n_faces == 1


def test_obj_negative_indices_exact(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nf -3 -2 -1\nv 2 0 0\nv 2 1 0\nf -4 -2 -1 -3\n"
    m = read_obj(write(tmp_path, "neg.obj", text))
    assert [f.tolist() for f in m.faces] == [[0, 1, 2], [1, 3, 4, 2]]


def test_obj_continuation_line(tmp_path):
    m = read_obj(write(tmp_path, "c.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 \\\n 2 3\n"))
    assert m.faces[0].tolist() == [0, 1, 2]


def test_units_scaling(tmp_path):
    m = mixed_mesh()
    for ext in ("obj", "off", "ply"):
        p = write_mesh(tmp_path / f"u.{ext}", m)
        for units, f in (("mm", 1e-3), ("cm", 1e-2), ("m", 1.0)):
            r = read_mesh(p, units=units)
            np.testing.assert_array_equal(r.vertices, m.vertices * f)
    with pytest.raises(OptionError, match="units"):
        read_mesh(p, units="inch")
    with pytest.raises(OptionError, match="units"):
        read_mesh(tmp_path / "does-not-exist.obj", units="km")


def test_off_variants_and_comments(tmp_path):
    text = """COFF
# comment line
4 2 0
0 0 0 255 0 0 255
1 0 0 255 0 0 255
1 1 0 255 0 0 255
0 1 0 255 0 0 255   # trailing comment
3 0 1 2 0.5 0.5 0.5
3 0 2 3
"""
    m = read_off(write(tmp_path, "c.off", text))
    assert [f.tolist() for f in m.faces] == [[0, 1, 2], [0, 2, 3]]
    m2 = read_off(write(tmp_path, "n.off", "NOFF 3 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n"))
    assert m2.n_faces == 1


def test_ply_ascii_with_extra_properties(tmp_path):
    text = """ply
format ascii 1.0
comment made by hand
element vertex 4
property float x
property uchar red
property float y
property float z
property list uchar float texcoord
element face 2
property uchar flags
property list int int vertex_index
property float quality
element material 1
property list uchar char name
end_header
0 9 0 0 2 0.5 0.5
1 9 0 0 0
1 9 1 0 1 7
0 9 1 0 0
3 3 0 1 2 0.5
0 3 0 2 3 0.25
3 65 66 67
"""
    m = read_ply(write(tmp_path, "x.ply", text))
    assert m.vertices.tolist() == [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
    assert [f.tolist() for f in m.faces] == [[0, 1, 2], [0, 2, 3]]


def _binary_ply(endian: str, faces, vertices, count_type="B", index_type="i", double=False, extra=True) -> bytes:
    e = "<" if endian == "little" else ">"
    ptype = {"B": "uchar", "i": "int", "I": "uint", "H": "ushort"}
    vt = "double" if double else "float"
    head = ["ply", f"format binary_{endian}_endian 1.0", f"element vertex {len(vertices)}",
            f"property {vt} x", f"property {vt} y", f"property {vt} z"]
    if extra:
        head += ["property uchar red", "property short s"]
    head += [f"element face {len(faces)}"]
    if extra:
        head += ["property int tag"]
    head += [f"property list {ptype[count_type]} {ptype[index_type]} vertex_indices"]
    if extra:
        head += ["property double quality", "element junk 2", "property list ushort double values"]
    head += ["end_header"]
    out = bytearray(("\n".join(head) + "\n").encode())
    vf = "d" if double else "f"
    for p in vertices:
        out += struct.pack(e + vf * 3, *p)
        if extra:
            out += struct.pack(e + "Bh", 200, -5)
    for k, f in enumerate(faces):
        if extra:
            out += struct.pack(e + "i", k)
        out += struct.pack(e + count_type + index_type * len(f), len(f), *f)
        if extra:
            out += struct.pack(e + "d", 0.5)
    if extra:
        out += struct.pack(e + "H3d", 3, 1.0, 2.0, 3.0) + struct.pack(e + "H", 0)
    return bytes(out)


@pytest.mark.parametrize("endian", ["little", "big"])
@pytest.mark.parametrize("double,extra,ct,it", [(True, True, "B", "i"), (False, False, "i", "I"),
                                                (False, True, "H", "i")])
def test_ply_binary(tmp_path, endian, double, extra, ct, it):
    m = mixed_mesh()
    v = m.vertices if double else m.vertices.astype(np.float32).astype(np.float64)
    data = _binary_ply(endian, [f.tolist() for f in m.faces], v.tolist(), ct, it, double, extra)
    r = read_ply(write(tmp_path, "b.ply", data))
    assert r.vertices.tobytes() == v.tobytes()
    assert [f.tolist() for f in r.faces] == [f.tolist() for f in m.faces]


def test_ply_binary_uniform_faces_fast_path(tmp_path):
    v = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0]]
    faces = [[0, 1, 2, 3], [1, 4, 5, 2]]
    data = _binary_ply("little", faces, v, extra=False)
    r = read_ply(write(tmp_path, "q.ply", data))
    assert [f.tolist() for f in r.faces] == faces
    with pytest.raises(FileFormatError, match="truncated"):
        read_ply(write(tmp_path, "qt.ply", data[:-3]))
    with pytest.raises(FileFormatError, match="follow the last element"):
        read_ply(write(tmp_path, "qx.ply", data + b"\x01\x02\x03\x04"))


# ---------------------------------------------------------------------------------------------------- .sss

SSS_TABLE = {"twocirc": (59, 95, 153, 21), "vault-pillar": (100, 80, 180, 16), "hex": (648, 576, 1224, 146)}


@pytest.mark.parametrize("name", sorted(SSS_TABLE))
def test_sss_corpus(name):
    d = shared_dir()
    if d is None:
        pytest.skip("the shared corpus (../shared or $FORMFIND_SHARED) is absent")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FormfindWarning)  # hex.sss has two unreferenced (pinned) vertices
        net = read_sss(d / f"{name}.sss")
    assert isinstance(net, SSSNetwork)
    nv, nf, ne, npin = SSS_TABLE[name]
    m = net.mesh
    assert (m.n_vertices, m.n_faces, m.n_edges, int(net.pinned.sum())) == (nv, nf, ne, npin)
    assert net.edges_declared.shape == (ne, 2)
    assert np.all(net.edges_declared[:, 0] < net.edges_declared[:, 1])
    assert len(m.lines) == 0  # every e record is a face edge in the published files
    assert np.isnan(net.loads).all()  # all stored loads are 0 = not given
    z = m.vertices[:, 2]
    assert net.flat == (name == "twocirc")
    # sign convention: after (x, y, z) -> (x, z, -y) the free vertices lie on or above the supports
    assert z[~net.pinned].min() >= z[net.pinned].max()
    if not net.flat:
        assert z[~net.pinned].max() > z[net.pinned].max()
    assert not np.signbit(z).any()  # no -0.0 heights
    assert net.supports.tolist() == np.flatnonzero(net.pinned).tolist()


def test_sss_mapping_and_loads(tmp_path):
    text = ("v 0 0 0 0 1 0\nv 2 0 0 0 1 0\nv 2 0 2 0 1 0\nv 0 0 2 0 1 0\nv 1 -0.5 1 3.5 0 0\n"
            "f 3 0 1 4\nf 3 1 2 4\nf 3 2 3 4\nf 3 3 0 4\n"
            "e 0 1 0 0 0\ne 4 0 0 0 0\ne 0 2 0 0 0\n")
    net = read_sss(write(tmp_path, "pyr.sss", text), units="cm")
    assert net.mesh.vertices[4].tolist() == [0.01, 0.01, 0.005]
    assert np.isnan(net.loads[:4]).all() and net.loads[4] == 3.5
    assert net.pinned.tolist() == [True] * 4 + [False]
    assert not net.flat
    assert net.edges_declared.tolist() == [[0, 1], [0, 4], [0, 2]]
    assert net.mesh.lines.tolist() == [[0, 2]]  # the diagonal is no face edge: added as a line
    with pytest.raises(ValueError):
        net.pinned[0] = False  # read-only


@pytest.mark.parametrize("text,match", [
    ("v 0 0 0 0 1 0\nv 1 0 0 0\n", r"bad\.sss:2: vertex record has 4 fields"),
    ("v 0 0 0 0 1 0\nv 1 0 0 0 1 0\nv 0 0 1 0 2 0\nf 3 0 1 2\n", r":3: pinned flag 2"),
    ("v 0 0 0 0 1 0\nv 1 0 0 0 1 0\nv 0 0 1 0 0 0\nf 3 0 1 x\n", r":4: face vertex index 'x' is not an integer"),
    ("v 0 0 0 0 1 0\nv 1 0 0 0 1 0\nv 0 0 1 0 0 0\nf 4 0 1 2\n", r":4: face record declares 4 vertices but lists 3"),
    ("v 0 0 0 0 1 0\nv 1 0 0 0 1 0\nv 0 0 1 0 0 0\nf 3 0 1 2\ne 0 7 0 0 0\n",
     r":5: edge refers to vertex 7, out of range 0\.\.2"),
    ("v 0 0 0 0 1 0\nv 1 0 0 0 1 0\nv 0 0 1 0 0 0\nf 3 0 1 2\ne 1 1 0 0 0\n", r":5: edge record joins vertex 1"),
    ("v 0 0 0 0 1 0\nv 1 0 0 0 1 0\nv 0 0 1 0 0 0\nf 3 0 1 2\nq 1\n", r":5: unknown record 'q'"),
    ("v 0 0 0 0 1 0\nv 1 zero 0 0 1 0\n", r":2: vertex value 'zero' is not a number"),
    ("v 0 0 0 0 1 0\nv 1 0 0 nan 1 0\nv 0 0 1 0 0 0\nf 3 0 1 2\n", r":2: vertex value 'nan' is not a finite number"),
])
def test_sss_errors(tmp_path, text, match):
    with pytest.raises(FileFormatError, match=match):
        read_sss(write(tmp_path, "bad.sss", text))


# ---------------------------------------------------------------------------------------------------- errors

TRI_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
TRI_OFF = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
TRI_PLY = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
           "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")


@pytest.mark.parametrize("name,text,match", [
    ("a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", r"a\.obj:4: face vertex index 'x' is not an integer"),
    ("a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 2.5\n", r":4: face vertex index '2.5' is not an integer"),
    ("a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", r":4: face record refers to vertex 4, out of range 1\.\.3"),
    ("a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", r":4: face vertex index 0 is invalid: OBJ indices are 1-based"),
    ("a.obj", "v 0 0 0\nv 1 0 0\nf 1 2 -3\nv 0 1 0\n", r":3: relative face vertex index -3"),
    ("a.obj", "v 0 0 0\nv 1 0\n", r":2: vertex record has 2 coordinates"),
    ("a.obj", "v 0 0 0\nv 1 0 a\n", r":2: coordinate 'a' is not a number"),
    ("a.obj", "v 0 0 0\nv 1 0 1e309\nv 0 1 0\nf 1 2 3\n", r":2: coordinate '1e309' is not a finite number"),
    ("a.obj", "v 0 0 0\nv 1 0 0\nl 1 2 2\n", r":3: line record joins vertex 2 to itself"),
    ("a.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n2 1 1\n", r":7: 2-vertex face .* joins vertex 1 to itself"),
    ("a.obj", "v 0 0 0\nv 1 0 0\nf 1 2\n", r":3: face record has 2 vertices"),
    ("a.obj", "v 0 0 0\nv 1 0 0\nl 1\n", r":3: line record has 1 vertex"),
    ("a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999999\n", r":4: .*far out of range"),
    ("a.obj", "# nothing\n\n", r"contains no vertex records"),
    ("a.obj", "v 0 0 0\nv 1 0 0\n", r"no 'f' faces"),
    ("a.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
     r"a\.off:6: the header declares 1 faces but only 0 face lines"),
    ("a.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n", r"a\.off:4: the header declares 3 vertices but the file has only 2"),
    ("a.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", r":6: the header declares 2 faces but only 1"),
    ("a.off", "OFF\n2 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
     r":6: more lines follow the 1 faces declared in the header; fix the face count \(or the vertex count 2\)"),
    ("a.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 2\n", r":7: more lines follow the 1 faces"),
    ("a.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 b\n", r":6: face vertex index 'b' is not an integer"),
    ("a.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", r":6: face line declares 4 vertices but has 3"),
    ("a.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", r":6: face refers to vertex 3, out of range 0\.\.2"),
    ("a.off", "OFX\n3 1 0\n", r":1: the first line is 'OFX'"),
    ("a.off", "OFF\nthree 1 0\n", r":2: the counts 'three 1 0' are not integers"),
    ("a.ply", TRI_PLY.replace("vertex 3", "vertex 4"), r"a\.ply:13: vertex record has 4 values, expected 3"),
    ("a.ply", TRI_PLY.replace("face 1", "face 2"), r"a\.ply:13: the header declares 2 face records"),
    ("a.ply", TRI_PLY.replace("3 0 1 2", "3 0 1 z"), r":13: face vertex index 'z' is not an integer"),
    ("a.ply", TRI_PLY.replace("3 0 1 2", "3 0 1"), r":13: face property 'vertex_indices' declares 3 items"),
    ("a.ply", TRI_PLY.replace("3 0 1 2", "3 0 1 5"), r":13: face refers to vertex 5"),
    ("a.ply", TRI_PLY.replace("1 0 0\n", "1 0 q\n"), r":11: vertex coordinate 'q' is not a number"),
    ("a.ply", TRI_PLY + "7\n", r":14: more data follows the last element"),
    ("a.ply", TRI_PLY.replace("end_header\n", ""), r":9: unknown header line '0 0 0'.*'end_header' missing"),
    ("a.ply", TRI_PLY.replace("property float z", "property flot z"), r"a\.ply:6: bad property"),
    ("a.ply", TRI_PLY.replace("format ascii 1.0", "format ascii 2.0"), r":2: PLY version '2.0'"),
    ("a.ply", TRI_PLY.replace("property float z\n", ""), r"no 'z' property"),
    ("a.ply", "plx\n", r":1: does not start with 'ply'"),
    ("a.ply", TRI_PLY.replace("end_header", "element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header")
     + "2 2\n", r":17: edge 0 joins vertex 2 to itself"),
])
def test_error_messages_name_file_and_line(tmp_path, name, text, match):
    with pytest.raises(FileFormatError, match=match):
        read_mesh(write(tmp_path, name, text))


@pytest.mark.parametrize("name", ["e.obj", "e.off", "e.ply", "e.sss"])
def test_empty_file(tmp_path, name):
    with pytest.raises(FileFormatError, match=r"the file is empty"):
        read_mesh(write(tmp_path, name, ""))
    with pytest.raises(FileFormatError, match=r"the file is empty"):
        read_mesh(write(tmp_path, name, "\n  \n"))


@pytest.mark.parametrize("name,good", [("g.obj", TRI_OBJ), ("g.off", TRI_OFF), ("g.ply", TRI_PLY),
                                       ("g.sss", "v 0 0 0 0 1 0\nv 1 0 0 0 1 0\nv 0 0 1 0 0 0\nf 3 0 1 2\n")])
def test_binary_garbage_in_text(tmp_path, name, good):
    data = good.encode()
    cut = data.index(b"\n", data.index(b"\n") + 1) + 1  # after line 2
    p = write(tmp_path, name, data[:cut] + b"\xff\xfe\x80garbage\n" + data[cut:])
    with pytest.raises(FileFormatError, match=r":3: .*not UTF-8|:3: the PLY header contains non-ASCII"):
        read_mesh(p)
    p = write(tmp_path, name, data[:cut] + b"ab\x00cd\n" + data[cut:])
    with pytest.raises(FileFormatError, match=r":3: (.*NUL byte|unknown header line)"):
        read_mesh(p)


@pytest.mark.parametrize("name,good", [("t.obj", TRI_OBJ), ("t.off", TRI_OFF), ("t.ply", TRI_PLY)])
def test_truncated_files(tmp_path, name, good):
    for cut in range(1, len(good)):
        try:
            read_mesh(write(tmp_path, name, good[:cut]))
        except (FileFormatError, MeshError) as exc:
            assert str(tmp_path / name) in str(exc)


def test_missing_file_and_unknown_suffix(tmp_path):
    with pytest.raises(FileFormatError, match=r"nothere\.obj: no such file"):
        read_mesh(tmp_path / "nothere.obj")
    with pytest.raises(FileFormatError, match=r"unknown mesh file suffix '\.stl'; supported: \.obj, \.off, \.ply"):
        read_mesh(write(tmp_path, "a.stl", "solid"))
    (tmp_path / "d.obj").mkdir()
    with pytest.raises(FileFormatError, match=r"d\.obj: is a directory"):
        read_mesh(tmp_path / "d.obj")
    with pytest.raises(OptionError, match="unknown mesh suffix"):
        write_mesh(tmp_path / "a.stl", mixed_mesh())


def test_mesh_error_names_file(tmp_path):
    # two faces with the same vertices
    with pytest.raises(MeshError, match=r"dup\.obj: faces 0 and 1 are duplicates"):
        read_obj(write(tmp_path, "dup.obj", TRI_OBJ + "f 3 1 2\n"))
    m = read_obj(write(tmp_path, "dup.obj", TRI_OBJ + "f 3 1 2\n"), validate=False)
    assert m.n_faces == 2


def test_warning_names_file(tmp_path):
    with pytest.warns(FormfindWarning, match=r"w\.obj: 1 unreferenced"):
        read_obj(write(tmp_path, "w.obj", TRI_OBJ + "v 5 5 5\n"))


def test_ply_binary_errors(tmp_path):
    m = mixed_mesh()
    data = _binary_ply("little", [f.tolist() for f in m.faces], m.vertices.tolist(), double=True)
    for cut in (len(data) - 1, len(data) - 40, data.index(b"end_header") + 20):
        with pytest.raises(FileFormatError, match=r"truncated"):
            read_ply(write(tmp_path, "t.ply", data[:cut]))
    bad = bytearray(data)
    bad[data.index(b"end_header") - 30] = 0xFF
    with pytest.raises(FileFormatError, match=r"t\.ply:\d+: "):
        read_ply(write(tmp_path, "t.ply", bytes(bad)))
    # a face index out of range in binary data names the face
    faces = [f.tolist() for f in m.faces]
    faces[2][1] = 99
    with pytest.raises(FileFormatError, match=r"face 2 refers to vertex 99"):
        read_ply(write(tmp_path, "r.ply", _binary_ply("big", faces, m.vertices.tolist())))


# ---------------------------------------------------------------------------------------------------- atomic

def test_atomic_write_text_and_bytes(tmp_path):
    p = tmp_path / "a.txt"
    atomic_write_text(p, "one\n")
    atomic_write_text(p, "two\n")
    assert p.read_text() == "two\n"
    atomic_write_bytes(p, b"\x00\x01")
    assert p.read_bytes() == b"\x00\x01"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.txt"]
    umask = os.umask(0)
    os.umask(umask)
    assert (p.stat().st_mode & 0o777) == (0o666 & ~umask)


def test_atomic_write_failure_leaves_old_file(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text("old")
    with pytest.raises(TypeError):
        atomic_write_bytes(p, "not bytes")  # type: ignore[arg-type]
    assert p.read_text() == "old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.txt"]


def test_atomic_output_dir_success_replaces_whole(tmp_path):
    out = tmp_path / "result"
    out.mkdir()
    (out / "result.json").write_text("{\"old\": 1}")   # a folder formfind wrote: replaced whole
    (out / "stale.csv").write_text("old")
    (out / "sub").mkdir()
    (out / "sub" / "x").write_text("old")
    with atomic_output_dir(out) as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(".result.tmp-")
        assert (out / "stale.csv").exists()  # the previous result stays until the new one is complete
        (tmp / "result.json").write_text("{}")
    assert sorted(x.name for x in out.iterdir()) == ["result.json"] and (out / "result.json").read_text() == "{}"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["result"]


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
@pytest.mark.parametrize("previous", [False, True])
def test_atomic_output_dir_exception_leaves_nothing_new(tmp_path, exc, previous):
    out = tmp_path / "result"
    if previous:
        out.mkdir()
        (out / "result.json").write_text("old")
    with pytest.raises(exc):
        with atomic_output_dir(out) as tmp:
            (tmp / "partial.json").write_text("{")
            raise exc()
    if previous:
        assert sorted(x.name for x in out.iterdir()) == ["result.json"]
        assert sorted(x.name for x in tmp_path.iterdir()) == ["result"]
    else:
        assert not out.exists()
        assert list(tmp_path.iterdir()) == []


def test_atomic_output_dir_names_the_folder_where_its_sibling_cannot_be_made(tmp_path, monkeypatch):
    """On a file system that refuses the temporary sibling though the checks passed (``-o /proc/x``: "no such
    file", or read-only), the error named ``.x.tmp-<random>``, a path the user never gave; it names OUTDIR now."""
    real_mkdir = os.mkdir

    def refusing(path, *args):
        if ".tmp-" in str(path):
            raise PermissionError(13, "Read-only file system", str(path))
        return real_mkdir(path, *args)
    monkeypatch.setattr(os, "mkdir", refusing)
    with pytest.raises(OptionError, match=r"^output folder .*run cannot be made: Read-only file system; choose "
                                          r"another -o/--out OUTDIR$"):
        with atomic_output_dir(tmp_path / "run"):
            pass  # pragma: no cover
    assert not list(tmp_path.iterdir())


def test_atomic_output_dir_refuses_a_file(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(OptionError, match="not a directory"):
        with atomic_output_dir(tmp_path / "f"):
            pass  # pragma: no cover
    assert (tmp_path / "f").read_text() == "x"


def test_an_output_folder_named_as_a_file_is_refused(tmp_path, capsys):
    """``formfind solve vault.obj -o vault-found.obj`` made a folder named vault-found.obj (holding network.obj),
    not the file it reads as; such a name is refused before the run, naming the folder to give. A folder of
    that name that exists already (written by an earlier version) is still replaced, and other dots pass."""
    from formfind.cli import main
    from formfind.io import check_output_dir
    from formfind.thrust import form_find
    from formfind.structures import load_structure
    for name in ("vault-found.obj", "result.JSON", "forces.csv"):
        assert main(["solve", "pavilion-vault", "--size", "100", "--no-pictures", "--quiet",
                     "-o", str(tmp_path / name)]) == 2
        err = capsys.readouterr().err
        stem = name.rsplit(".", 1)[0]
        assert (f"output folder {tmp_path / name} is named as a .{name.rsplit('.', 1)[1]} file, but -o/--out OUTDIR "
                f"names a folder, which the files are written into: give a folder such as {tmp_path / stem}") in err
    assert not list(tmp_path.iterdir())
    with pytest.raises(OptionError, match=r"named as a \.obj file"):
        form_find(load_structure("pavilion-vault", size=100)).save(tmp_path / "v.obj", pictures=False)
    (tmp_path / "old.obj").mkdir()
    assert check_output_dir(tmp_path / "old.obj") == tmp_path / "old.obj"
    assert check_output_dir(tmp_path / "run-1.5") == tmp_path / "run-1.5"


def test_an_output_folder_that_cannot_be_made_is_refused_before_the_run(tmp_path, monkeypatch):
    """``-o results.txt/run`` (a file in the path) ran the whole solve, then ended in a raw FileExistsError
    traceback (exit 1); every command with -o/--out now refuses it up front, exit 2, one line naming the file,
    and so do the Python entry points that write a folder. A folder without write permission likewise."""
    from formfind.cli import main
    from formfind.compare import compare
    from formfind.io import check_output_dir
    from formfind.sweep import run_sweep

    blocker = tmp_path / "results.txt"
    blocker.write_text("keep me")
    out = blocker / "run"
    root = Path(__file__).resolve().parent.parent
    for argv in (["demo"], ["solve", "pavilion-vault", "--size", "100"], ["perfect", "pavilion-vault", "--size", "100"],
                 ["compare", "pavilion-vault", "--sizes", "100"],
                 ["sweep", str(root / "examples" / "sweep_vaults.toml")], ["bench", "--sizes", "1e3"],
                 ["param", "pavilion-vault", "--size", "100"]):
        code = main(argv + ["-o", str(out), "--quiet"])
        assert code == 2, argv
    with pytest.raises(OptionError, match=r"run cannot be made: .*results.txt is a file, not a folder; choose another "
                                          r"-o/--out OUTDIR$"):
        check_output_dir(out)
    with pytest.raises(OptionError, match="results.txt is a file"):
        compare(["pavilion-vault"], sizes=[100], methods=["update"], outdir=out)
    with pytest.raises(OptionError, match="results.txt is a file"):
        run_sweep(root / "examples" / "sweep_vaults.toml", out)
    with pytest.raises(OptionError, match="results.txt is a file"):
        with atomic_output_dir(out / "deeper"):
            pass  # pragma: no cover
    assert blocker.read_text() == "keep me" and not list(tmp_path.glob(".*"))
    # no permission to write where the folder would go (root ignores chmod, so os.access answers for it here)
    locked = tmp_path / "locked"
    locked.mkdir()
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda path, mode: False if Path(path) == locked else real_access(path, mode))
    with pytest.raises(OptionError, match=r"no permission to write in .*locked; choose another -o/--out OUTDIR$"):
        check_output_dir(locked / "new" / "run")
    assert main(["solve", "pavilion-vault", "--size", "100", "-o", str(locked / "run"), "--quiet"]) == 2
    assert check_output_dir(tmp_path / "new" / "run") == tmp_path / "new" / "run" and not (tmp_path / "new").exists()


def test_a_folder_formfind_did_not_write_is_never_replaced(tmp_path, monkeypatch):
    """``-o ~/project`` (the folder of the input mesh) replaced the whole folder by the result: the input and
    everything beside it deleted. A non-empty folder without a formfind record, the current folder and its
    parents are refused before the run (exit 2, the folder untouched); an empty folder and one that formfind
    wrote (any command's record) are replaced; a sweep adds to its own folder only."""
    from formfind import formats as F
    from formfind.cli import main
    from formfind.io import OUTPUT_MARKERS, check_output_dir
    from formfind.structures import load_structure

    project = tmp_path / "project"
    project.mkdir()
    mesh = load_structure("pavilion-vault", size=100).mesh
    vault = F.write_any(project / "vault.obj", mesh, mesh.vertices)
    (project / "notes.txt").write_text("precious")
    assert main(["solve", str(vault), "-o", str(project), "--quiet"]) == 2
    assert sorted(p.name for p in project.iterdir()) == ["notes.txt", "vault.obj"]
    with pytest.raises(OptionError, match=r"project holds 2 entries that formfind did not write \(first: notes.txt; "
                                          r"no result.json or other formfind record\), .* would be deleted; choose a "
                                          r"new or empty folder \(-o/--out OUTDIR\)$"):
        check_output_dir(project)
    with pytest.raises(OptionError):
        with atomic_output_dir(project):      # the Python entry points (write_result_folder, ...) refuse it too
            pass  # pragma: no cover
    with pytest.raises(OptionError, match=r"notes.txt; .*a sweep writes its table, plots and variants there"):
        check_output_dir(project, replaces=False)                          # a sweep would write over them
    spec = Path(__file__).resolve().parent.parent / "examples" / "sweep_vaults.toml"
    assert main(["sweep", str(spec), "-o", str(project), "--quiet"]) == 2
    assert sorted(p.name for p in project.iterdir()) == ["notes.txt", "vault.obj"]
    sweep_dir = tmp_path / "sweep"
    sweep_dir.mkdir()
    (sweep_dir / "sweep.json").write_text("{}")
    assert check_output_dir(sweep_dir, replaces=False) == sweep_dir        # its own folder: resumed
    monkeypatch.chdir(project)
    for here in (".", "..", str(project)):
        with pytest.raises(OptionError, match="is the current folder or holds it"):
            check_output_dir(here)
    assert main(["demo", "-o", ".", "--quiet"]) == 2 and (project / "notes.txt").read_text() == "precious"
    empty = tmp_path / "empty"
    empty.mkdir()
    assert check_output_dir(empty) == empty
    for name in OUTPUT_MARKERS:                                            # each command's own folder
        own = tmp_path / f"own-{name}"
        own.mkdir()
        (own / name).write_text("{}")
        (own / "forces.csv").write_text("")
        assert check_output_dir(own) == own


def test_atomic_output_dir_creates_parent(tmp_path):
    out = tmp_path / "a" / "b" / "res"
    with atomic_output_dir(out) as tmp:
        (tmp / "x").write_text("1")
    assert (out / "x").read_text() == "1"


def test_a_writer_refuses_the_suffix_of_another_format(tmp_path):
    """``write_obj("mesh.ply", mesh)`` wrote OBJ text under a .ply name, which every reader then read as PLY and
    refused; each of write_obj / write_off / write_ply refuses another mesh format's suffix (pointing to
    write_any), and writes its own (in any case) or a name of no mesh format."""
    mesh = PolygonMesh.from_faces([[0, 0, 0], [1, 0, 0], [1, 1, 0.5], [0, 1, 0]], [[0, 1, 2, 3]])
    for writer, name, match in ((write_obj, "m.ply", "write_obj writes OBJ, not PLY; give a .obj path, or "
                                                     r"formfind\.formats\.write_any"),
                                (write_off, "m.obj", "write_off writes OFF, not OBJ"),
                                (write_ply, "m.vtp", "write_ply writes PLY, not VTP")):
        with pytest.raises(OptionError, match=rf"{name}: {match}"):
            writer(tmp_path / name, mesh)
    assert not list(tmp_path.iterdir())
    assert read_ply(write_ply(tmp_path / "m.PLY", mesh)).n_faces == 1
    assert write_obj(tmp_path / "m.txt", mesh).read_text().startswith("# formfind")
