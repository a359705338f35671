"""Reading and writing polygon meshes (OBJ, OFF, PLY, ``.sss``) and atomic file output.

Conventions (see CONTRACT.md):

* every reader returns a :class:`~formfind.mesh.PolygonMesh` with vertices ``(n, 3)`` float64 in metres, z up,
  faces of any degree as offsets + indices (never triangulated), indices 0-based (1-based only inside OBJ);
  vertex order and face order are the file's order, so indices are stable through a round trip;
* ``units`` (``"mm"``, ``"cm"`` or ``"m"``) multiplies the coordinates once, on reading, by 1e-3, 1e-2 or 1;
* writers write floats with :func:`repr` (the shortest string that reads back to the same double, at most
  17 significant digits), so a file read back gives bit-identical coordinates; every file is written atomically
  (a temporary file in the same directory, then :func:`os.replace`);
* every malformed input raises :class:`~formfind.errors.FileFormatError` naming the file and, where known, the
  line (binary PLY: the byte offset), or :class:`~formfind.errors.MeshError` (prefixed with the file name) when
  the parsed mesh fails :meth:`PolygonMesh.validate`.

Output folders: :func:`atomic_output_dir` builds a folder next to its destination and renames it into place
when complete, so the destination is always the whole previous result, the whole new result, or absent.
"""
from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import struct
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from . import __version__
from .errors import FileFormatError, MeshError, OptionError
from .mesh import PolygonMesh, faces_to_offsets

__all__ = [
    "read_mesh",
    "write_mesh",
    "read_obj",
    "read_off",
    "read_ply",
    "write_obj",
    "write_off",
    "write_ply",
    "read_sss",
    "SSSNetwork",
    "atomic_write_text",
    "atomic_write_bytes",
    "atomic_output_dir",
    "UNITS",
    "MESH_SUFFIXES",
]

#: Length units accepted by ``units=`` / ``--units`` and their factor to metres.
UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}

#: Suffixes understood by :func:`read_mesh` (case-insensitive).
MESH_SUFFIXES = (".obj", ".off", ".ply", ".sss")

# Indices beyond this cannot be vertex indices of any mesh that fits in memory; rejecting them early keeps the
# int64 arithmetic below free of overflow.
_MAX_INDEX = 2 ** 53


# ====================================================================================================== atomic

