"""Pictures of thrust networks, form and force diagrams, iterations and convergence.

Every function takes plain arrays (the formfind conventions) and writes one PNG atomically (a temporary file in
the target folder, then :func:`os.replace`), so a picture on disk is always whole or absent:

* points ``(n, 3)`` float64 in metres, z up; edges are ``mesh.edges`` ``(m, 2)`` (canonical ``i < j``, sorted),
  and every per-edge array (``forces``) follows that order;
* forces are axial, in kN, compression positive (CONTRACT.md); reactions ``(s, 3)`` in kN are the forces the
  supports exert on the network.

Two rendering backends:

``"pyvista"``
    off-screen VTK rendering (``Plotter(off_screen=True)``). The vtk >= 9.4 wheels open an EGL window when no X
    display exists (falling back to OSMesa); on Debian/Ubuntu that needs the system packages ``libegl1``,
    ``libegl-mesa0`` and ``libgl1-mesa-dri`` (or ``libosmesa6`` instead of the EGL pair). Without them vtk does
    not raise but *crashes the process* (segmentation fault), so availability is probed once per process in a
    child process (:func:`pyvista_status`) before anything is rendered here. Without a display, the first pyvista
    render sets ``VTK_DEFAULT_OPENGL_WINDOW`` (if unset) to the window class the probe used, which skips VTK's
    failing attempt at an X window and its warning.
``"matplotlib"``
    mplot3d with the Agg canvas (no pyplot, no global backend switch): always works headless.

``backend="auto"`` uses pyvista when the probe succeeds and otherwise falls back to matplotlib; the backend used is
returned in :class:`Rendered` and the reason for a fallback is logged on the ``formfind.viz`` logger and kept in
:func:`pyvista_status`.

Heavy imports (matplotlib, pyvista, vtk) happen inside the functions, so ``import formfind`` stays fast.
"""
from __future__ import annotations

import contextlib
import functools
import logging
import os
import subprocess
import sys
import uuid
from pathlib import Path
from typing import Mapping, NamedTuple, Sequence

import numpy as np

from .errors import FormfindInputError, OptionError
from .options import did_you_mean

__all__ = [
    "Rendered",
    "OffscreenStatus",
    "RenderBackendError",
    "NoDisplayError",
    "VIEWS",
    "pyvista_status",
    "render_network",
    "render_displacement",
    "plot_convergence",
    "plot_form_and_force",
    "plot_planar_iterations",
    "contact_sheet",
    "show_iterations",
]

log = logging.getLogger("formfind.viz")

#: Camera directions ``(elevation, azimuth)`` in degrees, matplotlib's convention (azimuth from +x towards +y).
VIEWS: dict[str, tuple[float, float]] = {"iso": (30.0, -60.0), "top": (90.0, -90.0), "front": (0.0, -90.0)}
_BACKENDS = ("auto", "pyvista", "matplotlib")
_DEBIAN_PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri"
_FORCE_LABEL = "axial force (kN), compression +"
_DPI = 120


class Rendered(NamedTuple):
    """What a renderer wrote: the PNG ``path`` and the ``backend`` that drew it (``"pyvista"``/``"matplotlib"``)."""

    path: Path
    backend: str


class OffscreenStatus(NamedTuple):
    """Result of the off-screen rendering probe.

    Attributes
    ----------
    available : bool
        Whether pyvista rendered a test scene off-screen in a child process.
    window_class : str or None
        The VTK render-window class that worked (``vtkEGLRenderWindow``, ``vtkOSOpenGLRenderWindow``,
        ``vtkXOpenGLRenderWindow``, ...).
    message : str
        Why it is unavailable and what to install, or a short description of what worked.
    """

    available: bool
    window_class: str | None
    message: str


class RenderBackendError(RuntimeError):
    """The requested rendering backend cannot run here (the message says what to install)."""


class NoDisplayError(OptionError, RuntimeError):
    """An interactive viewer was asked for but there is no display and no notebook (an option this machine cannot
    honour: ``formfind render --show`` exits 2 with one line, not a traceback)."""


# ---------------------------------------------------------------------------------------------- small helpers
@contextlib.contextmanager
def _atomic_target(path):
    """Yield a temporary ``.png`` path next to ``path``; on success move it onto ``path`` with :func:`os.replace`.
    Every picture is a PNG: a ``path`` with another suffix (``.svg``, ``.jpg``: a PNG under that name) is an
    :class:`~formfind.errors.OptionError` before anything is written (every picture is saved through here)."""
    path = Path(path)
    if path.suffix.lower() not in ("", ".png"):
        raise OptionError(f"{path.name}: the pictures are PNG images; give a .png path (a {path.suffix} name would "
                          f"hold PNG data; the force diagram's vector drawing is force_diagram.svg of a result "
                          f"folder, formfind.dual)")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{uuid.uuid4().hex}.tmp.png")
    try:
        yield tmp
        if not tmp.is_file() or tmp.stat().st_size == 0:
            raise RuntimeError(f"the renderer wrote no image for {path}")
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def _save_figure(fig, path) -> Path:
    with _atomic_target(path) as tmp:
        fig.savefig(tmp, format="png", dpi=_DPI, facecolor="white")
    return Path(path)


