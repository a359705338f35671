"""Support rules (formfind.supports): exact selections on small meshes, unions, files, and every error path."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formfind.errors import OptionError, SupportError
from formfind.mesh import PolygonMesh
from formfind.supports import RULE_NAMES, check_rule, check_supports, resolve_supports, support_mask


def grid(nx=4, ny=4, z=None, skip=()):
    """nx x ny vertices at integer (i, j), index j*nx + i; counter-clockwise quads, minus the quads in ``skip``."""
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    v = np.column_stack([i.ravel(), j.ravel(), np.zeros(nx * ny)]).astype(float)
    if z is not None:
        v[:, 2] = z(v[:, 0], v[:, 1])
    faces = [[b * nx + a, b * nx + a + 1, (b + 1) * nx + a + 1, (b + 1) * nx + a]
             for b in range(ny - 1) for a in range(nx - 1) if (a, b) not in skip]
    return PolygonMesh.from_faces(v, faces)


def sel(mesh, rule, **kw):
    return set(resolve_supports(mesh, rule, **kw).tolist())


@pytest.fixture
def g4():
    return grid()


INTERIOR4 = {5, 6, 9, 10}
BOUNDARY4 = set(range(16)) - INTERIOR4


# ------------------------------------------------------------------------------------------------ each rule
def test_outer_is_the_outer_loop(g4):
    assert sel(g4, "outer") == BOUNDARY4


def test_outer_skips_holes_boundary_all_takes_them():
    m = grid(6, 6, skip={(2, 2)})  # a hole: the quad 14, 15, 21, 20
    outer = {k for k in range(36) if k % 6 in (0, 5) or k // 6 in (0, 5)}
    assert len(m.boundary_loops) == 2
    assert sel(m, "outer") == outer
    assert sel(m, "boundary-all") == outer | {14, 15, 20, 21}


def test_outer_on_edge_only_network_takes_the_ends():
    v = np.column_stack([np.linspace(0, 10, 7), np.zeros(7), [0, 1, 1.6, 1.8, 1.6, 1, 0]])
    lines = np.column_stack([np.arange(6), np.arange(1, 7)])
    arch = PolygonMesh.from_faces(v, [], lines)
    assert sel(arch, "outer") == {0, 6}
    assert sel(arch, "boundary-all") == {0, 6}
    assert sel(arch, "corners") == {0, 6}


def test_corners_default_angle_and_reflex_corner(g4):
    assert sel(g4, "corners") == {0, 3, 12, 15}
    assert sel(g4, "corners:89") == {0, 3, 12, 15}
    # L-shaped plan: the reflex corner turns by -90 degrees and counts (|turning angle|)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # vertex 8 is left unreferenced
        ell = grid(3, 3, skip={(1, 1)})
    assert sel(ell, "corners") == {0, 2, 5, 4, 7, 6}


def test_corners_threshold_is_strict():
    # a hexagonal ring of triangles: every rim vertex turns by 60 degrees
    ang = np.radians(np.arange(6) * 60.0)
    v = np.vstack([[0, 0, 1], np.column_stack([np.cos(ang), np.sin(ang), np.zeros(6)])])
    tris = [[0, 1 + k, 1 + (k + 1) % 6] for k in range(6)]
    m = PolygonMesh.from_faces(v, tris)
    assert sel(m, "corners:59") == set(range(1, 7))
    with pytest.raises(SupportError, match=r"'corners:60' selects no vertex.*lower the angle"):
        resolve_supports(m, "corners:60")


def test_below_is_inclusive_with_tolerance():
    m = grid(z=lambda x, y: 0.5 * y)
    assert sel(m, "below:0.5") == set(range(8))
    assert sel(m, "below:0") == {0, 1, 2, 3}
    assert sel(m, "below:-1e-12") == {0, 1, 2, 3}  # within the tolerance
    # the '+' of an exponent does not split the rule; a region that holds every vertex is refused, naming it
    with pytest.raises(SupportError, match=r"support rule 'below:1e\+3' selects every vertex \(16 of 16\): free "
                                           r"some vertices; the mesh spans .*: narrow the rule"):
        resolve_supports(m, "below:1e+3")


def test_box(g4):
    assert sel(g4, "box:0.5,0.5,-1,2.5,2.5,1") == INTERIOR4
    assert sel(g4, "box:0,0,0,3,0,0") == {0, 1, 2, 3}
    assert sel(g4, " box: 2.5 , -1 , -1 , 9 , 9 , 9 ") == {3, 7, 11, 15}


def test_near(g4):
    assert sel(g4, "near:0,0,0:1.01") == {0, 1, 4}
    assert sel(g4, "near:0,0,0:1.5") == {0, 1, 4, 5}
    assert sel(g4, "near:3,3,0:0") == {15}
    # the distance is 3D
    with pytest.raises(SupportError, match="selects no vertex"):
        resolve_supports(g4, "near:3,3,2:1")


def test_explicit_lists(g4):
    assert resolve_supports(g4, "9, 3,3").tolist() == [3, 9]
    assert resolve_supports(g4, "3 7").tolist() == [3, 7]
    assert resolve_supports(g4, [7, 3]).tolist() == [3, 7]
    assert resolve_supports(g4, np.array([15, 0])).tolist() == [0, 15]
    assert resolve_supports(g4, 5).tolist() == [5]
    mask = np.zeros(16, dtype=bool)
    mask[[2, 4]] = True
    assert resolve_supports(g4, mask).tolist() == [2, 4]
    assert resolve_supports(g4, "3").dtype == np.int64


def test_union(g4):
    assert sel(g4, "corners+near:1,1,0:0.1") == {0, 3, 12, 15, 5}
    assert sel(g4, "corners + 6,9") == {0, 3, 12, 15, 6, 9}
    assert len(sel(g4, "outer+box:0.5,0.5,-1,1.5,1.5,1")) == 13
    with pytest.raises(SupportError, match=r"'outer\+box:0.5,0.5,-1,2.5,2.5,1' selects every vertex \(16 of 16\)"):
        resolve_supports(g4, "outer+box:0.5,0.5,-1,2.5,2.5,1")
    assert sel(g4, "corners+corners") == {0, 3, 12, 15}
    out = resolve_supports(g4, "15+0+near:0,0,0:1.01")
    assert out.tolist() == sorted(set(out.tolist())) == [0, 1, 4, 15]


def test_default_rule(g4):
    assert sel(g4, None) == BOUNDARY4
    assert sel(g4, "") == BOUNDARY4
    assert sel(g4, None, default="corners") == {0, 3, 12, 15}
    assert support_mask(g4, "corners").sum() == 4


def test_file_rule(g4, tmp_path):
    f = tmp_path / "sup.txt"
    f.write_text("# supports\n0\n\n  5  # an interior one\n15\n5\n")
    assert sel(g4, f"file:{f}") == {0, 5, 15}
    assert sel(g4, "file:sup.txt", base_dir=tmp_path) == {0, 5, 15}
    assert sel(g4, f"file:{f}+corners") == {0, 3, 5, 12, 15}
    g = tmp_path / "a+b.txt"  # a '+' inside a path does not split the rule
    g.write_text("6\n")
    assert sel(g4, f"file:{g}+3") == {3, 6}


# ------------------------------------------------------------------------------------------------ errors
def test_unknown_rule_lists_valid_ones(g4):
    with pytest.raises(OptionError, match=r"unknown support rule 'outr'.*did you mean 'outer'.*valid rules: outer, "
                                          r"boundary-all, corners"):
        resolve_supports(g4, "outr")
    with pytest.raises(OptionError, match=r"unknown support rule 'pinned'.*near:x,y,z:r"):
        resolve_supports(g4, "corners+pinned:3")
    assert set(RULE_NAMES) >= {"outer", "boundary-all", "corners", "below", "box", "near", "file"}


@pytest.mark.parametrize("rule, pattern", [
    ("below:abc", r"'below:abc': 'abc' is not a number"),
    ("below:", r"'below:' needs values: write below:z"),
    ("below:1,2", r"'below:1,2' needs 1 number"),
    ("box:1,2,3", r"'box:1,2,3' needs 6 numbers \(xmin,ymin,zmin,xmax,ymax,zmax\)"),
    ("box:2,0,0,1,1,1", r"xmin = 2 exceeds xmax = 1"),
    ("near:1,2,3", r"'near:1,2,3' is malformed: write near:x,y,z:r"),
    ("near:1,2:0.5", r"needs 3 numbers \(x,y,z\)"),
    ("near:1,2,3:-1", r"radius r = -1 is negative"),
    ("near:1,2,nan:1", r"'nan' is not a finite number"),
    ("corners:200", r"corner angle must be in \[0, 180\) degrees, got 200"),
    ("corners:x", r"'x' is not a number"),
    ("outer:3", r"'outer' takes no argument"),
    ("outer++3", r"empty part between '\+' signs"),
    ("3,,x", r"is not understood|unknown support rule"),
])
def test_malformed_rules(g4, rule, pattern):
    with pytest.raises(OptionError, match=pattern) as on_mesh:
        resolve_supports(g4, rule)
    with pytest.raises(OptionError) as without_mesh:       # a sweep's or a spec's field, checked when it is read
        check_rule(rule)
    assert str(without_mesh.value) == str(on_mesh.value)
    with pytest.raises(OptionError, match=pattern):
        check_rule(f"corners+{rule}")


def test_check_rule_leaves_to_the_mesh_what_only_it_can_tell(g4, tmp_path):
    """Well-formed rules pass without a mesh, even where a mesh would refuse them (an index out of range, a rule
    that selects nothing, a file that is not there); index lists, masks and None pass too."""
    for rule in ("outer", "corners:45+near:0,0,0:0.2", "0,99", "below:-5", f"file:{tmp_path / 'none.txt'}",
                 "box:0,0,0,1,1,1", None, "", [0, 99], np.ones(3, dtype=bool)):
        assert check_rule(rule) is None
    with pytest.raises(SupportError):
        resolve_supports(g4, "0,99")


_RULE_PIECES = st.sampled_from(list("outerbcnsfilwxyz0123456789.,:+- ") + [
    "corners", "near:", "box:", "below:", "file:", "outer", "boundary-all", "1e+3", "nan", "inf"])


@settings(max_examples=300, deadline=None, database=None)
@given(st.lists(_RULE_PIECES, max_size=12).map("".join))
def test_check_rule_refuses_exactly_what_resolving_refuses_as_malformed(rule):
    """Random rule strings: check_rule (no mesh) raises OptionError exactly where resolve_supports on a mesh does,
    and nothing else (a well-formed rule the mesh cannot satisfy is resolve_supports' SupportError)."""
    try:
        check_rule(rule)
        well_formed = True
    except OptionError:
        well_formed = False
    try:
        resolve_supports(grid(), rule)
        assert well_formed, rule
    except OptionError:
        assert not well_formed, rule
    except SupportError:
        assert well_formed, rule


def test_index_out_of_range_names_the_index(g4):
    with pytest.raises(SupportError, match=r"vertex index 99 is out of range \(the mesh has vertices 0..15"):
        resolve_supports(g4, "0,99")
    with pytest.raises(SupportError, match=r"vertex index 16 is out of range"):
        resolve_supports(g4, [1, 16])
    with pytest.raises(SupportError, match=r"vertex index -1 is negative"):
        resolve_supports(g4, "-1")
    with pytest.raises(SupportError, match=r"integer vertex indices"):
        resolve_supports(g4, [0.5])
    with pytest.raises(SupportError, match=r"boolean support mask must have shape \(16,\)"):
        resolve_supports(g4, np.ones(3, dtype=bool))
    with pytest.raises(SupportError, match=r"support list is empty"):
        resolve_supports(g4, [])


def test_rule_that_selects_nothing_names_the_rule(g4):
    with pytest.raises(SupportError, match=r"support rule 'below:-5' selects no vertex; the mesh spans x 0..3"):
        resolve_supports(g4, "below:-5")
    with pytest.raises(SupportError, match=r"'box:10,10,10,11,11,11' selects no vertex.*widen the rule"):
        resolve_supports(g4, "corners+box:10,10,10,11,11,11")


def test_outer_without_boundary():
    cube_v = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], dtype=float)
    cube_f = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    cube = PolygonMesh.from_faces(cube_v, cube_f)
    with pytest.raises(SupportError, match=r"'outer': the mesh has no boundary \(it is closed\).*below:z"):
        resolve_supports(cube, "outer")
    assert sel(cube, "below:0") == {0, 1, 2, 3}
    ring_v = np.column_stack([np.cos(np.arange(5)), np.sin(np.arange(5)), np.zeros(5)])
    ring = PolygonMesh.from_faces(ring_v, [], np.column_stack([np.arange(5), (np.arange(5) + 1) % 5]))
    with pytest.raises(SupportError, match=r"no end vertices \(degree 1\)"):
        resolve_supports(ring, None)


