"""The batched Gymnasium ``VectorEnv`` (the vector entry point) against ``SyncVectorEnv`` over
the single env, with the same seeds: same observations, rewards and done flags, autoreset
included; and the README's Gymnasium line as written."""

import gymnasium
import numpy as np
import pytest

import activeslam  # noqa: F401  (registers the id)
from activeslam import ENV_ID

N, STEPS = 4, 40


def actions(seed):
    # Envs 0-1 turn on the spot (they reach the 12-decision limit), envs 2-3 mostly drive
    # forward (they collide): both kinds of episode end, and autoreset, happen within the run.
    rng = np.random.default_rng(seed)
    turning = rng.choice([1, 2], size=(STEPS, 2))
    driving = rng.choice(3, size=(STEPS, 2), p=[0.8, 0.1, 0.1])
    return np.concatenate([turning, driving], axis=1)


def run(envs, seed):
    obs, _ = envs.reset(seed=seed)
    out = [(obs, None, None, None)]
    for a in actions(seed):
        obs, reward, terminated, truncated, _ = envs.step(a)
        out.append((obs, np.asarray(reward, float), np.asarray(terminated), np.asarray(truncated)))
    return out


def test_vector_entry_point_matches_sync_vector_env():
    kw = dict(map="env2", max_steps=12)
    batched = gymnasium.make_vec(ENV_ID, num_envs=N, vectorization_mode="vector_entry_point", **kw)
    assert batched.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    sync = gymnasium.vector.SyncVectorEnv([lambda: gymnasium.make(ENV_ID, **kw) for _ in range(N)])
    a, b = run(batched, 7), run(sync, 7)
    ends = 0
    for (oa, ra, ta, ua), (ob, rb, tb, ub) in zip(a, b):
        np.testing.assert_allclose(oa, ob, atol=1e-5)
        if ra is not None:
            np.testing.assert_array_equal(ra, rb)
            np.testing.assert_array_equal(ta, tb)
            np.testing.assert_array_equal(ua, ub)
            ends += int(ta.sum() + ua.sum())
    assert ends >= N  # episodes ended (collisions and truncations), so autoreset was exercised
    assert any(t is not None and t.any() for _, _, t, _ in a) and any(u is not None and u.any() for *_, u in a)
    # Another seed, other episodes.
    c = run(batched, 8)
    assert not np.allclose(a[-1][0], c[-1][0])


def test_vector_env_refuses_bad_input():
    envs = gymnasium.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(gymnasium.error.ResetNeeded):
        envs.step(np.zeros(2, int))
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="2 integers in"):
        envs.step(np.array([0, 3]))
    with pytest.raises(ValueError, match="num_envs"):
        gymnasium.make_vec(ENV_ID, num_envs=0, vectorization_mode="vector_entry_point")


def test_the_readme_gymnasium_line_runs_as_written():
    readme = (__import__("pathlib").Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    line = 'gymnasium.make("activeslam:activeslam/ActiveSLAM-v0", map="env1", slam=True, reward="aug")'
    assert line in readme
    env = eval(line, {"gymnasium": gymnasium})  # noqa: S307 - the README's own text
    obs, _ = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(0)
    assert obs.shape == (100,) and "d_opt" in info and reward > 1.0  # R_F + tanh(eta / D-opt) > 0
