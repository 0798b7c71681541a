"""Tangent basis, central projection, the map h and projected Gaussians."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from scipy.spatial.transform import Rotation
from scipy.stats import multivariate_normal

from mocap_gpdm.geometry import (
    ProjectedGaussian,
    central_projection,
    central_projection_inverse,
    dual_quaternion_from_rotation_translation,
    dual_quaternion_from_velocity,
    quaternion_conjugate,
    quaternion_product,
    random_quaternions,
    rotation_translation_from_dual_quaternion,
    tangent_basis,
    velocity_from_dual_quaternions,
)
from mocap_gpdm.geometry.testing import assert_dual_quaternion_equal, assert_quaternion_equal
from tests.strategies import tangent_vectors, unit_dual_quaternions, unit_quaternions

VOLUME_S3_MOD_SIGN = np.pi**2  # half of |S3| = 2π²


def random_dual_quaternions(rng, n, scale=3.0):
    return dual_quaternion_from_rotation_translation(random_quaternions(rng, n), scale * rng.standard_normal((n, 3)))


def uniform_s3(rng, n):
    p = rng.standard_normal((n, 4))
    return p / np.linalg.norm(p, axis=-1, keepdims=True)


def rotated_covariance(seed, eigenvalues):
    """Q diag(eigenvalues) Qᵀ with a seeded random orthogonal Q."""
    k = len(eigenvalues)
    Q, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((k, k)))
    cov = Q @ np.diag(eigenvalues) @ Q.T
    return 0.5 * (cov + cov.T)


def orthogonal_to(q):
    """A unit quaternion orthogonal to q: q ⊗ (0, e_x), a rotation by π away."""
    return quaternion_product(q, [0.0, 1.0, 0.0, 0.0])


# --------------------------------------------------------------------------- #
# tangent_basis                                                                #
# --------------------------------------------------------------------------- #
def test_tangent_basis_orthonormal_and_orthogonal_to_q(rng):
    q = random_quaternions(rng, 100)
    B = tangent_basis(q)
    assert B.shape == (100, 4, 3)
    np.testing.assert_allclose(np.swapaxes(B, -1, -2) @ B, np.broadcast_to(np.eye(3), (100, 3, 3)), atol=1e-14)
    np.testing.assert_allclose(np.einsum("nij,ni->nj", B, q), 0.0, atol=1e-15)


def test_tangent_basis_columns_are_q_times_unit_vectors(rng):
    q = random_quaternions(rng, 50)
    B = tangent_basis(q)
    for i in range(3):
        e = np.zeros(4)
        e[1 + i] = 1.0
        np.testing.assert_allclose(B[..., :, i], quaternion_product(q, e), atol=1e-15)


def test_tangent_basis_orientation(rng):
    q = np.concatenate([random_quaternions(rng, 100), -random_quaternions(rng, 10)])
    frames = np.concatenate([q[:, :, None], tangent_basis(q)], axis=-1)
    np.testing.assert_allclose(np.linalg.det(frames), 1.0, atol=1e-13)


def test_tangent_basis_at_identity():
    np.testing.assert_array_equal(tangent_basis([1.0, 0.0, 0.0, 0.0]), np.eye(4)[:, 1:])


def test_tangent_basis_rejects_non_unit():
    with pytest.raises(ValueError, match="unit quaternion"):
        tangent_basis([2.0, 0.0, 0.0, 0.0])


# --------------------------------------------------------------------------- #
# central_projection                                                           #
# --------------------------------------------------------------------------- #
def test_central_projection_unit_and_in_hemisphere(rng):
    q = random_quaternions(rng, 200)
    v = 10.0 * rng.standard_normal((200, 3))
    p = central_projection(q, v)
    np.testing.assert_allclose(np.linalg.norm(p, axis=-1), 1.0, atol=1e-14)
    assert np.all(np.sum(p * q, axis=-1) > 0.0)


def test_central_projection_explicit_formula(rng):
    q = random_quaternions(rng, 100)
    v = 3.0 * rng.standard_normal((100, 3))
    B = tangent_basis(q)
    u = q + np.einsum("nij,nj->ni", B, v)
    expected = u / np.linalg.norm(u, axis=-1, keepdims=True)
    np.testing.assert_allclose(central_projection(q, v), expected, atol=1e-14)


def test_central_projection_is_rotation_by_twice_atan(rng):
    q = random_quaternions(rng, 100)
    v = 4.0 * rng.standard_normal((100, 3))
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    rotvec = 2.0 * np.arctan(norm) * v / norm
    r = Rotation.from_rotvec(rotvec).as_quat(scalar_first=True)
    assert_quaternion_equal(central_projection(q, v), quaternion_product(q, r), atol=1e-14)


def test_central_projection_of_zero_is_q(rng):
    q = random_quaternions(rng, 20)
    np.testing.assert_allclose(central_projection(q, np.zeros(3)), q, atol=0)


def test_central_projection_broadcasts(rng):
    q = random_quaternions(rng)
    v = rng.standard_normal((4, 5, 3))
    assert central_projection(q, v).shape == (4, 5, 4)


def test_central_projection_bad_input(rng):
    with pytest.raises(ValueError, match="shape"):
        central_projection([1.0, 0.0, 0.0, 0.0], np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        central_projection([1.0, 0.0, 0.0, 0.0], [np.nan, 0.0, 0.0])


# --------------------------------------------------------------------------- #
# central_projection_inverse                                                   #
# --------------------------------------------------------------------------- #
@settings(max_examples=100, deadline=None)
@given(q=unit_quaternions(), v=tangent_vectors(scale=50.0))
def test_inverse_after_projection_property(q, v):
    back = central_projection_inverse(q, central_projection(q, v))
    np.testing.assert_allclose(back, v, rtol=1e-9, atol=1e-9)


def test_projection_after_inverse(rng):
    q = random_quaternions(rng, 300)
    p = random_quaternions(rng, 300)
    # flip p into the open hemisphere of q, so Π(Π⁻¹(p)) is p itself
    p = np.where(np.sum(p * q, axis=-1, keepdims=True) < 0.0, -p, p)
    back = central_projection(q, central_projection_inverse(q, p))
    np.testing.assert_allclose(back, p, atol=1e-10)


def test_projection_after_inverse_other_hemisphere(rng):
    q = random_quaternions(rng, 100)
    p = random_quaternions(rng, 100)
    assert_quaternion_equal(central_projection(q, central_projection_inverse(q, p)), p, atol=1e-10)


def test_inverse_sign_invariance(rng):
    q = random_quaternions(rng, 100)
    p = random_quaternions(rng, 100)
    np.testing.assert_allclose(central_projection_inverse(q, -p), central_projection_inverse(q, p), atol=0)
    np.testing.assert_allclose(central_projection_inverse(-q, p), central_projection_inverse(q, p), atol=0)


def test_inverse_of_q_is_zero(rng):
    q = random_quaternions(rng, 10)
    np.testing.assert_allclose(central_projection_inverse(q, q), 0.0, atol=1e-15)


def test_inverse_orthogonal_raises(rng):
    q = random_quaternions(rng, 5)
    p = q.copy()
    p[3] = orthogonal_to(q[3])
    with pytest.raises(ValueError, match=r"1 rotation\(s\) lie at angle π"):
        central_projection_inverse(q, p)


def test_inverse_rejects_non_unit():
    with pytest.raises(ValueError, match="p: expected unit quaternion"):
        central_projection_inverse([1.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0])


# --------------------------------------------------------------------------- #
# the map h and its inverse                                                    #
# --------------------------------------------------------------------------- #
def test_h_rotation_and_translation_parts(rng):
    dq = random_dual_quaternions(rng, 100)
    v = np.concatenate([2.0 * rng.standard_normal((100, 3)), 5.0 * rng.standard_normal((100, 3))], axis=-1)
    out = dual_quaternion_from_velocity(dq, v)
    q, t = rotation_translation_from_dual_quaternion(dq)
    q_next, t_next = rotation_translation_from_dual_quaternion(out)
    np.testing.assert_allclose(q_next, central_projection(q, v[:, :3]), atol=1e-14)
    np.testing.assert_allclose(t_next, t + v[:, 3:], atol=1e-12)


def test_h_of_zero_is_identity_map(rng):
    dq = random_dual_quaternions(rng, 20)
    np.testing.assert_allclose(dual_quaternion_from_velocity(dq, np.zeros(6)), dq, atol=1e-14)


def test_h_output_is_unit_dual_quaternion(rng):
    dq = random_dual_quaternions(rng, 100)
    out = dual_quaternion_from_velocity(dq, 5.0 * rng.standard_normal((100, 6)))
    np.testing.assert_allclose(np.linalg.norm(out[:, :4], axis=-1), 1.0, atol=1e-14)
    np.testing.assert_allclose(np.sum(out[:, :4] * out[:, 4:], axis=-1), 0.0, atol=1e-13)


@settings(max_examples=100, deadline=None)
@given(dq=unit_dual_quaternions(), v_rot=tangent_vectors(scale=20.0), v_tra=tangent_vectors(scale=20.0))
def test_velocity_after_h_property(dq, v_rot, v_tra):
    v = np.concatenate([v_rot, v_tra])
    back = velocity_from_dual_quaternions(dq, dual_quaternion_from_velocity(dq, v))
    np.testing.assert_allclose(back, v, rtol=1e-9, atol=1e-9)


def test_h_after_velocity(rng):
    a = random_dual_quaternions(rng, 200)
    b = random_dual_quaternions(rng, 200)
    assert_dual_quaternion_equal(dual_quaternion_from_velocity(a, velocity_from_dual_quaternions(a, b)), b, atol=1e-9)


def test_velocity_sign_invariance(rng):
    a = random_dual_quaternions(rng, 50)
    b = random_dual_quaternions(rng, 50)
    v = velocity_from_dual_quaternions(a, b)
    np.testing.assert_allclose(velocity_from_dual_quaternions(a, -b), v, atol=1e-12)
    np.testing.assert_allclose(velocity_from_dual_quaternions(-a, b), v, atol=1e-12)


def test_trajectory_velocities_and_reintegration(rng):
    T = 60
    steps = central_projection(random_quaternions(rng, T), 0.2 * rng.standard_normal((T, 3)))
    q = np.empty((T, 4))
    q[0] = random_quaternions(rng)
    for i in range(1, T):
        q[i] = quaternion_product(q[i - 1], steps[i])
    q *= rng.choice([-1.0, 1.0], size=(T, 1))  # arbitrary signs along the trajectory
    t = np.cumsum(0.1 * rng.standard_normal((T, 3)), axis=0)
    dq = dual_quaternion_from_rotation_translation(q, t)

    v = velocity_from_dual_quaternions(dq[:-1], dq[1:])
    assert v.shape == (T - 1, 6)
    np.testing.assert_allclose(v[:, 3:], np.diff(t, axis=0), atol=1e-12)

    x = dq[0]
    for i in range(T - 1):
        x = dual_quaternion_from_velocity(x, v[i])
        assert_dual_quaternion_equal(x, dq[i + 1], atol=1e-10)


def test_velocity_rotation_by_pi_raises(rng):
    a = random_dual_quaternions(rng, 3)
    q, t = rotation_translation_from_dual_quaternion(a)
    b = dual_quaternion_from_rotation_translation(orthogonal_to(q), t)
    with pytest.raises(ValueError, match="dq_next"):
        velocity_from_dual_quaternions(a, b)


def test_h_bad_input():
    dq = np.array([1.0, 0, 0, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="shape"):
        dual_quaternion_from_velocity(dq, np.zeros(3))
    with pytest.raises(ValueError, match="dual quaternion"):
        dual_quaternion_from_velocity(2.0 * dq, np.zeros(6))


def test_large_batches_match_small_batches(rng):
    # large inputs may be evaluated block by block; results must not depend on
    # that, including when one argument is broadcast against the other
    n = 40_000
    q = random_quaternions(rng, n)
    v = 2.0 * rng.standard_normal((n, 3))
    q0 = random_quaternions(rng)
    p = central_projection(q, v)
    p0 = central_projection(q0, v.reshape(8, 5000, 3))
    assert p0.shape == (8, 5000, 4)
    back = central_projection_inverse(q, p)
    dq = random_dual_quaternions(rng, n)
    w = 2.0 * rng.standard_normal((n, 6))
    dq_next = dual_quaternion_from_velocity(dq, w)
    w_back = velocity_from_dual_quaternions(dq, dq_next)
    for s in (slice(0, 1000), slice(17_000, 18_000), slice(n - 1000, n)):
        np.testing.assert_allclose(p[s], central_projection(q[s], v[s]), atol=1e-15)
        np.testing.assert_allclose(p0.reshape(n, 4)[s], central_projection(q0, v[s]), atol=1e-15)
        np.testing.assert_allclose(back[s], central_projection_inverse(q[s], p[s]), atol=1e-15)
        np.testing.assert_allclose(dq_next[s], dual_quaternion_from_velocity(dq[s], w[s]), atol=1e-15)
        np.testing.assert_allclose(w_back[s], velocity_from_dual_quaternions(dq[s], dq_next[s]), atol=1e-15)
    np.testing.assert_allclose(back, v, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(w_back, w, rtol=1e-9, atol=1e-9)


# --------------------------------------------------------------------------- #
# ProjectedGaussian on S3                                                      #
# --------------------------------------------------------------------------- #
@pytest.fixture
def s3_gaussian(rng):
    base = random_quaternions(rng)
    return ProjectedGaussian(base, np.array([0.3, -0.2, 0.5]), rotated_covariance(3, [0.5, 1.0, 2.0]))


def test_s3_normalisation_uniform_monte_carlo(s3_gaussian, rng):
    p = uniform_s3(rng, 400_000)
    f = np.exp(s3_gaussian.logpdf(p))
    est = VOLUME_S3_MOD_SIGN * f.mean()
    stderr = VOLUME_S3_MOD_SIGN * f.std() / np.sqrt(f.size)
    assert abs(est - 1.0) < 5.0 * stderr + 0.01, (est, stderr)


def test_s3_normalisation_importance_sampling_on_a_cap(s3_gaussian, rng):
    # E_x[1/pdf(x) · 1{x ∈ A}] = vol(A). Over the whole hemisphere 1/pdf has infinite
    # variance (the chart edge is rarely sampled), so use the cap of geodesic radius
    # θ around the base, whose volume is 2π(θ - sin θ cos θ).
    x = s3_gaussian.sample(rng, 400_000)
    angle = np.arccos(np.clip(np.abs(x @ s3_gaussian.base), 0.0, 1.0))
    for theta in (np.pi / 4, np.pi / 3):
        w = np.where(angle < theta, np.exp(-s3_gaussian.logpdf(x)), 0.0)
        est, stderr = w.mean(), w.std() / np.sqrt(w.size)
        volume = 2.0 * np.pi * (theta - np.sin(theta) * np.cos(theta))
        assert abs(est - volume) < 5.0 * stderr + 0.01 * volume, (theta, est, volume, stderr)


def test_s3_samples_follow_the_density_bin_by_bin(s3_gaussian, rng):
    """Monte Carlo: the share of samples in each cell equals the density's mass there.

    Cells: the angle of the rotation from the base (8 bins up to π) crossed with the sign of
    the sample's rotation axis along a fixed direction; the mass of a cell is estimated from
    uniform points on S3/±1 weighted by the density (``π² · E[p · 1{cell}]``).
    """
    direction = np.array([0.6, -0.48, 0.64])

    def cells(x):
        r = quaternion_product(quaternion_conjugate(s3_gaussian.base), x)  # rotation from the base
        r = r * np.sign(r[:, :1] + (r[:, :1] == 0))
        angle = 2.0 * np.arccos(np.clip(r[:, 0], -1.0, 1.0))
        return np.minimum((angle / np.pi * 8).astype(int), 7) * 2 + (r[:, 1:] @ direction > 0)

    n = 200_000
    share = np.bincount(cells(s3_gaussian.sample(rng, n)), minlength=16) / n
    u = uniform_s3(rng, 400_000)
    w = VOLUME_S3_MOD_SIGN * np.exp(s3_gaussian.logpdf(u))
    idx = cells(u)
    mass = np.bincount(idx, weights=w, minlength=16) / u.shape[0]
    err = np.sqrt(np.bincount(idx, weights=w**2, minlength=16) / u.shape[0] - mass**2) / np.sqrt(u.shape[0])
    err = np.hypot(err, np.sqrt(share * (1 - share) / n))
    assert share.sum() == pytest.approx(1.0) and mass.sum() == pytest.approx(1.0, abs=0.02)
    np.testing.assert_array_less(np.abs(share - mass), 5 * err + 2e-3)


def test_se3_samples_follow_the_density(se3_gaussian, rng):
    """Monte Carlo on SE(3): sample means of test functions against the density's (importance sampling)."""
    _, t_base = rotation_translation_from_dual_quaternion(se3_gaussian.base)
    centre = t_base + se3_gaussian.mean[3:]
    half = 6.0 * np.sqrt(np.diag(se3_gaussian.cov)[3:])
    n = 400_000
    t = centre + rng.uniform(-1.0, 1.0, (n, 3)) * half
    u = dual_quaternion_from_rotation_translation(uniform_s3(rng, n), t)
    w = np.exp(se3_gaussian.logpdf(u)) * VOLUME_S3_MOD_SIGN * np.prod(2.0 * half)
    x = se3_gaussian.sample(rng, 200_000)

    def tests(dq):  # |<q, base>|, translation x, rotation sign-free product with translation y
        q, tr = rotation_translation_from_dual_quaternion(dq)
        c = np.abs(q @ se3_gaussian.base[:4])
        return np.stack([c, tr[:, 0], c * tr[:, 1]], axis=1)

    expected = (w[:, None] * tests(u)).mean(axis=0)
    stderr = (w[:, None] * tests(u)).std(axis=0) / np.sqrt(n)
    got = tests(x).mean(axis=0)
    np.testing.assert_allclose(got, expected, atol=5 * stderr.max() + 1e-3)


