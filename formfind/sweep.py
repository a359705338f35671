"""``formfind sweep``: parameter sweeps over families of thrust networks, on one machine or a Dask cluster.

A sweep spec (TOML or JSON) names a base structure, the parameters to vary and their values or ranges (a full
grid, or a seeded random sample), the form-finding method and its options, and the metrics to collect. Every
variant is one :func:`formfind.thrust.form_find` run (eq. 12 of the paper, solved by the multiplicative update
of eq. 8). The variants run in parallel on a local Dask cluster (``LocalCluster``, one process per worker) by
default, on an existing cluster given by its scheduler address, or serially in this process (``workers=0``).

Workers only compute: they return data (the :class:`~formfind.results.ThrustResult`, its summary, the bytes of
a thumbnail PNG) and never touch OUTDIR, which a remote worker may not see. This process (the client) writes
every file. The layout of OUTDIR::

    sweep.csv                  one row per variant (always)
    sweep.parquet              the same table (when pyarrow is installed)
    sweep.json                 the validated spec and the list of variants with their keys
    summary.png                metric against parameter, one panel per (metric, parameter)
    contact_sheet.png          the thumbnails of the variants, captioned with their parameters
    variants/<key>/            the result folder of CONTRACT.md (formfind.output.write_result_folder)
    thumbnails/<key>.png       a small picture of the variant's network (drawn on the worker)
    records/<key>.json         the variant's record: parameters, summary or error; written last

``<key>`` is the first 16 hex digits of the SHA-256 of the whole variant (structure spec contents, size,
generator parameters, supports rule, loads, method options, thumbnail settings) and the formfind version. The
record is the commit point: a restarted sweep skips every variant whose record exists (a variant that failed
with an error is not retried unless ``retry_failed``; a task lost with its worker is). Each file is written
atomically; OUTDIR itself grows variant by variant, so an interrupted sweep leaves a consistent, resumable
folder. Paths in the table are relative to OUTDIR.

A failing variant (a support rule that selects nothing of its mesh, a numerical breakdown, ...) is a row with
``status = "error"`` and the error message; it never stops the other variants.

Spec fields (TOML shown; JSON has the same structure)::

    name          str    sweep name (default: the file's stem)
    description   str
    metrics       list   extra columns from the result summary (see EXTRA_METRICS); the core columns are always
                         written (CORE_COLUMNS)
    [base]        table  structure = catalogue name or path of a structure spec (.toml, relative to the sweep
                         spec) or of a mesh file (.obj .off .ply .sss ..., used as it is: the supports it marks,
                         else outer; a size or generator parameters apply to the generated structures swept with
                         it, and the file's variants along them are one), or an inline structure spec: generator =
                         NAME with the fields of a catalogue spec (parameters, supports, loads, units, noise,
                         plan_noise); size = target vertex count; units = "mm" | "cm" | "m" and up = "z" | "y":
                         how the mesh files swept are read (as --units and --up; refused without one)
    [parameters]  table  the swept parameters, each a list of values, a single value, or a range table:
                         {start, stop, num} (inclusive linspace), {start, stop, step} (inclusive arange) or,
                         for random sampling only, {min, max} (uniform; log = true for log-uniform). Names:
                         structure, size, thickness (m), unit_weight (kN/m3), live_load (kN/m2), supports
                         (a rule string), rise (m, the target rise of form_find), generator.<name> (a generator
                         parameter, e.g. generator.rise), method.<name> (a form_find option, e.g. method.accel)
    [sampling]    table  mode = "grid" (default, every combination, the first parameter slowest) or "random";
                         samples = N and seed = S (default 0) for random
    [method]      table  form_find options (method, accel, tol, max_iters, memory, weight_floor, time_limit,
                         update_loads, rise, fixed_plan, backend, ridge)
    [output]      table  diagrams (true: "auto" of write_result_folder), vtp (true): what the variant folders
                         contain; thumbnail (true),
                         thumbnail_view ("iso"), thumbnail_backend ("matplotlib": fast, no GL needed on workers),
                         thumbnail_size ([480, 360] pixels)
    [plot]        table  metrics (["total_thrust", "deviation_max"]) against every swept parameter;
                         contact_sheet_max (64) thumbnails on the contact sheet

The spec checks the names and types of fields (:class:`~formfind.errors.SpecError` naming the field), and, when
it is read, every value each variant with it would refuse: each form_find option (``[method]`` and the listed
values of ``method.<name>``) as form_find's options would on its own (``tol = 0``), the support rules' syntax
(:func:`formfind.supports.check_rule`), the loads and rise swept (a negative thickness; a random range at its
bounds), and each generator value swept that its structure refuses with every value of the other generator
parameters swept. What only some variants can tell (a rule that selects none of a mesh's vertices, an option that
clashes with another, a rise refused with one of the spans swept) is checked by the library when the variant
runs, and makes that variant's row an error.

Examples
--------
>>> from formfind.sweep import read_sweep_spec, expand_variants
>>> spec = read_sweep_spec({"base": {"structure": "pavilion-vault", "size": 80},
...                         "parameters": {"thickness": [0.05, 0.1], "supports": ["outer", "corners"]}})
>>> [v.label for v in expand_variants(spec)]
['thickness=0.05 supports=outer', 'thickness=0.05 supports=corners', 'thickness=0.1 supports=outer', \
'thickness=0.1 supports=corners']
>>> table = run_sweep(spec, "out/sweep", workers=0)          # doctest: +SKIP
>>> table.column("total_thrust")                              # doctest: +SKIP
"""
from __future__ import annotations

import argparse
import copy
import csv
import dataclasses
import datetime as _dt
import hashlib
import io
import itertools
import json
import logging
import math
import os
import re
import socket
import sys
import tempfile
import time
import tomllib
import traceback
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Callable

import numpy as np

from . import __version__
from .errors import FormfindInputError, LoadError, NumericalBreakdown, OptionError, SpecError
from .io import atomic_write_bytes, atomic_write_text, check_output_dir
from .loads import LoadCase
from .options import LENGTH_UNITS, UP_AXES, did_you_mean, flag
from .supports import _split_rule, check_rule

__all__ = [
    "SweepSpec",
    "Variant",
    "SweepResult",
    "read_sweep_spec",
    "expand_variants",
    "run_variant",
    "run_sweep",
    "write_table",
    "plot_sweep",
    "toml_dumps",
    "add_arguments",
    "main",
    "CORE_COLUMNS",
    "EXTRA_METRICS",
    "PARAMETER_NAMES",
]

log = logging.getLogger("formfind.sweep")

#: Columns every row has, after ``key``, ``label`` and the parameter columns.
CORE_COLUMNS = ("converged", "status", "iterations", "time_s", "deviation_max", "max_force", "total_thrust",
                "reaction_sum_x", "reaction_sum_y", "reaction_sum_z", "total_load", "error", "host", "worker",
                "wall_s", "result_dir", "thumbnail")
#: Scalar fields of the result summary that ``metrics`` may add as columns.
EXTRA_METRICS = ("residual_max_rel", "deviation_rms", "height_deviation_max", "plan_deviation_max",
                 "min_force_density", "max_force_density", "min_force", "rise", "n_vertices", "n_edges",
                 "n_faces", "n_fixed", "n_supports", "n_inactive_edges", "n_vanishing_edges", "evaluations",
                 "distance_estimate", "max_face_nonplanarity", "dual_closure_max", "thrust_scale",
                 "rejected_steps", "message", "method", "backend", "max_horizontal_reaction")
#: Swept parameter names (plus ``generator.<name>`` and ``method.<name>``).
PARAMETER_NAMES = ("structure", "size", "thickness", "unit_weight", "live_load", "supports", "rise")
_NUMERIC_COLUMNS = ("iterations", "time_s", "deviation_max", "max_force", "total_thrust", "reaction_sum_x",
                    "reaction_sum_y", "reaction_sum_z", "total_load", "wall_s")
_UNITS = {"total_thrust": "kN", "max_force": "kN", "min_force": "kN", "total_load": "kN", "time_s": "s",
          "wall_s": "s", "reaction_sum_x": "kN", "reaction_sum_y": "kN", "reaction_sum_z": "kN", "rise": "m",
          "max_horizontal_reaction": "kN", "deviation_max": "of diagonal", "deviation_rms": "of diagonal",
          "height_deviation_max": "of diagonal", "plan_deviation_max": "of diagonal",
          "min_force_density": "kN/m", "max_force_density": "kN/m"}
_TOP_FIELDS = ("name", "description", "base", "parameters", "sampling", "method", "metrics", "output", "plot")
_BASE_FIELDS = ("structure", "size", "generator", "parameters", "supports", "loads", "units", "noise", "plan_noise",
                "description", "source", "tags", "name", "up")
_FILE_FIELDS = ("units", "up")      # with base.structure or parameters.structure: how the mesh files are read
_OUTPUT_DEFAULTS = {"diagrams": True, "vtp": True, "thumbnail": True, "thumbnail_view": "iso",
                    "thumbnail_backend": "matplotlib", "thumbnail_size": [480, 360]}
_PLOT_DEFAULTS = {"metrics": ["total_thrust", "deviation_max"], "contact_sheet_max": 64}
_METHOD_SKIP = ("record_iterates",)
_MAX_GENERATOR_CHECKS = 256   # generator parameter combinations checked when a spec is read
_MAX_VARIANTS = 1_000_000
_SIG = 12  # significant digits kept for generated range values (0.1 * 3 is 0.3, not 0.30000000000000004)


# ================================================================================================ small helpers
def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _describe(x) -> str:
    return f"{type(x).__name__} {x!r}"


def _round_sig(x: float, digits: int = _SIG) -> float:
    return float(f"{float(x):.{digits}g}")


