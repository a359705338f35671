"""The result folder of CONTRACT.md, written atomically (a temporary sibling folder renamed into place).

``write_result_folder(result, outdir, ...)`` writes ``result.json``, ``network.obj``, ``forces.csv``,
``vanishing_edges.csv``, ``reactions.csv`` (thrust), ``network.vtp``, the duals (``force_diagram.obj``,
``force_diagram.svg``, ``diagrams.json``, ``airy.obj``; thrust networks and planar perfect Laplacians), the pictures
(``network.png``, ``force_diagram.png``, ``convergence.png``) and ``report.html``. ``read_result_folder`` reads the
state back (positions from ``network.obj``, force densities from ``forces.csv``), e.g. to resume a run.
"""
from __future__ import annotations

import hashlib
import html
import json
import logging
import sys
import warnings
from importlib import metadata
from os import PathLike
from pathlib import Path

import numpy as np

from .errors import FileFormatError, OptionError
from .io import OTHER_FOLDERS, _rows, atomic_output_dir, atomic_write_text, read_obj, write_obj
from .options import did_you_mean, flag, text_or_none
from .results import FormFindingResult, ThrustResult, check_result

__all__ = ["write_result_folder", "read_result_folder", "versions", "file_sha256", "forces_csv"]

log = logging.getLogger("formfind.output")


def versions() -> dict:
    """Installed versions of formfind and its main dependencies (no heavy imports)."""
    out = {}
    for name, dist in (("formfind", "formfind"), ("numpy", "numpy"), ("scipy", "scipy"), ("casadi", "casadi"),
                       ("libigl", "libigl"), ("pyvista", "pyvista"), ("vtk", "vtk"), ("matplotlib", "matplotlib"),
                       ("pypardiso", "pypardiso"), ("mkl", "mkl"), ("qdldl", "qdldl"), ("clarabel", "clarabel")):
        try:
            out[name] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[name] = None
    out["python"] = sys.version.split()[0]
    return out


def file_sha256(path) -> str | None:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except (OSError, TypeError):
        return None


def _csv(header: str, row_format: str, columns: list) -> str:
    """``header``, then one line ``row_format % (columns[0][k], ...)`` a record (:func:`formfind.io._rows`; a
    Python step an edge took 11 s for 2e6 edges)."""
    return header + "\n" + _rows(row_format, columns)


def forces_csv(result: FormFindingResult) -> str:
    """``i,j,force_density,force,horizontal_force`` per canonical edge (floats with 17 significant digits)."""
    fr = result.forces
    e = np.asarray(result.edges)
    values = [np.asarray(fr[k], dtype=np.float64).tolist() for k in ("force_density", "force", "horizontal_force")]
    return _csv("i,j,force_density,force,horizontal_force", "%d,%d,%r,%r,%r",
                [e[:, 0].tolist(), e[:, 1].tolist()] + values)


def _vanishing_csv(result) -> str:
    k = np.asarray(result.vanishing_edges, dtype=np.int64)
    e = np.asarray(result.edges)[k]
    return _csv("i,j,force_density", "%d,%d,%r",
                [e[:, 0].tolist(), e[:, 1].tolist(), np.asarray(result.weights, dtype=np.float64)[k].tolist()])


def _reactions_csv(result: ThrustResult) -> str:
    r = np.asarray(result.reactions, dtype=np.float64).reshape(-1, 3)
    return _csv("i,rx,ry,rz", "%d,%r,%r,%r", [np.asarray(result.supports).tolist()] + r.T.tolist())


def json_default(o):
    """``json.dumps(..., default=json_default)``: numpy arrays as lists, numpy scalars as Python numbers."""
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    return str(o)


_json_default = json_default


def finite_json(value):
    """``value`` (dicts, lists, tuples, numpy arrays and scalars, numbers, ...) with every float that is NaN or
    infinite replaced by None, for :func:`json_text`."""
    if isinstance(value, float):
        return value if np.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    if isinstance(value, np.ndarray):
        return finite_json(value.tolist())
    if isinstance(value, np.generic):
        return finite_json(value.item())
    return value


