"""Factorisation backends behind LaplacianSystem: the fast path against a plain scipy spsolve of the same system.

For every installed backend: the solution of the reduced system of eq. 4 agrees with a straightforward
``scipy.sparse.linalg.spsolve`` of an independently assembled ``K_ff x_f = W_fs x_s - g_f`` to 1e-10; refactoring
with new weights (symbolic analysis reused) gives what a fresh system gives; unknown backends are an OptionError;
a free vertex isolated by zero weights is an error, never NaN positions.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from formfind.errors import FormfindInputError, NumericalBreakdown, OptionError
from formfind.laplacian import LaplacianSystem
from formfind.mesh import PolygonMesh
from formfind.solvers import BACKENDS, available_backends, make_factorization

INSTALLED = available_backends()


def grid_mesh(k=7, seed=0):
    """A planar-ish quad grid with a perturbed interior and a bump in z."""
    rng = np.random.default_rng(seed)
    g = np.linspace(0.0, 1.0, k)
    xx, yy = np.meshgrid(g, g)
    v = np.column_stack([xx.ravel(), yy.ravel(), 0.3 * np.sin(np.pi * xx.ravel()) * np.sin(np.pi * yy.ravel())])
    inner = ((xx > 0) & (xx < 1) & (yy > 0) & (yy < 1)).ravel()
    v[inner, :2] += rng.uniform(-0.2, 0.2, size=(int(inner.sum()), 2)) / (k - 1)
    i, j = np.meshgrid(np.arange(k - 1), np.arange(k - 1))
    a = (j * k + i).ravel()
    return PolygonMesh.from_faces(v, np.column_stack([a, a + 1, a + 1 + k, a + k]))


def polygon_mesh():
    """Mixed pentagons / quads / triangles on a 4 x 3 patch; only the left side is held, so the rest of the
    boundary is a free edge."""
    nx, ny = 5, 4
    g = [(x, y, 0.1 * x * (4 - x) + 0.05 * y) for y in range(ny) for x in range(nx)]
    v = np.array(g, dtype=np.float64)
    idx = lambda x, y: y * nx + x  # noqa: E731
    faces = []
    for y in range(ny - 1):
        for x in range(nx - 1):
            a, b, c, d = idx(x, y), idx(x + 1, y), idx(x + 1, y + 1), idx(x, y + 1)
            if (x + y) % 3 == 0:
                faces += [[a, b, c], [a, c, d]]
            else:
                faces.append([a, b, c, d])
    # a pentagon: add a midpoint vertex on the top edge of the last top cell and split that quad into a pentagon
    v = np.vstack([v, [[3.5, ny - 1 + 0.0, 0.3]]])
    m = len(v) - 1
    top = [idx(3, ny - 2), idx(4, ny - 2), idx(4, ny - 1), idx(3, ny - 1)]
    faces = [f for f in faces if sorted(f) != sorted(top)]
    faces.append([top[0], top[1], top[2], m, top[3]])
    mesh = PolygonMesh.from_faces(v, faces)
    fixed = np.zeros(mesh.n_vertices, dtype=bool)
    fixed[[idx(0, y) for y in range(ny)]] = True
    return mesh, fixed


def reference_solve(mesh, fixed, w, positions, target):
    """Plain assembly of the reduced system and scipy's spsolve (no pattern, no reuse)."""
    n = mesh.n_vertices
    free = ~fixed
    fidx = np.flatnonzero(free)
    pos = -np.ones(n, dtype=np.int64)
    pos[fidx] = np.arange(len(fidx))
    rows, cols, vals = [], [], []
    b = -np.asarray(target, dtype=np.float64)[fidx].copy()
    for (i, j), we in zip(mesh.edges, w):
        for p, q in ((i, j), (j, i)):
            if free[p]:
                rows.append(pos[p]); cols.append(pos[p]); vals.append(we)   # noqa: E702
                if free[q]:
                    rows.append(pos[p]); cols.append(pos[q]); vals.append(-we)   # noqa: E702
                else:
                    b[pos[p]] += we * positions[q]
    K = sp.csc_matrix((vals, (rows, cols)), shape=(len(fidx), len(fidx)))
    x = np.array(positions, dtype=np.float64, copy=True)
    x[fidx] = spsolve(K, b)
    return x


CASES = {
    "grid": lambda: (grid_mesh(), None),
    "polygon-free-edge": polygon_mesh,
}


def _case(name):
    mesh, fixed = CASES[name]()
    if fixed is None:
        fixed = mesh.boundary_vertex_mask.copy()
    return mesh, fixed


def test_some_backend_installed():
    assert "splu" in INSTALLED  # scipy is a hard dependency


@pytest.mark.parametrize("backend", INSTALLED)
@pytest.mark.parametrize("case", sorted(CASES))
def test_fast_path_matches_plain_spsolve(backend, case):
    mesh, fixed = _case(case)
    rng = np.random.default_rng(7)
    system = LaplacianSystem(mesh.n_vertices, mesh.edges, fixed, backend=backend)
    assert system.backend_name == backend
    for trial in range(3):
        w = np.exp(rng.uniform(-2.0, 2.0, size=mesh.n_edges))
        target = np.where(fixed[:, None], 0.0, rng.normal(scale=0.1, size=(mesh.n_vertices, 3)))
        system.factor(w)
        x = system.solve(mesh.vertices, target)
        ref = reference_solve(mesh, fixed, w, mesh.vertices, target)
        scale = max(1.0, float(np.abs(ref).max()))
        assert np.abs(x - ref).max() <= 1e-10 * scale, (backend, case, trial)
        np.testing.assert_array_equal(x[fixed], mesh.vertices[fixed])


