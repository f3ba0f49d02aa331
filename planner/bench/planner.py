"""``ctransport bench planner``: MPC timing, planning time, transport quality and sync tolerance.

Everything is measured in one run on this machine and reported as figures and ratios:

- ``mpc_timing``: the MPC step solve time against CasADi's default ipopt (planner.bench.mpc_timing);
- ``planning_time_s``: ``plan_transport`` on every shipped scenario (examples/scenarios);
- ``transport_quality``: for each shipped rig (independent, cooperative = docked pair, undocked
  pair), seeded disturbed runs per setting of ``baseline``, ``plan`` and ``mpc`` at several
  transport speeds, on a stretch of the scenario's route (``LEG_M``, ``bench_scenario``: the
  shipped routes are 2.2 m, and every run is simulated with the bead, so the stretch is shortened
  to keep the suite to minutes; it keeps the route's first bend): drops, the fastest speed setting
  with zero drops, the measured mean speed, and the bead's RMS offset from its target path at
  5 cm/s with the baseline / mpc ratio;
- ``sync_tolerance``: the docked pair driving at 5 cm/s (``SYNC_WINDOW_S``) under growing clock
  errors, ``baseline`` (fixed phases) against ``mpc`` (with the bead tracked, so it can move the
  trap against the shift):
  the largest sync accuracy (re-aligned ten times a second) and the largest frequency offset
  (free-running clocks) at which every run keeps the bead, plus the paper's two figures
  (wifi 7.8 ms, ir 1.6 us) as presets.
``quick`` runs fewer seeds, fewer settings and a shorter leg: a smaller but real measurement.
``run_rigs`` (``ctransport bench planner --rig NAME``) measures the transport quality of some rigs
alone.
"""

from __future__ import annotations

import importlib
import sys
import time
from pathlib import Path

import numpy as np

from planner.clock_sync import CLOCK_PRESETS, ClockSync
from planner.sim_report import batch_summary

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "examples" / "scenarios"
SHIPPED = ("independent", "cooperative", "undocked", "obstacles")
RIGS = ("independent", "cooperative", "undocked")
LEG_M = {True: 0.5, False: 1.0}
SPEEDS_M_S = {True: (0.05, 0.10), False: (0.05, 0.075, 0.10, 0.11, 0.12)}
BASELINE_SPEEDS_M_S = {True: (0.05,), False: (0.05, 0.10)}
"""The baseline's speed is a cap on Kp_lin * distance (0.1 1/s): on a leg of L metres it never
exceeds 0.1 L m/s, so faster caps than these change nothing on the benchmark's legs."""
SEEDS = {True: 2, False: 20}
SYNC_SEEDS = {True: 2, False: 20}
SYNC_WINDOW_S = {True: 3.0, False: 4.0}
"""Each sync run simulates the pair driving at 5 cm/s for this long (Wi-Fi loses the bead in well under a second)."""
SYNC_OFFSETS_S = {True: (1.6e-6, 6.25e-6, 7.8e-3), False: (1.6e-6, 3.2e-6, 6.25e-6, 1.25e-5, 7.8e-3)}
"""Sync accuracies swept: the IR link's, twice it, a quarter and half a period, Wi-Fi's."""
SYNC_FREQUENCIES_HZ = {True: (0.05, 4.0), False: (0.01, 0.05, 0.2, 1.0, 4.0)}
SYNC_PRESETS = {True: (), False: ("wifi", "ir", "hdl")}
"""Frequency offsets swept (4 Hz: two free-running 50 ppm crystals at 40 kHz, FACTS.md)."""
SYNC_LEG_M = 0.3


def _scenario(name: str):
    from planner.scenario import load_scenario

    return load_scenario(SCENARIO_DIR / f"{name}.toml")