def _err(where: str, fieldname: str, msg: str) -> SpecError:
    return SpecError(f"{where}: field '{fieldname}' {msg}")


def _canonical(obj) -> str:
    """Canonical JSON of a variant (sorted keys, shortest float repr): the text that is hashed."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)


_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(k: str) -> str:
    return k if _BARE_KEY.match(k) else json.dumps(k)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # JSON string escapes are valid TOML basic-string escapes
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(str(k))} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {_describe(v)} as TOML")


def toml_dumps(data: dict) -> str:
    """Write a dict of TOML-representable values (str, int, float, bool, lists, dicts) as TOML text.

    Every top-level key becomes one ``key = value`` line; nested tables are written as inline tables, so
    ``tomllib.loads(toml_dumps(d)) == d`` for every such ``d`` (``None`` values are dropped).

    Examples
    --------
    >>> toml_dumps({"name": "a", "loads": {"thickness": 0.1, "point_loads": [{"vertex": 3, "fz": 5.0}]}})
    'name = "a"\\nloads = {thickness = 0.1, point_loads = [{vertex = 3, fz = 5.0}]}\\n'
    """
    def clean(v):
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items() if x is not None}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v
    return "".join(f"{_toml_key(str(k))} = {_toml_value(v)}\n" for k, v in clean(data).items())


# ================================================================================================ the spec
@dataclass(frozen=True)
class _Domain:
    """The values of one swept parameter: a discrete list, or a continuous range (random sampling only)."""

    name: str
    values: tuple | None = None  # discrete values
    low: float | None = None  # continuous range [low, high]
    high: float | None = None
    log: bool = False
    integer: bool = False

    def sample(self, rng: np.random.Generator):
        if self.values is not None:
            return self.values[int(rng.integers(len(self.values)))]
        if self.log:
            x = math.exp(rng.uniform(math.log(self.low), math.log(self.high)))
        else:
            x = rng.uniform(self.low, self.high)
        return int(round(x)) if self.integer else _round_sig(x, 6)


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep spec (see the module docstring for the fields).

    Attributes
    ----------
    name, description : str
    structures : dict
        ``{label: {"spec": dict, "where": str, "catalogue": name or None}}`` for the base structure and every
        value of the ``structure`` parameter: the structure spec read on the client (workers need no files).
    base_structure : str or None
        Label of the base structure (None when ``structure`` is swept and no base is given).
    base_size : int or None
        Target vertex count (None: the structure spec's ``size``).
    parameters : tuple of _Domain
        The swept parameters in spec order.
    mode : {"grid", "random"}
    samples : int or None
    seed : int
    method : dict
        Keyword arguments of :func:`formfind.thrust.form_find`.
    metrics : tuple of str
        Extra columns (EXTRA_METRICS).
    output, plot : dict
        With defaults filled in.
    source : str
        Where the spec came from (a path or ``"<dict>"``).
    raw : dict
        The spec as given.
    """

    name: str
    description: str
    structures: dict
    base_structure: str | None
    base_size: int | None
    parameters: tuple
    mode: str
    samples: int | None
    seed: int
    method: dict
    metrics: tuple
    output: dict
    plot: dict
    source: str
    raw: dict = field(repr=False)

    @property
    def parameter_names(self) -> list[str]:
        return [p.name for p in self.parameters]


def _thrust_option_fields() -> dict:
    from .thrust import ThrustOptions
    return {f.name: f for f in dataclasses.fields(ThrustOptions) if f.name not in _METHOD_SKIP}


def _check_method_value(where: str, fieldname: str, key: str, value, fields_: dict):
    """Type check of one form_find option, then ThrustOptions's own check of that value alone (``tol = 0``
    would otherwise be an error row in every variant); combinations are checked when the variant runs."""
    checked = _typed_method_value(where, fieldname, key, value, fields_)
    from .thrust import ThrustOptions
    try:
        ThrustOptions(**{key: checked})
    except FormfindInputError as exc:
        raise _err(where, fieldname, f"is refused: {exc}") from None
    return checked


def _typed_method_value(where: str, fieldname: str, key: str, value, fields_: dict):
    """The type check of :func:`_check_method_value`."""
    if key not in fields_:
        raise _err(where, fieldname, f"is not a form_find option{did_you_mean(key, fields_)}; valid: "
                                     f"{', '.join(fields_)}")
    default = fields_[key].default
    if key in ("rise", "time_limit"):
        if not _is_number(value):
            raise _err(where, fieldname, f"must be a number, got {_describe(value)}")
        return float(value)
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise _err(where, fieldname, f"must be true or false, got {_describe(value)}")
        return value
    if isinstance(default, int):
        if not isinstance(value, int) or isinstance(value, bool):
            raise _err(where, fieldname, f"must be an integer, got {_describe(value)}")
        return value
    if isinstance(default, float):
        if not _is_number(value):
            raise _err(where, fieldname, f"must be a number, got {_describe(value)}")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise _err(where, fieldname, f"must be a string, got {_describe(value)}")
        return value
    return value  # pragma: no cover - every ThrustOptions field has one of the types above


def _read_structure_text(text: str, where: str) -> dict:
    from .structures import read_spec

    class _Text:
        def read_text(self, encoding="utf-8"):
            return text

    read_spec(_Text(), where=where)  # validates: SpecError names the file and field
    return tomllib.loads(text)


def _inline_support_files(rule, base_dir: Path, where: str, fieldname: str):
    """Replace every ``file:PATH`` part of a support rule by the explicit index list it holds.

    Workers on a cluster may not see the client's files, so the client reads them. Non-string rules (a list of
    indices) are returned unchanged.
    """
    if not isinstance(rule, str) or "file:" not in rule.lower():
        return rule
    parts = []
    for part in _split_rule(rule):
        if not part.lower().startswith("file:"):
            parts.append(part)
            continue
        path = Path(part[5:].strip()).expanduser()
        if not path.is_absolute():
            path = base_dir / path
        try:
            lines = path.read_text(encoding="utf-8").splitlines()
        except OSError as exc:
            raise _err(where, fieldname, f"= {rule!r}: cannot read {path} ({exc.strerror or exc}); give an "
                                         f"existing file with one 0-based vertex index a line") from None
        vals = [s for s in (ln.split("#", 1)[0].strip() for ln in lines) if s]
        bad = [s for s in vals if not re.fullmatch(r"[+-]?\d+", s)]
        if bad or not vals:
            why = f"'{bad[0]}' is not a vertex index" if bad else "it lists no vertex index"
            raise _err(where, fieldname, f"= {rule!r}: {path}: {why}; the file holds one 0-based integer index "
                                         f"a line ('#' starts a comment)")
        parts.append(",".join(vals))
    return "+".join(parts)


def _structure_entry(value, base_dir: Path, where: str, fieldname: str, file_options: dict | None = None) -> dict:
    """Read a structure (catalogue name or spec path) on the client: ``{"spec", "where", "catalogue"}``; a mesh
    file is read with ``file_options`` (``units``, ``up``: :func:`_mesh_file_entry`)."""
    if not isinstance(value, str) or not value.strip():
        raise _err(where, fieldname, f"must be a catalogue name or the path of a structure spec, got "
                                     f"{_describe(value)}")
    from .structures import CATALOGUE_PACKAGE, names_a_mesh_file
    if names_a_mesh_file(base_dir / Path(value).expanduser()):
        return _mesh_file_entry(value, base_dir, where, fieldname, **(file_options or {}))
    if value.lower().endswith(".toml") or "/" in value or os.sep in value:
        path = Path(value).expanduser()
        if not path.is_absolute():
            path = base_dir / path
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise _err(where, fieldname, f"= {value!r}: cannot read {path} ({exc.strerror or exc}); give an "
                                         f"existing structure spec or a catalogue name") from None
        spec = _read_structure_text(text, str(path))
        catalogue = None
        spec_dir = path.parent
    else:
        entry = resources.files(CATALOGUE_PACKAGE) / f"{value}.toml"
        if not entry.is_file():
            from .structures import list_structures
            known = [s.name for s in list_structures()]
            raise _err(where, fieldname, f"= {value!r} is not in the catalogue{did_you_mean(value, known)} "
                                         f"({', '.join(known)}); or give the path of a .toml structure spec")
        spec = _read_structure_text(entry.read_text(encoding="utf-8"), f"catalogue spec {value}.toml")
        catalogue = value
        spec_dir = base_dir
    spec["supports"] = _inline_support_files(spec["supports"], spec_dir, where, f"{fieldname} (its supports)")
    return {"spec": spec, "where": value, "catalogue": catalogue}


def _mesh_file_entry(value: str, base_dir: Path, where: str, fieldname: str, units: str | None = None,
                     up: str | None = None) -> dict:
    """A mesh file (any format :func:`formfind.formats.read_mesh_file` reads, or ``.sss``) as a sweep structure,
    read once on the client: ``{"spec": None, "mesh": {...}, "where", "catalogue": None}``; the mesh travels in
    each variant's payload (vertices in m, faces, lines, supports: the file's marked ones or outer, its loads),
    so workers of a cluster need no shared files. ``units``, ``up``: the file's length unit (None: the unit it
    declares, else m) and up axis (``base.units``, ``base.up``; :func:`formfind.formats.read_mesh_file`)."""
    from .thrust import ThrustNetwork
    path = Path(value).expanduser()
    if not path.is_absolute():
        path = base_dir / path
    if not path.is_file():
        raise _err(where, fieldname, f"= {value!r}: no mesh file at {path}; give an existing mesh file, a "
                                     f"structure spec or a catalogue name")
    try:
        net = ThrustNetwork.from_file(path, units=units, up=up)
    except FormfindInputError as exc:
        raise _err(where, fieldname, f"= {value!r}: {exc}") from None
    mesh = net.mesh
    given = net.loads.given
    if given is not None:               # JSON has no NaN: a load not given (computed) travels as null
        given = np.where(np.isfinite(given), given, None).tolist()
    data = {"vertices": mesh.vertices.tolist(), "face_indices": mesh.face_indices.tolist(),
            "face_offsets": mesh.face_offsets.tolist(),
            "lines": np.asarray(mesh.lines, dtype=np.int64).reshape(-1, 2).tolist(),
            "supports": net.supports.tolist(), "given": given, "name": path.stem,
            "warnings": list(mesh.validation_warnings)}
    return {"spec": None, "mesh": data, "where": value, "catalogue": None}


