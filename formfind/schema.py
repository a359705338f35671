"""Versioned JSON Schemas of structure specs and of ``result.json``, and a validator whose messages name the field.

Two documents, both JSON Schema draft 2020-12 (so any JSON Schema tool can use them):

* :func:`spec_schema` — a structure spec (the ``structures/*.toml`` files read by
  :func:`formfind.structures.read_spec`, as parsed by ``tomllib``, or the spec with its defaults filled in);
  the generator's parameters are typed per generator (from the generators' signatures).
* :func:`result_schema` — the ``result.json`` of every result folder (CONTRACT.md), with the fields of
  ``kind = "thrust"`` and ``kind = "perfect"``. Fields added by later features are allowed (the schema is open),
  but every field it names is typed.

``schema_version`` (:data:`SCHEMA_VERSION`, from :mod:`formfind.results`) is the version of both: a result or
spec that claims another version is refused by :func:`validate_result`. Bump it on any incompatible change.

Validation uses the small validator of this module (no dependency; it implements the keywords these schemas use:
``type``, ``enum``, ``const``, ``minimum``/``maximum`` and their exclusive forms, ``minLength``, ``pattern``,
``items``, ``minItems``/``maxItems``, ``properties``, ``required``, ``additionalProperties``, ``anyOf``,
``allOf``, ``if``/``then``, ``$ref`` into ``$defs``). Its messages name the path of the bad field and what was
expected, e.g. ``loads.thickness: expected a number >= 0, got "x"``.

Command line: ``python -m formfind.schema --write DIR`` writes ``DIR/spec.schema.json`` and
``DIR/result.schema.json``; ``python -m formfind.schema FILE ...`` validates spec ``.toml`` / ``.json`` files and
``result.json`` files (or result folders) and exits 0 when all are valid, 2 otherwise.

Examples
--------
>>> validate_spec({"name": "v", "description": "d", "generator": "cross-vault", "supports": "corners",
...                "size": 100, "loads": {"thickness": "x"}})
Traceback (most recent call last):
...
formfind.schema.SchemaValidationError: spec: loads.thickness: expected a number >= 0 (m), got "x"
"""
from __future__ import annotations

import argparse
import copy
import functools
import inspect
import json
import math
import re
import sys
import tomllib
from pathlib import Path

from .errors import SpecError
from .options import LENGTH_UNITS, UP_AXES, did_you_mean
from .results import SCHEMA_VERSION

__all__ = [
    "SCHEMA_VERSION",
    "SchemaValidationError",
    "spec_schema",
    "result_schema",
    "schema_errors",
    "validate",
    "validate_spec",
    "validate_result",
    "read_result_json",
    "write_schemas",
    "add_arguments",
    "main",
]

_ID_BASE = "https://formfind.invalid/schema"
_STATUS = ["converged", "max_iters", "time_limit", "breakdown", "stopped", "infeasible", "diverged", "stalled"]
_CHOICES = {"shape": ["parabolic", "circular"], "profile": ["parabolic", "circular"], "pole": ["fan", "polygon"]}


class SchemaValidationError(SpecError):
    """A document does not match its schema. ``errors`` lists every problem (``path: message``), ``path`` the
    first bad field (``""`` for the document itself)."""

    def __init__(self, what: str, errors: list[tuple[str, str]]):
        self.errors = [f"{p or '(document)'}: {m}" for p, m in errors]
        self.path = errors[0][0] if errors else ""
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        super().__init__(f"{what}: {self.errors[0]}{more}")


# ====================================================================================================== schemas
def _num(minimum=None, unit: str | None = None, nullable=False, exclusive=False, maximum=None, desc=None) -> dict:
    s: dict = {"type": ["number", "null"] if nullable else "number"}
    if minimum is not None:
        s["exclusiveMinimum" if exclusive else "minimum"] = minimum
    if maximum is not None:
        s["exclusiveMaximum"] = maximum
    if unit:
        s["x-unit"] = unit
    if desc:
        s["description"] = desc
    return s


