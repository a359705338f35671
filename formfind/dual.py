"""Force diagram (reciprocal / dual diagram) and Airy stress function (Maxwell–Cremona lift) of a thrust network.

The *form diagram* is the plan projection ``p = (x, y)`` of the network. With the contract's sign convention
(CONTRACT.md, eq. 12 of Herholz et al.) every free vertex ``i`` is in exact horizontal equilibrium,
``sum_j w_ij (p_j - p_i) = 0``, so the rotated, weighted edge vectors around ``i`` form a closed polygon: the
*dual face* of ``i`` in the *force diagram*.

Conventions
-----------
* Rotation: ``J(a, b) = (-b, a)`` (a quarter turn counter-clockwise seen from above, +z).
* Orientation: ``s = +1`` when the faces run counter-clockwise in plan (total signed plan area > 0), ``s = -1``
  otherwise; ``s`` makes "left" below geometric left whatever the mesh orientation.
* For canonical edge ``e = (i, j)``, ``i < j``, with ``L = edge_faces[e, 0]`` (the face holding ``i -> j``, on
  its left when ``s = +1``) and ``R = edge_faces[e, 1]``, the dual edge vector is
  ``g_e = s w_e J (p_j - p_i)`` and the dual vertices satisfy ``d_L - d_R = g_e`` (perpendicular convention,
  the compas_tna / RhinoVAULT one). Its length ``|g_e| = w_e |p_j - p_i|`` is the horizontal force (kN).
  ``convention="parallel"`` draws ``J^{-1} d`` instead, so that every dual edge is parallel to its form edge
  (``J^{-1}(a, b) = (b, -a)``).
* Boundary and supports: a run of consecutive active boundary edges between two fixed vertices of a boundary
  loop (or a whole loop without fixed vertices, e.g. a free oculus ring) is closed by one *outer* dual vertex,
  the dual vertex of the "outside face" of that run (what compas_tna's ``update_boundaries`` adds as an unloaded
  face). Each boundary edge of the run gets a dual edge between its one face's dual vertex and that outer
  vertex, so free boundary vertices have closed dual faces. The dual fan of a support is open: the vector from
  its first to its last dual vertex (walking counter-clockwise around the support) is ``s J R_h`` with ``R_h``
  the horizontal reaction (``reactions_h``). Inactive edges (both ends fixed, weight 0) are not drawn.
  Face-less line edges have no dual edge.
* Integration: the dual vertices are integrated along a breadth-first spanning tree of the *dual graph* (nodes:
  faces + outer vertices; arcs: interior edges and active boundary edges), level by level, vectorised. Inactive
  interior edges are arcs with zero jump (they keep the graph connected; they are not drawn).
* Cuts: around a loop that encloses supports the integral does not close (it picks up their horizontal
  reactions), so the dual and the Airy lift are multi-valued on multiply connected plans: interior supports
  (columns), holes with supports, and loops with a single support. Every support belongs to a *cut*: a tree
  of form edges that joins all supports, where the fixed vertices of a boundary loop with two or more supports
  count as one node (the open side of the plan there). It is grown by breadth-first search in the form's edge
  graph. The spanning tree never crosses a cut edge (``cut_edges``); a cut edge's dual edge is drawn from its
  ``R`` dual vertex with its own vector ``g_e`` and ends at an extra *cut-end* vertex, and dual faces of free
  vertices on a cut use copies of the dual vertices on the far side of the cut (``vertex_kind == 2``). With
  cuts, the construction is path-independent exactly where equilibrium holds: every uncut arc then satisfies
  ``d_L - d_R = g_e`` (``integration_error_max``).

Closure
-------
``closure_gaps[i] = |sum_e sigma_ie g_e| / sum_e |g_e|`` over the dual edges around free vertex ``i`` (``sigma``
the orientation of the dual edge along the dual face; face-less line edges count although they cannot be
drawn), i.e. how far the dual face built from its own dual edges is from closing, relative to its perimeter. ``dual_closure_max`` is the worst over free vertices (expect
``<= 1e-9`` on an equilibrium state).

Airy stress function
--------------------
The Airy lift ``phi`` is piecewise linear over the form diagram: on face ``f``, ``phi(p) = d_f . p + c_f`` with
gradient ``d_f`` = the perpendicular dual vertex (kN) and height in kN·m. Across edge ``e`` the gradient jumps
by ``d_L - d_R = g_e = s w_e J (p_j - p_i)``: the jump is normal to the edge with magnitude ``w_e |p_j - p_i|``
(the horizontal force), so for ``w > 0`` (compression) every crease is convex (a valley seen from above):
``crease = (d_L - d_R) . n_L = w_e |p_j - p_i| > 0`` with ``n_L`` the unit plan normal of the edge pointing
into ``L``. The lift is built with the same cuts (continuous across every uncut edge; torn along cuts, where
vertices are duplicated in the exported mesh).

References
----------
Herholz, Haunert, Alexa, "Perfect Laplacians for Polygon Meshes" (eq. 1, 12; the force-network / orthogonal-dual
view of Section 4). Maxwell (1864), Cremona (1872); Block & Ochsendorf, "Thrust network analysis" (2007).

Examples
--------
>>> import numpy as np
>>> from formfind.mesh import PolygonMesh
>>> v = np.array([[x, y, 0.0] for y in range(3) for x in range(3)], dtype=float)
>>> faces = [[0, 1, 4, 3], [1, 2, 5, 4], [3, 4, 7, 6], [4, 5, 8, 7]]
>>> mesh = PolygonMesh.from_faces(v, faces)
>>> fixed = np.ones(9, dtype=bool); fixed[4] = False
>>> fd = force_diagram(mesh, v, np.full(mesh.n_edges, 2.0), fixed)
>>> fd.dual_closure_max < 1e-12, len(fd.edges)
(True, 4)
"""
from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components

from .errors import FormfindInputError, MeshError, OptionError, SupportError
from .io import _face_block, _floats, _rows
from .mesh import PolygonMesh, check_mesh
from .metrics import active_edge_mask
from .options import did_you_mean

__all__ = [
    "ForceDiagram",
    "AiryLift",
    "force_diagram",
    "airy_lift",
    "write_force_diagram_obj",
    "write_airy_obj",
    "write_force_diagram_vtp",
    "write_diagrams_json",
    "diagrams_record",
    "write_force_diagram_svg",
    "compas_form_diagram_data",
    "compas_force_diagram_data",
    "write_compas_json",
    "write_diagrams",
    "rotate_j",
]

CONVENTIONS = ("perpendicular", "parallel")
SCHEMA_VERSION = 1

# vertex kinds of the force diagram
FACE_VERTEX, OUTER_VERTEX, CUT_VERTEX = 0, 1, 2


def rotate_j(v: np.ndarray) -> np.ndarray:
    """``J v`` for plan vectors ``v`` ``(k, 2)``: ``J(a, b) = (-b, a)`` (counter-clockwise quarter turn)."""
    v = np.asarray(v, dtype=np.float64)
    return np.column_stack([-v[:, 1], v[:, 0]])


def _rotate_j_inv(v: np.ndarray) -> np.ndarray:
    return np.column_stack([v[:, 1], -v[:, 0]])


