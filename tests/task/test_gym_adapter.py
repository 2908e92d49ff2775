"""The Gymnasium adapter: API conformance, map sources, seeding, episode ends, compile-once, render."""

import json

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from PIL import Image

import activeslam.task.gym_adapter  # noqa: F401  (registers activeslam/ActiveSLAM-v0)
from activeslam.task.gym_adapter import ENV_ID, ActiveSLAMGymEnv
from activeslam.world.builtin import builtin_map
from activeslam.world.generator import generate_maze
from activeslam.world.io import save_ros_map
from activeslam.world.maps import MapError

INFO_KEYS = {"pose", "odom_pose", "odom_delta", "coverage", "collision", "success", "extrinsic_reward", "time"}


def rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, *_ = env.step(a)
        out.append(obs)
    return np.stack(out)


def wrappers_of(env):
    names = []
    while isinstance(env, gymnasium.Wrapper):
        names.append(type(env).__name__)
        env = env.env
    return names


def test_registration_is_idempotent_and_adds_no_time_limit():
    activeslam._register_gymnasium()  # again: no "overriding" warning (warnings are errors)
    spec = gymnasium.spec(ENV_ID)
    assert spec.max_episode_steps is None
    assert spec.entry_point == "activeslam.task.gym_adapter:ActiveSLAMGymEnv"


def test_check_env_passes():
    env = gymnasium.make(ENV_ID, map="env1", render_mode="rgb_array")
    check_env(env.unwrapped)


def test_make_a_builtin_with_overrides():
    env = gymnasium.make(ENV_ID, map="env3", start_pose=(0.0, 0.0, 1.0), lidar_noise_std=0.0, max_steps=123)
    assert isinstance(env.unwrapped, ActiveSLAMGymEnv)
    u = env.unwrapped
    assert u.grid.name == "env3" and u.grid.start_pose == (0.0, 0.0, 1.0)
    assert float(u.params.lidar_noise_std) == 0.0 and int(u.params.max_steps) == 123
    assert env.observation_space == gymnasium.spaces.Box(0.1, 10.0, (100,), np.float32)
    assert env.action_space == gymnasium.spaces.Discrete(3)
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == (100,) and obs in env.observation_space
    np.testing.assert_allclose(info["pose"], [0.0, 0.0, 1.0])


def test_ros_yaml_map_gives_the_same_world_as_the_builtin(tmp_path):
    path = save_ros_map(builtin_map("env2"), tmp_path / "env2.yaml")
    from_file = gymnasium.make(ENV_ID, map=str(path))
    builtin = gymnasium.make(ENV_ID, map="env2")
    assert from_file.unwrapped.grid.source == str(path)
    actions = [0, 0, 1, 0, 2, 0]
    np.testing.assert_array_equal(rollout(from_file, 7, actions), rollout(builtin, 7, actions))


def test_json_wall_file_and_config_overrides(tmp_path):
    # A 4 m square room (walls 0.15 m thick centred on x, y = +-2), started at its centre.
    walls = [
        {"type": "box", "x0": -2, "y0": -2, "x1": 2, "y1": -2},
        {"type": "box", "x0": 2, "y0": -2, "x1": 2, "y1": 2},
        {"type": "box", "x0": 2, "y0": 2, "x1": -2, "y1": 2},
        {"type": "box", "x0": -2, "y0": 2, "x1": -2, "y1": -2},
    ]
    path = tmp_path / "room.json"
    path.write_text(json.dumps({"walls": walls, "start_pose": [0, 0, 0]}))
    env = gymnasium.make(ENV_ID, map=str(path), n_beams=101, lidar_noise_std=0.0)
    assert env.observation_space.shape == (101,)
    obs, _ = env.reset(seed=0)
    # Beams 0, 50, 100 look right, ahead and left: the inner wall faces are 1.925 m away.
    np.testing.assert_allclose(obs[[0, 50, 100]], 1.925, atol=0.06)
    # The diagonal beams (+-45 degrees, indices 25 and 75) reach the room's corners.
    np.testing.assert_allclose(obs[[25, 75]], 1.925 * np.sqrt(2), atol=0.1)


