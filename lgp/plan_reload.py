"""A plan file read back into what it was written from, and replayed from the file alone.

``reload_plan(doc)`` turns a loaded plan document (``lgp.plan_file.load_plan``) into a
``ReloadedPlan``: the problem, rebuilt by calling the recipe the file records
(``Problem.recipe``) and checked against the object poses the file holds; a ``PlanResult``
with the plan's steps, paths and timed trajectories; and the replay settings of the planner
that wrote it. Numbers are read with ``float`` (the file writes non-finite ones as "inf",
"-inf", "nan"). ``replay_plan_file(path)`` simulates it in MuJoCo as ``solve`` did, so a plan
written by one process can be checked in another.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lgp.errors import LgpError
from lgp.nlp.paths import PathSegment
from lgp.plan_file import PlanFileError, load_plan, replay_record
from lgp.planner import DynamicCheck, PlanResult, Step
from lgp.problem import Problem
from lgp.sim.plan_replay import replay_plan_mujoco
from lgp.sim.replay_report import MujocoReplay, MujocoReplayConfig
from lgp.timing import TimedTrajectory

POSE_TOLERANCE_M = 1e-9
"""Largest difference between a rebuilt problem's object poses and the file's [m]."""


@dataclass(frozen=True, eq=False)
class ReloadedPlan:
    """A plan file's problem, plan and replay settings (``replay_world``: the physical values
    the simulated world used instead of the problem's)."""

    problem: Problem
    result: PlanResult
    replay_config: MujocoReplayConfig
    replay_world: dict


def _from_record(default, record: dict, where: str):
    """The frozen dataclass ``default`` with the fields ``record`` gives (nested dataclasses and
    tuples rebuilt after the default's own field types)."""
    changes = {}
    for f in dataclasses.fields(default):
        if f.name not in record:
            raise PlanFileError(f"plan file: {where}.{f.name} is missing")
        current, value = getattr(default, f.name), record[f.name]
        if dataclasses.is_dataclass(current):
            value = _from_record(current, value, f"{where}.{f.name}")
        elif isinstance(current, tuple):
            value = tuple(value)
        elif isinstance(current, float):
            value = float(value)
        changes[f.name] = value
    try:
        return dataclasses.replace(default, **changes)
    except (LgpError, TypeError, ValueError) as err:
        raise PlanFileError(f"plan file: {where}: {err}") from None


def rebuild_problem(doc: dict) -> Problem:
    """The problem of a plan document, built again by its recipe; PlanFileError if the file has
    none or the rebuilt objects stand elsewhere than the file says."""
    recipe = doc["problem"]["recipe"]
    if not recipe:
        raise PlanFileError("plan file: problem.recipe is empty, so its problem cannot be rebuilt "
                            "(it was assembled by hand, not by a problem factory)")
    module_name, function_name = recipe["factory"].split(":")
    try:
        factory = getattr(importlib.import_module(module_name), function_name)
    except (ImportError, AttributeError) as err:
        raise PlanFileError(f"plan file: problem.recipe.factory {recipe['factory']!r} cannot be imported: "
                            f"{err}") from None
    try:
        problem = factory(**recipe["arguments"])
    except (LgpError, TypeError) as err:
        raise PlanFileError(f"plan file: problem.recipe.arguments: {err}") from None
    recorded = doc["problem"]["objects"]
    for name, T in recorded.items():
        if name not in problem.objects:
            raise PlanFileError(f"plan file: problem.objects.{name} is not an object of the rebuilt problem")
        gap = float(np.max(np.abs(np.asarray(problem.objects[name]) - np.asarray(T))))
        if gap > POSE_TOLERANCE_M:
            raise PlanFileError(f"plan file: problem.objects.{name} differs from the rebuilt problem's by {gap:.3g} m "
                                "(the file was written by another version of the problem)")
    return problem


def _step(record: dict) -> Step:
    vectors = {k: np.asarray(v, dtype=float) for k, v in record["wrenches"].items()}
    return Step(index=record["index"], action=record["action"], params=dict(record["params"]),
                configurations={a: np.asarray(q, dtype=float) for a, q in record["configurations_rad"].items()},
                margins={k: float(v) for k, v in record["margins"].items()}, wrenches=vectors,
                object_poses={k: np.asarray(T, dtype=float) for k, T in record["object_poses"].items()},
                probability=None if record["probability"] is None else float(record["probability"]),
                cost=None if record["cost"] is None else float(record["cost"]),
                arm_wrenches={a: np.asarray(w, dtype=float) for a, w in record["arm_wrenches"].items()},
                grasps={a: float(t) for a, t in record["grasps"].items()}, releases=tuple(record["releases"]))


