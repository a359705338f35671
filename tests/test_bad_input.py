"""Bad input (issue 8): every error of the issue's list, through the Python API and through the command line.

Each error is checked for its type and for a message that names the offender (vertex, face, edge, field, file
and line) and the fix. On the command line (``formfind.cli.main``) every such error is exit code 2, exactly one
line on stderr, no traceback, and no output folder (nor a temporary sibling) left behind. The warnings of the
issue (unreferenced vertices, inconsistent orientation, a non-convex fixed boundary for the planar method) are
checked last; those that do not reach result.json / report.html today are strict xfails naming the gap.
"""
from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from formfind.cli import main
from formfind.errors import (FileFormatError, FormfindWarning, LoadError, MeshError, OptionError, SpecError,
                             SupportError)
from formfind.io import read_mesh
from formfind.loads import LoadCase
from formfind.mesh import PolygonMesh
from formfind.perfect import perfect_laplacian
from formfind.structures import load_structure
from formfind.supports import resolve_supports
from formfind.thrust import ThrustNetwork, form_find
from formfind.sweep import run_sweep


# ---------------------------------------------------------------------------------------------------- fixtures
def grid(nx=4, ny=4, rise=1.0):
    """(nx*ny, 3) vertices of a vault-like quad grid on [0, 1]^2 and its CCW quad faces."""
    xs, ys = np.meshgrid(np.linspace(0, 1, nx), np.linspace(0, 1, ny), indexing="ij")
    V = np.column_stack([xs.ravel(), ys.ravel(), rise * 16 * (xs * (1 - xs) * ys * (1 - ys)).ravel()])
    F = [[i * ny + j, (i + 1) * ny + j, (i + 1) * ny + j + 1, i * ny + j + 1]
         for i in range(nx - 1) for j in range(ny - 1)]
    return V, F


V, F = grid()
BOUNDARY = np.flatnonzero(PolygonMesh.from_faces(V, F).boundary_vertex_mask)


def obj_text(V, F, lines=()):
    out = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in np.asarray(V)]
    out += ["f " + " ".join(str(int(i) + 1) for i in f) for f in F]
    out += [f"l {a + 1} {b + 1}" for a, b in lines]
    return "\n".join(out) + "\n"


def sss_text(V, F, loads=None, pinned=None):
    """A .sss file (y up in the file: z -> -y)."""
    n = len(V)
    loads = np.zeros(n) if loads is None else loads
    pinned = np.zeros(n, dtype=int) if pinned is None else pinned
    out = [f"v {float(x)!r} {float(-z)!r} {float(y)!r} {float(ld)!r} {int(p)} 0"
           for (x, y, z), ld, p in zip(np.asarray(V), loads, pinned)]
    out += [f"f {len(f)} " + " ".join(str(int(i)) for i in f) for f in F]
    return "\n".join(out) + "\n"


def network(V=V, F=F, supports=BOUNDARY, **loads):
    return ThrustNetwork(PolygonMesh.from_faces(V, F), supports, LoadCase(**loads))


def cli_refuses(tmp_path, capsys, args, *needles):
    """Run the CLI; assert exit 2, one line on stderr holding every needle, no traceback, nothing left."""
    out = tmp_path / "result"
    before = {p.name for p in tmp_path.iterdir()}
    capsys.readouterr()
    try:
        code = main([*args, "-o", str(out), "--no-pictures"])
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, (needle, err)
    assert not out.exists()
    assert {p.name for p in tmp_path.iterdir()} == before, "a refused run left something behind"
    return err


def write(tmp_path, name, text):
    p = tmp_path / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text)
    return p


# ---------------------------------------------------------------------------------------------------- mesh
def test_empty_mesh(tmp_path, capsys):
    with pytest.raises(MeshError, match=r"the mesh is empty \(no vertices\); give a mesh with vertices"):
        PolygonMesh.from_faces(np.zeros((0, 3)), [])
    with pytest.raises(MeshError, match=r"no faces and no edges; give faces"):
        PolygonMesh.from_faces(V, [])
    p = write(tmp_path, "empty.obj", "")
    with pytest.raises(FileFormatError, match=r"empty\.obj: the file is empty; give a file that contains a mesh"):
        read_mesh(p)
    cli_refuses(tmp_path, capsys, ["solve", str(p)], "empty.obj", "the file is empty")
    p = write(tmp_path, "comments.obj", "# only a comment\n")
    cli_refuses(tmp_path, capsys, ["solve", str(p)], "comments.obj", "contains no vertex records", "give a mesh")


@pytest.mark.parametrize("value,label", [(np.nan, "nan"), (np.inf, "inf"), (-np.inf, "-inf")])
def test_non_finite_coordinates(tmp_path, capsys, value, label):
    bad = V.copy()
    bad[3, 1] = value
    with pytest.raises(MeshError, match=rf"vertex 3 has a non-finite coordinate \[0.0, {label}, 0.0\]; "
                                        rf"fix or remove it"):
        PolygonMesh.from_faces(bad, F)
    text = obj_text(V, F).splitlines()
    text[3] = f"v 0.0 {label} 0.0"
    p = write(tmp_path, "nonfinite.obj", "\n".join(text) + "\n")
    cli_refuses(tmp_path, capsys, ["solve", str(p)], "nonfinite.obj:4:", f"'{label}' is not a finite number",
                "fix the value")


def test_index_out_of_range(tmp_path, capsys):
    with pytest.raises(MeshError, match=r"face 9 refers to vertex 99, out of range 0\.\.15; fix the face's indices"):
        PolygonMesh.from_faces(V, F + [[0, 1, 99]])
    with pytest.raises(MeshError, match=r"line edge 0 \[0, 40\] refers to a vertex out of range 0\.\.15; fix"):
        PolygonMesh.from_faces(V, F, lines=[[0, 40]])
    p = write(tmp_path, "range.obj", obj_text(V, F + [[0, 1, 99]]))
    cli_refuses(tmp_path, capsys, ["solve", str(p)], "range.obj:26:", "vertex 100, out of range 1..16",
                "fix the index")


def test_face_with_repeated_vertex(tmp_path, capsys):
    faces = F[:-1] + [[10, 14, 10, 11]]
    with pytest.raises(MeshError, match=r"face 8 visits vertex 10 more than once; .*split it into simple polygons"):
        PolygonMesh.from_faces(V, faces)
    p = write(tmp_path, "repeat.obj", obj_text(V, faces))
    cli_refuses(tmp_path, capsys, ["solve", str(p)], "repeat.obj", "face 8 visits vertex 10 more than once",
                "split it")


def test_face_with_fewer_than_three_vertices(tmp_path, capsys):
    with pytest.raises(MeshError, match=r"face 9 has 2 vertices; a face needs at least three .*use a line edge"):
        PolygonMesh.from_faces(V, F + [[0, 1]])
    p = write(tmp_path, "two.obj", obj_text(V, F) + "f 1 2\n")
    cli_refuses(tmp_path, capsys, ["solve", str(p)], "two.obj:26:", "face record has 2 vertices",
                "use an 'l' record")


def test_zero_length_edge(tmp_path, capsys):
    bad = V.copy()
    bad[5] = bad[4]
    with pytest.raises(MeshError, match=r"edge \(4, 5\) has zero length \(vertices 4 and 5 coincide\); merge the"):
        PolygonMesh.from_faces(bad, F)
    p = write(tmp_path, "zero.obj", obj_text(bad, F))
    cli_refuses(tmp_path, capsys, ["solve", str(p)], "zero.obj", "edge (4, 5) has zero length", "merge the two")


def test_duplicate_edges():
    with pytest.raises(MeshError, match=r"line edge 0 \[0, 5\] is a duplicate edge .*; remove it"):
        PolygonMesh.from_faces(V, F, lines=[[0, 5], [5, 0]])
    with pytest.raises(MeshError, match=r"line edge 0 \[0, 1\] is a duplicate edge \(given twice, or also a face "
                                        r"edge\); remove it"):
        PolygonMesh.from_faces(V, F, lines=[[0, 1]])


def test_duplicate_edges_in_a_file_are_refused(tmp_path, capsys):
    p = write(tmp_path, "dupedge.obj", obj_text(V, F, lines=[(0, 5), (0, 5)]))
    cli_refuses(tmp_path, capsys, ["solve", str(p)], "dupedge.obj", "duplicate edge")


def test_duplicate_faces(tmp_path, capsys):
    faces = F + [F[2][::-1]]
    with pytest.raises(MeshError, match=r"faces 2 and 9 are duplicates \(same vertices\); remove one of them"):
        PolygonMesh.from_faces(V, faces)
    p = write(tmp_path, "dupface.obj", obj_text(V, faces))
    cli_refuses(tmp_path, capsys, ["solve", str(p)], "dupface.obj", "faces 2 and 9 are duplicates", "remove one")


def test_non_manifold_edge(tmp_path, capsys):
    Vn = np.vstack([V, [[0.5, 0.5, 1.0]]])
    faces = F + [[5, 6, 16]]
    with pytest.raises(MeshError, match=r"edge \(5, 6\) is non-manifold: it is shared by 3 faces \[1, 4, 9\]; an "
                                        r"edge may border at most two faces"):
        PolygonMesh.from_faces(Vn, faces)
    p = write(tmp_path, "nonmanifold.obj", obj_text(Vn, faces))
    cli_refuses(tmp_path, capsys, ["solve", str(p)], "nonmanifold.obj", "edge (5, 6) is non-manifold",
                "at most two faces")


