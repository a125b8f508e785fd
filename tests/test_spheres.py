"""Collision spheres: coverage of every link's collision geometry, and placement under FK.

Checked independently of the fitting code: meshes are re-read with trimesh, boxes are rebuilt
from their half sides, and world poses come from Pinocchio.
"""

import itertools
import re

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
import trimesh

from lgp.kinematics import ArmKinematics
from robots.cell import ARM_BASE_POSES
from robots.panda import load_panda
from robots.spheres import fit_arm_spheres

COVERAGE_SLACK_M = 5e-3  # a vertex or surface point may lie at most this far outside the spheres
CENTER_TOL_M = 1e-9  # sphere centres from CasADi FK vs Pinocchio


@pytest.fixture(scope="module")
def panda():
    model, geometry = load_panda(ARM_BASE_POSES[1])
    return model, geometry, fit_arm_spheres(model, geometry)


def _object_points(obj, surface_samples: int, rng_seed: int) -> np.ndarray:
    """Vertices (and seeded surface samples) of one collision object in its own mesh frame."""
    if type(obj.geometry).__name__ == "Box":
        half = np.asarray(obj.geometry.halfSide)
        mesh = trimesh.convex.convex_hull(np.array(list(itertools.product((-1.0, 1.0), repeat=3))) * half)
    else:
        mesh = trimesh.load(obj.meshPath, force="mesh")
        mesh.apply_scale(np.asarray(obj.meshScale))
    points = np.asarray(mesh.vertices)
    if surface_samples:
        samples, _ = trimesh.sample.sample_surface(mesh, surface_samples, seed=rng_seed)
        points = np.vstack([points, samples])
    return points


def _apply(placement: pin.SE3, points: np.ndarray) -> np.ndarray:
    return points @ placement.rotation.T + placement.translation


@pytest.mark.parametrize("surface_samples", [0, 3000])
def test_every_collision_point_is_inside_its_link_spheres(panda, surface_samples):
    """World-frame check at seeded configurations: meshes via Pinocchio oMg, spheres via oMi."""
    model, geometry, spheres = panda
    by_link = {s.link_name: s for s in spheres}
    data, geometry_data = model.createData(), geometry.createData()
    rng = np.random.default_rng(3)
    local_points = [_object_points(obj, surface_samples, rng_seed=i)
                    for i, obj in enumerate(geometry.geometryObjects)]
    for _ in range(3):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, geometry, geometry_data)
        for index, obj in enumerate(geometry.geometryObjects):
            link = re.sub(r"_\d+$", "", obj.name)
            assert link in by_link, f"no spheres for {link}"
            link_spheres = by_link[link]
            points_world = _apply(geometry_data.oMg[index], local_points[index])
            centers_world = _apply(data.oMi[link_spheres.joint_id], link_spheres.centers_m)
            distance = np.linalg.norm(points_world[:, None] - centers_world[None], axis=2)
            worst = (distance - link_spheres.radii_m).min(axis=1).max()
            assert worst <= COVERAGE_SLACK_M, (obj.name, worst)


def test_sphere_counts_and_determinism():
    model, geometry = load_panda()
    spheres = fit_arm_spheres(model, geometry)
    assert sum(len(s.radii_m) for s in spheres) <= 52   # 16 on the hand: the fine model a hand near a tall weight needs
    for s in spheres:
        assert s.centers_m.shape == (len(s.radii_m), 3)
        assert np.all(s.radii_m > 0)
        assert 2 <= len(s.radii_m) <= 16
    again = fit_arm_spheres(model, geometry)
    for a, b in zip(spheres, again, strict=True):
        np.testing.assert_array_equal(a.centers_m, b.centers_m)  # deterministic


def test_sphere_centres_follow_forward_kinematics(panda):
    model, _, spheres = panda
    kin = ArmKinematics(model)
    poses = kin.joint_pose_exprs()
    centers_world = ca.vertcat(*[
        ca.reshape(ca.mtimes(poses[s.joint_id][:3, :3], ca.DM(s.centers_m.T))
                   + ca.repmat(poses[s.joint_id][:3, 3], 1, len(s.radii_m)), -1, 1)
        for s in spheres])
    f = ca.Function("centers", [kin.q], [centers_world])
    data = model.createData()
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        pin.forwardKinematics(model, data, q)
        expected = np.concatenate([_apply(data.oMi[s.joint_id], s.centers_m).ravel() for s in spheres])
        got = np.asarray(f(q)).ravel()
        # ca.reshape is column-major: columns are spheres, so the (3, k) block flattens per sphere
        np.testing.assert_allclose(got, expected, atol=CENTER_TOL_M)
