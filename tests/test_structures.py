"""The catalogue (formfind.structures + the specs shipped as formfind.catalogue).

The catalogue is reached only through importlib.resources and the public API, never through the repo layout.
"""
from __future__ import annotations

import dataclasses
import warnings
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from formfind.errors import OptionError, SpecError, SupportError
from formfind.structures import GENERATORS, Structure, list_structures, load_structure, read_spec
from formfind.supports import check_supports, resolve_supports

REQUIRED = {"arch", "pavilion-vault", "cross-vault", "barrel-vault", "dome-tri", "dome-quad", "dome-oculus",
            "fan-vault", "hex-shell", "vault-openings", "pavilion-vault-noisy", "cross-vault-perturbed"}
NAMES = sorted(s.name for s in list_structures())
SIZES = (100, 2000)


def catalogue_text(name: str) -> str:
    return resources.files("formfind.catalogue").joinpath(f"{name}.toml").read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def built():
    cache = {}

    def get(name, size):
        if (name, size) not in cache:
            with warnings.catch_warnings():
                warnings.simplefilter("error")  # a catalogue mesh must build without any warning
                cache[name, size] = load_structure(name, size)
        return cache[name, size]
    return get


# ------------------------------------------------------------------------------------------------ discovery
def test_catalogue_found_through_importlib_resources():
    files = {p.name[:-5] for p in resources.files("formfind.catalogue").iterdir() if p.name.endswith(".toml")}
    assert REQUIRED <= files
    assert set(NAMES) == files


def test_list_structures_infos():
    infos = list_structures()
    assert [i.name for i in infos] == sorted(i.name for i in infos)
    for info in infos:
        spec = read_spec(resources.files("formfind.catalogue").joinpath(f"{info.name}.toml"))
        assert info.size == spec["size"] >= 100
        assert info.description and info.tags and info.generator in GENERATORS
        assert spec["name"] == info.name  # file names are catalogue names
        assert spec["units"] == "m"


# ------------------------------------------------------------------------------------------------ every structure
@pytest.mark.parametrize("size", SIZES)
@pytest.mark.parametrize("name", NAMES)
def test_structure_builds_and_is_plausible(built, name, size):
    s = built(name, size)
    m = s.mesh
    assert isinstance(s, Structure) and s.name == name and s.size_requested == size
    assert size / 1.5 <= m.n_vertices <= size * 1.5
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert m.validate(fix_orientation=False) is m  # valid and already consistently oriented
    v = m.vertices
    assert np.isfinite(v).all()
    # supports: sorted unique, non-empty, leave a solvable system
    assert s.supports.size > 0 and np.all(np.diff(s.supports) > 0)
    assert check_supports(m, s.supports).tolist() == s.supports.tolist()
    # counter-clockwise from above
    if m.n_faces:
        assert np.all(m.face_plan_areas() > 0)
    # supports at the lowest level, free vertices above them
    diag = m.bbox_diagonal
    zmin = v[:, 2].min()
    assert v[s.supports, 2].max() - zmin <= 1e-9 * diag
    free = np.ones(m.n_vertices, dtype=bool)
    free[s.supports] = False
    assert np.all(v[free, 2] > v[s.supports, 2].min())
    # masonry-like proportions: plan 5..20 m, rise/span 0.15..0.5 (span = the larger plan extent)
    ext = v.max(axis=0) - v.min(axis=0)
    span = max(ext[0], ext[1])
    assert 5.0 <= span <= 20.0
    assert 0.15 <= ext[2] / span <= 0.5
    # loads and material
    assert s.thickness > 0 and s.unit_weight > 0 and s.live_load >= 0
    assert s.point_loads.shape == (m.n_vertices,) and np.all(s.point_loads >= 0)
    assert s.units == "m"


def test_structure_is_frozen_and_read_only(built):
    s = built("pavilion-vault", 100)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.thickness = 1.0
    with pytest.raises(ValueError):
        s.supports[0] = 3
    with pytest.raises(ValueError):
        s.point_loads[0] = 3.0


def test_default_size_and_defaults():
    s = load_structure("pavilion-vault")
    info = {i.name: i for i in list_structures()}["pavilion-vault"]
    assert s.size_requested == info.size
    assert abs(s.mesh.n_vertices - info.size) <= 0.1 * info.size
    assert s.thickness == pytest.approx(0.1) and s.unit_weight == pytest.approx(20.0)
    assert not s.point_loads.any()
    assert s.spec["loads"]["point_loads"] == [] and s.spec["noise"] is None


