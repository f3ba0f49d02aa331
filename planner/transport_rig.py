"""From a scenario's rig to what planning needs: the robots and their boards, the acoustic rig, the
bead, the nominal trap and its holding limits.

Robots (robots.pair conventions): a single robot carries its board facing up; a pair drives with
the leader behind the midpoint facing the direction of travel and the follower ahead of it facing
back (it drives backward), boards upright and face to face. Positions along the path are given as
offsets ahead of the midpoint (the bead's nominal place), which is what the route describes.

The acoustic rig is built in the leader's board frame at the robots' nominal poses; the nominal
trap sits ``trap.height_m`` above a single board, or midway between a pair's boards.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

import acoustics
from acoustics.calibration import apply_calibration, load_calibration
from acoustics.medium import AIR, Bead
from acoustics.reduced import ReducedTrapModel, build_reduced_model
from acoustics.rigs import Rig, make_rig
from acoustics.validity import validity
from planner.scenario import Scenario
from robots.mount import independent_mount
from robots.pair import PairGeometry

ROBOT_FOOTPRINT_RADIUS_M = 0.07
"""Estimate: radius around a robot's origin that encloses the Mona body (about 80 mm across) and
its board: the flat 8x8 board is about 90 mm square (84 mm of transducers at 10.5 mm pitch plus
the PCB edge), half-diagonal about 64 mm; the upright board of a pair stands 45 mm ahead of the
origin and is 90 mm wide, its far corners about 67 mm from the origin."""
MIN_TURN_RADIUS_M = 0.2
"""Radius the path's rounded corners aim for: at 0.2 m the outer wheel runs 20 % faster than the
robot's centre (half wheel base 40 mm), a fair trade of speed in the turn against path length."""
UNDOCKED_MIN_TURN_RADIUS_M = 1.5
"""Corner radius for an undocked pair: its robots keep their places on the rig's axis a spacing D
apart and roll without skidding (planner.formation), so in a turn of radius R their boards turn
against each other by about D / R; at 1.5 m (D = 0.19 m) that is 0.13 rad, well inside the pair
model's heading tolerance (planner.ocp_problem.OcpLimits.formation_rad: 0.35 rad)."""


@dataclass(frozen=True)
class RobotSlot:
    """One robot of the rig: its place in the formation and its board's mount."""

    name: str
    role: str
    """``single``, ``leader`` or ``follower``."""
    offset_m: float
    """Distance of the robot's origin ahead of the midpoint along the direction of travel."""
    backward: bool
    """True if the robot faces against the direction of travel (the pair's follower)."""
    robot_T_board: np.ndarray


def robot_slots(scenario: Scenario) -> tuple[RobotSlot, ...]:
    if scenario.rig.kind == "single":
        return (RobotSlot("robot", "single", 0.0, False, independent_mount().robot_T_board),)
    geometry = PairGeometry(separation_m=scenario.rig.separation_m)
    half = 0.5 * geometry.robot_spacing_m
    board = geometry.mount.robot_T_board
    return (RobotSlot("leader", "leader", -half, False, board), RobotSlot("follower", "follower", half, True, board))


def formation(scenario: Scenario) -> str:
    """``single``, ``docked`` or ``undocked``: how the rig's robots move together (planner.formation)."""
    return "single" if scenario.rig.kind == "single" else scenario.rig.docking


def min_turn_radius_m(scenario: Scenario) -> float:
    if scenario.rig.kind == "pair" and scenario.rig.docking == "undocked":
        return UNDOCKED_MIN_TURN_RADIUS_M
    return MIN_TURN_RADIUS_M


def trap_kind(scenario: Scenario) -> str:
    return scenario.trap.type


def nominal_trap_board_m(scenario: Scenario) -> np.ndarray:
    """The trap's nominal place in the (leader's) board frame."""
    if scenario.rig.kind == "pair":
        return np.array([0.0, 0.0, 0.5 * scenario.rig.separation_m])
    return np.array([0.0, 0.0, scenario.trap.height_m])


