"""Time-optimal speed profile along a path under wheel and trap limits: a convex problem solved with OSQP.

Step 2 of offline planning. In the variable b(s) = s_dot^2 on a grid of arc lengths (Verscheure
et al.'s classic convexification), the tangential acceleration is s_ddot = b'(s) / 2, linear in b,
and every limit below is linear in b:

- wheel speed: each robot drives its wheels at g(s) s_dot, the wheel gains g = sigma +- h psi' of
  its course (planner.formation: speed ratio sigma, turn psi' per metre of the midpoint's travel, h
  the half wheel base; 1 +- kappa h for a robot on the path), so b <= (v_wheel / max |g|)^2;
- wheel acceleration: d/dt [g s_dot] = g s_ddot + g' b, bounded for both wheels of every robot;
- the trap: its acceleration in the world, tangential s_ddot and normal b kappa (the bead rides at
  the midpoint of the path), stays inside the trap's holding range per axis, already multiplied by
  the safety factor by the caller;
- jerk: s_dddot = s_dot d(s_ddot)/ds. That is not convex, so a first solve without it gives an
  upper bound b0(s) of every feasible profile (dropping constraints only raises the optimum), and
  the second solve adds |d(s_ddot)/ds| <= j / sqrt(b0) together with b <= b0, which then bounds the
  jerk by j everywhere;
- an optional cruise cap on s_dot, used to hit a target mean speed.

The objective maximises the integral of b (the pointwise-largest feasible profile is the
time-optimal one) with a small quadratic penalty on changes of s_ddot for smoothness. The profile
starts and ends at rest.

OSQP's ``solved inaccurate`` is not taken on trust: such a solution is used only after it is
verified against every constraint row (``accept_osqp_solution``), otherwise the solve failed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sparse

from planner.path import InfeasibleScenario, Path
from planner.formation import RobotCourse, robot_course, wheel_gains

SMOOTHNESS_WEIGHT = 1e-4
"""Weight of the squared change of s_ddot (per grid step, in units of the acceleration limit)
against the integral of b (in units of the wheel speed squared times the path length)."""
GRID_SPACING_M = 0.005
"""Target spacing of the profile's grid (100 to 800 intervals)."""
FEASIBILITY_TOLERANCE = 1e-6
"""Largest row violation (rows scaled to order one) accepted in an OSQP solution flagged
``solved inaccurate``; such a solution is checked against every row, not trusted."""


@dataclass(frozen=True)
class ProfileLimits:
    """Limits of the speed profile; trap limits are the holding acceleration x safety factor."""

    wheel_speed_m_s: float
    wheel_accel_m_s2: float
    wheel_jerk_m_s3: float
    half_wheel_base_m: float
    tangential_accel_range_m_s2: tuple[float, float]
    """(most negative, most positive) tangential acceleration the trap holds, m/s^2."""
    normal_accel_range_m_s2: tuple[float, float]
    """(rightward as a negative number, leftward) normal acceleration the trap holds, m/s^2."""
    cruise_speed_m_s: float | None = None
    """Optional cap on the path speed."""


@dataclass(frozen=True)
class SpeedProfile:
    """s_dot over the arc length of the midpoint's path, and the times at which each s is reached."""

    s_m: np.ndarray
    speed_m_s: np.ndarray
    accel_m_s2: np.ndarray
    """Tangential acceleration on each of the len(s_m) - 1 grid intervals (constant there)."""
    time_s: np.ndarray
    binding: tuple[str, ...]
    """Per interval, the limit that binds it ("none" when none does)."""
    solver: dict

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1])

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1] - self.s_m[0])

    @property
    def mean_speed_m_s(self) -> float:
        return self.length_m / self.duration_s

    def sample(self, times_s) -> dict[str, np.ndarray]:
        """Arc length, speed and acceleration at the given times (exact: constant s_ddot per interval)."""
        t = np.clip(np.asarray(times_s, dtype=float), 0.0, self.duration_s)
        i = np.clip(np.searchsorted(self.time_s, t, side="right") - 1, 0, len(self.accel_m_s2) - 1)
        tau = t - self.time_s[i]
        a = self.accel_m_s2[i]
        v = np.maximum(self.speed_m_s[i] + a * tau, 0.0)
        s = np.minimum(self.s_m[i] + self.speed_m_s[i] * tau + 0.5 * a * tau * tau, self.s_m[i + 1])
        return {"s_m": s, "speed_m_s": v, "accel_m_s2": np.where(t >= self.duration_s, 0.0, a)}