def json_text(document, indent: int | None = 2) -> str:
    """The JSON text of a result document (result.json, assess.json, param.json), a non-finite number written as
    ``null``: JSON (RFC 8259) has no NaN or Infinity, which Python's json module writes and reads but jq and
    JavaScript refuse (an infeasible assessment state's thrust was ``NaN``, its residual ``Infinity``)."""
    return json.dumps(finite_json(document), indent=indent, default=_json_default, allow_nan=False) + "\n"


def _write_vtp(path: Path, result: FormFindingResult) -> None:
    import pyvista as pv
    x = result.vertices
    e = result.edges
    lines = np.column_stack([np.full(len(e), 2), e]).ravel()
    poly = pv.PolyData(x, lines=lines)
    fr = result.forces
    poly.cell_data["force_density"] = fr["force_density"]
    poly.cell_data["force"] = fr["force"]
    poly.cell_data["horizontal_force"] = fr["horizontal_force"]
    poly.point_data["fixed"] = result.fixed.astype(np.int8)
    poly.point_data["displacement"] = np.linalg.norm(x - result.mesh.vertices, axis=1)
    if isinstance(result, ThrustResult):
        poly.point_data["load"] = result.loads
        react = np.zeros((len(x), 3))
        if len(result.supports):
            react[result.supports] = result.reactions
        poly.point_data["reaction"] = react
    tmp = path.with_name(path.name + ".tmp.vtp")
    poly.save(str(tmp))
    tmp.replace(path)


def _key_figures(summary: dict) -> list[tuple[str, str]]:
    """The report's first table: the figures a designer reads first, with their units (deviations also in m)."""
    def num(key, fmt="{:.4g}", unit=""):
        v = summary.get(key)
        return None if not isinstance(v, (int, float)) or isinstance(v, bool) else fmt.format(v) + unit

    diag = summary.get("bbox_diagonal")
    thrust = summary.get("kind") == "thrust"     # a perfect Laplacian's weights carry no load: no unit for them

    def dev(key):
        v = summary.get(key)
        if not isinstance(v, (int, float)):
            return None
        return f"{v:.3g} of the diagonal" + (f" = {v * diag:.4g} m" if isinstance(diag, (int, float)) else "")

    rows = [("outcome", f"{summary.get('status')} in {summary.get('iterations')} iterations, "
                        f"{summary.get('time_s', float('nan')):.3g} s"),
            ("residual (CONTRACT.md)", num("residual_max_rel", "{:.2e}", " (target <= 1e-9)")),
            ("largest move from the input", dev("deviation_max")),
            ("largest height change", dev("height_deviation_max")),
            ("largest plan change", dev("plan_deviation_max")),
            ("bounding-box diagonal", num("bbox_diagonal", unit=" m"))]
    if thrust:
        rs = summary.get("reaction_sum")
        rows += [("rise", num("rise", unit=" m")),
                 ("total load", num("total_load", unit=" kN")),
                 ("sum of the reactions (x, y, z)",
                  None if not rs else "(" + ", ".join(f"{v:.4g}" for v in rs) + ") kN"),
                 ("total horizontal thrust", num("total_thrust", unit=" kN")),
                 ("largest horizontal reaction", num("max_horizontal_reaction", unit=" kN")),
                 ("axial force (compression)", None if summary.get("max_force") is None else
                  f"{summary.get('min_force'):.4g} to {summary.get('max_force'):.4g} kN"),
                 ("supports", num("n_supports", "{:d}"))]
    else:
        rows += [("perfect Laplacian (Section 4)", summary.get("perfect_laplacian_exists")),
                 ("flipped faces", None if "flipped_faces" not in summary else str(len(summary["flipped_faces"])))]
    rows += [("force densities" if thrust else "weights", None if summary.get("max_force_density") is None else
              f"{summary.get('min_force_density'):.4g} to {summary.get('max_force_density'):.4g}"
              + (" kN/m" if thrust else "")),
             ("vanishing edges", num("n_vanishing_edges", "{:d}")),
             ("mesh", f"{summary.get('n_vertices')} vertices, {summary.get('n_edges')} edges, "
                      f"{summary.get('n_faces')} faces, {summary.get('n_fixed')} held")]
    return [(label, value) for label, value in rows if value is not None]


