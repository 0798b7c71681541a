"""Latent spaces: kernel inputs, dynamics targets and their vector-Jacobian products."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gpdm.geometry import central_projection, velocity_from_dual_quaternions
from mocap_gpdm.geometry.testing import assert_dual_quaternion_equal, assert_quaternion_equal
from mocap_gpdm.model.latent import (
    LATENT_NAMES,
    EuclideanLatent,
    latent_from_dict,
    latent_names,
    make_latent,
    register_latent,
)

EPS = 1e-6


def params(latent, rng, n=6):
    P = 0.4 * rng.normal(size=(n, latent.param_dim))
    if latent.name != "euclidean":
        P[:, 0] += 1.5 * rng.uniform(0.5, 2.0, n)  # unnormalised 4-vectors, steps inside the chart
    return P


def numeric_gradient(f, P):
    g = np.zeros_like(P)
    for idx in np.ndindex(P.shape):
        Pp, Pm = P.copy(), P.copy()
        Pp[idx] += EPS
        Pm[idx] -= EPS
        g[idx] = (f(Pp) - f(Pm)) / (2 * EPS)
    return g


@pytest.mark.parametrize("name", LATENT_NAMES)
def test_points_vjp(name, rng):
    L = make_latent(name)
    P = params(L, rng)
    G = rng.normal(size=L.points(P).shape)
    np.testing.assert_allclose(L.points_vjp(P, G), numeric_gradient(lambda P: np.sum(G * L.points(P)), P), atol=1e-7)


@pytest.mark.parametrize("name", LATENT_NAMES)
def test_targets_vjp(name, rng):
    L = make_latent(name)
    P = params(L, rng)
    G = rng.normal(size=L.targets(P[:-1], P[1:]).shape)
    a, b = L.targets_vjp(P[:-1], P[1:], G)
    analytic = np.zeros_like(P)
    analytic[:-1] += a
    analytic[1:] += b
    numeric = numeric_gradient(lambda P: np.sum(G * L.targets(P[:-1], P[1:])), P)
    np.testing.assert_allclose(analytic, numeric, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("name", LATENT_NAMES)
def test_first_state_penalty_gradient(name, rng):
    L = make_latent(name)
    p = params(L, rng, 1)[0]
    _, g = L.first_state_penalty(p)
    numeric = numeric_gradient(lambda q: L.first_state_penalty(q)[0], p)
    np.testing.assert_allclose(g, numeric, atol=1e-7)


@pytest.mark.parametrize("name", LATENT_NAMES)
def test_step_inverts_targets(name, rng):
    L = make_latent(name)
    P = params(L, rng)
    X = L.points(P)
    X_next = L.step(X[:-1], L.targets(P[:-1], P[1:]))
    if name == "euclidean":
        np.testing.assert_allclose(X_next, X[1:], atol=1e-12)
    elif name == "so3":
        assert_quaternion_equal(X_next, X[1:], atol=1e-12)
    else:
        assert_dual_quaternion_equal(X_next, X[1:], atol=1e-12)
    np.testing.assert_allclose(L.points(L.params_from_points(X)), X, atol=1e-12)


def test_targets_agree_with_the_geometry(rng):
    se3, so3 = make_latent("se3"), make_latent("so3")
    P = params(se3, rng)
    X = se3.points(P)
    np.testing.assert_allclose(se3.targets(P[:-1], P[1:]), velocity_from_dual_quaternions(X[:-1], X[1:]), atol=1e-12)
    Q = so3.points(P[:, :4])
    V = so3.targets(P[:-1, :4], P[1:, :4])
    assert_quaternion_equal(central_projection(Q[:-1], V), Q[1:], atol=1e-12)


def test_targets_ignore_the_sign_of_q(rng):
    L = make_latent("se3")
    P = params(L, rng)
    flipped = P.copy()
    flipped[::2, :4] *= -1.0
    np.testing.assert_allclose(L.targets(flipped[:-1], flipped[1:]), L.targets(P[:-1], P[1:]), atol=1e-12)
    assert L.first_state_penalty(flipped[0])[0] == pytest.approx(L.first_state_penalty(P[0])[0])


def test_unknown_latent():
    with pytest.raises(ValueError, match="latent"):
        make_latent("sphere")


# ------------------------------------------------------------------ a user's own latent space
@register_latent
class ReversedPCALatent(EuclideanLatent):
    """R^d whose initialisation takes the principal components in reverse order: a user's space."""

    def __init__(self, dim: int = 3) -> None:
        super().__init__(dim)
        object.__setattr__(self, "name", "reversed_pca")

    def initial_params(self, Y):
        return super().initial_params(Y)[:, ::-1].copy()


def test_every_latent_space_describes_itself():
    for name in LATENT_NAMES:
        latent = make_latent(name)
        assert latent_from_dict(latent.to_dict()) == latent
        k_Y, k_X = latent.default_kernels()
        assert k_Y.space == latent.kernel_space and k_X.space == latent.kernel_space
        assert latent.dynamics_target in ("next state", "velocity") and latent.view_name
        X = latent.points(latent.initial_params(np.random.default_rng(0).normal(size=(20, 8))))
        shown = latent.display(X)
        assert shown.positions.shape == (20, 3)
        assert (shown.rotations is None) == (not latent.projected)
    assert make_latent("euclidean", 5).to_dict() == {"name": "euclidean", "dim": 5}
    with pytest.raises(ValueError, match="no latent space named 'nope' is registered"):
        latent_from_dict({"name": "nope"})
    with pytest.raises(ValueError, match="LatentSpace subclass"):
        register_latent(dict)


def test_a_users_latent_space_trains_saves_loads_predicts_and_records(tmp_path):
    """Defined and registered in this file only: nothing else in the package names it."""
    from mocap_gpdm.io import load_clip, sample_clip_path
    from mocap_gpdm.training import load_trained, predict_clip, result_from_model_file, save_training, train_on_clips
    from mocap_gpdm.viz import write_recording

    assert "reversed_pca" in latent_names()
    clip = load_clip(sample_clip_path()).subsample(1, 0, 160)
    result = train_on_clips([clip], latent="reversed_pca", every=4, holdout=0.2, iters=30)
    assert isinstance(result.model.latent, ReversedPCALatent) and result.report["latent"] == "reversed_pca"
    paths = save_training(result, tmp_path)
    model, spec, extra = load_trained(paths["model"])
    assert isinstance(model.latent, ReversedPCALatent)
    np.testing.assert_array_equal(model.reconstruct(), result.model.reconstruct())
    forecast = predict_clip(model, spec, extra, 5)
    assert forecast.n_frames == 5 and np.all(np.isfinite(forecast.values))
    assert write_recording(tmp_path / "again.rrd", result_from_model_file(paths["model"]).scene()).stat().st_size > 0