def _int(minimum=0, desc=None) -> dict:
    s = {"type": "integer", "minimum": minimum}
    if desc:
        s["description"] = desc
    return s


def _str(desc=None, min_length=0) -> dict:
    s: dict = {"type": "string"}
    if min_length:
        s["minLength"] = min_length
    if desc:
        s["description"] = desc
    return s


def _parameter_schema(name: str, default) -> dict:
    if isinstance(default, bool):
        return {"type": "boolean", "default": default}
    if isinstance(default, float):
        return {"type": "number", "default": default}
    if isinstance(default, int):
        return {"type": "integer", "default": default}
    if isinstance(default, str):
        s = {"type": "string", "default": default}
        if name in _CHOICES:
            s["enum"] = list(_CHOICES[name])
        return s
    if isinstance(default, (tuple, list)):
        return {"type": "array", "default": json.loads(json.dumps(default)),
                "items": {"type": "array", "items": {"type": "number"}} if default and isinstance(
                    default[0], (tuple, list)) else {"type": "number"}}
    return {}


@functools.lru_cache(maxsize=1)
def _spec_schema() -> dict:
    from .structures import GENERATORS, MIN_SIZE, PLAN_NOISE_MAX, UNIT_SCALE

    per_generator = []
    for gen, fn in sorted(GENERATORS.items()):
        params = {k: _parameter_schema(k, p.default) for k, p in inspect.signature(fn).parameters.items()
                  if p.kind is inspect.Parameter.KEYWORD_ONLY}
        per_generator.append({"if": {"properties": {"generator": {"const": gen}}, "required": ["generator"]},
                              "then": {"properties": {"parameters": {
                                  "type": "object", "properties": params, "additionalProperties": False}}}})
    point_load = {
        "anyOf": [
            {"type": "object", "required": ["vertex", "fz"], "additionalProperties": False,
             "properties": {"vertex": _int(0, "0-based vertex index"),
                            "fz": _num(0, "kN", desc="vertical load, positive downward")}},
            {"type": "object", "required": ["near", "fz"], "additionalProperties": False,
             "properties": {"near": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3,
                                     "description": "point [x, y, z] (spec units); the nearest vertex is loaded"},
                            "fz": _num(0, "kN", desc="vertical load, positive downward")}},
        ],
        "description": "{vertex = i, fz = F} or {near = [x, y, z], fz = F}",
    }

    def noise(max_amp=None):
        amp = _num(0, desc="relative to the local mean edge length")
        if max_amp is not None:
            amp["exclusiveMaximum"] = max_amp
        return {"type": ["object", "null"], "additionalProperties": False, "required": ["amplitude"],
                "properties": {"amplitude": amp, "seed": _int(0)}}

    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": f"{_ID_BASE}/spec-v{SCHEMA_VERSION}.json",
        "title": "formfind structure spec",
        "description": "A catalogue structure: a generator and its parameters, a support rule, loads, a default "
                       "size (structures/*.toml, read by formfind.structures.read_spec). SI units unless 'units'.",
        "x-schema-version": SCHEMA_VERSION,
        "type": "object",
        "required": ["name", "description", "generator", "supports", "size"],
        "additionalProperties": False,
        "properties": {
            "name": _str("catalogue name (equals the file name for catalogue specs)", min_length=1),
            "description": _str("one line"),
            "source": _str("where the geometry comes from"),
            "tags": {"type": "array", "items": {"type": "string"}},
            "generator": {"type": "string", "enum": sorted(GENERATORS)},
            "parameters": {"type": "object", "description": "keyword arguments of the generator"},
            "supports": {"anyOf": [_str("a support rule, e.g. 'outer' or 'corners+near:3,3,0:0.25'", 1),
                                   {"type": "array", "items": _int(0), "minItems": 1}],
                         "description": "a support rule string or a list of 0-based vertex indices"},
            "loads": {"type": "object", "additionalProperties": False, "properties": {
                "thickness": _num(0, "m"), "unit_weight": _num(0, "kN/m3"), "live_load": _num(0, "kN/m2"),
                "line_load": _num(0, "kN/m"), "point_loads": {"type": "array", "items": point_load}}},
            "units": {"type": "string", "enum": list(UNIT_SCALE)},
            "size": _int(MIN_SIZE, "default target vertex count"),
            "noise": noise(),
            "plan_noise": noise(PLAN_NOISE_MAX),
        },
        "allOf": per_generator,
    }


