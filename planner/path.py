"""A collision-free path for the bead's nominal place: through the waypoints, around the obstacles.

Step 1 of offline planning. The route (start, waypoints, goal) is joined leg by leg; a leg that
would bring a robot closer to an obstacle than its footprint plus the clearance takes the shortest
detour through a visibility graph of the obstacles, each inflated by the footprint, the clearance
and a small margin for the corner rounding below. The corners of the resulting polyline are
rounded so that the curvature is continuous (a wheel-speed jump needs infinite acceleration): the
heading turns by the corner's angle along a quintic "smootherstep" over a length chosen so the
curvature stays below ``1 / min_turn_radius_m``; such a corner is symmetric about the corner's
bisector, so it joins both straight legs exactly. The finished path is checked against the true
inflated obstacles and the arena at every sample; failing that, ``InfeasibleScenario`` names what
blocks it.

For a pair the path is the midpoint's; the robots drive ahead of and behind it (along the path
when undocked, along the midpoint's heading when docked), so the path is extended straight
before the start and after the goal by the robots' distance from the midpoint, and every robot's
footprint is checked along its stretch.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from planner.scenario import Arena, CircleObstacle, Obstacle


class InfeasibleScenario(ValueError):
    """The scenario is valid but cannot be planned; the message names the binding limit."""


CORNER_MARGIN_M = 0.01
"""Extra inflation of the obstacles for the visibility graph: rounded corners cut inside the
polyline's corners by a few millimetres at most; the final check uses the true inflation."""
CIRCLE_SIDES = 16
SAMPLE_SPACING_M = 0.002
"""Spacing of the path's samples (the speed profile uses a coarser grid)."""


def _smootherstep(u):
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def _smootherstep_slope(u):
    return 30.0 * u * u * (1.0 - u) ** 2


def _smootherstep_curve(u):
    return 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u)


def _smootherstep_third(u):
    return 60.0 * (1.0 - 6.0 * u + 6.0 * u * u)


@dataclass(frozen=True)
class Path:
    """A planar path sampled every ``SAMPLE_SPACING_M`` (or finer), with its heading and curvature.

    ``s_m`` runs from 0 at the route's start to ``length_m`` at its goal.
    """

    s_m: np.ndarray
    xy_m: np.ndarray
    heading_rad: np.ndarray
    curvature_1_m: np.ndarray
    """Signed curvature dheading/ds (positive: turning left)."""
    dcurvature_1_m2: np.ndarray
    """d curvature / ds, which sets the wheels' acceleration difference in a turn."""
    d2curvature_1_m3: np.ndarray
    """d^2 curvature / ds^2 (a robot off the path, planner.formation, turns with d curvature / ds)."""
    length_m: float
    """Length of the midpoint's path from start to goal."""
    corners_xy_m: np.ndarray
    """The polyline before rounding: start, detour vertices and waypoints, goal."""

    def at(self, s_m) -> dict[str, np.ndarray]:
        """Position, heading and curvature at arc lengths ``s_m`` (linear interpolation of the samples)."""
        s = np.asarray(s_m, dtype=float)
        return {
            "xy_m": np.stack([np.interp(s, self.s_m, self.xy_m[:, 0]), np.interp(s, self.s_m, self.xy_m[:, 1])], axis=-1),
            "heading_rad": np.interp(s, self.s_m, self.heading_rad),
            "curvature_1_m": np.interp(s, self.s_m, self.curvature_1_m),
            "dcurvature_1_m2": np.interp(s, self.s_m, self.dcurvature_1_m2),
            "d2curvature_1_m3": np.interp(s, self.s_m, self.d2curvature_1_m3),
        }


def obstacle_distance_m(points_xy: np.ndarray, obstacle: Obstacle) -> np.ndarray:
    """Distance from points (..., 2) to the obstacle's outline (0 inside)."""
    points = np.asarray(points_xy, dtype=float)
    centre = np.asarray(obstacle.centre_m)
    if isinstance(obstacle, CircleObstacle):
        return np.maximum(np.linalg.norm(points - centre, axis=-1) - obstacle.radius_m, 0.0)
    c, s = math.cos(obstacle.yaw_rad), math.sin(obstacle.yaw_rad)
    local = (points - centre) @ np.array([[c, -s], [s, c]])
    excess = np.maximum(np.abs(local) - 0.5 * np.asarray(obstacle.size_m), 0.0)
    return np.linalg.norm(excess, axis=-1)


