"""Masonry assessment by Heyman's safe theorem: thrust networks within the thickness of a vault.

A :class:`Vault` is a form diagram (the plan of the mesh, kept fixed) with loads, supports and, per vertex, the
heights of the intrados ``z_lower`` and the extrados ``z_upper`` (m). The safe theorem: if a compression-only
network in equilibrium with the loads lies between them, the vault stands. This module answers

* **feasibility** -- is there such a network? The certificate either way is the network that leaves the
  section the least: its largest excursion ``nu`` (m, vertical) is 0 for a safe vault, and otherwise names the
  vertex and the amount by which the best network must leave;
* **extreme states** -- minimum and maximum horizontal thrust ``T = sum_s |R_h,s|`` (kN, the sum of the
  horizontal reactions' magnitudes over the supports; twice the classical ``H`` for a two-legged arch);
* **minimum thickness** -- the smallest uniform scale ``beta`` of the thickness (about the middle surface) that
  still admits a network; the geometric safety factor is ``1 / beta``;
* **other load cases** -- the same questions for asymmetric, point and snow loads on a given shape.

Formulation (CONTRACT.md sign convention, eq. 12: ``sum_j w_ij (x_j - x_i) = (0, 0, -F_i)``, ``w > 0``
compression). With the plan fixed, horizontal equilibrium ``A_h w = 0`` is linear in the force densities ``w``
and the vertical equilibrium ``L(w) z = F`` is bilinear in ``(w, z)``.

*Exact sub-problem (LP).* For a fixed force pattern ``w = w_bar / rho`` (fixed force-density ratios, thrust
``T = T_bar / rho``) the vertical equilibrium ``sum_j w_bar_ij (z_j - z_i) + rho F_i = 0`` is LINEAR in the
heights and ``rho`` (the heights scale linearly with ``1 / thrust``). Bounds ``z_lower <= z <= z_upper``, edge
bounds ``q_min <= w <= q_max`` (bounds on ``rho``) and springing sections (below) are linear too, so the least
excursion, the minimum thrust (``max rho``) and the maximum thrust (``min rho``) over a fixed pattern are sparse
LPs, solved by HiGHS (:func:`scipy.optimize.linprog`); the minimum thickness over a fixed pattern is a bisection
on ``beta`` over these LPs (exact up to the bisection tolerance). For an edge-only chain (an arch) the plan
admits one pattern only, so these LPs are the exact answer.

*The pattern (NLP).* Over all patterns the problems are nonconvex: the variables ``(w, z)`` (and ``beta`` or
``nu``) with the bilinear vertical equilibrium go to CasADi/IPOPT (exact sparse derivatives, as compas_tno),
started from the LP optimum on the fixed-plan QP pattern of :func:`formfind.fixedplan.fixed_plan_weights`
(the force densities that best fit the middle surface). IPOPT's pattern is then made exactly horizontal
(smallest ``|w|``-weighted correction) and re-solved by the exact LP: the returned state is that LP's optimum, at
least as good as IPOPT's point, in exact equilibrium (heights from one sparse solve) and within the bounds.
IPOPT gives local optima: an "infeasible" verdict over all patterns is a local certificate (the best network
found), over a fixed pattern a global one.

Supports. Support heights are variables within their bounds (``support_heights="free"``, compas_tno's
default) or held at the mesh (``"fixed"``). A *springing* support (``Vault.springing``) sits on a horizontal
springing joint at height ``z0`` with half-width ``delta`` (m, at ``beta = 1``): its height is free and the line
of action of its reaction must cross the plane ``z = z0`` within ``delta`` of the support's plan position,
``|z_s - z0| |R_h| <= delta R_z`` (linear in ``(z, rho)`` for a fixed pattern); its excursion is measured
vertically, as ``|z_s - z0| - delta R_z / |R_h|``.

Every returned state passes the CONTRACT.md residual (``<= 1e-9``) and lies within its bounds to ``1e-9`` m (the
LPs are solved with the bounds tightened by ``1e-10`` times the vault's size, and the final heights come from an
exact solve, then checked). Edges: the bounds are checked at the vertices (the network's straight edges
between vertices are not checked).
"""
from __future__ import annotations

import argparse
import sys
import time
import warnings
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.optimize import linprog

from .errors import FormfindWarning, LoadError, NumericalBreakdown, OptionError, SupportError
from .options import add_mesh_file_arguments, did_you_mean, positive_number, vertex_count, whole_number
from .mesh import PolygonMesh, local_frame_origin
from .metrics import RESIDUAL_TARGET, active_edge_mask, residual_max_rel
from .results import rounding_note

__all__ = [
    "Vault",
    "AssessOptions",
    "AssessState",
    "pattern_lp",
    "feasibility",
    "thrust_extremes",
    "min_thickness",
    "semicircular_arch",
    "arch_min_thickness",
    "vault_from_structure",
    "vault_from_mesh",
    "load_case_loads",
    "assess",
    "plot_section",
    "add_arguments",
    "main",
]

BOUND_TOL = 1e-9
"""Bounds hold to this (m) in every returned state."""
PROBLEMS = ("feasible", "min_thrust", "max_thrust", "min_thickness")


# ================================================================================================ the vault
@dataclass(frozen=True, eq=False)
class Vault:
    """A vault for assessment: a form diagram with loads, supports, section bounds and edge force bounds.

    Parameters
    ----------
    mesh : PolygonMesh
        The form diagram; its plan ``vertices[:, :2]`` is kept, its heights ``vertices[:, 2]`` are the middle
        surface ``z_m`` (m) about which the thickness is scaled.
    supports : (s,) int64
        Supported vertices.
    loads : (n,) float64
        Downward loads (kN, >= 0).
    z_lower, z_upper : (n,) float64
        Intrados and extrados heights over the plan (m), ``z_lower <= z_m <= z_upper``. At ``beta`` the bounds are
        ``z_m + beta (z_lower - z_m)`` and ``z_m + beta (z_upper - z_m)`` unless ``section`` is given.
    q_min, q_max : (m,) float64
        Force-density bounds per canonical edge (kN/m); ``q_min < 0`` allows tension (ties, rings).
        Default ``0`` and ``+inf``.
    springing : dict or None
        ``{"index": (k,) support indices, "z0": (k,) springing heights (m), "delta": (k,) half-widths (m) at
        beta = 1, "centre": (k, 2) plan centres of the springing sections (default: the supports' plan)}``;
        see the module docstring.
    joints : dict or None
        ``{"edge": (k,) edge indices, "a": (k, 3) intrados end, "b": (k, 3) extrados end}`` of joint sections
        (m, at beta = 1; scaled about their midpoints): the line of edge ``e`` must cross the segment ``a b`` in
        the edge's vertical plane (``a`` below the line, ``b`` above), the classical check of a thrust line on
        the joints of voussoirs. Linear in the heights; fixed patterns only (``pattern="fixed"``).
    support_heights : {"free", "fixed"}
        Support heights within their bounds, or held at the mesh.
    section : callable or None
        ``section(beta) -> (z_lower, z_upper, delta)`` for sections that do not scale linearly (the radial
        section of an arch); ``delta`` may be None.
    thickness : (n,) float64 or None
        The thickness the bounds came from (m; recorded only).
    name : str
    frame_origin : (3,) float64 or None
        Set by :meth:`in_local_frame`: the point (m) of the input's frame this vault's origin is (messages add it
        back to name positions in the input's coordinates); None for a vault in its input's frame.
    """

    mesh: PolygonMesh
    supports: np.ndarray
    loads: np.ndarray
    z_lower: np.ndarray
    z_upper: np.ndarray
    q_min: np.ndarray | None = None
    q_max: np.ndarray | None = None
    springing: dict | None = None
    joints: dict | None = None
    support_heights: str = "free"
    section: object = None
    thickness: np.ndarray | None = None
    name: str = "vault"
    frame_origin: np.ndarray | None = None

    def __post_init__(self):
        n, m = self.mesh.n_vertices, self.mesh.n_edges
        s = np.unique(np.asarray(self.supports, dtype=np.int64).ravel())
        if s.size == 0:
            raise SupportError("the vault has no supports; give supports (e.g. --supports outer)")
        if s[0] < 0 or s[-1] >= n:
            raise SupportError(f"support {int(s[s >= n][0] if s[-1] >= n else s[0])} is not a vertex "
                               f"(valid 0..{n - 1})")
        object.__setattr__(self, "supports", s)
        F = np.asarray(self.loads, dtype=np.float64).reshape(-1)
        if F.shape != (n,) or not np.isfinite(F).all() or (F < 0).any():
            raise LoadError(f"loads must be (n,) = ({n},) finite numbers >= 0 (kN, downward)")
        object.__setattr__(self, "loads", F)
        zm = self.mesh.vertices[:, 2]
        for name in ("z_lower", "z_upper"):
            a = np.asarray(getattr(self, name), dtype=np.float64).reshape(-1)
            if a.shape != (n,) or np.isnan(a).any():
                raise OptionError(f"{name} must be (n,) = ({n},) heights (m) without NaN")
            object.__setattr__(self, name, a)
        bad = (self.z_lower > zm + 1e-12) | (self.z_upper < zm - 1e-12)
        if bad.any():
            raise OptionError(f"vertex {int(np.flatnonzero(bad)[0])}: the middle surface must lie between "
                              f"z_lower and z_upper")
        qmin = np.zeros(m) if self.q_min is None else np.broadcast_to(
            np.asarray(self.q_min, dtype=np.float64), (m,)).copy()
        qmax = np.full(m, np.inf) if self.q_max is None else np.broadcast_to(
            np.asarray(self.q_max, dtype=np.float64), (m,)).copy()
        if (qmin > qmax).any() or np.isnan(qmin).any() or np.isnan(qmax).any():
            raise OptionError(f"edge {int(np.flatnonzero(~(qmin <= qmax))[0])}: need q_min <= q_max")
        object.__setattr__(self, "q_min", qmin)
        object.__setattr__(self, "q_max", qmax)
        if self.joints is not None:
            jr = dict(self.joints)
            if set(jr) != {"edge", "a", "b"}:
                raise OptionError("joints must be a dict of 'edge', 'a', 'b'")
            je = np.asarray(jr["edge"], dtype=np.int64).reshape(-1)
            ja = np.asarray(jr["a"], dtype=np.float64).reshape(-1, 3)
            jb = np.asarray(jr["b"], dtype=np.float64).reshape(-1, 3)
            if not (len(je) == len(ja) == len(jb)) or (je < 0).any() or (je >= m).any():
                raise OptionError(f"joints: 'edge' (valid 0..{m - 1}), 'a' and 'b' must have one length")
            object.__setattr__(self, "joints", {"edge": je, "a": ja, "b": jb})
        if self.support_heights not in ("free", "fixed"):
            raise OptionError(f"support_heights must be 'free' or 'fixed', got {self.support_heights!r}")
        if self.springing is not None:
            raw = dict(self.springing)
            if not {"index", "z0", "delta"} <= set(raw) <= {"index", "z0", "delta", "centre"}:
                raise OptionError("springing must be a dict of 'index', 'z0', 'delta' (and optionally 'centre')")
            sp_ = {k: np.asarray(raw[k], dtype=np.float64 if k != "index" else np.int64).reshape(-1)
                   for k in ("index", "z0", "delta")}
            k_ = len(sp_["index"])
            if not (len(sp_["z0"]) == len(sp_["delta"]) == k_):
                raise OptionError("springing 'index', 'z0' and 'delta' must have one length")
            if not np.isin(sp_["index"], s).all():
                raise SupportError("every springing index must be a support")
            if (sp_["delta"] < 0).any() or not np.isfinite(sp_["delta"]).all():
                raise OptionError("springing half-widths 'delta' must be finite and >= 0 (m)")
            c = raw.get("centre")
            c = self.mesh.vertices[sp_["index"], :2] if c is None else np.asarray(c, dtype=np.float64)
            if c.shape != (k_, 2):
                raise OptionError(f"springing 'centre' must be ({k_}, 2) plan points (m)")
            sp_["centre"] = c
            object.__setattr__(self, "springing", sp_)

    # ------------------------------------------------------------------------------------------------ helpers

    def __repr__(self) -> str:
        """One line: name, the mesh's sizes, supports, thickness and total load (the dataclass default printed every
        bound and load, 7 000 characters for a 100-vertex vault, into a notebook cell)."""
        t = None if self.thickness is None else np.asarray(self.thickness, dtype=float)
        thick = ("" if t is None or not t.size else f"; thickness {float(t.min()):.4g} m" if np.ptp(t) == 0
                 else f"; thickness {float(t.min()):.4g}..{float(t.max()):.4g} m")
        return (f"<Vault {self.name!r}: {self.mesh._size_text()}; {len(self.supports)} supports{thick}; "
                f"total load {float(self.loads.sum()):.6g} kN; support heights {self.support_heights}>")

    @property
    def n(self) -> int:
        return self.mesh.n_vertices

    @property
    def held(self) -> np.ndarray:
        """(n,) bool: supports and unreferenced (inert) vertices."""
        h = ~self.mesh.referenced.copy()
        h[self.supports] = True
        return h

    @property
    def free(self) -> np.ndarray:
        return ~self.held

    def joint_ends(self, beta: float = 1.0):
        """``(a, b)`` (k, 3) joint ends at thickness scale ``beta`` (scaled about the joint midpoints)."""
        c = 0.5 * (self.joints["a"] + self.joints["b"])
        h = 0.5 * (self.joints["b"] - self.joints["a"])
        return c - beta * h, c + beta * h

    def bounds(self, beta: float = 1.0):
        """``(z_lower, z_upper, delta)`` at thickness scale ``beta`` (delta: springing half-widths or None)."""
        if self.section is not None:
            zl, zu, dl = self.section(float(beta))
            return np.asarray(zl, float), np.asarray(zu, float), (None if dl is None else np.asarray(dl, float))
        zm = self.mesh.vertices[:, 2]
        dl = None if self.springing is None else beta * self.springing["delta"]
        return zm + beta * (self.z_lower - zm), zm + beta * (self.z_upper - zm), dl

    def in_local_frame(self, origin) -> "Vault":
        """This vault moved by ``-origin`` (3,) m: the mesh, the section bounds, the springing sections, the joints
        and a ``section`` callable's heights, with ``frame_origin = origin``. :func:`_solve` runs a vault in site
        coordinates here (:func:`formfind.mesh.local_frame_origin`); every shift is exact there (Sterbenz)."""
        o = np.asarray(origin, dtype=np.float64)
        springing = None if self.springing is None else dict(
            self.springing, z0=self.springing["z0"] - o[2], centre=self.springing["centre"] - o[:2])
        joints = None if self.joints is None else dict(self.joints, a=self.joints["a"] - o, b=self.joints["b"] - o)
        section = None if self.section is None else _section_moved(self.section, float(o[2]))
        return replace(self, mesh=self.mesh.with_vertices(self.mesh.vertices - o), z_lower=self.z_lower - o[2],
                       z_upper=self.z_upper - o[2], springing=springing, joints=joints, section=section,
                       frame_origin=o)

    def in_input_coordinates(self, x: np.ndarray) -> np.ndarray:
        """Positions ``x`` (..., 3) m of this vault's frame in its input's (moved back by ``frame_origin``)."""
        return x if self.frame_origin is None else x + self.frame_origin

    def with_loads(self, loads, name=None) -> "Vault":
        return replace(self, loads=np.asarray(loads, dtype=np.float64), name=name or self.name)

    @classmethod
    def from_middle(cls, mesh, supports, loads, thickness, *, offset="vertical", **kwargs) -> "Vault":
        """A vault from its middle surface (the mesh) and a thickness per vertex.

        ``offset="vertical"``: intrados/extrados at ``z -+ t/2``. ``offset="normal"``: the faces of a shell of
        thickness ``t`` measured along the (area-weighted) vertex normal ``n``, projected to the vertical: the
        vertical half-extent is ``t / (2 |n_z|)`` (exact for a locally planar surface).
        """
        n = mesh.n_vertices
        t = np.broadcast_to(np.asarray(thickness, dtype=np.float64), (n,)).copy()
        if not np.isfinite(t).all() or (t < 0).any():
            raise LoadError("thickness must be finite and >= 0 (m) at every vertex")
        h = 0.5 * t
        if offset == "normal":
            if not mesh.n_faces:
                raise OptionError("offset='normal' needs faces; use offset='vertical' for edge-only networks")
            va = mesh.face_vector_areas()
            nv = np.zeros((n, 3))
            deg = mesh.face_degrees
            fid = np.repeat(np.arange(mesh.n_faces), deg)
            for k in range(3):
                nv[:, k] = np.bincount(mesh.face_indices, weights=va[fid, k], minlength=n)
            nrm = np.linalg.norm(nv, axis=1)
            nz = np.abs(nv[:, 2]) / np.where(nrm > 0, nrm, 1.0)
            h = h / np.maximum(nz, 0.05)
        elif offset != "vertical":
            raise OptionError(f"offset must be 'vertical' or 'normal', got {offset!r}")
        z = mesh.vertices[:, 2]
        return cls(mesh, supports, loads, z - h, z + h, thickness=t, **kwargs)


