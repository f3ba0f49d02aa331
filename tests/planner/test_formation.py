"""Robots' courses in the rig's formation (planner.formation): the wheels' motion is consistent with
itself, and a robot that drives its wheels as the course says stays at its place in the formation."""

from __future__ import annotations

import numpy as np
import pytest

from planner.formation import robot_course, wheel_kinematics
from planner.path import plan_path
from planner.scenario import Arena
from robots.kinematics import integrate_poses, wheel_speeds_to_twist
from robots.mona import MONA

H = 0.5 * MONA.wheel_base_m
SPACING_HALF_M = 0.095


def _bent_path():
    """The undocked scenario's kind of route: a straight run, a 24 degree bend of 0.5 m radius, a straight run."""
    return plan_path(Arena(), (), [(0.4, 0.5), (1.0, 0.5), (1.6, 0.77)], footprint_radius_m=0.07, clearance_m=0.02,
                     min_turn_radius_m=0.5, robot_offsets_m=(-SPACING_HALF_M, SPACING_HALF_M))


def _motion(path, samples=4001):
    """The midpoint along the path at s(t) = L (u - sin(2 pi u) / (2 pi)), u = t / T: from rest to rest."""
    duration = 12.0
    t = np.linspace(0.0, duration, samples)
    u = t / duration
    L = path.length_m
    s = L * (u - np.sin(2 * np.pi * u) / (2 * np.pi))
    v = L / duration * (1 - np.cos(2 * np.pi * u))
    a = L / duration**2 * 2 * np.pi * np.sin(2 * np.pi * u)
    return t, s, v, a


@pytest.mark.parametrize("formation, offset, backward", [
    ("single", 0.0, False), ("docked", -SPACING_HALF_M, False), ("undocked", -SPACING_HALF_M, False),
    ("undocked", SPACING_HALF_M, True)])
def test_wheel_travel_speed_and_acceleration_are_consistent_derivatives(formation, offset, backward):
    """Each wheel's travel is the time integral of its speed and its speed that of its acceleration
    (trapezoids over the bend), and the wheels differ by the robot's yaw rate times the wheel base.
    The corner's curvature has a kink in its second derivative, so an undocked wheel's acceleration
    steps by a few mm/s^2 at the corner's ends, which the 2 mm samples smear over one interval:
    0.3 mm/s of the integral over the bend (the tolerance is 0.5 mm/s), against 12 mm/s that
    leaving out the curvature's second derivative would."""
    path = _bent_path()
    course = robot_course(path, offset, backward, formation)
    t, s, v, a = _motion(path)
    travel, speed, accel = wheel_kinematics(s, v, a, course, H, backward)
    dt = t[1] - t[0]
    scale = np.abs(speed).max()

    def integral(rate):
        return np.concatenate([np.zeros((1, 2)), np.cumsum(0.5 * (rate[1:] + rate[:-1]) * dt, axis=0)])

    np.testing.assert_allclose(travel - travel[0], integral(speed), atol=1e-5 * path.length_m)
    np.testing.assert_allclose(speed - speed[0], integral(accel), atol=2e-3 * scale)
    yaw_rate = np.gradient(course.at(s)["heading_rad"], dt)
    np.testing.assert_allclose(speed[:, 0] - speed[:, 1], 2 * H * yaw_rate, atol=2e-3 * scale)


@pytest.mark.parametrize("offset, backward", [(-SPACING_HALF_M, False), (SPACING_HALF_M, True)])
def test_an_undocked_robot_driving_its_wheels_stays_on_the_rig_axis_without_skidding(offset, backward):
    """Integrating the unicycle (robots.kinematics) from the course's start with the course's wheel
    speeds keeps the robot at its place ``offset`` ahead of the midpoint along the midpoint's
    heading through the bend (within 0.2 mm), and it faces along its own velocity: the course is
    a motion two wheels can make, with the follower's board on the leader's board axis."""
    path = _bent_path()
    course = robot_course(path, offset, backward, "undocked")
    t, s, v, a = _motion(path)
    _, speed, _ = wheel_kinematics(s, v, a, course, H, backward)
    start = course.at(np.array([0.0]))
    pose0 = np.array([*start["xy_m"][0], start["heading_rad"][0]])
    mid = 0.5 * (speed[1:] + speed[:-1])
    twist_v, twist_omega = wheel_speeds_to_twist(mid[:, 0], mid[:, 1], MONA)
    poses = integrate_poses(pose0, twist_v, twist_omega, t[1] - t[0])
    at = path.at(s)
    heading = at["heading_rad"]
    expected = at["xy_m"] + offset * np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    assert np.linalg.norm(poses[:, :2] - expected, axis=1).max() < 2e-4
    # No skid: the robot's velocity lies along its facing (or against it, driving backward).
    velocity = np.gradient(poses[:, :2], t, axis=0)
    sideways = -np.sin(poses[:, 2]) * velocity[:, 0] + np.cos(poses[:, 2]) * velocity[:, 1]
    assert np.abs(sideways).max() < 1e-3 * np.abs(v).max()


def test_undocked_robots_turn_their_boards_against_each_other_by_the_spacing_times_curvature():
    """In the bend (radius R = 0.5 m) the leader behind heads theta - atan(o / R) and the follower
    ahead theta + atan(o / R) + pi: their boards turn apart by 2 atan(o / R), about 0.38 rad."""
    path = _bent_path()
    leader = robot_course(path, -SPACING_HALF_M, False, "undocked")
    follower = robot_course(path, SPACING_HALF_M, True, "undocked")
    bend = np.argmax(np.abs(path.curvature_1_m))
    radius = 1.0 / abs(path.curvature_1_m[bend])
    difference = follower.heading_rad[bend] - leader.heading_rad[bend] - np.pi
    assert abs(difference) == pytest.approx(2 * np.arctan(SPACING_HALF_M / radius), rel=1e-9)
    assert radius == pytest.approx(0.5, rel=0.02)
    # On the straight runs the two face each other exactly.
    assert follower.heading_rad[0] - leader.heading_rad[0] == pytest.approx(np.pi, abs=1e-12)
