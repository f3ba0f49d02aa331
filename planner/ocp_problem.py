"""The transport optimal control problem: costs, constraints and bounds on the rig model.

Shared by the offline trajectory optimisation and the online MPC (only the horizon, the stage
length and the references differ). Every stage carries its reference as a parameter vector:
the reference state (poses, wheel speeds and accelerations, trap offset) and the reference
position of the trap in the world (the bead's target path).

Cost (least squares, so the Gauss-Newton Hessian is exact for the cost): the trap's world
position against its reference dominates (that is the bead's path); the robots track their
reference poses and wheel speeds more loosely (the trap offset absorbs their errors); offsets,
accelerations and jerks are regularised (smooth motion shakes the bead least).

Constraints per stage: the trap's holding and lag limits (planner.trap_constraints); the wheel
speeds, accelerations and jerks of any robot whose wheels are not bounded by the driven body's
bounds already (none in the face-to-face pair, whose robots' wheels mirror the pair's); for a
docked pair the robots' sideways skid; for an undocked pair the formation error. Skid and
formation are tolerances on the state alone: online they are priced in the cost instead (see
``TransportOcp``), so a measured state outside them leaves the problem solvable; offline they
are hard constraints. Box bounds: wheel speeds,
accelerations and jerks, the trap offset (the reduced model's fitted volume), its rate and
acceleration.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from planner.ocp_model import OcpModel
from planner.ocp_solver import StageFunctions
from planner.trap_constraints import TrapConstraints


@dataclass(frozen=True)
class OcpWeights:
    """Residual weights: the cost of an error e is (weight * e)^2 / 2 (weights in 1/unit)."""

    trap_position: float = 400.0
    """Per metre of the trap's world position from the bead's reference path."""
    robot_position: float = 40.0
    """Per metre of a robot's position from its reference."""
    robot_yaw: float = 4.0
    """Per radian of a robot's heading from its reference."""
    wheel_speed: float = 4.0
    """Per m/s of a wheel speed from its reference."""
    wheel_accel: float = 1.0
    """Per m/s^2 of a wheel acceleration from its reference."""
    wheel_jerk: float = 0.05
    """Per m/s^3 of wheel jerk (the input)."""
    offset: float = 20.0
    """Per metre of trap offset from its reference (keeps the trap near its strongest place)."""
    offset_rate: float = 2.0
    """Per m/s of the offset's rate."""
    offset_accel: float = 0.2
    """Per m/s^2 of the offset's acceleration (the input)."""
    formation: float = 20.0
    """Undocked pair: per metre (and radian) of the follower's formation error."""
    soft_limit: float = 100.0
    """Online only (soft tolerances): per m/s of skid and per m (rad) of formation error, in place of
    their hard limits."""
    terminal_factor: float = 3.0
    """Multiplies every weight at the final node."""


@dataclass(frozen=True)
class OcpLimits:
    """Bounds of the problem, in SI units."""

    wheel_speed_m_s: float
    wheel_accel_m_s2: float
    wheel_jerk_m_s3: float
    offset_rate_m_s: float = 0.2
    """The trap moves with the phases at once; this bound keeps the bead (a mass on a spring) able to follow."""
    offset_accel_m_s2: float = 5.0
    """Bound on the offset's own acceleration (the holding rows limit the total anyway)."""
    skid_m_s: float = 0.01
    """Docked pair: largest sideways wheel skid (a turning rigid pair skids; the magnets must hold)."""
    formation_m: float = 0.02
    """Undocked pair: largest follower position error against the nominal formation (each axis of
    the leader frame)."""
    formation_rad: float = 0.35
    """Undocked pair: largest follower heading error against the nominal formation. Two robots
    that cannot skid keep their distance through a bend of curvature kappa only with a heading
    difference of about kappa x their spacing (0.19 m): 0.35 rad allows bends down to a radius of
    about 0.55 m."""


