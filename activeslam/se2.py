"""Poses on the plane and the Lie-group tools of Appendix A (Placed & Castellanos 2020).

Planar poses ``(x, y, θ)`` (metres, metres, radians) as f32[3] vectors: :func:`wrap_angle`,
:func:`compose` (pose ⊕ motion) and :func:`relative_motion` (the motion between two poses,
in the first one's frame), used by the world, the odometry and the filter alike.

Lie-group conventions (Appendix A):

* Tangent vectors are ordered translation first, ``ξ = (ρ, φ)``: SE(2) ``ξ = (ρx, ρy, φ)``
  (metres, metres, radians; Eq. A5), SE(3) ``ξ = (ρx, ρy, ρz, φx, φy, φz)`` (Eq. A6).
* Group elements are homogeneous matrices ``T = [[R, t], [0, 1]]``: ``f32[..., 3, 3]`` for
  SE(2), ``f32[..., 4, 4]`` for SE(3).
* Uncertainty is a *left* (world-frame) perturbation of the mean, ``T = exp(d^) T̄``
  (Eq. A2), with ``d ~ N(0, Σ)``. The adjoint is defined by
  ``exp((Ad_X ξ)^) = X exp(ξ^) X⁻¹`` (Eq. A8), which gives ``Ad = [[R, J t], [0, 1]]``,
  ``J = [[0, 1], [-1, 0]]`` in SE(2) (Eq. A15) and ``Ad = [[R, t^ R], [0, R]]`` in SE(3)
  (Eq. A16); ``det Ad = 1`` in both.

Shapes are written ``f32[...]``; float64 inputs stay float64. Everything is a pure function
of arrays with leading batch dimensions ``...``, and is jit-, vmap- and grad-friendly
(small-angle branches use the "double where" so that gradients stay finite at ``φ = 0``).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from activeslam.uncertainty import symmetrise

Array = jnp.ndarray


# --------------------------------------------------------------------------------------
# Planar poses
# --------------------------------------------------------------------------------------


def wrap_angle(theta: Array) -> Array:
    """Wrap angles (rad) to [-pi, pi)."""
    return (theta + jnp.pi) % (2 * jnp.pi) - jnp.pi


def relative_motion(pose_from: Array, pose_to: Array) -> Array:
    """f32[3] motion from ``pose_from`` to ``pose_to`` in the frame of ``pose_from``."""
    c, s = jnp.cos(pose_from[2]), jnp.sin(pose_from[2])
    dx, dy = pose_to[0] - pose_from[0], pose_to[1] - pose_from[1]
    return jnp.stack([c * dx + s * dy, -s * dx + c * dy, wrap_angle(pose_to[2] - pose_from[2])])


def compose(pose: Array, delta: Array) -> Array:
    """f32[3] pose ⊕ delta: apply a motion expressed in the pose's own frame."""
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    return jnp.stack(
        [pose[0] + c * delta[0] - s * delta[1], pose[1] + s * delta[0] + c * delta[1], wrap_angle(pose[2] + delta[2])]
    )


# --------------------------------------------------------------------------------------
# Small-angle-safe scalar functions
# --------------------------------------------------------------------------------------


def _small_angle_threshold(dtype) -> float:
    """θ² below which Taylor series replace the closed forms (√machine-eps)."""
    return float(np.sqrt(np.finfo(dtype).eps))


def _float(x) -> Array:
    x = jnp.asarray(x)
    return x if jnp.issubdtype(x.dtype, jnp.floating) else x.astype(jnp.result_type(float))


def _sin_over(theta: Array) -> Array:
    """``sin θ / θ`` (→ 1 at θ = 0), smooth and differentiable everywhere."""
    return jnp.sinc(theta / jnp.pi)


def _one_minus_cos_over(theta: Array) -> Array:
    """``(1 − cos θ) / θ = (θ/2) (sin(θ/2) / (θ/2))²`` (→ 0 at θ = 0), smooth everywhere."""
    return 0.5 * theta * _sin_over(0.5 * theta) ** 2


# --------------------------------------------------------------------------------------
# SE(2)
# --------------------------------------------------------------------------------------


