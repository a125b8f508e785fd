"""NLP collision rows against closed-form distances, and their gradients against finite
differences."""

import casadi as ca
import numpy as np
import pytest

from lgp import spatial
from lgp.nlp.collision import sphere_box_rows, sphere_cylinder_rows
from lgp.types import Box, Cylinder

EXACT = 1e-12     # [m²]
FD_TOL = 1e-6     # finite-difference gradient agreement [m² / m]


def _box():
    return Box("b", spatial.pose_from_rotation_translation(spatial.rotation_z(0.4), np.array([0.3, -0.1, 0.2])),
               np.array([0.2, 0.1, 0.3]))


def _box_distance(box, p):
    local = box.T_world_box[:3, :3].T @ (p - box.T_world_box[:3, 3])
    return np.linalg.norm(np.maximum(np.abs(local) - box.size_m / 2, 0.0))


def _cylinder_distance(c, p):
    local = c.T_world_cylinder[:3, :3].T @ (p - c.T_world_cylinder[:3, 3])
    radial = max(np.hypot(local[0], local[1]) - c.radius_m, 0.0)
    axial = max(abs(local[2]) - c.height_m / 2, 0.0)
    return np.hypot(radial, axial)


def test_box_rows_are_squared_distance_minus_squared_radius():
    rng = np.random.default_rng(0)
    box = _box()
    centers = rng.uniform(-0.5, 0.8, (3, 40))
    radii = rng.uniform(0.01, 0.1, 40)
    rows = np.array(sphere_box_rows(ca.DM(centers), radii, box)).ravel()
    for i in range(40):
        assert abs(rows[i] - (_box_distance(box, centers[:, i]) ** 2 - radii[i] ** 2)) < EXACT


def test_cylinder_rows_are_squared_distance_minus_squared_radius():
    rng = np.random.default_rng(1)
    cyl = Cylinder("c", spatial.pose_from_rotation_translation(spatial.rotation_x(0.3), np.array([0.1, 0.2, 0.1])),
                   0.05, 0.2)
    centers = rng.uniform(-0.3, 0.5, (3, 40))
    radii = rng.uniform(0.01, 0.1, 40)
    rows = np.array(sphere_cylinder_rows(ca.DM(centers), radii, cyl)).ravel()
    for i in range(40):
        assert abs(rows[i] - (_cylinder_distance(cyl, centers[:, i]) ** 2 - radii[i] ** 2)) < 1e-10


@pytest.mark.parametrize("seed", [2, 3])
def test_box_row_gradient_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    box = _box()
    c = ca.SX.sym("c", 3)
    f = ca.Function("f", [c], [sphere_box_rows(c, np.array([0.05]), box)])
    J = ca.Function("J", [c], [ca.jacobian(f(c), c)])
    h = 1e-6
    for _ in range(10):
        p = box.T_world_box[:3, 3] + rng.uniform(-0.4, 0.4, 3)
        if _box_distance(box, p) < 1e-3:
            continue
        fd = np.array([(float(f(p + h * e)) - float(f(p - h * e))) / (2 * h) for e in np.eye(3)])
        assert np.abs(np.array(J(p)).ravel() - fd).max() < FD_TOL


def test_sphere_pair_rows_match_a_direct_double_loop():
    from lgp.nlp.collision import sphere_pair_rows

    rng = np.random.default_rng(4)
    a, b = rng.normal(size=(3, 5)), rng.normal(size=(3, 4))
    ra, rb = rng.uniform(0.01, 0.1, 5), rng.uniform(0.01, 0.1, 4)
    rows = np.array(sphere_pair_rows(ca.DM(a), ra, ca.DM(b), rb)[0]).ravel()
    expected = [np.sum((a[:, i] - b[:, j]) ** 2) - (ra[i] + rb[j]) ** 2 for j in range(4) for i in range(5)]
    assert rows.shape == (len(expected),) and np.abs(rows - expected).max() < EXACT


def test_box_rows_follow_a_symbolic_box_pose():
    """A box whose pose is an expression (a carried or placed object) gives the same rows as the
    same box at that pose given numerically."""
    rng = np.random.default_rng(5)
    box = _box()
    centers = rng.uniform(-0.5, 0.8, (3, 20))
    T = ca.SX.sym("T", 4, 4)
    f = ca.Function("f", [T], [sphere_box_rows(ca.DM(centers), np.full(20, 0.03), box, T)])
    moved = spatial.pose_from_rotation_translation(spatial.rotation_z(1.1), np.array([0.1, 0.2, -0.1]))
    numeric = Box("b2", moved, box.size_m)
    expected = np.array(sphere_box_rows(ca.DM(centers), np.full(20, 0.03), numeric)).ravel()
    assert np.abs(np.array(f(moved)).ravel() - expected).max() < EXACT


