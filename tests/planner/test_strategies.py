"""Strategy details that the closed-loop tests do not isolate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.strategies import _reversed, _unreverse, timed_reference
from robots.kinematics import integrate_pose, wheel_speeds_to_twist
from robots.tracking import TrackingController


def _backward_arc(v: float = -0.05, omega: float = 0.2, seconds: float = 4.0):
    """A robot driving backward on an arc: poses and wheel speeds every 10 ms."""
    times = np.arange(0.0, seconds, 0.01)
    poses = [np.array([0.0, 0.0, math.pi])]
    for _ in times[1:]:
        poses.append(np.asarray(integrate_pose(poses[-1], v, omega, 0.01), float))
    half = 0.04
    wheels = np.tile([v + omega * half, v - omega * half], (times.size, 1))
    return times, np.array(poses), wheels


def test_a_backward_robot_on_its_reference_gets_its_reference_wheel_speeds():
    """Tracked as a forward robot turned half a turn, the follower's commands map back exactly."""
    times, poses, wheels = _backward_arc()
    tracker = TrackingController(_reversed(timed_reference(times, poses, wheels)))
    state = tracker.initial_state()
    k = 150
    pose = poses[k].copy()
    pose[2] += math.pi
    state, command = tracker.step(state, pose, times[k])
    v, omega = wheel_speeds_to_twist(*_unreverse(command))
    assert v == pytest.approx(-0.05, abs=1e-6) and omega == pytest.approx(0.2, abs=1e-6)


def test_a_backward_robot_off_its_reference_is_steered_back():
    """Closed loop on exact kinematics from 2 cm to the side: the lateral error decays (Kanayama
    is unstable driven in reverse, which the turned-around tracking avoids)."""
    times, poses, wheels = _backward_arc(omega=0.0, seconds=8.0)
    tracker = TrackingController(_reversed(timed_reference(times, poses, wheels)))
    state = tracker.initial_state()
    pose = poses[0] + np.array([0.0, 0.02, 0.0])
    for t in times[:-1]:
        turned = pose.copy()
        turned[2] += math.pi
        state, command = tracker.step(state, turned, t)
        pose = np.asarray(integrate_pose(pose, *wheel_speeds_to_twist(*_unreverse(command)), 0.01), float)
    assert abs(pose[1]) < 2e-3
    assert pose[0] == pytest.approx(poses[-1][0], abs=5e-3)


def _standing_undocked_plan(seconds: float = 3.0):
    """A plan of an undocked pair standing still face to face at the nominal formation, trap at
    the leader board's nominal place (only the fields plan playback reads)."""
    from types import SimpleNamespace

    from planner.sim_plants import start_robot_poses
    from robots.pair import PairGeometry

    geometry = PairGeometry()
    leader, follower = start_robot_poses("undocked", (1.0, 0.75, 0.0), geometry)
    times = np.arange(0.0, seconds, 0.01)
    frames = int(round(seconds * 1000))
    nominal = np.array([0.0, 0.0, 0.05])
    robots = tuple(SimpleNamespace(pose=np.tile(np.asarray(p, float), (times.size, 1)), role=role,
                                   wheel_speed_right_m_s=np.zeros(times.size), wheel_speed_left_m_s=np.zeros(times.size))
                   for p, role in ((leader, "leader"), (follower, "follower")))
    boards = tuple(SimpleNamespace(phase_levels=np.zeros((frames, 64), np.uint8), duty_levels=np.full((frames, 64), 64, np.uint8),
                                   trap_nominal_board_m=nominal, offset_board_m=np.zeros((times.size, 3)))
                   for _ in range(2))
    plan = SimpleNamespace(times_s=times, robots=robots, boards=boards, board_rate_hz=1000.0)
    return plan, geometry, np.asarray(leader, float), np.asarray(follower, float), nominal


def test_undocked_plan_playback_puts_both_boards_trap_on_the_leaders_planned_trap():
    """Plan playback of an undocked pair whose follower stands 3 mm aside and 2 mm closer than
    planned: once the relative-pose filter has settled (5 time constants), both boards' trap
    targets are the same world point, the leader board's planned trap, so the standing wave's node
    sits where the plan wants the bead and not half the follower's error away."""
    from planner.strategies import FORMATION_FILTER_S, PlanStrategy
    from robots.mount import board_world_pose

    plan, geometry, leader, follower, nominal = _standing_undocked_plan()
    strategy = PlanStrategy("undocked", 10, np.stack([nominal, nominal]), plan, geometry)
    moved = follower + np.array([-0.002, 0.003, 0.01])  # follower faces -x: 2 mm closer to the leader
    poses = np.stack([leader, moved])
    for k in range(int(5 * FORMATION_FILTER_S / 0.01)):
        drive = strategy.drive(0.01 * k, _measured(poses), 0.01)
    boards = board_world_pose(poses, geometry.mount)
    world = [boards[b, :3, :3] @ drive.trap_targets_board_m[0, b] + boards[b, :3, 3] for b in range(2)]
    planned = boards[0, :3, :3] @ nominal + boards[0, :3, 3]
    np.testing.assert_allclose(world[0], planned, atol=1e-12)
    np.testing.assert_allclose(world[1], planned, atol=0.01 * 0.0036)  # within 1 % of the error it corrects
    assert drive.phase_levels is None  # synthesised from the targets, not the plan's levels


def test_undocked_plan_playback_filters_motion_capture_noise_out_of_the_follower_trap():
    """With 0.2 mm and 2 mrad of white noise on every measured pose at 100 Hz, the follower's trap
    target moves by less than a fifth of what the raw measurements would move it (sample to
    sample: the filter passes about dt / tau = 2 % of the innovation each step)."""
    from planner.strategies import PlanStrategy, relative_pose, targets_on_boards
    from robots.mount import board_world_pose

    plan, geometry, leader, follower, nominal = _standing_undocked_plan()
    strategy = PlanStrategy("undocked", 1, np.stack([nominal, nominal]), plan, geometry)
    rng = np.random.default_rng(7)
    filtered, raw = [], []
    for k in range(200):
        poses = np.stack([leader, follower]) + rng.standard_normal((2, 3)) * np.array([2e-4, 2e-4, 2e-3])
        filtered.append(strategy.drive(0.01 * k, _measured(poses), 0.01).trap_targets_board_m[0, 1])
        boards = board_world_pose(np.stack([np.zeros(3), relative_pose(poses[0], poses[1])]), geometry.mount)
        raw.append(targets_on_boards(nominal[None], boards)[0, 1])
    jitter = lambda targets: np.linalg.norm(np.diff(np.asarray(targets)[50:], axis=0), axis=1).mean()  # noqa: E731
    assert jitter(filtered) < 0.2 * jitter(raw)


def _measured(poses):
    from planner.mpc import MeasuredState

    return MeasuredState(robot_poses=poses)
