"""Meshes in and out of the formats designers and pipelines use: one dispatch over formfind's own readers,
meshio, pyvista/VTK, COMPAS JSON, Rhino ``.3dm`` and DXF.

:func:`read_any` / :func:`write_any` choose the format by the file suffix:

=============================  ==========================  ==========================================================
suffix                         through                     what survives
=============================  ==========================  ==========================================================
``.obj .off .ply .sss``        :mod:`formfind.io`          polygon faces, line edges, bit-identical coordinates
``.stl``                       meshio                      triangles only (polygons are fan-triangulated on writing;
                                                           vertices are welded on reading), coordinates exact in
                                                           ASCII STL (written), float32 in binary STL (read)
``.vtk .vtu .vtp``             pyvista (VTK)               polygon faces, lines and polylines, float64 coordinates;
                                                           point data ``fixed``/``load`` and cell data
                                                           ``force_density`` of formfind's ``network.vtp`` are read
``.json``                      json (COMPAS 1 / 2)         a COMPAS ``Mesh`` or compas_tna ``FormDiagram``: faces,
                                                           ``is_support``/``is_fixed``, ``pz`` loads, ``q`` force
                                                           densities (the inverse of
                                                           :func:`formfind.dual.compas_form_diagram_data`)
``.3dm``                       rhino3dm                    mesh objects (triangles and quads; Rhino n-gons arrive as
                                                           their triangles), Brep render meshes, line and polyline
                                                           curves as line edges; the model's unit system
``.dxf``                       ezdxf                       MESH (n-gons), POLYFACE and M x N polygon-mesh POLYLINEs,
                                                           3DFACE, LINE, LWPOLYLINE/3D POLYLINE as line edges;
                                                           ``$INSUNITS``
other meshio suffixes          meshio                      triangle, quad and polygon cells, line cells
(``.msh .mesh .inp`` ...)
=============================  ==========================  ==========================================================

Conventions (CONTRACT.md): the returned :class:`~formfind.mesh.PolygonMesh` has vertices ``(n, 3)`` float64 in
metres, z up, faces as offsets + indices in file order (never triangulated by formfind), indices 0-based. Sources
that store every face's corners separately (STL, 3DFACE, several Rhino meshes or DXF entities) are welded:
corners closer than ``1e-9`` of the bounding-box diagonal become one vertex, numbered in order of first appearance.
Line edges that repeat a face edge are dropped.

Units. ``units="mm" | "cm" | "m"`` scales the coordinates once, on reading (and force densities by the inverse,
since they are per length). ``units=None`` (the default) takes the unit the file declares (Rhino's
``ModelUnitSystem``, DXF ``$INSUNITS``; also inches and feet), else metres. An explicit unit that disagrees with the
file's declared unit wins, with a :class:`~formfind.errors.FormfindWarning`. Writers write metres and declare them
where the format can (3dm, DXF).

The optional libraries are imported inside the functions that use them. A missing one raises
:class:`~formfind.errors.FileFormatError` (reading) or :class:`~formfind.errors.OptionError` (writing) that names
the install command, ``pip install "formfind[formats]"`` (meshio, rhino3dm, ezdxf).

Examples
--------
>>> import tempfile, pathlib
>>> from formfind import PolygonMesh
>>> m = PolygonMesh.from_faces([[0, 0, 0], [1, 0, 0], [1, 1, 0.5], [0, 1, 0], [2, 0.5, 0]],
...                            [[0, 1, 2, 3], [1, 4, 2]])
>>> p = pathlib.Path(tempfile.mkdtemp()) / "m.vtp"
>>> _ = write_any(p, m)
>>> back = read_any(p)
>>> [f.tolist() for f in back.faces], bool((back.vertices == m.vertices).all())
([[0, 1, 2, 3], [1, 4, 2]], True)
"""
from __future__ import annotations

import json
import tempfile
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import io as _io
from .errors import FileFormatError, FormfindWarning, MeshError, OptionError
from .mesh import PolygonMesh, faces_to_offsets, weld_points
from .options import UP_AXES

__all__ = [
    "MeshFile",
    "read_any",
    "read_mesh_file",
    "write_any",
    "read_compas_json",
    "compas_mesh_data",
    "read_3dm",
    "read_dxf",
    "write_3dm",
    "write_dxf",
    "READ_SUFFIXES",
    "WRITE_SUFFIXES",
    "DECLARED_UNITS",
    "PIP_EXTRA",
]

#: The install hint named by every missing-library error.
PIP_EXTRA = 'pip install "formfind[formats]"'

#: Length units a file may declare, in metres (``--units`` itself accepts mm, cm and m only).
DECLARED_UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "km": 1e3, "in": 0.0254, "ft": 0.3048}

_OWN = (".obj", ".off", ".ply", ".sss")
_VTK = (".vtk", ".vtu", ".vtp")
#: Suffixes :func:`read_any` reads (plus any other suffix meshio knows).
READ_SUFFIXES = _OWN + (".stl",) + _VTK + (".json", ".3dm", ".dxf")
#: Suffixes :func:`write_any` writes.
WRITE_SUFFIXES = (".obj", ".off", ".ply", ".stl") + _VTK + (".json", ".3dm", ".dxf")

_VTK_TRIANGLE, _VTK_POLYGON, _VTK_QUAD, _VTK_LINE, _VTK_POLY_LINE, _VTK_VERTEX, _VTK_POLY_VERTEX = 5, 7, 9, 3, 4, 1, 2


# ====================================================================================================== result
@dataclass(frozen=True, eq=False)
class MeshFile:
    """A mesh read from a file, with what the file says about units, supports, loads and force densities.

    Attributes
    ----------
    mesh : PolygonMesh
        Vertices ``(n, 3)`` float64 in metres, faces in file order, line edges ``(l, 2)``.
    format : str
        The reader used: ``obj``, ``off``, ``ply``, ``sss``, ``stl``, ``vtk``, ``vtu``, ``vtp``, ``compas``,
        ``3dm``, ``dxf`` or ``meshio:<name>``.
    units : str
        The unit the coordinates were read in (a key of :data:`DECLARED_UNITS`).
    declared_units : str or None
        The unit the file itself declares (3dm, DXF), if any.
    supports : (s,) int64 or None
        Supported vertices the file marks (``.sss`` pinned flag, COMPAS ``is_support``/``is_fixed``, the
        ``fixed`` point data of a formfind ``.vtp``); None when the file has no such data.
    loads : (n,) float64 or None
        Vertex loads (kN, positive downward) the file carries (COMPAS ``pz``, ``.sss``, ``.vtp`` ``load``).
    force_densities : (m,) float64 or None
        Per canonical edge (``mesh.edges`` order), kN/m (COMPAS ``q``, ``.vtp`` ``force_density``); NaN for edges
        the file gives no value for.
    """

    mesh: PolygonMesh
    format: str
    units: str
    declared_units: str | None = None
    supports: np.ndarray | None = None
    loads: np.ndarray | None = None
    force_densities: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        """One line: the mesh, the reader and unit, and what else the file marks (the dataclass default printed
        every support index and load)."""
        marks = [f"{len(self.supports)} supports" if self.supports is not None else None,
                 f"loads on {int(np.count_nonzero(self.loads))} vertices" if self.loads is not None else None,
                 (f"force densities on {int(np.isfinite(self.force_densities).sum())} edges"
                  if self.force_densities is not None else None)]
        said = "; ".join(m for m in marks if m)
        declared = f" (declared {self.declared_units})" if self.declared_units else ""
        return f"<MeshFile {self.format}, {self.units}{declared}: {self.mesh!r}" + (f"; {said}" if said else "") + ">"


