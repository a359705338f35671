"""The catalogue of benchmark structures: small TOML specs plus vectorised mesh generators.

A spec (``structures/<name>.toml``, shipped as the package ``formfind.catalogue``) names a generator and its
parameters, a support rule (:mod:`formfind.supports`), loads and a default size (target vertex count). Meshes are
generated on demand at any size from about 1e2 to 1e5 vertices (vectorised numpy, no per-vertex Python loops).

Spec fields (``*`` = required)::

    name*         str    catalogue name (equals the file name for catalogue specs)
    description*  str    one line
    source        str    where the geometry comes from (reference or "synthetic")
    tags          list of str
    generator*    str    one of GENERATORS
    [parameters]  table  keyword arguments of the generator (lengths in `units`)
    supports*     str    a support rule, e.g. "outer" or "corners+near:3,3,0:0.25" (in `units`), or a list of ints
    [loads]       table  thickness (m, default 0.1), unit_weight (kN/m3, default 20), live_load (kN/m2 of plan
                         area, default 0), line_load (kN/m of plan length of face-less line edges, default 0;
                         lumped into point_loads), point_loads (list of {vertex = i, fz = F} or
                         {near = [x, y, z], fz = F}; F in kN, positive downward as in CONTRACT.md)
    units         str    "m" (default), "cm" or "mm": unit of the generator's lengths and of the rules' numbers;
                         the mesh is converted to metres once
    size*         int    default target vertex count
    [noise]       table  amplitude (relative to the local mean edge length), seed: a uniform random 3D
                         displacement of every free (unsupported) vertex
    [plan_noise]  table  amplitude (< 0.4, relative to the local mean edge length), seed: a uniform random plan
                         (x, y) displacement of the free interior vertices; heights are kept

The supports and the ``near`` point loads are resolved on the generated (unperturbed) geometry; the noise then
moves free vertices only, so supports stay where the rule put them.

Examples
--------
>>> from formfind.structures import list_structures, load_structure
>>> "arch" in [s.name for s in list_structures()]
True
>>> s = load_structure("pavilion-vault", size=400)
>>> s.mesh.n_vertices, s.supports.size
(400, 76)
"""
from __future__ import annotations

import copy
import inspect
import math
import os
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Callable

import numpy as np

from .errors import MeshError, OptionError, SpecError, SupportError
from .mesh import PolygonMesh
from .options import did_you_mean
from .supports import check_rule, resolve_supports

__all__ = [
    "Structure",
    "StructureInfo",
    "GENERATORS",
    "list_structures",
    "load_structure",
    "read_spec",
    "generate",
    "input_mesh",
    "names_a_mesh_file",
    "CATALOGUE_PACKAGE",
]

CATALOGUE_PACKAGE = "formfind.catalogue"
MIN_SIZE = 10
#: The least memory a form finding needs per vertex (bytes): below every run measured (the README's 1e6-vertex
#: planar grid peaked at 4.9 GB, the loaded 1e6 vault at 9.2 GB). A size that needs more than the machine has is
#: refused before its mesh is generated, rather than ending in the kernel's out-of-memory kill.
MIN_BYTES_PER_VERTEX = 4_000
UNIT_SCALE = {"m": 1.0, "cm": 0.01, "mm": 0.001}
PLAN_NOISE_MAX = 0.4


# ================================================================================================ containers
@dataclass(frozen=True)
class StructureInfo:
    """One catalogue entry (from its spec, without generating the mesh)."""

    name: str
    description: str
    tags: tuple[str, ...]
    size: int
    generator: str
    source: str = ""


@dataclass(frozen=True, eq=False)
class Structure:
    """A generated catalogue structure: mesh, supports, loads and material, in SI units.

    Attributes
    ----------
    name : str
    mesh : PolygonMesh
        Vertices ``(n, 3)`` in m, z up; faces counter-clockwise seen from above.
    supports : (s,) int64
        Sorted 0-based indices of the supported vertices (read-only).
    supports_rule : str
        The rule they were resolved from (numbers in the spec's ``units``).
    thickness : float
        Shell thickness (m).
    unit_weight : float
        Unit weight of the material (kN/m³).
    live_load : float
        Uniform load per plan area (kN/m²).
    point_loads : (n,) float64
        Extra vertical loads per vertex (kN, positive downward; zeros if none). Includes the lumped
        ``line_load`` of face-less line edges (each edge's plan length times ``line_load``, half to each end).
    line_load : float
        Load per plan length of the face-less line edges (kN/m); already included in ``point_loads``.
    units : str
        The spec's units (the mesh is already converted to metres).
    description, source : str
    tags : tuple of str
    spec : dict
        The validated spec with defaults filled in.
    size_requested : int
        The target vertex count the mesh was generated for.
    generator : str
        The generator's name.
    path : str
        Where the spec was read from.
    """

    name: str
    mesh: PolygonMesh
    supports: np.ndarray
    supports_rule: str
    thickness: float
    unit_weight: float
    live_load: float
    point_loads: np.ndarray
    units: str
    description: str
    source: str
    tags: tuple[str, ...]
    spec: dict
    size_requested: int
    generator: str
    line_load: float = 0.0
    path: str = ""

    def __repr__(self) -> str:
        """One line: name, requested size, the mesh's sizes, supports and material (the dataclass default printed
        every coordinate and the whole spec)."""
        loads = f"thickness {self.thickness:g} m x {self.unit_weight:g} kN/m3"
        if self.live_load:
            loads += f", live load {self.live_load:g} kN/m2"
        if np.any(self.point_loads):
            loads += f", point loads {float(np.sum(self.point_loads)):.6g} kN"
        return (f"<Structure {self.name!r} (size {self.size_requested}): {self.mesh._size_text()}; "
                f"{len(self.supports)} supports ({self.supports_rule}); {loads}>")

    @property
    def fixed_mask(self) -> np.ndarray:
        """(n,) bool: supported vertices."""
        mask = np.zeros(self.mesh.n_vertices, dtype=bool)
        mask[self.supports] = True
        return mask


