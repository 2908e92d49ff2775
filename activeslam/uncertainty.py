"""Uncertainty criteria (Placed & Castellanos 2020, Sec. 1, Eq. 1-5).

Optimality criteria map covariances ``Σ: f32[..., l, l]`` to ``f32[...]``.
They are all computed from the eigenvalues of the symmetrised ``Σ`` clamped from below at
an eigenvalue floor ``eps``, so they are finite for singular or slightly indefinite
(round-off) covariances. Every criterion is then a power mean of the *same* floored
eigenvalues (orders −∞, −1, 0, 1), so ``E-opt ≤ A-opt ≤ D-opt ≤ T-opt`` holds for any input
up to floating-point round-off, not only for well-conditioned ``Σ``. Units: a criterion of a
covariance over (metres, metres, radians) has the units of a variance (mixed m² and rad², as
in the paper); entropy is in nats.

:data:`CRITERIA` is the one table of criteria that the filter, the rewards, the CLI and the
evaluation all read: short name (``"d"``, the CLI's and R_aug's) -> :class:`Criterion`
(its key in step records, ``"d_opt"``, its label and its function). The SE(2)/SE(3) tools of
Appendix A (adjoints, covariance composition A14) are in :mod:`activeslam.se2`.
"""


from __future__ import annotations

from typing import Callable

import jax.numpy as jnp
import numpy as np

Array = jnp.ndarray

EIGENVALUE_FLOOR = 1e-12
"""Default eigenvalue floor ``eps`` (in the units of ``Σ``, e.g. m² / rad²).

Eigenvalues below it (zero, or negative through round-off) are replaced by it before any
criterion is evaluated. It is far below any physically meaningful pose variance (1e-12 m²
is a micrometre standard deviation) and well inside float32 range, so ``log`` and ``1/λ``
stay finite: D-opt of ``Σ = 0`` is ``eps``, its entropy ``l/2 (1 + log 2π) + l/2 log eps``.
"""

_LOG_2PI = float(np.log(2.0 * np.pi))


# --------------------------------------------------------------------------------------
# Optimality criteria (Eq. 1–5)
# --------------------------------------------------------------------------------------


def symmetrise(cov: Array) -> Array:
    """Returns ``(Σ + Σᵀ) / 2``.

    Args:
        cov: ``f32[..., l, l]`` square matrices.

    Returns:
        ``f32[..., l, l]`` symmetric matrices.
    """
    cov = jnp.asarray(cov)
    return 0.5 * (cov + jnp.swapaxes(cov, -1, -2))


def floored_eigenvalues(cov: Array, *, eps: float = EIGENVALUE_FLOOR) -> Array:
    """Eigenvalues ``λ₁ ≤ … ≤ λ_l`` of the symmetrised covariance, clamped at ``eps``.

    Args:
        cov: ``f32[..., l, l]`` covariance matrices (need not be exactly symmetric or definite).
        eps: eigenvalue floor, in the units of ``Σ`` (see ``EIGENVALUE_FLOOR``).

    Returns:
        ``f32[..., l]`` ascending eigenvalues ``max(λ_k, eps)``.
    """
    lam = jnp.linalg.eigvalsh(symmetrise(cov))
    return jnp.maximum(lam, jnp.asarray(eps, lam.dtype))


def t_optimality(cov: Array, *, eps: float = EIGENVALUE_FLOOR) -> Array:
    """T-optimality, the average variance: ``(1/l) Σ_k λ_k`` (Eq. 1).

    Equals ``tr(Σ) / l`` for a positive semi-definite ``Σ`` whose eigenvalues are ≥ ``eps``.

    Args:
        cov: ``f32[..., l, l]`` covariance matrices.
        eps: eigenvalue floor (see ``EIGENVALUE_FLOOR``).

    Returns:
        ``f32[...]`` in the units of ``Σ``.
    """
    return jnp.mean(floored_eigenvalues(cov, eps=eps), axis=-1)


def a_optimality(cov: Array, *, eps: float = EIGENVALUE_FLOOR) -> Array:
    """A-optimality, the harmonic mean variance: ``((1/l) Σ_k λ_k⁻¹)⁻¹`` (Eq. 2).

    Args:
        cov: ``f32[..., l, l]`` covariance matrices.
        eps: eigenvalue floor (see ``EIGENVALUE_FLOOR``).

    Returns:
        ``f32[...]`` in the units of ``Σ``.
    """
    return 1.0 / jnp.mean(1.0 / floored_eigenvalues(cov, eps=eps), axis=-1)


