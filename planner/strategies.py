"""The controllers a simulation compares: ``baseline`` (the paper's way), ``plan`` and ``mpc``.

Each strategy is called once per command period with the measured state and answers with the
wheel speeds of every robot and the drive of every board for that period:

- ``baseline``: the paper's control. The trap stays at its nominal place on the board (fixed
  phases); each robot runs the authors' two-layer proportional go-to-pose controller (robots'
  ``TwoLayerPController``, Kp_lin 0.1, Kp_theta 1) through the path's corners with its speed capped
  at the transport speed; in a pair the follower runs the leader-follower PID (robots'
  ``LeaderFollowerPID``) on the measured separation and faces the leader.
- ``plan``: plan playback. Every robot tracks its planned poses with robots' Kanayama
  ``TrackingController`` (a backward-driving follower is tracked as a forward robot turned half
  a turn, see ``_reversed``); the boards play the plan's quantised phases frame by frame. An
  undocked pair's boards are not held together: each robot's own tracking error changes their
  separation by millimetres over seconds, and the standing wave's node, set by the two boards'
  phases, moves by half of it. There the plan's trap on the leader's board is placed on the
  follower's board from the two robots' measured relative pose, filtered
  (``FORMATION_FILTER_S``), and the phases are synthesised from that.
- ``mpc``: the online MPC (planner.mpc) at the scenario's MPC rate, tracking the plan as its
  reference, warm-started, with its fallbacks and trap-safe stop; the trap offsets it returns per
  board are turned into phases at the board rate from the measured board poses.

A drive gives the trap's target in each board's own frame per board frame; the simulation
synthesises and quantises their phases as the runtime would, unless the drive brings ready phase
and duty levels (plan playback).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from planner.mpc import MeasuredState, ModelPredictiveController, MpcOutput
from robots.kinematics import wheel_speeds_to_twist
from robots.leader_follower import LeaderFollowerGains, LeaderFollowerPID
from robots.mount import board_world_pose
from robots.pair import PairGeometry, pair_twist_to_wheel_speeds
from robots.reference import TimedReference
from robots.tracking import TrackingController
from robots.two_layer import TwoLayerGains, TwoLayerPController

CONTROLLERS = ("baseline", "plan", "mpc")


@dataclass(frozen=True)
class Drive:
    """What one command period asks of the robots and the boards."""

    wheel_speeds_m_s: np.ndarray
    """(R, 2) right, left wheel ground speed of every robot (own forward positive)."""
    trap_targets_board_m: np.ndarray
    """(F, B, 3) the trap in each board's frame at the period's board frames."""
    phase_levels: np.ndarray | None = None
    """(F, B, C) uint8 phase levels for the period's board frames (plan playback)."""
    duty_levels: np.ndarray | None = None
    """(F, B, C) uint8 duty levels (0..64) with the phase levels; None: full drive."""


@dataclass
class SolverLog:
    """Statistics of the MPC's steps (empty for the other strategies)."""

    solve_times_s: list[float] = field(default_factory=list)
    budget_s: float = math.inf
    """The MPC's real-time budget (solves over it are counted, not acted on, in simulation)."""
    failures: int = 0
    fallbacks: int = 0
    safe_stop_at_s: float | None = None

    def summary(self) -> dict:
        if not self.solve_times_s:
            return {}
        times = np.asarray(self.solve_times_s)
        return {"solves": int(times.size), "failures": self.failures, "fallbacks": self.fallbacks,
                "median_s": float(np.median(times)), "p99_s": float(np.percentile(times, 99)),
                "max_s": float(times.max()), "over_budget": int(np.sum(times > self.budget_s)),
                "budget_s": self.budget_s, "safe_stops": int(self.safe_stop_at_s is not None),
                "safe_stop_at_s": self.safe_stop_at_s}


