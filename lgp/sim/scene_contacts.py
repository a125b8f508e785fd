"""The friction pairs of a plan scene's hands and pusher tool with its objects and twisted part.

Explicit friction pairs (:func:`lgp.sim.contact.add_friction_pair`) between each arm's finger
pads and every object geom (``finger_mu``, patch radius ``pad_radius``, condim 6), between
the hand's palm face and a cap (``palm_mu``, ``palm_radius``), and a central patch contact
between the tip of the object ``tool`` and the cap (``tool_mu``, ``tool_radius``); every
other contact uses MuJoCo's default friction rule.
"""

from __future__ import annotations

from lgp.sim.contact import add_friction_pair, add_patch_contact
from lgp.sim.hinged_part import CAP_SHAPE
from lgp.sim.panda_mjcf import FINGER_PAD_COLLISION

TOOL = "tool"
"""Name of the pusher tool object whose base face (its tip) may push on the cap."""


def add_tool_tips(spec, objects_spec, parts, physical, physics) -> dict:
    """A pusher tool's tip on the cap: one central patch contact at the tool's base face
    (``tool_mu``, ``tool_radius``), present when the object ``tool`` and a cap exist."""
    caps = [p for p, _ in parts if p.endswith(f"/{CAP_SHAPE}")]
    if not caps or TOOL not in objects_spec or "tool_mu" not in physical or "tool_radius" not in physical:
        return {}
    body = objects_spec[TOOL][0]
    contact = add_patch_contact(spec, body, caps[0], float(physical["tool_mu"]), float(physical["tool_radius"]),
                                [0.0, 0.0, 0.0], physics)
    return {TOOL: contact}


def pad_geom(arm: str, side: str) -> str:
    """Name of an arm's rubber fingertip geom (``side`` "left" or "right")."""
    return f"{arm}/panda_{side}finger/collision{FINGER_PAD_COLLISION}"


def palm_geom(arm: str) -> str:
    """Name of an arm's hand collision mesh (its outer face between the fingers is the palm)."""
    return f"{arm}/panda_hand/collision0"


def add_hand_pairs(spec, problem, objects_spec, part_geoms, physical, finger_mu, pad_radius, physics) -> None:
    """Finger pads with every object geom and the twisted part (finger_mu, pad patch); the palm
    with a cap."""
    targets = [g for (_, geoms, _, _, _) in objects_spec.values() for g in geoms] + list(part_geoms)
    caps = [p for p in part_geoms if p.endswith(f"/{CAP_SHAPE}")]
    for arm in problem.arms:
        for side in ("left", "right"):
            for target in targets:
                add_friction_pair(spec, pad_geom(arm.name, side), target, finger_mu, physics, radius_m=pad_radius)
        if caps and "palm_mu" in physical and "palm_radius" in physical:
            add_friction_pair(spec, palm_geom(arm.name), caps[0], float(physical["palm_mu"]), physics,
                              radius_m=float(physical["palm_radius"]))
