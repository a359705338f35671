"""Tests of formfind.notebook: the PNG and HTML a result shows in Jupyter."""
from __future__ import annotations

import base64
import io
import re

import numpy as np
import pytest

from formfind import notebook as NB


@pytest.fixture(scope="module")
def results():
    from formfind.structures import load_structure
    from formfind.thrust import ThrustNetwork, form_find

    a = form_find(ThrustNetwork.from_structure(load_structure("cross-vault", size=100)), tol=1e-6)
    b = form_find(ThrustNetwork.from_structure(load_structure("pavilion-vault", size=100)), tol=1e-6)
    return a, b


def decode(png: bytes) -> np.ndarray:
    from matplotlib.image import imread
    return imread(io.BytesIO(png), format="png")


def test_png_is_a_picture_that_depends_on_the_result(results):
    a, b = results
    pa, pb = NB.result_png(a, size=(320, 240)), NB.result_png(b, size=(320, 240))
    assert pa[:8] == b"\x89PNG\r\n\x1a\n"
    ia, ib = decode(pa), decode(pb)
    assert ia.shape[:2] == (240, 320)
    assert ia[..., :3].std() > 0.02, "blank canvas"
    assert ia.shape != ib.shape or np.abs(ia - ib).mean() > 1e-3


def test_matplotlib_fallback(results):
    png = NB.result_png(results[0], size=(300, 200), backend="matplotlib")
    assert decode(png)[..., :3].std() > 0.02


def test_html_has_picture_table_and_status(results):
    a = results[0]
    h = NB.result_html(a, size=(300, 200))
    m = re.search(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', h)
    assert m and base64.b64decode(m.group(1))[:4] == b"\x89PNG"
    s = a.summary()
    assert "converged" in h and f"{s['total_load']:.4g} kN" in h
    for key in ("residual_max_rel", "deviation_max", "max_force", "n_vanishing_edges"):
        assert f">{key}<" in h


def test_html_survives_a_failing_picture(results, monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("no renderer here")
    monkeypatch.setattr(NB, "result_png", boom)
    h = NB.result_html(results[0])
    assert "picture not available: no renderer here" in h and ">iterations<" in h


def test_perfect_result_displays():
    from formfind import testing as T
    from formfind.perfect import perfect_laplacian

    r = perfect_laplacian(T.make_class_mesh("delaunay_square", np.random.default_rng(1)))
    png = NB.result_png(r, size=(240, 240), backend="matplotlib")
    assert decode(png)[..., :3].std() > 0.02
    rows = dict(NB.summary_rows(r))
    assert rows["kind"] == "perfect" and "perfect_laplacian_exists" in rows
    assert not rows["max_force_density"].endswith("kN/m")     # weights of a mesh, not force densities


def test_wrong_inputs_are_option_errors(results, tmp_path):
    """``result_png(None)`` was a raw AttributeError, and ``result_html(res, size=(10**6, 10**6))`` aborted the
    whole process inside VTK (std::bad_alloc: a notebook's kernel dies); both are refused up front now, and the
    HTML says why where its picture would be."""
    from formfind.errors import OptionError
    from formfind.output import write_result_folder
    from formfind.viz import MAX_PICTURE_SIDE
    for call in (NB.result_png, NB.result_html, NB.summary_rows):
        with pytest.raises(OptionError, match="result must be a formfind result .*not NoneType"):
            call(None)
    big = (MAX_PICTURE_SIDE + 1, 64)
    with pytest.raises(OptionError, match=r"size must be at most \(8192, 8192\) pixels"):
        NB.result_png(results[0], size=big, backend="matplotlib")
    assert "picture not available: size must be at most" in NB.result_html(results[0], size=(10 ** 6, 10 ** 6))
    with pytest.raises(OptionError, match="result must be a formfind result .*not dict"):
        write_result_folder({"kind": "thrust"}, tmp_path / "x")
    with pytest.raises(OptionError, match="outdir must be a folder path, not NoneType"):
        write_result_folder(results[0], None)
    assert not (tmp_path / "x").exists()


def test_inputs_print_as_one_line_summaries():
    """A mesh, a load case, a catalogue structure and a network print their sizes, not every coordinate (the
    dataclass default was thousands of lines at 1e4 vertices)."""
    from formfind.loads import LoadCase
    from formfind.mesh import PolygonMesh
    from formfind.structures import load_structure
    from formfind.thrust import ThrustNetwork

    s = load_structure("pavilion-vault", size=10_000)
    net = ThrustNetwork.from_structure(s)
    for text in (repr(s), repr(s.mesh), repr(net)):
        assert "\n" not in text and "array(" not in text and len(text) < 400, text
    n, f = s.mesh.n_vertices, s.mesh.n_faces
    assert repr(s.mesh) == f"<PolygonMesh: {n} vertices, {f} quads, {s.mesh.n_edges} edges, 10 x 10 x 2.5 m>"
    assert repr(s).startswith("<Structure 'pavilion-vault' (size 10000): ")
    assert f"{len(s.supports)} supports (outer); thickness 0.1 m x 20 kN/m3>" in repr(s)
    assert repr(net).startswith(f"<ThrustNetwork 'pavilion-vault': {n} vertices") and "thickness=0.1" in repr(net)
    mixed = PolygonMesh.from_faces(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0.5]], float),
                                   [[0, 1, 2, 3], [1, 4, 2]])
    assert repr(mixed) == "<PolygonMesh: 5 vertices, 2 faces (3-4 sides), 6 edges, 2 x 1 x 0.5 m>"
    one = PolygonMesh.from_faces(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 1.5, 0]], float),
                                 [[0, 1, 2, 4, 3]])
    assert repr(one) == "<PolygonMesh: 5 vertices, 1 face (5 sides), 5 edges, 1 x 1.5 x 0 m>"
    case = LoadCase(point_loads=np.full(1000, 0.5), given=np.r_[np.full(999, 2.0), np.nan])
    assert "point_loads=<1000 values, total 500>" in repr(case) and "given=<1000 values, total 1998>" in repr(case)
    assert repr(LoadCase()) == ("LoadCase(thickness=0.1, unit_weight=20.0, live_load=0.0, line_load=0.0, "
                                "line_load_per='length', point_loads=None, self_weight=True, given=None)")