def _reversed(reference: TimedReference) -> TimedReference:
    """A backward-driving robot's reference as a forward robot's: heading + pi, speed negated.

    Kanayama's law is stable for forward motion only; a robot turned half a turn drives forward
    where the real one reverses, with its wheels swapped and negated (``_unreverse``).
    """
    return TimedReference(reference.time_s, reference.x_m, reference.y_m, reference.theta_rad + math.pi,
                          -reference.v_m_s, reference.omega_rad_s, reference.waypoints_m)


def _unreverse(wheels: tuple[float, float]) -> tuple[float, float]:
    right, left = wheels
    return (-left, -right)


def timed_reference(times_s: np.ndarray, poses: np.ndarray, wheel_speeds_m_s: np.ndarray) -> TimedReference:
    """A robots' ``TimedReference`` from planned poses (n, 3) and wheel speeds (n, 2)."""
    v, omega = wheel_speeds_to_twist(wheel_speeds_m_s[:, 0], wheel_speeds_m_s[:, 1])
    corners = (tuple(float(c) for c in poses[-1, :2]),)
    return TimedReference(np.asarray(times_s, float), poses[:, 0].copy(), poses[:, 1].copy(),
                          np.unwrap(poses[:, 2]), np.asarray(v, float), np.asarray(omega, float), corners)


FORMATION_FILTER_S = 0.5
"""Time constant of the tracking filter on an undocked pair's measured relative pose (plan
playback). Motion capture's noise of every sample put straight into the follower's phases shakes
the bead, whose trap is lightly damped (measured in simulation: 0.8 mm RMS from its trap with
0.1 mm of position noise, 0.37 mm without noise); the separation it corrects drifts over seconds,
and by up to 20 mm/s while the two robots stop each on its own wheels. The filter is a critically
damped second-order loop (relative pose and its rate, bandwidth 1 / FORMATION_FILTER_S), which
follows such a steady drift without lag, where a first-order low-pass lags by rate x tau (10 mm
of separation, 5 mm of the node, measured: the bead thrown in the stop)."""


STOP_FORMATION_FILTER_S = 0.1
"""The filter's time constant while the pair stops (the runtime's trap-safe stop): each robot
decelerates on its own wheels, the separation changes by up to 20 mm within a second, and for
that second the noise matters less than following the change (measured: with 0.5 s the bead was
still thrown in the stop of one run in six)."""


def targets_on_boards(leader_targets_m: np.ndarray, world_T_boards: np.ndarray) -> np.ndarray:
    """The trap at ``leader_targets_m`` (F, 3) in the leader board's frame, in every board's frame
    (F, B, 3) at the board poses ``world_T_boards`` (B, 4, 4)."""
    leader = world_T_boards[0]
    world = np.asarray(leader_targets_m, float) @ leader[:3, :3].T + leader[:3, 3]
    return np.stack([(world - board[:3, 3]) @ board[:3, :3] for board in world_T_boards], axis=1)


def relative_pose(leader: np.ndarray, follower: np.ndarray) -> np.ndarray:
    """The follower's planar pose (x, y, yaw) in the leader's frame."""
    c, s = math.cos(leader[2]), math.sin(leader[2])
    dx, dy = follower[0] - leader[0], follower[1] - leader[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy, follower[2] - leader[2]])


class Strategy:
    """Common part of the strategies: the rig's kind, the board frames of each command period,
    the trap's nominal place per board. Each subclass answers ``drive(t_s, measured, period_s)``."""

    name = ""

    def __init__(self, kind: str, frames_per_command: int, nominal_targets_board_m: np.ndarray) -> None:
        self.kind = kind
        self.frames = frames_per_command
        self.nominal = np.asarray(nominal_targets_board_m, float)
        """(B, 3) the trap's nominal place in each board's frame."""
        self.log = SolverLog()

    def _fixed_trap(self) -> np.ndarray:
        return np.broadcast_to(self.nominal, (self.frames, *self.nominal.shape)).copy()