# ---------------------------------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class ForceDiagram:
    """The force diagram of a thrust network (plain arrays; see the module docstring for the conventions).

    Attributes
    ----------
    vertices : (k, 2) float64
        Dual vertex positions (kN). Rows ``0 .. f-1`` are the form faces' dual vertices, then the outer vertices
        (one per boundary run), then cut copies.
    vertex_kind : (k,) int8
        0 form face, 1 outer vertex of a boundary run, 2 copy of a dual vertex across a cut (cut ends).
    vertex_source : (k,) int64
        The form face (kind 0, 2 of a face) or outer run index (kind 1; kind 2 of an outer vertex: ``-1 - run``).
    edges : (d, 2) int64
        Dual edges as pairs of dual vertex ids; ``vertices[b] - vertices[a]`` is the dual edge vector ``g_e``
        (transformed by the convention) of form edge ``form_edge``.
    form_edge : (d,) int64
        Form edge (canonical index) of each dual edge. Inactive edges and face-less lines have none.
    force_density : (d,) float64
        ``w`` (kN/m).
    horizontal_force : (d,) float64
        ``w |p_j - p_i|`` (kN) = dual edge length.
    axial_force : (d,) float64
        ``w |x_j - x_i|`` (kN, compression positive) or the ``forces`` given.
    edge_is_cut : (d,) bool
        The form edge lies on a cut (the dual edge ends at a cut copy).
    face_offsets, face_indices : int64 arrays
        Closed dual faces (offsets + indices into ``vertices``), one per free vertex whose dual edges go all the
        way round (``face_form_vertex``). Counter-clockwise for ``s = +1`` and ``w > 0``.
    face_form_vertex : (r,) int64
        The free form vertex of each dual face.
    closure_gaps : (n,) float64
        Relative closure gap of the dual face of every free vertex (0 for fixed or isolated vertices).
    dual_closure_max : float
        ``max(closure_gaps)``.
    integration_error_max : float
        ``max |d_L - d_R - g_e|`` over uncut arcs, relative to ``max |g_e|`` (0 on a tree arc; the
        path-independence check).
    cut_edges : (c,) int64
        Form edges (canonical indices) the integration does not cross.
    reactions_h : (n, 2) float64
        Horizontal reactions ``sum_j w_ij (p_j - p_i)`` at fixed vertices (kN); zeros at free vertices.
    outer_runs : (o, 3) int64
        Per outer vertex: boundary loop index, first and last vertex of the run (``-1, -1`` for a closed loop).
    convention : str
        ``"perpendicular"`` or ``"parallel"``.
    orientation : int
        ``s`` (+1: faces counter-clockwise in plan).
    n_faces : int
        Number of form faces (= number of face dual vertices).
    """

    vertices: np.ndarray
    vertex_kind: np.ndarray
    vertex_source: np.ndarray
    edges: np.ndarray
    form_edge: np.ndarray
    force_density: np.ndarray
    horizontal_force: np.ndarray
    axial_force: np.ndarray
    edge_is_cut: np.ndarray
    face_offsets: np.ndarray
    face_indices: np.ndarray
    face_form_vertex: np.ndarray
    closure_gaps: np.ndarray
    dual_closure_max: float
    integration_error_max: float
    cut_edges: np.ndarray
    reactions_h: np.ndarray
    outer_runs: np.ndarray
    convention: str
    orientation: int
    n_faces: int

    def __repr__(self) -> str:
        """One line (the dataclass default printed every array): sizes, convention and closure."""
        return (f"<ForceDiagram {self.convention}: {len(self.vertices)} vertices, {len(self.edges)} edges, "
                f"{self.n_faces} closed faces, {len(self.cut_edges)} cut edges, dual_closure_max "
                f"{self.dual_closure_max:.3g}>")

    @property
    def faces(self) -> list[np.ndarray]:
        """Dual faces as a list of int64 arrays."""
        return np.split(self.face_indices, self.face_offsets[1:-1]) if len(self.face_offsets) > 1 else []

    @property
    def edge_vectors(self) -> np.ndarray:
        """(d, 2) drawn dual edge vectors ``vertices[b] - vertices[a]`` (kN)."""
        return self.vertices[self.edges[:, 1]] - self.vertices[self.edges[:, 0]]


@dataclass(frozen=True, eq=False)
class AiryLift:
    """The Airy stress function of a thrust network as a piecewise-linear lift of the form diagram.

    Attributes
    ----------
    vertices : (q, 3) float64
        Lift vertices: plan position (m) and height ``phi`` (kN·m). Form vertices on a cut are duplicated.
    face_offsets, face_indices : int64 arrays
        The form's faces, re-indexed into ``vertices``.
    vertex_source : (q,) int64
        The form vertex of each lift vertex.
    gradients : (f, 2) float64
        ``d_f`` per face (kN): the perpendicular dual vertex.
    offsets : (f,) float64
        ``c_f`` per face (kN·m): ``phi = d_f . p + c_f`` on face ``f``.
    corner_heights : (k,) float64
        ``phi`` of face ``t`` at each face corner (same layout as ``mesh.face_indices``).
    jumps : (m, 2) float64
        Gradient jump ``d_L - d_R`` across every edge with two faces (NaN elsewhere).
    creases : (m,) float64
        ``(d_L - d_R) . n_L`` (kN): positive = convex crease; NaN for edges without two faces.
    continuity_error_max : float
        Largest height mismatch between the faces meeting at a lift vertex (kN·m), relative to
        ``max |phi| + max |d| * plan diameter``.
    cut_edges : (c,) int64
        Form edges along which the lift is torn (empty: single-valued).
    orientation : int
        ``s``.
    """

    vertices: np.ndarray
    face_offsets: np.ndarray
    face_indices: np.ndarray
    vertex_source: np.ndarray
    gradients: np.ndarray
    offsets: np.ndarray
    corner_heights: np.ndarray
    jumps: np.ndarray
    creases: np.ndarray
    continuity_error_max: float
    cut_edges: np.ndarray
    orientation: int

    def __repr__(self) -> str:
        """One line (the dataclass default printed every array)."""
        return (f"<AiryLift: {len(self.vertices)} vertices, {len(self.face_offsets) - 1} faces, {len(self.cut_edges)} "
                f"cut edges, continuity error {self.continuity_error_max:.3g}>")

    @property
    def multivalued(self) -> bool:
        """True when the lift needed cuts (columns, supported holes)."""
        return len(self.cut_edges) > 0

    @property
    def faces(self) -> list[np.ndarray]:
        return np.split(self.face_indices, self.face_offsets[1:-1]) if len(self.face_offsets) > 1 else []


# ---------------------------------------------------------------------------------------------------- input
def _check_inputs(mesh: PolygonMesh, vertices, weights, fixed):
    check_mesh(mesh)
    n, m = mesh.n_vertices, mesh.n_edges
    x = np.asarray(vertices, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] != n or x.shape[1] not in (2, 3):
        raise MeshError(f"vertices must have shape ({n}, 3), got {x.shape}; pass the network's positions")
    if x.shape[1] == 2:
        x = np.column_stack([x, np.zeros(n)])
    if not np.isfinite(x).all():
        i = int(np.flatnonzero(~np.isfinite(x).all(axis=1))[0])
        raise MeshError(f"vertex {i} has a non-finite coordinate; fix the positions")
    w = np.asarray(weights, dtype=np.float64).ravel()
    if w.shape != (m,):
        raise FormfindInputError(f"weights must have shape ({m},) (one force density per canonical edge), "
                                 f"got {np.shape(weights)}")
    if not np.isfinite(w).all():
        k = int(np.flatnonzero(~np.isfinite(w))[0])
        raise FormfindInputError(f"force density of edge {mesh.edges[k].tolist()} is not finite; "
                                 f"fix the weights")
    fx = np.asarray(fixed)
    if fx.shape != (n,):
        raise SupportError(f"fixed must be a boolean mask of shape ({n},), got {fx.shape}")
    fx = fx.astype(bool)
    active = active_edge_mask(mesh.edges, fx)
    w = np.where(active, w, 0.0)
    return x, w, fx, active