@functools.lru_cache(maxsize=1)
def _result_schema() -> dict:
    nn = functools.partial(_num, 0, nullable=True)
    thrust = ["min_force", "max_force", "total_load", "reaction_sum", "rise", "max_face_nonplanarity"]
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": f"{_ID_BASE}/result-v{SCHEMA_VERSION}.json",
        "title": "formfind result.json",
        "description": "The summary of a result folder (CONTRACT.md): outcome, figures, options, provenance. "
                       "SI units: m, kN, kN/m (force densities); deviations relative to the input's bounding-box "
                       "diagonal. Open: later features may add fields.",
        "x-schema-version": SCHEMA_VERSION,
        "type": "object",
        "required": ["schema_version", "kind", "method", "converged", "status", "message", "iterations", "time_s",
                     "residual_max_rel", "deviation_max", "deviation_rms", "min_force_density",
                     "max_force_density", "n_vertices", "n_edges", "n_faces", "n_fixed", "n_inactive_edges",
                     "n_vanishing_edges", "options", "warnings"],
        "properties": {
            "schema_version": {"const": SCHEMA_VERSION},
            "kind": {"type": "string", "enum": ["perfect", "thrust"]},
            "method": _str("e.g. update+anderson, update, ipopt", 1),
            "converged": {"type": "boolean"},
            "status": {"type": "string", "enum": _STATUS},
            "message": _str(),
            "iterations": _int(0),
            "evaluations": _int(0),
            "time_s": _num(0, "s"),
            "residual_max_rel": nn(desc="CONTRACT.md residual of the returned (x, w)"),
            "deviation_max": nn(), "deviation_rms": nn(), "height_deviation_max": nn(),
            "plan_deviation_max": nn(),
            "min_force_density": _num(None, "kN/m", nullable=True),
            "max_force_density": _num(None, "kN/m", nullable=True),
            "n_vertices": _int(1), "n_edges": _int(0), "n_faces": _int(0), "n_fixed": _int(0),
            "n_inactive_edges": _int(0), "n_vanishing_edges": _int(0), "n_supports": _int(0),
            "distance_estimate": nn(),
            "warnings": {"type": "array", "items": {"type": "string"}},
            "options": {"type": "object"},
            "versions": {"type": "object", "additionalProperties": {"type": ["string", "null"]}},
            "command": {"type": ["string", "null"]},
            "input_sha256": {"anyOf": [{"type": "string", "pattern": "^[0-9a-f]{64}$"}, {"type": "null"}]},
            "files": {"type": "array", "items": _str(min_length=1)},
            "min_force": _num(None, "kN", nullable=True), "max_force": _num(None, "kN", nullable=True),
            "total_load": _num(0, "kN", exclusive=True),
            "reaction_sum": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3,
                             "x-unit": "kN"},
            "rise": _num(None, "m"),
            "bbox_diagonal": _num(0, "m"),
            "units": {"type": "object", "additionalProperties": {"type": "string"},
                      "description": "units of the reported figures (length m, force kN, ...)"},
            "input_units": {"type": "string", "enum": list(LENGTH_UNITS),
                            "description": "the unit the input's coordinates were read in (command line)"},
            "input_up": {"type": "string", "enum": list(UP_AXES),
                         "description": "the input file's up axis (--up; turned z up on reading)"},
            "total_thrust": _num(0, "kN"), "max_horizontal_reaction": _num(0, "kN"),
            "dual_closure_max": nn(),
            "max_face_nonplanarity": nn(),
            "perfect_laplacian_exists": {"enum": ["strict", "nonnegative", "none", None]},
            "lp_min_weight": {"type": ["number", "null"]},
            "flipped_faces": {"type": "array", "items": _int(0)},
            "planar": {"type": "boolean"},
        },
        "allOf": [{"if": {"properties": {"kind": {"const": "thrust"}}, "required": ["kind"]},
                   "then": {"required": thrust}},
                  {"if": {"properties": {"kind": {"const": "perfect"}}, "required": ["kind"]},
                   "then": {"required": ["perfect_laplacian_exists", "lp_min_weight"]}}],
    }