def test_a_grid_map_from_the_generator():
    maze = generate_maze(seed=3, size_m=(6.0, 6.0))
    env = gymnasium.make(ENV_ID, map=maze, start_pose=maze.start_pose[:2] + (0.5,))
    _, info = env.reset(seed=0)
    assert env.unwrapped.grid.name == maze.name
    np.testing.assert_allclose(info["pose"], maze.start_pose[:2] + (0.5,), atol=1e-6)
    with pytest.raises(TypeError, match="GridMap"):
        gymnasium.make(ENV_ID, map=maze, resolution=0.1)


def test_image_map_needs_its_resolution(tmp_path):
    grid = builtin_map("env1")
    png = tmp_path / "env1.png"
    Image.fromarray(np.where(np.flipud(grid.occupancy), 0, 255).astype(np.uint8)).save(png)
    with pytest.raises(MapError, match="resolution"):
        gymnasium.make(ENV_ID, map=str(png))
    env = gymnasium.make(ENV_ID, map=str(png), resolution=0.05, map_options={"origin": grid.origin})
    np.testing.assert_array_equal(env.unwrapped.grid.occupancy, grid.occupancy)


def test_bad_map_files_raise_map_error(tmp_path):
    bad = tmp_path / "broken.yaml"
    bad.write_text("image: [not, a, name\n")
    with pytest.raises(MapError, match="broken.yaml"):
        gymnasium.make(ENV_ID, map=str(bad))
    with pytest.raises(MapError, match="not found"):
        gymnasium.make(ENV_ID, map=str(tmp_path / "missing.json"))
    with pytest.raises(MapError, match="built-in"):
        gymnasium.make(ENV_ID, map="env9")


def test_unknown_keyword_is_a_type_error_listing_valid_names():
    with pytest.raises(TypeError, match="lidar_noise") as e:
        gymnasium.make(ENV_ID, map="env1", lidar_nosie_std=0.1)
    message = str(e.value)
    assert "lidar_nosie_std" in message
    for name in ("lidar_noise_std", "max_steps", "n_beams", "coverage", "start_pose", "render_mode"):
        assert name in message


def test_same_seed_same_episode_other_seed_another():
    actions = [0, 1, 0, 0, 2, 0, 1, 1]
    a = rollout(gymnasium.make(ENV_ID, map="env1"), 3, actions)
    b = rollout(gymnasium.make(ENV_ID, map="env1"), 3, actions)
    c = rollout(gymnasium.make(ENV_ID, map="env1"), 4, actions)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)  # the lidar noise differs


def test_step_returns_numpy_and_the_info_keys():
    env = gymnasium.make(ENV_ID, map="env1")
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(0)
    assert isinstance(obs, np.ndarray) and obs.dtype == np.float32 and obs.flags.writeable
    assert type(reward) is float and reward == 1.0
    assert type(terminated) is bool and type(truncated) is bool
    assert set(info) >= INFO_KEYS
    assert isinstance(info["pose"], np.ndarray) and info["pose"].shape == (3,)
    np.testing.assert_allclose(info["pose"], [0.3, 0.0, 0.0], atol=1e-5)  # 1 s at 0.3 m/s
    assert type(info["coverage"]) is float and 0.0 < info["coverage"] < 1.0
    assert type(info["collision"]) is bool and info["collision"] is False
    assert type(info["time"]) is int and info["time"] == 1
    assert info["odom_delta"].shape == (3,)
    _, reward, *_ = env.step(1)
    assert reward == pytest.approx(-0.05)


def test_collision_terminates_with_reward_minus_100():
    # Facing the wall 0.68 m to the left of env1's start: the second step hits it.
    env = gymnasium.make(ENV_ID, map="env1", start_pose=(0.0, 0.0, np.pi / 2))
    env.reset(seed=0)
    results = [env.step(0) for _ in range(2)]
    (_, r1, term1, _, _), (_, r2, term2, trunc2, info2) = results
    assert (r1, term1) == (1.0, False)
    assert r2 == -100.0 and term2 is True and trunc2 is False and info2["collision"] is True
    # The robot stops at the first substep (3 cm of the 1 s decision) inside the 0.2 m radius.
    clearance = env.unwrapped.grid.distance_at(*info2["pose"][:2])
    assert 0.2 - 0.03 - 1e-3 < clearance < 0.2