def _pinocchio_spheres(arm, q):
    """World centres (k, 3) [m], radii, and hand / base flags of ``arm``'s link spheres at ``q``,
    placed by Pinocchio (fingers at the opening their spheres were fitted at)."""
    import pinocchio as pin
    data = arm.model.createData()
    pin.forwardKinematics(arm.model, data, q)
    centres, radii, hand, base = [], [], [], []
    for link in arm.spheres:
        M = data.oMi[link.joint_id]
        centres.append(link.centers_m @ M.rotation.T + M.translation)
        radii.append(link.radii_m)
        is_hand = link.link_name == arm.hand_frame or link.link_name in arm.finger_links
        hand += [is_hand] * len(link.radii_m)
        base += [link.joint_id <= 1] * len(link.radii_m)
    return np.vstack(centres), np.concatenate(radii), np.array(hand), np.array(base)


@pytest.mark.parametrize("touch", [frozenset(), frozenset({("arm1", "bottle")}),
                                   frozenset({("arm1", "bottle"), ("arm0", "bottle")})])
def test_arm_arm_rows_leave_out_hands_only_where_both_arms_share_an_object(touch):
    """Reference: every sphere pair of the two arms placed by Pinocchio, d² − (r1 + r2 + c)² in
    numpy, base spheres left out, hand against hand left out only when both arms touch a common
    object (here: both declared on the bottle; arm1 alone on it, e.g. a fixture while arm0
    moves, keeps them)."""
    from lgp.nlp import keyframes
    from lgp.nlp.collision import World, collision_rows
    from problems import bottle
    problem = bottle.problem(arms=2)
    arm0, arm1 = problem.arms
    functions = {arm.name: keyframes.ArmFunctions(arm) for arm in problem.arms}
    rng = np.random.default_rng(4)
    clearance = 0.005
    for _ in range(3):
        q = {arm.name: rng.uniform(arm.model.lowerPositionLimit, arm.model.upperPositionLimit) for arm in (arm0, arm1)}
        opening = {arm.name: arm.finger_geometry_opening_m for arm in (arm0, arm1)}
        world = World(q, opening, dict(problem.objects), {}, touch)
        rows = {block.name: block.rows for block in collision_rows(problem, functions, world, ("arm0",), clearance)}
        got = np.sort(np.array(ca.DM(rows["arm0 clear of arm1"])).ravel())
        a, ra, ha, ba = _pinocchio_spheres(arm0, q["arm0"])
        b, rb, hb, bb = _pinocchio_spheres(arm1, q["arm1"])
        d2 = np.sum((a[:, None, :] - b[None, :, :]) ** 2, axis=2) - (ra[:, None] + rb[None, :] + clearance) ** 2
        keep = ~ba[:, None] & ~bb[None, :]
        if len(touch) == 2:
            keep &= ~(ha[:, None] & hb[None, :])
        expected = np.sort(d2[keep])
        assert got.shape == expected.shape
        np.testing.assert_allclose(got, expected, atol=1e-9)


def test_row_blocks_convert_to_each_pairs_gap_in_metres():
    """Reference: the spheres placed by Pinocchio, the gap d − (r1 + r2 + c) of every arm-arm
    pair, d_box − (r + c) of every sphere against each box, and height − (r + c) above the
    support, in numpy; ``RowBlock.clearance_m`` must give the same numbers (the dense path walk
    advances by them). Planted fault caught: √row read as the gap (radii ignored)."""
    from lgp.nlp import keyframes
    from lgp.nlp.collision import World, collision_rows
    from problems import bottle
    problem = bottle.problem(arms=2)
    arm0, arm1 = problem.arms
    functions = {arm.name: keyframes.ArmFunctions(arm) for arm in problem.arms}
    support = next(b for b in problem.boxes if b.name == problem.support)
    top_z = support.T_world_box[2, 3] + support.size_m[2] / 2
    rng = np.random.default_rng(6)
    clearance = 0.005
    checked = set()
    for _ in range(3):
        q = {arm.name: rng.uniform(arm.model.lowerPositionLimit, arm.model.upperPositionLimit) for arm in (arm0, arm1)}
        opening = {arm.name: arm.finger_geometry_opening_m for arm in (arm0, arm1)}
        world = World(q, opening, dict(problem.objects), {}, frozenset())
        gaps = {block.name: np.array(ca.DM(block.clearance_m())).ravel()
                for block in collision_rows(problem, functions, world, ("arm0",), clearance)}
        a, ra, _, ba = _pinocchio_spheres(arm0, q["arm0"])
        b, rb, _, bb = _pinocchio_spheres(arm1, q["arm1"])
        pair = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2) - (ra[:, None] + rb[None, :] + clearance)
        expected = {"arm0 clear of arm1": pair[~ba[:, None] & ~bb[None, :]]}
        expected.update({f"arm0 clear of {box.name}": np.array([_box_distance(box, p) for p in a]) - (ra + clearance)
                         for box in problem.boxes if box.name != problem.support})
        table = functions["arm0"].sphere_table_mask
        expected[f"arm0 spheres above {support.name}"] = a[table, 2] - (top_z + ra[table] + clearance)
        for name, values in expected.items():
            assert gaps[name].shape == values.shape, name
            np.testing.assert_allclose(np.sort(gaps[name]), np.sort(values), atol=1e-9, err_msg=name)
            checked.add(name)
    assert len(checked) >= 3