# ---------------------------------------------------------------------------------------------------- supports
def two_components():
    V2 = np.vstack([V, V + [5.0, 0.0, 0.0]])
    F2 = F + [[a + 16 for a in f] for f in F]
    return V2, F2


def test_component_without_support(tmp_path, capsys):
    V2, F2 = two_components()
    net = network(V2, F2, BOUNDARY)
    with pytest.raises(SupportError, match=r"connected component 1 \(containing vertex 16\) has no support: the "
                                           r"system would be singular; add a support there"):
        form_find(net)
    with pytest.raises(SupportError, match=r"component 1 \(containing vertex 16\) has no fixed vertex.*fix at least"):
        perfect_laplacian(net.mesh, fixed=BOUNDARY)
    p = write(tmp_path, "twoparts.obj", obj_text(V2, F2))
    cli_refuses(tmp_path, capsys, ["solve", str(p), "--supports", "near:0,0,0:0.5"],
                "connected component 1 (containing vertex 16) has no support", "add a support")


def test_no_supports(tmp_path, capsys):
    with pytest.raises(SupportError, match=r"no supports: the system would be singular; give supports "
                                           r"\(--supports RULE"):
        form_find(network(supports=[]))
    with pytest.raises(SupportError, match=r"the support list is empty; give at least one vertex index"):
        resolve_supports(PolygonMesh.from_faces(V, F), [])
    p = write(tmp_path, "nopins.sss", sss_text(V, F))
    cli_refuses(tmp_path, capsys, ["solve", str(p)], "no supports", "--supports RULE")
    p = write(tmp_path, "vault.obj", obj_text(V, F))
    cli_refuses(tmp_path, capsys, ["solve", str(p), "--supports", "below:-5"],
                "support rule 'below:-5' selects no vertex", "widen the rule")


def test_all_vertices_supported(tmp_path, capsys):
    with pytest.raises(SupportError, match=r"every vertex is supported: nothing to find; free some vertices"):
        form_find(network(supports=np.arange(16)))
    with pytest.raises(SupportError, match=r"every vertex is fixed: nothing to solve for; free some vertices"):
        perfect_laplacian(PolygonMesh.from_faces(V, F), fixed=np.arange(16))
    p = write(tmp_path, "vault.obj", obj_text(V, F))
    cli_refuses(tmp_path, capsys, ["solve", str(p), "--supports", ",".join(map(str, range(16)))],
                "every vertex is supported", "free some vertices")


def test_a_region_rule_that_holds_every_vertex_names_the_rule(tmp_path, capsys):
    """A region rule in the wrong units (``near:0,0,0:2`` on hex.sss, 1.3 m across) held every vertex, and solve
    and perfect said only "every vertex is supported / fixed": the rule, the count and the mesh's extent are named
    now, as a rule that selects no vertex was."""
    p = write(tmp_path, "vault.obj", obj_text(V, F))
    for argv in (["solve", str(p), "--supports", "box:-1,-1,-1,2,2,2"],
                 ["perfect", str(p), "--fixed", "outer+near:0,0,0:5"]):
        cli_refuses(tmp_path, capsys, argv, f"support rule '{argv[-1]}' selects every vertex (16 of 16): free some "
                    "vertices; the mesh spans x 0..1, y 0..1, z 0..0.790123 m: narrow the rule")
    with pytest.raises(SupportError, match=r"support rule 'below:1' selects every vertex \(16 of 16\)"):
        ThrustNetwork(PolygonMesh.from_faces(V, F), "below:1")
    mesh = PolygonMesh.from_faces(V, F)
    assert len(ThrustNetwork(mesh, "outer+below:0.5").supports) == 12     # some left free: no error


# -------------------------------------------------------------------- Python inputs of the wrong kind
@pytest.mark.parametrize("build, error, message", [
    # a cast truncated 2.5 to the vertex 2 (and 2.7 in an (f, d) array), read True as the vertex 1, or ended in a
    # raw numpy ValueError / TypeError before
    (lambda: PolygonMesh.from_faces(V, [[0, 1, 5.5, 4]]), MeshError, r"faces must be integer vertex indices, got 5\.5"),
    (lambda: PolygonMesh.from_faces(V, np.array([[0, 1, 5, 4.7]])), MeshError, r"faces must be integer .*, got 4\.7"),
    (lambda: PolygonMesh.from_faces(V, [["0", "1", "5", "4"]]), MeshError,
     "faces must be integer vertex indices, got text such as '0'"),
    (lambda: PolygonMesh.from_faces(V, [[True, False, True]]), MeshError, "got booleans such as True"),
    (lambda: PolygonMesh.from_faces(V, 3), MeshError, "faces must be a list of faces"),
    # a face nested one level deep was flattened, then "face offsets are inconsistent ... build the mesh with
    # from_faces" (it was built with from_faces)
    (lambda: PolygonMesh.from_faces(V, [[0, 1, 5, 4], [[1, 2, 6, 5]]]), MeshError,
     r"face 1 is not a flat sequence of vertex indices \(shape \(1, 4\)\); give each face as a list of indices"),
    (lambda: PolygonMesh.from_faces([["a", "b", "c"]] * 3, [[0, 1, 2]]), MeshError,
     "vertices must be numbers \\(m\\), got text such as 'a'"),
    (lambda: PolygonMesh.from_faces([[0, 0, 0], [1, 0]], [[0, 1, 2]]), MeshError,
     r"vertices must be an \(n, 3\) array of numbers"),
    (lambda: PolygonMesh.from_faces(V.astype(complex), F), MeshError, "got complex numbers"),
    (lambda: PolygonMesh.from_faces(V, F, lines=[[0, 1, 2]]), MeshError, r"lines must be \(l, 2\) pairs"),
    (lambda: PolygonMesh.from_faces(V, F, lines=[[0, 3.5]]), MeshError, r"lines must be integer .*, got 3\.5"),
    (lambda: ThrustNetwork(PolygonMesh.from_faces(V, F), [0.5, 3.2]), SupportError,
     r"supports must be integer vertex indices, got 0\.5"),
    (lambda: ThrustNetwork(PolygonMesh.from_faces(V, F), ["a"]), SupportError,
     "supports must be integer vertex indices, got text"),
    # a list of rules: one string is a rule (it said only "got text such as 'corners'")
    (lambda: ThrustNetwork(PolygonMesh.from_faces(V, F), ["corners", "below:0"]), SupportError,
     r"supports must be integer vertex indices, got text \['corners', 'below:0'\]; a support rule is one string, "
     r"rules combined with \+ \('corners\+below:0'\)"),
    (lambda: ThrustNetwork(PolygonMesh.from_faces(V, F), np.ones(5, dtype=bool)), SupportError,
     r"a boolean support mask must have shape \(16,\)"),
    # n numbers, each 0 or 1 (a mask of numbers, e.g. (z < 0.1).astype(int)) held the vertices 0 and 1 only: a
    # converged network on the wrong supports
    (lambda: ThrustNetwork(network().mesh, network().mesh.boundary_vertex_mask.astype(int)), SupportError,
     r"supports has one value per vertex \(16\), each 0 or 1: that is a support mask of numbers, .*"
     r"np.asarray\(values, dtype=bool\)"),
    (lambda: perfect_laplacian(network().mesh, fixed=np.ones(16)), SupportError,
     r"fixed has one value per vertex \(16\), each 0 or 1: that is a fixed mask"),
    (lambda: ThrustNetwork(None, [0]), MeshError, "mesh must be a PolygonMesh, not NoneType"),
    # a Structure or a network where a mesh is meant: "read one with read_mesh_file(path).mesh", of no help
    (lambda: perfect_laplacian(network()), MeshError, r"not ThrustNetwork: pass its mesh \(network.mesh\)"),
    # a mistyped load field was dataclasses.replace's bare TypeError
    (lambda: network().replaced(supports="corners", thicknes=0.2), LoadError,
     "'thicknes' is not a load field \\(did you mean 'thickness'\\?\\); the fields of a LoadCase are thickness, "),
    # a name cut short got difflib's nearest short name ('live': did you mean 'given'?)
    (lambda: network().replaced(live=1.5), LoadError, "'live' is not a load field \\(did you mean 'live_load'\\?\\)"),
    # PolygonMesh(V, F), as a scripter writes it first, was "missing 1 required positional argument"
    (lambda: PolygonMesh(V, F), MeshError, r"PolygonMesh\(vertices, face_offsets, face_indices\) takes the packed "
                                           r"faces; build a mesh from a list of faces with PolygonMesh.from_faces"),
    (lambda: ThrustNetwork("vault.obj", [0]), MeshError, r"mesh must be a PolygonMesh, not str: read one with "
                                                         r"formfind.read_mesh_file\(path\).mesh .*"
                                                         r"ThrustNetwork.from_file\(path\)"),
    (lambda: ThrustNetwork(PolygonMesh.from_faces(V, F), [0], {"thickness": 0.1}), LoadError,
     "loads must be a LoadCase, not dict"),
    (lambda: form_find(network(thickness="0.1")), LoadError, "thickness must be a number, got text such as '0.1'"),
    (lambda: form_find(network(thickness=True)), LoadError, "thickness must be a number, got booleans"),
    (lambda: form_find(network(unit_weight="20")), LoadError, "unit_weight must be a number, got text"),
    (lambda: form_find(network(live_load=[1.0, 2.0])), LoadError, r"live_load must be one number, got shape \(2,\)"),
    (lambda: form_find(network(point_loads="x")), LoadError, "point_loads must be a number, got text"),
    (lambda: form_find(network(self_weight="no")), LoadError, "self_weight must be True or False, got 'no'"),
    (lambda: form_find(network(), callback=3), OptionError, "callback must be a function"),
    (lambda: perfect_laplacian(network().mesh, callback="print"), OptionError, "callback must be a function"),
    (lambda: perfect_laplacian(network().mesh, fixed=[0, 1.5, 3]), SupportError, r"fixed must be integer .*got 1\.5"),
    # a raw TypeError from pathlib before
    (lambda: run_sweep(None, "never"), SpecError, "a sweep spec is a .toml / .json path, a dict or a SweepSpec, not "
                                                  "NoneType"),
])
def test_python_inputs_of_the_wrong_kind(build, error, message):
    """Meshes, supports, loads and callbacks built in Python are checked for their kind, not only their values:
    a fraction, a boolean or a text where a vertex index or a number is meant is a typed error naming it."""
    with pytest.raises(error, match=message):
        build()


