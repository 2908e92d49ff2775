"""Kinematics and collision."""

import math

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from activeslam.world.maps import GridMap, to_map_data
from activeslam.world.numpy_reference import unicycle_arc as np_arc
from activeslam.world.robot import PAPER_ACTIONS, integrate_action, path_collision, unicycle_arc


@pytest.mark.parametrize("v,omega", list(PAPER_ACTIONS) + [(0.2, 1e-5), (0.0, 0.5), (0.3, -2.0)])
def test_arc_equals_closed_form_and_ode(v, omega):
    pose = np.array([0.3, -1.2, 0.7])
    ours = np.asarray(unicycle_arc(jnp.asarray(pose), v, omega, 1.0), np.float64)
    np.testing.assert_allclose(ours, np_arc(pose, v, omega, 1.0), atol=2e-6)
    ode = solve_ivp(
        lambda t, s: [v * math.cos(s[2]), v * math.sin(s[2]), omega], (0, 1.0), pose, rtol=1e-10, atol=1e-12
    ).y[:, -1]
    np.testing.assert_allclose(ours, ode, atol=2e-6)


def test_turn_action_is_an_arc_of_the_right_radius():
    v, omega = PAPER_ACTIONS[1]
    path = np.asarray(integrate_action(jnp.zeros(3), v, omega, 1.0, 10))
    centre = np.array([0.0, v / omega])  # left turn: centre on the +y side
    np.testing.assert_allclose(np.hypot(*(path[:, :2] - centre).T), v / omega, atol=1e-6)
    np.testing.assert_allclose(path[:, 2], omega * np.arange(1, 11) / 10, atol=1e-6)


def wall_map(face_x=2.0, thickness=0.15):
    """A vertical wall whose left face is at x = face_x (5 cm cells, origin at 0)."""
    occ = np.zeros((80, 100), bool)
    j0 = round(face_x / 0.05)
    occ[:, j0 : j0 + round(thickness / 0.05)] = True
    return to_map_data(GridMap(occ, 0.05, (0.0, 0.0), (1.0, 2.0, 0.0)))


@pytest.mark.parametrize("gap,expected", [(0.2 - 1e-3, True), (0.2 + 1e-3, False)])
def test_collision_exactly_at_threshold(gap, expected):
    md = wall_map()
    path = jnp.asarray([[2.0 - gap, 2.0, 0.0]])
    collided, _ = path_collision(md, path, 0.2)
    assert bool(collided) is expected


def test_collision_at_threshold_off_the_grid_lattice():
    md = wall_map()
    for gap in np.linspace(0.15, 0.25, 41):
        for y in (1.0, 1.013, 2.37):
            collided, _ = path_collision(md, jnp.asarray([[2.0 - gap, y, 0.0]]), 0.2)
            assert bool(collided) == (gap < 0.2), (gap, y)


def test_no_tunnelling_through_thin_wall_at_full_speed():
    md = wall_map(face_x=2.0, thickness=0.15)
    v, omega = PAPER_ACTIONS[0]
    for start_x in np.linspace(1.0, 1.8, 33):
        pose = jnp.asarray([start_x, 2.0, 0.0])
        for _ in range(5):
            path = integrate_action(pose, v, omega, 1.0, 10)
            collided, index = path_collision(md, path, 0.2)
            pose = path[index]
            if collided:
                break
        assert bool(collided), start_x
        assert float(pose[0]) < 2.0 - 0.2 + 1e-6 + 0.03  # stopped at the first substep inside the clearance