def _report_html(summary: dict, pictures: list[str]) -> str:
    rows = "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(json.dumps(v, default=_json_default))}"
                   f"</td></tr>" for k, v in summary.items() if k not in ("options", "files", "versions"))
    key = "".join(f"<tr><th>{html.escape(label)}</th><td>{html.escape(value)}</td></tr>"
                  for label, value in _key_figures(summary))
    warns = "".join(f"<li>{html.escape(w)}</li>" for w in summary.get("warnings", [])) or "<li>none</li>"
    imgs = "".join(f'<figure><img src="{p}" style="max-width:48%"><figcaption>{p}</figcaption></figure>'
                   for p in pictures)
    status = "converged" if summary.get("converged") else f"NOT converged ({summary.get('status')})"
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>formfind {summary.get('kind')}</title>"
            f"<style>body{{font-family:sans-serif;margin:2em}}th{{text-align:left;padding-right:1em}}"
            f"figure{{display:inline-block;width:48%;margin:0}}</style></head><body>"
            f"<h1>formfind {html.escape(str(summary.get('kind')))}: {html.escape(status)}</h1>"
            f"<p>{html.escape(str(summary.get('message')))}</p><h2>Key figures</h2><table>{key}</table>"
            f"<h2>Warnings</h2><ul>{warns}</ul>"
            f"<h2>Pictures</h2>{imgs}<h2>All figures (result.json)</h2><table>{rows}</table>"
            f"<h2>Provenance</h2><pre>{html.escape(json.dumps({k: summary.get(k) for k in ('command', 'input_sha256', 'versions', 'options')}, indent=1, default=_json_default))}</pre>"
            f"</body></html>")


DIAGRAMS = ("auto", "all", "none")
LEAN_DIAGRAMS_EDGES = 200_000
"""Above this many edges ``diagrams="auto"`` leaves out ``force_diagram.svg`` and the two COMPAS documents (with
a warning naming ``formfind dual``, which writes them): for a planar perfect Laplacian of 1e6 vertices (2e6 edges)
they were 370 MB and 1 GB and took 105 s of the 221 s its folder took to write, against 42 s for the solve; the
1e5-vertex vaults of the benchmark (2e5 edges) still get them."""
LEAN_DIAGRAMS_WARNING = "force_diagram.svg and the COMPAS documents"   # how that warning starts


def _diagrams_mode(diagrams) -> str:
    """``"auto"``, ``"all"`` or ``"none"`` from a :func:`write_result_folder` ``diagrams`` value (True is auto,
    False none)."""
    if diagrams is True:
        return "auto"
    if diagrams is False:
        return "none"
    if isinstance(diagrams, str) and diagrams in DIAGRAMS:
        return diagrams
    raise OptionError(f"diagrams={diagrams!r} is not one of {', '.join(DIAGRAMS)} (or True = auto, False = none)"
                      f"{did_you_mean(str(diagrams), DIAGRAMS)}")