# ---------------------------------------------------------------------------------------------------- core
@dataclass(frozen=True, eq=False)
class _Integration:
    p: np.ndarray            # (n, 2) plan
    w: np.ndarray            # (m,) weights, 0 on inactive edges
    fixed: np.ndarray        # (n,) bool
    active: np.ndarray       # (m,) bool
    s: int                   # orientation
    g: np.ndarray            # (m, 2) s w J t
    arc_edge: np.ndarray     # (a,) edge of each arc
    arc_left: np.ndarray     # (a,) node L
    arc_right: np.ndarray    # (a,) node R
    arc_cut: np.ndarray      # (a,) bool
    n_faces: int
    n_outer: int
    outer_runs: np.ndarray   # (o, 3)
    d: np.ndarray            # (nodes, 2) perpendicular dual positions = Airy gradients
    c: np.ndarray            # (nodes,) Airy offsets
    cut_edges: np.ndarray    # (c,) edge indices


def _edge_lookup(edges: np.ndarray, n: int):
    keys = edges[:, 0] * n + edges[:, 1]

    def find(a, b):
        a = np.asarray(a, dtype=np.int64)
        b = np.asarray(b, dtype=np.int64)
        k = np.minimum(a, b) * n + np.maximum(a, b)
        idx = np.searchsorted(keys, k)
        idx = np.minimum(idx, len(keys) - 1)
        if np.any(keys[idx] != k):
            raise MeshError("a boundary loop uses a pair of vertices that is not an edge; validate the mesh")
        return idx
    return find


def _boundary_runs(mesh: PolygonMesh, fixed: np.ndarray, active: np.ndarray):
    """Outer dual vertex per run of active boundary edges between supports: (m,) run id (-1 none), runs."""
    find = _edge_lookup(mesh.edges, mesh.n_vertices)
    edge_run = -np.ones(mesh.n_edges, dtype=np.int64)
    runs = []
    for li, loop in enumerate(mesh.boundary_loops):
        loop = np.asarray(loop, dtype=np.int64)
        k = len(loop)
        if k < 2:
            continue
        fl = fixed[loop]
        if fl.any():
            start = int(np.flatnonzero(fl)[0])
            loop = np.roll(loop, -start)
            fl = np.roll(fl, -start)
        eids = find(loop, np.roll(loop, -1))
        if not fl.any():
            rid = len(runs)
            runs.append((li, -1, -1))
            edge_run[eids[active[eids]]] = rid
            continue
        current = -1
        first_v = -1
        for q in range(k):
            if fl[q]:
                if current >= 0:
                    runs[current] = (li, first_v, int(loop[q]))
                current = -1
            e = int(eids[q])
            if not active[e]:
                continue
            if current < 0:
                current = len(runs)
                first_v = int(loop[q])
                runs.append((li, first_v, -1))
            edge_run[e] = current
        if current >= 0:
            runs[current] = (li, first_v, int(loop[0]))
    return edge_run, np.asarray(runs, dtype=np.int64).reshape(-1, 3)