def test_s3_logpdf_matches_scipy(s3_gaussian, rng):
    x = s3_gaussian.sample(rng, 500)
    v = central_projection_inverse(s3_gaussian.base, x)
    expected = multivariate_normal(s3_gaussian.mean, s3_gaussian.cov).logpdf(v) + 2.0 * np.log1p(np.sum(v * v, axis=-1))
    np.testing.assert_allclose(s3_gaussian.logpdf(x), expected, rtol=1e-10, atol=1e-10)


def test_s3_logpdf_at_chosen_tangent_vectors(s3_gaussian, rng):
    v = 3.0 * rng.standard_normal((300, 3))
    x = central_projection(s3_gaussian.base, v)
    expected = multivariate_normal(s3_gaussian.mean, s3_gaussian.cov).logpdf(v) + 2.0 * np.log1p(np.sum(v * v, axis=-1))
    np.testing.assert_allclose(s3_gaussian.logpdf(x), expected, rtol=1e-9, atol=1e-9)


def test_s3_samples_in_hemisphere_and_sign_invariance(s3_gaussian, rng):
    x = s3_gaussian.sample(rng, 1000)
    assert x.shape == (1000, 4)
    np.testing.assert_allclose(np.linalg.norm(x, axis=-1), 1.0, atol=1e-14)
    assert np.all(x @ s3_gaussian.base > 0.0)
    np.testing.assert_allclose(s3_gaussian.logpdf(-x), s3_gaussian.logpdf(x), atol=1e-12)


