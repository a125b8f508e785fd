"""Execute a planned plan in MuJoCo as a robot would, and judge it physically, step by step.

One simulation of the whole plan, in order, every arm in it (:mod:`lgp.sim.plan_scene`), run,
measured and judged step by step by :mod:`lgp.sim.replay_runner`, into the records of
:mod:`lgp.sim.replay_report`:

* moves, grasps, lifts and the vise: :mod:`lgp.sim.replay_actions`;
* twists: :mod:`lgp.sim.replay_twist`;
* ``place`` and ``weight_fixture`` open the hand (the carried object may touch the surface it is
  set down on only in the last ``APPROACH_SHARE`` of the carrying move).

Example
-------
>>> report = replay_plan_mujoco(problem, plan, panda_urdf_path(), example_robot_data_share())  # doctest: +SKIP
>>> report.passed, report.first_failure                                                        # doctest: +SKIP
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from pathlib import Path

from lgp.errors import ModelError
from lgp.sim.plan_scene import build_plan_scene
from lgp.sim.replay_actions import (
    APPROACH_SHARE,
    GRASP_TWISTS,
    MOVES,
    PLACES,
    TWISTS,
    execute_grasp,
    execute_move,
    execute_vise,
)
from lgp.sim.replay_report import (
    ContactEvent,
    MujocoReplay,
    MujocoReplayConfig,
    ReplayFailure,
    ReplayLimits,
    StepReport,
)
from lgp.sim.replay_runner import Runner
from lgp.sim.replay_twist import execute_twist

log = logging.getLogger(__name__)

ENGINE = "mujoco"

__all__ = ["ENGINE", "MOVES", "TWISTS", "GRASP_TWISTS", "PLACES", "APPROACH_SHARE", "ReplayLimits",
           "MujocoReplayConfig", "ContactEvent", "StepReport", "ReplayFailure", "MujocoReplay", "plan_physical",
           "replay_plan_mujoco"]


def _ground(problem, label: str):
    for act in problem.actions:
        if act.label == label:
            return act
    raise ModelError(f"plan step '{label}' is not an action of problem {problem.name}")


def plan_physical(problem, plan) -> dict:
    """The physical values the plan's chains read (``ActionSemantics.physical`` of its first
    forceful step, else of its first step)."""
    acts = [_ground(problem, s.action) for s in plan.steps]
    forceful = [a for a, s in zip(acts, plan.steps, strict=True) if s.wrenches] or acts
    return dict(problem.semantics(forceful[0], problem.initial).physical)


def idle_objects(problem, acts) -> frozenset[str]:
    """The objects of ``problem`` that no action of ``acts`` (ground actions) names."""
    named = {arg for act in acts for arg in act.args}
    return frozenset(name for name in problem.objects if name not in named)


def replay_plan_mujoco(problem, plan, urdf_path: Path | str, package_dir: Path | str,
                       config: MujocoReplayConfig = MujocoReplayConfig(),  # noqa: B008 (frozen dataclass)
                       physical_overrides: Mapping[str, float] | None = None,
                       last_step: int | None = None) -> MujocoReplay:
    """Simulate ``plan`` (an ``lgp.planner.PlanResult`` with paths and trajectories) of ``problem``
    and judge every step (see the module docstring). ``physical_overrides`` replace values of
    the scene's physical parameters (e.g. ``{"mat_mu": 0.2}``): the simulated world then
    differs from the planned one. ``last_step`` (index) stops the simulation after that step.
    Raises ModelError for a plan it cannot execute."""
    if not plan.found:
        raise ModelError("the plan was not found: nothing to replay")
    if len(plan.trajectories) != len(plan.paths) or not plan.paths:
        raise ModelError("the plan needs paths and one timed trajectory per path (PlannerConfig.paths=True)")
    t_wall = time.perf_counter()
    physical = plan_physical(problem, plan)
    physical.update(physical_overrides or {})
    acts = [_ground(problem, s.action) for s in plan.steps]
    scene = build_plan_scene(problem, physical, urdf_path, package_dir, config.scene, idle_objects(problem, acts))
    runner = Runner(problem, plan, scene, config)
    runner.start()
    by_step = {seg.step: (seg, traj) for seg, traj in zip(plan.paths, plan.trajectories, strict=True)}
    reports = []
    for i, (step, act) in enumerate(zip(plan.steps, acts, strict=True)):
        if last_step is not None and i > last_step:
            break
        later = [a for a in acts[i + 1:] if a.args and a.args[0] == act.args[0]]
        reports.append(_execute(runner, i, step, act, later, by_step.get(i)))
    failure = runner.failures[0] if runner.failures else None
    wall = time.perf_counter() - t_wall
    log.info("mujoco replay of %s: %s in %.2f s (%.2f s simulated)", plan.strategy,
             "passed" if failure is None else str(failure), wall, runner.data.time)
    return MujocoReplay(ENGINE, failure is None, tuple(reports), failure, float(runner.data.time), wall)


def _execute(runner: Runner, i: int, step, act, later, path) -> StepReport:
    name, arm = act.name, act.args[0]
    t0 = runner.data.time
    runner.begin_step()
    if name in MOVES:
        return execute_move(runner, i, step, act, later, path, t0)
    if name in TWISTS:
        return execute_twist(runner, i, step, act, t0)
    if name in ("pick", "robot_fixture"):
        return execute_grasp(runner, i, step, act, later, t0)
    if name == "vise_fixture":
        return execute_vise(runner, i, step, act, t0)
    if name in PLACES:
        runner.watch.declared |= {frozenset((arm, act.args[1])), frozenset((act.args[1], act.args[2]))}
        runner.set_fingers(arm, "open", 0.04)
        body = runner.held.pop(arm, None)
        runner.watch.grasps = [g for g in runner.watch.grasps if g[0] != arm]   # letting go is no slip
        runner.watch.relied = {k: v for k, v in runner.watch.relied.items()
                               if not (body is not None and k.startswith(f"{arm} ") and k.endswith(
                                   runner.model.body(body).name))}
        runner.support[act.args[1]] = act.args[2]
        runner.run(runner.config.release_s)
        runner.done_acts.append(act)
        return runner.end_step(i, step.action, "release", runner.data.time - t0)
    raise ModelError(f"the MuJoCo replay does not model action '{name}'")