def _inline_structure(base: dict, name: str, base_dir: Path, where: str) -> dict:
    """An inline structure spec from ``[base]`` with ``generator``: fill name/description, validate."""
    spec = {k: copy.deepcopy(v) for k, v in base.items() if k not in ("structure", "size")}
    spec.setdefault("name", name)
    spec.setdefault("description", f"base structure of sweep {name}")
    spec["size"] = base["size"] if isinstance(base.get("size"), int) else 400  # base.size is checked above
    if "supports" not in spec:
        spec["supports"] = "outer"
    spec["supports"] = _inline_support_files(spec["supports"], base_dir, where, "base.supports")
    try:
        text = toml_dumps(spec)
    except TypeError as exc:
        raise _err(where, "base", f"holds a value that is not TOML data ({exc})") from None
    try:
        _read_structure_text(text, f"{where} [base]")
    except SpecError as exc:
        msg = str(exc).replace(f"{where} [base]: field '", f"{where}: field 'base.")
        raise SpecError(msg) from None
    return {"spec": tomllib.loads(text), "where": "[base]", "catalogue": None}


def _domain(where: str, name: str, value, kind: str, mode: str) -> _Domain:
    """Parse the values of parameter ``name``; ``kind`` is number, integer, string, rule, structure or any."""
    fieldname = f"parameters.{name}"
    if isinstance(value, dict):
        if kind not in ("number", "integer"):
            raise _err(where, fieldname, "is not numeric: give a list of values instead of a range table")
        keys = set(value)

        def num(k):
            if not _is_number(value[k]):
                raise _err(where, f"{fieldname}.{k}", f"must be a number, got {_describe(value[k])}")
            return value[k]

        if keys <= {"min", "max", "log"} and {"min", "max"} <= keys:
            if mode != "random":
                raise _err(where, fieldname, "= {min, max} is a continuous range: use it with sampling.mode = "
                                             "'random', or give {start, stop, num} / {start, stop, step} for a grid")
            lo, hi = float(num("min")), float(num("max"))
            log_ = value.get("log", False)
            if not isinstance(log_, bool):
                raise _err(where, f"{fieldname}.log", f"must be true or false, got {_describe(log_)}")
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise _err(where, fieldname, f"needs finite min <= max, got min = {lo!r}, max = {hi!r}")
            if log_ and lo <= 0:
                raise _err(where, fieldname, f"with log = true needs min > 0, got {lo!r}")
            return _Domain(name, low=lo, high=hi, log=log_, integer=kind == "integer")
        if keys == {"start", "stop", "num"}:
            start, stop = float(num("start")), float(num("stop"))
            n = value["num"]
            if not isinstance(n, int) or isinstance(n, bool) or n < 1:
                raise _err(where, f"{fieldname}.num", f"must be an integer >= 1, got {_describe(n)}")
            vals = np.linspace(start, stop, n)
        elif keys == {"start", "stop", "step"}:
            start, stop, step = float(num("start")), float(num("stop")), float(num("step"))
            if not (math.isfinite(step) and step != 0 and (stop - start) / step >= 0):
                raise _err(where, f"{fieldname}.step", f"= {step!r} does not lead from start = {start!r} to "
                                                       f"stop = {stop!r}")
            count = int(math.floor((stop - start) / step + 1e-9)) + 1
            if count > _MAX_VARIANTS:
                raise _err(where, fieldname, f"makes {count} values; use a larger step")
            vals = start + step * np.arange(count)
        else:
            raise _err(where, fieldname, f"range table has fields {sorted(keys)}; give {{start, stop, num}}, "
                                         f"{{start, stop, step}} or (random sampling) {{min, max[, log]}}")
        if not np.all(np.isfinite(vals)):
            raise _err(where, fieldname, "range must have finite start, stop and step")
        values = [int(round(v)) for v in vals] if kind == "integer" else [_round_sig(v) for v in vals]
    else:
        values = list(value) if isinstance(value, list) else [value]
        if not values:
            raise _err(where, fieldname, "is an empty list; give at least one value")
    out = []
    for k, v in enumerate(values):
        item = f"{fieldname}[{k}]" if isinstance(value, list) else fieldname
        if kind == "number":
            if not _is_number(v):
                raise _err(where, item, f"must be a number, got {_describe(v)}")
            v = float(v)
        elif kind == "integer":
            if not isinstance(v, int) or isinstance(v, bool):
                raise _err(where, item, f"must be an integer, got {_describe(v)}")
        elif kind in ("string", "structure"):
            if not isinstance(v, str) or not v.strip():
                raise _err(where, item, f"must be a non-empty string, got {_describe(v)}")
        elif kind == "rule":
            if isinstance(v, list):
                if not v or not all(isinstance(i, int) and not isinstance(i, bool) for i in v):
                    raise _err(where, item, f"as a list must hold integer vertex indices, got {v!r}")
                v = ",".join(str(i) for i in v)
            elif not isinstance(v, str) or not v.strip():
                raise _err(where, item, f"must be a support rule string such as \"outer\" or \"corners\", got "
                                        f"{_describe(v)}")
            else:
                try:
                    check_rule(v)
                except OptionError as exc:
                    raise _err(where, item, f"= {v!r}: {exc}") from None
        elif kind == "bool":
            if not isinstance(v, bool):
                raise _err(where, item, f"must be true or false, got {_describe(v)}")
        if v not in out:
            out.append(v)
    return _Domain(name, values=tuple(out), integer=kind == "integer")


def _check_swept_numbers(where: str, pname: str, value, d: _Domain, fields_: dict) -> None:
    """Refuse a swept load or rise that every variant with it would refuse (a negative thickness, a zero rise)
    while the spec is read, naming the value, rather than as an error row of each such variant. A random range is
    checked at its bounds."""
    if d.values is not None:
        items = [(f"parameters.{pname}[{k}]" if isinstance(value, list) else f"parameters.{pname}", v)
                 for k, v in enumerate(d.values)]
    else:
        items = [(f"parameters.{pname}.min", d.low), (f"parameters.{pname}.max", d.high)]
    for item, v in items:
        if pname == "rise":
            _check_method_value(where, item, "rise", v, fields_)
            continue
        try:
            LoadCase(**{pname: v})
        except LoadError as exc:
            raise _err(where, item, f"is refused: {exc}") from None


def _check_generator_values(where: str, label: str, spec: dict, gen_params: list[_Domain]) -> None:
    """Refuse a swept generator value that structure ``label`` refuses with every value of the other swept
    generator parameters (``generator.rise = -1``, ``generator.profile = "gothic"``), which would make each of its
    variants an error row. The structure's spec is read and generated at the smallest size for each combination
    (at most ``_MAX_GENERATOR_CHECKS``); a refusal counts against the parameter it names. A value refused only with
    some of the others (a circular rise above half of one swept span) is left to those variants' rows; a continuous
    random range is not checked."""
    from .structures import MIN_SIZE, generate
    if any(d.values is None for d in gen_params) or \
            math.prod(len(d.values) for d in gen_params) > _MAX_GENERATOR_CHECKS:
        return
    base = dict(spec.get("parameters", {}))
    keys = [d.name[len("generator."):] for d in gen_params]
    refused: dict[tuple[str, str], str] = {}      # (parameter, canonical value) -> the refusal, past its field
    accepted: set[tuple[str, str]] = set()
    for combo in itertools.product(*(d.values for d in gen_params)):
        pairs = {(k, _canonical(v)) for k, v in zip(keys, combo)}
        if pairs <= accepted:
            continue
        trial = {**spec, "parameters": {**base, **dict(zip(keys, combo))}}
        try:
            _read_structure_text(toml_dumps(trial), f"structure {label}")   # the parameters' types
            generate(spec["generator"], MIN_SIZE, **trial["parameters"])     # their values
        except SpecError as exc:
            named = re.search(r"field 'parameters\.([^']+)' (.*)", str(exc), re.S)
            if named and named.group(1) in keys:
                key = named.group(1)
                refused.setdefault((key, _canonical(trial["parameters"][key])), named.group(2))
        except Exception:          # anything else is the variant's to report (its row), not the spec's: no verdict
            continue
        else:
            accepted |= pairs
    others = " with every value of the other generator parameters swept" if len(keys) > 1 else ""
    for key, d in zip(keys, gen_params):
        for v in d.values:
            why = refused.get((key, _canonical(v)))
            if why is not None and (key, _canonical(v)) not in accepted:
                raise _err(where, f"parameters.{d.name}", f"= {v!r} is refused by structure {label}{others}: its "
                                                          f"parameters.{key} {why}")


