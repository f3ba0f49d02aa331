"""The simulated world behind the virtual rig: robot plants, boards' SPI frames and the bead.

The world is driven only by what crossed the wire. Each virtual Mona (the firmware built for this
host, robots.virtual_devices) steps its wheels in the plant with the PWM duties its own speed
loop chose, one exchange per 10 ms control tick; each virtual acoustic client hands over the SPI
frames it would clock out to its board's FPGA. A bead thread then flies the bead
(acoustics.bead, semi-implicit Euler at the simulation's bead rate) in the field of the boards at
their true poses (linearly interpolated between the plant's ticks), each driven by the phases and
duties of the last SPI frame it received. The follower board of a pair (board 1) runs on its own
clock: ``WorldSettings.clock`` (planner.clock_sync, by default the HDL sync's 50 ns) adds its
time error to the follower's phases as omega*dt, so the standing wave's node sits where the
pair's real clocks would put it.

The first robot still running keeps the world's time: its ticks step every plant, each with its
own robot's latest duties (a docked pair is one rigid body with four wheels,
robots.plant.DockedPairPlant; an undocked pair two plants stepped side by side). A robot whose
process died has unpowered motors: the world keeps stepping its wheels with zero duty, so the
rig coasts to rest as a real robot with a dead controller would.

Two clocks. The world runs on simulation time: the plant's own time, advanced by the ticks'
``dt`` (the firmware paces its ticks to the wall clock, and on a busy machine falls behind and
pauses rather than bursting). The robots' motion is therefore smooth in simulation time whatever
the host's load, and the bead flies in it. Host times (``time.monotonic()``, the runtime's clock)
map onto simulation time through the ticks' arrivals: at host time T the world is at the last
tick's simulation time plus the time since it arrived, at most one tick. A frame is in force from
the simulation time its SPI line arrived; a pose asked for at host time T is the plant's there.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
import threading
import time
from dataclasses import dataclass

import numpy as np

from planner.clock_sync import ClockSync, clock_preset, follower_phase_rad
from planner.runtime.mocap import MocapSender, planar_sample
from planner.runtime.pose import PoseEstimate, wrap_angle
from robots.mona import MONA
from robots.plant import DockedPairPlant, RobotPlant, undocked_pair
from robots.virtual_devices import ACOUSTIC_DEVICE_ID, MONA_DEVICE_ID, VirtualAcousticClient, VirtualMona

CONTROL_TICK_S = 0.01
"""The virtual Mona's control tick (firmware/README.md): the world steps a dead robot at this rate."""
RECENT_TICKS = 400
"""Plant states (0.4 s at the plant's 1 ms substeps) searched for the present's poses and the
bead's next chunk."""
DUTY_FULL = 64
"""Duty level of full amplitude in an SPI frame (hdl/README.md)."""


@dataclass(frozen=True)
class WorldSettings:
    """How the simulated world measures and is integrated."""

    pose_noise_m: float = 2e-4
    """Noise (1 sigma per axis) of the simulated pose source: PhaseSpace-class motion capture."""
    pose_noise_rad: float = 2e-3
    pose_latency_s: float = 0.005
    """Age of a simulated pose when the runtime reads it (a motion-capture system's few ms)."""
    mocap_rate_hz: float = 100.0
    """Rate of the UDP motion-capture stream the world sends when asked to."""
    bead_chunk_frames: int = 40
    """Board frames integrated per bead chunk (one compiled shape; 40 ms at 1 kHz)."""
    bead_lag_s: float = 0.03
    """The bead is integrated this far behind the present, so the plant's poses are there."""
    clock: ClockSync = clock_preset("hdl")
    """Sync error of a pair's follower board against the leader's (planner.clock_sync): the HDL
    sync's 50 ns by default; ``clock_preset("wifi")`` is the paper's ESP-NOW sync."""
    seed: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.clock, ClockSync):
            raise ValueError(f"clock = {self.clock!r}: allowed: a planner.clock_sync.ClockSync (e.g. clock_preset('hdl'))")
        for name in ("pose_noise_m", "pose_noise_rad", "pose_latency_s"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} = {getattr(self, name)!r}: allowed: >= 0")
        if self.mocap_rate_hz <= 0:
            raise ValueError(f"mocap_rate_hz = {self.mocap_rate_hz!r}: allowed: a positive rate")
        if self.bead_chunk_frames < 1:
            raise ValueError(f"bead_chunk_frames = {self.bead_chunk_frames!r}: allowed: >= 1")