def test_file_errors(g4, tmp_path):
    with pytest.raises(SupportError, match=r"cannot read .*missing\.txt"):
        resolve_supports(g4, f"file:{tmp_path / 'missing.txt'}")
    bad = tmp_path / "bad.txt"
    bad.write_text("0\nseven\n")
    with pytest.raises(SupportError, match=r"bad\.txt:2: 'seven' is not a vertex index"):
        resolve_supports(g4, f"file:{bad}")
    far = tmp_path / "far.txt"
    far.write_text("# header\n1\n42\n")
    with pytest.raises(SupportError, match=r"far\.txt:3: vertex index 42 is out of range"):
        resolve_supports(g4, f"file:{far}")
    empty = tmp_path / "empty.txt"
    empty.write_text("# nothing\n")
    with pytest.raises(SupportError, match=r"selects no vertex"):
        resolve_supports(g4, f"file:{empty}")


# ------------------------------------------------------------------------------------------------ check_supports
def test_check_supports_accepts_a_valid_set(g4):
    out = check_supports(g4, resolve_supports(g4, "outer"))
    assert out.tolist() == sorted(BOUNDARY4)
    mask = np.zeros(16, dtype=bool)
    mask[0] = True
    assert check_supports(g4, mask).tolist() == [0]


def test_check_supports_no_supports(g4):
    with pytest.raises(SupportError, match=r"no supports are given.*'outer'"):
        check_supports(g4, [])