def _plain(value):
    """A copy of a spec given as a dict with numpy arrays as lists and numpy scalars as Python numbers (what the
    same spec read from TOML or JSON holds); everything else as it is, for the checks to name."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()] if value.ndim else value.item()
    if isinstance(value, np.generic):
        return value.item()
    return copy.deepcopy(value)


_SAMPLE_COUNT_NAMES = ("n", "num", "number", "count", "n_samples", "num_samples", "size")  # [sampling] typos
_MESH_FILE_NAMES = ("mesh", "file", "path", "input", "mesh_file", "filename")   # [base] names of a mesh file


def read_sweep_spec(source, base_dir=None) -> SweepSpec:
    """Read and validate a sweep spec.

    Parameters
    ----------
    source : str, path-like or dict
        A ``.toml`` or ``.json`` file, or the parsed spec as a dict.
    base_dir : path-like, optional
        Folder that relative structure-spec and ``file:`` paths are relative to (default: the spec file's folder,
        or the current folder for a dict).

    Returns
    -------
    SweepSpec

    Raises
    ------
    SpecError
        The file cannot be read or parsed, or a field is unknown, missing or of the wrong type; the message names
        the file and the field (e.g. ``field 'parameters.thickness[1]' must be a number``).
    """
    if isinstance(source, SweepSpec):
        return source
    if not isinstance(source, (dict, str, os.PathLike)):     # None gave a raw TypeError from pathlib
        raise SpecError(f"a sweep spec is a .toml / .json path, a dict or a SweepSpec, not {type(source).__name__}")
    if isinstance(source, dict):
        raw = _plain(source)     # numpy arrays and scalars of a script (np.linspace(...)) as lists and numbers
        where = "sweep spec"
        bdir = Path(base_dir) if base_dir is not None else Path.cwd()
        default_name = "sweep"
    else:
        path = Path(source).expanduser()
        where = str(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise SpecError(f"{path}: cannot read the sweep spec ({exc.strerror or exc}); give the path of a "
                            f".toml or .json sweep spec") from None
        if path.suffix.lower() == ".json":
            try:
                raw = json.loads(text)
            except json.JSONDecodeError as exc:
                raise SpecError(f"{path}: not valid JSON ({exc}); fix the syntax") from None
        else:
            try:
                raw = tomllib.loads(text)
            except tomllib.TOMLDecodeError as exc:
                raise SpecError(f"{path}: not valid TOML ({exc}); fix the syntax") from None
        bdir = Path(base_dir) if base_dir is not None else path.parent
        default_name = path.stem
    if not isinstance(raw, dict):
        raise SpecError(f"{where}: a sweep spec is a table of fields, got {_describe(raw)}")
    unknown = [k for k in raw if k not in _TOP_FIELDS]
    if unknown and "base" not in raw:       # another kind of file: say which ("field 'source' is not a sweep
        if "generator" in raw:              # spec field" for a structure spec)
            raise SpecError(f"{where} is a structure spec (it has 'generator'), not a sweep spec: solve it with "
                            f"formfind solve {where}, or sweep it from a sweep spec whose [base] has "
                            f"structure = \"{where}\"")
        if "schema_version" in raw and "kind" in raw:
            raise SpecError(f"{where} is a formfind result record, not a sweep spec: a sweep spec has [base] (the "
                            f"structure) and [parameters] (the values to sweep)")
    if unknown:
        raise _err(where, unknown[0], f"is not a sweep spec field{did_you_mean(unknown[0], _TOP_FIELDS)}; valid: "
                                      f"{', '.join(_TOP_FIELDS)}")
    name = raw.get("name", default_name)
    description = raw.get("description", "")
    for key, val in (("name", name), ("description", description)):
        if not isinstance(val, str):
            raise _err(where, key, f"must be a string, got {_describe(val)}")
    for key in ("base", "parameters", "sampling", "method", "output", "plot"):
        if key in raw and not isinstance(raw[key], dict):
            raise _err(where, key, f"must be a table ([{key}]), got {_describe(raw[key])}")
    # ---- sampling
    sampling = raw.get("sampling", {})
    bad = [k for k in sampling if k not in ("mode", "samples", "seed")]
    if bad:
        # a count by another name (a range's ``num``, numpy's ``n``) is nowhere near 'samples' for difflib
        hint = (" (the number of random variants is 'samples')" if bad[0] in _SAMPLE_COUNT_NAMES
                else did_you_mean(bad[0], ("mode", "samples", "seed")))
        raise _err(where, f"sampling.{bad[0]}", f"is not a sampling field{hint}; valid: mode, samples, seed")
    mode = sampling.get("mode", "grid")
    if mode not in ("grid", "random"):
        raise _err(where, "sampling.mode", f"must be 'grid' or 'random', got {_describe(mode)}")
    samples = sampling.get("samples")
    if mode == "random":
        if not isinstance(samples, int) or isinstance(samples, bool) or not 1 <= samples <= _MAX_VARIANTS:
            raise _err(where, "sampling.samples", f"must be an integer in 1..{_MAX_VARIANTS} for random sampling, "
                                                  f"got {_describe(samples)}")
    elif samples is not None:
        raise _err(where, "sampling.samples", "is only used with mode = 'random'; remove it or set the mode")
    seed = sampling.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise _err(where, "sampling.seed", f"must be a non-negative integer, got {_describe(seed)}")
    # ---- base and structures
    base = raw.get("base", {})
    bad = [k for k in base if k not in _BASE_FIELDS]
    if bad:
        from .structures import SPEC_LOAD_FIELDS
        if bad[0] in SPEC_LOAD_FIELDS:      # a load given flat in [base]: it belongs in [base.loads]
            raise _err(where, f"base.{bad[0]}", f"is a load: write it under [base.loads] ({bad[0]} = ...), or sweep "
                                                f"it under [parameters]")
        if bad[0] in _MESH_FILE_NAMES:      # the mesh file of a sweep is its structure, as formfind solve FILE
            raise _err(where, f"base.{bad[0]}", f"is not a base field: a mesh file is the base structure, "
                                                f"structure = \"{base[bad[0]]}\" (a path relative to the spec)")
        raise _err(where, f"base.{bad[0]}", f"is not a base field{did_you_mean(bad[0], _BASE_FIELDS)}; valid: "
                                            f"{', '.join(_BASE_FIELDS)}")
    base_size = base.get("size")
    if base_size is not None and (not isinstance(base_size, int) or isinstance(base_size, bool) or base_size < 10):
        raise _err(where, "base.size", f"must be an integer vertex count >= 10, got {_describe(base_size)}")
    params_raw = raw.get("parameters", {})
    structures: dict[str, dict] = {}
    base_structure = None
    if "structure" in base and "generator" in base:
        raise _err(where, "base.generator", "and 'base.structure' exclude each other: name a structure, or "
                                            "describe one inline with generator = NAME")
    file_options = {}
    if "generator" not in base:     # units and up: how the mesh files swept are read (checked against them below)
        for key, allowed in (("units", LENGTH_UNITS), ("up", UP_AXES)):
            if key in base:
                if base[key] not in allowed:
                    raise _err(where, f"base.{key}", f"must be one of {', '.join(allowed)} (the mesh files' "
                                                     f"{'length unit' if key == 'units' else 'up axis'}), got "
                                                     f"{_describe(base[key])}")
                file_options[key] = base[key]
    elif "up" in base:
        raise _err(where, "base.up", "is the up axis of a mesh file; an inline structure (base.generator) is "
                                     "generated z up: drop it")
    if "structure" in base:
        other = [k for k in base if k not in ("structure", "size", *_FILE_FIELDS)]
        if other:
            raise _err(where, f"base.{other[0]}", "belongs to an inline structure (base.generator); with "
                                                  "base.structure, sweep it under [parameters] instead")
        structures[base["structure"] if isinstance(base["structure"], str) else "?"] = \
            _structure_entry(base["structure"], bdir, where, "base.structure", file_options)
        base_structure = base["structure"]
    elif "generator" in base:
        structures["[base]"] = _inline_structure(base, name, bdir, where)
        base_structure = "[base]"
    elif "structure" not in params_raw:
        raise _err(where, "base", "is missing: give base.structure (a catalogue name or a structure spec path), "
                                  "base.generator (an inline structure), or sweep parameters.structure")
    # ---- method
    fields_ = _thrust_option_fields()
    method = {}
    for key, value in raw.get("method", {}).items():
        method[key] = _check_method_value(where, f"method.{key}", key, value, fields_)
    # ---- parameters
    domains = []
    for pname, value in params_raw.items():
        if pname == "structure":
            d = _domain(where, pname, value, "structure", mode)
            for k, sv in enumerate(d.values):
                if sv not in structures:
                    structures[sv] = _structure_entry(sv, bdir, where, f"parameters.structure[{k}]",
                                                      file_options)
        elif pname == "size":
            d = _domain(where, pname, value, "integer", mode)
        elif pname in ("thickness", "unit_weight", "live_load", "rise"):
            d = _domain(where, pname, value, "number", mode)
            _check_swept_numbers(where, pname, value, d, fields_)
        elif pname == "supports":
            d = _domain(where, pname, value, "rule", mode)
            d = dataclasses.replace(d, values=tuple(
                _inline_support_files(v, bdir, where, f"parameters.supports[{k}]") for k, v in enumerate(d.values)))
        elif pname.startswith("generator.") and len(pname) > len("generator."):
            d = _domain(where, pname, value, "any", mode) if not isinstance(value, dict) else \
                _domain(where, pname, value, "number", mode)
        elif pname.startswith("method.") and pname[len("method."):] in fields_:
            key = pname[len("method."):]
            default = fields_[key].default
            kind = ("number" if key in ("rise", "time_limit") or isinstance(default, float) and
                    not isinstance(default, bool) else "bool" if isinstance(default, bool) else
                    "integer" if isinstance(default, int) else "string")
            d = _domain(where, pname, value, kind, mode)
            for k, v in enumerate(d.values or ()):
                _check_method_value(where, f"parameters.{pname}[{k}]", key, v, fields_)
        elif pname.startswith("method."):
            raise _err(where, f"parameters.{pname}", f"is not a form_find option"
                                                     f"{did_you_mean(pname, ['method.' + k for k in fields_])}; "
                                                     f"valid: {', '.join('method.' + k for k in fields_)}")
        else:
            raise _err(where, f"parameters.{pname}", f"is not a sweep parameter"
                                                     f"{did_you_mean(pname, PARAMETER_NAMES)}; valid: "
                                                     f"{', '.join(PARAMETER_NAMES)}, generator.<name>, "
                                                     f"method.<name>")
        domains.append(d)
    if not domains:
        raise _err(where, "parameters", "is empty: give at least one parameter to sweep, e.g. "
                                        "thickness = [0.05, 0.1]")
    # the structures the variants use: the swept ones, else the base; a size and generator parameters apply to
    # the generated ones (a mesh file is used as it is), so a sweep needs at least one of those to take them
    swept = next((d.values for d in domains if d.name == "structure"), None)
    used = {label: structures[label] for label in (swept if swept is not None else [base_structure])}
    meshes = [label for label, entry in used.items() if entry["spec"] is None]
    generated = [label for label in used if label not in meshes]
    if file_options and not meshes:
        key = next(iter(file_options))
        raise _err(where, f"base.{key}", f"is how the mesh files swept are read, but no structure swept is a mesh "
                                         f"file (catalogue structures and specs are generated in metres, z up): "
                                         f"drop it")
    gen_params = [d for d in domains if d.name.startswith("generator.")]
    if gen_params:
        import inspect
        from .structures import GENERATORS
        if not generated:
            raise _err(where, f"parameters.{gen_params[0].name}", f"applies to generated structures; {meshes[0]} "
                                                                  f"is a mesh file, used as it is")
        for label in generated:
            gen = used[label]["spec"]["generator"]
            accepted = [k for k, p in inspect.signature(GENERATORS[gen]).parameters.items()
                        if p.kind is inspect.Parameter.KEYWORD_ONLY]
            for d in gen_params:
                key = d.name[len("generator."):]
                if key not in accepted:
                    raise _err(where, f"parameters.{d.name}", f"is not a parameter of generator '{gen}' (structure "
                                                              f"{label}){did_you_mean(key, accepted)}; it accepts "
                                                              f"{', '.join(accepted)}")
            _check_generator_values(where, label, used[label]["spec"], gen_params)
    face_loads = [d.name for d in domains if d.name in ("thickness", "unit_weight")]
    if face_loads and generated and not meshes:
        # a line network (the arch) has no faces to weigh: every variant would be an error row
        from .structures import MIN_SIZE, generate
        lines_only = []
        for label in generated:
            spec_ = used[label]["spec"]
            try:
                _, faces, _ = generate(spec_["generator"], MIN_SIZE, **spec_.get("parameters", {}))
            except Exception:       # the structure's own refusal is its variants' to report
                break
            if len(faces):
                break
            lines_only.append(label)
        else:
            what = "is a line network" if len(lines_only) == 1 else "are line networks"
            raise _err(where, f"parameters.{face_loads[0]}",
                       f"sets the self-weight of faces, and {', '.join(lines_only)} {what} (its loads are its line "
                       f"load and point loads): every variant would refuse it; sweep another parameter")
    if not generated and (base_size is not None or any(d.name == "size" for d in domains)):
        raise _err(where, "base.size" if base_size is not None else "parameters.size",
                   f"sets the vertex count of generated structures; {meshes[0]} is a mesh file, used as it is: "
                   f"drop the size")
    # ---- metrics, output, plot
    metrics = raw.get("metrics", [])
    if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
        raise _err(where, "metrics", f"must be a list of metric names, got {_describe(metrics)}")
    for k, m in enumerate(metrics):
        if m not in EXTRA_METRICS and m not in CORE_COLUMNS:
            raise _err(where, f"metrics[{k}]", f"= {m!r} is not a metric; valid: {', '.join(EXTRA_METRICS)} "
                                               f"(the core columns {', '.join(CORE_COLUMNS)} are always written)")
    metrics = tuple(m for m in dict.fromkeys(metrics) if m not in CORE_COLUMNS)
    output = dict(_OUTPUT_DEFAULTS)
    for key, value in raw.get("output", {}).items():
        if key not in _OUTPUT_DEFAULTS:
            raise _err(where, f"output.{key}", f"is not an output field{did_you_mean(key, _OUTPUT_DEFAULTS)}; "
                                               f"valid: {', '.join(_OUTPUT_DEFAULTS)}")
        default = _OUTPUT_DEFAULTS[key]
        if isinstance(default, bool) and not isinstance(value, bool):
            raise _err(where, f"output.{key}", f"must be true or false, got {_describe(value)}")
        if key == "thumbnail_view" and value not in ("iso", "top", "front"):
            raise _err(where, f"output.{key}", f"must be 'iso', 'top' or 'front', got {_describe(value)}")
        if key == "thumbnail_backend" and value not in ("auto", "pyvista", "matplotlib"):
            raise _err(where, f"output.{key}", f"must be 'matplotlib', 'pyvista' or 'auto', got {_describe(value)}")
        if key == "thumbnail_size" and not (isinstance(value, list) and len(value) == 2 and all(
                isinstance(v, int) and not isinstance(v, bool) and 16 <= v <= 4096 for v in value)):
            raise _err(where, f"output.{key}", f"must be [width, height] in pixels (16..4096), got {_describe(value)}")
        output[key] = value
    plot = copy.deepcopy(_PLOT_DEFAULTS)
    for key, value in raw.get("plot", {}).items():
        if key not in _PLOT_DEFAULTS:
            raise _err(where, f"plot.{key}", f"is not a plot field{did_you_mean(key, _PLOT_DEFAULTS)}; valid: "
                                             f"{', '.join(_PLOT_DEFAULTS)}")
        if key == "metrics":
            numeric = set(_NUMERIC_COLUMNS) | {m for m in EXTRA_METRICS if m not in ("message", "method", "backend")}
            if not isinstance(value, list) or not value or not all(isinstance(m, str) and m in numeric
                                                                   for m in value):
                raise _err(where, "plot.metrics", f"must be a non-empty list of numeric columns "
                                                  f"({', '.join(sorted(numeric))}), got {_describe(value)}")
        if key == "contact_sheet_max" and (not isinstance(value, int) or isinstance(value, bool) or value < 0):
            raise _err(where, "plot.contact_sheet_max", f"must be an integer >= 0, got {_describe(value)}")
        plot[key] = value
    spec = SweepSpec(name=name, description=description, structures=structures, base_structure=base_structure,
                     base_size=base_size, parameters=tuple(domains), mode=mode, samples=samples, seed=seed,
                     method=method, metrics=metrics, output=output, plot=plot, source=where, raw=raw)
    if mode == "grid":
        total = math.prod(len(d.values) for d in domains)
        if total > _MAX_VARIANTS:
            raise _err(where, "parameters", f"make {total} grid variants (more than {_MAX_VARIANTS}); use fewer "
                                            f"values or sampling.mode = 'random'")
    return spec


# ================================================================================================ variants
@dataclass(frozen=True)
class Variant:
    """One run of a sweep.

    Attributes
    ----------
    index : int
        Position in the sweep (the row order of the table).
    key : str
        16 hex digits of the SHA-256 of ``payload`` (which includes the formfind version).
    label : str
        ``name=value`` of the swept parameters.
    params : dict
        Swept parameter values, by name.
    payload : dict
        Everything a worker needs (JSON data only): the structure spec, size, generator parameters, supports,
        loads, form_find options, thumbnail settings, the formfind version.
    """

    index: int
    key: str
    label: str
    params: dict
    payload: dict = field(repr=False)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def expand_variants(spec: SweepSpec) -> list[Variant]:
    """The variants of a sweep, in table order (grid: first parameter slowest; random: sample order).

    Duplicate variants (same key) are kept once. Parameters are applied on top of the base: ``structure`` picks
    the structure spec, ``size`` the target vertex count, ``generator.<name>`` a generator parameter,
    ``thickness``/``unit_weight``/``live_load`` the loads, ``supports`` the support rule, ``rise`` and
    ``method.<name>`` the form_find options.
    """
    spec = read_sweep_spec(spec)
    if spec.mode == "grid":
        combos = itertools.product(*(d.values for d in spec.parameters))
    else:
        rng = np.random.default_rng(spec.seed)
        combos = ([d.sample(rng) for d in spec.parameters] for _ in range(spec.samples))
    out, seen = [], set()
    thumb = None
    if spec.output["thumbnail"]:
        thumb = {"view": spec.output["thumbnail_view"], "backend": spec.output["thumbnail_backend"],
                 "size": list(spec.output["thumbnail_size"])}
    for combo in combos:
        params = dict(zip(spec.parameter_names, combo))
        label_s = params.get("structure", spec.base_structure)
        entry = spec.structures[label_s]
        if entry["spec"] is None:
            # a mesh file is used as it is: the size and generator parameters of the generated structures swept
            # with it do not apply (None in its rows), and its variants along them are one variant
            params = {k: None if k == "size" or k.startswith("generator.") else v for k, v in params.items()}
        payload = {"formfind": __version__, "structure": {"spec": entry["spec"], "where": entry["where"],
                                                           **({"mesh": entry["mesh"]} if "mesh" in entry else {})},
                   "size": spec.base_size if entry["spec"] is not None else None, "generator": {},
                   "supports": None, "loads": {},
                   "options": dict(spec.method), "thumbnail": thumb}
        for name, value in params.items():
            if value is None:
                continue
            if name == "size":
                payload["size"] = value
            elif name in ("thickness", "unit_weight", "live_load"):
                payload["loads"][name] = value
            elif name == "supports":
                payload["supports"] = value
            elif name == "rise":
                payload["options"]["rise"] = value
            elif name.startswith("generator."):
                payload["generator"][name[len("generator."):]] = value
            elif name.startswith("method."):
                payload["options"][name[len("method."):]] = value
        key = hashlib.sha256(_canonical(payload).encode("utf-8")).hexdigest()[:16]
        if key in seen:
            continue
        seen.add(key)
        label = " ".join(f"{k}={_fmt(v)}" for k, v in params.items() if v is not None)
        out.append(Variant(index=len(out), key=key, label=label, params=params, payload=payload))
    return out


# ================================================================================================ the worker
def _worker_address() -> str:
    try:
        from distributed import get_worker
        return get_worker().address
    except Exception:  # not on a Dask worker (serial run) or distributed not installed
        return "local"


def _build_network(payload: dict):
    """ThrustNetwork of a variant: a mesh file's mesh from the payload, or the structure spec generated; then the
    variant's supports and loads."""
    if payload["structure"].get("mesh") is not None:
        net = _mesh_network(payload["structure"]["mesh"])
    else:
        net = _generated_network(payload)
    weighing = [name for name in ("thickness", "unit_weight") if name in payload["loads"]]
    if weighing and not net.mesh.n_faces:
        # a sweep of an arch's thickness gave the same network for every value, the parameter ignored
        raise OptionError(f"{' and '.join(weighing)} set{'' if len(weighing) > 1 else 's'} the self-weight of "
                          f"faces, and this structure has none (a line network: its loads are its line load and "
                          f"point loads); sweep another parameter")
    return net.replaced(supports=payload["supports"], **payload["loads"])


