"""Held-out map suites for the exploration benchmark, their decision budgets and start poses.

**Seeds.** Procedural *training* maps draw their seeds from :data:`TRAINING_SEEDS`
(``0 <= seed < 10**6``; :func:`training_map` refuses any other). The held-out suites use
the seeds ``HELDOUT_SEED_BASE + i`` (:data:`HELDOUT_SEED_BASE` = ``10**9``, and any other
``base`` must lie above the training range too), so no held-out map shares a seed with a
training map, by construction.

**Suites** (:data:`SUITES`, :func:`suite_maps`):

* ``"mazes"``: :func:`~activeslam.world.generator.generate_maze` maps;
* ``"rooms"``: :func:`~activeslam.world.generator.generate_rooms` maps;
* ``"builtin"``: the paper's worlds env1, env2 and env3.

Map ``i`` of an ``n``-map procedural suite (:func:`heldout_suite`) is named
``"<suite>-<i>"`` (``"mazes-07"``) and has the seed ``base + i``. Its parameters are drawn
with ``np.random.default_rng((seed, attempt, k))`` (``k`` 0 for mazes, 1 for rooms), a
stream apart from the generator's own:

* size: with ``s = i / (n - 1)``, width ``10 * 3**s`` m and height ``10 * 2.5**s`` m
  (geometric steps from env1's 10 x 10 m up to 30 x 25 m, so the suite spans the range
  evenly in log-area whatever ``n``), each times an independent seeded jitter
  ``exp(U(-0.04, 0.04))``, clipped to the range and rounded to 5 cm. Map ``i``'s size
  therefore depends on ``n``: ``mazes-03`` of a 5-map suite is not ``mazes-03`` of a 20-map one;
* mazes: corridor width ``U(0.7, 1.6)`` m, loop density ``U(0.05, 0.25)``;
* rooms: corridor width ``U(0.7, 1.4)`` m, smallest room side ``U(2.0, 3.0)`` m, largest
  that plus ``U(1.0, 2.5)`` m, loop density ``U(0.1, 0.4)``, rooms placed until full;
* walls 0.15 m thick, resolution 0.05 m; lengths rounded to 5 cm.

When a generator refuses a draw (``ValueError``), the next ``attempt`` redraws all the
parameters, at most :data:`MAX_REDRAWS` times. Each map's ``source`` names the suite map
and holds the generator's own description (seed and every parameter); :func:`heldout_entries`
also returns the parameters as a dict. :func:`training_map` draws the same way with ``s``
itself drawn uniformly from the seed.

**Decision budget** (:func:`decision_budget`): an episode's budget grows with the reachable
free area ``A`` (m^2) of its map, from the paper's 500 decisions in env1
(:data:`ENV1_REACHABLE_AREA` = 46.3625 m^2):
``max(500, 25 * ceil(500 * A / 46.3625 / 25))``, i.e. proportional to the area, rounded up to
a whole number of 25-decision rollout chunks, and never below env1's 500.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from activeslam.world.generator import generate_maze, generate_rooms
from activeslam.world.io import load_map
from activeslam.world.maps import GridMap

TRAINING_SEEDS = range(0, 1_000_000)  # seeds of procedural training maps: 0 <= seed < 10**6
HELDOUT_SEED_BASE = 10**9  # held-out map i has the seed HELDOUT_SEED_BASE + i

SUITES = ("mazes", "rooms", "builtin")
HELDOUT_KINDS = ("mazes", "rooms")  # the procedural suites
TRAINING_KINDS = ("maze", "rooms")  # training_map's kinds (the generators' names)
BUILTIN_SUITE = ("env1", "env2", "env3")

ENV1_REACHABLE_AREA = 46.3625  # m^2: env1's reachable free cells at 0.05 m (18,545 cells)
ENV1_DECISION_BUDGET = 500  # decisions per episode in env1 (the paper's)
DECISION_CHUNK = 25  # decisions per rollout chunk: budgets are multiples of it

# Parameter ranges of the procedural maps (metres, unitless fractions).
SIZE_MIN = (10.0, 10.0)  # (width, height) of the smallest map, env1's size
SIZE_MAX = (30.0, 25.0)  # of the largest
SIZE_JITTER = 0.04  # each side times exp(U(-SIZE_JITTER, SIZE_JITTER)), then clipped
MAZE_CORRIDOR = (0.7, 1.6)
MAZE_LOOPS = (0.05, 0.25)
ROOMS_CORRIDOR = (0.7, 1.4)
ROOMS_MIN_SIDE = (2.0, 3.0)  # the smallest room side
ROOMS_SIDE_SPAN = (1.0, 2.5)  # largest room side minus the smallest
ROOMS_LOOPS = (0.1, 0.4)
WALL_THICKNESS = 0.15
RESOLUTION = 0.05
MAX_REDRAWS = 8  # parameter draws tried per map before giving up
_UNIT = 0.05  # lengths are rounded to this (the rooms generator's layout unit)


@dataclasses.dataclass(frozen=True)
class SuiteEntry:
    """One map of a procedural suite with what made it.

    Attributes:
      name: the map's name, ``"<suite>-<index>"``.
      seed: the generator's seed (``base + index``).
      params: the generator's keyword arguments besides the seed (sizes in metres).
      attempt: which parameter draw (0 first) the generator accepted.
      grid: the map.
    """

    name: str
    seed: int
    params: dict[str, Any]
    attempt: int
    grid: GridMap


# ----------------------------------------------------------------------------- parameters


def _length(x: float) -> float:
    """Metres rounded to the 5 cm unit (and to 2 decimals, for a clean ``source`` text)."""
    return round(round(x / _UNIT) * _UNIT, 2)


def draw_params(kind: str, seed: int, s: float | None = None, attempt: int = 0) -> dict[str, Any]:
    """The generator parameters of a procedural map (deterministic in its arguments).

    Args:
      kind: "maze" or "rooms" (the generator).
      seed: the map's seed; with ``attempt`` and the kind it seeds the parameter stream.
      s: position in [0, 1] along the size range (0: 10 x 10 m, 1: 30 x 25 m); None draws
        it uniformly from the stream (training maps).
      attempt: the redraw number (0 first).
    Returns:
      dict of keyword arguments for ``generate_maze`` or ``generate_rooms`` (all but the
      seed): ``size_m`` (width, height) and the other lengths in metres, fractions in [0, 1].
    """
    if kind not in TRAINING_KINDS:
        raise ValueError(f"unknown map kind {kind!r}; valid kinds: {', '.join(TRAINING_KINDS)}")
    rng = np.random.default_rng((int(seed), int(attempt), TRAINING_KINDS.index(kind)))
    if s is None:
        s = float(rng.uniform())
    if not 0.0 <= s <= 1.0:
        raise ValueError(f"s must lie in [0, 1], got {s!r}")
    size = []
    for lo, hi in zip(SIZE_MIN, SIZE_MAX):
        side = lo * (hi / lo) ** s * math.exp(rng.uniform(-SIZE_JITTER, SIZE_JITTER))
        size.append(min(max(_length(side), lo), hi))
    params: dict[str, Any] = dict(size_m=tuple(size))
    if kind == "maze":
        params["corridor_width"] = _length(rng.uniform(*MAZE_CORRIDOR))
        params["loop_density"] = round(float(rng.uniform(*MAZE_LOOPS)), 3)
    else:
        params["corridor_width"] = _length(rng.uniform(*ROOMS_CORRIDOR))
        rmin = _length(rng.uniform(*ROOMS_MIN_SIDE))
        params["room_size"] = (rmin, _length(rmin + rng.uniform(*ROOMS_SIDE_SPAN)))
        params["loop_density"] = round(float(rng.uniform(*ROOMS_LOOPS)), 3)
    params["wall_thickness"] = WALL_THICKNESS
    params["resolution"] = RESOLUTION
    return params


def _generate(kind: str, seed: int, s: float | None, overrides: dict[str, Any]) -> tuple[dict[str, Any], int, GridMap]:
    """(params, attempt, grid) of the first parameter draw the generator accepts."""
    gen = generate_maze if kind == "maze" else generate_rooms
    errors = []
    for attempt in range(MAX_REDRAWS):
        params = {**draw_params(kind, seed, s, attempt), **overrides}
        try:
            return params, attempt, gen(seed, **params)
        except ValueError as e:  # MapError included
            errors.append(str(e))
    raise ValueError(f"no {kind} map for seed {seed} in {MAX_REDRAWS} parameter draws; last: {errors[-1]}")


# ----------------------------------------------------------------------------- maps


def training_map(kind: str, seed: int, **kw: Any) -> GridMap:
    """A procedural training map, parameters drawn from its seed as the held-out suites draw them.

    Args:
      kind: "maze" or "rooms".
      seed: an integer in :data:`TRAINING_SEEDS` (0 <= seed < 10**6).
      **kw: generator arguments that replace the drawn ones (``resolution``, ``size_m``, ...).
    Returns:
      GridMap named ``"<kind>-<seed>"`` with the start at (0, 0, theta).
    Raises:
      ValueError for a seed outside the training range, an unknown kind, or parameters no
      redraw makes valid.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or int(seed) not in TRAINING_SEEDS:
        raise ValueError(
            f"training seeds lie in [0, {TRAINING_SEEDS.stop}) (held-out maps use seeds from {HELDOUT_SEED_BASE}), "
            f"got {seed!r}"
        )
    if kind not in TRAINING_KINDS:
        raise ValueError(f"unknown map kind {kind!r}; valid kinds: {', '.join(TRAINING_KINDS)}")
    _, _, grid = _generate(kind, int(seed), None, kw)
    return dataclasses.replace(grid, source=f"training:{kind}-{int(seed)} <- {grid.source}")