def _cut_edges(mesh: PolygonMesh, fixed: np.ndarray) -> np.ndarray:
    """Form edges of a tree joining every support (fixed vertices of a loop with >= 2 supports = one node)."""
    n = mesh.n_vertices
    cid = np.arange(n, dtype=np.int64)
    n_super = n
    for loop in mesh.boundary_loops:
        sup = np.asarray(loop)[fixed[np.asarray(loop)]]
        if len(sup) >= 2:
            cid[sup] = n_super
            n_super += 1
    terminals = np.unique(cid[fixed & mesh.referenced])
    if len(terminals) <= 1:
        return np.zeros(0, dtype=np.int64)
    with_faces = np.flatnonzero(mesh.edge_face_count > 0)
    a = cid[mesh.edges[with_faces, 0]]
    b = cid[mesh.edges[with_faces, 1]]
    keep = a != b
    a, b, eid = a[keep], b[keep], with_faces[keep]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    keys = lo * n_super + hi
    ukeys, first = np.unique(keys, return_index=True)
    pair_edge = eid[first]
    graph = coo_matrix((np.ones(len(ukeys)), (ukeys // n_super, ukeys % n_super)),
                       shape=(n_super, n_super)).tocsr()
    ncomp, labels = connected_components(graph, directed=False)
    cut = []
    on_tree = np.zeros(n_super, dtype=bool)
    for comp in np.unique(labels[terminals]):
        terms = terminals[labels[terminals] == comp]
        if len(terms) <= 1:
            continue
        root = int(terms[-1])  # a boundary super node when there is one (they have the largest ids)
        _, pred = breadth_first_order(graph, root, directed=False, return_predecessors=True)
        on_tree[root] = True
        for t in terms.tolist():
            u = t
            while not on_tree[u]:
                on_tree[u] = True
                v = int(pred[u])
                k = int(np.searchsorted(ukeys, min(u, v) * n_super + max(u, v)))
                cut.append(int(pair_edge[k]))
                u = v
    return np.unique(np.asarray(cut, dtype=np.int64))


def _integrate(mesh: PolygonMesh, vertices, weights, fixed) -> _Integration:
    x, w, fx, active = _check_inputs(mesh, vertices, weights, fixed)
    p = x[:, :2].copy()
    e = mesh.edges
    nf = mesh.n_faces
    area = float(mesh.face_plan_areas(x).sum()) if nf else 0.0
    s = -1 if area < 0 else 1
    t = p[e[:, 1]] - p[e[:, 0]]
    g = s * w[:, None] * rotate_j(t)
    ef = mesh.edge_faces
    edge_run, runs = _boundary_runs(mesh, fx, active)
    interior = (ef[:, 0] >= 0) & (ef[:, 1] >= 0)
    boundary = (edge_run >= 0) & ~interior
    arc_edge = np.flatnonzero(interior | boundary)
    left = ef[arc_edge, 0].copy()
    right = ef[arc_edge, 1].copy()
    outer_node = nf + edge_run[arc_edge]
    left = np.where(left < 0, outer_node, left)
    right = np.where(right < 0, outer_node, right)
    cut_edges = _cut_edges(mesh, fx)
    arc_cut = np.isin(arc_edge, cut_edges)
    nodes = nf + len(runs)

    # dual graph without cut arcs, as a CSR adjacency we build ourselves (duplicate arcs must stay distinct)
    use = np.flatnonzero(~arc_cut)
    src = np.concatenate([right[use], left[use]])
    dst = np.concatenate([left[use], right[use]])
    aid = np.concatenate([use, use])
    sgn = np.concatenate([np.ones(len(use)), -np.ones(len(use))])
    order = np.argsort(src, kind="stable")
    src, dst, aid, sgn = src[order], dst[order], aid[order], sgn[order]
    indptr = np.zeros(nodes + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=nodes), out=indptr[1:])

    graph = coo_matrix((np.ones(len(use)), (right[use], left[use])), shape=(nodes, nodes))
    _, labels = connected_components(graph, directed=False)
    _, roots = np.unique(labels, return_index=True)

    mid = 0.5 * (p[e[:, 0]] + p[e[:, 1]])
    d = np.zeros((nodes, 2))
    c = np.zeros(nodes)
    visited = np.zeros(nodes, dtype=bool)
    visited[roots] = True
    frontier = roots.astype(np.int64)
    while frontier.size:
        counts = indptr[frontier + 1] - indptr[frontier]
        total = int(counts.sum())
        if total == 0:
            break
        starts = np.repeat(indptr[frontier] - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
        ent = starts + np.arange(total)
        ent = ent[~visited[dst[ent]]]
        if ent.size == 0:
            break
        new, first = np.unique(dst[ent], return_index=True)
        ent = ent[first]
        u = src[ent]
        a = aid[ent]
        d[new] = d[u] + sgn[ent][:, None] * g[arc_edge[a]]
        m_e = mid[arc_edge[a]]
        c[new] = c[u] + np.einsum("ij,ij->i", d[u] - d[new], m_e)
        visited[new] = True
        frontier = new

    # centre the diagram (subtracting a global linear function keeps every crease), lowest corner at 0
    if nf:
        shift = d[:nf].mean(axis=0)
        d -= shift
        corner_h = _corner_heights(mesh, p, d, c)
        c -= corner_h.min() if corner_h.size else 0.0
    return _Integration(p=p, w=w, fixed=fx, active=active, s=s, g=g, arc_edge=arc_edge, arc_left=left,
                        arc_right=right, arc_cut=arc_cut, n_faces=nf, n_outer=len(runs), outer_runs=runs,
                        d=d, c=c, cut_edges=cut_edges)


def _corner_heights(mesh: PolygonMesh, p, d, c) -> np.ndarray:
    hf = mesh.halfedge_face
    return np.einsum("ij,ij->i", d[hf], p[mesh.face_indices]) + c[hf]


# ---------------------------------------------------------------------------------------------------- API
def force_diagram(mesh: PolygonMesh, vertices, weights, fixed, convention: str = "perpendicular",
                  forces=None) -> ForceDiagram:
    """Build the force diagram (reciprocal diagram) of a thrust network.

    Parameters
    ----------
    mesh : PolygonMesh
        The network's combinatorics (faces of any degree).
    vertices : (n, 3) float64
        Network positions (m); only the plan ``(x, y)`` enters the diagram, ``z`` the axial forces.
    weights : (m,) float64
        Force densities ``w_ij`` per canonical edge (kN/m, compression positive). Inactive edges (both ends
        fixed) are set to 0 and left out.
    fixed : (n,) bool
        Supports / fixed vertices.
    convention : {"perpendicular", "parallel"}
        Dual edges perpendicular to their form edges (``J`` rotated, compas_tna) or parallel.
    forces : (m,) float64 or dict, optional
        Axial forces to carry along (kN); a dict from :func:`formfind.metrics.axial_forces` works too. Default
        ``w |x_j - x_i|``.

    Returns
    -------
    ForceDiagram
        See the class; ``dual_closure_max`` is the closure check (expect ``<= 1e-9`` at equilibrium).
    """
    if convention not in CONVENTIONS:
        raise OptionError(f"unknown convention {convention!r}{did_you_mean(convention, CONVENTIONS)}; "
                          f"use one of {', '.join(CONVENTIONS)}")
    ig = _integrate(mesh, vertices, weights, fixed)
    return _force_from(mesh, ig, np.asarray(vertices, dtype=np.float64), convention, forces)


def _axial(mesh, x, w, forces):
    if forces is None:
        xx = x if x.shape[1] == 3 else np.column_stack([x, np.zeros(len(x))])
        return w * np.linalg.norm(xx[mesh.edges[:, 1]] - xx[mesh.edges[:, 0]], axis=1)
    if isinstance(forces, dict):
        forces = forces["force"]
    f = np.asarray(forces, dtype=np.float64).ravel()
    if f.shape != (mesh.n_edges,):
        raise FormfindInputError(f"forces must have shape ({mesh.n_edges},), got {f.shape}")
    return f


def _force_from(mesh: PolygonMesh, ig: _Integration, x, convention: str, forces) -> ForceDiagram:
    n = mesh.n_vertices
    e = mesh.edges
    tr = (lambda v: v) if convention == "perpendicular" else _rotate_j_inv
    nodes_pos = tr(ig.d)
    G = tr(ig.g)
    scale = float(np.linalg.norm(ig.g, axis=1).max()) if len(ig.g) else 0.0

    drawn = np.flatnonzero(ig.active[ig.arc_edge])
    nodes = ig.n_faces + ig.n_outer
    pos = [nodes_pos]
    kind = [np.r_[np.full(ig.n_faces, FACE_VERTEX), np.full(ig.n_outer, OUTER_VERTEX)].astype(np.int8)]
    source = [np.r_[np.arange(ig.n_faces), np.arange(ig.n_outer)].astype(np.int64)]
    node_source = source[0]
    copies: dict[tuple, int] = {}
    n_total = [nodes]

    def copy_of(node: int, at: np.ndarray) -> int:
        key = (node, round(float(at[0]), 9 - _mag(scale)), round(float(at[1]), 9 - _mag(scale)))
        if key in copies:
            return copies[key]
        vid = n_total[0]
        n_total[0] += 1
        pos.append(at[None, :].copy())
        kind.append(np.array([CUT_VERTEX], dtype=np.int8))
        src = node_source[node] if node < ig.n_faces else -1 - int(node_source[node])
        source.append(np.array([src], dtype=np.int64))
        copies[key] = vid
        return vid

    d_edges = np.column_stack([ig.arc_right[drawn], ig.arc_left[drawn]]).astype(np.int64)
    cut_drawn = ig.arc_cut[drawn]
    for r in np.flatnonzero(cut_drawn).tolist():
        a = int(d_edges[r, 0])
        end = nodes_pos[a] + G[ig.arc_edge[drawn[r]]]
        d_edges[r, 1] = copy_of(int(ig.arc_left[drawn[r]]), end)

    # closure gaps of free vertices from the dual edges themselves (every active edge, also face-less lines,
    # whose dual edges cannot be drawn: their force still has to be balanced)
    ed = ig.arc_edge[drawn]
    i0, i1 = e[ed, 0], e[ed, 1]
    vec = np.zeros((n, 2))
    for k in range(2):
        vec[:, k] = (np.bincount(e[:, 0], weights=ig.g[:, k], minlength=n)
                     - np.bincount(e[:, 1], weights=ig.g[:, k], minlength=n))
    nrm = np.linalg.norm(ig.g, axis=1)
    perim = np.bincount(e[:, 0], weights=nrm, minlength=n) + np.bincount(e[:, 1], weights=nrm, minlength=n)
    gap = np.linalg.norm(vec, axis=1)
    free = ~ig.fixed
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(perim > 0, gap / np.where(perim > 0, perim, 1.0), 0.0)
    rel = np.where(free, rel, 0.0)
    reactions_h = np.zeros((n, 2))
    wt = ig.w
    t = ig.p[e[:, 1]] - ig.p[e[:, 0]]
    for k in range(2):
        reactions_h[:, k] = (np.bincount(e[:, 0], weights=wt * t[:, k], minlength=n)
                             - np.bincount(e[:, 1], weights=wt * t[:, k], minlength=n))
    reactions_h[free] = 0.0

    # path independence: uncut arcs must satisfy d_L - d_R = g
    unc = ~ig.arc_cut
    mism = np.linalg.norm(ig.d[ig.arc_left[unc]] - ig.d[ig.arc_right[unc]] - ig.g[ig.arc_edge[unc]], axis=1)
    integ = float(mism.max() / scale) if mism.size and scale > 0 else 0.0

    # dual faces: walk the dual edges around every free vertex
    inc_v = np.concatenate([i0, i1])
    inc_from = np.concatenate([ig.arc_right[drawn], ig.arc_left[drawn]])
    inc_to = np.concatenate([ig.arc_left[drawn], ig.arc_right[drawn]])
    inc_sign = np.concatenate([np.ones(len(drawn)), -np.ones(len(drawn))])
    inc_arc = np.concatenate([drawn, drawn])
    order = np.lexsort((inc_from, inc_v))
    inc_v, inc_from, inc_to, inc_sign, inc_arc = (inc_v[order], inc_from[order], inc_to[order], inc_sign[order],
                                                 inc_arc[order])
    vptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(inc_v, minlength=n), out=vptr[1:])
    deg_all = np.bincount(e[:, 0], minlength=n) + np.bincount(e[:, 1], minlength=n)
    deg = vptr[1:] - vptr[:-1]
    # successor of each incidence around its vertex: the incidence that leaves from the node this one reaches
    key_from = inc_v * nodes + inc_from
    key_to = inc_v * nodes + inc_to
    pos_s = np.minimum(np.searchsorted(key_from, key_to), max(len(key_from) - 1, 0))
    found = key_from[pos_s] == key_to if len(key_from) else np.zeros(0, dtype=bool)
    dup_from = np.zeros(len(key_from), dtype=bool)
    if len(key_from) > 1:
        dup_from[1:] = key_from[1:] == key_from[:-1]
    bad_v = np.bincount(inc_v, weights=(~found | dup_from).astype(float), minlength=n) > 0
    cut_v = np.bincount(inc_v, weights=ig.arc_cut[inc_arc].astype(float), minlength=n) > 0
    cand = free & (deg >= 3) & (deg == deg_all) & ~bad_v
    faces, face_vertex = [], []
    # vertices away from cuts: walk all rings at once, one step per column
    simple = np.flatnonzero(cand & ~cut_v)
    if simple.size:
        dmax = int(deg[simple].max())
        ring = -np.ones((simple.size, dmax), dtype=np.int64)
        cur = vptr[simple].copy()
        closed_at = np.full(simple.size, -1)
        for step in range(dmax):
            live = closed_at < 0
            ring[live, step] = inc_from[cur[live]]
            cur = np.where(live, pos_s[cur], cur)
            back = live & (cur == vptr[simple])
            closed_at[back] = step + 1
        ok = closed_at == deg[simple]
        for r in np.flatnonzero(ok).tolist():
            faces.append(ring[r, :closed_at[r]].tolist())
            face_vertex.append(int(simple[r]))
    # vertices on a cut: walk with the dual edge vectors, copying dual vertices beyond the cut
    for i in np.flatnonzero(cand & cut_v).tolist():
        lo, hi = int(vptr[i]), int(vptr[i + 1])
        q = lo
        ring = []
        at = nodes_pos[int(inc_from[lo])].copy()
        shifted = False
        for _ in range(hi - lo):
            node = int(inc_from[q])
            ring.append(copy_of(node, at) if shifted else node)
            a = int(inc_arc[q])
            nxt = at + inc_sign[q] * G[ig.arc_edge[a]]
            to = int(inc_to[q])
            if ig.arc_cut[a] or shifted:
                shifted = bool(np.linalg.norm(nxt - nodes_pos[to]) > 1e-9 * max(perim[i], 1e-300))
            at = nxt if shifted else nodes_pos[to].copy()
            q = int(pos_s[q])
            if q == lo:
                break
        if q == lo and len(ring) == hi - lo:
            faces.append(ring)
            face_vertex.append(i)
    if face_vertex:
        order_f = np.argsort(face_vertex, kind="stable")
        faces = [faces[k] for k in order_f]
        face_vertex = [face_vertex[k] for k in order_f]
    offsets = np.zeros(len(faces) + 1, dtype=np.int64)
    np.cumsum([len(f) for f in faces], out=offsets[1:])
    findices = np.asarray([v for f in faces for v in f], dtype=np.int64)

    axial = _axial(mesh, x, ig.w, forces)
    fe = ig.arc_edge[drawn].astype(np.int64)
    hforce = ig.w[fe] * np.linalg.norm(t[fe], axis=1)
    out = ForceDiagram(
        vertices=np.vstack(pos), vertex_kind=np.concatenate(kind), vertex_source=np.concatenate(source),
        edges=d_edges, form_edge=fe, force_density=ig.w[fe].copy(), horizontal_force=hforce,
        axial_force=axial[fe].copy(), edge_is_cut=cut_drawn.copy(), face_offsets=offsets, face_indices=findices,
        face_form_vertex=np.asarray(face_vertex, dtype=np.int64), closure_gaps=rel,
        dual_closure_max=float(rel.max()) if n else 0.0, integration_error_max=integ,
        cut_edges=ig.cut_edges.copy(), reactions_h=reactions_h, outer_runs=ig.outer_runs.copy(),
        convention=convention, orientation=ig.s, n_faces=ig.n_faces)
    for name in ("vertices", "vertex_kind", "vertex_source", "edges", "form_edge", "force_density",
                 "horizontal_force", "axial_force", "edge_is_cut", "face_offsets", "face_indices",
                 "face_form_vertex", "closure_gaps", "cut_edges", "reactions_h", "outer_runs"):
        getattr(out, name).setflags(write=False)
    return out


def _mag(x: float) -> int:
    return int(math.floor(math.log10(x))) if x > 0 else 0


def airy_lift(mesh: PolygonMesh, vertices, weights, fixed) -> AiryLift:
    """The Airy stress function of the network as a piecewise-linear lift of its form diagram.

    Parameters
    ----------
    mesh : PolygonMesh
    vertices : (n, 3) float64
        Network positions (m); only the plan enters.
    weights : (m,) float64
        Force densities (kN/m); inactive edges count as 0.
    fixed : (n,) bool

    Returns
    -------
    AiryLift
        Heights in kN·m, gradients (= perpendicular dual vertices) in kN; cut edges where the lift is torn.
    """
    ig = _integrate(mesh, vertices, weights, fixed)
    return _airy_from(mesh, ig)


def _airy_from(mesh: PolygonMesh, ig: _Integration) -> AiryLift:
    n, nf = mesh.n_vertices, ig.n_faces
    e = mesh.edges
    p = ig.p
    hf = mesh.halfedge_face
    fi = mesh.face_indices
    k = fi.size
    h = _corner_heights(mesh, p, ig.d, ig.c)
    corner_key = hf * n + fi
    korder = np.argsort(corner_key)
    skeys = corner_key[korder]

    def corner(f, v):
        return korder[np.searchsorted(skeys, f * n + v)]

    face_arcs = (ig.arc_left < nf) & (ig.arc_right < nf) & ~ig.arc_cut
    ae = ig.arc_edge[face_arcs]
    L, R = ig.arc_left[face_arcs], ig.arc_right[face_arcs]
    rows = np.concatenate([corner(L, e[ae, 0]), corner(L, e[ae, 1])])
    cols = np.concatenate([corner(R, e[ae, 0]), corner(R, e[ae, 1])])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(k, k))
    nv, label = connected_components(graph, directed=False)
    cnt = np.bincount(label, minlength=nv)
    mean_h = np.bincount(label, weights=h, minlength=nv) / np.maximum(cnt, 1)
    src = np.zeros(nv, dtype=np.int64)
    src[label] = fi
    diam = float(np.linalg.norm(p.max(axis=0) - p.min(axis=0))) if n else 0.0
    ref = float(np.abs(h).max()) + float(np.linalg.norm(ig.d, axis=1).max(initial=0.0)) * diam if k else 0.0
    cont = float(np.abs(h - mean_h[label]).max() / ref) if k and ref > 0 else 0.0
    verts = np.column_stack([p[src], mean_h])

    m = mesh.n_edges
    jumps = np.full((m, 2), np.nan)
    creases = np.full(m, np.nan)
    both = (mesh.edge_faces[:, 0] >= 0) & (mesh.edge_faces[:, 1] >= 0)
    ib = np.flatnonzero(both)
    jumps[ib] = ig.d[mesh.edge_faces[ib, 0]] - ig.d[mesh.edge_faces[ib, 1]]
    t = p[e[ib, 1]] - p[e[ib, 0]]
    tl = np.linalg.norm(t, axis=1)
    nl = ig.s * rotate_j(t) / np.where(tl > 0, tl, 1.0)[:, None]
    creases[ib] = np.einsum("ij,ij->i", jumps[ib], nl)
    out = AiryLift(vertices=verts, face_offsets=mesh.face_offsets.copy(), face_indices=label.astype(np.int64),
                   vertex_source=src, gradients=ig.d[:nf].copy(), offsets=ig.c[:nf].copy(), corner_heights=h,
                   jumps=jumps, creases=creases, continuity_error_max=cont, cut_edges=ig.cut_edges.copy(),
                   orientation=ig.s)
    for name in ("vertices", "face_offsets", "face_indices", "vertex_source", "gradients", "offsets",
                 "corner_heights", "jumps", "creases", "cut_edges"):
        getattr(out, name).setflags(write=False)
    return out