def spec_schema() -> dict:
    """The JSON Schema (draft 2020-12) of a structure spec, version :data:`SCHEMA_VERSION` (a fresh copy)."""
    return copy.deepcopy(_spec_schema())


def result_schema() -> dict:
    """The JSON Schema (draft 2020-12) of ``result.json``, version :data:`SCHEMA_VERSION` (a fresh copy)."""
    return copy.deepcopy(_result_schema())


# ====================================================================================================== validator
def _type_ok(value, t: str) -> bool:
    if t == "null":
        return value is None
    if t == "boolean":
        return isinstance(value, bool)
    if t == "integer":
        return isinstance(value, int) and not isinstance(value, bool)
    if t == "number":
        return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if t == "string":
        return isinstance(value, str)
    if t == "array":
        return isinstance(value, (list, tuple))
    if t == "object":
        return isinstance(value, dict)
    return False


_ARTICLE = {"integer": "an integer", "number": "a number", "string": "a string", "array": "a list",
            "object": "a table/object", "boolean": "true or false", "null": "null"}


def _show(value) -> str:
    try:
        text = json.dumps(value, allow_nan=True)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _expected(s: dict) -> str:
    """A short English phrase for what schema ``s`` accepts."""
    if "const" in s:
        return f"{_show(s['const'])}"
    if "enum" in s:
        return "one of " + ", ".join(_show(v) for v in s["enum"])
    if "anyOf" in s:
        return " or ".join(dict.fromkeys(_expected(b) for b in s["anyOf"]))
    t = s.get("type")
    types = [t] if isinstance(t, str) else list(t or [])
    main = [x for x in types if x != "null"]
    phrase = " or ".join(_ARTICLE[x] for x in main) if main else ("null" if types else "a value")
    bounds = []
    for key, op in (("minimum", ">="), ("exclusiveMinimum", ">"), ("maximum", "<="), ("exclusiveMaximum", "<")):
        if key in s:
            bounds.append(f"{op} {s[key]:g}")
    if bounds:
        phrase += " " + " and ".join(bounds)
    if s.get("minLength"):
        phrase = "a non-empty string" if phrase == "a string" else phrase
    if "pattern" in s:
        phrase += f" matching {s['pattern']}"
    if main == ["array"] and isinstance(s.get("items"), dict) and s["items"]:
        inner = _plural(_expected(s["items"]))
        phrase = f"a list of {inner}"
        if s.get("minItems") is not None and s.get("minItems") == s.get("maxItems"):
            phrase = f"a list of {s['minItems']} {inner}"
        elif s.get("minItems"):
            phrase = f"a non-empty list of {inner}"
    if "x-unit" in s:
        phrase += f" ({s['x-unit']})"
    if "null" in types and main:
        phrase += " or null"
    return phrase


def _plural(phrase: str) -> str:
    for one, many in (("an integer", "integers"), ("a number", "numbers"), ("a string", "strings"),
                      ("a non-empty string", "non-empty strings"), ("a list", "lists"), ("true or false", "booleans")):
        if phrase.startswith(one):
            return many + phrase[len(one):]
    return phrase


def _join(path: str, key) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else str(key)


def _resolve(schema: dict, root: dict) -> dict:
    ref = schema.get("$ref")
    if ref is None:
        return schema
    if not ref.startswith("#/"):
        raise ValueError(f"only local $ref are supported, got {ref}")
    node = root
    for part in ref[2:].split("/"):
        node = node[part]
    return node


