"""gmapping's motion model: the noise formula and the sample statistics."""

import jax
import jax.numpy as jnp
import numpy as np

from activeslam.se2 import compose
from activeslam.slam.motion import draw_from_motion, motion_noise_std
from activeslam.slam.types import SLAMParams


def test_noise_std_is_gmappings_formula():
    p = SLAMParams(srr=0.1, srt=0.2, str=0.3, stt=0.4)
    dx, dy, dt = 0.5, -0.2, 0.3
    std = np.asarray(motion_noise_std(jnp.asarray([dx, dy, dt]), p))
    sxy = 0.3 * 0.1
    expected = [0.1 * 0.5 + 0.3 * 0.3 + sxy * 0.2, 0.1 * 0.2 + 0.3 * 0.3 + sxy * 0.5, 0.4 * 0.3 + 0.2 * np.hypot(dx, dy)]
    np.testing.assert_allclose(std, expected, rtol=1e-6)


def test_no_motion_draws_no_noise():
    poses = jnp.asarray([[1.0, 2.0, 0.5], [-1.0, 0.0, 3.0]])
    out = draw_from_motion(jax.random.key(0), poses, jnp.zeros(3), SLAMParams())
    np.testing.assert_allclose(np.asarray(out), np.asarray(poses), atol=1e-6)


def test_samples_have_the_model_mean_and_spread():
    params = SLAMParams()
    delta = jnp.asarray([0.3, 0.02, 0.1])
    start = jnp.asarray([1.0, -2.0, 0.7])
    n = 20000
    out = np.asarray(draw_from_motion(jax.random.key(1), jnp.broadcast_to(start, (n, 3)), delta, params))
    # Back into the start frame: the increments must be delta + N(0, std^2) per component.
    c, s = np.cos(0.7), np.sin(0.7)
    d = out[:, :2] - np.asarray(start[:2])
    local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], out[:, 2] - 0.7], -1)
    std = np.asarray(motion_noise_std(delta, params))
    np.testing.assert_allclose(local.mean(0), np.asarray(delta), atol=4 * std.max() / np.sqrt(n))
    np.testing.assert_allclose(local.std(0), std, rtol=0.03)
    # The noise-free draw is the composition of the increment onto the pose.
    exact = np.asarray(compose(start, delta))
    assert np.linalg.norm(np.median(out, 0) - exact) < 0.01
