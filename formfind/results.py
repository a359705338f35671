"""Result types: plain data (dataclasses of arrays) that serialise to JSON without the objects that made them."""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from . import metrics
from .errors import OptionError
from .mesh import PolygonMesh

__all__ = ["FormFindingResult", "PerfectResult", "ThrustResult", "SCHEMA_VERSION", "OUTPUT_UNITS", "check_result"]

SCHEMA_VERSION = 1


def _f(x):
    """JSON-safe float (None for non-finite)."""
    x = float(x)
    return x if np.isfinite(x) else None


def check_result(result, what: str = "result") -> None:
    """OptionError unless ``result`` is a :class:`FormFindingResult` (what form_find, perfect_laplacian and the
    baselines return)."""
    if not isinstance(result, FormFindingResult):
        raise OptionError(f"{what} must be a formfind result (what form_find or perfect_laplacian returns), not "
                          f"{type(result).__name__}")


def in_input_frame(result: "FormFindingResult", mesh: PolygonMesh, origin: np.ndarray) -> "FormFindingResult":
    """A result solved in the frame moved by ``-origin`` (:func:`formfind.mesh.local_frame_origin`), given back in
    the frame of the input ``mesh``: positions and recorded iterates moved by ``+origin`` (m; the held vertices,
    supports and inert ones, are the input's, bit for bit), the input mesh, and
    ``extra["local_frame_origin"]`` recording the frame. Force densities, loads and the history do not depend on
    the frame. The residual is that of the returned positions; where their float64 rounding alone puts it above
    CONTRACT.md's target (the solve's own met it), a warning says so (the storage, not the solve, limits it)."""
    origin = np.asarray(origin, dtype=np.float64)
    solved = result.residual_max_rel
    held = np.asarray(result.fixed, dtype=bool)

    def moved_back(x):
        x = np.asarray(x) + origin
        x[held] = mesh.vertices[held]   # bit for bit: an inert vertex far from the mesh does not round-trip exactly
        return x

    iterates = None if result.iterates is None else [moved_back(x) for x in result.iterates]
    out = replace(result, mesh=mesh, vertices=moved_back(result.vertices), iterates=iterates,
                  extra=dict(result.extra, local_frame_origin=[float(c) for c in origin]))
    note = rounding_note(mesh, out.residual_max_rel, solved)
    if note:
        out.warnings = list(out.warnings) + [note]
    return out


def rounding_note(mesh: PolygonMesh, residual: float, solved: float) -> str | None:
    """The warning for positions moved back from a local frame whose ``residual`` (CONTRACT.md) is above 1e-9 from
    their float64 rounding alone (the solve's own residual, ``solved``, met it), or None. :func:`in_input_frame`
    and the masonry assessment's states give it."""
    if not (np.isfinite(residual) and residual > metrics.RESIDUAL_TARGET >= solved):
        return None
    far = float(np.abs(mesh.bounding_box).max())
    return (f"the mesh lies {far:.3g} m from the origin, where float64 rounds a coordinate to {np.spacing(far):.2g} "
            f"m: the returned positions balance the loads to residual_max_rel {residual:.2g}, above the "
            f"{metrics.RESIDUAL_TARGET:g} target, from that rounding alone (the solve ran in a frame at the mesh's "
            f"centre, to {solved:.2g}, so the force densities do not suffer from it); move the mesh near the origin "
            f"for exact positions")


def moved_callback(callback, origin: np.ndarray):
    """The iteration ``callback`` of a solve run in the frame moved by ``-origin``, fed the positions ``info["x"]``
    in the input's frame (None stays None)."""
    if callback is None:
        return None
    origin = np.asarray(origin, dtype=np.float64)
    return lambda info: callback({**info, "x": info["x"] + origin} if "x" in info else info)


#: The units of every figure a result reports (result.json's ``units``; inputs are converted on reading).
OUTPUT_UNITS = {"length": "m", "force": "kN", "load": "kN", "force_density": "kN/m", "time": "s"}

