"""Flip-free parameterization of disc-like polygon meshes by the perfect Laplacian (Herholz et al., Section 6).

The boundary loop is fixed on a convex polygon in the plane (a circle, by arc length, or the unit square) and the
interior solves eq. 4 in the plane, ``sum_j w_ij (u_j - u_i) = 0`` at every interior vertex, with the weights
``w_ij`` of the perfect Laplacian of the mesh *in space* (eq. 9-10, :func:`formfind.perfect.perfect_laplacian`).
Those weights are positive, so by Tutte's theorem and its extension to arbitrary positive weights (Floater 1997;
Gortler, Gotsman and Thurston 2006 for polygon faces) the map is an embedding: no face flips. Uniform (Tutte)
weights give the same guarantee; what the perfect weights add is geometry awareness (they reproduce the mean
curvature normal of the input, eq. 9), i.e. low distortion.

Two things can break the guarantee in practice, and both are handled and reported:

* **Tiny weights.** Vanishing edges (Section 3.3) carry weights down to the engine floor; at ``1e-25`` of the largest
  weight and below the planar solve loses the positivity it relies on. Weights are floored at ``weight_floor``
  times the largest weight (default ``1e-10``); ``n_floored`` says how many were raised.
* **Non-strictly convex boundary (square).** Corners are put *at boundary vertices*, chosen so that no interior
  edge joins two boundary vertices of one closed side (a "chord" on a side) and no interior vertex has all its
  neighbours on one side. For triangle meshes this is exactly Floater's (2003) condition for a one-to-one map
  onto a weakly convex polygon; for polygon meshes it is the same condition plus the neighbour test, and the
  result is verified face by face (``square_guarantee`` says whether the condition could be met; flipped and
  degenerate faces are counted in any case).

The same call runs the competitors (``compare=True``): the harmonic map with libigl's polygon Laplacian
(``igl.cotmatrix(V, I, C)``, Bunge et al. 2020, which has negative coefficients on obtuse or non-convex polygons),
uniform (Tutte) weights, and for triangle meshes the cotangent Laplacian (``igl.cotmatrix(V, F)``). Each map
reports flipped / degenerate faces (CONTRACT.md rule), conformal and area distortion and time.

Distortion (one implementation, :func:`face_distortion`): per face, the least-squares affine map from the face in
its own plane (3D, vector-area normal) to its UV polygon — exact for triangles — has singular values
``s1 >= s2``; conformal distortion ``s1 / s2`` (1 = angle preserving), area distortion
``log((A_uv / sum A_uv) / (A_3d / sum A_3d))`` (0 = area preserving after the global scale), and the corner-angle
error in degrees. Summaries are area weighted (3D areas) over faces that are neither flipped nor degenerate.
"""
from __future__ import annotations

import argparse
import numbers
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from .errors import MeshError, NumericalBreakdown, OptionError
from .options import (add_mesh_file_arguments, did_you_mean, flag, positive_number, text_or_none,
                      unused_options_error, vertex_count, whole_number)
from .mesh import PolygonMesh, check_mesh, local_frame_origin

__all__ = ["ParamOptions", "ParamMap", "ParamResult", "parameterize", "boundary_positions", "harmonic_map",
           "face_distortion", "uv_flipped_faces", "METHODS", "BOUNDARIES", "add_arguments", "main",
           "write_param_folder"]

METHODS = ("perfect", "igl-polygon", "cotan", "uniform")
BOUNDARIES = ("circle", "square")
_TRIANGLE_ONLY = ("cotan",)


# ============================================================================================== options / results
@dataclass(frozen=True)
class ParamOptions:
    """Options of :func:`parameterize` (one default each; unknown names raise :class:`OptionError`).

    weight_floor : floor of the perfect weights relative to the largest one (default 1e-10; the injectivity
        guarantee fails numerically at about 1e-25 and below).
    tol, max_iters, accel, backend, time_limit : passed to :func:`formfind.perfect.perfect_laplacian`
        (the weights are positive at every iterate, so an unconverged run still gives a flip-free map).
    """

    weight_floor: float = 1e-10
    tol: float = 1e-6
    max_iters: int = 2000
    accel: str = "anderson"
    backend: str = "auto"
    time_limit: float | None = None

    def __post_init__(self):
        if (isinstance(self.weight_floor, bool) or not isinstance(self.weight_floor, numbers.Real)
                or not (0.0 <= self.weight_floor < 1.0)):
            raise OptionError(f"weight_floor must be in [0, 1) (relative to the largest weight), "
                              f"got {self.weight_floor!r}")
        positive_number("tol", self.tol)
        whole_number("max_iters", self.max_iters)
        positive_number("time_limit", self.time_limit, allow_none=True)


@dataclass
class ParamMap:
    """One UV map: positions, its checks and its distortion.

    Attributes
    ----------
    method : str, one of :data:`METHODS`.
    uv : (n, 2) float64 UV coordinates (unit circle of diameter 1 centred at (0.5, 0.5), or the unit square).
    flipped, degenerate : (k,) int64 face indices (CONTRACT.md: signed UV area below / within
        ``1e-12 * mean |area|`` relative to the face winding).
    distortion : dict of summaries (see :func:`face_distortion` and :func:`_summarise`).
    per_face : dict of (f,) arrays ``conformal``, ``log_area``, ``uv_area``, ``area_3d``.
    time_s : seconds for the weights (perfect: the whole Algorithm 1 run) and the planar solve.
    status, message : ``ok`` or ``failed`` (a failed competitor is a row with the reason).
    """

    method: str
    uv: np.ndarray | None
    flipped: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    degenerate: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    distortion: dict = field(default_factory=dict)
    per_face: dict = field(default_factory=dict)
    time_s: float = 0.0
    status: str = "ok"
    message: str = ""
    n_negative_weights: int | None = None

    def __repr__(self) -> str:
        """One line (the dataclass default printed every UV coordinate and per-face array)."""
        return f"<ParamMap {self.method}: {self.status}, {self.checks()}>"

    def checks(self) -> str:
        """``"0 flipped, 0 degenerate, conformal mean 1.018"``: the map's checks, as its repr and the command's
        summary line give them."""
        mean = self.distortion.get("conformal_mean")
        return (f"{len(self.flipped)} flipped, {len(self.degenerate)} degenerate"
                + ("" if mean is None else f", conformal mean {mean:.4g}"))

    def row(self) -> dict:
        """The JSON row of ``param.json`` ``maps``."""
        return {"method": self.method, "status": self.status, "message": self.message,
                "n_flipped": int(len(self.flipped)), "n_degenerate": int(len(self.degenerate)),
                "flipped_faces": [int(i) for i in self.flipped[:1000]],
                "n_negative_weights": self.n_negative_weights,
                "time_s": float(self.time_s), **self.distortion}


