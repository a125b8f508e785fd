"""Monte-Carlo robustness, the -log Φ surrogate and first-order margin sigmas."""

import math

import casadi as ca
import numpy as np
import pytest
from scipy.special import log_ndtr
from scipy.stats import norm

from lgp import robustness as rb
from lgp.errors import ConfigError, ProblemError
from lgp.robust_surrogate import margin_sigma, surrogate_cost

K = rb.ParamKind


def linear_case():
    """Sliding margin m = μN - f with μ perturbed: Pr = Φ((μ0 N - f) / (0.1 μ0 N))."""
    nominal = {"mu": 0.5, "normal": 20.0, "force": 8.5}
    kinds = {"mu": K.FRICTION, "normal": K.FIXED, "force": K.FIXED}
    return nominal, kinds


@pytest.mark.parametrize(
    ("field", "value"),
    [("friction_rel", -0.1), ("wrench_rel", math.nan), ("frame_angle_rad", math.inf),
     ("radius_rel", "0.1"), ("grip_force_rel", -1.0), ("weight_position_m", -0.02),
     ("mass_rel", -0.05), ("samples", 0), ("samples", 10.5), ("samples", True), ("seed", -1)],
)
def test_sizes_validation_names_field(field, value):
    with pytest.raises(ConfigError, match=field):
        rb.PerturbationSizes(**{field: value})


def test_sizes_defaults():
    sizes = rb.PerturbationSizes()
    assert (sizes.friction_rel, sizes.samples, sizes.seed) == (0.2, 100, 0)
    with pytest.raises(AttributeError):
        sizes.samples = 5  # frozen


def test_sampling_shapes_reproducibility_and_statistics():
    nominal = {"mu": 0.5, "w": np.array([0.0, 0.0, -10.0, 0.0, 0.0, 0.3]), "angle": np.zeros(3),
               "r": 0.02, "grip": 50.0, "x": 0.25, "m": 1.0, "fixed": 3.0}
    kinds = {"mu": K.FRICTION, "w": K.WRENCH, "angle": K.FRAME_ANGLE, "r": K.RADIUS,
             "grip": K.GRIP_FORCE, "x": K.WEIGHT_POSITION, "m": K.MASS, "fixed": K.FIXED}
    sizes = rb.PerturbationSizes()
    a = rb.sample_parameters(nominal, kinds, sizes, n=20000, seed=7)
    b = rb.sample_parameters(nominal, kinds, sizes, n=20000, seed=7)
    c = rb.sample_parameters(nominal, kinds, sizes, n=20000, seed=8)
    assert a["w"].shape == (20000, 6) and a["angle"].shape == (20000, 3) and a["mu"].shape == (20000,)
    for name in nominal:
        np.testing.assert_array_equal(a[name], b[name])
    assert not np.array_equal(a["mu"], c["mu"])
    np.testing.assert_array_equal(a["fixed"], 3.0)
    np.testing.assert_array_equal(a["w"][:, [0, 1, 3, 4]], 0.0)   # relative: zero stays zero
    # standard deviations as documented (tolerance: 3 % relative at 20000 samples)
    for name, expected in [("mu", 0.5 * sizes.friction_rel), ("r", 0.002), ("grip", 5.0), ("x", 0.02), ("m", 0.05)]:
        assert np.std(a[name]) == pytest.approx(expected, rel=0.03), name
    assert np.std(a["w"][:, 2]) == pytest.approx(1.0, rel=0.03)
    np.testing.assert_allclose(np.std(a["angle"], axis=0), 0.05, rtol=0.03)
    # a parameter's samples do not depend on which other parameters are present
    only_mu = rb.sample_parameters({"mu": 0.5}, {"mu": K.FRICTION}, sizes, n=20000, seed=7)
    np.testing.assert_array_equal(only_mu["mu"], a["mu"])
    # defaults from sizes
    assert rb.sample_parameters(nominal, kinds, sizes)["mu"].shape == (100,)