def _check(value, schema: dict, path: str, root: dict, out: list) -> None:
    s = _resolve(schema, root)
    # scalar keywords: one message per node, phrased as "expected <what the schema accepts>"
    scalar_bad = False
    t = s.get("type")
    if t is not None:
        types = [t] if isinstance(t, str) else t
        if not any(_type_ok(value, x) for x in types):
            scalar_bad = True
    if not scalar_bad and "const" in s and not (value == s["const"] and type(value) is type(s["const"])):
        scalar_bad = True
    if not scalar_bad and "enum" in s and not any(value == e and type(value) is type(e) for e in s["enum"]):
        scalar_bad = True
    if not scalar_bad and _type_ok(value, "number"):
        if ("minimum" in s and value < s["minimum"]) or ("maximum" in s and value > s["maximum"]) or \
                ("exclusiveMinimum" in s and value <= s["exclusiveMinimum"]) or \
                ("exclusiveMaximum" in s and value >= s["exclusiveMaximum"]):
            scalar_bad = True
    if not scalar_bad and isinstance(value, str):
        if len(value) < s.get("minLength", 0) or ("pattern" in s and not re.search(s["pattern"], value)):
            scalar_bad = True
    if not scalar_bad and isinstance(value, (list, tuple)):
        if len(value) < s.get("minItems", 0) or len(value) > s.get("maxItems", math.inf):
            scalar_bad = True
    if scalar_bad:
        out.append((path, f"expected {_expected(s)}, got {_show(value)}"))
        return
    if "anyOf" in s:
        trials = []
        for branch in s["anyOf"]:
            errs: list = []
            _check(value, branch, path, root, errs)
            if not errs:
                trials = None
                break
            trials.append(errs)
        if trials is not None:
            # report the branch that got furthest (deepest path of its first error) when the value is a
            # container, so "loads.point_loads[0].fz" is named instead of "one of two table shapes"
            if isinstance(value, (dict, list)) and all(trials):
                def structural(errs):
                    return sum(m.startswith(("is missing", "is not a known field")) for _, m in errs)
                best = min(trials, key=lambda e: (structural(e), len(e)))
                if len(best[0][0]) > len(path):
                    out.extend(best)
                    return
            out.append((path, f"expected {_expected(s)}, got {_show(value)}"))
            return
    for sub in s.get("allOf", []):
        _check(value, sub, path, root, out)
    if "if" in s:
        probe: list = []
        _check(value, s["if"], path, root, probe)
        branch = s.get("then") if not probe else s.get("else")
        if branch is not None:
            _check(value, branch, path, root, out)
    if isinstance(value, dict):
        props = s.get("properties", {})
        known = props if props or path else root.get("properties", {})  # if/then "required" at the top level
        for key in s.get("required", []):
            if key not in value:
                hint = f" (expected {_expected(_resolve(known[key], root))})" if key in known else ""
                out.append((_join(path, key), f"is missing{hint}"))
        for key, val in value.items():
            if key in props:
                _check(val, props[key], _join(path, key), root, out)
            else:
                extra = s.get("additionalProperties", True)
                if extra is False:
                    out.append((_join(path, key), f"is not a known field{did_you_mean(key, props)}; valid fields: "
                                                  f"{', '.join(props)}"))
                elif isinstance(extra, dict):
                    _check(val, extra, _join(path, key), root, out)
    if isinstance(value, (list, tuple)) and isinstance(s.get("items"), dict):
        for k, item in enumerate(value):
            _check(item, s["items"], _join(path, k), root, out)


def schema_errors(document, schema: dict) -> list[tuple[str, str]]:
    """Every mismatch of ``document`` against ``schema``: a list of ``(path, message)``, empty when valid.

    ``path`` is dotted with list indices in brackets (``loads.point_loads[0].fz``); ``message`` says what was
    expected and what was found. NaN and infinite numbers never match ``number``.
    """
    out: list = []
    _check(document, schema, "", schema, out)
    return out


def validate(document, schema: dict, what: str = "document"):
    """Return ``document`` if it matches ``schema``, else raise :class:`SchemaValidationError` naming the field."""
    errs = schema_errors(document, schema)
    if errs:
        raise SchemaValidationError(what, errs)
    return document


