"""The dynamics GP's training pairs: their rows, and their inputs' gradient against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gpdm.model.latent import make_latent
from mocap_gpdm.model.spaces import StateHistory
from mocap_gpdm.model.transitions import Transitions, dynamics_space, transition_indices


def test_transitions_stay_inside_their_sequences():
    this, nxt = transition_indices([0, 3], 6)
    np.testing.assert_array_equal(this, [0, 1, 3, 4])
    np.testing.assert_array_equal(nxt, [1, 2, 4, 5])


def test_second_order_transitions_need_a_predecessor():
    tr = Transitions.of([0, 4], 9, order=2)
    np.testing.assert_array_equal(tr.before, [0, 1, 4, 5, 6])
    np.testing.assert_array_equal(tr.this, [1, 2, 5, 6, 7])
    np.testing.assert_array_equal(tr.next, [2, 3, 6, 7, 8])
    assert tr.order == 2 and Transitions.of([0, 4], 9).order == 1


def test_the_dynamics_kernel_of_second_order_lives_on_states_with_their_history():
    latent = make_latent("se3")
    assert dynamics_space(latent, 1) == latent.kernel_space
    assert dynamics_space(latent, 2) == StateHistory(latent.kernel_space, latent.dof)


@pytest.mark.parametrize("name", ["euclidean", "so3", "se3"])
@pytest.mark.parametrize(("order", "mean"), [(1, False), (1, True), (2, False), (2, True)])
def test_inputs_vjp_matches_finite_differences(name, order, mean, rng):
    """``inputs_vjp`` is the gradient of ``<gX, X> + <g_in, inputs> + <g_t, targets>`` with respect to P."""
    latent = make_latent(name)
    P = 0.3 * rng.normal(size=(9, latent.param_dim))
    if name != "euclidean":
        P[:, 0] += 1.0
    tr = Transitions.of([0, 5], 9, order, mean)
    X = latent.points(P)
    X_in, V = tr.inputs(latent, P, X)
    gX, g_in, g_t = rng.normal(size=X.shape), rng.normal(size=X_in.shape), rng.normal(size=V.shape)

    def f(P):
        X = latent.points(P)
        X_in, V = tr.inputs(latent, P, X)
        return float(np.sum(gX * X) + np.sum(g_in * X_in) + np.sum(g_t * V))

    grad = tr.inputs_vjp(latent, P, gX.copy(), g_in, g_t)
    step, numeric = 1e-6, np.zeros_like(P)
    for idx in np.ndindex(P.shape):
        e = np.zeros_like(P)
        e[idx] = step
        numeric[idx] = (f(P + e) - f(P - e)) / (2 * step)
    np.testing.assert_allclose(grad, numeric, rtol=1e-6, atol=1e-7)