def _solve(P, q, A, lower, upper, *, warm=None) -> tuple[np.ndarray, dict]:
    problem = osqp.OSQP()
    problem.setup(P, q, A, lower, upper, verbose=False, eps_abs=1e-8, eps_rel=1e-8, polishing=True,
                  max_iter=40000, scaling=10)
    if warm is not None:
        problem.warm_start(x=warm)
    result = problem.solve(raise_error=False)
    info = {"status": result.info.status, "iterations": int(result.info.iter), "solve_time_s": float(result.info.run_time)}
    x = np.asarray(result.x) if result.x is not None else None
    if not accept_osqp_solution(result.info.status_val, A, x, lower, upper):
        return None, info
    return x, info


def accept_osqp_solution(status_val, A, x: np.ndarray | None, lower: np.ndarray, upper: np.ndarray,
                         tolerance: float = FEASIBILITY_TOLERANCE) -> bool:
    """Whether an OSQP result may be used: ``solved``, or ``solved inaccurate`` with a solution that
    is verified here to meet every row ``lower <= A x <= upper`` within ``tolerance`` (the rows are
    scaled to order one). An inaccurate solution that breaks a row is a failure; every other
    status too."""
    if x is None or not np.all(np.isfinite(x)):
        return False
    if status_val == osqp.SolverStatus.OSQP_SOLVED:
        return True
    if status_val != osqp.SolverStatus.OSQP_SOLVED_INACCURATE:
        return False
    rows = A @ x
    return bool(np.all(rows >= lower - tolerance) and np.all(rows <= upper + tolerance))


class _Problem:
    """The linear constraints of the profile in the scaled variable x = b / v_wheel^2."""

    def __init__(self, path: Path, limits: ProfileLimits, courses: tuple[RobotCourse, ...]) -> None:
        intervals = int(np.clip(math.ceil(path.length_m / GRID_SPACING_M), 100, 800))
        self.s = np.linspace(0.0, path.length_m, intervals + 1)
        self.ds = self.s[1] - self.s[0]
        self.limits = limits
        self.v_ref2 = limits.wheel_speed_m_s**2
        n = intervals + 1
        self.n = n
        h = limits.half_wheel_base_m
        mid = 0.5 * (self.s[1:] + self.s[:-1])
        trap_curvature = path.at(self.s)["curvature_1_m"]
        # Upper bounds on b at the grid points, each with its name.
        caps = {"wheel speed": np.full(n, np.inf)}
        for course in courses:
            gain = np.abs(wheel_gains(course, self.s, h)[0]).max(axis=1)
            caps["wheel speed"] = np.minimum(caps["wheel speed"], (limits.wheel_speed_m_s / gain) ** 2)
        n_lo, n_hi = limits.normal_accel_range_m_s2
        with np.errstate(divide="ignore"):
            caps["trap holding (normal)"] = np.where(trap_curvature > 0, n_hi / trap_curvature,
                                                     np.where(trap_curvature < 0, n_lo / trap_curvature, np.inf))
        if limits.cruise_speed_m_s is not None:
            caps["target mean speed"] = np.full(n, limits.cruise_speed_m_s**2)
        self.caps = caps
        upper = np.minimum.reduce(list(caps.values()))
        upper[0] = upper[-1] = 0.0
        self.upper = upper
        # Acceleration rows: D b is s_ddot on each interval (b = v_ref2 x).
        m = intervals
        D = sparse.diags([-np.ones(m), np.ones(m)], [0, 1], shape=(m, n)) / (2.0 * self.ds)
        A_mid = sparse.diags([0.5 * np.ones(m), 0.5 * np.ones(m)], [0, 1], shape=(m, n))
        t_lo, t_hi = limits.tangential_accel_range_m_s2
        rows, lows, highs, names = [D], [np.full(m, max(t_lo, -limits.wheel_accel_m_s2))], \
            [np.full(m, min(t_hi, limits.wheel_accel_m_s2))], ["tangential accel"]
        for course in courses:
            gains, dgains = wheel_gains(course, mid, h)
            for wheel in range(2):
                row = sparse.diags(gains[:, wheel]) @ D + sparse.diags(dgains[:, wheel]) @ A_mid
                rows.append(row)
                lows.append(np.full(m, -limits.wheel_accel_m_s2))
                highs.append(np.full(m, limits.wheel_accel_m_s2))
                names.append("wheel accel")
        self.accel_rows = sparse.vstack(rows, format="csc") * self.v_ref2
        self.accel_low = np.concatenate(lows)
        self.accel_high = np.concatenate(highs)
        self.accel_names = names
        self.m = m
        self.tangential_range = (t_lo, t_hi)
        # d(s_ddot)/ds at every grid point, with s_ddot = 0 before the start and after the goal (the
        # robots start and stop at rest and without acceleration), in scaled units.
        self.J = (sparse.diags([-np.ones(m), np.ones(m)], [-1, 0], shape=(m + 1, m)) @ D) / self.ds
        # Jerk along the path allowed at each grid point: the wheels' jerk divided by their gain.
        gain = np.ones(n)
        for course in courses:
            gain = np.maximum(gain, np.abs(wheel_gains(course, self.s, h)[0]).max(axis=1))
        self.path_jerk = limits.wheel_jerk_m_s3 / gain

    def jerk_bound(self, upper_b: np.ndarray) -> np.ndarray:
        """|d(s_ddot)/ds| allowed at each grid point when s_dot^2 stays below ``upper_b``.

        At the ends, where the speed is zero, the bound of the neighbouring point is used: the
        s-domain form of the jerk degenerates at rest."""
        speed2 = upper_b.copy()
        speed2[0], speed2[-1] = speed2[1], speed2[-2]
        return self.path_jerk / np.sqrt(np.maximum(speed2, 1e-12))

    def solve(self, upper_b: np.ndarray, with_jerk: bool, warm=None) -> tuple[np.ndarray | None, dict]:
        n = self.n
        identity = sparse.identity(n, format="csc")
        blocks = [identity, self.accel_rows / self.limits.wheel_accel_m_s2]
        lows = [np.zeros(n), self.accel_low / self.limits.wheel_accel_m_s2]
        highs = [upper_b / self.v_ref2, self.accel_high / self.limits.wheel_accel_m_s2]
        if with_jerk:
            bound = self.jerk_bound(upper_b)
            scale = self.v_ref2 / self.limits.wheel_accel_m_s2 * self.ds
            blocks.append(self.J * scale)
            lows.append(-bound * self.ds / self.limits.wheel_accel_m_s2)
            highs.append(bound * self.ds / self.limits.wheel_accel_m_s2)
        A = sparse.vstack(blocks, format="csc")
        smooth = self.J * (self.v_ref2 / self.limits.wheel_accel_m_s2 * self.ds)
        P = sparse.csc_matrix(2.0 * SMOOTHNESS_WEIGHT * (smooth.T @ smooth))
        q = -np.full(n, self.ds / (self.s[-1]))
        x, info = _solve(sparse.triu(P, format="csc"), q, A, np.concatenate(lows), np.concatenate(highs), warm=warm)
        if x is None:
            return None, info
        b = np.clip(x, 0.0, None) * self.v_ref2
        b = np.minimum(b, upper_b)
        return b, info


