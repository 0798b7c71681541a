"""The GPDM objective: its analytic gradient against finite differences for every latent
space and kernel, on latents and hyperparameters, and its terms against direct formulas."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gpdm.model.gpdm_objective import GPDMObjective
from mocap_gpdm.model.kernels import RBF, Linear, StateHistoryKernel, make_kernel
from mocap_gpdm.model.latent import make_latent

CASES = {
    "euclidean-rbf+linear": ("euclidean", lambda: RBF(3), lambda: RBF(3, length_scale=1.5) + Linear(3)),
    "so3-chordal": ("so3", lambda: make_kernel("chordal"), lambda: make_kernel("chordal", length_scale=2.0)),
    "so3-arc": ("so3", lambda: make_kernel("arc", length_scale=0.3), lambda: make_kernel("chordal")),
    "se3-se3": ("se3", lambda: make_kernel("se3"), lambda: make_kernel("se3")),
    "se3-mag": ("se3", lambda: make_kernel("mag", length_scale=0.4), lambda: make_kernel("se3_arc")),
}


def problem(case, rng, balanced=True, learn_dynamics_noise=True, order=1, mean=False, inducing=0, perturb=True):
    name, ky, kx = CASES[case]
    latent = make_latent(name)
    if order == 2:  # the state kernel times an RBF on the last step, with free hyperparameters
        kx_state = kx
        kx = lambda: StateHistoryKernel(kx_state(), RBF(latent.dof, length_scale=0.7))  # noqa: E731
    P = 0.3 * rng.normal(size=(12, latent.param_dim))
    if name != "euclidean":
        P[:, 0] += 1.0
    Y = rng.normal(size=(12, 5))
    Y -= Y.mean(axis=0)
    obj = GPDMObjective(latent, Y, [0, 7], ky(), kx(), learn_dynamics_noise=learn_dynamics_noise, balanced=balanced,
                        order=order, mean_last_step=mean, inducing=inducing)  # fmt: skip
    x = obj.pack(P)
    if perturb:  # inducing parameters off the latents, hyperparameters off their start
        x[obj.n_latent :] += 0.1 * rng.normal(size=x.size - obj.n_latent)
    return obj, x


SECOND_ORDER = ["euclidean-rbf+linear", "so3-chordal", "se3-se3"]  # one per latent space


@pytest.mark.parametrize(
    ("case", "order", "mean"),
    [(case, 1, False) for case in CASES]
    + [(case, 2, False) for case in SECOND_ORDER]
    + [("euclidean-rbf+linear", 1, True), ("se3-se3", 2, True)],
)
def test_gradient_matches_finite_differences(case, order, mean, rng):
    obj, x = problem(case, rng, order=order, mean=mean)
    _, grad = obj(x)
    eps = 1e-6
    numeric = np.array([(obj(x + eps * e)[0] - obj(x - eps * e)[0]) / (2 * eps) for e in np.eye(x.size)])
    np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-5 * np.abs(numeric).max())


@pytest.mark.parametrize(
    ("case", "order", "mean"),
    [(case, 1, False) for case in CASES] + [(case, 2, False) for case in SECOND_ORDER] + [("se3-se3", 2, True)],
)
def test_inducing_gradient_matches_finite_differences(case, order, mean, rng):
    """Latents, inducing inputs (in the latents' parametrisation) and hyperparameters of the sparse objective."""
    obj, x = problem(case, rng, order=order, mean=mean, inducing=4)
    assert obj.sparse and obj.n_inducing_Y == 4
    _, grad = obj(x)
    eps = 1e-6
    numeric = np.array([(obj(x + eps * e)[0] - obj(x - eps * e)[0]) / (2 * eps) for e in np.eye(x.size)])
    np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-5 * np.abs(numeric).max())