def test_generation_scales_to_large_sizes():
    for name in ("pavilion-vault", "dome-tri", "hex-shell", "vault-openings"):
        v, faces, lines = GENERATORS[name](30000, **read_spec(
            resources.files("formfind.catalogue").joinpath(f"{name}.toml"))["parameters"])
        assert abs(len(v) - 30000) <= 0.05 * 30000


# ------------------------------------------------------------------------------------------------ specifics
@pytest.mark.parametrize("size", SIZES)
def test_arch(built, size):
    s = built("arch", size)
    m = s.mesh
    assert m.n_faces == 0 and len(m.lines) == size - 1 and m.n_vertices == size
    assert s.supports.tolist() == [0, size - 1]
    x, z = m.vertices[:, 0], m.vertices[:, 2]
    span, rise = x.max() - x.min(), s.spec["parameters"]["rise"]
    assert span == pytest.approx(10.0) and z.max() == pytest.approx(rise, rel=1e-3)
    np.testing.assert_allclose(z, 4 * rise * (x - x.min()) * (x.max() - x) / span ** 2, atol=1e-12)
    # the line load is lumped per plan length: the total is q * span, interior vertices carry q * dx
    q = s.line_load
    assert q > 0
    assert s.point_loads.sum() == pytest.approx(q * span)
    np.testing.assert_allclose(s.point_loads[1:-1], q * span / (size - 1))


def test_outer_boundary_supports_and_free_openings(built):
    for name in ("dome-oculus", "vault-openings"):
        s = built(name, 2000)
        loops = s.mesh.boundary_loops
        assert len(loops) >= (2 if name == "dome-oculus" else 3)
        assert set(s.supports.tolist()) == set(loops[0].tolist())
        for hole in loops[1:]:
            assert not np.isin(hole, s.supports).any()
            assert s.mesh.vertices[hole, 2].min() > 0.1


def test_barrel_vault_long_edges(built):
    s = built("barrel-vault", 2000)
    v = s.mesh.vertices
    on_long = np.isclose(np.abs(v[:, 1]), 4.0)
    assert set(s.supports.tolist()) == set(np.flatnonzero(on_long).tolist())
    assert s.live_load > 0


def test_cross_vault_corners_and_crown_load(built):
    s = built("cross-vault", 2000)
    v = s.mesh.vertices
    np.testing.assert_allclose(np.abs(v[s.supports, :2]), 5.0)
    assert s.supports.size == 4
    k = int(np.argmax(s.point_loads))
    assert s.point_loads.sum() == pytest.approx(5.0)
    assert np.linalg.norm(v[k] - [0, 0, 2.5]) <= np.linalg.norm(v - [0, 0, 2.5], axis=1).min() + 1e-12


@pytest.mark.parametrize("size", SIZES)
def test_fan_vault_columns(built, size):
    s = built("fan-vault", size)
    v = s.mesh.vertices[s.supports]
    cols = np.array([[a, b] for a in (-3, 3) for b in (-3, 3)] + [[a, b] for a in (-6, 6) for b in (-6, 6)])
    assert s.supports.size == 8
    d = np.linalg.norm(v[:, None, :2] - cols[None], axis=2).min(axis=1)
    np.testing.assert_allclose(d, 0.0, atol=1e-9)
    interior = ~s.mesh.boundary_vertex_mask[s.supports]
    assert interior.sum() == 4


def test_domes(built):
    tri = built("dome-tri", 2000)
    assert set(np.unique(tri.mesh.face_degrees).tolist()) == {3}
    quad = built("dome-quad", 2000)
    assert set(np.unique(quad.mesh.face_degrees).tolist()) == {3, 4}
    for s in (tri, quad):
        r = np.linalg.norm(s.mesh.vertices[s.supports, :2], axis=1)
        np.testing.assert_allclose(r, 5.0)
        # spherical: all vertices on one sphere
        v = s.mesh.vertices
        rise, a = v[:, 2].max(), 5.0
        radius = (a ** 2 + rise ** 2) / (2 * rise)
        np.testing.assert_allclose(np.linalg.norm(v - [0, 0, rise - radius], axis=1), radius, rtol=1e-9)