@pytest.mark.parametrize("holder", ["arm1", "arm0"])
def test_hands_collide_with_other_arms_loads_in_the_middle_of_a_move(holder):
    """The tool placed (through the holder's grasp) 6 cm behind the other arm's TCP, inside its
    hand (Pinocchio places both hands): at a keyframe that hand-load pair is left to the mesh verification (no negative
    row names it), in the middle of a move (``hands_clear_loads``) its rows must go negative.
    Both ways round: arm0's hand against a tool arm1 holds, arm0 carrying a tool into arm1's
    hand."""
    from lgp import spatial
    from lgp.nlp import keyframes
    from lgp.nlp.collision import World, collision_rows
    from problems import bottle
    problem = bottle.problem(arms=2)
    functions = {arm.name: keyframes.ArmFunctions(arm) for arm in problem.arms}
    q = {arm.name: np.asarray(arm.q_home, dtype=float) for arm in problem.arms}
    opening = {arm.name: arm.finger_geometry_opening_m for arm in problem.arms}
    other = "arm0" if holder == "arm1" else "arm1"
    T_world_holder = np.array(functions[holder].tcp(q[holder]))
    T_world_hand = np.array(functions[other].tcp(q[other])) @ spatial.translation(np.array([0.0, 0.0, -0.06]))
    T_holder_tool = spatial.compose(spatial.inverse(T_world_holder), T_world_hand)
    poses = {obj: T for obj, T in problem.objects.items() if obj != "tool"}
    world = World(q, opening, poses, {"tool": (holder, ca.DM(T_holder_tool))}, frozenset())
    name = "arm0 clear of tool" if holder == "arm1" else "tool held by arm0 clear of arm1"

    def smallest(w):
        blocks = [b for b in collision_rows(problem, functions, w, ("arm0",), 0.0) if b.name.startswith(name)]
        return min(float(np.min(np.array(ca.DM(b.rows)))) for b in blocks)

    assert smallest(world) >= 0.0
    assert smallest(world.at(hands_clear_loads=True)) < -1e-3


def test_held_load_rows_convert_to_their_pairs_gap_in_metres():
    """Reference: the tool's covering spheres carried at arm0's TCP, arm1's spheres placed by
    Pinocchio (base and hand left out at a keyframe), every pair's gap d − (r1 + r2 + c) in
    numpy; the block "tool held by arm0 clear of arm1" must convert to the same gaps. Planted
    fault caught: the held rows' radius sums dropped (√row read as the gap)."""
    from lgp import geometry
    from lgp.nlp import keyframes
    from lgp.nlp.collision import World, collision_rows
    from problems import bottle
    problem = bottle.problem(arms=2)
    arm0, arm1 = problem.arms
    functions = {arm.name: keyframes.ArmFunctions(arm) for arm in problem.arms}
    q = {arm.name: np.asarray(arm.q_home, dtype=float) for arm in problem.arms}
    opening = {arm.name: arm.finger_geometry_opening_m for arm in problem.arms}
    T_tcp_tool = spatial.translation(np.array([0.0, 0.0, 0.1]))
    poses = {obj: T for obj, T in problem.objects.items() if obj != "tool"}
    clearance = 0.005
    world = World(q, opening, poses, {"tool": ("arm0", ca.DM(T_tcp_tool))}, frozenset())
    block = next(b for b in collision_rows(problem, functions, world, ("arm0",), clearance)
                 if b.name == "tool held by arm0 clear of arm1")
    got = np.sort(np.array(ca.DM(block.clearance_m())).ravel())
    local, radii = geometry.object_spheres(problem.object_shapes["tool"])
    T_world_tool = np.array(functions["arm0"].tcp(q["arm0"])) @ T_tcp_tool
    tool = local @ T_world_tool[:3, :3].T + T_world_tool[:3, 3]
    b, rb, hand, base = _pinocchio_spheres(arm1, q["arm1"])
    keep = ~hand & ~base
    gap = np.linalg.norm(tool[:, None, :] - b[None, keep, :], axis=2) - (radii[:, None] + clearance + rb[None, keep])
    assert got.shape == (gap.size,)
    np.testing.assert_allclose(got, np.sort(gap.ravel()), atol=1e-9)