def _section_moved(section, dz: float):
    """``section(beta)`` with its heights lowered by ``dz`` (m): the section of a vault moved by ``-dz``."""
    def moved(beta):
        zl, zu, dl = section(beta)
        return np.asarray(zl, dtype=np.float64) - dz, np.asarray(zu, dtype=np.float64) - dz, dl
    return moved


# ================================================================================================ results
@dataclass(frozen=True)
class AssessOptions:
    """Options of the assessment (one default each).

    pattern : "optimise" (IPOPT over all patterns, then the exact LP on its pattern) or "fixed" (the LP on the
        start pattern only: exact and global for that pattern).
    tol : IPOPT tolerance; beta_tol : relative tolerance of the minimum-thickness bisection.
    max_iter : IPOPT iteration cap; time_limit : seconds per IPOPT solve (None: none).
    """

    pattern: str = "optimise"
    tol: float = 1e-9
    beta_tol: float = 1e-7
    max_iter: int = 3000
    time_limit: float | None = None

    def __post_init__(self):
        if self.pattern not in ("optimise", "fixed"):
            raise OptionError(f"pattern must be 'optimise' or 'fixed', got {self.pattern!r}")
        positive_number("tol", self.tol)
        positive_number("beta_tol", self.beta_tol)
        whole_number("max_iter", self.max_iter, minimum=0)
        positive_number("time_limit", self.time_limit, allow_none=True)


@dataclass(eq=False)
class AssessState:
    """One state of the assessment.

    Attributes
    ----------
    problem : "feasible", "min_thrust", "max_thrust" or "min_thickness".
    status : "ok" (a network within the bounds), "infeasible" (the best network leaves the section by
        ``excursion``), "unbounded" (maximum thrust without a finite bound) or "failed".
    vertices : (n, 3) m; weights : (m,) kN/m (0 on inactive edges): an exact equilibrium pair.
    thrust : sum over supports of |horizontal reaction| (kN).
    beta : thickness scale of the bounds the state lies in (1 except for min_thickness).
    excursion : (n,) m, how far each vertex lies outside its bounds (0 inside; springing supports: vertical
        excursion of the window); ``excursion_max`` and ``worst_vertex``.
    residual_max_rel : CONTRACT.md residual; bounds_ok : within the bounds to 1e-9 m.
    """

    problem: str
    status: str
    message: str
    vertices: np.ndarray
    weights: np.ndarray
    loads: np.ndarray
    thrust: float
    beta: float
    excursion: np.ndarray
    residual_max_rel: float
    bounds_ok: bool
    method: str
    time_s: float = 0.0
    info: dict = field(default_factory=dict)

    @property
    def exact(self) -> bool:
        """The residual within CONTRACT.md's 1e-9, or above it only from the float64 rounding of site coordinates
        (``info["rounding_limited"]``: the state solved in a frame at the vault's centre met it; the message
        says so)."""
        return bool(self.residual_max_rel <= RESIDUAL_TARGET or self.info.get("rounding_limited"))

    def __repr__(self) -> str:
        """One line: problem, status, thrust, beta, excursion and residual (the dataclass default printed every
        vertex and weight, 10 000 characters for a 100-vertex vault)."""
        figures = [f"thrust {self.thrust:.6g} kN" if np.isfinite(self.thrust) else "no network",
                   f"beta {self.beta:.6g}"]
        if self.excursion_max > 0:
            figures.append(f"leaves the section by {self.excursion_max:.3g} m at vertex {self.worst_vertex}")
        if np.isfinite(self.residual_max_rel):
            figures.append(f"residual {self.residual_max_rel:.1e}")
        return f"<AssessState {self.problem}: {self.status}; {', '.join(figures)}; {self.method}>"

    @property
    def has_network(self) -> bool:
        """False for a state without a network (its thrust NaN, every weight 0): the minimum or maximum thrust of a
        section no network fits, or a failed LP. :func:`write_assessment` writes no result folder for it."""
        return bool(np.isfinite(self.thrust))

    @property
    def excursion_max(self) -> float:
        return float(self.excursion.max()) if self.excursion.size else 0.0

    @property
    def worst_vertex(self) -> int:
        return int(np.argmax(self.excursion)) if self.excursion.size else -1

    def summary(self) -> dict:
        wv = self.worst_vertex
        return {"problem": self.problem, "status": self.status, "message": self.message, "method": self.method,
                "thrust": float(self.thrust), "beta": float(self.beta),
                "geometric_safety_factor": ((1.0 / self.beta) if self.problem == "min_thickness" and self.beta > 0
                                            and np.isfinite(self.beta) else None),
                "excursion_max": self.excursion_max,
                "worst_vertex": wv, "worst_vertex_xyz": [float(v) for v in self.vertices[wv]] if wv >= 0 else None,
                "residual_max_rel": float(self.residual_max_rel), "bounds_ok": bool(self.bounds_ok),
                "time_s": float(self.time_s),
                "info": {k: v for k, v in self.info.items() if isinstance(v, (int, float, str, bool, list))}}

    def to_thrust_result(self, vault: Vault, name: str | None = None):
        """This state as a :class:`formfind.results.ThrustResult` (for :func:`formfind.output.write_result_folder`)."""
        from .results import ThrustResult
        held = vault.held
        target = np.zeros((vault.n, 3))
        target[:, 2] = -self.loads
        target[held] = 0.0
        ok = self.status == "ok" and self.bounds_ok and self.exact
        return ThrustResult(kind="thrust", method=f"assess:{self.problem}", mesh=vault.mesh,
                            vertices=self.vertices, weights=self.weights, fixed=held, target=target,
                            converged=ok, status="converged" if ok else self.status, message=self.message,
                            iterations=int(self.info.get("iterations", 1)), time_s=self.time_s,
                            history={"distance": np.array([0.0])}, loads=self.loads, supports=vault.supports,
                            extra={"assess": self.summary()})