def test_an_assessment_prints_as_one_line():
    """A Vault and an AssessState printed every bound, load, vertex and weight (7 000 and 10 000 characters for a
    100-vertex vault) into the cell: one line each now, with the figures a designer reads first."""
    from formfind.assess import feasibility, thrust_extremes, vault_from_structure

    v = vault_from_structure("pavilion-vault", size=100, thickness=0.3)
    state = feasibility(v)
    assert repr(v) == ("<Vault 'pavilion-vault': 100 vertices, 81 quads, 180 edges, 10 x 10 x 2.469 m; 36 supports; "
                       f"thickness 0.3 m; total load {v.loads.sum():.6g} kN; support heights free>")
    assert repr(state) == (f"<AssessState feasible: ok; thrust {state.thrust:.6g} kN, beta 1, residual "
                           f"{state.residual_max_rel:.1e}; {state.method}>")
    thin = vault_from_structure("pavilion-vault", size=100, thickness=0.01)
    low, _ = thrust_extremes(thin)
    assert repr(low).startswith("<AssessState min_thrust: infeasible; no network, beta 1, leaves the section by ")
    for text in (repr(v), repr(state), repr(low)):
        assert "\n" not in text and "array(" not in text and len(text) < 300, text


def test_a_mesh_file_and_a_steady_state_print_as_one_line(tmp_path):
    """read_mesh_file's MeshFile printed every support index and load, and the steady-state program's SteadyState
    every position and force density."""
    import formfind as ff
    from formfind.steady import SteadyStateProgram
    from formfind.thrust import ThrustNetwork

    net = ThrustNetwork.from_structure(ff.load_structure("cross-vault", size=100))
    res = ff.form_find(net)
    res.save(tmp_path / "r", pictures=False)
    read = ff.read_mesh_file(tmp_path / "r" / "form_diagram.compas.json")
    assert repr(read) == (f"<MeshFile compas, m: {read.mesh!r}; 4 supports; loads on {read.mesh.n_vertices} "
                          f"vertices; force densities on {read.mesh.n_edges} edges>")
    assert repr(ff.read_mesh_file(tmp_path / "r" / "network.obj")) == f"<MeshFile obj, m: {read.mesh!r}>"
    free = np.flatnonzero(~net.support_mask)
    links = ~(net.support_mask[net.mesh.edges].all(axis=1))
    prog = SteadyStateProgram(net.mesh.vertices, net.mesh.edges[links], free, net.mesh.edge_lengths()[links])
    st = prog.solve(0.99, net.vertex_loads()[free])
    assert repr(st).startswith(f"<SteadyState {st.status}: {st.iterations} iterations, ")
    assert repr(st).endswith(f"; 100 vertices, {int(links.sum())} links, {int(st.slack.sum())} slack>")


