"""The rig runtime: one loop that runs a plan (or the online MPC) on real or virtual robots and boards.

``run_plan(plan, rig, options, log_path)`` does the whole run: assembles the rig (for the
virtual rig it starts the virtual devices and the simulated world itself), connects and arms the
robots, switches the boards on with the plan's first trap, runs the loop, and on any way out of
it brings the rig to a trap-safe stop, holds the trap until the operator's word or the release
timeout, and shuts everything down whatever happened.

One clock: ``time.monotonic()``, with the run's time 0 at the loop's start. The loop ticks at the
board rate (the rig's, at most the plan's); every ``board/command`` ticks it is a command tick:
received messages are logged, poses read, watchdogs checked, the controller run and the wheel
commands sent (about 100 Hz); the MPC runs every ``command/mpc`` command ticks; heartbeats go to
every device at the heartbeat rate. Each tick's lateness against its schedule, the command
period's jitter, skipped ticks and late MPC steps are counted.

Controllers: ``plan`` (plan playback: robots' tracking controller on each robot's planned poses,
the plan's quantised phases frame by frame) and ``mpc`` (planner.mpc tracking the plan, offsets
interpolated with ruckig and synthesised into phases, planner.runtime.trap_drive).

The trap-safe stop (planner.safe_stop) starts from the commanded wheel speeds and accelerations
and the trap's current offset: robots decelerate within the holding limits while the boards keep
the trap; at rest the robots get ``stop`` (latched, no current). A second interrupt stops the
robots at once and switches the boards off.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from acoustics.quantise import duty_to_amplitude, level_to_phase
from planner.runtime.lossy import LossyTransport
from planner.runtime.mocap import MocapReceiver
from planner.runtime.pose_sources import FusedPoses, MocapPoses, OdometryPoses, SimulatedPoses, poses_array
from planner.runtime.rig_config import RigConfig
from planner.runtime.supervisor import RunEvent, Supervisor, silent_devices
from planner.runtime.telemetry_log import TelemetryLog
from planner.runtime.trap_drive import OffsetInterpolator, OffsetLimits, PhaseSynthesis
from planner.runtime.virtual_world import VirtualWorld, WorldReport, WorldSettings

CONTROLLERS = ("plan", "mpc")
SWITCH_INTERVAL_S = 0.0005
"""How often Python hands the interpreter between threads during a run."""


@dataclass(frozen=True)
class FaultInjection:
    """Fault drills on the virtual rig (times are run times, s)."""

    kill_robot: tuple[int, float] | None = None
    """(robot index, time): SIGKILL that virtual robot's firmware."""
    drop_rate: float = 0.0
    """Share of datagrams lost in each direction on every device link."""
    mocap_silent: tuple[float, float] | None = None
    """(start, duration): the motion-capture stream is silent."""
    mocap_jump: tuple[float, float] | None = None
    """(time, dx in m): from then on the motion-capture stream reports every body shifted by dx
    along x (a pose jump; the receiver calls it one after a run of outliers)."""
    mpc_fail_at_s: float | None = None
    """From then on the MPC's time budget is 0: every solve is late (the real solver still runs)."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.drop_rate < 1.0:
            raise ValueError(f"drop_rate = {self.drop_rate!r}: allowed: a share in [0, 1)")
        if self.mocap_silent is not None and not self.mocap_silent[1] > 0:
            raise ValueError(f"mocap_silent = {self.mocap_silent!r}: allowed: (start, duration > 0) in s")
        if self.mocap_jump is not None and not (math.isfinite(self.mocap_jump[1]) and self.mocap_jump[1] != 0):
            raise ValueError(f"mocap_jump = {self.mocap_jump!r}: allowed: (time in s, a non-zero finite dx in m)")


@dataclass(frozen=True)
class RunOptions:
    """How one run goes (rates, key, pose source and watchdogs are the rig's)."""

    controller: str = "plan"
    time_limit_s: float | None = None
    """End the run with a trap-safe stop after this long (None: the plan's duration)."""
    release_timeout_s: float | None = None
    """Hold the trap this long after the stop unless the operator releases it (None: the rig's)."""
    min_holding_margin: float = 0.1
    """A commanded motion that uses more than 90 % of the trap's holding acceleration is a fault."""
    start_tolerance_m: float = 0.05
    """Each robot must be this close to its plan's start pose."""
    capture_s: float = 0.3
    """The first trap is held this long, robots armed and still, before the loop moves them."""
    realtime_priority: int | None = 10
    """SCHED_FIFO priority of the loop's thread while it runs (Linux, needs CAP_SYS_NICE; refused:
    the loop runs at normal priority and the log says so). None: leave the scheduling alone."""
    mpc_time_budget_s: float | None = None
    """Longest MPC solve that counts as on time (None: the MPC's own, 40 % of its period)."""
    log_frames: bool = True
    """Log every phase frame sent (at the board rate); off: every tenth."""
    world: WorldSettings = WorldSettings()
    faults: FaultInjection = FaultInjection()

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller {self.controller!r}: allowed: {', '.join(CONTROLLERS)}")
        if self.time_limit_s is not None and not self.time_limit_s > 0:
            raise ValueError(f"time_limit_s = {self.time_limit_s!r}: allowed: a positive time")
        if self.release_timeout_s is not None and self.release_timeout_s < 0:
            raise ValueError(f"release_timeout_s = {self.release_timeout_s!r}: allowed: >= 0")


class Interrupts:
    """Operator interrupts (Ctrl-C) counted by a signal handler; the loop polls ``count``."""

    def __init__(self) -> None:
        self.count = 0

    def press(self, *_: object) -> None:
        self.count += 1


@dataclass(frozen=True)
class LoopStats:
    """Deadline monitoring and traffic of one run."""

    ticks: int
    command_ticks: int
    late_ticks: int
    """Ticks that started more than half a board period after their schedule."""
    skipped_ticks: int
    command_period_jitter_median_s: float
    """|actual command period - nominal| over the run: median, p99, max."""
    command_period_jitter_p99_s: float
    command_period_jitter_max_s: float
    tick_lateness_p99_s: float
    mpc_steps: int
    mpc_late_steps: int
    mpc_failed_steps: int
    mpc_solve_median_s: float
    mpc_solve_p99_s: float
    commands_sent: int
    frames_sent: int
    heartbeats_sent: int
    messages_received: int
    latency_median_s: float
    """Heartbeat sent by the loop -> the robot's answer stamped on its clock (mapped to ours)."""
    latency_p99_s: float
    latency_samples: int
    datagrams_dropped: int
    """By the lossy-link drill (both directions)."""


@dataclass(frozen=True)
class RunResult:
    """How a run ended and what it measured."""

    stop_reason: str | None
    """The fault or ending that started the trap-safe stop."""
    final_phase: str
    """``released`` after a normal end, ``aborted`` after a second interrupt."""
    events: tuple[RunEvent, ...]
    stats: LoopStats
    log_path: Path
    duration_s: float
    safe_stop_duration_s: float | None
    world: WorldReport | None
    """The simulated world's report (virtual rig)."""
    bead_kept: bool | None
    """Virtual rig: the bead stayed in its trap until the trap was released."""
    path_error_m: float | None
    """Virtual rig: largest distance of a robot's true position from its planned path until the stop."""
    track_error_m: float | None
    """Virtual rig: the same from the planned position at the same run time (early or late counts).
    On a loaded machine the virtual firmware falls behind the wall clock (it pauses rather than
    bursting) and the world with it: see ``world.sim_time_s`` against ``world.host_span_s``."""
    t0_host_s: float
    device_pids: tuple[int, ...] = ()
    """Virtual rig: the processes of its virtual devices (all ended by the time this is returned)."""

    @property
    def faulted(self) -> bool:
        return self.stop_reason not in (None, "plan_complete", "time_limit")


@contextlib.contextmanager
def _realtime(priority: int | None, log: TelemetryLog):
    """The calling thread (the loop's) at SCHED_FIFO ``priority`` for the block.

    Only the loop's thread: tried with the receiving threads, the virtual devices' bridges and
    their processes one priority below as well, the bridges (which step the plant in Python)
    starved the bead's thread and each other of the interpreter on 2 cores, and the world fell
    seconds behind the wall clock."""
    if priority is None or not hasattr(os, "sched_setscheduler"):
        yield
        return
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as error:
        log.write("event", t=0.0, name="normal_priority", detail=f"real-time priority refused: {error.strerror}")
        yield
        return
    try:
        yield
    finally:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def _percentile(values, q: float) -> float:
    return float(np.percentile(values, q)) if len(values) else math.nan


def _payload_fields(payload) -> dict:
    fields = dataclasses.asdict(payload)
    return {k: (bytes(v).hex() if isinstance(v, tuple) else v) for k, v in fields.items()}


class _PreviewFeeder:
    """Hands the loop's latest state to the live preview on a thread of its own: drawing (and the
    preview's field slices, tens of ms of work) must never delay the loop's ticks. States the
    viewer had no time for are skipped, never queued."""

    def __init__(self, preview) -> None:
        self.preview = preview
        self._latest = None
        self._ready = threading.Condition()
        self._closed = False
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._feed, name="live-preview", daemon=True)
        self._thread.start()

    def offer(self, state) -> None:
        with self._ready:
            self._latest = state
            self._ready.notify()

    def _feed(self) -> None:
        while True:
            with self._ready:
                while self._latest is None and not self._closed:
                    self._ready.wait()
                if self._closed:
                    return
                state, self._latest = self._latest, None
            try:
                self.preview.update(state)
            except Exception as error:  # a viewer that went away does not stop the run
                self.error = error
                return

    def close(self) -> None:
        with self._ready:
            self._closed = True
            self._ready.notify()
        self._thread.join(timeout=5.0)