def _new_figure(width: float, height: float, layout: str | None = None):
    """A matplotlib Figure on the Agg canvas, without pyplot (no global state, no display needed); ``layout``
    as matplotlib's (``"constrained"``: axes, labels and colour bars kept apart)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=_DPI, facecolor="white", layout=layout)
    FigureCanvasAgg(fig)
    return fig


def _inches(size) -> tuple[float, float]:
    w, h = _check_size(size)
    return w / _DPI, h / _DPI


#: Largest picture side (pixels): VTK aborts the whole process (std::bad_alloc, no Python exception) when its
#: off-screen window cannot be allocated, which would take a notebook's kernel with it.
MAX_PICTURE_SIDE = 8192


def _check_size(size) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in size)
    except (TypeError, ValueError):
        raise OptionError(f"size must be (width, height) in pixels, got {size!r}") from None
    if w < 64 or h < 64:
        raise OptionError(f"size must be at least (64, 64) pixels, got {size!r}")
    if w > MAX_PICTURE_SIDE or h > MAX_PICTURE_SIDE:
        raise OptionError(f"size must be at most ({MAX_PICTURE_SIDE}, {MAX_PICTURE_SIDE}) pixels, got {size!r}")
    return w, h


def _points(name: str, a, n: int | None = None) -> np.ndarray:
    x = np.asarray(a, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3 or (n is not None and x.shape[0] != n):
        want = f"({n}, 3)" if n is not None else "(n, 3)"
        raise FormfindInputError(f"{name} must be a {want} array of x, y, z per vertex, got shape {x.shape}")
    return x


def _check_view(view: str) -> tuple[float, float]:
    if view not in VIEWS:
        raise OptionError(f"unknown view {view!r}{did_you_mean(view, VIEWS)}; use one of {', '.join(VIEWS)}")
    return VIEWS[view]


def _check_backend(backend: str) -> None:
    if backend not in _BACKENDS:
        raise OptionError(f"unknown backend {backend!r}{did_you_mean(backend, _BACKENDS)}; "
                          f"use one of {', '.join(_BACKENDS)}")


def _force_cmap():
    """Sequential colormap for compression (light orange = small, dark purple = large), readable on white."""
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap

    return ListedColormap(colormaps["plasma_r"](np.linspace(0.12, 1.0, 256)), name="formfind_force")


def _force_norm_cmap(forces: np.ndarray):
    """Norm and colormap for axial forces: sequential from 0 if all compression, diverging (tension red) else."""
    from matplotlib import colormaps
    from matplotlib.colors import Normalize, TwoSlopeNorm

    finite = forces[np.isfinite(forces)]
    lo = float(finite.min()) if finite.size else 0.0
    hi = float(finite.max()) if finite.size else 1.0
    if lo >= 0.0:
        return Normalize(0.0, hi if hi > 0 else 1.0), _force_cmap()
    top = max(hi, 1e-12 * abs(lo))
    return TwoSlopeNorm(vcenter=0.0, vmin=lo, vmax=top), colormaps["RdBu"]


def _force_widths(forces: np.ndarray, thin: float = 0.6, thick: float = 4.0) -> np.ndarray:
    a = np.abs(np.where(np.isfinite(forces), forces, 0.0))
    top = a.max() if a.size else 0.0
    return thin + (thick - thin) * (a / top if top > 0 else a)


def _flat_faces(mesh) -> np.ndarray:
    """VTK's flat face array ``[deg, i0, i1, ..., deg, ...]`` from offsets + indices (faces of any degree)."""
    deg = np.diff(mesh.face_offsets)
    out = np.empty(deg.size + mesh.face_indices.size, dtype=np.int64)
    starts = mesh.face_offsets[:-1] + np.arange(deg.size)
    out[starts] = deg
    mask = np.ones(out.size, dtype=bool)
    mask[starts] = False
    out[mask] = mesh.face_indices
    return out


def _flat_lines(edges: np.ndarray) -> np.ndarray:
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    return np.column_stack([np.full(len(edges), 2, dtype=np.int64), edges]).ravel()


def _set_axes_equal_3d(ax, pts: np.ndarray, view: str) -> None:
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    span = float(half.max()) or 1.0
    half = np.maximum(half, 0.02 * span)
    ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
    ax.set_ylim(centre[1] - half[1], centre[1] + half[1])
    ax.set_zlim(centre[2] - half[2], centre[2] + half[2])
    ax.set_box_aspect(tuple(2 * half), zoom=1.0 if view == "iso" else 1.15)
    ax.set_proj_type("ortho")
    elev, azim = VIEWS[view]
    ax.view_init(elev=elev, azim=azim)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    if view == "top":
        ax.set_zticks([])
        ax.set_zlabel("")
    elif view == "front":
        ax.set_yticks([])
        ax.set_ylabel("")


def _face_polygons(mesh, x: np.ndarray) -> list[np.ndarray]:
    return [x[f] for f in mesh.faces]


# ---------------------------------------------------------------------------------------------- pyvista probe
_PROBE = r"""
import pyvista as pv
p = pv.Plotter(off_screen=True, window_size=(64, 64))
p.add_mesh(pv.Cube(), color="red")
img = p.screenshot(return_img=True)
name = p.render_window.GetClassName()
p.close()
ok = img is not None and img.shape[0] == 64 and float(img.std()) > 1.0
print("FORMFIND_PROBE", name, "ok" if ok else "blank")
"""


