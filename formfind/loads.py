"""Vertical loads on thrust networks (kN, positive downward, CONTRACT.md).

* self-weight: each face's 3D area split equally among its vertices, times thickness (m, uniform or per vertex)
  times unit weight (kN/m³);
* area loads per plan area (snow, live; kN/m²): each face's plan area split equally among its vertices;
* line loads for edge-only networks (kN/m, per edge length or per plan length): half to each end;
* point loads (kN) per vertex.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import LoadError
from .mesh import PolygonMesh, describe_values
from .options import did_you_mean

__all__ = ["LoadCase", "self_weight", "plan_area_load", "line_load", "vertex_loads", "check_loads"]


def _split_face_values(mesh: PolygonMesh, per_face: np.ndarray) -> np.ndarray:
    """(n,) each face's value split equally among its vertices."""
    share = np.repeat(per_face / mesh.face_degrees, mesh.face_degrees)
    return np.bincount(mesh.face_indices, weights=share, minlength=mesh.n_vertices)


def self_weight(mesh: PolygonMesh, vertices: np.ndarray | None, thickness, unit_weight: float) -> np.ndarray:
    """(n,) self-weight per vertex (kN): tributary 3D area x thickness x unit weight.

    ``thickness`` is a scalar (m) or an ``(n,)`` array per vertex (each vertex's share of a face is multiplied
    by its own thickness). Faces of any degree: the area is the norm of the vector area (exact for planar faces).
    """
    area = np.linalg.norm(mesh.face_vector_areas(vertices), axis=1)
    t = np.asarray(thickness, dtype=np.float64)
    tributary = _split_face_values(mesh, area)
    return tributary * (t if t.ndim else float(t)) * float(unit_weight)


def plan_area_load(mesh: PolygonMesh, vertices: np.ndarray | None, q: float) -> np.ndarray:
    """(n,) load per vertex (kN) of an area load ``q`` (kN/m² per plan area)."""
    area = np.abs(mesh.face_plan_areas(vertices))
    return _split_face_values(mesh, area) * float(q)


def line_load(mesh: PolygonMesh, vertices: np.ndarray | None, q: float, per: str = "length") -> np.ndarray:
    """(n,) load per vertex (kN) of a load ``q`` (kN/m) on the face-less line edges, half to each end.

    ``per="length"`` uses the 3D edge length, ``per="plan"`` the plan length (a load uniform in plan, whose
    funicular is a parabola).
    """
    v = mesh.vertices if vertices is None else np.asarray(vertices)
    e = mesh.edges[mesh.edge_face_count == 0]
    d = v[e[:, 1]] - v[e[:, 0]]
    length = np.linalg.norm(d[:, :2] if per == "plan" else d, axis=1)
    half = 0.5 * length * float(q)
    return (np.bincount(e[:, 0], weights=half, minlength=mesh.n_vertices)
            + np.bincount(e[:, 1], weights=half, minlength=mesh.n_vertices))


@dataclass(frozen=True)
class LoadCase:
    """Loads and material of a thrust network.

    Parameters
    ----------
    thickness : float or (n,) array, m (default 0.1).
    unit_weight : kN/m³ (default 20).
    live_load : kN/m² per plan area (snow, live), default 0.
    line_load : kN/m on face-less edges (arches, cable nets), default 0.
    line_load_per : "length" or "plan".
    point_loads : (n,) kN or None.
    self_weight : include the self-weight of faces (default True).
    """

    thickness: float | np.ndarray = 0.1
    unit_weight: float = 20.0
    live_load: float = 0.0
    line_load: float = 0.0
    line_load_per: str = "length"
    point_loads: np.ndarray | None = None
    self_weight: bool = True
    given: np.ndarray | None = field(default=None)  # (n,) explicit per-vertex loads (NaN = compute)

    def __post_init__(self):
        # refused where it is made (a notebook cell's own line), not at the solve: the per-vertex lengths are
        # checked against the mesh there (check_loads with n)
        check_loads(self)

    def __repr__(self) -> str:
        """The fields as the dataclass prints them, with each per-vertex array summarised (its length and total)
        instead of listed."""
        def shown(name, value):
            if value is None or np.ndim(value) == 0:
                return f"{name}={value!r}"
            a = np.asarray(value, dtype=float)
            finite = a[np.isfinite(a)]
            return f"{name}=<{a.shape[0]} values, total {finite.sum():.6g}>"
        fields = [("thickness", self.thickness), ("unit_weight", self.unit_weight), ("live_load", self.live_load),
                  ("line_load", self.line_load), ("line_load_per", self.line_load_per),
                  ("point_loads", self.point_loads), ("self_weight", self.self_weight), ("given", self.given)]
        return "LoadCase(" + ", ".join(shown(name, value) for name, value in fields) + ")"

    def replaced(self, **fields) -> "LoadCase":
        """This load case with the given fields replaced (``thickness=0.2, live_load=1.5``), checked as a new one
        is; a name that is not a field is a :class:`LoadError` naming it and the nearest field (``thicknes``:
        did you mean 'thickness'?), where ``dataclasses.replace`` raised a bare TypeError."""
        names = list(self.__dataclass_fields__)
        unknown = [name for name in fields if name not in names]
        if unknown:
            raise LoadError(f"{unknown[0]!r} is not a load field{did_you_mean(unknown[0], names)}; the fields of a "
                            f"LoadCase are {', '.join(names)}")
        return replace(self, **fields) if fields else self

    def vertex_loads(self, mesh: PolygonMesh, vertices: np.ndarray | None = None) -> np.ndarray:
        """(n,) total downward load per vertex (kN) at the given geometry (default: the mesh's)."""
        return vertex_loads(mesh, self, vertices)

    def to_dict(self) -> dict:
        t = np.asarray(self.thickness)
        return {"thickness": float(t) if t.ndim == 0 else "per-vertex",
                "unit_weight": float(self.unit_weight), "live_load": float(self.live_load),
                "line_load": float(self.line_load), "line_load_per": self.line_load_per,
                "point_loads_total": float(np.sum(self.point_loads)) if self.point_loads is not None else 0.0,
                "self_weight": bool(self.self_weight)}


