"""The keyframe solve's Lagrangian Hessian (lgp.nlp.keyframes.solve._hessian_without): the
curvature of the cost and the eager rows, none of the lazy rows'.

Reference: central finite differences of the Lagrangian's gradient (a first-order CasADi
derivative of the cost plus the eager rows, differenced numerically), on a built GT+SF(T) NLP at
a random point with random multipliers; the lazy rows' multipliers must not change it.
"""

import importlib

import casadi as ca
import numpy as np

from lgp.logic import enumerate_skeletons
from lgp.nlp import keyframes
from lgp.nlp.keyframes.seeding import stacked_rows
from lgp.planner import PlannerConfig
from lgp.scoring import force_choices
from problems import bottle

solve_module = importlib.import_module("lgp.nlp.keyframes.solve")


def test_hessian_is_the_cost_and_eager_rows_curvature():
    problem = bottle.problem(table_mu=0.6, arms=1)
    config = PlannerConfig()
    functions = {arm.name: keyframes.ArmFunctions(arm) for arm in problem.arms}
    skeleton = next(s for s in enumerate_skeletons(problem.initial, problem.goal, problem.actions, 4)
                    if s.strategy(problem.tag_order) == "GT+SF(T)")
    choices, reason = force_choices(problem, skeleton, config)
    assert not reason
    nlp = keyframes.build(problem, skeleton, functions, choices, clearance_m=config.clearance_m)
    g_eager, _, _ = stacked_rows([c for c in nlp.constraints if not c.lazy])
    lazy_rows, _ = solve_module._lazy_rows(nlp)
    n_lazy = 40
    n_rows = g_eager.numel() + n_lazy
    hess = solve_module._hessian_without(nlp, n_rows)

    rng = np.random.default_rng(0)
    lbx, ubx, x0 = nlp.bounds()
    x = np.clip(x0 + rng.normal(0.0, 0.2, x0.shape), lbx, ubx)
    lam_f, lam_eager = 0.7, rng.normal(0.0, 1.0, g_eager.numel())
    lam = np.concatenate([lam_eager, rng.normal(0.0, 1.0, n_lazy)])
    H = np.array(ca.densify(hess(x, [], lam_f, lam)))
    H = np.triu(H) + np.triu(H, 1).T

    lagrangian = lam_f * nlp.cost + ca.dot(ca.DM(lam_eager), g_eager)
    gradient = ca.Function("grad", [nlp.x()], [ca.gradient(lagrangian, nlp.x())])
    step = 1e-6
    fd = np.column_stack([(np.array(gradient(x + step * e)).ravel() - np.array(gradient(x - step * e)).ravel())
                          / (2 * step) for e in np.eye(x.size)])
    scale = max(1.0, float(np.abs(fd).max()))
    np.testing.assert_allclose(H, (fd + fd.T) / 2, atol=1e-5 * scale)

    # the lazy rows' multipliers are ignored: their curvature is left out, not mixed in
    other = np.concatenate([lam_eager, rng.normal(0.0, 5.0, n_lazy)])
    np.testing.assert_array_equal(np.array(ca.densify(hess(x, [], lam_f, other))), np.triu(H))
    # and they have curvature to leave out (the test would not notice otherwise)
    lazy_curvature = ca.hessian(ca.dot(ca.DM(other[-n_lazy:]), lazy_rows[:n_lazy]), nlp.x())[0]
    assert float(np.abs(np.array(ca.Function("h", [nlp.x()], [lazy_curvature])(x))).max()) > 1e-3