class BaselineStrategy(Strategy):
    """The paper's control (module docstring)."""

    name = "baseline"

    def __init__(self, kind: str, frames_per_command: int, nominal_targets_board_m: np.ndarray,
                 robot_waypoints_m: tuple[tuple[tuple[float, float], ...], ...], goal_heading_rad: float,
                 speed_m_s: float, geometry: PairGeometry | None = None) -> None:
        super().__init__(kind, frames_per_command, nominal_targets_board_m)
        gains = TwoLayerGains(max_speed_m_s=speed_m_s)
        self.leader = TwoLayerPController(robot_waypoints_m[0], goal_heading_rad, gains)
        self.leader_state = self.leader.initial_state()
        self.geometry = geometry or PairGeometry()
        if kind != "single":
            self.follower = LeaderFollowerPID(self.geometry.separation_m, LeaderFollowerGains())
            self.follower_state = self.follower.initial_state()

    def drive(self, t_s: float, measured: MeasuredState, command_period_s: float) -> Drive:
        poses = measured.robot_poses
        self.leader_state, leader = self.leader.step(self.leader_state, poses[0])
        wheels = [leader]
        if self.kind != "single":
            v_leader = 0.5 * (leader[0] + leader[1])
            self.follower_state, follower = self.follower.step_poses(
                self.follower_state, v_leader, poses[0], poses[1], self.geometry, command_period_s)
            wheels.append(follower)
        return Drive(np.asarray(wheels, float), trap_targets_board_m=self._fixed_trap())


class PlanStrategy(Strategy):
    """Plan playback with robots' tracking controller (module docstring)."""

    name = "plan"

    def __init__(self, kind: str, frames_per_command: int, nominal_targets_board_m: np.ndarray, plan,
                 geometry: PairGeometry | None = None) -> None:
        super().__init__(kind, frames_per_command, nominal_targets_board_m)
        self.plan = plan
        self.geometry = geometry or PairGeometry()
        self.trackers = []
        self.reversed = []
        for robot in plan.robots:
            reference = timed_reference(plan.times_s, robot.pose,
                                        np.stack([robot.wheel_speed_right_m_s, robot.wheel_speed_left_m_s], axis=-1))
            backward = robot.role == "follower"
            self.trackers.append(TrackingController(_reversed(reference) if backward else reference))
            self.reversed.append(backward)
        self.states = [t.initial_state() for t in self.trackers]
        self.formation: np.ndarray | None = None
        """Undocked pair: the follower's filtered pose in the leader's frame (module docstring)."""
        self.formation_rate = np.zeros(3)
        """... and its filtered rate of change."""
        self.levels = np.stack([b.phase_levels for b in plan.boards], axis=1)
        """(frames, B, C) the plan's phase levels at the board rate."""
        self.duties = np.stack([b.duty_levels for b in plan.boards], axis=1)
        board_times = np.arange(self.levels.shape[0]) / plan.board_rate_hz
        self.targets = np.stack([
            np.stack([np.interp(board_times, plan.times_s, b.trap_nominal_board_m[a] + b.offset_board_m[:, a])
                      for a in range(3)], axis=-1) for b in plan.boards], axis=1)
        """(frames, B, 3) the planned trap in each board's frame at the board rate."""

    def drive(self, t_s: float, measured: MeasuredState, command_period_s: float) -> Drive:
        poses = measured.robot_poses
        if self.kind == "docked":
            # One rigid body: track the leader's reference and drive all four wheels consistently.
            self.states[0], leader = self.trackers[0].step(self.states[0], poses[0], t_s)
            v, omega = wheel_speeds_to_twist(*leader)
            wheels = np.asarray(pair_twist_to_wheel_speeds(v, omega), float).reshape(2, 2)
        else:
            wheels = []
            for i, tracker in enumerate(self.trackers):
                pose = np.array(poses[i], float)
                if self.reversed[i]:
                    pose[2] += math.pi
                self.states[i], command = tracker.step(self.states[i], pose, t_s)
                wheels.append(_unreverse(command) if self.reversed[i] else command)
            wheels = np.asarray(wheels, float)
        first = int(round(t_s * self.plan.board_rate_hz))
        index = np.clip(np.arange(first, first + self.frames), 0, self.levels.shape[0] - 1)
        if self.kind == "undocked":
            self.observe_formation(poses, command_period_s)
            return Drive(wheels, trap_targets_board_m=self.formation_targets(self.targets[index, 0]),
                         duty_levels=self.duties[index])
        return Drive(wheels, trap_targets_board_m=self.targets[index], phase_levels=self.levels[index],
                     duty_levels=self.duties[index])

    def observe_formation(self, poses: np.ndarray, period_s: float, time_constant_s: float = FORMATION_FILTER_S) -> None:
        """Update the undocked pair's filtered relative pose with measured robot poses (R, 3)
        (``drive`` does it; the runtime also calls it while the pair stops, with the shorter
        STOP_FORMATION_FILTER_S)."""
        measured = relative_pose(np.asarray(poses[0], float), np.asarray(poses[1], float))
        if self.formation is None:
            self.formation = measured
            return
        bandwidth = 1.0 / time_constant_s
        dt = min(period_s, 0.5 * time_constant_s)
        innovation = measured - self.formation
        innovation[2] = math.remainder(innovation[2], 2.0 * math.pi)
        self.formation = self.formation + dt * (self.formation_rate + 2.0 * bandwidth * innovation)
        self.formation_rate = self.formation_rate + dt * bandwidth**2 * innovation

    def formation_targets(self, leader_targets_m: np.ndarray) -> np.ndarray:
        """The trap at ``leader_targets_m`` (F, 3) on the leader's board, on both boards (F, 2, 3)
        at the filtered relative pose (the planned one before any measurement)."""
        if self.formation is None:
            self.formation = relative_pose(self.plan.robots[0].pose[0], self.plan.robots[1].pose[0])
        boards = board_world_pose(np.stack([np.zeros(3), self.formation]), self.geometry.mount)
        return targets_on_boards(leader_targets_m, boards)


