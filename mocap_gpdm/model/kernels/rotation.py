"""Kernels on rotations (unit quaternions) and rigid transforms (unit dual quaternions).

All are ``σ² exp(-½ (D_rot / ℓ_r² + |t - t'|² / ℓ_t²))`` with a rotation term from the
Gram matrix of quaternions ``G = <q, q'>``:

* ``"arc"`` — the paper's ``D_rot = d_arc² = arccos(min(1, |G|))²`` (seed eqs. 9, 10, 22).
  **Not positive definite** (DESIGN.md errata 1: Theorem 3.3 is false; the Gaussian of
  a geodesic distance on a sphere is not positive definite for any length scale).
* ``"chordal"`` — ``D_rot = ||R - R'||²_F = 8 (1 - G²)``, the squared Frobenius distance
  of the rotation matrices. Its Gaussian is positive definite for every length scale
  (the chordal embedding SO(3) → R⁹ is an isometry into a Euclidean space, where the
  Gaussian is positive definite), and products with a translation RBF stay so.

The ``|G|`` and ``G²`` make every kernel blind to the sign of q.

Inputs are ambient: quaternions (n, 4) or dual quaternions (n, 8) (real wxyz, dual
wxyz). The kernels normalise the rotation part, ``q̂ = q_r / |q_r|``, and read the
translation as ``t = 2 vec(q_d q_r*) / |q_r|²``, so they are smooth functions on
R⁴∖{0} (× R⁴) that agree with the formulas on unit (dual) quaternions. Input
gradients are with respect to the ambient coordinates; for the rotation part they
are tangent to the sphere, which lets the GPDM optimise unconstrained 4-vectors.
"""

from __future__ import annotations

import numpy as np

from ...errors import InputError
from ...geometry.quaternion import _qconj, _qmul
from ..spaces import UnitDualQuaternions, UnitQuaternions
from ._sqdist import (
    bilinear_cross,
    bilinear_cross_vjp,
    bilinear_sym,
    bilinear_sym_vjp,
    sq_dist,
    sq_dist_contraction,
    sq_dist_cross_contraction,
)
from .base import Kernel, _ScaledDiagGram
from .grams import CrossGram, DiagGram, ExpTerm, ExpTerms, Gram, _ExpCrossGram, _ExpGram

__all__ = ["ArcKernel", "ChordalKernel", "MagKernel", "SE3Kernel", "ROTATION_DISTANCES"]

ROTATION_DISTANCES = ("arc", "chordal")
_SMALL = 1e-4


def _rotation_term(G: np.ndarray, distance: str) -> np.ndarray:
    if distance == "chordal":
        return 8.0 * (1.0 - G * G)
    return np.arccos(np.minimum(np.abs(G), 1.0)) ** 2


def _arc_ratio(d: np.ndarray) -> np.ndarray:
    """``d / sin d`` for arc distances ``d`` in [0, π/2], ``1 + d²/6`` below ``_SMALL``."""
    ratio = np.sin(d)
    with np.errstate(divide="ignore", invalid="ignore"):
        np.divide(d, ratio, out=ratio)
    small = d < _SMALL
    ds = d[small]
    ratio[small] = 1.0 + ds * ds / 6.0
    return ratio


