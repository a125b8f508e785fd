"""3D viewer of a plan file: a self-contained, offline, interactive HTML animation (meshcat).

``write_plan_html(doc, path)`` writes ``plan.html`` from a plan file's document alone (what
``lgp.plan_file.load_plan`` returns); ``plan_html(doc)`` returns the page as a string. The page
is meshcat's static HTML export: the viewer's JavaScript and every scene command are embedded,
nothing is fetched from the network. Open it in a browser: drag to orbit, scroll to zoom; the
"Animations" panel plays, pauses and scrubs the plan; ``plan.html#t=2.5`` opens paused at 2.5 s.

What it shows (world frame z up, table top at z = 0, SI units):

* every arm of ``doc["arms"]``: the Panda's collision meshes (``meshes="collision"``, the STL
  files the verification checks, small) or its visual meshes (``meshes="visual"``, DAE files,
  15 MB of page per arm), placed by Pinocchio's forward kinematics of the example-robot-data URDF
  from ``T_world_base``, and the two fingers at the plan's finger width;
* every object with shapes (``problem.object_shapes`` in the object's frame), at
  ``problem.objects`` first and ``steps[k].object_poses`` after step k; during a move an object
  whose pose changes is carried rigidly by the moving arm's TCP;
* the supports and fixtures (``problem.boxes``, ``problem.cylinders``), static;
* the timeline: a move plays its timed trajectory (``trajectory.t_s``, ``q_rad``), any other
  step holds its keyframe for ``HOLD_S`` (a forceful one for its ``controller.duration_s``) while
  the fingers close or open and changed object poses are interpolated;
* each forceful step's planned wrench (``controller.wrench_tcp``, in the TCP frame, about the
  TCP) drawn from the TCP during that step, in front of every other body: the force red,
  ``FORCE_SCALE_M_PER_N``; the moment blue with two heads, ``MOMENT_SCALE_M_PER_NM``.

The modules, one concept each: ``lgp.viewer_timeline`` (the scene sampled over time, the
arms' kinematics), ``lgp.viewer_scene`` (the meshcat bodies and their animation) and
``lgp.viewer_page`` (the static HTML page, assembled in this process: no server, no port,
no browser).
"""

from __future__ import annotations

import logging
import time
import warnings
from pathlib import Path

from lgp.viewer_page import VIEWER_JS, SceneRecorder
from lgp.viewer_scene import CAMERA_TARGET_M, CAMERA_WORLD_M, FORCE_SCALE_M_PER_N, MOMENT_SCALE_M_PER_NM, build_scene
from lgp.viewer_timeline import FINGER_RAMP_S, FPS, HOLD_S, MAX_FINGER_WIDTH_M, ViewerError

with warnings.catch_warnings():  # meshcat imports its server, which uses a deprecated pyzmq loop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat

__all__ = ["CAMERA_TARGET_M", "CAMERA_WORLD_M", "FINGER_RAMP_S", "FORCE_SCALE_M_PER_N", "FPS", "HOLD_S",
           "MAX_FINGER_WIDTH_M", "MOMENT_SCALE_M_PER_NM", "VIEWER_JS", "ViewerError", "plan_html", "write_plan_html"]

log = logging.getLogger(__name__)


def plan_html(doc: dict, *, meshes: str = "collision") -> str:
    """The self-contained HTML page (str) animating the plan document ``doc``."""
    started = time.perf_counter()
    problem = doc["problem"]
    title = f"{problem['name']}: {doc['strategy'] or 'no plan'} ({len(doc['steps'])} steps)"
    info = {"title": title, "camera_target": list(CAMERA_TARGET_M), "arms": [a["name"] for a in doc["arms"]],
            "objects": [k for k in problem["object_shapes"] if k in problem["objects"]],
            "fixed": [s["name"] for s in [*problem["boxes"], *problem["cylinders"]]],
            "legend": (f"wrench at the TCP: force red ({FORCE_SCALE_M_PER_N * 100:g} cm per N), "
                       f"moment blue, two heads ({MOMENT_SCALE_M_PER_NM * 100:g} cm per N·m)")}
    recorder = SceneRecorder(title, info)
    vis = meshcat.Visualizer(window=recorder)
    segments = build_scene(vis, doc, meshes)
    info["steps"] = [{"index": s.index, "action": s.action, "t0": s.t0, "t1": s.t1} for s in segments]
    info["duration_s"] = segments[-1].t1 if segments else 0.0
    page = vis.static_html()
    log.info("plan page: %d steps, %.2f s of animation, %.1f MB, built in %.2f s", len(segments),
             info["duration_s"], len(page) / 1e6, time.perf_counter() - started)
    return page


def write_plan_html(doc: dict, path: str | Path, *, meshes: str = "collision") -> Path:
    """Write the plan page of ``doc`` (a plan file's document) to ``path``; returns the path."""
    path = Path(path)
    page = plan_html(doc, meshes=meshes)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page, encoding="utf-8")
    return path