def _numbers(name: str, value) -> np.ndarray:
    """``value`` as a float64 array, or a LoadError naming ``name`` for text, booleans or a ragged list (a string
    ``"0.1"`` is not a thickness, and ``True`` would be 1 m)."""
    try:
        a = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise LoadError(f"{name} must be a number or one number per vertex ({exc})") from None
    if a.dtype.kind not in "iuf":
        raise LoadError(f"{name} must be a number, got {describe_values(a)}"
                        if a.size else f"{name} must be a number, got an empty {type(value).__name__}")
    return a.astype(np.float64, copy=False)


def check_loads(case: LoadCase, n: int | None = None) -> None:
    """Raise :class:`LoadError` for negative or non-finite thickness, unit weight or loads, for values that are
    not numbers (text, booleans), and for a ``self_weight`` that is not True or False; with ``n`` (the mesh's
    vertex count) also for per-vertex arrays of another length (``LoadCase()`` checks without, the solve with)."""
    t = _numbers("thickness", case.thickness)
    if t.ndim > 1 or (t.ndim and n is not None and t.shape != (n,)):
        raise LoadError(f"thickness has shape {t.shape}; give a number or one value per vertex"
                        f"{'' if n is None else f' ({n})'}")
    bad = ~np.isfinite(t) | (t < 0)
    if bad.any():
        where = "" if t.ndim == 0 else f" at vertex {int(np.flatnonzero(bad)[0])}"
        raise LoadError(f"thickness must be a finite number >= 0 (m){where}, got {t.ravel()[np.flatnonzero(bad.ravel())[0]]}")
    for name, val in (("unit_weight", case.unit_weight), ("live_load", case.live_load),
                      ("line_load", case.line_load)):
        val = _numbers(name, val)
        if val.ndim:
            raise LoadError(f"{name} must be one number, got shape {val.shape}")
        val = float(val)
        if not np.isfinite(val) or val < 0:
            raise LoadError(f"{name} must be a finite number >= 0, got {val}; loads act downward as positive numbers")
    for name, arr in (("point_loads", case.point_loads), ("given loads", case.given)):
        if arr is None:
            continue
        if isinstance(arr, Mapping):       # {vertex: kN}: numpy made an object scalar of it, then AttributeError
            fill = "p = np.zeros(mesh.n_vertices);" if name == "point_loads" else (
                "p = np.full(mesh.n_vertices, np.nan) (NaN: computed);")
            raise LoadError(f"{name} is one value per vertex ((n,) kN), not a mapping; for loads at a few vertices "
                            f"fill an array: {fill} p[[5, 9]] = 10.0; LoadCase({name.split()[0]}=p)")
        a = _numbers(name, arr)
        if a.ndim != 1 or (n is not None and a.shape != (n,)):
            raise LoadError(f"{name} has shape {a.shape}; give one value per vertex{'' if n is None else f' ({n})'}")
        bad = (a < 0) | np.isinf(a) | (np.isnan(a) if name == "point_loads" else np.zeros(a.shape, dtype=bool))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise LoadError(f"{name} at vertex {i} is {a[i]}; loads must be finite and >= 0 (downward positive)")
    if not isinstance(case.self_weight, (bool, np.bool_)):
        raise LoadError(f"self_weight must be True or False, got {case.self_weight!r}")
    if case.line_load_per not in ("length", "plan"):
        raise LoadError(f"line_load_per must be 'length' or 'plan', got {case.line_load_per!r}")