@dataclass
class FormFindingResult:
    """Common fields of every solver result (scipy.optimize-like).

    Attributes
    ----------
    vertices : (n, 3) result positions (m).
    weights : (m,) weights / force densities (kN/m for thrust networks) that solved together with ``vertices``;
        0 on inactive edges (both ends fixed).
    fixed : (n,) bool, held vertices (boundary / supports; unreferenced vertices are inert and also held).
    target : (n, 3) right-hand side ``g`` of ``sum_j w_ij (x_j - x_i) = g_i`` at free vertices.
    converged, status, message, iterations : the outcome; ``status`` is one of ``converged``, ``max_iters``,
        ``time_limit``, ``breakdown``, ``stopped``, ``infeasible``, ``diverged`` (forces growing without bound:
        no compression-only equilibrium near the shape) and ``stalled`` (the rate left cannot reach tol).
    history : dict of per-iteration arrays (change, distance, residual, min_weight, max_weight, deviation, time).
    residual_max_rel : CONTRACT.md residual of the returned pair.
    """

    kind: str
    method: str
    mesh: PolygonMesh
    vertices: np.ndarray
    weights: np.ndarray
    fixed: np.ndarray
    target: np.ndarray
    converged: bool
    status: str
    message: str
    iterations: int
    time_s: float
    history: dict
    evaluations: int = 0
    iterates: list | None = None
    options: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)

    # ------------------------------------------------------------------ derived metrics (one implementation)
    @property
    def edges(self) -> np.ndarray:
        return self.mesh.edges

    @property
    def free(self) -> np.ndarray:
        return ~self.fixed

    @property
    def active(self) -> np.ndarray:
        return metrics.active_edge_mask(self.edges, self.fixed)

    @property
    def residual_max_rel(self) -> float:
        return metrics.residual_max_rel(self.vertices, self.weights, self.edges, self.free, self.target)

    @property
    def deviation(self) -> dict:
        return metrics.deviations(self.vertices, self.mesh.vertices, self.mesh.bbox_diagonal)

    @property
    def vanishing_edges(self) -> np.ndarray:
        """(k,) indices of active edges with ``w < 1e-12 max(w)``."""
        return np.flatnonzero(metrics.vanishing_edge_mask(self.weights, self.active))

    @property
    def forces(self) -> dict:
        """Per-edge figures, each an (m,) array in the order of ``mesh.edges``: ``force_density`` (kN/m, the
        weights), ``force`` = w |e| (kN, compression positive) and ``horizontal_force`` = w |e_xy| (kN)."""
        return metrics.axial_forces(self.vertices, self.weights, self.edges)

    def save(self, outdir, **options) -> dict:
        """Write this result's folder (CONTRACT.md) to ``outdir``, as ``formfind solve`` / ``perfect`` do:
        :func:`formfind.output.write_result_folder` with its keyword ``options`` (``pictures=False``,
        ``diagrams="none"``, ``input_path=...``, ...). Returns the ``result.json`` dict (``files``: what it holds).

        >>> res.save("out/vault", pictures=False)["files"][:3]       # doctest: +SKIP
        ['airy.obj', 'diagrams.json', 'force_diagram.compas.json']
        """
        import inspect
        from .options import did_you_mean
        from .output import write_result_folder
        valid = [p for p in inspect.signature(write_result_folder).parameters if p not in ("result", "outdir")]
        unknown = [k for k in options if k not in valid]
        if unknown:
            raise OptionError(f"unknown option {unknown[0]!r} of save{did_you_mean(unknown[0], valid)}; valid: "
                              f"{', '.join(valid)}")
        return write_result_folder(self, outdir, **options)

    def summary(self) -> dict:
        """The figures of ``result.json`` that every kind shares (CONTRACT.md)."""
        w_act = self.weights[self.active]
        dev = self.deviation
        out = {
            "schema_version": SCHEMA_VERSION,
            "kind": self.kind,
            "method": self.method,
            "converged": bool(self.converged),
            "status": self.status,
            "message": self.message,
            "iterations": int(self.iterations),
            "evaluations": int(self.evaluations),
            "time_s": float(self.time_s),
            "residual_max_rel": _f(self.residual_max_rel),
            "deviation_max": dev["deviation_max"],
            "deviation_rms": dev["deviation_rms"],
            "height_deviation_max": dev["height_deviation_max"],
            "plan_deviation_max": dev["plan_deviation_max"],
            "bbox_diagonal": float(self.mesh.bbox_diagonal),
            "min_force_density": _f(w_act.min()) if w_act.size else None,
            "max_force_density": _f(w_act.max()) if w_act.size else None,
            "n_vertices": self.mesh.n_vertices,
            "n_edges": self.mesh.n_edges,
            "n_faces": self.mesh.n_faces,
            "n_fixed": int(self.fixed[self.mesh.referenced].sum()),
            "n_inactive_edges": int((~self.active).sum()),
            "n_vanishing_edges": int(len(self.vanishing_edges)),
            "distance_estimate": _f(self.history["distance"][-1]) if len(self.history.get("distance", [])) else None,
            "warnings": list(self.warnings),
            "options": self.options,
            "units": dict(OUTPUT_UNITS),     # CONTRACT.md: every output is in metres and records the units
        }
        for key, val in self.extra.items():
            out[key] = val
        return out

    def _repr_html_(self) -> str:
        """Jupyter: a picture of the network and the figures (formfind.notebook)."""
        from .notebook import result_html
        return result_html(self)

    def __repr__(self) -> str:
        s = self.summary()
        return (f"<{type(self).__name__} {self.kind}/{self.method}: {self.status}, {self.iterations} iterations, "
                f"residual {s['residual_max_rel']:.2e}, deviation_max {s['deviation_max']:.3g}, "
                f"{self.mesh.n_vertices} vertices>")