# ================================================================================================ linear pieces
class _Plan:
    """Precomputed incidence data of a vault (plan fixed)."""

    def __init__(self, vault: Vault):
        mesh = vault.mesh
        self.vault = vault
        n = mesh.n_vertices
        self.edges = np.asarray(mesh.edges, dtype=np.int64)
        self.held = vault.held
        self.free = ~self.held
        self.active = active_edge_mask(self.edges, self.held)
        self.act_idx = np.flatnonzero(self.active)
        ea = self.edges[self.act_idx]
        self.ea = ea
        ma = len(ea)
        rows = np.repeat(np.arange(ma), 2)
        self.C = sp.csr_matrix((np.tile([-1.0, 1.0], ma), (rows, ea.ravel())), shape=(ma, n))  # (Cx)_e = x_j - x_i
        self.P = mesh.vertices[:, :2]
        self.dp = self.C @ self.P  # (ma, 2)
        self.free_idx = np.flatnonzero(self.free)
        self.supp = vault.supports
        # variable heights: free vertices, and supports unless fixed (springing supports always)
        var = self.free.copy()
        if vault.support_heights == "free":
            var[vault.supports] = True
        if vault.springing is not None:
            var[vault.springing["index"]] = True
        self.var = var
        self.var_idx = np.flatnonzero(var)
        self.pos = -np.ones(n, dtype=np.int64)
        self.pos[self.var_idx] = np.arange(len(self.var_idx))
        spr = set() if vault.springing is None else set(vault.springing["index"].tolist())
        self.bounded = var & ~np.isin(np.arange(n), list(spr))
        self.L = max(float(mesh.bbox_diagonal), 1e-300)
        if vault.joints is not None:
            je = vault.joints["edge"]
            if not self.active[je].all():
                raise OptionError("joints must be on active edges (at least one free end)")
            i, j = self.edges[je, 0], self.edges[je, 1]
            d = self.P[j] - self.P[i]
            ell = np.linalg.norm(d, axis=1)
            if np.any(ell <= 0):
                raise OptionError("a joint's edge has zero plan length")
            self.j_i, self.j_j, self.j_dir, self.j_ell = i, j, d / ell[:, None], ell
        # horizontal equilibrium rows at free vertices: (C_f^T diag(dp_k)) w = 0
        Cf_T = self.C[:, self.free_idx].T.tocsr()
        self.A_h = sp.vstack([Cf_T @ sp.diags(self.dp[:, k]) for k in range(2)]).tocsr()

    def laplacian(self, wa):
        """(n, n) ``L = C^T W C``, ``(L z)_i = sum_j w_ij (z_i - z_j)``."""
        return (self.C.T @ sp.diags(wa) @ self.C).tocsr()

    def horizontal_reactions(self, wa):
        """(s, 2) ``R_h`` at the supports for active-edge force densities ``wa``."""
        return -(self.C[:, self.supp].T @ (wa[:, None] * self.dp))

    def thrust(self, wa) -> float:
        return float(np.linalg.norm(self.horizontal_reactions(wa), axis=1).sum())


def _make_exact_horizontal(plan: _Plan, wa: np.ndarray) -> np.ndarray:
    """Smallest ``|w|``-weighted change of ``wa`` with ``A_h w = 0`` exactly (zeros stay zero, signs kept)."""
    A = plan.A_h
    if A.shape[0] == 0:
        return wa.copy()
    d = np.abs(wa)
    scale = max(float(d.max()), 1e-300)
    D = sp.diags(d / scale)
    M = (A @ D @ A.T).tocsc()
    M = M + 1e-14 * max(float(np.abs(M.diagonal()).max()), 1e-300) * sp.eye(M.shape[0], format="csc")
    lu = spla.splu(M)
    w = wa.copy()
    for _ in range(4):
        r = A @ w
        if float(np.abs(r).max()) <= 1e-16 * scale * max(float(np.abs(plan.dp).max()), 1e-300):
            break
        w = w - (d / scale) * (A.T @ lu.solve(r))
    return w


def _exact_heights(plan: _Plan, wa, z_var, loads):
    """Heights of all vertices: variable supports from ``z_var``, free vertices from the exact vertical solve.

    ``sum_j w_ij (z_j - z_i) = -F_i`` at free vertices, i.e. ``L_ff z_f = F_f - L_fh z_h``; one sparse LU and two
    steps of iterative refinement.
    """
    vault = plan.vault
    z = vault.mesh.vertices[:, 2].copy()
    z[plan.var_idx] = z_var
    Lm = plan.laplacian(wa)
    f = plan.free_idx
    h = np.flatnonzero(plan.held)
    Kff = Lm[f][:, f].tocsc()
    rhs = loads[f] - Lm[f][:, h] @ z[h]
    lu = spla.splu(Kff)
    zf = lu.solve(rhs)
    for _ in range(2):
        zf = zf + lu.solve(rhs - Kff @ zf)
    if not np.isfinite(zf).all():
        raise np.linalg.LinAlgError("singular vertical equilibrium for this force pattern")
    z[f] = zf
    return z


def _joint_coeffs(plan: _Plan, P):
    """For joint ends ``P`` (k, 3): ``t = s / l`` so that the edge line's height at P is ``(1 - t) z_i + t z_j``."""
    s_ = np.einsum("ij,ij->i", P[:, :2] - plan.P[plan.j_i], plan.j_dir)
    return s_ / plan.j_ell


def _excursion(plan: _Plan, x, wa, beta):
    """(n,) m outside the bounds at ``beta`` (vertical; springing: outside the window), 0 inside."""
    vault = plan.vault
    zl, zu, dl = vault.bounds(beta)
    z = x[:, 2]
    exc = np.zeros(vault.n)
    b = plan.bounded
    exc[b] = np.maximum(np.maximum(zl[b] - z[b], z[b] - zu[b]), 0.0)
    if vault.joints is not None:
        A, B = vault.joint_ends(beta)
        ta, tb = _joint_coeffs(plan, A), _joint_coeffs(plan, B)
        zi, zj = z[plan.j_i], z[plan.j_j]
        miss = np.maximum(np.maximum(A[:, 2] - ((1 - ta) * zi + ta * zj), ((1 - tb) * zi + tb * zj) - B[:, 2]), 0.0)
        # charged to the edge's end nearer the joint
        near = np.where(0.5 * (ta + tb) > 0.5, plan.j_j, plan.j_i)
        np.maximum.at(exc, near, miss)
    if vault.springing is not None:
        w_full = np.zeros(len(plan.edges))
        w_full[plan.act_idx] = wa
        from .metrics import reactions
        R = reactions(x, w_full, plan.edges, vault.springing["index"], vault.loads)
        rh = np.linalg.norm(R[:, :2], axis=1)
        rz = R[:, 2]
        idx = vault.springing["index"]
        rhs = np.where(rh > 0, rh, 1.0)
        u = R[:, :2] / rhs[:, None]
        a = np.einsum("ij,ij->i", u, x[idx, :2] - vault.springing["centre"])
        ratio = np.maximum(rz, 0.0) / rhs  # R_z / |R_h|: vertical drop per unit of horizontal travel
        # vertical form of |u.(p_s - c) - (z_s - z0) |R_h| / R_z| <= delta
        e = np.abs(a * ratio - (z[idx] - vault.springing["z0"])) - dl * ratio
        e = np.where((rh > 0) & (rz > 0), np.maximum(e, 0.0), np.inf)
        exc[idx] = e
    return exc


def _rho_bounds(vault: Vault, plan: _Plan, wbar):
    """Bounds on ``rho`` from ``q_min <= wbar / rho <= q_max``; None if the pattern's signs violate them."""
    qmin = vault.q_min[plan.act_idx]
    qmax = vault.q_max[plan.act_idx]
    lo, hi = 0.0, np.inf
    pos, neg = wbar > 0, wbar < 0
    if np.any(neg & (qmin >= 0)) or np.any(pos & (qmax <= 0)) or np.any((wbar == 0) & ((qmin > 0) | (qmax < 0))):
        return None
    with np.errstate(divide="ignore"):
        c = pos & np.isfinite(qmax)
        if c.any():
            lo = max(lo, float((wbar[c] / qmax[c]).max()))
        c = pos & (qmin > 0)
        if c.any():
            hi = min(hi, float((wbar[c] / qmin[c]).min()))
        c = neg & np.isfinite(qmin)
        if c.any():
            lo = max(lo, float((wbar[c] / qmin[c]).max()))
        c = neg & (qmax < 0)
        if c.any():
            hi = min(hi, float((wbar[c] / qmax[c]).min()))
    return lo, hi


def _affine_heights(plan: _Plan, wa):
    """Heights as an affine map of the held variable heights and ``rho``: ``z = g0 + G y``, ``y = (z_h, rho)``.

    For the pattern ``w = wa / rho`` the free heights solve ``L_ff z_f = rho F_f - L_fh z_h`` (``L`` of ``wa``), so
    ``z_f = -L_ff^-1 L_fh z_h + rho L_ff^-1 F_f``: one sparse LU, ``k + 1`` solves (``k`` held variable heights,
    two steps of iterative refinement). Returns ``(g0 (n,), G (n, k + 1) dense, hv (k,) vertex indices)``.
    """
    vault = plan.vault
    n = vault.n
    Lm = plan.laplacian(wa)
    f = plan.free_idx
    hv = np.flatnonzero(plan.var & plan.held)
    hc = np.flatnonzero(~plan.var)
    Kff = Lm[f][:, f].tocsc()
    lu = spla.splu(Kff)
    zc = vault.mesh.vertices[:, 2]
    B = np.column_stack([-(Lm[f][:, hc] @ zc[hc]), -Lm[f][:, hv].toarray(), vault.loads[f]])
    X = lu.solve(B)
    for _ in range(2):
        X = X + lu.solve(B - Kff @ X)
    if not np.isfinite(X).all():
        raise np.linalg.LinAlgError("singular vertical equilibrium for this force pattern")
    g0 = zc.copy()
    g0[hv] = 0.0
    g0[f] = X[:, 0]
    G = np.zeros((n, len(hv) + 1))
    G[hv, np.arange(len(hv))] = 1.0
    G[f] = X[:, 1:]
    return g0, G, hv, Lm


