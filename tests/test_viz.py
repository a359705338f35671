"""Tests of formfind.viz: every picture is a real, non-blank PNG whose pixels follow the input.

Small meshes are built here (a 6 x 6 quad grid lifted to a paraboloid). The pyvista tests run only where
off-screen rendering works (probed in a child process); they are skipped with the probe's reason otherwise.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from formfind import OptionError, PolygonMesh
from formfind import viz
from formfind.errors import FormfindInputError


SMALL = (480, 360)  # pixels: small pictures keep the file fast


# ---------------------------------------------------------------------------------------------- fixtures
def grid_mesh(k: int = 6, rise: float = 1.5, size: float = 4.0) -> PolygonMesh:
    """k x k quads over a size x size square, lifted to a paraboloid of the given rise."""
    u = np.linspace(0.0, size, k + 1)
    xx, yy = np.meshgrid(u, u, indexing="xy")
    x, y = xx.ravel(), yy.ravel()
    c = size / 2
    z = rise * (1.0 - ((x - c) ** 2 + (y - c) ** 2) / (2 * c * c))
    faces = [[j * (k + 1) + i, j * (k + 1) + i + 1, (j + 1) * (k + 1) + i + 1, (j + 1) * (k + 1) + i]
             for j in range(k) for i in range(k)]
    return PolygonMesh.from_faces(np.column_stack([x, y, z]), faces)


def network_data(mesh: PolygonMesh):
    x = mesh.vertices
    forces = 1.0 + 5.0 * mesh.edge_lengths() * (1.0 + x[mesh.edges].mean(axis=1)[:, 2])
    supports = np.flatnonzero(mesh.boundary_vertex_mask)
    centre = x[:, :2].mean(axis=0)
    inward = np.column_stack([centre - x[supports, :2], np.zeros(len(supports))])
    reactions = 0.3 * inward + np.array([0.0, 0.0, 2.0])
    return forces, supports, reactions


def image(path) -> np.ndarray:
    from matplotlib.image import imread

    path = Path(path)
    assert path.is_file() and path.stat().st_size > 0
    img = imread(path)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100, img.shape
    rgb = img[..., :3].astype(np.float64)
    assert rgb.std() > 0.02, f"{path.name} looks blank (pixel std {rgb.std():.4f})"
    return rgb


def differ(a: np.ndarray, b: np.ndarray) -> bool:
    if a.shape != b.shape:
        return True
    return float(np.abs(a - b).mean()) > 1e-3


def no_temp_files(folder: Path) -> bool:
    return not [p for p in folder.iterdir() if ".tmp" in p.name]


@pytest.fixture(scope="module")
def meshes():
    return grid_mesh(6, rise=1.5), grid_mesh(6, rise=0.4, size=6.0)


@pytest.fixture(scope="module")
def pyvista_ok():
    status = viz.pyvista_status()
    if not status.available:
        pytest.skip(f"pyvista off-screen rendering is not possible here: {status.message}")
    return status


# ---------------------------------------------------------------------------------------------- render_network
def test_render_network_matplotlib_draws_and_follows_input(tmp_path, meshes):
    a, b = meshes
    pictures = {}
    for name, m, view in (("a", a, "iso"), ("b", b, "iso"), ("a_top", a, "top")):
        f, s, r = network_data(m)
        out = viz.render_network(tmp_path / f"{name}.png", m, m.vertices, f, s, r,
                                 input_vertices=m.vertices + [0.0, 0.0, 0.3], view=view, title="vault",
                                 backend="matplotlib", size=SMALL)
        assert out == (tmp_path / f"{name}.png", "matplotlib")
        pictures[name] = image(out.path)
    assert differ(pictures["a"], pictures["b"])      # same options, another mesh
    assert differ(pictures["a"], pictures["a_top"])  # same mesh, another view
    assert no_temp_files(tmp_path)


def test_render_network_colours_follow_forces(tmp_path, meshes):
    a, _ = meshes
    f, s, _ = network_data(a)
    one = image(viz.render_network(tmp_path / "1.png", a, a.vertices, f, s, backend="matplotlib", size=SMALL).path)
    flipped = image(viz.render_network(tmp_path / "2.png", a, a.vertices, f.max() + f.min() - f, s,
                                       backend="matplotlib", size=SMALL).path)
    assert differ(one, flipped)


def test_render_network_tension_and_inactive_edges(tmp_path, meshes):
    a, _ = meshes
    f, s, _ = network_data(a)
    f = f.copy()
    f[:5] = -2.0          # tension: diverging colour scale
    f[5:8] = np.nan       # inactive edges: grey dashed
    image(viz.render_network(tmp_path / "t.png", a, a.vertices, f, s, backend="matplotlib", size=SMALL).path)


def test_render_network_edge_only_arch(tmp_path):
    t = np.linspace(0.0, np.pi, 9)
    v = np.column_stack([np.cos(t), 0.0 * t, np.sin(t)])
    arch = PolygonMesh.from_faces(v, [], lines=[[i, i + 1] for i in range(8)])
    f = np.linspace(1.0, 2.0, arch.n_edges)
    img = image(viz.render_network(tmp_path / "arch.png", arch, v, f, [0, 8], [[0.5, 0, 1], [-0.5, 0, 1]],
                                   input_vertices=1.1 * v, view="front", backend="matplotlib", size=SMALL).path)
    assert img.shape[:2] == (SMALL[1], SMALL[0])


def test_render_network_pyvista(tmp_path, meshes, pyvista_ok):
    a, b = meshes
    pictures = {}
    for name, m, view in (("a", a, "iso"), ("b", b, "iso"), ("a_front", a, "front")):
        f, s, r = network_data(m)
        out = viz.render_network(tmp_path / f"{name}.png", m, m.vertices, f, s, r, input_vertices=m.vertices * 1.05,
                                 view=view, title="vault", backend="pyvista", size=SMALL)
        assert out.backend == "pyvista"
        pictures[name] = image(out.path)
    assert differ(pictures["a"], pictures["b"])
    assert differ(pictures["a"], pictures["a_front"])
    assert no_temp_files(tmp_path)


def test_auto_backend_falls_back_when_pyvista_unavailable(tmp_path, meshes, monkeypatch):
    a, _ = meshes
    f, s, _ = network_data(a)
    monkeypatch.setattr(viz, "pyvista_status", lambda: viz.OffscreenStatus(False, None, "no EGL (test)"))
    out = viz.render_network(tmp_path / "n.png", a, a.vertices, f, s, backend="auto", size=SMALL)
    assert out.backend == "matplotlib"
    image(out.path)
    with pytest.raises(viz.RenderBackendError, match="no EGL"):
        viz.render_network(tmp_path / "p.png", a, a.vertices, f, s, backend="pyvista", size=SMALL)
    assert not (tmp_path / "p.png").exists()


def _fake_probe(script: str, calls: list):
    """A stand-in for viz._probe_process: a child process running ``script``, counted in ``calls``."""
    def start():
        calls.append(script)
        return subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
    return start


@pytest.fixture
def fresh_probe(monkeypatch):
    """pyvista_status with no verdict yet and pyvista reported installed; its cache is cleared again after the
    test (the next pyvista_status probes for real), and a probe left running is ended."""
    monkeypatch.setattr(viz, "_pyvista_missing", lambda: None)
    monkeypatch.setattr(viz, "_started_probe", None)
    viz.pyvista_status.cache_clear()
    yield
    viz._stop_started_probe()
    viz.pyvista_status.cache_clear()


def test_a_probe_started_early_gives_the_verdict(fresh_probe, monkeypatch):
    """write_result_folder starts the off-screen probe (2 s) before the data files and the matplotlib pictures,
    and pyvista_status waits for that probe rather than starting a second one (formfind demo: 7.6 -> 5.5 s)."""
    calls = []
    monkeypatch.setattr(viz, "_probe_process", _fake_probe("print('FORMFIND_PROBE vtkFakeWindow ok')", calls))
    viz.start_pyvista_probe()
    viz.start_pyvista_probe()              # one probe at a time
    assert len(calls) == 1
    status = viz.pyvista_status()
    assert status.available and status.window_class == "vtkFakeWindow" and len(calls) == 1
    viz.start_pyvista_probe()              # the verdict is known: no probe
    assert len(calls) == 1 and viz._started_probe is None
    # a probe another process started (a child forked after it) is not this process's to read: it probes itself
    viz.pyvista_status.cache_clear()
    viz.start_pyvista_probe()
    monkeypatch.setattr(viz, "_started_by", -1)
    assert viz.pyvista_status().available and len(calls) == 3


def test_a_probe_nobody_asks_is_ended_and_a_hung_one_times_out(fresh_probe, monkeypatch):
    calls = []
    monkeypatch.setattr(viz, "_probe_process", _fake_probe("import time; time.sleep(120)", calls))
    viz.start_pyvista_probe()
    proc = viz._started_probe
    viz._stop_started_probe()              # what atexit runs: a run refused before its pictures
    assert proc.poll() is not None and viz._started_probe is None
    monkeypatch.setattr(viz, "PROBE_TIMEOUT_S", 0.5)
    viz.start_pyvista_probe()
    proc = viz._started_probe
    status = viz.pyvista_status()
    assert not status.available and "did not finish" in status.message and proc.poll() is not None


def test_a_failed_picture_costs_only_itself(tmp_path, monkeypatch):
    """The three pictures were drawn in one try block: a network picture that failed took convergence.png and
    force_diagram.png with it."""
    from formfind.output import write_result_folder
    from formfind.structures import load_structure
    from formfind.thrust import form_find

    def broken(*args, **kwargs):
        raise RuntimeError("no OpenGL (test)")
    monkeypatch.setattr(viz, "render_network", broken)
    res = form_find(load_structure("pavilion-vault", size=100))
    summary = write_result_folder(res, tmp_path / "r")
    files = set(summary["files"])
    assert {"convergence.png", "force_diagram.png"} <= files and "network.png" not in files
    assert "pictures incomplete: network.png: no OpenGL (test)" in summary["warnings"]
    assert "render_backend" not in summary


def test_auto_backend_reports_what_it_used(tmp_path, meshes):
    a, _ = meshes
    f, s, _ = network_data(a)
    out = viz.render_network(tmp_path / "n.png", a, a.vertices, f, s, view="top", size=SMALL)
    assert out.backend == ("pyvista" if viz.pyvista_status().available else "matplotlib")
    image(out.path)


def test_render_network_rejects_bad_input(tmp_path, meshes):
    a, _ = meshes
    f, s, r = network_data(a)
    with pytest.raises(OptionError, match="unknown view 'side'"):
        viz.render_network(tmp_path / "x.png", a, a.vertices, f, s, view="side")
    with pytest.raises(OptionError, match="size must be"):
        viz.render_network(tmp_path / "x.png", a, a.vertices, f, s, size=(10, 10))
    with pytest.raises(OptionError, match="unknown backend"):
        viz.render_network(tmp_path / "x.png", a, a.vertices, f, s, backend="opengl")
    with pytest.raises(FormfindInputError, match="one value per canonical edge"):
        viz.render_network(tmp_path / "x.png", a, a.vertices, f[:-1], s, backend="matplotlib", size=SMALL)
    with pytest.raises(FormfindInputError, match="reactions must be"):
        viz.render_network(tmp_path / "x.png", a, a.vertices, f, s, r[:-1], backend="matplotlib", size=SMALL)
    with pytest.raises(FormfindInputError, match="out of range"):
        viz.render_network(tmp_path / "x.png", a, a.vertices, f, [a.n_vertices], backend="matplotlib", size=SMALL)
    assert not (tmp_path / "x.png").exists()


def test_png_write_is_atomic_replace(tmp_path, meshes):
    a, _ = meshes
    f, s, _ = network_data(a)
    target = tmp_path / "net.png"
    target.write_bytes(b"old")
    viz.render_network(target, a, a.vertices, f, s, backend="matplotlib", size=SMALL)
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert no_temp_files(tmp_path)
    # a failing render leaves the previous picture untouched and no temporary file behind
    with pytest.raises(FormfindInputError):
        viz.render_network(target, a, a.vertices[:-1], f, s, backend="matplotlib", size=SMALL)
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert no_temp_files(tmp_path)


# ---------------------------------------------------------------------------------------------- displacement
def _displaced(mesh: PolygonMesh, amount: float) -> np.ndarray:
    x = mesh.vertices.copy()
    x[:, 2] += amount * np.sin(x[:, 0]) * np.cos(x[:, 1])
    return x


def test_render_displacement_matplotlib(tmp_path, meshes):
    a, _ = meshes
    small = image(viz.render_displacement(tmp_path / "s.png", a, _displaced(a, 0.1), a.vertices,
                                          backend="matplotlib", size=SMALL, title="displacement").path)
    other = image(viz.render_displacement(tmp_path / "o.png", a, a.vertices + 0.05 * a.vertices[:, [1, 0, 2]],
                                          a.vertices, backend="matplotlib", size=SMALL, title="displacement").path)
    top = image(viz.render_displacement(tmp_path / "t.png", a, _displaced(a, 0.1), a.vertices, view="top",
                                        backend="matplotlib", size=SMALL, title="displacement").path)
    assert differ(small, other)
    assert differ(small, top)


def test_render_displacement_pentagons_and_triangles(tmp_path):
    v = np.array([[0, 0, 0], [2, 0, 0], [3, 1, 0.5], [1.5, 2.5, 1], [0, 1.5, 0.5], [3, 3, 0.2]], float)
    m = PolygonMesh.from_faces(v, [[0, 1, 2, 3, 4], [2, 5, 3]])
    x = v + np.array([0, 0, 0.2]) * np.arange(6)[:, None] / 6
    for backend in ("matplotlib",) + (("pyvista",) if viz.pyvista_status().available else ()):
        image(viz.render_displacement(tmp_path / f"{backend}.png", m, x, v, backend=backend, size=SMALL, title="displacement").path)


def test_render_displacement_pyvista(tmp_path, meshes, pyvista_ok):
    a, b = meshes
    img_a = image(viz.render_displacement(tmp_path / "a.png", a, _displaced(a, 0.1), a.vertices,
                                          backend="pyvista", size=SMALL, title="displacement").path)
    img_b = image(viz.render_displacement(tmp_path / "b.png", b, _displaced(b, 0.3), b.vertices,
                                          backend="pyvista", size=SMALL, title="displacement").path)
    assert differ(img_a, img_b)


# ---------------------------------------------------------------------------------------------- convergence
def test_plot_convergence(tmp_path):
    k = np.arange(1, 30)
    runs = {
        "update": {"residual": 10.0 ** -(k / 3), "change": 0.5 ** k, "deviation": 1e-2 + 0 * k},
        "accelerated": {"residual": 10.0 ** -(k / 2), "change": 0.3 ** k, "deviation": 1.2e-2 + 0 * k},
        "ipopt": {"residual": np.array([1.0, 1e-3, 0.0, 1e-10]), "iteration": [1, 5, 9, 14]},
    }
    one = image(viz.plot_convergence(tmp_path / "c.png", runs, title="grid 6x6"))
    two = image(viz.plot_convergence(tmp_path / "d.png", {"update": runs["update"], "ipopt": runs["ipopt"]},
                                     keys=("residual", "change", "min_weight")))
    assert one.shape == two.shape and differ(one, two)
    with pytest.raises(FormfindInputError, match="no histories"):
        viz.plot_convergence(tmp_path / "f.png", {})


def test_convergence_plot_shows_a_lone_value(tmp_path, monkeypatch):
    """Past 30 iterations the lines have no markers, so a value between gaps (the distance estimate at the claim,
    after a jump's steps without one: dome-tri at 300 vertices, 4.4e-14 at iteration 34) was not drawn at all."""
    figures = {}
    save = viz._save_figure
    monkeypatch.setattr(viz, "_save_figure", lambda fig, path: (figures.setdefault("fig", fig), save(fig, path))[1])
    distance = np.full(40, np.inf)
    distance[[20, 21]] = [1e-3, 5e-4]
    distance[38] = 4.4e-14
    viz.plot_convergence(tmp_path / "c.png", {"update": {"distance": distance}}, keys=("distance",))
    ax = figures["fig"].axes[0]
    drawn = [(x, y) for line in ax.get_lines() if line.get_marker() not in (None, "None", "")
             for x, y in zip(line.get_xdata(), line.get_ydata())]
    assert (39, 4.4e-14) in drawn and not any(x in (21, 22) for x, _ in drawn)   # joined values: a line


# ---------------------------------------------------------------------------------------------- form and force
def test_plot_form_and_force(tmp_path, meshes):
    a, _ = meshes
    f, _, _ = network_data(a)
    form = a.vertices[a.edges][:, :, :2]
    force = np.stack([form[:, 1] - form[:, 0], np.zeros((len(form), 2))], axis=1)[:, :, ::-1] * 3.0
    force[0] = np.nan  # an edge without a dual is left out
    one = image(viz.plot_form_and_force(tmp_path / "ff.png", form, force, f))
    two = image(viz.plot_form_and_force(tmp_path / "fg.png", form * [1.0, 0.5], force, f[::-1]))
    assert differ(one, two)
    with pytest.raises(FormfindInputError, match="force_segments"):
        viz.plot_form_and_force(tmp_path / "x.png", form, force[:-1], f)


def test_force_lines_drawn_as_one_path_per_colour():
    """The form and force panels draw every segment once, in the colour the colormap gives its force, one
    compound path per colour with the lighter groups first, and widths within the group's range (a
    LineCollection, one path per segment, took 8 s at 4e5 edges); tension (diverging colormap) too."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.path import Path as MplPath
    rng = np.random.default_rng(3)
    for forces in (rng.uniform(0.0, 5.0, 2000), rng.uniform(-2.0, 5.0, 2000)):
        segs = rng.normal(size=(forces.size, 2, 2))
        norm, cmap = viz._force_norm_cmap(forces)
        colours = cmap(norm(forces))
        widths = viz._force_widths(forces, thin=0.5, thick=3.5)
        fig, ax = plt.subplots()
        viz._add_force_lines(ax, segs, forces, colours, widths)
        (coll,) = ax.collections
        paths = coll.get_paths()
        assert 1 < len(paths) <= 256
        drawn = []
        for path, colour, width in zip(paths, coll.get_edgecolor(), coll.get_linewidths()):
            assert np.array_equal(path.codes[::2], np.full(len(path.codes) // 2, MplPath.MOVETO))
            ends = path.vertices.reshape(-1, 2, 2)
            rows = [int(np.flatnonzero((segs == e).all(axis=(1, 2)))[0]) for e in ends]
            np.testing.assert_allclose(colours[rows], np.broadcast_to(colour, (len(rows), 4)), atol=0.5 / 255)
            assert widths[rows].min() - 1e-12 <= width <= widths[rows].max() + 1e-12
            drawn.append((float(np.abs(forces[rows]).mean()), rows))
        assert sorted(r for _, rows in drawn for r in rows) == list(range(forces.size))   # each segment once
        means = [m for m, _ in drawn]
        assert means == sorted(means)   # light groups under heavy ones
        plt.close(fig)


def test_result_folder_force_diagram_is_labelled_and_laid_out(tmp_path, monkeypatch):
    """The result folder's force_diagram.png colours by the horizontal force but its colour bar said axial force;
    and a force diagram with five-digit tick labels (kN) had its y label drawn over the form diagram (corpus
    twocirc.sss with --rise 2, 2026-12-21)."""
    from formfind.output import write_result_folder
    from formfind.structures import load_structure
    from formfind.thrust import form_find
    figures = {}
    save = viz._save_figure

    def keep(fig, path):
        figures[Path(path).name] = fig
        return save(fig, path)
    monkeypatch.setattr(viz, "_save_figure", keep)
    write_result_folder(form_find(load_structure("dome-tri", size=120)), tmp_path / "dome")
    assert figures["force_diagram.png"].axes[2].get_ylabel() == "horizontal force (kN), compression +"

    rng = np.random.default_rng(0)
    form = rng.random((60, 2, 2)) * [100.0, 50.0] - [20.0, 0.0]          # m
    force = rng.random((60, 2, 2)) * [20000.0, 12000.0] - [10000.0, 6000.0]   # kN: tick labels like -10000
    viz.plot_form_and_force(tmp_path / "wide.png", form, force, rng.random(60) * 2000.0)
    fig = figures["wide.png"]
    form_ax, force_ax = fig.axes[:2]
    renderer = fig.canvas.get_renderer()
    gap = force_ax.yaxis.label.get_window_extent(renderer).x0 - form_ax.get_tightbbox(renderer).x1
    assert gap > 0, f"the force diagram's y label overlaps the form diagram by {-gap:.1f} px"


# ---------------------------------------------------------------------------------------------- planar iterations
def _red_fraction(img: np.ndarray) -> float:
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return float(np.mean((r > 0.7) & (g < 0.3) & (b < 0.3)))


def test_plot_planar_iterations_marks_flipped_faces(tmp_path):
    plan = grid_mesh(4, rise=0.0)
    x0 = plan.vertices
    moved = x0.copy()
    moved[6, :2] += [1.6, 1.6]  # drags an interior vertex across its neighbours: faces flip
    flipped, _ = viz._flip_masks(plan, moved, x0)
    assert flipped.any() and not viz._flip_masks(plan, x0, x0)[0].any()
    clean = image(viz.plot_planar_iterations(tmp_path / "clean.png", plan, [x0, x0 * 1.01, x0 * 0.99],
                                             ["input", "1", "5"]))
    bad = image(viz.plot_planar_iterations(tmp_path / "bad.png", plan, [x0, moved, x0], ["input", "1", "5"]))
    assert _red_fraction(clean) < 1e-4
    assert _red_fraction(bad) > 1e-3
    with pytest.raises(FormfindInputError, match="one label per iterate"):
        viz.plot_planar_iterations(tmp_path / "x.png", plan, [x0, x0], ["only one"])


# ---------------------------------------------------------------------------------------------- contact sheet
def test_contact_sheet(tmp_path, meshes):
    a, b = meshes
    paths = []
    for name, m in (("a", a), ("b", b)):
        f, s, r = network_data(m)
        paths.append(viz.render_network(tmp_path / f"{name}.png", m, m.vertices, f, s, r,
                                        backend="matplotlib", size=SMALL).path)
    sheet = image(viz.contact_sheet(tmp_path / "sheet.png", paths + [tmp_path / "missing.png"],
                                    ["tall", "flat", "failed"], ncols=2))
    other = image(viz.contact_sheet(tmp_path / "sheet2.png", paths[::-1], ["flat", "tall"], ncols=2))
    assert differ(sheet, other)
    with pytest.raises(FormfindInputError, match="one label per image"):
        viz.contact_sheet(tmp_path / "x.png", paths, ["one"])


# ---------------------------------------------------------------------------------------------- interactive viewer
@pytest.mark.skipif(sys.platform in ("win32", "darwin"), reason="these platforms always have a display")
def test_show_iterations_without_display_raises(monkeypatch, meshes):
    a, _ = meshes
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.delitem(sys.modules, "IPython", raising=False)
    with pytest.raises(viz.NoDisplayError, match="needs a display or a Jupyter notebook"):
        viz.show_iterations(a, [a.vertices, a.vertices * 1.1])
    assert issubclass(viz.NoDisplayError, RuntimeError)


def test_iteration_plotter_moves_points_and_forces(tmp_path, meshes, pyvista_ok):
    a, _ = meshes
    its = [a.vertices, _displaced(a, 0.3), _displaced(a, 0.8)]
    forces = [network_data(a)[0] * (1 + k) for k in range(3)]
    p, set_iterate, count = viz._iteration_plotter(a, its, forces, off_screen=True, size=SMALL)
    try:
        assert count == 3
        first = p.screenshot(return_img=True).astype(float)
        assert set_iterate(2.4) == 2
        np.testing.assert_allclose(p.meshes[0].points, its[2])
        np.testing.assert_allclose(p.meshes[0].cell_data["force"], forces[2])
        p.render()
        last = p.screenshot(return_img=True).astype(float)
    finally:
        p.close()
    assert np.abs(first - last).mean() > 0.1


def test_show_iterations_slider_drives_the_iterates(monkeypatch, meshes, pyvista_ok):
    """The display path, run off-screen: moving the slider to the last iterate moves the surface there."""
    import pyvista as pv

    a, _ = meshes
    its = [a.vertices, _displaced(a, 0.3), _displaced(a, 0.8)]
    build = viz._iteration_plotter
    monkeypatch.setattr(viz, "_iteration_plotter", lambda *args, **kw: build(*args, **{**kw, "off_screen": True,
                                                                                       "size": SMALL}))
    monkeypatch.setattr(viz, "_has_display", lambda: True)
    seen = {}

    def fake_show(plotter, *args, **kwargs):
        sliders = plotter.widgets.slider_widgets if hasattr(plotter, "widgets") else plotter.slider_widgets
        seen["sliders"] = len(sliders)
        sliders[0].GetRepresentation().SetValue(2.0)
        sliders[0].InvokeEvent("InteractionEvent")
        seen["points"] = np.array(plotter.meshes[0].points)
        seen["displacement"] = np.array(plotter.meshes[0].point_data["displacement"])
        plotter.close()

    monkeypatch.setattr(pv.Plotter, "show", fake_show)
    viz.show_iterations(a, its)
    assert seen["sliders"] == 1
    np.testing.assert_allclose(seen["points"], its[2])
    np.testing.assert_allclose(seen["displacement"], np.linalg.norm(its[2] - its[0], axis=1))


# ---------------------------------------------------------------------------------------------- import cost
def test_import_is_light():
    code = ("import sys, formfind, formfind.viz; "
            "heavy = [m for m in ('matplotlib', 'pyvista', 'vtkmodules') if m in sys.modules]; "
            "print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_a_picture_path_with_another_suffix_is_refused(tmp_path):
    """``render_network("net.svg", ...)`` (or .jpg, or plot_convergence to .pdf) wrote PNG data under that name;
    every picture is a PNG, so another suffix is an OptionError before anything is drawn (no file left)."""
    m = grid_mesh()
    x = m.vertices
    forces = np.ones(m.n_edges)
    for name in ("net.svg", "net.jpg"):
        with pytest.raises(OptionError, match=rf"{name}: the pictures are PNG images; give a \.png path"):
            viz.render_network(tmp_path / name, m, x, forces, [0], backend="matplotlib")
    with pytest.raises(OptionError, match=r"conv\.pdf: the pictures are PNG images"):
        viz.plot_convergence(tmp_path / "conv.pdf", {"update": {"change": [1.0, 0.1], "residual": [1.0, 0.1]}})
    assert not list(tmp_path.iterdir())
    r = viz.render_network(tmp_path / "NET.PNG", m, x, forces, [0], backend="matplotlib")
    assert r.path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