def _has_display() -> bool:
    if sys.platform in ("win32", "darwin"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


PROBE_TIMEOUT_S = 90.0
_started_probe: subprocess.Popen | None = None    # the probe start_pyvista_probe() started, not yet asked ...
_started_by: int | None = None                      # ... by this process id (a forked child leaves it alone)


def _take_started_probe() -> subprocess.Popen | None:
    """The probe this process started and nobody has asked yet (then no longer pending), or None."""
    global _started_probe
    proc, _started_probe = _started_probe, None
    return proc if proc is not None and _started_by == os.getpid() else None


def _pyvista_missing() -> str | None:
    """Why pyvista cannot be used at all (not installed, broken), or None."""
    try:
        import importlib.util

        if importlib.util.find_spec("pyvista") is None or importlib.util.find_spec("vtkmodules") is None:
            return "pyvista/vtk are not installed (pip install pyvista)"
    except (ImportError, ValueError) as exc:  # pragma: no cover - broken installs
        return f"pyvista cannot be imported: {exc}"
    return None


def _probe_process() -> subprocess.Popen:
    """The probe's child process, started (raises OSError where it cannot be)."""
    env = dict(os.environ)
    if not _has_display():
        env.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    return subprocess.Popen([sys.executable, "-c", _PROBE], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)


def _stop_started_probe() -> None:
    """atexit: a probe started for pictures a run never drew (refused input, an error, Ctrl-C) is ended."""
    proc = _take_started_probe()
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.communicate()


def start_pyvista_probe() -> None:
    """Start :func:`pyvista_status`'s probe in the background, so that it runs while the caller does other work.

    The probe costs about 2 s (a child process imports pyvista and renders a test scene), longer than a whole
    solve of a 1e3-vertex vault. :func:`formfind.output.write_result_folder` starts it before it writes the
    data files and draws the matplotlib pictures, and :func:`pyvista_status` then waits for its verdict instead
    of starting another (``formfind demo``: 7.6 -> 5.5 s). A no-op where the verdict is known already, the probe
    runs, or pyvista is not installed. A probe nobody asked for is ended when the process exits.
    """
    global _started_probe, _started_by
    cached = getattr(pyvista_status, "cache_info", None)     # None: replaced (a test's stand-in), nothing to probe
    pending = _started_probe is not None and _started_by == os.getpid()
    if pending or cached is None or cached().currsize or _pyvista_missing() is not None:
        return
    import atexit
    try:
        _started_probe, _started_by = _probe_process(), os.getpid()
    except OSError:
        _started_probe = None
        return          # pyvista_status tries again, and says why it could not
    atexit.register(_stop_started_probe)


@functools.lru_cache(maxsize=1)
def pyvista_status() -> OffscreenStatus:
    """Probe (once per process, in a child process) whether pyvista can render off-screen here.

    The probe renders a tiny scene with ``Plotter(off_screen=True)`` in ``sys.executable``. A child process is
    needed because vtk crashes (segfault) rather than raising when no OpenGL context (X, EGL or OSMesa) can be
    created. Without a display the child asks VTK for an EGL window, which VTK falls back from to OSMesa. The
    probe :func:`start_pyvista_probe` started, if any, gives the verdict (waited for here).

    Returns
    -------
    OffscreenStatus
        ``available``, the ``window_class`` that worked, and a ``message`` (with the Debian packages to install
        when rendering is impossible).
    """
    missing = _pyvista_missing()
    if missing is not None:
        return OffscreenStatus(False, None, missing)
    proc = _take_started_probe()
    try:
        if proc is None:
            proc = _probe_process()
        stdout, stderr = proc.communicate(timeout=PROBE_TIMEOUT_S)
    except subprocess.TimeoutExpired as exc:
        proc.kill()
        proc.communicate()
        return OffscreenStatus(False, None, f"the off-screen rendering probe did not finish ({exc})")
    except OSError as exc:
        return OffscreenStatus(False, None, f"the off-screen rendering probe did not finish ({exc})")
    fix = f"install the system packages {_DEBIAN_PACKAGES} (EGL) or libosmesa6 (OSMesa)"
    for line in stdout.splitlines():
        if line.startswith("FORMFIND_PROBE"):
            _, name, verdict = line.split()
            if verdict == "ok":
                return OffscreenStatus(True, name, f"pyvista renders off-screen through {name}")
            return OffscreenStatus(False, name, f"pyvista rendered a blank image through {name}; {fix}")
    if proc.returncode < 0:
        why = f"vtk crashed with signal {-proc.returncode} while opening an off-screen OpenGL window"
    else:
        tail = (stderr.strip().splitlines() or ["no output"])[-1][:300]
        why = f"off-screen rendering failed (exit code {proc.returncode}: {tail})"
    return OffscreenStatus(False, None, f"{why}; {fix}")


def _use_pyvista(backend: str) -> bool:
    """Decide whether to render with pyvista; raise for an explicit but impossible request."""
    _check_backend(backend)
    if backend == "matplotlib":
        return False
    status = pyvista_status()
    if status.available:
        if not _has_display() and status.window_class and "VTK_DEFAULT_OPENGL_WINDOW" not in os.environ:
            # Skip VTK's attempt at an X window (a warning on stderr) and go straight to what the probe used.
            os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = status.window_class
        return True
    if backend == "pyvista":
        raise RenderBackendError(f"backend 'pyvista' is not usable here: {status.message}; "
                                 f"or pass backend='matplotlib'")
    log.info("formfind.viz: using matplotlib instead of pyvista: %s", status.message)
    return False


def _pyvista_camera(plotter, view: str, zoom: float = 1.0) -> None:
    elev, azim = np.radians(VIEWS[view])
    direction = np.array([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)])
    plotter.enable_parallel_projection()
    plotter.reset_camera()
    cam = plotter.camera
    focal = np.array(cam.focal_point)
    dist = np.linalg.norm(np.array(cam.position) - focal) or 1.0
    cam.position = tuple(focal + dist * direction)
    cam.up = (0.0, 1.0, 0.0) if view == "top" else (0.0, 0.0, 1.0)
    plotter.reset_camera()
    plotter.camera.zoom(zoom)


def _pyvista_plotter(size=(1200, 900)):
    import pyvista as pv

    p = pv.Plotter(off_screen=True, window_size=_check_size(size))
    p.set_background("white")
    return p


def _pyvista_screenshot(plotter, path) -> Path:
    try:
        with _atomic_target(path) as tmp:
            plotter.screenshot(str(tmp))
    finally:
        plotter.close()
    return Path(path)


# ---------------------------------------------------------------------------------------------- render_network
def render_network(path, mesh, vertices, forces, supports, reactions=None, input_vertices=None, view: str = "iso",
                   title: str | None = None, backend: str = "auto",
                   size: tuple[int, int] = (1200, 900)) -> Rendered:
    """Draw a thrust network coloured (and line-width scaled) by axial force and write it as a PNG.

    Parameters
    ----------
    path : str or Path
        PNG file to write (atomically; parent folders are created).
    mesh : PolygonMesh
        Combinatorics; the network's edges are ``mesh.edges`` ``(m, 2)``.
    vertices : (n, 3) float64
        Network positions (m).
    forces : (m,) float64
        Axial force per canonical edge (kN, compression positive). Non-finite entries (e.g. inactive edges)
        are drawn as thin grey lines.
    supports : (s,) int
        Support vertex indices (0-based), drawn as black markers.
    reactions : (s, 3) float64, optional
        Reaction force of each support on the network (kN), drawn as arrows ending at the support and scaled
        so the largest is 15 % of the bounding-box diagonal.
    input_vertices : (n, 3) float64, optional
        The input mesh, drawn as a faint ghost.
    view : {"iso", "top", "front"}
        Camera direction (see :data:`VIEWS`); parallel projection.
    title : str, optional
        Title drawn above the picture.
    backend : {"auto", "pyvista", "matplotlib"}
        ``"auto"`` uses pyvista when off-screen rendering works (:func:`pyvista_status`), else matplotlib.
    size : (int, int)
        Picture width and height in pixels.

    Returns
    -------
    Rendered
        ``(path, backend)``: the PNG written and the backend that drew it.

    Raises
    ------
    OptionError
        Unknown ``view`` or ``backend``.
    FormfindInputError
        Arrays whose shapes do not match the mesh.
    RenderBackendError
        ``backend="pyvista"`` where pyvista cannot render off-screen.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from formfind import PolygonMesh
    >>> m = PolygonMesh.from_faces([[0, 0, 0], [1, 0, 0], [1, 1, 1], [0, 1, 0]], [[0, 1, 2, 3]])
    >>> out = render_network(os.path.join(tempfile.mkdtemp(), "n.png"), m, m.vertices, np.ones(4), [0, 1, 3],
    ...                      backend="matplotlib")
    >>> out.backend
    'matplotlib'
    """
    _check_view(view)
    _check_backend(backend)
    _check_size(size)
    n = mesh.n_vertices
    x = _points("vertices", vertices, n)
    f = np.asarray(forces, dtype=np.float64).ravel()
    if f.shape != (mesh.n_edges,):
        raise FormfindInputError(f"forces must have one value per canonical edge ({mesh.n_edges}), got {f.shape}")
    s = np.asarray(supports, dtype=np.int64).ravel()
    if s.size and (s.min() < 0 or s.max() >= n):
        raise FormfindInputError(f"support index {int(s[(s < 0) | (s >= n)][0])} is out of range 0..{n - 1}")
    r = None
    if reactions is not None:
        r = np.asarray(reactions, dtype=np.float64)
        if r.shape != (s.size, 3):
            raise FormfindInputError(f"reactions must be ({s.size}, 3), one row per support, got {r.shape}")
    x0 = None if input_vertices is None else _points("input_vertices", input_vertices, n)
    if _use_pyvista(backend):
        try:
            return Rendered(_network_pyvista(path, mesh, x, f, s, r, x0, view, title, size), "pyvista")
        except (ImportError, RuntimeError) as exc:
            if backend == "pyvista":
                raise
            log.info("formfind.viz: pyvista failed (%s); drawing with matplotlib", exc)
    return Rendered(_network_matplotlib(path, mesh, x, f, s, r, x0, view, title, size), "matplotlib")


