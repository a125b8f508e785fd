"""The plan file: a versioned, self-describing JSON document of a plan a robot stack can run.

``plan_document(problem, result, config)`` builds it, ``save_plan`` writes it atomically,
``load_plan`` reads one back and checks it against the JSON Schema shipped with the package
(``lgp/schemas/plan.schema.json``); ``save_document`` writes a loaded document again byte for
byte (keys sorted, two-space indent).

Conventions (also stated in every file under ``"conventions"``): SI units (m, rad, s, N, N·m,
kg); world frame z up with the table top at z = 0; poses ``T_a_b`` are 4x4 homogeneous matrices
(row lists) of frame b in frame a; wrenches are ``[fx, fy, fz, mx, my, mz]`` in the frame of the
chain joint that names them; joint vectors follow each arm's ``joint_names``; a finger width is
the distance between the two fingers [m].

Per step the document carries what a controller needs: for a move the timed joint trajectory
(``t_s``, ``q_rad``, ``qd_rad_s`` of the moving arm, its finger width); for a forceful action
the Cartesian impedance segment (stiffness, damping, the planned wrench at the TCP, the target
offset ``w / K`` that produces it, ramp and hold durations); for a grasp or release the gripper
command (width, force).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.metadata
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin

from lgp.errors import LgpError
from lgp.mechanics.impedance import (
    DEFAULT_KP_ROTATION,
    DEFAULT_KP_TRANSLATION,
    damping_from_stiffness,
    pose_offset_for_wrench,
)
from lgp.types import Box

SCHEMA_NAME = "lgp-plan"
SCHEMA_VERSION = "1.2"
SCHEMA_PATH = Path(__file__).parent / "schemas" / "plan.schema.json"
CONVENTIONS = {
    "units": {"length": "m", "angle": "rad", "time": "s", "force": "N", "torque": "N·m", "mass": "kg"},
    "world": "z up, table top at z = 0",
    "poses": "T_a_b: 4x4 homogeneous matrix (list of rows) of frame b in frame a",
    "wrenches": "[fx, fy, fz, mx, my, mz] in the frame of the chain joint that names them",
    "joints": "joint vectors follow the arm's joint_names; finger width is the gap between the fingers",
}


class PlanFileError(LgpError):
    """A plan file that cannot be read, or does not match the schema."""


def _clean(value):
    """JSON-ready: arrays to lists, non-finite floats to strings, tuples to lists."""
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, np.generic):
        return _clean(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else str(value)
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple | frozenset | set):
        items = sorted(value) if isinstance(value, frozenset | set) else value
        return [_clean(v) for v in items]
    return value


def _arm_record(arm) -> dict:
    model = arm.model
    data = model.createData()
    pin.forwardKinematics(model, data, np.zeros(model.nq))
    pin.updateFramePlacements(model, data)
    base = arm.base_link or model.frames[1].name
    return {"name": arm.name, "joint_names": [n for n in model.names[1:]], "tcp_frame": arm.tcp_frame,
            "T_world_base": data.oMf[model.getFrameId(base)].homogeneous, "q_home_rad": arm.q_home,
            "grip_force_n": arm.grip_force_n, "effort_limits_nm": model.effortLimit,
            "velocity_limits_rad_s": model.velocityLimit}


def _problem_record(problem) -> dict:
    params = getattr(problem.semantics, "params", None)
    domain = dataclasses.asdict(params) if dataclasses.is_dataclass(params) else {}
    return {"name": problem.name, "description": problem.description, "parameters": domain,
            "recipe": dict(problem.recipe),
            "objects": {k: np.asarray(v) for k, v in problem.objects.items()},
            "object_shapes": {k: [_shape_record(shape) for shape in shapes]
                              for k, shapes in problem.object_shapes.items()},
            "object_masses_kg": dict(problem.object_masses_kg),
            "boxes": [_shape_record(b) for b in problem.boxes],
            "cylinders": [_shape_record(c) for c in problem.cylinders]}


def _shape_record(shape) -> dict:
    """A box (``T`` of its centre, ``size_m`` edge lengths) or an upright cylinder (``T`` of its
    centre, ``radius_m``, ``height_m``), in the frame it is given in (world or the object's)."""
    if isinstance(shape, Box):
        return {"name": shape.name, "kind": "box", "T": shape.T_world_box, "size_m": shape.size_m}
    return {"name": shape.name, "kind": "cylinder", "T": shape.T_world_cylinder, "radius_m": shape.radius_m,
            "height_m": shape.height_m}


def _config_record(config) -> dict:
    out = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        out[f.name] = dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value
    return out


def _impedance_segment(arm: str, wrench, replay) -> dict:
    """The forceful action as a Cartesian impedance segment, timed as the replay runs it
    (``replay``: the planner's ``MujocoReplayConfig``): the target offset ``w / K`` ramps in over
    ``ramp_s``, the target then turns by ``twist_angle_rad`` about the twisted part's axis over
    ``twist_s``, holds for ``hold_s`` and the offset ramps out over ``unload_s``."""
    stiffness = np.array([DEFAULT_KP_TRANSLATION] * 3 + [DEFAULT_KP_ROTATION] * 3)
    wrench = np.asarray(wrench, dtype=float)
    return {"kind": "cartesian_impedance", "arm": arm, "frame": "tcp", "stiffness": stiffness,
            "damping": damping_from_stiffness(stiffness), "wrench_tcp": wrench,
            "target_offset_tcp": pose_offset_for_wrench(wrench), "ramp_s": replay.ramp_s, "twist_s": replay.twist_s,
            "twist_angle_rad": replay.twist_angle_rad, "hold_s": replay.hold_s, "unload_s": replay.unload_s,
            "duration_s": replay.ramp_s + replay.twist_s + replay.hold_s + replay.unload_s}


def _step_records(problem, result, config) -> list[dict]:
    by_step = {seg.step: (seg, traj) for seg, traj in zip(result.paths, result.trajectories, strict=False)}
    out = []
    for step in result.steps:
        record = {"index": step.index, "action": step.action, "params": step.params,
                  "configurations_rad": step.configurations, "object_poses": step.object_poses,
                  "margins": step.margins, "wrenches": step.wrenches, "probability": step.probability,
                  "cost": step.cost, "arm_wrenches": step.arm_wrenches, "grasps": step.grasps,
                  "releases": list(step.releases), "trajectory": None, "controller": None, "gripper": None}
        if step.index in by_step:
            segment, trajectory = by_step[step.index]
            retreat, approach = (segment.opening_m if w is None else w for w in segment.end_openings_m)
            record["trajectory"] = None if trajectory is None else {
                "arm": segment.arm, "waypoints_rad": segment.waypoints, "t_s": trajectory.t_s,
                "q_rad": trajectory.q, "qd_rad_s": trajectory.qd, "qdd_rad_s2": trajectory.qdd,
                "finger_width_m": 2.0 * segment.opening_m, "retreat_finger_width_m": 2.0 * retreat,
                "approach_finger_width_m": 2.0 * approach, "duration_s": trajectory.duration_s}
        for arm, wrench in step.arm_wrenches.items():   # a forceful action: the arm's impedance segment
            record["controller"] = _impedance_segment(arm, wrench, config.replay_config)
        for arm, travel in step.grasps.items():
            record["gripper"] = {"arm": arm, "command": "grasp", "width_m": 2.0 * travel,
                                 "force_n": problem.arm(arm).grip_force_n}
        for arm in step.releases:
            record["gripper"] = {"arm": arm, "command": "open", "width_m": 2.0 * problem.arm(arm).finger_max_opening_m,
                                 "force_n": 0.0}
        out.append(record)
    return out


def plan_document(problem, result, config) -> dict:
    """The plan file's document (JSON types only) of ``result`` for ``problem`` under ``config``."""
    try:
        version = importlib.metadata.version("lgp-forceful")
    except importlib.metadata.PackageNotFoundError:
        version = "unknown"
    verification = result.verification
    replay = result.replay
    doc = {
        "schema": SCHEMA_NAME, "schema_version": SCHEMA_VERSION, "package_version": version,
        "conventions": CONVENTIONS, "problem": _problem_record(problem),
        "arms": [_arm_record(a) for a in problem.arms], "planner": _config_record(config),
        "found": result.found, "strategy": result.strategy, "reason": result.reason, "cost": result.cost,
        "probability": result.probability, "motion_duration_s": result.motion_duration_s,
        "verification": None if verification is None else {
            "passed": verification.passed, "failures": list(verification.failures), "checks": verification.checks,
            "min_clearance_m": verification.min_clearance_m},
        "replay": None if replay is None else replay_record(replay),
        "steps": _step_records(problem, result, config),
        "skeletons": [{"strategy": r.strategy, "actions": list(r.actions), "outcome": r.outcome,
                       "reason": r.reason, "cost": r.cost, "probability": r.probability, "time_s": r.time_s}
                      for r in result.records],
        "times_s": result.times_s,
    }
    return _clean(doc)


def replay_record(check) -> dict:
    """The plan file's record of a dynamic check (``lgp.planner.DynamicCheck``)."""
    report = check.report
    return _clean({"engine": check.engine, "status": check.status, "passed": check.passed, "reason": check.reason,
                   "sim_time_s": math.nan if report is None else report.sim_time_s,
                   "wall_time_s": math.nan if report is None else report.wall_time_s,
                   "steps": [] if report is None else [dataclasses.asdict(s) for s in report.steps]})


def _schema() -> dict:
    return json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))