def _arch(**kw):
    from formfind.assess import semicircular_arch
    return semicircular_arch(**kw)


def _param(*args, **kw):
    from formfind.param import parameterize
    return parameterize(*args, **kw)


def _force_diagram(mesh):
    from formfind.dual import force_diagram
    return force_diagram(mesh, V, np.ones(3), np.zeros(16, dtype=bool))


@pytest.mark.parametrize("build, error, message", [
    # raw AttributeErrors (None for a mesh), a truthy "no", a misleading "at least 4" for 2.5 and a raw
    # TypeError for a text thickness before
    (lambda: perfect_laplacian(None), MeshError, "mesh must be a PolygonMesh, not NoneType"),
    (lambda: _param(None), MeshError, "mesh must be a PolygonMesh, not NoneType"),
    (lambda: _force_diagram(V), MeshError, "mesh must be a PolygonMesh, not ndarray"),
    (lambda: _param(PolygonMesh.from_faces(V, F), compare="no"), OptionError, "compare must be True or False"),
    (lambda: _arch(n_voussoirs=2.5), OptionError, "n_voussoirs must be a whole number >= 4, got 2.5"),
    (lambda: _arch(thickness="0.1"), OptionError, "thickness must be a positive number, got '0.1'"),
    (lambda: _arch(radius=1.0, thickness=2.5), OptionError, "thickness must be below 2 radius"),
    (lambda: _arch(unit_weight=-20.0), OptionError, "unit_weight must be a positive number"),
])
def test_other_entry_points_check_their_inputs(build, error, message):
    with pytest.raises(error, match=message):
        build()


def test_supports_as_a_mask_or_a_rule():
    """A boolean mask of the supported vertices was cast to the indices 0 and 1 (a wrong network, converged);
    it is now the mask, and a rule string is the rule, as ``--supports`` reads it."""
    mesh = PolygonMesh.from_faces(V, F)
    mask = mesh.boundary_vertex_mask
    for given in (mask, "outer", BOUNDARY.astype(float), list(BOUNDARY), set(BOUNDARY.tolist())):
        np.testing.assert_array_equal(ThrustNetwork(mesh, given).supports, BOUNDARY)   # a set: "got set {...}"
    ra, rb = form_find(ThrustNetwork(mesh, mask)), form_find(ThrustNetwork(mesh, BOUNDARY))
    assert ra.converged and np.array_equal(ra.vertices, rb.vertices)


def test_load_fields_given_to_the_network():
    """``ThrustNetwork(mesh, "outer", thickness=0.2)`` was the dataclass's bare TypeError ("unexpected keyword
    argument 'thickness'"); load fields given there replace those of ``loads``, and a mistyped one is named."""
    mesh = PolygonMesh.from_faces(V, F)
    direct = ThrustNetwork(mesh, "outer", thickness=0.2, name="vault")
    assert direct.loads == LoadCase(thickness=0.2) and direct.name == "vault"
    over = ThrustNetwork(mesh, "outer", LoadCase(unit_weight=25.0), live_load=1.5)
    assert (over.loads.unit_weight, over.loads.live_load, over.loads.thickness) == (25.0, 1.5, 0.1)
    np.testing.assert_array_equal(form_find(direct).vertices,
                                  form_find(ThrustNetwork(mesh, "outer", LoadCase(thickness=0.2))).vertices)
    with pytest.raises(LoadError, match=r"'thicknes' is not a load field \(did you mean 'thickness'\?\)"):
        ThrustNetwork(mesh, "outer", thicknes=0.2)


def test_supports_given_as_unknown_indices(tmp_path, capsys):
    mesh = PolygonMesh.from_faces(V, F)
    with pytest.raises(SupportError, match=r"support 99 is not a vertex of the mesh \(valid 0\.\.15\); fix the"):
        ThrustNetwork(mesh, [0, 99])
    with pytest.raises(SupportError, match=r"support -1 is not a vertex"):
        ThrustNetwork(mesh, [-1, 3])
    with pytest.raises(SupportError, match=r"vertex index 99 is out of range \(the mesh has vertices 0\.\.15; "
                                           r"indices are 0-based\)"):
        resolve_supports(mesh, [0, 99])
    with pytest.raises(SupportError, match=r"fixed vertex 16 does not exist \(valid 0\.\.15\)"):
        perfect_laplacian(mesh, fixed=[0, 16])
    p = write(tmp_path, "vault.obj", obj_text(V, F))
    cli_refuses(tmp_path, capsys, ["solve", str(p), "--supports", "0,3,99"], "vertex index 99 is out of range",
                "0-based")
    s = write(tmp_path, "supports.txt", "0\n3\n77\n")
    cli_refuses(tmp_path, capsys, ["solve", str(p), "--supports", f"file:{s}"], "supports.txt:3:",
                "vertex index 77 is out of range")