def so2_matrix(phi: Array) -> Array:
    """Rotation matrix ``R(φ) = [[cos φ, −sin φ], [sin φ, cos φ]]``.

    Args:
        phi: ``f32[...]`` angles in radians.

    Returns:
        ``f32[..., 2, 2]``.
    """
    phi = _float(phi)
    c, s = jnp.cos(phi), jnp.sin(phi)
    return jnp.stack([jnp.stack([c, -s], -1), jnp.stack([s, c], -1)], -2)


def se2_hat(xi: Array) -> Array:
    """SE(2) hat operator ``ξ ↦ ξ^ ∈ se(2)`` (Eq. A5).

    Args:
        xi: ``f32[..., 3]`` tangent vectors ``(ρx, ρy, φ)`` (metres, metres, radians).

    Returns:
        ``f32[..., 3, 3]`` ``[[0, −φ, ρx], [φ, 0, ρy], [0, 0, 0]]``.
    """
    xi = _float(xi)
    rx, ry, phi = xi[..., 0], xi[..., 1], xi[..., 2]
    z = jnp.zeros_like(phi)
    return jnp.stack([
            jnp.stack([z, -phi, rx], -1),
            jnp.stack([phi, z, ry], -1),
            jnp.stack([z, z, z], -1),
    ], -2)


def se2_vee(xi_hat: Array) -> Array:
    """Inverse of ``se2_hat``: ``f32[..., 3, 3] → f32[..., 3]`` ``(ρx, ρy, φ)``.

    Reads ``φ`` from entry (1, 0); the matrix is assumed to lie in se(2).
    """
    xi_hat = jnp.asarray(xi_hat)
    return jnp.stack([xi_hat[..., 0, 2], xi_hat[..., 1, 2], xi_hat[..., 1, 0]], -1)


def _se2_v_coefficients(phi: Array) -> tuple[Array, Array]:
    """``V(φ) = a I + b [1]_×`` with ``a = sin φ / φ``, ``b = (1 − cos φ) / φ``."""
    return _sin_over(phi), _one_minus_cos_over(phi)


def se2_exp(xi: Array) -> Array:
    """SE(2) exponential map ``exp(ξ^)`` in closed form.

    ``exp(ξ^) = [[R(φ), V(φ) ρ], [0, 1]]`` with ``V(φ) = [[a, −b], [b, a]]``,
    ``a = sin φ / φ``, ``b = (1 − cos φ) / φ``; both are evaluated through ``sinc`` so the map
    is exact and differentiable at ``φ → 0`` (where ``V → I``).

    Args:
        xi: ``f32[..., 3]`` tangent vectors ``(ρx, ρy, φ)`` (metres, metres, radians).

    Returns:
        ``f32[..., 3, 3]`` homogeneous transforms.
    """
    xi = _float(xi)
    rx, ry, phi = xi[..., 0], xi[..., 1], xi[..., 2]
    a, b = _se2_v_coefficients(phi)
    tx = a * rx - b * ry
    ty = b * rx + a * ry
    return se2_from_rotation_translation(so2_matrix(phi), jnp.stack([tx, ty], -1))


def se2_log(T: Array) -> Array:
    """SE(2) logarithm, the inverse of ``se2_exp`` for ``φ ∈ (−π, π]``.

    ``φ = atan2(R₁₀, R₀₀)``, ``ρ = V(φ)⁻¹ t`` with
    ``V⁻¹ = [[a, b], [−b, a]] / (a² + b²)`` and ``a² + b² = (sin(φ/2) / (φ/2))² > 0``.

    Args:
        T: ``f32[..., 3, 3]`` homogeneous SE(2) transforms.

    Returns:
        ``f32[..., 3]`` tangent vectors ``(ρx, ρy, φ)``.
    """
    T = _float(T)
    phi = jnp.arctan2(T[..., 1, 0], T[..., 0, 0])
    tx, ty = T[..., 0, 2], T[..., 1, 2]
    a, b = _se2_v_coefficients(phi)
    det = _sin_over(0.5 * phi) ** 2  # = a² + b²
    rx = (a * tx + b * ty) / det
    ry = (-b * tx + a * ty) / det
    return jnp.stack([rx, ry, phi], -1)