def write_result_folder(result: FormFindingResult, outdir, command: str | None = None, input_path=None,
                        pictures: bool = True, diagrams: bool | str = True, vtp: bool = True,
                        extra_summary: dict | None = None) -> dict:
    """Write the CONTRACT.md result folder for ``result`` atomically; return the ``result.json`` dict.

    Parameters
    ----------
    result : PerfectResult or ThrustResult.
    outdir : folder to create (replaced whole if it exists; absent if this call fails).
    command : the command line that made it (provenance).
    input_path : input file, hashed into ``input_sha256``.
    pictures, vtp : write the PNGs / the VTK file (each skipped with a warning if it fails).
    diagrams : {"auto", "all", "none"} or bool
        The duals (a thrust network, or a planar perfect Laplacian): ``"all"`` writes force_diagram.obj, .svg
        and .vtp, diagrams.json, airy.obj and the two COMPAS documents; ``"auto"`` (or True, the default) the
        same up to ``LEAN_DIAGRAMS_EDGES`` edges, and above it all but the SVG and the COMPAS documents, with a
        warning (``formfind dual OUTDIR`` writes them later); ``"none"`` (or False) none of them (and no
        force_diagram.png).
    """
    check_result(result)
    diagrams = _diagrams_mode(diagrams)
    if not isinstance(outdir, (str, PathLike)):
        raise OptionError(f"outdir must be a folder path, not {type(outdir).__name__}")
    # pictures="no" was truthy (pictures drawn) and command=5 wrote a result.json its own schema refuses
    flag("pictures", pictures)
    flag("vtp", vtp)
    text_or_none("command", command)
    summary = result.summary()
    if extra_summary:
        summary.update(extra_summary)
    summary["command"] = command if command is not None else " ".join(sys.argv)
    summary["input_sha256"] = file_sha256(input_path) if input_path is not None else None
    summary["versions"] = versions()
    if pictures:
        # the off-screen probe (2 s, a child process) runs while the data files are written and the matplotlib
        # pictures drawn; network.png, drawn last, waits for its verdict
        from .viz import start_pyvista_probe
        start_pyvista_probe()
    with atomic_output_dir(outdir) as tmp:
        tmp = Path(tmp)
        write_obj(tmp / "network.obj", result.mesh, vertices=result.vertices)
        atomic_write_text(tmp / "forces.csv", forces_csv(result))
        atomic_write_text(tmp / "vanishing_edges.csv", _vanishing_csv(result))
        if isinstance(result, ThrustResult):
            atomic_write_text(tmp / "reactions.csv", _reactions_csv(result))
        # the exact (x, w) pair, the held vertices and, for a thrust network, the vertex loads (kN) it balances:
        # what formfind dual needs to rebuild every dual file as this run wrote it (the COMPAS pz included)
        loads = getattr(result, "loads", None)
        np.savez(tmp / "state.npz", vertices=result.vertices, weights=result.weights, fixed=result.fixed,
                 **({} if loads is None else {"loads": np.asarray(loads, dtype=np.float64)}))
        if result.iterates:
            # positions of every accepted iterate, for the viewer's slider (formfind render OUTDIR --show)
            np.savez(tmp / "iterates.npz", iterates=np.stack([result.mesh.vertices] + list(result.iterates)))
        if vtp:
            try:
                _write_vtp(tmp / "network.vtp", result)
            except Exception as exc:  # optional output: never lose the result for it
                summary["warnings"].append(f"network.vtp not written: {exc}")
        planar_perfect = getattr(result, "planar", False) and result.kind == "perfect"
        has_duals = (isinstance(result, ThrustResult) or planar_perfect) and result.mesh.n_faces
        written_dual = None   # the force diagram written, which force_diagram.png draws
        if has_duals and diagrams != "none":
            lean = diagrams == "auto" and result.mesh.n_edges > LEAN_DIAGRAMS_EDGES
            try:
                from .dual import write_diagrams_returning_dual
                closure, written_dual = write_diagrams_returning_dual(
                    tmp, result.mesh, result.vertices, result.weights, result.fixed, compas=not lean, svg=not lean,
                    loads=getattr(result, "loads", None))
                summary["dual_closure_max"] = float(closure)
                if lean:
                    summary["warnings"].append(
                        f"{LEAN_DIAGRAMS_WARNING} (form_diagram.compas.json, force_diagram.compas.json) were not "
                        f"written: {result.mesh.n_edges} edges, over {LEAN_DIAGRAMS_EDGES} (at 1e6 vertices they "
                        f"are 1.4 GB and take minutes); formfind dual OUTDIR writes them, or give --diagrams all")
            except Exception as exc:
                summary["dual_closure_max"] = None
                summary["warnings"].append(f"force diagram not written: {exc}")
        elif has_duals:
            summary["dual_closure_max"] = None    # --diagrams none: formfind dual OUTDIR writes them
        if pictures:
            _pictures(result, tmp, summary, written_dual)
        # the manifest and the report's pictures are what the folder holds (the two COMPAS documents were missing
        # from a list kept by hand)
        summary = rewrite_result_json(tmp, summary)
    return summary