# ---------------------------------------------------------------------------------------------------- loads
@pytest.mark.parametrize("field,value,flag,needle", [
    ("thickness", -1.0, "--thickness", "thickness must be a finite number >= 0 (m), got -1.0"),
    ("thickness", np.nan, "--thickness", "thickness must be a finite number >= 0 (m), got nan"),
    ("thickness", np.inf, "--thickness", "thickness must be a finite number >= 0 (m), got inf"),
    ("unit_weight", -2.0, "--unit-weight", "unit_weight must be a finite number >= 0, got -2.0"),
    ("unit_weight", np.inf, "--unit-weight", "unit_weight must be a finite number >= 0, got inf"),
    ("unit_weight", np.nan, "--unit-weight", "unit_weight must be a finite number >= 0, got nan"),
    ("live_load", -1.0, "--live-load", "live_load must be a finite number >= 0, got -1.0"),
])
def test_negative_or_non_finite_thickness_unit_weight_loads(tmp_path, capsys, field, value, flag, needle):
    with pytest.raises(LoadError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        form_find(network(**{field: value}))
    p = write(tmp_path, "vault.obj", obj_text(V, F))
    cli_refuses(tmp_path, capsys, ["solve", str(p), flag, str(value)], needle)


@pytest.mark.parametrize("value", [-2.0, np.inf, np.nan])
def test_negative_or_non_finite_point_loads(tmp_path, capsys, value):
    pl = np.zeros(16)
    pl[5] = value
    with pytest.raises(LoadError, match=rf"point_loads at vertex 5 is {value}; loads must be finite and >= 0"):
        form_find(network(point_loads=pl))
    with pytest.raises(LoadError, match=r"point_loads has shape \(3,\); give one value per vertex \(16\)"):
        form_find(network(point_loads=np.ones(3)))
    if np.isfinite(value):  # a .sss file stores finite loads (non-finite values are a format error)
        pinned = np.isin(np.arange(16), BOUNDARY)
        p = write(tmp_path, "loads.sss", sss_text(V, F, loads=pl, pinned=pinned))
        cli_refuses(tmp_path, capsys, ["solve", str(p)], "loads at vertex 5 is -2.0", "finite and >= 0")


def test_zero_total_load(tmp_path, capsys):
    with pytest.raises(LoadError, match=r"the total load is zero: a thrust network needs a load \(thickness and "
                                        r"unit weight > 0"):
        form_find(network(thickness=0.0))
    p = write(tmp_path, "vault.obj", obj_text(V, F))
    cli_refuses(tmp_path, capsys, ["solve", str(p), "--unit-weight", "0"], "the total load is zero",
                "thickness and unit weight > 0")


def test_loads_only_on_supports_or_a_line_load_without_lines(tmp_path, capsys):
    """Loads only on supported vertices were refused as "the best thrust scale is not positive: ... free vertices
    hang below their supports", which they do not; and a line load on a mesh without face-less edges was ignored
    without a word (a solve of the self-weight alone). Both name the cause now, in Python and in a spec."""
    on_support = np.zeros(16)
    on_support[BOUNDARY[0]] = 10.0
    with pytest.raises(LoadError, match=r"every load is on a supported vertex \(10 kN in all, carried straight into "
                                        r"the supports\): the free vertices carry none"):
        form_find(network(self_weight=False, point_loads=on_support))
    for kwargs in ({}, {"method": "ipopt"}, {"fixed_plan": True}):
        with pytest.raises(LoadError, match=r"line_load 2 kN/m acts on face-less line edges \(arches, cable nets\), "
                                            r"and this mesh has none, so it would carry nothing; for a load on the "
                                            r"faces give live_load"):
            form_find(network(line_load=2.0), **kwargs)
    from formfind.structures import load_structure
    root = Path(__file__).resolve().parent.parent / "structures"
    text = (root / "pavilion-vault.toml").read_text()
    assert "[loads]" in text
    (tmp_path / "lined.toml").write_text(text.replace("[loads]", "[loads]\nline_load = 2.0", 1))
    with pytest.raises(SpecError, match=r"field 'loads.line_load' = 2 kN/m acts on face-less line edges"):
        load_structure(tmp_path / "lined.toml", size=100)
    arch = form_find(load_structure("arch"))         # an arch's line load is its own
    assert arch.converged
    # the converse on a line network (the arch): a live load and a thickness were ignored without a word
    with pytest.raises(LoadError, match=r"live_load 2 kN/m2 acts on the faces' plan area, and this mesh has no "
                                        r"faces, so it would carry nothing; for a load along its edges give line_load"):
        form_find(ThrustNetwork.from_structure(load_structure("arch")).replaced(live_load=2.0))
    out = tmp_path / "arch"
    cli_refuses(tmp_path, capsys, ["solve", "arch", "--thickness", "0.5", "--unit-weight", "20"],
                "--thickness and --unit-weight set the self-weight of faces, and arch has none (a line network: "
                "its loads are its line load and point loads); drop them")
    cli_refuses(tmp_path, capsys, ["solve", "arch", "--live-load", "2"], "live_load 2 kN/m2 acts on the faces'")
    from formfind.sweep import run_sweep
    # a sweep of the arch's thickness, every variant of which would refuse it, is refused when the spec is read;
    # with a structure that has faces beside it, the arch's variants are error rows
    with pytest.raises(SpecError, match=r"field 'parameters.thickness' sets the self-weight of faces, and arch is "
                                        r"a line network .*every variant would refuse it"):
        run_sweep({"base": {"structure": "arch"}, "parameters": {"thickness": [0.1, 0.3]}}, out, workers=0)
    assert not out.exists()
    swept = run_sweep({"base": {"structure": "arch", "size": 25},
                       "parameters": {"structure": ["arch", "pavilion-vault"], "thickness": [0.1]}}, out,
                      workers=0, plots=False)
    rows = {r["structure"]: r for r in swept.rows}
    assert "thickness sets the self-weight of faces" in rows["arch"]["error"] and rows["pavilion-vault"]["converged"]


# ---------------------------------------------------------------------------------------------------- options
@pytest.mark.parametrize("kwargs, message", [
    (dict(tol="1e-6"), "tol must be a positive number, got '1e-6'"),        # a raw numpy TypeError before
    (dict(tol=float("nan")), "tol must be a positive number, got nan"),
    (dict(max_iters=2.5), "max_iters must be a whole number >= 1, got 2.5"),  # ran 3 iterations before
    (dict(max_iters=True), "max_iters must be a whole number >= 1, got True"),
    (dict(max_iters=0), "max_iters must be a whole number >= 1, got 0"),
    (dict(time_limit=-1), "time_limit must be a positive number, got -1"),   # ran, status time_limit, before
    (dict(time_limit="10"), "time_limit must be a positive number, got '10'"),
    (dict(memory=0), "memory must be a whole number >= 1, got 0"),
    (dict(weight_floor=0.0), "weight_floor must be a positive number, got 0.0"),
    (dict(weight_floor=2.0), r"weight_floor must be in \(0, 1e-6\), got 2.0"),
    (dict(method="ipopt", tol="x"), "tol must be a positive number, got 'x'"),   # the ipopt path too
])
def test_numeric_options_of_the_wrong_kind(kwargs, message):
    """Every numeric option of form_find and perfect_laplacian is checked before a run: a string, a bool, a
    fraction where a count is meant, NaN, zero or a negative number is an OptionError naming the option; whole
    floats (3000.0, from a JSON spec) are counts."""
    net = network()
    with pytest.raises(OptionError, match=message):
        form_find(net, **kwargs)
    if "method" not in kwargs:
        with pytest.raises(OptionError, match=message):
            perfect_laplacian(net.mesh, **kwargs)
    assert form_find(net, max_iters=3.0).iterations <= 3


@pytest.mark.parametrize("kwargs, message", [
    (dict(rise="2"), "rise must be a positive number of metres, got '2'"),     # a raw numpy TypeError before
    (dict(rise=True), "rise must be a positive number of metres, got True"),   # ran with a rise of 1 m before
    (dict(ridge=-1.0), "ridge must be a positive number, got -1.0"),          # a non-convex QP before
    (dict(ridge="x"), "ridge must be a positive number, got 'x'"),
    (dict(fixed_plan="no"), "fixed_plan must be True or False, got 'no'"),     # "no" switched it on before
    (dict(update_loads="yes"), "update_loads must be True or False, got 'yes'"),
    (dict(record_iterates=2), "record_iterates must be True or False, got 2"),
    (dict(method="ipopt", fixed_plan="no"), "fixed_plan must be True or False"),
])
def test_thrust_options_of_the_wrong_kind(kwargs, message):
    """The rise, the fixed-plan QP's ridge and the yes/no options of form_find are checked before a run: a
    truthy string must not switch an option on."""
    with pytest.raises(OptionError, match=message):
        form_find(network(), **kwargs)
    assert form_find(network(), fixed_plan=np.bool_(False), max_iters=2).iterations <= 2   # numpy's bool is one


@pytest.mark.parametrize("kwargs, message", [
    (dict(normalise="yes"), "normalise must be True or False, got 'yes'"),
    (dict(check_existence=1), "check_existence must be True or False, got 1"),
    (dict(record_iterates="no"), "record_iterates must be True or False, got 'no'"),
])
def test_perfect_options_of_the_wrong_kind(kwargs, message):
    with pytest.raises(OptionError, match=message):
        perfect_laplacian(network().mesh, **kwargs)


def test_param_weight_floor_of_the_wrong_kind():
    from formfind.param import ParamOptions
    with pytest.raises(OptionError, match=r"weight_floor must be in \[0, 1\).*got 'x'"):   # a raw ValueError before
        ParamOptions(weight_floor="x")
    with pytest.raises(OptionError, match=r"weight_floor must be in \[0, 1\).*got True"):
        ParamOptions(weight_floor=True)


def test_unknown_option_names(tmp_path, capsys):
    net = network()
    with pytest.raises(OptionError, match=r"unknown option\(s\) bogus for ThrustOptions; valid: accel, backend"):
        form_find(net, bogus=3)
    with pytest.raises(OptionError, match=r"unknown option\(s\) frobnicate for PerfectOptions; valid: accel"):
        perfect_laplacian(net.mesh, frobnicate=True)
    # the network's own fields were "unknown option(s) supports for ThrustOptions", without where they go
    with pytest.raises(OptionError, match=r"^supports: a field of the network, not an option of form_find: "
                                          r"form_find\(network.replaced\(supports=...\)\)"):
        form_find(net, supports="corners")
    with pytest.raises(OptionError, match=r"^thickness, live_load: fields of the network, not an option of "
                                          r"form_find: form_find\(network.replaced\(thickness=..., live_load=...\)\)"):
        form_find(net, thickness=0.2, live_load=1.0, tol=1e-6)
    with pytest.raises(OptionError, match=r"^supports: not an option of perfect_laplacian; its held vertices are "
                                          r"fixed= .*perfect_laplacian\(mesh, fixed='outer'\)"):
        perfect_laplacian(net.mesh, supports="outer")      # formfind perfect takes --supports for --fixed
    with pytest.raises(OptionError, match=r"unknown accel 'andersen' \(did you mean 'anderson'\?\); choose one of "
                                          r"auto, anderson, newton, none"):
        form_find(net, accel="andersen")
    with pytest.raises(OptionError, match=r"unknown method 'newton'; choose update or ipopt"):
        form_find(net, method="newton")
    with pytest.raises(OptionError, match=r"unknown solver backend 'mumps'; choose one of auto"):
        form_find(net, backend="mumps")
    with pytest.raises(OptionError, match=r"unknown support rule 'outter'.*did you mean 'outer'"):
        resolve_supports(net.mesh, "outter")
    p = write(tmp_path, "vault.obj", obj_text(V, F))
    cli_refuses(tmp_path, capsys, ["solve", str(p), "--bogus", "3"], "unrecognized arguments: --bogus",
                "formfind --help")
    cli_refuses(tmp_path, capsys, ["solve", str(p), "--supports", "outter"], "unknown support rule 'outter'",
                "did you mean 'outer'")
    cli_refuses(tmp_path, capsys, ["solve", str(p), "--backend", "mumps"], "unknown solver backend 'mumps'")


# ---------------------------------------------------------------------------------------------------- files
FILES = {
    "truncated.off": ("OFF\n16 9 0\n" + "".join(f"{x!r} {y!r} {z!r}\n" for x, y, z in V[:10].tolist()),
                      ["truncated.off:12:", "declares 16 vertices but the file has only 10", "truncated"]),
    "truncated.obj": (obj_text(V, F)[:-7], ["truncated.obj:25:", "face record has 2 vertices"]),
    "truncated.ply": (b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                      b"property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                      b"0 0 0\n1 0 0\n1 1 0\n", ["truncated.ply:", "vertex"]),
    "binary.obj": (b"\x00\x01\x02v 1 2 3\n\xff\xfe", ["binary.obj:1:", "binary data", "check the file"]),
    "binary.ply": (b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                   b"property float z\nend_header\n\x00\x00", ["binary.ply:", "byte 115", "truncated"]),
    "ply-content.off": ("ply\nformat ascii 1.0\nelement vertex 3\n", ["ply-content.off:1:", "not an OFF header",
                                                                     "starts with 'OFF'"]),
    "off-content.ply": ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", ["off-content.ply:1:",
                                                                     "does not start with 'ply'"]),
    # unknown word records are skipped (as every OBJ reader does): the whole file is the problem, no line
    "stl-content.obj": ("solid x\nfacet normal 0 0 1\n", ["stl-content.obj:", "contains no vertex records"]),
    "garbled.sss": ("v 0 0 0 0 1 0\nv 1 0 0 zero 1 0\n", ["garbled.sss:2:", "'zero' is not a number"]),
}


