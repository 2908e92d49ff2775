"""The policies (:mod:`activeslam.policies`): the registry, the shared signature under jit and
vmap, the random and reactive policies, TOED's arithmetic against references, the belief
grid against the true map, and a frontier-planner exploration of env1 with the filter on.

References: brute-force NumPy window sums, :func:`activeslam.uncertainty.d_optimality` of
explicitly built covariances, :func:`~activeslam.policies.heuristic.reactive_action`, and
the true map of env1 (``params.map``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from activeslam.agents.rollout import policy_rollout
from activeslam.evaluation import step_record
from activeslam.policies import planning, toed
from activeslam.policies.base import POLICY_NAMES, make_policy
from activeslam.policies.frontier import TargetRule
from activeslam.policies.heuristic import reactive_action
from activeslam.task.env import ActiveSLAMEnv, TaskConfig
from activeslam.uncertainty import d_optimality
from activeslam.world.io import load_map

N_ENVS = 3
compiles: dict[str, int] = {}  # name -> compiled programs of its jitted, vmapped act (see `acted`)


@pytest.fixture(scope="module")
def env1():
    """(env, params, obs f32[3, n_beams], filter states [3]) after 3 resets on env1."""
    env = ActiveSLAMEnv(TaskConfig(slam=True))
    params = env.make_params("env1")
    keys = jax.random.split(jax.random.key(0), N_ENVS)
    obs, state = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(keys, params)
    return env, params, obs.astype(jnp.float32), state.slam


def batched_init(policy, n=N_ENVS):
    return jax.vmap(lambda _: policy.init())(jnp.arange(n))


# ----------------------------------------------------------------------------- registry
def test_unknown_policy_names_raise_listing_the_valid_ones():
    with pytest.raises(ValueError, match="unknown policy 'greedy'") as err:
        make_policy("greedy")
    for name in POLICY_NAMES:
        assert name in str(err.value)
    assert "\n" not in str(err.value)


def test_a_planner_name_with_a_schedule_plans_every_k_decisions(env1):
    from activeslam.policies.base import parse_policy_name

    _, _, obs, filt = env1
    assert parse_policy_name("toed@1") == ("toed", 1) and parse_policy_name("heuristic") == ("heuristic", None)
    f0 = jax.tree.map(lambda x: x[0], filt)
    for name, k in (("frontier@1", 1), ("toed@8", 8), ("frontier", 4)):
        p = make_policy(name)
        assert p.name == name and p.needs_filter
        state = p.init()
        assert int(state["next"]) == 0  # the first decision plans, and the next plan is due in k
        _, state = jax.jit(p.act)(state, obs[0], f0, jax.random.key(0))
        assert int(state["next"]) == k - 1, name
    # Its own planning config keeps its other constants; the schedule replaces replan_every.
    mine = planning.PlanningConfig(window=7, replan_every=4)
    p = make_policy("frontier@2", planning_config=mine)
    assert p.name == "frontier@2"
    for bad in ("heuristic@2", "random@1", "toed@0", "toed@", "toed@x", "frontier@-1", "toed@1.5", "greedy@2"):
        with pytest.raises(ValueError, match="unknown policy") as err:
            make_policy(bad)
        assert "@K" in str(err.value) and "\n" not in str(err.value)


def test_the_registry_builds_every_name():
    assert POLICY_NAMES == ("random", "heuristic", "frontier", "toed")
    for name in POLICY_NAMES:
        p = make_policy(name)
        assert p.name == name and p.description
        assert p.needs_filter == (name in ("frontier", "toed"))


@pytest.fixture(scope="module")
def acted(env1):
    """name -> (policy, memory [3], keys [3], actions i32[3], memory [3]) of one jitted,
    vmapped decision at the 3 resets (computed once per policy)."""
    _, _, obs, filt = env1
    cache = {}
    compiles.clear()

    def get(name):
        if name not in cache:
            p = make_policy(name)
            states = batched_init(p)
            keys = jax.random.split(jax.random.key(1), N_ENVS)
            fn = jax.jit(jax.vmap(p.act))
            actions, new_states = fn(states, obs, filt, keys)
            # A second decision from the memory the first left: same shapes, no new compile.
            fn(new_states, obs, filt, jax.random.split(jax.random.key(2), N_ENVS))
            compiles[name] = fn._cache_size()
            cache[name] = (p, states, keys, actions, new_states)
        return cache[name]

    return get


@pytest.mark.parametrize("name", POLICY_NAMES)
def test_act_jit_compiles_and_vmaps_over_three_filter_states(acted, name):
    p, states, keys, actions, new_states = acted(name)
    assert actions.shape == (N_ENVS,) and actions.dtype == jnp.int32
    assert set(np.asarray(actions).tolist()) <= {0, 1, 2}
    # The memory keeps its structure, shapes and dtypes.
    assert jax.tree.structure(new_states) == jax.tree.structure(states)
    for a, b in zip(jax.tree.leaves(new_states), jax.tree.leaves(states)):
        assert a.shape == b.shape and a.dtype == b.dtype


# Compiling a planner's act once more costs several seconds on a CPU: run with -m slow.
@pytest.mark.parametrize("name", ["random", "heuristic", pytest.param("frontier", marks=pytest.mark.slow),
                                  pytest.param("toed", marks=pytest.mark.slow)])
def test_the_vmapped_act_equals_the_unbatched_one(env1, acted, name):
    _, _, obs, filt = env1
    p, _, keys, actions, new_states = acted(name)
    for i in range(N_ENVS):
        a_i, s_i = jax.jit(p.act)(p.init(), obs[i], jax.tree.map(lambda x: x[i], filt), keys[i])
        assert int(a_i) == int(actions[i])
        for x, y in zip(jax.tree.leaves(s_i), jax.tree.leaves(new_states)):
            np.testing.assert_array_equal(x, y[i])


@pytest.mark.parametrize("name", ["random", "heuristic"])
def test_the_lidar_policies_run_without_a_filter(name):
    p = make_policy(name)
    a, s = jax.jit(p.act)(p.init(), jnp.full(100, 5.0), None, jax.random.key(0))
    assert a.dtype == jnp.int32 and s == ()


def test_random_actions_are_uniform():
    p = make_policy("random")
    keys = jax.random.split(jax.random.key(42), 3000)
    obs = jnp.ones((3000, 100))
    actions, _ = jax.jit(jax.vmap(p.act, in_axes=(None, 0, None, 0)))((), obs, None, keys)
    freq = np.bincount(np.asarray(actions), minlength=3) / 3000
    assert freq.shape == (3,)
    assert np.all((freq >= 0.30) & (freq <= 0.37)), freq


def test_heuristic_policy_is_reactive_action(env1):
    _, _, env_obs, _ = env1
    rng = np.random.default_rng(0)
    scans = rng.uniform(0.1, 5.0, (300, 100)).astype(np.float32)
    scans[:100, 40:60] = rng.uniform(0.2, 1.2, (100, 20))  # obstacles ahead: turns
    scans = jnp.concatenate([jnp.asarray(scans), env_obs])
    for kwargs in ({}, {"front_clearance": 0.5, "front_width": 0.2}):
        p = make_policy("heuristic", **kwargs)
        got, _ = jax.vmap(p.act, in_axes=(None, 0, None, None))((), scans, None, jax.random.key(0))
        want = jax.vmap(lambda s: reactive_action(s, **kwargs))(scans)
        np.testing.assert_array_equal(got, want)
        assert len(set(np.asarray(got).tolist())) == 3  # all three actions occur


@pytest.fixture(scope="module")
def reset_plans(env1):
    """(path costs from the robot f32[3, h, w], frontier cells bool[3, h, w], beliefs [3])
    of the best particles' planning grids at the 3 resets."""
    _, _, _, filt = env1
    cfg = planning.PlanningConfig()

    @jax.jit
    def plan(f):
        b = planning.belief(f, 0.05, cfg)
        from_robot = planning.path_distance(planning.nearest_traversable(b), b.cost)
        return from_robot, planning.frontier_cells(b), b

    from_robot, frontier, beliefs = jax.vmap(plan)(filt)
    return np.asarray(from_robot), np.asarray(frontier), beliefs


