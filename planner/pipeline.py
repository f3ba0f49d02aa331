"""Offline planning, scenario to plan: ``plan_transport`` runs the five planning steps.

1. path (planner.path): collision-free, curvature-continuous, through the waypoints;
2. speed profile (planner.speed_profile): time-optimal under wheel and trap limits, OSQP;
3. joint trajectory optimisation of wheel speeds and trap offsets (planner.trajectory_optimisation,
   CasADi), warm-started from step 2 (``PlanningSettings.optimise``), retried with ipopt when the
   first solver fails (``summary["trajectory_solver"]`` names the one that succeeded). Should no
   solver find a feasible trajectory, the plan follows the step-2 profile with the trap at its
   nominal place (itself a plan within every limit) and the summary's
   ``steps.trajectory_optimisation.failure`` says why;
4. resampling (planner.smoothing): ruckig follows the trajectory's knots, every ``knot_period_s``,
   into jerk-limited wheel setpoints at the board rate, from which the robots' expected poses are
   integrated (robots.kinematics) and the command-rate setpoints taken;
5. the plan (planner.plan_file): trap offsets and the quantised drive of every board at the board
   rate, the predicted bead path (trap position plus the rest offset under gravity and the
   mass-spring lag under acceleration, from acoustics' reduced trap model) and the holding
   margin over time.

Every trap limit comes from planner.transport_rig.trap_model: acoustics' reduced Gor'kov model with
its forces derated for the bead's size (``summary["force_derating"]``, acoustics/validity.py).

The speed profile is planned within ``profile_margin`` of the wheel limits so that ruckig, which
enforces the full limits exactly, has room to follow it. ``check_plan`` lists every constraint a
plan breaks at any sample; ``plan_transport`` raises ``InfeasibleScenario`` rather than return a
plan that breaks one.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache

import jax
import jax.numpy as jnp
import numpy as np

from acoustics.quantise import amplitude_to_duty, phase_to_level
from acoustics.reduced import ReducedTrapModel
from acoustics.traps import TrapLayout, layout_phases, trap_layout
from planner.formation import RobotCourse, robot_course, wheel_kinematics
from planner.path import InfeasibleScenario, Path, clearance_to_walls_m, obstacle_distance_m, plan_path
from planner.plan_file import BoardTrack, Plan, RobotTrack
from planner.scenario import Scenario, scenario_to_mapping
from planner.smoothing import DofLimits, Setpoints, resample
from planner.speed_profile import ProfileLimits, SpeedProfile, dominant_limit, speed_profile
from planner.mpc import trap_settings_from_scenario
from planner.trajectory_optimisation import OptimisationSettings, optimise_trajectory
from planner.trap_constraints import TrapConstraints
from planner.transport_rig import (ROBOT_FOOTPRINT_RADIUS_M, acoustic_rig, force_derating, formation, holding_range_m_s2,
                                   min_turn_radius_m, nominal_trap, nominal_trap_board_m, robot_slots, trap_kind, trap_model,
                                   travel_axes_board)
from robots.kinematics import integrate_poses, wheel_speeds_to_twist, world_T_robot
from robots.mona import MONA


@dataclass(frozen=True)
class PlanningSettings:
    """Settings of offline planning (defaults are what the shipped scenarios use)."""

    knot_period_s: float = 0.1
    """Spacing of the knots ruckig follows: about the time the jerk limit needs to change the
    acceleration fully (0.25 m/s^2 at 2.5 m/s^3), so neighbouring knots are jerk-consistent."""
    profile_margin: float = 0.95
    """Share of the wheel speed, acceleration and jerk limits the speed profile may use."""
    min_turn_radius_m: float | None = None
    """Corner radius the path aims for; None: the rig's (planner.transport_rig.min_turn_radius_m)."""
    pose_tolerance_m: float = 0.002
    """How far the resampled robots may stray towards an obstacle or wall beyond the path's clearance."""
    optimise: bool = True
    """Run step 3 (joint trajectory optimisation); without it the plan follows the speed profile
    with the trap at its nominal place."""
    optimisation: OptimisationSettings = field(default_factory=OptimisationSettings)
    """Settings of step 3 (planner.trajectory_optimisation: solver, fallback solver, iterations)."""
    offset_speed_m_s: float = 0.2
    """Speed limit of the trap offset's own motion (phases move it; the robots set the pace)."""
    offset_jerk_m_s3: float = 50.0