def d_optimality(cov: Array, *, eps: float = EIGENVALUE_FLOOR) -> Array:
    """D-optimality, the geometric mean variance: ``exp((1/l) Σ_k log λ_k)`` (Eq. 3).

    Equals ``det(Σ)^(1/l)``, computed in log space so that it neither under- nor overflows.

    Args:
        cov: ``f32[..., l, l]`` covariance matrices.
        eps: eigenvalue floor (see ``EIGENVALUE_FLOOR``).

    Returns:
        ``f32[...]`` in the units of ``Σ``.
    """
    return jnp.exp(jnp.mean(jnp.log(floored_eigenvalues(cov, eps=eps)), axis=-1))


def e_optimality(cov: Array, *, eps: float = EIGENVALUE_FLOOR) -> Array:
    """E-optimality, the minimum eigenvalue: ``min_k λ_k`` (Eq. 4).

    Args:
        cov: ``f32[..., l, l]`` covariance matrices.
        eps: eigenvalue floor (see ``EIGENVALUE_FLOOR``).

    Returns:
        ``f32[...]`` in the units of ``Σ``.
    """
    # eigvalsh sorts ascending; min() keeps this correct without relying on it.
    return jnp.min(floored_eigenvalues(cov, eps=eps), axis=-1)


def gaussian_entropy(cov: Array, *, eps: float = EIGENVALUE_FLOOR) -> Array:
    """Shannon entropy of ``N(μ, Σ)``: ``l/2 (1 + log 2π) + 1/2 log det Σ`` (Eq. 5).

    ``log det Σ`` is ``Σ_k log λ_k`` over the floored eigenvalues.

    Args:
        cov: ``f32[..., l, l]`` covariance matrices.
        eps: eigenvalue floor (see ``EIGENVALUE_FLOOR``).

    Returns:
        ``f32[...]`` entropy in nats (can be negative for small ``Σ``).
    """
    lam = floored_eigenvalues(cov, eps=eps)
    l = lam.shape[-1]
    return 0.5 * l * (1.0 + _LOG_2PI) + 0.5 * jnp.sum(jnp.log(lam), axis=-1)


CRITERIA: dict[str, Callable[..., Array]] = {
    "t": t_optimality,
    "a": a_optimality,
    "d": d_optimality,
    "e": e_optimality,
    "entropy": gaussian_entropy,
}
"""Name → criterion ``f(cov: f32[..., l, l], *, eps) -> f32[...]``, all increasing in Σ.

The one table of criteria: the CLI's ``--criterion`` choices, R_aug's ``f`` (Eq. 12), the
filter's step record and the evaluation all read it."""


def criterion(name: str) -> Callable[..., Array]:
    """Looks up an optimality criterion by name.

    Args:
        name: one of ``"t"``, ``"a"``, ``"d"``, ``"e"``, ``"entropy"`` (Eq. 1–5).

    Returns:
        The function ``f(cov: f32[..., l, l], *, eps=EIGENVALUE_FLOOR) -> f32[...]``.

    Raises:
        ValueError: if ``name`` is not a known criterion; the message lists the valid names.
    """
    try:
        return CRITERIA[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown uncertainty criterion {name!r}; valid names are {', '.join(repr(k) for k in CRITERIA)}"
        ) from None


def criterion_key(name: str) -> str:
    """The key of criterion ``name`` in step records and results: ``"d"`` -> ``"d_opt"``
    (``"entropy"`` stays ``"entropy"``)."""
    criterion(name)
    return name if name == "entropy" else f"{name}_opt"


def reward_form(name: str, value: Array) -> Array:
    """A criterion's value as R_aug's ``f`` (Eq. 12): positive and increasing in Σ.

    ``tanh(η / f)`` is the bounded term in [0, 1] that Eq. 12 intends only for ``f > 0``. The
    optimality criteria are variances (at least the eigenvalue floor), so they enter as they
    are; the entropy is negative for a small Σ (about -9 nats for this filter's), so it enters
    as ``exp(H) = (2πe)^(l/2) sqrt(det Σ)``, positive and monotone in ``H``.

    Args:
        name: a criterion name (:data:`CRITERIA`).
        value: its values (``f32[...]``, jax or NumPy).

    Returns:
        the values of ``f``, same shape.
    """
    criterion(name)
    return jnp.exp(value) if name == "entropy" else value


CRITERION_KEYS: tuple[str, ...] = tuple(criterion_key(name) for name in CRITERIA)
"""The record keys of every criterion, in the table's order."""


def all_criteria(cov: Array) -> dict[str, Array]:
    """Every criterion of ``cov: f32[..., l, l]`` by its record key (``criterion_key``):
    ``{"t_opt", "a_opt", "d_opt", "e_opt", "entropy"}`` -> f32[...] (the shared
    eigendecomposition is computed once by XLA's common-subexpression elimination)."""
    return {criterion_key(name): f(cov) for name, f in CRITERIA.items()}