def test_the_frontier_target_at_reset_is_the_nearest_frontier(acted, reset_plans):
    rule = TargetRule()
    *_, states = acted("frontier")
    from_robot, frontier, _ = reset_plans
    for i in range(N_ENVS):
        t = np.asarray(states["target"][i])
        assert bool(states["has"][i]) and frontier[i, t[0], t[1]]
        candidates = frontier[i] & (from_robot[i] > rule.reach)
        assert from_robot[i, t[0], t[1]] == from_robot[i][candidates].min()
        assert int(states["left"][i]) == int(rule.timeout_per_cell * from_robot[i, t[0], t[1]]) + rule.timeout_base
        assert np.all(np.asarray(states["banned"][i]) == -1000)  # nothing timed out yet


def test_the_toed_target_at_reset_is_a_candidate(acted, reset_plans):
    rule, weights = TargetRule(), toed.ToedWeights()
    *_, states = acted("toed")
    from_robot, frontier, _ = reset_plans
    for i in range(N_ENVS):
        t = np.asarray(states["target"][i])
        length = from_robot[i, t[0], t[1]]
        assert bool(states["has"][i]) and np.isfinite(length) and length > rule.reach
        # A frontier, or a revisit at least revisit_min (m) away; the memory says which.
        assert frontier[i, t[0], t[1]] or length * 0.1 >= weights.revisit_min
        assert bool(states["frontier"][i]) == bool(frontier[i, t[0], t[1]])