@dataclass
class ParamResult:
    """Result of :func:`parameterize`.

    Attributes
    ----------
    mesh : the input PolygonMesh.
    method : the main method; ``uv`` is its map.
    uv : (n, 2) float64 UV of the main method.
    maps : dict method -> :class:`ParamMap` (the main one first, then the competitors).
    boundary : ``circle`` or ``square``; ``boundary_info`` has ``loop`` (boundary vertices in order), for the square
        ``corners`` (vertex indices), ``square_guarantee`` and ``bad_constraints``.
    weights : (m,) floored perfect weights per canonical edge (0 on edges with both ends on the boundary), or None.
    n_floored : how many perfect weights were raised to the floor; ``weight_floor`` the relative floor used.
    perfect : the :class:`formfind.results.PerfectResult` the weights came from (or None).
    """

    mesh: PolygonMesh
    method: str
    uv: np.ndarray
    maps: dict
    boundary: str
    boundary_info: dict
    weights: np.ndarray | None
    n_floored: int
    weight_floor: float
    perfect: object | None
    options: dict
    time_s: float
    warnings: list = field(default_factory=list)

    def __repr__(self) -> str:
        """One line: the main map's checks, the competitors and the mesh's sizes."""
        return (f"<ParamResult {self.method}/{self.boundary}: {self.checks()}; maps {', '.join(self.maps)}; "
                f"{self.mesh.n_vertices} vertices, {self.mesh.n_faces} faces>")

    def checks(self) -> str:
        """``"flip-free, 0 flipped, 0 degenerate, conformal mean 1.018"``: the main map's checks."""
        return f"{'flip-free' if self.flip_free else 'NOT flip-free'}, {self.maps[self.method].checks()}"

    def save(self, outdir, pictures: bool = True, command: str | None = None, input_path=None) -> Path:
        """Write this result's folder to ``outdir``, as ``formfind param`` does (:func:`write_param_folder`)."""
        return write_param_folder(self, outdir, pictures=pictures, command=command, input_path=input_path)

    @property
    def flip_free(self) -> bool:
        """True when the main map has no flipped and no degenerate face."""
        m = self.maps[self.method]
        return m.status == "ok" and len(m.flipped) == 0 and len(m.degenerate) == 0

    def summary(self) -> dict:
        """The ``param.json`` dict: mesh counts, boundary, floor, perfect-run status and one row per map."""
        from . import __version__
        p = self.perfect
        out = {
            "schema_version": 1, "kind": "param", "method": self.method, "boundary": self.boundary,
            "flip_free": self.flip_free, "n_vertices": self.mesh.n_vertices, "n_edges": self.mesh.n_edges,
            "n_faces": self.mesh.n_faces, "n_boundary": int(len(self.boundary_info["loop"])),
            "triangle_mesh": bool(self.mesh.n_faces and np.all(self.mesh.face_degrees == 3)),
            "max_face_degree": int(self.mesh.face_degrees.max()) if self.mesh.n_faces else 0,
            "weight_floor": float(self.weight_floor), "n_floored": int(self.n_floored),
            "time_s": float(self.time_s),
            "options": self.options, "warnings": list(self.warnings),
            "versions": {"formfind": __version__, "numpy": np.__version__},
        }
        if self.boundary == "square":
            out["corners"] = [int(c) for c in self.boundary_info["corners"]]
            out["square_guarantee"] = bool(self.boundary_info["square_guarantee"])
            out["bad_constraints"] = int(self.boundary_info["bad_constraints"])
        if p is not None:
            out["perfect_converged"] = bool(p.converged)
            out["perfect_status"] = p.status
            out["perfect_iterations"] = int(p.iterations)
            w_act = p.weights[p.active]
            out["perfect_min_weight_rel"] = float(w_act.min() / w_act.max()) if w_act.size else None
        out["maps"] = [m.row() for m in self.maps.values()]
        return out

    def table(self) -> str:
        """Markdown table of the maps (``param.md``)."""
        head = ("| method | status | flipped | degenerate | conformal mean | conformal max | area mean |log| "
                "| area max |log| | angle err mean (deg) | time (s) |\n|---|---|---|---|---|---|---|---|---|---|\n")
        rows = []
        for m in self.maps.values():
            d = m.distortion

            def g(k, fmt="{:.4g}"):
                v = d.get(k)
                return "-" if v is None else fmt.format(v)
            rows.append(f"| {m.method} | {m.status} | {len(m.flipped)} | {len(m.degenerate)} | "
                        f"{g('conformal_mean')} | {g('conformal_max')} | {g('area_log_mean')} | "
                        f"{g('area_log_max')} | {g('angle_error_mean_deg')} | {m.time_s:.3g} |")
        return head + "\n".join(rows) + "\n"


def _options(options, kwargs) -> ParamOptions:
    names = set(ParamOptions.__dataclass_fields__)
    unknown = sorted(set(kwargs) - names)
    if unknown:
        hint = did_you_mean(unknown[0], names | {"boundary", "method", "compare"})
        raise OptionError(f"unknown option(s) {', '.join(unknown)}{hint} for parameterize; valid: "
                          f"boundary, method, compare, {', '.join(sorted(names))}")
    base = asdict(options) if options is not None else {}
    base.update(kwargs)
    return ParamOptions(**base)


