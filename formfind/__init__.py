"""formfind: compression-only form finding from polygon meshes by perfect Laplacians.

Light at import time: heavy dependencies (vtk/pyvista, casadi) are imported inside the functions that use them.
"""
from __future__ import annotations

__version__ = "0.1.0"

from .errors import (FileFormatError, FormfindInputError, FormfindWarning, LoadError, MeshError,
                     NumericalBreakdown, OptionError, SpecError, SupportError)
from .mesh import PolygonMesh

__all__ = [
    "__version__",
    "PolygonMesh",
    "FormfindInputError", "MeshError", "SupportError", "LoadError", "OptionError", "FileFormatError",
    "SpecError", "NumericalBreakdown", "FormfindWarning",
]