@pytest.mark.parametrize("name", sorted(FILES))
def test_truncated_binary_or_wrong_format_file(tmp_path, capsys, name):
    data, needles = FILES[name]
    p = write(tmp_path, name, data)
    with pytest.raises(FileFormatError) as info:
        if name.endswith(".sss"):
            from formfind.io import read_sss
            read_sss(p)
        else:
            read_mesh(p)
    msg = str(info.value)
    assert info.value.path == str(p)
    for needle in needles:
        assert needle in msg, (needle, msg)
    # the line, the byte offset in binary data, or a whole-file problem
    assert info.value.line is not None or "byte" in msg or "contains no" in msg
    cli_refuses(tmp_path, capsys, ["solve", str(p)], *needles)


# ---------------------------------------------------------------------------------------------------- specs
SPEC = """name = "my-vault"
description = "a test spec"
generator = "pavilion-vault"
supports = "outer"
size = 60

[parameters]
span = 6.0
rise = 1.5

[loads]
thickness = 0.1
unit_weight = 20.0
"""


@pytest.mark.parametrize("edit,needles", [
    (lambda s: s.replace('generator = "pavilion-vault"\n', ""),
     ["field 'generator' is missing", "a spec needs name, description, generator"]),
    (lambda s: s.replace("size = 60", 'size = "big"'), ["field 'size' must be an integer vertex count >= 10",
                                                       "got"]),
    (lambda s: s.replace("thickness = 0.1", 'thickness = "thick"'),
     ["field 'loads.thickness' must be a number (m)", "write e.g. thickness = 0.1"]),
    (lambda s: s.replace("size = 60", "sise = 60\nsize = 60"), ["field 'sise' is not a spec field",
                                                                "valid fields"]),
    (lambda s: s.replace("rise = 1.5", "rise = [1.5]"), ["field 'parameters.rise' must be a number"]),
    (lambda s: s.replace('supports = "outer"', "supports = 3"), ["field 'supports' must be a support rule"]),
    (lambda s: s + "oops = = 1\n", ["not valid TOML", "fix the syntax"]),
], ids=["missing-generator", "size-string", "thickness-string", "unknown-field", "rise-list", "supports-int",
        "syntax"])
def test_spec_with_missing_or_mistyped_field(tmp_path, capsys, edit, needles):
    p = write(tmp_path, "my-vault.toml", edit(SPEC))
    with pytest.raises(SpecError) as info:
        load_structure(p)
    for needle in [str(p)] + needles:
        assert needle in str(info.value), (needle, str(info.value))
    cli_refuses(tmp_path, capsys, ["solve", str(p)], "my-vault.toml", *needles)


def test_valid_spec_runs(tmp_path):
    """The spec the bad ones are made from is good: the errors above come from the edits."""
    p = write(tmp_path, "my-vault.toml", SPEC)
    assert load_structure(p).mesh.n_vertices >= 30
    assert main(["solve", str(p), "-o", str(tmp_path / "ok"), "--no-pictures", "--quiet"]) == 0


def test_flat_input_without_rise(tmp_path, capsys):
    flat = V.copy()
    flat[:, 2] = 0.0
    with pytest.raises(OptionError, match=r"the input is flat \(a form diagram in plan\): give the target rise "
                                          r"with --rise H \(m; rise=H in Python, rise = H under \[method\] in a "
                                          r"sweep spec\)"):
        form_find(network(flat))
    with pytest.raises(OptionError, match=r"rise must be a positive number of metres, got -1"):
        form_find(network(flat), rise=-1.0)
    p = write(tmp_path, "flat.obj", obj_text(flat, F))
    cli_refuses(tmp_path, capsys, ["solve", str(p)], "the input is flat", "--rise H")
    assert main(["solve", str(p), "--rise", "0.3", "-o", str(tmp_path / "ok"), "--no-pictures", "--quiet"]) == 0


def test_ipopt_refuses_what_its_program_does_not_model(tmp_path, capsys):
    """The IPOPT baseline finds the network closest to the input under the input's loads: a flat input (whose
    closest network needs unbounded forces: IPOPT used to run 361 iterations to a flat state, status
    Search_Direction_Becomes_Too_Small), a rise or a load update would be silently ignored, so each is refused."""
    flat = V.copy()
    flat[:, 2] = 0.0
    with pytest.raises(OptionError, match=r"the input is flat \(a form diagram in plan\): .* IPOPT baseline .* "
                                          r"use --method update with --rise H"):
        form_find(network(flat), method="ipopt")
    with pytest.raises(OptionError, match=r"rise=0.3 is not an option of method ipopt: .* drop --rise, or use "
                                          r"--method update"):
        form_find(network(), method="ipopt", rise=0.3)
    with pytest.raises(OptionError, match=r"update_loads is not an option of method ipopt: .* drop "
                                          r"--update-loads"):
        form_find(network(), method="ipopt", update_loads=True)
    # recording iterates gave no iterates.npz and no word why (IPOPT's iterates are not exact pairs)
    with pytest.raises(OptionError, match=r"record_iterates is not an option of method ipopt: .* not exact"):
        form_find(network(), method="ipopt", record_iterates=True)
    p = write(tmp_path, "flat.obj", obj_text(flat, F))
    cli_refuses(tmp_path, capsys, ["solve", str(p), "--method", "ipopt", "--rise", "0.3"], "not an option of method ipopt")
    cli_refuses(tmp_path, capsys, ["solve", str(p), "--method", "ipopt"], "the input is flat", "--method update")


# ---------------------------------------------------------------------------------------------------- warnings
def unreferenced_vault():
    return np.vstack([V, [[3.0, 3.0, 3.0]]]), F


def test_sss_loads_with_load_options_warn(tmp_path, capsys):
    """A .sss file's stored loads replace the computed ones where given: --live-load (or --thickness) then changed
    nothing there, without a word. The run goes on and says so (stderr and result.json)."""
    loads = np.where(np.isin(np.arange(len(V)), BOUNDARY), 0.0, 2.5)
    loads[np.setdiff1d(np.arange(len(V)), BOUNDARY)[0]] = 0.0       # one free vertex left to compute
    pinned = np.isin(np.arange(len(V)), BOUNDARY).astype(int)
    p = write(tmp_path, "loaded.sss", sss_text(V, F, loads=loads, pinned=pinned))
    out = tmp_path / "run"
    assert main(["solve", str(p), "--live-load", "2", "-o", str(out), "--no-pictures"]) == 0
    message = f"the file gives the loads of {int((loads > 0).sum())} of {len(V)} vertices"
    assert message in capsys.readouterr().err
    assert any(message in w and "--live-load applies only to the" in w
               for w in json.loads((out / "result.json").read_text())["warnings"])
    # without a load option nothing is said
    assert main(["solve", str(p), "-o", str(tmp_path / "plain"), "--no-pictures"]) == 0
    assert "the file gives the loads" not in capsys.readouterr().err


def test_unreferenced_vertex_warns_and_stays_inert():
    Vu, Fu = unreferenced_vault()
    with pytest.warns(FormfindWarning, match=r"1 unreferenced vertices \(first: 16\) are kept as inert vertices"):
        mesh = PolygonMesh.from_faces(Vu, Fu)
    r = form_find(ThrustNetwork(mesh, BOUNDARY), tol=1e-8)
    assert r.converged and r.residual_max_rel <= 1e-9
    assert np.array_equal(r.vertices[16], Vu[16]) and r.loads[16] == 0.0 and r.fixed[16]
    assert not np.any(r.mesh.edges == 16)


def test_inconsistent_orientation_is_reoriented_with_a_warning():
    Fo = [f if k != 4 else f[::-1] for k, f in enumerate(F)]
    with pytest.warns(FormfindWarning, match=r"faces were inconsistently oriented; 1 faces re-oriented "
                                             r"\(first: face 4\)"):
        mesh = PolygonMesh.from_faces(V, Fo)
    he = mesh.halfedges
    assert len({tuple(h) for h in he.tolist()}) == len(he)  # every directed half-edge once: consistent
    with pytest.raises(MeshError, match=r"inconsistently oriented; re-orient them"):
        PolygonMesh.from_faces(V, Fo, fix_orientation=False)
    ref = form_find(network(), tol=1e-8)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FormfindWarning)
        r = form_find(ThrustNetwork(PolygonMesh.from_faces(V, Fo), BOUNDARY), tol=1e-8)
    assert r.converged and np.allclose(r.vertices, ref.vertices, atol=1e-9)


@pytest.mark.parametrize("kind", ["unreferenced", "re-oriented"])
def test_mesh_warnings_reach_result_json_and_report(tmp_path, kind):
    if kind == "unreferenced":
        Vw, Fw = unreferenced_vault()
    else:
        Vw, Fw = V, [f if k != 4 else f[::-1] for k, f in enumerate(F)]
    p = write(tmp_path, "warned.obj", obj_text(Vw, Fw))
    out = tmp_path / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FormfindWarning)
        assert main(["solve", str(p), "-o", str(out), "--no-pictures", "--quiet"]) == 0
    res = json.loads((out / "result.json").read_text())
    assert any(kind in w for w in res["warnings"]), res["warnings"]
    assert kind in (out / "report.html").read_text()


