"""LAPACK and BLAS routines that release the GIL while they run (C-ordered float64 arrays, in place).

scipy's ``scipy.linalg.lapack`` / ``.blas`` wrappers (f2py) hold the GIL for the whole
call, so the GPDM's two GP terms on two threads took turns in every factorisation:
two 1500 × 1500 ``potrf`` on two threads took as long as one after the other. scipy
exports the same routines as C function pointers for Cython (``scipy.linalg.cython_lapack``
and ``cython_blas``, public API since scipy 0.16); called through ``ctypes``, which
releases the GIL for the duration of a foreign call, they run side by side (2.05× in the
same test on two cores). numba reaches LAPACK the same way.

Every matrix here is C-ordered, which Fortran reads as its transpose: the lower triangle
of a C-ordered matrix is the upper one of the Fortran matrix. So the routines below call
LAPACK with ``uplo = 'U'`` for a lower factor, and a triangular solve from the right in
C order is one from the left in Fortran order. The names say what happens in C order.
"""

from __future__ import annotations

import ctypes

import numpy as np
import scipy.linalg.cython_blas as _cython_blas
import scipy.linalg.cython_lapack as _cython_lapack

__all__ = ["potrf_lower", "potri_lower", "trtri_lower", "syrk_lower", "trsm_lower", "trmm_lower", "gemm_nt_update"]

_int_p = ctypes.POINTER(ctypes.c_int)
_dbl_p = ctypes.POINTER(ctypes.c_double)
_char_p = ctypes.c_char_p
_ptr = ctypes.c_void_p


def _routine(module, name: str, *argtypes):
    """The C function ``name`` that ``module`` exports for Cython, callable through ctypes."""
    capsule = module.__pyx_capi__[name]
    get_name = ctypes.pythonapi.PyCapsule_GetName
    get_name.restype, get_name.argtypes = ctypes.c_char_p, [ctypes.py_object]
    get_pointer = ctypes.pythonapi.PyCapsule_GetPointer
    get_pointer.restype, get_pointer.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
    address = get_pointer(capsule, get_name(capsule))
    return ctypes.CFUNCTYPE(None, *argtypes)(address)


# void dpotrf(char *uplo, int *n, double *a, int *lda, int *info); dpotri alike
_dpotrf = _routine(_cython_lapack, "dpotrf", _char_p, _int_p, _ptr, _int_p, _int_p)
_dpotri = _routine(_cython_lapack, "dpotri", _char_p, _int_p, _ptr, _int_p, _int_p)
# void dtrtri(char *uplo, char *diag, int *n, double *a, int *lda, int *info)
_dtrtri = _routine(_cython_lapack, "dtrtri", _char_p, _char_p, _int_p, _ptr, _int_p, _int_p)
# void dtrsm(char *side, char *uplo, char *transa, char *diag, int *m, int *n, double *alpha,
#            double *a, int *lda, double *b, int *ldb)
_dtrsm = _routine(_cython_blas, "dtrsm", _char_p, _char_p, _char_p, _char_p, _int_p, _int_p, _dbl_p, _ptr,
                  _int_p, _ptr, _int_p)  # fmt: skip
# void dtrmm(...): the same arguments as dtrsm
_dtrmm = _routine(_cython_blas, "dtrmm", _char_p, _char_p, _char_p, _char_p, _int_p, _int_p, _dbl_p, _ptr,
                  _int_p, _ptr, _int_p)  # fmt: skip
# void dsyrk(char *uplo, char *trans, int *n, int *k, double *alpha, double *a, int *lda,
#            double *beta, double *c, int *ldc)
_dsyrk = _routine(_cython_blas, "dsyrk", _char_p, _char_p, _int_p, _int_p, _dbl_p, _ptr, _int_p, _dbl_p, _ptr,
                  _int_p)  # fmt: skip