def test_locate_and_frontier_at_agree_with_the_whole_belief(env1, reset_plans):
    _, _, _, filt = env1
    _, frontier, beliefs = reset_plans
    cfg = planning.PlanningConfig()
    h, w = frontier.shape[1:]
    rng = np.random.default_rng(0)
    cells = np.concatenate([rng.integers(0, [h, w], (300, 2)), np.argwhere(frontier[0])[:50],
                            [[0, 0], [h - 1, w - 1], [0, w - 1], [h - 1, 0], [1, 2]]]).astype(np.int32)
    f0 = jax.tree.map(lambda x: x[0], filt)
    got = jax.jit(jax.vmap(lambda c: planning.frontier_at(f0, c, 0.05, cfg)))(jnp.asarray(cells))
    np.testing.assert_array_equal(np.asarray(got), frontier[0][cells[:, 0], cells[:, 1]])
    assert np.asarray(got).any() and not np.asarray(got).all()
    for i in range(N_ENVS):
        pose, cell, origin, res = planning.locate(jax.tree.map(lambda x: x[i], filt), 0.05, cfg)
        np.testing.assert_array_equal(pose, beliefs.pose[i])
        np.testing.assert_array_equal(cell, beliefs.cell[i])
        np.testing.assert_array_equal(origin, beliefs.origin[i])
        assert float(res) == float(beliefs.resolution[i])