def acoustic_rig(scenario: Scenario) -> Rig:
    """The boards (and reflector) in the leader's board frame, board 0 at the origin, with the
    scenario's calibration (``ctransport calibrate``) applied."""
    if scenario.rig.kind == "pair":
        # The frame here is the leader board's, and the pair's boards stand upright with their +y
        # up (robots.mount.pair_mount), so gravity is the board's -y, across the standing wave.
        rig = replace(make_rig("pair", separation_m=scenario.rig.separation_m, world_T_board=np.eye(4)),
                      gravity_world=(0.0, -1.0, 0.0))
    elif scenario.rig.reflector:
        # A rigid reflector has pressure nodes 3 lambda / 4 below its face: put one on the trap.
        rig = make_rig("reflector", reflector_height_m=scenario.trap.height_m + 0.75 * AIR.wavelength_m)
    else:
        rig = make_rig("single")
    if scenario.calibration is not None:
        try:
            rig = apply_calibration(rig, load_calibration(scenario.calibration))
        except ValueError as error:
            raise ValueError(f"calibration = {str(scenario.calibration)!r}: {error}") from None
    return rig


def acoustic_bead(scenario: Scenario) -> Bead:
    return Bead(radius_m=scenario.bead.radius_m)


TRAP_MODEL_CACHE_ENV = "CTRANSPORT_TRAP_MODEL_CACHE"
"""Environment variable naming the folder of fitted trap models (default
~/.cache/contactless-transport/trap-models, beside acoustics' JAX compilation cache)."""


def cache_dir() -> Path:
    """Where fitted trap models are kept between runs."""
    root = os.environ.get(TRAP_MODEL_CACHE_ENV)
    return Path(root) if root else Path.home() / ".cache" / "contactless-transport" / "trap-models"


@functools.lru_cache(maxsize=1)
def _acoustics_fingerprint() -> str:
    """Digest of the acoustics sources: a fit cached by an older trap model is never reused."""
    digest = hashlib.sha256()
    for source in sorted(Path(acoustics.__file__).parent.glob("*.py")):
        digest.update(source.read_bytes())
    return digest.hexdigest()[:16]


def trap_model(scenario: Scenario, derate: bool = True) -> ReducedTrapModel:
    """acoustics' reduced model of the scenario's trap over the usable offset box, derated for
    the bead's size (``derate_trap_model`` with ``force_derating(scenario)``) unless ``derate`` is
    False (the raw Gor'kov fit, which is what acoustics' full bead simulation follows).

    Building it evaluates the full trap model on a grid (tens of seconds the first time on two
    cores); the fit is kept on disk per rig, trap, bead and nominal place, so later plans load it
    in milliseconds."""
    rig = acoustic_rig(scenario)
    kind, nominal, bead = trap_kind(scenario), nominal_trap_board_m(scenario), acoustic_bead(scenario)
    key = hashlib.sha256(repr((rig, kind, bead, tuple(nominal), _acoustics_fingerprint())).encode()).hexdigest()[:16]
    folder = cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        cache_file = folder / f"reduced-{key}.npz"
    except OSError:
        cache_file = None  # no writable cache: build in memory only
    model = build_reduced_model(rig, kind, bead, nominal_position_m=nominal, cache_file=cache_file)
    if not derate:
        return model
    return derate_trap_model(model, force_derating(scenario), rig.medium.gravity_m_s2)


def force_derating(scenario: Scenario) -> float:
    """How many times Gor'kov's model overestimates the radiation force on the scenario's bead
    (acoustics.validity: the exact partial-wave force in a plane standing wave against Gor'kov's;
    about 1.35 for the 1 mm bead, 5.4 for the 2 mm one), never below 1."""
    return max(1.0, float(validity(acoustic_bead(scenario), acoustic_rig(scenario).medium).overestimate_factor))