def se2_from_rotation_translation(R: Array, t: Array) -> Array:
    """Builds ``[[R, t], [0, 1]]``.

    Args:
        R: ``f32[..., 2, 2]`` rotation matrices.
        t: ``f32[..., 2]`` translations in metres.

    Returns:
        ``f32[..., 3, 3]``; ``R`` and ``t`` are broadcast against each other.
    """
    R, t = _float(R), _float(t)
    batch = jnp.broadcast_shapes(R.shape[:-2], t.shape[:-1])
    R = jnp.broadcast_to(R, batch + (2, 2))
    t = jnp.broadcast_to(t, batch + (2,))
    top = jnp.concatenate([R, t[..., None]], -1)
    bottom = jnp.broadcast_to(jnp.array([0.0, 0.0, 1.0], top.dtype), batch + (1, 3))
    return jnp.concatenate([top, bottom], -2)


def se2_from_pose(x: Array, y: Array, theta: Array) -> Array:
    """Homogeneous transform of a planar pose: ``[[R(θ), (x, y)], [0, 1]]``.

    Note: a pose ``(x, y, θ)`` is *not* a tangent vector: ``se2_from_pose(x, y, θ)`` equals
    ``se2_exp((ρ, θ))`` with ``ρ = V(θ)⁻¹ (x, y)``, not with ``ρ = (x, y)``.

    Args:
        x: ``f32[...]`` position in metres.
        y: ``f32[...]`` position in metres.
        theta: ``f32[...]`` heading in radians (counter-clockwise from +x).

    Returns:
        ``f32[..., 3, 3]``; the arguments are broadcast against each other.
    """
    x, y, theta = jnp.broadcast_arrays(_float(x), _float(y), _float(theta))
    return se2_from_rotation_translation(so2_matrix(theta), jnp.stack([x, y], -1))


def se2_to_pose(T: Array) -> Array:
    """Planar pose ``(x, y, θ)`` of a homogeneous transform, ``θ ∈ (−π, π]``.

    Args:
        T: ``f32[..., 3, 3]`` homogeneous SE(2) transforms.

    Returns:
        ``f32[..., 3]`` poses (metres, metres, radians); inverse of ``se2_from_pose``.
    """
    T = _float(T)
    return jnp.stack([T[..., 0, 2], T[..., 1, 2], jnp.arctan2(T[..., 1, 0], T[..., 0, 0])], -1)


def se2_inverse(T: Array) -> Array:
    """``T⁻¹ = [[Rᵀ, −Rᵀ t], [0, 1]]``.

    Args:
        T: ``f32[..., 3, 3]`` homogeneous SE(2) transforms.

    Returns:
        ``f32[..., 3, 3]``.
    """
    T = _float(T)
    Rt = jnp.swapaxes(T[..., :2, :2], -1, -2)
    return se2_from_rotation_translation(Rt, -jnp.einsum("...ij,...j->...i", Rt, T[..., :2, 2]))


def se2_adjoint(T: Array) -> Array:
    """SE(2) adjoint ``Ad_T`` for ``ξ = (ρx, ρy, φ)`` (Eq. A15).

    ``Ad_T = [[cos φ, −sin φ, y], [sin φ, cos φ, −x], [0, 0, 1]]`` for ``T`` with rotation
    ``φ`` and translation ``(x, y)``; it satisfies ``exp((Ad_T ξ)^) = T exp(ξ^) T⁻¹``
    (Eq. A8) and ``det Ad_T = 1``.

    Args:
        T: ``f32[..., 3, 3]`` homogeneous SE(2) transforms.

    Returns:
        ``f32[..., 3, 3]`` adjoint matrices.
    """
    T = _float(T)
    R = T[..., :2, :2]
    x, y = T[..., 0, 2], T[..., 1, 2]
    top = jnp.concatenate([R, jnp.stack([y, -x], -1)[..., None]], -1)
    bottom = jnp.broadcast_to(jnp.array([0.0, 0.0, 1.0], top.dtype), top.shape[:-2] + (1, 3))
    return jnp.concatenate([top, bottom], -2)


# --------------------------------------------------------------------------------------
# SE(3)
# --------------------------------------------------------------------------------------


def so3_hat(phi: Array) -> Array:
    """Skew-symmetric matrix ``[φ]_×`` with ``[φ]_× v = φ × v`` (Eq. A6, rotation block).

    Args:
        phi: ``f32[..., 3]`` vectors.

    Returns:
        ``f32[..., 3, 3]`` ``[[0, −φz, φy], [φz, 0, −φx], [−φy, φx, 0]]``.
    """
    phi = _float(phi)
    px, py, pz = phi[..., 0], phi[..., 1], phi[..., 2]
    z = jnp.zeros_like(px)
    return jnp.stack([
            jnp.stack([z, -pz, py], -1),
            jnp.stack([pz, z, -px], -1),
            jnp.stack([-py, px, z], -1),
    ], -2)


