"""The gymnax-style environment: API, rewards, coverage, compile-once, determinism."""

import math

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.autoreset import AutoResetWrapper
from activeslam.task import ActiveSLAMEnv
from activeslam.world.builtin import builtin_map
from activeslam.world.env import EnvConfig
from activeslam.world.maps import stack_maps
from activeslam.world.numpy_reference import NumpyWorld

# Waypoints of a clockwise tour of env1's loop (corridor centre lines), back to the start.
ENV1_TOUR = [(3.89, -0.04), (3.89, -3.83), (0.27, -3.83), (0.27, -7.66), (-3.7, -7.66), (-3.7, -0.04), (0.0, -0.04)]


def waypoint_action(pose, target):
    heading = math.atan2(target[1] - pose[1], target[0] - pose[0])
    err = (heading - pose[2] + math.pi) % (2 * math.pi) - math.pi
    if abs(err) < 0.15:
        return 0
    return 1 if err > 0 else 2


def drive_tour(env, params, waypoints, seed=0, max_steps=500):
    step = jax.jit(env.step)
    obs, state = jax.jit(env.reset)(jax.random.key(seed), params)
    key = jax.random.key(seed + 1)
    coverages, rewards = [float(state.coverage)], []
    k = 0
    for _ in range(max_steps):
        pose = np.asarray(state.pose)
        while k < len(waypoints) and math.dist(pose[:2], waypoints[k]) < 0.25:
            k += 1
        if k == len(waypoints):
            break
        key, sub = jax.random.split(key)
        obs, state, reward, terminated, truncated, info = step(sub, state, waypoint_action(pose, waypoints[k]), params)
        coverages.append(float(info.coverage))
        rewards.append(float(reward))
        assert not bool(terminated), f"collided at {np.asarray(state.pose)}"
    return np.asarray(coverages), np.asarray(rewards), k


def test_scripted_tour_of_env1_covers_it():
    env = ActiveSLAMEnv()
    params = env.make_params("env1")
    cov, rewards, reached = drive_tour(env, params, ENV1_TOUR)
    assert reached == len(ENV1_TOUR)
    assert np.all(np.diff(cov) >= 0)  # coverage never decreases
    assert cov[0] < 0.5 and cov[-1] > 0.95, (cov[0], cov[-1])
    assert set(np.unique(rewards).astype(np.float32)) <= {np.float32(1.0), np.float32(-0.05)}


def test_reward_and_collision_termination():
    env = ActiveSLAMEnv(coverage=False)
    params = env.make_params("env1")
    obs, state = env.reset(jax.random.key(0), params)
    # Face the corridor wall (y = -0.83 face at about -0.755) from 0.4 m away and drive.
    state = state.replace(pose=jnp.asarray([0.0, -0.35, -math.pi / 2]))
    total, terminated = 0.0, False
    for t in range(5):
        obs, state, reward, terminated, truncated, info = env.step(jax.random.key(t), state, 0, params)
        total += float(reward)
        if terminated:
            break
    assert bool(terminated) and bool(info.collision)
    assert float(reward) == -100.0 and not bool(truncated)
    # Stopped at the first substep (0.03 m apart) inside the clearance, not in the wall.
    x, y, _ = np.asarray(info.pose)
    assert 0.2 - 0.03 - 1e-3 < builtin_map("env1").distance_at(x, y) < 0.2


def test_truncation_at_500_decisions_and_spins_reward():
    env = ActiveSLAMEnv(coverage=False)
    params = env.make_params("env1")
    obs, state = env.reset(jax.random.key(0), params)
    step = jax.jit(env.step)
    for t in range(500):
        obs, state, reward, terminated, truncated, info = step(jax.random.key(t), state, 1, params)
        assert float(reward) == pytest.approx(-0.05)
        assert not bool(terminated)
        assert bool(truncated) == (t == 499)


def test_observation_is_the_lidar():
    env = ActiveSLAMEnv(coverage=False)
    params = env.make_params("env1")
    obs, state = env.reset(jax.random.key(0), params)
    assert obs.shape == (100,) and obs.dtype == jnp.float32
    o = np.asarray(obs)
    assert o.min() >= 0.1 and o.max() <= 10.0
    np.testing.assert_allclose(o * 100, np.round(o * 100), atol=1e-3)  # 0.01 m rounding
    noiseless = env.make_params("env1", lidar_noise_std=0.0)
    o0, _ = env.reset(jax.random.key(0), noiseless)
    assert np.abs(o - np.asarray(o0)).max() <= 0.06  # 0.01 m noise, 6 sigma


def test_noise_statistics_match_parameter():
    env = ActiveSLAMEnv(coverage=False)
    p0 = env.make_params("env1", lidar_noise_std=0.0, lidar_range_resolution=1e-6)
    p1 = env.make_params("env1", lidar_noise_std=0.05, lidar_range_resolution=1e-6)
    keys = jax.random.split(jax.random.key(0), 200)
    o0, _ = jax.vmap(env.reset, in_axes=(0, None))(keys, p0)
    o1, _ = jax.vmap(env.reset, in_axes=(0, None))(keys, p1)
    hit = np.asarray(o0) < 9.5
    diff = (np.asarray(o1) - np.asarray(o0))[hit]
    assert abs(diff.std() - 0.05) < 0.003 and abs(diff.mean()) < 0.003