def folder_manifest(outdir) -> list[str]:
    """The ``files`` of result.json: the names of the files ``outdir`` holds, sorted, ``result.json`` and
    ``report.html`` included (temporary ``.name...`` files of an atomic write are not part of it)."""
    held = {f.name for f in Path(outdir).iterdir() if f.is_file() and not f.name.startswith(".")}
    return sorted(held | {"result.json", "report.html"})


PICTURE_ORDER = ("network.png", "convergence.png", "force_diagram.png")   # as _pictures draws them


def rewrite_result_json(outdir, summary: dict, **changes) -> dict:
    """``summary`` (a folder's result.json, as read) with ``changes`` and a fresh manifest, written back atomically,
    and report.html with it (its figures, and every picture the folder holds: the run's first, then the others by
    name): the last step of :func:`write_result_folder`, and of the commands that add files to a result folder
    afterwards (``formfind dual``, ``render``, ``assess``'s section pictures)."""
    outdir = Path(outdir)
    summary = {**summary, **changes, "files": folder_manifest(outdir)}
    pngs = [f for f in summary["files"] if f.endswith(".png")]
    pictures = [f for f in PICTURE_ORDER if f in pngs] + [f for f in pngs if f not in PICTURE_ORDER]
    atomic_write_text(outdir / "report.html", _report_html(summary, pictures))
    atomic_write_text(outdir / "result.json", json_text(summary))
    return summary


def _pictures(result, tmp: Path, summary: dict, fd=None) -> None:
    """Draw convergence.png, force_diagram.png (from ``fd``, the ForceDiagram the folder's dual files hold, where
    they were written) and network.png into ``tmp``, each where it can be drawn: a picture that fails is logged
    and named in the warnings (``pictures incomplete: network.png: ...``) and costs neither the others nor the
    result. network.png comes last: with pyvista it waits for the off-screen probe
    (:func:`formfind.viz.start_pyvista_probe`), which runs meanwhile."""
    from . import viz

    def convergence():
        h = {k: np.asarray(v) for k, v in result.history.items() if k in ("residual", "change", "deviation",
                                                                           "distance")}
        if len(h.get("change", [])) > 1:
            viz.plot_convergence(tmp / "convergence.png", {result.method: h},
                                 keys=("residual", "change", "distance", "deviation"))

    def form_and_force():
        if fd is None:
            return
        e = result.edges
        form = np.stack([result.vertices[e[:, 0], :2], result.vertices[e[:, 1], :2]], axis=1)
        force = np.full_like(form, np.nan)
        dv = fd.vertices
        de = fd.edges
        force[fd.form_edge] = np.stack([dv[de[:, 0]], dv[de[:, 1]]], axis=1)
        viz.plot_form_and_force(tmp / "force_diagram.png", form, force, result.forces["horizontal_force"],
                                title="form diagram | force diagram (horizontal force, kN)",
                                force_label="horizontal force (kN), compression +")

    def network():
        supports = getattr(result, "supports", np.flatnonzero(result.fixed & result.mesh.referenced))
        reactions = result.reactions if isinstance(result, ThrustResult) else None
        r = viz.render_network(tmp / "network.png", result.mesh, result.vertices, result.forces["force"], supports,
                               reactions=reactions, input_vertices=result.mesh.vertices,
                               view="top" if getattr(result, "planar", False) else "iso",
                               title=f"{result.kind}: {result.status}")
        summary["render_backend"] = r.backend

    for name, draw in (("convergence.png", convergence), ("force_diagram.png", form_and_force),
                       ("network.png", network)):
        try:
            draw()
        except Exception as exc:
            log.warning("pictures incomplete: %s: %s", name, exc)
            summary["warnings"].append(f"pictures incomplete: {name}: {exc}")


