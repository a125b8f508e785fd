"""keyframes.png of whole plans: every step a panel, every object drawn, wrench arrows."""


import matplotlib.image
import numpy as np
import pytest

from lgp import PlannerConfig, solve
from lgp.types import Box, Cylinder
from problems import bottle, nut
from robots.draw import _SHAPE_COLORS, draw_keyframes, draw_plan, plan_panels


def _colour(label):
    from matplotlib.colors import to_rgb

    return np.array(to_rgb(next(c for _, c, lab in _SHAPE_COLORS if lab == label)))


def _has_colour(image, rgb, shade_low=0.45):
    """Some pixels are a (shaded) version of ``rgb``: the same hue, darker by at most shade_low."""
    pixels = image[..., :3].reshape(-1, 3)
    for factor in np.linspace(shade_low, 1.0, 12):
        if np.sum(np.all(np.abs(pixels - rgb * factor) < 0.03, axis=1)) > 20:
            return True
    return False


@pytest.fixture(scope="module")
def nut_plan():
    problem = nut.problem(arms=2, nut_torque_nm=2.0)
    result = solve(problem, PlannerConfig(mode="first", replay=False))
    assert result.found
    return problem, result


@pytest.mark.slow
def test_nut_plan_picture_shows_weights_spanner_and_wrench(nut_plan, tmp_path):
    problem, result = nut_plan
    picture = draw_plan(problem, result, tmp_path / "keyframes.png")
    assert len(picture.panels) == len(result.steps)  # moves too, as their end pose
    for panel in picture.panels:
        assert {"nut", "weights", "spanner", "beam"} <= set(panel.objects), panel
        assert set(panel.arms) == {"arm0", "arm1"}
    twist = [p for p, s in zip(picture.panels, result.steps, strict=True) if "twist" in s.action]
    assert twist and all(p.arrows >= 1 for p in twist)
    # zoomed on the work area, not the whole 1.2 m x 1.6 m table
    extent = picture.limits_m[:, 1] - picture.limits_m[:, 0]
    assert extent[0] < 0.9 and extent[1] < 1.0
    image = matplotlib.image.imread(picture.path)
    for label in ("weights", "spanner"):
        assert _has_colour(image, _colour(label)), label


@pytest.mark.slow
def test_plan_panels_move_is_its_end_pose(nut_plan):
    problem, result = nut_plan
    panels = plan_panels(problem, result)
    ends = {seg.step: seg for seg in result.paths}
    for step, keyframe in zip(result.steps, panels["keyframes"], strict=True):
        if step.index in ends:
            seg = ends[step.index]
            assert np.allclose(keyframe[seg.arm], seg.waypoints[-1])
    assert all(isinstance(s, Box | Cylinder) for objs in panels["panel_objects"] for s in objs)


def test_bottle_objects_and_arrows_drawn(tmp_path):
    problem = bottle.problem(table_mu=0.2, arms=2)
    T = problem.objects["bottle"]
    shapes = [Cylinder(f"bottle: {c.name}", T @ c.T_world_cylinder, c.radius_m, c.height_m)
              for c in problem.object_shapes["bottle"]]
    home = {arm.name: arm.q_home for arm in problem.arms}
    origin = T[:3, 3] + np.array([0.0, 0.0, 0.25])
    path = draw_keyframes(problem.arms, [home, home], problem.boxes, problem.cylinders, tmp_path / "k.png",
                          ["a very long title of an action that would be clipped if it were not wrapped " * 2],
                          panel_objects=[shapes, shapes],
                          panel_arrows=[[(origin, np.array([0.0, 0.0, -0.1]), "#e02020", "5 N")], []])
    image = matplotlib.image.imread(path)
    for label in ("bottle", "cap"):
        assert _has_colour(image, _colour(label)), label
    assert _has_colour(image, np.array([0xE0, 0x20, 0x20]) / 255.0, shade_low=0.99)  # the arrow