@dataclass(frozen=True)
class Knots:
    """A trajectory to resample: per robot the two wheels' travel, speed and acceleration (K, R, 2)
    (right, left, each in its own robot's forward direction), and the trap offset in the leader's
    board frame with its rate and acceleration (K, 3)."""

    times_s: np.ndarray
    wheel_travel_m: np.ndarray
    wheel_speed_m_s: np.ndarray
    wheel_accel_m_s2: np.ndarray
    offset_m: np.ndarray
    offset_rate_m_s: np.ndarray
    offset_accel_m_s2: np.ndarray


def _path_waypoints(scenario: Scenario) -> list[tuple[float, float]]:
    route = scenario.route
    return [(route.start.x_m, route.start.y_m), *route.waypoints, (route.goal.x_m, route.goal.y_m)]


def plan_geometry(scenario: Scenario, settings: PlanningSettings = PlanningSettings()) -> Path:
    """Step 1: the bead's path, with the robots' stretches checked against obstacles and walls."""
    slots = robot_slots(scenario)
    path = plan_path(scenario.arena, scenario.obstacles, _path_waypoints(scenario),
                     footprint_radius_m=ROBOT_FOOTPRINT_RADIUS_M, clearance_m=scenario.route.clearance_m,
                     min_turn_radius_m=settings.min_turn_radius_m or min_turn_radius_m(scenario),
                     robot_offsets_m=tuple(s.offset_m for s in slots))
    for name, pose, s_at in (("start", scenario.route.start, 0.0), ("goal", scenario.route.goal, path.length_m)):
        if pose.yaw_rad is None:
            continue
        heading = float(path.at(s_at)["heading_rad"])
        if abs(math.remainder(pose.yaw_rad - heading, 2.0 * math.pi)) > math.radians(1.0):
            raise ValueError(f"route.{name}.yaw_rad = {pose.yaw_rad:g}: the path {'leaves' if name == 'start' else 'reaches'} "
                             f"the {name} heading {heading:.4f} rad; allowed: omit it or give that heading "
                             "(turns on the spot are not planned)")
    return path


def profile_limits(scenario: Scenario, model: ReducedTrapModel, margin: float = PlanningSettings.profile_margin) -> ProfileLimits:
    """Step 2's limits: ``margin`` of the wheel limits and the nominal trap's holding range along
    the direction of travel and across it (planner.transport_rig.holding_range_m_s2)."""
    trap = nominal_trap(model)
    tangent, normal = travel_axes_board(scenario)
    limits = scenario.limits
    return ProfileLimits(
        wheel_speed_m_s=margin * limits.wheel_speed_m_s,
        wheel_accel_m_s2=margin * limits.accel_m_s2,
        wheel_jerk_m_s3=margin * limits.jerk_m_s3,
        half_wheel_base_m=0.5 * MONA.wheel_base_m,
        tangential_accel_range_m_s2=holding_range_m_s2(trap, tangent, scenario.trap.safety_factor),
        normal_accel_range_m_s2=holding_range_m_s2(trap, normal, scenario.trap.safety_factor),
    )


def robot_courses(scenario: Scenario, path: Path) -> tuple[RobotCourse, ...]:
    """Every robot's course along the path in the rig's formation (planner.formation), leader first."""
    return tuple(robot_course(path, slot.offset_m, slot.backward, formation(scenario)) for slot in robot_slots(scenario))