@functools.cache
def _validator():
    """The plan schema's validator, the schema itself checked once per process."""
    import jsonschema

    schema = _schema()
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema)


def validate_document(doc: dict) -> None:
    """Raise PlanFileError naming the first place where ``doc`` breaks the plan schema (the error
    ``jsonschema.validate`` would raise)."""
    import jsonschema

    err = jsonschema.exceptions.best_match(_validator().iter_errors(doc))
    if err is not None:
        where = "/".join(str(p) for p in err.absolute_path) or "(top level)"
        raise PlanFileError(f"plan file does not match schema {SCHEMA_VERSION} at {where}: {err.message}") from None


def save_document(path: str | Path, doc: dict) -> Path:
    """Write ``doc`` to ``path`` atomically (sorted keys, two-space indent, UTF-8)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(json.dumps(doc, indent=2, sort_keys=True, ensure_ascii=False) + "\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def save_plan(path: str | Path, problem, result, config) -> Path:
    """Build, check against the schema and write the plan file of ``result``."""
    doc = plan_document(problem, result, config)
    validate_document(doc)
    return save_document(path, doc)


def load_plan(path: str | Path, validate: bool = True) -> dict:
    """Read a plan file and check it against the schema (PlanFileError with the reason if not);
    ``validate=False`` skips the schema check (which takes about 0.5 s for an 8-step plan's
    dense trajectories), for a file ``save_plan`` has just checked and written."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise PlanFileError(f"cannot read plan file {path}: {err}") from None
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA_NAME:
        raise PlanFileError(f"{path} is not an {SCHEMA_NAME} file (no \"schema\": \"{SCHEMA_NAME}\")")
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise PlanFileError(f"{path}: schema_version is {doc.get('schema_version')!r}, this version of the package "
                            f"reads {SCHEMA_VERSION!r} (solve the problem again to write the file anew)")
    if validate:
        validate_document(doc)
    return doc