def _reaction_arrows(x, s, r):
    """Tails and vectors of reaction arrows whose heads touch the supports, the largest 15 % of the diagonal."""
    mag = np.linalg.norm(r, axis=1)
    top = mag.max() if mag.size else 0.0
    diag = float(np.linalg.norm(x.max(axis=0) - x.min(axis=0))) or 1.0
    vec = r * (0.15 * diag / top) if top > 0 else np.zeros_like(r)
    return x[s] - vec, vec


def _network_matplotlib(path, mesh, x, f, s, r, x0, view, title, size) -> Path:
    from matplotlib.cm import ScalarMappable
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    fig = _new_figure(*_inches(size))
    ax = fig.add_subplot(projection="3d")
    pts = [x]
    if x0 is not None:
        pts.append(x0)
        if mesh.n_faces:
            ax.add_collection3d(Poly3DCollection(_face_polygons(mesh, x0), facecolors=(0.6, 0.6, 0.6, 0.07),
                                                 edgecolors=(0.5, 0.5, 0.5, 0.25), linewidths=0.4))
        else:
            ax.add_collection3d(Line3DCollection(x0[mesh.edges], colors=(0.5, 0.5, 0.5, 0.3), linewidths=0.5))
    e = mesh.edges
    ok = np.isfinite(f)
    norm, cmap = _force_norm_cmap(f)
    if (~ok).any():
        ax.add_collection3d(Line3DCollection(x[e[~ok]], colors="0.7", linewidths=0.5, linestyles="dashed"))
    ax.add_collection3d(Line3DCollection(x[e[ok]], colors=cmap(norm(f[ok])), linewidths=_force_widths(f[ok]),
                                         capstyle="round"))
    if s.size:
        ax.scatter(*x[s].T, marker="^", s=36, c="black", depthshade=False, label="supports", zorder=5)
    if r is not None and s.size:
        tails, vec = _reaction_arrows(x, s, r)
        pts.append(tails)
        ax.quiver(*tails.T, *vec.T, color="tab:green", linewidth=1.4, arrow_length_ratio=0.25,
                  label="reactions")
    _set_axes_equal_3d(ax, np.vstack(pts), view)
    sm = ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=ax, shrink=0.65, pad=0.13, label=_FORCE_LABEL)
    if s.size:
        ax.legend(loc="upper left", fontsize=8, frameon=False)
    if title:
        ax.set_title(title)
    return _save_figure(fig, path)


def _network_pyvista(path, mesh, x, f, s, r, x0, view, title, size) -> Path:
    import pyvista as pv

    p = _pyvista_plotter(size)
    try:
        if x0 is not None:
            if mesh.n_faces:
                ghost = pv.PolyData(x0, faces=_flat_faces(mesh))
                p.add_mesh(ghost, color="lightgrey", opacity=0.12, show_edges=False)
            ghost_lines = pv.PolyData(x0, lines=_flat_lines(mesh.edges))
            p.add_mesh(ghost_lines, color="grey", opacity=0.3, line_width=1)
        e = mesh.edges
        ok = np.isfinite(f)
        norm, cmap = _force_norm_cmap(f)
        if (~ok).any():
            p.add_mesh(pv.PolyData(x, lines=_flat_lines(e[~ok])), color="#b3b3b3", line_width=1)
        # VTK has one line width per actor: draw the edges in bins of force magnitude, one shared colour scale.
        widths = _force_widths(f[ok], thin=1.0, thick=7.0)
        bins = np.digitize(widths, np.linspace(widths.min(), widths.max() + 1e-9, 7)[1:-1]) if widths.size else []
        first = True
        for b in np.unique(bins):
            sel = np.flatnonzero(ok)[bins == b]
            net = pv.PolyData(x, lines=_flat_lines(e[sel]))
            net.cell_data["force"] = f[sel]
            p.add_mesh(net, scalars="force", cmap=cmap, clim=(norm.vmin, norm.vmax),
                       line_width=float(widths[bins == b].mean()), render_lines_as_tubes=True,
                       show_scalar_bar=first,
                       scalar_bar_args=dict(title="axial force (kN)", color="black", vertical=True,
                                            position_x=0.87, position_y=0.2, height=0.6, width=0.05,
                                            fmt="%.3g", title_font_size=14, label_font_size=12))
            first = False
        if s.size:
            p.add_points(x[s], color="black", point_size=14, render_points_as_spheres=True)
        if r is not None and s.size:
            tails, vec = _reaction_arrows(x, s, r)
            if np.any(vec):
                p.add_arrows(tails, vec, mag=1.0, color="green")
        legend = "compression +" + ("; black: supports" if s.size else "") + \
            ("; green arrows: reactions" if r is not None and s.size else "")
        p.add_text(legend, position="lower_left", font_size=9, color="black")
        _pyvista_camera(p, view, zoom=0.95)
        if title:
            p.add_title(title, font_size=12, color="black")
    except BaseException:
        p.close()
        raise
    return _pyvista_screenshot(p, path)