# ---------------------------------------------------------------------------------------------------- files
def _atomic_write_text(path, text: str) -> Path:
    """Write ``text`` atomically (:func:`formfind.io.atomic_write_text`), creating the folder."""
    from .io import atomic_write_text
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(path, text)


def _r(x) -> str:
    return repr(float(x))


def write_force_diagram_obj(path, fd: ForceDiagram) -> Path:
    """Write the force diagram as OBJ: ``v x y 0`` (kN), ``f`` closed dual faces, ``l`` every dual edge.

    Faces are those of free vertices (``face_form_vertex``, in order); lines follow ``fd.edges`` order, so line
    ``r`` is the dual edge of form edge ``fd.form_edge[r]``. Written atomically, floats with repr precision.
    """
    out = [f"# formfind force diagram ({fd.convention} convention, J(a, b) = (-b, a)); units kN",
           f"# {len(fd.vertices)} vertices, {len(fd.face_form_vertex)} dual faces, {len(fd.edges)} dual edges",
           f"# dual_closure_max {_r(fd.dual_closure_max)}"]
    body = (_floats("v", np.column_stack([fd.vertices, np.zeros(len(fd.vertices))]))
            + _face_block("f", np.diff(fd.face_offsets), (fd.face_indices + 1).tolist(), "%d")
            + ("l %d %d\n" * len(fd.edges)) % tuple((fd.edges + 1).ravel().tolist()))
    return _atomic_write_text(path, "\n".join(out) + "\n" + body)