def derate_trap_model(model: ReducedTrapModel, factor: float, gravity_m_s2: float) -> ReducedTrapModel:
    """The reduced model with every radiation force divided by ``factor`` (>= 1).

    What follows from the force, metric by metric (g_i = gravity along board axis i):
    - stiffness_i: / factor (the force's gradient);
    - holding_accel_pos_i = F_i / m + g_i, holding_accel_neg_i = F_-i / m - g_i (acoustics.metrics,
      gravity included): the radiation part F / m is divided, gravity kept, so
      pos' = (pos - g_i) / factor + g_i and neg' = (neg + g_i) / factor - g_i;
    - rest_offset_i: the sag under gravity, m g / k, x factor;
    - capture_radius and pressure_at_rest_pa are kept: the zero of a force that is scaled does not
      move (along gravity the weaker force lets gravity win a little earlier, which this leaves
      out), and the pressure field is not in question.
    Every metric is a polynomial in the offset and these maps are affine, so the fit's
    coefficients are mapped exactly. The derated model has no full model behind it (``taylor``,
    ``exact`` are the raw model's business) and its warning says by how much it was derated."""
    if not factor >= 1.0:
        raise ValueError(f"force derating factor = {factor!r}: allowed: >= 1")
    if factor == 1.0:
        return model
    gravity = gravity_m_s2 * np.asarray(model.gravity_board, float).reshape(3)
    polynomial = {}
    for name, coefficients in model.polynomial.items():
        c = np.array(coefficients, float)
        axis = name[-1]
        i = "xyz".index(axis) if axis in "xyz" else -1
        if name.startswith("stiffness_"):
            c = c / factor
        elif name.startswith("holding_accel_pos_"):
            c = c / factor
            c[0] += gravity[i] * (1.0 - 1.0 / factor)
        elif name.startswith("holding_accel_neg_"):
            c = c / factor
            c[0] -= gravity[i] * (1.0 - 1.0 / factor)
        elif name.startswith("rest_offset_"):
            c = c * factor
        polynomial[name] = c
    derated = replace(model, polynomial=polynomial, problem=None)
    scale = _holding_box_scale(derated)
    note = (f"planning derates the trap's forces by {factor:.2f}x (holding limits and stiffness of Gor'kov's model "
            "divided by the overestimate of acoustics/validity.py)"
            + (f" and keeps the trap offsets within {scale:.2f} of the usable box" if scale < 1.0 else ""))
    warning = f"{model.warning}; {note}" if model.warning else note
    if scale < 1.0:
        derated = _shrink_box(derated, scale)
    return replace(derated, warning=warning)


def _shrink_box(model: ReducedTrapModel, share: float) -> ReducedTrapModel:
    """The same fitted functions over the offset box scaled by ``share`` about the nominal place.

    acoustics' fit is a quadratic in the offset scaled to the box (u = (d - centre) / half-size,
    features 1, x, y, z, x^2, y^2, z^2, xy, xz, yz); in the new box's scaled offset u',
    u = share u' + (share - 1) centre / half-size, so each quadratic is re-expanded exactly."""
    low, high = np.asarray(model.offset_low_m, float), np.asarray(model.offset_high_m, float)
    centre, half = (high + low) / 2.0, np.maximum((high - low) / 2.0, 1e-12)
    b = (share - 1.0) * centre / half
    pairs = ((0, 1), (0, 2), (1, 2))
    polynomial = {}
    for name, coefficients in model.polynomial.items():
        c = np.asarray(coefficients, float)
        g = c[1:4]
        Q = np.diag(c[4:7])
        for value, (i, j) in zip(c[7:10], pairs):
            Q[i, j] = Q[j, i] = value / 2.0
        linear = share * (g + 2.0 * Q @ b)
        polynomial[name] = np.concatenate([[c[0] + g @ b + b @ Q @ b], linear, share**2 * c[4:7], share**2 * c[7:10]])
    return replace(model, offset_low_m=share * low, offset_high_m=share * high, polynomial=polynomial)