# ====================================================================================================== helpers
def _missing(lib: str, path, what: str, reading: bool = True):
    msg = (f"reading {what} needs the optional package '{lib}', which is not installed; install it with "
           f"{PIP_EXTRA} (or pip install {lib})")
    if reading:
        return FileFormatError(path, msg)
    return OptionError(f"cannot write {path}: " + msg.replace("reading", "writing", 1))


def _check_units(units) -> str | None:
    if units is None:
        return None
    if not isinstance(units, str) or units not in _io.UNITS:
        raise OptionError(f"units={units!r} is not a known length unit; use --units mm, cm or m")
    return units


def _resolve_units(path, units: str | None, declared: str | None) -> str:
    if units is None:
        return declared or "m"
    if declared is not None and declared != units:
        # the command line reads in m where --units is not given (CONTRACT.md), so this is said either way
        warnings.warn(f"{path}: the file declares its lengths in {declared}, but they are read in {units} "
                      f"(--units {units}; m where --units is not given); give --units {declared} to read them as "
                      f"the file declares", FormfindWarning, stacklevel=4)
    return units


def _exists(path) -> Path:
    path = Path(path)
    if not path.exists():
        raise FileFormatError(path, "no such file; check the path")
    if path.is_dir():
        raise FileFormatError(path, "is a directory, not a mesh file; give the file inside it")
    if path.stat().st_size == 0:
        raise FileFormatError(path, "the file is empty; give a file that contains a mesh")
    return path


def _extra_lines(offsets: np.ndarray, idx: np.ndarray, lines: np.ndarray, n: int) -> np.ndarray:
    """Canonical line edges, unique (first occurrence), without self-loops and without face edges."""
    lines = np.asarray(lines, dtype=np.int64).reshape(-1, 2)
    if lines.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    e = np.sort(lines, axis=1)
    keys = e[:, 0] * n + e[:, 1]
    keep = e[:, 0] != e[:, 1]
    _, first = np.unique(keys, return_index=True)
    once = np.zeros(len(e), dtype=bool)
    once[first] = True
    keep &= once
    if idx.size:
        nxt = np.arange(1, idx.size + 1)
        nxt[offsets[1:] - 1] = offsets[:-1]
        a, b = idx, idx[nxt]
        fkeys = np.unique(np.minimum(a, b) * n + np.maximum(a, b))
        keep &= ~np.isin(keys, fkeys)
    return e[keep]