class TransportOcp:
    """Stage functions, bounds and reference parameters of the transport problem on ``model``."""

    def __init__(self, model: OcpModel, constraints: TrapConstraints, limits: OcpLimits,
                 weights: OcpWeights = OcpWeights(), soft_tolerances: bool = True) -> None:
        self.model = model
        self.constraints = constraints
        self.limits = limits
        self.weights = weights
        layout = model.layout
        nx, nu = model.nx, model.nu
        self.n_params = nx + 3
        x = ca.SX.sym("x", nx)
        u = ca.SX.sym("u", nu)
        p = ca.SX.sym("p", self.n_params)
        x_ref, trap_ref = p[:nx], p[nx:]

        state_weights = np.zeros(nx)
        for i in range(layout.driven_robots):
            state_weights[layout.pose(i)] = [weights.robot_position, weights.robot_position, weights.robot_yaw]
            state_weights[layout.wheel_speeds(i)] = weights.wheel_speed
            state_weights[layout.wheel_accels(i)] = weights.wheel_accel
        state_weights[layout.offset] = weights.offset
        state_weights[layout.offset_rate] = weights.offset_rate
        input_weights = np.zeros(nu)
        for i in range(layout.driven_robots):
            input_weights[layout.wheel_jerks(i)] = weights.wheel_jerk
        input_weights[layout.offset_accel] = weights.offset_accel

        trap_error = model.trap_world(x) - trap_ref
        # The formation is priced against the reference's own: in a bend two robots that cannot
        # skid leave the straight formation by geometry (planner.formation: the boards turn apart
        # by about D kappa, the follower sits D^2 kappa / 2 aside), and pricing that necessity
        # makes the optimum weave to lower its mean (measured: the optimised undocked plan swung
        # the leader by 0.14 rad on the straight, offsets at the box's faces).
        formation = model.formation_error(x) - model.formation_error(x_ref)
        rows, lower, upper, names, soft = self._path_rows(x, u)
        # With soft_tolerances (the online MPC) the rows that bound the state alone (skid, formation)
        # leave the constraints and are priced in the cost instead: a measured state outside such a
        # tolerance cannot be changed within a stage and must not make every QP infeasible. (Slack
        # inputs with hard rows were tried: bounded slacks resting at zero doubled HPIPM's
        # iterations, measured 17 against 8.) Offline they stay hard. The skid is priced whole (it
        # wears the magnets' hold whatever the plan); the formation, as above, against the reference.
        keep = np.flatnonzero(~soft) if soft_tolerances else np.arange(soft.size)
        if not soft_tolerances:
            priced = ca.SX.zeros(0, 1)
        elif model.geometry.kind == "undocked":
            priced = formation
        else:
            priced = rows[np.flatnonzero(soft).tolist()]
        self.row_names = tuple(names[i] for i in keep)
        residual = ca.vertcat(weights.trap_position * trap_error, ca.DM(state_weights) * (x - x_ref),
                              ca.DM(input_weights) * u, weights.formation * formation,
                              weights.soft_limit * priced)
        f = weights.terminal_factor
        terminal = ca.vertcat(f * weights.trap_position * trap_error, f * ca.DM(state_weights) * (x - x_ref),
                              f * weights.formation * formation)

        terminal_rows, terminal_lower, terminal_upper, _, _ = self._path_rows(x, ca.DM.zeros(nu))
        self.nu = nu
        self.stage = StageFunctions(
            step=model.step,
            residual=ca.Function("residual", [x, u, p], [residual]),
            terminal_residual=ca.Function("terminal_residual", [x, p], [terminal]),
            path_constraints=ca.Function("path", [x, u, p], [rows[keep.tolist()]]),
            path_lower=lower[keep],
            path_upper=upper[keep],
            terminal_constraints=ca.Function("terminal", [x, p], [terminal_rows[keep.tolist()]]),
            terminal_lower=terminal_lower[keep],
            terminal_upper=terminal_upper[keep],
        )

    def _path_rows(self, x, u):
        model, limits = self.model, self.limits
        d = x[model.layout.offset]
        rows = [self.constraints.rows(d, model.trap_accel_board(x, u))]
        lower = [self.constraints.lower]
        upper = [self.constraints.upper]
        names = [f"trap {sign}{axis} holding/lag limit" for sign in "+-" for axis in "xyz"]
        soft = [False] * 6
        for i, implied in enumerate(model.wheel_limits_implied):
            if implied:
                continue
            wheels = slice(2 * i, 2 * i + 2)
            for what, values, bound in (("speed", model.wheel_speeds(x), limits.wheel_speed_m_s),
                                        ("acceleration", model.wheel_accels(x), limits.wheel_accel_m_s2),
                                        ("jerk", model.wheel_jerks(x, u), limits.wheel_jerk_m_s3)):
                rows.append(values[wheels])
                lower.append(np.full(2, -bound))
                upper.append(np.full(2, bound))
                names += [f"robot {i} {side} wheel {what} limit" for side in ("right", "left")]
                soft += [False, False]
        if model.geometry.kind == "docked":
            skid = model.skid(x)
            rows.append(skid)
            lower.append(np.full(skid.shape[0], -limits.skid_m_s))
            upper.append(np.full(skid.shape[0], limits.skid_m_s))
            names += [f"robot {i} skid limit" for i in range(skid.shape[0])]
            soft += [True] * skid.shape[0]
        if model.geometry.kind == "undocked":
            rows.append(model.formation_error(x))
            tolerance = np.array([limits.formation_m, limits.formation_m, limits.formation_rad])
            lower.append(-tolerance)
            upper.append(tolerance)
            names += ["formation x limit", "formation y limit", "formation yaw limit"]
            soft += [True] * 3
        return ca.vertcat(*rows), np.concatenate(lower), np.concatenate(upper), tuple(names), np.array(soft)

    def state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bound of every state (poses free)."""
        layout, limits = self.model.layout, self.limits
        lower = np.full(self.model.nx, -np.inf)
        upper = np.full(self.model.nx, np.inf)
        for i in range(layout.driven_robots):
            lower[layout.wheel_speeds(i)], upper[layout.wheel_speeds(i)] = -limits.wheel_speed_m_s, limits.wheel_speed_m_s
            lower[layout.wheel_accels(i)], upper[layout.wheel_accels(i)] = -limits.wheel_accel_m_s2, limits.wheel_accel_m_s2
        lower[layout.offset] = self.constraints.offset_low_m
        upper[layout.offset] = self.constraints.offset_high_m
        lower[layout.offset_rate], upper[layout.offset_rate] = -limits.offset_rate_m_s, limits.offset_rate_m_s
        return lower, upper

    def input_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        layout, limits = self.model.layout, self.limits
        lower = np.empty(self.nu)
        upper = np.empty(self.nu)
        for i in range(layout.driven_robots):
            lower[layout.wheel_jerks(i)], upper[layout.wheel_jerks(i)] = -limits.wheel_jerk_m_s3, limits.wheel_jerk_m_s3
        lower[layout.offset_accel], upper[layout.offset_accel] = -limits.offset_accel_m_s2, limits.offset_accel_m_s2
        return lower, upper

    def stage_params(self, reference_states: np.ndarray, reference_trap_world_m: np.ndarray) -> np.ndarray:
        """Per-node parameters (n, nx + 3) from reference states (n, nx) and trap positions (n, 3)."""
        return np.hstack([np.asarray(reference_states, float), np.asarray(reference_trap_world_m, float)])