def test_load_values_no_structure_has_are_warned_of(tmp_path, capsys):
    """A unit weight of 2000 (kg/m3 given as kN/m3), a live load of 1500 (N/m2 as kN/m2) or a thickness of 3 m on a
    10 m vault solved to a plausible shape with forces 100 or 1000 times off, without a word (the shape does not
    depend on the loads' magnitude). Each is a warning now, in result.json; everyday values give none."""
    from formfind.structures import load_structure
    mesh = load_structure("pavilion-vault", size=100).mesh
    cases = [({"unit_weight": 2000.0}, "the unit weight 2000 kN/m3 is more than any building material's (steel "
                                       "78.5 kN/m3): a density of 2000 kg/m3 is 19.6 kN/m3"),
             ({"live_load": 1500.0}, "the live load 1500 kN/m2 is more than any floor, roof or snow load: 1500 N/m2 "
                                     "is 1.5 kN/m2"),
             ({"thickness": 3.0}, "the thickness 3 m is 0.3 of the plan's extent (10 m), too thick for a shell")]
    for fields, needle in cases:
        for kwargs in ({}, {"fixed_plan": True}, {"method": "ipopt"}):
            r = form_find(ThrustNetwork(mesh, "outer", **fields), **kwargs)
            assert r.converged and sum(needle in w for w in r.warnings) == 1, (fields, kwargs, r.warnings)
    plain = form_find(ThrustNetwork(mesh, "outer", thickness=0.3, unit_weight=25.0, live_load=5.0))
    assert not plain.warnings
    # the file's own vertex loads replace the self-weight: its unit weight is not checked
    given = np.full(mesh.n_vertices, 2.0)
    assert not form_find(ThrustNetwork(mesh, "outer", unit_weight=2000.0, given=given)).warnings
    out = tmp_path / "heavy"
    assert main(["solve", "pavilion-vault", "--size", "100", "--unit-weight", "2000", "-o", str(out),
                 "--no-pictures"]) == 0
    assert "warning: the unit weight 2000 kN/m3" in capsys.readouterr().err
    assert any("unit weight 2000" in w for w in json.loads((out / "result.json").read_text())["warnings"])


def l_shaped_plan():
    """A planar L-shaped quad mesh (non-convex fixed boundary), interior vertices jittered."""
    n = 5
    P = np.array([[x, y, 0.0] for x in np.linspace(0, 2, n) for y in np.linspace(0, 2, n)])
    quads = [[i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1, i * n + j + 1]
             for i in range(n - 1) for j in range(n - 1) if not (i >= 2 and j >= 2)]
    used = np.unique(np.concatenate(quads))
    remap = -np.ones(n * n, dtype=np.int64)
    remap[used] = np.arange(len(used))
    mesh = PolygonMesh.from_faces(P[used], [remap[q] for q in quads])
    inner = ~mesh.boundary_vertex_mask
    Q = mesh.vertices.copy()
    Q[inner, :2] += np.random.default_rng(0).uniform(-0.1, 0.1, (int(inner.sum()), 2))
    return mesh.with_vertices(Q)


def test_planar_method_records_flips():
    """Today's behaviour: the planar perfect Laplacian records flipped and degenerate faces (none here)."""
    r = perfect_laplacian(l_shaped_plan(), tol=1e-9)
    assert r.planar and r.converged
    assert r.extra["flipped_faces"] == [] and r.extra["degenerate_faces"] == []
    assert r.summary()["flipped_faces"] == []


def test_planar_method_warns_about_a_non_convex_fixed_boundary(tmp_path):
    mesh = l_shaped_plan()
    r = perfect_laplacian(mesh, tol=1e-9)
    assert any("convex" in w for w in r.warnings), r.warnings
    p = write(tmp_path, "L.obj", obj_text(mesh.vertices, [f.tolist() for f in mesh.faces]))
    out = tmp_path / "out"
    assert main(["perfect", str(p), "-o", str(out), "--no-pictures", "--quiet"]) == 0
    assert any("convex" in w for w in json.loads((out / "result.json").read_text())["warnings"])


