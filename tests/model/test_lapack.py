"""The GIL-free LAPACK/BLAS calls agree with numpy and scipy on C-ordered arrays."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from mocap_gpdm.model._lapack import potrf_lower, potri_lower, syrk_lower, trmm_lower, trsm_lower, trtri_lower


def _spd(rng, n):
    A = rng.normal(size=(n, n))
    return A @ A.T + n * np.eye(n)


@pytest.mark.parametrize("n", [1, 5, 130])
def test_potrf_and_potri_write_the_lower_triangle_only(n, rng):
    K = _spd(rng, n)
    work = K.copy()
    assert potrf_lower(work) == 0
    L = np.tril(work)
    np.testing.assert_allclose(L, np.linalg.cholesky(K), rtol=1e-12, atol=1e-12)
    iu = np.triu_indices(n, 1)
    assert np.array_equal(work[iu], K[iu])  # the strict upper triangle is not touched
    assert potri_lower(work) == 0
    np.testing.assert_allclose(np.tril(work), np.tril(np.linalg.inv(K)), rtol=1e-10, atol=1e-14)


def test_potrf_reports_the_first_bad_minor():
    K = np.diag([1.0, 2.0, -1.0, 4.0])
    assert potrf_lower(K.copy()) == 3


@pytest.mark.parametrize("transpose", [False, True])
def test_syrk(transpose, rng):
    b = rng.normal(size=(6, 9) if transpose else (9, 6))
    c0 = _spd(rng, 9)
    c = c0.copy()
    out = syrk_lower(2.0, b, -0.5, c, transpose=transpose)
    assert out is c
    ref = 2.0 * (b.T @ b if transpose else b @ b.T) - 0.5 * c0
    np.testing.assert_allclose(np.tril(c), np.tril(ref), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("routine", ["solve", "product"])
@pytest.mark.parametrize("right", [False, True])
@pytest.mark.parametrize("transpose", [False, True])
def test_triangular_solve_and_product_against_numpy(routine, right, transpose, rng):
    L = np.linalg.cholesky(_spd(rng, 7))
    garbage = L + np.triu(rng.normal(size=(7, 7)), 1)  # the strict upper triangle is never read
    op = L.T if transpose else L
    if routine == "solve":
        op = np.linalg.inv(op)
    b = rng.normal(size=(3, 7) if right else (7, 3))
    ref = 1.5 * (b @ op if right else op @ b)
    out = (trsm_lower if routine == "solve" else trmm_lower)(garbage, b, right=right, transpose=transpose, alpha=1.5)
    assert out is b
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("n", [1, 6, 130])
def test_trtri_inverts_the_lower_triangle_in_place(n, rng):
    L = np.linalg.cholesky(_spd(rng, n))
    upper = np.triu(rng.normal(size=(n, n)), 1)
    work = L + upper
    assert trtri_lower(work) == 0
    np.testing.assert_allclose(np.tril(work) @ L, np.eye(n), atol=1e-12)
    assert np.array_equal(np.triu(work, 1), upper)  # the strict upper triangle is not touched
    singular = np.tril(np.ones((3, 3)))
    singular[1, 1] = 0.0
    assert trtri_lower(singular) == 2


def test_rejects_arrays_the_routines_would_misread(rng):
    with pytest.raises(ValueError, match="C-contiguous square float64"):
        potrf_lower(np.asfortranarray(_spd(rng, 4))[:, :3])
    with pytest.raises(ValueError, match="C-contiguous square float64"):
        potrf_lower(np.eye(3, dtype=np.float32))
    frozen = np.eye(3)
    frozen.flags.writeable = False
    with pytest.raises(ValueError, match="read-only"):
        potrf_lower(frozen)
    with pytest.raises(ValueError, match="does not fit"):
        trsm_lower(np.eye(3), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="does not fit"):
        trmm_lower(np.eye(3), np.zeros((4, 2)), right=True)
    with pytest.raises(ValueError, match="fitting c"):
        syrk_lower(1.0, np.zeros((4, 2)), 0.0, np.zeros((3, 3)))


def test_threads_factorise_their_own_matrices(rng):
    """Two threads at once (the GIL is released during the call) get exactly the serial results."""
    mats = [_spd(rng, 200) for _ in range(2)]
    serial = [m.copy() for m in mats]
    for m in serial:
        potrf_lower(m)
    side_by_side = [m.copy() for m in mats]
    threads = [threading.Thread(target=potrf_lower, args=(m,)) for m in side_by_side]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(serial, side_by_side, strict=True):
        assert np.array_equal(a, b)


def test_gemm_nt_update_adds_a_product_in_place(rng):
    from mocap_gpdm.model._lapack import gemm_nt_update

    a, b, c = rng.normal(size=(7, 3)), rng.normal(size=(5, 3)), rng.normal(size=(7, 5))
    expected = c - 0.5 * a @ b.T
    out = gemm_nt_update(-0.5, a, b, c)
    assert out is c
    np.testing.assert_allclose(c, expected, rtol=1e-13, atol=1e-13)
    with pytest.raises(ValueError, match="do not fit"):
        gemm_nt_update(1.0, a, b.T.copy(), c)
    with pytest.raises(ValueError, match="C-contiguous"):
        gemm_nt_update(1.0, a, b, np.asfortranarray(c))