# ============================================================================================== input checks
def _check_disc(mesh: PolygonMesh) -> np.ndarray:
    """Return the boundary loop of a disc-like face mesh, or raise MeshError saying why it is not one."""
    if mesh.n_faces == 0:
        raise MeshError("the mesh has no faces: a parameterization needs a polygon mesh (faces), not a line network")
    if len(mesh.lines):
        raise MeshError(f"the mesh has {len(mesh.lines)} face-less line edges (first: {mesh.lines[0].tolist()}); "
                        f"remove the 'l' records to parameterize the faces")
    loops = mesh.boundary_loops
    if not loops:
        raise MeshError("the mesh is closed (no boundary loop): cut it open to a disc before parameterizing")
    if len(loops) > 1:
        raise MeshError(f"the mesh has {len(loops)} boundary loops (holes): parameterization needs a disc; fill the "
                        f"holes or cut the mesh (loop 1 starts at vertex {int(loops[1][0])})")
    ref = mesh.referenced
    if mesh.n_parts > 1:
        raise MeshError("the mesh has several connected components: parameterize each one separately")
    chi = int(ref.sum()) - mesh.n_edges + mesh.n_faces
    if chi != 1:
        raise MeshError(f"the mesh is not a topological disc (Euler characteristic {chi}, expected 1): cut it so that "
                        f"it has genus 0 and one boundary loop")
    loop = loops[0]
    if len(np.unique(loop)) != len(loop):
        raise MeshError(f"the boundary loop passes vertex {int(loop[np.argmax(np.bincount(loop))])} twice "
                        f"(a pinched boundary); split that vertex")
    if len(loop) < 3:
        raise MeshError("the boundary loop has fewer than 3 vertices")
    return loop


# ============================================================================================== boundary
def _arc_parameter(mesh: PolygonMesh, loop: np.ndarray) -> np.ndarray:
    """(k,) arc-length parameter in [0, 1) of the loop vertices, measured in space."""
    p = mesh.vertices[loop]
    seg = np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)
    total = seg.sum()
    if not total > 0:
        raise MeshError("the boundary loop has zero length")
    return np.concatenate([[0.0], np.cumsum(seg)[:-1]]) / total


def _square_constraints(mesh: PolygonMesh, loop: np.ndarray) -> list[np.ndarray]:
    """Loop positions of the vertex sets that must not lie on one closed side of the square.

    Chords: interior edges whose two ends are boundary vertices. Pinned vertices: interior vertices whose
    neighbours are all boundary vertices (their neighbour set).
    """
    n = mesh.n_vertices
    pos = -np.ones(n, dtype=np.int64)
    pos[loop] = np.arange(len(loop))
    onb = pos >= 0
    e = mesh.edges
    chord = onb[e[:, 0]] & onb[e[:, 1]] & ~mesh.boundary_edge_mask
    sets = [np.sort(pos[c]) for c in e[chord]]
    # interior vertices with only boundary neighbours
    deg = np.bincount(e.ravel(), minlength=n)
    nb_b = np.bincount(e[onb[e[:, 1]], 0], minlength=n) + np.bincount(e[onb[e[:, 0]], 1], minlength=n)
    pinned = np.flatnonzero(~onb & mesh.referenced & (nb_b == deg) & (deg > 0))
    if pinned.size:  # rare: a handful of vertices at most
        adj = sp.csr_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(n, n))
        for v in pinned:
            sets.append(np.sort(pos[adj.indices[adj.indptr[v]:adj.indptr[v + 1]]]))
    return sets


def _bad_counts(corners: np.ndarray, sets: list[np.ndarray], k: int) -> np.ndarray:
    """(K,) number of constraint sets lying on one closed side, for (K, 4) candidate corner positions.

    A set ``P`` (sorted loop positions) lies on one closed side iff some cyclic gap ``[p_j, p_{j+1}]`` between
    consecutive members contains all four corners.
    """
    bad = np.zeros(len(corners), dtype=np.int64)
    for P in sets:
        lo = P
        hi = np.roll(P, -1)
        # gap j covers positions lo_j .. hi_j going forward (cyclic); length in steps
        span = (hi - lo) % k
        span[span == 0] = k  # a single-member set: the whole loop
        rel = (corners[:, None, :] - lo[None, :, None]) % k          # (K, g, 4)
        inside = (rel <= span[None, :, None]).all(axis=2)             # all corners in gap j
        bad += inside.any(axis=1)
    return bad


def _imbalance(t: np.ndarray, cand: np.ndarray) -> np.ndarray:
    """(K,) sum of |side arc length - 1/4| for (K, 4) corner positions in loop order."""
    tc = t[cand]
    side = np.diff(np.column_stack([tc, tc[:, :1]]), axis=1) % 1.0
    side[side == 0] = 1.0
    return np.abs(side - 0.25).sum(axis=1)


def _valid_order(cand: np.ndarray, k: int) -> np.ndarray:
    """(K,) four distinct corners in cyclic loop order."""
    rel = (cand - cand[:, :1]) % k
    return (np.diff(rel, axis=1) > 0).all(axis=1)


