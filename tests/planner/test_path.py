"""Step 1: the path is clear of obstacles and walls, passes the waypoints, and has continuous curvature."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.path import InfeasibleScenario, obstacle_distance_m, plan_path
from planner.scenario import Arena, BoxObstacle, CircleObstacle

ARENA = Arena()
OBSTACLES = (CircleObstacle((1.5, 0.75), 0.2), BoxObstacle((2.3, 0.5), (0.2, 0.5), 0.3))
FOOTPRINT, CLEARANCE = 0.07, 0.02


def _path(points, obstacles=OBSTACLES, offsets=(0.0,)):
    return plan_path(ARENA, obstacles, points, footprint_radius_m=FOOTPRINT, clearance_m=CLEARANCE,
                     min_turn_radius_m=0.2, robot_offsets_m=offsets)


def _distance_to_polyline(points, polyline):
    best = np.full(len(points), np.inf)
    for a, b in zip(polyline[:-1], polyline[1:]):
        ab = b - a
        u = np.clip(((points - a) @ ab) / (ab @ ab), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (a + u[:, None] * ab), axis=1))
    return best


def test_straight_route_without_obstacles_is_the_straight_segment():
    path = _path([(0.3, 0.75), (2.7, 0.75)], obstacles=())
    assert path.length_m == pytest.approx(2.4)
    assert np.allclose(path.xy_m[:, 1], 0.75) and np.allclose(path.curvature_1_m, 0.0)


@pytest.mark.parametrize("offsets", [(0.0,), (-0.095, 0.095)])
def test_every_robot_keeps_footprint_plus_clearance_from_obstacles_and_walls(offsets):
    """Sampled every 2 mm, each robot's centre (``offset`` ahead of the midpoint along its heading)
    stays footprint + clearance away from every obstacle and wall."""
    path = _path([(0.3, 0.75), (2.7, 0.75)], offsets=offsets)
    for offset in offsets:
        at = path.at(path.s_m)
        xy = at["xy_m"] + offset * np.stack([np.cos(at["heading_rad"]), np.sin(at["heading_rad"])], 1)
        for obstacle in OBSTACLES:
            assert obstacle_distance_m(xy, obstacle).min() >= FOOTPRINT + CLEARANCE - 1e-9
        assert xy.min() >= FOOTPRINT + CLEARANCE - 1e-9
        assert (xy[:, 0] <= ARENA.length_m - FOOTPRINT - CLEARANCE + 1e-9).all()
        assert (xy[:, 1] <= ARENA.width_m - FOOTPRINT - CLEARANCE + 1e-9).all()
    assert path.length_m > 2.4  # the detour is longer than the blocked straight line


def test_path_geometry_is_consistent_and_curvature_continuous():
    """Headings match the direction between samples, curvature is dheading/ds, and neither jumps:
    a wheel-speed jump would need infinite acceleration."""
    path = _path([(0.3, 0.75), (1.5, 1.2), (2.7, 0.4)])
    step = np.diff(path.xy_m, axis=0)
    ds = np.diff(path.s_m)
    assert np.allclose(np.linalg.norm(step, axis=1), ds, rtol=1e-4, atol=1e-9)
    chord_heading = np.arctan2(step[:, 1], step[:, 0])
    mid_heading = 0.5 * (path.heading_rad[1:] + path.heading_rad[:-1])
    assert np.abs(np.angle(np.exp(1j * (chord_heading - mid_heading)))).max() < 1e-3
    assert np.allclose(np.gradient(path.heading_rad, path.s_m), path.curvature_1_m, atol=0.05 * np.abs(path.curvature_1_m).max())
    assert np.abs(np.diff(path.curvature_1_m)).max() < 0.05 * np.abs(path.curvature_1_m).max()
    assert path.curvature_1_m[0] == 0.0 and path.curvature_1_m[-1] == 0.0


def test_path_passes_through_its_waypoints_and_ends_at_the_goal():
    waypoints = [(0.3, 0.75), (1.5, 1.2), (2.7, 0.4)]
    path = _path(waypoints, obstacles=())
    assert np.allclose(path.xy_m[0], waypoints[0]) and np.allclose(path.xy_m[-1], waypoints[-1], atol=1e-6)
    # A rounded corner leaves the vertex by a few mm at most; the corner polyline keeps the waypoint.
    assert any(np.allclose(v, waypoints[1]) for v in path.corners_xy_m)
    assert _distance_to_polyline(np.asarray([waypoints[1]]), path.xy_m).min() < 0.03


def test_curvature_respects_the_turn_radius_where_the_legs_are_long_enough():
    path = _path([(0.3, 0.3), (1.5, 0.3), (1.5, 1.2)], obstacles=())
    assert 1.0 / np.abs(path.curvature_1_m).max() >= 0.2 * (1 - 1e-6)


def test_a_goal_walled_in_by_obstacles_is_infeasible_with_the_clearance_named():
    wall = tuple(CircleObstacle((2.2, y), 0.1) for y in np.linspace(0.0, 1.5, 9))
    with pytest.raises(InfeasibleScenario) as caught:
        _path([(0.3, 0.75), (2.7, 0.75)], obstacles=wall)
    assert "no collision-free path" in str(caught.value) and "binding limit: obstacle clearance" in str(caught.value)


def test_pair_rear_robot_behind_the_start_must_fit_in_the_arena():
    """The pair's rear robot sits behind the start: a start near the wall leaves no room for it."""
    with pytest.raises(InfeasibleScenario, match="from a wall"):
        _path([(0.1, 0.75), (2.0, 0.75)], obstacles=(), offsets=(-0.095, 0.095))
    assert math.isfinite(_path([(0.3, 0.75), (2.0, 0.75)], obstacles=(), offsets=(-0.095, 0.095)).length_m)


