"""The trap-safe stop: bring the robots to rest without asking the trap for more than it holds.

Used by the MPC after repeated failed or late solves and by the runtime on any fault. From the
rig's current state (wheel speeds and accelerations, trap offset and its rate) every driven
wheel follows

    v(t) = v0 h00(t / T) + a0 T1 h10(t / T1),   h00 = 1 - 3 s^2 + 2 s^3,  h10 = s - 2 s^2 + s^3,

(h10 taken as 0 past s = 1): the first term brings the current speed to rest with zero end
acceleration over the stop's duration T, the second lets the current acceleration die out over
the short T1 = max(8 |a0| / jerk limit, 50 ms) (at most T; its starting jerk is then half the limit), so speed and acceleration are
continuous at the switch, the jerk is finite, and a longer stop is always gentler. The trap stays
where it is on the board: the offset's rate dies out along h00 over T2 = max(1.5 |rate| / offset
acceleration limit, 50 ms) (at most T), so the offset moves by only |rate| T2 / 2. T is the shortest duration (bisection) for which,
at every sample of the stop, each robot's wheel speeds, accelerations and jerks are within the
limits and the trap's acceleration in the board frame (robot deceleration, turning and the
offset's own motion) stays inside the holding limits times the safety factor and the bead's lag
inside the capture region (planner.trap_constraints). If the rig is already outside those limits
(e.g. turning too hard) the stop is only asked not to make any of them worse than at its start,
and says so.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from planner.ocp_model import OcpModel
from planner.trap_constraints import TrapConstraints
from robots.kinematics import integrate_poses, wheel_speeds_to_twist
from robots.mona import MONA


@dataclass(frozen=True)
class SafeStopSettings:
    """How the stop is searched and checked."""

    min_duration_s: float = 0.05
    """Shortest stop considered."""
    max_duration_s: float = 20.0
    """Longest stop considered (taken if even that violates a limit)."""
    samples: int = 48
    """Samples of the stop at which every limit is checked."""
    bisection_steps: int = 24
    """Bisection steps on the duration (relative precision 2^-24 of the bracket)."""


@dataclass(frozen=True)
class StopLimits:
    """Limits the stop respects (the scenario's wheel limits)."""

    wheel_speed_m_s: float
    wheel_accel_m_s2: float
    wheel_jerk_m_s3: float
    offset_accel_m_s2: float = 5.0
    """Bound on the trap offset's own acceleration while its rate dies out."""


def _shape(tau):
    """(h00, h10) cubic Hermite bases and their first and second derivatives in tau."""
    tau = np.asarray(tau, float)
    h00 = 1 - 3 * tau**2 + 2 * tau**3
    h10 = tau - 2 * tau**2 + tau**3
    d_h00 = -6 * tau + 6 * tau**2
    d_h10 = 1 - 4 * tau + 3 * tau**2
    dd_h00 = -6 + 12 * tau
    dd_h10 = -4 + 6 * tau
    return h00, h10, d_h00, d_h10, dd_h00, dd_h10


POSE_STEP_S = 0.01
"""Grid on which the stop's poses are integrated (exact arcs per step, robots.kinematics)."""


@dataclass(frozen=True)
class SafeStop:
    """A planned stop from ``state0`` (model state) starting at ``start_s``."""

    model: OcpModel
    state0: np.ndarray
    start_s: float
    duration_s: float
    decay_s: float
    """T1: how fast the starting wheel accelerations die out."""
    offset_decay_s: float
    """T2: how fast the offset's starting rate dies out."""
    within_limits: bool
    """False when the rig was already outside a limit at the start (or even the longest stop
    breaks one): the stop then only keeps it from getting worse."""
    peak_holding_use: float
    """Largest used fraction of the holding acceleration during the stop (of the full limit)."""
    grid_s: np.ndarray
    """Times (from the start) of ``grid_states``."""
    grid_states: np.ndarray
    """Model states, poses integrated, on ``grid_s``."""

    def state_and_input(self, t_s) -> tuple[np.ndarray, np.ndarray]:
        """Model states (n, nx) and inputs (n, nu) at times ``t_s``, poses integrated (rest after
        the stop)."""
        t = np.atleast_1d(np.asarray(t_s, float)) - self.start_s
        states, inputs = _profile(self.model, self.state0, self.duration_s, self.decay_s, self.offset_decay_s, t)
        for i in range(self.model.layout.driven_robots):
            pose = self.model.layout.pose(i)
            for j in range(pose.start, pose.stop):
                states[:, j] = np.interp(t, self.grid_s, self.grid_states[:, j])
        return states, inputs

    def wheel_speeds(self, t_s) -> np.ndarray:
        """Every robot's (right, left) wheel speed at times ``t_s``: (n, robots, 2).

        A stopping wheel never reverses: when the rig is already decelerating hard as the stop
        begins, the starting acceleration's term outlasts the speed's and the profile undershoots
        zero by a millimetre per second or so before it settles (measured: 1.3 mm/s after a
        Ctrl-C on the virtual rig); past its zero a wheel rests."""
        states, _ = self.state_and_input(t_s)
        speeds = np.asarray(self.model.wheel_speeds.map(states.shape[0])(states.T)).T.reshape(states.shape[0], -1, 2)
        start = np.asarray(self.model.wheel_speeds(self.state0), float).reshape(1, -1, 2)
        return np.where(speeds * start < 0.0, 0.0, speeds)

    def board_offsets(self, t_s) -> np.ndarray:
        """The trap's offset from its nominal place in every board's frame at ``t_s``: (n, boards, 3)."""
        states, _ = self.state_and_input(t_s)
        offsets = self.model.board_offsets.map(states.shape[0])(states.T)
        return np.asarray(offsets).T.reshape(states.shape[0], -1, 3)

    def trap_accel_board(self, t_s) -> np.ndarray:
        """The trap's acceleration in the leader's board frame at ``t_s``: (n, 3)."""
        states, inputs = self.state_and_input(t_s)
        return np.asarray(self.model.trap_accel_board.map(states.shape[0])(states.T, inputs.T)).T


def _integrated_grid(model: OcpModel, state0: np.ndarray, duration_s: float, decay_s: float, offset_decay: float):
    """States on a fine grid over the stop with every driven body's pose integrated."""
    steps = max(1, int(np.ceil(duration_s / POSE_STEP_S)))
    grid = np.linspace(0.0, duration_s, steps + 1)
    states, _ = _profile(model, state0, duration_s, decay_s, offset_decay, grid)
    midpoints, _ = _profile(model, state0, duration_s, decay_s, offset_decay, 0.5 * (grid[1:] + grid[:-1]))
    layout = model.layout
    for i in range(layout.driven_robots):
        speeds = midpoints[:, layout.wheel_speeds(i)]
        v, omega = wheel_speeds_to_twist(speeds[:, 0], speeds[:, 1], replace(MONA, wheel_base_m=model.geometry.wheel_base_m))
        states[:, layout.pose(i)] = integrate_poses(state0[layout.pose(i)], v, omega, duration_s / steps)
    return grid, states


def accel_decay_s(state0: np.ndarray, model: OcpModel, limits: StopLimits, duration_s: float) -> float:
    """T1 of the module docstring: how fast the current wheel accelerations die out."""
    layout = model.layout
    a0 = max((float(np.max(np.abs(state0[layout.wheel_accels(i)]))) for i in range(layout.driven_robots)), default=0.0)
    # Half the jerk budget goes to the decay of the acceleration (its jerk at the start is 4 a0 / T1),
    # the other half is left for bringing the speed to rest.
    return min(duration_s, max(8.0 * a0 / limits.wheel_jerk_m_s3, 0.05))


def offset_decay_s(state0: np.ndarray, model: OcpModel, limits: StopLimits, duration_s: float) -> float:
    """T2 of the module docstring: how fast the offset's rate dies out."""
    rate0 = float(np.max(np.abs(state0[model.layout.offset_rate])))
    return min(duration_s, max(1.5 * rate0 / limits.offset_accel_m_s2, 0.05))


def _profile(model: OcpModel, state0: np.ndarray, duration_s: float, decay_s: float, offset_decay: float,
             t) -> tuple[np.ndarray, np.ndarray]:
    layout = model.layout
    t = np.clip(np.asarray(t, float).ravel(), 0.0, duration_s)
    T, T1 = duration_s, decay_s
    h00, _, d_h00, _, dd_h00, _ = _shape(t / T)
    _, h10, _, d_h10, _, dd_h10 = _shape(np.minimum(t / T1, 1.0))
    states = np.repeat(np.asarray(state0, float)[None, :], t.size, axis=0)
    inputs = np.zeros((t.size, model.nu))
    for i in range(layout.driven_robots):
        v0 = state0[layout.wheel_speeds(i)]
        a0 = state0[layout.wheel_accels(i)]
        states[:, layout.wheel_speeds(i)] = np.outer(h00, v0) + T1 * np.outer(h10, a0)
        states[:, layout.wheel_accels(i)] = np.outer(d_h00, v0) / T + np.outer(d_h10, a0)
        inputs[:, layout.wheel_jerks(i)] = np.outer(dd_h00, v0) / T**2 + np.outer(np.where(t < T1, dd_h10, 0.0), a0) / T1
    rate0 = state0[layout.offset_rate]
    T2 = offset_decay
    tau = np.minimum(t / T2, 1.0)
    g00, _, d_g00, _, _, _ = _shape(tau)
    # Offset: d0 + rate0 * T2 * (integral of h00 from 0 to tau), constant once the rate is gone.
    states[:, layout.offset] = state0[layout.offset] + T2 * np.outer(tau - tau**3 + 0.5 * tau**4, rate0)
    states[:, layout.offset_rate] = np.outer(g00, rate0)
    inputs[:, layout.offset_accel] = np.outer(np.where(t < T2, d_g00, 0.0), rate0) / T2
    return states, inputs


def _worst(model: OcpModel, constraints: TrapConstraints, limits: StopLimits, state0, duration_s, samples):
    """(largest violation over the samples, <= 0 when every limit holds; peak holding use)."""
    decay = accel_decay_s(state0, model, limits, duration_s)
    offset_decay = offset_decay_s(state0, model, limits, duration_s)
    states, inputs = _profile(model, state0, duration_s, decay, offset_decay, np.linspace(0.0, duration_s, samples))
    n = states.shape[0]
    speeds = np.abs(np.asarray(model.wheel_speeds.map(n)(states.T)))
    accels = np.abs(np.asarray(model.wheel_accels.map(n)(states.T)))
    jerks = np.abs(np.asarray(model.wheel_jerks.map(n)(states.T, inputs.T)))
    accel_board = np.asarray(model.trap_accel_board.map(n)(states.T, inputs.T)).T
    d = states[:, model.layout.offset]
    rows = np.asarray(constraints.rows_function.map(n)(d.T, accel_board.T))
    # A limit already broken at the start must not get worse, and a wheel still accelerating gains
    # up to |a0| T1 max(h10) = |a0| T1 4/27 before its acceleration is gone, whatever the stop does.
    layout = model.layout
    a0 = max(float(np.max(np.abs(state0[layout.wheel_accels(i)]))) for i in range(layout.driven_robots))
    speed_allowed = max(limits.wheel_speed_m_s, float(np.max(speeds[:, 0])) + a0 * decay * 4.0 / 27.0)
    # Only the sign of each term matters to the bisection.
    worst = max(
        float(np.max(speeds) / speed_allowed - 1.0),
        float(np.max(accels) / max(limits.wheel_accel_m_s2, np.max(accels[:, 0])) - 1.0),
        float(np.max(jerks) / limits.wheel_jerk_m_s3 - 1.0),
        float(np.max(np.minimum(rows[:, :1], 0.0) - rows)),
    )
    use = 1.0 - constraints.margins(d, accel_board)["holding_margin"]
    return worst, float(np.max(use)), bool(np.all(rows[:, 0] >= 0) and np.max(speeds[:, 0]) <= limits.wheel_speed_m_s
                                            and np.max(accels[:, 0]) <= limits.wheel_accel_m_s2)


def plan_safe_stop(model: OcpModel, constraints: TrapConstraints, limits: StopLimits, state0: np.ndarray,
                   start_s: float = 0.0, settings: SafeStopSettings = SafeStopSettings()) -> SafeStop:
    """The shortest trap-safe stop from ``state0`` (see the module docstring)."""
    state0 = np.asarray(state0, float).ravel()
    if state0.size != model.nx:
        raise ValueError(f"state0 length = {state0.size}: allowed: {model.nx} (the model's states)")
    low, high = settings.min_duration_s, settings.max_duration_s

    def check(duration):
        return _worst(model, constraints, limits, state0, duration, settings.samples)

    def stop(duration, use, within):
        decay = accel_decay_s(state0, model, limits, duration)
        offset_decay = offset_decay_s(state0, model, limits, duration)
        grid, states = _integrated_grid(model, state0, duration, decay, offset_decay)
        return SafeStop(model, state0, float(start_s), float(duration), decay, offset_decay, within, use, grid, states)

    worst_high, use_high, start_ok = check(high)
    if worst_high > 0:
        return stop(high, use_high, False)
    worst_low, use_low, _ = check(low)
    if worst_low <= 0:
        return stop(low, use_low, start_ok)
    for _ in range(settings.bisection_steps):
        mid = np.sqrt(low * high)
        worst_mid, use_mid, _ = check(mid)
        if worst_mid <= 0:
            high, use_high = mid, use_mid
        else:
            low = mid
    return stop(high, use_high, start_ok)