def write_airy_obj(path, lift: AiryLift, z_scale: float = 1.0) -> Path:
    """Write the Airy lift as an OBJ polygon mesh: ``v x y z_scale*phi`` (m, m, kN·m), the form's faces."""
    out = ["# formfind Airy stress function: x, y in m, z = phi in kN*m"
           + ("" if z_scale == 1.0 else f" times {_r(z_scale)}"),
           f"# cut edges (torn): {len(lift.cut_edges)}"]
    v = lift.vertices
    body = (_floats("v", np.column_stack([v[:, 0], v[:, 1], z_scale * v[:, 2]]))
            + _face_block("f", np.diff(lift.face_offsets), (lift.face_indices + 1).tolist(), "%d"))
    return _atomic_write_text(path, "\n".join(out) + "\n" + body)


def write_force_diagram_vtp(path, fd: ForceDiagram) -> Path:
    """Write the force diagram as VTK polydata (``.vtp``): one line cell per dual edge, per-edge cell arrays
    ``form_edge``, ``force_density``, ``horizontal_force``, ``axial_force``, ``is_cut``. Needs pyvista."""
    import pyvista as pv

    path = Path(path)
    pts = np.column_stack([fd.vertices, np.zeros(len(fd.vertices))])
    lines = np.column_stack([np.full(len(fd.edges), 2), fd.edges]).ravel()
    poly = pv.PolyData(pts, lines=lines)
    poly.cell_data["form_edge"] = fd.form_edge
    poly.cell_data["force_density"] = fd.force_density
    poly.cell_data["horizontal_force"] = fd.horizontal_force
    poly.cell_data["axial_force"] = fd.axial_force
    poly.cell_data["is_cut"] = fd.edge_is_cut.astype(np.uint8)
    poly.point_data["vertex_kind"] = fd.vertex_kind
    path.parent.mkdir(parents=True, exist_ok=True)
    fdn, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".vtp", dir=path.parent)
    os.close(fdn)
    try:
        poly.save(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def diagrams_record(mesh: PolygonMesh, vertices, fixed, fd: ForceDiagram, lift: AiryLift | None = None) -> dict:
    """A JSON-ready record of the form and force diagrams with the edge correspondence (see
    :func:`write_diagrams_json`)."""
    x = np.asarray(vertices, dtype=np.float64)
    e = mesh.edges
    rec = {
        "schema_version": SCHEMA_VERSION,
        "kind": "formfind.diagrams",
        "convention": fd.convention,
        "rotation": "J(a, b) = (-b, a)",
        "orientation": int(fd.orientation),
        "units": {"form": "m", "force": "kN", "force_density": "kN/m", "airy": "kN*m"},
        "dual_closure_max": float(fd.dual_closure_max),
        "integration_error_max": float(fd.integration_error_max),
        "cut_edges": fd.cut_edges.tolist(),
        "form": {
            "vertices": x[:, :2].tolist(),
            "z": x[:, 2].tolist() if x.shape[1] == 3 else [0.0] * len(x),
            "edges": e.tolist(),
            "faces": _face_lists(mesh.face_offsets, mesh.face_indices),
            "fixed": np.asarray(fixed, dtype=bool).tolist(),
            "reactions_h": fd.reactions_h.tolist(),
            "closure_gaps": fd.closure_gaps.tolist(),
        },
        "force": {
            "vertices": fd.vertices.tolist(),
            "vertex_kind": fd.vertex_kind.tolist(),
            "vertex_source": fd.vertex_source.tolist(),
            "edges": fd.edges.tolist(),
            "faces": _face_lists(fd.face_offsets, fd.face_indices),
            "face_form_vertex": fd.face_form_vertex.tolist(),
            "outer_runs": fd.outer_runs.tolist(),
        },
        "edges": {
            "form_edge": fd.form_edge.tolist(),
            "force_density": fd.force_density.tolist(),
            "horizontal_force": fd.horizontal_force.tolist(),
            "axial_force": fd.axial_force.tolist(),
            "is_cut": fd.edge_is_cut.tolist(),
        },
    }
    if lift is not None:
        rec["airy"] = {"vertices": lift.vertices.tolist(), "vertex_source": lift.vertex_source.tolist(),
                       "faces": _face_lists(lift.face_offsets, lift.face_indices),
                       "continuity_error_max": float(lift.continuity_error_max)}
    return rec


def write_diagrams_json(path, mesh: PolygonMesh, vertices, fixed, fd: ForceDiagram,
                        lift: AiryLift | None = None) -> Path:
    """Write ``diagrams.json``: form and force diagrams, per-edge data and the edge correspondence.

    ``edges.form_edge[r]`` is the form edge (index into ``form.edges``) of force edge ``force.edges[r]``.
    Floats are written by the json module (``repr``: they read back bit-identical).
    """
    return _atomic_write_text(path, json.dumps(diagrams_record(mesh, vertices, fixed, fd, lift)) + "\n")


# ------------------------------------------------------------------------------------------- SVG
_RAMP = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=float)


_HEX_BYTE = np.array([f"{b:02x}" for b in range(256)], dtype=object)


def _colours(u: np.ndarray) -> np.ndarray:
    """(k,) object array of ``#rrggbb`` strings: the ramp's colours at ``u`` (k,), clipped to [0, 1]; the
    channels are rounded half to even, as Python's ``round``."""
    u = np.minimum(np.maximum(np.asarray(u, dtype=np.float64), 0.0), 1.0) * (len(_RAMP) - 1)
    k = np.minimum(u.astype(np.int64), len(_RAMP) - 2)
    c = _RAMP[k] + (u - k)[:, None] * (_RAMP[k + 1] - _RAMP[k])
    b = np.rint(c).astype(np.int64)
    return "#" + _HEX_BYTE[b[:, 0]] + _HEX_BYTE[b[:, 1]] + _HEX_BYTE[b[:, 2]]


def _nice(x: float) -> float:
    if x <= 0:
        return 1.0
    e = 10 ** math.floor(math.log10(x))
    for f in (5, 2, 1):
        if f * e <= x:
            return f * e
    return e


