"""MKL PARDISO (through pypardiso's loader of MKL) for the Newton solver's vertex system.

One frame's numeric factorisation of the 10,000-face vertex system (30,603 unknowns) takes
33-36 ms of CPU with PARDISO's supernodal Cholesky (mtype 2, METIS ordering, one thread) against
83-98 ms with CHOLMOD on the same matrix (benchmarks/exact.py's section in benchmarks/README.md):
MKL's dense kernels, not the ordering (CHOLMOD with MKL's BLAS took as long as with OpenBLAS).

PARDISO keeps `maxfct` numeric factors of one sparsity structure under one handle, all on one
symbolic analysis (phase 11, made once per layout): `Analysis` is that handle, and each frame's
`Slot` is one of its factors (`mnum`), handed back to the pool when its frame's factor is dropped.
A layout that needs more factors at once than a handle holds opens another handle (its own
analysis).
"""
from __future__ import annotations

import ctypes
import weakref

import numpy as np

from origami_anim.errors import ConvergenceError

SLOTS = 32
"""Numeric factors per PARDISO handle (`maxfct`): PARDISO allocates a factor's memory when it is
first factorised, so unused slots cost nothing."""
SPD = 2  # mtype: real symmetric positive definite (the damped vertex system)
IPARM = {0: 1,  # iparm values given here (0-based; the rest PARDISO's defaults)
         1: 2,  # METIS nested dissection
         7: 0,  # no iterative refinement: the residual is ~1e-12 without (two steps tripled the solve)
         9: 8,  # pivot perturbation 1e-8 (only a non-SPD matrix would use it)
         34: 1}  # zero-based indices


SEQUENTIAL = 1  # MKL_THREADING_SEQUENTIAL
"""MKL runs on one thread, as CHOLMOD's serial OpenBLAS does: the project's parallelism is processes
(`--workers`), whose MKL threads would compete for the same cores (and an OpenMP pool started
before a fork is not safe in the child). Set before MKL's first call, else it does not take."""


def _library():
    from pypardiso.pardiso_wrapper import PyPardisoSolver  # finds MKL's mkl_rt as pypardiso does

    mkl = PyPardisoSolver().libmkl
    mkl.MKL_Set_Threading_Layer.restype = ctypes.c_int
    mkl.MKL_Set_Threading_Layer(ctypes.c_int(SEQUENTIAL))
    call = mkl.pardiso
    int_p, void_p = ctypes.POINTER(ctypes.c_int32), ctypes.c_void_p
    call.argtypes = [void_p, int_p, int_p, int_p, int_p, int_p, void_p, void_p, void_p, void_p, int_p, void_p, int_p,
                     void_p, void_p, int_p]
    call.restype = None
    return call


_PARDISO = None


def pardiso():
    global _PARDISO
    if _PARDISO is None:
        _PARDISO = _library()
    return _PARDISO


def available() -> bool:
    try:
        pardiso()
    except (ImportError, OSError, AttributeError):
        return False
    return True


class UpperTriangle:
    """A symmetric CSC layout's upper triangle in CSR (what PARDISO reads for mtype 2): the full
    matrix's CSC arrays read as CSR are the same matrix, so its upper triangle is each row's entries
    from the diagonal on, `take` of the data."""

    def __init__(self, indptr: np.ndarray, indices: np.ndarray):
        n = len(indptr) - 1
        row = np.repeat(np.arange(n), np.diff(indptr))
        upper = indices >= row
        self.take = np.flatnonzero(upper)
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(row[upper], minlength=n))]).astype(np.int32)
        self.indices = np.ascontiguousarray(indices[upper], dtype=np.int32)
        self.n = n


class Analysis:
    """One PARDISO handle: the symbolic analysis of a layout and up to SLOTS numeric factors on it."""

    def __init__(self, upper: UpperTriangle):
        self.upper = upper
        self.pt = np.zeros(64, dtype=np.int64)
        self.iparm = np.zeros(64, dtype=np.int32)
        for k, v in IPARM.items():
            self.iparm[k] = v
        self.free = list(range(SLOTS, 0, -1))
        self._call(11, 1, np.zeros(len(upper.take)), None, None)
        weakref.finalize(self, _release, self.pt, self.iparm, upper)

    def _call(self, phase: int, mnum: int, data, rhs, out, nrhs: int = 1) -> None:
        upper, error = self.upper, ctypes.c_int32(0)
        one = lambda v: ctypes.byref(ctypes.c_int32(v))  # noqa: E731
        pardiso()(self.pt.ctypes.data, one(SLOTS), one(mnum), one(SPD), one(phase), one(upper.n),
                  data.ctypes.data, upper.indptr.ctypes.data, upper.indices.ctypes.data, None, one(nrhs),
                  self.iparm.ctypes.data, one(0), None if rhs is None else rhs.ctypes.data,
                  None if out is None else out.ctypes.data, ctypes.byref(error))
        if error.value == -4:
            raise ConvergenceError("newton: the damped system is not positive definite (PARDISO: zero pivot)")
        if error.value != 0:
            raise ConvergenceError(f"newton: PARDISO failed (error {error.value}, phase {phase})")


def _release(pt, iparm, upper) -> None:
    if pt.any():
        error = ctypes.c_int32(0)
        one = lambda v: ctypes.byref(ctypes.c_int32(v))  # noqa: E731
        pardiso()(pt.ctypes.data, one(SLOTS), one(1), one(SPD), one(-1), one(upper.n), None,
                  upper.indptr.ctypes.data, upper.indices.ctypes.data, None, one(1), iparm.ctypes.data, one(0),
                  None, None, ctypes.byref(error))


def _drop(handle: Analysis, mnum: int) -> None:
    handle._call(0, mnum, np.zeros(len(handle.upper.take)), None, None)  # this factor's L only
    handle.free.append(mnum)


class Pool:
    """A layout's PARDISO handles, and their free factor slots."""

    def __init__(self, indptr: np.ndarray, indices: np.ndarray):
        self.upper = UpperTriangle(indptr, indices)
        self.handles: list[Analysis] = []

    def slot(self) -> "Slot":
        handle = next((h for h in self.handles if h.free), None)
        if handle is None:
            handle = Analysis(self.upper)
            self.handles.append(handle)
        return Slot(handle, handle.free.pop())


class Slot:
    """One frame's numeric factor in a PARDISO handle; dropped, its factor's memory is released
    (phase 0) and its slot goes back to the pool."""

    def __init__(self, handle: Analysis, mnum: int):
        self.handle, self.mnum = handle, mnum
        self._data = None
        weakref.finalize(self, _drop, handle, mnum)

    def factorise(self, matrix) -> None:
        """Factorise `matrix` (the layout's symmetric CSC matrix)."""
        self._data = np.ascontiguousarray(matrix.data[self.handle.upper.take])
        self.handle._call(22, self.mnum, self._data, None, None)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        rhs = np.ascontiguousarray(rhs, dtype=float)
        out = np.empty_like(rhs)
        self.handle._call(33, self.mnum, self._data, rhs, out)
        return out