HOLDING_FLOOR_SHARE = 0.5
"""Share of its value at the nominal place that every (derated) holding acceleration keeps over
the usable offset box: where a derated limit falls towards zero (the bead barely carried against
gravity) the used fraction a / limit is ill-conditioned and the plan is not worth trusting."""


def _holding_box_scale(model: ReducedTrapModel, grid: int = 7, steps: int = 20) -> float:
    """Largest share of the model's offset box (scaled about the nominal place, in 1/steps) over
    which every holding acceleration keeps HOLDING_FLOOR_SHARE of its nominal value (0 when
    the trap holds nothing at the nominal place)."""
    names = [f"holding_accel_{side}_{a}" for side in ("pos", "neg") for a in "xyz"]
    nominal = np.array([model.coefficients(n)[0] for n in names])
    if np.any(nominal <= 0):
        return 0.0
    unit = np.stack(np.meshgrid(*[np.linspace(0.0, 1.0, grid)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    for share in np.arange(steps, 0, -1) / steps:
        for corner in np.stack(np.meshgrid(*zip(model.offset_low_m, model.offset_high_m), indexing="ij"), axis=-1).reshape(-1, 3):
            points = share * unit * corner
            values = np.stack([model.evaluate(n, points) for n in names], axis=-1)
            if np.any(values < HOLDING_FLOOR_SHARE * nominal):
                break
        else:
            return float(share)
    return 0.0


@dataclass(frozen=True)
class NominalTrap:
    """The trap's metrics at its nominal place (offset 0), along the leader board's axes."""

    holding_pos_m_s2: np.ndarray
    """(3,) largest trap acceleration along +x, +y, +z the bead survives (gravity included)."""
    holding_neg_m_s2: np.ndarray
    """(3,) the same along -x, -y, -z, as magnitudes."""
    stiffness_n_m: np.ndarray
    capture_radius_m: float
    bead_mass_kg: float


def nominal_trap(model: ReducedTrapModel) -> NominalTrap:
    value = lambda name: model.coefficients(name)[0]  # noqa: E731
    return NominalTrap(
        holding_pos_m_s2=np.array([value(f"holding_accel_pos_{a}") for a in "xyz"]),
        holding_neg_m_s2=np.array([value(f"holding_accel_neg_{a}") for a in "xyz"]),
        stiffness_n_m=np.array([value(f"stiffness_{a}") for a in "xyz"]),
        capture_radius_m=value("capture_radius"),
        bead_mass_kg=model.bead_mass_kg,
    )


def travel_axes_board(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors of the direction of travel and of its left normal in the leader's board frame."""
    rotation = robot_slots(scenario)[0].robot_T_board[:3, :3]
    return rotation.T @ np.array([1.0, 0.0, 0.0]), rotation.T @ np.array([0.0, 1.0, 0.0])


def holding_range_m_s2(trap: NominalTrap, direction_board: np.ndarray, safety_factor: float) -> tuple[float, float]:
    """(most negative, most positive) trap acceleration along a board-frame direction the plan may use.

    The holding accelerations (gravity included) are per board axis; along an axis direction
    +e or -e they swap. The bead's predicted lag m a / k must also stay inside the capture
    radius times the safety factor, which bounds the acceleration by k r / m.
    """
    axis = int(np.argmax(np.abs(direction_board)))
    if not math.isclose(abs(direction_board[axis]), 1.0, abs_tol=1e-9):
        raise ValueError(f"travel direction {direction_board} is not along a board axis")
    positive, negative = trap.holding_pos_m_s2[axis], trap.holding_neg_m_s2[axis]
    if direction_board[axis] < 0:
        positive, negative = negative, positive
    lag_limit = trap.stiffness_n_m[axis] * trap.capture_radius_m / trap.bead_mass_kg
    return (-safety_factor * min(negative, lag_limit), safety_factor * min(positive, lag_limit))