def _mesh_network(data: dict):
    """The ThrustNetwork of a mesh-file structure's payload (:func:`_mesh_file_entry`)."""
    from .mesh import PolygonMesh
    from .thrust import ThrustNetwork
    # the client read and validated the file (re-oriented, its warnings noted): the same mesh, not validated
    # again on every variant, with the warnings of reading it for every variant's result.json
    mesh = PolygonMesh(np.asarray(data["vertices"], dtype=np.float64),
                       np.asarray(data["face_offsets"], dtype=np.int64),
                       np.asarray(data["face_indices"], dtype=np.int64),
                       np.asarray(data["lines"], dtype=np.int64).reshape(-1, 2), tuple(data["warnings"]))
    given = None if data["given"] is None else np.array(data["given"], dtype=np.float64)   # null -> NaN
    return ThrustNetwork(mesh, np.asarray(data["supports"], dtype=np.int64), LoadCase(given=given),
                         name=data["name"])


def _generated_network(payload: dict):
    """The ThrustNetwork of a generated structure's payload (its spec written to a private temporary file)."""
    from .structures import load_structure
    from .thrust import ThrustNetwork
    spec = copy.deepcopy(payload["structure"]["spec"])
    if payload["generator"]:
        spec.setdefault("parameters", {}).update(payload["generator"])
    with tempfile.TemporaryDirectory(prefix="formfind-sweep-") as tmp:
        path = Path(tmp) / f"{spec.get('name', 'structure')}.toml"
        path.write_text(toml_dumps(spec), encoding="utf-8")
        try:
            st = load_structure(path, size=payload["size"])
        except FormfindInputError as exc:
            # name the structure as the user wrote it, not the private temporary file
            raise type(exc)(str(exc).replace(str(path), f"structure {payload['structure']['where']}")) from None
    return ThrustNetwork.from_structure(st)


