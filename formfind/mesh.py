"""Polygon meshes: faces of any degree, edges, boundary loops, components, validation.

Conventions (used across formfind):

* vertices: ``(n, 3)`` float64 array, SI units (m), z up;
* faces: offsets + indices (``face_offsets`` ``(f + 1,)`` int64 and ``face_indices`` ``(k,)`` int64), so face ``t``
  is ``face_indices[face_offsets[t]:face_offsets[t + 1]]``; faces are never triangulated;
* edges: canonical ``(i, j)`` with ``i < j``, sorted lexicographically, ``(m, 2)`` int64; every per-edge array in
  formfind uses this order;
* lines: extra edges without faces (arches, cable nets), ``(l, 2)`` int64.

Validation lives here (:meth:`PolygonMesh.validate`) and raises :class:`~formfind.errors.MeshError` naming the
offending vertex, face or edge.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from functools import cached_property
from typing import Iterable, Sequence

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .errors import FormfindWarning, MeshError

__all__ = ["PolygonMesh", "as_index_array", "check_mesh", "describe_values", "faces_to_offsets",
           "local_frame_origin", "weld_points"]

MAX_COORDINATE = 1e100  # beyond this, squared lengths and areas overflow float64
T_JUNCTION_REL = 0.1   # a boundary vertex this share of an edge's length from it, inside it, is a T-junction
ZERO_AREA_REL = 1e-9  # a face whose vector area is at most this share of its squared perimeter has no area
WELD_REL = 1e-9        # vertices within this share of the bounding-box diagonal are at one point (as formats welds)
LOCAL_FRAME_AT = 10.0   # a mesh whose bounding-box centre lies farther than this many diagonals from the origin
                        # (site coordinates: Swiss LV95 x = 2.6e6 m, UTM northings ~5e6 m) is solved in a frame at
                        # its centre (local_frame_origin): at 2.6e6 m the 400-vertex cross vault took 469
                        # iterations instead of 34 and its force densities came out 1e-4 off (eq. 4's right-hand
                        # side carries the fixed vertices' absolute coordinates)


# cached properties that depend on the faces and lines alone, which with_vertices hands on (not the bounding box,
# nor the boundary loops, which are ordered by their plan areas)
_COMBINATORIAL_CACHES = ("face_degrees", "faces", "halfedge_face", "halfedges", "_edge_table", "edges",
                         "halfedge_edge", "line_edge", "edge_face_count", "edge_faces", "face_edge_matrix",
                         "boundary_edge_mask", "vertex_degree", "referenced", "boundary_vertex_mask",
                         "component_labels", "n_parts")

_KIND_NAMES = {"U": "text", "S": "text", "b": "booleans", "c": "complex numbers", "O": "objects",
               "M": "dates", "m": "time spans", "V": "records"}


def describe_values(a: np.ndarray) -> str:
    """``"text such as '0.1'"``: what an array that should hold numbers holds instead (for error messages)."""
    first = a.ravel()[0] if a.size else None
    if isinstance(first, np.generic):
        first = first.item()
    if a.dtype.kind == "O" and a.ndim == 0 and not isinstance(first, str):
        # an object numpy wrapped whole (None, a set, a dict; .item() of it was an AttributeError): its own type
        return "None" if first is None else f"{type(first).__name__} {first!r}"[:120]
    return f"{_KIND_NAMES.get(a.dtype.kind, str(a.dtype))} such as {first!r}"


def as_index_array(value, what: str, error=MeshError) -> np.ndarray:
    """``value`` as an int64 array of its shape: integers, or floats without a fraction (0.0, 3.0 from a JSON or
    CSV file); a fraction, a bool, a string or a ragged list is ``error`` naming ``what`` (a cast would truncate
    2.7 to the vertex 2 without a word, and read True as the vertex 1)."""
    try:
        a = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise error(f"{what} must be integer vertex indices ({exc})") from None
    if a.dtype.kind in "iu":
        return a.astype(np.int64, copy=False)
    if a.dtype.kind == "f":
        flat = a.ravel()
        bad = ~np.isfinite(flat) | (flat != np.round(flat))
        if bad.any():
            raise error(f"{what} must be integer vertex indices, got {flat[np.flatnonzero(bad)[0]].item()!r}; "
                        f"indices are 0-based whole numbers")
        return a.astype(np.int64)
    if a.size == 0:
        return np.zeros(a.shape, dtype=np.int64)
    raise error(f"{what} must be integer vertex indices, got {describe_values(a)}")


def check_mesh(mesh, what: str = "mesh") -> None:
    """MeshError unless ``mesh`` is a :class:`PolygonMesh` (``None`` or a raw array would fail deep inside)."""
    if not isinstance(mesh, PolygonMesh):
        if isinstance(getattr(mesh, "mesh", None), PolygonMesh):   # a catalogue Structure, a ThrustNetwork
            holder = {"ThrustNetwork": "network", "Structure": "structure"}.get(type(mesh).__name__, "value")
            raise MeshError(f"{what} must be a PolygonMesh, not {type(mesh).__name__}: pass its mesh "
                            f"({holder}.mesh)")
        raise MeshError(f"{what} must be a PolygonMesh, not {type(mesh).__name__}: read one with "
                        f"formfind.read_mesh_file(path).mesh (every format formfind solve reads; a thrust network: "
                        f"ThrustNetwork.from_file(path)) or build it with PolygonMesh.from_faces(vertices, faces)")


def local_frame_origin(mesh: "PolygonMesh") -> np.ndarray | None:
    """``(3,)`` origin (m) of the frame a solve runs in, or None where the mesh lies near the origin already.

    Eq. 4 and eq. 12 depend on the vertices only through ``x_j - x_i``, but a solve with the fixed vertices on
    the right-hand side carries the absolute coordinates, and their float64 rounding (``|x| * 1.1e-16``) enters
    every iterate: far from the origin the update slows and the force densities lose digits. Each coordinate
    whose bounding-box centre lies more than :data:`LOCAL_FRAME_AT` diagonals from 0 is moved by that centre
    (the others by 0). Every vertex within the box is within a factor 2 of the centre, so ``x - origin`` is
    exact (Sterbenz) and ``(x - origin) + origin`` gives the fixed vertices back bit for bit.
    """
    low, high = mesh.bounding_box
    centre = 0.5 * (low + high)
    far = np.abs(centre) > LOCAL_FRAME_AT * max(mesh.bbox_diagonal, np.finfo(float).tiny)
    return np.where(far, centre, 0.0) if far.any() else None


def _plan_turn(vertices: np.ndarray, a: int, b: int, c: int) -> float:
    """Signed plan turning angle (rad, counter-clockwise positive) of the path a -> b -> c."""
    u = vertices[b, :2] - vertices[a, :2]
    v = vertices[c, :2] - vertices[b, :2]
    return float(np.arctan2(u[0] * v[1] - u[1] * v[0], u[0] * v[0] + u[1] * v[1]))


def weld_points(points: np.ndarray, rel: float = WELD_REL) -> tuple[np.ndarray, np.ndarray]:
    """Merge coincident points; return ``(unique (n, 3), inverse (k,))``, numbered by first appearance.

    Points are snapped to a grid of ``rel`` times the bounding-box diagonal for the comparison only; the returned
    coordinates are the first occurrence's, unchanged.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) == 0:
        return p, np.zeros(0, dtype=np.int64)
    diag = float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))
    tol = rel * diag if diag > 0 else 1.0
    key = np.round((p - p.min(axis=0)) / tol).astype(np.int64)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inv = inv.ravel()
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return p[first[order]], rank[inv].astype(np.int64)