def test_s3_samples_have_the_tangent_moments(s3_gaussian, rng):
    v = central_projection_inverse(s3_gaussian.base, s3_gaussian.sample(rng, 100_000))
    np.testing.assert_allclose(v.mean(axis=0), s3_gaussian.mean, atol=0.03)
    np.testing.assert_allclose(np.cov(v.T), s3_gaussian.cov, atol=0.05)


def test_s3_logpdf_on_chart_edge_is_minus_inf(s3_gaussian):
    assert s3_gaussian.logpdf(orthogonal_to(s3_gaussian.base)) == -np.inf


def test_s3_batched(rng):
    base = random_quaternions(rng, 5)
    mean = 0.3 * rng.standard_normal((5, 3))
    A = rng.standard_normal((5, 3, 3))
    cov = A @ np.swapaxes(A, -1, -2) + 0.5 * np.eye(3)
    g = ProjectedGaussian(base, mean, cov)
    assert g.batch_shape == (5,)
    x = g.sample(rng, 7)
    assert x.shape == (7, 5, 4)
    logp = g.logpdf(x)
    assert logp.shape == (7, 5)
    for i in range(5):
        single = ProjectedGaussian(base[i], mean[i], cov[i])
        np.testing.assert_allclose(logp[:, i], single.logpdf(x[:, i]), rtol=1e-12, atol=1e-12)
        assert np.all(x[:, i] @ base[i] > 0.0)