def _npz_arrays(path: Path, names, fix: str) -> dict:
    """The arrays ``names`` that the numpy archive ``path`` holds (missing ones left out), or FileFormatError
    naming the file, with ``fix``, where numpy cannot read it (truncated, overwritten, a pickled object)."""
    try:
        with np.load(path, allow_pickle=False) as archive:
            return {k: np.array(archive[k]) for k in names if k in archive.files}
    except Exception as exc:    # zipfile.BadZipFile, EOFError, a pickled array (ValueError), OSError, ...
        raise FileFormatError(path, f"cannot be read as a numpy archive ({type(exc).__name__}); the file is "
                                    f"damaged: {fix}") from None


def read_state(outdir, mesh) -> dict:
    """The ``state.npz`` of a result folder: ``vertices`` (n, 3) m, ``weights`` (m,) kN/m, ``fixed`` (n,) bool and,
    where the run kept them, ``loads`` (n,) kN, checked against ``mesh`` (the folder's network.obj).

    Raises
    ------
    FileFormatError
        Naming the file: missing, not an archive numpy reads (truncated, overwritten), an array missing or of the
        wrong shape (files of two different runs), or non-finite values.
    """
    path = Path(outdir) / "state.npz"
    if not path.is_file():
        raise FileFormatError(path, "no such file; a result folder holds the state.npz a formfind run writes")
    shapes = {"vertices": (mesh.n_vertices, 3), "weights": (mesh.n_edges,), "fixed": (mesh.n_vertices,),
              "loads": (mesh.n_vertices,)}
    state = _npz_arrays(path, shapes, "run again")
    for key, shape in shapes.items():
        if key not in state:
            if key == "loads":       # folders written before the loads were kept
                continue
            raise FileFormatError(path, f"has no '{key}' array; the file is damaged or not formfind's: run again")
        if state[key].shape != shape:
            raise FileFormatError(path, f"'{key}' has shape {state[key].shape}, the folder's network.obj needs "
                                        f"{shape}: files of two different runs; run again")
        if key != "fixed" and not np.isfinite(state[key]).all():
            raise FileFormatError(path, f"'{key}' holds non-finite values; the file is damaged: run again")
    state["fixed"] = state["fixed"].astype(bool)
    return state


def read_iterates(outdir, mesh) -> np.ndarray | None:
    """(k, n, 3) m: the positions ``iterates.npz`` of a result folder recorded (``--record-iterates``: the input,
    then every accepted iterate), or None where the run recorded none. FileFormatError naming the file where it
    is damaged or of another mesh."""
    path = Path(outdir) / "iterates.npz"
    if not path.is_file():
        return None
    iterates = np.asarray(_npz_arrays(path, ["iterates"], "run again with --record-iterates").get("iterates", []),
                          dtype=np.float64)
    if iterates.ndim != 3 or iterates.shape[1:] != (mesh.n_vertices, 3) or not np.isfinite(iterates).all():
        raise FileFormatError(path, f"holds positions of shape {iterates.shape}, the folder's network.obj needs "
                                    f"(k, {mesh.n_vertices}, 3) finite values: run again with --record-iterates")
    return iterates


def nested_result_folders(folder) -> list[Path]:
    """The result folders (each with its ``result.json``) that a folder of ``formfind assess`` (one per state:
    ``feasible/``, ``min_thrust/``, ...) or ``formfind sweep`` (``variants/<key>/``) holds, sorted; [] for any
    other folder."""
    folder = Path(folder)
    if (folder / "assess.json").is_file():
        return sorted(p.parent for p in folder.glob("*/result.json"))
    if (folder / "sweep.json").is_file():
        return sorted(p.parent for p in folder.glob("variants/*/result.json"))
    return []