def _binding(problem: _Problem, b: np.ndarray, jerk_bound: np.ndarray | None) -> tuple[str, ...]:
    """Name the tight limit on each interval (caps on b first, then accelerations, then jerk)."""
    names = []
    a = np.diff(b) / (2.0 * problem.ds)
    accel = problem.accel_rows @ (b / problem.v_ref2)
    rows = len(problem.accel_names)
    accel = accel.reshape(rows, problem.m)
    low, high = problem.accel_low.reshape(rows, problem.m), problem.accel_high.reshape(rows, problem.m)
    for i in range(problem.m):
        found = "none"
        for name, cap in problem.caps.items():
            if max(b[i], b[i + 1]) >= 0.995 * min(cap[i], cap[i + 1]) > 0:
                found = name
                break
        if found == "none":
            for r in range(rows):
                span = max(abs(low[r, i]), abs(high[r, i]), 1e-9)
                if accel[r, i] >= high[r, i] - 0.005 * span or accel[r, i] <= low[r, i] + 0.005 * span:
                    found = problem.accel_names[r]
                    if found == "tangential accel":
                        t_lo, t_hi = problem.tangential_range
                        wheel = problem.limits.wheel_accel_m_s2
                        found = "trap holding (tangential)" if min(-t_lo, t_hi) < wheel else "wheel accel"
                    break
        if found == "none" and jerk_bound is not None:
            a_ext = np.concatenate([[0.0], a, [0.0]])
            for point in (i, i + 1):
                if abs(a_ext[point + 1] - a_ext[point]) / problem.ds >= 0.99 * jerk_bound[point]:
                    found = "wheel jerk"
        names.append(found)
    return tuple(names)


