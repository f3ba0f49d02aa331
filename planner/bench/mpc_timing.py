"""MPC step time for the cooperative rig, horizon 30, against CasADi's default ipopt set-up.

The cooperative scenario (examples/scenarios/cooperative.toml: docked pair, standing wave) is
planned offline (path, speed profile, trajectory optimisation); the MPC then tracks that plan in
closed loop on the ideal kinematic model (each robot follows its wheel commands exactly), from a
start 5 mm to the side and with seeded wheel-speed noise on every command, so that every solve
has something to correct. Every step's solve (QP data and HPIPM) and whole step (state assembly,
references, solve, outputs) are timed on the wall clock; the solve also in the thread's CPU time,
which leaves out the time the process waited for a core (the machine's other jobs).

The comparison solves the same problems (the same initial states and references, recorded
from the MPC run, on the same transcription) with ``nlpsol("ipopt")`` and CasADi's default
options (output silenced only), warm-started from its own previous solution shifted by one stage,
to convergence. Both are measured in the same run on the same machine; the load average is
reported with the figures. Nothing here passes or fails on a timing.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from planner.mpc import MeasuredState, ModelPredictiveController, MpcSettings
from planner.ocp_solver import NlpsolSolver
from planner.pipeline import plan_geometry, profile_limits, robot_courses
from planner.reference import ReferenceTrajectory
from planner.scenario import load_scenario
from planner.speed_profile import speed_profile
from planner.trajectory_optimisation import optimise_trajectory
from planner.transport_rig import trap_model
from robots.kinematics import integrate_pose, wheel_speeds_to_twist

SCENARIO = Path(__file__).resolve().parents[2] / "examples" / "scenarios" / "cooperative.toml"
WHEEL_NOISE_M_S = 0.002
"""Standard deviation of the seeded noise added to every wheel command in the closed loop."""


def _figures(seconds) -> dict:
    ms = np.asarray(seconds, float) * 1e3
    return {"median_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99)), "max_ms": float(np.max(ms)),
            "samples": int(ms.size)}


def _plan(scenario, model):
    path = plan_geometry(scenario)
    profile = speed_profile(path, profile_limits(scenario, model, 0.95), robot_courses(scenario, path))
    return optimise_trajectory(scenario, path, profile, model)


def _closed_loop(mpc: ModelPredictiveController, start_poses, start_speeds, steps: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    poses = np.array(start_poses, float)
    poses[:, 1] += 0.005
    wheels = np.array(start_speeds, float)
    period = 1.0 / mpc.settings.command_rate_hz
    records, solve, step, errors, fallbacks, cpu, qp_iterations = [], [], [], [], [], [], []
    original = mpc.solver.solve

    def recording(w0, p, lbw, ubw, **kwargs):
        records.append((p.copy(), lbw[:mpc.model.nx].copy()))
        started = time.thread_time()
        result = original(w0, p, lbw, ubw, **kwargs)
        cpu.append(time.thread_time() - started)
        qp_iterations.append(result[1].qp_iterations)
        return result

    mpc.solver.solve = recording
    try:
        for i in range(steps):
            t = i / mpc.settings.rate_hz
            out = mpc.step(MeasuredState(poses.copy(), wheels.copy()), t)
            solve.append(out.stats.solve_time_s)
            step.append(out.stats.step_time_s)
            fallbacks.append(out.stats.fallback)
            target = np.array([np.interp(t, mpc.reference.times_s, mpc.reference.trap_world_m[:, j]) for j in range(3)])
            errors.append(np.linalg.norm(out.trap_world_m[0] - target))
            for j in range(out.command_times_s.size):
                wheels = out.wheel_speeds_m_s[j] + rng.normal(0.0, WHEEL_NOISE_M_S, out.wheel_speeds_m_s[j].shape)
                for r in range(poses.shape[0]):
                    v, omega = wheel_speeds_to_twist(wheels[r, 0], wheels[r, 1])
                    poses[r] = integrate_pose(poses[r], v, omega, period)
    finally:
        mpc.solver.solve = original
    return records, solve, step, np.asarray(errors), fallbacks, cpu, qp_iterations


def _ipopt_replay(mpc: ModelPredictiveController, records) -> tuple[list[float], list[float], list[int], int]:
    problem = mpc.problem
    solver = NlpsolSolver(problem, "ipopt", {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"})
    times, cpu, iterations, failures = [], [], [], 0
    w = None
    for p, x0 in records:
        lbw, ubw = mpc.variable_bounds()
        lbw[:problem.nx] = ubw[:problem.nx] = x0
        if w is None:
            states, _ = mpc.reference.sample(mpc.reference.times_s[0] + mpc.dt_s * np.arange(problem.N + 1), mpc.model)
            w = problem.pack(states, np.zeros((problem.N, problem.nu)))
        else:
            w = problem.shift(w)
        started = time.thread_time()
        w, info = solver.solve(np.clip(w, lbw, ubw), p, lbw, ubw)
        cpu.append(time.thread_time() - started)
        times.append(info.solve_time_s)
        iterations.append(info.iterations)
        failures += not info.success
    return times, cpu, iterations, failures


def run(quick: bool = False) -> dict:
    """Figures of the MPC (real-time iteration, HPIPM) against default ipopt on the same problems."""
    scenario = load_scenario(SCENARIO)
    model = trap_model(scenario)
    started = time.perf_counter()
    plan = _plan(scenario, model)
    planning_s = time.perf_counter() - started
    reference = ReferenceTrajectory(plan.times_s, plan.states, plan.trap_world_m)
    settings = MpcSettings(horizon=scenario.timing.mpc_horizon, rate_hz=scenario.timing.mpc_rate_hz,
                           command_rate_hz=scenario.timing.command_rate_hz, time_budget_s=math.inf)
    steps = 150 if quick else int(plan.times_s[-1] * settings.rate_hz)
    replays = 25 if quick else 200
    results: dict = {
        "scenario": scenario.name, "rig": "docked pair", "horizon": settings.horizon, "mpc_rate_hz": settings.rate_hz,
        "states": None, "inputs": None, "trajectory_optimisation_s": planning_s,
        "load_average_1min_before": os.getloadavg()[0],
    }
    variants = [("rti_hpipm", settings), ("rti_hpipm_speed_abs", replace(settings, hpipm_mode="speed_abs"))]
    for name, variant in variants:
        mpc = ModelPredictiveController.from_scenario(scenario, model, reference, variant)
        records, solve, step, errors, fallbacks, cpu, qp_iterations = _closed_loop(
            mpc, plan.robot_poses[0], plan.wheel_speed_m_s[0], steps)
        results[name] = {
            "solve": _figures(solve), "solve_cpu": _figures(cpu), "step": _figures(step),
            "qp_iterations_median": float(np.median(qp_iterations)), "qp_iterations_max": int(np.max(qp_iterations)),
            "trap_error_rms_mm": float(np.sqrt(np.mean(errors**2)) * 1e3),
            "trap_error_rms_after_2s_mm": float(np.sqrt(np.mean(errors[int(2 * settings.rate_hz):] ** 2)) * 1e3),
            "fallback_steps": int(sum(f != "none" for f in fallbacks)),
        }
        if name == "rti_hpipm":
            default_mpc, default_records = mpc, records
    results["states"], results["inputs"] = default_mpc.model.nx, default_mpc.ocp.nu
    ipopt_times, ipopt_cpu, ipopt_iterations, ipopt_failures = _ipopt_replay(default_mpc, default_records[:replays])
    results["ipopt_default"] = {"solve": _figures(ipopt_times), "solve_cpu": _figures(ipopt_cpu),
                                "median_iterations": float(np.median(ipopt_iterations)), "failures": ipopt_failures}
    rti, ipopt = results["rti_hpipm"], results["ipopt_default"]
    results["ratios"] = {
        "ipopt_over_rti_median": ipopt["solve"]["median_ms"] / rti["solve"]["median_ms"],
        "ipopt_over_rti_p99": ipopt["solve"]["p99_ms"] / rti["solve"]["p99_ms"],
        "ipopt_over_rti_cpu_median": ipopt["solve_cpu"]["median_ms"] / rti["solve_cpu"]["median_ms"],
    }
    results["targets"] = {"p99_le_5ms": rti["solve"]["p99_ms"] <= 5.0, "p99_cpu_le_5ms": rti["solve_cpu"]["p99_ms"] <= 5.0,
                          "speedup_ge_5x": results["ratios"]["ipopt_over_rti_median"] >= 5.0}
    results["load_average_1min_after"] = os.getloadavg()[0]
    return results