@pytest.mark.parametrize("name", ["frontier", "toed"])
def test_a_planner_plans_on_its_schedule_and_follows_the_stored_path_between(env1, name):
    _, _, obs, filt = env1
    # A reach of one cell: the targets chosen at the resets are not yet "reached" next decision.
    cfg, rule = planning.PlanningConfig(replan_every=4), TargetRule(reach=1)
    every = make_policy(name, planning_config=planning.PlanningConfig(replan_every=1), rule=rule)
    sparse = make_policy(name, planning_config=cfg, rule=rule)
    act_every, act_sparse = jax.jit(every.act), jax.jit(sparse.act)
    key = jax.random.key(3)
    kept = 0
    for i in range(N_ENVS):
        o, f = obs[i], jax.tree.map(lambda x: x[i], filt)
        a1, s1 = act_every(every.init(), o, f, key)
        a4, s4 = act_sparse(sparse.init(), o, f, key)
        # The first decision plans in both, alike.
        assert int(a1) == int(a4)
        for k in ("target", "has", "left", "banned", "turn", "path", "path_ok"):
            np.testing.assert_array_equal(s1[k], s4[k])
        assert int(s1["next"]) == 0 and int(s4["next"]) == 3 and bool(s4["path_ok"])
        # With replan_every = 1 every decision plans.
        _, s1b = act_every(s1, o, f, key)
        assert int(s1b["next"]) == 0
        # The next decision from the same place plans again only if the target may be lost
        # (reached, explored, timed out) or the stored path is left or used up.
        _, s4b = act_sparse(s4, o, f, key)
        _, cell, _, _ = planning.locate(f, 0.05, cfg)
        t = s4["target"]
        _, found, index = planning.stored_waypoint(s4["path"], cell, cfg.window)
        watch = bool(s4["frontier"]) if name == "toed" else True
        lost = (int(jnp.max(jnp.abs(cell - t))) <= rule.reach or int(s4["left"]) <= 0
                or (watch and not bool(planning.frontier_at(f, t, 0.05, cfg))))
        due = lost or not bool(found) or (int(index) == 0 and not bool((s4["path"][0] == t).all()))
        if due:
            assert int(s4b["next"]) == 3
        else:  # it keeps its path and target and counts down
            kept += 1
            np.testing.assert_array_equal(s4b["path"], s4["path"])
            np.testing.assert_array_equal(s4b["target"], s4["target"])
            assert int(s4b["next"]) == 2 and int(s4b["left"]) == int(s4["left"]) - 1
    assert kept >= 1


# ----------------------------------------------------------------------------- TOED arithmetic
def brute_box_sum(x: np.ndarray, r: int) -> np.ndarray:
    h, w = x.shape
    out = np.zeros((h, w), np.float64)
    for i in range(h):
        for j in range(w):
            out[i, j] = x[max(0, i - r): i + r + 1, max(0, j - r): j + r + 1].sum()
    return out


@pytest.mark.parametrize("r", [0, 1, 3, 7])
def test_box_sum_equals_a_brute_force_window_sum(r):
    rng = np.random.default_rng(r)
    x = rng.uniform(0, 1, (13, 17)).astype(np.float32)
    np.testing.assert_allclose(toed.box_sum(jnp.asarray(x), r), brute_box_sum(x, r), rtol=1e-5, atol=1e-4)
    mask = rng.random((13, 17)) < 0.3
    np.testing.assert_array_equal(toed.box_sum(jnp.asarray(mask), r), brute_box_sum(mask, r))


def test_box_sum_of_the_planners_footprint_is_exact():
    # The TOED footprint: 2 m half-side at 0.1 m planning cells, on env1's 116 x 116 grid.
    mask = np.random.default_rng(5).random((116, 116)) < 0.2
    np.testing.assert_array_equal(toed.box_sum(jnp.asarray(mask), 20), brute_box_sum(mask, 20))


def a14_by_hand(sigma: np.ndarray, n: int, w: toed.ToedWeights) -> np.ndarray:
    """Σ after n forward decisions of w.step, composed by Eq. A14 written out in NumPy:
    Σ_{k+1} = Σ_k + Ad_k Q Ad_kᵀ with Ad_k = [[1, 0, 0], [0, 1, -k d], [0, 0, 1]] (the adjoint
    of a pure translation (k d, 0))."""
    d = w.step
    q = np.diag([(w.srr * d) ** 2, (w.srr * d) ** 2, (w.srt * d) ** 2])
    out = np.array(sigma, np.float64)
    for k in range(n):
        ad = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, -k * d], [0.0, 0.0, 1.0]])
        out = out + ad @ q @ ad.T
    return out