def _thumbnail_png(result, thumb: dict) -> bytes:
    from . import viz
    with tempfile.TemporaryDirectory(prefix="formfind-thumb-") as tmp:
        path = Path(tmp) / "thumbnail.png"
        viz.render_network(path, result.mesh, result.vertices, result.forces["force"], result.supports,
                           reactions=result.reactions, view=thumb["view"], backend=thumb["backend"],
                           size=tuple(thumb["size"]), title=f"{result.status}, {result.iterations} it")
        return path.read_bytes()


def run_variant(payload: dict) -> dict:
    """Run one variant (on a worker or in this process) and return its data; never raises for a bad variant.

    Parameters
    ----------
    payload : dict
        :attr:`Variant.payload`.

    Returns
    -------
    dict
        ``ok`` (bool); when ok: ``result`` (the :class:`~formfind.results.ThrustResult`), ``summary`` (its
        ``result.json`` dict, whose ``total_thrust`` is the sum over supports of the horizontal reaction
        magnitude ``|(rx, ry)|`` in kN, and ``max_horizontal_reaction``), ``png`` (thumbnail bytes or None); else
        ``error`` (one line: the exception type and message) and ``traceback``. Always ``host``, ``worker``,
        ``pid``, ``wall_s``, ``formfind`` (the worker's version).
    """
    t0 = time.perf_counter()
    out = {"host": socket.gethostname(), "worker": _worker_address(), "pid": os.getpid(),
           "formfind": __version__, "ok": False}
    try:
        if payload.get("formfind") != __version__:
            raise OptionError(f"this worker runs formfind {__version__} but the client {payload.get('formfind')}; "
                              f"install the same formfind on every worker")
        from .thrust import form_find
        net = _build_network(payload)
        options = dict(payload["options"])
        result = form_find(net, **options)
        if result.iterates is not None:
            result.iterates = None
        summary = result.summary()      # with total_thrust and max_horizontal_reaction (kN)
        png = None
        if payload.get("thumbnail"):
            try:
                png = _thumbnail_png(result, payload["thumbnail"])
            except Exception as exc:  # a picture never costs the result
                summary["warnings"].append(f"thumbnail not drawn: {exc}")
        out.update(ok=True, result=result, summary=summary, png=png)
    except Exception as exc:  # every failure of a variant becomes its row
        msg = " ".join(str(exc).split())
        out.update(error=f"{type(exc).__name__}: {msg}", traceback=traceback.format_exc(),
                   input_error=isinstance(exc, (FormfindInputError, NumericalBreakdown)))
    out["wall_s"] = time.perf_counter() - t0
    return out


# ================================================================================================ the client
@dataclass
class SweepResult:
    """The table of a sweep and what was done.

    Attributes
    ----------
    rows : list of dict
        One per variant in table order (``columns`` keys); variants not done yet (an interrupted sweep) are
        absent.
    columns : list of str
    outdir : Path
    n_variants, n_run, n_skipped, n_failed : int
        Variants in the spec; run now; skipped (done by an earlier run); rows with an error.
    interrupted : bool
    files : dict
        ``csv``, ``parquet``, ``summary_plot``, ``contact_sheet``, ``spec``: paths written (None if not).
    time_s : float
    """

    rows: list
    columns: list
    outdir: Path
    n_variants: int
    n_run: int
    n_skipped: int
    n_failed: int
    interrupted: bool
    files: dict
    time_s: float

    def __repr__(self) -> str:
        """One line (the dataclass default printed every row): what was run and where the table is."""
        return (f"<SweepResult {self.outdir}: {self.counts_text()}"
                + (", interrupted" if self.interrupted else "") + f", {self.time_s:.1f} s>")

    @property
    def n_converged(self) -> int:
        """The rows that converged."""
        return sum(1 for r in self.rows if r.get("converged"))

    def counts_text(self) -> str:
        """``"4 variants, 4 run, 0 already done, 3 converged, 1 failed"`` ("1 variant" for one), for the repr
        and ``formfind sweep``'s last line."""
        return (f"{self.n_variants} variant{'' if self.n_variants == 1 else 's'}, {self.n_run} run, "
                f"{self.n_skipped} already done, {self.n_converged} converged, {self.n_failed} failed")

    def column(self, name: str) -> np.ndarray:
        """One column as an array (float with NaN for missing values when numeric, else object)."""
        if name not in self.columns:
            raise OptionError(f"no column {name!r}; columns: {', '.join(self.columns)}")
        vals = [r.get(name) for r in self.rows]
        if all(v is None or _is_number(v) for v in vals):
            return np.array([np.nan if v is None else float(v) for v in vals])
        return np.array(vals, dtype=object)


def _columns(spec: SweepSpec) -> list[str]:
    return ["key", "label", *spec.parameter_names, *CORE_COLUMNS[:-2], *spec.metrics, *CORE_COLUMNS[-2:]]


def _cell(v):
    if isinstance(v, (list, tuple)):
        return ",".join(str(x) for x in v)
    if isinstance(v, (np.floating,)):
        return float(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.bool_,)):
        return bool(v)
    return v


def _row(spec: SweepSpec, variant: Variant, record: dict) -> dict:
    s = record.get("summary") or {}
    rs = s.get("reaction_sum") or [None, None, None]
    row = {"key": variant.key, "label": variant.label}
    row.update({k: _cell(v) for k, v in variant.params.items()})
    row.update({
        "converged": bool(s.get("converged", False)),
        "status": s.get("status", "error") if record["ok"] else "error",
        "iterations": s.get("iterations"),
        "time_s": s.get("time_s"),
        "deviation_max": s.get("deviation_max"),
        "max_force": s.get("max_force"),
        "total_thrust": s.get("total_thrust"),
        "reaction_sum_x": rs[0], "reaction_sum_y": rs[1], "reaction_sum_z": rs[2],
        "total_load": s.get("total_load"),
        "error": record.get("error") or "",
        "host": record.get("host", ""),
        "worker": record.get("worker", ""),
        "wall_s": record.get("wall_s"),
    })
    for m in spec.metrics:
        row[m] = _cell(s.get(m))
    row["result_dir"] = record.get("result_dir") or ""
    row["thumbnail"] = record.get("thumbnail") or ""
    return row


