"""Offline joint trajectory optimisation: every limit at every node, consistency, solver agreement, infeasibility."""

from __future__ import annotations

import re

import numpy as np
import pytest

from acoustics.reduced import build_reduced_model
from acoustics.rigs import make_rig
from planner.path import InfeasibleScenario, plan_path
from planner.pipeline import robot_courses
from planner.scenario import parse_scenario
from planner.speed_profile import ProfileLimits, speed_profile
from planner.trajectory_optimisation import OptimisationSettings, optimise_trajectory
from planner.trap_constraints import TrapConstraints
from planner.transport_rig import MIN_TURN_RADIUS_M, ROBOT_FOOTPRINT_RADIUS_M, robot_slots
from robots.kinematics import integrate_poses, wheel_speeds_to_twist
from robots.mona import MONA

ROUTES = {
    "single": {"start": {"x_m": 0.4, "y_m": 0.5}, "waypoints": [[1.0, 0.5]], "goal": {"x_m": 1.4, "y_m": 0.8}},
    "docked": {"start": {"x_m": 0.4, "y_m": 0.75}, "goal": {"x_m": 1.2, "y_m": 0.75}},
    "undocked": {"start": {"x_m": 0.4, "y_m": 0.5}, "waypoints": [[1.0, 0.5]], "goal": {"x_m": 1.3, "y_m": 1.0}},
    "docked_corner": {"start": {"x_m": 0.4, "y_m": 0.5}, "waypoints": [[0.9, 0.5]], "goal": {"x_m": 0.9, "y_m": 1.0}},
}


def _scenario(kind, route=None):
    rig = {"kind": "single"} if kind == "single" else {"kind": "pair", "docking": kind}
    trap = {"type": "twin"} if kind == "single" else {"type": "standing"}
    return parse_scenario({"name": kind, "rig": rig, "trap": trap, "route": ROUTES[route or kind]})


@pytest.fixture(scope="module")
def models():
    return {name: build_reduced_model(make_rig(name), grid=3, holdout=4)
            for name in ("single", "pair")}


def _plan_inputs(kind, models, route=None):
    scenario = _scenario(kind, route)
    trap = models["single" if kind == "single" else "pair"]
    slots = robot_slots(scenario)
    waypoints = [(scenario.route.start.x_m, scenario.route.start.y_m), *scenario.route.waypoints,
                 (scenario.route.goal.x_m, scenario.route.goal.y_m)]
    path = plan_path(scenario.arena, scenario.obstacles, waypoints, footprint_radius_m=ROBOT_FOOTPRINT_RADIUS_M,
                     clearance_m=scenario.route.clearance_m, min_turn_radius_m=MIN_TURN_RADIUS_M,
                     robot_offsets_m=tuple(s.offset_m for s in slots))
    # Trap ranges for the profile: the usable acceleration at the nominal place along the travel
    # direction (board x for the single board, board z for the pair) and across it.
    bounds = np.asarray(TrapConstraints(trap).rows(np.zeros(3), np.zeros(3))).ravel()
    along, across = (0, 1) if kind == "single" else (2, 0)
    limits = scenario.limits
    profile_limits = ProfileLimits(0.95 * limits.wheel_speed_m_s, 0.95 * limits.accel_m_s2, 0.95 * limits.jerk_m_s3,
                                   0.5 * MONA.wheel_base_m, (-bounds[3 + along], bounds[along]),
                                   (-bounds[3 + across], bounds[across]))
    profile = speed_profile(path, profile_limits, robot_courses(scenario, path))
    return scenario, path, profile, trap


@pytest.mark.parametrize("kind", ["single", "docked"])
def test_optimised_trajectory_respects_every_limit_at_every_node(kind, models):
    """Wheel speeds, accelerations and jerks of every robot, the trap offsets (usable box) and the
    holding and lag limits (evaluated directly from the reduced model) hold at every node; the rig
    starts and ends at rest at the route's ends with the trap at its nominal place."""
    scenario, path, profile, trap = _plan_inputs(kind, models)
    result = optimise_trajectory(scenario, path, profile, trap)
    limits, eps = scenario.limits, 1e-7
    assert np.max(np.abs(result.wheel_speed_m_s)) <= limits.wheel_speed_m_s + eps
    assert np.max(np.abs(result.wheel_accel_m_s2)) <= limits.accel_m_s2 + eps
    assert np.max(np.abs(result.wheel_jerk_m_s3)) <= limits.jerk_m_s3 + eps
    assert np.all(trap.contains(result.offset_m))
    s = scenario.trap.safety_factor
    d, a = result.offset_m, result.trap_accel_board_m_s2
    capture = trap.evaluate("capture_radius", d)
    for i, axis in enumerate("xyz"):
        lag_bound = s * capture * trap.evaluate(f"stiffness_{axis}", d) / trap.bead_mass_kg
        assert np.all(a[:, i] <= np.minimum(s * trap.evaluate(f"holding_accel_pos_{axis}", d), lag_bound) + eps)
        assert np.all(-a[:, i] <= np.minimum(s * trap.evaluate(f"holding_accel_neg_{axis}", d), lag_bound) + eps)
    assert result.holding_margin.min() >= 1.0 - s
    for k in (0, -1):
        np.testing.assert_allclose(result.wheel_speed_m_s[k], 0.0, atol=1e-9)
        np.testing.assert_allclose(result.offset_m[k], 0.0, atol=1e-9)
    goal = np.array([scenario.route.goal.x_m, scenario.route.goal.y_m])
    start = np.array([scenario.route.start.x_m, scenario.route.start.y_m])
    np.testing.assert_allclose(result.trap_world_m[0, :2], start, atol=1e-6)
    np.testing.assert_allclose(result.trap_world_m[-1, :2], goal, atol=1e-6)
    assert result.solver["status"] == "converged"


