"""Cross-covariance and diagonal grams (the inducing-point solver's kernel contract):
values against ``kernel(X, Z)`` / ``diag``, contracted gradients against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gpdm.model.kernels import (
    KERNEL_NAMES,
    RBF,
    ChordalKernel,
    Constant,
    Kernel,
    Linear,
    Product,
    SE3Kernel,
    StateHistoryKernel,
    White,
    make_kernel,
)
from mocap_gpdm.model.kernels._sqdist import (
    sq_dist,
    sq_dist_cross_contraction,
    sq_dist_cross_contraction_per_dim,
    sq_dist_cross_input_gradients,
)
from mocap_gpdm.model.spaces import Euclidean, UnitQuaternions
from tests.model.test_kernels import points
from tests.model.test_latent import numeric_gradient

N, M = 7, 4
E3 = Euclidean(3)

#: Non-default hyperparameters for the kernels made by name (so no value is trivially 1).
NONDEFAULT = {
    "rbf": {"variance": 1.3, "length_scale": 0.8},
    "rbf_ard": {"variance": 0.7, "length_scale": [0.5, 1.0, 2.0]},
    "linear": {"variance": 0.5},
    "arc": {"variance": 1.2, "length_scale": 0.4},
    "chordal": {"variance": 0.9, "length_scale": 1.1},
    "mag": {"variance": 1.1, "length_scale": 0.9},
    "se3": {"variance": 1.3, "rotation_length_scale": 0.8, "translation_length_scale": 1.7},
    "se3_arc": {"variance": 0.8, "rotation_length_scale": 0.6, "translation_length_scale": 1.2},
}


def cases() -> dict[str, Kernel]:
    out = {name: make_kernel(name, dim=3, **NONDEFAULT.get(name, {})) for name in KERNEL_NAMES}
    out.update(
        {
            "rbf_ard_all_fixed": RBF(3, 2.0, [0.6, 1.4, 0.9], fixed=("variance", "length_scale")),
            "se3_rotation_fixed": SE3Kernel(1.4, 0.7, 1.3, fixed=("rotation_length_scale",)),
            "sum": RBF(3, variance=1.2, length_scale=1.5) * Linear(3, variance=0.6) + White(0.05, space=E3),
            "product": Product(Constant(2.0, space=E3) + White(0.1, space=E3), Linear(3, variance=0.5)),
            "chordal_plus_constant": ChordalKernel(0.9, 0.8) + Constant(0.3, space=UnitQuaternions()),
            "se3_times_constant": SE3Kernel(variance=1.2) * 2.0,
            "history_se3": StateHistoryKernel(SE3Kernel(1.1, 0.9, 1.6), RBF(6, variance=0.8, length_scale=1.3)),
            "history_rbf": StateHistoryKernel(RBF(3, 1.1, [0.7, 1.2, 1.9]), RBF(3, length_scale=0.9)),
        }
    )
    return out


CASES = cases()
#: White noise is zero across two point sets, so these cross grams differ from the Gram at X = Z.
WITH_WHITE = {"sum", "product"}
WITHOUT_WHITE = [name for name in CASES if name not in WITH_WHITE]


def data(kernel, rng, ambient=False):
    X, Z = points(kernel, rng, N, ambient), points(kernel, rng, M, ambient)
    return X, Z, rng.normal(size=(N, M))


def test_every_named_kernel_is_covered():
    assert set(KERNEL_NAMES) <= set(CASES) and set(NONDEFAULT) == set(KERNEL_NAMES)


@pytest.mark.parametrize("name", CASES)
def test_cross_gram_values(name, rng):
    kernel = CASES[name]
    X, Z, _ = data(kernel, rng)
    K = kernel.cross_gram(X, Z).K
    assert K.shape == (N, M)
    np.testing.assert_allclose(K, kernel(X, Z), rtol=0, atol=1e-12)
    expected = kernel(X, X) if name in WITH_WHITE else kernel.gram(X).K
    np.testing.assert_allclose(kernel.cross_gram(X, X).K, expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", CASES)
def test_cross_theta_gradient(name, rng):
    kernel = CASES[name]
    X, Z, W = data(kernel, rng)
    analytic = kernel.cross_gram(X, Z).theta_gradient(W)
    assert analytic.shape == (kernel.n_theta,)
    numeric = numeric_gradient(lambda th: np.sum(W * kernel.clone_with_theta(th)(X, Z)), kernel.theta)
    np.testing.assert_allclose(analytic, numeric, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("ambient", [False, True], ids=["unit", "ambient"])
@pytest.mark.parametrize("name", CASES)
def test_cross_input_gradients(name, ambient, rng):
    kernel = CASES[name]
    X, Z, W = data(kernel, rng, ambient)
    gX, gZ = kernel.cross_gram(X, Z).input_gradients(W)
    assert gX.shape == X.shape and gZ.shape == Z.shape
    np.testing.assert_allclose(gX, numeric_gradient(lambda X_: np.sum(W * kernel(X_, Z)), X), atol=1e-6)
    np.testing.assert_allclose(gZ, numeric_gradient(lambda Z_: np.sum(W * kernel(X, Z_)), Z), atol=1e-6)


@pytest.mark.parametrize("name", WITHOUT_WHITE)
def test_cross_gram_at_x_is_the_gram(name, rng):
    """For symmetric W, the Gram's contractions are the cross gram's at Z = X (both sides summed)."""
    kernel = CASES[name]
    X = points(kernel, rng, N, ambient=True)
    W = rng.normal(size=(N, N))
    W = W + W.T
    gram, cross = kernel.gram(X), kernel.cross_gram(X, X)
    gX, gZ = cross.input_gradients(W)
    np.testing.assert_allclose(gX + gZ, gram.input_gradient(W), rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(cross.theta_gradient(W), gram.theta_gradient(W), rtol=1e-9, atol=1e-10)


@pytest.mark.parametrize("ambient", [False, True], ids=["unit", "ambient"])
@pytest.mark.parametrize("name", CASES)
def test_diag_gram(name, ambient, rng):
    kernel = CASES[name]
    X = points(kernel, rng, N, ambient)
    w = rng.normal(size=N)
    dg = kernel.diag_gram(X)
    assert dg.k.shape == (N,)
    np.testing.assert_allclose(dg.k, kernel.diag(X), rtol=0, atol=1e-12)
    np.testing.assert_allclose(dg.k, np.diag(kernel.gram(X).K), rtol=0, atol=1e-12)
    theta = numeric_gradient(lambda th: w @ kernel.clone_with_theta(th).diag(X), kernel.theta)
    np.testing.assert_allclose(dg.theta_gradient(w), theta, rtol=1e-6, atol=1e-8)
    g = dg.input_gradient(w)
    assert g.shape == X.shape
    np.testing.assert_allclose(g, numeric_gradient(lambda X_: w @ kernel.diag(X_), X), atol=1e-6)


def test_white_cross_is_zero_with_zero_gradients(rng):
    kernel = White(0.3, space=E3)
    X, Z, W = data(kernel, rng)
    cross = kernel.cross_gram(X, Z)
    assert not cross.K.any() and not cross.theta_gradient(W).any()
    assert not any(g.any() for g in cross.input_gradients(W))
    np.testing.assert_allclose(kernel.diag_gram(X).k, 0.3)


def test_sq_dist_cross_helpers(rng):
    X, Z, C = rng.normal(size=(N, 3)), rng.normal(size=(M, 3)), rng.normal(size=(N, M))
    diff = X[:, None, :] - Z[None, :, :]  # brute force, small sizes only
    np.testing.assert_allclose(sq_dist(X, Z), np.sum(diff**2, axis=-1), atol=1e-12)
    np.testing.assert_allclose(sq_dist_cross_contraction(C, X, Z), np.sum(C[..., None] * diff**2), atol=1e-12)
    np.testing.assert_allclose(
        sq_dist_cross_contraction_per_dim(C, X, Z), np.sum(C[..., None] * diff**2, axis=(0, 1)), atol=1e-12
    )
    gX, gZ = sq_dist_cross_input_gradients(C, X, Z)
    np.testing.assert_allclose(gX, 2.0 * np.sum(C[..., None] * diff, axis=1), atol=1e-12)
    np.testing.assert_allclose(gZ, -2.0 * np.sum(C[..., None] * diff, axis=0), atol=1e-12)


def test_inputs_are_validated():
    with pytest.raises(ValueError, match=r"Z: .*shape \(n, 3\)"):
        RBF(3).cross_gram(np.zeros((2, 3)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"X: .*shape \(n, 8\)"):
        SE3Kernel().cross_gram(np.zeros((3, 4)), np.zeros((3, 8)))
    with pytest.raises(ValueError, match="finite"):
        RBF(1).diag_gram(np.array([[np.nan]]))


def test_kernels_without_cross_gradients_say_so():
    class Bare(Kernel):
        def _cross(self, X, Y):
            return np.zeros((X.shape[0], Y.shape[0]))

    X = np.zeros((2, 1))
    for kernel in (Bare(), Bare() + Constant()):
        with pytest.raises(NotImplementedError, match="Bare.*inducing-point solver needs its cross-covariance"):
            kernel.cross_gram(X, X)
        with pytest.raises(NotImplementedError, match="Bare.*inducing-point solver"):
            kernel.diag_gram(X)