def faces_to_offsets(faces) -> tuple[np.ndarray, np.ndarray]:
    """Convert faces given as a list of index sequences or an ``(f, d)`` array to offsets + indices.

    Returns
    -------
    offsets : (f + 1,) int64
    indices : (k,) int64
    """
    if faces is None:
        faces = ()
    if isinstance(faces, np.ndarray) and faces.ndim == 2:
        f, d = faces.shape
        return np.arange(0, f * d + 1, d, dtype=np.int64), as_index_array(faces, "faces").ravel()
    try:
        faces = list(faces)
        degrees = np.fromiter((len(face) for face in faces), dtype=np.int64, count=len(faces))
    except TypeError as exc:
        raise MeshError(f"faces must be a list of faces, each a sequence of vertex indices ({exc}); fix the face "
                        f"list") from None
    offsets = np.zeros(len(faces) + 1, dtype=np.int64)
    np.cumsum(degrees, out=offsets[1:])
    if len(faces) == 0:
        return offsets, np.zeros(0, dtype=np.int64)
    try:
        arrays = [np.asarray(face) for face in faces]
        indices = np.concatenate([a.ravel() for a in arrays])
    except (TypeError, ValueError) as exc:
        raise MeshError(f"faces must be sequences of integer vertex indices ({exc}); fix the face list") from None
    if indices.size != offsets[-1]:      # a face nested one level too deep ([[[0, 1, 2]]]) was flattened
        k = next(i for i, a in enumerate(arrays) if a.ndim != 1)
        raise MeshError(f"face {k} is not a flat sequence of vertex indices (shape {arrays[k].shape}); give each face "
                        f"as a list of indices, e.g. [0, 1, 2]")
    return offsets, as_index_array(indices, "faces")