def pattern_lp(vault: Vault, wbar: np.ndarray, problem: str = "feasible", beta: float = 1.0,
               margin: float | None = None) -> dict:
    """The exact LP over a fixed force pattern ``w = wbar / rho`` (module docstring).

    The heights are eliminated exactly (:func:`_affine_heights`): the variables are the free support heights
    (m), ``rho`` (dimensionless; ``rho = 1`` is ``wbar`` itself) and, for ``problem="feasible"``, the excursion
    ``nu >= 0`` (m). Rows: ``z_lower - nu <= z <= z_upper + nu`` at the bounded vertices, the springing windows
    and the joints; HiGHS with feasibility tolerances ``1e-10``.

    Parameters
    ----------
    vault : Vault
    wbar : (m,) force pattern (kN/m), horizontally in equilibrium (or the (m_active,) active part).
    problem : "feasible" (min nu), "min_thrust" (max rho, nu = 0), "max_thrust" (min rho, nu = 0).
    beta : thickness scale of the bounds.
    margin : bounds tightened by this (m); default ``1e-10`` times the bbox diagonal.

    Returns
    -------
    dict with ``status`` ("ok", "infeasible", "unbounded", "failed"), ``rho``, ``nu``, ``z_var`` (heights of the
    variable vertices), ``message``.
    """
    plan = _Plan(vault) if not isinstance(vault, _Plan) else vault
    vault = plan.vault
    wb = np.asarray(wbar, dtype=np.float64)
    wa = wb[plan.act_idx] if wb.shape == (len(plan.edges),) else wb
    F = vault.loads
    zl, zu, dl = vault.bounds(beta)
    margin = 1e-10 * plan.L if margin is None else float(margin)

    def fail(status, message):
        return {"status": status, "message": message, "rho": np.nan, "nu": np.inf if status == "infeasible"
                else np.nan, "z_var": None}

    rb = _rho_bounds(vault, plan, wa)
    if rb is None:
        return fail("infeasible", "the pattern's signs violate the edge force bounds")
    rho_lo, rho_hi = rb
    try:
        g0, G, hv, Lm = _affine_heights(plan, wa)
    except (np.linalg.LinAlgError, RuntimeError) as exc:
        return fail("failed", f"the pattern leaves the vertical equilibrium singular ({exc})")
    # normalise rho so that the load-driven heights are O(bbox diagonal): rho_n = kappa rho
    kappa = float(np.abs(G[:, -1]).max()) / plan.L
    kappa = kappa if kappa > 0 and np.isfinite(kappa) else 1.0
    G[:, -1] /= kappa
    rho_lo, rho_hi = rho_lo * kappa, rho_hi * kappa
    feas = problem == "feasible"
    ny = G.shape[1]
    nx = ny + (1 if feas else 0)
    irho, inu = ny - 1, ny
    rows, rhs = [], []

    def add(Arow, bvec):
        """rows ``Arow y (- nu) <= bvec`` (Arow over y only)."""
        if feas:
            Arow = np.column_stack([Arow, -np.ones(len(Arow))])
        rows.append(Arow)
        rhs.append(bvec)

    b = plan.bounded
    add(G[b], zu[b] - g0[b] - margin)
    add(-G[b], -(zl[b] - g0[b]) - margin)
    if vault.springing is not None:
        idx = vault.springing["index"]
        z0 = vault.springing["z0"]
        sel = np.searchsorted(plan.supp, idx)
        Rh = plan.horizontal_reactions(wa)[sel]
        rh = np.linalg.norm(Rh, axis=1)
        if np.any(rh <= 0):
            return fail("infeasible", "a springing support has no horizontal reaction in this pattern")
        # S = rho R_z = -(L z)_s + rho F_s = s0 + Sy y
        Ls = Lm[idx]
        Sy = np.asarray(-(Ls @ G))
        Sy[:, irho] += F[idx] / kappa
        s0 = -(Ls @ g0)
        u = Rh / rh[:, None]
        a = np.einsum("ij,ij->i", u, plan.P[idx] - vault.springing["centre"]) / rh
        coef = dl / rh
        Gz = G[idx]
        # |a S - (z_s - z0)| <= coef S + nu   (vertical form of the window), and S >= 0
        add(Gz - (a + coef)[:, None] * Sy, (a + coef) * s0 - g0[idx] + z0 - margin)
        add(-Gz + (a - coef)[:, None] * Sy, -(a - coef) * s0 + g0[idx] - z0 - margin)
        Arow = -Sy
        rows.append(np.column_stack([Arow, np.zeros(len(Arow))]) if feas else Arow)
        rhs.append(s0)
    if vault.joints is not None:
        JA, JB = vault.joint_ends(beta)
        for P, sign in ((JA, 1.0), (JB, -1.0)):
            t_ = _joint_coeffs(plan, P)
            # line height at P: h = (1 - t) z_i + t z_j;  sign (z_P - h) - nu <= -margin
            Hy = (1 - t_)[:, None] * G[plan.j_i] + t_[:, None] * G[plan.j_j]
            h0 = (1 - t_) * g0[plan.j_i] + t_ * g0[plan.j_j]
            add(-sign * Hy, -sign * (P[:, 2] - h0) - margin)
    A_ub = np.vstack(rows)
    b_ub = np.concatenate(rhs)
    keep = np.isfinite(b_ub)
    A_ub, b_ub = A_ub[keep], b_ub[keep]
    c = np.zeros(nx)
    rho_floor = 1e-9
    if problem == "feasible":
        c[inu] = 1.0
    elif problem == "min_thrust":
        c[irho] = -1.0
    elif problem == "max_thrust":
        c[irho] = 1.0
    else:
        raise OptionError(f"pattern_lp problem must be feasible, min_thrust or max_thrust, got {problem!r}")
    bounds = [(None, None)] * (ny - 1) + [(max(rho_lo, rho_floor), None if not np.isfinite(rho_hi) else rho_hi)]
    if feas:
        bounds.append((0.0, None))
    if bounds[irho][1] is not None and bounds[irho][1] < bounds[irho][0]:
        return fail("infeasible", "the edge force bounds admit no thrust scale for this pattern")
    # row scaling (HiGHS scales too; this keeps the 1e-10 tolerance meaningful in metres)
    rs = np.abs(A_ub).max(axis=1)
    rs = np.where(rs > 0, rs, 1.0)
    opts = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
    res = linprog(c, A_ub=sp.csr_matrix(A_ub / rs[:, None]), b_ub=b_ub / rs, bounds=bounds, method="highs",
                  options=opts)
    out = {"lp_status": int(res.status), "lp_message": res.message, "nit": int(getattr(res, "nit", 0) or 0)}
    if res.status == 2:
        out.update(fail("infeasible", "no network of this pattern lies within the bounds"))
        return out
    if res.status == 3:
        out.update(fail("unbounded", "the thrust is unbounded for this pattern"))
        return out
    if res.status != 0:
        out.update(fail("failed", f"HiGHS: {res.message}"))
        return out
    y = res.x[:ny]
    rho = float(y[irho]) / kappa
    nu = float(res.x[inu]) if feas else 0.0
    status = "ok"
    msg = "a network of this pattern lies within the bounds"
    if feas and nu > margin:
        status = "infeasible"
        msg = f"the best network of this pattern leaves the section by {nu:.6g} m"
    if problem == "max_thrust" and y[irho] <= rho_floor * (1 + 1e-6) and rho_lo < rho_floor:
        status = "unbounded"
        msg = "the maximum thrust is unbounded (a flat network fits the bounds)"
    z = g0 + G @ y
    out.update(status=status, message=msg, rho=rho, nu=nu, z_var=z[plan.var_idx])
    return out


# ================================================================================================ state builder
def _state_from_pattern(vault, plan, wa_bar, lp, problem, beta, method, t0, info=None) -> AssessState:
    """The exact state ``(z, wbar / rho)`` of an LP solution: heights from the exact solve, then checked."""
    n, m = vault.n, len(plan.edges)
    info = dict(info or {})
    if lp["z_var"] is None:
        x = vault.mesh.vertices.copy()
        w = np.zeros(m)
        return AssessState(problem, lp["status"], lp["message"], x, w, vault.loads, np.nan, beta,
                           np.full(n, np.inf) if lp["status"] == "infeasible" else np.zeros(n), np.inf, False,
                           method, time.perf_counter() - t0, info)
    rho = lp["rho"]
    wa = wa_bar / rho
    z = _exact_heights(plan, wa, lp["z_var"], vault.loads)
    x = vault.mesh.vertices.copy()
    x[:, 2] = z
    w = np.zeros(m)
    w[plan.act_idx] = wa
    target = np.zeros((n, 3))
    target[:, 2] = -vault.loads
    res = residual_max_rel(x, w, plan.edges, plan.free, target)
    exc = _excursion(plan, x, wa, beta)
    status = lp["status"]
    if status == "ok" and exc.max() > BOUND_TOL:
        status = "infeasible"
    bounds_ok = bool(exc.max() <= BOUND_TOL)
    wq = w[plan.act_idx]
    q_ok = bool(np.all(wq >= vault.q_min[plan.act_idx] - 1e-9) and np.all(wq <= vault.q_max[plan.act_idx] + 1e-9))
    info.update(rho=float(rho), q_bounds_ok=q_ok, lp_iterations=lp.get("nit", 0))
    msg = lp["message"]
    if status == "infeasible":
        k = int(np.argmax(exc))
        where = "above the extrados" if x[k, 2] > vault.bounds(beta)[1][k] else "below the intrados"
        if vault.springing is not None and k in set(vault.springing["index"].tolist()):
            where = "outside its springing section"
        at = [np.format_float_positional(c, precision=3, trim="-") for c in vault.in_input_coordinates(x[k])]
        msg = f"{msg}; it leaves the section most at vertex {k} (x = {at[0]}, y = {at[1]}), {where} by {exc[k]:.4g} m"
    return AssessState(problem, status, msg, x, w, vault.loads.copy(), plan.thrust(wa), beta, exc, res,
                       bounds_ok and q_ok, method, time.perf_counter() - t0, info)


_ASSESS_SUGGESTION = ("an assessment keeps the structure's plan as the thrust network's form diagram: give supports "
                      "under which this plan can carry the load in compression (--supports; supports= in Python), "
                      "or a mesh whose plan can")


def start_pattern(vault: Vault) -> np.ndarray:
    """(m,) the fixed-plan QP force densities that best fit the middle surface (:func:`fixed_plan_weights`)."""
    from .fixedplan import _SUGGEST as _FIXED_PLAN_SUGGESTION, fixed_plan_weights
    supported = np.zeros(vault.n, dtype=bool)
    supported[vault.supports] = True
    qp = fixed_plan_weights(vault.mesh, supported, vault.loads, vault.mesh.vertices[:, 2])
    if qp["status"] != "ok":
        # the fixed-plan solver's advice (form finding's moving plan) is no option here: an assessment keeps the
        # plan (`formfind assess cross-vault` was told to drop a --fixed-plan it never had)
        message = qp["message"].replace(_FIXED_PLAN_SUGGESTION, _ASSESS_SUGGESTION)
        # its verdict once: ": free vertices ..." or " at the target heights: ..." follow
        raise SupportError("no compression pattern on this plan"
                           + message.removeprefix("no compression-only equilibrium on this fixed plan"))
    return qp["weights"]


def _lp_min_thickness(vault, plan, wa, beta_tol, beta_hi=None):
    """Bisection on beta of the feasibility LP over a fixed pattern. Returns ``(beta, lp)`` (lp at beta)."""
    def feasible(b):
        lp = pattern_lp(plan, wa, "feasible", beta=b)
        return lp["status"] == "ok", lp

    hi = 1.0 if beta_hi is None else float(beta_hi)
    ok, lp_hi = feasible(hi)
    grow = 0
    while not ok:
        hi *= 2.0
        grow += 1
        if grow > 12:
            return np.inf, lp_hi
        ok, lp_hi = feasible(hi)
    hi0, lo = hi, 0.0
    while hi - lo > beta_tol * hi:
        if lo == 0.0 and hi <= beta_tol * hi0:
            # feasible down to a tolerance's share of the thickness: zero itself (the pattern's network on the
            # middle surface, a funicular input) or a value within tolerance of it; the relative test alone
            # would halve hi into underflow (1075 LPs, 12 s for the 101-vertex parabolic arch)
            ok, lp0 = feasible(0.0)
            return (0.0, lp0) if ok else (hi, lp_hi)
        mid = 0.5 * (lo + hi)
        ok, lp = feasible(mid)
        if ok:
            hi, lp_hi = mid, lp
        else:
            lo = mid
    return hi, lp_hi