def _polyline_segments(offsets: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """(l, 2) consecutive-vertex segments of polylines given as offsets + indices."""
    if idx.size < 2:
        return np.zeros((0, 2), dtype=np.int64)
    a = np.arange(idx.size - 1)
    last = np.zeros(idx.size, dtype=bool)
    last[offsets[1:] - 1] = True
    a = a[~last[:-1]]
    return np.column_stack([idx[a], idx[a + 1]]).astype(np.int64)


def _finish(path, vertices, offsets, idx, lines, scale: float, validate: bool) -> PolygonMesh:
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    if len(v) == 0:
        raise FileFormatError(path, "contains no vertices; give a mesh file with vertices and faces")
    if not np.isfinite(v).all():
        i = int(np.flatnonzero(~np.isfinite(v).all(axis=1))[0])
        raise FileFormatError(path, f"vertex {i} has a non-finite coordinate {v[i].tolist()}; fix the file")
    offsets = np.asarray(offsets, dtype=np.int64)
    idx = np.asarray(idx, dtype=np.int64)
    lines = _extra_lines(offsets, idx, lines, len(v))
    if scale != 1.0:
        v = v * scale
    return _io._build(path, v, offsets, idx, lines, validate)   # validate, naming the file


def _edge_values(mesh: PolygonMesh, pairs: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Map values given on vertex pairs (any order, any orientation) to ``mesh.edges``; NaN where none given."""
    out = np.full(mesh.n_edges, np.nan)
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    if pairs.size == 0:
        return out
    n = mesh.n_vertices
    e = mesh.edges
    ekeys = e[:, 0] * n + e[:, 1]
    p = np.sort(pairs, axis=1)
    keys = p[:, 0] * n + p[:, 1]
    pos = np.searchsorted(ekeys, keys)
    ok = (pos < len(ekeys)) & (ekeys[np.minimum(pos, len(ekeys) - 1)] == keys)
    out[pos[ok]] = np.asarray(values, dtype=np.float64)[ok]
    return out


def _fan(offsets: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """(t, 3) fan triangles ``(f0, fk, fk+1)`` of every face (exact for convex faces)."""
    deg = np.diff(offsets)
    if deg.size == 0:
        return np.zeros((0, 3), dtype=np.int64)
    ntri = deg - 2
    face = np.repeat(np.arange(deg.size), ntri)
    k = np.arange(ntri.sum()) - np.repeat(np.cumsum(ntri) - ntri, ntri) + 1
    start = offsets[:-1][face]
    return np.column_stack([idx[start], idx[start + k], idx[start + k + 1]]).astype(np.int64)


def _atomic_via_tmp(path: Path, write) -> Path:
    """Let a library write to a temporary file with the same suffix, then move its bytes into place atomically."""
    with tempfile.TemporaryDirectory(prefix=".formfind-") as tmp:
        t = Path(tmp) / ("out" + path.suffix)
        write(t)
        data = t.read_bytes()
    return _io.atomic_write_bytes(path, data)


def _coerce(mesh, vertices) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    if isinstance(mesh, PolygonMesh):
        v, off, idx, lines = mesh.vertices, mesh.face_offsets, mesh.face_indices, mesh.lines
    elif isinstance(mesh, (tuple, list)) and len(mesh) in (2, 3):
        v = mesh[0]
        off, idx = faces_to_offsets(mesh[1])
        lines = np.asarray(mesh[2] if len(mesh) == 3 and mesh[2] is not None else np.zeros((0, 2)), dtype=np.int64)
    else:
        raise OptionError("mesh must be a PolygonMesh or a (vertices, faces[, lines]) tuple")
    if vertices is not None:
        v = vertices
    v = np.asarray(v, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshError(f"vertices must be an (n, 3) array, got shape {v.shape}")
    if isinstance(mesh, PolygonMesh) and v.shape[0] != mesh.n_vertices:
        raise MeshError(f"vertices has {v.shape[0]} rows but the mesh has {mesh.n_vertices} vertices")
    if not np.isfinite(v).all():
        i = int(np.flatnonzero(~np.isfinite(v).all(axis=1))[0])
        raise MeshError(f"vertex {i} has a non-finite coordinate {v[i].tolist()}; nothing was written")
    return v, np.asarray(off, dtype=np.int64), np.asarray(idx, dtype=np.int64), \
        np.asarray(lines, dtype=np.int64).reshape(-1, 2)


# ====================================================================================================== meshio
def _read_meshio(path: Path, units, validate) -> MeshFile:
    try:
        import meshio
    except ImportError:
        raise _missing("meshio", path, f"{path.suffix or 'this'} files") from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # meshio's binary-STL size probe overflows on ASCII
            m = meshio.read(str(path))
    except Exception as exc:  # meshio raises ReadError, ValueError, KeyError ... on malformed input
        raise FileFormatError(path, f"meshio cannot read it ({type(exc).__name__}: {exc}); check the file and "
                                    f"its suffix") from None
    unit = _resolve_units(path, units, None)
    faces_off, faces_idx, line_parts = [0], [], []
    total = 0
    for block in m.cells:
        data = np.asarray(block.data, dtype=np.int64)
        ctype = block.type
        if ctype in ("triangle", "quad") or ctype.startswith("polygon"):
            if data.ndim != 2 or data.shape[0] == 0:
                continue
            faces_idx.append(data.ravel())
            d = data.shape[1]
            faces_off.extend((total + d * np.arange(1, data.shape[0] + 1)).tolist())
            total += data.size
        elif ctype == "line":
            line_parts.append(data.reshape(-1, 2))
        elif ctype in ("vertex",):
            continue
        else:
            raise FileFormatError(path, f"holds '{ctype}' cells: formfind reads surface meshes (triangles, quads, "
                                        f"polygons) and lines; extract the surface first")
    idx = np.concatenate(faces_idx) if faces_idx else np.zeros(0, dtype=np.int64)
    lines = np.vstack(line_parts) if line_parts else np.zeros((0, 2), dtype=np.int64)
    points = np.asarray(m.points, dtype=np.float64)
    if points.ndim == 2 and points.shape[1] == 2:
        points = np.column_stack([points, np.zeros(len(points))])
    fmt = "stl" if path.suffix.lower() == ".stl" else f"meshio:{path.suffix.lower().lstrip('.')}"
    mesh = _finish(path, points, np.asarray(faces_off), idx, lines, DECLARED_UNITS[unit], validate)
    return MeshFile(mesh=mesh, format=fmt, units=unit)


def _write_stl(path: Path, v, off, idx, lines) -> Path:
    try:
        import meshio
    except ImportError:
        raise _missing("meshio", path, "STL files", reading=False) from None
    tris = _fan(off, idx)
    if len(tris) == 0:
        raise OptionError(f"cannot write {path}: STL holds triangles only and the mesh has no faces; write .obj, "
                          f".ply or .vtp for an edge-only network")
    used = np.unique(tris)
    remap = np.full(len(v), -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    mm = meshio.Mesh(v[used], [("triangle", remap[tris])])
    return _atomic_via_tmp(path, lambda t: meshio.write(str(t), mm, file_format="stl", binary=False))


# ====================================================================================================== VTK
def _cellarray(ca) -> tuple[np.ndarray, np.ndarray]:
    from vtkmodules.util.numpy_support import vtk_to_numpy

    if ca is None or ca.GetNumberOfCells() == 0:
        return np.zeros(1, dtype=np.int64), np.zeros(0, dtype=np.int64)
    return (vtk_to_numpy(ca.GetOffsetsArray()).astype(np.int64),
            vtk_to_numpy(ca.GetConnectivityArray()).astype(np.int64))


def _read_vtk(path: Path, units, validate) -> MeshFile:
    try:
        import pyvista as pv
    except ImportError:
        raise _missing("pyvista", path, "VTK files") from None
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            data = pv.read(str(path))
    except Exception as exc:
        raise FileFormatError(path, f"VTK cannot read it ({type(exc).__name__}: {exc}); check the file") from None
    failed = [str(w.message) for w in caught if "error while reading" in str(w.message)]
    if failed:
        raise FileFormatError(path, f"VTK cannot read it: {failed[0].splitlines()[-1].strip()}; check the file "
                                    f"(truncated or not a VTK file)")
    if isinstance(data, pv.MultiBlock):
        data = data.combine(merge_points=False)
    unit = _resolve_units(path, units, None)
    points = np.asarray(data.points, dtype=np.float64)
    if isinstance(data, pv.PolyData):
        off, idx = _cellarray(data.GetPolys())
        loff, lidx = _cellarray(data.GetLines())
        lines = _polyline_segments(loff, lidx)
        strips = data.GetStrips()
        if strips is not None and strips.GetNumberOfCells():
            raise FileFormatError(path, "holds triangle strips; convert them to polygons (pyvista: "
                                        "mesh.triangulate()) and save again")
        # VTK numbers polydata cells verts, lines, polys, strips
        first_line_cell = data.GetNumberOfVerts()
        line_cells = np.arange(first_line_cell, first_line_cell + len(loff) - 1)
        line_seg_cell = np.repeat(line_cells, np.maximum(np.diff(loff) - 1, 0))
    elif isinstance(data, pv.UnstructuredGrid):
        types = np.asarray(data.celltypes, dtype=np.int64)
        coff = np.asarray(data.cell_offsets if hasattr(type(data), "cell_offsets") else data.offset,
                          dtype=np.int64)
        conn = np.asarray(data.cell_connectivity, dtype=np.int64)
        is_face = np.isin(types, (_VTK_TRIANGLE, _VTK_QUAD, _VTK_POLYGON))
        is_line = np.isin(types, (_VTK_LINE, _VTK_POLY_LINE))
        other = ~(is_face | is_line | np.isin(types, (_VTK_VERTEX, _VTK_POLY_VERTEX)))
        if other.any():
            c = int(np.flatnonzero(other)[0])
            raise FileFormatError(path, f"cell {c} has VTK type {int(types[c])} (a volume or curved cell): formfind "
                                        f"reads surface meshes and lines; extract the surface first "
                                        f"(pyvista: grid.extract_surface())")
        deg = np.diff(coff)

        def take(mask):
            d = deg[mask]
            starts = coff[:-1][mask]
            o = np.concatenate([[0], np.cumsum(d)])
            pos = np.repeat(starts - o[:-1], d) + np.arange(int(d.sum()))
            return o, conn[pos]
        off, idx = take(is_face)
        loff, lidx = take(is_line)
        lines = _polyline_segments(loff, lidx)
        line_seg_cell = np.repeat(np.flatnonzero(is_line), np.maximum(deg[is_line] - 1, 0))
    else:
        raise FileFormatError(path, f"holds a {type(data).__name__}; formfind reads VTK polydata and unstructured "
                                    f"grids of polygons and lines")
    mesh = _finish(path, points, off, idx, lines, DECLARED_UNITS[unit], validate)
    supports = loads = fd = None
    pdata, cdata = data.point_data, data.cell_data
    if "fixed" in pdata and len(pdata["fixed"]) == mesh.n_vertices:
        supports = np.flatnonzero(np.asarray(pdata["fixed"]).ravel() != 0).astype(np.int64)
    if "load" in pdata and np.asarray(pdata["load"]).ndim == 1 and len(pdata["load"]) == mesh.n_vertices:
        loads = np.asarray(pdata["load"], dtype=np.float64).copy()
    if "force_density" in cdata and len(line_seg_cell) and mesh.n_faces == 0:
        q = np.asarray(cdata["force_density"], dtype=np.float64).ravel()
        fd = _edge_values(mesh, lines, q[line_seg_cell]) / DECLARED_UNITS[unit]
    return MeshFile(mesh=mesh, format=path.suffix.lower().lstrip("."), units=unit, supports=supports, loads=loads,
                    force_densities=fd)


def _write_vtk(path: Path, v, off, idx, lines) -> Path:
    try:
        import pyvista as pv
        from vtkmodules.util.numpy_support import numpy_to_vtkIdTypeArray
        from vtkmodules.vtkCommonDataModel import vtkCellArray
    except ImportError:
        raise _missing("pyvista", path, "VTK files", reading=False) from None

    def cellarray(o, c):
        ca = vtkCellArray()
        ca.SetData(numpy_to_vtkIdTypeArray(np.ascontiguousarray(o, dtype=np.int64), deep=True),
                   numpy_to_vtkIdTypeArray(np.ascontiguousarray(c, dtype=np.int64), deep=True))
        return ca
    suffix = path.suffix.lower()
    if suffix == ".vtu":
        deg = np.diff(off)
        ftype = np.where(deg == 3, _VTK_TRIANGLE, np.where(deg == 4, _VTK_QUAD, _VTK_POLYGON))
        cells = np.concatenate([np.insert(idx, off[:-1], deg), np.column_stack(
            [np.full(len(lines), 2), lines]).ravel()]).astype(np.int64)
        types = np.concatenate([ftype, np.full(len(lines), _VTK_LINE)]).astype(np.uint8)
        grid = pv.UnstructuredGrid(cells, types, v)
        return _atomic_via_tmp(path, lambda t: grid.save(str(t), binary=True))
    poly = pv.PolyData(v)
    if len(off) > 1:
        poly.SetPolys(cellarray(off, idx))
    if len(lines):
        poly.SetLines(cellarray(np.arange(0, 2 * len(lines) + 1, 2), lines.ravel()))
    return _atomic_via_tmp(path, lambda t: poly.save(str(t), binary=True))


# ====================================================================================================== COMPAS
def _compas_edge_key(key: str) -> tuple[int, int]:
    s = key.strip()
    if s.startswith("(") and s.endswith(")"):
        a, b = s[1:-1].split(",")
    elif "-" in s:
        a, b = s.split("-")
    elif "," in s:
        a, b = s.split(",")
    else:
        raise ValueError(key)
    return int(a), int(b)


def read_compas_json(path, units: str | None = None, validate: bool = True) -> MeshFile:
    """Read a COMPAS ``Mesh`` or compas_tna ``FormDiagram`` JSON document (COMPAS 1 or 2 layout).

    Accepted layouts: COMPAS 2 ``{"dtype": ..., "data": {"vertex": {"0": {"x", "y", "z", ...}}, "face": {"0":
    [...]}, "edgedata": {"(u, v)": {...}}, "default_vertex_attributes": ..., "default_edge_attributes": ...}}``,
    COMPAS 1 (``"value"`` instead of ``"data"``, ``"dva"``/``"dea"`` defaults, ``"u-v"`` edge keys), or the bare
    data dictionary. Vertex keys are numbered in increasing order (0..n-1: the identity for documents written by
    :func:`formfind.dual.compas_form_diagram_data` or :func:`write_any`).

    Parameters
    ----------
    path : str or os.PathLike
    units : {"mm", "cm", "m"} or None
        Length unit of the coordinates (default m; COMPAS documents declare none).
    validate : bool

    Returns
    -------
    MeshFile
        ``supports`` from ``is_support`` or ``is_fixed`` (None when no vertex is marked), ``loads`` from ``pz``
        (kN, downward positive as in compas_tna; None when the document has no ``pz``), ``force_densities`` from
        edge ``q`` (kN/m; the default edge ``q`` for edges without their own; None when there is no ``q``).
        ``extra["vertex_keys"]`` holds the COMPAS key of every vertex.

    Raises
    ------
    FileFormatError
        Not JSON, not a mesh document, a face naming an unknown vertex key (named in the message).
    """
    unit = _resolve_units(path, _check_units(units), None)
    path = _exists(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FileFormatError(path, f"is not a JSON document ({exc}); give a COMPAS mesh JSON file") from None
    if not isinstance(doc, dict):
        raise FileFormatError(path, "is JSON but not a COMPAS mesh document (expected an object at the top)")
    data = doc.get("data", doc.get("value", doc))
    if "schema_version" in doc and "kind" in doc and "vertex" not in doc:     # a formfind result.json (or record)
        raise FileFormatError(path, f"is a formfind result record, not a mesh: give the geometry its folder holds "
                                    f"({path.parent / 'network.obj'}; form_diagram.compas.json keeps the force "
                                    f"densities and supports too), or start from its force densities with --resume "
                                    f"{path.parent}")
    if not isinstance(data, dict) or "vertex" not in data or "face" not in data:
        raise FileFormatError(path, "is JSON but not a COMPAS mesh: it has no 'vertex' and 'face' tables (expected "
                                    "the output of Mesh.to_json / FormDiagram.to_json)")
    dva = data.get("default_vertex_attributes", data.get("dva", {})) or {}
    dea = data.get("default_edge_attributes", data.get("dea", {})) or {}
    vtab, ftab = data["vertex"], data["face"]
    if not isinstance(vtab, dict) or not isinstance(ftab, dict):
        raise FileFormatError(path, "'vertex' and 'face' must be objects keyed by vertex / face key")
    try:
        keys = sorted(int(k) for k in vtab)
    except ValueError:
        raise FileFormatError(path, "vertex keys must be integers (as COMPAS writes them)") from None
    if not keys:
        raise FileFormatError(path, "contains no vertices; give a mesh with vertices and faces")
    kidx = np.asarray(keys, dtype=np.int64)

    def attr(k, name, default):
        a = vtab[str(k)] or {}
        return a.get(name, dva.get(name, default))
    try:
        v = np.array([[float(attr(k, "x", 0.0)), float(attr(k, "y", 0.0)), float(attr(k, "z", 0.0))] for k in keys])
    except (TypeError, ValueError):
        raise FileFormatError(path, "a vertex coordinate x, y or z is not a number; fix the vertex table") from None
    try:
        fkeys = sorted(ftab, key=lambda s: int(s))
    except ValueError:
        raise FileFormatError(path, "face keys must be integers (as COMPAS writes them)") from None
    corners = [ftab[f] for f in fkeys]
    if not all(isinstance(c, list) and all(isinstance(i, int) and not isinstance(i, bool) for i in c)
               for c in corners):
        raise FileFormatError(path, "every face must be a list of integer vertex keys")
    flat = np.fromiter((i for c in corners for i in c), dtype=np.int64)
    pos = np.searchsorted(kidx, flat)
    bad = (pos >= len(kidx)) | (kidx[np.minimum(pos, len(kidx) - 1)] != flat)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        t = int(np.searchsorted(np.cumsum([len(c) for c in corners]), k, side="right"))
        raise FileFormatError(path, f"face {fkeys[t]} names vertex key {int(flat[k])}, which is not in the vertex "
                                    f"table; fix the face")
    off = np.concatenate([[0], np.cumsum([len(c) for c in corners])]).astype(np.int64)
    # edges present in edgedata but in no face are line edges (COMPAS networks drawn on a mesh have none)
    edata = data.get("edgedata", {}) or {}
    pairs, qs = [], []
    for key, val in edata.items():
        try:
            a, b = _compas_edge_key(key)
        except ValueError:
            raise FileFormatError(path, f"edge key {key!r} is not '(u, v)' or 'u-v'") from None
        pairs.append((a, b))
        qs.append((val or {}).get("q", dea.get("q", np.nan)))
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    ppos = np.searchsorted(kidx, pairs)
    pok = np.all((ppos < len(kidx)) & (kidx[np.minimum(ppos, len(kidx) - 1)] == pairs), axis=1)
    scale = DECLARED_UNITS[unit]
    mesh = _finish(path, v, off, pos, np.zeros((0, 2), dtype=np.int64), scale, validate)
    supp = np.array([bool(attr(k, "is_support", False)) or bool(attr(k, "is_fixed", False)) for k in keys])
    has_pz = "pz" in dva or any("pz" in (vtab[str(k)] or {}) for k in keys)
    loads = np.array([float(attr(k, "pz", 0.0)) for k in keys]) if has_pz else None
    fd = None
    if "q" in dea or any("q" in (val or {}) for val in edata.values()):
        fd = np.full(mesh.n_edges, float(dea.get("q", np.nan)))
        given = _edge_values(mesh, ppos[pok], np.asarray(qs, dtype=np.float64)[pok])
        fd = np.where(np.isnan(given), fd, given) / scale
    return MeshFile(mesh=mesh, format="compas", units=unit,
                    supports=np.flatnonzero(supp).astype(np.int64) if supp.any() else None,
                    loads=loads, force_densities=fd, extra={"vertex_keys": kidx, "dtype": doc.get("dtype")})


def compas_mesh_data(mesh: PolygonMesh, vertices=None, name: str = "Mesh") -> dict:
    """A COMPAS 2 ``compas.datastructures/Mesh`` JSON document of a polygon mesh (json module only).

    Vertex keys are the 0-based indices; faces keep their order and orientation. Line edges have no place in a
    COMPAS mesh and are left out. Read it in COMPAS with ``compas.json_load(path)`` or ``Mesh.from_json(path)``.
    """
    v, off, idx, _ = _coerce(mesh, vertices)
    ref = np.zeros(len(v), dtype=bool)
    ref[idx] = True
    vertex = {str(i): {"x": float(v[i, 0]), "y": float(v[i, 1]), "z": float(v[i, 2])}
              for i in np.flatnonzero(ref).tolist()}
    face = {str(t): idx[off[t]:off[t + 1]].tolist() for t in range(len(off) - 1)}
    data = {"attributes": {"name": name}, "default_vertex_attributes": {"x": 0.0, "y": 0.0, "z": 0.0},
            "default_edge_attributes": {}, "default_face_attributes": {}, "vertex": vertex, "face": face,
            "facedata": {k: {} for k in face}, "edgedata": {},
            "max_vertex": int(max((int(k) for k in vertex), default=-1)), "max_face": len(face) - 1}
    return {"dtype": "compas.datastructures/Mesh", "data": data, "name": name}


# ====================================================================================================== Rhino
_RHINO_UNITS = {"Millimeters": "mm", "Centimeters": "cm", "Meters": "m", "Kilometers": "km", "Inches": "in",
                "Feet": "ft"}


def read_3dm(path, units: str | None = None, validate: bool = True) -> MeshFile:
    """Read the meshes of a Rhino ``.3dm`` model through ``rhino3dm``.

    Every mesh object (and the cached render mesh of every Brep face) contributes its faces (Rhino stores
    triangles as quads with a repeated last corner; they come back as triangles), every line or polyline curve
    its segments as line edges; all are welded into one mesh (coincident corners merged, first appearance
    numbering). Objects on hidden or locked layers are read too. Rhino n-gons are not exposed by rhino3dm: they
    arrive as their triangles or quads. Double-precision vertices are used where the file has them.

    Parameters
    ----------
    path : str or os.PathLike
    units : {"mm", "cm", "m"} or None
        None: the model's ``ModelUnitSystem`` (mm, cm, m, km, in, ft; metres when none); a given unit overrides
        it (with a warning if they differ).
    validate : bool

    Returns
    -------
    MeshFile
        ``declared_units`` the model's unit.
    """
    units = _check_units(units)
    path = _exists(path)
    try:
        import rhino3dm
    except ImportError:
        raise _missing("rhino3dm", path, "Rhino .3dm files") from None
    model = rhino3dm.File3dm.Read(str(path))
    if model is None:
        raise FileFormatError(path, "rhino3dm cannot read it: not a Rhino .3dm file, or a newer version than "
                                    "rhino3dm knows; save it from Rhino as a .3dm of version 7 or 8")
    declared = _RHINO_UNITS.get(getattr(model.Settings.ModelUnitSystem, "name", ""), None)
    unit = _resolve_units(path, units, declared)
    parts = _Parts()

    def add_mesh(m):
        vl = m.Vertices
        pts = np.array([[p.X, p.Y, p.Z] for p in (vl.Point3dAt(k) for k in range(len(vl)))], dtype=np.float64)
        if not len(pts):
            return
        fl = m.Faces
        quads = np.array([fl[k] for k in range(fl.Count)], dtype=np.int64).reshape(-1, 4)
        tri = quads[:, 2] == quads[:, 3]
        deg = np.where(tri, 3, 4)
        keep = np.ones(quads.shape, dtype=bool)
        keep[tri, 3] = False
        parts.faces(pts, quads[keep], deg)

    for obj in model.Objects:
        g = obj.Geometry
        if isinstance(g, rhino3dm.Mesh):
            add_mesh(g)
        elif isinstance(g, rhino3dm.Brep):
            for f in g.Faces:
                m = f.GetMesh(rhino3dm.MeshType.Any)
                if m is not None:
                    add_mesh(m)
        elif isinstance(g, rhino3dm.Extrusion):
            m = g.GetMesh(rhino3dm.MeshType.Any)
            if m is not None:
                add_mesh(m)
        elif isinstance(g, (rhino3dm.LineCurve, rhino3dm.PolylineCurve)):
            pts = np.array([[p.X, p.Y, p.Z] for p in (g.Point(k) for k in range(g.PointCount))]) \
                if isinstance(g, rhino3dm.PolylineCurve) else \
                np.array([[g.PointAtStart.X, g.PointAtStart.Y, g.PointAtStart.Z],
                          [g.PointAtEnd.X, g.PointAtEnd.Y, g.PointAtEnd.Z]])
            parts.polyline(pts)
    if not parts:
        raise FileFormatError(path, "contains no mesh, Brep render mesh or line curve; mesh the surface in Rhino "
                                    "(_Mesh) and save again")
    return parts.mesh_file(path, unit, declared, "3dm", validate)


class _Parts:
    """Indexed face sets and segments gathered from several entities, welded into one mesh at the end."""

    def __init__(self):
        self.points, self.corners, self.degrees, self.segments = [], [], [], []
        self.count = 0

    def faces(self, pts, corners, degrees) -> None:
        """Add ``pts`` ``(k, 3)`` with faces given as flat 0-based ``corners`` into ``pts`` and their ``degrees``."""
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
        degrees = np.asarray(degrees, dtype=np.int64).ravel()
        if degrees.size == 0 or len(pts) == 0:
            return
        self.points.append(pts)
        self.corners.append(np.asarray(corners, dtype=np.int64).ravel() + self.count)
        self.degrees.append(degrees)
        self.count += len(pts)

    def polyline(self, pts, closed: bool = False) -> None:
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
        if closed and len(pts) > 2:
            pts = np.vstack([pts, pts[:1]])
        if len(pts) >= 2:
            self.segments.append(np.stack([pts[:-1], pts[1:]], axis=1).reshape(-1, 3))

    def __bool__(self) -> bool:
        return bool(self.points or self.segments)

    def mesh_file(self, path, unit, declared, fmt, validate) -> MeshFile:
        """Weld (coincident points merged, first-appearance order), drop unreferenced points, build the mesh."""
        fp = np.vstack(self.points) if self.points else np.zeros((0, 3))
        sp_ = np.vstack(self.segments) if self.segments else np.zeros((0, 3))
        pts, inv = weld_points(np.vstack([fp, sp_]))
        idx = inv[np.concatenate(self.corners)] if self.corners else np.zeros(0, dtype=np.int64)
        lines = inv[len(fp):].reshape(-1, 2)
        used = np.zeros(len(pts), dtype=bool)
        used[idx] = True
        used[lines.ravel()] = True
        new = np.cumsum(used) - 1
        deg = np.concatenate(self.degrees) if self.degrees else np.zeros(0, dtype=np.int64)
        off = np.concatenate([[0], np.cumsum(deg)]).astype(np.int64)
        mesh = _finish(path, pts[used], off, new[idx], new[lines], DECLARED_UNITS[unit], validate)
        return MeshFile(mesh=mesh, format=fmt, units=unit, declared_units=declared)


def write_3dm(path, mesh, vertices=None) -> Path:
    """Write a mesh as one Rhino mesh object (double-precision vertices, model unit metres) with ``rhino3dm``.

    Triangles and quads are written as they are; faces of five or more vertices are fan-triangulated (Rhino's
    n-gons are not available through rhino3dm), with a :class:`FormfindWarning`. Line edges become line curves.
    """
    path = Path(path)
    try:
        import rhino3dm
    except ImportError:
        raise _missing("rhino3dm", path, "Rhino .3dm files", reading=False) from None
    v, off, idx, lines = _coerce(mesh, vertices)
    deg = np.diff(off)
    model = rhino3dm.File3dm()
    model.Settings.ModelUnitSystem = rhino3dm.UnitSystem.Meters
    if len(deg):
        m = rhino3dm.Mesh()
        for p in v.tolist():
            m.Vertices.AddPoint3d(*p)
        m.Vertices.UseDoublePrecisionVertices = True
        big = deg > 4
        if big.any():
            warnings.warn(f"{path}: {int(big.sum())} faces with more than four vertices were fan-triangulated "
                          f"(rhino3dm writes triangles and quads only); write .obj, .ply or .vtp to keep "
                          f"polygons", FormfindWarning, stacklevel=2)
        starts = off[:-1]
        for t in np.flatnonzero(~big).tolist():
            c = idx[starts[t]:off[t + 1]].tolist()
            m.Faces.AddFace(*c) if len(c) == 4 else m.Faces.AddFace(c[0], c[1], c[2])
        if big.any():
            bo = np.concatenate([[0], np.cumsum(deg[big])])
            sel = np.concatenate([idx[off[t]:off[t + 1]] for t in np.flatnonzero(big)])
            for a, b, c in _fan(bo, sel).tolist():
                m.Faces.AddFace(a, b, c)
        model.Objects.AddMesh(m)
    for a, b in lines.tolist():
        model.Objects.AddLine(rhino3dm.Point3d(*v[a]), rhino3dm.Point3d(*v[b]))

    def save(t):
        if not model.Write(str(t), 7):
            raise OptionError(f"rhino3dm could not write {path}")
    return _atomic_via_tmp(path, save)


# ====================================================================================================== DXF
_DXF_UNITS = {4: "mm", 5: "cm", 6: "m", 7: "km", 1: "in", 2: "ft"}


def read_dxf(path, units: str | None = None, validate: bool = True) -> MeshFile:
    """Read the model space of a DXF drawing through ``ezdxf``: meshes, faces and lines.

    Read entities: ``MESH`` (n-gon faces), ``POLYLINE`` polyface meshes (faces of 3 or 4 vertices) and M x N
    polygon meshes (quads, closed in M or N as flagged), ``3DFACE`` (a triangle when its last two corners
    coincide), and as line edges ``LINE``, ``LWPOLYLINE`` (in world coordinates, with its elevation) and 2D/3D
    ``POLYLINE``. Everything is welded into one mesh (coincident corners merged, numbered by first appearance).
    Other entities (text, hatches, blocks) are ignored.

    Parameters
    ----------
    path : str or os.PathLike
    units : {"mm", "cm", "m"} or None
        None: the drawing's ``$INSUNITS`` (mm, cm, m, km, in, ft; metres when unitless); a given unit overrides it.
    validate : bool

    Returns
    -------
    MeshFile
    """
    units = _check_units(units)
    path = _exists(path)
    try:
        import ezdxf
    except ImportError:
        raise _missing("ezdxf", path, "DXF files") from None
    try:
        doc = ezdxf.readfile(str(path))
    except (IOError, ezdxf.DXFStructureError, ezdxf.DXFError, UnicodeDecodeError) as exc:
        raise FileFormatError(path, f"is not a readable DXF drawing ({exc}); save it again as DXF "
                                    f"(R2000 or later)") from None
    declared = _DXF_UNITS.get(int(doc.units or 0))
    unit = _resolve_units(path, units, declared)
    parts = _Parts()

    def faces_from(pts, faces):
        if faces:
            parts.faces(pts, [i for f in faces for i in f], [len(f) for f in faces])

    segments = parts.polyline

    for e in doc.modelspace():
        kind = e.dxftype()
        if kind == "MESH":
            faces_from([tuple(p) for p in e.vertices], [list(f) for f in e.faces])
        elif kind == "3DFACE":
            p = [tuple(q) for q in e.wcs_vertices(close=False)] if hasattr(e, "wcs_vertices") else \
                [tuple(e.dxf.get(f"vtx{k}")) for k in range(4)]
            if len(p) == 4 and np.allclose(p[3], p[2], rtol=0, atol=0):
                p = p[:3]
            faces_from(p, [list(range(len(p)))])
        elif kind == "POLYLINE" and e.is_poly_face_mesh:
            verts = [v for v in e.vertices if v.is_poly_face_mesh_vertex]
            pts = [tuple(v.dxf.location) for v in verts]
            faces = []
            for v in e.vertices:
                if v.is_face_record:
                    c = [abs(int(v.get_dxf_attrib(f"vtx{k}", 0))) for k in range(4)]
                    c = [i - 1 for i in c if i != 0]
                    if len(c) == 4 and c[3] == c[2]:
                        c = c[:3]
                    if len(c) >= 3:
                        faces.append(c)
            faces_from(pts, faces)
        elif kind == "POLYLINE" and e.is_polygon_mesh:
            mc, nc = int(e.dxf.m_count), int(e.dxf.n_count)
            pts = np.array([tuple(v.dxf.location) for v in e.vertices], dtype=np.float64)
            mi = np.arange(mc if e.is_m_closed else mc - 1)
            ni = np.arange(nc if e.is_n_closed else nc - 1)
            i, j = (g.ravel() for g in np.meshgrid(mi, ni, indexing="ij"))
            q = np.column_stack([i * nc + j, ((i + 1) % mc) * nc + j, ((i + 1) % mc) * nc + (j + 1) % nc,
                                 i * nc + (j + 1) % nc])
            faces_from(pts, q.tolist())
        elif kind == "POLYLINE":
            pts = [tuple(p) for p in e.points_in_wcs()] if hasattr(e, "points_in_wcs") else \
                [tuple(p) for p in e.points()]
            segments(pts, closed=e.is_closed)
        elif kind == "LWPOLYLINE":
            segments([tuple(p) for p in e.vertices_in_wcs()], closed=e.closed)
        elif kind == "LINE":
            segments([tuple(e.dxf.start), tuple(e.dxf.end)])
    if not parts:
        raise FileFormatError(path, "contains no MESH, polyface or polygon-mesh POLYLINE, 3DFACE or line entity "
                                    "in model space; export the mesh as a polyface mesh or 3D faces")
    return parts.mesh_file(path, unit, declared, "dxf", validate)


def write_dxf(path, mesh, vertices=None) -> Path:
    """Write a DXF drawing (R2010, ``$INSUNITS`` metres) with ``ezdxf``: one ``MESH`` entity holding every polygon
    face as it is (n-gons survive) and a ``LINE`` per line edge. Coordinates are written with full precision."""
    path = Path(path)
    try:
        import ezdxf
    except ImportError:
        raise _missing("ezdxf", path, "DXF files", reading=False) from None
    v, off, idx, lines = _coerce(mesh, vertices)
    doc = ezdxf.new("R2010")
    doc.units = 6
    msp = doc.modelspace()
    if len(off) > 1:
        ent = msp.add_mesh()
        with ent.edit_data() as d:
            d.vertices = [tuple(p) for p in v.tolist()]
            d.faces = [idx[off[t]:off[t + 1]].tolist() for t in range(len(off) - 1)]
    for a, b in lines.tolist():
        msp.add_line(tuple(v[a]), tuple(v[b]))
    return _atomic_via_tmp(path, lambda t: doc.saveas(str(t)))


# ====================================================================================================== dispatch
def read_mesh_file(path, units: str | None = None, validate: bool = True, up: str | None = None) -> MeshFile:
    """Read a mesh in any supported format (by suffix, case-insensitive); see the module table.

    Parameters
    ----------
    path : str or os.PathLike
    units : {"mm", "cm", "m"} or None
        Unit of the file's lengths; None: the file's declared unit (3dm, DXF), else metres.
    validate : bool
        Run :meth:`PolygonMesh.validate` (raises :class:`MeshError` naming the file and the offender).
    up : {"z", "y"} or None
        The file's up axis (``--up``). ``"y"``: a y-up file (Blender's, Maya's and glTF's default, Rhino's OBJ
        export with "Map Rhino Z to OBJ Y") turned z up by the proper rotation ``(x, y, z) -> (x, -z, y)``. None:
        z up (CONTRACT.md), with a :class:`FormfindWarning` where the mesh's boundary lies in a vertical plane
        ``y = const`` (how a y-up vault on the ground reads z up). Not for ``.sss``, whose format fixes its frame.

    Returns
    -------
    MeshFile

    Raises
    ------
    OptionError
        ``units`` not one of mm, cm, m.
    FileFormatError
        Missing file, unknown suffix, malformed content, or the optional library for the format not installed
        (the message names ``pip install "formfind[formats]"``).
    MeshError
        A well-formed file whose mesh is invalid.
    """
    units = _check_units(units)
    if up is not None and up not in UP_AXES:
        raise OptionError(f"up={up!r} is not an up axis; use --up z (CONTRACT.md's frame) or --up y (a y-up file)")
    if up is not None and Path(path).suffix.lower() == ".sss":
        raise OptionError(f"--up {up}: {path} is a .sss file, whose format fixes its frame (read z up already): "
                          f"drop --up")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        read = _read_by_suffix(path, units, validate)
        if up == "y":
            v = read.mesh.vertices
            read = replace(read, mesh=read.mesh.with_vertices(np.column_stack([v[:, 0], -v[:, 2], v[:, 1]])))
        elif up is None:
            _warn_of_a_vertical_boundary(path, read)
        _warn_of_an_unlikely_span(path, read)
    notes = list(read.mesh.validation_warnings)
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        text = str(w.message)
        if issubclass(w.category, FormfindWarning) and not any(note in text for note in notes):
            notes.append(text)      # a unit other than the file declares, a plan too large for its unit, ...
    # like the validation's own notes, the warnings of reading travel with the mesh into every result
    # (result.json, report.html; a sweep's variants), not only to this process's stderr
    object.__setattr__(read.mesh, "validation_warnings", tuple(notes))
    return read


#: A plan extent (m) beyond every masonry or concrete shell built (the longest spans are about 220 m): a mesh file
#: that spans more after its unit is applied was most likely drawn in mm or cm and read in m.
LARGEST_LIKELY_SPAN = 300.0
#: A plan extent (m) below any shell or model worth form-finding: a mesh file read in mm or cm that spans less was
#: most likely drawn in m (or cm) and read with too small a ``--units`` (a 10 m vault read in mm is 1 cm across).
SMALLEST_LIKELY_SPAN = 0.1


def _warn_of_a_vertical_boundary(path, read: MeshFile) -> None:
    """A :class:`FormfindWarning` where a boundary loop of a mesh with faces lies in a vertical plane ``y = const``
    and spans it (a y-up vault's ground read z up: the vault stands on its side and would be solved so; a y-up
    dome with an oculus has its ground loop there, the oculus above)."""
    mesh = read.mesh
    diagonal = mesh.bbox_diagonal
    if not mesh.n_faces or mesh.n_vertices < 4 or diagonal <= 0:
        return
    for loop in mesh.boundary_loops:
        rim = mesh.vertices[loop]
        extent = np.ptp(rim, axis=0)
        if len(loop) >= 3 and extent[1] <= 1e-9 * diagonal and min(extent[0], extent[2]) > 0.1 * diagonal:
            break
    else:
        return
    warnings.warn(f"{path}: a boundary of the mesh lies in the vertical plane y = {float(rim[0, 1]):.6g} m, as a "
                  f"y-up file's ground does read z up (CONTRACT.md): if it was exported y up (Blender, Maya, glTF; "
                  f"Rhino's 'Map Z to Y'), give --up y (Python: up=\"y\"); --up z keeps it as it is",
                  FormfindWarning, stacklevel=3)


def _warn_of_an_unlikely_span(path, read: MeshFile) -> None:
    """A :class:`FormfindWarning` where the mesh's plan extent exceeds :data:`LARGEST_LIKELY_SPAN` (a 10 m
    vault exported in mm solved silently as a 10 km one, with 1e6 times its load), or, read in mm or cm, is below
    :data:`SMALLEST_LIKELY_SPAN` (a metre file read with ``--units mm``: a 10 m vault as 1 cm, 1e-6 times its
    load). The warning says what each other unit on that side gives. A file read in m is never warned of as too
    small: a small model drawn in m is read as it is."""
    low, high = read.mesh.bounding_box
    span = float((high - low)[:2].max())
    scale = _io.UNITS[read.units]
    if span > LARGEST_LIKELY_SPAN:
        others, verdict = [u for u in ("cm", "mm") if _io.UNITS[u] < scale], "more than any shell built"
    elif 0 < span < SMALLEST_LIKELY_SPAN and read.units in ("cm", "mm"):
        others = [u for u in ("m", "cm") if _io.UNITS[u] > scale]
        verdict = f"less than {SMALLEST_LIKELY_SPAN * 100:g} cm, smaller than any shell or model"
    else:
        return
    hint = "".join(f"; read in {u} it spans {span * _io.UNITS[u] / scale:.4g} m: give --units {u}"
                   for u in others)
    warnings.warn(f"{path}: the mesh spans {span:.4g} m in plan read in {read.units}, {verdict}{hint}",
                  FormfindWarning, stacklevel=3)


def _read_by_suffix(path, units: str | None, validate: bool) -> MeshFile:
    """:func:`read_mesh_file` without its checks: the reader of the file's suffix."""
    suffix = Path(path).suffix.lower()
    if suffix in _OWN:
        unit = units or "m"
        if suffix == ".sss":
            s = _io.read_sss(path, units=unit, validate=validate)
            loads = np.asarray(s.loads, dtype=np.float64)
            return MeshFile(mesh=s.mesh, format="sss", units=unit, supports=s.supports,
                            loads=None if np.isnan(loads).all() else loads, extra={"flat": s.flat})
        return MeshFile(mesh=_io.read_mesh(path, units=unit, validate=validate), format=suffix[1:], units=unit)
    if suffix == ".json":
        return read_compas_json(path, units=units, validate=validate)
    if suffix == ".3dm":
        return read_3dm(path, units=units, validate=validate)
    if suffix == ".dxf":
        return read_dxf(path, units=units, validate=validate)
    p = _exists(path)
    if suffix in _VTK:
        return _read_vtk(p, units, validate)
    if suffix == ".stl":
        return _read_meshio(p, units, validate)
    try:
        import meshio
        known = suffix in meshio.extension_to_filetypes
    except ImportError:
        known = False
    if not known:
        raise FileFormatError(path, f"unknown mesh file suffix {suffix or '(none)'!r}; supported: "
                                    f"{', '.join(READ_SUFFIXES)} and the formats of meshio")
    return _read_meshio(p, units, validate)


