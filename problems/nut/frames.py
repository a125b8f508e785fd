"""Frames and grasp geometry of the nut domain: nut in beam, the twisting and fixture hands'
TCPs, the spanner's head and handle, the weights' grasp heights.
"""

from __future__ import annotations

import numpy as np

from lgp import spatial
from lgp.chains import constant_pose
from problems import common
from problems.nut.params import NutParams
from robots.panda import FINGERTIP_BEYOND_TCP_M


# ----------------------------------------------------------------------------- frames
def T_beam_nut(p: NutParams) -> np.ndarray:
    """Pose of the nut frame in the beam frame (beam frame: bottom-face centre, x along)."""
    return spatial.translation(np.array([0.0, 0.0, p.beam_height_m + p.nut_height_m / 2]))


def tcp_in_nut(kind: str, p: NutParams):
    """inputs -> T_nut_tcp of the twisting hand.

    FN: top-down on the nut's centre, rotated by ``grasp_yaw`` about the nut axis. SP: top-down
    on the spanner handle at x = L, closing axis across the handle (nut y), so the push F lies
    along the closing axis and is resisted by the handle's geometry.
    """
    if kind == "finger_twist_nut":
        return lambda v: common.top_grasp(GRASP_RAISE_M, v.param("grasp_yaw"))
    handle = spatial.translation(np.array([p.spanner_length_m, 0.0, 0.0]))
    T = spatial.compose(handle, common.top_grasp(GRASP_RAISE_M, 0.0))
    return constant_pose(T)


GRASP_RAISE_M = 0.008
"""TCP above the centre of the nut, and of the spanner handle, for a top-down grasp [m]: the
fingertips (9.45 mm past the TCP) then stay 5 mm above the beam's top."""


def fixture_tcp_in_nut(p: NutParams, x_m=None):
    """T_nut_tcp of the fixture arm (RF): a top-down grasp across the beam, on its +x half.

    The hand grasps the beam's sides at mid-height, ``fixture_grasp_x_m`` along the beam from
    the bolt, closing across the beam's width (TCP y = -beam y, TCP z down). Why there: the
    fixture must supply the reaction of the nut wrench. For FN that is the pure moment t_z,
    which a top-down grasp turns into wrist torque (joint 7 turns about TCP z): t_z < τ7 at
    the torques FN can twist anyway. For SP the nut also receives the push F = t_z / L along
    beam y; about a grasp at x its moment is t_z (1 - x / L), so between the bolt and the
    spanner's grasp (the default x = 0.09 m = 0.36 L) the wrist carries 0.64 t_z (9.6 N·m at 15 N·m),
    and the push itself lies along the closing axis (resisted by the jaws' geometry). A
    horizontal grasp at the beam's end would carry t_z (1 + x_end / L) ≈ 2.2 t_z about the
    vertical through the 12 N·m joints 5 and 6, and at the beam's mid-height its hand would
    sink into the table. The spanner handle passes between the open fingers above the beam.

    ``x_m`` (default ``fixture_grasp_x_m``, the pre-check's nominal) is the grasp's distance from
    the bolt: the NLP chooses it (``FIXTURE_X_RANGE_M``), and the twist's chains then read the
    fixture arm's actual tool frame.
    """
    z = -(p.beam_height_m / 2 + p.nut_height_m / 2)
    x = p.fixture_grasp_x_m if x_m is None else x_m
    return spatial.compose(spatial.translation(common.vec3(x, 0.0, z, x)), common.top_grasp(0.0, 0.0))


FIXTURE_X_RANGE_M = (0.07, 0.2)
"""Range of the fixture grasp's distance from the bolt [m]: clear of the nut hand, on the beam."""


SPANNER_HEAD_M = 0.03
"""Length of the spanner's open-jaw head beyond the nut axis [m] (chosen)."""
SPANNER_JAW_WIDTH_M = 0.008
"""Width of each jaw of the spanner's open head [m] (chosen): the jaws' inner faces on the nut's flats."""
SPANNER_TAIL_M = 0.03
"""Length of the handle beyond the grasp point [m] (chosen: the finger pads fit on it)."""


SPANNER_RACK_HEIGHT_M = 0.03
"""Height of the rack under the spanner's head half [m] (chosen): the spanner rests on it with
its handle overhanging, so the fingers closing on the handle clear the table."""
WEIGHT_GRASP_MIN_HEIGHT_M = 0.0145
"""Lowest TCP height above a block's base for a top-down grasp [m]: the fingertips (9.45 mm past
the TCP) stay 5 mm above the table."""
WEIGHT_GRASP_DEPTH_M = 0.015
"""TCP below a block's top for a top-down grasp [m]: the pads (±9.25 mm about the TCP) on the
block's upper sides, the hand's face (37.4 mm behind the TCP) 22 mm above its top."""


def weight_grasp_offset_m(height_m: float) -> float:
    """Height of a weight's top-down grasp (TCP) above the block's centre [m]:
    ``WEIGHT_GRASP_DEPTH_M`` below its top, at least ``WEIGHT_GRASP_MIN_HEIGHT_M`` above its base
    (at most the top). The lifting chain's wrench is a pure vertical force, so the offset changes
    no margin."""
    return min(max(height_m - WEIGHT_GRASP_DEPTH_M, WEIGHT_GRASP_MIN_HEIGHT_M), height_m) - height_m / 2


def spanner_contact_below_tcp_m(p: NutParams) -> float:
    """Depth below the TCP [m] of the centre of the pads' contact with the spanner handle: the
    middle of their overlap, from the handle's top face (``GRASP_RAISE_M`` - thickness/2 below the
    TCP) down to the fingertips (``FINGERTIP_BEYOND_TCP_M``) or the handle's bottom face. The
    grasp joint sits there, so the push F on the handle makes a couple only over the 1.3 mm
    between it and the handle's mid-line."""
    top = GRASP_RAISE_M - p.spanner_thickness_m / 2
    bottom = min(FINGERTIP_BEYOND_TCP_M, GRASP_RAISE_M + p.spanner_thickness_m / 2)
    return (top + bottom) / 2


def spanner_total_m(p: NutParams) -> float:
    """Overall length of the spanner [m]: head, handle to the grasp point, and tail."""
    return SPANNER_HEAD_M + p.spanner_length_m + SPANNER_TAIL_M


def T_spanner_head(p: NutParams) -> np.ndarray:
    """Pose of the spanner's head frame (on the nut axis, at mid-thickness; x along the handle)
    in the spanner's frame (the centre of its bounding box, x along the handle, z up). When
    the spanner is on the nut this frame coincides with the nut frame."""
    return spatial.translation(np.array([-spanner_total_m(p) / 2 + SPANNER_HEAD_M, 0.0, 0.0]))


def patch_in_nut(p: NutParams) -> np.ndarray:
    """T_nut_patch: the beam–table patch frame at the beam's bottom-face centre, z up (into the beam)."""
    return spatial.inverse(T_beam_nut(p))
