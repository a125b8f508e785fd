"""Parameters of the nut domain (``NutParams``), their valid ranges and derived sizes.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from lgp.errors import ProblemError, check_number, shown
from problems import common

G = 9.81


@dataclass(frozen=True)
class NutParams:
    """Physical parameters of the nut domain, each with its source."""

    nut_torque_nm: float = 2.0       # task twist t_z [N·m]: a spanner job both fixtures hold (DESIGN's 3 N·m
    # needs the beam pinch at x >= 0.125 m; the fingers' couple slips above mu N d = 0.6 N·m)
    weights_kg: tuple = (0.5, 1.0, 2.0, 3.0, 4.5)  # weight blocks offered: DESIGN
    beam_length_m: float = 0.5       # DESIGN
    beam_width_m: float = 0.06       # DESIGN
    beam_height_m: float = 0.04      # DESIGN
    beam_mass_kg: float = 1.0        # DESIGN
    beam_mu: float = 0.5             # beam–table friction: DESIGN
    nut_radius_m: float = 0.012      # chosen: an M16 nut (24 mm across flats) fits the Panda's fingers
    nut_height_m: float = 0.013      # chosen: M16 nut height
    finger_mu: float = 0.5           # finger–object: authors' code
    finger_pad_radius_m: float = 0.0085  # authors' code
    grip_force_n: float = 50.0       # robot hand: authors' code
    wrist_limit_nm: float = 12.0     # Panda joint 7 effort limit: URDF (DESIGN)
    spanner_length_m: float = 0.25   # nut axis to grasp point: chosen, a long 24 mm spanner (the push
    # F = t_z / L loads both arms' joints 5 and 6 at 15 N·m; the beam's half length is the limit)
    spanner_mass_kg: float = 0.15    # chosen: a forged steel spanner of that size
    spanner_width_m: float = 0.03    # handle width: chosen, fits between the fingers
    spanner_thickness_m: float = 0.008  # chosen
    weight_footprint_m: float = 0.06  # block length along the beam (and width): chosen, graspable
    weight_density_kgm3: float = 7850.0  # steel: chosen; block height = m / (ρ · footprint²)
    bolt_clearance_m: float = 0.042  # closest weight edge to the bolt axis: chosen, clears the hand on the nut
    # (its collision spheres reach 35 mm from the axis, plus the 5 mm clearance)
    tall_block_clearance_m: float = 0.085  # the same for a block that reaches the wrist (see TALL_BLOCK_M):
    # the wrist's collision spheres reach 73 mm from the axis
    fixture_grasp_x_m: float = 0.09  # RF grasp along the beam from the bolt: chosen, between the bolt and the
    # spanner's grasp (the wrist carries t_z (1 - x/L) = 9.6 N·m at 15 N·m), 0.16 m from the spanner hand,
    # whose forearm then stays clear of the fixture arm's
    grasp_model: str = "two_pad"     # common.GRASP_MODELS: two pads (default) or the paper's lumped patch


POSITIVE = {"beam_length_m", "beam_width_m", "beam_height_m", "nut_radius_m", "nut_height_m",
            "finger_pad_radius_m", "wrist_limit_nm", "spanner_length_m", "spanner_width_m",
            "spanner_thickness_m", "weight_footprint_m", "weight_density_kgm3", "nut_torque_nm",
            "fixture_grasp_x_m"}
"""Fields that must be > 0; every other numeric field must be >= 0."""
TWISTS = {"finger_twist_nut": "FN", "spanner_twist": "SP"}
TAG_ORDER = ("FN", "SP", "RF", "WF")


def weight_name(k: int) -> str:
    """Symbolic name of the k-th weight block (``weights_kg[k]``)."""
    return f"weight{k}"


MAX_MASS_KG = 100.0
"""Largest mass of any object [kg]: the cell's objects are hand-held (the Panda lifts 3 kg)."""
MAX_FORCE_N = 1000.0
"""Largest grip force [N]."""
MAX_TORQUE_NM = 100.0
"""Largest nut torque or wrist limit [N·m]."""
MAX_MU = 5.0
"""Largest friction coefficient [-] (dry contacts rarely exceed 1.5)."""
MAX_LENGTH_M = 1.0
"""Largest dimension, clearance or block height [m] (the table is 1.2 x 1.6 m)."""
MAX_DENSITY_KGM3 = 25000.0
"""Largest block density [kg/m³] (osmium, the densest element, is 22590)."""