# ================================================================================================ helpers
def physical_memory() -> int | None:
    """This machine's physical memory (bytes), or None where the platform does not say (then no size is refused)."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def check_size_fits(size: int, option: str = "--size") -> None:
    """Raise :class:`OptionError` where ``size`` vertices need more than the physical memory, at
    :data:`MIN_BYTES_PER_VERTEX` (a size of 1e9 was generated until the out-of-memory kill); the message names
    ``option``."""
    total = physical_memory()
    need = size * MIN_BYTES_PER_VERTEX
    if total is not None and need > total:
        most = total // MIN_BYTES_PER_VERTEX
        raise OptionError(f"size {size} needs at least {need / 1e9:.3g} GB of memory to form-find (about "
                          f"{MIN_BYTES_PER_VERTEX // 1000} kB a vertex) and this machine has {total / 1e9:.3g} GB: "
                          f"give a size below {most:.3g} ({option})")


def _param_error(name: str, msg: str) -> SpecError:
    return SpecError(f"field 'parameters.{name}' {msg}")


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise _param_error(name, f"must be a positive number, got {value!r}")
    return value


def _choice(name: str, value: str, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise _param_error(name, f"must be one of {', '.join(repr(c) for c in choices)}, got {value!r}")
    return value


def _profile(t: np.ndarray, half_span: float, rise: float, shape: str) -> np.ndarray:
    """Height (m) of an arch profile of half span ``a`` and ``rise`` at plan offsets ``t`` in ``[-a, a]``.

    ``parabolic``: ``rise (1 - (t/a)^2)``; ``circular``: the circular segment through ``(+-a, 0)`` and ``(0, rise)``
    (radius ``(a^2 + rise^2) / (2 rise)``); both vanish at ``t = +-a``.
    """
    t = np.asarray(t, dtype=np.float64)
    if shape == "parabolic":
        z = rise * (1.0 - (t / half_span) ** 2)
    else:
        radius = (half_span ** 2 + rise ** 2) / (2.0 * rise)
        z = np.sqrt(np.maximum(radius ** 2 - t ** 2, 0.0)) - (radius - rise)
    return np.maximum(z, 0.0)


def _check_profile_rise(span: float, rise: float, shape: str, what: str = "rise") -> None:
    if shape == "circular" and rise > span / 2.0 + 1e-12:
        raise _param_error(what, f"= {rise:g} exceeds half the span ({span / 2:g}); a circular segment cannot "
                                 f"rise more than a semicircle: lower it or use profile = 'parabolic'")


def _grid(nx: int, ny: int, x0: float, x1: float, y0: float, y1: float) -> tuple[np.ndarray, np.ndarray]:
    """Plan grid: points ``(nx*ny, 2)`` (index ``j*nx + i``) and quads ``((nx-1)(ny-1), 4)`` counter-clockwise."""
    x = np.linspace(x0, x1, nx)
    y = np.linspace(y0, y1, ny)
    xx, yy = np.meshgrid(x, y)  # (ny, nx)
    pts = np.column_stack([xx.ravel(), yy.ravel()])
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1))
    a = (j * nx + i).ravel()
    quads = np.column_stack([a, a + 1, a + 1 + nx, a + nx]).astype(np.int64)
    return pts, quads


def _square_side(size: int, minimum: int = 3) -> int:
    return max(minimum, int(round(math.sqrt(size))))


def _cap_height(r: np.ndarray, radius: float, rise: float) -> np.ndarray:
    """Height (m) of a spherical cap of base radius ``radius`` and ``rise`` at plan radius ``r``."""
    sphere = (radius ** 2 + rise ** 2) / (2.0 * rise)
    return np.maximum(np.sqrt(np.maximum(sphere ** 2 - np.asarray(r) ** 2, 0.0)) - (sphere - rise), 0.0)


def _hex_lattice(m: int) -> tuple[np.ndarray, np.ndarray]:
    """Triangular lattice filling a hexagon of side ``m`` (unit spacing).

    Returns
    -------
    xy : (3m^2 + 3m + 1, 2) float64
        Lattice points; hexagon corners at distance ``m`` from the origin, the first at angle 0.
    tris : (6m^2, 3) int64
        Counter-clockwise triangles.
    """
    q, r = np.meshgrid(np.arange(-m, m + 1), np.arange(-m, m + 1), indexing="ij")
    q, r = q.ravel(), r.ravel()
    keep = np.abs(q + r) <= m
    q, r = q[keep], r[keep]
    index = -np.ones((2 * m + 3, 2 * m + 3), dtype=np.int64)  # one cell of padding on each side
    index[q + m + 1, r + m + 1] = np.arange(q.size)

    def at(qq, rr):
        ok = (np.abs(qq) <= m) & (np.abs(rr) <= m) & (np.abs(qq + rr) <= m)
        return np.where(ok, index[np.clip(qq + m + 1, 0, 2 * m + 2), np.clip(rr + m + 1, 0, 2 * m + 2)], -1)

    # anchor every rhombus (q, r)..(q+1, r+1) whose corners may touch the hexagon, including anchors outside it
    aq, ar = np.meshgrid(np.arange(-m - 1, m + 1), np.arange(-m - 1, m + 1), indexing="ij")
    aq, ar = aq.ravel(), ar.ravel()
    a, b, c, d = at(aq, ar), at(aq + 1, ar), at(aq, ar + 1), at(aq + 1, ar + 1)
    tris = np.vstack([np.column_stack([a, b, c]), np.column_stack([b, d, c])])
    tris = tris[np.all(tris >= 0, axis=1)]
    xy = np.column_stack([q + 0.5 * r, r * (math.sqrt(3.0) / 2.0)]).astype(np.float64)
    return xy, tris.astype(np.int64)


def _hex_to_disc(p: np.ndarray, m: int) -> np.ndarray:
    """Radially map points of the hexagon of side ``m`` (see :func:`_hex_lattice`) onto the unit disc.

    The hexagon's ring at hexagonal distance ``k`` lands on the circle of radius ``k / m``; the map only rescales
    along rays from the origin, so it keeps the orientation and the angular order of the points.
    """
    x, y = p[:, 0], p[:, 1]
    s3 = math.sqrt(3.0)
    # support function of the hexagon: the largest |p . n| over its edge normals at 30, 90 and 150 degrees
    hexnorm = np.maximum(np.maximum(np.abs(s3 * x + y), np.abs(s3 * x - y)) / s3, 2.0 * np.abs(y) / s3)
    rad = np.hypot(x, y)
    scale = np.divide(hexnorm, m * rad, out=np.zeros_like(rad), where=rad > 0)
    return p * scale[:, None]


# ================================================================================================ generators
def arch(size: int, *, span: float = 10.0, rise: float = 3.0, shape: str = "parabolic"):
    """An edge-only arch: a chain of ``size`` vertices over the span, ends at ``z = 0``.

    Parameters
    ----------
    size : int
        Number of vertices (at least 3).
    span : float
        Horizontal distance between the ends (m); the arch runs along x from ``-span/2`` to ``span/2``, y = 0.
    rise : float
        Height of the crown above the ends (m).
    shape : {"parabolic", "circular"}
        Initial shape. Vertices are evenly spaced in plan, so a uniform ``line_load`` per plan length has the
        parabola of this span and rise as its funicular (horizontal thrust ``q span^2 / (8 rise)``).

    Returns
    -------
    vertices : (size, 3) float64
    faces : list (empty)
    lines : (size - 1, 2) int64
    """
    span, rise = _positive("span", span), _positive("rise", rise)
    shape = _choice("shape", shape, ("parabolic", "circular"))
    _check_profile_rise(span, rise, shape)
    n = max(3, int(size))
    x = np.linspace(-span / 2.0, span / 2.0, n)
    z = _profile(x, span / 2.0, rise, shape)
    z[[0, -1]] = 0.0
    v = np.column_stack([x, np.zeros(n), z])
    lines = np.column_stack([np.arange(n - 1), np.arange(1, n)]).astype(np.int64)
    return v, [], lines


def _two_barrels(size, span, rise, profile, combine):
    span, rise = _positive("span", span), _positive("rise", rise)
    profile = _choice("profile", profile, ("parabolic", "circular"))
    _check_profile_rise(span, rise, profile)
    m = _square_side(size)
    a = span / 2.0
    pts, quads = _grid(m, m, -a, a, -a, a)
    zx = _profile(pts[:, 0], a, rise, profile)
    zy = _profile(pts[:, 1], a, rise, profile)
    z = combine(zx, zy)
    return np.column_stack([pts, z]), quads, None


def pavilion_vault(size: int, *, span: float = 10.0, rise: float = 2.5, profile: str = "parabolic"):
    """A pavilion (cloister) vault on a square plan: the lower envelope of two crossing barrel vaults.

    Every boundary edge is at ``z = 0``; the creases run along the diagonals.

    Parameters
    ----------
    size : int
        Target vertex count (an ``m x m`` grid, ``m = round(sqrt(size))``).
    span : float
        Side of the square plan (m), centred on the origin.
    rise : float
        Crown height (m).
    profile : {"parabolic", "circular"}
        Cross-section of the barrels.

    Returns
    -------
    vertices : (m*m, 3) float64
    faces : ((m-1)^2, 4) int64, counter-clockwise quads
    lines : None
    """
    return _two_barrels(size, span, rise, profile, np.minimum)


def cross_vault(size: int, *, span: float = 10.0, rise: float = 2.5, profile: str = "circular"):
    """A groin (cross) vault on a square plan: the upper envelope of two crossing barrel vaults.

    Only the four corners are at ``z = 0``; the boundary edges are free arches, the groins run along the
    diagonals. Same parameters and returns as :func:`pavilion_vault`.
    """
    return _two_barrels(size, span, rise, profile, np.maximum)


def barrel_vault(size: int, *, length: float = 12.0, span: float = 8.0, rise: float = 2.5,
                 profile: str = "circular"):
    """A barrel vault: a cylinder segment along x, springing from its two long edges at ``y = +-span/2``.

    Parameters
    ----------
    size : int
        Target vertex count.
    length : float
        Length along x (m), from ``-length/2`` to ``length/2``; the two ends are free arches.
    span, rise : float
        Span (m, along y) and rise (m) of the cross-section.
    profile : {"parabolic", "circular"}

    Returns
    -------
    vertices : (nx*ny, 3) float64
    faces : ((nx-1)(ny-1), 4) int64, counter-clockwise quads
    lines : None
    """
    length, span, rise = _positive("length", length), _positive("span", span), _positive("rise", rise)
    profile = _choice("profile", profile, ("parabolic", "circular"))
    _check_profile_rise(span, rise, profile)
    ny = max(3, int(round(math.sqrt(size * span / length))))
    nx = max(3, int(round(size / ny)))
    pts, quads = _grid(nx, ny, -length / 2.0, length / 2.0, -span / 2.0, span / 2.0)
    z = _profile(pts[:, 1], span / 2.0, rise, profile)
    return np.column_stack([pts, z]), quads, None


def dome_tri(size: int, *, span: float = 10.0, rise: float = 3.0):
    """A spherical dome on a circular plan, triangulated in concentric rings (6k vertices on ring k).

    Parameters
    ----------
    size : int
        Target vertex count (``3m^2 + 3m + 1`` for ``m`` rings).
    span : float
        Diameter of the plan circle (m), centred on the origin.
    rise : float
        Height of the crown (m), at most ``span/2`` (a hemisphere).

    Returns
    -------
    vertices : (3m^2 + 3m + 1, 3) float64
    faces : (6m^2, 3) int64, counter-clockwise triangles
    lines : None
    """
    span, rise = _positive("span", span), _positive("rise", rise)
    _check_profile_rise(span, rise, "circular")
    m = max(1, int(round((-3.0 + math.sqrt(9.0 + 12.0 * max(size - 1, 0))) / 6.0)))
    xy, tris = _hex_lattice(m)
    p = _hex_to_disc(xy, m) * (span / 2.0)
    r = np.linalg.norm(p, axis=1)
    z = _cap_height(r, span / 2.0, rise)
    z[np.isclose(r, span / 2.0, rtol=1e-12, atol=0.0)] = 0.0
    return np.column_stack([p, z]), tris, None


def dome_quad(size: int, *, span: float = 10.0, rise: float = 3.0, pole: str = "fan", oculus: float = 0.0):
    """A spherical dome on a circular plan meshed with quad rings (meridians x parallels).

    Parameters
    ----------
    size : int
        Target vertex count.
    span : float
        Diameter of the plan circle (m).
    rise : float
        Height of the (possibly truncated) spherical cap's crown above the springing (m), at most ``span/2``.
    pole : {"fan", "polygon"}
        Closure at the pole when there is no oculus: a fan of triangles around a pole vertex, or one polygon
        (the innermost parallel).
    oculus : float
        Diameter of a central opening (m); 0 for a closed dome. With an oculus the innermost parallel is a free
        boundary loop at the cap's height there.

    Returns
    -------
    vertices : (n, 3) float64
    faces : list of int64 arrays, counter-clockwise (quads, plus the pole triangles or polygon)
    lines : None
    """
    span, rise = _positive("span", span), _positive("rise", rise)
    _check_profile_rise(span, rise, "circular")
    pole = _choice("pole", pole, ("fan", "polygon"))
    oculus = float(oculus)
    a = span / 2.0
    if not (math.isfinite(oculus) and 0.0 <= oculus < 0.8 * span):
        raise _param_error("oculus", f"must be a diameter in [0, {0.8 * span:g}) m (less than 0.8 span), "
                                     f"got {oculus!r}")
    r0 = oculus / 2.0
    if r0 > 0:
        aspect = math.pi * (a + r0) / (a - r0)
        nr = max(2, int(round(math.sqrt(size / aspect) + 0.5)))
        nt = max(6, int(round(size / nr)))
        radii = np.linspace(r0, a, nr)
        centre = 0
    else:
        nr = max(1, int(round(math.sqrt(max(size - 1, 1) / math.pi))))
        nt = max(6, int(round((size - 1) / nr)))
        radii = a * np.arange(1, nr + 1) / nr
        centre = 1 if pole == "fan" else 0
    theta = 2.0 * math.pi * np.arange(nt) / nt
    rr, tt = np.meshgrid(radii, theta, indexing="ij")  # (nr, nt)
    ring_xy = np.column_stack([(rr * np.cos(tt)).ravel(), (rr * np.sin(tt)).ravel()])
    ring_z = _cap_height(rr.ravel(), a, rise)
    ring_z[-nt:] = 0.0
    k, j = np.meshgrid(np.arange(nr - 1), np.arange(nt), indexing="ij")
    a0 = centre + k * nt + j
    a1 = centre + k * nt + (j + 1) % nt
    quads = np.column_stack([a0.ravel(), (a0 + nt).ravel(), (a1 + nt).ravel(), a1.ravel()]).astype(np.int64)
    faces: list = list(quads)
    if r0 == 0 and pole == "fan":
        fan = np.column_stack([np.zeros(nt, dtype=np.int64), 1 + np.arange(nt), 1 + (np.arange(nt) + 1) % nt])
        faces = list(fan) + faces
        v = np.vstack([[0.0, 0.0, rise], np.column_stack([ring_xy, ring_z])])
    else:
        if r0 == 0:
            faces = [np.arange(nt, dtype=np.int64)] + faces
        v = np.column_stack([ring_xy, ring_z])
    return v, faces, None


def fan_vault(size: int, *, span: float = 12.0, rise: float = 2.4):
    """A shell on eight columns: four interior columns at ``(+-span/4, +-span/4)`` and the four plan corners.

    Each column carries a conoid (the fan): the height grows with the plan distance ``d`` to the nearest
    column as ``rise * t (2 - t)``, ``t = d / rho``, where ``rho = span sqrt(2) / 4`` is the largest such
    distance, so the surface is at ``z = 0`` on the columns, reaches ``rise`` between them and the boundary
    edges are free arches. The grid has ``4k + 1`` vertices a side so that every column is a grid vertex.

    Parameters
    ----------
    size : int
        Target vertex count.
    span : float
        Side of the square plan (m), centred on the origin.
    rise : float
        Height of the surface between the columns (m).

    Returns
    -------
    vertices : ((4k+1)^2, 3) float64
    faces : (16 k^2, 4) int64, counter-clockwise quads
    lines : None
    """
    span, rise = _positive("span", span), _positive("rise", rise)
    k = max(1, int(round((math.sqrt(size) - 1.0) / 4.0)))
    m = 4 * k + 1
    a = span / 2.0
    pts, quads = _grid(m, m, -a, a, -a, a)
    c = np.array([[s1 * span / 4.0, s2 * span / 4.0] for s1 in (-1, 1) for s2 in (-1, 1)]
                 + [[s1 * a, s2 * a] for s1 in (-1, 1) for s2 in (-1, 1)])
    d = np.sqrt(((pts[:, None, :] - c[None, :, :]) ** 2).sum(axis=2)).min(axis=1)
    rho = span * math.sqrt(2.0) / 4.0
    t = np.minimum(d / rho, 1.0)
    z = rise * t * (2.0 - t)
    return np.column_stack([pts, z]), quads, None


def hex_shell(size: int, *, span_x: float = 16.0, span_y: float = 12.0, rise: float = 4.0, wave: float = 0.2):
    """A freeform shell of hexagonal faces over an elliptical plan.

    The faces are the dual of a triangulated disc (:func:`dome_tri`'s lattice): one hexagon around every interior
    lattice vertex, with corners at the triangle centroids; around a boundary lattice vertex the cell is closed
    through the midpoints of its boundary edges, so boundary cells are pentagons and quads. The boundary is the
    polygon of those midpoints, on the ellipse. Height::

        z = rise (1 - rho^2) (1 + wave rho^2 cos(3 theta)),  rho^2 = (2x/span_x)^2 + (2y/span_y)^2

    (a dome with a three-fold undulation; ``z = 0`` on the boundary).

    Parameters
    ----------
    size : int
        Target vertex count (``6m^2 + 6m``).
    span_x, span_y : float
        Axes of the plan ellipse (m).
    rise : float
        Crown height (m).
    wave : float
        Relative amplitude of the undulation, in [0, 0.5).

    Returns
    -------
    vertices : (6m^2 + 6m, 3) float64
    faces : list of int64 arrays (hexagons; pentagons and quads on the boundary), counter-clockwise
    lines : None
    """
    sx, sy, rise = _positive("span_x", span_x), _positive("span_y", span_y), _positive("rise", rise)
    wave = float(wave)
    if not (math.isfinite(wave) and 0.0 <= wave < 0.5):
        raise _param_error("wave", f"must be in [0, 0.5), got {wave!r}")
    m = max(1, int(round((-6.0 + math.sqrt(36.0 + 24.0 * size)) / 12.0)))
    xy, tris = _hex_lattice(m)
    n_lat, n_tri = xy.shape[0], tris.shape[0]
    he = tris[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    key = np.sort(he[:, 0] * n_lat + he[:, 1])
    rkey = he[:, 1] * n_lat + he[:, 0]
    pos = np.minimum(np.searchsorted(key, rkey), key.size - 1)
    bnd = key[pos] != rkey  # no twin half-edge: a boundary edge of the lattice
    bhe = he[bnd]
    nb = bhe.shape[0]
    dual_xy = np.vstack([xy[tris].mean(axis=1), 0.5 * (xy[bhe[:, 0]] + xy[bhe[:, 1]])])
    # cells: the dual vertices around each lattice vertex, sorted counter-clockwise starting outward
    owner = np.concatenate([tris.ravel(), bhe[:, 0], bhe[:, 1]])
    dual = np.concatenate([np.repeat(np.arange(n_tri), 3), n_tri + np.arange(nb), n_tri + np.arange(nb)])
    rel = dual_xy[dual] - xy[owner]
    phi = np.mod(np.arctan2(rel[:, 1], rel[:, 0]) - np.arctan2(xy[owner, 1], xy[owner, 0]), 2.0 * math.pi)
    order = np.lexsort((phi, owner))
    counts = np.bincount(owner, minlength=n_lat)
    faces = np.split(dual[order].astype(np.int64), np.cumsum(counts)[:-1])
    p = _hex_to_disc(dual_xy, m)
    rho2 = np.minimum((p ** 2).sum(axis=1), 1.0)
    rho2[n_tri:] = 1.0
    ang = np.arctan2(p[:, 1], p[:, 0])
    z = rise * (1.0 - rho2) * (1.0 + wave * rho2 * np.cos(3.0 * ang))
    v = np.column_stack([p[:, 0] * sx / 2.0, p[:, 1] * sy / 2.0, z])
    return v, faces, None


def vault_openings(size: int, *, span: float = 12.0, rise: float = 3.0,
                   openings: tuple = ((-3.0, 0.0, 1.5), (3.0, 0.0, 1.5))):
    """A vault on a square plan with circular openings (holes with free edges).

    Height ``z = rise (1 - (2x/span)^2) (1 - (2y/span)^2)``, zero on the four boundary edges. The grid cells whose
    centre lies inside an opening are removed (at least the cell holding the opening's centre), and the vertices
    left without an edge are dropped.

    Parameters
    ----------
    size : int
        Target vertex count (the grid is enlarged to make up for the removed cells).
    span, rise : float
        Side of the square plan and crown height (m).
    openings : list of [x, y, radius]
        Centres and radii of the openings (m); each must stay clear of the edge and of the other openings.

    Returns
    -------
    vertices : (n, 3) float64
    faces : (f, 4) int64, counter-clockwise quads
    lines : None
    """
    span, rise = _positive("span", span), _positive("rise", rise)
    try:
        holes = np.asarray(openings, dtype=np.float64).reshape(-1, 3)
    except (TypeError, ValueError):
        raise _param_error("openings", f"must be a list of [x, y, radius] triples (m), got {openings!r}") from None
    if np.asarray(openings, dtype=object).size != holes.size or holes.shape[0] == 0:
        raise _param_error("openings", f"must be a non-empty list of [x, y, radius] triples (m), got {openings!r}")
    a = span / 2.0
    for k, (hx, hy, hr) in enumerate(holes.tolist()):
        if not (math.isfinite(hr) and hr > 0):
            raise _param_error("openings", f"[{k}]: the radius must be positive, got {hr!r}")
        margin = a - max(abs(hx), abs(hy)) - hr
        if margin < 0.1 * span:
            raise _param_error("openings", f"[{k}] = [{hx:g}, {hy:g}, {hr:g}] comes within {margin:.3g} m of the "
                                           f"edge; keep at least 0.1 span ({0.1 * span:g} m) clear")
    if len(holes) > 1:
        d = np.linalg.norm(holes[:, None, :2] - holes[None, :, :2], axis=2)
        gap = d - holes[:, None, 2] - holes[None, :, 2]
        np.fill_diagonal(gap, np.inf)
        if gap.min() < 0.1 * span:
            i, j = np.unravel_index(np.argmin(gap), gap.shape)
            raise _param_error("openings", f"[{i}] and [{j}] are {gap[i, j]:.3g} m apart; keep at least 0.1 span "
                                           f"({0.1 * span:g} m) between openings")
    frac = float(np.sum(np.pi * holes[:, 2] ** 2)) / span ** 2
    m = _square_side(size / max(1.0 - frac, 0.2), minimum=4)
    pts, quads = _grid(m, m, -a, a, -a, a)
    h = span / (m - 1)
    centres = pts[quads].mean(axis=1)
    cell_hole = -np.ones(len(quads), dtype=np.int64)
    dist = np.linalg.norm(centres[:, None, :] - holes[None, :, :2], axis=2)
    inside = dist <= holes[None, :, 2]
    for k in range(len(holes)):
        if not inside[:, k].any():  # a small opening on a coarse grid: remove the cell holding its centre
            ci = min(int((holes[k, 0] + a) // h), m - 2)
            cj = min(int((holes[k, 1] + a) // h), m - 2)
            inside[cj * (m - 1) + ci, k] = True
    hit = inside.any(axis=1)
    cell_hole[hit] = np.argmax(inside[hit], axis=1)
    # every vertex may touch at most one opening and not the outer boundary: else the holes would merge/pinch
    corner_hole = np.repeat(cell_hole, 4)
    corner_v = quads.ravel()
    touched = corner_hole >= 0
    lo = np.full(len(pts), np.iinfo(np.int64).max)
    hi = np.full(len(pts), -1)
    np.minimum.at(lo, corner_v[touched], corner_hole[touched])
    np.maximum.at(hi, corner_v[touched], corner_hole[touched])
    on_edge = np.isclose(np.abs(pts), a, rtol=0, atol=1e-9 * span).any(axis=1)
    clash = (hi >= 0) & ((lo != hi) | on_edge)
    if clash.any():
        raise _param_error("openings", f"holds openings too close to each other or to the edge for a grid "
                                       f"of {m} x {m} (size {size}): they would share vertex "
                                       f"{int(np.flatnonzero(clash)[0])}; use a larger size (--size) or smaller "
                                       f"openings")
    quads = quads[~hit]
    used = np.zeros(len(pts), dtype=bool)
    used[quads.ravel()] = True
    new = np.cumsum(used) - 1
    pts = pts[used]
    z = rise * (1.0 - (pts[:, 0] / a) ** 2) * (1.0 - (pts[:, 1] / a) ** 2)
    return np.column_stack([pts, np.maximum(z, 0.0)]), new[quads].astype(np.int64), None


GENERATORS: dict[str, Callable] = {
    "arch": arch,
    "pavilion-vault": pavilion_vault,
    "cross-vault": cross_vault,
    "barrel-vault": barrel_vault,
    "dome-tri": dome_tri,
    "dome-quad": dome_quad,
    "fan-vault": fan_vault,
    "hex-shell": hex_shell,
    "vault-openings": vault_openings,
}


def generate(generator: str, size: int, **parameters):
    """Run a catalogue generator by name: ``(vertices (n, 3) float64, faces, lines (l, 2) int64 or None)``."""
    if generator not in GENERATORS:
        raise SpecError(f"unknown generator '{generator}'; available: {', '.join(sorted(GENERATORS))}")
    return GENERATORS[generator](int(size), **parameters)


# ================================================================================================ specs
_TOP_FIELDS = ("name", "description", "source", "tags", "generator", "parameters", "supports", "loads", "units",
               "size", "noise", "plan_noise")
_REQUIRED = ("name", "description", "generator", "supports", "size")
#: The fields of a structure spec's ``[loads]`` table (a sweep's ``[base.loads]`` too).
SPEC_LOAD_FIELDS = ("thickness", "unit_weight", "live_load", "line_load", "point_loads")
_NOISE_FIELDS = ("amplitude", "seed")


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _describe(x) -> str:
    return f"{type(x).__name__} {x!r}"


def _catalogue_root():
    return resources.files(CATALOGUE_PACKAGE)


def _catalogue_entries() -> dict:
    root = _catalogue_root()
    return {entry.name[:-5]: entry for entry in root.iterdir() if entry.name.endswith(".toml") and entry.is_file()}


def read_spec(source, *, where: str | None = None) -> dict:
    """Read and validate a structure spec; return it with defaults filled in.

    Parameters
    ----------
    source : path-like or importlib Traversable
        A ``.toml`` spec file.
    where : str, optional
        How to name the file in messages (default: its path).

    Returns
    -------
    dict
        The spec: every top-level field present (``source`` ``""``, ``tags`` ``[]``, ``parameters`` ``{}``,
        ``units`` ``"m"``, ``noise``/``plan_noise`` ``None`` when absent) and ``loads`` with ``thickness``,
        ``unit_weight``, ``live_load``, ``line_load`` and ``point_loads`` filled in.

    Raises
    ------
    SpecError
        The file cannot be read or parsed; a missing, unknown or mistyped field; an unknown generator or
        parameter; a negative thickness, unit weight or load. The message names the file and the field.
    """
    where = where or str(source)
    try:
        text = source.read_text(encoding="utf-8") if hasattr(source, "read_text") else \
            Path(source).read_text(encoding="utf-8")
    except OSError as exc:
        raise SpecError(f"{where}: cannot read the spec ({exc.strerror or exc}); give the path of a .toml spec or a "
                        f"catalogue name") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{where}: not valid TOML ({exc}); fix the syntax") from None
    return _validate_spec(raw, where)


def _validate_spec(raw: dict, where: str) -> dict:
    def err(fieldname, msg):
        return SpecError(f"{where}: field '{fieldname}' {msg}")

    unknown = [k for k in raw if k not in _TOP_FIELDS]
    if unknown and "generator" not in raw and ("base" in raw or "parameters" in raw and "name" not in raw):
        # a sweep spec ([base] / [parameters], as formfind schema tells them apart): it said "field 'base' is not
        # a spec field"
        raise SpecError(f"{where} is a sweep spec ([base] / [parameters]), not a structure spec: run it with "
                        f"formfind sweep {where} -o OUTDIR (Python: formfind.run_sweep)")
    if unknown:
        raise err(unknown[0], f"is not a spec field{did_you_mean(unknown[0], _TOP_FIELDS)}; valid fields: "
                              f"{', '.join(_TOP_FIELDS)}")
    missing = [k for k in _REQUIRED if k not in raw]
    if missing:
        raise err(missing[0], f"is missing; a spec needs {', '.join(_REQUIRED)}")
    spec = copy.deepcopy(raw)
    for key in ("name", "description", "source", "generator", "units"):
        if key in spec and not isinstance(spec[key], str):
            raise err(key, f"must be a string, got {_describe(spec[key])}")
    if not spec["name"].strip():
        raise err("name", "must not be empty")
    spec.setdefault("source", "")
    spec.setdefault("units", "m")
    if spec["units"] not in UNIT_SCALE:
        raise err("units", f"must be one of {', '.join(repr(u) for u in UNIT_SCALE)}, got {spec['units']!r}")
    tags = spec.setdefault("tags", [])
    if not isinstance(tags, list) or not all(isinstance(t, str) for t in tags):
        raise err("tags", f"must be a list of strings, got {_describe(tags)}")
    size = spec["size"]
    if not isinstance(size, int) or isinstance(size, bool) or size < MIN_SIZE:
        raise err("size", f"must be an integer vertex count >= {MIN_SIZE}, got {_describe(size)}")
    sup = spec["supports"]
    if isinstance(sup, list):
        if not sup or not all(isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in sup):
            raise err("supports", f"as a list must hold non-negative integer vertex indices, got {sup!r}")
    elif not isinstance(sup, str) or not sup.strip():
        raise err("supports", f"must be a support rule string such as \"outer\" or a list of vertex indices, "
                              f"got {_describe(sup)}")
    else:
        try:
            check_rule(sup)
        except OptionError as exc:
            raise err("supports", f"= {sup!r}: {exc}") from None
    # generator and parameters
    gen = spec["generator"]
    if gen not in GENERATORS:
        raise err("generator", f"names an unknown generator {gen!r}{did_you_mean(str(gen), GENERATORS)}; "
                               f"available: {', '.join(sorted(GENERATORS))}")
    params = spec.setdefault("parameters", {})
    if not isinstance(params, dict):
        raise err("parameters", f"must be a table of generator arguments, got {_describe(params)}")
    signature = inspect.signature(GENERATORS[gen])
    accepted = {k: p.default for k, p in signature.parameters.items() if p.kind is inspect.Parameter.KEYWORD_ONLY}
    for key, value in params.items():
        if key not in accepted:
            raise err(f"parameters.{key}", f"is not a parameter of generator '{gen}'{did_you_mean(key, accepted)}; "
                                           f"it accepts "
                                           f"{', '.join(f'{k} (default {v!r})' for k, v in accepted.items())}")
        default = accepted[key]
        if isinstance(default, float) and not _is_number(value):
            raise err(f"parameters.{key}", f"must be a number, got {_describe(value)} (default {default!r})")
        if isinstance(default, str) and not isinstance(value, str):
            raise err(f"parameters.{key}", f"must be a string, got {_describe(value)} (default {default!r})")
        if isinstance(default, (tuple, list)) and not isinstance(value, list):
            raise err(f"parameters.{key}", f"must be a list, got {_describe(value)} (default {list(default)!r})")
        if isinstance(default, float):
            params[key] = float(value)
    # loads
    loads = spec.setdefault("loads", {})
    if not isinstance(loads, dict):
        raise err("loads", f"must be a table ([loads]), got {_describe(loads)}")
    bad = [k for k in loads if k not in SPEC_LOAD_FIELDS]
    if bad:
        raise err(f"loads.{bad[0]}", f"is not a load field{did_you_mean(bad[0], SPEC_LOAD_FIELDS)}; "
                                     f"valid: {', '.join(SPEC_LOAD_FIELDS)}")
    for key, default, unit in (("thickness", 0.1, "m"), ("unit_weight", 20.0, "kN/m3"), ("live_load", 0.0, "kN/m2"),
                               ("line_load", 0.0, "kN/m")):
        value = loads.get(key, default)
        if not _is_number(value):
            raise err(f"loads.{key}", f"must be a number ({unit}), got {_describe(value)}; write e.g. "
                                      f"{key} = {default}")
        if not math.isfinite(value) or value < 0:
            raise err(f"loads.{key}", f"must be a finite non-negative number ({unit}), got {value!r}")
        loads[key] = float(value)
    pl = loads.setdefault("point_loads", [])
    if not isinstance(pl, list):
        raise err("loads.point_loads", f"must be a list of {{vertex = i, fz = F}} or {{near = [x, y, z], fz = F}} "
                                       f"tables, got {_describe(pl)}")
    for k, entry in enumerate(pl):
        name = f"loads.point_loads[{k}]"
        if not isinstance(entry, dict):
            raise err(name, f"must be a table {{vertex = i, fz = F}} or {{near = [x, y, z], fz = F}}, "
                            f"got {_describe(entry)}")
        extra = [x for x in entry if x not in ("vertex", "near", "fz")]
        if extra:
            raise err(f"{name}.{extra[0]}", "is not a point-load field; valid: vertex or near, and fz")
        if ("vertex" in entry) == ("near" in entry):
            raise err(name, "needs exactly one of 'vertex' (a 0-based index) or 'near' ([x, y, z])")
        if "vertex" in entry:
            vi = entry["vertex"]
            if not isinstance(vi, int) or isinstance(vi, bool) or vi < 0:
                raise err(f"{name}.vertex", f"must be a non-negative integer index, got {_describe(vi)}")
        else:
            p = entry["near"]
            if not (isinstance(p, list) and len(p) == 3 and all(_is_number(c) for c in p)):
                raise err(f"{name}.near", f"must be a point [x, y, z] of three numbers, got {_describe(p)}")
        if "fz" not in entry:
            raise err(f"{name}.fz", "is missing: give the load in kN, positive downward")
        fz = entry["fz"]
        if not _is_number(fz) or not math.isfinite(fz) or fz < 0:
            raise err(f"{name}.fz", f"must be a finite non-negative number (kN, positive downward as in "
                                    f"CONTRACT.md), got {_describe(fz)}")
    # noise
    for key in ("noise", "plan_noise"):
        table = spec.get(key)
        if table is None:
            spec[key] = None
            continue
        if not isinstance(table, dict):
            raise err(key, f"must be a table {{amplitude = a, seed = s}}, got {_describe(table)}")
        extra = [x for x in table if x not in _NOISE_FIELDS]
        if extra:
            raise err(f"{key}.{extra[0]}", f"is not a noise field; valid: {', '.join(_NOISE_FIELDS)}")
        amp = table.get("amplitude")
        if not _is_number(amp) or not math.isfinite(amp) or amp < 0:
            raise err(f"{key}.amplitude", f"must be a non-negative number (relative to the edge length), "
                                          f"got {_describe(amp)}")
        if key == "plan_noise" and amp >= PLAN_NOISE_MAX:
            raise err(f"{key}.amplitude", f"must be below {PLAN_NOISE_MAX} (larger plan moves can flip faces), "
                                          f"got {amp!r}")
        seed = table.get("seed", 0)
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            raise err(f"{key}.seed", f"must be a non-negative integer, got {_describe(seed)}")
        spec[key] = {"amplitude": float(amp), "seed": seed}
    return spec


# ================================================================================================ public API
def list_structures() -> list[StructureInfo]:
    """The catalogue, sorted by name (each spec is read and validated; a broken spec raises SpecError)."""
    out = []
    for name, entry in sorted(_catalogue_entries().items()):
        spec = read_spec(entry, where=f"catalogue spec {entry.name}")
        out.append(StructureInfo(name=spec["name"], description=spec["description"], tags=tuple(spec["tags"]),
                                 size=spec["size"], generator=spec["generator"], source=spec["source"]))
    return out


def _locate(name_or_path):
    """Return (source, where, base_dir, is_catalogue) for a catalogue name or a spec path."""
    if isinstance(name_or_path, os.PathLike) or (isinstance(name_or_path, str) and (
            name_or_path.lower().endswith(".toml") or os.sep in name_or_path or "/" in name_or_path)):
        path = Path(name_or_path).expanduser()
        if path.is_dir():
            raise SpecError(f"{path}: is a directory, not a spec or mesh file; give the file inside it (a .toml "
                            f"spec, a mesh file) or a catalogue name")
        if not path.is_file():
            what = "not a regular file" if path.exists() else "no such spec file"
            raise SpecError(f"{path}: {what}; give an existing .toml spec or a catalogue name "
                            f"({', '.join(sorted(_catalogue_entries()))})")
        return path, str(path), path.parent, False
    if not isinstance(name_or_path, str):
        raise SpecError(f"a structure is named by a catalogue name or a spec path, got {_describe(name_or_path)}")
    entries = _catalogue_entries()
    if name_or_path not in entries:
        raise SpecError(f"unknown structure '{name_or_path}'{did_you_mean(name_or_path, entries)}; the catalogue has "
                        f"{', '.join(sorted(entries))} (or give the path of a .toml spec)")
    entry = entries[name_or_path]
    base = Path(str(entry)).parent if Path(str(entry)).exists() else None
    return entry, f"catalogue spec {entry.name}", base, True


def _local_edge_scale(mesh: PolygonMesh) -> np.ndarray:
    """(n,) mean length of the edges at each vertex (m; 0 for unreferenced vertices)."""
    e = mesh.edges
    lengths = mesh.edge_lengths()
    total = np.bincount(e.ravel(), weights=np.repeat(lengths, 2), minlength=mesh.n_vertices)
    deg = np.maximum(mesh.vertex_degree, 1)
    return total / deg


def load_structure(name_or_path, size: int | None = None) -> Structure:
    """Generate a catalogue structure (or one from a spec file) at a given size.

    Parameters
    ----------
    name_or_path : str or path-like
        A catalogue name (see :func:`list_structures`) or the path of a ``.toml`` spec.
    size : int, optional
        Target vertex count (default: the spec's ``size``); the generated mesh comes close to it (exactly for
        the arch, within a few percent for most grids).

    Returns
    -------
    Structure

    Raises
    ------
    SpecError
        Unknown structure, unreadable or invalid spec, bad generator parameter, a point load on a vertex out of
        range (the message names the file and field).
    OptionError
        ``size`` not an integer >= 10.
    SupportError, MeshError
        The support rule or the generated mesh is invalid (named with the spec).
    """
    source, where, base_dir, is_catalogue = _locate(name_or_path)
    spec = read_spec(source, where=where)
    if is_catalogue and spec["name"] != name_or_path:
        raise SpecError(f"{where}: field 'name' is {spec['name']!r} but the file is {name_or_path}.toml; the "
                        f"catalogue name must equal the file name")
    if size is None:
        size = spec["size"]
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < MIN_SIZE:
        raise OptionError(f"size must be an integer vertex count >= {MIN_SIZE}, got {size!r}")
    size = int(size)
    check_size_fits(size)
    try:
        vertices, faces, lines = generate(spec["generator"], size, **spec["parameters"])
    except SpecError as exc:
        raise SpecError(f"{where}: {exc}") from None
    try:
        mesh = PolygonMesh.from_faces(vertices, faces, lines)
    except MeshError as exc:
        raise MeshError(f"{where}: generator '{spec['generator']}' made an invalid mesh: {exc}") from None
    n = mesh.n_vertices
    rule = spec["supports"]
    rule_text = rule if isinstance(rule, str) else ",".join(str(i) for i in rule)
    try:
        supports = resolve_supports(mesh, rule_text, base_dir=base_dir)
    except OptionError as exc:
        raise SpecError(f"{where}: field 'supports' = {rule_text!r}: {exc}") from None
    except SupportError as exc:
        raise SupportError(f"{where}: field 'supports' = {rule_text!r} at size {size}: {exc}") from None
    fixed = np.zeros(n, dtype=bool)
    fixed[supports] = True
    loads = spec["loads"]
    point = np.zeros(n)
    ref = mesh.referenced
    for k, entry in enumerate(loads["point_loads"]):
        if "vertex" in entry:
            vi = entry["vertex"]
            if vi >= n:
                raise SpecError(f"{where}: field 'loads.point_loads[{k}].vertex' = {vi} is out of range: the mesh "
                                f"at size {size} has vertices 0..{n - 1}; use 'near = [x, y, z]' for a "
                                f"size-independent load")
        else:
            near = np.asarray(entry["near"], dtype=np.float64)
            d = np.linalg.norm(mesh.vertices - near, axis=1)
            d[~ref] = np.inf
            vi = int(np.argmin(d))
            # a point off the mesh (a typo, or millimetres) loaded the nearest vertex however far away: refused
            # beyond one edge length outside the bounding box, as assess refuses such a point:X,Y:P
            lo, hi = mesh.bounding_box
            margin = float(mesh.edge_lengths().max()) if mesh.n_edges else 0.0
            if np.any(near < lo - margin) or np.any(near > hi + margin):
                given = ", ".join(f"{c:g}" for c in near)
                raise SpecError(f"{where}: field 'loads.point_loads[{k}].near' = [{given}] lies off the mesh, which "
                                f"spans x {lo[0]:.6g}..{hi[0]:.6g}, y {lo[1]:.6g}..{hi[1]:.6g}, z {lo[2]:.6g}.."
                                f"{hi[2]:.6g} m (its nearest vertex, {vi}, is {d[vi]:.3g} m away); give a point on "
                                f"the structure")
        point[vi] += float(entry["fz"])
    # noise: free vertices only, unperturbed geometry for rules and loads above
    v = mesh.vertices.copy()
    moved = False
    if spec["noise"] and spec["noise"]["amplitude"] > 0:
        rng = np.random.default_rng(spec["noise"]["seed"])
        h = _local_edge_scale(mesh)
        step = rng.uniform(-1.0, 1.0, size=(n, 3)) * (spec["noise"]["amplitude"] * h)[:, None]
        v[~fixed] += step[~fixed]
        moved = True
    if spec["plan_noise"] and spec["plan_noise"]["amplitude"] > 0:
        rng = np.random.default_rng(spec["plan_noise"]["seed"])
        h = _local_edge_scale(mesh)
        step = rng.uniform(-1.0, 1.0, size=(n, 2)) * (spec["plan_noise"]["amplitude"] * h)[:, None]
        interior = ~fixed & ~mesh.boundary_vertex_mask
        v[interior, :2] += step[interior]
        moved = True
    scale = UNIT_SCALE[spec["units"]]
    if moved or scale != 1.0:
        mesh = mesh.with_vertices(v * scale)
        if mesh.n_faces:
            areas = mesh.face_plan_areas()
            if np.any(areas <= 0):
                t = int(np.flatnonzero(areas <= 0)[0])
                raise SpecError(f"{where}: the noise flipped face {t} in plan; lower 'noise.amplitude' or "
                                f"'plan_noise.amplitude'")
    line_load = loads["line_load"]
    if line_load > 0:
        line_edges = mesh.edges[mesh.edge_face_count == 0]
        if not line_edges.size:      # it was ignored without a word
            raise SpecError(f"{where}: field 'loads.line_load' = {line_load:g} kN/m acts on face-less line edges "
                            f"(arches, cable nets), and this mesh has none; for a load on the faces give "
                            f"'loads.live_load' (kN/m2 of plan)")
        if line_edges.size:
            d = mesh.vertices[line_edges[:, 1], :2] - mesh.vertices[line_edges[:, 0], :2]
            share = 0.5 * line_load * np.linalg.norm(d, axis=1)
            point += np.bincount(line_edges.ravel(), weights=np.repeat(share, 2), minlength=n)
    supports = supports.copy()
    supports.setflags(write=False)
    point.setflags(write=False)
    return Structure(name=spec["name"], mesh=mesh, supports=supports, supports_rule=rule_text,
                     thickness=loads["thickness"], unit_weight=loads["unit_weight"], live_load=loads["live_load"],
                     point_loads=point, units=spec["units"], description=spec["description"],
                     source=spec["source"], tags=tuple(spec["tags"]), spec=spec, size_requested=size,
                     generator=spec["generator"], line_load=line_load, path=str(source))


def names_a_mesh_file(source) -> bool:
    """True when a command's input is to be read as a mesh file: it has a suffix other than ``.toml`` (an unknown
    one is :func:`formfind.formats.read_mesh_file`'s error naming the suffixes it reads, or meshio's format), or
    it is an existing file without one; otherwise it is a catalogue name or a spec."""
    source = Path(source)
    return source.suffix.lower() != ".toml" and bool(source.suffix or source.is_file())


def check_input_options(source, size: int | None = None, units: str | None = None, up: str | None = None) -> bool:
    """Refuse a command's ``--size``, ``--units`` or ``--up`` where its input gives them no meaning; True for a
    mesh file.

    ``--size`` sets the vertex count of a catalogue structure or spec ``.toml`` (its generated mesh): a mesh file
    is used as it is. ``--units`` is the unit of a mesh file's lengths (``None``: not given, metres): a catalogue
    structure or spec is generated in metres from numbers in its own ``units`` field. Ignoring either would solve
    another structure than the one asked for.

    Raises
    ------
    OptionError
        Naming the option, the input and the fix.
    """
    from .errors import OptionError
    is_file = names_a_mesh_file(source)
    if is_file and size is not None:
        raise OptionError(f"--size {size} sets the vertex count of a catalogue structure or spec .toml, but "
                          f"{source} is a mesh file, used as it is: drop --size (remesh the file to change its "
                          f"vertex count)")
    if not is_file and units is not None:
        raise OptionError(f"--units {units} is the unit of a mesh file's lengths, but {source} is a catalogue "
                          f"structure or spec, generated in metres (a spec's numbers are in its own `units` field): "
                          f"drop --units")
    if not is_file and up is not None:
        raise OptionError(f"--up {up} is the up axis of a mesh file, but {source} is a catalogue structure or spec, "
                          f"generated z up: drop --up")
    return is_file


def input_mesh(source, size: int | None = None, units: str | None = None, up: str | None = None) -> PolygonMesh:
    """:func:`input_mesh_and_marks` without the marks."""
    return input_mesh_and_marks(source, size=size, units=units, up=up)[0]


def input_mesh_and_marks(source, size: int | None = None, units: str | None = None,
                         up: str | None = None) -> tuple[PolygonMesh, np.ndarray | None]:
    """The mesh of a command's input (``formfind perfect`` / ``param``): a mesh file in any format
    :mod:`formfind.formats` reads (its lengths in ``units``; ``None``: metres, ``--units``' default in
    CONTRACT.md, with a warning where the file declares another unit),
    or a catalogue name or spec ``.toml`` (its generated mesh at ``size``; positions and faces, not its supports
    or loads). ``up``: the file's up axis (:func:`formfind.formats.read_mesh_file`). A ``size`` with a mesh file,
    or ``units`` or ``up`` with a catalogue name raise :class:`OptionError` (:func:`check_input_options`).

    Returns ``(mesh, marked)``: ``marked`` (s,) int64 are the vertices a mesh file marks as supported (``.sss``
    pinned, COMPAS ``is_support``/``is_fixed``, a formfind ``.vtp``'s ``fixed``), None for a catalogue name or
    spec and for a file that marks none."""
    if check_input_options(source, size, units, up):
        from .formats import read_mesh_file
        read = read_mesh_file(source, units=units or "m", up=up)
        return read.mesh, read.supports
    return load_structure(source, size=size).mesh, None