# ---------------------------------------------------------------------------------------------- displacement
def render_displacement(path, mesh, vertices, input_vertices, view: str = "iso", title: str | None = None,
                        backend: str = "auto", size: tuple[int, int] = (1200, 900)) -> Rendered:
    """Draw the surface coloured by vertex displacement from the input (as in Figure 3 of the paper).

    Parameters
    ----------
    path : str or Path
        PNG file to write (atomically).
    mesh : PolygonMesh
        Faces of any degree (never triangulated here).
    vertices, input_vertices : (n, 3) float64
        Result and input positions (m); the colour is ``|vertices - input_vertices|`` per vertex (m) and the
        default title gives its maximum relative to the input's bounding-box diagonal.
    view : {"iso", "top", "front"}
    title : str, optional
    backend : {"auto", "pyvista", "matplotlib"}
        pyvista interpolates the vertex colours over each face; matplotlib colours each face by the mean of its
        vertices.
    size : (int, int)
        Picture width and height in pixels.

    Returns
    -------
    Rendered
        ``(path, backend)``.
    """
    _check_view(view)
    _check_backend(backend)
    _check_size(size)
    n = mesh.n_vertices
    x = _points("vertices", vertices, n)
    x0 = _points("input_vertices", input_vertices, n)
    d = np.linalg.norm(x - x0, axis=1)
    diag = float(np.linalg.norm(x0.max(axis=0) - x0.min(axis=0))) or 1.0
    if title is None:
        title = f"max displacement {d.max():.3g} m ({100 * d.max() / diag:.3g} % of the bounding-box diagonal)"
    if _use_pyvista(backend):
        try:
            return Rendered(_displacement_pyvista(path, mesh, x, x0, d, view, title, size), "pyvista")
        except (ImportError, RuntimeError) as exc:
            if backend == "pyvista":
                raise
            log.info("formfind.viz: pyvista failed (%s); drawing with matplotlib", exc)
    return Rendered(_displacement_matplotlib(path, mesh, x, x0, d, view, title, size), "matplotlib")


def _displacement_matplotlib(path, mesh, x, x0, d, view, title, size) -> Path:
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    fig = _new_figure(*_inches(size))
    ax = fig.add_subplot(projection="3d")
    norm = Normalize(0.0, float(d.max()) if d.max() > 0 else 1.0)
    cmap = colormaps["viridis"]
    if mesh.n_faces:
        face_d = np.bincount(mesh.halfedge_face, weights=d[mesh.face_indices], minlength=mesh.n_faces)
        face_d /= mesh.face_degrees
        ax.add_collection3d(Poly3DCollection(_face_polygons(mesh, x), facecolors=cmap(norm(face_d)),
                                             edgecolors=(0.15, 0.15, 0.15, 0.6), linewidths=0.3))
    if len(mesh.lines):
        seg_d = d[mesh.lines].mean(axis=1)
        ax.add_collection3d(Line3DCollection(x[mesh.lines], colors=cmap(norm(seg_d)), linewidths=2.0))
    ax.add_collection3d(Line3DCollection(x0[mesh.edges], colors=(0.4, 0.4, 0.4, 0.25), linewidths=0.4))
    _set_axes_equal_3d(ax, np.vstack([x, x0]), view)
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.65, pad=0.13, label="displacement (m)")
    ax.set_title(title, fontsize=10)
    return _save_figure(fig, path)


def _displacement_pyvista(path, mesh, x, x0, d, view, title, size) -> Path:
    import pyvista as pv

    p = _pyvista_plotter(size)
    try:
        surf = pv.PolyData(x, faces=_flat_faces(mesh) if mesh.n_faces else None,
                           lines=_flat_lines(mesh.lines) if len(mesh.lines) else None)
        surf.point_data["displacement"] = d
        p.add_mesh(surf, scalars="displacement", cmap="viridis", clim=(0.0, float(d.max()) or 1.0),
                   show_edges=True, edge_color="#333333", line_width=1 if mesh.n_faces else 5,
                   scalar_bar_args=dict(title="displacement (m)", color="black", vertical=True,
                                        position_x=0.87, position_y=0.2, height=0.6, width=0.05, fmt="%.3g",
                                        title_font_size=14, label_font_size=12))
        p.add_mesh(pv.PolyData(x0, lines=_flat_lines(mesh.edges)), color="grey", opacity=0.3, line_width=1)
        _pyvista_camera(p, view, zoom=0.95)
        p.add_title(title, font_size=10, color="black")
    except BaseException:
        p.close()
        raise
    return _pyvista_screenshot(p, path)


# ---------------------------------------------------------------------------------------------- convergence
_KEY_LABELS = {
    "residual": "residual (max. relative)",
    "change": "change (rel. to bbox diagonal)",
    "deviation": "deviation (rel. to bbox diagonal)",
    "min_weight": "min. force density",
    "time": "time (s)",
}


def _history_get(history, key):
    if isinstance(history, Mapping):
        value = history.get(key)
    else:
        value = getattr(history, key, None)
    return None if value is None else np.asarray(value, dtype=np.float64).ravel()