def _rotations(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit rotation parts ``q̂`` (n, 4) and the norms ``|q_r|`` (n,)."""
    norm = np.sqrt(np.einsum("ij,ij->i", X[:, :4], X[:, :4]))
    return X[:, :4] / norm[:, None], norm


def _translations(dq: np.ndarray, norm: np.ndarray) -> np.ndarray:
    """``t = 2 vec(q_d q_r*) / |q_r|²`` (n, 3)."""
    return 2.0 * _qmul(dq[:, 4:], _qconj(dq[:, :4]))[:, 1:] / (norm**2)[:, None]


def _unit_gram(Q: np.ndarray, Q2: np.ndarray | None = None) -> np.ndarray:
    G = Q @ (Q if Q2 is None else Q2).T
    if Q2 is None:
        G[np.diag_indices_from(G)] = 1.0
    return G


# quaternion products q_a q_b, a ≤ b: G² = <q, p>² = quad(q) · (w ⊙ quad(p)), w = 1 on a = b, 2 off it
_QUAD_A, _QUAD_B = np.triu_indices(4)
_QUAD_WEIGHTS = np.where(_QUAD_A == _QUAD_B, 1.0, 2.0)
#: ∂² quad_c / ∂q_a ∂q_b, (10, 16)
_QUAD_HESSIAN = np.zeros((10, 4, 4))
_QUAD_HESSIAN[np.arange(10), _QUAD_A, _QUAD_B] += 1.0
_QUAD_HESSIAN[np.arange(10), _QUAD_B, _QUAD_A] += 1.0
_QUAD_HESSIAN = _QUAD_HESSIAN.reshape(10, 16)


def _quad(Q: np.ndarray) -> np.ndarray:
    """``[q_a q_b]_{a ≤ b}`` (n, 10)."""
    return Q[:, _QUAD_A] * Q[:, _QUAD_B]


def _quad_vjp(Q: np.ndarray, g: np.ndarray) -> np.ndarray:
    """``∂/∂q Σ_c g_c quad_c(q)`` = ``H q``, H symmetric with ``H_ab = g_ab`` (a < b), ``H_aa = 2 g_aa``; (n, 4)."""
    return np.einsum("nab,nb->na", (g @ _QUAD_HESSIAN).reshape(-1, 4, 4), Q)


def _pure(v: np.ndarray) -> np.ndarray:
    return np.concatenate([np.zeros((v.shape[0], 1)), v], axis=1)


def _ambient_gradient(
    X: np.ndarray, Q: np.ndarray, norm: np.ndarray, grad_qhat: np.ndarray, T=None, grad_t=None
) -> np.ndarray:
    """Chain rule from the gradient on ``(q̂, t)`` to the ambient inputs ``X``.

    Parameters
    ----------
    X : ndarray, shape (n, 4) or (n, 8)
        Ambient (dual) quaternions.
    Q, norm : ndarray, shapes (n, 4), (n,)
        ``q̂ = q_r / |q_r|`` and ``|q_r|`` (:func:`_rotations`).
    grad_qhat : ndarray, shape (n, 4)
        Gradient with respect to ``q̂`` (any radial part is projected out).
    T, grad_t : ndarray, shape (n, 3), optional
        Translations (:func:`_translations`) and the gradient with respect to them.

    Returns
    -------
    ndarray, shape of ``X``
    """
    # q̂ = q / |q|: project onto the tangent space and scale by 1/|q|
    radial = np.einsum("ij,ij->i", grad_qhat, Q)[:, None]
    grad_q = (grad_qhat - radial * Q) / norm[:, None]
    if grad_t is None:
        return grad_q
    # t = 2 vec(q_d ⊗ q_r*) / n², n = |q_r|:
    #   ∂S/∂q_d = 2 (0, g) ⊗ q_r / n²
    #   ∂S/∂q_r = -2 (0, g) ⊗ q_d / n² - 2 q_r (g · t) / n²
    n2 = (norm**2)[:, None]
    gq = _pure(grad_t)
    out = np.empty_like(X)
    out[:, :4] = grad_q - (2.0 * _qmul(gq, X[:, 4:]) + 2.0 * X[:, :4] * np.sum(grad_t * T, axis=1)[:, None]) / n2
    out[:, 4:] = 2.0 * _qmul(gq, X[:, :4]) / n2
    return out


class _PoseTerm(ExpTerm):
    """The bilinear part of a pose kernel's exponent (:class:`ExpTerm`); Z None: a Gram's.

    ``E = -D_rot / 2ℓ_r² - |t - t'|² / 2ℓ_t² + log σ²``: the chordal term is
    ``-4/ℓ_r² + (4/ℓ_r²) G²`` with ``G² = quad(q̂) · (w ⊙ quad(q̂'))`` (:func:`_quad`), the
    translation term ``(t·t' - ½|t|² - ½|t'|²) / ℓ_t²``. The arc term ``arccos(|G|)²`` is not
    bilinear: for the arc distance the features are the translations' only, and the arc grams
    add the term (and its gradient, ``gq``) themselves.
    """

    def __init__(self, kernel: _PoseKernel, X: np.ndarray, Z: np.ndarray | None = None) -> None:
        self.k, self.variance, self.symmetric = kernel, kernel.variance, Z is None
        self.X, self.Z = X, (X if Z is None else Z)
        self.QX, self.nX = _rotations(X)
        self.QZ, self.nZ = (self.QX, self.nX) if Z is None else _rotations(Z)
        self.chordal = kernel.rotation_distance == "chordal"
        inv_r2 = 1.0 / kernel.rotation_length_scale**2
        # E = FX FZᵀ + u + v: features FX (n, f) with their scales folded in (self.scale), FZ (m, f)
        fx, fz, scale = [], [], []
        self.u, self.v = np.full(X.shape[0], np.log(kernel.variance)), np.zeros(self.Z.shape[0])
        self.TX = self.TZ = None
        if self.chordal:  # -½ · 8 (1 - G²) / ℓ_r²
            c = (4.0 * inv_r2) * _QUAD_WEIGHTS
            qx = _quad(self.QX)
            fx.append(qx * c)
            fz.append(qx if Z is None else _quad(self.QZ))
            scale.append(c)
            self.u -= 4.0 * inv_r2
        if kernel.has_translation:  # -½ |t - t'|² / ℓ_t²
            self.inv_t2 = inv_t2 = 1.0 / kernel.translation_length_scale**2
            self.TX = _translations(X, self.nX)
            self.TZ = self.TX if Z is None else _translations(Z, self.nZ)
            fx.append(self.TX * inv_t2)
            fz.append(self.TZ)
            scale.append(np.full(3, inv_t2))
            self.u -= (0.5 * inv_t2) * np.einsum("ij,ij->i", self.TX, self.TX)
            self.v -= (0.5 * inv_t2) * np.einsum("ij,ij->i", self.TZ, self.TZ)
        self.FX = np.concatenate(fx, axis=1) if fx else np.zeros((X.shape[0], 0))
        self.FZ = np.concatenate(fz, axis=1) if fz else np.zeros((self.Z.shape[0], 0))
        self.scale = np.concatenate(scale) if scale else np.zeros(0)

    def _gradient(self, X, Q, norm, T, gF, r, gq) -> np.ndarray:
        """Ambient gradient from ``gF`` by the unscaled features, the sums ``r`` and ``gq`` by q̂."""
        if self.chordal:
            g = _quad_vjp(Q, gF[:, :10])
            gq = g if gq is None else g + gq
        elif gq is None:
            gq = np.zeros_like(Q)
        if not self.k.has_translation:
            return _ambient_gradient(X, Q, norm, gq)
        # E ∋ t·t'/ℓ_t² - ½(|t|² + |t'|²)/ℓ_t²: the offsets' parts come with the row and column sums
        gt = gF[:, -3:] - (self.inv_t2 * r)[:, None] * T
        return _ambient_gradient(X, Q, norm, gq, T, gt)

    def left_gradient(self, gF: np.ndarray, r: np.ndarray, gq: np.ndarray | None = None) -> np.ndarray:
        # by the unscaled X features (FX has the scales folded in)
        return self._gradient(self.X, self.QX, self.nX, self.TX, gF * self.scale, r, gq)

    def right_gradient(self, gF: np.ndarray, c: np.ndarray, gq: np.ndarray | None = None) -> np.ndarray:
        return self._gradient(self.Z, self.QZ, self.nZ, self.TZ, gF, c, gq)

    def _length_terms(self) -> list[bool]:
        """Whether the rotation and (if any) translation term's length scale is free."""
        k = self.k
        free = [not k._specs[k._length_names[0]].fixed]
        if k.has_translation:
            free.append(not k._specs[k._length_names[-1]].fixed)
        return free

    def _rotation_distance(self) -> np.ndarray:
        """``D_rot`` (n, m), recomputed (its Gram's diagonal exactly 0)."""
        G = _unit_gram(self.QX) if self.symmetric else self.QX @ self.QZ.T
        return _rotation_term(G, self.k.rotation_distance)

    def theta_gradient(self, WK: np.ndarray) -> np.ndarray:
        # the distances only for a free length scale (they are usually fixed)
        k, free = self.k, self._length_terms()
        sums = [float(np.sum(WK * self._rotation_distance())) / k.rotation_length_scale**2 if free[0] else 0.0]
        if k.has_translation:
            if not free[1]:
                sums.append(0.0)
            elif self.symmetric:
                sums.append(sq_dist_contraction(WK, self.TX) / k.translation_length_scale**2)
            else:
                sums.append(sq_dist_cross_contraction(WK, self.TX, self.TZ) / k.translation_length_scale**2)
        return k._theta_gradient(WK.sum() if not k._specs["variance"].fixed else 0.0, sums)

    def exponent_gradient(self) -> np.ndarray:
        k, n = self.k, self.X.shape[0]
        terms = [self._rotation_distance() / k.rotation_length_scale**2]
        if k.has_translation:
            terms.append(sq_dist(self.TX) / k.translation_length_scale**2)
        out = k._theta_ordered(np.ones((n, n)), terms)
        return np.stack(out, axis=-1) if out else np.zeros((n, n, 0))


def _arc_distance(G: np.ndarray) -> np.ndarray:
    """``d = arccos(min(1, |G|))``, in place of one copy of G."""
    d = np.abs(G)
    np.minimum(d, 1.0, out=d)
    np.arccos(d, out=d)
    return d


def _arc_weights(B: np.ndarray, G: np.ndarray, d: np.ndarray, inv_r2: float) -> np.ndarray:
    """``B ⊙ ∂E/∂G`` in place of B: ``∂E/∂G = -(∂d²/∂G) / 2ℓ_r² = sign(G) (d / sin d) / ℓ_r²``."""
    B *= _arc_ratio(d)
    B *= np.sign(G)
    B *= inv_r2
    return B


class _PoseArcGram(Gram):
    """The arc-distance pose kernels' Gram: the translations' exponent bilinear (:class:`_PoseTerm`),
    ``G`` and the arc distance kept for the arc term and its gradient."""

    def __init__(self, kernel: _PoseKernel, X: np.ndarray) -> None:
        self.k, self.term = kernel, _PoseTerm(kernel, X)
        t = self.term
        E = bilinear_sym(t.FX, t.FZ, t.u, t.v)
        self.G = _unit_gram(t.QX)
        self.d = _arc_distance(self.G)
        term = self.d * self.d
        term *= 0.5 / kernel.rotation_length_scale**2
        E -= term
        np.exp(E, out=E)
        E.flat[:: E.shape[0] + 1] = kernel.variance
        super().__init__(E)

    def theta_gradient(self, W: np.ndarray) -> np.ndarray:
        return self.term.theta_gradient(W * self.K)

    def input_gradient(self, A: np.ndarray) -> np.ndarray:
        t, B = self.term, A * self.K
        gF, r = bilinear_sym_vjp(B, t.FZ)
        # Σ_ij C_ij ∂G_ij/∂q_k = 2 (C q̂)_k for symmetric C; twice the left argument's gradient in all
        C = _arc_weights(B, self.G, self.d, 1.0 / self.k.rotation_length_scale**2)
        return t.left_gradient(2.0 * gF, 2.0 * r, 2.0 * (C @ t.QX))

    def full_gradient(self) -> np.ndarray:
        return self.K[..., None] * self.term.exponent_gradient()


class _PoseArcCrossGram(CrossGram):
    """The arc-distance pose kernels' cross gram (see :class:`_PoseArcGram`)."""

    def __init__(self, kernel: _PoseKernel, X: np.ndarray, Z: np.ndarray) -> None:
        self.k, self.term = kernel, _PoseTerm(kernel, X, Z)
        t = self.term
        E = bilinear_cross(t.FX, t.FZ, t.u, t.v)
        self.G = t.QX @ t.QZ.T  # no diagonal set to 1: X and Z are different sets
        self.d = _arc_distance(self.G)
        term = self.d * self.d
        term *= 0.5 / kernel.rotation_length_scale**2
        E -= term
        np.exp(E, out=E)
        super().__init__(E)

    def theta_gradient(self, W: np.ndarray) -> np.ndarray:
        return self.term.theta_gradient(W * self.K)

    def input_gradients(self, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t, B = self.term, W * self.K
        gFX, r, gFZ, c = bilinear_cross_vjp(B, t.FX, t.FZ)
        # Σ_ij C_ij ∂G_ij/∂q̂_X = C Q̂_Z, ∂/∂q̂_Z = Cᵀ Q̂_X
        C = _arc_weights(B, self.G, self.d, 1.0 / self.k.rotation_length_scale**2)
        return t.left_gradient(gFX, r, C @ t.QZ), t.right_gradient(gFZ, c, C.T @ t.QX)


class _PoseKernel(Kernel):
    """Shared implementation; see the module docstring."""

    has_translation = False
    tied = False
    _length_names: tuple[str, ...] = ()

    def __init__(self, rotation_distance: str) -> None:
        super().__init__()
        if rotation_distance not in ROTATION_DISTANCES:
            raise InputError(f"rotation_distance: expected one of {ROTATION_DISTANCES}, got {rotation_distance!r}")
        self.rotation_distance = rotation_distance

    def _init_args(self) -> dict:
        return {"rotation_distance": self.rotation_distance} if isinstance(self, SE3Kernel) else {}

    @property
    def variance(self) -> float:
        return float(self._params["variance"][0])

    @property
    def rotation_length_scale(self) -> float:
        name = "length_scale" if self.tied or not self.has_translation else "rotation_length_scale"
        return float(self._params[name][0])

    @property
    def translation_length_scale(self) -> float:
        return float(self._params["length_scale" if self.tied else "translation_length_scale"][0])

    @property
    def positive_definite(self) -> bool:
        """True when the kernel is positive definite for every input set (chordal rotations)."""
        return self.rotation_distance == "chordal"

    @property
    def _fusable(self) -> bool:
        return self.rotation_distance == "chordal"  # the arc term is not bilinear

    def _exp_terms(self, X: np.ndarray, Z: np.ndarray | None = None) -> ExpTerms:
        return [(_PoseTerm(self, X, Z), 0, X.shape[1])]

    def _gram(self, X: np.ndarray) -> Gram:
        return _ExpGram(self._exp_terms(X), X.shape[1]) if self._fusable else _PoseArcGram(self, X)

    def _cross(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        (QX, nX), (QY, nY) = _rotations(X), _rotations(Y)
        expo = _rotation_term(_unit_gram(QX, QY), self.rotation_distance) / self.rotation_length_scale**2
        if self.has_translation:
            expo = expo + sq_dist(_translations(X, nX), _translations(Y, nY)) / self.translation_length_scale**2
        return self.variance * np.exp(-0.5 * expo)

    def _diag(self, X: np.ndarray) -> np.ndarray:
        return np.full(X.shape[0], self.variance)

    def _cross_gram(self, X: np.ndarray, Z: np.ndarray) -> CrossGram:
        if self._fusable:
            return _ExpCrossGram(self._exp_terms(X, Z), X.shape[1])
        return _PoseArcCrossGram(self, X, Z)

    def _diag_gram(self, X: np.ndarray) -> DiagGram:
        # stationary: k(x, x) = σ² for every ambient x; only the variance moves it
        return _ScaledDiagGram(self._diag(X), self._theta_mask(("variance",)), self.space.dim)

    def _theta_gradient(self, total: float, sums: list[float]) -> np.ndarray:
        """``theta``-ordered gradient from ``Σ W⊙K`` (variance) and ``Σ W⊙K⊙D_c/ℓ_c²`` per length scale."""
        return np.array(self._theta_ordered(total, sums), dtype=np.float64)

    def _theta_ordered(self, variance, lengths: list) -> list:
        """The free ones of ``variance`` and the per-length-scale ``lengths`` (summed when tied), in ``theta`` order."""
        out = [] if self._specs["variance"].fixed else [variance]
        if self.tied:
            return out + ([] if self._specs["length_scale"].fixed else [sum(lengths)])
        return out + [x for name, x in zip(self._length_names, lengths, strict=True) if not self._specs[name].fixed]


class ArcKernel(_PoseKernel):
    """The paper's ``k_arc = σ² exp(-d_arc² / 2λ²)`` on unit quaternions (seed eq. 10).

    Not positive definite (DESIGN.md errata 1); Gram matrices of spread-out rotations
    have negative eigenvalues once λ is about 0.5 rad or more.

    Parameters
    ----------
    variance : float
        σ_f².
    length_scale : float
        λ in radians of ``d_arc`` (half rotation angles).
    fixed : sequence of str
    """

    space = UnitQuaternions()

    def __init__(
        self, variance=1.0, length_scale=0.5, variance_bounds=(1e-5, 1e5), length_scale_bounds=(1e-3, 1e2), fixed=()
    ):
        super().__init__("arc")
        self._add_param("variance", variance, variance_bounds, "variance" in fixed)
        self._add_param("length_scale", length_scale, length_scale_bounds, "length_scale" in fixed)
        self._length_names = ("length_scale",)


class ChordalKernel(_PoseKernel):
    """Positive definite rotation kernel ``σ² exp(-||R - R'||²_F / 2ℓ²)``, ``||R - R'||²_F = 8(1 - <q, q'>²)``.

    Parameters
    ----------
    variance : float
    length_scale : float
        ℓ in units of the Frobenius distance (which is ``2√2 sin d_arc``, ≈ 2√2 d_arc for
        small rotations).
    fixed : sequence of str
    """

    space = UnitQuaternions()

    def __init__(
        self, variance=1.0, length_scale=1.0, variance_bounds=(1e-5, 1e5), length_scale_bounds=(1e-3, 1e2), fixed=()
    ):
        super().__init__("chordal")
        self._add_param("variance", variance, variance_bounds, "variance" in fixed)
        self._add_param("length_scale", length_scale, length_scale_bounds, "length_scale" in fixed)
        self._length_names = ("length_scale",)


class MagKernel(_PoseKernel):
    """The paper's ``k_mag = σ² exp(-d_mag² / 2λ²)`` on unit dual quaternions (seed eqs. 21, 22).

    One length scale λ for the rotation (``d_arc``, radians) and translation (length
    unit) alike, as in the paper. Not positive definite (its rotation factor is ``k_arc``).

    Parameters
    ----------
    variance : float
    length_scale : float
    fixed : sequence of str
    """

    space = UnitDualQuaternions()
    has_translation = True
    tied = True

    def __init__(
        self, variance=1.0, length_scale=1.0, variance_bounds=(1e-5, 1e5), length_scale_bounds=(1e-3, 1e3), fixed=()
    ):
        super().__init__("arc")
        self._add_param("variance", variance, variance_bounds, "variance" in fixed)
        self._add_param("length_scale", length_scale, length_scale_bounds, "length_scale" in fixed)
        self._length_names = ("length_scale",)


class SE3Kernel(_PoseKernel):
    """SE(3) kernel with separate rotation and translation length scales.

    ``σ² exp(-D_rot / 2ℓ_r² - |t - t'|² / 2ℓ_t²)`` with ``D_rot`` the chordal
    (default, positive definite) or the arc (paper) rotation term.

    Parameters
    ----------
    variance : float
    rotation_length_scale : float
    translation_length_scale : float
    rotation_distance : {"chordal", "arc"}
    fixed : sequence of str
    """

    space = UnitDualQuaternions()
    has_translation = True

    def __init__(
        self,
        variance=1.0,
        rotation_length_scale=1.0,
        translation_length_scale=1.0,
        rotation_distance: str = "chordal",
        variance_bounds=(1e-5, 1e5),
        rotation_length_scale_bounds=(1e-3, 1e2),
        translation_length_scale_bounds=(1e-3, 1e3),
        fixed=(),
    ):
        super().__init__(rotation_distance)
        self._add_param("variance", variance, variance_bounds, "variance" in fixed)
        self._add_param(
            "rotation_length_scale",
            rotation_length_scale,
            rotation_length_scale_bounds,
            "rotation_length_scale" in fixed,
        )
        self._add_param(
            "translation_length_scale",
            translation_length_scale,
            translation_length_scale_bounds,
            "translation_length_scale" in fixed,
        )
        self._length_names = ("rotation_length_scale", "translation_length_scale")