def read_result_folder(outdir) -> dict:
    """Read a result folder back: ``result`` (the JSON), ``vertices`` (n, 3), ``weights`` (m,) in edge order.

    Raises
    ------
    FileFormatError
        ``outdir`` is not a folder, or ``result.json``, ``network.obj`` or ``forces.csv`` is missing, not valid
        (the file and, for JSON, the line), or ``forces.csv``'s edges ``(i, j)`` are not the network's edges in
        order (files of two different runs).
    """
    if not isinstance(outdir, (str, PathLike)):
        raise OptionError(f"a result folder is a path, not {type(outdir).__name__}")
    outdir = Path(outdir)
    if outdir.is_file() and (outdir.parent / "result.json").is_file():
        # `formfind render out/vault/result.json` (or network.obj): a file of a result folder, not the folder
        raise FileFormatError(outdir, f"is a file of the result folder {outdir.parent}, not the folder: give the "
                                      f"folder ({outdir.parent})")
    if not outdir.is_dir():
        raise FileFormatError(outdir, "no such result folder (or not a folder); give the -o/--out folder of a "
                                      "formfind run")
    path = outdir / "result.json"
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        for name, command in OTHER_FOLDERS:
            if not (outdir / name).is_file():
                continue
            nested = nested_result_folders(outdir)
            if nested:      # an assess or sweep folder: name the result folders it holds, one of which was meant
                names = ", ".join(str(p.relative_to(outdir)) for p in nested[:4]) + (", ..." if len(nested) > 4
                                                                                    else "")
                raise FileFormatError(outdir, f"is the folder of formfind {command}, which holds {len(nested)} "
                                              f"result folder{'s' if len(nested) > 1 else ''} ({names}): give one "
                                              f"of them, e.g. {nested[0]}") from None
            raise FileFormatError(outdir, f"is the folder of formfind {command} ({name}), not of formfind solve "
                                              f"or perfect, whose result.json dual, render and --resume read") from None
        raise FileFormatError(path, "no such file; a result folder holds the result.json a formfind run "
                                    "writes") from None
    except json.JSONDecodeError as exc:
        raise FileFormatError(path, f"not valid JSON ({exc.msg}); the file is damaged: run again",
                              line=exc.lineno) from None
    except (UnicodeDecodeError, OSError) as exc:
        raise FileFormatError(path, f"cannot be read ({exc}); the file is damaged: run again") from None
    if not isinstance(summary, dict):
        raise FileFormatError(path, f"is not a formfind result (a JSON object expected, got a "
                                    f"{type(summary).__name__})")
    mesh = read_obj(outdir / "network.obj", validate=False)
    path = outdir / "forces.csv"
    if not path.is_file():
        raise FileFormatError(path, "no such file; a result folder holds the forces.csv a formfind run writes")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")          # numpy's "empty input" for a file without rows
            data = np.genfromtxt(path, delimiter=",", names=True, dtype=None, encoding="utf-8")
        w = np.atleast_1d(data["force_density"]).astype(np.float64)
        ij = np.column_stack([np.atleast_1d(data["i"]), np.atleast_1d(data["j"])]).astype(np.int64)
    except (ValueError, TypeError, IndexError) as exc:
        raise FileFormatError(path, f"not a forces table with columns i, j, force_density ({exc}); the file is "
                                    f"damaged: run again") from None
    if ij.shape != mesh.edges.shape or not np.array_equal(ij, mesh.edges):
        raise FileFormatError(path, f"its {len(ij)} edges are not the {mesh.n_edges} edges of network.obj in "
                                    f"order (files of different runs?): run again")
    return {"result": summary, "vertices": mesh.vertices, "weights": w, "mesh": mesh}
