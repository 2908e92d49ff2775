"""Tests for activeslam.uncertainty: criteria (Eq. 1–5) and SE(2)/SE(3) tools (Appendix A).

References are NumPy/SciPy (eigvalsh, det, slogdet, expm, Rotation, multivariate_normal)
and the paper's matrices (A5, A6, A15, A16) written out literally. The module runs in
float64 (``jax.enable_x64`` scoped to this module) so that tolerances can be tight; the
float32 tests pass float32 arrays explicitly.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
import scipy.stats
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial.transform import Rotation

from activeslam import se2
from activeslam import uncertainty as u

SETTINGS = settings(max_examples=50, deadline=None)
NAMES = ("t", "a", "d", "e", "entropy")


@jax.jit
def all_criteria(cov):
    """name -> criterion(cov), compiled once per shape and dtype."""
    return {name: f(cov) for name, f in u.CRITERIA.items()}


@jax.jit
def values_and_grads(cov):
    """name -> (criterion(cov), d criterion / d cov), compiled once per shape and dtype."""
    return {name: jax.value_and_grad(f)(cov) for name, f in u.CRITERIA.items()}


@pytest.fixture(scope="module", autouse=True)
def _float64():
    with jax.enable_x64(True):
        yield


# ------------------------------------------------------------------------------------
# Strategies and NumPy references
# ------------------------------------------------------------------------------------

_unit = st.floats(-1.0, 1.0, allow_nan=False, allow_subnormal=False)


@st.composite
def spd(draw, sizes=st.integers(2, 6), batch_shapes=st.sampled_from([(), (2, 3)])):
    """f64[*batch, l, l] SPD with eigenvalues in scale · [0.05, l + 0.05]."""
    l, batch = draw(sizes), draw(batch_shapes)
    m = draw(hnp.arrays(np.float64, batch + (l, l), elements=_unit))
    scale = draw(st.floats(1e-2, 1e2))
    return scale * (m @ np.swapaxes(m, -1, -2) / l + 0.05 * np.eye(l))


@st.composite
def se2_pose(draw):
    """(x, y, θ) and the literal homogeneous matrix."""
    x, y = draw(st.floats(-5, 5)), draw(st.floats(-5, 5))
    th = draw(st.floats(-np.pi, np.pi))
    c, s = np.cos(th), np.sin(th)
    return (x, y, th), np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


@st.composite
def se3_transform(draw):
    rotvec = draw(hnp.arrays(np.float64, 3, elements=st.floats(-2, 2)))
    t = draw(hnp.arrays(np.float64, 3, elements=st.floats(-5, 5)))
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    T[:3, 3] = t
    return T


_angle_scale = st.sampled_from([0.0, 1e-12, 1e-8, 1e-6, 1e-4, 1e-2, 0.1, 1.0])


@st.composite
def se2_tangent(draw):
    rho = draw(hnp.arrays(np.float64, 2, elements=st.floats(-3, 3)))
    phi = draw(st.floats(-3.1, 3.1)) * draw(_angle_scale)
    return np.array([rho[0], rho[1], phi])


@st.composite
def se3_tangent(draw):
    rho = draw(hnp.arrays(np.float64, 3, elements=st.floats(-3, 3)))
    phi = draw(hnp.arrays(np.float64, 3, elements=st.floats(-1.7, 1.7))) * draw(_angle_scale)
    return np.concatenate([rho, phi])


def np_skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def np_se2_hat(xi):  # Eq. A5
    dx, dy, dth = xi
    return np.array([[0.0, -dth, dx], [dth, 0.0, dy], [0.0, 0.0, 0.0]])


def np_se3_hat(xi):  # Eq. A6
    out = np.zeros((4, 4))
    out[:3, :3] = np_skew(xi[3:])
    out[:3, 3] = xi[:3]
    return out


def np_se2_adjoint(T):  # Eq. A15
    c, s, x, y = T[0, 0], T[1, 0], T[0, 2], T[1, 2]
    return np.array([[c, -s, y], [s, c, -x], [0.0, 0.0, 1.0]])


def np_se3_adjoint(T):  # Eq. A16
    R, t = T[:3, :3], T[:3, 3]
    out = np.zeros((6, 6))
    out[:3, :3] = R
    out[:3, 3:] = np_skew(t) @ R
    out[3:, 3:] = R
    return out


def np_criteria(cov):
    """Reference criteria for one SPD matrix, from numpy/scipy."""
    lam = np.linalg.eigvalsh(cov)
    l = cov.shape[-1]
    return {
        "t": np.trace(cov) / l,
        "a": 1.0 / np.mean(1.0 / lam),
        "d": scipy.linalg.det(cov) ** (1.0 / l),
        "e": lam.min(),
        "entropy": 0.5 * l * (1 + np.log(2 * np.pi)) + 0.5 * np.log(scipy.linalg.det(cov)),
    }


def batch_apply(fn, cov):
    flat = cov.reshape((-1,) + cov.shape[-2:])
    return np.array([fn(c) for c in flat]).reshape(cov.shape[:-2])


# ------------------------------------------------------------------------------------
# Criteria (Eq. 1–5)
# ------------------------------------------------------------------------------------


@SETTINGS
@given(cov=spd())
def test_criteria_match_numpy_reference(cov):
    got = all_criteria(jnp.asarray(cov))
    for name in NAMES:
        want = batch_apply(lambda c: np_criteria(c)[name], cov)
        assert got[name].shape == cov.shape[:-2]
        np.testing.assert_allclose(np.asarray(got[name]), want, rtol=1e-9, atol=0,
                                   err_msg=name)


@settings(max_examples=25, deadline=None)
@given(cov=spd())
def test_criteria_float32(cov):
    got = all_criteria(jnp.asarray(cov, jnp.float32))
    for name in NAMES:
        assert got[name].dtype == jnp.float32
        want = batch_apply(lambda c: np_criteria(c)[name], cov)
        np.testing.assert_allclose(np.asarray(got[name]), want, rtol=1e-3, atol=1e-5,
                                   err_msg=name)


@SETTINGS
@given(cov=spd())
def test_e_le_a_le_d_le_t(cov):
    got = all_criteria(jnp.asarray(cov))
    e, a, d, t = (np.asarray(got[k]) for k in "eadt")
    slack = 1e-12 * t
    assert np.all(e <= a + slack) and np.all(a <= d + slack) and np.all(d <= t + slack)
    # Power means are strictly ordered unless Σ is isotropic: E < A < D < T.
    lam = np.linalg.eigvalsh(cov)
    spread = (lam[..., -1] - lam[..., 0]) / lam[..., -1]
    strict = spread > 1e-3
    assert np.all((e < a) & (a < d) & (d < t) | ~strict)


@settings(max_examples=30, deadline=None)
@given(m=hnp.arrays(np.float64, (4, 4), elements=st.floats(-3, 3)))
def test_ordering_holds_for_any_symmetric_matrix(m):
    # Indefinite and singular inputs too: all criteria share the floored eigenvalues.
    got = all_criteria(jnp.asarray(m + m.T))
    e, a, d, t = (float(got[k]) for k in "eadt")
    assert e <= a * (1 + 1e-9) and a <= d * (1 + 1e-9) and d <= t * (1 + 1e-9)


@SETTINGS
@given(cov=spd())
def test_entropy_is_log_det_form(cov):
    l = cov.shape[-1]
    sign, logdet = np.linalg.slogdet(cov)
    assert np.all(sign > 0)
    want = 0.5 * l * (1 + np.log(2 * np.pi)) + 0.5 * logdet
    crit = all_criteria(jnp.asarray(cov))
    got = np.asarray(crit["entropy"])
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10)
    # ... and with SciPy's differential entropy of N(0, Σ).
    scipy_h = batch_apply(lambda c: scipy.stats.multivariate_normal(cov=c).entropy(), cov)
    np.testing.assert_allclose(got, scipy_h, rtol=1e-10, atol=1e-10)
    # D-opt is the geometric mean: H = l/2 (1 + log 2π) + l/2 log D-opt.
    d = np.asarray(crit["d"])
    np.testing.assert_allclose(got, 0.5 * l * (1 + np.log(2 * np.pi) + np.log(d)),
                               rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
@pytest.mark.parametrize("l", [2, 3, 6])
def test_zero_covariance_gives_the_floor(dtype, l):
    zero = jnp.zeros((2, 3, l, l), dtype)
    eps = u.EIGENVALUE_FLOOR
    got = all_criteria(zero)
    for name in "tade":
        assert got[name].dtype == dtype and got[name].shape == (2, 3)
        np.testing.assert_allclose(np.asarray(got[name]), eps, rtol=1e-5)
    h = np.asarray(got["entropy"])
    np.testing.assert_allclose(h, 0.5 * l * (1 + np.log(2 * np.pi)) + 0.5 * l * np.log(eps),
                               rtol=1e-5)


def test_floor_is_a_traceable_keyword():
    zero = jnp.zeros((3, 3))
    got = jax.jit(lambda c, e: u.d_optimality(c, eps=e))(zero, 1e-6)
    np.testing.assert_allclose(np.asarray(got), 1e-6, rtol=1e-9)
    np.testing.assert_allclose(float(u.e_optimality(zero, eps=1e-3)), 1e-3, rtol=1e-12)


@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
@SETTINGS
@given(v=hnp.arrays(np.float64, (2, 4), elements=st.floats(-2, 2)),
       wobble=st.floats(-1e-6, 1e-6))
def test_finite_for_singular_and_indefinite(dtype, v, wobble):
    # Rank ≤ 2 in 4-D, plus a round-off-sized (possibly negative) diagonal perturbation.
    cov = v.T @ v + wobble * np.diag([1.0, -1.0, 1.0, -1.0])
    out = values_and_grads(jnp.asarray(cov, dtype))
    for name, (value, grad) in out.items():
        assert value.dtype == dtype
        assert np.isfinite(np.asarray(value)) and np.all(np.isfinite(np.asarray(grad))), name
    # A rank-deficient Σ has (about) the floor as its smallest eigenvalue.
    tol = abs(wobble) + 10 * np.finfo(dtype).eps * max(1.0, np.linalg.norm(cov))
    floor = u.EIGENVALUE_FLOOR
    assert floor * (1 - 1e-6) <= float(out["e"][0]) <= floor + tol


def test_singular_values_use_floored_eigenvalues():
    v = np.array([3.0, 4.0, 0.0])
    cov = jnp.asarray(np.outer(v, v))  # eigenvalues (0, 0, 25)
    eps = 1e-8
    np.testing.assert_allclose(float(u.t_optimality(cov, eps=eps)), (25 + 2 * eps) / 3)
    np.testing.assert_allclose(float(u.e_optimality(cov, eps=eps)), eps, rtol=1e-6)
    np.testing.assert_allclose(float(u.a_optimality(cov, eps=eps)), 3 / (2 / eps + 1 / 25),
                               rtol=1e-6)
    np.testing.assert_allclose(float(u.d_optimality(cov, eps=eps)), (25 * eps**2) ** (1 / 3),
                               rtol=1e-6)


@SETTINGS
@given(cov=spd(sizes=st.sampled_from([2, 3, 6]), batch_shapes=st.just(())))
def test_gradient_matches_closed_form(cov):
    l = cov.shape[-1]
    inv = np.linalg.inv(cov)
    crit = np_criteria(cov)
    lam, vec = np.linalg.eigh(cov)
    want = {
        "t": np.eye(l) / l,
        "a": crit["a"] ** 2 / l * inv @ inv,
        "d": crit["d"] / l * inv,
        "entropy": 0.5 * inv,
        "e": np.outer(vec[:, 0], vec[:, 0]),  # only for a simple smallest eigenvalue
    }
    if lam[1] - lam[0] < 1e-3 * lam[-1]:
        del want["e"]
    got = values_and_grads(jnp.asarray(cov))
    for name, w in want.items():
        np.testing.assert_allclose(np.asarray(got[name][1]), w, rtol=1e-7,
                                   atol=1e-9 * np.abs(w).max(), err_msg=name)


def test_jit_and_vmap_agree_with_eager():
    rng = np.random.default_rng(0)
    m = rng.normal(size=(5, 3, 3))
    cov = jnp.asarray(m @ np.swapaxes(m, -1, -2) + 0.1 * np.eye(3))
    jitted, vmapped = all_criteria(cov), jax.vmap(all_criteria)(cov)
    for name in NAMES:
        eager = np.asarray(u.criterion(name)(cov))
        np.testing.assert_allclose(np.asarray(jitted[name]), eager, rtol=1e-12)
        np.testing.assert_allclose(np.asarray(vmapped[name]), eager, rtol=1e-12)


def test_criterion_lookup():
    assert set(u.CRITERIA) == set(NAMES)
    assert u.criterion("d") is u.d_optimality
    assert u.criterion("entropy") is u.gaussian_entropy
    for name in NAMES:
        assert u.criterion(name) is u.CRITERIA[name]
    with pytest.raises(ValueError, match="'D-opt'") as info:
        u.criterion("D-opt")
    for name in NAMES:
        assert repr(name) in str(info.value)


# ------------------------------------------------------------------------------------
# Monotonicity under composition (A14, A17)
# ------------------------------------------------------------------------------------


def assert_monotone(sa, sb, ad):
    out = se2.compose_covariance(jnp.asarray(sa), jnp.asarray(sb), jnp.asarray(ad))
    np.testing.assert_allclose(np.asarray(out), sa + ad @ sb @ ad.T, rtol=1e-12,
                               atol=1e-12 * np.abs(out).max())
    before, after = all_criteria(jnp.asarray(sa)), all_criteria(out)
    for name in NAMES:
        # Ad Σ_B Adᵀ is positive definite here, so every criterion strictly increases.
        assert float(after[name]) > float(before[name]), name


@SETTINGS
@given(sa=spd(sizes=st.just(3), batch_shapes=st.just(())),
       sb=spd(sizes=st.just(3), batch_shapes=st.just(())), pose=se2_pose())
def test_monotone_under_se2_composition(sa, sb, pose):
    _, T = pose
    assert_monotone(sa, sb, np.asarray(se2.se2_adjoint(jnp.asarray(T))))


@SETTINGS
@given(sa=spd(sizes=st.just(6), batch_shapes=st.just(())),
       sb=spd(sizes=st.just(6), batch_shapes=st.just(())), T=se3_transform())
def test_monotone_under_se3_composition(sa, sb, T):
    assert_monotone(sa, sb, np.asarray(se2.se3_adjoint(jnp.asarray(T))))


def test_compose_covariance_broadcasts_and_is_symmetric():
    rng = np.random.default_rng(1)
    sa = np.eye(3) * 0.1
    m = rng.normal(size=(4, 3, 3))
    sb = m @ np.swapaxes(m, -1, -2)
    ad = se2.se2_adjoint(se2.se2_from_pose(rng.normal(size=4), rng.normal(size=4),
                                       rng.normal(size=4)))
    out = np.asarray(se2.compose_covariance(sa, sb, ad))
    assert out.shape == (4, 3, 3)
    np.testing.assert_array_equal(out, np.swapaxes(out, -1, -2))


# ------------------------------------------------------------------------------------
# SE(2)
# ------------------------------------------------------------------------------------


@SETTINGS
@given(xi=se2_tangent())
def test_se2_hat_vee_match_eq_a5(xi):
    hat = np.asarray(se2.se2_hat(jnp.asarray(xi)))
    np.testing.assert_array_equal(hat, np_se2_hat(xi))
    np.testing.assert_array_equal(np.asarray(se2.se2_vee(hat)), xi)


@SETTINGS
@given(xi=se2_tangent())
def test_se2_exp_matches_expm(xi):
    got = np.asarray(se2.se2_exp(jnp.asarray(xi)))
    np.testing.assert_allclose(got, scipy.linalg.expm(np_se2_hat(xi)), rtol=0, atol=1e-12)
    got32 = np.asarray(se2.se2_exp(jnp.asarray(xi, jnp.float32)))
    assert got32.dtype == np.float32
    np.testing.assert_allclose(got32, scipy.linalg.expm(np_se2_hat(xi)), rtol=0, atol=5e-6)


@SETTINGS
@given(xi=se2_tangent())
def test_se2_log_inverts_exp(xi):
    assume(abs(xi[2]) < np.pi - 1e-6)
    back = np.asarray(se2.se2_log(se2.se2_exp(jnp.asarray(xi))))
    np.testing.assert_allclose(back, xi, rtol=0, atol=1e-10)


@SETTINGS
@given(pose=se2_pose())
def test_se2_exp_inverts_log_and_pose_helpers(pose):
    (x, y, th), T = pose
    np.testing.assert_allclose(np.asarray(se2.se2_from_pose(x, y, th)), T, atol=1e-15)
    back = np.asarray(se2.se2_to_pose(jnp.asarray(T)))
    np.testing.assert_allclose(back[:2], [x, y], atol=1e-15)
    assert abs(np.angle(np.exp(1j * (back[2] - th)))) < 1e-12
    np.testing.assert_allclose(np.asarray(se2.se2_exp(se2.se2_log(jnp.asarray(T)))), T,
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.asarray(se2.se2_inverse(jnp.asarray(T))), np.linalg.inv(T),
                               rtol=0, atol=1e-12)


@SETTINGS
@given(pose=se2_pose(), xi=se2_tangent())
def test_se2_adjoint_identity(pose, xi):
    _, T = pose
    ad = np.asarray(se2.se2_adjoint(jnp.asarray(T)))
    np.testing.assert_allclose(ad, np_se2_adjoint(T), atol=1e-15)  # Eq. A15
    lhs = scipy.linalg.expm(np_se2_hat(ad @ xi))  # exp(Ad_T ξ)
    rhs = T @ scipy.linalg.expm(np_se2_hat(xi)) @ np.linalg.inv(T)  # T exp(ξ) T⁻¹ (A8)
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(ad), 1.0, atol=1e-12)


def shape_of(fn, *args):
    return jax.eval_shape(fn, *args).shape


def test_se2_batched_shapes():
    xi = jax.ShapeDtypeStruct((4, 5, 3), jnp.float32)
    T = jax.ShapeDtypeStruct((4, 5, 3, 3), jnp.float32)
    assert shape_of(se2.se2_hat, xi) == (4, 5, 3, 3)
    assert shape_of(se2.se2_exp, xi) == (4, 5, 3, 3)
    assert shape_of(se2.se2_log, T) == (4, 5, 3)
    assert shape_of(se2.se2_adjoint, T) == (4, 5, 3, 3)
    assert shape_of(se2.se2_inverse, T) == (4, 5, 3, 3)
    assert shape_of(se2.se2_to_pose, T) == (4, 5, 3)
    assert shape_of(lambda t: se2.se2_from_pose(t[0, :, 0], 0.0, t[:, :1, 1]), xi) == (4, 5, 3, 3)
    cov = jax.ShapeDtypeStruct((4, 5, 3, 3), jnp.float32)
    assert shape_of(se2.relative_covariance, cov, T) == (4, 5, 3, 3)
    assert shape_of(se2.se2_pose_covariance_to_left, cov, xi) == (4, 5, 3, 3)


def test_se2_exp_log_differentiable_at_zero_angle():
    # d exp(ξ^)/dξ at 0 is the generator of each coordinate.
    jac_exp = jax.jit(jax.jacfwd(se2.se2_exp))
    jac = np.asarray(jac_exp(jnp.zeros(3)))
    generators = np.stack([np_se2_hat(e) for e in np.eye(3)], -1)
    np.testing.assert_allclose(jac, generators, atol=1e-15)
    jac_log = np.asarray(jax.jit(jax.jacrev(lambda x: se2.se2_log(se2.se2_exp(x))))(jnp.zeros(3)))
    np.testing.assert_allclose(jac_log, np.eye(3), atol=1e-12)
    near = np.asarray(jac_exp(jnp.array([0.3, -0.2, 1e-9])))
    at = np.asarray(jac_exp(jnp.array([0.3, -0.2, 0.0])))
    np.testing.assert_allclose(near, at, atol=1e-8)


# ------------------------------------------------------------------------------------
# SE(3)
# ------------------------------------------------------------------------------------


@SETTINGS
@given(a=hnp.arrays(np.float64, 3, elements=st.floats(-3, 3)),
       b=hnp.arrays(np.float64, 3, elements=st.floats(-3, 3)))
def test_so3_hat_is_cross_product(a, b):
    hat = np.asarray(se2.so3_hat(jnp.asarray(a)))
    np.testing.assert_allclose(hat @ b, np.cross(a, b), atol=1e-12)
    np.testing.assert_array_equal(np.asarray(se2.so3_vee(hat)), a)


@SETTINGS
@given(xi=se3_tangent())
def test_se3_hat_vee_match_eq_a6(xi):
    hat = np.asarray(se2.se3_hat(jnp.asarray(xi)))
    np.testing.assert_array_equal(hat, np_se3_hat(xi))
    np.testing.assert_array_equal(np.asarray(se2.se3_vee(hat)), xi)


@SETTINGS
@given(xi=se3_tangent())
def test_se3_exp_matches_expm(xi):
    want = scipy.linalg.expm(np_se3_hat(xi))
    got = np.asarray(se2.se3_exp(jnp.asarray(xi)))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(se2.so3_exp(jnp.asarray(xi[3:]))), want[:3, :3],
                               rtol=0, atol=1e-12)
    got32 = np.asarray(se2.se3_exp(jnp.asarray(xi, jnp.float32)))
    assert got32.dtype == np.float32
    np.testing.assert_allclose(got32, want, rtol=0, atol=1e-5)


@SETTINGS
@given(T=se3_transform(), xi=se3_tangent())
def test_se3_adjoint_identity(T, xi):
    ad = np.asarray(se2.se3_adjoint(jnp.asarray(T)))
    np.testing.assert_allclose(ad, np_se3_adjoint(T), atol=1e-14)  # Eq. A16
    lhs = scipy.linalg.expm(np_se3_hat(ad @ xi))  # exp(Ad_T ξ)
    rhs = T @ scipy.linalg.expm(np_se3_hat(xi)) @ np.linalg.inv(T)  # T exp(ξ) T⁻¹ (A8)
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-8)
    np.testing.assert_allclose(np.linalg.det(ad), 1.0, atol=1e-10)
    np.testing.assert_allclose(np.asarray(se2.se3_inverse(jnp.asarray(T))), np.linalg.inv(T),
                               rtol=0, atol=1e-12)


def test_se3_exp_differentiable_at_zero_angle():
    jac_exp = jax.jit(jax.jacfwd(se2.se3_exp))
    jac = np.asarray(jac_exp(jnp.zeros(6)))
    generators = np.stack([np_se3_hat(e) for e in np.eye(6)], -1)
    np.testing.assert_allclose(jac, generators, atol=1e-15)
    g = jax.jit(jax.grad(lambda x: jnp.sum(se2.se3_exp(x) ** 2)))(jnp.zeros(6))
    assert np.all(np.isfinite(np.asarray(g)))
    rho = np.array([0.5, -1.0, 2.0])
    near = np.asarray(jac_exp(jnp.asarray(np.r_[rho, 1e-9, -2e-9, 1e-9])))
    at = np.asarray(jac_exp(jnp.asarray(np.r_[rho, 0.0, 0.0, 0.0])))
    np.testing.assert_allclose(near, at, atol=1e-7)


def test_se3_batched_shapes():
    xi = jax.ShapeDtypeStruct((2, 7, 6), jnp.float32)
    T = jax.ShapeDtypeStruct((2, 7, 4, 4), jnp.float32)
    assert shape_of(se2.se3_hat, xi) == (2, 7, 4, 4)
    assert shape_of(se2.se3_exp, xi) == (2, 7, 4, 4)
    assert shape_of(se2.se3_adjoint, T) == (2, 7, 6, 6)
    assert shape_of(se2.se3_inverse, T) == (2, 7, 4, 4)
    cov = jax.ShapeDtypeStruct((7, 6, 6), jnp.float32)
    assert shape_of(se2.relative_covariance, cov, T) == (2, 7, 6, 6)


# ------------------------------------------------------------------------------------
# Referencing a covariance to another pose (Appendix A)
# ------------------------------------------------------------------------------------


@SETTINGS
@given(cov=spd(sizes=st.just(3), batch_shapes=st.just(())), pose=se2_pose())
def test_se2_referencing_keeps_d_opt(cov, pose):
    _, P = pose
    rel = np.asarray(se2.relative_covariance(jnp.asarray(cov), jnp.asarray(P)))
    ad_inv = np.linalg.inv(np_se2_adjoint(P))  # Ad_{P⁻¹} = Ad_P⁻¹
    np.testing.assert_allclose(rel, ad_inv @ cov @ ad_inv.T, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(float(u.d_optimality(rel)), float(u.d_optimality(cov)),
                               rtol=1e-9)
    np.testing.assert_allclose(float(u.gaussian_entropy(rel)),
                               float(u.gaussian_entropy(cov)), rtol=1e-9, atol=1e-9)


@SETTINGS
@given(cov=spd(sizes=st.just(6), batch_shapes=st.just(())), P=se3_transform())
def test_se3_referencing_keeps_d_opt(cov, P):
    rel = np.asarray(se2.relative_covariance(jnp.asarray(cov), jnp.asarray(P)))
    ad_inv = np.linalg.inv(np_se3_adjoint(P))
    np.testing.assert_allclose(rel, ad_inv @ cov @ ad_inv.T, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(float(u.d_optimality(rel)), float(u.d_optimality(cov)),
                               rtol=1e-8)


@settings(max_examples=30, deadline=None)
@given(pose=se2_pose(), ref=se2_pose(), xi=se2_tangent())
def test_relative_covariance_follows_the_perturbation(pose, ref, xi):
    # A left perturbation d of T̄ becomes Ad_{P⁻¹} d for the relative pose P⁻¹ T̄ (exact),
    # which is the map that relative_covariance applies to Σ.
    (_, Tbar), (_, P) = pose, ref
    d = 0.1 * xi
    T = scipy.linalg.expm(np_se2_hat(d)) @ Tbar
    rel = np.linalg.inv(P) @ T
    rel_bar = np.linalg.inv(P) @ Tbar
    d_rel = np.asarray(se2.se2_log(jnp.asarray(rel @ np.linalg.inv(rel_bar))))
    outer = np.asarray(se2.relative_covariance(jnp.asarray(np.outer(d, d)), jnp.asarray(P)))
    np.testing.assert_allclose(outer, np.outer(d_rel, d_rel), atol=1e-9)


def test_relative_covariance_rejects_bad_shapes():
    with pytest.raises(ValueError, match="SE\\(2\\)"):
        se2.relative_covariance(jnp.eye(3), jnp.eye(4))
    with pytest.raises(ValueError, match="got cov"):
        se2.relative_covariance(jnp.eye(6), jnp.eye(3))


@settings(max_examples=30, deadline=None)
@given(mean=se2_pose(), cov=spd(sizes=st.just(3), batch_shapes=st.just(())))
def test_pose_covariance_to_left(mean, cov):
    (x, y, th), Tbar = mean
    # First order: a pose-coordinate residual δ maps to d = log(T Tbar⁻¹) ≈ M δ.
    M = np.array([[1.0, 0.0, y], [0.0, 1.0, -x], [0.0, 0.0, 1.0]])
    for delta in 1e-6 * np.eye(3):
        T = np.asarray(se2.se2_from_pose(x + delta[0], y + delta[1], th + delta[2]))
        d = np.asarray(se2.se2_log(jnp.asarray(T @ np.linalg.inv(Tbar))))
        np.testing.assert_allclose(d, M @ delta, rtol=0, atol=1e-10)
    left = np.asarray(se2.se2_pose_covariance_to_left(jnp.asarray(cov),
                                                    jnp.asarray([x, y, th])))
    np.testing.assert_allclose(left, M @ cov @ M.T, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(float(u.d_optimality(left)), float(u.d_optimality(cov)),
                               rtol=1e-9)