def _times(s: np.ndarray, b: np.ndarray) -> np.ndarray:
    v = np.sqrt(np.maximum(b, 0.0))
    mean = v[1:] + v[:-1]
    return np.concatenate([[0.0], np.cumsum(2.0 * np.diff(s) / np.maximum(mean, 1e-12))])


def _profile(problem: _Problem, upper: np.ndarray) -> SpeedProfile | None:
    b0, info0 = problem.solve(upper, with_jerk=False)
    if b0 is None:
        return None
    b1, info1 = problem.solve(b0, with_jerk=True, warm=b0 / problem.v_ref2)
    if b1 is None:
        return None
    jerk_bound = problem.jerk_bound(b0)
    v = np.sqrt(b1)
    return SpeedProfile(
        s_m=problem.s, speed_m_s=v, accel_m_s2=np.diff(b1) / (2.0 * problem.ds), time_s=_times(problem.s, b1),
        binding=_binding(problem, b1, jerk_bound),
        solver={"solver": "osqp", "solves": 2, "iterations": info0["iterations"] + info1["iterations"],
                "solve_time_s": info0["solve_time_s"] + info1["solve_time_s"], "intervals": problem.m},
    )


def dominant_limit(profile: SpeedProfile, include_target: bool = False) -> str:
    """The limit that binds the profile on the most grid intervals ("none" if none binds)."""
    ignored = ("none",) if include_target else ("none", "target mean speed")
    names = [n for n in profile.binding if n not in ignored]
    if not names:
        return "none"
    counts = {n: names.count(n) for n in set(names)}
    return max(counts, key=counts.get)


def speed_profile(path: Path, limits: ProfileLimits, courses: tuple[RobotCourse, ...] | None = None,
                  target_mean_speed_m_s: float | None = None) -> SpeedProfile:
    """The time-optimal profile (or, with a target mean speed, the one capped to reach that mean)
    for robots on ``courses`` (planner.formation; None: one robot on the path itself).

    Raises ``InfeasibleScenario`` naming the binding limit when the target cannot be reached or the
    limits leave no way to move.
    """
    if courses is None:
        courses = (robot_course(path, 0.0, False, "single"),)
    problem = _Problem(path, limits, courses)
    fastest = _profile(problem, problem.upper)
    if fastest is None or not fastest.duration_s < math.inf or fastest.speed_m_s.max() <= 0:
        raise InfeasibleScenario("infeasible: the limits leave no way to move along the path "
                                 f"(binding limit: {dominant_limit(fastest) if fastest else 'trap holding'})")
    if target_mean_speed_m_s is None:
        return fastest
    if target_mean_speed_m_s > fastest.mean_speed_m_s * (1.0 + 1e-6):
        share = sum(1 for n in fastest.binding if n == dominant_limit(fastest)) / len(fastest.binding)
        raise InfeasibleScenario(
            f"infeasible: limits.target_mean_speed_m_s = {target_mean_speed_m_s:g}: the fastest this route allows is "
            f"{fastest.mean_speed_m_s:.4f} m/s; binding limit: {dominant_limit(fastest)} (on {100 * share:.0f} % of the path)")
    # The mean speed grows monotonically and continuously with the cruise cap: find the cap that
    # gives the target by regula falsi with the Illinois modification (a handful of solves).
    def mean_error(cap: float) -> tuple[float, SpeedProfile | None]:
        problem.caps["target mean speed"] = np.full(problem.n, cap**2)
        candidate = _profile(problem, np.minimum(problem.upper, cap**2))
        return (candidate.mean_speed_m_s - target_mean_speed_m_s if candidate else -target_mean_speed_m_s), candidate

    low, high = target_mean_speed_m_s, float(fastest.speed_m_s.max())
    f_low, best = mean_error(low)
    f_high, side = fastest.mean_speed_m_s - target_mean_speed_m_s, 0
    for _ in range(40):
        if abs(f_low) < 1e-4 * target_mean_speed_m_s or high - low < 1e-9:
            break
        cap = high - f_high * (high - low) / (f_high - f_low)
        f_cap, candidate = mean_error(cap)
        best = candidate or best
        if abs(f_cap) < 1e-4 * target_mean_speed_m_s:
            break
        if f_cap < 0:
            low, f_low = cap, f_cap
            f_high, side = (0.5 * f_high, side) if side == -1 else (f_high, -1)
        else:
            high, f_high = cap, f_cap
            f_low, side = (0.5 * f_low, side) if side == 1 else (f_low, 1)
    return best