MIN_THICKNESS_RAISES = 6   # times the bisection's beta is raised (by beta_tol, 4x more each time) when the exact
                           # state at its end leaves the bounds by the LP's tolerance (at most 1e-4 relative)


def _min_thickness_state(vault, plan, wa, beta_tol, method, t0, info, beta_hi=None):
    """``(state, lp)`` of the minimum thickness over a fixed pattern: the bisection (:func:`_lp_min_thickness`),
    then the exact state at the beta it ends on. The LP holds the bounds to its own tolerance, so at the end of
    the bisection the exact heights may leave the section by a hair (8e-9 m on the pavilion vault at 400
    vertices, moved by (1, 2, 3) m), which made the verdict "infeasible" at beta 0.72; the state is then checked
    at a beta raised by ``beta_tol``, 4x more each time, until it lies within that section (``info["beta_raised"]``,
    relative: the state is the certificate of the raised beta)."""
    beta, lp = _lp_min_thickness(vault, plan, wa, beta_tol, beta_hi=beta_hi)
    st = _state_from_pattern(vault, plan, wa, lp, "min_thickness", beta if np.isfinite(beta) else 1.0, method,
                             t0, info)
    step = beta_tol
    for _ in range(MIN_THICKNESS_RAISES if np.isfinite(beta) and lp["z_var"] is not None else 0):
        if st.status != "infeasible":
            break
        # the same exact state, checked against the section at the raised beta: a certificate there
        raised = _state_from_pattern(vault, plan, wa, lp, "min_thickness", beta * (1.0 + step), method, t0, info)
        if raised.status == "ok":
            raised.info["beta_raised"] = step
            return raised, lp
        step *= 4.0
    return st, lp


# ================================================================================================ the NLP
def _nlp(vault, plan, problem, wa0, z0, beta0, opts):
    """IPOPT over ``(w, z[, beta | nu])`` with the bilinear vertical equilibrium. Returns the active-edge ``w``."""
    import casadi as ca
    if vault.section is not None or vault.joints is not None:
        raise OptionError("pattern optimisation needs linear vertex sections (no 'section' callable, no joints); "
                          "use pattern='fixed'")
    F = vault.loads
    L = plan.L
    Fs = float(F[plan.free].mean()) if (F[plan.free] > 0).any() else 1.0
    Fs = Fs if Fs > 0 else 1.0
    ws = Fs / L
    ma = len(plan.act_idx)
    nv = len(plan.var_idx)
    zc = float(vault.mesh.vertices[:, 2].mean())
    zhat = (vault.mesh.vertices[:, 2] - zc) / L
    wv = ca.SX.sym("w", ma)
    zv = ca.SX.sym("z", nv)
    extra = ca.SX.sym("e", 1)
    Cvar = ca.DM(sp.csc_matrix(plan.C[:, plan.var_idx]))
    hold = np.flatnonzero(~plan.var)
    zconst = ca.DM(plan.C[:, hold] @ zhat[hold])
    dz = ca.mtimes(Cvar, zv) + zconst  # (ma,)
    Cf_T = ca.DM(sp.csc_matrix(plan.C[:, plan.free_idx].T))
    Cs_T = ca.DM(sp.csc_matrix(plan.C[:, plan.supp].T))
    g_v = ca.mtimes(Cf_T, wv * dz) - ca.DM(F[plan.free_idx] / Fs)
    # rows of A_h without an entry are 0 = 0 for every w (the y rows of an arch in the x-z plane): CasADi wants the
    # constraint vector dense, so they are left out
    Ah_rows = sp.csr_matrix(plan.A_h / L)
    Ah_rows.eliminate_zeros()
    Ah_rows = Ah_rows[np.flatnonzero(np.diff(Ah_rows.indptr) > 0)]
    g_h = ca.mtimes(ca.DM(sp.csc_matrix(Ah_rows)), wv)
    dpx = ca.DM(plan.dp[:, 0] / L)
    dpy = ca.DM(plan.dp[:, 1] / L)
    Rx = -ca.mtimes(Cs_T, wv * dpx)
    Ry = -ca.mtimes(Cs_T, wv * dpy)
    thrust = ca.sum1(ca.sqrt(Rx ** 2 + Ry ** 2 + 1e-16))
    zl, zu, _ = vault.bounds(1.0)
    zm = vault.mesh.vertices[:, 2]
    b = plan.bounded[plan.var_idx]
    bi = np.flatnonzero(b)
    gb = []
    if problem == "min_thickness":
        hu = (zu - zm)[plan.var_idx][bi] / L
        hl = (zm - zl)[plan.var_idx][bi] / L
        zmv = zhat[plan.var_idx][bi]
        gb = [zv[bi] - ca.DM(zmv) - extra * ca.DM(hu), ca.DM(zmv) - extra * ca.DM(hl) - zv[bi]]
        f = extra
        e_lb, e_ub, e0 = 0.0, np.inf, beta0
    elif problem == "feasible":
        zuv = (zu[plan.var_idx][bi] - zc) / L
        zlv = (zl[plan.var_idx][bi] - zc) / L
        gb = [zv[bi] - ca.DM(zuv) - extra, ca.DM(zlv) - zv[bi] - extra]
        f = extra
        e_lb, e_ub, e0 = 0.0, np.inf, 0.0
    else:
        zuv = (zu[plan.var_idx][bi] - zc) / L
        zlv = (zl[plan.var_idx][bi] - zc) / L
        gb = [zv[bi] - ca.DM(zuv), ca.DM(zlv) - zv[bi]]
        f = thrust if problem == "min_thrust" else -thrust
        e_lb, e_ub, e0 = 0.0, 0.0, 0.0
    if vault.springing is not None:
        idx = vault.springing["index"]
        sel = np.searchsorted(plan.supp, idx)
        z0s = (vault.springing["z0"] - zc) / L
        dl = vault.springing["delta"] / L
        Rz = -ca.mtimes(Cs_T, wv * dz)[sel] + ca.DM(F[idx] / Fs)
        rx, ry = Rx[sel], Ry[sel]
        rh2 = rx ** 2 + ry ** 2 + 1e-16
        rh = ca.sqrt(rh2)
        pc = (plan.P[idx] - vault.springing["centre"]) / L
        zs = zv[plan.pos[idx]]
        scale_d = extra if problem == "min_thickness" else 1.0
        nu_t = extra * rh2 if problem == "feasible" else 0.0
        # |R_h| R_z times the signed offset of the crossing from the centre, against the window
        off = (rx * ca.DM(pc[:, 0]) + ry * ca.DM(pc[:, 1])) * Rz - (zs - ca.DM(z0s)) * rh2
        win = scale_d * ca.DM(dl) * Rz * rh + nu_t
        gb += [off - win, -off - win, -Rz]
    g_ineq = ca.vertcat(*gb)
    g = ca.vertcat(g_h, g_v, g_ineq)
    n_eq = int(g_h.shape[0] + g_v.shape[0])
    n_in = int(g_ineq.shape[0])
    qmin = vault.q_min[plan.act_idx] / ws
    qmax = vault.q_max[plan.act_idx] / ws
    lbx = np.concatenate([qmin, np.full(nv, -np.inf), [e_lb]])
    ubx = np.concatenate([qmax, np.full(nv, np.inf), [e_ub]])
    x0 = np.concatenate([np.clip(wa0 / ws, qmin, qmax), (z0[plan.var_idx] - zc) / L, [e0]])
    lbg = np.concatenate([np.zeros(n_eq), np.full(n_in, -np.inf)])
    ubg = np.zeros(n_eq + n_in)
    ipopt = {"tol": float(opts.tol), "constr_viol_tol": 1e-11, "acceptable_tol": 1e-7, "max_iter": int(opts.max_iter),
             "print_level": 0, "sb": "yes", "linear_solver": "mumps", "bound_relax_factor": 0.0,
             "honor_original_bounds": "yes", "mu_init": 1e-4, "warm_start_init_point": "no"}
    if opts.time_limit is not None:
        ipopt["max_wall_time"] = float(opts.time_limit)
    try:
        solver = ca.nlpsol("assess", "ipopt", {"x": ca.vertcat(wv, zv, extra), "f": f, "g": g},
                           {"ipopt": ipopt, "print_time": False})
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        v = np.asarray(sol["x"]).ravel()
        st = solver.stats()
    except RuntimeError as exc:  # IPOPT refused the problem or failed hard: keep the start (the exact LP's state)
        return wa0, {"ipopt_status": f"error: {exc}".splitlines()[0], "ipopt_iterations": 0}
    if not np.isfinite(v).all():
        return wa0, {"ipopt_status": "non-finite", "ipopt_iterations": int(st.get("iter_count", 0))}
    return v[:ma] * ws, {"ipopt_status": str(st.get("return_status")), "ipopt_iterations": int(st.get("iter_count", 0)),
                         "ipopt_objective": float(v[-1]) if problem in ("min_thickness", "feasible") else None}


# ================================================================================================ public API
def _prepare(vault, w_start):
    plan = _Plan(vault)
    if not plan.free.any():
        raise SupportError("every vertex is supported: nothing to assess")
    if not vault.loads[plan.free].sum() > 0:
        raise LoadError("the total load on the free vertices is zero; give loads (kN, downward)")
    w0 = start_pattern(vault) if w_start is None else np.asarray(w_start, dtype=np.float64)
    if w0.shape != (len(plan.edges),):
        raise OptionError(f"w_start must be ({len(plan.edges)},) force densities")
    wa = _make_exact_horizontal(plan, w0[plan.act_idx])
    return plan, wa


