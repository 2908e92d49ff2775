"""Held-out map suites: seeds apart from training, determinism, parameter ranges, budgets and start poses."""

import math

import numpy as np
import pytest

from activeslam.world.io import load_map
from activeslam.world.maps import GridMap, bilinear
from activeslam.world.suites import (
    ENV1_REACHABLE_AREA,
    HELDOUT_SEED_BASE,
    MAZE_CORRIDOR,
    MAZE_LOOPS,
    ROOMS_CORRIDOR,
    ROOMS_LOOPS,
    SIZE_MAX,
    SIZE_MIN,
    SUITES,
    TRAINING_SEEDS,
    decision_budget,
    draw_params,
    heldout_entries,
    heldout_suite,
    reachable_area,
    sample_start_poses,
    suite_maps,
    training_map,
)

RANGES = {"mazes": (MAZE_CORRIDOR, MAZE_LOOPS), "rooms": (ROOMS_CORRIDOR, ROOMS_LOOPS)}


@pytest.fixture(scope="module")
def full_suites():
    """Both 20-map held-out suites (about 2 s together on two CPU cores)."""
    return {kind: heldout_entries(kind, 20) for kind in ("mazes", "rooms")}


def open_room(n_free: int, resolution: float = 0.05) -> GridMap:
    """A walled map with exactly ``n_free`` reachable free cells: full rows plus a partial one."""
    width = 100
    rows, extra = divmod(n_free, width)
    occ = np.ones((rows + 4, width + 2), bool)
    occ[1 : rows + 1, 1 : width + 1] = False
    occ[rows + 1, 1 : extra + 1] = False
    start = ((width / 2 + 1) * resolution, (rows / 2 + 1) * resolution, 0.0)
    return GridMap(occ, resolution, (0.0, 0.0), start, name="room", source="test:room")


# ----------------------------------------------------------------------------- seeds


def test_heldout_seeds_are_disjoint_from_training_seeds(full_suites):
    assert TRAINING_SEEDS.start == 0 and TRAINING_SEEDS.stop == 10**6
    assert HELDOUT_SEED_BASE == 10**9
    for entries in full_suites.values():
        assert [e.seed for e in entries] == [HELDOUT_SEED_BASE + i for i in range(20)]
        assert not any(e.seed in TRAINING_SEEDS for e in entries)
        assert all(f"seed={e.seed}," in e.grid.source for e in entries)
    with pytest.raises(ValueError, match="above every training seed"):
        heldout_suite("mazes", 2, base=TRAINING_SEEDS.stop - 1)


@pytest.mark.parametrize("seed", [TRAINING_SEEDS.stop, HELDOUT_SEED_BASE, -1, 1.0, True])
def test_training_map_refuses_seeds_outside_the_training_range(seed):
    with pytest.raises(ValueError, match=r"training seeds lie in \[0, 1000000\)"):
        training_map("maze", seed)


def test_training_map_is_seeded_and_uses_the_suite_ranges():
    a, b = training_map("maze", 3), training_map("maze", 3)
    assert a.name == "maze-3" and a.source.startswith("training:maze-3 <- generated:maze(seed=3,")
    np.testing.assert_array_equal(a.occupancy, b.occupancy)
    assert training_map("maze", 4).source != a.source  # another seed, other parameters
    rooms = training_map("rooms", 11, resolution=0.1)  # keyword arguments replace the drawn ones
    assert rooms.name == "rooms-11" and rooms.resolution == 0.1
    for seed in range(200):
        p = draw_params("maze", seed)
        assert all(lo - 1e-9 <= v <= hi + 1e-9 for v, lo, hi in zip(p["size_m"], SIZE_MIN, SIZE_MAX))
        assert MAZE_CORRIDOR[0] <= p["corridor_width"] <= MAZE_CORRIDOR[1]
        q = draw_params("rooms", seed)
        assert ROOMS_CORRIDOR[0] <= q["corridor_width"] <= ROOMS_CORRIDOR[1] <= q["room_size"][0]
    with pytest.raises(ValueError, match="valid kinds: maze, rooms"):
        training_map("mazes", 0)


# ----------------------------------------------------------------------------- suites


@pytest.mark.parametrize("kind", ["mazes", "rooms"])
def test_heldout_suite_is_deterministic(kind):
    a, b = heldout_suite(kind, 3), heldout_suite(kind, 3)
    assert [g.name for g in a] == [f"{kind}-{i:02d}" for i in range(3)]
    for g, h in zip(a, b):
        assert (g.name, g.source, g.start_pose, g.origin) == (h.name, h.source, h.start_pose, h.origin)
        np.testing.assert_array_equal(g.occupancy, h.occupancy)
        assert g.source.startswith(f"heldout:{g.name} <- generated:")
    assert len({g.occupancy.tobytes() for g in a}) == 3  # three different maps


@pytest.mark.parametrize("kind", ["mazes", "rooms"])
def test_suite_sizes_span_env1_to_30_by_25_m_evenly(full_suites, kind):
    entries = full_suites[kind]
    sizes = np.array([e.params["size_m"] for e in entries])
    assert np.all(sizes >= np.array(SIZE_MIN) - 1e-9) and np.all(sizes <= np.array(SIZE_MAX) + 1e-9)
    jitter = math.exp(0.04)
    assert np.all(sizes[0] <= np.array(SIZE_MIN) * jitter + 0.05)  # map 0: about env1's 10 x 10 m
    assert np.all(sizes[-1] >= np.array(SIZE_MAX) / jitter - 0.05)  # the last: about 30 x 25 m
    gaps = np.diff(np.sort(np.log(sizes.prod(axis=1))))
    assert gaps.max() < 0.25  # no hole in the range: log-area steps of about log(7.5) / 19 = 0.106
    for e, (w, h) in zip(entries, sizes):
        xmin, xmax, ymin, ymax = e.grid.extent  # the map is as large as drawn (within two cells)
        assert abs((xmax - xmin) - w) <= 0.1 + 1e-9 and abs((ymax - ymin) - h) <= 0.1 + 1e-9


