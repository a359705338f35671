"""The package's own namespace: the main entry points from ``import formfind``, loaded on first use."""
from __future__ import annotations

import subprocess
import sys

import pytest

import formfind


def test_import_is_light_and_entry_points_load_on_use():
    """``import formfind`` loads neither the solvers nor casadi; ``formfind.form_find`` & co. load their module."""
    code = ("import sys, formfind; print(any(m in sys.modules for m in ('formfind.thrust', 'casadi', 'pyvista')));"
            "formfind.form_find; print('formfind.thrust' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120).stdout.split()
    assert out == ["False", "True"]


def test_entry_points_are_the_modules_own():
    from formfind import formats, loads, output, param, perfect, structures, sweep, thrust
    assert formfind.form_find is thrust.form_find and formfind.ThrustNetwork is thrust.ThrustNetwork
    assert formfind.LoadCase is loads.LoadCase and formfind.load_structure is structures.load_structure
    assert formfind.list_structures is structures.list_structures
    assert formfind.perfect_laplacian is perfect.perfect_laplacian
    assert formfind.read_mesh_file is formats.read_mesh_file and formfind.parameterize is param.parameterize
    assert formfind.write_result_folder is output.write_result_folder and formfind.run_sweep is sweep.run_sweep
    assert set(formfind.__all__) <= set(dir(formfind))
    from formfind import compare
    assert callable(compare.compare)          # the module, not shadowed by its function
    net = formfind.ThrustNetwork.from_structure(formfind.load_structure("pavilion-vault", size=60))
    assert formfind.form_find(net).converged
    with pytest.raises(AttributeError, match="no attribute 'form_finder'"):
        formfind.form_finder
