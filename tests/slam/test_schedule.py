"""gmapping's update schedule: when the filter updates, what Σ does between and at updates,
and the batched update (the due filters of a batch, in passes) against single filters."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.policies.heuristic import reactive_action
from activeslam.slam import SLAMConfig, SLAMParams, filter_step, reset_filter
from activeslam.slam.offline import run_filter_scan
from activeslam.task import ActiveSLAMEnv
from activeslam.uncertainty import EIGENVALUE_FLOOR
from activeslam.world import WorldEnv
from activeslam.world.maps import GridMap

N_SEEDS, N_STEPS = 64, 20


def _corridor() -> GridMap:
    h, w = 48, 600  # 2.4 m x 30 m
    occ = np.zeros((h, w), bool)
    occ[:3], occ[-3:], occ[:, :3], occ[:, -3:] = True, True, True, True
    return GridMap(occ, 0.05, (0.0, 0.0), start_pose=(1.0, 1.2, 0.0), name="corridor")


@pytest.fixture(scope="module")
def straight_drives():
    """64 seeds driving 20 decisions (6 m) straight down a corridor: scans and odometry."""
    return corridor_drives(N_SEEDS, N_STEPS)


def corridor_drives(n_seeds: int, n_steps: int):
    """(env, params, ranges [n_seeds, n_steps + 1, beams], odometry [n_seeds, n_steps, 3]) of
    ``n_seeds`` seeds driving ``n_steps`` decisions straight down ``_corridor()``."""
    env = WorldEnv(coverage=False)
    params = env.make_params(_corridor())

    def drive(key):
        obs, state = env.reset(key, params)

        def body(state, k):
            obs, state, info = env.step(k, state, 0, params)
            return state, (obs, info.odom_delta)

        _, (scans, deltas) = jax.lax.scan(body, state, jax.random.split(key, n_steps))
        return jnp.concatenate([obs[None], scans]), deltas

    ranges, deltas = jax.jit(jax.vmap(drive))(jax.random.split(jax.random.key(0), n_seeds))
    return env, params, ranges, deltas


def _run(straight_drives, slam_params):
    env, params, ranges, deltas = straight_drives
    config = SLAMConfig(map_shape=(64, 624), matcher_iters=8, n_free_samples=8)
    origin = jnp.asarray([-0.4, -0.4])
    run = jax.jit(jax.vmap(
        lambda k, u, r: run_filter_scan(k, params.map.start_pose, origin, u, r, env.beam_angles, slam_params, config=config)))
    _, trace = run(jax.random.split(jax.random.key(5), N_SEEDS), deltas, ranges)
    return {k: np.asarray(v) for k, v in trace.items()}


def test_without_matching_d_opt_grows_along_a_straight_drive(straight_drives):
    # linear/angular update beyond the drive: the motion model alone (Appendix A, A14).
    trace = _run(straight_drives, SLAMParams(linear_update=1e3, angular_update=1e3))
    assert not trace["updated"].any()
    mean_d = trace["d_opt"].mean(0)  # decision k is index k - 1
    for k in range(2, N_STEPS + 1):
        assert mean_d[k - 1] > mean_d[k // 2 - 1], (k, mean_d[k - 1], mean_d[k // 2 - 1])
    # The along-corridor variance grows about linearly with travel (σ ∝ srr · distance per step).
    sxx = trace["sigma"][:, :, 0, 0].mean(0)
    assert sxx[-1] > 5 * sxx[3]


def test_updates_fire_where_the_travelled_distance_reaches_linear_update(straight_drives):
    _, _, _, deltas = straight_drives
    trace = _run(straight_drives, SLAMParams())
    # A NumPy reference of gmapping's schedule: accumulate |(dx, dy)| and |dθ|, update at
    # >= 1 m or >= 0.5 rad, reset both at an update.
    d = np.asarray(deltas, np.float64)
    expected = np.zeros(d.shape[:2], bool)
    for s in range(d.shape[0]):
        lin = ang = 0.0
        for t in range(d.shape[1]):
            lin += np.hypot(d[s, t, 0], d[s, t, 1])
            ang += abs(d[s, t, 2])
            if lin >= 1.0 or ang >= 0.5:
                expected[s, t], lin, ang = True, 0.0, 0.0
    np.testing.assert_array_equal(trace["updated"], expected)
    # 0.3 m a decision: every fourth decision is an update.
    assert expected[:, 3::4].all() and expected.sum() == N_SEEDS * (N_STEPS // 4)
    # Σ grows between updates and shrinks at them (the matcher fixes y and θ in the corridor).
    log_d = np.log(trace["d_opt"])
    at_update = log_d[:, 7::4] - log_d[:, 6::4]  # update steps against the step before
    assert np.mean(at_update < 0) >= 0.9
    between = log_d[:, 10::4] - log_d[:, 7:19:4]  # from an update to the step before the next
    assert np.mean(between > 0) >= 0.9 and np.mean(between) > 1.0


def test_zero_thresholds_update_every_step_and_temporal_update_counts_steps(straight_drives):
    trace = _run(straight_drives, SLAMParams(linear_update=0.0, angular_update=0.0))
    assert trace["updated"].all()
    trace = _run(straight_drives, SLAMParams(linear_update=1e3, angular_update=1e3, temporal_update=3.0))
    np.testing.assert_array_equal(trace["updated"][0], (np.arange(1, N_STEPS + 1) % 3) == 0)


@pytest.mark.parametrize("map_name", ["env1", "env2", "env3"])
def test_d_opt_is_never_at_the_eigenvalue_floor_after_the_first_update(map_name):
    env = ActiveSLAMEnv(slam=True, coverage=False, slam_matcher_iters=8, slam_free_samples=8)
    params = env.make_params(map_name)
    n, steps = 4, 150

    @jax.jit
    def rollout(key):
        obs, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(key, n), params)

        def body(carry, k):
            obs, state = carry
            obs, state, _, term, _, info = jax.vmap(env.step, in_axes=(0, 0, 0, None))(
                jax.random.split(k, n), state, jax.vmap(reactive_action)(obs), params)
            return (obs, state), (info.criteria["d_opt"], state.slam.n_updates, term)

        _, out = jax.lax.scan(body, (obs, state), jax.random.split(key, steps))
        return out

    d_opt, n_updates, term = (np.asarray(a) for a in rollout(jax.random.key(3)))
    alive = np.cumsum(term, 0) - term == 0  # up to an episode's end (a collision)
    assert alive.mean() > 0.8
    after = (n_updates >= 1) & alive
    assert after.sum() > 0.9 * alive.sum()
    # D-opt is the geometric mean of the eigenvalues: at the floor when Σ vanishes. (Σ may
    # still be rank-deficient where the weights rest on two or three particles.)
    assert np.all(d_opt[after] > 10 * EIGENVALUE_FLOOR), d_opt[after].min()
    assert np.all(d_opt[alive & ~after] > 0)


def test_a_batch_with_some_filters_due_equals_each_filter_alone(env1_scan):
    _, pose, ranges, angles = env1_scan
    # 5 filters in passes of 2 (3 passes): filters 0, 2, 3 are due, 1 and 4 are not.
    config = SLAMConfig(map_shape=(120, 120), matcher_iters=6, n_free_samples=4, update_capacity=0.4)
    params = SLAMParams()
    origin = jnp.asarray([-2.7, -3.1])
    n = 5
    states = jax.vmap(lambda k: reset_filter(k, config, params, pose, origin, ranges, angles))(
        jax.random.split(jax.random.key(0), n))
    states = states.replace(travel=jnp.asarray([0.95, 0.1, 0.99, 0.97, 0.0], jnp.float32))
    step = jax.jit(chex.assert_max_traces(n=1)(
        lambda k, s, d, r: jax.vmap(filter_step, in_axes=(0, 0, 0, 0, None, None, None))(k, s, d, r, angles, params, config)))
    single = jax.jit(filter_step, static_argnames="config")
    rng = np.random.default_rng(0)
    for t in range(3):
        keys = jax.random.split(jax.random.key(t + 1), n)
        deltas = jnp.asarray(rng.normal(0, 0.02, (n, 3)) + [0.15, 0.0, 0.0], jnp.float32)
        scans = jnp.broadcast_to(ranges, (n, ranges.shape[0]))
        new, info = step(keys, states, deltas, scans)
        if t == 0:
            np.testing.assert_array_equal(np.asarray(info.updated), [True, False, True, True, False])
        for e in range(n):
            alone, alone_info = single(keys[e], jax.tree.map(lambda x: x[e], states), deltas[e], scans[e], angles, params,
                                       config)
            assert bool(info.updated[e]) == bool(alone_info.updated)
            np.testing.assert_allclose(np.asarray(new.particles[e]), np.asarray(alone.particles), atol=1e-4)
            np.testing.assert_allclose(np.asarray(new.log_weights[e]), np.asarray(alone.log_weights), rtol=1e-4, atol=1e-2)
            np.testing.assert_allclose(np.asarray(new.counts[e]), np.asarray(alone.counts), atol=1e-3)
            np.testing.assert_allclose(np.asarray(info.sigma[e]), np.asarray(alone_info.sigma), atol=1e-6)
            if not alone_info.updated:  # a filter not due: maps and weights untouched
                np.testing.assert_array_equal(np.asarray(new.counts[e]), np.asarray(states.counts[e]))
                np.testing.assert_array_equal(np.asarray(new.log_weights[e]), np.asarray(states.log_weights[e]))
        states = new
    chex.clear_trace_counter()


def test_update_passes_are_a_fraction_of_the_batch_capped_at_max_update_lanes():
    # The default: a quarter of the batch, at most 2 filters a pass.
    assert [SLAMConfig().update_lanes(b) for b in (1, 2, 5, 8, 16, 256)] == [1, 1, 2, 2, 2, 2]
    # No cap: the quarter of the batch, rounded up.
    uncapped = SLAMConfig(max_update_lanes=None)
    assert [uncapped.update_lanes(b) for b in (1, 5, 16, 256)] == [1, 2, 4, 64]
    assert SLAMConfig(update_capacity=1.0, max_update_lanes=3).update_lanes(16) == 3
    with pytest.raises(ValueError, match="max_update_lanes"):
        SLAMConfig(max_update_lanes=0)