class _Rig:
    """The assembled rig of one run: drivers, pose source, world (virtual), receiver (mocap)."""

    def __init__(self, stack: contextlib.ExitStack, plan, setup, rig: RigConfig, options: RunOptions) -> None:
        from robots.drivers import AcousticClientDriver, MonaDriver, UdpTransport
        from robots.protocol import load_key
        from robots.virtual_devices import ACOUSTIC_DEVICE_ID, MONA_DEVICE_ID, build_firmware, write_rig_key_file

        self.robot_entries = rig.robots[:len(plan.robots)]
        self.board_entries = rig.boards[:len(plan.boards)]
        if len(self.robot_entries) != len(plan.robots) or len(self.board_entries) != len(plan.boards):
            raise ValueError(f"rig {rig.name!r}: the plan needs {len(plan.robots)} robot(s) and {len(plan.boards)} "
                             f"board(s), the rig has {len(rig.robots)} and {len(rig.boards)}")
        self.world: VirtualWorld | None = None
        self.receiver: MocapReceiver | None = None
        self.transports: list[LossyTransport] = []
        drop = options.faults.drop_rate
        if rig.virtual:
            build_firmware()
            folder = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="ctransport-rig-")))
            key_file = write_rig_key_file(folder)
            start = setup.reference_centre[0]
            self.world = stack.enter_context(VirtualWorld(
                setup, key_file, start, options.world, tuple(e.id for e in self.robot_entries),
                tuple(e.id for e in self.board_entries)))
            robot_addresses = [self.world.robot_address(i) for i in range(len(self.robot_entries))]
            board_addresses = [self.world.board_address(i) for i in range(len(self.board_entries))]
        else:
            faults = options.faults
            if drop or faults.kill_robot or faults.mocap_silent or faults.mocap_jump:
                raise ValueError("fault drills (kill, drop, mocap silence or jump) run on the virtual rig only")
            key_file = rig.key_file
            robot_addresses = [(e.host, e.port) for e in self.robot_entries]
            board_addresses = [(e.host, e.port) for e in self.board_entries]
        key = load_key(key_file)

        def transport(address, index):
            base = UdpTransport(address)
            if drop <= 0:
                return base
            lossy = LossyTransport(base, drop, seed=options.world.seed * 101 + index)
            self.transports.append(lossy)
            return lossy

        self.addresses = {**{f"robot{e.id}": a for e, a in zip(self.robot_entries, robot_addresses)},
                          **{f"board{e.id}": a for e, a in zip(self.board_entries, board_addresses)}}
        self.robots = {e.id: stack.enter_context(MonaDriver(transport(a, i), key, MONA_DEVICE_ID - 1 + e.id))
                       for i, (e, a) in enumerate(zip(self.robot_entries, robot_addresses))}
        self.boards = {e.id: stack.enter_context(AcousticClientDriver(transport(a, 10 + i), key, ACOUSTIC_DEVICE_ID - 1 + e.id))
                       for i, (e, a) in enumerate(zip(self.board_entries, board_addresses))}
        starts = {e.id: tuple(float(v) for v in plan.robots[i].pose[0]) for i, e in enumerate(self.robot_entries)}
        source = rig.pose_source
        if source in ("mocap", "fusion"):
            host, port = rig.mocap_listen if rig.mocap_listen else ("127.0.0.1", 0)
            self.receiver = stack.enter_context(MocapReceiver(host, port))
            bodies = {e.id: (e.mocap_body if e.mocap_body is not None else e.id) for e in self.robot_entries}
            if self.world is not None:
                self.world.stream_mocap(self.receiver.address, tuple(bodies[e.id] for e in self.robot_entries))
            mocap = MocapPoses(self.receiver, bodies)
        if source == "simulated":
            if self.world is None:
                raise ValueError("pose_source 'simulated' needs the virtual rig")
            self.poses = SimulatedPoses(self.world)
        elif source == "mocap":
            self.poses = mocap
        else:
            self.odometry = OdometryPoses(self.robots, starts)
            self.poses = self.odometry if source == "odometry" else FusedPoses(self.odometry, mocap)
        self.starts = starts

    def devices(self) -> dict[str, object]:
        return {**{f"robot{i}": d for i, d in self.robots.items()}, **{f"board{i}": d for i, d in self.boards.items()}}

    def dropped(self) -> int:
        return sum(t.sent_dropped + t.received_dropped for t in self.transports)


