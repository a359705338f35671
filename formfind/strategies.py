"""Hypothesis strategies for random valid thrust-network inputs (property-based tests of issue 8).

Test helpers, not part of the solver: importing this module imports :mod:`hypothesis` (a test dependency,
``pip install formfind[test]``); ``import formfind`` never does.

What they generate (all small: at most ``max_vertices`` vertices, 60 by default):

* :func:`polygon_meshes` — a perturbed ``nx x ny`` grid of quads on a rectangle (SI units, m) in which

  - a few interior quads are removed (holes; pairwise vertex-disjoint and away from the outer boundary, so no
    vertex is pinched and no vertex is left without a face),
  - random disjoint pairs of neighbouring quads are merged into hexagons (polygon faces of degree 6, with the
    two ends of the removed edge kept as straight corners),
  - heights come from a smooth random function: ``z = rise * b(x, y) + sum_k a_k sin(...)`` with ``b`` the
    bilinear bump ``16 u (1 - u) v (1 - v)`` that vanishes on the outer boundary, small low-frequency
    sine terms, or ``z = 0`` (a planar form diagram) when ``planar`` is drawn.

  Faces are counter-clockwise seen from above, so every mesh passes :meth:`PolygonMesh.validate` without a
  warning.
* :func:`support_sets` — the outer boundary loop (whole, or with a contiguous run inside one side left free: a
  free edge) plus 0-3 random interior columns (supported interior vertices that are not on a hole; in
  :func:`thrust_cases` a column is lowered to the ground, the supports' level).
* :func:`load_cases` — thickness, unit weight, live load and random non-negative point loads.
* :func:`thrust_cases` — a :class:`ThrustCase` (network + ``rise`` for planar input) combining the three; free
  edges only for meshes in space (see :func:`thrust_cases`), half of them lifted into a sine arch of 10-30 % of
  their span (an opening's edge), half left nearly straight between their supports (force densities of 1e6 to
  1e13 times the median, or no finite equilibrium: the honesty cases).

Examples
--------
>>> from hypothesis import given, settings
>>> from formfind.strategies import thrust_cases
>>> @settings(max_examples=2, deadline=None)
... @given(thrust_cases())
... def check(case):
...     assert case.network.mesh.n_vertices <= 60
>>> check()
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from hypothesis import strategies as st

from .loads import LoadCase
from .mesh import PolygonMesh
from .thrust import ThrustNetwork

__all__ = ["GridMesh", "ThrustCase", "grid_meshes", "polygon_meshes", "support_sets", "load_cases",
           "thrust_cases", "permute_network", "rigid_motion_network"]


@dataclass(frozen=True)
class GridMesh:
    """A generated mesh and what the generator knows about it.

    Attributes
    ----------
    mesh : PolygonMesh
    outer : (b,) int64 the outer boundary loop (counter-clockwise), starting at a corner.
    corners : positions in ``outer`` of the four corners of the rectangle.
    interior : (k,) int64 vertices on no boundary (neither outer nor a hole): candidates for columns.
    planar : bool, all z = 0.
    holes, merged : number of removed and merged faces.
    """

    mesh: PolygonMesh
    outer: np.ndarray
    corners: tuple
    interior: np.ndarray
    planar: bool
    holes: int
    merged: int


@dataclass(frozen=True)
class ThrustCase:
    """A random thrust problem: ``network`` and the ``rise`` (m) a planar input needs (``None`` in space)."""

    network: ThrustNetwork
    rise: float | None
    info: GridMesh

    def solve_kwargs(self) -> dict:
        return {} if self.rise is None else {"rise": self.rise}


def _grid(nx: int, ny: int, lx: float, ly: float):
    """Vertices (nx*ny, 2) of a regular grid and the index function (i, j) -> vertex."""
    xs, ys = np.meshgrid(np.linspace(0.0, lx, nx), np.linspace(0.0, ly, ny), indexing="ij")
    return np.column_stack([xs.ravel(), ys.ravel()]), (lambda i, j: i * ny + j)


@st.composite
def grid_meshes(draw, max_vertices: int = 60, planar: bool | None = None, holes: bool = True,
                merges: bool = True) -> GridMesh:
    """Random valid polygon mesh from a perturbed grid (see the module docstring)."""
    nx = draw(st.integers(3, 8))
    ny_max = max(3, min(8, max_vertices // nx))
    ny = draw(st.integers(3, ny_max))
    lx = draw(st.floats(2.0, 12.0))
    ly = draw(st.floats(2.0, 12.0))
    seed = draw(st.integers(0, 2 ** 32 - 1))
    rng = np.random.default_rng(seed)
    xy, vid = _grid(nx, ny, lx, ly)
    hx, hy = lx / (nx - 1), ly / (ny - 1)
    # quads (i, j): counter-clockwise seen from above
    quads = {(i, j): [vid(i, j), vid(i + 1, j), vid(i + 1, j + 1), vid(i, j + 1)]
             for i in range(nx - 1) for j in range(ny - 1)}
    # holes: interior quads (no vertex on the outer boundary), pairwise vertex-disjoint
    removed: set = set()
    if holes:
        n_holes = draw(st.integers(0, 2))
        cands = [(i, j) for (i, j) in quads if 1 <= i <= nx - 3 and 1 <= j <= ny - 3]
        rng.shuffle(cands)
        used_v: set = set()
        for q in cands:
            if len(removed) >= n_holes:
                break
            vs = set(quads[q])
            # keep a ring of faces between holes: no shared vertex and no shared neighbour vertex
            i, j = q
            ring = {vid(a, b) for a in range(i - 1, i + 3) for b in range(j - 1, j + 3) if 0 <= a < nx and 0 <= b < ny}
            if ring & used_v:
                continue
            removed.add(q)
            used_v |= vs
    faces_q = {q: f for q, f in quads.items() if q not in removed}
    # merges: disjoint pairs of horizontally / vertically adjacent remaining quads -> hexagons
    merged_faces = []
    taken: set = set()
    if merges:
        n_merge = draw(st.integers(0, max(0, len(faces_q) // 4)))
        keys = list(faces_q)
        rng.shuffle(keys)
        for q in keys:
            if len(merged_faces) >= n_merge:
                break
            if q in taken:
                continue
            i, j = q
            for nb, horizontal in (((i + 1, j), True), ((i, j + 1), False)):
                if nb in faces_q and nb not in taken:
                    a, b = faces_q[q], faces_q[nb]
                    if horizontal:   # shared edge (i+1, j)-(i+1, j+1): a = [p0 p1 p2 p3], b = [p1 q1 q2 p2]
                        hexagon = [a[0], a[1], b[1], b[2], a[2], a[3]]
                    else:            # shared edge (i, j+1)-(i+1, j+1): b = [p3 p2 q2 q3]
                        hexagon = [a[0], a[1], a[2], b[2], b[3], a[3]]
                    merged_faces.append(hexagon)
                    taken |= {q, nb}
                    break
    faces = [f for q, f in faces_q.items() if q not in taken] + merged_faces
    # plan perturbation of the vertices not on the outer boundary (at most 20 % of the spacing: no flips)
    on_outer = np.zeros(nx * ny, dtype=bool)
    for i in range(nx):
        on_outer[[vid(i, 0), vid(i, ny - 1)]] = True
    for j in range(ny):
        on_outer[[vid(0, j), vid(nx - 1, j)]] = True
    amp = draw(st.floats(0.0, 0.2))
    xy = xy.copy()
    xy[~on_outer] += rng.uniform(-amp, amp, size=(int((~on_outer).sum()), 2)) * [hx, hy]
    is_planar = draw(st.booleans()) if planar is None else bool(planar)
    if is_planar:
        z = np.zeros(len(xy))
    else:
        u, v = xy[:, 0] / lx, xy[:, 1] / ly
        rise = draw(st.floats(0.15, 0.6)) * min(lx, ly)
        z = rise * 16.0 * u * (1 - u) * v * (1 - v)
        for _ in range(draw(st.integers(0, 2))):
            kx, ky = rng.integers(1, 3, size=2)
            a = rng.uniform(-0.08, 0.08) * rise
            z = z + a * np.sin(np.pi * kx * u) * np.sin(np.pi * ky * v)
    V = np.column_stack([xy, z])
    mesh = PolygonMesh.from_faces(V, faces)
    outer_loop = [vid(i, 0) for i in range(nx)] + [vid(nx - 1, j) for j in range(1, ny)] + \
                 [vid(i, ny - 1) for i in range(nx - 2, -1, -1)] + [vid(0, j) for j in range(ny - 2, 0, -1)]
    interior = np.flatnonzero(~mesh.boundary_vertex_mask & mesh.referenced)
    corners = (0, nx - 1, nx + ny - 2, 2 * nx + ny - 3)
    return GridMesh(mesh=mesh, outer=np.asarray(outer_loop, dtype=np.int64), corners=corners,
                    interior=interior.astype(np.int64),
                    planar=is_planar, holes=len(removed), merged=len(merged_faces))


@st.composite
def polygon_meshes(draw, max_vertices: int = 60, planar: bool | None = None) -> PolygonMesh:
    """Random valid polygon mesh (planar or spatial, with holes and hexagons); see :func:`grid_meshes`."""
    return draw(grid_meshes(max_vertices=max_vertices, planar=planar)).mesh


@st.composite
def support_sets(draw, grid: GridMesh, free_edges: bool = True, max_columns: int = 3) -> np.ndarray:
    """(s,) int64 supports: the outer loop (optionally less a contiguous free run) plus interior columns."""
    outer = grid.outer
    b = len(outer)
    keep = np.ones(b, dtype=bool)
    if free_edges and draw(st.booleans()):
        # a free edge: a contiguous run inside one side of the rectangle (corners stay supported; a free corner
        # between two supports cannot stand in compression and collapses onto the chord)
        corners = np.asarray(grid.corners, dtype=np.int64)
        side = draw(st.integers(0, 3))
        lo, hi = int(corners[side]) + 1, int(corners[(side + 1) % 4]) if side < 3 else b
        if hi - lo >= 1:
            start = draw(st.integers(lo, hi - 1))
            stop = draw(st.integers(start + 1, hi))
            keep[start:stop] = False
    cols = []
    if len(grid.interior) and max_columns:
        k = draw(st.integers(0, min(max_columns, len(grid.interior) - 1)))
        if k:
            cols = draw(st.lists(st.sampled_from(grid.interior.tolist()), min_size=k, max_size=k, unique=True))
    return np.unique(np.concatenate([outer[keep], np.asarray(cols, dtype=np.int64)])).astype(np.int64)


@st.composite
def load_cases(draw, n_vertices: int) -> LoadCase:
    """Random :class:`LoadCase`: thickness 0.05-0.3 m, unit weight 10-25 kN/m³, live load, point loads >= 0."""
    thickness = draw(st.floats(0.05, 0.3))
    unit_weight = draw(st.floats(10.0, 25.0))
    live = draw(st.sampled_from([0.0, 0.5, 2.0]))
    point = None
    if draw(st.booleans()):
        seed = draw(st.integers(0, 2 ** 32 - 1))
        rng = np.random.default_rng(seed)
        point = np.where(rng.random(n_vertices) < 0.2, rng.uniform(0.0, 5.0, n_vertices), 0.0)
    return LoadCase(thickness=thickness, unit_weight=unit_weight, live_load=live, point_loads=point)


@st.composite
def thrust_cases(draw, max_vertices: int = 60, planar: bool | None = None, free_edges: bool = True,
                 max_columns: int = 3) -> ThrustCase:
    """A random :class:`ThrustCase`: mesh, supports, loads and (planar input) a rise of 10-40 % of the span."""
    grid = draw(grid_meshes(max_vertices=max_vertices, planar=planar))
    # a planar form diagram keeps its free boundary vertices on the straight side (the plan solve cannot curve
    # them inward), where they need unbounded force densities to carry a load: free edges only in space
    supports = draw(support_sets(grid, free_edges=free_edges and not grid.planar, max_columns=max_columns))
    columns = np.setdiff1d(supports, grid.outer)
    if columns.size and not grid.planar:
        # a column stands on the ground (the supports' level) and the vault springs from it: with the column
        # at the surface's own height the free vertices around it would hang below the support-driven surface
        # (tension), which form_find rightly refuses
        V = grid.mesh.vertices.copy()
        V[columns, 2] = float(V[grid.outer, 2].min())
        grid = replace(grid, mesh=grid.mesh.with_vertices(V))
    free_run = np.flatnonzero(~np.isin(grid.outer, supports))   # positions in the loop, one contiguous run
    if free_run.size and draw(st.booleans()):
        # an arched free edge (the edge of an opening or a barrel's end arch): lift the run by a sine arch of
        # 10-30 % of its span over the chord between its two supported ends. Left straight (the other half of the
        # draws) it needs force densities of 1e6-1e13 times the median (or none finite exist): the honesty cases
        V = grid.mesh.vertices.copy()
        ends = grid.outer[[free_run[0] - 1, (free_run[-1] + 1) % len(grid.outer)]]
        span = float(np.linalg.norm(V[ends[1], :2] - V[ends[0], :2]))
        s = (np.arange(1, free_run.size + 1)) / (free_run.size + 1.0)
        V[grid.outer[free_run], 2] += draw(st.floats(0.1, 0.3)) * span * np.sin(np.pi * s)
        grid = replace(grid, mesh=grid.mesh.with_vertices(V))
    loads = draw(load_cases(grid.mesh.n_vertices))
    rise = None
    if grid.planar:
        span = float(np.ptp(grid.mesh.vertices[:, :2], axis=0).min())
        rise = draw(st.floats(0.1, 0.4)) * span
    return ThrustCase(network=ThrustNetwork(grid.mesh, supports, loads, name="hypothesis"), rise=rise, info=grid)


# ------------------------------------------------------------------------------------------------ transforms
def permute_network(network: ThrustNetwork, perm: np.ndarray) -> ThrustNetwork:
    """The same network with vertex ``k`` renamed ``perm[k]`` (faces, lines, supports and point loads follow).

    ``perm`` is a permutation of ``range(n)``; new vertex ``perm[k]`` sits where old vertex ``k`` sat.
    """
    mesh = network.mesh
    perm = np.asarray(perm, dtype=np.int64)
    V = np.empty_like(mesh.vertices)
    V[perm] = mesh.vertices
    faces = [perm[f] for f in mesh.faces]
    lines = perm[mesh.lines] if len(mesh.lines) else None
    new_mesh = PolygonMesh.from_faces(V, faces, lines)
    case = network.loads
    if case.point_loads is not None:
        pl = np.empty(mesh.n_vertices)
        pl[perm] = np.asarray(case.point_loads)
        case = replace(case, point_loads=pl)
    t = np.asarray(case.thickness)
    if t.ndim:
        tt = np.empty(mesh.n_vertices)
        tt[perm] = t
        case = replace(case, thickness=tt)
    return ThrustNetwork(new_mesh, perm[network.supports], case, name=network.name)


def rigid_motion_network(network: ThrustNetwork, angle: float, shift) -> ThrustNetwork:
    """The network rotated by ``angle`` (rad) about the vertical axis and translated by ``shift`` (3,) m."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    V = network.mesh.vertices @ R.T + np.asarray(shift, dtype=np.float64)
    return ThrustNetwork(network.mesh.with_vertices(V), network.supports, network.loads, name=network.name)