def test_odometry_noise_grows_with_motion():
    env = ActiveSLAMEnv(coverage=False)
    params = env.make_params("env1")
    obs, state = env.reset(jax.random.key(0), params)
    keys = jax.random.split(jax.random.key(1), 1000)
    _, _, _, _, _, info = jax.vmap(env.step, in_axes=(0, None, None, None))(keys, state, 0, params)
    delta = np.asarray(info.odom_delta)
    # Forward 0.3 m: sigma_trans = 0.05 * 0.3, sigma_rot = 0.02 * 0.3 (sensors.py defaults).
    assert abs(delta[:, 0].mean() - 0.3) < 1e-3
    assert abs(delta[:, 0].std() - 0.015) < 0.0015
    assert abs(delta[:, 2].std() - 0.006) < 0.0006


def test_vmapped_step_compiles_once_and_is_deterministic():
    env = AutoResetWrapper(ActiveSLAMEnv(coverage=False))
    params = env.make_params("env1")

    @jax.jit
    @chex.assert_max_traces(n=1)
    def rollout(key, states, actions):
        keys = jax.random.split(key, actions.shape[0])
        return jax.vmap(env.step, in_axes=(0, 0, 0, None))(keys, states, actions, params)

    n = 64
    _, states = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(jax.random.key(0), n), params)
    outs = []
    for t in range(3):
        actions = jax.random.randint(jax.random.key(t), (n,), 0, 3)
        out = rollout(jax.random.key(10 + t), states, actions)
        outs.append(out)
        states = out[1]
    again = rollout(jax.random.key(10), jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(jax.random.key(0), n), params)[1], jax.random.randint(jax.random.key(0), (n,), 0, 3))
    chex.assert_trees_all_equal(again[0], outs[0][0])


def test_autoreset_returns_new_episode_and_keeps_final_obs():
    env = AutoResetWrapper(ActiveSLAMEnv(coverage=True))
    params = env.make_params("env1")
    obs, state = env.reset(jax.random.key(0), params)
    state = state.replace(pose=jnp.asarray([0.0, -0.5, -math.pi / 2]))
    obs, state, reward, terminated, truncated, info = env.step(jax.random.key(1), state, 0, params)
    assert bool(terminated)
    np.testing.assert_allclose(state.pose, params.map.start_pose)
    assert int(state.time) == 0
    assert float(state.coverage) < 0.5
    assert not np.allclose(info.final_obs, obs)


def test_each_env_can_hold_its_own_map():
    from activeslam.world.generator import generate_maze

    grids = [builtin_map("env1"), builtin_map("env2"), generate_maze(5)]
    env = ActiveSLAMEnv()
    params = env.make_params(stack_maps(grids))
    keys = jax.random.split(jax.random.key(0), 3)
    obs, states = jax.vmap(env.reset)(keys, params)
    for k, g in enumerate(grids):
        single = env.make_params(g)
        o, s = env.reset(keys[k], single)
        np.testing.assert_allclose(obs[k], o, atol=1e-5)
        np.testing.assert_allclose(states.coverage[k], s.coverage, atol=1e-6)


def test_matches_numpy_world_side_by_side():
    grid = builtin_map("env2")
    env = ActiveSLAMEnv(coverage=False)
    params = env.make_params(grid, lidar_noise_std=0.0)
    ref = NumpyWorld(grid, noise_std=0.0)
    obs, state = env.reset(jax.random.key(0), params)
    np.testing.assert_allclose(obs, ref.reset(), atol=0.0101)
    step = jax.jit(env.step)
    rng = np.random.default_rng(0)
    agree = []
    for t in range(60):
        a = int(rng.integers(3)) if t % 4 else 0
        obs, state, reward, terminated, truncated, info = step(jax.random.key(t), state, a, params)
        o_ref, r_ref, term_ref, _ = ref.step(a)
        np.testing.assert_allclose(np.asarray(state.pose), ref.pose, atol=1e-4)
        assert float(reward) == pytest.approx(r_ref) and bool(terminated) == term_ref
        agree.append(np.abs(np.asarray(obs) - o_ref) <= 0.0101)
        if term_ref:
            break
    agree = np.asarray(agree)
    # The ray caster's fixed budget may cut a beam grazing env2's diagonal wall short
    # (a scan can lose 2 of 100): per scan >= 95 %, over the drive the 99.5 %.
    assert agree.mean(1).min() >= 0.95 and agree.mean() >= 0.995, (agree.mean(1).min(), agree.mean())


def test_bad_config_and_params_raise():
    with pytest.raises(ValueError):
        EnvConfig(n_beams=1)
    with pytest.raises(TypeError, match="unknown environment parameter"):
        ActiveSLAMEnv().make_params("env1", lidar_nosie_std=0.1)


def test_random_start_is_free_and_varied():
    env = ActiveSLAMEnv(random_start=True, coverage=False)
    params = env.make_params("env3")
    obs, states = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(jax.random.key(0), 64), params)
    grid = builtin_map("env3")
    poses = np.asarray(states.pose)
    assert len(np.unique(poses[:, 0].round(2))) > 30
    for x, y, _ in poses:
        assert grid.distance_at(x, y) >= 0.3 - 0.01
        i, j = grid.world_to_cell(x, y)
        assert grid.reachable()[i, j]