def test_hex_shell_faces(built):
    s = built("hex-shell", 2000)
    deg = s.mesh.face_degrees
    assert set(np.unique(deg).tolist()) <= {4, 5, 6}
    interior_faces = ~np.isin(np.arange(s.mesh.n_faces), s.mesh.edge_faces[s.mesh.boundary_edge_mask].ravel())
    assert np.all(deg[interior_faces] == 6)
    assert np.mean(deg == 6) > 0.8


def test_noisy_and_perturbed_versions(built):
    clean, noisy = built("pavilion-vault", 2000), built("pavilion-vault-noisy", 2000)
    assert np.array_equal(clean.mesh.face_indices, noisy.mesh.face_indices)
    assert np.array_equal(clean.supports, noisy.supports)
    d = np.linalg.norm(noisy.mesh.vertices - clean.mesh.vertices, axis=1)
    assert np.all(d[clean.supports] == 0) and np.count_nonzero(d) == clean.mesh.n_vertices - clean.supports.size
    h = clean.mesh.edge_lengths().mean()
    assert d.max() <= 0.1 * np.sqrt(3) * h * 1.01
    again = load_structure("pavilion-vault-noisy", 2000)  # fixed seed: reproducible
    np.testing.assert_array_equal(again.mesh.vertices, noisy.mesh.vertices)

    cross, pert = built("cross-vault", 2000), built("cross-vault-perturbed", 2000)
    np.testing.assert_array_equal(pert.mesh.vertices[:, 2], cross.mesh.vertices[:, 2])  # heights kept
    moved = np.linalg.norm(pert.mesh.vertices[:, :2] - cross.mesh.vertices[:, :2], axis=1) > 0
    bnd = cross.mesh.boundary_vertex_mask
    assert not moved[bnd].any() and moved[~bnd].mean() > 0.99