def knots_from_profile(scenario: Scenario, path: Path, profile: SpeedProfile, period_s: float) -> Knots:
    """Knots of the speed profile every ``period_s``: wheel states of every robot
    (planner.transport_rig.wheel_kinematics), zero trap offset."""
    count = max(int(math.ceil(profile.duration_s / period_s)), 1)
    times = np.linspace(0.0, profile.duration_s, count + 1)
    sample = profile.sample(times)
    s, v, a = sample["s_m"], sample["speed_m_s"], sample["accel_m_s2"]
    h = 0.5 * MONA.wheel_base_m
    slots = robot_slots(scenario)
    travel = np.empty((len(times), len(slots), 2))
    speed = np.empty_like(travel)
    accel = np.empty_like(travel)
    for r, (slot, course) in enumerate(zip(slots, robot_courses(scenario, path))):
        travel[:, r], speed[:, r], accel[:, r] = wheel_kinematics(s, v, a, course, h, slot.backward)
    zeros = np.zeros((len(times), 3))
    return Knots(times, travel, speed, accel, zeros, zeros.copy(), zeros.copy())


def resample_knots(scenario: Scenario, knots: Knots, offset_accel_m_s2: float, settings: PlanningSettings) -> Setpoints:
    """Step 4: one ruckig instance over every wheel and the three offset axes, at the board rate."""
    robots = knots.wheel_travel_m.shape[1]
    limits = scenario.limits
    wheels = 2 * robots
    dof_limits = DofLimits(
        max_velocity=np.array([limits.wheel_speed_m_s] * wheels + [settings.offset_speed_m_s] * 3),
        max_acceleration=np.array([limits.accel_m_s2] * wheels + [offset_accel_m_s2] * 3),
        max_jerk=np.array([limits.jerk_m_s3] * wheels + [settings.offset_jerk_m_s3] * 3),
    )
    flat = lambda wheels_array, offsets: np.concatenate([wheels_array.reshape(len(knots.times_s), -1), offsets], axis=1)  # noqa: E731
    return resample(knots.times_s, flat(knots.wheel_travel_m, knots.offset_m), flat(knots.wheel_speed_m_s, knots.offset_rate_m_s),
                    flat(knots.wheel_accel_m_s2, knots.offset_accel_m_s2), dof_limits, scenario.timing.board_rate_hz)


def keep_offsets_in_box(setpoints: Setpoints, model: ReducedTrapModel, first_offset_dof: int) -> Setpoints:
    """Setpoints whose trap offsets stay inside the trap model's usable box.

    Following knots on the box's faces, ruckig can overshoot them by a fraction of a millimetre.
    Each offset axis is then scaled about zero (the nominal place, where the transport starts and
    ends) just enough to fit: a uniform scale keeps the motion smooth and only lowers its speed,
    acceleration and jerk, where clipping would put a kink in it."""
    offsets = setpoints.position[:, first_offset_dof:]
    scale = np.ones(offsets.shape[1])
    for axis in range(offsets.shape[1]):
        high, low = offsets[:, axis].max(), offsets[:, axis].min()
        if high > model.offset_high_m[axis]:
            scale[axis] = min(scale[axis], model.offset_high_m[axis] / high)
        if low < model.offset_low_m[axis]:
            scale[axis] = min(scale[axis], model.offset_low_m[axis] / low)
    if np.all(scale == 1.0):
        return setpoints
    factor = np.concatenate([np.ones(first_offset_dof), scale])
    return Setpoints(setpoints.times_s, setpoints.position * factor, setpoints.velocity * factor,
                     setpoints.acceleration * factor, setpoints.rate_hz, setpoints.lateness_s)


def _start_poses(scenario: Scenario, path: Path) -> list[np.ndarray]:
    starts = [course.at(np.array([0.0])) for course in robot_courses(scenario, path)]
    return [np.array([*at["xy_m"][0], at["heading_rad"][0]]) for at in starts]


def robot_poses(start_pose: np.ndarray, right_m_s: np.ndarray, left_m_s: np.ndarray, dt_s: float) -> np.ndarray:
    """Poses (n, 3) integrated from wheel speeds sampled every ``dt_s`` (constant twist of the
    mean of neighbouring samples over each step; exact arcs)."""
    v, omega = wheel_speeds_to_twist(0.5 * (right_m_s[1:] + right_m_s[:-1]), 0.5 * (left_m_s[1:] + left_m_s[:-1]), MONA)
    return integrate_poses(start_pose, v, omega, dt_s)


PHASE_CHUNK_FRAMES = 2048
"""Frames synthesised per call of the batched kernel: a fixed size (the last chunk padded), so the
kernel is compiled once per board count rather than once per plan length."""