def test_truncation_at_500_steps_counted_once():
    env = gymnasium.make(ENV_ID, map="env1", coverage=False)
    assert "TimeLimit" not in wrappers_of(env) and env.spec.max_episode_steps is None
    env.reset(seed=0)
    # Circling left (radius 0.17 m) at the start never comes near a wall.
    for t in range(1, 501):
        _, reward, terminated, truncated, info = env.step(1)
        assert not terminated and info["time"] == t
        assert truncated == (t == 500), t
    env = gymnasium.make(ENV_ID, map="env1", coverage=False, max_steps=20)
    env.reset(seed=0)
    ends = [env.step(1)[3] for _ in range(20)]
    assert ends == [False] * 19 + [True]
    with pytest.raises(gymnasium.error.ResetNeeded, match="truncated: the step limit"):
        env.step(1)


def test_step_compiles_once():
    env = gymnasium.make(ENV_ID, map="env1").unwrapped
    env.reset(seed=0)
    env.step(0)
    before = env.trace_counts
    assert before["reset"] >= 1 and before["step"] >= 1
    for a in [0, np.int64(1), np.int32(2), np.array(0), 1]:
        env.step(a)
    env.reset(seed=5)
    env.step(2)
    # A second instance of the same configuration reuses the compiled functions too.
    other = gymnasium.make(ENV_ID, map="env1", lidar_noise_std=0.05).unwrapped
    other.reset(seed=1)
    other.step(0)
    assert env.trace_counts == before


def test_bad_actions_and_order():
    env = gymnasium.make(ENV_ID, map="env1", disable_env_checker=True).unwrapped
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(0)
    env.reset(seed=0)
    for bad in (3, -1, 0.5):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"start": 1})


def test_render_shows_the_robot_at_its_pose_and_its_path():
    env = gymnasium.make(ENV_ID, map="env1", render_mode="rgb_array", render_size_px=600)
    env.reset(seed=0)
    for a in [0, 0, 0, 1, 1, 1, 1, 0, 0]:
        *_, info = env.step(a)
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3 and max(img.shape) == 600
    x, y, theta = info["pose"]
    assert y > 0.1  # the turns took it off the start line: a y flip would show
    xmin, xmax, ymin, ymax = env.unwrapped.grid.extent
    h, w = img.shape[:2]

    def pixel(px, py):
        return img[int((ymax - py) / (ymax - ymin) * h), int((px - xmin) / (xmax - xmin) * w)].astype(int)

    behind = pixel(x - 0.1 * np.cos(theta), y - 0.1 * np.sin(theta))
    assert behind[0] > 150 and behind[1] < 80 and behind[2] < 80  # red
    start = pixel(0.0, 0.0)  # the path from the start is drawn blue
    assert start[2] > 150 and start[0] < 100


def test_render_without_a_mode_warns_and_returns_none():
    env = gymnasium.make(ENV_ID, map="env1", disable_env_checker=True).unwrapped
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_steps_after_the_episode_ended_are_refused_until_reset():
    env = gymnasium.make(ENV_ID, map="env1", disable_env_checker=True).unwrapped
    env.reset(seed=0)
    for _ in range(200):  # straight ahead: env1's walls stop the robot well before 200 s
        _, _, terminated, truncated, _ = env.step(0)
        if terminated or truncated:
            break
    assert terminated and not truncated
    pose = np.asarray(env.state.pose).copy()
    with pytest.raises(gymnasium.error.ResetNeeded, match="terminated: a collision"):
        env.step(0)
    np.testing.assert_array_equal(np.asarray(env.state.pose), pose)  # the robot did not move into the wall
    env.reset(seed=1)
    env.step(1)
