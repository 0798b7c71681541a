"""Kernel contract (after sklearn's test_kernels.py): gradients by finite differences,
auto vs cross, diag, theta round trips, contracted gradients, and definiteness."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gpdm.model.kernels import (
    KERNEL_NAMES,
    RBF,
    ArcKernel,
    ChordalKernel,
    Constant,
    Linear,
    MagKernel,
    SE3Kernel,
    White,
    make_kernel,
)
from mocap_gpdm.model.spaces import Euclidean, UnitDualQuaternions, UnitQuaternions

EPS = 1e-6


def kernels():
    e3 = Euclidean(3)
    return {
        "rbf": RBF(3, variance=1.3, length_scale=0.8),
        "rbf_ard": RBF(3, variance=0.7, length_scale=[0.5, 1.0, 2.0]),
        "linear": Linear(3, variance=0.5),
        "constant": Constant(2.0, space=e3),
        "white": White(0.1, space=e3),
        "sum_product": RBF(3, length_scale=1.5) * Linear(3) + White(0.05, space=e3),
        "fixed": RBF(3, variance=2.0, length_scale=0.7, fixed=("variance",)),
        "arc": ArcKernel(variance=1.2, length_scale=0.4),
        "chordal": ChordalKernel(variance=0.9, length_scale=1.1),
        "mag": MagKernel(variance=1.1, length_scale=0.9),
        "se3": SE3Kernel(variance=1.0, rotation_length_scale=0.8, translation_length_scale=1.7),
        "se3_arc": SE3Kernel(rotation_distance="arc", rotation_length_scale=0.6, translation_length_scale=1.2),
        "se3_times_constant": SE3Kernel() * 2.0,
    }


KERNELS = kernels()


def points(kernel, rng, n=7, ambient=False):
    X = kernel.space.random(rng, n)
    if ambient and not isinstance(kernel.space, Euclidean):
        X = X * rng.uniform(0.5, 2.0, (n, 1))  # the kernels are defined on ambient coordinates
    return X


def numeric_theta_gradient(kernel, X):
    th = kernel.theta
    cols = [
        (kernel.clone_with_theta(th + EPS * e)(X) - kernel.clone_with_theta(th - EPS * e)(X)) / (2 * EPS)
        for e in np.eye(th.size)
    ]
    return np.stack(cols, axis=-1) if cols else np.zeros(X.shape[:1] * 2 + (0,))


@pytest.mark.parametrize("name", KERNELS)
def test_kernel_gradient(name, rng):
    kernel = KERNELS[name]
    X = points(kernel, rng)
    K, dK = kernel(X, eval_gradient=True)
    assert dK.shape == K.shape + (kernel.n_theta,)
    np.testing.assert_allclose(dK, numeric_theta_gradient(kernel, X), atol=1e-7)


@pytest.mark.parametrize("name", KERNELS)
def test_contracted_theta_gradient(name, rng):
    kernel = KERNELS[name]
    X = points(kernel, rng)
    W = rng.normal(size=(7, 7))
    W = W + W.T
    _, dK = kernel(X, eval_gradient=True)
    np.testing.assert_allclose(kernel.gram(X).theta_gradient(W), np.einsum("ij,ijp->p", W, dK), rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("name", KERNELS)
def test_input_gradient(name, rng):
    kernel = KERNELS[name]
    X = points(kernel, rng, ambient=True)
    A = rng.normal(size=(7, 7))
    A = A + A.T
    analytic = kernel.gram(X).input_gradient(A)
    numeric = np.zeros_like(X)
    for i in range(X.shape[0]):
        for d in range(X.shape[1]):
            Xp, Xm = X.copy(), X.copy()
            Xp[i, d] += EPS
            Xm[i, d] -= EPS
            numeric[i, d] = (np.sum(A * kernel(Xp)) - np.sum(A * kernel(Xm))) / (2 * EPS)
    np.testing.assert_allclose(analytic, numeric, atol=1e-6)


@pytest.mark.parametrize("name", KERNELS)
def test_auto_vs_cross_and_diag(name, rng):
    kernel = KERNELS[name]
    X = points(kernel, rng)
    K = kernel(X)
    np.testing.assert_allclose(K, K.T, atol=1e-15)
    if name not in ("white", "sum_product"):  # white noise is zero across two point sets
        np.testing.assert_allclose(kernel(X, X), K, atol=1e-12)
    np.testing.assert_allclose(kernel.diag(X), np.diag(K), atol=1e-12)


@pytest.mark.parametrize("name", KERNELS)
def test_theta_round_trip(name):
    kernel = KERNELS[name]
    theta = kernel.theta
    assert theta.shape == (kernel.n_theta,) == (len(kernel.theta_names),)
    assert kernel.bounds.shape == (kernel.n_theta, 2)
    clone = kernel.clone_with_theta(theta + 0.3)
    np.testing.assert_allclose(clone.theta, theta + 0.3)
    np.testing.assert_allclose(kernel.theta, theta)  # the original is untouched
    with pytest.raises(ValueError, match="theta"):
        kernel.clone_with_theta(np.zeros(kernel.n_theta + 1))


@pytest.mark.parametrize("name", ["arc", "chordal", "mag", "se3", "se3_arc"])
def test_rotation_kernels_ignore_the_sign_of_q(name, rng):
    kernel = KERNELS[name]
    X = points(kernel, rng)
    flipped = X * rng.choice([-1.0, 1.0], size=(X.shape[0], 1))
    np.testing.assert_allclose(kernel(flipped), kernel(X), atol=1e-12)


def test_rbf_closed_form(rng):
    X = rng.normal(size=(4, 2))
    k = RBF(2, variance=2.0, length_scale=[0.5, 3.0])
    expected = 2.0 * np.exp(
        -0.5 * (((X[:, None, 0] - X[None, :, 0]) / 0.5) ** 2 + ((X[:, None, 1] - X[None, :, 1]) / 3.0) ** 2)
    )
    np.testing.assert_allclose(k(X), expected, atol=1e-14)


def test_paper_kernels_closed_form(rng):
    from mocap_gpdm.geometry import arc_distance, mag_distance

    Q = UnitQuaternions().random(rng, 6)
    k = ArcKernel(variance=1.5, length_scale=0.7)
    np.testing.assert_allclose(k(Q), 1.5 * np.exp(-(arc_distance(Q[:, None], Q[None]) ** 2) / (2 * 0.7**2)), atol=1e-12)
    D = UnitDualQuaternions().random(rng, 6)
    k = MagKernel(variance=0.8, length_scale=1.3)
    np.testing.assert_allclose(k(D), 0.8 * np.exp(-(mag_distance(D[:, None], D[None]) ** 2) / (2 * 1.3**2)), atol=1e-12)


def test_chordal_is_frobenius(rng):
    from mocap_gpdm.geometry import matrix_from_quaternion

    Q = UnitQuaternions().random(rng, 5)
    R = matrix_from_quaternion(Q)
    frob2 = np.sum((R[:, None] - R[None]) ** 2, axis=(-2, -1))
    np.testing.assert_allclose(ChordalKernel(length_scale=0.9)(Q), np.exp(-frob2 / (2 * 0.81)), atol=1e-12)


def test_se3_kernel_factorises(rng):
    D = UnitDualQuaternions().random(rng, 6)
    se3 = SE3Kernel(variance=1.0, rotation_length_scale=0.7, translation_length_scale=2.0)
    from mocap_gpdm.geometry import rotation_translation_from_dual_quaternion

    q, t = rotation_translation_from_dual_quaternion(D)
    rot = ChordalKernel(length_scale=0.7)(q)
    tra = RBF(3, length_scale=2.0)(t)
    np.testing.assert_allclose(se3(D), rot * tra, atol=1e-12)


def test_paper_kernel_is_indefinite_for_spread_rotations(rng):
    """DESIGN.md errata 1: Theorem 3.3 is false."""
    Q = UnitQuaternions().random(rng, 300)
    report = ArcKernel(length_scale=1.0).definiteness(Q)
    assert not report["positive_definite"]
    assert report["min_eig"] < -1e-3
    D = UnitDualQuaternions().random(rng, 300, translation_scale=0.1)
    assert MagKernel(length_scale=1.0).definiteness(D)["min_eig"] < -1e-3


@pytest.mark.parametrize("length_scale", [0.3, 1.0, 3.0, 10.0])
def test_chordal_kernels_are_positive_definite(rng, length_scale):
    Q = UnitQuaternions().random(rng, 300)
    assert ChordalKernel(length_scale=length_scale).definiteness(Q)["min_eig"] > -1e-10
    D = UnitDualQuaternions().random(rng, 300)
    assert SE3Kernel(rotation_length_scale=length_scale).definiteness(D)["min_eig"] > -1e-10


def test_make_kernel_names():
    for name in KERNEL_NAMES:
        k = make_kernel(name, dim=3)
        assert k.n_theta >= 1
    assert make_kernel("se3").positive_definite
    assert not make_kernel("mag").positive_definite
    with pytest.raises(ValueError, match="unknown kernel"):
        make_kernel("nope")
    with pytest.raises(ValueError, match="dimension"):
        make_kernel("rbf")


def test_bad_inputs():
    with pytest.raises(ValueError, match="positive"):
        RBF(2, variance=-1.0)
    with pytest.raises(ValueError, match=r"shape \(n, 8\)"):
        SE3Kernel()(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="finite"):
        RBF(1)(np.array([[np.nan]]))
    with pytest.raises(ValueError, match="different spaces"):
        RBF(3) + SE3Kernel()
    with pytest.raises(ValueError, match="length_scale"):
        RBF(3, length_scale=[1.0, 2.0])


@pytest.mark.parametrize("name", KERNELS)
def test_to_dict_round_trip(name, rng):
    import json

    from mocap_gpdm.model.kernels import kernel_from_dict

    kernel = KERNELS[name]
    clone = kernel_from_dict(json.loads(json.dumps(kernel.to_dict())))
    X = points(kernel, rng)
    np.testing.assert_array_equal(clone(X), kernel(X))
    assert clone.theta_names == kernel.theta_names
    np.testing.assert_array_equal(clone.bounds, kernel.bounds)


def test_kernel_from_dict_rejects_bad_descriptions():
    from mocap_gpdm.model.kernels import kernel_from_dict

    with pytest.raises(ValueError, match="unknown kernel type"):
        kernel_from_dict({"type": "os.system"})
    d = RBF(2).to_dict()
    d["params"]["variance"] = [-1.0]
    with pytest.raises(ValueError, match="positive"):
        kernel_from_dict(d)
    d = RBF(2).to_dict()
    d["params"]["extra"] = [1.0]
    with pytest.raises(ValueError, match="expected hyperparameters"):
        kernel_from_dict(d)


def test_sums_and_products_are_positive_definite_only_if_their_parts_are():
    """A paper kernel inside a sum or product makes it indefinite (training reports its smallest eigenvalue)."""
    from mocap_gpdm.model.kernels import MagKernel, Product, SE3Kernel, Sum

    pd, paper = SE3Kernel(), MagKernel()
    assert pd.positive_definite and not paper.positive_definite
    assert Sum(pd, pd).positive_definite and Product(pd, pd).positive_definite
    assert not Sum(pd, paper).positive_definite and not Product(paper, pd).positive_definite
