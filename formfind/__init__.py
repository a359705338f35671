"""formfind: compression-only form finding from polygon meshes by perfect Laplacians.

Light at import time: heavy dependencies (vtk/pyvista, casadi) are imported inside the functions that use them.
"""
from __future__ import annotations

__version__ = "0.1.0"

from .errors import (FileFormatError, FormfindInputError, FormfindWarning, LoadError, MeshError,
                     NumericalBreakdown, OptionError, SpecError, SupportError)
from .mesh import PolygonMesh

#: The main entry points, importable from the package itself (``formfind.form_find(...)``) and loaded on first
#: use (PEP 562), so that ``import formfind`` stays light: name -> the module that defines it.
_LAZY = {
    "form_find": "thrust", "ThrustNetwork": "thrust", "LoadCase": "loads",
    "load_structure": "structures", "list_structures": "structures",
    "perfect_laplacian": "perfect", "read_mesh_file": "formats", "write_result_folder": "output",
    "read_result_folder": "output", "run_sweep": "sweep", "parameterize": "param",
}   # not formfind.compare.compare: the name is its module's (``from formfind import compare`` is the module)

__all__ = [
    "__version__",
    "PolygonMesh",
    "FormfindInputError", "MeshError", "SupportError", "LoadError", "OptionError", "FileFormatError",
    "SpecError", "NumericalBreakdown", "FormfindWarning",
    *_LAZY,
]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value            # once: later lookups do not come here
        return value
    raise AttributeError(f"module 'formfind' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
