"""Step 3 of offline planning: joint optimisation of the robots' wheels and the trap's offsets.

The transport problem (planner.ocp_problem, the same model, costs and constraints as the online
MPC) over the whole transport: multiple shooting on a grid of stages about ``stage_s`` long over
the speed profile's duration, stage-interleaved variables. The speed profile (step 2) gives the
reference and the warm start: every robot's pose and wheel speeds and accelerations along the
path, the trap at its nominal place. The optimisation keeps the profile's timing (slowed to
``limit_share`` of the limits) and its path (the cost ties the trap to the reference path and the
robots to their reference poses) and makes
the motion jerk-limited and the trap use its offsets where that smooths the bead's path, under
every wheel, holding, lag, offset, skid and formation limit at every node. The rig starts at
rest at the start and ends at rest at the goal with the trap back at its nominal place.

Solvers, chosen by measurement (docs/mpc.md): ``gauss_newton`` (SQP with the Gauss-Newton
Hessian and HPIPM, iterated to convergence; the default), ``ipopt``, ``fatrop``, ``sqpmethod``
(CasADi's, with qrqp). A solve that does not converge or leaves a constraint violated is retried
with ``OptimisationSettings.fallback_solver`` (ipopt by default) from the same warm start; the
result's ``solver["name"]`` says which solver produced it and ``solver["failed_solvers"]`` what
failed before. When every solver fails, ``InfeasibleScenario`` names each one's violated
constraint.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from planner.ocp_model import OcpModel, build_model
from planner.ocp_problem import OcpWeights, TransportOcp
from planner.ocp_solver import GaussNewtonSqp, MultipleShooting, NlpsolSolver
from planner.formation import robot_course, wheel_kinematics
from planner.path import InfeasibleScenario, Path
from planner.mpc import geometry_from_scenario, ocp_limits_from_scenario, trap_settings_from_scenario
from planner.trap_constraints import TrapConstraints
from planner.transport_rig import robot_slots

SOLVERS = ("gauss_newton", "ipopt", "fatrop", "sqpmethod")
OFFLINE_HPIPM = {"iter_max": 200, "mode": "robust"}
"""HPIPM settings offline, where robustness matters more than the last millisecond."""
FEASIBILITY_TOLERANCE = 1e-6
"""Largest constraint violation (in the constraint's own unit) accepted in a solution."""


@dataclass(frozen=True)
class OptimisationSettings:
    """Settings of the trajectory optimisation."""

    stage_s: float = 0.1
    """Target stage length; the stages split the profile's duration evenly."""
    max_stages: int = 150
    """Cap on the number of stages (longer transports get longer stages): setting up HPIPM grows
    with the square of the stage count (measured: 0.19 s at 177 stages, 0.73 s at 350)."""
    solver: str = "gauss_newton"
    """One of SOLVERS: the solver tried first."""
    fallback_solver: str | None = "ipopt"
    """One of SOLVERS, tried from the same warm start when the first solver finds no feasible
    trajectory; None: no second try."""
    max_iterations: int = 50
    """Largest number of SQP (or interior-point) iterations."""
    first_solver_iterations: int | None = None
    """Iteration cap of the first solver only (None: ``max_iterations``). 0 makes it fail at once
    without iterating: that is how the fallback path is exercised (tests, drills)."""
    step_tolerance: float = 1e-7
    """Gauss-Newton SQP: converged when the largest step component is below this..."""
    cost_tolerance: float = 1e-4
    """... or when a feasible iterate's cost changed by less than this (relative) over two steps."""
    integrator: str = "rk4"
    limit_share: float = 0.95
    """Share of the wheel speed, acceleration and jerk limits the plan may use: the rest is left to
    the online MPC's corrections (and to ruckig's resampling). The profile is slowed to fit (its
    duration divided by this share, plus 2 accel / jerk for a jerk-limited start)."""
    weights: OcpWeights = field(default_factory=OcpWeights)

    def __post_init__(self) -> None:
        if not 0 < self.limit_share <= 1:
            raise ValueError(f"limit_share = {self.limit_share!r}: allowed: a fraction in (0, 1]")
        if self.solver not in SOLVERS:
            raise ValueError(f"solver = {self.solver!r}: allowed: {', '.join(SOLVERS)}")
        if self.fallback_solver is not None and self.fallback_solver not in SOLVERS:
            raise ValueError(f"fallback_solver = {self.fallback_solver!r}: allowed: None or {', '.join(SOLVERS)}")
        if self.first_solver_iterations is not None and self.first_solver_iterations < 0:
            raise ValueError(f"first_solver_iterations = {self.first_solver_iterations!r}: allowed: None or an integer >= 0")
        if not self.stage_s > 0:
            raise ValueError(f"stage_s = {self.stage_s!r}: must be positive")


@dataclass(frozen=True)
class OptimisedTrajectory:
    """The optimised trajectory at its nodes (K = stages + 1), fields named as planner.pipeline's
    Knots: per robot (K, R, 2) the wheels' travel, speed and acceleration (right, left, each in
    its own robot's forward direction), the trap offset in the leader's board frame, its rate and
    acceleration (K, 3)."""

    times_s: np.ndarray
    wheel_travel_m: np.ndarray
    wheel_speed_m_s: np.ndarray
    wheel_accel_m_s2: np.ndarray
    offset_m: np.ndarray
    offset_rate_m_s: np.ndarray
    offset_accel_m_s2: np.ndarray
    wheel_jerk_m_s3: np.ndarray
    """(K - 1, R, 2) the jerk on each stage (constant there)."""
    robot_poses: np.ndarray
    """(K, R, 3) every robot's pose."""
    board_offsets_m: np.ndarray
    """(K, boards, 3) the trap's offset from its nominal place in each board's frame."""
    trap_world_m: np.ndarray
    """(K, 3) the trap's position in the world."""
    trap_accel_board_m_s2: np.ndarray
    """(K, 3) the trap's acceleration in the leader's board frame (the stage's, at its start)."""
    holding_margin: np.ndarray
    """(K,) 1 - the largest used fraction of the holding acceleration (planner.trap_constraints)."""
    lag_fraction: np.ndarray
    """(K,) the predicted lag's largest component over the capture radius."""
    states: np.ndarray
    """(K, nx) the model states (planner.ocp_model layout)."""
    inputs: np.ndarray
    """(K - 1, nu) the model inputs."""
    solver: dict
    """name, status, iterations, time_s, cost, max_violation, stages."""


def reference_states(scenario, model: OcpModel, path: Path, profile, times_s: np.ndarray,
                     time_scale: float = 1.0) -> np.ndarray:
    """Model states along the path at the profile's timing slowed by ``time_scale`` (<= 1: the
    profile's time t is reached at t / time_scale): poses, wheel speeds and accelerations of every
    driven body (the docked pair's body is its midpoint frame; an undocked pair's robots drive
    their courses, planner.formation), the trap at nominal."""
    layout = model.layout
    sample = profile.sample(np.asarray(times_s, float) * time_scale)
    s = sample["s_m"]
    v, a = time_scale * sample["speed_m_s"], time_scale**2 * sample["accel_m_s2"]
    h = 0.5 * model.geometry.wheel_base_m
    if model.geometry.kind == "undocked":
        # Both robots on their courses in the formation (planner.formation): on the rig's axis,
        # rolling without skidding.
        bodies = [(robot_course(path, slot.offset_m, slot.backward, "undocked"), slot.backward)
                  for slot in robot_slots(scenario)]
    else:
        bodies = [(robot_course(path, 0.0, False, "single"), False)]
    states = np.zeros((times_s.size, model.nx))
    for i, (course, backward) in enumerate(bodies):
        at = course.at(s)
        states[:, layout.pose(i)] = np.column_stack([at["xy_m"], at["heading_rad"]])
        _, states[:, layout.wheel_speeds(i)], states[:, layout.wheel_accels(i)] = wheel_kinematics(
            s, v, a, course, h, backward)
    return states


def _solver(problem: MultipleShooting, name: str, max_iterations: int):
    if name == "gauss_newton":
        return GaussNewtonSqp(problem, hpipm_options=OFFLINE_HPIPM, line_search=True)
    quiet = {"print_time": False}
    if name == "ipopt":
        options = {**quiet, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.max_iter": max_iterations}
    elif name == "fatrop":
        options = {**quiet, "structure_detection": "auto", "equality": [bool(e) for e in problem.lbg == problem.ubg],
                   "fatrop.print_level": 0, "fatrop.max_iter": max_iterations}
    else:
        options = {**quiet, "qpsol": "qrqp", "qpsol_options": {"print_iter": False, "print_header": False,
                                                                  "error_on_fail": False},
                   "print_iteration": False, "print_header": False, "print_status": False,
                   "max_iter": max_iterations}
    return NlpsolSolver(problem, name, options)


def _attempts(settings: OptimisationSettings) -> list[tuple[str, int]]:
    """(solver, iteration cap) in the order they are tried."""
    first = settings.max_iterations if settings.first_solver_iterations is None else settings.first_solver_iterations
    attempts = [(settings.solver, first)]
    if settings.fallback_solver is not None and settings.fallback_solver != settings.solver:
        attempts.append((settings.fallback_solver, settings.max_iterations))
    return attempts


def optimise_trajectory(scenario, path: Path, profile, trap_model,
                        settings: OptimisationSettings = OptimisationSettings()) -> OptimisedTrajectory:
    """Optimise the transport of ``scenario`` along ``path`` (step 1) at the timing of ``profile``
    (step 2, planner.speed_profile.SpeedProfile) under the limits of ``trap_model`` (acoustics'
    ReducedTrapModel). ``InfeasibleScenario`` if no solution respects every constraint."""
    started = time.perf_counter()
    limits = ocp_limits_from_scenario(scenario)
    share = settings.limit_share
    limits = replace(limits, wheel_speed_m_s=share * limits.wheel_speed_m_s, wheel_accel_m_s2=share * limits.wheel_accel_m_s2,
                     wheel_jerk_m_s3=share * limits.wheel_jerk_m_s3)
    # The profile is time-optimal for its own limits and may jump its acceleration at the start;
    # slowed to the plan's share of the limits, with the time a jerk-limited start needs added,
    # it leaves the optimisation room to be feasible.
    duration = float(profile.duration_s) / share + 2.0 * limits.wheel_accel_m_s2 / limits.wheel_jerk_m_s3
    time_scale = float(profile.duration_s) / duration
    stages = min(max(int(math.ceil(duration / settings.stage_s)), 2), settings.max_stages)
    dt = duration / stages
    model = build_model(geometry_from_scenario(scenario, trap_model), dt, settings.integrator)
    constraints = TrapConstraints(trap_model, trap_settings_from_scenario(scenario))
    ocp = TransportOcp(model, constraints, limits, settings.weights, soft_tolerances=False)
    problem = MultipleShooting(ocp.stage, stages)
    times = dt * np.arange(stages + 1)
    ref = reference_states(scenario, model, path, profile, times, time_scale)
    ref[-1] = _at_rest(ref[-1], model)
    trap_ref = np.asarray(model.trap_world.map(times.size)(ref.T)).T
    p = problem.params(ocp.stage_params(ref, trap_ref))

    x_lower, x_upper = ocp.state_bounds()
    u_lower, u_upper = ocp.input_bounds()
    state_lower = np.tile(x_lower, (stages + 1, 1))
    state_upper = np.tile(x_upper, (stages + 1, 1))
    # Start at rest at the start, end at rest at the goal with the trap at its nominal place.
    state_lower[0] = state_upper[0] = np.clip(_at_rest(ref[0], model), x_lower, x_upper)
    state_lower[-1] = state_upper[-1] = np.clip(_at_rest(ref[-1], model), x_lower, x_upper)
    lbw, ubw = problem.bounds(state_lower, state_upper, u_lower, u_upper)

    inputs0 = np.zeros((stages, ocp.nu))
    for i in range(model.layout.driven_robots):
        inputs0[:, model.layout.wheel_jerks(i)] = np.diff(ref[:, model.layout.wheel_accels(i)], axis=0) / dt
    w0 = np.clip(problem.pack(ref, np.clip(inputs0, u_lower, u_upper)), lbw, ubw)

    failures = []
    for name, max_iterations in _attempts(settings):
        clock = time.perf_counter()
        solver = _solver(problem, name, max_iterations)
        built = time.perf_counter()
        if isinstance(solver, GaussNewtonSqp):
            w, info = solver.solve(w0, p, lbw, ubw, max_iter=max_iterations, step_tol=settings.step_tolerance,
                                   cost_tol=settings.cost_tolerance, feasibility_tol=FEASIBILITY_TOLERANCE)
        else:
            w, info = solver.solve(w0, p, lbw, ubw)
        violation = problem.constraint_violation(w, p, lbw, ubw) if np.all(np.isfinite(w)) else math.inf
        if info.success and violation <= FEASIBILITY_TOLERANCE:
            break
        where = problem.violated_constraint(w, p, lbw, ubw, ocp.row_names, model.layout.state_names,
                                            model.layout.input_names) if np.all(np.isfinite(w)) else "a non-finite iterate"
        failures.append({"name": name, "status": info.status, "max_violation": violation, "binding": where,
                         "time_s": time.perf_counter() - clock})
    else:
        raise InfeasibleScenario("trajectory optimisation found no feasible trajectory: " + "; then ".join(
            f"{f['name']}: status {f['status']}, largest violation {f['max_violation']:.3g} of {f['binding']}" for f in failures))
    states, inputs = problem.unpack(w)
    return _result(model, constraints, times, states, inputs, {
        "name": name, "status": info.status, "iterations": info.iterations,
        "solve_time_s": info.solve_time_s, "time_s": time.perf_counter() - started, "build_time_s": built - clock,
        "cost": info.cost, "max_violation": violation, "stages": stages, "failed_solvers": failures,
    })


def _at_rest(state: np.ndarray, model: OcpModel) -> np.ndarray:
    layout = model.layout
    rest = np.array(state, float)
    for i in range(layout.driven_robots):
        rest[layout.wheel_speeds(i)] = 0.0
        rest[layout.wheel_accels(i)] = 0.0
    rest[layout.offset] = 0.0
    rest[layout.offset_rate] = 0.0
    return rest


def _result(model: OcpModel, constraints: TrapConstraints, times, states, inputs, solver: dict) -> OptimisedTrajectory:
    K = times.size
    robots = model.geometry.robot_count
    inputs_k = np.vstack([inputs, np.zeros((1, model.nu))])
    speeds = np.asarray(model.wheel_speeds.map(K)(states.T)).T.reshape(K, robots, 2)
    accels = np.asarray(model.wheel_accels.map(K)(states.T)).T.reshape(K, robots, 2)
    jerks = np.asarray(model.wheel_jerks.map(K)(states.T, inputs_k.T)).T.reshape(K, robots, 2)[:-1]
    dt = np.diff(times)[:, None, None]
    # Exact travel over a stage of constant jerk: v dt + a dt^2 / 2 + j dt^3 / 6.
    steps = speeds[:-1] * dt + accels[:-1] * dt**2 / 2 + jerks * dt**3 / 6
    travel = np.concatenate([np.zeros((1, robots, 2)), np.cumsum(steps, axis=0)])
    layout = model.layout
    accel_board = np.asarray(model.trap_accel_board.map(K)(states.T, inputs_k.T)).T
    offsets = states[:, layout.offset]
    margins = constraints.margins(offsets, accel_board)
    return OptimisedTrajectory(
        times_s=times, wheel_travel_m=travel, wheel_speed_m_s=speeds, wheel_accel_m_s2=accels,
        offset_m=offsets, offset_rate_m_s=states[:, layout.offset_rate], offset_accel_m_s2=inputs_k[:, layout.offset_accel],
        wheel_jerk_m_s3=jerks,
        robot_poses=np.asarray(model.robot_poses.map(K)(states.T)).T.reshape(K, robots, 3),
        board_offsets_m=np.asarray(model.board_offsets.map(K)(states.T)).T.reshape(K, model.geometry.board_count, 3),
        trap_world_m=np.asarray(model.trap_world.map(K)(states.T)).T,
        trap_accel_board_m_s2=accel_board,
        holding_margin=margins["holding_margin"],
        lag_fraction=margins["lag_fraction"],
        states=states, inputs=inputs, solver=solver,
    )

