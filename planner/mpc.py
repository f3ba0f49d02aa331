"""The online MPC: a receding-horizon controller of the robots' wheels and the trap's offsets.

Each ``step`` (at the MPC rate) takes the measured robot poses (and wheel speeds and the bead's
position when known) and returns the wheel-speed commands of every robot for the next command
periods and the trap's offset in every board's frame, from one real-time iteration (Gauss-Newton
SQP with HPIPM, planner.ocp_solver) of the transport problem (planner.ocp_problem) warm-started
from the previous solution shifted by one stage.

Faults, in order:
- a solve that fails (QP not solved, non-finite step) or takes longer than the time budget
  counts as a failure; the step then returns the previous good solution, shifted to now (a late
  but valid solution is used when there is no earlier one);
- after ``max_failures`` consecutive failures (or a failed solve with no solution yet) the
  controller switches to the trap-safe stop (planner.safe_stop) from its current state and stays
  there, at rest once stopped, until ``reset()``.
Setting ``time_budget_s`` to 0 makes every solve late: that is how the fallback path is exercised
(tests, fault drills) with the real solver running.

The bead: when its measured position is given, the offset between it and the predicted trap
(the bead's sag and any steady bias, e.g. from a clock offset between a pair's boards, which
shifts the standing wave) is low-pass filtered and the trap's target moved against it, so the
bead itself tracks the reference path.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from planner.ocp_model import OcpModel, RigGeometry, build_model, rig_geometry
from planner.ocp_problem import OcpLimits, OcpWeights, TransportOcp
from planner.ocp_solver import GaussNewtonSqp, MultipleShooting, SolveInfo
from planner.reference import ReferenceTrajectory, body_state
from planner.safe_stop import SafeStop, SafeStopSettings, StopLimits, plan_safe_stop
from planner.trap_constraints import TrapConstraints, TrapConstraintSettings
from planner.transport_rig import formation



@dataclass(frozen=True)
class MpcSettings:
    """Settings of the online MPC (defaults as the scenario's Timing defaults)."""

    horizon: int = 30
    """Stages in the horizon."""
    rate_hz: float = 50.0
    """MPC rate; one stage lasts one MPC period."""
    command_rate_hz: float = 100.0
    """Wheel command rate: each step returns the commands up to the next step at this rate."""
    integrator: str = "rk4"
    """Discretisation of each stage (one step): rk4, rk2 or euler."""
    sqp_iterations: int = 1
    """QPs per step; 1 is the real-time iteration."""
    time_budget_s: float | None = None
    """Longest solve that still counts as on time; None: 40 % of the MPC period. 0 makes every solve
    late (forces the fallback path); ``math.inf`` never (an offline simulation on a busy machine)."""
    max_failures: int = 3
    """Consecutive failed or late solves after which the trap-safe stop takes over."""
    jit: bool = False
    """Compile the QP data with gcc (CasADi jit). Measured: no gain per step (the QP data takes
    0.3 ms of about 3; HPIPM dominates) for 12-50 s at construction, hence off."""
    hpipm_iter_max: int = 30
    """Interior-point iterations HPIPM may take per QP (the step fails past that)."""
    hpipm_mode: str = "speed"
    """HPIPM's mode: speed, speed_abs (fastest, no residual checks), balance or robust."""
    bead_feedback_gain: float = 0.1
    """Per-step low-pass gain of the measured bead bias (0 ignores the bead)."""
    weights: OcpWeights = field(default_factory=OcpWeights)
    safe_stop: SafeStopSettings = field(default_factory=SafeStopSettings)

    def __post_init__(self) -> None:
        if self.horizon < 2:
            raise ValueError(f"horizon = {self.horizon!r}: allowed: an integer >= 2")
        if not self.rate_hz > 0 or not self.command_rate_hz > 0:
            raise ValueError(f"rate_hz = {self.rate_hz!r}, command_rate_hz = {self.command_rate_hz!r}: must be positive")
        if self.time_budget_s is not None and self.time_budget_s < 0:
            raise ValueError(f"time_budget_s = {self.time_budget_s!r}: allowed: None or >= 0")
        if self.max_failures < 1:
            raise ValueError(f"max_failures = {self.max_failures!r}: allowed: an integer >= 1")


@dataclass(frozen=True)
class MeasuredState:
    """What the runtime measured at one instant (world frame)."""

    robot_poses: np.ndarray
    """(robots, 3) every robot's (x, y, yaw), leader first."""
    wheel_speeds_m_s: np.ndarray | None = None
    """(robots, 2) measured (right, left) wheel speeds; None: the controller's own prediction."""
    bead_world_m: np.ndarray | None = None
    """(3,) the bead's position when it is tracked; None otherwise."""


@dataclass(frozen=True)
class SolveStats:
    """How one step went."""

    solve_time_s: float
    """Time in the solver (QP data and QP)."""
    step_time_s: float
    """Time of the whole step (state assembly, references, solve, outputs)."""
    status: str
    iterations: int
    success: bool
    """The solve succeeded on time."""
    late: bool
    fallback: str
    """``none`` (this step's solution), ``shifted`` (the previous one) or ``safe_stop``."""
    consecutive_failures: int


@dataclass(frozen=True)
class MpcOutput:
    """Commands for the next command periods and what the controller predicts."""

    t_s: float
    command_times_s: np.ndarray
    """(n,) times at which the commands are sent (the first is ``t_s``)."""
    wheel_speeds_m_s: np.ndarray
    """(n, robots, 2) every robot's (right, left) wheel speed command: the speed planned for one
    command period after its command time, i.e. what the wheel should have reached when the next
    command is sent (a command holding the speed planned for its own start would leave the wheels
    one command period behind the plan at every step)."""
    trap_offsets_board_m: np.ndarray
    """(n, boards, 3) the trap's offset from its nominal place in each board's frame at the command
    times (the phases move the trap at once)."""
    trap_world_m: np.ndarray
    """(n, 3) where the trap is predicted in the world."""
    predicted_times_s: np.ndarray
    """(N + 1,) times of the prediction's nodes."""
    predicted_states: np.ndarray
    """(N + 1, nx) the prediction in use (model layout, planner.ocp_model)."""
    predicted_inputs: np.ndarray
    """(N, nu) its inputs (wheel jerks, the offset's acceleration), constant over each stage."""
    stats: SolveStats


def ocp_limits_from_scenario(scenario) -> OcpLimits:
    limits = scenario.limits
    return OcpLimits(wheel_speed_m_s=limits.wheel_speed_m_s, wheel_accel_m_s2=limits.accel_m_s2,
                     wheel_jerk_m_s3=limits.jerk_m_s3)


def geometry_from_scenario(scenario, trap_model) -> RigGeometry:
    return rig_geometry(formation(scenario), trap_model.nominal_position_m, separation_m=scenario.rig.separation_m)


def trap_settings_from_scenario(scenario) -> TrapConstraintSettings:
    s = scenario.trap.safety_factor
    return TrapConstraintSettings(holding_safety=s, lag_safety=s)


class ModelPredictiveController:
    """Receding-horizon control of one rig (see the module docstring)."""

    def __init__(self, geometry: RigGeometry, limits: OcpLimits, constraints: TrapConstraints,
                 reference: ReferenceTrajectory, settings: MpcSettings = MpcSettings()) -> None:
        self.settings = settings
        self.limits = limits
        self.constraints = constraints
        self.reference = reference
        self.dt_s = 1.0 / settings.rate_hz
        self.model: OcpModel = build_model(geometry, self.dt_s, settings.integrator)
        self.ocp = TransportOcp(self.model, constraints, limits, settings.weights)
        self.problem = MultipleShooting(self.ocp.stage, settings.horizon)
        self.solver = GaussNewtonSqp(self.problem, jit=settings.jit,
                                     hpipm_options={"iter_max": settings.hpipm_iter_max, "mode": settings.hpipm_mode})
        self._lbw, self._ubw = self.problem.bounds(*self.ocp.state_bounds(), *self.ocp.input_bounds())
        self._x_lower, self._x_upper = self.ocp.state_bounds()
        self.time_budget_s = settings.time_budget_s if settings.time_budget_s is not None else 0.4 * self.dt_s
        """Longest on-time solve; the runtime may change it between steps (0 forces the fallback)."""
        self.commands_per_step = max(1, int(round(settings.command_rate_hz / settings.rate_hz)))
        x, u, tau = ca.SX.sym("x", self.model.nx), ca.SX.sym("u", self.model.nu), ca.SX.sym("tau")
        x_tau = self.model.flow(x, u, tau)
        self._sample_map: ca.Function | None = None
        self._sample = ca.Function("sample", [x, u, tau], [
            x_tau, self.model.wheel_speeds(x_tau), ca.vec(self.model.board_offsets(x_tau)), self.model.trap_world(x_tau)])
        self._stop_limits = StopLimits(limits.wheel_speed_m_s, limits.wheel_accel_m_s2, limits.wheel_jerk_m_s3,
                                       limits.offset_accel_m_s2)
        self._warm_up()
        self.reset()

    def _warm_up(self) -> None:
        """One solve at the reference's start, discarded: the first call of the QP solver allocates
        its memory, which must not count against the first real step's budget."""
        t0 = float(self.reference.times_s[0])
        ref_states, ref_trap = self.reference.sample(t0 + self.dt_s * np.arange(self.problem.N + 1), self.model)
        x0 = np.clip(ref_states[0], self._x_lower, self._x_upper)
        lbw, ubw = self.variable_bounds()
        lbw[:self.model.nx] = ubw[:self.model.nx] = x0
        p = self.problem.params(self.ocp.stage_params(ref_states, ref_trap))
        self.solver.solve(self.problem.pack(ref_states, np.zeros((self.problem.N, self.ocp.nu))), p, lbw, ubw)

    @classmethod
    def from_scenario(cls, scenario, trap_model, reference: ReferenceTrajectory,
                      settings: MpcSettings | None = None) -> "ModelPredictiveController":
        """The MPC of a scenario's rig, limits, trap safety factor and timing."""
        if settings is None:
            timing = scenario.timing
            settings = MpcSettings(horizon=timing.mpc_horizon, rate_hz=timing.mpc_rate_hz,
                                   command_rate_hz=timing.command_rate_hz)
        constraints = TrapConstraints(trap_model, trap_settings_from_scenario(scenario))
        return cls(geometry_from_scenario(scenario, trap_model), ocp_limits_from_scenario(scenario), constraints,
                   reference, settings)

    def reset(self) -> None:
        """Forget the previous solution, the failures, the bead bias and any stop."""
        self._w: np.ndarray | None = None
        self._w_time_s = 0.0
        self._good: tuple[np.ndarray, float] | None = None
        self._failures = 0
        self._stop: SafeStop | None = None
        self._bias_world_m = np.zeros(3)

    def variable_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the horizon's variable bounds (lbw, ubw) before the initial state is fixed
        (planner.ocp_solver.MultipleShooting layout), e.g. to solve the same problem elsewhere."""
        return self._lbw.copy(), self._ubw.copy()

    @property
    def stopping(self) -> SafeStop | None:
        """The trap-safe stop in force, if any."""
        return self._stop

    def engage_safe_stop(self, t_s: float, measured: MeasuredState | None = None) -> SafeStop:
        """Switch to the trap-safe stop now (the runtime calls this on a fault of its own)."""
        if self._stop is None:
            x0 = self._state_estimate(t_s, measured)
            self._stop = plan_safe_stop(self.model, self.constraints, self._stop_limits, x0, t_s, self.settings.safe_stop)
        return self._stop

    # -- one step ---------------------------------------------------------------------------
    def step(self, measured: MeasuredState, t_s: float, reference: ReferenceTrajectory | None = None) -> MpcOutput:
        """Commands from the measurement at time ``t_s`` (see the module docstring)."""
        start = time.perf_counter()
        if reference is not None:
            self.reference = reference
        if self._stop is not None:
            return self._stop_output(t_s, start, SolveInfo(False, "safe_stop", 0, 0.0, float("nan")), late=False)
        x0 = self._state_estimate(t_s, measured)
        self._update_bias(x0, measured)
        node_times = t_s + self.dt_s * np.arange(self.problem.N + 1)
        ref_states, ref_trap = self.reference.sample(node_times, self.model)
        p = self.problem.params(self.ocp.stage_params(ref_states, ref_trap - self._bias_world_m))
        w0 = self._warm_start(t_s, ref_states)
        lbw, ubw = self.variable_bounds()
        x0_bounded = self._viable(x0)
        lbw[:self.model.nx] = x0_bounded
        ubw[:self.model.nx] = x0_bounded
        w, info = self.solver.solve(w0, p, lbw, ubw, max_iter=self.settings.sqp_iterations)
        late = info.solve_time_s > self.time_budget_s
        if info.success and not late:
            self._failures = 0
            self._w, self._w_time_s = w, t_s
            self._good = (w, t_s)
            return self._solution_output(w, t_s, t_s, start, info, "none", late)
        self._failures += 1
        if info.success:
            # Late but valid: the next step starts from it.
            self._w, self._w_time_s = w, t_s
        if self._failures >= self.settings.max_failures or (self._good is None and not info.success):
            self._stop = plan_safe_stop(self.model, self.constraints, self._stop_limits, x0, t_s, self.settings.safe_stop)
            return self._stop_output(t_s, start, info, late)
        if self._good is None:
            # Nothing older to fall back on: a late solution is still the best plan there is.
            self._good = (w, t_s)
            return self._solution_output(w, t_s, t_s, start, info, "none", late)
        w_good, t_good = self._good
        return self._solution_output(w_good, t_good, t_s, start, info, "shifted", late)

    def _predicted_state(self, t_s: float) -> np.ndarray | None:
        if self._good is None:
            return None
        w, t_w = self._good
        states, inputs = self.problem.unpack(w)
        k = int(np.clip(np.floor((t_s - t_w) / self.dt_s + 1e-9), 0, self.problem.N - 1))
        tau = float(np.clip(t_s - t_w - k * self.dt_s, 0.0, self.dt_s))
        return np.asarray(self.model.flow(states[k], inputs[k, :self.model.nu], tau)).ravel()

    def _state_estimate(self, t_s: float, measured: MeasuredState | None) -> np.ndarray:
        """Measured poses (and wheel speeds) over the controller's own prediction of the rest."""
        predicted = self._predicted_state(t_s)
        if predicted is None:
            predicted = self.reference.sample([t_s], self.model)[0][0]
        if measured is None:
            return predicted
        layout = self.model.layout
        speeds = measured.wheel_speeds_m_s
        body = body_state(self.model, measured.robot_poses,
                          np.zeros((self.model.geometry.robot_count, 2)) if speeds is None else speeds)
        x0 = np.array(predicted)
        for i in range(layout.driven_robots):
            pose = body[layout.pose(i)].copy()
            # Unwrap the measured heading next to the predicted one (references are unwrapped).
            yaw_pred = predicted[layout.pose(i)][2]
            pose[2] = yaw_pred + (pose[2] - yaw_pred + np.pi) % (2 * np.pi) - np.pi
            x0[layout.pose(i)] = pose
            if speeds is not None:
                x0[layout.wheel_speeds(i)] = body[layout.wheel_speeds(i)]
        return x0

    def _viable(self, x0: np.ndarray) -> np.ndarray:
        """The state clipped into its bounds and made viable: a wheel (or trap offset) near its
        speed (or position) bound may only still be heading out as fast as the jerk (acceleration)
        bound can stop it before the bound, |a| <= sqrt(2 j (v_max - |v|)). Measured wheel speeds
        with noise at a bound and a predicted acceleration pointing out would otherwise make every
        QP infeasible (measured: HPIPM status 2, OSQP "primal infeasible")."""
        x = np.clip(x0, self._x_lower, self._x_upper)
        layout, limits = self.model.layout, self.limits
        chains = [(layout.wheel_speeds(i), layout.wheel_accels(i), limits.wheel_jerk_m_s3)
                  for i in range(layout.driven_robots)]
        chains.append((layout.offset, layout.offset_rate, limits.offset_accel_m_s2))
        for value, rate, bound in chains:
            upper_room = np.maximum(self._x_upper[value] - x[value], 0.0)
            lower_room = np.maximum(x[value] - self._x_lower[value], 0.0)
            x[rate] = np.clip(x[rate], -np.sqrt(2 * bound * lower_room), np.sqrt(2 * bound * upper_room))
        return x

    def _update_bias(self, x0: np.ndarray, measured: MeasuredState | None) -> None:
        gain = self.settings.bead_feedback_gain
        if measured is None or measured.bead_world_m is None or gain <= 0:
            return
        trap = np.asarray(self.model.trap_world(x0)).ravel()
        bias = np.asarray(measured.bead_world_m, float).reshape(3) - trap
        # A bead further off than the capture radius is not in this trap: no feedback from it.
        capture = float(self.constraints.metric("capture_radius", np.zeros(3)))
        if np.linalg.norm(bias) <= capture:
            self._bias_world_m = (1.0 - gain) * self._bias_world_m + gain * bias

    def _warm_start(self, t_s: float, ref_states: np.ndarray) -> np.ndarray:
        if self._w is None:
            return self.problem.pack(ref_states, np.zeros((self.problem.N, self.ocp.nu)))
        stages = int(round((t_s - self._w_time_s) / self.dt_s))
        return self.problem.shift(self._w, stages)

    # -- outputs ----------------------------------------------------------------------------
    def _command_times(self, t_s: float) -> np.ndarray:
        return t_s + np.arange(self.commands_per_step) / self.settings.command_rate_hz

    def _stats(self, start: float, info: SolveInfo, fallback: str, late: bool) -> SolveStats:
        return SolveStats(solve_time_s=info.solve_time_s, step_time_s=time.perf_counter() - start, status=info.status,
                          iterations=info.iterations, success=info.success and not late, late=late, fallback=fallback,
                          consecutive_failures=self._failures)

    def _solution_output(self, w: np.ndarray, t_w: float, t_s: float, start: float, info: SolveInfo, fallback: str,
                         late: bool) -> MpcOutput:
        states, inputs = self.problem.unpack(w)
        inputs = inputs[:, :self.model.nu]
        times = self._command_times(t_s)
        n = times.size
        # Offsets and the trap at the command times; wheel speeds one command period later (see MpcOutput).
        at = np.concatenate([times, times + 1.0 / self.settings.command_rate_hz])
        k = np.clip(np.floor((at - t_w) / self.dt_s + 1e-9).astype(int), 0, self.problem.N - 1)
        tau = np.clip(at - t_w - k * self.dt_s, 0.0, self.dt_s)
        if self._sample_map is None or self._sample_map.size2_in(0) != at.size:
            self._sample_map = self._sample.map(at.size)
        _, speeds, offsets, trap = self._sample_map(states[k].T, inputs[k].T, tau[None, :])
        robots, boards = self.model.geometry.robot_count, self.model.geometry.board_count
        return MpcOutput(
            t_s=t_s, command_times_s=times,
            wheel_speeds_m_s=np.asarray(speeds).T[n:].reshape(n, robots, 2),
            trap_offsets_board_m=np.asarray(offsets).T[:n].reshape(n, boards, 3),
            trap_world_m=np.asarray(trap).T[:n],
            predicted_times_s=t_w + self.dt_s * np.arange(self.problem.N + 1),
            predicted_states=states, predicted_inputs=inputs,
            stats=self._stats(start, info, fallback, late),
        )

    def _stop_output(self, t_s: float, start: float, info: SolveInfo, late: bool) -> MpcOutput:
        stop = self._stop
        times = self._command_times(t_s)
        node_times = t_s + self.dt_s * np.arange(self.problem.N + 1)
        states, inputs = stop.state_and_input(node_times)
        command_states, _ = stop.state_and_input(times)
        trap = np.asarray(self.model.trap_world.map(times.size)(command_states.T)).T
        return MpcOutput(
            t_s=t_s, command_times_s=times, wheel_speeds_m_s=stop.wheel_speeds(times + 1.0 / self.settings.command_rate_hz),
            trap_offsets_board_m=stop.board_offsets(times), trap_world_m=trap,
            predicted_times_s=node_times, predicted_states=states, predicted_inputs=inputs[:-1],
            stats=self._stats(start, info, "safe_stop", late),
        )
