"""Two-pad grasp: an independent LP and a dense split grid, closed-form capacities, the lumped
model, CasADi = numpy (margin and split rows, IPOPT over the split), bad input."""

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import linprog

from lgp import spatial
from lgp.errors import ProblemError
from lgp.mechanics import limit_surface as ls
from lgp.mechanics import two_pad as tp

MU, RADIUS, GRIP = 0.5, 0.0085, 50.0
CAP_D, NUT_D = 0.05, 0.024  # [m] pad distance on the bottle cap and on the nut
K = ls.K_OVER_RADIUS * RADIUS
SIGN_BAND = 0.02  # |margin| below this is not compared with the LP (inner polytope: capacity within 0.7 %)
GRID_TOL = 1e-4   # closed-form split optimum vs the dense grid, in lhs units
REL = 1e-9
N_DIRECTIONS = 800


def wrench(fx=0.0, fy=0.0, fz=0.0, mx=0.0, my=0.0, mz=0.0):
    return np.array([fx, fy, fz, mx, my, mz])


def margin(w, d=CAP_D, grip=GRIP):
    return float(tp.two_pad_margin(w, MU, RADIUS, grip, d))


def random_wrenches(seed, n=200):
    """Loads spread around the boundary; a quarter with components zeroed (faces, edges)."""
    rng = np.random.default_rng(seed)
    d = rng.choice([CAP_D, NUT_D], size=n)
    scale = np.stack([MU * GRIP * np.ones(n), MU * GRIP * np.ones(n), 1.2 * GRIP * np.ones(n),
                      0.5 * MU * GRIP * d, 0.5 * MU * GRIP * d, K * MU * GRIP * np.ones(n)], axis=-1)
    w = rng.uniform(-1.0, 1.0, (n, 6)) * scale * rng.uniform(0.3, 2.0, (n, 1))
    w[: n // 4] *= rng.integers(0, 2, (n // 4, 6))
    return w, d


def equilibrium_matrix(d):
    """6x8 map from the pads' [t1x, t1y, m1, N1, t2x, t2y, m2, N2] to the grasp wrench, built from
    the pad positions (z = -d/2 pressing +z, z = +d/2 pressing -z) with cross products."""
    cols = []
    for z, normal in ((-d / 2, 1.0), (d / 2, -1.0)):
        p, n = np.array([0.0, 0.0, z]), np.array([0.0, 0.0, normal])
        for force in (np.eye(3)[0], np.eye(3)[1]):
            cols.append(np.concatenate([force, np.cross(p, force)]))
        cols.append(np.concatenate([np.zeros(3), n]))
        cols.append(np.concatenate([n, np.cross(p, n)]))
    return np.array(cols).T


def sphere_directions(n):
    """Fibonacci directions and their covering radius [rad] (estimated, with a 1.25 safety factor)."""
    i = np.arange(n) + 0.5
    z, phi = 1.0 - 2.0 * i / n, np.pi * (1.0 + 5**0.5) * i
    dirs = np.stack([np.sqrt(1 - z**2) * np.cos(phi), np.sqrt(1 - z**2) * np.sin(phi), z], axis=-1)
    probe = np.random.default_rng(7).normal(size=(20000, 3))
    probe /= np.linalg.norm(probe, axis=1, keepdims=True)
    return dirs, 1.25 * float(np.arccos(np.clip((probe @ dirs.T).max(axis=1), -1, 1)).max())


def lp_feasible(w, d, capacity_scale, dirs):
    """Some pad loads with the grip N_1 + N_2 = 2N and each (t_x, t_y, m/k) inside the polytope
    ``n·x <= capacity_scale μ N_i`` reproduce w."""
    a_eq = np.vstack([equilibrium_matrix(d), [0, 0, 0, 1, 0, 0, 0, 1]])
    b_eq = np.concatenate([w, [2.0 * GRIP]])
    rows = np.zeros((2 * len(dirs), 8))
    for pad in range(2):
        block = rows[pad * len(dirs):(pad + 1) * len(dirs)]
        block[:, 4 * pad: 4 * pad + 3] = dirs * np.array([1.0, 1.0, 1.0 / K])
        block[:, 4 * pad + 3] = -capacity_scale * MU
    bounds = [(None, None)] * 3 + [(0, None)] + [(None, None)] * 3 + [(0, None)]
    res = linprog(np.zeros(8), A_ub=rows, b_ub=np.zeros(len(rows)), A_eq=a_eq, b_eq=b_eq,
                  bounds=bounds, method="highs")
    assert res.status in (0, 2), res.message
    return res.status == 0


# --------------------------------------------------------------------------- independent checks
def test_margin_sign_agrees_with_lp_on_200_random_wrenches():
    w, d = random_wrenches(seed=1)
    m = tp.two_pad_margin(w, MU, RADIUS, GRIP, d)
    dirs, covering_rad = sphere_directions(N_DIRECTIONS)
    inner = np.cos(covering_rad)  # polytope scaled by this lies inside the ellipsoid
    assert inner**2 > 1.0 - SIGN_BAND
    compared = np.abs(m) > SIGN_BAND
    assert compared.sum() >= 180 and 50 <= (m > SIGN_BAND).sum() <= 150
    for wi, di, mi in zip(w[compared], d[compared], m[compared], strict=True):
        if mi > 0:
            assert lp_feasible(wi, di, inner, dirs), (wi, di, mi)
        else:
            assert not lp_feasible(wi, di, 1.0, dirs), (wi, di, mi)


def test_closed_form_split_equals_dense_grid_optimum():
    w, d = random_wrenches(seed=2)
    m = tp.two_pad_margin(w, MU, RADIUS, GRIP, d)
    for wi, di, mi in zip(w, d, m, strict=True):
        a = np.vstack([equilibrium_matrix(di), [0, 0, 0, 1, 0, 0, 0, 1]])
        x0 = np.linalg.lstsq(a, np.concatenate([wi, [2 * GRIP]]), rcond=None)[0]
        null = np.linalg.svd(a)[2][-1]  # the one free split direction
        span = 2.0 * abs(wi[5]) / np.abs(null[[2, 6]]).max() + 1e-9

        def worst_pad(c, x0=x0, null=null):
            x = x0[:, None] + null[:, None] * c[None, :]
            caps = MU * x[[3, 7]]
            loads = np.stack([x[0] ** 2 + x[1] ** 2 + (x[2] / K) ** 2, x[4] ** 2 + x[5] ** 2 + (x[6] / K) ** 2])
            with np.errstate(divide="ignore", invalid="ignore"):
                g = np.where(caps > 0, loads / caps**2, np.where(loads > 1e-18, np.inf, 0.0))
            return np.where((caps < 0).any(axis=0), np.inf, g.max(axis=0))

        grid = np.linspace(-span, span, 4001)
        best = grid[np.argmin(worst_pad(grid))]
        fine = np.linspace(best - span / 2000, best + span / 2000, 4001)
        lhs = max(worst_pad(fine).min(), (wi[2] / (2 * GRIP)) ** 2)
        if np.isfinite(lhs):
            assert 1.0 - lhs <= mi + GRID_TOL and 1.0 - lhs >= mi - GRID_TOL, (wi, di)
        else:
            assert mi < 0


def test_split_pads_reproduce_the_wrench_and_the_margin():
    w, d = random_wrenches(seed=3)
    split = tp.two_pad_split(w, MU, RADIUS, GRIP, d)
    flip = np.array([1.0, -1.0, 1.0, 1.0, 1.0, 1.0])  # pad 2's forces back to grasp x, y; m along its normal
    p1, p2 = split.wrench_pad1, split.wrench_pad2 * flip
    pads = np.stack([p1[:, 0], p1[:, 1], p1[:, 5], split.normal_pad1_n,
                     p2[:, 0], p2[:, 1], p2[:, 5], split.normal_pad2_n], axis=-1)
    rebuilt = np.stack([equilibrium_matrix(di) @ x for di, x in zip(d, pads, strict=True)])
    np.testing.assert_allclose(rebuilt, w, atol=1e-9)
    by_pads = np.minimum(ls.patch_margin(split.wrench_pad1, MU, RADIUS, np.maximum(split.normal_pad1_n, 0)),
                         ls.patch_margin(split.wrench_pad2, MU, RADIUS, np.maximum(split.normal_pad2_n, 0)))
    m = tp.two_pad_margin(w, MU, RADIUS, GRIP, d)
    friction_limited = (w[:, 2] / (2 * GRIP)) ** 2 < 1.0 - m - 1e-9
    np.testing.assert_allclose(by_pads[friction_limited], m[friction_limited], rtol=1e-9, atol=1e-12)


# --------------------------------------------------------------------------- closed-form cases
def test_twist_about_closing_axis_flips_at_2k_mu_n():
    limit = 2 * K * MU * GRIP
    assert limit == pytest.approx(0.255)
    assert margin(wrench(mz=limit * (1 - REL))) > 0 > margin(wrench(mz=-limit * (1 + REL)))
    assert abs(margin(wrench(mz=limit))) < 1e-12


@pytest.mark.parametrize("d, capacity_nm", [(CAP_D, 1.25), (NUT_D, 0.6)])
@pytest.mark.parametrize("axis", ["mx", "my"])
def test_pure_couple_flips_at_mu_n_d(d, capacity_nm, axis):
    assert MU * GRIP * d == pytest.approx(capacity_nm)
    assert margin(wrench(**{axis: capacity_nm * (1 - REL)}), d) > 0
    assert margin(wrench(**{axis: -capacity_nm * (1 + REL)}), d) < 0
    assert abs(margin(wrench(**{axis: capacity_nm}), d)) < 1e-12


@pytest.mark.parametrize("shear", [5.0, 20.0, -40.0])
def test_couple_capacity_under_shear(shear):
    along = CAP_D * (MU * GRIP - abs(shear) / 2)               # my with fx: same direction
    across = CAP_D * np.sqrt((MU * GRIP) ** 2 - (shear / 2) ** 2)  # my with fy
    for kwargs, cap in (({"fx": shear}, along), ({"fy": shear}, across)):
        assert margin(wrench(my=cap * (1 - 1e-7), **kwargs)) > 0 > margin(wrench(my=cap * (1 + 1e-7), **kwargs))


def test_couple_and_twist_share_an_ellipse():
    angle = np.linspace(0.1, 1.4, 7)
    my, mz = MU * GRIP * CAP_D * np.cos(angle), 2 * K * MU * GRIP * np.sin(angle)
    w = np.stack([0 * my, 0 * my, 0 * my, 0 * my, my, mz], axis=-1)
    np.testing.assert_allclose(tp.two_pad_margin(w, MU, RADIUS, GRIP, CAP_D), 0.0, atol=1e-12)


def test_pull_of_twice_the_grip_unloads_a_pad():
    rng = np.random.default_rng(4)
    for sign in (1.0, -1.0):
        w = np.zeros((50, 6))
        w[:, 2] = sign * 2 * GRIP
        w[:, [0, 1, 5]] = rng.uniform(-1, 1, (50, 3)) * [1.0, 1.0, 0.01] * rng.integers(0, 2, (50, 1))
        assert np.all(tp.two_pad_margin(w, MU, RADIUS, GRIP, CAP_D) <= 0)
        assert margin(wrench(fz=sign * 2 * GRIP * (1 - REL))) > 0 > margin(wrench(fz=sign * 2 * GRIP * (1 + REL)))
    # under a pull the shear capacity is μ(2N - |fz|): the unloaded pad carries half of it
    assert abs(margin(wrench(fx=MU * (2 * GRIP - 30.0), fz=30.0))) < 1e-12


def test_zero_load_and_zero_grip():
    assert margin(wrench()) == 1.0
    assert margin(wrench(), grip=0.0) == 1.0
    assert margin(wrench(mz=1e-3), grip=0.0) == -np.inf


# --------------------------------------------------------------------------- the lumped model
def test_equal_to_lumped_without_pull_or_couples():
    rng = np.random.default_rng(5)
    w = np.zeros((200, 6))
    w[:, [0, 1, 5]] = rng.uniform(-1, 1, (200, 3)) * [MU * GRIP, MU * GRIP, K * MU * GRIP] * 1.5
    np.testing.assert_allclose(tp.two_pad_margin(w, MU, RADIUS, GRIP, CAP_D), ls.grasp_margin(w, MU, RADIUS, GRIP),
                               rtol=1e-9, atol=1e-12)


def test_never_more_permissive_than_lumped_while_pressed():
    w, d = random_wrenches(seed=6)
    pressed = np.abs(w[:, 2]) <= 2 * GRIP
    two, lumped = tp.two_pad_margin(w, MU, RADIUS, GRIP, d), ls.grasp_margin(w, MU, RADIUS, GRIP)
    assert np.all(two[pressed] <= lumped[pressed] + 1e-12)


def test_planted_fault_moment_about_the_approach_axis_slips_two_pads():
    R_tcp_grasp = spatial.rotation_x(-np.pi / 2)  # problems.common.GRASP_FROM_TCP
    moment_grasp = R_tcp_grasp.T @ np.array([0.0, 0.0, 3.0])  # 3 N·m about the TCP approach (z)
    w = np.concatenate([np.zeros(3), moment_grasp])
    assert ls.grasp_margin(w, MU, RADIUS, GRIP) == 1.0
    assert margin(w) < 0  # couple capacity μNd = 1.25 N·m


# --------------------------------------------------------------------------- CasADi
def test_casadi_margin_equals_numpy():
    w, d = random_wrenches(seed=8, n=100)
    smu, sr, sn, sd = (ca.SX.sym(name) for name in ("mu", "r", "n", "d"))
    sw = ca.SX.sym("w", 6)
    f = ca.Function("m", [sw, smu, sr, sn, sd], [tp.two_pad_margin(sw, smu, sr, sn, sd)])
    got = np.array([float(f(wi, MU, RADIUS, GRIP, di)) for wi, di in zip(w, d, strict=True)])
    want = tp.two_pad_margin(w, MU, RADIUS, GRIP, d)
    finite = np.isfinite(want)
    np.testing.assert_allclose(got[finite], want[finite], rtol=1e-9, atol=1e-12)
    assert np.all(got[~finite] < -1e6)


def best_split_row(w, d):
    """max over (torsion split m_1, s) of s subject to every two-pad row >= s, by IPOPT."""
    x = ca.SX.sym("x", 2)
    rows = ca.vertcat(*tp.two_pad_constraints(w, x[0], MU, RADIUS, GRIP, d)) - x[1]
    solver = ca.nlpsol("split", "ipopt", {"x": x, "f": -x[1], "g": rows},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"})
    return -float(solver(x0=[0.0, 0.0], lbg=0.0)["f"])


def test_split_rows_hold_at_the_numpy_split_and_nowhere_when_slipping():
    w, d = random_wrenches(seed=9, n=60)
    m = tp.two_pad_margin(w, MU, RADIUS, GRIP, d)
    split = tp.two_pad_split(w, MU, RADIUS, GRIP, d)
    torsion, x = split.wrench_pad1[:, 5], ca.SX.sym("w", 6)
    for wi, di, mi, ti in zip(w, d, m, torsion, strict=True):
        rows = np.array(ca.Function("r", [x], [ca.vertcat(*tp.two_pad_constraints(x, ti, MU, RADIUS, GRIP, di))])(wi))
        np.testing.assert_allclose(rows.ravel(), tp.two_pad_constraints(wi, ti, MU, RADIUS, GRIP, di), atol=1e-12)
        if mi > SIGN_BAND:
            assert rows.min() >= -1e-12 and best_split_row(wi, di) > 0
        elif mi < -SIGN_BAND:
            assert best_split_row(wi, di) < 0


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("field, args", [
    ("wrench_grasp", (np.array([0.0, np.nan, 0, 0, 0, 0]), MU, RADIUS, GRIP, CAP_D)),
    ("wrench_grasp", (np.zeros(5), MU, RADIUS, GRIP, CAP_D)),
    ("mu", (np.zeros(6), -0.1, RADIUS, GRIP, CAP_D)),
    ("pad_radius_m", (np.zeros(6), MU, 0.0, GRIP, CAP_D)),
    ("grip_force_n", (np.zeros(6), MU, RADIUS, -1.0, CAP_D)),
    ("pad_distance_m", (np.zeros(6), MU, RADIUS, GRIP, 0.0)),
    ("pad_distance_m", (np.zeros(6), MU, RADIUS, GRIP, np.inf)),
])
def test_invalid_inputs_name_the_field(field, args):
    for call in (tp.two_pad_margin, tp.two_pad_split, lambda *a: tp.two_pad_constraints(a[0], 0.0, *a[1:])):
        with pytest.raises(ProblemError, match=field):
            call(*args)
    with pytest.raises(ProblemError, match="torsion_pad1_nm"):
        tp.two_pad_constraints(np.zeros(6), np.nan, MU, RADIUS, GRIP, CAP_D)
