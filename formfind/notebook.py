"""Results that display themselves in Jupyter: a static picture and the summary table.

IPython calls ``_repr_png_`` / ``_repr_html_`` on the last value of a cell. :func:`result_png` and
:func:`result_html` are those methods' bodies for :class:`~formfind.results.FormFindingResult` (perfect Laplacians
and thrust networks): the network drawn by :func:`formfind.viz.render_network` (pyvista off-screen when it works,
matplotlib otherwise; edges coloured by axial force, supports, reactions, the input as a ghost) and the figures
of ``result.json``. They work without a display and without IPython (plain functions returning bytes / text).
For the interactive slider over the iterations use :func:`formfind.viz.show_iterations`.

Examples
--------
>>> from formfind.structures import load_structure                       # doctest: +SKIP
>>> from formfind.thrust import ThrustNetwork, form_find                  # doctest: +SKIP
>>> res = form_find(ThrustNetwork.from_structure(load_structure("cross-vault", size=400)))  # doctest: +SKIP
>>> res            # in a notebook: the picture and the table             # doctest: +SKIP
"""
from __future__ import annotations

import base64
import html
import json
import tempfile
from pathlib import Path

import numpy as np

from .results import check_result

__all__ = ["result_png", "result_html", "summary_rows", "PNG_SIZE"]

#: Picture size (pixels) of the notebook display.
PNG_SIZE = (900, 650)

_ROWS = (
    ("kind", None), ("method", None), ("status", None), ("iterations", None), ("time_s", "s"),
    ("residual_max_rel", None), ("deviation_max", "of diagonal"), ("deviation_rms", "of diagonal"),
    ("height_deviation_max", "of diagonal"), ("bbox_diagonal", "m"), ("min_force_density", "kN/m"),
    ("max_force_density", "kN/m"), ("min_force", "kN"), ("max_force", "kN"), ("total_load", "kN"),
    ("reaction_sum", "kN"), ("total_thrust", "kN"), ("max_horizontal_reaction", "kN"), ("rise", "m"),
    ("perfect_laplacian_exists", None), ("n_vertices", None), ("n_edges", None), ("n_faces", None),
    ("n_fixed", None), ("n_inactive_edges", None), ("n_vanishing_edges", None),
)


def _fmt(value) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


def summary_rows(result) -> list[tuple[str, str]]:
    """``(field, formatted value with unit)`` rows of the result's summary, in reading order (present fields only)."""
    check_result(result)
    s = result.summary()
    rows = []
    for key, unit in _ROWS:
        if unit == "kN/m" and s.get("kind") != "thrust":   # a perfect Laplacian's weights carry no load
            unit = None
        if key in s:
            rows.append((key, _fmt(s[key]) + (f" {unit}" if unit and s[key] is not None else "")))
    return rows


def result_png(result, size: tuple[int, int] = PNG_SIZE, backend: str = "auto") -> bytes:
    """A PNG picture of a result: the network coloured by axial force over the input mesh.

    Parameters
    ----------
    result : PerfectResult or ThrustResult
        Positions ``vertices`` (n, 3) m, forces from ``result.forces["force"]`` (m,) kN.
    size : (int, int)
        Width and height in pixels.
    backend : {"auto", "pyvista", "matplotlib"}
        As in :func:`formfind.viz.render_network`.

    Returns
    -------
    bytes
        The PNG file's bytes (starting ``b"\\x89PNG"``).
    """
    from . import viz

    check_result(result)
    supports = getattr(result, "supports", None)
    if supports is None or not len(supports):
        supports = np.flatnonzero(result.fixed & result.mesh.referenced)
    reactions = result.reactions if getattr(result, "kind", "") == "thrust" and len(supports) else None
    planar = bool(getattr(result, "planar", False))
    title = f"{result.kind} / {result.method}: {result.status}, {result.iterations} iterations"
    with tempfile.TemporaryDirectory(prefix="formfind-nb-") as tmp:
        out = Path(tmp) / "result.png"
        viz.render_network(out, result.mesh, result.vertices, result.forces["force"], supports,
                           reactions=reactions, input_vertices=result.mesh.vertices,
                           view="top" if planar else "iso", title=title, backend=backend, size=size)
        return out.read_bytes()


def result_html(result, size: tuple[int, int] = PNG_SIZE, backend: str = "auto") -> str:
    """An HTML block for a notebook: the picture of :func:`result_png` (inline, base64) beside the summary table,
    the message and every warning.

    Returns
    -------
    str
        Self-contained HTML (no external files); if the picture cannot be drawn its place says why.
    """
    check_result(result)
    s = result.summary()
    try:
        png = base64.b64encode(result_png(result, size=size, backend=backend)).decode("ascii")
        picture = (f'<img src="data:image/png;base64,{png}" alt="formfind {html.escape(str(s["kind"]))} result" '
                   f'style="max-width:{size[0]}px;width:100%">')
    except Exception as exc:  # a display helper must never raise in the notebook
        picture = f"<p><em>picture not available: {html.escape(str(exc))}</em></p>"
    rows = "".join(f"<tr><th style='text-align:left;padding-right:1em'>{html.escape(k)}</th>"
                   f"<td>{html.escape(v)}</td></tr>" for k, v in summary_rows(result))
    warns = "".join(f"<li>{html.escape(str(w))}</li>" for w in s.get("warnings", []))
    options = html.escape(json.dumps(s.get("options", {}), indent=1, default=str))
    status = "converged" if s.get("converged") else f"NOT converged ({s.get('status')})"
    colour = "#1a7f37" if s.get("converged") else "#b00000"
    return (f"<div class='formfind-result' style='font-family:sans-serif'>"
            f"<h4 style='color:{colour};margin:0.2em 0'>formfind {html.escape(str(s['kind']))}: "
            f"{html.escape(status)}</h4><p style='margin:0.2em 0'>{html.escape(str(s.get('message', '')))}</p>"
            f"<div style='display:flex;flex-wrap:wrap;gap:1em;align-items:flex-start'>"
            f"<div style='flex:2 1 420px'>{picture}</div>"
            f"<table style='flex:1 1 260px;font-size:90%'>{rows}</table></div>"
            + (f"<details><summary>{len(s['warnings'])} warnings</summary><ul>{warns}</ul></details>" if warns
               else "")
            + f"<details><summary>options</summary><pre>{options}</pre></details></div>")
