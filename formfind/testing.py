"""Test meshes for the perfect-Laplacian experiments (Herholz et al., Section 5), seeded and reproducible.

Every generator takes ``rng``: a :class:`numpy.random.Generator`, an int seed, or None (seed 0), and returns a
:class:`~formfind.mesh.PolygonMesh` with counter-clockwise faces (seen from above for planar meshes).

Planar classes (boundary vertices on the unit square's sides or on the unit circle, so the boundary is convex):

* :func:`delaunay_square`, :func:`delaunay_disc`: random Delaunay triangulations with about 50 vertices;
* :func:`flip_edges` / :func:`flipped_delaunay`: the same with about 20 % of the interior edges flipped (a flip is
  done only when both new triangles are positively oriented, with area at least ``min_area_ratio`` of the mean
  triangle area, so no sliver is introduced; the boundary is never touched);
* :func:`merge_faces` / :func:`polygon_mesh`: polygon meshes made by removing interior edges of a Delaunay mesh
  (merging faces), either keeping every face strictly convex or making some faces non-convex;
* :func:`schoenhardt_shadow`: Figure 2, 6 vertices, no perfect Laplacian;
* :func:`planar_grid`: a regular grid (quads or triangles).

Meshes in space: :func:`spherical_cap_quads` (noisy, quad faces), :func:`spherical_cap_triangles` (a cap of
given half-angle, 60 degrees by default).

Helpers: :func:`face_turning` (signed turning angles of every face corner; a face is convex when all are >= 0)
and :func:`nonconvex_faces`; :func:`sss_text`, a mesh with stored loads and pins as a ``.sss`` file.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay

from .mesh import PolygonMesh

__all__ = ["as_rng", "delaunay_square", "delaunay_disc", "delaunay", "flip_edges", "flipped_delaunay",
           "merge_faces", "polygon_mesh", "schoenhardt_shadow", "planar_grid", "spherical_cap_quads",
           "spherical_cap_triangles", "face_turning", "nonconvex_faces", "MESH_CLASSES", "make_class_mesh",
           "sss_text"]


def as_rng(rng=None) -> np.random.Generator:
    """A numpy Generator from a Generator, an int seed or None (seed 0)."""
    if isinstance(rng, np.random.Generator):
        return rng
    return np.random.default_rng(0 if rng is None else rng)


# ---------------------------------------------------------------------------------------------- point sets
def _dart_throw(rng, sampler, inside_ok, n, d_min, fixed_pts, max_batches=200):
    """Up to ``n`` points from ``sampler(k)`` at least ``d_min`` from each other and from ``fixed_pts``."""
    pts = np.zeros((0, 2))
    ref = np.asarray(fixed_pts, dtype=np.float64).reshape(-1, 2)
    for _ in range(max_batches):
        cand = sampler(4 * n)
        cand = cand[inside_ok(cand)]
        # distance to the fixed points, vectorised; mutual distances resolved greedily
        if len(ref):
            dmin_ref = np.min(np.linalg.norm(cand[:, None, :] - ref[None, :, :], axis=2), axis=1)
            cand = cand[dmin_ref >= d_min]
        for c in cand:
            if len(pts) >= n:
                break
            if len(pts) == 0 or np.min(np.linalg.norm(pts - c, axis=1)) >= d_min:
                pts = np.vstack([pts, c])
        if len(pts) >= n:
            break
    return pts


def _triangulate(points2d: np.ndarray) -> np.ndarray:
    """Delaunay triangles (CCW), degenerate (zero-area) ones removed."""
    tri = Delaunay(points2d)
    F = tri.simplices.astype(np.int64)
    p = points2d
    a = 0.5 * ((p[F[:, 1], 0] - p[F[:, 0], 0]) * (p[F[:, 2], 1] - p[F[:, 0], 1])
               - (p[F[:, 1], 1] - p[F[:, 0], 1]) * (p[F[:, 2], 0] - p[F[:, 0], 0]))
    F = np.where((a < 0)[:, None], F[:, [0, 2, 1]], F)
    keep = np.abs(a) > 1e-10 * np.abs(a).mean()
    return F[keep]


def _to_mesh(p2: np.ndarray, faces) -> PolygonMesh:
    return PolygonMesh.from_faces(np.column_stack([p2, np.zeros(len(p2))]), faces)


def delaunay_square(n: int = 50, rng=None, per_side: int | None = None) -> PolygonMesh:
    """Random Delaunay triangulation of the unit square [0, 1]² with about ``n`` vertices.

    ``per_side`` points (default ``round(sqrt(n) - 1)``) lie on each side between the corners (randomly placed,
    kept apart), so the boundary is the square itself (convex, with straight sides); the rest are interior
    points at least half the mean spacing from each other and from the boundary.
    """
    rng = as_rng(rng)
    k = int(round(np.sqrt(n) - 1)) if per_side is None else int(per_side)
    n_int = max(n - 4 - 4 * k, 1)
    spacing = 1.0 / np.sqrt(n)
    # side points: jittered uniform positions in (0, 1)
    t = (np.arange(1, k + 1)[None, :] + rng.uniform(-0.3, 0.3, size=(4, k))) / (k + 1)
    corners = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    sides = []
    for s in range(4):
        a, b = corners[s], corners[(s + 1) % 4]
        sides.append(a[None, :] + t[s][:, None] * (b - a)[None, :])
    boundary = np.vstack([corners] + sides)
    margin = 0.5 * spacing
    interior = _dart_throw(rng, lambda m: rng.uniform(margin, 1 - margin, size=(m, 2)),
                           lambda c: np.ones(len(c), dtype=bool), n_int, 0.5 * spacing, boundary)
    p = np.vstack([boundary, interior])
    return _to_mesh(p, _triangulate(p))


def delaunay_disc(n: int = 50, rng=None, n_boundary: int | None = None) -> PolygonMesh:
    """Random Delaunay triangulation of the unit disc with about ``n`` vertices.

    ``n_boundary`` points (default ``round(2.2 sqrt(n))``) on the unit circle at jittered equal angles (strictly
    convex boundary), the rest inside at least half the mean spacing from each other and from the circle.
    """
    rng = as_rng(rng)
    nb = int(round(2.2 * np.sqrt(n))) if n_boundary is None else int(n_boundary)
    n_int = max(n - nb, 1)
    spacing = np.sqrt(np.pi / n)
    ang = 2 * np.pi * (np.arange(nb) + rng.uniform(-0.3, 0.3, size=nb)) / nb
    boundary = np.column_stack([np.cos(ang), np.sin(ang)])
    r_max = 1.0 - 0.5 * spacing

    def sampler(m):
        r = r_max * np.sqrt(rng.uniform(0, 1, size=m))
        phi = rng.uniform(0, 2 * np.pi, size=m)
        return np.column_stack([r * np.cos(phi), r * np.sin(phi)])

    interior = _dart_throw(rng, sampler, lambda c: np.ones(len(c), dtype=bool), n_int, 0.5 * spacing, boundary)
    p = np.vstack([boundary, interior])
    return _to_mesh(p, _triangulate(p))


def delaunay(kind: str = "square", n: int = 50, rng=None) -> PolygonMesh:
    """:func:`delaunay_square` (``kind="square"``) or :func:`delaunay_disc` (``"disc"``)."""
    if kind == "square":
        return delaunay_square(n, rng)
    if kind == "disc":
        return delaunay_disc(n, rng)
    raise ValueError(f"kind must be 'square' or 'disc', got {kind!r}")


# ---------------------------------------------------------------------------------------------- edge flips
def _signed_area(p, a, b, c):
    return 0.5 * ((p[b, 0] - p[a, 0]) * (p[c, 1] - p[a, 1]) - (p[b, 1] - p[a, 1]) * (p[c, 0] - p[a, 0]))


def flip_edges(mesh: PolygonMesh, fraction: float = 0.2, rng=None, min_area_ratio: float = 1e-2,
               return_count: bool = False):
    """Flip about ``fraction`` of the interior edges of a planar triangle mesh.

    Candidate edges (interior edges of the input) are visited in random order; an edge is flipped when both new
    triangles are positively oriented with area >= ``min_area_ratio`` times the mean triangle area and the new
    diagonal is not already an edge. Boundary edges are never flipped, so the boundary is preserved. Stops after
    ``round(fraction * n_interior_edges)`` flips (fewer if not enough edges can be flipped).
    """
    rng = as_rng(rng)
    F = np.array(mesh.face_indices.reshape(-1, 3))
    p = mesh.vertices[:, :2]
    interior = np.flatnonzero(~mesh.boundary_edge_mask)
    target = int(round(fraction * len(interior)))
    mean_area = float(np.abs(mesh.face_plan_areas()).mean())
    edge_set = {tuple(e) for e in mesh.edges.tolist()}
    # directed half-edge -> face
    he_face = {}
    for f, (a, b, c) in enumerate(F.tolist()):
        he_face[(a, b)] = f
        he_face[(b, c)] = f
        he_face[(c, a)] = f
    flipped = 0
    for e in rng.permutation(interior):
        if flipped >= target:
            break
        a, b = (int(v) for v in mesh.edges[e])
        if (a, b) not in he_face or (b, a) not in he_face:
            continue  # no longer an edge (cannot happen for original edges, kept for safety)
        f, g = he_face[(a, b)], he_face[(b, a)]
        c = int(next(v for v in F[f] if v != a and v != b))   # left of a -> b
        d = int(next(v for v in F[g] if v != a and v != b))   # right of a -> b
        if (min(c, d), max(c, d)) in edge_set:
            continue
        if (_signed_area(p, a, d, c) < min_area_ratio * mean_area
                or _signed_area(p, d, b, c) < min_area_ratio * mean_area):
            continue
        for h in ((a, b), (b, c), (c, a), (b, a), (a, d), (d, b)):
            he_face.pop(h, None)
        F[f] = (a, d, c)
        F[g] = (d, b, c)
        for fi in (f, g):
            x, y, z = F[fi].tolist()
            he_face[(x, y)] = fi
            he_face[(y, z)] = fi
            he_face[(z, x)] = fi
        edge_set.discard((min(a, b), max(a, b)))
        edge_set.add((min(c, d), max(c, d)))
        flipped += 1
    out = PolygonMesh.from_faces(mesh.vertices, F)
    return (out, flipped) if return_count else out


def flipped_delaunay(kind: str = "square", n: int = 50, fraction: float = 0.2, rng=None) -> PolygonMesh:
    """A random Delaunay mesh (:func:`delaunay`) with about ``fraction`` of its interior edges flipped."""
    rng = as_rng(rng)
    return flip_edges(delaunay(kind, n, rng), fraction, rng)


# ---------------------------------------------------------------------------------------------- face merges
def face_turning(mesh: PolygonMesh, vertices: np.ndarray | None = None) -> np.ndarray:
    """(k,) signed turning angle (radians) at every face corner, in ``mesh.face_indices`` order (planar, xy).

    Positive = left turn for a counter-clockwise face; a face is convex when all its corners turn by >= 0 and
    strictly convex when all turn by > 0. The sign is taken relative to each face's input orientation.
    """
    v = mesh.vertices if vertices is None else np.asarray(vertices)
    he = mesh.halfedges
    off = mesh.face_offsets
    idx = mesh.face_indices
    prev = np.arange(-1, idx.size - 1, dtype=np.int64)
    prev[off[:-1]] = off[1:] - 1
    d_in = v[he[prev, 1], :2] - v[he[prev, 0], :2]    # previous half-edge, ending at this corner
    d_out = v[he[:, 1], :2] - v[he[:, 0], :2]         # this corner's outgoing half-edge
    cross = d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0]
    dot = np.einsum("ij,ij->i", d_in, d_out)
    sign = np.where(mesh.face_plan_areas() >= 0, 1.0, -1.0)[mesh.halfedge_face]
    return np.arctan2(sign * cross, dot)


def nonconvex_faces(mesh: PolygonMesh, vertices: np.ndarray | None = None, tol: float = 1e-9) -> np.ndarray:
    """Indices of faces with a corner turning by less than ``-tol`` radians (a reflex corner)."""
    t = face_turning(mesh, vertices)
    bad = np.zeros(mesh.n_faces, dtype=bool)
    np.logical_or.at(bad, mesh.halfedge_face, t < -tol)
    return np.flatnonzero(bad)


def _turns(p2, poly):
    q = p2[poly]
    d_in = q - np.roll(q, 1, axis=0)
    d_out = np.roll(q, -1, axis=0) - q
    cross = d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0]
    return np.arctan2(cross, np.einsum("ij,ij->i", d_in, d_out))


def merge_faces(mesh: PolygonMesh, fraction: float = 0.25, convex: bool = True, rng=None,
                n_nonconvex: int | None = None, min_turn: float = 0.05) -> PolygonMesh:
    """Remove about ``fraction`` of the interior edges of a planar mesh, merging the two faces of each.

    ``convex=True``: a merge is done only when the merged face is strictly convex (every corner turns by more
    than ``min_turn`` radians). ``convex=False``: first ``n_nonconvex`` (default: a tenth of the faces, at least
    one) merges of two triangles whose union is non-convex (one reflex corner turning by less than
    ``-min_turn``, no near-straight corner), then convex merges up to the fraction. Every merge keeps the mesh
    valid: the two faces share exactly that edge, and interior vertices keep degree >= 3.
    """
    rng = as_rng(rng)
    p2 = mesh.vertices[:, :2]
    faces = [list(map(int, f)) for f in mesh.faces]
    interior = np.flatnonzero(~mesh.boundary_edge_mask)
    bnd = mesh.boundary_vertex_mask
    degree = mesh.vertex_degree.astype(np.int64).copy()
    target = int(round(fraction * len(interior)))
    he_face = {}
    for f, face in enumerate(faces):
        for i in range(len(face)):
            he_face[(face[i], face[(i + 1) % len(face)])] = f
    alive = [True] * len(faces)
    removed = 0

    def try_merge(e, want_convex):
        a, b = (int(v) for v in mesh.edges[e])
        if (a, b) not in he_face or (b, a) not in he_face:
            return False
        f, g = he_face[(a, b)], he_face[(b, a)]
        if f == g:
            return False
        F, G = faces[f], faces[g]
        if len(set(F) & set(G)) != 2:
            return False
        if not want_convex and (len(F) != 3 or len(G) != 3):
            return False
        for v in (a, b):
            if not bnd[v] and degree[v] - 1 < 3:
                return False
        i = F.index(b)
        f_rot = F[i:] + F[:i]            # b ... a
        j = G.index(a)
        g_rot = G[j:] + G[:j]            # a ... b
        merged = f_rot + g_rot[1:-1]
        t = _turns(p2, merged)
        if want_convex:
            if t.min() <= min_turn:
                return False
        else:
            if np.abs(t).min() <= min_turn or t.min() >= -min_turn:
                return False
        # apply
        for face in (F, G):
            for k in range(len(face)):
                he_face.pop((face[k], face[(k + 1) % len(face)]), None)
        faces[f] = merged
        alive[g] = False
        for k in range(len(merged)):
            he_face[(merged[k], merged[(k + 1) % len(merged)])] = f
        degree[a] -= 1
        degree[b] -= 1
        return True

    order = rng.permutation(interior)
    if not convex:
        want = max(1, mesh.n_faces // 10) if n_nonconvex is None else int(n_nonconvex)
        done = 0
        for e in order:
            if done >= want:
                break
            if try_merge(e, False):
                done += 1
                removed += 1
    for e in rng.permutation(interior):
        if removed >= target:
            break
        if try_merge(e, True):
            removed += 1
    return PolygonMesh.from_faces(mesh.vertices, [f for f, ok in zip(faces, alive) if ok])


def polygon_mesh(kind: str = "square", n: int = 50, convex: bool = True, fraction: float = 0.25,
                 rng=None) -> PolygonMesh:
    """A random Delaunay mesh with about ``fraction`` of its interior edges removed (:func:`merge_faces`)."""
    rng = as_rng(rng)
    return merge_faces(delaunay(kind, n, rng), fraction=fraction, convex=convex, rng=rng)


# ---------------------------------------------------------------------------------------------- fixed meshes
def schoenhardt_shadow(inner_radius: float = 0.45, twist_deg: float = 10.0) -> PolygonMesh:
    """The shadow of the Schönhardt polyhedron (Figure 2): a triangle with a smaller rotated triangle inside.

    Vertices 0-2: the outer triangle (circumradius 1), 3-5: the inner triangle (circumradius ``inner_radius``)
    rotated by ``twist_deg`` counter-clockwise. The annulus between them is cut by the diagonals
    ``(outer_i, inner_{i+1})`` — twisted against the rotation — into six triangles, plus the inner triangle: 7
    triangles, all positively oriented. No positive stress can hold the inner vertices in place (the triangulation is
    not regular), so the mesh admits no perfect Laplacian.
    """
    ang = np.deg2rad(90 + 120 * np.arange(3))
    outer = np.column_stack([np.cos(ang), np.sin(ang)])
    ang_in = ang + np.deg2rad(twist_deg)
    inner = inner_radius * np.column_stack([np.cos(ang_in), np.sin(ang_in)])
    p = np.vstack([outer, inner])
    faces = [[3, 4, 5]]
    for i in range(3):
        a, a1 = i, (i + 1) % 3
        b, b1 = 3 + i, 3 + (i + 1) % 3
        faces.append([a, a1, b1])
        faces.append([a, b1, b])
    F = np.asarray(faces)
    area = np.array([_signed_area(p, *f) for f in F])
    if np.any(area <= 0):  # pragma: no cover - guarded geometry
        raise ValueError("twist/inner_radius give an inverted triangle; use a smaller twist")
    return _to_mesh(p, F)


def planar_grid(nx: int = 6, ny: int | None = None, triangles: bool = False, size: float = 1.0) -> PolygonMesh:
    """Regular ``nx`` x ``ny`` grid of the square [0, size]² (quads, or each quad split along a diagonal)."""
    ny = nx if ny is None else ny
    xs, ys = np.meshgrid(np.linspace(0, size, nx + 1), np.linspace(0, size, ny + 1), indexing="xy")
    p = np.column_stack([xs.ravel(), ys.ravel()])
    idx = np.arange((nx + 1) * (ny + 1)).reshape(ny + 1, nx + 1)
    v00, v10 = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    v11, v01 = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    if triangles:
        F = np.vstack([np.column_stack([v00, v10, v11]), np.column_stack([v00, v11, v01])])
    else:
        F = np.column_stack([v00, v10, v11, v01])
    return _to_mesh(p, F)


def spherical_cap_quads(n: int = 8, angle_deg: float = 60.0, noise: float = 0.02, rng=None) -> PolygonMesh:
    """A spherical cap (unit sphere, polar half-angle ``angle_deg``) with ``n`` x ``n`` quad faces, noisy.

    A grid of the square [-1, 1]² is mapped onto the disc (square-to-disc map) and lifted onto the sphere; every
    vertex is then moved by Gaussian noise of ``noise`` times the mean edge length in each coordinate.
    """
    rng = as_rng(rng)
    g = np.linspace(-1, 1, n + 1)
    u, v = np.meshgrid(g, g, indexing="xy")
    u, v = u.ravel(), v.ravel()
    # square -> disc (elliptical grid mapping), then polar angle proportional to radius
    x = u * np.sqrt(1 - v ** 2 / 2)
    y = v * np.sqrt(1 - u ** 2 / 2)
    r = np.hypot(x, y)
    theta = np.deg2rad(angle_deg) * r
    phi = np.arctan2(y, x)
    P = np.column_stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    F = np.column_stack([idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()])
    mesh = PolygonMesh.from_faces(P, F)
    h = float(mesh.edge_lengths().mean())
    P = P + noise * h * rng.standard_normal(P.shape)
    return PolygonMesh.from_faces(P, F)


def spherical_cap_triangles(angle_deg: float = 60.0, n_rings: int = 5) -> PolygonMesh:
    """A spherical cap (unit sphere, polar half-angle ``angle_deg``) as a regular triangle mesh.

    Concentric rings ``k = 1..n_rings`` with ``6 k`` vertices at polar angle ``k / n_rings * angle``, plus the pole,
    triangulated by the planar Delaunay triangulation of the (polar angle, azimuth) disc. Every cotangent weight
    is positive (well-shaped triangles), so the input with its cotangent Laplacian is a perfect state.
    """
    pts = [np.zeros((1, 2))]
    for k in range(1, n_rings + 1):
        phi = 2 * np.pi * np.arange(6 * k) / (6 * k)
        pts.append(k / n_rings * np.column_stack([np.cos(phi), np.sin(phi)]))
    q = np.vstack(pts)
    F = _triangulate(q)
    r = np.hypot(q[:, 0], q[:, 1])
    theta = np.deg2rad(angle_deg) * r
    phi = np.arctan2(q[:, 1], q[:, 0])
    P = np.column_stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
    return PolygonMesh.from_faces(P, F)


# ---------------------------------------------------------------------------------------------- classes
MESH_CLASSES = ("delaunay_square", "delaunay_disc", "flipped_square", "flipped_disc", "polygon_convex",
                "polygon_nonconvex")


def make_class_mesh(name: str, rng=None, n: int = 50) -> PolygonMesh:
    """One random mesh of a Section 5 class (see :data:`MESH_CLASSES`); polygon classes use the square."""
    rng = as_rng(rng)
    if name == "delaunay_square":
        return delaunay_square(n, rng)
    if name == "delaunay_disc":
        return delaunay_disc(n, rng)
    if name == "flipped_square":
        return flipped_delaunay("square", n, 0.2, rng)
    if name == "flipped_disc":
        return flipped_delaunay("disc", n, 0.2, rng)
    if name == "polygon_convex":
        return polygon_mesh("square", n, True, 0.25, rng)
    if name == "polygon_nonconvex":
        return polygon_mesh("square", n, False, 0.25, rng)
    raise ValueError(f"unknown mesh class {name!r}; choose one of {', '.join(MESH_CLASSES)}")


def sss_text(mesh: PolygonMesh, loads, pinned) -> str:
    """``mesh`` as the text of a ``.sss`` file (formfind.io.read_sss): a vertex line ``v x y z load pinned 0`` in
    the format's y-up frame (formfind's z up), with ``loads`` (n,) kN and ``pinned`` (n,) bool, then the faces."""
    lines = [f"v {x!r} {-z!r} {y!r} {float(load)!r} {int(pin)} 0" for (x, y, z), load, pin in
             zip(mesh.vertices.tolist(), np.asarray(loads).tolist(), np.asarray(pinned).tolist())]
    lines += [f"f {len(f)} " + " ".join(map(str, f)) for f in mesh.faces]
    return "\n".join(lines) + "\n"
