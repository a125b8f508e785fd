"""Every move of a plan is a timed trajectory within the Panda's limits, checked independently
(finite differences of the sampled joints, Pinocchio inverse dynamics), and the check catches a
move played twice as fast."""

import dataclasses

import numpy as np
import pytest

from lgp.planner import PlannerConfig, solve
from lgp.timing import limit_violations
from problems import bottle


@pytest.fixture(scope="module")
def result():
    return solve(bottle.problem(bottle_on="mat", arms=1), PlannerConfig())


def test_every_move_is_timed_within_the_limits(result):
    assert result.found and len(result.trajectories) == len(result.paths) > 0
    assert result.timing_failures == ()
    for segment, traj in zip(result.paths, result.trajectories, strict=True):
        assert traj is not None and traj.duration_s > 0
        assert limit_violations(_arm(segment.arm), traj) == [], segment.arm
        # it starts and ends at the path's ends, at rest
        np.testing.assert_allclose(traj.q[0], segment.waypoints[0], atol=1e-6)
        np.testing.assert_allclose(traj.q[-1], segment.waypoints[-1], atol=1e-6)
        assert np.abs(traj.qd[[0, -1]]).max() < 1e-6
    assert result.motion_duration_s == pytest.approx(sum(t.duration_s for t in result.trajectories))
    assert "timing" in result.times_s


def test_a_move_played_twice_as_fast_is_caught(result):
    traj = result.trajectories[0]
    fast = dataclasses.replace(traj, t_s=traj.t_s / 2, qd=traj.qd * 2, qdd=traj.qdd * 4, duration_s=traj.duration_s / 2)
    assert limit_violations(_arm(result.paths[0].arm), fast)


def _arm(name):
    from robots.cell import make_cell

    return next(a for a in make_cell(1).arms if a.name == name)


@pytest.mark.slow
def test_carried_block_is_in_the_torque_limits_and_empty_arm_timing_is_caught():
    """SP+WF carries the 4.5 kg block: its move is timed with the block (within every limit, by
    Pinocchio inverse dynamics with the block), while the same path timed for the empty arm
    would need far more than joint 2's 87 N·m with the block in the hand."""
    from lgp.move_timing import carried_payload
    from lgp.timing import time_path
    from problems import nut

    problem = nut.problem(arms=1, nut_torque_nm=2.0)
    plan = solve(problem, PlannerConfig())
    assert plan.found and plan.strategy == "SP+WF"
    for seg, traj in zip(plan.paths, plan.trajectories, strict=True):   # every move, with what it carries
        assert limit_violations(problem.arm(seg.arm), traj, carried_payload(problem, seg)) == [], seg.step
    carried = [(s, t, carried_payload(problem, s)) for s, t in zip(plan.paths, plan.trajectories, strict=True)
               if carried_payload(problem, s) is not None and carried_payload(problem, s).mass_kg > 4.0]
    assert carried
    segment, traj, payload = carried[0]
    arm = problem.arm(segment.arm)
    assert limit_violations(arm, traj, payload) == []
    empty = time_path(arm, segment.waypoints)
    assert empty.duration_s < traj.duration_s
    assert any("torque" in v for v in limit_violations(arm, empty, payload))