def test_sample_count_validation(s3_gaussian, rng):
    assert s3_gaussian.sample(rng, 0).shape == (0, 4)
    with pytest.raises(ValueError, match="non-negative integer"):
        s3_gaussian.sample(rng, -1)
    with pytest.raises(ValueError, match="non-negative integer"):
        s3_gaussian.sample(rng, 2.5)


def test_samples_are_reproducible(s3_gaussian):
    a = s3_gaussian.sample(np.random.default_rng(7), 10)
    b = s3_gaussian.sample(np.random.default_rng(7), 10)
    np.testing.assert_array_equal(a, b)


# --------------------------------------------------------------------------- #
# ProjectedGaussian on SE(3)                                                   #
# --------------------------------------------------------------------------- #
@pytest.fixture
def se3_gaussian(rng):
    base = dual_quaternion_from_rotation_translation(random_quaternions(rng), rng.standard_normal(3))
    mean = 0.3 * rng.standard_normal(6)
    return ProjectedGaussian(base, mean, rotated_covariance(11, [0.3, 0.45, 0.8, 1.0, 1.5, 2.5]))


def test_se3_samples_are_unit_dual_quaternions(se3_gaussian, rng):
    x = se3_gaussian.sample(rng, 1000)
    assert se3_gaussian.on_se3
    assert x.shape == (1000, 8)
    np.testing.assert_allclose(np.linalg.norm(x[:, :4], axis=-1), 1.0, atol=1e-14)
    np.testing.assert_allclose(np.sum(x[:, :4] * x[:, 4:], axis=-1), 0.0, atol=1e-13)
    assert np.all(x[:, :4] @ se3_gaussian.base[:4] > 0.0)
    np.testing.assert_allclose(se3_gaussian.logpdf(-x), se3_gaussian.logpdf(x), atol=1e-12)