def field_range(name: str) -> tuple[float, float, bool, str]:
    """(low, high, low excluded, unit) of the numeric NutParams field ``name``."""
    low_open = name in POSITIVE
    if name.endswith("_mu"):
        return 0.0, MAX_MU, low_open, ""
    for suffix, high, unit in (("_kg", MAX_MASS_KG, "kg"), ("_nm", MAX_TORQUE_NM, "N·m"),
                               ("_n", MAX_FORCE_N, "N"), ("_kgm3", MAX_DENSITY_KGM3, "kg/m³")):
        if name.endswith(suffix):
            return 0.0, high, low_open, unit
    return 0.0, MAX_LENGTH_M, low_open, "m"


def _validate(p: NutParams) -> None:
    common.check_grasp_model("nut.grasp_model", p.grasp_model)
    for f in fields(p):
        if f.name not in ("weights_kg", "grasp_model"):
            low, high, low_open, unit = field_range(f.name)
            check_number(f"nut.{f.name}", getattr(p, f.name), low, high, low_open=low_open, unit=unit)
    weights = p.weights_kg
    if not isinstance(weights, tuple | list) or len(weights) == 0:
        raise ProblemError(f"nut.weights_kg must be a non-empty sequence of masses in (0, {MAX_MASS_KG:g}] kg, "
                           f"got {shown(weights)}")
    for k, m in enumerate(weights):
        check_number(f"nut.weights_kg[{k}]", m, 0.0, MAX_MASS_KG, low_open=True, unit="kg")
        if weight_height_m(p, m) > MAX_LENGTH_M:
            heaviest = MAX_LENGTH_M * p.weight_density_kgm3 * p.weight_footprint_m ** 2
            raise ProblemError(f"nut.weights_kg[{k}] must be <= {heaviest:.3g} kg (a block at most "
                               f"{MAX_LENGTH_M:g} m tall at weight_density_kgm3 {p.weight_density_kgm3:g} on "
                               f"weight_footprint_m {p.weight_footprint_m:g}), got {m!r}")
    lo, hi = weight_position_bounds(p)
    if lo > hi:
        raise ProblemError(
            "nut.weight_footprint_m / bolt_clearance_m leave no room for a weight on the beam: need "
            f"bolt_clearance_m + weight_footprint_m <= beam_length_m/2 (got {p.bolt_clearance_m} + "
            f"{p.weight_footprint_m} > {p.beam_length_m / 2})")
    if p.nut_radius_m > p.beam_width_m / 2:
        raise ProblemError(f"nut.nut_radius_m must be <= beam_width_m/2 = {p.beam_width_m / 2}, "
                           f"got {p.nut_radius_m}")
    if p.spanner_length_m > p.beam_length_m / 2:
        raise ProblemError(f"nut.spanner_length_m must be <= beam_length_m/2 = {p.beam_length_m / 2} "
                           f"(the handle lies above the beam), got {p.spanner_length_m}")
    if p.fixture_grasp_x_m > p.beam_length_m / 2 - p.finger_pad_radius_m:
        raise ProblemError("nut.fixture_grasp_x_m must be <= beam_length_m/2 - finger_pad_radius_m "
                           f"(the fingers on the beam), got {p.fixture_grasp_x_m}")


TALL_BLOCK_M = 0.08
"""A block taller than this [m] reaches the wrist (link 7, 44 mm from the axis, 100 mm above the
TCP of a hand on the nut): it keeps ``tall_block_clearance_m`` from the bolt."""


def weight_position_bounds(p: NutParams, mass_kg: float = 0.0) -> tuple[float, float]:
    """Bounds [m] of the centre of a ``mass_kg`` block along the beam's x (beam centre = 0): the
    -x half, the block fully on the beam and its edge at least ``bolt_clearance_m`` from the bolt
    (``tall_block_clearance_m`` for a block taller than ``TALL_BLOCK_M``)."""
    half = p.weight_footprint_m / 2
    tall = mass_kg > 0 and weight_height_m(p, mass_kg) > TALL_BLOCK_M
    clearance = max(p.bolt_clearance_m, p.tall_block_clearance_m) if tall else p.bolt_clearance_m
    return (-(p.beam_length_m / 2 - half), -(clearance + half))


def weight_height_m(p: NutParams, mass_kg: float) -> float:
    """Height [m] of a steel block of the given mass on the square footprint."""
    return mass_kg / (p.weight_density_kgm3 * p.weight_footprint_m**2)
