"""GP regression: agreement with scikit-learn, LML gradient, multi-output, jitter reporting."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gpdm.model.gp import GaussianProcess
from mocap_gpdm.model.kernels import RBF, ArcKernel, SE3Kernel, make_kernel
from mocap_gpdm.model.spaces import UnitDualQuaternions, UnitQuaternions


@pytest.fixture
def data(rng):
    X = rng.uniform(-3, 3, (120, 2))
    Y = np.stack([np.sin(X[:, 0]) + np.cos(X[:, 1]), X[:, 0] * np.cos(X[:, 1])], axis=1)
    return X, Y + 0.05 * rng.normal(size=Y.shape)


def test_matches_scikit_learn(data):
    import sklearn.gaussian_process as sk
    from sklearn.gaussian_process.kernels import RBF as skRBF
    from sklearn.gaussian_process.kernels import ConstantKernel, WhiteKernel

    X, Y = data
    y = Y[:, 0]
    gp = GaussianProcess(RBF(2, length_scale=[1.0, 1.0]), noise_variance=0.01, normalize_y=False).fit(X, y)
    ref = sk.GaussianProcessRegressor(
        ConstantKernel(1.0) * skRBF([1.0, 1.0]) + WhiteKernel(0.01), normalize_y=False
    ).fit(X, y)
    assert gp.report_.log_marginal_likelihood == pytest.approx(ref.log_marginal_likelihood_value_, abs=1e-5)
    Xs = np.random.default_rng(1).uniform(-3, 3, (40, 2))
    mean, var = gp.predict(Xs, return_var=True)
    mean_ref, std_ref = ref.predict(Xs, return_std=True)
    np.testing.assert_allclose(mean[:, 0], mean_ref, atol=1e-5)
    # sklearn's std includes the white noise of its kernel; ours is the latent f's
    np.testing.assert_allclose(var[:, 0] + gp.noise_variance_, std_ref**2, atol=1e-5)


def test_lml_at_fixed_hyperparameters_matches_scikit_learn(data):
    import sklearn.gaussian_process as sk
    from sklearn.gaussian_process.kernels import RBF as skRBF
    from sklearn.gaussian_process.kernels import ConstantKernel, WhiteKernel

    X, Y = data
    gp = GaussianProcess(RBF(2, variance=1.7, length_scale=[0.9, 1.4]), noise_variance=0.02, normalize_y=False)
    gp.fit(X, Y[:, 0], optimize=False)
    ref = sk.GaussianProcessRegressor(
        ConstantKernel(1.7) * skRBF([0.9, 1.4]) + WhiteKernel(0.02), optimizer=None, alpha=0.0
    ).fit(X, Y[:, 0])
    assert gp.log_marginal_likelihood() == pytest.approx(ref.log_marginal_likelihood_value_, rel=1e-12)


@pytest.mark.parametrize(
    "kernel",
    [RBF(2, variance=1.3, length_scale=[0.7, 1.9]), make_kernel("rbf", 2) * 1.0],
    ids=["ard", "product-with-constant"],
)
def test_lml_gradient(data, kernel):
    X, Y = data
    gp = GaussianProcess(kernel, noise_variance=0.03).fit(X, Y, optimize=False)
    theta = gp.theta + 0.1
    value, grad = gp.log_marginal_likelihood(theta, eval_gradient=True)
    eps = 1e-6
    numeric = [
        (gp.log_marginal_likelihood(theta + eps * e) - gp.log_marginal_likelihood(theta - eps * e)) / (2 * eps)
        for e in np.eye(theta.size)
    ]
    np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-5)
    assert value == pytest.approx(gp.log_marginal_likelihood(theta))


@pytest.mark.parametrize("name", ["arc", "chordal", "mag", "se3", "se3_arc"])
def test_lml_gradient_on_rotations_and_poses(rng, name):
    kernel = make_kernel(name)
    X = kernel.space.random(rng, 60)
    Y = np.stack([X[:, 0] * X[:, 1], X[:, 2] ** 2], axis=1) + 0.05 * rng.normal(size=(60, 2))
    gp = GaussianProcess(kernel, noise_variance=0.1).fit(X, Y, optimize=False)
    theta = gp.theta - 0.2
    _, grad = gp.log_marginal_likelihood(theta, eval_gradient=True)
    eps = 1e-6
    numeric = [
        (gp.log_marginal_likelihood(theta + eps * e) - gp.log_marginal_likelihood(theta - eps * e)) / (2 * eps)
        for e in np.eye(theta.size)
    ]
    np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-5)


def test_converged_to_local_maximum(data):
    X, Y = data
    gp = GaussianProcess(RBF(2, length_scale=[1.0, 1.0]), n_restarts=1).fit(X, Y)
    assert gp.report_.converged
    _, grad = gp.log_marginal_likelihood(eval_gradient=True)
    bounds = gp.bounds
    interior = (gp.theta > bounds[:, 0] + 1e-3) & (gp.theta < bounds[:, 1] - 1e-3)
    assert np.all(np.abs(grad[interior]) < 1e-2)


def test_per_output_hyperparameters(data):
    X, Y = data
    shared = GaussianProcess(RBF(2)).fit(X, Y)
    per = GaussianProcess(RBF(2), per_output=True).fit(X, Y)
    assert len(per.outputs_) == 2
    assert per.report_.log_marginal_likelihood >= shared.report_.log_marginal_likelihood - 1e-6
    assert per.predict(X[:5]).shape == (5, 2)
    mean, var = per.predict(X[:5], return_var=True)
    assert var.shape == (5, 2)


def test_prediction_interpolates_noise_free_data(rng):
    X = rng.uniform(-2, 2, (30, 1))
    y = np.sin(2 * X[:, 0])
    gp = GaussianProcess(RBF(1, length_scale=0.5), noise_variance=1e-8, optimize_noise=False, normalize_y=False).fit(
        X, y
    )
    mean, var = gp.predict(X, return_var=True)
    np.testing.assert_allclose(mean[:, 0], y, atol=1e-4)
    assert np.all(var < 1e-4)


def test_rotation_gp_learns_a_smooth_function(rng):
    Q = UnitQuaternions().random(rng, 200)
    f = lambda q: q[:, 0] ** 2 - q[:, 3] ** 2  # noqa: E731 - sign-invariant
    gp = GaussianProcess(make_kernel("chordal")).fit(Q, f(Q) + 0.01 * rng.normal(size=200))
    Qs = UnitQuaternions().random(rng, 100)
    rmse = np.sqrt(np.mean((gp.predict(Qs)[:, 0] - f(Qs)) ** 2))
    assert rmse < 0.05


def test_pose_gp_on_dual_quaternions(rng):
    D = UnitDualQuaternions().random(rng, 200)
    from mocap_gpdm.geometry import rotation_translation_from_dual_quaternion

    def f(d):
        q, t = rotation_translation_from_dual_quaternion(d)
        return np.sin(t[:, 0]) + q[:, 1] ** 2

    gp = GaussianProcess(SE3Kernel()).fit(D, f(D))
    Ds = UnitDualQuaternions().random(rng, 100)
    assert np.sqrt(np.mean((gp.predict(Ds)[:, 0] - f(Ds)) ** 2)) < 0.2


def test_indefinite_kernel_is_reported(rng):
    """k_arc on spread-out rotations: a little indefiniteness is factorised with a warning
    that names the smallest eigenvalue; a lot is an error with advice, never hidden."""
    Q = UnitQuaternions().random(rng, 200)
    gp = GaussianProcess(
        ArcKernel(length_scale=0.4), noise_variance=1e-8, optimize_noise=False, check_definiteness=True
    )
    with pytest.warns(UserWarning, match="indefinite: smallest eigenvalue"):
        gp.fit(Q, Q[:, 0] ** 2, optimize=False)
    assert gp.report_.min_eig < 0
    assert gp.report_.jitter > 0
    from mocap_gpdm.model.linalg import KernelMatrixError

    gp = GaussianProcess(ArcKernel(length_scale=1.0), noise_variance=1e-8, optimize_noise=False)
    with pytest.raises(KernelMatrixError, match="not positive definite"):
        gp.fit(Q, Q[:, 0] ** 2, optimize=False)


def test_fit_steers_away_from_indefinite_regions(rng):
    Q = UnitQuaternions().random(rng, 150)
    y = Q[:, 0] ** 2 + 0.01 * rng.normal(size=150)
    gp = GaussianProcess(ArcKernel(length_scale=0.3), noise_variance=1e-3, check_definiteness=True).fit(Q, y)
    assert np.isfinite(gp.report_.log_marginal_likelihood)
    assert gp.report_.min_eig is not None
    # from an indefinite start there is nowhere to go: a clear error, not a silent result
    with pytest.raises(np.linalg.LinAlgError, match="initial hyperparameters"):
        GaussianProcess(ArcKernel(length_scale=1.0), noise_variance=1e-6).fit(Q, y)


def test_errors(data):
    X, Y = data
    with pytest.raises(RuntimeError, match="not fitted"):
        GaussianProcess(RBF(2)).predict(X)
    with pytest.raises(ValueError, match="to match X"):
        GaussianProcess(RBF(2)).fit(X, Y[:-1])
    with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
        GaussianProcess(RBF(2)).fit(X[:, :1], Y)
    with pytest.raises(ValueError, match="finite"):
        GaussianProcess(RBF(2)).fit(X, np.full_like(Y, np.nan))
    with pytest.raises(TypeError, match="Kernel"):
        GaussianProcess("rbf")


def test_fit_keeps_the_constructor_arguments(rng):
    """As in scikit-learn: the fitted hyperparameters are kernel_ and noise_variance_."""
    X = rng.uniform(-2, 2, size=(40, 1))
    y = np.sin(2 * X[:, 0]) + 0.05 * rng.standard_normal(40)
    kernel = RBF(1, length_scale=3.0)
    gp = GaussianProcess(kernel, noise_variance=0.5).fit(X, y)
    assert gp.kernel is kernel and gp.kernel.get_params()["length_scale"][0] == 3.0 and gp.noise_variance == 0.5
    assert gp.kernel_.get_params()["length_scale"][0] != 3.0 and gp.noise_variance_ < 0.5
    np.testing.assert_allclose(gp.theta, np.r_[gp.kernel_.theta, np.log(gp.noise_variance_)])
    refit = GaussianProcess(kernel, noise_variance=0.5).fit(X, y)  # the same start, the same optimum
    np.testing.assert_array_equal(refit.theta, gp.theta)