@lru_cache(maxsize=1)
def _batched_layout_phases():
    """acoustics.traps.layout_phases over a leading frame axis of board poses (B, 4, 4) and
    targets (3,), the boards' transducers (B, C, 3 in their own frames) placed per frame."""
    def one_frame(poses, target, local, signatures, wavenumber):
        transducers = jnp.einsum("bij,bcj->bci", poses[:, :3, :3], local) + poses[:, None, :3, 3]
        return layout_phases(TrapLayout(transducers, signatures, wavenumber), target)

    return jax.jit(jax.vmap(one_frame, in_axes=(0, 0, None, None, None)))


def board_phases(scenario: Scenario, board0_T_boards: np.ndarray, targets_board0_m: np.ndarray) -> np.ndarray:
    """Phases (frames, boards, channels) in radians that put the trap at the targets, given each
    board's pose in board 0's frame per frame (frames, boards, 4, 4).

    acoustics.traps' synthesis itself: ``trap_layout`` (the trap's signatures, calibration phase
    offsets included) and ``layout_phases`` (phi = -k d + sigma), batched over frames with
    jax.vmap in float64, with board 0's frame as the world."""
    rig = acoustic_rig(scenario)
    layout = trap_layout(rig, trap_kind(scenario), world_T_boards=np.broadcast_to(np.eye(4), (rig.board_count, 4, 4)))
    local = np.stack([board.positions_board_m() for board in rig.boards])  # (B, C, 3)
    kernel = _batched_layout_phases()
    frames = len(targets_board0_m)
    out = np.empty((frames, rig.board_count, local.shape[1]))
    with jax.enable_x64(True):
        signatures, wavenumber = jnp.asarray(np.asarray(layout.signatures_rad, float)), jnp.asarray(float(layout.wavenumber_rad_m))
        local_j = jnp.asarray(local)
        for start in range(0, frames, PHASE_CHUNK_FRAMES):
            chunk = slice(start, min(start + PHASE_CHUNK_FRAMES, frames))
            poses, targets = board0_T_boards[chunk], targets_board0_m[chunk]
            pad = PHASE_CHUNK_FRAMES - len(targets)
            if pad:
                poses = np.concatenate([poses, np.repeat(poses[-1:], pad, axis=0)])
                targets = np.concatenate([targets, np.repeat(targets[-1:], pad, axis=0)])
            phases = kernel(jnp.asarray(poses), jnp.asarray(targets), local_j, signatures, wavenumber)
            out[chunk] = np.asarray(phases)[:PHASE_CHUNK_FRAMES - pad]
    return np.mod(out, 2.0 * math.pi)