def so3_vee(phi_hat: Array) -> Array:
    """Inverse of ``so3_hat``: ``f32[..., 3, 3] → f32[..., 3]``."""
    phi_hat = jnp.asarray(phi_hat)
    return jnp.stack([phi_hat[..., 2, 1], phi_hat[..., 0, 2], phi_hat[..., 1, 0]], -1)


def se3_hat(xi: Array) -> Array:
    """SE(3) hat operator ``ξ ↦ ξ^ ∈ se(3)`` (Eq. A6).

    Args:
        xi: ``f32[..., 6]`` tangent vectors ``(ρx, ρy, ρz, φx, φy, φz)`` (metres, radians).

    Returns:
        ``f32[..., 4, 4]`` ``[[[φ]_×, ρ], [0, 0]]``.
    """
    xi = _float(xi)
    top = jnp.concatenate([so3_hat(xi[..., 3:]), xi[..., :3, None]], -1)
    return jnp.concatenate([top, jnp.zeros_like(top[..., :1, :])], -2)


def se3_vee(xi_hat: Array) -> Array:
    """Inverse of ``se3_hat``: ``f32[..., 4, 4] → f32[..., 6]`` ``(ρ, φ)``."""
    xi_hat = jnp.asarray(xi_hat)
    return jnp.concatenate([xi_hat[..., :3, 3], so3_vee(xi_hat[..., :3, :3])], -1)


def _so3_coefficients(theta_sq: Array) -> tuple[Array, Array, Array]:
    """``A = sin θ/θ``, ``B = (1 − cos θ)/θ²``, ``C = (θ − sin θ)/θ³`` of ``θ² = |φ|²``.

    Below ``√eps`` in θ² the Taylor series (error O(θ⁶), below round-off) replace the closed
    forms, whose ``C`` suffers cancellation; the "double where" keeps gradients finite at 0.
    """
    small = theta_sq < _small_angle_threshold(theta_sq.dtype)
    safe_sq = jnp.where(small, jnp.ones_like(theta_sq), theta_sq)
    theta = jnp.sqrt(safe_sq)
    s, c = jnp.sin(theta), jnp.cos(theta)
    a_big = s / theta
    b_big = (1.0 - c) / safe_sq
    c_big = (theta - s) / (safe_sq * theta)
    t2 = theta_sq
    a_small = 1.0 - t2 / 6.0 + t2 * t2 / 120.0
    b_small = 0.5 - t2 / 24.0 + t2 * t2 / 720.0
    c_small = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0
    return (jnp.where(small, a_small, a_big), jnp.where(small, b_small, b_big),
                    jnp.where(small, c_small, c_big))


def se3_from_rotation_translation(R: Array, t: Array) -> Array:
    """Builds ``[[R, t], [0, 1]]``.

    Args:
        R: ``f32[..., 3, 3]`` rotation matrices.
        t: ``f32[..., 3]`` translations in metres.

    Returns:
        ``f32[..., 4, 4]``; ``R`` and ``t`` are broadcast against each other.
    """
    R, t = _float(R), _float(t)
    batch = jnp.broadcast_shapes(R.shape[:-2], t.shape[:-1])
    R = jnp.broadcast_to(R, batch + (3, 3))
    t = jnp.broadcast_to(t, batch + (3,))
    top = jnp.concatenate([R, t[..., None]], -1)
    bottom = jnp.broadcast_to(jnp.array([0.0, 0.0, 0.0, 1.0], top.dtype), batch + (1, 4))
    return jnp.concatenate([top, bottom], -2)


def so3_exp(phi: Array) -> Array:
    """Rodrigues' formula ``R = I + A [φ]_× + B [φ]_×²``, stable at ``|φ| → 0``.

    Args:
        phi: ``f32[..., 3]`` rotation vectors (axis × angle, radians).

    Returns:
        ``f32[..., 3, 3]`` rotation matrices.
    """
    phi = _float(phi)
    a, b, _ = _so3_coefficients(jnp.sum(phi * phi, -1))
    K = so3_hat(phi)
    eye = jnp.eye(3, dtype=K.dtype)
    return eye + a[..., None, None] * K + b[..., None, None] * (K @ K)