class _Bodies:
    """The plant(s) of the rig, stepped by the virtual Monas' ticks, with a history of states."""

    def __init__(self, setup, start_centre, seed: int) -> None:
        self.kind = setup.kind
        self.lock = threading.Lock()
        self.alive = [True] * (1 if setup.kind == "single" else 2)
        self.duties = [(0, 0)] * len(self.alive)
        settings = setup.plant_settings
        self.substep_s = settings.max_substep_s
        if setup.kind == "single":
            self.plants = (RobotPlant(settings, MONA, setup.mounts[0], tuple(start_centre), seed),)
        elif setup.kind == "docked":
            self.plants = (DockedPairPlant(settings, MONA, setup.geometry, tuple(start_centre), seed),)
        else:
            rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x9147]))
            self.plants = tuple(undocked_pair(settings, MONA, setup.geometry, tuple(start_centre), rng, False))
        self.times: list[float] = []
        """Simulation times of the states kept."""
        self.robot_poses: list[np.ndarray] = []
        self.board_poses: list[np.ndarray] = []
        self.sim_time_s = 0.0
        self.arrivals_host_s: list[float] = [time.monotonic()]
        self.arrivals_sim_s: list[float] = [0.0]
        self._record(0.0)

    def _record(self, t_s: float) -> None:
        if self.kind == "docked":
            plant = self.plants[0]
            robots, boards = np.stack(plant.robot_poses), np.stack(plant.world_T_boards)
        else:
            robots = np.array([p.pose for p in self.plants], float)
            boards = np.stack([p.world_T_board for p in self.plants])
        self.times.append(t_s)
        self.robot_poses.append(robots)
        self.board_poses.append(boards)

    def host_to_sim(self, host_s: float) -> float:
        """Simulation time at host time ``host_s`` (module docstring)."""
        i = max(0, bisect.bisect_right(self.arrivals_host_s, host_s) - 1)
        return self.arrivals_sim_s[i] + min(max(host_s - self.arrivals_host_s[i], 0.0), CONTROL_TICK_S)

    def sim_to_host(self, sim_s):
        """Host times at which the world reached simulation times ``sim_s``."""
        with self.lock:
            sim, host = np.array(self.arrivals_sim_s), np.array(self.arrivals_host_s)
        return np.interp(sim_s, sim, host)

    def step(self, index: int, duty_right: int, duty_left: int, dt_s: float) -> None:
        """One control tick of robot ``index``: its duties for ``dt_s`` from the tick's arrival.

        Only the clock robot (the first one still running) advances simulation time, and with it
        every plant, each with its robot's latest duties: the robots' motors run side by side in
        one time, as on the floor. (An undocked follower stepped 10 ms at a time on its own ticks
        jumped 1 mm against the leader at 10 cm/s, a 100 Hz shake of the standing wave's node that
        threw the bead within a second.)"""
        with self.lock:
            self.duties[index] = (duty_right, duty_left)
            if dt_s <= 0 or index != self._first_alive():
                return
            self.arrivals_host_s.append(time.monotonic())
            self.arrivals_sim_s.append(self.sim_time_s)
            # Substep by substep, each state kept: the bead must see the chassis' vibration and
            # the wheels' ripple, not a kink every control tick.
            substeps = max(1, int(math.ceil(dt_s / self.substep_s - 1e-9)))
            for _ in range(substeps):
                self._step_plants(dt_s / substeps)

    def _step_plants(self, dt_s: float) -> None:
        if self.kind == "docked":
            self.plants[0].step_pwm((*self.duties[0], *self.duties[1]), dt_s)
        else:
            for plant, duties in zip(self.plants, self.duties):
                plant.step_pwm(*duties, dt_s)
        self.sim_time_s += dt_s
        self._record(self.sim_time_s)

    def _first_alive(self) -> int | None:
        return next((i for i, alive in enumerate(self.alive) if alive), None)

    def coast_dead(self, now_s: float) -> None:
        """Zero duty for robots whose firmware died; with none left running, the world goes on in
        host time, tick by tick, its wheels coasting."""
        with self.lock:
            for index, alive in enumerate(self.alive):
                if not alive:
                    self.duties[index] = (0, 0)
            if self._first_alive() is not None:
                return  # the running robot's ticks step every plant, the dead ones' with zero duty
            target = self.arrivals_sim_s[-1] + (now_s - self.arrivals_host_s[-1])
            if target - self.sim_time_s >= CONTROL_TICK_S:
                self.arrivals_host_s.append(now_s)
                self.arrivals_sim_s.append(self.sim_time_s)
                while self.sim_time_s + self.substep_s <= target:
                    self._step_plants(self.substep_s)

    def encoder_counts(self, index: int) -> tuple[int, int]:
        if self.kind == "docked":
            counts = self.plants[0].encoder_counts
            return counts[2 * index], counts[2 * index + 1]
        return self.plants[index].encoder_counts

    def pose(self, index: int) -> tuple[float, float, float]:
        if self.kind == "docked":
            return tuple(float(v) for v in self.plants[0].robot_poses[index])
        return self.plants[index].pose

    def history(self, last: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Times (n,), robot poses (n, R, 3) and board poses (n, B, 4, 4): all, or the ``last`` n."""
        with self.lock:
            start = 0 if last is None else max(0, len(self.times) - last)
            return (np.asarray(self.times[start:]), np.stack(self.robot_poses[start:]),
                    np.stack(self.board_poses[start:]))


class _PlantPort:
    """What one virtual Mona's bridge sees as its plant: its own wheels of the rig's bodies."""

    def __init__(self, bodies: _Bodies, index: int) -> None:
        self._bodies, self._index = bodies, index

    def step_pwm(self, duty_right: int, duty_left: int, dt_s: float) -> tuple[int, int]:
        self._bodies.step(self._index, duty_right, duty_left, dt_s)
        return self.encoder_counts

    @property
    def encoder_counts(self) -> tuple[int, int]:
        return self._bodies.encoder_counts(self._index)

    @property
    def pose(self) -> tuple[float, float, float]:
        return self._bodies.pose(self._index)


@dataclass(frozen=True)
class WorldReport:
    """What happened in the world: the bead's flight and the robots' true paths."""

    time_s: np.ndarray
    """(n,) host times of the bead samples (one per board frame of the scenario's rate)."""
    bead_world_m: np.ndarray
    """(n, 3)."""
    bead_offset_m: np.ndarray
    """(n,) distance of the bead from its trap's rest point (nominal place on the leader board)."""
    drop_time_s: float | None
    """Host time the bead left its trap by more than the drop distance, None if it stayed."""
    robot_time_s: np.ndarray
    robot_poses: np.ndarray
    """(n, R, 3) true robot poses at the plant's ticks."""
    integrated_until_s: float
    sim_time_s: float
    """Simulation time the world reached."""
    host_span_s: float
    """Host time over which it did: more than ``sim_time_s`` when the firmware fell behind."""


class VirtualWorld:
    """The virtual rig's devices and physics (module docstring). Use as a context manager."""

    def __init__(self, setup, key_file, start_centre, settings: WorldSettings = WorldSettings(),
                 robot_ids: tuple[int, ...] = (1, 2), board_ids: tuple[int, ...] = (1, 2)) -> None:
        self.setup = setup
        self.settings = settings
        self.key_file = key_file
        self.bodies = _Bodies(setup, start_centre, settings.seed)
        self.robot_count = len(self.bodies.alive)
        self.board_count = setup.board_count
        self.robot_ids = tuple(robot_ids[:self.robot_count])
        self.board_ids = tuple(board_ids[:self.board_count])
        self.monas: list[VirtualMona] = []
        self.clients: list[VirtualAcousticClient] = []
        self._frames: list[list[tuple[float, np.ndarray, np.ndarray]]] = [[] for _ in range(self.board_count)]
        self._frame_lock = threading.Lock()
        self._rng = np.random.default_rng(np.random.SeedSequence([int(settings.seed), 0x7051]))
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._mocap: MocapSender | None = None
        self._mocap_silent_until = -math.inf
        self._mocap_shift_m = np.zeros(2)
        self._bead = None
        self._bead_until_s: float | None = None
        self._bead_end_s = math.inf
        self.bead_error: BaseException | None = None
        self._bead_times: list[np.ndarray] = []
        self._bead_paths: list[np.ndarray] = []
        self._bead_offsets: list[np.ndarray] = []
        self.drop_time_s: float | None = None

    # -- lifecycle -----------------------------------------------------------------------------
    def start(self) -> VirtualWorld:
        try:
            for index in range(self.robot_count):
                mona = VirtualMona(_PlantPort(self.bodies, index), self.key_file,
                                   device_id=MONA_DEVICE_ID - 1 + self.robot_ids[index])
                self.monas.append(mona)
                mona.start()
            for index in range(self.board_count):
                client = VirtualAcousticClient(self.key_file, on_frame=self._frame_handler(index),
                                               device_id=ACOUSTIC_DEVICE_ID - 1 + self.board_ids[index])
                self.clients.append(client)
                client.start()
            self._prepare_bead()
            self._spawn(self._housekeeping, "world-housekeeping")
            self._spawn(self._bead_loop, "world-bead")
        except BaseException:
            self.close()
            raise
        return self

    def _spawn(self, target, name: str) -> None:
        thread = threading.Thread(target=target, name=name, daemon=True)
        self._threads.append(thread)
        thread.start()

    def close(self) -> None:
        """Stops the threads, the mocap stream and every virtual device (idempotent)."""
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=5.0)
        self._threads.clear()
        if self._mocap is not None:
            self._mocap.close()
            self._mocap = None
        for device in [*self.monas, *self.clients]:
            device.stop()

    def __enter__(self) -> VirtualWorld:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def robot_address(self, index: int) -> tuple[str, int]:
        return self.monas[index].address

    def board_address(self, index: int) -> tuple[str, int]:
        return self.clients[index].address

    def pids(self) -> list[int]:
        return [d._process.pid for d in [*self.monas, *self.clients] if d._process is not None]

    # -- fault injection ---------------------------------------------------------------------
    def kill_robot(self, index: int) -> None:
        """SIGKILL robot ``index``'s firmware (its wheels then coast with no current)."""
        mona = self.monas[index]
        if mona._process is not None and mona.running:
            mona._process.kill()
            mona._process.wait()
        with self.bodies.lock:
            self.bodies.alive[index] = False

    def silence_mocap(self, duration_s: float) -> None:
        """The motion-capture stream sends nothing for ``duration_s`` from now."""
        self._mocap_silent_until = time.monotonic() + duration_s

    def jump_mocap(self, dx_m: float, dy_m: float = 0.0) -> None:
        """From now on the motion-capture stream reports every body shifted by (dx, dy): a
        rigid body's markers re-identified wrongly, the pose jumps and stays jumped."""
        self._mocap_shift_m = self._mocap_shift_m + np.array([dx_m, dy_m])

    # -- truth and the simulated pose source ---------------------------------------------------
    def true_poses(self, t_s: float) -> np.ndarray:
        """(R, 3) true robot poses at host time ``t_s`` (interpolated between the plant's substeps)."""
        with self.bodies.lock:
            sim = self.bodies.host_to_sim(t_s)
        times, robots, _ = self.bodies.history(last=RECENT_TICKS)
        if times[0] > sim:
            times, robots, _ = self.bodies.history()
        return _interpolate(times, robots, sim, angle_column=2)

    def measured_pose(self, robot_id: int, now_s: float) -> PoseEstimate | None:
        """The simulated pose source: the truth ``pose_latency_s`` ago plus noise."""
        index = self.robot_ids.index(robot_id)
        t = now_s - self.settings.pose_latency_s
        pose = self.true_poses(t)[index]
        s = self.settings
        noise = self._rng.standard_normal(3) * np.array([s.pose_noise_m, s.pose_noise_m, s.pose_noise_rad])
        return PoseEstimate(float(pose[0] + noise[0]), float(pose[1] + noise[1]), wrap_angle(float(pose[2] + noise[2])),
                            t, max(s.pose_noise_m, 1e-6), max(s.pose_noise_rad, 1e-6), "simulated")

    def stream_mocap(self, address: tuple[str, int], bodies: tuple[int, ...]) -> None:
        """Sends the true poses as the documented motion-capture stream to ``address``."""
        self._mocap = MocapSender(address)
        self._spawn(lambda: self._mocap_loop(bodies), "world-mocap")

    def _mocap_loop(self, bodies: tuple[int, ...]) -> None:
        period = 1.0 / self.settings.mocap_rate_hz
        origin = time.monotonic()
        next_t = origin
        while not self._stop.is_set():
            next_t += period
            self._stop.wait(max(0.0, next_t - time.monotonic()))
            now = time.monotonic()
            if now < self._mocap_silent_until or self._mocap is None:
                continue
            poses = self.true_poses(now - self.settings.pose_latency_s)
            stamp = int((now - self.settings.pose_latency_s - origin) * 1e6) + 10_000_000
            for index, body in enumerate(bodies):
                noise = self._rng.standard_normal(3) * np.array(
                    [self.settings.pose_noise_m, self.settings.pose_noise_m, self.settings.pose_noise_rad])
                x, y, theta = poses[index] + noise
                x, y = x + self._mocap_shift_m[0], y + self._mocap_shift_m[1]
                try:
                    self._mocap.send(planar_sample(body, stamp, float(x), float(y), float(theta)))
                except OSError:
                    return

    # -- the boards ----------------------------------------------------------------------------
    def _frame_handler(self, board: int):
        def on_frame(frame) -> None:
            with self.bodies.lock:
                arrived = self.bodies.host_to_sim(time.monotonic())
            phases = np.frombuffer(bytes(frame.phases), np.uint8)
            duties = np.frombuffer(bytes(frame.amplitudes), np.uint8)
            with self._frame_lock:
                self._frames[board].append((arrived, phases, duties))
        return on_frame

    def _housekeeping(self) -> None:
        while not self._stop.wait(CONTROL_TICK_S / 2):
            for index, mona in enumerate(self.monas):
                if self.bodies.alive[index] and not mona.running:
                    with self.bodies.lock:
                        self.bodies.alive[index] = False
            self.bodies.coast_dead(time.monotonic())

    # -- the bead ------------------------------------------------------------------------------
    def _prepare_bead(self) -> None:
        import jax.numpy as jnp

        from acoustics.bead import BeadState, bead_params, simulate_bead
        from planner.sim_bead import DROP_DISTANCE_M, bead_rate_hz
        from planner.simulation import SimulationSettings

        setup = self.setup
        self._jnp, self._BeadState, self._simulate = jnp, BeadState, simulate_bead
        self.board_rate_hz = float(setup.scenario.timing.board_rate_hz)
        self.bead_rate_hz = bead_rate_hz(setup, SimulationSettings())
        self.steps_per_frame = int(round(self.bead_rate_hz / self.board_rate_hz))
        self.drop_distance_m = DROP_DISTANCE_M
        # The simulation's bead model: Gor'kov's force (linear in K1 and K2) derated for a large
        # bead as planner.sim_bead does by default, and the rest point sagging under it.
        derate = SimulationSettings().derate_force
        factor = setup.force_derating if derate else 1.0
        params = bead_params(setup.rig, setup.bead, setup.nominal_board_m[0], DROP_DISTANCE_M)
        self._params = dataclasses.replace(params, k1=params.k1 / factor, k2=params.k2 / factor)
        self._local_rest = setup.nominal_board_m[0] + setup.rest_offsets_board_m[bool(derate)]
        # Compile the chunk's shape before the run starts (seconds of XLA work, once).
        steps = self.settings.bead_chunk_frames * self.steps_per_frame
        boards = np.broadcast_to(self.bodies.board_poses[-1], (steps + 1, *self.bodies.board_poses[-1].shape))
        rest = self._rest_points(boards)
        channels = setup.rig.channel_count
        state = BeadState(jnp.asarray(rest[0], jnp.float32), jnp.zeros(3, jnp.float32))
        run = simulate_bead(np.arange(steps + 1) / self.bead_rate_hz, jnp.asarray(boards, jnp.float32),
                            jnp.zeros((steps + 1, self.board_count, channels), jnp.float32),
                            jnp.zeros((steps + 1, self.board_count, channels), jnp.float32), state, self._params,
                            jnp.asarray(rest, jnp.float32))
        run.path_m.block_until_ready()

    def _rest_points(self, world_T_boards: np.ndarray) -> np.ndarray:
        """The trap's rest point at its nominal place on the leader board, (n, 3) for (n, B, 4, 4)."""
        leader = world_T_boards[:, 0]
        return np.einsum("nij,j->ni", leader[:, :3, :3], self._local_rest) + leader[:, :3, 3]

    def end_bead_at(self, t_s: float) -> None:
        """The bead is judged up to host time ``t_s`` (the trap's release): no integration after."""
        with self.bodies.lock:
            self._bead_end_s = self.bodies.host_to_sim(t_s)

    def _bead_loop(self) -> None:
        try:
            while not self._stop.wait(0.02):
                with self.bodies.lock:
                    now_sim = self.bodies.host_to_sim(time.monotonic())
                self._advance_bead(now_sim - self.settings.bead_lag_s)
        except BaseException as error:  # keep the cause for the report; the run goes on
            self.bead_error = error

    def finish(self, until_s: float | None = None) -> WorldReport:
        """Integrates the bead up to ``until_s`` (default: the last plant state) and reports."""
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=5.0)
        self._threads.clear()
        times, robots, _ = self.bodies.history()
        with self.bodies.lock:
            until_sim = self.bodies.host_to_sim(until_s) if until_s is not None else times[-1]
        end = min(until_sim, times[-1], self._bead_end_s)
        if self.bead_error is None:
            self._advance_bead(end)
        return self.report()

    def _advance_bead(self, until_s: float) -> None:
        jnp = self._jnp
        chunk_s = self.settings.bead_chunk_frames / self.board_rate_hz
        until_s = min(until_s, self._bead_end_s)
        while True:
            with self._frame_lock:
                if any(not frames for frames in self._frames):
                    return  # no trap on some board yet: the bead is loaded with the first frames
                if self._bead_until_s is None:
                    self._bead_until_s = max(frames[0][0] for frames in self._frames)
            t0 = self._bead_until_s
            if t0 + chunk_s > until_s:
                return
            times, _, boards = self.bodies.history(last=RECENT_TICKS)
            if times[0] > t0:  # the bead fell far behind (a busy machine): search everything
                times, _, boards = self.bodies.history()
            if times[-1] < t0 + chunk_s:
                return
            steps = self.settings.bead_chunk_frames * self.steps_per_frame
            step_times = t0 + np.arange(steps + 1) / self.bead_rate_hz
            poses = _interpolate(times, boards.reshape(len(times), -1), step_times).reshape(steps + 1, *boards.shape[1:])
            phases, amplitudes = self._drive_at(step_times)
            rest = self._rest_points(poses)
            if self._bead is None:
                self._bead = self._BeadState(jnp.asarray(rest[0], jnp.float32), jnp.zeros(3, jnp.float32))
            run = self._simulate(step_times - t0, jnp.asarray(poses, jnp.float32), jnp.asarray(phases),
                                 jnp.asarray(amplitudes), self._bead, self._params, jnp.asarray(rest, jnp.float32))
            path = np.asarray(run.path_m, float)
            self._bead = self._BeadState(run.path_m[-1], run.velocity_m_s[-1])
            every = self.steps_per_frame
            picked = slice(every, steps + 1, every)
            offset = np.linalg.norm(path - rest, axis=-1)
            self._bead_times.append(step_times[picked])
            self._bead_paths.append(path[picked])
            self._bead_offsets.append(offset[picked])
            if self.drop_time_s is None and bool(run.escaped):
                self.drop_time_s = t0 + float(run.escape_time_s)
            self._bead_until_s = t0 + chunk_s

    def _drive_at(self, step_times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Phases (rad) and amplitudes (0..1) of every board at the bead's steps: the last SPI frame
        each board received at or before each step."""
        channels = self.setup.rig.channel_count
        phases = np.zeros((step_times.size, self.board_count, channels), np.float32)
        amplitudes = np.zeros_like(phases)
        with self._frame_lock:
            for board, frames in enumerate(self._frames):
                arrived = np.array([f[0] for f in frames])
                index = np.searchsorted(arrived, step_times, side="right") - 1
                levels = np.stack([f[1] for f in frames]).astype(np.float32)
                duties = np.stack([f[2] for f in frames]).astype(np.float32)
                valid = index >= 0
                safe = np.clip(index, 0, None)
                phases[:, board] = levels[safe] * np.float32(2.0 * np.pi / 128.0)
                amplitudes[:, board] = np.where(valid[:, None], duties[safe] / DUTY_FULL, 0.0)
                if board == 1:  # the pair's follower: its clock's error is a phase on all its channels
                    phases[:, board] += follower_phase_rad(self.settings.clock, step_times, self.settings.seed)[:, None] \
                        .astype(np.float32)
                # Frames before the last one in force at this chunk's start are no longer needed.
                keep_from = max(0, int(index[0]))
                if keep_from > 0:
                    del frames[:keep_from]
        return phases, amplitudes

    def report(self) -> WorldReport:
        """The world's record with every time as a host time (the runtime's clock)."""
        times, robots, _ = self.bodies.history()
        cat = lambda parts, shape: np.concatenate(parts) if parts else np.zeros(shape)  # noqa: E731
        host = self.bodies.sim_to_host
        return WorldReport(time_s=host(cat(self._bead_times, (0,))), bead_world_m=cat(self._bead_paths, (0, 3)),
                           bead_offset_m=cat(self._bead_offsets, (0,)),
                           drop_time_s=None if self.drop_time_s is None else float(host(self.drop_time_s)),
                           robot_time_s=host(times), robot_poses=robots,
                           integrated_until_s=float(host(self._bead_until_s)) if self._bead_until_s is not None
                           else math.nan, sim_time_s=float(times[-1]), host_span_s=float(
                               self.bodies.arrivals_host_s[-1] - self.bodies.arrivals_host_s[0]))


def _interpolate(times: np.ndarray, values: np.ndarray, t_s, angle_column: int | None = None) -> np.ndarray:
    """Linear interpolation of rows ``values`` (n, ...) over ``times`` at ``t_s`` (held at the ends)."""
    t = np.atleast_1d(np.asarray(t_s, float))
    flat = values.reshape(len(times), -1).copy()
    if angle_column is not None:
        per_row = values.shape[-1]
        for start in range(angle_column, flat.shape[1], per_row):
            flat[:, start] = np.unwrap(flat[:, start])
    if len(times) == 1:
        out = np.repeat(flat, t.size, axis=0)
    else:
        index = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
        span = times[index + 1] - times[index]
        w = np.clip((t - times[index]) / np.where(span > 0, span, 1.0), 0.0, 1.0)[:, None]
        out = flat[index] + w * (flat[index + 1] - flat[index])
    out = out.reshape(t.size, *values.shape[1:])
    if angle_column is not None:
        out[..., angle_column] = (out[..., angle_column] + np.pi) % (2 * np.pi) - np.pi
    return out[0] if np.ndim(t_s) == 0 else out