@pytest.mark.parametrize("backend", INSTALLED)
def test_multiple_rhs_columns_match_single(backend):
    mesh, fixed = _case("grid")
    system = LaplacianSystem(mesh.n_vertices, mesh.edges, fixed, backend=backend)
    system.factor(np.linspace(0.5, 2.0, mesh.n_edges))
    B = np.random.default_rng(1).normal(size=(system.n_free, 4))
    X = system.solve_free(B)
    for k in range(4):
        np.testing.assert_allclose(X[:, k], system.solve_free(B[:, k].copy()), rtol=0, atol=1e-12)


@pytest.mark.parametrize("backend", INSTALLED)
@pytest.mark.parametrize("case", sorted(CASES))
def test_refactorisation_equals_fresh_factorisation(backend, case):
    mesh, fixed = _case(case)
    rng = np.random.default_rng(3)
    w1 = np.exp(rng.uniform(-1.0, 1.0, size=mesh.n_edges))
    w2 = np.exp(rng.uniform(-3.0, 3.0, size=mesh.n_edges))
    reused = LaplacianSystem(mesh.n_vertices, mesh.edges, fixed, backend=backend)
    reused.factor(w1)
    reused.solve(mesh.vertices)
    reused.factor(w2)
    x_reused = reused.solve(mesh.vertices, refine=False)
    fresh = LaplacianSystem(mesh.n_vertices, mesh.edges, fixed, backend=backend)
    fresh.factor(w2)
    x_fresh = fresh.solve(mesh.vertices, refine=False)
    scale = max(1.0, float(np.abs(x_fresh).max()))
    assert np.abs(x_reused - x_fresh).max() <= 1e-14 * scale
    assert reused.n_factorisations == 2 and fresh.n_factorisations == 1
    np.testing.assert_array_equal(reused.matrix().toarray(), fresh.matrix().toarray())


def test_unknown_backend_is_option_error():
    mesh, fixed = _case("grid")
    with pytest.raises(OptionError, match="unknown solver backend"):
        LaplacianSystem(mesh.n_vertices, mesh.edges, fixed, backend="nope")
    with pytest.raises(OptionError):
        make_factorization(sp.identity(3, format="csr"), "umfpack-typo")


@pytest.mark.parametrize("backend", [b for b in BACKENDS if b not in INSTALLED])
def test_missing_backend_is_option_error(backend):
    mesh, fixed = _case("grid")
    with pytest.raises(OptionError, match="not installed"):
        LaplacianSystem(mesh.n_vertices, mesh.edges, fixed, backend=backend)


def _isolate(mesh, vertex):
    w = np.ones(mesh.n_edges)
    w[(mesh.edges == vertex).any(axis=1)] = 0.0
    return w


@pytest.mark.parametrize("backend", INSTALLED)
def test_isolated_free_vertex_is_an_error_not_nan(backend):
    mesh, fixed = _case("grid")
    v = int(np.flatnonzero(~fixed)[len(np.flatnonzero(~fixed)) // 2])
    system = LaplacianSystem(mesh.n_vertices, mesh.edges, fixed, backend=backend)
    try:
        system.factor(_isolate(mesh, v))
        x = system.solve(mesh.vertices)
    except (NumericalBreakdown, FormfindInputError, RuntimeError, ValueError) as exc:
        assert str(exc).strip(), "the error must say what went wrong"
    else:  # pragma: no cover - only if a backend silently returns
        assert np.isfinite(x).all(), f"{backend} returned non-finite positions for a singular system"
        pytest.fail(f"{backend} returned positions for a singular system (vertex {v} isolated) without an error")


@pytest.mark.parametrize("backend", INSTALLED)
def test_isolated_free_vertex_is_numerical_breakdown(backend):
    mesh, fixed = _case("grid")
    v = int(np.flatnonzero(~fixed)[0])
    system = LaplacianSystem(mesh.n_vertices, mesh.edges, fixed, backend=backend)
    with pytest.raises(NumericalBreakdown):
        system.factor(_isolate(mesh, v))
        system.solve(mesh.vertices)


def test_non_finite_weights_are_numerical_breakdown():
    mesh, fixed = _case("grid")
    system = LaplacianSystem(mesh.n_vertices, mesh.edges, fixed, backend="splu")
    w = np.ones(mesh.n_edges)
    w[int(np.flatnonzero(system.active)[0])] = np.nan   # an edge with a free end (inactive ones are ignored)
    with pytest.raises(NumericalBreakdown):
        system.factor(w)


@pytest.mark.skipif("pardiso" not in INSTALLED, reason="pypardiso not installed")
def test_mkl_runtime_is_found_by_name_and_loads():
    """The MKL runtime is looked up in the environment's own lib folder (no recursive glob of sys.prefix) and
    is the library PARDISO then runs on: a factorisation with it solves a small system exactly."""
    import ctypes
    import os

    from formfind.solvers import _mkl_runtime_beside_python

    path = _mkl_runtime_beside_python()
    if path is None:
        pytest.skip("mkl_rt is not in this environment's lib folder (a system MKL): pypardiso's own search applies")
    assert os.path.isfile(path) and "mkl_rt" in os.path.basename(path)
    assert hasattr(ctypes.CDLL(path), "pardiso")
    A = sp.csr_matrix(np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 2.0]]))
    f = make_factorization(sp.triu(A).tocsr(), "pardiso")
    f.factor(sp.triu(A).tocsr().data)
    b = np.array([1.0, 2.0, 3.0])
    assert np.allclose(A @ f.solve(b), b, rtol=0, atol=1e-14)