@pytest.mark.parametrize("kind", ["mazes", "rooms"])
def test_suite_corridors_and_loops_in_range(full_suites, kind):
    (cw_lo, cw_hi), (loop_lo, loop_hi) = RANGES[kind]
    assert cw_lo == 0.7
    widths = []
    for e in full_suites[kind]:
        p = e.params
        assert cw_lo <= p["corridor_width"] <= cw_hi
        assert loop_lo <= p["loop_density"] <= loop_hi
        assert f"corridor_width={p['corridor_width']!r}" in e.grid.source  # the drawn value was used
        assert f"size_m={tuple(p['size_m'])!r}" in e.grid.source
        widths.append(p["corridor_width"])
    assert min(widths) >= 0.7 and max(widths) - min(widths) >= 0.3  # drawn, not constant


def test_suite_maps_names_and_errors():
    assert SUITES == ("mazes", "rooms", "builtin")
    assert [g.name for g in suite_maps("builtin")] == ["env1", "env2", "env3"]
    assert [g.name for g in suite_maps("rooms", n=2)] == ["rooms-00", "rooms-01"]
    with pytest.raises(ValueError, match=r"unknown suite 'maze'; valid suites: mazes, rooms, builtin"):
        suite_maps("maze")
    with pytest.raises(ValueError, match="valid ones: mazes, rooms"):
        heldout_suite("builtin", 2)
    with pytest.raises(ValueError, match="positive integer"):
        heldout_suite("mazes", 0)


# ----------------------------------------------------------------------------- budgets


def test_env1_reference_area():
    assert abs(reachable_area(load_map("env1")) - ENV1_REACHABLE_AREA) < 0.01


def test_decision_budget_scales_with_reachable_area():
    env1_cells = round(ENV1_REACHABLE_AREA / 0.05**2)
    assert decision_budget(load_map("env1")) == 500
    assert decision_budget(open_room(env1_cells)) == 500
    assert decision_budget(open_room(2 * env1_cells)) == 1000
    assert decision_budget(open_room(2 * env1_cells + 5)) == 1025  # rounded up to a 25-decision chunk
    assert decision_budget(open_room(3 * env1_cells)) == 1500
    assert decision_budget(load_map("env2")) == 500  # smaller than env1: the floor
    assert decision_budget(open_room(2 * env1_cells), reference_budget=100, chunk=10) == 200
    budgets = [decision_budget(open_room(c)) for c in range(env1_cells, 5 * env1_cells, 997)]
    assert budgets == sorted(budgets) and all(b % 25 == 0 for b in budgets)
    with pytest.raises(ValueError):
        decision_budget(load_map("env1"), reference_area=0.0)


# ----------------------------------------------------------------------------- start poses


@pytest.mark.parametrize("which", ["env1", "maze", "rooms"])
def test_start_poses_have_clearance_in_reachable_space(which):
    grid = {
        "env1": lambda: load_map("env1"),
        "maze": lambda: heldout_suite("mazes", 1)[0],
        "rooms": lambda: heldout_suite("rooms", 1)[0],
    }[which]()
    poses = sample_start_poses(grid, 300, seed=1)
    assert poses.shape == (300, 3)
    np.testing.assert_array_equal(poses, sample_start_poses(grid, 300, seed=1))
    assert not np.array_equal(poses, sample_start_poses(grid, 300, seed=2))
    vd, reach = grid.vertex_distance(), grid.reachable()
    for x, y, _ in poses:
        i, j = grid.world_to_cell(x, y)
        assert reach[i, j]
        assert bilinear(vd, grid.origin, grid.resolution, x, y) >= 0.3
    for x, y, _ in poses[:3]:
        assert grid.distance_at(x, y) >= 0.3
    assert np.all(poses[:, 2] >= -math.pi) and np.all(poses[:, 2] < math.pi)
    assert np.std(poses[:, 2]) > 1.5  # uniform headings: std pi / sqrt(3) = 1.81
    centre_x = grid.origin[0] + (np.floor((poses[:, 0] - grid.origin[0]) / grid.resolution) + 0.5) * grid.resolution
    assert np.mean(np.abs(poses[:, 0] - centre_x) > 1e-6) > 0.5  # jittered off the cell centres
    tight = sample_start_poses(grid, 200, seed=3, clearance=0.6)
    assert all(bilinear(vd, grid.origin, grid.resolution, x, y) >= 0.6 for x, y, _ in tight)


def test_start_poses_are_uniform_over_qualifying_cells():
    grid = open_room(100 * 60)  # a 5 x 3 m room
    poses = sample_start_poses(grid, 6000, seed=0)
    xmid = grid.origin[0] + 0.05 * 51  # the room's middle column line
    frac_left = np.mean(poses[:, 0] < xmid)
    assert 0.46 < frac_left < 0.54  # 6000 draws: binomial std 0.0065
    assert sample_start_poses(grid, 0, seed=0).shape == (0, 3)


def test_start_poses_error_when_no_cell_qualifies():
    with pytest.raises(ValueError, match="no reachable cell is 5.0 m from the walls"):
        sample_start_poses(load_map("env1"), 5, seed=0, clearance=5.0)