def _solve(vault, problem, options=None, w_start=None) -> AssessState:
    origin = local_frame_origin(vault.mesh) if vault.frame_origin is None else None
    if origin is not None:   # site coordinates: solved in a frame at the vault's centre, returned in the input's
        return _state_in_input_frame(_solve(vault.in_local_frame(origin), problem, options, w_start), vault, origin)
    t0 = time.perf_counter()
    opts = options or AssessOptions()
    plan, wa = _prepare(vault, w_start)
    lp_problem = problem
    info = {"pattern": opts.pattern}
    # 1. exact LP over the start pattern
    if problem == "min_thickness":
        st, lp = _min_thickness_state(vault, plan, wa, opts.beta_tol, "lp", t0, info)
    else:
        lp = pattern_lp(plan, wa, lp_problem)
        st = _state_from_pattern(vault, plan, wa, lp, problem, 1.0, "lp", t0, info)
    st.info["start_value"] = _value(st)
    if (problem in ("min_thrust", "max_thrust") and st.status == "infeasible" and opts.pattern == "optimise"
            and w_start is None):
        # the start pattern does not fit: a feasible pattern first (least excursion), then the extreme from it
        fe = _solve(vault, "feasible", opts)
        if fe.status == "ok":
            out = _solve(vault, problem, opts, w_start=fe.weights)
            out.info["start"] = "feasibility state"
            out.time_s = time.perf_counter() - t0
            return out
        st.message = f"no network within the section was found ({fe.message})"
        st.excursion = fe.excursion
        return st
    if opts.pattern == "fixed" or st.status in ("unbounded", "failed") or lp["z_var"] is None:
        return st
    # 2. IPOPT over all patterns from the LP state, 3. exact LP on IPOPT's pattern
    wa_start = st.weights[plan.act_idx]
    w_ip, ip_info = _nlp(vault, plan, problem, wa_start, st.vertices[:, 2], st.beta, opts)
    info.update(ip_info)
    try:
        wa2 = _make_exact_horizontal(plan, w_ip)
        if problem == "min_thickness":
            st2, _ = _min_thickness_state(vault, plan, wa2, opts.beta_tol, "ipopt+lp", t0, info,
                                          beta_hi=max(st.beta, 1e-3))
        else:
            st2 = _state_from_pattern(vault, plan, wa2, pattern_lp(plan, wa2, lp_problem), problem, 1.0,
                                      "ipopt+lp", t0, info)
    except (np.linalg.LinAlgError, RuntimeError, ValueError) as exc:
        st.info["ipopt_note"] = f"IPOPT's pattern rejected: {exc}"
        return st
    st2.info["start_value"] = st.info["start_value"]
    if _better(st2, st, problem):
        return st2
    st.info.update({k: v for k, v in info.items() if k.startswith("ipopt")})
    st.info["ipopt_note"] = "IPOPT's pattern was not better than the start pattern; the start state is returned"
    st.time_s = time.perf_counter() - t0
    return st


def _state_in_input_frame(st: AssessState, vault: Vault, origin: np.ndarray) -> AssessState:
    """A state of ``vault`` solved in the frame moved by ``-origin``, in the input's frame: positions moved back,
    the residual of the returned positions (``info["frame_residual_max_rel"]``: the solve's), and where their
    float64 rounding alone puts it above 1e-9 ``info["rounding_limited"]`` and a note in the message."""
    x = st.vertices + origin
    inert = ~vault.mesh.referenced
    x[inert] = vault.mesh.vertices[inert]   # bit for bit: one far from the mesh does not round-trip exactly
    res = st.residual_max_rel
    info = dict(st.info, local_frame_origin=[float(c) for c in origin], frame_residual_max_rel=float(res))
    message = st.message
    if np.isfinite(res):
        target = np.zeros((vault.n, 3))
        target[:, 2] = -st.loads
        res = residual_max_rel(x, st.weights, vault.mesh.edges, vault.free, target)
        note = rounding_note(vault.mesh, res, st.residual_max_rel)
        if note:
            info["rounding_limited"] = True
            message += "; " + note
    return replace(st, vertices=x, residual_max_rel=res, message=message, info=info)


def _value(st):
    if st.problem == "feasible":
        return st.excursion_max
    if st.problem == "min_thickness":
        return st.beta
    return st.thrust


def _better(a, b, problem):
    """Is state a better than state b (both exact)?"""
    if not a.exact:
        return False
    if not b.exact:
        return True
    if problem in ("min_thrust", "max_thrust"):
        if a.status == "ok" and b.status != "ok":
            return True
        if a.status != "ok":
            return False
        return a.thrust < b.thrust if problem == "min_thrust" else a.thrust > b.thrust
    if problem == "min_thickness" and (a.status == "ok") != (b.status == "ok"):
        return a.status == "ok"     # a thinner beta whose state leaves the section is no minimum thickness
    va, vb = _value(a), _value(b)
    return bool(va < vb)


def feasibility(vault: Vault, options: AssessOptions | None = None, w_start=None) -> AssessState:
    """Is there a compression-only network within the section? The least-excursion network either way.

    Returns an :class:`AssessState` with ``status="ok"`` (excursion 0: the network is the certificate) or
    ``"infeasible"`` with ``excursion`` (n,) m, ``worst_vertex`` and the amount in ``message``.
    """
    return _solve(vault, "feasible", options, w_start)


def thrust_extremes(vault: Vault, options: AssessOptions | None = None, w_start=None):
    """``(min_thrust_state, max_thrust_state)``: networks within the section with the least / largest thrust."""
    return _solve(vault, "min_thrust", options, w_start), _solve(vault, "max_thrust", options, w_start)


def min_thickness(vault: Vault, options: AssessOptions | None = None, w_start=None) -> AssessState:
    """The smallest thickness scale ``beta`` that admits a network (geometric safety factor ``1 / beta``).

    The thickness is scaled about the middle surface (the loads are kept). The state lies within the bounds at
    ``beta`` (bisection upper end, relative tolerance ``options.beta_tol``).
    """
    return _solve(vault, "min_thickness", options, w_start)


# ================================================================================================ the arch
def semicircular_arch(n_voussoirs: int = 200, radius: float = 1.0, thickness: float = 0.1,
                      unit_weight: float = 20.0, depth: float = 1.0) -> Vault:
    """A semicircular arch of voussoirs as an edge-only chain (the classical Heyman / Milankovitch set-up).

    ``n_voussoirs`` equal voussoirs with radial joints over the half-circle of centreline radius ``R``; each
    weighs ``unit_weight * depth * R * t * dtheta`` (kN: the annular sector, i.e. weight proportional to the
    thickness along the arc) and is a vertex of the chain at its centroid (centroid radius
    ``rho_c = (2/3)(r_e^3 - r_i^3)/(r_e^2 - r_i^2) sin(dtheta/2)/(dtheta/2)``, ``r_i, e = R -+ t/2``). The chain
    edge between two voussoirs carries the force on their joint, so the thrust line is checked where the
    classical analysis checks it: the line of each edge must cross its radial joint (``n_voussoirs - 1``
    joints) within ``r_i <= r <= r_e`` (the section measured radially), and the two end edges must cross the
    springing joints (``z = 0``, ``r_i <= |x| <= r_e``). The supports are vertices at ``x = -+(R + t)`` with
    free heights, so the reaction may meet the springing anywhere in the section. The vertex heights are not
    bounded (they are construction points of the funicular polygon).

    Returns
    -------
    Vault (edge-only mesh of ``n_voussoirs + 2`` vertices; vertex 0 and the last are the supports; the joints
    are scaled radially about ``R`` by ``beta``).
    """
    whole_number("n_voussoirs", n_voussoirs, minimum=4)
    for name, value in (("radius", radius), ("thickness", thickness), ("unit_weight", unit_weight),
                        ("depth", depth)):
        positive_number(name, value)
    if not thickness < 2 * radius:
        raise OptionError(f"thickness must be below 2 radius (the intrados radius R - t/2 > 0), got thickness "
                          f"{thickness!r} for radius {radius!r}")
    nv = int(n_voussoirs)
    R, t = float(radius), float(thickness)
    dth = np.pi / nv
    th = -np.pi / 2 + dth * (np.arange(nv) + 0.5)  # centroid angles from the crown (vertical)
    ri, re = R - t / 2, R + t / 2
    rho_c = (2.0 / 3.0) * (re ** 3 - ri ** 3) / (re ** 2 - ri ** 2) * np.sin(dth / 2) / (dth / 2)
    xs = R + t  # support vertices outside the chain in plan
    x = np.concatenate([[-xs], rho_c * np.sin(th), [xs]])
    z = np.concatenate([[0.0], rho_c * np.cos(th), [0.0]])
    V = np.column_stack([x, np.zeros_like(x), z])
    lines = np.column_stack([np.arange(nv + 1), np.arange(1, nv + 2)])
    mesh = PolygonMesh.from_faces(V, [], lines)
    loads = np.concatenate([[0.0], np.full(nv, unit_weight * depth * R * t * dth), [0.0]])
    phi = -np.pi / 2 + dth * np.arange(nv + 1)  # joint angles; edge k = (k, k + 1) crosses joint k
    u = np.column_stack([np.sin(phi), np.zeros_like(phi), np.cos(phi)])
    u[[0, -1], 2] = 0.0
    inf = np.full(nv + 2, np.inf)
    return Vault(mesh, np.array([0, nv + 1]), loads, -inf, inf,
                 joints={"edge": np.arange(nv + 1), "a": ri * u, "b": re * u},
                 thickness=np.full(nv + 2, t), name=f"semicircular arch t/R={t / R:.4g}")


def arch_min_thickness(n_voussoirs: int = 200, radius: float = 1.0, t_start: float = 0.2,
                       rel_tol: float = 1e-6, max_rounds: int = 20):
    """Minimum thickness ratio ``t / R`` of a semicircular arch under its own weight (self-consistent).

    The thickness scale ``beta`` of :func:`min_thickness` keeps the loads and voussoir centroids of the arch it
    was built with; the arch is rebuilt at ``beta t`` (weights and centroids of the thinner arch) until
    ``beta = 1`` to ``rel_tol``. Returns ``(t_over_R, state, vault)``: the state lies within the section of the
    returned (thinnest) vault at ``beta`` (1 up to ``rel_tol``).
    """
    positive_number("t_start", t_start)
    positive_number("rel_tol", rel_tol)
    whole_number("max_rounds", max_rounds)
    t = float(t_start) * radius
    st = vault = None
    for _ in range(max_rounds):
        vault = semicircular_arch(n_voussoirs, radius, t)
        st = min_thickness(vault, AssessOptions(pattern="fixed", beta_tol=min(1e-8, rel_tol / 10)))
        if not np.isfinite(st.beta):
            raise NumericalBreakdown("the arch admits no thrust line at any thickness")
        t_new = st.beta * t
        if abs(t_new - t) <= rel_tol * t:
            t = t_new
            break
        t = t_new
    return t / radius, st, vault


# ================================================================================================ catalogue, loads
def _positive_thickness(value) -> float:
    """``value`` as a thickness (m), or a LoadError: text ("0.3", which was read as a number, and "abc", a raw
    ValueError), booleans, an infinity (accepted by the catalogue path) and values <= 0 are refused."""
    import numbers
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) or not (
            np.isfinite(value) and value > 0):
        raise LoadError(f"thickness must be a positive number of metres, got {value!r}")
    return float(value)


def vault_from_structure(name_or_structure, size: int | None = None, thickness: float | None = None,
                         offset: str = "vertical", support_heights: str = "free", loads=None) -> Vault:
    """A :class:`Vault` from a catalogue structure: its mesh as the middle surface, its supports and self-weight.

    ``thickness`` (m) defaults to the structure's; the loads default to its self-weight (input geometry,
    CONTRACT.md) plus its live and point loads. Edge-only structures (the arch) carry their line/point loads.
    """
    from .structures import load_structure
    from .thrust import ThrustNetwork
    st = load_structure(name_or_structure, size=size) if isinstance(name_or_structure, str) else name_or_structure
    t = _positive_thickness(st.thickness if thickness is None else thickness)
    if loads is None:
        net = ThrustNetwork.from_structure(replace(st, thickness=t))
        loads = net.vertex_loads()
    return Vault.from_middle(st.mesh, st.supports, loads, t, offset=offset if st.mesh.n_faces else "vertical",
                             support_heights=support_heights, name=st.name)


