"""Where each robot of the rig drives while the rig's midpoint follows the path.

The path (planner.path) is the midpoint's, the bead's nominal place. Each robot sits ``offset_m``
ahead of the midpoint on the rig's axis (planner.transport_rig.robot_slots: a pair's leader behind,
its follower ahead facing back) and drives a course of its own, described per metre of the
midpoint's travel ``s``:

- ``single``: the robot is the midpoint.
- ``docked``: the pair is one rigid body; each robot faces along the pair's heading, so in a turn
  its wheels skid sideways (the magnets hold the pair together).
- ``undocked``: each robot on its own wheels, at the same place on the rig's axis as when docked,
  so the follower's board stays on the leader's board axis (the standing wave needs the two
  boards face to face; a follower that trails the leader along the path instead sits about
  D^2 kappa / 2 to the side in a turn, 12 mm at 1.5 m radius for D = 0.19 m, more than the trap's
  usable offset on the trajectory optimisation's short stretches), and rolling without skidding:
  it faces along its own velocity. A point ``o`` ahead of the midpoint moves by t + o kappa n per
  metre (t, n the path's unit tangent and normal), so the robot heads
  ``theta + atan(o kappa)`` and covers ``sigma = sqrt(1 + (o kappa)^2)`` metres per metre. The two
  boards then turn against each other by about D kappa (0.13 rad at 1.5 m radius), within the
  formation's heading tolerance (planner.ocp_problem.OcpLimits.formation_rad).

``wheel_kinematics`` turns a course and the midpoint's motion (s, s_dot, s_ddot) into the wheels'
travel, speed and acceleration; the speed profile, the trajectory optimisation's reference and
the plan's start poses all use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.path import Path, robot_positions_m

FORMATIONS = ("single", "docked", "undocked")


@dataclass(frozen=True)
class RobotCourse:
    """One robot's course, sampled at the path's arc lengths ``s_m`` (the midpoint's)."""

    s_m: np.ndarray
    xy_m: np.ndarray
    """(n, 2) the robot's centre."""
    heading_rad: np.ndarray
    """Where the robot faces (unwrapped; a backward-driving robot faces against its travel)."""
    distance_m: np.ndarray
    """The robot's own travel along its course since the midpoint's s = 0 (signed with s)."""
    speed_ratio: np.ndarray
    """sigma: the robot's speed along its course per unit of the midpoint's speed."""
    dspeed_ratio_1_m: np.ndarray
    """d sigma / ds."""
    turn_1_m: np.ndarray
    """d heading / ds: the robot's yaw rate per unit of the midpoint's speed."""
    dturn_1_m2: np.ndarray
    """d^2 heading / ds^2."""

    def at(self, s_m) -> dict[str, np.ndarray]:
        """Every field at arc lengths ``s_m`` (linear interpolation of the samples)."""
        s = np.asarray(s_m, dtype=float)
        out = {"xy_m": np.stack([np.interp(s, self.s_m, self.xy_m[:, 0]), np.interp(s, self.s_m, self.xy_m[:, 1])], axis=-1)}
        for name in ("heading_rad", "distance_m", "speed_ratio", "dspeed_ratio_1_m", "turn_1_m", "dturn_1_m2"):
            out[name] = np.interp(s, self.s_m, getattr(self, name))
        return out


def robot_course(path: Path, offset_m: float, backward: bool, formation: str) -> RobotCourse:
    """The course of a robot ``offset_m`` ahead of the midpoint in ``formation`` (module docstring)."""
    if formation not in FORMATIONS:
        raise ValueError(f"formation = {formation!r}: allowed: {', '.join(FORMATIONS)}")
    s = np.asarray(path.s_m, float)
    theta = np.unwrap(np.asarray(path.heading_rad, float))
    kappa, dkappa, d2kappa = (np.asarray(x, float) for x in (path.curvature_1_m, path.dcurvature_1_m2, path.d2curvature_1_m3))
    xy = robot_positions_m(path, s, offset_m)
    if formation == "undocked" and offset_m != 0.0:
        lean = offset_m * kappa
        heading = theta + np.arctan(lean)
        sigma = np.sqrt(1.0 + lean**2)
        dsigma = offset_m * lean * dkappa / sigma
        grow = 1.0 + lean**2
        turn = kappa + offset_m * dkappa / grow
        dturn = dkappa + offset_m * d2kappa / grow - 2.0 * offset_m**2 * lean * dkappa**2 / grow**2
        steps = 0.5 * (sigma[1:] + sigma[:-1]) * np.diff(s)
        distance = np.concatenate([[0.0], np.cumsum(steps)])
        distance -= np.interp(0.0, s, distance)
    else:
        heading, sigma, dsigma, turn, dturn, distance = theta, np.ones_like(s), np.zeros_like(s), kappa, dkappa, s.copy()
    if backward:
        heading = heading + math.pi
    return RobotCourse(s, xy, heading, distance, sigma, dsigma, turn, dturn)


def wheel_kinematics(s_m, speed_m_s, accel_m_s2, course: RobotCourse, half_wheel_base_m: float,
                     backward: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Travel, speed and acceleration (n, 2) of a robot's (right, left) wheels, each in the robot's
    own forward direction, as the midpoint moves at s, s_dot, s_ddot along the path.

    The robot moves at sigma s_dot along its course and turns at psi' s_dot (sigma, psi' the
    course's speed ratio and turn), so its wheels run at ``+-sigma s_dot + h psi' s_dot`` and
    accelerate at ``+-(sigma s_ddot + sigma' s_dot^2) + h (psi' s_ddot + psi'' s_dot^2)`` (minus
    for a robot facing back, h the half wheel base, + for the right wheel and - for the left);
    their travel is the course's distance plus h times the heading turned since the first sample."""
    sign = -1.0 if backward else 1.0
    s, v, a = (np.asarray(x, float) for x in (s_m, speed_m_s, accel_m_s2))
    at = course.at(s)
    sides = np.array([1.0, -1.0])
    h = half_wheel_base_m
    turned = at["heading_rad"] - at["heading_rad"].reshape(-1)[0]
    travel = sign * at["distance_m"][:, None] + sides * h * turned[:, None]
    speed = sign * (at["speed_ratio"] * v)[:, None] + sides * h * (at["turn_1_m"] * v)[:, None]
    accel = (sign * (at["speed_ratio"] * a + at["dspeed_ratio_1_m"] * v * v)[:, None]
             + sides * h * (at["turn_1_m"] * a + at["dturn_1_m2"] * v * v)[:, None])
    return travel, speed, accel


def wheel_gains(course: RobotCourse, s_m, half_wheel_base_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Each wheel's speed per unit of the midpoint's speed, sigma +- h psi' (n, 2), and its
    derivative along s (n, 2): a wheel runs at gain x s_dot and accelerates at
    gain x s_ddot + dgain x s_dot^2 (the sign of a backward robot does not change the magnitudes)."""
    at = course.at(s_m)
    sides = np.array([1.0, -1.0])
    h = half_wheel_base_m
    gain = at["speed_ratio"][:, None] + sides * h * at["turn_1_m"][:, None]
    dgain = at["dspeed_ratio_1_m"][:, None] + sides * h * at["dturn_1_m2"][:, None]
    return gain, dgain