#: kN/m³ above any building material's unit weight (steel 78.5): a value above it was most likely a density in
#: kg/m³ (2000 kg/m³ of brick is 19.6 kN/m³).
LARGEST_LIKELY_UNIT_WEIGHT = 100.0
#: kN/m² above any floor, roof or snow load: a value above it was most likely given in N/m² (1500 N/m² = 1.5 kN/m²).
LARGEST_LIKELY_LIVE_LOAD = 100.0
#: A thickness above this share of the plan's larger extent makes no shell (a 10 m vault 3 m thick): most likely
#: centimetres or millimetres given as metres, or the default 0.1 m on a small model.
LARGEST_LIKELY_THICKNESS_SHARE = 0.25


def unlikely_load_notes(mesh: PolygonMesh, case: LoadCase) -> list[str]:
    """Warnings (text) for load values no structure has, most likely given in another unit: a unit weight above
    :data:`LARGEST_LIKELY_UNIT_WEIGHT` (kg/m³ for kN/m³), a live load above :data:`LARGEST_LIKELY_LIVE_LOAD` (N/m²
    for kN/m²), a thickness above :data:`LARGEST_LIKELY_THICKNESS_SHARE` of the plan's larger extent. The shape
    does not depend on the loads' magnitude, but the forces, reactions and thrust scale with it, so such a run
    solves to a plausible shape with forces 100 or 1000 times off. Self-weight values are not checked where the
    file's own vertex loads replace them everywhere (``given``)."""
    notes = []
    used = mesh.referenced
    replaced = case.given is not None and bool(np.isfinite(np.asarray(case.given, dtype=float))[used].all())
    thickness = np.asarray(case.thickness, dtype=float)
    weighs = bool(case.self_weight and mesh.n_faces and not replaced and thickness.size and thickness.max() > 0)
    if weighs and case.unit_weight > LARGEST_LIKELY_UNIT_WEIGHT:
        notes.append(f"the unit weight {case.unit_weight:g} kN/m3 is more than any building material's (steel "
                     f"78.5 kN/m3): a density of {case.unit_weight:g} kg/m3 is {case.unit_weight * 9.80665e-3:.3g} "
                     f"kN/m3; the forces, reactions and thrust scale with it (the shape does not)")
    if case.live_load > LARGEST_LIKELY_LIVE_LOAD and not replaced:
        notes.append(f"the live load {case.live_load:g} kN/m2 is more than any floor, roof or snow load: "
                     f"{case.live_load:g} N/m2 is {case.live_load / 1000:g} kN/m2; the forces, reactions and thrust "
                     f"scale with it")
    if weighs and used.any():
        plan = np.ptp(mesh.vertices[used, :2], axis=0)
        span = float(plan.max())
        t = float(thickness.max())
        if span > 0 and t > LARGEST_LIKELY_THICKNESS_SHARE * span:
            notes.append(f"the thickness {t:g} m is {t / span:.2g} of the plan's extent ({span:.4g} m), too thick "
                         f"for a shell: check its unit (m; a small model needs its own, not form finding's default "
                         f"0.1 m)")
    return notes


def vertex_loads(mesh: PolygonMesh, case: LoadCase, vertices: np.ndarray | None = None) -> np.ndarray:
    """(n,) downward load per vertex (kN) of a :class:`LoadCase` at the given geometry."""
    check_loads(case, mesh.n_vertices)
    if case.line_load and not np.any(mesh.edge_face_count == 0):
        # it was ignored without a word: a line load acts on face-less edges only
        raise LoadError(f"line_load {case.line_load:g} kN/m acts on face-less line edges (arches, cable nets), and "
                        f"this mesh has none, so it would carry nothing; for a load on the faces give live_load "
                        f"(kN/m2 of plan)")
    if case.live_load and not mesh.n_faces:
        raise LoadError(f"live_load {case.live_load:g} kN/m2 acts on the faces' plan area, and this mesh has no "
                        f"faces, so it would carry nothing; for a load along its edges give line_load (kN/m)")
    f = np.zeros(mesh.n_vertices)
    if case.self_weight and mesh.n_faces:
        f += self_weight(mesh, vertices, case.thickness, case.unit_weight)
    if case.live_load:
        f += plan_area_load(mesh, vertices, case.live_load)
    if case.line_load:
        f += line_load(mesh, vertices, case.line_load, case.line_load_per)
    if case.point_loads is not None:
        f += np.asarray(case.point_loads, dtype=np.float64)
    if case.given is not None:
        g = np.asarray(case.given, dtype=np.float64)
        f = np.where(np.isnan(g), f, g)
    return f
