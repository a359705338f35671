"""Support rules: which vertices of a mesh are fixed (supported), and whether that choice leaves a solvable system.

A support rule is a short string (CONTRACT.md, "Supports and fixed vertices"):

=================================  ===========================================================================
rule                               selects
=================================  ===========================================================================
``outer``                          the outer boundary loop (largest plan area); for an edge-only network (no
                                   faces) the vertices of degree 1 (the ends of arches and cables)
``boundary-all``                   every boundary vertex (all loops, and the ends of face-less line chains)
``corners[:angle]``                boundary vertices whose turning angle in plan exceeds ``angle`` degrees
                                   (default 30); for an edge-only network the vertices of degree 1
``below:z``                        vertices with ``z <= z`` (m)
``box:xmin,ymin,zmin,xmax,ymax,zmax``  vertices inside the closed box (m)
``near:x,y,z:r``                   vertices within distance ``r`` of the point ``(x, y, z)`` (m)
``file:PATH``                      the 0-based indices listed in PATH, one a line, ``#`` starts a comment
``3,17,42``                        an explicit list of 0-based vertex indices (commas or spaces)
=================================  ===========================================================================

Rules combine with ``+`` (union): ``corners+near:0,0,0:0.2``. Geometric rules (``below``, ``box``, ``near``)
consider referenced vertices only (vertices used by an edge) and compare with a tolerance of
``1e-9 * max(1, bbox diagonal)``, so ``below:0`` catches vertices computed as ``1e-17``.

Errors: a malformed rule (unknown name, bad numbers, wrong number of values) raises
:class:`~formfind.errors.OptionError`; a well-formed rule that cannot be applied (index out of range, no vertex
selected, no boundary, unreadable file) raises :class:`~formfind.errors.SupportError`. Both name the rule and
say how to fix it.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from .errors import OptionError, SupportError
from .mesh import PolygonMesh, as_index_array
from .options import did_you_mean

__all__ = ["RULE_NAMES", "RULE_SYNTAX", "resolve_supports", "check_rule", "check_supports", "support_mask",
           "vertex_selection"]

RULE_NAMES = ("outer", "boundary-all", "corners", "below", "box", "near", "file")
RULE_SYNTAX = ("outer, boundary-all, corners[:angle], below:z, box:xmin,ymin,zmin,xmax,ymax,zmax, near:x,y,z:r, "
               "file:PATH, or a list of 0-based vertex indices such as 0,5,7; combine rules with '+'")
DEFAULT_CORNER_ANGLE = 30.0

_LIST_RE = re.compile(r"^\s*[+-]?\d+(?:\s*[,\s]\s*[+-]?\d+)*\s*,?\s*$")
_NAME_RE = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_-]*)\s*(?::(.*))?$", re.S)
# split on '+' except inside a float exponent such as 1e+3
_PLUS_RE = re.compile(r"(?<![0-9.][eE])\+")


# ---------------------------------------------------------------------------------------------------- public API
def resolve_supports(mesh: PolygonMesh, rule=None, *, default: str = "outer", base_dir=None) -> np.ndarray:
    """Resolve a support rule to the sorted, unique indices of the supported vertices.

    Parameters
    ----------
    mesh : PolygonMesh
        The mesh (coordinates in m, z up).
    rule : str, int, sequence of int, (n,) bool array or None
        A rule string (see the module docstring; rules combine with ``+``), an explicit index list, or a boolean
        mask over the vertices. ``None`` or an empty string uses ``default``.
    default : str
        The rule used when ``rule`` is ``None`` or empty (``"outer"`` for ``solve``; ``perfect`` passes
        ``"boundary-all"``).
    base_dir : path-like, optional
        Directory against which a relative ``file:PATH`` is resolved (default: the working directory). A spec
        file passes its own folder.

    Returns
    -------
    (s,) int64
        Sorted unique vertex indices, ``s >= 1``.

    Raises
    ------
    OptionError
        Malformed rule: unknown name (the message lists the valid rules), bad or missing numbers.
    SupportError
        Index out of range (named), a rule that selects no vertex, a rule with a region part (``below``,
        ``box``, ``near``) that selects every vertex an edge uses (nothing would be left free; the message gives
        the mesh's extent), ``outer`` on a mesh without boundary, a file that cannot be read.

    Examples
    --------
    >>> from formfind.mesh import PolygonMesh
    >>> m = PolygonMesh.from_faces([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 1], [1, 1, 1], [2, 1, 1]],
    ...                            [[0, 1, 4, 3], [1, 2, 5, 4]])
    >>> resolve_supports(m, "below:0").tolist()
    [0, 1, 2]
    >>> resolve_supports(m, "corners:45+4").tolist()
    [0, 2, 3, 4, 5]
    """
    n = mesh.n_vertices
    if rule is None or (isinstance(rule, str) and not rule.strip()):
        if default is None or not str(default).strip():
            raise SupportError("no support rule given and no default; give a rule such as 'outer'")
        return resolve_supports(mesh, default, default=None, base_dir=base_dir)
    if isinstance(rule, str):
        chosen = np.zeros(n, dtype=bool)
        parts = _parse_rule(rule)
        for part, parsed in parts:
            sel = _resolve_one(mesh, part, parsed, base_dir)
            if sel.size == 0:
                raise SupportError(f"support rule '{part}' selects no vertex{_hint(mesh, part)}")
            chosen[sel] = True
        _refuse_all_by_region(mesh, rule, {parsed[0] for _, parsed in parts}, chosen)
        return np.flatnonzero(chosen).astype(np.int64)
    idx = _as_indices(vertex_selection(rule, n, "the support list"), n, "the support list")
    if idx.size == 0:
        raise SupportError("the support list is empty; give at least one vertex index or a rule such as 'outer'")
    return np.unique(idx)


def check_rule(rule) -> None:
    """Refuse a malformed support rule before any mesh is at hand (a sweep's or a spec's field, read once).

    ``rule`` is what :func:`resolve_supports` takes. A rule string is split on ``+`` and each part parsed: an
    unknown name, bad or missing numbers, a box with min > max, a negative radius or a corner angle outside
    [0, 180) raise :class:`~formfind.errors.OptionError` as :func:`resolve_supports` would. What only a mesh can
    tell (an index out of range, a rule that selects no vertex, an unreadable file) is left to it. Index lists,
    masks and ``None`` pass.

    >>> check_rule("corners+near:0,0,0:0.2")
    >>> check_rule("outr")
    Traceback (most recent call last):
    ...
    formfind.errors.OptionError: unknown support rule 'outr' (did you mean 'outer'?); valid rules: ...
    """
    if isinstance(rule, str) and rule.strip():
        _parse_rule(rule)


def _parse_rule(rule: str) -> list[tuple[str, tuple]]:
    """``(part, parsed)`` for every ``+``-part of a rule string (:func:`_parse_one`), all parsed before any is
    evaluated on a mesh: a malformed part is the error whatever comes before it ('file:o+near:' was refused for
    the missing file o, not for the bad 'near:' that check_rule named)."""
    return [(part, _parse_one(part)) for part in _split_rule(rule)]


def support_mask(mesh: PolygonMesh, rule=None, *, default: str = "outer", base_dir=None) -> np.ndarray:
    """(n,) bool mask of the supported vertices; same arguments as :func:`resolve_supports`."""
    mask = np.zeros(mesh.n_vertices, dtype=bool)
    mask[resolve_supports(mesh, rule, default=default, base_dir=base_dir)] = True
    return mask


def check_supports(mesh: PolygonMesh, fixed_indices) -> np.ndarray:
    """Check that a set of supports leaves a solvable (non-singular) system.

    Unreferenced vertices (used by no edge) are inert and ignored: supporting one does not count, and they need
    no support.

    Parameters
    ----------
    mesh : PolygonMesh
    fixed_indices : (s,) int array_like or (n,) bool array
        The supported vertices (0-based).

    Returns
    -------
    (s,) int64
        The sorted unique supported indices (as given, including inert ones).

    Raises
    ------
    SupportError
        No supports; an index out of range; every referenced vertex supported (nothing left to solve for); a
        connected component with no supported vertex (its Laplacian block would be singular): the message names
        the component and one of its vertices.
    """
    n = mesh.n_vertices
    idx = np.unique(_as_indices(vertex_selection(fixed_indices, n, "the supports"), n, "the supports"))
    ref = mesh.referenced
    fixed = np.zeros(n, dtype=bool)
    fixed[idx] = True
    active = fixed & ref
    if not active.any():
        what = "no supports are given" if idx.size == 0 else \
            f"all {idx.size} supported vertices are unreferenced (inert)"
        raise SupportError(f"{what}; a thrust network needs at least one supported vertex in every connected "
                           f"part (try the rule 'outer', 'corners' or 'below:z')")
    if not (ref & ~fixed).any():
        raise SupportError(f"every referenced vertex ({int(ref.sum())}) is supported, so there is no free vertex "
                           f"to solve for; support fewer vertices (e.g. only the outer boundary, rule 'outer')")
    ncomp, labels = mesh.component_labels
    labels = np.asarray(labels)
    comp_ref = np.bincount(labels[ref], minlength=ncomp) > 0
    comp_fixed = np.bincount(labels[active], minlength=ncomp) > 0
    bad = np.flatnonzero(comp_ref & ~comp_fixed)
    if bad.size:
        c = int(bad[0])
        members = np.flatnonzero((labels == c) & ref)
        v = int(members[0])
        more = f" ({bad.size} such components)" if bad.size > 1 else ""
        raise SupportError(f"connected component {c} (vertex {v} and {members.size - 1} others) has no supported "
                           f"vertex{more}: the system would be singular; add a support to it, e.g. vertex {v} "
                           f"or a rule that reaches it{mesh.unwelded_note()}")
    return idx


# ---------------------------------------------------------------------------------------------------- parsing
def _split_rule(rule: str) -> list[str]:
    """Split a rule on '+', gluing back pieces of a ``file:`` path that contains '+'."""
    raw = _PLUS_RE.split(rule)
    parts: list[str] = []
    for piece in raw:
        s = piece.strip()
        if parts and parts[-1].lower().startswith("file:") and not _starts_rule(s):
            parts[-1] = parts[-1] + "+" + piece
            continue
        if not s:
            raise OptionError(f"support rule '{rule}' has an empty part between '+' signs; valid rules: "
                              f"{RULE_SYNTAX}")
        parts.append(s)
    return parts


def _starts_rule(s: str) -> bool:
    if _LIST_RE.match(s):
        return True
    m = _NAME_RE.match(s)
    return bool(m) and m.group(1).lower() in RULE_NAMES


def _parse_one(part: str) -> tuple:
    """Parse one ``+``-free part of a rule without a mesh: ``(name, *values)``; OptionError where it is malformed.

    ``("list", indices)``, ``("outer",)``, ``("boundary-all",)``, ``("corners", angle_deg)``, ``("below", z)``,
    ``("box", lo, hi)`` (two (3,) arrays, m), ``("near", point, r)`` or ``("file", path_text)``.
    """
    if _LIST_RE.match(part):
        return "list", [int(t) for t in re.split(r"[,\s]+", part.strip().strip(",")) if t]
    m = _NAME_RE.match(part)
    if not m:
        raise OptionError(f"support rule '{part}' is not understood; valid rules: {RULE_SYNTAX}")
    name, arg = m.group(1).lower(), m.group(2)
    if name not in RULE_NAMES:
        hint = did_you_mean(name, RULE_NAMES)
        within = f" in '{part}'" if part.strip() != m.group(1) else ""
        raise OptionError(f"unknown support rule '{m.group(1)}'{within}{hint}; valid rules: {RULE_SYNTAX}")
    if name in ("outer", "boundary-all"):
        if arg is not None:
            raise OptionError(f"support rule '{name}' takes no argument, got '{part}'; write just '{name}'")
        return (name,)
    if name == "corners":
        angle = DEFAULT_CORNER_ANGLE if arg is None or not arg.strip() else _numbers(part, arg, 1, "angle")[0]
        if not 0.0 <= angle < 180.0:
            raise OptionError(f"support rule '{part}': the corner angle must be in [0, 180) degrees, got {angle:g}")
        return name, angle
    if arg is None or not arg.strip():
        syntax = {"below": "below:z", "box": "box:xmin,ymin,zmin,xmax,ymax,zmax", "near": "near:x,y,z:r",
                  "file": "file:PATH"}[name]
        raise OptionError(f"support rule '{part}' needs values: write {syntax}")
    if name == "below":
        return name, _numbers(part, arg, 1, "z")[0]
    if name == "box":
        b = np.asarray(_numbers(part, arg, 6, "xmin,ymin,zmin,xmax,ymax,zmax"))
        lo, hi = b[:3], b[3:]
        if np.any(lo > hi):
            k = int(np.flatnonzero(lo > hi)[0])
            ax = "xyz"[k]
            raise OptionError(f"support rule '{part}': {ax}min = {lo[k]:g} exceeds {ax}max = {hi[k]:g}; the box is "
                              f"box:xmin,ymin,zmin,xmax,ymax,zmax")
        return name, lo, hi
    if name == "near":
        pieces = arg.split(":")
        if len(pieces) != 2:
            raise OptionError(f"support rule '{part}' is malformed: write near:x,y,z:r (a point, a colon, a radius)")
        p = np.asarray(_numbers(part, pieces[0], 3, "x,y,z"))
        (r,) = _numbers(part, pieces[1], 1, "r")
        if r < 0:
            raise OptionError(f"support rule '{part}': the radius r = {r:g} is negative; give r >= 0 (m)")
        return name, p, r
    return name, arg.strip()


def _resolve_one(mesh: PolygonMesh, part: str, parsed: tuple, base_dir) -> np.ndarray:
    """The vertices one rule part selects; ``parsed`` is its :func:`_parse_one` tuple."""
    name, *values = parsed
    n = mesh.n_vertices
    if name == "list":
        return np.unique(_as_indices(np.asarray(values[0], dtype=np.int64), n, f"support rule '{part}'"))
    if name == "outer":
        return _outer(mesh)
    if name == "boundary-all":
        return np.flatnonzero(mesh.boundary_vertex_mask).astype(np.int64)
    if name == "corners":
        return _corners(mesh, values[0])
    if name == "file":
        return _from_file(values[0], n, base_dir, part)
    tol = 1e-9 * max(1.0, mesh.bbox_diagonal)
    v = mesh.vertices
    ref = mesh.referenced
    if name == "below":
        return np.flatnonzero(ref & (v[:, 2] <= values[0] + tol)).astype(np.int64)
    if name == "box":
        lo, hi = values
        inside = np.all((v >= lo - tol) & (v <= hi + tol), axis=1)
        return np.flatnonzero(ref & inside).astype(np.int64)
    p, r = values                                                       # near
    d = np.linalg.norm(v - p, axis=1)
    return np.flatnonzero(ref & (d <= r + tol)).astype(np.int64)


def _numbers(part: str, text: str, count: int, names: str) -> list[float]:
    toks = [t.strip() for t in text.split(",")]
    if len(toks) != count or any(not t for t in toks):
        raise OptionError(f"support rule '{part}' needs {count} number{'s' if count > 1 else ''} ({names}), "
                          f"got '{text}'")
    out = []
    for t in toks:
        try:
            x = float(t)
        except ValueError:
            raise OptionError(f"support rule '{part}': '{t}' is not a number (expected {names})") from None
        if not math.isfinite(x):
            raise OptionError(f"support rule '{part}': '{t}' is not a finite number (expected {names})")
        out.append(x)
    return out


def vertex_selection(value, n: int, what: str = "supports", mask: str = "support mask") -> np.ndarray:
    """Vertices given as an ``(n,)`` boolean mask or as 0-based indices (integers or whole floats, any shape):
    ``(k,)`` int64 indices as given (not sorted, not range-checked: each caller names its own range error).

    A set of indices is taken sorted. Raises :class:`SupportError` naming ``what`` (or the ``mask``) for a list of
    rule strings (one string is the rule), a mask of another shape, a ragged list,
    fractions, booleans that are no mask, text (a cast would read True as the vertex 1 and 2.7 as 2), or ``n``
    numbers that are all 0 or 1 (a mask of numbers, which as indices would hold the vertices 0 and 1 only)."""
    if isinstance(value, (set, frozenset)):       # a set of indices: numpy made one object of it ("got set {0, 4}")
        value = sorted(value)
    if isinstance(value, (list, tuple)) and value and all(isinstance(v, str) for v in value):
        rules = "+".join(v.strip() for v in value)
        raise SupportError(f"{what} must be integer vertex indices, got text {list(value)!r}; a support rule is one "
                           f"string, rules combined with + ({rules!r})")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise SupportError(f"{what} must be integer vertex indices or a boolean mask ({exc})") from None
    if arr.dtype == bool:
        if arr.shape != (n,):
            raise SupportError(f"a boolean {mask} must have shape ({n},) (one flag per vertex), got {arr.shape}")
        return np.flatnonzero(arr).astype(np.int64)
    idx = as_index_array(arr, what, SupportError).ravel()
    if arr.shape == (n,) and n >= 3 and np.all((idx == 0) | (idx == 1)):
        # n indices, every one 0 or 1: a mask of 0/1 numbers (a CSV column, (z < 0.1).astype(int)), which read as
        # indices would hold the vertices 0 and 1 only
        raise SupportError(f"{what} has one value per vertex ({n}), each 0 or 1: that is a {mask} of numbers, "
                           f"which would be read as the indices 0 and 1; pass it as booleans "
                           f"(np.asarray(values, dtype=bool)) or as the indices np.flatnonzero(values)")
    return idx


def _as_indices(arr: np.ndarray, n: int, what: str) -> np.ndarray:
    arr = as_index_array(arr, what, SupportError).ravel()
    bad = (arr < 0) | (arr >= n)
    if bad.any():
        i = int(arr[np.flatnonzero(bad)[0]])
        why = "negative" if i < 0 else "out of range"
        raise SupportError(f"{what}: vertex index {i} is {why} (the mesh has vertices 0..{n - 1}; indices are "
                           f"0-based)")
    return arr


def _from_file(path_text: str, n: int, base_dir, part: str) -> np.ndarray:
    path = Path(path_text).expanduser()
    if not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SupportError(f"support rule '{part}': cannot read {path} ({exc.strerror or exc}); give an existing "
                           f"file with one 0-based vertex index a line") from None
    vals = []
    lines_no = []
    for k, line in enumerate(text.splitlines(), start=1):
        s = line.split("#", 1)[0].strip()
        if not s:
            continue
        try:
            vals.append(int(s))
        except ValueError:
            raise SupportError(f"{path}:{k}: '{s}' is not a vertex index; the file holds one 0-based integer "
                               f"index a line ('#' starts a comment)") from None
        lines_no.append(k)
    idx = np.asarray(vals, dtype=np.int64)
    bad = (idx < 0) | (idx >= n)
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        raise SupportError(f"{path}:{lines_no[j]}: vertex index {int(idx[j])} is out of range (the mesh has "
                           f"vertices 0..{n - 1}; indices are 0-based)")
    return np.unique(idx)


# ---------------------------------------------------------------------------------------------------- rules
def _outer(mesh: PolygonMesh) -> np.ndarray:
    if mesh.n_faces == 0:
        ends = np.flatnonzero(mesh.vertex_degree == 1).astype(np.int64)
        if ends.size == 0:
            raise SupportError("support rule 'outer': this edge-only network has no end vertices (degree 1) to "
                               "support; give supports with below:z, box:, near: or a list of indices")
        return ends
    loops = mesh.boundary_loops
    if not loops:
        raise SupportError("support rule 'outer': the mesh has no boundary (it is closed); give supports with "
                           "below:z, box:, near:, file: or a list of indices")
    return np.unique(loops[0])


def _corners(mesh: PolygonMesh, angle_deg: float) -> np.ndarray:
    if mesh.n_faces == 0:
        return np.flatnonzero(mesh.vertex_degree == 1).astype(np.int64)
    thr = math.radians(angle_deg)
    xy = mesh.vertices[:, :2]
    out = []
    for loop in mesh.boundary_loops:
        p = xy[loop]
        d_in = p - np.roll(p, 1, axis=0)
        d_out = np.roll(p, -1, axis=0) - p
        cross = d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0]
        dot = np.einsum("ij,ij->i", d_in, d_out)
        turn = np.abs(np.arctan2(cross, dot))
        out.append(loop[turn > thr + 1e-9])
    return np.unique(np.concatenate(out)).astype(np.int64) if out else np.zeros(0, dtype=np.int64)


def _refuse_all_by_region(mesh: PolygonMesh, rule: str, kinds: set, chosen: np.ndarray) -> None:
    """A rule with a region part (``below``, ``box``, ``near``) that selects every vertex an edge uses leaves nothing
    to find (solve) or to solve for (perfect): refused here, with the mesh's extent to narrow the region by. A
    region in the mesh's own units was the usual cause: ``near:0,0,0:2`` on a shell 1.2 m across said only "every
    vertex is fixed". (``outer`` or ``boundary-all`` selecting every vertex is left to the solvers' own message,
    which names an unwelded mesh.)"""
    used = mesh.referenced
    k = int(used.sum())
    if k < 2 or not chosen[used].all():
        return
    if not kinds & {"below", "box", "near"}:
        return
    raise SupportError(f"support rule '{rule}' selects every vertex ({k} of {k}): free some vertices; "
                       f"{_extent_text(mesh)}: narrow the rule")


def _extent_text(mesh: PolygonMesh) -> str:
    """``"the mesh spans x 0..1, y 0..1, z 0..0.2 m"``, for a region rule to be widened or narrowed by."""
    lo, hi = mesh.bounding_box
    return f"the mesh spans x {lo[0]:.6g}..{hi[0]:.6g}, y {lo[1]:.6g}..{hi[1]:.6g}, z {lo[2]:.6g}..{hi[2]:.6g} m"


def _hint(mesh: PolygonMesh, part: str) -> str:
    name = (_NAME_RE.match(part).group(1).lower() if _NAME_RE.match(part) else "")
    if name == "corners":
        return "; lower the angle (corners:ANGLE in degrees) or use another rule"
    if name in ("below", "box", "near"):
        return f"; {_extent_text(mesh)}: widen the rule"
    return "; give a rule that reaches at least one vertex"