def read_any(path, units: str | None = None, validate: bool = True) -> PolygonMesh:
    """Read a polygon mesh in any supported format; the mesh of :func:`read_mesh_file`.

    Parameters
    ----------
    path : str or os.PathLike
    units : {"mm", "cm", "m"} or None
        Unit of the file's lengths (coordinates are multiplied by 1e-3, 1e-2 or 1 once); None: the unit the file
        declares (Rhino, DXF), else metres.
    validate : bool

    Returns
    -------
    PolygonMesh
        Vertices ``(n, 3)`` float64 (m), faces in file order, line edges ``(l, 2)``.
    """
    return read_mesh_file(path, units=units, validate=validate).mesh


def write_any(path, mesh, vertices=None) -> Path:
    """Write a mesh atomically in the format of the suffix (see :data:`WRITE_SUFFIXES`).

    Parameters
    ----------
    path : str or os.PathLike
    mesh : PolygonMesh or (vertices, faces[, lines])
    vertices : (n, 3) array_like, optional
        Positions (m) to write instead of the mesh's own (e.g. a result's, with the input's faces).

    Returns
    -------
    pathlib.Path

    Notes
    -----
    ``.obj/.off/.ply``: :mod:`formfind.io` (exact, polygons and lines). ``.stl``: ASCII through meshio, faces
    fan-triangulated (exact only for convex faces), line edges and unreferenced vertices dropped.
    ``.vtp/.vtk``: VTK polydata (polygons, lines), ``.vtu``: an unstructured grid (triangle, quad, polygon and
    line cells), binary, float64. ``.json``: a COMPAS 2 mesh (:func:`compas_mesh_data`; no line edges).
    ``.3dm``: :func:`write_3dm`. ``.dxf``: :func:`write_dxf`.

    Raises
    ------
    OptionError
        Unknown suffix, or the library for the format is not installed (naming the pip extra).
    MeshError
        Vertices of the wrong shape or non-finite.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in (".obj", ".off", ".ply"):
        return _io.write_mesh(path, mesh, vertices=vertices)
    if suffix not in WRITE_SUFFIXES:
        raise OptionError(f"cannot write {path}: unknown mesh suffix {suffix or '(none)'!r}; use one of "
                          f"{', '.join(WRITE_SUFFIXES)}")
    if suffix == ".3dm":
        return write_3dm(path, mesh, vertices)
    if suffix == ".dxf":
        return write_dxf(path, mesh, vertices)
    v, off, idx, lines = _coerce(mesh, vertices)
    n = len(v)
    for name, a in (("face", idx), ("line", lines.ravel())):
        if a.size and (a.min() < 0 or a.max() >= n):
            raise MeshError(f"a {name} refers to a vertex out of range 0..{n - 1}; nothing was written")
    if suffix == ".stl":
        return _write_stl(path, v, off, idx, lines)
    if suffix in _VTK:
        return _write_vtk(path, v, off, idx, lines)
    doc = compas_mesh_data(mesh if isinstance(mesh, PolygonMesh) else (v, [idx[off[t]:off[t + 1]] for t in
                                                                          range(len(off) - 1)]), vertices)
    return _io.atomic_write_text(path, json.dumps(doc) + "\n")