def test_se3_logpdf_matches_scipy(se3_gaussian, rng):
    v = 2.0 * rng.standard_normal((300, 6))
    x = dual_quaternion_from_velocity(se3_gaussian.base, v)
    ref = multivariate_normal(se3_gaussian.mean, se3_gaussian.cov)
    expected = ref.logpdf(v) + 2.0 * np.log1p(np.sum(v[:, :3] ** 2, axis=-1))
    np.testing.assert_allclose(se3_gaussian.logpdf(x), expected, rtol=1e-9, atol=1e-9)

    x = se3_gaussian.sample(rng, 300)
    v = velocity_from_dual_quaternions(se3_gaussian.base, x)
    expected = ref.logpdf(v) + 2.0 * np.log1p(np.sum(v[:, :3] ** 2, axis=-1))
    np.testing.assert_allclose(se3_gaussian.logpdf(x), expected, rtol=1e-10, atol=1e-10)


def test_se3_normalisation_importance_sampling(se3_gaussian, rng):
    n = 400_000
    _, t_base = rotation_translation_from_dual_quaternion(se3_gaussian.base)
    centre = t_base + se3_gaussian.mean[3:]
    half = 6.0 * np.sqrt(np.diag(se3_gaussian.cov)[3:])  # box of ±6σ per axis
    t = centre + rng.uniform(-1.0, 1.0, (n, 3)) * half
    x = dual_quaternion_from_rotation_translation(uniform_s3(rng, n), t)
    # proposal density on (S3/±1) × box is 1 / (π² · box volume)
    w = np.exp(se3_gaussian.logpdf(x)) * VOLUME_S3_MOD_SIGN * np.prod(2.0 * half)
    est, stderr = w.mean(), w.std() / np.sqrt(n)
    assert abs(est - 1.0) < 5.0 * stderr + 0.01, (est, stderr)


