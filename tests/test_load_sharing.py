"""Grasp + support in parallel: an independent IPOPT reference over the contacts' own wrenches,
closed-form cases, planted faults, the CasADi rows at the numpy split, bad input."""

import casadi as ca
import numpy as np
import pytest

from lgp import spatial
from lgp.errors import ProblemError
from lgp.mechanics import load_sharing as lsh
from lgp.mechanics import two_pad as tp

MU_G, PAD_R, GRIP, PAD_D, MU_S, BASE_R = 0.5, 0.0085, 40.0, 0.07, 0.4, 0.04
SIGN_BAND = 0.01   # |reference margin| below this is not sign-compared
OPT_TOL = 0.1      # worst shortfall of the margin vs the reference (ref > -0.2); median below 1e-3
SOUND_TOL = 1e-6   # the reported margin never exceeds the (locally optimal) reference by more
# upright bottle: object frame = support frame (base centre, z up); side grasp, horizontal closing axis
GRASP_R = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]).T  # grasp x = obj z (up)
T_GRASP = spatial.pose_from_rotation_translation(GRASP_R, np.array([0.0, 0.0, 0.1]))
T_SUPPORT = np.eye(4)
PARAMS = (MU_G, PAD_R, GRIP, PAD_D, MU_S, BASE_R)


def reference_margin(w, Tg, Ts, mu_g, r_g, grip, d, mu_s, r_s, scale=10.0):
    """Min over level c of IPOPT s.t. pad forces at z = -+d/2 of the grasp frame (cross products),
    the support wrench at its frame, all mapped by spatial.transform_wrench, sum to w; 1 - c."""
    v = ca.SX.sym("v", 15)  # pad 1 (tx, ty, m, N), pad 2 (tx, ty, m, N), support (6), c
    f, c = v * scale, v[14]
    kg, ks = 0.6 * r_g, 0.6 * r_s

    def pad(z, force, moment):
        return ca.vertcat(force, ca.cross(ca.DM([0.0, 0.0, z]), force) + moment)
    pads = pad(-d / 2, ca.vertcat(f[0], f[1], f[3]), ca.vertcat(0, 0, f[2])) + \
        pad(d / 2, ca.vertcat(f[4], f[5], -f[7]), ca.vertcat(0, 0, f[6]))
    s = f[8:14]
    total = spatial.transform_wrench(ca.DM(Tg), pads) + spatial.transform_wrench(ca.DM(Ts), s)
    ineq = [c * (mu_g * f[3]) ** 2 - f[0] ** 2 - f[1] ** 2 - (f[2] / kg) ** 2, f[3],
            c * (mu_g * f[7]) ** 2 - f[4] ** 2 - f[5] ** 2 - (f[6] / kg) ** 2, f[7],
            c * (2 * grip) ** 2 - (f[3] - f[7]) ** 2,
            c * (mu_s * s[2]) ** 2 - s[0] ** 2 - s[1] ** 2 - (s[5] / ks) ** 2, s[2],
            c * (r_s * s[2]) ** 2 - s[3] ** 2 - s[4] ** 2]
    g = ca.vertcat((total - ca.DM(w)) / scale, (f[3] + f[7] - 2 * grip) / scale, *[e / scale**2 for e in ineq])
    solver = ca.nlpsol("ref", "ipopt", {"x": v, "f": c, "g": g},
                       {"ipopt.print_level": 0, "print_time": 0, "ipopt.tol": 1e-10, "ipopt.sb": "yes"})
    x0 = np.zeros(15)
    x0[3] = x0[7] = grip / scale
    x0[10], x0[14] = max(w[2], 1.0) / scale, 1.0
    res = solver(x0=x0, lbg=np.r_[np.zeros(7), np.zeros(8)], ubg=np.r_[np.zeros(7), np.full(8, np.inf)],
                 lbx=np.r_[np.full(14, -np.inf), 0.0], ubx=np.inf)
    return 1.0 - float(res["x"][14]) if solver.stats()["success"] else -np.inf


