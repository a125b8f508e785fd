"""A palm twist while a second arm holds the bottle (PT+RF) keeps the two hands apart.

The palm on the cap puts that hand's open fingertips 37 mm below the cap's top; a robot fixture
that held the neck 20 mm below its top had its hand there (every PT+RF skeleton of this two-arm
variant failed the dense mesh walk, 7-16 mm of finger in the fixture hand). The reference is
that walk (coal on the URDF meshes, not the NLP's spheres): the plan must pass it, with the
fixture hand's pads on the neck.
"""

import pytest

from lgp import PlannerConfig, solve
from lgp.tolerances import TOLERANCES
from problems import bottle


@pytest.mark.slow
def test_palm_twist_beside_a_robot_fixture_passes_the_mesh_walk():
    problem = bottle.problem(arms=2, mat=True, bottle_on="table", table_mu=0.577, finger_mu=0.829,
                             t_z_nm=0.375, f_z_n=5.4)
    result = solve(problem, PlannerConfig(allow=frozenset({"PT", "RF"}), time_budget_s=40))
    assert result.found and result.strategy == "PT+RF", result.reason
    motion = result.verification.motion
    assert result.verification.passed and motion.penetrations == ()
    assert all(abs(gap) <= TOLERANCES.grasp_gap_m for _, gap in motion.grasp_gaps_m)
    assert not any(r.outcome == "verification_failed" for r in result.records)