def se3_exp(xi: Array) -> Array:
    """SE(3) exponential map ``exp(ξ^)`` in closed form, stable at small angles.

    ``exp(ξ^) = [[R, V ρ], [0, 1]]`` with ``R = I + A K + B K²``, ``V = I + B K + C K²``,
    ``K = [φ]_×``, ``θ = |φ|``, ``A = sin θ/θ``, ``B = (1 − cos θ)/θ²``,
    ``C = (θ − sin θ)/θ³`` (Taylor series for small θ).

    Args:
        xi: ``f32[..., 6]`` tangent vectors ``(ρ, φ)`` (metres, radians).

    Returns:
        ``f32[..., 4, 4]`` homogeneous transforms.
    """
    xi = _float(xi)
    rho, phi = xi[..., :3], xi[..., 3:]
    a, b, c = _so3_coefficients(jnp.sum(phi * phi, -1))
    K = so3_hat(phi)
    K2 = K @ K
    eye = jnp.eye(3, dtype=K.dtype)
    R = eye + a[..., None, None] * K + b[..., None, None] * K2
    V = eye + b[..., None, None] * K + c[..., None, None] * K2
    return se3_from_rotation_translation(R, jnp.einsum("...ij,...j->...i", V, rho))


def se3_inverse(T: Array) -> Array:
    """``T⁻¹ = [[Rᵀ, −Rᵀ t], [0, 1]]``.

    Args:
        T: ``f32[..., 4, 4]`` homogeneous SE(3) transforms.

    Returns:
        ``f32[..., 4, 4]``.
    """
    T = _float(T)
    Rt = jnp.swapaxes(T[..., :3, :3], -1, -2)
    return se3_from_rotation_translation(Rt, -jnp.einsum("...ij,...j->...i", Rt, T[..., :3, 3]))


def se3_adjoint(T: Array) -> Array:
    """SE(3) adjoint ``Ad_T = [[R, [t]_× R], [0, R]]`` for ``ξ = (ρ, φ)`` (Eq. A16).

    Satisfies ``exp((Ad_T ξ)^) = T exp(ξ^) T⁻¹`` (Eq. A8) and ``det Ad_T = det(R)² = 1``.

    Args:
        T: ``f32[..., 4, 4]`` homogeneous SE(3) transforms.

    Returns:
        ``f32[..., 6, 6]`` adjoint matrices.
    """
    T = _float(T)
    R = T[..., :3, :3]
    tR = so3_hat(T[..., :3, 3]) @ R
    top = jnp.concatenate([R, tR], -1)
    bottom = jnp.concatenate([jnp.zeros_like(R), R], -1)
    return jnp.concatenate([top, bottom], -2)


# --------------------------------------------------------------------------------------
# Covariance propagation (Appendix A.3)
# --------------------------------------------------------------------------------------


def compose_covariance(sigma_a: Array, sigma_b: Array, adjoint: Array) -> Array:
    """First-order covariance of a composed pose: ``Σ' = Σ_A + Ad Σ_B Adᵀ`` (Eq. A14).

    For ``T_AC = exp(d_A^) T̄_AB exp(d_B^) T̄_BC`` with uncorrelated left perturbations
    ``d_A ~ N(0, Σ_A)``, ``d_B ~ N(0, Σ_B)`` and ``Ad = Ad_{T̄_AB}`` (``se2_adjoint`` or
    ``se3_adjoint``). Since ``Ad Σ_B Adᵀ ⪰ 0`` every criterion of ``CRITERIA`` is
    non-decreasing under it (Eq. A17). The result is symmetrised against round-off.

    Args:
        sigma_a: ``f32[..., n, n]`` covariance of ``d_A``.
        sigma_b: ``f32[..., n, n]`` covariance of ``d_B``.
        adjoint: ``f32[..., n, n]`` adjoint of the mean transform ``T̄_AB``.

    Returns:
        ``f32[..., n, n]`` covariance of the composed perturbation; inputs are broadcast.
    """
    sigma_a, sigma_b, adjoint = _float(sigma_a), _float(sigma_b), _float(adjoint)
    propagated = adjoint @ sigma_b @ jnp.swapaxes(adjoint, -1, -2)
    return symmetrise(sigma_a + propagated)