def _tmp_sibling(path: Path, kind: str) -> Path:
    return path.parent / f".{path.name}.{kind}-{secrets.token_hex(6)}"


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically: a temporary file in the same directory, then :func:`os.replace`.

    Readers of ``path`` see either the previous content or the whole new content, never a partial file. The file
    gets the ordinary permissions (``0o666`` less the umask). On any error (including ``KeyboardInterrupt``) the
    temporary file is removed and the error re-raised; ``path`` is untouched.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file; its directory must exist.
    data : bytes

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    while True:
        tmp = _tmp_sibling(path, "tmp")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
        except FileExistsError:  # pragma: no cover - 48 random bits
            continue
        break
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8, ``\\n`` line ends as given) to ``path`` atomically; see :func:`atomic_write_bytes`.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "a.txt"
    >>> _ = atomic_write_text(p, "hello\\n")
    >>> p.read_text()
    'hello\\n'
    """
    return atomic_write_bytes(path, text.encode("utf-8"))


#: The main file of the folders the commands other than solve / perfect write (a result folder reader may be
#: pointed at one), and the command that writes it.
OTHER_FOLDERS = (("param.json", "param"), ("assess.json", "assess"), ("comparison.json", "compare"),
                 ("sweep.json", "sweep"), ("bench.json", "bench"), ("repair.json", "repair"))
#: The files that mark a folder as formfind's own output (a result folder's result.json, or one of
#: :data:`OTHER_FOLDERS`): only such a folder, or an empty one, is replaced whole by a new result.
OUTPUT_MARKERS = ("result.json", *(name for name, _ in OTHER_FOLDERS))


def check_output_dir(outdir, option: str = "-o/--out OUTDIR", replaces: bool = True) -> Path:
    """Refuse, before any work, an output folder that could not be written: ``outdir`` exists and is not a
    directory, a part of its path is a file (``-o results.csv/run``), or its nearest existing folder is not
    writable; and a folder formfind did not write: a non-empty one that holds none of :data:`OUTPUT_MARKERS`
    (``-o ~/project`` deleted the input mesh and everything beside it) and, with ``replaces`` (every command
    but ``sweep``, which adds to its folder), the current folder or one holding it (``-o .``). Returns
    ``Path(outdir)``; creates nothing.

    Raises
    ------
    OptionError
        Naming the offending path and ``option`` (the fix: another folder, or remove the file).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> base = pathlib.Path(tempfile.mkdtemp())
    >>> check_output_dir(base / "new" / "run") == base / "new" / "run"
    True
    >>> _ = (base / "a.txt").write_text("x")
    >>> check_output_dir(base / "a.txt" / "run")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    formfind.errors.OptionError: output folder ... cannot be made: ....txt is a file, not a folder; choose ...
    """
    outdir = check_writable_dir(outdir, option)
    if outdir.is_dir():
        _refuse_a_foreign_folder(outdir, option, replaces)
    return outdir


#: Suffixes of the files formfind reads or writes: an output folder not yet made whose name ends in one of them
#: (``-o vault.obj``) is taken for the file the user meant to get, and refused (:func:`check_writable_dir`).
FILE_SUFFIXES = (".obj", ".off", ".ply", ".stl", ".sss", ".vtk", ".vtu", ".vtp", ".json", ".3dm", ".dxf", ".csv",
                 ".png", ".svg", ".html", ".npz", ".md", ".toml")


def check_writable_dir(outdir, option: str = "-o/--out OUTDIR") -> Path:
    """The first half of :func:`check_output_dir`, for a folder that files are added to by name (``formfind
    schema --write DIR``), where other files beside them are fine: refuse ``outdir`` when it exists and is not a
    directory, a part of its path is a file, its nearest existing folder is not writable, or it does not exist yet
    and its name ends in a file's suffix (:data:`FILE_SUFFIXES`: ``-o vault.obj`` made a folder ``vault.obj``
    holding ``network.obj``). Returns ``Path(outdir)``; creates nothing.

    Raises
    ------
    OptionError
        Naming the offending path and ``option``.
    """
    outdir = Path(outdir)
    if outdir.exists() and not outdir.is_dir():
        raise OptionError(f"output folder {outdir} exists and is not a directory; choose another {option} "
                          f"or remove that file")
    if not outdir.exists() and outdir.suffix.lower() in FILE_SUFFIXES:
        raise OptionError(f"output folder {outdir} is named as a {outdir.suffix} file, but {option} names a folder, "
                          f"which the files are written into: give a folder such as "
                          f"{outdir.with_suffix('')}")
    existing = outdir.absolute().parent
    while not os.path.lexists(existing) and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise OptionError(f"output folder {outdir} cannot be made: {existing} is a file, not a folder; choose "
                          f"another {option}")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OptionError(f"output folder {outdir} cannot be made: no permission to write in {existing}; choose "
                          f"another {option}")
    return outdir


def _refuse_a_foreign_folder(outdir: Path, option: str, replaces: bool) -> None:
    """:func:`check_output_dir`'s guard: an existing folder is written to only when formfind wrote it (one of
    :data:`OUTPUT_MARKERS`) or it is empty; with ``replaces`` (the result replaces it whole), never when it is
    (or holds) the current folder."""
    target = outdir.resolve()
    if replaces:
        here = Path.cwd().resolve()
        if target == here or target in here.parents:
            raise OptionError(f"output folder {outdir} is the current folder or holds it, and a result replaces "
                              f"its folder whole; choose a new folder below it ({option})")
    if any((target / name).is_file() for name in OUTPUT_MARKERS):
        return
    with os.scandir(target) as entries:
        names = sorted(entry.name for entry in entries)
    if names:
        fate = ("a result replaces its folder whole, so they would be deleted" if replaces else
                "a sweep writes its table, plots and variants there, over files of the same names")
        what = "1 entry" if len(names) == 1 else f"{len(names)} entries"
        raise OptionError(f"output folder {outdir} holds {what} that formfind did not write (first: {names[0]}; "
                          f"no result.json or other formfind record), and {fate}; choose a new or empty folder "
                          f"({option})")


@contextlib.contextmanager
def atomic_output_dir(outdir) -> Iterator[Path]:
    """Build an output folder in a temporary sibling and move it into place only when complete.

    Yields a new, empty directory ``.<name>.tmp-<random>`` next to ``outdir``. On normal exit of the ``with``
    block an existing ``outdir`` is renamed aside, the temporary directory is renamed to ``outdir`` and the old
    one deleted; on any exception (including ``KeyboardInterrupt``) the temporary directory is deleted, the
    previous ``outdir`` is left as it was, and the exception re-raised. So ``outdir`` is always the whole
    previous result, the whole new result, or (only between two renames) absent.

    Parameters
    ----------
    outdir : str or os.PathLike
        Destination folder. Its parent is created if needed. If it exists it must be a directory.

    Raises
    ------
    OptionError
        If ``outdir`` could not be written (:func:`check_output_dir`), or its temporary sibling could not be made
        (a read-only or virtual file system), naming ``outdir``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "result"
    >>> with atomic_output_dir(out) as tmp:
    ...     _ = (tmp / "result.json").write_text("{}")
    >>> sorted(p.name for p in out.iterdir())
    ['result.json']
    """
    outdir = check_output_dir(outdir)
    try:
        outdir.parent.mkdir(parents=True, exist_ok=True)
        while True:
            tmp = _tmp_sibling(outdir, "tmp")
            try:
                os.mkdir(tmp, 0o777)
            except FileExistsError:  # pragma: no cover
                continue
            break
    except OSError as exc:
        # a place check_output_dir cannot foresee (a read-only or virtual file system: -o /proc/x): the error
        # named the temporary sibling ("/proc/.x.tmp-39ea...: no such file"), which the user never gave
        raise OptionError(f"output folder {outdir} cannot be made: {exc.strerror or exc}; choose another "
                          f"-o/--out OUTDIR") from None
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    try:
        if os.path.lexists(outdir):
            old = _tmp_sibling(outdir, "old")
            os.rename(outdir, old)
        try:
            os.rename(tmp, outdir)
        except BaseException:
            if old is not None and not os.path.lexists(outdir):
                with contextlib.suppress(OSError):
                    os.rename(old, outdir)
                    old = None
            raise
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        if old is not None and os.path.lexists(old):
            if os.path.islink(old) or not os.path.isdir(old):
                with contextlib.suppress(OSError):
                    os.unlink(old)
            else:
                shutil.rmtree(old, ignore_errors=True)


# ====================================================================================================== helpers

def _unit_scale(units) -> float:
    if not isinstance(units, str) or units not in UNITS:
        raise OptionError(f"units={units!r} is not a known length unit; use --units mm, cm or m")
    return UNITS[units]


def _read_bytes(path) -> tuple[Path, bytes]:
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise FileFormatError(path, "no such file; check the path") from None
    except IsADirectoryError:
        raise FileFormatError(path, "is a directory, not a mesh file; give the file inside it") from None
    except OSError as exc:
        raise FileFormatError(path, f"cannot be read ({exc.strerror or exc}); check the path and permissions") \
            from None
    if not data.strip():
        raise FileFormatError(path, "the file is empty; give a file that contains a mesh")
    return path, data


def _decode(path: Path, data: bytes, what: str, first_line: int = 1) -> str:
    """Decode UTF-8 text; binary garbage (invalid UTF-8, NUL bytes) is a FileFormatError naming the line."""
    nul = data.find(b"\x00")
    if nul >= 0:
        line = first_line + data.count(b"\n", 0, nul)
        raise FileFormatError(path, f"contains a NUL byte: this is binary data, not {what} text; check the file "
                                    f"(truncated download, wrong suffix or a binary format)", line=line)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = first_line + data.count(b"\n", 0, exc.start)
        raise FileFormatError(path, f"byte 0x{data[exc.start]:02x} is not UTF-8: this is binary data, not {what} "
                                    f"text; check the file (wrong suffix or a binary format)", line=line) from None
    if text.startswith("\ufeff"):
        text = text[1:]
    return text


def _lines(text: str) -> list[str]:
    """Split on ``\\n`` only, so that line numbers agree with editors (``\\r`` goes with the whitespace)."""
    return text.split("\n")


def _to_float(path: Path, tokens: list, linenos, what: str) -> np.ndarray:
    """Convert a flat list of numeric strings to float64 (vectorised); a bad token is named with its line."""
    arr = None
    try:
        arr = np.array(tokens, dtype=np.float64) if tokens else np.zeros(0)
    except (ValueError, OverflowError):
        pass
    if arr is not None:
        bad = ~np.isfinite(arr)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise FileFormatError(path, f"{what} {tokens[k]!r} is not a finite number; fix the value",
                                  line=int(linenos[k]))
        return arr
    for k, tok in enumerate(tokens):
        try:
            float(tok)
        except ValueError:
            raise FileFormatError(path, f"{what} {tok!r} is not a number; write decimal numbers such as 1.25 or "
                                        f"-3e-2", line=int(linenos[k])) from None
    raise FileFormatError(path, f"cannot convert the {what}s to numbers; check the file")  # pragma: no cover


def _to_int(path: Path, tokens: list, linenos, what: str, hint: str) -> np.ndarray:
    """Convert a flat list of integer strings to int64 (vectorised); a bad token is named with its line."""
    if not tokens:
        return np.zeros(0, dtype=np.int64)
    arr = None
    try:
        arr = np.array(tokens, dtype=np.int64)
    except (ValueError, OverflowError):
        pass
    if arr is None:
        for k, tok in enumerate(tokens):
            try:
                int(tok)
            except ValueError:
                raise FileFormatError(path, f"{what} {tok!r} is not an integer; {hint}", line=int(linenos[k])) \
                    from None
        for k, tok in enumerate(tokens):  # an integer too large for int64
            if abs(int(tok)) > _MAX_INDEX:
                raise FileFormatError(path, f"{what} {tok} is far out of range; {hint}", line=int(linenos[k]))
        raise FileFormatError(path, f"cannot convert the {what}s to integers; {hint}")  # pragma: no cover
    big = np.abs(arr) > _MAX_INDEX
    if big.any():
        k = int(np.flatnonzero(big)[0])
        raise FileFormatError(path, f"{what} {tokens[k]} is far out of range; {hint}", line=int(linenos[k]))
    return arr


def _check_range(path: Path, idx: np.ndarray, corner_lines: np.ndarray, n: int, what: str, base: int = 0):
    bad = (idx < 0) | (idx >= n)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        shown = int(idx[k]) + base
        rng = f"{base}..{n - 1 + base}" if n else "none (the file has no vertices)"
        raise FileFormatError(path, f"{what} refers to vertex {shown}, out of range {rng}; fix the index "
                                    f"(the file has {n} vertices)", line=int(corner_lines[k]))


def _check_degrees(path: Path, degrees: np.ndarray, face_lines: np.ndarray, what: str = "face"):
    small = degrees < 3
    if small.any():
        t = int(np.flatnonzero(small)[0])
        raise FileFormatError(path, f"{what} has {int(degrees[t])} vertices; a face needs at least three (use a line "
                                    f"record for an edge)", line=int(face_lines[t]))


def _build(path: Path, vertices: np.ndarray, offsets: np.ndarray, indices: np.ndarray, lines: np.ndarray,
           validate: bool) -> PolygonMesh:
    mesh = PolygonMesh(vertices, offsets, indices, lines)
    if validate:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                mesh = mesh.validate()
            except MeshError as exc:
                raise MeshError(f"{path}: {exc}") from None
        for w in caught:  # re-emit, naming the file, at the caller of the public reader
            warnings.warn(f"{path}: {w.message}", w.category, stacklevel=4)
    return mesh


def _no_vertices(path: Path, what: str):
    raise FileFormatError(path, f"contains no {what}; give a mesh file with vertices and faces")


# ====================================================================================================== OBJ

_OBJ_IGNORED = {"vt", "vn", "vp", "o", "g", "s", "usemtl", "mtllib", "p", "cstype", "deg", "bmat", "step", "curv",
                "curv2", "surf", "parm", "trim", "hole", "scrv", "sp", "end", "con", "mg", "bevel", "c_interp",
                "d_interp", "lod", "maplib", "usemap", "shadow_obj", "trace_obj", "ctech", "stech"}


def read_obj(path, units: str = "m", validate: bool = True) -> PolygonMesh:
    """Read a Wavefront OBJ file: ``v`` vertices, polygon ``f`` faces of any degree and ``l`` polylines.

    Face and line corners may be written ``v``, ``v/vt``, ``v//vn`` or ``v/vt/vn``; only the vertex index is
    used. Indices are 1-based; negative indices are relative to the vertices read so far (``-1`` = the last).
    A polyline ``l a b c`` gives the face-less edges a-b and b-c; line edges that repeat a face edge or an
    earlier line edge add nothing and are dropped (exporters often write every edge as ``l``). Comments
    (``#``), ``vt``/``vn``, groups, objects, materials, smoothing groups and free-form records are ignored;
    lines ending in ``\\`` continue.
    Only the first three coordinates of a ``v`` record are used (``w`` or vertex colours are ignored).

    Parameters
    ----------
    path : str or os.PathLike
    units : {"m", "cm", "mm"}
        Length unit of the file; coordinates are multiplied by 1, 1e-2 or 1e-3.
    validate : bool
        Run :meth:`PolygonMesh.validate` on the result (raises :class:`MeshError`).

    Returns
    -------
    PolygonMesh
        ``vertices`` ``(n, 3)`` float64 (m), the faces in file order, ``lines`` ``(l, 2)`` int64.
    """
    scale = _unit_scale(units)
    path, data = _read_bytes(path)
    text = _decode(path, data, "OBJ")
    v_tok: list[str] = []
    v_line: list[int] = []
    f_tok: list[str] = []
    f_deg: list[int] = []
    f_nv: list[int] = []
    f_line: list[int] = []
    l_tok: list[str] = []
    l_deg: list[int] = []
    l_nv: list[int] = []
    l_line: list[int] = []
    nv = 0
    pending = ""
    pending_line = 0
    for lineno, raw in enumerate(_lines(text), start=1):
        line = raw.split("#", 1)[0].rstrip()
        if pending:
            line = pending + " " + line
        if line.endswith("\\"):
            if not pending:
                pending_line = lineno
            pending = line[:-1]
            continue
        at = pending_line if pending else lineno
        pending = ""
        toks = line.split()
        if not toks:
            continue
        key = toks[0]
        if key == "v":
            if len(toks) < 4:
                raise FileFormatError(path, f"vertex record has {len(toks) - 1} coordinates; write 'v x y z'",
                                      line=at)
            v_tok.extend(toks[1:4])
            v_line.append(at)
            nv += 1
        elif key == "f" or key == "l":
            corners = [t.split("/", 1)[0] for t in toks[1:]]
            if key == "f":
                if len(corners) < 3:
                    raise FileFormatError(path, f"face record has {len(corners)} vertices; a face needs at least "
                                                f"three (use an 'l' record for an edge)", line=at)
                f_tok.extend(corners)
                f_deg.append(len(corners))
                f_nv.append(nv)
                f_line.append(at)
            else:
                if len(corners) < 2:
                    raise FileFormatError(path, f"line record has {len(corners)} vertex; an 'l' record needs at "
                                                f"least two vertices", line=at)
                l_tok.extend(corners)
                l_deg.append(len(corners))
                l_nv.append(nv)
                l_line.append(at)
        elif key in _OBJ_IGNORED:
            continue
        else:
            # Unknown statements are skipped, as every OBJ reader does, but a non-text-looking keyword hints at a
            # wrong file type.
            if not key.isascii() or not key.replace("_", "").isalnum():
                raise FileFormatError(path, f"unknown record {key[:20]!r}; this does not look like an OBJ file "
                                            f"(expected v, f, l, vt, vn, o, g, s, usemtl, # ...)", line=at)
    if pending:
        raise FileFormatError(path, "the file ends in a continued line (trailing '\\'); complete the record",
                              line=pending_line)
    if nv == 0:
        _no_vertices(path, "vertex records ('v x y z')")
    vertices = _to_float(path, v_tok, np.repeat(v_line, 3), "coordinate").reshape(-1, 3) * scale

    def corners_to_index(toks, degs, nvs, lines_, what):
        degs = np.asarray(degs, dtype=np.int64)
        corner_line = np.repeat(np.asarray(lines_, dtype=np.int64), degs)
        raw_idx = _to_int(path, toks, corner_line, f"{what} vertex index",
                          "OBJ indices are integers, 1-based (or negative, relative to the last vertex)")
        if raw_idx.size and np.any(raw_idx == 0):
            k = int(np.flatnonzero(raw_idx == 0)[0])
            raise FileFormatError(path, f"{what} vertex index 0 is invalid: OBJ indices are 1-based (1 is the first "
                                        f"vertex, -1 the last one read so far)", line=int(corner_line[k]))
        nv_at = np.repeat(np.asarray(nvs, dtype=np.int64), degs)
        idx = np.where(raw_idx > 0, raw_idx - 1, nv_at + raw_idx)
        rel = raw_idx < 0
        bad_rel = rel & (idx < 0)
        if bad_rel.any():
            k = int(np.flatnonzero(bad_rel)[0])
            raise FileFormatError(path, f"relative {what} vertex index {int(raw_idx[k])} reaches before the first "
                                        f"vertex (only {int(nv_at[k])} vertices precede it); fix the index",
                                  line=int(corner_line[k]))
        _check_range(path, idx, corner_line, nv, f"{what} record", base=1)
        return degs, idx

    degs, idx = corners_to_index(f_tok, f_deg, f_nv, f_line, "face")
    offsets = np.zeros(len(degs) + 1, dtype=np.int64)
    np.cumsum(degs, out=offsets[1:])
    ldegs, lidx = corners_to_index(l_tok, l_deg, l_nv, l_line, "line")
    if lidx.size:
        # edges a-b, b-c of each polyline: consecutive corners except across polyline ends
        starts = np.zeros(len(ldegs) + 1, dtype=np.int64)
        np.cumsum(ldegs, out=starts[1:])
        keep = np.ones(lidx.size - 1, dtype=bool)
        keep[starts[1:-1] - 1] = False
        lines = np.column_stack([lidx[:-1][keep], lidx[1:][keep]])
        same = lines[:, 0] == lines[:, 1]
        if same.any():
            r = int(np.flatnonzero(same)[0])
            seg_line = np.repeat(np.asarray(l_line, dtype=np.int64), ldegs)[:-1][keep]
            raise FileFormatError(path, f"line record joins vertex {int(lines[r, 0]) + 1} to itself; remove the "
                                        f"repeated index", line=int(seg_line[r]))
        lines = _extra_edges(offsets, idx, lines, path)
    else:
        lines = np.zeros((0, 2), dtype=np.int64)
    if offsets[-1] == 0 and len(lines) == 0 and validate:
        raise FileFormatError(path, "contains vertices but no 'f' faces or 'l' lines; give the faces of the mesh")
    return _build(path, vertices, offsets, idx, lines, validate)


# ====================================================================================================== OFF

def read_off(path, units: str = "m", validate: bool = True) -> PolygonMesh:
    """Read an ASCII OFF file (``OFF``, also ``COFF``/``NOFF``/``CNOFF``/``STOFF`` headers), polygons of any degree.

    Layout: the header keyword (the counts may follow on the same line), then ``nv nf ne``, ``nv`` vertex lines
    ``x y z [extra]`` and ``nf`` face lines ``k i1 ... ik [colour]`` (0-based). ``#`` starts a comment. Extra
    per-vertex (normal, colour, texture) and per-face (colour) values are ignored. A face with ``k = 2`` is read
    as a face-less line edge (:func:`write_off` writes line edges that way); one that repeats a face edge or an
    earlier line edge is dropped. ``ne`` is ignored.

    Parameters
    ----------
    path : str or os.PathLike
    units : {"m", "cm", "mm"}
    validate : bool

    Returns
    -------
    PolygonMesh
    """
    scale = _unit_scale(units)
    path, data = _read_bytes(path)
    if data.lstrip()[:3] == b"OFF" and b"BINARY" in data.split(b"\n", 1)[0]:
        raise FileFormatError(path, "binary OFF is not supported; convert the file to ASCII OFF, OBJ or PLY",
                              line=1)
    text = _decode(path, data, "OFF")
    records: list[tuple[int, list[str]]] = []
    for lineno, raw in enumerate(_lines(text), start=1):
        toks = raw.split("#", 1)[0].split()
        if toks:
            records.append((lineno, toks))
    if not records:
        raise FileFormatError(path, "contains only comments; give an OFF mesh")
    hline, htoks = records[0]
    key = htoks[0]
    if not key.endswith("OFF") or key.strip("STCN4nOF") != "" or not key.isascii():
        raise FileFormatError(path, f"the first line is {key[:20]!r}, not an OFF header; an OFF file starts with "
                                    f"'OFF' (or COFF/NOFF)", line=hline)
    if "4" in key or "n" in key:
        raise FileFormatError(path, f"{key} (non-3D) OFF files are not supported; give 3D coordinates",
                              line=hline)
    pos = 1
    counts = htoks[1:]
    cline = hline
    if not counts:
        if len(records) < 2:
            raise FileFormatError(path, "the file ends after the header; expected the counts 'nv nf ne'", line=hline)
        cline, counts = records[1]
        pos = 2
    if len(counts) < 2:
        raise FileFormatError(path, f"the counts line has {len(counts)} values; expected 'nv nf ne'", line=cline)
    try:
        nv, nf = int(counts[0]), int(counts[1])
    except ValueError:
        raise FileFormatError(path, f"the counts {' '.join(counts[:3])!r} are not integers; expected 'nv nf ne'",
                              line=cline) from None
    if nv < 0 or nf < 0:
        raise FileFormatError(path, f"negative counts nv={nv} nf={nf} in the header; fix the counts line",
                              line=cline)
    if nv == 0:
        _no_vertices(path, "vertices (nv = 0 in the header)")
    body = records[pos:]
    if len(body) < nv:
        last = body[-1][0] if body else cline
        raise FileFormatError(path, f"the header declares {nv} vertices but the file has only {len(body)} data "
                                    f"lines (truncated file or a wrong vertex count in the header)", line=last)
    vrec = body[:nv]
    short = [r for r in vrec if len(r[1]) < 3]
    if short:
        ln, toks = short[0]
        raise FileFormatError(path, f"vertex line has {len(toks)} values, expected 'x y z' (is the vertex count "
                                    f"{nv} in the header right?)", line=ln)
    vtok = [t for _, toks in vrec for t in toks[:3]]
    vline = np.repeat(np.fromiter((ln for ln, _ in vrec), dtype=np.int64, count=nv), 3)
    vertices = _to_float(path, vtok, vline, "vertex coordinate").reshape(nv, 3) * scale
    frec = body[nv:]
    if len(frec) < nf:
        last = frec[-1][0] if frec else vrec[-1][0]
        raise FileFormatError(path, f"the header declares {nf} faces but only {len(frec)} face lines follow "
                                    f"(truncated file or wrong counts in the header)", line=last)
    if len(frec) > nf:
        raise FileFormatError(path, f"more lines follow the {nf} faces declared in the header; fix the face count "
                                    f"(or the vertex count {nv})", line=frec[nf][0])
    ftok: list[str] = []
    fdeg = np.zeros(nf, dtype=np.int64)
    fline = np.zeros(nf, dtype=np.int64)
    for t, (ln, toks) in enumerate(frec):
        try:
            k = int(toks[0])
        except ValueError:
            raise FileFormatError(path, f"face vertex count {toks[0]!r} is not an integer; a face line is "
                                        f"'k i1 ... ik' (is the vertex count {nv} in the header right?)",
                                  line=ln) from None
        if k < 0 or len(toks) < k + 1:
            raise FileFormatError(path, f"face line declares {k} vertices but has {len(toks) - 1} values; fix the "
                                        f"face", line=ln)
        ftok.extend(toks[1:k + 1])
        fdeg[t] = k
        fline[t] = ln
    corner_line = np.repeat(fline, fdeg)
    idx = _to_int(path, ftok, corner_line, "face vertex index", "OFF indices are 0-based integers")
    _check_range(path, idx, corner_line, nv, "face")
    is_line = fdeg == 2
    if is_line.any():
        face_of_corner = np.repeat(np.arange(nf), fdeg)
        lines = idx[is_line[face_of_corner]].reshape(-1, 2)
        same = lines[:, 0] == lines[:, 1]
        if same.any():
            raise FileFormatError(path, f"2-vertex face (a line edge) joins vertex {int(lines[same][0, 0])} to "
                                        f"itself; remove it", line=int(fline[is_line][same][0]))
        idx = idx[~is_line[face_of_corner]]
        fdeg_f, fline_f = fdeg[~is_line], fline[~is_line]
    else:
        lines = np.zeros((0, 2), dtype=np.int64)
        fdeg_f, fline_f = fdeg, fline
    _check_degrees(path, fdeg_f, fline_f)
    offsets = np.zeros(len(fdeg_f) + 1, dtype=np.int64)
    np.cumsum(fdeg_f, out=offsets[1:])
    lines = _extra_edges(offsets, idx, lines, path)
    return _build(path, vertices, offsets, idx, lines, validate)


# ====================================================================================================== PLY

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


@dataclass
class _PlyProp:
    name: str
    dtype: str                  # numpy kind+size, e.g. "f4"
    count_dtype: str | None     # list properties: type of the count


@dataclass
class _PlyElement:
    name: str
    count: int
    line: int
    props: list


def _parse_ply_header(path: Path, data: bytes):
    """Return (format, elements, data offset, number of header lines)."""
    if not data.startswith(b"ply"):
        raise FileFormatError(path, "does not start with 'ply'; this is not a PLY file", line=1)
    fmt = None
    elements: list[_PlyElement] = []
    pos = 0
    lineno = 0
    while True:
        nl = data.find(b"\n", pos)
        if nl < 0:
            raise FileFormatError(path, "the header has no 'end_header' line (truncated file?)", line=lineno + 1)
        raw = data[pos:nl]
        pos = nl + 1
        lineno += 1
        try:
            line = raw.decode("ascii").strip()
        except UnicodeDecodeError:
            raise FileFormatError(path, "the PLY header contains non-ASCII bytes (truncated or corrupt header?)",
                                  line=lineno) from None
        toks = line.split()
        if not toks:
            continue
        key = toks[0]
        if lineno == 1:
            if line != "ply":
                raise FileFormatError(path, f"the first line is {line[:20]!r}; a PLY file starts with 'ply'", line=1)
            continue
        if key == "end_header":
            break
        if key in ("comment", "obj_info"):
            continue
        if key == "format":
            if len(toks) != 3 or toks[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                raise FileFormatError(path, f"bad format line {line[:60]!r}; expected 'format ascii 1.0' or "
                                            f"'format binary_little_endian 1.0' or binary_big_endian", line=lineno)
            if toks[2] not in ("1.0", "1"):
                raise FileFormatError(path, f"PLY version {toks[2]!r} is not supported; expected 1.0", line=lineno)
            fmt = toks[1]
        elif key == "element":
            if len(toks) != 3:
                raise FileFormatError(path, f"bad element line {line[:60]!r}; expected 'element NAME COUNT'",
                                      line=lineno)
            try:
                count = int(toks[2])
            except ValueError:
                count = -1
            if count < 0:
                raise FileFormatError(path, f"element count {toks[2]!r} is not a non-negative integer",
                                      line=lineno)
            elements.append(_PlyElement(toks[1], count, lineno, []))
        elif key == "property":
            if not elements:
                raise FileFormatError(path, "a property line comes before any element line", line=lineno)
            if len(toks) >= 2 and toks[1] == "list":
                if len(toks) != 5 or toks[2] not in _PLY_TYPES or toks[3] not in _PLY_TYPES:
                    raise FileFormatError(path, f"bad list property {line[:60]!r}; expected 'property list "
                                                f"COUNT_TYPE ITEM_TYPE NAME' with types such as uchar, int, float",
                                          line=lineno)
                ct = _PLY_TYPES[toks[2]]
                if ct[0] == "f":
                    raise FileFormatError(path, f"list count type {toks[2]!r} must be an integer type",
                                          line=lineno)
                elements[-1].props.append(_PlyProp(toks[4], _PLY_TYPES[toks[3]], ct))
            else:
                if len(toks) != 3 or toks[1] not in _PLY_TYPES:
                    raise FileFormatError(path, f"bad property {line[:60]!r}; expected 'property TYPE NAME' with "
                                                f"TYPE one of {', '.join(sorted(_PLY_TYPES))}", line=lineno)
                elements[-1].props.append(_PlyProp(toks[2], _PLY_TYPES[toks[1]], None))
        else:
            raise FileFormatError(path, f"unknown header line {line[:40]!r}; expected format, element, property, "
                                        f"comment or end_header (is 'end_header' missing?)", line=lineno)
    if fmt is None:
        raise FileFormatError(path, "the header has no 'format' line", line=lineno)
    return fmt, elements, pos, lineno


def _ply_roles(path: Path, elements: list[_PlyElement]):
    """Check the vertex/face/edge elements; return their (element, property indices)."""
    by_name = {}
    for el in elements:
        if el.name in by_name:
            raise FileFormatError(path, f"element {el.name!r} is declared twice", line=el.line)
        by_name[el.name] = el
    vert = by_name.get("vertex")
    if vert is None:
        raise FileFormatError(path, "the header declares no 'vertex' element; give 'element vertex N' with "
                                    "x, y, z properties")
    names = [p.name for p in vert.props]
    vxyz = []
    for c in "xyz":
        if c not in names:
            raise FileFormatError(path, f"the vertex element has no {c!r} property; give float or double x, y, z",
                                  line=vert.line)
        p = vert.props[names.index(c)]
        if p.count_dtype is not None:
            raise FileFormatError(path, f"vertex property {c!r} is a list; it must be a float or double scalar",
                                  line=vert.line)
        vxyz.append(names.index(c))
    face = by_name.get("face")
    fidx = None
    if face is not None:
        fnames = [p.name for p in face.props]
        for nm in ("vertex_indices", "vertex_index"):
            if nm in fnames:
                fidx = fnames.index(nm)
                break
        if fidx is None:
            raise FileFormatError(path, "the face element has no 'vertex_indices' (or 'vertex_index') list "
                                        "property", line=face.line)
        p = face.props[fidx]
        if p.count_dtype is None or p.dtype[0] == "f":
            raise FileFormatError(path, f"face property {p.name!r} must be a list of integers, e.g. 'property "
                                        f"list uchar int {p.name}'", line=face.line)
    edge = by_name.get("edge")
    eidx = None
    if edge is not None:
        enames = [p.name for p in edge.props]
        if "vertex1" in enames and "vertex2" in enames:
            eidx = (enames.index("vertex1"), enames.index("vertex2"))
            for k in eidx:
                if edge.props[k].count_dtype is not None or edge.props[k].dtype[0] == "f":
                    raise FileFormatError(path, "edge properties vertex1/vertex2 must be integer scalars",
                                          line=edge.line)
    return vert, vxyz, face, fidx, edge, eidx


def _ply_ascii(path: Path, data: bytes, start: int, hlines: int, elements, roles):
    vert, vxyz, face, fidx, edge, eidx = roles
    text = _decode(path, data[start:], "PLY", first_line=hlines + 1)
    records = []
    for lineno, raw in enumerate(_lines(text), start=hlines + 1):
        toks = raw.split()
        if toks:
            records.append((lineno, toks))
    pos = 0
    out = {}
    for el in elements:
        recs = records[pos:pos + el.count]
        if len(recs) < el.count:
            last = recs[-1][0] if recs else (records[pos - 1][0] if pos else hlines)
            raise FileFormatError(path, f"the header declares {el.count} {el.name} records but the file ends after "
                                        f"{len(recs)} (truncated file or a wrong count in the header)", line=last)
        pos += el.count
        scalar = all(p.count_dtype is None for p in el.props)
        if scalar:
            nprop = len(el.props)
            lens = np.fromiter((len(t) for _, t in recs), dtype=np.int64, count=len(recs))
            bad = np.flatnonzero(lens != nprop)
            if bad.size:
                ln, toks = recs[int(bad[0])]
                raise FileFormatError(path, f"{el.name} record has {len(toks)} values, expected {nprop} (is the "
                                            f"count in the header right?)", line=ln)
            if el is vert or (el is edge and eidx is not None):
                cols = vxyz if el is vert else list(eidx)
                toks = [t[c] for _, t in recs for c in cols]
                lines_ = np.repeat(np.fromiter((ln for ln, _ in recs), dtype=np.int64, count=len(recs)), len(cols))
                if el is vert:
                    out["vertex"] = _to_float(path, toks, lines_, "vertex coordinate").reshape(-1, 3)
                else:
                    out["edge"] = (_to_int(path, toks, lines_, "edge vertex index", "PLY indices are 0-based "
                                           "integers").reshape(-1, 2), lines_[::2])
            continue
        # elements with list properties: walk each line
        want = {}
        if el is vert:
            want = {k: i for i, k in enumerate(vxyz)}
        elif el is face:
            want = {fidx: 0}
        vals: list[str] = []
        vlines: list[int] = []
        degs: list[int] = []
        for ln, toks in recs:
            k = 0
            for pi, p in enumerate(el.props):
                if k >= len(toks):
                    raise FileFormatError(path, f"{el.name} record ends before property {p.name!r} (truncated "
                                                f"line?)", line=ln)
                if p.count_dtype is None:
                    if pi in want:
                        vals.append(toks[k])
                        vlines.append(ln)
                    k += 1
                else:
                    try:
                        m = int(toks[k])
                    except ValueError:
                        raise FileFormatError(path, f"list count {toks[k]!r} of {el.name} property {p.name!r} is "
                                                    f"not an integer", line=ln) from None
                    if m < 0 or k + 1 + m > len(toks):
                        raise FileFormatError(path, f"{el.name} property {p.name!r} declares {m} items but the "
                                                    f"line has {len(toks) - k - 1} values left", line=ln)
                    if pi in want:
                        vals.extend(toks[k + 1:k + 1 + m])
                        vlines.extend([ln] * m)
                        degs.append(m)
                    k += 1 + m
            if k != len(toks):
                raise FileFormatError(path, f"{el.name} record has {len(toks) - k} values more than its properties "
                                            f"(is the count in the header right?)", line=ln)
        if el is vert:
            out["vertex"] = _to_float(path, vals, vlines, "vertex coordinate").reshape(-1, 3)
        elif el is face:
            idx = _to_int(path, vals, vlines, "face vertex index", "PLY indices are 0-based integers")
            out["face"] = (np.asarray(degs, dtype=np.int64), idx, np.asarray(vlines, dtype=np.int64),
                           np.fromiter((ln for ln, _ in recs), dtype=np.int64, count=len(recs)))
    if pos < len(records):
        raise FileFormatError(path, f"more data follows the last element declared in the header "
                                    f"({len(records) - pos} lines); fix the element counts", line=records[pos][0])
    return out


def _ply_binary(path: Path, data: bytes, start: int, fmt: str, elements, roles):
    vert, vxyz, face, fidx, edge, eidx = roles
    end = "<" if fmt == "binary_little_endian" else ">"
    buf = memoryview(data)
    n = len(data)
    pos = start
    out = {}

    def truncated(el, k):
        raise FileFormatError(path, f"binary data ends in {el.name} record {k} of {el.count} (at byte {pos}); "
                                    f"the file is truncated or the header's counts or types are wrong")

    for el in elements:
        if all(p.count_dtype is None for p in el.props):
            dt = np.dtype([(f"p{i}", end + p.dtype) for i, p in enumerate(el.props)])
            size = dt.itemsize * el.count
            if pos + size > n:
                k = (n - pos) // dt.itemsize if dt.itemsize else 0
                truncated(el, k)
            if el is vert or (el is edge and eidx is not None):
                arr = np.frombuffer(data, dtype=dt, count=el.count, offset=pos)
                if el is vert:
                    out["vertex"] = np.column_stack([arr[f"p{i}"].astype(np.float64) for i in vxyz]) \
                        if el.count else np.zeros((0, 3))
                else:
                    e = np.column_stack([arr[f"p{i}"].astype(np.int64) for i in eidx]) if el.count \
                        else np.zeros((0, 2), dtype=np.int64)
                    out["edge"] = (e, None)
            pos += size
            continue
        # fast path: a face element holding only the index list, all faces of the same degree
        if el is face and len(el.props) == 1 and el.count:
            p = el.props[0]
            csz = np.dtype(p.count_dtype).itemsize
            if pos + csz <= n:
                k0 = int(np.frombuffer(data, dtype=end + p.count_dtype, count=1, offset=pos)[0])
                if 0 < k0 and pos + csz + k0 * np.dtype(p.dtype).itemsize <= n:
                    dt = np.dtype([("c", end + p.count_dtype), ("i", end + p.dtype, (k0,))])
                    if pos + dt.itemsize * el.count <= n:
                        arr = np.frombuffer(data, dtype=dt, count=el.count, offset=pos)
                        if np.all(arr["c"] == k0):
                            idx = arr["i"].astype(np.int64).ravel()
                            out["face"] = (np.full(el.count, k0, dtype=np.int64), idx, None, None)
                            pos += dt.itemsize * el.count
                            continue
        # general path: one record at a time
        structs = []
        for p in el.props:
            cst = struct.Struct(end + _struct_code(p.count_dtype)) if p.count_dtype else None
            structs.append((p, cst, struct.Struct(end + _struct_code(p.dtype))))
        vals = []
        degs = []
        want_face = el is face
        want_vert = el is vert
        for k in range(el.count):
            row = {}
            for pi, (p, cst, ist) in enumerate(structs):
                if cst is None:
                    if pos + ist.size > n:
                        truncated(el, k)
                    if want_vert and pi in vxyz:
                        row[pi] = ist.unpack_from(buf, pos)[0]
                    pos += ist.size
                else:
                    if pos + cst.size > n:
                        truncated(el, k)
                    m = cst.unpack_from(buf, pos)[0]
                    pos += cst.size
                    if m < 0:
                        raise FileFormatError(path, f"{el.name} record {k}: list {p.name!r} has a negative count "
                                                    f"{m} (at byte {pos - cst.size}); the file is corrupt")
                    if pos + m * ist.size > n:
                        truncated(el, k)
                    if want_face and pi == fidx:
                        vals.append(np.frombuffer(data, dtype=end + p.dtype, count=m, offset=pos))
                        degs.append(m)
                    pos += m * ist.size
            if want_vert:
                vals.append([row[i] for i in vxyz])
        if want_vert:
            out["vertex"] = np.asarray(vals, dtype=np.float64).reshape(-1, 3)
        elif want_face:
            idx = np.concatenate(vals).astype(np.int64) if vals else np.zeros(0, dtype=np.int64)
            out["face"] = (np.asarray(degs, dtype=np.int64), idx, None, None)
    if data[pos:].strip(b" \t\r\n\x00"):
        raise FileFormatError(path, f"{n - pos} bytes of data follow the last element declared in the header (at "
                                    f"byte {pos}); the header's counts or types do not match the data")
    return out


def _struct_code(dtype: str) -> str:
    return {"i1": "b", "u1": "B", "i2": "h", "u2": "H", "i4": "i", "u4": "I", "f4": "f", "f8": "d"}[dtype]


def read_ply(path, units: str = "m", validate: bool = True) -> PolygonMesh:
    """Read a PLY file (``ascii``, ``binary_little_endian`` or ``binary_big_endian``) with polygon faces.

    Uses the ``vertex`` element's ``x``, ``y``, ``z`` (any numeric type, normally float or double) and the
    ``face`` element's ``vertex_indices`` (or ``vertex_index``) list (any integer count and index types, e.g.
    ``uchar``/``int``). An ``edge`` element with ``vertex1``/``vertex2`` gives face-less line edges (edges that
    are also face edges are dropped). Every other element and property is skipped according to its type. ASCII
    data must hold one record a line, as every writer does.

    Parameters
    ----------
    path : str or os.PathLike
    units : {"m", "cm", "mm"}
    validate : bool

    Returns
    -------
    PolygonMesh

    Notes
    -----
    Errors in ASCII data name the line; errors in binary data give the byte offset instead.
    """
    scale = _unit_scale(units)
    path, data = _read_bytes(path)
    fmt, elements, start, hlines = _parse_ply_header(path, data)
    roles = _ply_roles(path, elements)
    if fmt == "ascii":
        out = _ply_ascii(path, data, start, hlines, elements, roles)
    else:
        out = _ply_binary(path, data, start, fmt, elements, roles)
    vertices = out["vertex"]
    nv = len(vertices)
    if nv == 0:
        _no_vertices(path, "vertices (element vertex 0)")
    vertices = vertices * scale
    degs, idx, corner_lines, face_lines = out.get("face", (np.zeros(0, np.int64), np.zeros(0, np.int64), None,
                                                           None))
    nf = len(degs)
    if corner_lines is None:  # binary: name the face record instead of a line
        bad = (idx < 0) | (idx >= nv)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            t = int(np.searchsorted(np.cumsum(degs), k, side="right"))
            raise FileFormatError(path, f"face {t} refers to vertex {int(idx[k])}, out of range 0..{nv - 1}; fix "
                                        f"the index (the file has {nv} vertices)")
        small = degs < 3
        if small.any():
            t = int(np.flatnonzero(small)[0])
            raise FileFormatError(path, f"face {t} has {int(degs[t])} vertices; a face needs at least three")
    else:
        _check_range(path, idx, corner_lines, nv, "face")
        _check_degrees(path, degs, face_lines)
    offsets = np.zeros(nf + 1, dtype=np.int64)
    np.cumsum(degs, out=offsets[1:])
    lines = np.zeros((0, 2), dtype=np.int64)
    if "edge" in out:
        e, elines = out["edge"]
        if elines is not None:
            _check_range(path, e.ravel(), np.repeat(elines, 2), nv, "edge")
        elif e.size and ((e < 0) | (e >= nv)).any():
            r = int(np.flatnonzero(((e < 0) | (e >= nv)).any(axis=1))[0])
            raise FileFormatError(path, f"edge {r} {e[r].tolist()} refers to a vertex out of range 0..{nv - 1}")
        if e.size and np.any(e[:, 0] == e[:, 1]):
            r = int(np.flatnonzero(e[:, 0] == e[:, 1])[0])
            raise FileFormatError(path, f"edge {r} joins vertex {int(e[r, 0])} to itself; remove it",
                                  line=None if elines is None else int(elines[r]))
        lines = _extra_edges(offsets, idx, e, path)
    if nf == 0 and len(lines) == 0 and validate:
        raise FileFormatError(path, "contains vertices but no faces or edges; give a 'face' element")
    return _build(path, vertices, offsets, idx, lines, validate)


def _face_edge_keys(offsets: np.ndarray, idx: np.ndarray, nv: int) -> np.ndarray:
    """Sorted unique keys ``i * nv + j`` (``i < j``) of the edges of the faces."""
    if idx.size == 0:
        return np.zeros(0, dtype=np.int64)
    nxt = np.arange(1, idx.size + 1)
    nxt[offsets[1:] - 1] = offsets[:-1]
    a, b = idx, idx[nxt]
    return np.unique(np.minimum(a, b) * nv + np.maximum(a, b))


def _extra_edges(offsets: np.ndarray, idx: np.ndarray, edges: np.ndarray, path=None) -> np.ndarray:
    """The edges (canonical, first-occurrence order) that are not edges of the faces.

    Edge records that repeat a face edge are dropped (exporters write every edge of a mesh as a line). An edge
    given twice that belongs to no face is a duplicate edge: :class:`FileFormatError` naming it.
    """
    if edges.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    nv = int(max(edges.max(), idx.max() if idx.size else 0)) + 1
    e = np.sort(edges, axis=1)
    keys = e[:, 0] * nv + e[:, 1]
    fkeys = _face_edge_keys(offsets, idx, nv)
    new = ~np.isin(keys, fkeys) & (e[:, 0] != e[:, 1])
    uniq, first, counts = np.unique(keys[new], return_index=True, return_counts=True)
    if np.any(counts > 1):
        i, j = e[new][first[np.flatnonzero(counts > 1)[0]]].tolist()
        raise FileFormatError(path if path is not None else "<edges>",
                              f"edge ({i}, {j}) is given twice (0-based vertex indices); remove the duplicate "
                              f"edge record")
    keep = np.zeros(len(e), dtype=bool)
    keep[np.flatnonzero(new)[first]] = True
    return e[keep]


# ====================================================================================================== .sss

@dataclass(frozen=True, eq=False)
class SSSNetwork:
    """A thrust network read from a ``.sss`` file of Vouga et al. (2012), in formfind's z-up convention.

    Attributes
    ----------
    mesh : PolygonMesh
        Vertices ``(n, 3)`` float64 (m, z up, mapped from the file's y-up frame by (x, y, z) -> (x, z, -y)),
        the ``f`` faces in file order, and as ``lines`` the ``e`` edges that are not edges of any face.
    loads : (n,) float64
        The stored vertex loads (kN, positive downward); NaN where the file stores 0 (= not given: compute the
        self-weight).
    pinned : (n,) bool
        Supported vertices (the file's pinned flag).
    flat : bool
        True when all heights are equal (a form diagram in plan whose heights are still to be found).
    edges_declared : (e, 2) int64
        The ``e`` records in file order, each written canonically ``(i, j)`` with ``i < j``.
    """

    mesh: PolygonMesh
    loads: np.ndarray
    pinned: np.ndarray
    flat: bool
    edges_declared: np.ndarray

    def __post_init__(self):
        for name in ("loads", "pinned", "edges_declared"):
            a = np.array(getattr(self, name), copy=True)
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def supports(self) -> np.ndarray:
        """(s,) int64 indices of the pinned vertices."""
        return np.flatnonzero(self.pinned).astype(np.int64)


def read_sss(path, units: str = "m", validate: bool = True) -> SSSNetwork:
    """Read a ``.sss`` network (Vouga, Höbinger, Wallner, Pottmann, "Design of self-supporting surfaces", 2012).

    Records, one a line (``#`` comments and blank lines allowed):

    * ``v x y z load pinned [handled]`` — position (y up in the file), vertex load, pinned flag 0/1 and an
      editor flag (ignored);
    * ``f n i1 ... in`` — a face with ``n`` 0-based vertex indices;
    * ``e i j [crease creaseval weight]`` — an edge; editor fields and the stored weight are ignored.

    The file's vertical axis is y and its load acts along +y (the original code solves
    ``sum_j w_ij (q_i - q_j) = -load`` in y), so the structure's "up" is -y and the coordinates are mapped
    ``(x, y, z) -> (x, z, -y)`` (a proper rotation: face orientation is kept). Checked on the three published
    networks twocirc, vault-pillar and hex: all their pinned vertices lie at y = 0 and every free vertex at
    y <= 0 (vault-pillar: -0.92..-0.26, hex: -0.27..-0.006; twocirc is flat, all y = 0), so after the mapping the
    free vertices lie above the supports, as a compression vault must. All their stored loads are 0.

    Every ``e`` record must be an edge of the faces; one that is not is added to the mesh as a face-less line
    edge. Loads are forces and are not scaled by ``units``.

    Parameters
    ----------
    path : str or os.PathLike
    units : {"m", "cm", "mm"}
        Length unit of the coordinates (multiplied by 1, 1e-2, 1e-3).
    validate : bool
        Run :meth:`PolygonMesh.validate` on the mesh.

    Returns
    -------
    SSSNetwork

    Raises
    ------
    FileFormatError
        A malformed record (named with its line number), a face or edge index out of range, an empty file.
    MeshError
        The faces do not form a valid polygon mesh.
    """
    scale = _unit_scale(units)
    path, data = _read_bytes(path)
    text = _decode(path, data, ".sss")
    v_tok: list[str] = []
    v_pin: list[str] = []
    v_line: list[int] = []
    f_tok: list[str] = []
    f_deg: list[int] = []
    f_line: list[int] = []
    e_tok: list[str] = []
    e_line: list[int] = []
    for lineno, raw in enumerate(_lines(text), start=1):
        toks = raw.split("#", 1)[0].split()
        if not toks:
            continue
        key = toks[0]
        if key == "v":
            if len(toks) < 6:
                raise FileFormatError(path, f"vertex record has {len(toks) - 1} fields; expected 'v x y z load "
                                            f"pinned handled'", line=lineno)
            v_tok.extend(toks[1:5])
            v_pin.append(toks[5])
            v_line.append(lineno)
        elif key == "f":
            if len(toks) < 2:
                raise FileFormatError(path, "face record has no vertex count; expected 'f n i1 ... in'",
                                      line=lineno)
            try:
                k = int(toks[1])
            except ValueError:
                raise FileFormatError(path, f"face vertex count {toks[1]!r} is not an integer; expected "
                                            f"'f n i1 ... in'", line=lineno) from None
            if k != len(toks) - 2:
                raise FileFormatError(path, f"face record declares {k} vertices but lists {len(toks) - 2}; fix the "
                                            f"count or the indices", line=lineno)
            if k < 3:
                raise FileFormatError(path, f"face has {k} vertices; a face needs at least three", line=lineno)
            f_tok.extend(toks[2:])
            f_deg.append(k)
            f_line.append(lineno)
        elif key == "e":
            if len(toks) < 3:
                raise FileFormatError(path, f"edge record has {len(toks) - 1} fields; expected 'e i j crease "
                                            f"creaseval weight'", line=lineno)
            e_tok.extend(toks[1:3])
            e_line.append(lineno)
        else:
            raise FileFormatError(path, f"unknown record {key[:20]!r}; a .sss file has 'v', 'f' and 'e' records",
                                  line=lineno)
    nv = len(v_line)
    if nv == 0:
        _no_vertices(path, "vertex records ('v x y z load pinned handled')")
    vline = np.asarray(v_line, dtype=np.int64)
    vals = _to_float(path, v_tok, np.repeat(vline, 4), "vertex value").reshape(nv, 4)
    pins = _to_int(path, v_pin, vline, "pinned flag", "write 1 for a supported vertex, 0 for a free one")
    if np.any((pins != 0) & (pins != 1)):
        k = int(np.flatnonzero((pins != 0) & (pins != 1))[0])
        raise FileFormatError(path, f"pinned flag {int(pins[k])} is not 0 or 1; write 1 for a supported vertex, "
                                    f"0 for a free one", line=int(vline[k]))
    bad = ~np.isfinite(vals).all(axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise FileFormatError(path, f"vertex {k} has a non-finite value; fix the record", line=int(vline[k]))
    x, y, z, load = vals.T
    vertices = np.column_stack([x, z, 0.0 - y]) * scale  # 0.0 - y: no -0.0 heights
    loads = np.where(load == 0.0, np.nan, load)
    degs = np.asarray(f_deg, dtype=np.int64)
    corner_line = np.repeat(np.asarray(f_line, dtype=np.int64), degs)
    idx = _to_int(path, f_tok, corner_line, "face vertex index", ".sss indices are 0-based integers")
    _check_range(path, idx, corner_line, nv, "face")
    offsets = np.zeros(len(degs) + 1, dtype=np.int64)
    np.cumsum(degs, out=offsets[1:])
    eline = np.repeat(np.asarray(e_line, dtype=np.int64), 2)
    e = _to_int(path, e_tok, eline, "edge vertex index", ".sss indices are 0-based integers").reshape(-1, 2)
    _check_range(path, e.ravel(), eline, nv, "edge")
    if e.size:
        same = e[:, 0] == e[:, 1]
        if same.any():
            r = int(np.flatnonzero(same)[0])
            raise FileFormatError(path, f"edge record joins vertex {int(e[r, 0])} to itself; remove it",
                                  line=int(e_line[r]))
    e = np.sort(e, axis=1) if e.size else np.zeros((0, 2), dtype=np.int64)
    lines = _extra_edges(offsets, idx, e, path)
    if len(degs) == 0 and len(lines) == 0 and validate:
        raise FileFormatError(path, "contains vertices but no 'f' faces or 'e' edges; give the network's faces")
    mesh = _build(path, vertices, offsets, idx, lines, validate)
    h = mesh.vertices[:, 2]
    flat = bool(np.ptp(h) <= 1e-12 * max(mesh.bbox_diagonal, np.finfo(float).tiny)) if nv else True
    return SSSNetwork(mesh=mesh, loads=loads, pinned=pins.astype(bool), flat=flat, edges_declared=e)


# ====================================================================================================== dispatch

_READERS = {".obj": read_obj, ".off": read_off, ".ply": read_ply}


def read_mesh(path, units: str = "m", validate: bool = True) -> PolygonMesh:
    """Read a polygon mesh, choosing the format by the file suffix (``.obj``, ``.off``, ``.ply``, ``.sss``).

    Parameters
    ----------
    path : str or os.PathLike
    units : {"m", "cm", "mm"}
        Length unit of the file: coordinates are multiplied by 1, 1e-2 or 1e-3 once, on reading.
    validate : bool
        Run :meth:`PolygonMesh.validate` (raises :class:`MeshError` naming the file and the offender).

    Returns
    -------
    PolygonMesh
        Vertices ``(n, 3)`` float64 in metres, faces in file order (never triangulated), ``lines`` ``(l, 2)``.
        For ``.sss`` files this is :attr:`SSSNetwork.mesh` (use :func:`read_sss` to get the supports and loads).

    Raises
    ------
    OptionError
        ``units`` is not one of mm, cm, m.
    FileFormatError
        Unknown suffix, missing file, or malformed content (naming the line where known).
    MeshError
        The content is a well-formed file but not a valid mesh.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "tri.obj"
    >>> _ = p.write_text("v 0 0 0\\nv 1000 0 0\\nv 0 1000 0\\nf 1 2 3\\n")
    >>> m = read_mesh(p, units="mm")
    >>> m.vertices[1].tolist(), m.faces[0].tolist()
    ([1.0, 0.0, 0.0], [0, 1, 2])
    """
    _unit_scale(units)
    suffix = Path(path).suffix.lower()
    if suffix == ".sss":
        return read_sss(path, units=units, validate=validate).mesh
    reader = _READERS.get(suffix)
    if reader is None:
        raise FileFormatError(path, f"unknown mesh file suffix {suffix or '(none)'!r}; supported: "
                                    f"{', '.join(MESH_SUFFIXES)}")
    return reader(path, units=units, validate=validate)


# ====================================================================================================== writers

def _coerce(mesh_or_vertices_faces, vertices):
    """Return (vertices (n,3), offsets, indices, lines) from a mesh or a ``(vertices, faces[, lines])`` tuple."""
    m = mesh_or_vertices_faces
    if isinstance(m, PolygonMesh):
        v, off, idx, lines = m.vertices, m.face_offsets, m.face_indices, m.lines
    elif isinstance(m, (tuple, list)) and len(m) in (2, 3):
        v = m[0]
        off, idx = faces_to_offsets(m[1])
        lines = np.asarray(m[2] if len(m) == 3 and m[2] is not None else np.zeros((0, 2)), dtype=np.int64)
        lines = lines.reshape(-1, 2)
    else:
        raise OptionError("mesh_or_vertices_faces must be a PolygonMesh or a (vertices, faces[, lines]) tuple")
    if vertices is not None:
        v = vertices
    v = np.asarray(v, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshError(f"vertices must be an (n, 3) array, got shape {v.shape}")
    if isinstance(m, PolygonMesh) and vertices is not None and v.shape[0] != m.n_vertices:
        raise MeshError(f"vertices has {v.shape[0]} rows but the mesh has {m.n_vertices} vertices")
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise MeshError(f"vertex {i} has a non-finite coordinate {v[i].tolist()}; nothing was written")
    n = len(v)
    for name, a in (("face", idx), ("line", lines.ravel())):
        if a.size and (a.min() < 0 or a.max() >= n):
            raise MeshError(f"a {name} refers to a vertex out of range 0..{n - 1}; nothing was written")
    return v, np.asarray(off, dtype=np.int64), np.asarray(idx, dtype=np.int64), lines


def _face_block(prefix: str, degrees: np.ndarray, values, per_corner: str) -> str:
    """Format faces with one ``%``-operation: a format piece per face degree, then the flat values.

    ``degrees`` ``(f,)`` gives the number of ``per_corner`` fields of each face line.
    """
    if len(degrees) == 0:
        return ""
    lead = prefix + " " if prefix else ""
    pieces = {int(d): lead + " ".join([per_corner] * int(d)) + "\n" for d in np.unique(degrees)}
    return "".join([pieces[d] for d in degrees.tolist()]) % tuple(values)


def _rows(row_format: str, columns: list) -> str:
    """One line ``row_format % (columns[0][k], columns[1][k], ...)`` a record, each ending in a newline, formatted
    by one ``%``-operation over all of them (``columns``: equal-length lists or arrays of Python objects; ``%r`` of
    a float is its repr, the shortest form that reads back bit for bit): no Python step a record."""
    n = len(columns[0]) if len(columns) else 0
    if n == 0:
        return ""
    fields = np.empty((n, len(columns)), dtype=object)
    for j, column in enumerate(columns):
        fields[:, j] = column
    return (row_format + "\n") * n % tuple(fields.ravel().tolist())


def _floats(prefix: str, arr: np.ndarray) -> str:
    """``prefix x y z`` lines with :func:`repr` floats (shortest round-trip form), one ``%``-operation."""
    n, d = arr.shape
    if n == 0:
        return ""
    lead = prefix + " " if prefix else ""
    return ((lead + " ".join(["%r"] * d) + "\n") * n) % tuple(arr.ravel().tolist())


#: Suffixes of the mesh formats formfind reads or writes (formfind.formats): a writer of one format refuses the others'.
_FORMAT_SUFFIXES = (".obj", ".off", ".ply", ".sss", ".stl", ".vtk", ".vtu", ".vtp", ".json", ".3dm", ".dxf")


def _refuse_another_format(path, own: str, writer: str) -> None:
    """OptionError where ``path`` names another mesh format than the ``own`` one ``writer`` writes:
    ``write_obj("mesh.ply", ...)`` wrote OBJ text under a .ply name, which every reader then read as PLY and
    refused. Other suffixes (``.txt``, none) are left to the caller."""
    suffix = Path(path).suffix.lower()
    if suffix in _FORMAT_SUFFIXES and suffix != own:
        raise OptionError(f"{Path(path).name}: {writer} writes {own[1:].upper()}, not {suffix[1:].upper()}; give a "
                          f"{own} path, or formfind.formats.write_any(path, mesh), which writes the format the "
                          f"suffix names")


def write_obj(path, mesh_or_vertices_faces, vertices=None, uv=None) -> Path:
    """Write a Wavefront OBJ file atomically: ``v`` records, 1-based ``f`` faces, ``l`` line edges.

    Parameters
    ----------
    path : str or os.PathLike
    mesh_or_vertices_faces : PolygonMesh or tuple
        A mesh, or ``(vertices, faces)`` / ``(vertices, faces, lines)`` with faces as lists of 0-based indices.
    vertices : (n, 3) array_like, optional
        Positions (m) to write instead of the mesh's own (e.g. a result with the input's faces).
    uv : (n, 2) array_like, optional
        Per-vertex texture coordinates: written as ``vt`` records and faces as ``f v/vt``.

    Returns
    -------
    pathlib.Path

    Notes
    -----
    Floats are written with :func:`repr`, so :func:`read_obj` gives back bit-identical coordinates and the same
    faces in the same order. The header comment records the units (metres).
    """
    _refuse_another_format(path, ".obj", "write_obj")
    v, off, idx, lines = _coerce(mesh_or_vertices_faces, vertices)
    parts = [f"# formfind {__version__} OBJ, units: m, {len(v)} vertices, {len(off) - 1} faces, "
             f"{len(lines)} lines\n", _floats("v", v)]
    one = (idx + 1).tolist()
    if uv is not None:
        uv = np.asarray(uv, dtype=np.float64)
        if uv.shape != (len(v), 2):
            raise OptionError(f"uv must have shape ({len(v)}, 2) (one u, v per vertex), got {uv.shape}")
        if not np.isfinite(uv).all():
            raise OptionError("uv has non-finite values; nothing was written")
        parts.append(_floats("vt", uv))
        parts.append(_face_block("f", np.diff(off), [x for k in one for x in (k, k)], "%d/%d"))
    else:
        parts.append(_face_block("f", np.diff(off), one, "%d"))
    if len(lines):
        parts.append(("l %d %d\n" * len(lines)) % tuple((lines + 1).ravel().tolist()))
    return atomic_write_text(path, "".join(parts))


def write_off(path, mesh_or_vertices_faces, vertices=None) -> Path:
    """Write an ASCII OFF file atomically (0-based faces of any degree; line edges as 2-vertex faces).

    Parameters
    ----------
    path : str or os.PathLike
    mesh_or_vertices_faces : PolygonMesh or tuple
        A mesh, or ``(vertices, faces[, lines])``.
    vertices : (n, 3) array_like, optional
        Positions (m) to write instead of the mesh's own.

    Returns
    -------
    pathlib.Path

    Notes
    -----
    OFF has no edge records: face-less line edges are written as faces ``2 i j`` (Geomview's convention for a
    polyline of two vertices), which :func:`read_off` reads back as lines. The edge count in the header is 0.
    No comment is written (some readers expect the counts on the second line); coordinates are in metres.
    """
    _refuse_another_format(path, ".off", "write_off")
    v, off, idx, lines = _coerce(mesh_or_vertices_faces, vertices)
    nf = len(off) - 1
    parts = ["OFF\n", f"{len(v)} {nf + len(lines)} 0\n",
             _floats("", v), _face_block("", np.diff(off) + 1, _interleave_counts(off, idx), "%d")]
    if len(lines):
        parts.append(("2 %d %d\n" * len(lines)) % tuple(lines.ravel().tolist()))
    return atomic_write_text(path, "".join(parts))


def _interleave_counts(offsets: np.ndarray, idx: np.ndarray) -> list:
    """Flat ``[k0, i.., k1, i.., ...]`` for formats that prefix each face with its degree."""
    degs = np.diff(offsets)
    if degs.size == 0:
        return []
    out = np.empty(idx.size + degs.size, dtype=np.int64)
    starts = offsets[:-1] + np.arange(degs.size)
    out[starts] = degs
    mask = np.ones(out.size, dtype=bool)
    mask[starts] = False
    out[mask] = idx
    return out.tolist()


def write_ply(path, mesh_or_vertices_faces, vertices=None) -> Path:
    """Write an ASCII PLY file atomically: double ``x y z``, ``vertex_indices`` lists, ``edge`` for line edges.

    Parameters
    ----------
    path : str or os.PathLike
    mesh_or_vertices_faces : PolygonMesh or tuple
        A mesh, or ``(vertices, faces[, lines])``.
    vertices : (n, 3) array_like, optional
        Positions (m) to write instead of the mesh's own.

    Returns
    -------
    pathlib.Path

    Notes
    -----
    Face-less line edges go into an ``edge`` element (``vertex1``, ``vertex2``), written only when there are
    lines. The list count type is ``uchar`` unless a face has more than 255 vertices (then ``int``).
    """
    _refuse_another_format(path, ".ply", "write_ply")
    v, off, idx, lines = _coerce(mesh_or_vertices_faces, vertices)
    nf = len(off) - 1
    degs = np.diff(off)
    ctype = "uchar" if degs.size == 0 or degs.max() <= 255 else "int"
    head = ["ply", "format ascii 1.0", f"comment formfind {__version__}", "comment units m",
            f"element vertex {len(v)}", "property double x", "property double y", "property double z",
            f"element face {nf}", f"property list {ctype} int vertex_indices"]
    if len(lines):
        head += [f"element edge {len(lines)}", "property int vertex1", "property int vertex2"]
    head.append("end_header")
    parts = ["\n".join(head) + "\n", _floats("", v),
             _face_block("", degs + 1, _interleave_counts(off, idx), "%d")]
    if len(lines):
        parts.append(("%d %d\n" * len(lines)) % tuple(lines.ravel().tolist()))
    return atomic_write_text(path, "".join(parts))


_WRITERS = {".obj": write_obj, ".off": write_off, ".ply": write_ply}


def write_mesh(path, mesh_or_vertices_faces, vertices=None) -> Path:
    """Write a mesh atomically in the format given by the suffix (``.obj``, ``.off``, ``.ply`` ASCII)."""
    suffix = Path(path).suffix.lower()
    writer = _WRITERS.get(suffix)
    if writer is None:
        raise OptionError(f"cannot write {path}: unknown mesh suffix {suffix or '(none)'!r}; use .obj, .off or .ply")
    return writer(path, mesh_or_vertices_faces, vertices=vertices)