def vault_from_mesh(mesh, supports="outer", thickness: float = 0.1, unit_weight: float = 20.0,
                    offset: str = "vertical", support_heights: str = "free", name: str = "mesh",
                    loads=None) -> Vault:
    """A :class:`Vault` from a designer's own mesh (say, read by :func:`formfind.formats.read_mesh_file`): the
    mesh is the middle surface, loaded by its self-weight at the input geometry (CONTRACT.md).

    Parameters
    ----------
    mesh : PolygonMesh
        Vertices (n, 3) in m, z up.
    supports : str or array-like
        A support rule of :mod:`formfind.supports` (default ``"outer"``: the outer boundary loop), indices or an
        (n,) bool mask.
    thickness : float
        Uniform thickness (m), > 0.
    unit_weight : float
        kN/m³, > 0.
    offset, support_heights : as :meth:`Vault.from_middle` and :func:`assess`.
    loads : (n,) float64, optional
        Vertex loads (kN, downward) instead of the self-weight (a ``.sss`` file's stored loads, say).
    """
    from .loads import LoadCase
    from .thrust import ThrustNetwork
    t = _positive_thickness(thickness)
    net = ThrustNetwork(mesh, supports, LoadCase(thickness=t, unit_weight=unit_weight), name=name)
    return Vault.from_middle(mesh, net.supports, net.vertex_loads() if loads is None else loads, t,
                             offset=offset if mesh.n_faces else "vertical", support_heights=support_heights,
                             name=name)


LOAD_CASES = ("self", "asym:Q", "point:X,Y:P", "snow:Q")


def load_case_loads(vault: Vault, spec: str, base_loads=None) -> tuple[np.ndarray, str]:
    """(n,) loads (kN) of a load case on the vault's shape, and its label.

    ``self``: the vault's own loads. ``asym:Q``: plus a live load ``Q`` (kN/m² of plan) on the half ``x < x_mid``
    (faces: each face's plan area to its vertices; edge-only: half of each edge's plan length to its ends).
    ``snow:Q``: plus ``Q`` kN/m² of plan over the whole vault. ``point:X,Y:P``: plus ``P`` kN at the free vertex
    nearest to ``(X, Y)`` in plan; a point more than the longest edge outside the plan's bounding box is an
    OptionError naming the plan's extent.
    """
    from .loads import plan_area_load
    F = vault.loads.copy() if base_loads is None else np.asarray(base_loads, dtype=np.float64).copy()
    mesh = vault.mesh
    spec = spec.strip()
    kind, _, arg = spec.partition(":")

    def plan_share(q, mask_x=None):
        if mesh.n_faces:
            fl = plan_area_load(mesh, None, 1.0) if mask_x is None else None
            if mask_x is not None:
                areas = np.abs(mesh.face_plan_areas())
                cen = np.add.reduceat(mesh.vertices[mesh.face_indices, 0], mesh.face_offsets[:-1]) \
                    / mesh.face_degrees          # each face's mean x
                per_face = np.where(cen < mask_x, areas, 0.0)
                share = np.repeat(per_face / mesh.face_degrees, mesh.face_degrees)
                fl = np.bincount(mesh.face_indices, weights=share, minlength=mesh.n_vertices)
            return q * fl
        e = mesh.edges
        d = np.abs(mesh.vertices[e[:, 1], 0] - mesh.vertices[e[:, 0], 0])
        if mask_x is not None:
            d = np.where(0.5 * (mesh.vertices[e[:, 1], 0] + mesh.vertices[e[:, 0], 0]) < mask_x, d, 0.0)
        return q * 0.5 * (np.bincount(e[:, 0], weights=d, minlength=mesh.n_vertices)
                          + np.bincount(e[:, 1], weights=d, minlength=mesh.n_vertices))

    forms = {"self": "self (no value)", "asym": "asym:Q (Q kN/m2 of plan on the half x < x_mid, e.g. asym:2)",
             "snow": "snow:Q (Q kN/m2 of plan over the whole vault, e.g. snow:1.5)",
             "point": "point:X,Y:P (P kN at the free vertex nearest to the plan point X, Y in m, e.g. point:0,0:50)"}

    def bad(detail=None):      # which part is wrong: it said only "bad load case" and listed the forms
        if kind not in forms:
            return OptionError(f"bad load case {spec!r}: unknown kind {kind!r}{did_you_mean(kind, forms)}; use one "
                               f"of {', '.join(LOAD_CASES)} (kN, kN/m2, m)")
        return OptionError(f"bad load case {spec!r}: {detail + '; ' if detail else ''}write it as {forms[kind]}")

    if kind == "self":
        if arg:
            raise bad("self takes no value")
        label = "self-weight"
    elif kind in ("asym", "snow"):
        try:
            q = float(arg)
        except ValueError:
            raise bad(f"{arg!r} is not a number" if arg else "Q is missing") from None
        if not (np.isfinite(q) and q >= 0):
            raise bad(f"Q must be a finite number >= 0, got {q:g}")
        xm = 0.5 * (mesh.vertices[:, 0].min() + mesh.vertices[:, 0].max())
        F = F + plan_share(q, xm if kind == "asym" else None)
        label = f"{'asymmetric live' if kind == 'asym' else 'snow'} load {q:g} kN/m2"
    elif kind == "point":
        xy, _, p = arg.rpartition(":")
        try:
            X, Y = (float(v) for v in xy.split(","))
        except ValueError:
            raise bad(f"the plan point {xy!r} is not two numbers X,Y" if xy else "X,Y and P are missing") from None
        try:
            P = float(p)
        except ValueError:
            raise bad(f"the load {p!r} is not a number") from None
        if not (np.isfinite(P) and P >= 0 and np.isfinite(X) and np.isfinite(Y)):
            raise bad(f"X, Y must be finite and P a finite number >= 0, got {X:g},{Y:g}:{P:g}")
        d = np.linalg.norm(mesh.vertices[:, :2] - [X, Y], axis=1)
        d[vault.held] = np.inf
        k = int(np.argmin(d))
        # a point off the vault (a typo, or millimetres) went to the nearest free vertex, however far: 100,100 on
        # the 10 m pavilion vault loaded vertex 88, 130 m away. Refused beyond one edge length outside the plan.
        lo, hi = mesh.vertices[:, :2].min(axis=0), mesh.vertices[:, :2].max(axis=0)
        ev = mesh.vertices[mesh.edges[:, 1], :2] - mesh.vertices[mesh.edges[:, 0], :2]
        margin = float(np.linalg.norm(ev, axis=1).max()) if len(ev) else 0.0
        if np.any(np.array([X, Y]) < lo - margin) or np.any(np.array([X, Y]) > hi + margin):
            raise bad(f"the plan point {X:g},{Y:g} lies off the vault, whose plan spans x {lo[0]:.6g}..{hi[0]:.6g}, "
                      f"y {lo[1]:.6g}..{hi[1]:.6g} m (its nearest free vertex, {k}, is {d[k]:.3g} m away)")
        F[k] += P
        label = f"point load {P:g} kN at vertex {k}"
    else:
        raise bad()
    F[vault.held] = np.where(np.isfinite(F[vault.held]), F[vault.held], 0.0)
    return F, label


# ================================================================================================ orchestration
def assess(vault: Vault, load_cases=(), options: AssessOptions | None = None) -> dict:
    """All states of an assessment: ``{"feasible", "min_thrust", "max_thrust", "min_thickness"}`` under the
    vault's loads, plus ``"case-<k>"`` feasibility states for every extra load case (:func:`load_case_loads`).

    Returns ``{key: (label, AssessState, Vault)}`` in a fixed order. ``load_cases``: strings (one string is one
    case), each refused (OptionError) before any state is solved.
    """
    opts = options or AssessOptions()
    # one string is one case ("asym:2" was read character by character: "unknown kind 'a'"), and a bad case is
    # refused before the four states' solves, not after them
    cases = [load_cases] if isinstance(load_cases, str) else list(load_cases)
    extra = [load_case_loads(vault, spec) for spec in cases]
    out = {"feasible": ("self-weight: feasibility", feasibility(vault, opts), vault)}
    mn, mx = thrust_extremes(vault, opts)
    out["min_thrust"] = ("self-weight: minimum thrust", mn, vault)
    out["max_thrust"] = ("self-weight: maximum thrust", mx, vault)
    out["min_thickness"] = ("self-weight: minimum thickness", min_thickness(vault, opts), vault)
    for k, (F, label) in enumerate(extra):
        v = vault.with_loads(F)
        out[f"case-{k + 1}"] = (label + ": feasibility", feasibility(v, opts), v)
    return out


def _section_rows(mesh, axis):
    """Vertices near the mid-line ``axis`` = 1 (y = mid, along x) or 0 (x = mid, along y), sorted."""
    V = mesh.vertices
    other = 1 - axis if axis in (0, 1) else 1
    mid = 0.5 * (V[:, axis].min() + V[:, axis].max())
    d = np.abs(V[:, axis] - mid)
    h = np.median(mesh.edge_lengths()) if mesh.n_edges else 1.0
    sel = np.flatnonzero(d <= max(d.min() + 0.25 * h, 1e-12))
    return sel[np.argsort(V[sel, other])], other


