"""Replay: the impedance-controlled push settles at the planned wrench (two springs in series,
closed form), joint torques match Pinocchio statics, moves track their paths, and a replayed
plan's margins agree with the planned ones."""

import numpy as np
import pinocchio as pin
import pytest

from lgp import spatial
from lgp.errors import ConfigError
from lgp.planner import PlannerConfig, solve
from lgp.replay import ReplayConfig, replay_forceful, replay_move
from problems import bottle
from robots.cell import make_arm
from robots.panda import TCP_FRAME

WRENCH_REL_TOL = 0.03   # settled wrench vs planned, relative to its norm
TORQUE_TOL_NM = 0.5     # commanded torques vs Pinocchio statics at the start configuration


@pytest.fixture(scope="module")
def arm():
    return make_arm("arm0", spatial.translation(np.array([0.0, -0.55, 0.0])))


def test_push_settles_at_the_planned_wrench_and_torques_match_statics(arm):
    w_tcp = np.array([1.0, -2.0, 20.0, 0.05, 0.0, 0.3])      # exerted at the TCP, TCP axes [N, N·m]
    config = ReplayConfig()
    times, wrenches, torques = replay_forceful(arm, arm.q_home, w_tcp, config)
    assert np.linalg.norm(wrenches[-1] - w_tcp) <= WRENCH_REL_TOL * np.linalg.norm(w_tcp)
    # at rest the controller holds g(q) + Jᵀ w (world-aligned); q moved by only w / K_env
    model, data = arm.model, arm.model.createData()
    q = arm.q_home
    pin.framesForwardKinematics(model, data, q)
    fid = model.getFrameId(TCP_FRAME)
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)
    tau_static = pin.computeGeneralizedGravity(model, data, q) + J.T @ w_tcp
    assert np.abs(torques[-1] - tau_static).max() < TORQUE_TOL_NM


def test_move_tracks_its_path(arm):
    start = arm.q_home
    goal = start + np.array([0.3, -0.2, 0.1, 0.2, 0.0, -0.2, 0.4])
    waypoints = np.linspace(start, goal, 5)
    error, duration = replay_move(arm, waypoints, ReplayConfig())
    assert error < 5e-3 and duration == pytest.approx(4 * ReplayConfig().move_segment_s)


@pytest.mark.slow
def test_replayed_plan_keeps_its_margins():
    result = solve(bottle.problem(table_mu=0.6), PlannerConfig(replay=True))
    assert result.replay.passed, result.replay.first_violation
    twist = next(s for s in result.replay.steps if s.kind == "forceful")
    planned = result.steps[twist.step].margins
    # the ramp overshoots a little (Kd = 2 sqrt(Kp) is tuned for unit mass): margins may dip
    for label, m in twist.min_margins.items():
        assert m >= 0.0 and m == pytest.approx(planned[label], abs=0.2)


def test_bad_replay_config_names_the_field():
    with pytest.raises(ConfigError, match="force_dt_s"):
        ReplayConfig(force_dt_s=-1.0)
    with pytest.raises(ConfigError, match="dt_s"):
        ReplayConfig(dt_s=0.5)