def heldout_entries(kind: str, n: int = 20, base: int = HELDOUT_SEED_BASE) -> list[SuiteEntry]:
    """The maps of a held-out procedural suite with their seeds and parameters.

    Args:
      kind: "mazes" or "rooms".
      n: number of maps (positive).
      base: seed of map 0; must lie above :data:`TRAINING_SEEDS`.
    Returns:
      n entries; map i has the seed ``base + i``, the size ``s = i / (n - 1)`` along the
      size range (0 for a one-map suite) and the name ``"<kind>-<i>"`` (two digits or more).
    Raises:
      ValueError for an unknown kind, a bad ``n``, or a ``base`` inside the training seeds.
    """
    if kind not in HELDOUT_KINDS:
        raise ValueError(f"unknown procedural suite {kind!r}; valid ones: {', '.join(HELDOUT_KINDS)}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    if isinstance(base, bool) or not isinstance(base, (int, np.integer)) or base < TRAINING_SEEDS.stop:
        raise ValueError(f"base must be an integer >= {TRAINING_SEEDS.stop} (above every training seed), got {base!r}")
    gen_kind = "maze" if kind == "mazes" else "rooms"
    digits = max(2, len(str(n - 1)))
    entries = []
    for i in range(n):
        seed = int(base) + i
        params, attempt, grid = _generate(gen_kind, seed, i / (n - 1) if n > 1 else 0.0, {})
        name = f"{kind}-{i:0{digits}d}"
        grid = dataclasses.replace(grid, name=name, source=f"heldout:{name} <- {grid.source}")
        entries.append(SuiteEntry(name=name, seed=seed, params=params, attempt=attempt, grid=grid))
    return entries


def heldout_suite(kind: str, n: int = 20, base: int = HELDOUT_SEED_BASE) -> list[GridMap]:
    """The maps of a held-out procedural suite (see :func:`heldout_entries`).

    Args:
      kind: "mazes" or "rooms".
      n: number of maps.
      base: seed of map 0 (above the training seeds).
    Returns:
      n GridMaps, sizes from about 10 x 10 m (map 0) to about 30 x 25 m (map n - 1).
    """
    return [e.grid for e in heldout_entries(kind, n, base)]


def suite_maps(name: str, n: int = 20) -> list[GridMap]:
    """The maps of a named suite.

    Args:
      name: one of :data:`SUITES`.
      n: number of maps of a procedural suite; ``"builtin"`` ignores it.
    Returns:
      the held-out suite's n maps, or env1, env2 and env3 for ``"builtin"``.
    Raises:
      ValueError for an unknown name.
    """
    if name == "builtin":
        return [load_map(m) for m in BUILTIN_SUITE]
    if name in HELDOUT_KINDS:
        return heldout_suite(name, n)
    raise ValueError(f"unknown suite {name!r}; valid suites: {', '.join(SUITES)}")


# ----------------------------------------------------------------------------- budgets, starts


def reachable_area(grid: GridMap) -> float:
    """Area (m^2) of the free cells reachable from the map's start."""
    return float(grid.reachable().sum()) * grid.resolution**2


def decision_budget(
    grid: GridMap,
    reference_area: float = ENV1_REACHABLE_AREA,
    reference_budget: int = ENV1_DECISION_BUDGET,
    chunk: int = DECISION_CHUNK,
) -> int:
    """Decisions per episode for a map: proportional to its reachable area, floored at the reference.

    Args:
      grid: the map.
      reference_area: reachable free area (m^2) of the reference map (env1's).
      reference_budget: the reference map's budget (decisions).
      chunk: budgets are rounded up to a multiple of it (the rollout's chunk of decisions).
    Returns:
      ``max(reference_budget, chunk * ceil(reference_budget * area / reference_area / chunk))``.
    """
    if not (reference_area > 0 and reference_budget > 0 and chunk > 0):
        raise ValueError("reference_area, reference_budget and chunk must be positive")
    raw = reference_budget * reachable_area(grid) / reference_area
    chunks = math.ceil(raw / chunk - 1e-9)  # float noise must not add a chunk to an exact multiple
    return int(max(reference_budget, chunk * chunks))


def sample_start_poses(grid: GridMap, n: int, seed: int, clearance: float = 0.3) -> np.ndarray:
    """Random start poses in the reachable free space, at least ``clearance`` from every wall.

    A pose picks, uniformly, a reachable cell whose centre is at least ``clearance`` (m) from
    the walls by the map's distance field (the bilinear corner field of
    :meth:`GridMap.distance_at`), then moves off the centre by a seeded offset small enough
    to keep the clearance: each partial derivative of the bilinear field is at most 1, so an
    offset of at most ``a`` per axis changes the distance by at most ``2 a``. The heading is
    uniform in [-pi, pi).

    Args:
      grid: the map.
      n: number of poses (>= 0).
      seed: seed of the draw (non-negative integer).
      clearance: least distance (m) from the pose to the nearest occupied cell.
    Returns:
      f64[n, 3] poses (x, y, theta) in metres and radians.
    Raises:
      ValueError when no reachable cell has the clearance.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ValueError(f"n must be a non-negative integer, got {n!r}")
    margin = 1e-6  # metres kept in hand against rounding in the interpolation
    vd = grid.vertex_distance().astype(np.float64)
    centre = 0.25 * (vd[:-1, :-1] + vd[1:, :-1] + vd[:-1, 1:] + vd[1:, 1:])
    ok = grid.reachable() & (centre >= clearance + margin)
    rows, cols = np.nonzero(ok)
    if rows.size == 0:
        raise ValueError(f"{grid.source}: no reachable cell is {clearance} m from the walls")
    rng = np.random.default_rng(seed)
    k = rng.integers(rows.size, size=n)
    r = grid.resolution
    a = np.minimum(0.49 * r, 0.5 * (centre[rows[k], cols[k]] - clearance - margin))
    x = grid.origin[0] + (cols[k] + 0.5) * r + a * rng.uniform(-1.0, 1.0, n)
    y = grid.origin[1] + (rows[k] + 0.5) * r + a * rng.uniform(-1.0, 1.0, n)
    theta = rng.uniform(-math.pi, math.pi, n)
    return np.stack([x, y, theta], axis=1)
