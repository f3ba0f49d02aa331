"""Closed-loop simulation of a transport: robots' plant, the compared controllers, boards, bead.

One run, per command period (the scenario's command rate, 100 Hz by default):
1. the motion capture measures every robot's true pose (plus its noise);
2. the strategy (planner.strategies: ``baseline``, ``plan``, ``mpc``) returns wheel commands and
   the boards' drive for the period's board frames (the board rate, 1 kHz by default): trap
   targets in each board's frame, synthesised (acoustics' trap layout) and quantised to the
   boards' 128 phase levels as the runtime would, or the plan's own levels;
3. the robots' plant simulator (robots.plant, with all its seeded disturbances) runs the period
   in its 1 ms physics substeps, giving the boards' true poses with vibration and tilt.
Then the bead (acoustics' bead dynamics, at ``bead_rate_hz`` >= 2 kHz) flies in the field of the
boards at their true poses, driven by the phases actually commanded, with the pair's clock error
(planner.clock_sync) added to the follower's phases. With ``bead_feedback`` the bead is tracked
and fed to the MPC: the bead then advances with the robots, one command period at a time.

``simulate`` runs one seed; ``simulate_batch`` runs many seeds of one setting, the robots one
after the other, then all their beads (planner.sim_bead).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from acoustics.medium import Bead
from acoustics.quantise import FULL_DUTY_LEVEL, phase_to_level
from acoustics.rigs import Rig
from acoustics.traps import trap_layout
from planner.clock_sync import ClockSync, clock_from_disturbances
from planner.mpc import MeasuredState
from planner.sim_bead import DROP_DISTANCE_M, BeadFlight, TrackedBead, fly_beads, hold, interpolate_poses
from planner.sim_plants import RigPlant, start_robot_poses
from planner.sim_report import summarise
from planner.sim_result import SimEvent, SimulationResult
from planner.strategies import CONTROLLERS
from planner.trap_constraints import TrapConstraints
from robots.mount import board_world_pose, independent_mount
from robots.pair import PairGeometry
from robots.plant import PlantSettings

@dataclass(frozen=True)
class SimulationSettings:
    """Rates, sensing and stopping rules of the simulation (the rig's physics is the scenario's)."""

    bead_rate_hz: float = 4000.0
    """Bead integration rate: a whole multiple of the board rate, at least 2 kHz (the pair's trap
    is stiff along its axis: about 440 Hz for the 2 mm bead)."""
    record_rate_hz: float = 100.0
    """Rate of the samples kept in the result (sim.json)."""
    mocap_noise_m: float = 1e-4
    """Motion capture position noise per axis (1 sigma): PhaseSpace-class active-marker jitter is
    of order 0.1 mm (the paper tracked the robots with PhaseSpace)."""
    mocap_noise_rad: float = 1e-3
    """Motion capture heading noise (1 sigma): 0.1 mm of jitter across markers about 10 cm apart."""
    goal_tolerance_m: float = 0.05
    """The transport has arrived when the trap holding the bead is this close to the goal (in the
    floor plane; the trap rides on the leader's board at its true pose). Generous on
    purpose: the paper's go-to-pose law slows as Kp_lin * distance (5 mm/s at 5 cm), where the
    robots stick and slip, and a docked pair then starts turning on the spot; the transport is
    over before that."""
    settle_s: float = 1.0
    """Simulated time kept after every run of a batch has arrived (the bead may still fall)."""
    extra_time_s: float = 45.0
    """Time allowed beyond the reference duration before a run counts as not arrived."""
    bead_feedback: bool = False
    """Track the bead and give its position to the MPC (the paper tracked only the robots)."""
    derate_force: bool = True
    """Divide the Gor'kov radiation force on the bead by how much Gor'kov overestimates it for
    this bead size (planner.transport_rig.force_derating: the exact partial-wave force against
    Gor'kov's; about 1.35 for the 1 mm bead, 5.4 for the 2 mm one), as the planner does. False:
    the raw Gor'kov force of acoustics' bead dynamics."""
    max_time_s: float | None = None
    """End every run at this time at the latest (None: reference duration + ``extra_time_s``)."""

    def __post_init__(self) -> None:
        if self.bead_rate_hz < 2000.0:
            raise ValueError(f"bead_rate_hz = {self.bead_rate_hz!r}: allowed: at least 2000 Hz")
        if self.record_rate_hz <= 0:
            raise ValueError(f"record_rate_hz = {self.record_rate_hz!r}: allowed: a positive rate")


@dataclass(frozen=True)
class SimulationSetup:
    """Everything about a scenario that all seeds of a setting share (built by ``prepare``)."""

    scenario: object
    """The planner.scenario.Scenario."""
    controller: str
    kind: str
    """``single``, ``docked`` or ``undocked``."""
    geometry: PairGeometry
    mounts: tuple
    """robots.mount.Mount of each robot's board."""
    plant_settings: PlantSettings
    rig: Rig
    """The acoustic rig (boards, reflector, medium, calibration) at its nominal poses."""
    bead: Bead
    trap_kind: str
    nominal_board_m: np.ndarray
    """(B, 3) the trap's nominal place in each board's frame."""
    rest_offsets_board_m: dict
    """{derated: (3,)} rest point minus commanded trap position, leader board frame (gravity sag),
    with the radiation force derated (True) or raw Gor'kov (False)."""
    force_derating: float
    """How many times Gor'kov overestimates the force on this bead (planner.transport_rig)."""
    stiffest_n_m: dict
    """{derated: stiffness of the trap's stiffest axis (N/m)} at the nominal place."""
    constraints: TrapConstraints
    """The trap's holding limits as the planner sees them (derated reduced model)."""
    start_pose: np.ndarray
    """(3,) the rig's centre at the start."""
    goal_xy_m: np.ndarray
    reference_time_s: np.ndarray
    """(n,) times of the reference the bead should follow."""
    reference_centre: np.ndarray
    """(n, 3) the rig centre's reference pose (x, y, yaw) at those times."""
    reference_leader: np.ndarray
    """(n, 3) the leader's (or single robot's) reference pose, whose board carries the trap."""
    reference_offset_board_m: np.ndarray
    """(n, 3) the planned trap offset (leader board frame); zero for the baseline."""
    robot_waypoints_m: tuple
    """Per robot, the path's corners shifted to that robot (for go-to-pose control)."""
    goal_heading_rad: float
    speed_m_s: float
    """The transport speed the baseline caps its robots at."""
    plan: object | None
    """The planner.plan_file.Plan (plan and mpc)."""
    clock: ClockSync

    @property
    def board_count(self) -> int:
        return len(self.mounts)

    @property
    def duration_s(self) -> float:
        return float(self.reference_time_s[-1])


def _nominal_board_targets(kind: str, nominal_leader_m: np.ndarray, geometry: PairGeometry, mounts) -> np.ndarray:
    """The nominal trap in each board's frame, from the leader board's nominal and the formation."""
    if kind == "single":
        return nominal_leader_m.reshape(1, 3)
    leader, follower = start_robot_poses(kind, (0.0, 0.0, 0.0), geometry)
    world_T_leader = board_world_pose(leader, mounts[0])
    world_T_follower = board_world_pose(follower, mounts[1])
    point = world_T_leader[:3, :3] @ nominal_leader_m + world_T_leader[:3, 3]
    follower_local = world_T_follower[:3, :3].T @ (point - world_T_follower[:3, 3])
    return np.stack([nominal_leader_m, follower_local])


def _board_layout(setup: SimulationSetup):
    """The trap's phase layout with every board at the origin of its own frame: ``layout_phases``
    of a target in a board's frame then gives that board's phases (the runtime's synthesis)."""
    eye = np.broadcast_to(np.eye(4), (setup.board_count, 4, 4))
    return trap_layout(setup.rig, setup.trap_kind, world_T_boards=eye)


def synthesise_levels(layout, targets_board_m: np.ndarray) -> np.ndarray:
    """uint8 phase levels (..., B, C) of the trap at targets (..., B, 3), one per board in its frame."""
    positions = np.asarray(layout.transducers_world_m, float)  # (B, C, 3) in each board's own frame
    signatures = np.asarray(layout.signatures_rad, float)
    k = float(layout.wavenumber_rad_m)
    distance = np.linalg.norm(positions - targets_board_m[..., :, None, :], axis=-1)
    return phase_to_level(-k * distance + signatures)


def _rest_offset_board_m(rig: Rig, kind: str, nominal_m: np.ndarray, bead: Bead, derating: float) -> np.ndarray:
    """Where the bead rests in the nominal trap, minus the trap's target (board 0's frame): the
    minimum of U / derating - m g . r (acoustics.equilibrium), i.e. of U - derating m g . r."""
    import jax.numpy as jnp

    from acoustics.equilibrium import minimise
    from acoustics.medium import gorkov_constants
    from acoustics.traps import synthesise

    target = rig.to_world(nominal_m, 0)
    drive = synthesise(rig, kind, target)
    sources = rig.sources(jnp.asarray(drive.phases_rad, jnp.float32))
    constants = gorkov_constants(bead, rig.medium)
    weight = derating * bead.mass_kg * rig.medium.gravity_m_s2 * np.asarray(rig.gravity_world, float)
    rest, _, _ = minimise(sources, jnp.float32(constants.k1), jnp.float32(constants.k2), jnp.asarray(target, jnp.float32),
                          jnp.asarray(weight, jnp.float32))
    return rig.to_board(np.asarray(rest, float), 0) - nominal_m


def _constant_speed_reference(path, speed_m_s: float, accel_m_s2: float, dt_s: float = 0.01):
    """The centre's reference at a constant speed with acceleration ramps (the baseline's intent)."""
    length = float(path.length_m)
    cruise = min(speed_m_s, math.sqrt(accel_m_s2 * length))
    ramp_t = cruise / accel_m_s2
    ramp_s = 0.5 * cruise * ramp_t
    duration = 2.0 * ramp_t + (length - 2.0 * ramp_s) / cruise
    t = np.arange(0.0, duration + dt_s, dt_s)
    s = np.where(t < ramp_t, 0.5 * accel_m_s2 * t**2,
                 np.where(t < duration - ramp_t, ramp_s + cruise * (t - ramp_t),
                          length - 0.5 * accel_m_s2 * np.clip(duration - t, 0.0, None) ** 2))
    s = np.clip(s, 0.0, length)
    at = path.at(s)
    return t, np.column_stack([at["xy_m"], at["heading_rad"]]), s


def _leader_on_path(path, scenario, s_m: np.ndarray) -> np.ndarray:
    """The leader's (or single robot's) pose when the centre is at arc length ``s_m``, on its course
    in the rig's formation (planner.formation)."""
    from planner.pipeline import robot_courses

    at = robot_courses(scenario, path)[0].at(s_m)
    return np.column_stack([at["xy_m"], at["heading_rad"]])


def _robot_waypoints(path, scenario):
    """Per robot, its place when the centre passes each corner of the path's polyline and the goal:
    the go-to-pose controller's waypoints (its speed is proportional to the distance to the next
    one, so they must be the corners, not a dense chain)."""
    from planner.path import robot_positions_m
    from planner.transport_rig import robot_slots

    corners = np.asarray(path.corners_xy_m, float)[1:-1]
    s = [float(path.s_m[np.argmin(np.linalg.norm(path.xy_m - c, axis=-1))]) for c in corners]
    s = np.array([*s, path.length_m])
    return tuple(tuple(map(tuple, robot_positions_m(path, s, slot.offset_m))) for slot in robot_slots(scenario))


def prepare(scenario, controller: str, plan=None, *, speed_m_s: float | None = None) -> SimulationSetup:
    """The shared part of every run of ``controller`` on ``scenario``.

    ``plan`` (a planner.plan_file.Plan) is needed by ``plan`` and ``mpc``; planned here with the
    offline pipeline when not given. ``speed_m_s`` is the baseline's transport speed (default:
    the scenario's target mean speed, else the paper's 5 cm/s).
    """
    from planner.mpc import trap_settings_from_scenario
    from planner.pipeline import plan_geometry
    from planner.scenario_checks import plant_settings
    from planner.transport_rig import (acoustic_bead, acoustic_rig, force_derating, nominal_trap_board_m, trap_kind,
                                       trap_model)

    if controller not in CONTROLLERS:
        raise ValueError(f"controller {controller!r}: allowed: {', '.join(CONTROLLERS)}")
    kind = "single" if scenario.rig.kind == "single" else scenario.rig.docking
    geometry = PairGeometry(separation_m=scenario.rig.separation_m)
    rig = acoustic_rig(scenario)
    bead = acoustic_bead(scenario)
    nominal = nominal_trap_board_m(scenario)
    model = trap_model(scenario)
    constraints = TrapConstraints(model, trap_settings_from_scenario(scenario))
    raw = trap_model(scenario, derate=False)
    factor = force_derating(scenario)
    rest_offsets = {derated: _rest_offset_board_m(rig, trap_kind(scenario), nominal, bead, factor if derated else 1.0)
                    for derated in (True, False)}
    stiffness = {derated: max(float(raw.evaluate(f"stiffness_{a}", np.zeros(3))) for a in "xyz") / (factor if derated else 1.0)
                 for derated in (True, False)}
    mounts = (independent_mount(),) if kind == "single" else (geometry.mount, geometry.mount)
    path = plan_geometry(scenario)
    speed = speed_m_s or scenario.limits.target_mean_speed_m_s or 0.05
    if controller != "baseline" and plan is None:
        from planner.pipeline import plan_transport

        plan = plan_transport(scenario)
    if controller == "baseline":
        times, centre, s_m = _constant_speed_reference(path, speed, scenario.limits.accel_m_s2)
        offsets = np.zeros((times.size, 3))
        leader = _leader_on_path(path, scenario, s_m)
    else:
        times = np.asarray(plan.times_s, float)
        poses = np.stack([r.pose for r in plan.robots])
        centre = poses.mean(axis=0) if kind != "single" else poses[0].copy()
        centre[:, 2] = np.unwrap(poses[0][:, 2])
        offsets = np.asarray(plan.boards[0].offset_board_m, float)
        leader = np.asarray(plan.robots[0].pose, float).copy()
        leader[:, 2] = np.unwrap(leader[:, 2])
    d = scenario.disturbances
    clock = clock_from_disturbances(d.clock_preset, d.clock_offset_s, d.frequency_offset_hz) if kind != "single" \
        else ClockSync("ideal")
    start_heading = scenario.route.start.yaw_rad
    start = np.array([scenario.route.start.x_m, scenario.route.start.y_m,
                      float(path.heading_rad[np.searchsorted(path.s_m, 0.0)]) if start_heading is None else start_heading])
    return SimulationSetup(
        scenario=scenario, controller=controller, kind=kind, geometry=geometry, mounts=mounts,
        plant_settings=plant_settings(scenario), rig=rig, bead=bead, trap_kind=trap_kind(scenario),
        nominal_board_m=_nominal_board_targets(kind, nominal, geometry, mounts), rest_offsets_board_m=rest_offsets,
        force_derating=factor, stiffest_n_m=stiffness,
        constraints=constraints, start_pose=start,
        goal_xy_m=np.array([scenario.route.goal.x_m, scenario.route.goal.y_m]),
        reference_time_s=times, reference_centre=centre, reference_leader=leader,
        reference_offset_board_m=offsets,
        robot_waypoints_m=_robot_waypoints(path, scenario), goal_heading_rad=float(path.heading_rad[-1]),
        speed_m_s=float(speed), plan=plan, clock=clock)


def with_clock(setup: SimulationSetup, clock: ClockSync) -> SimulationSetup:
    """The same setting with another clock model (sync-tolerance sweeps)."""
    return replace(setup, clock=clock)


def make_strategy(setup: SimulationSetup, mpc_controller=None):
    """A fresh strategy for one run; ``mpc_controller`` (``build_mpc``'s result) is reused across
    runs and reset each time."""
    from planner.strategies import BaselineStrategy, MpcStrategy, PlanStrategy

    timing = setup.scenario.timing
    frames = int(round(timing.board_rate_hz / timing.command_rate_hz))
    if setup.controller == "baseline":
        return BaselineStrategy(setup.kind, frames, setup.nominal_board_m, setup.robot_waypoints_m,
                                setup.goal_heading_rad, setup.speed_m_s, setup.geometry)
    if setup.controller == "plan":
        return PlanStrategy(setup.kind, frames, setup.nominal_board_m, setup.plan, setup.geometry)
    controller, budget = mpc_controller or build_mpc(setup)
    controller.reset()
    return MpcStrategy(setup.kind, frames, setup.nominal_board_m, controller, budget)


def build_mpc(setup: SimulationSetup):
    """The online MPC for the setup's scenario, tracking its plan: (controller, its real-time budget)."""
    from planner.mpc import ModelPredictiveController, geometry_from_scenario
    from planner.ocp_model import build_model
    from planner.reference import reference_from_setpoints

    scenario, plan = setup.scenario, setup.plan
    trap_model = setup.constraints.model
    model = build_model(geometry_from_scenario(scenario, trap_model), 1.0 / scenario.timing.mpc_rate_hz)
    poses = np.stack([r.pose for r in plan.robots], axis=1)
    speeds = np.stack([np.stack([r.wheel_speed_right_m_s, r.wheel_speed_left_m_s], axis=-1) for r in plan.robots], axis=1)
    reference = reference_from_setpoints(model, plan.times_s, poses, speeds, plan.boards[0].offset_board_m)
    controller = ModelPredictiveController.from_scenario(scenario, trap_model, reference)
    # Simulated time does not wait for the solver: a wall-clock budget would make runs depend on
    # the machine's load. Every solve counts as on time here; the log counts the ones over budget.
    budget = controller.time_budget_s
    controller.time_budget_s = math.inf
    return controller, budget


@dataclass
class RunRecord:
    """What the robot side of one run produced (before the bead flies)."""

    seed: int
    command_time_s: np.ndarray
    """(K,) start of each command period."""
    wheel_commands_m_s: np.ndarray
    """(K, R, 2)."""
    phase_levels: np.ndarray
    """(K * F, B, C) uint8 levels commanded at the board frames."""
    duty_levels: np.ndarray
    """(K * F, B, C) uint8 duty levels (0..64) commanded at the board frames."""
    targets_board_m: np.ndarray
    """(K * F, B, 3) the trap commanded in each board's frame at the board frames."""
    trace_time_s: np.ndarray
    robot_poses: np.ndarray
    """(R, n, 3) at the plant's substeps."""
    world_T_boards: np.ndarray
    """(B, n, 4, 4) at the plant's substeps."""
    goal_time_s: float | None
    events: list = field(default_factory=list)
    solver: dict = field(default_factory=dict)
    bead_world_m: np.ndarray | None = None
    """(M, 3) at the bead steps when the bead flew with the robots (bead feedback)."""
    escape_time_s: float | None = None


def _measure(poses: np.ndarray, rng: np.random.Generator, settings: SimulationSettings) -> np.ndarray:
    noise = rng.standard_normal(poses.shape) * np.array([settings.mocap_noise_m, settings.mocap_noise_m,
                                                         settings.mocap_noise_rad])
    return poses + noise


def drive_run(setup: SimulationSetup, seed: int, settings: SimulationSettings, strategy=None,
              end_time_s: float | None = None, bead_flight=None) -> RunRecord:
    """The robots' side of one run: measure, control, drive the boards, step the plant.

    ``bead_flight`` (bead feedback, a ``TrackedBead``): advanced every command period with the
    period's board poses and drive; the bead position it returns is what the MPC sees next.
    """
    timing = setup.scenario.timing
    period = 1.0 / timing.command_rate_hz
    frames = int(round(timing.board_rate_hz / timing.command_rate_hz))
    strategy = strategy or make_strategy(setup)
    start = setup.reference_centre[0] if setup.controller != "baseline" else setup.start_pose
    plant = RigPlant(setup.kind, start, settings=setup.plant_settings, mount=setup.mounts[0],
                     geometry=setup.geometry, seed=seed, record=bead_flight is None)
    layout = _board_layout(setup)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x30CA]))
    end = setup.duration_s + settings.extra_time_s if end_time_s is None else end_time_s
    if settings.max_time_s is not None:
        end = min(end, settings.max_time_s)
    steps = int(math.ceil(end / period))
    times = np.arange(steps) * period
    wheels = np.zeros((steps, plant.robot_count, 2))
    levels = np.zeros((steps * frames, setup.board_count, setup.rig.channel_count), np.uint8)
    duties = np.full(levels.shape, FULL_DUTY_LEVEL, np.uint8)
    targets = np.zeros((steps * frames, setup.board_count, 3))
    goal_time = None
    arrived_at = None
    bead = None
    pose_rows: list[np.ndarray] = []
    board_rows: list[np.ndarray] = []
    trace_times: list[float] = []
    if bead_flight is not None:
        pose_rows.append(plant.robot_poses())
        board_rows.append(plant.board_poses())
        trace_times.append(0.0)
    for k, t in enumerate(times):
        true_poses = plant.robot_poses()
        measured = MeasuredState(robot_poses=_measure(true_poses, rng, settings), bead_world_m=bead)
        drive = strategy.drive(float(t), measured, period)
        wheels[k] = drive.wheel_speeds_m_s
        span = slice(k * frames, (k + 1) * frames)
        targets[span] = drive.trap_targets_board_m
        levels[span] = drive.phase_levels if drive.phase_levels is not None else synthesise_levels(layout, drive.trap_targets_board_m)
        if drive.duty_levels is not None:
            duties[span] = drive.duty_levels
        if bead_flight is None:
            plant.step(drive.wheel_speeds_m_s, period)
        else:
            substeps = max(1, int(round(period / setup.plant_settings.max_substep_s)))
            for _ in range(substeps):
                plant.step(drive.wheel_speeds_m_s, period / substeps)
                pose_rows.append(plant.robot_poses())
                board_rows.append(plant.board_poses())
                trace_times.append(plant.time_s)
            window = slice(len(trace_times) - substeps - 1, len(trace_times))
            bead = bead_flight.advance(float(t), np.asarray(trace_times[window]), np.stack(board_rows[window], axis=1),
                                       levels[span], duties[span], targets[span])
        # Arrived: the trap the rig holds the bead in (leader board's true pose) is over the goal.
        board = plant.board_poses()[0]
        trap_xy = (board[:3, :3] @ targets[(k + 1) * frames - 1, 0] + board[:3, 3])[:2]
        if goal_time is None and np.linalg.norm(trap_xy - setup.goal_xy_m) <= settings.goal_tolerance_m:
            goal_time = float(t + period)
            arrived_at = k
        if arrived_at is not None and (k - arrived_at) * period >= settings.settle_s and end_time_s is None:
            steps = k + 1
            break
    times, wheels = times[:steps], wheels[:steps]
    levels, duties, targets = levels[:steps * frames], duties[:steps * frames], targets[:steps * frames]
    if bead_flight is None:
        trace = plant.trace()
        trace_time, robot_poses, boards = trace.time_s, trace.robot_poses, trace.world_T_boards
    else:
        trace_time = np.asarray(trace_times)
        robot_poses = np.stack(pose_rows, axis=1)
        boards = np.stack(board_rows, axis=1)
    events = [] if goal_time is None else [SimEvent(goal_time, "goal_reached", "trap within "
                                                    f"{settings.goal_tolerance_m * 100:.0f} cm of the goal")]
    log = strategy.log
    if log.safe_stop_at_s is not None:
        events.append(SimEvent(log.safe_stop_at_s, "safe_stop", "MPC switched to the trap-safe stop"))
    if goal_time is None:
        events.append(SimEvent(float(times[-1] + period), "timeout", "the rig did not reach the goal"))
    record = RunRecord(seed=seed, command_time_s=times, wheel_commands_m_s=wheels, phase_levels=levels, duty_levels=duties,
                       targets_board_m=targets, trace_time_s=trace_time, robot_poses=robot_poses,
                       world_T_boards=boards, goal_time_s=goal_time, events=events, solver=log.summary())
    if bead_flight is not None:
        record.bead_world_m, record.escape_time_s = bead_flight.result()
    return record