@pytest.mark.parametrize(("case", "order"), [(case, 1) for case in CASES] + [(case, 2) for case in SECOND_ORDER])
def test_inducing_bound_is_exact_at_the_training_inputs_and_above_otherwise(case, order, rng):
    """With every training input as an inducing input the bound is the likelihood; fewer give a larger objective."""
    exact, x = problem(case, rng, order=order, perturb=False)
    P = exact.unpack(x)["latent"]

    def sparse(m):
        obj = GPDMObjective(exact.latent, exact.Y, exact.starts, exact.k_Y, exact.k_X, order=order, inducing=m,
                            learn_dynamics_noise=True, balanced=True)  # fmt: skip
        return obj, obj.pack(P)  # inducing inputs at evenly spaced latents: all of them when m ≥ N

    full, x_full = sparse(100)
    assert (full.n_inducing_Y, full.n_inducing_X) == (exact.N, exact.transitions.this.size)
    parts, parts_full = exact.evaluate(x)[2], full.evaluate(x_full)[2]
    assert parts_full.observation == pytest.approx(parts.observation, rel=1e-8, abs=1e-8)
    assert parts_full.dynamics == pytest.approx(parts.dynamics, rel=1e-8, abs=1e-8)
    few, x_few = sparse(5)
    parts_few = few.evaluate(x_few)[2]
    assert parts_few.observation > parts.observation
    assert parts_few.dynamics > parts.dynamics


def test_terms_against_direct_formulas(rng):
    obj, x = problem("se3-se3", rng, balanced=False, learn_dynamics_noise=False)
    value, _, parts = obj.evaluate(x)
    u = obj.unpack(x)
    latent, P = obj.latent, u["latent"]
    X = latent.points(P)
    k_Y = obj.k_Y.clone_with_theta(u["theta_Y"])
    w = np.exp(u["log_scales"])
    K = k_Y(X) + np.exp(u["log_noise_Y"][0]) * np.eye(obj.N)
    Yw = obj.Y * w
    expected_obs = (
        0.5 * obj.D * np.linalg.slogdet(K)[1] + 0.5 * np.trace(np.linalg.solve(K, Yw @ Yw.T)) - obj.N * np.log(w).sum()
    )
    assert parts.observation == pytest.approx(expected_obs, rel=1e-10)
    this, nxt = obj.transitions.this, obj.transitions.next
    V = latent.targets(P[this], P[nxt])
    Kx = obj.k_X.clone_with_theta(u["theta_X"])(X[this]) + obj.noise_X * np.eye(len(this))
    expected_dyn = 0.5 * 6 * np.linalg.slogdet(Kx)[1] + 0.5 * np.trace(np.linalg.solve(Kx, V @ V.T))
    assert parts.dynamics == pytest.approx(expected_dyn, rel=1e-10)
    assert value == pytest.approx(parts.total)
    # dynamics pairs never cross the sequence boundary at row 7
    assert 6 not in this and 7 not in nxt and 6 in nxt and 7 in this


def test_balanced_weight(rng):
    obj, x = problem("se3-se3", rng, balanced=True)
    assert obj.weight == pytest.approx(5 / 6)


def test_apply_stores_hyperparameters(rng):
    obj, x = problem("euclidean-rbf+linear", rng)
    obj.apply(x)
    np.testing.assert_allclose(obj.pack(obj.unpack(x)["latent"]), x)


def test_rejects_bad_setups(rng):
    latent = make_latent("se3")
    Y = rng.normal(size=(10, 3))
    with pytest.raises(ValueError, match="works on"):
        GPDMObjective(latent, Y, [0], RBF(3), make_kernel("se3"))
    with pytest.raises(ValueError, match="at least 2 frames"):
        GPDMObjective(latent, Y, [0, 9], make_kernel("se3"), make_kernel("se3"))
    with pytest.raises(ValueError, match="sequence_starts"):
        GPDMObjective(latent, Y, [3], make_kernel("se3"), make_kernel("se3"))
    with pytest.raises(ValueError, match="inducing"):
        GPDMObjective(latent, Y, [0], make_kernel("se3"), make_kernel("se3"), inducing=-1)
    obj = GPDMObjective(latent, Y, [0], make_kernel("se3"), make_kernel("se3"), inducing=3)
    with pytest.raises(ValueError, match="inducing: expected parameters of shapes"):
        obj.pack(np.ones((10, 7)), (np.ones((2, 7)), np.ones((3, 7))))