def bench_scenario(name: str, leg_m: float, speed_m_s: float | None):
    """The shipped scenario's rig, limits, timing and disturbances on a ``leg_m`` stretch of its
    route, planned for ``speed_m_s`` mean speed: straight from the start along its heading, or,
    for a route with waypoints, centred on the first waypoint so that the stretch keeps its bend
    (the turn is where an undocked pair loses its alignment). The bend keeps the rig's corner
    radius (planner.transport_rig.min_turn_radius_m), hence the route's peak curvature; when its
    turn is too large for a corner of that radius to fit the stretch, the turn is cut to the
    largest that fits (a tighter corner would ask more of the rig than the shipped route does)."""
    from planner.path import largest_fitting_turn_rad
    from planner.scenario import parse_scenario, scenario_to_mapping
    from planner.transport_rig import min_turn_radius_m

    scenario = _scenario(name)
    data = scenario_to_mapping(scenario)
    route = scenario.route
    start = np.array([route.start.x_m, route.start.y_m])
    if route.waypoints:
        corner = np.asarray(route.waypoints[0], float)
        after = np.asarray(route.waypoints[1] if len(route.waypoints) > 1 else (route.goal.x_m, route.goal.y_m), float)
        incoming = (corner - start) / np.linalg.norm(corner - start)
        outgoing = (after - corner) / np.linalg.norm(after - corner)
        turn = float(np.arctan2(incoming[0] * outgoing[1] - incoming[1] * outgoing[0], incoming @ outgoing))
        fitting = largest_fitting_turn_rad(0.5 * leg_m, min_turn_radius_m(scenario))
        if abs(turn) > fitting:
            turn = np.copysign(fitting, turn)
            c, s = np.cos(turn), np.sin(turn)
            outgoing = np.array([[c, -s], [s, c]]) @ incoming
        start = corner - 0.5 * leg_m * incoming
        data["route"]["waypoints"] = [corner.tolist()]
        goal = corner + 0.5 * leg_m * outgoing
        heading = float(np.arctan2(incoming[1], incoming[0]))
    else:
        heading = route.start.yaw_rad or 0.0
        data["route"]["waypoints"] = []
        goal = start + leg_m * np.array([np.cos(heading), np.sin(heading)])
    data["route"]["start"] = {"x_m": float(start[0]), "y_m": float(start[1]), "yaw_rad": heading}
    data["route"]["goal"] = {"x_m": float(goal[0]), "y_m": float(goal[1])}
    data["obstacles"] = []
    data["limits"]["target_mean_speed_m_s"] = speed_m_s
    if speed_m_s is None:
        data["limits"].pop("target_mean_speed_m_s")
    return parse_scenario(data, scenario.source)


def _batch(scenario, controller: str, seeds: int, speed_m_s: float, settings=None, clock: ClockSync | None = None):
    from planner.simulation import SimulationSettings, prepare, simulate_setup, with_clock

    setup = prepare(scenario, controller, speed_m_s=speed_m_s)
    if clock is not None:
        setup = with_clock(setup, clock)
    start = time.perf_counter()
    results = simulate_setup(setup, range(seeds), settings or SimulationSettings())
    figures = batch_summary([r.summary for r in results])
    figures["wall_time_s"] = time.perf_counter() - start
    # Progress on stderr: the suite runs for minutes and prints its figures only at the end.
    print(f"[bench planner] {scenario.name} {controller} {speed_m_s * 100:g} cm/s"
          f"{' ' + clock.name if clock else ''}: {figures['drops']}/{figures['runs']} dropped, "
          f"{figures['wall_time_s']:.0f} s", file=sys.stderr, flush=True)
    solver = [r.summary["solver"] for r in results if r.summary.get("solver")]
    if solver:
        figures["solve_median_s"] = float(np.median([s["median_s"] for s in solver]))
        figures["solve_max_s"] = float(max(s["max_s"] for s in solver))
        figures["solver_failures"] = int(sum(s["failures"] for s in solver))
        figures["safe_stops"] = int(sum(s["safe_stops"] for s in solver))
    return figures


def planning_times(quick: bool) -> dict:
    from planner.pipeline import plan_transport

    figures = {}
    for name in SHIPPED:
        scenario = _scenario(name)
        times = []
        for _ in range(1 if quick else 3):
            start = time.perf_counter()
            plan = plan_transport(scenario)
            times.append(time.perf_counter() - start)
        figures[name] = {"median_s": float(np.median(times)), "duration_s": plan.duration_s,
                         "mean_speed_m_s": plan.summary.get("mean_speed_m_s")}
    return figures


def transport_quality(quick: bool, rigs: tuple[str, ...] = RIGS) -> dict:
    """Per rig and controller, per speed setting: drops over the seeds and the run figures."""
    figures = {}
    for rig in rigs:
        per_rig = {}
        for controller in ("baseline", "plan", "mpc"):
            per_speed = {}
            for speed in (BASELINE_SPEEDS_M_S if controller == "baseline" else SPEEDS_M_S)[quick]:
                scenario = bench_scenario(rig, LEG_M[quick], speed)
                try:
                    per_speed[f"{speed * 100:g}cm_s"] = _batch(scenario, controller, SEEDS[quick], speed)
                except ValueError as error:
                    # The planner refuses a speed the rig cannot do within its limits: say so.
                    per_speed[f"{speed * 100:g}cm_s"] = {"infeasible": str(error)}
            kept = [float(k[:-4]) / 100 for k, v in per_speed.items() if v.get("drops") == 0 and v.get("runs")]
            per_rig[controller] = {"settings": per_speed,
                                   "fastest_zero_drop_setting_m_s": max(kept) if kept else None,
                                   "fastest_zero_drop_mean_speed_m_s": (
                                       per_speed[f"{max(kept) * 100:g}cm_s"]["mean_speed_m_s"] if kept else None)}
        at5 = {c: per_rig[c]["settings"]["5cm_s"].get("path_offset_rms_m") for c in ("baseline", "plan", "mpc")}
        per_rig["path_offset_rms_at_5cm_s_m"] = at5
        if at5["baseline"] and at5["mpc"]:
            per_rig["baseline_over_mpc_rms_at_5cm_s"] = at5["baseline"] / at5["mpc"]
        figures[rig] = per_rig
    return figures