def clearance_to_walls_m(points_xy: np.ndarray, arena: Arena) -> np.ndarray:
    """Signed distance from points to the nearest wall (negative outside the arena)."""
    p = np.asarray(points_xy, dtype=float)
    return np.minimum.reduce([p[..., 0], arena.length_m - p[..., 0], p[..., 1], arena.width_m - p[..., 1]])


def _segment_obstacle_distance_m(a: np.ndarray, b: np.ndarray, obstacle: Obstacle) -> float:
    """Distance between the segment a-b and the obstacle (0 if they touch)."""
    if isinstance(obstacle, CircleObstacle):
        centre = np.asarray(obstacle.centre_m)
        ab = b - a
        u = np.clip(np.dot(centre - a, ab) / max(np.dot(ab, ab), 1e-18), 0.0, 1.0)
        return max(float(np.linalg.norm(a + u * ab - centre)) - obstacle.radius_m, 0.0)
    # Box: in its own frame the distance is attained at an end of the segment, at a box corner,
    # or is zero where the segment crosses the box.
    c, s = math.cos(obstacle.yaw_rad), math.sin(obstacle.yaw_rad)
    rotation = np.array([[c, -s], [s, c]])
    centre = np.asarray(obstacle.centre_m)
    la, lb = (a - centre) @ rotation, (b - centre) @ rotation
    half = 0.5 * np.asarray(obstacle.size_m)
    if _segment_hits_box(la, lb, half):
        return 0.0
    best = min(float(np.linalg.norm(np.maximum(np.abs(p) - half, 0.0))) for p in (la, lb))
    ab = lb - la
    for corner in ((half[0], half[1]), (-half[0], half[1]), (half[0], -half[1]), (-half[0], -half[1])):
        corner = np.asarray(corner)
        u = np.clip(np.dot(corner - la, ab) / max(np.dot(ab, ab), 1e-18), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(la + u * ab - corner)))
    return best


def _segment_hits_box(a: np.ndarray, b: np.ndarray, half: np.ndarray) -> bool:
    """Slab test: does the segment a-b cross the axis-aligned box [-half, half]?"""
    low, high = 0.0, 1.0
    d = b - a
    for axis in range(2):
        if abs(d[axis]) < 1e-15:
            if abs(a[axis]) > half[axis]:
                return False
            continue
        t1, t2 = (-half[axis] - a[axis]) / d[axis], (half[axis] - a[axis]) / d[axis]
        low, high = max(low, min(t1, t2)), min(high, max(t1, t2))
        if low > high:
            return False
    return True


def _inflated_polygon(obstacle: Obstacle, inflation_m: float) -> np.ndarray:
    """Vertices of a polygon enclosing the obstacle inflated by ``inflation_m`` (its edges touch it)."""
    centre = np.asarray(obstacle.centre_m)
    if isinstance(obstacle, CircleObstacle):
        radius = (obstacle.radius_m + inflation_m) / math.cos(math.pi / CIRCLE_SIDES)
        angles = (np.arange(CIRCLE_SIDES) + 0.5) * 2.0 * math.pi / CIRCLE_SIDES
        return centre + radius * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    # A rounded rectangle: each quarter-circle corner enclosed by two vertices.
    half = 0.5 * np.asarray(obstacle.size_m)
    c, s = math.cos(obstacle.yaw_rad), math.sin(obstacle.yaw_rad)
    rotation = np.array([[c, -s], [s, c]])
    vertices = []
    reach = inflation_m / math.cos(math.pi / 8.0)
    for sx, sy, start in ((1, 1, 0.0), (-1, 1, 0.5 * math.pi), (-1, -1, math.pi), (1, -1, 1.5 * math.pi)):
        corner = np.array([sx * half[0], sy * half[1]])
        for angle in (start + math.pi / 8.0, start + 3.0 * math.pi / 8.0):
            vertices.append(corner + reach * np.array([math.cos(angle), math.sin(angle)]))
    return centre + np.asarray(vertices) @ rotation.T