def test_the_largest_fitting_turn_leaves_the_straight_share_at_the_turn_radius():
    """A corner turned by ``largest_fitting_turn_rad(leg, R)`` between two legs of ``leg`` keeps
    its 1 / R peak curvature and leaves about a fifth of each leg straight; a larger turn would
    have to tighten the corner."""
    from planner.path import largest_fitting_turn_rad

    leg, radius = 0.5, 1.5
    turn = largest_fitting_turn_rad(leg, radius)
    corner = np.array([0.3 + leg, 0.75])
    goal = corner + leg * np.array([math.cos(turn), math.sin(turn)])
    path = plan_path(ARENA, (), [(0.3, 0.75), tuple(corner), tuple(goal)], footprint_radius_m=FOOTPRINT,
                     clearance_m=CLEARANCE, min_turn_radius_m=radius)
    assert 1.0 / np.abs(path.curvature_1_m).max() == pytest.approx(radius, rel=1e-3)
    straight = path.s_m[np.abs(path.curvature_1_m) == 0.0]
    assert straight.min() == 0.0 and np.sum(straight < 0.5 * path.length_m) > 0
    first_bend = path.s_m[np.flatnonzero(path.curvature_1_m != 0.0)[0]]
    assert first_bend == pytest.approx(0.2 * leg, abs=0.01)
    wider = largest_fitting_turn_rad(leg, 0.5 * radius)
    assert wider > turn


def test_the_undocked_bench_stretch_keeps_the_routes_corner_radius():
    """planner.bench.planner.bench_scenario cuts the undocked route's 24 degree bend to what fits
    the stretch at the pair's 1.5 m corner radius, so the stretch asks no tighter turn of the pair
    than the shipped route."""
    from planner.bench.planner import bench_scenario
    from planner.pipeline import plan_geometry
    from planner.transport_rig import UNDOCKED_MIN_TURN_RADIUS_M

    for leg in (0.5, 1.0):
        path = plan_geometry(bench_scenario("undocked", leg, 0.05))
        assert 1.0 / np.abs(path.curvature_1_m).max() == pytest.approx(UNDOCKED_MIN_TURN_RADIUS_M, rel=1e-3)
        assert path.length_m == pytest.approx(leg, rel=0.01)