def _largest_kept(rows: dict) -> float | None:
    kept = None
    for value, row in rows.items():
        if row["drops"] == 0:
            kept = value
        else:
            break
    return kept


def sync_tolerance(quick: bool) -> dict:
    """The docked pair at 5 cm/s: clock sync accuracy and frequency offset, baseline vs mpc."""
    from planner.simulation import SimulationSettings

    scenario = bench_scenario("cooperative", SYNC_LEG_M, 0.05)
    seeds = SYNC_SEEDS[quick]
    figures = {}
    for controller in ("baseline", "mpc"):
        settings = SimulationSettings(bead_feedback=controller == "mpc", max_time_s=SYNC_WINDOW_S[quick])
        offsets = {}
        for offset in SYNC_OFFSETS_S[quick]:
            clock = ClockSync(f"accuracy {offset:g} s", offset_s=offset, resync_period_s=0.1)
            offsets[offset] = _batch(scenario, controller, seeds, 0.05, settings, clock)
        frequencies = {}
        for df in SYNC_FREQUENCIES_HZ[quick]:
            clock = ClockSync(f"drift {df:g} Hz", frequency_offset_hz=df)
            frequencies[df] = _batch(scenario, controller, seeds, 0.05, settings, clock)
        presets = {name: _batch(scenario, controller, seeds, 0.05, settings, CLOCK_PRESETS[name])
                   for name in SYNC_PRESETS[quick]}
        figures[controller] = {
            "largest_kept_offset_s": _largest_kept(offsets),
            "largest_kept_frequency_offset_hz": _largest_kept(frequencies),
            "offsets": {f"{k:g}s": {"drops": v["drops"], "runs": v["runs"], "path_offset_rms_m": v["path_offset_rms_m"]}
                        for k, v in offsets.items()},
            "frequency_offsets": {f"{k:g}Hz": {"drops": v["drops"], "runs": v["runs"],
                                               "path_offset_rms_m": v["path_offset_rms_m"]} for k, v in frequencies.items()},
            "presets": {k: {"drops": v["drops"], "runs": v["runs"], "first_drop_s": v["first_drop_s"]}
                        for k, v in presets.items()},
        }
    return figures


def run_rigs(rigs: tuple[str, ...], quick: bool) -> dict:
    """The transport quality of some of the shipped rigs alone (``ctransport bench planner --rig``)."""
    unknown = [r for r in rigs if r not in RIGS]
    if unknown:
        raise ValueError(f"rig {unknown[0]!r}: allowed: {', '.join(RIGS)}")
    start = time.perf_counter()
    figures: dict = {"quick": quick, "seeds_per_setting": SEEDS[quick], "leg_m": LEG_M[quick],
                     "transport_quality": transport_quality(quick, tuple(dict.fromkeys(rigs)))}
    figures["wall_time_s"] = time.perf_counter() - start
    return figures


def run(quick: bool) -> dict:
    """All figures of the planner suite (see the module docstring)."""
    figures: dict = {"quick": quick, "seeds_per_setting": SEEDS[quick], "leg_m": LEG_M[quick]}
    start = time.perf_counter()
    try:
        figures["mpc_timing"] = importlib.import_module("planner.bench.mpc_timing").run(quick)
    except Exception as error:  # noqa: BLE001 - the timing suite failing must not hide the other figures
        # The timing suite (also ``ctransport bench mpc``) failing is reported, not raised.
        figures["mpc_timing"] = {"error": f"{type(error).__name__}: {error}"}
    figures["planning_time_s"] = planning_times(quick)
    figures["transport_quality"] = transport_quality(quick)
    figures["sync_tolerance"] = sync_tolerance(quick)
    figures["wall_time_s"] = time.perf_counter() - start
    return figures