def test_clipping_keeps_physical_parameters_nonnegative():
    sizes = rb.PerturbationSizes(friction_rel=2.0, radius_rel=2.0, grip_force_rel=2.0, mass_rel=2.0)
    s = rb.sample_parameters({"mu": 0.5, "r": 0.01, "f": 10.0, "m": 1.0},
                             {"mu": K.FRICTION, "r": K.RADIUS, "f": K.GRIP_FORCE, "m": K.MASS},
                             sizes, n=2000)
    assert np.all(s["mu"] >= 0) and np.all(s["f"] >= 0) and np.all(s["m"] >= 0)
    assert np.all(s["r"] > 0)
    assert np.mean(s["mu"] == 0.0) > 0.2       # many clipped, as expected for 2σ = nominal


def test_bad_parameter_descriptions_raise():
    sizes = rb.PerturbationSizes()
    with pytest.raises(ProblemError, match="mu_typo"):
        rb.sample_parameters({"mu": 0.5}, {"mu_typo": K.FRICTION}, sizes)
    with pytest.raises(ProblemError, match="mu"):
        rb.sample_parameters({"mu": 0.5}, {"mu": "friction"}, sizes)
    with pytest.raises(ProblemError, match="mu"):
        rb.sample_parameters({"mu": math.nan}, {"mu": K.FRICTION}, sizes)
    with pytest.raises(ProblemError, match="sigma"):
        surrogate_cost(1.0, 0.0)


def test_monte_carlo_matches_surrogate_on_linear_case():
    nominal, kinds = linear_case()
    sizes = rb.PerturbationSizes(friction_rel=0.1, samples=4000, seed=3)
    est = rb.monte_carlo(lambda p: {"slide": p["mu"] * p["normal"] - p["force"]}, nominal, kinds, sizes)
    sigma = margin_sigma(lambda p: p["mu"] * p["normal"] - p["force"], nominal, kinds, sizes)
    assert sigma == pytest.approx(0.1 * 0.5 * 20.0, rel=1e-9)
    m0 = 0.5 * 20.0 - 8.5
    surrogate_pr = math.exp(-surrogate_cost(m0, sigma))
    assert surrogate_pr == pytest.approx(norm.cdf(m0 / sigma), abs=1e-12)
    assert abs(est.probability - surrogate_pr) < 0.05
    assert est.cost == pytest.approx(-math.log(est.probability))
    assert est.n_samples == 4000 and est.seed == 3 and est.worst_label == "slide"
    assert est.violations["slide"] == round((1 - est.probability) * 4000)


def test_monte_carlo_reproducible_and_array_output():
    nominal, kinds = linear_case()
    sizes = rb.PerturbationSizes(samples=200, seed=11)

    def margins(p):
        slide = p["mu"] * p["normal"] - p["force"]
        return np.stack([slide, slide + 100.0], axis=1)

    first = rb.monte_carlo(margins, nominal, kinds, sizes)
    again = rb.monte_carlo(margins, nominal, kinds, sizes)
    assert first == again
    assert first.worst_label == "margin[0]" and first.violations["margin[1]"] == 0
    other = rb.monte_carlo(margins, nominal, kinds, sizes, seed=12)
    assert other.seed == 12


def test_monte_carlo_extremes_and_worst_label():
    nominal, kinds = linear_case()
    sizes = rb.PerturbationSizes()
    never = rb.monte_carlo(lambda p: {"a": np.full(100, -1.0), "b": np.ones(100)}, nominal, kinds, sizes)
    assert never.probability == 0.0 and never.cost == math.inf and never.worst_label == "a"
    always = rb.monte_carlo(lambda p: {"a": np.ones((100, 3))}, nominal, kinds, sizes)
    assert always.probability == 1.0 and always.cost == 0.0 and always.worst_label is None
    nan = rb.monte_carlo(lambda p: np.full((100, 1), np.nan), nominal, kinds, sizes)
    assert nan.probability == 0.0
    with pytest.raises(ProblemError, match="margin"):
        rb.monte_carlo(lambda p: np.ones((5, 2)), nominal, kinds, sizes)


