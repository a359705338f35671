"""Option handling shared by every method and command: frozen option dataclasses and size lists."""
from __future__ import annotations

import difflib
import math
import numbers
from dataclasses import asdict

import numpy as np

from .errors import OptionError

__all__ = ["add_mesh_file_arguments", "callable_or_none", "flag", "make_options", "parse_sizes", "positive_number",
           "start_log_weights", "vertex_count", "whole_number"]

#: The length units ``--units`` takes (CONTRACT.md) and the up axes ``--up`` takes.
LENGTH_UNITS = ("mm", "cm", "m")
UP_AXES = ("z", "y")


def add_mesh_file_arguments(parser, several: bool = False) -> None:
    """Add ``--units`` and ``--up``, how a command reads its mesh file (``several``: mesh files, as ``compare``
    takes them; then they apply to those only), to an argparse ``parser``: the one definition of solve, perfect,
    param, assess and compare."""
    whose = "the mesh files'" if several else "a mesh file's"
    only = "; only with mesh files" if several else ""
    parser.add_argument("--units", choices=list(LENGTH_UNITS), default=None,
                        help=f"unit of {whose} lengths (default m, CONTRACT.md; a file declaring another unit, 3dm "
                             f"or DXF, is warned about){only}")
    parser.add_argument("--up", choices=list(UP_AXES), default=None,
                        help=f"{whose} up axis: z (default, CONTRACT.md) or y (Blender, Maya, glTF; Rhino's 'Map Z "
                             f"to Y'){only}")


def positive_number(name: str, value, allow_none: bool = False, unit: str | None = None) -> None:
    """OptionError unless ``value`` is a finite real number > 0 (or None where ``allow_none``): a string, a bool,
    NaN, an infinity, zero or a negative number each get one message naming the option (and its ``unit``, as in
    "rise must be a positive number of metres")."""
    if value is None and allow_none:
        return
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (math.isfinite(value) and value > 0):
        of_unit = f" of {unit}" if unit else ""
        raise OptionError(f"{name} must be a positive number{of_unit}, got {value!r}")


def whole_number(name: str, value, minimum: int = 1) -> None:
    """OptionError unless ``value`` is a whole number >= ``minimum`` (an int, or a float without a fraction)."""
    if (isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value)
            or value != int(value) or value < minimum):
        raise OptionError(f"{name} must be a whole number >= {minimum}, got {value!r}")


def flag(name: str, value, allow_none: bool = False) -> None:
    """OptionError unless ``value`` is True or False (or None where ``allow_none``): a string such as ``"no"``
    is truthy in Python and would switch the option on, a number is no answer to a yes/no option."""
    if value is None and allow_none:
        return
    if not isinstance(value, (bool, np.bool_)):
        raise OptionError(f"{name} must be True or False, got {value!r}")


def callable_or_none(name: str, value) -> None:
    """OptionError unless ``value`` is None or callable (a callback, found wrong only at the first iteration,
    would end the run in a raw TypeError)."""
    if value is not None and not callable(value):
        raise OptionError(f"{name} must be a function (or None), got {type(value).__name__} {value!r}")


def text_or_none(name: str, value) -> None:
    """OptionError unless ``value`` is None or a string (``command=5`` wrote a result.json its own schema refuses)."""
    if value is not None and not isinstance(value, str):
        raise OptionError(f"{name} must be the command line as text (or None), not {type(value).__name__}")


def unused_options_error(flags, of: str, instead: str) -> OptionError:
    """The error for command-line ``flags`` (``["--tol", "--max-iters"]``) a run would drop without a word:
    ``"--tol, --max-iters: options {of}: drop --tol and --max-iters, or {instead}"`` ("an option" for one)."""
    flags = list(flags)
    return OptionError(f"{', '.join(flags)}: {'an option' if len(flags) == 1 else 'options'} {of}: drop "
                       f"{' and '.join(flags)}, or {instead}")