def _leg_is_clear(a: np.ndarray, b: np.ndarray, obstacles: tuple[Obstacle, ...], keep_m: float) -> bool:
    return all(_segment_obstacle_distance_m(a, b, o) >= keep_m - 1e-12 for o in obstacles)


def _shortest_detour(a: np.ndarray, b: np.ndarray, obstacles: tuple[Obstacle, ...], arena: Arena,
                     keep_m: float, wall_keep_m: float) -> list[np.ndarray] | None:
    """The shortest polyline from a to b through the visibility graph, or None if there is none."""
    nodes = [a, b]
    plan_inflation = keep_m + CORNER_MARGIN_M
    for obstacle in obstacles:
        for vertex in _inflated_polygon(obstacle, plan_inflation):
            if clearance_to_walls_m(vertex, arena) < wall_keep_m + CORNER_MARGIN_M:
                continue
            if any(obstacle_distance_m(vertex, o) < plan_inflation - 1e-9 for o in obstacles):
                continue
            nodes.append(vertex)
    count = len(nodes)
    best = [math.inf] * count
    previous = [-1] * count
    best[0] = 0.0
    queue = [(0.0, 0)]
    while queue:
        cost, i = heapq.heappop(queue)
        if cost > best[i]:
            continue
        if i == 1:
            break
        for j in range(1, count):
            if j == i:
                continue
            step = float(np.linalg.norm(nodes[j] - nodes[i]))
            if cost + step >= best[j] or not _leg_is_clear(nodes[i], nodes[j], obstacles, keep_m):
                continue
            best[j] = cost + step
            previous[j] = i
            heapq.heappush(queue, (best[j], j))
    if not math.isfinite(best[1]):
        return None
    chain = [1]
    while chain[-1] != 0:
        chain.append(previous[chain[-1]])
    return [nodes[i] for i in reversed(chain)]


def _corner_shape(turn_rad: float, samples: int) -> tuple[np.ndarray, float]:
    """Unit-length corner (heading 0 at entry): points (samples, 2) and tangent length per unit length.

    The tangent length t (distance from the corner's entry to the polyline vertex along the entry
    leg) is, by the corner's symmetry about the bisector, |D| / (2 cos(turn / 2)) where D is the
    chord of the corner.
    """
    u = np.linspace(0.0, 1.0, samples)
    heading = turn_rad * _smootherstep(u)
    step = np.diff(u)
    cos_mid = 0.5 * (np.cos(heading[1:]) + np.cos(heading[:-1]))
    sin_mid = 0.5 * (np.sin(heading[1:]) + np.sin(heading[:-1]))
    points = np.zeros((samples, 2))
    points[1:, 0] = np.cumsum(cos_mid * step)
    points[1:, 1] = np.cumsum(sin_mid * step)
    chord = float(np.linalg.norm(points[-1]))
    return points, chord / (2.0 * math.cos(0.5 * turn_rad))


def largest_fitting_turn_rad(leg_m: float, min_turn_radius_m: float, straight_share: float = 0.2) -> float:
    """The largest turn whose rounded corner at ``min_turn_radius_m`` (``_round_corners``) leaves
    ``straight_share`` of two legs of ``leg_m`` each straight (bisection on the corner's shape)."""
    low, high = 0.0, math.radians(179.0)
    for _ in range(40):
        turn = 0.5 * (low + high)
        _, tangent_per_length = _corner_shape(turn, 65)
        if 1.875 * turn * min_turn_radius_m * tangent_per_length <= (1.0 - straight_share) * leg_m:
            low = turn
        else:
            high = turn
    return low