def test_knots_integrate_to_the_poses(models):
    """Integrating each robot's wheel speeds with robots.kinematics reproduces the optimised poses,
    and the wheel travel is the integral of the wheel speed (exact per stage for constant jerk)."""
    scenario, path, profile, trap = _plan_inputs("single", models)
    result = optimise_trajectory(scenario, path, profile, trap)
    fine = 20
    t = np.linspace(0.0, result.times_s[-1], (result.times_s.size - 1) * fine + 1)
    k = np.minimum(np.searchsorted(result.times_s, t, side="right") - 1, result.times_s.size - 2)
    tau = t - result.times_s[k]
    v = result.wheel_speed_m_s[k, 0] + result.wheel_accel_m_s2[k, 0] * tau[:, None] \
        + 0.5 * result.wheel_jerk_m_s3[k, 0] * tau[:, None] ** 2
    mid = 0.5 * (v[1:] + v[:-1])
    twist = wheel_speeds_to_twist(mid[:, 0], mid[:, 1])
    poses = integrate_poses(result.robot_poses[0, 0], twist[0], twist[1], t[1] - t[0])
    np.testing.assert_allclose(poses[::fine, :2], result.robot_poses[:, 0, :2], atol=2e-4)
    travel = np.concatenate([np.zeros((1, 2)), np.cumsum(mid * (t[1] - t[0]), axis=0)])
    np.testing.assert_allclose(travel[::fine], result.wheel_travel_m[:, 0], atol=1e-6)


def test_gauss_newton_and_ipopt_find_the_same_optimum(models):
    """The default solver (Gauss-Newton SQP with HPIPM) and ipopt on the same NLP agree on the
    optimal cost and trajectory: an independent check of the solver."""
    scenario, path, profile, trap = _plan_inputs("docked", models)
    settings = OptimisationSettings(max_stages=60)
    ours = optimise_trajectory(scenario, path, profile, trap, settings)
    theirs = optimise_trajectory(scenario, path, profile, trap, OptimisationSettings(max_stages=60, solver="ipopt"))
    assert ours.solver["cost"] == pytest.approx(theirs.solver["cost"], rel=1e-4)
    np.testing.assert_allclose(ours.wheel_speed_m_s, theirs.wheel_speed_m_s, atol=1e-4)


def test_undocked_pair_rounds_a_bend_keeping_its_formation(models):
    """Two undocked robots 0.19 m apart round a 0.2 m radius bend (where following the path would
    turn them 0.95 rad against each other) by leaving the path a little: every node keeps the
    formation within its limits (2 cm, 0.35 rad), and the trap reaches the goal."""
    scenario, path, profile, trap = _plan_inputs("undocked", models)
    result = optimise_trajectory(scenario, path, profile, trap)
    poses = result.robot_poses
    heading_error = np.angle(np.exp(1j * (poses[:, 1, 2] - poses[:, 0, 2] - np.pi)))
    assert np.max(np.abs(heading_error)) <= 0.35 + 1e-6
    spacing = np.linalg.norm(poses[:, 1, :2] - poses[:, 0, :2], axis=1)
    assert np.max(np.abs(spacing - spacing[0])) <= 2 * 0.02
    np.testing.assert_allclose(result.trap_world_m[-1, :2], [1.3, 1.0], atol=1e-6)


def test_a_corner_too_sharp_for_the_docked_pair_is_reported_with_the_skid_limit(models):
    """A rigid docked pair turns only by skidding its wheels sideways (robots.pair); a 90 degree
    corner taken at the profile's pace needs more skid than allowed: the optimisation reports the
    scenario infeasible and names the skid limit."""
    scenario, path, profile, trap = _plan_inputs("docked", models, route="docked_corner")
    with pytest.raises(InfeasibleScenario, match="skid"):
        optimise_trajectory(scenario, path, profile, trap, OptimisationSettings(max_iterations=15))


def test_unknown_solver_is_refused():
    with pytest.raises(ValueError, match="solver = 'osqp'"):
        OptimisationSettings(solver="osqp")


@pytest.mark.parametrize("field, value, fragment", [
    ("fallback_solver", "snopt", "fallback_solver = 'snopt': allowed: None or gauss_newton"),
    ("first_solver_iterations", -1, "first_solver_iterations = -1: allowed: None or an integer >= 0"),
])
def test_fallback_settings_are_validated(field, value, fragment):
    """A fallback solver must be one of SOLVERS (or None), the first solver's iteration cap >= 0."""
    with pytest.raises(ValueError, match=re.escape(fragment)):
        OptimisationSettings(**{field: value})