@dataclass(frozen=True, eq=False)
class PolygonMesh:
    """A polygon mesh (faces of any degree) with optional face-less line edges.

    Parameters
    ----------
    vertices : (n, 3) float64
        Vertex positions (m). 2D input ``(n, 2)`` is padded with z = 0.
    face_offsets, face_indices : int64 arrays
        Faces as offsets + indices (see module docstring). Use :meth:`from_faces` to build from lists.
    lines : (l, 2) int64, optional
        Extra edges that belong to no face (edge-only networks such as arches and cable nets).

    Derived properties (computed once, cached): ``edges`` ``(m, 2)``, ``halfedge_edge``, ``edge_faces`` ``(m, 2)``,
    ``boundary_loops``, ``component_labels`` and more. Instances are immutable: arrays are read-only.
    """

    vertices: np.ndarray
    face_offsets: np.ndarray
    face_indices: np.ndarray | None = None       # None only to name from_faces for PolygonMesh(vertices, faces)
    lines: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    validation_warnings: tuple = ()

    def __post_init__(self):
        if self.face_indices is None:
            # PolygonMesh(V, faces), the call a scripter writes first, was Python's "missing 1 required positional
            # argument: 'face_indices'"
            raise MeshError("PolygonMesh(vertices, face_offsets, face_indices) takes the packed faces; build a mesh "
                            "from a list of faces with PolygonMesh.from_faces(vertices, faces)")
        try:
            v = np.asarray(self.vertices)
        except (TypeError, ValueError) as exc:
            raise MeshError(f"vertices must be an (n, 3) array of numbers ({exc}); pass x, y, z per vertex") from None
        if v.size and v.dtype.kind not in "iuf":
            raise MeshError(f"vertices must be numbers (m), got {describe_values(v)}; pass x, y, z per vertex")
        if v.ndim != 2 or v.shape[1] not in (2, 3):
            raise MeshError(f"vertices must be an (n, 3) array, got shape {v.shape}; pass x, y, z per vertex")
        if v.shape[1] == 2:
            v = np.column_stack([v, np.zeros(len(v))])
        v = np.array(v, dtype=np.float64, copy=True)
        off = np.array(as_index_array(self.face_offsets, "face_offsets"), copy=True).ravel()
        idx = np.array(as_index_array(self.face_indices, "face_indices"), copy=True).ravel()
        lines = np.array(as_index_array(self.lines, "lines"), copy=True)
        if lines.size % 2:
            raise MeshError(f"lines must be (l, 2) pairs of vertex indices, got shape {lines.shape}; give two "
                            f"vertices per line")
        lines = lines.reshape(-1, 2)
        for a in (v, off, idx, lines):
            a.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "face_offsets", off)
        object.__setattr__(self, "face_indices", idx)
        object.__setattr__(self, "lines", lines)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_faces(cls, vertices, faces: Iterable[Sequence[int]] | np.ndarray = (), lines=None,
                   validate: bool = True, fix_orientation: bool = True) -> "PolygonMesh":
        """Build a mesh from vertex positions and a list of faces (each a sequence of 0-based indices).

        Parameters
        ----------
        vertices : (n, 3) array_like
        faces : list of int sequences or (f, d) int array
        lines : (l, 2) array_like, optional
            Face-less edges.
        validate : bool
            Run :meth:`validate` (raises :class:`MeshError` on bad input).
        fix_orientation : bool
            Re-orient faces consistently (with a warning) when their orientation disagrees.

        Examples
        --------
        >>> m = PolygonMesh.from_faces([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2, 3]])
        >>> m.edges.tolist()
        [[0, 1], [0, 3], [1, 2], [2, 3]]
        """
        off, idx = faces_to_offsets(faces)
        mesh = cls(vertices, off, idx, np.zeros((0, 2), dtype=np.int64) if lines is None else lines)
        if validate:
            mesh = mesh.validate(fix_orientation=fix_orientation)
        return mesh

    def with_vertices(self, vertices) -> "PolygonMesh":
        """The same combinatorics with new positions ``(n, 3)``."""
        v = np.asarray(vertices, dtype=np.float64)
        if v.shape != self.vertices.shape:
            raise MeshError(f"new vertices have shape {v.shape}, expected {self.vertices.shape}")
        moved = PolygonMesh(v, self.face_offsets, self.face_indices, self.lines, self.validation_warnings)
        for name in _COMBINATORIAL_CACHES:      # computed once per combinatorics (the edge table: ~1 s at 1e6)
            if name in self.__dict__:
                moved.__dict__[name] = self.__dict__[name]
        return moved

    # ------------------------------------------------------------------ basic sizes
    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.face_offsets.shape[0] - 1)

    @property
    def n_edges(self) -> int:
        return int(self.edges.shape[0])

    def __repr__(self) -> str:
        """One line for scripts and notebooks (the dataclass default printed every coordinate): the sizes, the
        face degrees and the bounding box (m), e.g. ``<PolygonMesh: 196 vertices, 169 quads, 364 edges, 10 x 10 x
        0 m>``."""
        return f"<PolygonMesh: {self._size_text()}>"

    def _size_text(self) -> str:
        """``"196 vertices, 169 quads, 364 edges, 10 x 10 x 0 m"``: the counts of :meth:`__repr__`."""
        parts = [f"{self.n_vertices} vertices"]
        if self.n_faces:
            degrees = self.face_degrees
            low, high = int(degrees.min()), int(degrees.max())
            plural = "" if self.n_faces == 1 else "s"
            names = {3: "triangle", 4: "quad"}
            parts.append(f"{self.n_faces} {names[low]}{plural}" if low == high and low in names else
                         f"{self.n_faces} face{plural} ({low} sides)" if low == high else
                         f"{self.n_faces} faces ({low}-{high} sides)")
        if len(self.lines):
            parts.append(f"{len(self.lines)} line edges")
        parts.append(f"{self.n_edges} edges")
        if self.n_vertices:
            low, high = self.bounding_box
            parts.append(" x ".join(f"{extent:.4g}" for extent in high - low) + " m")
        return ", ".join(parts)

    @cached_property
    def face_degrees(self) -> np.ndarray:
        """(f,) int64 number of vertices of each face."""
        return np.diff(self.face_offsets)

    @cached_property
    def faces(self) -> list[np.ndarray]:
        """Faces as a list of int64 arrays (convenience; not for hot paths)."""
        return np.split(self.face_indices, self.face_offsets[1:-1]) if self.n_faces else []

    @cached_property
    def halfedge_face(self) -> np.ndarray:
        """(k,) int64 face of each face corner / half-edge."""
        return np.repeat(np.arange(self.n_faces, dtype=np.int64), self.face_degrees)

    @cached_property
    def halfedges(self) -> np.ndarray:
        """(k, 2) int64 directed half-edges ``(a, b)``: corner ``a`` of a face to the next corner ``b``."""
        idx = self.face_indices
        nxt = np.arange(1, idx.size + 1, dtype=np.int64)
        ends = self.face_offsets[1:] - 1
        nxt[ends] = self.face_offsets[:-1]
        return np.column_stack([idx, idx[nxt] if idx.size else idx])

    # ------------------------------------------------------------------ edges
    @cached_property
    def _edge_table(self):
        he = self.halfedges
        und = np.sort(he, axis=1) if he.size else he.reshape(0, 2)
        lines = np.sort(self.lines, axis=1)
        allpairs = np.vstack([und, lines])
        if allpairs.size == 0:
            return np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        n = max(int(self.vertices.shape[0]), int(allpairs.max()) + 1)
        keys, inverse = np.unique(allpairs[:, 0] * n + allpairs[:, 1], return_inverse=True)  # scalar keys: fast
        inverse = inverse.ravel()
        edges = np.column_stack([keys // n, keys % n])
        return edges.astype(np.int64), inverse[: len(und)], inverse[len(und):]

    @cached_property
    def edges(self) -> np.ndarray:
        """(m, 2) int64 canonical undirected edges ``i < j``, sorted lexicographically."""
        e = self._edge_table[0]
        e.setflags(write=False)
        return e

    @cached_property
    def halfedge_edge(self) -> np.ndarray:
        """(k,) int64 edge index of each half-edge."""
        return self._edge_table[1]

    @cached_property
    def line_edge(self) -> np.ndarray:
        """(l,) int64 edge index of each face-less line."""
        return self._edge_table[2]

    @cached_property
    def edge_face_count(self) -> np.ndarray:
        """(m,) int64 number of faces incident to each edge."""
        return np.bincount(self.halfedge_edge, minlength=self.n_edges).astype(np.int64)

    @cached_property
    def edge_faces(self) -> np.ndarray:
        """(m, 2) int64: the face holding half-edge ``i -> j`` and the face holding ``j -> i`` (-1 where none).

        For counter-clockwise faces seen from above, column 0 is the face on the left of ``i -> j``.
        """
        out = -np.ones((self.n_edges, 2), dtype=np.int64)
        he = self.halfedges
        if he.size:
            col = (he[:, 0] > he[:, 1]).astype(np.int64)  # 0 if half-edge runs i -> j (i < j)
            out[self.halfedge_edge, col] = self.halfedge_face
        return out

    @cached_property
    def face_edge_matrix(self) -> sp.csr_matrix:
        """(f, m) sparse incidence: +1 where the face runs the edge ``i -> j``, -1 where it runs ``j -> i``."""
        he = self.halfedges
        sign = np.where(he[:, 0] < he[:, 1], 1.0, -1.0) if he.size else np.zeros(0)
        return sp.csr_matrix((sign, (self.halfedge_face, self.halfedge_edge)), shape=(self.n_faces, self.n_edges))

    @cached_property
    def boundary_edge_mask(self) -> np.ndarray:
        """(m,) bool: edges with exactly one incident face."""
        return self.edge_face_count == 1

    @cached_property
    def vertex_degree(self) -> np.ndarray:
        """(n,) int64 number of edges at each vertex."""
        return np.bincount(self.edges.ravel(), minlength=self.n_vertices).astype(np.int64)

    @cached_property
    def referenced(self) -> np.ndarray:
        """(n,) bool: vertices used by at least one edge."""
        return self.vertex_degree > 0

    @cached_property
    def boundary_vertex_mask(self) -> np.ndarray:
        """(n,) bool: vertices on a boundary edge (and ends of face-less line chains: degree-1 vertices)."""
        mask = np.zeros(self.n_vertices, dtype=bool)
        mask[self.edges[self.boundary_edge_mask].ravel()] = True
        line_only = self.edge_face_count == 0
        if line_only.any():
            deg_lines = np.bincount(self.edges[line_only].ravel(), minlength=self.n_vertices)
            mask |= (deg_lines == 1) & (self.vertex_degree == 1)
        return mask

    @cached_property
    def boundary_loops(self) -> list[np.ndarray]:
        """Boundary loops as int64 vertex arrays, each following the faces' orientation (several: holes).

        Walks the boundary half-edges (those whose twin is missing). Where a loop touches another at a vertex (a
        pinch: a hole meeting a notch corner to corner, the ends of an unjoined T-junction seam), the walk turns
        there as far clockwise in plan as it can, hugging the empty side, so each opening is a loop of its own
        whatever the vertex numbering (the first half-edge in index order merged a hole into the outer loop in 86 of
        200 numberings of a grid with two faces missing corner to corner, and ``outer`` then held the hole too).
        Loops are ordered by decreasing plan (x, y) area, so ``boundary_loops[0]`` is the outer loop of a disc-like
        mesh.
        """
        he = self.halfedges
        if he.size == 0:
            return []
        bmask = self.boundary_edge_mask[self.halfedge_edge]
        bhe = he[bmask]
        if bhe.size == 0:
            return []
        nxt: dict[int, list[int]] = {}
        for a, b in bhe.tolist():
            nxt.setdefault(a, []).append(b)
        loops = []
        used: set[tuple[int, int]] = set()
        for a0, b0 in bhe.tolist():
            if (a0, b0) in used:
                continue
            loop = [a0]
            a, b = a0, b0
            used.add((a, b))
            while b != a0:
                loop.append(b)
                cands = [c for c in nxt.get(b, []) if (b, c) not in used]
                if not cands:
                    break
                if len(cands) > 1:
                    cands.sort(key=lambda c: _plan_turn(self.vertices, a, b, c))
                a, b = b, cands[0]
                used.add((a, b))
            loops.append(np.asarray(loop, dtype=np.int64))
        areas = [abs(_shoelace(self.vertices[lp, :2])) for lp in loops]
        order = np.argsort(-np.asarray(areas), kind="stable")
        return [loops[i] for i in order]

    @cached_property
    def component_labels(self) -> tuple[int, np.ndarray]:
        """(number of components, (n,) int labels) over the edge graph; unreferenced vertices are their own."""
        n = self.n_vertices
        e = self.edges
        adj = sp.csr_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
        return connected_components(adj, directed=False)

    @cached_property
    def n_parts(self) -> int:
        """Number of connected components with a referenced vertex (the parts of the structure; an unreferenced
        vertex is a component of its own in :attr:`component_labels` but no part)."""
        return int(len(np.unique(self.component_labels[1][self.referenced])))

    @cached_property
    def unwelded_pairs(self) -> np.ndarray:
        """(k, 2) int64 pairs ``(i, j)``, ``i < j``, of referenced vertices at one point (within 1e-9 of the
        bounding-box diagonal) that no edge joins: seams the mesh is not welded along, across which no force
        passes. Between connected parts (an exporter's unwelded faces, two halves joined but not welded) or
        within one (a seam welded at its ends only, which leaves a boundary loop of its own). Each vertex is
        paired with the first of its point's group. Searched only where the mesh has several parts or several
        boundary loops (empty otherwise)."""
        ref = np.flatnonzero(self.referenced)
        none = np.zeros((0, 2), dtype=np.int64)
        if len(ref) < 2 or (self.n_parts < 2 and len(self.boundary_loops) < 2):
            return none
        points, group = weld_points(self.vertices[ref])    # the weld's own grouping (its bounding box is ours)
        first = np.empty(len(points), dtype=np.int64)
        first[group[::-1]] = ref[::-1]                     # the smallest index of each point wins (written last)
        partner = first[group]
        pairs = np.column_stack([partner, ref])[partner != ref]
        if len(pairs) and len(self.edges):       # joined ones are a zero-length edge, another error
            n = self.n_vertices
            joined = np.isin(pairs[:, 0] * n + pairs[:, 1], self.edges[:, 0] * n + self.edges[:, 1])
            pairs = pairs[~joined]
        pairs.setflags(write=False)
        return pairs

    @cached_property
    def t_junctions(self) -> np.ndarray:
        """(k, 4) int64 rows ``(v, a, b, f)``: boundary vertex ``v`` lies on boundary edge ``(a, b)`` of face ``f``
        without being a corner of ``f``: a T-junction, where a finer row of faces meets a coarser one (or a patch
        meets another) and the faces are not joined, so no force passes across that seam. "On" is within
        ``T_JUNCTION_REL`` (10 %) of the edge's length of the segment (a vertex placed on the curved surface rather
        than on the straight edge is off it by the sagitta), and that far from both ends; and the vertices on one
        edge, in order, join its ends by boundary edges (the finer side's), so a thin hole beside an edge is not
        one. Rows are sorted by edge, then along it.

        Searched where the mesh has several boundary loops, a vertex on more than two boundary edges or several
        parts (a T-junction leaves one of these), and not where it is unwelded (:attr:`unwelded_pairs`, the repair
        that comes first). The repair: :meth:`split_t_junctions`."""
        none = np.zeros((0, 4), dtype=np.int64)
        bmask = self.boundary_edge_mask
        if not self.n_faces or np.count_nonzero(bmask) < 3:
            return none
        bedge_ids = np.flatnonzero(bmask)
        bedges = self.edges[bedge_ids]
        on_many = np.bincount(bedges.ravel(), minlength=self.n_vertices).max() > 2
        if not (on_many or self.n_parts > 1 or len(self.boundary_loops) > 1) or len(self.unwelded_pairs):
            return none
        from scipy.spatial import cKDTree
        verts = np.unique(bedges.ravel())
        a, b = self.vertices[bedges[:, 0]], self.vertices[bedges[:, 1]]
        length = np.linalg.norm(b - a, axis=1)
        tol = WELD_REL * self.bbox_diagonal if self.bbox_diagonal > 0 else 1.0
        near = cKDTree(self.vertices[verts]).query_ball_point(0.5 * (a + b), (0.5 + T_JUNCTION_REL) * length + tol)
        count = np.fromiter((len(c) for c in near), dtype=np.int64, count=len(near))
        edge = np.repeat(np.arange(len(bedges)), count)
        vert = verts[np.fromiter((i for c in near for i in c), dtype=np.int64, count=int(count.sum()))]
        keep = (vert != bedges[edge, 0]) & (vert != bedges[edge, 1])
        edge, vert = edge[keep], vert[keep]
        d = b[edge] - a[edge]
        t = np.einsum("ij,ij->i", self.vertices[vert] - a[edge], d) / length[edge] ** 2
        off = np.linalg.norm(self.vertices[vert] - (a[edge] + t[:, None] * d), axis=1)
        near_rel = T_JUNCTION_REL * length[edge]
        inside = ((off <= np.maximum(near_rel, tol)) & (t * length[edge] > near_rel)
                  & ((1 - t) * length[edge] > near_rel))
        edge, vert, t = edge[inside], vert[inside], t[inside]
        order = np.lexsort((t, edge))
        edge, vert = edge[order], vert[order]
        # the finer side runs from a to b through the vertices on the edge, along boundary edges: a vertex of a thin
        # hole or gap beside the edge is not on such a chain
        n = self.n_vertices
        first = np.r_[True, edge[1:] != edge[:-1]]
        last = np.r_[edge[1:] != edge[:-1], True]
        before = np.where(first, bedges[edge, 0], np.roll(vert, 1))
        after = np.where(last, bedges[edge, 1], np.roll(vert, -1))
        bkeys = bedges[:, 0] * n + bedges[:, 1]
        chained = (np.isin(np.minimum(before, vert) * n + np.maximum(before, vert), bkeys)
                   & np.isin(np.minimum(after, vert) * n + np.maximum(after, vert), bkeys))
        face = self.edge_faces[bedge_ids[edge]].max(axis=1)       # the one face of a boundary edge
        own = np.isin(face * n + vert, self.halfedge_face * n + self.face_indices)   # a corner of that face (a sliver)
        out = np.column_stack([vert, bedges[edge], face])[chained & ~own].astype(np.int64)
        out.setflags(write=False)
        return out

    def split_t_junctions(self) -> "PolygonMesh":
        """This mesh with every T-junction (:attr:`t_junctions`) joined: each vertex that lies inside a face's
        boundary edge becomes a corner of that face, between the edge's ends (a quad with one such vertex becomes
        a pentagon with a straight angle, a polygon the method takes as it is), validated. Vertex indices are
        kept, so supports given as indices stay valid; faces keep their order."""
        tj = self.t_junctions
        if not len(tj):
            return self
        he = self.halfedges
        n = self.n_vertices
        # the half-edge of face f on edge (a, b), in whichever direction f runs it
        edge_of = np.searchsorted(self.edges[:, 0] * n + self.edges[:, 1],
                                  np.minimum(tj[:, 1], tj[:, 2]) * n + np.maximum(tj[:, 1], tj[:, 2]))
        he_key = self.halfedge_edge * self.n_faces + self.halfedge_face
        order = np.argsort(he_key, kind="stable")
        at = order[np.searchsorted(he_key[order], edge_of * self.n_faces + tj[:, 3])]
        p0, p1 = self.vertices[he[at, 0]], self.vertices[he[at, 1]]
        along = np.einsum("ij,ij->i", self.vertices[tj[:, 0]] - p0, p1 - p0)    # position along the half-edge
        k = he.shape[0]
        slot = np.concatenate([np.arange(k), at])               # corners, then the inserted vertices
        rank = np.concatenate([np.full(k, -np.inf), along])
        vert = np.concatenate([self.face_indices, tj[:, 0]])
        new_order = np.lexsort((rank, slot))
        added = np.bincount(self.halfedge_face[at], minlength=self.n_faces)
        offsets = self.face_offsets + np.concatenate([[0], np.cumsum(added)])
        return PolygonMesh(self.vertices, offsets, vert[new_order], self.lines).validate()

    def welded(self, rel: float = WELD_REL) -> "PolygonMesh":
        """This mesh with its coincident vertices merged (within ``rel`` of the bounding-box diagonal; each point
        keeps the coordinates of its first vertex, and the points are numbered by first appearance), validated:
        the repair of an unwelded export (:attr:`unwelded_pairs`). Faces and lines keep their order, renumbered;
        a face whose corners merge is a :class:`MeshError` of :meth:`validate`. Supports given as indices of the
        unwelded mesh must be given again (rules such as ``outer`` resolve on the welded one)."""
        points, new = weld_points(self.vertices, rel)
        lines = new[self.lines] if len(self.lines) else self.lines
        return PolygonMesh(points, self.face_offsets, new[self.face_indices], lines).validate()

    def unwelded_note(self, where: bool = False, lead: str = "; ") -> str:
        """``lead`` and the sentence naming the unwelded seams (:attr:`unwelded_pairs`) and how to weld them, or
        ``""`` where there are none: the tail of the errors of a component without a support, and validation's
        warning (``where``: with the first pair's position and the number of parts, ``lead=""``)."""
        pairs = self.unwelded_pairs
        if not len(pairs):
            return ""
        i, j = (int(k) for k in pairs[0])
        detail = ""
        if where:
            parts = self.n_parts
            detail = (f", at {', '.join(f'{c:.6g}' for c in self.vertices[i])}; {parts} connected "
                      f"{'part' if parts == 1 else 'parts'}")
        return (f"{lead}{len(pairs)} vertices coincide with a vertex no edge joins them to (first: {i} and {j}"
                f"{detail}): the mesh is not welded there, so no force passes across that seam; weld it if it is one "
                f"structure (coincident vertices merged: Rhino _Weld, Blender Merge by Distance; formfind repair "
                f"FILE; in Python mesh.welded())")

    def t_junction_note(self) -> str:
        """The sentence of validation's warning naming the T-junctions (:attr:`t_junctions`) and their repair, or
        ``""`` where there are none."""
        tj = self.t_junctions
        if not len(tj):
            return ""
        v, a, b, f = (int(k) for k in tj[0])
        return (f"{len(tj)} vertices lie on a boundary edge of a face they are not a corner of (T-junctions; "
                f"first: vertex {v}, at {', '.join(f'{c:.6g}' for c in self.vertices[v])}, on edge ({a}, {b}) of "
                f"face {f}): the faces are not joined there, so no force passes across that seam and the structure "
                f"is cracked along it; join them if it is one structure (split those edges at those vertices; "
                f"formfind repair FILE; in Python mesh.split_t_junctions())")

    @cached_property
    def zero_area_faces(self) -> np.ndarray:
        """(k,) int64 faces without area: the norm of the vector area at most ``ZERO_AREA_REL`` (1e-9) of the
        squared perimeter (a square's is 1/16; the catalogue's smallest 0.006): corners on one line, or a face that
        folds over itself (a planar bow-tie, its two halves cancelling). Such a face carries no self-weight and
        has no normal."""
        found = []
        degrees = self.face_degrees
        for d in np.unique(degrees).tolist():            # faces of one degree at a time: (k, d, 3) corners
            of_d = np.flatnonzero(degrees == d)
            corners = self.face_indices[self.face_offsets[of_d][:, None] + np.arange(d)]
            p = self.vertices[corners]
            p = p - p[:, :1]                                 # from the first corner, as the areas are summed
            twice_area = np.zeros((len(of_d), 3))
            for i in range(1, d - 1):
                twice_area += np.cross(p[:, i], p[:, i + 1])
            perimeter = np.linalg.norm(np.roll(p, -1, axis=1) - p, axis=2).sum(axis=1)
            found.append(of_d[np.linalg.norm(twice_area, axis=1) <= 2 * ZERO_AREA_REL * perimeter ** 2])
        out = np.sort(np.concatenate(found)).astype(np.int64) if found else np.zeros(0, dtype=np.int64)
        out.setflags(write=False)
        return out

    def zero_area_note(self) -> str:
        """The sentence of validation's warning naming the faces without area (:attr:`zero_area_faces`), or
        ``""``."""
        faces = self.zero_area_faces
        if not len(faces):
            return ""
        f = int(faces[0])
        corners = self.faces[f]
        centre = self.vertices[corners].mean(axis=0)
        return (f"{len(faces)} faces have no area (first: face {f}, corners {corners.tolist()}, at "
                f"{', '.join(f'{c:.6g}' for c in centre)}): its corners lie on one line or it folds over itself "
                f"(corners out of order), so it carries no self-weight and has no normal; remove it, move a corner "
                f"or put its corners in order around it")

    def unheld_components(self, held: np.ndarray) -> list[tuple[int, int]]:
        """Connected components with referenced vertices but none of them in ``held`` (n,) bool.

        Returns ``[(component, first vertex), ...]``: a Laplace system with such a component is singular.
        """
        ncomp, labels = self.component_labels
        ref = self.referenced
        has = np.zeros(ncomp, dtype=bool)
        has[labels[np.asarray(held, dtype=bool) & ref]] = True
        comp_ref = np.zeros(ncomp, dtype=bool)
        comp_ref[labels[ref]] = True
        return [(int(c), int(np.flatnonzero((labels == c) & ref)[0])) for c in np.flatnonzero(comp_ref & ~has)]

    def halfedge_ends_from_face_corner(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(a, b)`` (h, 3): each half-edge's ends relative to its face's first corner (m). The shoelace sums of
        the face areas are the same from any origin, but taken from the absolute coordinates they cancel: at site
        coordinates (x = 2.6e6 m) a 0.1 m² face's area came out 1e-3 off, and with it the self-weight."""
        he = self.halfedges
        corner = v[self.face_indices[self.face_offsets[:-1]]][self.halfedge_face]
        return v[he[:, 0]] - corner, v[he[:, 1]] - corner

    def face_plan_areas(self, vertices=None) -> np.ndarray:
        """(f,) signed shoelace areas of the faces projected to the xy plane (m²)."""
        v = self.vertices if vertices is None else np.asarray(vertices)
        a, b = self.halfedge_ends_from_face_corner(v)
        cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        return 0.5 * np.bincount(self.halfedge_face, weights=cross, minlength=self.n_faces)

    def face_vector_areas(self, vertices=None) -> np.ndarray:
        """(f, 3) vector areas ``1/2 sum x_a x x_b`` of the faces (norm = area of a planar face, m²), summed from
        each face's first corner."""
        v = self.vertices if vertices is None else np.asarray(vertices)
        c = np.cross(*self.halfedge_ends_from_face_corner(v))
        out = np.zeros((self.n_faces, 3))
        for k in range(3):
            out[:, k] = 0.5 * np.bincount(self.halfedge_face, weights=c[:, k], minlength=self.n_faces)
        return out

    def edge_lengths(self, vertices=None) -> np.ndarray:
        """(m,) edge lengths (m)."""
        v = self.vertices if vertices is None else np.asarray(vertices)
        return np.linalg.norm(v[self.edges[:, 1]] - v[self.edges[:, 0]], axis=1)

    @cached_property
    def bounding_box(self) -> np.ndarray:
        """(2, 3) float64: the lowest and highest x, y, z of the referenced vertices (of all where none is; zeros
        for an empty mesh), m."""
        v = self.vertices[self.referenced] if self.referenced.any() else self.vertices
        box = np.stack([v.min(axis=0), v.max(axis=0)]) if len(v) else np.zeros((2, 3))
        box.setflags(write=False)
        return box

    @property
    def bbox_diagonal(self) -> float:
        """Length of the bounding-box diagonal of the referenced vertices (m)."""
        low, high = self.bounding_box
        return float(np.linalg.norm(high - low))

    # ------------------------------------------------------------------ validation
    def validate(self, fix_orientation: bool = True) -> "PolygonMesh":
        """Check the mesh; return it (re-oriented if needed) or raise :class:`MeshError` naming the offender.

        Errors: empty mesh, NaN/inf coordinates, indices out of range, faces with fewer than three or repeated
        vertices, duplicate faces, duplicate or degenerate line edges, zero-length edges, non-manifold edges
        (more than two faces), non-orientable meshes. Warnings (:class:`FormfindWarning`): unreferenced vertices
        (kept, inert) and inconsistent face orientation (re-oriented when ``fix_orientation``).
        """
        n = self.n_vertices
        if n == 0:
            raise MeshError("the mesh is empty (no vertices); give a mesh with vertices and faces or lines")
        if self.n_faces == 0 and len(self.lines) == 0:
            raise MeshError("the mesh has no faces and no edges; give faces (or lines for an edge-only network)")
        bad = ~np.isfinite(self.vertices).all(axis=1)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise MeshError(f"vertex {i} has a non-finite coordinate {self.vertices[i].tolist()}; "
                            f"fix or remove it ({int(bad.sum())} such vertices)")
        huge = (np.abs(self.vertices) > MAX_COORDINATE).any(axis=1)
        if huge.any():
            i = int(np.flatnonzero(huge)[0])
            raise MeshError(f"vertex {i} has a coordinate beyond {MAX_COORDINATE:g} ({self.vertices[i].tolist()}): "
                            f"squared lengths would overflow; check the file's units or scale the model")
        if self.face_offsets.size == 0 or self.face_offsets[0] != 0 or np.any(np.diff(self.face_offsets) < 0) \
                or self.face_offsets[-1] != self.face_indices.size:
            raise MeshError("face offsets are inconsistent with face indices; build the mesh with from_faces")
        idx = self.face_indices
        if idx.size:
            out = (idx < 0) | (idx >= n)
            if out.any():
                k = int(np.flatnonzero(out)[0])
                t = int(np.searchsorted(self.face_offsets, k, side="right") - 1)
                raise MeshError(f"face {t} refers to vertex {int(idx[k])}, out of range 0..{n - 1}; "
                                f"fix the face's indices (OBJ indices are 1-based, formfind's 0-based)")
        if self.lines.size:
            out = (self.lines < 0) | (self.lines >= n)
            if out.any():
                r = int(np.flatnonzero(out.any(axis=1))[0])
                raise MeshError(f"line edge {r} {self.lines[r].tolist()} refers to a vertex out of range "
                                f"0..{n - 1}; fix its indices")
            same = self.lines[:, 0] == self.lines[:, 1]
            if same.any():
                r = int(np.flatnonzero(same)[0])
                raise MeshError(f"line edge {r} joins vertex {int(self.lines[r, 0])} to itself; remove it")
        deg = self.face_degrees
        if np.any(deg < 3):
            t = int(np.flatnonzero(deg < 3)[0])
            raise MeshError(f"face {t} has {int(deg[t])} vertices; a face needs at least three distinct "
                            f"vertices: remove it or use a line edge")
        if idx.size:
            # repeated vertex inside a face
            fid = self.halfedge_face
            pairs = np.column_stack([fid, idx])
            order = np.lexsort((pairs[:, 1], pairs[:, 0]))
            sp_ = pairs[order]
            dup = np.all(sp_[1:] == sp_[:-1], axis=1)
            if dup.any():
                k = int(np.flatnonzero(dup)[0])
                t, vtx = int(sp_[k, 0]), int(sp_[k, 1])
                raise MeshError(f"face {t} visits vertex {vtx} more than once; a face needs distinct vertices "
                                f"(split it into simple polygons)")
            # duplicate faces (same vertex set)
            maxdeg = int(deg.max())
            keyed = np.full((self.n_faces, maxdeg), -1, dtype=np.int64)
            col = np.arange(idx.size) - np.repeat(self.face_offsets[:-1], deg)
            keyed[fid, col] = idx
            keyed = np.sort(keyed, axis=1)
            order = np.lexsort(keyed.T[::-1])
            sk = keyed[order]
            same_as_next = np.all(sk[1:] == sk[:-1], axis=1)
            if same_as_next.any():
                k = int(np.flatnonzero(same_as_next)[0])
                same = np.sort(order[k:k + 2])
                raise MeshError(f"faces {int(same[0])} and {int(same[1])} are duplicates (same vertices); "
                                f"remove one of them")
        # line edges duplicating each other or a face edge
        if self.lines.size:
            le = self.line_edge
            face_edge_used = np.zeros(self.n_edges, dtype=bool)
            face_edge_used[self.halfedge_edge] = True
            counts = np.bincount(le, minlength=self.n_edges)
            bad_lines = np.flatnonzero((counts[le] > 1) | face_edge_used[le])
            if bad_lines.size:
                r = int(bad_lines[0])
                raise MeshError(f"line edge {r} {sorted(self.lines[r].tolist())} is a duplicate edge "
                                f"(given twice, or also a face edge); remove it")
        # zero-length edges
        lengths = self.edge_lengths()
        zero = lengths <= 1e-14 * max(1.0, float(np.abs(self.vertices).max()))
        if zero.any():
            k = int(np.flatnonzero(zero)[0])
            i, j = self.edges[k].tolist()
            raise MeshError(f"edge ({i}, {j}) has zero length (vertices {i} and {j} coincide); merge the two "
                            f"vertices or move one ({int(zero.sum())} such edges)")
        # non-manifold edges
        cnt = self.edge_face_count
        if np.any(cnt > 2):
            k = int(np.flatnonzero(cnt > 2)[0])
            i, j = self.edges[k].tolist()
            faces = np.unique(self.halfedge_face[self.halfedge_edge == k]).tolist()
            raise MeshError(f"edge ({i}, {j}) is non-manifold: it is shared by {int(cnt[k])} faces {faces}; "
                            f"an edge may border at most two faces")
        mesh = self
        notes: list[str] = []
        # orientation
        if idx.size:
            he = self.halfedges
            directed = np.bincount(self.halfedge_edge * 2 + (he[:, 0] < he[:, 1]))
            if np.any(directed > 1):
                if not fix_orientation:
                    raise MeshError("faces are inconsistently oriented; re-orient them or pass fix_orientation")
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    mesh = self._reoriented()
                for w in caught:
                    notes.append(str(w.message))
                    warnings.warn(str(w.message), FormfindWarning, stacklevel=3)
        unref = ~mesh.referenced
        if unref.any():
            msg = (f"{int(unref.sum())} unreferenced vertices (first: {int(np.flatnonzero(unref)[0])}) "
                   f"are kept as inert vertices")
            notes.append(msg)
            warnings.warn(msg, FormfindWarning, stacklevel=3)
        for msg in (mesh.unwelded_note(where=True, lead=""), mesh.t_junction_note(), mesh.zero_area_note()):
            if msg:
                notes.append(msg)
                warnings.warn(msg, FormfindWarning, stacklevel=3)
        # the warnings travel with the mesh into every result (result.json, report.html)
        object.__setattr__(mesh, "validation_warnings", tuple(self.validation_warnings) + tuple(notes))
        return mesh

    def _reoriented(self) -> "PolygonMesh":
        """Flip faces so that neighbouring faces run every shared edge in opposite directions."""
        nf = self.n_faces
        ef = [[] for _ in range(self.n_edges)]
        he = self.halfedges
        fwd = he[:, 0] < he[:, 1]
        for k, (e, f, d) in enumerate(zip(self.halfedge_edge.tolist(), self.halfedge_face.tolist(), fwd.tolist())):
            ef[e].append((f, d))
        face_he = [[] for _ in range(nf)]
        for e, lst in enumerate(ef):
            for f, d in lst:
                face_he[f].append((e, d))
        flip = np.zeros(nf, dtype=bool)
        seen = np.zeros(nf, dtype=bool)
        for start in range(nf):
            if seen[start]:
                continue
            seen[start] = True
            stack = [start]
            while stack:
                f = stack.pop()
                for e, d in face_he[f]:
                    d_eff = d ^ flip[f]
                    for g, dg in ef[e]:
                        if g == f:
                            continue
                        want_flip = (dg == d_eff)  # same direction -> g must flip
                        if not seen[g]:
                            seen[g] = True
                            flip[g] = want_flip
                            stack.append(g)
                        elif (dg ^ flip[g]) == d_eff:
                            raise MeshError(f"the mesh is not orientable (faces {f} and {g} cannot be oriented "
                                            f"consistently across edge {self.edges[e].tolist()})")
        if not flip.any():
            return self
        warnings.warn(f"faces were inconsistently oriented; {int(flip.sum())} faces re-oriented "
                      f"(first: face {int(np.flatnonzero(flip)[0])})", FormfindWarning, stacklevel=4)
        faces = [f[::-1] if fl else f for f, fl in zip(self.faces, flip.tolist())]
        off, idx = faces_to_offsets(faces)
        return PolygonMesh(self.vertices, off, idx, self.lines)


def _shoelace(p: np.ndarray) -> float:
    p = p - p[0]      # from the loop's first vertex: the absolute coordinates of a site would cancel
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