def did_you_mean(name, valid) -> str:
    """`` (did you mean 'x'?)`` for the valid name closest to a mistyped ``name`` (the one valid name it starts,
    else difflib, ratio >= 0.6), or ``""``: the hint the errors for unknown options, fields, parameters and
    structures put after the name.

    >>> did_you_mean("thicknes", ["thickness", "unit_weight"])
    " (did you mean 'thickness'?)"
    >>> did_you_mean("live", ["live_load", "given", "line_load"])
    " (did you mean 'live_load'?)"
    >>> did_you_mean("colour", ["thickness"])
    ''
    """
    names = [str(v) for v in valid]
    # a name cut short ("live" for live_load) is one valid name's start: difflib's ratio prefers a short name
    # of similar letters ("given")
    started = [v for v in names if str(name) and v.startswith(str(name))]
    close = started if len(started) == 1 else difflib.get_close_matches(str(name), names, n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def make_options(cls, options=None, **kwargs):
    """Build a frozen options dataclass from an instance and/or keyword arguments; unknown names raise."""
    names = set(cls.__dataclass_fields__)
    unknown = sorted(set(kwargs) - names)
    if unknown:
        raise OptionError(f"unknown option(s) {', '.join(unknown)}{did_you_mean(unknown[0], names)} for "
                          f"{cls.__name__}; valid: {', '.join(sorted(names))}")
    base = asdict(options) if options is not None else {}
    base.update(kwargs)
    return cls(**base)


def vertex_count(text: str) -> int:
    """argparse type of ``--size``: ``"2000"`` or ``"1e4"`` -> a whole vertex count (as ``--sizes`` of the
    benchmark reads it); anything else is argparse's one-line usage error. The range (>= 10) is checked by the
    structure that is built."""
    import argparse
    try:
        count = _whole_count(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a vertex count; give a whole number such as 2000 "
                                         f"or 1e4") from None
    if count is None:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole vertex count; give e.g. 2000 or 1e4")
    return count


def _whole_count(text: str) -> int | None:
    """``"1e3"`` -> 1000: the number ``text`` spells when it is whole and finite, None when it is another number;
    ValueError when it is no number."""
    v = float(text)
    return int(round(v)) if math.isfinite(v) and v == round(v) else None


def parse_sizes(text: str, example: str = "1e3,1e4", error=OptionError, option: str = "--sizes") -> list[int]:
    """``"1e3,1e4"`` -> ``[1000, 10000]``: target vertex counts (whole numbers >= 10); ``error`` on bad input,
    its message naming ``option``."""
    out = []
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        try:
            count = _whole_count(part)
        except ValueError:
            raise error(f"{option}: {part!r} is not a number; give a comma list like {example}") from None
        if count is None or count < 10:
            raise error(f"{option}: {part!r} must be a whole vertex count >= 10 (e.g. 1e3)")
        out.append(count)
    if not out:
        raise error(f"{option} is empty; give a comma list like {example}")
    return out


def start_log_weights(w0, edges: np.ndarray, active: np.ndarray) -> np.ndarray:
    """``log w0`` on the active edges, (m_active,), of start force densities ``w0`` (m,) kN/m (``w0=`` of
    form_find / perfect_laplacian, the weights ``--resume`` reads from a result folder's forces.csv).

    Raises
    ------
    OptionError
        ``w0`` of another shape (another mesh's), or an active edge whose value is not finite and > 0: the first
        such edge is named with its ends and value.
    """
    edges = np.asarray(edges)
    w0 = np.asarray(w0, dtype=np.float64)
    if w0.shape != (len(edges),):
        raise OptionError(f"the start force densities (w0) must be one per edge, ({len(edges)},), got shape "
                          f"{w0.shape}: the weights of another mesh?")
    bad = np.flatnonzero(active & ~(np.isfinite(w0) & (w0 > 0)))
    if bad.size:
        k = int(bad[0])
        raise OptionError(f"the start force densities (w0, or the forces.csv --resume reads) must be finite and "
                          f"> 0 on the active edges: edge {k} ({int(edges[k, 0])}, {int(edges[k, 1])}) has "
                          f"{float(w0[k])!r} ({bad.size} such edge{'s' if bad.size > 1 else ''}); start from the "
                          f"weights of an exact state (a result folder's forces.csv), or from none")
    return np.log(w0[active])