def transform_covariance(cov: Array, adjoint: Array) -> Array:
    """Re-expresses a perturbation covariance through an adjoint: ``Ad Σ Adᵀ``.

    Args:
        cov: ``f32[..., n, n]`` covariance.
        adjoint: ``f32[..., n, n]`` adjoint matrix.

    Returns:
        ``f32[..., n, n]``, symmetrised; inputs are broadcast.
    """
    cov, adjoint = _float(cov), _float(adjoint)
    return symmetrise(adjoint @ cov @ jnp.swapaxes(adjoint, -1, -2))


def relative_covariance(cov: Array, reference: Array) -> Array:
    """References a pose covariance to another pose (e.g. the previous mean pose).

    Convention: ``cov`` is the covariance of the left, world-frame perturbation ``d`` of a
    pose ``T = exp(d^) T̄`` (Eq. A2). Seen from a reference pose ``P``,
    ``P⁻¹ T = P⁻¹ exp(d^) P · P⁻¹ T̄ = exp((Ad_{P⁻¹} d)^) P⁻¹ T̄`` (Eq. A8), so the relative
    pose ``P⁻¹ T`` has left perturbation ``Ad_{P⁻¹} d`` and covariance
    ``Ad_{P⁻¹} Σ Ad_{P⁻¹}ᵀ``: exact, no linearisation. ``det Ad = 1``, so D-opt and entropy
    are unchanged; T-, A- and E-opt are not invariant in general (translation couples to
    rotation in ``Ad``). For a covariance in pose coordinates (x, y, θ), convert it first
    with ``se2_pose_covariance_to_left``.

    Args:
        cov: ``f32[..., 3, 3]`` (SE(2), ``(ρx, ρy, φ)``) or ``f32[..., 6, 6]`` (SE(3), ``(ρ, φ)``).
        reference: ``f32[..., 3, 3]`` or ``f32[..., 4, 4]`` homogeneous transform ``P``, e.g.
            ``se2_from_pose(mu[..., 0], mu[..., 1], mu[..., 2])``.

    Returns:
        ``f32[..., n, n]`` covariance expressed in the frame of ``P``; inputs are broadcast.

    Raises:
        ValueError: if the shapes are neither SE(2) nor SE(3) or do not match.
    """
    reference = _float(reference)
    cov = _float(cov)
    if reference.shape[-2:] == (3, 3) and cov.shape[-2:] == (3, 3):
        adjoint = se2_adjoint(se2_inverse(reference))
    elif reference.shape[-2:] == (4, 4) and cov.shape[-2:] == (6, 6):
        adjoint = se3_adjoint(se3_inverse(reference))
    else:
        raise ValueError(
                "relative_covariance expects cov f32[..., 3, 3] with an SE(2) reference "
                "f32[..., 3, 3], or cov f32[..., 6, 6] with an SE(3) reference f32[..., 4, 4]; "
                "got cov "
                f"{cov.shape} and reference {reference.shape}")
    return transform_covariance(cov, adjoint)


def se2_pose_covariance_to_left(cov_pose: Array, mean_pose: Array) -> Array:
    """Converts a covariance in pose coordinates (x, y, θ) to a left-perturbation one.

    Pose-coordinate residuals ``δ = (x − x̄, y − ȳ, θ − θ̄)`` (as in Eq. 13–14 of a particle
    set) relate to the left perturbation of ``T = exp(d^) T̄`` (Eq. A2) by
    ``d = Ad_{(I, t̄)} δ`` to first order, where ``(I, t̄)`` is the pure translation to the
    mean position ``t̄ = (x̄, ȳ)``: ``ρ = (δx + ȳ δθ, δy − x̄ δθ)``, ``φ = δθ``. ``det = 1``, so
    D-opt and entropy are unchanged.

    Args:
        cov_pose: ``f32[..., 3, 3]`` covariance of (x, y, θ) (m², m·rad, rad²).
        mean_pose: ``f32[..., 3]`` mean pose ``(x̄, ȳ, θ̄)`` (metres, metres, radians).

    Returns:
        ``f32[..., 3, 3]`` covariance of ``d = (ρx, ρy, φ)``.
    """
    mean_pose = _float(mean_pose)
    translation = se2_from_pose(mean_pose[..., 0], mean_pose[..., 1],
                                                            jnp.zeros_like(mean_pose[..., 2]))
    return transform_covariance(cov_pose, se2_adjoint(translation))