def _panel(segs: np.ndarray, values: np.ndarray, vmax: float, ox: float, title: str, unit: str,
           dashed: np.ndarray, box=(560.0, 470.0), points=None) -> list[str]:
    out = []
    pts = segs.reshape(-1, 2)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    ext = hi - lo
    k = min(box[0] / ext[0] if ext[0] > 0 else math.inf, box[1] / ext[1] if ext[1] > 0 else math.inf)
    if not math.isfinite(k):
        k = 1.0
    cx, cy = ox + 20 + 0.5 * (box[0] - k * (hi[0] - lo[0])), 60 + 0.5 * (box[1] - k * (hi[1] - lo[1]))

    def tx(q):
        return cx + k * (q[..., 0] - lo[0]), cy + k * (hi[1] - q[..., 1])
    out.append(f'<text x="{ox + 20:.1f}" y="30" font-size="16" font-family="sans-serif">{title}</text>')
    out.append('<g stroke-linecap="round">')
    order = np.argsort(values, kind="stable")
    if order.size:
        # one element an edge, lightest first; formatted by one %-operation over all of them (a Python loop
        # over 4e5 edges of a 1e5-vertex vault took 12 s for the two panels)
        ends = segs[order]
        x1, y1 = tx(ends[:, 0])
        x2, y2 = tx(ends[:, 1])
        u = values[order] / vmax if vmax > 0 else np.zeros(order.size)
        dash = np.where(np.asarray(dashed, dtype=bool)[order], ' stroke-dasharray="4 3"', "")
        out.append(_rows('<line x1="%.2f" y1="%.2f" x2="%.2f" y2="%.2f" stroke="%s" stroke-width="%.2f"%s/>',
                         [x1.tolist(), y1.tolist(), x2.tolist(), y2.tolist(), _colours(u), (0.5 + 4.5 * u).tolist(),
                          dash.tolist()])[:-1])
    out.append("</g>")
    if points is not None and len(points):
        for q in points:
            px, py = tx(q)
            out.append(f'<rect x="{px - 3:.2f}" y="{py - 3:.2f}" width="6" height="6" fill="#d62728"/>')
    # scale bar
    length = _nice(0.25 * (box[0] / k))
    y = 60 + box[1] + 25
    x0 = ox + 20
    out.append(f'<line x1="{x0:.1f}" y1="{y:.1f}" x2="{x0 + k * length:.1f}" y2="{y:.1f}" stroke="black" '
               f'stroke-width="2"/>')
    out.append(f'<text x="{x0:.1f}" y="{y + 16:.1f}" font-size="12" font-family="sans-serif">'
               f'{length:g} {unit}</text>')
    return out


def write_force_diagram_svg(path, mesh: PolygonMesh, vertices, fixed, fd: ForceDiagram) -> Path:
    """Write an SVG with the form diagram (left) and force diagram (right) side by side.

    Both panels draw every active edge with line width and colour (viridis-like ramp) by its horizontal force,
    on a common force scale; cut edges are dashed, supports are red squares; each panel has a scale bar (m,
    kN) and the colour ramp is labelled in kN. Plain text SVG, no dependencies.
    """
    x = np.asarray(vertices, dtype=np.float64)
    p = x[:, :2]
    e = mesh.edges[fd.form_edge]
    form_segs = np.stack([p[e[:, 0]], p[e[:, 1]]], axis=1) if len(e) else np.zeros((1, 2, 2))
    force_segs = np.stack([fd.vertices[fd.edges[:, 0]], fd.vertices[fd.edges[:, 1]]], axis=1) if len(e) \
        else np.zeros((1, 2, 2))
    vals = fd.horizontal_force if len(e) else np.zeros(1)
    dashed = fd.edge_is_cut if len(e) else np.zeros(1, dtype=bool)
    vmax = float(vals.max()) if vals.size else 0.0
    W, H = 1200, 600
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}">',
           '<rect width="100%" height="100%" fill="white"/>']
    sup = p[np.asarray(fixed, dtype=bool) & mesh.referenced]
    out += _panel(form_segs, vals, vmax, 0.0, "Form diagram (plan)", "m", dashed, points=sup)
    out += _panel(force_segs, vals, vmax, 600.0, f"Force diagram ({fd.convention})", "kN", dashed)
    # colour legend
    for q, colour in enumerate(_colours(np.arange(50) / 49)):
        out.append(f'<rect x="{900 + 4 * q}" y="{H - 30}" width="4" height="10" fill="{colour}"/>')
    out.append(f'<text x="{895}" y="{H - 21}" font-size="11" text-anchor="end" font-family="sans-serif">'
               f'horizontal force 0</text>')
    out.append(f'<text x="{1105}" y="{H - 21}" font-size="11" font-family="sans-serif">{vmax:.4g} kN</text>')
    out.append(f'<text x="600" y="{H - 8}" font-size="11" text-anchor="middle" font-family="sans-serif">'
               f'dual_closure_max = {fd.dual_closure_max:.3g}</text>')
    out.append("</svg>")
    return _atomic_write_text(path, "\n".join(out) + "\n")


# ------------------------------------------------------------------------------------------- COMPAS
def _face_lists(offsets: np.ndarray, indices: np.ndarray) -> list[list[int]]:
    """Faces as lists of ints from offsets (f + 1,) and indices: slices of one list (a NumPy split and a
    ``tolist`` a face took 3 s for the 2e5 faces of a 1e5-vertex result's diagrams)."""
    flat = np.asarray(indices).tolist()
    bounds = np.asarray(offsets).tolist()
    return [flat[a:b] for a, b in zip(bounds[:-1], bounds[1:])]


def compas_form_diagram_data(mesh: PolygonMesh, vertices, weights, fixed, loads=None, forces=None) -> dict:
    """A COMPAS 2 JSON document of the form diagram (``compas_tna.diagrams/FormDiagram``, a Mesh).

    Layout (COMPAS 2 ``Data.__jsondump__`` of a ``Mesh``): ``{"dtype": ..., "data": {"attributes",
    "default_vertex_attributes", "default_edge_attributes", "default_face_attributes", "vertex": {"0": {x, y, z,
    ...}}, "face": {"0": [vertex ids]}, "facedata": {"0": {}}, "edgedata": {"(u, v)": {...}}, "max_vertex",
    "max_face"}, "name": ...}``, edge keys ``str((u, v))`` with ``u < v`` (how COMPAS 2 keys edge data).
    Vertex attributes follow compas_tna: ``is_support``, ``is_fixed``, ``pz`` (load, kN, downward positive,
    as compas_tna's ``pz`` and CONTRACT.md), ``_rx, _ry, _rz`` (reaction at supports, kN); edge attributes ``q`` (force density), ``_f`` (axial force), ``_h`` (horizontal force), ``_l``
    (length), ``_is_edge`` (False for inactive edges). Written without compas (json module only).
    """
    x = np.asarray(vertices, dtype=np.float64)
    if x.shape[1] == 2:
        x = np.column_stack([x, np.zeros(len(x))])
    fx = np.asarray(fixed, dtype=bool)
    e = mesh.edges
    active = active_edge_mask(e, fx)
    w = np.where(active, np.asarray(weights, dtype=np.float64), 0.0)
    ev = x[e[:, 1]] - x[e[:, 0]]
    length = np.linalg.norm(ev, axis=1)
    axial = _axial(mesh, x, w, forces)
    horiz = w * np.linalg.norm(ev[:, :2], axis=1)
    F = np.zeros(len(x)) if loads is None else np.asarray(loads, dtype=np.float64)
    n = len(x)
    r = np.zeros((n, 3))
    for k in range(3):
        r[:, k] = np.bincount(e[:, 0], weights=w * ev[:, k], minlength=n) - np.bincount(e[:, 1], weights=w * ev[:, k],
                                                                                      minlength=n)
    r[:, 2] += F
    r[~fx] = 0.0
    ids = np.flatnonzero(mesh.referenced)
    vertex = {str(i): {"x": a, "y": b, "z": c, "pz": p, "is_support": s, "is_fixed": s, "_rx": rx, "_ry": ry, "_rz": rz}
              for i, a, b, c, p, s, rx, ry, rz in zip(ids.tolist(), *x[ids].T.tolist(), F[ids].tolist(),
                                                      fx[ids].tolist(), *r[ids].T.tolist())}
    face = {str(t): f for t, f in enumerate(_face_lists(mesh.face_offsets, mesh.face_indices))}
    edgedata = {f"({a}, {b})": {"q": q, "_f": f, "_h": h, "_l": ln, "_is_edge": act}
                for (a, b), q, f, h, ln, act in zip(e.tolist(), w.tolist(), axial.tolist(), horiz.tolist(),
                                                     length.tolist(), active.tolist())}
    data = {
        "attributes": {"name": "FormDiagram"},
        "default_vertex_attributes": {"x": 0.0, "y": 0.0, "z": 0.0, "px": 0.0, "py": 0.0, "pz": 0.0, "t": 1.0,
                                      "is_support": False, "is_fixed": False, "_rx": 0.0, "_ry": 0.0, "_rz": 0.0},
        "default_edge_attributes": {"q": 1.0, "lmin": 0.0, "lmax": 1e7, "hmin": 0.0, "hmax": 1e7, "_h": 0.0,
                                    "_f": 0.0, "_l": 0.0, "_a": 0.0, "_is_edge": True, "_is_tension": False},
        "default_face_attributes": {"_is_loaded": True},
        "vertex": vertex,
        "face": face,
        "facedata": {k: {} for k in face},
        "edgedata": edgedata,
        "max_vertex": int(max((int(k) for k in vertex), default=-1)),
        "max_face": len(face) - 1,
    }
    return {"dtype": "compas_tna.diagrams/FormDiagram", "data": data, "name": "FormDiagram"}


