"""A single patch contact in MuJoCo against the ellipsoidal limit surface (lgp.sim.contact).

A 0.3 kg cylinder (r = 0.04 m) stands on the table through one central patch contact (μ = 0.5)
and is pressed down by 20 N. A slowly ramped torque about z (or a horizontal force through the
contact point) is applied until it moves; the load at which it moves is compared with the
limit surface's ``0.6 r μ N`` (or ``μ N``). Planted faults show the check fails when the
contact is modelled wrongly: MuJoCo's own cylinder-on-box contact (rim contacts), a soft
default ``solref`` (the foot sinks and the rim touches), and no noslip iterations (creep).
"""

from dataclasses import dataclass

import mujoco
import numpy as np
import pytest

from lgp.mechanics.limit_surface import K_OVER_RADIUS
from lgp.sim.contact import DEFAULT_PHYSICS, DEFAULT_PROTRUSION_M, PhysicsOptions, add_patch_contact, patch_friction
from lgp.sim.panda_mjcf import TABLE_GEOM, TableSpec, add_table

RADIUS_M, HEIGHT_M, MASS_KG, MU, PRESS_N = 0.04, 0.10, 0.3, 0.5, 20.0
TORSION_REL_TOL = 0.15          # [-] slip torque vs 0.6 r μ N
SLIDING_REL_TOL = 0.10          # [-] slip force vs μ N
SLIP_ANGLE_RAD = 1e-3           # rotation that counts as slipping
SLIP_DISTANCE_M = 1e-4          # displacement that counts as slipping
TORQUE_RATE_NM_S = 0.2          # torque ramp [N·m/s] (limit 0.275 N·m reached after 1.4 s)
FORCE_RATE_N_S = 5.0            # force ramp [N/s] (limit 11.5 N reached after 2.3 s)
PRESS_RAMP_S, SETTLE_S = 0.2, 0.3


@dataclass(frozen=True)
class SlipResult:
    load_at_slip: float          # [N·m] or [N]
    limit: float                 # [N·m] or [N] of the model
    steps: int

    @property
    def ratio(self) -> float:
        return self.load_at_slip / self.limit


def _cylinder_world(contact: str, physics: PhysicsOptions) -> mujoco.MjModel:
    """``contact``: 'patch' (one central foot, the model under test) or 'rim' (MuJoCo's own)."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    physics.apply(spec)
    add_table(spec, physics, TableSpec(mu=MU))
    lift = DEFAULT_PROTRUSION_M if contact == "patch" else 0.0
    body = spec.worldbody.add_body(name="cylinder", pos=[0.0, 0.0, HEIGHT_M / 2.0 + lift])
    body.add_freejoint()
    geom = body.add_geom(name="cylinder", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                         size=[RADIUS_M, HEIGHT_M / 2.0, 0.0], mass=MASS_KG)
    physics.stiffen(geom)
    if contact == "patch":
        add_patch_contact(spec, body, TABLE_GEOM, MU, RADIUS_M, [0.0, 0.0, -HEIGHT_M / 2.0], physics)
    else:
        geom.friction = patch_friction(MU, RADIUS_M)[[0, 2, 3]].tolist()
    return spec.compile()


def _yaw(quat: np.ndarray) -> float:
    return 2.0 * np.arctan2(quat[3], quat[0])


def ramp_until_slip(contact: str, load: str, physics: PhysicsOptions = DEFAULT_PHYSICS) -> SlipResult:
    """Press, settle, then ramp a torque about z ('torsion') or a force along x through the
    contact point ('sliding') until the cylinder moves; stops at 3x the limit."""
    m = _cylinder_world(contact, physics)
    d = mujoco.MjData(m)
    body = m.body("cylinder").id
    normal_n = PRESS_N + MASS_KG * -m.opt.gravity[2]
    limit = K_OVER_RADIUS * RADIUS_M * MU * normal_n if load == "torsion" else MU * normal_n
    rate = TORQUE_RATE_NM_S if load == "torsion" else FORCE_RATE_N_S
    while d.time < SETTLE_S:
        d.xfrc_applied[body, 2] = -PRESS_N * min(1.0, d.time / PRESS_RAMP_S)
        mujoco.mj_step(m, d)
    start_xy, start_yaw, t0 = d.qpos[:2].copy(), _yaw(d.qpos[3:7]), d.time
    lever_m = np.array([0.0, 0.0, -HEIGHT_M / 2.0 - (DEFAULT_PROTRUSION_M if contact == "patch" else 0.0)])
    steps = 0
    while True:
        value = rate * (d.time - t0)
        if load == "torsion":
            d.xfrc_applied[body, 5] = value
        else:
            force = np.array([value, 0.0, 0.0])
            d.xfrc_applied[body, 0] = value
            d.xfrc_applied[body, 3:6] = np.cross(lever_m, force)  # the force acts at the contact point
        mujoco.mj_step(m, d)
        steps += 1
        moved = (abs(_yaw(d.qpos[3:7]) - start_yaw) > SLIP_ANGLE_RAD if load == "torsion"
                 else np.linalg.norm(d.qpos[:2] - start_xy) > SLIP_DISTANCE_M)
        if moved or value > 3.0 * limit:
            return SlipResult(value, limit, steps)


def test_patch_friction_maps_radius_to_torsion():
    np.testing.assert_allclose(patch_friction(0.5, 0.04), [0.5, 0.5, 0.012, 0.04, 0.04])


def test_patch_contact_slips_in_torsion_at_the_ellipsoid_limit(record_property):
    result = ramp_until_slip("patch", "torsion")
    record_property("torsion_ratio", float(result.ratio))
    assert result.ratio == pytest.approx(1.0, rel=TORSION_REL_TOL)


def test_patch_contact_slides_at_mu_n(record_property):
    result = ramp_until_slip("patch", "sliding")
    record_property("sliding_ratio", float(result.ratio))
    assert result.ratio == pytest.approx(1.0, rel=SLIDING_REL_TOL)


@pytest.mark.parametrize("fault, contact, physics", [
    ("rim contacts", "rim", PhysicsOptions()),
    ("soft default solref", "patch", PhysicsOptions(solref=(0.02, 1.0))),
    ("no noslip", "patch", PhysicsOptions(noslip_iterations=0)),
    ("pyramidal cones", "patch", PhysicsOptions(elliptic_cones=False)),
])
def test_planted_faults_fail_the_torsion_check(fault, contact, physics, record_property):
    result = ramp_until_slip(contact, "torsion", physics)
    record_property("torsion_ratio", float(result.ratio))
    assert abs(result.ratio - 1.0) > TORSION_REL_TOL, fault