def random_cases(seed, n):
    rng = np.random.default_rng(seed)
    Tg = []
    for i in range(n):
        yaw, roll = rng.uniform(-np.pi, np.pi, 2)
        closing = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        up = np.array([0.0, 0.0, 1.0])
        gx = np.cos(roll) * up + np.sin(roll) * np.cross(up, closing)
        R = np.stack([gx, np.cross(closing, gx), closing], 1)
        if i % 4 == 3:  # any orientation
            R = spatial.rotation_rpy(*rng.uniform(-np.pi, np.pi, 3))
        p = np.r_[rng.uniform(-0.01, 0.01, 2), rng.uniform(0.05, 0.15)]
        Tg.append(spatial.pose_from_rotation_translation(R, p))
    w = rng.uniform(-1, 1, (n, 6)) * np.array([25, 25, 40, 3, 3, 2.0]) * rng.uniform(0.2, 1.5, (n, 1))
    w[:, 2] += rng.uniform(0, 40, n)
    w[: n // 4] *= rng.integers(0, 2, (n // 4, 6))
    params = (rng.uniform(0.3, 0.8, n), PAD_R, rng.uniform(20, 60, n), rng.uniform(0.05, 0.08, n),
              np.where(np.arange(n) < n // 10, 0.0, rng.uniform(0, 0.8, n)), rng.uniform(0.03, 0.05, n))
    return w, np.array(Tg), params


def test_against_independent_ipopt_on_200_random_cases():
    n = 200
    w, Tg, params = random_cases(seed=1, n=n)
    split = lsh.grasp_support_split(w, Tg, T_SUPPORT, *params)
    p = [np.broadcast_to(x, (n,)) for x in params]
    ref = np.array([reference_margin(w[i], Tg[i], T_SUPPORT, *(x[i] for x in p)) for i in range(n)])
    m = split.margin
    np.testing.assert_allclose(m, np.minimum(split.margin_grasp, split.margin_support))
    solved = np.isfinite(ref)  # IPOPT's failures (reported -inf) are not a reference
    assert solved.sum() >= 0.95 * n
    m, ref = m[solved], ref[solved]
    decided = np.abs(ref) > SIGN_BAND
    assert np.all(np.sign(m[decided]) == np.sign(ref[decided]))
    assert np.all(m <= ref + SOUND_TOL)  # sound: never better than the reference optimum
    near = ref > -0.2
    assert np.all(m[near] >= ref[near] - OPT_TOL)
    assert np.median(ref[near] - m[near]) < 1e-3


def test_pure_push_goes_to_the_support():
    split = lsh.grasp_support_split(np.array([0.0, 0.0, 30.0, 0.0, 0.0, 0.0]), T_GRASP, T_SUPPORT, *PARAMS)
    assert float(split.margin) == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(split.wrench_support, [0, 0, 30, 0, 0, 0], atol=1e-9)


@pytest.mark.parametrize("push", [0.0, 20.0, 60.0])
def test_twist_capacity_uses_the_grasp_pressing_the_base(push):
    # the grasp may press the bottle down by p (a shear across its couple): d sqrt((μN)² - (p/2)²) + kμ_s (P + p),
    # maximised over p: kμ_s P + μN sqrt(d² + (2 k μ_s)²) (module docstring)
    k = 0.6 * BASE_R
    capacity = k * MU_S * push + MU_G * GRIP * np.hypot(PAD_D, 2 * k * MU_S)
    margins = [float(lsh.grasp_support_margin(np.array([0, 0, push, 0, 0, f * capacity]), T_GRASP, T_SUPPORT,
                                              *PARAMS)) for f in (0.97, 1.0, 1.03)]
    assert margins[0] > 0 > margins[2]
    assert abs(margins[1]) < 0.01


def test_pull_beyond_the_grasp_is_unstable():
    shear = 2 * MU_G * GRIP  # the pads' vertical shear capacity
    assert float(lsh.grasp_support_margin(np.array([0, 0, -1.1 * shear, 0, 0, 0]), T_GRASP, T_SUPPORT, *PARAMS)) < 0
    assert float(lsh.grasp_support_margin(np.array([0, 0, -0.9 * shear, 0, 0, 0]), T_GRASP, T_SUPPORT, *PARAMS)) > 0


def test_frictionless_support_leaves_horizontal_loads_and_twist_to_the_grasp():
    rng = np.random.default_rng(3)
    w_grasp = rng.uniform(-1, 1, (50, 6)) * np.array([0, 30, 0, 0, 0, 0])  # horizontal force at the grasp centre
    w_obj = spatial.transform_wrench(T_GRASP, w_grasp)
    w_obj[:, 5] = rng.uniform(-2, 2, 50)  # twist about the bottle axis
    params = (MU_G, PAD_R, GRIP, PAD_D, 0.0, BASE_R)
    m = lsh.grasp_support_margin(w_obj, T_GRASP, T_SUPPORT, *params)
    alone = tp.two_pad_margin(spatial.transform_wrench(spatial.inverse(T_GRASP), w_obj), MU_G, PAD_R, GRIP, PAD_D)
    np.testing.assert_allclose(m, alone, atol=1e-9)


def best_row(w, Tg):
    x, t = ca.SX.sym("x", lsh.SPLIT_VARIABLES), ca.SX.sym("t")
    rows = lsh.grasp_support_constraints(ca.DM(w), x[:6], x[6], Tg, T_SUPPORT, *PARAMS)
    g = ca.vertcat(*[r - t for r in rows])
    solver = ca.nlpsol("rows", "ipopt", {"x": ca.vertcat(x, t), "f": -t, "g": g},
                       {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes"})
    x0 = np.r_[0, 0, max(w[2], 1.0), 0, 0, 0, 0, -10.0]
    bounds = {"lbx": np.r_[np.full(7, -np.inf), -1e3], "ubx": np.r_[np.full(7, np.inf), 1.0]}
    return float(solver(x0=x0, lbg=0, ubg=np.inf, **bounds)["x"][7])


def test_casadi_rows_hold_at_the_numpy_split_and_nowhere_when_unstable():
    w, Tg, _ = random_cases(seed=5, n=30)
    split = lsh.grasp_support_split(w, Tg, T_SUPPORT, *PARAMS)
    for i in range(len(w)):
        rows = np.array(lsh.grasp_support_constraints(w[i], split.wrench_support[i], split.torsion_pad1_nm[i],
                                                      Tg[i], T_SUPPORT, *PARAMS), float)
        if split.margin[i] > SIGN_BAND:
            assert rows.min() >= -1e-9
        elif split.margin[i] < -0.05:
            assert best_row(w[i], Tg[i]) < 0


@pytest.mark.parametrize("field, kwargs", [
    ("wrench_obj", {"wrench_obj": np.array([np.nan, 0, 0, 0, 0, 0])}),
    ("T_obj_grasp", {"T_obj_grasp": np.eye(3)}),
    ("mu_support", {"mu_support": -0.1}),
    ("support_radius_m", {"support_radius_m": 0.0}),
    ("grip_force_n", {"grip_force_n": -1.0}),
])
def test_invalid_inputs_name_the_field(field, kwargs):
    args = dict(wrench_obj=np.zeros(6), T_obj_grasp=T_GRASP, T_obj_support=T_SUPPORT, mu_grasp=MU_G,
                pad_radius_m=PAD_R, grip_force_n=GRIP, pad_distance_m=PAD_D, mu_support=MU_S,
                support_radius_m=BASE_R)
    args.update(kwargs)
    with pytest.raises(ProblemError, match=field):
        lsh.grasp_support_margin(**args)