def compas_force_diagram_data(fd: ForceDiagram) -> dict:
    """A COMPAS 2 JSON document of the force diagram (``compas_tna.diagrams/ForceDiagram``, a Mesh).

    Vertices are the dual vertices that the closed dual faces use (x, y in kN, z = 0) plus attributes
    ``kind`` and ``source`` (form face, or outer run); faces are the closed dual faces (>= 3 vertices) keyed by
    the free form vertex they belong to; ``edgedata`` keys ``"(u, v)"`` (``u < v``) carry ``form_edge``,
    ``q``, ``_l`` (= horizontal force) and ``_f`` (axial force) for every dual edge between two used vertices.
    """
    used = np.unique(np.r_[fd.face_indices, fd.edges.ravel()]) if len(fd.edges) else np.zeros(0, dtype=np.int64)
    vertex = {str(v): {"x": a, "y": b, "z": 0.0, "kind": k, "source": src}
              for v, a, b, k, src in zip(used.tolist(), *fd.vertices[used].T.tolist(),
                                         np.asarray(fd.vertex_kind)[used].tolist(),
                                         np.asarray(fd.vertex_source)[used].tolist())}
    face = {str(i): f for i, f in zip(fd.face_form_vertex.tolist(), _face_lists(fd.face_offsets, fd.face_indices))
            if len(f) >= 3}
    ends = np.sort(fd.edges, axis=1).tolist() if len(fd.edges) else []
    edgedata = {f"({u}, {v})": {"form_edge": g, "q": q, "_l": h, "_f": f, "_is_cut": cut}
                for (u, v), g, q, h, f, cut in zip(ends, fd.form_edge.tolist(), fd.force_density.tolist(),
                                                   fd.horizontal_force.tolist(), fd.axial_force.tolist(),
                                                   fd.edge_is_cut.tolist())}
    data = {
        "attributes": {"name": "ForceDiagram", "convention": fd.convention},
        "default_vertex_attributes": {"x": 0.0, "y": 0.0, "z": 0.0, "is_fixed": False},
        "default_edge_attributes": {"lmin": 0.0, "lmax": 1e7, "_l": 0.0, "_is_edge": True},
        "default_face_attributes": {},
        "vertex": vertex,
        "face": face,
        "facedata": {k: {} for k in face},
        "edgedata": edgedata,
        "max_vertex": int(used.max()) if used.size else -1,
        "max_face": int(max((int(k) for k in face), default=-1)),
    }
    return {"dtype": "compas_tna.diagrams/ForceDiagram", "data": data, "name": "ForceDiagram"}


def write_compas_json(path, document: dict) -> Path:
    """Write a COMPAS JSON document (from :func:`compas_form_diagram_data` / :func:`compas_force_diagram_data`)
    atomically with the json module."""
    return _atomic_write_text(path, json.dumps(document) + "\n")


# ------------------------------------------------------------------------------------------- all at once
def write_diagrams(outdir, mesh: PolygonMesh, vertices, weights, fixed, forces=None,
                   convention: str = "perpendicular", compas: bool = False, loads=None, svg: bool = True) -> float:
    """Write ``force_diagram.obj``, ``force_diagram.svg`` (with ``svg=True``), ``diagrams.json``, ``airy.obj`` (and
    ``force_diagram.vtp`` when pyvista imports; ``form_diagram.compas.json`` and ``force_diagram.compas.json``
    with ``compas=True``) into ``outdir``. Every file is written atomically.

    Parameters
    ----------
    outdir : path
    mesh, vertices, weights, fixed : as in :func:`force_diagram`
    forces : (m,) float64 or dict, optional
        Axial forces (kN) to carry with the edges (default ``w |x_j - x_i|``).
    convention : {"perpendicular", "parallel"}
    compas : bool
        Also write the COMPAS form/force diagram JSON documents.
    svg : bool
        Write ``force_diagram.svg`` (a picture: one element an edge, 370 MB at 1e6 vertices).
    loads : (n,) float64, optional
        Vertex loads (kN, downward positive) for the COMPAS form diagram.

    Returns
    -------
    float
        ``dual_closure_max``.
    """
    return write_diagrams_returning_dual(outdir, mesh, vertices, weights, fixed, forces=forces, convention=convention,
                                         compas=compas, loads=loads, svg=svg)[0]


def write_diagrams_returning_dual(outdir, mesh: PolygonMesh, vertices, weights, fixed, forces=None,
                                  convention: str = "perpendicular", compas: bool = False, loads=None,
                                  svg: bool = True) -> tuple[float, ForceDiagram]:
    """:func:`write_diagrams`, returning ``(dual_closure_max, force diagram)``: the result folder draws
    force_diagram.png from the same force diagram (computing it again took 7 s at 1e6 vertices)."""
    if convention not in CONVENTIONS:
        raise OptionError(f"unknown convention {convention!r}{did_you_mean(convention, CONVENTIONS)}; "
                          f"use one of {', '.join(CONVENTIONS)}")
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    ig = _integrate(mesh, vertices, weights, fixed)
    x = np.asarray(vertices, dtype=np.float64)
    fd = _force_from(mesh, ig, x, convention, forces)
    lift = _airy_from(mesh, ig)
    write_force_diagram_obj(outdir / "force_diagram.obj", fd)
    if svg:
        write_force_diagram_svg(outdir / "force_diagram.svg", mesh, x, fixed, fd)
    write_diagrams_json(outdir / "diagrams.json", mesh, x, fixed, fd, lift)
    write_airy_obj(outdir / "airy.obj", lift)
    try:
        write_force_diagram_vtp(outdir / "force_diagram.vtp", fd)
    except ImportError:  # pyvista / vtk not importable: the .vtp is optional
        pass
    if compas:
        write_compas_json(outdir / "form_diagram.compas.json",
                          compas_form_diagram_data(mesh, x, weights, fixed, loads=loads, forces=forces))
        write_compas_json(outdir / "force_diagram.compas.json", compas_force_diagram_data(fd))
    return float(fd.dual_closure_max), fd