def plot_convergence(path, histories: Mapping[str, Mapping[str, Sequence[float]]],
                     keys: Sequence[str] = ("residual", "change", "deviation"), title: str | None = None) -> Path:
    """Log-scale convergence plots, one panel per quantity, one line per run or method.

    Parameters
    ----------
    path : str or Path
        PNG file to write (atomically).
    histories : mapping of str to mapping of str to (k,) array
        ``{run label: {quantity: values per iteration}}``; a run's history may also be an object with those
        attributes (a result's history). An optional ``"iteration"`` entry gives the x values (default
        ``1..k``). Non-positive and non-finite values are left out of the log plot.
    keys : sequence of str
        Quantities to plot, one panel each (``"residual"``, ``"change"``, ``"deviation"``, ...).
    title : str, optional
        Figure title.

    Returns
    -------
    Path
        The PNG written.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> h = {"update": {"residual": 10.0 ** -np.arange(8)}, "ipopt": {"residual": 10.0 ** -np.arange(0, 8, 2)}}
    >>> plot_convergence(os.path.join(tempfile.mkdtemp(), "c.png"), h, keys=("residual",)).suffix
    '.png'
    """
    keys = list(keys)
    if not keys:
        raise OptionError("plot_convergence needs at least one key, e.g. keys=('residual',)")
    if not histories:
        raise FormfindInputError("plot_convergence got no histories; pass {run label: {key: values}}")
    fig = _new_figure(4.2 * len(keys) + 0.6, 3.8)
    axes = fig.subplots(1, len(keys), squeeze=False)[0]
    for ax, key in zip(axes, keys):
        drawn = 0
        for label, hist in histories.items():
            y = _history_get(hist, key)
            if y is None or y.size == 0:
                continue
            it = _history_get(hist, "iteration")
            xs = it if it is not None and it.size == y.size else np.arange(1, y.size + 1)
            y = np.where(np.isfinite(y) & (y > 0), y, np.nan)
            if np.all(np.isnan(y)):
                continue
            line, = ax.plot(xs, y, marker="o" if y.size <= 30 else None, markersize=3, linewidth=1.4,
                            label=str(label))
            finite = ~np.isnan(y)
            lone = finite & ~np.r_[False, finite[:-1]] & ~np.r_[finite[1:], False]
            if y.size > 30 and lone.any():   # a value between gaps draws no line: the final distance estimate
                ax.plot(np.asarray(xs)[lone], y[lone], linestyle="none", marker="o", markersize=4,
                        color=line.get_color())
            drawn += 1
        ax.set_xlabel("iteration")
        ax.set_ylabel(_KEY_LABELS.get(key, key))
        ax.set_title(key)
        ax.grid(True, which="both", alpha=0.3)
        if drawn:
            from matplotlib.ticker import LogLocator, NullFormatter

            ax.set_yscale("log")
            ymin, ymax = ax.get_ylim()
            # at least one full decade, so the ticks stay plain powers of ten
            ax.set_ylim(10.0 ** np.floor(np.log10(ymin)), 10.0 ** np.ceil(np.log10(ymax)))
            ax.yaxis.set_major_locator(LogLocator(base=10.0, numticks=8))
            ax.yaxis.set_minor_formatter(NullFormatter())
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, f"no positive '{key}' values", transform=ax.transAxes, ha="center", va="center",
                    color="0.4")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return _save_figure(fig, path)


# ---------------------------------------------------------------------------------------------- form and force
def _add_force_lines(ax, segments: np.ndarray, forces: np.ndarray, colours: np.ndarray, widths: np.ndarray):
    """Draw ``segments`` (k, 2, 2) with their RGBA ``colours`` (k, 4) and ``widths`` (k,) as one compound path
    per colour (a colormap has 256: at most 256 paths), the groups of smaller mean ``forces`` (k,) first, so
    heavy edges lie on top; each group is drawn with its mean width (the widths within a colour differ by about
    1/256 of their range, 1/128 on the tension side of a diverging colormap). A LineCollection makes a matplotlib
    Path per segment: 8 s for the two panels of a 1e5-vertex vault (4e5 edges)."""
    from matplotlib.collections import PathCollection
    from matplotlib.path import Path as MplPath

    packed = np.rint(np.clip(colours, 0.0, 1.0) * 255).astype(np.uint32) @ np.array([1 << 24, 1 << 16, 1 << 8, 1],
                                                                                     dtype=np.uint32)
    _, first, group = np.unique(packed, return_index=True, return_inverse=True)
    group = group.reshape(-1)
    count = np.bincount(group)
    mean_force = np.bincount(group, weights=np.abs(forces)) / count
    mean_width = np.bincount(group, weights=widths) / count
    by_group = np.argsort(group, kind="stable")
    starts = np.concatenate([[0], np.cumsum(count)])
    paths = []
    order = np.argsort(mean_force, kind="stable")
    for g in order.tolist():
        members = segments[by_group[starts[g]:starts[g + 1]]]
        codes = np.tile(np.array([MplPath.MOVETO, MplPath.LINETO], dtype=MplPath.code_type), len(members))
        paths.append(MplPath(members.reshape(-1, 2), codes))
    ax.add_collection(PathCollection(paths, facecolors="none", edgecolors=colours[first[order]],
                                     linewidths=mean_width[order], capstyle="round"))


def plot_form_and_force(path, form_segments, force_segments, forces, title: str | None = None,
                        force_label: str = _FORCE_LABEL) -> Path:
    """The form diagram beside the force diagram, both coloured and width-scaled by force.

    Parameters
    ----------
    path : str or Path
        PNG file to write (atomically).
    form_segments : (m, 2, 2) float64
        Plan (x, y) end points of each edge of the form diagram (m).
    force_segments : (m, 2, 2) float64
        End points of the corresponding dual edges of the force diagram (kN, horizontal force scale). Rows with
        non-finite coordinates (edges without a dual) are left out.
    forces : (m,) float64
        Axial force per edge (kN, compression positive), for colour and line width.
    title : str, optional
    force_label : str
        The colour bar's label: what ``forces`` are (default axial force; the result folder's picture colours by
        the horizontal force, the force diagram's edge lengths).

    Returns
    -------
    Path
        The PNG written.
    """
    from matplotlib.cm import ScalarMappable

    a = np.asarray(form_segments, dtype=np.float64)
    b = np.asarray(force_segments, dtype=np.float64)
    f = np.asarray(forces, dtype=np.float64).ravel()
    for name, seg in (("form_segments", a), ("force_segments", b)):
        if seg.ndim != 3 or seg.shape[1:] != (2, 2) or seg.shape[0] != f.size:
            raise FormfindInputError(f"{name} must be ({f.size}, 2, 2) (two plan end points per edge), "
                                     f"got {seg.shape}")
    norm, cmap = _force_norm_cmap(f)
    widths = _force_widths(f, thin=0.5, thick=3.5)
    fig = _new_figure(11.0, 5.2, layout="constrained")   # the force diagram's y label overlapped the form diagram
    axes = fig.subplots(1, 2)
    for ax, seg, name, unit in ((axes[0], a, "form diagram", "m"), (axes[1], b, "force diagram", "kN")):
        ok = np.isfinite(seg).all(axis=(1, 2)) & np.isfinite(f)
        if ok.any():
            _add_force_lines(ax, seg[ok], f[ok], cmap(norm(f[ok])), widths[ok])
            lo, hi = seg[ok].reshape(-1, 2).min(axis=0), seg[ok].reshape(-1, 2).max(axis=0)
            pad = 0.05 * float((hi - lo).max() or 1.0)
            ax.set_xlim(lo[0] - pad, hi[0] + pad)
            ax.set_ylim(lo[1] - pad, hi[1] + pad)
        else:
            ax.text(0.5, 0.5, "no edges", transform=ax.transAxes, ha="center", va="center", color="0.4")
        ax.set_aspect("equal")
        ax.set_title(name)
        ax.set_xlabel(f"x ({unit})")
        ax.set_ylabel(f"y ({unit})")
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=list(axes), shrink=0.8, label=force_label)
    if title:
        fig.suptitle(title)
    return _save_figure(fig, path)