def _rotate(rotations: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """R_k v_k for rotations (n, 3, 3) and vectors (n, 3)."""
    return (rotations * vectors[:, None, :]).sum(axis=-1)


def _second_difference(values: np.ndarray, dt_s: float) -> np.ndarray:
    """d^2/dt^2 of samples (n, ...) by central differences, one-sided at the ends."""
    out = np.empty_like(values)
    out[1:-1] = (values[2:] - 2.0 * values[1:-1] + values[:-2]) / dt_s**2
    out[0], out[-1] = out[1], out[-2]
    return out


def trap_response(scenario: Scenario, model: ReducedTrapModel, offsets_m: np.ndarray,
                  accel_board_m_s2: np.ndarray) -> dict[str, np.ndarray]:
    """What the reduced trap model predicts for a trap at offsets d (n, 3) accelerating by a (n, 3)
    (board frame), from planner.trap_constraints' ``margins`` (the constraints' own definitions):
    the bead's place relative to the trap's nominal place (rest offset under gravity minus the
    mass-spring lag m a / k), the holding margin and the lag fraction (largest |lag_i| over the
    capture radius)."""
    margins = TrapConstraints(model, trap_settings_from_scenario(scenario)).margins(offsets_m, accel_board_m_s2)
    rest = np.stack([model.evaluate(f"rest_offset_{a}", offsets_m) for a in "xyz"], axis=-1)
    return {
        "bead_board_m": offsets_m + rest - margins["lag_m"],
        "holding_margin": margins["holding_margin"],
        "lag_fraction": margins["lag_fraction"],
    }


def plan_lag_fraction(plan: Plan, model: ReducedTrapModel) -> np.ndarray:
    """The predicted lag's largest component over the capture radius at every command sample,
    recovered from the plan's own arrays: in the leader board's frame, the bead's rest place (the
    trap plus the model's rest offset at the planned offset) minus the predicted bead."""
    leader, board = plan.robots[0], plan.boards[0]
    world_T_board = world_T_robot(leader.pose) @ board.robot_T_board
    rotation_t, origin = np.swapaxes(world_T_board[:, :3, :3], -1, -2), world_T_board[:, :3, 3]
    to_board = lambda world: _rotate(rotation_t, world - origin)  # noqa: E731
    offsets = board.offset_board_m
    rest = np.stack([model.evaluate(f"rest_offset_{a}", offsets) for a in "xyz"], axis=-1)
    lag = to_board(plan.trap_world_m) + rest - to_board(plan.bead_world_m)
    return np.abs(lag).max(axis=1) / model.evaluate("capture_radius", offsets)


def check_plan(plan: Plan, scenario: Scenario, model: ReducedTrapModel | None = None,
               pose_tolerance_m: float = PlanningSettings.pose_tolerance_m) -> list[str]:
    """Every constraint the plan breaks, at which sample; empty if it respects all of them.

    Wheel speed, acceleration (first differences of the command-rate speeds) and jerk (second
    differences) against the limits; the holding margin against 1 - safety factor; the predicted
    lag (``plan_lag_fraction``) inside the lag safety share of the capture radius
    (planner.trap_constraints, the scenario's safety factor); the trap offsets against the
    reduced model's usable box; every robot's footprint against the walls and the obstacles,
    with the route's clearance less ``pose_tolerance_m``. ``model`` is the scenario's
    (planner.transport_rig.trap_model, derated) when not given.
    """
    if model is None:
        model = trap_model(scenario)
    found = []
    limits = scenario.limits
    dt = 1.0 / plan.command_rate_hz
    for robot in plan.robots:
        for wheel in ("right", "left"):
            v = getattr(robot, f"wheel_speed_{wheel}_m_s")
            checks = (("speed", np.abs(v), limits.wheel_speed_m_s, "m/s"),
                      ("acceleration", np.abs(np.diff(v)) / dt, limits.accel_m_s2, "m/s^2"),
                      ("jerk", np.abs(np.diff(v, 2)) / dt**2, limits.jerk_m_s3, "m/s^3"))
            for what, values, limit, unit in checks:
                worst = int(np.argmax(values)) if len(values) else 0
                if len(values) and values[worst] > limit * (1.0 + 1e-6) + 1e-9:
                    found.append(f"{robot.name} {wheel} wheel {what} {values[worst]:.4g} {unit} > {limit:g} at sample {worst}")
    floor = 1.0 - scenario.trap.safety_factor
    worst = int(np.argmin(plan.holding_margin))
    if plan.holding_margin[worst] < floor - 1e-9:
        found.append(f"holding margin {plan.holding_margin[worst]:.4f} < {floor:g} at sample {worst}")
    lag_limit = trap_settings_from_scenario(scenario).lag_safety
    lag = plan_lag_fraction(plan, model)
    worst = int(np.argmax(lag))
    if lag[worst] > lag_limit * (1.0 + 1e-6) + 1e-9:
        found.append(f"predicted lag {lag[worst]:.4f} of the capture radius > {lag_limit:g} at sample {worst}")
    for board in plan.boards[:1]:
        outside = np.flatnonzero(~model.contains(board.offset_board_m))
        if outside.size:
            found.append(f"trap offset {board.offset_board_m[outside[0]]} m outside the usable box at sample {outside[0]}")
    keep = ROBOT_FOOTPRINT_RADIUS_M + scenario.route.clearance_m - pose_tolerance_m
    for robot in plan.robots:
        xy = robot.pose[:, :2]
        walls = clearance_to_walls_m(xy, scenario.arena)
        if walls.min() < keep:
            i = int(np.argmin(walls))
            found.append(f"{robot.name} {walls[i]:.3f} m from a wall at sample {i}, needs {keep:.3f} m")
        for index, obstacle in enumerate(scenario.obstacles):
            distance = obstacle_distance_m(xy, obstacle)
            if distance.min() < keep:
                i = int(np.argmin(distance))
                found.append(f"{robot.name} {distance[i]:.3f} m from obstacles[{index}] at sample {i}, needs {keep:.3f} m")
    return found


def plan_transport(scenario: Scenario, settings: PlanningSettings = PlanningSettings()) -> Plan:
    """Plan the scenario's transport (steps 1 to 5); ``InfeasibleScenario`` names what prevents it."""
    started = time.perf_counter()
    steps: dict[str, dict] = {}

    clock = time.perf_counter()
    path = plan_geometry(scenario, settings)
    steps["path"] = {"time_s": time.perf_counter() - clock, "length_m": path.length_m,
                     "corners": int(len(path.corners_xy_m) - 2)}

    clock = time.perf_counter()
    model = trap_model(scenario)
    steps["trap_model"] = {"time_s": time.perf_counter() - clock, "all_trapped": model.all_trapped, "warning": model.warning}

    clock = time.perf_counter()
    limits = profile_limits(scenario, model, settings.profile_margin)
    target = scenario.limits.target_mean_speed_m_s
    profile = speed_profile(path, limits, robot_courses(scenario, path), target)
    steps["speed_profile"] = {"time_s": time.perf_counter() - clock, **profile.solver, "duration_s": profile.duration_s,
                              "binding_limit": dominant_limit(profile)}

    clock = time.perf_counter()
    knots, optimised = None, {"used": False, "time_s": 0.0}
    if settings.optimise:
        try:
            trajectory = optimise_trajectory(scenario, path, profile, model, settings.optimisation)
        except InfeasibleScenario as error:
            # The speed profile is itself a feasible plan: keep it, and say why step 3 did not help.
            optimised = {"used": False, "failure": str(error), "time_s": time.perf_counter() - clock}
        else:
            knots = Knots(trajectory.times_s, trajectory.wheel_travel_m, trajectory.wheel_speed_m_s, trajectory.wheel_accel_m_s2,
                          trajectory.offset_m, trajectory.offset_rate_m_s, trajectory.offset_accel_m_s2)
            optimised = {"used": True, "time_s": time.perf_counter() - clock, **trajectory.solver}
    if knots is None:
        knots = knots_from_profile(scenario, path, profile, settings.knot_period_s)
    steps["trajectory_optimisation"] = optimised

    clock = time.perf_counter()
    offset_accel = min(abs(v) for v in (*limits.tangential_accel_range_m_s2, *limits.normal_accel_range_m_s2))
    setpoints = keep_offsets_in_box(resample_knots(scenario, knots, offset_accel, settings), model,
                                    2 * knots.wheel_travel_m.shape[1])
    steps["resampling"] = {"time_s": time.perf_counter() - clock, "knots": int(len(knots.times_s)),
                           "lateness_s": setpoints.lateness_s}

    clock = time.perf_counter()
    plan = assemble_plan(scenario, path, model, setpoints, steps, profile)
    steps["plan"] = {"time_s": time.perf_counter() - clock}
    plan.summary["trajectory_solver"] = optimised.get("name", "none") if optimised["used"] else "none"
    plan.summary["force_derating"] = force_derating(scenario)
    plan.summary["planning_time_s"] = time.perf_counter() - started
    violations = check_plan(plan, scenario, model, settings.pose_tolerance_m)
    if violations:
        raise InfeasibleScenario(f"infeasible: the plan breaks a limit: {violations[0]}"
                                 + (f" (and {len(violations) - 1} more)" if len(violations) > 1 else ""))
    return plan


def assemble_plan(scenario: Scenario, path: Path, model: ReducedTrapModel, setpoints: Setpoints, steps: dict,
                  profile: SpeedProfile) -> Plan:
    """Step 5: poses, board drives, bead prediction and margins from the board-rate setpoints."""
    slots = robot_slots(scenario)
    board_dt = 1.0 / scenario.timing.board_rate_hz
    ratio = int(round(scenario.timing.board_rate_hz / scenario.timing.command_rate_hz))
    # Pad to a whole number of command periods, at rest at the goal.
    frames = len(setpoints.times_s)
    total = ((frames - 1 + ratio - 1) // ratio) * ratio + 1
    pad = lambda array: np.concatenate([array, np.repeat(array[-1:], total - frames, axis=0)])  # noqa: E731
    velocity = pad(setpoints.velocity)
    velocity[frames:] = 0.0
    offsets = pad(setpoints.position[:, 2 * len(slots):])
    poses = []
    for r, start in enumerate(_start_poses(scenario, path)):
        poses.append(robot_poses(start, velocity[:, 2 * r], velocity[:, 2 * r + 1], board_dt))
    world_T_boards = np.stack([world_T_robot(pose) @ slot.robot_T_board for pose, slot in zip(poses, slots)], axis=1)
    board0_T_world = np.linalg.inv(world_T_boards[:, 0])
    board0_T_boards = board0_T_world[:, None] @ world_T_boards

    nominal = nominal_trap_board_m(scenario)
    targets = nominal + offsets
    phases = board_phases(scenario, board0_T_boards, targets)
    phase_levels = phase_to_level(phases)
    # Every trap here drives all transducers at full amplitude.
    duty_levels = np.broadcast_to(amplitude_to_duty(np.ones(phases.shape[1:])), phases.shape)

    trap_world = _rotate(world_T_boards[:, 0, :3, :3], targets) + world_T_boards[:, 0, :3, 3]
    accel_world = _second_difference(trap_world, board_dt)
    accel_board = _rotate(np.swapaxes(world_T_boards[:, 0, :3, :3], -1, -2), accel_world)
    command = slice(0, total, ratio)
    response = trap_response(scenario, model, offsets[command], accel_board[command])
    bead_board = nominal + response["bead_board_m"]
    rotation, origin = world_T_boards[command, 0, :3, :3], world_T_boards[command, 0, :3, 3]
    bead_world = _rotate(rotation, bead_board) + origin

    robots = tuple(RobotTrack(slot.name, slot.role, pose[command], velocity[command, 2 * r], velocity[command, 2 * r + 1])
                   for r, (slot, pose) in enumerate(zip(slots, poses)))
    boards = []
    for b, slot in enumerate(slots):
        board_T_board0 = np.linalg.inv(board0_T_boards[command, b])
        offset_b = _rotate(board_T_board0[:, :3, :3], targets[command]) + board_T_board0[:, :3, 3]
        # The nominal place in this board's frame, at the formation the plan starts in.
        nominal_b = board_T_board0[0, :3, :3] @ nominal + board_T_board0[0, :3, 3]
        boards.append(BoardTrack(f"board-{slot.name}", slot.name, slot.robot_T_board, nominal_b, offset_b - nominal_b,
                                 phase_levels[:, b], duty_levels[:, b]))
    times = np.arange(len(robots[0].pose)) / scenario.timing.command_rate_hz
    speed = np.linalg.norm(np.diff(trap_world[command], axis=0), axis=1) * scenario.timing.command_rate_hz
    step = max(int(round(0.01 / (path.s_m[1] - path.s_m[0]))), 1)
    summary = {
        "duration_s": float(times[-1]),
        "length_m": path.length_m,
        "mean_speed_m_s": path.length_m / float(times[-1]),
        "peak_speed_m_s": float(speed.max()) if speed.size else 0.0,
        "min_holding_margin": float(response["holding_margin"].min()),
        "max_lag_fraction": float(response["lag_fraction"].max()),
        "binding_limit": dominant_limit(profile, include_target=True),
        "planning_time_s": 0.0,
        "trap_model_warning": model.warning,
        "steps": steps,
    }
    return Plan(
        scenario=scenario_to_mapping(scenario),
        command_rate_hz=scenario.timing.command_rate_hz,
        board_rate_hz=scenario.timing.board_rate_hz,
        times_s=times,
        robots=robots,
        boards=tuple(boards),
        trap_world_m=trap_world[command],
        bead_world_m=bead_world,
        holding_margin=response["holding_margin"],
        path_xy_m=path.xy_m[::step],
        summary=summary,
    )