# ---------------------------------------------------------------------------------------- damaged result folders
def test_damaged_result_folder_is_a_file_error(tmp_path, capsys):
    """``formfind dual`` / ``render`` / ``--resume`` on a folder whose result.json is damaged ended in a raw
    JSONDecodeError traceback, and forces.csv from another run was read as this network's weights; each is now
    a FileFormatError naming the file (exit 2, one line)."""
    import shutil
    from formfind.output import read_result_folder
    good, other = tmp_path / "good", tmp_path / "other"
    assert main(["solve", "pavilion-vault", "--size", "100", "-o", str(good), "--no-pictures", "--quiet"]) == 0
    assert main(["solve", "dome-tri", "--size", "100", "-o", str(other), "--no-pictures", "--quiet"]) == 0
    assert read_result_folder(good)["weights"].shape == (read_result_folder(good)["mesh"].n_edges,)

    def damaged(name, change):
        folder = tmp_path / name
        shutil.copytree(good, folder)
        change(folder)
        return folder

    def holding(name, record, results):
        folder = tmp_path / name
        folder.mkdir()
        (folder / record).write_text("{}")
        for sub in results:
            shutil.copytree(good, folder / sub)
        return folder

    cases = [
        (damaged("json", lambda f: (f / "result.json").write_text('{"kind": "thrust",\n oops}')),
         r"json/result\.json:2: not valid JSON"),
        (damaged("list", lambda f: (f / "result.json").write_text("[1, 2]")), "is not a formfind result"),
        (damaged("nojson", lambda f: (f / "result.json").unlink()), r"result\.json: no such file"),
        (damaged("csv", lambda f: (f / "forces.csv").write_text("garbage\n1\n")),
         r"forces\.csv: not a forces table with columns i, j, force_density"),
        (damaged("mixed", lambda f: shutil.copy(other / "forces.csv", f / "forces.csv")),
         r"forces\.csv: its \d+ edges are not the \d+ edges of network\.obj"),
        (tmp_path / "missing", "no such result folder"),
        # a file of a result folder was "no such result folder (or not a folder)": the folder is named now
        (good / "result.json", r"good/result\.json: is a file of the result folder .*good, not the folder: give the "
                               r"folder \(.*good\)$"),
        (damaged("param", lambda f: ((f / "result.json").unlink(), (f / "param.json").write_text("{}"))),
         r"param: is the folder of formfind param \(param\.json\), not of formfind solve or perfect"),
        # an assess or sweep folder holds result folders: they are named, one of them was meant (it said only
        # "not of formfind solve or perfect")
        (holding("assess", "assess.json", ["min_thrust", "feasible"]), r"assess: is the folder of formfind assess, "
         r"which holds 2 result folders \(feasible, min_thrust\): give one of them, e\.g\. .*assess/feasible$"),
        (holding("sweep", "sweep.json", ["variants/c248a93c"]), r"sweep: is the folder of formfind sweep, which "
         r"holds 1 result folder \(variants/c248a93c\): give one of them, e\.g\. .*sweep/variants/c248a93c$"),
        (holding("early", "assess.json", []), r"early: is the folder of formfind assess \(assess\.json\), not of"),
    ]
    for folder, message in cases:
        with pytest.raises(FileFormatError, match=message):
            read_result_folder(folder)
        capsys.readouterr()
        assert main(["dual", str(folder)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err and "error" in err


def test_damaged_state_and_iterates_are_file_errors(tmp_path, capsys):
    """A truncated, overwritten or foreign state.npz made `formfind dual` and `render` end in a raw BadZipFile or
    ValueError traceback (exit 1); a damaged iterates.npz did the same for `render --show`. Each is a
    FileFormatError naming the file now (exit 2, one line)."""
    import shutil
    good = tmp_path / "good"
    assert main(["solve", "pavilion-vault", "--size", "64", "-o", str(good), "--no-pictures", "--quiet",
                 "--record-iterates"]) == 0
    state = (good / "state.npz").read_bytes()
    cases = [("truncated", "state.npz", lambda p: p.write_bytes(state[:100]), "cannot be read as a numpy archive"),
             ("text", "state.npz", lambda p: p.write_text("garbage\n"), "cannot be read as a numpy archive"),
             ("foreign", "state.npz", lambda p: np.savez(p, vertices=np.zeros((3, 3)), weights=np.zeros(2),
                                                          fixed=np.zeros(3)), r"'vertices' has shape \(3, 3\)"),
             ("partial", "state.npz", lambda p: np.savez(p, vertices=np.zeros((64, 3))), "has no 'weights' array"),
             ("nan", "state.npz", lambda p: np.savez(p, vertices=np.full((64, 3), np.nan), weights=np.ones(112),
                                                     fixed=np.zeros(64)), "'vertices' holds non-finite values")]
    for name, file, change, message in cases:
        folder = tmp_path / name
        shutil.copytree(good, folder)
        change(folder / file)
        for command in (["dual", str(folder)], ["render", str(folder)]):
            assert main(command) == 2, (name, command)
            err = capsys.readouterr().err
            assert err.count("\n") == 1 and "Traceback" not in err and file in err and re.search(message, err), err
    folder = tmp_path / "iterates"
    shutil.copytree(good, folder)
    (folder / "iterates.npz").write_text("x")
    assert main(["render", str(folder), "--show"]) == 2
    err = capsys.readouterr().err
    assert "iterates.npz: cannot be read as a numpy archive" in err and err.count("\n") == 1, err


# ---------------------------------------------------------------------------------------------------- sizes
def test_a_size_beyond_the_machines_memory_is_refused_before_generating(tmp_path, capsys, monkeypatch):
    """--size 1e9 generated a mesh until the kernel killed the process (exit 137, no message): a size that needs
    more than the physical memory at 4 kB a vertex is refused at once, naming the option and the largest size."""
    import formfind.structures as S

    with pytest.raises(OptionError, match=r"size 1000000000 needs at least 4e\+03 GB of memory .*\(--size\)"):
        load_structure("pavilion-vault", size=10**9)
    monkeypatch.setattr(S, "physical_memory", lambda: 1_000_000_000)        # a 1 GB machine
    with pytest.raises(OptionError, match=r"size 300000 needs at least 1.2 GB .* has 1 GB: give a size below "
                                          r"2.5e\+05 \(--size\)"):
        load_structure("pavilion-vault", size=300_000)
    assert load_structure("pavilion-vault", size=200).mesh.n_vertices == 196
    monkeypatch.setattr(S, "physical_memory", lambda: None)                 # a platform that does not say
    S.check_size_fits(10**12)
    monkeypatch.undo()
    for args in (["solve", "pavilion-vault"], ["perfect", "pavilion-vault"]):
        cli_refuses(tmp_path, capsys, [*args, "--size", "1e9"], "size 1000000000 needs at least", "--size")


@pytest.mark.parametrize("command", ["bench", "compare"])
def test_bench_and_compare_refuse_sizes_beyond_the_memory_up_front(tmp_path, capsys, command):
    out = tmp_path / "out"
    args = ["--structures", "dome", "--no-planar"] if command == "bench" else ["pavilion-vault"]
    code = main([command, *args, "--sizes", "1e2,1e9", "-o", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "size 1000000000 needs at least" in err and "(--sizes)" in err, err
    assert not out.exists()


def _unwelded(mesh):
    """Every face with its own copies of its corners, as some exporters write a mesh (Rhino's unwelded meshes,
    STL-derived OBJ): (the unwelded mesh, its vertex count)."""
    vertices, faces = [], []
    for f in mesh.faces:
        faces.append(list(range(len(vertices), len(vertices) + len(f))))
        vertices.extend(mesh.vertices[f].tolist())
    return PolygonMesh.from_faces(vertices, faces), len(vertices)


def test_an_unwelded_mesh_is_named_and_welded(tmp_path, capsys):
    """An unwelded mesh falls apart into one part a face: solve said only "connected component 0 (containing vertex
    0) has no support", perfect "every vertex is fixed". Reading warns of the seams (the first pair and where),
    both errors name them and the repair, and PolygonMesh.welded() merges them into the mesh it was."""
    from formfind.structures import load_structure
    mesh = load_structure("pavilion-vault", size=100).mesh
    with pytest.warns(FormfindWarning, match="224 vertices coincide with a vertex no edge joins them to"):
        unwelded, n = _unwelded(mesh)
    assert n == 324 and len(unwelded.unwelded_pairs) == 224
    i, j = unwelded.unwelded_pairs[0]
    np.testing.assert_array_equal(unwelded.vertices[i], unwelded.vertices[j])
    path = tmp_path / "unwelded.obj"
    from formfind.io import write_obj
    write_obj(path, unwelded)
    for command, needle in (("solve", "connected component 0 (containing vertex 0) has no support"),
                            ("perfect", "every vertex is fixed")):
        assert main([command, str(path), "-o", str(tmp_path / command)]) == 2
        err = capsys.readouterr().err
        assert ("warning: " + str(path) + ": 224 vertices coincide with a vertex no edge joins them to (first: "
                "1 and 4, at -3.88889, -5, 0; 81 connected parts): the mesh is not welded there") in err
        assert needle in err and "; 224 vertices coincide with a vertex no edge joins them to (first: 1 and 4)" in err
        assert "in Python mesh.welded()" in err and not (tmp_path / command).exists()
    welded = unwelded.welded()
    assert welded.n_vertices == 100 and len(welded.unwelded_pairs) == 0 and not welded.validation_warnings
    assert welded.n_edges == mesh.n_edges
    r = form_find(ThrustNetwork(welded, "outer", LoadCase()))
    assert r.converged
    # a connected mesh is not searched, and two parts that only touch are not called unwelded
    assert len(mesh.unwelded_pairs) == 0
    two = PolygonMesh.from_faces([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [3, 0, 0], [4, 0, 0], [4, 1, 0]],
                                 [[0, 1, 2, 3], [4, 5, 6]])
    assert len(two.unwelded_pairs) == 0


def _coarse_fine_vault(on_the_edge: bool):
    """A 12 x 12 m vault (parabolic both ways, rise 2.5 m) whose left half has faces two rows tall and whose right
    half one row: the right half's vertices on the seam x = 0 at odd rows are T-junctions, on the straight edge of
    the coarse face beside them (``on_the_edge``, as a linear subdivision places them) or on the surface (off it by
    the sagitta). Returns (vertices, faces with T-junctions, the same faces joined: the coarse faces beside the
    seam as pentagons, the T vertex between the edge's ends)."""
    nx, ny = 6, 12
    index, vertices = {}, []

    def vid(i, j):
        if (i, j) not in index:
            index[(i, j)] = len(vertices)
            vertices.append([i - nx, j - ny / 2, 0.0])
        return index[(i, j)]

    coarse, joined, fine = [], [], []
    for i in range(nx):
        for j in range(0, ny, 2):
            coarse.append([vid(i, j), vid(i + 1, j), vid(i + 1, j + 2), vid(i, j + 2)])
    for i in range(nx, 2 * nx):
        for j in range(ny):
            fine.append([vid(i, j), vid(i + 1, j), vid(i + 1, j + 1), vid(i, j + 1)])
    for f in coarse:
        a = f[1]
        seam = vertices[a][0] == 0.0
        joined.append(f[:2] + [index[(nx, round(vertices[a][1] + ny / 2) + 1)]] + f[2:] if seam else f)
    v = np.asarray(vertices)
    v[:, 2] = 2.5 * (1 - (v[:, 0] / nx) ** 2) * (1 - (v[:, 1] / (ny / 2)) ** 2)
    if on_the_edge:
        for j in range(1, ny, 2):
            v[index[(nx, j)], 2] = 0.5 * (v[index[(nx, j - 1)], 2] + v[index[(nx, j + 1)], 2])
    return v, coarse + fine, joined + fine


@pytest.mark.parametrize("on_the_edge", [True, False])
def test_t_junctions_are_named_and_joined(on_the_edge):
    """A mesh whose finer half meets a coarser one at T-junctions validated without a word; its faces are not
    joined across the seam, and the outer boundary walk went astray at the seam's ends, so 'outer' held only half
    the boundary and the solve was refused ("free vertices hang below their supports"). Validation now names the
    T-junctions; the walk keeps to the outer boundary at the seam's ends, so the mesh solves as what it is, a
    vault cracked along the seam; PolygonMesh.split_t_junctions() makes each such vertex a corner of the coarse
    face beside it: the very mesh one would build joined, which solves as that one does."""
    v, faces, joined = _coarse_fine_vault(on_the_edge)
    with pytest.warns(FormfindWarning, match=r"6 vertices lie on a boundary edge of a face they are not a corner of "
                                             r"\(T-junctions; first: vertex 51, at 0, -5, .*, on edge \(42, 43\) of "
                                             r"face 30\).*in Python mesh.split_t_junctions\(\)"):
        mesh = PolygonMesh.from_faces(v, faces)
    assert mesh.t_junctions.tolist() == [[51 + 3 * k, 42 + k, 43 + k, 30 + k] for k in range(6)]
    assert "T-junctions" in mesh.validation_warnings[0]
    # the outer loop (42 vertices) and a slit of three at each T-junction
    assert [len(loop) for loop in mesh.boundary_loops] == [42] + [3] * 6
    cracked = form_find(ThrustNetwork(mesh, "outer", LoadCase()))
    fixed = mesh.split_t_junctions()
    reference = PolygonMesh.from_faces(v, joined)
    assert not fixed.validation_warnings and len(fixed.boundary_loops) == 1 and len(fixed.t_junctions) == 0
    np.testing.assert_array_equal(fixed.face_offsets, reference.face_offsets)
    np.testing.assert_array_equal(fixed.face_indices, reference.face_indices)
    r = form_find(ThrustNetwork(fixed, "outer", LoadCase()))
    assert r.converged and r.residual_max_rel < 1e-9
    np.testing.assert_array_equal(r.vertices, form_find(ThrustNetwork(reference, "outer", LoadCase())).vertices)
    assert np.array_equal(cracked.supports, r.supports)
    assert fixed.n_edges == mesh.n_edges - 6                 # each coarse edge (a, b) is (a, v) + (v, b) now
    assert np.abs(cracked.vertices - r.vertices).max() > 1e-4 * fixed.bbox_diagonal   # no force across the seam


def test_a_hole_touching_a_notch_at_a_vertex_is_a_loop_of_its_own():
    """A 4 x 4 grid without its corner face and the face diagonally beside it: the hole touches the notch at one
    vertex. The boundary walk took the first half-edge out of that vertex in index order, and in 86 of 200 vertex
    and face numberings merged the hole into the outer loop, so 'outer' held the hole's 4 vertices too (19
    supports instead of 16). It turns as far clockwise as it can there now, whatever the numbering."""
    g = lambda i, j: 5 * j + i
    v = np.array([[i, j, 0.0] for j in range(5) for i in range(5)])
    faces = np.array([[g(i, j), g(i + 1, j), g(i + 1, j + 1), g(i, j + 1)] for j in range(4) for i in range(4)
                      if (i, j) not in ((0, 0), (1, 1))])
    rng = np.random.default_rng(0)
    for _ in range(40):
        perm = rng.permutation(len(v))
        inverse = np.argsort(perm)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")                  # the missing corner's vertex is unreferenced
            mesh = PolygonMesh.from_faces(v[perm], inverse[faces[rng.permutation(len(faces))]])
        assert [len(loop) for loop in mesh.boundary_loops] == [16, 4]
        assert sorted(perm[resolve_supports(mesh, "outer")].tolist()) == sorted(
            {g(i, j) for i in range(5) for j in range(5) if i in (0, 4) or j in (0, 4)} - {0} | {6})


def test_t_junctions_inside_the_mesh_and_several_on_one_edge():
    """A coarse 3 x 3 grid whose middle face is four finer ones (an interior seam: a boundary loop of its own)
    and a coarse face beside three finer ones (two T vertices on one edge): each is found, and joined in order
    along the edge; a mesh without T-junctions is returned as it is."""
    grid = {(i, j): 4 * j + i for j in range(4) for i in range(4)}
    v = [[i, j, 0.0] for j in range(4) for i in range(4)] + [[1.5, 1, 0], [2, 1.5, 0], [1.5, 2, 0], [1, 1.5, 0],
                                                             [1.5, 1.5, 0]]
    q = lambda i, j: [grid[(i, j)], grid[(i + 1, j)], grid[(i + 1, j + 1)], grid[(i, j + 1)]]
    faces = [q(i, j) for j in range(3) for i in range(3) if (i, j) != (1, 1)]
    faces += [[5, 16, 20, 19], [16, 6, 17, 20], [20, 17, 10, 18], [19, 20, 18, 9]]
    with pytest.warns(FormfindWarning, match="4 vertices lie on a boundary edge"):
        mesh = PolygonMesh.from_faces(v, faces)
    assert sorted(mesh.t_junctions[:, 0].tolist()) == [16, 17, 18, 19]
    joined = mesh.split_t_junctions()
    assert joined.face_degrees.tolist() == [4, 5, 4, 5, 5, 4, 5, 4, 4, 4, 4, 4]
    assert joined.faces[1].tolist() == [1, 2, 6, 16, 5] and len(joined.boundary_loops) == 1
    with pytest.warns(FormfindWarning, match="2 vertices lie on a boundary edge"):
        three = PolygonMesh.from_faces([[0, 0, 0], [1, 0, 0], [1, 3, 0], [0, 3, 0], [2, 0, 0], [2, 1, 0],
                                        [1, 1, 0], [2, 2, 0], [1, 2, 0], [2, 3, 0]],
                                       [[0, 1, 2, 3], [1, 4, 5, 6], [6, 5, 7, 8], [8, 7, 9, 2]])
    assert three.t_junctions.tolist() == [[6, 1, 2, 0], [8, 1, 2, 0]]
    assert three.split_t_junctions().faces[0].tolist() == [0, 1, 6, 8, 2, 3]
    plain = PolygonMesh.from_faces(v[:16], [q(i, j) for j in range(3) for i in range(3)])
    assert len(plain.t_junctions) == 0 and plain.split_t_junctions() is plain
    # a sliver face's own corner near its opposite edge is no T-junction (a second part far away makes the mesh
    # searched)
    sliver = PolygonMesh.from_faces([[0, 0, 0], [1, 0, 0], [0.5, 0.05, 0], [5, 0, 0], [6, 0, 0], [5, 1, 0]],
                                    [[0, 1, 2], [3, 4, 5]])
    assert len(sliver.t_junctions) == 0
    # nor is the corner of a thin hole beside an edge (the middle face of a 3 x 3 grid left out, its corner 10 moved
    # to 0.05 from the hole's opposite edge (5, 6)): nothing joins it to 5 and 6 along the boundary
    holed = np.array(v[:16])
    holed[10] = [1.5, 1.05, 0.0]
    thin = PolygonMesh.from_faces(holed, [q(i, j) for j in range(3) for i in range(3) if (i, j) != (1, 1)])
    assert len(thin.boundary_loops) == 2 and len(thin.t_junctions) == 0


def test_t_junctions_of_random_coarse_blocks():
    """A curved 8 x 8 grid in which random 2 x 2 blocks of faces are one coarse face: the midpoint of a coarse
    face's edge beside a fine block is a T-junction, and only those are (a coarse face beside two or three fine
    blocks has several); split_t_junctions() joins every one, leaving one boundary loop."""
    rng = np.random.default_rng(1)
    n = 8
    vid = lambda i, j: (n + 1) * j + i
    v = np.array([[i, j, 0.0] for j in range(n + 1) for i in range(n + 1)])
    v[:, 2] = 0.02 * ((v[:, 0] - 4) ** 2 + (v[:, 1] - 4) ** 2)
    for _ in range(20):
        coarse = rng.random((n // 2, n // 2)) < 0.4
        faces, expected = [], set()
        for bj in range(n // 2):
            for bi in range(n // 2):
                i, j = 2 * bi, 2 * bj
                if not coarse[bj, bi]:
                    faces += [[vid(x, y), vid(x + 1, y), vid(x + 1, y + 1), vid(x, y + 1)]
                              for x, y in ((i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1))]
                    continue
                faces.append([vid(i, j), vid(i + 2, j), vid(i + 2, j + 2), vid(i, j + 2)])
                for (ni, nj), mid in (((bi + 1, bj), vid(i + 2, j + 1)), ((bi - 1, bj), vid(i, j + 1)),
                                      ((bi, bj + 1), vid(i + 1, j + 2)), ((bi, bj - 1), vid(i + 1, j))):
                    if 0 <= ni < n // 2 and 0 <= nj < n // 2 and not coarse[nj, ni]:
                        expected.add(mid)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")            # the coarse faces' centres are unreferenced
            mesh = PolygonMesh.from_faces(v, faces)
            joined = mesh.split_t_junctions()
        assert set(mesh.t_junctions[:, 0].tolist()) == expected
        assert len(joined.t_junctions) == 0 and len(joined.boundary_loops) == 1
        assert not any("T-junction" in w for w in joined.validation_warnings)


@pytest.mark.parametrize("name", ["vault-openings", "dome-oculus", "hex-shell", "fan-vault", "cross-vault", "dome-quad",
                                  "dome-tri"])
def test_no_t_junctions_nor_faces_without_area_in_the_catalogue(name):
    from formfind.structures import load_structure
    mesh = load_structure(name, size=400).mesh
    assert len(mesh.t_junctions) == 0 and len(mesh.zero_area_faces) == 0


def test_faces_without_area_are_named():
    """A triangle whose corners lie on one line (an exporter's sliver) and a quad whose corners are out of order
    (a planar bow-tie: its halves cancel) validated without a word; they carry no self-weight and have no
    normal. Validation names them now; a thin but real face is not one."""
    square = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
    with pytest.warns(FormfindWarning, match=r"1 faces have no area \(first: face 1, corners \[1, 0, 4\], at 0\.5, "
                                             r"0, 0\): its corners lie on one line"):
        sliver = PolygonMesh.from_faces(square + [[0.5, 0, 0], [2, 0, 0], [2, 1, 0]],
                                        [[0, 1, 2, 3], [1, 0, 4], [1, 5, 6, 2]])
    assert sliver.zero_area_faces.tolist() == [1]
    with pytest.warns(FormfindWarning, match=r"face 0, corners \[0, 1, 3, 2\].*folds over itself"):
        bowtie = PolygonMesh.from_faces(square, [[0, 1, 3, 2]])
    assert bowtie.zero_area_faces.tolist() == [0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        thin = PolygonMesh.from_faces([[0, 0, 0], [1, 0, 0], [0.5, 1e-4, 0]], [[0, 1, 2]])
    assert len(thin.zero_area_faces) == 0


def test_a_seam_welded_only_at_its_ends_is_named():
    """A vault whose middle column is duplicated for the faces on its right, welded only at its two boundary
    ends: one connected part with a slit, which solved without a word as a cracked vault (deviation 0.37 of the
    diagonal instead of 0.0094). The seam now warns (its vertices coincide with vertices no edge joins them to),
    and welding it gives the vault back."""
    from formfind.structures import load_structure
    mesh = load_structure("pavilion-vault", size=100).mesh
    v, n = mesh.vertices, mesh.n_vertices
    inner = np.arange(14, 90, 10)                       # the column x = v[4, 0] without its boundary ends
    copy = {int(i): n + k for k, i in enumerate(inner)}
    faces = [[copy.get(int(i), int(i)) for i in f] if v[f, 0].mean() > v[4, 0] else f.tolist() for f in mesh.faces]
    with pytest.warns(FormfindWarning, match=r"8 vertices coincide with a vertex no edge joins them to \(first: 14 "
                                             r"and 100, at .*; 1 connected part\): the mesh is not welded there"):
        slit = PolygonMesh.from_faces(np.vstack([v, v[inner]]), faces)
    assert len(slit.boundary_loops) == 2 and len(slit.unwelded_pairs) == 8
    welded = slit.welded()
    assert welded.n_vertices == n and len(welded.boundary_loops) == 1 and not welded.validation_warnings
    assert form_find(ThrustNetwork(welded, "outer", LoadCase())).summary()["deviation_max"] < 0.02