@pytest.mark.parametrize("case", range(4))
def test_the_predicted_sigma_is_a14s_composition_of_a_straight_drive(case):
    rng = np.random.default_rng(case)
    weights = [toed.ToedWeights(), toed.ToedWeights(srr=0.2, srt=0.05, step=0.5, obs_std=(0.05, 0.03, 0.01))][case % 2]
    a = rng.normal(size=(3, 3)) * rng.uniform(0.01, 0.2)
    sigma = a @ a.T + 1e-5 * np.eye(3)
    grown = np.asarray(toed.straight_drive_covariances(jnp.asarray(sigma, jnp.float32), weights, 40))
    assert grown.shape == (41, 3, 3)
    for n in (0, 1, 2, 7, 40):
        np.testing.assert_allclose(grown[n], a14_by_hand(sigma, n, weights), rtol=2e-4, atol=1e-9)
    # Heading noise makes the lateral variance grow faster than linearly (A14's k^2 term):
    # the increments of Σ_yy grow with k.
    inc = np.diff(grown[:, 1, 1])
    assert np.all(np.diff(inc) > 0)
    # The candidates' D-opt: Σ_n blended with Σ_obs by rho, n = round(length / step).
    length = rng.uniform(0.0, 40 * weights.step, (6, 7))
    rho = rng.uniform(0.0, 1.0, (6, 7))
    length[0, 0], rho[0, 0] = 0.0, 0.0  # Σ itself
    rho[1, 1] = 1.0  # a full re-observation: Σ_obs
    n = np.clip(np.round(length / weights.step).astype(int), 0, 40)
    obs = np.diag(np.square(weights.obs_std))
    m = (1 - rho)[..., None, None] * grown[n] + rho[..., None, None] * obs
    want = np.asarray(d_optimality(jnp.asarray(m, jnp.float32)))
    got = np.asarray(toed.predicted_d_opt(jnp.asarray(grown), jnp.asarray(length, jnp.float32),
                                          jnp.asarray(rho, jnp.float32), weights))
    np.testing.assert_allclose(got, want, rtol=1e-4)
    np.testing.assert_allclose(got[0, 0], np.linalg.det(sigma) ** (1 / 3), rtol=1e-4)
    np.testing.assert_allclose(got[1, 1], np.prod(np.square(weights.obs_std)) ** (1 / 3), rtol=1e-4)
    # D-opt grows with the path length where nothing is re-observed (Eq. A17).
    grow = np.asarray(toed.predicted_d_opt(jnp.asarray(grown), jnp.linspace(0, 40 * weights.step, 9)[None],
                                           jnp.zeros((1, 9)), weights))
    assert np.all(np.diff(grow[0]) > 0)


def test_the_robot_frame_rotation_keeps_d_opt_and_turns_the_xy_block():
    sigma = np.diag([0.04, 0.01, 0.002])
    turned = np.asarray(toed.to_robot_frame(jnp.asarray(sigma, jnp.float32), jnp.float32(np.pi / 2)))
    np.testing.assert_allclose(np.diag(turned), [0.01, 0.04, 0.002], rtol=1e-5, atol=1e-8)
    np.testing.assert_allclose(np.linalg.det(turned), np.linalg.det(sigma), rtol=1e-5)


# ----------------------------------------------------------------------------- the belief grid
def true_walls_at(xy: np.ndarray, occupancy: np.ndarray, origin: np.ndarray, resolution: float) -> np.ndarray:
    """bool[...] whether the true map's cell holding world point xy[..., 2] is a wall."""
    j = np.floor((xy[..., 0] - origin[0]) / resolution).astype(int)
    i = np.floor((xy[..., 1] - origin[1]) / resolution).astype(int)
    inside = (i >= 0) & (i < occupancy.shape[0]) & (j >= 0) & (j < occupancy.shape[1])
    out = np.zeros(i.shape, bool)
    out[inside] = occupancy[i[inside], j[inside]]
    return out