class _Runtime:
    """One run's loop state (see the module docstring)."""

    def __init__(self, plan, setup, rig: RigConfig, options: RunOptions, log: TelemetryLog, hw: _Rig,
                 interrupts: Interrupts, release_requested: Callable[[], bool] | None, preview) -> None:
        from planner.mpc import MeasuredState, geometry_from_scenario
        from planner.ocp_model import build_model
        from planner.safe_stop import StopLimits
        from planner.strategies import PlanStrategy

        self.plan, self.setup, self.rig, self.options, self.log, self.hw = plan, setup, rig, options, log, hw
        self.interrupts, self.release_requested, self.preview = interrupts, release_requested, preview
        self.MeasuredState = MeasuredState
        scenario = setup.scenario
        self.board_hz = min(rig.rates.board_hz, plan.board_rate_hz)
        self.command_hz = plan.command_rate_hz
        self.ticks_per_command = int(round(self.board_hz / self.command_hz))
        if self.ticks_per_command < 1 or abs(self.ticks_per_command * self.command_hz - self.board_hz) > 1e-6:
            raise ValueError(f"rates.board = {self.board_hz:g} Hz: allowed: a whole multiple of the plan's command "
                             f"rate {self.command_hz:g} Hz")
        self.board_period = 1.0 / self.board_hz
        self.command_period = 1.0 / self.command_hz
        self.commands_per_heartbeat = max(1, int(round(self.command_hz / rig.rates.heartbeat_hz)))
        self.commands_per_mpc = max(1, int(round(self.command_hz / scenario.timing.mpc_rate_hz)))
        self.robot_ids = [e.id for e in hw.robot_entries]
        self.board_ids = [e.id for e in hw.board_entries]
        self.supervisor = Supervisor(on_event=lambda e: log.write("event", t=e.t_s, name=e.name, detail=e.detail))
        self.tracker = PlanStrategy(setup.kind, 1, setup.nominal_board_m, plan, setup.geometry)
        self.synthesis = PhaseSynthesis(setup)
        self.model = build_model(geometry_from_scenario(scenario, setup.constraints.model), 1.0 / scenario.timing.mpc_rate_hz)
        limits = scenario.limits
        self.stop_limits = StopLimits(limits.wheel_speed_m_s, limits.accel_m_s2, limits.jerk_m_s3)
        self.mpc = None
        self.mpc_output = None
        if options.controller == "mpc":
            from planner.simulation import build_mpc

            # The simulation's MPC lets every solve be on time; on the rig the real-time budget holds.
            self.mpc, budget = build_mpc(setup)
            self.mpc.time_budget_s = budget if options.mpc_time_budget_s is None else options.mpc_time_budget_s
        self.interpolator = OffsetInterpolator(len(self.board_ids), self.board_period,
                                               np.asarray([b.offset_board_m[0] for b in plan.boards]), OffsetLimits())
        self.duty = np.asarray([b.duty_levels[0] for b in plan.boards], np.uint8)
        # Loop state.
        self.wheels = np.zeros((len(self.robot_ids), 2))
        self.previous_wheels = np.zeros_like(self.wheels)
        self.offsets = np.asarray([b.offset_board_m[0] for b in plan.boards], float)
        self.levels = np.asarray([b.phase_levels[0] for b in plan.boards], np.uint8)
        self.leader_target = self.tracker.targets[0, 0]
        """Plan playback: the trap's planned place on the leader's board (undocked pair)."""
        self.stop = None
        self.stop_started_s: float | None = None
        self.holding_since_s: float | None = None
        self.last_pose_t = {i: -math.inf for i in self.robot_ids}
        self.last_poses = {i: None for i in self.robot_ids}
        self.last_logged: dict[str, object] = {}
        self.last_heard: dict[str, float] = {}
        self.heartbeat_sent: dict[int, list[float]] = {i: [] for i in self.robot_ids}
        self.latencies: list[float] = []
        self.command_starts: list[float] = []
        self.lateness: list[float] = []
        self.late_ticks = self.skipped_ticks = 0
        self.counts = {"commands": 0, "frames": 0, "heartbeats": 0, "received": 0}
        self.mpc_solve_times: list[float] = []
        self.mpc_late = self.mpc_failed = self.mpc_steps = 0
        self.finished = False
        self.killed = False
        self.mocap_silenced = False
        self.mocap_jumped = False
        self.margin = 1.0  # the holding margin of the last commanded motion (1: unloaded trap)
        self.mpc_forced = False
        self.end_s = min(plan.duration_s, options.time_limit_s or math.inf)
        self.release_timeout_s = rig.watchdog.release_timeout_s if options.release_timeout_s is None \
            else options.release_timeout_s
        self.interrupts_seen = 0
        self.t0 = math.nan

    # -- start ---------------------------------------------------------------------------------
    def start(self) -> None:
        from robots.protocol import SyncRole

        wd = self.rig.watchdog

        @contextlib.contextmanager
        def reaching(name: str):
            try:
                yield
            except TimeoutError as error:  # one line for the operator: which device, where
                host, port = self.hw.addresses[name]
                raise TimeoutError(f"{name} at {host}:{port} did not answer ({error}): check its address, "
                                   f"power and key") from None

        for robot_id, driver in self.hw.robots.items():
            with reaching(f"robot{robot_id}"):
                driver.connect(timeout_s=3.0)
                driver.arm(link_timeout_s=wd.device_timeout_s, timeout_s=3.0)
        for index, (board_id, driver) in enumerate(self.hw.boards.items()):
            role = SyncRole.STANDALONE if len(self.hw.boards) == 1 else (SyncRole.LEADER if index == 0 else SyncRole.FOLLOWER)
            with reaching(f"board{board_id}"):
                driver.configure(sync_role=role, output_enabled=True, timeout_s=3.0)
        for driver in self.hw.robots.values():
            driver.wait_for(lambda d=driver: d.telemetry is not None, 3.0, "first telemetry")
        if isinstance(self.hw.poses, (OdometryPoses, FusedPoses)):
            self.hw.odometry.anchor()
        # The first trap on, robots armed and still: the bead is in its trap before anything moves.
        deadline = time.monotonic() + self.options.capture_s
        while time.monotonic() < deadline:
            self._send_frames(0.0, log=False)
            for driver in self.hw.robots.values():
                driver.set_wheel_speeds(0.0, 0.0)
            time.sleep(0.02)
        now = time.monotonic()
        for index, robot_id in enumerate(self.robot_ids):
            pose = self.hw.poses.latest(robot_id, now)
            if pose is None:
                raise ValueError(f"robot {robot_id}: no pose from the {self.rig.pose_source} source before the start")
            start = self.plan.robots[index].pose[0]
            distance = math.hypot(pose.x_m - start[0], pose.y_m - start[1])
            if distance > self.options.start_tolerance_m:
                raise ValueError(f"robot {robot_id}: {distance:.3f} m from the plan's start pose; allowed: "
                                 f"{self.options.start_tolerance_m} m (place it there first)")

    # -- the loop ------------------------------------------------------------------------------
    def loop(self) -> None:
        self.t0 = time.monotonic()
        self.log.write("start", t=0.0, host_time=self.t0, controller=self.options.controller,
                       board_rate_hz=self.board_hz, command_rate_hz=self.command_hz,
                       mpc_rate_hz=self.setup.scenario.timing.mpc_rate_hz, robots=self.robot_ids, boards=self.board_ids,
                       pose_source=self.rig.pose_source, end_s=self.end_s)
        self.supervisor.start(0.0)
        with _realtime(self.options.realtime_priority, self.log):
            self._ticks()

    def _ticks(self) -> None:
        tick = 0
        scheduled = self.t0
        last_command_start = None
        while not self.finished:
            now = time.monotonic()
            if now < scheduled:
                time.sleep(scheduled - now)
                now = time.monotonic()
            lateness = now - scheduled
            self.lateness.append(lateness)
            if lateness > 0.5 * self.board_period:
                self.late_ticks += 1
            t = scheduled - self.t0
            if tick % self.ticks_per_command == 0:
                if last_command_start is not None:
                    self.command_starts.append(now - last_command_start)
                last_command_start = now
                self._command_tick(t, now, tick // self.ticks_per_command)
            if not self.finished:
                self._board_tick(t)
            tick += 1
            scheduled += self.board_period
            behind = time.monotonic() - scheduled
            if behind > self.board_period:
                skip = int(behind / self.board_period)
                self.skipped_ticks += skip
                scheduled += skip * self.board_period
                tick += skip
        self.ticks = tick

    def _command_tick(self, t: float, now: float, k: int) -> None:
        self._drain(now)
        self._inject(t)
        phase = self.supervisor.phase
        if self.interrupts.count != self.interrupts_seen:
            self.interrupts_seen = self.interrupts.count
            if self.interrupts.count >= 2 or phase == "holding":
                self._abort(t, "second interrupt: everything stopped at once")
                return
            self.supervisor.request_stop(t, "operator_stop", "operator interrupt (Ctrl-C)")
        poses = self._poses(t, now)
        if self.supervisor.phase == "running":
            self._watch(t, now, poses)
        if self.supervisor.phase == "running" and t >= self.end_s - 1e-9:
            self.supervisor.request_stop(t, "plan_complete" if self.end_s >= self.plan.duration_s else "time_limit",
                                         f"t = {t:.2f} s")
        if self.supervisor.phase == "running":
            self._control(t, k, poses)
        if self.supervisor.phase == "stopping":
            self._stopping(t, poses)
        if self.supervisor.phase == "holding":
            self._holding(t)
        if self.finished:
            return
        if k % self.commands_per_heartbeat == 0:
            for robot_id, driver in self.hw.robots.items():
                driver.heartbeat()
                self.heartbeat_sent[robot_id].append(time.monotonic())
            for driver in self.hw.boards.values():
                driver.heartbeat()
            self.counts["heartbeats"] += len(self.hw.robots) + len(self.hw.boards)
        if self.preview is not None:
            self._preview(t, poses)

    # -- inputs --------------------------------------------------------------------------------
    def _drain(self, now: float) -> None:
        """Logs every message received since the last tick and notes who was heard from."""
        from robots.protocol import Status

        for name, driver in self.hw.devices().items():
            history = driver.history
            last = self.last_logged.get(name)
            fresh = []
            for record in reversed(history):
                if record is last:
                    break
                fresh.append(record)
            if not fresh:
                continue
            self.last_logged[name] = fresh[0]
            self.last_heard[name] = fresh[0].host_time_s
            for record in reversed(fresh):
                payload = record.message.payload
                self.log.write("rx", t=record.host_time_s - self.t0, device=name, type=type(payload).__name__,
                               device_us=record.message.header.timestamp_us, **_payload_fields(payload))
                self.counts["received"] += 1
                if isinstance(payload, Status) and name.startswith("robot"):
                    self._latency(int(name[5:]), driver, record)

    def _latency(self, robot_id: int, driver, record) -> None:
        """A status answering a heartbeat: when the robot handled it, on our clock."""
        sent = self.heartbeat_sent[robot_id]
        answered = [s for s in sent if s <= record.host_time_s]
        if not answered or not driver.clock.ready:
            return
        send = answered[-1]
        self.heartbeat_sent[robot_id] = [s for s in sent if s > record.host_time_s]
        if record.host_time_s - send < 0.005:  # the answer to this heartbeat, not a periodic status
            self.latencies.append(max(0.0, driver.clock.to_host_s(record.message.header.timestamp_us) - send))

    def _inject(self, t: float) -> None:
        faults, world = self.options.faults, self.hw.world
        if world is None:
            return
        if faults.kill_robot is not None and not self.killed and t >= faults.kill_robot[1]:
            self.killed = True
            world.kill_robot(faults.kill_robot[0])
            self.log.write("event", t=t, name="drill_kill_robot", detail=f"robot index {faults.kill_robot[0]} killed")
        if faults.mocap_silent is not None and not self.mocap_silenced and t >= faults.mocap_silent[0]:
            self.mocap_silenced = True
            world.silence_mocap(faults.mocap_silent[1])
            self.log.write("event", t=t, name="drill_mocap_silent", detail=f"{faults.mocap_silent[1]} s")
        if faults.mocap_jump is not None and not self.mocap_jumped and t >= faults.mocap_jump[0]:
            self.mocap_jumped = True
            world.jump_mocap(faults.mocap_jump[1])
            self.log.write("event", t=t, name="drill_mocap_jump", detail=f"every body shifted by {faults.mocap_jump[1]} m in x")
        if faults.mpc_fail_at_s is not None and self.mpc is not None and not self.mpc_forced and t >= faults.mpc_fail_at_s:
            self.mpc_forced = True
            self.mpc.time_budget_s = 0.0
            self.log.write("event", t=t, name="drill_mpc_fail", detail="MPC time budget set to 0")

    def _poses(self, t: float, now: float) -> np.ndarray | None:
        estimates = []
        for robot_id in self.robot_ids:
            pose = self.hw.poses.latest(robot_id, now)
            if pose is not None:
                self.last_pose_t[robot_id] = now
                self.last_poses[robot_id] = pose
                self.log.write("pose", t=t, robot=robot_id, x=pose.x_m, y=pose.y_m, theta=pose.theta_rad,
                               std_m=pose.position_std_m, age_s=now - pose.t_s, source=pose.source)
            pose = pose or self.last_poses[robot_id]
            if pose is None:
                return None
            estimates.append(pose)
        return poses_array(estimates)

    def _watch(self, t: float, now: float, poses) -> None:
        wd, supervisor = self.rig.watchdog, self.supervisor
        silent = silent_devices(now, {n: self.last_heard.get(n, self.t0) for n in self.hw.devices()}, wd.device_timeout_s)
        if silent:
            supervisor.request_stop(t, "device_silent", f"{', '.join(silent)} silent for over {wd.device_timeout_s} s")
            return
        for robot_id in self.robot_ids:
            if now - self.last_pose_t[robot_id] > wd.pose_timeout_s:
                supervisor.request_stop(t, "pose_lost", f"robot {robot_id}: no pose for over {wd.pose_timeout_s} s")
                return
            if self.hw.poses.jumped(robot_id):
                supervisor.request_stop(t, "pose_jump", f"robot {robot_id}: the pose jumped")
                return
            pose = self.last_poses[robot_id]
            if pose is not None and pose.position_std_m > wd.max_pose_std_m:
                supervisor.request_stop(t, "pose_uncertain", f"robot {robot_id}: pose std {pose.position_std_m:.4f} m "
                                                             f"> {wd.max_pose_std_m} m")
                return

    # -- control -------------------------------------------------------------------------------
    def _measured(self, poses):
        # Poses only: the telemetry's wheel speeds are the firmware's 20 ms-filtered estimates,
        # older than the poses and at odds with the model's acceleration state; given to the MPC
        # they made its QP fail (HPIPM status 2) within a second on the virtual rig. The MPC
        # uses its own prediction of the wheel speeds instead.
        return self.MeasuredState(robot_poses=poses)

    def _control(self, t: float, k: int, poses) -> None:
        from planner.plan_file import sample_at

        if self.mpc is None:
            drive = self.tracker.drive(t, self.MeasuredState(robot_poses=poses), self.command_period)
            wheels = np.asarray(drive.wheel_speeds_m_s, float)
            sample = sample_at(self.plan, t)
            self.offsets = np.stack([sample.offsets_board_m[b.name] for b in self.plan.boards])
            margin = float(self._margin(wheels))
        else:
            if self.mpc_output is None or k % self.commands_per_mpc == 0:
                self.mpc_output = self.mpc.step(self._measured(poses), t)
                stats = self.mpc_output.stats
                self.mpc_steps += 1
                self.mpc_late += int(stats.late)
                self.mpc_failed += int(not stats.success)
                self.mpc_solve_times.append(stats.solve_time_s)
                self.log.write("mpc", t=t, solve_s=stats.solve_time_s, step_s=stats.step_time_s, status=stats.status,
                               iterations=stats.iterations, success=stats.success, late=stats.late,
                               fallback=stats.fallback, failures=stats.consecutive_failures)
                if stats.fallback == "safe_stop":
                    self.supervisor.request_stop(t, "mpc_failed", f"{stats.consecutive_failures} failed or late solves")
                    self.stop = self.mpc.stopping
            out = self.mpc_output
            i = int(np.clip(np.searchsorted(out.command_times_s, t + 1e-9) - 1, 0, out.command_times_s.size - 1))
            wheels = np.asarray(out.wheel_speeds_m_s[i], float)
            j = min(i + 1, out.command_times_s.size - 1)
            rate = (out.trap_offsets_board_m[j] - out.trap_offsets_board_m[i]) * self.command_hz if j > i else None
            self.interpolator.set_target(out.trap_offsets_board_m[i], rate)
            margin = float(self._margin(wheels))
        self.margin = margin
        if self.supervisor.phase != "running":
            return
        self.log.write("margin", t=t, holding_margin=margin, offsets_board_m=self.offsets)
        if margin < self.options.min_holding_margin:
            self.supervisor.request_stop(t, "holding_margin", f"commanded motion leaves a margin of {margin:.3f} "
                                                              f"< {self.options.min_holding_margin}")
            return
        self._send_wheels(t, wheels)

    def _margin(self, wheels: np.ndarray) -> float:
        """Holding margin of the commanded motion: the leader board's trap acceleration from the
        change of the commanded wheel speeds (forward) and speed x turn rate (lateral), in the
        board frame, at the current offset (planner.trap_constraints)."""
        from robots.mona import MONA

        right, left = wheels[0]
        prev_right, prev_left = self.wheels[0]
        v, prev_v = 0.5 * (right + left), 0.5 * (prev_right + prev_left)
        omega = (right - left) / MONA.wheel_base_m
        accel_robot = np.array([(v - prev_v) * self.command_hz, v * omega, 0.0])
        robot_T_board = self.setup.mounts[0].robot_T_board
        accel_board = robot_T_board[:3, :3].T @ accel_robot
        margins = self.setup.constraints.margins(self.offsets[0][None], accel_board[None])
        return float(np.min(np.asarray(margins["holding_margin"], float)))

    def _send_wheels(self, t: float, wheels: np.ndarray) -> None:
        self.previous_wheels, self.wheels = self.wheels, np.asarray(wheels, float)
        for index, (robot_id, driver) in enumerate(self.hw.robots.items()):
            right, left = (float(v) for v in self.wheels[index])
            driver.set_wheel_speeds(right, left)
            self.log.write("command", t=t, robot=robot_id, right_m_s=right, left_m_s=left)
        self.counts["commands"] += len(self.hw.robots)

    # -- the trap-safe stop ----------------------------------------------------------------------
    def _plan_stop(self, t: float, poses):
        from planner.reference import body_state
        from planner.safe_stop import plan_safe_stop

        layout = self.model.layout
        x0 = body_state(self.model, poses if poses is not None else np.zeros((len(self.robot_ids), 3)), self.wheels)
        previous = body_state(self.model, poses if poses is not None else np.zeros((len(self.robot_ids), 3)),
                              self.previous_wheels)
        for i in range(layout.driven_robots):
            x0[layout.wheel_accels(i)] = (x0[layout.wheel_speeds(i)] - previous[layout.wheel_speeds(i)]) * self.command_hz
        x0[layout.offset] = self.offsets[0]
        return plan_safe_stop(self.model, self.setup.constraints, self.stop_limits, x0, t)

    def _stopping(self, t: float, poses) -> None:
        if self.stop is None:
            if self.mpc is not None:
                self.stop = self.mpc.engage_safe_stop(t, self._measured(poses) if poses is not None else None)
            else:
                self.stop = self._plan_stop(t, poses)
        if self.stop_started_s is None:
            self.stop_started_s = t
            self.log.write("safe_stop", t=t, duration_s=self.stop.duration_s, within_limits=self.stop.within_limits,
                           peak_holding_use=self.stop.peak_holding_use, start_s=self.stop.start_s)
        stop = self.stop
        if t >= stop.start_s + stop.duration_s:
            self._send_wheels(t, np.zeros_like(self.wheels))
            for robot_id, driver in self.hw.robots.items():
                driver.stop()
                self.log.write("robot_stop", t=t, robot=robot_id)
            self.holding_since_s = t
            self.supervisor.at_rest(t, f"stop took {t - self.stop_started_s:.2f} s; trap held")
            return
        wheels = np.asarray(stop.wheel_speeds([t])[0], float).reshape(len(self.robot_ids), 2)
        if self.mpc is not None:
            self.interpolator.set_target(np.asarray(stop.board_offsets([t])[0], float))
        elif self.setup.kind == "undocked" and poses is not None:
            from planner.strategies import STOP_FORMATION_FILTER_S

            self.tracker.observe_formation(poses, self.command_period, STOP_FORMATION_FILTER_S)
        self._send_wheels(t, wheels)

    def _holding(self, t: float) -> None:
        word = self.release_requested is not None and self.release_requested()
        if word or t - self.holding_since_s >= self.release_timeout_s:
            self._release(t, "operator released the trap" if word else f"release timeout {self.release_timeout_s} s")

    def _release(self, t: float, why: str) -> None:
        if self.hw.world is not None:
            self.hw.world.end_bead_at(self.t0 + t)
        for driver in self.hw.boards.values():
            with contextlib.suppress(Exception):
                driver.configure(output_enabled=False, timeout_s=0.5)
        self.supervisor.release(t, why)
        self.finished = True

    def _abort(self, t: float, why: str) -> None:
        for driver in self.hw.robots.values():
            driver.stop()
        if self.hw.world is not None:
            self.hw.world.end_bead_at(self.t0 + t)
        for driver in self.hw.boards.values():
            with contextlib.suppress(Exception):
                driver.configure(output_enabled=False, timeout_s=0.3)
        self.supervisor.abort(t, why)
        self.finished = True

    # -- the boards ------------------------------------------------------------------------------
    def _board_tick(self, t: float) -> None:
        if self.supervisor.phase in ("running", "stopping"):
            self._send_frames(t, log=True)

    def _send_frames(self, t: float, log: bool) -> None:
        phase = self.supervisor.phase
        if self.mpc is not None:
            self.offsets = self.interpolator.step() if phase in ("running", "stopping") else self.offsets
            self.levels = self.synthesis.levels(self.offsets)
        elif self.setup.kind == "undocked" and phase in ("running", "stopping"):
            # The undocked pair's boards are placed from their measured relative pose
            # (planner.strategies), also while each robot stops on its own wheels; the trap stays
            # at the leader board's last planned target once stopping.
            if phase == "running":
                frame = min(int(round(t * self.plan.board_rate_hz)), self.plan.boards[0].phase_levels.shape[0] - 1)
                self.leader_target = self.tracker.targets[frame, 0]
                self.duty = np.stack([b.duty_levels[frame] for b in self.plan.boards])
            targets = self.tracker.formation_targets(self.leader_target[None])[0]
            self.levels = self.synthesis.levels(targets - self.setup.nominal_board_m)
        elif phase == "running":
            frame = min(int(round(t * self.plan.board_rate_hz)), self.plan.boards[0].phase_levels.shape[0] - 1)
            self.levels = np.stack([b.phase_levels[frame] for b in self.plan.boards])
            self.duty = np.stack([b.duty_levels[frame] for b in self.plan.boards])
        # Plan playback while stopping: the last frame stays, so does the trap.
        for index, driver in enumerate(self.hw.boards.values()):
            frame_id = driver.send_frame(self.levels[index], self.duty[index])
            self.counts["frames"] += 1
            if log and (self.options.log_frames or frame_id % 10 == 0):
                self.log.write("frame", t=t, board=self.board_ids[index], frame_id=frame_id,
                               phases=bytes(self.levels[index]).hex(), duty=bytes(self.duty[index]).hex())

    def _preview(self, t: float, poses) -> None:
        from planner.preview import PreviewState
        from robots.kinematics import world_T_robot
        from robots.mount import board_world_pose

        if poses is None:
            return
        robots = world_T_robot(poses)
        boards = np.stack([board_world_pose(poses[min(i, len(poses) - 1)], self.setup.mounts[i])
                           for i in range(len(self.board_ids))])
        bead = np.full(3, np.nan)
        trap = boards[0, :3, :3] @ (self.setup.nominal_board_m[0] + self.offsets[0]) + boards[0, :3, 3]
        self.preview.offer(PreviewState(t, robots, boards, level_to_phase(self.levels), duty_to_amplitude(self.duty), bead, trap,
                                        self.margin))

    # -- result ----------------------------------------------------------------------------------
    def stats(self) -> LoopStats:
        jitter = np.abs(np.asarray(self.command_starts) - self.command_period)
        return LoopStats(
            ticks=getattr(self, "ticks", 0), command_ticks=len(self.command_starts) + 1 if self.command_starts else 0,
            late_ticks=self.late_ticks, skipped_ticks=self.skipped_ticks,
            command_period_jitter_median_s=_percentile(jitter, 50), command_period_jitter_p99_s=_percentile(jitter, 99),
            command_period_jitter_max_s=float(jitter.max()) if jitter.size else math.nan,
            tick_lateness_p99_s=_percentile(self.lateness, 99),
            mpc_steps=self.mpc_steps, mpc_late_steps=self.mpc_late, mpc_failed_steps=self.mpc_failed,
            mpc_solve_median_s=_percentile(self.mpc_solve_times, 50), mpc_solve_p99_s=_percentile(self.mpc_solve_times, 99),
            commands_sent=self.counts["commands"], frames_sent=self.counts["frames"],
            heartbeats_sent=self.counts["heartbeats"], messages_received=self.counts["received"],
            latency_median_s=_percentile(self.latencies, 50), latency_p99_s=_percentile(self.latencies, 99),
            latency_samples=len(self.latencies), datagrams_dropped=self.hw.dropped())


def _path_errors(plan, world: WorldReport, t0: float, until_s: float) -> tuple[float, float]:
    """(path error, track error) of the robots' true positions over run times 0..until_s: the
    largest distance from the planned path (nearest planned position, any time), and from the
    planned position at the same run time (which also counts being early or late)."""
    t = world.robot_time_s - t0
    keep = (t >= 0.0) & (t <= until_s)
    if not np.any(keep):
        return math.nan, math.nan
    path = track = 0.0
    for index, robot in enumerate(plan.robots):
        true = world.robot_poses[keep, index, :2]
        planned = np.column_stack([np.interp(t[keep], plan.times_s, robot.pose[:, j]) for j in range(2)])
        track = max(track, float(np.linalg.norm(true - planned, axis=-1).max()))
        nearest = min((np.linalg.norm(true[i:i + 256, None, :] - robot.pose[None, :, :2], axis=-1).min(axis=1).max()
                       for i in range(0, len(true), 256)), default=0.0)
        path = max(path, float(nearest))
    return path, track


def run_plan(plan, rig: RigConfig, options: RunOptions = RunOptions(), log_path: str | Path = "run.jsonl", *,
             interrupts: Interrupts | None = None, release_requested: Callable[[], bool] | None = None,
             preview=None, on_ready: Callable[[], None] | None = None) -> RunResult:
    """Runs ``plan`` on ``rig`` (see the module docstring); the log goes to ``log_path``.

    Whatever happens (a fault, an exception, an interrupt) every robot is sent ``stop`` and, on
    the virtual rig, every virtual device is shut down before this returns or raises.
    """
    log_path = Path(log_path)
    # The loop thread must get the interpreter back within a fraction of a board period from the
    # world's and the drivers' threads (Python's default hands it over every 5 ms).
    switch_interval = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    try:
        return _run(plan, rig, options, log_path, interrupts, release_requested, preview, on_ready)
    finally:
        sys.setswitchinterval(switch_interval)


def _run(plan, rig, options, log_path, interrupts, release_requested, preview, on_ready) -> RunResult:
    from planner.scenario import parse_scenario
    from planner.simulation import SimulationSettings, prepare

    interrupts = interrupts or Interrupts()
    scenario = parse_scenario(plan.scenario, "plan.scenario")
    started = time.monotonic()
    setup = prepare(scenario, "plan", plan)
    timings = {"prepare_s": time.monotonic() - started}
    if log_path.exists():
        log_path.unlink()  # a run log holds one run
    with contextlib.ExitStack() as stack:
        log = stack.enter_context(TelemetryLog(log_path, metadata={
            "rig": rig.name, "virtual": rig.virtual, "scenario_name": scenario.name, "controller": options.controller,
            "plan_duration_s": plan.duration_s, "scenario": plan.scenario,
            "rest_offset_board_m": setup.rest_offsets_board_m[SimulationSettings().derate_force],
            "robots": [{"id": e.id, "name": r.name, "role": r.role} for e, r in zip(rig.robots, plan.robots)],
            "boards": [{"id": e.id, "name": b.name, "robot_index": [r.name for r in plan.robots].index(b.robot),
                        "robot_T_board": b.robot_T_board, "trap_nominal_board_m": setup.nominal_board_m[i]}
                       for i, (e, b) in enumerate(zip(rig.boards, plan.boards))]}))
        mark = time.monotonic()
        hw = _Rig(stack, plan, setup, rig, options)
        timings["rig_s"] = time.monotonic() - mark
        feeder = None
        if preview is not None:
            from planner.preview import as_timeline

            timeline = as_timeline(plan)
            preview.show(timeline, animate=False)
            # One update before the clock starts compiles the live field slice, which would
            # otherwise take the CPU from the loop's first ticks.
            preview.update(timeline.state(0))
            feeder = _PreviewFeeder(preview)
            stack.callback(feeder.close)
        mark = time.monotonic()
        runtime = _Runtime(plan, setup, rig, options, log, hw, interrupts, release_requested, feeder)
        timings["controller_s"] = time.monotonic() - mark

        def never_leave_moving() -> None:
            for driver in hw.robots.values():
                for _ in range(3):
                    with contextlib.suppress(Exception):
                        driver.stop()

        stack.callback(never_leave_moving)
        mark = time.monotonic()
        runtime.start()
        timings["arm_and_capture_s"] = time.monotonic() - mark
        log.write("startup", t=0.0, **timings)
        if on_ready is not None:
            on_ready()
        try:
            runtime.loop()
            runtime._drain(time.monotonic())  # what arrived after the last tick is logged too
        except BaseException as error:
            log.write("event", t=time.monotonic() - runtime.t0, name="exception", detail=repr(error))
            never_leave_moving()
            raise
        world_report = None
        bead_kept = path_error = track_error = None
        if hw.world is not None:
            release_host = runtime.t0 + (runtime.supervisor.events[-1].t_s if runtime.supervisor.events else 0.0)
            world_report = hw.world.finish(release_host)
            bead_kept = world_report.drop_time_s is None
            until = runtime.stop_started_s if runtime.stop_started_s is not None else runtime.end_s
            path_error, track_error = _path_errors(plan, world_report, runtime.t0, until)
            every = max(1, int(round(hw.world.board_rate_hz / 50.0)))
            for k in range(0, world_report.time_s.size, every):
                log.write("truth", t=float(world_report.time_s[k] - runtime.t0), bead=world_report.bead_world_m[k],
                          bead_offset_m=float(world_report.bead_offset_m[k]))
            if world_report.drop_time_s is not None:
                log.write("event", t=world_report.drop_time_s - runtime.t0, name="bead_dropped",
                          detail="the simulated bead left its trap")
        stats = runtime.stats()
        log.write("summary", t=time.monotonic() - runtime.t0, stop_reason=runtime.supervisor.stop_reason,
                  final_phase=runtime.supervisor.phase, bead_kept=bead_kept, path_error_m=path_error,
                  track_error_m=track_error,
                  **dataclasses.asdict(stats))
        stop_duration = runtime.stop.duration_s if runtime.stop is not None else None
        return RunResult(
            stop_reason=runtime.supervisor.stop_reason, final_phase=runtime.supervisor.phase,
            events=tuple(runtime.supervisor.events), stats=stats, log_path=log_path,
            duration_s=time.monotonic() - runtime.t0, safe_stop_duration_s=stop_duration, world=world_report,
            bead_kept=bead_kept, path_error_m=path_error, track_error_m=track_error, t0_host_s=runtime.t0,
            device_pids=tuple(hw.world.pids()) if hw.world is not None else ())


__all__ = ["CONTROLLERS", "FaultInjection", "Interrupts", "LoopStats", "RunOptions", "RunResult", "run_plan"]