def _move(index: int, record: dict) -> tuple[PathSegment, TimedTrajectory]:
    segment = PathSegment(step=index, arm=record["arm"], waypoints=np.asarray(record["waypoints_rad"], dtype=float),
                          feasible=True, violations=(), opening_m=0.5 * record["finger_width_m"],
                          end_openings_m=(0.5 * record["retreat_finger_width_m"],
                                          0.5 * record["approach_finger_width_m"]))
    try:
        trajectory = TimedTrajectory(np.asarray(record["t_s"], dtype=float), np.asarray(record["q_rad"], dtype=float),
                                     np.asarray(record["qd_rad_s"], dtype=float),
                                     np.asarray(record["qdd_rad_s2"], dtype=float), float(record["duration_s"]))
    except (LgpError, ValueError) as err:
        raise PlanFileError(f"plan file: steps[{index}].trajectory: {err}") from None
    return segment, trajectory


def reload_plan(doc: dict) -> ReloadedPlan:
    """The problem, plan and replay settings of a loaded plan document (see the module docstring)."""
    if not doc["found"]:
        raise PlanFileError(f"plan file: found is false (no plan: {doc['reason']}), nothing to replay")
    problem = rebuild_problem(doc)
    steps = tuple(_step(r) for r in doc["steps"])
    moves = [_move(r["index"], r["trajectory"]) for r in doc["steps"] if r["trajectory"] is not None]
    result = PlanResult(found=True, strategy=doc["strategy"], steps=steps, cost=float(doc["cost"]),
                        probability=float(doc["probability"]), records=(), times_s={},
                        paths=tuple(m[0] for m in moves), trajectories=tuple(m[1] for m in moves))
    planner = doc["planner"]
    for key in ("replay_config", "replay_world"):
        if key not in planner:
            raise PlanFileError(f"plan file: planner.{key} is missing")
    config = _from_record(MujocoReplayConfig(), planner["replay_config"], "planner.replay_config")
    world = {k: float(v) for k, v in planner["replay_world"].items()}
    return ReloadedPlan(problem, result, config, world)


def replay_plan_file(path: str | Path) -> tuple[MujocoReplay, dict]:
    """Simulate the plan of the file at ``path`` in MuJoCo; returns the replay and the file's
    own replay record (None if the planner that wrote it did not replay it)."""
    from robots.panda import example_robot_data_share, panda_urdf_path

    doc = load_plan(path)
    plan = reload_plan(doc)
    report = replay_plan_mujoco(plan.problem, plan.result, panda_urdf_path(), example_robot_data_share(),
                                plan.replay_config, physical_overrides=plan.replay_world)
    return report, doc["replay"]


def differences(report: MujocoReplay, recorded: dict, tolerance: float = 1e-9) -> list[str]:
    """Where ``report`` differs from a plan file's replay record: passed flag, step count, and
    every numeric or text field of every step (numbers within ``tolerance``, relative)."""
    mine = replay_record(DynamicCheck.from_replay(report))
    out = []
    if mine["passed"] != recorded["passed"]:
        out.append(f"passed: {mine['passed']} here, {recorded['passed']} in the file")
    if len(mine["steps"]) != len(recorded["steps"]):
        out.append(f"steps: {len(mine['steps'])} here, {len(recorded['steps'])} in the file")
    for a, b in zip(mine["steps"], recorded["steps"], strict=False):
        for key in a:
            x, y = a[key], b.get(key)
            if isinstance(x, float | int) and not isinstance(x, bool) and isinstance(y, float | int):
                if not math.isclose(x, y, rel_tol=tolerance, abs_tol=tolerance):
                    out.append(f"step {a['step'] + 1} {key}: {x!r} here, {y!r} in the file")
            elif x != y:
                out.append(f"step {a['step'] + 1} {key}: {x!r} here, {y!r} in the file")
    return out