@dataclass(repr=False)
class PerfectResult(FormFindingResult):
    """Result of :func:`formfind.perfect.perfect_laplacian` (``kind = "perfect"``).

    Extra attributes: ``mu`` (the uniform scale of Section 3.3: edge lengths / input lengths of the positive
    edges, median), ``existence`` (the LP verdict dict, see :func:`formfind.perfect.existence_lp`), ``planar``.
    """

    mu: float = 1.0
    planar: bool = True
    existence: dict | None = None

    def summary(self) -> dict:
        out = super().summary()
        ex = self.existence or {}
        out["perfect_laplacian_exists"] = ex.get("verdict")
        out["lp_min_weight"] = ex.get("min_weight")
        out["lp_zero_edges"] = ex.get("zero_edges", [])
        out["mu"] = _f(self.mu)
        out["planar"] = bool(self.planar)
        out["flipped_faces"] = self.extra.get("flipped_faces", [])
        return out


@dataclass(repr=False)
class ThrustResult(FormFindingResult):
    """Result of :func:`formfind.thrust.form_find` (``kind = "thrust"``).

    Extra attributes: ``loads`` (n,) kN downward, ``supports`` (s,) indices, ``thrust_scale``.
    """

    loads: np.ndarray = field(default_factory=lambda: np.zeros(0))
    supports: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def reactions(self) -> np.ndarray:
        """(s, 3) force each support exerts on the network (kN)."""
        return metrics.reactions(self.vertices, self.weights, self.edges, self.supports, self.loads)

    @property
    def rise(self) -> float:
        free = self.free & self.mesh.referenced
        if not free.any() or not len(self.supports):
            return 0.0
        return float(self.vertices[free, 2].max() - self.vertices[self.supports, 2].min())

    def summary(self) -> dict:
        out = super().summary()
        fr = self.forces
        act = self.active
        f_act = fr["force"][act]
        out["min_force"] = _f(f_act.min()) if f_act.size else None
        out["max_force"] = _f(f_act.max()) if f_act.size else None
        out["total_load"] = float(self.loads.sum())
        reactions = self.reactions if len(self.supports) else np.zeros((0, 3))     # computed once: a property
        out["reaction_sum"] = [float(v) for v in reactions.sum(axis=0)]
        horizontal = np.hypot(reactions[:, 0], reactions[:, 1])
        out["total_thrust"] = float(horizontal.sum())          # sum over supports of |(rx, ry)| (kN)
        out["max_horizontal_reaction"] = float(horizontal.max()) if horizontal.size else 0.0
        out["rise"] = self.rise
        out["max_face_nonplanarity"] = float(metrics.face_nonplanarity(
            self.vertices, self.mesh.face_offsets, self.mesh.face_indices).max()) if self.mesh.n_faces else 0.0
        out["n_supports"] = int(len(self.supports))
        return out