def _csv_text(columns: list[str], rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow(["" if r.get(c) is None else repr(r[c]) if isinstance(r.get(c), float) else r[c]
                    for c in columns])
    return buf.getvalue()


def write_table(outdir, columns: list[str], rows: list[dict]) -> dict:
    """Write ``sweep.csv`` (always) and ``sweep.parquet`` (when pyarrow is installed) atomically.

    CSV floats carry 17 significant digits (``repr``); empty cells are missing values. In Parquet a column
    whose values are all numbers (or missing) is float64 (int64 for integers, bool for booleans), else a string.

    Returns
    -------
    dict
        ``{"csv": Path, "parquet": Path or None}``.
    """
    outdir = Path(outdir)
    csv_path = atomic_write_text(outdir / "sweep.csv", _csv_text(columns, rows))
    pq_path = None
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return {"csv": csv_path, "parquet": None}
    arrays = {}
    for c in columns:
        vals = [r.get(c) for r in rows]
        present = [v for v in vals if v is not None and v != ""] if c != "error" else vals
        if present and all(isinstance(v, bool) for v in present):
            arrays[c] = pa.array([v if isinstance(v, bool) else None for v in vals], type=pa.bool_())
        elif present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
            arrays[c] = pa.array([v if isinstance(v, int) else None for v in vals], type=pa.int64())
        elif present and all(_is_number(v) for v in present):
            arrays[c] = pa.array([float(v) if _is_number(v) else None for v in vals], type=pa.float64())
        else:
            arrays[c] = pa.array([None if v is None else str(v) for v in vals], type=pa.string())
    table = pa.table(arrays)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    pq_path = atomic_write_bytes(outdir / "sweep.parquet", sink.getvalue().to_pybytes())
    return {"csv": csv_path, "parquet": pq_path}


def _record_path(outdir: Path, key: str) -> Path:
    return outdir / "records" / f"{key}.json"


def _load_record(outdir: Path, variant: Variant) -> dict | None:
    p = _record_path(outdir, variant.key)
    try:
        rec = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    if rec.get("key") != variant.key:
        return None
    if rec.get("ok"):
        # a done variant needs its result folder (it may have been deleted by hand)
        if not (outdir / rec.get("result_dir", "") / "result.json").is_file():
            return None
    return rec


def _commit(outdir: Path, spec: SweepSpec, variant: Variant, ret: dict, command: str) -> dict:
    """Write a variant's files from the data a worker returned; the record goes last (the commit point)."""
    from .output import write_result_folder
    record = {"key": variant.key, "index": variant.index, "label": variant.label,
              "params": {k: _cell(v) for k, v in variant.params.items()}, "ok": bool(ret.get("ok")),
              "host": ret.get("host", ""), "worker": ret.get("worker", ""), "pid": ret.get("pid"),
              "wall_s": ret.get("wall_s"), "formfind": ret.get("formfind"),
              "computed_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="microseconds"),
              "result_dir": "", "thumbnail": "", "error": ret.get("error", ""),
              "retryable": not ret.get("ok") and not ret.get("input_error", False)}
    if ret.get("ok"):
        summary = dict(ret["summary"])
        rel_dir = f"variants/{variant.key}"
        extra = {"sweep": {"name": spec.name, "key": variant.key, "label": variant.label,
                           "params": record["params"], "host": record["host"], "worker": record["worker"]}}
        written = write_result_folder(ret["result"], outdir / rel_dir, command=command, pictures=False,
                                      diagrams=spec.output["diagrams"], vtp=spec.output["vtp"], extra_summary=extra)
        summary["dual_closure_max"] = written.get("dual_closure_max")
        summary["warnings"] = written.get("warnings", summary.get("warnings", []))
        record["result_dir"] = rel_dir
        if ret.get("png"):
            (outdir / "thumbnails").mkdir(exist_ok=True)
            atomic_write_bytes(outdir / "thumbnails" / f"{variant.key}.png", ret["png"])
            record["thumbnail"] = f"thumbnails/{variant.key}.png"
        record["summary"] = {k: v for k, v in summary.items() if k not in ("versions", "files", "timings")}
    else:
        record["summary"] = None
        record["traceback"] = ret.get("traceback", "")
    (outdir / "records").mkdir(exist_ok=True)
    atomic_write_text(_record_path(outdir, variant.key),
                      json.dumps(record, indent=1, default=_json_default) + "\n")
    return record


def _json_default(o):
    from .output import json_default
    return json_default(o)


def _lost_task(exc: BaseException) -> dict:
    return {"ok": False, "error": f"task failed on the cluster: {type(exc).__name__}: {' '.join(str(exc).split())}",
            "input_error": False, "host": "", "worker": "", "wall_s": None}


def _open_client_of(address: str):
    """The running default Dask client of this process when it is connected to the scheduler at ``address``
    (``tcp://`` assumed where no protocol is given), else None."""
    try:
        from distributed import default_client
        client = default_client()
    except (ImportError, ValueError):     # no distributed, or no client in this process
        return None

    def canonical(a):
        return str(a) if "://" in str(a) else f"tcp://{a}"
    try:
        same = canonical(client.scheduler.address) == canonical(address)
    except AttributeError:
        return None
    return client if same and client.status == "running" else None


def _make_client(client, workers, scheduler, n_pending):
    """(client, cluster, own_client): the Dask client to use (None for a serial run)."""
    if client is not None:
        if workers is not None or scheduler is not None:
            raise OptionError("give a Dask client, or a scheduler address, or a number of workers, not several")
        return client, None, False
    if scheduler is not None and workers is not None:
        raise OptionError("--workers starts a local cluster and --scheduler uses an existing one: give one of them")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 0):
        raise OptionError(f"workers must be an integer >= 0 (0 runs serially in this process), got {workers!r}")
    if workers == 0 or (scheduler is None and n_pending == 0):
        return None, None, False
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise OptionError("parallel sweeps need Dask: pip install \"formfind[sweep]\" (dask[distributed]), or "
                          "run serially with --workers 0") from None
    if scheduler is not None:
        existing = _open_client_of(scheduler)
        if existing is not None:     # one client per scheduler in a process (Dask's advice; a second one's
            return existing, None, False     # as_completed once never heard of finished tasks): left open
        try:
            return Client(scheduler, timeout="20s"), None, True
        except (OSError, TimeoutError) as exc:
            raise OptionError(f"cannot reach the Dask scheduler at {scheduler!r} ({exc}); check the address "
                              f"(e.g. tcp://host:8786) or run on a local cluster without --scheduler") from None
    n = workers if workers is not None else max(1, min(os.cpu_count() or 1, n_pending))
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster, True


def run_sweep(spec, outdir, client=None, workers: int | None = None, scheduler: str | None = None,
              retry_failed: bool = False, callback: Callable | None = None, plots: bool = True,
              command: str | None = None) -> SweepResult:
    """Run every variant of a sweep not done yet, write the table, the summary plot and the contact sheet.

    Parameters
    ----------
    spec : SweepSpec, dict, str or path-like
        The sweep spec (see :func:`read_sweep_spec`).
    outdir : str or path-like
        Output folder (created; an existing sweep folder is resumed).
    client : dask.distributed.Client, optional
        Run on this client's cluster (left open).
    workers : int, optional
        Start a ``LocalCluster`` of this many worker processes (one thread each); 0 runs serially in this
        process without Dask. Default: a local cluster of ``min(cpu_count, pending variants)`` workers.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``).
    retry_failed : bool
        Also rerun variants whose earlier run ended in an error (lost tasks are always rerun).
    callback : callable, optional
        ``callback(row, n_done, n_total) -> bool`` after each variant is written; True stops the sweep (the
        table of the variants done so far is still written).
    plots : bool
        Write ``summary.png`` and ``contact_sheet.png``.
    command : str, optional
        Provenance recorded in every variant's ``result.json``.

    Returns
    -------
    SweepResult
        The rows (one per variant done, in spec order) and counts.

    Raises
    ------
    SpecError, OptionError
        Invalid spec or options (before anything is written).
    KeyboardInterrupt
        After the table of the variants done so far has been written (rerun to resume).
    """
    t0 = time.perf_counter()
    flag("plots", plots)                 # "no" is truthy: it drew the plots
    flag("retry_failed", retry_failed)
    spec = read_sweep_spec(spec)
    variants = expand_variants(spec)
    outdir = check_output_dir(outdir, replaces=False)   # a sweep adds to its own folder (resumes), replaces nothing
    command = command if command is not None else f"formfind sweep {spec.source}"
    records: dict[str, dict] = {}
    pending = []
    if outdir.is_dir():
        for v in variants:
            rec = _load_record(outdir, v)
            if rec is not None and (rec["ok"] or not (retry_failed or rec.get("retryable"))):
                records[v.key] = rec
            else:
                pending.append(v)
    else:
        pending = list(variants)
    n_skipped = len(records)
    client_, cluster, own = _make_client(client, workers, scheduler, len(pending))
    outdir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(outdir / "sweep.json", json.dumps({
        "name": spec.name, "description": spec.description, "source": spec.source, "formfind": __version__,
        "spec": spec.raw, "variants": [{"index": v.index, "key": v.key, "label": v.label,
                                        "params": {k: _cell(x) for k, x in v.params.items()}} for v in variants]},
        indent=1, default=_json_default) + "\n")
    n_run = 0
    interrupted = False
    columns = _columns(spec)

    def done(variant, ret):
        nonlocal n_run
        rec = _commit(outdir, spec, variant, ret, command)
        records[variant.key] = rec
        n_run += 1
        if callback is not None:
            return bool(callback(_row(spec, variant, rec), len(records), len(variants)))
        return False

    try:
        if client_ is None:
            for v in pending:
                if done(v, run_variant(v.payload)):
                    interrupted = True
                    break
        else:
            from dask.distributed import as_completed
            futures = {}
            for v in pending:
                fut = client_.submit(run_variant, v.payload, key=f"formfind-sweep-{v.key}-{os.urandom(4).hex()}",
                                     pure=False)
                futures[fut.key] = (fut, v)
            try:
                # on the sweep client's own loop, not the process's default client's (Dask #4357)
                ac = as_completed([f for f, _ in futures.values()], loop=client_.loop, with_results=True,
                                  raise_errors=False)
                for fut, ret in ac:
                    v = futures[fut.key][1]
                    if isinstance(ret, BaseException):
                        ret = _lost_task(ret)
                    if done(v, ret):
                        interrupted = True
                        break
            finally:
                client_.cancel([f for f, _ in futures.values()])
    except KeyboardInterrupt:
        interrupted = True
        _finish(outdir, spec, variants, records, columns, plots=False)
        raise
    finally:
        if own:
            client_.close()
        if cluster is not None:
            cluster.close()
    rows, files = _finish(outdir, spec, variants, records, columns, plots=plots)
    n_failed = sum(1 for r in rows if r["status"] == "error")
    return SweepResult(rows=rows, columns=columns, outdir=outdir, n_variants=len(variants), n_run=n_run,
                       n_skipped=n_skipped, n_failed=n_failed, interrupted=interrupted, files=files,
                       time_s=time.perf_counter() - t0)


