"""Resampling, N_eff, the posterior, the in-place map copies and one compile under vmap."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from activeslam.slam import (
    SLAMConfig,
    SLAMParams,
    effective_sample_size,
    filter_step,
    normalised_weights,
    pose_mean_and_covariance,
    reset_filter,
    slot_sources,
    systematic_resample,
)
from activeslam.slam.filter import copy_particle_maps


def test_effective_sample_size_bounds():
    assert float(effective_sample_size(jnp.full(5, 0.2))) == pytest.approx(5.0)
    assert float(effective_sample_size(jnp.asarray([1.0, 0, 0, 0, 0]))) == pytest.approx(1.0)
    assert float(effective_sample_size(jnp.asarray([0.5, 0.5, 0, 0]))) == pytest.approx(2.0)


def test_normalised_weights_apply_the_gain():
    lw = jnp.asarray([0.0, -15.0, -30.0])
    w = np.asarray(normalised_weights(lw, 1.0 / 15.0))
    e = np.exp(np.array([0.0, -1.0, -2.0]))
    np.testing.assert_allclose(w, e / e.sum(), rtol=1e-6)


def test_systematic_resampling_is_unbiased():
    w = jnp.asarray([0.5, 0.27, 0.13, 0.07, 0.03])
    keys = jax.random.split(jax.random.key(0), 20000)
    idx = np.asarray(jax.vmap(systematic_resample, in_axes=(0, None))(keys, w))
    counts = np.stack([(idx == j).sum(1) for j in range(5)], 1)  # [draws, 5]
    # Every draw takes particle j floor(n w_j) or ceil(n w_j) times ...
    nw = 5 * np.asarray(w)
    assert np.all(counts >= np.floor(nw) - 1e-9) and np.all(counts <= np.ceil(nw) + 1e-9)
    assert np.all(counts.sum(1) == 5)
    # ... and n w_j times on average (standard error <= 0.5 / sqrt(20000)).
    np.testing.assert_allclose(counts.mean(0), nw, atol=0.02)
    # Indices come out sorted.
    assert np.all(np.diff(idx, axis=1) >= 0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(0, 5), min_size=6, max_size=6))
def test_slot_sources_keep_survivors_and_the_multiset(drawn):
    idx = jnp.asarray(sorted(drawn), jnp.int32)
    src = np.asarray(slot_sources(idx))
    assert sorted(src.tolist()) == sorted(drawn)
    for p in set(drawn):
        assert src[p] == p  # a drawn particle keeps its own slot (and map)
    # Sources are survivors, so copying in any order is safe.
    assert all(s in set(drawn) for s in src)


def test_posterior_is_eq_13_14_with_a_circular_mean():
    particles = jnp.asarray([[1.0, 2.0, np.pi - 0.1], [1.2, 1.8, -np.pi + 0.1], [0.8, 2.1, np.pi - 0.05]])
    w = jnp.asarray([0.5, 0.3, 0.2])
    mu, sigma = pose_mean_and_covariance(particles, w)
    mu, sigma = np.asarray(mu, np.float64), np.asarray(sigma, np.float64)
    p, wn = np.asarray(particles, np.float64), np.asarray(w, np.float64)
    theta = np.arctan2((wn * np.sin(p[:, 2])).sum(), (wn * np.cos(p[:, 2])).sum())
    assert abs(abs(theta) - np.pi) < 0.1 and np.cos(mu[2] - theta) > 1 - 1e-6
    r = p - np.concatenate([(wn[:, None] * p[:, :2]).sum(0), [theta]])
    r[:, 2] = (r[:, 2] + np.pi) % (2 * np.pi) - np.pi
    expected = np.einsum("p,pi,pj->ij", wn, r, r)
    np.testing.assert_allclose(sigma, expected, atol=1e-6)
    # Wrapped residuals: the heading variance is that of +-0.1 rad, not of +-pi.
    assert sigma[2, 2] < 0.02


def _gather_reference(maps, src):
    return tuple(np.asarray(m)[np.arange(m.shape[0])[:, None], np.asarray(src)] for m in maps)


def test_map_copies_match_a_gather_under_vmap_and_nesting():
    rng = np.random.default_rng(0)
    a = jnp.asarray(rng.normal(size=(4, 5, 6, 7, 2)), jnp.float32)
    b = jnp.asarray(rng.normal(size=(4, 5, 3)), jnp.float32)
    src = jnp.asarray([[0, 1, 2, 3, 4], [0, 0, 2, 3, 3], [1, 1, 1, 3, 4], [4, 1, 2, 4, 4]], jnp.int32)
    got = jax.jit(jax.vmap(copy_particle_maps))((a, b), src)
    for g, r in zip(got, _gather_reference((a, b), src)):
        np.testing.assert_array_equal(np.asarray(g), r)
    # Unbatched, and two nested vmaps (envs x seeds).
    one = copy_particle_maps((a[1], b[1]), src[1])
    np.testing.assert_array_equal(np.asarray(one[0]), np.asarray(a[1])[np.asarray(src[1])])
    nested = jax.vmap(jax.vmap(copy_particle_maps))((a.reshape(2, 2, 5, 6, 7, 2), b.reshape(2, 2, 5, 3)), src.reshape(2, 2, 5))
    np.testing.assert_array_equal(np.asarray(nested[0]).reshape(a.shape), _gather_reference((a,), src)[0])
    # Maps batched, sources shared.
    shared = jax.vmap(copy_particle_maps, in_axes=(0, None))((a, b), src[1])
    np.testing.assert_array_equal(np.asarray(shared[1]), np.asarray(b)[:, np.asarray(src[1])])


def test_vmapped_filter_step_compiles_once_and_matches_single_envs(env1_scan):
    _, pose, ranges, angles = env1_scan
    config = SLAMConfig(map_shape=(120, 120), matcher_iters=6, n_free_samples=4)
    params = SLAMParams()
    origin = jnp.asarray([-2.7, -3.1])
    n = 3
    states = jax.vmap(lambda k: reset_filter(k, config, params, pose, origin, ranges, angles))(
        jax.random.split(jax.random.key(0), n)
    )

    @jax.jit
    @chex.assert_max_traces(n=1)
    def step(keys, states, deltas, scans):
        return jax.vmap(filter_step, in_axes=(0, 0, 0, 0, None, None, None))(keys, states, deltas, scans, angles, params, config)

    rng = np.random.default_rng(0)
    for t in range(3):
        keys = jax.random.split(jax.random.key(t + 1), n)
        deltas = jnp.asarray(rng.normal(0, 0.02, (n, 3)), jnp.float32)
        scans = jnp.broadcast_to(ranges, (n, ranges.shape[0]))
        new_states, info = step(keys, states, deltas, scans)
        assert info.sigma.shape == (n, 3, 3) and info.mu.shape == (n, 3)
        for value in (info.n_eff, info.resampled, *(info.criteria[k] for k in ("d_opt", "t_opt", "a_opt", "e_opt", "entropy"))):
            assert value.shape == (n,)
        # Each environment of the batch computes what it would alone.
        single_state, single_info = jax.jit(filter_step, static_argnames="config")(
            keys[1], jax.tree.map(lambda x: x[1], states), deltas[1], scans[1], angles, params, config
        )
        np.testing.assert_allclose(np.asarray(info.mu[1]), np.asarray(single_info.mu), atol=1e-4)
        np.testing.assert_allclose(np.asarray(new_states.counts[1]), np.asarray(single_state.counts), atol=1e-4)
        states = new_states
    assert int(states.step[0]) == 3
    chex.clear_trace_counter()


def test_reset_where_resets_only_the_done_environments(env1_scan):
    from activeslam.slam import reset_where

    _, pose, ranges, angles = env1_scan
    config = SLAMConfig(map_shape=(120, 120), matcher_iters=4, n_free_samples=4)
    params = SLAMParams()
    origin = jnp.asarray([-2.7, -3.1])
    keys = jax.random.split(jax.random.key(0), 3)
    states = jax.vmap(lambda k: reset_filter(k, config, params, pose, origin, ranges, angles))(keys)
    step = jax.vmap(filter_step, in_axes=(0, 0, None, None, None, None, None))
    states, _ = jax.jit(step, static_argnums=6)(keys, states, jnp.asarray([0.1, 0.0, 0.05]), ranges, angles, params, config)
    done = jnp.asarray([False, True, False])
    fresh_pose = pose + jnp.asarray([0.2, 0.1, 0.0])
    reset = jax.jit(jax.vmap(reset_where, in_axes=(0, 0, 0, None, None, None, None, None)), static_argnums=7)
    out = reset(keys, done, states, fresh_pose, ranges, angles, params, config)
    # Untouched environments keep their state exactly.
    for e in (0, 2):
        for a, b in zip(jax.tree.leaves(jax.tree.map(lambda x: x[e], out)), jax.tree.leaves(jax.tree.map(lambda x: x[e], states))):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # The done one equals a fresh reset_filter at the new pose.
    ref = reset_filter(keys[1], config, params, fresh_pose, origin, ranges, angles)
    np.testing.assert_allclose(np.asarray(out.counts[1]), np.asarray(ref.counts), atol=1e-4)
    np.testing.assert_allclose(np.asarray(out.match[1]), np.asarray(ref.match), atol=1e-4)
    np.testing.assert_allclose(np.asarray(out.particles[1]), np.broadcast_to(np.asarray(fresh_pose), (5, 3)), atol=1e-6)
    assert int(out.step[1]) == 0 and int(out.step[0]) == 1