class MpcStrategy(Strategy):
    """The online MPC (module docstring)."""

    name = "mpc"

    def __init__(self, kind: str, frames_per_command: int, nominal_targets_board_m: np.ndarray,
                 controller: ModelPredictiveController, budget_s: float) -> None:
        super().__init__(kind, frames_per_command, nominal_targets_board_m)
        self.controller = controller
        self.log.budget_s = budget_s
        self.output: MpcOutput | None = None
        self.next_step_s = 0.0

    def drive(self, t_s: float, measured: MeasuredState, command_period_s: float) -> Drive:
        if self.output is None or t_s >= self.next_step_s - 1e-9:
            self.output = self.controller.step(measured, t_s)
            self.next_step_s = t_s + self.controller.dt_s
            stats = self.output.stats
            self.log.solve_times_s.append(stats.solve_time_s)
            self.log.failures += int(not stats.success)
            self.log.fallbacks += int(stats.fallback == "shifted")
            if stats.fallback == "safe_stop" and self.log.safe_stop_at_s is None:
                self.log.safe_stop_at_s = t_s
        out = self.output
        k = int(np.clip(np.searchsorted(out.command_times_s, t_s + 1e-9) - 1, 0, out.command_times_s.size - 1))
        wheels = out.wheel_speeds_m_s[k]
        # Offsets at the board frames: linear between this command and the next (held at the end).
        frame_times = t_s + np.arange(self.frames) * command_period_s / self.frames
        offsets = np.stack([np.stack([np.interp(frame_times, out.command_times_s, out.trap_offsets_board_m[:, b, a])
                                      for a in range(3)], axis=-1) for b in range(out.trap_offsets_board_m.shape[1])],
                           axis=1)
        return Drive(np.asarray(wheels, float), trap_targets_board_m=self.nominal[None] + offsets)