def _round_corners(vertices: list[np.ndarray], min_turn_radius_m: float, shrink: dict[int, float]):
    """Samples (s, xy, heading, curvature, dcurvature, d2curvature) of the polyline with rounded
    corners, and the arc-length span of each rounded corner keyed by its vertex index."""
    legs = [vertices[i + 1] - vertices[i] for i in range(len(vertices) - 1)]
    lengths = [float(np.linalg.norm(leg)) for leg in legs]
    headings = [math.atan2(leg[1], leg[0]) for leg in legs]
    corners: dict[int, tuple[float, float, float]] = {}
    for k in range(1, len(vertices) - 1):
        turn = math.remainder(headings[k] - headings[k - 1], 2.0 * math.pi)
        if abs(turn) < 1e-9:
            continue
        if abs(turn) > math.radians(179.0):
            raise InfeasibleScenario(f"route: the path doubles back at ({vertices[k][0]:.3f}, {vertices[k][1]:.3f}) m; "
                                     "allowed: turns below 179 deg")
        _, tangent_per_length = _corner_shape(turn, 65)
        # The curvature peaks at 1.875 turn / length (the smootherstep's slope peaks at 15/8).
        wanted_length = 1.875 * abs(turn) * min_turn_radius_m
        share_prev = 1.0 if k == 1 else 0.5
        share_next = 1.0 if k == len(vertices) - 2 else 0.5
        tangent = min(wanted_length * tangent_per_length, share_prev * lengths[k - 1], share_next * lengths[k])
        tangent *= shrink.get(k, 1.0)
        corners[k] = (turn, tangent / tangent_per_length, tangent)
    s_parts, xy_parts, heading_parts, curv_parts, dcurv_parts, d2curv_parts = [], [], [], [], [], []
    spans: dict[int, tuple[float, float]] = {}
    s_now = 0.0
    last = len(lengths) - 1
    for k, leg_length in enumerate(lengths):
        direction = legs[k] / leg_length
        trim_start = corners[k][2] if k in corners else 0.0
        trim_end = corners[k + 1][2] if k + 1 in corners else 0.0
        straight = max(leg_length - trim_start - trim_end, 0.0)
        start_point = vertices[k] + trim_start * direction
        n = max(int(math.ceil(straight / SAMPLE_SPACING_M)), 1)
        u = np.linspace(0.0, straight, n + 1)
        u = u if k == last else u[:-1]
        s_parts.append(s_now + u)
        xy_parts.append(start_point + u[:, None] * direction)
        heading_parts.append(np.full(u.shape, headings[k]))
        curv_parts.append(np.zeros(u.shape))
        dcurv_parts.append(np.zeros(u.shape))
        d2curv_parts.append(np.zeros(u.shape))
        s_now += straight
        if k + 1 in corners:
            turn, length, _ = corners[k + 1]
            n = max(int(math.ceil(length / SAMPLE_SPACING_M)), 8)
            shape, _ = _corner_shape(turn, 8 * n + 1)
            u = np.linspace(0.0, 1.0, n + 1)[:-1]
            c, s = math.cos(headings[k]), math.sin(headings[k])
            entry = vertices[k + 1] - trim_end * direction
            s_parts.append(s_now + length * u)
            xy_parts.append(entry + length * shape[:-1:8] @ np.array([[c, s], [-s, c]]))
            heading_parts.append(headings[k] + turn * _smootherstep(u))
            curv_parts.append(turn / length * _smootherstep_slope(u))
            dcurv_parts.append(turn / length**2 * _smootherstep_curve(u))
            d2curv_parts.append(turn / length**3 * _smootherstep_third(u))
            spans[k + 1] = (s_now, s_now + length)
            s_now += length
    return (np.concatenate(s_parts), np.concatenate(xy_parts), np.unwrap(np.concatenate(heading_parts)),
            np.concatenate(curv_parts), np.concatenate(dcurv_parts), np.concatenate(d2curv_parts), spans)


def _route_polyline(points: list[np.ndarray], obstacles: tuple[Obstacle, ...], arena: Arena,
                    keep_m: float, wall_keep_m: float) -> list[np.ndarray]:
    vertices = [points[0]]
    for a, b in zip(points[:-1], points[1:]):
        if np.linalg.norm(b - a) < 1e-9:
            continue
        if _leg_is_clear(a, b, obstacles, keep_m):
            leg = [a, b]
        else:
            leg = _shortest_detour(a, b, obstacles, arena, keep_m, wall_keep_m)
            if leg is None:
                raise InfeasibleScenario(
                    f"infeasible: no collision-free path from ({a[0]:.3f}, {a[1]:.3f}) m to ({b[0]:.3f}, {b[1]:.3f}) m: binding limit: "
                    f"obstacle clearance (robot footprint + route.clearance_m = {keep_m:.3f} m) in the arena")
        vertices.extend(leg[1:])
    if len(vertices) < 2:
        raise InfeasibleScenario("route: start and goal coincide; allowed: a goal away from the start")
    # Drop vertices where the polyline goes straight on: they are not corners.
    kept = [vertices[0]]
    for k in range(1, len(vertices) - 1):
        before, after = vertices[k] - kept[-1], vertices[k + 1] - vertices[k]
        cross = before[0] * after[1] - before[1] * after[0]
        if abs(cross) > 1e-12 * np.linalg.norm(before) * np.linalg.norm(after) or np.dot(before, after) < 0:
            kept.append(vertices[k])
    kept.append(vertices[-1])
    return kept