def test_the_belief_after_the_reset_scan_matches_env1(env1, reset_plans):
    _, params, _, _ = env1
    truth = load_map("env1")
    occupancy = np.asarray(params.map.occupancy)
    np.testing.assert_array_equal(occupancy, truth.occupancy)
    origin, res = np.asarray(params.map.origin), float(params.map.resolution)
    for k in range(N_ENVS):
        b = jax.tree.map(lambda x: x[k], reset_plans[2])
        assert float(b.resolution) == pytest.approx(0.1)
        np.testing.assert_allclose(b.pose, truth.start_pose, atol=1e-6)  # the reset pose is known
        i, j = np.asarray(b.cell)
        centre = np.asarray(planning.cell_centre(b.cell, b.origin, b.resolution))
        assert np.all(np.abs(centre - np.asarray(truth.start_pose[:2])) <= 0.05 + 1e-6)
        free, trav, unknown = np.asarray(b.free), np.asarray(b.traversable), np.asarray(b.unknown)
        assert trav[i, j]
        # The lidar covers the front half-plane (+x at the start): the cells beside and ahead
        # are free, those behind unknown.
        assert free[i - 2: i + 3, j: j + 3].all()
        assert trav[i - 2: i + 3, j: j + 3].all()
        assert unknown[i - 2: i + 3, j - 2].all()

        def centres(mask):
            cells = np.argwhere(mask)
            return np.asarray(jax.vmap(lambda c: planning.cell_centre(c, b.origin, b.resolution))(jnp.asarray(cells)))

        occ_xy = centres(np.asarray(b.occupied))
        assert len(occ_xy) > 30
        # A planning cell is 2 x 2 true cells (its centre is their common corner: look up the
        # four at +-0.025 m). A beam's endpoint lies on a wall's surface, and its 0.01 m noise
        # puts about half the hits in the free cell in front of the wall, so an occupied
        # planning cell's own footprint holds a wall for most of them, and a wall lies within
        # one planning cell (0.1 m: the 4 x 4 true cells at +-0.025, +-0.075 m) for all but a few.
        inner = np.array([(dx, dy) for dx in (-0.025, 0.025) for dy in (-0.025, 0.025)])
        ring = np.array([(dx, dy) for dx in (-0.075, -0.025, 0.025, 0.075) for dy in (-0.075, -0.025, 0.025, 0.075)])
        own = true_walls_at(occ_xy[:, None] + inner, occupancy, origin, res).any(1)
        near = true_walls_at(occ_xy[:, None] + ring, occupancy, origin, res).any(1)
        assert own.mean() >= 2 / 3, own.mean()
        assert near.mean() >= 0.9, near.mean()
        # Free planning cells hold no true wall.
        free_xy = centres(free)
        assert true_walls_at(free_xy[:, None] + inner, occupancy, origin, res).any(1).mean() <= 0.02


# ----------------------------------------------------------------------------- exploration
def explore(name: str, episodes: int = 2, steps: int = 500) -> tuple[np.ndarray, dict]:
    env = ActiveSLAMEnv(TaskConfig(slam=True, coverage=True))
    params = env.make_params("env1")
    p = make_policy(name)

    def act(memory, obs, state, key):
        return p.act(memory, obs, state.slam, key)  # the policy sees the filter, not the truth

    def record(action, reward, terminated, truncated, info, *state_and_params):
        return step_record(action, reward, terminated, truncated, info)

    keys = jax.random.split(jax.random.key(7), episodes)
    alive, rec = jax.jit(lambda k: policy_rollout(env, act, p.init, k, params, steps, record))(keys)
    return np.asarray(alive), jax.tree.map(np.asarray, rec)


def check_exploration(alive, rec, steps=500):
    coverage = np.where(alive, rec["coverage"], 0.0).max(-1)
    collided = (rec["collision"] & alive).any(-1)
    assert not collided.any(), collided
    assert np.all(alive.sum(-1) == steps)  # a collision would have ended the episode
    assert np.all(coverage > 0.95), coverage
    # Coverage never decreases along an episode (the swept set only grows).
    assert np.all(np.diff(rec["coverage"], axis=-1) >= -1e-6)


def test_the_frontier_planner_explores_env1_without_collision():
    alive, rec = explore("frontier")
    check_exploration(alive, rec)


@pytest.mark.slow
def test_the_toed_planner_explores_env1_without_collision():
    alive, rec = explore("toed")
    check_exploration(alive, rec)


@pytest.mark.parametrize("name", POLICY_NAMES)
def test_every_policy_compiles_once_under_vmap(acted, name):
    acted(name)
    assert compiles[name] == 1