# ------------------------------------------------------------------------------------------------ spec files
def write(tmp_path, text, name="custom.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_load_by_path(tmp_path):
    p = write(tmp_path, catalogue_text("cross-vault").replace('name = "cross-vault"', 'name = "my-vault"'))
    s = load_structure(p, size=400)
    assert s.name == "my-vault" and s.mesh.n_vertices == 400
    assert load_structure(str(p), size=400).supports.tolist() == s.supports.tolist()


def test_units_are_converted_once(tmp_path):
    text = (catalogue_text("pavilion-vault").replace('units = "m"', 'units = "cm"')
            .replace("span = 10.0", "span = 1000.0").replace("rise = 2.5", "rise = 250.0"))
    s = load_structure(write(tmp_path, text), size=400)
    ref = load_structure("pavilion-vault", size=400)
    assert s.units == "cm"
    np.testing.assert_allclose(s.mesh.vertices, ref.mesh.vertices, atol=1e-12)


def test_file_support_rule_is_relative_to_the_spec(tmp_path):
    (tmp_path / "sup.txt").write_text("0\n399\n")
    text = catalogue_text("pavilion-vault").replace('supports = "outer"', 'supports = "file:sup.txt"')
    assert load_structure(write(tmp_path, text), size=400).supports.tolist() == [0, 399]


@pytest.mark.parametrize("edit, pattern", [
    (lambda t: t.replace('generator = "pavilion-vault"\n', ""), r"custom\.toml: field 'generator' is missing"),
    (lambda t: t.replace('supports = "outer"\n', ""), r"field 'supports' is missing"),
    (lambda t: t.replace("size = 1024\n", ""), r"field 'size' is missing"),
    (lambda t: t.replace("thickness = 0.1", 'thickness = "thick"'),
     r"custom\.toml: field 'loads\.thickness' must be a number \(m\), got str 'thick'"),
    (lambda t: t.replace("thickness = 0.1", "thickness = -0.1"),
     r"field 'loads\.thickness' must be a finite non-negative number \(m\), got -0\.1"),
    (lambda t: t.replace("unit_weight = 20.0", "unit_weight = -20.0"), r"field 'loads\.unit_weight'"),
    (lambda t: t.replace('generator = "pavilion-vault"', 'generator = "blob"'),
     r"field 'generator' names an unknown generator 'blob'; available: arch, barrel-vault"),
    (lambda t: t.replace('generator = "pavilion-vault"', 'generator = "pavilion_vault"'),   # no hint before
     r"unknown generator 'pavilion_vault' \(did you mean 'pavilion-vault'\?\); available: arch"),
    (lambda t: t.replace("rise = 2.5", "rise = 2.5\nspam = 1.0"),
     r"field 'parameters\.spam' is not a parameter of generator 'pavilion-vault' \(did you mean 'span'\?\); "
     r"it accepts span"),
    (lambda t: t.replace("rise = 2.5", 'rise = "high"'), r"field 'parameters\.rise' must be a number, got str"),
    (lambda t: t.replace('profile = "parabolic"', 'profile = "gothic"'),
     r"custom\.toml: field 'parameters\.profile' must be one of 'parabolic', 'circular', got 'gothic'"),
    (lambda t: t.replace("rise = 2.5", "rise = -1.0"), r"field 'parameters\.rise' must be a positive number"),
    (lambda t: "colour = 'red'\n" + t, r"field 'colour' is not a spec field; valid fields: name"),
    (lambda t: t.replace("[loads]", "[loads]\nthicknes = 0.2"), r"field 'loads.thicknes' is not a load field \(did you "
                                                                  r"mean 'thickness'\?\); valid: thickness"),
    (lambda t: t.replace("size = 1024", "size = 12.5"), r"field 'size' must be an integer vertex count >= 10"),
    (lambda t: t.replace('tags = [', 'tags = [1, '), r"field 'tags' must be a list of strings"),
    (lambda t: t.replace('units = "m"', 'units = "ft"'), r"field 'units' must be one of 'm', 'cm', 'mm'"),
    (lambda t: t.replace("[loads]", "[loads]\nsnow = 1.0"), r"field 'loads\.snow' is not a load field"),
    (lambda t: t + "point_loads = [{ vertex = 1 }]\n", r"'loads\.point_loads\[0\]\.fz' is missing"),
    (lambda t: t + "point_loads = [{ vertex = 1, near = [0, 0, 0], fz = 1.0 }]\n", r"exactly one of 'vertex'"),
    (lambda t: t + "point_loads = [{ near = [0, 0], fz = 1.0 }]\n", r"point_loads\[0\]\.near' must be a point"),
    (lambda t: t + "point_loads = [{ vertex = 1, fz = -3.0 }]\n", r"fz' must be a finite non-negative number"),
    (lambda t: t + "\n[noise]\namplitude = 'big'\n", r"field 'noise\.amplitude' must be a non-negative number"),
    (lambda t: t + "\n[plan_noise]\namplitude = 0.6\nseed = 1\n", r"'plan_noise\.amplitude' must be below 0\.4"),
    (lambda t: t.replace('supports = "outer"', 'supports = 3'), r"field 'supports' must be a support rule"),
    (lambda t: t.replace('supports = "outer"', 'supports = "outr"'),
     r"field 'supports' = 'outr': unknown support rule 'outr'"),
    (lambda t: t + "point_loads = [{ vertex = 5000, fz = 1.0 }]\n",
     r"'loads\.point_loads\[0\]\.vertex' = 5000 is out of range"),
    (lambda t: t.replace("[loads]", "[loads"), r"custom\.toml: not valid TOML"),
])
def test_spec_errors(tmp_path, edit, pattern):
    p = write(tmp_path, edit(catalogue_text("pavilion-vault")))
    with pytest.raises(SpecError, match=pattern):
        load_structure(p, size=100)


def test_support_rule_selecting_nothing_names_the_spec(tmp_path):
    text = catalogue_text("pavilion-vault").replace('supports = "outer"', 'supports = "below:-3"')
    with pytest.raises(SupportError, match=r"custom\.toml: field 'supports' = 'below:-3' at size 100:.*selects no "
                                           r"vertex"):
        load_structure(write(tmp_path, text), size=100)


def test_unknown_names_and_sizes(tmp_path):
    with pytest.raises(SpecError, match=r"unknown structure 'pavillion' \(did you mean 'pavilion-vault'\?\); the "
                                        r"catalogue has arch, .*pavilion-vault"):
        load_structure("pavillion")
    with pytest.raises(SpecError, match=r"unknown structure 'zzz'; the catalogue has"):   # nothing near: no guess
        load_structure("zzz")
    with pytest.raises(SpecError, match=r"no such spec file"):
        load_structure(tmp_path / "nope.toml")
    # an existing folder or device is not "no such file": say what it is
    with pytest.raises(SpecError, match=r"is a directory, not a spec or mesh file; give the file inside it"):
        load_structure(tmp_path)
    if Path("/dev/null").exists():
        with pytest.raises(SpecError, match=r"/dev/null: not a regular file; give an existing .toml spec"):
            load_structure("/dev/null")
    with pytest.raises(OptionError, match=r"size must be an integer vertex count >= 10, got 3"):
        load_structure("arch", size=3)
    with pytest.raises(OptionError, match=r"got 100\.5"):
        load_structure("arch", size=100.5)


def test_catalogue_rules_resolve_the_same_on_the_stored_mesh(built):
    # the stored supports are what the rule selects on the generated geometry (clean specs)
    for name in ("barrel-vault", "fan-vault", "dome-oculus"):
        s = built(name, 2000)
        assert resolve_supports(s.mesh, s.supports_rule).tolist() == s.supports.tolist()


# ------------------------------------------------------------------------------------------------ generator options
def test_generator_options():
    from formfind.mesh import PolygonMesh
    v, f, lines = GENERATORS["arch"](51, span=8.0, rise=2.0, shape="circular")
    radius = (4.0 ** 2 + 2.0 ** 2) / 4.0
    np.testing.assert_allclose(np.hypot(v[:, 0], v[:, 2] - (2.0 - radius)), radius)
    v, f, _ = GENERATORS["dome-quad"](500, pole="polygon")
    m = PolygonMesh.from_faces(v, f)
    assert m.face_degrees.max() >= 6 and np.all(m.face_plan_areas() > 0)
    v, f, _ = GENERATORS["barrel-vault"](500, profile="parabolic")
    np.testing.assert_allclose(v[:, 2], 2.5 * (1 - (v[:, 1] / 4.0) ** 2), atol=1e-12)
    with pytest.raises(SpecError, match=r"'parameters\.rise' = 6 exceeds half the span \(5\)"):
        GENERATORS["dome-tri"](500, span=10.0, rise=6.0)
    with pytest.raises(SpecError, match=r"'parameters\.openings' \[0\] and \[1\] are 1 m apart"):
        GENERATORS["vault-openings"](500, openings=[[-1.5, 0.0, 1.0], [1.5, 0.0, 1.0]])
    with pytest.raises(SpecError, match=r"'parameters\.openings' \[0\].* of the edge"):
        GENERATORS["vault-openings"](500, openings=[[5.0, 0.0, 1.0]])
    with pytest.raises(SpecError, match=r"'parameters\.oculus' must be a diameter"):
        GENERATORS["dome-quad"](500, oculus=9.0)


def test_openings_too_close_for_the_grid_read_as_a_sentence():
    """``formfind solve vault-openings --size 25`` said "field 'parameters.openings' are too close ..."."""
    with pytest.raises(SpecError, match=r"^catalogue spec vault-openings.toml: field 'parameters.openings' holds "
                                        r"openings too close to each other or to the edge for a grid of 5 x 5 "
                                        r"\(size 25\): they would share vertex \d+; use a larger size \(--size\)"):
        load_structure("vault-openings", size=25)


def test_a_point_load_off_the_structure_is_refused(tmp_path):
    """A spec's point load ``near = [0, 0, 2500]`` (millimetres in a metre spec) loaded the vertex nearest that
    point, 2.5 km away, without a word; a point more than one edge length outside the mesh's box is refused,
    naming the field, the mesh's extent and the distance."""
    root = Path(__file__).resolve().parent.parent / "structures"
    text = (root / "cross-vault.toml").read_text()
    assert "near = [0.0, 0.0, 2.5]" in text
    (tmp_path / "mm.toml").write_text(text.replace("near = [0.0, 0.0, 2.5]", "near = [0.0, 0.0, 2500.0]"))
    with pytest.raises(SpecError, match=r"field 'loads.point_loads\[0\].near' = \[0, 0, 2500\] lies off the mesh, "
                                        r"which spans x -5..5, y -5..5, z 0..2.47526 m \(its nearest vertex, \d+, is "
                                        r"2.5e\+03 m away\); give a point on the structure"):
        load_structure(tmp_path / "mm.toml", size=100)
    (tmp_path / "near.toml").write_text(text.replace("near = [0.0, 0.0, 2.5]", "near = [0.2, 0.0, 2.7]"))
    assert load_structure(tmp_path / "near.toml", size=100).point_loads.sum() == pytest.approx(5.0)