def test_second_order_dynamics_term_against_direct_formula(rng):
    obj, x = problem("se3-se3", rng, balanced=False, learn_dynamics_noise=False, order=2)
    _, _, parts = obj.evaluate(x)
    u = obj.unpack(x)
    latent, P = obj.latent, u["latent"]
    X = latent.points(P)
    tr = obj.transitions
    Z = np.concatenate([X[tr.this], latent.targets(P[tr.before], P[tr.this])], axis=1)
    V = latent.targets(P[tr.this], P[tr.next])
    Kx = obj.k_X.clone_with_theta(u["theta_X"])(Z) + obj.noise_X * np.eye(len(tr.this))
    expected = 0.5 * 6 * np.linalg.slogdet(Kx)[1] + 0.5 * np.trace(np.linalg.solve(Kx, V @ V.T))
    assert parts.dynamics == pytest.approx(expected, rel=1e-10)


def test_second_order_needs_its_kernel_and_three_frames(rng):
    latent = make_latent("so3")
    Y = rng.normal(size=(10, 3))
    with pytest.raises(ValueError, match="works on"):
        GPDMObjective(latent, Y, [0], make_kernel("chordal"), make_kernel("chordal"), order=2)
    history = StateHistoryKernel(make_kernel("chordal"), RBF(3))
    with pytest.raises(ValueError, match="at least 3 frames"):
        GPDMObjective(latent, Y, [0, 8], make_kernel("chordal"), history, order=2)
    with pytest.raises(ValueError, match="order"):
        GPDMObjective(latent, Y, [0], make_kernel("chordal"), history, order=3)


def test_the_last_step_mean_is_taken_off_the_targets(rng):
    obj, x = problem("se3-se3", rng, balanced=False, learn_dynamics_noise=False, mean=True)
    _, _, parts = obj.evaluate(x)
    u = obj.unpack(x)
    latent, P = obj.latent, u["latent"]
    tr = obj.transitions
    V = latent.targets(P[tr.this], P[tr.next]) - latent.targets(P[tr.before], P[tr.this])
    Kx = obj.k_X.clone_with_theta(u["theta_X"])(latent.points(P)[tr.this]) + obj.noise_X * np.eye(len(tr.this))
    expected = 0.5 * 6 * np.linalg.slogdet(Kx)[1] + 0.5 * np.trace(np.linalg.solve(Kx, V @ V.T))
    assert parts.dynamics == pytest.approx(expected, rel=1e-10)
    assert tr.order == 1 and tr.mean and 0 not in tr.this and 7 not in tr.this


def test_spread_rows_covers_the_points_without_repeats(rng):
    from mocap_gpdm.model.gpdm_objective import spread_rows

    take = rng.normal(size=(50, 3))
    points = np.concatenate([take, take + 1e-9])  # the same motion twice
    rows = spread_rows(points, 20)
    assert rows.size == 20 and np.all(np.diff(rows) > 0)
    chosen = points[rows]
    assert np.min(np.sum((chosen[:, None] - chosen[None]) ** 2, axis=2)[np.triu_indices(20, 1)]) > 1e-6
    # every point lies closer to the chosen set than the chosen points lie to each other (a covering)
    gaps = np.min(np.sum((points[:, None] - chosen[None]) ** 2, axis=2), axis=1)
    assert gaps.max() <= np.sort(np.sum((chosen[:, None] - chosen[None]) ** 2, axis=2), axis=1)[:, 1].max()
    np.testing.assert_array_equal(spread_rows(points, 500), np.arange(100))


@pytest.mark.parametrize("inducing", [0, 4])
def test_terms_on_two_threads_give_the_same_numbers(inducing, rng):
    obj, x = problem("se3-se3", rng, order=2, inducing=inducing)
    obj.parallel = False
    value, grad = obj(x)
    obj.parallel = True
    value_2, grad_2 = obj(x)
    assert value_2 == value
    np.testing.assert_array_equal(grad_2, grad)
