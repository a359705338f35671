"""Sparse SPD factorisation backends behind one small interface: analyse once, refactor, solve.

Every backend takes the *upper triangle* of a symmetric positive definite matrix in CSR form with a pattern that
never changes between calls (only ``data`` changes), which is how the weighted Laplacian of eq. 4 behaves.

======== ================================================ ======================================
name     library                                          symbolic analysis reused across calls
======== ================================================ ======================================
pardiso  Intel MKL PARDISO via ``pypardiso`` (PyPI)       yes (phase 11 once, 22 + 33 per call)
cholmod  SuiteSparse CHOLMOD via ``scikit-sparse``        yes (``analyze`` once, ``cholesky_inplace``)
qdldl    ``qdldl`` (OSQP's LDLᵀ, PyPI)                    yes (``update``)
splu     ``scipy.sparse.linalg.splu`` (SuperLU)           no
cholespy ``cholespy`` (PyPI)                              no
======== ================================================ ======================================

``"auto"`` uses qdldl (SuperLU when qdldl is missing) below ``AUTO_SMALL`` free vertices and otherwise the
fastest installed one in the order pardiso, cholmod, splu (measured with ``formfind bench``;
see the README). Heavy imports happen on first use.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .errors import NumericalBreakdown, OptionError
from .options import did_you_mean

__all__ = ["Factorization", "make_factorization", "available_backends", "BACKENDS"]

BACKENDS = ("pardiso", "cholmod", "qdldl", "splu", "cholespy")


def _importable(name: str) -> bool:
    import importlib.util
    return importlib.util.find_spec(name) is not None


def available_backends() -> list[str]:
    """Backends whose library is installed (import not yet performed)."""
    mods = {"pardiso": "pypardiso", "cholmod": "sksparse", "qdldl": "qdldl", "splu": "scipy",
            "cholespy": "cholespy"}
    return [b for b in BACKENDS if _importable(mods[b])]


class Factorization:
    """Base class: ``factor(data)`` then ``solve(B)``; the CSR pattern of the upper triangle is fixed.

    Parameters
    ----------
    upper : scipy.sparse.csr_matrix
        Upper triangle (diagonal included) of the SPD matrix; its ``indptr``/``indices`` define the pattern.
    """

    name = "base"
    reuses_symbolic = False

    def __init__(self, upper: sp.csr_matrix):
        upper = sp.csr_matrix(upper)
        upper.sort_indices()
        self.indptr = upper.indptr.copy()
        self.indices = upper.indices.copy()
        self.n = upper.shape[0]
        self._analyse()

    def _analyse(self):  # pragma: no cover - overridden
        pass

    def upper(self, data: np.ndarray) -> sp.csr_matrix:
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))

    def full(self, data: np.ndarray) -> sp.csr_matrix:
        u = self.upper(data)
        return (u + sp.triu(u, k=1).T).tocsr()

    def factor(self, data: np.ndarray) -> None:
        raise NotImplementedError

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class _Splu(Factorization):
    name = "splu"

    def _analyse(self):
        self._lu = None

    def factor(self, data):
        from scipy.sparse.linalg import splu
        try:
            self._lu = splu(self.full(data).tocsc(), permc_spec="MMD_AT_PLUS_A",
                            options={"SymmetricMode": True})
        except RuntimeError as exc:
            raise NumericalBreakdown(f"SuperLU factorisation failed: {exc}") from None

    def solve(self, rhs):
        return self._lu.solve(np.asarray(rhs, dtype=np.float64))


def _mkl_runtime_beside_python() -> str | None:
    """The MKL runtime library in this environment's own ``lib`` folder (where the ``mkl`` wheel puts it), or
    None. Looked up by name, without recursion: pypardiso's fallback globs all of ``sys.prefix/lib*/**``
    (0.3 s on a fresh venv, paid by the first PARDISO factorisation of every process)."""
    import glob
    import sys
    patterns = ("lib/libmkl_rt.so*", "lib/libmkl_rt*.dylib", "Library/bin/mkl_rt*.dll")
    for pattern in patterns:
        found = sorted(glob.glob(f"{sys.prefix}/{pattern}"), key=len)
        if found:
            return found[0]
    return None


class _Pardiso(Factorization):
    name = "pardiso"
    reuses_symbolic = True
    mtype = 2           # real symmetric positive definite

    _library_path: str | None = None   # mkl_rt found once per process (pypardiso globs the disk for it)

    def _analyse(self):
        import os
        if _Pardiso._library_path is None:
            _Pardiso._library_path = _mkl_runtime_beside_python()
        if _Pardiso._library_path is not None:
            # before the import: importing pypardiso builds a solver, which looks for mkl_rt
            os.environ.setdefault("PYPARDISO_MKL_RT", _Pardiso._library_path)
        import pypardiso
        solver = pypardiso.PyPardisoSolver(mtype=self.mtype)
        _Pardiso._library_path = getattr(solver.libmkl, "_name", None)
        solver.set_iparm(1, 1)    # no defaults
        solver.set_iparm(2, 2)    # nested dissection (METIS)
        solver.set_iparm(8, 0)    # iterative refinement steps: we refine ourselves
        solver.set_iparm(10, 13 if self.mtype == 2 else 8)  # pivot perturbation 1e-13 (1e-8 with pivoting)
        if self.mtype == -2:
            solver.set_iparm(11, 1)   # symmetric scaling and weighted matching: MKL's advice for saddle points
            solver.set_iparm(13, 1)
        solver.set_iparm(21, 0)
        solver.set_iparm(24, 1)   # parallel factorisation
        solver.set_iparm(25, 0)
        solver.iparm[34] = 0      # one-based indices (ia, ja below)
        self._solver = solver
        self._upper_pattern = sp.csr_matrix((np.ones(len(self.indices)), self.indices, self.indptr),
                                            shape=(self.n, self.n))
        self._ia = (self.indptr + 1).astype(np.int32)
        self._ja = (self.indices + 1).astype(np.int32)
        self._call(11, self._upper_pattern.data, np.zeros((self.n, 1)))

    def _call(self, phase, data, b):
        import ctypes
        s = self._solver
        b = np.asfortranarray(b, dtype=np.float64)
        x = np.zeros_like(b)
        err = ctypes.c_int32(0)
        i32p = ctypes.POINTER(ctypes.c_int32)
        f64p = ctypes.POINTER(ctypes.c_double)
        data = np.ascontiguousarray(data, dtype=np.float64)
        s._mkl_pardiso(s.pt.ctypes.data_as(ctypes.POINTER(s._pt_type[0])), ctypes.byref(ctypes.c_int32(1)),
                       ctypes.byref(ctypes.c_int32(1)), ctypes.byref(ctypes.c_int32(self.mtype)),
                       ctypes.byref(ctypes.c_int32(phase)), ctypes.byref(ctypes.c_int32(self.n)),
                       data.ctypes.data_as(f64p), self._ia.ctypes.data_as(i32p), self._ja.ctypes.data_as(i32p),
                       s.perm.ctypes.data_as(i32p), ctypes.byref(ctypes.c_int32(b.shape[1])),
                       s.iparm.ctypes.data_as(i32p), ctypes.byref(ctypes.c_int32(0)),
                       b.ctypes.data_as(f64p), x.ctypes.data_as(f64p), ctypes.byref(err))
        if err.value != 0:
            raise NumericalBreakdown(f"PARDISO phase {phase} failed with error {err.value} "
                                     f"({'matrix not positive definite' if err.value == -4 else 'see MKL docs'})")
        return x

    def factor(self, data):
        self._data = np.ascontiguousarray(data, dtype=np.float64)
        self._call(22, self._data, np.zeros((self.n, 1)))

    def solve(self, rhs):
        rhs = np.asarray(rhs, dtype=np.float64)
        b = rhs.reshape(self.n, -1)
        x = self._call(33, self._data, b)   # Fortran order: each column contiguous
        return x.reshape(rhs.shape, order="F")

    def __del__(self):
        try:
            self._call(-1, self._data if hasattr(self, "_data") else self._upper_pattern.data,
                       np.zeros((self.n, 1)))
        except Exception:
            pass


class _Cholmod(Factorization):
    name = "cholmod"
    reuses_symbolic = True

    def _analyse(self):
        from sksparse.cholmod import analyze
        pattern = self.full(np.ones(len(self.indices))).tocsc()
        self._factor = analyze(pattern, mode="supernodal", ordering_method="best")

    def factor(self, data):
        from sksparse.cholmod import CholmodNotPositiveDefiniteError
        try:
            self._factor.cholesky_inplace(self.full(data).tocsc())
        except CholmodNotPositiveDefiniteError as exc:
            raise NumericalBreakdown(f"CHOLMOD: matrix not positive definite ({exc})") from None

    def solve(self, rhs):
        return self._factor(np.asarray(rhs, dtype=np.float64))


class _Qdldl(Factorization):
    name = "qdldl"
    reuses_symbolic = True

    def _analyse(self):
        self._solver = None

    def factor(self, data):
        import qdldl
        u = self.upper(data).tocsc()
        if self._solver is None:
            self._solver = qdldl.Solver(u)
        else:
            self._solver.update(u)

    def solve(self, rhs):
        rhs = np.asarray(rhs, dtype=np.float64)
        if rhs.ndim == 1:
            return self._solver.solve(rhs)
        return np.column_stack([self._solver.solve(np.ascontiguousarray(rhs[:, k])) for k in range(rhs.shape[1])])


class _Cholespy(Factorization):
    name = "cholespy"

    def _analyse(self):
        self._solver = None

    def factor(self, data):
        from cholespy import CholeskySolverD, MatrixType
        coo = self.full(data).tocoo()
        self._solver = CholeskySolverD(self.n, coo.row.astype(np.int32), coo.col.astype(np.int32),
                                       coo.data.astype(np.float64), MatrixType.COO)

    def solve(self, rhs):
        rhs = np.ascontiguousarray(np.asarray(rhs, dtype=np.float64))
        out = np.zeros_like(rhs)
        self._solver.solve(rhs, out)
        return out


class _PardisoIndefinite(_Pardiso):
    """PARDISO for symmetric *indefinite* matrices (Bunch-Kaufman pivoting within supernodes, with scaling and
    matching), for saddle-point systems such as the steady state's Newton systems (:mod:`formfind.steady`); not
    a Laplacian backend. Pivots are perturbed to 1e-8 where needed, so callers refine iteratively."""

    name = "pardiso-indefinite"
    mtype = -2


def make_indefinite_factorization(upper: sp.csr_matrix) -> Factorization | None:
    """A symmetric indefinite factorisation (PARDISO) of the pattern of ``upper``, or None where pypardiso is
    not installed."""
    if "pardiso" not in available_backends():
        return None
    return _PardisoIndefinite(upper)


AUTO_SMALL = 5000  # below this many free vertices "auto" uses qdldl (or SuperLU)

_CLASSES = {"pardiso": _Pardiso, "cholmod": _Cholmod, "qdldl": _Qdldl, "splu": _Splu, "cholespy": _Cholespy}


def default_backend() -> str:
    """The backend ``"auto"`` resolves to on this machine."""
    avail = available_backends()
    for name in ("pardiso", "cholmod", "splu"):
        if name in avail:
            return name
    return "splu"


def make_factorization(upper: sp.csr_matrix, backend: str = "auto") -> Factorization:
    """Create (and symbolically analyse) a factorisation for the fixed pattern of ``upper``.

    Parameters
    ----------
    upper : csr_matrix (n, n), upper triangle with diagonal of an SPD matrix.
    backend : one of :data:`BACKENDS` or ``"auto"``.
    """
    if backend == "auto":
        # measured (formfind bench, 2026-12-13): below ~5e3 unknowns qdldl, which keeps its symbolic
        # factorisation, is fastest per iteration (pavilion vault, 1e3 vertices: 1.0 ms against 2.1 ms for
        # SuperLU and PARDISO, whose solve call alone costs 0.6 ms); from ~1e4 on PARDISO wins (factorisation
        # 3.7 ms against 4.9 ms for qdldl and 14.9 ms for SuperLU).
        if upper.shape[0] < AUTO_SMALL:
            name = "qdldl" if "qdldl" in available_backends() else "splu"
        else:
            name = default_backend()
    else:
        name = check_backend(backend)
    return _CLASSES[name](upper)


def check_backend(backend) -> str:
    """``backend`` itself when it is ``"auto"`` or a known, installed backend; an OptionError naming it and the
    choices (unknown) or its install step (not installed) otherwise. Called before long runs (``compare``) so
    that a typo fails at once rather than in every variant."""
    if backend == "auto":
        return backend
    if backend not in _CLASSES:
        raise OptionError(f"unknown solver backend {backend!r}{did_you_mean(backend, ('auto', *BACKENDS))}; choose "
                          f"one of auto, {', '.join(BACKENDS)}")
    if backend not in available_backends():
        hint = {"pardiso": "pip install pypardiso", "cholmod": "apt-get install libsuitesparse-dev && "
                "pip install 'formfind[cholmod]'", "qdldl": "pip install qdldl", "cholespy": "pip install cholespy"}
        raise OptionError(f"solver backend {backend!r} is not installed; {hint.get(backend, '')}")
    return backend