def test_surrogate_matches_log_ndtr_numpy_and_casadi():
    z = np.concatenate([-np.logspace(3, -3, 300), [0.0], np.logspace(-3, 1.5, 200), [-3.0]])
    ref = -log_ndtr(z)
    got = surrogate_cost(z * 0.7, 0.7)
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-15)
    m, s = ca.SX.sym("m"), ca.SX.sym("s")
    cost = surrogate_cost(m, s)
    f = ca.Function("c", [m, s], [cost, ca.gradient(cost, m)])
    for zi in z:
        value, grad = f(zi * 0.7, 0.7)
        assert float(value) == pytest.approx(surrogate_cost(zi * 0.7, 0.7), rel=1e-12, abs=1e-15)
        assert np.isfinite(float(grad)) and float(grad) <= 0.0
    # far in the infeasible region the gradient approaches the asymptote -z/σ
    _, grad = f(-70.0, 0.7)
    assert float(grad) == pytest.approx(100.0 / 0.7 * (-1), rel=1e-3)
    assert surrogate_cost(-np.inf, 1.0) == np.inf and surrogate_cost(np.inf, 1.0) == 0.0


def test_margin_sigma_vector_parameters():
    nominal = {"w": np.array([1.0, 2.0, 3.0]), "angle": 0.1}
    kinds = {"w": K.WRENCH, "angle": K.FRAME_ANGLE}
    sizes = rb.PerturbationSizes(wrench_rel=0.2, frame_angle_rad=0.05)

    def margins(p):
        return np.array([p["w"] @ [1.0, -1.0, 0.5], np.sin(p["angle"]) * p["w"][0]])

    sigma = margin_sigma(margins, nominal, kinds, sizes)
    std_w = 0.2 * nominal["w"]
    expected0 = math.sqrt(sum((g * s) ** 2 for g, s in zip([1.0, -1.0, 0.5], std_w, strict=True)))
    expected1 = math.hypot(math.sin(0.1) * std_w[0], math.cos(0.1) * 1.0 * 0.05)
    np.testing.assert_allclose(sigma, [expected0, expected1], rtol=1e-8)
    assert margin_sigma(lambda p: p["w"][0], nominal, {}, sizes) == 0.0


def test_rotation_from_angles_matches_scipy():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(5)
    v = np.concatenate([rng.normal(scale=0.05, size=(50, 3)), rng.normal(scale=2.0, size=(50, 3)),
                        np.zeros((1, 3)), np.full((1, 3), 1e-10)])
    np.testing.assert_allclose(rb.rotation_from_angles(v), Rotation.from_rotvec(v).as_matrix(),
                               rtol=0, atol=1e-14)


def test_streams_give_independent_samples_and_stream_zero_is_the_default():
    """Stream k > 0 draws other samples for the same seed (independent actions of a plan),
    stream 0 equals the call without one, and each stream is reproducible."""
    sample_parameters = rb.sample_parameters
    sizes = rb.PerturbationSizes(samples=2000)
    nominal, kinds = {"mu": 0.5}, {"mu": rb.ParamKind.FRICTION}
    base = sample_parameters(nominal, kinds, sizes)["mu"]
    zero = sample_parameters(nominal, kinds, sizes, stream=0)["mu"]
    one = sample_parameters(nominal, kinds, sizes, stream=1)["mu"]
    two = sample_parameters(nominal, kinds, sizes, stream=2)["mu"]
    np.testing.assert_array_equal(base, zero)
    np.testing.assert_array_equal(one, sample_parameters(nominal, kinds, sizes, stream=1)["mu"])
    for a, b in ((base, one), (one, two), (base, two)):
        assert abs(np.corrcoef(a, b)[0, 1]) < 0.1   # 2000 samples: |r| of independent draws ~ 0.02
    with pytest.raises(ProblemError, match="stream"):
        sample_parameters(nominal, kinds, sizes, stream=-1)