def test_se3_batched(rng):
    base = random_dual_quaternions(rng, 4)
    g = ProjectedGaussian(base, np.zeros(6), np.eye(6))
    x = g.sample(rng, 3)
    assert x.shape == (3, 4, 8)
    assert g.logpdf(x).shape == (3, 4)


# --------------------------------------------------------------------------- #
# ProjectedGaussian: bad parameters                                            #
# --------------------------------------------------------------------------- #
def test_non_symmetric_covariance():
    cov = np.eye(3)
    cov[0, 1] = 0.5
    with pytest.raises(ValueError, match="symmetric"):
        ProjectedGaussian(np.array([1.0, 0, 0, 0]), np.zeros(3), cov)


def test_indefinite_covariance():
    with pytest.raises(ValueError, match=r"positive definite.*smallest eigenvalue -0\.5"):
        ProjectedGaussian(np.array([1.0, 0, 0, 0]), np.zeros(3), np.diag([1.0, 2.0, -0.5]))
    with pytest.raises(ValueError, match="smallest eigenvalue"):
        ProjectedGaussian(np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros((3, 3)))


def test_covariance_wrong_shape():
    with pytest.raises(ValueError, match="cov"):
        ProjectedGaussian(np.array([1.0, 0, 0, 0]), np.zeros(3), np.eye(6))
    with pytest.raises(ValueError, match="mean"):
        ProjectedGaussian(np.array([1.0, 0, 0, 0, 0, 0, 0, 0]), np.zeros(3), np.eye(3))


def test_non_unit_base():
    with pytest.raises(ValueError, match="base: expected unit quaternion"):
        ProjectedGaussian(np.array([1.0, 0.5, 0, 0]), np.zeros(3), np.eye(3))
    with pytest.raises(ValueError, match="base"):
        ProjectedGaussian(np.array([1.0, 0, 0, 0, 0.5, 0, 0, 0]), np.zeros(6), np.eye(6))


def test_logpdf_rejects_non_unit_x(s3_gaussian):
    with pytest.raises(ValueError, match="x: expected unit quaternion"):
        s3_gaussian.logpdf([1.0, 1.0, 0.0, 0.0])
