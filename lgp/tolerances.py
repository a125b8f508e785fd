"""Tolerances: what a plan's checks accept, in one record with units.

The verification (:mod:`lgp.verify`: Pinocchio poses, chain margins; :mod:`lgp.verify_motion`:
the dense mesh walk and the grasp pads), the MuJoCo replay's judgement
(:class:`lgp.sim.replay_report.ReplayLimits` takes its defaults from here) and the tests read
the same values from :data:`TOLERANCES`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerances:
    """Acceptance thresholds of the plan checks (units in the names)."""

    pose_position_m: float = 1e-5
    """Largest gripper or object position error a keyframe may have (Pinocchio vs the NLP) [m]."""
    pose_axis: float = 1e-5
    """Largest error of a rotation-matrix entry of such a pose [-]."""
    margin: float = 1e-6
    """Chain margins down to -margin count as stable (IPOPT's constraint tolerance) [-]."""
    penetration_m: float = 1e-3
    """Depth beyond which an undeclared pair of bodies counts as colliding (coal's EPA noise at
    resting contacts is far smaller) [m]."""
    declared_penetration_m: float = 2e-3
    """Depth a declared contact may reach (pads closed on an object, a bottle on its support) [m]."""
    grasp_gap_m: float = 1e-3
    """Largest gap or depth between a closed finger pad and the object it grasps [m]."""
    slip_m: float = 0.002
    """Replay: largest slip of a fixtured object or of a grasped one relative to the hand [m]."""
    slip_rad: float = math.radians(2.0)
    """Replay: largest such slip in rotation [rad]."""
    turn_fraction: float = 0.8
    """Replay: share of the commanded cap or nut turn (and of a final lift) a step must reach [-]."""
    contact_force_n: float = 1.0
    """Replay: normal force above which an undeclared contact counts as a collision [N]."""


TOLERANCES = Tolerances()
"""The tolerances every check uses."""
