"""The two bounds conservative advancement rests on (``lgp.nlp.paths``, ``lgp.verify_motion``):
the travel bound covers how far any mesh point really moves (reference: Pinocchio's placement of
every collision mesh vertex), and a measured scene's slack never exceeds the exact distance of a
pair beyond its threshold (reference: coal's distance of every pair, none culled)."""

import coal
import numpy as np
import pinocchio as pin

from lgp.nlp.paths import REACH_EXTRA_M, reach_bounds_m, travel_bound_m
from lgp.tolerances import TOLERANCES
from lgp.verify_collisions import coal_transform
from lgp.verify_motion import _Body, _measure
from problems import bottle


def _vertices_world(arm, data, gdata, q, load_m):
    """Every collision mesh vertex of ``arm`` at ``q`` and points ``load_m`` [m] around the TCP
    (a carried object), world frame (n, 3)."""
    pin.forwardKinematics(arm.model, data, q)
    pin.updateFramePlacements(arm.model, data)
    pin.updateGeometryPlacements(arm.model, data, arm.geometry, gdata)
    points = []
    for k, obj in enumerate(arm.geometry.geometryObjects):
        shape = obj.geometry
        if hasattr(shape, "vertices"):
            local = np.asarray(shape.vertices(), dtype=float)
            M = gdata.oMg[k]
            points.append(local @ M.rotation.T + M.translation)
    tcp = data.oMf[arm.model.getFrameId(arm.tcp_frame)]
    offsets = load_m * np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    points.append(offsets @ tcp.rotation.T + tcp.translation)
    return np.concatenate(points)


def test_the_travel_bound_covers_every_mesh_point():
    # straight joint-space segments between random configurations, cut into 40 pieces: the
    # largest displacement of any mesh vertex (or of a load point 0.25 m from the TCP) between
    # the ends of a piece never exceeds the travel bound of that piece. Planted fault: the
    # bound without the load allowance (REACH_EXTRA_M) is exceeded by the load points.
    arm = bottle.problem(arms=1).arm("arm0")
    data, gdata = arm.model.createData(), pin.GeometryData(arm.geometry)
    reach = reach_bounds_m(arm)
    rng = np.random.default_rng(4)
    lo, hi = arm.model.lowerPositionLimit, arm.model.upperPositionLimit
    tightest, without_extra = 0.0, 0.0
    for _ in range(30):
        a, b = rng.uniform(lo, hi), rng.uniform(lo, hi)
        samples = np.linspace(a, b, 41)
        travel = travel_bound_m(samples, reach)
        points = [_vertices_world(arm, data, gdata, q, 0.25) for q in samples]
        for k in range(40):
            moved = float(np.max(np.linalg.norm(points[k + 1] - points[k], axis=1)))
            step = travel[k + 1] - travel[k]
            assert moved <= step + 1e-12
            tightest = max(tightest, moved / step)
            without_extra = max(without_extra, moved / (np.abs(samples[k + 1] - samples[k]) @ (reach - REACH_EXTRA_M)))
    assert tightest < 1.0 < without_extra


def _box(name, owner, group, size, xyz):
    shape = coal.Box(*size)
    T = np.eye(4)
    T[:3, 3] = xyz
    return (_Body(name, owner, group, shape, None, float(np.linalg.norm(np.array(size) / 2)), np.zeros(3)), T)


def _exact(bodies, i, j):
    (a, Ta), (b, Tb) = bodies[i], bodies[j]
    return float(coal.distance(a.shape, coal_transform(Ta), b.shape, coal_transform(Tb), coal.DistanceRequest(),
                               coal.DistanceResult()))


def test_a_scenes_slack_never_exceeds_a_pairs_distance_beyond_its_threshold():
    # a moving arm link and hand carrying a box, another arm's link standing still, a static
    # table and a free object, at random offsets: the slack _measure returns is at most every
    # counted pair's exact distance beyond its threshold (the clearance; for a pair of two
    # moving bodies half of it), and equals the smallest one when no pair is culled. Planted
    # faults caught: the clearance left out of the slack; two moving bodies credited in full.
    rng = np.random.default_rng(5)
    clearance = 0.005
    equal = 0
    for _ in range(200):
        off = rng.uniform(-0.03, 0.03, (5, 3))
        bodies = [
            _box("arm0:link5", "arm0", "arm", (0.06, 0.06, 0.1), np.array([0.0, 0.0, 0.4]) + off[0]),
            _box("arm0:hand", "arm0", "hand", (0.05, 0.1, 0.04), np.array([0.0, 0.0, 0.3]) + off[1]),
            _box("tool/shaft", "tool", "object", (0.02, 0.02, 0.12), np.array([0.0, 0.0, 0.22])),
            _box("arm1:link5", "arm1", "arm", (0.06, 0.06, 0.1), np.array([0.1, 0.0, 0.35]) + off[2]),
            _box("bottle/body", "bottle", "object", (0.08, 0.08, 0.16), np.array([0.0, 0.12, 0.2]) + off[3]),
            _box("table", "table", "static", (1.0, 1.0, 0.05), np.array([0.0, 0.0, 0.1]) + off[4] * [0, 0, 1]),
        ]
        held_by = {"tool": "arm0"}
        out = {"penetrations": [], "near": [], "pairs": 0}
        _, slack = _measure(bodies, "test", frozenset(), held_by, clearance, coal.DistanceRequest(), out, "none",
                            frozenset({"arm0", "tool"}), False)
        # counted pairs: a moving body with any other owner, except the hand with its own load
        beyond = []
        for i in range(len(bodies)):
            for j in range(i + 1, len(bodies)):
                movers = sum(bodies[k][0].owner in ("arm0", "tool") for k in (i, j))
                if movers == 0 or {bodies[i][0].name, bodies[j][0].name} == {"arm0:hand", "tool/shaft"}:
                    continue
                if bodies[i][0].owner == bodies[j][0].owner:
                    continue
                d = _exact(bodies, i, j)
                groups = {bodies[i][0].group, bodies[j][0].group}
                resting = groups <= {"object", "static"} and "tool" not in (bodies[i][0].owner, bodies[j][0].owner)
                threshold = -TOLERANCES.penetration_m if resting else clearance
                beyond.append((d - threshold) * (0.5 if movers == 2 else 1.0))
        assert slack <= min(beyond) + 1e-9
        equal += abs(slack - min(beyond)) < 1e-9
    assert equal > 20   # where nothing is culled, the slack is exact