# ---------------------------------------------------------------------------------------------- planar iterations
def _flip_masks(mesh, x: np.ndarray, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(flipped, degenerate) face masks per CONTRACT.md: signed plan area relative to the input orientation."""
    ref = np.sign(mesh.face_plan_areas(reference))
    ref[ref == 0] = 1.0
    area = mesh.face_plan_areas(x) * ref
    tol = 1e-12 * float(np.mean(np.abs(area))) if area.size else 0.0
    flipped = area < -tol
    degenerate = ~flipped & (np.abs(area) <= tol)
    return flipped, degenerate


def plot_planar_iterations(path, mesh, iterates: Sequence, labels: Sequence[str] | None = None,
                           ncols: int = 5, title: str | None = None) -> Path:
    """Small multiples of a planar mesh at several iterations; flipped faces filled red (Figures 1 and 2).

    Parameters
    ----------
    path : str or Path
        PNG file to write (atomically).
    mesh : PolygonMesh
        The input mesh; its vertex positions define the reference orientation of each face.
    iterates : sequence of (n, 3) or (n, 2) float64
        Positions at the iterations to show; only x, y are drawn.
    labels : sequence of str, optional
        One caption per iterate (default ``"iteration k"``). Each caption gets the number of flipped faces.
    ncols : int
        Panels per row.
    title : str, optional

    Returns
    -------
    Path
        The PNG written.

    Notes
    -----
    A face is flipped when its signed shoelace area, relative to the input orientation, is below
    ``-1e-12 * mean |area|``; near-zero areas (degenerate faces) are filled orange.
    """
    from matplotlib.collections import LineCollection, PolyCollection

    its = [np.asarray(x, dtype=np.float64) for x in iterates]
    if not its:
        raise FormfindInputError("plot_planar_iterations got no iterates; pass a list of (n, 3) arrays")
    n = mesh.n_vertices
    its = [np.column_stack([x, np.zeros(len(x))]) if x.ndim == 2 and x.shape[1] == 2 else x for x in its]
    its = [_points(f"iterates[{k}]", x, n) for k, x in enumerate(its)]
    labels = [f"iteration {k}" for k in range(len(its))] if labels is None else [str(s) for s in labels]
    if len(labels) != len(its):
        raise FormfindInputError(f"got {len(labels)} labels for {len(its)} iterates; give one label per iterate")
    if ncols < 1:
        raise OptionError(f"ncols must be >= 1, got {ncols}")
    ncols = min(ncols, len(its))
    nrows = -(-len(its) // ncols)
    allpts = np.vstack(its)[:, :2]
    lo, hi = allpts.min(axis=0), allpts.max(axis=0)
    pad = 0.04 * float((hi - lo).max() or 1.0)
    span = hi - lo + 2 * pad
    aspect = float(span[1] / span[0]) if span[0] > 0 else 1.0
    fig = _new_figure(2.8 * ncols, 2.8 * nrows * min(max(aspect, 0.4), 2.5) + 0.5)
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax in axes[len(its):]:
        ax.set_axis_off()
    for ax, x, label in zip(axes, its, labels):
        flipped, degenerate = _flip_masks(mesh, x, mesh.vertices)
        polys = [x[f_, :2] for f_ in mesh.faces]
        # ordinary faces first, then degenerate (orange) and flipped (red) faces on top so overlaps show them
        for mask, colour, z in ((~flipped & ~degenerate, (0.75, 0.85, 0.95, 1.0), 1),
                                (degenerate, (1.0, 0.6, 0.0, 0.85), 2), (flipped, (0.85, 0.1, 0.1, 0.8), 3)):
            if mask.any():
                ax.add_collection(PolyCollection([polys[t] for t in np.flatnonzero(mask)], facecolors=[colour],
                                                 edgecolors="0.15", linewidths=0.5, zorder=z))
        if len(mesh.lines):
            ax.add_collection(LineCollection(x[mesh.lines][:, :, :2], colors="0.15", linewidths=0.5))
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        caption = label if not flipped.any() else f"{label}  ({int(flipped.sum())} flipped)"
        ax.set_title(caption, fontsize=9, color="#b00000" if flipped.any() else "black")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return _save_figure(fig, path)


# ---------------------------------------------------------------------------------------------- contact sheet
def contact_sheet(path, image_paths: Sequence, labels: Sequence[str] | None = None, ncols: int = 4,
                  title: str | None = None) -> Path:
    """A grid of thumbnails of existing PNG files, each captioned.

    Parameters
    ----------
    path : str or Path
        PNG file to write (atomically).
    image_paths : sequence of str or Path
        Images to show, in reading order. A missing file gets a visible "(missing)" panel, so a failed variant
        of a sweep is seen rather than silently dropped.
    labels : sequence of str, optional
        One caption per image (default: the file names).
    ncols : int
        Thumbnails per row.
    title : str, optional

    Returns
    -------
    Path
        The PNG written.
    """
    from matplotlib.image import imread

    paths = [Path(p) for p in image_paths]
    if not paths:
        raise FormfindInputError("contact_sheet got no images; pass a list of PNG paths")
    labels = [p.name for p in paths] if labels is None else [str(s) for s in labels]
    if len(labels) != len(paths):
        raise FormfindInputError(f"got {len(labels)} labels for {len(paths)} images; give one label per image")
    if ncols < 1:
        raise OptionError(f"ncols must be >= 1, got {ncols}")
    ncols = min(ncols, len(paths))
    nrows = -(-len(paths) // ncols)
    fig = _new_figure(3.2 * ncols, 2.9 * nrows + (0.4 if title else 0.0))
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax in axes:
        ax.set_axis_off()
    for ax, p, label in zip(axes, paths, labels):
        if p.is_file():
            ax.imshow(imread(p))
        else:
            ax.text(0.5, 0.5, "(missing)", transform=ax.transAxes, ha="center", va="center", color="#b00000")
            ax.set_axis_on()
            ax.set_xticks([])
            ax.set_yticks([])
        ax.set_title(label, fontsize=9)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return _save_figure(fig, path)


# ---------------------------------------------------------------------------------------------- interactive viewer
def _in_notebook() -> bool:
    ipython = sys.modules.get("IPython")
    if ipython is None:
        return False
    shell = ipython.get_ipython() if hasattr(ipython, "get_ipython") else None
    return shell is not None and type(shell).__name__ in ("ZMQInteractiveShell", "Shell")  # Jupyter, Colab


def _iteration_plotter(mesh, iterates, forces_per_iterate=None, off_screen: bool = False, title=None,
                       size=(1200, 900)):
    """Build a pyvista Plotter showing iterate 0 and a function ``set_iterate(k)`` that moves it to iterate k.

    Separate from :func:`show_iterations` so the update logic is testable off-screen.
    """
    import pyvista as pv

    its = [_points(f"iterates[{k}]", x, mesh.n_vertices) for k, x in enumerate(iterates)]
    if not its:
        raise FormfindInputError("show_iterations got no iterates; pass a list of (n, 3) arrays")
    forces = None
    if forces_per_iterate is not None:
        forces = [np.asarray(f, dtype=np.float64).ravel() for f in forces_per_iterate]
        if len(forces) != len(its) or any(f.shape != (mesh.n_edges,) for f in forces):
            raise FormfindInputError(f"forces_per_iterate must hold one ({mesh.n_edges},) array per iterate "
                                     f"({len(its)})")
    p = pv.Plotter(off_screen=off_screen, window_size=_check_size(size))
    p.set_background("white")
    x0 = its[0]
    if forces is not None:
        allf = np.concatenate(forces)
        norm, cmap = _force_norm_cmap(allf)
        net = pv.PolyData(x0.copy(), lines=_flat_lines(mesh.edges))
        net.cell_data["force"] = forces[0]
        p.add_mesh(net, scalars="force", cmap=cmap, clim=(norm.vmin, norm.vmax), line_width=4,
                   render_lines_as_tubes=True, scalar_bar_args=dict(title=_FORCE_LABEL, color="black"))
        if mesh.n_faces:
            p.add_mesh(pv.PolyData(x0, faces=_flat_faces(mesh)), color="lightgrey", opacity=0.12)
    else:
        net = pv.PolyData(x0.copy(), faces=_flat_faces(mesh) if mesh.n_faces else None,
                          lines=_flat_lines(mesh.lines) if len(mesh.lines) else None)
        dmax = max(float(np.linalg.norm(x - x0, axis=1).max()) for x in its) or 1.0
        net.point_data["displacement"] = np.zeros(len(x0))
        p.add_mesh(net, scalars="displacement", cmap="viridis", clim=(0.0, dmax), show_edges=True,
                   edge_color="#333333", scalar_bar_args=dict(title="displacement from iterate 0 (m)",
                                                              color="black"))
    pts_all = np.vstack(its)
    p.add_mesh(pv.PolyData(pts_all).outline(), color="white", opacity=0.0)  # camera frames every iterate

    def set_iterate(k) -> int:
        k = int(np.clip(round(float(k)), 0, len(its) - 1))
        net.points = its[k].copy()
        if forces is not None:
            net.cell_data["force"] = forces[k]
        else:
            net.point_data["displacement"] = np.linalg.norm(its[k] - x0, axis=1)
        return k

    _pyvista_camera(p, "iso")
    if title:
        p.add_title(title, font_size=12, color="black")
    return p, set_iterate, len(its)


def show_iterations(mesh, iterates: Sequence, forces_per_iterate: Sequence | None = None,
                    title: str | None = None) -> None:
    """Interactive viewer with a slider over recorded iterates (for ``--show``).

    Parameters
    ----------
    mesh : PolygonMesh
    iterates : sequence of (n, 3) float64
        Recorded positions (m), in iteration order.
    forces_per_iterate : sequence of (m,) float64, optional
        Axial forces (kN, compression positive) per iterate; when given the network's edges are coloured by
        force, otherwise the surface is coloured by displacement from the first iterate.
    title : str, optional

    Raises
    ------
    NoDisplayError
        When there is neither a display (``DISPLAY``/``WAYLAND_DISPLAY``, or Windows/macOS) nor a Jupyter kernel.
        Write pictures with :func:`render_network` / :func:`render_displacement` instead.

    Notes
    -----
    With a display this opens a pyvista window and blocks until it is closed. In a notebook it uses pyvista's
    ``trame`` backend (the slider works there) when available, and otherwise shows a static PNG (the last iterate
    coloured by displacement, or by force) through ``IPython.display``.
    """
    notebook = _in_notebook()
    if not _has_display() and not notebook:
        raise NoDisplayError("show_iterations needs a display or a Jupyter notebook, and neither is present "
                             "(DISPLAY is not set). Drop --show and use the PNG pictures (render_network, "
                             "render_displacement), or run under xvfb-run with a VNC viewer")
    if notebook:
        import importlib.util

        has_trame = importlib.util.find_spec("trame") is not None  # pyvista's interactive notebook backend
        if not has_trame or not pyvista_status().available:
            _show_static_in_notebook(mesh, iterates, forces_per_iterate, title)
            return
        _use_pyvista("pyvista")
    p, set_iterate, count = _iteration_plotter(mesh, iterates, forces_per_iterate, off_screen=False, title=title)

    def on_slider(value):
        set_iterate(value)
        p.render()

    if count > 1:
        p.add_slider_widget(on_slider, rng=[0, count - 1], value=0, title="iterate", fmt="%.0f",
                            color="black", title_color="black", interaction_event="always")
    if notebook:
        p.show(jupyter_backend="trame")
    else:
        p.show()


def _show_static_in_notebook(mesh, iterates, forces_per_iterate, title) -> None:
    import tempfile

    from IPython.display import Image, display

    its = list(iterates)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "iterations.png"
        if forces_per_iterate is not None:
            render_network(out, mesh, its[-1], list(forces_per_iterate)[-1], [], input_vertices=its[0],
                           title=title or f"iterate {len(its) - 1} of {len(its) - 1}")
        else:
            render_displacement(out, mesh, its[-1], its[0], title=title)
        display(Image(data=out.read_bytes(), format="png"))
