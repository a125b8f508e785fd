"""The nut-twisting domain (paper Sec. III-B.2, Fig. 4): twist a nut on a bolt held by a beam.

Task wrench ``(0, 0, 0, 0, 0, t_z)`` in the nut frame (origin at the nut's centre, z up, x along
the beam). Twists: FN (the hand grasps the nut top-down and exerts the pure moment t_z), SP (the
hand holds a spanner fitted on the nut and pushes its handle sideways with F = t_z / L_spanner).
Fixtures: RF (a second arm grasps the beam top-down, between the bolt and the spanner's grasp),
WF (a weight block placed on the beam presses it onto the table; the beam–table patch is a
four-corner friction cone). Picking a weight is forceful too: the grasp must hold the block's
weight, so heavy blocks are brittle.

Frames (all z up unless stated): beam frame at the centre of the beam's bottom face, x along
the beam; nut frame at the nut's centre, ``beam_height + nut_height/2`` above it. The spanner
handle points along the beam's +x (so the hand's push F is along the beam's y); a weight sits
on the beam's -x half (clear of the spanner), at signed position ``weight_position_m`` along x.

>>> from problems import nut
>>> p = nut.problem(arms=2, nut_torque_nm=15.0)     # doctest: +SKIP

The package: ``params`` (NutParams, ranges, sizes), ``frames`` (nut, hands, spanner, weights),
``chains`` (the forceful chains and the values they read), ``scene`` (beam, rack, weights,
footprints), ``keyframes`` (each action's kinematic constraints) and ``domain`` (symbolic
actions, semantics, the ``problem`` factory).
"""

from problems.nut.chains import (
    PERTURBATION_KINDS,
    fixture_chain,
    physical_values,
    twist_chain,
    weight_pick_chain,
    wrist_joint,
)
from problems.nut.domain import (
    problem,
)
from problems.nut.frames import (
    FIXTURE_X_RANGE_M,
    GRASP_RAISE_M,
    SPANNER_HEAD_M,
    SPANNER_JAW_WIDTH_M,
    SPANNER_RACK_HEIGHT_M,
    SPANNER_TAIL_M,
    WEIGHT_GRASP_DEPTH_M,
    WEIGHT_GRASP_MIN_HEIGHT_M,
    T_beam_nut,
    T_spanner_head,
    fixture_tcp_in_nut,
    patch_in_nut,
    spanner_contact_below_tcp_m,
    spanner_total_m,
    tcp_in_nut,
    weight_grasp_offset_m,
)
from problems.nut.params import (
    MAX_DENSITY_KGM3,
    MAX_FORCE_N,
    MAX_LENGTH_M,
    MAX_MASS_KG,
    MAX_MU,
    MAX_TORQUE_NM,
    POSITIVE,
    TAG_ORDER,
    TALL_BLOCK_M,
    TWISTS,
    G,
    NutParams,
    field_range,
    weight_height_m,
    weight_name,
    weight_position_bounds,
)
from problems.nut.scene import (
    SIZE_FIELDS,
)

__all__ = [
    "FIXTURE_X_RANGE_M", "G", "GRASP_RAISE_M", "MAX_DENSITY_KGM3", "MAX_FORCE_N", "MAX_LENGTH_M",
    "MAX_MASS_KG", "MAX_MU", "MAX_TORQUE_NM", "NutParams", "PERTURBATION_KINDS", "POSITIVE", "SIZE_FIELDS",
    "SPANNER_HEAD_M", "SPANNER_JAW_WIDTH_M", "SPANNER_RACK_HEIGHT_M", "SPANNER_TAIL_M", "TAG_ORDER",
    "TALL_BLOCK_M", "TWISTS", "T_beam_nut", "T_spanner_head", "WEIGHT_GRASP_DEPTH_M",
    "WEIGHT_GRASP_MIN_HEIGHT_M", "field_range", "fixture_chain", "fixture_tcp_in_nut", "patch_in_nut",
    "physical_values", "problem", "spanner_contact_below_tcp_m", "spanner_total_m", "tcp_in_nut",
    "twist_chain", "weight_grasp_offset_m", "weight_height_m", "weight_name", "weight_pick_chain",
    "weight_position_bounds", "wrist_joint",
]