# void dgemm(char *transa, char *transb, int *m, int *n, int *k, double *alpha, double *a, int *lda,
#            double *b, int *ldb, double *beta, double *c, int *ldc)
_dgemm = _routine(_cython_blas, "dgemm", _char_p, _char_p, _int_p, _int_p, _int_p, _dbl_p, _ptr, _int_p, _ptr,
                  _int_p, _dbl_p, _ptr, _int_p)  # fmt: skip


def _int(value: int) -> ctypes.c_int:
    return ctypes.c_int(int(value))


def _check_square(a: np.ndarray, name: str, *, write: bool = True) -> int:
    if a.dtype != np.float64 or a.ndim != 2 or a.shape[0] != a.shape[1] or not a.flags.c_contiguous:
        raise ValueError(f"{name}: expected a C-contiguous square float64 array, got {a.dtype} {a.shape}")
    if write and not a.flags.writeable:
        raise ValueError(f"{name}: the array is read-only")
    return int(a.shape[0])


def potrf_lower(a: np.ndarray) -> int:
    """Cholesky factor in place: the lower triangle of ``a`` (n, n) becomes ``L``, ``L Lᵀ = a``.

    Reads and writes only the lower triangle. Returns LAPACK's ``info``: 0 on success,
    ``k > 0`` when the leading minor of order k is not positive definite.
    """
    n = _check_square(a, "a")
    info = ctypes.c_int(0)
    if n:
        _dpotrf(b"U", ctypes.byref(_int(n)), a.ctypes.data, ctypes.byref(_int(n)), ctypes.byref(info))
    return int(info.value)


def potri_lower(a: np.ndarray) -> int:
    """``(L Lᵀ)⁻¹`` in place from the lower factor ``L`` in ``a``'s lower triangle (lower triangle only)."""
    n = _check_square(a, "a")
    info = ctypes.c_int(0)
    if n:
        _dpotri(b"U", ctypes.byref(_int(n)), a.ctypes.data, ctypes.byref(_int(n)), ctypes.byref(info))
    return int(info.value)


def trtri_lower(a: np.ndarray) -> int:
    """Inverse in place of the lower triangular ``L`` in ``a``'s lower triangle (the strict upper one is not touched).

    Returns LAPACK's ``info``: 0 on success, ``k > 0`` when ``L_kk`` is exactly zero.
    """
    n = _check_square(a, "a")
    info = ctypes.c_int(0)
    if n:
        _dtrtri(b"U", b"N", ctypes.byref(_int(n)), a.ctypes.data, ctypes.byref(_int(n)), ctypes.byref(info))
    return int(info.value)


def syrk_lower(alpha: float, b: np.ndarray, beta: float, c: np.ndarray, *, transpose: bool = False) -> np.ndarray:
    """Lower triangle of ``c`` (n, n) ← ``alpha · b bᵀ + beta · c``, ``b`` (n, k), in place; returns ``c``.

    With ``transpose``, ``alpha · bᵀ b + beta · c`` for ``b`` (k, n).
    """
    n = _check_square(c, "c")
    rows = b.shape[1] if transpose else b.shape[0]
    if b.dtype != np.float64 or b.ndim != 2 or rows != n or not b.flags.c_contiguous:
        raise ValueError(f"b: expected a C-contiguous float64 array fitting c {c.shape}, got {b.dtype} {b.shape}")
    k = int(b.shape[0] if transpose else b.shape[1])
    if n == 0:
        return c
    # Fortran sees bᵀ: b bᵀ is trans = 'T' of it (leading dimension k), bᵀ b is trans = 'N' (n)
    _dsyrk(b"U", b"N" if transpose else b"T", ctypes.byref(_int(n)), ctypes.byref(_int(k)),
           ctypes.byref(ctypes.c_double(alpha)), b.ctypes.data, ctypes.byref(_int(max(n if transpose else k, 1))),
           ctypes.byref(ctypes.c_double(beta)), c.ctypes.data, ctypes.byref(_int(n)))  # fmt: skip
    return c