def plot_section(path, vault: Vault, state: AssessState, title: str = "") -> str:
    """The network drawn inside the section of the vault (matplotlib, PNG). Returns the path.

    Edge-only networks (arches): the whole chain in the x-z plane with its joints (intrados to extrados,
    scaled by the state's ``beta``) and the thrust line. Surfaces: the two mid-sections (y = mid along x, x =
    mid along y): intrados/extrados band at ``beta``, the middle surface and the network's heights. The vertex
    where the network leaves the section most is marked.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    x = state.vertices
    beta = state.beta if np.isfinite(state.beta) else 1.0
    zl, zu, _ = vault.bounds(beta)
    if vault.mesh.n_faces == 0:
        fig, ax = plt.subplots(figsize=(8, 4.5))
        if vault.joints is not None:
            A, B = vault.joint_ends(beta)
            ax.plot(np.vstack([A[:, 0], B[:, 0]]), np.vstack([A[:, 2], B[:, 2]]), color="0.6", lw=0.6)
            ax.plot(A[:, 0], A[:, 2], color="0.3", lw=1.0, label="intrados")
            ax.plot(B[:, 0], B[:, 2], color="0.3", lw=1.0, label="extrados")
        else:
            order = np.argsort(x[:, 0])
            ax.fill_between(x[order, 0], np.where(np.isfinite(zl), zl, np.nan)[order],
                            np.where(np.isfinite(zu), zu, np.nan)[order], color="0.85", label="section")
        e = vault.mesh.edges
        ax.plot(np.vstack([x[e[:, 0], 0], x[e[:, 1], 0]]), np.vstack([x[e[:, 0], 2], x[e[:, 1], 2]]),
                color="C3", lw=1.4)
        ax.plot([], [], color="C3", label="thrust line")
        axes = [ax]
    else:
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
        for ax, axis in zip(axes, (1, 0)):
            sel, other = _section_rows(vault.mesh, axis)
            s_ = vault.mesh.vertices[sel, other]
            ax.fill_between(s_, zl[sel], zu[sel], color="0.85", label=f"section (beta = {beta:.4g})")
            ax.plot(s_, vault.mesh.vertices[sel, 2], color="0.5", lw=0.8, ls="--", label="middle surface")
            ax.plot(s_, x[sel, 2], color="C3", lw=1.6, marker="o", ms=2.5, label="network")
            ax.set_xlabel(f"{'xy'[other]} (m) at {'xy'[axis]} = mid")
    wv = state.worst_vertex
    if wv >= 0 and state.excursion_max > BOUND_TOL:
        for ax in axes:
            ax.plot(x[wv, 0] if vault.mesh.n_faces == 0 else np.nan, x[wv, 2], "kx", ms=10)
        axes[0].annotate(f"leaves by {state.excursion_max:.3g} m at vertex {wv}", (0.02, 0.95),
                         xycoords="axes fraction", va="top", color="k")
    for ax in axes:
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_ylabel("z (m)")
        ax.legend(loc="lower center", fontsize=7)
    fig.suptitle(title or f"{state.problem}: {state.status}, thrust {state.thrust:.4g} kN, beta {beta:.4g}",
                 fontsize=10)
    fig.tight_layout()
    tmp = str(path) + ".tmp.png"
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    import os
    os.replace(tmp, str(path))
    return str(path)


def _table(rows) -> str:
    head = ("state", "status", "thrust (kN)", "beta", "safety factor", "excursion (m)", "worst vertex", "residual",
            "bounds ok", "method", "time (s)")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def number(value, spec):
        """``-`` where a state has no such figure (None, or NaN/inf: an infeasible state's thrust, residual)."""
        return "-" if value is None or not np.isfinite(value) else format(value, spec)
    for r in rows:
        lines.append("| " + " | ".join([
            r["label"], r["status"], number(r["thrust"], ".6g"), number(r["beta"], ".6g"),
            number(r["geometric_safety_factor"], ".4g"), number(r["excursion_max"], ".3g"), str(r["worst_vertex"]),
            number(r["residual_max_rel"], ".1e"), str(r["bounds_ok"]), r["method"], f"{r['time_s']:.2f}"]) + " |")
    return "\n".join(lines) + "\n"


def write_assessment(states: dict, outdir, command: str | None = None, pictures: bool = True) -> dict:
    """Write the assessment folder atomically: one result folder per state that has a network (``OUTDIR/<key>/``,
    CONTRACT.md layout plus ``section.png``), ``assess.json`` and ``assess.md`` (the table of figures). Returns the
    JSON dict, each state's row with ``folder`` (its key, or None). ``states``: key (the state's folder name) ->
    ``(label, AssessState, Vault)``.

    A state without a network (:attr:`AssessState.has_network`: the minimum or maximum thrust where no network
    fits the section) gets no folder: one held the input mesh as ``network.obj`` with zero forces, its pictures
    drew that mesh as the network (reactions included) and ``section.png`` as lying within the section. Its row
    says why, and the feasibility state's folder holds the network that leaves the section least.
    """
    from pathlib import Path
    from .io import atomic_output_dir, atomic_write_text
    from .output import json_text, rewrite_result_json, versions, write_result_folder
    rows = []
    with atomic_output_dir(outdir) as tmp:
        tmp = Path(tmp)
        for key, (label, st, v) in states.items():
            summ = st.summary()
            summ["label"] = label
            summ["key"] = key
            summ["folder"] = key if st.has_network else None
            rows.append(summ)
            if not st.has_network:
                continue
            res = st.to_thrust_result(v)
            written = write_result_folder(res, tmp / key, command=command, pictures=pictures, diagrams=pictures,
                                          vtp=False, extra_summary={"assess": summ})
            if pictures:
                try:
                    plot_section(tmp / key / "section.png", v, st, title=f"{label}: {st.status}")
                except Exception as exc:  # pictures are optional; never lose the result for them
                    summ.setdefault("warnings", []).append(f"section.png not written: {exc}")
                # the state's result.json and report: section.png in them (or the warning why it is not)
                rewrite_result_json(tmp / key, {**written, "assess": summ})
        doc = {"schema_version": 1, "kind": "assess", "command": command, "versions": versions(),
               "states": rows}
        atomic_write_text(tmp / "assess.json", json_text(doc))
        atomic_write_text(tmp / "assess.md", "# formfind assess\n\n" + _table(rows))
    return doc


# ================================================================================================ command line
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``formfind assess STRUCTURE --thickness T [--load-case ...] -o OUTDIR``."""
    parser.add_argument("structure", help="catalogue structure name or .toml spec, a mesh file (.obj .off .ply "
                                          "...; its mesh is the middle surface), or 'semicircular-arch'")
    parser.add_argument("--size", type=vertex_count, default=None,
                        help="target vertex count of a catalogue structure or spec (arch: voussoirs)")
    parser.add_argument("--thickness", type=float, required=True, help="thickness (m) of the vault")
    parser.add_argument("--supports", default=None,
                        help="support rule (mesh files: default the supports the file marks, else outer; catalogue: "
                             "replaces the spec's); see README")
    parser.add_argument("--unit-weight", type=float, default=None,
                        help="kN/m3 (default 20, or the spec's)")
    add_mesh_file_arguments(parser)
    parser.add_argument("--offset", choices=["vertical", "normal"], default="vertical",
                        help="intrados/extrados at z -+ t/2 (vertical) or along the normal, projected")
    parser.add_argument("--load-case", action="append", default=[], metavar="CASE",
                        help="extra load case, repeatable: asym:Q | snow:Q (kN/m2 of plan) | point:X,Y:P (kN)")
    parser.add_argument("--pattern", choices=["optimise", "fixed"], default="optimise",
                        help="IPOPT over all force patterns then the exact LP (optimise), or the LP on the "
                             "fixed-plan QP pattern only (fixed)")
    parser.add_argument("--support-heights", choices=["free", "fixed"], default="free",
                        help="support heights free within the section, or held at the mesh")
    parser.add_argument("--time-limit", type=float, default=None, help="seconds per IPOPT solve")
    parser.add_argument("-o", "--out", metavar="OUTDIR", help="output folder (written atomically)")
    parser.add_argument("--json", action="store_true", help="print assess.json on stdout")
    parser.add_argument("--no-pictures", action="store_true", help="skip the pictures")
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--quiet", action="store_true", help="no table on stderr")
    g.add_argument("--verbose", action="store_true", help="more detail on stderr")


def _vault_of_input(args) -> Vault:
    """The vault of ``formfind assess``'s STRUCTURE: a mesh file (supports by --supports, default the file's marked
    ones, else outer; self-weight of --thickness and --unit-weight where the file stores no loads) or a catalogue
    name / spec (--supports and --unit-weight replace its own)."""
    from .structures import check_input_options, load_structure
    from .supports import resolve_supports
    if check_input_options(args.structure, args.size, args.units, args.up):   # as solve reads it (.sss: pins)
        from .loads import LoadCase
        from .thrust import ThrustNetwork
        unit_weight = 20.0 if args.unit_weight is None else args.unit_weight
        net = ThrustNetwork.from_file(args.structure, supports=args.supports, units=args.units or "m", up=args.up,
                                      loads=LoadCase(thickness=args.thickness, unit_weight=unit_weight))
        return vault_from_mesh(net.mesh, net.supports, args.thickness, unit_weight, offset=args.offset,
                               support_heights=args.support_heights, name=net.name, loads=net.vertex_loads())
    st = load_structure(args.structure, size=args.size)
    if args.supports:
        st = replace(st, supports=resolve_supports(st.mesh, args.supports), supports_rule=args.supports)
    if args.unit_weight is not None:
        st = replace(st, unit_weight=float(args.unit_weight))
    return vault_from_structure(st, thickness=args.thickness, offset=args.offset,
                                support_heights=args.support_heights)


def main(args) -> int:
    """Run ``formfind assess``; exit 0 when every state is an exact certificate (residual <= 1e-9, bounds to
    1e-9, or a solved infeasibility verdict), 1 when a solve failed; bad input raises FormfindInputError (2)."""
    import shlex
    if not (args.thickness > 0 and np.isfinite(args.thickness)):
        raise OptionError(f"--thickness must be a positive number of metres, got {args.thickness}")
    if args.time_limit is not None and not args.time_limit > 0:
        raise OptionError("--time-limit must be positive (s)")
    if args.time_limit is not None and args.pattern == "fixed":
        # it bounds each IPOPT solve, and the fixed pattern runs the LPs only: dropped without a word
        raise OptionError("--time-limit bounds each IPOPT solve, and --pattern fixed runs the exact LPs only: drop "
                          "--time-limit, or use --pattern optimise")
    if args.unit_weight is not None and not (args.unit_weight > 0 and np.isfinite(args.unit_weight)):
        raise OptionError(f"--unit-weight must be a positive number of kN/m3, got {args.unit_weight}")
    unit_weight = 20.0 if args.unit_weight is None else args.unit_weight
    opts = AssessOptions(pattern=args.pattern, time_limit=args.time_limit)
    if args.structure == "semicircular-arch":
        # the classical set-up has its own supports, radial section and fixed pattern: options that set those
        # were dropped without a word (and --unit-weight, which it takes, was not passed)
        ignored = [option for option, given in (("--supports", args.supports), ("--time-limit", args.time_limit),
                                            ("--offset normal", args.offset != "vertical"),
                                            ("--support-heights fixed", args.support_heights != "free"),
                                            ("--units", getattr(args, "units", None)),
                                            ("--up", getattr(args, "up", None))) if given]
        if ignored:
            raise OptionError(f"{', '.join(ignored)}: semicircular-arch is the classical set-up (supports at its "
                              f"springings, radial joints, the LP on its one force pattern), which "
                              f"{'this option does' if len(ignored) == 1 else 'these options do'} not change: drop "
                              f"{' and '.join(option.split()[0] for option in ignored)}")
        vault = semicircular_arch(args.size or 200, 1.0, args.thickness, unit_weight=unit_weight)
        opts = replace(opts, pattern="fixed")
    else:
        vault = _vault_of_input(args)
        # a thickness or unit weight in another unit (3 m on a 10 m vault, kg/m3) is assessed as given: warned of,
        # as form finding warns of it
        from .loads import LoadCase, unlikely_load_notes
        for note in unlikely_load_notes(vault.mesh, LoadCase(thickness=args.thickness, unit_weight=unit_weight)):
            warnings.warn(note, FormfindWarning, stacklevel=2)
    states = assess(vault, args.load_case, opts)     # every load case checked before any work
    argv = getattr(args, "argv", None)     # ["assess", ...] from formfind.cli.main and _module_main
    command = "formfind " + " ".join(shlex.quote(a) for a in argv) if argv else None
    rows = []
    for key, (label, st, _) in states.items():
        r = st.summary()
        r["label"] = label
        rows.append(r)
    doc = {"states": rows}
    if args.out:
        doc = write_assessment(states, args.out, command=command, pictures=not args.no_pictures)
    if args.json:
        from .output import json_text
        sys.stdout.write(json_text(doc))
    if not args.quiet:
        sys.stderr.write(_table(rows))
    ok = all(st.status in ("infeasible", "unbounded")
             or (st.status == "ok" and st.exact and st.bounds_ok)
             for _, st, _ in states.values())
    return 0 if ok else 1


def _module_main(argv=None) -> int:
    """``python -m formfind.assess [ARGS]``: the same options, messages and exit codes as ``formfind assess``."""
    parser = argparse.ArgumentParser(prog="python -m formfind.assess")
    add_arguments(parser)
    from .cli import run_command      # the command line's error contract, as `formfind assess` has it
    args = parser.parse_args(argv)
    args.argv = ["assess", *(sys.argv[1:] if argv is None else argv)]
    return run_command(main, args, prog="formfind assess")


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(_module_main())
