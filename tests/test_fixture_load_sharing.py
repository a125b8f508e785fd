"""The bottle's grasp fixtures share the load with the surface it stands on (the paper's Fig. 5:
RF and VF costs do not rise with the push), checked against the lumped grasp that carries it all."""

import numpy as np
import pytest

from lgp.chain_inputs import ChainInputs
from problems import bottle


def _fixture_margin(problem, action_label: str, f_extra_n: float) -> float:
    act = next(a for a in problem.actions if a.label == action_label)
    sem = problem.semantics(act, problem.initial)
    inputs = ChainInputs(sem.physical, {bottle.EXTRA_FORCE: f_extra_n, "grasp_yaw": 0.0})
    fixture = next(c for c in sem.chains if c.name.startswith("fixture"))
    return float(min(np.min(m) for m in fixture.margins(inputs, with_kinematics=False).values()))


@pytest.mark.parametrize("kw, label", [(dict(arms=2), "grasp_twist(arm0, bottle, arm1)"),
                                       (dict(arms=1, mat=False), "grasp_twist(arm0, bottle, vise)")])
def test_grasp_fixture_margin_does_not_fall_with_the_push(kw, label):
    shared = [_fixture_margin(bottle.problem(**kw), label, f) for f in (0.0, 20.0, 40.0)]
    lumped = [_fixture_margin(bottle.problem(grasp_model="lumped_paper", **kw), label, f) for f in (0.0, 20.0, 40.0)]
    assert min(shared) > 0.9 and max(shared) - min(shared) < 0.05     # the base takes the push
    assert lumped[0] > lumped[1] > lumped[2]                          # the grasp alone carries it
    assert min(shared) > max(lumped[1:])


def test_without_base_friction_the_twist_falls_back_on_the_grasp_couple():
    """Planted fault: a frictionless table cannot take the twist, so beyond the grasp's couple
    capacity (about μ N d = 1.5 N·m on the 60 mm neck) the fixture slips, with or without the base."""
    label = "grasp_twist(arm0, bottle, arm1)"
    slippery = bottle.problem(arms=2, table_mu=0.0, t_z_nm=2.0, finger_mu=0.5)
    assert _fixture_margin(slippery, label, 0.0) < 0.0
    grippy = bottle.problem(arms=2, table_mu=0.6, t_z_nm=2.0)
    assert _fixture_margin(grippy, label, 40.0) > _fixture_margin(slippery, label, 40.0)
