"""Simply supported beam with a partially distributed load: statics by hand and by integration."""

import casadi as ca
import numpy as np
import pytest

from lgp.errors import ProblemError
from lgp.mechanics import beam

G = 9.81


def test_corner_forces_sum_to_total_load_and_order():
    forces = beam.corner_normal_forces(0.5, 1.0, 2.0, 0.1, 0.1)
    assert forces.shape == (4,)
    assert forces.sum() == pytest.approx(G * 3.0, rel=1e-14)
    assert forces[0] == forces[1] and forces[2] == forces[3]
    assert forces[0] > forces[2]          # the load sits near x = 0


def test_point_load_hand_statics():
    # point load P at c on span L: R_L = P c / L, R_0 = P (L - c) / L; beam weight split in half
    L, mb, m, c = 0.5, 1.0, 2.0, 0.1
    r0, rl = beam.end_reactions(L, mb, m, c, 0.0)
    assert rl == pytest.approx(G * (mb / 2 + m * c / L), rel=1e-14)
    assert r0 == pytest.approx(G * (mb / 2 + m * (L - c) / L), rel=1e-14)
    # the a -> 0 limit is continuous
    r0_small, _ = beam.end_reactions(L, mb, m, c, 1e-9)
    assert r0_small == pytest.approx(r0, rel=1e-12)


def test_distributed_load_matches_numerical_moment_balance():
    L, mb, m, c, a = 0.5, 1.0, 3.0, 0.35, 0.2
    x = (np.arange(200000) + 0.5) * L / 200000      # midpoint rule
    dx = L / 200000
    q = G * mb / L + np.where(np.abs(x - c) <= a / 2, G * m / a, 0.0)   # N/m
    total = np.sum(q) * dx
    moment_about_0 = np.sum(q * x) * dx
    rl_ref = moment_about_0 / L
    r0_ref = total - rl_ref
    r0, rl = beam.end_reactions(L, mb, m, c, a)
    assert r0 == pytest.approx(r0_ref, rel=1e-4)
    assert rl == pytest.approx(rl_ref, rel=1e-4)


def test_batched_and_casadi_agree():
    rng = np.random.default_rng(0)
    L = 0.5
    a = rng.uniform(0.0, 0.1, 10)
    c = rng.uniform(a / 2, L - a / 2)
    m = rng.uniform(0, 5, 10)
    out = beam.corner_normal_forces(L, 1.0, m, c, a)
    assert out.shape == (10, 4)
    np.testing.assert_allclose(out.sum(axis=1), G * (1.0 + m), rtol=1e-13)
    sL, smb, sm, sc, sa = (ca.SX.sym(n) for n in ("L", "mb", "m", "c", "a"))
    f = ca.Function("beam", [sL, smb, sm, sc, sa], [beam.corner_normal_forces(sL, smb, sm, sc, sa)])
    for i in range(10):
        np.testing.assert_allclose(np.array(f(L, 1.0, m[i], c[i], a[i])).ravel(), out[i],
                                   rtol=1e-12, atol=1e-12)


def test_overhang_raises_unless_allowed():
    with pytest.raises(ProblemError, match="load_center_m"):
        beam.corner_normal_forces(0.5, 1.0, 2.0, 0.48, 0.1)
    with pytest.raises(ProblemError, match="load_center_m"):
        beam.corner_normal_forces(0.5, 1.0, 2.0, np.array([0.25, -0.01]), 0.0)
    forces = beam.corner_normal_forces(0.5, 1.0, 5.0, 0.6, 0.0, allow_overhang=True)
    assert forces[0] < 0 < forces[2]       # tips up at x = 0


@pytest.mark.parametrize(
    ("args", "field"),
    [
        ((0.0, 1.0, 1.0, 0.0, 0.0), "beam_length_m"),
        ((0.5, -1.0, 1.0, 0.25, 0.1), "beam_mass_kg"),
        ((0.5, 1.0, -1.0, 0.25, 0.1), "load_mass_kg"),
        ((0.5, 1.0, 1.0, np.nan, 0.1), "load_center_m"),
        ((0.5, 1.0, 1.0, 0.25, -0.1), "load_length_m"),
    ],
)
def test_invalid_inputs_raise(args, field):
    with pytest.raises(ProblemError, match=field):
        beam.corner_normal_forces(*args)


def test_corners_xy():
    corners = beam.beam_corners_xy(0.5, 0.06, origin_x_m=0.25)
    np.testing.assert_allclose(corners, [[-0.25, -0.03], [-0.25, 0.03], [0.25, -0.03], [0.25, 0.03]])