def _frame_trap_world(flight: BeadFlight, record: RunRecord, frame_times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Board poses (F, B, 4, 4) and the trap's rest point (F, 3) at the board frames."""
    poses = interpolate_poses(frame_times, record.trace_time_s, record.world_T_boards)
    targets = hold(record.targets_board_m, frame_times.size)
    return poses, flight.rest_points(poses, targets)


def _holding_margin(setup: SimulationSetup, poses: np.ndarray, targets: np.ndarray, rate_hz: float) -> np.ndarray:
    """1 - the used fraction of the holding acceleration (planner.trap_constraints) at each frame,
    from the trap's true acceleration in the leader board's frame (robot motion, vibration, tilt
    and the offset's own motion)."""
    trap = np.einsum("fij,fj->fi", poses[:, 0, :3, :3], targets[:, 0]) + poses[:, 0, :3, 3]
    accel_world = np.gradient(np.gradient(trap, axis=0), axis=0) * rate_hz**2
    accel_board = np.einsum("fji,fj->fi", poses[:, 0, :3, :3], accel_world)
    offset = targets[:, 0] - setup.nominal_board_m[0]
    return np.asarray(setup.constraints.margins(offset, accel_board)["holding_margin"], float).reshape(-1)


def assemble(setup: SimulationSetup, record: RunRecord, bead_frames: np.ndarray, drop_time_s: float | None,
             flight: BeadFlight, settings: SimulationSettings) -> SimulationResult:
    """One run's result at the record rate, with its summary."""
    from planner.scenario import scenario_to_mapping

    board_rate = flight.board_rate
    frames = record.phase_levels.shape[0]
    frame_times = (np.arange(frames) + 1) / board_rate
    poses, trap = _frame_trap_world(flight, record, frame_times)
    targets = record.targets_board_m[:frames]
    margin = _holding_margin(setup, poses, targets, board_rate)
    every = max(1, int(round(board_rate / settings.record_rate_hz)))
    pick = np.arange(every - 1, frames, every)
    times = frame_times[pick]
    bead = np.array(bead_frames[:frames][pick])
    if drop_time_s is not None:
        bead[times > drop_time_s] = np.nan
    target = _target_path(setup, times, flight.rest_offset_board_m)
    robot_poses = np.stack([np.column_stack([np.interp(times, record.trace_time_s, record.robot_poses[r, :, i])
                                             for i in range(3)]) for r in range(record.robot_poses.shape[0])])
    command_index = np.clip(np.searchsorted(record.command_time_s, times, side="right") - 1, 0,
                            record.command_time_s.size - 1)
    margin_min = np.minimum.reduceat(margin, np.arange(0, frames, every))[:pick.size]
    events = list(record.events)
    if drop_time_s is not None:
        events.append(SimEvent(float(drop_time_s), "drop", f"bead more than {DROP_DISTANCE_M * 1e3:.0f} mm from its trap"))
    events.sort(key=lambda e: e.time_s)
    clock = {} if setup.board_count == 1 else {
        "name": setup.clock.name, "offset_s": setup.clock.offset_s, "frequency_offset_hz": setup.clock.frequency_offset_hz,
        "resync_period_s": None if math.isinf(setup.clock.resync_period_s) else setup.clock.resync_period_s}
    result = SimulationResult(
        scenario=scenario_to_mapping(setup.scenario), controller=setup.controller, seed=record.seed, clock=clock,
        settings={**asdict(settings), "bead_rate_hz": flight.rate, "board_rate_hz": board_rate,
                  "command_rate_hz": setup.scenario.timing.command_rate_hz, "drop_distance_m": DROP_DISTANCE_M,
                  "speed_m_s": setup.speed_m_s},
        time_s=times, robot_poses=robot_poses, world_T_boards=np.moveaxis(poses[pick], 0, 1),
        phase_levels=np.moveaxis(record.phase_levels[pick], 0, 1), bead_world_m=bead, trap_world_m=trap[pick],
        target_world_m=target, holding_margin=margin_min,
        wheel_commands_m_s=np.moveaxis(record.wheel_commands_m_s[command_index], 0, 1), events=tuple(events))
    return replace(result, summary=summarise(result, record.goal_time_s, record.solver))


def _target_path(setup: SimulationSetup, times: np.ndarray, rest_offset_board_m: np.ndarray) -> np.ndarray:
    """Where the bead should be: the reference leader's board (nominal mount, no vibration) with
    the planned trap offset and the bead's rest offset, at the given times."""
    t = setup.reference_time_s
    leader = np.column_stack([np.interp(times, t, setup.reference_leader[:, i]) for i in range(3)])
    offset = np.column_stack([np.interp(times, t, setup.reference_offset_board_m[:, i]) for i in range(3)])
    boards = board_world_pose(leader, setup.mounts[0])
    local = setup.nominal_board_m[0] + offset + rest_offset_board_m
    return np.einsum("tij,tj->ti", boards[:, :3, :3], local) + boards[:, :3, 3]


def simulate_setup(setup: SimulationSetup, seeds, settings: SimulationSettings = SimulationSettings()
                   ) -> list[SimulationResult]:
    """Runs of one setting, one per seed: the robots one after the other, the beads together."""
    seeds = [int(s) for s in seeds]
    mpc = build_mpc(setup) if setup.controller == "mpc" else None
    if settings.bead_feedback:
        results = []
        for seed in seeds:
            tracker = TrackedBead(setup, settings, seed)
            record = drive_run(setup, seed, settings, make_strategy(setup, mpc), bead_flight=tracker)
            results.append(assemble(setup, record, record.bead_world_m, record.escape_time_s, tracker.flight, settings))
        return results
    records = [drive_run(setup, seed, settings, make_strategy(setup, mpc)) for seed in seeds]
    frames, escape, flight = fly_beads(setup, records, settings)
    return [assemble(setup, r, frames[i], None if np.isnan(escape[i]) else float(escape[i]), flight, settings)
            for i, r in enumerate(records)]


def simulate_batch(scenario, controller: str, seeds, *, plan=None, settings: SimulationSettings = SimulationSettings(),
                   speed_m_s: float | None = None, clock: ClockSync | None = None) -> list[SimulationResult]:
    """``simulate`` for many seeds of one setting at once."""
    setup = prepare(scenario, controller, plan, speed_m_s=speed_m_s)
    if clock is not None:
        setup = with_clock(setup, clock)
    return simulate_setup(setup, seeds, settings)


def simulate(scenario, controller: str = "mpc", *, seed: int | None = None, plan=None,
             settings: SimulationSettings = SimulationSettings(), speed_m_s: float | None = None,
             clock: ClockSync | None = None) -> SimulationResult:
    """One closed-loop run of ``controller`` on ``scenario`` (seed: the scenario's by default)."""
    seed = scenario.disturbances.seed if seed is None else seed
    return simulate_batch(scenario, controller, [seed], plan=plan, settings=settings, speed_m_s=speed_m_s,
                          clock=clock)[0]