def trsm_lower(L: np.ndarray, b: np.ndarray, *, right: bool = False, transpose: bool = False,
               alpha: float = 1.0) -> np.ndarray:  # fmt: skip
    """Triangular solve with the lower triangle of ``L`` (m, m), in place on ``b``; returns ``b``.

    ``b ← alpha · op(L)⁻¹ b`` (``b`` (m, k)), or with ``right`` ``b ← alpha · b op(L)⁻¹``
    (``b`` (k, m)); ``op(L) = Lᵀ`` with ``transpose``. The strict upper triangle of ``L``
    is not read.
    """
    return _triangular(_dtrsm, L, b, right, transpose, alpha)


def _triangular(routine, L: np.ndarray, b: np.ndarray, right: bool, transpose: bool, alpha: float) -> np.ndarray:
    m = _check_square(L, "L", write=False)
    if b.dtype != np.float64 or b.ndim != 2 or not b.flags.c_contiguous or not b.flags.writeable:
        raise ValueError(f"b: expected a writeable C-contiguous 2-d float64 array, got {b.dtype} {b.shape}")
    if b.shape[1 if right else 0] != m:
        raise ValueError(f"b: shape {b.shape} does not fit L of shape {L.shape} (right={right})")
    rows, cols = b.shape
    if rows == 0 or cols == 0:
        return b
    # In Fortran b is bᵀ (cols × rows) and L is Lᵀ (upper): an operation from one side in C
    # order is one from the other side there, with the same op
    side = b"L" if right else b"R"
    routine(side, b"U", b"T" if transpose else b"N", b"N", ctypes.byref(_int(cols)), ctypes.byref(_int(rows)),
            ctypes.byref(ctypes.c_double(alpha)), L.ctypes.data, ctypes.byref(_int(m)), b.ctypes.data,
            ctypes.byref(_int(cols)))  # fmt: skip
    return b


def trmm_lower(L: np.ndarray, b: np.ndarray, *, right: bool = False, transpose: bool = False,
               alpha: float = 1.0) -> np.ndarray:  # fmt: skip
    """Triangular product with the lower triangle of ``L`` (m, m), in place on ``b``; returns ``b``.

    ``b ← alpha · op(L) b`` (``b`` (m, k)), or with ``right`` ``b ← alpha · b op(L)``
    (``b`` (k, m)); ``op(L) = Lᵀ`` with ``transpose``. Half the work of a matrix product;
    the strict upper triangle of ``L`` is not read.
    """
    return _triangular(_dtrmm, L, b, right, transpose, alpha)


def gemm_nt_update(alpha: float, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``c ← c + alpha · a bᵀ`` in place, ``a`` (r, k), ``b`` (s, k), ``c`` (r, s); returns ``c``.

    One BLAS gemm with ``beta = 1``: no (r, s) temporary and no second pass over ``c``, which
    ``c -= a @ b.T`` costs.
    """
    for name, x in (("a", a), ("b", b), ("c", c)):
        if x.dtype != np.float64 or x.ndim != 2 or not x.flags.c_contiguous:
            raise ValueError(f"{name}: expected a C-contiguous 2-d float64 array, got {x.dtype} {x.shape}")
    (r, k), s = a.shape, b.shape[0]
    if b.shape[1] != k or c.shape != (r, s) or not c.flags.writeable:
        raise ValueError(f"shapes {a.shape}, {b.shape} and {c.shape} do not fit c += a bᵀ (c writeable)")
    if r == 0 or s == 0 or k == 0:
        return c
    # Fortran sees cᵀ (s × r) += alpha · b aᵀ: b's memory is bᵀ (k × s), read transposed; a's is aᵀ
    _dgemm(b"T", b"N", ctypes.byref(_int(s)), ctypes.byref(_int(r)), ctypes.byref(_int(k)),
           ctypes.byref(ctypes.c_double(alpha)), b.ctypes.data, ctypes.byref(_int(k)), a.ctypes.data,
           ctypes.byref(_int(k)), ctypes.byref(ctypes.c_double(1.0)), c.ctypes.data, ctypes.byref(_int(s)))  # fmt: skip
    return c
