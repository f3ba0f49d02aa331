"""Planning, simulation, runtime, preview and the command line, built on acoustics and robots."""

# Preview and report: meshcat scene, static page, live viewer, PNG figures.
from planner.plots import write_report
from planner.preview import LivePreview, PreviewSettings, PreviewState, Timeline, as_timeline, build_scene, load_timeline, write_preview_html, write_static_html

# Closed-loop simulation: clock sync, the compared controllers, the simulation and its report.
from planner.clock_sync import CLOCK_PRESETS, ClockSync, clock_preset, follower_phase_rad, node_shift_m
from planner.sim_report import batch_summary, summarise
from planner.sim_result import SimEvent, SimulationResult, load_sim, save_sim
from planner.simulation import SimulationSettings, prepare, simulate, simulate_batch, simulate_setup
from planner.strategies import CONTROLLERS

# Offline planning: scenarios, path, speed profile, ruckig resampling, plan files, the pipeline.
from planner.scenario import Scenario, load_scenario, parse_scenario, scenario_to_mapping
from planner.path import InfeasibleScenario, plan_path
from planner.formation import RobotCourse, robot_course, wheel_kinematics
from planner.speed_profile import ProfileLimits, SpeedProfile, speed_profile
from planner.smoothing import DofLimits, Setpoints, resample
from planner.plan_file import Plan, PlanSample, load_plan, replay, sample_at, save_plan
from planner.pipeline import PlanningSettings, check_plan, plan_lag_fraction, plan_transport, profile_limits, robot_courses
from planner.transport_rig import derate_trap_model, force_derating, trap_model

# Optimisation: trap constraints, CasADi rig model, trajectory optimisation, online MPC, safe stop.
from planner.trap_constraints import TrapConstraints, TrapConstraintSettings
from planner.ocp_model import OcpModel, RigGeometry, build_model, rig_geometry
from planner.ocp_problem import OcpLimits, OcpWeights, TransportOcp
from planner.ocp_solver import GaussNewtonSqp, MultipleShooting, NlpsolSolver
from planner.reference import ReferenceTrajectory, reference_from_setpoints
from planner.trajectory_optimisation import OptimisationSettings, OptimisedTrajectory, optimise_trajectory
from planner.mpc import MeasuredState, ModelPredictiveController, MpcOutput, MpcSettings, SolveStats
from planner.safe_stop import SafeStop, SafeStopSettings, StopLimits, plan_safe_stop

# The rig runtime: run a plan or the online MPC on real or virtual robots and boards.
from planner.runtime import (FaultInjection, RigConfig, RunOptions, RunResult, TelemetryLog, VirtualWorld, load_log,
                             load_rig_config, run_plan, virtual_rig)
