"""Thrust networks: compression-only form finding under dead load (paper Section 6, eq. 12).

A :class:`ThrustNetwork` is a polygon mesh + supports + loads + material. :func:`form_find` returns the nearby
network in exact equilibrium ``sum_j w_ij (x_j - x_i) = (0, 0, -F_i)`` at every free vertex with ``w_ij > 0``
(compression), by the multiplicative update (eq. 8) solved for all three coordinates at once.

The thrust scale. Scaling every weight by ``s`` leaves the plan unchanged and scales the load-driven part of the
heights by ``1/s`` (``z = z_h + z_p / s`` with ``z_h`` the support-driven harmonic part and ``z_p = K^-1 F``), so
the plain normalisation of Algorithm 1 would fix the rise arbitrarily. Each evaluation picks the scale in closed
form: the least-squares fit of the free heights to the input's (``t = <z_p, ẑ - z_h> / <z_p, z_p>``), or, with
``rise``, the scale that makes ``max free z - min support z = rise``. The pair returned is ``(x, w / t)``, which
solves eq. 12 exactly. The fixed point then has every non-vanishing edge at a common ratio of its input length.

Modes:

* default: all coordinates move (the paper's method), accelerated by safeguarded Anderson on log-weights;
* flat input (a form diagram in plan) with ``rise``: the plan moves by the planar perfect Laplacian (Algorithm 1
  on the plan, supports fixed; TNA's horizontal equilibrium with guaranteed compression), then the heights come
  from one vertical solve at the given rise;
* ``fixed_plan``: the plan is kept exactly; the force densities solve a convex QP (exact horizontal equilibrium,
  ``w >= 0``, least vertical defect at the target heights), then the heights follow from the vertical solve.

Free (unsupported) boundary: with ``w > 0`` every free vertex lies in the convex hull of its neighbours in plan,
so free edges curve inward in plan; faces that flip in plan are reported.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from . import metrics
from .accel import (VANISHING_SHARE, Evaluation, IterationOptions, check_iteration_options, iterate_weights,
                    resolve_accel)
from .errors import LoadError, NumericalBreakdown, OptionError, SupportError
from .laplacian import LaplacianSystem
from .loads import LoadCase, unlikely_load_notes, vertex_loads
from .mesh import PolygonMesh, check_mesh, local_frame_origin
from .metrics import RESIDUAL_TARGET
from .options import callable_or_none, did_you_mean, flag, make_options, positive_number, start_log_weights
from .perfect import STEADY_MODES, PerfectOptions, flipped_faces, perfect_laplacian
from .results import ThrustResult, in_input_frame, moved_callback
from .steady import CONTINUE_MAX_SOLVES, SteadyState, SteadyStateProgram
from .supports import resolve_supports, vertex_selection

__all__ = ["ThrustNetwork", "ThrustOptions", "form_find"]


@dataclass(frozen=True, eq=False, init=False)
class ThrustNetwork:
    """A polygon mesh with supports, loads and material (SI: m, kN, kN/m³; z up).

    Parameters
    ----------
    mesh : PolygonMesh
    supports : (s,) int indices of the supported vertices (fixed in space; they take reactions), an (n,) bool
        mask, or a support rule string (``"outer"``, ``"corners"``, ... as ``--supports``: see
        :func:`formfind.supports.resolve_supports`); stored as sorted unique int64 indices. Fractional, boolean
        (other than a mask) or text indices raise :class:`SupportError`.
    loads : LoadCase (self-weight from thickness x unit weight, area, line and point loads); default
        ``LoadCase()`` (0.1 m x 20 kN/m³).
    name : label for reports.
    **load_fields : :class:`LoadCase` fields given directly (``ThrustNetwork(mesh, "outer", thickness=0.2)``),
        replacing those of ``loads``; a name that is not a field is a :class:`LoadError` naming the nearest.
    """

    mesh: PolygonMesh
    supports: np.ndarray
    loads: LoadCase = field(default_factory=LoadCase)
    name: str = "network"

    def __init__(self, mesh: PolygonMesh, supports, loads: LoadCase | None = None, name: str = "network",
                 **load_fields):
        # written out (not the dataclass's) so that load fields can be given here: the generated one raised a
        # bare TypeError ("unexpected keyword argument 'thickness'") for ThrustNetwork(mesh, "outer", thickness=0.2)
        loads = LoadCase() if loads is None else loads
        if load_fields and isinstance(loads, LoadCase):
            loads = loads.replaced(**load_fields)
        for name_, value in (("mesh", mesh), ("supports", supports), ("loads", loads), ("name", name)):
            object.__setattr__(self, name_, value)
        self.__post_init__()

    def __post_init__(self):
        check_mesh(self.mesh)
        if not isinstance(self.loads, LoadCase):
            raise LoadError(f"loads must be a LoadCase, not {type(self.loads).__name__}: e.g. "
                            f"LoadCase(thickness=0.1, unit_weight=20)")
        n = self.mesh.n_vertices
        if isinstance(self.supports, str):            # a support rule such as "outer" or "corners+below:0.1"
            s = resolve_supports(self.mesh, self.supports, default=None)
        else:                                         # a mask or indices (an empty list fails in form_find)
            s = np.unique(vertex_selection(self.supports, n))
        bad = s[(s < 0) | (s >= n)]
        if bad.size:
            raise SupportError(f"support {int(bad[0])} is not a vertex of the mesh (valid 0..{n - 1}); "
                               f"fix the support list")
        s.setflags(write=False)
        object.__setattr__(self, "supports", s)

    def __repr__(self) -> str:
        """One line: name, the mesh's sizes, the supports and the loads (the dataclass default printed every
        coordinate and support index)."""
        return f"<ThrustNetwork {self.name!r}: {self.mesh._size_text()}; {len(self.supports)} supports; {self.loads!r}>"

    @property
    def support_mask(self) -> np.ndarray:
        m = np.zeros(self.mesh.n_vertices, dtype=bool)
        m[self.supports] = True
        return m

    def vertex_loads(self, vertices=None) -> np.ndarray:
        """(n,) downward loads (kN) at the given geometry (default: the input)."""
        return vertex_loads(self.mesh, self.loads, vertices)

    def given_loads_note(self, options) -> str | None:
        """Where the file this network was read from gives vertex loads (``.sss``, COMPAS ``pz``), they replace the
        self-weight and live load there: the note that says so for the load ``options`` given (their names, e.g.
        ``["--thickness"]``), or None where nothing is replaced or no option was given."""
        given = self.loads.given
        options = list(options)
        if given is None or not options:
            return None
        used = self.mesh.referenced
        n_given, n_used = int((np.isfinite(given) & used).sum()), int(used.sum())
        if not n_given:
            return None
        return (f"the file gives the loads of {n_given} of {n_used} vertices, which replace the self-weight and live "
                f"load there: {', '.join(options)} appl{'y' if len(options) > 1 else 'ies'} only to the "
                f"{n_used - n_given} others (write 0 as a vertex's load in the file to have it computed)")

    def checked_loads(self) -> np.ndarray:
        """:meth:`vertex_loads` at the input, or :class:`LoadError` where they sum to zero (CONTRACT.md: a zero
        total load is an error) or a load-case field is refused (negative or non-finite, naming it)."""
        loads = self.vertex_loads()
        if not float(loads.sum()) > 0:
            raise LoadError("the total load is zero: a thrust network needs a load (thickness and unit weight > 0, "
                            "or area / point loads)")
        free = self.mesh.referenced & ~self.support_mask
        if free.any() and not float(loads[free].sum()) > 0:
            # every load on a supported vertex goes straight into its support: no network carries anything (it
            # was refused as "the best thrust scale is not positive: ... free vertices hang below their supports")
            raise LoadError(f"every load is on a supported vertex ({float(loads.sum()):.6g} kN in all, carried "
                            f"straight into the supports): the free vertices carry none, so there is no network to "
                            f"find; load the free vertices (thickness and unit weight, live_load or point loads)")
        return loads

    @classmethod
    def from_structure(cls, structure) -> "ThrustNetwork":
        """From a catalogue :class:`formfind.structures.Structure` (its ``point_loads`` already hold line loads)."""
        pl = getattr(structure, "point_loads", None)
        case = LoadCase(thickness=structure.thickness, unit_weight=structure.unit_weight,
                        live_load=getattr(structure, "live_load", 0.0) or 0.0,
                        point_loads=None if pl is None or not np.any(pl) else pl)
        return cls(structure.mesh, structure.supports, case, name=structure.name)

    @classmethod
    def from_file(cls, path, supports=None, loads: LoadCase | None = None, units: str | None = None,
                  up: str | None = None) -> "ThrustNetwork":
        """From a mesh file in any format :mod:`formfind.formats` reads (its lengths in ``units``; None: the
        unit the file declares, else metres; ``up="y"`` for a y-up file, see
        :func:`formfind.formats.read_mesh_file`), ``.sss`` included.

        ``supports``: a rule, indices or a mask as for the constructor; default: the vertices the file marks as
        supported (``.sss`` pinned, COMPAS ``is_support``/``is_fixed``, a formfind ``.vtp``'s ``fixed``), else
        ``"outer"``. ``loads``: default ``LoadCase()`` (0.1 m x 20 kN/m³); vertex loads the file stores (``.sss``,
        COMPAS ``pz``, ``.vtp`` ``load``; kN) replace the computed ones where they are non-zero
        (``LoadCase.given``: a stored 0 is computed).
        """
        from pathlib import Path
        from .formats import read_mesh_file
        path = Path(path)
        loads = LoadCase() if loads is None else loads
        mf = read_mesh_file(path, units=units, up=up)
        if supports is None:
            supports = "outer" if mf.supports is None else mf.supports   # a .sss file without pins: none
        if mf.loads is not None:
            stored = np.asarray(mf.loads, dtype=np.float64)
            loads = replace(loads, given=np.where(stored == 0.0, np.nan, stored))
        return cls(mf.mesh, supports, loads, name=path.stem)

    def replaced(self, supports=None, **load_fields) -> "ThrustNetwork":
        """This network with other ``supports`` (a rule, indices or a mask, as for the constructor; None: the
        same) and other :class:`LoadCase` fields (``thickness=0.2``, ``live_load=2.0``, ...): one new network,
        or this one where nothing changes (``formfind solve --supports/--thickness``, a sweep's variants)."""
        if supports is None and not load_fields:
            return self
        return type(self)(self.mesh, self.supports if supports is None else supports,
                          self.loads.replaced(**load_fields), name=self.name)


def network_from_source(source, size: int | None = None, supports=None, units: str | None = None,
                        up: str | None = None, **load_fields):
    """``(ThrustNetwork, Structure or None)`` of a command's STRUCTURE argument, as ``solve`` and ``compare`` read
    it: a mesh file (:meth:`ThrustNetwork.from_file`, its lengths in ``units``; None: the unit it declares, else m;
    the default load case with the ``load_fields`` given; no Structure), or a catalogue name or spec ``.toml``
    generated at ``size`` (:func:`formfind.structures.load_structure`; ``units`` is refused there) with the
    ``load_fields`` (``thickness`` m, ``unit_weight`` kN/m³, ``live_load`` kN/m²) replacing its own. ``supports``
    (a rule, indices or a mask; None: the structure's own, a file's marked ones else outer) applies to both. A
    ``size`` with a mesh file raises :class:`OptionError` (:func:`formfind.structures.check_input_options`), and
    so do ``units`` and ``up`` (the file's up axis) with a catalogue name or spec."""
    from .structures import check_input_options, load_structure
    if check_input_options(source, size, units, up):
        net, st = ThrustNetwork.from_file(source, supports=supports, loads=LoadCase().replaced(**load_fields),
                                          units=units, up=up), None
    else:
        st = load_structure(source, size=size)
        net = ThrustNetwork.from_structure(st).replaced(supports=supports, **load_fields)
    weighing = [name for name in ("thickness", "unit_weight") if name in load_fields]
    if weighing and not net.mesh.n_faces:
        # `formfind solve arch --thickness 0.5` solved the arch's own line load, the option ignored without a word
        flags = " and ".join("--" + name.replace("_", "-") for name in weighing)
        raise OptionError(f"{flags} set{'' if len(weighing) > 1 else 's'} the self-weight of faces, and {source} has "
                          f"none (a line network: its loads are its line load and point loads); drop "
                          f"{'them' if len(weighing) > 1 else 'it'}")
    return net, st


STEADY_AFTER = 30      # "auto": iterations of the update without convergence before the steady-state jump,
STEADY_VANISHING_AFTER = 20   # ... or from this iteration on as soon as an edge is vanishing (accel.VANISHING_SHARE),
                       # in both cases up to 10 more while the run is about to converge on its own (accel.RESCUE_NEAR).
                       # 20 for all was tried (2026-12-19): dome-tri at 1e4 vertices 10 % faster, but the pavilion
                       # vault at 1e5 starts farther from its steady scale and needs two programs (35 s, not 26)
STEADY_SOLVES = 20      # scales tried at most in the search for the steady state's own thrust scale (the vault with
                        # openings at 1e4 vertices: 17, its t(c) - c kinks where links change sides)
STEADY_MAX_FAILURES = 3    # ... and gives up after this many scales whose program was not solved
STEADY_ACCEPT = 1e-6       # ... and the jump is made only if it came this close
STEADY_SCALE_TOL = 1e-9    # ... which ends when the thrust scale the fit asks for is this close (relative), or
STEADY_SCALE_SHARE = 0.3   # ... this share of the run's tolerance where that is larger: the update usually finishes
                           # the rest
                           # (dome-tri at 1e4 vertices: a scale 1.7e-7 off at tol 1e-6 ended 1.3e-8 of the diagonal
                           # from a run at tol 1e-11, in the same 34 iterations and one continuation (0.15-0.2 s) fewer
                           # than at 0.1; the other catalogue structures at 1e3 and 1e4 came out the same)
STEADY_SCALE_FLOOR = 1e-14  # ... but the scale is searched on, down to this, while its mismatch times the positions'
                           # sensitivity to the scale is over STEADY_SCALE_SHARE of tol: the update does not always
                           # finish the rest (a 4 x 6 grid vault: positions move 830 diagonals per unit of scale and
                           # the update contracts by 1 - 1e-5 along it; a claim at tol 1e-8 from a scale 2.3e-9 off
                           # was 1.6e-7 from the fixed point that a scale 1e-15 off gives by either acceleration)
STEADY_SCALE_ROUNDS = 3    # ... in at most this many more rounds of the search, each from the last two scales
FIRST_SCALE_STEP = 0.1     # ... whose first step is this fraction of the gap (slopes of t(c) - c: -2.3 on dome-tri,
                           # -20 on the vault with openings; 0.5 helped dome-tri at 1e4, 5.7 -> 4.2 s, and cost
                           # the cross vault, the fan vault and the perturbed cross vault 1.3-3.2 s more each)
TANGENT_STEP = 0.01         # ... or the tangent's prediction over this fraction of the gap, where it has one
STEADY_REFINE_NEAR = 1e-4  # ... refining a program's solution only where its gap is within this (relative)
LOAD_RESOLVES_MAX = 50     # update_loads: solves at most to balance the self-weight of the returned geometry
LOAD_DEFECT_TOL = 1e-11    # ... until its CONTRACT.md residual against those loads is this small (after the update,
                           # catalogue at 300 vertices: 1-4 solves, 4.4e-9, 7.6e-10, 8.4e-11, 7.3e-12 on the barrel
                           # vault; the fixed plan starts 4e-3 off and contracts 0.1-0.3 a solve: 9-16 solves)
LOAD_STALL = 0.9           # ... or gives up once a solve no longer cuts the residual by this factor (3 solves on)


@dataclass(frozen=True)
class ThrustOptions:
    """Options of :func:`form_find` (one default each; unknown names raise :class:`OptionError`).

    method : "update" (the multiplicative update) or "ipopt" (the CasADi/IPOPT baseline of
        :mod:`formfind.baseline`: all coordinates free, or heights only with ``fixed_plan``; ``tol``,
        ``max_iters`` (IPOPT's iteration cap) and ``time_limit`` apply, the update's own options are not used,
        and ``rise``, ``update_loads``, ``record_iterates`` or a flat input raise :class:`OptionError`: the
        baseline's program, the closest network under the input's loads, has no rise and no load update, and its
        iterates are not exact pairs).
    accel : "auto" (default: "newton" up to 5000 active edges, "anderson" above), "newton" (damped
        Newton-Krylov steps through the factor, Anderson steps where they fail), "anderson" (safeguarded
        Anderson acceleration on log-weights) or "none" (plain eq. 8); see :func:`formfind.accel.resolve_accel`.
    tol, max_iters, memory, weight_floor, time_limit, record_iterates : see :class:`IterationOptions`.
    update_loads : recompute the self-weight from the current geometry before every solve (a fixed point).
    rise : target rise (m) = max free z - min support z; replaces the height fit. Required for flat input.
    fixed_plan : keep the plan exactly (force densities from a convex QP, heights from the vertical solve). The
        update does not run, so ``accel``, ``steady``, ``record_iterates`` and ``w0`` are not used (the CLI refuses
        them with ``--fixed-plan``).
    backend : factorisation backend.
    ridge : relative weight of the ridge term of the fixed-plan QP.
    steady : "auto" (default): a run of the update that has not converged after ``STEADY_AFTER`` iterations
        jumps once to the steady state solved as a convex program (:mod:`formfind.steady`) and goes on
        from there; "start": jump before the first step; "off": never. Solved by formfind's own interior
        point (warm-started from the iterate); ignored with ``accel="none"`` (the plain update stays plain).
        A flat input's plan (its planar perfect Laplacian) tries linear-precision weights before the first
        step instead (:mod:`formfind.precision`; ``PerfectOptions.steady``), reported in
        ``extra["plan_steady_state"]``.
    """

    method: str = "update"
    accel: str = "auto"
    tol: float = 1e-6
    max_iters: int = 5000
    memory: int = 6
    weight_floor: float = 1e-15
    time_limit: float | None = None
    record_iterates: bool = False
    update_loads: bool = False
    rise: float | None = None
    fixed_plan: bool = False
    backend: str = "auto"
    ridge: float = 1e-8
    steady: str = "auto"

    def __post_init__(self):
        if self.method not in ("update", "ipopt"):
            raise OptionError(f"unknown method {self.method!r}{did_you_mean(self.method, ('update', 'ipopt'))}; "
                              f"choose update or ipopt")
        check_iteration_options(self)     # here too: the ipopt method never builds IterationOptions
        if self.steady not in STEADY_MODES:
            raise OptionError(f"unknown steady {self.steady!r}{did_you_mean(self.steady, STEADY_MODES)}; "
                              f"choose one of {', '.join(STEADY_MODES)}")
        positive_number("rise", self.rise, allow_none=True, unit="metres")
        positive_number("ridge", self.ridge)
        for name in ("record_iterates", "update_loads", "fixed_plan"):
            flag(name, getattr(self, name))

    def iteration(self) -> IterationOptions:
        rescue_after = early = None
        if self.accel != "none":
            rescue_after = {"auto": STEADY_AFTER, "start": 0, "off": None}[self.steady]
            early = STEADY_VANISHING_AFTER if self.steady == "auto" else None
        return IterationOptions(tol=self.tol, max_iters=self.max_iters, accel=self.accel, memory=self.memory,
                                weight_floor=self.weight_floor, time_limit=self.time_limit,
                                record_iterates=self.record_iterates, detect_divergence=True,
                                rescue_after=rescue_after, rescue_vanishing_after=early,
                                check_claims=self.accel != "none" and self.steady == "auto",
                                divergence_fix=_divergence_fix(self.rise))


def _divergence_fix(rise: float | None) -> str:
    """The advice of a diverged run. A rise given too low for the links' lengths diverges where the input's own
    heights converge (dome-tri at 1000 vertices: rise 1 and 2 m diverge, its own 3.5 m converges; the pavilion
    vault at 25 vertices: 0.5 m diverges, 1 m converges), so it names a larger one."""
    if rise is None:
        return "add supports, or give a rise"
    return f"add supports, a larger rise than {rise:g} m (--rise; rise= in Python), or no rise (the input's heights)"


def _as_thrust_network(network) -> ThrustNetwork:
    """``network`` itself, a catalogue Structure as its ThrustNetwork, or an OptionError naming what was given."""
    if isinstance(network, ThrustNetwork):
        return network
    from .structures import Structure
    if isinstance(network, Structure):
        return ThrustNetwork.from_structure(network)
    raise OptionError(f"form_find takes a ThrustNetwork (or a catalogue Structure), not {type(network).__name__}: "
                      f"build one with ThrustNetwork(mesh, supports, LoadCase(...)) or "
                      f"ThrustNetwork.from_structure(load_structure(name))")


def _is_flat(mesh: PolygonMesh) -> bool:
    """True for a form diagram in plan: the referenced vertices' heights span at most 1e-12 of the diagonal."""
    return float(np.ptp(mesh.vertices[mesh.referenced, 2])) <= 1e-12 * max(mesh.bbox_diagonal, 1e-300)


def _prepare(network: ThrustNetwork):
    mesh = network.mesh
    supp = network.support_mask
    ref = mesh.referenced
    if not (supp & ref).any():
        raise SupportError("the network has no supports: the system would be singular; give supports "
                           "(--supports RULE, e.g. outer)")
    if (supp | ~ref).all():
        raise SupportError(f"every vertex is supported: nothing to find; free some vertices{mesh.unwelded_note()}")
    bad = mesh.unheld_components(supp)
    if bad:
        c, v = bad[0]
        raise SupportError(f"connected component {c} (containing vertex {v}) has no support: the "
                           f"system would be singular; add a support there{mesh.unwelded_note()}")
    return supp


def _supports_in_a_line_warnings(mesh, supp: np.ndarray) -> list[str]:
    """A warning for each connected component whose supports stand on one straight line (or at one point) in plan
    while a free vertex of it lies off that line. With vertical loads (eq. 12) and force densities > 0, a free
    vertex's plan position is a strict mean of its neighbours' (the horizontal part of eq. 4), so every free
    vertex lies in the plan hull of its component's supports: no equilibrium with finite forces keeps one off
    their line, and the update folds the network into their vertical plane while its force densities grow
    without bound. ``supp`` (n,) bool. Vectorised over the vertices (per-component sums by ``np.bincount``)."""
    diag = mesh.bbox_diagonal
    ref = mesh.referenced
    if not diag > 0:
        return []
    n_comp, labels = mesh.component_labels
    p = mesh.vertices[:, :2]
    s = supp & ref
    count = np.bincount(labels[s], minlength=n_comp).astype(np.float64)
    has = count > 0
    mean = np.zeros((n_comp, 2))
    mean[has] = np.column_stack([np.bincount(labels[s], weights=p[s, k], minlength=n_comp)[has] for k in (0, 1)]) \
        / count[has, None]
    d = p - mean[labels]                                        # (n, 2) from its component's support centroid
    cov = np.zeros((n_comp, 3))                                 # xx, xy, yy of the supports per component
    for k, (a, b) in enumerate(((0, 0), (0, 1), (1, 1))):
        cov[:, k] = np.bincount(labels[s], weights=d[s, a] * d[s, b], minlength=n_comp)
    # principal direction of each component's supports (any unit vector where they stand at one point)
    angle = 0.5 * np.arctan2(2 * cov[:, 1], cov[:, 0] - cov[:, 2])
    direction = np.column_stack([np.cos(angle), np.sin(angle)])
    spread = np.hypot(cov[:, 0] - cov[:, 2], 2 * cov[:, 1])
    point = (cov[:, 0] + cov[:, 2] + spread) <= (1e-9 * diag) ** 2 * np.maximum(count, 1)   # one point in plan
    off = np.abs(d[:, 0] * direction[labels, 1] - d[:, 1] * direction[labels, 0])         # distance to the line
    off = np.where(point[labels], np.hypot(d[:, 0], d[:, 1]), off)
    support_off = np.zeros(n_comp)
    np.maximum.at(support_off, labels[s], off[s])
    in_line = has & (support_off <= 1e-9 * diag)
    free = ref & ~supp & in_line[labels] & (off > 1e-6 * diag)
    if not free.any():
        return []
    out = []
    worst = np.zeros(n_comp)
    np.maximum.at(worst, labels[free], off[free])
    for c in np.flatnonzero(worst > 0)[:3]:        # at most three components named: the fix is the same
        members = np.flatnonzero(s & (labels == c))
        far = np.flatnonzero(free & (labels == c))
        k = int(far[np.argmax(off[far])])
        where = (f"at one point in plan (vertex {int(members[0])})" if point[c] else
                 f"on one straight line in plan (through vertices {int(members[0])} and {int(members[-1])})")
        what = "support" if len(members) == 1 else f"{len(members)} supports"
        stand = "stands" if len(members) == 1 else "stand"
        shape = "hangs as a vertical chain" if point[c] else "folds into their vertical plane"
        out.append(f"the {what} of {'the network' if n_comp == 1 else f'component {int(c)}'} {stand} {where} and "
                   f"free vertex {k} is {float(off[k]):.3g} m off it: with vertical loads every free vertex ends in "
                   f"the plan hull of its supports, so the network {shape} and its force densities grow without "
                   f"bound; add supports off that line (--supports)")
    return out


def _solve_scale(z_h, z_p, z_hat_free, supp_z_min, rise):
    """Thrust parameter t (heights z = z_h + t z_p, (n_free,) each) from the height fit to ``z_hat_free``
    (input heights of the free vertices) or the rise."""
    if rise is None:
        den = float(z_p @ z_p)
        t = float(z_p @ (z_hat_free - z_h)) / den if den > 0 else 0.0
        return t
    # max_i (z_h + t z_p) - supp_z_min = rise: convex piecewise-linear increasing in t (z_p >= 0)
    target = rise + supp_z_min
    t = max((target - z_h.max()) / max(z_p.max(), 1e-300), 0.0)
    for _ in range(100):
        val = z_h + t * z_p
        k = int(np.argmax(val))
        gap = val[k] - target
        if abs(gap) <= 1e-15 * max(1.0, abs(target)) or z_p[k] <= 0:
            break
        t -= gap / z_p[k]
    return t


class _ThrustJacobian:
    """Directional derivative of the fixed-point residual ``R(u) = G(u) - u = f(x(u)) - log t(u)`` of one
    evaluation (eq. 8 on log-weights ``u``, eq. 12 solved with the thrust scale ``t``), for Newton-Krylov steps.

    With ``dw = w * v``: ``K dX = -B_f^T (dw * (X_j - X_i))`` for the four solved columns ``X = (x, y, z_h,
    z_p)`` (one triangular solve with the factor of this evaluation, no factorisation), then ``dt`` from the
    height fit or the rise, ``dz = dz_h + dt z_p + t dz_p``, ``df_e = e . de / |e|^2`` and
    ``dR = df - dt / t``. Valid only while the system still holds this evaluation's factor.
    """

    def __init__(self, system, incidence, incidence_t_free, free_idx, x_hat, w, sol, t, z_hat_free, rise, d,
                 length):
        self.system, self.incidence, self.bt_free = system, incidence, incidence_t_free
        self.free_idx, self.w, self.sol, self.t = free_idx, w, sol, t
        self.z_hat_free, self.rise, self.d, self.len2 = z_hat_free, rise, d, length * length
        self.generation = system.n_factorisations
        self.x_hat = x_hat
        self.edge_diff = None                    # built on the first product (Anderson runs never ask)

    def _prepare(self):
        sol, t = self.sol, self.t
        xt = np.zeros((len(self.x_hat), 4))
        xt[:, :3] = self.x_hat
        xt[self.free_idx] = sol
        self.edge_diff = self.incidence @ xt     # (m_active, 4): X_j - X_i of the four columns
        z_h, z_p = sol[:, 2], sol[:, 3]
        if self.rise is None:
            self.k = None
            self.den = float(z_p @ z_p)
            self.num_base = self.z_hat_free - z_h
        else:
            self.k = int(np.argmax(z_h + t * z_p))

    def __call__(self, v: np.ndarray) -> np.ndarray:
        """``dR = J v`` for a direction ``v`` (m_active,) in log-weights."""
        if self.system.n_factorisations != self.generation:
            raise RuntimeError("stale Jacobian: the Laplacian was refactorised since this evaluation")
        if self.edge_diff is None:
            self._prepare()
        dw = self.w * v
        b = -(self.bt_free @ (dw[:, None] * self.edge_diff))
        dX = self.system.solve_free(b, refine=False)
        z_p = self.sol[:, 3]
        dz_h, dz_p = dX[:, 2], dX[:, 3]
        t = self.t
        if self.k is None:
            dnum = float(dz_p @ self.num_base) - float(z_p @ dz_h)
            dt = (dnum - t * 2.0 * float(z_p @ dz_p)) / self.den
        else:
            dt = -(dz_h[self.k] + t * dz_p[self.k]) / z_p[self.k]
        dx = np.zeros((self.incidence.shape[1], 3))
        dx[self.free_idx, 0] = dX[:, 0]
        dx[self.free_idx, 1] = dX[:, 1]
        dx[self.free_idx, 2] = dz_h + dt * z_p + t * dz_p
        de = self.incidence @ dx
        return np.einsum("ij,ij->i", self.d, de) / self.len2 - dt / t


def form_find(network: ThrustNetwork, options: ThrustOptions | None = None, callback=None, w0=None,
              **kwargs) -> ThrustResult:
    """Find the compression-only thrust network nearest the input under its loads (eq. 12).

    Parameters
    ----------
    network : ThrustNetwork (mesh, supports, loads), or a catalogue :class:`~formfind.structures.Structure`
        (taken as ``ThrustNetwork.from_structure(network)``).
    options : ThrustOptions; keyword arguments override its fields.
    callback : ``callback(info) -> bool`` after each iteration (True stops; the last exact state is returned);
        not called by ``method="ipopt"`` (IPOPT's iterates are not exact pairs). Not callable: OptionError.
    w0 : (m,) initial force densities (a resumed run starts from saved weights); default 1.

    Returns
    -------
    ThrustResult
        ``vertices`` (n, 3) m, ``weights`` (m,) force densities kN/m (0 on inactive edges) that solve eq. 12
        together with ``vertices``, ``loads`` (n,) kN, ``reactions`` (s, 3) kN, history, status.
        A mesh far from the origin (site coordinates) is solved in a frame at its centre and returned in the
        input's (:func:`formfind.mesh.local_frame_origin`; ``extra["local_frame_origin"]``).

    Examples
    --------
    >>> from formfind.structures import load_structure            # doctest: +SKIP
    >>> net = ThrustNetwork.from_structure(load_structure("pavilion-vault", size=400))  # doctest: +SKIP
    >>> form_find(net).converged                                   # doctest: +SKIP
    True
    """
    network = _as_thrust_network(network)
    _refuse_network_fields(kwargs)
    opts = make_options(ThrustOptions, options, **kwargs)
    callable_or_none("callback", callback)
    origin = local_frame_origin(network.mesh)
    if origin is not None:   # site coordinates: solved in a frame at the mesh's centre, returned in the input's
        local = replace(network, mesh=network.mesh.with_vertices(network.mesh.vertices - origin))
        return in_input_frame(_form_find(local, opts, moved_callback(callback, origin), w0), network.mesh, origin)
    return _form_find(network, opts, callback, w0)


def _refuse_network_fields(kwargs: dict) -> None:
    """OptionError for a keyword of :func:`form_find` that belongs to the network (its supports, a LoadCase
    field): ``form_find(net, supports="corners")`` was "unknown option(s) supports for ThrustOptions", which
    did not say where supports go."""
    from dataclasses import fields
    network_fields = ["supports"] + [f.name for f in fields(LoadCase)]
    given = [k for k in kwargs if k in network_fields]
    if given:
        example = ", ".join(f"{k}=..." for k in given)
        raise OptionError(f"{', '.join(given)}: {'a field' if len(given) == 1 else 'fields'} of the network, not "
                          f"an option of form_find: form_find(network.replaced({example})) (a ThrustNetwork; "
                          f"ThrustNetwork.from_structure(structure) for a catalogue structure)")


def _form_find(network: ThrustNetwork, opts: ThrustOptions, callback, w0) -> ThrustResult:
    """:func:`form_find` of a checked network and options, in the frame the network's coordinates are in."""
    if opts.method == "ipopt":
        return _form_find_ipopt(network, opts, w0)
    t0 = time.perf_counter()
    mesh = network.mesh
    n = mesh.n_vertices
    supp = _prepare(network)
    held = supp | ~mesh.referenced
    free = ~held
    free_idx = np.flatnonzero(free)
    x_hat = mesh.vertices
    diag = mesh.bbox_diagonal
    loads0 = network.checked_loads()
    z_hat = x_hat[:, 2]
    flat = _is_flat(mesh)
    if flat and opts.rise is None:
        raise OptionError("the input is flat (a form diagram in plan): give the target rise with --rise H (m; "
                          "rise=H in Python, rise = H under [method] in a sweep spec)")
    if opts.fixed_plan:      # its QP reports a plan without a compression-only equilibrium itself
        return _fixed_plan(network, opts, t0, loads0, flat)
    if flat:                 # warns of supports on one line in plan itself
        return _flat_moving_plan(network, opts, t0, loads0, callback, w0)
    warnings_ = (unlikely_load_notes(mesh, network.loads) + list(mesh.validation_warnings)
                 + _supports_in_a_line_warnings(mesh, supp))

    system = LaplacianSystem(n, mesh.edges, supp, inert=~mesh.referenced, backend=opts.backend)
    active = system.active
    edges_act = mesh.edges[active]
    len_hat = mesh.edge_lengths()[active]
    supp_z_min = float(z_hat[supp & mesh.referenced].min())
    state = {"loads": loads0, "t": None, "steps": 0}

    def full_w(wa):
        w = np.zeros(mesh.n_edges)
        w[active] = wa
        return w

    residual = metrics.ResidualEvaluator(edges_act, n, free)   # inactive edges carry no force
    incidence = metrics.edge_incidence(edges_act, n)           # (m_active, n): e = incidence @ x
    incidence_t_free = incidence.T.tocsr()[free_idx]           # (n_free, m_active)
    m_all = mesh.n_edges
    rhs = np.empty((len(free_idx), 4), order="F")
    z_hat_free = np.ascontiguousarray(z_hat[free_idx])

    def evaluate(u):
        w = np.exp(u)
        w_full = np.zeros(m_all)
        w_full[active] = w
        system.factor(w_full)
        F = state["loads"]
        rhs[:, :3] = system.rhs(x_hat)  # W_fs x_s, 3 columns
        rhs[:, 3] = F[free_idx]
        sol, lin_res = system.solve_free(rhs, return_residual=True)
        z_h, z_p = np.ascontiguousarray(sol[:, 2]), np.ascontiguousarray(sol[:, 3])
        t = _solve_scale(z_h, z_p, z_hat_free, supp_z_min, opts.rise)
        if not (t > 0 and np.isfinite(t)):
            msg = ("the best thrust scale is not positive: the input's free vertices do not rise above the surface "
                   "the supports define (free vertices hang below their supports); lower the supports or give "
                   "--rise H")
            if state["t"] is None:  # the input itself: bad input, not a numerical fault
                raise SupportError(msg)
            raise NumericalBreakdown(msg)
        x = x_hat.copy()
        x[free_idx, 0] = sol[:, 0]
        x[free_idx, 1] = sol[:, 1]
        x[free_idx, 2] = z_h + t * z_p
        w_used = w / t
        d = incidence @ x
        length = np.sqrt(np.einsum("ij,ij->i", d, d))
        if np.any(length <= 0):
            raise NumericalBreakdown("an edge collapsed to zero length")
        # equilibrium defect of eq. 12 with w_used = w / t from the linear residual R = b - K X of the four
        # columns (x, y, z_h, z_p): sum_j w_used (x_j - x_i) - g_i = (R_x, R_y, R_zh + t R_zp) / t
        defect = lin_res[:, :3] / t
        defect[:, 2] += lin_res[:, 3]
        res = residual.from_defect(defect, w_used, length, F[free_idx])
        state["t"] = t
        jvp = _ThrustJacobian(system, incidence, incidence_t_free, free_idx, x_hat, w, sol, t, z_hat_free,
                              opts.rise, d, length)
        return Evaluation(x=x, w=w_used, f=np.log(length / len_hat), residual=res,
                          extra={"loads": F, "jvp": None if opts.update_loads else jvp, "scale_invariant": True})

    steady_info: dict = {}

    def steady_jump(ev, from_claim=False):
        """Log-weights (m_active,) of the steady state, or None where the program cannot give it.

        The program of :mod:`formfind.steady` is solved at thrust scale ``c`` (at the fixed point every edge
        that carries force has ``|e| = c |ê|``); its force densities, evaluated like any iterate, ask for the
        thrust scale ``t`` of the height fit (or the rise), and a root search on ``t(c) = c``
        (:func:`_find_scale`) finds the steady state's own scale. Near that root (or where the interior point
        stopped short) a solution is made exact by Newton's method on its active set
        (:meth:`SteadyStateProgram.refine`), and the next scale starts from the last exact state by the same
        Newton iteration, so a jump typically costs one to three programs and 1-2 continuations. Slack links go
        to the weight floor (they are the vanishing edges). Gives up (None) after ``STEADY_MAX_FAILURES``
        scales whose program was not solved, at the time limit, or when no scale within ``STEADY_ACCEPT`` of its
        fit was found; ``steady_info["status"]`` says which.

        ``from_claim``: ``ev`` met the stopping rule (the check of :class:`formfind.accel.IterationOptions`
        ``check_claims``). Its links that carry force (above ``VANISHING_SHARE`` of the largest) are then first
        the active set of a refinement from ``ev`` itself, at the scale of its lengths (a few Newton solves, no
        interior point); where that does not converge (the force densities far from the steady state's while
        the positions are near, a near-mechanism) the search starts from the program as for any jump.
        """
        t_begin = time.perf_counter()
        program = SteadyStateProgram(x_hat, edges_act, free_idx, len_hat)
        loads_free = state["loads"][free_idx]
        log_floor = np.log(opts.weight_floor)
        found = {}                    # c -> (u, gap, slack edges, positions) of every program solved
        refined_at = {}               # c -> whether that state was made exact by Newton's method
        # the iterate jumped from: an exact equilibrium near the steady state, the interior point's warm start
        last = SteadyState(x=ev.x, w=ev.w, slack=np.zeros(len(ev.w), dtype=bool), status="iterate",
                           iterations=0, time_s=0.0)
        exact = None                  # the last steady state made exact by Newton's method
        failed = 0                    # scales whose program was not (fully) solved
        unsettled = False             # a solved program's refinement did not settle
        steady_info.update(programs=0, interior_point_iterations=0, refined=0, continued=0)

        def time_left():
            if opts.time_limit is None:
                return None
            limit = opts.time_limit - (time.perf_counter() - t0)
            if limit <= 0:
                raise TimeoutError
            return limit

        def count_failure():
            nonlocal failed
            failed += 1
            if failed >= STEADY_MAX_FAILURES:
                raise _SearchAbandoned

        def gap_of(sol, c, w=None):
            """(log-weights, t(c) - c, floored edges) of a steady state (with force densities ``w`` instead of
            its own where given), or None where it breaks down."""
            w = c * (sol.w if w is None else w)
            w_max = float(w.max())
            keep = ~sol.slack & (w > opts.weight_floor * w_max)
            u = np.full(len(w), np.log(w_max) + log_floor)
            u[keep] = np.log(w[keep])
            try:
                ev_c = evaluate(u)
            except NumericalBreakdown:
                return None
            return u, float(state["t"]) - c, int((~keep).sum()), ev_c.x

        def scale_gap(c):
            """t(c) - c: the thrust scale the height fit (or the rise) asks of the steady state at scale c."""
            nonlocal last, exact, unsettled
            time_left()
            if not c > 0:
                return None          # links of no length cannot span the supports: the root lies above
            # continuation: Newton on the last exact steady state's active set, at the new scale; the program
            # only where that fails (the active set moved too far)
            sol = program.refine(exact, c, loads_free, max_solves=CONTINUE_MAX_SOLVES) if exact else None
            if sol is not None:
                steady_info["continued"] += 1
                result = gap_of(sol, c)
            else:
                # warm-started from the nearest equilibrium at hand, and cold (from the input) where that fails
                for start in (last, None):
                    sol = program.solve(c, loads_free, time_limit=time_left(), backend=opts.backend, start=start)
                    steady_info["programs"] += 1
                    if sol is not None:
                        break
                if sol is None:
                    count_failure()
                    return None
                steady_info["interior_point_iterations"] += sol.iterations
                result = gap_of(sol, c)
                if result is not None:
                    slopes[c] = tangent_slope(sol, c, result[1], result[3])
                # far from the steady scale the interior point's gap steers the search as well as an exact one
                # would (its state is 1e-9 from the optimum, 1e-6 where it stopped short, "AlmostSolved"): refine
                # only near the root (dome-tri at 1e4 vertices spent 1.7 s refining an AlmostSolved program whose
                # gap was 2.5e-3); and once a refinement of a solved program has not settled, the next scales'
                # will not either (dome-tri at 1e5 vertices spent 22 s on each; the jump then uses the interior
                # point's state)
                near = result is not None and abs(result[1]) <= STEADY_REFINE_NEAR * c
                if near and (sol.status != "Solved" or not unsettled):
                    refined = program.refine(sol, c, loads_free)
                    if refined is not None:
                        steady_info["refined"] += 1
                        sol = refined
                        result = gap_of(sol, c)
                    elif sol.status != "Solved":
                        count_failure()
                    else:
                        unsettled = True
            last = sol
            if sol.status.endswith("refined"):
                exact = sol
            if result is None:
                return None
            found[c] = result
            refined_at[c] = sol.status.endswith("refined")
            return result[1]

        slopes = {}                   # c -> d(t - c)/dc predicted by that scale's program's tangent
        tangents = {}                 # c -> (that slope, the positions' change per unit of scale)

        def tangent_slope(sol, c, gap, x):
            """``d(t(c) - c)/dc`` at a program's scale, from its force densities' sensitivity to ``c``
            (:meth:`SteadyStateProgram.scale_tangent`: one factorisation) and one evaluation of the weights it
            predicts a small step on, or None: the search then takes Newton steps (dome-tri at 1e4 vertices: one
            program fewer, its first step lands 1.5e-5 from the root instead of 1.1e-3). The same evaluation
            gives the positions' sensitivity to the scale (``x``: the positions at ``c``), kept in ``tangents``."""
            dw = program.scale_tangent(c, loads_free)
            if dw is None or gap == 0:
                return None
            step = TANGENT_STEP * abs(gap) * np.sign(gap)
            predicted = gap_of(sol, c + step, np.maximum(sol.w + step * dw, 0.0))
            if predicted is None:
                return None
            slope = (predicted[1] - gap) / step
            tangents[c] = (slope, float(np.abs(predicted[3] - x).max()) / (diag if diag > 0 else 1.0) / abs(step))
            return slope

        # start from the current iterate's scale; before the first step that is the arbitrary scale of w = 1,
        # and the input's own lengths (c = 1, always feasible: the input spans its supports) are nearer
        c0 = float(state["t"]) if state["steps"] > 0 else 1.0
        if from_claim:
            carrying = ev.w > VANISHING_SHARE * float(ev.w.max())
            c0 = float(np.median(np.exp(ev.f[carrying])))
            claim = SteadyState(x=ev.x, w=ev.w, slack=~carrying, status="claim", iterations=0, time_s=0.0)
            exact = program.refine(claim, c0, loads_free)
            steady_info["claim_refined"] = exact is not None
            if exact is not None:
                steady_info["refined"] += 1
        try:
            # the update verifies the jump and finishes it: a scale STEADY_SCALE_SHARE of its tolerance off needs
            # no more continuations (the pavilion vault at 1e4 vertices: one fewer at a tenth, 0.2 s)
            scale_tol = min(max(STEADY_SCALE_TOL, STEADY_SCALE_SHARE * opts.tol), STEADY_ACCEPT)
            _find_scale(scale_gap, c0, STEADY_SOLVES, scale_tol, slope_at=slopes.get)
            for _ in range(STEADY_SCALE_ROUNDS):
                # on from exact states only (continuations are Newton steps; a program each is not worth it)
                if exact is None or not found or len(found) >= STEADY_SOLVES:
                    break
                c_best, c_near = _best_two_scales(found)
                if abs(found[c_best][1]) > STEADY_ACCEPT * c_best:
                    # the bracket closed on a steep t(c) before the gap did (a 16-vertex network: slope ~10,
                    # the bracket 3e-7 wide at tol 1e-6 with the gap still 2.9e-6, so no jump; at a hundredth
                    # of that one more continuation found the root, 2.3e-10 off): narrow it further
                    asked = max(STEADY_SCALE_FLOOR, 0.01 * scale_tol)
                else:
                    asked = _scale_tolerance_for_positions(found, diag, STEADY_SCALE_SHARE * opts.tol, scale_tol,
                                                           tangents)
                if asked is None or asked >= scale_tol:
                    break
                scale_tol = asked
                _find_scale(scale_gap, c_best, STEADY_SOLVES - len(found), scale_tol, slope_at=slopes.get,
                            previous=None if c_near is None else (c_near, found[c_near][1]))
        except TimeoutError:
            steady_info["status"] = "not used: the time limit was reached during the search"
        except _SearchAbandoned:
            # near the smallest scale at which the links span the supports the program is nearly infeasible and
            # the interior point does not finish
            steady_info["status"] = (f"not used: the programs of {failed} scales were not solved (nearly infeasible "
                                     f"near the scale searched)")
        steady_info["time_s"] = time.perf_counter() - t_begin
        if not found:
            steady_info.setdefault("status", f"not used: the programs of {failed} scales were not solved" if failed
                                   else "failed: the program was not solved")
            return None
        c = _best_scale(found)
        u, gap, n_slack, _ = found[c]
        if from_claim and not refined_at.get(c, False):
            # an interior point's state is accurate to ~1e-6 in the force densities, which a near-mechanism
            # amplifies in the positions (a 12-vertex network: 4.5e-6 from a claim that was within tol of
            # the fixed point): it cannot refute a claim
            steady_info.update(status="not used: the steady state found was not made exact, so the claim stands",
                               time_s=time.perf_counter() - t_begin)
            return None
        steady_info.update(thrust_scale=c, scale_mismatch=abs(gap) / c, slack_edges=n_slack,
                           scale_position_error=_scale_position_error(found, diag, tangents))
        if abs(gap) > STEADY_ACCEPT * c:
            # no program at the steady state's own scale: its force densities are not the fixed point's
            steady_info.setdefault("status", "not used: the thrust scale was not found")
            return None
        steady_info["status"] = "solved"
        return u

    def coupled_jump(ev, from_claim=False):
        """``steady_jump``, and with ``update_loads`` again under the loads of each jump's geometry until they
        settle: the steady state is the fixed point of the update for fixed loads, so the loads' fixed point is
        reached by jumps (contracting like :func:`_settle_loads`) instead of by the update's linear tail (the
        quad dome at 300 vertices: 4740 iterations, 7.3 s)."""
        u = steady_jump(ev, from_claim)
        if u is None or not opts.update_loads:
            return u
        totals = {k: steady_info.get(k, 0) for k in ("programs", "interior_point_iterations", "refined", "continued")}
        jumps, total_time, previous = 1, steady_info.get("time_s", 0.0), np.inf
        for _ in range(LOAD_RESOLVES_MAX):
            ev_u = evaluate(u)
            loads_new = network.vertex_loads(ev_u.x)
            change = float(np.abs(loads_new - state["loads"]).max()) / max(float(loads_new.max()), 1e-300)
            if change <= LOAD_DEFECT_TOL or change > LOAD_STALL * previous:
                break
            previous = change
            state["loads"] = loads_new
            u_next = steady_jump(ev_u)
            jumps += 1
            total_time += steady_info.get("time_s", 0.0)
            for k in totals:
                totals[k] += steady_info.get(k, 0)
            if u_next is None:       # keep the last jump; the update finishes from there
                steady_info["status"] = "solved"
                break
            u = u_next
        steady_info.update(totals, time_s=total_time, load_jumps=jumps)
        return u

    def on_iteration(info):
        state["steps"] = info["iteration"]
        if opts.update_loads:
            state["loads"] = network.vertex_loads(info["x"])
        return callback(info) if callback is not None else False

    if w0 is None:
        u0 = np.zeros(int(active.sum()))
    else:
        u0 = start_log_weights(w0, mesh.edges, active)

    def deviation(x):
        dx = x - x_hat
        return float(np.sqrt(np.einsum("ij,ij->i", dx, dx).max()) / (diag if diag > 0 else 1.0))

    def solved_under(loads, u):
        """update_loads: the state of log-weights ``u`` (m_active,) under ``loads`` (n,) kN, as
        :func:`_settle_loads` takes it: (x (n, 3), w (m,), evaluation)."""
        state["loads"] = loads
        ev_new = evaluate(u)
        return ev_new.x, full_w(ev_new.w), ev_new

    start_load_info = {}
    if w0 is not None and opts.update_loads:
        # a resumed run starts under the loads of its own starting geometry: under the input's loads a converged
        # state it resumes from is pulled away, and the update crawls back (pavilion vault at 300 vertices: 41
        # iterations, as many as from w = 1)
        _, _, start_load_info = _settle_loads(network, held, solved_under(state["loads"], u0),
                                              lambda loads, _previous: solved_under(loads, u0))
    outcome = iterate_weights(evaluate, u0, diag, opts.iteration(), callback=on_iteration, deviation=deviation,
                              rescue=coupled_jump)
    ev = outcome.evaluation
    load_info = {}
    status, converged = outcome.status, outcome.converged
    message = outcome.message
    if opts.update_loads:
        # the last solve used the loads of the iterate before it (one step behind its geometry): settle them
        (_, _, ev), _, load_info = _settle_loads(network, held, (ev.x, full_w(ev.w), ev),
                                                 lambda loads, previous: solved_under(loads, np.log(previous[2].w)))
        status, message = _unless_settled(status, message, load_info)
        converged = converged and status == "converged"
    w = full_w(ev.w)
    F = ev.extra["loads"]
    target = np.zeros((n, 3))
    target[free_idx, 2] = -F[free_idx]
    if outcome.status == "stalled":
        message += _edge_list_note(mesh.edges, metrics.vanishing_edge_mask(w, system.active))
    if outcome.rescued_at is not None:
        message += (f" (jumped to the steady state of the convex program at iteration {outcome.rescued_at}:"
                    f" {steady_info['programs']} programs, {steady_info['time_s']:.3g} s)")
    if steady_info:
        steady_info["jumped_at"] = outcome.rescued_at
    flips = flipped_faces(mesh, ev.x) if mesh.n_faces else {"flipped": [], "degenerate": []}
    warnings_ += _force_spread_warnings(w, active, ev.x, mesh.edges, float(F[free].sum()))
    if flips["flipped"]:
        warnings_.append(f"{len(flips['flipped'])} faces flipped in plan (first: face {flips['flipped'][0]})")
    extra = {"backend": system.backend_name, "rejected_steps": outcome.rejected_steps, **outcome.stats,
             "thrust_scale": float(1.0 / state["t"]), "flipped_faces": flips["flipped"],
             "timings": {k: float(v) for k, v in system.timings.items()}, "update_loads": bool(opts.update_loads),
             **load_info, "steady_state": dict(steady_info)}
    if start_load_info:
        extra["start_load_resolves"] = start_load_info["load_resolves"]
    return ThrustResult(
        kind="thrust", method="update" if opts.accel == "none" else
        f"update+{resolve_accel(opts.accel, int(active.sum()))}"
        + ("+steady" if outcome.rescued_at is not None else ""), mesh=mesh,
        vertices=ev.x, weights=w, fixed=held, target=target, converged=converged,
        status=status, message=message, iterations=outcome.iterations,
        time_s=time.perf_counter() - t0, history=outcome.history, evaluations=outcome.evaluations,
        iterates=outcome.iterates, options=_options_dict(opts), warnings=warnings_, extra=extra,
        loads=F, supports=network.supports)


class _SearchAbandoned(Exception):
    """The steady state's scale search gave up (too many programs not solved)."""


def _usable_slope(slope_at, c) -> bool:
    """Whether ``slope_at(c)`` gives a slope Newton's method can use (finite, negative: ``t(c) - c`` falls)."""
    slope = slope_at(c) if slope_at is not None else None
    return slope is not None and bool(np.isfinite(slope)) and slope < 0


def _best_scale(found: dict) -> float:
    """The scale of ``found`` (c -> (u, gap, n_slack, x)) with the smallest gap."""
    return min(found, key=lambda c: abs(found[c][1]))


def _best_two_scales(found: dict):
    """:func:`_best_scale` of ``found``, and the other scale nearest to it (None with one scale)."""
    c_best = _best_scale(found)
    others = [c for c in found if c != c_best]
    return c_best, (min(others, key=lambda c: abs(c - c_best)) if others else None)


def _scale_position_error(found: dict, diag: float, tangents: dict | None = None) -> float | None:
    """How far (share of the diagonal ``diag``) the best scale's steady state is estimated to lie from the one at
    the root of ``t(c) - c``: its gap over the slope of the gap, times the positions' sensitivity to the scale,
    both by finite differences with the nearest other scale searched, or with a single scale from its
    program's tangent (``tangents``: c -> (slope, sensitivity)). None where neither is at hand."""
    c, c_near = _best_two_scales(found)
    gap = found[c][1]
    if c_near is not None:
        (_, _, _, x), (_, gap_near, _, x_near) = found[c], found[c_near]
        slope = (gap - gap_near) / (c - c_near)
        sensitivity = float(np.abs(x - x_near).max()) / (diag if diag > 0 else 1.0) / abs(c - c_near)
    elif tangents and c in tangents:
        slope, sensitivity = tangents[c]
    else:
        return None
    if slope == 0 or not np.isfinite(slope):
        return None
    return float(sensitivity * abs(gap / slope))


def _scale_tolerance_for_positions(found: dict, diag: float, share_of_tol: float, rtol: float,
                                   tangents: dict | None = None) -> float | None:
    """A tighter relative tolerance for the scale search where the best scale's estimated position error
    (:func:`_scale_position_error`) is over ``share_of_tol``, or None where ``rtol`` is enough (or the floor is
    reached)."""
    error = _scale_position_error(found, diag, tangents)
    if error is None or error <= share_of_tol:
        return None
    c = _best_scale(found)
    mismatch = abs(found[c][1]) / c
    asked = max(STEADY_SCALE_FLOOR, 0.5 * mismatch * share_of_tol / error)
    return asked if asked < rtol and asked < mismatch else None


def _into_feasible(low: tuple, high: tuple, slope_at=None) -> float:
    """The next scale between an infeasible ``low`` (c, inf) and a feasible ``high`` (c, gap < 0): Newton's step
    from ``high`` on its program's tangent (``slope_at``) where that lands inside the bracket, else halfway."""
    if _usable_slope(slope_at, high[0]):
        newton = high[0] - high[1] / slope_at(high[0])
        if low[0] < newton < high[0]:
            return newton
    return 0.5 * (low[0] + high[0])


def _find_scale(gap_at, c0: float, max_evaluations: int, rtol: float, slope_at=None,
                previous: tuple | None = None) -> float | None:
    """Root of ``gap_at(c) = t(c) - c`` near ``c0``: the steady state's own thrust scale.

    ``t(c) - c`` decreases in ``c`` (longer links stand higher, so the height fit asks for a smaller scale) and
    can be steep (a slope of -130 near the root on a vault with openings), so the search brackets the root and
    steps by regula falsi with the Illinois modification inside the bracket (by the secant of the last two scales
    while that stays inside and the gap at least halves); before the root is bracketed, by Newton's method on the
    slope ``slope_at(c)`` where that gives one (negative: the program's tangent,
    :meth:`formfind.steady.SteadyStateProgram.scale_tangent`; the first step kept between a hundredth and twice
    the gap), else by the secant (extrapolation, at most 4x the last step) and, for the first step, by a tenth of
    the gap. ``gap_at`` returns None where the links are too short to span the supports (the root lies above).
    Stops when ``|gap| <= rtol c`` or after ``max_evaluations``; returns the last ``c`` tried that met the
    tolerance, or None. ``previous``: a ``(c, gap)`` evaluated before, for the secant from the first step (a
    search continued at a tighter tolerance).
    """
    low = high = None            # (c, gap): gap > 0 below the root, gap < 0 above it
    kept = None                  # which end the last regula falsi step kept ("low"/"high"), for Illinois
    if previous is not None and np.isfinite(previous[1]):
        low, high = ((previous[0], previous[1]), None) if previous[1] > 0 else (None, (previous[0], previous[1]))
    else:
        previous = None
    c = c0
    for _ in range(max_evaluations):
        gap = gap_at(c)
        if gap is None:
            low = (c, np.inf)
            # the input's own lengths (c = 1) span the supports: go there at once rather than by halving towards
            # it (each halving a program that does not finish: the vault with openings at 200 vertices under
            # updated loads started at 0.950 with its root at 0.996 and gave up after three)
            nxt = _into_feasible(low, high, slope_at) if high is not None else (1.0 if c < 1.0 else None)
            if nxt is None:
                return None
            c = nxt
            continue
        if abs(gap) <= rtol * c:
            return c
        if gap > 0:
            side, low = "low", (c, gap)
        else:
            side, high = "high", (c, gap)
        if low is not None and high is not None and abs(high[0] - low[0]) <= rtol * c:
            return c                                # bracketed as tightly as asked (a steep or broken t(c))
        secant = None
        if previous is not None and previous[1] != gap and abs(gap) <= 0.5 * abs(previous[1]):
            secant = c - gap * (c - previous[0]) / (gap - previous[1])
        if low is not None and high is not None and np.isfinite(low[1]):
            (a, ga), (b, gb) = low, high
            if secant is not None and min(a, b) < secant < max(a, b):
                # the secant through the last two scales, while it stays in the bracket and the gap at least
                # halves: near the root t(c) is smooth, and regula falsi's far end (the first scales) is stale
                nxt, kept = secant, None
            else:
                # Illinois: when the same end survives twice, halve its gap so the other end moves
                if kept == "high" and side == "low":
                    high = (high[0], 0.5 * high[1])
                elif kept == "low" and side == "high":
                    low = (low[0], 0.5 * low[1])
                (a, ga), (b, gb) = low, high
                nxt = b - gb * (b - a) / (gb - ga)
                kept = "high" if side == "low" else "low"
                if not (a < nxt < b) and not (b < nxt < a):
                    nxt = 0.5 * (a + b)
        elif low is not None and high is not None:
            nxt = _into_feasible(low, high, slope_at)   # below: infeasible, above: too long
        elif _usable_slope(slope_at, c):
            # Newton's method on the program's tangent: near-quadratic where t(c) is curved (the cross vaults at
            # 1e4 vertices: one program fewer than the secant), kept between a hundredth and twice the gap and,
            # after the first step, within 4x the last one
            step = float(np.clip(-gap / slope_at(c), -2.0 * abs(gap), 2.0 * abs(gap)))
            step = step if abs(step) >= 0.01 * abs(gap) else 0.01 * gap
            if previous is not None:
                limit = 4.0 * abs(c - previous[0])
                step = float(np.clip(step, -limit, limit))
            nxt = c + step
        elif previous is not None and previous[1] != gap:
            nxt = c - gap * (c - previous[0]) / (gap - previous[1])
            limit = 4.0 * abs(c - previous[0])
            nxt = c + float(np.clip(nxt - c, -limit, limit))
        else:
            nxt = c + FIRST_SCALE_STEP * gap
        previous = (c, gap)
        c = nxt
    return None


def _edge_list_note(edges: np.ndarray, mask: np.ndarray, first: int = 6) -> str:
    """`` (vanishing edges i-j, ...)``: the canonical ``(i, j)`` of the first masked edges, for a message."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return ""
    shown = ", ".join(f"{int(edges[k, 0])}-{int(edges[k, 1])}" for k in idx[:first])
    more = f" and {idx.size - first} more" if idx.size > first else ""
    return f" (vanishing edges: {shown}{more}; all in vanishing_edges.csv)"


FORCE_SPREAD_WARNING = 1e6   # the catalogue's spreads are 1-35 (150 and 1000 vertices)


FORCE_LOAD_WARNING = 100.0   # ... or the largest axial force beyond this many times the total load (the catalogue:
                             # 0.006-2.4 from 150 to 4000 vertices; a pavilion vault on its four corners, whose
                             # straight free edges carry it: 890-1010 at 64-200 vertices, converged)


def _force_spread_warnings(w: np.ndarray, active: np.ndarray, x: np.ndarray, edges: np.ndarray,
                           total_load: float) -> list[str]:
    """A warning when the largest force density is beyond ``FORCE_SPREAD_WARNING`` times the median (a free
    vertex on a nearly straight line between supports, a flat arch: near-infinite forces, and force densities
    the geometry no longer determines), or else when the largest axial force ``w |e|`` (positions ``x`` (n, 3)
    m, ``edges`` (m, 2)) is beyond ``FORCE_LOAD_WARNING`` times the ``total_load`` (kN) on the free vertices (a
    nearly straight free edge spanning supports: forces that grow like 1 / sag, while the force densities
    elsewhere stay moderate)."""
    wa = w[active]
    wa = wa[wa > 0]
    if wa.size == 0:
        return []
    spread = float(wa.max() / np.median(wa))
    if spread > FORCE_SPREAD_WARNING:
        k = int(np.flatnonzero(active)[np.argmax(w[active])])
        return [f"the largest force density ({float(wa.max()):.3g} kN/m, edge {k}) is {spread:.3g} times the "
                f"median: the network is near a state with no finite-force equilibrium (e.g. a free vertex on a "
                f"straight line between supports); check the supports"]
    if not total_load > 0:
        return []
    ids = np.flatnonzero(active)
    axial = w[ids] * np.linalg.norm(x[edges[ids, 1]] - x[edges[ids, 0]], axis=1)
    k = int(np.argmax(axial))
    ratio = float(axial[k]) / float(total_load)
    if ratio <= FORCE_LOAD_WARNING:
        return []
    return [f"the largest axial force ({float(axial[k]):.3g} kN, edge {int(ids[k])}) is {ratio:.3g} times the total "
            f"load: the network is nearly flat somewhere (e.g. a nearly straight free edge between supports, whose "
            f"force grows like 1 / sag); check the supports"]


STRANDED_SHARE = 1e-12   # CONTRACT.md's vanishing threshold


def _stranded_vertices(edges: np.ndarray, w: np.ndarray, held: np.ndarray, loads: np.ndarray) -> np.ndarray:
    """(k,) int64 free vertices with a positive load whose incident force densities all vanish (below
    ``STRANDED_SHARE`` of the largest): nothing but the weight floor holds them, so the pair is exact but the
    state is no finite-force equilibrium (a flat form diagram whose plan cannot hold a vertex in compression
    ends this way: its neighbours' force densities reached 1e15 times the floor).

    edges : (m, 2); w : (m,) force densities (kN/m); held : (n,) bool; loads : (n,) kN."""
    n = len(held)
    if w.size == 0 or not float(np.max(w)) > 0:
        return np.zeros(0, dtype=np.int64)
    strongest = np.zeros(n)
    np.maximum.at(strongest, edges[:, 0], w)
    np.maximum.at(strongest, edges[:, 1], w)
    return np.flatnonzero(~held & (loads > 0) & (strongest < STRANDED_SHARE * float(np.max(w)))).astype(np.int64)


def _options_dict(opts) -> dict:
    return {k: v for k, v in asdict(opts).items()}


def _vertical_solve(network, w, plan, loads, rise, backend, system=None):
    """Heights for fixed force densities ``w`` and plan: ``z = z_h + t z_p`` with t from ``rise``.

    Returns positions (n, 3), the scaled force densities ``w / t`` that solve eq. 12 exactly with them, ``t`` and
    the factorised system (pass it back as ``system`` to solve again with the same ``w``, other loads).
    """
    mesh = network.mesh
    supp = network.support_mask
    if system is None:
        system = LaplacianSystem(mesh.n_vertices, mesh.edges, supp, inert=~mesh.referenced, backend=backend)
        system.factor(w)
    free_idx = system.free_index
    b = system.rhs(plan)
    sol = system.solve_free(np.column_stack([b[:, 2], loads[free_idx]]))
    supp_z_min = float(plan[supp & mesh.referenced, 2].min())
    t = _solve_scale(sol[:, 0], sol[:, 1], plan[free_idx, 2], supp_z_min, rise)
    if not (t > 0 and np.isfinite(t)):
        raise NumericalBreakdown("no positive thrust scale fits the target heights; give --rise H")
    x = np.array(plan, dtype=np.float64, copy=True)
    x[free_idx, 2] = sol[:, 0] + t * sol[:, 1]
    return x, w / t, t, system


def _settle_loads(network, held, state, solve):
    """``update_loads`` for the state a run ends with: re-solve with the loads of the newest geometry, the
    force densities' pattern held, until the state balances the self-weight of its own geometry.

    ``state`` is a tuple whose first two items are positions (n, 3) and force densities (m,) kN/m;
    ``solve(loads, state) -> state`` solves again under ``loads`` (n,) kN. A fixed point (the loads depend on the
    geometry through the face areas only) that contracts 0.1-0.3 a solve: at most ``LOAD_RESOLVES_MAX`` solves,
    until the CONTRACT.md residual against the loads of the state's own geometry is ``<= LOAD_DEFECT_TOL``, or
    until a solve no longer cuts it by ``LOAD_STALL``.

    Returns ``(state, loads it was solved with, {"load_resolves": k, "load_defect": residual})``.
    """
    edges, free = network.mesh.edges, ~held
    info, previous = {}, np.inf
    own = network.vertex_loads(state[0])
    for k in range(1, LOAD_RESOLVES_MAX + 1):
        loads = own
        state = solve(loads, state)
        own = network.vertex_loads(state[0])
        own_target = np.zeros((network.mesh.n_vertices, 3))
        own_target[free, 2] = -own[free]
        defect = float(metrics.residual_max_rel(state[0], state[1], edges, free, own_target))
        info = {"load_resolves": k, "load_defect": defect}
        if defect <= LOAD_DEFECT_TOL or (k >= 3 and defect > LOAD_STALL * previous):
            break
        previous = defect
    return state, loads, info


def _unless_settled(status: str, message: str, info: dict) -> tuple[str, str]:
    """``(status, message)`` of a run, or ``stalled`` where it converged but :func:`_settle_loads` left its self-weight
    above the CONTRACT.md residual (``info`` empty: no load update, nothing changes)."""
    if status != "converged" or not info or info["load_defect"] <= RESIDUAL_TARGET:
        return status, message
    return "stalled", (f"the self-weight did not settle: after {info['load_resolves']} solves with the loads of "
                       f"the newest geometry the network balances the self-weight of its own geometry only to "
                       f"{info['load_defect']:.3g} (CONTRACT.md residual; it balances the loads it was solved "
                       f"with, saved as its loads)")


def _result_from_state(network, opts, t0, x, w, loads, held, status, message, iterations, history, extra,
                       warnings_, method):
    n = network.mesh.n_vertices
    target = np.zeros((n, 3))
    target[:, 2] = -loads
    target[held] = 0.0
    flips = flipped_faces(network.mesh, x) if network.mesh.n_faces else {"flipped": []}
    extra = dict(extra, flipped_faces=flips["flipped"])
    res = metrics.residual_max_rel(x, w, network.mesh.edges, ~held, target)
    warnings_ = (unlikely_load_notes(network.mesh, network.loads) + list(warnings_)
                 + _force_spread_warnings(w, metrics.active_edge_mask(network.mesh.edges, held), x,
                                          network.mesh.edges, float(loads[~held].sum())))
    stranded = _stranded_vertices(network.mesh.edges, w, held, loads)
    if stranded.size:
        note = (f"{stranded.size} loaded free vertices (first: {int(stranded[0])}) are held only by vanishing "
                f"force densities (below {STRANDED_SHARE:g} of the largest): their load needs forces without "
                f"bound, and their heights are set by force densities at the floor; this network cannot carry "
                f"it in compression near this plan (add supports there, or start from an input with heights)")
        if status == "converged":
            status, message = "diverged", "no equilibrium with finite forces: " + note
        else:
            message = f"{message}; {note}"
        extra = dict(extra, stranded_vertices=stranded.tolist())
    converged = status == "converged" and res <= RESIDUAL_TARGET
    if status == "converged" and not converged:
        status, message = "breakdown", f"final residual {res:.2e} above {RESIDUAL_TARGET:g}"
    return ThrustResult(kind="thrust", method=method, mesh=network.mesh, vertices=x, weights=w, fixed=held,
                        target=target, converged=converged, status=status, message=message,
                        iterations=iterations, time_s=time.perf_counter() - t0, history=history,
                        evaluations=iterations, options=_options_dict(opts), warnings=warnings_, extra=extra,
                        loads=loads, supports=network.supports)


VANISHED_SLACK = 10.0   # a vanishing edge whose removal moves its ends by <= max(VANISHED_SLACK * tol,
VANISHED_FLOOR = 1e-6   # VANISHED_FLOOR) * diagonal is below the plan's precision
SETTLED_SLACK = 1e-6     # an edge of a converged plan has settled at its length (eq. 8's fixed point) where its
SETTLED_SLACK_TOL = 100  # length ratio is within SETTLED_SLACK + SETTLED_SLACK_TOL * tol * diagonal / length of
                         # the plan's common ratio; a shorter one is still shrinking (its force density vanishing)
COLLINEAR = 1e-8         # a free vertex whose edge directions' principal-axis ratio is below this is on a straight
                         # chain (kink ~1e-4 rad): its across-chain equation is dropped from the self-stress
SELF_STRESS_PRECISION = 1e-8   # relative defect of the kept equations at which the self-stress (the affine
                               # scaling's limit) counts as found; the plan's move decides the rest
SELF_STRESS_STEPS = 40         # affine-scaling steps at most (edges the plan forces to 0 shrink ~10x a step)
SELF_STRESS_SHIFT = 100.0      # ... and the plan, solved again with it, must move by at most this * tol * diagonal
                               # (it moves by about the dropped kinks, ~tol: at 1 tol two vertex orders split)


def _independent_parts(n, edges, kept, held):
    """Parts of the plan held independently: connected components of the free vertices through the ``kept``
    edges with both ends free. Returns ``(n_parts, labels (n,) int64 (-1 on held vertices), every part reaches a
    held vertex through a kept edge)``."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    free = ~held
    ff = kept & free[edges[:, 0]] & free[edges[:, 1]]
    e = edges[ff]
    g = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, comp = connected_components(g, directed=False)
    # renumber the components of the free vertices 0..p-1 in order of their smallest vertex (order-independent
    # up to the renaming itself; nothing below depends on the numbering)
    uniq, labels_free = np.unique(comp[free], return_inverse=True)
    labels = -np.ones(n, dtype=np.int64)
    labels[free] = labels_free
    to_held = kept & (held[edges[:, 0]] ^ held[edges[:, 1]])
    ends = np.where(held[edges[to_held, 0]], edges[to_held, 1], edges[to_held, 0])
    reached = np.zeros(len(uniq), dtype=bool)
    reached[labels[ends]] = True
    return len(uniq), labels, bool(reached.all())


def _canonical_self_stress(plan, edges, w, settled, gone, free_idx, opts, skip=False):
    """Affine scaling from ``w = 1`` on the plan's horizontal equilibrium over the ``settled`` (m,) edges.

    Solves ``A_S(plan) w_S = -A_R(plan) w_R`` (:class:`formfind.precision.ReducedEquilibrium`: across-chain
    rows of collinear vertices dropped) for the settled edges ``S``, the other active edges ``R`` (still
    shrinking: their force densities stay the update's own; ``gone`` ones at 0) held fixed. Returns the dict of
    :meth:`LinearPrecision.positive_weights` without ``step_lengths``, plus ``collinear_vertices`` (count), with
    ``weights`` (m,): the settled edges' answer (0 where the plan forces an edge to vanish), ``w`` elsewhere,
    where ``status == "solved"``."""
    from .precision import ReducedEquilibrium
    if skip:
        return {"status": "not needed: the plan run jumped to such weights before its first step"}
    if not settled.any():
        return {"status": "not used: no edge has settled at its length"}
    k = np.flatnonzero(settled)
    rest = np.where(settled | gone, 0.0, w)
    scale = float(w[k].max())
    x = np.asarray(plan, dtype=np.float64)[:, :2]
    local = -np.ones(len(x), dtype=np.int64)
    local[free_idx] = np.arange(len(free_idx))
    try:
        eq = ReducedEquilibrium(x[edges[k, 1]] - x[edges[k, 0]], local[edges[k]], len(free_idx), COLLINEAR,
                                backend=opts.backend)
        rhs = -eq.rotate(metrics.laplacian_apply(x, rest / scale, edges)[free_idx])
        out = eq.positive_weights(np.ones(len(k)), max_steps=SELF_STRESS_STEPS, rhs=rhs,
                                  precision_tol=SELF_STRESS_PRECISION, allow_vanishing=True, until_settled=True)
    except NumericalBreakdown as exc:
        return {"status": f"not used: {exc}"}
    out.pop("step_lengths", None)
    out["collinear_vertices"] = int(len(eq.collinear_vertices))
    if out["weights"] is not None:
        full = np.where(gone, 0.0, w)
        full[k] = out["weights"] * scale
        out["weights"] = full
    return out


def _canonical_plan_weights(network, plan, w, loads, opts, already_canonical=False):
    """Force densities for a plan found by the planar update (flat input) that the plan leaves undetermined.

    When edges vanish and split the plan into parts held independently (e.g. arches between supports, joined
    only through vanishing edges), each part's horizontal equilibrium involves only its own edges, so the plan
    fixes each part's force densities only up to a scale of its own. The update's fixed-point map is neutral
    along those scales (the plan does not change), so where it ends depends on the iteration path (vertex order,
    acceleration), and so would the heights. The rule:

    1. vanishing edges (force density below 1e-3 of the largest; an edge that the plan's geometry excludes
       decays only like ``1/k``, so it is still far from 0 when the positions have settled) whose removal moves
       their free ends by at most ``max(VANISHED_SLACK * tol, VANISHED_FLOOR) * diagonal`` (first-order estimate
       ``w_e |e| / sum_j w_ij``) are vanished: set to the update's floor (``weight_floor`` times the largest;
       positive, counted as vanishing);
    2. the self-stress: on the edges settled at their length (eq. 8's fixed point: a force density > 0 only
       where ``|e| = c |ê|``, ``c`` the plan's common length ratio) the plan's horizontal equilibrium has a cone
       of positive solutions, the update's own among them, and where in it the update ends depends on its path.
       The solution found from ``w = 1`` by affine scaling (:class:`formfind.precision.ReducedEquilibrium`,
       with the edges still shrinking held at the update's force densities and the across-chain equations of
       vertices on straight chains dropped: their coefficients are the plan's rounding) depends on the plan
       alone and replaces it; the plan is then solved again with it (an exact pair; it moves by the dropped
       equations' defect, at most ``SELF_STRESS_SHIFT * tol * diagonal``, or the step is not used). Where no
       such solution is found the update's force densities stay; a plan run that jumped to linear-precision
       weights from ``w = 1`` before its first step and lost no edge has them already. Reported in
       ``extra["plan_weights"]["self_stress"]``;
    3. the free vertices fall into parts (connected through the other free-free edges). With one part and no
       step 2, nothing is undetermined and the update's own pair is returned unchanged (bit for bit);
    4. with several parts, the plan is solved again with the floored weights (an exact pair, closer to the
       fixed point, where those edges are 0) and every part is given the rise on its own: its force densities
       are scaled so that ``max z over the part - min support z = rise`` - the result each part would have if it
       were solved alone. A part without load keeps the scale of the loaded parts. Reported by a warning and
       ``extra["plan_weights"]``.

    Parameters
    ----------
    network : ThrustNetwork; plan : (n, 3) the update's positions (z = input heights); w : (m,) its force densities
    (an exact pair with ``plan``); loads : (n,) kN; opts : ThrustOptions (``tol``, ``rise``, ``weight_floor``,
    ``backend``); already_canonical : the plan run jumped to linear-precision weights from ``w = 1`` (step 2 is
    then skipped unless edges vanished).

    Returns
    -------
    ``(plan (n, 3), w (m,), info dict, warning or None)``: the input pair when there is one part or a step fails.
    """
    mesh = network.mesh
    edges = mesh.edges
    n = mesh.n_vertices
    diag = mesh.bbox_diagonal
    supp = network.support_mask
    held = supp | ~mesh.referenced
    free = ~held
    active = metrics.active_edge_mask(edges, held)
    info = {"rule": "each independently held part reaches the rise", "applied": False, "n_parts": 1,
            "n_vanished": 0}
    pos_w = active & (w > 0)
    if not pos_w.any():
        return plan, w, info, None
    # 1. vanished at the plan's precision
    diag_k = np.bincount(edges[:, 0], weights=w, minlength=n) + np.bincount(edges[:, 1], weights=w, minlength=n)
    length = np.linalg.norm(plan[edges[:, 1], :2] - plan[edges[:, 0], :2], axis=1)
    end_w = np.where(free[edges], diag_k[edges], np.inf)               # (m, 2): inf at held ends
    effect = w * length / np.maximum(end_w.min(axis=1), 1e-300)
    gone = pos_w & (effect <= max(VANISHED_SLACK * opts.tol, VANISHED_FLOOR) * diag) & (w < 1e-3 * float(w.max()))
    info["n_vanished"] = int(gone.sum())
    w_floored = np.where(gone, opts.weight_floor * float(w.max()), w)
    carried = pos_w & ~gone
    # 2. the self-stress found from w = 1 on the edges settled at their length
    input_length = np.linalg.norm(mesh.vertices[edges[:, 1], :2] - mesh.vertices[edges[:, 0], :2], axis=1)
    ratio = length / np.maximum(input_length, 1e-300)
    c = float(np.median(ratio[carried & (w >= 1e-3 * float(w.max()))]))
    slack = SETTLED_SLACK + SETTLED_SLACK_TOL * opts.tol * diag / np.maximum(length, 1e-300)
    settled = carried & (ratio >= c * (1.0 - slack))
    stress = _canonical_self_stress(plan, edges, w, settled, gone, np.flatnonzero(free), opts,
                                    skip=already_canonical and not gone.any())
    found = stress.pop("weights", None)
    stress.update(settled_edges=int(settled.sum()), shrinking_edges=int((carried & ~settled).sum()))
    info["self_stress"] = stress
    system = None

    def plan_of(weights):
        """The plan solved again with ``weights`` (an exact pair) and its move (share of the diagonal)."""
        nonlocal system
        if system is None:              # built only where a plan is solved again
            system = LaplacianSystem(n, edges, supp, inert=~mesh.referenced, backend=opts.backend)
        system.factor(weights)
        p = system.solve(np.column_stack([plan[:, :2], np.zeros(n)]), np.zeros((n, 3)))
        p[:, 2] = plan[:, 2]
        return p, float(np.abs(p[:, :2] - plan[:, :2]).max() / (diag if diag > 0 else 1.0))

    w1, plan1 = w_floored, None
    if found is not None:
        # edges the self-stress must lose vanish like those of step 1 (floored, counted, and out of the parts)
        gone_s = gone | (settled & (found == 0.0))
        w_s = np.where(gone_s, opts.weight_floor * float(w.max()), found)
        plan_s, shift = plan_of(w_s)
        stress["plan_shift"] = shift
        if shift > SELF_STRESS_SHIFT * opts.tol:
            stress["status"] = f"not used: the plan moved by {shift:.2g} of the diagonal with it"
        else:
            gone, w1, plan1 = gone_s, w_s, plan_s
            info["n_vanished"] = int(gone.sum())
            carried = pos_w & ~gone
    # 3. independent parts
    n_parts, labels, reached = _independent_parts(n, edges, carried, held)
    info["n_parts"] = int(n_parts)
    if n_parts > 1 and not reached:
        info["failed"] = "a part would be held only through vanished edges"
        n_parts = 1
    if n_parts <= 1:
        return (plan, w, info, None) if plan1 is None else (plan1, w1, info, None)
    if plan1 is None:                  # the plan again with the vanished edges at the floor
        plan1, _ = plan_of(w1)
    # 4. one scale per part from the rise
    free_idx = system.free_index
    sol = system.solve_free(np.column_stack([system.rhs(plan1)[:, 2], loads[free_idx]]))
    z_h, z_p = sol[:, 0], sol[:, 1]
    supp_z_min = float(plan1[supp & mesh.referenced, 2].min())
    part = labels[free_idx]
    t_part = np.full(n_parts, np.nan)
    for p in range(n_parts):   # one closed-form scale per part (few parts; no loop over vertices or edges)
        sel = part == p
        if z_p[sel].max() > 0:
            t_part[p] = _solve_scale(z_h[sel], z_p[sel], plan1[free_idx[sel], 2], supp_z_min, opts.rise)
    good = np.isfinite(t_part) & (t_part > 0)
    if not good.any():
        info["failed"] = "no part reaches the rise with a positive thrust scale"
        return plan, w, info, None
    t_part[~good] = float(np.median(t_part[good]))
    # an edge belongs to the part of its free end(s); edges between parts are vanished (floored)
    edge_part = np.where(free[edges[:, 0]], labels[edges[:, 0]], labels[edges[:, 1]])
    w_new = np.zeros_like(w)
    w_new[active] = w1[active] / t_part[edge_part[active]]
    w_new[active & gone] = opts.weight_floor * float(w_new.max())
    # the per-part scales change the floored edges' share of each vertex's balance (the floor is relative to the
    # new largest force density): solve the plan once more with the final force densities, so that the pair
    # (plan, w_new) is exact in x and y too (without it the plan defect reached 1e-9 relative where the scales
    # of two parts were 2.6e6 apart)
    system.factor(w_new)
    plan1 = system.solve(np.column_stack([plan[:, :2], np.zeros(n)]), np.zeros((n, 3)))
    plan1[:, 2] = plan[:, 2]
    info.update(applied=True, part_sizes=np.bincount(part, minlength=n_parts).tolist(),
                part_scale_spread=float(t_part.max() / t_part.min()),
                plan_shift=float(np.abs(plan1[:, :2] - plan[:, :2]).max() / (diag if diag > 0 else 1.0)))
    warning = (f"the plan splits into {n_parts} parts held independently (after {int(gone.sum())} edges vanished): "
               f"it fixes each part's force densities only up to a scale of its own, so each part is given the "
               f"rise (the update's end point had them {info['part_scale_spread']:.3g}x apart)")
    return plan1, w_new, info, warning


def _flat_moving_plan(network, opts, t0, loads, callback, w0=None):
    """Flat input: planar perfect Laplacian on the plan (supports fixed), one scale per independently held part
    (:func:`_canonical_plan_weights`), then the vertical solve at the rise."""
    mesh = network.mesh
    supp = network.support_mask
    plan_mesh = mesh.with_vertices(np.column_stack([mesh.vertices[:, :2], np.zeros(mesh.n_vertices)]))
    heights_in = mesh.vertices[:, 2:3]
    supp_z_min = float(mesh.vertices[supp & mesh.referenced, 2].min())

    def observe_heights(system, w):
        """(n, 1) heights (m) at the rise for the iterate's force densities: the plan does not fix them (its
        self-stresses, vanishing edges), so the stopping rule watches them too (two more triangular solves)."""
        free_idx = system.free_index
        sol = system.solve_free(np.column_stack([system.rhs(heights_in)[:, 0], loads[free_idx]]))
        t = _solve_scale(sol[:, 0], sol[:, 1], heights_in[free_idx, 0], supp_z_min, opts.rise)
        z = heights_in.copy()
        z[free_idx, 0] = sol[:, 0] + t * sol[:, 1] if (t > 0 and np.isfinite(t)) else np.nan
        return z

    # "auto" means Anderson here: the plan leaves the force densities free along its self-stresses, where J is
    # singular and Newton-Krylov steps move at will; over 200 random flat networks two vertex orders then ended
    # with heights up to 1.8e-3 of the diagonal apart (2.8e-5 with Anderson)
    plan_accel = "anderson" if opts.accel == "auto" else opts.accel
    pres = perfect_laplacian(plan_mesh, fixed=supp, rhs="zero", normalise=True, w0=w0, observe=observe_heights,
                             options=PerfectOptions(tol=opts.tol, max_iters=opts.max_iters, accel=plan_accel,
                                                    memory=opts.memory, weight_floor=opts.weight_floor,
                                                    time_limit=opts.time_limit, backend=opts.backend,
                                                    record_iterates=opts.record_iterates, check_existence=False,
                                                    steady=opts.steady),
                             callback=callback)
    plan = np.column_stack([pres.vertices[:, :2], mesh.vertices[:, 2]])
    held = supp | ~mesh.referenced
    jumped = pres.extra.get("steady_state", {}).get("jumped_at") is not None
    plan, w_plan, canon, canon_warning = _canonical_plan_weights(network, plan, pres.weights, loads, opts,
                                                                 already_canonical=jumped)
    x, w, t, system = _vertical_solve(network, w_plan, plan, loads, opts.rise, opts.backend)
    status, message, load_info = pres.status, pres.message, {}
    if opts.update_loads:    # the plan does not depend on the loads: only the heights settle
        (x, w, t, system), loads, load_info = _settle_loads(
            network, held, (x, w, t, system),
            lambda f, st: _vertical_solve(network, w_plan, plan, f, opts.rise, opts.backend, system=st[3]))
        status, message = _unless_settled(status, message, load_info)
    extra = {"backend": system.backend_name, "thrust_scale": float(1.0 / t), "plan_method": "perfect-laplacian",
             "rejected_steps": pres.extra.get("rejected_steps", 0), "plan_weights": canon,
             "plan_steady_state": pres.extra.get("steady_state", {}), "update_loads": bool(opts.update_loads),
             **load_info}
    warnings_ = (_supports_in_a_line_warnings(mesh, supp) + list(pres.warnings)
                 + ([canon_warning] if canon_warning else []))
    res = _result_from_state(network, opts, t0, x, w, loads, held, status, message, pres.iterations,
                             pres.history, extra, warnings_, pres.method)
    res.iterates = pres.iterates
    return res


def _fixed_plan(network, opts, t0, loads, flat):
    """Fixed plan: force densities from the convex QP of :mod:`formfind.fixedplan`, heights from the vertical solve.

    Raises :class:`SupportError` where the plan admits no compression-only equilibrium (the message names the
    vertices and the way out: the moving plan), :class:`NumericalBreakdown` where the QP's solvers failed."""
    from .fixedplan import fixed_plan_weights
    mesh = network.mesh
    supp = network.support_mask
    held = supp | ~mesh.referenced
    def solve(f, previous=None):
        """QP force densities under the loads ``f`` (n,) kN, then the heights: (x, w_used, t, system, qp); a
        ``previous`` state's QP (the same plan under other loads) starts this one."""
        qp = fixed_plan_weights(mesh, supp, f, None if flat else mesh.vertices[:, 2], ridge=opts.ridge,
                                start=None if previous is None else previous[4])
        if qp["status"] != "ok":
            # no state to return: without force densities there is no equilibrium (the input with w = 0 would be
            # a "result" of zero forces and residual 1), so the request is refused, as formfind assess refuses it
            if qp["status"] == "failed":
                raise NumericalBreakdown(qp["message"])
            raise SupportError(qp["message"])    # "no compression-only equilibrium on this fixed plan: ..."
        return (*_vertical_solve(network, qp["weights"], mesh.vertices, f, opts.rise, opts.backend), qp)

    state = solve(loads)
    status, load_info = "converged", {}
    if opts.update_loads:    # the heights move the self-weight, which moves the QP's force densities
        state, loads, load_info = _settle_loads(network, held, state, solve)
    x, w_used, t, system, qp = state
    status, message = _unless_settled(status, qp["message"], load_info)
    extra = {"backend": system.backend_name, "thrust_scale": float(1.0 / t), "qp": qp.get("info", {}),
             "zero_weight_edges": qp.get("zero_edges", []), "update_loads": bool(opts.update_loads), **load_info}
    warnings_ = []
    if qp.get("zero_edges"):
        warnings_.append(f"{len(qp['zero_edges'])} edges carry no force in the fixed-plan solution")
    return _result_from_state(network, opts, t0, x, w_used, loads, held, status, message,
                              1 + load_info.get("load_resolves", 0), {"distance": np.array([0.0])}, extra, warnings_,
                              "fixed-plan-qp")


def _form_find_ipopt(network, opts, w0=None):
    """The CasADi/IPOPT baseline wrapped into the same :class:`ThrustResult` and metrics as the main method (its
    status one of CONTRACT.md's, :func:`formfind.baseline.contract_status`; IPOPT's own in ``extra``)."""
    from .baseline import contract_status, ipopt_form_find
    t0 = time.perf_counter()
    # the baseline's program is the network closest to the input under the input's loads: options that change
    # what is found (not how) have no meaning there, and ignoring them would hand back an answer to another question
    if opts.rise is not None:
        raise OptionError(f"rise={opts.rise:g} is not an option of method ipopt: the IPOPT baseline finds the "
                          f"network closest to the input heights; drop --rise, or use --method update")
    if opts.update_loads:
        raise OptionError("update_loads is not an option of method ipopt: the IPOPT baseline carries the loads of "
                          "the input geometry; drop --update-loads, or use --method update")
    if opts.record_iterates:
        raise OptionError("record_iterates is not an option of method ipopt: IPOPT's iterates are not exact (x, w) "
                          "pairs; drop --record-iterates, or use --method update")
    mesh = network.mesh
    supp = _prepare(network)
    loads = network.checked_loads()
    held = supp | ~mesh.referenced
    if _is_flat(mesh):
        raise OptionError("the input is flat (a form diagram in plan): the network closest to it that the IPOPT "
                          "baseline looks for has unbounded forces; use --method update with --rise H (m)")
    out = ipopt_form_find(mesh, mesh.vertices, held, loads, mode="heights" if opts.fixed_plan else "all",
                          tol=min(opts.tol, 1e-9), max_iter=opts.max_iters, time_limit=opts.time_limit,
                          w0=w0, x0=None if w0 is None else mesh.vertices)
    status = contract_status(out)
    hist = {"distance": np.array([np.nan]), "residual": np.array([out.residual_max_rel])}
    extra = {"ipopt_status": out.status, "ipopt_iterations": int(out.iterations),
             "solver_time_s": float(out.solver_time_s), "objective": float(out.objective),
             "polished": bool(getattr(out, "polished", False))}
    return _result_from_state(network, opts, t0, out.vertices, out.weights, loads, held, status, out.message,
                              int(out.iterations), hist, extra, [], "ipopt")