def test_results_of_the_other_tools_print_as_one_line(results, tmp_path):
    """A parameterization, its maps, a force diagram, an Airy lift and a sweep print a summary line, not their
    arrays or every row."""
    from formfind import dual
    from formfind.param import parameterize
    from formfind.structures import load_structure
    from formfind.sweep import run_sweep

    res = results[0]
    fd = dual.force_diagram(res.mesh, res.vertices, res.weights, res.fixed)
    lift = dual.airy_lift(res.mesh, res.vertices, res.weights, res.fixed)
    param = parameterize(load_structure("pavilion-vault", size=100).mesh)
    sweep = run_sweep({"base": {"structure": "arch", "size": 20}, "parameters": {"generator.rise": [2.0, 3.0]},
                       "output": {"vtp": False, "thumbnail": False}}, tmp_path / "sweep", workers=0, plots=False)
    texts = [repr(fd), repr(lift), repr(param), repr(param.maps["uniform"]), repr(sweep)]
    for text in texts:
        assert "\n" not in text and "array(" not in text and len(text) < 300, text
    assert texts[0].startswith(f"<ForceDiagram perpendicular: {len(fd.vertices)} vertices, {len(fd.edges)} edges")
    assert f"dual_closure_max {fd.dual_closure_max:.3g}>" in texts[0]
    assert texts[1] == (f"<AiryLift: {len(lift.vertices)} vertices, {res.mesh.n_faces} faces, 0 cut edges, "
                        f"continuity error {lift.continuity_error_max:.3g}>")
    assert texts[2].startswith("<ParamResult perfect/circle: flip-free, 0 flipped, 0 degenerate, conformal mean ")
    assert texts[2].endswith("; maps perfect, igl-polygon, uniform; 100 vertices, 81 faces>")
    assert texts[3].startswith("<ParamMap uniform: ok, 0 flipped, 0 degenerate, conformal mean ")
    assert texts[4].startswith(f"<SweepResult {tmp_path / 'sweep'}: 2 variants, 2 run, 0 already done, 2 converged, "
                               f"0 failed, ")


def test_a_result_saves_its_own_folder(results, tmp_path):
    """``res.save(outdir)`` is write_result_folder(res, outdir) (a notebook had to import formfind.output for it),
    with the same keywords; a mistyped one is an OptionError naming the nearest, not a raw TypeError."""
    import json
    from formfind.errors import OptionError
    from formfind.output import write_result_folder
    res = results[1]
    saved = res.save(tmp_path / "a", pictures=False, diagrams="none")
    direct = write_result_folder(res, tmp_path / "b", pictures=False, diagrams="none")
    assert saved["files"] == direct["files"] and "network.obj" in saved["files"]
    assert (tmp_path / "a" / "forces.csv").read_text() == (tmp_path / "b" / "forces.csv").read_text()
    assert json.loads((tmp_path / "a" / "result.json").read_text())["status"] == res.status
    assert not any(f.endswith(".png") for f in saved["files"])
    with pytest.raises(OptionError, match=r"unknown option 'picture' of save \(did you mean 'pictures'\?\)"):
        res.save(tmp_path / "c", picture=False)
    assert not (tmp_path / "c").exists()
    # pictures="no" was truthy (the pictures drawn), and command=5 wrote a result.json its own schema refuses
    for kwargs, match in (({"pictures": "no"}, r"pictures must be True or False, got 'no'"),
                          ({"vtp": 0}, r"vtp must be True or False, got 0"),
                          ({"command": 5}, r"command must be the command line as text \(or None\), not int")):
        with pytest.raises(OptionError, match=match):
            res.save(tmp_path / "c", **kwargs)
        assert not (tmp_path / "c").exists()