def _finish(outdir, spec, variants, records, columns, plots=True):
    rows = [_row(spec, v, records[v.key]) for v in variants if v.key in records]
    files = write_table(outdir, columns, rows)
    files["spec"] = outdir / "sweep.json"
    files["summary_plot"] = None
    files["contact_sheet"] = None
    if plots and rows:
        try:
            files["summary_plot"] = plot_sweep(outdir / "summary.png", rows, spec.parameter_names,
                                               spec.plot["metrics"], title=f"sweep {spec.name}")
        except Exception as exc:  # a picture never costs the table
            log.warning("summary plot not drawn: %s", exc)
        n = spec.plot["contact_sheet_max"]
        if n > 0:
            try:
                from .viz import contact_sheet
                shown = rows[:n]
                title = f"sweep {spec.name}" + (f" (first {n} of {len(rows)})" if len(rows) > n else "")
                files["contact_sheet"] = contact_sheet(
                    outdir / "contact_sheet.png",
                    [outdir / r["thumbnail"] if r["thumbnail"] else outdir / "thumbnails" / f"{r['key']}.png"
                     for r in shown],
                    labels=[_caption(r, spec.parameter_names) for r in shown], ncols=min(6, len(shown)),
                    title=title)
            except Exception as exc:
                log.warning("contact sheet not drawn: %s", exc)
    return rows, files


def _caption(row: dict, names: list[str]) -> str:
    text = "\n".join(f"{k}={_fmt(row[k])}"[:40] for k in names)
    if row["status"] == "error":
        return text + "\nERROR"
    return text + ("" if row["converged"] else f"\n{row['status']}")


def plot_sweep(path, rows: list[dict], parameters: list[str], metrics: list[str], title: str | None = None) -> Path:
    """Metric against parameter: one panel per (metric, parameter), a line per setting of the other parameters.

    Parameters
    ----------
    path : str or Path
        PNG to write (atomically).
    rows : list of dict
        Table rows (:func:`run_sweep`).
    parameters : list of str
        Parameter columns (x axes). Numeric parameters are plotted at their values, others as categories.
    metrics : list of str
        Numeric columns (y axes).
    title : str, optional

    Returns
    -------
    Path

    Notes
    -----
    Filled markers are converged variants, hollow ones ran out of iterations or time; failed variants have no
    point. Along a numeric parameter each line joins the variants that differ only in it; along a categorical
    one (structures, support rules) the points stand alone, in the same colour.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if not parameters or not metrics:
        raise OptionError("plot_sweep needs at least one parameter and one metric")
    nr, nc = len(metrics), len(parameters)
    fig = Figure(figsize=(3.6 * nc + 0.6, 2.8 * nr + 0.6), dpi=110, facecolor="white")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nr, nc, squeeze=False)
    for j, p in enumerate(parameters):
        xs_raw = [r.get(p) for r in rows]
        # a variant without a value of this parameter (a mesh file's size, generator parameters) has no point in
        # its panel; the others keep a numeric axis
        has = [v is not None for v in xs_raw]
        numeric = all(_is_number(v) for v, h in zip(xs_raw, has) if h)
        cats = [] if numeric else list(dict.fromkeys(str(v) for v, h in zip(xs_raw, has) if h))
        xpos = [(float(v) if numeric else float(cats.index(str(v)))) if h else math.nan for v, h in zip(xs_raw, has)]
        others = [q for q in parameters if q != p]
        groups: dict[tuple, list[int]] = {}
        for k, r in enumerate(rows):
            groups.setdefault(tuple(str(r.get(q)) for q in others), []).append(k)
        for i, m in enumerate(metrics):
            ax = axes[i, j]
            for g, (gkey, idx) in enumerate(groups.items()):
                idx = sorted((k for k in idx if has[k]), key=lambda k: xpos[k])
                ys = [rows[k].get(m) for k in idx]
                ok = [k for k, y in zip(idx, ys) if _is_number(y) and math.isfinite(y)]
                if not ok:
                    continue
                color = f"C{g % 10}"
                # categories (structures, support rules) have no order between them: no line joins them
                ax.plot([xpos[k] for k in ok], [rows[k][m] for k in ok], linestyle="-" if numeric else "none",
                        marker=None if numeric else "o", ms=4, color=color, lw=1, alpha=0.7,
                        label=", ".join(f"{q}={_fmt(v)}" for q, v in zip(others, gkey) if v != "None") if others
                        else None)
                conv = [k for k in ok if rows[k]["converged"]]
                notc = [k for k in ok if not rows[k]["converged"]]
                ax.plot([xpos[k] for k in conv], [rows[k][m] for k in conv], "o", color=color, ms=4)
                ax.plot([xpos[k] for k in notc], [rows[k][m] for k in notc], "o", mfc="none", mec=color, ms=5)
            if not numeric:
                ax.set_xticks(range(len(cats)))
                ax.set_xticklabels([c if len(c) <= 14 else c[:13] + "…" for c in cats], rotation=20, fontsize=7)
            if i == nr - 1:
                ax.set_xlabel(p)
            if j == 0:
                ax.set_ylabel(f"{m} ({_UNITS[m]})" if m in _UNITS else m)
            ax.grid(True, alpha=0.3)
            # colours differ per column: one legend each, where the panel has a labelled line (none where every
            # variant of it failed)
            if i == 0 and others and 1 < len(groups) <= 8 and ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=6, loc="best")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", facecolor="white")
    return atomic_write_bytes(Path(path), buf.getvalue())


# ================================================================================================ command line
def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``sweep`` arguments to ``parser`` (shared names: ``-o/--out``, ``--json``, ``--quiet/--verbose``)."""
    parser.add_argument("spec", help="sweep spec (.toml or .json)")
    parser.add_argument("-o", "--out", metavar="OUTDIR", required=True,
                        help="output folder; an existing sweep folder is resumed (done variants are skipped)")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="address of an existing Dask scheduler, e.g. tcp://host:8786 (default: a local cluster)")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="worker processes of the local cluster (default: one per core); 0 runs serially")
    parser.add_argument("--retry-failed", action="store_true", help="rerun the variants that ended in an error")
    parser.add_argument("--no-plots", action="store_true", help="skip summary.png and contact_sheet.png")
    parser.add_argument("--json", action="store_true", help="print a JSON summary of the sweep on stdout")
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--quiet", action="store_true", help="no progress on stderr")
    g.add_argument("--verbose", action="store_true", help="also print every error in full")
    return parser


def main(args) -> int:
    """Run ``formfind sweep`` for parsed ``args``; exit code 0 when every row was written (CONTRACT.md).

    Bad input raises :class:`~formfind.errors.FormfindInputError` (the CLI prints it and exits 2); an
    interrupt returns 130 after the table of the variants done so far is written.
    """
    quiet = getattr(args, "quiet", False)

    def progress(row, n_done, n_total):
        if not quiet:
            what = (f"ERROR {row['error']}" if row["status"] == "error" else
                    f"{row['status']} in {row['iterations']} it, thrust {row['total_thrust']:.4g} kN")
            print(f"[{n_done}/{n_total}] {row['label']}: {what}", file=sys.stderr)
        return False

    argv = getattr(args, "argv", None)
    command = "formfind " + " ".join(argv) if argv else " ".join(["formfind sweep", str(args.spec)])
    try:
        res = run_sweep(args.spec, args.out, workers=args.workers, scheduler=args.scheduler,
                        retry_failed=args.retry_failed, callback=progress, plots=not args.no_plots, command=command)
    except KeyboardInterrupt:
        print(f"formfind sweep: interrupted; rerun the same command to resume ({args.out})", file=sys.stderr)
        return 130
    info = {"outdir": str(res.outdir), "n_variants": res.n_variants, "n_run": res.n_run,
            "n_skipped": res.n_skipped, "n_failed": res.n_failed,
            "n_converged": res.n_converged, "time_s": res.time_s,
            "files": {k: None if v is None else str(v) for k, v in res.files.items()}}
    if args.json:
        print(json.dumps(info))
    if not quiet:
        print(f"sweep {res.outdir}: {res.counts_text()} ({res.time_s:.1f} s) -> {res.files['csv']}",
              file=sys.stderr)
        if getattr(args, "verbose", False):
            for r in res.rows:
                if r["error"]:
                    print(f"  {r['label']}: {r['error']}", file=sys.stderr)
    return 0


def _module_main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m formfind.sweep",
                                     description="Parameter sweep of thrust networks (see formfind.sweep).")
    add_arguments(parser)
    args = parser.parse_args(argv)
    args.argv = ["sweep", *(sys.argv[1:] if argv is None else argv)]
    from .cli import run_command      # the command line's error contract, as `formfind sweep` has it
    return run_command(main, args, prog="formfind sweep", replaces=False)


if __name__ == "__main__":
    raise SystemExit(_module_main())