def validate_spec(spec: dict, where: str = "spec") -> dict:
    """Validate a structure spec (the parsed TOML, or :func:`formfind.structures.read_spec`'s output).

    Returns
    -------
    dict
        ``spec`` itself, unchanged.

    Raises
    ------
    SchemaValidationError
        (a :class:`~formfind.errors.SpecError`) naming the first bad field, e.g.
        ``spec: loads.thickness: expected a number >= 0 (m), got "x"``; ``.errors`` lists all.
    """
    return validate(spec, _spec_schema(), where)


def validate_result(result: dict, where: str = "result.json") -> dict:
    """Validate a ``result.json`` dictionary (see :func:`validate_spec` for the return value and errors).

    A ``schema_version`` other than :data:`SCHEMA_VERSION` is reported first, with the versions.
    """
    if isinstance(result, dict) and result.get("schema_version") not in (None, SCHEMA_VERSION):
        raise SchemaValidationError(where, [("schema_version", f"is {_show(result['schema_version'])} but this "
                                                               f"formfind reads version {SCHEMA_VERSION}; "
                                                               f"rerun the command with this formfind")])
    return validate(result, _result_schema(), where)


def read_result_json(path) -> dict:
    """Read and validate ``result.json`` (or the ``result.json`` of a result folder)."""
    path = Path(path)
    if path.is_dir():
        path = path / "result.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SpecError(f"{path}: cannot read it ({exc.strerror or exc}); give a result folder or result.json") \
            from None
    except json.JSONDecodeError as exc:
        raise SpecError(f"{path}: not valid JSON ({exc}); the result folder is damaged, rerun the command") \
            from None
    return validate_result(doc, str(path))


def result_files_of(path) -> list[Path]:
    """What a path stands for when results are validated: itself (a file, or a result folder with its
    ``result.json``), or the ``result.json`` files of the result folders a folder of ``formfind assess`` (one per
    state) or ``formfind sweep`` (``variants/<key>/``) holds.

    Raises
    ------
    SpecError
        A folder with none of these (a comparison, parameterization or benchmark folder has no result.json: its
        own JSON is named), or an assess or sweep folder without any result folder yet.
    """
    from .output import OTHER_FOLDERS, nested_result_folders
    path = Path(path)
    if not path.is_dir() or (path / "result.json").exists():
        return [path]
    nested = nested_result_folders(path)
    if nested:
        return [folder / "result.json" for folder in nested]
    for name, command in OTHER_FOLDERS:
        if (path / name).is_file():
            what = "holds no result folder yet" if command in ("assess", "sweep") else (
                f"holds {name}, which has no schema here (its fields are documented with formfind {command})")
            raise SpecError(f"{path}: the folder of formfind {command} {what}; give a result folder of solve, "
                            f"perfect, assess (its states) or sweep (its variants), or a spec")
    raise SpecError(f"{path}: no result.json in this folder; give a result folder or result.json")


def _read_spec_document(path: Path) -> dict:
    if path.suffix.lower() not in (".toml", ".json"):
        # forces.csv, network.obj: it said "cannot parse it (Expecting value: line 1 column 1 (char 0)); fix the
        # syntax", as if a JSON file were damaged
        raise SpecError(f"{path}: formfind schema validates specs (.toml, .json) and results (result.json or a "
                        f"result folder), not {path.suffix or 'suffix-less'} files"
                        + (f"; give its folder ({path.parent})" if (path.parent / "result.json").is_file() else ""))
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SpecError(f"{path}: cannot read it ({exc.strerror or exc})") from None
    try:
        return tomllib.loads(text) if path.suffix.lower() == ".toml" else json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise SpecError(f"{path}: cannot parse it ({exc}); fix the syntax") from None