def _choose_corners(t: np.ndarray, sets: list[np.ndarray], k: int, rounds: int = 12) -> tuple[np.ndarray, int]:
    """Four corner loop positions (sorted) with the fewest constraint sets on one side, then the best balance.

    Candidates: every start position (up to 512 evenly spaced) with the other corners at the nearest arc-length
    quarter points, each also with single corners moved by one step; then a repair loop moves one corner into
    the span of a violated set (its members and the middles of its gaps), keeping the move that violates least;
    then coordinate descent on the side balance (one corner at a time) that never adds a violation.
    """
    starts = np.unique(np.linspace(0, k - 1, min(k, 512)).round().astype(np.int64))
    quarter = (t[starts][:, None] + np.array([0.0, 0.25, 0.5, 0.75])[None, :]) % 1.0
    tt = np.concatenate([t, [1.0]])
    j = np.clip(np.searchsorted(tt, quarter), 1, k)
    nearest = np.where(quarter - tt[j - 1] <= tt[j] - quarter, j - 1, j) % k
    nearest[:, 0] = starts
    base = [nearest]
    for c in (1, 2, 3):
        for s in (-1, 1):
            alt = nearest.copy()
            alt[:, c] = (alt[:, c] + s) % k
            base.append(alt)
    cand = np.sort(np.vstack(base), axis=1)
    cand = cand[_valid_order(cand, k)]

    def score(c):
        bad = _bad_counts(c, sets, k) if sets else np.zeros(len(c), dtype=np.int64)
        return bad, _imbalance(t, c)

    bad, imb = score(cand)
    best = np.lexsort((imb, bad))[0]
    cur, cur_bad = cand[best], int(bad[best])
    for _ in range(rounds):
        if cur_bad == 0:
            break
        viol = [P for P in sets if _bad_counts(cur[None, :], [P], k)[0]]
        P = viol[0]
        hi = np.roll(P, -1)
        gap = (hi - P) % k
        targets = np.unique(np.concatenate([P, (P + gap // 2) % k]))
        moves = np.repeat(cur[None, :], 4 * len(targets), axis=0)
        moves[np.arange(len(moves)), np.tile(np.arange(4), len(targets))] = np.repeat(targets, 4)
        moves = np.sort(moves, axis=1)
        moves = moves[_valid_order(moves, k)]
        if not len(moves):
            break
        b, im = score(moves)
        i = np.lexsort((im, b))[0]
        if b[i] >= cur_bad:
            break
        cur, cur_bad = moves[i], int(b[i])
    # rebalance: move one corner at a time to the position that keeps the violations and balances best
    pos = np.unique(np.linspace(0, k - 1, min(k, 2000)).round().astype(np.int64))
    for _ in range(rounds):
        moves = np.repeat(cur[None, :], 4 * len(pos), axis=0)
        moves[np.arange(len(moves)), np.tile(np.arange(4), len(pos))] = np.repeat(pos, 4)
        moves = np.sort(moves, axis=1)
        moves = moves[_valid_order(moves, k)]
        b, im = score(moves)
        i = np.lexsort((im, b))[0]
        if b[i] > cur_bad or im[i] >= _imbalance(t, cur[None, :])[0] - 1e-15:
            break
        cur, cur_bad = moves[i], int(b[i])
    return np.sort(cur), cur_bad


def boundary_positions(mesh: PolygonMesh, boundary: str = "circle", loop: np.ndarray | None = None):
    """Place the boundary loop on a convex polygon in the plane.

    Parameters
    ----------
    mesh : PolygonMesh, disc-like.
    boundary : ``"circle"`` (arc length, circle of diameter 1 centred at (0.5, 0.5): strictly convex) or
        ``"square"`` (the unit square, corners at boundary vertices chosen so that no chord and no interior vertex
        is forced onto one side; see the module notes).
    loop : (k,) boundary loop (default: ``mesh.boundary_loops[0]``, which follows the face orientation).

    Returns
    -------
    loop : (k,) int64 vertex indices, in face orientation (placed counter-clockwise).
    uv : (k, 2) float64 positions of the loop vertices.
    info : dict with ``loop``; for the square ``corners`` (4 vertex indices), ``square_guarantee``,
        ``bad_constraints``.
    """
    if boundary not in BOUNDARIES:
        raise OptionError(f"boundary must be one of {', '.join(BOUNDARIES)}, got {boundary!r}")
    loop = _check_disc(mesh) if loop is None else np.asarray(loop, dtype=np.int64)
    k = len(loop)
    t = _arc_parameter(mesh, loop)
    info = {"loop": loop}
    if boundary == "circle":
        ang = 2.0 * np.pi * t
        return loop, 0.5 + 0.5 * np.column_stack([np.cos(ang), np.sin(ang)]), info
    if k < 4:
        raise MeshError(f"a square boundary needs at least 4 boundary vertices (corners at vertices), the loop has "
                        f"{k}; use boundary='circle'")
    sets = _square_constraints(mesh, loop)
    # candidate first corners: up to 512 evenly spaced loop positions plus the ends of every constraint set
    corner_pos, n_bad = _choose_corners(t, sets, k)
    # roll the loop so that it starts at the first corner
    r = int(corner_pos[0])
    loop_r = np.roll(loop, -r)
    cpos = (corner_pos - r) % k
    t_r = _arc_parameter(mesh, loop_r)
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]])
    uv = np.zeros((k, 2))
    side_of = np.searchsorted(cpos, np.arange(k), side="right") - 1      # side index of each position
    c_t = np.concatenate([t_r[cpos], [1.0]])
    frac = (t_r - c_t[side_of]) / (c_t[side_of + 1] - c_t[side_of])
    uv[:] = square[side_of] + frac[:, None] * (square[side_of + 1] - square[side_of])
    info.update(loop=loop_r, corners=loop_r[cpos], square_guarantee=bool(n_bad == 0),
                bad_constraints=int(n_bad))
    return loop_r, uv, info


# ============================================================================================== solves
def harmonic_map(L: sp.spmatrix, loop: np.ndarray, uv_boundary: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Solve ``(L u)_i = 0`` at the free vertices with the boundary held (eq. 4 with a general operator).

    Parameters
    ----------
    L : (n, n) sparse Laplacian with eq. 1's sign (off-diagonal ``w_ij``, diagonal ``-sum_j w_ij``), e.g. libigl's.
    loop : (k,) boundary vertex indices; uv_boundary : (k, 2) their positions.
    free : (n,) bool, the unknown vertices (interior and referenced).

    Returns
    -------
    (n, 2) UV (rows neither free nor on the loop are 0.5, 0.5).

    Raises
    ------
    NumericalBreakdown
        The free block is singular or the solve is not finite (possible with negative coefficients).
    """
    from scipy.sparse.linalg import splu
    n = L.shape[0]
    uv = np.full((n, 2), 0.5)
    uv[loop] = uv_boundary
    fi = np.flatnonzero(free)
    if fi.size == 0:
        return uv
    L = sp.csr_matrix(L)
    A = L[fi][:, fi].tocsc()
    b = -(L[fi][:, loop] @ uv_boundary)
    try:
        x = splu(A).solve(np.ascontiguousarray(b))
    except RuntimeError as exc:
        raise NumericalBreakdown(f"the harmonic system is singular ({exc})") from None
    if not np.isfinite(x).all():
        raise NumericalBreakdown("the harmonic solve produced non-finite UV")
    uv[fi] = x
    return uv


def _uniform_or_weighted(mesh, w, loop, uv_b, free, backend):
    """Planar solve of eq. 4 with per-edge positive weights ``w`` via :class:`formfind.laplacian.LaplacianSystem`."""
    from .laplacian import LaplacianSystem
    fixed = ~free
    system = LaplacianSystem(mesh.n_vertices, mesh.edges, fixed, backend=backend)
    system.factor(np.where(system.active, w, 0.0))
    pos = np.full((mesh.n_vertices, 2), 0.5)
    pos[loop] = uv_b
    return system.solve(pos)


# ============================================================================================== checks / metrics
def uv_flipped_faces(mesh: PolygonMesh, uv: np.ndarray) -> dict:
    """Flipped and degenerate faces of a UV map (CONTRACT.md rule).

    The reference orientation is the face winding: the boundary loop (which follows the winding) is placed
    counter-clockwise, so every correctly embedded face has positive signed shoelace area.

    Returns
    -------
    dict with ``flipped`` and ``degenerate`` (int64 face indices) and ``area`` (f,) signed UV areas.
    """
    he = mesh.halfedges
    a, b = uv[he[:, 0]], uv[he[:, 1]]
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    area = 0.5 * np.bincount(mesh.halfedge_face, weights=cross, minlength=mesh.n_faces)
    thr = 1e-12 * float(np.mean(np.abs(area))) if len(area) else 0.0
    return {"flipped": np.flatnonzero(area < -thr), "degenerate": np.flatnonzero(np.abs(area) <= thr),
            "area": area}


def face_distortion(mesh: PolygonMesh, uv: np.ndarray, vertices: np.ndarray | None = None) -> dict:
    """Per-face distortion of a UV map (vectorised per face degree).

    For each face, its vertices in space are expressed in a frame of the face's plane (normal = the vector area,
    so the face winding is counter-clockwise in the frame); the least-squares affine map ``J`` (2 x 2) from these
    coordinates to the UV corners is fitted (exact for triangles).

    Returns
    -------
    dict of (f,) arrays: ``sigma_max``, ``sigma_min`` (singular values of J), ``det`` (sign: orientation),
    ``conformal`` (``sigma_max / sigma_min``, inf when degenerate), ``area_3d`` (m², vector-area norm),
    ``uv_area`` (signed shoelace), ``log_area`` (``log`` of the normalised area ratio, nan when the UV area is not
    positive); and ``angle_error`` (k,) per corner, degrees (``face_indices`` order).
    """
    v = mesh.vertices if vertices is None else np.asarray(vertices, dtype=np.float64)
    nf = mesh.n_faces
    off, idx = mesh.face_offsets, mesh.face_indices
    deg = np.diff(off)
    va = mesh.face_vector_areas(v)
    a3 = np.linalg.norm(va, axis=1)
    uva = uv_flipped_faces(mesh, uv)["area"]
    smax = np.full(nf, np.nan)
    smin = np.full(nf, np.nan)
    det = np.full(nf, np.nan)
    ang_err = np.zeros(len(idx))
    for d in np.unique(deg):
        fs = np.flatnonzero(deg == d)
        corner = off[fs][:, None] + np.arange(d)[None, :]          # (g, d) positions in idx
        P = v[idx[corner]]                                         # (g, d, 3)
        U = uv[idx[corner]]                                        # (g, d, 2)
        n = va[fs] / np.where(a3[fs] > 0, a3[fs], 1.0)[:, None]
        e1 = P[:, 1] - P[:, 0]
        e1 = e1 - (e1 * n).sum(axis=1)[:, None] * n
        e1 /= np.maximum(np.linalg.norm(e1, axis=1), 1e-300)[:, None]
        e2 = np.cross(n, e1)
        Pc = P - P.mean(axis=1, keepdims=True)
        Q = np.stack([(Pc * e1[:, None, :]).sum(axis=2), (Pc * e2[:, None, :]).sum(axis=2)], axis=2)  # (g, d, 2)
        Uc = U - U.mean(axis=1, keepdims=True)
        QQ = np.einsum("gdi,gdj->gij", Q, Q)
        UQ = np.einsum("gdi,gdj->gij", Uc, Q)
        good = np.abs(np.linalg.det(QQ)) > 1e-300
        J = np.full((len(fs), 2, 2), np.nan)
        if good.any():
            J[good] = np.einsum("gij,gjk->gik", UQ[good], np.linalg.inv(QQ[good]))
            s = np.linalg.svd(J[good], compute_uv=False)
            smax[fs[good]] = s[:, 0]
            smin[fs[good]] = s[:, 1]
            det[fs[good]] = np.linalg.det(J[good])
        # corner angles (interior, counter-clockwise faces), in the face plane and in UV
        ang_err[corner] = np.abs(_corner_angles(Q) - _corner_angles(U)) * (180.0 / np.pi)
    with np.errstate(divide="ignore", invalid="ignore"):
        conformal = np.where(smin > 0, smax / smin, np.inf)
        tot3 = a3.sum()
        pos = uva > 0
        totuv = uva[pos].sum() if pos.any() else 1.0
        log_area = np.where(pos & (a3 > 0), np.log(np.abs(uva) / totuv) - np.log(np.where(a3 > 0, a3, 1.0) / tot3),
                            np.nan)
    return {"sigma_max": smax, "sigma_min": smin, "det": det, "conformal": conformal, "area_3d": a3,
            "uv_area": uva, "log_area": log_area, "angle_error": ang_err}


def _corner_angles(P: np.ndarray) -> np.ndarray:
    """(g, d) interior angles in (0, 2 pi) of counter-clockwise polygons (g, d, 2)."""
    prev = np.roll(P, 1, axis=1) - P
    nxt = np.roll(P, -1, axis=1) - P
    cross = nxt[..., 0] * prev[..., 1] - nxt[..., 1] * prev[..., 0]
    dot = (nxt * prev).sum(axis=2)
    return np.mod(np.arctan2(cross, dot), 2 * np.pi)


def _summarise(mesh: PolygonMesh, dist: dict, bad: np.ndarray) -> dict:
    """Area-weighted summaries over faces that are neither flipped nor degenerate (``bad`` mask)."""
    good = ~bad & np.isfinite(dist["conformal"]) & np.isfinite(dist["log_area"])
    a = dist["area_3d"][good]
    out = {"n_measured_faces": int(good.sum())}
    if not good.any() or a.sum() <= 0:
        return out | {"conformal_mean": None, "conformal_max": None, "conformal_p95": None,
                      "area_log_mean": None, "area_log_max": None, "angle_error_mean_deg": None,
                      "angle_error_max_deg": None}
    c = dist["conformal"][good]
    la = np.abs(dist["log_area"][good])
    corner_face = mesh.halfedge_face
    cg = good[corner_face]
    ae = dist["angle_error"][cg]
    return out | {"conformal_mean": float((a * c).sum() / a.sum()), "conformal_max": float(c.max()),
                  "conformal_p95": float(np.percentile(c, 95)),
                  "area_log_mean": float((a * la).sum() / a.sum()), "area_log_max": float(la.max()),
                  "angle_error_mean_deg": float(ae.mean()) if ae.size else None,
                  "angle_error_max_deg": float(ae.max()) if ae.size else None}


def _evaluate(mesh, method, uv, t, n_neg=None) -> ParamMap:
    fl = uv_flipped_faces(mesh, uv)
    dist = face_distortion(mesh, uv)
    bad = np.zeros(mesh.n_faces, dtype=bool)
    bad[fl["flipped"]] = True
    bad[fl["degenerate"]] = True
    return ParamMap(method=method, uv=uv, flipped=fl["flipped"], degenerate=fl["degenerate"],
                    distortion=_summarise(mesh, dist, bad),
                    per_face={k: dist[k] for k in ("conformal", "log_area", "uv_area", "area_3d")},
                    time_s=t, n_negative_weights=n_neg)


def _offdiag_negative(L) -> int:
    """Number of negative off-diagonal coefficients (upper triangle) of a Laplacian with eq. 1's sign."""
    U = sp.triu(L, k=1).tocoo()
    return int((U.data < -1e-14 * max(float(np.abs(U.data).max()) if U.nnz else 0.0, 1e-300)).sum())


# ============================================================================================== main entry
def parameterize(mesh: PolygonMesh, boundary: str = "circle", method: str = "perfect", compare: bool = True,
                 options: ParamOptions | None = None, **kwargs) -> ParamResult:
    """Map a disc-like polygon mesh in space to the plane with a fixed convex boundary (Section 6).

    Parameters
    ----------
    mesh : PolygonMesh, one boundary loop, Euler characteristic 1, faces of any degree (never triangulated).
    boundary : ``"circle"`` (default; arc length, strictly convex) or ``"square"`` (corners at vertices).
    method : the main map: ``"perfect"`` (perfect-Laplacian weights of the mesh in space, eq. 9-10, floored),
        ``"igl-polygon"`` (libigl's polygon Laplacian, Bunge et al. 2020), ``"cotan"`` (triangle meshes),
        ``"uniform"`` (Tutte).
    compare : also compute every other applicable method (``cotan`` only for triangle meshes).
    options : :class:`ParamOptions`; keyword arguments override fields (``weight_floor``, ``tol``, ``max_iters``,
        ``accel``, ``backend``, ``time_limit``).

    Returns
    -------
    ParamResult
        ``uv`` (n, 2) of the main method, ``maps`` (one :class:`ParamMap` per method: flipped/degenerate faces,
        distortion, time), ``n_floored``, ``boundary_info``, ``summary()`` (the ``param.json`` dict).

    Raises
    ------
    MeshError
        The mesh is not a disc (closed, holes, several components, line edges).
    OptionError
        Unknown boundary, method or option; ``cotan`` on a mesh with non-triangle faces.

    Examples
    --------
    >>> from formfind.testing import spherical_cap_quads
    >>> from formfind.param import parameterize
    >>> r = parameterize(spherical_cap_quads(6, noise=0.0), compare=False)
    >>> r.uv.shape, r.flip_free
    ((49, 2), True)
    """
    t_start = time.perf_counter()
    opts = _options(options, kwargs)
    check_mesh(mesh)
    flag("compare", compare)
    if method not in METHODS:
        raise OptionError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    loop0 = _check_disc(mesh)       # first: a mesh without faces has no face degree to name below
    tri = bool(np.all(mesh.face_degrees == 3))
    if method in _TRIANGLE_ONLY and not tri:
        raise OptionError(f"method {method!r} needs a triangle mesh (this one has faces of degree up to "
                          f"{int(mesh.face_degrees.max())}); use perfect, igl-polygon or uniform")
    loop, uv_b, info = boundary_positions(mesh, boundary, loop0)
    n = mesh.n_vertices
    free = mesh.referenced.copy()
    free[loop] = False
    if not free.any():
        raise MeshError("every vertex is on the boundary: there is nothing to parameterize inside")
    warnings_ = []
    if boundary == "square" and not info["square_guarantee"]:
        warnings_.append(f"square boundary: {info['bad_constraints']} chord(s)/vertex(es) lie on one side for every "
                         f"corner choice; faces there may degenerate (use the circle)")
    unref = np.flatnonzero(~mesh.referenced)
    if unref.size:
        warnings_.append(f"{unref.size} unreferenced vertices (first {int(unref[0])}) placed at (0.5, 0.5)")
    todo = [method] + ([m for m in METHODS if m != method and (tri or m not in _TRIANGLE_ONLY)] if compare else [])
    maps: dict = {}
    perfect_res = None
    weights = None
    n_floored = 0
    V, I, C = mesh.vertices, mesh.face_indices, mesh.face_offsets
    origin = local_frame_origin(mesh)
    if origin is not None:   # site coordinates: libigl's polygon Laplacian of the absolute ones was 9e-4 off in uv
        V = V - origin
    for name in todo:
        t0 = time.perf_counter()
        try:
            n_neg = None
            if name == "perfect":
                from .perfect import perfect_laplacian
                fixed = np.zeros(n, dtype=bool)
                fixed[loop] = True
                perfect_res = perfect_laplacian(mesh, fixed=fixed, tol=opts.tol, max_iters=opts.max_iters,
                                                accel=opts.accel, backend=opts.backend,
                                                time_limit=opts.time_limit, check_existence=False)
                act = perfect_res.active
                w = perfect_res.weights.copy()
                floor = opts.weight_floor * float(w[act].max())
                low = act & (w < floor)
                n_floored = int(low.sum())
                w[low] = floor
                w[~act] = 0.0
                weights = w
                uv = _uniform_or_weighted(mesh, w, loop, uv_b, free, opts.backend)
                n_neg = 0
                if not perfect_res.converged:
                    warnings_.append(f"perfect Laplacian: {perfect_res.status} after {perfect_res.iterations} "
                                     f"iterations ({perfect_res.message}); its weights are positive, so the map "
                                     f"keeps the guarantee")
            elif name == "uniform":
                uv = _uniform_or_weighted(mesh, np.ones(mesh.n_edges), loop, uv_b, free, opts.backend)
                n_neg = 0
            else:
                import igl
                if name == "cotan":
                    L = igl.cotmatrix(V, I.reshape(-1, 3))
                else:
                    L = igl.cotmatrix(V, I, C)[0]
                n_neg = _offdiag_negative(L)
                uv = harmonic_map(L, loop, uv_b, free)
            maps[name] = _evaluate(mesh, name, uv, time.perf_counter() - t0, n_neg)
        except NumericalBreakdown as exc:
            if name == method:
                raise
            maps[name] = ParamMap(method=name, uv=None, time_s=time.perf_counter() - t0, status="failed",
                                  message=str(exc))
    main_map = maps[method]
    if main_map.flipped.size or main_map.degenerate.size:
        warnings_.append(f"{method} map: {main_map.flipped.size} flipped and {main_map.degenerate.size} degenerate "
                         f"faces")
    return ParamResult(mesh=mesh, method=method, uv=main_map.uv, maps=maps, boundary=boundary, boundary_info=info,
                       weights=weights, n_floored=n_floored, weight_floor=opts.weight_floor, perfect=perfect_res,
                       options={"boundary": boundary, "method": method, "compare": bool(compare), **asdict(opts)},
                       time_s=time.perf_counter() - t_start, warnings=warnings_)


# ============================================================================================== output
def plot_uv_layouts(path, result: ParamResult, title: str | None = None) -> Path:
    """PNG with one panel per map: UV faces, flipped faces red, degenerate faces orange (matplotlib, Agg)."""
    from matplotlib.collections import PolyCollection

    from .viz import _new_figure, _save_figure
    maps = [m for m in result.maps.values() if m.uv is not None]
    fig = _new_figure(4.0 * max(len(maps), 1), 4.4)
    off, idx = result.mesh.face_offsets, result.mesh.face_indices
    for k, m in enumerate(maps):
        ax = fig.add_subplot(1, len(maps), k + 1)
        polys = [m.uv[idx[off[f]:off[f + 1]]] for f in range(result.mesh.n_faces)]
        colors = np.full((result.mesh.n_faces, 4), (0.80, 0.87, 0.95, 1.0))
        colors[m.degenerate] = (1.0, 0.6, 0.0, 1.0)
        colors[m.flipped] = (0.9, 0.1, 0.1, 1.0)
        ax.add_collection(PolyCollection(polys, facecolors=colors, edgecolors=(0.2, 0.2, 0.3), linewidths=0.3))
        if len(m.flipped):  # flipped faces are often slivers: outline them and ring their centres
            bad = [polys[f] for f in m.flipped]
            ax.add_collection(PolyCollection(bad, facecolors="none", edgecolors="red", linewidths=2.0, zorder=3))
            cen = np.array([b.mean(axis=0) for b in bad])
            ax.scatter(cen[:, 0], cen[:, 1], s=200, facecolors="none", edgecolors="red", linewidths=1.2, zorder=4)
        ax.set_xlim(-0.05, 1.05)
        ax.set_ylim(-0.05, 1.05)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        c = m.distortion.get("conformal_mean")
        ax.set_title(f"{m.method}: {len(m.flipped)} flipped" + (f"\nconformal {c:.3f}" if c is not None else ""),
                     fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    return _save_figure(fig, path)


def write_param_folder(result: ParamResult, outdir, pictures: bool = True, command: str | None = None,
                       input_path=None) -> Path:
    """Write ``uv.obj`` (main map), ``uv_<method>.obj`` (each map), ``param.json``, ``param.md`` and
    ``uv_layouts.png`` into ``outdir`` atomically (the folder is whole or absent).
    """
    import hashlib

    from .io import atomic_output_dir, atomic_write_text, write_obj
    from .output import json_text
    flag("pictures", pictures)          # "no" is truthy: it drew the pictures
    text_or_none("command", command)
    outdir = Path(outdir)
    summary = result.summary()
    summary["command"] = command
    if input_path is not None:
        summary["input"] = str(input_path)
        try:
            summary["input_sha256"] = hashlib.sha256(Path(input_path).read_bytes()).hexdigest()
        except OSError:
            summary["input_sha256"] = None
    with atomic_output_dir(outdir) as tmp:
        files = []
        write_obj(tmp / "uv.obj", result.mesh, uv=result.uv)
        files.append("uv.obj")
        for m in result.maps.values():
            if m.uv is not None:
                write_obj(tmp / f"uv_{m.method}.obj", result.mesh, uv=m.uv)
                files.append(f"uv_{m.method}.obj")
        np.savez(tmp / "uv.npz", **{m.method.replace("-", "_"): m.uv for m in result.maps.values()
                                    if m.uv is not None})
        files.append("uv.npz")
        md = [f"# Parameterization ({result.boundary} boundary, main method {result.method})", "",
              f"{result.mesh.n_vertices} vertices, {result.mesh.n_faces} faces; perfect weights floored: "
              f"{result.n_floored} (floor {result.weight_floor:g} x max)", "", result.table()]
        for w in result.warnings:
            md.append(f"- warning: {w}")
        if pictures:
            plot_uv_layouts(tmp / "uv_layouts.png", result)
            files.append("uv_layouts.png")
        atomic_write_text(tmp / "param.md", "\n".join(md) + "\n")
        files.append("param.md")
        summary["files"] = files + ["param.json"]
        atomic_write_text(tmp / "param.json", json_text(summary))
    return outdir


# ============================================================================================== command line
def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Options of ``formfind param INPUT -o OUTDIR``."""
    parser.add_argument("input", help="disc-like mesh file (.obj .off .ply .stl .vtk ... as formfind solve reads), "
                                      "or a catalogue name / spec .toml (its mesh, with --size)")
    parser.add_argument("--size", type=vertex_count, default=None, help="target vertex count of a catalogue "
                                                                         "structure (2000 or 1e4)")
    parser.add_argument("-o", "--out", metavar="OUTDIR", default=None, help="output folder (default out/param)")
    parser.add_argument("--boundary", choices=BOUNDARIES, default="circle",
                        help="convex boundary: circle by arc length (default) or the unit square")
    parser.add_argument("--method", choices=METHODS, default="perfect", help="main map written to uv.obj")
    parser.add_argument("--no-compare", action="store_true", help="only the main method (no competitors)")
    parser.add_argument("--weight-floor", type=float, default=None,
                        help="floor of the perfect weights relative to the largest (default 1e-10)")
    parser.add_argument("--tol", type=float, default=None,
                        help="tolerance of the perfect-Laplacian run (default 1e-6)")
    parser.add_argument("--max-iters", type=int, default=None,
                        help="iteration cap of the perfect-Laplacian run (default 2000)")
    parser.add_argument("--backend", default="auto", help="sparse factorisation backend")
    add_mesh_file_arguments(parser)
    parser.add_argument("--no-pictures", action="store_true", help="skip uv_layouts.png")
    parser.add_argument("--json", action="store_true", help="print param.json on stdout")
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--quiet", action="store_true", help="no summary on stderr")
    g.add_argument("--verbose", action="store_true", help="the table on stderr")
    return parser


def main(args) -> int:
    """Run ``formfind param``: exit 0 when the main map is flip-free (and its perfect run converged), 1 otherwise.

    Bad input raises :class:`~formfind.errors.FormfindInputError` (the CLI turns it into exit 2).
    """
    from .io import check_output_dir
    from .structures import input_mesh
    outdir = check_output_dir(args.out or "out/param")
    perfect_run = {name: value for name, value in (("weight_floor", args.weight_floor), ("tol", args.tol),
                                                   ("max_iters", args.max_iters)) if value is not None}
    if perfect_run and args.method != "perfect" and args.no_compare:
        # no perfect-Laplacian run is made: the options were dropped without a word
        raise unused_options_error([f"--{name.replace('_', '-')}" for name in perfect_run],
                                   f"of the perfect-Laplacian run, which --method {args.method} --no-compare does "
                                   f"not make", "drop --no-compare (the perfect map is then compared)")
    mesh = input_mesh(args.input, size=args.size, units=args.units, up=args.up)
    res = parameterize(mesh, boundary=args.boundary, method=args.method, compare=not args.no_compare,
                       backend=args.backend, **perfect_run)
    argv = getattr(args, "argv", None)
    command = "formfind param " + " ".join(argv[1:] if argv and argv[0] == "param" else (argv or []))
    write_param_folder(res, outdir, pictures=not args.no_pictures, command=command, input_path=args.input)
    if args.json:
        from .output import json_text
        sys.stdout.write(json_text(res.summary(), indent=None))
    if not args.quiet:
        print(_summary_line(res, outdir), file=sys.stderr)
        if args.verbose:
            print(res.table(), file=sys.stderr)
        for w in res.warnings:
            print(f"warning: {w}", file=sys.stderr)
    ok = res.flip_free and (res.perfect is None or res.perfect.converged)
    return 0 if ok else 1


def _summary_line(res: ParamResult, outdir) -> str:
    """The command's one line on stderr: the main map's checks, and for the perfect weights how their run ended
    (``converged`` or why not: with exit code 1 the line says which of the two failed)."""
    weights = ""
    if res.perfect is not None:
        weights = (f"; perfect weights {res.perfect.status} in {res.perfect.iterations} iterations, "
                   f"{res.n_floored} floored")
    return f"param [{res.method}, {res.boundary}]: {res.checks()}{weights} -> {outdir}"


def _module_main(argv=None) -> int:
    """``python -m formfind.param [ARGS]``: the same options, messages and exit codes as ``formfind param``."""
    parser = argparse.ArgumentParser(prog="python -m formfind.param",
                                     description="Flip-free parameterization by the perfect Laplacian (Section 6)")
    add_arguments(parser)
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    from .cli import run_command      # the command line's error contract, as `formfind param` has it
    return run_command(main, args, prog="formfind param")


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(_module_main())
