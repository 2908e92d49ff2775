"""The pose variance along a featureless corridor grows (no scan fixes it)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.slam import SLAMConfig, SLAMParams
from activeslam.slam.offline import run_filter_scan
from activeslam.world import WorldEnv
from activeslam.world.maps import GridMap

N_SEEDS, N_STEPS = 16, 20


@pytest.fixture(scope="module")
def corridor_runs():
    """A 2.4 m x 30 m corridor driven straight ahead for 20 decisions (6 m), 16 seeds."""
    h, w = 48, 600
    occ = np.zeros((h, w), bool)
    occ[:3], occ[-3:], occ[:, :3], occ[:, -3:] = True, True, True, True
    corridor = GridMap(occ, 0.05, (0.0, 0.0), start_pose=(1.0, 1.2, 0.0), name="corridor")
    env = WorldEnv(coverage=False)
    params = env.make_params(corridor)

    def drive(key):
        obs, state = env.reset(key, params)

        def body(state, k):
            obs, state, *_, info = env.step(k, state, 0, params)
            return state, (obs, info.odom_delta)

        _, (scans, deltas) = jax.lax.scan(body, state, jax.random.split(key, N_STEPS))
        return jnp.concatenate([obs[None], scans]), deltas

    ranges, deltas = jax.jit(jax.vmap(drive))(jax.random.split(jax.random.key(0), N_SEEDS))
    config = SLAMConfig(map_shape=(64, 624))
    origin = jnp.asarray([-0.4, -0.4])
    run = jax.jit(
        jax.vmap(lambda k, u, r: run_filter_scan(k, params.map.start_pose, origin, u, r, env.beam_angles, SLAMParams(), config=config))
    )
    _, trace = run(jax.random.split(jax.random.key(5), N_SEEDS), deltas, ranges)
    mu, sigma, n_eff, resampled, d_opt = (trace[k] for k in ("mu", "sigma", "n_eff", "resampled", "d_opt"))
    return np.asarray(sigma), np.asarray(d_opt), np.asarray(resampled)


def test_the_along_corridor_variance_grows(corridor_runs):
    sigma, d_opt, resampled = corridor_runs
    early, late = slice(0, 5), slice(10, 15)
    # The variance along the corridor (x) builds up: nothing in the scans fixes it.
    assert np.mean(sigma[:, late, 0, 0]) > 2.0 * np.mean(sigma[:, early, 0, 0])
    # D-opt's growth between updates and its drop at them: test_schedule.py (64 seeds).