def write_schemas(outdir) -> list[Path]:
    """Write ``spec.schema.json`` and ``result.schema.json`` into ``outdir`` (created if needed), atomically.
    Other files in ``outdir`` are left alone; these two are replaced.

    Raises
    ------
    OptionError
        When ``outdir`` is a file, sits below a file, or cannot be written (:func:`formfind.io.check_writable_dir`).
    """
    from .io import atomic_write_text, check_writable_dir

    outdir = check_writable_dir(outdir, "--write DIR")
    outdir.mkdir(parents=True, exist_ok=True)
    out = []
    for name, schema in (("spec.schema.json", _spec_schema()), ("result.schema.json", _result_schema())):
        out.append(atomic_write_text(outdir / name, json.dumps(schema, indent=2) + "\n"))
    return out


# ====================================================================================================== CLI
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``formfind schema`` / ``python -m formfind.schema``."""
    parser.description = ("Write the JSON Schemas of structure specs and result.json, or validate files against "
                          "them. Example: formfind schema --write docs/schema ; formfind schema out/demo "
                          "structures/arch.toml")
    parser.add_argument("files", nargs="*", metavar="FILE",
                        help="spec (.toml, or .json with a 'generator' field) or result.json / result folder")
    parser.add_argument("--write", metavar="DIR", help="write spec.schema.json and result.schema.json into DIR")
    parser.add_argument("--json", action="store_true", help="print a machine-readable summary on stdout")
    parser.add_argument("--quiet", action="store_true", help="print nothing when everything is valid")


def main(args) -> int:
    """Run ``formfind schema``; exit 0 when every file is valid (and the schemas were written), 2 otherwise."""
    if not args.files and not args.write:
        print("formfind schema: give --write DIR and/or files to validate (see --help)", file=sys.stderr)
        return 2
    report = {"schema_version": SCHEMA_VERSION, "written": [], "files": []}
    if args.write:
        report["written"] = [str(p) for p in write_schemas(args.write)]
    status = 0
    paths = []
    for name in args.files:
        try:
            # an assess or sweep folder stands for the result folders it holds, each validated on its own
            paths += result_files_of(name) if Path(name).is_dir() else [Path(name)]
        except SpecError as exc:
            status = 2
            report["files"].append({"file": str(name), "valid": False, "errors": [str(exc)]})
            if not args.json:
                print(f"{exc}", file=sys.stderr)
    for p in paths:
        try:
            if p.is_dir() or p.name == "result.json":
                read_result_json(p)
                kind = "result"
            else:
                doc = _read_spec_document(p)
                if isinstance(doc, dict) and "generator" not in doc and ("parameters" in doc or "base" in doc):
                    # a sweep spec (formfind sweep): its own reader checks every field, as the sweep would
                    from .sweep import read_sweep_spec
                    read_sweep_spec(p)
                    kind = "sweep spec"
                else:
                    kind = "result" if isinstance(doc, dict) and "schema_version" in doc else "spec"
                    (validate_result if kind == "result" else validate_spec)(doc, str(p))
            report["files"].append({"file": str(p), "kind": kind, "valid": True, "errors": []})
        except SchemaValidationError as exc:
            status = 2
            report["files"].append({"file": str(p), "valid": False, "errors": exc.errors})
            if not args.json:
                print(f"{exc}", file=sys.stderr)
        except SpecError as exc:
            status = 2
            report["files"].append({"file": str(p), "valid": False, "errors": [str(exc)]})
            if not args.json:
                print(f"{exc}", file=sys.stderr)
    if args.json:
        print(json.dumps(report, indent=2))
    elif not args.quiet:
        for p in report["written"]:
            print(f"wrote {p}")
        for f in report["files"]:
            if f["valid"]:
                print(f"{f['file']}: valid {f['kind']} (schema version {SCHEMA_VERSION})")
    return status


def _module_main(argv=None) -> int:
    """``python -m formfind.schema [ARGS]``: the same options, messages and exit codes as ``formfind schema``."""
    parser = argparse.ArgumentParser(prog="python -m formfind.schema")
    add_arguments(parser)
    from .cli import run_command      # the command line's error contract, as `formfind schema` has it
    return run_command(main, parser.parse_args(argv), prog="formfind schema")


if __name__ == "__main__":
    sys.exit(_module_main())