def robot_positions_m(path: Path, s_mid_m: np.ndarray, offset_m: float) -> np.ndarray:
    """Centre of a robot ``offset_m`` ahead of the midpoint along the midpoint's heading: a pair's
    robots keep their places on the rig's axis, docked or not (planner.formation)."""
    at = path.at(s_mid_m)
    heading = at["heading_rad"]
    return at["xy_m"] + offset_m * np.stack([np.cos(heading), np.sin(heading)], axis=-1)


def path_violations(path: Path, obstacles: tuple[Obstacle, ...], arena: Arena, robot_offsets_m: tuple[float, ...],
                    keep_m: float, wall_keep_m: float) -> list[tuple[float, str]]:
    """Where (midpoint arc length) and why a robot's footprint comes too close to an obstacle or a wall."""
    found = []
    s_mid = path.s_m
    for offset in robot_offsets_m:
        xy = robot_positions_m(path, s_mid, offset)
        walls = clearance_to_walls_m(xy, arena)
        for i in np.flatnonzero(walls < wall_keep_m - 1e-9)[:1]:
            found.append((float(s_mid[i]), f"a robot comes {walls[i]:.3f} m from a wall at ({xy[i, 0]:.3f}, {xy[i, 1]:.3f}) m, "
                                           f"needs {wall_keep_m:.3f} m"))
        for index, obstacle in enumerate(obstacles):
            distance = obstacle_distance_m(xy, obstacle)
            for i in np.flatnonzero(distance < keep_m - 1e-9)[:1]:
                found.append((float(s_mid[i]), f"a robot comes {distance[i]:.3f} m from obstacles[{index}] at "
                                               f"({xy[i, 0]:.3f}, {xy[i, 1]:.3f}) m, needs {keep_m:.3f} m"))
    return found


def plan_path(arena: Arena, obstacles: tuple[Obstacle, ...], waypoints_xy_m: list[tuple[float, float]], *,
              footprint_radius_m: float, clearance_m: float, min_turn_radius_m: float,
              robot_offsets_m: tuple[float, ...] = (0.0,)) -> Path:
    """The midpoint's path from the first point to the last through the others, clear of obstacles.

    ``robot_offsets_m``: offsets of each robot's centre ahead of the midpoint along its heading (a
    single robot: (0,); a pair: the leader behind, the follower ahead). Raises ``InfeasibleScenario`` naming the obstacle or wall
    that blocks the way.
    """
    keep = footprint_radius_m + clearance_m
    points = [np.asarray(p, dtype=float) for p in waypoints_xy_m]
    vertices = _route_polyline(points, obstacles, arena, keep, keep)
    reach = max(abs(o) for o in robot_offsets_m)
    shrink: dict[int, float] = {}
    for _ in range(8):
        s, xy, heading, curvature, dcurvature, d2curvature, spans = _round_corners(vertices, min_turn_radius_m, shrink)
        path = Path(s_m=s, xy_m=xy, heading_rad=heading, curvature_1_m=curvature, dcurvature_1_m2=dcurvature,
                    d2curvature_1_m3=d2curvature, length_m=float(s[-1]), corners_xy_m=np.asarray(vertices))
        violations = path_violations(path, obstacles, arena, robot_offsets_m, keep, keep)
        if not violations:
            return path
        culprits = {k for s_bad, _ in violations for k, (s0, s1) in spans.items()
                    if s0 - reach - 1e-9 <= s_bad <= s1 + reach + 1e-9}
        if not culprits:
            break
        for k in culprits:
            shrink[k] = 0.5 * shrink.get(k, 1.0)
    raise InfeasibleScenario(f"infeasible: no collision-free path: {violations[0][1]} (binding limit: obstacle clearance)")
