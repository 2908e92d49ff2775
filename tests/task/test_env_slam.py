"""The environment with the particle filter on: info, R_aug (Eq. 12), auto-reset, compile-once."""

import math

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.task import ActiveSLAMEnv


@pytest.fixture(scope="module")
def aug_env():
    env = ActiveSLAMEnv(slam=True, reward="aug", coverage=False).auto_reset()
    return env, env.make_params("env1")


def test_info_reports_the_filter_and_rewards_follow_eq12(aug_env):
    env, params = aug_env
    obs, state = env.reset(jax.random.key(0), params)
    step = jax.jit(env.step)
    for t, action in enumerate([0, 0, 1, 0, 2, 0]):
        obs, state, reward, terminated, truncated, info = step(jax.random.key(t), state, action, params)
        info = info.step
        sigma = np.asarray(info.sigma)
        assert sigma.shape == (3, 3)
        np.testing.assert_allclose(sigma, sigma.T, atol=1e-9)
        assert np.linalg.eigvalsh(sigma).min() >= -1e-9
        d_opt = float(info.criteria["d_opt"])
        np.testing.assert_allclose(d_opt, np.exp(np.log(np.maximum(np.linalg.eigvalsh(sigma), 1e-12)).mean()), rtol=1e-3)
        assert float(info.criteria["e_opt"]) <= float(info.criteria["a_opt"]) <= d_opt * (1 + 1e-5) <= float(info.criteria["t_opt"]) * (1 + 1e-4)
        extrinsic = 1.0 if action == 0 else -0.05
        assert float(info.extrinsic_reward) == pytest.approx(extrinsic)
        assert float(reward) == pytest.approx(extrinsic + math.tanh(params.reward.eta / d_opt), rel=1e-5)
        assert 0 < float(info.n_eff) <= 5 + 1e-4
        np.testing.assert_allclose(info.slam_pose[:2], info.pose[:2], atol=0.3)


def test_collision_gets_no_uncertainty_bonus_and_resets_the_filter(aug_env):
    env, params = aug_env
    obs, state = env.reset(jax.random.key(0), params)
    state = state.replace(pose=jnp.asarray([0.0, -0.45, -math.pi / 2]))
    obs, state, reward, terminated, truncated, info = jax.jit(env.step)(jax.random.key(1), state, 0, params)
    assert bool(terminated) and float(reward) == -100.0
    # Auto-reset: a new episode with a fresh filter at the start pose.
    np.testing.assert_allclose(state.slam.particles, np.broadcast_to(params.map.start_pose, (5, 3)), atol=1e-6)
    assert int(state.slam.step) == 0 and int(state.slam.n_resamples) == 0
    fresh_obs, fresh = env.reset(jax.random.key(5), params)
    # The reset maps hold the first scan only: as many mapped cells as a fresh filter's.
    mapped = lambda f: int((np.asarray(f.counts)[..., 1] > 0).sum())  # noqa: E731
    assert abs(mapped(state.slam) - mapped(fresh.slam)) < 0.1 * mapped(fresh.slam)


def test_criterion_choice_changes_the_reward():
    env = ActiveSLAMEnv(slam=True, reward="aug", criterion="entropy", coverage=False)
    params = env.make_params("env1", eta=1e-4)
    obs, state = env.reset(jax.random.key(0), params)
    obs, state, reward, _, _, info = env.step(jax.random.key(1), state, 0, params)
    h = float(info.criteria["entropy"])
    assert h < 0  # this filter's Σ: a negative entropy, hence R_aug's f = exp(H) > 0
    assert float(reward) == pytest.approx(1.0 + math.tanh(1e-4 / math.exp(h)), rel=1e-5)


def test_vmapped_slam_step_compiles_once():
    env = ActiveSLAMEnv(slam=True, coverage=False).auto_reset()
    params = env.make_params("env1")
    n = 4
    _, states = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(jax.random.key(0), n), params)

    @jax.jit
    @chex.assert_max_traces(n=1)
    def step(key, states, actions):
        return jax.vmap(env.step, in_axes=(0, 0, 0, None))(jax.random.split(key, n), states, actions, params)

    for t in range(3):
        out = step(jax.random.key(t), states, jnp.zeros(n, jnp.int32))
        states = out[1]
    assert np.isfinite(np.asarray(out[5].step.criteria["d_opt"])).all()


def test_bad_reward_configs_raise():
    with pytest.raises(ValueError, match="slam=True"):
        ActiveSLAMEnv(reward="aug")
    with pytest.raises(ValueError, match="criterion"):
        ActiveSLAMEnv(slam=True, reward="aug", criterion="x")
    with pytest.raises(ValueError, match="reward"):
        ActiveSLAMEnv(reward="intrinsic")


def test_gymnasium_adapter_takes_slam_and_aug_reward():
    import gymnasium

    import activeslam  # noqa: F401  (registers the id)

    env = gymnasium.make("activeslam/ActiveSLAM-v0", map="env1", slam=True, reward="aug", criterion="d", coverage=False)
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(0)
    assert np.asarray(info["sigma"]).shape == (3, 3)
    assert reward == pytest.approx(float(info["extrinsic_reward"]) + math.tanh(0.01 / float(info["d_opt"])), rel=1e-5)
    env.close()


@pytest.mark.parametrize("kw, words", [
    (dict(eta=-1.0), "eta must be >= 0"),
    (dict(eta=float("inf")), "eta must be finite"),
    (dict(lidar_noise_std=-0.1), "lidar_noise_std must be >= 0"),
    (dict(max_steps=0), "max_steps must be > 0"),
    (dict(odom_noise=[0.05, 0.01, 0.05, float("nan"), 0.0]), "odom_noise must be finite"),
    (dict(resample_threshold=2.0), "resample_threshold must be <= 1"),
    (dict(lidar_min_range=11.0), "must be below lidar_max_range"),
])
def test_bad_constants_are_refused_where_they_enter(kw, words):
    with pytest.raises(ValueError, match=words.replace("(", r"\(")):
        ActiveSLAMEnv().make_params("env1", **kw)
    import gymnasium

    from activeslam import ENV_ID

    with pytest.raises(ValueError, match=words.replace("(", r"\(")):
        gymnasium.make(ENV_ID, map="env1", **kw)
