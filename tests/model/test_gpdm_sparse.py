"""The sparse (inducing-point) GPDM: it fits, predicts, samples, infers and saves like the exact one."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gpdm.model.gpdm import DEFAULT_INDUCING, EXACT_TOL, GPDM, SPARSE_ABOVE, SPARSE_TOL
from mocap_gpdm.model.inducing import InducingGP
from mocap_gpdm.model.persistence import load_gpdm, save_gpdm

from .conftest import NOISE

M = 12


@pytest.fixture(scope="module")
def fits(trajectory):
    """An exact and a sparse second-order se3 fit of the first 80 frames."""
    train = trajectory[:80]
    return {m: GPDM("se3", order=2, inducing=m).fit(train) for m in (0, M)}


def test_solver_is_chosen_by_frames_or_given():
    assert GPDM().inducing_for(SPARSE_ABOVE - 1) == 0
    assert GPDM().inducing_for(SPARSE_ABOVE) == DEFAULT_INDUCING
    assert GPDM(inducing=0).inducing_for(10**5) == 0
    assert GPDM(inducing=30).inducing_for(10) == 30
    for bad in (-1, 2.5, True, "many"):
        with pytest.raises(ValueError, match="inducing"):
            GPDM(inducing=bad)


def test_sparse_fit_reconstructs_and_forecasts_like_the_exact_one(fits, trajectory):
    exact, sparse = fits[0], fits[M]
    assert (exact.solver, sparse.solver) == ("exact", "inducing")
    assert sparse.n_inducing_ == M and isinstance(sparse.observation_gp_, InducingGP)
    assert sparse.observation_support_.shape == (M, 8) and sparse.dynamics_support_.shape == (M, 14)
    assert sparse.report_.converged, sparse.report_.message
    train, future = trajectory[:80], trajectory[80:95]
    rmse = {m: np.sqrt(np.mean((f.reconstruct() - train) ** 2)) for m, f in fits.items()}
    assert rmse[M] < 2 * NOISE and rmse[M] < 1.5 * rmse[0]
    forecast = sparse.reconstruct(sparse.simulate(n_steps=len(future))[1:])
    frozen = np.sqrt(np.mean((train[-1] - future) ** 2))
    assert np.sqrt(np.mean((forecast - future) ** 2)) < 0.1 * frozen


def test_sparse_model_samples_and_infers(fits, trajectory, rng):
    sparse = fits[M]
    drawn = sparse.sample_trajectories(sparse.latent_points[-1], 5, 4, rng, previous=sparse.latent_points[-2])
    assert drawn.observations.shape == (4, 6, trajectory.shape[1]) and np.all(np.isfinite(drawn.observations))
    result = sparse.infer(trajectory[80:86], n_future=3)
    assert result.points.shape == (9, 8) and np.all(np.isfinite(result.points))
    assert sparse.observation_misfit(trajectory[80:86], result.points[:6]) < 10


def test_sparse_model_file_round_trip(fits, tmp_path, trajectory):
    sparse = fits[M]
    loaded, _, _ = load_gpdm(save_gpdm(sparse, tmp_path / "sparse.npz"))
    assert loaded.solver == "inducing" and loaded.n_inducing_ == M and loaded.inducing == M
    np.testing.assert_allclose(loaded.reconstruct(), sparse.reconstruct(), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(loaded.simulate(n_steps=10), sparse.simulate(n_steps=10), rtol=1e-10, atol=1e-12)
    for a, b in zip(loaded.inducing_params_, sparse.inducing_params_, strict=True):
        np.testing.assert_array_equal(a, b)


def test_resume_continues_a_sparse_fit(fits, trajectory):
    sparse = fits[M]
    again = GPDM("se3", order=2, inducing=M).fit(trajectory[:80], resume=sparse, max_iter=5)
    assert again.report_.objective <= sparse.report_.objective + 1e-6 * abs(sparse.report_.objective)
    assert again.report_.iterations >= sparse.report_.iterations


@pytest.mark.parametrize(("inducing", "tol"), [(0, EXACT_TOL), (M, SPARSE_TOL)])
def test_default_tolerance_follows_the_solver(inducing, tol, trajectory, monkeypatch):
    import mocap_gpdm.model.gpdm as gpdm_module

    seen = {}
    real = gpdm_module.minimize

    def spy(*args, **kwargs):
        seen.update(kwargs["options"])
        return real(*args, **kwargs)

    monkeypatch.setattr(gpdm_module, "minimize", spy)
    GPDM("se3", inducing=inducing).fit(trajectory[:40], max_iter=3)
    assert seen["ftol"] == tol
    GPDM("se3", inducing=inducing).fit(trajectory[:40], max_iter=3, tol=1e-3)
    assert seen["ftol"] == 1e-3