def test_check_supports_everything_fixed(g4):
    with pytest.raises(SupportError, match=r"every referenced vertex \(16\) is supported.*no free vertex"):
        check_supports(g4, np.arange(16))


def test_check_supports_unsupported_component():
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                  [5, 0, 0], [6, 0, 0], [6, 1, 0], [5, 1, 0], [5.5, 0.5, 1]], dtype=float)
    faces = [[0, 1, 2, 3], [4, 5, 8], [5, 6, 8], [6, 7, 8], [7, 4, 8]]
    m = PolygonMesh.from_faces(v, faces)
    with pytest.raises(SupportError, match=r"connected component 1 \(vertex 4 and 4 others\) has no supported "
                                           r"vertex: the system would be singular; add a support"):
        check_supports(m, [0, 1])
    assert check_supports(m, [0, 4]).tolist() == [0, 4]


def test_check_supports_ignores_unreferenced_vertices():
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 1], [9, 9, 9]], dtype=float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = PolygonMesh.from_faces(v, [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    # vertex 5 is unreferenced: it needs no support, and "all referenced supported" ignores it
    assert check_supports(m, [0, 1, 2, 3]).tolist() == [0, 1, 2, 3]
    with pytest.raises(SupportError, match=r"every referenced vertex \(5\) is supported"):
        check_supports(m, [0, 1, 2, 3, 4])
    with pytest.raises(SupportError, match=r"all 1 supported vertices are unreferenced"):
        check_supports(m, [5])
    # geometric rules look at referenced vertices only (and every one of them held is refused: 5 of 5)
    assert sel(m, "below:0.5") == {0, 1, 2, 3}
    with pytest.raises(SupportError, match=r"'below:100' selects every vertex \(5 of 5\)"):
        resolve_supports(m, "below:100")


def test_check_supports_out_of_range(g4):
    with pytest.raises(SupportError, match=r"vertex index 20 is out of range"):
        check_supports(g4, [0, 20])


# ------------------------------------------------------------------------------------------------ invariances
@pytest.mark.parametrize("rule", ["outer", "boundary-all", "corners", "corners:45", "below:1.2",
                                  "box:0.5,0.5,-1,2.5,2.5,5", "near:1,2,1:1.2", "corners+near:2,2,1:0.6"])
def test_rules_follow_a_vertex_permutation(rule):
    m = grid(5, 4, z=lambda x, y: 0.3 * x + 0.2 * y)
    perm = np.random.default_rng(4).permutation(m.n_vertices)  # new vertex k is old vertex perm[k]
    inv = np.argsort(perm)
    faces = [inv[f] for f in m.faces]
    mp = PolygonMesh.from_faces(m.vertices[perm], faces)
    expected = set(inv[resolve_supports(m, rule)].tolist())
    assert sel(mp, rule) == expected


def test_topological_rules_ignore_rigid_motions():
    m = grid(5, 4)
    c, s_ = np.cos(0.7), np.sin(0.7)
    rot = np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1]])
    mr = m.with_vertices(m.vertices @ rot.T + [10.0, -3.0, 2.0])
    for rule in ("outer", "boundary-all", "corners"):
        assert sel(mr, rule) == sel(m, rule)


def test_a_malformed_part_is_named_before_a_missing_file_or_an_empty_selection(g4, tmp_path):
    """resolve_supports checked the parts of a rule one after the other, evaluating each: `file:o+near:` was
    refused for the missing file o (SupportError) where check_rule (no mesh) refused the malformed `near:`
    (OptionError; found by the property test above). Every part's syntax is now checked first, so a malformed
    part is the error whatever comes before it."""
    for rule in ("file:o+near:", "below:-50+box:1,2", "file:" + str(tmp_path / "none.txt") + "+below:x"):
        with pytest.raises(OptionError):
            check_rule(rule)
        with pytest.raises(OptionError):
            resolve_supports(g4, rule)
    with pytest.raises(SupportError, match="cannot read"):
        resolve_supports(g4, "file:o+corners")
